"""Tests of `ikviewer edit`: exact JSON, exit status, saved clips, notes, bad input."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO_ROOT, mocap_file
from ik_testing import suite_engine

from ikviewer.cli import main
from ikviewer.formats.clips import Clip
from ikviewer.kinematics.fk import forward_kinematics_batch

TOP_KEYS = ["frames", "changed_frames", "seconds", "engine", "keys", "plants", "out"]
GOAL_KEYS = ["bone", "kind", "position_error", "orientation_error_deg", "reached"]


def _walk_files() -> tuple[Path, Path]:
    return mocap_file("07-walk.asf"), mocap_file("07_05-walk.amc")


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _edits(tmp_path: Path, data: dict) -> Path:
    path = tmp_path / "edits.json"
    path.write_text(json.dumps(data))
    return path


def _hand_target(frame: int, offset: tuple[float, float, float]) -> list[float]:
    asf, amc = _walk_files()
    clip = Clip.open(asf, amc)
    fk = forward_kinematics_batch(clip.skeleton, clip.original)
    tip = fk.end_world[clip.index(frame), clip.skeleton.index("rhand")]
    return [float(v) for v in tip + np.array(offset)]


def test_edit_prints_the_exact_json_and_saves_the_whole_clip(tmp_path: Path, capsys) -> None:
    """Keys and detected plants: exit 0, the issue's JSON, the AMC holds the derived clip."""
    asf, amc = _walk_files()
    before = (_digest(asf), _digest(amc))
    edits = _edits(tmp_path, {"keys": [{"frame": 200, "before": 30, "after": 30, "goals": [
        {"bone": "rhand", "position": _hand_target(200, (1.0, 2.0, 0.0))},
        {"bone": "lfoot", "pin": "pose"}]}]})
    out = tmp_path / "out.amc"
    code = main(["edit", str(asf), "--motion", str(amc), "--edits", str(edits),
                 "--detect-plants", "rfoot", "--out", str(out), "--json"])
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    assert code == 0, captured.err
    assert list(result) == TOP_KEYS
    assert result["frames"] == 517 and result["out"] == str(out)
    assert 0 < result["changed_frames"] < 517
    assert isinstance(result["seconds"], float) and result["seconds"] > 0
    assert result["engine"] == suite_engine()  # (auto: numpy, or compiled in that mode)
    key = result["keys"][0]
    assert key["frame"] == 200 and [list(g) for g in key["goals"]] == [GOAL_KEYS, GOAL_KEYS]
    assert [g["kind"] for g in key["goals"]] == ["position", "pin"]
    assert all(g["reached"] for g in key["goals"])
    assert key["goals"][0]["orientation_error_deg"] is None
    assert key["goals"][1]["orientation_error_deg"] is not None  # a pose pin holds G too
    assert result["plants"] and all(list(p) == ["bone", "frames", "max_drift"]
                                    for p in result["plants"])
    assert all(p["bone"] == "rfoot" and p["max_drift"] <= 1e-3 for p in result["plants"])
    assert "foot slide" in captured.err
    saved = Clip.open(asf, out)
    original = Clip.open(asf, amc)
    changed = np.any(saved.original != original.original, axis=1)
    assert changed.sum() == result["changed_frames"]
    assert (_digest(asf), _digest(amc)) == before
    assert out.read_text().splitlines()[:3] == amc.read_text().splitlines()[:3]


def test_edit_on_bvh_writes_a_bvh_that_reads_back(tmp_path: Path, capsys) -> None:
    """A BVH clip saves as BVH with the same frame time; the values read back."""
    source = mocap_file("131_01.bvh")
    out = tmp_path / "out.bvh"
    code = main(["edit", str(source), "--detect-plants", "LeftToe", "--out", str(out),
                 "--json"])
    result = json.loads(capsys.readouterr().out)
    assert code == 0 and result["frames"] == 994
    saved, original = Clip.open(out), Clip.open(source)
    assert saved.frame_time_s == original.frame_time_s
    assert np.any(saved.original != original.original)


