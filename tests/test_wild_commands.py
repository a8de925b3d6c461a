"""Every real file through the commands a user runs, in process (benchmarks/sweep_wild.py runs
the same and more as subprocesses, with the glTF validator and render).

The corpus (../shared/wild) and ../shared/mocap when present, else the licence-allowed copies
in tests/data/wild. Each check is against an independent computation where one exists: the
solved pose's FK, the written file read back by another reader."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import MOCAP_DIR, WILD_DIR, WILD_IN_REPO, wild_files

from ikviewer.cli import main
from ikviewer.formats import load
from ikviewer.kinematics.fk import forward_kinematics

CORPUS = wild_files() or sorted(WILD_IN_REPO.glob("*.bvh"))
ASF_CLIPS = [(MOCAP_DIR / asf, MOCAP_DIR / amc) for asf, amc in (
    ("02.asf", "02_01.amc"), ("07-walk.asf", "07_05-walk.amc"))
    if (MOCAP_DIR / asf).exists() and (MOCAP_DIR / amc).exists()]
SOURCES = [(path, None) for path in CORPUS] + ASF_CLIPS


def _label(source: tuple[Path, Path | None]) -> str:
    path, motion = source
    for root in (WILD_DIR, WILD_IN_REPO, MOCAP_DIR):
        if path.is_relative_to(root):
            return str(path.relative_to(root)) + (f"+{motion.name}" if motion else "")
    return path.name


def run(*argv: str) -> tuple[int, str, str]:
    """`ikviewer ARGV` in this process: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(argv))
        except SystemExit as error:  # (argparse's usage errors)
            code = int(error.code or 0)
    return code, out.getvalue(), err.getvalue()


def _args(source: tuple[Path, Path | None]) -> list[str]:
    path, motion = source
    return [str(path)] + (["--motion", str(motion)] if motion else [])


@pytest.fixture(params=SOURCES, ids=[_label(s) for s in SOURCES])
def source(request: pytest.FixtureRequest) -> tuple[Path, Path | None]:
    return request.param


def _info(source: tuple[Path, Path | None]) -> dict:
    code, out, err = run("info", "--json", *_args(source))
    assert code == 0, err
    return json.loads(out)


def test_info_reads_every_file_with_finite_figures_and_no_warnings(source) -> None:  # noqa: ANN001
    report = _info(source)
    assert report["warnings"] == []
    assert np.isfinite(report["height_units"]) and report["height_units"] > 0
    assert report["frames"] >= 1 and report["frame_rate_hz"] > 0
    if report["height_m"] is not None:  # a person (a kneel, a crouch: shorter)
        assert 0.9 <= report["height_m"] <= 2.4, report["metres_how"]


def test_solve_goals_reaches_the_hand_with_the_feet_pinned_by_independent_fk(
        source, tmp_path: Path) -> None:  # noqa: ANN001
    """The left hand 5% of the height up from frame 1, both feet pinned (pose), posture from
    the start pose: every goal reached by the solved pose's own FK (not the solver's
    report), and the feet where they were."""
    report = _info(source)
    roles = report["roles"]
    hand, lfoot, rfoot = roles.get("left hand 0"), roles.get("left foot"), roles.get("right foot")
    if not (hand and lfoot and rfoot):
        pytest.skip("no left hand and feet roles")
    loaded = load(source[0], source[1])
    skeleton = loaded.skeleton
    start = loaded.motion.frames[0] if loaded.motion is not None else np.zeros(skeleton.n_dofs)
    before = forward_kinematics(skeleton, start).end_world
    up = 1 if report["up_axis"] == "y" else 2
    target = before[skeleton.index(hand)].copy()
    target[up] += 0.05 * report["height_units"]
    goals = tmp_path / "goals.json"
    goals.write_text(json.dumps({"goals": [
        {"bone": hand, "position": target.tolist()}, {"bone": lfoot, "pin": "pose"},
        {"bone": rfoot, "pin": "pose"}], "posture": {"weight": 0.1, "reference": "start"}}))
    frame = ["--frame", "1"] if source[1] is None else []
    epsilon = 1e-4 * report["height_units"]
    code, out, err = run("solve", *_args(source), *frame, "--goals", str(goals), "--json",
                         "--epsilon", f"{epsilon:.6g}")
    assert code == 0, err + out
    result = json.loads(out)
    values = np.zeros(skeleton.n_dofs)
    names = [bone.name for bone in skeleton.bones]
    for name, bone_values in result["pose"].items():
        bone = skeleton.bones[names.index(name)]
        base = int(skeleton.dof_start[bone.index])
        for k, dof in enumerate(bone.dofs):
            value = bone_values[k] if isinstance(bone_values, list) else bone_values[dof.value]
            values[base + k] = np.radians(value) if dof.is_rotation else value
    after = forward_kinematics(skeleton, values).end_world
    assert np.linalg.norm(after[skeleton.index(hand)] - target) <= epsilon * 1.001
    for foot in (lfoot, rfoot):
        assert np.linalg.norm(after[skeleton.index(foot)] - before[skeleton.index(foot)]) \
            <= epsilon * 1.001


def test_convert_to_glb_writes_every_joint_and_frame(source, tmp_path: Path) -> None:  # noqa: ANN001
    pygltflib = pytest.importorskip("pygltflib")
    out = tmp_path / "clip.glb"
    code, _, err = run("convert", *_args(source), "--out", str(out))
    assert code == 0, err
    report = _info(source)
    gltf = pygltflib.GLTF2().load(str(out))
    assert len(gltf.nodes) >= report["joints"]
    if report["frames"] > 1:
        sampler = gltf.animations[0].samplers[0]
        assert gltf.accessors[sampler.input].count == report["frames"]


@pytest.mark.parametrize("name", ["lafan1/walk1_subject1_first18.bvh",
                                  "bandai/dataset-1_walk_normal_001.bvh"])
def test_retarget_of_lafan1_onto_a_cmu_asf_keeps_the_limb_directions(wild, mocap,  # noqa: ANN001
                                                                    tmp_path: Path,
                                                                    name: str) -> None:
    # Rest along +X with 90-180 degree rotations in every frame: the carried twist is one the
    # ASF's limits cannot hold (38-42 degrees before the twist-free candidate; 3.6-6.9 after).
    source = wild.file(name)
    target = mocap.file("07-walk.asf")
    code, out, err = run("retarget", str(source), "--to", str(target), "--out",
                         str(tmp_path / "out.bvh"), "--plants", "none", "--json")
    assert code == 0, err
    report = json.loads(out)
    assert report["coverage"] == 1.0
    assert report["limit_breaks"] == 0
    assert report["angle_mean_deg"] < 10.0, report["angle_mean_deg"]
