"""Tests for ikviewer.formats.amc: hand-made motions, errors, real CMU clips, round trip."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import mocap_file
from test_asf import TINY, expected_line

from ikviewer.errors import PoseError, SkeletonFormatError, UsageError
from ikviewer.formats.amc import format_amc, parse_amc, read_amc, write_amc
from ikviewer.formats.asf import parse_asf, read_asf
from ikviewer.kinematics.fk import forward_kinematics, forward_kinematics_batch
from ikviewer.model import Motion

# TINY plus a dof-less leaf "c" under b (to check that dof-less bones may be absent).
TINY_C = TINY.replace(":hierarchy", """\
  begin
    id 3
    name c
    direction 0 0 1
    length 1
    axis 0 0 0 XYZ
  end
:hierarchy""").replace("    a b\n", "    a b\n    b c\n")

# Frames numbered 10 and 11, bones in a different order from the ASF, c absent/empty.
TINY_AMC = """\
#!OML:ASF tiny.asf
:FULLY-SPECIFIED
:DEGREES
10
b 90
root 1 0 0 0 0 0
a 90
11
root 0 0 0 0 90 0
c
a 0
b 0
"""


def test_frames_numbered_as_in_file_and_matched_by_name() -> None:
    """Frame numbers 10, 11 are kept; values land in the right bones whatever their order."""
    skeleton = parse_asf(TINY_C)
    motion = parse_amc(TINY_AMC, skeleton)
    assert motion.frame_numbers.tolist() == [10, 11]
    np.testing.assert_allclose(motion.frames[0], [1, 0, 0, 0, 0, 0, math.pi / 2, math.pi / 2])
    np.testing.assert_allclose(motion.frames[1], [0, 0, 0, 0, math.pi / 2, 0, 0, 0])
    assert motion.pose(11).bone_values("root")[4] == pytest.approx(math.pi / 2)
    with pytest.raises(PoseError):
        motion.pose(1)


def test_hand_worked_positions_of_frame_10() -> None:
    """Frame 10 (root (1,0,0), a 90, b 90): tips (1,0,-2), (1,0,-1) as in test_asf; c's tip.

    c: G_c = G_b = Ry(90) Rz(90); Rz(90)(0,0,1) = (0,0,1); Ry(90)(0,0,1) = (1,0,0);
    c's tip is b's tip (1,0,-1) + (1,0,0) = (2,0,-1).
    """
    skeleton = parse_asf(TINY_C)
    result = forward_kinematics(skeleton, parse_amc(TINY_AMC, skeleton).pose(10).values)
    np.testing.assert_allclose(result.end_world[1:], [[1, 0, -2], [1, 0, -1], [2, 0, -1]],
                               atol=1e-12)


def test_values_follow_dof_line_order_but_product_follows_axis() -> None:
    """dof 'rz rx' takes values as rz, rx; axis XYZ still makes M = Rz Rx (x applied first).

    'a 90 90' on a +z bone of length 2: Rx(90)(0,0,1) = (0,-1,0); Rz(90)(0,-1,0) = (1,0,0),
    so the tip is (2,0,0). (Rx Rz would give (0,-2,0).)
    """
    text = TINY.replace("    dof rx\n    limits (-90 90)\n", "    dof rz rx\n").replace(
        "direction 1 0 0", "direction 0 0 1").replace("axis 0 0 90 XYZ", "axis 0 0 0 XYZ")
    skeleton = parse_asf(text)
    motion = parse_amc("1\nroot 0 0 0 0 0 0\na 90 90\nb 0\n", skeleton)
    end = forward_kinematics(skeleton, motion.frames[0]).end_world
    np.testing.assert_allclose(end[1], [2, 0, 0], atol=1e-12)


def test_zyx_axis_bone_by_hand() -> None:
    """axis 90 0 0 ZYX, dof rx ry rz, 'a 90 0 90': tips (0,-2,0) and (0,-2,1) as worked here.

    C = Rx(90). ZYX applies z first, so M = Rx(90) Ry(0) Rz(90). a's tip, d = (1,0,0):
      C.T d = (1,0,0); Rz(90) -> (0,1,0); Rx(90) -> (0,0,1); C -> (0,-1,0); times 2.
    b (child, rz = 0) turns with G_a = C M C.T; its direction (0,1,0):
      C.T -> (0,0,-1); Rz(90) -> (0,0,-1); Rx(90) -> (0,1,0); C -> (0,0,1).
    Wrong conventions land elsewhere: M = Rz Ry Rx (the XYZ order) gives a's tip (0,0,2),
    G = C.T M C gives (0,2,0), and ignoring C gives (0,0,2).
    """
    text = TINY.replace("    axis 0 0 90 XYZ\n    dof rx\n    limits (-90 90)\n",
                        "    axis 90 0 0 ZYX\n    dof rx ry rz\n")
    skeleton = parse_asf(text)
    assert skeleton.bone("a").rotation_order == "xyz"
    motion = parse_amc("1\nroot 0 0 0 0 0 0\na 90 0 90\nb 0\n", skeleton)
    end = forward_kinematics(skeleton, motion.frames[0]).end_world
    np.testing.assert_allclose(end[1:], [[0, -2, 0], [0, -2, 1]], atol=1e-12)


def test_radians_header_and_rad_skeleton() -> None:
    """:RADIANS values are taken as radians; a rad skeleton without header is radians too."""
    skeleton = parse_asf(TINY_C)
    text = ":RADIANS\n1\nroot 0 0 0 0 0 0\na 1.5\nb -0.25\n"
    np.testing.assert_allclose(parse_amc(text, skeleton).frames[0][6:], [1.5, -0.25])
    rad = parse_asf(TINY_C.replace("angle deg", "angle rad").replace("(-90 90)", "(-2 2)"))
    no_header = "1\nroot 0 0 0 0 0 0\na 1.5\nb -0.25\n"
    np.testing.assert_allclose(parse_amc(no_header, rad).frames[0][6:], [1.5, -0.25])


def test_translations_never_scaled() -> None:
    """Root translations stay in file units while rotations are converted from degrees."""
    skeleton = parse_asf(TINY_C)
    motion = parse_amc("1\nroot 90 180 -45 90 180 -45\na 0\nb 0\n", skeleton)
    np.testing.assert_allclose(motion.frames[0][:6], [90, 180, -45, math.pi / 2, math.pi,
                                                      -math.pi / 4])


def test_crlf_comments_and_parentheses() -> None:
    """CRLF, comments and trailing white space do not change the values."""
    skeleton = parse_asf(TINY_C)
    messy = "\r\n".join(line + "  # note" if line and line[0] != ":" else line
                        for line in TINY_AMC.split("\n"))
    np.testing.assert_array_equal(parse_amc(messy, skeleton).frames,
                                  parse_amc(TINY_AMC, skeleton).frames)


def test_root_line_in_any_case() -> None:
    """An exporter's `ROOT 1 0 0 ...` line fills the root like `root 1 0 0 ...`."""
    skeleton = parse_asf(TINY_C)
    upper = TINY_AMC.replace("\nroot ", "\nROOT ")
    assert "ROOT 1 0 0" in upper
    np.testing.assert_array_equal(parse_amc(upper, skeleton).frames,
                                  parse_amc(TINY_AMC, skeleton).frames)


