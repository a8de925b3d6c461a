"""Tests for the goals' stacked system (`ikviewer.ik.driver.goal_system`) and the SO(3) helpers
it uses: one finite-difference checker over every goal kind and mixes of them, on random,
built-in, CMU and BVH skeletons (like mink's tests/test_jacobians.py); the residuals, weights
and orientation scale against plain FK and scipy; `rotation_log` and `right_jacobian_inverse`
near angle 0 and pi."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import mocap_file
from ik_testing import DEFAULT_ASF, random_skeleton
from scipy.spatial.transform import Rotation

from ikviewer.formats import load
from ikviewer.ik import (
    AimGoal,
    ComGoal,
    OrientationGoal,
    PinGoal,
    PinMode,
    PoleGoal,
    PoseGoal,
    PositionGoal,
    RootMode,
    build_problem,
)
from ikviewer.ik.driver import goal_system
from ikviewer.ik.goals.orientation import orientation_residual
from ikviewer.kinematics.fk import forward_kinematics
from ikviewer.kinematics.rotations import right_jacobian_inverse, rotation_log
from ikviewer.model import Skeleton

H = 1e-6  # central-difference step (radians, file units)
TOLERANCE = 1e-5  # column error relative to the column's size (floored at 1)

# goal sets: letters are goal kinds (p position, o orientation, x pose, n position pin,
# a pose pin, the first one the anchor when the root moves with 6 DOFs, l pole, m aim, c
# centre of mass) and the root mode
KIND_SETS = [
    ("p", RootMode.AUTO), ("o", RootMode.AUTO), ("x", RootMode.AUTO), ("n", RootMode.AUTO),
    ("a", RootMode.AUTO), ("a", RootMode.FIXED), ("pp", RootMode.FREE),
    ("pa", RootMode.AUTO), ("oxn", RootMode.AUTO), ("pxa", RootMode.AUTO),
    ("poxna", RootMode.AUTO), ("paa", RootMode.AUTO), ("xna", RootMode.FIXED),
    ("l", RootMode.AUTO), ("m", RootMode.AUTO), ("c", RootMode.AUTO), ("c", RootMode.FREE),
    ("plm", RootMode.FREE), ("almc", RootMode.AUTO), ("nmc", RootMode.AUTO),
    ("xlc", RootMode.FIXED),
]


def _skeleton(source: str) -> Skeleton:
    if source == "default":
        return load(DEFAULT_ASF).skeleton
    if source.startswith("random"):
        rng = np.random.default_rng(sum(map(ord, source)))
        return random_skeleton(rng, n_bones=12, translations="translations" in source,
                               asf_like="bvh_like" not in source)
    return load(mocap_file(source)).skeleton


def _random_rotation(rng: np.random.Generator, max_angle: float = 2.5) -> np.ndarray:
    axis = rng.normal(size=3)
    return Rotation.from_rotvec(axis / np.linalg.norm(axis) * rng.uniform(0.05, max_angle)
                                ).as_matrix()


def _movable_bones(skeleton: Skeleton) -> list[int]:
    """Bones below the root with a DOF on their path that is not the root's."""
    return [b.index for b in skeleton.bones[1:]
            if any(skeleton.bones[a].dofs for a in skeleton.ancestors(b.index)[:-1])]


def _knee_bones(skeleton: Skeleton) -> list[int]:
    """Bones a pole goal can take: with a length, their parent not the root and with one."""
    return [b.index for b in skeleton.bones[1:] if b.length > 0 and b.parent > 0
            and skeleton.bones[b.parent].length > 0]


