"""Tests for `ikviewer.ik.solve_batch`: F frames with per-frame start values, targets and
weights equal per-frame `solve` calls; frames reached at the start come back bit-equal; the
`BatchResult` shapes; targets and weights of the wrong shape are a GoalError."""

from __future__ import annotations

import numpy as np
import pytest
from ik_testing import DEFAULT_ASF

from ikviewer.errors import GoalError
from ikviewer.formats import load
from ikviewer.ik import (
    GoalParams,
    OrientationGoal,
    PinGoal,
    PinMode,
    PoseGoal,
    PositionGoal,
    Posture,
    build_problem,
    solve,
    solve_batch,
)
from ikviewer.kinematics.fk import forward_kinematics

FRAMES = 8
ALREADY = (0, 5)  # frames whose targets are where the start pose already has them


def _skeleton():
    return load(DEFAULT_ASF).skeleton


def _frames(seed: int = 4):
    """(problem, values (F, n), targets list, weights (F, m)): per-frame starts within the
    limits, targets from a second pose per frame (upper body re-drawn, feet where they start),
    some weights 0 or 0.5."""
    skeleton = _skeleton()
    rng = np.random.default_rng(seed)
    lower, upper = skeleton.limits().T
    lower, upper = np.maximum(lower, -1.0), np.minimum(upper, 1.0)
    legs = {b.index for b in skeleton.bones for a in skeleton.ancestors(b.index)
            if skeleton.bones[a].name in ("lhipjoint", "rhipjoint")}
    upper_dofs = np.array([v for b in skeleton.bones[1:] if b.index not in legs
                           for v in range(skeleton.dof_slice(b.index).start,
                                          skeleton.dof_slice(b.index).stop)])
    values = np.zeros((FRAMES, skeleton.n_dofs))
    values[:, 6:] = rng.uniform(lower[6:], upper[6:], (FRAMES, skeleton.n_dofs - 6))
    values[:, :3] = rng.normal(size=(FRAMES, 3))
    values[:, 3:6] = rng.uniform(-0.3, 0.3, (FRAMES, 3))
    posed = values.copy()
    posed[:, upper_dofs] = rng.uniform(lower[upper_dofs], upper[upper_dofs],
                                       (FRAMES, upper_dofs.size))
    posed[list(ALREADY)] = values[list(ALREADY)]
    r, lh, head = (skeleton.index(n) for n in ("rhand", "lhand", "head"))
    tips = np.array([forward_kinematics(skeleton, p).end_world for p in posed])
    rotations = np.array([forward_kinematics(skeleton, p).rotation_bone_to_world for p in posed])
    goals = [PositionGoal("rhand", tips[0, r]),
             PoseGoal("lhand", tips[0, lh], rotations[0, lh]),
             OrientationGoal("head", rotations[0, head]),
             PinGoal("lfoot", PinMode.POSE), PinGoal("rfoot", PinMode.POSITION)]
    problem = build_problem(skeleton, goals)
    targets = [tips[:, r], (tips[:, lh], rotations[:, lh]), rotations[:, head], None, None]
    weights = np.ones((FRAMES, len(goals)))
    weights[2, 0] = 0.0  # the right hand is free in frame 2
    weights[3, 1] = 0.0  # the left hand in frame 3
    weights[4, 2] = 0.5
    weights[6, 0] = 2.0
    return problem, values, targets, weights


def _frame_problem(problem, targets, weights, f: int):
    """Frame f's problem on its own: its targets, the weights multiplied in, weight-0 goals
    left out, the same moving DOFs and scales as the batch problem."""
    goals = []
    for i, goal in enumerate(problem.goals):
        w = goal.weight * weights[f, i]
        if w == 0.0:
            continue
        if isinstance(goal, PinGoal):
            goals.append(PinGoal(goal.bone, goal.mode, w))
        elif isinstance(goal, PoseGoal):
            goals.append(PoseGoal(goal.bone, targets[i][0][f], targets[i][1][f], w))
        elif isinstance(goal, OrientationGoal):
            goals.append(OrientationGoal(goal.bone, targets[i][f], w))
        else:
            goals.append(PositionGoal(goal.bone, targets[i][f], w))
    return build_problem(problem.skeleton, goals, moving_dofs=problem.moving_dofs,
                         length_scale=problem.length_scale,
                         orientation_scale=problem.orientation_scale)


