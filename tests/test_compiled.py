"""Tests for `ikviewer.ik.compiled`: the numba kernels against the numpy engine and against
independent FK.

* the kernels' pieces (FK, rotation log near 0 and pi, the DLS solve with its singular
  fallback) equal the numpy functions on random, built-in and CMU skeletons;
* without limits a solve follows the numpy engine's path (same iterations and states, values
  to 1e-9); with limits, where rounding can flip which DOF a step clamps first, the states
  agree and every reached goal is within epsilon by `forward_kinematics`, limits kept;
* several position and orientation goals, batches (a frame alone and in a batch give the same
  bits; per-frame targets) and warm `Stepper` calls (ten 1-iteration calls are one 10-iteration
  call, bit for bit) run compiled; other methods than dls stay on numpy exactly;
* the anchor (a pose pin whose root is re-derived each iteration) and the posture: the
  re-derived root equals numpy's and holds the anchor by FK; full-body problems and through
  chains follow numpy's path and check out by FK; batch frames stay independent;
* ``IKVIEWER_COMPILED=0`` keeps numpy, with a status line saying so.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from ik_testing import DEFAULT_ASF, compiled_engine, from_python, random_skeleton, random_values

from ikviewer.formats import load
from ikviewer.ik import (
    GoalParams,
    IKSolver,
    IKState,
    OrientationGoal,
    PinGoal,
    PinMode,
    PoseGoal,
    PositionGoal,
    Posture,
    Stepper,
    build_chain,
    build_problem,
    chain_problem,
    compiled,
    solve,
    solve_batch,
)
from ikviewer.ik.compiled import abi
from ikviewer.ik.engine import Engine
from ikviewer.ik.methods.dls import damped_solve
from ikviewer.kinematics.fk import forward_kinematics
from ikviewer.kinematics.rotations import (
    AXIS_INDEX,
    axis_rotation,
    right_jacobian_inverse,
    rotation_exp,
    rotation_log,
)

pytest.importorskip("numba")
kernels = pytest.importorskip("ikviewer.ik.compiled.kernels")
units = pytest.importorskip("ikviewer.ik.compiled.units")
# (kernels only other kernels call: no CPython wrapper of their own)
_log, _right_jacobian_inverse, _dls = (from_python(kernels._log),
                                       from_python(kernels._right_jacobian_inverse),
                                       from_python(kernels._dls))
DATA_DIR = Path(__file__).parent / "data"


@pytest.fixture(scope="module", autouse=True)
def loaded():
    with compiled_engine():  # (conftest switches it off for the rest)
        yield


def _both(fn):
    """fn() with the numpy engine, then with the compiled one (engines built inside fn)."""
    compiled.enable(False)
    plain = fn()
    compiled.enable(True)
    try:
        fast = fn()
    finally:
        compiled.enable(False)
    return plain, fast


def _default():
    return load(DEFAULT_ASF).skeleton


def _targets(skeleton, chain, rng, count, noise=0.0):
    limits = np.clip(skeleton.limits(), -np.pi, np.pi)
    out = []
    for _ in range(count):
        pose = np.zeros(skeleton.n_dofs)
        d = chain.dof_indices
        pose[d] = rng.uniform(limits[d, 0], limits[d, 1])
        out.append(forward_kinematics(skeleton, pose).end_world[chain.end]
                   + rng.normal(0.0, noise, 3))
    return out


@pytest.mark.parametrize("seed", range(4))
def test_kernel_fk_equals_numpy_fk_on_random_skeletons(seed):
    rng = np.random.default_rng(seed)
    skeleton = random_skeleton(rng, n_bones=10, translations=True)
    leaves = [b.name for b in skeleton.bones if not b.children]
    problem = build_problem(skeleton, [PositionGoal(leaves[0], np.zeros(3))], root="free")
    engine = Engine(problem, GoalParams())
    fast = compiled.CompiledEngine(engine)
    x_sub = engine.model.sub_values(np.stack([random_values(rng, skeleton) for _ in range(5)]))
    ours, theirs = fast.frames(x_sub), engine.model.frames(x_sub)
    for a, b in zip(ours, theirs, strict=True):
        assert np.abs(a - b).max() < 1e-12


@pytest.mark.parametrize("seed", range(6))
def test_kernel_dof_axes_equal_the_reduced_models_and_finite_differences(seed):
    """The kernels' Jacobian axes come out of FK (a column of the partial product); they
    equal `ReducedModel.axes` (its own tabulated formula) and, for a rotation, the axis of
    the finite-difference change of the bone's world rotation."""
    rng = np.random.default_rng(seed)
    skeleton = random_skeleton(rng, n_bones=9, translations=True)
    leaves = [b.name for b in skeleton.bones if not b.children]
    problem = build_problem(skeleton, [PositionGoal(leaf, np.zeros(3)) for leaf in leaves[:2]],
                            root="free")
    engine = Engine(problem, GoalParams())
    fast = compiled.CompiledEngine(engine)
    x_sub = engine.model.sub_values(np.stack([random_values(rng, skeleton) for _ in range(3)]))
    frames, axes = fast.frames_and_axes(x_sub)
    moving = engine.model.moving
    want = engine.model.axes(x_sub, engine.model.frames(x_sub))
    assert np.abs(axes[:, moving] - want).max() < 1e-12
    h = 1e-6
    for j in np.nonzero(engine.model.is_rotation)[0][:8]:
        bone = engine.model.dof_bone[j]
        plus, minus = x_sub[:1].copy(), x_sub[:1].copy()
        plus[0, moving[j]] += h
        minus[0, moving[j]] -= h
        turn = (engine.model.frames(plus).rotation[0, bone]
                @ engine.model.frames(minus).rotation[0, bone].T)
        assert np.abs(rotation_log(turn) / (2 * h) - axes[0, moving[j]]).max() < 1e-6


