"""Runs inside Blender (``blender -b --factory-startup --python tests/blender_bvh.py -- JOBS``).

JOBS is a JSON file: a list of ``{"import": IN.bvh, "json": OUT.json}`` (import with no axis
change and write every bone's world head and tail per frame, frame k = BVH row k; an optional
``"max_frames": N`` writes only the first N frames) and
``{"import": IN.bvh, "export": OUT.bvh}`` (import, then write it back with Blender's own BVH
exporter). Used by tests/blender.py; never imported by the test suite itself.
"""

import builtins
import json
import sys

import bpy
import io_anim_bvh.import_bvh as import_bvh


def _open(path, mode="r", *args, **kwargs):
    """Blender 3.4's importer opens with mode 'rU', which Python 3.11 refuses."""
    return builtins.open(path, mode.replace("U", ""), *args, **kwargs)


import_bvh.open = _open


def load(path):
    """Import a BVH file into an empty scene; returns (armature object, number of frames)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_anim.bvh(filepath=path, global_scale=1.0, axis_forward="Y", axis_up="Z",
                            rotate_mode="NATIVE", use_fps_scale=False, frame_start=1)
    armature = bpy.context.view_layer.objects.active
    with open(path) as text:  # the BVH's own count (an action's range is 1..2 for one frame)
        n_frames = next(int(line.split(":")[1]) for line in text
                        if line.strip().lower().startswith("frames:"))
    return armature, n_frames


def positions(armature, n_frames):
    """{"heads": {bone: [[x, y, z] per frame]}, "tails": {...}} in world coordinates."""
    scene = bpy.context.scene
    heads = {b.name: [] for b in armature.pose.bones}
    tails = {b.name: [] for b in armature.pose.bones}
    for frame in range(1, n_frames + 1):
        scene.frame_set(frame)
        world = armature.matrix_world
        for bone in armature.pose.bones:
            heads[bone.name].append(list(world @ bone.head))
            tails[bone.name].append(list(world @ bone.tail))
    return {"heads": heads, "tails": tails, "frames": n_frames}


def main():
    with open(sys.argv[sys.argv.index("--") + 1]) as handle:
        jobs = json.load(handle)
    for job in jobs:
        armature, n_frames = load(job["import"])
        if "json" in job:
            count = min(n_frames, int(job.get("max_frames", n_frames)))
            with open(job["json"], "w") as out:
                json.dump(positions(armature, count), out)
        if "export" in job:
            bpy.ops.export_anim.bvh(filepath=job["export"], frame_start=1, frame_end=n_frames,
                                    global_scale=1.0, rotate_mode="NATIVE",
                                    root_transform_only=False)


main()
