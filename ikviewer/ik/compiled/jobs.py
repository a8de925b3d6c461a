"""The kernels' compile jobs: what a cold load compiles, in independent pieces that two
processes share (`parallel.compile_all`). Imported only where numba is.

A job is each unit (`units.Unit`: compiled for its declared signature, its callees called
through their addresses), the entry (`entry.run_frame_entry`, compiled when its module is
imported) and the kernels Python calls, each for its declared argument types
(`kernels.python_calls`). `seconds`: the job's cold CPU time as measured by
one process (the order jobs are taken in, the longest first).
"""

from __future__ import annotations

import importlib

import numpy as np
from numba import njit

from ikviewer.ik.compiled import abi, kernels, units
from ikviewer.ik.compiled.parallel import Job

# cold CPU seconds per job, each compiled after another (the first of a process pays
# numba's set-up too, about 1.5 s), measured one job at a time on the 2-core machine
SECONDS = {"run_frames": 4.8, "entry": 0.5, "row_terms": 4.0, "python_calls": 1.5,
           "derive_root": 1.7, "propose": 1.6, "evaluate": 1.4, "kinematics": 1.3,
           "carve_work": 1.2, "system": 1.1, "dls": 1.1, "pinv_solve": 0.7, "null_space": 0.5,
           "lu_solve": 0.45}


def _entry() -> None:
    importlib.import_module("ikviewer.ik.compiled.entry")  # (its cfunc compiles on import)


def _python_calls() -> None:
    for dispatcher, argtypes in kernels.python_calls():
        dispatcher.compile(argtypes)


@njit(**units.HELPER)
def _first(values, weights):
    """A first compile: what numba sets up once per process (its typing and target contexts,
    the registries of arrays, math and tuples), about 0.45 s."""
    total = 0.0
    for i in range(values.shape[0]):
        total += abs(values[i, 0]) * weights[i] + np.sqrt(weights[i])
    return total, values.shape[0] > 1


def prepare() -> None:
    """numba's per-process set-up, done before `parallel` forks its worker (which inherits
    it instead of doing it again)."""
    _first.compile(units.kinds("f2", "f1"))


def jobs() -> list[Job]:
    """Every job of a load (each unit, the entry, the kernels Python calls)."""
    listed = [Job(name, SECONDS.get(name, 1.0), units.unit(name).address)
              for name in abi.Units._fields]
    listed.append(Job("entry", SECONDS["entry"], _entry))
    listed.append(Job("python_calls", SECONDS["python_calls"], _python_calls))
    return listed
