"""Step 3 of the direction transfer (`transfer`): a mapped bone's local rotation, chosen among
its candidates along the clip, split into the bone's rotation DOFs and clamped into its limits.

A bone without limits takes the carried rotation. A bone with limits also has the twist-free
rotation and, below a one-DOF child (a knee, an elbow), the two hinge-aligned ones; all are
clamped and scored per frame by how far they point the bone and its mapped children off, and
`coherence.steady_path` chooses one per frame with a cost on the rotation between frames.
"""

from __future__ import annotations

import numpy as np

from ikviewer.edit.retarget.coherence import into_limits, rotation_steps, steady_path
from ikviewer.kinematics.rotations import (
    euler_to_matrix,
    matrix_to_euler_batch,
    rotation_exp,
    rotation_log,
    skew_matrix,
)
from ikviewer.model.skeleton import Skeleton

_GN_STEPS = 6  # Gauss-Newton steps for bones with fewer than three rotation DOFs
# The twist-free rotation replaces the carried one only where it points this much closer.
_TWIST_MARGIN = np.radians(0.5)
# The candidates are chosen along the frames at once: one degree of rotation between two frames
# costs as much as this many degrees of direction miss at one frame.
_JUMP_WEIGHT = 1.0
# The hinge-aligned candidate's twist counts fully from this bend of the child, none below the
# other (radians).
_HINGE_FULL, _HINGE_NONE = np.radians(25.0), np.radians(5.0)
# A switch of candidate that turns the bone this much more than the motion does between the
# two frames is eased over a few frames, at most _EASE_STEP of the difference a frame.
_EASE_MIN, _EASE_STEP = np.radians(10.0), np.radians(5.0)


