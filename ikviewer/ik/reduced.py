"""The part of a skeleton an IK problem touches: batched FK and the DOF axes, nothing else.

A problem's goals sit on a few bones; only those bones and their ancestors affect them. This
module builds that ancestor-closed sub-skeleton once (cached on the skeleton), so each IK
iteration runs FK over, say, 9 bones instead of 31, and computes the world axis and pivot of
every moving DOF for F frames at once.

Axis of a moving DOF (see `ikviewer.kinematics.jacobian` for the derivation): for rotation
slot k of a bone with rotation order (a, b, c) and axis frame C, the world axis is
``G_parent C R_a(t_a) ... e_k`` (the factors before slot k). Slot 0 gives ``G_parent C e_a``;
slot 2, since ``G_bone = G_parent C R_a R_b R_c C^T`` and ``R_c e_c = e_c``, gives
``G_bone C e_c``; slot 1 gives ``G_parent C R_a(t_a) e_b``, linear in ``(1, cos t_a, sin
t_a)`` (an elementary rotation is ``P0 + cos P1 + sin P2``). So each axis is a world rotation
FK already has times a tabulated vector, turned by at most one angle: two small matrix
products per iteration give them all. A translation DOF moves along ``G_parent e_axis``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ikviewer.kinematics.fk import FKPlan, fk_plan
from ikviewer.kinematics.rotations import AXIS_INDEX, elementary_parts
from ikviewer.model.skeleton import Skeleton


class Frames(NamedTuple):
    """World frames of the reduced bones for F frames.

    Attributes:
        rotation: (F, nb + 1, 3, 3) G per reduced bone; row nb is the identity (world).
        start: (F, nb, 3) bone starts (the pivots), file units.
        tip: (F, nb, 3) bone tips, file units.
    """

    rotation: np.ndarray
    start: np.ndarray
    tip: np.ndarray


class ReducedModel:
    """Ancestor-closed sub-skeleton of some bones, with FK and DOF axes for chosen DOFs.

    Attributes:
        skeleton: the full skeleton.
        bones: (nb,) full-skeleton indices of the reduced bones, tree order.
        value_index: (n_sub,) full value index of each reduced value.
        moving: (n,) position of each moving DOF among the reduced values.
        dof_bone: (n,) reduced bone index of each moving DOF.
        dof_parent: (n,) reduced index of that bone's parent (nb for the world).
        is_rotation: (n,) bool.
        dof_slot: (n,) a rotation's slot in its bone's rotation_order (0 applied last to
            vectors), -1 for translations.
        ancestor: (nb, nb) bool, ``ancestor[g, b]``: b is g or an ancestor of g.
    """

    def __init__(self, skeleton: Skeleton, bone_indices: list[int], moving_dofs: np.ndarray):
        """Args: skeleton; the bones whose frames are needed (full indices); the moving DOFs
        (full value indices; each must belong to one of those bones or their ancestors)."""
        keep: set[int] = set()
        for b in bone_indices:
            keep.update(skeleton.ancestors(int(b)))
        bones = np.array(sorted(keep), dtype=int)
        self.skeleton = skeleton
        self.bones = bones
        self.reduced_index = {int(b): i for i, b in enumerate(bones)}
        self.sub = skeleton.cached(f"reduced:{bones.tobytes().hex()}",
                                   lambda: _sub_skeleton(skeleton, bones))
        self.plan: FKPlan = fk_plan(self.sub)
        self.value_index = np.concatenate(
            [np.arange(skeleton.dof_start[b], skeleton.dof_start[b + 1]) for b in bones]
            + [np.zeros(0, dtype=int)]).astype(int)
        position = {int(v): i for i, v in enumerate(self.value_index)}
        moving_dofs = np.asarray(moving_dofs, dtype=int)
        missing = [int(v) for v in moving_dofs if int(v) not in position]
        if missing:
            raise ValueError(f"moving DOFs {missing} do not lie on the goal bones' paths")
        self.moving = np.array([position[int(v)] for v in moving_dofs], dtype=int)
        nb = len(bones)
        self.n_bones = nb
        owner = np.searchsorted(self.plan.skeleton.dof_start, self.moving, side="right") - 1
        self.dof_bone = owner.astype(int)
        self.dof_parent = np.array([self.sub.bones[b].parent if self.sub.bones[b].parent >= 0
                                    else nb for b in owner], dtype=int)
        self.ancestor = np.zeros((nb, nb), dtype=bool)
        for g in range(nb):
            for a in self.sub.ancestors(g):
                self.ancestor[g, a] = True
        self._tabulate_axes()

    def _tabulate_axes(self) -> None:
        sub = self.sub
        n = self.moving.size
        self.is_rotation = np.zeros(n, dtype=bool)
        self.dof_slot = np.full(n, -1, dtype=int)  # rotations: slot in rotation_order
        self._axis_frame = self.dof_parent.copy()  # whose world rotation carries the axis
        self._axis_angle = np.zeros(n, dtype=int)  # the value the axis turns with (slot 1)
        coefficients = np.zeros((n, 3, 3))  # axis in that frame = (1, cos, sin) @ it
        self._turning = np.zeros(n, dtype=bool)
        for j, v in enumerate(self.moving):
            bone = sub.bones[self.dof_bone[j]]
            dof = bone.dofs[int(v - sub.dof_start[bone.index])]
            if not dof.is_rotation:
                coefficients[j, 0] = np.eye(3)[dof.axis]
                continue
            self.is_rotation[j] = True
            order = [AXIS_INDEX[c] for c in bone.rotation_order]
            slot = order.index(dof.axis)
            self.dof_slot[j] = slot
            own = bone.axis_rotation @ np.eye(3)[dof.axis]
            if slot == 2:  # G_parent C R_a R_b e_c = G_bone C R_c^T e_c = G_bone C e_c
                self._axis_frame[j] = self.dof_bone[j]
                coefficients[j, 0] = own
                continue
            first = [k for k, other in enumerate(bone.dofs)
                     if other.is_rotation and other.axis == order[0]]
            if slot == 0 or not first:  # G_parent C e_a; or slot 0 is absent (angle 0)
                coefficients[j, 0] = own
                continue
            # slot 1: G_parent C R_a(t_a) e_b, with R_a = P0 + cos t_a P1 + sin t_a P2
            self._axis_angle[j] = int(sub.dof_start[bone.index]) + first[0]
            self._turning[j] = True
            parts = elementary_parts(order[0])
            for k in range(3):
                coefficients[j, k] = bone.axis_rotation @ parts[k] @ np.eye(3)[dof.axis]
        self._coefficients = coefficients
        self._any_turning = bool(self._turning.any())
        self._local_axis = coefficients[:, 0]  # (n, 3) the axes when no slot turns
        self._bias = np.array([np.pi / 2, np.pi / 2, 0.0])  # sin(t + bias) = (1, cos, sin)
        self._unit = np.array([0.0, 1.0, 1.0])

    def sub_values(self, values: np.ndarray) -> np.ndarray:
        """(F, n_sub) reduced values from (F, n_dofs) full values."""
        return values[:, self.value_index]

    def frames(self, sub_values: np.ndarray) -> Frames:
        """World frames of the reduced bones at (F, n_sub) values."""
        plan = self.plan
        world = plan.world_by_levels(sub_values)
        tip = np.matmul(world[:, : self.n_bones], plan._tail_homogeneous)[..., :3, 0]
        return Frames(world[..., :3, :3], world[:, : self.n_bones, :3, 3], tip)

    def axes(self, sub_values: np.ndarray, frames: Frames) -> np.ndarray:
        """(F, n, 3) world axis of each moving DOF (unit; translations: their direction)."""
        carrier = frames.rotation[:, self._axis_frame]  # (F, n, 3, 3)
        if not self._any_turning:
            return np.matmul(carrier, self._local_axis[..., None])[..., 0]
        angles = sub_values[:, self._axis_angle]  # (F, n)
        u = np.sin(angles[..., None] * self._unit + self._bias)  # (F, n, 3): 1, cos, sin
        local = np.matmul(u[..., None, :], self._coefficients)  # (F, n, 1, 3)
        return np.matmul(carrier, local.swapaxes(-1, -2))[..., 0]


def reduced_model(skeleton: Skeleton, bone_indices: Sequence[int], moving_dofs: np.ndarray
                  ) -> ReducedModel:
    """The `ReducedModel` of these goal bones and moving DOFs, built once per skeleton (its
    arrays are read-only: problems with the same structure share it, as the command line's
    list of problems and the viewer's goal edits do)."""
    moving = np.asarray(moving_dofs, dtype=int)
    key = (f"reduced_model:{np.unique(np.asarray(bone_indices, dtype=int)).tobytes().hex()}:"
           f"{moving.tobytes().hex()}")

    def build() -> ReducedModel:
        model = ReducedModel(skeleton, list(bone_indices), moving)
        for value in vars(model).values():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
        return model

    return skeleton.cached(key, build)


def _sub_skeleton(skeleton: Skeleton, bones: np.ndarray) -> Skeleton:
    """The skeleton made of `bones` (ancestor-closed, tree order), re-indexed."""
    new_index = {int(b): i for i, b in enumerate(bones)}
    out = []
    for i, b in enumerate(bones):
        bone = skeleton.bones[int(b)]
        out.append(dataclasses.replace(
            bone, index=i, parent=new_index.get(bone.parent, -1),
            children=tuple(new_index[c] for c in bone.children if c in new_index)))
    return Skeleton(name=f"{skeleton.name}[reduced]", bones=tuple(out), units=skeleton.units,
                    source_format=skeleton.source_format)
