"""Tests for the orbit camera (pure numpy, no GL)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ikviewer.viewer.camera import (
    DEFAULT_PITCH_DEG,
    DEFAULT_YAW_DEG,
    FRAME_FILL,
    OrbitCamera,
    look_at,
    perspective,
)

VIEWPORT = (1280, 720)


def _camera() -> OrbitCamera:
    camera = OrbitCamera()
    camera.frame_points(np.array([[0.0, 0.0, 0.0], [0.0, 30.0, 0.0], [10.0, 15.0, 5.0]]))
    return camera


def test_default_eye_is_above_and_in_front() -> None:
    """With yaw 0 and positive pitch the eye sits on +z and above the target."""
    camera = OrbitCamera(target=np.array([1.0, 2.0, 3.0]), distance=10.0, yaw_deg=0.0,
                         pitch_deg=30.0)
    expected = np.array([1.0, 2.0 + 10.0 * 0.5, 3.0 + 10.0 * math.cos(math.radians(30))])
    np.testing.assert_allclose(camera.eye, expected, atol=1e-12)
    np.testing.assert_allclose(camera.forward, (camera.target - camera.eye) / 10.0, atol=1e-12)


def test_look_at_maps_target_onto_negative_z_axis() -> None:
    """The view matrix puts the target straight ahead at -distance and keeps y up."""
    view = look_at(np.array([0.0, 0.0, 5.0]), np.zeros(3), np.array([0.0, 1.0, 0.0]))
    np.testing.assert_allclose(view @ [0, 0, 0, 1], [0, 0, -5, 1], atol=1e-12)
    np.testing.assert_allclose(view @ [0, 1, 0, 1], [0, 1, -5, 1], atol=1e-12)
    np.testing.assert_allclose(view @ [1, 0, 0, 1], [1, 0, -5, 1], atol=1e-12)


def test_perspective_maps_near_and_far_to_ndc_limits() -> None:
    """Points on the near and far planes land at NDC z = -1 and +1."""
    proj = perspective(60.0, 2.0, 0.5, 100.0)
    near = proj @ [0, 0, -0.5, 1]
    far = proj @ [0, 0, -100.0, 1]
    assert near[2] / near[3] == pytest.approx(-1.0)
    assert far[2] / far[3] == pytest.approx(1.0)
    # A point at the top edge of the field of view (y = z tan 30 deg) maps to NDC y = 1.
    top = proj @ [0, 10 * math.tan(math.radians(30)), -10, 1]
    assert top[1] / top[3] == pytest.approx(1.0)


def test_orbit_keeps_distance_and_target() -> None:
    """Orbiting moves the eye on a sphere around an unchanged target."""
    camera = _camera()
    target, distance = camera.target.copy(), camera.distance
    for dx, dy in [(100, 0), (0, 50), (-300, -400), (1000, 1000)]:
        camera.orbit(dx, dy)
        np.testing.assert_allclose(camera.target, target)
        assert np.linalg.norm(camera.eye - camera.target) == pytest.approx(distance)
    assert -89.0 <= camera.pitch_deg <= 89.0


def test_orbit_right_drag_turns_yaw() -> None:
    """A horizontal drag changes yaw only, by the per-pixel rate."""
    camera = _camera()
    yaw, pitch = camera.yaw_deg, camera.pitch_deg
    camera.orbit(10, 0)
    assert camera.pitch_deg == pitch
    assert abs(camera.yaw_deg - yaw) == pytest.approx(3.5)


def test_pan_moves_scene_with_the_mouse() -> None:
    """After a pan by (dx, dy) pixels, the old target shows dx, dy pixels further on screen."""
    camera = _camera()
    old_target = camera.target.copy()
    before = camera.project(old_target, VIEWPORT).screen_px
    camera.pan(37.0, -12.0, VIEWPORT)
    after = camera.project(old_target, VIEWPORT).screen_px
    np.testing.assert_allclose(after - before, [37.0, -12.0], atol=1e-6)


def test_translate_follows_a_moved_point() -> None:
    """After translate(offset), a point moved by offset shows where the point was."""
    camera = _camera()
    point = np.array([3.0, 12.0, -2.0])
    offset = np.array([40.0, -1.5, 25.0])
    before = camera.project(point, VIEWPORT).screen_px
    distance, yaw = camera.distance, camera.yaw_deg
    camera.translate(offset)
    np.testing.assert_allclose(camera.project(point + offset, VIEWPORT).screen_px, before,
                               atol=1e-6)
    assert (camera.distance, camera.yaw_deg) == (distance, yaw)


@settings(max_examples=40, deadline=None)
@given(
    steps=st.floats(-4, 4).filter(lambda s: abs(s) > 0.05),
    sx=st.floats(5, 1275),
    sy=st.floats(5, 715),
)
def test_zoom_keeps_point_under_cursor(steps: float, sx: float, sy: float) -> None:
    """Zooming toward the cursor leaves the point under it (at the target depth) in place."""
    camera = _camera()
    camera.orbit(40, 20)
    ray = camera.ray((sx, sy), VIEWPORT)
    forward = camera.forward
    t = np.dot(camera.target - ray.origin, forward) / np.dot(ray.direction, forward)
    anchor = ray.origin + t * ray.direction
    old_distance = camera.distance
    camera.zoom(steps, (sx, sy), VIEWPORT)
    np.testing.assert_allclose(camera.project(anchor, VIEWPORT).screen_px, [sx, sy], atol=1e-6)
    expected = old_distance * 0.85**steps
    assert camera.distance == pytest.approx(expected, rel=1e-9)


def test_zoom_in_brings_eye_closer() -> None:
    """A positive wheel step shortens the distance; negative lengthens it."""
    camera = _camera()
    d = camera.distance
    camera.zoom(1)
    assert camera.distance < d
    camera.zoom(-2)
    assert camera.distance > d


@pytest.mark.parametrize("scale", [1e-2, 1.0, 1e3])
@pytest.mark.parametrize("aspect", [16 / 9, 0.5])
def test_frame_points_fits_bounding_sphere(scale: float, aspect: float) -> None:
    """Framed points project inside the viewport whatever the units; the fit is snug."""
    rng = np.random.default_rng(3)
    points = (rng.normal(size=(60, 3)) * [0.3, 1.0, 0.2] + [2.0, -1.0, 5.0]) * scale
    camera = OrbitCamera()
    camera.orbit(123, -40)
    camera.frame_points(points, aspect=aspect)
    viewport = (int(720 * aspect), 720)
    projection = camera.project(points, viewport)
    assert np.all(projection.depth > camera.near)
    assert np.all(projection.depth < camera.far)
    screen = projection.screen_px
    assert np.all(screen >= 0) and np.all(screen[:, 0] <= viewport[0])
    assert np.all(screen[:, 1] <= viewport[1])
    # The bounding sphere touches the narrow field of view within the margin: the projected
    # spread is at least a third of the narrow side (not a tiny dot in the middle).
    spread = screen.max(axis=0) - screen.min(axis=0)
    assert max(spread[0] / viewport[0], spread[1] / viewport[1]) > 0.33
    centre = (points.min(axis=0) + points.max(axis=0)) / 2
    np.testing.assert_allclose(camera.target, centre)


def test_near_far_scale_with_scene() -> None:
    """Near and far clip planes follow the scene size (tiny and huge skeletons both fit)."""
    for scale in (1e-2, 1e3):
        camera = OrbitCamera()
        camera.frame_points(np.array([[0, 0, 0], [0, 1, 0]]) * scale)
        assert camera.near < camera.distance - camera.scene_radius
        assert camera.far > camera.distance + 10 * camera.scene_radius
        assert camera.far / camera.near < 1e5


def test_reset_restores_framed_view() -> None:
    """reset() returns to the default orientation on the last framed points."""
    camera = _camera()
    home_target, home_distance = camera.target.copy(), camera.distance
    camera.orbit(200, 100)
    camera.pan(50, 20, VIEWPORT)
    camera.zoom(3)
    camera.reset()
    np.testing.assert_allclose(camera.target, home_target)
    assert camera.distance == pytest.approx(home_distance)
    assert (camera.yaw_deg, camera.pitch_deg) == (DEFAULT_YAW_DEG, DEFAULT_PITCH_DEG)


@settings(max_examples=40, deadline=None)
@given(sx=st.floats(0, 1280), sy=st.floats(0, 720), depth=st.floats(0.1, 50))
def test_ray_project_round_trip(sx: float, sy: float, depth: float) -> None:
    """A point along the ray through a pixel projects back onto that pixel."""
    camera = _camera()
    camera.orbit(-70, 33)
    ray = camera.ray((sx, sy), VIEWPORT)
    assert np.linalg.norm(ray.direction) == pytest.approx(1.0)
    np.testing.assert_allclose(ray.origin, camera.eye)
    point = ray.origin + depth * ray.direction
    projection = camera.project(point, VIEWPORT)
    np.testing.assert_allclose(projection.screen_px, [sx, sy], atol=1e-6)
    assert projection.depth == pytest.approx(depth * np.dot(ray.direction, camera.forward))


def test_project_target_lands_at_viewport_centre() -> None:
    """The orbit target projects to the centre of the window, y measured from the top."""
    camera = _camera()
    screen = camera.project(camera.target, VIEWPORT).screen_px
    np.testing.assert_allclose(screen, [640, 360], atol=1e-9)
    above = camera.project(camera.target + [0, 1, 0], VIEWPORT).screen_px
    assert above[1] < 360


def test_zoom_stops_at_its_limits() -> None:
    """However far the wheel turns, the eye stays between 0.15 and 12 framed radii away."""
    from ikviewer.viewer.camera import MAX_ZOOM_RADII, MIN_ZOOM_RADII

    camera = OrbitCamera()
    camera.frame_points(np.array([[0.0, 0.0, 0.0], [0.0, 30.0, 0.0]]))
    radius = camera.scene_radius
    for _ in range(300):
        camera.zoom(1.0, (640.0, 360.0), VIEWPORT)
    assert camera.distance == pytest.approx(MIN_ZOOM_RADII * radius)
    for _ in range(300):
        camera.zoom(-1.0)
    assert camera.distance == pytest.approx(MAX_ZOOM_RADII * radius)
    assert MIN_ZOOM_RADII >= 0.1 and MAX_ZOOM_RADII <= 20.0


# +90 degrees about x: a Y-up world's (x, y, z) is (x, -z, y) in the Z-up world (written out
# here, not taken from the camera, as in tests/clip_variants.py).
_Y_TO_Z = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def _drive(camera: OrbitCamera) -> None:
    """The same mouse input on any camera: an orbit, a pan, a zoom toward a pixel."""
    camera.orbit(-140.0, 55.0)
    camera.pan(31.0, -17.0, VIEWPORT)
    camera.zoom(1.7, (900.0, 200.0), VIEWPORT)


def test_z_up_camera_sees_a_turned_world_as_the_y_up_camera_sees_the_original() -> None:
    """Points turned from Y-up to Z-up, framed and driven by the same input, land on the
    same pixels at the same depths (and rays through a pixel are the turned rays)."""
    rng = np.random.default_rng(11)
    points_y = rng.normal(size=(40, 3)) * [4.0, 15.0, 3.0] + [1.0, 15.0, -2.0]
    points_z = points_y @ _Y_TO_Z.T
    y_camera, z_camera = OrbitCamera(), OrbitCamera(up_axis="z")
    for camera, points in ((y_camera, points_y), (z_camera, points_z)):
        camera.frame_points(points, aspect=16 / 9)
        _drive(camera)
    seen_y, seen_z = y_camera.project(points_y, VIEWPORT), z_camera.project(points_z, VIEWPORT)
    np.testing.assert_allclose(seen_z.screen_px, seen_y.screen_px, atol=1e-7)
    np.testing.assert_allclose(seen_z.depth, seen_y.depth, rtol=1e-12)
    ray_y, ray_z = y_camera.ray((300.0, 500.0), VIEWPORT), z_camera.ray((300.0, 500.0), VIEWPORT)
    np.testing.assert_allclose(ray_z.origin, _Y_TO_Z @ ray_y.origin, atol=1e-9)
    np.testing.assert_allclose(ray_z.direction, _Y_TO_Z @ ray_y.direction, atol=1e-12)


def test_z_up_camera_orbits_about_z_and_keeps_z_up_on_screen() -> None:
    """With Z up a horizontal drag turns the eye about the vertical line through the target
    (its height above the target unchanged), and a point above the target shows above it."""
    camera = OrbitCamera(up_axis="z")
    camera.frame_points(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 30.0], [5.0, 3.0, 15.0]]))
    np.testing.assert_allclose(camera.up, [0.0, 0.0, 1.0])
    height = camera.eye[2] - camera.target[2]
    assert height > 0  # a positive pitch looks down on the target from above
    camera.orbit(250.0, 0.0)
    assert camera.eye[2] - camera.target[2] == pytest.approx(height)
    centre = camera.project(camera.target, VIEWPORT).screen_px
    above = camera.project(camera.target + [0.0, 0.0, 1.0], VIEWPORT).screen_px
    assert above[1] < centre[1] - 1.0
    assert abs(above[0] - centre[0]) < 1e-6  # straight up on screen: no roll


def test_z_up_front_view_looks_along_plus_y_with_x_to_the_right() -> None:
    """Yaw 0, pitch 0 with Z up is Blender's front view: the eye on -y, +x to the right."""
    camera = OrbitCamera(distance=10.0, yaw_deg=0.0, pitch_deg=0.0, up_axis="z")
    np.testing.assert_allclose(camera.eye, [0.0, -10.0, 0.0], atol=1e-12)
    right = camera.project(np.array([1.0, 0.0, 0.0]), VIEWPORT).screen_px
    assert right[0] > 640.0 and right[1] == pytest.approx(360.0)


