"""Acclaim ASF skeleton files: read into a `Skeleton` and write one back.

Conventions (see `ikviewer.model.skeleton` for the FK formulas):

* Bones are reordered into tree order (depth-first from ``root``, children in the order the
  ``:hierarchy`` lines list them). A bone's ``offset`` is its parent's ``length * direction``;
  ``direction`` is kept as written (world coordinates at rest).
* ``axis ax ay az XYZ`` gives C = Rz(az) Ry(ay) Rx(ax) (the token lists the application order)
  and the same order for M: rotation_order is the token reversed ("XYZ" -> "zyx").
* The root's DOFs are its ``order`` channels in the listed order; its rotations are applied in
  the listed order too (RX RY RZ -> M = Rz Ry Rx). Its C comes from ``orientation`` + ``axis``.
  The root's offset is zero: the AMC translation is the root position. The ASF ``position`` is
  kept in ``Skeleton.metadata["asf_root_position"]`` for writing the file back.
* ``:units length L`` keeps the file's numbers and sets ``Units.metres_per_unit`` to
  (1/L) * 2.54/100, the CMU convention (file lengths are inches scaled by L).
* Limits are stored in value units: radians for rotations (converted from degrees when the file
  says ``angle deg``, the default), file length units for translations. ``axis`` and
  ``orientation`` follow ``:units angle`` too and are stored in degrees (``Bone.axis_deg``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np

from ikviewer.errors import SkeletonFormatError, TruncatedFileError, UsageError
from ikviewer.fileio import atomic_write_text
from ikviewer.formats._text import (
    check_text,
    is_number,
    parse_int,
    read_text,
    split_lines,
    strip_comment,
    tokens,
)
from ikviewer.model.skeleton import Bone, Dof, Skeleton, Units

_DOF_TOKENS = {d.value: d for d in Dof}
_ANGLE_UNITS = {"deg": "deg", "degree": "deg", "degrees": "deg",
                "rad": "rad", "radian": "rad", "radians": "rad"}


@dataclass
class _Line:
    number: int
    tokens: list[str]


@dataclass
class _Section:
    keyword: str
    number: int
    lines: list[_Line] = field(default_factory=list)
    raw: list[str] = field(default_factory=list)


@dataclass
class _RawBone:
    number: int
    fields: dict[str, _Line] = field(default_factory=dict)
    limit_tokens: list[tuple[int, str]] = field(default_factory=list)
    last_field: str = ""


class _Parser:
    """One parse of one ASF text; holds the path for error messages."""

    def __init__(self, path: str) -> None:
        self.path = path

    def error(self, line: int, message: str) -> SkeletonFormatError:
        return SkeletonFormatError(self.path, line, message)

    # ---- numbers and tokens -------------------------------------------------------------
    def number(self, token: str, line: int, what: str, allow_inf: bool = False) -> float:
        try:
            value = float(token)
        except ValueError:
            raise self.error(line, f"{what}: expected a number, found {token!r}") from None
        if math.isnan(value) or (math.isinf(value) and not allow_inf):
            raise self.error(line, f"{what}: {token!r} is not a finite number")
        return value

    def numbers(self, line: _Line, count: int, what: str) -> list[float]:
        values = line.tokens[1:]
        if len(values) != count:
            raise self.error(
                line.number, f"{what}: expected {count} numbers, found {len(values)}"
            )
        return [self.number(t, line.number, what) for t in values]

    def axis_token(self, token: str, line: int) -> str:
        upper = token.upper()
        if sorted(upper) != ["X", "Y", "Z"]:
            raise self.error(line, f"axis order must be a permutation of XYZ, found {token!r}")
        return upper

    def dofs(self, names: list[str], line: int, what: str) -> tuple[Dof, ...]:
        out: list[Dof] = []
        for name in names:
            dof = _DOF_TOKENS.get(name.lower())
            if dof is None:
                hint = " (length DOFs are not supported)" if name.lower() == "l" else ""
                raise self.error(line, f"{what}: unknown DOF {name!r}{hint}")
            if dof in out:
                raise self.error(line, f"{what}: DOF {name!r} listed twice")
            out.append(dof)
        return tuple(out)

    # ---- sections -----------------------------------------------------------------------
    def sections(self, lines: list[str]) -> dict[str, _Section]:
        found: dict[str, _Section] = {}
        current: _Section | None = None
        for number, raw in enumerate(lines, start=1):
            text = strip_comment(raw).strip()
            if text.startswith(":"):
                head = tokens(text[1:])
                if not head:
                    raise self.error(number, "empty keyword ':'")
                keyword = head[0].lower()
                if keyword in found:
                    raise self.error(
                        number, f"repeated :{keyword} section (first at line "
                        f"{found[keyword].number})"
                    )
                current = _Section(keyword, number)
                found[keyword] = current
                rest = head[1:]
                if rest:
                    current.lines.append(_Line(number, rest))
                    current.raw.append(" ".join(rest))
                continue
            if current is not None and current.keyword == "documentation":
                current.raw.append(text)
                continue
            line_tokens = tokens(raw)
            if not line_tokens:
                continue
            if current is None:
                raise self.error(number, f"expected a keyword line such as ':name', found "
                                 f"{line_tokens[0]!r}")
            current.lines.append(_Line(number, line_tokens))
        return found

    def units(self, section: _Section | None) -> Units:
        if section is None:
            return Units()
        length, mass, angle, metres = 1.0, 1.0, "deg", None
        for line in section.lines:
            toks = line.tokens
            if len(toks) % 2:
                raise self.error(line.number, f":units: {toks[-1]!r} has no value")
            for key, value in zip(toks[::2], toks[1::2], strict=True):
                key = key.lower()
                if key == "length":
                    length = self.number(value, line.number, "units length")
                    if length <= 0:
                        raise self.error(line.number, "units length must be positive")
                    metres = (1.0 / length) * 2.54 / 100.0
                elif key == "mass":
                    mass = self.number(value, line.number, "units mass")
                elif key == "angle":
                    if value.lower() not in _ANGLE_UNITS:
                        raise self.error(line.number, f"units angle must be deg or rad, "
                                         f"found {value!r}")
                    angle = _ANGLE_UNITS[value.lower()]
                # other unit keys (e.g. time) carry nothing the model uses
        return Units(length=length, angle=angle, mass=mass, metres_per_unit=metres)

    def root(self, section: _Section | None, last_line: int) -> dict[str, object]:
        if section is None:
            raise self.error(last_line, "missing :root section")
        values: dict[str, object] = {
            "order": (), "axis": "XYZ", "position": (0.0, 0.0, 0.0),
            "orientation": (0.0, 0.0, 0.0),
        }
        seen: set[str] = set()
        for line in section.lines:
            key = line.tokens[0].lower()
            if key in seen:
                raise self.error(line.number, f":root field {key!r} given twice")
            seen.add(key)
            if key == "order":
                values["order"] = self.dofs(line.tokens[1:], line.number, "root order")
            elif key == "axis":
                if len(line.tokens) != 2:
                    raise self.error(line.number, "root axis: expected one token such as XYZ")
                values["axis"] = self.axis_token(line.tokens[1], line.number)
            elif key in ("position", "orientation"):
                values[key] = tuple(self.numbers(line, 3, f"root {key}"))
            else:
                raise self.error(line.number, f"unknown :root field {line.tokens[0]!r}")
        return values

    def raw_bones(self, section: _Section | None, last_line: int) -> list[_RawBone]:
        if section is None:
            raise self.error(last_line, "missing :bonedata section")
        bones: list[_RawBone] = []
        current: _RawBone | None = None
        for line in section.lines:
            key = line.tokens[0].lower()
            if key == "begin" and len(line.tokens) == 1:
                if current is not None:
                    raise self.error(line.number, f"'begin' before the 'end' of the bone "
                                     f"begun at line {current.number}")
                current = _RawBone(line.number)
            elif key == "end" and len(line.tokens) == 1:
                if current is None:
                    raise self.error(line.number, "'end' without 'begin'")
                bones.append(current)
                current = None
            elif current is None:
                raise self.error(line.number, f"expected 'begin', found {line.tokens[0]!r}")
            elif key in ("id", "name", "direction", "length", "axis", "dof", "limits",
                         "bodymass", "cofmass"):
                if key in current.fields:
                    raise self.error(line.number, f"bone field {key!r} given twice")
                current.fields[key] = line
                current.last_field = key
                if key == "limits":
                    current.limit_tokens.extend((line.number, t) for t in line.tokens[1:])
            elif current.last_field == "limits" and is_number(line.tokens[0]):
                current.limit_tokens.extend((line.number, t) for t in line.tokens)
            else:
                raise self.error(line.number, f"unknown bone field {line.tokens[0]!r}")
        if current is not None:
            end = section.lines[-1].number
            raise self.error(end, f"truncated file: the bone begun at line {current.number} "
                             "has no 'end'")
        return bones

    def bone_fields(self, raw: _RawBone, angle_scale: float) -> dict[str, object]:
        for required in ("name", "direction", "length", "axis"):
            if required not in raw.fields:
                raise self.error(raw.number, f"the bone begun here has no {required!r}")
        out: dict[str, object] = {"line": raw.number}
        name_line = raw.fields["name"]
        if len(name_line.tokens) != 2:
            raise self.error(name_line.number, "name: expected one name without spaces")
        out["name"] = name_line.tokens[1]
        if "id" in raw.fields:
            id_line = raw.fields["id"]
            if len(id_line.tokens) != 2 or parse_int(id_line.tokens[1]) is None:
                raise self.error(id_line.number, "id: expected one integer")
        out["direction"] = self.numbers(raw.fields["direction"], 3, "direction")
        length = self.numbers(raw.fields["length"], 1, "length")[0]
        if length < 0:
            raise self.error(raw.fields["length"].number, "length must not be negative")
        out["length"] = length
        axis_line = raw.fields["axis"]
        if len(axis_line.tokens) != 5:
            raise self.error(axis_line.number, "axis: expected three angles and an order "
                             "such as XYZ")
        out["axis_deg"] = [self.number(t, axis_line.number, "axis") for t in axis_line.tokens[1:4]]
        out["axis_order"] = self.axis_token(axis_line.tokens[4], axis_line.number)
        dofs: tuple[Dof, ...] = ()
        if "dof" in raw.fields:
            dof_line = raw.fields["dof"]
            dofs = self.dofs(dof_line.tokens[1:], dof_line.number, "dof")
        out["dofs"] = dofs
        out["limits"] = self.limits(raw, dofs, angle_scale)
        extras: dict[str, tuple[float, ...]] = {}
        for key in ("bodymass", "cofmass"):
            if key in raw.fields:
                line = raw.fields[key]
                if len(line.tokens) < 2:
                    raise self.error(line.number, f"{key}: expected a number")
                extras[key] = tuple(self.number(t, line.number, key) for t in line.tokens[1:])
        out["extras"] = extras
        return out

    def limits(self, raw: _RawBone, dofs: tuple[Dof, ...], angle_scale: float) -> np.ndarray:
        if "limits" not in raw.fields:
            return np.tile([-np.inf, np.inf], (len(dofs), 1))
        line = raw.fields["limits"].number
        if len(raw.limit_tokens) != 2 * len(dofs):
            raise self.error(line, f"limits: expected {len(dofs)} (min max) pairs for "
                             f"{len(dofs)} DOFs, found {len(raw.limit_tokens) / 2:g}")
        values = [self.number(t, n, "limits", allow_inf=True) for n, t in raw.limit_tokens]
        pairs = np.array(values, dtype=float).reshape(len(dofs), 2)
        for k, (low, high) in enumerate(pairs):
            if low > high:
                raise self.error(line, f"limits: minimum {low:g} above maximum {high:g} "
                                 f"for DOF {dofs[k].value}")
        scale = np.array([angle_scale if d.is_rotation else 1.0 for d in dofs])
        return pairs * scale[:, None]

    def hierarchy(
        self, section: _Section | None, names: dict[str, int], last_line: int
    ) -> tuple[dict[str, list[str]], dict[str, tuple[str, int]]]:
        """Children per bone (file order) and each child's (parent, line)."""
        if section is None:
            raise self.error(last_line, "missing :hierarchy section")
        children: dict[str, list[str]] = {name: [] for name in names}
        children["root"] = []
        parent_of: dict[str, tuple[str, int]] = {}
        state = "before"
        for line in section.lines:
            toks = line.tokens
            single = toks[0].lower() if len(toks) == 1 else ""
            if state == "before":
                if single != "begin":
                    raise self.error(line.number, f":hierarchy must start with 'begin', "
                                     f"found {toks[0]!r}")
                state = "inside"
                continue
            if state == "after":
                raise self.error(line.number, f"text after the :hierarchy 'end': {toks[0]!r}")
            if single == "end":
                state = "after"
                continue
            parent = toks[0]
            if parent not in children and parent.lower() == "root":
                parent = "root"  # the root's name is a keyword, written in either case
            if parent not in children:
                raise self.error(line.number, f"unknown parent {parent!r} in :hierarchy")
            for child in toks[1:]:
                if child.lower() == "root" and child not in names:
                    raise self.error(line.number, "the root cannot be a child in :hierarchy")
                if child not in names:
                    raise self.error(line.number, f"unknown bone {child!r} in :hierarchy")
                if child in parent_of:
                    first_parent, first_line = parent_of[child]
                    raise self.error(line.number, f"bone {child!r} already has parent "
                                     f"{first_parent!r} (line {first_line})")
                if child == parent:
                    raise self.error(line.number, f"cycle in :hierarchy: {child!r} is its "
                                     "own parent")
                parent_of[child] = (parent, line.number)
                children[parent].append(child)
        if state != "after":
            end = section.lines[-1].number if section.lines else section.number
            raise self.error(end, "truncated file: :hierarchy has no 'end'")
        return children, parent_of

    def tree_order(
        self,
        children: dict[str, list[str]],
        parent_of: dict[str, tuple[str, int]],
        bone_lines: dict[str, int],
    ) -> list[str]:
        order: list[str] = []
        stack = ["root"]
        while stack:
            name = stack.pop()
            order.append(name)
            stack.extend(reversed(children[name]))
        reached = set(order)
        for name, line in bone_lines.items():
            if name in reached:
                continue
            if name not in parent_of:
                raise self.error(line, f"bone {name!r} is not reachable from root (it has "
                                 "no parent in :hierarchy)")
            walk, cursor = [name], name
            while cursor in parent_of:
                cursor = parent_of[cursor][0]
                if cursor in walk:
                    cycle = [*walk[walk.index(cursor):], cursor]
                    raise self.error(parent_of[cursor][1], "cycle in :hierarchy: "
                                     + " -> ".join(reversed(cycle)))
                walk.append(cursor)
            raise self.error(line, f"bone {name!r} is not reachable from root (its "
                             f"ancestor {cursor!r} has no parent)")
        return order


