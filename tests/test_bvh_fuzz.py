"""Property-based tests for the BVH reader and writer: generated files and mutated files."""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
import pytest
from conftest import MOCAP_DIR
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ikviewer.errors import SkeletonFormatError
from ikviewer.formats.bvh import BVHFile, format_bvh, parse_bvh

FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

CHANNEL_NAMES = ["Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"]
NAME_ALPHABET = "abcXYZ019:.-|äß"  # no '_', so no joint can be called "<joint>_end"


@dataclass
class JointSpec:
    """One joint of a generated file."""

    name: str
    parent: int
    offset: tuple[float, float, float]
    channels: list[str]
    end_site: tuple[float, float, float] | None


@dataclass
class FileSpec:
    """A generated BVH file: joints (parents before children) and data rows in degrees."""

    joints: list[JointSpec]
    rows: list[list[float]]
    frame_time: float


finite = st.floats(-500, 500, allow_nan=False, allow_infinity=False)
triples = st.tuples(finite, finite, finite)


@st.composite
def file_specs(draw: st.DrawFn) -> FileSpec:
    """Random trees with random channels (any order), End Sites, names and frames."""
    n = draw(st.integers(1, 6))
    names = draw(
        st.lists(
            st.text(NAME_ALPHABET, min_size=1, max_size=8), min_size=n, max_size=n, unique=True
        )
    )
    joints = []
    for i in range(n):
        parent = -1 if i == 0 else draw(st.integers(0, i - 1))
        subset = draw(st.lists(st.sampled_from(CHANNEL_NAMES), unique=True, min_size=int(i == 0)))
        joints.append(JointSpec(names[i], parent, draw(triples), subset, None))
    for joint in joints:
        is_leaf = all(j.parent != joints.index(joint) for j in joints)
        if is_leaf and draw(st.booleans()):
            joint.end_site = draw(triples)
    n_dofs = sum(len(j.channels) for j in joints)
    n_frames = draw(st.integers(0, 4))
    rows = [draw(st.lists(finite, min_size=n_dofs, max_size=n_dofs)) for _ in range(n_frames)]
    frame_time = draw(st.floats(1e-4, 1.0))
    return FileSpec(joints, rows, frame_time)


def children_of(spec: FileSpec, index: int) -> list[int]:
    return [k for k, j in enumerate(spec.joints) if j.parent == index]


def dfs_order(spec: FileSpec) -> list[int]:
    """Joint indices in the order a BVH file lists them (depth first, file order)."""
    out, stack = [], [0]
    while stack:
        index = stack.pop()
        out.append(index)
        stack.extend(reversed(children_of(spec, index)))
    return out


@st.composite
def spec_and_text(draw: st.DrawFn) -> tuple[FileSpec, str]:
    """A spec and a text for it written by hand here (not by format_bvh), with odd layout."""
    spec = draw(file_specs())
    newline = st.sampled_from(["\n", "\r\n"])
    indent = draw(st.sampled_from(["\t", "  ", "", " \t"]))
    case = st.sampled_from([str.upper, str.lower, str.title, lambda s: s])

    def word(keyword: str) -> str:
        return draw(case)(keyword)

    def line(depth: int, text: str) -> str:
        return indent * depth + text + draw(st.sampled_from(["", " ", "\t "])) + draw(newline)

    def opening(depth: int, head: str) -> str:
        if draw(st.booleans()):
            return line(depth, head + " {")
        return line(depth, head) + line(depth, "{")

    def block(index: int, depth: int) -> str:
        joint = spec.joints[index]
        head = word("ROOT" if index == 0 else "JOINT") + " " + joint.name
        text = opening(depth, head)
        text += line(depth + 1, word("OFFSET") + " " + " ".join(map(repr, joint.offset)))
        channels = [draw(case)(c) for c in joint.channels]
        text += line(depth + 1, " ".join([word("CHANNELS"), str(len(channels)), *channels]))
        for child in children_of(spec, index):
            text += block(child, depth + 1)
        if joint.end_site is not None:
            text += opening(depth + 1, word("End") + " " + word("Site"))
            text += line(depth + 2, word("OFFSET") + " " + " ".join(map(repr, joint.end_site)))
            text += line(depth + 1, "}")
        if draw(st.booleans()):
            text += draw(newline)  # a blank line
        return text + line(depth, "}")

    order = dfs_order(spec)
    columns = np.cumsum([0] + [len(spec.joints[k].channels) for k in range(len(spec.joints))])
    text = line(0, word("HIERARCHY")) + block(0, 0) + line(0, word("MOTION"))
    text += line(0, "Frames:" + draw(st.sampled_from([" ", "\t"])) + str(len(spec.rows)))
    text += line(0, word("Frame Time") + ": " + repr(spec.frame_time))
    for row in spec.rows:
        # the file lists values joint by joint in file (depth-first) order
        values = [v for k in order for v in row[columns[k] : columns[k + 1]]]
        text += line(0, " ".join(map(repr, values)))
    if draw(st.booleans()):
        text = text.rstrip("\r\n")
    return spec, text


