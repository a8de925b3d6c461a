"""Peer IK libraries set up on ikviewer's skeletons for the benchmarks (not in the package)."""

from __future__ import annotations

import numpy as np

from ikviewer.kinematics.fk import forward_kinematics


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
