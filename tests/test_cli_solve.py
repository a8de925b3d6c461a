"""Tests of `ikviewer solve`: JSON output, exit status, limits, AMC/BVH saving, bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO_ROOT, mocap_file
from ik_testing import suite_engine

from ikviewer.cli import build_parser, main
from ikviewer.formats.amc import read_amc
from ikviewer.formats.asf import read_asf
from ikviewer.formats.bvh import read_bvh
from ikviewer.ik import GoalParams
from ikviewer.kinematics.fk import forward_kinematics
from ikviewer.model import Pose, Skeleton

DEFAULT_ASF = REPO_ROOT / "assets" / "default.asf"
DEFAULT_AMC = REPO_ROOT / "assets" / "default.amc"
EPSILON = GoalParams().epsilon
RESULT_KEYS = {"reached", "distance", "iterations", "seconds", "engine", "target",
               "end_position", "chain", "pose"}

SMALL_BVH = """HIERARCHY
ROOT Hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT Arm
\t{
\t\tOFFSET 0 10 0
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tJOINT Fore
\t\t{
\t\t\tOFFSET 10 0 0
\t\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\t\tEnd Site
\t\t\t{
\t\t\t\tOFFSET 8 0 0
\t\t\t}
\t\t}
\t}
}
MOTION
Frames: 2
Frame Time: 0.0333333
4 5 6 40 50 60 15 15 15 20 20 20
1 2 3 10 20 30 5 5 5 10 10 10
"""


def as_args(point: np.ndarray) -> list[str]:
    """Command-line words for a point, exact to the last bit."""
    return [repr(float(v)) for v in point]


def run_cli(*args: str | Path) -> subprocess.CompletedProcess[str]:
    """Run ``python -m ikviewer`` in the repository root."""
    return subprocess.run(
        [sys.executable, "-m", "ikviewer", *map(str, args)],
        cwd=REPO_ROOT, capture_output=True, text=True, timeout=120,
    )


def run_main(capsys: pytest.CaptureFixture[str], *args: str | Path) -> tuple[int, str, str]:
    """Call ``main([...])`` in-process; returns (status, stdout, stderr)."""
    status = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return status, out, err


def path_dofs(skeleton: Skeleton, start: str, end: str) -> np.ndarray:
    """Flat DOF indices of the bones from `start` down to `end`, computed from the tree."""
    up = skeleton.ancestors(skeleton.index(end))
    bones = up[: up.index(skeleton.index(start)) + 1]
    return np.concatenate([np.arange(skeleton.dof_start[b], skeleton.dof_start[b + 1])
                           for b in bones]).astype(int)


def random_target(skeleton: Skeleton, start: str, end: str, seed: int,
                  base: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(target, pose values): FK of a random pose of the chain's DOFs within their limits."""
    rng = np.random.default_rng(seed)
    values = np.zeros(skeleton.n_dofs) if base is None else base.copy()
    dofs = path_dofs(skeleton, start, end)
    limits = np.clip(skeleton.limits()[dofs], -np.pi, np.pi)
    values[dofs] = rng.uniform(limits[:, 0], limits[:, 1])
    return forward_kinematics(skeleton, values).end_world[skeleton.index(end)], values


def fk_of_json_pose(skeleton: Skeleton, pose: dict[str, list[float]], end: str) -> np.ndarray:
    """Independent FK of a JSON pose (degrees / file units) to the end bone's tip."""
    values = Pose.from_file_units(skeleton, pose).values
    return forward_kinematics(skeleton, values).end_world[skeleton.index(end)]


@pytest.fixture(scope="module")
def default_skeleton() -> Skeleton:
    """The built-in skeleton, read once."""
    return read_asf(DEFAULT_ASF)


