"""The benchmarks' Blender bridge (benchmarks/peers/blender_ik.py): pose conversions, and the
legacy IK run in Blender where it is installed."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from ik_testing import REPO_ROOT

from ikviewer.formats.bvh import read_bvh
from ikviewer.ik import build_chain
from ikviewer.kinematics.fk import forward_kinematics

sys.path.insert(0, str(REPO_ROOT / "benchmarks"))
from peers.blender_ik import (  # noqa: E402
    blender_executable,
    local_rotations,
    solve_in_blender,
    values_from_world_rotations,
)


def test_world_rotations_back_to_values(mocap) -> None:
    """G of every arm joint read back into values gives the same FK (any Euler branch)."""
    skeleton = read_bvh(mocap.file("131_01.bvh")).skeleton
    chain = build_chain(skeleton, start="RightCollar", end="rhand")
    rng = np.random.default_rng(3)
    rest = np.zeros(skeleton.n_dofs)
    names = [skeleton.bones[i].name for i in chain.bone_indices]
    for _ in range(10):
        values = rest.copy()
        values[chain.dof_indices] = rng.uniform(-np.pi, np.pi, chain.n_dofs)
        fk = forward_kinematics(skeleton, values)
        world = {n: fk.rotation_bone_to_world[skeleton.index(n)].tolist() for n in names}
        back = values_from_world_rotations(skeleton, rest, world, names)
        again = forward_kinematics(skeleton, back)
        np.testing.assert_allclose(again.end_world, fk.end_world, atol=1e-9)
        np.testing.assert_allclose(again.rotation_bone_to_world, fk.rotation_bone_to_world,
                                   atol=1e-9)


def test_local_rotations_compose_to_world(mocap) -> None:
    """The local rotations handed to Blender multiply down the tree to our G."""
    skeleton = read_bvh(mocap.file("131_01.bvh")).skeleton
    values = np.random.default_rng(4).uniform(-np.pi, np.pi, skeleton.n_dofs)
    rotations, translation = local_rotations(skeleton, values)
    fk = forward_kinematics(skeleton, values)
    world = {}
    for bone in skeleton.bones:
        parent = world[bone.parent] if bone.parent >= 0 else np.eye(3)
        local = np.array(rotations[bone.name]) if bone.name in rotations else np.eye(3)
        world[bone.index] = parent @ local
        np.testing.assert_allclose(world[bone.index], fk.rotation_bone_to_world[bone.index],
                                   atol=1e-12)
    np.testing.assert_allclose(translation, values[:3])


@pytest.mark.slow
def test_blender_legacy_ik_reaches_and_agrees(mocap) -> None:
    """Blender's FK of set poses equals ours, and its IK answers check out with our FK."""
    if blender_executable() is None:
        pytest.skip("blender is not installed (apt-get install blender)")
    path = mocap.file("131_01.bvh")
    skeleton = read_bvh(path).skeleton
    chain = build_chain(skeleton, start="RightCollar", end="rhand")
    rng = np.random.default_rng(5)
    rest = np.zeros(skeleton.n_dofs)
    poses = np.tile(rest, (4, 1))
    poses[:, chain.dof_indices] = rng.uniform(-1.0, 1.0, (4, chain.n_dofs))
    targets = [forward_kinematics(skeleton, p).end_world[chain.end].tolist() for p in poses]
    check = poses[0] + np.where(skeleton.rotation_mask(), 0.3, 2.0)
    out = solve_in_blender(path, "rhand", len(chain.bone_indices), targets,
                           [local_rotations(skeleton, check)], repeats=1)
    ours = forward_kinematics(skeleton, check).start_world
    worst = max(float(np.abs(np.array(head) - ours[skeleton.index(name)]).max())
                for name, head in out["check_heads"][0].items())
    assert worst <= 1e-4
    names = [skeleton.bones[i].name for i in chain.bone_indices]
    for target, solve in zip(targets, out["solves"], strict=True):
        values = values_from_world_rotations(skeleton, rest, solve["world_rotations"], names)
        tip = forward_kinematics(skeleton, values).end_world[chain.end]
        # Blender's own effector and ours of its pose agree; the legacy solver ends near 1e-3
        assert np.linalg.norm(tip - np.array(solve["effector"])) <= 1e-4
        assert np.linalg.norm(tip - np.array(target)) <= 1e-2
