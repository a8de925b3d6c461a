"""Tests for ikviewer.edit.plants: real walks at every rate, units and up axis; glitches."""

from __future__ import annotations

import numpy as np
import pytest
from clip_variants import resampled, scaled, turned, with_joint_translations
from conftest import mocap_file, wild_file
from contact_labels import label_contacts

from ikviewer.edit.data import Edit
from ikviewer.edit.derive import derive
from ikviewer.edit.plants import (
    DetectParams,
    contact_rows,
    detect,
    detect_plants,
    glitch_rows,
    turn_speed_deg,
)
from ikviewer.edit.resolve import resolve
from ikviewer.errors import UsageError
from ikviewer.formats.clips import Clip
from ikviewer.kinematics.fk import forward_kinematics_batch

FEET = ["lfoot", "rfoot"]


def _walk() -> Clip:
    return Clip.open(mocap_file("07-walk.asf"), mocap_file("07_05-walk.amc"))


def _walk_02() -> Clip:
    return Clip.open(mocap_file("02.asf"), mocap_file("02_01.amc"))


def _planted(clip: Clip, plants, bone: str) -> np.ndarray:
    mask = np.zeros(clip.n_frames, dtype=bool)
    for p in plants:
        if p.bone == bone:
            mask[clip.index(p.first):clip.index(p.last) + 1] = True
    return mask


def _seconds(clip: Clip, plants) -> list[tuple[str, float, float]]:
    """Each plant as (bone, start, end) in seconds from the clip's first frame."""
    dt = clip.frame_time_s
    return [(p.bone, clip.index(p.first) * dt, clip.index(p.last) * dt) for p in plants]