def test_reachable_target_is_reached_and_pose_reproduces_it(default_skeleton: Skeleton) -> None:
    """A target made by FK of a pose within limits is reached (exit 0) and the pose is honest."""
    target, _ = random_target(default_skeleton, "rclavicle", "rhand", seed=3)
    proc = run_cli("solve", DEFAULT_ASF, "--start", "rclavicle", "--end", "rhand",
                   "--target", *as_args(target), "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert result["reached"] is True
    assert result["distance"] <= EPSILON
    assert np.allclose(result["target"], target, atol=1e-12)
    end = fk_of_json_pose(default_skeleton, result["pose"], "rhand")
    assert np.allclose(result["end_position"], end, atol=1e-9)
    assert np.linalg.norm(end - target) <= EPSILON * (1 + 1e-9)
    assert abs(np.linalg.norm(end - target) - result["distance"]) < 1e-9


def test_json_has_exactly_the_documented_keys_and_types(
    capsys: pytest.CaptureFixture[str], default_skeleton: Skeleton
) -> None:
    """The object has the issue's keys and types; pose lists every bone with DOFs."""
    target, _ = random_target(default_skeleton, "thorax", "rhand", seed=5)
    status, out, _ = run_main(capsys, "solve", DEFAULT_ASF, "--start", "thorax", "--end",
                              "rhand", "--target", *as_args(target), "--json")
    result = json.loads(out)
    assert status == 0
    assert set(result) == RESULT_KEYS
    assert isinstance(result["reached"], bool)
    assert isinstance(result["distance"], float)
    assert isinstance(result["iterations"], int) and result["iterations"] >= 1
    assert isinstance(result["seconds"], float) and result["seconds"] >= 0
    assert result["engine"] == suite_engine()  # (auto: numpy, or compiled in that mode)
    for key in ("target", "end_position"):
        assert len(result[key]) == 3 and all(isinstance(v, float) for v in result[key])
    assert result["chain"] == ["thorax", "rclavicle", "rhumerus", "rradius", "rwrist", "rhand"]
    with_dofs = [b for b in default_skeleton.bones if b.dofs]
    assert list(result["pose"]) == [b.name for b in with_dofs]
    for bone in with_dofs:
        assert len(result["pose"][bone.name]) == len(bone.dofs)
    assert list(result["pose"])[0] == "root" and len(result["pose"]["root"]) == 6


def test_pose_is_in_degrees_and_leaves_other_bones_alone(
    capsys: pytest.CaptureFixture[str], default_skeleton: Skeleton
) -> None:
    """Angles come out in degrees, within the limits, and bones off the chain stay at rest."""
    target, _ = random_target(default_skeleton, "rclavicle", "rhand", seed=11)
    status, out, _ = run_main(capsys, "solve", DEFAULT_ASF, "--start", "rclavicle", "--end",
                              "rhand", "--target", *as_args(target), "--json")
    pose = json.loads(out)["pose"]
    assert status == 0
    moved = {"rclavicle", "rhumerus", "rradius", "rwrist", "rhand"}
    for name, values in pose.items():
        bone = default_skeleton.bone(name)
        if name not in moved:
            assert values == [0.0] * len(bone.dofs)
            continue
        limits_deg = np.degrees(bone.limits)
        assert np.all(np.asarray(values) >= limits_deg[:, 0] - 1e-9)
        assert np.all(np.asarray(values) <= limits_deg[:, 1] + 1e-9)
    assert max(abs(v) for n in moved for v in pose[n]) > 2 * np.pi  # degrees, not radians


def test_pose_is_in_degrees_for_a_radian_asf_and_its_amc_in_radians(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], default_skeleton: Skeleton
) -> None:
    """An `angle rad` ASF: JSON pose still in degrees; --save-amc writes :RADIANS that reads back.

    The rad copy of the default skeleton has the same C and limits (converted), so the same
    target gives the same solution: its JSON angles equal the degree file's.
    """
    text = DEFAULT_ASF.read_text()
    assert "angle deg" in text
    rad_asf = tmp_path / "rad.asf"
    rad_asf.write_text(rad_copy_of(text))
    rad_skeleton = read_asf(rad_asf)
    assert rad_skeleton.units.angle == "rad"
    target, _ = random_target(default_skeleton, "rclavicle", "rhand", seed=11)
    words = ("--start", "rclavicle", "--end", "rhand", "--target", *as_args(target), "--json")
    _, out_deg, _ = run_main(capsys, "solve", DEFAULT_ASF, *words)
    status, out_rad, _ = run_main(capsys, "solve", rad_asf, *words,
                                  "--save-amc", tmp_path / "out.amc")
    assert status == 0
    deg_pose, rad_pose = json.loads(out_deg)["pose"], json.loads(out_rad)["pose"]
    for name in ("rclavicle", "rhumerus", "rradius", "rwrist", "rhand"):
        np.testing.assert_allclose(rad_pose[name], deg_pose[name], atol=1e-6, err_msg=name)
    assert "\n:RADIANS\n" in (tmp_path / "out.amc").read_text()
    saved = read_amc(tmp_path / "out.amc", rad_skeleton).pose(1).values
    end = forward_kinematics(rad_skeleton, saved).end_world[rad_skeleton.index("rhand")]
    np.testing.assert_allclose(end, json.loads(out_rad)["end_position"], atol=1e-9)


