"""The compiled kernel's arguments declared once (`ARGS`); everything else derives from it.

`ARGS` names every argument of the kernel's entry in order, with its kind and its group.
From it come: the named tuples of the groups (e.g. `Goals`: ``goals.pos_bones``, what a
kernel that takes a group reads), the slot of each argument in the int64 pack (`SLOT`) and
of each float in the float64 array (`FLOAT_INDEX`), the Python packer (`Pack`, which checks
every argument's type by name), and the kernels' reads: ``units.argument(pack, "x_sub")``
in a kernel is the argument at its slots, ``units.group_at(pack, "goals")`` its group's
named tuple, both made from `SLOT` and `FLOAT_INDEX` when the kernel compiles (nothing else
spells a slot out; tests/test_compiled_abi.py reads every argument back). numpy only here:
importing this module never imports numba.

The pack: slots 0-1 hold the address and length of the float64 array of the float
arguments; then, in `ARGS` order, an array takes 1 + ndim slots (its address, then its
shape), an int or a bool one slot, a float none (it is in the float array).

Adding a goal kind to the compiled path (the numpy engine first: one file in ik/goals/):
1. its tables here: one `Arg` per array, in group "goals" when fixed for the problem (its
   bones, which DOFs move it, ...) or "frame" when per frame (its targets, (L, ...));
2. one kernel function for its residual and Jacobian rows (the row goals': goal_rows.py,
   called from `goal_rows.row_terms` in `kernels._evaluate`; `_system` copies the rows), reading
   its tables by name (``goals.row_bones``); its rows counted in `work_dims`;
3. its tables filled in `compiled.CompiledEngine` from the engine's `Engine.tables()`.
"""

from __future__ import annotations

import ctypes
from collections import namedtuple
from typing import NamedTuple

import numpy as np


class Arg(NamedTuple):
    """One argument of the kernel's entry."""

    name: str
    kind: str  # f/i/b/s + ndim: a C-contiguous float64/int64/bool/int8 array; or a scalar:
    # "float", "int", "bool"
    group: str  # the named tuple the kernels read it through (see GROUPS)
    written: bool = False  # an int or bool the entry writes back into the pack


# The groups, in `ARGS`' order.
GROUPS = ("frame", "outputs", "fk", "goals", "options", "call", "entry", "units")

