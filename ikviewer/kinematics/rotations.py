"""Elementary rotations and Euler-angle conversions (column vectors, radians).

An *order* string lists axes as the matrix product reads left to right: ``"zyx"`` means
``R = Rz(az) @ Ry(ay) @ Rx(ax)``, so the x rotation is applied to a vector first.
"""

from __future__ import annotations

import math

import numpy as np

AXIS_INDEX = {"x": 0, "y": 1, "z": 2}


_EYE3 = np.eye(3)
_EYE3.flags.writeable = False


def elementary_parts(axis: int) -> np.ndarray:
    """(3, 3, 3): P0, P1, P2 with ``axis_rotation(axis, t) = P0 + cos t P1 + sin t P2``."""
    parts = np.zeros((3, 3, 3))
    i, j = (axis + 1) % 3, (axis + 2) % 3
    parts[0, axis, axis] = 1.0
    parts[1, i, i] = parts[1, j, j] = 1.0
    parts[2, i, j], parts[2, j, i] = -1.0, 1.0
    return parts


def stack_last(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """(..., 3) from three (...) arrays of one shape: ``np.stack(..., axis=-1)`` without its
    Python-level overhead (it matters in the IK's per-iteration kernels)."""
    out = np.empty(x.shape + (3,))
    out[..., 0], out[..., 1], out[..., 2] = x, y, z
    return out


def axis_rotation(axis: int, angle_rad: float | np.ndarray) -> np.ndarray:
    """Rotation matrix about a coordinate axis.

    Args:
        axis: 0, 1 or 2 for x, y, z.
        angle_rad: scalar or array of shape ``(...)``.

    Returns:
        Array of shape ``(..., 3, 3)``.
    """
    angle = np.asarray(angle_rad, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(angle.shape + (3, 3))
    i, j = (axis + 1) % 3, (axis + 2) % 3
    out[..., axis, axis] = 1.0
    out[..., i, i] = c
    out[..., j, j] = c
    out[..., i, j] = -s
    out[..., j, i] = s
    return out


def euler_to_matrix(angles_rad: np.ndarray, order: str) -> np.ndarray:
    """Compose elementary rotations.

    Args:
        angles_rad: shape ``(..., len(order))``; ``angles_rad[..., k]`` is the angle about
            axis ``order[k]``.
        order: e.g. ``"zyx"`` for ``Rz @ Ry @ Rx``.

    Returns:
        Array of shape ``(..., 3, 3)``.
    """
    angles = np.asarray(angles_rad, dtype=float)
    result = np.broadcast_to(np.eye(3), angles.shape[:-1] + (3, 3)).copy()
    for k, letter in enumerate(order.lower()):
        result = result @ axis_rotation(AXIS_INDEX[letter], angles[..., k])
    return result


def matrix_to_euler(rotation: np.ndarray, order: str) -> np.ndarray:
    """Inverse of `euler_to_matrix` for a three-axis order with distinct axes.

    Exact to rounding everywhere, also near gimbal lock: with ``R = Ra(t0) Rb(t1) Rc(t2)``,
    row ``a`` of R is ``e_a^T Rb(t1) Rc(t2)`` (the first factor leaves it alone), which gives
    the middle angle by an atan2 and the last one; the first angle then comes from the residual
    rotation ``R (Rb Rc)^T = Ra(t0)``, so whatever rounding the last two angles carry, the three
    of them rebuild R to rounding. (An arcsin of the corner entry loses half the digits near
    +-90°: about 1e-6 in the matrix.)

    Args:
        rotation: shape ``(3, 3)``, a proper rotation.
        order: three distinct letters, e.g. ``"zyx"``.

    Returns:
        Angles in radians, shape ``(3,)``, ``angles[k]`` about ``order[k]``. The middle angle
        lies in [-pi/2, pi/2]; at gimbal lock the last angle is set to zero.
    """
    order = order.lower()
    if len(order) != 3 or len(set(order)) != 3:
        raise ValueError(f"matrix_to_euler needs three distinct axes, got {order!r}")
    a, b, c = (AXIS_INDEX[letter] for letter in order)
    # With (a, b, c) an even (+1) or odd (-1) permutation of (0, 1, 2), row a of R is
    # (cos t1 cos t2, -sign cos t1 sin t2, sign sin t1) in columns (a, b, c).
    sign = 1.0 if (b - a) % 3 == 1 else -1.0
    r = np.asarray(rotation, dtype=float)
    row_a, row_b, row_c = float(r[a, a]), float(r[a, b]), float(r[a, c])
    across = math.hypot(row_a, row_b)  # |cos t1|
    t1 = math.atan2(sign * row_c, across)
    t2 = math.atan2(-sign * row_b, row_a) if across > 1e-15 else 0.0  # 0 at gimbal lock
    residual = r @ (axis_rotation(b, t1) @ axis_rotation(c, t2)).T  # = Ra(t0)
    i, j = (a + 1) % 3, (a + 2) % 3
    t0 = math.atan2(float(residual[j, i]), float(residual[i, i]))
    return np.array([t0, t1, t2])


def rotation_log(rotation: np.ndarray) -> np.ndarray:
    """Rotation vectors (axis * angle, radians) of rotation matrices, batched.

    Accurate everywhere: the skew part near 0, the symmetric part near pi (where the skew
    part vanishes and the angle from it would lose all digits).

    Args:
        rotation: (..., 3, 3) proper rotations.

    Returns:
        (..., 3) rotation vectors with angles in [0, pi].
    """
    r = np.asarray(rotation, dtype=float)
    skew = 0.5 * stack_last(r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0],
                            r[..., 1, 0] - r[..., 0, 1])
    sin_angle = np.sqrt(np.add.reduce(skew * skew, axis=-1))
    cos_angle = 0.5 * (r[..., 0, 0] + r[..., 1, 1] + r[..., 2, 2] - 1.0)
    angle = np.arctan2(sin_angle, cos_angle)
    # angle / sin(angle), with its series near 0
    small = sin_angle < 1e-8
    factor = np.where(small, 1.0 + angle * angle / 6.0,
                      angle / np.where(small, 1.0, sin_angle))
    out = skew * factor[..., None]
    near_pi = (cos_angle < 0.0) & (sin_angle < 1e-4)
    if np.logical_or.reduce(near_pi, axis=None):
        # R = I cos + (1 - cos) a a^T + sin [a]x: take a from the largest diagonal of the
        # symmetric part, its sign from the (small) skew part.
        rp = r[near_pi]
        sym = 0.5 * (rp + np.swapaxes(rp, -1, -2)) - cos_angle[near_pi][:, None, None] * np.eye(3)
        col = np.argmax(np.diagonal(sym, axis1=-2, axis2=-1), axis=-1)
        axis = sym[np.arange(len(rp)), :, col]
        axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
        sign = np.where(np.sum(axis * skew[near_pi], axis=-1) < 0.0, -1.0, 1.0)
        out[near_pi] = axis * (sign * angle[near_pi])[:, None]
    return out


def skew_matrix(vector: np.ndarray) -> np.ndarray:
    """(..., 3, 3) the cross-product matrices [v]x of (..., 3) vectors."""
    v = np.asarray(vector, dtype=float)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def rotation_exp(vector: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices of (..., 3) rotation vectors (Rodrigues), the inverse of
    `rotation_log` (series near angle 0)."""
    v = np.asarray(vector, dtype=float)
    angle = np.sqrt(np.sum(v * v, axis=-1))[..., None, None]
    k = skew_matrix(v)
    small = angle < 1e-8
    safe = np.where(small, 1.0, angle)
    a = np.where(small, 1.0, np.sin(safe) / safe)
    b = np.where(small, 0.5, (1.0 - np.cos(safe)) / (safe * safe))
    return np.eye(3) + a * k + b * (k @ k)


def right_jacobian_inverse(vector: np.ndarray) -> np.ndarray:
    """(..., 3, 3) the inverse right Jacobian of SO(3) at rotation vectors (..., 3).

    ``log(exp(phi) exp(eps)) = phi + J_r^-1(phi) eps + O(eps^2)``:
    ``J_r^-1 = I + [phi]x / 2 + (1/t^2 - (1 + cos t) / (2 t sin t)) [phi]x^2`` (t = |phi|;
    the coefficient tends to 1/12 as t -> 0).
    """
    v = np.asarray(vector, dtype=float)
    angle_sq = np.add.reduce(v * v, axis=-1)
    angle = np.sqrt(angle_sq)
    small = angle < 1e-4
    safe = np.where(small, 1.0, angle)
    coefficient = np.where(
        small, 1.0 / 12.0 + angle_sq / 720.0,
        1.0 / (safe * safe) - (1.0 + np.cos(safe)) / (2.0 * safe * np.sin(safe)))
    k = skew_matrix(v)
    return _EYE3 + 0.5 * k + coefficient[..., None, None] * (k @ k)


def matrix_to_euler_batch(rotation: np.ndarray, order: str) -> np.ndarray:
    """`matrix_to_euler` for (..., 3, 3) rotations at once (same formula, same accuracy; see
    `EulerAngles`, which does the work).

    Returns:
        (..., 3) angles in radians, ``angles[..., k]`` about ``order[k]``.
    """
    order = order.lower()
    if len(order) != 3 or len(set(order)) != 3:
        raise ValueError(f"matrix_to_euler_batch needs three distinct axes, got {order!r}")
    r = np.asarray(rotation, dtype=float)
    return EulerAngles(order)(r.reshape(-1, 3, 3)).reshape(r.shape[:-2] + (3,))


class EulerAngles:
    """`matrix_to_euler`'s formula for (F, 3, 3) rotations of one fixed order, its tables
    built once (the IK re-derives the root's angles every iteration): the residual's two
    needed entries come from a tabulated bilinear form instead of two rotation matrices."""

    def __init__(self, order: str) -> None:
        order = order.lower()
        if len(order) != 3 or len(set(order)) != 3:
            raise ValueError(f"EulerAngles needs three distinct axes, got {order!r}")
        a, b, c = (AXIS_INDEX[letter] for letter in order)
        self._a, self._b, self._c = a, b, c
        self._sign = 1.0 if (b - a) % 3 == 1 else -1.0
        self._i, self._j = (a + 1) % 3, (a + 2) % 3
        # row i of R_b(t1) R_c(t2) = (u_b outer u_c) @ table, u = (1, cos t, sin t)
        parts = (elementary_parts(b), elementary_parts(c))
        self._table = np.array([(parts[0][q] @ parts[1][r])[self._i]
                                for q in range(3) for r in range(3)])  # (9, 3)
        self._bias = np.array([np.pi / 2, np.pi / 2, 0.0])
        self._unit = np.array([0.0, 1.0, 1.0])

    def __call__(self, rotation: np.ndarray) -> np.ndarray:
        """(F, 3) angles of (F, 3, 3) rotations, ``angles[:, k]`` about ``order[k]``."""
        a, b, c, i, j, sign = self._a, self._b, self._c, self._i, self._j, self._sign
        row_a, row_b, row_c = rotation[:, a, a], rotation[:, a, b], rotation[:, a, c]
        across = np.hypot(row_a, row_b)
        t1 = np.arctan2(sign * row_c, across)
        t2 = np.where(across > 1e-15, np.arctan2(-sign * row_b, row_a), 0.0)
        pair = np.empty((t1.shape[0], 2, 1))
        pair[:, 0, 0], pair[:, 1, 0] = t1, t2
        u = np.sin(pair * self._unit + self._bias)  # (F, 2, 3): (1, cos, sin) of t1 and t2
        terms = (u[:, 0, :, None] * u[:, 1, None, :]).reshape(-1, 9)
        row = np.matmul(terms, self._table)  # (F, 3): row i of R_b(t1) R_c(t2)
        ji = np.add.reduce(rotation[:, j] * row, axis=-1)
        ii = np.add.reduce(rotation[:, i] * row, axis=-1)
        return stack_last(np.arctan2(ji, ii), t1, t2)
