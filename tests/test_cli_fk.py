"""Tests for `ikviewer fk` (ikviewer.commands.fk) run as a subprocess, and for formats.load."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO_ROOT, mocap_file
from test_amc import TINY_AMC, TINY_C

from ikviewer.errors import PoseError, SkeletonFormatError, UsageError
from ikviewer.formats import load, pose_for_frame

# Two rows. Row 1 is the rest pose: hips (0,0,0), arm (1,0,0), arm_end (1,2,0).
# Row 2: hips at (1,2,3) turned Rz(90): arm = (1,2,3) + Rz(90)(1,0,0) = (1,3,3);
# arm_end = (1,3,3) + Rz(90)(0,2,0) = (1,3,3) + (-2,0,0) = (-1,3,3).
TINY_BVH = """\
HIERARCHY
ROOT hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT arm
  {
    OFFSET 1 0 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 0 2 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0083333
0 0 0 0 0 0 0 0 0
1 2 3 90 0 0 0 0 0
"""


def run_fk(*args: str | Path) -> subprocess.CompletedProcess[str]:
    """Run `python -m ikviewer fk ARGS` from the repository root."""
    return subprocess.run(
        [sys.executable, "-m", "ikviewer", "fk", *map(str, args)],
        cwd=REPO_ROOT, capture_output=True, text=True, timeout=60, check=False,
    )


@pytest.fixture
def tiny(tmp_path: Path) -> tuple[Path, Path]:
    """The hand-made ASF (root, a, b, c) and its two-frame AMC (frames 10 and 11)."""
    asf, amc = tmp_path / "tiny.asf", tmp_path / "tiny.amc"
    asf.write_text(TINY_C)
    amc.write_text(TINY_AMC)
    return asf, amc


def test_fk_asf_frame_by_hand(tiny: tuple[Path, Path]) -> None:
    """Frame 10: root (1,0,0); tips a (1,0,-2), b (1,0,-1), c (2,0,-1) (worked in test_amc)."""
    asf, amc = tiny
    done = run_fk(asf, "--motion", amc, "--frame", "10", "--json")
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert list(out) == ["bones"]
    bones = out["bones"]
    assert list(bones) == ["root", "a", "b", "c"]
    assert set(bones["a"]) == {"start", "end"}
    expected = {"root": ([1, 0, 0], [1, 0, 0]), "a": ([1, 0, 0], [1, 0, -2]),
                "b": ([1, 0, -2], [1, 0, -1]), "c": ([1, 0, -1], [2, 0, -1])}
    for name, (start, end) in expected.items():
        np.testing.assert_allclose(bones[name]["start"], start, atol=1e-12)
        np.testing.assert_allclose(bones[name]["end"], end, atol=1e-12)


def test_fk_asf_default_frame_is_first(tiny: tuple[Path, Path]) -> None:
    """With --motion and no --frame the first frame (numbered 10) is used."""
    asf, amc = tiny
    with_frame = json.loads(run_fk(asf, "--motion", amc, "--frame", "10", "--json").stdout)
    default = json.loads(run_fk(asf, "--motion", amc, "--json").stdout)
    assert default == with_frame


def test_fk_asf_rest_pose(tiny: tuple[Path, Path]) -> None:
    """Without --motion: rest pose; a to (2,0,0), b to (2,1,0), c to (2,1,1)."""
    asf, _ = tiny
    done = run_fk(asf, "--json")
    assert done.returncode == 0, done.stderr
    bones = json.loads(done.stdout)["bones"]
    assert bones["root"] == {"start": [0.0, 0.0, 0.0], "end": [0.0, 0.0, 0.0]}
    np.testing.assert_allclose(bones["b"]["end"], [2, 1, 0], atol=1e-12)
    np.testing.assert_allclose(bones["c"]["end"], [2, 1, 1], atol=1e-12)


def test_fk_missing_frame_exits_2(tiny: tuple[Path, Path]) -> None:
    """A frame number the AMC lacks gives exit 2, one 'ikviewer: error:' line, no traceback."""
    asf, amc = tiny
    done = run_fk(asf, "--motion", amc, "--frame", "1", "--json")
    assert done.returncode == 2
    assert done.stdout == ""
    assert done.stderr.startswith("ikviewer: error: frame 1 does not exist")
    assert "Traceback" not in done.stderr and done.stderr.count("\n") == 1


def test_fk_frame_without_motion_exits_2(tiny: tuple[Path, Path]) -> None:
    """--frame on an ASF without --motion is a usage error with exit 2."""
    asf, _ = tiny
    done = run_fk(asf, "--frame", "3", "--json")
    assert done.returncode == 2 and "--motion" in done.stderr
    assert "Traceback" not in done.stderr


def test_fk_malformed_asf_exact_stderr(tmp_path: Path) -> None:
    """A malformed ASF: exit 2 and stderr is exactly 'path:line: message'."""
    bad = tmp_path / "bad.asf"
    bad.write_text(TINY_C.replace("length 2", "length two"))
    done = run_fk(bad, "--json")
    assert done.returncode == 2
    line = TINY_C.split("\n").index("    length 2") + 1
    assert done.stderr == f"{bad}:{line}: length: expected a number, found 'two'\n"


def test_fk_malformed_amc_exact_stderr(tiny: tuple[Path, Path]) -> None:
    """A bone the skeleton lacks in the AMC: exit 2 with 'amcpath:line: message'."""
    asf, amc = tiny
    amc.write_text(TINY_AMC.replace("a 90", "zz 90"))
    done = run_fk(asf, "--motion", amc, "--json")
    assert done.returncode == 2
    line = TINY_AMC.split("\n").index("a 90") + 1
    assert done.stderr == f"{amc}:{line}: bone 'zz' is not in skeleton 'tiny'\n"


@pytest.mark.parametrize("name", ["absent.asf", "notes.txt"])
def test_fk_missing_or_unknown_file_exits_2(tmp_path: Path, name: str) -> None:
    """A missing file or an unknown extension gives exit 2 and a 'path: message' (no line 0)."""
    path = tmp_path / name
    if name.endswith(".txt"):
        path.write_text("hello\n")
    done = run_fk(path, "--json")
    assert done.returncode == 2
    assert done.stderr.startswith(f"{path}: ") and "Traceback" not in done.stderr
    assert ":0:" not in done.stderr
    if name == "absent.asf":
        assert done.stderr == f"{path}: cannot read file (No such file or directory)\n"


def test_fk_bvh_joints_by_hand(tmp_path: Path) -> None:
    """BVH: {"joints": ...} keyed by joint, End Site as 'arm_end'; rows 1 and 2 by hand."""
    path = tmp_path / "tiny.bvh"
    path.write_text(TINY_BVH)
    rest = run_fk(path, "--json")
    assert rest.returncode == 0, rest.stderr
    joints = json.loads(rest.stdout)["joints"]
    assert list(joints) == ["hips", "arm", "arm_end"]
    np.testing.assert_allclose(joints["arm_end"], [1, 2, 0], atol=1e-12)
    second = json.loads(run_fk(path, "--frame", "2", "--json").stdout)["joints"]
    np.testing.assert_allclose(second["hips"], [1, 2, 3], atol=1e-12)
    np.testing.assert_allclose(second["arm"], [1, 3, 3], atol=1e-12)
    np.testing.assert_allclose(second["arm_end"], [-1, 3, 3], atol=1e-12)
    missing = run_fk(path, "--frame", "3", "--json")
    assert missing.returncode == 2 and missing.stderr.startswith("ikviewer: error: frame 3")


def test_fk_real_02_frame_5() -> None:
    """02.asf + 02_01.amc frame 5: 31 bones; root at the AMC line '10.3841 16.6488 -29.3447'."""
    done = run_fk(mocap_file("02.asf"), "--motion", mocap_file("02_01.amc"), "--frame", "5",
                  "--json")
    assert done.returncode == 0, done.stderr
    bones = json.loads(done.stdout)["bones"]
    assert len(bones) == 31 and "lhipjoint" in bones
    assert bones["root"]["start"] == bones["root"]["end"] == [10.3841, 16.6488, -29.3447]
    for name in ("lfemur", "ltibia", "head"):  # a child starts where its parent ends
        parent = {"lfemur": "lhipjoint", "ltibia": "lfemur", "head": "upperneck"}[name]
        np.testing.assert_allclose(bones[name]["start"], bones[parent]["end"], atol=1e-12)
    femur = np.subtract(bones["lfemur"]["end"], bones["lfemur"]["start"])
    assert np.linalg.norm(femur) == pytest.approx(7.59371 * np.linalg.norm([0.34202, -0.939693]))


# ---- formats.load / pose_for_frame -------------------------------------------------------
def test_load_and_pose_rules(tiny: tuple[Path, Path], tmp_path: Path) -> None:
    """load dispatches by extension; pose_for_frame follows the fk/solve frame rule."""
    asf, amc = tiny
    bare = load(asf)
    assert bare.motion is None and bare.motion_path is None and bare.path == asf
    assert not pose_for_frame(bare, None).values.any()
    with pytest.raises(UsageError):
        pose_for_frame(bare, 10)
    with_motion = load(asf, amc)
    assert with_motion.motion_path == amc
    np.testing.assert_array_equal(pose_for_frame(with_motion, None).values,
                                  with_motion.motion.frames[0])
    np.testing.assert_array_equal(pose_for_frame(with_motion, 11).values,
                                  with_motion.motion.frames[1])
    with pytest.raises(PoseError):
        pose_for_frame(with_motion, 2)
    bvh = tmp_path / "tiny.BVH"
    bvh.write_text(TINY_BVH)
    loaded = load(bvh)
    assert loaded.skeleton.source_format == "bvh"
    np.testing.assert_array_equal(pose_for_frame(loaded, 2).values, loaded.motion.frames[1])
    assert not pose_for_frame(loaded, None).values.any()
    with pytest.raises(PoseError):
        pose_for_frame(loaded, 0)
    with pytest.raises(UsageError):
        load(bvh, amc)


def test_load_errors_are_format_errors(tmp_path: Path) -> None:
    """Unknown extension, missing file, directory and bad UTF-8 all give SkeletonFormatError."""
    (tmp_path / "x.txt").write_text("x")
    (tmp_path / "dir.asf").mkdir()
    (tmp_path / "bad.bvh").write_bytes(b"HIERARCHY\n\xff\xfe\n")
    for name in ("x.txt", "absent.asf", "absent.bvh", "dir.asf", "bad.bvh"):
        with pytest.raises(SkeletonFormatError):
            load(tmp_path / name)


def test_fk_into_a_closed_pipe_exits_quietly(tiny: tuple[Path, Path]) -> None:
    """`ikviewer fk ... | head -c 0`: no traceback on stderr, exit 141 (128 + SIGPIPE)."""
    asf, _ = tiny
    reader, writer = os.pipe()
    os.close(reader)  # nobody will read: the first write fails with EPIPE
    try:
        done = subprocess.run(
            [sys.executable, "-m", "ikviewer", "fk", str(asf), "--json"], cwd=REPO_ROOT,
            stdout=writer, stderr=subprocess.PIPE, text=True, timeout=60, check=False,
        )
    finally:
        os.close(writer)
    assert done.stderr == ""
    assert done.returncode == 141


@pytest.mark.parametrize("offset", ["1e308", "1e13"])
def test_fk_overflowing_numbers_exit_2_with_one_line(tmp_path: Path, offset: str) -> None:
    """Finite but huge numbers: exit 2, one stderr line, never NaN/Infinity JSON on stdout."""
    path = tmp_path / "huge.bvh"
    path.write_text(TINY_BVH.replace("OFFSET 1 0 0", f"OFFSET {offset} 0 0")
                    .replace("1 2 3 90 0 0", f"{offset} 2 3 90 0 0"))
    done = run_fk(path, "--frame", "2", "--json")
    assert (done.returncode, done.stdout) == (2, "")
    assert done.stderr.startswith("ikviewer: error: the pose's world positions")
    assert done.stderr.count("\n") == 1


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full (Linux)")
def test_fk_into_a_full_disk_exits_2_with_one_line(tiny: tuple[Path, Path]) -> None:
    """Output to a full device: exit 2 and one 'cannot write the output' line, no traceback."""
    asf, _ = tiny
    with open("/dev/full", "w") as full:
        done = subprocess.run(
            [sys.executable, "-m", "ikviewer", "fk", str(asf), "--json"], cwd=REPO_ROOT,
            stdout=full, stderr=subprocess.PIPE, text=True, timeout=60, check=False,
        )
    assert done.returncode == 2
    assert done.stderr == "ikviewer: error: cannot write the output: No space left on device\n"


def test_fk_without_json_prints_a_readable_table(tiny: tuple[Path, Path]) -> None:
    """No --json: exit 0, a header line and one line per bone with its tip, 4 decimals."""
    asf, amc = tiny
    done = run_fk(asf, "--motion", amc, "--frame", "10")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == "tiny.asf (ASF, 4 bones), frame 10 of tiny.amc"
    tips = json.loads(run_fk(asf, "--motion", amc, "--frame", "10", "--json").stdout)["bones"]
    for name, record in tips.items():
        row = next(line for line in lines if line.split()[:1] == [name])
        shown = [float(v) for v in row.split("(")[1].rstrip(")").split(",")]
        np.testing.assert_allclose(shown, record["end"], atol=5e-5)
    assert "--json" in lines[-1]


def test_fk_json_output_is_unchanged_by_the_summary(tiny: tuple[Path, Path]) -> None:
    """With --json stdout is exactly one JSON line, as before."""
    asf, _ = tiny
    done = run_fk(asf, "--json")
    assert done.stdout.count("\n") == 1 and done.stdout.startswith('{"bones": {"root": ')


def test_fk_without_file_uses_the_built_in_skeleton() -> None:
    """No FILE: the built-in skeleton and its rest AMC, as `view` and `render` open."""
    from ikviewer.kinematics.fk import forward_kinematics
    from ikviewer.resources import default_motion_path, default_skeleton_path

    done = run_fk("--json")
    assert done.returncode == 0, done.stderr
    bones = json.loads(done.stdout)["bones"]
    loaded = load(default_skeleton_path(), default_motion_path())
    fk = forward_kinematics(loaded.skeleton, loaded.motion.frames[0])
    np.testing.assert_allclose(bones["rhand"]["end"], fk.end_world[loaded.skeleton.index("rhand")])
    assert run_fk().stdout.startswith("default.asf (ASF, 31 bones), frame ")


def test_fk_summary_of_a_bvh_names_the_convention() -> None:
    """A BVH summary says which position convention was used."""
    path = Path(__file__).resolve().parent / "data" / "blender_style.bvh"
    first = run_fk(path).stdout.splitlines()[0]
    assert first == "blender_style.bvh (BVH, 4 joints and End Sites, positions replace), row 1 of 2"
