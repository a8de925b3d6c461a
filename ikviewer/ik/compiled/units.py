"""Kernels compiled once each and called through their addresses (the compile-time split).

numba compiles a callee into every caller's module: each caller links in the optimized code
of all it calls, directly or not, and LLVM optimizes and emits all of it again there. With
the kernels' deep call tree (the entry, the iterations, the evaluation, FK, the damped
solves) that made the cold compile several times the size of the code. A `Unit` is a kernel
compiled on its own for one declared signature (`signature`, from `abi`'s kinds), and its
callers call it through its address, an int64 they are handed at run time (`abi.Units`, in
the pack): no caller holds its code, so each unit is optimized once, and the addresses
being data, every caller still goes into numba's on-disk cache. A call through an address
costs what a call costs (the code cannot be inlined, so units are the big pieces, each
called a few times per iteration; the small helpers stay plain calls).

A call site (``_call_evaluate(units, x, ...)`` in a kernel) is checked when it is compiled:
its argument types must be the unit's signature exactly, or the compile fails with both
listed (a mismatch would otherwise read arguments of the wrong layout).

The kernels read their arguments from the pack by name (`argument`, `group_at`,
`write_argument`: intrinsics made from `abi`'s slots when a kernel compiles): a unit takes
the pack's address, an int64, instead of the groups' tuples (see there).

Imported only where numba is (by `kernels` and `goal_rows`).
"""

from __future__ import annotations

from collections.abc import Callable

from llvmlite import ir
from numba import types
from numba.core import cgutils, errors
from numba.extending import intrinsic
from numba.np.arrayobj import populate_array

from ikviewer.ik.compiled import abi

# The kernels' options. None of them allocates (their arrays are the caller's, or carved
# from its work memory with `array_at`), so they run without numba's reference counting
# ("_nrt": False): with it, every tuple of arrays bound, passed or dropped increfs or decrefs
# each member, which was three quarters of the iteration kernel's unoptimized code.
# CALLABLE: a kernel Python calls (`kernels.python_calls`); INNER: one only kernels call,
# with no CPython or C wrapper (numba makes both for every function by default; the CPython
# one of a function taking `abi.Goals` unboxes 27 arrays; a test calls an INNER kernel
# through a jitted caller of its own, `tests/ik_testing.from_python`). Both are cached: a
# unit, or a function Python calls that one job alone compiles in (`jobs`). HELPER: a small
# function that several jobs compile in, not cached: the two processes of a cold load
# (`parallel`) each compile it, and two writers of one cache index at once could pair a
# signature with the other's code.
CALLABLE = {"cache": True, "_nrt": False}
INNER = {**CALLABLE, "no_cpython_wrapper": True, "no_cfunc_wrapper": True}
HELPER = {**INNER, "cache": False}

_DTYPES = {"f": types.float64, "i": types.int64, "b": types.boolean, "s": types.int8}
_SCALARS = {"float": types.float64, "int": types.int64, "bool": types.boolean}


def kind(name: str) -> types.Type:
    """The numba type of an `abi` kind: "f2" a C-contiguous (., .) float64 array, "int"..."""
    if name in _SCALARS:
        return _SCALARS[name]
    return types.Array(_DTYPES[name[0]], int(name[1:]), "C")


def group(name: str) -> types.Type:
    """The numba type of `abi`'s named tuple of group `name` (as the entry builds it)."""
    members = [kind(a.kind) for a in abi.ARGS if a.group == name]
    return types.BaseTuple.from_types(members, abi.TUPLES[name])


def tuple_of(*names) -> types.Type:
    """The numba type of a plain tuple of these kinds (or numba types)."""
    return types.BaseTuple.from_types(kinds(*names))


_REGISTRY: dict[str, Unit] = {}


class Unit:
    """A kernel compiled on its own for one signature; `call` is what its callers use:
    ``call(units, arguments...)`` (`units`: the `abi.Units` of addresses), returning what the
    kernel returns. `name`: its field in `abi.Units`."""

    def __init__(self, name: str, dispatcher, restype: types.Type,
                 argtypes: Callable[[], tuple[types.Type, ...]]) -> None:
        if name not in abi.Units._fields:
            raise ValueError(f"unit {name}: not a field of abi.Units")
        self.name, self.dispatcher, self.restype = name, dispatcher, restype
        self._argtypes = argtypes
        self._signature: tuple[types.Type, ...] | None = None
        self.call = _caller(self)
        _REGISTRY[name] = self

    @property
    def signature(self) -> tuple[types.Type, ...]:
        """The argument types the unit is compiled for."""
        if self._signature is None:
            self._signature = tuple(self._argtypes())
        return self._signature

    def address(self) -> int:
        """Compile the unit (or load it from numba's cache); its entry's address."""
        self.dispatcher.compile(self.signature)
        result = self.dispatcher.overloads[self.signature]
        return result.library.get_pointer_to_function(result.fndesc.llvm_func_name)