def _textbook_fk(skeleton, values):
    """(rotations, starts, tips) of every bone by the plain recursion G = G_p C R_order C^T,
    s = s_p + G_p (offset + t), tip = s + G tail (independent of FKPlan's tables)."""
    n = skeleton.n_bones
    rotation, start, tip = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    for bone in skeleton.bones:
        i, base = bone.index, int(skeleton.dof_start[bone.index])
        angle, shift = np.zeros(3), np.zeros(3)
        for k, dof in enumerate(bone.dofs):
            (angle if dof.is_rotation else shift)[dof.axis] = values[base + k]
        own = np.eye(3)
        for letter in bone.rotation_order.lower():
            own = own @ axis_rotation(AXIS_INDEX[letter], angle[AXIS_INDEX[letter]])
        g, s = (np.eye(3), np.zeros(3)) if bone.parent < 0 else (rotation[bone.parent],
                                                                  start[bone.parent])
        rotation[i] = g @ bone.axis_rotation @ own @ bone.axis_rotation.T
        start[i] = s + g @ (bone.offset + shift)
        tip[i] = start[i] + rotation[i] @ bone.tail
    return rotation, start, tip


def _whole_skeleton_frames(skeleton, values):
    """(compiled frames, numpy ReducedModel frames, the textbook FK's) of every bone."""
    leaves = [b.name for b in skeleton.bones if not b.children]
    problem = build_problem(skeleton, [PositionGoal(name, np.zeros(3)) for name in leaves],
                            root="free")
    engine = Engine(problem, GoalParams())
    assert engine.model.n_bones == skeleton.n_bones
    fast = compiled.CompiledEngine(engine)
    x_sub = engine.model.sub_values(values)
    plain = [_textbook_fk(skeleton, v) for v in values]
    rotation = np.stack([np.concatenate([r, np.eye(3)[None]]) for r, _, _ in plain])
    textbook = (rotation, np.stack([s for _, s, _ in plain]), np.stack([t for _, _, t in plain]))
    return fast, fast.frames(x_sub), engine.model.frames(x_sub), textbook


def _assert_close(ours, *references):
    for reference in references:
        for a, b in zip(ours, reference, strict=True):
            assert np.abs(a - b).max() <= 1e-12 * (1.0 + np.abs(b).max())


def test_read_only_inputs_evaluate_as_writeable_ones():
    """The kernels are compiled for writeable C arrays only (their units are called through
    addresses, each for one signature): read-only values and targets are copied on the way
    in, and give what writeable ones give."""
    rng = np.random.default_rng(5)
    skeleton = random_skeleton(rng, n_bones=7, translations=True)
    leaves = [b.name for b in skeleton.bones if not b.children]
    goals = [PositionGoal(leaves[0], np.array([1.0, 2.0, 0.5]))]
    engine = Engine(build_problem(skeleton, goals, root="free"), GoalParams())
    fast = compiled.CompiledEngine(engine)
    x_sub = engine.model.sub_values(np.stack([random_values(rng, skeleton) for _ in range(2)]))
    position, rotation = np.tile(goals[0].target_world, (2, 1, 1)), np.zeros((2, 0, 3, 3))
    weights = np.ones((2, 1))
    want = fast.evaluate(x_sub.copy(), position, rotation, weights)
    frozen = [a.copy() for a in (x_sub, position, rotation, weights)]
    for array in frozen:
        array.flags.writeable = False
    got = fast.evaluate(*frozen)
    assert np.array_equal(got.total, want.total)
    assert np.array_equal(got.position_error, want.position_error)
    assert np.array_equal(fast.frames(frozen[0]).tip, fast.frames(x_sub).tip)


def test_a_unit_called_with_other_argument_types_does_not_compile():
    """A call through a unit's address is checked when its caller compiles: arguments of
    another type (here a float32 array) are refused with the unit's name and the argument,
    instead of being read in the wrong layout."""
    from numba import njit
    from numba.core.errors import TypingError

    @njit
    def caller(units, x, fk, world, tips, axes):
        kernels._call_fk(units, x, fk, world, tips, axes)

    fast = compiled.CompiledEngine(Engine(build_problem(_default(), [
        PositionGoal("rhand", np.zeros(3))]), GoalParams()))
    nb, n_values = fast.n_bones, fast.n_values
    with pytest.raises(TypingError, match="unit kinematics: called with 5 arguments not of "
                                          "its signature[^0]*0: array\\(float32"):
        caller(units.addresses(), np.zeros(n_values, np.float32), fast.fk,
               np.zeros((nb + 1, 4, 4)), np.zeros((nb, 3)), np.zeros((n_values, 3)))


def test_kernel_fk_of_every_bone_equals_numpy_and_the_textbook_recursion():
    """Random trees (ASF- and BVH-like offsets): bones with 0-3 rotation DOFs in every order,
    translation DOFs below the root, axis frames: compiled FK = numpy = plain recursion."""
    seen_counts, translated = set(), 0
    for seed in range(6):
        rng = np.random.default_rng(100 + seed)
        skeleton = random_skeleton(rng, n_bones=14, translations=True, asf_like=seed % 2 == 0)
        values = np.stack([random_values(rng, skeleton) for _ in range(3)])
        _, ours, numpy_frames, textbook = _whole_skeleton_frames(skeleton, values)
        _assert_close(ours, numpy_frames, textbook)
        for bone in skeleton.bones:
            seen_counts.add(sum(d.is_rotation for d in bone.dofs))
            translated += bone.index > 0 and any(not d.is_rotation for d in bone.dofs)
    assert seen_counts == {0, 1, 2, 3} and translated > 0  # (the cases the kernel branches on)


@pytest.mark.parametrize("name", ["blender_style.bvh", "root_offset.bvh", "131_01.bvh",
                                  "test_mocapbank.bvh", "02.asf"])
def test_kernel_fk_of_every_bone_equals_numpy_on_real_skeletons(name, mocap):
    """BVH skeletons (identity axis frames: the kernel skips C) and CMU 02, every bone."""
    path = DATA_DIR / name if (DATA_DIR / name).is_file() else mocap.file(name)
    skeleton = load(path).skeleton
    rng = np.random.default_rng(5)
    values = np.stack([random_values(rng, skeleton) for _ in range(3)])
    fast, ours, numpy_frames, textbook = _whole_skeleton_frames(skeleton, values)
    _assert_close(ours, numpy_frames, textbook)
    plain = fast.fk.plain
    assert plain.all() if name.endswith(".bvh") else not plain.all()


