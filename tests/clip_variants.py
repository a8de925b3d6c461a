"""Copies of a real clip as other files would hold it: Z-up, other units, other frame rates.

Each copy is built from the clip's skeleton and values alone (no detector code), and
`tests/test_figure.py` checks by FK that it is the same motion: the Z-up copy's points are
the original's turned by `Y_TO_Z`, the scaled copy's are the original's times the factor, and
a resampled copy's frames are every k-th original frame.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ikviewer.formats.clips import Clip
from ikviewer.kinematics.rotations import euler_to_matrix, matrix_to_euler_batch
from ikviewer.model.skeleton import Skeleton

# +90 degrees about x: a Y-up world's (x, y, z) becomes (x, -z, y), so up is +z.
Y_TO_Z = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def _root_slots(skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray]:
    """(value index of the root's rotation about each letter of its order, of tx, ty, tz)."""
    root = skeleton.bones[0]
    base = int(skeleton.dof_start[0])
    rot = {d.axis: base + k for k, d in enumerate(root.dofs) if d.is_rotation}
    trans = {d.axis: base + k for k, d in enumerate(root.dofs) if not d.is_rotation}
    if len(rot) != 3 or len(trans) != 3:
        raise ValueError("the root needs three rotation and three translation DOFs")
    order = ["xyz".index(c) for c in root.rotation_order]
    return np.array([rot[a] for a in order]), np.array([trans[a] for a in range(3)])


def turned(clip: Clip, rotation: np.ndarray = Y_TO_Z) -> Clip:
    """The clip with its whole world turned by `rotation` (3, 3): the root's values change."""
    skeleton = clip.skeleton
    root = skeleton.bones[0]
    rot_index, trans_index = _root_slots(skeleton)
    values = np.array(clip.original)
    c = root.axis_rotation
    local = euler_to_matrix(values[:, rot_index], root.rotation_order)  # M per frame
    turned_local = c.T @ rotation @ c @ local  # C M' C^T = Q C M C^T
    angles = matrix_to_euler_batch(turned_local, root.rotation_order)
    values[:, rot_index] = np.unwrap(angles, axis=0)
    offset = np.asarray(root.offset)
    values[:, trans_index] = (offset + values[:, trans_index]) @ rotation.T - offset
    return Clip(skeleton, values, clip.frame_numbers, clip.frame_time_s)


def scaled(clip: Clip, factor: float) -> Clip:
    """The clip in other length units: every offset, length and translation times `factor`."""
    skeleton = clip.skeleton
    bones = tuple(dataclasses.replace(b, offset=_frozen(b.offset * factor),
                                      length=b.length * factor) for b in skeleton.bones)
    other = dataclasses.replace(skeleton, bones=bones)
    values = np.array(clip.original)
    values[:, ~skeleton.rotation_mask()] *= factor
    return Clip(other, values, clip.frame_numbers, clip.frame_time_s)


def resampled(clip: Clip, step: int) -> Clip:
    """Every `step`-th frame (frame time times `step`), numbered 1, 2, ... as a BVH's."""
    values = clip.original[::step]
    return Clip(clip.skeleton, values, np.arange(1, values.shape[0] + 1),
                clip.frame_time_s * step)


def _frozen(array: np.ndarray) -> np.ndarray:
    out = np.array(array, dtype=float)
    out.setflags(write=False)
    return out


def with_joint_translations(clip: Clip) -> Clip:
    """The clip with tx, ty, tz channels (all zero) on every joint below the root, as
    Bandai-Namco's files carry six channels on every joint; FK is unchanged."""
    skeleton = clip.skeleton
    bones, columns = [], []
    for bone in skeleton.bones:
        own = list(range(int(skeleton.dof_start[bone.index]),
                         int(skeleton.dof_start[bone.index + 1])))
        if bone.is_root or not bone.dofs:
            bones.append(bone)
            columns += own
            continue
        limits = np.concatenate([np.tile([-np.inf, np.inf], (3, 1)), bone.limits])
        limits.setflags(write=False)
        bones.append(dataclasses.replace(bone, dofs=("tx", "ty", "tz", *bone.dofs),
                                         limits=limits))
        columns += [-1, -1, -1] + own
    from ikviewer.model.skeleton import Dof

    bones = [dataclasses.replace(b, dofs=tuple(Dof(d) for d in b.dofs)) for b in bones]
    other = dataclasses.replace(skeleton, bones=tuple(bones))
    source = np.concatenate([clip.original, np.zeros((clip.n_frames, 1))], axis=1)
    values = source[:, columns]  # column -1 is the appended zero
    return Clip(other, values, clip.frame_numbers, clip.frame_time_s)
