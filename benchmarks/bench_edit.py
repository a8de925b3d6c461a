"""Benchmark of whole-clip editing on 07_05-walk (517 frames); prints a table.

Run: ``python benchmarks/bench_edit.py [--repeats N]``. The edit is the issue's: both feet's
detected plants plus one right-hand key at frame 200 over +-60 frames (target 3 units off
the captured hand). Measured in one run:

- batch: `derive` of the whole edit, one `solve_batch` per structure (median of N runs);
  "solve" is the time in the solver (problem building included), "total" the whole call
  (resolving, targets, FK reports);
- sequential: the same edit solved frame by frame with `solve` (``--sequential``);
- drag: a session with the edit; the key's target moves 20 times as in a viewer drag (one
  undo entry); each move re-solves the key's window (121 frames). Median per move, the
  re-solve alone and the whole `EditSession.do` (commands, snapshots for undo, reports).

Needs ``../shared/mocap`` beside the repository. A script, not a test: nothing asserts.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # run from a checkout without installing

from ikviewer.edit.commands import replace_key  # noqa: E402
from ikviewer.edit.data import Edit, Key, KeyGoal  # noqa: E402
from ikviewer.edit.derive import DeriveParams, derive  # noqa: E402
from ikviewer.edit.plants import detect_plants  # noqa: E402
from ikviewer.edit.recovery import Recovery  # noqa: E402
from ikviewer.edit.session import EditSession  # noqa: E402
from ikviewer.formats.clips import Clip  # noqa: E402
from ikviewer.kinematics.fk import forward_kinematics_batch  # noqa: E402

MOCAP = REPO.parent / "shared" / "mocap"
TARGET_BATCH_S = 0.100
TARGET_SPEEDUP = 5.0
TARGET_WINDOW_S = 0.015


def _hand_key(clip: Clip, fk, offset: np.ndarray) -> Key:
    tip = fk.end_world[clip.index(200), clip.skeleton.index("rhand")]
    return Key(200, 60, 60, (KeyGoal("rhand", position=tuple(float(v) for v in tip + offset)),))


def main() -> int:
    """Run the measurements and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    asf, amc = MOCAP / "07-walk.asf", MOCAP / "07_05-walk.amc"
    if not amc.is_file():
        print(f"needs {amc}")
        return 1
    clip = Clip.open(asf, amc)
    fk = forward_kinematics_batch(clip.skeleton, clip.original)
    started = time.perf_counter()
    plants = detect_plants(clip, ["lfoot", "rfoot"])
    detect_s = time.perf_counter() - started
    edit = Edit((_hand_key(clip, fk, np.array([2.0, 2.0, 1.0])),), plants)
    derive(clip, edit)  # warm-up (imports, FK plans)

    totals, solves = [], []
    for _ in range(args.repeats):
        started = time.perf_counter()
        batch = derive(clip, edit)
        totals.append(time.perf_counter() - started)
        solves.append(batch.seconds)
    started = time.perf_counter()
    sequential = derive(clip, edit, DeriveParams(sequential=True))
    sequential_total = time.perf_counter() - started

    session = EditSession(clip, edit, recovery=Recovery(clip.source.inputs, interval_s=1e9,
                                                        cache_dir="/tmp/ikviewer-bench"))
    moves, resolves = [], []
    for step in range(20):
        offset = np.array([2.0, 2.0, 1.0]) + 0.05 * step * np.array([1.0, 0.5, -0.5])
        moved = replace(session.edit.keys[0], goals=_hand_key(clip, fk, offset).goals)
        started = time.perf_counter()
        session.do(replace_key(session.edit, 0, moved), merge="drag")
        moves.append(time.perf_counter() - started)
        resolves.append(session.report.seconds)
    session.end_drag()
    window_rows = session.report.solved_rows.size

    held = sum(p.max_drift <= 1e-3 for p in batch.plants)
    median = statistics.median
    print(f"07_05-walk: {clip.n_frames} frames, {len(plants)} detected plants "
          f"({sum(p.last - p.first + 1 for p in plants)} planted frames, detection "
          f"{detect_s * 1e3:.0f} ms) + rhand key 200 +-60; {batch.structures} structures, "
          f"{batch.solved_rows.size} frames solved")
    print(f"key reached: {batch.keys[0].reached}; plants held: {held}/{len(plants)} "
          f"(slide before: max {max(p.max_drift_before for p in batch.plants):.3f} units); "
          f"largest step change {batch.max_step_change_deg:.2f} deg (bound 5)")
    print()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; "
          "median (best) of the repeats")
    print()
    print("| measurement | measured | target |")
    print("|---|---|---|")
    print(f"| batch solve ({args.repeats} runs) | {median(solves) * 1e3:.1f} "
          f"({min(solves) * 1e3:.1f}) ms | < {TARGET_BATCH_S * 1e3:.0f} ms |")
    print(f"| batch, whole derive (resolve, targets, FK reports) | "
          f"{median(totals) * 1e3:.1f} ({min(totals) * 1e3:.1f}) ms | |")
    print(f"| --sequential solve / whole derive (1 run) | {sequential.seconds * 1e3:.0f} / "
          f"{sequential_total * 1e3:.0f} ms | |")
    print(f"| batch speed-up (solve, median) | {sequential.seconds / median(solves):.1f}x | "
          f">= {TARGET_SPEEDUP:.0f}x |")
    print(f"| drag: re-solve of the key's window ({window_rows} frames), 20 moves | "
          f"{median(resolves) * 1e3:.1f} ({min(resolves) * 1e3:.1f}) ms | "
          f"< {TARGET_WINDOW_S * 1e3:.0f} ms |")
    print(f"| drag: whole EditSession.do per move | {median(moves) * 1e3:.1f} "
          f"({min(moves) * 1e3:.1f}) ms | |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
