"""The figure a clip shows: its up axis, standing height and floor, measured from the motion.

Real files put "up" along Y or along Z, and their rest poses need not stand (LaFAN1's rest
skeleton lies along +X), so everything that means "height" or "floor" is measured here from
the FK of the clip's frames (every bone's start and tip but the root's, see `body_points`;
world, file units):

- **up axis** (Y or Z): the one of the two along which the body's per-frame extent (highest
  point minus lowest) is larger at the median frame; a standing or moving person is taller
  than wide or deep. When the two medians are within 15% of each other (a T-pose, someone
  lying down), the axis whose per-frame lowest point stays flatter over the clip (smaller
  spread of the lowest point, relative to the extent) wins: feet return to one floor, while a
  horizontal axis' lowest point travels with the body. When neither cue decides, Y (the BVH
  and ASF convention) is assumed and `evidence` says so.
- **floor**: the median over frames of the lowest point along the up axis (robust to a few
  glitched frames below the floor and to jumps above it).
- **height**: the 80th percentile over frames of the per-frame extent along the up axis
  (a standing person's head-to-toe height; the percentile ignores crouched frames and a few
  frames with the arms raised).

An explicit ``up="y"|"z"`` (``--up``) overrides the detection; height and floor are then
measured along it. Without frames (a skeleton alone) the rest pose is measured.
At most `MAX_FRAMES` evenly spaced frames are evaluated.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from ikviewer.errors import UsageError
from ikviewer.kinematics.fk import FKResult, forward_kinematics_batch
from ikviewer.model.skeleton import Skeleton

MAX_FRAMES = 2000
_AMBIGUOUS_RATIO = 1.15  # extents closer than this do not decide the up axis
_FLATNESS_RATIO = 1.5  # nor do floor spreads closer than this
_HEIGHT_PERCENTILE = 80.0


class UpAxis(str, Enum):
    """A world axis taken as up."""

    Y = "y"
    Z = "z"

    @property
    def index(self) -> int:
        """1 for Y, 2 for Z (the coordinate index in world points)."""
        return 1 if self is UpAxis.Y else 2

    @staticmethod
    def parse(text: str | UpAxis, where: str = "--up") -> UpAxis:
        """The axis named `text` ("y" or "z", any case).

        Raises:
            UsageError: any other name (the message names `where`).
        """
        if isinstance(text, UpAxis):
            return text
        try:
            return UpAxis(str(text).strip().lower())
        except ValueError:
            raise UsageError(f"{where}: expected y or z, got {text!r}") from None


class FigureSource(str, Enum):
    """Where the up axis came from."""

    MOTION = "motion"
    OVERRIDE = "override"
    REST_POSE = "rest pose"


@dataclass(frozen=True)
class Figure:
    """What was measured of the figure, and how.

    Attributes:
        up_axis: "y" or "z".
        height_units: standing height along the up axis, file length units (> 0).
        floor: the floor's coordinate along the up axis, file length units.
        source: "motion" (up axis detected from the frames), "override" (given by the
            caller), or "rest pose" (no frames: the rest pose was measured and Y assumed
            unless its shape decided).
        evidence: one line a user can check, e.g. "median extent y 1.64, z 0.41 over 517
            frames".
        frames: how many frames were measured.
    """

    up_axis: str
    height_units: float
    floor: float
    source: str
    evidence: str
    frames: int

    @property
    def up_index(self) -> int:
        """The up axis' coordinate index: 1 (Y) or 2 (Z)."""
        return UpAxis(self.up_axis).index

    def describe(self) -> str:
        """A short sentence for notes: ``up z (motion), height 161.2, floor 0.03``."""
        return (f"up {self.up_axis} ({self.source}), height {self.height_units:.4g}, "
                f"floor {self.floor:.4g}")


def measure_points(points_world: np.ndarray, up: str | UpAxis | None = None,
                   rest_pose: bool = False) -> Figure:
    """The figure of world points (see the module docstring).

    Args:
        points_world: (F, P, 3) points of the body per frame, file units (F >= 1).
        up: "y" | "z" to override the detection, or None to detect.
        rest_pose: the points are the rest pose, not motion (only changes `source`).

    Raises:
        UsageError: an `up` other than y or z; no finite points.
    """
    points = np.asarray(points_world, dtype=float)
    if points.ndim != 3 or points.shape[-1] != 3 or points.shape[0] == 0 or points.shape[1] == 0:
        raise UsageError(f"figure: expected (frames, points, 3) points, got {points.shape}")
    finite = np.isfinite(points).all(axis=(1, 2))
    if not finite.any():
        raise UsageError("figure: no frame has finite points")
    points = points[finite]
    low = points.min(axis=1)  # (F, 3)
    extent = points.max(axis=1) - low  # (F, 3)
    median_extent = np.median(extent, axis=0)
    n = points.shape[0]
    if up is not None:
        axis = UpAxis.parse(up)
        source = FigureSource.OVERRIDE
        evidence = f"up {axis.value} given"
    else:
        axis, evidence = _detect(low, extent, median_extent)
        source = FigureSource.REST_POSE if rest_pose else FigureSource.MOTION
    k = axis.index
    height = float(np.percentile(extent[:, k], _HEIGHT_PERCENTILE))
    if not height > 0.0:  # a flat figure along up: fall back to its largest extent
        height = float(max(median_extent.max(), 1.0))
        evidence += f"; no extent along {axis.value}, height from the largest extent"
    floor = float(np.median(low[:, k]))
    evidence += f"; median extent x {median_extent[0]:.4g} y {median_extent[1]:.4g} " \
                f"z {median_extent[2]:.4g} over {n} frame{'s' if n != 1 else ''}"
    return Figure(axis.value, height, floor, source.value, evidence, n)


