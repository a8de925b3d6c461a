"""Tests for ikviewer.edit.plants: detection on the real walk (sloping floor, glitched start)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import mocap_file

from ikviewer.edit.plants import DetectParams, contact_rows, detect_plants, skeleton_size
from ikviewer.errors import UsageError
from ikviewer.formats.clips import Clip
from ikviewer.kinematics.fk import forward_kinematics_batch


def _walk() -> Clip:
    return Clip.open(mocap_file("07-walk.asf"), mocap_file("07_05-walk.amc"))


def test_walk_plants_alternate_three_per_foot_on_the_sloping_floor() -> None:
    """07_05-walk: three stances per foot, found on a floor that rises along the clip."""
    clip = _walk()
    plants = detect_plants(clip, ["lfoot", "rfoot"])
    by_bone = {b: [p for p in plants if p.bone == b] for b in ("lfoot", "rfoot")}
    assert [len(v) for v in by_bone.values()] == [3, 3]
    fk = forward_kinematics_batch(clip.skeleton, clip.original)
    size = skeleton_size(clip.skeleton)
    for name, found in by_bone.items():
        tips = fk.end_world[:, clip.skeleton.index(name)]
        heights = [tips[clip.index(p.first):clip.index(p.last) + 1, 1].mean() for p in found]
        assert heights[-1] - heights[0] > 0.7  # the stance rises about 1 unit
        for p in found:
            rest = tips[clip.index(p.first):clip.index(p.last) + 1]
            middle = tips[(clip.index(p.first) + clip.index(p.last)) // 2]
            assert np.linalg.norm(rest - middle, axis=1).max() < 0.02 * size  # resting
            assert p.last - p.first + 1 >= 12
        for a, b in zip(found, found[1:], strict=False):  # a step between two stances
            step = tips[clip.index(b.first)] - tips[clip.index(a.last)]
            assert np.linalg.norm(step) > 0.5 * size
    # One global minimum (the glitched -0.7 of frame 1) would miss the later, higher stances.
    glitch_floor = fk.end_world[:, clip.skeleton.index("rfoot"), 1].min()
    assert glitch_floor < -0.5
    assert by_bone["rfoot"][-1].first > 300


def test_glitched_first_frames_do_not_join_a_plant() -> None:
    """Frames 1-7 (right foot at zero, then a 21-degree jump) are not merged into a plant."""
    clip = _walk()
    runs = contact_rows(clip, "rfoot")
    first_plant = runs[0]
    assert first_plant[0] >= 7  # starts after the jump between frames 7 and 8


def test_plants_of_one_bone_never_share_a_frame() -> None:
    """Blends are shortened so consecutive plants of one bone do not overlap."""
    clip = Clip.open(mocap_file("131_01.bvh"))
    plants = detect_plants(clip, ["LeftToe", "RightToe"])
    for bone in ("LeftToe", "RightToe"):
        own = [p for p in plants if p.bone == bone]
        for a, b in zip(own, own[1:], strict=False):
            assert a.last + a.blend < b.first - b.blend + 1


def test_thresholds_override_the_scaled_defaults() -> None:
    """A zero speed limit finds nothing; an unknown bone is a usage error."""
    clip = _walk()
    assert detect_plants(clip, ["lfoot"], DetectParams(speed=0.0)) == ()
    with pytest.raises(UsageError, match="no bone named 'lfot'"):
        detect_plants(clip, ["lfot"])
