"""Tests for the pole, aim and centre-of-mass goals (`ikviewer.ik.goals.pole`, `aim`, `com`):
solves that reach them checked by plain FK (the swivel angle, the aim angle and the centre of
mass computed here, independently), the straight-limb rule, the mass model by hand, bad
input with its located message, and a 180-degree pole sweep followed frame to frame without
a swivel flip. (Their Jacobians are in tests/test_goal_jacobians.py's checker.)"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ikviewer.errors import GoalError
from ikviewer.ik import (
    AimGoal,
    ComGoal,
    GoalParams,
    PinGoal,
    PoleGoal,
    PoseGoal,
    PositionGoal,
    Posture,
    Stepper,
    build_problem,
    solve,
)
from ikviewer.ik.goals.com import bone_masses
from ikviewer.ik.stiffness import default_stiffness
from ikviewer.kinematics.fk import forward_kinematics


def _bent_pose(skeleton, knee_deg: float = 40.0) -> np.ndarray:
    values = np.zeros(skeleton.n_dofs)
    values[skeleton.dof_start[skeleton.index("rtibia")]] = math.radians(knee_deg)
    values[skeleton.dof_start[skeleton.index("ltibia")]] = math.radians(knee_deg)
    return values


def swivel_deg(skeleton, values, knee_bone: str, pole: np.ndarray) -> float:
    """The signed angle about the hip-ankle line from the knee's offset to the pole's, by
    plain FK and projections (independent of `ikviewer.ik.goals.pole`)."""
    fk = forward_kinematics(skeleton, values)
    b = skeleton.index(knee_bone)
    hip, knee, ankle = (fk.start_world[skeleton.bones[b].parent], fk.start_world[b],
                        fk.end_world[b])
    line = (ankle - hip) / np.linalg.norm(ankle - hip)

    def across(p):
        v = p - hip
        v = v - np.dot(v, line) * line
        return v / np.linalg.norm(v)

    bend, toward = across(knee), across(pole)
    return math.degrees(math.atan2(np.dot(np.cross(bend, toward), line), np.dot(bend, toward)))


def com_world(skeleton, values, masses=None) -> np.ndarray:
    """The centre of mass by FK, summed bone by bone with the documented mass rule."""
    fk = forward_kinematics(skeleton, values)
    given = masses or {}
    listed = [skeleton.bone(n).length for n in given]
    scale = sum(given.values()) / sum(listed) if sum(listed) > 0 else 1.0
    total, moment = 0.0, np.zeros(3)
    for bone in skeleton.bones:
        mass = given.get(bone.name, bone.length * scale)
        total += mass
        moment += mass * 0.5 * (fk.start_world[bone.index] + fk.end_world[bone.index])
    return moment / total


def test_pole_turns_the_knee_towards_the_point_and_the_foot_stays(skeleton):
    """A foot goal and a pole in front of the knee: both reached, the knee's swivel (by FK)
    within the angle epsilon of the pole, the foot within epsilon of its target."""
    values = _bent_pose(skeleton)
    fk = forward_kinematics(skeleton, values)
    foot = fk.end_world[skeleton.index("rtibia")].copy()
    knee = fk.start_world[skeleton.index("rtibia")]
    for side in (np.array([6.0, 0.0, 0.0]), np.array([-6.0, 0.0, 4.0])):
        pole = knee + side
        problem = build_problem(skeleton, [PositionGoal("rtibia", foot),
                                           PoleGoal("rtibia", pole)], use_limits=False)
        result = solve(problem, values)
        assert result.reached, result.goals
        assert abs(swivel_deg(skeleton, result.values, "rtibia", pole)) <= 0.1
        tip = forward_kinematics(skeleton, result.values).end_world[skeleton.index("rtibia")]
        assert np.linalg.norm(tip - foot) <= 1e-3
        assert result.goals[1].kind.value == "pole"
        assert result.goals[1].orientation_error_deg is not None
        assert result.goals[1].position_error is None


def test_straight_limb_counts_as_reached_only_at_full_stretch(skeleton):
    """A straight leg has no bend direction: its pole counts as reached when the foot's
    target lies beyond the leg's reach, not when it lies closer."""
    straight = np.zeros(skeleton.n_dofs)
    fk = forward_kinematics(skeleton, straight)
    b = skeleton.index("rtibia")
    hip, ankle = fk.start_world[skeleton.bones[b].parent], fk.end_world[b]
    pole = fk.start_world[b] + np.array([0.0, 0.0, 5.0])
    for factor, expected in ((1.5, True), (0.7, False)):
        target = hip + factor * (ankle - hip)
        problem = build_problem(skeleton, [PositionGoal("rtibia", target),
                                           PoleGoal("rtibia", pole)])
        report = Stepper(problem).iterate(straight, 0).goals[1]
        assert report.reached is expected


