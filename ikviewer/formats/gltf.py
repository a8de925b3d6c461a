"""glTF 2.0 export (``.glb`` binary or ``.gltf`` with the buffer embedded), written with pygltflib.

What the file holds, for a `Motion` of any skeleton (ASF or BVH):

- one node per bone (BVH: per joint and End Site), in tree order, named as the bone. Its rest
  translation is the bone's ``offset`` and its rest rotation the identity (every bone's world
  rotation is the identity in the rest pose, see `ikviewer.model.skeleton`);
- a skin over those nodes, with inverse bind matrices from the rest pose, and one mesh node
  drawing each bone as a flat-shaded octahedron from its start to its end, skinned wholly to
  the bone's joint (so it moves rigidly with it);
- one animation, LINEAR, key k at time ``k * frame_time_s``: a rotation channel (unit
  quaternions, x y z w, signs kept continuous) per bone with rotation DOFs, the local rotation
  ``C M C^T``, and a translation channel (``offset + t``) per bone with translation DOFs.

glTF is Y-up and in metres. The export bakes both into the numbers: every length times
`metres_per_unit` (`gltf_metres_per_unit`: the ASF's unit, or a BVH's when its height reads
plainly as m, cm or mm; None keeps the file's units: `GLTFReport.metres_per_unit` says so), and a
skeleton whose up axis is x or z is turned so that it becomes +y (z-up: x y z -> x z -y; x-up:
x y z -> -y x z). A client's world joint positions then equal ``to_gltf(fk.start_world)``.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np

from ikviewer.errors import UsageError
from ikviewer.fileio import atomic_write_bytes
from ikviewer.kinematics.fk import fk_plan, forward_kinematics_batch
from ikviewer.model import Motion, Skeleton

GLTF_EXTENSIONS = (".glb", ".gltf")
# Rotation taking each possible source up axis (x, y, z) onto glTF's +y, as a (3, 3) matrix.
_UP_TO_Y = {
    0: np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),  # Rz(+90): x -> y
    1: np.eye(3),
    2: np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),  # Rx(-90): z -> y
}
_FLOAT, _USHORT = 5126, 5123  # glTF componentType codes
_ARRAY_BUFFER = 34962


class GLTFFrame(NamedTuple):
    """How ikviewer's world coordinates become the glTF file's.

    Attributes:
        rotation: (3, 3) from the skeleton's world axes to glTF's (source up axis -> +y).
        scale: glTF units (metres, or file units) per file length unit.
    """

    rotation: np.ndarray
    scale: float

    def points(self, points_world: np.ndarray) -> np.ndarray:
        """(..., 3) world points in file units -> the glTF file's coordinates."""
        return self.scale * np.asarray(points_world) @ self.rotation.T


def gltf_frame(up_axis: int = 1, metres_per_unit: float | None = None) -> GLTFFrame:
    """The `GLTFFrame` of a skeleton with up axis `up_axis` (0, 1, 2) and known units."""
    if up_axis not in _UP_TO_Y:
        raise UsageError(f"up axis must be 0, 1 or 2 (x, y, z), got {up_axis!r}")
    if metres_per_unit is not None and not (np.isfinite(metres_per_unit) and metres_per_unit > 0):
        raise UsageError(f"metres per unit must be a positive number, got {metres_per_unit!r}")
    return GLTFFrame(_UP_TO_Y[up_axis], 1.0 if metres_per_unit is None else metres_per_unit)


# BVH units a file is taken to be in when `ikviewer info` guesses them from the figure's height
# (a person 1.0-2.4 m tall): metres, centimetres and millimetres are plain; inches and CMU units
# are too close to each other to be sure, so they stay file units.
CONFIDENT_BVH_UNITS = (1.0, 0.01, 0.001)


def gltf_metres_per_unit(skeleton: Skeleton, values: np.ndarray | None = None,
                         height_units: float | None = None) -> float | None:
    """Metres per file length unit: the file's own (ASF ``:units length``), or for a BVH
    humanoid whose height reads plainly as metres, centimetres or millimetres
    (`ikviewer.formats.report.metres_of` over the figure of `values`, or the standing
    height `height_units` when the caller has measured it), else None."""
    if skeleton.units.metres_per_unit is not None or skeleton.source_format != "bvh":
        return skeleton.units.metres_per_unit
    from ikviewer.formats.report import metres_of
    from ikviewer.kinematics.figure import measure_figure
    from ikviewer.model.humanoid import humanoid_of

    height = measure_figure(skeleton, values).height_units if height_units is None \
        else height_units
    metres = metres_of(skeleton, height, humanoid_of(skeleton).is_humanoid)
    if metres.source == "guess" and metres.metres_per_unit in CONFIDENT_BVH_UNITS:
        return metres.metres_per_unit
    return None


