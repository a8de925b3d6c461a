"""Foot-plant detection: the frames where a bone's tip rests on the (local) floor become plants.

Everything is judged in the original clip, along the up axis and against the figure's
standing height H, both measured from the motion (`ikviewer.kinematics.figure`; ``up``
overrides the axis). Every threshold is per second or a share of H, so the same motion at
24, 30, 60 or 120 fps, in metres, centimetres or millimetres, Y-up or Z-up, gives the same
plants. For each bone:

1. speed ``v(t)`` = |tip(t + k) - tip(t - k)| / (2 k dt), k the frames nearest
   `speed_span_s` (0.04 s: 5 frames at 120 fps, 1 at 30), so each rate measures the speed
   over about the same time;
2. the local floor ``floor(t)`` = the `floor_percentile` of the tip heights over the slow
   frames (``v < speed``) within `floor_window_s` of t (all frames there when none is
   slow): it follows a sloping floor (07_05-walk's stance rises about 1 unit) and ignores a
   few glitched frames below it;
3. contact where ``v(t) < speed`` and ``height(t) - floor(t) < height``; contact gaps up to
   `max_gap_s` long are closed when their speed stays below twice the limit;
4. each run is trimmed at its ends until the tip stays within `radius` of its middle frame's
   tip (the plant's point): a heel-off that rolls on the tip is kept (the tip rests), a foot
   that leaves is not pulled back;
5. glitches: a step between two frames where a joint the plant moves (or the root) turns
   faster than `jump_deg_per_s` and `jump_ratio` times faster than the median of the steps
   around it. Turns are measured on the joints' rotations (not their Euler angles), so a
   wrap-around of an angle (359.7 degrees that are really 0.3) is no glitch, and a walk or
   run has none. A plant and its blends never span a glitch (it is split around it), so the
   edit neither smooths nor sharpens a jump of the capture;
6. blends (`blend_s` in frames at the clip's rate, at least `MIN_BLEND`) stay inside the
   clip: a plant starting (ending) closer to the clip's first (last) frame than its blend
   either reaches that frame, when the tip rests there too, or starts (ends) a blend later.
   Two plants of one bone whose blends would meet are merged when their points are within
   `radius` of each other (and no glitch lies between), and otherwise shortened until each
   keeps a blend of at least half of `blend_s` (and `MIN_BLEND` frames).

Defaults, with H the figure's standing height (CMU 07: 27 units, about 1.5 m):
``height = 0.03 H``, ``speed = 0.2 H`` per second (0.34 m/s for a 1.7 m person: a walking
foot's swing moves at 2 H/s or more), ``radius = 0.02 H``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ikviewer.edit.data import Plant
from ikviewer.errors import UsageError
from ikviewer.formats.clips import Clip
from ikviewer.kinematics.figure import Figure, UpAxis, measure_figure
from ikviewer.kinematics.fk import FKResult, forward_kinematics_batch
from ikviewer.kinematics.rotations import euler_to_matrix, rotation_log
from ikviewer.model.skeleton import Skeleton

MIN_BLEND = 3  # frames: a blend of n frames eases n - 1 of them; fewer is a jump


@dataclass(frozen=True)
class DetectParams:
    """Plant detection settings; None means the default scaled by the figure's height H.

    Attributes:
        height: largest height above the local floor, file units (default 0.03 H).
        speed: largest tip speed, file units per second (default 0.2 H).
        radius: largest distance of the original tip from the plant's point, file units
            (default `radius_share` H).
        up: "y" or "z" to override the up axis measured from the motion.
        min_seconds: shortest plant.
        max_gap_s: contact gaps up to this long are closed, seconds.
        speed_span_s: half the time span a speed is measured over, seconds.
        floor_window_s: half-width of the window the local floor is judged over, seconds.
        floor_percentile: percentile of the slow frames' heights taken as the floor.
        blend_s: time eased in and out on each side of a plant, seconds.
        jump_deg_per_s: a joint turning faster than this between two frames (and
            `jump_ratio` times faster than around it) is a glitch, degrees per second.
        jump_ratio: see `jump_deg_per_s`.
        radius_share: the default radius as a share of the figure's height.
    """

    height: float | None = None
    speed: float | None = None
    radius: float | None = None
    up: str | None = None
    min_seconds: float = 0.05
    max_gap_s: float = 0.03
    speed_span_s: float = 0.04
    floor_window_s: float = 1.0
    floor_percentile: float = 20.0
    blend_s: float = 0.1
    jump_deg_per_s: float = 600.0
    jump_ratio: float = 8.0
    radius_share: float = 0.02


class Thresholds(NamedTuple):
    """The thresholds used, in file units and frames at the clip's rate."""

    height: float
    speed: float
    radius: float
    blend: int
    min_rows: int


