"""Mirror a pose left to right: each bone takes its partner's pose reflected in the body's
sagittal plane (Blender's "paste pose flipped").

In the model of `ikviewer.model.skeleton` every bone's world rotation is the identity at
rest (``G_i = G_p C_i M_i C_i.T``), so a posed bone's world rotation G_b is its change from
rest. With ``S`` the reflection across the skeleton's rest sagittal plane (normal: the
principal direction of the left-minus-right offsets of the paired bones, measured at rest)
and ``W`` the same plane turned by the root's heading (the root's lateral axis with its
component along ``up_world`` removed, so a pelvis roll is mirrored while the heading stays),
bone b' (b's partner; an unpaired bone is its own) gets the world rotation::

    G'_b' = W @ G_b @ S

which makes every bone vector of the result the mirror image of its partner's, ``W @ v_b``,
when the rest skeleton is symmetric under ``S``. Each G'_b' is turned into the bone's DOF
values top down (the local rotation from the parent's *achieved* world rotation, split into
the bone's rotation order; bones with fewer than three rotation DOFs keep the part their
axes can take), translation DOFs become ``S @ t`` and the root stays where it is. Angles are
kept nearest to the bone's current values (an Euler triple and its twin, and whole turns).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from ikviewer.kinematics.fk import forward_kinematics
from ikviewer.kinematics.rotations import AXIS_INDEX, euler_to_matrix, matrix_to_euler
from ikviewer.model.skeleton import Skeleton


class MirroredPose(NamedTuple):
    """The mirrored pose and how exactly the skeleton could take it.

    Attributes:
        values: (n_dofs,) the mirrored DOF values (radians, file units).
        partners: (n_bones,) each bone's partner index (itself when unpaired).
        max_residual_deg: the largest angle between a bone's wanted and achieved local
            rotation (0 up to rounding when every bone's DOFs can take its partner's pose).
    """

    values: np.ndarray
    partners: np.ndarray
    max_residual_deg: float


def partner_indices(skeleton: Skeleton,
                    mirror_name: Callable[[str], str | None]) -> np.ndarray:
    """(n_bones,) int: each bone's mirror partner by name (`mirror_name` gives the other
    side's name or None), itself when the name has no side or the partner is missing."""
    partners = np.arange(skeleton.n_bones)
    for bone in skeleton.bones:
        other = mirror_name(bone.name)
        if other and other != bone.name and skeleton.has_bone(other):
            j = skeleton.index(other)
            if mirror_name(other) == bone.name:  # only true pairs
                partners[bone.index] = j
    return partners


def rest_lateral_axis(skeleton: Skeleton, partners: np.ndarray) -> np.ndarray:
    """(3,) unit vector: the principal direction of the rest left-minus-right start points of
    the paired bones (world, rest pose). Falls back to +X when nothing is paired."""
    rest = forward_kinematics(skeleton, np.zeros(skeleton.n_dofs))
    points = np.concatenate([rest.start_world, rest.end_world])
    n = skeleton.n_bones
    scatter = np.zeros((3, 3))
    for i in range(n):
        j = int(partners[i])
        if j > i:
            for offset in (0, n):
                d = points[offset + i] - points[offset + j]
                scatter += np.outer(d, d)
    if not np.any(scatter):
        return np.array([1.0, 0.0, 0.0])
    eigenvalues, eigenvectors = np.linalg.eigh(scatter)
    return eigenvectors[:, int(np.argmax(eigenvalues))]


def _reflection(normal: np.ndarray) -> np.ndarray:
    normal = normal / np.linalg.norm(normal)
    return np.eye(3) - 2.0 * np.outer(normal, normal)


def _nearest_angle(angle: float, reference: float) -> float:
    return angle + 2.0 * math.pi * round((reference - angle) / (2.0 * math.pi))


