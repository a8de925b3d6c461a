"""Acclaim AMC motion files: read into a `Motion` of a given ASF skeleton and write one back.

Headers: ``:FULLY-SPECIFIED``, ``:DEGREES`` or ``:RADIANS``, and ``:SAMPLES-PER-SECOND N``
(the frame rate; 120, the CMU rate, when absent). Each frame is a line holding its frame
number, then one line per bone: the bone's name and its values in the order of the bone's
``dof`` line. Bones may come in any order (matched by name);
bones without DOFs may be absent. Angles are in ``:DEGREES`` or ``:RADIANS`` as the header says
(default: the skeleton's ``units.angle``); a `Motion` always holds radians.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ikviewer.errors import SkeletonFormatError, TruncatedFileError
from ikviewer.fileio import atomic_write_text
from ikviewer.formats._text import (
    check_text,
    is_number,
    parse_int,
    read_text,
    split_lines,
    tokens,
)
from ikviewer.model import Motion, Skeleton

DEFAULT_FRAME_TIME_S = 1.0 / 120.0  # CMU clips: 120 frames per second unless the file says


def _angle_scale(angle_unit: str) -> float:
    return math.pi / 180.0 if angle_unit == "deg" else 1.0


def parse_amc(text: str, skeleton: Skeleton, path: str | Path = "<string>") -> Motion:
    """Parse AMC text against `skeleton`.

    Args:
        text: the whole file.
        skeleton: the ASF skeleton the motion belongs to.
        path: used in error messages.

    Returns:
        A `Motion` whose ``frame_numbers`` are the numbers the file gives, values in radians.

    Raises:
        TruncatedFileError: the file ends inside a frame (its last line is cut short, or the
            last frame lacks bones); ``partial`` holds the complete frames before it (None
            when there are none).
        SkeletonFormatError: for every other problem, with the 1-based line number.
    """
    path = str(path)
    check_text(text, path)
    lines = split_lines(text)
    last_content = max((n for n, raw in enumerate(lines, 1) if tokens(raw)), default=0)
    try:
        return _parse_lines(lines, skeleton, path, last_content)
    except _CutShortError as cut:
        complete = cut.frames
        if complete.n_frames:
            numbers = complete.frame_numbers
            kept = (f"frames {numbers[0]}..{numbers[-1]} are complete" if complete.n_frames > 1
                    else f"frame {numbers[0]} is complete")
            where = f"inside frame {cut.frame} ({kept})"
        else:
            where, complete = "inside its first frame", None
        raise TruncatedFileError(
            path, cut.line, f"the file looks truncated: it ends here, {where}; {cut.reason}",
            partial=complete,
        ) from None


class _CutShortError(Exception):
    """The text ends inside frame `frame`; `frames` holds the complete frames before it."""

    def __init__(self, line: int, frame: int, reason: str, frames: Motion) -> None:
        super().__init__(reason)
        self.line, self.frame, self.reason, self.frames = line, frame, reason, frames


def _parse_lines(lines: list[str], skeleton: Skeleton, path: str, last_content: int) -> Motion:
    """`parse_amc` on split lines; raises `_CutShortError` for an error on the last frame at the
    file's end (`last_content` is the number of the last line that holds anything)."""
    slots: dict[str, tuple[int, int]] = {}
    dofless: set[str] = set()
    for bone in skeleton.bones:
        if bone.dofs:
            slots[bone.name] = (int(skeleton.dof_start[bone.index]), len(bone.dofs))
        else:
            dofless.add(bone.name)
    n_dofs = skeleton.n_dofs
    angle_unit = ""
    frame_time = DEFAULT_FRAME_TIME_S
    rows: list[list[float]] = []
    numbers: list[int] = []
    number_lines: dict[int, int] = {}
    row: list[float] | None = None
    filled: set[str] = set()
    any_content = False

    def fail(line: int, message: str) -> Exception:
        """The error for a bad bone line: `_CutShortError` on the file's last line, in a frame."""
        if line < last_content or row is None:
            return SkeletonFormatError(path, line, message)
        complete = _motion(path, skeleton, rows[:-1], numbers[:-1], number_lines, angle_unit,
                           frame_time)
        return _CutShortError(line, numbers[-1], message, complete)

    def finish_frame(line: int, at_end: bool = False) -> None:
        if len(filled) != len(slots):
            missing = [name for name in slots if name not in filled]
            message = (f"frame {numbers[-1]} has no values for "
                       f"{', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''}")
            raise fail(line, message) if at_end else SkeletonFormatError(path, line, message)

    for number, raw in enumerate(lines, start=1):
        toks = tokens(raw)
        if not toks:
            continue
        any_content = True
        head = toks[0]
        if head[0] == ":":
            if row is not None:
                raise SkeletonFormatError(path, number, f"header {head!r} after frame data")
            keyword = head[1:].upper()
            if keyword in ("DEGREES", "DEGREE", "DEG"):
                angle_unit = "deg"
            elif keyword in ("RADIANS", "RADIAN", "RAD"):
                angle_unit = "rad"
            elif keyword == "SAMPLES-PER-SECOND":
                rate = float(toks[1]) if len(toks) == 2 and is_number(toks[1]) else math.nan
                if not (math.isfinite(rate) and rate > 0):
                    raise SkeletonFormatError(path, number, ":SAMPLES-PER-SECOND needs one "
                                              "positive number")
                frame_time = 1.0 / rate
            continue  # :FULLY-SPECIFIED and other headers carry nothing the model needs
        frame = parse_int(head) if len(toks) == 1 else None
        if frame is not None:  # a lone integer is a frame number, even if a bone has that name
            if row is not None:
                finish_frame(number)
            if frame in number_lines:
                raise SkeletonFormatError(path, number, f"frame number {frame} repeated "
                                          f"(first at line {number_lines[frame]})")
            number_lines[frame] = number
            numbers.append(frame)
            row = [0.0] * n_dofs
            rows.append(row)
            filled = set()
            continue
        slot = slots.get(head)
        if slot is None and head.lower() == "root":  # the root's name is an ASF keyword
            head = "root"
            slot = slots.get(head)
        if slot is None:
            if head in dofless:
                if len(toks) > 1:
                    raise fail(number, f"bone {head!r} has no DOFs, found {len(toks) - 1} "
                               "values")
                continue
            raise fail(number, f"bone {head!r} is not in skeleton {skeleton.name!r}")
        if row is None:
            raise SkeletonFormatError(path, number, f"data before the first frame number: "
                                      f"{head!r}")
        start, count = slot
        if len(toks) != count + 1:
            raise fail(number, f"bone {head!r} has {count} DOFs, found {len(toks) - 1} values")
        if head in filled:
            raise SkeletonFormatError(path, number, f"bone {head!r} appears twice in frame "
                                      f"{numbers[-1]}")
        filled.add(head)
        try:
            row[start:start + count] = [float(v) for v in toks[1:]]
        except ValueError:
            bad = next(v for v in toks[1:] if not is_number(v))
            raise fail(number, f"bone {head!r}: expected a number, found {bad!r}") from None
    if not any_content:
        raise SkeletonFormatError(path, 1, "empty file")
    last_line = len(lines) - 1 if len(lines) > 1 and not lines[-1] else len(lines)
    if row is None:
        raise SkeletonFormatError(path, last_line, "truncated file: no frames")
    finish_frame(last_content, at_end=True)
    return _motion(path, skeleton, rows, numbers, number_lines, angle_unit, frame_time)


