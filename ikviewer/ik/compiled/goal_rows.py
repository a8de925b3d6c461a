"""The row goals' (pole, aim, centre of mass) residual rows and exact Jacobians, compiled.

One frame per call, in the kernels' state (`kernels._fk`: world (nb + 1, 4, 4), tips (nb,
3); the moving DOFs' world axes (n, 3), each turning about the start of its bone
``dof_bone[j]``), with the goal's fixed tables as the numpy terms hold them (`PoleTerm`,
`AimTerm`, `ComTerm` in `ikviewer.ik.goals`): the same formulas, the same guards and the same
sign (``J = -d rows / d q``), written out as scalar loops. The module docstrings of
`ikviewer.ik.goals.pole`, `.aim` and `.com` derive them. `row_terms` calls them in every
evaluation (a unit: `kernels._evaluate` calls it through its address; it lives here, with
the rows it links, because numba keys each cache on its function's own file); the tests
compare them to the numpy terms, row for row, on random poses
(tests/test_compiled_goal_rows.py).

Imported only where numba is (as `kernels`).
"""

from __future__ import annotations

import math

from numba import njit

from ikviewer.ik.compiled.units import HELPER, INNER

_STRAIGHT = 1e-9  # as `goals.pole._STRAIGHT`
_SERIES = 1e-3  # as `goals.aim._SERIES`


@njit(**HELPER)
def _motion(axes, world, dof_bone, is_rotation, j, p0, p1, p2, mask):
    """d point / d q_j of a point the DOF moves as `mask` says (3 floats)."""
    w0, w1, w2 = axes[j, 0], axes[j, 1], axes[j, 2]
    if is_rotation[j]:
        pivot = dof_bone[j]
        l0 = p0 - world[pivot, 0, 3]
        l1 = p1 - world[pivot, 1, 3]
        l2 = p2 - world[pivot, 2, 3]
        return ((w1 * l2 - w2 * l1) * mask, (w2 * l0 - w0 * l2) * mask,
                (w0 * l1 - w1 * l0) * mask)
    return w0 * mask, w1 * mask, w2 * mask


@njit(**HELPER)
def _dot(a0, a1, a2, b0, b1, b2):
    return a0 * b0 + a1 * b1 + a2 * b2


