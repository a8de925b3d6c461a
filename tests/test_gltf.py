"""Tests for glTF export (ikviewer.formats.gltf) and `ikviewer convert --out X.glb|X.gltf`.

The files are checked three ways: read back with pygltflib and animated here by composing the
nodes' translation and rotation keys (an evaluation independent of ikviewer's FK), with the
Khronos glTF-Validator (npm gltf-validator; skipped without node and the package), and with
Blender 3.4's glTF importer (skipped without Blender).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pygltflib
import pytest
from conftest import REPO_ROOT, mocap_file
from scipy.spatial.transform import Rotation

# The tiny ASF of tests/test_convert.py: root at (1,2,3), arm (axis C = Rz(90), rx = 90) so
# that the arm's local rotation is C Rx(90) C^T = Ry(90); lengths 2 and 1, length 0.45.
from test_convert import ARM_AMC, ARM_ASF

from ikviewer.errors import UsageError
from ikviewer.formats import load
from ikviewer.formats.amc import parse_amc
from ikviewer.formats.asf import parse_asf
from ikviewer.formats.gltf import gltf_frame, quaternions_xyzw, write_gltf
from ikviewer.kinematics.fk import forward_kinematics_batch
from ikviewer.model import Motion

TESTS = Path(__file__).resolve().parent


def read_gltf(path: Path) -> tuple[pygltflib.GLTF2, bytes]:
    """The document and its binary buffer (GLB chunk or embedded data URI)."""
    document = pygltflib.GLTF2().load(str(path))
    if path.suffix == ".gltf":
        document.convert_buffers(pygltflib.BufferFormat.BINARYBLOB)
    return document, document.binary_blob()


def accessor(document: pygltflib.GLTF2, blob: bytes, index: int) -> np.ndarray:
    """An accessor's values as a (count, components) array."""
    acc = document.accessors[index]
    view = document.bufferViews[acc.bufferView]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[acc.type]
    dtype = {5126: np.float32, 5123: np.uint16}[acc.componentType]
    raw = np.frombuffer(blob, dtype=dtype, count=acc.count * width,
                        offset=view.byteOffset + (acc.byteOffset or 0))
    return raw.reshape(acc.count, width).astype(float)


def gltf_world_positions(path: Path) -> tuple[list[str], np.ndarray]:
    """(joint names, (F, n, 3) world joint positions) by composing the file's node keys."""
    document, blob = read_gltf(path)
    joints = document.skins[0].joints
    n = len(document.nodes)
    parent = {c: i for i, node in enumerate(document.nodes) for c in (node.children or [])}
    animation = document.animations[0]
    times = accessor(document, blob, animation.samplers[0].input)[:, 0]
    count = times.size
    translation = np.array([node.translation or [0, 0, 0] for node in document.nodes], float)
    translation = np.repeat(translation[None], count, axis=0)
    rotation = np.repeat(np.array([node.rotation or [0, 0, 0, 1] for node in document.nodes],
                                  float)[None], count, axis=0)
    for channel in animation.channels:
        sampler = animation.samplers[channel.sampler]
        assert sampler.interpolation == "LINEAR"
        values = accessor(document, blob, sampler.output)
        target = translation if channel.target.path == "translation" else rotation
        target[:, channel.target.node] = values
    world_r = np.zeros((count, n, 3, 3))
    world_t = np.zeros((count, n, 3))
    for i in range(n):  # nodes are written parents first
        local_r = Rotation.from_quat(rotation[:, i]).as_matrix()
        if i in parent:
            p = parent[i]
            world_r[:, i] = world_r[:, p] @ local_r
            world_t[:, i] = world_t[:, p] + np.einsum("fij,fj->fi", world_r[:, p],
                                                      translation[:, i])
        else:
            world_r[:, i], world_t[:, i] = local_r, translation[:, i]
    names = [document.nodes[j].name for j in joints]
    return names, world_t[:, joints]


@pytest.fixture
def arm_motion() -> Motion:
    return parse_amc(ARM_AMC, parse_asf(ARM_ASF))