AMC_ERRORS = [
    ("empty", "", 1, "empty file"),
    ("headers only", ":FULLY-SPECIFIED\n:DEGREES\n", 2, "no frames"),
    ("unknown bone", TINY_AMC.replace("a 90", "zz 90"), "zz 90", "bone 'zz' is not in"),
    ("too many values", TINY_AMC.replace("a 90", "a 90 1"), "a 90 1", "found 2 values"),
    ("too few values", TINY_AMC.replace("root 1 0 0 0 0 0", "root 1 0 0"), "root 1 0 0",
     "has 6 DOFs, found 3"),
    ("data before frame", TINY_AMC.replace("10\n", ""), "b 90", "before the first frame"),
    ("non-number", TINY_AMC.replace("a 90", "a ninety"), "ninety", "found 'ninety'"),
    ("nan", TINY_AMC.replace("a 90", "a nan"), "10", "not finite"),
    ("missing bone", TINY_AMC.replace("b 0\n", ""), -1, "frame 11 has no values for b"),
    ("missing bone mid-file", TINY_AMC.replace("a 90\n", ""), "11", "frame 10 has no values"),
    ("bone twice", TINY_AMC.replace("a 0", "a 0\na 1"), "a 1", "appears twice"),
    ("frame repeated", TINY_AMC.replace("11\n", "10\n"), ("root 0 0 0 0 90 0", -1),
     "frame number 10 repeated"),
    ("dofless with values", TINY_AMC.replace("\nc\n", "\nc 1\n"), "c 1", "has no DOFs"),
    ("header after data", TINY_AMC + ":DEGREES\n", -1, "after frame data"),
    ("binary", TINY_AMC.replace("a 0", "a \x01"), "\x01", "control character"),
]


