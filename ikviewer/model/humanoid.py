"""Humanoid roles of a skeleton's bones (hips, spine, neck, head, arms, legs, fingers), found
from the names and the hierarchy together, for any naming family.

The names say which bones are knees and elbows; the hierarchy says the rest, so a family
nobody listed still maps. A bone's *role* is where it sits in the body; for a chain (spine,
neck, fingers) its index counts from the body outwards. The rule, in order:

1. Lower legs: sided bones whose name (side and namespace removed, see
   `bone_names.strip_side`) is ``leg`` or has ``shin``, ``tibia``, ``knee``, ``calf``,
   ``lowerleg``, ``lowleg``; forearms: names with ``forearm``, ``lowerarm``, ``lowarm``,
   ``radius``, ``elbow``, ``ulna``. Where a side has several, the one with the deepest
   subtree wins (twist bones are leaves).
2. Its parent is the upper leg (upper arm); the upper arm's parent is the shoulder (clavicle)
   when it is a sided bone. Down the chain, following the child with the deepest subtree:
   foot then toes below the lower leg, hand below the forearm.
3. Hips: the lowest common ancestor of the two upper legs (one leg: its nearest unsided
   ancestor; no legs: the root).
4. Head: the highest unsided bone below the hips whose name has ``head`` (not ``headtop``,
   ``headend``, ``head_end``); neck: the bones between the hips and the head whose names have
   ``neck``; spine: the other bones on that path, hips excluded. Without a head, the path goes
   to the deepest neck bone, or to the top of the arms' attachment.
5. The hand continues down main children whose names have ``hand`` (CMU ASF: lwrist, lhand);
   fingers: chains below each hand bone, by ``thumb``, ``index``, ``middle``, ``ring``,
   ``pinky``/``little``; other chains below the hand are ``finger``.

End Sites (DOF-less leaves of a BVH file) never get a role.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum
from types import MappingProxyType

from ikviewer.model.bone_names import NameFamily, Side, name_family, side_of, strip_side
from ikviewer.model.skeleton import Skeleton


class Role(str, Enum):
    """Where a bone sits in a humanoid body."""

    HIPS = "hips"
    SPINE = "spine"
    NECK = "neck"
    HEAD = "head"
    SHOULDER = "shoulder"
    UPPER_ARM = "upper_arm"
    FOREARM = "forearm"
    HAND = "hand"
    UPPER_LEG = "upper_leg"
    LOWER_LEG = "lower_leg"
    FOOT = "foot"
    TOES = "toes"
    THUMB = "thumb"
    INDEX = "index"
    MIDDLE = "middle"
    RING = "ring"
    PINKY = "pinky"
    FINGER = "finger"


SIDED_ROLES = (Role.SHOULDER, Role.UPPER_ARM, Role.FOREARM, Role.HAND, Role.UPPER_LEG,
               Role.LOWER_LEG, Role.FOOT, Role.TOES)
FINGER_ROLES = (Role.THUMB, Role.INDEX, Role.MIDDLE, Role.RING, Role.PINKY, Role.FINGER)


@dataclass(frozen=True)
class BoneRole:
    """One bone's role: `role`, `side` (None for centre bones), `index` in its chain."""

    role: Role
    side: Side | None = None
    index: int = 0

    def label(self) -> str:
        """``"left lower_leg"``, ``"spine 2"``, ``"right index 1"``."""
        words = ([self.side.value] if self.side else []) + [self.role.value]
        if self.role in (Role.SPINE, Role.NECK, Role.HAND) or self.role in FINGER_ROLES:
            words.append(str(self.index))
        return " ".join(words)


@dataclass(frozen=True)
class Humanoid:
    """The humanoid reading of a skeleton.

    Attributes:
        family: the naming family of its bone names.
        roles: {bone name: BoneRole} for every bone that has a role (read-only).
        missing: the body parts not found, e.g. ``("head", "left toes")``.
    """

    family: NameFamily
    roles: Mapping[str, BoneRole] = field(default_factory=dict)
    missing: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "roles", MappingProxyType(dict(self.roles)))

    def chain(self, role: Role, side: Side | None = None) -> tuple[str, ...]:
        """The bones with `role` (and `side`) ordered by index: the spine, a finger, ..."""
        found = [(r.index, name) for name, r in self.roles.items()
                 if r.role is role and r.side is side]
        return tuple(name for _, name in sorted(found))

    def bone(self, role: Role, side: Side | None = None, index: int = 0) -> str | None:
        """The bone with that role, side and index, or None."""
        chain = self.chain(role, side)
        return chain[index] if index < len(chain) else None

    @property
    def is_humanoid(self) -> bool:
        """True when hips, both upper and lower legs and both forearms were found."""
        needed = [(Role.HIPS, None)] + [(role, side) for side in Side
                                         for role in (Role.UPPER_LEG, Role.LOWER_LEG,
                                                      Role.FOREARM)]
        return all(self.bone(role, side) for role, side in needed)