def test_kernel_evaluate_equals_numpy_on_cmu(mocap):
    skeleton = load(mocap.file("02.asf")).skeleton
    rng = np.random.default_rng(3)
    goals = [PositionGoal("rhand", np.array([5.0, 15.0, 3.0])),
             OrientationGoal("lhand", rotation_exp(rng.normal(size=3))),
             PositionGoal("lfoot", np.array([1.0, 0.0, 0.0]), weight=0.5)]
    problem = build_problem(skeleton, goals, root="free")
    engine = Engine(problem, GoalParams())
    fast = compiled.CompiledEngine(engine)
    x_sub = engine.model.sub_values(np.stack([random_values(rng, skeleton) for _ in range(4)]))
    position = np.stack([np.stack([g.target_world for g in goals if g.has_position])] * 4)
    rotation = np.stack([goals[1].rotation_world[None]] * 4)
    weights = np.tile([1.0, 2.0, 0.5], (4, 1))
    a = fast.evaluate(x_sub, position, rotation, weights)
    b = engine.evaluate(x_sub, position, rotation, weights)
    assert np.abs(a.position_error - b.position_error).max() < 1e-11
    assert np.abs(a.rotation_error - b.rotation_error).max() < 1e-11
    assert np.abs(a.total - b.total).max() < 1e-11
    assert np.array_equal(a.reached, b.reached)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 0.3, 2.0, math.pi - 1e-3, math.pi - 1e-7, math.pi])
def test_kernel_log_equals_rotation_log(angle):
    rng = np.random.default_rng(int(angle * 1000))
    for _ in range(5):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        rotation = rotation_exp(axis * angle)
        out = np.empty(3)
        _log(np.ascontiguousarray(rotation), out)
        assert np.abs(out - rotation_log(rotation)).max() < 1e-9
        assert abs(np.linalg.norm(out) - angle) < 1e-6


@pytest.mark.parametrize("angle", [0.0, 1e-6, 1e-3, 0.5, 2.0, math.pi - 1e-3])
def test_kernel_right_jacobian_inverse_equals_numpy(angle):
    rng = np.random.default_rng(int(angle * 1000))
    axis = rng.normal(size=3)
    v = axis / np.linalg.norm(axis) * angle
    out = np.empty((3, 3))
    _right_jacobian_inverse(v, out)
    assert np.abs(out - right_jacobian_inverse(v)).max() < 1e-12


@pytest.mark.parametrize("k", [3, 6])
@pytest.mark.parametrize("damping", [0.0, 0.2])
def test_kernel_dls_equals_damped_solve_also_when_singular(k, damping):
    rng = np.random.default_rng(k)
    n = 7
    jacobian = rng.normal(size=(k, n))
    jacobian[1] = jacobian[0]  # rank deficient: without damping the pinv fallback answers
    error = rng.normal(size=k)
    error[1] = error[0]
    delta = np.empty(n)
    _dls(jacobian, error, np.ones(n), np.ones(n), damping, False, 1.0, delta,
                 kernels.workspace(k, n), units.addresses())
    expected = damped_solve(jacobian[None], error[None], damping)[0]
    assert np.abs(delta - expected).max() < 1e-8 * max(1.0, np.abs(expected).max())
    assert np.isfinite(delta).all()


def _chain_runs(chain_names, use_limits, count=40, seed=7):
    skeleton = _default()
    rng = np.random.default_rng(seed)
    chain = build_chain(skeleton, *chain_names)
    targets = _targets(skeleton, chain, rng, count, noise=0.3)
    params = GoalParams(use_limits=use_limits)
    rest = np.zeros(skeleton.n_dofs)

    def run():
        return [solve(chain_problem(chain, t, use_limits=use_limits), rest, params)
                for t in targets]

    return skeleton, chain, targets, *_both(run)


@pytest.mark.parametrize("names", [("thorax", "rhand"), ("root", "lhand"), ("rclavicle", "rhand")])
def test_without_limits_the_compiled_path_follows_numpy(names):
    _, _, _, plain, fast = _chain_runs(names, use_limits=False)
    for a, b in zip(plain, fast, strict=True):
        assert a.state == b.state
        assert a.iterations == b.iterations
        assert np.abs(a.values - b.values).max() < 1e-9


@pytest.mark.parametrize("names", [("thorax", "rhand"), ("lowerback", "lhand")])
def test_with_limits_states_agree_and_results_check_out_by_fk(names):
    skeleton, chain, targets, plain, fast = _chain_runs(names, use_limits=True)
    limits = skeleton.limits()
    other = np.setdiff1d(np.arange(skeleton.n_dofs), chain.dof_indices)
    same_path = 0
    for a, b, target in zip(plain, fast, targets, strict=True):
        assert a.state == b.state
        tip = forward_kinematics(skeleton, b.values).end_world[chain.end]
        distance = float(np.linalg.norm(tip - target))
        if b.reached:
            assert distance <= 1e-3
        assert np.all(b.values >= limits[:, 0] - 1e-12) and np.all(b.values <= limits[:, 1] + 1e-12)
        assert np.all(b.values[other] == 0.0)
        same_path += np.abs(a.values - b.values).max() < 1e-9
    assert same_path >= 0.95 * len(targets)  # (a rounding flip of a clamp is rare: 300 of 300)


def _two_hands(skeleton):
    rng = np.random.default_rng(11)
    rotation = rotation_exp(np.array([0.2, -0.4, 0.3]))
    return [PositionGoal("rhand", np.array([-6.0, 16.0, 5.0])),
            PositionGoal("lhand", np.array([6.0, 17.0, 4.0]), weight=2.0),
            OrientationGoal("lhand", rotation)], rng