@pytest.mark.parametrize(("text", "where", "message"), [c[1:] for c in AMC_ERRORS],
                         ids=[c[0] for c in AMC_ERRORS])
def test_amc_errors(text: str, where: int | str | tuple[str, int], message: str) -> None:
    """Each malformed AMC raises SkeletonFormatError at the right line with a plain message."""
    skeleton = parse_asf(TINY_C)
    with pytest.raises(SkeletonFormatError) as info:
        parse_amc(text, skeleton, "bad.amc")
    assert message in info.value.message
    expected = expected_line(text, where)
    assert info.value.line == expected
    assert str(info.value).startswith(f"bad.amc:{expected}: ")


def test_round_trip_tiny() -> None:
    """parse -> format -> parse gives the same frames and numbers (to 1e-12)."""
    skeleton = parse_asf(TINY_C)
    motion = parse_amc(TINY_AMC, skeleton)
    again = parse_amc(format_amc(motion), skeleton)
    np.testing.assert_array_equal(again.frame_numbers, motion.frame_numbers)
    np.testing.assert_allclose(again.frames, motion.frames, rtol=1e-12, atol=1e-12)


def test_round_trip_generated_random_motion() -> None:
    """Random radians on the 02 skeleton survive format -> parse to 1e-9."""
    skeleton = read_asf(mocap_file("02.asf"))
    rng = np.random.default_rng(7)
    frames = rng.uniform(-3, 3, size=(20, skeleton.n_dofs)) * rng.choice([1e-6, 1, 100], 62)
    motion = Motion(skeleton, frames, np.arange(5, 25))
    text = format_amc(motion)
    assert text.split("\n")[1:3] == [":FULLY-SPECIFIED", ":DEGREES"]
    again = parse_amc(text, skeleton)
    np.testing.assert_array_equal(again.frame_numbers, np.arange(5, 25))
    np.testing.assert_allclose(again.frames, frames, rtol=1e-12, atol=1e-12)


def test_format_writes_radians_for_rad_skeleton() -> None:
    """A rad skeleton's motion is written under :RADIANS with the values unchanged."""
    skeleton = parse_asf(TINY_C.replace("angle deg", "angle rad").replace("(-90 90)", "(-2 2)"))
    motion = Motion(skeleton, [[1, 2, 3, 0.5, 0.25, 0.125, 1.5, -1]], [1])
    text = format_amc(motion)
    assert ":RADIANS" in text and "a 1.5" in text
    np.testing.assert_array_equal(parse_amc(text, skeleton).frames, motion.frames)