ARGS: tuple[Arg, ...] = (
    # frame: per live frame (L, ...): values, targets, bounds, and the progress history
    Arg("x_sub", "f2", "frame"),  # (L, n_sub) the values, updated in place
    Arg("position_target", "f3", "frame"),  # (L, mp, 3)
    Arg("rotation_target", "f4", "frame"),  # (L, mo, 3, 3)
    Arg("weights", "f2", "frame"),  # (L, m) per goal
    Arg("lower", "f2", "frame"),  # (L, n) the moving DOFs' bounds for this run
    Arg("upper", "f2", "frame"),
    Arg("reference", "f2", "frame"),  # (L, n) the posture's reference
    Arg("trust", "f1", "frame"),  # (L,) the step's length factor
    Arg("recent", "f2", "frame"),  # (L, window) the stall ring
    Arg("best_before", "f1", "frame"),  # (L,) the best total before the ring
    Arg("count", "int", "frame", written=True),  # entries of the stall history so far
    Arg("iterations", "i1", "frame"),  # (L,) done since the start
    Arg("total", "f1", "frame"),  # (L,) the weighted total at x_sub
    Arg("reached", "b1", "frame"),
    Arg("settled", "b1", "frame"),
    Arg("approach_pull", "b1", "frame"),  # the posture pulls on the way
    Arg("release", "b1", "frame"),  # the limits are released by their multipliers
    Arg("point_target", "f3", "frame"),  # (L, R, 3) the row goals' (pole, aim, com) points
    # outputs: what a call leaves for the caller
    Arg("rotation", "f4", "outputs"),  # (L, nb + 1, 3, 3) the frames at x_sub
    Arg("start", "f3", "outputs"),  # (L, nb, 3)
    Arg("tip", "f3", "outputs"),  # (L, nb, 3)
    Arg("position_error", "f3", "outputs"),  # (L, mp, 3)
    Arg("rotation_error", "f3", "outputs"),  # (L, mo, 3)
    Arg("status", "s1", "outputs"),  # (L,) 0 live, 1 reached, 2 stalled
    Arg("log", "f2", "outputs"),  # (n_iterations, L) the total after each iteration
    Arg("row_error", "f2", "outputs"),  # (L, kx) the row goals' unweighted rows
    Arg("row_measure", "f2", "outputs"),  # (L, R) their angles (radians) or distances
    Arg("row_reached", "b2", "outputs"),  # (L, R)
    # fk: the skeleton as `kernels._fk` reads it (`compiled.fk_tables`)
    Arg("rot_value", "i2", "fk"),
    Arg("rot_axis", "i2", "fk"),
    Arg("axis_frame", "f3", "fk"),
    Arg("plain", "i1", "fk"),
    Arg("offset", "f2", "fk"),
    Arg("trans_value", "i2", "fk"),
    Arg("parents", "i1", "fk"),
    Arg("tail_axis", "f2", "fk"),
    # goals: the problem's fixed tables (`Engine.tables`)
    Arg("dof_bone", "i1", "goals"),  # (n,) per moving DOF
    Arg("is_rotation", "b1", "goals"),
    Arg("anchor_ints", "i1", "goals"),  # (12,) see `compiled._anchor_tables`
    Arg("anchor_floats", "f2", "goals"),  # (5, 3)
    Arg("moving", "i1", "goals"),  # (n,) value index of each moving DOF
    Arg("pos_goals", "i1", "goals"),  # (mp,) goal index of each position part
    Arg("pos_bones", "i1", "goals"),
    Arg("pos_depends", "f2", "goals"),  # (mp, n)
    Arg("row_p", "i1", "goals"),  # the position parts with rows in the system
    Arg("rot_goals", "i1", "goals"),
    Arg("rot_bones", "i1", "goals"),
    Arg("rot_depends", "f2", "goals"),
    Arg("row_o", "i1", "goals"),
    Arg("column_scale", "f1", "goals"),  # (n,)
    Arg("posture_gain", "f1", "goals"),  # (n,) zeros without a posture
    Arg("posture_full", "f1", "goals"),
    # the row goals (R terms, kx rows; `compiled._row_tables`, `goal_rows`)
    Arg("row_kind", "i1", "goals"),  # (R,) 0 pole, 1 aim, 2 com
    Arg("row_goal", "i1", "goals"),  # (R,) goal index (its weight)
    Arg("row_start", "i1", "goals"),  # (R,) its first row
    Arg("row_count", "i1", "goals"),  # (R,) its rows
    Arg("row_bones", "i2", "goals"),  # (R, 2) pole: bone, parent; aim: bone, -1
    Arg("row_masks", "f3", "goals"),  # (R, 2, n) pole: hip, limb; aim: the bone's
    Arg("row_axis", "f2", "goals"),  # (R, 3) aim: the axis in the bone's frame
    Arg("row_select", "i2", "goals"),  # (R, 3) com: its axes (row_count of them)
    Arg("row_ends", "i2", "goals"),  # (R, S) pole: its end's position slots, -1 padded
    Arg("masses", "f1", "goals"),  # (nb,) the mass model's, per reduced bone
    Arg("carried", "f2", "goals"),  # (nb, n) masses[b] * mask[b, j]
    # options: the params and the rules (`ikviewer.ik.rules`)
    Arg("has_posture", "bool", "options"),
    Arg("orientation_scale", "float", "options"),
    Arg("epsilon", "float", "options"),
    Arg("angle_epsilon", "float", "options"),  # radians
    Arg("damping", "float", "options"),  # times the length scale
    Arg("adaptive", "bool", "options"),
    Arg("step", "float", "options"),
    Arg("cap", "float", "options"),  # radians
    Arg("use_limits", "bool", "options"),
    Arg("needed_progress", "float", "options"),
    Arg("null_damping_sq", "float", "options"),
    Arg("release_limits", "bool", "options"),
    Arg("accept_slack", "float", "options"),
    Arg("trust_grow", "float", "options"),
    Arg("trust_shrink", "float", "options"),
    Arg("pull_far", "float", "options"),
    Arg("settled_rad", "float", "options"),
    Arg("settled_gain", "float", "options"),
    Arg("settled_trust", "float", "options"),
    Arg("spoiled_trust", "float", "options"),
    Arg("spoiled_restart_trust", "float", "options"),
    # call: this call's
    Arg("n_iterations", "int", "call"),
    Arg("fresh", "bool", "call", written=True),  # score the start first
    # entry: the kept frame's (`compiled.CompiledFrame`; empty for a batch)
    Arg("work", "f1", "entry"),  # the work memory (empty: the entry allocates it)
    Arg("kept", "bool", "entry", written=True),  # its first state holds x_sub's evaluation
    Arg("distance", "f1", "entry"),  # (mp,) the goals' distances after a call
    Arg("angle", "f1", "entry"),  # (mo,) and angles (radians)
    Arg("first", "int", "entry", written=True),  # which carved state is the current one
    Arg("full", "f1", "entry"),  # (n_dofs,) the whole pose x_sub[0] is written into
    Arg("value_index", "i1", "entry"),  # (n_sub,) where
    Arg("goal_tips", "f2", "entry"),  # (mp, 3) the position goals' tips
    # units: the addresses of the kernels compiled on their own (`units.Unit`; filled by
    # `kernels.unit_addresses`), which the kernels call through them
    Arg("run_frames", "int", "units"),
    Arg("carve_work", "int", "units"),
    Arg("evaluate", "int", "units"),
    Arg("kinematics", "int", "units"),  # `kernels._fk`
    Arg("derive_root", "int", "units"),
    Arg("row_terms", "int", "units"),
    Arg("system", "int", "units"),
    Arg("propose", "int", "units"),
    Arg("dls", "int", "units"),
    Arg("null_space", "int", "units"),
    Arg("lu_solve", "int", "units"),
    Arg("pinv_solve", "int", "units"),
)