def _motion(
    path: str, skeleton: Skeleton, rows: list[list[float]], numbers: list[int],
    number_lines: dict[int, int], angle_unit: str, frame_time: float,
) -> Motion:
    """The frames as a `Motion` in radians, after checking every value is finite."""
    n_dofs = skeleton.n_dofs
    frames = np.array(rows, dtype=float).reshape(len(rows), n_dofs)
    finite = np.isfinite(frames)
    if not finite.all():
        bad_row = int(np.nonzero(~finite.all(axis=1))[0][0])
        raise SkeletonFormatError(path, number_lines[numbers[bad_row]],
                                  f"frame {numbers[bad_row]} holds a value that is not finite")
    scale = _angle_scale(angle_unit or skeleton.units.angle)
    if scale != 1.0 and n_dofs:
        frames[:, skeleton.rotation_mask()] *= scale
    return Motion(skeleton, frames, np.array(numbers, dtype=np.int64), frame_time)


def read_amc(path: str | Path, skeleton: Skeleton) -> Motion:
    """Read an AMC file for `skeleton` (never modifies it).

    Raises:
        SkeletonFormatError: unreadable file, invalid UTF-8, or any format problem.
    """
    return parse_amc(read_text(path), skeleton, path)


def amc_header(text: str) -> tuple[str, ...]:
    """The lines of AMC `text` before its first frame number (comments and ``:`` keywords).

    Line ends are dropped; blank lines are kept. A text without frames gives all its lines.
    """
    header: list[str] = []
    for raw in split_lines(text):
        toks = tokens(raw)
        if len(toks) == 1 and parse_int(toks[0]) is not None:
            break
        header.append(raw)
    while header and not header[-1].strip():
        header.pop()
    return tuple(header)