def test_quaternions_match_scipy() -> None:
    """Matrix -> (x, y, z, w) agrees with scipy on 500 random rotations and on 180-degree
    turns (where the trace is -1), up to the sign."""
    rotations = Rotation.random(500, random_state=7)
    turns = Rotation.from_rotvec(np.pi * np.eye(3))
    for r in (rotations, turns):
        ours = quaternions_xyzw(r.as_matrix())
        theirs = r.as_quat()
        same = np.minimum(np.abs(ours - theirs).max(axis=1), np.abs(ours + theirs).max(axis=1))
        assert same.max() < 1e-12
        np.testing.assert_allclose(np.linalg.norm(ours, axis=1), 1.0, atol=1e-15)


def test_hand_worked_arm(arm_motion: Motion, tmp_path: Path) -> None:
    """Nodes, rest translations (x 0.0564 m), the arm's key Ry(90) and the root's path."""
    metres = 0.0254 / 0.45
    report = write_gltf(tmp_path / "arm.glb", arm_motion, metres_per_unit=metres)
    assert (report.n_joints, report.n_frames, report.n_rotation_channels,
            report.n_translation_channels) == (4, 1, 2, 1)  # root and arm rotate; root moves
    document, blob = read_gltf(tmp_path / "arm.glb")
    assert [node.name for node in document.nodes[:4]] == ["root", "hip", "arm", "hand"]
    np.testing.assert_allclose(document.nodes[3].translation, [0, 0, 2 * metres], rtol=1e-12)
    keys = {(c.target.node, c.target.path): accessor(document, blob,
                                                     document.animations[0].samplers[c.sampler]
                                                     .output)
            for c in document.animations[0].channels}
    s = np.sqrt(0.5)
    np.testing.assert_allclose(keys[(2, "rotation")][0], [0, s, 0, s], atol=1e-7)
    np.testing.assert_allclose(keys[(0, "translation")][0], metres * np.array([1, 2, 3]),
                               rtol=1e-6)
    # the hand's start: (1,2,3) + Ry(90) (0,0,2) = (3,2,3), in metres
    _, world = gltf_world_positions(tmp_path / "arm.glb")
    np.testing.assert_allclose(world[0, 3], metres * np.array([3, 2, 3]), atol=1e-6)


def test_skin_binds_every_joint_at_its_rest_start(arm_motion: Motion, tmp_path: Path) -> None:
    """Inverse bind matrix x rest world transform = I; each vertex is weighted 1 to the bone
    whose octahedron it belongs to, lying between the bone's start and end."""
    write_gltf(tmp_path / "arm.gltf", arm_motion)
    document, blob = read_gltf(tmp_path / "arm.gltf")
    ibm = accessor(document, blob, document.skins[0].inverseBindMatrices).reshape(-1, 4, 4)
    ibm = ibm.transpose(0, 2, 1)  # stored column-major
    rest = forward_kinematics_batch(arm_motion.skeleton, np.zeros((1, arm_motion.skeleton.n_dofs)))
    for i, start in enumerate(rest.start_world[0]):
        world = np.eye(4)
        world[:3, 3] = start
        np.testing.assert_allclose(ibm[i] @ world, np.eye(4), atol=1e-6)
    attributes = document.meshes[0].primitives[0].attributes
    joints = accessor(document, blob, attributes.JOINTS_0)
    weights = accessor(document, blob, attributes.WEIGHTS_0)
    positions = accessor(document, blob, attributes.POSITION)
    np.testing.assert_array_equal(weights, np.tile([1, 0, 0, 0], (len(weights), 1)))
    assert set(joints[:, 0].astype(int)) == {2, 3}  # the two bones with a length
    for bone in (2, 3):
        mine = positions[joints[:, 0] == bone]
        start, end = rest.start_world[0, bone], rest.end_world[0, bone]
        along = (mine - start) @ (end - start) / np.dot(end - start, end - start)
        assert along.min() > -1e-6 and along.max() < 1 + 1e-6