_DTYPES = {"f": np.float64, "i": np.int64, "b": np.bool_, "s": np.int8}


def _layout() -> tuple[dict[str, int], dict[str, int], int]:
    slot, floats = 2, 0
    at: dict[str, int] = {}
    float_index: dict[str, int] = {}
    for arg in ARGS:
        if arg.kind == "float":
            float_index[arg.name] = floats
            floats += 1
            continue
        at[arg.name] = slot
        slot += 1 if arg.kind in ("int", "bool") else 1 + int(arg.kind[1:])
    return at, float_index, slot


SLOT, FLOAT_INDEX, N_SLOTS = _layout()
N_FLOATS = len(FLOAT_INDEX)
BY_NAME = {arg.name: arg for arg in ARGS}
WRITTEN = tuple(arg.name for arg in ARGS if arg.written)  # (`units.write_argument`'s)

Frame = namedtuple("Frame", [a.name for a in ARGS if a.group == "frame"])
Outputs = namedtuple("Outputs", [a.name for a in ARGS if a.group == "outputs"])
FK = namedtuple("FK", [a.name for a in ARGS if a.group == "fk"])
Goals = namedtuple("Goals", [a.name for a in ARGS if a.group == "goals"])
Options = namedtuple("Options", [a.name for a in ARGS if a.group == "options"])
Call = namedtuple("Call", [a.name for a in ARGS if a.group == "call"])
Entry = namedtuple("Entry", [a.name for a in ARGS if a.group == "entry"])
Units = namedtuple("Units", [a.name for a in ARGS if a.group == "units"])
TUPLES = {"frame": Frame, "outputs": Outputs, "fk": FK, "goals": Goals, "options": Options,
          "call": Call, "entry": Entry, "units": Units}


# Where an empty array points: a kernel reads no element of it (a batch's many empty arrays,
# the goals a structure has none of, cost ``ctypes.data``'s 2-4 µs each otherwise).
_EMPTY = np.zeros(1)
_EMPTY_ADDRESS = _EMPTY.ctypes.data


def _address(array: np.ndarray) -> int:
    """The address of a C-contiguous array's first element (ctypes' from_buffer: a sixth of
    ``array.ctypes.data``'s 2 µs; the latter for read-only arrays, which it refuses; a shared
    8-byte buffer's for empty ones)."""
    try:
        return ctypes.addressof(ctypes.c_char.from_buffer(array))
    except (TypeError, ValueError):
        return _EMPTY_ADDRESS if array.size == 0 else array.ctypes.data


# (name, slot, float index, dtype, ndim) of every argument, in `ARGS` order: what `Pack` puts
# where (slot -1 for a float, float index -1 otherwise; dtype None for an int or a bool)
_SPECS = tuple(
    (arg.name, SLOT.get(arg.name, -1), FLOAT_INDEX.get(arg.name, -1),
     None if arg.kind in ("int", "bool", "float") else np.dtype(_DTYPES[arg.kind[0]]),
     0 if arg.kind in ("int", "bool", "float") else int(arg.kind[1:]))
    for arg in ARGS)
_SPEC_BY_NAME = {name: (at, float_at, dtype, ndim) for name, at, float_at, dtype, ndim in _SPECS}
# each group's specs in its named tuple's field order (`Pack.replaced` zips them)
_GROUP_SPECS = {group: tuple((name, *_SPEC_BY_NAME[name]) for name in cls._fields)
                for group, cls in TUPLES.items()}


def _put(spec: tuple, value: object, ints: list[int], floats, arrays: dict) -> None:
    """Write one argument (`spec`: name, int slot, float index, dtype, ndim) into a pack's
    ints list, floats (list or array) and kept arrays, an array checked against its kind."""
    name, at, float_at, dtype, ndim = spec
    if float_at >= 0:
        floats[float_at] = float(value)
    elif dtype is None:
        ints[at] = int(value)
    else:
        _check_array(name, value, dtype, ndim)
        ints[at] = _address(value)
        ints[at + 1:at + 1 + ndim] = value.shape
        arrays[name] = value