@njit(**HELPER)
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(**INNER)
def pole_rows(world, tips, axes, dof_bone, is_rotation, bone, parent, mask_hip, mask_limb,
              target, end_slots, pos_bones, position_target, epsilon, angle_epsilon, jacobian):
    """A pole goal's one row: returns (row, measure, reached) and writes its (n,) Jacobian
    row. `bone`, `parent`: reduced bone indices; `mask_hip`, `mask_limb` (n,): how the DOFs
    move the hip and the limb (`PoleTerm.mask_hip`, `.mask_limb`); `end_slots` (S,): the
    position goals' slots on the limb's end, -1 padded (a straight limb's test), their bones
    `pos_bones` (mp,) and targets `position_target` (mp, 3)."""
    h0, h1, h2 = world[parent, 0, 3], world[parent, 1, 3], world[parent, 2, 3]
    n0, n1, n2 = world[bone, 0, 3], world[bone, 1, 3], world[bone, 2, 3]
    e0, e1, e2 = tips[bone, 0], tips[bone, 1], tips[bone, 2]
    k0, k1, k2 = n0 - h0, n1 - h1, n2 - h2
    t0, t1, t2 = target[0] - h0, target[1] - h1, target[2] - h2
    r0, r1, r2 = e0 - h0, e1 - h1, e2 - h2
    reach = math.sqrt(_dot(r0, r1, r2, r0, r1, r2))
    inv = 1.0 / max(reach, 1e-300)
    a0, a1, a2 = r0 * inv, r1 * inv, r2 * inv
    ka = _dot(k0, k1, k2, a0, a1, a2)
    ta = _dot(t0, t1, t2, a0, a1, a2)
    c0, c1, c2 = _cross(k0, k1, k2, t0, t1, t2)
    y = _dot(a0, a1, a2, c0, c1, c2)
    x = _dot(k0, k1, k2, t0, t1, t2) - ka * ta
    b0, b1, b2 = k0 - ka * a0, k1 - ka * a1, k2 - ka * a2
    bend = math.sqrt(_dot(b0, b1, b2, b0, b1, b2))
    o0, o1, o2 = t0 - ta * a0, t1 - ta * a1, t2 - ta * a2
    off_line = math.sqrt(_dot(o0, o1, o2, o0, o1, o2))
    straight = bend <= _STRAIGHT * math.sqrt(_dot(k0, k1, k2, k0, k1, k2))
    on_line = off_line <= 1e-12 * (1.0 + math.sqrt(_dot(t0, t1, t2, t0, t1, t2)))
    phi = math.atan2(y, x)
    flat = straight or on_line
    reached = abs(phi) <= angle_epsilon
    if straight:
        stretched = end_slots.shape[0] > 0 and end_slots[0] >= 0
        for s in range(end_slots.shape[0]):
            slot = end_slots[s]
            if slot < 0:
                break
            q = pos_bones[slot]
            g0 = position_target[slot, 0] - h0
            g1 = position_target[slot, 1] - h1
            g2 = position_target[slot, 2] - h2
            p0, p1, p2 = tips[q, 0] - h0, tips[q, 1] - h1, tips[q, 2] - h2
            if not (math.sqrt(_dot(g0, g1, g2, g0, g1, g2))
                    >= math.sqrt(_dot(p0, p1, p2, p0, p1, p2)) - epsilon):
                stretched = False
        reached = stretched
    n = axes.shape[0]
    if flat:
        for j in range(n):
            jacobian[j] = 0.0
        return 0.0, abs(phi), reached or on_line
    ta0, ta1, ta2 = _cross(t0, t1, t2, a0, a1, a2)
    ak0, ak1, ak2 = _cross(a0, a1, a2, k0, k1, k2)
    size = max(x * x + y * y, 1e-300)
    for j in range(n):
        dh0, dh1, dh2 = _motion(axes, world, dof_bone, is_rotation, j, h0, h1, h2,
                                mask_hip[j])
        dn0, dn1, dn2 = _motion(axes, world, dof_bone, is_rotation, j, n0, n1, n2,
                                mask_limb[j])
        de0, de1, de2 = _motion(axes, world, dof_bone, is_rotation, j, e0, e1, e2,
                                mask_limb[j])
        dk0, dk1, dk2 = dn0 - dh0, dn1 - dh1, dn2 - dh2
        dt0, dt1, dt2 = -dh0, -dh1, -dh2
        dr0, dr1, dr2 = de0 - dh0, de1 - dh1, de2 - dh2
        along = _dot(a0, a1, a2, dr0, dr1, dr2)
        da0 = (dr0 - a0 * along) * inv
        da1 = (dr1 - a1 * along) * inv
        da2 = (dr2 - a2 * along) * inv
        dy = (_dot(c0, c1, c2, da0, da1, da2) + _dot(ta0, ta1, ta2, dk0, dk1, dk2)
              + _dot(ak0, ak1, ak2, dt0, dt1, dt2))
        dx = (_dot(t0, t1, t2, dk0, dk1, dk2) + _dot(k0, k1, k2, dt0, dt1, dt2)
              - (_dot(a0, a1, a2, dk0, dk1, dk2) + _dot(k0, k1, k2, da0, da1, da2)) * ta
              - ka * (_dot(a0, a1, a2, dt0, dt1, dt2) + _dot(t0, t1, t2, da0, da1, da2)))
        jacobian[j] = -(x * dy - y * dx) / size
    return phi, abs(phi), reached or on_line


