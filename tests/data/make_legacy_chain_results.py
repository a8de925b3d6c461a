"""Regenerate legacy_chain_results.json: the chain solver's results before the goals core.

Run once with the pre-goals code (commit 38ce624): for seeded reachable targets (the effector
of random poses within the limits) on ancestor and through chains of the built-in skeleton it
records whether each target was reached, the iterations and the final values. The goals-core
tests compare today's adapter against these recorded results (same success, same effector to
within epsilon, close values), so a change of behaviour in the old chain API shows up.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ikviewer.formats import load
from ikviewer.ik import IKSolver, SolverParams, build_chain
from ikviewer.kinematics.fk import forward_kinematics

HERE = Path(__file__).resolve().parent
CHAINS = [("rclavicle", "rhand"), ("lowerback", "rhand"), ("root", "lhand"),
          ("rfemur", "rtoes"), ("lfoot", "rhand")]
SOLVERS = ["dls", "pinv", "sdls", "ccd", "transpose"]


def main() -> None:
    skeleton = load(HERE.parents[1] / "assets" / "default.asf").skeleton
    rng = np.random.default_rng(20261215)
    limits = skeleton.limits()
    records = []
    for start, end in CHAINS:
        chain = build_chain(skeleton, start, end)
        lo, hi = limits[chain.dof_indices].T
        lo, hi = np.maximum(lo, -1.5), np.minimum(hi, 1.5)
        for k in range(8):
            values = np.zeros(skeleton.n_dofs)
            values[chain.dof_indices] = rng.uniform(lo, hi)
            target = forward_kinematics(skeleton, values).end_world[chain.end]
            for solver in SOLVERS:
                if solver not in ("dls", "pinv") and k >= 3:
                    continue
                result = IKSolver(chain, SolverParams(solver=solver)).solve(
                    np.zeros(skeleton.n_dofs), target)
                records.append({"start": start, "end": end, "solver": solver,
                                "target": target.tolist(), "reached": result.reached,
                                "iterations": result.iterations, "distance": result.distance,
                                "values": result.values.tolist()})
    (HERE / "legacy_chain_results.json").write_text(json.dumps(records, indent=0) + "\n")


if __name__ == "__main__":
    main()
