"""Tests for `ikviewer.ik.compiled.choice`: which engine a job runs on (``--engine``).

* ``numpy`` switches the kernels off; ``compiled`` refuses clearly when they cannot be had;
* ``auto`` on a cold cache: a small job runs on numpy and starts one detached child that fills
  the cache (one note), a large job compiles first (a note before, the time after); on a
  warm cache the kernels load;
* the command line: ``--engine`` on solve (chain and goals forms) and edit, each JSON result
  saying which engine ran; the compiled answer agrees with numpy's within 10x epsilon;
  ``python -m ikviewer.ik.compiled`` warms the cache.

The subprocess tests need the kernels in numba's cache: tests/test_compiled.py (which runs
first) compiles them once; these only load them.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from ik_testing import compiled_engine

from ikviewer.errors import UsageError
from ikviewer.ik import compiled
from ikviewer.ik.compiled import choice

REPO = Path(__file__).resolve().parents[1]
DEFAULT_ASF = REPO / "assets" / "default.asf"


@pytest.fixture(autouse=True)
def restore_choice():
    """Each test starts undecided and leaves the process as it found it."""
    saved = (choice._chosen, choice._decided, choice._background, compiled.is_enabled())
    choice._chosen, choice._decided, choice._background = choice.EngineChoice.AUTO, False, \
        False
    yield
    choice._chosen, choice._decided, choice._background = saved[:3]
    compiled._enabled = saved[3]


@pytest.fixture
def cold(tmp_path, monkeypatch):
    """An empty numba cache (no marker) and a switched-on compiled path, with the detached
    child and the kernels' load replaced by recorders (nothing compiles here)."""
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("IKVIEWER_COMPILED", "1")
    started: list[list[str]] = []
    loads: list[bool] = []

    class FakePopen:
        def __init__(self, argv, **kwargs):
            assert kwargs["start_new_session"] and kwargs["stdout"] == subprocess.DEVNULL
            started.append(argv)

    monkeypatch.setattr(choice.subprocess, "Popen", FakePopen)
    monkeypatch.setattr(choice, "numba_available", lambda: True)
    monkeypatch.setattr(compiled, "loaded", lambda: False)

    def fake_load() -> bool:
        loads.append(True)
        choice.mark_cache_warm()  # (what the real load does once the kernels are in)
        return True

    monkeypatch.setattr(compiled, "load", fake_load)
    return started, loads


def test_numpy_switches_the_kernels_off():
    """``numpy``: the numpy engine, whatever was on before."""
    compiled._enabled = True
    assert choice.decide("numpy", 1e9, print) == "numpy"
    assert not compiled.is_enabled()


def test_compiled_refuses_when_switched_off_or_missing(monkeypatch):
    """``compiled`` with IKVIEWER_COMPILED=0, or without numba: an error saying why and
    what to do, not a silent numpy run."""
    monkeypatch.setenv("IKVIEWER_COMPILED", "0")
    with pytest.raises(UsageError, match="switched off by IKVIEWER_COMPILED=0"):
        choice.decide("compiled", 0.0, print)
    monkeypatch.setenv("IKVIEWER_COMPILED", "1")
    monkeypatch.setattr(choice, "numba_available", lambda: False)
    with pytest.raises(UsageError, match="numba is not installed"):
        choice.decide("compiled", 0.0, print)
    with pytest.raises(UsageError, match="unknown engine 'fast'; choose one of auto, "
                                         "compiled, numpy"):
        choice.decide("fast", 0.0, print)


def test_auto_on_a_cold_cache_runs_a_small_job_on_numpy_and_fills_the_cache_once(cold):
    """A job numpy finishes sooner than a compile: numpy now, one detached child started
    (`python -m ikviewer.ik.compiled`), one note; a second job while it runs starts no
    other child."""
    started, loads = cold
    notes: list[str] = []
    assert choice.decide("auto", 0.5, notes.append) == "numpy"
    assert not compiled.is_enabled() and not loads
    assert len(started) == 1 and started[0][1:4] == ["-m", "ikviewer.ik.compiled", "--quiet"]
    assert len(notes) == 1 and "numpy engine" in notes[0] and "background" in notes[0]
    assert choice.decide("auto", 0.5, notes.append) == "numpy"
    assert len(started) == 1 and len(notes) == 1  # (the lock: one child at a time)


