"""Saving that never leaves a half-written file behind."""

from __future__ import annotations

import os
import pathlib
from collections.abc import Callable
from typing import Any


def atomic_save(path: Any, write: Callable[[Any], None], suffix: str) -> None:
    """Call ``write(target)`` so that ``path`` is replaced only once the whole file has been written.

    A path without a suffix gets ``.suffix`` (as SB3 does); the file is written next to it under a
    hidden ``.partial`` name and renamed over ``path`` (atomic on POSIX), so a failed or
    interrupted save leaves the previous file intact. File-like objects are written directly.
    """
    if not isinstance(path, (str, os.PathLike)):
        write(path)
        return
    final = pathlib.Path(path)
    if final.suffix == "":
        final = final.with_name(f"{final.name}.{suffix}")
    final.parent.mkdir(parents=True, exist_ok=True)
    partial = final.with_name(f".{final.name}.partial")
    try:
        write(partial)
        os.replace(partial, final)
    finally:
        partial.unlink(missing_ok=True)
