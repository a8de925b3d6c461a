"""Tests for ikviewer.edit.session: commands re-derive the clip, undo/redo bit for bit,
drags as one entry, saving, and a killed process leaving a recovery file that restores."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO_ROOT, mocap_file

from ikviewer.edit.commands import (
    add_key,
    add_plant,
    add_plants,
    remove_plant,
    replace_key,
    replace_plant,
)
from ikviewer.edit.data import Edit, Key, KeyGoal, Plant
from ikviewer.edit.derive import derive
from ikviewer.edit.plants import detect_plants
from ikviewer.edit.recovery import Recovery
from ikviewer.edit.session import EditSession
from ikviewer.errors import UsageError
from ikviewer.formats.clips import Clip
from ikviewer.kinematics.fk import forward_kinematics_batch


def _session(tmp_path: Path) -> EditSession:
    clip = Clip.open(mocap_file("07-walk.asf"), mocap_file("07_05-walk.amc"))
    recovery = Recovery(clip.source.inputs, tmp_path / "out.amc", interval_s=0.0)
    return EditSession(clip, out=tmp_path / "out.amc", recovery=recovery)


def _hand_key(session: EditSession, frame: int, offset: tuple[float, float, float]) -> Key:
    clip = session.clip
    tip = session.original_fk.end_world[clip.index(frame), clip.skeleton.index("rhand")]
    return Key(frame, 20, 20, (KeyGoal("rhand", position=tuple(tip + np.array(offset))),))


def test_commands_derive_the_clip_and_undo_redo_restore_it_bit_for_bit(tmp_path: Path) -> None:
    """Add a key, drag it, add plants, remove one; undo all gives the original exactly."""
    session = _session(tmp_path)
    snapshots = [session.clip.values.copy()]
    session.do(add_key(session.edit, _hand_key(session, 200, (1.0, 1.0, 0.0))))
    snapshots.append(session.clip.values.copy())
    for x in np.linspace(1.0, 3.0, 6):
        moved = _hand_key(session, 200, (x, 1.0, 0.5))
        session.do(replace_key(session.edit, 0, moved), merge="drag key 0")
    session.end_drag()
    snapshots.append(session.clip.values.copy())
    session.do(add_plants(session.edit, detect_plants(session.clip, ["lfoot", "rfoot"])))
    snapshots.append(session.clip.values.copy())
    session.do(remove_plant(session.edit, 1))
    snapshots.append(session.clip.values.copy())
    assert session.dirty and session.report is not None
    assert not np.array_equal(snapshots[1], snapshots[2])
    for expected in reversed(snapshots[:-1]):
        assert session.undo()
        assert np.array_equal(session.clip.values, expected)
    assert session.edit == Edit() and not session.undo()
    assert np.array_equal(session.clip.values, session.clip.original)
    for expected in snapshots[1:]:
        assert session.redo()
        assert np.array_equal(session.clip.values, expected)


def test_incremental_re_solves_match_a_fresh_derivation(tmp_path: Path) -> None:
    """After a series of commands the clip equals derive(edit) from scratch within epsilon."""
    session = _session(tmp_path)
    session.do(add_plant(session.edit, Plant("lfoot", 60, 120, 10)))
    session.do(add_key(session.edit, _hand_key(session, 100, (0.0, 2.0, 1.0))))
    session.do(replace_key(session.edit, 0, replace(session.edit.keys[0], frame=110)))
    session.do(replace_key(session.edit, 0, replace(session.edit.keys[0], after=40)))
    fresh = derive(session.clip, session.edit)
    skeleton = session.clip.skeleton
    tips = [forward_kinematics_batch(skeleton, v).end_world
            for v in (session.clip.values, fresh.values)]
    assert np.linalg.norm(tips[0] - tips[1], axis=-1).max() <= 2e-3
    untouched = np.setdiff1d(np.arange(session.clip.n_frames), fresh.solved_rows)
    assert np.array_equal(session.clip.values[untouched], session.clip.original[untouched])


def test_a_bad_command_changes_nothing(tmp_path: Path) -> None:
    """A contradictory plant is refused with a message; edit, clip and history stay."""
    session = _session(tmp_path)
    session.do(add_plant(session.edit, Plant("lfoot", 60, 120, 10)))
    before = session.clip.values.copy()
    with pytest.raises(UsageError, match="plant 1: contradicts plant 0"):
        session.do(add_plant(session.edit, Plant("lfoot", 100, 130, 10)))
    assert len(session.edit.plants) == 1
    assert np.array_equal(session.clip.values, before)
    assert session.undo() and not session.history.can_undo


def test_save_writes_the_clip_and_drops_the_recovery(tmp_path: Path) -> None:
    """Saving clears dirty, removes the recovery file; the AMC reads back as the clip."""
    session = _session(tmp_path)
    session.do(add_plant(session.edit, Plant("rfoot", 150, 230, 10)))
    assert session.recovery is not None and session.recovery.path.is_file()
    written = session.save()
    assert not session.dirty and not session.recovery.path.exists()
    back = Clip.open(mocap_file("07-walk.asf"), written)
    assert np.allclose(back.original, session.clip.values, rtol=1e-12, atol=1e-12)
    assert np.array_equal(back.frame_numbers, session.clip.frame_numbers)


CHILD = """
import sys, time
sys.path.insert(0, {repo!r})
from ikviewer.edit.commands import add_key, add_plant
from ikviewer.edit.data import Key, KeyGoal, Plant
from ikviewer.edit.session import EditSession
session = EditSession.open({asf!r}, {amc!r}, out={out!r})
session.do(add_plant(session.edit, Plant("lfoot", 60, 120, 10)))
tip = session.original_fk.end_world[199, session.clip.skeleton.index("rhand")]
session.do(add_key(session.edit, Key(200, 20, 20, (KeyGoal("rhand",
           position=tuple(float(v) for v in tip + 1.0)),))))