def test_set_up_axis_switches_and_rejects_other_axes() -> None:
    """set_up_axis("z") makes +z the view's up; "x" (or a typo) is refused with the choices."""
    camera = OrbitCamera()
    np.testing.assert_allclose(camera.up, [0.0, 1.0, 0.0])
    camera.set_up_axis("z")
    np.testing.assert_allclose(camera.view_matrix()[1, :3] @ [0.0, 0.0, 1.0],
                               math.cos(math.radians(camera.pitch_deg)), atol=1e-12)
    with pytest.raises(ValueError, match="'y', 'z'"):
        camera.set_up_axis("x")
    with pytest.raises(ValueError):
        OrbitCamera(up_axis="Z ")
    assert camera.up_axis == "z"


@pytest.mark.parametrize("rect", [(310.0, 0.0, 990.0, 656.0), (320.0, 0.0, 800.0, 536.0),
                                  (0.0, 100.0, 400.0, 300.0)])
def test_frame_points_in_rect_fits_and_centres_in_the_rectangle(rect) -> None:  # noqa: ANN001
    """Every point projects inside the rectangle, the box is centred in it, and its tighter
    direction spans about FRAME_FILL of the rectangle (checked with `project`)."""
    rng = np.random.default_rng(7)
    points = rng.normal(size=(40, 3)) * [0.3, 1.0, 0.2] + [2.0, 1.0, -3.0]  # a tall figure
    viewport = (1280.0, 720.0) if rect[2] > 800 else (800.0, 600.0)
    camera = OrbitCamera(yaw_deg=30.0, pitch_deg=-15.0)
    camera.frame_points_in_rect(points, viewport, rect)
    screen = camera.project(points, viewport).screen_px
    left, top, right, bottom = rect
    assert screen[:, 0].min() > left and screen[:, 0].max() < right
    assert screen[:, 1].min() > top and screen[:, 1].max() < bottom
    low, high = screen.min(axis=0), screen.max(axis=0)
    assert np.allclose((low + high) / 2.0, [(left + right) / 2.0, (top + bottom) / 2.0], atol=3.0)
    used = max((high[0] - low[0]) / (right - left), (high[1] - low[1]) / (bottom - top))
    assert abs(used - FRAME_FILL) < 0.03


def test_the_view_matrix_follows_every_change() -> None:
    """The view matrix (kept between calls while the camera stays put) is look_at's of the
    camera as it is after each orbit, pan, zoom, framing, up-axis change and a target moved
    in place, and nothing can write into it."""
    from ikviewer.viewer.camera import look_at

    camera = OrbitCamera()

    def check() -> None:
        view = camera.view_matrix()
        np.testing.assert_array_equal(view, look_at(camera.eye, camera.target, camera.up))
        assert camera.view_matrix() is view
        with pytest.raises(ValueError):
            view[0, 0] = 2.0

    check()
    for change in (lambda: camera.orbit(30.0, -12.0), lambda: camera.pan(5.0, 3.0, (800, 600)),
                   lambda: camera.zoom(2.0), lambda: camera.set_up_axis("z"),
                   lambda: camera.frame_points(np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]])),
                   lambda: camera.target.__setitem__(1, 7.5)):
        before = camera.view_matrix()
        change()
        check()
        assert not np.array_equal(camera.view_matrix(), before)