def _detect(low: np.ndarray, extent: np.ndarray,
            median_extent: np.ndarray) -> tuple[UpAxis, str]:
    """(up axis, why) from the per-frame lowest points (F, 3) and extents (F, 3)."""
    ey, ez = float(median_extent[1]), float(median_extent[2])
    big, small = max(ey, ez), min(ey, ez)
    if big > 0 and (small <= 0 or big / small >= _AMBIGUOUS_RATIO):
        axis = UpAxis.Y if ey >= ez else UpAxis.Z
        return axis, f"up {axis.value}: the taller median extent"
    if low.shape[0] > 1 and big > 0:
        # Spread of the lowest point over the clip, relative to the body's size.
        spread = np.percentile(low, 90, axis=0) - np.percentile(low, 10, axis=0)
        sy, sz = float(spread[1]) / big, float(spread[2]) / big
        if max(sy, sz) > _FLATNESS_RATIO * min(sy, sz) and max(sy, sz) > 0.02:
            axis = UpAxis.Y if sy < sz else UpAxis.Z
            return axis, (f"up {axis.value}: extents alike, the flatter floor "
                          f"(lowest-point spread y {sy:.3g}, z {sz:.3g} of the extent)")
    return UpAxis.Y, "up y assumed: neither the extents nor the floor decide"


def body_points(fk: FKResult) -> np.ndarray:
    """(..., 2 n_bones - 2, 3) every bone's start and tip but the root's (world, file units).

    The root's own points are left out: in some files (Bandai-Namco's) the root stays at the
    world origin while the hips, its child, walk away, and the body is what they carry. A
    root's tip is its child's start anyway (or its own start, in ASF). A one-bone skeleton
    keeps its points.
    """
    first = 1 if fk.start_world.shape[-2] > 1 else 0
    return np.concatenate([fk.start_world[..., first:, :], fk.end_world[..., first:, :]],
                          axis=-2)


_STILL_FRACTION = 1e-6  # a root moving less than this fraction of the body's size stays put
_TRAVEL_FRACTION = 0.01  # a child moving more than this fraction of it travels


def followed_bone(skeleton: Skeleton, fk: FKResult) -> int:
    """The bone whose start a view follows through a clip: the root, or, when the root stays
    put over the clip while a child of it travels (Bandai-Namco's joint_Root at the world
    origin under Hips that walk 4 m), the child that travels furthest.

    Args:
        skeleton: the skeleton.
        fk: FK of the clip's frames, (F, n_bones, 3) starts and tips (world, file units).

    Returns:
        A bone index (0, the root, for a single frame or a root that moves).
    """
    starts = np.asarray(fk.start_world, dtype=float)
    children = skeleton.bones[0].children
    if starts.ndim != 3 or starts.shape[0] < 2 or not children:
        return 0
    points = body_points(fk).reshape(-1, 3)
    points = points[np.isfinite(points).all(axis=1)]
    size = float(np.ptp(points, axis=0).max()) if len(points) else 0.0
    with np.errstate(invalid="ignore"):
        travel = np.nan_to_num(np.linalg.norm(starts - starts[:1], axis=-1)).max(axis=0)
    if not size > 0.0 or travel[0] > _STILL_FRACTION * size:
        return 0
    furthest = max(children, key=lambda child: float(travel[child]))
    return int(furthest) if travel[furthest] > _TRAVEL_FRACTION * size else 0


def measure_figure(skeleton: Skeleton, values: np.ndarray | None = None,
                   up: str | UpAxis | None = None, fk: FKResult | None = None) -> Figure:
    """The figure of a clip: `skeleton` posed by each row of `values` (see the module doc).

    Args:
        skeleton: the skeleton.
        values: (F, n_dofs) clip values (DOF units: radians, file units), or None to measure
            the rest pose.
        up: "y" | "z" to override the up-axis detection, None to detect.
        fk: FK of every row of `values` when the caller has it (then `values` is only used
            for its frame count).

    Raises:
        UsageError: an `up` other than y or z.
    """
    if values is None and fk is None:
        rest = forward_kinematics_batch(skeleton, np.zeros((1, skeleton.n_dofs)))
        return measure_points(body_points(rest), up, rest_pose=True)
    count = (fk.end_world.shape[0] if fk is not None else np.asarray(values).shape[0])
    rows = np.unique(np.linspace(0, count - 1, min(count, MAX_FRAMES)).round().astype(int))
    if fk is None:
        fk = forward_kinematics_batch(skeleton, np.asarray(values, dtype=float)[rows])
        rows = slice(None)
    return measure_points(body_points(FKResult(*(part[rows] for part in fk))), up)