def test_auto_on_a_cold_cache_compiles_a_large_job_first(cold):
    """A job longer on numpy than a compile: the kernels are compiled first, with a note
    before (how long it takes) and one after (how long it took); then compiled."""
    started, loads = cold
    notes: list[str] = []
    assert choice.decide("auto", 10 * choice.COMPILE_SECONDS, notes.append) == "compiled"
    assert compiled.is_enabled() and loads and not started
    assert notes[0].startswith("compiling the IK kernels") and "s on 2 cores" in notes[0]
    assert notes[1].startswith("compiled the IK kernels in ")


def test_auto_on_a_warm_cache_loads_the_kernels_without_a_note(cold):
    """Once the cache is marked warm, auto loads the kernels (no compile note)."""
    started, loads = cold
    choice.mark_cache_warm()
    assert choice.cache_is_warm()
    notes: list[str] = []
    assert choice.decide("auto", 0.0, notes.append) == "compiled"
    assert loads and not started and not notes


def test_the_first_job_decides_and_later_ones_keep_it(cold):
    """`prepare` (the driver's, before each job) decides at the first job only; an explicit
    `enable` is a decision it never overrides."""
    started, _ = cold
    choice.prepare(0.0)
    assert len(started) == 1 and not compiled.is_enabled()
    choice.mark_cache_warm()
    choice.prepare(1e9)  # (decided already: stays on numpy)
    assert not compiled.is_enabled()
    choice._decided = False
    compiled.enable(False)  # (an explicit choice)
    choice.prepare(1e9)
    assert not compiled.is_enabled()


def test_the_viewer_loads_in_background_only_on_auto():
    """The viewer's background load: on auto (deferred to it, or undecided), not after an
    explicit numpy or compiled choice."""
    assert choice.loads_in_background()
    choice.defer_to_background()
    assert choice.loads_in_background()
    choice._background = False
    compiled.enable(False)
    assert not choice.loads_in_background()


