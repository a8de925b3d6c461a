"""`solve` keeps its set-up (engine, compiled binding, pack) per problem structure and reuses
it for the next problem of that structure: every result must be bit for bit the one a fresh
`Stepper` gives (values, state, iterations, errors, reports), in both engines, with and
without pins, and a structure change (goals, weights, limits, params, engine) never meets a
kept entry."""

from __future__ import annotations

import numpy as np
import pytest
from ik_testing import DEFAULT_ASF, compiled_engine, numpy_engine

from ikviewer.formats import load
from ikviewer.ik import (
    GoalParams,
    PinGoal,
    PinMode,
    PoseGoal,
    PositionGoal,
    Posture,
    Stepper,
    build_problem,
    compiled,
    driver,
    solve,
)
from ikviewer.kinematics.fk import forward_kinematics

ARMS = ("lhumerus", "lradius", "lwrist", "rhumerus", "rradius", "rwrist", "thorax")


def _targets(skeleton, seed: int):
    """Both hands' tips and the left hand's rotation in a random arm pose within limits."""
    rng = np.random.default_rng(seed)
    pose = np.zeros(skeleton.n_dofs)
    for bone in ARMS:
        part = skeleton.dof_slice(skeleton.index(bone))
        lower, upper = np.clip(skeleton.limits()[part], -1.0, 1.0).T
        pose[part] = rng.uniform(lower, upper)
    fk = forward_kinematics(skeleton, pose)
    right, left = skeleton.index("rhand"), skeleton.index("lhand")
    return (fk.end_world[right].copy(), fk.end_world[left].copy(),
            fk.rotation_bone_to_world[left].copy())


def _problem(skeleton, seed: int, *, pins: bool = True, weight: float = 1.0,
             use_limits: bool = True):
    right, left, rotation = _targets(skeleton, seed)
    goals = [PositionGoal("rhand", right, weight=weight), PoseGoal("lhand", left, rotation)]
    if pins:
        goals += [PinGoal("lfoot", PinMode.POSE), PinGoal("rfoot", PinMode.POSE)]
    return build_problem(skeleton, goals, posture=Posture(weight=0.1), use_limits=use_limits)


def _fresh(problem, start, params):
    """What `solve` did before it kept anything: a new Stepper per call."""
    return Stepper(problem, params).iterate(start, params.max_iterations, restart=True)


def _assert_same(got, want) -> None:
    assert got.values.tobytes() == want.values.tobytes()
    assert got.state == want.state
    assert got.iterations == want.iterations
    assert got.errors.tobytes() == want.errors.tobytes()
    assert got.goals == want.goals
    assert got.engine == want.engine


def _abab(skeleton, params, **kinds):
    """Problems A, B, A (new objects, same structure) and a start moved off rest, through the
    cache, each equal to its fresh solve; A and B really differ."""
    start = np.zeros(skeleton.n_dofs)
    start[skeleton.dof_slice(skeleton.index("lradius"))] = 0.3
    problems = [_problem(skeleton, seed, **kinds) for seed in (1, 2, 1, 3)]
    results = []
    for problem in problems:
        got = solve(problem, start, params)
        _assert_same(got, _fresh(problem, start, params))
        results.append(got)
    assert results[0].values.tobytes() != results[1].values.tobytes()
    assert results[0].iterations > 0
    # (one structure: one kept set-up, served to every problem after the first)
    assert len(driver._steppers) == 1
    return results


@pytest.mark.parametrize("pins", [True, False])
@pytest.mark.parametrize("use_limits", [True, False])
def test_numpy_cached_solves_equal_fresh(skeleton, fresh_cache, pins, use_limits):
    with numpy_engine():  # (whatever the run's mode: IKVIEWER_TEST_COMPILED=1 runs compiled)
        assert not compiled.is_enabled()
        results = _abab(skeleton, GoalParams(), pins=pins, use_limits=use_limits)
    assert results[0].engine == "numpy"


@pytest.fixture
def compiled_on():
    pytest.importorskip("numba")
    with compiled_engine(enable=True):
        yield


@pytest.mark.parametrize("pins", [True, False])
def test_compiled_cached_solves_equal_fresh(skeleton, fresh_cache, compiled_on, pins):
    results = _abab(skeleton, GoalParams(), pins=pins)
    assert results[0].engine == "compiled"
    assert results[1].engine == "compiled"


def test_structure_changes_never_meet_a_kept_entry(skeleton, fresh_cache):
    start = np.zeros(skeleton.n_dofs)
    base = _problem(skeleton, 1)
    solve(base, start)
    right, left, rotation = _targets(skeleton, 2)
    other_goals = build_problem(skeleton, [PositionGoal("lhand", left),
                                           PinGoal("lfoot", PinMode.POSE),
                                           PinGoal("rfoot", PinMode.POSE)],
                                posture=Posture(weight=0.1))
    variants = [
        (_problem(skeleton, 2, weight=0.5), GoalParams()),  # another weight
        (_problem(skeleton, 2, use_limits=False), GoalParams()),  # limits off
        (_problem(skeleton, 2, pins=False), GoalParams()),  # no pins
        (other_goals, GoalParams()),  # other goals
        (_problem(skeleton, 2), GoalParams(epsilon=1e-4)),  # other params
    ]
    keys = {driver._structure_key(base, GoalParams())}
    for problem, params in variants:
        key = driver._structure_key(problem, params)
        assert key not in keys
        keys.add(key)
        _assert_same(solve(problem, start, params), _fresh(problem, start, params))
    assert driver._structure_key(_problem(skeleton, 5), GoalParams()) == \
        driver._structure_key(base, GoalParams())
    # the engine switch is part of the key (an engine binds the compiled path once)
    with numpy_engine():  # (the switch as it was after: the run's mode may have it on)
        off = driver._structure_key(base, GoalParams())
    assert off[-1] is False


def test_another_skeleton_is_never_served(skeleton, fresh_cache):
    """Equal structure on a second, equal skeleton object: its own entry."""
    twin = load(DEFAULT_ASF).skeleton
    start = np.zeros(skeleton.n_dofs)
    solve(_problem(skeleton, 1), start)
    problem = _problem(twin, 2)
    got = solve(problem, start)
    _assert_same(got, _fresh(problem, start, GoalParams()))
    assert len(driver._steppers) == 2
    assert all(s.problem.skeleton in (skeleton, twin) for s in driver._steppers.values())
