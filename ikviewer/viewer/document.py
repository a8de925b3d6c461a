"""The document being edited: the loaded file, the pose, the IK chain and the target (numpy)."""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ikviewer.errors import PoseError
from ikviewer.formats import Loaded, load, pose_for_frame
from ikviewer.formats.clips import Clip
from ikviewer.ik.chain import Chain, build_chain
from ikviewer.kinematics.figure import (
    Figure,
    UpAxis,
    body_points,
    followed_bone,
    measure_figure,
)
from ikviewer.kinematics.fk import FKResult, forward_kinematics, forward_kinematics_batch
from ikviewer.model.skeleton import Skeleton
from ikviewer.resources import default_motion_path, default_skeleton_path
from ikviewer.viewer.lengths import metres_per_unit, remember_metres_per_unit

log = logging.getLogger(__name__)

FALLBACK_CHAIN_BONES = 4
MAX_COORDINATE = 1e12  # largest |target coordinate| (file units), as `ikviewer solve` allows

# Normalised names (lower case, namespace prefix and separators removed), best first.
_END_NAMES = ("rhand", "righthand", "handr", "rwrist", "rightwrist", "wristr", "rightforearm")
_START_NAMES = (
    "rclavicle", "rightclavicle", "clavicler", "rcollar", "rightcollar", "collarr",
    "rightshoulder", "rshoulder", "shoulderr", "rshldr", "rhumerus", "rightarm",
    "rightupperarm", "upperarmr",
)


def _normalise(name: str) -> str:
    """Lower case, without a namespace prefix ("mixamorig:") and without separators."""
    return re.sub(r"[^a-z0-9]", "", name.rsplit(":", 1)[-1].lower())


def _longest_path_chain(skeleton: Skeleton) -> tuple[str, str]:
    """The last few bones (with DOFs) of the longest root-to-leaf path."""
    best_leaf, best_length = 0, -1.0
    for bone in skeleton.bones:
        if bone.children:
            continue
        length = sum(skeleton.bones[i].length for i in skeleton.ancestors(bone.index))
        if length > best_length:
            best_leaf, best_length = bone.index, length
    path = skeleton.ancestors(best_leaf)  # leaf first
    with_dofs = [i for i in path if skeleton.bones[i].dofs and i != 0]
    if not with_dofs:
        with_dofs = [i for i in path if skeleton.bones[i].dofs] or [path[-1]]
    start = with_dofs[min(FALLBACK_CHAIN_BONES, len(with_dofs)) - 1]
    return skeleton.bones[start].name, skeleton.bones[best_leaf].name


def default_chain_names(skeleton: Skeleton) -> tuple[str, str]:
    """A sensible (start, end) for the viewer: the right arm, else the longest limb's end.

    CMU/ASF names (rclavicle .. rhand) and BVH-style names (RightCollar/RightShoulder ..
    RightHand, any namespace prefix such as "mixamorig:", any case) are recognised; the
    start must be an ancestor of the end. Otherwise the last few moving bones of the
    longest root-to-leaf path.
    """
    by_norm: dict[str, int] = {}
    for bone in skeleton.bones:
        by_norm.setdefault(_normalise(bone.name), bone.index)
    for end_name in _END_NAMES:
        end = by_norm.get(end_name)
        if end is None:
            continue
        ancestors = set(skeleton.ancestors(end)[1:])
        for start_name in _START_NAMES:
            start = by_norm.get(start_name)
            if start is not None and start in ancestors and skeleton.bones[start].dofs:
                return skeleton.bones[start].name, skeleton.bones[end].name
    return _longest_path_chain(skeleton)


def length_unit_label(skeleton: Skeleton) -> str:
    """How distances are shown, e.g. "file units (1 unit = 0.0564 m)", or for a BVH whose
    height reads plainly as centimetres "file units (1 unit = 0.01 m, from its height)"."""
    metres = metres_per_unit(skeleton)
    if metres is None:
        return "file units"
    how = "" if skeleton.units.metres_per_unit is not None else ", from its height"
    return f"file units (1 unit = {metres:.4g} m{how})"


def _clip_fk(loaded: Loaded, values: np.ndarray) -> FKResult:
    """FK of every frame of the loaded motion, or of the pose `values` as one frame (F, n, 3)."""
    if loaded.motion is not None and loaded.motion.n_frames:
        return forward_kinematics_batch(loaded.skeleton, loaded.motion.frames)
    return forward_kinematics_batch(loaded.skeleton, np.asarray(values, dtype=float)[None, :])