def test_write_amc_protects_input(tmp_path) -> None:
    """write_amc writes a readable file and refuses to overwrite the protected input."""
    skeleton = parse_asf(TINY_C)
    source = tmp_path / "in.amc"
    source.write_text(TINY_AMC)
    motion = read_amc(source, skeleton)
    out = tmp_path / "out.amc"
    write_amc(out, motion, protect=(source,))
    np.testing.assert_allclose(read_amc(out, skeleton).frames, motion.frames, atol=1e-12)
    with pytest.raises(UsageError):
        write_amc(source, motion, protect=(source,))
    assert source.read_text() == TINY_AMC


# ---- real files --------------------------------------------------------------------------
def test_real_02_01_numbers() -> None:
    """02_01.amc: 343 frames numbered 1..343 and values read by eye in the file."""
    skeleton = read_asf(mocap_file("02.asf"))
    motion = read_amc(mocap_file("02_01.amc"), skeleton)
    assert motion.n_frames == 343
    assert motion.frame_numbers.tolist() == list(range(1, 344))
    first = motion.pose(1).to_file_units()
    np.testing.assert_allclose(first["root"], [10.4194, 16.7048, -30.1003, -2.48972, -9.82194,
                                               -3.00914])
    np.testing.assert_allclose(first["lowerback"], [7.86573, 1.57272, 6.3571])
    np.testing.assert_allclose(first["lfemur"], [-28.0191, -1.02078, -20.1783])
    np.testing.assert_allclose(first["rclavicle"], [-1.6201e-014, -1.43125e-014])
    assert "lhipjoint" not in first
    last = motion.pose(343).to_file_units()
    np.testing.assert_allclose(last["root"][:3], [11.0237, 17.502, 29.4538])
    np.testing.assert_allclose(last["rtoes"], [-10.693])
    np.testing.assert_allclose(last["lfemur"], [16.9276, -2.85303, -22.5749])


def test_real_07_05_numbers() -> None:
    """07_05-walk.amc: 517 frames, first and last root lines as in the file."""
    skeleton = read_asf(mocap_file("07-walk.asf"))
    motion = read_amc(mocap_file("07_05-walk.amc"), skeleton)
    assert motion.n_frames == 517 and motion.frame_numbers[-1] == 517
    np.testing.assert_allclose(motion.pose(1).to_file_units()["root"],
                               [7.46593, 15.9937, -36.7321, 7.11356, 1.31487, -3.66776])
    np.testing.assert_allclose(motion.pose(517).to_file_units()["root"],
                               [10.1525, 16.8616, 36.9008, 6.61063, 4.13245, 2.32629])
    np.testing.assert_allclose(motion.pose(1).to_file_units()["lclavicle"],
                               [6.33626e-015, 1.59028e-014])


@pytest.mark.parametrize(("asf", "amc"), [("02.asf", "02_01.amc"),
                                          ("07-walk.asf", "07_05-walk.amc")])
def test_real_walks_are_physical(asf: str, amc: str) -> None:
    """Over every frame: bone lengths are kept and the lowest point is a foot or toe."""
    skeleton = read_asf(mocap_file(asf))
    motion = read_amc(mocap_file(amc), skeleton)
    result = forward_kinematics_batch(skeleton, motion.frames)
    lengths = np.linalg.norm(result.end_world - result.start_world, axis=-1)
    expected = np.array([b.length * np.linalg.norm(b.direction) for b in skeleton.bones])
    np.testing.assert_allclose(lengths, np.broadcast_to(expected, lengths.shape), atol=1e-9)
    lowest = {skeleton.names[i] for i in np.argmin(result.end_world[..., 1], axis=1)}
    assert lowest <= {"lfoot", "rfoot", "ltoes", "rtoes"}
    # feet touch a floor near y = 0 (file units), head stays above 25
    assert abs(result.end_world[..., 1].min()) < 2
    assert result.end_world[:, skeleton.index("head"), 1].min() > 25


@pytest.mark.parametrize(("asf", "amc"), [("02.asf", "02_01.amc"),
                                          ("07-walk.asf", "07_05-walk.amc")])