def test_several_goals_run_compiled_and_reach():
    skeleton = _default()
    goals, _ = _two_hands(skeleton)
    problem = build_problem(skeleton, goals)
    rest = np.zeros(skeleton.n_dofs)
    compiled.enable(True)
    try:
        assert Engine(problem, GoalParams()).compiled() is not None
    finally:
        compiled.enable(False)
    plain, fast = _both(lambda: solve(problem, rest, GoalParams()))
    assert plain.reached and fast.reached
    fk = forward_kinematics(skeleton, fast.values)
    index = {b.name: b.index for b in skeleton.bones}
    assert np.linalg.norm(fk.end_world[index["rhand"]] - goals[0].target_world) <= 1e-3
    assert np.linalg.norm(fk.end_world[index["lhand"]] - goals[1].target_world) <= 1e-3
    turn = rotation_log(goals[2].rotation_world @ fk.rotation_bone_to_world[index["lhand"]].T)
    assert math.degrees(np.linalg.norm(turn)) <= 0.1
    assert abs(plain.iterations - fast.iterations) <= 2


def test_batch_frames_alone_equal_frames_in_the_batch_and_numpy_agrees():
    skeleton = _default()
    chain = build_chain(skeleton, "thorax", "rhand")
    rng = np.random.default_rng(5)
    targets = np.array(_targets(skeleton, chain, rng, 24, noise=0.5))
    starts = np.zeros((24, skeleton.n_dofs))
    starts[:, chain.dof_indices] = rng.uniform(-0.2, 0.2, (24, chain.dof_indices.size))
    problem = build_problem(skeleton, [PositionGoal("rhand", targets[0])],
                            moving_dofs=chain.dof_indices)
    params = GoalParams(use_limits=False)

    def run():
        return solve_batch(problem, starts, params, targets=[targets])

    plain, fast = _both(run)
    assert np.array_equal(plain.reached, fast.reached)
    assert np.array_equal(plain.iterations, fast.iterations)
    assert np.abs(plain.values - fast.values).max() < 1e-9
    compiled.enable(True)
    try:
        for f in (0, 7, 23):
            alone = solve_batch(problem, starts[f:f + 1], params, targets=[targets[f:f + 1]])
            assert np.array_equal(alone.values[0], fast.values[f])
    finally:
        compiled.enable(False)


def test_warm_stepper_calls_continue_exactly():
    skeleton = _default()
    chain = build_chain(skeleton, "thorax", "rhand")
    target = np.array([-9.0, 14.0, 8.0])
    problem = chain_problem(chain, target)
    rest = np.zeros(skeleton.n_dofs)
    whole, values, errors, step = _one_call_and_single_steps(problem, rest, 10)
    assert np.array_equal(values, whole.values)
    assert np.array_equal(np.array(errors), whole.errors[:len(errors)])
    assert step.state == whole.state


def _one_call_and_single_steps(problem, rest, count):
    """Compiled: one `count`-iteration Stepper call, and `count` 1-iteration calls each from
    the last one's values: (the one call's result, the last values, all the errors, the last
    step's result)."""
    compiled.enable(True)
    try:
        whole = Stepper(problem).iterate(rest, count)
        stepper = Stepper(problem)
        values, errors = rest, []
        for _ in range(count):
            step = stepper.iterate(values, 1)
            values = step.values
            errors.extend(step.errors)
    finally:
        compiled.enable(False)
    return whole, values, errors, step


def test_other_methods_stay_on_numpy_bit_for_bit():
    skeleton = _default()
    rest = np.zeros(skeleton.n_dofs)
    target = np.array([-6.0, 16.0, 5.0])
    cases = [(build_problem(skeleton, [PositionGoal("rhand", target)]), GoalParams(method=m))
             for m in ("ccd", "pinv", "sdls", "transpose")]
    compiled.enable(True)
    try:
        for problem, params in cases:
            assert Engine(problem, params).compiled() is None
            assert compiled.supports(Engine(problem, params)) is not None
    finally:
        compiled.enable(False)
    for problem, params in cases:
        plain, fast = _both(lambda p=problem, q=params: solve(p, rest, q))
        assert np.array_equal(plain.values, fast.values)


_FEET = ("lfoot", "rfoot")
_ARMS_AND_SPINE = ("lowerback", "upperback", "thorax", "lclavicle", "lhumerus", "lradius",
                   "lwrist", "lhand", "rclavicle", "rhumerus", "rradius", "rwrist", "rhand")


def _body_cases(skeleton, count, seed):
    """Feasible full-body problems (as bench_goals): the right hand's tip at a point, the left
    hand's tip and rotation, both feet pinned (pose), from rest; the targets are the FK of a
    random spine-and-arm pose within the limits."""
    rng = np.random.default_rng(seed)
    indices = np.concatenate([np.arange(*skeleton.dof_slice(skeleton.index(b)).indices(
        skeleton.n_dofs)) for b in _ARMS_AND_SPINE])
    limits = np.clip(skeleton.limits()[indices], -np.pi, np.pi)
    right, left = skeleton.index("rhand"), skeleton.index("lhand")
    cases = []
    for _ in range(count):
        pose = np.zeros(skeleton.n_dofs)
        pose[indices] = rng.uniform(limits[:, 0], limits[:, 1])
        fk = forward_kinematics(skeleton, pose)
        cases.append([PositionGoal("rhand", fk.end_world[right].copy()),
                      PoseGoal("lhand", fk.end_world[left].copy(),
                               fk.rotation_bone_to_world[left].copy()),
                      *(PinGoal(foot, PinMode.POSE) for foot in _FEET)])
    return cases


def _check_body(skeleton, goals, values, moving):
    """Every goal reached and both feet held by `forward_kinematics`, limits kept, and the
    DOFs outside the moving set untouched."""
    fk = forward_kinematics(skeleton, values)
    rest = forward_kinematics(skeleton, np.zeros(skeleton.n_dofs))

    def angle(a, b):
        return math.degrees(np.linalg.norm(rotation_log(a @ b.T)))

    right, left = skeleton.index("rhand"), skeleton.index("lhand")
    assert np.linalg.norm(fk.end_world[right] - goals[0].target_world) <= 1e-3
    assert np.linalg.norm(fk.end_world[left] - goals[1].target_world) <= 1e-3
    assert angle(fk.rotation_bone_to_world[left], goals[1].rotation_world) <= 0.1
    for foot in _FEET:
        i = skeleton.index(foot)
        assert np.linalg.norm(fk.end_world[i] - rest.end_world[i]) <= 1e-3
        assert angle(fk.rotation_bone_to_world[i], rest.rotation_bone_to_world[i]) <= 0.1
    limits = skeleton.limits()
    assert np.all(values >= limits[:, 0] - 1e-12) and np.all(values <= limits[:, 1] + 1e-12)
    assert np.all(np.delete(values, moving) == 0.0)


