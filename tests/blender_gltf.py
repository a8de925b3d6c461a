"""Runs inside Blender (``blender -b --factory-startup --python tests/blender_gltf.py -- JOBS``).

JOBS is a JSON file: a list of ``{"import": IN.glb, "json": OUT.json, "frames": N, "fps": F}``.
Each job imports the glTF file with Blender's own importer into an empty scene (its frame
rate set to the file's: the importer puts key k, at time k / fps, on frame k) and writes every
pose bone's world head per frame, turned back to glTF axes (Blender is Z-up: glTF (x, y, z)
is Blender (x, -z, y)). Used by tests/test_gltf.py; never imported by the test suite itself.
"""

import json
import sys

import bpy
import numpy

# Blender 3.4's glTF importer still uses ``np.bool``, which numpy 1.24 (Debian 12's) removed.
if not hasattr(numpy, "bool"):
    numpy.bool = bool


def main():
    with open(sys.argv[sys.argv.index("--") + 1]) as handle:
        jobs = json.load(handle)
    for job in jobs:
        bpy.ops.wm.read_factory_settings(use_empty=True)
        scene = bpy.context.scene
        scene.render.fps, scene.render.fps_base = int(round(float(job["fps"]))), 1.0
        bpy.ops.import_scene.gltf(filepath=job["import"])
        armature = next(o for o in scene.objects if o.type == "ARMATURE")
        heads = {b.name: [] for b in armature.pose.bones}
        for k in range(int(job["frames"])):
            scene.frame_set(k)
            world = armature.matrix_world
            for bone in armature.pose.bones:
                x, y, z = world @ bone.head
                heads[bone.name].append([x, z, -y])
        with open(job["json"], "w") as out:
            json.dump({"heads": heads, "frames": int(job["frames"])}, out)


main()
