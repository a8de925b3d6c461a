"""Tests for `ikviewer.ik.compiled.parallel`: a cold compile shared with one worker process.

* small numba jobs (a module written here): the jobs are shared between the two processes,
  every job ends in numba's cache (a fresh process loads each from there, compiling
  nothing), and a worker that is killed (with a job claimed) or never starts only costs
  time: this process compiles what the cache lacks, and the results are right;
* the real kernels, cold, with the worker killed after its first job: they load, agree with
  numpy, and the next process loads them all from the cache.

Each runs in a child Python with its own NUMBA_CACHE_DIR.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

_JOBS = '''
import time
from numba import float64, njit
from ikviewer.ik.compiled.parallel import Job


@njit(cache=True)
def square(x):
    return x * x


@njit(cache=True)
def cube(x):
    return x * x * x


@njit(cache=True)
def halve(x):
    return x / 2.0


def _job(function):
    def compile_it():
        print("compiling", function.__name__, flush=True)  # (the worker's output: nowhere)
        time.sleep(0.3)  # (so that both processes get jobs)
        function.compile((float64,))
    return compile_it


FUNCTIONS = {"square": square, "cube": cube, "halve": halve}


def jobs():
    return [Job(name, 1.0, _job(function)) for name, function in FUNCTIONS.items()]
'''

_COMPILE = '''
import atexit, json, os
from ikviewer.ik.compiled import parallel
import fakejobs
atexit.register(lambda: open("exits.txt", "a").write(f"{os.getpid()}\\n"))
report = parallel.compile_all("fakejobs:jobs", 1, start=START)
values = [fakejobs.square(3.0), fakejobs.cube(2.0), fakejobs.halve(5.0)]
print(json.dumps({"report": report._asdict(), "values": values}))
'''

_LOAD = '''
import json
import fakejobs
values = [fakejobs.square(3.0), fakejobs.cube(2.0), fakejobs.halve(5.0)]
hits = {name: sum(f.stats.cache_hits.values()) for name, f in fakejobs.FUNCTIONS.items()}
misses = {name: sum(f.stats.cache_misses.values()) for name, f in fakejobs.FUNCTIONS.items()}
print(json.dumps({"values": values, "hits": hits, "misses": misses}))
'''


def test_one_worker_on_two_cores_none_on_one_or_when_switched_off(monkeypatch):
    from ikviewer.ik.compiled import parallel

    monkeypatch.delenv("IKVIEWER_COMPILE_WORKERS", raising=False)
    monkeypatch.setattr(parallel.os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    assert parallel.workers() == 1
    monkeypatch.setenv("IKVIEWER_COMPILE_WORKERS", "0")
    assert parallel.workers() == 0
    monkeypatch.delenv("IKVIEWER_COMPILE_WORKERS")
    monkeypatch.setattr(parallel.os, "sched_getaffinity", lambda pid: {0}, raising=False)
    assert parallel.workers() == 0


def test_the_worker_is_a_fork_on_linux_from_the_main_thread_only():
    """Off the main thread (the viewer's load in a thread, beside its GL context) a worker is
    a fresh Python, never a fork of this process."""
    import threading

    from ikviewer.ik.compiled import parallel

    in_thread = []
    thread = threading.Thread(target=lambda: in_thread.append(parallel.forks()))
    thread.start()
    thread.join()
    assert in_thread == [False]
    alone = all(thread.name in parallel.FORK_SAFE_THREADS for thread in threading.enumerate()
                if thread is not threading.current_thread())
    assert parallel.forks() == (sys.platform.startswith("linux") and alone)


def test_no_fork_while_another_thread_runs():
    """A thread still running at the fork could hold a lock the child then waits on for
    ever: with one running, the worker is a fresh Python."""
    import threading

    from ikviewer.ik.compiled import parallel

    release = threading.Event()
    other = threading.Thread(target=release.wait)
    other.start()
    try:
        assert parallel.forks() is False
    finally:
        release.set()
        other.join()
    progress = threading.Thread(target=release.wait, name="ikviewer-progress")
    release.clear()
    progress.start()  # (the command line's progress ticker: it only prints)
    try:
        assert parallel.forks() == sys.platform.startswith("linux")
    finally:
        release.set()
        progress.join()


def _compile(start: str) -> str:
    """The compile child's code with its worker started by `start` (fork or spawn)."""
    return _COMPILE.replace("START", repr(start))


def _child(code: str, folder: Path, cache: Path, **env: str) -> dict:
    """What the child printed last (JSON), with its lines before that as "printed"."""
    environment = {**os.environ, "NUMBA_CACHE_DIR": str(cache),
                   "PYTHONPATH": os.pathsep.join([str(folder), str(REPO)]), **env}
    environment.pop("IKVIEWER_COMPILE_WORKERS", None)
    done = subprocess.run([sys.executable, "-c", code], cwd=folder, env=environment,
                          capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.strip().splitlines()
    return {**json.loads(lines[-1]), "printed": lines[:-1]}


@pytest.fixture
def fake(tmp_path):
    folder = tmp_path / "src"
    folder.mkdir()
    (folder / "fakejobs.py").write_text(_JOBS)
    return folder, tmp_path / "cache"


def _all_from_the_cache(folder: Path, cache: Path) -> None:
    loaded = _child(_LOAD, folder, cache)
    assert loaded["values"] == [9.0, 8.0, 2.5]
    assert all(hits == 1 for hits in loaded["hits"].values()), loaded
    assert not any(loaded["misses"].values()), loaded


STARTS = pytest.mark.parametrize("start", ["fork", "spawn"])
FAKE_JOBS = ("cube", "halve", "square")


@STARTS
def test_the_jobs_are_shared_and_all_end_in_the_cache(fake, start):
    folder, cache = fake
    result = _child(_compile(start), folder, cache)
    report = result["report"]
    assert result["values"] == [9.0, 8.0, 2.5]
    assert report["worker_started"] and not report["redone"]
    assert sorted(report["here"] + report["worker"]) == ["cube", "halve", "square"]
    assert report["here"] and report["worker"]  # (each took some: 0.3 s per job)
    # the worker printed nothing into this process's output (which compiles or loads each
    # job once), and (forked or not) ran none of its exit handlers: one exit, this process's
    assert sorted(result["printed"]) == ["compiling cube", "compiling halve",
                                         "compiling square"]
    assert len((folder / "exits.txt").read_text().split()) == 1
    # the spans bench_compile prints: each job compiled once, where the report says, each of
    # the worker's loaded here after it, the worker's start-up before its first job
    spans = [dict(zip(["who", "what", "began", "ended", "cpu"], span, strict=True))
             for span in report["spans"]]
    compiled = sorted((s["who"], s["what"]) for s in spans if s["what"] in FAKE_JOBS)
    assert compiled == sorted([("here", n) for n in report["here"]]
                              + [("worker", n) for n in report["worker"]])
    assert sorted(s["what"] for s in spans if s["what"].endswith("(loaded)")) == sorted(
        f"{name} (loaded)" for name in report["worker"])
    start = [s for s in spans if s["what"] == "start"]
    assert len(start) == 1 and start[0]["who"] == "worker"
    assert all(s["began"] >= start[0]["ended"] for s in spans if s["who"] == "worker"
               and s["what"] in FAKE_JOBS)
    assert all(s["ended"] >= s["began"] and (s["cpu"] is None or s["cpu"] >= 0)
               for s in spans)
    _all_from_the_cache(folder, cache)


@STARTS
def test_a_killed_worker_costs_only_time(fake, start):
    """The worker kills itself with its first job claimed: this process compiles it (and
    whatever else the worker would have done), the values are right, the cache complete."""
    folder, cache = fake
    result = _child(_compile(start), folder, cache, IKVIEWER_TEST_WORKER_DIES_AFTER="0")
    report = result["report"]
    assert result["values"] == [9.0, 8.0, 2.5]
    assert report["worker"] and report["redone"] == report["worker"]
    _all_from_the_cache(folder, cache)


@STARTS
def test_a_worker_that_does_not_start_costs_only_time(fake, start):
    """No worker process can be started (no fork, no new process): this process compiles
    everything."""
    folder, cache = fake
    code = _compile(start).replace("report = ", "def refuse(*args, **kwargs):\n"
                                   "    raise OSError('no process')\n"
                                   "parallel.subprocess.Popen = refuse\n"
                                   "parallel.os.fork = refuse\nreport = ")
    result = _child(code, folder, cache)
    assert result["values"] == [9.0, 8.0, 2.5]
    report = result["report"]
    assert not report["worker_started"] and sorted(report["here"]) == ["cube", "halve",
                                                                       "square"]
    _all_from_the_cache(folder, cache)


_KERNELS = '''
import json
import numpy as np
from ikviewer.ik import compiled

assert compiled.load(), compiled.status()
report = compiled.compile_report()
compiled.enable()
from ikviewer.formats.asf import read_asf
from ikviewer.ik import GoalParams, PositionGoal, build_problem, solve
from ikviewer.resources import default_skeleton_path

skeleton = read_asf(default_skeleton_path())
problem = build_problem(skeleton, [PositionGoal("rhand", np.array([-5.0, 15.0, 5.0])),
                                   PositionGoal("lhand", np.array([8.0, 12.0, 6.0]))])
start = np.zeros(skeleton.n_dofs)
fast = solve(problem, start, GoalParams())
compiled.enable(False)
slow = solve(problem, start, GoalParams())
assert (fast.engine, slow.engine) == ("compiled", "numpy")
gap = float(np.abs(fast.values - slow.values).max())
print(json.dumps({"report": report._asdict(), "gap": gap}))
'''


@pytest.mark.slow
def test_the_kernels_compile_with_a_killed_worker_and_then_load_from_the_cache(tmp_path):
    """A real cold compile whose worker dies after its first job: the kernels load and
    agree with numpy; a fresh process then finds every job in the cache (none compiled)."""
    cache = tmp_path / "cache"
    result = _child(_KERNELS, tmp_path, cache, IKVIEWER_TEST_WORKER_DIES_AFTER="1",
                    IKVIEWER_COMPILED="1")
    report = result["report"]
    assert report["worker_started"] and len(report["worker"]) == 2
    assert report["redone"] == report["worker"][1:]  # (its first job came from the cache)
    assert result["gap"] < 1e-6
    check = '''
import json
from ikviewer.ik.compiled import choice, parallel
assert choice.cache_is_warm()
import numba.core.dispatcher as d
missed = []
for job in parallel._jobs(parallel.KERNEL_JOBS):
    job.compile()
from ikviewer.ik.compiled import kernels, goal_rows
for module in (kernels, goal_rows):
    for name, f in vars(module).items():
        if isinstance(f, d.Dispatcher) and f.signatures and sum(f.stats.cache_misses.values()):
            missed.append(name)
from ikviewer.ik.compiled import entry
print(json.dumps({"missed": missed, "entry_hits": entry.run_frame_entry._cache_hits}))
'''
    loaded = _child(check, tmp_path, cache, IKVIEWER_COMPILED="1")
    assert loaded == {"missed": [], "entry_hits": 1, "printed": []}
