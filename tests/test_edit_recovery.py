"""Tests for ikviewer.edit.recovery: throttled writes, restore for the same files only."""

from __future__ import annotations

from pathlib import Path

from ikviewer.edit.data import Edit, Plant
from ikviewer.edit.recovery import Recovery

EDIT = Edit(plants=(Plant("lfoot", 5, 9),))


class FakeTime:
    """A time source the test moves by hand."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _inputs(tmp_path: Path) -> tuple[Path, Path]:
    asf, amc = tmp_path / "a.asf", tmp_path / "a.amc"
    asf.write_text("skeleton")
    amc.write_text("motion")
    return asf, amc


def test_writes_at_most_every_interval(tmp_path: Path) -> None:
    """The first change is written at once, the next only when the interval has passed."""
    now = FakeTime()
    recovery = Recovery(_inputs(tmp_path), tmp_path / "out.amc", interval_s=2.0, now=now)
    assert recovery.note(EDIT)
    assert recovery.path == tmp_path / ".out.amc.ikviewer-recovery.json"
    later = Edit(plants=(Plant("lfoot", 5, 12),))
    now.t = 1.0
    assert not recovery.note(later) and recovery.pending
    assert recovery.load() == EDIT
    now.t = 2.5
    assert recovery.tick() and not recovery.pending
    assert recovery.load() == later


def test_restore_only_for_the_same_unchanged_inputs(tmp_path: Path) -> None:
    """Another session on the same files finds it; a changed input is not offered."""
    inputs = _inputs(tmp_path)
    Recovery(inputs, cache_dir=tmp_path / "cache").note(EDIT)
    again = Recovery(inputs, cache_dir=tmp_path / "cache")
    assert again.load() == EDIT
    inputs[1].write_text("another motion")
    assert Recovery(inputs, cache_dir=tmp_path / "cache").load() is None


def test_discard_removes_the_file(tmp_path: Path) -> None:
    """After a save the recovery file is gone."""
    recovery = Recovery(_inputs(tmp_path), cache_dir=tmp_path / "cache")
    recovery.note(EDIT)
    assert recovery.path.is_file()
    recovery.discard()
    assert not recovery.path.exists() and recovery.load() is None


def test_a_damaged_file_is_ignored(tmp_path: Path) -> None:
    """A half-written or foreign file is not offered."""
    recovery = Recovery(_inputs(tmp_path), cache_dir=tmp_path / "cache")
    recovery.path.parent.mkdir(parents=True)
    recovery.path.write_text("{not json")
    assert recovery.load() is None