def _root_rotation_order(dofs: tuple[Dof, ...]) -> str:
    """Product order from the root's channels: listed order = application order."""
    applied = [d.value[1] for d in dofs if d.is_rotation]
    applied += [a for a in "xyz" if a not in applied]
    return "".join(reversed(applied))


def parse_asf(text: str, path: str | Path = "<string>") -> Skeleton:
    """Parse ASF text into a `Skeleton` in tree order.

    Args:
        text: the whole file.
        path: used in error messages and as the default skeleton name.

    Returns:
        The skeleton (``source_format="asf"``).

    Raises:
        TruncatedFileError: the file ends before its :hierarchy is closed and the problem is
            on its last line (say ``length`` cut to ``lengt``).
        SkeletonFormatError: for every other problem, with the 1-based line number.
    """
    path = str(path)
    check_text(text, path)
    lines = split_lines(text)
    try:
        return _parse_lines(lines, path)
    except SkeletonFormatError as error:
        last_content = max((n for n, raw in enumerate(lines, 1) if tokens(raw)), default=0)
        if not 0 < last_content <= error.line or not _ends_early(lines):
            raise
        reason = error.message.removeprefix("truncated file: ")
        raise TruncatedFileError(
            path, last_content, f"the file looks truncated: it ends here, before the end of "
            f":hierarchy ({reason})"
        ) from None


