"""Immutable skeleton: bones in tree order with offsets, tails, axis frames, DOFs and limits.

One model serves ASF and BVH. For bone ``i`` with parent ``p`` (column vectors):

    G_i     = G_p @ C_i @ M_i @ C_i.T                  (world rotation; G_root's parent = I)
    start_i = start_p + G_p @ (offset_i + t_i)         (t_i: the bone's translation DOFs)
    end_i   = start_i + G_i @ (length_i * direction_i)

``C_i`` is the bone's axis frame (ASF ``axis``; identity for BVH) and ``M_i`` the product of
its rotation DOFs in ``rotation_order`` (``"zyx"`` means Rz @ Ry @ Rx; absent DOFs are zero).
For ASF, ``offset_i`` is the parent's ``length * direction``; for BVH it is the joint's
OFFSET. Rotation DOF values are radians; lengths and translations are in the file's units.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from enum import Enum
from types import MappingProxyType
from typing import TypeVar

import numpy as np

from ikviewer.errors import ChainError

T = TypeVar("T")


class Dof(str, Enum):
    """A degree of freedom: translation or rotation about a coordinate axis of the bone."""

    TX = "tx"
    TY = "ty"
    TZ = "tz"
    RX = "rx"
    RY = "ry"
    RZ = "rz"

    @property
    def is_rotation(self) -> bool:
        """True for rx, ry, rz."""
        return self.value[0] == "r"

    @property
    def axis(self) -> int:
        """0, 1, 2 for x, y, z."""
        return "xyz".index(self.value[1])


@dataclass(frozen=True)
class Units:
    """The units a file declares.

    Attributes:
        length: the ASF ``:units length`` factor as written (1.0 when absent).
        angle: "deg" or "rad", how the file writes angles.
        mass: the ASF ``:units mass`` value as written (1.0 when absent).
        metres_per_unit: metres per file length unit when the file says how (CMU ASF:
            (1/length) * 2.54/100), else None.
    """

    length: float = 1.0
    angle: str = "deg"
    mass: float = 1.0
    metres_per_unit: float | None = None


def _readonly(array: np.ndarray, shape: tuple[int, ...] | None = None) -> np.ndarray:
    out = np.array(array, dtype=float)
    if shape is not None and out.shape != shape:
        raise ValueError(f"expected shape {shape}, got {out.shape}")
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class Bone:
    """One bone (ASF) or joint (BVH). Build with `Bone.create`; never mutate.

    Attributes:
        name: unique name.
        index: position in `Skeleton.bones` (tree order, parents first).
        parent: parent index, -1 for the root.
        children: child indices in file order.
        offset: (3,) from the parent's start to this start, in the parent's frame.
        direction: (3,) unit vector (or zeros) of the bone in its own rest frame.
        length: bone length in file units (0 allowed).
        axis_rotation: (3, 3) the axis frame C.
        axis_deg: (3,) the angles C was built from, in degrees (an ASF file that says
            ``angle rad`` has them converted).
        axis_order: the ASF axis token, e.g. "XYZ" (x applied first: C = Rz Ry Rx).
        dofs: the bone's DOFs in the order their values are stored (the file's order).
        rotation_order: product order of M, left to right ("zyx" = Rz @ Ry @ Rx).
        limits: (len(dofs), 2) lower/upper per DOF in value units (radians for rotations);
            -inf/inf where free.
    """

    name: str
    index: int
    parent: int
    children: tuple[int, ...]
    offset: np.ndarray
    direction: np.ndarray
    length: float
    axis_rotation: np.ndarray
    axis_deg: np.ndarray
    axis_order: str
    dofs: tuple[Dof, ...]
    rotation_order: str
    limits: np.ndarray

    @staticmethod
    def create(
        name: str,
        index: int,
        parent: int,
        children: tuple[int, ...] = (),
        offset: np.ndarray | tuple[float, float, float] = (0.0, 0.0, 0.0),
        direction: np.ndarray | tuple[float, float, float] = (0.0, 0.0, 0.0),
        length: float = 0.0,
        axis_deg: np.ndarray | tuple[float, float, float] = (0.0, 0.0, 0.0),
        axis_order: str = "XYZ",
        dofs: tuple[Dof | str, ...] = (),
        rotation_order: str = "zyx",
        limits: np.ndarray | None = None,
    ) -> Bone:
        """Validate and freeze a bone; C is built from ``axis_deg`` and ``axis_order``."""
        from ikviewer.kinematics.rotations import euler_to_matrix

        dof_tuple = tuple(Dof(d) for d in dofs)
        if len(set(dof_tuple)) != len(dof_tuple):
            raise ValueError(f"bone {name}: repeated DOF in {[d.value for d in dof_tuple]}")
        order = rotation_order.lower()
        if sorted(order) != ["x", "y", "z"]:
            raise ValueError(f"bone {name}: rotation order must use x, y, z once: {order!r}")
        token = axis_order.upper()
        if sorted(token) != ["X", "Y", "Z"]:
            raise ValueError(f"bone {name}: axis order must use X, Y, Z once: {axis_order!r}")
        axis_deg_arr = _readonly(axis_deg, (3,))
        # The token lists the application order (XYZ: x first), so the product reads reversed.
        product_order = token[::-1].lower()
        angles = np.radians([axis_deg_arr["xyz".index(a)] for a in product_order])
        c_matrix = euler_to_matrix(angles, product_order)
        if limits is None:
            limits_arr = np.tile([-np.inf, np.inf], (len(dof_tuple), 1))
        else:
            limits_arr = np.array(limits, dtype=float).reshape(len(dof_tuple), 2)
        return Bone(
            name=name,
            index=index,
            parent=parent,
            children=tuple(children),
            offset=_readonly(offset, (3,)),
            direction=_readonly(direction, (3,)),
            length=float(length),
            axis_rotation=_readonly(c_matrix, (3, 3)),
            axis_deg=axis_deg_arr,
            axis_order=token,
            dofs=dof_tuple,
            rotation_order=order,
            limits=_readonly(limits_arr, (len(dof_tuple), 2)),
        )

    @property
    def tail(self) -> np.ndarray:
        """(3,) start-to-end vector in the bone's own frame: ``length * direction``."""
        return self.length * self.direction

    @property
    def is_root(self) -> bool:
        """True for the root bone."""
        return self.parent < 0