def _goal(kind: str, bone: str, point: np.ndarray, rotation: np.ndarray, weight: float,
          rng: np.random.Generator):
    """The goal of kind letter `kind` on `bone` (see KIND_SETS)."""
    if kind == "l":
        return PoleGoal(bone, point, weight)
    if kind == "m":
        return AimGoal(bone, point, rng.normal(size=3) if rng.uniform() < 0.5 else None,
                       weight)
    if kind == "c":
        return ComGoal(point, "xyz"[: rng.integers(2, 4)] if rng.uniform() < 0.5 else None,
                       weight)
    if kind == "p":
        return PositionGoal(bone, point, weight)
    if kind == "o":
        return OrientationGoal(bone, rotation, weight)
    if kind == "x":
        return PoseGoal(bone, point, rotation, weight)
    return PinGoal(bone, PinMode.POSITION if kind == "n" else PinMode.POSE, weight)


def _random_problem(rng: np.random.Generator, skeleton: Skeleton, kinds: str,
                    root: RootMode, values: np.ndarray):
    """Goals of the given kinds on distinct random bones, targets near the current ones."""
    fk = forward_kinematics(skeleton, values)
    knees = [b for b in _knee_bones(skeleton) if b in _movable_bones(skeleton)]
    aimable = [b for b in _movable_bones(skeleton) if skeleton.bones[b].length > 0]
    bones: list[int] = []
    for kind in kinds:
        pool = knees if kind == "l" else aimable if kind == "m" else _movable_bones(skeleton)
        bones.append(int(rng.choice([b for b in pool if b not in bones])))
    goals = []
    for kind, b in zip(kinds, bones, strict=True):
        name = skeleton.bones[b].name
        weight = float(rng.uniform(0.3, 3.0))
        point = fk.end_world[b] + rng.normal(size=3) * (10.0 if kind in "lm" else 1.0)
        turn = _random_rotation(rng) @ fk.rotation_bone_to_world[b]
        goals.append(_goal(kind, name, point, turn, weight, rng))
    masses = None
    if "c" in kinds and rng.uniform() < 0.5:  # some bones' masses given, the rest by length
        listed = rng.choice(skeleton.n_bones, size=3, replace=False)
        masses = {skeleton.bones[b].name: float(rng.uniform(0.5, 5.0)) for b in listed}
    return build_problem(skeleton, goals, root=root, use_limits=False, masses=masses)


def _random_values(rng: np.random.Generator, skeleton: Skeleton) -> np.ndarray:
    mask = skeleton.rotation_mask()
    return np.where(mask, rng.uniform(-1.2, 1.2, skeleton.n_dofs),
                    rng.normal(scale=0.5, size=skeleton.n_dofs))


def _anchored(problem) -> bool:
    """True when the first pose pin holds the whole body (root free with 6 DOFs)."""
    skeleton = problem.skeleton
    root = set(range(int(skeleton.dof_start[0]), int(skeleton.dof_start[1])))
    return len(skeleton.root.dofs) == 6 and root <= set(problem.moving_dofs.tolist()) and \
        any(isinstance(g, PinGoal) and g.mode is PinMode.POSE for g in problem.goals)


def _expected_error(problem, values: np.ndarray, start: np.ndarray) -> np.ndarray:
    """The weighted residual rows from plain FK and scipy: position rows w (target - tip),
    then orientation rows w * orientation_scale * log(R_goal G^T); pins hold where `start`
    has them; the anchor (the first pose pin when anchored) has no rows."""
    skeleton = problem.skeleton
    now, then = forward_kinematics(skeleton, values), forward_kinematics(skeleton, start)
    anchor = next((i for i, g in enumerate(problem.goals) if isinstance(g, PinGoal)
                   and g.mode is PinMode.POSE), None) if _anchored(problem) else None
    position_rows, rotation_rows, own_rows = [], [], []
    for i, goal in enumerate(problem.goals):
        if i == anchor:
            continue
        weight = goal.weight
        if isinstance(goal, (PoleGoal, AimGoal, ComGoal)):
            own_rows.append(weight * _expected_own_rows(problem, goal, now))
            continue
        b = skeleton.index(goal.bone)
        pinned = isinstance(goal, PinGoal)
        if goal.has_position:
            target = then.end_world[b] if pinned else goal.target_world
            position_rows.append(weight * (target - now.end_world[b]))
        if goal.has_orientation:
            target = then.rotation_bone_to_world[b] if pinned else goal.rotation_world
            log = Rotation.from_matrix(target @ now.rotation_bone_to_world[b].T).as_rotvec()
            rotation_rows.append(weight * problem.orientation_scale * log)
    return np.concatenate(position_rows + rotation_rows + own_rows + [np.zeros(0)])


