"""Retargeting a source whose joint frames are half turns away from its bones (as LaFAN1's and
Bandai-Namco's are), with no corpus: a synthetic BVH onto the built-in skeleton.

The source is a motion made on the built-in skeleton (assets/default.asf) itself, written as a
BVH whose every joint frame is turned by a fixed rotation of 90-180 degrees (so its rest pose,
all channels zero, is a tangle, and every frame's channels hold rotations of that size) while
every joint is where the ASF motion puts it. Retargeted back onto the built-in skeleton, the
bones must point where they did, and no bone's rotation may jump between two frames by more
than the motion's own does: the wrist twist, driven past its limit to about 180 degrees and
back, must not flip between the two ends of its range. The last test checks the same
coherence on three real sources onto CMU 02.asf (skipped without ../shared/wild and mocap).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ikviewer.edit.retarget import RetargetParams, retarget
from ikviewer.edit.retarget.measures import rotation_jumps_deg
from ikviewer.edit.retarget.transfer import rest_values
from ikviewer.formats.asf import read_asf
from ikviewer.formats.clips import Clip
from ikviewer.kinematics.fk import forward_kinematics_batch
from ikviewer.kinematics.rotations import matrix_to_euler, rotation_exp
from ikviewer.model.skeleton import Skeleton
from ikviewer.resources import asset_path

FRAMES = 90
FPS = 30.0
# (bone, DOF letter): (mean, amplitude, phase) in degrees over one cycle of FRAMES frames: a
# walk-like swing of legs and arms, a turning head, the wrists twisting past their limits to
# about 180 degrees (rwrist's range is (-10, 170), lwrist's (-170, 10)).
SWINGS = {("lfemur", "rx"): (-20, 25, 0.0), ("rfemur", "rx"): (-20, -25, 0.0),
          ("lfemur", "rz"): (5, 5, 1.0), ("rfemur", "rz"): (-5, 5, 1.0),
          ("ltibia", "rx"): (35, 25, 1.2), ("rtibia", "rx"): (35, -25, 1.2),
          ("lfoot", "rx"): (10, 10, 2.0), ("rfoot", "rx"): (10, -10, 2.0),
          ("lowerback", "rx"): (5, 4, 0.5), ("thorax", "ry"): (0, 8, 0.3),
          ("head", "ry"): (0, 15, 0.7), ("head", "rx"): (5, 8, 1.5),
          ("lhumerus", "rz"): (-45, 15, 0.0), ("rhumerus", "rz"): (45, 15, 0.0),
          ("lhumerus", "rx"): (0, 25, 3.1), ("rhumerus", "rx"): (0, 25, 0.0),
          ("lradius", "rx"): (45, 20, 0.4), ("rradius", "rx"): (45, 20, 2.0),
          ("rwrist", "ry"): (150, 35, 0.0), ("lwrist", "ry"): (-150, -35, 0.0)}


def _motion(skeleton: Skeleton) -> np.ndarray:
    """(FRAMES, n_dofs) the synthetic motion's values on the built-in skeleton (radians)."""
    values = np.tile(rest_values(skeleton), (FRAMES, 1))
    phase = 2.0 * np.pi * np.arange(FRAMES) / FRAMES
    root = skeleton.bones[0]
    base = int(skeleton.dof_start[0])
    for k, dof in enumerate(root.dofs):  # walk forward along +z at hip height, a little sway
        letter = dof.name.lower()
        values[:, base + k] = {"tx": 0.5 * np.sin(phase), "ty": 17.1 + 0.3 * np.cos(2 * phase),
                               "tz": 0.4 * np.arange(FRAMES), "ry": np.radians(10) * np.sin(phase),
                               }.get(letter, 0.0)
    for (name, letter), (mean, amplitude, shift) in SWINGS.items():
        bone = skeleton.bone(name)
        k = [d.name.lower() for d in bone.dofs].index(letter)
        degrees = mean + amplitude * np.sin(phase + shift)
        values[:, int(skeleton.dof_start[bone.index]) + k] = np.radians(degrees)
    return values


