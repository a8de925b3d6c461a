"""Tests of the viewer's "Detect foot plants": it says the figure it judged with, and obeys
``view --up``."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import mocap_file
from test_actions import make_state

from ikviewer.cli import build_parser
from ikviewer.viewer import actions
from ikviewer.viewer.document import Document

pytest.importorskip("imgui_bundle")


def _state(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, up: str | None = None):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    document = Document.open(mocap_file("07-walk.asf"), motion=mocap_file("07_05-walk.amc"),
                             up=up)
    return make_state(document)


def test_detect_says_the_measured_figure(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The message names the up axis measured from the motion and the height used."""
    state = _state(tmp_path, monkeypatch)
    assert actions.detect_foot_plants(state)
    assert "up y (motion), height 27.13" in state.ui.info_message
    assert len(state.session.clip_edit.edit.plants) >= 6


def test_view_up_overrides_the_axis(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``view --up z`` reaches the document; detection then judges along z and says so."""
    assert build_parser().parse_args(["view", "--up", "z"]).up == "z"
    assert build_parser().parse_args(["view"]).up is None
    state = _state(tmp_path, monkeypatch, up="z")
    actions.detect_foot_plants(state)
    assert "up z (override)" in state.ui.info_message
