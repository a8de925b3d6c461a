"""Tests for the two BVH position conventions (ikviewer.formats.bvh_positions) and End Site names.

The files in tests/data are hand-written: ``blender_style.bvh`` has six channels on an inner
joint whose values include its OFFSET (as Blender's exporter writes them), ``root_offset.bvh``
has position channels on the root only and a non-zero root OFFSET equal to frame 1's root
position. Every expected position below is worked by hand in the comments.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO_ROOT, WILD_IN_REPO, wild_files

from ikviewer.errors import UsageError
from ikviewer.formats import load
from ikviewer.formats.bvh import end_site_name, format_bvh, parse_bvh, read_bvh
from ikviewer.formats.bvh_positions import (
    BVHPositions,
    choose_positions,
    position_columns,
    translations,
)
from ikviewer.kinematics.fk import forward_kinematics_batch
from ikviewer.model.bone_names import Side
from ikviewer.model.humanoid import Role, humanoid_of

DATA = Path(__file__).resolve().parent / "data"
BLENDER_STYLE = DATA / "blender_style.bvh"
ROOT_OFFSET = DATA / "root_offset.bvh"
COLLISION = DATA / "end_site_collision.bvh"

# blender_style.bvh. Rz(90) maps x -> y, y -> -x.
# replace, frame 1: Hips (0,1,0); Spine = Hips + (0,2,0); Head = Spine + (0,3,0); end + (0,1,0).
# replace, frame 2: Hips (1,1,0) turned Rz(90); Spine = Hips + Rz90 (0.5,2,0) = (1,1,0) +
#   (-2,0.5,0) = (-1,1.5,0); Head = Spine + Rz90 (0,3,0) = (-4,1.5,0); end = (-5,1.5,0).
# add, frame 1: Hips (0,1,0)+(0,1,0) = (0,2,0); Spine = Hips + (0,2,0)+(0,2,0) = (0,6,0);
#   Head (0,9,0); end (0,10,0).
# add, frame 2: Hips (0,1,0)+(1,1,0) = (1,2,0); Spine = Hips + Rz90 (0.5,4,0) = (1,2,0) +
#   (-4,0.5,0) = (-3,2.5,0); Head = Spine + (-3,0,0) = (-6,2.5,0); end = (-7,2.5,0).
BLENDER_STYLE_FK = {
    "replace": [
        [[0, 1, 0], [0, 3, 0], [0, 6, 0], [0, 7, 0]],
        [[1, 1, 0], [-1, 1.5, 0], [-4, 1.5, 0], [-5, 1.5, 0]],
    ],
    "add": [
        [[0, 2, 0], [0, 6, 0], [0, 9, 0], [0, 10, 0]],
        [[1, 2, 0], [-3, 2.5, 0], [-6, 2.5, 0], [-7, 2.5, 0]],
    ],
}
# root_offset.bvh, joints Hips, Leg, Leg_end.
# replace: frame 1 Hips (0,10,0), Leg (0,5,0), end (0,0,0); frame 2 Hips (2,10,0) turned
#   Rz(90): Leg = Hips + Rz90 (0,-5,0) = (7,10,0), end = (12,10,0).
# add: the root OFFSET (0,10,0) is added: every y is 10 higher.
ROOT_OFFSET_FK = {
    "replace": [[[0, 10, 0], [0, 5, 0], [0, 0, 0]], [[2, 10, 0], [7, 10, 0], [12, 10, 0]]],
    "add": [[[0, 20, 0], [0, 15, 0], [0, 10, 0]], [[2, 20, 0], [7, 20, 0], [12, 20, 0]]],
}


def joint_positions(path: Path | str, positions: str) -> np.ndarray:
    """(F, n_joints, 3) FK joint origins of every frame of a BVH file."""
    bvh = read_bvh(path, positions)
    return forward_kinematics_batch(bvh.skeleton, bvh.motion.frames).start_world


@pytest.mark.parametrize(("path", "expected"), [(BLENDER_STYLE, BLENDER_STYLE_FK),
                                                (ROOT_OFFSET, ROOT_OFFSET_FK)])
@pytest.mark.parametrize("positions", ["add", "replace"])
def test_add_and_replace_each_match_the_hand_worked_fk(path, expected, positions) -> None:
    """--bvh-positions add and replace each give the positions worked by hand."""
    np.testing.assert_allclose(joint_positions(path, positions), expected[positions],
                               atol=1e-12)


@pytest.mark.parametrize("path", [BLENDER_STYLE, ROOT_OFFSET])
def test_auto_reads_blender_style_files_as_replace(path: Path) -> None:
    """auto picks replace for both Blender-style files and says so in the metadata."""
    bvh = read_bvh(path)
    assert bvh.skeleton.metadata["bvh_positions"] == "replace"
    assert bvh.skeleton.metadata["bvh_positions_requested"] == "auto"
    assert bvh.skeleton.metadata["bvh_positions_differ"] is True
    np.testing.assert_allclose(joint_positions(path, "auto"), joint_positions(path, "replace"))


def test_auto_keeps_add_for_displacement_channels() -> None:
    """Inner position channels near zero (displacements), and a root OFFSET at the hips'
    height whose channels are displacements from it (add keeps the feet on the floor): add."""
    header = BLENDER_STYLE.read_text().split("Frame Time: 0.041667\n")[0]
    text = header + "Frame Time: 0.041667\n" + "0 1 0 0 0 0 0 0.1 0 0 0 0 0 0 0\n" \
        "1 1 0 90 0 0 0.5 0 0 0 0 0 0 0 0\n"
    assert parse_bvh(text).skeleton.metadata["bvh_positions"] == "add"
    shifted = ROOT_OFFSET.read_text().replace("\n0 10 0 0 0 0 0 0 0\n2 10 0 90 0 0 0 0 0\n",
                                              "\n0 0 0 0 0 0 0 0 0\n2 0.1 0 0 0 0 0 0 0\n")
    skeleton = parse_bvh(shifted).skeleton
    assert skeleton.metadata["bvh_positions"] == "add"
    assert "as add at 0" in skeleton.metadata["bvh_positions_evidence"]


def _root_file(offset: str, rows: list[str]) -> str:
    """ROOT_OFFSET's skeleton (hips, a 5-unit leg and its 5-unit End Site) with another root
    OFFSET and data rows."""
    header = ROOT_OFFSET.read_text().split("MOTION")[0]
    header = header.replace("OFFSET 0 10 0", f"OFFSET {offset}")
    return (header + f"MOTION\nFrames: {len(rows)}\nFrame Time: 0.0083333\n"
            + "\n".join(rows) + "\n")


def test_root_rule_looks_at_every_frame() -> None:
    """A root OFFSET at the hips' rest position and absolute channels read as replace even
    when frame 1 is not the rest pose (LaFAN1, Mixamo through Blender): add would stand the
    body 10 units above its floor."""
    rows = [f"{0.3 + k} {10 + 0.01 * k} 0 0 0 0 0 0 0" for k in range(20)]
    skeleton = parse_bvh(_root_file("0 10 0", rows)).skeleton
    assert skeleton.metadata["bvh_positions"] == "replace"
    assert "root OFFSET (0, 10, 0): read as replace the body's floor is at 0" \
        in skeleton.metadata["bvh_positions_evidence"]


def test_root_floor_outweighs_travel() -> None:
    """The root's values travel far from a LaFAN1-like OFFSET (mostly horizontal): nearer zero
    than the OFFSET, yet only replace keeps the feet on the floor, so replace."""
    rows = [f"{500 - 60 * k} 10 {-500 + 60 * k} 0 0 0 0 0 0" for k in range(20)]
    text = _root_file("500 10 -500", rows)
    skeleton = parse_bvh(text).skeleton
    assert skeleton.metadata["bvh_positions"] == "replace"
    values = parse_bvh(text, positions="replace").motion.frames
    root = translations(values, position_columns(skeleton, skeleton.root))
    offset = np.array([500.0, 10.0, -500.0])
    assert np.linalg.norm(root, axis=1).sum() < np.linalg.norm(root - offset, axis=1).sum()


def test_root_values_decide_when_the_floor_cannot() -> None:
    """An OFFSET with no height (horizontal only): the values decide, nearer OFFSET -> replace,
    nearer zero -> add."""
    near = [f"{100 + 0.1 * k} 10 0 0 0 0 0 0 0" for k in range(5)]
    far = [f"{0.1 * k} 10 0 0 0 0 0 0 0" for k in range(5)]
    chosen = parse_bvh(_root_file("100 0 0", near)).skeleton.metadata
    assert chosen["bvh_positions"] == "replace"
    assert "from it and" in chosen["bvh_positions_evidence"]
    assert parse_bvh(_root_file("100 0 0", far)).skeleton.metadata["bvh_positions"] == "add"


def test_files_where_the_conventions_agree_read_as_add() -> None:
    """A zero root OFFSET and no inner position channels: add, and nothing differs."""
    text = ROOT_OFFSET.read_text().replace("OFFSET 0 10 0", "OFFSET 0 0 0")
    skeleton = parse_bvh(text, positions="replace").skeleton
    assert skeleton.metadata["bvh_positions_differ"] is False
    assert choose_positions(parse_bvh(text, positions="add").skeleton, np.zeros((1, 9))) \
        is BVHPositions.ADD


def test_replace_zeroes_the_model_offset_and_keeps_the_tail() -> None:
    """Under replace the joint's model offset is zero; the drawn tails still follow OFFSET."""
    skeleton = read_bvh(BLENDER_STYLE, "replace").skeleton
    np.testing.assert_array_equal(skeleton.bone("Spine").offset, [0, 0, 0])
    np.testing.assert_array_equal(skeleton.bone("Head").offset, [0, 3, 0])  # no channels
    np.testing.assert_allclose(skeleton.bone("Hips").tail, [0, 2, 0])
    assert dict(skeleton.metadata["bvh_file_offsets"]) == {"Hips": (0, 1, 0), "Spine": (0, 2, 0)}