def unit(name: str) -> Unit:
    """The unit that is field `name` of `abi.Units`."""
    return _REGISTRY[name]


def addresses() -> abi.Units:
    """Every unit compiled (or loaded from numba's cache): their addresses."""
    missing = [name for name in abi.Units._fields if name not in _REGISTRY]
    if missing:
        raise RuntimeError(f"abi.Units names kernels no module made units of: {missing}")
    return abi.Units(**{name: _REGISTRY[name].address() for name in abi.Units._fields})


def kinds(*names) -> tuple[types.Type, ...]:
    """`kind` of each name (a group's name, e.g. "goals", gives its named tuple's type; a
    numba type stands for itself)."""
    return tuple(n if isinstance(n, types.Type) else group(n) if n in abi.TUPLES else kind(n)
                 for n in names)


def _caller(unit: Unit):
    """The intrinsic that calls `unit` through its address in an `abi.Units`, with numba's
    own calling convention (what a direct call does, status and exceptions included)."""
    field = abi.Units._fields.index(unit.name)

    @intrinsic
    def call(typingctx, units, *arguments):
        if units != group("units"):
            raise errors.TypingError(f"unit {unit.name}: call(units, arguments...)")
        if tuple(arguments) != unit.signature:
            listed = "\n".join(f"  {i}: {got} (compiled for {want})" for i, (got, want) in
                               enumerate(zip(arguments, unit.signature, strict=False))
                               if got != want)
            raise errors.TypingError(
                f"unit {unit.name}: called with {len(arguments)} arguments not of "
                f"its signature ({len(unit.signature)}):\n{listed}")

        def codegen(context, builder, signature, args):
            argtypes = unit.signature
            values = cgutils.unpack_tuple(builder, args[1], len(argtypes))
            function_type = context.call_conv.get_function_type(unit.restype, argtypes)
            address = builder.extract_value(args[0], field)
            function = builder.inttoptr(address, function_type.as_pointer())
            status, result = context.call_conv.call_function(builder, function, unit.restype,
                                                             argtypes, values)
            with cgutils.if_unlikely(builder, status.is_error):
                context.call_conv.return_status_propagate(builder, status)
            return result

        # (a star-args tuple is folded as a value, not stored in a variable of its own)
        return unit.restype(units, types.StarArgTuple(arguments)), codegen

    return call


def _array(context, builder, array_type, data, extents):
    """The LLVM value of a C-contiguous array of `array_type` at pointer-sized int `data`
    with these extents (LLVM int64 values): its strides from them, no meminfo."""
    array = context.make_array(array_type)(context, builder)
    itemsize = context.get_constant(types.intp, context.get_abi_sizeof(
        context.get_data_type(array_type.dtype)))
    strides, stride = [], itemsize
    for extent in reversed(extents):
        strides.insert(0, stride)
        stride = builder.mul(stride, extent)
    populate_array(array, data=builder.inttoptr(data, array.data.type), shape=list(extents),
                   strides=strides, itemsize=itemsize, meminfo=None)
    return array._getvalue()


@intrinsic
def array_at(typingctx, address, shape, dtype):
    """The C-contiguous array of `shape` (a tuple of int64) and `dtype` (np.float64, ...) at
    an int64 address: numba's carray written inline. (carray's own implementation is a
    function returning an array it did not get, which numba refuses without reference
    counting; this one holds no reference either: the memory is the caller's.)"""
    if not (isinstance(shape, types.UniTuple) and shape.dtype == types.int64
            and isinstance(dtype, types.NumberClass) and address == types.int64):
        raise errors.TypingError("array_at(int64 address, (int64 extents...), dtype)")
    array_type = types.Array(dtype.instance_type, shape.count, "C")

    def codegen(context, builder, signature, args):
        extents = cgutils.unpack_tuple(builder, args[1], shape.count)
        return _array(context, builder, array_type, args[0], extents)

    return array_type(address, shape, dtype), codegen


