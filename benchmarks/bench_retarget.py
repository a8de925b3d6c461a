"""Figures of `ikviewer retarget`: CMU 07_05-walk onto several characters; prints a table.

Run: ``python benchmarks/bench_retarget.py [--repeats 3]``. Targets: the Mixamo-, LaFAN1- and
Bandai-Namco-named characters of tests/retarget_skeletons.py (A-pose in cm; lying along +X
in cm; T-pose in cm under a joint_Root), the real Bandai-Namco and LaFAN1 skeletons of
``../shared/wild`` (when present), CMU subject 02's ASF (joint limits) and 131_01.bvh's
skeleton. Each row: role coverage, mean and 95th-percentile limb-direction angle, foot skate
of source and output, the share of the source's contact frames where the output's foot is
still, limit breaks, and the time of `retarget` (median of the repeats, the range in
brackets; the machine is shared). A script, not a test: nothing asserts.

``--corpus [--to 02.asf ...] [--only TEXT] [--plants]``: instead, every BVH of
``../shared/wild`` and the CMU BVH onto each ASF of ``../shared/mocap`` named by ``--to``
(default 02.asf and 07-walk.asf), without plants unless ``--plants``. Each row: frames, mean
and 95th-percentile limb-direction angle, then the frame-to-frame coherence (`measures.
rotation_jumps_deg`): the three mapped bones whose local rotation jumps most between two
frames, each as ``bone max/p99 (source's max/p99)`` in degrees, the source's being its mapped
bone's; ``flips``, the (frame, bone) jumps over 90 degrees where the source's is under 30, and
``pops``, those more than 15 degrees over the source's.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # run from a checkout without installing
sys.path.insert(0, str(REPO / "tests"))

import numpy as np  # noqa: E402
from retarget_skeletons import FAMILIES, humanoid_bvh  # noqa: E402

from ikviewer.edit.retarget import RetargetParams, auto_map, retarget  # noqa: E402
from ikviewer.edit.retarget.measures import rotation_jumps_deg  # noqa: E402
from ikviewer.formats import load  # noqa: E402
from ikviewer.formats.clips import Clip  # noqa: E402
from ikviewer.kinematics.fk import forward_kinematics_batch  # noqa: E402

SHARED = REPO.parent / "shared"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--corpus", action="store_true",
                        help="the wild corpus onto CMU ASFs, with the rotation jumps")
    parser.add_argument("--to", nargs="+", default=["02.asf", "07-walk.asf"])
    parser.add_argument("--only", default="", help="corpus files whose path contains this")
    parser.add_argument("--plants", action="store_true", help="--corpus with plants")
    args = parser.parse_args()
    if args.corpus:
        corpus(args.to, args.only, args.plants)
        return
    source = Clip.open(SHARED / "mocap" / "07-walk.asf", SHARED / "mocap" / "07_05-walk.amc")
    with tempfile.TemporaryDirectory() as name:
        targets = {}
        for family in FAMILIES:
            path = Path(name) / f"{family}.bvh"
            path.write_text(humanoid_bvh(family))
            targets[f"{family} (generated)"] = path
        real = {"Bandai-Namco (real)": SHARED / "wild/bandai/dataset-1_walk_normal_001.bvh",
                "LaFAN1 (real)": SHARED / "wild/lafan1/walk1_subject1_first18.bvh",
                "CMU 02.asf (limits)": SHARED / "mocap/02.asf",
                "CMU 131_01.bvh": SHARED / "mocap/131_01.bvh"}
        targets.update({k: v for k, v in real.items() if v.is_file()})
        print(f"07_05-walk ({source.n_frames} frames) onto each target, plants auto, "
              f"{args.repeats} repeats")
        print(f"{'target':<22} {'cover':>6} {'mean':>6} {'p95':>6} {'skate s/o':>11} "
              f"{'planted':>8} {'limits':>6}  time s")
        for label, path in targets.items():
            skeleton = load(path).skeleton
            bone_map = auto_map(source.skeleton, skeleton)
            runs = [retarget(source, skeleton, bone_map, RetargetParams())
                    for _ in range(args.repeats)]
            r = runs[0]
            times = [x.seconds for x in runs]
            planted = "-" if r.planted_share is None else f"{100 * r.planted_share:.1f}%"
            print(f"{label:<22} {100 * bone_map.coverage:5.0f}% {r.angle_mean_deg:6.2f} "
                  f"{r.angle_p95_deg:6.2f} {100 * r.skate_source:4.1f}/{100 * r.skate_output:4.1f}%"
                  f" {planted:>8} {r.limit_breaks:>6}  {statistics.median(times):.2f} "
                  f"[{min(times):.2f}-{max(times):.2f}]")


def corpus(target_names: list[str], only: str, plants: bool) -> None:
    """The --corpus table (see the module docstring)."""
    sources = sorted((SHARED / "wild").glob("*/*.bvh")) + [SHARED / "mocap/131_01.bvh"]
    sources = [p for p in sources if p.is_file() and only in str(p)]
    read = []  # (path, clip, its bones' jumps between frames): the same onto every target
    for path in sources:
        clip = Clip.open(path)
        read.append((path, clip, rotation_jumps_deg(
            clip.skeleton, forward_kinematics_batch(clip.skeleton, clip.original))))
    for name in target_names:
        target = load(SHARED / "mocap" / name).skeleton
        print(f"onto {name}, plants {'auto' if plants else 'none'}: mean/p95 limb angle, "
              "the 3 largest jumps bone max/p99 (source max/p99), flips")
        totals = []
        for path, clip, jump_s in read:
            r = retarget(clip, target, params=RetargetParams(plants=plants))
            jump_t = rotation_jumps_deg(target, forward_kinematics_batch(target, r.clip.values))
            if jump_t.shape[0] == 0:
                continue
            rows, flips, pops = [], 0, 0
            for t, s in r.bone_map.pairs.items():
                out, src = jump_t[:, target.index(t)], jump_s[:, clip.skeleton.index(s)]
                flips += int(np.count_nonzero((out > 90.0) & (src < 30.0)))
                pops += int(np.count_nonzero(out > src + 15.0))
                rows.append((out.max(), np.percentile(out, 99), src.max(),
                             np.percentile(src, 99), t))
            rows.sort(reverse=True)
            worst = "  ".join(f"{t} {m:.0f}/{p:.0f} ({sm:.0f}/{sp:.0f})"
                              for m, p, sm, sp, t in rows[:3])
            label = f"{path.parent.name}/{path.stem}"[:30]
            print(f"{label:<30} {clip.n_frames:4d} {r.angle_mean_deg:5.2f} "
                  f"{r.angle_p95_deg:6.2f} | {worst} | flips {flips} pops {pops}", flush=True)
            totals.append((r.angle_mean_deg, r.angle_p95_deg, flips, pops))
        mean, p95, flips, pops = np.array(totals).T
        print(f"{len(totals)} files: mean of the mean angles {mean.mean():.2f}, of the p95 "
              f"{p95.mean():.2f}; flips {flips.sum():.0f}, pops {pops.sum():.0f}\n")


if __name__ == "__main__":
    main()
