"""Foot-plant detection: the frames where a bone's tip rests on the (local) floor become plants.

For each bone, over the original clip (heights along the up axis, y in ASF/AMC and BVH):

1. speed ``v(t)`` = |d tip / dt| by central differences (file units per second);
2. the local floor ``floor(t)`` = the `floor_percentile` of the tip heights over the slow
   frames (``v < speed``) within ``floor_window_s`` seconds of t (all frames of that window
   when none is slow). A low percentile of nearby resting heights follows a sloping floor
   (07_05-walk's stance height rises about 1 unit over the clip) and ignores a few glitched
   frames (its frames 1-7 hold the right foot's DOFs at zero, below the floor) where one
   global minimum would not;
3. contact where ``v(t) < speed`` and ``height(t) - floor(t) < height``; gaps of at most
   `max_gap` frames between contacts are closed when their speed stays below twice the
   limit (noise at the threshold, not a glitch's jump);
4. each run is trimmed at its ends until the tip stays within `radius` of its middle
   frame's tip (the plant's point): a slowly sliding heel-off is left as captured rather
   than pulled back with a large ankle turn (on 07_05-walk a 0.8-unit pull at toe-off took
   33 degrees of ankle and popped by 7 degrees a frame in the blend); runs shorter than
   ``min_seconds`` are dropped;
5. each run is a `Plant`; its blend is `blend` frames, less where the next plant of the same
   bone is closer (so the two never act on one frame). A plant is trimmed to keep a whole
   blend away from a glitch: a frame where a DOF the plant moves jumps by more than
   `jump_deg` (07_05-walk's right ankle between frames 7 and 8). So the edit neither smooths
   nor sharpens a jump of the capture (the edited steps stay within 5 degrees of the
   original's).

Defaults scale with the skeleton's size S, the height of its rest pose along the up axis
(CMU 07: 26.8 units, about 1.5 m): ``height = 0.03 S`` (0.8 units), ``speed = 0.3 S`` per
second (8 units/s: a walking foot's swing moves at 50-60 units/s, a resting one below 5),
``radius = 0.015 S`` (0.4 units, 2.3 cm).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ikviewer.edit.data import DEFAULT_BLEND, Plant
from ikviewer.errors import UsageError
from ikviewer.formats.clips import Clip
from ikviewer.kinematics.fk import FKResult, forward_kinematics_batch
from ikviewer.model.skeleton import Skeleton

UP_AXIS = 1  # y is up in CMU ASF/AMC and in BVH


@dataclass(frozen=True)
class DetectParams:
    """Plant detection settings; None means the default scaled by the skeleton's size.

    Attributes:
        height: largest height above the local floor, file units (default 0.03 S).
        speed: largest tip speed, file units per second (default 0.3 S).
        radius: largest distance of the original tip from the plant's point (default
            0.015 S).
        min_seconds: shortest plant.
        max_gap: contact gaps of up to this many frames are closed.
        floor_window_s: half-width of the window the local floor is judged over, seconds.
        floor_percentile: percentile of the slow frames' heights taken as the floor.
        blend: frames eased in and out on each side of a plant.
        jump_deg: a one-frame change of a moved DOF above this is a glitch (see step 5).
    """

    height: float | None = None
    speed: float | None = None
    radius: float | None = None
    min_seconds: float = 0.1
    max_gap: int = 2
    floor_window_s: float = 1.0
    floor_percentile: float = 20.0
    blend: int = DEFAULT_BLEND
    jump_deg: float = 10.0


def skeleton_size(skeleton: Skeleton) -> float:
    """The rest pose's height along the up axis (its largest extent if that is zero)."""
    fk = forward_kinematics_batch(skeleton, np.zeros((1, skeleton.n_dofs)))
    points = np.concatenate([fk.start_world[0], fk.end_world[0]])
    extent = np.ptp(points, axis=0)
    return float(extent[UP_AXIS] if extent[UP_AXIS] > 0 else max(extent.max(), 1.0))


def local_floor(height: np.ndarray, slow: np.ndarray, half_window: int,
                percentile: float) -> np.ndarray:
    """(F,) floor height at each frame (see the module docstring, step 2)."""
    count = height.size
    pad = np.full(half_window, np.nan)
    resting = np.concatenate([pad, np.where(slow, height, np.nan), pad])
    every = np.concatenate([pad, height, pad])
    windows = np.lib.stride_tricks.sliding_window_view(resting, 2 * half_window + 1)[:count]
    floor = np.full(count, np.nan)
    some = ~np.isnan(windows).all(axis=1)
    if some.any():
        floor[some] = np.nanpercentile(windows[some], percentile, axis=1)
    if not some.all():
        fallback = np.lib.stride_tricks.sliding_window_view(every, 2 * half_window + 1)[:count]
        floor[~some] = np.nanpercentile(fallback[~some], percentile, axis=1)
    return floor


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) of each run of True."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0] - 1, strict=True))


