"""BVH (Biovision hierarchy) reader and writer: one file holds the skeleton and its motion.

Mapping onto `ikviewer.model` (see the model's docstring for the FK equations):

- every ROOT/JOINT is a `Bone` with ``offset`` = OFFSET, identity axis frame, ``dofs`` = its
  channels in listed order, and ``rotation_order`` = its rotation channels in listed order
  (``Zrotation Xrotation Yrotation`` -> ``"zxy"``, M = Rz @ Rx @ Ry) with absent axes appended;
  position channels are translation DOFs. Two conventions exist (`ikviewer.formats.bvh_positions`):
  "add" (three.js, the BVH papers: translation = OFFSET + channels) and "replace" (Blender:
  the channels are the whole translation; the bone's ``offset`` is then zero, the file's OFFSET
  kept in ``Skeleton.metadata`` for writing). Either way the motion values are the file's
  numbers, and ``metadata["bvh_positions"]`` says which convention was used;
- every ``End Site`` is a DOF-less leaf bone named by `end_site_name`: ``"<joint>_end"``, or
  ``"<joint>_end2"``, ``"_end3"``, ... when a real joint (or an earlier End Site) has that name;
- a bone's drawn tail is the mean of its children's offsets (zero for leaves);
- angles are degrees in the file and radians in `Motion.frames`; lengths stay file numbers.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from itertools import chain
from pathlib import Path
from types import MappingProxyType
from typing import NamedTuple

import numpy as np

from ikviewer.errors import PoseError, SkeletonFormatError, TruncatedFileError, UsageError
from ikviewer.fileio import atomic_write_text
from ikviewer.formats._text import check_text, decode, read_bytes
from ikviewer.formats.bvh_positions import BVHPositions, decide_positions, positions_differ
from ikviewer.model import Bone, Dof, Motion, Skeleton, Units

_CHANNEL_TO_DOF = {
    "xposition": Dof.TX,
    "yposition": Dof.TY,
    "zposition": Dof.TZ,
    "xrotation": Dof.RX,
    "yrotation": Dof.RY,
    "zrotation": Dof.RZ,
}
_DOF_TO_CHANNEL = {
    Dof.TX: "Xposition",
    Dof.TY: "Yposition",
    Dof.TZ: "Zposition",
    Dof.RX: "Xrotation",
    Dof.RY: "Yrotation",
    Dof.RZ: "Zrotation",
}
_LINE_BREAK = re.compile(r"\r\n|\r|\n")
_TOKEN = re.compile(r"[{}]|[^\s{}]+")
_BRACES = frozenset("{}")
_FRAMES = re.compile(r"frames\s*:\s*(.*)", re.IGNORECASE)
_FRAME_TIME = re.compile(r"frame\s+time\s*:\s*(.*)", re.IGNORECASE)
_WHOLE_NUMBER = re.compile(r"\+?[0-9]{1,12}")
_NUMBER_FORMAT = "%.15g"  # 15 significant digits: decimal inputs come back unchanged


class BVHFile(NamedTuple):
    """What a BVH file holds.

    Attributes:
        skeleton: the hierarchy (joints and End Sites).
        motion: the MOTION block, rotations in radians.
    """

    skeleton: Skeleton
    motion: Motion


@dataclass
class _Joint:
    """A joint or End Site while it is being parsed (mutable; frozen into a `Bone` later)."""

    name: str  # an End Site's name is given by `end_site_name` once the whole file is read
    line: int
    parent: int
    is_end_site: bool
    owner: str = ""  # an End Site's joint
    offset: tuple[float, float, float] | None = None
    channels: list[Dof] | None = None
    children: list[int] = field(default_factory=list)

    def describe(self) -> str:
        return f"End Site of {self.owner}" if self.is_end_site else f"joint {self.name}"


def end_site_name(joint: str, taken: set[str]) -> str:
    """The name of an End Site of `joint`: ``<joint>_end``, else ``<joint>_end2``, ``_end3``...

    Args:
        joint: the name of the joint the End Site belongs to.
        taken: every real joint name of the file and the End Site names given so far.

    Returns:
        The first of those names not in `taken`, so a real joint keeps its own name.
    """
    name, number = joint + "_end", 1
    while name in taken:
        number += 1
        name = f"{joint}_end{number}"
    return name


class _Cursor:
    """Walks the tokens of the hierarchy, line by line, remembering 1-based line numbers."""

    def __init__(self, lines: list[str]) -> None:
        self.lines = lines
        self.row = 0  # number of lines consumed; the current token is on line `row`
        self.tokens: list[str] = []
        self.col = 0

    def next(self) -> tuple[str, int] | None:
        """The next token and its line number, or None at the end of the file."""
        while self.col >= len(self.tokens):
            if self.row >= len(self.lines):
                return None
            self.tokens = _TOKEN.findall(self.lines[self.row])
            self.row += 1
            self.col = 0
        self.col += 1
        return self.tokens[self.col - 1], self.row

    def rest_of_line(self) -> list[str]:
        """The tokens after the current one on its line, up to (not including) a brace."""
        start = self.col
        while self.col < len(self.tokens) and self.tokens[self.col] not in _BRACES:
            self.col += 1
        return self.tokens[start : self.col]

    def at_line_end(self) -> bool:
        """True when the current token is the last one on its line."""
        return self.col >= len(self.tokens)


class _Parser:
    """One parse of one text; raises `SkeletonFormatError` for every problem."""

    def __init__(self, text: str, path: str) -> None:
        self.path = path
        self.lines = _LINE_BREAK.split(text)
        if len(self.lines) > 1 and self.lines[-1] == "":
            self.lines.pop()  # a final line break does not start a new line
        self.eof_line = max(1, len(self.lines))
        self.joints: list[_Joint] = []
        self.names: set[str] = set()

    def error(self, line: int, message: str) -> SkeletonFormatError:
        return SkeletonFormatError(self.path, line, message)

    # ---- hierarchy -------------------------------------------------------------------------

    def parse_hierarchy(self) -> int:
        """Parse HIERARCHY up to MOTION; returns the index of the first line after MOTION."""
        cur = _Cursor(self.lines)
        tok = cur.next()
        if tok is None:
            raise self.error(1, "empty file")
        if tok[0].upper() != "HIERARCHY":
            raise self.error(tok[1], f"expected HIERARCHY at the start, found {_show(tok[0])}")
        tok = cur.next()
        if tok is None:
            raise self.error(self.eof_line, "no ROOT after HIERARCHY (truncated file?)")
        if tok[0].upper() != "ROOT":
            what = "no ROOT in HIERARCHY" if tok[0].upper() == "MOTION" else "expected ROOT"
            raise self.error(tok[1], f"{what}, found {_show(tok[0])}")
        stack = [self.open_joint(cur, tok[1], parent=-1, end_site=False)]
        while stack:
            stack = self.block_step(cur, stack)
        self.name_end_sites()
        tok = cur.next()
        if tok is None:
            raise self.error(self.eof_line, "missing MOTION section after the hierarchy")
        word, line = tok
        if word.upper() == "MOTION":
            if not cur.at_line_end():
                raise self.error(line, "unexpected text after MOTION on the same line")
            return line
        if word.upper() == "ROOT":
            raise self.error(line, "a second ROOT is not supported (one skeleton per file)")
        if word == "}":
            raise self.error(line, "unbalanced braces: '}' after the ROOT joint was closed")
        raise self.error(line, f"expected MOTION after the hierarchy, found {_show(word)}")

    def block_step(self, cur: _Cursor, stack: list[int]) -> list[int]:
        """Consume one item inside the innermost open joint; returns the updated stack."""
        current = self.joints[stack[-1]]
        tok = cur.next()
        if tok is None:
            raise self.error(
                self.eof_line,
                f"file ended inside {current.describe()}: missing '}}' (truncated file?)",
            )
        word, line = tok
        key = word.upper()
        if word == "}":
            if current.offset is None:
                raise self.error(line, f"{current.describe()} has no OFFSET")
            stack.pop()
        elif key == "OFFSET":
            if current.offset is not None:
                raise self.error(line, f"{current.describe()} has a second OFFSET")
            current.offset = self.parse_offset(cur.rest_of_line(), line)
        elif key == "CHANNELS":
            if current.is_end_site:
                raise self.error(line, f"{current.describe()} cannot have CHANNELS")
            if current.channels is not None:
                raise self.error(line, f"{current.describe()} has a second CHANNELS line")
            current.channels = self.parse_channels(cur.rest_of_line(), line)
        elif key in ("JOINT", "END"):
            if current.is_end_site:
                raise self.error(line, f"{current.describe()} cannot have children")
            child = self.open_joint(cur, line, parent=stack[-1], end_site=key == "END")
            current.children.append(child)
            stack.append(child)
        elif key == "ROOT":
            raise self.error(line, f"ROOT inside {current.describe()}")
        elif key == "MOTION":
            raise self.error(line, f"MOTION inside {current.describe()}: missing '}}'")
        elif word == "{":
            raise self.error(line, f"unexpected '{{' inside {current.describe()}")
        else:
            raise self.error(line, f"unexpected {_show(word)} inside {current.describe()}")
        return stack

    def open_joint(self, cur: _Cursor, line: int, parent: int, end_site: bool) -> int:
        """Read a ROOT/JOINT name (or ``End Site``) and its '{'; returns the new joint index."""
        words = cur.rest_of_line()
        owner = self.joints[parent].name if end_site else ""
        if end_site:
            if [w.upper() for w in words] != ["SITE"]:
                raise self.error(
                    line, f"expected 'End Site', found {_show(' '.join(['End', *words]))}"
                )
            name, shown = "", f"End Site of {owner}"
        else:
            if not words:
                raise self.error(line, "joint without a name")
            name = " ".join(words)
            shown = repr(name)
            if name in self.names:
                raise self.error(
                    line, f"duplicate joint name {name!r} is already used by another joint"
                )
        tok = cur.next()
        if tok is None:
            raise self.error(self.eof_line, f"file ended after {shown}: missing '{{'")
        if tok[0] != "{":
            raise self.error(tok[1], f"expected '{{' after {shown}, found {_show(tok[0])}")
        if not end_site:
            self.names.add(name)
        self.joints.append(_Joint(name, line, parent, end_site, owner))
        return len(self.joints) - 1

    def name_end_sites(self) -> None:
        """Give every End Site its `end_site_name`, in file order, once all joints are known."""
        taken = set(self.names)
        for joint in self.joints:
            if joint.is_end_site:
                joint.name = end_site_name(joint.owner, taken)
                taken.add(joint.name)

    def parse_offset(self, words: list[str], line: int) -> tuple[float, float, float]:
        if len(words) != 3:
            raise self.error(line, f"OFFSET needs 3 numbers, found {len(words)}")
        x, y, z = (self.number(w, line, "OFFSET") for w in words)
        return x, y, z

    def parse_channels(self, words: list[str], line: int) -> list[Dof]:
        if not words:
            raise self.error(line, "CHANNELS without a count")
        if not _WHOLE_NUMBER.fullmatch(words[0]):
            raise self.error(line, f"CHANNELS count {_show(words[0])} is not a whole number")
        count, names = int(words[0]), words[1:]
        if count != len(names):
            raise self.error(
                line, f"CHANNELS says {count} channels but {len(names)} channel names follow"
            )
        dofs: list[Dof] = []
        for channel in names:
            dof = _CHANNEL_TO_DOF.get(channel.lower())
            if dof is None:
                raise self.error(
                    line,
                    f"unknown channel {_show(channel)} (expected X/Y/Z followed by "
                    "'position' or 'rotation')",
                )
            if dof in dofs:
                raise self.error(line, f"channel {_DOF_TO_CHANNEL[dof]} listed twice")
            dofs.append(dof)
        return dofs

    def number(self, word: str, line: int, where: str) -> float:
        try:
            value = float(word)
        except ValueError:
            raise self.error(line, f"{where}: {_show(word)} is not a number") from None
        if not np.isfinite(value):
            raise self.error(line, f"{where}: {_show(word)} is not a finite number")
        return value

    # ---- motion ----------------------------------------------------------------------------

    def header_line(self, index: int, pattern: re.Pattern[str], label: str) -> tuple[str, int]:
        """Find the next non-blank line; it must match `pattern`. Returns (value, next index)."""
        while index < len(self.lines) and not self.lines[index].strip():
            index += 1
        if index >= len(self.lines):
            raise self.error(self.eof_line, f"missing '{label}' line in the MOTION section")
        text = self.lines[index].strip()
        match = pattern.fullmatch(text)
        if match is None:
            raise self.error(index + 1, f"expected '{label} ...', found {_show(text)}")
        return match.group(1).strip(), index + 1

    def parse_motion(self, start: int, n_dofs: int) -> tuple[np.ndarray, float]:
        """Parse Frames, Frame Time and the data rows; returns ((F, n_dofs) degrees, dt)."""
        frames_text, index = self.header_line(start, _FRAMES, "Frames:")
        if not _WHOLE_NUMBER.fullmatch(frames_text):
            raise self.error(index, f"Frames: {_show(frames_text)} is not a whole number")
        n_frames = int(frames_text)
        time_text, index = self.header_line(index, _FRAME_TIME, "Frame Time:")
        frame_time = self.number(time_text, index, "Frame Time")
        if frame_time <= 0.0:
            raise self.error(index, f"Frame Time must be positive, found {_show(time_text)}")
        rows = [
            (number, words)
            for number, words in enumerate((line.split() for line in self.lines[index:]), index + 1)
            if words
        ]
        last_cut = bool(rows) and len(rows) <= n_frames and rows[-1][0] == self.eof_line and (
            len(rows[-1][1]) < n_dofs or not _is_number(rows[-1][1][-1]))
        if len(rows) < n_frames or last_cut:
            complete = rows[:-1] if last_cut else rows
            reason = (f"Frames: says {n_frames} but the file has {len(rows)} data "
                      f"row{'' if len(rows) == 1 else 's'}" if len(rows) < n_frames else
                      f"its last row has {len(rows[-1][1])} of {n_dofs} values")
            kept = (f"rows 1..{len(complete)} are complete" if len(complete) > 1 else
                    "row 1 is complete" if complete else "no row is complete")
            raise _TruncatedMotion(
                self.eof_line, f"the file looks truncated: it ends here ({reason}; {kept})",
                self.checked_values(complete, n_dofs), frame_time,
            )
        if len(rows) > n_frames:
            raise self.error(
                rows[n_frames][0],
                f"data row {n_frames + 1} found but Frames: says {n_frames}",
            )
        return self.checked_values(rows, n_dofs), frame_time

    def checked_values(self, rows: list[tuple[int, list[str]]], n_dofs: int) -> np.ndarray:
        """(len(rows), n_dofs) the rows' numbers; raises at the first short row or bad value."""
        for frame, (number, words) in enumerate(rows, 1):
            if len(words) != n_dofs:
                what = "too few" if len(words) < n_dofs else "too many"
                raise self.error(
                    number,
                    f"frame {frame} has {what} values: expected {n_dofs}, found {len(words)}",
                )
        try:
            flat = np.array(list(chain.from_iterable(w for _, w in rows)), dtype=float)
        except ValueError:
            flat = None
        if flat is None or not np.isfinite(flat).all():
            self.locate_bad_value(rows)
        assert flat is not None  # locate_bad_value always raises
        return flat.reshape(len(rows), n_dofs)

    def locate_bad_value(self, rows: list[tuple[int, list[str]]]) -> None:
        """Slow path: find the first value that is not a finite number and raise there."""
        for frame, (number, words) in enumerate(rows, 1):
            for word in words:
                self.number(word, number, f"frame {frame}")
        raise self.error(rows[0][0] if rows else self.eof_line, "motion data is not numeric")

    # ---- model -----------------------------------------------------------------------------

    def n_dofs(self) -> int:
        return sum(len(joint.channels or ()) for joint in self.joints)

    def build_skeleton(
        self, name: str, replaced: frozenset[int] = frozenset(),
        metadata: dict[str, object] | None = None,
    ) -> Skeleton:
        """The skeleton; joints in `replaced` get a zero offset (their channels place them)."""
        bones = []
        for index, joint in enumerate(self.joints):
            assert joint.offset is not None  # checked when the joint was closed
            dofs = tuple(joint.channels or ())
            listed = [d.value[1] for d in dofs if d.is_rotation]
            order = "".join(listed) + "".join(a for a in "xyz" if a not in listed)
            direction, length = _tail(self.joints, joint)
            bones.append(
                Bone.create(
                    name=joint.name,
                    index=index,
                    parent=joint.parent,
                    children=tuple(joint.children),
                    offset=(0.0, 0.0, 0.0) if index in replaced else joint.offset,
                    direction=direction,
                    length=length,
                    dofs=dofs,
                    rotation_order=order,
                )
            )
        try:
            return Skeleton(
                name=name,
                bones=tuple(bones),
                units=Units(length=1.0, angle="deg", metres_per_unit=None),
                source_format="bvh",
                metadata=metadata or {},
            )
        except ValueError as exc:  # the parser checks everything; this is a last defence
            raise self.error(self.joints[0].line, str(exc)) from None

    def build_with_positions(
        self, name: str, values: np.ndarray, positions: BVHPositions
    ) -> Skeleton:
        """The skeleton under `positions` (auto: chosen from `values`, the file's numbers)."""
        as_add = self.build_skeleton(name)
        if positions is BVHPositions.AUTO:
            chosen, rule, evidence = decide_positions(as_add, values)
        else:
            chosen, rule = positions, "given"
            evidence = f"{positions.value} was asked for (--bvh-positions)"
        replaced = frozenset(
            bone.index for bone in as_add.bones
            if chosen is BVHPositions.REPLACE and any(not d.is_rotation for d in bone.dofs)
        )
        metadata: dict[str, object] = {
            "bvh_positions": chosen.value,
            "bvh_positions_requested": positions.value,
            "bvh_positions_rule": rule,
            "bvh_positions_evidence": evidence,
            "bvh_positions_differ": positions_differ(as_add),
            "bvh_end_sites": tuple(j.name for j in self.joints if j.is_end_site),
            "bvh_file_offsets": MappingProxyType(
                {as_add.bones[i].name: tuple(as_add.bones[i].offset.tolist()) for i in replaced}
            ),
        }
        return self.build_skeleton(name, replaced, metadata)


