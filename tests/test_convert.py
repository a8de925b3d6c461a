"""Tests for `ikviewer convert` (ikviewer.commands.convert) and ikviewer.formats.asf_to_bvh."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO_ROOT, mocap_file

from ikviewer.errors import UsageError
from ikviewer.formats import load
from ikviewer.formats.amc import parse_amc
from ikviewer.formats.asf import parse_asf
from ikviewer.formats.asf_to_bvh import asf_to_bvh
from ikviewer.formats.bvh import format_bvh, parse_bvh, read_bvh
from ikviewer.kinematics.fk import forward_kinematics_batch

# root at (1,2,3); hip: length 0, no DOFs; arm: axis 0 0 90 XYZ (C = Rz(90)), dof rx = 90,
# so G_arm = C Rx(90) C^T = Ry(90) (a turn about C x = y); hand: no DOFs, a leaf.
# arm start = (1,2,3); arm end = (1,2,3) + Ry(90) (0,0,2) = (1,2,3) + (2,0,0) = (3,2,3);
# hand end = (3,2,3) + Ry(90) (0,0,1) = (4,2,3).
ARM_ASF = """\
:version 1.10
:name arm
:units
  mass 1.0
  length 0.45
  angle deg
:root
  order TX TY TZ RX RY RZ
  axis XYZ
  position 0 0 0
  orientation 0 0 0
:bonedata
  begin
    id 1
    name hip
    direction 1 0 0
    length 0
    axis 0 0 0 XYZ
  end
  begin
    id 2
    name arm
    direction 0 0 1
    length 2
    axis 0 0 90 XYZ
    dof rx
    limits (-180 180)
  end
  begin
    id 3
    name hand
    direction 0 0 1
    length 1
    axis 0 0 0 XYZ
  end
:hierarchy
  begin
    root hip
    hip arm
    arm hand
  end
