"""Saving that never leaves a half-written file behind."""

from __future__ import annotations

import contextlib
import os
import pathlib
import tempfile
from collections.abc import Callable
from typing import Any


def atomic_save(path: Any, write: Callable[[Any], None], suffix: str) -> None:
    """Call ``write(target)`` so that ``path`` is replaced only once the whole file has been written.

    A path without a suffix gets ``.suffix`` (as SB3 does). The file is written next to it under a hidden
    name of its own (``.<name>.<pid>.<random>.partial``) and renamed over ``path`` (atomic on POSIX), so a
    failed or interrupted save leaves the previous file intact, and two processes saving the same path at
    once each replace it whole (the last rename wins). What a killed save left behind (a partial file of a
    process that no longer runs) is removed by the next save of the same path. File-likes are written directly.
    """
    if not isinstance(path, (str, os.PathLike)):
        write(path)
        return
    final = pathlib.Path(path)
    if final.suffix == "":
        final = final.with_name(f"{final.name}.{suffix}")
    final.parent.mkdir(parents=True, exist_ok=True)
    _remove_abandoned(final)
    handle, name = tempfile.mkstemp(prefix=f".{final.name}.{os.getpid()}.", suffix=".partial", dir=final.parent)
    os.close(handle)
    partial = pathlib.Path(name)
    try:
        write(partial)
        os.replace(partial, final)
    finally:
        partial.unlink(missing_ok=True)


def _remove_abandoned(final: pathlib.Path) -> None:
    """Remove the partial files of ``final`` whose writing process is gone (killed during a save)."""
    for partial in final.parent.glob(f".{final.name}.*.partial"):
        pid = partial.name[len(final.name) + 2 :].split(".", 1)[0]
        if pid.isdigit() and not process_running(int(pid)):
            with contextlib.suppress(FileNotFoundError):
                partial.unlink()


def process_running(pid: int) -> bool:
    """Whether a process ``pid`` exists on this machine (signal 0 only asks)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # another user's
    return True
