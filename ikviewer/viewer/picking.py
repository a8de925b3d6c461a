"""Mouse picking (pure numpy): ray vs handles and bone capsules -> `Hit(kind, id)`, ray vs
spheres and segments, the drag plane."""

from __future__ import annotations

from collections.abc import Sequence
from enum import Enum
from typing import NamedTuple, Protocol

import numpy as np

from ikviewer.kinematics.fk import FKResult
from ikviewer.viewer.camera import Ray
from ikviewer.viewer.handles import Handle

HANDLE_PICK_SLACK = 1.25  # a handle is a little easier to grab than it looks


class HitKind(str, Enum):
    """What the cursor is over."""

    HANDLE = "handle"
    BONE = "bone"
    BACKGROUND = "background"  # (nothing: a right-click there opens the background menu)


class Hit(NamedTuple):
    """What a pick found: a handle (id = index in the handle list) or a bone (id = bone index)."""

    kind: HitKind
    id: int


def pick(
    ray: Ray,
    handles: Sequence[Handle],
    bones: FKResult | Segments | None,
    bone_radius: float | np.ndarray,
    bones_only: bool = False,
) -> Hit | None:
    """What the ray hits: the nearest draggable handle, else the nearest bone, else None.

    Handles win over bones (a ball sits on the bone it moves); `bones_only` looks through
    the handles (Alt+click picks the bone under a ball). `bones` is the pose's FK (one
    capsule per bone) or the drawn segments (`scene.bone_segments`: several per joint drawn
    toward each child); `bone_radius` is one value or (n_bones,) per bone.
    """
    if not bones_only:
        best: tuple[float, int] | None = None
        for index, handle in enumerate(handles):
            if not handle.draggable:
                continue
            t = ray_sphere_hit(ray, handle.centre_world, handle.radius * HANDLE_PICK_SLACK)
            if t is not None and (best is None or t < best[0]):
                best = (t, index)
        if best is not None:
            return Hit(HitKind.HANDLE, best[1])
    if bones is None:
        return None
    if isinstance(bones, FKResult):
        bone = pick_bone(ray, bones, bone_radius)
    else:
        bone = pick_segment(ray, bones.bone, bones.start, bones.end, bone_radius)
    return None if bone is None else Hit(HitKind.BONE, bone)


class Segments(Protocol):
    """Capsule axes that belong to bones (`scene.BoneSegments`)."""

    bone: np.ndarray
    start: np.ndarray
    end: np.ndarray


def pick_segment(ray: Ray, bone: np.ndarray, starts: np.ndarray, ends: np.ndarray,
                 radius: float | np.ndarray) -> int | None:
    """The bone of the segment the ray enters nearest the eye (radius per bone), or None."""
    if len(bone) == 0:
        return None
    distance, t = ray_segment_distances(ray, starts, ends)
    radius_all = np.asarray(radius, dtype=float)
    radii = radius_all[bone] if radius_all.ndim else np.full(distance.shape, float(radius_all))
    hit = distance <= radii
    if not np.any(hit):
        return None
    order = np.lexsort((distance / np.maximum(radii, 1e-300), np.where(hit, t, np.inf)))
    return int(bone[order[0]])


def ray_sphere_hit(ray: Ray, centre: np.ndarray, radius: float) -> float | None:
    """Distance along `ray` to the first point on the sphere, or None when it misses.

    A ray starting inside the sphere hits it at distance 0. Spheres behind the eye miss.
    """
    offset = np.asarray(ray.origin, dtype=float) - np.asarray(centre, dtype=float)
    direction = np.asarray(ray.direction, dtype=float)
    b = float(np.dot(offset, direction))
    c = float(np.dot(offset, offset)) - float(radius) ** 2
    if c <= 0.0:
        return 0.0
    disc = b * b - c
    if disc < 0.0 or b > 0.0:
        return None
    return -b - float(np.sqrt(disc))


def ray_segment_distances(
    ray: Ray, starts: np.ndarray, ends: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Closest approach between a ray and many segments.

    Args:
        ray: the pick ray (unit direction).
        starts: (n, 3) segment starts.
        ends: (n, 3) segment ends (equal to the start for a point).

    Returns:
        (distance (n,), t (n,)): the smallest ray-to-segment distance and the ray parameter
        (distance from the eye) of the closest point on the ray.
    """
    origin = np.asarray(ray.origin, dtype=float)
    d = np.asarray(ray.direction, dtype=float)
    p0 = np.asarray(starts, dtype=float).reshape(-1, 3)
    seg = np.asarray(ends, dtype=float).reshape(-1, 3) - p0
    w = p0 - origin
    seg_len2 = np.einsum("ij,ij->i", seg, seg)
    safe_len2 = np.where(seg_len2 > 0.0, seg_len2, 1.0)
    d_seg = seg @ d
    w_d = w @ d
    w_seg = np.einsum("ij,ij->i", w, seg)
    denom = seg_len2 - d_seg**2  # |d| = 1; zero for a point or a segment parallel to the ray
    parallel = denom <= 1e-12 * safe_len2
    # Closest points of the two infinite lines, then clamp: u to the segment, t to the front
    # of the eye, and u once more for the clamped ray point.
    u = np.where(parallel, 0.0, (d_seg * w_d - w_seg) / np.where(parallel, 1.0, denom))
    u = np.clip(u, 0.0, 1.0)
    t = np.maximum(w_d + u * d_seg, 0.0)
    ray_points = origin + np.outer(t, d)
    u = np.clip(np.einsum("ij,ij->i", ray_points - p0, seg) / safe_len2, 0.0, 1.0)
    u = np.where(seg_len2 > 0.0, u, 0.0)
    seg_points = p0 + seg * u[:, None]
    distance = np.linalg.norm(ray_points - seg_points, axis=1)
    return distance, t


def pick_bone(
    ray: Ray, fk: FKResult, radius: float | np.ndarray, candidates: np.ndarray | None = None
) -> int | None:
    """Index of the bone whose capsule the ray enters nearest the eye, or None.

    Args:
        ray: the pick ray.
        fk: the pose's forward kinematics (start_world, end_world (n, 3)).
        radius: capsule radius, one value or (n,) per bone, world units.
        candidates: optional bool (n,) mask of bones that may be picked.
    """
    distance, t = ray_segment_distances(ray, fk.start_world, fk.end_world)
    radii = np.broadcast_to(np.asarray(radius, dtype=float), distance.shape)
    hit = distance <= radii
    if candidates is not None:
        hit &= np.asarray(candidates, dtype=bool)
    if not np.any(hit):
        return None
    # Among hits prefer the nearest along the ray; among equally near the closest axis.
    order = np.lexsort((distance / np.maximum(radii, 1e-300), np.where(hit, t, np.inf)))
    return int(order[0])


def drag_plane_point(
    ray: Ray, plane_point: np.ndarray, plane_normal: np.ndarray
) -> np.ndarray | None:
    """Where `ray` crosses the plane through `plane_point` with normal `plane_normal`.

    For a ball drag the plane passes through the ball with the camera's `forward` as normal,
    so the dragged point stays exactly under the cursor. None when the ray is parallel to
    the plane or the plane is behind the eye.
    """
    normal = np.asarray(plane_normal, dtype=float)
    denom = float(np.dot(ray.direction, normal))
    if abs(denom) < 1e-12:
        return None
    t = float(np.dot(np.asarray(plane_point, dtype=float) - ray.origin, normal)) / denom
    if t < 0.0:
        return None
    return np.asarray(ray.origin, dtype=float) + t * np.asarray(ray.direction, dtype=float)