@pytest.mark.parametrize("path", [BLENDER_STYLE, ROOT_OFFSET])
@pytest.mark.parametrize("positions", ["add", "replace"])
def test_writing_keeps_the_convention_so_a_round_trip_is_exact(path, positions) -> None:
    """Written back, the OFFSETs and values are the file's; read again it gives the same FK."""
    original = read_bvh(path, positions)
    text = format_bvh(original.motion)
    offsets = [line.split()[1:] for line in text.splitlines() if "OFFSET" in line]
    file_offsets = [line.split()[1:] for line in path.read_text().splitlines() if "OFFSET" in line]
    assert [[float(v) for v in o] for o in offsets] == \
        [[float(v) for v in o] for o in file_offsets]
    again = parse_bvh(text, positions=positions)
    np.testing.assert_array_equal(again.motion.frames, original.motion.frames)
    assert again.skeleton.metadata["bvh_positions"] == positions
    auto = parse_bvh(text)  # auto decides the same from the same numbers
    assert auto.skeleton.metadata["bvh_positions"] == read_bvh(path).skeleton.metadata[
        "bvh_positions"]


def test_unknown_positions_value_is_a_usage_error() -> None:
    """A convention that is not add, replace or auto is refused with the choices listed."""
    with pytest.raises(UsageError, match="add, replace, auto"):
        read_bvh(BLENDER_STYLE, "absolute")
    with pytest.raises(UsageError, match="add, replace, auto"):
        load(BLENDER_STYLE, bvh_positions="sum")


