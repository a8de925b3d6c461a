"""The goals solver's iterations compiled with numba (imported only by `ikviewer.ik.compiled`).

`run_packed` (called by `entry.run_frame_entry`, the one entry, with the pack's address)
does what `Engine.advance`, `Engine.stalled` and `Engine.done` do for each live frame, in a
loop of up to `n_iterations` per frame, for the problems `compiled.supports` accepts (the
dls method: chains, several goals, pins, the anchor's re-derived root, the posture and its settling,
the pole, aim and centre-of-mass goals' rows (`goal_rows.row_terms`), batches of these):
the same formulas in the same order, written out per frame as scalar loops instead of
~200 small numpy operations per iteration. Frames are
independent (a frame's result never depends on its batch). The arguments are declared once,
in `abi.ARGS`, and read from the pack by name (``argument(pack, "epsilon")``) or through its
named tuples (``goals.pos_bones``, in the kernels given a group);
every argument is a C-contiguous float64/int64/bool array or a scalar, so one compiled
signature serves every problem (numba's cache keeps it across processes). The constants of
the iteration come in `options` too (`ikviewer.ik.rules`: nothing here to keep in step).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types

from ikviewer.ik.compiled.goal_rows import row_terms
from ikviewer.ik.compiled.units import CALLABLE as _CALLABLE
from ikviewer.ik.compiled.units import HELPER as _HELPER
from ikviewer.ik.compiled.units import INNER as _INNER
from ikviewer.ik.compiled.units import (
    Unit,
    argument,
    array_at,
    group_at,
    kinds,
    tuple_of,
    write_argument,
)

_CACHE = True
# the kernels' own tuples, as units' signatures name them: an evaluation's state
# (`_carve_state`), the damped solves' work space (`workspace`), `_carve_work`'s work arrays
_STATE = tuple_of("f3", "f2", "f2", "f2", "f2", "f1", "f2", "f1", "f1", "f2")
_WORKSPACE = tuple_of("f2", "f2", "f1", "f2", "f1", *["f1"] * 9, "f2")
_WORK = tuple_of("f2", "f1", "f1", "f1", "f1", "f1", "f1", "f1", _WORKSPACE, "f2", "f2", "f3",
                 _STATE, _STATE, _STATE, "f1", "f1", "f1", "f1")
_TOTAL = types.Tuple((types.float64, types.boolean))  # (a weighted total, reached)


@njit(**_INNER)
def _fk(x, fk, world, tips, dof_axes):
    """World transforms (nb + 1, 4, 4; row nb the identity) and tips (nb, 3) at values x,
    and dof_axes (n_values, 3): the world axis of each value's DOF (a rotation's: the column
    of G_p C R_0 .. R_(k-1) it turns about; a translation's: G_p's column), the Jacobian's
    axes (`ReducedModel.axes` by another road: the tests compare).

    Bone b's rotation is G_b = G_p C R_0(t_0) R_1(t_1) R_2(t_2) C^T (slot k the k-th factor of
    its rotation order, absent slots skipped) and its start s_b = s_p + G_p (offset + t): the
    elementary rotations turn two columns of G_p C in place (12 products each) instead of
    summing a (27, 16) trilinear basis (432); C is skipped where it is the identity (BVH).
    `fk`: `abi.FK`, as `compiled.fk_tables` builds it."""
    rot_value, rot_axis, axis_frame, plain = fk.rot_value, fk.rot_axis, fk.axis_frame, fk.plain
    offset, trans_value, parents, tail_axis = fk.offset, fk.trans_value, fk.parents, \
        fk.tail_axis
    nb = parents.shape[0]
    for i in range(4):
        for j in range(4):
            world[nb, i, j] = 1.0 if i == j else 0.0
    for b in range(nb):
        p = parents[b]
        if p < 0:
            p = nb  # the world sentinel
        # the start: s_p + G_p (offset + t)
        o0, o1, o2 = offset[b, 0], offset[b, 1], offset[b, 2]
        for q in range(3):
            v = trans_value[b, q]
            if v >= 0:
                for i in range(3):
                    dof_axes[v, i] = world[p, i, q]
        if trans_value[b, 0] >= 0:
            o0 += x[trans_value[b, 0]]
        if trans_value[b, 1] >= 0:
            o1 += x[trans_value[b, 1]]
        if trans_value[b, 2] >= 0:
            o2 += x[trans_value[b, 2]]
        for i in range(3):
            world[b, i, 3] = world[p, i, 3] + (world[p, i, 0] * o0 + world[p, i, 1] * o1
                                               + world[p, i, 2] * o2)
        # W = G_p C, then W R_0 R_1 R_2 in place
        if plain[b]:
            for i in range(3):
                for j in range(3):
                    world[b, i, j] = world[p, i, j]
        else:
            for i in range(3):
                g0, g1, g2 = world[p, i, 0], world[p, i, 1], world[p, i, 2]
                for j in range(3):
                    world[b, i, j] = (g0 * axis_frame[b, 0, j] + g1 * axis_frame[b, 1, j]
                                      + g2 * axis_frame[b, 2, j])
        for k in range(3):
            v = rot_value[b, k]
            if v < 0:
                continue
            t = x[v]
            c, s = math.cos(t), math.sin(t)
            a = rot_axis[b, k]
            ci, cj = (a + 1) % 3, (a + 2) % 3
            for i in range(3):  # (column a: the axis, which the turn leaves as it is)
                dof_axes[v, i] = world[b, i, a]
            for i in range(3):  # columns (ci, cj) times [[c, -s], [s, c]]
                wi, wj = world[b, i, ci], world[b, i, cj]
                world[b, i, ci] = wi * c + wj * s
                world[b, i, cj] = wj * c - wi * s
        # the tip: s_b + W (C^T tail); then G_b = W C^T
        l0, l1, l2 = tail_axis[b, 0], tail_axis[b, 1], tail_axis[b, 2]
        for i in range(3):
            tips[b, i] = world[b, i, 3] + (world[b, i, 0] * l0 + world[b, i, 1] * l1
                                           + world[b, i, 2] * l2)
        if not plain[b]:
            for i in range(3):
                w0, w1, w2 = world[b, i, 0], world[b, i, 1], world[b, i, 2]
                for j in range(3):
                    world[b, i, j] = (w0 * axis_frame[b, j, 0] + w1 * axis_frame[b, j, 1]
                                      + w2 * axis_frame[b, j, 2])
        world[b, 3, 0] = 0.0
        world[b, 3, 1] = 0.0
        world[b, 3, 2] = 0.0
        world[b, 3, 3] = 1.0


_call_fk = Unit("kinematics", _fk, types.none,
                lambda: kinds("f1", "fk", "f3", "f2", "f2")).call


@njit(**_INNER)
def _log(r, out):
    """out (3,) = rotation_log(r) for one (3, 3) rotation (see kinematics.rotations)."""
    s0 = 0.5 * (r[2, 1] - r[1, 2])
    s1 = 0.5 * (r[0, 2] - r[2, 0])
    s2 = 0.5 * (r[1, 0] - r[0, 1])
    sin_angle = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    cos_angle = 0.5 * (r[0, 0] + r[1, 1] + r[2, 2] - 1.0)
    angle = math.atan2(sin_angle, cos_angle)
    factor = 1.0 + angle * angle / 6.0 if sin_angle < 1e-8 else angle / sin_angle
    out[0], out[1], out[2] = s0 * factor, s1 * factor, s2 * factor
    if cos_angle < 0.0 and sin_angle < 1e-4:
        # the axis: the column of sym = (r + r^T) / 2 - cos I with the largest diagonal
        # (no array: the kernels allocate nothing)
        col, best = 0, 0.5 * (r[0, 0] + r[0, 0]) - cos_angle
        for i in range(1, 3):
            diagonal = 0.5 * (r[i, i] + r[i, i]) - cos_angle
            if diagonal > best:
                col, best = i, diagonal
        a0 = 0.5 * (r[0, col] + r[col, 0]) - (cos_angle if col == 0 else 0.0)
        a1 = 0.5 * (r[1, col] + r[col, 1]) - (cos_angle if col == 1 else 0.0)
        a2 = 0.5 * (r[2, col] + r[col, 2]) - (cos_angle if col == 2 else 0.0)
        norm = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        a0, a1, a2 = a0 / norm, a1 / norm, a2 / norm
        sign = -1.0 if a0 * s0 + a1 * s1 + a2 * s2 < 0.0 else 1.0
        out[0], out[1], out[2] = a0 * sign * angle, a1 * sign * angle, a2 * sign * angle


@njit(**_INNER)
def _right_jacobian_inverse(v, out):
    """out (3, 3) = J_r^-1(v) (see kinematics.rotations.right_jacobian_inverse)."""
    angle_sq = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
    angle = math.sqrt(angle_sq)
    if angle < 1e-4:
        coefficient = 1.0 / 12.0 + angle_sq / 720.0
    else:
        coefficient = 1.0 / (angle * angle) - (1.0 + math.cos(angle)) / (
            2.0 * angle * math.sin(angle))
    # K = [v]x, K^2 = v v^T - |v|^2 I
    x, y, z = v[0], v[1], v[2]
    out[0, 0] = 1.0 + coefficient * (x * x - angle_sq)
    out[1, 1] = 1.0 + coefficient * (y * y - angle_sq)
    out[2, 2] = 1.0 + coefficient * (z * z - angle_sq)
    out[0, 1] = -0.5 * z + coefficient * x * y
    out[1, 0] = 0.5 * z + coefficient * x * y
    out[0, 2] = 0.5 * y + coefficient * x * z
    out[2, 0] = -0.5 * y + coefficient * x * z
    out[1, 2] = -0.5 * x + coefficient * y * z
    out[2, 1] = 0.5 * x + coefficient * y * z


@njit(**_INNER)
def _evaluate(pack, x_sub, position_target, rotation_target, w_pos, w_rot, derive, state,
              scratch, point_target, w_x):
    """FK at x_sub and the goals' residuals there, into `state` (`_carve_state`); returns (total,
    reached). With an anchor (anchor_ints[0] >= 0) and `derive`, the root's values in x_sub
    are first re-derived in place so the anchor's frame is its target's
    (Engine._derive_root). scratch: (8, 3, 3) work space. The row goals
    (`goal_rows.row_terms`): their (R, 3) points and (kx,) weights per row `w_x`. The
    problem's tables, options and units are read from the pack at address `pack` (passing
    them as the named tuples flattened ~450 LLVM arguments into every call site: four in
    `_run_frames`)."""
    units, fk = group_at(pack, "units"), group_at(pack, "fk")
    epsilon, angle_epsilon = argument(pack, "epsilon"), argument(pack, "angle_epsilon")
    pos_bones, rot_bones = argument(pack, "pos_bones"), argument(pack, "rot_bones")
    anchor_ints, anchor_floats = argument(pack, "anchor_ints"), argument(pack, "anchor_floats")
    world, tips, dof_axes, position_error, rotation_error = state[:5]
    _call_fk(units, x_sub, fk, world, tips, dof_axes)
    if derive and anchor_ints[0] >= 0:
        _call_derive_root(units, x_sub, position_target, rotation_target, anchor_ints,
                                  anchor_floats, world, tips, dof_axes, scratch)
    total_sq = 0.0
    reached = True
    for p in range(pos_bones.shape[0]):
        b = pos_bones[p]
        d_sq = 0.0
        for i in range(3):
            e = position_target[p, i] - tips[b, i]
            position_error[p, i] = e
            d_sq += e * e
        total_sq += w_pos[p] * w_pos[p] * d_sq
        if not (d_sq <= epsilon * epsilon or w_pos[p] <= 0.0):
            reached = False
    if rot_bones.shape[0]:
        rot_sq = 0.0
        m = scratch[7]
        for o in range(rot_bones.shape[0]):
            b = rot_bones[o]
            for i in range(3):  # R_goal G^T
                for j in range(3):
                    m[i, j] = (rotation_target[o, i, 0] * world[b, j, 0]
                               + rotation_target[o, i, 1] * world[b, j, 1]
                               + rotation_target[o, i, 2] * world[b, j, 2])
            _log(m, rotation_error[o])
            a_sq = (rotation_error[o, 0] ** 2 + rotation_error[o, 1] ** 2
                    + rotation_error[o, 2] ** 2)
            rot_sq += w_rot[o] * w_rot[o] * a_sq
            if not (a_sq <= angle_epsilon * angle_epsilon or w_rot[o] <= 0.0):
                reached = False
        total_sq += rot_sq
    if argument(pack, "row_kind").shape[0]:
        rows_sq, rows_reached = _call_row_terms(units, state, group_at(pack, "goals"),
                                                        point_target,
                                                        position_target, w_x, epsilon,
                                                        angle_epsilon)
        total_sq += rows_sq
        reached = reached and rows_reached
    return math.sqrt(total_sq), reached


_call_evaluate = Unit("evaluate", _evaluate, _TOTAL, lambda: kinds(
    "int", "f1", "f2", "f3", "f1", "f1", "bool", _STATE, "f3", "f2", "f1")).call


# (in goal_rows.py with the rows it calls: numba keys a cache on its function's file only, so
# a kernel linking another file's code would keep it stale when that file changes)
_call_row_terms = Unit("row_terms", row_terms, _TOTAL, lambda: kinds(
    _STATE, "goals", "f2", "f2", "f1", "float", "float")).call


@njit(**_HELPER)
def _elementary(axis, angle, out):
    """out (3, 3) = rotations.axis_rotation(axis, angle)."""
    c, s = math.cos(angle), math.sin(angle)
    i, j = (axis + 1) % 3, (axis + 2) % 3
    for r in range(3):
        for q in range(3):
            out[r, q] = 0.0
    out[axis, axis] = 1.0
    out[i, i] = c
    out[j, j] = c
    out[i, j] = -s
    out[j, i] = s


@njit(**_HELPER)
def _euler(r, a, b, c, angles, rb, rc):
    """angles (3,) of the rotation r = R_a(t0) R_b(t1) R_c(t2) (rotations.EulerAngles);
    rb, rc: (3, 3) work space."""
    sign = 1.0 if (b - a) % 3 == 1 else -1.0
    i, j = (a + 1) % 3, (a + 2) % 3
    row_a, row_b, row_c = r[a, a], r[a, b], r[a, c]
    across = math.hypot(row_a, row_b)
    t1 = math.atan2(sign * row_c, across)
    t2 = math.atan2(-sign * row_b, row_a) if across > 1e-15 else 0.0
    _elementary(b, t1, rb)
    _elementary(c, t2, rc)
    ji = 0.0
    ii = 0.0
    for q in range(3):  # row i of R_b(t1) R_c(t2), against rows j and i of r
        m = rb[i, 0] * rc[0, q] + rb[i, 1] * rc[1, q] + rb[i, 2] * rc[2, q]
        ji += r[j, q] * m
        ii += r[i, q] * m
    angles[0], angles[1], angles[2] = math.atan2(ji, ii), t1, t2


@njit(**_INNER)
def _derive_root(x_sub, position_target, rotation_target, anchor_ints, anchor_floats, world,
                 tips, dof_axes, scratch):
    """Engine._derive_root for one frame: set the root's values in x_sub so the anchor's
    frame is its target's, and move world/tips/dof_axes (FK at the old values) by the same
    rigid motion."""
    a, pos_slot, rot_slot = anchor_ints[0], anchor_ints[1], anchor_ints[2]
    nb = tips.shape[0]
    held = rotation_target[rot_slot]
    tail = anchor_floats[4]
    held_start, anchor_start, angles = scratch[0, 0], scratch[0, 1], scratch[0, 2]
    turn, rotation_root, half, local = scratch[1], scratch[2], scratch[3], scratch[4]
    for i in range(3):
        held_start[i] = position_target[pos_slot, i] - (
            held[i, 0] * tail[0] + held[i, 1] * tail[1] + held[i, 2] * tail[2])
    # turn = held G_anchor^T
    for i in range(3):
        for j in range(3):
            turn[i, j] = held[i, 0] * world[a, j, 0] + held[i, 1] * world[a, j, 1] \
                + held[i, 2] * world[a, j, 2]
    for i in range(3):
        anchor_start[i] = world[a, i, 3]
    # the root's new rotation turn G_root, seen in its axis frame: C^T turn G_root C
    for i in range(3):
        for j in range(3):
            rotation_root[i, j] = turn[i, 0] * world[0, 0, j] + turn[i, 1] * world[0, 1, j] \
                + turn[i, 2] * world[0, 2, j]
    axis = anchor_floats[0:3]
    for i in range(3):
        for j in range(3):
            half[i, j] = rotation_root[i, 0] * axis[0, j] + rotation_root[i, 1] * axis[1, j] \
                + rotation_root[i, 2] * axis[2, j]
    for i in range(3):
        for j in range(3):
            local[i, j] = axis[0, i] * half[0, j] + axis[1, i] * half[1, j] \
                + axis[2, i] * half[2, j]
    _euler(local, anchor_ints[9], anchor_ints[10], anchor_ints[11], angles, scratch[5],
           scratch[6])
    two_pi = 2.0 * math.pi
    for k in range(3):
        index = anchor_ints[3 + k]
        angle = angles[k]
        angle += two_pi * round((x_sub[index] - angle) / two_pi)  # (half to even, as
        # np.round: numba's round is one instruction, np.round's overload a compile of its own)
        x_sub[index] = angle
    for b in range(nb):  # p -> held_start + turn (p - start_anchor), G -> turn G
        p0, p1, p2 = (world[b, 0, 3] - anchor_start[0], world[b, 1, 3] - anchor_start[1],
                      world[b, 2, 3] - anchor_start[2])
        for i in range(3):
            world[b, i, 3] = held_start[i] + turn[i, 0] * p0 + turn[i, 1] * p1 + turn[i, 2] * p2
        p0, p1, p2 = (tips[b, 0] - anchor_start[0], tips[b, 1] - anchor_start[1],
                      tips[b, 2] - anchor_start[2])
        for i in range(3):
            tips[b, i] = held_start[i] + turn[i, 0] * p0 + turn[i, 1] * p1 + turn[i, 2] * p2
        for q in range(3):
            g0, g1, g2 = world[b, 0, q], world[b, 1, q], world[b, 2, q]
            for i in range(3):
                world[b, i, q] = turn[i, 0] * g0 + turn[i, 1] * g1 + turn[i, 2] * g2
    for v in range(dof_axes.shape[0]):  # (the root's own values' axes are not used)
        g0, g1, g2 = dof_axes[v, 0], dof_axes[v, 1], dof_axes[v, 2]
        for i in range(3):
            dof_axes[v, i] = turn[i, 0] * g0 + turn[i, 1] * g1 + turn[i, 2] * g2
    offset = anchor_floats[3]
    for k in range(3):
        x_sub[anchor_ints[6 + k]] = world[0, k, 3] - offset[k]


_call_derive_root = Unit("derive_root", _derive_root, types.none, lambda: kinds(
    "f1", "f2", "f3", "i1", "f2", "f3", "f2", "f2", "f3")).call


@njit(**_INNER)
def _system(pack, state, w_pos, w_rot, jacobian, error, axes, jr, w_x):
    """The weighted stacked system (positions, then orientations) at the evaluated values
    (their `state`: FK's world, tips and DOF axes, the residuals); rows for the goal parts
    row_p / row_o (all but an anchor's, held exactly), then the row goals' (their rows and
    Jacobians as the evaluation left them, times `w_x`). axes (n, 3), jr (3, 3): work
    space. The problem's tables are read from the pack at address `pack`."""
    moving, dof_bone, is_rotation = argument(pack, "moving"), argument(pack, "dof_bone"), \
        argument(pack, "is_rotation")
    pos_bones, pos_depends, row_p = argument(pack, "pos_bones"), argument(pack, "pos_depends"), \
        argument(pack, "row_p")
    rot_depends, row_o = argument(pack, "rot_depends"), argument(pack, "row_o")
    world, tips, dof_axes, position_error, rotation_error = state[:5]
    row_error, row_jac = state[5], state[6]
    n = moving.shape[0]
    for j in range(n):
        v = moving[j]
        axes[j, 0], axes[j, 1], axes[j, 2] = dof_axes[v, 0], dof_axes[v, 1], dof_axes[v, 2]
    mp = row_p.shape[0]
    for r in range(mp):
        p = row_p[r]
        b = pos_bones[p]
        w = w_pos[p]
        for j in range(n):
            d = pos_depends[p, j]
            if is_rotation[j]:
                pivot = dof_bone[j]
                l0 = tips[b, 0] - world[pivot, 0, 3]
                l1 = tips[b, 1] - world[pivot, 1, 3]
                l2 = tips[b, 2] - world[pivot, 2, 3]
                m0 = axes[j, 1] * l2 - axes[j, 2] * l1
                m1 = axes[j, 2] * l0 - axes[j, 0] * l2
                m2 = axes[j, 0] * l1 - axes[j, 1] * l0
            else:
                m0, m1, m2 = axes[j, 0], axes[j, 1], axes[j, 2]
            jacobian[3 * r, j] = m0 * d * w
            jacobian[3 * r + 1, j] = m1 * d * w
            jacobian[3 * r + 2, j] = m2 * d * w
        for i in range(3):
            error[3 * r + i] = position_error[p, i] * w
    for r in range(row_o.shape[0]):
        o = row_o[r]
        _right_jacobian_inverse(rotation_error[o], jr)
        w = w_rot[o]
        row = 3 * (mp + r)
        for j in range(n):
            d = rot_depends[o, j] if is_rotation[j] else 0.0
            for i in range(3):
                jacobian[row + i, j] = (jr[i, 0] * (axes[j, 0] * d) + jr[i, 1] * (axes[j, 1] * d)
                                        + jr[i, 2] * (axes[j, 2] * d)) * w
        for i in range(3):
            error[row + i] = rotation_error[o, i] * w
    base = 3 * (mp + row_o.shape[0])
    for q in range(w_x.shape[0]):
        w = w_x[q]
        for j in range(n):
            jacobian[base + q, j] = row_jac[q, j] * w
        error[base + q] = row_error[q] * w


_call_system = Unit("system", _system, types.none, lambda: kinds(
    "int", _STATE, "f1", "f1", "f2", "f1", "f2", "f2", "f1")).call


@njit(**_INNER)
def _pinv_solve(normal, rhs, out, a, v):
    """out = pinv(normal) rhs for a symmetric matrix (cyclic Jacobi eigen-decomposition;
    eigenvalues below 1e-15 times the largest count as zero, as numpy's pinv). a, v (k, k):
    work space."""
    k = normal.shape[0]
    for i in range(k):
        for j in range(k):
            a[i, j] = normal[i, j]
            v[i, j] = 1.0 if i == j else 0.0
    for _ in range(100):
        off = 0.0
        for i in range(k):
            for j in range(i + 1, k):
                off += a[i, j] * a[i, j]
        if off <= 1e-300:
            break
        for p in range(k):
            for q in range(p + 1, k):
                if a[p, q] == 0.0:
                    continue
                theta = (a[q, q] - a[p, p]) / (2.0 * a[p, q])
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for r in range(k):
                    arp, arq = a[r, p], a[r, q]
                    a[r, p], a[r, q] = c * arp - s * arq, s * arp + c * arq
                for r in range(k):
                    apr, aqr = a[p, r], a[q, r]
                    a[p, r], a[q, r] = c * apr - s * aqr, s * apr + c * aqr
                for r in range(k):
                    vrp, vrq = v[r, p], v[r, q]
                    v[r, p], v[r, q] = c * vrp - s * vrq, s * vrp + c * vrq
    largest = 0.0
    for i in range(k):
        largest = max(largest, abs(a[i, i]))
    for i in range(k):
        out[i] = 0.0
    for e in range(k):
        lam = a[e, e]
        if abs(lam) <= 1e-15 * largest or lam == 0.0:
            continue
        proj = 0.0
        for i in range(k):
            proj += v[i, e] * rhs[i]
        proj /= lam
        for i in range(k):
            out[i] += v[i, e] * proj


_call_pinv_solve = Unit("pinv_solve", _pinv_solve, types.none,
                        lambda: kinds("f2", "f1", "f1", "f2", "f2")).call


@njit(**_INNER)
def _lu_solve(normal, rhs, out, a, b):
    """out = normal^-1 rhs by LU with partial pivoting (as LAPACK's gesv); False if singular.
    a (k, k), b (k,): work space."""
    k = normal.shape[0]
    for i in range(k):
        b[i] = rhs[i]
        for j in range(k):
            a[i, j] = normal[i, j]
    for c in range(k):
        pivot = c
        for r in range(c + 1, k):
            if abs(a[r, c]) > abs(a[pivot, c]):
                pivot = r
        if a[pivot, c] == 0.0:
            return False
        if pivot != c:
            for j in range(k):
                a[c, j], a[pivot, j] = a[pivot, j], a[c, j]
            b[c], b[pivot] = b[pivot], b[c]
        for r in range(c + 1, k):
            f = a[r, c] / a[c, c]
            if f != 0.0:
                for j in range(c + 1, k):
                    a[r, j] -= f * a[c, j]
                b[r] -= f * b[c]
    for r in range(k - 1, -1, -1):
        acc = b[r]
        for j in range(r + 1, k):
            acc -= a[r, j] * out[j]
        out[r] = acc / a[r, r]
    for r in range(k):  # noqa: SIM110 (a loop numba compiles)
        if not math.isfinite(out[r]):
            return False
    return True


_call_lu_solve = Unit("lu_solve", _lu_solve, types.boolean,
                      lambda: kinds("f2", "f1", "f1", "f2", "f1")).call


@njit(**_HELPER)
def _gram(jf, normal):
    """normal (k, k) = jf jf^T, each entry summed over j in order."""
    k, n = jf.shape
    if k == 3:  # (one position goal: six independent sums instead of one chain at a time)
        s00 = s01 = s02 = s11 = s12 = s22 = 0.0
        for j in range(n):
            a0, a1, a2 = jf[0, j], jf[1, j], jf[2, j]
            s00 += a0 * a0
            s01 += a0 * a1
            s02 += a0 * a2
            s11 += a1 * a1
            s12 += a1 * a2
            s22 += a2 * a2
        normal[0, 0], normal[1, 1], normal[2, 2] = s00, s11, s22
        normal[0, 1] = normal[1, 0] = s01
        normal[0, 2] = normal[2, 0] = s02
        normal[1, 2] = normal[2, 1] = s12
        return
    for i in range(k):
        for c in range(i, k):
            acc = 0.0
            for j in range(n):
                acc += jf[i, j] * jf[c, j]
            normal[i, c] = acc
            normal[c, i] = acc


@njit(**_INNER)
def _dls(jacobian, error, free, column_scale, damping, adaptive, step, delta, ws, units):
    """delta (n,) = the damped least-squares update with only `free` DOFs moving (see
    methods.dls and Engine._solve); ws: `workspace(k, n)`."""
    k, n = jacobian.shape
    jf, normal, weights, lu_a, lu_b = ws[0], ws[1], ws[2], ws[3], ws[4]
    for i in range(k):
        for j in range(n):
            jf[i, j] = jacobian[i, j] * free[j] * column_scale[j]
    lam = damping
    if adaptive:
        size_sq = 0.0
        for i in range(k):
            size_sq += error[i] * error[i]
        lam = min(lam, math.sqrt(size_sq))
    lam_sq = lam * lam
    _gram(jf, normal)
    for i in range(k):
        weights[i] = 0.0
    solved = False
    if k == 3:  # by cofactors (methods.dls._cofactors)
        a, b, c = normal[0, 0] + lam_sq, normal[0, 1], normal[0, 2]
        d, e, f = normal[1, 1] + lam_sq, normal[1, 2], normal[2, 2] + lam_sq
        c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
        c11, c12, c22 = a * f - c * c, b * c - a * e, a * d - b * b
        det = a * c00 + b * c01 + c * c02
        scale = max(abs(a), abs(d), abs(f))
        if det > 1e-14 * scale * scale * scale:
            r0, r1, r2 = error[0], error[1], error[2]
            weights[0] = (c00 * r0 + c01 * r1 + c02 * r2) / det
            weights[1] = (c01 * r0 + c11 * r1 + c12 * r2) / det
            weights[2] = (c02 * r0 + c12 * r1 + c22 * r2) / det
            solved = True
    if not solved and k > 0:
        for i in range(k):
            normal[i, i] += lam_sq
        if not _call_lu_solve(units, normal, error, weights, lu_a, lu_b):
            _call_pinv_solve(units, normal, error, weights, lu_a, ws[14])
    for j in range(n):
        acc = 0.0
        for i in range(k):
            acc += weights[i] * jf[i, j]
        if step != 1.0:
            acc = step * acc
        delta[j] = acc * column_scale[j]


_call_dls = Unit("dls", _dls, types.none, lambda: kinds(
    "f2", "f1", "f1", "f1", "float", "bool", "float", "f1", _WORKSPACE, "units")).call


@njit(**_HELPER)
def _cap(delta, is_rotation, cap):
    """Scale delta in place so no rotation exceeds the cap; returns the factor (1: none)."""
    largest = 0.0
    for j in range(delta.shape[0]):
        if is_rotation[j]:
            largest = max(largest, abs(delta[j]))
    if largest <= cap:
        return 1.0
    scale = cap / max(largest, 1e-300)
    for j in range(delta.shape[0]):
        delta[j] = delta[j] * scale
    return scale


@njit(**_INNER)
def _null_space(jacobian, vector, free, damping_sq, out, ws, units):
    """out (n,) = `vector` minus its part that would change the goal rows, with only `free`
    DOFs moving (Engine._null_space; damping_sq on the normal matrix's diagonal); ws:
    `workspace(k, n)`."""
    k, n = jacobian.shape
    jf, normal, weights, lu_a, lu_b, vf, moved = ws[0], ws[1], ws[2], ws[3], ws[4], ws[5], ws[6]
    for j in range(n):
        vf[j] = vector[j] * free[j]
    for i in range(k):
        for j in range(n):
            jf[i, j] = jacobian[i, j] * free[j]
    _gram(jf, normal)
    for i in range(k):
        acc = 0.0
        for j in range(n):
            acc += jf[i, j] * vf[j]
        moved[i] = acc
        normal[i, i] += damping_sq
    for i in range(k):
        weights[i] = 0.0
    if k > 0 and not _call_lu_solve(units, normal, moved, weights, lu_a, lu_b):
        _call_pinv_solve(units, normal, moved, weights, lu_a, ws[14])
    for j in range(n):
        acc = 0.0
        for i in range(k):
            acc += weights[i] * jf[i, j]
        out[j] = vf[j] - acc


_call_null_space = Unit("null_space", _null_space, types.none, lambda: kinds(
    "f2", "f1", "f1", "float", "f1", _WORKSPACE, "units")).call


@njit(**_HELPER)
def _residual(jacobian, error, scale, vector, out):
    """out (k,) = error * scale - jacobian @ vector (what a move by `vector` leaves)."""
    k, n = jacobian.shape
    for i in range(k):
        acc = 0.0
        for j in range(n):
            acc += jacobian[i, j] * vector[j]
        out[i] = (error[i] if scale == 1.0 else error[i] * scale) - acc


@njit(**_INNER)
def _propose(pack, x, jacobian, error, lower, upper, adaptive, pull, pulling, release, moved,
             ws):
    """moved (n,) = Engine.propose for dls: the update, DOFs on a limit they push against
    pinned (with `release`, those whose multiplier points inwards back: Engine._release),
    the posture's `pull` (when `pulling`) in the goals' null space with the DOFs it
    would push past a limit sitting out, the cap, and the overshoot re-solve. ws:
    `workspace(k, n)`. The options and tables are read from the pack at address `pack`."""
    units, use_limits, is_rotation = group_at(pack, "units"), argument(pack, "use_limits"), \
        argument(pack, "is_rotation")
    column_scale, damping, step = argument(pack, "column_scale"), argument(pack, "damping"), \
        argument(pack, "step")
    cap, null_damping_sq = argument(pack, "cap"), argument(pack, "null_damping_sq")
    k, n = jacobian.shape
    free, update, shaped, delta, still, goal, again = ws[7], ws[8], ws[9], ws[10], ws[11], \
        ws[12], ws[13]
    for j in range(n):
        free[j] = 1.0
    _call_dls(units, jacobian, error, free, column_scale, damping, adaptive, step, update,
                      ws, units)
    if use_limits:
        any_stay = False
        for j in range(n):
            wanted = update[j] + pull[j] if pulling else update[j]
            if (x[j] <= lower[j] and wanted <= 0.0) or (x[j] >= upper[j] and wanted >= 0.0):
                free[j] = 0.0
                any_stay = True
        if any_stay:
            _call_dls(units, jacobian, error, free, column_scale, damping, adaptive, step,
                              update, ws, units)
        if any_stay and release:
            # a pinned DOF comes back when moving it inwards lowers what the others leave
            # of the error (Engine._release: J^T (e - J update), plus the pull)
            _residual(jacobian, error, 1.0, update, goal)
            any_back = False
            for j in range(n):
                if free[j] != 0.0 or not lower[j] < upper[j]:
                    continue
                descent = pull[j] if pulling else 0.0
                for i in range(k):
                    descent += jacobian[i, j] * goal[i]
                if (x[j] <= lower[j] and descent > 0.0) or (x[j] >= upper[j] and descent < 0.0):
                    free[j] = 1.0
                    any_back = True
            if any_back:
                _call_dls(units, jacobian, error, free, column_scale, damping, adaptive, step,
                                  update, ws, units)
    if pulling:
        _call_null_space(units, jacobian, pull, free, null_damping_sq, shaped, ws, units)
        if use_limits:
            any_out = False
            for j in range(n):
                ahead = x[j] + update[j] + shaped[j]
                if ahead < lower[j] or ahead > upper[j]:
                    free[j] = 0.0
                    any_out = True
            if any_out:
                _call_dls(units, jacobian, error, free, column_scale, damping, adaptive, step,
                                  update, ws, units)
                _call_null_space(units, jacobian, pull, free, null_damping_sq, shaped, ws, units)
        for j in range(n):
            update[j] = update[j] + shaped[j]
    scale = _cap(update, is_rotation, cap)
    any_over = False
    for j in range(n):
        moved[j] = x[j] + update[j]
        if use_limits and (moved[j] < lower[j] or moved[j] > upper[j]):
            any_over = True
    if any_over:  # Engine._resolve_over
        for j in range(n):
            over = moved[j] < lower[j] or moved[j] > upper[j]
            clipped = min(max(moved[j], lower[j]), upper[j])
            delta[j] = (clipped - x[j]) if over else 0.0
            still[j] = free[j] if not over else 0.0
        _residual(jacobian, error, scale, delta, goal)
        _call_dls(units, jacobian, goal, still, column_scale, damping, adaptive, step, again,
                          ws, units)
        _cap(again, is_rotation, cap)
        for j in range(n):
            value = x[j] + delta[j] + again[j] * still[j]
            if moved[j] < lower[j]:  # (clamped exactly, as Engine._resolve_over)
                moved[j] = lower[j]
            elif moved[j] > upper[j]:
                moved[j] = upper[j]
            else:
                moved[j] = min(max(value, lower[j]), upper[j])
    for j in range(n):
        if not math.isfinite(moved[j]):
            for i in range(n):
                moved[i] = x[i]
            break


_call_propose = Unit("propose", _propose, types.none, lambda: kinds(
    "int", "f1", "f2", "f1", "f1", "f1", "bool", "f1", "bool", "bool", "f1", _WORKSPACE)).call


@njit(cache=_CACHE)
def workspace(k, n):
    """The work space of `_dls`, `_null_space` and `_propose` for a (k, n) system."""
    return (np.empty((k, n)), np.empty((k, k)), np.empty(k), np.empty((k, k)), np.empty(k),
            np.empty(n), np.empty(k), np.empty(n), np.empty(n), np.empty(n), np.empty(n),
            np.empty(n), np.empty(k), np.empty(n), np.empty((k, k)))


@njit(**_HELPER)
def _trusted_move(out, here, moving, n, x, moved, trust):
    """out = here with its n moving DOFs taken from x towards moved by the trust (1: all the
    way): the pose an iteration evaluates (`Engine._try`)."""
    _copy1(out, here)
    for j in range(n):
        if trust == 1.0:
            out[moving[j]] = moved[j]
        else:
            out[moving[j]] = x[j] + trust * (moved[j] - x[j])


@njit(**_HELPER)
def _copy1(out, source):
    """out[:] = source (1-D; a plain loop: numba's slice assignment checks overlap and
    broadcasting first, which costs more than the copy at these sizes)."""
    for i in range(out.shape[0]):
        out[i] = source[i]


@njit(**_HELPER)
def _copy2(out, source):
    """out[:, :] = source (2-D, as `_copy1`)."""
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            out[i, j] = source[i, j]


@njit(**_HELPER)
def _posture_cost(reference, x, full):
    """Engine._posture_cost for one frame."""
    cost = 0.0
    for j in range(x.shape[0]):
        gap = (reference[j] - x[j]) * full[j]
        cost += gap * gap
    return cost


@njit(**_HELPER)
def work_dims(n_sub, nb, moving, pos_bones, rot_bones, row_p, row_o, row_count):
    """(k, n, nb, n_sub, mp, mo, kx, nr): the sizes of the work arrays for these goal tables
    (`abi.Goals`' of those names), n_sub values and nb bones (kx rows of nr row goals)."""
    kx = 0
    for r in range(row_count.shape[0]):
        kx += row_count[r]
    return (3 * (row_p.shape[0] + row_o.shape[0]) + kx, moving.shape[0], nb, n_sub,
            pos_bones.shape[0], rot_bones.shape[0], np.int64(kx), row_count.shape[0])


@njit(**_HELPER)
def _pack_dims(pack):
    """`work_dims` of the pack at address `pack` (its values and bones from x_sub and tip)."""
    return work_dims(argument(pack, "x_sub").shape[1], argument(pack, "tip").shape[1],
                     argument(pack, "moving"), argument(pack, "pos_bones"),
                     argument(pack, "rot_bones"), argument(pack, "row_p"), argument(pack, "row_o"),
                     argument(pack, "row_count"))


@njit(**_INNER)
def _run_frames(pack, kept):
    """Up to n_iterations iterations of each frame of the pack at address `pack` (its frame
    arrays (L, ...), updated in place): Engine.advance, Engine.stalled and Engine.done, frame
    by frame. status[f] on return: 0 still live, 1 done, 2 stalled; log[i, f]: the total
    after iteration i, written for the iterations the frame did (iterations[f] counts them;
    the rest is left as it was: iteration-major, a batch's log touches only the first rows'
    memory); the outputs' frames and errors: the frame's state at its current values.
    `fresh`: the run's first call, which scores the start (total, reached), records it as
    the first entry of the stall history (count then counts it) and stops a frame reached
    there before any iteration. Every argument is read from the pack by name
    (`units.argument`), once, at the top.

    The work arrays, carved from the entry's work memory (`_carve_work`): (jacobian (k, n),
    error (k,), x, xc, moved, pull (n,), w_pos (mp,), w_rot (mo,), `workspace(k, n)`, axes
    (n, 3), jr (3, 3), scratch (8, 3, 3), three evaluation states (`_carve_state`), entry,
    candidate, corrected (n_sub,)).

    `kept` (one frame, not fresh): the current state (the entry's `first`) already holds the
    evaluation of x_sub[0] at these targets (the last call's, see `run_packed`), so it is
    not redone. Returns which carved state holds the final values' evaluation (the next
    call's `first`), or -1 when the work memory is too small."""
    units, x_sub, tip = group_at(pack, "units"), argument(pack, "x_sub"), argument(pack, "tip")
    k, n, nb, n_sub, mp, mo, kx, nr = _pack_dims(pack)
    memory = argument(pack, "work")
    if work_size(k, n, nb, n_sub, mp, mo, kx, nr, units) > memory.shape[0]:
        return -1
    first = argument(pack, "first")
    # the accepted values' evaluation is cur, the candidate's new, a correction's alt
    # (swapped, not copied)
    jacobian, error, x, xc, moved, pull, w_pos, w_rot, ws, axes, jr, scratch, cur, new, alt, \
        entry, candidate, corrected, w_x = _call_carve_work(
            units, np.int64(memory.ctypes.data), k, n, nb, n_sub, mp, mo, kx, nr, first)[0]
    carved = cur[0].ctypes.data, new[0].ctypes.data
    n_iterations, fresh = argument(pack, "n_iterations"), argument(pack, "fresh")
    # (each argument read once, here: ``argument`` reads the pack where it is called)
    weights, lower, upper = argument(pack, "weights"), argument(pack, "lower"), \
        argument(pack, "upper")
    position_target, rotation_target, point_target = argument(pack, "position_target"), \
        argument(pack, "rotation_target"), argument(pack, "point_target")
    reference = argument(pack, "reference")
    trust, recent, best_before = argument(pack, "trust"), argument(pack, "recent"), \
        argument(pack, "best_before")
    iterations, total, reached, settled = argument(pack, "iterations"), \
        argument(pack, "total"), argument(pack, "reached"), argument(pack, "settled")
    approach_pull, release, count = argument(pack, "approach_pull"), \
        argument(pack, "release"), argument(pack, "count")
    status, log, position_error = argument(pack, "status"), argument(pack, "log"), \
        argument(pack, "position_error")
    rotation_error, rotation, start = argument(pack, "rotation_error"), \
        argument(pack, "rotation"), argument(pack, "start")
    row_error, row_measure, row_reached = argument(pack, "row_error"), \
        argument(pack, "row_measure"), argument(pack, "row_reached")
    moving, pos_goals, rot_goals = argument(pack, "moving"), argument(pack, "pos_goals"), \
        argument(pack, "rot_goals")
    posture_gain, posture_full = argument(pack, "posture_gain"), argument(pack, "posture_full")
    row_kind, row_goal, row_start, row_count = argument(pack, "row_kind"), \
        argument(pack, "row_goal"), argument(pack, "row_start"), argument(pack, "row_count")
    has_posture, orientation_scale = argument(pack, "has_posture"), \
        argument(pack, "orientation_scale")
    use_limits, needed_progress = argument(pack, "use_limits"), \
        argument(pack, "needed_progress")
    release_limits, trust_grow, trust_shrink = argument(pack, "release_limits"), \
        argument(pack, "trust_grow"), argument(pack, "trust_shrink")
    epsilon, adaptive = argument(pack, "epsilon"), argument(pack, "adaptive")
    accept_slack, settled_rad, settled_gain = argument(pack, "accept_slack"), \
        argument(pack, "settled_rad"), argument(pack, "settled_gain")
    settled_trust, spoiled_trust, spoiled_restart_trust = argument(pack, "settled_trust"), \
        argument(pack, "spoiled_trust"), argument(pack, "spoiled_restart_trust")
    frames = x_sub.shape[0]
    window = recent.shape[1]
    far = argument(pack, "pull_far") * epsilon
    # (runtime bools, not literals: a literal True/False argument compiles its callee again)
    derive, no_pull, fixed_lambda = frames >= 0, frames < 0, frames < 0
    for j in range(n):
        pull[j] = 0.0
    for f in range(frames):
        for p in range(mp):
            w_pos[p] = weights[f, pos_goals[p]]
        for o in range(mo):
            w_rot[o] = weights[f, rot_goals[o]] * orientation_scale
        for r in range(row_kind.shape[0]):  # (angular rows scaled as orientation rows)
            w_r = weights[f, row_goal[r]] * (orientation_scale if row_kind[r] != 2 else 1.0)
            for i in range(row_count[r]):
                w_x[row_start[r] + i] = w_r
        targets_x = point_target[f]
        here = x_sub[f]
        targets_p, targets_o = position_target[f], rotation_target[f]
        low, high, ref = lower[f], upper[f], reference[f]
        # the frames and residuals to go on; with an anchor, those of the re-derived root
        # (as the run's start evaluation), the values kept as they are until a step is taken
        entry_total, entry_reached = np.inf, False
        if not kept or fresh:
            _copy1(entry, here)
            entry_total, entry_reached = _call_evaluate(
                units, pack, entry, targets_p, targets_o, w_pos, w_rot, derive, cur,
                scratch, targets_x, w_x)
        total_f, reached_f = total[f], reached[f]  # (the run's own score of these values)
        trust_f = trust[f]
        settled_f, pull_f, release_f = settled[f], approach_pull[f], release[f]
        c = count
        state = 0
        if fresh:  # (what the numpy run's set-up does: Engine.evaluate, Engine.stalled)
            total_f, reached_f = entry_total, entry_reached
            recent[f, 0] = total_f
            c = 1
            if reached_f:
                state = 1
        for i in range(n_iterations if state == 0 else 0):
            # --- Engine.advance
            for j in range(n):
                x[j] = here[moving[j]]
            _call_system(units, pack, cur, w_pos, w_rot, jacobian, error, axes, jr, w_x)
            pulling = has_posture and ((total_f > far and pull_f) or reached_f)
            if pulling:
                for j in range(n):
                    gain = posture_full[j] if reached_f else posture_gain[j]
                    pull[j] = gain * (ref[j] - x[j])
            _call_propose(units, pack, x, jacobian, error, low, high, adaptive, pull, pulling,
                          release_f, moved, ws)
            _trusted_move(candidate, here, moving, n, x, moved, trust_f)
            new_total, new_reached = _call_evaluate(
                units, pack, candidate, targets_p, targets_o, w_pos, w_rot, derive, new,
                scratch, targets_x, w_x)
            accept = new_total <= total_f * (1.0 + accept_slack)
            if adaptive and not accept and not (has_posture and reached_f):
                # a refused adaptive step tried again at once with the fixed lambda (see
                # Engine.advance: the adaptive one can go a long way along directions the
                # goals barely move, where the model is poor)
                _call_propose(units, pack, x, jacobian, error, low, high, fixed_lambda, pull,
                              pulling, release_f, moved, ws)
                _trusted_move(corrected, here, moving, n, x, moved, trust_f)
                again_total, again_reached = _call_evaluate(
                units, pack, corrected, targets_p, targets_o, w_pos, w_rot, derive, alt,
                scratch, targets_x, w_x)
                if again_total <= total_f * (1.0 + accept_slack):
                    candidate, corrected = corrected, candidate
                    new, alt = alt, new
                    new_total, new_reached = again_total, again_reached
                    accept = True
            if has_posture and reached_f:
                # a posture move in the goals' null space, up to two goal-only corrections,
                # taken when the goals are reached again closer to the reference
                for _ in range(2):
                    if new_reached:
                        break
                    for j in range(n):
                        xc[j] = candidate[moving[j]]
                    _call_system(units, pack, new, w_pos, w_rot, jacobian, error, axes, jr,
                                 w_x)
                    _call_propose(units, pack, xc, jacobian, error, low, high, adaptive, pull,
                                  no_pull, release_f, moved, ws)
                    _copy1(corrected, candidate)
                    for j in range(n):
                        corrected[moving[j]] = moved[j]
                    again_total, again_reached = _call_evaluate(
                units, pack, corrected, targets_p, targets_o, w_pos, w_rot, derive, alt,
                scratch, targets_x, w_x)
                    if again_total <= new_total:
                        candidate, corrected = corrected, candidate
                        new, alt = alt, new
                        new_total, new_reached = again_total, again_reached
                for j in range(n):
                    xc[j] = candidate[moving[j]]
                cost_before = _posture_cost(ref, x, posture_full)
                cost_after = _posture_cost(ref, xc, posture_full)
                accept = new_reached and cost_after < cost_before
                step_size = 0.0
                for j in range(n):
                    step_size = max(step_size, abs(xc[j] - x[j]))
                barely = step_size <= settled_rad or \
                    cost_after > settled_gain * cost_before
                settled_f = (accept and barely) or (
                    not accept and trust_f < settled_trust)
            total_before, reached_before = total_f, reached_f
            if accept:
                _copy1(here, candidate)
                cur, new = new, cur
                total_f, reached_f = new_total, new_reached
            elif has_posture and not reached_before and pull_f and total_before > far \
                    and trust_f <= spoiled_trust:
                # the pull spoiled three steps in a row on the way: off until reached, and
                # the next step at full length
                pull_f = False
                trust_f = spoiled_restart_trust
                accept = True
            trust_f = min(1.0, trust_grow * trust_f) if accept else trust_shrink * trust_f
            iterations[f] += 1
            # --- Engine.stalled: a ring of the last `window` totals
            slot = c % window
            if c >= window:
                best_before[f] = min(best_before[f], recent[f, slot])
            recent[f, slot] = total_f
            c += 1
            stalled = False
            if c > window:
                lowest = recent[f, 0]
                for s in range(1, window):
                    lowest = min(lowest, recent[f, s])
                stalled = best_before[f] - lowest <= needed_progress * lowest
            if stalled and has_posture and pull_f and not reached_f:
                pull_f = False  # stalled on the way with the pull: the goals go on without it
                trust_f = 1.0
                stalled = False
            if stalled and use_limits and release_limits and not release_f and not reached_f:
                on_limit = False  # stalled on limits: once, they are released (Engine.stalled)
                for j in range(n):
                    value = here[moving[j]]
                    if value <= low[j] or value >= high[j]:
                        on_limit = True
                        break
                if on_limit:
                    release_f = True
                    trust_f = 1.0
                    stalled = False
            log[i, f] = total_f
            # --- Engine.done
            if reached_f and (settled_f or not has_posture):
                state = 1
                break
            if stalled and not reached_f:
                state = 2
                break
        status[f] = state
        total[f] = total_f
        reached[f] = reached_f
        trust[f] = trust_f
        settled[f] = settled_f
        approach_pull[f] = pull_f
        release[f] = release_f
        _copy2(position_error[f], cur[3])
        _copy2(rotation_error[f], cur[4])
        _rows_out(cur, f, row_error, row_measure, row_reached)
        _frames_out(cur[0], cur[1], f, rotation, start, tip)
    address = cur[0].ctypes.data
    shift = 0 if address == carved[0] else (1 if address == carved[1] else 2)
    return (first + shift) % 3


_call_run_frames = Unit("run_frames", _run_frames, types.int64, lambda: kinds(
    "int", "bool")).call


@njit(**_HELPER)
def _rows_out(state, f, row_error_out, row_measure_out, row_reached_out):
    """The row goals' rows, measures and verdicts of an evaluation `state` into frame f's
    (the outputs' row_error, row_measure, row_reached)."""
    row_error, row_measure, row_reached = state[5], state[7], state[8]
    for q in range(row_error.shape[0]):
        row_error_out[f, q] = row_error[q]
    for r in range(row_measure.shape[0]):
        row_measure_out[f, r] = row_measure[r]
        row_reached_out[f, r] = row_reached[r] > 0.5


@njit(**_HELPER)
def _frames_out(world, tips, f, rotation_out, start_out, tip_out):
    nb = tips.shape[0]
    for b in range(nb + 1):
        for r in range(3):
            for q in range(3):
                rotation_out[f, b, r, q] = world[b, r, q]
    for b in range(nb):
        for r in range(3):
            start_out[f, b, r] = world[b, r, 3]
            tip_out[f, b, r] = tips[b, r]


@njit(**_CALLABLE)
def evaluate_frames(pack, derive):
    """FK of each frame of the pack at address `pack` and the goals' residuals, totals and
    reached flags into its outputs' frames and errors and its frame's total and reached
    (Engine.evaluate; with an anchor and `derive`, the root's values in x_sub re-derived in
    place). The work arrays are carved from the entry's work memory (`work_size`; nothing
    here allocates)."""
    units = group_at(pack, "units")
    x_sub, weights, tip = argument(pack, "x_sub"), argument(pack, "weights"), \
        argument(pack, "tip")
    position_target, rotation_target, point_target = argument(pack, "position_target"), \
        argument(pack, "rotation_target"), argument(pack, "point_target")
    total, reached = argument(pack, "total"), argument(pack, "reached")
    position_error, rotation_error = argument(pack, "position_error"), \
        argument(pack, "rotation_error")
    pos_goals, rot_goals = argument(pack, "pos_goals"), argument(pack, "rot_goals")
    row_kind, row_goal, row_start, row_count = argument(pack, "row_kind"), \
        argument(pack, "row_goal"), argument(pack, "row_start"), argument(pack, "row_count")
    orientation_scale, memory = argument(pack, "orientation_scale"), argument(pack, "work")
    frames = x_sub.shape[0]
    k, n, nb, n_sub, mp, mo, kx, nr = _pack_dims(pack)
    work, _ = _call_carve_work(units, np.int64(memory.ctypes.data), k, n, nb, n_sub, mp, mo,
                               kx, nr, np.int64(0))
    w_pos, w_rot, scratch, carved, w_x = work[6], work[7], work[11], work[12], work[18]
    world, tips = carved[0], carved[1]
    for f in range(frames):
        for p in range(mp):
            w_pos[p] = weights[f, pos_goals[p]]
        for o in range(mo):
            w_rot[o] = weights[f, rot_goals[o]] * orientation_scale
        for r in range(nr):
            w_r = weights[f, row_goal[r]] * (orientation_scale if row_kind[r] != 2 else 1.0)
            for i in range(row_count[r]):
                w_x[row_start[r] + i] = w_r
        state = (world, tips, carved[2], position_error[f], rotation_error[f], carved[5],
                 carved[6], carved[7], carved[8], carved[9])
        total[f], reached[f] = _call_evaluate(
            units, pack, x_sub[f], position_target[f], rotation_target[f], w_pos, w_rot, derive,
            state, scratch, point_target[f], w_x)
        _rows_out(state, f, argument(pack, "row_error"), argument(pack, "row_measure"),
                  argument(pack, "row_reached"))
        _frames_out(world, tips, f, argument(pack, "rotation"), argument(pack, "start"), tip)


@njit(**_CALLABLE)
def fk_frames(x_sub, fk, rotation_out, start_out, tip_out, axes_out, world, tips, units):
    """The reduced model's frames (ReducedModel.frames) of each frame's values, and axes_out
    (L, n_values, 3) the world axis of every value's DOF; world (nb + 1, 4, 4) and tips
    (nb, 3): work space."""
    for f in range(x_sub.shape[0]):
        _call_fk(units, x_sub[f], fk, world, tips, axes_out[f])
        _frames_out(world, tips, f, rotation_out, start_out, tip_out)


# --- the iterations behind one C pointer (`entry.run_frame_entry`)
#
# numba's dispatcher checks the types of a call's arguments one by one: ~4 µs for the
# kernel's 70-odd. So every caller packs them into an int64 array instead (`abi.Pack`: per
# array its address and shape, per bool or int its value, the floats in a float64 array)
# and calls the entry through ctypes with the pack's address (~0.3 µs); the entry and
# `_run_frames` take that address and read each argument where they use it
# (`units.argument`). (The entry once read all of them into `abi`'s named tuples and passed
# those on: ~1000 LLVM arguments, 2.9 s of the cold compile's CPU for the entry alone.)


@njit(**_HELPER)
def _take(base, used, shape):
    """A C array of `shape` at float64 slot `used` from address `base`; the next slot."""
    size = 1
    for extent in shape:
        size *= extent
    return array_at(base + 8 * used, shape, np.float64), used + size


@njit(**_HELPER)
def _carve_state(base, used, nb, n_sub, mp, mo, kx, n, nr, three, four):
    """An evaluation's state at float64 slot `used` from `base`: world (nb + 1, 4, 4), tips
    (nb, 3), DOF axes (n_sub, 3), position and rotation residuals (mp, 3), (mo, 3); the row
    goals' rows (kx,), Jacobian (kx, n), measures and verdicts (nr,), the moving DOFs' axes
    (n, 3); the next slot."""
    world, used = _take(base, used, (nb + 1, four, four))
    tips, used = _take(base, used, (nb, three))
    dof_axes, used = _take(base, used, (n_sub, three))
    position_error, used = _take(base, used, (mp, three))
    rotation_error, used = _take(base, used, (mo, three))
    row_error, used = _take(base, used, (kx,))
    row_jac, used = _take(base, used, (kx, n))
    row_measure, used = _take(base, used, (nr,))
    row_reached, used = _take(base, used, (nr,))
    axes, used = _take(base, used, (n, three))
    return (world, tips, dof_axes, position_error, rotation_error, row_error, row_jac,
            row_measure, row_reached, axes), used


@njit(**_INNER)
def _carve_work(base, k, n, nb, n_sub, mp, mo, kx, nr, first):
    """`_run_frames`' work arrays carved from float64 memory at address `base` (kept alive
    by the caller), and how many float64 they take (`work_size`). The three evaluation states
    are carved in a fixed order; `first` (0-2) says which of them is `cur` (the next two
    are new and alt): a call ends with its final evaluation in any of them, and the next
    call starts from it without a copy."""
    # (every extent an int64 at run time: a literal 3 would make another `_take`)
    three, four, eight, used = np.int64(3), np.int64(4), np.int64(8), np.int64(0)
    jacobian, used = _take(base, used, (k, n))
    error, used = _take(base, used, (k,))
    x, used = _take(base, used, (n,))
    xc, used = _take(base, used, (n,))
    moved, used = _take(base, used, (n,))
    pull, used = _take(base, used, (n,))
    w_pos, used = _take(base, used, (mp,))
    w_rot, used = _take(base, used, (mo,))
    w0, used = _take(base, used, (k, n))  # workspace(k, n)
    w1, used = _take(base, used, (k, k))
    w2, used = _take(base, used, (k,))
    w3, used = _take(base, used, (k, k))
    w4, used = _take(base, used, (k,))
    w5, used = _take(base, used, (n,))
    w6, used = _take(base, used, (k,))
    w7, used = _take(base, used, (n,))
    w8, used = _take(base, used, (n,))
    w9, used = _take(base, used, (n,))
    w10, used = _take(base, used, (n,))
    w11, used = _take(base, used, (n,))
    w12, used = _take(base, used, (k,))
    w13, used = _take(base, used, (n,))
    w14, used = _take(base, used, (k, k))
    axes, used = _take(base, used, (n, three))
    jr, used = _take(base, used, (three, three))
    scratch, used = _take(base, used, (eight, three, three))
    s0, used = _carve_state(base, used, nb, n_sub, mp, mo, kx, n, nr, three, four)
    s1, used = _carve_state(base, used, nb, n_sub, mp, mo, kx, n, nr, three, four)
    s2, used = _carve_state(base, used, nb, n_sub, mp, mo, kx, n, nr, three, four)
    states = (s0, s1, s2)
    cur, new, alt = states[first % 3], states[(first + 1) % 3], states[(first + 2) % 3]
    entry, used = _take(base, used, (n_sub,))
    candidate, used = _take(base, used, (n_sub,))
    corrected, used = _take(base, used, (n_sub,))
    w_x, used = _take(base, used, (kx,))
    ws = (w0, w1, w2, w3, w4, w5, w6, w7, w8, w9, w10, w11, w12, w13, w14)
    return (jacobian, error, x, xc, moved, pull, w_pos, w_rot, ws, axes, jr, scratch, cur, new,
            alt, entry, candidate, corrected, w_x), used


_call_carve_work = Unit("carve_work", _carve_work, types.Tuple((_WORK, types.int64)),
                        lambda: kinds(*["int"] * 10)).call


@njit(**_HELPER)
def work_size(k, n, nb, n_sub, mp, mo, kx, nr, units):
    """How many float64 `_carve_work` takes for these sizes (what a kept frame allocates;
    nothing is read or written at address 0)."""
    return _call_carve_work(units, np.int64(0), k, n, nb, n_sub, mp, mo, kx, nr,
                                    np.int64(0))[1]


@njit(**_CALLABLE)
def work_memory(n_sub, nb, moving, pos_bones, rot_bones, row_p, row_o, row_count, units):
    """`work_size` for these goal tables (`abi.Goals`' of those names), n_sub values and nb
    bones: the float64 a call carves its work arrays from (Python's way to it)."""
    k, n, nb, n_sub, mp, mo, kx, nr = work_dims(n_sub, nb, moving, pos_bones, rot_bones, row_p,
                                                row_o, row_count)
    return work_size(k, n, nb, n_sub, mp, mo, kx, nr, units)


def python_calls():
    """(dispatcher, argument types) of each kernel Python calls (`compiled.CompiledEngine`),
    compiled for exactly these (`jobs`: a call of other types would compile again)."""
    return ((evaluate_frames, kinds("int", "bool")),
            (fk_frames, kinds("f2", "fk", "f4", "f3", "f3", "f3", "f3", "f2", "units")),
            (work_memory, kinds("int", "int", "i1", "i1", "i1", "i1", "i1", "i1", "units")))


@njit(**_HELPER, inline="always")
def run_packed(pack):
    """The iterations (`_run_frames`) with the arguments of the pack at address `pack`;
    returns 1 + the status + 4 * the iterations done (of frame 0), or 0 when the work memory
    is too small. A kept frame (one frame, kept) goes on from the evaluation its work memory
    holds. On return the pack is ready for the next call: its count of stall-history
    entries advanced, fresh cleared, kept set and first (which carved state is current);
    the goals' distances, angles and tips and the whole pose written. A batch passes its
    work memory and empty arrays for the rest of the entry (nothing here allocates: the
    kernels run without numba's reference counting)."""
    x_sub, iterations = argument(pack, "x_sub"), argument(pack, "iterations")
    frames = x_sub.shape[0]
    kept = argument(pack, "kept") and frames == 1
    write_argument(pack, "kept", False)  # (until the kernel returned: a failure leaves it so)
    before = iterations[0] if frames else 0
    first = _call_run_frames(group_at(pack, "units"), pack, kept)
    if first < 0:
        return 0
    value_index = argument(pack, "value_index")
    if value_index.shape[0] == 0 or frames != 1:
        return 1  # (a batch, which passes no whole pose: its caller reads the arrays)
    write_argument(pack, "first", first)  # (the next call's cur)
    position_error, rotation_error = argument(pack, "position_error"), \
        argument(pack, "rotation_error")
    distance, angle = argument(pack, "distance"), argument(pack, "angle")
    for g in range(distance.shape[0]):  # (as Python's math.sqrt(a * a + b * b + c * c))
        e = position_error[0, g]
        distance[g] = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    for g in range(angle.shape[0]):
        e = rotation_error[0, g]
        angle[g] = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    full = argument(pack, "full")
    for j in range(value_index.shape[0]):  # (the whole pose: the values in the caller's)
        full[value_index[j]] = x_sub[0, j]
    goal_tips, tip, pos_bones = argument(pack, "goal_tips"), argument(pack, "tip"), \
        argument(pack, "pos_bones")
    for g in range(goal_tips.shape[0]):
        for r in range(3):
            goal_tips[g, r] = tip[0, pos_bones[g], r]
    fresh = argument(pack, "fresh")
    write_argument(pack, "count", argument(pack, "count") + argument(pack, "n_iterations")
                   + (1 if fresh else 0))
    write_argument(pack, "fresh", False)
    write_argument(pack, "kept", True)
    return 1 + argument(pack, "status")[0] + 4 * (iterations[0] - before)
