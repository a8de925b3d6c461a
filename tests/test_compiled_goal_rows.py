"""The compiled row goals' kernels (`ikviewer.ik.compiled.goal_rows`: pole, aim, centre of
mass) against the numpy terms (`PoleTerm`, `AimTerm`, `ComTerm`): the same residual rows,
measures, reached verdicts and Jacobian rows, on random poses (and the rest pose, where the
limbs are straight) of random, built-in and CMU skeletons; and the compiled Jacobian rows
against central finite differences of the compiled rows themselves. Then whole solves: the
compiled engine (which runs them since the kernels call these) and the numpy one agree on
random problems of every row kind (with pins and the anchor), on bench_goal_kinds' feasible
CMU 02 problems, and frame to frame on a warm `Stepper` following a turning pole."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import mocap_file
from ik_testing import compiled_engine, from_python
from test_goal_jacobians import _random_problem, _random_values, _skeleton

from ikviewer.formats import load
from ikviewer.ik import (
    GoalParams,
    PoleGoal,
    PositionGoal,
    RootMode,
    Stepper,
    build_problem,
    solve,
)
from ikviewer.ik.engine import Engine
from ikviewer.ik.goals.aim import AimTerm
from ikviewer.ik.goals.com import ComTerm
from ikviewer.ik.goals.pole import PoleTerm
from ikviewer.kinematics.fk import forward_kinematics

pytest.importorskip("numba")
kernels = pytest.importorskip("ikviewer.ik.compiled.kernels")
goal_rows = pytest.importorskip("ikviewer.ik.compiled.goal_rows")
from ikviewer.ik import compiled  # noqa: E402

KIND_SETS = [("l", RootMode.AUTO), ("m", RootMode.AUTO), ("c", RootMode.AUTO),
             ("c", RootMode.FREE), ("plm", RootMode.FREE), ("pl", RootMode.AUTO),
             ("nmc", RootMode.AUTO), ("xlc", RootMode.FIXED), ("lmc", RootMode.FREE)]
SOURCES = ["default", "random", "random_translations", "random_bvh_like", "02.asf"]


def _c(a, dtype=np.float64):
    return np.ascontiguousarray(a, dtype=dtype)


# (only kernels call these: they have no CPython wrapper of their own)
_fk = from_python(kernels._fk)
_pole_rows, _aim_rows, _com_rows = (from_python(goal_rows.pole_rows),
                                    from_python(goal_rows.aim_rows),
                                    from_python(goal_rows.com_rows))


class _Kernel:
    """One frame's kernel state (`kernels._fk`) and the row kernels for an engine's terms."""

    def __init__(self, engine: Engine) -> None:
        self.engine = engine
        self.fast = compiled.CompiledEngine(engine)
        nb = engine.model.n_bones
        self.world = np.empty((nb + 1, 4, 4))
        self.tips = np.empty((nb, 3))
        self.dof_axes = np.empty((engine.model.value_index.size, 3))

    def state(self, x: np.ndarray) -> np.ndarray:
        _fk(_c(x), self.fast.fk, self.world, self.tips, self.dof_axes)
        return _c(self.dof_axes[self.fast.goals.moving])

    def rows(self, term, axes, target, position_target):
        """(rows (k,), measure, reached, jacobian (k, n)) of `term` at the current state."""
        g = self.fast.goals
        n = axes.shape[0]
        if isinstance(term, PoleTerm):
            jac = np.zeros(n)
            row, measure, reached = _pole_rows(
                self.world, self.tips, axes, g.dof_bone, g.is_rotation, term.bone,
                term.parent, _c(term.mask_hip), _c(term.mask_limb), _c(target),
                _c(term.end_slots if term.end_slots.size else [-1], np.int64), g.pos_bones,
                _c(position_target),
                term.epsilon, term.angle_epsilon, jac)
            return np.array([row]), measure, reached, jac[None]
        rows = np.zeros(term.n_rows)
        jac = np.zeros((term.n_rows, n))
        if isinstance(term, AimTerm):
            measure, reached = _aim_rows(
                self.world, axes, g.dof_bone, g.is_rotation, term.bone, _c(term.axis),
                _c(term.mask), _c(target), term.angle_epsilon, rows, jac)
        else:
            assert isinstance(term, ComTerm)
            measure, reached = _com_rows(
                self.world, self.tips, axes, g.dof_bone, g.is_rotation, _c(term.masses),
                _c(term.carried), _c(term.select, np.int64), _c(target), term.epsilon, rows,
                jac)
        return rows, measure, reached, jac


def _cases(source: str, kinds: str, root: RootMode, seed: int):
    rng = np.random.default_rng(seed)
    skeleton = _skeleton(source)
    values = np.zeros(skeleton.n_dofs) if seed == 0 else _random_values(rng, skeleton)
    problem = _random_problem(rng, skeleton, kinds, root, values)
    engine = Engine(problem, GoalParams())
    assert engine.terms and engine.anchor is None
    x_sub = engine.model.sub_values(values[None])
    mp = engine.position_goals.size
    position_target = rng.normal(size=(1, mp, 3)) * 5.0
    for slot, g in enumerate(engine.position_goals):  # (some at the goals' own targets)
        target = getattr(problem.goals[int(g)], "target_world", None)
        if target is not None and rng.uniform() < 0.5:
            position_target[0, slot] = target
    point_target = np.stack([problem.goals[int(i)].target_world for i in engine.row_goals])
    return engine, x_sub, position_target, point_target[None]


def _straight(term, frames, target) -> bool:
    if not isinstance(term, PoleTerm):
        return False
    *_, straight, on_line = term._parts(frames, target)
    return bool(straight[0] or on_line[0])


@pytest.mark.parametrize("source", SOURCES)
@pytest.mark.parametrize(("kinds", "root"), KIND_SETS)
@pytest.mark.parametrize("seed", range(3))
def test_compiled_rows_equal_the_numpy_terms(source, kinds, root, seed):
    engine, x_sub, position_target, point_target = _cases(source, kinds, root, seed)
    model = engine.model
    frames = model.frames(x_sub)
    axes = model.axes(x_sub, frames)
    pivots = frames.start[:, engine.dof_bone]
    kernel = _Kernel(engine)
    kaxes = kernel.state(x_sub[0])
    assert np.abs(kaxes - axes[0]).max() < 1e-12
    for k, term in enumerate(engine.terms):
        want = term.residual(frames, point_target[:, k], position_target)
        want_j = term.jacobian(frames, axes, pivots, point_target[:, k])[0]
        rows, measure, reached, jac = kernel.rows(term, kaxes, point_target[0, k],
                                                  position_target[0])
        scale = 1.0 + np.abs(want.rows).max()
        assert np.abs(rows - want.rows[0]).max() <= 1e-12 * scale, type(term).__name__
        if not _straight(term, frames, point_target[:, k]):  # (a straight limb's angle
            # is the atan2 of rounding noise: reported, never used)
            assert abs(measure - want.measure[0]) <= 1e-12 * scale
        assert bool(reached) == bool(want.reached[0])
        assert np.abs(jac - want_j).max() <= 1e-10 * (1.0 + np.abs(want_j).max()), \
            type(term).__name__


@pytest.mark.parametrize("source", ["default", "random_translations", "02.asf"])
@pytest.mark.parametrize(("kinds", "root"), [("lmc", RootMode.FREE), ("pl", RootMode.AUTO)])
@pytest.mark.parametrize("seed", range(1, 4))
def test_compiled_jacobian_rows_are_minus_the_finite_differences(source, kinds, root, seed):
    """J = -d rows / d q, column by column, on the compiled rows alone."""
    engine, x_sub, position_target, point_target = _cases(source, kinds, root, seed)
    kernel = _Kernel(engine)
    moving = engine.model.moving
    h = 1e-6
    for k, term in enumerate(engine.terms):
        axes = kernel.state(x_sub[0])
        rows, _, _, jac = kernel.rows(term, axes, point_target[0, k], position_target[0])
        for j, v in enumerate(moving):
            shifted = []
            for sign in (1.0, -1.0):
                x = x_sub[0].copy()
                x[v] += sign * h
                kernel.state(x)
                shifted.append(kernel.rows(term, axes, point_target[0, k],
                                           position_target[0])[0])
            numeric = -(shifted[0] - shifted[1]) / (2.0 * h)
            if np.abs(shifted[0] - shifted[1]).max() > 1.0:  # (across a wrap of the angle)
                continue
            assert np.abs(jac[:, j] - numeric).max() <= 1e-5 * max(1.0, np.abs(numeric).max()), \
                (type(term).__name__, j)


@pytest.fixture
def compiled_on():
    """The compiled engine loaded (the suite runs with IKVIEWER_COMPILED=0), off after."""
    with compiled_engine():
        yield


def _solve_both(problem, start, params):
    out = []
    for on in (False, True):
        compiled.enable(on)
        try:
            out.append(solve(problem, start, params))
        finally:
            compiled.enable(False)
    return out


def _agree(plain, fast, epsilon: float) -> None:
    assert plain.engine == "numpy" and fast.engine == "compiled"
    assert fast.reached == plain.reached
    assert np.abs(fast.values - plain.values).max() <= 10.0 * epsilon
    for a, b in zip(plain.goals, fast.goals, strict=True):
        assert a.kind == b.kind and a.reached == b.reached
        for field in ("position_error", "orientation_error_deg"):
            x, y = getattr(a, field), getattr(b, field)
            assert (x is None) == (y is None)
            if x is not None and not (np.isnan(x) and np.isnan(y)):
                assert abs(x - y) <= 10.0 * epsilon


@pytest.mark.parametrize("source", ["default", "random", "random_translations", "02.asf"])
@pytest.mark.parametrize(("kinds", "root"), [("pl", RootMode.AUTO), ("m", RootMode.AUTO),
                                             ("c", RootMode.FREE), ("plm", RootMode.FREE),
                                             ("almc", RootMode.AUTO), ("nmc", RootMode.AUTO)])
@pytest.mark.parametrize("seed", range(1, 3))
def test_both_engines_solve_row_goals_alike(compiled_on, source, kinds, root, seed):
    """Random problems of every row kind (with position goals, pins and the anchor) from a
    random start: the same verdicts, values within 10 x epsilon, the same goal reports."""
    rng = np.random.default_rng(seed)
    skeleton = _skeleton(source)
    values = _random_values(rng, skeleton)
    problem = _random_problem(rng, skeleton, kinds, root, values)
    params = GoalParams(max_iterations=60)
    plain, fast = _solve_both(problem, values, params)
    _agree(plain, fast, params.epsilon)


@pytest.mark.parametrize("kind", ["pole", "aim", "com"])
def test_both_engines_agree_on_the_benchmarks_feasible_problems(compiled_on, kind):
    """bench_goal_kinds' feasible problems on CMU 02 (limits on, from rest): every one the
    same on both engines, and nearly all reached."""
    path = mocap_file("02.asf")
    bench = _bench()
    skeleton = load(path).skeleton
    cases = bench.problems(skeleton, kind, 12, 20)
    reached = 0
    for problem in cases:
        plain, fast = _solve_both(problem, np.zeros(skeleton.n_dofs), GoalParams())
        _agree(plain, fast, GoalParams().epsilon)
        reached += fast.reached
    assert reached >= len(cases) - 1


def test_a_warm_stepper_follows_a_turning_pole_alike(compiled_on):
    """The viewer's path (a warm `Stepper`, the compiled one on `CompiledFrame`): a foot goal
    and a pole point turned frame to frame, a few iterations a frame, give the same values
    and row reports on both engines."""
    skeleton = load(mocap_file("02.asf")).skeleton
    values0 = np.zeros(skeleton.n_dofs)
    values0[skeleton.dof_start[skeleton.index("rtibia")]] = math.radians(50.0)
    fk = forward_kinematics(skeleton, values0)
    b = skeleton.index("rtibia")
    hip = fk.start_world[skeleton.bones[b].parent]
    knee, ankle = fk.start_world[b], fk.end_world[b]
    line = (ankle - hip) / np.linalg.norm(ankle - hip)
    offset = (knee - hip) - np.dot(knee - hip, line) * line
    middle = hip + np.dot(knee - hip, line) * line
    side = np.cross(line, offset)
    problem = build_problem(skeleton, [PositionGoal("rtibia", ankle),
                                       PoleGoal("rtibia", middle + 2.0 * offset)],
                            use_limits=False)
    params = GoalParams(restart_on_stall=False, use_limits=False)
    runs = []
    for on in (False, True):
        compiled.enable(on)
        try:
            stepper = Stepper(problem, params)
            values, trace = values0.copy(), []
            for degrees in range(0, 60, 6):
                turn = math.radians(degrees)
                stepper.retarget(1, middle + 2.0 * (math.cos(turn) * offset
                                                    + math.sin(turn) * side))
                step = stepper.iterate(values, 5)
                values = step.values
                trace.append(values.copy())
            runs.append((np.array(trace), stepper.engine_label()))
        finally:
            compiled.enable(False)
    (plain, plain_label), (fast, fast_label) = runs
    assert fast_label.startswith("compiled") and plain_label.startswith("numpy")
    assert np.abs(fast - plain).max() <= 10.0 * params.epsilon


def _bench():
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_goal_kinds.py"
    spec = importlib.util.spec_from_file_location("bench_goal_kinds", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
