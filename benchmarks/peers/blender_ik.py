"""Blender's legacy IK solver on a BVH chain, timed inside Blender, for the chain benchmark.

Two halves in one file:

* **host** (plain Python): `solve_in_blender` writes the problem as JSON, runs
  ``blender -b --factory-startup --python blender_ik.py -- IN.json OUT.json`` and returns what
  Blender measured. `local_rotations` and `values_from_world_rotations` convert between
  ikviewer's values and Blender's pose, so the solutions are checked with ikviewer's FK.
* **inside Blender** (``bpy``, ``mathutils`` and the standard library only): import the BVH
  with settings that change no axis (``global_scale=1, axis_forward='Y', axis_up='Z',
  rotate_mode='NATIVE'``; Debian's Blender 3.4 importer calls ``open(path, 'rU')``, which
  Python 3.11 refuses, so the importer's ``open`` is wrapped to drop the ``U``), drop the
  imported animation, and put an IK constraint (``pose.ik_solver = 'LEGACY'``, the constraint's
  default 500 iterations, position only, ``use_tail``) on the end bone with the target on an
  empty. Each solve sets the empty to a target and times ``view_layer.update()`` (the depsgraph
  evaluates the armature, IK included) from the start pose (the rest pose or a given one: the
  constraint solves from the pose's own values at every evaluation and keeps nothing between
  them), best of ``repeats`` runs; the same with the constraint muted gives the evaluation's
  cost without IK.

Blender's bones: the pose matrix of bone i (armature space) is ``G_i @ M_i`` where ``G_i`` is
the BVH joint's world rotation (ikviewer's) and ``M_i`` the bone's rest matrix (its rest pose
has every joint frame world-aligned), so ``G_i = pose_matrix @ M_i^-1``; a pose is set through
``matrix_basis = M_i^-1 @ R_i @ M_i`` (``R_i`` the joint's local rotation) and, for the root,
the location ``M_root^T t``. Blender computes in single precision: its FK agrees with ours to
about 1e-5 file units.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve()


# ------------------------------------------------------------------------------------ host --

def blender_executable() -> str | None:
    """Path of the ``blender`` command, or None."""
    return shutil.which("blender")


def blender_version() -> str:
    """First line of ``blender --version``."""
    out = subprocess.run([blender_executable() or "blender", "--version"], capture_output=True,
                         text=True, timeout=120)
    return out.stdout.splitlines()[0].strip() if out.stdout else "?"


def local_rotations(skeleton, values):  # -> dict[str, list[list[float]]], list[float]
    """Per joint (bones with DOFs), its local rotation R_i = G_parent^T G_i as nested lists,
    and the root translation, for Blender's pose (see the module docstring)."""
    import numpy as np

    from ikviewer.kinematics.fk import forward_kinematics

    fk = forward_kinematics(skeleton, values)
    rotations = {}
    for bone in skeleton.bones:
        if not bone.dofs:
            continue
        parent = fk.rotation_bone_to_world[bone.parent] if bone.parent >= 0 else np.eye(3)
        rotations[bone.name] = (parent.T @ fk.rotation_bone_to_world[bone.index]).tolist()
    root = skeleton.root
    translation = np.zeros(3)
    for k, dof in enumerate(root.dofs):
        if not dof.is_rotation:
            translation[dof.axis] = values[int(skeleton.dof_start[0]) + k]
    return rotations, translation.tolist()


def values_from_world_rotations(skeleton, base_values, world_rotations: dict, bones):
    """ikviewer values: `base_values` with the rotation DOFs of `bones` (names, parents
    first) set from Blender's world joint rotations G (3x3 nested lists by bone name)."""
    import numpy as np

    from ikviewer.kinematics.fk import forward_kinematics
    from ikviewer.kinematics.rotations import matrix_to_euler

    values = np.array(base_values, dtype=float)
    fk = forward_kinematics(skeleton, values)
    world = {name: np.array(m, dtype=float) for name, m in world_rotations.items()}
    for name in bones:
        bone = skeleton.bone(name)
        parent_name = skeleton.bones[bone.parent].name
        parent = world.get(parent_name, fk.rotation_bone_to_world[bone.parent])
        local = bone.axis_rotation.T @ parent.T @ world[name] @ bone.axis_rotation
        angles = matrix_to_euler(local, bone.rotation_order)
        base = int(skeleton.dof_start[bone.index])
        for k, dof in enumerate(bone.dofs):
            if dof.is_rotation:
                values[base + k] = angles[bone.rotation_order.index(dof.value[1])]
    return values


