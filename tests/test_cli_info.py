"""`ikviewer info FILE [--motion FILE.amc] [--json]` (commands/info.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import WILD_IN_REPO

from ikviewer.cli import main

WALK = WILD_IN_REPO / "games105_walk60.bvh"
KEYS = {"file", "format", "motion", "joints", "end_sites", "end_site_rule", "dofs", "frames",
        "frame_rate_hz", "frame_rate_source", "duration_s", "positions", "up_axis",
        "up_axis_source", "up_axis_evidence", "height_units", "floor_units", "height_m",
        "metres_per_unit", "metres_source", "metres_how", "limits", "family", "roles",
        "missing_roles", "assumed", "warnings"}


def _info(capsys, *args: str) -> tuple[int, str, str]:
    status = main(["info", *args])
    out, err = capsys.readouterr()
    return status, out, err


def test_json_has_the_documented_keys(capsys) -> None:
    """--json prints one object with exactly the README's keys, and leaves the file alone."""
    before = WALK.read_bytes()
    status, out, _ = _info(capsys, str(WALK), "--json")
    assert status == 0 and out.count("\n") == 1
    data = json.loads(out)
    assert set(data) == KEYS
    assert data["format"] == "BVH" and data["frames"] == 182 and data["up_axis"] == "y"
    assert data["positions"] == {"convention": "add", "rule": "no difference",
                                 "evidence": data["positions"]["evidence"]}
    assert data["roles"]["left foot"] == "lAnkle" and data["missing_roles"] == ["neck"]
    assert WALK.read_bytes() == before


def test_text_names_every_fact(capsys) -> None:
    """The readable form has a line per fact."""
    status, out, _ = _info(capsys, str(WALK))
    assert status == 0
    for start in ("file:", "format: BVH", "joints: 20", "End Sites: 5", "frames: 182 at 60",
                  "BVH positions: add", "up axis: y", "figure height:", "joint limits: none",
                  "bone names: other", "humanoid roles:", "not found: neck", "assumed:"):
        assert any(line.startswith(start) for line in out.splitlines()), (start, out)


def test_up_override(capsys) -> None:
    """--up z takes Z as up and says it was given."""
    status, out, _ = _info(capsys, str(WALK), "--json", "--up", "z")
    data = json.loads(out)
    assert status == 0 and data["up_axis"] == "z" and data["up_axis_source"] == "override"


def test_asf_with_motion(capsys, mocap) -> None:
    """--motion names the AMC; metres come from the file."""
    status, out, _ = _info(capsys, str(mocap.file("02.asf")), "--motion",
                           str(mocap.file("02_01.amc")), "--json")
    data = json.loads(out)
    assert status == 0 and data["format"] == "ASF/AMC" and data["motion"].endswith("02_01.amc")
    assert data["metres_source"] == "file" and data["positions"] is None


@pytest.mark.parametrize(("args", "words"), [
    (["/nonexistent/x.bvh"], "cannot read"),
    ([str(WALK), "--motion", "x.amc"], "a BVH file holds its own motion"),
    ([str(Path(__file__))], "unknown file type"),
])
def test_bad_input_exits_2(capsys, args: list[str], words: str) -> None:
    """A missing file, a motion for a BVH, another file type: exit 2 and a message."""
    status, out, err = _info(capsys, *args)
    assert status == 2 and out == "" and words in err