class _TruncatedMotion(Exception):  # noqa: N818 (internal signal, not an error type)
    """The data rows end early; `values` (degrees) are the complete rows before the cut."""

    def __init__(self, line: int, message: str, values: np.ndarray, frame_time: float) -> None:
        super().__init__(message)
        self.line, self.message, self.values, self.frame_time = line, message, values, frame_time


def _is_number(word: str) -> bool:
    try:
        return bool(np.isfinite(float(word)))
    except ValueError:
        return False


def _tail(joints: list[_Joint], joint: _Joint) -> tuple[np.ndarray, float]:
    """Direction (unit or zeros) and length of the drawn bone: mean of the children's offsets."""
    if not joint.children:
        return np.zeros(3), 0.0
    with np.errstate(all="ignore"):
        tail = np.mean([joints[c].offset for c in joint.children], axis=0)
        length = float(np.linalg.norm(tail))
        if not (np.isfinite(length) and length > 0.0):
            return np.zeros(3), 0.0
        return tail / length, length


def _show(word: str, limit: int = 40) -> str:
    """A token quoted for an error message, shortened when long."""
    return repr(word if len(word) <= limit else word[:limit] + "...")


def parse_bvh(
    text: str | bytes, path: str | Path = "<string>",
    positions: BVHPositions | str = BVHPositions.AUTO,
) -> BVHFile:
    """Parse BVH text.

    Args:
        text: the file's content (str, or bytes which must be UTF-8).
        path: the name used in error messages; its stem becomes the skeleton's name.
        positions: "add", "replace" or "auto" (`ikviewer.formats.bvh_positions`); the one
            used is ``skeleton.metadata["bvh_positions"]`` ("add" or "replace").

    Returns:
        The skeleton and its motion (frames numbered 1..F, rotations in radians).

    Raises:
        TruncatedFileError: the data rows end early (fewer than ``Frames:``, or a last row cut
            short); ``partial`` is a `BVHFile` of the complete rows (None when there are none).
        SkeletonFormatError: for every other problem, with the 1-based line number.
        UsageError: an unknown `positions`.
    """
    convention = BVHPositions.parse(positions)
    path_text = str(path)
    if isinstance(text, bytes):
        text = decode(text, path_text)
    text = text.removeprefix("\ufeff")
    check_text(text, path_text)
    parser = _Parser(text, path_text)
    motion_start = parser.parse_hierarchy()
    n_dofs = parser.n_dofs()
    if n_dofs == 0:
        raise parser.error(motion_start, "the hierarchy declares no channels")
    try:
        values, frame_time = parser.parse_motion(motion_start, n_dofs)
    except _TruncatedMotion as cut:
        partial = _motion(parser, path_text, cut.values, cut.frame_time, convention)
        raise TruncatedFileError(path_text, cut.line, cut.message,
                                 partial if partial.motion.n_frames else None) from None
    return _motion(parser, path_text, values, frame_time, convention)