def test_load_passes_the_convention_and_ignores_it_for_asf(tmp_path: Path) -> None:
    """load(..., bvh_positions=...) reads a BVH file both ways (the viewer's reload)."""
    assert load(BLENDER_STYLE, bvh_positions="add").skeleton.metadata["bvh_positions"] == "add"
    assert load(BLENDER_STYLE).skeleton.metadata["bvh_positions"] == "replace"


def run_cli(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "ikviewer", *map(str, args)], cwd=REPO_ROOT,
                          capture_output=True, text=True, timeout=60, check=False)


@pytest.mark.parametrize("positions", ["add", "replace", "auto"])
def test_fk_command_takes_bvh_positions(positions: str) -> None:
    """`ikviewer fk --bvh-positions P --frame 2 --json` prints the hand-worked positions."""
    import json

    done = run_cli("fk", BLENDER_STYLE, "--frame", "2", "--bvh-positions", positions, "--json")
    assert done.returncode == 0, done.stderr
    joints = json.loads(done.stdout)["joints"]
    expected = BLENDER_STYLE_FK["add" if positions == "add" else "replace"][1]
    np.testing.assert_allclose(list(joints.values()), expected, atol=1e-12)


def test_commands_refuse_an_unknown_convention() -> None:
    """An unknown --bvh-positions is an argparse error (exit 2) naming the choices."""
    done = run_cli("fk", BLENDER_STYLE, "--bvh-positions", "absolute")
    assert done.returncode == 2 and "add" in done.stderr and "replace" in done.stderr


# ---- End Site names -------------------------------------------------------------------------


def test_end_site_name_rule() -> None:
    """<joint>_end, else the first free <joint>_end2, _end3, ..."""
    assert end_site_name("Head", set()) == "Head_end"
    assert end_site_name("Head", {"Head_end"}) == "Head_end2"
    assert end_site_name("Head", {"Head_end", "Head_end2"}) == "Head_end3"


