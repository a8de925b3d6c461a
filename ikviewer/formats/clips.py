"""An editable motion clip: (F, n_dofs) values beside the untouched original, saved whole.

Frame numbers are the file's own everywhere: an AMC's frame numbers, or a BVH's data rows
counted from 1. Rows are addressed by *index* (0..F-1) inside the code and by *number* at
the boundaries (CLI, JSON, viewer); `Clip.index` converts.

`Clip.values` is the one mutable array (the edited clip); `Clip.original` is read-only and
never changes. `Clip.save` writes every frame: AMC (the opened file's header and frame
numbers) for an ASF skeleton, BVH (same hierarchy, channel layout and frame time) for a BVH
one (an ASF clip can also be exported as BVH, as ``ikviewer convert`` does), atomically and
never over an opened file.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ikviewer.errors import PoseError, UsageError
from ikviewer.fileio import check_destination
from ikviewer.formats import load
from ikviewer.formats._text import read_text
from ikviewer.formats.amc import amc_header, parse_amc, write_amc
from ikviewer.formats.asf import read_asf
from ikviewer.formats.asf_to_bvh import export_bvh
from ikviewer.formats.bvh import write_bvh
from ikviewer.model.pose import Motion
from ikviewer.model.skeleton import Skeleton


@dataclass(frozen=True)
class ClipSource:
    """Where a clip came from.

    Attributes:
        path: the skeleton file (ASF or BVH).
        motion_path: the AMC file for an ASF skeleton, else None.
        amc_header: the AMC's lines before its first frame (written back on save); () for BVH.
    """

    path: Path
    motion_path: Path | None = None
    amc_header: tuple[str, ...] = ()

    @property
    def inputs(self) -> tuple[Path, ...]:
        """The opened files (never overwritten)."""
        return (self.path,) if self.motion_path is None else (self.path, self.motion_path)


@dataclass(eq=False)
class Clip:
    """A motion being edited.

    Attributes:
        skeleton: the skeleton (immutable).
        original: (F, n_dofs) the opened values (radians, file units), read-only.
        values: (F, n_dofs) the edited values, same layout; starts as a copy of `original`.
        frame_numbers: (F,) int, the file's frame numbers, read-only.
        frame_time_s: seconds per frame.
        source: the files it came from (None for a clip built in memory).
    """

    skeleton: Skeleton
    original: np.ndarray
    frame_numbers: np.ndarray
    frame_time_s: float = 1.0 / 120.0
    source: ClipSource | None = None
    values: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        original = np.array(self.original, dtype=float)
        if original.ndim != 2 or original.shape[1] != self.skeleton.n_dofs:
            raise PoseError(f"clip values have shape {original.shape}, the skeleton needs "
                            f"(frames, {self.skeleton.n_dofs})")
        if original.shape[0] == 0:
            raise PoseError("a clip needs at least one frame")
        original.setflags(write=False)
        numbers = np.array(self.frame_numbers, dtype=np.int64).reshape(-1)
        if numbers.shape[0] != original.shape[0]:
            raise PoseError("frame_numbers and frames differ in length")
        numbers.setflags(write=False)
        self.original = original
        self.frame_numbers = numbers
        self.values = original.copy() if self.values is None else np.array(self.values, float)
        if self.values.shape != original.shape:
            raise PoseError("values and original differ in shape")
        self._row_of = {int(n): i for i, n in enumerate(numbers)}

    @staticmethod
    def from_motion(motion: Motion, source: ClipSource | None = None) -> Clip:
        """A clip of `motion`'s frames (copied), numbers and frame time."""
        return Clip(motion.skeleton, motion.frames, motion.frame_numbers, motion.frame_time_s,
                    source)

    @staticmethod
    def open(path: str | Path, motion_path: str | Path | None = None,
             bvh_positions: str = "auto") -> Clip:
        """Open an ASF with its AMC, or a BVH, as a clip.

        `bvh_positions` ("add", "replace", "auto"): how a BVH's position channels combine
        with OFFSET (see `ikviewer.formats.bvh_positions`); the saved BVH keeps it.

        Raises:
            SkeletonFormatError: unreadable or malformed files.
            UsageError: an ASF without a motion, or a motion given with a BVH.
            PoseError: a motion without frames.
        """
        path = Path(path)
        if path.suffix.lower() == ".asf":
            if motion_path is None:
                raise UsageError(f"{path} is a skeleton only; give its motion with --motion "
                                 "FILE.amc")
            skeleton = read_asf(path)
            text = read_text(motion_path)
            motion = parse_amc(text, skeleton, motion_path)
            source = ClipSource(path, Path(motion_path), amc_header(text))
            return Clip.from_motion(motion, source)
        loaded = load(path, motion_path, bvh_positions=bvh_positions)
        if loaded.motion is None or loaded.motion.n_frames == 0:
            raise PoseError(f"{path} has no motion frames to edit")
        return Clip.from_motion(loaded.motion, ClipSource(path))

    @property
    def n_frames(self) -> int:
        """Number of frames F."""
        return int(self.original.shape[0])

    def index(self, frame_number: int) -> int:
        """The row (0..F-1) of the frame *numbered* `frame_number`.

        Raises:
            PoseError: no frame carries that number (the message gives the range).
        """
        row = self._row_of.get(int(frame_number))
        if row is None:
            raise PoseError(f"frame {frame_number} does not exist (the clip has frames "
                            f"{self.frame_numbers[0]}..{self.frame_numbers[-1]})")
        return row

    def has_frame(self, frame_number: int) -> bool:
        """True when some row carries `frame_number`."""
        return int(frame_number) in self._row_of

    def changed_rows(self) -> np.ndarray:
        """(F,) bool: rows whose values differ from the original in any DOF."""
        return np.any(self.values != self.original, axis=1)

    def motion(self) -> Motion:
        """The edited clip as a `Motion` (a copy of `values`)."""
        return Motion(self.skeleton, self.values.copy(), self.frame_numbers.copy(),
                      self.frame_time_s)

    def save(self, path: str | Path, protect: tuple[str | Path, ...] = ()) -> Path:
        """Write the whole edited clip atomically: ``.amc`` (ASF), ``.bvh``, or glTF
        (``.glb``/``.gltf``, as ``ikviewer convert`` writes it: `ikviewer.formats.gltf`).

        An ASF clip written as ``.bvh`` is exported as ``ikviewer convert`` does
        (`ikviewer.formats.asf_to_bvh`: same world positions, rows numbered from 1).

        Args:
            path: the output; never one of the opened files (nor any of `protect`).
            protect: more paths that must not be overwritten.

        Returns:
            The resolved path written.

        Raises:
            UsageError: wrong extension for the skeleton, an input path, a missing folder,
                or the folder cannot be written.
        """
        path = Path(path)
        guarded = tuple(protect) + (self.source.inputs if self.source else ())
        suffix = path.suffix.lower()
        kind = self.skeleton.source_format
        if suffix in (".glb", ".gltf"):
            from ikviewer.formats.gltf import figure_up_axis, gltf_metres_per_unit, write_gltf

            write_gltf(path, self.motion(), up_axis=figure_up_axis(self.motion()),
                       metres_per_unit=gltf_metres_per_unit(self.skeleton, self.values),
                       protect=guarded)
            return check_destination(path, ())
        if suffix not in (".amc", ".bvh"):
            raise UsageError(f"{path}: the output must end in .amc or .bvh (.glb or .gltf for "
                             "glTF)")
        if suffix == ".amc" and kind != "asf":
            raise UsageError(f"{path}: a {kind.upper()} skeleton's clip is saved as .bvh")
        resolved = check_destination(path, guarded)
        try:
            if suffix == ".bvh" and kind == "asf":
                export_bvh(path, self.motion(), protect=guarded)
            elif suffix == ".amc":
                header = self.source.amc_header if self.source else None
                write_amc(path, self.motion(), guarded, header=header or None)
            else:
                write_bvh(path, self.motion(), guarded)
        except OSError as exc:
            raise UsageError(f"cannot write {path}: {exc.strerror or exc}") from None
        return resolved