def test_walk_plants_stand_on_the_sloping_floor() -> None:
    """07_05-walk: three stances of the left foot on a floor that rises along the clip."""
    clip = _walk()
    found = detect(clip, FEET)
    assert (found.figure.up_axis, found.figure.source) == ("y", "motion")
    size = found.figure.height_units
    left = [p for p in found.plants if p.bone == "lfoot"]
    assert len(left) == 3
    fk = forward_kinematics_batch(clip.skeleton, clip.original)
    tips = fk.end_world[:, clip.skeleton.index("lfoot")]
    heights = [tips[clip.index(p.first):clip.index(p.last) + 1, 1].mean() for p in left]
    assert heights[-1] - heights[0] > 0.7  # the stance rises about 1 unit
    for p in left:
        rest = tips[clip.index(p.first):clip.index(p.last) + 1]
        middle = tips[(clip.index(p.first) + clip.index(p.last)) // 2]
        assert np.linalg.norm(rest - middle, axis=1).max() <= 0.02 * size + 1e-12
        assert p.last - p.first + 1 >= 60  # half a second or more
    assert "up y (motion)" in found.describe()


def test_stance_is_covered_through_the_heel_lift() -> None:
    """The left stance ending at frame 148 is planted past frame 128 (the old detector's end)."""
    clip = _walk()
    first = [p for p in detect_plants(clip, FEET) if p.bone == "lfoot"][0]
    assert first.first <= 45 and first.last >= 135


@pytest.mark.parametrize("step", [2, 4, 5])
def test_same_plants_at_every_frame_rate(step: int) -> None:
    """Every 2nd/4th/5th frame (60/30/24 fps): the same plants, ends within 0.05 s."""
    clip = _walk_02()
    fast = _seconds(clip, detect_plants(clip, FEET))
    slow_clip = resampled(clip, step)
    slow = _seconds(slow_clip, detect_plants(slow_clip, FEET))
    assert [b for b, _, _ in slow] == [b for b, _, _ in fast]
    for (_, a0, b0), (_, a1, b1) in zip(fast, slow, strict=True):
        assert abs(a0 - a1) <= 0.05 and abs(b0 - b1) <= 0.05


def test_z_up_and_other_units_give_the_same_plants() -> None:
    """The walk turned Z-up and in millimetres: the same plants, frame for frame."""
    clip = _walk_02()
    plants = detect_plants(clip, FEET)
    z_found = detect(turned(clip), FEET)
    assert z_found.figure.up_axis == "z"
    assert z_found.plants == plants
    assert detect_plants(scaled(clip, 1000.0), FEET) == plants
    assert detect_plants(scaled(clip, 0.01), FEET) == plants


def test_up_override_is_used_and_reported() -> None:
    """up="z" on the Y-up walk: the override is reported and the floor is judged along z."""
    clip = _walk_02()
    found = detect(clip, FEET, DetectParams(up="z"))
    assert (found.figure.up_axis, found.figure.source) == ("z", "override")
    assert found.plants != detect_plants(clip, FEET)
    with pytest.raises(UsageError, match="--up: expected y or z, got 'x'"):
        detect(clip, FEET, DetectParams(up="x"))


def test_euler_wrap_around_is_no_glitch() -> None:
    """Adding 360 degrees to a knee angle over some frames changes neither glitches nor plants."""
    clip = _walk()
    knee = int(clip.skeleton.dof_start[clip.skeleton.index("ltibia")])
    wrapped = np.array(clip.original)
    wrapped[200:260, knee] += 2 * np.pi
    other = Clip(clip.skeleton, wrapped, clip.frame_numbers, clip.frame_time_s)
    raw_step = np.degrees(np.abs(np.diff(wrapped[:, knee]))).max()
    assert raw_step > 350  # what the old per-DOF check called a glitch
    assert np.array_equal(glitch_rows(other, "lfoot"), glitch_rows(clip, "lfoot"))
    assert detect_plants(other, FEET) == detect_plants(clip, FEET)


def test_real_walks_and_runs_have_no_glitch() -> None:
    """No joint of a leg jumps in clean real walks and runs, at 120, 60, 30 and 24 fps."""
    for clip, feet in [(_walk_02(), FEET),
                       (Clip.open(wild_file("games105_walk60.bvh")), ["lAnkle", "rAnkle"])]:
        for step in (1, 2, 4, 5):
            copy = resampled(clip, step) if step > 1 else clip
            found = detect(copy, feet)
            assert found.glitches == {foot: () for foot in feet}, (step, found.glitches)


def test_a_jump_in_the_capture_splits_the_plant_clear_of_it() -> None:
    """A one-frame 25-degree knee spike mid-stance: two plants, no window holds the spike."""
    clip = _walk_02()
    base = [p for p in detect_plants(clip, FEET) if p.bone == "lfoot"]
    stance = max(base, key=lambda p: p.last - p.first)
    row = (clip.index(stance.first) + clip.index(stance.last)) // 2
    knee = int(clip.skeleton.dof_start[clip.skeleton.index("ltibia")])
    spiked = np.array(clip.original)
    spiked[row + 1, knee] += np.radians(25.0)
    other = Clip(clip.skeleton, spiked, clip.frame_numbers, clip.frame_time_s)
    speed = turn_speed_deg(clip.skeleton, spiked, clip.skeleton.index("ltibia"),
                           clip.frame_time_s)
    assert speed[row] > 2000 and speed[row + 1] > 2000
    assert {row, row + 1} <= set(glitch_rows(other, "lfoot").tolist())
    found = detect(other, FEET)
    assert clip.frame_numbers[row] in found.glitches["lfoot"]
    plants = [p for p in found.plants if p.bone == "lfoot"]
    for act in resolve(Edit(plants=tuple(plants)), other).plants:
        for r in (row, row + 1):
            assert not (r in act.rows and r + 1 in act.rows)
    around = [p for p in plants if stance.first <= p.first and p.last <= stance.last]
    assert len(around) == 2  # the stance's plant, split in two
    blend = found.thresholds.blend
    assert clip.index(around[0].last) >= row - 2 * blend
    assert clip.index(around[1].first) <= row + 2 + 2 * blend


def test_blends_stay_inside_the_clip_and_apart() -> None:
    """No window is cut at the clip's ends; plants of one bone never share a frame."""
    for clip, feet in [(_walk(), FEET), (Clip.open(mocap_file("131_01.bvh")),
                                         ["LeftToe", "RightToe"])]:
        plants = detect_plants(clip, feet)
        resolved = resolve(Edit(plants=plants), clip)
        for plant, act in zip(plants, resolved.plants, strict=True):
            a, b = act.span
            assert a == 0 or a - plant.blend + 1 >= 0
            assert b == clip.n_frames - 1 or b + plant.blend - 1 <= clip.n_frames - 1
        for bone in feet:
            own = [p for p in plants if p.bone == bone]
            for x, y in zip(own, own[1:], strict=False):
                assert x.last + x.blend < y.first - y.blend + 1


def test_recall_and_precision_against_independent_labels() -> None:
    """Against the labeller of tests/contact_labels.py: recall >= 60%, precision >= 90%."""
    clip = _walk()
    for copy, up in [(clip, 1), (resampled(clip, 4), 1), (turned(clip), 2)]:
        plants = detect_plants(copy, FEET)
        labels = label_contacts(copy, FEET, up)
        for foot in FEET:
            planted, truth = _planted(copy, plants, foot), labels.by_bone[foot]
            both = (planted & truth).sum()
            assert both / truth.sum() >= 0.6
            assert both / planted.sum() >= 0.9


def test_plants_never_move_a_joint_translation() -> None:
    """Six channels on every joint: plants hold, translations stay bit-equal, no bone stretches."""
    clip = with_joint_translations(Clip.open(mocap_file("131_01.bvh")))
    skeleton = clip.skeleton
    plants = detect_plants(clip, ["LeftAnkle", "RightAnkle"])
    derived = derive(clip, Edit(plants=plants))
    assert derived.plants and all(p.max_drift <= 1e-3 for p in derived.plants)
    translation = ~skeleton.rotation_mask()
    assert translation.sum() > 80
    assert np.array_equal(derived.values[:, translation], clip.original[:, translation])
    before = forward_kinematics_batch(skeleton, clip.original)
    after = forward_kinematics_batch(skeleton, derived.values)
    length = lambda fk: np.linalg.norm(fk.end_world - fk.start_world, axis=-1)  # noqa: E731
    np.testing.assert_allclose(length(after), length(before), atol=1e-9)


def test_contact_rows_follow_the_speed_and_height_limits() -> None:
    """A zero speed limit finds nothing; an unknown bone is a usage error."""
    clip = _walk()
    assert contact_rows(clip, "lfoot", DetectParams(speed=0.0)) == []
    assert detect_plants(clip, ["lfoot"], DetectParams(speed=0.0)) == ()
    with pytest.raises(UsageError, match="no bone named 'lfot'"):
        detect_plants(clip, ["lfot"])


def test_bandai_walk_plants_hold_and_keep_every_channel_length() -> None:
    """Bandai-Namco's 30 fps walk (six channels on every joint): plants found and held, every
    position channel bit-equal, no bone stretched, no step grown past the bound."""
    clip = Clip.open(wild_file("bandai/dataset-1_walk_normal_001.bvh"))
    found = detect(clip, ["Foot_L", "Foot_R"])
    assert found.figure.up_axis == "y" and 120 < found.figure.height_units < 150
    assert len(found.plants) >= 10 and not any(found.glitches.values())
    derived = derive(clip, Edit(plants=found.plants))
    assert all(p.max_drift <= 1e-3 for p in derived.plants)
    assert derived.max_step_growth_deg <= 5.0
    translation = ~clip.skeleton.rotation_mask()
    assert np.array_equal(derived.values[:, translation], clip.original[:, translation])
    before = forward_kinematics_batch(clip.skeleton, clip.original)
    after = forward_kinematics_batch(clip.skeleton, derived.values)
    np.testing.assert_allclose(np.linalg.norm(after.end_world - after.start_world, axis=-1),
                               np.linalg.norm(before.end_world - before.start_world, axis=-1),
                               atol=1e-9)
