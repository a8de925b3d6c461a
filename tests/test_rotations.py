"""Tests for ikviewer.kinematics.rotations against explicit matrices and round trips."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ikviewer.kinematics.rotations import (
    EulerAngles,
    axis_rotation,
    euler_to_matrix,
    matrix_to_euler,
    matrix_to_euler_batch,
)

ORDERS = ["".join(p) for p in itertools.permutations("xyz")]  # all 6 three-axis orders

S30 = 0.5
C30 = math.sqrt(3.0) / 2.0


def test_axis_rotation_x_30_matches_written_matrix() -> None:
    """Rx(30 deg) is [[1,0,0],[0,c,-s],[0,s,c]] (right-handed, column vectors)."""
    expected = np.array([[1.0, 0.0, 0.0], [0.0, C30, -S30], [0.0, S30, C30]])
    np.testing.assert_allclose(axis_rotation(0, math.radians(30)), expected, atol=1e-15)


def test_axis_rotation_y_30_matches_written_matrix() -> None:
    """Ry(30 deg) is [[c,0,s],[0,1,0],[-s,0,c]]."""
    expected = np.array([[C30, 0.0, S30], [0.0, 1.0, 0.0], [-S30, 0.0, C30]])
    np.testing.assert_allclose(axis_rotation(1, math.radians(30)), expected, atol=1e-15)


def test_axis_rotation_z_30_matches_written_matrix() -> None:
    """Rz(30 deg) is [[c,-s,0],[s,c,0],[0,0,1]]."""
    expected = np.array([[C30, -S30, 0.0], [S30, C30, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(axis_rotation(2, math.radians(30)), expected, atol=1e-15)


def test_axis_rotation_quarter_turns_move_basis_vectors() -> None:
    """A +90 deg turn maps x->y about z, y->z about x, z->x about y (right-hand rule)."""
    e = np.eye(3)
    np.testing.assert_allclose(axis_rotation(2, math.pi / 2) @ e[0], e[1], atol=1e-15)
    np.testing.assert_allclose(axis_rotation(0, math.pi / 2) @ e[1], e[2], atol=1e-15)
    np.testing.assert_allclose(axis_rotation(1, math.pi / 2) @ e[2], e[0], atol=1e-15)


def test_axis_rotation_broadcasts_over_angle_arrays() -> None:
    """An angle array of shape (4, 5) gives (4, 5, 3, 3), each equal to the scalar call."""
    angles = np.linspace(-3, 3, 20).reshape(4, 5)
    out = axis_rotation(1, angles)
    assert out.shape == (4, 5, 3, 3)
    np.testing.assert_allclose(out[2, 3], axis_rotation(1, float(angles[2, 3])), atol=1e-15)


def test_euler_to_matrix_product_order_is_left_to_right() -> None:
    """euler_to_matrix([a, b, c], "zyx") is Rz(a) @ Ry(b) @ Rx(c), so x acts first."""
    a, b, c = 0.3, -1.1, 2.0
    expected = axis_rotation(2, a) @ axis_rotation(1, b) @ axis_rotation(0, c)
    np.testing.assert_allclose(euler_to_matrix([a, b, c], "zyx"), expected, atol=1e-15)
    # Hand-worked: Rz(90) Ry(90) Rx(0) maps z -> (Ry: z -> x) -> (Rz: x -> y) = y.
    r = euler_to_matrix(np.radians([90.0, 90.0, 0.0]), "zyx")
    np.testing.assert_allclose(r @ [0.0, 0.0, 1.0], [0.0, 1.0, 0.0], atol=1e-15)


def test_euler_to_matrix_is_case_insensitive_and_batched() -> None:
    """Order letters in either case; an (N, 3) angle array gives (N, 3, 3)."""
    angles = np.random.default_rng(1).uniform(-3, 3, size=(7, 3))
    batch = euler_to_matrix(angles, "XZY")
    assert batch.shape == (7, 3, 3)
    np.testing.assert_allclose(batch[4], euler_to_matrix(angles[4], "xzy"), atol=1e-15)


@pytest.mark.parametrize("order", ORDERS)
def test_matrix_to_euler_round_trips_angles_for_every_order(order: str) -> None:
    """Angles with the middle one inside (-pi/2, pi/2) come back exactly, for all 6 orders."""
    rng = np.random.default_rng(7)
    for _ in range(200):
        angles = np.array(
            [rng.uniform(-math.pi, math.pi), rng.uniform(-1.5, 1.5), rng.uniform(-math.pi, math.pi)]
        )
        back = matrix_to_euler(euler_to_matrix(angles, order), order)
        np.testing.assert_allclose(back, angles, atol=1e-9)


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("middle", [math.pi / 2, -math.pi / 2])
def test_matrix_to_euler_at_gimbal_lock_reproduces_the_matrix(order: str, middle: float) -> None:
    """At middle angle +-90 deg the angles are not unique: the last is 0 and the matrix matches."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        angles = np.array([rng.uniform(-3, 3), middle, rng.uniform(-3, 3)])
        rotation = euler_to_matrix(angles, order)
        back = matrix_to_euler(rotation, order)
        assert back[2] == 0.0
        assert back[1] == pytest.approx(middle, abs=1e-7)
        np.testing.assert_allclose(euler_to_matrix(back, order), rotation, atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(
    order=st.sampled_from(ORDERS),
    angles=st.tuples(*(st.floats(-10.0, 10.0, allow_nan=False) for _ in range(3))),
)
def test_matrix_to_euler_then_back_gives_the_same_rotation(
    order: str, angles: tuple[float, float, float]
) -> None:
    """For any angles (even outside the principal ranges) the recovered angles rebuild R."""
    rotation = euler_to_matrix(np.array(angles), order)
    back = matrix_to_euler(rotation, order)
    assert -math.pi / 2 - 1e-12 <= back[1] <= math.pi / 2 + 1e-12
    np.testing.assert_allclose(euler_to_matrix(back, order), rotation, atol=1e-7)


def test_matrix_to_euler_rejects_repeated_axes() -> None:
    """Orders like "zxz" or two-letter orders are refused with ValueError."""
    with pytest.raises(ValueError):
        matrix_to_euler(np.eye(3), "zxz")
    with pytest.raises(ValueError):
        matrix_to_euler(np.eye(3), "xy")


@pytest.mark.parametrize("order", ORDERS)
def test_euler_matrices_are_proper_rotations(order: str) -> None:
    """R.T @ R = I and det R = 1 for random angles."""
    angles = np.random.default_rng(11).uniform(-7, 7, size=(50, 3))
    r = euler_to_matrix(angles, order)
    np.testing.assert_allclose(
        np.swapaxes(r, -1, -2) @ r, np.broadcast_to(np.eye(3), r.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)


@pytest.mark.parametrize("order", ["xyz", "xzy", "yxz", "yzx", "zxy", "zyx"])
def test_matrix_to_euler_batch_equals_the_single_version_and_rebuilds(order: str) -> None:
    """The stacked decomposition gives matrix_to_euler's angles, also at gimbal lock."""

    rng = np.random.default_rng(11)
    angles = rng.uniform(-np.pi, np.pi, (60, 3))
    angles[:10, 1] = np.pi / 2
    angles[10:20, 1] = -np.pi / 2 + 1e-9
    rotations = euler_to_matrix(angles, order)
    stacked = matrix_to_euler_batch(rotations.reshape(6, 10, 3, 3), order).reshape(60, 3)
    single = np.array([matrix_to_euler(r, order) for r in rotations])
    np.testing.assert_allclose(stacked, single, atol=1e-14)
    np.testing.assert_allclose(euler_to_matrix(stacked, order), rotations, atol=1e-14)


@pytest.mark.parametrize("order", ["xyz", "xzy", "yxz", "yzx", "zxy", "zyx"])
def test_euler_angles_of_one_order_match_the_scalar_decomposition(order):
    """`EulerAngles(order)` (the IK's per-iteration root decomposition, and what
    `matrix_to_euler_batch` runs) gives the angles of the scalar `matrix_to_euler` to
    rounding, on random rotations and at gimbal lock (middle angle +-90 degrees), and they
    rebuild the rotation."""
    rng = np.random.default_rng(4)
    angles = rng.uniform(-3.0, 3.0, (60, 3))
    angles[:20, 1] = np.pi / 2
    angles[20:40, 1] = -np.pi / 2 + 1e-12
    rotations = np.array([euler_to_matrix(a, order) for a in angles])
    ours = EulerAngles(order)(rotations)
    scalar = np.array([matrix_to_euler(r, order) for r in rotations[40:]])
    np.testing.assert_allclose(ours[40:], scalar, rtol=0, atol=1e-12)
    rebuilt = np.array([euler_to_matrix(a, order) for a in ours])
    np.testing.assert_allclose(rebuilt, rotations, rtol=0, atol=1e-12)
