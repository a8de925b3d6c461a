"""Mirror a pose left to right: each bone takes its partner's pose reflected in the body's
sagittal plane (Blender's "paste pose flipped").

In the model of `ikviewer.model.skeleton` every bone's world rotation is the identity at
rest (``G_i = G_p C_i M_i C_i.T``), so a posed bone's world rotation G_b is its change from
rest. With ``S`` the reflection across the skeleton's rest sagittal plane (normal: the
principal direction of the left-minus-right points of the paired bones at rest: every
rotation zero, the pose's translations kept)
and ``W`` the same plane through the pivot (`mirror_pivot`: the root, or the bone the
limbs branch from) turned by its heading (its lateral axis with the component along
``up_world`` removed, so a pelvis roll is mirrored while the heading stays),
bone b' (b's partner; an unpaired bone is its own) gets the world rotation::

    G'_b' = W @ G_b @ S

which makes every bone vector of the result the mirror image of its partner's, ``W @ v_b``,
when the rest skeleton is symmetric under ``S``. Each G'_b' is turned into the bone's DOF
values top down (the local rotation from the parent's *achieved* world rotation, split into
the bone's rotation order; bones with fewer than three rotation DOFs keep the part their
axes can take), translation DOFs become ``S @ t``, the pivot keeps its place and the bones
above it (a root that stays at the origin) are left as they are. Angles are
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

REST_FIT_DEG = 10.0  # a bone whose rest vectors mirror within this takes the rest reflection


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


def rest_values(skeleton: Skeleton, values: np.ndarray | None = None) -> np.ndarray:
    """(n_dofs,) the rest pose as the mirror sees it: every rotation zero, the translations
    of `values` kept (a BVH that puts its bone lengths in position channels on every joint
    has its skeleton there, not in OFFSET)."""
    rest = np.zeros(skeleton.n_dofs) if values is None else np.array(values, dtype=float)
    rest[skeleton.rotation_mask()] = 0.0
    return rest


def rest_lateral_axis(skeleton: Skeleton, partners: np.ndarray,
                      values: np.ndarray | None = None) -> np.ndarray:
    """(3,) unit vector: the principal direction of the left-minus-right start and end
    points of the paired bones at rest (`rest_values(skeleton, values)`, world). Falls back
    to +X when nothing is paired."""
    rest = forward_kinematics(skeleton, rest_values(skeleton, values))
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


def mirror_pivot(skeleton: Skeleton, partners: np.ndarray) -> int:
    """The bone the mirror turns about: the lowest one whose subtree holds every paired bone
    (CMU: the root; a BVH whose root stays at the origin while "Hips" carries the motion:
    the hips). It and its ancestors keep their place; the mirror plane goes through its
    start, turned with its heading. 0 when nothing is paired."""
    paired = [i for i in range(skeleton.n_bones) if int(partners[i]) != i]
    if not paired:
        return 0
    common = set(skeleton.ancestors(paired[0]))
    for i in paired[1:]:
        common &= set(skeleton.ancestors(i))
    common -= set(paired)
    return max(common)  # tree order: the deepest common ancestor has the largest index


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


def _bone_vectors(skeleton: Skeleton, rest: np.ndarray, b: int, partners: np.ndarray
                  ) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The vectors fixed in bone b's frame (its tail, each child's offset plus its rest
    translation) and the matching ones of its partner (the partner's tail, the offsets of
    its children that partner b's children)."""
    def offset(c: int) -> np.ndarray:
        t = np.zeros(3)
        for n, d in enumerate(skeleton.bones[c].dofs):
            if not d.is_rotation:
                t[d.axis] = rest[skeleton.dof_start[c] + n]
        return skeleton.bones[c].offset + t

    bone, other = skeleton.bones[b], skeleton.bones[int(partners[b])]
    mine, theirs = [bone.tail], [other.tail]
    for c in bone.children:
        if skeleton.bones[int(partners[c])].parent == other.index:
            mine.append(offset(c))
            theirs.append(offset(int(partners[c])))
    keep = [k for k in range(len(mine))
            if np.linalg.norm(mine[k]) > 1e-9 and np.linalg.norm(theirs[k]) > 1e-9]
    return [mine[k] for k in keep], [theirs[k] for k in keep]


def _bone_mirror(mine: list[np.ndarray], theirs: list[np.ndarray], rest_normal: np.ndarray,
                 fallback_normal: np.ndarray, prefer_rest: bool) -> np.ndarray:
    """The improper orthogonal X (det -1) with X @ mine[k] ~ theirs[k].

    With `prefer_rest` (a skeleton with one- or two-DOF bones: they can follow only one
    reflection shared by parent and child), the rest reflection across `rest_normal` when it
    takes every vector within `REST_FIT_DEG` of its partner. Else the best fit when the
    vectors span a plane, else the reflection taking the one direction onto the other (or,
    when that direction maps to itself, the reflection across the plane normal to
    `fallback_normal` made perpendicular to it)."""
    units = [v / np.linalg.norm(v) for v in mine]
    targets = [v / np.linalg.norm(v) for v in theirs]
    rest = _reflection(rest_normal)
    if prefer_rest and all(float(t @ rest @ u) >= math.cos(math.radians(REST_FIT_DEG))
                           for u, t in zip(units, targets, strict=True)):
        return rest
    if len(units) >= 2 and np.linalg.matrix_rank(np.array(units), tol=1e-6) >= 2:
        u, _, vt = np.linalg.svd(sum(np.outer(t, m) for m, t in zip(units, targets,
                                                                     strict=True)))
        flip = -np.linalg.det(u) * np.linalg.det(vt)
        return u @ np.diag([1.0, 1.0, flip]) @ vt
    normal = np.asarray(fallback_normal, dtype=float)
    if units:
        difference = units[0] - targets[0]
        if np.linalg.norm(difference) > 1e-9:
            return _reflection(difference)
        normal = normal - units[0] * float(units[0] @ normal)
    if np.linalg.norm(normal) < 1e-6:
        return np.diag([-1.0, 1.0, 1.0])
    return _reflection(normal)


