"""`solve_batch` keeps its engine (and the engine's compiled binding) per problem structure
and reuses it for the next problem of that structure: every result must be bit for bit what
a fresh engine gives, the new problem's own targets must be the ones solved (not the kept
problem's), and a structure change never meets a kept engine."""

from __future__ import annotations

import numpy as np
import pytest
from ik_testing import arm_starts_and_tips, compiled_engine, numpy_engine

from ikviewer.ik import (
    GoalParams,
    PinGoal,
    PositionGoal,
    build_problem,
    compiled,
    driver,
    solve_batch,
)
from ikviewer.kinematics.fk import forward_kinematics_batch


def _problem(skeleton, target, weight: float = 1.0, pin: bool = True):
    goals = [PositionGoal("rhand", target, weight=weight)]
    if pin:
        goals.append(PinGoal("lfoot"))
    return build_problem(skeleton, goals)


def _same(a, b) -> None:
    assert np.array_equal(a.values, b.values)
    assert np.array_equal(a.reached, b.reached)
    assert np.array_equal(a.states, b.states)
    assert np.array_equal(a.iterations, b.iterations)
    assert np.array_equal(a.position_error, b.position_error, equal_nan=True)
    assert np.array_equal(a.orientation_error_deg, b.orientation_error_deg, equal_nan=True)
    assert a.engine == b.engine


@pytest.mark.parametrize("engine", ["numpy", "compiled"])
def test_a_kept_engine_solves_bit_for_bit_as_a_fresh_one(skeleton, fresh_cache, engine):
    """Problems of one structure, one after the other (each with its own default target, and
    with per-frame targets): the same results as with the cache emptied before each."""
    params = GoalParams(max_iterations=80)
    starts, tips = arm_starts_and_tips(skeleton, 1)

    def runs():
        out = []
        for k in range(4):
            problem = _problem(skeleton, tips[k])
            out.append(solve_batch(problem, starts, params))
            out.append(solve_batch(problem, starts, params, targets=[tips[::-1], None]))
        return out

    with compiled_engine(enable=True) if engine == "compiled" else numpy_engine():
        kept = runs()
        assert len(driver._batch_engines) == 1
        fresh = []
        for k in range(4):
            problem = _problem(skeleton, tips[k])
            driver.clear_solve_cache()
            fresh.append(solve_batch(problem, starts, params))
            driver.clear_solve_cache()
            fresh.append(solve_batch(problem, starts, params, targets=[tips[::-1], None]))
    for a, b in zip(kept, fresh, strict=True):
        _same(a, b)
        assert a.engine == engine


def test_the_new_problems_own_target_is_solved(skeleton, fresh_cache):
    """After a problem of the same structure was solved (its engine kept), the next one
    reaches its own target, not the kept problem's."""
    starts, tips = arm_starts_and_tips(skeleton, 2, count=1)
    first = _problem(skeleton, tips[0] + np.array([3.0, 0.0, 0.0]))
    second = _problem(skeleton, tips[0])
    solve_batch(first, starts)
    result = solve_batch(second, starts)
    hand = skeleton.index("rhand")
    tip = forward_kinematics_batch(skeleton, result.values).end_world[0, hand]
    assert result.reached[0]
    assert np.linalg.norm(tip - tips[0]) <= GoalParams().epsilon


def test_a_structure_change_never_meets_a_kept_engine(skeleton, fresh_cache):
    """Another weight, params or engine switch: a separate entry, results as fresh."""
    starts, tips = arm_starts_and_tips(skeleton, 3)
    with numpy_engine():
        solve_batch(_problem(skeleton, tips[0]), starts)
        heavier = solve_batch(_problem(skeleton, tips[0], weight=2.0), starts)
        looser = solve_batch(_problem(skeleton, tips[0]), starts, GoalParams(epsilon=0.05))
        assert len(driver._batch_engines) == 3
        driver.clear_solve_cache()
        _same(heavier, solve_batch(_problem(skeleton, tips[0], weight=2.0), starts))
        driver.clear_solve_cache()
        _same(looser, solve_batch(_problem(skeleton, tips[0]), starts,
                                  GoalParams(epsilon=0.05)))
        driver.clear_solve_cache()
        with compiled_engine(enable=True):
            fast = solve_batch(_problem(skeleton, tips[0]), starts)
        assert fast.engine == "compiled" and heavier.engine == "numpy"
        assert not compiled.is_enabled()
    assert len(driver._batch_engines) == 1
