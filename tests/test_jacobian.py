"""Tests for ikviewer.kinematics.jacobian (and the goals core's Jacobian of a chain problem,
`ikviewer.ik.driver.goal_system`): every column against central finite differences of plain
FK, on random and real skeletons."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import mocap_file
from ik_testing import (
    DEFAULT_ASF,
    effector_with_frame_held,
    fd_jacobian,
    random_skeleton,
    random_values,
)

from ikviewer.errors import ChainError
from ikviewer.ik import build_chain
from ikviewer.ik.driver import goal_system
from ikviewer.ik.solver import chain_problem
from ikviewer.kinematics.fk import forward_kinematics
from ikviewer.kinematics.jacobian import chain_jacobian, elementary_rotations
from ikviewer.kinematics.rotations import axis_rotation
from ikviewer.model import Bone, Skeleton

TOLERANCE = 1e-5


def _relative_error(analytic: np.ndarray, numeric: np.ndarray) -> float:
    """Max column error relative to the column's size (floored at 1 unit)."""
    scale = np.maximum(np.linalg.norm(numeric, axis=0), 1.0)
    return float(np.max(np.linalg.norm(analytic - numeric, axis=0) / scale))


def _check_chain(chain, values: np.ndarray) -> None:
    numeric = fd_jacobian(chain, values)
    reference = chain_jacobian(chain, values)
    assert _relative_error(reference.jacobian, numeric) < TOLERANCE
    core = _core_jacobian(chain, values)
    assert _relative_error(core, numeric) < TOLERANCE
    np.testing.assert_allclose(core, reference.jacobian, atol=1e-9)


def _core_jacobian(chain, values: np.ndarray) -> np.ndarray:
    """(3, n) the goals core's Jacobian of the chain's effector, columns in chain order."""
    problem = chain_problem(chain, np.zeros(3), use_limits=False)
    system = goal_system(problem, values)
    column = {int(v): j for j, v in enumerate(system.variables)}
    assert set(column) == {int(v) for v in chain.dof_indices}
    return system.jacobian[0, :3, [column[int(v)] for v in chain.dof_indices]].T


def _chains(skeleton: Skeleton, rng: np.random.Generator, count: int,
            include_translations: bool = False) -> list:
    found = []
    for _ in range(count * 20):
        a, b = (int(i) for i in rng.choice(skeleton.n_bones, 2, replace=False))
        try:
            found.append(build_chain(skeleton, skeleton.bones[a].name, skeleton.bones[b].name,
                                     include_translations=include_translations))
        except ChainError:
            continue
        if len(found) == count:
            break
    return found


def test_elementary_rotations_match_axis_rotation():
    """The vectorised elementary rotations equal rotations.axis_rotation."""
    axes = np.array([0, 1, 2, 2, 0])
    angles = np.array([0.3, -1.2, 2.5, 0.0, -3.0])
    for k, (a, t) in enumerate(zip(axes, angles, strict=True)):
        np.testing.assert_allclose(elementary_rotations(axes, angles)[k], axis_rotation(a, t))


def test_hand_worked_planar_arm():
    """Two unit bones along x, rz joints: the columns are the textbook planar ones."""
    bones = [Bone.create("root", 0, -1, children=(1,), dofs=("tx", "ty", "tz", "rz", "ry", "rx")),
             Bone.create("a", 1, 0, children=(2,), direction=(1, 0, 0), length=1, dofs=("rz",)),
             Bone.create("b", 2, 1, offset=(1, 0, 0), direction=(1, 0, 0), length=1,
                         dofs=("rz",))]
    skeleton = Skeleton("planar", tuple(bones))
    chain = build_chain(skeleton, "a", "b")
    values = np.zeros(skeleton.n_dofs)
    values[6], values[7] = np.pi / 2, -np.pi / 2  # a points up, b points right again
    jacobian = chain_jacobian(chain, values).jacobian
    # tip at (1, 1, 0): turning a about z at the origin moves it by (-1, 1); b about (0, 1): (0, 1)
    np.testing.assert_allclose(jacobian, [[-1, 0], [1, 1], [0, 0]], atol=1e-12)