def test_a_window_past_the_clip_end_is_cut_with_a_note(tmp_path: Path, capsys) -> None:
    """A key near the last frame with a long window: cut, noted on stderr, still exit 0."""
    asf, amc = _walk_files()
    edits = _edits(tmp_path, {"keys": [{"frame": 510, "before": 10, "after": 30, "goals": [
        {"bone": "rhand", "position": _hand_target(510, (0.0, 1.0, 0.0))}]}]})
    code = main(["edit", str(asf), "--motion", str(amc), "--edits", str(edits),
                 "--out", str(tmp_path / "o.amc"), "--json"])
    captured = capsys.readouterr()
    assert code == 0
    assert "key 0: window cut at the clip's last frame 517" in captured.err


def test_an_unreached_key_exits_1(tmp_path: Path, capsys) -> None:
    """A target out of reach: exit 1, reached false, the clip still saved."""
    asf, amc = _walk_files()
    edits = _edits(tmp_path, {"keys": [{"frame": 100, "before": 3, "after": 3, "goals": [
        {"bone": "rhand", "position": [400.0, 400.0, 400.0]}]}]})
    out = tmp_path / "o.amc"
    code = main(["edit", str(asf), "--motion", str(amc), "--edits", str(edits),
                 "--out", str(out), "--json"])
    result = json.loads(capsys.readouterr().out)
    assert code == 1 and result["keys"][0]["goals"][0]["reached"] is False
    assert out.is_file()


@pytest.mark.parametrize(("data", "extra", "message"), [
    ({"keys": [{"frame": 9999, "goals": [{"bone": "rhand", "position": [0, 0, 0]}]}]}, [],
     "key 0.frame: frame 9999 does not exist"),
    ({"plants": [{"bone": "lfoot", "frames": [50, 120]}, {"bone": "lfoot",
                                                           "frames": [100, 140]}]}, [],
     "plant 1: contradicts plant 0"),
    ({"plants": [{"bone": "lfoot", "frames": [50]}]}, [], "plant 0.frames"),
    ({"keys": [{"frame": 10, "goals": [{"bone": "hand", "position": [0, 0, 0]}]}]}, [],
     "key 0.goals[0].bone: no bone named 'hand'"),
    ({}, ["--detect-plants", "lfoot,"], "--detect-plants"),
    ({"keys": [{"frame": 10, "root": "fixed", "goals": [{"bone": "root",
                                                          "position": [0, 0, 0]}]}]}, [],
     "key 0.goals[0]: nothing can move bone 'root'"),
])
def test_bad_input_exits_2_naming_the_item(tmp_path: Path, capsys, data: dict,
                                           extra: list[str], message: str) -> None:
    """Malformed or contradictory edits: exit 2, the message names key/plant and field."""
    asf, amc = _walk_files()
    out = tmp_path / "o.amc"
    code = main(["edit", str(asf), "--motion", str(amc), "--edits", str(_edits(tmp_path, data)),
                 *extra, "--out", str(out), "--json"])
    err = capsys.readouterr().err
    assert code == 2 and message in err
    assert not out.exists()


def test_usage_errors_exit_2(tmp_path: Path, capsys) -> None:
    """No edits at all, the input as output, the wrong extension: exit 2 before solving."""
    asf, amc = _walk_files()
    common = ["edit", str(asf), "--motion", str(amc)]
    assert main([*common, "--out", str(tmp_path / "o.amc"), "--json"]) == 2
    assert "--edits" in capsys.readouterr().err
    assert main([*common, "--detect-plants", "lfoot", "--out", str(amc), "--json"]) == 2
    assert "refusing to overwrite" in capsys.readouterr().err
    assert main([*common, "--detect-plants", "lfoot", "--out", str(tmp_path / "o.txt"),
                 "--json"]) == 2
    assert "saved as .amc or .bvh" in capsys.readouterr().err
    bvh = ["edit", str(mocap_file("131_01.bvh")), "--detect-plants", "LeftToe"]
    assert main([*bvh, "--out", str(tmp_path / "o.amc"), "--json"]) == 2
    assert "saved as .bvh" in capsys.readouterr().err


def test_sequential_runs_from_the_command_line(tmp_path: Path) -> None:
    """The installed entry point with --sequential: same plants held, exit 0."""
    asf, amc = _walk_files()
    out = tmp_path / "o.amc"
    done = subprocess.run(
        [sys.executable, "-m", "ikviewer", "edit", str(asf), "--motion", str(amc),
         "--detect-plants", "lfoot", "--out", str(out), "--sequential", "--json"],
        capture_output=True, text=True, cwd=REPO_ROOT, timeout=300)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert all(p["max_drift"] <= 1e-3 for p in result["plants"])


