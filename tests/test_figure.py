"""Tests for ikviewer.kinematics.figure: up axis, height and floor measured from the motion."""

from __future__ import annotations

import numpy as np
import pytest
from clip_variants import Y_TO_Z, resampled, scaled, turned
from conftest import mocap_file

from ikviewer.errors import UsageError
from ikviewer.formats.clips import Clip
from ikviewer.kinematics.figure import UpAxis, body_points, measure_figure, measure_points
from ikviewer.kinematics.fk import forward_kinematics_batch


def _walk() -> Clip:
    return Clip.open(mocap_file("07-walk.asf"), mocap_file("07_05-walk.amc"))


def _bvh_walk() -> Clip:
    return Clip.open(mocap_file("131_01.bvh"))


def _fk(clip: Clip):
    return forward_kinematics_batch(clip.skeleton, clip.original)


def test_walk_is_y_up_and_its_height_is_head_over_toes() -> None:
    """07_05: Y up, height near the head's tip over the lowest toe, floor near the toes."""
    clip = _walk()
    figure = measure_figure(clip.skeleton, clip.original)
    assert (figure.up_axis, figure.source, figure.frames) == ("y", "motion", 517)
    fk = _fk(clip)
    s = clip.skeleton
    head = fk.end_world[:, s.index("head"), 1]
    toes = np.minimum(fk.end_world[:, s.index("ltoes"), 1], fk.end_world[:, s.index("rtoes"), 1])
    assert figure.height_units == pytest.approx(np.median(head - toes), rel=0.08)
    assert figure.floor == pytest.approx(np.median(toes), abs=0.03 * figure.height_units)
    assert "extent" in figure.evidence


def test_turned_copy_is_z_up_with_the_same_height_and_floor() -> None:
    """The walk turned to Z-up: its points are the turned original's, and it measures Z up."""
    clip = _bvh_walk()
    z_clip = turned(clip)
    np.testing.assert_allclose(body_points(_fk(z_clip)), body_points(_fk(clip)) @ Y_TO_Z.T,
                               atol=1e-9)
    y_figure = measure_figure(clip.skeleton, clip.original)
    z_figure = measure_figure(z_clip.skeleton, z_clip.original)
    assert (y_figure.up_axis, z_figure.up_axis) == ("y", "z")
    assert z_figure.height_units == pytest.approx(y_figure.height_units, rel=1e-9)
    assert z_figure.floor == pytest.approx(y_figure.floor, abs=1e-9)


@pytest.mark.parametrize("factor", [0.01, 10.0, 1000.0])
def test_height_follows_the_units(factor: float) -> None:
    """Metre, centimetre and millimetre copies: the height and floor scale with the units."""
    clip = _bvh_walk()
    copy = scaled(clip, factor)
    np.testing.assert_allclose(body_points(_fk(copy)), body_points(_fk(clip)) * factor,
                               rtol=1e-9, atol=1e-9 * factor)
    base = measure_figure(clip.skeleton, clip.original)
    other = measure_figure(copy.skeleton, copy.original)
    assert other.up_axis == "y"
    assert other.height_units == pytest.approx(base.height_units * factor, rel=1e-9)
    assert other.floor == pytest.approx(base.floor * factor, rel=1e-9)


def test_frame_rate_barely_changes_the_figure() -> None:
    """Every 5th frame (24 fps) of the 120 fps walk measures the same figure within 2%."""
    clip = _bvh_walk()
    fast = measure_figure(clip.skeleton, clip.original)
    slow_clip = resampled(clip, 5)
    np.testing.assert_array_equal(slow_clip.original, clip.original[::5])
    slow = measure_figure(slow_clip.skeleton, slow_clip.original)
    assert slow.height_units == pytest.approx(fast.height_units, rel=0.02)
    assert slow.floor == pytest.approx(fast.floor, abs=0.02 * fast.height_units)


def test_override_measures_along_the_given_axis() -> None:
    """up="z" on a Y-up walk: source "override", and the height is the walk's z extent."""
    clip = _walk()
    figure = measure_figure(clip.skeleton, clip.original, up="Z")
    assert (figure.up_axis, figure.source, figure.up_index) == ("z", "override", 2)
    points = body_points(_fk(clip))
    extent_z = points[..., 2].max(axis=1) - points[..., 2].min(axis=1)
    assert figure.height_units == pytest.approx(np.percentile(extent_z, 80))
    assert figure.height_units < 0.7 * measure_figure(clip.skeleton, clip.original).height_units


def test_rest_pose_without_frames() -> None:
    """No values: the rest pose is measured and the record says so."""
    clip = _walk()
    figure = measure_figure(clip.skeleton)
    assert (figure.source, figure.frames, figure.up_axis) == ("rest pose", 1, "y")
    assert 20.0 < figure.height_units < 30.0


def test_ambiguous_shape_assumes_y_and_says_so() -> None:
    """A cross as tall as wide in y and z, one frame: Y is assumed, the evidence says so."""
    cross = np.array([[[0, -1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 1.0]]])
    figure = measure_points(cross)
    assert figure.up_axis == "y"
    assert "assumed" in figure.evidence


def test_flatter_floor_decides_between_alike_extents() -> None:
    """Alike extents in y and z: the axis whose lowest point stays put is up."""
    rng = np.random.default_rng(3)
    frames = []
    for k in range(50):  # a square figure travelling along y, standing on z = 0
        square = np.array([[0, 0, 0], [0, 1, 0], [0, 0, 1], [0, 1, 1.0]])
        square[:, 1] += 0.1 * k
        frames.append(square + 0.001 * rng.standard_normal(square.shape))
    figure = measure_points(np.array(frames))
    assert figure.up_axis == "z"
    assert "flatter floor" in figure.evidence


def test_bad_input_is_a_clear_usage_error() -> None:
    """An unknown axis and an empty point set are refused with messages."""
    with pytest.raises(UsageError, match=r"--up: expected y or z, got 'x'"):
        UpAxis.parse("x")
    with pytest.raises(UsageError, match="expected \\(frames, points, 3\\)"):
        measure_points(np.zeros((0, 3, 3)))
    with pytest.raises(UsageError, match="no frame has finite points"):
        measure_points(np.full((2, 3, 3), np.nan))
