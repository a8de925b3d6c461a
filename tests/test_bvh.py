"""Tests for the BVH reader and writer (ikviewer.formats.bvh)."""

from __future__ import annotations

import hashlib
import os

import numpy as np
import pytest
from conftest import mocap_file

from ikviewer.errors import SkeletonFormatError, UsageError
from ikviewer.formats.bvh import BVHFile, format_bvh, parse_bvh, read_bvh, write_bvh
from ikviewer.kinematics.fk import forward_kinematics
from ikviewer.model import Dof

# ---- tiny hand-made skeletons ------------------------------------------------------------------

# A two-joint chain. The root A rotates with Zrotation Xrotation Yrotation (M = Rz Rx Ry),
# B sits 2 up the root's y axis, and B's End Site is 3 along B's z axis.
CHAIN_ZXY = """HIERARCHY
ROOT A
{
  OFFSET 0 0 0
  CHANNELS 3 Zrotation Xrotation Yrotation
  JOINT B
  {
    OFFSET 0 2 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 0 3
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.1
0 0 0 0 0 0
90 90 0 0 0 90
"""

# The same chain and the same angles per axis (A: z=90, x=90; B: y=90), but XYZ channel order
# (M = Rx Ry Rz); the data columns follow the listed channels.
CHAIN_XYZ = CHAIN_ZXY.replace(
    "Zrotation Xrotation Yrotation", "Xrotation Yrotation Zrotation"
).replace("90 90 0 0 0 90", "90 0 90 0 90 0")

# Position channels on the root AND on a child joint, braces on the same line as keywords.
SLIDER = """HIERARCHY
ROOT Hips
{
  OFFSET 1 0 0
  CHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation
  JOINT Slider {
    OFFSET 0 1 0
    CHANNELS 4 Xposition Yposition Zposition Zrotation
    End Site { OFFSET 1 0 0 }
  }
}
MOTION
Frames: 1
Frame Time: 0.5
10 20 30 90 0 0 0.5 0 0 90
"""


def joint_positions(bvh: BVHFile, frame_number: int) -> dict[str, np.ndarray]:
    """Joint origins (FK start_world) of one frame, by name."""
    pose = bvh.motion.pose(frame_number)
    start = forward_kinematics(bvh.skeleton, pose.values).start_world
    return {bone.name: start[bone.index] for bone in bvh.skeleton.bones}