class Pack:
    """The kernel's arguments packed as the entry reads them: `ints` (N_SLOTS,) int64 and
    `floats` (N_FLOATS,) float64. The pack holds addresses: it keeps a reference to every
    array it was given, so they live as long as it does.

    `values`: every argument of `ARGS` by name (a group's named tuple may stand for its
    members: ``fk=FK(...)``); each is checked against its kind."""

    def __init__(self, values: dict[str, object]) -> None:
        flat = dict(values)
        for group, cls in TUPLES.items():
            if group in flat and isinstance(flat[group], cls):
                flat.update(flat.pop(group)._asdict())
        if len(flat) != len(ARGS) or not all(name in flat for name in BY_NAME):
            missing = [a.name for a in ARGS if a.name not in flat]
            extra = sorted(set(flat) - set(BY_NAME))
            raise TypeError(f"kernel arguments: missing {missing}, unknown {extra}")
        # (filled as Python lists, then one array each: a numpy item write costs 10x more)
        ints = [0] * N_SLOTS
        floats = [0.0] * max(N_FLOATS, 1)
        arrays: dict[str, np.ndarray] = {}
        for spec in _SPECS:
            _put(spec, flat[spec[0]], ints, floats, arrays)
        self.floats = np.array(floats, dtype=np.float64)
        ints[0], ints[1] = self.floats.ctypes.data, N_FLOATS
        self.ints = np.array(ints, dtype=np.int64)
        self._arrays = arrays
        self.address = self.ints.ctypes.data
        self._int_list = ints  # (what `replaced` copies: a list's item writes are cheap)

    def replaced(self, values: dict[str, object]) -> Pack:
        """A new pack with these arguments (by name, or a group's named tuple) and this
        pack's others: a batch call's pack from its engine's (`CompiledEngine.pack`), which
        costs the changed arguments only (written into a copy of this pack's Python list,
        then one array: a clip editor's key window makes dozens of these calls)."""
        items = []  # ((name, slot, float index, dtype, ndim), value) of every argument
        unknown = []
        for key, value in values.items():
            group = TUPLES.get(key)
            if group is not None and isinstance(value, group):
                items.extend(zip(_GROUP_SPECS[key], value, strict=True))
            elif key in _SPEC_BY_NAME:
                items.append(((key, *_SPEC_BY_NAME[key]), value))
            else:
                unknown.append(key)
        if unknown:
            raise TypeError(f"kernel arguments: unknown {sorted(unknown)}")
        other = Pack.__new__(Pack)
        other.floats = self.floats.copy()
        ints = self._int_list.copy()
        arrays = dict(self._arrays)
        for spec, value in items:
            _put(spec, value, ints, other.floats, arrays)
        ints[0] = other.floats.ctypes.data
        other.ints = np.fromiter(ints, dtype=np.int64, count=len(ints))
        other._int_list = ints
        other._arrays = arrays
        other.address = other.ints.ctypes.data
        return other

    def set_array(self, name: str, array: np.ndarray) -> None:
        """Point argument `name` at `array` (checked against its kind)."""
        kind = BY_NAME[name].kind
        dtype, ndim = np.dtype(_DTYPES[kind[0]]), int(kind[1:])
        _check_array(name, array, dtype, ndim)
        at = SLOT[name]
        self.ints[at] = _address(array)
        self.ints[at + 1:at + 1 + ndim] = array.shape
        self._int_list[at:at + 1 + ndim] = self.ints[at:at + 1 + ndim].tolist()
        self._arrays[name] = array

    def __getitem__(self, name: str) -> int:
        """An int or bool argument's value as the pack holds it now."""
        return int(self.ints[SLOT[name]])

    def __setitem__(self, name: str, value: int) -> None:
        """Set an int or bool argument."""
        self.ints[SLOT[name]] = int(value)
        self._int_list[SLOT[name]] = int(value)


def _check_array(name: str, array: object, dtype: np.dtype, ndim: int) -> None:
    if not isinstance(array, np.ndarray) or array.dtype != dtype or \
            array.ndim != ndim or not array.flags.c_contiguous:
        raise TypeError(f"kernel argument {name}: expected a C-contiguous "
                        f"{dtype.name} array of {ndim} dimensions")


def blank(group: str) -> tuple:
    """`group`'s named tuple with empty arrays and zeros: what a pack kept as a template
    holds for the arguments every call replaces (`Pack.replaced`)."""
    values = {}
    for arg in ARGS:
        if arg.group != group:
            continue
        if arg.kind in ("int", "bool", "float"):
            values[arg.name] = 0
        else:
            ndim = int(arg.kind[1:])
            values[arg.name] = np.zeros((0,) * ndim, dtype=_DTYPES[arg.kind[0]])
    return TUPLES[group](**values)