@njit(**INNER)
def aim_rows(world, axes, dof_bone, is_rotation, bone, axis, mask, target, angle_epsilon,
             rows, jacobian):
    """An aim goal's three rows into `rows` (3,) and their Jacobian into `jacobian` (3, n);
    returns (measure, reached). `axis` (3,): the unit axis in the bone's frame; `mask` (n,):
    how the DOFs move the bone (`AimTerm.mask`)."""
    s0, s1, s2 = world[bone, 0, 3], world[bone, 1, 3], world[bone, 2, 3]
    d0 = world[bone, 0, 0] * axis[0] + world[bone, 0, 1] * axis[1] + world[bone, 0, 2] * axis[2]
    d1 = world[bone, 1, 0] * axis[0] + world[bone, 1, 1] * axis[1] + world[bone, 1, 2] * axis[2]
    d2 = world[bone, 2, 0] * axis[0] + world[bone, 2, 1] * axis[1] + world[bone, 2, 2] * axis[2]
    v0, v1, v2 = target[0] - s0, target[1] - s1, target[2] - s2
    distance = math.sqrt(_dot(v0, v1, v2, v0, v1, v2))
    near = distance <= 1e-12
    n = axes.shape[0]
    if near:
        for i in range(3):
            rows[i] = 0.0
            for j in range(n):
                jacobian[i, j] = 0.0
        return 0.0, angle_epsilon >= 0.0
    scale = 1.0 / distance
    u0, u1, u2 = v0 * scale, v1 * scale, v2 * scale
    c0, c1, c2 = _cross(d0, d1, d2, u0, u1, u2)
    sigma = math.sqrt(_dot(c0, c1, c2, c0, c1, c2))
    kappa = _dot(d0, d1, d2, u0, u1, u2)
    if sigma < 1e-12 and kappa < 0.0:  # exactly away: any axis at right angles will do
        m = 0
        if abs(d1) < abs(d0):
            m = 1
        if abs(d2) < abs(d0) and abs(d2) < abs(d1):
            m = 2
        if m == 0:
            x0, x1, x2 = _cross(d0, d1, d2, 1.0, 0.0, 0.0)
        elif m == 1:
            x0, x1, x2 = _cross(d0, d1, d2, 0.0, 1.0, 0.0)
        else:
            x0, x1, x2 = _cross(d0, d1, d2, 0.0, 0.0, 1.0)
        size = math.sqrt(_dot(x0, x1, x2, x0, x1, x2))
        c0, c1, c2 = 1e-12 * (x0 / size), 1e-12 * (x1 / size), 1e-12 * (x2 / size)
        sigma = 1e-12
    theta = math.atan2(sigma, kappa)
    s2_ = sigma * sigma
    if sigma < _SERIES and kappa > 0.0:
        ratio = 1.0 + s2_ / 6.0
        h = -2.0 / 3.0 - s2_ / 5.0
    else:
        ratio = theta / sigma
        h = (kappa * sigma - theta) / sigma ** 3
    rows[0], rows[1], rows[2] = ratio * c0, ratio * c1, ratio * c2
    for j in range(n):
        w0, w1, w2 = axes[j, 0], axes[j, 1], axes[j, 2]
        turn = mask[j] if is_rotation[j] else 0.0
        dd0, dd1, dd2 = _cross(w0, w1, w2, d0, d1, d2)
        dd0, dd1, dd2 = dd0 * turn, dd1 * turn, dd2 * turn
        ds0, ds1, ds2 = _motion(axes, world, dof_bone, is_rotation, j, s0, s1, s2, mask[j])
        along = _dot(u0, u1, u2, ds0, ds1, ds2)
        du0 = -(ds0 - u0 * along) * scale
        du1 = -(ds1 - u1 * along) * scale
        du2 = -(ds2 - u2 * along) * scale
        p0, p1, p2 = _cross(dd0, dd1, dd2, u0, u1, u2)
        q0, q1, q2 = _cross(d0, d1, d2, du0, du1, du2)
        dc0, dc1, dc2 = p0 + q0, p1 + q1, p2 + q2
        dkappa = _dot(u0, u1, u2, dd0, dd1, dd2) + _dot(d0, d1, d2, du0, du1, du2)
        dratio = h * _dot(c0, c1, c2, dc0, dc1, dc2) - dkappa
        jacobian[0, j] = -(ratio * dc0 + dratio * c0)
        jacobian[1, j] = -(ratio * dc1 + dratio * c1)
        jacobian[2, j] = -(ratio * dc2 + dratio * c2)
    return theta, theta <= angle_epsilon