def _expected_own_rows(problem, goal, fk) -> np.ndarray:
    """A pole's, aim's or com's rows from plain FK (independently of the goal modules): the
    pole's signed swivel angle from projections onto the plane across the hip-ankle line,
    the aim's rotation vector from scipy's shortest turn, the com's from masses times
    midpoints, summed bone by bone."""
    skeleton = problem.skeleton
    if isinstance(goal, ComGoal):
        total, moment = 0.0, np.zeros(3)
        for bone in skeleton.bones:
            mass = problem.masses.get(bone.name)
            if mass is None:
                listed = [skeleton.bone(n) for n in problem.masses]
                length = sum(b.length for b in listed)
                mass = bone.length * (sum(problem.masses.values()) / length if length else 1.0)
            total += mass
            moment += mass * 0.5 * (fk.start_world[bone.index] + fk.end_world[bone.index])
        offset = goal.target_world - moment / total
        return np.array([offset["xyz".index(c)] for c in goal.axes])
    b = skeleton.index(goal.bone)
    if isinstance(goal, PoleGoal):
        hip = fk.start_world[skeleton.bones[b].parent]
        knee, ankle = fk.start_world[b], fk.end_world[b]
        line = (ankle - hip) / np.linalg.norm(ankle - hip)
        bend = (knee - hip) - np.dot(knee - hip, line) * line
        pole = (goal.target_world - hip) - np.dot(goal.target_world - hip, line) * line
        bend, pole = bend / np.linalg.norm(bend), pole / np.linalg.norm(pole)
        angle = np.arccos(np.clip(np.dot(bend, pole), -1.0, 1.0))
        return np.array([angle * np.sign(np.dot(np.cross(bend, pole), line))]) * \
            problem.orientation_scale
    axis = goal.axis if goal.axis is not None else skeleton.bones[b].direction
    aim = fk.rotation_bone_to_world[b] @ (axis / np.linalg.norm(axis))
    to = goal.target_world - fk.start_world[b]
    turn, _ = Rotation.align_vectors([to / np.linalg.norm(to)], [aim])
    return turn.as_rotvec() * problem.orientation_scale


def check_goal_system(problem, values: np.ndarray, start: np.ndarray) -> None:
    """The checker: J = -d error / d value (central differences over every variable), the
    residual rows as plain FK says, and with an anchor the root re-derived so the anchor's
    bone frame is exactly where `start` has it."""
    skeleton = problem.skeleton
    system = goal_system(problem, values, start=start)
    variables = system.variables
    root = set(range(int(skeleton.dof_start[0]), int(skeleton.dof_start[1])))
    anchored = _anchored(problem)
    assert set(variables.tolist()) == set(problem.moving_dofs.tolist()) - (
        root if anchored else set())
    evaluated = system.values[0]
    moved = np.ones(skeleton.n_dofs, dtype=bool)
    moved[list(root)] = not anchored
    np.testing.assert_array_equal(evaluated[moved], values[moved])
    np.testing.assert_allclose(system.error[0], _expected_error(problem, evaluated, start),
                               rtol=0, atol=1e-9 * max(1.0, problem.length_scale))
    if anchored:
        anchor = next(g for g in problem.goals if isinstance(g, PinGoal)
                      and g.mode is PinMode.POSE)
        b = skeleton.index(anchor.bone)
        now, then = forward_kinematics(skeleton, evaluated), forward_kinematics(skeleton, start)
        np.testing.assert_allclose(now.rotation_bone_to_world[b], then.rotation_bone_to_world[b],
                                   atol=1e-10)
        np.testing.assert_allclose(now.end_world[b], then.end_world[b],
                                   atol=1e-10 * max(1.0, problem.length_scale))
    n = variables.size
    nudged = np.repeat(values[None], 2 * n, axis=0)
    nudged[np.arange(n), variables] += H
    nudged[n + np.arange(n), variables] -= H
    errors = goal_system(problem, nudged, start=np.repeat(start[None], 2 * n, axis=0)).error
    numeric = -(errors[:n] - errors[n:]).T / (2 * H)  # (k, n)
    analytic = system.jacobian[0]
    scale = np.maximum(np.linalg.norm(numeric, axis=0), 1.0)
    worst = np.max(np.linalg.norm(analytic - numeric, axis=0) / scale)
    assert worst < TOLERANCE, f"column error {worst:.3g} for goals {problem.goals}"


