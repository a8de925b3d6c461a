"""Several IK goals at once on CMU 02's full body: ikviewer's goals core against mink (tables).

Run from the repository root (mink, mujoco and a QP solver are the ``bench`` extra; without
them the mink rows are skipped with a note)::

    python benchmarks/bench_goals.py                 # the README table
    python benchmarks/bench_goals.py --problems 10   # a quick look

The problems (``--problems``, seeded): from the rest pose of ``../shared/mocap/02.asf`` (the
built-in skeleton when it is absent), the right hand's tip must reach a point, the left hand's
tip a point *and* its bone a rotation, both feet are pinned where they are (``PinMode.POSE``:
tip and rotation), and a posture (weight 0.1, towards the rest pose) keeps the rest natural.
Every problem is feasible by construction: the targets are the FK of a random pose of the
spine and arms (lowerback .. hands, uniform within the joint limits) with the legs and root
left at rest, so the feet stay where the pins hold them.

Every solution, ikviewer's and mink's, is checked with ikviewer's `forward_kinematics`,
independently of what the solver says: "success" = both hands within epsilon (1e-3 file units)
of their points, the left hand within 0.1 degree of its rotation, both feet within epsilon and
0.1 degree of where they started, and every DOF within its limits. ikviewer runs each of its
methods through ``build_problem`` + ``solve`` (timed: ``solve`` alone, best of ``--repeats``;
``build_problem`` is timed apart); mink runs its standard loop (`peers/mink_goals.py`: one
FrameTask per goal on the MJCF model of `peers/mjcf.py`, whose FK is asserted equal to ours,
a PostureTask, a ConfigurationLimit, ``solve_ik`` + ``integrate_inplace``) with each QP solver
installed. The "dls compiled" rows run dls again with the numba kernels on
(`ikviewer.ik.compiled`; ``--no-compiled`` skips them), and the target line compares them
(posture on) with the fastest mink row. "Δ from rest" is the mean |change| of the moving
rotation DOFs from the posture's reference, degrees: the posture on vs off rows show what the
posture term buys. mink's posture is a cost in the same least-squares problem as the goals,
so it trades goal accuracy for posture: at cost 1e-2 (its row) that trade is far below the
tolerances, and from about 0.1 on no problem gets every goal within 1e-3 (0 of 20 at 0.1, 0.3
and 1 when tried); its "off" row is cost 1e-6.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
BENCH_DIR = Path(__file__).resolve().parent
for entry in (REPO_ROOT, BENCH_DIR):  # run as a script from a checkout, no install needed
    if str(entry) not in sys.path:
        sys.path.insert(0, str(entry))

from ikviewer.formats.asf import read_asf  # noqa: E402
from ikviewer.ik import (  # noqa: E402
    GoalParams,
    MethodName,
    PinGoal,
    PinMode,
    PoseGoal,
    PositionGoal,
    Posture,
    build_problem,
    compiled,
    solve,
)
from ikviewer.kinematics.fk import forward_kinematics  # noqa: E402
from ikviewer.model import Skeleton  # noqa: E402

MOCAP_DIR = REPO_ROOT.parent / "shared" / "mocap"
RANDOM_BONES = ("lowerback", "upperback", "thorax", "lclavicle", "lhumerus", "lradius",
                "lwrist", "lhand", "rclavicle", "rhumerus", "rradius", "rwrist", "rhand")
POSITION_HAND, POSE_HAND, FEET = "rhand", "lhand", ("lfoot", "rfoot")
POSTURE_WEIGHT = 0.1
TARGET_SPEEDUP = 2.5  # issue 19: the default path at least 2.5x faster than mink
AGREE_EPSILONS = 10.0  # issue 19: numpy and compiled tips within 10 x epsilon
COMPILED = "dls compiled"  # the rows of the default solver with the numba kernels on


@dataclass(frozen=True)
class GoalCase:
    """One feasible problem: the start pose and the targets, from a random pose."""

    start: np.ndarray  # (n_dofs,)
    position_hand: np.ndarray  # (3,) the right hand's tip target
    pose_hand: np.ndarray  # (3,) the left hand's tip target
    pose_rotation: np.ndarray  # (3, 3) the left hand's G target


@dataclass
class Stats:
    """One method on every problem."""

    method: str
    posture: str
    reached: np.ndarray  # (n,) FK-checked success
    iterations: np.ndarray
    seconds: np.ndarray
    change_deg: np.ndarray  # (n,) mean |DOF change| from the reference, degrees
    says_reached: np.ndarray  # (n,) what the solver says
    tips: np.ndarray | None = None  # (n, 4, 3) both hands' and feet's tips by FK (ours)

    def row(self) -> str:
        its = self.iterations
        done = its > 0
        us = float(np.median(self.seconds[done] / its[done]) * 1e6) if done.any() else math.nan
        ok = self.reached
        change = f"{np.mean(self.change_deg[ok]):.1f}" if ok.any() else "n/a"
        return (f"| {self.method} | {self.posture} | {ok.size} | {np.mean(ok):.1%} | "
                f"{np.median(its):.0f} / {np.percentile(its, 95):.0f} | {us:.0f} | "
                f"{np.median(self.seconds) * 1e3:.2f} | {change} |")


def make_cases(skeleton: Skeleton, n: int, seed: int) -> list[GoalCase]:
    """`n` feasible problems from random spine-and-arm poses within the limits."""
    rng = np.random.default_rng(seed)
    rest = np.zeros(skeleton.n_dofs)
    indices = np.concatenate([np.arange(*skeleton.dof_slice(skeleton.index(b)).indices(
        skeleton.n_dofs)) for b in RANDOM_BONES if skeleton.has_bone(b)])
    limits = np.clip(skeleton.limits()[indices], -np.pi, np.pi)
    right, left = skeleton.index(POSITION_HAND), skeleton.index(POSE_HAND)
    cases = []
    for _ in range(n):
        pose = rest.copy()
        pose[indices] = rng.uniform(limits[:, 0], limits[:, 1])
        fk = forward_kinematics(skeleton, pose)
        cases.append(GoalCase(rest.copy(), fk.end_world[right].copy(), fk.end_world[left].copy(),
                              fk.rotation_bone_to_world[left].copy()))
    return cases


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle between two rotations, degrees."""
    return math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(a.T @ b) - 1.0) / 2.0))))


