"""Compare `derive` on the walk between this checkout and another source tree; prints a table.

Run: ``python benchmarks/compare_edit.py --against DIR`` where DIR holds another ikviewer
source tree (e.g. ``git archive <commit> | tar -x -C DIR``; its compiled kernels are loaded
from, or compiled into, its own numba cache). Each tree computes the same edits of
07_05-walk in a child process and saves what they give; then, per edit, the largest
difference of the edited values (bit-identical when 0), of the plants' drifts and the keys'
errors, and whether the reports agree (reached keys, held plants, solved rows).

The edits: the issue's command (both feet's detected plants, epsilon as the command chooses
it) on the default engine and on numpy; bench_edit's (the plants and a right-hand key at frame
200 +-60, the key's targets faded); the same key as a pose fade; and the plants solved with
every row started from the original (``from_key=False``). A script, not a test: a speed-up
that changes the results shows here before it lands.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
MOCAP = REPO.parent / "shared" / "mocap"
CASES = ("plants", "plants-numpy", "plants+key", "plants+pose-key", "plants-from-original")


def dump(out: str) -> None:
    """Compute every case with the ikviewer on sys.path and save them to `out` (.npz)."""
    from ikviewer.commands.edit import default_epsilon  # noqa: PLC0415
    from ikviewer.edit.data import Edit, Key, KeyGoal  # noqa: PLC0415
    from ikviewer.edit.derive import DeriveParams, derive  # noqa: PLC0415
    from ikviewer.edit.plants import DetectParams, detect  # noqa: PLC0415
    from ikviewer.formats.clips import Clip  # noqa: PLC0415
    from ikviewer.ik import GoalParams, compiled  # noqa: PLC0415
    from ikviewer.ik.compiled import choice  # noqa: PLC0415
    from ikviewer.kinematics.figure import measure_figure  # noqa: PLC0415
    from ikviewer.kinematics.fk import forward_kinematics_batch  # noqa: PLC0415

    engine = choice.decide("auto", 1e9, lambda text: print(f"note: {text}", file=sys.stderr))
    clip = Clip.open(MOCAP / "07-walk.asf", MOCAP / "07_05-walk.amc")
    figure = measure_figure(clip.skeleton, clip.original)
    plants = detect(clip, ["lfoot", "rfoot"], DetectParams(), figure=figure).plants
    params = DeriveParams(GoalParams(epsilon=default_epsilon(figure)))
    fk = forward_kinematics_batch(clip.skeleton, clip.original)
    tip = fk.end_world[clip.index(200), clip.skeleton.index("rhand")]
    goal = KeyGoal("rhand", position=tuple(float(v) for v in tip + np.array([2.0, 2.0, 1.0])))
    edits = {
        "plants": (Edit((), plants), params),
        "plants+key": (Edit((Key(200, 60, 60, (goal,)),), plants), params),
        "plants+pose-key": (Edit((Key(200, 60, 60, (goal,), fade="pose"),), plants), params),
        "plants-from-original": (Edit((), plants), DeriveParams(params.ik, from_key=False)),
    }
    saved: dict[str, np.ndarray] = {"engine": np.array(engine)}
    for name, (edit, case_params) in [*edits.items(), ("plants-numpy", edits["plants"])]:
        if name == "plants-numpy":
            compiled.enable(False)
        derived = derive(clip, edit, case_params)
        saved[f"{name}/values"] = derived.values
        saved[f"{name}/solved_rows"] = derived.solved_rows
        saved[f"{name}/drift"] = np.array([p.max_drift for p in derived.plants])
        saved[f"{name}/key_errors"] = np.array(
            [np.nan if g.position_error is None else g.position_error
             for k in derived.keys for g in k.goals])
        saved[f"{name}/reached"] = np.array([k.reached for k in derived.keys], dtype=bool)
        saved[f"{name}/held"] = saved[f"{name}/drift"] <= case_params.ik.epsilon
    np.savez(out, **saved)


def _run_dump(tree: Path, out: Path) -> dict[str, np.ndarray]:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    env.pop("IKVIEWER_COMPILED", None)
    done = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--dump", str(out)],
                          env=env, capture_output=True, text=True, check=False, cwd=tree)
    if done.returncode != 0:
        raise RuntimeError(f"the dump in {tree} failed:\n{done.stderr.strip()}")
    with np.load(out) as data:
        return dict(data)


def _largest(a: np.ndarray, b: np.ndarray) -> float:
    if a.shape != b.shape:
        return float("inf")
    if a.size == 0:
        return 0.0
    both_nan = np.isnan(a) & np.isnan(b)
    return float(np.where(both_nan, 0.0, np.abs(a - b)).max())


def main() -> int:
    """Dump in both trees, compare, print; exit 1 when a report differs or values differ by
    more than --tolerance."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", type=Path, help="the other source tree")
    parser.add_argument("--tolerance", type=float, default=1e-12,
                        help="largest difference of the edited values accepted")
    parser.add_argument("--dump", help=argparse.SUPPRESS)  # (the child's work)
    args = parser.parse_args()
    if args.dump:
        dump(args.dump)
        return 0
    if args.against is None:
        parser.error("give --against DIR")
    if not (MOCAP / "07_05-walk.amc").is_file():
        print(f"needs {MOCAP / '07_05-walk.amc'}")
        return 1
    with tempfile.TemporaryDirectory() as tmp:
        here = _run_dump(REPO, Path(tmp) / "here.npz")
        there = _run_dump(args.against.resolve(), Path(tmp) / "there.npz")
    print(f"this checkout ({here['engine']}) against {args.against} ({there['engine']})")
    print()
    print("| edit | largest value difference | drift difference | key error difference "
          "| reports agree |")
    print("|---|---|---|---|---|")
    ok = True
    for name in CASES:
        values = _largest(here[f"{name}/values"], there[f"{name}/values"])
        drift = _largest(here[f"{name}/drift"], there[f"{name}/drift"])
        key = _largest(here[f"{name}/key_errors"], there[f"{name}/key_errors"])
        agree = all(np.array_equal(here[f"{name}/{part}"], there[f"{name}/{part}"])
                    for part in ("solved_rows", "reached", "held"))
        ok &= agree and values <= args.tolerance
        print(f"| {name} | {values:.3g} | {drift:.3g} | {key:.3g} | {agree} |")
    print()
    print("same results" if ok else f"DIFFERENT (tolerance {args.tolerance:g})")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