def _normal_of(reflection: np.ndarray) -> np.ndarray:
    """The axis an improper orthogonal matrix turns over (its eigenvalue -1)."""
    eigenvalues, eigenvectors = np.linalg.eig(reflection)
    return np.real(eigenvectors[:, int(np.argmin(np.real(eigenvalues)))])


def mirror_pose(skeleton: Skeleton, values: np.ndarray, partners: np.ndarray,
                up_world: np.ndarray | Sequence[float] = (0.0, 1.0, 0.0)) -> MirroredPose:
    """The pose `values` mirrored left to right (see the module docstring).

    Args:
        skeleton: the skeleton.
        values: (n_dofs,) the pose (radians, file units).
        partners: (n_bones,) from `partner_indices`.
        up_world: the world's up direction (the heading is kept about it).

    Returns:
        The mirrored values (the pivot's place unchanged) and the largest residual.
    """
    values = np.asarray(values, dtype=float)
    partners = np.asarray(partners, dtype=int)
    fk = forward_kinematics(skeleton, values)
    rotation_world = fk.rotation_bone_to_world
    rest = rest_values(skeleton, values)
    rest_lateral = rest_lateral_axis(skeleton, partners, values)
    up = np.asarray(up_world, dtype=float)
    up = up / np.linalg.norm(up)
    pivot = mirror_pivot(skeleton, partners)
    # Bones with fewer than three rotations follow only the one rest reflection (ASF).
    prefer_rest = any(0 < sum(d.is_rotation for d in bone.dofs) < 3 for bone in skeleton.bones)
    pivot_mirror = _bone_mirror(*_bone_vectors(skeleton, rest, pivot, partners), rest_lateral,
                                rest_lateral, prefer_rest)
    heading_lateral = rotation_world[pivot] @ _normal_of(pivot_mirror)
    flat = heading_lateral - up * float(up @ heading_lateral)
    world_mirror = _reflection(flat if np.linalg.norm(flat) > 1e-6 else heading_lateral)
    lateral_world = _normal_of(world_mirror)
    bone_mirrors = []
    for b in range(skeleton.n_bones):
        fallback = rest_lateral
        mine, _ = _bone_vectors(skeleton, rest, b, partners)
        if mine:  # a rest lateral along the bone says nothing: the pose's, in its frame
            along = mine[0] / np.linalg.norm(mine[0])
            if np.linalg.norm(fallback - along * float(along @ fallback)) < 0.1:
                fallback = rotation_world[b].T @ lateral_world
        bone_mirrors.append(pivot_mirror if b == pivot else
                            _bone_mirror(*_bone_vectors(skeleton, rest, b, partners),
                                         rest_lateral, fallback, prefer_rest))

    keep_place = set(skeleton.ancestors(pivot))  # the pivot and above keep their place
    out = values.copy()
    achieved = np.zeros((skeleton.n_bones, 3, 3))
    residual = 0.0
    above = set(skeleton.ancestors(pivot)[1:])  # bones above the pivot are left alone
    for bone in skeleton.bones:
        b = bone.index
        if b in above:
            achieved[b] = rotation_world[b]
            continue
        source = int(partners[b])
        # X maps the partner's frame vectors onto this bone's: G'_b = W G_source X_source^T.
        wanted_world = world_mirror @ rotation_world[source] @ bone_mirrors[source].T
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
        if rotations:  # a bone without rotations takes what its parent gives
            error = local.T @ wanted_local
            axis = (error[2, 1] - error[1, 2], error[0, 2] - error[2, 0],
                    error[1, 0] - error[0, 1])
            angle = math.atan2(math.hypot(*axis), float(np.trace(error)) - 1.0)  # exact
            residual = max(residual, math.degrees(angle))
        translations = [(n, d) for n, d in enumerate(bone.dofs) if not d.is_rotation]
        if translations and b not in keep_place:
            # start_b - start_parent = G'_parent (offset_b + t'_b) must be the mirror of the
            # partner's: t'_b = X_parent_source (offset_source + t_source) - offset_b.
            parent_source = int(partners[bone.parent])
            t = np.zeros(3)
            for n, d in enumerate(skeleton.bones[source].dofs):
                if not d.is_rotation:
                    t[d.axis] = values[skeleton.dof_start[source] + n]
            mirrored = (bone_mirrors[parent_source] @ (skeleton.bones[source].offset + t)
                        - bone.offset)
            for n, d in translations:
                out[columns[n]] = mirrored[d.axis]
    return MirroredPose(out, partners, residual)


__all__ = ["MirroredPose", "mirror_pivot", "mirror_pose", "partner_indices", "rest_lateral_axis",
           "rest_values"]
