"""The benchmarks' MuJoCo model of a skeleton (benchmarks/peers/mjcf.py) has ikviewer's FK."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from ik_testing import DEFAULT_ASF, REPO_ROOT, random_skeleton

from ikviewer.formats.asf import read_asf
from ikviewer.formats.bvh import read_bvh
from ikviewer.kinematics.fk import forward_kinematics
from ikviewer.model import Skeleton

mujoco = pytest.importorskip("mujoco", reason="mujoco is not installed (the bench extra)")
sys.path.insert(0, str(REPO_ROOT / "benchmarks"))
from peers.mjcf import Equivalent, matrix_to_quat, skeleton_to_mjcf  # noqa: E402


def _check(skeleton: Skeleton, seed: int) -> None:
    equivalent = Equivalent.build(skeleton)
    assert equivalent.model.nq == skeleton.n_dofs
    assert sorted(equivalent.qpos_index) == list(range(skeleton.n_dofs))
    assert equivalent.check_fk(n_poses=20, seed=seed) <= 1e-9


def test_default_skeleton_fk_matches() -> None:
    """Sites of the built-in skeleton's MuJoCo model sit at our starts and tips, with our G."""
    _check(read_asf(DEFAULT_ASF), 1)


@pytest.mark.parametrize("seed", range(6))
def test_random_skeletons_fk_matches(seed: int) -> None:
    """Random axis frames, DOF subsets, rotation orders, translation DOFs and BVH offsets."""
    rng = np.random.default_rng(seed)
    skeleton = random_skeleton(rng, n_bones=12, translations=True, asf_like=seed % 2 == 0)
    _check(skeleton, seed)


def test_cmu_asf_fk_matches(mocap) -> None:
    """CMU subject 02 (non-zero axis frames, bones without DOFs)."""
    _check(read_asf(mocap.file("02.asf")), 2)


@pytest.mark.parametrize("name", ["131_01.bvh", "test_mocapbank.bvh"])
def test_bvh_fk_matches(mocap, name: str) -> None:
    """BVH skeletons (position channels on the root, ZXY and ZYX orders, End Sites)."""
    _check(read_bvh(mocap.file(name)).skeleton, 3)


def test_one_pose_by_hand() -> None:
    """One pose of the default skeleton: the right hand's tip and G from MuJoCo equal ours."""
    skeleton = read_asf(DEFAULT_ASF)
    equivalent = Equivalent.build(skeleton)
    values = np.zeros(skeleton.n_dofs)
    values[skeleton.dof_slice(skeleton.index("rhumerus"))] = np.radians([30.0, -20.0, 45.0])
    values[skeleton.dof_slice(skeleton.index("rradius"))] = np.radians([60.0])
    _, end, rotation = equivalent.fk(values)
    ours = forward_kinematics(skeleton, values)
    hand = skeleton.index("rhand")
    np.testing.assert_allclose(end[hand], ours.end_world[hand], atol=1e-9)
    np.testing.assert_allclose(rotation[hand], ours.rotation_bone_to_world[hand], atol=1e-12)
    # the pose moved the hand: a model that ignored the joints would fail here
    rest = forward_kinematics(skeleton, np.zeros(skeleton.n_dofs)).end_world[hand]
    assert np.linalg.norm(end[hand] - rest) > 1.0


def test_limits_become_joint_ranges() -> None:
    """Each finitely limited DOF is a limited joint with our range; free ones are unlimited."""
    skeleton = read_asf(DEFAULT_ASF)
    equivalent = Equivalent.build(skeleton)
    model = equivalent.model
    limits = skeleton.limits()
    for value_index, qpos in enumerate(equivalent.qpos_index):
        joint = int(np.nonzero(model.jnt_qposadr == qpos)[0][0])
        finite = bool(np.isfinite(limits[value_index]).all())
        assert bool(model.jnt_limited[joint]) == finite
        if finite:
            np.testing.assert_allclose(model.jnt_range[joint], limits[value_index])
    assert "range=" not in skeleton_to_mjcf(skeleton, use_limits=False)


def test_matrix_to_quat_round_trip() -> None:
    """The quaternion of a rotation rebuilds it (MuJoCo's own conversion), near 180° too."""
    rng = np.random.default_rng(5)
    for k in range(50):
        q = rng.normal(size=4)
        if k % 5 == 0:
            q[0] = 0.0  # a half turn: trace -1, the branch on the largest diagonal entry
        q /= np.linalg.norm(q)
        matrix = np.zeros(9)
        mujoco.mju_quat2Mat(matrix, q)
        back = matrix_to_quat(matrix.reshape(3, 3))
        again = np.zeros(9)
        mujoco.mju_quat2Mat(again, back)
        np.testing.assert_allclose(again, matrix, atol=1e-12)
