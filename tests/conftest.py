"""Shared fixtures: paths to the real motion-capture files beside the repository, the default
skeleton, and the solve caches emptied around a test."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from pathlib import Path

import pytest

# The suite tests the numpy engine, and viewers started by the tests do not compile the
# numba kernels in the background; tests/test_compiled.py switches them on for itself.
os.environ.setdefault("IKVIEWER_COMPILED", "0")
if os.environ.get("IKVIEWER_TEST_COMPILED") == "1":  # the whole suite on the compiled engine
    os.environ["IKVIEWER_COMPILED"] = "1"
    from ikviewer.ik import compiled as _compiled

    assert _compiled.enable(), _compiled.status()

# Recovery files (ikviewer/edit/recovery.py) of the viewers and edit sessions the tests start
# go to a folder of the test run's own, never into the user's ~/.cache, where a test's could
# take the place of the user's recovery of the same clip. Tests that look at recovery set
# their own folder as well.
_TEST_CACHE = tempfile.mkdtemp(prefix="ikviewer-tests-cache-")
os.environ["XDG_CACHE_HOME"] = _TEST_CACHE
atexit.register(shutil.rmtree, _TEST_CACHE, True)



@pytest.fixture(autouse=True)
def _engine_switch_kept():
    """Every test starts on the run's engine: a test (or a command it runs in process) that
    switches the compiled path on or off and leaves it so does not change the engine of the
    tests after it (with IKVIEWER_TEST_COMPILED=1 they would silently run numpy)."""
    from ikviewer.ik import compiled  # noqa: PLC0415 (after the engine switch above)

    was_on = compiled.is_enabled()
    yield
    if compiled.is_enabled() != was_on:
        compiled.enable(was_on)


REPO_ROOT = Path(__file__).resolve().parents[1]
MOCAP_DIR = REPO_ROOT.parent / "shared" / "mocap"
WILD_DIR = REPO_ROOT.parent / "shared" / "wild"  # the real-file corpus (its README.md)
WILD_IN_REPO = REPO_ROOT / "tests" / "data" / "wild"  # the corpus files allowed in the repo


def mocap_file(name: str) -> Path:
    """Path of a file in ../shared/mocap, skipping the test cleanly when it is absent."""
    path = MOCAP_DIR / name
    if not path.is_file():
        pytest.skip(f"real mocap file not available: {path} (../shared/mocap is absent)")
    return path


@pytest.fixture
def mocap() -> type:
    """Access to the real files: ``mocap.file("02.asf")`` (skips when absent)."""

    class _Mocap:
        dir = MOCAP_DIR
        file = staticmethod(mocap_file)

    return _Mocap


def wild_file(relpath: str) -> Path:
    """Path of a corpus file (``"bandai/dataset-1_walk_normal_001.bvh"``) in ../shared/wild.

    Skips the test cleanly when the corpus is absent. The files kept in the repository
    (tests/data/wild/, named there without a folder) are found even without the corpus.
    """
    path = WILD_DIR / relpath
    if path.is_file():
        return path
    in_repo = WILD_IN_REPO / relpath
    if in_repo.is_file():
        return in_repo
    pytest.skip(f"real-file corpus file not available: {path} (../shared/wild is absent)")


def wild_files(pattern: str = "*.bvh") -> list[Path]:
    """Every corpus file matching `pattern` under ../shared/wild, sorted (empty when absent)."""
    if not WILD_DIR.is_dir():
        return []
    return sorted(path for path in WILD_DIR.rglob(pattern) if path.is_file())


@pytest.fixture
def wild() -> type:
    """The real-file corpus: ``wild.file("xia/neutral_01_000.bvh")`` (skips when absent),
    ``wild.files()`` (every BVH; skips when the corpus is absent), ``wild.in_repo()`` (the
    licence-allowed copies in tests/data/wild, always there)."""

    class _Wild:
        dir = WILD_DIR
        file = staticmethod(wild_file)

        @staticmethod
        def files(pattern: str = "*.bvh") -> list[Path]:
            found = wild_files(pattern)
            if not found:
                pytest.skip(f"real-file corpus not available: {WILD_DIR} is absent or empty")
            return found

        @staticmethod
        def in_repo(pattern: str = "*.bvh") -> list[Path]:
            return sorted(WILD_IN_REPO.glob(pattern))

    return _Wild


@pytest.fixture(scope="session")
def skeleton():
    """The default ASF's skeleton (assets/default.asf; a Skeleton is immutable: one for the
    session)."""
    from ik_testing import DEFAULT_ASF  # noqa: PLC0415 (after the engine switch above)

    from ikviewer.formats import load  # noqa: PLC0415

    return load(DEFAULT_ASF).skeleton


@pytest.fixture
def fresh_cache():
    """`solve`'s and `solve_batch`'s kept set-ups forgotten before and after the test."""
    from ikviewer.ik import driver  # noqa: PLC0415

    driver.clear_solve_cache()
    yield
    driver.clear_solve_cache()