def contact_rows(clip: Clip, bone: str, params: DetectParams = DetectParams(),
                 fk: FKResult | None = None) -> list[tuple[int, int]]:
    """(first, last) rows of each detected plant of `bone` (steps 1-3)."""
    skeleton = clip.skeleton
    index = skeleton.index(bone)
    fk = forward_kinematics_batch(skeleton, clip.original) if fk is None else fk
    tips = fk.end_world[:, index]
    size = skeleton_size(skeleton)
    height_tol = 0.03 * size if params.height is None else params.height
    speed_tol = 0.3 * size if params.speed is None else params.speed
    dt = clip.frame_time_s
    if clip.n_frames < 2:
        return []
    speed = np.linalg.norm(np.gradient(tips, dt, axis=0), axis=1)
    slow = speed < speed_tol
    half = max(1, int(round(params.floor_window_s / dt)))
    floor = local_floor(tips[:, UP_AXIS], slow, half, params.floor_percentile)
    contact = slow & (tips[:, UP_AXIS] - floor < height_tol)
    near = (speed < 2.0 * speed_tol) & (tips[:, UP_AXIS] - floor < height_tol)
    for first, last in _runs(~contact):  # close short, near-threshold gaps (not a jump)
        inside = first > 0 and last < contact.size - 1
        if inside and last - first + 1 <= params.max_gap and near[first : last + 1].all():
            contact[first : last + 1] = True
    min_rows = max(1, int(round(params.min_seconds / dt)))
    radius = 0.015 * size if params.radius is None else params.radius
    out = []
    for a, b in _runs(contact):
        a, b = _trim_to_radius(tips, int(a), int(b), radius)
        if b - a + 1 >= min_rows:
            out.append((a, b))
    return out


def _trim_to_radius(tips: np.ndarray, a: int, b: int, radius: float) -> tuple[int, int]:
    """Shrink ``a..b`` until every tip is within `radius` of the middle row's (step 4)."""
    for _ in range(20):
        point = tips[(a + b) // 2]
        far = np.linalg.norm(tips[a : b + 1] - point, axis=1) > radius
        if not far.any():
            break
        near = np.nonzero(~far)[0]
        a, b = a + int(near[0]), a + int(near[-1])
        while a < b and np.linalg.norm(tips[a] - tips[(a + b) // 2]) > radius:
            a += 1
        while b > a and np.linalg.norm(tips[b] - tips[(a + b) // 2]) > radius:
            b -= 1
    return a, b


def detect_plants(clip: Clip, bones: list[str] | tuple[str, ...],
                  params: DetectParams = DetectParams()) -> tuple[Plant, ...]:
    """The plants of `bones` found in the original clip, bone by bone, in time order.

    Raises:
        UsageError: an unknown bone.
    """
    for name in bones:
        if not clip.skeleton.has_bone(name):
            raise UsageError(f"--detect-plants: no bone named {name!r} in skeleton "
                             f"{clip.skeleton.name!r}")
    from ikviewer.edit.resolve import plant_dofs

    fk = forward_kinematics_batch(clip.skeleton, clip.original)
    numbers = clip.frame_numbers
    rotation = clip.skeleton.rotation_mask()
    plants: list[Plant] = []
    for name in bones:
        runs = contact_rows(clip, name, params, fk)
        moved = [d for d in plant_dofs(clip, name).tolist() if rotation[d]]
        steps = np.degrees(np.abs(np.diff(clip.original[:, moved], axis=0)))
        # A glitch between rows r and r + 1: the blend must leave row r + 1 untouched
        # (before a plant) or row r (after one).
        jumps = np.nonzero((steps > params.jump_deg).any(axis=1))[0] if moved else []
        kept: list[tuple[int, int]] = []
        for a, b in runs:  # keep a whole blend between a plant and a glitch: trim the plant
            for r in jumps:
                if r + 1 <= a < r + 1 + params.blend:
                    a = r + 1 + params.blend
                if b - params.blend <= r < b + params.blend or a <= r < b:
                    b = min(b, r - params.blend)
            if b - a + 1 >= max(1, int(round(params.min_seconds / clip.frame_time_s))):
                kept.append((a, b))
        for k, (a, b) in enumerate(kept):
            blend = params.blend
            if k > 0:
                blend = min(blend, (a - kept[k - 1][1] - 1) // 2)
            if k + 1 < len(kept):
                blend = min(blend, (kept[k + 1][0] - b - 1) // 2)
            plants.append(Plant(name, int(numbers[a]), int(numbers[b]), max(int(blend), 0)))
    return tuple(plants)
