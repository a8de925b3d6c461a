"""File formats: Acclaim ASF (skeleton), AMC (motion) and BVH (both). Read and write only.

`load` opens a skeleton file by its extension (with an optional AMC beside an ASF) and
`pose_for_frame` picks the pose the command line means by ``--frame``. A file that fails to
parse and looks like another format (a BVH saved as ``.asf``, an ASF given as the motion)
gets a hint saying so.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

from ikviewer.errors import PoseError, SkeletonFormatError, TruncatedFileError, UsageError
from ikviewer.formats.bvh_positions import BVHPositions
from ikviewer.model import Motion, Pose, Skeleton

SKELETON_EXTENSIONS = (".asf", ".bvh")
_ASF_KEYWORDS = frozenset(
    (":version", ":name", ":units", ":documentation", ":root", ":bonedata", ":hierarchy")
)
_AMC_HEADERS = frozenset((":fully-specified", ":degrees", ":radians"))


def format_hint(found: str, expected: str) -> str:
    """What to tell a user whose `expected` ("asf", "amc", "bvh", "") file looks `found`."""
    if found == "bvh":
        fix = "open it as FILE, it holds its own motion" if expected == "amc" else \
            "rename it to .bvh"
        return f"this looks like a BVH file, it starts with HIERARCHY: {fix}"
    if found == "asf":
        if expected == "amc":
            return ("this looks like an ASF skeleton file, not an AMC motion: give it as FILE "
                    "and the .amc with --motion")
        return "this looks like an ASF skeleton file: rename it to .asf"
    return ("this looks like an AMC motion file: give its .asf skeleton as FILE and this file "
            "with --motion")


class Loaded(NamedTuple):
    """A skeleton file as opened by `load`.

    Attributes:
        skeleton: the skeleton (BVH: ``metadata["bvh_positions"]`` is the convention used).
        motion: the AMC motion (ASF with ``motion_path``), the BVH motion, or None.
        path: the skeleton file.
        motion_path: the AMC file, or None.
        warning: a problem the caller should show, or None (a truncated AMC or BVH read with
            ``keep_complete_frames``: which frames were kept).
    """

    skeleton: Skeleton
    motion: Motion | None
    path: Path
    motion_path: Path | None
    warning: str | None = None


def sniff_format(path: str | Path) -> str | None:
    """"bvh", "asf" or "amc" from the first words of the file, or None (unreadable, other)."""
    try:
        with open(path, "rb") as handle:
            head = handle.read(4096).decode("utf-8", errors="replace").removeprefix("\ufeff")
    except OSError:
        return None
    for raw in head.splitlines():
        words = raw.split("#", 1)[0].split()
        if not words:
            continue
        first = words[0].lower()
        if first == "hierarchy":
            return "bvh"
        if first in _ASF_KEYWORDS:
            return "asf"
        if first in _AMC_HEADERS or first.isdigit():
            return "amc"
        return None
    return None


def _with_hint(error: SkeletonFormatError, path: Path, expected: str) -> SkeletonFormatError:
    """`error` with a hint appended when `path` looks like another format than `expected`."""
    found = sniff_format(path)
    if found is None or found == expected or str(error.path) != str(path):
        return error
    hint = format_hint(found, expected)
    return SkeletonFormatError(error.path, error.line, f"{error.message} ({hint})")


def load(
    path: str | Path,
    motion_path: str | Path | None = None,
    bvh_positions: BVHPositions | str = BVHPositions.AUTO,
    keep_complete_frames: bool = False,
) -> Loaded:
    """Open an ASF (optionally with an AMC motion) or a BVH file, chosen by extension.

    Args:
        path: ``.asf`` or ``.bvh`` file (extension case-insensitive).
        motion_path: an AMC file for an ASF skeleton; not allowed with BVH.
        bvh_positions: "add", "replace" or "auto" (`ikviewer.formats.bvh_positions`); ignored
            for ASF. Load again with another value to switch a BVH file's convention.
        keep_complete_frames: a truncated AMC or BVH motion gives its complete frames and a
            `warning` instead of raising `TruncatedFileError`.

    Returns:
        `Loaded` with the skeleton and motion.

    Raises:
        SkeletonFormatError: unknown extension, missing or unreadable file, or bad content
            (`TruncatedFileError` for a file cut short).
        UsageError: a motion file given with a BVH file, an unknown `bvh_positions`.
    """
    path = Path(path)
    positions = BVHPositions.parse(bvh_positions)
    suffix = path.suffix.lower()
    if suffix == ".asf":
        from ikviewer.formats.asf import read_asf

        try:
            skeleton = read_asf(path)
        except SkeletonFormatError as error:
            raise _with_hint(error, path, "asf") from None
        if motion_path is None:
            return Loaded(skeleton, None, path, None)
        return _load_amc(skeleton, path, Path(motion_path), keep_complete_frames)
    if suffix == ".bvh":
        if motion_path is not None:
            raise UsageError("a BVH file holds its own motion; --motion is for ASF skeletons")
        from ikviewer.formats.bvh import read_bvh

        try:
            bvh = read_bvh(path, positions)
        except TruncatedFileError as error:
            if not keep_complete_frames or error.partial is None:
                raise
            kept = error.partial.motion  # type: ignore[attr-defined]
            return Loaded(kept.skeleton, kept, path, None,
                          f"{error}: showing the {kept.n_frames} complete frames")
        except SkeletonFormatError as error:
            raise _with_hint(error, path, "bvh") from None
        return Loaded(bvh.skeleton, bvh.motion, path, None)
    message = f"unknown file type {path.suffix or '(no extension)'!r}: expected .asf or .bvh"
    found = sniff_format(path)
    if found is not None:
        message += f" ({format_hint(found, '')})"
    raise SkeletonFormatError(path, 0, message)


def _load_amc(skeleton: Skeleton, path: Path, amc_path: Path, keep_complete: bool) -> Loaded:
    """`Loaded` for an ASF skeleton and its AMC (see `load`)."""
    from ikviewer.formats.amc import read_amc

    try:
        return Loaded(skeleton, read_amc(amc_path, skeleton), path, amc_path)
    except TruncatedFileError as error:
        if not keep_complete or error.partial is None:
            raise
        partial: Motion = error.partial  # type: ignore[assignment]
        return Loaded(skeleton, partial, path, amc_path,
                      f"{error}: showing the {partial.n_frames} complete frames")
    except SkeletonFormatError as error:
        raise _with_hint(error, amc_path, "amc") from None


def pose_for_frame(loaded: Loaded, frame: int | None) -> Pose:
    """The pose that ``ikviewer fk``/``solve`` use for ``--frame``.

    ASF without motion: the rest pose (all zeros); a frame then is a usage error. ASF with an
    AMC: the frame *numbered* `frame` in the file, default its first frame. BVH: the
    `frame`-th data row counting from 1, default row 1.

    Raises:
        UsageError: a frame asked of an ASF without motion.
        PoseError: the frame does not exist.
    """
    skeleton, motion = loaded.skeleton, loaded.motion
    if skeleton.source_format == "bvh":
        if motion is None or motion.n_frames == 0:
            if frame is None or frame == 1:
                return Pose.rest(skeleton)
            raise PoseError(f"frame {frame} does not exist ({loaded.path} has no motion rows)")
        row = 1 if frame is None else frame
        if not 1 <= row <= motion.n_frames:
            raise PoseError(
                f"frame {row} does not exist ({loaded.path} has rows 1..{motion.n_frames})"
            )
        return Pose(skeleton, motion.frames[row - 1].copy())
    if motion is None:
        if frame is not None:
            raise UsageError("--frame needs --motion FILE.amc for an ASF skeleton")
        return Pose.rest(skeleton)
    if frame is None:
        if motion.n_frames == 0:
            raise PoseError(f"{loaded.motion_path} has no frames")
        return Pose(skeleton, motion.frames[0].copy())
    return motion.pose(frame)