def solve_in_blender(bvh_path: str | Path, end_bone: str, chain_count: int,
                     targets: list, check_poses: list, starts: list | None = None,
                     repeats: int = 3, timeout: float = 600.0) -> dict:
    """Run the IK in Blender; returns the JSON it wrote.

    Args:
        bvh_path: the BVH file.
        end_bone: the bone carrying the IK constraint (its tail is the effector).
        chain_count: bones in the IK chain, the end bone included.
        targets: [[x, y, z], ...] world targets, file units.
        check_poses: [(rotations, root translation), ...] from `local_rotations`: Blender
            returns its joint positions for each (the FK equivalence check).
        starts: None (every solve from the rest pose) or one such pose per target, the pose
            the IK starts from.
        repeats: each solve is timed this many times (fastest kept).

    Returns:
        {"version", "matrix_world", "check_heads": [{bone: [x, y, z]}], "solves":
        [{"seconds", "seconds_no_ik", "effector", "world_rotations": {bone: 3x3}}]}
    """
    with tempfile.TemporaryDirectory() as tmp:
        problem = Path(tmp) / "problem.json"
        answer = Path(tmp) / "answer.json"
        problem.write_text(json.dumps({
            "bvh": str(bvh_path), "end_bone": end_bone, "chain_count": chain_count,
            "targets": targets, "check_poses": check_poses, "starts": starts,
            "repeats": repeats}))
        cmd = [blender_executable() or "blender", "-b", "--factory-startup", "--python",
               str(HERE), "--", str(problem), str(answer)]
        run = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        if run.returncode != 0 or not answer.is_file():
            raise RuntimeError(f"blender failed ({run.returncode}):\n{run.stdout[-2000:]}\n"
                               f"{run.stderr[-2000:]}")
        return json.loads(answer.read_text())


# ---------------------------------------------------------------------------- in Blender --

def _import_bvh(path: str):
    import builtins

    import bpy
    from io_anim_bvh import import_bvh

    def open_without_u(file, mode="r", *args, **kwargs):
        return builtins.open(file, mode.replace("U", ""), *args, **kwargs)

    import_bvh.open = open_without_u  # the importer's module-level name; 'rU' fails on 3.11
    bpy.ops.import_anim.bvh(filepath=path, global_scale=1, axis_forward="Y", axis_up="Z",
                            rotate_mode="NATIVE", use_fps_scale=False)
    armature = bpy.context.view_layer.objects.active
    armature.animation_data_clear()
    return armature


def _run_in_blender(problem_path: str, answer_path: str) -> None:
    import time

    import bpy
    from mathutils import Matrix, Vector

    problem = json.loads(Path(problem_path).read_text())
    for ob in list(bpy.data.objects):
        bpy.data.objects.remove(ob)
    armature = _import_bvh(problem["bvh"])
    pose = armature.pose
    view_layer = bpy.context.view_layer
    rest = {b.name: b.matrix_local.to_3x3() for b in armature.data.bones}
    root = armature.data.bones[0]

    def set_pose(rotations: dict, translation) -> None:
        for pb in pose.bones:
            basis = Matrix.Identity(4)
            if pb.name in rotations:
                m = rest[pb.name]
                basis = (m.inverted() @ Matrix(rotations[pb.name]) @ m).to_4x4()
            if pb.name == root.name:
                basis.translation = rest[root.name].transposed() @ Vector(translation)
            pb.matrix_basis = basis

    check_heads = []
    for rotations, translation in problem["check_poses"]:
        set_pose(rotations, translation)
        view_layer.update()
        check_heads.append({pb.name: list(armature.matrix_world @ pb.head) for pb in pose.bones})

    set_pose({}, [0.0, 0.0, 0.0])
    target = bpy.data.objects.new("ik_target", None)
    bpy.context.scene.collection.objects.link(target)
    pose.ik_solver = "LEGACY"
    end = pose.bones[problem["end_bone"]]
    constraint = end.constraints.new("IK")
    constraint.target = target
    constraint.chain_count = problem["chain_count"]
    constraint.use_tail = True
    constraint.use_rotation = False
    chain = [end]
    while len(chain) < problem["chain_count"]:
        chain.append(chain[-1].parent)
    view_layer.update()

    def timed(location) -> float:
        best = float("inf")
        for _ in range(problem["repeats"]):
            target.location = (0.0, 0.0, -1e3)  # somewhere else, so the update has work to do
            view_layer.update()
            target.location = location
            t0 = time.perf_counter()
            view_layer.update()
            best = min(best, time.perf_counter() - t0)
        return best

    solves = []
    starts = problem["starts"] or [({}, [0.0, 0.0, 0.0])] * len(problem["targets"])
    for location, (rotations, translation) in zip(problem["targets"], starts, strict=True):
        set_pose(rotations, translation)
        constraint.mute = True
        seconds_no_ik = timed(location)
        constraint.mute = False
        seconds = timed(location)
        world = armature.matrix_world
        rotations = {pb.name: [list(r) for r in (world.to_3x3() @ pb.matrix.to_3x3()
                                                 @ rest[pb.name].inverted())]
                     for pb in chain}
        solves.append({"seconds": seconds, "seconds_no_ik": seconds_no_ik,
                       "effector": list(world @ end.tail), "world_rotations": rotations})
    Path(answer_path).write_text(json.dumps({
        "version": bpy.app.version_string,
        "matrix_world": [list(r) for r in armature.matrix_world],
        "check_heads": check_heads, "solves": solves}))


if __name__ == "__main__" and "bpy" in sys.modules:
    arguments = sys.argv[sys.argv.index("--") + 1:]
    _run_in_blender(arguments[0], arguments[1])
