"""Benchmark of many files at once: `edit --detect-plants` over 100 clips into a folder.

Run: ``python benchmarks/bench_batch_files.py [--clips 100] [--frames 500] [--repeats 2]``.
The clips are made in a temporary folder (never committed) from CMU 07_05-walk (517
frames): clip i is the 500 frames from row ``i mod 18`` on, its root moved by (i, 0, -i) file
units and every rotation DOF shifted by seeded noise of 0.2 degrees (so no two files are the
same), written as ``07_<i>.amc`` beside a copy of the ASF named ``07.asf`` (the CMU naming
the batch finds on its own). Each run is the command line, timed wall to wall::

    ikviewer edit DIR/07_*.amc --out-dir OUT --detect-plants lfoot,rfoot --json [--jobs N]

first with the default ``--jobs`` (the machine's cores), then ``--jobs 1``; repeated
``--repeats`` times into fresh output folders, interleaved. Prints every run and the ranges.
Needs ``../shared/mocap`` beside the repository. A script, not a test: nothing asserts.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # run from a checkout without installing

from ikviewer.formats.amc import write_amc  # noqa: E402
from ikviewer.formats.clips import Clip  # noqa: E402
from ikviewer.model import Motion  # noqa: E402

MOCAP = REPO.parent / "shared" / "mocap"


def make_clips(folder: Path, count: int, frames: int) -> list[Path]:
    """`count` varied clips of `frames` frames of 07_05-walk in `folder` (see the module)."""
    shutil.copy(MOCAP / "07-walk.asf", folder / "07.asf")
    clip = Clip.open(folder / "07.asf", MOCAP / "07_05-walk.amc")
    skeleton = clip.skeleton
    rotation = skeleton.rotation_mask()
    root = skeleton.dof_slice(0)
    translation = [root.start + k for k, d in enumerate(skeleton.root.dofs) if not d.is_rotation]
    rng = np.random.default_rng(21)
    spare = clip.n_frames - frames
    paths = []
    for i in range(count):
        first = i % (spare + 1)
        values = clip.original[first:first + frames].copy()
        values[:, translation] += np.array([i, 0.0, -i], dtype=float)
        values[:, rotation] += np.radians(0.2) * rng.standard_normal(int(rotation.sum()))
        motion = Motion(skeleton, values, np.arange(1, frames + 1), clip.frame_time_s)
        path = folder / f"07_{i + 1:03d}.amc"
        write_amc(path, motion)
        paths.append(path)
    return paths


def run(paths: list[Path], out: Path, jobs: int | None) -> tuple[float, dict]:
    """Wall seconds of one `edit --out-dir` run and its summary line."""
    out.mkdir()
    command = [sys.executable, "-m", "ikviewer", "edit", *map(str, paths), "--out-dir",
               str(out), "--detect-plants", "lfoot,rfoot", "--json"]
    if jobs is not None:
        command += ["--jobs", str(jobs)]
    began = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, check=False, cwd=REPO,
                          env={**os.environ, "PYTHONPATH": str(REPO)})
    seconds = time.perf_counter() - began
    if done.returncode not in (0, 1):
        raise SystemExit(f"edit failed ({done.returncode}):\n{done.stderr[-2000:]}")
    summary = json.loads(done.stdout.splitlines()[-1])["summary"]
    return seconds, summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", type=int, default=100)
    parser.add_argument("--frames", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="ikviewer-batch-") as name:
        folder = Path(name)
        clips = folder / "clips"
        clips.mkdir()
        paths = make_clips(clips, args.clips, args.frames)
        print(f"{len(paths)} clips of {args.frames} frames (07_05-walk varied), "
              f"{os.cpu_count()} cores; edit --detect-plants lfoot,rfoot --out-dir")
        times: dict[str, list[float]] = {"default": [], "1": []}
        for repeat in range(args.repeats):
            for label, jobs in (("default", None), ("1", 1)):
                seconds, summary = run(paths, folder / f"out_{label}_{repeat}", jobs)
                times[label].append(seconds)
                print(f"  --jobs {label:>7} ({summary['jobs']} processes): {seconds:6.1f} s wall,"
                      f" {summary['done']} done, {summary['failed']} failed")
        low = min(times["default"]), max(times["default"])
        one = min(times["1"]), max(times["1"])
        speedups = [b / a for a, b in zip(times["default"], times["1"], strict=True)]
        print(f"default jobs: {low[0]:.1f}-{low[1]:.1f} s; --jobs 1: {one[0]:.1f}-{one[1]:.1f} s;"
              f" speed-up per repeat {min(speedups):.2f}-{max(speedups):.2f}x")


if __name__ == "__main__":
    main()
