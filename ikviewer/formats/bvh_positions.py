"""BVH position channels: the two conventions in the wild and the rule that picks one per file.

- ``add`` (three.js's BVHLoader, the Biovision papers, ikviewer before): a joint's translation
  from its parent is OFFSET + its position channels.
- ``replace`` (Blender's importer and exporter): a joint with any position channel is placed
  by the channels alone (absent axes are 0); its OFFSET only shapes the rest pose.

They differ only where a joint with position channels has a non-zero OFFSET. ``auto`` decides
from the file itself, always over every frame (`decide_positions`):

1. Joints below the root that have position channels and a non-zero OFFSET: ``replace`` when
   most of them have channel values closer to their OFFSET than to zero, summed over every
   frame (a tie: the sums over all of them decide; sums equal to 1e-9 of the larger are a
   tie, and a tie of the sums is ``add``, so writing a file and reading it back keeps the
   choice). Blender writes OFFSET + the pose's small
   displacement, Bandai-Namco the OFFSET on every joint; ``add`` files hold displacements.
   (Counting joints, not summing their distances, keeps a travelling hips joint below a
   ground-level root, as in Bandai-Namco's files, from outvoting the others.)
2. Otherwise a root with position channels and a non-zero OFFSET. The two readings put the
   whole body exactly OFFSET apart, so:
   a. the floor: when the OFFSET's part along the up axis is more than `FLOOR_SHIFT` of the
      figure's standing height and one reading has the body's floor (the median over frames
      of its lowest point, `ikviewer.kinematics.figure`) within `ON_FLOOR` of the height
      from 0, the reading whose floor is nearer 0 wins: a standing body is never put off its
      floor (a LaFAN1 or Mixamo-through-Blender file, whose root OFFSET is the hips' rest
      position and whose channels hold the absolute hips position, stands at twice its
      height when read as ``add``);
   b. otherwise the values: ``replace`` when the root's channel values lie closer to the
      OFFSET than to zero, summed over every frame.
3. Otherwise ``add`` (the two conventions give the same positions for this file).

The choice and its evidence (one line a user can check against the file) are in the
skeleton's metadata (``bvh_positions``, ``bvh_positions_evidence``).
"""

from __future__ import annotations

from enum import Enum
from typing import NamedTuple

import numpy as np

from ikviewer.errors import UsageError
from ikviewer.kinematics.figure import measure_figure
from ikviewer.model import Bone, Skeleton

FLOOR_SHIFT = 0.1  # rule 2a applies when |OFFSET along up| > this x the standing height
ON_FLOOR = 0.25  # ... and one reading's floor is within this x the height of 0
DECISION_FRAMES = 240  # rule 2a measures at most this many evenly spaced frames
TIE = 1e-9  # two sums this close (relative) are a tie: a write at 15 significant digits
# moves the 16th, and a choice must not flip when a file is written and read back


class BVHPositions(str, Enum):
    """How a BVH file's position channels combine with OFFSET (see the module docstring)."""

    ADD = "add"
    REPLACE = "replace"
    AUTO = "auto"

    @staticmethod
    def parse(value: BVHPositions | str) -> BVHPositions:
        """`value` as a `BVHPositions`; UsageError naming the choices otherwise."""
        try:
            return BVHPositions(str(getattr(value, "value", value)).lower())
        except ValueError:
            choices = ", ".join(p.value for p in BVHPositions)
            raise UsageError(f"BVH positions must be one of {choices}, got {value!r}") from None


def position_columns(skeleton: Skeleton, bone: Bone) -> np.ndarray:
    """(3,) int: the value index of the bone's tx, ty, tz, or -1 where it has none."""
    columns = np.full(3, -1)
    start = int(skeleton.dof_start[bone.index])
    for k, dof in enumerate(bone.dofs):
        if not dof.is_rotation:
            columns[dof.axis] = start + k
    return columns


def translations(frames: np.ndarray, columns: np.ndarray) -> np.ndarray:
    """(F, 3) one joint's position channel values per frame, 0 on axes without a channel."""
    out = np.zeros((frames.shape[0], 3))
    present = columns >= 0
    out[:, present] = frames[:, columns[present]]
    return out


def _positioned(skeleton: Skeleton) -> list[Bone]:
    """Bones with at least one position channel and a non-zero OFFSET."""
    return [
        bone for bone in skeleton.bones
        if any(not d.is_rotation for d in bone.dofs) and np.any(bone.offset != 0.0)
    ]


def positions_differ(skeleton: Skeleton) -> bool:
    """True when ``add`` and ``replace`` place some joint differently (read as ``add``)."""
    return bool(_positioned(skeleton))


