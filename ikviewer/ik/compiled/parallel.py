"""A cold compile on two cores: the compile jobs shared between this process and one worker.

numba compiles in one thread, and a cold load is a list of independent jobs (`jobs.jobs`:
each unit, the entry, the functions Python calls), each compiled into numba's on-disk cache:
a unit needs only its callees' signatures, never their code (`units`). So `compile_all`
starts one worker process (the same ``NUMBA_CACHE_DIR``) and both take jobs from one list,
the longest first, each claiming a job by creating its claim file (``O_CREAT | O_EXCL``:
exactly one of them gets it). This process then loads the worker's jobs from the cache once
their done files appear. On the 2-core machine that is about half the wall time of a
one-process compile, for about the same CPU. The worker is a fork of this process taken once
the jobs are listed and numba is set up (the jobs module's `prepare`), so it imports and
sets up nothing again, and it ends with ``os._exit`` (no interpreter teardown, none of this
process's exit handlers); where a fork is not safe (off Linux, or off the main thread: the
viewer loads in a thread of a process holding a GL context) it is a fresh Python running
this module (`choice.child_env`). Each job's span goes into the `Report`.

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
import threading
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


class Span(NamedTuple):
    """A stretch of a `compile_all`, in wall seconds from its start: `who` ("here" or
    "worker") did `what` (a job's name; "NAME (loaded)": this process loading a job of the
    worker's from the cache, "(compiled: the worker did not)" compiling it; "start": the
    worker's start-up, from its launch to its first claim; "wait": this process waiting for
    the worker's jobs); `cpu`: the CPU seconds its process spent in it (None where not
    measured)."""

    who: str
    what: str
    began: float
    ended: float
    cpu: float | None


class Report(NamedTuple):
    """Who compiled what in a `compile_all`: the jobs this process claimed, the worker's
    (loaded from the cache, or compiled here when the worker did not finish them), and when
    (`spans`, for benchmarks/bench_compile.py)."""

    here: tuple[str, ...]
    worker: tuple[str, ...]
    redone: tuple[str, ...]  # the worker's jobs this process compiled (it failed or died)
    worker_started: bool
    spans: tuple[Span, ...] = ()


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
                env: dict[str, str] | None = None, start: str | None = None) -> Report:
    """Compile (or load) every job `spec` lists, sharing them with one worker process
    (`n_workers`: 0 compiles all here; None: `workers()`). `start`: how the worker starts,
    "fork" (a copy of this process once it has listed the jobs and set numba up: nothing to
    import or set up again) or "spawn" (a fresh Python running this module, with `env`, or
    `choice.child_env()` when None); None: "fork" where `forks` allows it, else "spawn".
    Raises what a job raises when this process compiles it."""
    if n_workers is None:
        n_workers = workers()
    if n_workers <= 0:
        listed = _jobs(spec)
        for job in listed:
            job.compile()
        return Report(tuple(job.name for job in listed), (), (), False)
    if start is None:
        start = "fork" if env is None and forks() else "spawn"
    folder = tempfile.mkdtemp(prefix="ikviewer-compile-")
    origin = time.time()
    worker = None
    if start == "spawn":
        worker = _spawn_worker(spec, folder, env)  # (first: it imports numba while we do)
    failed = True
    spans: list[Span] = []
    theirs: list[Job] = []
    try:
        listed = _jobs(spec)
        if start == "fork":
            _prepare(spec)
            worker = _fork_worker(listed, folder)
        here = []
        for job in listed:
            if _claim(folder, job.name):
                spans.append(_timed("here", job, origin))
                _mark_done(folder, job.name)
                here.append(job.name)
            else:
                theirs.append(job)
        redone = []
        for job in theirs:
            began = time.time()
            finished = _wait_for(folder, job, worker)
            spans.append(Span("here", "wait", began - origin, time.time() - origin, None))
            if not finished:
                redone.append(job.name)
            loaded = _timed("here", job, origin)  # (from the cache when the worker did it)
            spans.append(loaded._replace(what=f"{job.name} " + (
                "(compiled: the worker did not)" if job.name in redone else "(loaded)")))
        failed = False
    finally:
        _end_worker(worker, at_once=failed)
        spans.extend(_worker_spans(folder, [job.name for job in theirs], origin))
        shutil.rmtree(folder, ignore_errors=True)
    return Report(tuple(here), tuple(job.name for job in theirs), tuple(redone),
                  worker is not None, tuple(sorted(spans, key=lambda span: span.began)))


# Threads that may run at the fork: they only write to the standard streams, which the
# forked worker replaces with fresh ones at once (`_quiet`).
FORK_SAFE_THREADS = frozenset({"ikviewer-progress"})


def forks() -> bool:
    """A worker may be a fork of this process: on Linux (where numba and LLVM carry on in a
    forked child; not macOS, whose system libraries do not), called from the main thread
    (the viewer loads in a thread of a process that holds a GL context: a fresh Python is
    safer there), and only while no other thread runs but those named in
    `FORK_SAFE_THREADS` (a lock another thread holds at the fork, a logging handler's or a
    user's, would stay held in the child for ever)."""
    others = [thread for thread in threading.enumerate()
              if thread is not threading.current_thread()]
    return (hasattr(os, "fork") and sys.platform.startswith("linux")
            and threading.current_thread() is threading.main_thread()
            and all(thread.name in FORK_SAFE_THREADS for thread in others))


def work(spec: str, folder: str) -> int:
    """The spawned worker's part: list the jobs, then `_work`; the exit status."""
    return _work(_jobs(spec), folder)


def _work(listed: list[Job], folder: str) -> int:
    """Claim and compile jobs until none is left; the exit status."""
    dies_after = int(os.environ.get(_DIES_AFTER_ENV, "-1"))  # (tests: a worker killed)
    _write(os.path.join(folder, _READY), f"{time.time()!r} {time.process_time()!r}")
    for job in listed:
        if _claim(folder, job.name):
            if dies_after == 0:
                os.kill(os.getpid(), signal.SIGKILL)
            span = _timed("worker", job, 0.0)
            _write(os.path.join(folder, f"{job.name}.done"),
                   f"{span.began!r} {span.ended!r} {span.cpu!r}")
            dies_after -= 1
    return 0


_READY = "worker.ready"  # the worker's time and CPU seconds when its imports are done


def _timed(who: str, job: Job, origin: float) -> Span:
    """Compile `job`; its span (wall seconds from `origin`)."""
    began, cpu = time.time(), time.process_time()
    job.compile()
    return Span(who, job.name, began - origin, time.time() - origin, time.process_time() - cpu)


def _worker_spans(folder: str, names: list[str], origin: float) -> list[Span]:
    """The worker's spans as its files tell them (what it did not finish is left out)."""
    spans = []
    with contextlib.suppress(OSError, ValueError):
        with open(os.path.join(folder, _READY)) as ready:
            at, cpu = (float(v) for v in ready.read().split())
        spans.append(Span("worker", "start", 0.0, at - origin, cpu))
    for name in names:
        with contextlib.suppress(OSError, ValueError):
            with open(os.path.join(folder, f"{name}.done")) as done:
                began, ended, cpu = (float(v) for v in done.read().split())
            spans.append(Span("worker", name, began - origin, ended - origin, cpu))
    return spans


def _write(path: str, text: str) -> None:
    """Write a small file whole: a reader that sees its name sees its content."""
    with contextlib.suppress(OSError):
        with open(f"{path}.part", "w") as out:
            out.write(text)
        os.replace(f"{path}.part", path)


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


def _prepare(spec: str) -> None:
    """The jobs module's `prepare()`, if it has one (numba's set-up, before a fork)."""
    prepare = getattr(importlib.import_module(spec.partition(":")[0]), "prepare", None)
    if prepare is not None:
        prepare()


def _fork_worker(listed: list[Job], folder: str) -> _Forked | None:
    """A forked worker taking jobs from `listed`; None when it cannot be had."""
    try:
        pid = os.fork()
    except OSError:
        return None
    if pid:
        return _Forked(pid)
    status = 1  # (the child: it never returns into its parent's code)
    try:
        _quiet()
        status = _work(listed, folder)
    finally:
        os._exit(status)


def _quiet() -> None:
    """The forked worker's standard streams on /dev/null (its parent's pipes are not held
    open by it; fresh stream objects: a lock another thread held at the fork stays held)."""
    null = os.open(os.devnull, os.O_RDWR)
    for fd in (0, 1, 2):
        os.dup2(null, fd)
    os.close(null)
    sys.stdin = open(os.devnull)  # noqa: SIM115 (until os._exit)
    sys.stdout = sys.stderr = open(os.devnull, "w")  # noqa: SIM115


class _Forked:
    """A forked worker, as much of `subprocess.Popen` as `compile_all` uses."""

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self.returncode: int | None = None

    def poll(self) -> int | None:
        if self.returncode is None:
            try:
                pid, status = os.waitpid(self.pid, os.WNOHANG)
            except ChildProcessError:  # (reaped elsewhere)
                self.returncode = -1
            else:
                if pid:
                    self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def wait(self, timeout: float) -> int:
        deadline = time.monotonic() + timeout
        while self.poll() is None:
            if time.monotonic() > deadline:
                raise subprocess.TimeoutExpired(f"worker {self.pid}", timeout)
            time.sleep(_POLL_S)
        return self.returncode

    def kill(self) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.kill(self.pid, signal.SIGKILL)


def _spawn_worker(spec: str, folder: str,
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


def _wait_for(folder: str, job: Job, worker: subprocess.Popen | _Forked | None) -> bool:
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


def _end_worker(worker: subprocess.Popen | _Forked | None, at_once: bool = False) -> None:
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
    code = main()
    sys.stdout.flush()
    os._exit(code)  # (no interpreter teardown: 0.6-0.7 s of CPU after a compile)
