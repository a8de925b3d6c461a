"""`solve_batch_in_rings` solves rows in turns, each ring's start made from the rings solved
before it (the clip editor's key window, from the key outward). Each ring must come out bit
for bit as `solve_batch` of its rows gives it, on both engines; the engines agree on where
the hand ends; bad calls get a clear error."""

from __future__ import annotations

import numpy as np
import pytest
from ik_testing import arm_starts_and_tips, compiled_engine, numpy_engine

from ikviewer.errors import GoalError, PoseError
from ikviewer.ik import (
    GoalParams,
    PinGoal,
    PositionGoal,
    Posture,
    build_problem,
    driver,
    solve_batch,
    solve_batch_in_rings,
)
from ikviewer.ik.goals.posture import PostureReference
from ikviewer.kinematics.fk import forward_kinematics_batch

RINGS = [slice(0, 1), slice(1, 3), slice(3, 5), slice(5, 7)]


def _chained_start(starts: np.ndarray, k: int, solved: np.ndarray) -> np.ndarray:
    """Ring k's start: its own start rows moved by half the last row of ring k-1's change."""
    rows = starts[RINGS[k]]
    if k == 0:
        return rows.copy()
    inner = RINGS[k - 1].stop - 1
    return rows + 0.5 * (solved[inner] - starts[inner])


@pytest.mark.parametrize("engine", ["numpy", "compiled"])
@pytest.mark.parametrize("far", [False, True], ids=["reachable", "one-out-of-reach"])
def test_each_ring_is_what_solve_batch_gives_its_rows(skeleton, engine, far, monkeypatch):
    """Rings chained by their starts: every ring's values, reports and states equal
    `solve_batch` of that ring's rows from the same start, with the same targets and goal
    weights (a ring with a goal switched off included; with `far`, a row whose target is out
    of reach, which stalls and is restarted). On the compiled engine a ring runs on its kept
    call (`compiled.rings`), the general run only for the ring with a stalled row; the
    reference is the general run (`solve_batch` of a ring's few rows would take the window
    call too)."""
    params = GoalParams(max_iterations=80)
    starts, tips = arm_starts_and_tips(skeleton, 5, count=7)
    if far:
        tips[6] += (40.0, 0.0, 0.0)  # (an arm's length is about 20 units)
    problem = build_problem(skeleton, [PositionGoal("rhand", tips[0])])
    weights = np.ones((7, 1))
    weights[4, 0] = 0.0  # (no goal there: the row stays at its start)
    seen = []

    def start_of(k, solved):
        seen.append(k)
        return _chained_start(starts, k, solved)

    general_runs = []
    solved_run = driver._solved_run

    def counted(engine_, x_sub, *args):
        general_runs.append(x_sub.shape[0])
        return solved_run(engine_, x_sub, *args)

    with compiled_engine(enable=True) if engine == "compiled" else numpy_engine():
        driver.clear_solve_cache()
        monkeypatch.setattr(driver, "_solved_run", counted)
        rings = solve_batch_in_rings(problem, RINGS, start_of, params, targets=[tips],
                                     weights=weights)
        monkeypatch.setattr(driver, "_solved_run", solved_run)
        monkeypatch.setattr(driver, "_RING_CALL_ROWS", 0)  # (the general run, not a ring's)
        solved = np.full_like(starts, np.nan)
        for k, ring in enumerate(RINGS):
            one = solve_batch(problem, _chained_start(starts, k, solved), params,
                              targets=[tips[ring]], weights=weights[ring])
            solved[ring] = one.values
            assert np.array_equal(rings.values[ring], one.values)
            assert np.array_equal(rings.reached[ring], one.reached)
            assert np.array_equal(rings.states[ring], one.states)
            assert np.array_equal(rings.iterations[ring], one.iterations)
            assert np.array_equal(rings.position_error[ring], one.position_error,
                                  equal_nan=True)
            assert rings.engine == one.engine == engine
    assert seen == [0, 1, 2, 3]
    assert rings.reached[[0, 1, 2, 3, 5]].all()
    assert rings.reached[6] != far
    assert (rings.states[6] == "unreachable") == far
    assert general_runs == ([2] if far else []) if engine == "compiled" else [1, 2, 2, 2]
    assert np.array_equal(rings.values[4], _chained_start(starts, 2, solved)[1])


def test_the_engines_put_the_hand_in_the_same_place(skeleton):
    """numpy (the reference) and compiled: every ring's hand within 10 x epsilon."""
    params = GoalParams(max_iterations=80)
    starts, tips = arm_starts_and_tips(skeleton, 5, count=7)
    problem = build_problem(skeleton, [PositionGoal("rhand", tips[0])])

    def solve():
        driver.clear_solve_cache()
        return solve_batch_in_rings(problem, RINGS, lambda k, s: _chained_start(starts, k, s),
                                    params, targets=[tips]).values

    with numpy_engine():
        reference = solve()
    with compiled_engine(enable=True):
        fast = solve()
    hand = skeleton.index("rhand")
    gap = np.linalg.norm(forward_kinematics_batch(skeleton, reference).end_world[:, hand]
                         - forward_kinematics_batch(skeleton, fast).end_world[:, hand], axis=1)
    assert gap.max() <= 10 * params.epsilon