"""
ARM_AMC = """\
:FULLY-SPECIFIED
:DEGREES
1
root 1 2 3 0 0 0
arm 90
"""
# The written file: the root's six channels (1 2 3, then Z Y X = 0 0 0), hip 0 0 0, arm's
# Zrotation Yrotation Xrotation = 0 90 0 (its local rotation Ry(90)), hand 0 0 0.
ARM_ROW = [1, 2, 3, 0, 0, 0, 0, 0, 0, 0, 90, 0, 0, 0, 0]


def run_cli(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "ikviewer", *map(str, args)], cwd=REPO_ROOT,
                          capture_output=True, text=True, timeout=120, check=False)


@pytest.fixture
def arm(tmp_path: Path) -> tuple[Path, Path]:
    asf, amc = tmp_path / "arm.asf", tmp_path / "arm.amc"
    asf.write_text(ARM_ASF)
    amc.write_text(ARM_AMC)
    return asf, amc


def test_hand_worked_file_structure_and_values(arm: tuple[Path, Path], tmp_path: Path) -> None:
    """The tiny clip gives the hand-worked hierarchy, channels and row (6 decimals)."""
    asf, amc = arm
    out = tmp_path / "arm.bvh"
    done = run_cli("convert", asf, "--motion", amc, "--out", out)
    assert done.returncode == 0, done.stderr
    text = out.read_text()
    lines = [line.strip() for line in text.splitlines()]
    assert lines[:5] == ["HIERARCHY", "ROOT root", "{", "OFFSET 0.000000 0.000000 0.000000",
                         "CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation "
                         "Xrotation"]
    assert [line for line in lines if line.startswith("JOINT")] == \
        ["JOINT hip", "JOINT arm", "JOINT hand"]
    assert lines.count("CHANNELS 3 Zrotation Yrotation Xrotation") == 3  # DOF-less bones too
    offsets = [line for line in lines if line.startswith("OFFSET")]
    assert offsets[3:] == ["OFFSET 0.000000 0.000000 2.000000",  # hand: arm's tail
                           "OFFSET 0.000000 0.000000 1.000000"]  # End Site: hand's tail
    assert lines[-3:] == ["Frames: 1", "Frame Time: 0.008333333333",
                          " ".join(f"{v:.6f}" for v in ARM_ROW)]


def test_hand_worked_positions_read_back(arm: tuple[Path, Path], tmp_path: Path) -> None:
    """Read back, the joints sit where the hand working puts the ASF bones."""
    asf, amc = arm
    out = tmp_path / "arm.bvh"
    run_cli("convert", asf, "--motion", amc, "--out", out)
    bvh = read_bvh(out)
    start = forward_kinematics_batch(bvh.skeleton, bvh.motion.frames).start_world[0]
    names = bvh.skeleton.names
    assert names == ("root", "hip", "arm", "hand", "hand_end")
    np.testing.assert_allclose(start, [[1, 2, 3], [1, 2, 3], [1, 2, 3], [3, 2, 3], [4, 2, 3]],
                               atol=1e-6)


def test_end_site_names_avoid_a_bone_named_like_one() -> None:
    """A leaf 'hand' beside a bone 'hand_end': the End Site becomes 'hand_end2'."""
    text = ARM_ASF.replace("    name hip\n", "    name hand_end\n").replace(
        "root hip\n    hip arm", "root hand_end\n    hand_end arm")
    skeleton = parse_asf(text)
    bvh = asf_to_bvh(parse_amc(ARM_AMC, skeleton))
    assert bvh.skeleton.metadata["bvh_end_sites"] == ("hand_end2",)
    assert parse_bvh(format_bvh(bvh, 6)).skeleton.names == \
        ("root", "hand_end", "arm", "hand", "hand_end2")


def test_rest_pose_without_motion_is_one_frame(arm: tuple[Path, Path], tmp_path: Path) -> None:
    """No --motion: one frame of the rest pose, at 120 fps."""
    asf, _ = arm
    out = tmp_path / "rest.bvh"
    done = run_cli("convert", asf, "--out", out)
    assert done.returncode == 0, done.stderr
    bvh = read_bvh(out)
    assert bvh.motion.n_frames == 1 and bvh.motion.frame_time_s == pytest.approx(1 / 120, 1e-6)
    assert "1 frame at 120 fps" in done.stdout
    np.testing.assert_array_equal(bvh.motion.frames, 0.0)


def test_frame_rate_from_the_amc_or_the_option(arm: tuple[Path, Path], tmp_path: Path) -> None:
    """:SAMPLES-PER-SECOND 60 in the AMC gives 60 fps; --fps 30 overrides it."""
    asf, amc = arm
    amc.write_text(":SAMPLES-PER-SECOND 60\n" + ARM_AMC)
    out = tmp_path / "rate.bvh"
    run_cli("convert", asf, "--motion", amc, "--out", out)
    assert read_bvh(out).motion.frame_time_s == pytest.approx(1 / 60, rel=1e-9)
    run_cli("convert", asf, "--motion", amc, "--out", out, "--fps", "30")
    assert read_bvh(out).motion.frame_time_s == pytest.approx(1 / 30, rel=1e-9)


@pytest.mark.parametrize(("units", "factor"), [("m", 1 / 0.45 * 0.0254), ("cm", 1 / 0.45 * 2.54)])
def test_units_option_scales_every_length(arm, tmp_path: Path, units: str, factor: float) -> None:
    """--units m|cm multiplies every position by the ASF's metres per unit (x 100 for cm)."""
    asf, amc = arm
    out = tmp_path / "scaled.bvh"
    done = run_cli("convert", asf, "--motion", amc, "--out", out, "--units", units)
    assert done.returncode == 0, done.stderr
    bvh = read_bvh(out)
    start = forward_kinematics_batch(bvh.skeleton, bvh.motion.frames).start_world[0]
    np.testing.assert_allclose(start[-1], factor * np.array([4, 2, 3]), atol=1e-6)


@pytest.mark.parametrize(("args", "words"), [
    (["--out", "x.txt"], "--out must name a .bvh, .glb or .gltf"),
    (["--out", "x.bvh", "--decimals", "3"], "--decimals must be 6..15"),
])
def test_bad_options_exit_2(arm: tuple[Path, Path], tmp_path: Path, args, words) -> None:
    """A wrong output type or too few decimals: exit 2 and a one-line reason."""
    asf, _ = arm
    done = run_cli("convert", asf, *[str(tmp_path / a) if a.startswith("x.") else a
                                     for a in args])
    assert done.returncode == 2 and words in done.stderr


def test_refusals(tmp_path: Path) -> None:
    """BVH input, translation DOFs below the root, metres without :units length."""
    bvh = tmp_path / "in.bvh"
    bvh.write_text((Path(__file__).parent / "data" / "root_offset.bvh").read_text())
    done = run_cli("convert", bvh, "--out", tmp_path / "out.bvh")
    assert done.returncode == 2 and "writes BVH from an ASF skeleton" in done.stderr
    sliding = parse_asf(ARM_ASF.replace("    dof rx\n    limits (-180 180)\n",
                                        "    dof tx rx\n    limits (-1 1)\n (-180 180)\n"))
    with pytest.raises(UsageError, match="translation DOFs"):
        asf_to_bvh(parse_amc(ARM_AMC.replace("arm 90", "arm 0.5 90"), sliding))
    asf = tmp_path / "nounits.asf"
    asf.write_text(ARM_ASF.replace("  length 0.45\n", ""))
    done = run_cli("convert", asf, "--out", tmp_path / "out.bvh", "--units", "m")
    assert done.returncode == 2 and "length unit in metres is unknown" in done.stderr