def _header_has_rate(header: list[str]) -> bool:
    """True when a header line gives the frame rate (``:SAMPLES-PER-SECOND``)."""
    return any((toks := tokens(raw)) and toks[0].upper() == ":SAMPLES-PER-SECOND"
               for raw in header)


def _header_angle_unit(header: tuple[str, ...]) -> str | None:
    """"deg" or "rad" when a header line says so (``:DEGREES``/``:RADIANS``), else None."""
    unit = None
    for raw in header:
        toks = tokens(raw)
        if toks and toks[0][0] == ":":
            keyword = toks[0][1:].upper()
            if keyword in ("DEGREES", "DEGREE", "DEG"):
                unit = "deg"
            elif keyword in ("RADIANS", "RADIAN", "RAD"):
                unit = "rad"
    return unit


def format_amc(motion: Motion, header: tuple[str, ...] | None = None) -> str:
    """AMC text of `motion`: a header, then every frame with its number, bones in tree order.

    Args:
        motion: the frames (radians) and their numbers.
        header: the lines to write before the first frame, e.g. an opened file's `amc_header`
            (its ``:DEGREES``/``:RADIANS`` decides the angle unit); None writes
            ``:FULLY-SPECIFIED`` and the skeleton's angle unit. Either way a motion whose
            rate is not the 120 fps every reader assumes (CMU's) gets its
            ``:SAMPLES-PER-SECOND`` line unless the header has one.

    Values are written with 15 significant digits, so a read-back differs by < 1e-12 relative.
    """
    skeleton = motion.skeleton
    if header is None:
        unit = "rad" if skeleton.units.angle == "rad" else "deg"
        out = ["# AMC written by ikviewer", ":FULLY-SPECIFIED", ":RADIANS" if unit == "rad"
               else ":DEGREES"]
    else:
        unit = _header_angle_unit(header) or ("rad" if skeleton.units.angle == "rad" else "deg")
        out = list(header)
    if not _header_has_rate(out) and not math.isclose(
            motion.frame_time_s, DEFAULT_FRAME_TIME_S, rel_tol=1e-9):
        # (a reader assumes 120 without it: a 60 fps clip would play at twice its speed)
        out.append(f":SAMPLES-PER-SECOND {format(1.0 / motion.frame_time_s, '.12g')}")
    values = np.array(motion.frames, dtype=float)
    if unit == "deg" and skeleton.n_dofs:
        values[:, skeleton.rotation_mask()] *= 180.0 / math.pi
    bones = [(b.name, skeleton.dof_slice(b.index)) for b in skeleton.bones if b.dofs]
    for number, frame in zip(motion.frame_numbers, values.tolist(), strict=True):
        out.append(str(int(number)))
        for name, where in bones:
            out.append(name + " " + " ".join(format(v, ".15g") for v in frame[where]))
    return "\n".join(out) + "\n"


def write_amc(
    path: str | Path,
    motion: Motion,
    protect: tuple[str | Path, ...] = (),
    header: tuple[str, ...] | None = None,
) -> None:
    """Write `motion` as an AMC file atomically, refusing to overwrite any `protect` path.

    `header`: the lines before the first frame (see `format_amc`).
    """
    atomic_write_text(path, format_amc(motion, header), protect)
