"""The chain API on the goals core against the pre-goals chain solver: tests/data/
legacy_chain_results.json (recorded by tests/data/make_legacy_chain_results.py with the old
solver, seeded reachable targets on ancestor and through chains of the built-in skeleton)."""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from ik_testing import DEFAULT_ASF

from ikviewer.formats import load
from ikviewer.ik import IKSolver, SolverParams, build_chain
from ikviewer.kinematics.fk import forward_kinematics

RECORDS = json.loads((Path(__file__).resolve().parent / "data" /
                      "legacy_chain_results.json").read_text())
SOLVERS = sorted({r["solver"] for r in RECORDS})


@cache
def _solved() -> tuple:
    """(record, values now, effector now by plain FK) for every record, solved again."""
    skeleton = load(DEFAULT_ASF).skeleton
    out = []
    for record in RECORDS:
        chain = build_chain(skeleton, record["start"], record["end"])
        result = IKSolver(chain, SolverParams(solver=record["solver"])).solve(
            np.zeros(skeleton.n_dofs), np.array(record["target"]))
        tip = forward_kinematics(skeleton, result.values).end_world[chain.end]
        out.append((record, result, tip))
    return tuple(out)


@pytest.mark.parametrize("solver", SOLVERS)
def test_every_recorded_target_is_reached_again(solver):
    """Every target the old solver reached (all 125) is reached again by the same method,
    the effector within epsilon of it by plain FK, and only the chain's DOFs (and for a
    through chain the root's) changed."""
    skeleton = load(DEFAULT_ASF).skeleton
    epsilon = SolverParams().epsilon
    checked = 0
    for record, result, tip in _solved():
        if record["solver"] != solver:
            continue
        assert record["reached"]
        assert result.reached, record
        assert np.linalg.norm(tip - np.array(record["target"])) <= epsilon, record
        chain = build_chain(skeleton, record["start"], record["end"])
        moved = np.zeros(skeleton.n_dofs, dtype=bool)
        moved[chain.dof_indices] = True
        if chain.through_ancestor:
            moved[skeleton.dof_slice(0)] = True
        assert not result.values[~moved].any()
        checked += 1
    assert checked >= 15


def _value_differences(solvers: tuple[str, ...]) -> np.ndarray:
    return np.array([np.abs(result.values - np.array(record["values"])).max()
                     for record, result, _ in _solved() if record["solver"] in solvers])


def test_dls_and_pinv_values_stay_near_the_recorded_ones():
    """DLS and pinv end on the recorded values: at most 1.3 rad apart anywhere (measured
    1.262 rad, rfemur -> rtoes with pinv), and at least 48 of the 80 records equal to 1e-9
    (measured 50: every through chain, and the ancestor-chain solves that never clamp at a
    limit)."""
    differences = _value_differences(("dls", "pinv"))
    assert differences.size == 80
    assert differences.max() <= 1.3
    assert np.count_nonzero(differences <= 1e-9) >= 48


def test_dls_and_pinv_values_are_the_recorded_ones():
    """DLS and pinv take the old solver's path: every record's values within 0.03 rad of the
    recorded ones (0.022 measured when the driver always re-solves after clamping, as the old
    solver did)."""
    assert _value_differences(("dls", "pinv")).max() <= 0.03
