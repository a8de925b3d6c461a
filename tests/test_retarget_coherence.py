"""Tests for the retarget's frame-to-frame choices (ikviewer.edit.retarget.coherence) and the
rotation jumps it is measured by (measures.rotation_jumps_deg)."""

from __future__ import annotations

import itertools

import numpy as np

from ikviewer.edit.retarget.coherence import into_limits, rotation_steps, steady_path
from ikviewer.edit.retarget.measures import rotation_jumps_deg
from ikviewer.edit.retarget.transfer import rest_values
from ikviewer.formats.asf import read_asf
from ikviewer.kinematics.fk import forward_kinematics_batch
from ikviewer.kinematics.rotations import axis_rotation
from ikviewer.resources import asset_path


def _path_cost(costs: np.ndarray, steps: np.ndarray, weight: float, path) -> float:
    total = sum(costs[k, p] for k, p in enumerate(path))
    return total + weight * sum(steps[k, a, b] for k, (a, b) in enumerate(itertools.pairwise(path)))


def test_steady_path_is_the_cheapest_path_through_the_frames() -> None:
    """On small random problems the path equals the best of every possible path (brute force
    over all 3^6 of them), for weights 0, 0.5 and 3."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        costs = rng.uniform(0.0, 2.0, (6, 3))
        steps = rng.uniform(0.0, 2.0, (5, 3, 3))
        for weight in (0.0, 0.5, 3.0):
            path = steady_path(costs, steps, weight)
            best = min(_path_cost(costs, steps, weight, p)
                       for p in itertools.product(range(3), repeat=6))
            assert np.isclose(_path_cost(costs, steps, weight, path), best, atol=1e-12)


def test_steady_path_stays_unless_the_gain_pays_for_the_jump() -> None:
    """Option 1 is better by 0.1 a frame for 10 frames: worth a switch there and back costing
    2 x 0.4 at weight 1, not at weight 10; and one frame long it is never worth it."""
    costs = np.zeros((20, 2))
    costs[:, 1] = 0.5
    costs[5:15, 1] = -0.1
    steps = np.full((19, 2, 2), 0.4)
    steps[:, 0, 0] = steps[:, 1, 1] = 0.0
    assert steady_path(costs, steps, 1.0).tolist() == [0] * 5 + [1] * 10 + [0] * 5
    assert steady_path(costs, steps, 10.0).tolist() == [0] * 20
    costs[:, 1] = 0.5
    costs[10, 1] = -0.1
    assert steady_path(costs, steps, 1.0).tolist() == [0] * 20
    assert steady_path(np.zeros((0, 2)), np.zeros((0, 2, 2)), 1.0).size == 0


def test_into_limits_keeps_a_wrist_twist_near_180_at_one_end() -> None:
    """A CMU wrist's ry range (-180, 0): a wanted twist wavering about 180 degrees (179, -179,
    ...) stays at -180 (a plain clamp sends 179 to 0: a half turn between frames); angles
    inside the range, or a turn away from it, come back as they are."""
    wanted = np.radians([179.0, -179.0, 178.0, -177.0, 179.5])
    out = into_limits(wanted, -np.pi, 0.0)
    assert np.allclose(out, [np.radians(-180.0), np.radians(-179.0), -np.pi,
                             np.radians(-177.0), -np.pi])
    assert np.ptp(np.clip(wanted, -np.pi, 0.0)) > np.radians(170.0)  # what a plain clamp does
    inside = np.radians([-170.0, -90.0, -10.0])
    assert np.allclose(into_limits(inside, -np.pi, 0.0), inside)
    assert np.allclose(into_limits(inside + 2 * np.pi, -np.pi, 0.0), inside)


def test_into_limits_wavering_across_the_range_stays_at_one_end() -> None:
    """Range (-30, 30) degrees, the wanted angle wavering 10 degrees about 180, right across
    the range from it: each frame's nearest end flips (170 -> +30, 190 -> -30), the output
    stays at one end; a wanted angle that moves across for good is followed."""
    frames = np.arange(40)
    wanted = np.radians(180.0 + 10.0 * np.sin(frames))
    low, high = np.radians(-30.0), np.radians(30.0)
    out = into_limits(wanted, low, high)
    assert np.ptp(out) == 0.0 and np.isclose(abs(out[0]), high)
    crossing = np.radians(np.concatenate([np.full(20, 100.0), np.full(20, -100.0)]))
    out = into_limits(crossing, low, high)
    assert np.allclose(out[:20], high) and np.allclose(out[20:], low)


def test_rotation_steps_are_the_angles_between_frames() -> None:
    """A rotation turning 10 degrees a frame about z steps 10 degrees; against a copy turned
    by a fixed 90 degrees, 90 and more."""
    turning = axis_rotation(2, np.radians(10.0) * np.arange(5))
    assert np.allclose(np.degrees(rotation_steps(turning, turning)), 10.0)
    turned = turning @ axis_rotation(0, np.pi / 2)
    assert np.all(np.degrees(rotation_steps(turning, turned)) >= 90.0 - 1e-9)


def test_rotation_jumps_are_each_bones_own_turn_between_frames() -> None:
    """On the built-in skeleton, lfemur's rx stepping 5 degrees a frame and lhumerus's rz 2:
    those bones jump 5 and 2 degrees between frames, every other bone (the children carried
    along) 0."""
    skeleton = read_asf(asset_path("default.asf"))
    values = np.tile(rest_values(skeleton), (6, 1))
    for name, letter, step in (("lfemur", "rx", 5.0), ("lhumerus", "rz", 2.0)):
        bone = skeleton.bone(name)
        k = [d.value for d in bone.dofs].index(letter)
        values[:, int(skeleton.dof_start[bone.index]) + k] = np.radians(step) * np.arange(6)
    jumps = rotation_jumps_deg(skeleton, forward_kinematics_batch(skeleton, values))
    assert jumps.shape == (5, skeleton.n_bones)
    expected = np.zeros(skeleton.n_bones)
    expected[skeleton.index("lfemur")] = 5.0
    expected[skeleton.index("lhumerus")] = 2.0
    assert np.allclose(jumps, expected, atol=1e-5)


def test_a_candidate_switch_with_a_pop_is_eased_over_a_few_frames() -> None:
    """A knee (the built-in ltibia, rx only) held at 10 degrees by one candidate and 50 by the
    other, the path switching at frame 10: the eased knee turns from 10 to 50 in steps of
    at most 5 degrees around frame 10, the frames further off untouched; the same switch
    between two frames that the motion itself turns 60 degrees apart is left alone."""
    from ikviewer.edit.retarget.candidates import _ease_switches

    skeleton = read_asf(asset_path("default.asf"))
    bone = skeleton.bone("ltibia")
    column = int(skeleton.dof_start[bone.index])
    count = 20
    held = np.stack([axis_rotation(0, np.full(count, np.radians(a))) for a in (10.0, 50.0)],
                    axis=1)  # (F, 2, 3, 3); the tibia's axis frame is the identity
    assert np.allclose(bone.axis_rotation, np.eye(3))
    path = np.array([0] * 10 + [1] * 10)
    steps = np.stack([np.stack([rotation_steps(held[:, a], held[:, b]) for b in (0, 1)], -1)
                      for a in (0, 1)], -2)
    values = np.tile(rest_values(skeleton), (count, 1))
    values[:, column] = np.radians(np.where(path == 0, 10.0, 50.0))
    out, chosen = held[np.arange(count), path].copy(), held[np.arange(count), path].copy()
    _ease_switches(bone, skeleton, path, held, held, steps, out, chosen, values)
    knee = np.degrees(values[:, column])
    assert np.all(np.abs(np.diff(knee)) <= 5.0 + 1e-6), knee.round(1)
    assert np.allclose(knee[:6], 10.0) and np.allclose(knee[14:], 50.0)
    assert np.isclose(knee[9] + knee[10], 60.0)  # centred on the switch
    steps[9, 0, 0] = steps[9, 1, 1] = np.radians(60.0)  # the motion turns as far there
    values[:, column] = np.radians(np.where(path == 0, 10.0, 50.0))
    _ease_switches(bone, skeleton, path, held, held, steps, out, chosen, values)
    assert np.allclose(np.degrees(values[:, column]), np.where(path == 0, 10.0, 50.0))
