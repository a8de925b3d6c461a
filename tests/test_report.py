"""The file report behind `ikviewer info` (formats/report.py), on real and hand-made files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import WILD_IN_REPO, wild_files

from ikviewer.formats import load
from ikviewer.formats.report import UNIT_GUESSES, file_report, metres_of
from ikviewer.resources import default_skeleton_path

DATA = Path(__file__).resolve().parent / "data"


def test_course_file_in_metres() -> None:
    """GAMES-105's walk (in the repo): BVH at 60 fps, up y, 1.56 m guessed as metres."""
    report = file_report(load(WILD_IN_REPO / "games105_walk60.bvh"))
    assert report.format == "BVH" and report.frames == 182
    assert report.frame_rate_hz == pytest.approx(60.0, rel=1e-4)
    assert report.duration_s == pytest.approx(182 / 60.0, rel=1e-4)
    assert report.joints == 20 and len(report.end_sites) == 5
    assert report.end_sites["lToeJoint_end"] == "lToeJoint"
    assert report.positions == "add" and report.positions_rule == "no difference"
    assert report.figure.up_axis == "y" and report.figure.source == "motion"
    assert 1.4 < report.figure.height_units < 1.8
    assert report.metres.source == "guess" and report.metres.metres_per_unit == 1.0
    assert any("metres" in text for text in report.assumed)
    assert report.family == "other" and report.roles["left lower_leg"] == "lKnee"
    assert report.missing == ("neck",) and report.warnings == ()


def test_lafan_root_offset_is_replace_with_its_evidence(wild) -> None:
    """LaFAN1 (root OFFSET at the hips' rest position): replace, by the floor rule, in cm."""
    report = file_report(load(wild.file("lafan1/walk1_subject1_first18.bvh")))
    assert report.positions == "replace" and report.positions_rule == "root floor"
    assert "as add at 91.8" in report.positions_evidence
    assert report.family == "LaFAN1/Ubisoft"
    assert report.metres.how.startswith("guess: centimetres")
    assert 1.5 < report.metres.height_m < 1.7


def test_video_export_z_up_in_millimetres(wild) -> None:
    """video2bvh: up z measured from the motion, millimetres guessed, head not found."""
    report = file_report(load(wild.file("video2bvh/cxk.bvh")))
    assert report.figure.up_axis == "z"
    assert report.metres.how.startswith("guess: millimetres")
    assert "head" in report.missing


def test_asf_units_from_the_file_and_assumed_rate(mocap) -> None:
    """CMU ASF/AMC: metres from :units length, 120 fps assumed (said), limits counted."""
    loaded = load(mocap.file("02.asf"), mocap.file("02_01.amc"))
    report = file_report(loaded)
    assert report.format == "ASF/AMC" and report.frames == loaded.motion.n_frames
    assert report.metres.source == "file"
    assert report.metres.metres_per_unit == pytest.approx(2.54 / 100 / 0.45)
    assert report.frame_rate_hz == 120.0 and "assumed" in report.frame_rate_source
    assert any("frame rate" in text for text in report.assumed)
    limited = np.isfinite(loaded.skeleton.limits()).any(axis=1)
    assert report.limits["dofs"] == int(limited.sum()) > 0
    assert report.family == "CMU ASF" and report.positions is None


def test_skeleton_alone_says_the_rest_pose_was_measured() -> None:
    """An ASF without motion: the rest pose is measured, and the report says so."""
    report = file_report(load(default_skeleton_path()))
    assert report.frames == 0 and report.frame_rate_hz is None and report.duration_s is None
    assert report.figure.source == "rest pose"
    assert any("rest pose" in text for text in report.assumed)


def test_end_site_clash_is_explained() -> None:
    """A real joint named Head_end makes Head's End Site Head_end2, and the rule says why."""
    report = file_report(load(DATA / "end_site_collision.bvh"))
    assert report.end_sites["Head_end2"] == "Head"
    assert "Head_end2 took the next free" in report.end_site_rule


def test_no_unit_guess_for_what_is_not_a_person() -> None:
    """A three-joint test file is no humanoid: no metres are guessed from its height."""
    report = file_report(load(DATA / "end_site_collision.bvh"))
    assert report.metres.height_m is None and report.metres.source == "none"
    assert not any("metres" in text for text in report.assumed)


@pytest.mark.parametrize(("height", "unit"), [(1.75, "metres"), (175.0, "centimetres"),
                                              (1750.0, "millimetres"), (69.0, "inches"),
                                              (30.0, "CMU")])
def test_unit_guess_picks_the_plain_unit(height: float, unit: str) -> None:
    """A standing height is read in the unit that makes a 1.0-2.4 m person, nearest 1.7 m."""
    skeleton = load(WILD_IN_REPO / "games105_walk60.bvh").skeleton
    metres = metres_of(skeleton, height)
    assert metres.source == "guess" and unit in metres.how
    assert 1.0 <= metres.height_m <= 2.4
    assert metres_of(skeleton, 7.0).height_m is None  # 7 units: no plain unit
    assert len(UNIT_GUESSES) == 5


def test_truncated_file_warns_with_the_frames_kept(tmp_path: Path) -> None:
    """A file that says 3 frames and holds 2: reported on its complete row(s), with the
    truncation warning."""
    cut = tmp_path / "cut.bvh"
    cut.write_text((DATA / "root_offset.bvh").read_text().replace("Frames: 2", "Frames: 3"))
    report = file_report(load(cut, keep_complete_frames=True))
    assert report.frames in (1, 2)
    assert len(report.warnings) == 1 and "truncated" in report.warnings[0]


@pytest.mark.parametrize("path", wild_files() + sorted(WILD_IN_REPO.glob("*.bvh")),
                         ids=lambda p: f"{p.parent.name}/{p.name}")
def test_real_files_load_without_warnings(path: Path) -> None:
    """No valid real file is reported with a warning; each says how it was read."""
    report = file_report(load(path))
    assert report.warnings == ()
    assert report.positions_evidence and report.figure.evidence and report.metres.how
    assert report.to_json()["positions"]["convention"] in ("add", "replace")


def test_family_unit_comes_first() -> None:
    """A Second Life pose (in the repo) is read in inches, the unit of Second Life files,
    even where its height alone would say another unit."""
    report = file_report(load(WILD_IN_REPO / "opencollar_bend_1.bvh"))
    assert report.family == "Second Life"
    assert report.metres.how.startswith("guess: inches, as Second Life files are written")
    assert report.metres.metres_per_unit == 0.0254
    kneeling = metres_of(load(WILD_IN_REPO / "opencollar_bend_1.bvh").skeleton, 39.2,
                         family=report_family("Second Life"))
    assert kneeling.height_m == pytest.approx(0.996, abs=1e-3)  # CMU units would say 2.2 m


def report_family(value: str):
    from ikviewer.model.bone_names import NameFamily

    return NameFamily(value)