def check(skeleton: Skeleton, case: GoalCase, values: np.ndarray, epsilon: float,
          angle_epsilon_deg: float) -> bool:
    """Every goal reached, both feet held, limits kept: by ikviewer's FK alone."""
    fk = forward_kinematics(skeleton, values)
    start = forward_kinematics(skeleton, case.start)
    right, left = skeleton.index(POSITION_HAND), skeleton.index(POSE_HAND)
    ok = np.linalg.norm(fk.end_world[right] - case.position_hand) <= epsilon
    ok &= np.linalg.norm(fk.end_world[left] - case.pose_hand) <= epsilon
    ok &= angle_deg(fk.rotation_bone_to_world[left], case.pose_rotation) <= angle_epsilon_deg
    for foot in FEET:
        i = skeleton.index(foot)
        ok &= np.linalg.norm(fk.end_world[i] - start.end_world[i]) <= epsilon
        ok &= angle_deg(fk.rotation_bone_to_world[i], start.rotation_bone_to_world[i]) \
            <= angle_epsilon_deg
    limits = skeleton.limits()
    ok &= bool(np.all(values >= limits[:, 0] - 1e-9) and np.all(values <= limits[:, 1] + 1e-9))
    return bool(ok)


def goals_of(case: GoalCase) -> list:
    """ikviewer's goals for a case."""
    return [PositionGoal(bone=POSITION_HAND, target_world=case.position_hand),
            PoseGoal(bone=POSE_HAND, target_world=case.pose_hand,
                     rotation_world=case.pose_rotation),
            *(PinGoal(bone=foot, mode=PinMode.POSE) for foot in FEET)]


def change_from(values: np.ndarray, reference: np.ndarray, dofs: np.ndarray) -> float:
    """Mean |values - reference| over `dofs`, degrees."""
    return float(np.degrees(np.mean(np.abs(values[dofs] - reference[dofs]))))


def run_ours(skeleton: Skeleton, cases: list[GoalCase], method: MethodName, posture: bool,
             repeats: int, label: str | None = None) -> tuple[Stats, float, np.ndarray]:
    """ikviewer's goals core on every case; also the median build_problem ms and the moving
    rotation DOFs. `label`: the row's name (default: the method's)."""
    params = GoalParams(method=method)
    reached, iterations, seconds, change, says, tips = [], [], [], [], [], []
    build_seconds = []
    moving = np.zeros(0, dtype=int)
    for case in cases:
        t0 = time.perf_counter()
        problem = build_problem(skeleton, goals_of(case),
                                posture=Posture(weight=POSTURE_WEIGHT, reference="rest")
                                if posture else None)
        build_seconds.append(time.perf_counter() - t0)
        best = math.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            result = solve(problem, case.start, params)
            best = min(best, time.perf_counter() - t0)
        rotation = skeleton.rotation_mask()[problem.moving_dofs]
        moving = np.asarray(problem.moving_dofs)[rotation]
        seconds.append(best)
        iterations.append(result.iterations)
        reached.append(check(skeleton, case, result.values, params.epsilon,
                             params.angle_epsilon_deg))
        says.append(bool(result.reached))
        change.append(change_from(result.values, case.start, moving))
        end = forward_kinematics(skeleton, result.values).end_world
        tips.append(end[[skeleton.index(b) for b in (POSITION_HAND, POSE_HAND, *FEET)]])
    stats = Stats(label or method.value, "on" if posture else "off", np.array(reached),
                  np.array(iterations), np.array(seconds), np.array(change), np.array(says),
                  np.array(tips))
    return stats, float(np.median(build_seconds) * 1e3), moving