def test_real_round_trip(asf: str, amc: str, tmp_path) -> None:
    """A real clip written by write_amc reads back to the same frames (to 1e-9)."""
    skeleton = read_asf(mocap_file(asf))
    source = mocap_file(amc)
    before = source.read_bytes()
    motion = read_amc(source, skeleton)
    assert source.read_bytes() == before
    out = tmp_path / "again.amc"
    write_amc(out, motion, protect=(source,))
    again = read_amc(out, skeleton)
    np.testing.assert_array_equal(again.frame_numbers, motion.frame_numbers)
    np.testing.assert_allclose(again.frames, motion.frames, rtol=0, atol=1e-9)


def test_samples_per_second_sets_the_frame_time() -> None:
    """:SAMPLES-PER-SECOND 60 gives 1/60 s per frame; absent, 1/120; a bad value is an error."""
    skeleton = parse_asf(TINY_C)
    assert parse_amc(TINY_AMC, skeleton).frame_time_s == 1 / 120
    rated = TINY_AMC.replace(":DEGREES", ":DEGREES\n:SAMPLES-PER-SECOND 60")
    assert parse_amc(rated, skeleton).frame_time_s == 1 / 60
    with pytest.raises(SkeletonFormatError, match="SAMPLES-PER-SECOND needs one positive"):
        parse_amc(rated.replace(" 60", " -3"), skeleton)


def test_a_motion_at_another_rate_is_written_with_it() -> None:
    """An AMC written from a 60 fps motion (a BVH retargeted onto an ASF, a solve saved as
    AMC) says so with :SAMPLES-PER-SECOND and reads back at 60 fps; it was written without
    and read at the assumed 120 (twice its speed). A 120 fps motion is written as before,
    and an opened header that gives a rate is kept as it is."""
    skeleton = parse_asf(TINY_C)
    motion = parse_amc(TINY_AMC, skeleton)
    assert ":SAMPLES-PER-SECOND" not in format_amc(motion)  # (CMU's 120: no line, as before)
    for rate in (60.0, 30.0, 1.0 / 0.016667):  # (GAMES-105's Frame Time 0.016667)
        moved = Motion(skeleton, motion.frames, motion.frame_numbers, 1.0 / rate)
        for header in (None, ("# from somewhere", ":FULLY-SPECIFIED", ":DEGREES")):
            again = parse_amc(format_amc(moved, header), skeleton)
            assert again.frame_time_s == pytest.approx(1.0 / rate, rel=1e-11)
            np.testing.assert_allclose(again.frames, motion.frames, rtol=1e-12, atol=1e-12)
    kept = ("# opened", ":FULLY-SPECIFIED", ":SAMPLES-PER-SECOND 60", ":DEGREES")
    text = format_amc(Motion(skeleton, motion.frames, motion.frame_numbers, 1 / 60), kept)
    assert text.count(":SAMPLES-PER-SECOND") == 1


def test_retarget_of_a_60_fps_bvh_onto_an_asf_keeps_its_rate_in_the_amc(tmp_path) -> None:
    """`retarget walk60.bvh --to 07-walk.asf --out X.amc`: the AMC plays at the BVH's 60 fps
    (`info` on it; it said 120, assumed)."""
    import json

    from conftest import WILD_IN_REPO
    from test_wild_commands import run

    asf = mocap_file("07-walk.asf")
    out = tmp_path / "walk60.amc"
    code, report, err = run("retarget", str(WILD_IN_REPO / "games105_walk60.bvh"), "--to",
                            str(asf), "--out", str(out), "--plants", "none", "--json")
    assert code == 0, err
    assert json.loads(report)["fps"] == pytest.approx(1 / 0.016667)
    code, info, err = run("info", str(asf), "--motion", str(out), "--json")
    assert code == 0, err
    info = json.loads(info)
    assert info["frame_rate_hz"] == pytest.approx(1 / 0.016667, rel=1e-9)
    assert info["frames"] == 182
