"""Tests for `ikviewer.ik.bend`: a leg that stalls straight on its knee's limit (the built-in
skeleton's rfemur -> rtoes from its motion's first frame, a target made reachable by the FK
of a pose within the limits) is bent off the limit and reaches, without a restart, in one
call and in the viewer's few-iterations-per-frame calls; with `bend_straight_limbs=False`
it stalls as before; both engines agree; a wrist is not a limb's middle."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ik_testing import DEFAULT_ASF, compiled_engine, numpy_engine

from ikviewer.formats import load
from ikviewer.formats.amc import read_amc
from ikviewer.ik import (
    GoalParams,
    IKSolver,
    IKState,
    Stepper,
    build_chain,
    chain_problem,
)
from ikviewer.ik.engine import Engine
from ikviewer.kinematics.fk import forward_kinematics
from ikviewer.resources import default_motion_path

TARGET = np.array([-5.964021495331056, 13.644360922461917, 9.571842577675383])


@pytest.fixture(scope="module")
def leg():
    skeleton = load(DEFAULT_ASF).skeleton
    start = read_amc(default_motion_path(), skeleton).frames[0]
    return skeleton, build_chain(skeleton, "rfemur", "rtoes"), start


def _knee_deg(skeleton, values) -> float:
    return math.degrees(values[skeleton.dof_start[skeleton.index("rtibia")]])


def test_a_straight_knee_stall_is_bent_off_and_reaches(leg):
    """Without the bend the solve (no restart) stalls ~2.9 units short with the knee on its
    -5 degree limit; with it the same solve reaches the target (FK), limits kept, the knee
    well bent."""
    skeleton, chain, start = leg
    old = IKSolver(chain, GoalParams(restart_on_stall=False, bend_straight_limbs=False)
                   ).solve(start, TARGET)
    assert old.state is IKState.UNREACHABLE and old.distance > 2.0
    assert _knee_deg(skeleton, old.values) == pytest.approx(-5.0)
    new = IKSolver(chain, GoalParams(restart_on_stall=False)).solve(start, TARGET)
    assert new.state is IKState.CONVERGED
    tip = forward_kinematics(skeleton, new.values).end_world[chain.end]
    assert np.linalg.norm(tip - TARGET) <= 1e-3
    limits = skeleton.limits()[chain.dof_indices]
    moved = new.values[chain.dof_indices]
    assert np.all(moved >= limits[:, 0] - 1e-12) and np.all(moved <= limits[:, 1] + 1e-12)
    assert _knee_deg(skeleton, new.values) > 45.0


def test_the_viewer_way_goes_on_without_a_restart(leg):
    """Five iterations per call from the same start (a Stepper never restarts): the calls
    reach the target; the error after each iteration rises at most once (the bend) and no
    value ever leaves the limits."""
    skeleton, chain, start = leg
    stepper = Stepper(chain_problem(chain, TARGET), GoalParams(adaptive_damping=False))
    values, errors = start, []
    for _ in range(40):
        result = stepper.iterate(values, 5)
        values = result.values
        errors.extend(result.errors.tolist())
        if result.state is not IKState.MOVING:
            break
    assert result.state is IKState.CONVERGED
    rises = np.count_nonzero(np.diff(errors) > 1e-12)
    assert rises <= 1
    limits = skeleton.limits()[chain.dof_indices]
    moved = values[chain.dof_indices]
    assert np.all(moved >= limits[:, 0] - 1e-12) and np.all(moved <= limits[:, 1] + 1e-12)


def test_both_engines_bend_the_same_way(leg):
    """The compiled frame and the numpy engine: the same state, iterations and values."""
    pytest.importorskip("numba")
    skeleton, chain, start = leg
    solver_params = GoalParams(restart_on_stall=False)
    with numpy_engine():
        plain = IKSolver(chain, solver_params).solve(start, TARGET)
    with compiled_engine(enable=True):
        fast = IKSolver(chain, solver_params).solve(start, TARGET)
    assert fast.state is plain.state is IKState.CONVERGED
    assert fast.iterations == plain.iterations
    assert np.abs(fast.values - plain.values).max() < 1e-6


def test_limbs_are_knees_and_elbows_not_wrists(leg):
    """The bender's limbs on a whole-body problem: the knees and elbows (middle bones
    hanging from a ball joint), not the wrists (below a one-DOF forearm)."""
    skeleton, _, _ = leg
    from ikviewer.ik import PositionGoal, build_problem

    problem = build_problem(skeleton, [PositionGoal(b, np.zeros(3)) for b in
                                       ("lhand", "rhand", "ltoes", "rtoes")])
    engine = Engine(problem, GoalParams())
    names = {engine.model.sub.bones[limb.bone].name for limb in engine.bender.limbs}
    assert {"lradius", "rradius", "ltibia", "rtibia"} <= names
    assert not names & {"lwrist", "rwrist", "lhand", "rhand"}


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_a_pole_picks_the_side_a_straight_knee_bends_to(leg, side):
    """Limits off, a straight leg reaching for a point 85% of its length from the hip, a
    pole in front of or behind the knee: without the bend the solve stalls straight (bending
    either way first moves the ankle off the line); with it the knee bends towards the pole
    (the knee's swivel from the pole, by FK, within the angle epsilon) and the foot reaches."""
    from test_goals_pole_aim_com import swivel_deg

    from ikviewer.ik import PoleGoal, PositionGoal, build_problem

    skeleton, _, _ = leg
    rest = np.zeros(skeleton.n_dofs)
    fk = forward_kinematics(skeleton, rest)
    b = skeleton.index("rtibia")
    hip, knee, ankle = fk.start_world[skeleton.bones[b].parent], fk.start_world[b], \
        fk.end_world[b]
    target = hip + 0.85 * (ankle - hip)
    pole = knee + side * np.array([0.0, 0.0, 5.0])
    problem = build_problem(skeleton, [PositionGoal("rtibia", target),
                                       PoleGoal("rtibia", pole)], use_limits=False)
    old = Stepper(problem, GoalParams(bend_straight_limbs=False)).iterate(rest, 300)
    assert old.state is IKState.UNREACHABLE and _knee_deg(skeleton, old.values) == 0.0
    new = Stepper(problem, GoalParams()).iterate(rest, 300)
    assert new.state is IKState.CONVERGED
    assert abs(swivel_deg(skeleton, new.values, "rtibia", pole)) <= 0.1
    assert np.sign(_knee_deg(skeleton, new.values)) == side
    tip = forward_kinematics(skeleton, new.values).end_world[b]
    assert np.linalg.norm(tip - target) <= 1e-3


def test_a_pole_alone_bends_a_straight_knee_towards_it(leg):
    """A pole goal alone on a straight knee (the viewer's Pole target on a standing leg, no
    foot goal): straight, the pole has no bend direction to turn; the stall bends the knee
    towards it, and the pole is then reached (swivel by FK within the angle epsilon)."""
    from test_goals_pole_aim_com import swivel_deg

    from ikviewer.ik import PoleGoal, build_problem

    skeleton, _, _ = leg
    rest = np.zeros(skeleton.n_dofs)
    fk = forward_kinematics(skeleton, rest)
    b = skeleton.index("rtibia")
    pole = fk.start_world[b] + np.array([1.0, 0.0, 5.0])
    problem = build_problem(skeleton, [PoleGoal("rtibia", pole)])
    old = Stepper(problem, GoalParams(bend_straight_limbs=False)).iterate(rest, 100)
    assert old.state is IKState.UNREACHABLE and _knee_deg(skeleton, old.values) == 0.0
    new = Stepper(problem, GoalParams()).iterate(rest, 100)
    assert new.state is IKState.CONVERGED, new.goals
    assert abs(swivel_deg(skeleton, new.values, "rtibia", pole)) <= 0.1
