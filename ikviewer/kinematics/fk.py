"""Forward kinematics: world rotation, start and end of every bone, one frame or many.

Implements the model in `ikviewer.model.skeleton` with numpy only. Everything that depends
only on the skeleton is built once per skeleton (`FKPlan`, cached on the skeleton), so one
evaluation is a short, fixed sequence of whole-array numpy calls:

1. Local transforms. Bone i's local rotation C_i @ M_i @ C_i.T is a trilinear function of
   the vectors (1, cos t_k, sin t_k) of its three rotation slots (an elementary rotation
   about a coordinate axis is ``fixed + cos(t) * cos_part + sin(t) * sin_part``). The plan
   stores that function's coefficients, with the bone offset and the homogeneous row in
   the constant term, as one (27, 16) matrix per bone, so all 4x4 local transforms come
   from one batched matrix product (the translation DOFs are then added in place).
2. World transforms, by pointer jumping: every bone holds the transform from its frame to
   the frame of some ancestor; each step composes it with that ancestor's own transform
   and jumps twice as far up. ceil(log2(depth + 1)) steps (4 for a CMU skeleton) of one
   batched 4x4 product each reach the world frame (the number of numpy calls does not
   grow with the number of bones). `FKPlan.world_by_levels` instead walks down the tree
   level by level, one product per bone (a quarter of the products: cheaper for many
   frames, where arithmetic rather than the number of calls is the cost).

Pointer jumping associates the products differently from a bone-by-bone walk, so results
agree with the textbook recursion to rounding (~1e-15 relative), not bit for bit.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np

from ikviewer.errors import PoseError
from ikviewer.kinematics.rotations import AXIS_INDEX, elementary_parts
from ikviewer.model.skeleton import Skeleton

_N_TERMS = 27  # products u0[p] * u1[q] * u2[r], p, q, r in (1, cos, sin)
_BLOCK_FRAMES = 128  # batch FK works on this many frames at a time (measured: 64-128 best)


class FKResult(NamedTuple):
    """World-space result of forward kinematics (leading ``...`` is the frame axis in batch).

    Attributes:
        rotation_bone_to_world: (..., n_bones, 3, 3) G_i.
        start_world: (..., n_bones, 3) bone start points, file length units.
        end_world: (..., n_bones, 3) bone end points (tips), file length units.
    """

    rotation_bone_to_world: np.ndarray
    start_world: np.ndarray
    end_world: np.ndarray


def _rotation_parts(axes: np.ndarray) -> np.ndarray:
    """(n, 3, 3, 3): [b, 0|1|2] = fixed, cos_part, sin_part of R(axes[b], t)."""
    return np.array([elementary_parts(int(a)) for a in axes]).reshape(-1, 3, 3, 3)


class FKPlan:
    """Index tables and coefficients for fast FK of one skeleton. Build once, reuse.

    Attributes:
        skeleton: the skeleton the plan is for.
        rot_value_index: (n_bones + 1, 3) int; the value index of each rotation slot (slot k
            is the k-th factor of the bone's ``rotation_order``), ``n_dofs`` for "absent";
            row n_bones is a sentinel (the world frame).
        trans_value_index: (n_bones + 1, 3) int; the value index of tx, ty, tz, same rules.
        local_basis: (n_bones + 1, 27, 16) coefficients mapping the 27 trilinear terms
            u0[p] * u1[q] * u2[r], u_k = (1, cos, sin) of slot k, to the flattened 4x4 local
            transform without its translation DOFs; built on first use (the numpy FK
            needs it, the compiled kernels' tables do not: a clip edit's reduced model on the
            compiled engine never builds it).
        jump_ancestors: per pointer-jumping step, (n_bones + 1,) int: which bone's current
            transform is composed in front (n_bones = the world sentinel).
        levels: (bone indices, parent indices) per tree depth 1, 2, ...
        tail: (n_bones, 3) ``length * direction`` per bone.
    """

    def __init__(self, skeleton: Skeleton) -> None:
        self.skeleton = skeleton
        n = skeleton.n_bones
        self.n_bones = n
        self.n_dofs = skeleton.n_dofs
        zero_slot = skeleton.n_dofs  # index of an appended 0.0 for absent DOFs
        self.rot_value_index = np.full((n + 1, 3), zero_slot, dtype=np.intp)
        self.trans_value_index = np.full((n + 1, 3), zero_slot, dtype=np.intp)
        slot_axes = np.zeros((n, 3), dtype=int)
        for bone in skeleton.bones:
            base = int(skeleton.dof_start[bone.index])
            order = [AXIS_INDEX[c] for c in bone.rotation_order]
            slot_axes[bone.index] = order
            for k, dof in enumerate(bone.dofs):
                if dof.is_rotation:
                    self.rot_value_index[bone.index, order.index(dof.axis)] = base + k
                else:
                    self.trans_value_index[bone.index, dof.axis] = base + k
        self.offset = np.array([b.offset for b in skeleton.bones]).reshape(n, 3)
        self.tail = np.array([b.tail for b in skeleton.bones]).reshape(n, 3)
        self.axis = np.array([b.axis_rotation for b in skeleton.bones]).reshape(n, 3, 3)
        self._slot_axes = slot_axes

    # The numpy FK's tables below are built on first use: the compiled kernels read only the
    # index tables, offsets, tails and axes above (`ikviewer.ik.compiled.fk_tables`), so a
    # reduced model that only the compiled engine evaluates never builds them.

    @functools.cached_property
    def _sin_value_index(self) -> np.ndarray:
        """(n + 1, 3, 3) int: the value each (slot, term) of ``u`` gathers (0 when absent)."""
        present = self.rot_value_index < self.n_dofs
        return np.repeat(np.where(present, self.rot_value_index, 0)[:, :, None], 3, axis=2)

    @functools.cached_property
    def _sin_mask(self) -> np.ndarray:
        """(n + 1, 3, 3): 0 for the constant term and absent slots, else 1."""
        present = self.rot_value_index < self.n_dofs
        return np.repeat(present[:, :, None], 3, axis=2) * np.array([0.0, 1.0, 1.0])

    @functools.cached_property
    def _sin_bias(self) -> np.ndarray:
        """(n + 1, 3, 3): pi/2 for the (1, cos) terms, 0 for sin."""
        bias = np.zeros((self.n_bones + 1, 3, 3))
        bias[:, :, :2] = np.pi / 2
        return bias

    @functools.cached_property
    def _translations(self) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """(bone, its axes with a translation DOF, their value indices) per translated bone."""
        absent = self.n_dofs
        return [(b, np.nonzero(row < absent)[0], row[row < absent])
                for b, row in enumerate(self.trans_value_index[: self.n_bones])
                if (row < absent).any()]

    @functools.cached_property
    def _tail_homogeneous(self) -> np.ndarray:
        """(n, 4, 1) the tails as homogeneous points."""
        return np.concatenate([self.tail, np.ones((self.n_bones, 1))], axis=1)[..., None]

    @functools.cached_property
    def _depth_and_parents(self) -> tuple[np.ndarray, np.ndarray]:
        skeleton = self.skeleton
        depth = np.zeros(self.n_bones, dtype=int)
        for bone in skeleton.bones[1:]:
            depth[bone.index] = depth[bone.parent] + 1
        return depth, np.array([b.parent for b in skeleton.bones], dtype=np.intp)

    @functools.cached_property
    def levels(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """(bone indices, parent indices) per tree depth 1, 2, ..."""
        depth, parents = self._depth_and_parents
        return [(np.nonzero(depth == d)[0], parents[depth == d])
                for d in range(1, depth.max(initial=0) + 1)]

    @functools.cached_property
    def jump_ancestors(self) -> list[np.ndarray]:
        """Per pointer-jumping step, (n_bones + 1,) int: which bone's current transform is
        composed in front (n_bones = the world sentinel)."""
        depth, parents = self._depth_and_parents
        n = self.n_bones
        ancestor = np.append(np.where(parents < 0, n, parents), n).astype(np.intp)
        steps: list[np.ndarray] = []
        reach = 1  # transforms composed so far along every path (bone's own local one)
        while reach < depth.max(initial=0) + 1:
            steps.append(ancestor)
            ancestor = ancestor[ancestor]
            reach *= 2
        return steps

    @functools.cached_property
    def local_basis(self) -> np.ndarray:
        """(n + 1, 27, 16) basis: flattened local transform (no translation DOFs) = terms @ it."""
        n = self.n_bones
        parts = [_rotation_parts(self._slot_axes[:, k]) for k in range(3)]  # (n, 3, 3, 3) each
        # R = sum_pqr u0[p] u1[q] u2[r] P0[p] @ P1[q] @ P2[r]; then conjugate by C.
        terms = np.einsum("npij,nqjk,nrkl->npqril", *parts).reshape(n, _N_TERMS, 3, 3)
        terms = self.axis[:, None] @ terms @ np.swapaxes(self.axis, -1, -2)[:, None]
        basis = np.zeros((n + 1, _N_TERMS, 4, 4))
        basis[:n, :, :3, :3] = terms
        basis[:n, 0, :3, 3] = self.offset  # term 0 is 1 * 1 * 1: the constant part
        basis[:n, 0, 3, 3] = 1.0
        basis[n, 0] = np.eye(4)  # the world sentinel: identity whatever the inputs
        return basis.reshape(n + 1, _N_TERMS, 16)

    def _local_with_sentinel(self, frames: np.ndarray) -> np.ndarray:
        """(F, n + 1, 4, 4) local transforms; row n is the identity (the world sentinel)."""
        return self._local_bone_major(frames).transpose(1, 0, 2, 3)

    def _local_bone_major(self, frames: np.ndarray) -> np.ndarray:
        """(n + 1, F, 4, 4) local transforms, bone-major; row n is the world sentinel."""
        count = frames.shape[0]
        if self.n_dofs == 0:
            frames = np.zeros((count, 1))  # something to gather (the masks make it 0)
        # u[f, b, slot] = (1, cos t, sin t) = sin(pi/2, t + pi/2, t): one gather, one sin
        # (an absent slot gathers any value and its mask makes t = 0).
        u = np.sin(frames[:, self._sin_value_index] * self._sin_mask + self._sin_bias)
        pair = u[..., 0, :, None] * u[..., 1, None, :]
        terms = (pair[..., None] * u[..., 2, None, None, :]).reshape(count, -1, _N_TERMS)
        # One (27,) @ (27, 16) product per frame and bone: one big (F, 27) @ (27, 16) BLAS
        # product per bone is 4x faster for 500 frames, but its rounding depends on F.
        local = np.matmul(terms.transpose(1, 0, 2)[:, :, None, :], self.local_basis[:, None])
        local = local.reshape(self.n_bones + 1, count, 4, 4)
        for bone, axes, values in self._translations:
            if axes.size == 3:
                local[bone, :, :3, 3] += frames[:, values]
            else:
                local[bone, :, axes, 3] += frames[:, values].T
        return local

    def local_transforms(self, frames: np.ndarray) -> np.ndarray:
        """(F, n_bones, 4, 4) transforms from each bone's frame to its parent's frame."""
        return self._local_with_sentinel(self._check(frames))[:, : self.n_bones]

    def world_transforms(self, frames: np.ndarray) -> np.ndarray:
        """(F, n_bones, 4, 4) bone-to-world transforms [G_i | start_i]."""
        frames = self._check(frames)
        return self._world_with_sentinel(frames)[:, : self.n_bones]

    def _world_with_sentinel(self, frames: np.ndarray) -> np.ndarray:
        """(F, n + 1, 4, 4) bone-to-world transforms by pointer jumping; row n is the
        identity."""
        world = self._local_with_sentinel(frames)
        for ancestor in self.jump_ancestors:
            world = np.matmul(world[:, ancestor], world)
        return world

    def world_by_levels(self, frames: np.ndarray) -> np.ndarray:
        """(F, n + 1, 4, 4) the same transforms walked down the tree level by level, one
        product per bone: more numpy calls than pointer jumping, a quarter of the arithmetic
        for a CMU skeleton (the IK's choice: it is the same for one frame and for many, so a
        frame's result does not depend on the batch it is solved in)."""
        world = self._local_bone_major(frames)  # becomes the world transforms in place
        for bones, parents in self.levels:  # a bone's parent is done before it
            if bones.size == 1:
                b, p = int(bones[0]), int(parents[0])
                np.matmul(world[p], world[b], out=world[b])
            else:
                world[bones] = np.matmul(world[parents], world[bones])
        return world.transpose(1, 0, 2, 3)

    def _check(self, frames: np.ndarray) -> np.ndarray:
        frames = np.asarray(frames, dtype=float)
        if frames.ndim != 2 or frames.shape[1] != self.n_dofs:
            raise PoseError(f"expected values of shape (frames, {self.n_dofs}), got {frames.shape}")
        return frames

    def evaluate(self, frames: np.ndarray) -> FKResult:
        """FK of (F, n_dofs) values; returns arrays with a leading frame axis.

        Long inputs are evaluated in blocks of `_BLOCK_FRAMES` frames, which bounds the
        temporary memory and keeps the working set in cache.
        """
        frames = self._check(frames)
        count = frames.shape[0]
        if count <= _BLOCK_FRAMES:
            return self._evaluate_block(frames)
        n = self.n_bones
        out = FKResult(np.empty((count, n, 3, 3)), np.empty((count, n, 3)), np.empty((count, n, 3)))
        for first in range(0, count, _BLOCK_FRAMES):
            block = self._evaluate_block(frames[first : first + _BLOCK_FRAMES])
            for target, part in zip(out, block, strict=True):
                target[first : first + part.shape[0]] = part
        return out

    def _evaluate_block(self, frames: np.ndarray) -> FKResult:
        world = self._world_with_sentinel(frames)[:, : self.n_bones]
        end = np.matmul(world, self._tail_homogeneous)[..., :3, 0]
        return FKResult(world[..., :3, :3], world[..., :3, 3], end)

    def evaluate_one(self, values: np.ndarray) -> FKResult:
        """FK of one (n_dofs,) pose; arrays without a frame axis."""
        values = np.asarray(values, dtype=float)
        if values.size != self.n_dofs:
            raise PoseError(f"expected {self.n_dofs} pose values, got shape {values.shape}")
        world = self._world_with_sentinel(values.reshape(1, -1))[0, : self.n_bones]
        end = np.matmul(world, self._tail_homogeneous)[..., :3, 0]
        return FKResult(world[:, :3, :3], world[:, :3, 3], end)


def fk_plan(skeleton: Skeleton) -> FKPlan:
    """The (cached) `FKPlan` of a skeleton."""
    return skeleton.cached("fk_plan", lambda: FKPlan(skeleton))


def forward_kinematics(skeleton: Skeleton, values: np.ndarray) -> FKResult:
    """FK of one pose.

    Args:
        skeleton: the skeleton.
        values: (n_dofs,) pose values (radians, file units), e.g. ``Pose.values``.

    Returns:
        `FKResult` with arrays of shapes (n_bones, 3, 3), (n_bones, 3), (n_bones, 3).
    """
    return fk_plan(skeleton).evaluate_one(values)


def forward_kinematics_batch(skeleton: Skeleton, frames: np.ndarray) -> FKResult:
    """FK of many poses at once.

    Args:
        skeleton: the skeleton.
        frames: (n_frames, n_dofs) values, e.g. ``Motion.frames``.

    Returns:
        `FKResult` with a leading n_frames axis on every array.
    """
    return fk_plan(skeleton).evaluate(frames)
