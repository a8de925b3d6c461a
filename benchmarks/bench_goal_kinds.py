"""Pole, aim and centre-of-mass goals on CMU 02: success and ms per solve, and a pole sweep.

Run from the repository root: ``python benchmarks/bench_goal_kinds.py [--problems N]``
(needs ../shared/mocap/02.asf). Feasible problems, built from random poses within the limits
and solved from the rest pose with `solve` (defaults, a restart after a stall):

- **pole**: the right foot's tip (rfoot) at its place in a random leg pose, and a pole point
  on the knee's bend direction there (rtibia);
- **aim**: the head aiming at a point three bone lengths along its direction in a random
  neck-and-spine pose;
- **com**: both feet pinned (pose) and the centre of mass, along x and z, where a random
  pose of the spine and arms (legs and root as at rest) puts it.

Each is solved with the numpy engine and with the compiled one asked for (the engine column
says which ran; the compiled kernels have the three kinds, `ik/compiled/goal_rows.py`).
Then the **sweep**: a foot goal and
a pole point turned 180 degrees about the hip-ankle line in 1-degree steps, solved frame to
frame with a warm `Stepper` (10 iterations a frame, no restart, as the viewer does), limits off
(the swivel free to follow) and on (CMU 02's hip stops it short of 180); it prints the largest
frame-to-frame change of the knee's swivel (by FK), where it ends and how far it lags.
Timings are noisy on a shared machine: repeat and report ranges.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from ikviewer.formats.asf import read_asf  # noqa: E402
from ikviewer.ik import (  # noqa: E402
    AimGoal,
    ComGoal,
    GoalParams,
    PinGoal,
    PoleGoal,
    PositionGoal,
    Stepper,
    build_problem,
    compiled,
    solve,
)
from ikviewer.ik.goals.com import bone_masses, centre_of_mass  # noqa: E402
from ikviewer.kinematics.fk import forward_kinematics  # noqa: E402

MOCAP = REPO.parent / "shared" / "mocap" / "02.asf"
LEG = ("rfemur", "rtibia", "rfoot")
NECK = ("lowerback", "upperback", "thorax", "lowerneck", "upperneck", "head")
UPPER = ("lowerback", "upperback", "thorax", "lclavicle", "lhumerus", "lradius",
         "rclavicle", "rhumerus", "rradius")


def _random_pose(skeleton, bones, rng) -> np.ndarray:
    values = np.zeros(skeleton.n_dofs)
    limits = np.clip(skeleton.limits(), -np.pi, np.pi)
    for name in bones:
        dofs = np.arange(*skeleton.dof_slice(skeleton.index(name)).indices(skeleton.n_dofs))
        values[dofs] = rng.uniform(limits[dofs, 0], limits[dofs, 1])
    return values


def problems(skeleton, kind: str, count: int, seed: int) -> list:
    rng = np.random.default_rng(seed)
    masses = bone_masses(skeleton)
    out = []
    for _ in range(count):
        if kind == "pole":
            fk = forward_kinematics(skeleton, _random_pose(skeleton, LEG, rng))
            b = skeleton.index("rtibia")
            hip, knee, ankle = (fk.start_world[skeleton.bones[b].parent], fk.start_world[b],
                                fk.end_world[b])
            line = (ankle - hip) / np.linalg.norm(ankle - hip)
            bend = (knee - hip) - np.dot(knee - hip, line) * line
            if np.linalg.norm(bend) < 1e-3:  # (a straight leg has no bend to point at)
                continue
            goals = [PositionGoal("rfoot", fk.end_world[skeleton.index("rfoot")].copy()),
                     PoleGoal("rtibia", knee + 4.0 * bend / np.linalg.norm(bend))]
        elif kind == "aim":
            fk = forward_kinematics(skeleton, _random_pose(skeleton, NECK, rng))
            b = skeleton.index("head")
            direction = fk.rotation_bone_to_world[b] @ skeleton.bones[b].direction
            goals = [AimGoal("head", fk.start_world[b] + 3.0 * skeleton.bones[b].length
                             * direction)]
        else:
            fk = forward_kinematics(skeleton, _random_pose(skeleton, UPPER, rng))
            goals = [PinGoal("lfoot", "pose"), PinGoal("rfoot", "pose"),
                     ComGoal(centre_of_mass(fk.start_world, fk.end_world, masses), "xz")]
        out.append(build_problem(skeleton, goals))
    return out


def run(skeleton, cases: list, compiled_on: bool) -> tuple[int, float, str]:
    compiled.enable(compiled_on)
    rest = np.zeros(skeleton.n_dofs)
    params = GoalParams()
    label = Stepper(cases[0], params).engine_label()
    reached, times = 0, []
    for problem in cases:
        began = time.perf_counter()
        result = solve(problem, rest, params)
        times.append(time.perf_counter() - began)
        reached += result.reached
    compiled.enable(False)
    return reached, 1000.0 * float(np.median(times)), label


def swivel_deg(skeleton, values, pole) -> float:
    fk = forward_kinematics(skeleton, values)
    b = skeleton.index("rtibia")
    hip, knee, ankle = fk.start_world[skeleton.bones[b].parent], fk.start_world[b], \
        fk.end_world[b]
    line = (ankle - hip) / np.linalg.norm(ankle - hip)

    def across(p):
        v = (p - hip) - np.dot(p - hip, line) * line
        return v / np.linalg.norm(v)

    bend, toward = across(knee), across(pole)
    return math.degrees(math.atan2(np.dot(np.cross(bend, toward), line), np.dot(bend, toward)))


def sweep(skeleton, use_limits: bool) -> tuple[float, float, float]:
    """(largest frame-to-frame swivel change, final swivel from the start pole, worst
    distance from the pole during the sweep), degrees."""
    values = np.zeros(skeleton.n_dofs)
    values[skeleton.dof_start[skeleton.index("rtibia")]] = math.radians(50.0)
    fk = forward_kinematics(skeleton, values)
    b = skeleton.index("rtibia")
    hip, knee, ankle = fk.start_world[skeleton.bones[b].parent], fk.start_world[b], \
        fk.end_world[b]
    line = (ankle - hip) / np.linalg.norm(ankle - hip)
    offset = (knee - hip) - np.dot(knee - hip, line) * line
    middle = hip + np.dot(knee - hip, line) * line
    side = np.cross(line, offset)
    first = middle + 2.0 * offset
    problem = build_problem(skeleton, [PositionGoal("rtibia", ankle), PoleGoal("rtibia", first)],
                            use_limits=use_limits)
    stepper = Stepper(problem, GoalParams(restart_on_stall=False, use_limits=use_limits))
    swivels, worst = [], 0.0
    for degrees in np.arange(0.0, 180.5, 1.0):
        turn = math.radians(degrees)
        pole = middle + 2.0 * (math.cos(turn) * offset + math.sin(turn) * side)
        stepper.retarget(1, pole)
        values = stepper.iterate(values, 10).values
        swivels.append(swivel_deg(skeleton, values, first))
        worst = max(worst, abs(swivel_deg(skeleton, values, pole)))
    steps = np.degrees(np.abs(np.diff(np.unwrap(np.radians(swivels)))))
    return float(steps.max()), float(swivels[-1]), worst


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", type=int, default=100)
    parser.add_argument("--seed", type=int, default=20)
    args = parser.parse_args(argv)
    if not MOCAP.is_file():
        print(f"needs {MOCAP}")
        return 1
    skeleton = read_asf(MOCAP)
    have_compiled = compiled.load()
    print("\n| goal kind | problems | engine | reached | ms per solve (median) |")
    print("|---|---|---|---|---|")
    for kind in ("pole", "aim", "com"):
        cases = problems(skeleton, kind, args.problems, args.seed)
        for on in ((False, True) if have_compiled else (False,)):
            reached, ms, label = run(skeleton, cases, on)
            asked = "compiled asked: " if on else ""
            print(f"| {kind} | {len(cases)} | {asked}{label} | {reached} | {ms:.2f} |")
    for use_limits in (False, True):
        step, final, worst = sweep(skeleton, use_limits)
        limits = "on" if use_limits else "off"
        print(f"\npole sweep, 180 degrees in 1-degree frames, limits {limits}: largest "
              f"frame-to-frame swivel change {step:.2f} deg, final swivel from the "
              f"first pole {final:.1f} deg, worst angle from the pole {worst:.3f} deg")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