def test_a_real_joint_named_like_an_end_site_keeps_its_name() -> None:
    """The collision file loads: the real 'Head_end' keeps its name, Head's End Site moves on."""
    bvh = read_bvh(COLLISION)
    skeleton = bvh.skeleton
    assert skeleton.names == ("Hips", "Head", "Head_end2", "Head_end", "Head_end_end")
    assert skeleton.bone("Head_end").dofs  # the real joint, with its channels
    assert not skeleton.bone("Head_end2").dofs
    # Head turned Rz(90): its End Site (0,1,0) -> (-1,0,0), so at (0,2,0) + (-1,0,0).
    start = forward_kinematics_batch(skeleton, bvh.motion.frames).start_world[0]
    np.testing.assert_allclose(start[skeleton.index("Head_end2")], [-1, 2, 0], atol=1e-12)
    np.testing.assert_allclose(start[skeleton.index("Head_end_end")], [1, 0, 1], atol=1e-12)


def test_the_collision_file_round_trips_with_the_same_names() -> None:
    """Written back, End Sites stay End Sites and the real joint stays a joint."""
    bvh = read_bvh(COLLISION)
    text = format_bvh(bvh.motion)
    assert text.count("End Site") == 2 and "JOINT Head_end\n" in text
    again = parse_bvh(text)
    assert again.skeleton.names == bvh.skeleton.names
    np.testing.assert_array_equal(again.motion.frames, bvh.motion.frames)


def test_solve_save_bvh_keeps_the_convention(tmp_path: Path) -> None:
    """solve --save-bvh on a Blender-style file writes its OFFSETs back; auto reads replace."""
    out = tmp_path / "solved.bvh"
    done = run_cli("solve", BLENDER_STYLE, "--start", "Spine", "--end", "Head", "--target",
                   "0.5", "6.8", "0.2", "--save-bvh", out, "--json")
    assert done.returncode in (0, 1), done.stderr
    offsets = [line.split()[1:] for line in out.read_text().splitlines() if "OFFSET" in line]
    assert [[float(v) for v in o] for o in offsets] == [[0, 1, 0], [0, 2, 0], [0, 3, 0],
                                                          [0, 1, 0]]
    saved = read_bvh(out)
    assert saved.skeleton.metadata["bvh_positions"] == "replace"
    original = read_bvh(BLENDER_STYLE)
    translations = [0, 1, 2, 6, 7, 8]  # Hips and Spine position channels: unchanged
    np.testing.assert_array_equal(saved.motion.frames[0, translations],
                                  original.motion.frames[0, translations])


REAL = wild_files() + sorted(WILD_IN_REPO.glob("*.bvh"))


@pytest.mark.parametrize("path", REAL, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_real_files_round_trip_with_their_convention(path: Path) -> None:
    """Every real file written back (as ikviewer writes it) reads with the same convention,
    and the same OFFSETs, values and joint positions up to 15-digit and degree-radian
    rounding (video2bvh writes 17 digits)."""
    first = read_bvh(path)
    again = parse_bvh(format_bvh(first.motion), path)
    assert again.skeleton.metadata["bvh_positions"] == first.skeleton.metadata["bvh_positions"]
    np.testing.assert_allclose(again.motion.frames, first.motion.frames, rtol=1e-12, atol=1e-12)
    for a, b in zip(first.skeleton.bones, again.skeleton.bones, strict=True):
        np.testing.assert_allclose(a.offset, b.offset, rtol=1e-13, atol=1e-13)
    positions = forward_kinematics_batch(first.skeleton, first.motion.frames[:50]).start_world
    scale = max(1.0, float(np.abs(positions).max()))
    np.testing.assert_allclose(
        forward_kinematics_batch(again.skeleton, again.motion.frames[:50]).start_world,
        positions, rtol=0, atol=1e-12 * scale)


@pytest.mark.parametrize("path", REAL, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_real_files_stand_on_their_floor(path: Path) -> None:
    """No real file is read with its body lifted off its floor: the feet's lowest point
    (median over frames) is within 15% of the hips' height above it from 0, along the axis
    where the hips stand highest above the feet."""
    bvh = read_bvh(path)
    if path.parent.name == "secondlife" or path.name.startswith("opencollar"):
        pytest.skip("Second Life poses put the hips at 0 or seat the figure")
    human = humanoid_of(bvh.skeleton)
    feet = [bvh.skeleton.index(human.bone(role, side)) for side in Side
            for role in (Role.FOOT, Role.TOES) if human.bone(role, side)]
    points = forward_kinematics_batch(bvh.skeleton, bvh.motion.frames).start_world
    hips = points[:, bvh.skeleton.index(human.bone(Role.HIPS))]
    low = points[:, feet].min(axis=1)
    up = max((1, 2), key=lambda axis: float(np.median(hips[:, axis] - low[:, axis])))
    floor = float(np.median(low[:, up]))
    hips_height = float(np.median(hips[:, up] - low[:, up]))
    assert abs(floor) < 0.15 * hips_height, (floor, hips_height, up)
