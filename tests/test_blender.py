"""ikviewer's BVH against Blender 3.4's own BVH importer and exporter (skipped without Blender).

One Blender run (tests/blender.py) imports and exports every file these tests need: the BVH
that `convert` writes for the CMU clips, Blender's own re-exports of the real BVH files (six
channels on every joint not connected to its parent, OFFSET included: the "replace"
convention) and the hand-written files in tests/data. Blender computes in float32, so
positions agree to about 1e-5 of the motion's extent, not to float64 rounding.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from blender import BlenderPositions, blender_executable, run_blender
from blender_corpus import compare, corpus, label
from conftest import MOCAP_DIR, mocap_file

from ikviewer.formats import load
from ikviewer.formats.asf_to_bvh import export_bvh
from ikviewer.formats.bvh import read_bvh, write_bvh
from ikviewer.kinematics.fk import forward_kinematics_batch
from ikviewer.model import Motion

pytestmark = pytest.mark.skipif(blender_executable() is None,
                                reason="Blender is not installed (Debian: apt-get install blender)")

DATA = Path(__file__).resolve().parent / "data"
CLIPS = {"02_01": ("02.asf", "02_01.amc"), "07_05": ("07-walk.asf", "07_05-walk.amc")}
REAL_BVH = {"131_01": "131_01.bvh", "mocapbank": "test_mocapbank.bvh"}
HAND_WRITTEN = ["blender_style.bvh", "root_offset.bvh", "end_site_collision.bvh"]
TRIMMED_FRAMES = 150  # Blender's re-export of the real files: enough frames, a few seconds
CORPUS = corpus()  # every real BVH file (../shared/wild, ../shared/mocap); empty when absent
CORPUS_FRAMES = 40  # Blender's positions of each corpus file's first frames (time: ~10 s)
CORPUS_REEXPORTS = ("lafan1/walk1_subject1_first18.bvh", "bandai/dataset-1_walk_normal_001.bvh",
                    "xia/neutral_01_000.bvh", "video2bvh/cxk.bvh", "games105/walk60.bvh")


class Results:
    """Where the Blender run left its files, by name."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder

    def path(self, name: str) -> Path:
        return self.folder / name

    def positions(self, name: str) -> BlenderPositions:
        return BlenderPositions(self.folder / f"{name}.json")


@pytest.fixture(scope="module")
def blender(tmp_path_factory) -> Results:
    """Write the inputs, then run every Blender job once for the whole module."""
    folder = tmp_path_factory.mktemp("blender")
    jobs: list[dict[str, Path]] = []
    for name, (asf, amc) in CLIPS.items():
        if (MOCAP_DIR / asf).is_file():
            loaded = load(MOCAP_DIR / asf, MOCAP_DIR / amc)
            export_bvh(folder / f"convert_{name}.bvh", loaded.motion)
            jobs.append({"import": folder / f"convert_{name}.bvh",
                         "json": folder / f"convert_{name}.json"})
    for name, file in REAL_BVH.items():
        source = MOCAP_DIR / file
        if source.is_file():
            bvh = read_bvh(source)
            trimmed = Motion(bvh.skeleton, bvh.motion.frames[:TRIMMED_FRAMES],
                             bvh.motion.frame_numbers[:TRIMMED_FRAMES], bvh.motion.frame_time_s)
            write_bvh(folder / f"{name}.bvh", trimmed)
            jobs.append({"import": folder / f"{name}.bvh", "json": folder / f"{name}.json"})
            jobs.append({"import": folder / f"{name}.bvh",
                         "export": folder / f"blender_{name}.bvh"})
            jobs.append({"import": folder / f"blender_{name}.bvh",
                         "json": folder / f"blender_{name}.json"})
    for file in HAND_WRITTEN:
        jobs.append({"import": DATA / file, "json": folder / f"{Path(file).stem}.json"})
    for k, path in enumerate(CORPUS):
        jobs.append({"import": path, "json": folder / f"corpus_{k}.json",
                     "max_frames": CORPUS_FRAMES})
        if label(path) in CORPUS_REEXPORTS:
            jobs.append({"import": path, "export": folder / f"corpus_{k}_blender.bvh"})
            jobs.append({"import": folder / f"corpus_{k}_blender.bvh",
                         "json": folder / f"corpus_{k}_blender.json",
                         "max_frames": CORPUS_FRAMES})
    run_blender(jobs, folder)
    return Results(folder)


def ikviewer_positions(path: Path, positions: str = "auto"):
    """(skeleton, (F, n_bones, 3) joint origins) of a BVH file as ikviewer reads it."""
    bvh = read_bvh(path, positions)
    return bvh.skeleton, forward_kinematics_batch(bvh.skeleton, bvh.motion.frames).start_world


