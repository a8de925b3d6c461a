"""The kernels' compile jobs: what a cold load compiles, in independent pieces that two
processes share (`parallel.compile_all`). Imported only where numba is.

A job is each unit (`units.Unit`: compiled for its declared signature, its callees called
through their addresses), the entry (`entry.run_frame_entry`, compiled when its module is
imported) and the kernels Python calls, each for its declared argument types
(`kernels.python_calls`). `seconds`: the job's cold CPU time as measured by
``benchmarks/bench_compile.py --profile`` (the order jobs are taken in, the longest first).
"""

from __future__ import annotations

import importlib

from ikviewer.ik.compiled import abi, kernels, units
from ikviewer.ik.compiled.parallel import Job

# cold CPU seconds per job (bench_compile.py --profile, 2-core machine)
SECONDS = {"run_frames": 6.5, "entry": 4.0, "row_terms": 3.7, "python_calls": 2.3,
           "derive_root": 2.1, "propose": 1.9, "dls": 1.5, "evaluate": 1.5, "kinematics": 1.3,
           "pinv_solve": 1.0, "system": 1.0, "carve_work": 0.95, "null_space": 0.5,
           "lu_solve": 0.5}


def _entry() -> None:
    importlib.import_module("ikviewer.ik.compiled.entry")  # (its cfunc compiles on import)


def _python_calls() -> None:
    for dispatcher, argtypes in kernels.python_calls():
        dispatcher.compile(argtypes)


def jobs() -> list[Job]:
    """Every job of a load (each unit, the entry, the kernels Python calls)."""
    listed = [Job(name, SECONDS.get(name, 1.0), units.unit(name).address)
              for name in abi.Units._fields]
    listed.append(Job("entry", SECONDS["entry"], _entry))
    listed.append(Job("python_calls", SECONDS["python_calls"], _python_calls))
    return listed
