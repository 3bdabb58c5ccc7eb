"""The tuner's Optuna studies: what a study is called and how it is opened (its storage and pruner), its storage
kept safe (journal files repaired after a kill, RDB URLs checked and given heartbeats, the trials of killed workers
run again), samplers that never redraw a resumed study's trials, and how a trial reports to the pruner."""

from __future__ import annotations

import argparse
import datetime
import itertools
import json
import os
import re
import socket
from pathlib import Path

from sb3_gaxnet.common.save_util import process_running

#: How often a trial's process tells an RDB storage it is alive, and how long a silent one stays RUNNING (seconds).
HEARTBEAT_INTERVAL, HEARTBEAT_GRACE = 60, 180
#: How many times a trial whose worker was killed is run again.
MAX_RETRIES = 3
#: ``--storage`` values that are RDB URLs rather than journal files: ``<dialect>[+driver]:``.
RDB_URL = re.compile(r"(sqlite|postgresql|mysql)(\+\w+)?:")


def storage_argument(text: str) -> str:
    """A ``--storage`` value, checked: a journal file path, or an RDB URL ``sqlite:///path``, ``postgresql://...``
    or ``mysql://...`` (with an optional ``+driver``).

    :raises argparse.ArgumentTypeError: anything else that starts like a URL (``sqlite:/study.db``, ``sqlite://x``,
        ``postgres://...``), which would otherwise be read as the name of a journal file
    """
    if not re.match(r"[A-Za-z][\w+.-]*:", text):
        return text  # a path
    url = RDB_URL.match(text)
    if url and text[url.end() :].startswith("///" if url.group(1) == "sqlite" else "//"):
        return text
    raise argparse.ArgumentTypeError(
        f"{text!r} is neither a journal file path nor an RDB URL: pass a path (e.g. tuning_runs/gaxnet/study.journal), "
        "sqlite:///relative/study.db or sqlite:////absolute/study.db, postgresql://user@host/db or mysql://user@host/db"
    )


def repair_journal(path: Path) -> None:
    """Cut the journal ``path`` back to its last complete record where a kill during a write left a partial one (Optuna
    would append the next record to it, and every read after that would fail), keeping the original beside it as
    ``<name>.<k>.bak``. It runs under the journal's lock, so no worker is writing meanwhile."""
    from optuna.storages.journal import JournalFileSymlinkLock

    lock = JournalFileSymlinkLock(str(path))
    lock.acquire()
    try:
        lines = path.read_bytes().splitlines(keepends=True)
        complete = next((i for i, line in enumerate(lines) if not _is_record(line)), len(lines))
        if complete == len(lines):
            return
        backups = (path.with_name(f"{path.name}.{k}.bak") for k in itertools.count())
        backup = next(candidate for candidate in backups if not candidate.exists())
        backup.write_bytes(b"".join(lines))
        os.truncate(path, sum(map(len, lines[:complete])))
    finally:
        lock.release()
    print(
        f"{path}: line {complete + 1} of {len(lines)} is not a complete record (a write was interrupted); the journal is "
        f"cut to its first {complete} records, and the original kept as {backup}",
        flush=True,
    )


def _is_record(line: bytes) -> bool:
    """Whether ``line`` is a complete journal record: one JSON object and its newline."""
    try:
        return line.endswith(b"\n") and isinstance(json.loads(line), dict)
    except ValueError:
        return False


def _retry():
    """Optuna's callback that enqueues a stale trial again, up to :data:`MAX_RETRIES` times (experimental in Optuna)."""
    import warnings

    import optuna

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        return optuna.storages.RetryHeartbeatStaleTrialCallback(max_retry=MAX_RETRIES)


def storage_of(storage: str | None, out: Path, learner: str):
    """An Optuna storage: an RDB URL with heartbeats (a trial whose process stops beating is retried), else a journal
    file (default ``<out>/<learner>/study.journal``), repaired if a kill cut its last record."""
    import optuna
    from optuna.storages.journal import JournalFileBackend

    if storage is not None and RDB_URL.match(storage):
        return optuna.storages.RDBStorage(
            storage,
            heartbeat_interval=HEARTBEAT_INTERVAL,
            grace_period=HEARTBEAT_GRACE,
            heartbeat_stale_trial_callback=_retry(),
        )
    path = Path(storage) if storage is not None else out / learner / "study.journal"
    path.parent.mkdir(parents=True, exist_ok=True)
    backend = JournalFileBackend(str(path))  # creates the file
    repair_journal(path)
    return optuna.storages.JournalStorage(backend)