def rad_copy_of(asf_text: str) -> str:
    """The ASF with `angle rad` and every axis/orientation/limit angle written in radians."""
    out = []
    for line in asf_text.replace("angle deg", "angle rad").split("\n"):
        words = line.split()
        if words[:1] in (["axis"], ["orientation"]) and len(words) >= 4:
            angles = [repr(float(np.radians(float(w)))) for w in words[1:4]]
            line = " ".join([words[0], *angles, *words[4:]])
        elif words[:1] == ["limits"] or line.lstrip().startswith("("):
            numbers = line[line.index("("):].replace("(", " ").replace(")", " ").split()
            pairs = [repr(float(np.radians(float(w)))) for w in numbers]
            head = line[: line.index("(")]
            bounds = zip(pairs[::2], pairs[1::2], strict=True)
            line = head + " ".join(f"({low} {high})" for low, high in bounds)
        out.append(line)
    return "\n".join(out)


def test_targets_list_with_one_unreachable_exits_1(
    tmp_path: Path, default_skeleton: Skeleton
) -> None:
    """--targets gives a list in input order; one target out of reach makes the exit status 1."""
    reachable, _ = random_target(default_skeleton, "rclavicle", "rhand", seed=7)
    far = [500.0, 0.0, 0.0]
    path = tmp_path / "targets.json"
    path.write_text(json.dumps([reachable.tolist(), far]))
    proc = run_cli("solve", DEFAULT_ASF, "--start", "rclavicle", "--end", "rhand",
                   "--targets", path, "--json")
    assert proc.returncode == 1, proc.stderr
    results = json.loads(proc.stdout)
    assert isinstance(results, list) and len(results) == 2
    assert [r["reached"] for r in results] == [True, False]
    assert results[1]["target"] == far
    assert results[1]["distance"] > 400
    # The unreachable solve stretched toward the target: closer than from the rest pose.
    rest_end = forward_kinematics(default_skeleton, np.zeros(default_skeleton.n_dofs)).end_world
    assert results[1]["distance"] < np.linalg.norm(rest_end[default_skeleton.index("rhand")] - far)


def test_targets_are_solved_independently_from_the_same_start(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], default_skeleton: Skeleton
) -> None:
    """The same target twice in a list gives the same pose twice (no warm start between)."""
    target, _ = random_target(default_skeleton, "rclavicle", "rhand", seed=2)
    other, _ = random_target(default_skeleton, "rclavicle", "rhand", seed=9)
    path = tmp_path / "targets.json"
    path.write_text(json.dumps([target.tolist(), other.tolist(), target.tolist()]))
    status, out, _ = run_main(capsys, "solve", DEFAULT_ASF, "--start", "rclavicle", "--end",
                              "rhand", "--targets", path, "--json")
    results = json.loads(out)
    assert status == 0
    assert results[0]["pose"] == results[2]["pose"]
    assert results[0]["iterations"] == results[2]["iterations"]


def test_save_amc_reads_back_and_reproduces_end_positions(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], default_skeleton: Skeleton
) -> None:
    """--save-amc writes one frame per target numbered from 1; FK of each gives end_position."""
    targets = [random_target(default_skeleton, "thorax", "rhand", seed=s)[0].tolist()
               for s in (1, 2, 3)]
    path = tmp_path / "targets.json"
    path.write_text(json.dumps(targets))
    out_amc = tmp_path / "solved.amc"
    status, out, _ = run_main(capsys, "solve", DEFAULT_ASF, "--start", "thorax", "--end",
                              "rhand", "--targets", path, "--save-amc", out_amc, "--json")
    results = json.loads(out)
    assert status == 0
    motion = read_amc(out_amc, default_skeleton)
    assert list(motion.frame_numbers) == [1, 2, 3]
    ends = forward_kinematics(default_skeleton, motion.frames[0]).end_world
    assert ends.shape[0] == default_skeleton.n_bones
    for frame, result in zip(motion.frames, results, strict=True):
        end = forward_kinematics(default_skeleton, frame).end_world[default_skeleton.index("rhand")]
        assert np.allclose(end, result["end_position"], atol=1e-6)