_LOWER_LEG = re.compile(r"^(?:leg\d*|.*(?:shin|tibia|knee|calf|lowerleg|lowleg|loleg).*)$")
_FOREARM = re.compile(r".*(?:forearm|lowerarm|lowarm|loarm|radius|elbow|ulna).*")
_HEAD = re.compile(r"head")
_NOT_HEAD = re.compile(r"headtop|headend|headnub|headsite")
_NECK = re.compile(r"neck")
_FINGERS = ((Role.THUMB, re.compile(r"thumb")), (Role.INDEX, re.compile(r"index")),
            (Role.MIDDLE, re.compile(r"middle")), (Role.RING, re.compile(r"ring")),
            (Role.PINKY, re.compile(r"pinky|little|small")))


class _Tree:
    """Parents, children and subtree depths of a name list."""

    def __init__(self, names: Sequence[str], parents: Sequence[int], ends: set[int]) -> None:
        self.names, self.parents, self.ends = list(names), list(parents), ends
        self.children: list[list[int]] = [[] for _ in names]
        for index, parent in enumerate(parents):
            if parent >= 0:
                self.children[parent].append(index)
        self.depth = [0] * len(names)
        for index in reversed(range(len(names))):  # tree order: children after parents
            kids = [self.depth[k] + 1 for k in self.children[index] if k not in ends]
            self.depth[index] = max(kids, default=0)

    def ancestors(self, index: int) -> list[int]:
        """Parent, grandparent, ... of `index`."""
        out = []
        while self.parents[index] >= 0:
            index = self.parents[index]
            out.append(index)
        return out

    def main_child(self, index: int | None) -> int | None:
        """The child (not an End Site) with the deepest subtree, or None."""
        if index is None:
            return None
        kids = [k for k in self.children[index] if k not in self.ends]
        return max(kids, key=lambda k: self.depth[k], default=None)

    def descendants(self, index: int) -> list[int]:
        out, stack = [], list(self.children[index])
        while stack:
            k = stack.pop()
            out.append(k)
            stack.extend(self.children[k])
        return out


def _pick(tree: _Tree, pattern: re.Pattern[str], side: Side) -> int | None:
    found = [i for i, name in enumerate(tree.names) if i not in tree.ends
             and side_of(name) is side and pattern.fullmatch(strip_side(name))]
    return max(found, key=lambda i: (tree.depth[i], -i), default=None)


def _limbs(tree: _Tree, roles: dict[int, BoneRole]) -> dict[Side, int]:
    """Rules 1-2; returns each side's upper leg."""
    upper_legs = {}
    for side in Side:
        knee = _pick(tree, _LOWER_LEG, side)
        if knee is not None:
            roles[knee] = BoneRole(Role.LOWER_LEG, side)
            if tree.parents[knee] >= 0:
                upper_legs[side] = tree.parents[knee]
                roles[tree.parents[knee]] = BoneRole(Role.UPPER_LEG, side)
            foot = tree.main_child(knee)
            toes = tree.main_child(foot)
            for index, role in ((foot, Role.FOOT), (toes, Role.TOES)):
                if index is not None:
                    roles[index] = BoneRole(role, side)
        elbow = _pick(tree, _FOREARM, side)
        if elbow is not None:
            roles[elbow] = BoneRole(Role.FOREARM, side)
            upper = tree.parents[elbow]
            if upper >= 0:
                roles[upper] = BoneRole(Role.UPPER_ARM, side)
                shoulder = tree.parents[upper]
                if shoulder >= 0 and side_of(tree.names[shoulder]) is side:
                    roles[shoulder] = BoneRole(Role.SHOULDER, side)
            _hand(tree, tree.main_child(elbow), side, roles)
    return upper_legs


def _finger_role(tree: _Tree, index: int) -> Role | None:
    base = strip_side(tree.names[index])
    return next((r for r, pattern in _FINGERS if pattern.search(base)), None)