@pytest.mark.parametrize("up", [0, 2])
def test_other_up_axes_are_turned_onto_y(arm_motion: Motion, tmp_path: Path, up: int) -> None:
    """Up axis x or z: the file's joints are the FK turned so that axis becomes +y."""
    write_gltf(tmp_path / "arm.glb", arm_motion, up_axis=up)
    _, world = gltf_world_positions(tmp_path / "arm.glb")
    fk = forward_kinematics_batch(arm_motion.skeleton, arm_motion.frames).start_world
    turned = gltf_frame(up).points(fk)
    np.testing.assert_allclose(world, turned, atol=1e-5)
    up_vector = np.eye(3)[up]
    np.testing.assert_allclose(gltf_frame(up).rotation @ up_vector, [0, 1, 0])
    assert np.isclose(np.linalg.det(gltf_frame(up).rotation), 1.0)


def test_refusals(arm_motion: Motion, tmp_path: Path) -> None:
    """Another extension, NaN values and a bad unit are refused with a message."""
    with pytest.raises(UsageError, match=r"\.glb or \.gltf"):
        write_gltf(tmp_path / "arm.obj", arm_motion)
    broken = Motion(arm_motion.skeleton, np.full_like(arm_motion.frames, np.nan),
                    arm_motion.frame_numbers)
    with pytest.raises(UsageError, match="NaN"):
        write_gltf(tmp_path / "arm.glb", broken)
    with pytest.raises(UsageError, match="positive"):
        write_gltf(tmp_path / "arm.glb", arm_motion, metres_per_unit=-1.0)
    assert not (tmp_path / "arm.glb").exists()


REAL = [("07-walk.asf", "07_05-walk.amc"), ("131_01.bvh", None), ("test_mocapbank.bvh", None)]


@pytest.fixture(scope="module", params=REAL, ids=[r[0] for r in REAL])
def exported(request, tmp_path_factory):
    """(loaded file, written .glb, written .gltf) for one real file, via the CLI."""
    skeleton, motion = request.param
    paths = [mocap_file(skeleton)] + ([mocap_file(motion)] if motion else [])
    folder = tmp_path_factory.mktemp("gltf")
    outs = []
    for suffix in (".glb", ".gltf"):
        out = folder / (Path(skeleton).stem + suffix)
        args = [paths[0]] + (["--motion", paths[1]] if motion else []) + ["--out", out]
        done = run_cli("convert", *args)
        assert done.returncode == 0, done.stderr
        assert f"wrote {out}" in done.stdout
        outs.append(out)
    return load(*paths), outs[0], outs[1]


def run_cli(*args) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "ikviewer", *map(str, args)], cwd=REPO_ROOT,
                          capture_output=True, text=True, timeout=300, check=False)


def expected_points(loaded) -> np.ndarray:
    from ikviewer.formats.gltf import gltf_metres_per_unit

    fk = forward_kinematics_batch(loaded.skeleton, loaded.motion.frames)
    metres = gltf_metres_per_unit(loaded.skeleton, loaded.motion.frames)
    return gltf_frame(1, metres).points(fk.start_world)


def test_real_files_animate_as_the_fk(exported) -> None:
    """Both files, animated from their keys, put every joint of every frame where ikviewer's
    FK does (scaled to metres: the ASF's unit; test_mocapbank.bvh's centimetres), within
    float32 rounding."""
    loaded, glb, gltf = exported
    expected = expected_points(loaded)
    tolerance = 2e-6 * max(1.0, float(np.abs(expected).max()))
    for path in (glb, gltf):
        names, world = gltf_world_positions(path)
        assert names == list(loaded.skeleton.names)
        assert world.shape == expected.shape
        assert np.abs(world - expected).max() < tolerance


def _validator() -> list[str] | None:
    node, npm = shutil.which("node"), shutil.which("npm")
    if node is None or npm is None:
        return None
    root = subprocess.run([npm, "root", "-g"], capture_output=True, text=True, check=False)
    if not (Path(root.stdout.strip()) / "gltf-validator").is_dir():
        return None
    return [node, str(TESTS / "gltf_validator.js"), root.stdout.strip()]


