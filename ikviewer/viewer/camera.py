"""Orbit camera (pure numpy): orbit, pan, zoom toward the cursor, frame points, project, rays.

Conventions: the world's up axis is `up_axis` ("y", the default, or "z": the document's
measured or given up, `ikviewer.kinematics.figure`); the camera orbits `target` at `distance`,
`yaw_deg` turns about the up axis, `pitch_deg` raises the eye above the target (positive looks
down). With Y up, yaw 0 looks from +z toward -z with +x to the right; with Z up the same view
is turned by +90 degrees about x (yaw 0 looks from -y toward +y, +x to the right, +z up:
Blender's front view). Matrices are (4, 4) float64 for column vectors
(``clip = proj @ view @ [p, 1]``); upload them to GLSL transposed. Screen positions are
WINDOW pixels from the top-left, the same coordinates the mouse uses; `viewport_px` is the
window size (width, height).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

DEFAULT_YAW_DEG = 35.0
DEFAULT_PITCH_DEG = 14.0
DEFAULT_FOV_DEG = 40.0
ORBIT_DEG_PER_PX = 0.35
ZOOM_FACTOR_PER_STEP = 0.85
MIN_ZOOM_RADII = 0.15  # the closest the wheel brings the eye: 0.15 x the framed radius
MAX_ZOOM_RADII = 12.0  # and the farthest (the skeleton then spans a few percent of the view)
MAX_PITCH_DEG = 89.0
FRAME_FILL = 0.86
UP_AXES = ("y", "z")


def orbit_to_world(up_axis: str) -> np.ndarray:
    """(3, 3) rotation from the orbit's Y-up frame to the world whose up is `up_axis`.

    Identity for "y"; for "z", +90 degrees about x: an orbit-frame vector (x, y, z) is the
    world's (x, -z, y), so orbit +y is world +z and orbit +z is world -y.

    Raises:
        ValueError: an axis other than "y" or "z".
    """
    if up_axis == "y":
        return np.eye(3)
    if up_axis == "z":
        return np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    raise ValueError(f"up axis must be one of {UP_AXES}, got {up_axis!r}")


def up_vector(up_axis: str) -> np.ndarray:
    """(3,) the world's unit up vector for `up_axis` ("y" or "z")."""
    return orbit_to_world(up_axis)[:, 1].copy()


class Ray(NamedTuple):
    """A ray in world space.

    Attributes:
        origin: (3,) the eye.
        direction: (3,) unit vector.
    """

    origin: np.ndarray
    direction: np.ndarray


class Projection(NamedTuple):
    """Points projected to the window.

    Attributes:
        screen_px: (..., 2) window pixels from the top-left (x right, y down).
        depth: (...,) distance in front of the eye along the view axis (negative: behind).
    """

    screen_px: np.ndarray
    depth: np.ndarray


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """(4, 4) world-to-view matrix of an eye at `eye` looking at `target` (view looks down -z)."""
    forward = target - eye
    forward = forward / np.linalg.norm(forward)
    right = np.cross(forward, up)
    right = right / np.linalg.norm(right)
    true_up = np.cross(right, forward)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = right, true_up, -forward
    view[:3, 3] = -view[:3, :3] @ eye
    return view


