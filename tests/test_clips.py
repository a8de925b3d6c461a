"""Tests for ikviewer.formats.clips: frame numbers, saving whole clips (AMC header, BVH layout)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import mocap_file

from ikviewer.errors import PoseError, UsageError
from ikviewer.formats.amc import read_amc
from ikviewer.formats.asf import read_asf
from ikviewer.formats.bvh import read_bvh
from ikviewer.formats.clips import Clip


def _walk() -> Clip:
    return Clip.open(mocap_file("07-walk.asf"), mocap_file("07_05-walk.amc"))


def test_clip_keeps_the_amc_frame_numbers_and_an_untouched_original() -> None:
    """Rows carry the AMC's numbers; the original is read-only and values start equal."""
    clip = _walk()
    assert clip.n_frames == 517
    assert clip.frame_numbers[0] == 1 and clip.frame_numbers[-1] == 517
    assert clip.index(200) == 199
    with pytest.raises(PoseError, match="frame 0 does not exist"):
        clip.index(0)
    assert not clip.original.flags.writeable
    assert np.array_equal(clip.values, clip.original)
    clip.values[3, 0] += 1.0
    assert clip.changed_rows().tolist().count(True) == 1
    assert clip.original[3, 0] != clip.values[3, 0]


def test_saved_amc_keeps_the_header_numbers_and_values(tmp_path: Path) -> None:
    """An edited AMC has the opened file's header lines, all frames, their numbers."""
    clip = _walk()
    clip.values[10:20, 5] += 0.25
    out = tmp_path / "edited.amc"
    clip.save(out)
    text = out.read_text()
    original = mocap_file("07_05-walk.amc").read_text().splitlines()
    assert text.splitlines()[:3] == original[:3]
    back = read_amc(out, read_asf(mocap_file("07-walk.asf")))
    assert np.array_equal(back.frame_numbers, clip.frame_numbers)
    assert np.allclose(back.frames, clip.values, rtol=1e-12, atol=1e-12)


def test_amc_with_renumbered_frames_keeps_its_numbers(tmp_path: Path) -> None:
    """A clip whose AMC starts at frame 100 saves frames numbered from 100."""
    lines = mocap_file("07_05-walk.amc").read_text().splitlines()
    renumbered, frame = [], 99
    for line in lines:
        if line.strip().isdigit():
            frame += 1
            line = str(frame)
        renumbered.append(line)
    source = tmp_path / "late.amc"
    source.write_text("\n".join(renumbered) + "\n")
    clip = Clip.open(mocap_file("07-walk.asf"), source)
    assert clip.index(100) == 0
    clip.save(tmp_path / "out.amc")
    back = Clip.open(mocap_file("07-walk.asf"), tmp_path / "out.amc")
    assert back.frame_numbers[0] == 100 and back.frame_numbers[-1] == 616


def test_saved_bvh_has_the_same_hierarchy_channels_and_frame_time(tmp_path: Path) -> None:
    """The BVH writes the same joints and channel lines, the frame time, values round trip."""
    source = mocap_file("131_01.bvh")
    clip = Clip.open(source)
    clip.values[:, 3] += 0.01
    out = tmp_path / "edited.bvh"
    clip.save(out)
    back = read_bvh(out)
    assert back.motion.frame_time_s == clip.frame_time_s
    assert np.allclose(back.motion.frames, clip.values, rtol=1e-12, atol=1e-10)

    def channels(path: Path) -> list[str]:
        return [" ".join(line.split()) for line in path.read_text().splitlines()
                if line.split()[:1] in (["CHANNELS"], ["JOINT"], ["ROOT"], ["End"])]

    assert channels(out) == channels(source)


def test_save_refuses_the_opened_files_and_the_wrong_format(tmp_path: Path) -> None:
    """Never over an input; an ASF clip saves .amc, a BVH clip .bvh."""
    clip = _walk()
    with pytest.raises(UsageError, match="refusing to overwrite"):
        clip.save(mocap_file("07_05-walk.amc"))
    bvh_clip = Clip.open(mocap_file("131_01.bvh"))
    with pytest.raises(UsageError, match="saved as .bvh"):
        bvh_clip.save(tmp_path / "x.amc")
    with pytest.raises(UsageError, match=r"\.amc or \.bvh"):
        clip.save(tmp_path / "x.txt")
    with pytest.raises(UsageError, match="--motion"):
        Clip.open(mocap_file("07-walk.asf"))


def test_saved_bvh_loads_in_bvhio(tmp_path: Path) -> None:
    """An independent reader (bvhio) reads the saved BVH with our frame count and values."""
    bvhio = pytest.importorskip("bvhio")
    clip = Clip.open(mocap_file("131_01.bvh"))
    out = tmp_path / "edited.bvh"
    clip.save(out)
    container = bvhio.readAsBvh(str(out))
    assert container.FrameCount == clip.n_frames
    assert container.FrameTime == pytest.approx(clip.frame_time_s)
    root = container.Root
    assert root.Name == clip.skeleton.root.name
    position = np.array(root.Keyframes[5].Position)
    assert np.allclose(position, clip.values[5, :3], atol=1e-9)


def test_an_edited_asf_clip_exports_as_bvh_with_the_same_positions(tmp_path: Path) -> None:
    """ASF clip -> .bvh: the converter's export; every joint where the ASF FK has the bone."""
    from ikviewer.kinematics.fk import forward_kinematics_batch

    clip = _walk()
    clip.values[100:110, 8] += 0.2
    out = tmp_path / "edited.bvh"
    clip.save(out)
    back = read_bvh(out)
    assert back.motion.n_frames == clip.n_frames
    asf = forward_kinematics_batch(clip.skeleton, clip.values)
    bvh = forward_kinematics_batch(back.skeleton, back.motion.frames)
    for bone in clip.skeleton.bones:
        joint = back.skeleton.index(bone.name)
        assert np.abs(bvh.start_world[:, joint] - asf.start_world[:, bone.index]).max() < 1e-4