while session.recovery.pending:
    time.sleep(0.05)
    session.tick()
print("ready", flush=True)
time.sleep(60)
"""


def test_a_killed_process_leaves_a_recovery_file_that_restores_the_edit(tmp_path: Path) -> None:
    """Kill -9 after two commands; reopening the same files offers the edit; restoring it
    gives the same clip as deriving that edit."""
    asf, amc = mocap_file("07-walk.asf"), mocap_file("07_05-walk.amc")
    out = tmp_path / "out.amc"
    script = CHILD.format(repo=str(REPO_ROOT), asf=str(asf), amc=str(amc), out=str(out))
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path / "cache"))
    child = subprocess.Popen([sys.executable, "-c", textwrap.dedent(script)],
                             stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert child.stdout is not None
        assert child.stdout.readline().strip() == "ready"
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=30)
    assert child.returncode == -signal.SIGKILL
    assert not out.exists()
    again = EditSession.open(asf, amc, out=out)
    assert again.recovered is not None
    assert [p.bone for p in again.recovered.plants] == ["lfoot"]
    assert again.recovered.keys[0].frame == 200
    assert np.array_equal(again.clip.values, again.clip.original)  # nothing applied yet
    recovered = again.recovered
    again.restore_recovered()
    assert again.edit == recovered and again.recovered is None
    fresh = derive(again.clip, again.edit)
    assert np.allclose(again.clip.values, fresh.values, atol=1e-9)
    assert again.undo() and again.edit == Edit()


def test_recovery_writes_are_throttled_in_a_session(tmp_path: Path) -> None:
    """With a 2-second interval a burst of commands writes once; tick() writes the rest."""
    clip = Clip.open(mocap_file("07-walk.asf"), mocap_file("07_05-walk.amc"))
    now = [0.0]
    recovery = Recovery(clip.source.inputs, tmp_path / "o.amc", interval_s=2.0,
                        now=lambda: now[0])
    session = EditSession(clip, recovery=recovery)
    session.do(add_plant(session.edit, Plant("lfoot", 60, 90, 5)))
    for first in (62, 64):
        moved = replace(session.edit.plants[0], first=first, last=first + 30)
        session.do(replace_plant(session.edit, 0, moved))
    assert recovery.pending
    assert recovery.load() == Edit(plants=(Plant("lfoot", 60, 90, 5),))
    now[0] = 2.5
    assert session.tick() and not recovery.pending
    assert recovery.load() == session.edit