def smallest_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(..., 3, 3) the smallest rotations taking unit vectors `a` onto unit vectors `b`
    (a half turn about an axis perpendicular to `a` when they are opposite)."""
    a, b = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float))
    v = np.cross(a, b)
    c = np.einsum("...i,...i->...", a, b)
    k = skew_matrix(v)
    opposite = c < -1.0 + 1e-9
    scale = np.where(opposite, 0.0, 1.0 / np.maximum(1.0 + c, 1e-12))
    out = np.eye(3) + k + (k @ k) * scale[..., None, None]
    if np.any(opposite):
        flat = a[opposite]
        helper = np.eye(3)[np.argmin(np.abs(flat), axis=-1)]
        axis = np.cross(flat, helper)
        axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
        out[opposite] = 2.0 * axis[:, :, None] * axis[:, None, :] - np.eye(3)
    return out


def unit(v: np.ndarray) -> np.ndarray:
    """(..., 3) the vectors scaled to length 1 (zero vectors stay zero)."""
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, norm, out=np.zeros_like(v), where=norm > 0)


def hold_local_rotation(bone, skeleton: Skeleton, aim, parent: np.ndarray, children: list,
                    values: np.ndarray) -> np.ndarray:
    """Step 3 for a mapped bone: the carried rotation or, on the frames where it points this
    bone and its mapped children (each at its own best of the two) further from where they
    should than the twist-free one does within the limits, the twist-free rotation (chosen
    along the frames, `coherence.steady_path`). Writes the DOFs into `values`; returns the
    realised local rotation and the chosen one before the limits, both (F, 3, 3)."""
    wanted, rest_dir, desired = aim
    local = np.swapaxes(parent, -1, -2) @ wanted
    if rest_dir is None or not _has_limits(bone):
        return set_rotation_dofs(bone, skeleton, local, values), local
    candidates = [local, _twist_free(rest_dir, parent, desired)]
    for child, (_, child_rest, child_desired) in children:
        if child_rest is not None:
            candidates += _hinge_aligned(rest_dir, parent, desired, child, child_rest,
                                         child_desired)
    options = [(rotation, values.copy()) for rotation in candidates]
    realised, misses = [], []
    for rotation, scratch in options:
        held = set_rotation_dofs(bone, skeleton, rotation, scratch)
        world = parent @ held
        miss = _miss(world @ rest_dir, desired)
        for child, (child_wanted, child_rest, child_desired) in children:
            if child_rest is None:
                continue
            child_miss = []
            for child_local in (np.swapaxes(world, -1, -2) @ child_wanted,
                                _twist_free(child_rest, world, child_desired)):
                child_held = set_rotation_dofs(child, skeleton, child_local, scratch.copy())
                child_miss.append(_miss(world @ child_held @ child_rest, child_desired))
            miss = miss + np.minimum(*child_miss)
        realised.append(held)
        misses.append(miss)
    # [k, from, to]: what a switch turns, held or (what the end bones below without a
    # direction follow: `transfer._carried_below`'s dropped twist) before the limits
    steps = np.maximum(*(np.stack([np.stack([rotation_steps(a, b) for b in table], axis=-1)
                                   for a in table], axis=-2)
                         for table in (realised, candidates)))  # (F - 1, S, S)
    costs = np.stack(misses, axis=1)
    costs[:, 1:] += _TWIST_MARGIN  # the carried rotation unless another is clearly better
    path = steady_path(costs, steps, _JUMP_WEIGHT)
    rows = np.arange(path.size)
    base = int(skeleton.dof_start[bone.index])
    span = slice(base, base + len(bone.dofs))
    values[:, span] = np.stack([scratch[:, span] for _, scratch in options], axis=1)[rows, path]
    held = np.stack(realised, axis=1)
    unclamped = np.stack([rotation for rotation, _ in options], axis=1)
    out, chosen = held[rows, path], unclamped[rows, path]
    if path.size > 1:
        _ease_switches(bone, skeleton, path, held, unclamped, steps, out, chosen, values)
    return out, chosen


def _ease_switches(bone, skeleton: Skeleton, path: np.ndarray, held: np.ndarray,
                   unclamped: np.ndarray, steps: np.ndarray, out: np.ndarray,
                   chosen: np.ndarray, values: np.ndarray) -> None:
    """Where the path switches candidate with a pop (the switch turns the bone `_EASE_MIN`
    more than either candidate turns between those frames), turn from one to the other over
    a few frames around it (a slerp of the two held rotations, about `_EASE_STEP` a frame,
    never past halfway to the next switch), then split into DOFs and clamp again; in place
    on `out`, `chosen` (the unclamped rotations, eased the same way) and `values`."""
    switches = np.flatnonzero(path[1:] != path[:-1]) + 1
    if switches.size == 0:
        return
    count = path.size
    bounds = np.concatenate([[0], (switches[1:] + switches[:-1]) // 2, [count]])
    for n, at in enumerate(switches):
        before, after = path[at - 1], path[at]
        jump = float(steps[at - 1, before, after])
        natural = max(float(steps[at - 1, before, before]), float(steps[at - 1, after, after]))
        if jump - natural < _EASE_MIN:
            continue  # no pop: the motion turns the bone as far between these frames
        half = int(np.ceil(jump / _EASE_STEP / 2.0 - 1e-9))
        first, last = max(at - half, bounds[n]), min(at + half, bounds[n + 1])
        frames = np.arange(first, last)
        weight = ((frames - (at - half)) + 0.5) / (2.0 * half)
        pairs = []
        for table in (held, unclamped):
            a, b = table[frames, before], table[frames, after]
            turn = rotation_log(np.swapaxes(a, -1, -2) @ b) * weight[:, None]
            pairs.append(a @ rotation_exp(turn))
        scratch = values[frames].copy()
        out[frames] = set_rotation_dofs(bone, skeleton, pairs[0], scratch)
        chosen[frames] = pairs[1]
        values[frames] = scratch


def _hinge_aligned(rest_dir: np.ndarray, parent: np.ndarray, desired: np.ndarray, child,
                   child_rest: np.ndarray, child_desired: np.ndarray) -> list[np.ndarray]:
    """The two (F, 3, 3) local rotations pointing the bone along `desired` (world) and turned
    about it so that the child's one rotation axis (a knee's, an elbow's) can bend the child
    onto `child_desired`: the child's rest direction c turns about its axis h on a cone of
    half-angle angle(h, c), so the bone's twist must put that cone through the wanted
    direction. Empty unless the child has exactly one rotation DOF, not along c."""
    rotations = [d for d in child.dofs if d.is_rotation]
    if len(rotations) != 1:
        return []
    h = child.axis_rotation[:, rotations[0].axis]  # in this bone's frame (rest local = I)
    cos_cone = float(np.dot(h, unit(child_rest)))
    if abs(cos_cone) > np.cos(np.radians(45.0)):
        return []  # a twist axis (a wrist's ry): it cannot bend the child anywhere
    free_world = parent @ _twist_free(rest_dir, parent, desired)
    u, v = unit(desired), unit(child_desired)
    h0 = free_world @ h
    along = np.einsum("fi,fi->f", h0, u)
    across = h0 - along[:, None] * u
    size = np.linalg.norm(across, axis=-1)
    e1 = unit(across)
    e2 = np.cross(u, e1)
    a, b = np.einsum("fi,fi->f", e1, v), np.einsum("fi,fi->f", e2, v)
    reach = np.hypot(a, b) * size
    wanted = cos_cone - along * np.einsum("fi,fi->f", u, v)
    spread = np.arccos(np.clip(np.divide(wanted, reach, out=np.zeros_like(reach),
                                         where=reach > 1e-9), -1.0, 1.0))
    centre = np.arctan2(b, a)
    # Near a straight child the plane of the bend, and so this twist, is not defined: from a
    # bend of _HINGE_FULL down to _HINGE_NONE it fades into the twist-free rotation's.
    bend = _miss(u, v)
    weight = np.clip((bend - _HINGE_NONE) / (_HINGE_FULL - _HINGE_NONE), 0.0, 1.0)
    out = []
    for sign in (1.0, -1.0):
        angle = np.angle(np.exp(1j * (centre + sign * spread)))  # in (-pi, pi]
        turn = rotation_exp(u * (weight * angle)[:, None])
        out.append(np.swapaxes(parent, -1, -2) @ turn @ free_world)
    return out


def _twist_free(rest_dir: np.ndarray, parent: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """(F, 3, 3) the local rotation turning the rest direction onto `desired` (world) by the
    smallest rotation in the parent's frame: no twist relative to the target's rest."""
    return smallest_rotation(rest_dir, np.einsum("fji,fj->fi", parent, desired))


def _has_limits(bone) -> bool:
    return any(d.is_rotation and not (np.isinf(lo) and np.isinf(hi))
               for d, (lo, hi) in zip(bone.dofs, bone.limits, strict=True))


def _miss(pointing: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """(F,) angle (radians) between the (F, 3) unit directions."""
    dot = np.einsum("fi,fi->f", unit(pointing), unit(desired))
    return np.arccos(np.clip(dot, -1.0, 1.0))


def set_rotation_dofs(bone, skeleton: Skeleton, local: np.ndarray,
                       values: np.ndarray) -> np.ndarray:
    """Write the rotation DOFs of `bone` closest to the (F, 3, 3) `local` rotation
    (C M C^T) into `values`, clamped into the limits; returns the realised local rotation."""
    rotations = [(k, d) for k, d in enumerate(bone.dofs) if d.is_rotation]
    count = local.shape[0]
    if not rotations:
        return np.broadcast_to(np.eye(3), (count, 3, 3)).copy()
    c = bone.axis_rotation
    wanted_m = c.T @ local @ c
    order = bone.rotation_order
    angles = matrix_to_euler_batch(wanted_m, order)  # (F, 3) about order[0..2]
    slots = [order.index("xyz"[d.axis]) for _, d in rotations]
    present = np.zeros((count, 3))
    present[:, slots] = angles[:, slots]
    if len(rotations) < 3:
        present = _fit_partial(wanted_m, present, slots, order)
    base = int(skeleton.dof_start[bone.index])
    for (k, _), slot in zip(rotations, slots, strict=True):
        column = present[:, slot]
        low, high = bone.limits[k]
        if np.isinf(low) and np.isinf(high):
            present[:, slot] = np.unwrap(column)
        else:
            present[:, slot] = into_limits(column, low, high)
        values[:, base + k] = present[:, slot]
    return c @ euler_to_matrix(present, order) @ c.T


def _fit_partial(wanted: np.ndarray, angles: np.ndarray, slots: list[int],
                 order: str) -> np.ndarray:
    """Gauss-Newton on log(M(angles)^T wanted) over the present slots only."""
    angles = angles.copy()
    h = 1e-6
    for _ in range(_GN_STEPS):
        residual = rotation_log(np.swapaxes(euler_to_matrix(angles, order), -1, -2) @ wanted)
        jac = np.empty(residual.shape + (len(slots),))
        for j, slot in enumerate(slots):
            bumped = angles.copy()
            bumped[:, slot] += h
            moved = rotation_log(np.swapaxes(euler_to_matrix(bumped, order), -1, -2) @ wanted)
            jac[..., j] = (moved - residual) / h
        jt = np.swapaxes(jac, -1, -2)
        normal = jt @ jac + 1e-12 * np.eye(len(slots))
        delta = np.linalg.solve(normal, -(jt @ residual[..., None]))[..., 0]
        angles[:, slots] += delta
    return angles
