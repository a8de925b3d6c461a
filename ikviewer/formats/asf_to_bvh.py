"""ASF/AMC clips as BVH: the same world positions on a skeleton most tools can read.

Joint i of the BVH is ASF bone i (same name; the root is ``root``), placed at the bone's start;
each leaf bone's tip becomes an End Site. With ASF's G_i = G_p C_i M_i C_i^-1, the BVH joint's
world rotation is G_i too, so its local rotation is C_i M_i C_i^-1, written as Euler angles
in the bone's own rotation order (``axis ... XYZ``: ``Zrotation Yrotation Xrotation``); its
OFFSET is the parent's tail (the root's is zero). Only the root has position channels (the
root's start), so the "add" and "replace" readings of the file are the same.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ikviewer.errors import UsageError
from ikviewer.formats.bvh import end_site_name, write_bvh
from ikviewer.kinematics.fk import forward_kinematics_batch
from ikviewer.kinematics.rotations import euler_to_matrix, matrix_to_euler_batch
from ikviewer.model import Bone, Dof, Motion, Skeleton, Units

_ROTATION = {"x": Dof.RX, "y": Dof.RY, "z": Dof.RZ}
BVH_DECIMALS = 6  # digits after the point in the written file (degrees and file lengths)


def _check_convertible(skeleton: Skeleton) -> None:
    if skeleton.source_format != "asf":
        raise UsageError(f"{skeleton.name}: only ASF skeletons are converted to BVH, this one "
                         f"is {skeleton.source_format.upper()}")
    for bone in skeleton.bones[1:]:
        if any(not d.is_rotation for d in bone.dofs):
            raise UsageError(f"bone {bone.name} has translation DOFs; the BVH export writes "
                             "position channels on the root only")


def bvh_skeleton_from_asf(skeleton: Skeleton, scale: float = 1.0) -> Skeleton:
    """The BVH skeleton of `asf_to_bvh`: one joint per bone plus an End Site per leaf.

    Args:
        skeleton: an ASF skeleton (no translation DOFs below the root).
        scale: factor on every length (1: the file's units).

    Returns:
        A skeleton with ``source_format="bvh"``: the ASF's bones at their indices, then one
        End Site per leaf bone (``<bone>_end`` unless taken, see `end_site_name`).
    """
    _check_convertible(skeleton)
    n = skeleton.n_bones
    taken = set(skeleton.names)
    leaves = [bone.index for bone in skeleton.bones if not bone.children]
    end_names = []
    for index in leaves:
        end_names.append(end_site_name(skeleton.bones[index].name, taken))
        taken.add(end_names[-1])
    end_of = {index: n + k for k, index in enumerate(leaves)}
    bones = []
    for bone in skeleton.bones:
        order = bone.rotation_order
        rotations = tuple(_ROTATION[a] for a in order)
        dofs = ((Dof.TX, Dof.TY, Dof.TZ) + rotations) if bone.is_root else rotations
        children = bone.children if bone.children else (end_of[bone.index],)
        bones.append(Bone.create(
            name=bone.name, index=bone.index, parent=bone.parent, children=children,
            offset=np.zeros(3) if bone.is_root else scale * bone.offset,
            direction=bone.direction, length=scale * bone.length, dofs=dofs,
            rotation_order=order,
        ))
    for k, index in enumerate(leaves):
        bones.append(Bone.create(name=end_names[k], index=n + k, parent=index,
                                 offset=scale * skeleton.bones[index].tail))
    metres = skeleton.units.metres_per_unit
    return Skeleton(
        name=skeleton.name, bones=tuple(bones),
        units=Units(length=1.0, angle="deg",
                    metres_per_unit=None if metres is None else metres / scale),
        source_format="bvh",
        metadata={"bvh_positions": "add", "bvh_positions_requested": "add",
                  "bvh_positions_differ": False, "bvh_end_sites": tuple(end_names),
                  "bvh_file_offsets": {}},
    )


def asf_to_bvh(motion: Motion, scale: float = 1.0, frame_time_s: float | None = None) -> Motion:
    """An ASF/AMC clip as a BVH motion with the same world positions (times `scale`).

    Args:
        motion: frames of an ASF skeleton (radians, file units).
        scale: factor on every length, e.g. ``skeleton.units.metres_per_unit`` for metres.
        frame_time_s: seconds per frame; None keeps the motion's (AMC: 1/120 s).

    Returns:
        The motion on `bvh_skeleton_from_asf`: joint i's start is bone i's start x scale,
        each End Site is its leaf bone's end x scale, frame for frame.

    Raises:
        UsageError: a skeleton that is not ASF, or translation DOFs below the root.
    """
    asf = motion.skeleton
    skeleton = bvh_skeleton_from_asf(asf, scale)
    frames = np.asarray(motion.frames, dtype=float)
    n_frames = frames.shape[0]
    out = np.zeros((n_frames, skeleton.n_dofs))
    root_start = forward_kinematics_batch(asf, frames).start_world[:, 0] if n_frames else \
        np.zeros((0, 3))
    for bone in asf.bones:
        values = frames[:, asf.dof_slice(bone.index)]
        angles = np.zeros((n_frames, 3))
        for k, dof in enumerate(bone.dofs):
            if dof.is_rotation:
                angles[:, bone.rotation_order.index("xyz"[dof.axis])] = values[:, k]
        c = bone.axis_rotation
        local = c @ euler_to_matrix(angles, bone.rotation_order) @ c.T
        euler = matrix_to_euler_batch(local, bone.rotation_order)
        if n_frames > 1:
            euler = np.unwrap(euler, axis=0)  # same matrices, no 360-degree jumps
        where = skeleton.dof_slice(bone.index)
        if bone.is_root:
            out[:, where.start:where.start + 3] = scale * root_start
            out[:, where.start + 3:where.stop] = euler
        else:
            out[:, where] = euler
    return Motion(
        skeleton, out, np.arange(1, n_frames + 1),
        motion.frame_time_s if frame_time_s is None else frame_time_s,
    )


def export_bvh(
    path: str | Path, motion: Motion, scale: float = 1.0, frame_time_s: float | None = None,
    protect: tuple[str | Path, ...] = (), decimals: int = BVH_DECIMALS,
) -> Motion:
    """Write an ASF/AMC clip as a BVH file (`asf_to_bvh`, then `write_bvh`), atomically.

    Returns:
        The BVH motion that was written.

    Raises:
        UsageError: as `asf_to_bvh`, or a protected / unwritable destination.
    """
    bvh = asf_to_bvh(motion, scale, frame_time_s)
    write_bvh(path, bvh, protect, decimals=decimals)
    return bvh