def _lowest(fk: FKResult, up_axis: str) -> float:
    """The lowest point of the body (`body_points`: a root left at the origin under walking
    hips is no floor) of `fk` along `up_axis` (file units; 0 without finite points)."""
    k = UpAxis.parse(up_axis).index
    heights = body_points(fk)[..., k].ravel()
    heights = heights[np.isfinite(heights)]
    return float(heights.min()) if heights.size else 0.0


def ground_height(loaded: Loaded, values: np.ndarray, up_axis: str = "y") -> float:
    """The floor's height along `up_axis` ("y" or "z"), file units: the lowest bone point over
    every frame of the loaded motion (the ground the subject moves on), or of the pose
    `values` without a motion."""
    return _lowest(_clip_fk(loaded, values), up_axis)


def _check_point(values: object, what: str) -> np.ndarray:
    """Three finite numbers, none larger than `MAX_COORDINATE`, or PoseError naming `what`."""
    try:
        point = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError, OverflowError):
        raise PoseError(f"{what} must be three finite numbers, got {values!r}") from None
    if point.shape != (3,) or not np.all(np.isfinite(point)):
        raise PoseError(f"{what} must be three finite numbers, got {values!r}")
    too_big = np.abs(point) > MAX_COORDINATE
    if too_big.any():
        value = float(point[np.argmax(too_big)])
        raise PoseError(f"{what}: {value:g} is out of range "
                        f"(at most {MAX_COORDINATE:g} file units)")
    return point


