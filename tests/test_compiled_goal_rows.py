"""The compiled row goals' kernels (`ikviewer.ik.compiled.goal_rows`: pole, aim, centre of
mass) against the numpy terms (`PoleTerm`, `AimTerm`, `ComTerm`): the same residual rows,
measures, reached verdicts and Jacobian rows, on random poses (and the rest pose, where the
limbs are straight) of random, built-in and CMU skeletons; and the compiled Jacobian rows
against central finite differences of the compiled rows themselves."""

from __future__ import annotations

import numpy as np
import pytest
from test_goal_jacobians import _random_problem, _random_values, _skeleton

from ikviewer.ik import GoalParams, RootMode
from ikviewer.ik.engine import Engine
from ikviewer.ik.goals.aim import AimTerm
from ikviewer.ik.goals.com import ComTerm
from ikviewer.ik.goals.pole import PoleTerm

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
        kernels._fk(_c(x), self.fast.fk, self.world, self.tips, self.dof_axes)
        return _c(self.dof_axes[self.fast.goals.moving])

    def rows(self, term, axes, target, position_target):
        """(rows (k,), measure, reached, jacobian (k, n)) of `term` at the current state."""
        g = self.fast.goals
        n = axes.shape[0]
        if isinstance(term, PoleTerm):
            jac = np.zeros(n)
            row, measure, reached = goal_rows.pole_rows(
                self.world, self.tips, axes, g.dof_bone, g.is_rotation, term.bone,
                term.parent, _c(term.mask_hip), _c(term.mask_limb), _c(target),
                _c(term.end_bones, np.int64), _c(position_target[term.end_slots].reshape(-1, 3)),
                term.epsilon, term.angle_epsilon, jac)
            return np.array([row]), measure, reached, jac[None]
        rows = np.zeros(term.n_rows)
        jac = np.zeros((term.n_rows, n))
        if isinstance(term, AimTerm):
            measure, reached = goal_rows.aim_rows(
                self.world, axes, g.dof_bone, g.is_rotation, term.bone, _c(term.axis),
                _c(term.mask), _c(target), term.angle_epsilon, rows, jac)
        else:
            assert isinstance(term, ComTerm)
            measure, reached = goal_rows.com_rows(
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