def figure_up_axis(motion: Motion, up: str | None = None) -> int:
    """The clip's up axis index (1: y, 2: z), measured from its motion
    (`ikviewer.kinematics.figure`) unless `up` ("y" or "z") says."""
    from ikviewer.kinematics.figure import measure_figure

    return measure_figure(motion.skeleton, motion.frames, up=up).up_index


class GLTFReport(NamedTuple):
    """What `write_gltf` wrote.

    Attributes:
        path: the file written.
        n_joints: nodes in the skin (one per bone).
        n_frames: animation keys (0: rest pose only, no animation).
        fps: keys per second.
        metres_per_unit: the scale applied, or None when lengths stayed in file units.
        up_axis: the source's up axis (0, 1, 2) turned onto +y.
        n_rotation_channels: bones with a rotation channel.
        n_translation_channels: bones with a translation channel.
    """

    path: Path
    n_joints: int
    n_frames: int
    fps: float
    metres_per_unit: float | None
    up_axis: int
    n_rotation_channels: int
    n_translation_channels: int


def quaternions_xyzw(rotation: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions (x, y, z, w) of (..., 3, 3) rotation matrices, w >= 0.

    Shepperd's method: the largest of the four squared components is taken from the trace or
    a diagonal element, so the result is accurate for every rotation.
    """
    m = np.asarray(rotation, dtype=float)
    shape = m.shape[:-2]
    m = m.reshape(-1, 3, 3)
    t = np.trace(m, axis1=1, axis2=2)
    diag = np.stack([m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1)
    choice = np.argmax(np.concatenate([diag, t[:, None]], axis=1), axis=1)
    q = np.empty((m.shape[0], 4))
    for k in range(4):
        sel = choice == k
        if not sel.any():
            continue
        r = m[sel]
        if k == 3:
            w = np.sqrt(np.maximum(1.0 + t[sel], 0.0)) / 2.0
            q[sel] = np.stack([(r[:, 2, 1] - r[:, 1, 2]) / (4 * w),
                               (r[:, 0, 2] - r[:, 2, 0]) / (4 * w),
                               (r[:, 1, 0] - r[:, 0, 1]) / (4 * w), w], axis=1)
        else:
            i, j, m3 = k, (k + 1) % 3, (k + 2) % 3
            big = np.sqrt(np.maximum(1.0 + r[:, i, i] - r[:, j, j] - r[:, m3, m3], 0.0)) / 2.0
            out = np.empty((r.shape[0], 4))
            out[:, i] = big
            out[:, j] = (r[:, j, i] + r[:, i, j]) / (4 * big)
            out[:, m3] = (r[:, m3, i] + r[:, i, m3]) / (4 * big)
            out[:, 3] = (r[:, m3, j] - r[:, j, m3]) / (4 * big)
            q[sel] = out
    q[q[:, 3] < 0] *= -1.0
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q.reshape(shape + (4,))


def _continuous(quaternions: np.ndarray) -> np.ndarray:
    """(F, 4) the same rotations with each key's sign chosen nearest the previous key's, so a
    LINEAR (slerp) track never takes the long way round between two keys."""
    out = quaternions.copy()
    for k in range(1, out.shape[0]):
        if np.dot(out[k], out[k - 1]) < 0.0:
            out[k] *= -1.0
    return out


def _bone_mesh(start: np.ndarray, tail: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(24, 3) positions and normals of a flat-shaded octahedron from `start` along `tail`."""
    length = float(np.linalg.norm(tail))
    axis = tail / length
    helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    width = 0.1 * length
    ring = [start + 0.2 * tail + width * d for d in (u, v, -u, -v)]
    tip = start + tail
    triangles = []
    for k in range(4):
        a, b = ring[k], ring[(k + 1) % 4]
        triangles.append((start, b, a))
        triangles.append((a, b, tip))
    positions = np.array(triangles, dtype=float).reshape(-1, 3)
    normals = []
    for p0, p1, p2 in triangles:
        n = np.cross(p1 - p0, p2 - p0)
        normals += [n / np.linalg.norm(n)] * 3
    return positions, np.array(normals)


class _Blob:
    """The one binary buffer, with its views and accessors, built up piece by piece."""

    def __init__(self) -> None:
        import pygltflib

        self.gltf = pygltflib
        self.data = bytearray()
        self.views: list = []
        self.accessors: list = []

    def add(self, array: np.ndarray, kind: str, component: int = _FLOAT,
            target: int | None = None, bounds: bool = False) -> int:
        """Append `array` as one accessor of `kind` ("SCALAR", "VEC3", ...); its index."""
        g = self.gltf
        dtype = np.float32 if component == _FLOAT else np.uint16
        raw = np.ascontiguousarray(array, dtype=dtype)
        self.data += b"\0" * (-len(self.data) % 4)
        self.views.append(g.BufferView(buffer=0, byteOffset=len(self.data),
                                       byteLength=raw.nbytes, target=target))
        self.data += raw.tobytes()
        rows = raw.reshape(raw.shape[0], -1)
        accessor = g.Accessor(bufferView=len(self.views) - 1, componentType=component,
                              count=rows.shape[0], type=kind)
        if bounds:
            accessor.min = rows.min(axis=0).astype(float).tolist()
            accessor.max = rows.max(axis=0).astype(float).tolist()
        self.accessors.append(accessor)
        return len(self.accessors) - 1


def gltf_document(motion: Motion, frame: GLTFFrame, animate: bool = True):
    """The `pygltflib.GLTF2` of `motion` (see the module docstring); its buffer in memory.

    Args:
        motion: the clip (its skeleton's rest pose gives the nodes and the bind pose).
        frame: world axes and scale of the file (`gltf_frame`).
        animate: False writes the nodes, skin and mesh only (a rest pose).
    """
    import pygltflib as g

    skeleton = motion.skeleton
    n = skeleton.n_bones
    turn, scale = frame.rotation, frame.scale
    rest = forward_kinematics_batch(skeleton, np.zeros((1, skeleton.n_dofs)))
    start_rest = frame.points(rest.start_world[0])  # world rotations are all I at rest
    blob = _Blob()
    nodes = []
    for bone in skeleton.bones:
        nodes.append(g.Node(name=bone.name, children=list(bone.children),
                            translation=(scale * turn @ bone.offset).tolist()))
    positions, normals, joints = _skin_geometry(skeleton, frame, start_rest)
    inverse_bind = np.tile(np.eye(4), (n, 1, 1))
    inverse_bind[:, :3, 3] = -start_rest
    ibm = blob.add(inverse_bind.transpose(0, 2, 1).reshape(n, 16), "MAT4")  # column-major
    attributes = g.Attributes(
        POSITION=blob.add(positions, "VEC3", target=_ARRAY_BUFFER, bounds=True),
        NORMAL=blob.add(normals, "VEC3", target=_ARRAY_BUFFER),
        JOINTS_0=blob.add(np.pad(joints[:, None], ((0, 0), (0, 3))), "VEC4", _USHORT,
                          target=_ARRAY_BUFFER),
        WEIGHTS_0=blob.add(np.tile([1.0, 0.0, 0.0, 0.0], (joints.size, 1)), "VEC4",
                           target=_ARRAY_BUFFER),
    )
    mesh = g.Mesh(name=f"{skeleton.name}_bones", primitives=[g.Primitive(attributes=attributes)])
    nodes.append(g.Node(name=f"{skeleton.name}_bones", mesh=0, skin=0))
    document = g.GLTF2(
        asset=g.Asset(generator="ikviewer", version="2.0"),
        scene=0, scenes=[g.Scene(nodes=[0, n])], nodes=nodes, meshes=[mesh],
        skins=[g.Skin(name=skeleton.name, joints=list(range(n)), skeleton=0,
                      inverseBindMatrices=ibm)],
    )
    if animate and motion.n_frames > 0:
        document.animations = [_animation(motion, frame, blob)]
    document.accessors, document.bufferViews = blob.accessors, blob.views
    document.buffers = [g.Buffer(byteLength=len(blob.data))]
    document.set_binary_blob(bytes(blob.data))
    return document


def _skin_geometry(skeleton: Skeleton, frame: GLTFFrame,
                   start_rest: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions, normals (bind pose, file coordinates) and the joint of every vertex."""
    tails = np.array([frame.scale * frame.rotation @ b.tail for b in skeleton.bones])
    lengths = np.linalg.norm(tails, axis=1)
    drawn = np.nonzero(lengths > 0)[0]
    if drawn.size == 0:  # no bone has a length: a small marker at every joint instead
        extent = float(np.ptp(start_rest, axis=0).max()) if skeleton.n_bones > 1 else 0.0
        size = 0.05 * extent if extent > 0 else 0.05 * frame.scale
        tails = np.tile([0.0, size, 0.0], (skeleton.n_bones, 1))
        drawn = np.arange(skeleton.n_bones)
    parts = [_bone_mesh(start_rest[i], tails[i]) for i in drawn]
    positions = np.concatenate([p for p, _ in parts])
    normals = np.concatenate([q for _, q in parts])
    joints = np.repeat(drawn, parts[0][0].shape[0]).astype(np.uint16)
    return positions, normals, joints


def _animation(motion: Motion, frame: GLTFFrame, blob: _Blob):
    """One LINEAR animation: a rotation channel per rotating bone, translation per moving one."""
    import pygltflib as g

    skeleton = motion.skeleton
    local = fk_plan(skeleton).local_transforms(motion.frames)  # (F, n, 4, 4) to parent
    turn = frame.rotation
    times = np.arange(motion.n_frames, dtype=float) * motion.frame_time_s
    time_accessor = blob.add(times, "SCALAR", bounds=True)
    samplers, channels = [], []
    n_rotations = n_translations = 0
    for bone in skeleton.bones:
        kinds = []
        if any(d.is_rotation for d in bone.dofs):
            rotation = turn @ local[:, bone.index, :3, :3] @ turn.T
            kinds.append(("rotation", _continuous(quaternions_xyzw(rotation)), "VEC4"))
            n_rotations += 1
        if any(not d.is_rotation for d in bone.dofs):
            translation = frame.scale * local[:, bone.index, :3, 3] @ turn.T
            kinds.append(("translation", translation, "VEC3"))
            n_translations += 1
        for path, values, kind in kinds:
            samplers.append(g.AnimationSampler(input=time_accessor, interpolation="LINEAR",
                                               output=blob.add(values, kind)))
            channels.append(g.AnimationChannel(
                sampler=len(samplers) - 1,
                target=g.AnimationChannelTarget(node=bone.index, path=path)))
    animation = g.Animation(name=skeleton.name, samplers=samplers, channels=channels)
    animation.extras = {"rotation_channels": n_rotations, "translation_channels": n_translations}
    return animation


def gltf_bytes(document, path: Path) -> bytes:
    """The file content for `path`: a GLB, or glTF JSON with the buffer as a data URI."""
    import pygltflib as g

    if path.suffix.lower() == ".glb":
        return b"".join(document.save_to_bytes())
    document.convert_buffers(g.BufferFormat.DATAURI)
    return document.to_json(separators=(",", ":")).encode("utf-8")


def write_gltf(path: str | Path, motion: Motion, up_axis: int = 1,
               metres_per_unit: float | None = None, protect: tuple[str | Path, ...] = (),
               animate: bool = True) -> GLTFReport:
    """Write `motion` as ``.glb`` or ``.gltf``, atomically (see the module docstring).

    Args:
        path: the output, ``.glb`` or ``.gltf``.
        motion: the clip; with no frames the file holds the rest pose only.
        up_axis: the skeleton's up axis (0, 1, 2 for x, y, z), turned onto glTF's +y.
        metres_per_unit: metres per file length unit, or None to keep file units.
        protect: paths that must not be overwritten (the inputs).
        animate: False writes the rest pose only (no animation).

    Raises:
        UsageError: another extension, a bad destination (see `check_destination`), a motion
            with NaN or infinite values.
    """
    path = Path(path)
    if path.suffix.lower() not in GLTF_EXTENSIONS:
        raise UsageError(f"{path}: a glTF file ends in .glb or .gltf")
    if not np.isfinite(motion.frames).all():
        raise UsageError("the motion holds NaN or infinite values; glTF cannot store them")
    frame = gltf_frame(up_axis, metres_per_unit)
    document = gltf_document(motion, frame, animate)
    try:
        atomic_write_bytes(path, gltf_bytes(document, path), protect)
    except OSError as exc:
        raise UsageError(f"cannot write {path}: {exc.strerror or exc}") from None
    extras = document.animations[0].extras if document.animations else {}
    return GLTFReport(path=path, n_joints=motion.skeleton.n_bones,
                      n_frames=motion.n_frames if document.animations else 0,
                      fps=1.0 / motion.frame_time_s, metres_per_unit=metres_per_unit,
                      up_axis=up_axis,
                      n_rotation_channels=int(extras.get("rotation_channels", 0)),
                      n_translation_channels=int(extras.get("translation_channels", 0)))
