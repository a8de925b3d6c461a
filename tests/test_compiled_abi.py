"""Tests for `ikviewer.ik.compiled.abi`: the kernel's arguments declared once, and everything
derived from them agreeing (the pack's slots, the kernels' reads by name).

All but the last few compile nothing: they read sources and pack arrays (numpy only). The
last ones compile small functions that read the pack back with `units.argument`, as the
kernels do (skipped without numba).
"""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import numpy as np
import pytest

from ikviewer.ik.compiled import abi

KERNELS = Path(abi.__file__).with_name("kernels.py")
ROWS = Path(abi.__file__).with_name("goal_rows.py")  # (the row goals' kernels)


def _kernel_reads() -> set[tuple[str, str]]:
    """(variable, attribute) of every `group.name` read in kernels.py and goal_rows.py,
    (group, name) of every ``argument(pack, "name")`` (and `write_argument`) there, and
    ("units", name) of every unit made there (``Unit("name", ...)``: its calls read its
    address by name)."""
    tree = ast.Module(body=[node for path in (KERNELS, ROWS)
                            for node in ast.parse(path.read_text(encoding="utf-8")).body],
                      type_ignores=[])
    reads = {(node.value.id, node.attr) for node in ast.walk(tree)
             if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
             and node.value.id in abi.GROUPS}
    named = {}  # (function called, its literal string arguments)
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            literals = [a.value for a in node.args
                        if isinstance(a, ast.Constant) and isinstance(a.value, str)]
            named.setdefault(node.func.id, []).append(literals)
    group_of = {arg.name: arg.group for arg in abi.ARGS}
    for function in ("argument", "write_argument"):
        reads |= {(group_of.get(name, "?"), name) for literals in named.get(function, [])
                  for name in literals}
    return reads | {("units", literals[0]) for literals in named["Unit"] if literals}


def test_every_argument_is_read_by_the_kernels_and_nothing_else_is():
    """Each declared argument is read by name in kernels.py (no dead slot in the pack), and
    every `group.name` or ``argument(pack, "name")`` the kernels read is declared (numba
    would refuse it at compile time, 30 s later; this says which)."""
    reads = _kernel_reads()
    declared = {(arg.group, arg.name) for arg in abi.ARGS}
    fields = {(group, name) for group in abi.GROUPS for name in dir(abi.TUPLES[group])}
    assert not {r for r in reads if r not in declared and r not in fields}, "undeclared"
    unread = {name for group, name in declared if (group, name) not in reads}
    assert not unread, f"declared but never read by the kernels: {sorted(unread)}"


def test_slots_tile_the_pack_without_overlap():
    """The slots derived from ARGS: the floats' address and length first, then each array's
    1 + ndim slots and each scalar's one, in order, no gap and no overlap; floats numbered
    in order."""
    taken = [0, 1]
    for arg in abi.ARGS:
        if arg.kind == "float":
            continue
        width = 1 if arg.kind in ("int", "bool") else 1 + int(arg.kind[1:])
        assert abi.SLOT[arg.name] == len(taken), arg.name
        taken.extend([arg.name] * width)
    assert len(taken) == abi.N_SLOTS
    floats = [a.name for a in abi.ARGS if a.kind == "float"]
    assert [abi.FLOAT_INDEX[name] for name in floats] == list(range(len(floats)))


def _values() -> dict:
    """One distinct value per argument: arrays of the declared kind with shapes 2, 3, ...
    per axis and the argument's index as extent 0; ints and floats their index."""
    dtypes = {"f": np.float64, "i": np.int64, "b": np.bool_, "s": np.int8}
    values = {}
    for index, arg in enumerate(abi.ARGS):
        if arg.kind in ("int", "bool", "float"):
            values[arg.name] = {"int": index, "bool": index % 2 == 0, "float": index + 0.5}[
                arg.kind]
        else:
            ndim = int(arg.kind[1:])
            values[arg.name] = np.zeros((index + 1, *range(2, ndim + 1)),
                                        dtype=dtypes[arg.kind[0]])
    return values


def test_the_pack_holds_each_argument_at_its_slots():
    """Packed by name, each array's address and shape sit at its slot, each int and bool at
    its slot, each float at its index."""
    values = _values()
    pack = abi.Pack(values)
    assert pack.ints[0] == pack.floats.ctypes.data and pack.ints[1] == abi.N_FLOATS
    for arg in abi.ARGS:
        value = values[arg.name]
        if arg.kind == "float":
            assert pack.floats[abi.FLOAT_INDEX[arg.name]] == value
            continue
        at = abi.SLOT[arg.name]
        if arg.kind in ("int", "bool"):
            assert pack[arg.name] == int(value)
        else:
            assert pack.ints[at] == value.ctypes.data
            assert tuple(pack.ints[at + 1:at + 1 + value.ndim]) == value.shape


def test_the_pack_takes_groups_by_their_named_tuples():
    """A group's named tuple stands for its members: the same pack as by name."""
    values = _values()
    by_name = abi.Pack(values)
    grouped = dict(values)
    fk = abi.FK(**{name: grouped.pop(name) for name in abi.FK._fields})
    grouped_pack = abi.Pack({**grouped, "fk": fk})
    assert np.array_equal(grouped_pack.ints[2:], by_name.ints[2:])  # (0: the floats' address)
    assert np.array_equal(grouped_pack.floats, by_name.floats)