# --- the pack read in place (`abi.Pack`: its slots and float indices, from `abi.ARGS`)
#
# The kernels take the pack's address (an int64) and read each argument where they use it,
# by name: ``argument(pack, "x_sub")`` is the array whose address and shape the pack holds
# at x_sub's slots, ``group_at(pack, "goals")`` the whole `abi.Goals` (for a callee that
# takes the group). Nothing else spells a slot out. (Handing the kernels the groups as
# arguments instead flattened them into ~1000 LLVM arguments, and LLVM's SROA and
# instruction selection on those were the biggest part of the cold compile.)


def _slot(builder, pack, at: int):
    """The int64 at slot `at` of the pack at int64 address `pack` (an LLVM value)."""
    base = builder.inttoptr(pack, ir.IntType(64).as_pointer())
    return builder.load(builder.gep(base, [ir.Constant(ir.IntType(64), at)]))


def _read(context, builder, pack, arg: abi.Arg):
    """The LLVM value of argument `arg` (its kernels' type, `kind`) from the pack."""
    if arg.kind == "float":
        floats = builder.inttoptr(_slot(builder, pack, 0), ir.DoubleType().as_pointer())
        return builder.load(builder.gep(
            floats, [ir.Constant(ir.IntType(64), abi.FLOAT_INDEX[arg.name])]))
    at = abi.SLOT[arg.name]
    if arg.kind == "int":
        return _slot(builder, pack, at)
    if arg.kind == "bool":
        return builder.icmp_unsigned("!=", _slot(builder, pack, at),
                                     ir.Constant(ir.IntType(64), 0))
    extents = [_slot(builder, pack, at + 1 + axis) for axis in range(int(arg.kind[1:]))]
    return _array(context, builder, kind(arg.kind), _slot(builder, pack, at), extents)


def _literal_name(name, known, what: str) -> str:
    if not isinstance(name, types.StringLiteral):
        raise errors.TypingError(f"{what}: the name must be a literal string")
    if name.literal_value not in known:
        raise errors.TypingError(f"{what}: {name.literal_value!r} is not declared in abi.ARGS")
    return name.literal_value


@intrinsic(prefer_literal=True)
def argument(typingctx, pack, name):
    """Argument `name` (a literal string: an `abi.ARGS` name) of the pack at int64 address
    `pack`, of its kind's type (`kind`): an array (no copy: the caller's memory), an int,
    a bool or a float."""
    if pack != types.int64:
        raise errors.TypingError("argument(int64 pack address, name)")
    arg = abi.BY_NAME[_literal_name(name, abi.BY_NAME, "argument")]

    def codegen(context, builder, signature, args):
        return _read(context, builder, args[0], arg)

    return kind(arg.kind)(pack, name), codegen


@intrinsic(prefer_literal=True)
def group_at(typingctx, pack, name):
    """The named tuple of group `name` (a literal string: an `abi.GROUPS` name) with every
    member read from the pack at int64 address `pack` (`argument` of each)."""
    if pack != types.int64:
        raise errors.TypingError("group_at(int64 pack address, name)")
    which = _literal_name(name, abi.TUPLES, "group_at")
    members = [arg for arg in abi.ARGS if arg.group == which]
    tuple_type = group(which)

    def codegen(context, builder, signature, args):
        values = [_read(context, builder, args[0], arg) for arg in members]
        return context.make_tuple(builder, tuple_type, values)

    return tuple_type(pack, name), codegen


@intrinsic(prefer_literal=True)
def write_argument(typingctx, pack, name, value):
    """Write an int or bool argument the entry writes back (`abi.WRITTEN`: the pack's
    bookkeeping for the next call) into the pack at int64 address `pack`."""
    if pack != types.int64 or types.unliteral(value) not in (types.int64, types.boolean):
        raise errors.TypingError("write_argument(int64 pack address, name, int64 or bool)")
    at = abi.SLOT[_literal_name(name, abi.WRITTEN, "write_argument")]

    def codegen(context, builder, signature, args):
        number = context.cast(builder, args[2], value, types.int64)
        base = builder.inttoptr(args[0], ir.IntType(64).as_pointer())
        builder.store(number, builder.gep(base, [ir.Constant(ir.IntType(64), at)]))
        return context.get_dummy_value()

    return types.none(pack, name, value), codegen


@intrinsic
def address_of(typingctx, pointer):
    """The int64 address a C pointer holds (the entry's pack, as the kernels take it)."""
    if not isinstance(pointer, types.CPointer):
        raise errors.TypingError("address_of(a C pointer)")

    def codegen(context, builder, signature, args):
        return builder.ptrtoint(args[0], ir.IntType(64))

    return types.int64(pointer), codegen
