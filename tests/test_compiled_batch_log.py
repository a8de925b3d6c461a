"""The compiled batch call's log of totals (`CompiledEngine.run`'s `BatchOutcome`): each
frame's total after each of its iterations, nan after it stopped, as the numpy run logs it."""

from __future__ import annotations

import numpy as np
import pytest
from ik_testing import DEFAULT_ASF, compiled_engine

from ikviewer.formats import load
from ikviewer.ik import GoalParams, PositionGoal, build_chain, build_problem, compiled
from ikviewer.ik.driver import _reference, _resolve_targets, _Run
from ikviewer.ik.engine import Engine
from ikviewer.kinematics.fk import forward_kinematics

pytest.importorskip("numba")


@pytest.fixture(scope="module", autouse=True)
def loaded():
    with compiled_engine():  # (conftest switches it off for the rest)
        yield


def _batch(count: int = 16, seed: int = 3):
    """A thorax-to-hand problem and `count` frames: some start at their target (no
    iteration), most near it, a few far (many iterations), one unreachable (a stall)."""
    skeleton = load(DEFAULT_ASF).skeleton
    chain = build_chain(skeleton, "thorax", "rhand")
    rng = np.random.default_rng(seed)
    starts = np.zeros((count, skeleton.n_dofs))
    starts[:, chain.dof_indices] = rng.uniform(-0.6, 0.6, (count, chain.dof_indices.size))
    targets = np.array([forward_kinematics(skeleton, s).end_world[chain.end] for s in starts])
    targets[2:] += rng.normal(0.0, 1.0, (count - 2, 3)) * np.linspace(0.2, 6.0, count - 2)[:, None]
    targets[-1] += np.array([0.0, 80.0, 0.0])  # (out of reach)
    problem = build_problem(skeleton, [PositionGoal("rhand", targets[0])],
                            moving_dofs=chain.dof_indices)
    return problem, starts, targets


def _fresh_run(problem, starts, targets, params) -> tuple[Engine, _Run]:
    """A new engine on the path switched on now, and its batch `_Run` of these starts and
    (F, 3) targets, not run yet (as `ik.solve_batch` makes it)."""
    engine = Engine(problem, params)
    x_sub = engine.model.sub_values(starts)
    resolved = _resolve_targets(engine, None, x_sub.shape[0], [targets], None)
    return engine, _Run(engine, x_sub, resolved, _reference(engine, x_sub))


def _run(problem, starts, targets, params, on: bool) -> _Run:
    """`_fresh_run` on the compiled engine (`on`) or numpy's, run to its end."""
    compiled.enable(on)
    try:
        run = _fresh_run(problem, starts, targets, params)[1]
        run.run(params.max_iterations)
    finally:
        compiled.enable(False)
    return run


def test_a_batch_calls_totals_are_each_frames_iterations_then_nan():
    """The outcome's totals: (most iterations done, L), finite for exactly the iterations each
    frame did (`done`, its iteration count), nan after, the last one its final total."""
    problem, starts, targets = _batch()
    params = GoalParams(use_limits=False, max_iterations=60)
    compiled.enable(True)
    try:
        engine, run = _fresh_run(problem, starts, targets, params)
        outcome = engine.compiled().run(run.live, params.max_iterations, fresh=True)
    finally:
        compiled.enable(False)
    done = outcome.done
    assert done.min() == 0 and 0 < done.max() <= params.max_iterations  # (a spread)
    assert len(set(done.tolist())) > 3
    assert outcome.totals.shape == (done.max(), starts.shape[0])
    finite = np.isfinite(outcome.totals)
    assert np.array_equal(finite.sum(axis=0), done)
    assert np.array_equal(finite, np.arange(done.max())[:, None] < done[None, :])
    assert np.array_equal(run.live.iterations, done)
    for f in np.nonzero(done)[0]:
        assert outcome.totals[done[f] - 1, f] == outcome.ev.total[f]
    assert np.array_equal(outcome.status == 0, done == params.max_iterations)


@pytest.mark.parametrize("max_iterations", [5, 60, 500])
def test_the_compiled_runs_history_of_totals_follows_numpys(max_iterations):
    """`_Run.errors` (the total of every frame after each iteration, nan once it stopped):
    the same entries, the same nans, the same values to rounding on both engines, when the
    budget stops some frames and when every frame stops on its own."""
    problem, starts, targets = _batch()
    params = GoalParams(use_limits=False, max_iterations=max_iterations)
    plain = _run(problem, starts, targets, params, on=False)
    fast = _run(problem, starts, targets, params, on=True)
    assert fast.engine_name == "compiled" and plain.engine_name == "numpy"
    assert np.array_equal(plain.iterations, fast.iterations)
    a, b = np.array(plain.errors), np.array(fast.errors)
    assert a.shape == b.shape == (max(plain.iterations.max(), 1) if plain.errors else 0,
                                  starts.shape[0])
    assert np.array_equal(np.isnan(a), np.isnan(b))
    assert np.allclose(a, b, rtol=1e-7, atol=1e-12, equal_nan=True)


def test_a_batch_pack_from_the_engines_template_equals_a_whole_pack():
    """From an engine's second batch call on, its pack is its template's with the call's
    arguments replaced: the same ints and floats as packing all 106 arguments afresh."""
    from ikviewer.ik.compiled import abi  # noqa: PLC0415

    problem, starts, targets = _batch()
    count = starts.shape[0]
    compiled.enable(True)
    try:
        engine, run = _fresh_run(problem, starts, targets, GoalParams(use_limits=False))
        kernel = engine.compiled()
        live = run.live
        fresh_copy = compiled._c  # (C-contiguous float64, as CompiledEngine.run makes them)
        calls = []
        for n_iterations in (7, 9, 11):
            frame = abi.Frame(
                x_sub=live.ev.x_sub.copy(), position_target=fresh_copy(live.position_target),
                rotation_target=fresh_copy(live.rotation_target),
                weights=fresh_copy(live.weights), lower=fresh_copy(live.lower),
                upper=fresh_copy(live.upper), reference=fresh_copy(live.reference),
                trust=live.trust.copy(), recent=live.recent.copy(),
                best_before=live.best_before.copy(), count=n_iterations,
                iterations=live.iterations.copy(), total=live.ev.total.copy(),
                reached=live.ev.reached.copy(), settled=live.settled.copy(),
                approach_pull=live.approach_pull.copy(), release=live.release.copy(),
                point_target=kernel._points(None, count))
            out = kernel._out(count, np.empty((n_iterations, count)))
            calls.append((kernel.pack(frame, out, n_iterations, True), frame, out,
                          n_iterations))
        assert kernel._batch_template is not None  # (the second and third calls)
        for pack, frame, out, n_iterations in calls:
            entry = abi.Entry(**{name: pack._arrays[name] for name in
                                 ("work", "distance", "angle", "full", "value_index",
                                  "goal_tips")}, kept=False, first=0)
            whole = abi.Pack({"frame": frame, "outputs": out, "fk": kernel.fk,
                              "goals": kernel.goals, "options": kernel.options,
                              "n_iterations": n_iterations, "fresh": True, "entry": entry,
                              "units": compiled._units})
            assert np.array_equal(pack.floats, whole.floats)
            assert np.array_equal(pack.ints[2:], whole.ints[2:])  # (0-1: the floats' own)
            assert pack["n_iterations"] == n_iterations and pack["count"] == n_iterations
    finally:
        compiled.enable(False)