@dataclass(frozen=True, eq=False)
class Skeleton:
    """An immutable tree of bones in tree order (every parent before its children).

    Attributes:
        name: the skeleton's name (ASF ``:name``, BVH file stem).
        bones: bones in tree order; ``bones[0]`` is the root.
        units: what the file declared.
        source_format: "asf" or "bvh".
        documentation: ASF ``:documentation`` text ('' if none).
        metadata: format-specific extras a writer needs to reproduce the file and FK ignores
            (ASF: ``asf_version``, ``asf_root_position``, ``asf_bone_extras``); empty by default.
        dof_start: (n_bones + 1,) int; bone i's values are ``values[dof_start[i]:dof_start[i+1]]``.
    """

    name: str
    bones: tuple[Bone, ...]
    units: Units = Units()
    source_format: str = "asf"
    documentation: str = ""
    metadata: Mapping[str, object] = field(default_factory=dict)
    dof_start: np.ndarray = field(init=False, repr=False)
    _by_name: dict[str, int] = field(init=False, repr=False)
    _cache: dict[str, object] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not self.bones:
            raise ValueError("a skeleton needs at least one bone")
        by_name: dict[str, int] = {}
        for i, bone in enumerate(self.bones):
            if bone.index != i:
                raise ValueError(f"bone {bone.name} has index {bone.index}, expected {i}")
            if bone.name in by_name:
                raise ValueError(f"duplicate bone name {bone.name!r}")
            if i == 0:
                if bone.parent != -1:
                    raise ValueError("bones[0] must be the root (parent -1)")
            elif not 0 <= bone.parent < i:
                raise ValueError(f"bone {bone.name}: parent must come before it (tree order)")
            by_name[bone.name] = i
        for bone in self.bones:
            expected = tuple(b.index for b in self.bones if b.parent == bone.index)
            if tuple(sorted(bone.children)) != tuple(sorted(expected)):
                raise ValueError(f"bone {bone.name}: children do not match parents")
        counts = [len(b.dofs) for b in self.bones]
        dof_start = np.concatenate([[0], np.cumsum(counts)]).astype(int)
        dof_start.setflags(write=False)
        object.__setattr__(self, "metadata", MappingProxyType(dict(self.metadata)))
        object.__setattr__(self, "dof_start", dof_start)
        object.__setattr__(self, "_by_name", by_name)
        object.__setattr__(self, "_cache", {})

    def cached(self, key: str, build: Callable[[], T]) -> T:
        """Memoise a value derived from this (immutable) skeleton, e.g. an FK plan."""
        if key not in self._cache:
            self._cache[key] = build()
        return self._cache[key]  # type: ignore[return-value]

    @property
    def n_bones(self) -> int:
        """Number of bones (BVH: joints and End Sites)."""
        return len(self.bones)

    @property
    def n_dofs(self) -> int:
        """Total number of DOF values in a pose."""
        return int(self.dof_start[-1])

    @property
    def root(self) -> Bone:
        """The root bone."""
        return self.bones[0]

    @property
    def names(self) -> tuple[str, ...]:
        """Bone names in tree order."""
        return tuple(b.name for b in self.bones)

    def has_bone(self, name: str) -> bool:
        """True if a bone called `name` exists."""
        return name in self._by_name

    def index(self, name: str) -> int:
        """Index of the bone called `name`.

        Raises:
            ChainError: when there is no such bone.
        """
        try:
            return self._by_name[name]
        except KeyError:
            raise ChainError(f"no bone named {name!r} in skeleton {self.name!r}") from None

    def bone(self, name: str) -> Bone:
        """The bone called `name` (raises `ChainError` when absent)."""
        return self.bones[self.index(name)]

    def dof_slice(self, bone_index: int) -> slice:
        """Slice of the flat pose vector holding bone `bone_index`'s values."""
        return slice(int(self.dof_start[bone_index]), int(self.dof_start[bone_index + 1]))

    def ancestors(self, bone_index: int) -> list[int]:
        """Indices from `bone_index` up to the root, both included."""
        path = [bone_index]
        while self.bones[path[-1]].parent >= 0:
            path.append(self.bones[path[-1]].parent)
        return path

    def limits(self) -> np.ndarray:
        """(n_dofs, 2) lower/upper limits of every value (radians for rotations); a new
        array each call (built once: the clip editor asks for it per plant and batch)."""
        return self.cached("limits", self._limits).copy()

    def _limits(self) -> np.ndarray:
        if self.n_dofs == 0:
            return np.zeros((0, 2))
        return np.concatenate([b.limits for b in self.bones if b.dofs], axis=0)

    def rotation_mask(self) -> np.ndarray:
        """(n_dofs,) bool, True where the value is a rotation (radians); a new array each
        call (built once)."""
        return self.cached("rotation_mask", lambda: np.array(
            [d.is_rotation for b in self.bones for d in b.dofs], dtype=bool)).copy()