def test_save_amc_overwrites_an_existing_non_input_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], default_skeleton: Skeleton
) -> None:
    """An existing output that is not an input is replaced (documented behaviour)."""
    target, _ = random_target(default_skeleton, "rclavicle", "rhand", seed=4)
    out_amc = tmp_path / "old.amc"
    out_amc.write_text("stale\n")
    status, _, _ = run_main(capsys, "solve", DEFAULT_ASF, "--start", "rclavicle", "--end",
                            "rhand", "--target", *as_args(target), "--save-amc", out_amc,
                            "--json")
    assert status == 0
    assert read_amc(out_amc, default_skeleton).n_frames == 1


def test_input_files_are_never_overwritten(tmp_path: Path) -> None:
    """--save-amc pointing at the --motion or the ASF file fails with 2 and changes nothing."""
    asf = tmp_path / "skel.asf"
    amc = tmp_path / "motion.amc"
    asf.write_bytes(DEFAULT_ASF.read_bytes())
    amc.write_bytes(DEFAULT_AMC.read_bytes())
    before = (asf.read_bytes(), amc.read_bytes())
    for victim in (amc, asf, tmp_path / "." / "motion.amc"):
        proc = run_cli("solve", asf, "--motion", amc, "--start", "rclavicle", "--end", "rhand",
                       "--target", "1", "2", "3", "--save-amc", victim, "--json")
        assert proc.returncode == 2
        assert "overwrite" in proc.stderr and "Traceback" not in proc.stderr
        assert proc.stdout == ""
    assert (asf.read_bytes(), amc.read_bytes()) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["motion.amc", "skel.asf"]


def test_targets_file_is_never_overwritten(tmp_path: Path) -> None:
    """--save-amc naming the --targets file (or a symlink to it) fails with 2, file intact."""
    targets = tmp_path / "targets.json"
    targets.write_text("[[1, 2, 3]]\n")
    (tmp_path / "link.json").symlink_to(targets)
    for victim in (targets, tmp_path / "link.json"):
        proc = run_cli("solve", DEFAULT_ASF, "--start", "rclavicle", "--end", "rhand",
                       "--targets", targets, "--save-amc", victim, "--json")
        assert (proc.returncode, proc.stdout) == (2, "")
        assert "overwrite" in proc.stderr and "Traceback" not in proc.stderr
    assert targets.read_text() == "[[1, 2, 3]]\n"


@pytest.mark.parametrize(
    ("start", "end", "word"),
    [("nosuchbone", "rhand", "nosuchbone"), ("rclavicle", "rhandd", "rhandd"),
     ("rhand", "rhand", "")],
)
def test_bad_chain_names_exit_2(
    capsys: pytest.CaptureFixture[str], start: str, end: str, word: str
) -> None:
    """Unknown bones and start == end are reported in one line with exit status 2."""
    status, out, err = run_main(capsys, "solve", DEFAULT_ASF, "--start", start, "--end", end,
                                "--target", "0", "0", "0", "--json")
    assert status == 2
    assert out == ""
    assert err.startswith("ikviewer: error: ") and word in err
    assert len(err.strip().splitlines()) == 1


def test_chain_without_dofs_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    """lhipjoint -> rhipjoint (through the root, which is not in the chain) has no DOF."""
    status, out, err = run_main(capsys, "solve", DEFAULT_ASF, "--start", "lhipjoint", "--end",
                                "rhipjoint", "--target", "0", "0", "0", "--json")
    assert status == 2 and out == "" and err.startswith("ikviewer: error:")


def test_malformed_asf_reports_path_and_line(tmp_path: Path) -> None:
    """A broken ASF gives 'path:line: message' on stderr, exit 2, no traceback."""
    lines = DEFAULT_ASF.read_text().splitlines()
    bad_line = next(i for i, line in enumerate(lines) if line.strip().startswith("length ")
                    and i > 20)
    lines[bad_line] = "    length twelve"
    bad = tmp_path / "bad.asf"
    bad.write_text("\n".join(lines) + "\n")
    proc = run_cli("solve", bad, "--start", "rclavicle", "--end", "rhand",
                   "--target", "0", "0", "0", "--json")
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"{bad}:{bad_line + 1}: ")
    assert "Traceback" not in proc.stderr and proc.stdout == ""


