"""Tests for retargeting (ikviewer.edit.retarget) and `ikviewer retarget`.

Targets are characters built by tests/retarget_skeletons.py with Mixamo, LaFAN1 and
Bandai-Namco names, proportions and rest poses (A-pose; lying along +X; a joint_Root above
the hips), and the real CMU files. The figures are recomputed here from the written files
(read back), not taken from the command's report.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO_ROOT, WILD_DIR, mocap_file
from retarget_skeletons import FAMILIES, humanoid_bvh, truth

from ikviewer.edit.plants import contact_rows
from ikviewer.edit.retarget import RetargetParams, auto_map, read_map, retarget, write_map
from ikviewer.edit.retarget.transfer import smallest_rotation
from ikviewer.errors import UsageError
from ikviewer.formats import load
from ikviewer.formats.clips import Clip
from ikviewer.kinematics.figure import measure_figure
from ikviewer.kinematics.fk import forward_kinematics_batch

# Ground truth of the real files: bone -> body joint (names of retarget_skeletons.BODY).
CMU_ASF = {"root": "hips", "lowerback": "spine0", "upperback": "spine1", "thorax": "spine2",
           "lowerneck": "neck", "head": "head", "lthumb": "l_thumb", "rthumb": "r_thumb"}
CMU_BVH = {"Hips": "hips", "lowerback": "spine0", "Chest": "spine1", "Chest2": "spine2",
           "lowerneck": "neck", "Head": "head", "LThumb": "l_thumb", "RThumb": "r_thumb"}
for _side, _asf, _bvh in (("l", "l", "Left"), ("r", "r", "Right")):
    CMU_ASF.update({f"{_asf}clavicle": f"{_side}_shoulder", f"{_asf}humerus": f"{_side}_upper_arm",
                    f"{_asf}radius": f"{_side}_forearm", f"{_asf}wrist": f"{_side}_hand",
                    f"{_asf}femur": f"{_side}_upper_leg", f"{_asf}tibia": f"{_side}_lower_leg",
                    f"{_asf}foot": f"{_side}_foot", f"{_asf}toes": f"{_side}_toes"})
    CMU_BVH.update({f"{_bvh}Collar": f"{_side}_shoulder", f"{_bvh}Shoulder": f"{_side}_upper_arm",
                    f"{_bvh}Elbow": f"{_side}_forearm", f"{_bvh}Wrist": f"{_side}_hand",
                    f"{_bvh}Hip": f"{_side}_upper_leg", f"{_bvh}Knee": f"{_side}_lower_leg",
                    f"{_bvh}Ankle": f"{_side}_foot", f"{_bvh}Toe": f"{_side}_toes"})
CHAINS = ("spine",)  # body joints spine0..2 form a chain mapped end to end


def run_cli(*args) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "ikviewer", *map(str, args)], cwd=REPO_ROOT,
                          capture_output=True, text=True, timeout=300, check=False)


@pytest.fixture(scope="module")
def characters(tmp_path_factory) -> dict[str, Path]:
    """The generated characters as BVH files."""
    folder = tmp_path_factory.mktemp("characters")
    out = {}
    for name in FAMILIES:
        out[name] = folder / f"{name}.bvh"
        out[name].write_text(humanoid_bvh(name))
    return out


@pytest.fixture(scope="module")
def walk() -> Clip:
    return Clip.open(mocap_file("07-walk.asf"), mocap_file("07_05-walk.amc"))


def _skeletons(characters: dict[str, Path]) -> dict[str, tuple[object, dict[str, str]]]:
    out = {name: (load(path).skeleton, truth(name)) for name, path in characters.items()}
    out["cmu_asf"] = (load(mocap_file("07-walk.asf")).skeleton, CMU_ASF)
    out["cmu_bvh"] = (load(mocap_file("131_01.bvh")).skeleton, CMU_BVH)
    for name, relpath in (("bandai", "bandai/dataset-1_walk_normal_001.bvh"),
                          ("lafan1", "lafan1/walk1_subject1_first18.bvh")):
        path = WILD_DIR / relpath  # the real skeletons, named as the generated ones
        if path.is_file():
            out[f"{name} (real)"] = (load(path).skeleton, truth(name))
    return out


def _score(bone_map, source_truth: dict[str, str], target_truth: dict[str, str]) -> float:
    """Share of the body roles both have that the map pairs as the truth does (a chain:
    its first bones paired and its last bones paired)."""
    by_joint_s = {j: b for b, j in source_truth.items()}
    by_joint_t = {j: b for b, j in target_truth.items()}
    roles = {j for j in by_joint_s if j in by_joint_t and not j.startswith("spine")}
    right = sum(bone_map.pairs.get(by_joint_t[j]) == by_joint_s[j] for j in roles)
    spine_s = [by_joint_s[j] for j in ("spine0", "spine1", "spine2") if j in by_joint_s]
    spine_t = [by_joint_t[j] for j in ("spine0", "spine1", "spine2") if j in by_joint_t]
    total = len(roles) + 1
    right += (bone_map.pairs.get(spine_t[0]) == spine_s[0]
              and bone_map.pairs.get(spine_t[-1]) == spine_s[-1])
    return right / total


def test_auto_map_pairs_the_true_roles_across_families(characters) -> None:
    """Between every two of CMU ASF, CMU BVH, Mixamo, LaFAN1 and Bandai-Namco names (the
    generated characters, and the real Bandai-Namco and LaFAN1 skeletons when the corpus is
    there), the automatic map pairs at least 95% of the roles both have as the truth does."""
    skeletons = _skeletons(characters)
    scores = {}
    for s_name, (source, s_truth) in skeletons.items():
        for t_name, (target, t_truth) in skeletons.items():
            scores[s_name, t_name] = _score(auto_map(source, target), s_truth, t_truth)
    assert min(scores.values()) >= 0.95, {k: v for k, v in scores.items() if v < 0.95}


def test_chains_of_different_lengths_map_end_to_end(characters) -> None:
    """Bandai's two spine bones onto CMU's three: first to first, last to last; the map
    lists the bones it leaves out."""
    bandai = load(characters["bandai"]).skeleton
    cmu = load(mocap_file("07-walk.asf")).skeleton
    onto_bandai = auto_map(cmu, bandai)
    assert onto_bandai.pairs["Spine"] == "lowerback" and onto_bandai.pairs["Chest"] == "thorax"
    assert onto_bandai.unmapped == ("joint_Root",)
    onto_cmu = auto_map(bandai, cmu)
    assert onto_cmu.pairs["lowerback"] == "Spine" and onto_cmu.pairs["thorax"] == "Chest"
    assert "upperback" in onto_cmu.unmapped
    assert onto_cmu.coverage == 1.0 and "spine" in onto_cmu.shared_roles


def test_smallest_rotation_takes_a_onto_b() -> None:
    """Random, equal and opposite unit vectors: R a = b, R a proper rotation, R = I when
    a = b, and no turn about a (R (a x b) = a x b)."""
    rng = np.random.default_rng(3)
    a = rng.standard_normal((200, 3))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = rng.standard_normal((200, 3))
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    b[0], b[1] = a[0], -a[1]
    r = smallest_rotation(a, b)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", r, a), b, atol=1e-12)
    np.testing.assert_allclose(r @ np.swapaxes(r, 1, 2), np.broadcast_to(np.eye(3), r.shape),
                               atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)
    np.testing.assert_allclose(r[0], np.eye(3), atol=1e-12)
    axis = np.cross(a[2:], b[2:])
    np.testing.assert_allclose(np.einsum("nij,nj->ni", r[2:], axis), axis, atol=1e-12)


def test_a_clip_onto_its_own_skeleton_is_itself() -> None:
    """131_01.bvh onto its own skeleton (no plants): every joint of every frame where it was."""
    clip = Clip.open(mocap_file("131_01.bvh"))
    done = retarget(clip, clip.skeleton, params=RetargetParams(plants=False))
    before = forward_kinematics_batch(clip.skeleton, clip.original)
    after = forward_kinematics_batch(clip.skeleton, done.clip.values)
    assert done.scale == pytest.approx(1.0)
    np.testing.assert_allclose(after.start_world, before.start_world, atol=1e-9)
    np.testing.assert_allclose(after.end_world, before.end_world, atol=1e-9)


def _directions(fk, skeleton, pairs: list[tuple[str, str]]) -> np.ndarray:
    """(F, len(pairs), 3) unit vectors from each bone's start to the other's start."""
    vectors = np.stack([fk.start_world[:, skeleton.index(b)] - fk.start_world[:, skeleton.index(a)]
                        for a, b in pairs], axis=1)
    return vectors / np.linalg.norm(vectors, axis=-1, keepdims=True)


# limbs checked independently of the module: (body joint, next body joint) along each limb
LIMBS = [(f"{s}_{a}", f"{s}_{b}") for s in "lr" for a, b in (
    ("upper_leg", "lower_leg"), ("lower_leg", "foot"), ("foot", "toes"),
    ("shoulder", "upper_arm"), ("upper_arm", "forearm"), ("forearm", "hand"))] + [
    ("neck", "head")]


@pytest.fixture(scope="module", params=list(FAMILIES))
def retargeted(request, characters, walk, tmp_path_factory):
    """(family, target skeleton, written BVH read back, the command's JSON report)."""
    family = request.param
    out = tmp_path_factory.mktemp("retarget") / f"walk_{family}.bvh"
    done = run_cli("retarget", mocap_file("07-walk.asf"), "--motion",
                   mocap_file("07_05-walk.amc"), "--to", characters[family], "--out", out,
                   "--json")
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    return family, load(characters[family]).skeleton, load(out), report


def test_walk_limb_directions_follow_the_source(retargeted, walk) -> None:
    """CMU 07_05 onto each character, read back: the angle between each limb and the
    source's (measured here from FK) has mean <= 3 and 95th percentile <= 10 degrees."""
    family, target, output, report = retargeted
    t_names, s_names = {j: b for b, j in truth(family).items()}, {
        j: b for b, j in CMU_ASF.items()}
    t_pairs = [(t_names[a], t_names[b]) for a, b in LIMBS]
    s_pairs = [(s_names[a], s_names[b]) for a, b in LIMBS]
    out_fk = forward_kinematics_batch(output.skeleton, output.motion.frames)
    src_fk = forward_kinematics_batch(walk.skeleton, walk.original)
    turn = np.eye(3)  # both Y-up
    cosine = np.einsum("fbi,fbi->fb", _directions(out_fk, output.skeleton, t_pairs),
                       _directions(src_fk, walk.skeleton, s_pairs) @ turn.T)
    angles = np.degrees(np.arccos(np.clip(cosine, -1, 1)))
    assert angles.mean() <= 3.0 and np.percentile(angles, 95) <= 10.0, (
        family, angles.mean(axis=0).round(2))
    assert report["angle_mean_deg"] <= 3.0 and report["angle_p95_deg"] <= 10.0
    assert report["coverage"] >= 0.95


def test_walk_keeps_the_source_facing(retargeted, walk) -> None:
    """Twist kept: the heading (on the floor plane) of the output's right-to-left hip line
    turns with the source's within 4 degrees on every frame, whatever the target's rest pose
    (A-pose, lying along +X, a root above the hips); its shoulder line (which the clavicles'
    other lengths and attachments also move) within 8."""
    family, target, output, _ = retargeted
    t_names, s_names = {j: b for b, j in truth(family).items()}, {
        j: b for b, j in CMU_ASF.items()}
    out_fk = forward_kinematics_batch(output.skeleton, output.motion.frames)
    src_fk = forward_kinematics_batch(walk.skeleton, walk.original)
    for pair, bound in ((("r_upper_leg", "l_upper_leg"), 4.0),
                        (("r_upper_arm", "l_upper_arm"), 8.0)):
        a = _directions(out_fk, output.skeleton, [(t_names[pair[0]], t_names[pair[1]])])[:, 0]
        b = _directions(src_fk, walk.skeleton, [(s_names[pair[0]], s_names[pair[1]])])[:, 0]
        heading = np.degrees(np.arctan2(a[:, 2], a[:, 0]) - np.arctan2(b[:, 2], b[:, 0]))
        heading = (heading + 180.0) % 360.0 - 180.0
        assert np.abs(heading).max() < bound, (family, pair, np.abs(heading).max())


def test_walk_feet_stay_planted_and_no_frame_offset(retargeted, walk) -> None:
    """On >= 90% of the source's foot-contact frames the output's foot moves slower than a
    quarter of its height per second; same frame count and rate; the hips' path is the
    source's scaled by the leg-length ratio at lag 0 (lags 1-3 are farther)."""
    family, target, output, report = retargeted
    motion = output.motion
    assert motion.n_frames == walk.n_frames
    assert motion.frame_time_s == pytest.approx(walk.frame_time_s, rel=1e-5)
    t_names = {j: b for b, j in truth(family).items()}
    out_fk = forward_kinematics_batch(output.skeleton, motion.frames)
    src_fk = forward_kinematics_batch(walk.skeleton, walk.original)
    height = measure_figure(output.skeleton, motion.frames).height_units
    share = []
    for side, source_foot in (("l", "lfoot"), ("r", "rfoot")):
        rows = np.concatenate([np.arange(a, b + 1) for a, b in contact_rows(walk, source_foot)])
        tip = out_fk.end_world[:, output.skeleton.index(t_names[f"{side}_foot"])]
        speed = np.linalg.norm(np.gradient(tip, motion.frame_time_s, axis=0), axis=1)
        share.append(speed[rows] < 0.25 * height)
    assert np.concatenate(share).mean() >= 0.90
    hips_out = out_fk.start_world[:, output.skeleton.index(t_names["hips"])]
    hips_src = report["scale"] * src_fk.start_world[:, 0]
    at = [np.abs(hips_out[lag:] - hips_src[: len(hips_src) - lag]).max() for lag in range(4)]
    assert at[0] < 2e-4 * height and min(at[1:]) > 20 * at[0]  # written to 6 decimals
    assert 0.0 <= report["skate_output"] <= 1.0 and 0.0 <= report["skate_source"] <= 1.0


def test_target_joint_limits_hold(walk, tmp_path: Path) -> None:
    """07_05 onto CMU subject 02's ASF (with its joint limits), saved as AMC: no value of the
    file read back lies outside a limit the ASF declares."""
    out = tmp_path / "walk_on_02.amc"
    done = run_cli("retarget", mocap_file("07-walk.asf"), "--motion",
                   mocap_file("07_05-walk.amc"), "--to", mocap_file("02.asf"), "--out", out,
                   "--json")
    assert done.returncode == 0, done.stderr
    back = load(mocap_file("02.asf"), out)
    limits = back.skeleton.limits()
    values = back.motion.frames
    assert back.motion.n_frames == walk.n_frames
    assert np.all(values >= limits[:, 0] - 1e-6) and np.all(values <= limits[:, 1] + 1e-6)
    assert json.loads(done.stdout)["limit_breaks"] == 0


@pytest.mark.slow
def test_saved_map_reads_back_and_gives_the_same_clip(characters, tmp_path: Path) -> None:
    """--save-map writes {"map", "unmapped"}; --map with it reproduces the output; a map
    naming a bone the target lacks is refused (exit 2)."""
    source = mocap_file("131_01.bvh")
    first, second = tmp_path / "a.bvh", tmp_path / "b.bvh"
    saved = tmp_path / "map.json"
    one = run_cli("retarget", source, "--to", characters["mixamo"], "--out", first,
                  "--save-map", saved, "--plants", "none")
    assert one.returncode == 0, one.stderr
    data = json.loads(saved.read_text())
    assert data["map"]["mixamorig:LeftForeArm"] == "LeftElbow" and "unmapped" in data
    two = run_cli("retarget", source, "--to", characters["mixamo"], "--out", second, "--map",
                  saved, "--plants", "none")
    assert two.returncode == 0, two.stderr
    assert first.read_text() == second.read_text()
    data["map"]["NoSuchBone"] = "Hips"
    saved.write_text(json.dumps(data))
    bad = run_cli("retarget", source, "--to", characters["mixamo"], "--out", second, "--map",
                  saved)
    assert bad.returncode == 2 and "NoSuchBone" in bad.stderr


def test_map_round_trip_in_python(characters, tmp_path: Path) -> None:
    """write_map then read_map gives the same pairs; a plain {target: source} object reads
    too; a source bone that does not exist is a UsageError."""
    source = load(mocap_file("07-walk.asf")).skeleton
    target = load(characters["lafan1"]).skeleton
    made = auto_map(source, target)
    write_map(tmp_path / "m.json", made)
    assert dict(read_map(tmp_path / "m.json", source, target).pairs) == dict(made.pairs)
    (tmp_path / "plain.json").write_text(json.dumps({"Hips": "root", "LeftLeg": "ltibia"}))
    plain = read_map(tmp_path / "plain.json", source, target)
    assert dict(plain.pairs) == {"Hips": "root", "LeftLeg": "ltibia"}
    assert "Spine" in plain.unmapped
    (tmp_path / "bad.json").write_text(json.dumps({"Hips": "pelvis"}))
    with pytest.raises(UsageError, match="pelvis"):
        read_map(tmp_path / "bad.json", source, target)


@pytest.mark.slow
def test_retarget_to_glb_and_many_files(characters, tmp_path: Path) -> None:
    """--out X.glb writes glTF of the target; --out-dir retargets several sources."""
    out = tmp_path / "walk.glb"
    done = run_cli("retarget", mocap_file("131_01.bvh"), "--to", characters["bandai"],
                   "--out", out, "--plants", "none")
    assert done.returncode == 0, done.stderr
    assert out.read_bytes()[:4] == b"glTF" and "CMU BVH -> Bandai-Namco" in done.stdout
    folder = tmp_path / "many"
    folder.mkdir()
    sources = [mocap_file("131_01.bvh"), mocap_file("test_mocapbank.bvh")]
    many = run_cli("retarget", *sources, "--to", characters["lafan1"], "--out-dir", folder,
                   "--jobs", "2", "--plants", "none")
    records = [json.loads(line) for line in many.stdout.splitlines()]
    assert records[-1]["summary"]["files"] == 2
    assert {Path(r["out"]).name for r in records[:-1]} == {"131_01.bvh", "test_mocapbank.bvh"}


def test_a_z_up_target_gets_the_motion_standing_along_z(walk, tmp_path: Path) -> None:
    """The Mixamo character standing along +z: the output's up axis is z, and each limb
    points where the Y-up source's does turned by +90 degrees about x."""
    from retarget_skeletons import Y_TO_Z

    path = tmp_path / "mixamo_z.bvh"
    path.write_text(humanoid_bvh("mixamo", z_up=True))
    target = load(path).skeleton
    done = retarget(walk, target)
    assert measure_figure(target, done.clip.values).up_axis == "z"
    assert done.angle_p95_deg <= 10.0
    t_names, s_names = {j: b for b, j in truth("mixamo").items()}, {
        j: b for b, j in CMU_ASF.items()}
    out_fk = forward_kinematics_batch(target, done.clip.values)
    src_fk = forward_kinematics_batch(walk.skeleton, walk.original)
    a = _directions(out_fk, target, [(t_names[x], t_names[y]) for x, y in LIMBS])
    b = _directions(src_fk, walk.skeleton, [(s_names[x], s_names[y]) for x, y in LIMBS])
    angles = np.degrees(np.arccos(np.clip(np.einsum("fbi,fbi->fb", a, b @ Y_TO_Z.T), -1, 1)))
    assert angles.mean() <= 3.0 and np.percentile(angles, 95) <= 10.0


def test_the_source_up_override_reaches_the_plant_detector(walk, characters) -> None:
    """RetargetParams.source_up is the up axis the source's contacts are detected along."""
    from ikviewer.edit.plants import DetectParams, detect_plants

    target = load(characters["mixamo"]).skeleton
    feet = ["lfoot", "rfoot"]
    for up in ("y", "z"):
        done = retarget(walk, target, params=RetargetParams(source_up=up))
        expected = detect_plants(walk, feet, DetectParams(up=up))
        assert [(p.first, p.last) for p in done.plants] == [(p.first, p.last) for p in expected]
    assert [(p.first, p.last) for p in detect_plants(walk, feet, DetectParams(up="y"))] != [
        (p.first, p.last) for p in detect_plants(walk, feet, DetectParams(up="z"))]