@pytest.mark.parametrize("posture", [None, Posture(0.1)])
def test_anchored_pins_and_posture_run_compiled_and_follow_numpy(posture):
    skeleton = _default()
    rest = np.zeros(skeleton.n_dofs)
    problems = [build_problem(skeleton, goals, posture=posture)
                for goals in _body_cases(skeleton, 12, 3)]
    compiled.enable(True)
    try:
        engine = Engine(problems[0], GoalParams())
        assert engine.anchor is not None and engine.compiled() is not None
    finally:
        compiled.enable(False)
    plain, fast = _both(lambda: [solve(p, rest, GoalParams()) for p in problems])
    same_path = 0
    for problem, a, b in zip(problems, plain, fast, strict=True):
        assert b.reached
        _check_body(skeleton, problem.goals, b.values, problem.moving_dofs)
        same = a.state == b.state and a.iterations == b.iterations
        same_path += same and np.abs(a.values - b.values).max() < 1e-6
    assert same_path >= 0.9 * len(problems)  # (20 of 20 on CMU 02 when measured)


def test_a_through_chain_runs_compiled_and_follows_numpy():
    skeleton = _default()
    chain = build_chain(skeleton, "lfoot", "rhand")
    rng = np.random.default_rng(2)
    targets = _targets(skeleton, chain, rng, 12, noise=0.3)
    rest = np.zeros(skeleton.n_dofs)
    params = GoalParams(use_limits=False)
    problems = [chain_problem(chain, t, use_limits=False) for t in targets]
    compiled.enable(True)
    try:
        assert Engine(problems[0], params).compiled() is not None
    finally:
        compiled.enable(False)
    plain, fast = _both(lambda: [solve(p, rest, params) for p in problems])
    foot = skeleton.index("lfoot")
    start = forward_kinematics(skeleton, rest)
    for a, b, target in zip(plain, fast, targets, strict=True):
        assert a.state == b.state and a.iterations == b.iterations
        assert np.abs(a.values - b.values).max() < 1e-9
        fk = forward_kinematics(skeleton, b.values)
        assert np.abs(fk.rotation_bone_to_world[foot] - start.rotation_bone_to_world[foot]
                      ).max() < 1e-9  # the planted start bone, held exactly
        assert np.linalg.norm(fk.end_world[foot] - start.end_world[foot]) < 1e-9
        if b.reached:
            assert np.linalg.norm(fk.end_world[chain.end] - target) <= 1e-3


def test_kernel_root_re_derivation_equals_numpy_and_holds_the_anchor():
    skeleton = _default()
    goals = _body_cases(skeleton, 1, 4)[0]
    problem = build_problem(skeleton, goals)
    engine = Engine(problem, GoalParams())
    fast = compiled.CompiledEngine(engine)
    rng = np.random.default_rng(8)
    count = 6
    x_sub = engine.model.sub_values(np.stack([random_values(rng, skeleton, 0.5)
                                              for _ in range(count)]))
    start = engine.model.frames(np.zeros((1, x_sub.shape[1])))
    position = np.repeat(start.tip[:, engine.position_bones], count, axis=0)
    rotation = np.repeat(start.rotation[:, engine.rotation_bones], count, axis=0)
    weights = np.ones((count, len(goals)))
    a_values, b_values = x_sub.copy(), x_sub.copy()
    a = engine.evaluate(a_values, position, rotation, weights)  # (numpy: not bound)
    b = fast.evaluate(b_values, position, rotation, weights, derive=True)
    assert np.abs(a_values - b_values).max() < 1e-12
    assert not np.allclose(b_values, x_sub)  # (the root did move)
    for got, want in zip(b.frames, a.frames, strict=True):
        assert np.abs(got - want).max() < 1e-10
    assert np.abs(a.total - b.total).max() < 1e-10
    full = np.zeros((count, skeleton.n_dofs))
    full[:, engine.model.value_index] = b_values
    anchor = skeleton.index(goals[engine.anchor].bone)
    for f in range(count):  # by FK of the full values: the anchor's frame where it started
        fk = forward_kinematics(skeleton, full[f])
        assert np.abs(fk.rotation_bone_to_world[anchor]
                      - start.rotation[0, engine._anchor_bone]).max() < 1e-10
        assert np.linalg.norm(fk.end_world[anchor] - start.tip[0, engine._anchor_bone]) < 1e-10


def test_posture_batches_frames_alone_equal_frames_in_the_batch():
    skeleton = _default()
    cases = _body_cases(skeleton, 6, 9)
    problem = build_problem(skeleton, cases[0], posture=Posture(0.1))
    starts = np.zeros((6, skeleton.n_dofs))
    targets = [np.stack([c[0].target_world for c in cases]),
               (np.stack([c[1].target_world for c in cases]),
                np.stack([c[1].rotation_world for c in cases])), None, None]
    plain, fast = _both(lambda: solve_batch(problem, starts, GoalParams(), targets=targets))
    assert fast.reached.all() and plain.reached.all()
    assert np.array_equal(plain.iterations, fast.iterations)
    assert np.abs(plain.values - fast.values).max() < 1e-6
    compiled.enable(True)
    try:
        for f in (0, 3, 5):
            alone = solve_batch(problem, starts[f:f + 1], GoalParams(),
                                targets=[targets[0][f:f + 1],
                                         (targets[1][0][f:f + 1], targets[1][1][f:f + 1]),
                                         None, None])
            assert np.array_equal(alone.values[0], fast.values[f])
    finally:
        compiled.enable(False)


