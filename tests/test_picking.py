"""Tests for picking: ray vs sphere, ray vs bone capsules, and the ball's drag plane."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ikviewer.kinematics.fk import FKResult
from ikviewer.viewer.camera import OrbitCamera, Ray
from ikviewer.viewer.handles import Handle, HandleKind
from ikviewer.viewer.picking import (
    Hit,
    HitKind,
    drag_plane_point,
    pick,
    pick_bone,
    ray_segment_distances,
    ray_sphere_hit,
)

VIEWPORT = (1280, 720)


def _ray(origin: list[float], direction: list[float]) -> Ray:
    d = np.asarray(direction, dtype=float)
    return Ray(np.asarray(origin, dtype=float), d / np.linalg.norm(d))


def _fk(starts: list[list[float]], ends: list[list[float]]) -> FKResult:
    n = len(starts)
    return FKResult(np.tile(np.eye(3), (n, 1, 1)), np.array(starts, float), np.array(ends, float))


def test_ray_sphere_hit_distance() -> None:
    """A ray down -z from z=10 hits a unit sphere at the origin at distance 9."""
    assert ray_sphere_hit(_ray([0, 0, 10], [0, 0, -1]), np.zeros(3), 1.0) == pytest.approx(9.0)
    # Grazing off-centre: x = 0.6 -> surface at z = 0.8, distance 9.2.
    hit = ray_sphere_hit(_ray([0.6, 0, 10], [0, 0, -1]), np.zeros(3), 1.0)
    assert hit == pytest.approx(9.2)


def test_ray_sphere_miss_and_behind() -> None:
    """Rays passing beside the sphere, or pointing away from it, miss."""
    assert ray_sphere_hit(_ray([1.01, 0, 10], [0, 0, -1]), np.zeros(3), 1.0) is None
    assert ray_sphere_hit(_ray([0, 0, 10], [0, 0, 1]), np.zeros(3), 1.0) is None
    assert ray_sphere_hit(_ray([0, 0, 0.5], [0, 0, 1]), np.zeros(3), 1.0) == 0.0


def test_ray_segment_distances_hand_worked() -> None:
    """Distances from the ray x=0,y=0 (down -z from z=10) to segments worked by hand."""
    ray = _ray([0, 0, 10], [0, 0, -1])
    starts = [[1, -1, 0], [3, 4, 0], [2, 0, 5], [0, 0, 20]]
    ends = [[1, 1, 0], [3, 4, 0], [2, 0, -5], [0, 1, 20]]
    distance, t = ray_segment_distances(ray, np.array(starts), np.array(ends))
    # Crossing segment at x = 1: distance 1 at depth 10; a point at (3, 4, 0): distance 5;
    # a segment parallel to the ray at x = 2: distance 2; a segment behind the eye: from the
    # eye (t clamped to 0) to (0, 0, 20), distance 10.
    np.testing.assert_allclose(distance, [1.0, 5.0, 2.0, 10.0], atol=1e-12)
    np.testing.assert_allclose(t[:2], [10.0, 10.0], atol=1e-12)
    assert t[3] == 0.0


def test_pick_bone_picks_nearest_hit_along_ray() -> None:
    """Of two capsules on the ray, the one nearer the eye is picked; misses give None."""
    ray = _ray([0, 0, 10], [0, 0, -1])
    fk = _fk([[-1, 0, 0], [-1, 0.05, 3], [5, 0, 0]], [[1, 0, 0], [1, 0.05, 3], [6, 0, 0]])
    assert pick_bone(ray, fk, 0.2) == 1
    assert pick_bone(ray, fk, 0.2, candidates=np.array([True, False, True])) == 0
    assert pick_bone(_ray([0, 3, 10], [0, 0, -1]), fk, 0.2) is None


def test_pick_bone_per_bone_radius() -> None:
    """A per-bone radius decides which capsules the ray enters."""
    ray = _ray([0, 0.5, 10], [0, 0, -1])
    fk = _fk([[-1, 0, 0]], [[1, 0, 0]])
    assert pick_bone(ray, fk, np.array([0.4])) is None
    assert pick_bone(ray, fk, np.array([0.6])) == 0


def test_pick_bone_through_camera_ray() -> None:
    """Clicking the projected midpoint of a bone picks that bone."""
    camera = OrbitCamera()
    fk = _fk([[0, 0, 0], [0, 10, 0], [0, 10, 0]], [[0, 10, 0], [5, 10, 0], [-5, 10, 0]])
    camera.frame_points(np.r_[fk.start_world, fk.end_world], aspect=16 / 9)
    for bone in range(3):
        mid = (fk.start_world[bone] + fk.end_world[bone]) / 2
        screen = camera.project(mid, VIEWPORT).screen_px
        assert pick_bone(camera.ray(screen, VIEWPORT), fk, 0.3) == bone


@settings(max_examples=50, deadline=None)
@given(
    sx=st.floats(0, 1280), sy=st.floats(0, 720),
    yaw=st.floats(-180, 180), pitch=st.floats(-80, 80),
)
def test_dragged_point_stays_under_cursor(sx: float, sy: float, yaw: float, pitch: float) -> None:
    """The drag-plane point for a cursor position projects exactly onto that position."""
    camera = OrbitCamera(yaw_deg=yaw, pitch_deg=pitch)
    camera.frame_points(np.array([[0, 0, 0], [0, 30, 0], [8, 20, 3]]))
    ball = np.array([-6.0, 21.0, 4.0])
    point = drag_plane_point(camera.ray((sx, sy), VIEWPORT), ball, camera.forward)
    assert point is not None
    np.testing.assert_allclose(camera.project(point, VIEWPORT).screen_px, [sx, sy], atol=1e-6)
    # The point stays in the plane through the ball facing the camera.
    assert np.dot(point - ball, camera.forward) == pytest.approx(0.0, abs=1e-9)


def test_drag_plane_parallel_or_behind() -> None:
    """A ray parallel to the plane, or a plane behind the eye, gives None."""
    assert drag_plane_point(_ray([0, 0, 0], [1, 0, 0]), np.array([0, 0, -5]), [0, 0, 1]) is None
    assert drag_plane_point(_ray([0, 0, 0], [0, 0, -1]), np.array([0, 0, 5]), [0, 0, 1]) is None
    point = drag_plane_point(_ray([0, 0, 0], [0, 0, -1]), np.array([3, 3, -5]), [0, 0, 1])
    np.testing.assert_allclose(point, [0, 0, -5])


def _ball(x: float, radius: float = 0.5, draggable: bool = True) -> Handle:
    kind = HandleKind.BALL if draggable else HandleKind.PIN
    return Handle(kind, np.array([x, 0.0, 0.0]), radius, "moving", -1, draggable)


def test_pick_returns_the_nearest_handle_then_bones() -> None:
    """Along a ray down -x from x = 10: of two balls on it the nearer (index 1) wins; a bone
    behind them is hidden by them; with no handle hit the bone is returned; a miss is None."""
    ray = _ray([10.0, 0.0, 0.0], [-1.0, 0.0, 0.0])
    fk = _fk([[-5.0, -1.0, 0.0]], [[-5.0, 1.0, 0.0]])
    handles = [_ball(0.0), _ball(4.0), _ball(2.0)]
    assert pick(ray, handles, fk, 0.2) == Hit(HitKind.HANDLE, 1)
    assert pick(ray, [], fk, 0.2) == Hit(HitKind.BONE, 0)
    assert pick(ray, handles, fk, 0.2, bones_only=True) == Hit(HitKind.BONE, 0)
    away = _ray([10.0, 5.0, 0.0], [-1.0, 0.0, 0.0])
    assert pick(away, handles, fk, 0.2) is None


def test_pick_skips_handles_that_cannot_be_dragged() -> None:
    """A pin marker (not draggable) in front of a ball does not take the click."""
    ray = _ray([10.0, 0.0, 0.0], [-1.0, 0.0, 0.0])
    assert pick(ray, [_ball(6.0, draggable=False), _ball(0.0)], None, 0.2) == Hit(
        HitKind.HANDLE, 1)
    assert pick(ray, [_ball(6.0, draggable=False)], None, 0.2) is None