@pytest.mark.parametrize(
    ("text", "word"),
    [("[[1, 2, 3], [4, 5]]", "target 1"), ("{\"a\": 1}", "list"), ("[[1, 2, NaN]]", "NaN"),
     ("[[1, 2, 3]", "JSON"), ("[]", "empty"), ("[[1, true, 3]]", "True"),
     ("[[1, 2, 1e999]]", "finite"), ("[\"1 2 3\"]", "target 0"),
     ("[[1, 2, 1" + "0" * 400 + "]]", "finite"), ("[[1, 2, 3]] x", "JSON")],
)
def test_bad_targets_file_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, word: str
) -> None:
    """Bad JSON, wrong shapes, NaN/inf and empty lists are clear errors with exit status 2."""
    path = tmp_path / "t.json"
    path.write_text(text)
    status, out, err = run_main(capsys, "solve", DEFAULT_ASF, "--start", "rclavicle", "--end",
                                "rhand", "--targets", path, "--json")
    assert status == 2 and out == ""
    assert err.startswith("ikviewer: error: ") and word in err


def test_missing_targets_file_and_nan_target_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A missing --targets file and a NaN --target are errors, not crashes."""
    status, _, err = run_main(capsys, "solve", DEFAULT_ASF, "--start", "rclavicle", "--end",
                              "rhand", "--targets", tmp_path / "none.json", "--json")
    assert status == 2 and "none.json" in err
    status, _, err = run_main(capsys, "solve", DEFAULT_ASF, "--start", "rclavicle", "--end",
                              "rhand", "--target", "nan", "0", "0", "--json")
    assert status == 2 and "finite" in err


def test_no_limits_reaches_a_target_beyond_the_elbow_limit(
    capsys: pytest.CaptureFixture[str], default_skeleton: Skeleton
) -> None:
    """A target needing the elbow bent backwards is missed with limits and reached without."""
    values = np.zeros(default_skeleton.n_dofs)
    elbow = default_skeleton.dof_slice(default_skeleton.index("rradius"))
    values[elbow] = np.radians(-80.0)  # limit is (-5 150)
    target = forward_kinematics(default_skeleton, values).end_world[default_skeleton.index("rhand")]
    common = ["solve", DEFAULT_ASF, "--start", "rradius", "--end", "rhand",
              "--target", *as_args(target), "--json"]
    status, out, _ = run_main(capsys, *common)
    limited = json.loads(out)
    assert status == 1 and limited["reached"] is False
    assert limited["pose"]["rradius"][0] >= -5.0 - 1e-9
    status, out, _ = run_main(capsys, *common, "--no-limits")
    free = json.loads(out)
    assert status == 0 and free["reached"] is True
    assert free["pose"]["rradius"][0] < -5.0


def test_explicit_solver_options_are_used(
    capsys: pytest.CaptureFixture[str], default_skeleton: Skeleton
) -> None:
    """--max-iterations caps the work; --epsilon loosens convergence; every solver runs."""
    target, _ = random_target(default_skeleton, "rclavicle", "rhand", seed=8)
    base = ["solve", DEFAULT_ASF, "--start", "rclavicle", "--end", "rhand",
            "--target", *as_args(target), "--json"]
    status, out, _ = run_main(capsys, *base, "--max-iterations", "1", "--step", "0.01")
    capped = json.loads(out)
    assert status == 1 and capped["iterations"] == 1 and capped["reached"] is False
    status, out, _ = run_main(capsys, *base, "--epsilon", "1000")
    loose = json.loads(out)
    assert status == 0 and loose["iterations"] == 0
    for name in ("pinv", "dls", "sdls", "transpose", "ccd"):
        status, out, _ = run_main(capsys, *base, "--solver", name, "--max-iterations", "3")
        result = json.loads(out)
        assert status in (0, 1) and result["iterations"] <= 3
        assert result["distance"] == pytest.approx(
            np.linalg.norm(np.subtract(result["end_position"], target)), abs=1e-9)


def test_starts_from_the_given_amc_frame(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], default_skeleton: Skeleton
) -> None:
    """--motion/--frame start from that frame: bones off the chain keep the frame's values."""
    base = np.zeros(default_skeleton.n_dofs)
    base[:3] = [1.0, 17.0, -2.0]
    base[default_skeleton.dof_slice(default_skeleton.index("lfemur"))] = np.radians([-30, 5, 10])
    base[default_skeleton.dof_slice(default_skeleton.index("thorax"))] = np.radians([10, 5, 3])
    amc = tmp_path / "m.amc"
    per_bone = Pose(default_skeleton, base).to_file_units()
    amc.write_text(":FULLY-SPECIFIED\n:DEGREES\n1\n" + "".join(
        f"{name} {' '.join(repr(v) for v in vals)}\n" for name, vals in per_bone.items()))
    target, _ = random_target(default_skeleton, "rclavicle", "rhand", seed=6, base=base)
    status, out, _ = run_main(capsys, "solve", DEFAULT_ASF, "--motion", amc, "--frame", "1",
                              "--start", "rclavicle", "--end", "rhand",
                              "--target", *as_args(target), "--json")
    result = json.loads(out)
    assert status == 0
    for name in ("root", "lfemur", "thorax"):
        assert np.allclose(result["pose"][name], per_bone[name], atol=1e-9)
    end = fk_of_json_pose(default_skeleton, result["pose"], "rhand")
    assert np.linalg.norm(end - target) <= EPSILON * (1 + 1e-9)
    status, _, err = run_main(capsys, "solve", DEFAULT_ASF, "--motion", amc, "--frame", "7",
                              "--start", "rclavicle", "--end", "rhand",
                              "--target", "0", "0", "0", "--json")
    assert status == 2 and "frame 7" in err