def test_warm_stepper_calls_with_an_anchor_and_posture_continue():
    skeleton = _default()
    problem = build_problem(skeleton, _body_cases(skeleton, 1, 6)[0], posture=Posture(0.1))
    rest = np.zeros(skeleton.n_dofs)
    whole, values, errors, step = _one_call_and_single_steps(problem, rest, 12)
    # (each call starts from frames of the re-derived root, equal to rounding: not bits)
    assert np.abs(values - whole.values).max() < 1e-9
    assert np.allclose(errors, whole.errors[:len(errors)], rtol=1e-9, atol=1e-12)
    assert step.state == whole.state


def test_switched_off_by_the_environment():
    code = ("from ikviewer.ik import compiled; print(compiled.enable(), compiled.status())")
    env = {**os.environ, "IKVIEWER_COMPILED": "0"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True).stdout
    assert out.startswith("False numpy (switched off by IKVIEWER_COMPILED=0)")


def test_a_dragged_goal_with_pins_and_posture_follows_numpy_frame_by_frame():
    """The viewer's goals mode: a few iterations per frame while a hand's target moves."""
    skeleton = _default()
    goals = _body_cases(skeleton, 1, 12)[0]
    problem = build_problem(skeleton, goals, posture=Posture(0.1))
    start = np.asarray(goals[0].target_world)
    path = [start + np.array([0.4, -0.3, 0.2]) * k for k in range(8)]

    def drag():
        stepper, values, seen = Stepper(problem), np.zeros(skeleton.n_dofs), []
        for point in path:
            stepper.retarget(0, target_world=point)
            step = stepper.iterate(values, 4)
            values = step.values
            seen.append((step.state, step.iterations, values))
        for _ in range(20):  # then let it settle
            step = stepper.iterate(values, 4)
            values = step.values
        seen.append((step.state, step.iterations, values))
        return seen

    plain, fast = _both(drag)
    for (state_a, its_a, a), (state_b, its_b, b) in zip(plain, fast, strict=True):
        assert state_a == state_b and its_a == its_b
        assert np.abs(a - b).max() < 1e-8
    _check_body(skeleton, [PositionGoal("rhand", path[-1]), *goals[1:]], fast[-1][2],
                problem.moving_dofs)


def test_enable_in_background_loads_the_kernels_a_child_process_cached():
    """The viewer's road: a child Python compiles the kernels into numba's cache (or finds
    them there), then this process loads them; the thread ends with the compiled path on."""
    code = ("from ikviewer.ik import compiled; thread = compiled.enable_in_background(); "
            "thread.join(600); print(compiled.is_enabled(), compiled.status())")
    env = {**os.environ, "IKVIEWER_COMPILED": "1"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True, timeout=900).stdout
    assert out.startswith("True compiled (numba; loaded in"), out


def _drive(problem, skeleton, script):
    """Run `script`'s Stepper calls on one Stepper; the (state, iterations, values, errors)
    of every iterate call. Steps: ("iterate", n) from the last values, ("cold", values, n),
    ("move", point) a retarget of goal 0, ("reset",)."""
    stepper = Stepper(problem, GoalParams(max_iterations=200))
    values, seen = np.zeros(skeleton.n_dofs), []
    for step in script:
        if step[0] == "move":
            stepper.retarget(0, target_world=step[1])
            continue
        if step[0] == "reset":
            stepper.reset()
            continue
        if step[0] == "cold":
            values = step[1].copy()
        result = stepper.iterate(values, step[-1])
        values = result.values
        seen.append((result.state, result.iterations, values, result.errors,
                     [g.position_error for g in result.goals], stepper.tip_world(0)))
    return seen


def _same_calls(plain, fast):
    assert len(plain) == len(fast)
    for k, (a, b) in enumerate(zip(plain, fast, strict=True)):
        assert a[0] == b[0] and a[1] == b[1], f"call {k}: {a[:2]} vs {b[:2]}"
        assert np.abs(a[2] - b[2]).max() < 1e-9, f"call {k}"
        assert a[3].shape == b[3].shape and np.allclose(a[3], b[3], rtol=1e-9, atol=1e-12)
        assert np.allclose(a[4], b[4], rtol=1e-9, atol=1e-12), f"call {k}"
        assert np.abs(a[5] - b[5]).max() < 1e-9, f"call {k}"


def test_a_stepper_keeps_its_frame_between_calls_as_numpy_keeps_its_run():
    """The compiled Stepper keeps one frame's state in the kernel's arrays across calls and
    runs (reused, not rebuilt): every kind of call the viewer and the chain API make gives
    numpy's answer, call by call: warm steps, a retarget within epsilon (re-scored, history
    kept) and beyond it (history restarted), iterate(0), a retarget after convergence (a
    fresh run on the same arrays), a cold call from another pose, reset, a stall."""
    skeleton = _default()
    chain = build_chain(skeleton, "thorax", "rhand")
    target = np.array([-9.0, 14.0, 8.0])
    # (no limits: with them, starts 1e-14 apart can take different steps towards the
    # unreachable target once a DOF's update on its limit is ~0, numpy or compiled alike)
    problem = chain_problem(chain, target, use_limits=False)
    other = np.zeros(skeleton.n_dofs)
    other[chain.dof_indices] = np.random.default_rng(5).uniform(-0.3, 0.3, chain.n_dofs)
    script = [("iterate", 2), ("iterate", 1), ("move", target + 2e-4), ("iterate", 2),
              ("move", target + [0.5, -0.4, 0.3]), ("iterate", 0), ("iterate", 3),
              ("iterate", 40), ("iterate", 4), ("move", target + [1.0, 0.0, -0.5]),
              ("iterate", 40), ("cold", other, 3), ("iterate", 40), ("reset",),
              ("iterate", 5), ("move", np.array([-40.0, 40.0, 30.0])), ("iterate", 200),
              ("iterate", 5), ("move", target), ("iterate", 200), ("cold", other, 0),
              ("iterate", 200)]
    plain, fast = _both(lambda: _drive(problem, skeleton, script))
    _same_calls(plain, fast)
    states = [call[0] for call in fast]
    assert IKState.UNREACHABLE in states and IKState.CONVERGED in states  # (both were met)
    assert fast[-1][0] is IKState.CONVERGED
    fk = forward_kinematics(skeleton, fast[-1][2])
    assert np.linalg.norm(fk.end_world[chain.end] - target) <= 1e-3


