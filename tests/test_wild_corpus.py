"""The real-file corpus (../shared/wild and tests/data/wild): every file opens cleanly."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from conftest import WILD_DIR, WILD_IN_REPO, wild_files

from ikviewer.formats.bvh import read_bvh

CORPUS = wild_files() + sorted(WILD_IN_REPO.glob("*.bvh"))


def _label(path: Path) -> str:
    root = WILD_DIR if path.is_relative_to(WILD_DIR) else WILD_IN_REPO.parent
    return str(path.relative_to(root))


def _declared_frames(path: Path) -> int:
    match = re.search(r"^\s*Frames:\s*(\d+)", path.read_text(), re.MULTILINE)
    assert match, f"{path} has no Frames: line"
    return int(match.group(1))


def test_repo_copies_present() -> None:
    """The licence-allowed copies are in the repository, so some real files always run."""
    names = {path.name for path in WILD_IN_REPO.glob("*.bvh")}
    assert {"games105_walk60.bvh", "games105_run_forward.bvh", "opencollar_bend_1.bvh"} <= names


@pytest.mark.parametrize("path", CORPUS, ids=_label)
def test_corpus_file_opens(path: Path) -> None:
    """Each real file loads with every declared frame, finite values and a positive rate."""
    loaded = read_bvh(path)
    values = loaded.motion.frames
    assert values.shape[0] == _declared_frames(path)
    assert values.shape[1] == loaded.skeleton.n_dofs
    assert np.isfinite(values).all()
    assert loaded.motion.frame_time_s > 0