SOURCES = ["random_asf_like", "random_bvh_like", "random_asf_like_translations",
           "random_bvh_like_translations", "default", "02.asf", "131_01.bvh",
           "test_mocapbank.bvh"]


@pytest.mark.parametrize("source", SOURCES)
def test_every_goal_kind_matches_finite_differences(source):
    """Every goal kind alone and mixed (anchored or not), at random poses with the pins'
    start elsewhere: J = -d error/d q by central differences, residuals as plain FK says."""
    skeleton = _skeleton(source)
    rng = np.random.default_rng(20261215)
    anchored = 0
    for kinds, root in KIND_SETS:
        for _ in range(2):
            start = _random_values(rng, skeleton)
            problem = _random_problem(rng, skeleton, kinds, root, start)
            values = start.copy()
            values[problem.moving_dofs] += rng.uniform(-0.4, 0.4, problem.moving_dofs.size)
            check_goal_system(problem, values, start)
            anchored += _anchored(problem)
    assert anchored >= 10  # the re-derived root is exercised, not only the plain case


def test_weights_and_orientation_scale_as_documented():
    """Doubling a goal's weight doubles exactly its rows (error and Jacobian); an explicit
    orientation_scale multiplies the orientation rows and leaves the position rows; the
    default scale is a quarter of the reach."""
    skeleton = _skeleton("default")
    rng = np.random.default_rng(3)
    values = _random_values(rng, skeleton)
    fk = forward_kinematics(skeleton, values)
    b = skeleton.index("lhand")
    point, turn = fk.end_world[b] + 1.0, _random_rotation(rng) @ fk.rotation_bone_to_world[b]

    def system(weight: float, scale: float | None):
        goals = [PositionGoal("rhand", np.array([1.0, 2.0, 3.0])),
                 PoseGoal("lhand", point, turn, weight)]
        problem = build_problem(skeleton, goals, orientation_scale=scale)
        return problem, goal_system(problem, values)

    problem, one = system(1.0, None)
    assert problem.orientation_scale == pytest.approx(0.25 * problem.length_scale)
    _, two = system(2.0, None)
    lhand_rows = np.r_[3:6, 6:9]
    np.testing.assert_allclose(two.error[0, lhand_rows], 2.0 * one.error[0, lhand_rows])
    np.testing.assert_allclose(two.jacobian[0, lhand_rows], 2.0 * one.jacobian[0, lhand_rows])
    np.testing.assert_array_equal(two.error[0, :3], one.error[0, :3])
    _, scaled = system(1.0, 7.0)
    np.testing.assert_array_equal(scaled.error[0, :6], one.error[0, :6])
    np.testing.assert_allclose(scaled.error[0, 6:9],
                               7.0 / problem.orientation_scale * one.error[0, 6:9])
    log = Rotation.from_matrix(turn @ fk.rotation_bone_to_world[b].T).as_rotvec()
    np.testing.assert_allclose(scaled.error[0, 6:9], 7.0 * log, atol=1e-12)