def test_bad_calls_say_what_is_wrong(skeleton):
    starts, tips = arm_starts_and_tips(skeleton, 5, count=7)
    pinned = build_problem(skeleton, [PositionGoal("rhand", tips[0]), PinGoal("lfoot")])
    with pytest.raises(GoalError, match="pins"):
        solve_batch_in_rings(pinned, RINGS, lambda k, s: starts[RINGS[k]])
    problem = build_problem(skeleton, [PositionGoal("rhand", tips[0])])
    with pytest.raises(PoseError, match="ring 1: expected 2 start rows, got 1"):
        solve_batch_in_rings(problem, RINGS, lambda k, s: starts[:1])


@pytest.mark.parametrize("count", [1, 2])
@pytest.mark.parametrize("far", [False, True], ids=["reachable", "one-out-of-reach"])
def test_a_small_batch_on_the_compiled_engine_runs_as_one_ring(skeleton, count, far,
                                                               monkeypatch):
    """`solve_batch` of one or two rows on the compiled engine (a key frame's solve) goes
    through the kept window call, pins held: every output bit for bit what the general run gives
    (`_RING_CALL_ROWS` 0), which it takes only when a row stalls."""
    starts, tips = arm_starts_and_tips(skeleton, 8, count=count)
    if far:
        tips[-1] += (200.0, 0.0, 0.0)  # (out of the body's reach with a foot pinned)
    problem = build_problem(skeleton, [PositionGoal("rhand", tips[0]), PinGoal("lfoot")])
    params = GoalParams(max_iterations=80)
    general_runs = []
    solved_run = driver._solved_run

    def counted(engine_, x_sub, *args):
        general_runs.append(x_sub.shape[0])
        return solved_run(engine_, x_sub, *args)

    with compiled_engine(enable=True):
        driver.clear_solve_cache()
        monkeypatch.setattr(driver, "_solved_run", counted)
        ring = solve_batch(problem, starts, params, targets=[tips, None])
        monkeypatch.setattr(driver, "_solved_run", solved_run)
        monkeypatch.setattr(driver, "_RING_CALL_ROWS", 0)
        general = solve_batch(problem, starts, params, targets=[tips, None])
    assert general_runs == ([count] if far else [])
    assert ring.engine == general.engine == "compiled"
    for name in ("values", "reached", "states", "iterations", "position_error",
                 "orientation_error_deg"):
        a, b = getattr(ring, name), getattr(general, name)
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), name
    assert ring.reached[:-1].all() and ring.reached[-1] != far


def test_a_kept_window_call_solves_the_next_window_as_a_fresh_one(skeleton):
    """A drag solves one window again and again through the engine's kept window call: the
    second window (other targets) comes out bit for bit as with the caches emptied first."""
    params = GoalParams(max_iterations=80)
    starts, tips = arm_starts_and_tips(skeleton, 5, count=7)
    problem = build_problem(skeleton, [PositionGoal("rhand", tips[0])])
    moved = tips + (0.5, -0.5, 0.25)

    def window(targets):
        return solve_batch_in_rings(problem, RINGS, lambda k, s: _chained_start(starts, k, s),
                                    params, targets=[targets])

    with compiled_engine(enable=True):
        driver.clear_solve_cache()
        window(tips)
        again = window(moved)
        driver.clear_solve_cache()
        fresh = window(moved)
    assert again.engine == "compiled"
    for name in ("values", "reached", "states", "iterations", "position_error"):
        a, b = getattr(again, name), getattr(fresh, name)
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), name
    assert not np.array_equal(again.values, window(tips).values)  # (the targets matter)


@pytest.mark.parametrize("reference", [PostureReference.START, PostureReference.REST])
@pytest.mark.parametrize("budget", [1, 3, 80])
def test_the_window_call_follows_the_general_run_with_a_posture(skeleton, reference, budget,
                                                                monkeypatch):
    """With a posture (its pull, settling and reference) and budgets that stop rows on the
    way (state moving), at their end, or at a stall: every ring on the compiled engine's
    window call equals the general run of its rows."""
    params = GoalParams(max_iterations=budget)
    starts, tips = arm_starts_and_tips(skeleton, 5, count=7)
    tips[6] += (200.0, 0.0, 0.0)  # (out of reach: a stall)
    problem = build_problem(skeleton, [PositionGoal("rhand", tips[0])],
                            posture=Posture(weight=0.2, reference=reference))

    def start_of(k, solved):
        return _chained_start(starts, k, solved)

    with compiled_engine(enable=True):
        driver.clear_solve_cache()
        rings = solve_batch_in_rings(problem, RINGS, start_of, params, targets=[tips])
        monkeypatch.setattr(driver, "_RING_CALL_ROWS", 0)
        solved = np.full_like(starts, np.nan)
        for k, ring in enumerate(RINGS):
            one = solve_batch(problem, start_of(k, solved), params, targets=[tips[ring]])
            solved[ring] = one.values
            for name in ("values", "reached", "states", "iterations", "position_error"):
                a, b = getattr(rings, name)[ring], getattr(one, name)
                assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), (k, name)
    assert (rings.states == "moving").any() == (budget < 80)