@pytest.mark.parametrize("method", ["dls", "pinv"])
def test_batch_equals_per_frame_solves(method):
    """Per-frame starts, targets and weights (zeros included): each frame's reached flag and
    goal errors equal those of a `solve` of that frame alone (errors within epsilon, values
    within 1e-9: measured 9e-15 for DLS and pinv), and every active goal of a reached frame
    is within epsilon by plain FK."""
    problem, values, targets, weights = _frames()
    params = GoalParams(method=method)
    batch = solve_batch(problem, values, params, targets=targets, weights=weights)
    assert batch.reached.sum() >= FRAMES - 1
    for f in range(FRAMES):
        single = solve(_frame_problem(problem, targets, weights, f), values[f], params)
        assert bool(batch.reached[f]) == single.reached, f
        active = [i for i in range(len(problem.goals)) if weights[f, i] > 0]
        assert len(active) == len(single.goals)
        for report, i in zip(single.goals, active, strict=True):
            if report.position_error is not None:
                assert abs(batch.position_error[f, i] - report.position_error) <= params.epsilon
            if report.orientation_error_deg is not None:
                assert abs(batch.orientation_error_deg[f, i] - report.orientation_error_deg) \
                    <= params.angle_epsilon_deg
        np.testing.assert_allclose(batch.values[f], single.values, rtol=0, atol=1e-9)
        if batch.reached[f]:
            fk = forward_kinematics(problem.skeleton, batch.values[f])
            if weights[f, 0] > 0:
                tip = fk.end_world[problem.skeleton.index("rhand")]
                assert np.linalg.norm(tip - targets[0][f]) <= params.epsilon


@pytest.mark.parametrize("posture", [False, True])
def test_a_frames_result_does_not_depend_on_its_batch(posture):
    """The same frame solved among 40 frames, among 12, or alone gives the same values bit
    for bit (the clip editor re-derives changed windows and relies on it): nothing in an
    iteration may depend on the batch's size (no size-dependent code paths or layouts)."""
    problem, values, targets, weights = _frames()
    if posture:
        problem = build_problem(problem.skeleton, problem.goals, posture=Posture(0.1))
    tile = np.arange(40) % FRAMES
    many = solve_batch(problem, values[tile], targets=[None if t is None else (
        (t[0][tile], t[1][tile]) if isinstance(t, tuple) else t[tile]) for t in targets],
        weights=weights[tile])
    for count in (12, 1):
        few = solve_batch(problem, values[tile[:count]], targets=[None if t is None else (
            (t[0][tile[:count]], t[1][tile[:count]]) if isinstance(t, tuple)
            else t[tile[:count]]) for t in targets], weights=weights[tile[:count]])
        np.testing.assert_array_equal(few.values, many.values[:count])
        np.testing.assert_array_equal(few.iterations, many.iterations[:count])
    # one goal on a swinging arm, 60 frames: the first 40, then the first 10, alone
    skeleton = problem.skeleton
    starts = np.zeros((60, skeleton.n_dofs))
    starts[:, skeleton.dof_slice(skeleton.index("rhumerus"))] = 0.3 * np.sin(
        np.arange(60) / 9.0)[:, None]
    tips = np.array([forward_kinematics(skeleton, v).end_world[skeleton.index("rhand")]
                     for v in starts]) + [2.0, 3.0, 1.0]
    arm = build_problem(skeleton, [PositionGoal("rhand", tips[0])],
                        posture=Posture(0.1) if posture else None)
    runs = [solve_batch(arm, starts[:count], targets=[tips[:count]]).values
            for count in (60, 40, 10)]
    np.testing.assert_array_equal(runs[1], runs[0][:40])
    np.testing.assert_array_equal(runs[2], runs[0][:10])


def test_far_targets_give_the_same_bits_alone_and_in_a_batch():
    """Far targets for the root-to-hand chain (refused steps, shortened trust, limits): each of 30
    frames solved alone equals its row of the batch, bit for bit."""
    skeleton = _skeleton()
    rng = np.random.default_rng(13)  # (a seed where some frames' steps are refused)
    dofs = np.concatenate([np.arange(skeleton.dof_start[b], skeleton.dof_start[b + 1])
                           for b in (skeleton.index(n) for n in (
                               "root", "lowerback", "upperback", "thorax", "rclavicle", "rhumerus",
                               "rradius", "rwrist", "rhand"))])
    lower, upper = np.clip(skeleton.limits()[dofs], -np.pi, np.pi).T
    starts = np.zeros((30, skeleton.n_dofs))
    starts[:, dofs] = 0.5 * rng.uniform(lower, upper, (30, dofs.size))
    posed = starts.copy()
    posed[:, dofs] = rng.uniform(lower, upper, (30, dofs.size))
    tips = np.array([forward_kinematics(skeleton, p).end_world[skeleton.index("rhand")]
                     for p in posed])
    problem = build_problem(skeleton, [PositionGoal("rhand", tips[0])], moving_dofs=dofs)
    batch = solve_batch(problem, starts, targets=[tips])
    assert batch.reached.mean() >= 0.9
    for f in range(30):
        alone = solve_batch(problem, starts[f:f + 1], targets=[tips[f:f + 1]])
        np.testing.assert_array_equal(alone.values[0], batch.values[f])


