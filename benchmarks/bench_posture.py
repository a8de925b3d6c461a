"""The "plank": what the posture term is for, on the chain issue 7 found contorting (tables).

Run from the repository root::

    python benchmarks/bench_posture.py

The built-in skeleton at rest, the chain lfoot -> rfingers through the common ancestor (the
left foot's frame held, the root free) and three targets: two near the hips, where a plain
solve tips the whole body sideways like a plank to bring the right hand down, and one in
front of the right hand. Each is solved with no posture and with posture weight 0.1 and 0.3
towards the rest pose (`build_problem` with the chain's goals, moving DOFs and reach). Printed
per solve: reached, iterations, the mean and largest change of a rotation DOF from rest
(degrees), and the root's tilt (the angle between its y axis and the world's, degrees).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:  # run as a script from a checkout, no install needed
    sys.path.insert(0, str(REPO_ROOT))

from ikviewer.formats import load  # noqa: E402
from ikviewer.ik import Posture, build_chain, build_problem, chain_problem, solve  # noqa: E402
from ikviewer.kinematics.fk import forward_kinematics  # noqa: E402


def main() -> int:
    """Print the table; returns 0."""
    skeleton = load(REPO_ROOT / "assets" / "default.asf").skeleton
    rest = np.zeros(skeleton.n_dofs)
    fk = forward_kinematics(skeleton, rest)
    hip = fk.start_world[skeleton.index("lowerback")]
    hand = fk.end_world[skeleton.index("rfingers")]
    chain = build_chain(skeleton, "lfoot", "rfingers")
    rotations = skeleton.rotation_mask()
    print("| target | posture | reached | iterations | mean / max change from rest, degrees "
          "| root tilt, degrees |")
    print("|---|---|---|---|---|---|")
    for label, target in (("hips + (3, 0, 4)", hip + [3.0, 0.0, 4.0]),
                          ("hips + (-2, -3, 5)", hip + [-2.0, -3.0, 5.0]),
                          ("hand + (0, -8, 6)", hand + [0.0, -8.0, 6.0])):
        base = chain_problem(chain, target)
        for weight in (None, 0.1, 0.3):
            problem = build_problem(skeleton, base.goals, root="free",
                                    posture=None if weight is None else Posture(weight),
                                    moving_dofs=base.moving_dofs,
                                    length_scale=base.length_scale)
            result = solve(problem, rest)
            change = np.degrees(np.abs(result.values - rest)[rotations])
            up = forward_kinematics(skeleton, result.values).rotation_bone_to_world[0][1, 1]
            tilt = math.degrees(math.acos(max(-1.0, min(1.0, float(up)))))
            print(f"| {label} | {'off' if weight is None else weight} | {result.reached} | "
                  f"{result.iterations} | {change.mean():.1f} / {change.max():.1f} | "
                  f"{tilt:.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