def run_mink(skeleton: Skeleton, cases: list[GoalCase], solver: str, posture_cost: float,
             moving: np.ndarray, equivalent, repeats: int) -> Stats:
    """mink's loop on every case (see peers/mink_goals.py)."""
    from peers.mink_goals import FrameGoal, MinkSolver

    params = GoalParams()
    mink_solver = MinkSolver(equivalent, solver=solver, posture_cost=posture_cost)
    reached, iterations, seconds, change, says = [], [], [], [], []
    for case in cases:
        goals = [FrameGoal(POSITION_HAND, position=case.position_hand),
                 FrameGoal(POSE_HAND, position=case.pose_hand, rotation=case.pose_rotation),
                 *(FrameGoal(foot, pin=True) for foot in FEET)]
        best = math.inf
        for _ in range(repeats):
            result = mink_solver.solve(case.start, goals, case.start, params.epsilon,
                                       params.angle_epsilon_deg, params.max_iterations)
            best = min(best, result.seconds)
        seconds.append(best)
        iterations.append(result.iterations)
        reached.append(check(skeleton, case, result.values, params.epsilon,
                             params.angle_epsilon_deg))
        says.append(result.reached)
        change.append(change_from(result.values, case.start, moving))
    label = f"mink ({solver})"
    return Stats(label, f"cost {posture_cost:g}", np.array(reached), np.array(iterations),
                 np.array(seconds), np.array(change), np.array(says))


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the markdown tables; returns 0."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", type=int, default=50)
    parser.add_argument("--seed", type=int, default=2024)
    parser.add_argument("--repeats", type=int, default=2,
                        help="time each solve this many times and keep the fastest")
    parser.add_argument("--no-mink", action="store_true")
    parser.add_argument("--no-compiled", action="store_true",
                        help="skip the dls rows with ikviewer.ik.compiled (numba) on")
    args = parser.parse_args(argv)
    began = time.perf_counter()
    command = "python benchmarks/bench_goals.py" + "".join(f" {a}" for a in (argv or sys.argv[1:]))

    path = MOCAP_DIR / "02.asf"
    if not path.is_file():
        print(f"{path} is absent: the built-in skeleton instead")
        path = REPO_ROOT / "assets" / "default.asf"
    skeleton = read_asf(path)
    cases = make_cases(skeleton, args.problems, args.seed)

    have_mink = not args.no_mink
    solvers: list[str] = []
    if have_mink:
        try:
            import qpsolvers
            from peers.mink_goals import mink_version
            from peers.mjcf import Equivalent
        except ImportError as exc:
            print(f"mink rows skipped ({exc}; pip install '.[bench]')")
            have_mink = False
        else:
            solvers = [s for s in ("daqp", "quadprog") if s in qpsolvers.available_solvers]
            have_mink = bool(solvers)
    print(f"python {platform.python_version()}, numpy {np.__version__}, "
          + (f"{mink_version()}, QP solvers {', '.join(solvers)}, " if have_mink else "")
          + f"{os.cpu_count()} CPUs, load average at start "
          + " ".join(f"{v:.2f}" for v in os.getloadavg()))
    print(f"{path.name}: {skeleton.n_dofs} DOFs; {args.problems} problems (seed {args.seed}); "
          f"{GoalParams()}")
    have_compiled = not args.no_compiled and compiled.load()
    compiled.enable(False)  # (the numpy rows, chosen: the engine's auto choice would not be it)
    if not args.no_compiled:
        print(f"compiled kernels: {compiled.status()}")
    equivalent = None
    if have_mink:
        equivalent = Equivalent.build(skeleton)
        worst = equivalent.check_fk(50, args.seed)
        assert worst <= 1e-9, f"the MuJoCo model differs from ikviewer's FK by {worst}"
        print(f"equivalence: max |MuJoCo FK - ikviewer FK| = {worst:.1e} over 50 random poses "
              "(starts, tips and rotations of every bone; asserted <= 1e-9)")
    print()

    header = ("| solver | posture | problems | success (FK-checked) | median / p95 iterations | "
              "µs / it | median ms / solve | Δ from rest, degrees |")
    lines = [header, "|" + "---|" * 8]
    results: dict[tuple[str, str], Stats] = {}
    build_ms = []
    moving = np.zeros(0, dtype=int)
    for method in MethodName:
        for posture in (True, False):
            if not posture and method is not MethodName.DLS:
                continue
            stats, ms, moving = run_ours(skeleton, cases, method, posture, args.repeats)
            build_ms.append(ms)
            results[(stats.method, stats.posture)] = stats
            lines.append(stats.row())
    ours_label = MethodName.DLS.value
    if have_compiled:  # dls again, with the numba kernels on
        ours_label = COMPILED
        compiled.enable(True)
        try:
            for posture in (True, False):
                stats, ms, moving = run_ours(skeleton, cases, MethodName.DLS, posture,
                                             args.repeats, COMPILED)
                results[(stats.method, stats.posture)] = stats
                lines.append(stats.row())
        finally:
            compiled.enable(False)
    mink_rows: list[Stats] = []
    pairs = [(results[(ours_label, "on")], results[(ours_label, "off")])]
    if have_mink:
        for solver in solvers:
            stats = run_mink(skeleton, cases, solver, 1e-2, moving, equivalent, args.repeats)
            mink_rows.append(stats)
            lines.append(stats.row())
        stats = run_mink(skeleton, cases, solvers[0], 1e-6, moving, equivalent, 1)
        lines.append(stats.row())
        pairs.append((mink_rows[0], stats))
    print("\n".join(lines))
    print()
    print(f"build_problem: median {np.median(build_ms):.2f} ms per problem (not in the solve "
          "times). Δ from rest: over the problems each row solved, mean over the "
          f"{moving.size} moving rotation DOFs of |value - rest|. µs / it = median of solve "
          "time / iterations.")
    for on, off in pairs:
        both = on.reached & off.reached
        if both.any():
            print(f"Posture, on the {int(both.sum())} problems that both rows solved: "
                  f"{on.method} Δ from rest {np.mean(on.change_deg[both]):.2f} degrees with "
                  f"posture {on.posture} vs {np.mean(off.change_deg[both]):.2f} with "
                  f"{off.posture} ({np.mean(on.change_deg[both] < off.change_deg[both]):.0%} "
                  "of them lower).")
    for stats in results.values():
        disagree = int(np.sum(stats.says_reached != stats.reached))
        if disagree:
            print(f"note: {stats.method} (posture {stats.posture}) said reached/not reached "
                  f"differently from the FK check on {disagree} problems")
    if have_compiled:  # numpy and compiled on the same problems, by FK
        epsilon = GoalParams().epsilon
        for posture in ("on", "off"):
            plain, fast = results[(MethodName.DLS.value, posture)], results[(COMPILED, posture)]
            gap = float(np.max(np.linalg.norm(plain.tips - fast.tips, axis=-1)))
            same = int(np.sum(plain.reached == fast.reached))
            print(f"numpy vs compiled (posture {posture}): largest tip gap {gap:.2e} units "
                  f"over {plain.tips.shape[0]} problems x 4 goals, same verdict on {same}: "
                  f"{'ok' if gap <= AGREE_EPSILONS * epsilon else 'MISSED'} (<= "
                  f"{AGREE_EPSILONS:g} x epsilon = {AGREE_EPSILONS * epsilon:g})")
    ours = results[(ours_label, "on")]
    if mink_rows:
        best = min(mink_rows, key=lambda s: float(np.median(s.seconds)))
        speedup = float(np.median(best.seconds) / np.median(ours.seconds))
        ok = speedup >= TARGET_SPEEDUP and np.mean(ours.reached) >= np.mean(best.reached)
        print(f"Target: {ours.method} {np.median(ours.seconds) * 1e3:.2f} ms, "
              f"{np.mean(ours.reached):.1%} "
              f"vs {best.method} {np.median(best.seconds) * 1e3:.2f} ms, "
              f"{np.mean(best.reached):.1%}: {speedup:.1f}x faster "
              f"({'ok' if ok else 'MISSED'}: >= {TARGET_SPEEDUP}x at a success rate no lower)")
    print()
    print(f"command: {command}   ({time.perf_counter() - began:.0f} s, load average at end "
          + " ".join(f"{v:.2f}" for v in os.getloadavg()) + ")")
    return 0


if __name__ == "__main__":
    sys.exit(main())