class Detection(NamedTuple):
    """What detection found and what it assumed.

    Attributes:
        plants: the plants, bone by bone, in time order.
        figure: the up axis and height used.
        thresholds: the thresholds used.
        glitches: per bone, the frame numbers f where a moved joint jumps between f and the
            next frame (plants are kept clear of them).
    """

    plants: tuple[Plant, ...]
    figure: Figure
    thresholds: Thresholds
    glitches: dict[str, tuple[int, ...]]

    def describe(self) -> str:
        """One line for notes: the figure and the thresholds."""
        t = self.thresholds
        return (f"plants judged with {self.figure.describe()}: tip below {t.height:.3g} "
                f"above the local floor, slower than {t.speed:.3g} units/s, within "
                f"{t.radius:.3g} of its point; blends of {t.blend} frames")


def thresholds(figure: Figure, frame_time_s: float,
               params: DetectParams = DetectParams()) -> Thresholds:
    """The thresholds of `params` for a figure and a frame time (defaults scaled by H)."""
    size = figure.height_units
    return Thresholds(
        height=0.03 * size if params.height is None else params.height,
        speed=0.2 * size if params.speed is None else params.speed,
        radius=params.radius_share * size if params.radius is None else params.radius,
        blend=max(MIN_BLEND, int(round(params.blend_s / frame_time_s))),
        min_rows=max(1, int(round(params.min_seconds / frame_time_s))),
    )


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
    return [(int(a), int(b)) for a, b in
            zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0] - 1, strict=True)]


def tip_speed(tips: np.ndarray, frame_time_s: float, span_s: float) -> np.ndarray:
    """(F,) speed of (F, 3) points over +-k frames, k nearest `span_s` (>= 1), per second."""
    count = tips.shape[0]
    k = max(1, int(round(span_s / frame_time_s)))
    rows = np.arange(count)
    ahead, behind = np.minimum(rows + k, count - 1), np.maximum(rows - k, 0)
    frames = np.maximum(ahead - behind, 1)
    return np.linalg.norm(tips[ahead] - tips[behind], axis=1) / (frames * frame_time_s)


def contact_rows(clip: Clip, bone: str, params: DetectParams = DetectParams(),
                 fk: FKResult | None = None, figure: Figure | None = None) -> list[tuple[int, int]]:
    """(first, last) rows of each resting stretch of `bone`'s tip (steps 1-4)."""
    skeleton = clip.skeleton
    index = skeleton.index(bone)
    fk = forward_kinematics_batch(skeleton, clip.original) if fk is None else fk
    figure = _figure(clip, params, fk) if figure is None else figure
    limits = thresholds(figure, clip.frame_time_s, params)
    if clip.n_frames < 2:
        return []
    dt = clip.frame_time_s
    tips = fk.end_world[:, index]
    up = figure.up_index
    speed = tip_speed(tips, dt, params.speed_span_s)
    slow = speed < limits.speed
    half = max(1, int(round(params.floor_window_s / dt)))
    floor = local_floor(tips[:, up], slow, half, params.floor_percentile)
    low = tips[:, up] - floor < limits.height
    contact = slow & low
    near = (speed < 2.0 * limits.speed) & low
    max_gap = int(round(params.max_gap_s / dt))
    for first, last in _runs(~contact):  # close short, near-threshold gaps (not a jump)
        inside = first > 0 and last < contact.size - 1
        if inside and last - first + 1 <= max_gap and near[first : last + 1].all():
            contact[first : last + 1] = True
    out = []
    for a, b in _runs(contact):
        a, b = _trim_to_radius(tips, a, b, limits.radius)
        if b - a + 1 >= limits.min_rows:
            out.append((a, b))
    return out


