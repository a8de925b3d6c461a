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
  re-solve alone (its wall and this thread's CPU time) and the whole `EditSession.do`
  (commands, snapshots for undo, reports). ``--drag-only``: only these re-solves, on the
  engine the command would choose. ``--split``: 20 more moves, each re-solve's CPU time split
  into the compiled kernel's (every call of its entry), the rest of the rings'
  (`solve_batch_in_rings`: Python per ring) and the rest of the span (the key frame's solve,
  the structure's problem and targets).

- the issue's command (issue 19: "``ikviewer edit`` of the 517-frame walk with both feet's
  plants: the solve under 10 ms by default"): ``python -m ikviewer edit 07-walk.asf --motion
  07_05-walk.amc --detect-plants lfoot,rfoot --out X.amc --json`` run ``--cli-runs`` times,
  its JSON's ``"seconds"`` (the solve: every structure's problem built and solved,
  `derive`'s loop; not reading, plant detection, FK reports or saving); the same first
  `derive` call in ``--fresh-runs`` new processes (what the command's one call pays, its
  solve's wall and CPU time: `Derived.cpu_seconds`, this thread's CPU over the same span,
  which the other processes of a busy machine do not inflate); and the same `derive` call in
  this process (the default engine, chosen as the command chooses it), repeated: wall time
  and CPU time.

Needs ``../shared/mocap`` beside the repository. A script, not a test: nothing asserts.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # run from a checkout without installing

from ikviewer.edit.commands import replace_key  # noqa: E402
from ikviewer.edit.data import Edit, Key, KeyGoal  # noqa: E402
from ikviewer.edit.derive import DeriveParams, derive  # noqa: E402
from ikviewer.edit.plants import DetectParams, detect, detect_plants  # noqa: E402
from ikviewer.edit.recovery import Recovery  # noqa: E402
from ikviewer.edit.session import EditSession  # noqa: E402
from ikviewer.formats.clips import Clip  # noqa: E402
from ikviewer.ik import GoalParams  # noqa: E402
from ikviewer.kinematics.figure import measure_figure  # noqa: E402
from ikviewer.kinematics.fk import forward_kinematics_batch  # noqa: E402

MOCAP = REPO.parent / "shared" / "mocap"
TARGET_BATCH_S = 0.100
TARGET_SPEEDUP = 5.0
TARGET_WINDOW_S = 0.015


def _hand_key(clip: Clip, fk, offset: np.ndarray) -> Key:
    tip = fk.end_world[clip.index(200), clip.skeleton.index("rhand")]
    return Key(200, 60, 60, (KeyGoal("rhand", position=tuple(float(v) for v in tip + offset)),))


def _issue_edit(asf: Path, amc: Path):
    """The clip, the edit and the derive params of the issue's command (as it builds them)."""
    from ikviewer.commands.edit import default_epsilon  # noqa: PLC0415

    clip = Clip.open(asf, amc)
    figure = measure_figure(clip.skeleton, clip.original)
    plants = detect(clip, ["lfoot", "rfoot"], DetectParams(), figure=figure).plants
    params = DeriveParams(GoalParams(epsilon=default_epsilon(figure)))  # (as the command)
    return clip, Edit((), plants), params


def first_call(asf: Path, amc: Path) -> None:
    """In a new process (``--first-call``): the engine chosen as the command chooses it, then
    the issue's `derive` once; prints its solve's wall and CPU seconds."""
    from ikviewer.commands.edit import NUMPY_SECONDS_PER_FILE  # noqa: PLC0415
    from ikviewer.ik.compiled import choice  # noqa: PLC0415

    engine = choice.decide("auto", NUMPY_SECONDS_PER_FILE, lambda text: None)
    clip, edit, params = _issue_edit(asf, amc)
    derived = derive(clip, edit, params)
    print(json.dumps({"seconds": derived.seconds, "cpu_seconds": derived.cpu_seconds,
                      "engine": engine}))


def issue_command(asf: Path, amc: Path, runs: int, repeats: int, fresh_runs: int) -> None:
    """The issue's ``ikviewer edit`` of the walk with both feet's plants: the command's own
    "seconds" over `runs` runs, its `derive` call in `fresh_runs` new processes, and in this
    process (`repeats` times)."""
    from ikviewer.commands.edit import NUMPY_SECONDS_PER_FILE  # noqa: PLC0415
    from ikviewer.ik.compiled import choice  # noqa: PLC0415

    records, firsts = [], []
    with tempfile.TemporaryDirectory() as tmp:
        command = [sys.executable, "-m", "ikviewer", "edit", str(asf), "--motion", str(amc),
                   "--detect-plants", "lfoot,rfoot", "--out", str(Path(tmp) / "x.amc"),
                   "--json"]
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        env.pop("IKVIEWER_COMPILED", None)  # (the default a user gets)
        for _ in range(runs):
            done = subprocess.run(command, env=env, capture_output=True, text=True,
                                  check=False)
            if done.returncode not in (0, 1):
                raise RuntimeError(f"ikviewer edit failed: {done.stderr.strip()}")
            records.append(json.loads(done.stdout))
        for _ in range(fresh_runs):
            done = subprocess.run([sys.executable, __file__, "--first-call"], env=env,
                                  capture_output=True, text=True, check=True)
            firsts.append(json.loads(done.stdout))
    engine = choice.decide("auto", NUMPY_SECONDS_PER_FILE, lambda text: print(f"note: {text}"))
    clip, edit, params = _issue_edit(asf, amc)
    plants = edit.plants
    walls, cpus, solves, solve_cpus = [], [], [], []
    for _ in range(repeats + 1):  # (the first: what the command's one call pays)
        wall, cpu = time.perf_counter(), time.thread_time()
        derived = derive(clip, edit, params)
        cpus.append(time.thread_time() - cpu)
        walls.append(time.perf_counter() - wall)
        solves.append(derived.seconds)
        solve_cpus.append(derived.cpu_seconds)
    drift = max(p.max_drift for p in derived.plants)
    seconds = [r["seconds"] * 1e3 for r in records]
    median = statistics.median
    print(f"the issue's command: ikviewer edit 07-walk.asf --motion 07_05-walk.amc "
          f"--detect-plants lfoot,rfoot --out X.amc --json ({len(plants)} plants, engine "
          f"{'/'.join(sorted({r['engine'] for r in records}))}; in this process {engine}, "
          f"largest plant drift {drift:.1e} <= epsilon {params.ik.epsilon:g}: "
          f"{drift <= params.ik.epsilon})")
    print()
    print("| measurement | median (best) | target |")
    print("|---|---|---|")
    print(f"| the command's \"seconds\" (the solve), {runs} runs | {median(seconds):.1f} "
          f"({min(seconds):.1f}) ms | < 10 ms |")
    if firsts:
        first_wall = [r["seconds"] * 1e3 for r in firsts]
        first_cpu = [r["cpu_seconds"] * 1e3 for r in firsts]
        print(f"| the same derive's first call in {len(firsts)} new processes: solve, wall / "
              f"CPU | {median(first_wall):.1f} ({min(first_wall):.1f}) / "
              f"{median(first_cpu):.1f} ({min(first_cpu):.1f}) ms | |")
    print(f"| the same derive in this process: first call's solve, wall / CPU | "
          f"{solves[0] * 1e3:.1f} / {solve_cpus[0] * 1e3:.1f} ms | |")
    print(f"| then, {repeats} calls: solve, wall / CPU | {median(solves[1:]) * 1e3:.1f} "
          f"({min(solves[1:]) * 1e3:.1f}) / {median(solve_cpus[1:]) * 1e3:.1f} ms | < 10 ms |")
    print(f"| whole derive, wall / this thread's CPU | {median(walls[1:]) * 1e3:.1f} / "
          f"{median(cpus[1:]) * 1e3:.1f} ms | |")
    print()


def drag_split(session: EditSession, clip: Clip, fk, moves: int = 20) -> str:
    """`moves` more drag moves, each re-solve's thread CPU time split: the rings'
    (`solve_batch_in_rings`) into the compiled kernel's (its ctypes entry, timed around every
    call) and the Python around it, and the rest of `derive`'s span (the key frame's solve,
    the structure's problem and targets); medians, ms."""
    import ikviewer.ik as ik  # noqa: PLC0415
    from ikviewer.ik import compiled  # noqa: PLC0415

    spent = {"rings": 0.0, "kernel in rings": 0.0, "calls in rings": 0, "in rings": False}
    entry, rings = compiled._entry, ik.solve_batch_in_rings

    def timed_entry(address: int) -> int:
        began = time.thread_time()
        try:
            return entry(address)
        finally:
            if spent["in rings"]:
                spent["kernel in rings"] += time.thread_time() - began
                spent["calls in rings"] += 1

    def timed_rings(*args, **kwargs):
        began = time.thread_time()
        spent["in rings"] = True
        try:
            return rings(*args, **kwargs)
        finally:
            spent["in rings"] = False
            spent["rings"] += time.thread_time() - began

    split = []
    compiled._entry, ik.solve_batch_in_rings = (timed_entry if entry else None), timed_rings
    try:
        for step in range(moves):
            offset = np.array([2.0, 2.0, 1.0]) + 0.05 * step * np.array([-1.0, 0.5, 0.5])
            moved = replace(session.edit.keys[0], goals=_hand_key(clip, fk, offset).goals)
            spent.update({"rings": 0.0, "kernel in rings": 0.0, "calls in rings": 0})
            session.do(replace_key(session.edit, 0, moved), merge="drag")
            kernel = spent["kernel in rings"]
            split.append((kernel, spent["rings"] - kernel, session.report.cpu_seconds
                          - spent["rings"], spent["calls in rings"]))
    finally:
        compiled._entry, ik.solve_batch_in_rings = entry, rings
    session.end_drag()
    kernel, python, rest = (statistics.median(part) * 1e3
                            for part in list(zip(*split, strict=True))[:3])
    calls = max(split[-1][3], 1)
    return (f"| drag split ({moves} moves, CPU medians): the rings' kernel / their Python / "
            f"the span's rest | {kernel:.2f} / {python:.2f} ({python / calls * 1e3:.0f} us "
            f"a ring, {calls} kernel calls) / {rest:.2f} ms | |")


def main() -> int:
    """Run the measurements and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--cli-runs", type=int, default=5,
                        help="runs of the issue's `ikviewer edit` command")
    parser.add_argument("--fresh-runs", type=int, default=5,
                        help="new processes that each make the issue's derive call once")
    parser.add_argument("--issue-only", action="store_true",
                        help="only the issue's command (skip the batch/sequential/drag table)")
    parser.add_argument("--drag-only", action="store_true",
                        help="only the drag's re-solves (no command, batch or sequential rows)")
    parser.add_argument("--split", action="store_true",
                        help="with the drag: its re-solve's CPU split (kernel, rings' Python)")
    parser.add_argument("--first-call", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    asf, amc = MOCAP / "07-walk.asf", MOCAP / "07_05-walk.amc"
    if not amc.is_file():
        print(f"needs {amc}")
        return 1
    if args.first_call:  # (a child of --fresh-runs)
        first_call(asf, amc)
        return 0
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    if not args.drag_only:
        issue_command(asf, amc, args.cli_runs, args.repeats, args.fresh_runs)
        print(f"load average {os.getloadavg()[0]:.1f} after")
    if args.issue_only:
        return 0
    if args.drag_only:
        from ikviewer.commands.edit import NUMPY_SECONDS_PER_FILE  # noqa: PLC0415
        from ikviewer.ik.compiled import choice  # noqa: PLC0415

        engine = choice.decide("auto", NUMPY_SECONDS_PER_FILE, lambda text: print(f"note: {text}"))
        print(f"engine {engine} (chosen as the command chooses it)")
    clip = Clip.open(asf, amc)
    fk = forward_kinematics_batch(clip.skeleton, clip.original)
    started = time.perf_counter()
    plants = detect_plants(clip, ["lfoot", "rfoot"])
    detect_s = time.perf_counter() - started
    edit = Edit((_hand_key(clip, fk, np.array([2.0, 2.0, 1.0])),), plants)
    derive(clip, edit)  # warm-up (imports, FK plans)

    totals, solves = [], []
    for _ in range(0 if args.drag_only else args.repeats):
        started = time.perf_counter()
        batch = derive(clip, edit)
        totals.append(time.perf_counter() - started)
        solves.append(batch.seconds)
    if not args.drag_only:
        started = time.perf_counter()
        sequential = derive(clip, edit, DeriveParams(sequential=True))
        sequential_total = time.perf_counter() - started

    session = EditSession(clip, edit, recovery=Recovery(clip.source.inputs, interval_s=1e9,
                                                        cache_dir="/tmp/ikviewer-bench"))
    moves, resolves, resolve_cpus = [], [], []
    for step in range(20):
        offset = np.array([2.0, 2.0, 1.0]) + 0.05 * step * np.array([1.0, 0.5, -0.5])
        moved = replace(session.edit.keys[0], goals=_hand_key(clip, fk, offset).goals)
        started = time.perf_counter()
        session.do(replace_key(session.edit, 0, moved), merge="drag")
        moves.append(time.perf_counter() - started)
        resolves.append(session.report.seconds)
        resolve_cpus.append(session.report.cpu_seconds)
    session.end_drag()
    window_rows = session.report.solved_rows.size

    median = statistics.median
    if args.drag_only:
        print(f"load average {os.getloadavg()[0]:.1f}; {session.report.solved_rows.size} rows")
        print(f"| drag: re-solve of the key's window ({window_rows} frames), 20 moves, wall / "
              f"CPU | {median(resolves) * 1e3:.1f} ({min(resolves) * 1e3:.1f}) / "
              f"{median(resolve_cpus) * 1e3:.1f} ({min(resolve_cpus) * 1e3:.1f}) ms | "
              f"< {TARGET_WINDOW_S * 1e3:.0f} ms |")
        if args.split:
            print(drag_split(session, clip, fk))
        return 0
    held = sum(p.max_drift <= 1e-3 for p in batch.plants)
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
    print(f"| drag: re-solve of the key's window ({window_rows} frames), 20 moves, wall / "
          f"CPU | {median(resolves) * 1e3:.1f} ({min(resolves) * 1e3:.1f}) / "
          f"{median(resolve_cpus) * 1e3:.1f} ({min(resolve_cpus) * 1e3:.1f}) ms | "
          f"< {TARGET_WINDOW_S * 1e3:.0f} ms |")
    print(f"| drag: whole EditSession.do per move | {median(moves) * 1e3:.1f} "
          f"({min(moves) * 1e3:.1f}) ms | |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