def _local_angles(local: np.ndarray, order: str, present: Sequence[int],
                  reference: np.ndarray) -> np.ndarray:
    """Angles (radians) about the axes `present` (indices into `order`) whose product in
    `order` (absent axes zero) best takes `local`, nearest to `reference` (one per present)."""
    if len(present) == 1:  # one axis: the rotation's angle about it
        a = AXIS_INDEX[order[present[0]]]
        i, j = (a + 1) % 3, (a + 2) % 3
        angle = math.atan2(local[j, i] - local[i, j], local[i, i] + local[j, j])
        return np.array([_nearest_angle(angle, float(reference[0]))])
    first = matrix_to_euler(local, order)
    twin = np.array([first[0] + math.pi, math.pi - first[1], first[2] + math.pi])
    best, best_distance = first, math.inf
    for candidate in (first, twin):
        angles = np.array([_nearest_angle(float(candidate[k]), float(reference[n]))
                           for n, k in enumerate(present)])
        if len(present) == 2:  # an absent axis must be zero: rebuild and compare
            full = np.zeros(3)
            full[list(present)] = angles
            distance = np.linalg.norm(euler_to_matrix(full, order) - local) * 1e3
        else:
            distance = 0.0
        distance += float(np.sum((angles - reference) ** 2))
        if distance < best_distance:
            best, best_distance = angles, distance
    return best


def mirror_pose(skeleton: Skeleton, values: np.ndarray, partners: np.ndarray,
                up_world: np.ndarray | Sequence[float] = (0.0, 1.0, 0.0)) -> MirroredPose:
    """The pose `values` mirrored left to right (see the module docstring).

    Args:
        skeleton: the skeleton.
        values: (n_dofs,) the pose (radians, file units).
        partners: (n_bones,) from `partner_indices`.
        up_world: the world's up direction (the heading is kept about it).

    Returns:
        The mirrored values (the root's translation unchanged) and the largest residual.
    """
    values = np.asarray(values, dtype=float)
    partners = np.asarray(partners, dtype=int)
    fk = forward_kinematics(skeleton, values)
    rotation_world = fk.rotation_bone_to_world
    lateral = rest_lateral_axis(skeleton, partners)
    rest_mirror = _reflection(lateral)
    up = np.asarray(up_world, dtype=float)
    up = up / np.linalg.norm(up)
    heading_lateral = rotation_world[0] @ lateral
    heading_lateral = heading_lateral - up * float(up @ heading_lateral)
    if np.linalg.norm(heading_lateral) < 1e-9:  # lateral axis along up: keep it as is
        heading_lateral = rotation_world[0] @ lateral
    world_mirror = _reflection(heading_lateral)

    out = values.copy()
    achieved = np.zeros((skeleton.n_bones, 3, 3))
    residual = 0.0
    for bone in skeleton.bones:
        b = bone.index
        source = int(partners[b])
        wanted_world = world_mirror @ rotation_world[source] @ rest_mirror
        parent_world = np.eye(3) if bone.parent < 0 else achieved[bone.parent]
        c = bone.axis_rotation
        wanted_local = c.T @ parent_world.T @ wanted_world @ c
        columns = np.arange(skeleton.dof_start[b], skeleton.dof_start[b + 1])
        rotations = [(n, d) for n, d in enumerate(bone.dofs) if d.is_rotation]
        order = bone.rotation_order
        if rotations:
            present = [order.index("xyz"[d.axis]) for _, d in rotations]
            reference = values[columns[[n for n, _ in rotations]]]
            angles = _local_angles(wanted_local, order, present, reference)
            out[columns[[n for n, _ in rotations]]] = angles
            full = np.zeros(3)
            full[present] = angles
            local = euler_to_matrix(full, order)
        else:
            local = np.eye(3)
        achieved[b] = parent_world @ c @ local @ c.T
        error = local.T @ wanted_local
        axis = (error[2, 1] - error[1, 2], error[0, 2] - error[2, 0], error[1, 0] - error[0, 1])
        angle = math.atan2(math.hypot(*axis), float(np.trace(error)) - 1.0)  # no acos: exact
        residual = max(residual, math.degrees(angle))
        translations = [(n, d) for n, d in enumerate(bone.dofs) if not d.is_rotation]
        if translations and bone.parent >= 0:
            source_bone = skeleton.bones[source]
            t = np.zeros(3)
            for n, d in enumerate(source_bone.dofs):
                if not d.is_rotation:
                    t[d.axis] = values[skeleton.dof_start[source] + n]
            mirrored = rest_mirror @ t
            for n, d in translations:
                out[columns[n]] = mirrored[d.axis]
    return MirroredPose(out, partners, residual)


__all__ = ["MirroredPose", "mirror_pose", "partner_indices", "rest_lateral_axis"]