def _trim_to_radius(tips: np.ndarray, a: int, b: int, radius: float) -> tuple[int, int]:
    """Shrink ``a..b`` until every tip is within `radius` of the middle row's (step 4)."""
    for _ in range(50):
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


def _local_rotations(skeleton: Skeleton, values: np.ndarray, bone: int) -> np.ndarray | None:
    """(F, 3, 3) the bone's rotation from its DOF values (its order), None without any."""
    b = skeleton.bones[bone]
    base = int(skeleton.dof_start[bone])
    by_axis = {d.axis: base + k for k, d in enumerate(b.dofs) if d.is_rotation}
    if not by_axis:
        return None
    order = "".join(c for c in b.rotation_order if "xyz".index(c) in by_axis)
    return euler_to_matrix(values[:, [by_axis["xyz".index(c)] for c in order]], order)


def turn_speed_deg(skeleton: Skeleton, values: np.ndarray, bone: int,
                   frame_time_s: float) -> np.ndarray:
    """(F - 1,) how fast the bone's own rotation turns between consecutive frames, deg/s
    (the angle of ``M(t)^T M(t + 1)``: wrap-around and gimbal flips of Euler angles cost
    nothing). Zeros for a bone without rotation DOFs."""
    rotations = _local_rotations(skeleton, values, bone)
    if rotations is None or values.shape[0] < 2:
        return np.zeros(max(values.shape[0] - 1, 0))
    step = np.swapaxes(rotations[:-1], -1, -2) @ rotations[1:]
    return np.degrees(np.linalg.norm(rotation_log(step), axis=-1)) / frame_time_s


def glitch_rows(clip: Clip, bone: str, params: DetectParams = DetectParams()) -> np.ndarray:
    """Rows r where a joint a plant of `bone` moves, or the root, jumps between r and r + 1
    (step 5 of the module docstring)."""
    skeleton = clip.skeleton
    dt = clip.frame_time_s
    path = skeleton.ancestors(skeleton.index(bone))  # the bone, ..., the root
    half = max(2, int(round(0.05 / dt)))
    jumps: set[int] = set()
    for b in path:
        speed = turn_speed_deg(skeleton, clip.original, b, dt)
        for r in np.nonzero(speed > params.jump_deg_per_s)[0].tolist():
            around = np.r_[speed[max(0, r - half):r], speed[r + 1:r + 1 + half]]
            if not around.size or speed[r] > params.jump_ratio * max(np.median(around), 1e-9):
                jumps.add(r)
    return np.array(sorted(jumps), dtype=int)


def _figure(clip: Clip, params: DetectParams, fk: FKResult) -> Figure:
    up = None if params.up is None else UpAxis.parse(params.up)
    return measure_figure(clip.skeleton, clip.original, up=up, fk=fk)


def _split_at_glitches(runs: list[tuple[int, int]], jumps: np.ndarray,
                       blend: int) -> list[tuple[int, int]]:
    """Runs split so no plant's changed rows (a - blend + 1 .. b + blend - 1) hold both rows
    of a glitch step (r, r + 1)."""
    out = []
    for a, b in runs:
        pieces = [(a, b)]
        for r in jumps.tolist():
            kept = []
            for p, q in pieces:
                if p - blend + 1 <= r and r + 1 <= q + blend - 1:
                    kept += [(p, min(q, r - blend + 1)), (max(p, r + blend), q)]
                else:
                    kept.append((p, q))
            pieces = [(p, q) for p, q in kept if q >= p]
        out += pieces
    return out


