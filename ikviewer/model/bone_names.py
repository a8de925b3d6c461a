"""Bone names: the side a name says (left, right or none), its mirror name, its naming family.

Pure string rules over a skeleton's names; `ikviewer.model.humanoid` builds the humanoid roles
on top of them. The side markers understood, first match wins:

1. ``Left``/``Right`` in any case as a word or camel-case part: ``LeftUpLeg``, ``mHipLeft``,
   ``left_foot``, ``mixamorig:RightHand``;
2. a one-letter ``L``/``R`` (either case) set off by ``.``, ``_``, ``-`` or a space:
   ``thigh.L``, ``Shoulder_R``, ``calf_l``, ``L_Hand``, ``Bip01 L Thigh``;
3. a camel-case ``l``/``r``/``L``/``R`` prefix before a capital: ``lThigh``, ``rShin``,
   ``LHipJoint``, ``LThumb``;
4. CMU ASF's lower-case prefix on its own bone words: ``lfemur``, ``rhumerus``, ``ltoes``;
5. a capital ``L``/``R`` ending a lower-case word: ``ThighL``, ``HandR``.

The mirror name swaps the marker in the same style (``Left``<->``Right``, ``l``<->``r``,
``.L``<->``.R``) and is only given when the skeleton has that name.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from enum import Enum
from typing import NamedTuple


class Side(str, Enum):
    """Which side of the body a bone is on; centre bones have no side (None)."""

    LEFT = "left"
    RIGHT = "right"

    @property
    def other(self) -> Side:
        """The opposite side."""
        return Side.RIGHT if self is Side.LEFT else Side.LEFT


class NameFamily(str, Enum):
    """The naming scheme of a skeleton, recognised from its bone names (see `name_family`)."""

    CMU_ASF = "CMU ASF"
    CMU_BVH = "CMU BVH"
    MIXAMO = "Mixamo"
    LAFAN1 = "LaFAN1/Ubisoft"
    BANDAI_NAMCO = "Bandai-Namco"
    SECOND_LIFE = "Second Life"
    LTHIGH = "lThigh-style (Poser, classic Second Life)"
    LEFT_UP_LEG = "LeftUpLeg-style (MotionBuilder, Blender)"
    OTHER = "other"


class SideMarker(NamedTuple):
    """Where a name says its side: ``name[start:end]`` is the marker text."""

    side: Side
    start: int
    end: int


_CMU_WORDS = ("femur", "tibia", "foot", "toes", "hipjoint", "clavicle", "humerus", "radius",
              "wrist", "hand", "fingers", "thumb")
_WORD = re.compile(r"(?:^|(?<=[^A-Za-z])|(?<=[a-z]))(Left|Right|LEFT|RIGHT)"
                   r"|(?:^|(?<=[^A-Za-z]))(left|right)")
_LETTER = re.compile(r"(?:^|(?<=[._\- ]))([LRlr])(?=$|[._\- ])")
_CAMEL_PREFIX = re.compile(r"^([LRlr])(?=[A-Z][a-z0-9])")
_CMU_PREFIX = re.compile(r"^([lr])(?=(?:" + "|".join(_CMU_WORDS) + r")$)")
_CAMEL_SUFFIX = re.compile(r"(?<=[a-z])([LR])$")
_SWAP = {"Left": "Right", "Right": "Left", "LEFT": "RIGHT", "RIGHT": "LEFT", "left": "right",
         "right": "left", "L": "R", "R": "L", "l": "r", "r": "l"}


def _namespace_end(name: str) -> int:
    """Index where the name proper starts after a ``namespace:`` prefix (mixamorig:Hips)."""
    return name.rfind(":") + 1


def side_marker(name: str) -> SideMarker | None:
    """The side a bone name says and where (the rules of the module docstring), or None."""
    start = _namespace_end(name)
    bare = name[start:]
    for pattern in (_WORD, _LETTER, _CAMEL_PREFIX, _CMU_PREFIX, _CAMEL_SUFFIX):
        match = pattern.search(bare)
        if match:
            group = next(g for g in range(1, (match.lastindex or 1) + 1) if match.group(g))
            text = match.group(group)
            side = Side.LEFT if text.lower().startswith("l") else Side.RIGHT
            return SideMarker(side, start + match.start(group), start + match.end(group))
    return None


def side_of(name: str) -> Side | None:
    """`Side.LEFT`, `Side.RIGHT`, or None for a centre (or unsided) bone name."""
    marker = side_marker(name)
    return marker.side if marker else None


def strip_side(name: str) -> str:
    """The name without its namespace and side marker, lower case, letters and digits only:
    ``mixamorig:LeftUpLeg`` -> ``upleg``, ``Shoulder_L`` -> ``shoulder``, ``lfemur`` ->
    ``femur``."""
    marker = side_marker(name)
    if marker:
        name = name[:marker.start] + name[marker.end:]
    name = name[_namespace_end(name):]
    return re.sub(r"[^a-z0-9]", "", name.lower())


def mirror_name(name: str, names: Iterable[str]) -> str | None:
    """The name of `name`'s mirror bone among `names`, or None.

    Args:
        name: a bone name.
        names: every bone name of the skeleton.

    Returns:
        The name with its side marker swapped (same style) when the skeleton has it (an exact
        match first, else one that differs only in case); None for a centre bone or when the
        skeleton has no such bone.
    """
    marker = side_marker(name)
    if marker is None:
        return None
    swapped = name[:marker.start] + _SWAP[name[marker.start:marker.end]] + name[marker.end:]
    pool = list(names)
    if swapped in pool:
        return swapped
    folded = {other.lower(): other for other in pool}
    return folded.get(swapped.lower())


def mirror_names(names: Sequence[str]) -> dict[str, str]:
    """{bone: its mirror bone} for every sided bone of `names` whose mirror is there too."""
    out = {}
    for name in names:
        other = mirror_name(name, names)
        if other is not None and other != name:
            out[name] = other
    return out


_SL_BENTO = re.compile(r"^m(?:Pelvis|Torso|Chest|Neck|Head|Spine\d|[A-Z]\w*(?:Left|Right))$")


def name_family(names: Iterable[str]) -> NameFamily:
    """The naming family of a skeleton's bone names.

    Checked in this order: any ``mixamorig:`` prefix -> Mixamo; Second Life Bento names
    (``mPelvis``, ``mHipLeft``, ``mSpine1``, ``mHandIndex1Left``) -> Second Life; ``root`` with
    ``lfemur``/``lhumerus`` -> CMU ASF; ``UpperLeg_L``/``LowerLeg_L``/``Toes_L`` -> Bandai-Namco;
    ``LHipJoint``/``LeftHipJoint``, or ``LowerBack`` with ``LeftUpLeg``, or ``LThumb`` -> CMU BVH;
    ``LeftToe`` with ``Spine2`` and no ``LeftToeBase`` -> LaFAN1; ``LeftToeBase`` with
    ``Spine2`` -> Mixamo (prefix removed); ``lThigh``/``lShin``/``lShldr`` -> lThigh-style;
    other ``LeftUpLeg`` skeletons -> LeftUpLeg-style; else other.
    """
    pool = list(names)
    if any(re.match(r"^mixamorig\d*:", name) for name in pool):
        return NameFamily.MIXAMO
    bare = {name[_namespace_end(name):] for name in pool}
    if sum(bool(_SL_BENTO.match(name)) for name in bare) >= 2:
        return NameFamily.SECOND_LIFE
    lower = {name.lower() for name in bare}
    if "root" in lower and ({"lfemur", "rfemur"} & lower or {"lhumerus", "rhumerus"} & lower):
        return NameFamily.CMU_ASF
    if {"upperleg_l", "lowerleg_l", "toes_l", "upperleg_r"} & lower:
        return NameFamily.BANDAI_NAMCO
    if ({"lhipjoint", "lefthipjoint", "rhipjoint", "righthipjoint", "lthumb", "rthumb"} & lower
            or {"lowerback", "leftupleg"} <= lower):
        return NameFamily.CMU_BVH
    if "leftupleg" in lower and "spine2" in lower:
        return NameFamily.LAFAN1 if "lefttoebase" not in lower else NameFamily.MIXAMO
    if {"lthigh", "rthigh", "lshin", "lshldr"} & lower:
        return NameFamily.LTHIGH
    if "leftupleg" in lower or "rightupleg" in lower:
        return NameFamily.LEFT_UP_LEG
    return NameFamily.OTHER