def test_chain_zxy_positions_match_hand_working() -> None:
    """ZXY chain: positions of A, B and B_end match a computation done by hand."""
    # Rz(90) maps x->y, y->-x; Rx(90) maps y->z, z->-y; Ry(90) maps z->x, x->-z.
    # Frame 2, root M_A = Rz(90) Rx(90) Ry(0):
    #   B     = M_A (0,2,0) = Rz(90) (0,0,2) = (0,0,2)
    #   B_end = B + M_A M_B (0,0,3),  M_B = Rz(0) Rx(0) Ry(90):  M_B (0,0,3) = (3,0,0)
    #         = (0,0,2) + Rz(90) Rx(90) (3,0,0) = (0,0,2) + Rz(90) (3,0,0) = (0,3,2)
    bvh = parse_bvh(CHAIN_ZXY)
    rest = joint_positions(bvh, 1)
    np.testing.assert_allclose(rest["B"], [0, 2, 0], atol=1e-12)
    np.testing.assert_allclose(rest["B_end"], [0, 2, 3], atol=1e-12)
    pos = joint_positions(bvh, 2)
    np.testing.assert_allclose(pos["A"], [0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(pos["B"], [0, 0, 2], atol=1e-12)
    np.testing.assert_allclose(pos["B_end"], [0, 3, 2], atol=1e-12)


def test_rotation_order_matters_xyz_gives_other_hand_worked_positions() -> None:
    """The same angles listed X Y Z (M = Rx Ry Rz) give different, hand-worked positions."""
    # Frame 2, M_A = Rx(90) Ry(0) Rz(90):
    #   B     = Rx(90) Rz(90) (0,2,0) = Rx(90) (-2,0,0) = (-2,0,0)
    #   B_end = B + M_A M_B (0,0,3),  M_B = Ry(90):  M_B (0,0,3) = (3,0,0)
    #         = (-2,0,0) + Rx(90) Rz(90) (3,0,0) = (-2,0,0) + Rx(90) (0,3,0) = (-2,0,3)
    bvh = parse_bvh(CHAIN_XYZ)
    assert bvh.skeleton.bone("A").rotation_order == "xyz"
    pos = joint_positions(bvh, 2)
    np.testing.assert_allclose(pos["B"], [-2, 0, 0], atol=1e-12)
    np.testing.assert_allclose(pos["B_end"], [-2, 0, 3], atol=1e-12)
    zxy = joint_positions(parse_bvh(CHAIN_ZXY), 2)
    assert not np.allclose(zxy["B"], pos["B"])


def test_position_channels_on_child_joint_add_to_offset() -> None:
    """Position channels on any joint are added to its offset in the parent's frame."""
    # Root: start = OFFSET + position = (1,0,0) + (10,20,30) = (11,20,30); M = Ry(90) (x -> -z).
    # Slider: start = root + Ry(90) ((0,1,0) + (0.5,0,0)) = (11,20,30) + (0,1,-0.5)
    #                = (11,21,29.5); M_slider = Rz(90).
    # Slider_end = Slider + Ry(90) Rz(90) (1,0,0) = Slider + Ry(90) (0,1,0) = (11,22,29.5)
    bvh = parse_bvh(SLIDER)
    pos = joint_positions(bvh, 1)
    np.testing.assert_allclose(pos["Hips"], [11, 20, 30], atol=1e-12)
    np.testing.assert_allclose(pos["Slider"], [11, 21, 29.5], atol=1e-12)
    np.testing.assert_allclose(pos["Slider_end"], [11, 22, 29.5], atol=1e-12)


def test_model_mapping_of_a_small_file() -> None:
    """Joints map to bones with the listed DOFs, the rotation order, tails and units."""
    bvh = parse_bvh(SLIDER, "/some/where/slider.bvh")
    skel = bvh.skeleton
    assert skel.name == "slider"
    assert skel.source_format == "bvh"
    assert skel.names == ("Hips", "Slider", "Slider_end")
    assert [b.parent for b in skel.bones] == [-1, 0, 1]
    hips, slider, end = skel.bones
    assert hips.dofs == (Dof.TX, Dof.TY, Dof.TZ, Dof.RY, Dof.RX, Dof.RZ)
    assert hips.rotation_order == "yxz"
    assert slider.dofs == (Dof.TX, Dof.TY, Dof.TZ, Dof.RZ)
    assert slider.rotation_order == "zxy"  # listed z, then the missing x, y (always zero)
    assert end.dofs == ()
    np.testing.assert_array_equal(hips.offset, [1, 0, 0])
    np.testing.assert_array_equal(hips.axis_rotation, np.eye(3))
    np.testing.assert_allclose(hips.tail, [0, 1, 0])
    np.testing.assert_allclose(slider.tail, [1, 0, 0])
    assert end.length == 0.0
    assert skel.units.angle == "deg" and skel.units.metres_per_unit is None
    np.testing.assert_allclose(bvh.motion.frames[0, 3], np.pi / 2)  # degrees -> radians
    assert bvh.motion.frames[0, 6] == 0.5  # positions stay in file units
    assert bvh.motion.frame_numbers.tolist() == [1]
    assert bvh.motion.frame_time_s == 0.5


def test_tail_of_a_joint_with_several_children_is_the_mean_offset() -> None:
    """A joint with several children is drawn towards the mean of their offsets."""
    text = """HIERARCHY
ROOT R
{
  OFFSET 0 0 0
  CHANNELS 3 Xposition Yposition Zposition
  JOINT L { OFFSET 2 0 0 CHANNELS 0 End Site { OFFSET 0 1 0 } }
  JOINT M { OFFSET 0 4 0 CHANNELS 0 End Site { OFFSET 0 1 0 } }
}
MOTION
Frames: 0
Frame Time: 1
"""
    text = text.replace(" CHANNELS 0 End", "\n CHANNELS 0\n End")
    skel = parse_bvh(text).skeleton
    np.testing.assert_allclose(skel.bone("R").tail, [1, 2, 0])
    np.testing.assert_allclose(skel.bone("R").length, np.sqrt(5))


# ---- quirks --------------------------------------------------------------------------------


def _crlf(t: str) -> str:
    return t.replace("\n", "\r\n")


def _mixed(t: str) -> str:
    lines = t.split("\n")
    return "".join(line + ("\r\n" if i % 2 else "\n") for i, line in enumerate(lines[:-1]))


QUIRKS = {
    "crlf": _crlf,
    "mixed_crlf_lf": _mixed,
    "tabs": lambda t: t.replace("  ", "\t").replace("Frames: ", "Frames:\t\t"),
    "frames_then_tabs": lambda t: t.replace("Frames: 2", "Frames:\t2\t"),
    "frame_time_no_leading_zero": lambda t: t.replace("Frame Time: 0.1", "Frame Time: .1"),
    "trailing_spaces": lambda t: t.replace("Yrotation\n", "Yrotation   \n").replace(
        "90\n", "90 \t \n"
    ),
    "braces_same_line": lambda t: t.replace("ROOT A\n{", "ROOT A {").replace(
        "End Site\n    {", "End Site {"
    ),
    "lower_case_keywords": lambda t: (
        t.replace("ROOT", "root")
        .replace("JOINT", "Joint")
        .replace("OFFSET", "offset")
        .replace("CHANNELS", "channels")
        .replace("End Site", "end site")
        .replace("MOTION", "Motion")
        .replace("HIERARCHY", "Hierarchy")
        .replace("Frame Time", "FRAME TIME")
        .replace("Zrotation", "ZROTATION")
    ),
    "blank_lines": lambda t: t.replace("\n", "\n\n").replace("\n  JOINT", "\n \t \n  JOINT"),
    "no_final_newline": lambda t: t.rstrip("\n"),
    "utf8_bom": lambda t: "\ufeff" + t,
    "exponents": lambda t: t.replace("OFFSET 0 2 0", "OFFSET 0 2e0 0.0E+00"),
}


@pytest.mark.parametrize("quirk", sorted(QUIRKS))
def test_quirks_parse_to_the_same_skeleton_and_motion(quirk: str) -> None:
    """Line ends, tabs, case, braces, blank lines and the like do not change the result."""
    base = parse_bvh(CHAIN_ZXY)
    odd = parse_bvh(QUIRKS[quirk](CHAIN_ZXY))
    assert odd.skeleton.names == base.skeleton.names
    for a, b in zip(odd.skeleton.bones, base.skeleton.bones, strict=True):
        np.testing.assert_array_equal(a.offset, b.offset)
        assert a.dofs == b.dofs and a.rotation_order == b.rotation_order
    np.testing.assert_array_equal(odd.motion.frames, base.motion.frames)
    assert odd.motion.frame_time_s == base.motion.frame_time_s


@pytest.mark.parametrize("name", ["mixamorig:Hips", "R_Arm.001-ä", "a|b/c\\d#1", "Left Arm"])
def test_odd_joint_names_are_kept(name: str) -> None:
    """Names with ':' and other odd characters (and inner spaces) survive reading and writing."""
    text = CHAIN_ZXY.replace("JOINT B", f"JOINT {name}")
    bvh = parse_bvh(text)
    assert bvh.skeleton.names == ("A", name, f"{name}_end")
    again = parse_bvh(format_bvh(bvh.motion))
    assert again.skeleton.names == bvh.skeleton.names


def test_bytes_input_is_decoded_as_utf8() -> None:
    """parse_bvh accepts bytes (UTF-8) as well as text."""
    bvh = parse_bvh(CHAIN_ZXY.replace("JOINT B", "JOINT Bä").encode("utf-8"))
    assert bvh.skeleton.names[1] == "Bä"


# ---- errors --------------------------------------------------------------------------------

HEADER_END = CHAIN_ZXY.index("MOTION")
ERRORS = [
    # (description, text, expected line, words the message must contain)
    ("empty", "", 1, "empty file"),
    ("only blanks", " \n\t\r\n", 1, "empty file"),
    ("no hierarchy", CHAIN_ZXY.replace("HIERARCHY\n", ""), 1, "expected HIERARCHY"),
    ("no root", "HIERARCHY\nMOTION\nFrames: 0\nFrame Time: 1\n", 2, "no ROOT"),
    ("joint not root", CHAIN_ZXY.replace("ROOT A", "JOINT A"), 2, "expected ROOT"),
    ("missing close", CHAIN_ZXY.replace("}\nMOTION", "MOTION"), 15, "missing '}'"),
    ("extra close", CHAIN_ZXY.replace("}\nMOTION", "}\n}\nMOTION"), 16, "unbalanced braces"),
    ("missing open", CHAIN_ZXY.replace("  JOINT B\n  {", "  JOINT B\n"), 8, "expected '{'"),
    ("truncated hierarchy", CHAIN_ZXY[: CHAIN_ZXY.index("    CHANNELS", 90)], 8, "truncated"),
    ("truncated after name", "HIERARCHY\nROOT A", 2, "missing '{'"),
    ("channel count", CHAIN_ZXY.replace("CHANNELS 3 Z", "CHANNELS 4 Z", 1), 5, "says 4"),
    (
        "channel count short",
        CHAIN_ZXY.replace("3 Zrotation Xrotation Yrotation\n  J", "3 Zrotation Xrotation\n  J"),
        5,
        "2 channel",
    ),
    ("channel count word", CHAIN_ZXY.replace("CHANNELS 3", "CHANNELS x", 1), 5, "whole number"),
    ("unknown channel", CHAIN_ZXY.replace("Xrotation", "Wrotation", 1), 5, "unknown channel"),
    ("repeated channel", CHAIN_ZXY.replace("Xrotation", "Zrotation", 1), 5, "listed twice"),
    ("offset word", CHAIN_ZXY.replace("OFFSET 0 2 0", "OFFSET 0 two 0"), 8, "'two' is not a"),
    ("offset nan", CHAIN_ZXY.replace("OFFSET 0 2 0", "OFFSET 0 nan 0"), 8, "finite"),
    ("offset short", CHAIN_ZXY.replace("OFFSET 0 2 0", "OFFSET 0 2"), 8, "3 numbers, found 2"),
    ("no offset", CHAIN_ZXY.replace("    OFFSET 0 2 0\n", ""), 13, "no OFFSET"),
    ("end site channels", CHAIN_ZXY.replace("OFFSET 0 0 3", "CHANNELS 0"), 12, "cannot have"),
    ("end site typo", CHAIN_ZXY.replace("End Site", "End Sight"), 10, "expected 'End Site'"),
    ("garbage word", CHAIN_ZXY.replace("  JOINT B", "  JIONT B"), 6, "unexpected 'JIONT'"),
    ("no motion", CHAIN_ZXY[:HEADER_END], 15, "missing MOTION"),
    ("junk before motion", CHAIN_ZXY.replace("MOTION", "MOTON"), 16, "expected MOTION"),
    ("no frames", CHAIN_ZXY.replace("Frames: 2\n", ""), 17, "expected 'Frames:"),
    ("frames word", CHAIN_ZXY.replace("Frames: 2", "Frames: two"), 17, "whole number"),
    ("no frame time", CHAIN_ZXY.replace("Frame Time: 0.1\n", ""), 18, "expected 'Frame Time:"),
    ("frame time word", CHAIN_ZXY.replace("Time: 0.1", "Time: fast"), 18, "not a number"),
    ("frame time zero", CHAIN_ZXY.replace("Time: 0.1", "Time: 0"), 18, "positive"),
    ("only motion keyword", CHAIN_ZXY[: HEADER_END + 7], 16, "missing 'Frames:'"),
    (
        "too few values",
        CHAIN_ZXY.replace("0 0 0 0 0 0", "0 0 0 0 0"),
        19,
        "frame 1 has too few values: expected 6, found 5",
    ),
    (
        "last row cut short",
        CHAIN_ZXY.replace("90 90 0 0 0 90", "90 90 0 0 0"),
        20,
        "the file looks truncated: it ends here (its last row has 5 of 6 values; row 1 is "
        "complete)",
    ),
    (
        "last value cut",
        CHAIN_ZXY.replace("90 90 0 0 0 90", "90 90 0 0 0 9e"),
        20,
        "looks truncated",
    ),
    (
        "too many values",
        CHAIN_ZXY.replace("0 0 0 0 0 0", "0 0 0 0 0 0 0"),
        19,
        "frame 1 has too many values: expected 6, found 7",
    ),
    ("value word", CHAIN_ZXY.replace("90 90 0 0 0 90", "90 90 0 x 0 90"), 20, "frame 2: 'x'"),
    ("value inf", CHAIN_ZXY.replace("90 90 0 0 0 90", "90 inf 0 0 0 90"), 20, "finite"),
    ("fewer rows", CHAIN_ZXY.replace("Frames: 2", "Frames: 3"), 20,
     "looks truncated: it ends here (Frames: says 3 but the file has 2 data rows; rows 1..2"),
    ("more rows", CHAIN_ZXY.replace("Frames: 2", "Frames: 1"), 20, "data row 2"),
    ("duplicate name", CHAIN_ZXY.replace("JOINT B", "JOINT A"), 6, "duplicate joint name"),
    (
        "second root",
        CHAIN_ZXY.replace("MOTION", "ROOT Z\n{\nOFFSET 0 0 0\n}\nMOTION"),
        16,
        "second ROOT",
    ),
    (
        "no channels at all",
        "HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\n}\nMOTION\nFrames: 0\nFrame Time: 1\n",
        6,
        "no channels",
    ),
    ("nul byte", CHAIN_ZXY.replace("JOINT B", "JOINT B\x00"), 6, "control character 0x00"),
    ("control byte", CHAIN_ZXY.replace("JOINT B", "JOINT B\x07"), 6, "control character 0x07"),
]


@pytest.mark.parametrize(
    ("text", "line", "words"), [e[1:] for e in ERRORS], ids=[e[0] for e in ERRORS]
)
def test_bad_input_raises_format_error_with_line(text: str, line: int, words: str) -> None:
    """Each kind of bad input raises SkeletonFormatError at the right line, plainly worded."""
    with pytest.raises(SkeletonFormatError) as info:
        parse_bvh(text, "bad.bvh")
    assert (info.value.path, info.value.line) == ("bad.bvh", line), info.value
    assert words in info.value.message
    assert str(info.value).startswith(f"bad.bvh:{line}: ")


def test_invalid_utf8_reports_its_line() -> None:
    """Binary garbage (invalid UTF-8) raises SkeletonFormatError on the line holding it."""
    data = CHAIN_ZXY.encode().replace(b"JOINT B", b"JOINT \xff\xfeB")
    with pytest.raises(SkeletonFormatError) as info:
        parse_bvh(data, "bin.bvh")
    assert info.value.line == 6
    assert "UTF-8" in info.value.message


def test_missing_file_is_a_format_error(tmp_path) -> None:
    """A file that cannot be read raises SkeletonFormatError, not OSError."""
    with pytest.raises(SkeletonFormatError, match="cannot read"):
        read_bvh(tmp_path / "absent.bvh")
    with pytest.raises(SkeletonFormatError, match="cannot read"):
        read_bvh(tmp_path)


# ---- writer --------------------------------------------------------------------------------


def test_writer_layout_lf_tabs_end_sites_and_degrees() -> None:
    """format_bvh writes LF, tab indentation, End Site blocks and degrees."""
    text = format_bvh(parse_bvh(_crlf(CHAIN_ZXY)).motion)
    assert "\r" not in text and text.endswith("\n")
    lines = text.split("\n")
    assert lines[:4] == ["HIERARCHY", "ROOT A", "{", "\tOFFSET 0 0 0"]
    assert "\tCHANNELS 3 Zrotation Xrotation Yrotation" in lines
    assert "\t\tEnd Site" in lines and "\t\t\tOFFSET 0 0 3" in lines
    assert lines[-5:] == ["Frames: 2", "Frame Time: 0.1", "0 0 0 0 0 0", "90 90 0 0 0 90", ""]


def test_write_bvh_round_trips_through_a_file_and_protects_inputs(tmp_path) -> None:
    """write_bvh writes a file read_bvh reads back identically; protected paths are refused."""
    bvh = parse_bvh(SLIDER)
    out = tmp_path / "out.bvh"
    write_bvh(out, bvh.motion)
    again = read_bvh(out)
    assert again.skeleton.name == "out"
    np.testing.assert_allclose(again.motion.frames, bvh.motion.frames, rtol=0, atol=1e-12)
    with pytest.raises(UsageError):
        write_bvh(out, bvh.motion, protect=(out,))


def test_writer_puts_rotations_in_product_order() -> None:
    """A bone whose stored DOF order differs from its rotation order is written faithfully."""
    from ikviewer.model import Bone, Motion, Skeleton

    root = Bone.create("r", 0, -1, (1,), dofs=("rx", "ry", "rz", "tx"), rotation_order="zyx")
    leaf = Bone.create("r_end", 1, 0, offset=(0, 1, 0))
    skel = Skeleton("s", (root, leaf), source_format="bvh")
    frames = np.array([[0.3, -0.7, 1.1, 2.0]])
    text = format_bvh(Motion(skel, frames, [1]))
    assert "CHANNELS 4 Xposition Zrotation Yrotation Xrotation" in text
    again = parse_bvh(text)
    want = forward_kinematics(skel, frames[0]).start_world
    got = forward_kinematics(again.skeleton, again.motion.frames[0]).start_world
    np.testing.assert_allclose(got, want, atol=1e-12)


def test_writer_rejects_asf_axis_frames_and_nan() -> None:
    """ASF axis frames, names BVH cannot hold, and NaN frames are refused by the writer."""
    from ikviewer.errors import PoseError
    from ikviewer.model import Bone, Motion, Skeleton

    root = Bone.create("r", 0, -1, dofs=("rx",), axis_deg=(0, 0, 30))
    motion = Motion(Skeleton("s", (root,)), np.zeros((1, 1)), [1])
    with pytest.raises(UsageError):
        format_bvh(motion)
    for bad in ("}", "a{b", "two  spaces", "tab\there", ""):
        leaf = Bone.create(bad, 0, -1, dofs=("rx",))
        with pytest.raises(UsageError):
            format_bvh(Motion(Skeleton("s", (leaf,)), np.zeros((1, 1)), [1]))
    bvh = parse_bvh(CHAIN_ZXY)
    bvh.motion.frames[0, 0] = np.nan
    with pytest.raises(PoseError):
        format_bvh(bvh.motion)


# ---- the real files ------------------------------------------------------------------------


def test_real_131_01_structure_and_numbers() -> None:
    """131_01.bvh: 31 joints + 7 End Sites, 994 frames at 1/120 s, numbers as in the file."""
    bvh = read_bvh(mocap_file("131_01.bvh"))
    skel, motion = bvh.skeleton, bvh.motion
    assert skel.name == "131_01"
    assert skel.n_bones == 38 and skel.n_dofs == 96
    ends = [b.name for b in skel.bones if b.name.endswith("_end")]
    assert ends == [
        "LeftToe_end",
        "RightToe_end",
        "Head_end",
        "LFingers_end",
        "LThumb_end",
        "RFingers_end",
        "RThumb_end",
    ]
    assert motion.n_frames == 994 and motion.frame_numbers[[0, -1]].tolist() == [1, 994]
    assert motion.frame_time_s == pytest.approx(0.0083333)
    assert skel.root.name == "Hips" and skel.root.dofs[:3] == (Dof.TX, Dof.TY, Dof.TZ)
    assert skel.root.rotation_order == "zyx"
    assert skel.bone("RightShoulder").rotation_order == "zxy"  # an LF-only line in the file
    np.testing.assert_array_equal(skel.bone("LeftHip").offset, [1.24777, -1.64261, 0.71711])
    np.testing.assert_array_equal(skel.bone("LeftElbow").offset, [0, -4.25106, 0])
    np.testing.assert_array_equal(skel.bone("RThumb_end").offset, [0, -0.50464, 0.50464])
    np.testing.assert_allclose(motion.frames[0, :3], [5.23, 16.9002, -33.8986])
    np.testing.assert_allclose(np.degrees(motion.frames[0, 3:6]), [-5.4029, 9.8098, 10.4956])
    np.testing.assert_allclose(np.degrees(motion.frames[-1, -3:]), [-26.5353, 76.2296, 19.734])
    arm = ["RightCollar", "RightShoulder", "RightElbow", "RightWrist", "rhand"]
    assert [skel.bones[skel.index(n)].parent for n in arm[1:]] == [skel.index(n) for n in arm[:-1]]


def test_real_mocapbank_structure_and_numbers() -> None:
    """test_mocapbank.bvh: 19 joints + 5 End Sites, ZXY everywhere, 455 frames at 1/30 s."""
    bvh = read_bvh(mocap_file("test_mocapbank.bvh"))
    skel, motion = bvh.skeleton, bvh.motion
    assert skel.n_bones == 24 and skel.n_dofs == 60
    assert sum(b.name.endswith("_end") for b in skel.bones) == 5
    assert {b.rotation_order for b in skel.bones if b.dofs} == {"zxy"}
    assert motion.n_frames == 455 and motion.frame_time_s == pytest.approx(0.033333)
    np.testing.assert_array_equal(skel.bone("LeftShoulder").offset, [16.011, -3.075, 2.0528])
    np.testing.assert_allclose(motion.frames[0, :3], [-44.0003, 93.5663, 229.0256])
    np.testing.assert_allclose(np.degrees(motion.frames[0, 3:6]), [-7.98, -20.33, -7.46])
    np.testing.assert_allclose(np.degrees(motion.frames[-1, -3:]), [-3.70, -7.41, -7.44])
    arm = ["RightCollar", "RightShoulder", "RightElbow", "RightWrist", "RightWrist_end"]
    assert [skel.bones[skel.index(n)].parent for n in arm[1:]] == [skel.index(n) for n in arm[:-1]]


@pytest.mark.parametrize(
    ("name", "legs"),
    [
        ("131_01.bvh", ("Toe_end", "Ankle", "Knee")),
        ("test_mocapbank.bvh", ("Ankle_end", "Ankle", "Knee")),
    ],
)
def test_real_files_first_frame_is_a_standing_person_y_up(name: str, legs) -> None:
    """First frame: head top highest, a foot lowest, legs stacked upwards, hips mid-height."""
    bvh = read_bvh(mocap_file(name))
    pos = joint_positions(bvh, 1)
    y = {k: v[1] for k, v in pos.items()}
    assert max(y, key=y.get) == "Head_end"
    assert min(y, key=y.get) in (f"Left{legs[0]}", f"Right{legs[0]}")
    for side in ("Left", "Right"):
        heights = [y[side + part] for part in legs] + [y["Hips"], y["Head"]]
        assert heights == sorted(heights), (side, heights)
    height = y["Head_end"] - min(y.values())
    assert 0.45 < (y["Hips"] - min(y.values())) / height < 0.7


def naive_bvh_positions(text: str, row: int) -> dict[str, np.ndarray]:
    """Joint origins of data row `row` (from 1), by a deliberately plain BVH walk (no ikviewer).

    Each joint's transform is parent @ translate(offset + position channels) @ R1 @ R2 @ R3,
    the rotations in the order the channels are listed.
    """
    tokens = text.replace("{", " { ").replace("}", " } ").split()
    motion = tokens.index("MOTION")
    data = [float(t) for t in tokens[motion + 6 :]]  # after "Frames: N Frame Time: T"
    n_values = sum(int(tokens[i + 1]) for i in range(motion) if tokens[i] == "CHANNELS")
    values = iter(data[(row - 1) * n_values : row * n_values])

    def rot(axis: str, deg: float) -> np.ndarray:
        c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
        return {
            "X": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "Y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "Z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
        }[axis]

    out: dict[str, np.ndarray] = {}
    stack = [(np.eye(3), np.zeros(3))]  # (rotation, origin) of the enclosing joints
    name, i = "", 1
    while i < motion:
        tok = tokens[i]
        if tok in ("ROOT", "JOINT"):
            name, i = tokens[i + 1], i + 2
        elif tok == "End":
            name, i = name + "_end", i + 2
        elif tok == "OFFSET":
            offset = np.array([float(t) for t in tokens[i + 1 : i + 4]])
            i += 4
            if tokens[i] != "CHANNELS":  # End Site
                parent_rot, parent_pos = stack[-1]
                out[name] = parent_pos + parent_rot @ offset
                stack.append((parent_rot, out[name]))
        elif tok == "CHANNELS":
            count = int(tokens[i + 1])
            rotation, position = np.eye(3), np.zeros(3)
            for channel in tokens[i + 2 : i + 2 + count]:
                value = next(values)
                if channel.endswith("position"):
                    position["XYZ".index(channel[0])] = value
                else:
                    rotation = rotation @ rot(channel[0], value)
            parent_rot, parent_pos = stack[-1]
            out[name] = parent_pos + parent_rot @ (offset + position)
            stack.append((parent_rot @ rotation, out[name]))
            i += 2 + count
        elif tok == "}":
            stack.pop()
            i += 1
        else:
            i += 1
    return out


@pytest.mark.parametrize(
    ("name", "row"), [("131_01.bvh", 1), ("131_01.bvh", 500), ("test_mocapbank.bvh", 455)]
)
def test_real_files_fk_matches_a_plain_independent_walk(name: str, row: int) -> None:
    """FK of the parsed model agrees with a plain, independent BVH walk of the same text."""
    path = mocap_file(name)
    want = naive_bvh_positions(path.read_text(), row)
    got = joint_positions(read_bvh(path), row)
    assert set(got) == set(want)
    for joint, position in want.items():
        np.testing.assert_allclose(got[joint], position, atol=1e-9, err_msg=joint)


@pytest.mark.parametrize("name", ["131_01.bvh", "test_mocapbank.bvh"])
def test_real_files_round_trip(name: str) -> None:
    """parse -> write -> parse gives the same skeleton and frames (to 1e-9)."""
    bvh = read_bvh(mocap_file(name))
    again = parse_bvh(format_bvh(bvh.motion), name)
    assert again.skeleton.names == bvh.skeleton.names
    for a, b in zip(again.skeleton.bones, bvh.skeleton.bones, strict=True):
        assert (a.parent, a.dofs, a.rotation_order) == (b.parent, b.dofs, b.rotation_order)
        np.testing.assert_allclose(a.offset, b.offset, rtol=0, atol=1e-9)
    np.testing.assert_allclose(again.motion.frames, bvh.motion.frames, rtol=0, atol=1e-9)
    assert again.motion.frame_time_s == bvh.motion.frame_time_s


def test_reading_never_modifies_the_input() -> None:
    """read_bvh leaves the file's bytes and modification time alone."""
    path = mocap_file("131_01.bvh")
    before = (hashlib.sha256(path.read_bytes()).hexdigest(), os.stat(path).st_mtime_ns)
    read_bvh(path)
    after = (hashlib.sha256(path.read_bytes()).hexdigest(), os.stat(path).st_mtime_ns)
    assert before == after