def test_random_skeletons_both_kinds_of_chain():
    """Random trees, axis frames, DOF subsets and orders: every column matches FD."""
    rng = np.random.default_rng(20240611)
    kinds = {True: 0, False: 0}
    for trial in range(25):
        skeleton = random_skeleton(rng, n_bones=10, asf_like=trial % 2 == 0)
        for chain in _chains(skeleton, rng, 4):
            _check_chain(chain, random_values(rng, skeleton))
            kinds[chain.through_ancestor] += 1
    assert kinds[True] >= 20 and kinds[False] >= 10


def test_translation_dofs():
    """Chains with translation DOFs (BVH-like position channels) match FD too."""
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(15):
        skeleton = random_skeleton(rng, n_bones=9, translations=True, asf_like=False)
        for chain in _chains(skeleton, rng, 3, include_translations=True):
            _check_chain(chain, random_values(rng, skeleton))
            checked += int((~chain.dof_is_rotation).any())
    assert checked >= 5


def test_fixed_translations_on_path_enter_the_constants():
    """Non-chain translation DOFs of path bones (BVH position channels) are honoured."""
    rng = np.random.default_rng(11)
    for _ in range(10):
        skeleton = random_skeleton(rng, n_bones=9, translations=True, asf_like=False)
        for chain in _chains(skeleton, rng, 3):
            _check_chain(chain, random_values(rng, skeleton))


def test_zero_length_bones_and_rest_pose():
    """The rest pose (aligned axes, zero-length bones) is no special case."""
    rng = np.random.default_rng(3)
    skeleton = random_skeleton(rng, n_bones=12, zero_lengths=True)
    for chain in _chains(skeleton, rng, 6):
        _check_chain(chain, np.zeros(skeleton.n_dofs))


def test_cmu_02_skeleton():
    """The real CMU 02 skeleton: arm, spine-to-hand and foot-to-hand chains, random poses."""
    from ikviewer.formats.asf import read_asf

    skeleton = read_asf(mocap_file("02.asf"))
    rng = np.random.default_rng(2)
    pairs = [("rclavicle", "rhand"), ("lowerback", "rthumb"), ("ltoes", "rfingers"),
             ("lhand", "rhand"), ("rhand", "thorax"), ("root", "head")]
    for start, end in pairs:
        chain = build_chain(skeleton, start, end)
        for _ in range(2):
            _check_chain(chain, random_values(rng, skeleton, scale=0.5))


def test_cmu_02_motion_frames():
    """Poses from the real 02_01 clip (when the AMC reader is available)."""
    amc = pytest.importorskip("ikviewer.formats.amc")
    from ikviewer.formats.asf import read_asf

    skeleton = read_asf(mocap_file("02.asf"))
    motion = amc.read_amc(mocap_file("02_01.amc"), skeleton)
    chain = build_chain(skeleton, "rfoot", "lhand")
    for frame in (0, 100, 300):
        _check_chain(chain, motion.frames[frame])


def test_default_skeleton():
    """The built-in default skeleton, right arm and a through chain."""
    if not DEFAULT_ASF.is_file():
        pytest.skip("assets/default.asf not present")
    from ikviewer.formats.asf import read_asf

    skeleton = read_asf(DEFAULT_ASF)
    rng = np.random.default_rng(8)
    for start, end in [("upperback", "rfingers"), ("rtoes", "lthumb")]:
        _check_chain(build_chain(skeleton, start, end), random_values(rng, skeleton, 0.5))


