"""A cold compile on two cores: the compile jobs shared between this process and one worker.

numba compiles in one thread, and a cold load is a list of independent jobs (`jobs.jobs`:
each unit, the entry, the functions Python calls), each compiled into numba's on-disk cache:
a unit needs only its callees' signatures, never their code (`units`). So `compile_all`
starts one worker process (the same interpreter and package, `choice.child_env`, the same
``NUMBA_CACHE_DIR``) and both take jobs from one list, the longest first, each claiming a
job by creating its claim file (``O_CREAT | O_EXCL``: exactly one of them gets it). This
process then loads the worker's jobs from the cache once their done files appear. On the
2-core machine that is about half the wall time of a one-process compile, for the same CPU.

Robust by construction: a worker that fails, is killed or never starts only costs time
(this process compiles whatever the cache lacks: loading a job is compiling it, which reads
the cache first); numba writes each cache file to a temporary name and renames it into
place, so no partial entry is ever read; a worker that is still busy long after its job
should have been done is killed before this process compiles that job itself, so the two
never write one entry at once. The jobs' functions that several jobs share (small helpers)
are not cached (`units.HELPER`): each process compiles those into its own jobs.

``IKVIEWER_COMPILE_WORKERS=0`` compiles every job in this process (for measurements).
Run as ``python -m ikviewer.ik.compiled.parallel SPEC FOLDER`` it is the worker: SPEC names
the function that lists the jobs (``module:function``), FOLDER the claims.
numpy-free and numba-free here: the jobs' module imports numba.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from typing import NamedTuple

WORKERS_ENV = "IKVIEWER_COMPILE_WORKERS"
_DIES_AFTER_ENV = "IKVIEWER_TEST_WORKER_DIES_AFTER"  # the worker kills itself after N jobs,
# with the next one claimed (tests/test_compiled_parallel.py)
KERNEL_JOBS = "ikviewer.ik.compiled.jobs:jobs"
_POLL_S = 0.02


class Job(NamedTuple):
    """One piece of a cold load: `compile()` compiles it into numba's cache, or loads it
    from there when it is in; `seconds`: its measured cold CPU time (the order jobs are
    taken in, longest first, and how long the worker may take on it)."""

    name: str
    seconds: float
    compile: Callable[[], object]


class Report(NamedTuple):
    """Who compiled what in a `compile_all`: the jobs this process claimed, the worker's
    (loaded from the cache, or compiled here when the worker did not finish them)."""

    here: tuple[str, ...]
    worker: tuple[str, ...]
    redone: tuple[str, ...]  # the worker's jobs this process compiled (it failed or died)
    worker_started: bool


def workers() -> int:
    """How many worker processes a cold load starts: 1, or 0 with IKVIEWER_COMPILE_WORKERS=0
    or when this process may run on one core only."""
    value = os.environ.get(WORKERS_ENV, "1").strip()
    if value in ("0", "false", "no", "off"):
        return 0
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else \
        os.cpu_count() or 1
    return 1 if cores >= 2 else 0


def compile_all(spec: str = KERNEL_JOBS, n_workers: int | None = None,
                env: dict[str, str] | None = None) -> Report:
    """Compile (or load) every job `spec` lists, sharing them with one worker process
    (`n_workers`: 0 compiles all here; None: `workers()`); `env`: the worker's environment
    (None: `choice.child_env()`). Raises what a job raises when this process compiles it."""
    if n_workers is None:
        n_workers = workers()
    if n_workers <= 0:
        listed = _jobs(spec)
        for job in listed:
            job.compile()
        return Report(tuple(job.name for job in listed), (), (), False)
    folder = tempfile.mkdtemp(prefix="ikviewer-compile-")
    worker = _start_worker(spec, folder, env)  # (first: it imports numba while we do)
    failed = True
    try:
        listed = _jobs(spec)
        here, theirs = [], []
        for job in listed:
            if _claim(folder, job.name):
                job.compile()
                _mark_done(folder, job.name)
                here.append(job.name)
            else:
                theirs.append(job)
        redone = []
        for job in theirs:
            if not _wait_for(folder, job, worker):
                redone.append(job.name)
            job.compile()  # (from the cache when the worker finished it)
        failed = False
    finally:
        _end_worker(worker, at_once=failed)
        shutil.rmtree(folder, ignore_errors=True)
    return Report(tuple(here), tuple(job.name for job in theirs), tuple(redone),
                  worker is not None)


def work(spec: str, folder: str) -> int:
    """The worker's part: claim and compile jobs until none is left; the exit status."""
    dies_after = int(os.environ.get(_DIES_AFTER_ENV, "-1"))  # (tests: a worker killed)
    for job in _jobs(spec):
        if _claim(folder, job.name):
            if dies_after == 0:
                os.kill(os.getpid(), signal.SIGKILL)
            job.compile()
            _mark_done(folder, job.name)
            dies_after -= 1
    return 0


def _jobs(spec: str) -> list[Job]:
    module_name, _, function = spec.partition(":")
    listed = getattr(importlib.import_module(module_name), function)()
    return sorted(listed, key=lambda job: -job.seconds)


def _claim(folder: str, name: str) -> bool:
    """True when this process got job `name` (its claim file did not exist)."""
    try:
        os.close(os.open(os.path.join(folder, f"{name}.claim"),
                         os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        return False
    return True


def _mark_done(folder: str, name: str) -> None:
    with contextlib.suppress(OSError):
        os.close(os.open(os.path.join(folder, f"{name}.done"), os.O_CREAT | os.O_WRONLY))


def _start_worker(spec: str, folder: str,
                  env: dict[str, str] | None) -> subprocess.Popen | None:
    if env is None:
        from ikviewer.ik.compiled import choice  # noqa: PLC0415

        env = choice.child_env()
    try:
        return subprocess.Popen(  # noqa: S603 (our own interpreter and module)
            [sys.executable, "-m", __name__, spec, folder], env=env,
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except OSError:
        return None


def _wait_for(folder: str, job: Job, worker: subprocess.Popen | None) -> bool:
    """Wait until the worker has done `job`; False when it will not (it is gone, or it has
    taken far longer than the job takes: then it is stopped, so it writes nothing more)."""
    done = os.path.join(folder, f"{job.name}.done")
    deadline = time.monotonic() + max(60.0, 6.0 * job.seconds)
    while not os.path.exists(done):
        if worker is None or worker.poll() is not None:
            return os.path.exists(done)
        if time.monotonic() > deadline:
            _end_worker(worker, at_once=True)
            return False
        time.sleep(_POLL_S)
    return True


def _end_worker(worker: subprocess.Popen | None, at_once: bool = False) -> None:
    """Reap the worker (it exits once no job is left); killed when `at_once` or when it does
    not exit in time."""
    if worker is None or worker.poll() is not None:
        return
    if not at_once:
        with contextlib.suppress(subprocess.TimeoutExpired):
            worker.wait(timeout=120)
            return
    with contextlib.suppress(OSError):
        worker.kill()
    with contextlib.suppress(subprocess.TimeoutExpired):
        worker.wait(timeout=10)


def main(argv: Sequence[str] | None = None) -> int:
    """The worker: ``python -m ikviewer.ik.compiled.parallel SPEC FOLDER``."""
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) != 2:
        print("usage: python -m ikviewer.ik.compiled.parallel MODULE:FUNCTION FOLDER",
              file=sys.stderr)
        return 2
    return work(args[0], args[1])


if __name__ == "__main__":
    sys.exit(main())