def _cli(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    environment = {**os.environ, "PYTHONPATH": str(REPO), "IKVIEWER_COMPILED": "1", **(env or {})}
    return subprocess.run([sys.executable, "-m", "ikviewer", *args], capture_output=True,
                          text=True, env=environment, timeout=300, check=False)


@pytest.fixture
def warm_kernels():
    """The kernels in numba's cache (test_compiled loaded them in this process: skip
    without numba)."""
    pytest.importorskip("numba")
    with compiled_engine():
        pass
    assert choice.cache_is_warm()


def test_solve_reports_its_engine_and_both_engines_agree(warm_kernels, tmp_path):
    """``solve --engine compiled`` and ``--engine numpy``, chain form with a list of
    targets: every entry names its engine; the end positions agree within 10x epsilon."""
    targets = [[-9.0, 14.0, 8.0], [5.0, 20.0, 3.0], [-3.0, 10.0, 12.0]]
    path = tmp_path / "targets.json"
    path.write_text(json.dumps(targets), encoding="utf-8")
    answers = {}
    for engine in ("compiled", "numpy"):
        done = _cli("solve", str(DEFAULT_ASF), "--start", "thorax", "--end", "rhand",
                    "--targets", str(path), "--json", "--engine", engine)
        assert done.returncode in (0, 1), done.stderr
        answers[engine] = json.loads(done.stdout)
        assert [r["engine"] for r in answers[engine]] == [engine] * len(targets)
    for fast, plain in zip(answers["compiled"], answers["numpy"], strict=True):
        assert fast["reached"] == plain["reached"]
        gap = np.linalg.norm(np.subtract(fast["end_position"], plain["end_position"]))
        assert gap <= 10 * 1e-3


def test_goals_and_edit_report_the_engine_auto_chose(warm_kernels, tmp_path):
    """On a warm cache, auto runs compiled: the goals form's entries and edit's line say
    so; ``--engine numpy`` says numpy."""
    goals = tmp_path / "goals.json"
    goals.write_text(json.dumps([{"goals": [{"bone": "rhand", "position": [-9, 14, 8]}]},
                                 {"goals": [{"bone": "lhand", "position": [9, 14, 8]}]}]))
    done = _cli("solve", str(DEFAULT_ASF), "--goals", str(goals), "--json")
    assert done.returncode in (0, 1), done.stderr
    assert [r["engine"] for r in json.loads(done.stdout)] == ["compiled", "compiled"]
    assert "compiling" not in done.stderr  # (loaded from the cache)
    done = _cli("solve", str(DEFAULT_ASF), "--goals", str(goals), "--json", "--engine", "numpy")
    assert [r["engine"] for r in json.loads(done.stdout)] == ["numpy", "numpy"]
    mocap = REPO.parent / "shared" / "mocap"
    if not (mocap / "07-walk.asf").is_file():
        pytest.skip("real mocap files absent: the edit half needs the walk")
    done = _cli("edit", str(mocap / "07-walk.asf"), "--motion", str(mocap / "07_05-walk.amc"),
                "--detect-plants", "lfoot,rfoot", "--out", str(tmp_path / "out.amc"), "--json")
    assert done.returncode in (0, 1), done.stderr
    assert json.loads(done.stdout)["engine"] == "compiled"


def test_the_module_warms_the_cache(warm_kernels):
    """``python -m ikviewer.ik.compiled`` on a warm cache: loads, says so, exit 0."""
    done = subprocess.run([sys.executable, "-m", "ikviewer.ik.compiled"], capture_output=True,
                          text=True, timeout=300, check=False,
                          env={**os.environ, "PYTHONPATH": str(REPO),
                               "IKVIEWER_COMPILED": "1"})
    assert done.returncode == 0, done.stderr
    assert "load from the cache" in done.stdout


_CALLER = """from numba import njit
from callee import g

@njit(cache=True)
def f():
    return g() + 0
"""


def _in_folder(folder: Path, cache: Path | None, code: str) -> str:
    """`code`'s output in a child Python in `folder`, numba caching under `cache` (None:
    numba's own choice, beside the source)."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(folder), str(REPO)]))
    env.pop("NUMBA_CACHE_DIR", None)
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = str(cache)
    done = subprocess.run([sys.executable, "-c", code], cwd=folder, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def test_forgetting_the_cache_renews_code_compiled_in_from_another_source(tmp_path):
    """numba stamps a cache entry with its own file's content: a caller cached with a
    callee from another file keeps the old callee after that file changes (shown first, with
    real numba), until `forget_cached_kernels` removes the caller's entries."""
    folder, cache = tmp_path / "src", tmp_path / "cache"
    folder.mkdir()
    (folder / "caller.py").write_text(_CALLER)
    callee = folder / "callee.py"
    callee.write_text("from numba import njit\n\n@njit\ndef g():\n    return 1\n")
    run = "import caller; print(caller.f())"
    assert _in_folder(folder, cache, run) == "1"
    callee.write_text("from numba import njit\n\n@njit\ndef g():\n    return 2\n")
    assert _in_folder(folder, cache, run) == "1"  # (numba's stale entry: why the rule exists)
    forget = ("from pathlib import Path; from ikviewer.ik.compiled import choice; "
              "print(choice.forget_cached_kernels(Path('.'), ('caller.py', 'callee.py')))")
    assert int(_in_folder(folder, cache, forget)) >= 2  # (the index and the code)
    assert _in_folder(folder, cache, run) == "2"
    assert _in_folder(folder, cache, forget).strip() == "2"  # (the new entry, again)


def test_forgetting_the_cache_leaves_the_caches_numba_does_not_use_now(tmp_path):
    """A cold load under a NUMBA_CACHE_DIR forgets the entries there only: the cache beside
    the source keeps its entries, which its own marker says are warm (before, they went too,
    and the next load beside the source compiled in one process while its marker said warm)."""
    folder, cache = tmp_path / "src", tmp_path / "cache"
    folder.mkdir()
    (folder / "caller.py").write_text(_CALLER)
    (folder / "callee.py").write_text("from numba import njit\n\n@njit\ndef g():\n    return 1\n")
    run = "import caller; print(caller.f())"
    assert _in_folder(folder, None, run) == "1"
    assert _in_folder(folder, cache, run) == "1"
    beside = sorted(path.name for path in (folder / "__pycache__").glob("caller.*.nb[ic]"))
    assert beside  # (numba cached beside the source)
    forget = ("from pathlib import Path; from ikviewer.ik.compiled import choice; "
              "print(choice.forget_cached_kernels(Path('.'), ('caller.py',)))")
    assert int(_in_folder(folder, cache, forget)) >= 2  # (NUMBA_CACHE_DIR's index and code)
    assert sorted(path.name for path in (folder / "__pycache__").glob("caller.*.nb[ic]")) == beside
    assert not list(cache.rglob("caller.*.nb[ic]"))
    assert int(_in_folder(folder, None, forget)) == len(beside)