def test_aim_points_the_bone_at_the_target(skeleton):
    """An aim goal on the head (own direction) and on a hand (a given axis): reached, the
    angle between G axis and the line to the point (by FK) within the angle epsilon."""
    values = _bent_pose(skeleton)
    cases = [("head", np.array([15.0, 40.0, 20.0]), None),
             ("rhand", np.array([-20.0, 20.0, 10.0]), np.array([0.0, 0.0, 1.0]))]
    for bone, point, axis in cases:
        problem = build_problem(skeleton, [AimGoal(bone, point, axis)], use_limits=False)
        result = solve(problem, values)
        assert result.reached, result.goals
        fk = forward_kinematics(skeleton, result.values)
        b = skeleton.index(bone)
        local = skeleton.bones[b].direction if axis is None else axis
        aim = fk.rotation_bone_to_world[b] @ (local / np.linalg.norm(local))
        to = point - fk.start_world[b]
        angle = math.degrees(math.acos(np.clip(np.dot(aim, to) / np.linalg.norm(to), -1, 1)))
        assert angle <= 0.1
        assert result.goals[0].orientation_error_deg == pytest.approx(angle, abs=1e-6)


@pytest.mark.parametrize("masses", [None, {"head": 40.0, "lowerback": 10.0}])
def test_com_moves_the_body_over_the_point_with_the_feet_pinned(skeleton, masses):
    """Both feet pinned, the com goal 2 units forward along x and z: reached, the centre of
    mass (FK, the mass rule by hand) there along x and z, the feet where they started."""
    values = _bent_pose(skeleton, 20.0)
    start = com_world(skeleton, values, masses)
    target = start + np.array([2.0, 0.0, 1.5])
    problem = build_problem(skeleton, [PinGoal("lfoot", "pose"), PinGoal("rfoot", "pose"),
                                       ComGoal(target)], masses=masses, use_limits=False)
    assert problem.goals[2].axes == "xz"  # (the default: across the Y up axis)
    result = solve(problem, values)
    assert result.reached, result.goals
    now = com_world(skeleton, result.values, masses)
    assert np.linalg.norm((now - target)[[0, 2]]) <= 1e-3
    before, after = forward_kinematics(skeleton, values), forward_kinematics(skeleton,
                                                                             result.values)
    for foot in ("lfoot", "rfoot"):
        b = skeleton.index(foot)
        assert np.linalg.norm(after.end_world[b] - before.end_world[b]) <= 1e-3
    report = result.goals[2]
    assert report.bone is None and report.kind.value == "com"
    assert report.position_error == pytest.approx(np.linalg.norm((now - target)[[0, 2]]),
                                                  abs=1e-9)


def balance_problem(skeleton):
    """The viewer's Balance as its goals build it: both feet pinned where they stand (pose
    goals of weight 10), the right hand held, the com over the feet tips' centroid (about 2.4
    units ahead of where the rest pose has it), a posture (0.1, towards the start) with the
    stiff root and spine; the root free. Returns the problem and its start values."""
    values = np.zeros(skeleton.n_dofs)
    fk = forward_kinematics(skeleton, values)
    feet = [skeleton.index(foot) for foot in ("lfoot", "rfoot")]
    goals = [PositionGoal("rhand", fk.end_world[skeleton.index("rhand")].copy())]
    goals += [PoseGoal(skeleton.bones[b].name, fk.end_world[b].copy(),
                       fk.rotation_bone_to_world[b].copy(), 10.0) for b in feet]
    goals.append(ComGoal(fk.end_world[feet].mean(axis=0)))
    posture = Posture(0.1, "start", default_stiffness(skeleton))
    return build_problem(skeleton, goals, posture=posture, root="free"), values


def test_balance_with_pinned_feet_and_a_held_hand_is_reached_with_the_default_damping(
        skeleton):
    """The default (adaptive) damping reaches Balance with both feet pinned and a hand held,
    as the viewer, `solve --goals` and the clip editor run it (a Stepper, no restart): the
    com by FK over the target, the feet and hand where they were (it stalled 0.16 short,
    refusing every full step along the arms' weak pull on the com)."""
    problem, values = balance_problem(skeleton)
    target = problem.goals[3].target_world
    before = forward_kinematics(skeleton, values)
    fixed = solve(problem, values, GoalParams(adaptive_damping=False))
    assert fixed.reached
    for result in (solve(problem, values), Stepper(problem).iterate(values, 500)):
        assert result.state.value == "converged", result.goals
        now = com_world(skeleton, result.values)
        assert np.linalg.norm((now - target)[[0, 2]]) <= 1e-3
        after = forward_kinematics(skeleton, result.values)
        for name in ("lfoot", "rfoot", "rhand"):
            b = skeleton.index(name)
            assert np.linalg.norm(after.end_world[b] - before.end_world[b]) <= 1e-3
        assert result.iterations < fixed.iterations  # (66 against 109)


