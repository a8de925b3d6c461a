"""The kernel's entry: the one function Python calls (through ctypes, with an `abi.Pack`'s
address). Its own module: it compiles when imported (a job of its own, `jobs`)."""

from numba import cfunc, types

from ikviewer.ik.compiled.kernels import run_packed
from ikviewer.ik.compiled.units import address_of


@cfunc(types.int64(types.CPointer(types.int64)), cache=True, _nrt=False)
def run_frame_entry(p):
    """`kernels.run_packed` of the pack at p (see `abi.Pack`): returns 1 + the status + 4 *
    the iterations done, or 0 when it failed."""
    return run_packed(address_of(p))