def _ends_early(lines: list[str]) -> bool:
    """True for an ASF cut off: it has begun :root or :bonedata, and no 'end' closes a
    :hierarchy section."""
    begun = inside = False
    for raw in lines:
        words = [w.lower() for w in tokens(raw)]
        if words[:1] in ([":root"], [":bonedata"]):
            begun = True
        elif words[:1] == [":hierarchy"]:
            inside = True
        elif inside and words == ["end"]:
            return False
    return begun


def _parse_lines(lines: list[str], path: str) -> Skeleton:
    """`parse_asf` on split lines."""
    parser = _Parser(path)
    if not any(tokens(line) for line in lines):
        raise parser.error(1, "empty file")
    last_line = len(lines) - 1 if len(lines) > 1 and not lines[-1] else len(lines)
    sections = parser.sections(lines)
    units = parser.units(sections.get("units"))
    angle_scale = math.pi / 180.0 if units.angle == "deg" else 1.0
    axis_to_deg = angle_scale * 180.0 / math.pi  # `axis`/`orientation` follow :units angle too
    root = parser.root(sections.get("root"), last_line)
    raw_bones = parser.raw_bones(sections.get("bonedata"), last_line)
    fields = [parser.bone_fields(raw, angle_scale) for raw in raw_bones]
    by_name: dict[str, int] = {}
    for k, bone in enumerate(fields):
        name = str(bone["name"])
        if name == "root" or name in by_name:
            first = fields[by_name[name]]["line"] if name in by_name else "the :root section"
            raise parser.error(int(bone["line"]), f"duplicate bone name {name!r} (first: "
                               f"{'line ' if name in by_name else ''}{first})")
        by_name[name] = k
    children, parent_of = parser.hierarchy(sections.get("hierarchy"), by_name, last_line)
    order = parser.tree_order(children, parent_of, {n: int(fields[k]["line"])
                                                     for n, k in by_name.items()})
    index = {name: i for i, name in enumerate(order)}
    root_dofs: tuple[Dof, ...] = root["order"]  # type: ignore[assignment]
    bones = [Bone.create(
        "root", 0, -1, tuple(index[c] for c in children["root"]),
        axis_deg=np.multiply(root["orientation"], axis_to_deg),
        axis_order=str(root["axis"]), dofs=root_dofs,
        rotation_order=_root_rotation_order(root_dofs),
    )]
    tails = {"root": np.zeros(3)}
    for name in order[1:]:
        f = fields[by_name[name]]
        tails[name] = float(f["length"]) * np.asarray(f["direction"], dtype=float)
        parent = parent_of[name][0]
        bones.append(Bone.create(
            name, index[name], index[parent], tuple(index[c] for c in children[name]),
            offset=tails[parent], direction=f["direction"],  # type: ignore[arg-type]
            length=float(f["length"]),  # type: ignore[arg-type]
            axis_deg=np.multiply(f["axis_deg"], axis_to_deg),
            axis_order=str(f["axis_order"]), dofs=f["dofs"],  # type: ignore[arg-type]
            rotation_order=str(f["axis_order"])[::-1].lower(),
            limits=f["limits"],  # type: ignore[arg-type]
        ))
    name_section = sections.get("name")
    skeleton_name = " ".join(t for line in name_section.lines for t in line.tokens) \
        if name_section is not None else ""
    version_section = sections.get("version")
    version = " ".join(t for line in version_section.lines for t in line.tokens) \
        if version_section is not None else ""
    doc_section = sections.get("documentation")
    documentation = "\n".join(doc_section.raw).strip("\n") if doc_section is not None else ""
    metadata = {
        "asf_version": version,
        "asf_root_position": tuple(root["position"]),  # type: ignore[arg-type]
        "asf_bone_extras": MappingProxyType({
            n: MappingProxyType(fields[k]["extras"]) for n, k in by_name.items()
            if fields[k]["extras"]
        }),
    }
    return Skeleton(
        name=skeleton_name or (Path(path).stem if path != "<string>" else "skeleton"),
        bones=tuple(bones), units=units, source_format="asf",
        documentation=documentation, metadata=metadata,
    )