@dataclass
class Document:
    """The model-side state both the window and ``ikviewer render`` work on.

    Attributes:
        loaded: the opened file (skeleton, motion or None, path, motion_path).
        values: (n_dofs,) the pose being edited (radians / file length units).
        frame: the motion frame the pose came from (AMC frame number or BVH row), or None.
        chain: the IK chain.
        target_world: (3,) the target, world coordinates, file length units.
        floor_y: the ground's height ALONG THE UP AXIS (`up_axis`: y or z), file units
            (None: `ground_height` of the loaded file along it); it stays put while the pose
            is edited.
        clip: the opened motion as a clip (None without one).
        up: "y" or "z" as given by ``view --up``, or None: measured from the motion
            (`ikviewer.kinematics.figure`); plant detection and floors use it. Set it when
            the document is made (`Document.open(up=...)`): `figure` is measured then.
        figure: the figure measured at opening (its `up_axis` is the viewer's world up:
            camera orbit, grid, shadows, floor markers).
        followed_bone: the bone whose start the camera follows from frame to frame (the
            root, or the hips a root left at the origin carries: `followed_bone`).
    """

    loaded: Loaded
    values: np.ndarray
    frame: int | None
    chain: Chain
    target_world: np.ndarray
    floor_y: float | None = None
    clip: Clip | None = None
    up: str | None = None
    figure: Figure = field(init=False)
    followed_bone: int = field(init=False)
    _initial_values: np.ndarray = field(init=False, repr=False)
    _fk_cache: tuple[bytes, FKResult] | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        self.values = np.array(self.values, dtype=float)
        self.target_world = _check_point(self.target_world, "the target")
        self._initial_values = self.values.copy()
        fk = _clip_fk(self.loaded, self.values)
        self.figure = measure_figure(self.skeleton, up=self.up, fk=fk)
        # (the figure of the whole motion, as convert's glTF measures it)
        remember_metres_per_unit(self.skeleton, height_units=self.figure.height_units)
        self.followed_bone = followed_bone(self.skeleton, fk)
        if self.floor_y is None:
            self.floor_y = _lowest(fk, self.figure.up_axis)
        if self.clip is None:
            self.clip = clip_of(self.loaded, self.values)
        if self.frame is not None and self.clip.has_frame(self.frame):
            row = self.clip.index(self.frame)
            self._initial_values = self.clip.original[row].copy()
            self.clip.values[row] = self.values

    @property
    def row(self) -> int:
        """The clip row shown and edited (0 without a motion)."""
        if self.frame is None or not self.clip.has_frame(self.frame):
            return 0
        return self.clip.index(self.frame)

    def go_to_row(self, row: int) -> None:
        """Show clip row `row`: the current pose is kept in the clip first (edits to a frame
        are never lost), then the row's edited values become the pose."""
        self.store()
        row = int(np.clip(row, 0, self.clip.n_frames - 1))
        self.frame = int(self.clip.frame_numbers[row]) if self.loaded.motion is not None else None
        self.values = self.clip.values[row].copy()
        self._initial_values = self.clip.original[row].copy()

    def store(self) -> None:
        """Write the pose into the clip at the current row."""
        self.clip.values[self.row] = self.values

    @property
    def up_axis(self) -> str:
        """The world's up axis, "y" or "z": ``--up`` when given, else measured (`figure`)."""
        return self.figure.up_axis

    @property
    def skeleton(self) -> Skeleton:
        """The loaded skeleton."""
        return self.loaded.skeleton

    @staticmethod
    def open(
        file: str | Path | None = None,
        motion: str | Path | None = None,
        frame: int | None = None,
        start: str | None = None,
        end: str | None = None,
        target: object | None = None,
        bvh_positions: str = "auto",
        keep_complete_frames: bool = False,
        up: str | None = None,
    ) -> Document:
        """Load a file (None: the built-in skeleton and its rest-pose AMC) and set it up.

        Args:
            file: ASF or BVH path; None for the built-in skeleton.
            motion: AMC for an ASF (ignored with the built-in skeleton only if None).
            frame: motion frame (AMC frame number / BVH row from 1); None: the first.
            start: chain start bone; None: `default_chain_names`.
            end: chain end bone; None: `default_chain_names`.
            target: (3,) target in file units; None: on the end effector, so that the file
                shows exactly its own pose until the user moves the ball.
            bvh_positions: "add", "replace" or "auto" for a BVH file (see `load`); the one
                used is ``skeleton.metadata["bvh_positions"]``.
            keep_complete_frames: a motion cut short opens with its complete frames (see
                `load`; ``loaded.warning`` says which) instead of raising.
            up: "y" or "z" (``--up``), or None to measure the up axis from the motion.

        Raises:
            IKViewerError: SkeletonFormatError, PoseError, ChainError, UsageError.
        """
        if file is None:
            file = default_skeleton_path()
            if motion is None:
                motion = default_motion_path()
        loaded = load(file, motion, bvh_positions=bvh_positions,
                      keep_complete_frames=keep_complete_frames)
        pose = pose_for_frame(loaded, frame)
        if frame is None and loaded.motion is not None and loaded.motion.n_frames:
            frame = 1 if loaded.skeleton.source_format == "bvh" else int(
                loaded.motion.frame_numbers[0]
            )
        skeleton = loaded.skeleton
        default_start, default_end = default_chain_names(skeleton)
        chain = build_chain(skeleton, start or default_start, end or default_end)
        if target is None:
            target_world = forward_kinematics(skeleton, pose.values).end_world[chain.end].copy()
        else:
            target_world = _check_point(target, "--target")
        up = None if up is None else UpAxis.parse(up).value
        return Document(loaded, pose.values.copy(), frame, chain, target_world, up=up)

    def fk(self) -> FKResult:
        """Forward kinematics of `values` (recomputed only when the values change)."""
        key = self.values.tobytes()
        if self._fk_cache is None or self._fk_cache[0] != key:
            self._fk_cache = (key, forward_kinematics(self.skeleton, self.values))
        return self._fk_cache[1]

    def effector_world(self) -> np.ndarray:
        """(3,) the end effector: the tip of the chain's end bone."""
        return self.fk().end_world[self.chain.end].copy()

    def set_chain(self, start: str, end: str) -> None:
        """Use the chain from `start` to `end`; on ChainError nothing changes."""
        self.chain = build_chain(self.skeleton, start, end)

    def set_target(self, target_world: object) -> None:
        """Move the target (three finite numbers; PoseError otherwise)."""
        self.target_world = _check_point(target_world, "the target")

    def reset_pose(self) -> None:
        """Back to the pose as loaded (the motion frame, or the rest pose)."""
        self.values = self._initial_values.copy()
        self.store()


def clip_of(loaded: Loaded, values: np.ndarray) -> Clip:
    """The editable clip of a loaded file: its motion (an AMC keeps its header for the whole-
    clip save), or one frame of `values` for a skeleton without a motion."""
    from ikviewer.formats.clips import ClipSource

    motion = loaded.motion
    skeleton = loaded.skeleton
    if motion is None or motion.n_frames == 0:
        return Clip(skeleton, np.asarray(values, dtype=float)[None, :], np.array([1]))
    if loaded.motion_path is not None:
        from ikviewer.formats._text import read_text
        from ikviewer.formats.amc import amc_header

        header = amc_header(read_text(loaded.motion_path))
        source = ClipSource(Path(loaded.path), Path(loaded.motion_path), header)
    else:
        source = ClipSource(Path(loaded.path))
    numbers = (np.arange(1, motion.n_frames + 1) if skeleton.source_format == "bvh"
               else motion.frame_numbers)
    return Clip(skeleton, motion.frames, numbers, motion.frame_time_s, source)