def test_bvh_input_with_save_bvh(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A BVH input solves from row 1, keys the pose by joint, and --save-bvh reads back."""
    bvh = tmp_path / "small.bvh"
    bvh.write_text(SMALL_BVH)
    bvh_file = read_bvh(bvh)
    skeleton = bvh_file.skeleton
    target, _ = random_target(skeleton, "Arm", "Fore", seed=1, base=bvh_file.motion.frames[0])
    out_bvh = tmp_path / "solved.bvh"
    status, out, err = run_main(capsys, "solve", bvh, "--start", "Arm", "--end", "Fore",
                                "--target", *as_args(target), "--save-bvh", out_bvh, "--json")
    assert status == 0, err
    result = json.loads(out)
    assert result["chain"] == ["Arm", "Fore"]
    assert list(result["pose"]) == ["Hips", "Arm", "Fore"]
    assert all(len(v) == n for v, n in zip(result["pose"].values(), (6, 3, 3), strict=True))
    back = read_bvh(out_bvh)
    assert back.motion.n_frames == 1
    assert back.skeleton.names == skeleton.names
    end = forward_kinematics(back.skeleton, back.motion.frames[0]).end_world[
        back.skeleton.index("Fore")]
    assert np.allclose(end, result["end_position"], atol=1e-9)
    assert np.linalg.norm(end - target) <= EPSILON * (1 + 1e-6)
    assert bvh.read_text() == SMALL_BVH
    assert np.allclose(result["pose"]["Hips"], [4, 5, 6, 40, 50, 60])  # no --frame: row 1


def test_bvh_frame_starts_from_that_row(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """With --frame N a BVH solve starts from data row N; the root keeps that row's values."""
    bvh = tmp_path / "small.bvh"
    bvh.write_text(SMALL_BVH)
    bvh_file = read_bvh(bvh)
    base = bvh_file.motion.frames[1]
    target, _ = random_target(bvh_file.skeleton, "Arm", "Fore", seed=4, base=base)
    status, out, err = run_main(capsys, "solve", bvh, "--frame", "2", "--start", "Arm", "--end",
                                "Fore", "--target", *as_args(target), "--json")
    assert status == 0, err
    result = json.loads(out)
    assert np.allclose(result["pose"]["Hips"], [1, 2, 3, 10, 20, 30], atol=1e-9)
    end = fk_of_json_pose(bvh_file.skeleton, result["pose"], "Fore")
    assert np.linalg.norm(end - target) <= EPSILON * (1 + 1e-9)
    status, _, err = run_main(capsys, "solve", bvh, "--frame", "3", "--start", "Arm", "--end",
                              "Fore", "--target", "0", "0", "0", "--json")
    assert status == 2 and "frame 3" in err


def test_wrong_save_format_for_the_input_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--save-amc with a BVH input and --save-bvh with an ASF input are refused before solving."""
    bvh = tmp_path / "small.bvh"
    bvh.write_text(SMALL_BVH)
    status, out, err = run_main(capsys, "solve", bvh, "--start", "Arm", "--end", "Fore",
                                "--target", "1", "2", "3", "--save-amc", tmp_path / "x.amc",
                                "--json")
    assert status == 2 and out == "" and "--save-amc" in err and "--save-bvh" in err
    status, out, err = run_main(capsys, "solve", DEFAULT_ASF, "--start", "rclavicle", "--end",
                                "rhand", "--target", "1", "2", "3", "--save-bvh",
                                tmp_path / "x.bvh", "--json")
    assert status == 2 and out == "" and "--save-bvh" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["small.bvh"]


def test_real_cmu_bvh_from_a_frame(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """On 131_01.bvh, starting from row 100, the right arm reaches an FK-made target."""
    path = mocap_file("131_01.bvh")
    bvh = read_bvh(path)
    skeleton = bvh.skeleton
    base = bvh.motion.frames[99]
    target, _ = random_target(skeleton, "RightShoulder", "rhand", seed=12, base=base)
    out_bvh = tmp_path / "solved.bvh"
    status, out, err = run_main(capsys, "solve", path, "--frame", "100", "--start",
                                "RightShoulder", "--end", "rhand",
                                "--target", *as_args(target), "--save-bvh", out_bvh, "--json")
    assert status == 0, err
    result = json.loads(out)
    assert result["chain"] == ["RightShoulder", "RightElbow", "RightWrist", "rhand"]
    hips = Pose(skeleton, base).to_file_units()["Hips"]
    assert np.allclose(result["pose"]["Hips"], hips, atol=1e-9)
    back = read_bvh(out_bvh)
    end = forward_kinematics(back.skeleton, back.motion.frames[0]).end_world[
        back.skeleton.index("rhand")]
    assert np.allclose(end, result["end_position"], atol=1e-9)


def test_real_cmu_asf_with_amc_frame(capsys: pytest.CaptureFixture[str]) -> None:
    """On CMU 02.asf + 02_01.amc frame 50 the right arm reaches a target made from that frame."""
    asf, amc = mocap_file("02.asf"), mocap_file("02_01.amc")
    skeleton = read_asf(asf)
    base = read_amc(amc, skeleton).pose(50).values
    target, _ = random_target(skeleton, "rclavicle", "rhand", seed=13, base=base)
    status, out, err = run_main(capsys, "solve", asf, "--motion", amc, "--frame", "50",
                                "--start", "rclavicle", "--end", "rhand",
                                "--target", *as_args(target), "--json")
    assert status == 0, err
    result = json.loads(out)
    end = fk_of_json_pose(skeleton, result["pose"], "rhand")
    assert np.linalg.norm(end - target) <= EPSILON * (1 + 1e-9)
    assert np.allclose(Pose.from_file_units(skeleton, {"lfemur": result["pose"]["lfemur"]})
                       .bone_values("lfemur"), Pose(skeleton, base).bone_values("lfemur"))


def test_save_into_a_folder_or_missing_folder_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--save-amc naming a folder, or a file in a missing folder, is a clear error (exit 2)."""
    for out in (tmp_path, tmp_path / "missing" / "x.amc"):
        status, stdout, err = run_main(capsys, "solve", DEFAULT_ASF, "--start", "rclavicle",
                                       "--end", "rhand", "--target", "1", "2", "3",
                                       "--save-amc", out, "--json")
        assert status == 2 and stdout == "" and err.startswith("ikviewer: error: ")
    assert list(tmp_path.iterdir()) == []


def test_negative_numbers_with_exponents_are_target_values() -> None:
    """`--target -1e-3 -2E+1 -.5` parses as three numbers, not as unknown options."""
    args = build_parser().parse_args(["solve", "x.asf", "--start", "a", "--end", "b",
                                      "--target", "-1e-3", "-2E+1", "-.5", "--json"])
    assert args.target == [-1e-3, -20.0, -0.5]
    view = build_parser().parse_args(["view", "--target", "1", "-1e2", "0"])
    assert view.target == [1.0, -100.0, 0.0]


def test_huge_numbers_exit_2_without_traceback(tmp_path: Path) -> None:
    """An offset or a target beyond 1e12 file units: exit 2 with one plain stderr line."""
    huge = tmp_path / "huge.bvh"
    huge.write_text(SMALL_BVH.replace("OFFSET 10 0 0", "OFFSET 1e200 0 0"))
    small = tmp_path / "small.bvh"
    small.write_text(SMALL_BVH)
    for path, target in ((huge, ["0", "0", "0"]), (small, ["1", "-1e13", "0"])):
        proc = run_cli("solve", path, "--start", "Arm", "--end", "Fore", "--target", *target,
                       "--save-bvh", tmp_path / "out.bvh", "--json")
        assert (proc.returncode, proc.stdout) == (2, "")
        assert proc.stderr.startswith("ikviewer: error: ") and proc.stderr.count("\n") == 1
    assert not (tmp_path / "out.bvh").exists()


def _built_in_target(skeleton: Skeleton, seed: int) -> np.ndarray:
    """A reachable rclavicle -> rhand target from the built-in skeleton's rest AMC frame."""
    from ikviewer.formats.amc import read_amc
    from ikviewer.resources import default_motion_path

    base = read_amc(default_motion_path(), skeleton).frames[0]
    return random_target(skeleton, "rclavicle", "rhand", seed=seed, base=base)[0]


def test_solve_without_json_prints_a_short_summary(default_skeleton: Skeleton) -> None:
    """No --json: the same exit status, a reached line with distance and iterations."""
    target = _built_in_target(default_skeleton, seed=3)
    words = ("--start", "rclavicle", "--end", "rhand", "--target", *as_args(target))
    text = run_cli("solve", *words)
    data = run_cli("solve", *words, "--json")
    assert text.returncode == data.returncode == 0, text.stderr
    result = json.loads(data.stdout)
    lines = text.stdout.splitlines()
    assert lines[0].startswith("default.asf (ASF, 31 bones)")
    assert lines[1].startswith("reached: rclavicle -> rhand (5 bones), distance ")
    assert f"{result['iterations']} iterations" in lines[1]
    far = run_cli("solve", "--start", "rclavicle", "--end", "rhand", "--target", "500", "0", "0")
    assert far.returncode == 1 and "NOT reached" in far.stdout


def test_solve_without_file_uses_the_built_in_skeleton(default_skeleton: Skeleton) -> None:
    """No FILE: the built-in skeleton (and its rest AMC), the same result as naming it."""
    from ikviewer.resources import default_motion_path, default_skeleton_path

    target = _built_in_target(default_skeleton, seed=4)
    words = ("--start", "rclavicle", "--end", "rhand", "--target", *as_args(target), "--json")
    implicit = json.loads(run_cli("solve", *words).stdout)
    explicit = json.loads(run_cli("solve", default_skeleton_path(), "--motion",
                                  default_motion_path(), *words).stdout)
    assert implicit["pose"] == explicit["pose"]


def test_no_restart_gives_the_viewers_solve() -> None:
    """`solve --no-restart` (both forms) turns the restart from mid-range off, as the
    viewer's Stepper never restarts; without it the restart stays on."""
    from ikviewer.commands._options import goal_params_from_args

    parser = build_parser()
    chain = ["solve", "--start", "rclavicle", "--end", "rhand", "--target", "1", "2", "3"]
    goals = ["solve", "--goals", "g.json"]
    for form in (chain, goals):
        assert goal_params_from_args(parser.parse_args(form)).restart_on_stall is True
        assert goal_params_from_args(
            parser.parse_args([*form, "--no-restart"])).restart_on_stall is False


def test_every_option_reaches_the_one_settings_type() -> None:
    """The CLI's solver options land in the one settings type, each in its field; the rest
    keep GoalParams' defaults, and a value the solver refuses is a UsageError."""
    from ikviewer.commands._options import goal_params_from_args
    from ikviewer.errors import UsageError

    parser = build_parser()
    args = parser.parse_args(["solve", "--goals", "g.json", "--solver", "ccd", "--step", "0.5",
                              "--epsilon", "0.01", "--angle-epsilon", "2", "--max-iterations",
                              "77", "--no-limits"])
    params = goal_params_from_args(args)
    assert params == GoalParams(method="ccd", step=0.5, epsilon=0.01, angle_epsilon_deg=2.0,
                                max_iterations=77, use_limits=False)
    view = goal_params_from_args(parser.parse_args(["view", "--solver", "sdls", "--step",
                                                    "0.25"]))
    assert view == GoalParams(method="sdls", step=0.25)
    assert goal_params_from_args(parser.parse_args(["view"])) == GoalParams()
    args.step = 0.0  # (argparse refuses it; a caller's Namespace may not)
    with pytest.raises(UsageError):
        goal_params_from_args(args)