def _hand(tree: _Tree, hand: int | None, side: Side, roles: dict[int, BoneRole]) -> None:
    """The hand below the forearm, continued by main children named ``hand`` (CMU ASF's
    lwrist -> lhand), then rule 5 below every bone of it."""
    chain = []
    while hand is not None and (not chain or (
            "hand" in strip_side(tree.names[hand]) and _finger_role(tree, hand) is None)):
        roles[hand] = BoneRole(Role.HAND, side, len(chain))
        chain.append(hand)
        hand = tree.main_child(hand)
    for bone in chain:
        _fingers(tree, bone, side, roles)


def _fingers(tree: _Tree, hand: int, side: Side, roles: dict[int, BoneRole]) -> None:
    """Rule 5: every chain below a hand bone, named by its first bone."""
    for start in tree.children[hand]:
        if start in tree.ends or start in roles:
            continue
        role = _finger_role(tree, start) or Role.FINGER
        index, bone = 0, start
        while bone is not None:
            roles[bone] = BoneRole(role, side, index)
            index, bone = index + 1, tree.main_child(bone)


def _hips(tree: _Tree, upper_legs: dict[Side, int]) -> int:
    """Rule 3."""
    legs = list(upper_legs.values())
    if len(legs) == 2:
        left = [legs[0], *tree.ancestors(legs[0])]
        right = {legs[1], *tree.ancestors(legs[1])}
        return next(i for i in left if i in right)
    if legs:
        return next((i for i in tree.ancestors(legs[0]) if side_of(tree.names[i]) is None), 0)
    return 0


def _axis(tree: _Tree, hips: int, roles: dict[int, BoneRole]) -> None:
    """Rule 4: head, neck and spine on the path up from the hips."""
    below = [i for i in tree.descendants(hips) if i not in tree.ends and i not in roles
             and side_of(tree.names[i]) is None]
    heads = [i for i in below if _HEAD.search(strip_side(tree.names[i]))
             and not _NOT_HEAD.search(strip_side(tree.names[i]))]
    necks = [i for i in below if _NECK.search(strip_side(tree.names[i]))]
    top = min(heads, key=lambda i: len(tree.ancestors(i)), default=None)
    if top is not None:
        roles[top] = BoneRole(Role.HEAD)
    else:
        shoulders = [i for i, r in roles.items() if r.role in (Role.SHOULDER, Role.UPPER_ARM)]
        ends = necks or [tree.parents[i] for i in shoulders]
        top = max(ends, key=lambda i: len(tree.ancestors(i)), default=None)
        if top is None:
            return
    path = [top, *tree.ancestors(top)]
    if hips not in path:
        return
    path = list(reversed(path[: path.index(hips)]))  # hips excluded, body outwards
    spine = neck = 0
    for index in path:
        if index in roles:
            continue
        if index in necks:
            roles[index], neck = BoneRole(Role.NECK, None, neck), neck + 1
        else:
            roles[index], spine = BoneRole(Role.SPINE, None, spine), spine + 1


def _missing(roles: Iterable[BoneRole]) -> tuple[str, ...]:
    have = {(r.role, r.side) for r in roles}
    wanted = [(Role.HIPS, None), (Role.SPINE, None), (Role.NECK, None), (Role.HEAD, None)]
    wanted += [(role, side) for side in Side for role in SIDED_ROLES]
    return tuple(f"{side.value} {role.value}" if side else role.value
                 for role, side in wanted if (role, side) not in have)


def find_humanoid(names: Sequence[str], parents: Sequence[int],
                  end_sites: Iterable[int] = ()) -> Humanoid:
    """The humanoid roles of a skeleton given as names and parent indices (the module rule).

    Args:
        names: bone names in tree order (parents before children).
        parents: parent index of each bone, -1 for the root.
        end_sites: indices of BVH End Sites (never given a role).

    Returns:
        A `Humanoid` with the family, the roles found and the parts missing.
    """
    if len(names) != len(parents):
        raise ValueError(f"{len(names)} names but {len(parents)} parents")
    tree = _Tree(names, parents, set(end_sites))
    roles: dict[int, BoneRole] = {}
    hips = _hips(tree, _limbs(tree, roles)) if names else None
    if hips is not None:
        roles[hips] = BoneRole(Role.HIPS)
        _axis(tree, hips, roles)
    by_name = {tree.names[i]: role for i, role in sorted(roles.items())}
    return Humanoid(name_family(names), by_name, _missing(by_name.values()))


def humanoid_of(skeleton: Skeleton) -> Humanoid:
    """`find_humanoid` over a skeleton; DOF-less leaves (BVH End Sites) get no role."""
    return skeleton.cached("humanoid", lambda: find_humanoid(
        skeleton.names, [bone.parent for bone in skeleton.bones],
        [bone.index for bone in skeleton.bones
         if not bone.dofs and not bone.children and not bone.is_root]))