def validate(path: Path) -> dict:
    """The Khronos validator's report of one file."""
    command = _validator()
    if command is None:
        pytest.skip("the Khronos glTF-Validator is not installed (npm install -g gltf-validator)")
    node, script, modules = command
    done = subprocess.run([node, script, str(path)], capture_output=True, text=True,
                          timeout=120, check=False, env={"NODE_PATH": modules, "PATH": ""})
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_khronos_validator_finds_no_errors(exported) -> None:
    """The Khronos glTF-Validator reports no errors and no warnings on either file."""
    for path in exported[1:]:
        issues = validate(path)["issues"]
        assert issues["numErrors"] == 0, issues["messages"][:5]
        assert issues["numWarnings"] == 0, issues["messages"][:5]


def test_khronos_validator_on_the_rest_pose_and_a_tiny_clip(arm_motion, tmp_path) -> None:
    """No errors on a file without animation and on the one-frame hand-worked clip."""
    write_gltf(tmp_path / "rest.glb", arm_motion, animate=False)
    write_gltf(tmp_path / "arm.glb", arm_motion)
    for name in ("rest.glb", "arm.glb"):
        assert validate(tmp_path / name)["issues"]["numErrors"] == 0


def blender_environment() -> dict[str, str]:
    """This environment less the test interpreter's own folder on PATH: Blender takes its
    Python's standard library from the first python3.11 on PATH, and a pyenv one has no
    numpy, which Blender's glTF importer needs (Debian's python3-numpy)."""
    own = str(Path(sys.executable).parent)
    keep = [p for p in os.environ.get("PATH", "").split(os.pathsep)
            if p != own or own in ("/usr/bin", "/bin")]
    return {**os.environ, "PATH": os.pathsep.join(keep)}


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("blender") is None, reason="Blender is not installed")
def test_blender_import_equals_the_fk(tmp_path: Path) -> None:
    """Blender 3.4's glTF importer poses every joint of every frame where ikviewer's FK does
    (scaled, turned to glTF axes) within float32 tolerance: CMU ASF/AMC in metres, a BVH."""
    cases = [(load(mocap_file("07-walk.asf"), mocap_file("07_05-walk.amc")), "walk.glb"),
             (load(mocap_file("131_01.bvh")), "bvh.gltf")]
    jobs = []
    for loaded, name in cases:
        motion = loaded.motion
        short = Motion(motion.skeleton, motion.frames[:120], motion.frame_numbers[:120],
                       motion.frame_time_s)
        write_gltf(tmp_path / name, short, metres_per_unit=loaded.skeleton.units.metres_per_unit)
        jobs.append({"import": str(tmp_path / name), "json": str(tmp_path / f"{name}.json"),
                     "frames": 120, "fps": round(1 / motion.frame_time_s)})
    (tmp_path / "jobs.json").write_text(json.dumps(jobs))
    done = subprocess.run([shutil.which("blender"), "-b", "--factory-startup",
                           "--python-exit-code", "1", "--python", str(TESTS / "blender_gltf.py"),
                           "--", str(tmp_path / "jobs.json")],
                          capture_output=True, text=True, timeout=600, check=False,
                          env=blender_environment())
    if "No module named 'numpy'" in done.stdout + done.stderr:
        pytest.skip("Blender's Python has no numpy (Debian: apt-get install python3-numpy)")
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    for (loaded, _), job in zip(cases, jobs, strict=True):
        heads = json.loads(Path(job["json"]).read_text())["heads"]
        fk = forward_kinematics_batch(loaded.skeleton, loaded.motion.frames[:120])
        expected = gltf_frame(1, loaded.skeleton.units.metres_per_unit).points(fk.start_world)
        # Blender makes a bone of every joint node (an End Site too): compare all of them
        got = np.stack([np.array(heads[b.name]) for b in loaded.skeleton.bones], axis=1)
        extent = float(np.abs(expected).max())
        assert np.abs(got - expected).max() < 1e-6 * max(extent, 1.0) * 5