def perspective(fov_y_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """(4, 4) OpenGL perspective projection (clip z in [-w, w])."""
    f = 1.0 / math.tan(math.radians(fov_y_deg) / 2.0)
    proj = np.zeros((4, 4))
    proj[0, 0] = f / aspect
    proj[1, 1] = f
    proj[2, 2] = (far + near) / (near - far)
    proj[2, 3] = 2.0 * far * near / (near - far)
    proj[3, 2] = -1.0
    return proj


def _aspect(viewport_px: tuple[float, float]) -> float:
    width, height = viewport_px
    return max(float(width), 1.0) / max(float(height), 1.0)


@dataclass
class OrbitCamera:
    """An orbit camera about the world's up axis; every change is an explicit method call
    with abstract input.

    Attributes:
        target: (3,) the point orbited and looked at, world units.
        distance: eye-to-target distance, world units.
        yaw_deg: turn about the up axis, degrees.
        pitch_deg: eye elevation, degrees in [-89, 89].
        fov_deg: vertical field of view, degrees.
        scene_radius: size of what was last framed; sets near/far and zoom limits.
        up_axis: the world's up axis, "y" or "z" (`set_up_axis` changes it).
    """

    target: np.ndarray = field(default_factory=lambda: np.zeros(3))
    distance: float = 5.0
    yaw_deg: float = DEFAULT_YAW_DEG
    pitch_deg: float = DEFAULT_PITCH_DEG
    fov_deg: float = DEFAULT_FOV_DEG
    scene_radius: float = 1.0
    up_axis: str = "y"
    _home: tuple[np.ndarray, float, float, float] | None = field(
        default=None, init=False, repr=False
    )
    # The last view matrix and what it was made from (a frame asks for it 3-5 times:
    # picking, the scene, the trace, the gizmo; each look_at took 0.1-0.3 ms).
    _view_cache: tuple[tuple, np.ndarray] | None = field(
        default=None, init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        self.target = np.array(self.target, dtype=float).reshape(3)
        orbit_to_world(self.up_axis)  # an unknown axis fails here

    def set_up_axis(self, up_axis: str) -> None:
        """Orbit about `up_axis` ("y" or "z") from now on (yaw, pitch and target kept).

        Raises:
            ValueError: an axis other than "y" or "z".
        """
        orbit_to_world(up_axis)
        self.up_axis = up_axis

    @property
    def up(self) -> np.ndarray:
        """(3,) the world's unit up vector (the orbit axis)."""
        return up_vector(self.up_axis)

    # ---- orientation -------------------------------------------------------------------
    def _offset_direction(self) -> np.ndarray:
        """(3,) unit vector from the target to the eye."""
        yaw, pitch = math.radians(self.yaw_deg), math.radians(self.pitch_deg)
        in_orbit_frame = np.array(
            [math.cos(pitch) * math.sin(yaw), math.sin(pitch), math.cos(pitch) * math.cos(yaw)]
        )
        return orbit_to_world(self.up_axis) @ in_orbit_frame

    @property
    def eye(self) -> np.ndarray:
        """(3,) the eye position in world units."""
        return self.target + self.distance * self._offset_direction()

    @property
    def forward(self) -> np.ndarray:
        """(3,) unit view direction (eye toward target); the drag plane's normal."""
        return -self._offset_direction()

    def _basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(right, up, forward) unit vectors of the view in world space."""
        view = self.view_matrix()
        return view[0, :3].copy(), view[1, :3].copy(), -view[2, :3]

    # ---- matrices ----------------------------------------------------------------------
    @property
    def near(self) -> float:
        """Near clip distance: a small fraction of the orbit distance (never zero)."""
        return max(self.distance * 0.02, self.scene_radius * 1e-4)

    @property
    def far(self) -> float:
        """Far clip distance: past the grid however the camera is placed."""
        return self.distance + self.scene_radius * 30.0

    def view_matrix(self) -> np.ndarray:
        """(4, 4) world-to-view matrix (read-only: the same array until the camera moves)."""
        key = (*self.target.tolist(), float(self.distance), float(self.yaw_deg),
               float(self.pitch_deg), self.up_axis)
        cached = self._view_cache
        if cached is not None and cached[0] == key:
            return cached[1]
        view = look_at(self.eye, self.target, self.up)
        view.flags.writeable = False
        self._view_cache = (key, view)
        return view

    def projection_matrix(self, aspect: float) -> np.ndarray:
        """(4, 4) perspective projection for a viewport of width/height `aspect`."""
        return perspective(self.fov_deg, aspect, self.near, self.far)

    def _world_per_px(self, viewport_px: tuple[float, float]) -> float:
        """World length of one window pixel at the target's depth."""
        half = math.tan(math.radians(self.fov_deg) / 2.0)
        return 2.0 * self.distance * half / max(float(viewport_px[1]), 1.0)

    # ---- interaction -------------------------------------------------------------------
    def orbit(self, dx_px: float, dy_px: float) -> None:
        """Turn about the target by a mouse motion (right drag turns the scene right)."""
        self.yaw_deg = (self.yaw_deg - dx_px * ORBIT_DEG_PER_PX + 180.0) % 360.0 - 180.0
        pitch = self.pitch_deg + dy_px * ORBIT_DEG_PER_PX
        self.pitch_deg = float(np.clip(pitch, -MAX_PITCH_DEG, MAX_PITCH_DEG))

    def pan(self, dx_px: float, dy_px: float, viewport_px: tuple[float, float]) -> None:
        """Slide the view so that the scene follows the mouse at the target's depth."""
        right, up, _ = self._basis()
        scale = self._world_per_px(viewport_px)
        self.target = self.target - right * (dx_px * scale) + up * (dy_px * scale)

    def translate(self, offset_world: np.ndarray) -> None:
        """Move the view by `offset_world` (orientation and distance kept), e.g. to follow a
        skeleton that walked."""
        self.target = self.target + np.asarray(offset_world, dtype=float).reshape(3)

    def zoom(
        self,
        wheel_steps: float,
        toward_screen_px: tuple[float, float] | None = None,
        viewport_px: tuple[float, float] | None = None,
    ) -> None:
        """Move closer (positive steps) or away; the point under the cursor stays put.

        The point under the cursor on the plane through the target facing the camera keeps
        its screen position: eye and target both scale about that point.
        """
        factor = ZOOM_FACTOR_PER_STEP ** float(wheel_steps)
        new_distance = float(
            np.clip(self.distance * factor, self.scene_radius * MIN_ZOOM_RADII,
                    self.scene_radius * MAX_ZOOM_RADII)
        )
        factor = new_distance / self.distance
        if toward_screen_px is not None and viewport_px is not None:
            ray = self.ray(toward_screen_px, viewport_px)
            forward = self.forward
            t = float(np.dot(self.target - ray.origin, forward) / np.dot(ray.direction, forward))
            anchor = ray.origin + t * ray.direction
            self.target = anchor + (self.target - anchor) * factor
        self.distance = new_distance

    def frame_points(
        self, points_world: np.ndarray, aspect: float = 16.0 / 9.0, fill: float = FRAME_FILL
    ) -> None:
        """Look at `points_world` (any units) keeping the orientation, filling the view.

        The distance starts from the bounding sphere (which always fits) and is then
        adjusted so the points' projected extent spans `fill` of the view's narrower
        direction; the eye always stays outside the bounding sphere.

        Args:
            points_world: (n, 3) points to fit, world units.
            aspect: viewport width/height.
            fill: fraction of the viewport the points' projection should span (0..1].
        """
        points = np.asarray(points_world, dtype=float).reshape(-1, 3)
        points = points[np.all(np.isfinite(points), axis=1)]
        if points.size == 0:
            return
        low, high = points.min(axis=0), points.max(axis=0)
        centre = (low + high) / 2.0
        radius = float(np.max(np.linalg.norm(points - centre, axis=1)))
        if radius <= 0.0:
            radius = max(float(np.max(np.abs(centre))) * 1e-3, 1e-3)
        aspect = max(float(aspect), 1e-3)
        half_v = math.radians(self.fov_deg) / 2.0
        half_h = math.atan(math.tan(half_v) * aspect)
        self.target = centre
        self.scene_radius = radius
        self.distance = radius / math.sin(min(half_v, half_h))
        viewport = (1000.0 * aspect, 1000.0)
        for _ in range(3):
            screen = self.project(points, viewport).screen_px
            half_extent = np.maximum(np.abs(screen - [500.0 * aspect, 500.0]).max(axis=0), 1e-9)
            used = float(np.max(half_extent / [500.0 * aspect, 500.0]))
            self.distance *= used / fill
        self.distance = max(self.distance, radius * 1.05)
        self._home = (centre.copy(), self.distance, DEFAULT_YAW_DEG, DEFAULT_PITCH_DEG)

    def frame_points_in_rect(
        self,
        points_world: np.ndarray,
        viewport_px: tuple[float, float],
        rect_px: tuple[float, float, float, float],
        fill: float = FRAME_FILL,
    ) -> None:
        """Like `frame_points`, but fit the points into the window rectangle `rect_px`
        (left, top, right, bottom in window pixels, top-left origin) of a window of
        `viewport_px`, e.g. the part the panels and the timeline leave visible.

        The projection keeps the whole window (the fov spans its height); the distance is
        scaled until the points' projected box spans `fill` of the rectangle's tighter
        direction, then the view is panned so the box is centred in the rectangle.
        """
        points = np.asarray(points_world, dtype=float).reshape(-1, 3)
        points = points[np.all(np.isfinite(points), axis=1)]
        if points.size == 0:
            return
        left, top, right, bottom = (float(v) for v in rect_px)
        rect_w, rect_h = max(right - left, 1.0), max(bottom - top, 1.0)
        self.frame_points(points, aspect=rect_w / rect_h, fill=fill)
        centre_px = np.array([(left + right) / 2.0, (top + bottom) / 2.0])
        for _ in range(4):
            screen = self.project(points, viewport_px).screen_px
            low, high = screen.min(axis=0), screen.max(axis=0)
            used = float(max((high[0] - low[0]) / rect_w, (high[1] - low[1]) / rect_h))
            self.distance = max(self.distance * max(used, 1e-9) / fill,
                                self.scene_radius * 1.05)
            screen = self.project(points, viewport_px).screen_px
            box_centre = (screen.min(axis=0) + screen.max(axis=0)) / 2.0
            shift = centre_px - box_centre
            self.pan(float(shift[0]), float(shift[1]), viewport_px)
        self._home = (self.target.copy(), self.distance, DEFAULT_YAW_DEG, DEFAULT_PITCH_DEG)

    def reset(self) -> None:
        """Back to the default orientation on what `frame_points` last framed."""
        if self._home is None:
            self.target = np.zeros(3)
            self.distance, self.yaw_deg, self.pitch_deg = 5.0, DEFAULT_YAW_DEG, DEFAULT_PITCH_DEG
            return
        target, self.distance, self.yaw_deg, self.pitch_deg = self._home
        self.target = target.copy()

    # ---- projection ----------------------------------------------------------------------
    def project(self, points_world: np.ndarray, viewport_px: tuple[float, float]) -> Projection:
        """Window pixel positions (top-left origin) and view depths of world points.

        Args:
            points_world: (..., 3) world points.
            viewport_px: window size (width, height) in window pixels.
        """
        points = np.asarray(points_world, dtype=float)
        flat = points.reshape(-1, 3)
        width, height = float(viewport_px[0]), float(viewport_px[1])
        view = self.view_matrix()
        clip_from_world = self.projection_matrix(_aspect(viewport_px)) @ view
        homogeneous = np.c_[flat, np.ones(len(flat))] @ clip_from_world.T
        w = homogeneous[:, 3]
        safe_w = np.where(np.abs(w) < 1e-300, 1e-300, w)
        ndc = homogeneous[:, :2] / safe_w[:, None]
        screen = np.empty((len(flat), 2))
        screen[:, 0] = (ndc[:, 0] + 1.0) * 0.5 * width
        screen[:, 1] = (1.0 - ndc[:, 1]) * 0.5 * height
        depth = -(np.c_[flat, np.ones(len(flat))] @ view[2])
        return Projection(screen.reshape(*points.shape[:-1], 2), depth.reshape(points.shape[:-1]))

    def ray(self, screen_px: tuple[float, float], viewport_px: tuple[float, float]) -> Ray:
        """The world ray from the eye through window pixel `screen_px` (top-left origin)."""
        width, height = max(float(viewport_px[0]), 1.0), max(float(viewport_px[1]), 1.0)
        ndc_x = 2.0 * float(screen_px[0]) / width - 1.0
        ndc_y = 1.0 - 2.0 * float(screen_px[1]) / height
        half = math.tan(math.radians(self.fov_deg) / 2.0)
        right, up, forward = self._basis()
        direction = forward + right * (ndc_x * half * width / height) + up * (ndc_y * half)
        return Ray(self.eye, direction / np.linalg.norm(direction))
