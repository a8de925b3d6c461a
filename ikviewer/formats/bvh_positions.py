"""BVH position channels: the two conventions in the wild and the rule that picks one per file.

- ``add`` (three.js's BVHLoader, the Biovision papers, ikviewer before): a joint's translation
  from its parent is OFFSET + its position channels.
- ``replace`` (Blender's importer and exporter): a joint with any position channel is placed
  by the channels alone (absent axes are 0); its OFFSET only shapes the rest pose.

They differ only where a joint with position channels has a non-zero OFFSET. ``auto`` decides
from the file itself (`choose_positions`):

1. Joints below the root that have position channels and a non-zero OFFSET: ``replace`` when
   their channel values lie closer to their OFFSET than to zero, summed over every frame
   (Blender writes OFFSET + the pose's small displacement; ``add`` files hold displacements).
2. Otherwise a root with position channels and a non-zero OFFSET: ``replace`` when frame 1's
   root position equals the OFFSET within 1e-4 x max(1, |OFFSET|).
3. Otherwise ``add`` (the two conventions give the same positions for this file).
"""

from __future__ import annotations

from enum import Enum

import numpy as np

from ikviewer.errors import UsageError
from ikviewer.model import Bone, Skeleton

ROOT_TOLERANCE = 1e-4  # rule 2: |frame 1 - OFFSET| <= this x max(1, |OFFSET|)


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


def choose_positions(skeleton: Skeleton, frames: np.ndarray) -> BVHPositions:
    """The ``auto`` rule of the module docstring.

    Args:
        skeleton: the file's skeleton read as ``add`` (every bone's offset is its OFFSET).
        frames: (F, n_dofs) the file's values (translations in file units).

    Returns:
        `BVHPositions.ADD` or `BVHPositions.REPLACE`.
    """
    positioned = _positioned(skeleton)
    inner = [bone for bone in positioned if not bone.is_root]
    if inner:
        to_offset = to_zero = 0.0
        for bone in inner:
            values = translations(frames, position_columns(skeleton, bone))
            to_offset += float(np.linalg.norm(values - bone.offset, axis=1).sum())
            to_zero += float(np.linalg.norm(values, axis=1).sum())
        return BVHPositions.REPLACE if to_offset < to_zero else BVHPositions.ADD
    if positioned and frames.shape[0]:
        root = positioned[0]
        first = translations(frames[:1], position_columns(skeleton, root))[0]
        tolerance = ROOT_TOLERANCE * max(1.0, float(np.linalg.norm(root.offset)))
        if float(np.linalg.norm(first - root.offset)) <= tolerance:
            return BVHPositions.REPLACE
    return BVHPositions.ADD