def test_cold_calls_with_pins_hold_each_start_on_the_reused_frame():
    """With pins, each cold call re-resolves the pins' targets from its own start (written
    into the arrays the compiled frame reads): a through chain from two poses in turn."""
    skeleton = _default()
    chain = build_chain(skeleton, "lfoot", "rhand")
    target = np.array([-6.0, 12.0, 9.0])
    problem = chain_problem(chain, target, use_limits=False)
    poses = []
    for seed in (1, 2, 3):
        pose = np.zeros(skeleton.n_dofs)
        pose[chain.dof_indices] = np.random.default_rng(seed).uniform(-0.2, 0.2, chain.n_dofs)
        poses.append(pose)
    script = [step for pose in poses for step in (("cold", pose, 4), ("iterate", 60))]
    plain, fast = _both(lambda: _drive(problem, skeleton, script))
    _same_calls(plain, fast)
    foot = skeleton.index("lfoot")
    for k, pose in enumerate(poses):  # each run holds the foot where its own start put it
        start, end = forward_kinematics(skeleton, pose), forward_kinematics(skeleton,
                                                                           fast[2 * k + 1][2])
        assert np.linalg.norm(end.end_world[foot] - start.end_world[foot]) < 1e-9


def test_the_limits_release_runs_compiled_and_follows_numpy():
    """The stall on the limits that the release lets go on (see test_goals_solve): the
    compiled frame takes numpy's path through it, call by call, warm (10 per call) and in
    a batch with random targets (frames that do and do not need it; without restarts)."""
    skeleton = _default()
    chain = build_chain(skeleton, "rfemur", "rtoes")
    target = np.array([-4.003162936307443, -11.590902992054332, -8.385627387806561])
    problem = chain_problem(chain, target)
    script = [("iterate", 10)] * 4
    plain, fast = _both(lambda: _drive(problem, skeleton, script))
    _same_calls(plain, fast)
    assert fast[-1][0] is IKState.CONVERGED
    rng = np.random.default_rng(3)
    others = _targets(skeleton, chain, rng, 5)
    targets = np.stack([target, *others])
    starts = np.zeros((6, skeleton.n_dofs))
    a, b = _both(lambda: solve_batch(problem, starts, GoalParams(restart_on_stall=False),
                                     targets=[targets]))
    assert a.reached[0] and b.reached[0]  # (the released one)
    assert np.array_equal(a.states, b.states) and np.array_equal(a.iterations, b.iterations)
    assert np.abs(a.values - b.values).max() < 1e-9


def test_a_long_solve_returns_its_whole_log_but_the_frame_keeps_a_short_one():
    """A solve allowed a million iterations hands the kernel a log that long for the call
    (8 MB), returns the totals of the iterations it did, and the Stepper's kept frame does
    not hold on to that log afterwards."""
    skeleton = _default()
    chain = build_chain(skeleton, "thorax", "rhand")
    compiled.enable(True)
    try:
        solver = IKSolver(chain, GoalParams(max_iterations=10**6))
        result = solver.solve(np.zeros(skeleton.n_dofs), np.array([-9.0, 14.0, 8.0]))
        frame = solver._stepper._run.frame
    finally:
        compiled.enable(False)
    assert result.state is IKState.CONVERGED
    assert result.distances.shape == (result.iterations,)
    assert np.all(np.diff(result.distances) <= 1e-12) and result.distances[-1] <= 1e-3
    assert frame._log.size <= compiled._KEPT_LOG


def _calls_kept_and_rescored(problem, skeleton, calls, per_call, params):
    """The same warm calls on two compiled Steppers: one as the viewer makes them (each call
    starts from the evaluation the last one left in the frame's work memory), one whose
    frame is told before every call that its values were written (`touched`: the kernel
    evaluates them again first). Returns both lists of results."""
    compiled.enable(True)
    try:
        out = []
        for rescore in (False, True):
            stepper = Stepper(problem, params)
            values, seen = np.zeros(skeleton.n_dofs), []
            for _ in range(calls):
                if rescore and stepper._run is not None:
                    stepper._run.frame.touched()
                result = stepper.iterate(values, per_call)
                values = result.values
                seen.append(result)
            out.append(seen)
    finally:
        compiled.enable(False)
    return out


@pytest.mark.parametrize("kind", ["chain", "body with posture"])
def test_a_warm_call_starts_from_the_kept_evaluation_as_from_a_fresh_one(kind):
    """A warm compiled call does not evaluate its start again: it goes on from whichever of
    the kernel's three evaluation states (current, candidate, correction) the last call
    ended in. That must equal evaluating the values afresh: bit for bit on a chain, to
    rounding with the anchor's re-derived root; a call that started from the wrong state
    would take other steps. The body problem's posture corrections swap all three."""
    skeleton = _default()
    if kind == "chain":  # (short steps: every call iterates)
        chain = build_chain(skeleton, "thorax", "rhand")
        problem = chain_problem(chain, np.array([-9.0, 14.0, 8.0]), use_limits=False)
        params = GoalParams(step=0.2)
    else:
        problem = build_problem(skeleton, _body_cases(skeleton, 1, 6)[0], posture=Posture(0.1))
        params = GoalParams()
    kept, rescored = _calls_kept_and_rescored(problem, skeleton, 60, 1, params)
    moved = 0
    for k, (a, b) in enumerate(zip(kept, rescored, strict=True)):
        assert a.state == b.state and a.iterations == b.iterations, f"call {k}"
        if kind == "chain":
            assert np.array_equal(a.values, b.values) and np.array_equal(a.errors, b.errors)
        else:
            assert np.abs(a.values - b.values).max() < 1e-9, f"call {k}"
            assert np.allclose(a.errors, b.errors, rtol=1e-9, atol=1e-12), f"call {k}"
        moved += a.iterations
    assert moved >= 10 and kept[-1].state is IKState.CONVERGED