class PositionsChoice(NamedTuple):
    """What `decide_positions` chose and why.

    Attributes:
        positions: `BVHPositions.ADD` or `BVHPositions.REPLACE`.
        rule: which rule decided: "inner joints", "root floor", "root values" or "no
            difference".
        evidence: one line with the numbers, e.g. "root: replace puts the floor at 0.4,
            add at 92.3 (height 161.2, up y)".
    """

    positions: BVHPositions
    rule: str
    evidence: str


def _compare(a: float, b: float) -> int:
    """1 when a < b, -1 when b < a, 0 when they are equal within `TIE` of the larger."""
    margin = TIE * max(abs(a), abs(b))
    return 1 if a < b - margin else -1 if b < a - margin else 0


def _closeness(values: np.ndarray, offset: np.ndarray) -> tuple[float, float]:
    """(sum over frames of |values - offset|, of |values|)."""
    return (float(np.linalg.norm(values - offset, axis=1).sum()),
            float(np.linalg.norm(values, axis=1).sum()))


def _root_floor(skeleton: Skeleton, frames: np.ndarray, root: Bone) -> PositionsChoice | None:
    """Rule 2a, or None when it does not decide."""
    rows = np.unique(np.linspace(0, frames.shape[0] - 1,
                                 min(frames.shape[0], DECISION_FRAMES)).round().astype(int))
    values = np.array(frames[rows], dtype=float)
    rotation = skeleton.rotation_mask()
    values[:, rotation] = np.radians(values[:, rotation])
    figure = measure_figure(skeleton, values)  # read as add: the root at OFFSET + channels
    shift = float(root.offset[figure.up_index])
    if not abs(shift) > FLOOR_SHIFT * figure.height_units:
        return None
    floor_add, floor_replace = figure.floor, figure.floor - shift
    if min(abs(floor_add), abs(floor_replace)) > ON_FLOOR * figure.height_units:
        return None
    nearer = _compare(abs(floor_replace), abs(floor_add))
    chosen = BVHPositions.REPLACE if nearer > 0 else BVHPositions.ADD
    return PositionsChoice(chosen, "root floor", (
        f"root OFFSET {_vector(root.offset)}: read as replace the body's floor is at "
        f"{floor_replace:.4g}, as add at {floor_add:.4g} (standing height "
        f"{figure.height_units:.4g}, up {figure.up_axis}, {figure.frames} frames)"))


def _vector(values: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:.4g}" for v in values) + ")"


def decide_positions(skeleton: Skeleton, frames: np.ndarray) -> PositionsChoice:
    """The ``auto`` rule of the module docstring, with its evidence.

    Args:
        skeleton: the file's skeleton read as ``add`` (every bone's offset is its OFFSET).
        frames: (F, n_dofs) the file's values as written (degrees, file units).

    Returns:
        The convention, the rule that decided and the numbers behind it.
    """
    positioned = _positioned(skeleton)
    inner = [bone for bone in positioned if not bone.is_root]
    if inner:
        votes = 0
        to_offset = to_zero = 0.0
        for bone in inner:
            near, far = _closeness(translations(frames, position_columns(skeleton, bone)),
                                   bone.offset)
            votes += _compare(near, far)
            to_offset, to_zero = to_offset + near, to_zero + far
        replace = votes > 0 or (votes == 0 and _compare(to_offset, to_zero) > 0)
        chosen = BVHPositions.REPLACE if replace else BVHPositions.ADD
        nearer = (len(inner) + votes) // 2 if votes >= 0 else (len(inner) - votes) // 2
        return PositionsChoice(chosen, "inner joints", (
            f"{nearer} of {len(inner)} joints below the root with position channels and an "
            f"OFFSET have values nearer their OFFSET than zero over the {frames.shape[0]} "
            f"frames" if replace else
            f"{nearer} of {len(inner)} joints below the root with position channels and an "
            f"OFFSET have values nearer zero than their OFFSET over the {frames.shape[0]} "
            f"frames"))
    if positioned and frames.shape[0]:
        root = positioned[0]
        by_floor = _root_floor(skeleton, frames, root)
        if by_floor is not None:
            return by_floor
        near, far = _closeness(translations(frames, position_columns(skeleton, root)),
                               root.offset)
        chosen = BVHPositions.REPLACE if _compare(near, far) > 0 else BVHPositions.ADD
        return PositionsChoice(chosen, "root values", (
            f"root OFFSET {_vector(root.offset)}: the root's position values are "
            f"{near / frames.shape[0]:.4g} from it and {far / frames.shape[0]:.4g} from zero "
            f"per frame"))
    return PositionsChoice(BVHPositions.ADD, "no difference",
                           "no joint has both position channels and a non-zero OFFSET: add "
                           "and replace read the file alike")


def choose_positions(skeleton: Skeleton, frames: np.ndarray) -> BVHPositions:
    """The convention `decide_positions` picks (see there)."""
    return decide_positions(skeleton, frames).positions