def assert_same(a: BVHFile, b: BVHFile, atol: float) -> None:
    """Same names, parents, offsets, DOFs, rotation orders and frames."""
    assert a.skeleton.names == b.skeleton.names
    for x, y in zip(a.skeleton.bones, b.skeleton.bones, strict=True):
        assert (x.parent, x.dofs, x.rotation_order) == (y.parent, y.dofs, y.rotation_order)
        np.testing.assert_allclose(x.offset, y.offset, rtol=0, atol=atol)
    np.testing.assert_allclose(a.motion.frames, b.motion.frames, rtol=0, atol=atol)
    assert a.motion.frame_time_s == pytest.approx(b.motion.frame_time_s, rel=1e-14)


@FUZZ
@given(spec_and_text())
def test_generated_files_parse_to_their_spec_and_round_trip(case: tuple[FileSpec, str]) -> None:
    """Generated files parse to the tree, channels and values they were written from (read
    as "add", where every offset is the file's OFFSET); auto round-trips with its choice."""
    spec, text = case
    bvh = parse_bvh(text, positions="add")
    skel = bvh.skeleton
    order = dfs_order(spec)
    assert [n for n in skel.names if not n.endswith("_end")] == [spec.joints[k].name for k in order]
    for joint in spec.joints:
        bone = skel.bone(joint.name)
        parent = "" if joint.parent < 0 else spec.joints[joint.parent].name
        assert (skel.bones[bone.parent].name if bone.parent >= 0 else "") == parent
        assert tuple(bone.offset) == joint.offset
        assert [d.value for d in bone.dofs] == [
            ("t" if c.endswith("position") else "r") + c[0].lower() for c in joint.channels
        ]
        listed = "".join(c[0].lower() for c in joint.channels if c.endswith("rotation"))
        assert bone.rotation_order.startswith(listed) and sorted(bone.rotation_order) == list("xyz")
        if joint.end_site is not None:
            end = skel.bone(joint.name + "_end")
            assert end.parent == bone.index and tuple(end.offset) == joint.end_site
    # values: column by column, degrees -> radians for rotations
    for frame, row in enumerate(spec.rows):
        start = 0
        for joint in spec.joints:
            got = bvh.motion.frames[frame, skel.dof_slice(skel.index(joint.name))]
            want = row[start : start + len(joint.channels)]
            start += len(joint.channels)
            want = [
                np.radians(v) if c.endswith("rotation") else v
                for c, v in zip(joint.channels, want, strict=True)
            ]
            np.testing.assert_allclose(got, want, rtol=1e-15, atol=0)
    assert_same(parse_bvh(format_bvh(bvh.motion), positions="add"), bvh, atol=1e-9)
    auto = parse_bvh(text)
    again = parse_bvh(format_bvh(auto.motion))
    assert again.skeleton.metadata["bvh_positions"] == auto.skeleton.metadata["bvh_positions"]
    assert_same(again, auto, atol=1e-9)


# ---- mutations -----------------------------------------------------------------------------

GARBAGE = st.sampled_from(
    [
        "",
        "x",
        "{",
        "}",
        "{ }",
        "nan",
        "1e999",
        "-",
        "JOINT",
        "End",
        "Site",
        "End Site",
        "MOTION",
        "ROOT",
        "CHANNELS",
        "CHANNELS 3",
        "OFFSET",
        "99999999999999999999",
        "\t",
        "\r",
        "\n",
        "Frames:",
        "Frame Time:",
        "1.2.3",
        "0x1F",
        "ä",
        "\x00",
        "\ufeff",
        "\u2028",
        "-0",
        "+3",
    ]
) | st.text(max_size=6)


def _lines(data: bytes) -> list[bytes]:
    return data.splitlines(keepends=True) or [b""]


@st.composite
def mutations(draw: st.DrawFn, data: bytes) -> bytes:
    """Apply 1 to 3 random edits: delete/duplicate/swap lines, garbage tokens, cuts, bytes."""
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["delete", "duplicate", "swap", "token", "cut", "bytes"]))
        lines = _lines(data)
        i = draw(st.integers(0, len(lines) - 1))
        if kind == "delete":
            del lines[i]
        elif kind == "duplicate":
            lines.insert(i, lines[i])
        elif kind == "swap":
            j = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
        elif kind == "token":
            spans = [m.span() for m in re.finditer(rb"\S+", data)]
            if spans:
                a, b = draw(st.sampled_from(spans))
                data = data[:a] + draw(GARBAGE).encode("utf-8") + data[b:]
            continue
        elif kind == "cut":
            data = data[: draw(st.integers(0, len(data)))]
            continue
        else:
            at = draw(st.integers(0, len(data)))
            data = data[:at] + draw(st.binary(min_size=1, max_size=8)) + data[at:]
            continue
        data = b"".join(lines)
    return data