def read_asf(path: str | Path) -> Skeleton:
    """Read an ASF file (never modifies it).

    Raises:
        SkeletonFormatError: unreadable file, invalid UTF-8, or any format problem.
    """
    return parse_asf(read_text(path), path)


# ---- writing ------------------------------------------------------------------------------
def _num(value: float) -> str:
    return format(float(value), ".15g")


def _check_name(name: str) -> None:
    if not name or any(c.isspace() or c in "#()," for c in name) or name.startswith(":") \
            or name.lower() in ("begin", "end"):
        raise UsageError(f"bone name {name!r} cannot be written to an ASF file")


def _writable_axis_order(bone: Bone) -> str:
    """The ASF axis token for a bone, or UsageError when its M order cannot be expressed."""
    if bone.rotation_order == bone.axis_order[::-1].lower():
        return bone.axis_order
    if np.allclose(bone.axis_deg, 0.0):  # C = I: any token gives the same C
        return bone.rotation_order[::-1].upper()
    raise UsageError(f"bone {bone.name}: rotation order {bone.rotation_order!r} does not match "
                     f"its axis order {bone.axis_order!r}; ASF cannot express it")


def format_asf(skeleton: Skeleton) -> str:
    """ASF text that `parse_asf` reads back to the same skeleton.

    Raises:
        UsageError: when the skeleton has a shape ASF cannot express (a bone offset that is not
            its parent's tail, as in most BVH files; a root with an offset or a length).
    """
    root = skeleton.root
    if np.any(root.offset != 0) or root.length != 0:
        raise UsageError("the root has an offset or a length; ASF cannot express it")
    applied = [d.value[1] for d in root.dofs if d.is_rotation]
    if [a for a in root.rotation_order[::-1] if a in applied] != applied:
        raise UsageError("the root's channel order does not match its rotation order; "
                         "ASF cannot express it")
    units = skeleton.units
    angle_scale = 180.0 / math.pi if units.angle == "deg" else 1.0
    axis_scale = angle_scale * math.pi / 180.0  # degrees (Bone.axis_deg) to the file's unit
    out = ["# ASF written by ikviewer"]
    version = str(skeleton.metadata.get("asf_version", "") or "1.10")
    out.append(f":version {version}")
    name = " ".join(skeleton.name.replace("#", " ").split()) or "skeleton"
    out.append(f":name {name}")
    out.append(":units")
    out.append(f"  mass {_num(units.mass)}")
    if units.metres_per_unit is not None or units.length != 1.0:
        out.append(f"  length {_num(units.length)}")
    out.append(f"  angle {units.angle}")
    if skeleton.documentation:
        out.append(":documentation")
        for line in skeleton.documentation.split("\n"):
            line = line.replace("#", " ").strip()
            out.append("  " + (line if not line.startswith(":") else "." + line[1:]))
    out.append(":root")
    out.append("  order " + " ".join(d.value.upper() for d in root.dofs))
    out.append(f"  axis {root.axis_order}")
    position = skeleton.metadata.get("asf_root_position", (0.0, 0.0, 0.0))
    out.append("  position " + " ".join(_num(v) for v in position))  # type: ignore[union-attr]
    out.append("  orientation " + " ".join(_num(v * axis_scale) for v in root.axis_deg))
    out.append(":bonedata")
    extras_by_bone = skeleton.metadata.get("asf_bone_extras", {})
    for bone in skeleton.bones[1:]:
        _check_name(bone.name)
        parent = skeleton.bones[bone.parent]
        if not np.allclose(bone.offset, parent.tail, rtol=0.0, atol=1e-9):
            raise UsageError(f"bone {bone.name}: its offset is not its parent's tail; "
                             "ASF cannot express it")
        token = _writable_axis_order(bone)
        out.append("  begin")
        out.append(f"    id {bone.index}")
        out.append(f"    name {bone.name}")
        out.append("    direction " + " ".join(_num(v) for v in bone.direction))
        out.append(f"    length {_num(bone.length)}")
        out.append("    axis " + " ".join(_num(v * axis_scale) for v in bone.axis_deg)
                   + f" {token}")
        if bone.dofs:
            out.append("    dof " + " ".join(d.value for d in bone.dofs))
            for k, (dof, (low, high)) in enumerate(zip(bone.dofs, bone.limits, strict=True)):
                scale = angle_scale if dof.is_rotation else 1.0
                pair = f"({_num(low * scale)} {_num(high * scale)})"
                out.append(("    limits " if k == 0 else "           ") + pair)
        extras = extras_by_bone.get(bone.name, {}) if isinstance(extras_by_bone, Mapping) else {}
        for key, values in extras.items():
            out.append(f"    {key} " + " ".join(_num(v) for v in values))
        out.append("  end")
    out.append(":hierarchy")
    out.append("  begin")
    for bone in skeleton.bones:
        if bone.children:
            out.append(f"    {bone.name} " + " ".join(skeleton.bones[c].name
                                                     for c in bone.children))
    out.append("  end")
    return "\n".join(out) + "\n"


def write_asf(path: str | Path, skeleton: Skeleton, protect: tuple[str | Path, ...] = ()) -> None:
    """Write `skeleton` as an ASF file atomically, refusing to overwrite any `protect` path."""
    atomic_write_text(path, format_asf(skeleton), protect)
