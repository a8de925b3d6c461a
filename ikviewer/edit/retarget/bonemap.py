"""Bone maps between two skeletons: target bone -> source bone, from humanoid roles or JSON.

The automatic map pairs bones of the same role and side (`ikviewer.model.humanoid`). A chain
role (spine, neck, hand, each finger) is mapped end to end: with n target and m source bones,
k = min(n, m) pairs, the first with the first and the last with the last, the others spread
evenly (``round(j (n - 1) / (k - 1))`` on each side); the bones of the longer chain left out
follow their parent rigidly.

The JSON form (``--save-map``, ``--map``) is ``{"map": {"target_bone": "source_bone", ...},
"unmapped": [target bones without a source]}``; a plain ``{"target_bone": "source_bone"}``
object is read too.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

from ikviewer.errors import UsageError
from ikviewer.fileio import atomic_write_text, read_json_file
from ikviewer.model.bone_names import Side
from ikviewer.model.humanoid import BoneRole, Humanoid, Role, humanoid_of
from ikviewer.model.skeleton import Skeleton

_CHAIN_ROLES = (Role.SPINE, Role.NECK, Role.HAND, Role.THUMB, Role.INDEX, Role.MIDDLE,
                Role.RING, Role.PINKY, Role.FINGER)
_SIDES: tuple[Side | None, ...] = (None, Side.LEFT, Side.RIGHT)


@dataclass(frozen=True)
class BoneMap:
    """Which source bone drives each target bone.

    Attributes:
        pairs: {target bone: source bone} (read-only), in the target's tree order.
        unmapped: target bones (End Sites excluded) that no source bone drives.
        shared_roles: the roles (``"left foot"``, ``"spine"``) both skeletons have.
        mapped_roles: those of `shared_roles` the map covers.
    """

    pairs: Mapping[str, str]
    unmapped: tuple[str, ...] = ()
    shared_roles: tuple[str, ...] = ()
    mapped_roles: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        object.__setattr__(self, "pairs", MappingProxyType(dict(self.pairs)))

    @property
    def coverage(self) -> float:
        """Share of the roles both skeletons have that the map covers (1.0 when none)."""
        return len(self.mapped_roles) / len(self.shared_roles) if self.shared_roles else 1.0

    def to_json(self) -> dict:
        """``{"map": {...}, "unmapped": [...]}``."""
        return {"map": dict(self.pairs), "unmapped": list(self.unmapped)}


def _role_key(role: BoneRole) -> str:
    return f"{role.side.value} {role.role.value}" if role.side else role.role.value


def _spread(count: int, k: int) -> list[int]:
    """k indices from 0 to count - 1, first and last included, evenly spread."""
    if k == 1:
        return [0]
    return [round(j * (count - 1) / (k - 1)) for j in range(k)]


def _real_bones(skeleton: Skeleton) -> list[str]:
    """Bone names without BVH End Sites (DOF-less leaves below the root)."""
    return [b.name for b in skeleton.bones
            if b.is_root or b.dofs or b.children]


def roles_of(skeleton: Skeleton) -> Humanoid:
    """The humanoid reading of `skeleton` (cached on it)."""
    return humanoid_of(skeleton)


def auto_map(source: Skeleton, target: Skeleton) -> BoneMap:
    """The map by humanoid roles (see the module docstring)."""
    found_s, found_t = roles_of(source), roles_of(target)
    pairs: dict[str, str] = {}
    shared, mapped = set(), set()
    for role in Role:
        for side in _SIDES:
            chain_t, chain_s = found_t.chain(role, side), found_s.chain(role, side)
            if not chain_t or not chain_s:
                continue
            key = _role_key(BoneRole(role, side))
            shared.add(key)
            k = min(len(chain_t), len(chain_s)) if role in _CHAIN_ROLES else 1
            for i, j in zip(_spread(len(chain_t), k), _spread(len(chain_s), k), strict=True):
                pairs[chain_t[i]] = chain_s[j]
            mapped.add(key)
    return _complete(source, target, pairs, shared, mapped)


def _complete(source: Skeleton, target: Skeleton, pairs: Mapping[str, str],
              shared: set[str] | None = None, mapped: set[str] | None = None) -> BoneMap:
    """A `BoneMap` in target tree order, with its unmapped bones and role coverage."""
    ordered = {name: pairs[name] for name in target.names if name in pairs}
    if shared is None:  # a map read from a file: the roles its pairs cover
        found_s, found_t = roles_of(source), roles_of(target)
        keys_t = {_role_key(r) for r in found_t.roles.values()}
        keys_s = {_role_key(r) for r in found_s.roles.values()}
        shared = keys_t & keys_s
        mapped = {_role_key(found_t.roles[t]) for t in ordered if t in found_t.roles
                  and _role_key(found_t.roles[t]) in shared}
    unmapped = tuple(name for name in _real_bones(target) if name not in ordered)
    return BoneMap(ordered, unmapped, tuple(sorted(shared)), tuple(sorted(mapped or ())))


def read_map(path: str | Path, source: Skeleton, target: Skeleton) -> BoneMap:
    """A map saved by `write_map` (or a plain ``{target: source}`` object), checked against
    both skeletons.

    Raises:
        UsageError: unreadable JSON, a name that is not a bone of its skeleton, a non-string.
    """
    data = read_json_file(path, "bone map")
    pairs = data.get("map", data) if isinstance(data, dict) else None
    if isinstance(data, dict) and "map" in data and not isinstance(data.get("unmapped", []),
                                                                    list):
        raise UsageError(f"{path}: \"unmapped\" must be a list of bone names")
    if not isinstance(pairs, dict):
        raise UsageError(f"{path}: expected {{\"map\": {{\"target_bone\": \"source_bone\", "
                         "...}}}")
    clean = {}
    for target_bone, source_bone in pairs.items():
        if target_bone == "unmapped" and "map" not in data:
            continue
        if not isinstance(source_bone, str):
            raise UsageError(f"{path}: map[{target_bone!r}] must be a source bone name")
        if not target.has_bone(target_bone):
            raise UsageError(f"{path}: {target_bone!r} is not a bone of the target "
                             f"{target.name!r}")
        if not source.has_bone(source_bone):
            raise UsageError(f"{path}: {source_bone!r} (for {target_bone!r}) is not a bone of "
                             f"the source {source.name!r}")
        clean[target_bone] = source_bone
    return _complete(source, target, clean)


def write_map(path: str | Path, bone_map: BoneMap, protect: tuple[str | Path, ...] = ()) -> None:
    """Save `bone_map` as JSON, atomically."""
    import json

    atomic_write_text(path, json.dumps(bone_map.to_json(), indent=2) + "\n", protect)