def trimmed(name: str, n_frames: int = 5) -> bytes:
    """The hierarchy of a real file plus its first frames, with ``Frames:`` set to match."""
    lines = _lines((MOCAP_DIR / name).read_bytes())
    at = next(i for i, ln in enumerate(lines) if ln.strip().lower().startswith(b"frames:"))
    end = b"\r\n" if lines[at].endswith(b"\r\n") else b"\n"
    return b"".join(
        lines[:at] + [b"Frames: %d" % n_frames + end] + lines[at + 1 : at + 2 + n_frames]
    )


@pytest.fixture(scope="module")
def real_texts() -> list[bytes]:
    """Trimmed copies (in memory) of the real BVH files; skips when they are absent."""
    names = ["131_01.bvh", "test_mocapbank.bvh"]
    if not all((MOCAP_DIR / n).is_file() for n in names):
        pytest.skip(f"real mocap files not available in {MOCAP_DIR}")
    return [trimmed(n) for n in names]


def parse_or_format_error(data: bytes) -> None:
    """Parse; only SkeletonFormatError may escape, and its line must lie inside the file."""
    try:
        parse_bvh(data, "fuzz.bvh")
    except SkeletonFormatError as exc:
        n_lines = max(1, len(re.split(rb"\r\n|\r|\n", data.rstrip(b"\r\n"))))
        assert 1 <= exc.line <= n_lines + 1, (exc, n_lines)
        assert exc.message and str(exc).startswith(f"fuzz.bvh:{exc.line}: ")


def test_trimmed_real_files_parse(real_texts: list[bytes]) -> None:
    """The trimmed real texts used as fuzzing seeds are valid, with 5 frames each."""
    for data in real_texts:
        assert parse_bvh(data).motion.n_frames == 5


@FUZZ
@given(data=st.data(), which=st.integers(0, 1))
def test_mutated_real_files_raise_only_format_errors(
    real_texts: list[bytes], data: st.DataObject, which: int
) -> None:
    """Mutated real files either parse or raise SkeletonFormatError, never anything else."""
    parse_or_format_error(data.draw(mutations(real_texts[which])))


@FUZZ
@given(data=st.data(), case=spec_and_text())
def test_mutated_generated_files_raise_only_format_errors(
    data: st.DataObject, case: tuple[FileSpec, str]
) -> None:
    """Mutated generated files either parse or raise SkeletonFormatError, never anything else."""
    parse_or_format_error(data.draw(mutations(case[1].encode("utf-8"))))


@FUZZ
@given(data=st.data(), which=st.integers(0, 1))
def test_dropping_a_value_from_a_frame_is_always_reported(
    real_texts: list[bytes], data: st.DataObject, which: int
) -> None:
    """Removing one value from a data row raises an error naming that frame and its line
    (from the last row, at the end of the file: that the file looks truncated)."""
    lines = _lines(real_texts[which])
    first_row = len(lines) - 5
    row = data.draw(st.integers(0, 4))
    values = lines[first_row + row].split()
    k = data.draw(st.integers(0, len(values) - 1))
    lines[first_row + row] = b" ".join(values[:k] + values[k + 1 :]) + b"\n"
    with pytest.raises(SkeletonFormatError) as info:
        parse_bvh(b"".join(lines), "drop.bvh")
    assert info.value.line == first_row + row + 1
    if row == 4:
        assert info.value.message.startswith("the file looks truncated")
        assert f"its last row has {len(values) - 1} of {len(values)} values" in info.value.message
        return
    assert f"frame {row + 1} has too few values" in info.value.message
    assert f"expected {len(values)}, found {len(values) - 1}" in info.value.message


def test_auto_keeps_its_choice_on_a_near_tie_through_a_write() -> None:
    """Hypothesis's find: the inner joints' values as near their OFFSET as zero (a tie up to
    the 17th digit, which a write at 15 significant digits moves) read as add, written, then
    read back as replace. A near tie is a tie (read as add) both times."""
    text = "\n".join([
        "HIERARCHY", "ROOT r", "{", "OFFSET 0 0 0", "CHANNELS 2 Xposition Yposition",
        "JOINT a", "{", "OFFSET 1 0 0", "CHANNELS 1 Xposition",
        "JOINT b", "{", "OFFSET -179.393730038142 0 0", "CHANNELS 1 Xposition",
        "End Site", "{", "OFFSET 0 1 0", "}", "}", "}", "}",
        "MOTION", "Frames: 2", "Frame Time: 0.1",
        "0 0 0 332.99999999999994", "0 0 1 -179.564638241333", ""])
    auto = parse_bvh(text)
    again = parse_bvh(format_bvh(auto.motion))
    assert auto.skeleton.metadata["bvh_positions"] == "add"
    assert again.skeleton.metadata["bvh_positions"] == "add"
