"""Figures of `ikviewer retarget`: CMU 07_05-walk onto several characters; prints a table.

Run: ``python benchmarks/bench_retarget.py [--repeats 3]``. Targets: the Mixamo-, LaFAN1- and
Bandai-Namco-named characters of tests/retarget_skeletons.py (A-pose in cm; lying along +X
in cm; T-pose in cm under a joint_Root), the real Bandai-Namco and LaFAN1 skeletons of
``../shared/wild`` (when present), CMU subject 02's ASF (joint limits) and 131_01.bvh's
skeleton. Each row: role coverage, mean and 95th-percentile limb-direction angle, foot skate
of source and output, the share of the source's contact frames where the output's foot is
still, limit breaks, and the time of `retarget` (median of the repeats, the range in
brackets; the machine is shared). A script, not a test: nothing asserts.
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

from retarget_skeletons import FAMILIES, humanoid_bvh  # noqa: E402

from ikviewer.edit.retarget import RetargetParams, auto_map, retarget  # noqa: E402
from ikviewer.formats import load  # noqa: E402
from ikviewer.formats.clips import Clip  # noqa: E402

SHARED = REPO.parent / "shared"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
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


if __name__ == "__main__":
    main()