def test_cli_refusals(tmp_path: Path) -> None:
    """BVH to BVH, a wrong extension, --units with glTF: exit 2 and a reason."""
    bvh = TESTS / "data" / "root_offset.bvh"
    asf = tmp_path / "arm.asf"
    asf.write_text(ARM_ASF)
    cases = [((bvh, "--out", tmp_path / "o.bvh"), "already BVH"),
             ((asf, "--out", tmp_path / "o.obj"), ".bvh, .glb or .gltf"),
             ((asf, "--out", tmp_path / "o.glb", "--units", "m"), "--units is for BVH")]
    for args, words in cases:
        done = run_cli("convert", *args)
        assert done.returncode == 2 and words in done.stderr, done.stderr


def test_a_z_up_copy_of_a_walk_comes_out_as_the_y_up_original(tmp_path: Path) -> None:
    """07_05 turned Z-up (tests/clip_variants.py): its up axis is measured as z, and the
    file's joints are the original Y-up walk's, in metres."""
    from clip_variants import turned

    from ikviewer.formats.clips import Clip
    from ikviewer.formats.gltf import figure_up_axis

    clip = Clip.open(mocap_file("07-walk.asf"), mocap_file("07_05-walk.amc"))
    z_up = turned(clip).motion()
    up = figure_up_axis(z_up)
    assert up == 2
    metres = clip.skeleton.units.metres_per_unit
    write_gltf(tmp_path / "z.glb", z_up, up_axis=up, metres_per_unit=metres)
    _, world = gltf_world_positions(tmp_path / "z.glb")
    original = forward_kinematics_batch(clip.skeleton, clip.original).start_world * metres
    assert np.abs(world - original).max() < 2e-6


def test_bvh_units_from_a_plain_height(tmp_path: Path) -> None:
    """A BVH humanoid 1.7 m tall written in centimetres is exported in metres (x 0.01); the
    same in CMU units (1/0.45 inch, not plain) keeps its file units and says so."""
    from retarget_skeletons import humanoid_bvh

    from ikviewer.formats.gltf import gltf_metres_per_unit

    path = tmp_path / "cm.bvh"
    path.write_text(humanoid_bvh("mixamo"))  # centimetres
    skeleton = load(path).skeleton
    assert gltf_metres_per_unit(skeleton) == 0.01
    done = run_cli("convert", path, "--out", tmp_path / "cm.glb")
    assert "lengths in metres (a BVH in centimetres, from its height)" in done.stdout
    cmu = load(mocap_file("131_01.bvh"))
    assert gltf_metres_per_unit(cmu.skeleton, cmu.motion.frames) is None


def test_a_clip_saves_as_glb(tmp_path: Path) -> None:
    """Clip.save(X.glb) writes the clip's frames as glTF (the joints as its FK, in metres)."""
    from ikviewer.formats.clips import Clip

    clip = Clip.open(mocap_file("07-walk.asf"), mocap_file("07_05-walk.amc"))
    clip.values[:, 0] += 1.0  # an edit: the root moves 1 unit along x
    clip.save(tmp_path / "walk.glb")
    _, world = gltf_world_positions(tmp_path / "walk.glb")
    metres = clip.skeleton.units.metres_per_unit
    expected = forward_kinematics_batch(clip.skeleton, clip.values).start_world * metres
    assert np.abs(world - expected).max() < 2e-6


def test_the_viewers_save_clip_accepts_glb(tmp_path: Path) -> None:
    """The viewer's Save clip with a .glb name writes glTF of the edited clip; .obj is refused
    with the viewer's message."""
    from test_actions import make_state

    from ikviewer.viewer import actions
    from ikviewer.viewer.document import Document

    document = Document.open(mocap_file("07-walk.asf"), motion=mocap_file("07_05-walk.amc"))
    state = make_state(document)
    assert actions.save_clip(state, tmp_path / "clip.glb"), state.ui.error_message
    assert (tmp_path / "clip.glb").read_bytes()[:4] == b"glTF"
    assert not actions.save_clip(state, tmp_path / "clip.obj")
    assert "must end in .amc" in state.ui.error_message