def float32_tolerance(points: np.ndarray) -> float:
    """What Blender's float32 arithmetic allows: 1e-5 of the largest coordinate (or 1e-5)."""
    return 1e-5 * max(1.0, float(np.abs(points).max()))


@pytest.mark.parametrize("name", list(CLIPS))
def test_convert_output_has_the_asf_positions_in_blender(blender: Results, name: str) -> None:
    """Blender imports the converted CMU clip with every joint within 1e-4 of the ASF FK."""
    asf, amc = (mocap_file(n) for n in CLIPS[name])
    loaded = load(asf, amc)
    path = blender.path(f"convert_{name}.bvh")
    skeleton = read_bvh(path).skeleton
    fk = forward_kinematics_batch(loaded.skeleton, loaded.motion.frames)
    expected = np.stack([
        fk.start_world[:, loaded.skeleton.index(b.name)] if loaded.skeleton.has_bone(b.name)
        else fk.end_world[:, loaded.skeleton.index(skeleton.bones[b.parent].name)]
        for b in skeleton.bones], axis=1)
    got = blender.positions(f"convert_{name}").of_joints(skeleton)
    assert got.shape == expected.shape
    assert np.abs(got - expected).max() < 1e-4


@pytest.mark.parametrize("name", list(REAL_BVH))
def test_real_files_agree_with_blender(blender: Results, name: str) -> None:
    """The real BVH files (add convention, zero root OFFSET): ikviewer's FK is Blender's."""
    mocap_file(REAL_BVH[name])
    skeleton, ours = ikviewer_positions(blender.path(f"{name}.bvh"))
    theirs = blender.positions(name).of_joints(skeleton)
    assert np.abs(ours - theirs).max() < float32_tolerance(ours)


@pytest.mark.parametrize("name", list(REAL_BVH))
def test_blender_exports_read_as_blender_reads_them(blender: Results, name: str) -> None:
    """Blender's re-export: auto picks replace and matches Blender; add would be far off."""
    mocap_file(REAL_BVH[name])
    path = blender.path(f"blender_{name}.bvh")
    text = path.read_text()
    skeleton, ours = ikviewer_positions(path)
    theirs = blender.positions(f"blender_{name}").of_joints(skeleton)
    if skeleton.metadata["bvh_positions_differ"]:
        assert skeleton.metadata["bvh_positions"] == "replace"
        _, as_add = ikviewer_positions(path, "add")
        assert np.abs(as_add - theirs).max() > 1.0  # the silent misreading of before
    assert text.count("CHANNELS 6") >= 1
    assert np.abs(ours - theirs).max() < float32_tolerance(ours)
    # and both are the original file's motion
    _, original = ikviewer_positions(blender.path(f"{name}.bvh"))
    assert np.abs(ours - original).max() < float32_tolerance(ours)


@pytest.mark.parametrize("file", HAND_WRITTEN)
def test_hand_written_files_read_as_blender_reads_them(blender: Results, file: str) -> None:
    """blender_style, root_offset (auto: replace) and the End Site name collision file."""
    skeleton, ours = ikviewer_positions(DATA / file)
    theirs = blender.positions(Path(file).stem).of_joints(skeleton)
    np.testing.assert_allclose(ours, theirs, atol=1e-5)


@pytest.mark.parametrize("k", range(len(CORPUS)), ids=[label(p) for p in CORPUS])
def test_every_real_file_opens_in_blenders_pose(blender: Results, k: int) -> None:
    """Each real BVH file, read with the default (auto), has Blender's joint positions within
    float32 tolerance; where the conventions differ, the other one is far off."""
    got = compare(CORPUS[k], blender.path(f"corpus_{k}.json"))
    assert got.error < got.tolerance, got
    assert got.other_error is None or got.other_error > 100 * got.tolerance, got


@pytest.mark.parametrize("name", CORPUS_REEXPORTS)
def test_blenders_reexport_of_real_files_opens_in_blenders_pose(blender: Results,
                                                                name: str) -> None:
    """Blender's own re-export (root OFFSET at the rest position, absolute channels: the
    Mixamo-through-Blender shape) reads as replace and in Blender's pose."""
    found = [k for k, path in enumerate(CORPUS) if label(path) == name]
    if not found:
        pytest.skip(f"{name} is not in the corpus here")
    k = found[0]
    got = compare(blender.path(f"corpus_{k}_blender.bvh"), blender.path(f"corpus_{k}_blender.json"))
    assert got.convention == "replace" and got.error < got.tolerance, got