def _fit_clip_ends(runs: list[tuple[int, int]], tips: np.ndarray, blend: int,
                   radius: float) -> list[tuple[int, int]]:
    """Runs whose blends stay inside the clip (step 6)."""
    last_row = tips.shape[0] - 1
    out = []
    for a, b in runs:
        point = tips[(a + b) // 2]
        if 0 < a < blend - 1:
            resting = np.linalg.norm(tips[:a] - point, axis=1).max() <= radius
            a = 0 if resting else blend - 1
        if last_row - blend + 1 < b < last_row:
            resting = np.linalg.norm(tips[b + 1:] - point, axis=1).max() <= radius
            b = last_row if resting else last_row - blend + 1
        if b >= a:
            out.append((a, b))
    return out


def _space_plants(runs: list[tuple[int, int]], tips: np.ndarray, blend: int, radius: float,
                  min_rows: int, jumps: np.ndarray) -> list[tuple[int, int, int]]:
    """(a, b, blend) per plant of one bone: neighbours merged (never across a glitch) or
    shortened (step 6)."""
    least = max(MIN_BLEND, blend // 2)
    runs = sorted(runs)
    merged: list[tuple[int, int]] = []
    for a, b in runs:
        if merged:
            p, q = merged[-1]
            gap = a - q - 1
            close = np.linalg.norm(tips[(p + q) // 2] - tips[(a + b) // 2]) <= radius
            close = close and not ((jumps >= q) & (jumps < a)).any()
            if gap // 2 < least and close:
                merged[-1] = (p, b)
                continue
            if gap // 2 < least:  # shorten both until each side keeps `least` frames
                need = 2 * least - gap
                q2, a2 = q - (need + 1) // 2, a + need // 2
                merged[-1] = (p, q2)
                a = a2
        merged.append((a, b))
    merged = [(a, b) for a, b in merged if b - a + 1 >= min_rows]
    out = []
    for k, (a, b) in enumerate(merged):
        n = blend
        if k > 0:
            n = min(n, (a - merged[k - 1][1] - 1) // 2)
        if k + 1 < len(merged):
            n = min(n, (merged[k + 1][0] - b - 1) // 2)
        out.append((a, b, max(int(n), 0)))
    return out


def detect(clip: Clip, bones: list[str] | tuple[str, ...],
           params: DetectParams = DetectParams(), figure: Figure | None = None) -> Detection:
    """The plants of `bones` found in the original clip, and what was assumed.

    Args:
        clip: the clip (only `original` is read).
        bones: the bones whose tips rest (feet, toes).
        params: thresholds (None fields scale with the figure).
        figure: the figure when the caller measured it (else measured, with ``params.up``).

    Raises:
        UsageError: an unknown bone or up axis.
    """
    for name in bones:
        if not clip.skeleton.has_bone(name):
            raise UsageError(f"--detect-plants: no bone named {name!r} in skeleton "
                             f"{clip.skeleton.name!r}")
    fk = forward_kinematics_batch(clip.skeleton, clip.original)
    figure = _figure(clip, params, fk) if figure is None else figure
    limits = thresholds(figure, clip.frame_time_s, params)
    numbers = clip.frame_numbers
    plants: list[Plant] = []
    glitches: dict[str, tuple[int, ...]] = {}
    for name in bones:
        tips = fk.end_world[:, clip.skeleton.index(name)]
        runs = contact_rows(clip, name, params, fk, figure)
        jumps = glitch_rows(clip, name, params)
        glitches[name] = tuple(int(numbers[r]) for r in jumps.tolist())
        runs = _fit_clip_ends(runs, tips, limits.blend, limits.radius)
        runs = _split_at_glitches(runs, jumps, limits.blend)
        for a, b, n in _space_plants(runs, tips, limits.blend, limits.radius,
                                     limits.min_rows, jumps):
            plants.append(Plant(name, int(numbers[a]), int(numbers[b]), n))
    return Detection(tuple(plants), figure, limits, glitches)


def detect_plants(clip: Clip, bones: list[str] | tuple[str, ...],
                  params: DetectParams = DetectParams()) -> tuple[Plant, ...]:
    """The plants of `detect` alone (see the module docstring).

    Raises:
        UsageError: an unknown bone or up axis.
    """
    return detect(clip, bones, params).plants
