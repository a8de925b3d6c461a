"""Every real BVH file against Blender 3.4's importer: a table for the README.

Run: ``PYTHONPATH=. python tests/blender_corpus.py [MAX_FRAMES]`` (needs Blender and the
corpus in ../shared/wild and ../shared/mocap). For each file: ikviewer's convention (auto),
the largest distance between ikviewer's joint positions and Blender's over the first
MAX_FRAMES frames (default 150), Blender's float32 tolerance (1e-5 of the largest
coordinate), and the same for the file read with the other convention. Then the same for
Blender's own re-export of each file (root OFFSET at the rest position, six channels on
joints not connected to their parent: the Mixamo-through-Blender shape). Tests reuse
`compare` (tests/test_blender.py).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path
from typing import NamedTuple

import numpy as np
from blender import BlenderPositions, run_blender
from conftest import MOCAP_DIR, WILD_DIR, wild_files

from ikviewer.formats.bvh import read_bvh
from ikviewer.kinematics.fk import forward_kinematics_batch

MAX_FRAMES = 150


def corpus() -> list[Path]:
    """The real BVH files: ../shared/wild and the BVH files of ../shared/mocap."""
    mocap = sorted(MOCAP_DIR.glob("*.bvh")) if MOCAP_DIR.is_dir() else []
    return wild_files() + mocap


def label(path: Path) -> str:
    for root in (WILD_DIR, MOCAP_DIR.parent):
        if path.is_relative_to(root):
            return str(path.relative_to(root))
    return path.name


def jobs_for(paths: list[Path], folder: Path, max_frames: int) -> list[dict[str, object]]:
    """Import each file (positions of its first frames), export it, import the export."""
    jobs: list[dict[str, object]] = []
    for k, path in enumerate(paths):
        jobs.append({"import": path, "json": folder / f"{k}.json", "max_frames": max_frames})
        jobs.append({"import": path, "export": folder / f"{k}_blender.bvh"})
        jobs.append({"import": folder / f"{k}_blender.bvh", "json": folder / f"{k}_blender.json",
                     "max_frames": max_frames})
    return jobs


class Comparison(NamedTuple):
    """One file: ikviewer (auto) against Blender's import."""

    convention: str
    frames: int
    error: float
    tolerance: float
    other_error: float | None  # the other convention's error, None when both read alike
    evidence: str


def compare(path: Path, blender_json: Path) -> Comparison:
    """ikviewer's FK of `path` (auto) against Blender's positions in `blender_json`."""
    theirs_all = BlenderPositions(blender_json)
    bvh = read_bvh(path)
    count = theirs_all.n_frames
    ours = forward_kinematics_batch(bvh.skeleton, bvh.motion.frames[:count]).start_world
    theirs = theirs_all.of_joints(bvh.skeleton)
    error = float(np.abs(ours - theirs).max())
    tolerance = 1e-5 * max(1.0, float(np.abs(theirs).max()))
    other = None
    if bvh.skeleton.metadata["bvh_positions_differ"]:
        flipped = "add" if bvh.skeleton.metadata["bvh_positions"] == "replace" else "replace"
        again = read_bvh(path, flipped)
        as_other = forward_kinematics_batch(again.skeleton,
                                            again.motion.frames[:count]).start_world
        other = float(np.abs(as_other - theirs).max())
    return Comparison(bvh.skeleton.metadata["bvh_positions"], count, error, tolerance, other,
                      str(bvh.skeleton.metadata["bvh_positions_evidence"]))


def main() -> None:
    max_frames = int(sys.argv[1]) if len(sys.argv) > 1 else MAX_FRAMES
    paths = corpus()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        run_blender(jobs_for(paths, folder, max_frames), folder, timeout_s=3600)
        print("| file | as | frames | ikviewer - Blender | float32 tol | other convention |")
        print("|---|---|---|---|---|---|")
        for k, path in enumerate(paths):
            for name, file, json_file in (
                    (label(path), path, folder / f"{k}.json"),
                    (f"{label(path)}, Blender's re-export", folder / f"{k}_blender.bvh",
                     folder / f"{k}_blender.json")):
                got = compare(file, json_file)
                other = "same" if got.other_error is None else f"{got.other_error:.3g}"
                print(f"| {name} | {got.convention} | {got.frames} | {got.error:.2g} | "
                      f"{got.tolerance:.2g} | {other} |")


if __name__ == "__main__":
    main()