def test_the_kernels_pack_checks_each_argument_and_a_failed_call_raises():
    """The pack (`abi.Pack`) refuses an argument of the wrong type, naming it, rather than
    handing the kernel an address it would misread; a kernel call that fails (here: a pack
    claiming less work memory than the problem needs) raises and leaves the frame not
    kept."""
    skeleton = _default()
    chain = build_chain(skeleton, "thorax", "rhand")
    compiled.enable(True)
    try:
        stepper = Stepper(chain_problem(chain, np.array([-9.0, 14.0, 8.0])), GoalParams())
        stepper.iterate(np.zeros(skeleton.n_dofs), 1)
        frame = stepper._run.frame
        with pytest.raises(TypeError, match="argument x_sub: expected a C-contiguous float64"):
            frame._pack.set_array("x_sub", frame.x_sub.astype(np.float32))
        with pytest.raises(TypeError, match="argument recent: expected .* 2 dimensions"):
            frame._pack.set_array("recent", frame.recent[0])
        with pytest.raises(TypeError, match="missing \\['n_iterations'"):
            abi.Pack({name: None for name in abi.BY_NAME if name != "n_iterations"})
        work_at = abi.SLOT["work"]
        frame._pack.ints[work_at + 1] = 10  # (the work memory's size)
        with pytest.raises(RuntimeError, match="compiled IK kernel failed"):
            frame.run(1)
        assert not frame.kept
        frame._pack.ints[work_at + 1] = frame._work.size
        status, errors = frame.run(1)  # (and the frame goes on once the pack is right)
        assert status == 0 and errors.shape == (1,) and frame.kept
    finally:
        compiled.enable(False)


def test_a_restart_after_a_stall_hands_back_the_restarted_pose():
    """The compiled frame keeps the whole pose and each call writes its values into it; a
    restart from mid-range after a stall (IKSolver.solve, `restart`) replaces the values
    from Python, and the pose returned must be the restarted one: the stall of
    rfemur -> rtoes without the limits' release (see test_goals_solve), solved by the
    restart, as numpy solves it; the returned values put the toes where the result says,
    on the target, by FK."""
    skeleton = _default()
    chain = build_chain(skeleton, "rfemur", "rtoes")
    target = np.array([-4.003162936307443, -11.590902992054332, -8.385627387806561])
    params = GoalParams(adaptive_damping=False, release_limits=False,
                          bend_straight_limbs=False)
    rest = np.zeros(skeleton.n_dofs)
    plain, fast = _both(lambda: IKSolver(chain, params).solve(rest, target))
    stalled = Stepper(chain_problem(chain, target), GoalParams(
        adaptive_damping=False, release_limits=False, bend_straight_limbs=False)
    ).iterate(rest, 200)
    assert stalled.state is IKState.UNREACHABLE  # (so the solve needed its restart)
    for result in (plain, fast):
        assert result.state is IKState.CONVERGED
        tip = forward_kinematics(skeleton, result.values).end_world[chain.end]
        assert np.abs(tip - result.end_world).max() < 1e-9
        assert np.linalg.norm(tip - target) <= 1e-3
    assert fast.iterations == plain.iterations
    assert np.abs(fast.values - plain.values).max() < 1e-9


@pytest.mark.parametrize("posture", [None, "start", "rest"])
def test_cold_calls_on_the_reused_frame_equal_a_new_steppers_first_call(posture):
    """A Stepper's later cold calls (the frame takes each new pose in place: the bounds
    widened to it, the posture's reference at it) give a new Stepper's first call's answer
    bit for bit, limits on, starts inside and outside them; numpy's states agree."""
    skeleton = _default()
    rng = np.random.default_rng(11)
    goals = [PositionGoal("rhand", np.array([-8.0, 15.0, 7.0])),
             PositionGoal("lhand", np.array([7.0, 14.0, 6.0]))]
    problem = build_problem(skeleton, goals, posture=None if posture is None else
                            Posture(weight=0.1, reference=posture))
    limits = np.clip(skeleton.limits(), -np.pi, np.pi)
    starts = []
    for k in range(6):
        pose = rng.uniform(limits[:, 0], limits[:, 1]) * 0.5
        if k % 2:  # (some DOFs beyond their limits: the bounds widen to them)
            pose[rng.choice(skeleton.n_dofs, 8)] += rng.choice([-0.4, 0.4], 8)
        pose[:skeleton.dof_start[1]] = 0.0
        starts.append(pose)
    compiled.enable(True)
    try:
        reused = Stepper(problem)
        first = [Stepper(problem).iterate(start, 80) for start in starts]
        again = [reused.iterate(start, 80) for start in starts]
    finally:
        compiled.enable(False)
    numpy_states = [Stepper(problem).iterate(start, 80).state for start in starts]
    for a, b, state in zip(again, first, numpy_states, strict=True):
        assert a.engine == b.engine == "compiled"
        assert np.array_equal(a.values, b.values)
        assert (a.state, a.iterations) == (b.state, b.iterations)
        assert a.state is state


def test_balance_with_the_default_damping_runs_compiled_as_numpy_and_reaches():
    """The viewer's Balance (both feet pinned, a hand held, the com ahead; see
    test_goals_pole_aim_com) with the default adaptive damping: a refused step is tried again
    with the fixed lambda in the kernel as in the numpy engine; both reach it in the same
    iterations, the com by FK over its target."""
    from test_goals_pole_aim_com import balance_problem, com_world

    skeleton = _default()
    problem, values = balance_problem(skeleton)
    plain, fast = _both(lambda: Stepper(problem).iterate(values, 500))
    assert fast.engine == "compiled" and plain.engine == "numpy"
    assert plain.reached and fast.reached and fast.iterations == plain.iterations
    np.testing.assert_allclose(fast.values, plain.values, atol=1e-9)
    target = problem.goals[3].target_world
    assert np.linalg.norm((com_world(skeleton, fast.values) - target)[[0, 2]]) <= 1e-3
