"""The benchmarks' Pinocchio chain model (benchmarks/peers/pinocchio_chain.py) has our FK."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from ik_testing import DEFAULT_ASF, REPO_ROOT

from ikviewer.formats.asf import read_asf
from ikviewer.ik import build_chain
from ikviewer.kinematics.fk import forward_kinematics

pytest.importorskip("pinocchio", reason="pinocchio is not installed (the bench extra)")
sys.path.insert(0, str(REPO_ROOT / "benchmarks"))
from peers.pinocchio_chain import PinocchioChain, clik  # noqa: E402


@pytest.mark.parametrize("start", ["thorax", "lowerback", "root"])
def test_chain_tip_matches_our_fk(start: str) -> None:
    """The tip frame follows our FK, with the rest of the body in a non-rest base pose."""
    skeleton = read_asf(DEFAULT_ASF)
    chain = build_chain(skeleton, start=start, end="rhand")
    base = np.random.default_rng(4).uniform(-0.5, 0.5, skeleton.n_dofs)
    model = PinocchioChain.build(chain, base)
    assert model.model.nq == chain.n_dofs
    assert model.check_fk(n_poses=20, seed=1) <= 1e-9


def test_cmu_chain_tip_matches_our_fk(mocap) -> None:
    """CMU 02's axis frames and DOF subsets."""
    skeleton = read_asf(mocap.file("02.asf"))
    model = PinocchioChain.build(build_chain(skeleton, start="lowerback", end="rhand"),
                                 np.zeros(skeleton.n_dofs))
    assert model.check_fk(n_poses=20, seed=2) <= 1e-9


def test_clik_reaches_a_reachable_target_within_limits() -> None:
    """The CLIK loop reaches an FK-made target; its pose keeps the limits (checked by our FK)."""
    skeleton = read_asf(DEFAULT_ASF)
    chain = build_chain(skeleton, start="thorax", end="rhand")
    rest = np.zeros(skeleton.n_dofs)
    model = PinocchioChain.build(chain, rest)
    limits = skeleton.limits()[chain.dof_indices]
    pose = rest.copy()
    pose[chain.dof_indices] = 0.5 * (limits[:, 0] + limits[:, 1]) * 0.9
    target = forward_kinematics(skeleton, pose).end_world[chain.end]
    result = clik(model, model.model.createData(), model.to_q(rest), target)
    values = model.to_values(result.q)
    assert np.linalg.norm(forward_kinematics(skeleton, values).end_world[chain.end]
                          - target) <= 1e-3
    q = values[chain.dof_indices]
    assert np.all(q >= limits[:, 0] - 1e-12) and np.all(q <= limits[:, 1] + 1e-12)