def sampler_seed(seed: int, worker: int, trials: int) -> int:
    """The TPE seed of ``worker`` when the study holds ``trials`` trials: a function of all three, so that neither two
    workers nor two resumptions of a study draw the same configurations."""
    import numpy as np

    return int(np.random.SeedSequence([seed, worker, trials]).generate_state(1)[0])


def record_worker(trial) -> None:
    """Record in ``trial`` the host and process running it, so that a later resumption knows whether that worker is
    gone (:func:`retry_stale_trials`)."""
    trial.set_user_attr("worker", {"host": socket.gethostname(), "pid": os.getpid()})


def _worker_gone(trial, now: datetime.datetime) -> bool:
    """Whether the process running ``trial`` is gone: its recorded worker (this host's) has exited, or it recorded
    none (a tuner from before the record, unless the trial started this very minute and is about to record it). A
    process id reused since reads as alive: that trial waits for a later resumption."""
    worker = trial.user_attrs.get("worker")
    if worker is None:
        return trial.datetime_start < now - datetime.timedelta(minutes=1)
    if worker["host"] != socket.gethostname():
        return False  # another machine's: an RDB storage's heartbeat retries it
    return not process_running(worker["pid"])


def retry_stale_trials(study) -> list[int]:
    """Fail the RUNNING trials whose worker is gone (:func:`_worker_gone`) and enqueue each again with its parameters
    (up to :data:`MAX_RETRIES` times, as Optuna's heartbeat does for RDB storages); return their numbers."""
    import optuna

    retry = _retry()
    now = datetime.datetime.now()
    stale = [trial for trial in study.get_trials(states=(optuna.trial.TrialState.RUNNING,)) if _worker_gone(trial, now)]
    for trial in stale:
        study.tell(trial.number, state=optuna.trial.TrialState.FAIL, skip_if_finished=True)
        retry(study, trial)
    return [trial.number for trial in stale]


#: The defaults of the options that name a study's kind (written into a report's Zoo file when they differ).
DEFAULTS = {"space": "full", "objective": "final"}


def open_study(args: argparse.Namespace):
    """The study the tuner's options ``args`` name (:func:`study_name`), created if new: one objective, or two with
    ``--objective time-to-target``; the median pruner, none for a study of finalists."""
    import optuna

    timed = args.objective == "time-to-target"
    return optuna.create_study(
        study_name=study_name(args),
        storage=storage_of(args.storage, Path(args.out), args.learner),
        directions=["maximize", "minimize"] if timed else ["maximize"],
        load_if_exists=True,
        pruner=optuna.pruners.NopPruner()
        if args.finalist_of
        else optuna.pruners.MedianPruner(n_startup_trials=4, n_warmup_steps=1),
    )


def study_name(args: argparse.Namespace) -> str:
    """``--study-name``, else the learner's name, with the env ids off the UAV task alone, ``_cost`` for the cost
    space and ``_time`` for time to target."""
    if args.study_name:
        return args.study_name
    name = "_".join([args.learner] + ([] if args.env == ["UAVURLLC-v0"] else args.env))
    return name + ("_cost" if args.space == "cost" else "") + ("_time" if args.objective == "time-to-target" else "")


def finished_trials(study) -> int:
    """How many trials of ``study`` are complete or pruned."""
    import optuna

    states = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    return len(study.get_trials(deepcopy=False, states=states))


def pruning_report(trial, offset: int = 0):
    """The ``report(step, value)`` of :func:`~sb3_gaxnet.reproduce.seeds.train_seeds` for ``trial``: reported at
    ``offset + step``, and the trial pruned when Optuna's pruner says so."""
    import optuna

    def report(step: int, value: float) -> None:
        trial.report(value, offset + step)
        if trial.should_prune():
            raise optuna.TrialPruned()

    return report