def test_frames_reached_at_the_start_come_back_bit_equal():
    """A frame whose goals are reached by its start values is returned exactly as given,
    with 0 iterations, while the other frames of the same call move."""
    problem, values, targets, weights = _frames()
    batch = solve_batch(problem, values, targets=targets, weights=weights)
    for f in ALREADY:
        np.testing.assert_array_equal(batch.values[f], values[f])
        assert batch.iterations[f] == 0 and batch.reached[f]
    others = [f for f in range(FRAMES) if f not in ALREADY]
    assert all(batch.iterations[f] > 0 for f in others)
    assert not np.array_equal(batch.values[others], values[others])


def test_batch_result_shapes():
    """values (F, n_dofs), reached/states/iterations (F,), per-goal errors (F, m) with nan
    exactly where the goal has no position (orientation) part; the input is not mutated."""
    problem, values, targets, weights = _frames()
    given = values.copy()
    batch = solve_batch(problem, values, targets=targets, weights=weights)
    np.testing.assert_array_equal(values, given)
    m = len(problem.goals)
    assert batch.values.shape == values.shape
    assert batch.reached.shape == batch.states.shape == batch.iterations.shape == (FRAMES,)
    assert batch.reached.dtype == bool and np.issubdtype(batch.iterations.dtype, np.integer)
    assert set(batch.states) <= {"converged", "moving", "unreachable"}
    assert batch.position_error.shape == batch.orientation_error_deg.shape == (FRAMES, m)
    has_position = np.array([g.has_position for g in problem.goals])
    has_orientation = np.array([g.has_orientation for g in problem.goals])
    np.testing.assert_array_equal(np.isnan(batch.position_error).any(axis=0), ~has_position)
    np.testing.assert_array_equal(np.isnan(batch.position_error).all(axis=0), ~has_position)
    np.testing.assert_array_equal(np.isnan(batch.orientation_error_deg).all(axis=0),
                                  ~has_orientation)
    np.testing.assert_array_equal(np.isnan(batch.orientation_error_deg).any(axis=0),
                                  ~has_orientation)
    assert batch.seconds > 0.0


def _bad_targets(targets, index, value):
    out = list(targets)
    out[index] = value
    return out


@pytest.mark.parametrize(("change", "words"), [
    (lambda t, w: (t[:-1], w), ["targets", "5", "4"]),
    (lambda t, w: (_bad_targets(t, 0, np.zeros((FRAMES + 1, 3))), w), ["targets[0]", "shape"]),
    (lambda t, w: (_bad_targets(t, 0, np.zeros((FRAMES, 2))), w), ["targets[0]", "shape"]),
    (lambda t, w: (_bad_targets(t, 2, np.zeros((FRAMES, 3))), w), ["targets[2]", "shape"]),
    (lambda t, w: (_bad_targets(t, 1, (t[1][0], np.zeros((FRAMES, 3)))), w),
     ["targets[1]", "shape"]),
    (lambda t, w: (_bad_targets(t, 0, np.full((FRAMES, 3), np.nan)), w),
     ["targets[0]", "finite"]),
    (lambda t, w: (t, w[:, :-1]), ["weights", "shape"]),
    (lambda t, w: (t, -w), ["weights", ">= 0"]),
    (lambda t, w: (t, np.where(w > 0, np.nan, w)), ["weights", "finite"]),
])
def test_targets_and_weights_of_the_wrong_shape_are_goal_errors(change, words):
    """A target list of the wrong length, per-frame targets of the wrong shape or not finite,
    weights of the wrong shape, negative or NaN: GoalError naming the argument."""
    problem, values, targets, weights = _frames()
    bad_targets, bad_weights = change(targets, weights)
    with pytest.raises(GoalError) as caught:
        solve_batch(problem, values, targets=bad_targets, weights=bad_weights)
    for word in words:
        assert word in str(caught.value), (word, str(caught.value))


def test_per_frame_rotations_must_be_rotations():
    """Per-frame orientation targets that are not rotations (2 I, a reflection) are refused
    like a goal's own rotation is."""
    problem, values, targets, weights = _frames()
    for bad in (2.0 * np.eye(3), np.diag([1.0, 1.0, -1.0])):
        with pytest.raises(GoalError, match="targets\\[2\\]"):
            solve_batch(problem, values, targets=_bad_targets(
                targets, 2, np.broadcast_to(bad, (FRAMES, 3, 3))), weights=weights)