@pytest.mark.parametrize("name", ["131_01.bvh", "test_mocapbank.bvh"])
def test_bvh_skeletons(name):
    """BVH skeletons (ZYX and ZXY channel orders, offsets not along the parent)."""
    from ikviewer.formats.bvh import read_bvh

    bvh = read_bvh(mocap_file(name))
    skeleton = bvh.skeleton
    rng = np.random.default_rng(4)
    leaves = [b.name for b in skeleton.bones if not b.children]
    for _ in range(4):
        a, b = rng.choice(leaves, 2, replace=False)
        parent = skeleton.bones[skeleton.index(str(a))].parent
        chain = build_chain(skeleton, skeleton.bones[parent].name, str(b))
        _check_chain(chain, random_values(rng, skeleton, scale=0.5))
    if bvh.motion.n_frames:
        chain = build_chain(skeleton, skeleton.bones[1].name, leaves[-1])
        _check_chain(chain, bvh.motion.frames[bvh.motion.n_frames // 2])


def test_columns_of_g_as_axes_fail_the_check():
    """Using the columns of the bone's world rotation as axes (the course-solution shortcut)
    is wrong for a 3-DOF bone, and the FD check catches it."""
    bones = [Bone.create("root", 0, -1, children=(1,), dofs=("tx", "ty", "tz", "rz", "ry", "rx")),
             Bone.create("arm", 1, 0, children=(2,), direction=(1, 0, 0), length=2.0,
                         dofs=("rx", "ry", "rz")),
             Bone.create("hand", 2, 1, offset=(2, 0, 0), direction=(0, 1, 0), length=1.0)]
    skeleton = Skeleton("one_joint", tuple(bones))
    chain = build_chain(skeleton, "arm", "hand")
    values = np.zeros(skeleton.n_dofs)
    values[6:9] = [0.4, -0.7, 0.9]
    numeric = fd_jacobian(chain, values)
    fk = forward_kinematics(skeleton, values)
    g = fk.rotation_bone_to_world[1]
    lever = fk.end_world[2] - fk.start_world[1]
    # chain order is rz, ry, rx (product order zyx); naive axes = G's z, y, x columns
    naive = np.array([np.cross(g[:, axis], lever) for axis in (2, 1, 0)]).T
    errors = np.linalg.norm(naive - numeric, axis=0)
    assert errors[2] < 1e-6  # the innermost factor's axis happens to be right
    assert errors[0] > 0.1 and errors[1] > 0.1
    assert _relative_error(chain_jacobian(chain, values).jacobian, numeric) < TOLERANCE


def test_fd_helper_holds_the_start_frame():
    """The FD helper's re-rooting keeps a through chain's start bone frame in place."""
    rng = np.random.default_rng(1)
    skeleton = random_skeleton(rng, 10)
    chain = next(c for c in _chains(skeleton, rng, 30) if c.through_ancestor)
    values = random_values(rng, skeleton)
    assert np.allclose(effector_with_frame_held(chain, values, values),
                       forward_kinematics(skeleton, values).end_world[chain.end])


def test_core_root_rederivation_holds_the_start_frame():
    """For a through chain the goals core re-derives the root (anchored pose pin): plain FK
    of the result puts the start bone exactly where the start pose had it, the effector where
    the FD helper's re-rooted FK says, and the Jacobian there matches finite differences of
    that re-rooted effector."""
    rng = np.random.default_rng(23)
    checked = 0
    while checked < 10:
        skeleton = random_skeleton(rng, n_bones=10)
        for chain in _chains(skeleton, rng, 4):
            if not chain.through_ancestor:
                continue
            values = random_values(rng, skeleton, 0.5)
            moved = values.copy()
            moved[chain.dof_indices] += rng.uniform(-0.7, 0.7, chain.n_dofs)
            problem = chain_problem(chain, np.zeros(3), use_limits=False)
            system = goal_system(problem, moved, start=values)
            out = system.values[0]
            before, after = forward_kinematics(skeleton, values), forward_kinematics(skeleton, out)
            s = chain.start
            np.testing.assert_allclose(after.rotation_bone_to_world[s],
                                       before.rotation_bone_to_world[s], atol=1e-9)
            np.testing.assert_allclose(after.start_world[s], before.start_world[s], atol=1e-9)
            np.testing.assert_allclose(after.end_world[chain.end],
                                       effector_with_frame_held(chain, moved, values), atol=1e-9)
            np.testing.assert_array_equal(out[chain.dof_indices], moved[chain.dof_indices])
            column = {int(v): j for j, v in enumerate(system.variables)}
            core = system.jacobian[0, :3, [column[int(v)] for v in chain.dof_indices]].T
            numeric = np.array([
                (effector_with_frame_held(chain, _nudged(moved, i, 1e-6), values)
                 - effector_with_frame_held(chain, _nudged(moved, i, -1e-6), values)) / 2e-6
                for i in chain.dof_indices]).T
            assert _relative_error(core, numeric) < TOLERANCE
            checked += 1


def _nudged(values: np.ndarray, index: int, h: float) -> np.ndarray:
    out = values.copy()
    out[index] += h
    return out