def _motion(parser: _Parser, path: str, values: np.ndarray, frame_time: float,
            convention: BVHPositions) -> BVHFile:
    """The skeleton (convention chosen from `values`, degrees) and its motion in radians."""
    skeleton = parser.build_with_positions(Path(path).stem, values, convention)
    rotation = skeleton.rotation_mask()
    values[:, rotation] = np.radians(values[:, rotation])
    motion = Motion(
        skeleton=skeleton,
        frames=values,
        frame_numbers=np.arange(1, values.shape[0] + 1),
        frame_time_s=frame_time,
    )
    return BVHFile(skeleton, motion)


def read_bvh(path: str | Path, positions: BVHPositions | str = BVHPositions.AUTO) -> BVHFile:
    """Read a BVH file (never modifies it).

    Args:
        path: the file.
        positions: "add", "replace" or "auto", as for `parse_bvh`.

    Returns:
        The skeleton (named after the file's stem) and its motion.

    Raises:
        SkeletonFormatError: when the file cannot be read or is not valid BVH.
    """
    return parse_bvh(read_bytes(path), path, positions)


# ---- writer --------------------------------------------------------------------------------


def _is_end_site(skeleton: Skeleton, bone: Bone) -> bool:
    """True for a bone written as an ``End Site``: listed in the metadata a BVH reader leaves,
    else a DOF-less leaf named ``<parent>_end`` (or ``_end2``, ...)."""
    if bone.is_root or bone.dofs or bone.children:
        return False
    listed = skeleton.metadata.get("bvh_end_sites")
    if listed is not None:
        return bone.name in listed  # type: ignore[operator]
    return re.fullmatch(re.escape(skeleton.bones[bone.parent].name) + r"_end\d*",
                        bone.name) is not None