def test_never_overwrites_an_input(arm: tuple[Path, Path]) -> None:
    """--out naming the ASF itself is refused."""
    asf, amc = arm
    target = asf.with_suffix(".bvh")
    target.symlink_to(asf)
    done = run_cli("convert", asf, "--motion", amc, "--out", target)
    assert done.returncode == 2 and "refusing to overwrite" in done.stderr
    assert asf.read_text() == ARM_ASF


# ---- the CMU clips -----------------------------------------------------------------------------

CLIPS = [("02.asf", "02_01.amc"), ("07-walk.asf", "07_05-walk.amc")]


def asf_points(loaded, bvh_skeleton) -> np.ndarray:
    """(F, n_bvh, 3) where each BVH joint must be: its bone's start; an End Site: the tip."""
    fk = forward_kinematics_batch(loaded.skeleton, loaded.motion.frames)
    columns = []
    for bone in bvh_skeleton.bones:
        if loaded.skeleton.has_bone(bone.name):
            columns.append(fk.start_world[:, loaded.skeleton.index(bone.name)])
        else:
            owner = bvh_skeleton.bones[bone.parent].name
            columns.append(fk.end_world[:, loaded.skeleton.index(owner)])
    return np.stack(columns, axis=1)


@pytest.fixture(scope="module", params=CLIPS, ids=[c[1] for c in CLIPS])
def converted(request, tmp_path_factory) -> tuple[object, Path]:
    """(loaded ASF/AMC, written BVH path) for one CMU clip."""
    asf, amc = (mocap_file(name) for name in request.param)
    out = tmp_path_factory.mktemp("convert") / (Path(request.param[1]).stem + ".bvh")
    done = run_cli("convert", asf, "--motion", amc, "--out", out)
    assert done.returncode == 0, done.stderr
    return load(asf, amc), out


def test_cmu_clip_fk_equals_the_asf_amc_on_every_frame(converted) -> None:
    """Every joint of every frame within 1e-4 file units of the ASF/AMC FK (both readings)."""
    loaded, out = converted
    for positions in ("add", "replace"):
        bvh = read_bvh(out, positions)
        assert bvh.motion.n_frames == loaded.motion.n_frames
        start = forward_kinematics_batch(bvh.skeleton, bvh.motion.frames).start_world
        assert np.abs(start - asf_points(loaded, bvh.skeleton)).max() < 1e-4


def test_cmu_clip_layout(converted) -> None:
    """Names are the ASF's, position channels on the root only, root OFFSET 0, 120 fps."""
    loaded, out = converted
    bvh = read_bvh(out)
    skeleton = bvh.skeleton
    assert [n for n in skeleton.names if n not in skeleton.metadata["bvh_end_sites"]] == \
        list(loaded.skeleton.names)
    assert skeleton.root.name == "root" and not skeleton.root.offset.any()
    assert [b.name for b in skeleton.bones if any(not d.is_rotation for d in b.dofs)] == ["root"]
    assert bvh.motion.frame_time_s == pytest.approx(1 / 120, rel=1e-6)
    leaves = [b.name for b in loaded.skeleton.bones if not b.children]
    assert [skeleton.bones[skeleton.bone(e).parent].name
            for e in skeleton.metadata["bvh_end_sites"]] == leaves


def test_cmu_clip_in_bvhio_has_the_same_world_positions(converted) -> None:
    """bvhio (an independent reader, float32) puts every joint within 1e-4 of the ASF FK."""
    bvhio = pytest.importorskip("bvhio")
    loaded, out = converted
    root = bvhio.readAsHierarchy(str(out))
    joints = [joint for joint, _, _ in root.layout()]
    expected = asf_points(loaded, read_bvh(out).skeleton)
    names = read_bvh(out).skeleton.names
    assert {j.Name for j in joints} == set(loaded.skeleton.names)
    columns = [names.index(j.Name) for j in joints]
    worst = 0.0
    for frame in range(0, loaded.motion.n_frames, 7):
        root.loadPose(frame, recursive=True)
        got = np.array([list(j.PositionWorld) for j in joints])
        worst = max(worst, float(np.abs(got - expected[frame, columns]).max()))
    assert worst < 1e-4