# The source's rest lies along +X, as LaFAN1's does: its up (+y) turned onto +x.
LYING = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def _frame_turns(skeleton: Skeleton) -> np.ndarray:
    """(n_bones, 3, 3) C per joint: the lying rest's turn, after a twist about the bone's own
    rest direction of 120 or 240 degrees (alternating down the tree; none on a bone with
    several children), so that the rest (all channels zero) is the body lying along +X and
    every joint's channels hold a rotation of about 120 degrees in every frame."""
    rest = forward_kinematics_batch(skeleton, rest_values(skeleton)[None])
    turns = np.empty((skeleton.n_bones, 3, 3))
    for bone in skeleton.bones:
        depth = len(skeleton.ancestors(bone.index))
        twist = np.eye(3)
        if len(bone.children) == 1 or not bone.children:
            end = (rest.start_world[0, bone.children[0]] if bone.children
                   else rest.end_world[0, bone.index])
            along = end - rest.start_world[0, bone.index]
            if np.linalg.norm(along) > 1e-9:
                angle = np.radians(120.0 * (1 + depth % 2))
                twist = rotation_exp(along / np.linalg.norm(along) * angle)
        turns[bone.index] = twist @ LYING.T
    return turns


def _half_turn_bvh(skeleton: Skeleton, values: np.ndarray, turns: np.ndarray) -> str:
    """The motion as BVH text, joint frames turned: with G the ASF bone's world rotation and
    C its turn, the joint's world rotation is G C, its channels (Z X Y) hold
    (G_p C_p)^T G C, and each OFFSET is the rest offset in the parent's turned frame (the
    root's OFFSET its rest start, lying)."""
    fk = forward_kinematics_batch(skeleton, values)
    rest = forward_kinematics_batch(skeleton, rest_values(skeleton)[None])
    start, end = rest.start_world[0], rest.end_world[0]
    lines = ["HIERARCHY"]
    order: list[int] = []

    def write(index: int, depth: int) -> None:
        bone = skeleton.bones[index]
        pad = "\t" * depth
        parent = bone.parent
        offset = (turns[index].T @ start[index] if parent < 0
                  else turns[parent].T @ (start[index] - start[parent]))
        lines.append(f"{pad}{'ROOT' if parent < 0 else 'JOINT'} {bone.name}")
        lines.append(pad + "{")
        lines.append(f"{pad}\tOFFSET " + " ".join(f"{v:.9f}" for v in offset))
        position = "Xposition Yposition Zposition " if parent < 0 else ""
        lines.append(f"{pad}\tCHANNELS {6 if parent < 0 else 3} {position}"
                     "Zrotation Xrotation Yrotation")
        order.append(index)
        for child in bone.children:
            write(child, depth + 1)
        if not bone.children:
            tip = turns[index].T @ (end[index] - start[index])
            lines.extend([f"{pad}\tEnd Site", pad + "\t{",
                          f"{pad}\t\tOFFSET " + " ".join(f"{v:.9f}" for v in tip), pad + "\t}"])
        lines.append(pad + "}")

    write(0, 0)
    world = fk.rotation_bone_to_world @ turns  # (F, n, 3, 3) G C
    lines += ["MOTION", f"Frames: {FRAMES}", f"Frame Time: {1.0 / FPS:.9f}"]
    for f in range(FRAMES):
        row: list[float] = list(fk.start_world[f, 0] - turns[0].T @ start[0])  # adds to OFFSET
        for index in order:
            parent = skeleton.bones[index].parent
            above = np.eye(3) if parent < 0 else world[f, parent]
            row += list(np.degrees(matrix_to_euler(above.T @ world[f, index], "zxy")))
        lines.append(" ".join(f"{v:.9f}" for v in row))
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def half_turns(tmp_path_factory) -> tuple[Skeleton, np.ndarray, Clip]:
    """The built-in skeleton, the synthetic motion's values on it, and that motion read back
    from its half-turn BVH."""
    skeleton = read_asf(asset_path("default.asf"))
    values = _motion(skeleton)
    path = Path(tmp_path_factory.mktemp("half_turns")) / "half_turns.bvh"
    path.write_text(_half_turn_bvh(skeleton, values, _frame_turns(skeleton)))
    return skeleton, values, Clip.open(path, bvh_positions="add")