def _file_offset(skeleton: Skeleton, bone: Bone) -> np.ndarray:
    """The OFFSET to write: the file's own for a joint read as "replace", else the offset."""
    kept = skeleton.metadata.get("bvh_file_offsets", {})
    return np.asarray(kept.get(bone.name, bone.offset), dtype=float)  # type: ignore[union-attr]


def _channel_order(bone: Bone) -> list[int]:
    """Positions (into ``bone.dofs``) in the order the channels must be written.

    The listed order of rotation channels *is* the product order, so rotations follow
    ``bone.rotation_order``; when the stored order already agrees, nothing moves.
    """
    rotations = [k for k, d in enumerate(bone.dofs) if d.is_rotation]
    by_order = sorted(rotations, key=lambda k: bone.rotation_order.index("xyz"[bone.dofs[k].axis]))
    if rotations == by_order:
        return list(range(len(bone.dofs)))
    return [k for k, d in enumerate(bone.dofs) if not d.is_rotation] + by_order


def _check_writable(motion: Motion) -> None:
    skeleton = motion.skeleton
    if skeleton.n_dofs == 0:
        raise UsageError("BVH needs at least one channel; this skeleton has no DOFs")
    for bone in skeleton.bones:
        if not np.allclose(bone.axis_rotation, np.eye(3)):
            raise UsageError(
                f"bone {bone.name} has an axis frame (ASF 'axis'); BVH joints have none"
            )
        name = bone.name
        if not name or " ".join(_TOKEN.findall(name)) != name or _BRACES & set(name):
            raise UsageError(f"bone name {bone.name!r} cannot be written to BVH")
    if not np.isfinite(motion.frames).all():
        raise PoseError("the motion holds NaN or infinite values; BVH cannot store them")