@pytest.mark.parametrize("angle", [1e-9, 1e-6, 1e-3, np.pi - 1e-3, np.pi - 1e-5])
def test_orientation_goal_near_zero_and_pi(angle):
    """An orientation goal `angle` away from the current rotation: the residual is that
    rotation vector (scipy), and the Jacobian still matches finite differences."""
    skeleton = _skeleton("default")
    rng = np.random.default_rng(int(angle * 1e6))
    values = _random_values(rng, skeleton)
    fk = forward_kinematics(skeleton, values)
    b = skeleton.index("rhand")
    axis = rng.normal(size=3)
    rotvec = axis / np.linalg.norm(axis) * angle
    goal_rotation = Rotation.from_rotvec(rotvec).as_matrix() @ fk.rotation_bone_to_world[b]
    residual = orientation_residual(goal_rotation, fk.rotation_bone_to_world[b])
    np.testing.assert_allclose(residual, rotvec, rtol=1e-6, atol=1e-13)
    problem = build_problem(skeleton, [OrientationGoal("rhand", goal_rotation)],
                            use_limits=False)
    check_goal_system(problem, values, values)


def test_rotation_log_matches_scipy_everywhere():
    """rotation_log equals scipy's as_rotvec on random rotations and at angles 1e-12..1e-3
    and pi - 1e-3..pi - 1e-12 (at exactly pi: either sign, and exp(log R) = R)."""
    rng = np.random.default_rng(11)
    axes = rng.normal(size=(200, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    offsets = np.array([1e-12, 1e-9, 1e-7, 1e-5, 1e-3])
    angles = np.concatenate([rng.uniform(0, np.pi, 150), offsets.repeat(5),
                             (np.pi - offsets).repeat(5)])
    rotvecs = axes[: angles.size] * angles[:, None]
    matrices = Rotation.from_rotvec(rotvecs).as_matrix()
    ours = rotation_log(matrices)
    reference = Rotation.from_matrix(matrices).as_rotvec()
    np.testing.assert_allclose(ours, reference, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours, rotvecs, rtol=0, atol=1e-9)
    half_turns = Rotation.from_rotvec(axes[:20] * np.pi).as_matrix()
    logs = rotation_log(half_turns)
    np.testing.assert_allclose(np.linalg.norm(logs, axis=1), np.pi, atol=1e-12)
    np.testing.assert_allclose(Rotation.from_rotvec(logs).as_matrix(), half_turns, atol=1e-12)


@pytest.mark.parametrize("angle", [0.0, 1e-8, 1e-4 - 1e-9, 1e-4 + 1e-9, 0.3, 1.5, 3.0,
                                   np.pi - 1e-3])
def test_right_jacobian_inverse_matches_scipy(angle):
    """log(exp(phi) exp(eps)) - phi = J_r^-1(phi) eps to second order (scipy's exp and log),
    on both sides of the series switch at 1e-4 and near pi; J_r^-1 inverts the closed-form
    right Jacobian."""
    rng = np.random.default_rng(5)
    axis = rng.normal(size=3)
    phi = axis / np.linalg.norm(axis) * angle
    inverse = right_jacobian_inverse(phi)
    base = Rotation.from_rotvec(phi)
    eps = 1e-7
    numeric = np.array([(((base * Rotation.from_rotvec(eps * e)).as_rotvec()
                          - (base * Rotation.from_rotvec(-eps * e)).as_rotvec()) / (2 * eps))
                        for e in np.eye(3)]).T
    np.testing.assert_allclose(inverse, numeric, atol=2e-6)
    t = np.linalg.norm(phi)
    k = np.array([[0, -phi[2], phi[1]], [phi[2], 0, -phi[0]], [-phi[1], phi[0], 0]])
    if t > 1e-6:
        right = np.eye(3) - (1 - np.cos(t)) / t**2 * k + (t - np.sin(t)) / t**3 * (k @ k)
    else:
        right = np.eye(3) - 0.5 * k + (k @ k) / 6.0
    np.testing.assert_allclose(inverse @ right, np.eye(3), atol=1e-10)