@pytest.mark.parametrize(("name", "bad", "message"), [
    ("x_sub", np.zeros((2, 3), dtype=np.float32), "argument x_sub: expected a C-contiguous "
                                                    "float64 array of 2 dimensions"),
    ("recent", np.zeros(3), "argument recent: .* 2 dimensions"),
    ("rotation", np.zeros((2, 3, 3, 3))[:, ::2], "argument rotation: expected a C-contiguous"),
    ("moving", np.zeros(3), "argument moving: expected a C-contiguous int64"),
])
def test_the_pack_refuses_a_wrong_array_by_name(name, bad, message):
    """An array of the wrong dtype, dimensions or layout is refused, naming the argument."""
    values = _values()
    values[name] = bad
    with pytest.raises(TypeError, match=message):
        abi.Pack(values)


def test_the_pack_refuses_missing_and_unknown_arguments():
    """Every argument must be given, and no other."""
    values = _values()
    del values["epsilon"]
    values["epsilom"] = 1e-3
    with pytest.raises(TypeError, match=r"missing \['epsilon'\], unknown \['epsilom'\]"):
        abi.Pack(values)


def test_the_abi_module_imports_no_numba():
    """abi.py is numpy only (the pack is built without loading the compiler)."""
    source = inspect.getsource(abi)
    assert "import numba" not in source and "from numba" not in source.split("def ")[0]


def _compiled(source: str, name: str):
    """`name` of `source` compiled with numba (no cache), its reads from `units`."""
    numba = pytest.importorskip("numba")
    from ikviewer.ik.compiled import units  # noqa: PLC0415 (numba)

    namespace = {"argument": units.argument, "group_at": units.group_at,
                 "write_argument": units.write_argument}
    exec(compile(source, f"<{name}>", "exec"), namespace)  # noqa: S102 (our own source)
    return numba.njit(namespace[name])


def _read_back_source(by_group: bool) -> str:
    """A function that writes every argument it reads from a pack into (N_SLOTS,) ints and
    (N_FLOATS,) floats where `Pack` keeps it: by ``argument(pack, name)``, or through
    ``group_at(pack, group).name``."""
    lines = ["def read_back(pack, ints, floats):"]
    if by_group:
        lines += [f"    {group} = group_at(pack, {group!r})" for group in abi.GROUPS]
    for arg in abi.ARGS:
        read = f"{arg.group}.{arg.name}" if by_group else f"argument(pack, {arg.name!r})"
        if arg.kind == "float":
            lines.append(f"    floats[{abi.FLOAT_INDEX[arg.name]}] = {read}")
        elif arg.kind in ("int", "bool"):
            lines.append(f"    ints[{abi.SLOT[arg.name]}] = {read}")
        else:
            at = abi.SLOT[arg.name]
            lines.append(f"    a = {read}")
            lines.append(f"    ints[{at}] = a.ctypes.data")
            lines += [f"    ints[{at + 1 + axis}] = a.shape[{axis}]"
                      for axis in range(int(arg.kind[1:]))]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("by_group", [False, True], ids=["argument", "group_at"])
def test_the_kernels_read_each_argument_where_the_pack_holds_it(by_group):
    """Compiled: every argument read by name from a pack (`units.argument`, or its group's
    tuple from `units.group_at`) is what `Pack` put there: each array's address and shape,
    each int, bool and float (the slots are derived once, from `ARGS`, on both sides)."""
    read_back = _compiled(_read_back_source(by_group), "read_back")
    pack = abi.Pack(_values())
    ints, floats = np.zeros(abi.N_SLOTS, dtype=np.int64), np.zeros(abi.N_FLOATS)
    read_back(pack.address, ints, floats)
    assert np.array_equal(ints[2:], pack.ints[2:])
    assert np.array_equal(floats, pack.floats)


def test_the_kernels_write_back_where_the_pack_reads():
    """Compiled: `units.write_argument` of each written-back argument (`abi.WRITTEN`) sets
    what ``Pack[name]`` then reads, and nothing else in the pack."""
    lines = ["def write_back(pack):"]
    lines += [f"    write_argument(pack, {name!r}, {1000 + i})" if abi.BY_NAME[name].kind == "int"
              else f"    write_argument(pack, {name!r}, {i % 2 == 0})"
              for i, name in enumerate(abi.WRITTEN)]
    write_back = _compiled("\n".join(lines) + "\n", "write_back")
    pack = abi.Pack(_values())
    before = pack.ints.copy()
    write_back(pack.address)
    for i, name in enumerate(abi.WRITTEN):
        expected = 1000 + i if abi.BY_NAME[name].kind == "int" else int(i % 2 == 0)
        assert pack[name] == expected, name
        before[abi.SLOT[name]] = expected
    assert np.array_equal(pack.ints, before)


def test_a_kernel_reading_an_undeclared_name_fails_to_compile_saying_so():
    """``argument(pack, "epsilom")``: numba's typing error names it as not declared."""
    numba = pytest.importorskip("numba")
    reads = _compiled("def reads(pack):\n    return argument(pack, 'epsilom')\n", "reads")
    with pytest.raises(numba.core.errors.TypingError, match="'epsilom' is not declared"):
        reads(abi.Pack(_values()).address)