def format_bvh(motion: Motion, decimals: int | None = None) -> str:
    """BVH text (LF line ends, tab indentation) for a motion of a BVH-style skeleton.

    The position convention is the one the skeleton was read with: a joint read as
    "replace" gets its file OFFSET back (``metadata["bvh_file_offsets"]``) and its channel
    values unchanged, so reading the text with the same convention gives the same numbers.

    Args:
        motion: frames in radians; its skeleton must have identity axis frames.
        decimals: None: 15 significant digits (decimal inputs come back unchanged); else that
            many digits after the point for OFFSETs and values (Frame Time: 10 digits).

    Returns:
        The whole file. Rotation channels are written in each bone's rotation order, values
        in degrees.

    Raises:
        UsageError: when the skeleton cannot be expressed in BVH (axis frames, odd names).
        PoseError: when the motion holds NaN or infinite values.
    """
    _check_writable(motion)
    if decimals is None:
        def number(v: float) -> str:
            return _NUMBER_FORMAT % v
    else:
        if not 0 <= decimals <= 17:
            raise UsageError(f"decimals must be 0..17, got {decimals}")

        def number(v: float) -> str:
            return f"{round(v, decimals) + 0.0:.{decimals}f}"  # + 0.0: no "-0.000"
    skeleton = motion.skeleton
    out = ["HIERARCHY"]
    columns: list[int] = []
    events: list[tuple[int, bool]] = [(0, True)]  # (bone, opening?) walked depth-first
    depth = 0
    while events:
        index, opening = events.pop()
        bone = skeleton.bones[index]
        if not opening:
            depth -= 1
            out.append("\t" * depth + "}")
            continue
        pad = "\t" * depth
        if _is_end_site(skeleton, bone):
            out.append(pad + "End Site")
        else:
            out.append(pad + ("ROOT " if bone.is_root else "JOINT ") + bone.name)
        out.append(pad + "{")
        offset = _file_offset(skeleton, bone)
        out.append(pad + "\tOFFSET " + " ".join(number(v) for v in offset.tolist()))
        if not _is_end_site(skeleton, bone):
            order = _channel_order(bone)
            names = " ".join(_DOF_TO_CHANNEL[bone.dofs[k]] for k in order)
            out.append(pad + f"\tCHANNELS {len(order)}" + (f" {names}" if names else ""))
            columns.extend(int(skeleton.dof_start[index]) + k for k in order)
        depth += 1
        events.append((index, False))
        events.extend((child, True) for child in reversed(bone.children))
    values = np.array(motion.frames[:, columns], dtype=float)
    rotation = skeleton.rotation_mask()[columns]
    values[:, rotation] = np.degrees(values[:, rotation])
    out.append("MOTION")
    out.append(f"Frames: {motion.n_frames}")
    frame_time = motion.frame_time_s
    out.append("Frame Time: " + (_NUMBER_FORMAT % frame_time if decimals is None else
                                 f"{frame_time:.10g}"))
    out.extend(" ".join(number(v) for v in row) for row in values.tolist())
    return "\n".join(out) + "\n"


def write_bvh(
    path: str | Path, motion: Motion, protect: tuple[str | Path, ...] = (),
    decimals: int | None = None,
) -> None:
    """Write `motion` as a BVH file atomically.

    Args:
        path: destination.
        motion: what to write (see `format_bvh`).
        protect: paths that must never be overwritten (the opened input files).
        decimals: as for `format_bvh`.

    Raises:
        UsageError: when `path` is protected, its folder is missing, or the skeleton cannot be
            expressed in BVH.
        PoseError: when the motion holds NaN or infinite values.
    """
    atomic_write_text(path, format_bvh(motion, decimals), protect)
