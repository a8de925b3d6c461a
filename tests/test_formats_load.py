"""Tests for `ikviewer.formats.load`'s messages: missing, truncated and misnamed files."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import mocap_file
from test_amc import TINY_AMC, TINY_C

from ikviewer.errors import SkeletonFormatError, TruncatedFileError
from ikviewer.formats import load, sniff_format
from ikviewer.formats.amc import parse_amc
from ikviewer.formats.asf import parse_asf

DATA = Path(__file__).resolve().parent / "data"


def test_missing_file_has_no_line_zero(tmp_path: Path) -> None:
    """A missing file says `path: cannot read file (reason)`, with no line number."""
    path = tmp_path / "absent.asf"
    with pytest.raises(SkeletonFormatError) as info:
        load(path)
    assert str(info.value) == f"{path}: cannot read file (No such file or directory)"


# ---- truncated files --------------------------------------------------------------------------


def test_asf_cut_inside_a_field_name_says_truncated() -> None:
    """An ASF cut inside 'length' says it looks truncated, at its last line, not 'lengt'."""
    cut = TINY_C[: TINY_C.index("length", TINY_C.index("name c")) + 5]
    last_line = cut.count("\n") + 1
    with pytest.raises(TruncatedFileError) as info:
        parse_asf(cut, "cut.asf")
    assert info.value.line == last_line
    assert info.value.message.startswith("the file looks truncated: it ends here")
    assert "'lengt'" in info.value.message  # what was found stays in the message


@pytest.mark.parametrize("fraction", [0.3, 0.6, 0.97])
def test_asf_cut_anywhere_says_truncated(fraction: float) -> None:
    """A real ASF cut at several points always reports truncation at its last line."""
    text = mocap_file("02.asf").read_text()
    cut = text[: int(len(text) * fraction)]
    with pytest.raises(TruncatedFileError) as info:
        parse_asf(cut, "02.asf")
    assert info.value.line == cut.rstrip("\n").count("\n") + 1
    assert "looks truncated" in info.value.message


def test_complete_asf_with_an_error_on_its_last_line_is_not_called_truncated() -> None:
    """After the :hierarchy 'end' a bad last line is an ordinary error."""
    with pytest.raises(SkeletonFormatError) as info:
        parse_asf(TINY_C + "zzz\n", "x.asf")
    assert not isinstance(info.value, TruncatedFileError)


def test_amc_cut_inside_a_frame_keeps_the_complete_frames() -> None:
    """An AMC cut in frame 11 says so at its last line and carries frame 10 as `partial`."""
    skeleton = parse_asf(TINY_C)
    cut = TINY_AMC[: TINY_AMC.index("root 0 0 0 0 90 0") + 10]  # "root 0 0 " of frame 11
    with pytest.raises(TruncatedFileError) as info:
        parse_amc(cut, skeleton, "cut.amc")
    error = info.value
    assert error.line == cut.count("\n") + 1
    assert "looks truncated" in error.message and "inside frame 11" in error.message
    assert "frame 10 is complete" in error.message
    complete = parse_amc(TINY_AMC, skeleton)
    assert error.partial.frame_numbers.tolist() == [10]
    np.testing.assert_array_equal(error.partial.frames, complete.frames[:1])


def test_amc_cut_after_a_frame_number_or_with_bones_missing_is_truncated() -> None:
    """A last frame that has only its number, or misses bones at the end, is cut off."""
    skeleton = parse_asf(TINY_C)
    for cut in (TINY_AMC[: TINY_AMC.index("11\n") + 3],
                TINY_AMC[: TINY_AMC.index("c\n")]):
        with pytest.raises(TruncatedFileError) as info:
            parse_amc(cut, skeleton, "cut.amc")
        assert info.value.partial.n_frames == 1


def test_amc_missing_bones_in_the_middle_is_not_truncation() -> None:
    """A frame without some bones followed by more frames is an ordinary error."""
    skeleton = parse_asf(TINY_C)
    text = TINY_AMC.replace("a 90\n", "")
    with pytest.raises(SkeletonFormatError) as info:
        parse_amc(text, skeleton, "x.amc")
    assert not isinstance(info.value, TruncatedFileError)
    assert "frame 10 has no values for a" in info.value.message


def test_amc_cut_in_its_first_frame_has_no_partial() -> None:
    """Nothing complete: truncated, partial None."""
    skeleton = parse_asf(TINY_C)
    with pytest.raises(TruncatedFileError) as info:
        parse_amc(TINY_AMC[: TINY_AMC.index("a 90")], skeleton, "x.amc")
    assert info.value.partial is None and "first frame" in info.value.message


def test_load_keeps_the_complete_frames_of_a_real_truncated_amc(tmp_path: Path) -> None:
    """load(keep_complete_frames=True) gives the complete frames and a warning; else raises."""
    asf = mocap_file("02.asf")
    text = mocap_file("02_01.amc").read_text()
    amc = tmp_path / "cut.amc"
    amc.write_text(text[: len(text) // 2])
    with pytest.raises(TruncatedFileError):
        load(asf, amc)
    loaded = load(asf, amc, keep_complete_frames=True)
    full = load(asf, mocap_file("02_01.amc")).motion
    n = loaded.motion.n_frames
    assert 100 < n < full.n_frames
    np.testing.assert_array_equal(loaded.motion.frames, full.frames[:n])
    assert "looks truncated" in loaded.warning and f"{n} complete frames" in loaded.warning
    assert load(asf, mocap_file("02_01.amc")).warning is None


# ---- misnamed files ---------------------------------------------------------------------------


def test_sniff_format_reads_the_first_words(tmp_path: Path) -> None:
    """HIERARCHY -> bvh, ':version' (after comments) -> asf, ':FULLY-SPECIFIED' -> amc."""
    cases = {"a": "HIERARCHY\nROOT x\n", "b": "# made by hand\n:version 1.10\n",
             "c": "#!OML:ASF x.asf\n:FULLY-SPECIFIED\n", "d": "hello\n"}
    for name, text in cases.items():
        (tmp_path / name).write_text(text)
    assert [sniff_format(tmp_path / n) for n in "abcd"] == ["bvh", "asf", "amc", None]
    assert sniff_format(tmp_path / "absent") is None


def test_bvh_saved_as_asf_gets_a_hint(tmp_path: Path) -> None:
    """A BVH file named .asf: 'this looks like a BVH file'."""
    path = tmp_path / "walk.asf"
    shutil.copy(DATA / "root_offset.bvh", path)
    with pytest.raises(SkeletonFormatError, match="this looks like a BVH file.*rename it to .bvh"):
        load(path)


def test_asf_saved_as_bvh_gets_a_hint(tmp_path: Path) -> None:
    """An ASF file named .bvh: 'this looks like an ASF skeleton file'."""
    path = tmp_path / "tiny.bvh"
    path.write_text(TINY_C)
    with pytest.raises(SkeletonFormatError, match="this looks like an ASF skeleton file"):
        load(path)


def test_asf_given_as_the_motion_and_amc_as_the_skeleton_get_hints(tmp_path: Path) -> None:
    """Swapped ASF and AMC: each message says which kind the file looks like."""
    asf, amc = tmp_path / "tiny.asf", tmp_path / "tiny.amc"
    asf.write_text(TINY_C)
    amc.write_text(TINY_AMC)
    with pytest.raises(SkeletonFormatError, match="looks like an ASF skeleton file, not an AMC"):
        load(asf, asf)
    swapped = tmp_path / "motion.asf"
    swapped.write_text(TINY_AMC)
    with pytest.raises(SkeletonFormatError, match="looks like an AMC motion file") as info:
        load(swapped)
    assert "truncated" not in info.value.message


def test_unknown_extension_with_known_content_gets_a_hint(tmp_path: Path) -> None:
    """walk.txt holding BVH: unknown type, and the hint to rename it."""
    path = tmp_path / "walk.txt"
    shutil.copy(DATA / "root_offset.bvh", path)
    with pytest.raises(SkeletonFormatError, match="unknown file type.*looks like a BVH file"):
        load(path)


def test_a_valid_file_never_pays_for_the_hint(tmp_path: Path) -> None:
    """A well-formed ASF loads as before (the sniffing only runs on failure)."""
    path = tmp_path / "tiny.asf"
    path.write_text(TINY_C)
    assert load(path).skeleton.n_bones == 4


def test_bvh_cut_inside_its_motion_keeps_the_complete_rows(tmp_path: Path) -> None:
    """A BVH cut in the middle of a data row: truncated at its last line, rows before kept."""
    text = (DATA / "blender_style.bvh").read_text()
    cut = text[: text.rindex("0.500000")]  # inside row 2, after the root's six values
    path = tmp_path / "cut.bvh"
    path.write_text(cut)
    with pytest.raises(TruncatedFileError) as info:
        load(path)
    assert info.value.line == cut.count("\n") + 1
    assert "looks truncated" in info.value.message and "row 1 is complete" in info.value.message
    loaded = load(path, keep_complete_frames=True)
    full = load(DATA / "blender_style.bvh").motion
    assert loaded.motion.n_frames == 1
    np.testing.assert_array_equal(loaded.motion.frames, full.frames[:1])
    assert "1 complete frames" in loaded.warning


def test_real_bvh_with_missing_rows_is_truncated(tmp_path: Path) -> None:
    """131_01.bvh cut after 500 whole rows: Frames: says 994, the 500 rows are kept."""
    lines = mocap_file("131_01.bvh").read_bytes().splitlines(keepends=True)
    start = next(i for i, line in enumerate(lines) if line.lower().startswith(b"frame time"))
    path = tmp_path / "cut.bvh"
    path.write_bytes(b"".join(lines[: start + 1 + 500]))
    with pytest.raises(TruncatedFileError, match="says 994 but the file has 500 data rows"):
        load(path)
    assert load(path, keep_complete_frames=True).motion.n_frames == 500