@njit(**INNER)
def com_rows(world, tips, axes, dof_bone, is_rotation, masses, carried, select, target,
             epsilon, rows, jacobian):
    """A centre-of-mass goal's rows (k,) along the `select` (k,) axes into `rows` and their
    Jacobian into `jacobian` (k, n); returns (measure, reached). `masses` (nb,): the mass
    model's, per reduced bone; `carried` (nb, n): ``masses[b] * mask[b, j]`` (`ComTerm`)."""
    nb = masses.shape[0]
    n = axes.shape[0]
    total = 0.0
    m0 = m1 = m2 = 0.0
    for b in range(nb):
        total += masses[b]
        m0 += masses[b] * (0.5 * (world[b, 0, 3] + tips[b, 0]))
        m1 += masses[b] * (0.5 * (world[b, 1, 3] + tips[b, 1]))
        m2 += masses[b] * (0.5 * (world[b, 2, 3] + tips[b, 2]))
    com = (m0 / total, m1 / total, m2 / total)
    size = 0.0
    for r in range(select.shape[0]):
        rows[r] = target[select[r]] - com[select[r]]
        size += rows[r] * rows[r]
    measure = math.sqrt(size)
    for j in range(n):
        carried_mass = 0.0
        v0 = v1 = v2 = 0.0
        for b in range(nb):
            c = carried[b, j]
            if c != 0.0:
                carried_mass += c
                v0 += c * (0.5 * (world[b, 0, 3] + tips[b, 0]))
                v1 += c * (0.5 * (world[b, 1, 3] + tips[b, 1]))
                v2 += c * (0.5 * (world[b, 2, 3] + tips[b, 2]))
        w0, w1, w2 = axes[j, 0], axes[j, 1], axes[j, 2]
        if is_rotation[j]:
            pivot = dof_bone[j]
            l0 = v0 - carried_mass * world[pivot, 0, 3]
            l1 = v1 - carried_mass * world[pivot, 1, 3]
            l2 = v2 - carried_mass * world[pivot, 2, 3]
            motion = _cross(w0, w1, w2, l0, l1, l2)
        else:
            motion = (carried_mass * w0, carried_mass * w1, carried_mass * w2)
        for r in range(select.shape[0]):
            jacobian[r, j] = motion[select[r]] / total
    return measure, measure <= epsilon


@njit(**INNER)
def row_terms(state, goals, point_target, position_target, w_x, epsilon, angle_epsilon):
    """The row goals' (pole, aim, com; `goal_rows`) rows, Jacobians, measures and verdicts
    into `state` at its FK; returns (their weighted sum of squares, all reached or off)."""
    world, tips, dof_axes, row_error, row_jac, row_measure, row_reached, axes = \
        state[0], state[1], state[2], state[5], state[6], state[7], state[8], state[9]
    moving, dof_bone, is_rotation = goals.moving, goals.dof_bone, goals.is_rotation
    for j in range(moving.shape[0]):
        v = moving[j]
        axes[j, 0], axes[j, 1], axes[j, 2] = dof_axes[v, 0], dof_axes[v, 1], dof_axes[v, 2]
    total_sq = 0.0
    reached = True
    for r in range(goals.row_kind.shape[0]):
        kind, first, count = goals.row_kind[r], goals.row_start[r], goals.row_count[r]
        if kind == 0:
            row, measure, hit = pole_rows(
                world, tips, axes, dof_bone, is_rotation, goals.row_bones[r, 0],
                goals.row_bones[r, 1], goals.row_masks[r, 0], goals.row_masks[r, 1],
                point_target[r], goals.row_ends[r], goals.pos_bones, position_target, epsilon,
                angle_epsilon, row_jac[first])
            row_error[first] = row
        elif kind == 1:
            measure, hit = aim_rows(
                world, axes, dof_bone, is_rotation, goals.row_bones[r, 0], goals.row_axis[r],
                goals.row_masks[r, 0], point_target[r], angle_epsilon,
                row_error[first:first + count], row_jac[first:first + count])
        else:
            measure, hit = com_rows(
                world, tips, axes, dof_bone, is_rotation, goals.masses, goals.carried,
                goals.row_select[r, :count], point_target[r], epsilon,
                row_error[first:first + count], row_jac[first:first + count])
        row_measure[r] = measure
        row_reached[r] = 1.0 if hit else 0.0
        w = w_x[first]
        for i in range(count):
            e = w * row_error[first + i]
            total_sq += e * e
        if not (hit or w <= 0.0):
            reached = False
    return total_sq, reached