def test_the_half_turn_bvh_is_the_motion_with_its_joints_turned(half_turns) -> None:
    """The BVH puts every joint where the ASF motion does, and its channels turn the joints
    by 90 degrees or more in every frame, as LaFAN1's do (the End Sites, joints without
    channels, aside; and the wrists, whose own twist in the motion, 115-185 degrees, takes
    up part of their frames' turn)."""
    skeleton, values, clip = half_turns
    asf = forward_kinematics_batch(skeleton, values)
    bvh = forward_kinematics_batch(clip.skeleton, clip.original)
    for bone in skeleton.bones:
        joint = clip.skeleton.index(bone.name)
        assert np.allclose(bvh.start_world[:, joint], asf.start_world[:, bone.index], atol=1e-6)
    world = bvh.rotation_bone_to_world
    angles = []
    for joint in clip.skeleton.bones:
        if joint.is_root or not joint.dofs or joint.name in ("lwrist", "rwrist"):
            continue
        local = np.swapaxes(world[:, joint.parent], -1, -2) @ world[:, joint.index]
        cosine = (np.trace(local, axis1=-2, axis2=-1) - 1.0) / 2.0
        angles.append(np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))))
    angles = np.array(angles)
    assert angles.min() > 90.0, angles.min()


def test_retarget_of_half_turn_joint_frames_keeps_the_limb_directions(half_turns) -> None:
    """Onto the built-in skeleton (joint limits): the limbs point as the source's, within half
    a degree on average and 2 at the 95th percentile, and no value lies outside a limit. (The
    carried half-turn twists, clamped, turned whole limbs: 54.7 degrees mean before the
    twist-free candidate; with it but without the hinge-aligned one, the knees and elbows bent
    in their twist-free planes: 0.87 mean, 5.8 p95.)"""
    skeleton, _, clip = half_turns
    done = retarget(clip, skeleton, params=RetargetParams(plants=False))
    assert done.limit_breaks == 0
    assert done.angle_mean_deg < 0.5, done.angle_mean_deg
    assert done.angle_p95_deg < 2.0, done.angle_p95_deg


def test_retarget_of_half_turn_joint_frames_is_coherent_between_frames(half_turns) -> None:
    """No mapped bone's local rotation jumps between two frames by more than 10 degrees over
    the motion's own largest jump for that bone (the ASF motion steps 0-6 degrees a frame):
    the wrists, wanted past their limits near 180 degrees, stay at one end of their range
    (a clamp in (-180, 180] flipped them between the ends, a half turn), and the twist-free
    candidate is not taken and dropped frame by frame."""
    skeleton, values, clip = half_turns
    done = retarget(clip, skeleton, params=RetargetParams(plants=False))
    out = rotation_jumps_deg(skeleton, forward_kinematics_batch(skeleton, done.clip.values))
    own = rotation_jumps_deg(skeleton, forward_kinematics_batch(skeleton, values))
    worst = {}
    for name in done.bone_map.pairs:
        index = skeleton.index(name)
        worst[name] = (float(out[:, index].max()), float(own[:, index].max()))
    over = {name: pair for name, pair in worst.items() if pair[0] > pair[1] + 10.0}
    assert not over, over


@pytest.mark.parametrize("name", ["bandai/dataset-1_walk_normal_001.bvh",
                                  "bandai/dataset-2_run_normal_001.bvh",
                                  "xia/neutral_01_000.bvh"])
def test_real_sources_onto_a_cmu_asf_do_not_flip_between_frames(wild, mocap, name: str) -> None:
    """The corpus's Bandai-Namco walk and run and a Xia walk onto CMU 02.asf: no mapped
    bone's rotation jumps over 90 degrees between two frames where its source's turns under
    30 (the Bandai-Namco wrist flipped 15 and 8 times, at c21467c), and at most 2 jumps
    exceed the source's by 15 degrees (16, 26 and 15 then: the wrists, the head, a femur
    switching candidate back and forth)."""
    source = Clip.open(wild.file(name))
    target = read_asf(mocap.file("02.asf"))
    done = retarget(source, target, params=RetargetParams(plants=False))
    out = rotation_jumps_deg(target, forward_kinematics_batch(target, done.clip.values))
    own = rotation_jumps_deg(source.skeleton,
                             forward_kinematics_batch(source.skeleton, source.original))
    flips, pops = [], []
    for t, s in done.bone_map.pairs.items():
        a, b = out[:, target.index(t)], own[:, source.skeleton.index(s)]
        flips += [(t, int(k)) for k in np.flatnonzero((a > 90.0) & (b < 30.0))]
        pops += [(t, int(k)) for k in np.flatnonzero(a > b + 15.0)]
    assert not flips, flips
    assert len(pops) <= 2, pops
