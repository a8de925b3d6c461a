"""Shared fixtures: paths to the real motion-capture files beside the repository."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

# The suite tests the numpy engine, and viewers started by the tests do not compile the
# numba kernels in the background; tests/test_compiled.py switches them on for itself.
os.environ.setdefault("IKVIEWER_COMPILED", "0")
if os.environ.get("IKVIEWER_TEST_COMPILED") == "1":  # the whole suite on the compiled engine
    os.environ["IKVIEWER_COMPILED"] = "1"
    from ikviewer.ik import compiled as _compiled

    assert _compiled.enable(), _compiled.status()

REPO_ROOT = Path(__file__).resolve().parents[1]
MOCAP_DIR = REPO_ROOT.parent / "shared" / "mocap"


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
