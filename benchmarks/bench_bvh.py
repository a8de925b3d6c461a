"""BVH interchange figures: `convert` accuracy and time, bvhio and Blender agreement (prints).

Run from anywhere: ``python benchmarks/bench_bvh.py``. Needs the CMU files in
``../shared/mocap`` beside the repository; the Blender rows need ``blender`` (Debian 3.4) and
the bvhio rows the bvhio package, each skipped with a note when absent. For each CMU clip:
the largest distance over all frames between a joint of the BVH that ``convert`` writes and
its ASF/AMC point (both position conventions, 6 and 15 decimals), what bvhio and Blender
read from it, and for the real BVH files: ikviewer vs Blender's importer, and Blender's own
re-export read as "add", "replace" and "auto". This is a script, not a test.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # run from a checkout without installing
sys.path.insert(0, str(REPO / "tests"))  # the Blender runner shared with the tests

from ikviewer.commands.convert import max_fk_difference  # noqa: E402
from ikviewer.formats import load  # noqa: E402
from ikviewer.formats.asf_to_bvh import export_bvh  # noqa: E402
from ikviewer.formats.bvh import read_bvh  # noqa: E402
from ikviewer.kinematics.fk import forward_kinematics_batch  # noqa: E402

MOCAP = REPO.parent / "shared" / "mocap"
CLIPS = {"02_01": ("02.asf", "02_01.amc"), "07_05": ("07-walk.asf", "07_05-walk.amc")}
REAL_BVH = ("131_01", "test_mocapbank")


def asf_points(loaded, skeleton) -> np.ndarray:
    """(F, n, 3) each BVH joint's ASF point: its bone's start, an End Site its bone's tip."""
    fk = forward_kinematics_batch(loaded.skeleton, loaded.motion.frames)
    asf = loaded.skeleton
    return np.stack([fk.start_world[:, asf.index(b.name)] if asf.has_bone(b.name)
                     else fk.end_world[:, asf.index(skeleton.bones[b.parent].name)]
                     for b in skeleton.bones], axis=1)


def bvhio_difference(path: Path, expected: np.ndarray, names: tuple[str, ...]) -> float:
    import bvhio

    root = bvhio.readAsHierarchy(str(path))
    joints = [joint for joint, _, _ in root.layout()]
    columns = [names.index(j.Name) for j in joints]
    worst = 0.0
    for frame in range(expected.shape[0]):
        root.loadPose(frame, recursive=True)
        got = np.array([list(j.PositionWorld) for j in joints])
        worst = max(worst, float(np.abs(got - expected[frame, columns]).max()))
    return worst


def ours(path: Path, positions: str = "auto"):
    bvh = read_bvh(path, positions)
    return bvh.skeleton, forward_kinematics_batch(bvh.skeleton, bvh.motion.frames).start_world


def main() -> None:
    if not (MOCAP / "02.asf").is_file():
        print(f"no CMU files in {MOCAP}: nothing to measure")
        return
    folder = Path(tempfile.mkdtemp(prefix="bench_bvh_"))
    try:
        import bvhio  # noqa: F401

        have_bvhio = True
    except ImportError:
        have_bvhio = False
    jobs = []
    for name, (asf, amc) in CLIPS.items():
        loaded = load(MOCAP / asf, MOCAP / amc)
        for decimals in (6, 15):
            out = folder / f"{name}_{decimals}.bvh"
            start = time.perf_counter()
            export_bvh(out, loaded.motion, decimals=decimals)
            seconds = time.perf_counter() - start
            for positions in ("add", "replace"):
                difference = max_fk_difference(loaded.motion, read_bvh(out, positions).motion, 1)
                print(f"convert {name} ({loaded.motion.n_frames} frames), {decimals} decimals, "
                      f"read as {positions}: max FK difference {difference:.3g} file units "
                      f"(written in {1000 * seconds:.0f} ms)")
        skeleton, _ = ours(folder / f"{name}_6.bvh")
        expected = asf_points(loaded, skeleton)
        if have_bvhio:
            difference = bvhio_difference(folder / f"{name}_6.bvh", expected, skeleton.names)
            print(f"bvhio reads convert {name}: max |bvhio - ASF FK| {difference:.3g} file units")
        else:
            print("bvhio not installed: its row is skipped")
        jobs.append({"import": folder / f"{name}_6.bvh", "json": folder / f"{name}.json"})
    for name in REAL_BVH:
        jobs.append({"import": MOCAP / f"{name}.bvh", "json": folder / f"{name}.json"})
        jobs.append({"import": MOCAP / f"{name}.bvh", "export": folder / f"blender_{name}.bvh"})
        jobs.append({"import": folder / f"blender_{name}.bvh",
                     "json": folder / f"blender_{name}.json"})
    from blender import BlenderPositions, blender_executable, run_blender

    if blender_executable() is None:
        print("Blender not installed: its rows are skipped")
        return
    start = time.perf_counter()
    run_blender(jobs, folder)
    print(f"(one Blender run for {len(jobs)} jobs: {time.perf_counter() - start:.1f} s)")
    for name, (asf, amc) in CLIPS.items():
        loaded = load(MOCAP / asf, MOCAP / amc)
        skeleton, _ = ours(folder / f"{name}_6.bvh")
        got = BlenderPositions(folder / f"{name}.json").of_joints(skeleton)
        print(f"Blender imports convert {name}: max |Blender - ASF FK| "
              f"{np.abs(got - asf_points(loaded, skeleton)).max():.3g} file units")
    for name in REAL_BVH:
        skeleton, mine = ours(MOCAP / f"{name}.bvh")
        theirs = BlenderPositions(folder / f"{name}.json").of_joints(skeleton)
        print(f"{name}.bvh: ikviewer ({skeleton.metadata['bvh_positions']}) vs Blender's "
              f"import: {np.abs(mine - theirs).max():.3g} file units")
        exported = folder / f"blender_{name}.bvh"
        skeleton, auto = ours(exported)
        theirs = BlenderPositions(folder / f"blender_{name}.json").of_joints(skeleton)
        add = ours(exported, "add")[1]
        print(f"Blender's re-export of {name}.bvh ({exported.read_text().count('CHANNELS 6')} "
              f"joints with 6 channels): auto picks {skeleton.metadata['bvh_positions']}; vs "
              f"Blender's import: auto {np.abs(auto - theirs).max():.3g}, add "
              f"{np.abs(add - theirs).max():.3g} file units")
    shutil.rmtree(folder)


if __name__ == "__main__":
    main()
