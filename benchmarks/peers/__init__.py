"""Peer IK libraries set up on ikviewer's skeletons for the benchmarks (not in the package)."""

from __future__ import annotations

import numpy as np

from ikviewer.kinematics.fk import forward_kinematics


class ChainValues:
    """The mapping between a peer's configuration q and ikviewer's values, for a peer chain
    dataclass with ``dof_index`` ((nq,) the flat ikviewer value index of each q entry) and
    ``base_values`` ((n_dofs,) the pose outside the chain)."""

    def to_q(self, values: np.ndarray) -> np.ndarray:
        """(nq,) configuration of ikviewer `values`."""
        return np.asarray(values, dtype=float)[self.dof_index].copy()

    def to_values(self, q: np.ndarray) -> np.ndarray:
        """(n_dofs,) ikviewer values: the base values with the chain's DOFs from `q`."""
        values = self.base_values.copy()
        values[self.dof_index] = q
        return values


def chain_tip_gap(peer, data, n_poses: int, seed: int) -> float:
    """Max |peer tip - ikviewer tip| over random chain poses (angles in +-pi). `peer` has
    ``model.nq``, ``chain``, ``to_values(q)`` and ``tip(q, data)``; `data` is its scratch."""
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(n_poses):
        q = rng.uniform(-np.pi, np.pi, peer.model.nq)
        ours = forward_kinematics(peer.chain.skeleton, peer.to_values(q)).end_world
        worst = max(worst, float(np.abs(peer.tip(q, data) - ours[peer.chain.end]).max()))
    return worst