def test_bvh_positions_convention_is_read_and_kept(tmp_path: Path, capsys) -> None:
    """A Blender-style BVH (positions replace OFFSET) edits and saves in its convention."""
    source = REPO_ROOT / "tests" / "data" / "blender_style.bvh"
    clip = Clip.open(source, bvh_positions="replace")
    fk = forward_kinematics_batch(clip.skeleton, clip.original)
    head = clip.skeleton.index("Head")
    target = fk.end_world[1, head] + np.array([0.3, -0.2, 0.1])
    edits = _edits(tmp_path, {"keys": [{"frame": 2, "before": 1, "after": 0, "goals": [
        {"bone": "Head", "position": [float(v) for v in target]}]}]})
    out = tmp_path / "out.bvh"
    code = main(["edit", str(source), "--edits", str(edits), "--bvh-positions", "replace",
                 "--out", str(out), "--json"])
    result = json.loads(capsys.readouterr().out)
    assert code == 0 and result["changed_frames"] == 1
    saved = Clip.open(out)  # auto decides from the file: the convention it was written in
    assert saved.skeleton.metadata["bvh_positions"] == clip.skeleton.metadata["bvh_positions"]
    after = forward_kinematics_batch(saved.skeleton, saved.original)
    assert np.allclose(after.end_world[0], fk.end_world[0], atol=1e-9)
    assert np.linalg.norm(after.end_world[1, head] - target) <= 1e-3


def test_an_asf_clip_edited_to_bvh_is_exported_and_loads_in_bvhio(tmp_path: Path,
                                                                  capsys) -> None:
    """`edit X.asf --motion Y.amc --out Z.bvh` exports as convert does; bvhio reads it."""
    asf, amc = _walk_files()
    out = tmp_path / "walk.bvh"
    code = main(["edit", str(asf), "--motion", str(amc), "--detect-plants", "lfoot",
                 "--out", str(out), "--json"])
    assert code == 0 and json.loads(capsys.readouterr().out)["out"] == str(out)
    bvhio = pytest.importorskip("bvhio")
    container = bvhio.readAsBvh(str(out))
    assert container.FrameCount == 517 and container.Root.Name == "root"


def test_detect_plants_on_a_z_up_file_says_what_it_assumed(tmp_path: Path, capsys) -> None:
    """A Z-up BVH (the real walk turned): Z is found and said; --up y is obeyed and said."""
    from clip_variants import turned

    z_file = tmp_path / "walk_z.bvh"
    turned(Clip.open(mocap_file("131_01.bvh"))).save(z_file)
    out = tmp_path / "out.bvh"
    args = ["edit", str(z_file), "--detect-plants", "LeftAnkle,RightAnkle", "--out", str(out),
            "--json"]
    code = main(args)
    captured = capsys.readouterr()
    assert code == 0, captured.err
    result = json.loads(captured.out)
    assert list(result) == TOP_KEYS
    assert len(result["plants"]) >= 10
    assert all(p["max_drift"] <= 1e-3 for p in result["plants"])
    assert "plants judged with up z (motion), height 24.6" in captured.err
    code = main(args[:-1] + ["--up", "y", "--json"])
    captured = capsys.readouterr()
    assert "up y (override)" in captured.err
    assert len(json.loads(captured.out)["plants"]) < len(result["plants"])
    with pytest.raises(SystemExit) as exit_info:
        main(args[:-1] + ["--up", "x", "--json"])
    assert exit_info.value.code == 2
    assert "--up: invalid choice: 'x'" in capsys.readouterr().err


def test_default_epsilon_follows_a_small_figure() -> None:
    """1e-3 units, or 1e-3 of the figure's height when that is smaller."""
    from ikviewer.commands.edit import default_epsilon
    from ikviewer.kinematics.figure import measure_points

    tall = measure_points(np.array([[[0, 0, 0], [0, 1700.0, 0]]]))
    short = measure_points(np.array([[[0, 0, 0], [0, 0.25, 0]]]))
    assert default_epsilon(tall) == 1e-3
    assert default_epsilon(short) == pytest.approx(2.5e-4)