def test_mass_model_by_hand(skeleton):
    """Length rule; listed bones take their masses and the rest scale to their units; the
    up axis picks the com's default axes."""
    lengths = np.array([b.length for b in skeleton.bones])
    np.testing.assert_allclose(bone_masses(skeleton), lengths)
    head, back = skeleton.bone("head"), skeleton.bone("lowerback")
    masses = bone_masses(skeleton, {"head": 6.0, "lowerback": 2.0})
    scale = 8.0 / (head.length + back.length)
    assert masses[head.index] == 6.0 and masses[back.index] == 2.0
    femur = skeleton.bone("rfemur")
    assert masses[femur.index] == pytest.approx(femur.length * scale)
    problem = build_problem(skeleton, [ComGoal([0, 0, 0])], up_axis="z")
    assert problem.goals[0].axes == "xy"


@pytest.mark.parametrize(("goal", "masses", "message"), [
    (PoleGoal("lhipjoint", [0, 1, 2]), None, "the parent of 'lhipjoint' is the root"),
    (PoleGoal("root", [0, 1, 2]), None, "the parent of 'root' is the root"),
    (AimGoal("root", [0, 1, 2]), None, "'root' has length zero"),
    (ComGoal([0, 1, 2]), {"nose": 1.0}, "masses.nose: unknown bone 'nose'"),
    (ComGoal([0, 1, 2]), {"head": -1.0}, "a mass must be >= 0"),
])
def test_bad_goals_are_refused_with_where(skeleton, goal, masses, message):
    """Poles without a knee, aims without a direction, unknown or negative masses: a
    GoalError naming the goal or the field."""
    with pytest.raises(GoalError, match=message):
        build_problem(skeleton, [goal], masses=masses)


@pytest.mark.parametrize(("make", "message"), [
    (lambda: AimGoal("head", [0, 1, 2], [0, 0, 0]), "axis must not be zero"),
    (lambda: ComGoal([0, 1, 2], "x"), "axes must be two or three of x, y, z"),
    (lambda: ComGoal([0, 1, 2], "xw"), "axes must be two or three of x, y, z"),
    (lambda: ComGoal([0, 1, 2], "xx"), "axes must be two or three of x, y, z"),
    (lambda: PoleGoal("rtibia", [0, np.nan, 2]), "must be finite"),
])
def test_bad_goal_fields_are_refused(make, message):
    """A zero axis, bad axes, a non-finite pole point: GoalError on construction."""
    with pytest.raises(GoalError, match=message):
        make()


def test_a_pole_sweep_is_followed_without_a_swivel_flip(skeleton):
    """The pole point swept 180 degrees about the hip-ankle line, solved frame to frame with
    a few warm Stepper iterations each (the viewer's way): the knee's swivel (FK) follows the
    pole, never changing by more than 5 degrees from one frame to the next."""
    values = _bent_pose(skeleton, 50.0)
    fk = forward_kinematics(skeleton, values)
    b = skeleton.index("rtibia")
    hip, knee, ankle = fk.start_world[skeleton.bones[b].parent], fk.start_world[b], \
        fk.end_world[b]
    line = (ankle - hip) / np.linalg.norm(ankle - hip)
    offset = (knee - hip) - np.dot(knee - hip, line) * line
    middle = hip + np.dot(knee - hip, line) * line
    problem = build_problem(skeleton, [PositionGoal("rtibia", ankle),
                                       PoleGoal("rtibia", knee + offset)], use_limits=False)
    stepper = Stepper(problem, GoalParams(restart_on_stall=False))
    swivels = []
    for degrees in np.linspace(0.0, 180.0, 91):
        turn = math.radians(degrees)
        side = np.cross(line, offset)
        pole = middle + 2.0 * (math.cos(turn) * offset + math.sin(turn) * side)
        stepper.retarget(1, pole)
        values = stepper.iterate(values, 10).values
        pole_from_start = swivel_deg(skeleton, values, "rtibia", middle + 2.0 * offset)
        swivels.append(pole_from_start)
        assert abs(swivel_deg(skeleton, values, "rtibia", pole)) <= 1.0
    steps = np.abs(np.diff(np.unwrap(np.radians(swivels))))
    assert math.degrees(steps.max()) <= 5.0
    assert abs(abs(swivels[-1]) - 180.0) <= 1.0
