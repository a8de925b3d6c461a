"""`compiled.load()`'s own costs: numba's BLAS check (it imports scipy.linalg, 0.25-0.45 s of a
warm load) is answered without the import, and numba still finds BLAS where a function needs
it. Runs in a child Python (a fresh numba) on the suite's cache (the earlier compiled tests
filled it; on a cold one the child compiles first)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("numba")
REPO = Path(__file__).resolve().parents[1]

_LOAD = '''
import importlib.util, json, sys
import numpy as np
from ikviewer.ik import compiled
assert compiled.load(), compiled.status()
from numba.np import arraymath
after_load = "scipy.linalg" in sys.modules
from numba import njit

@njit
def dot(a, b):
    return np.dot(a, b)

value = float(dot(np.arange(3.0), np.array([1.0, 2.0, 4.0])))
print(json.dumps({"scipy_linalg_after_load": after_load, "blas": arraymath._HAVE_BLAS,
                  "scipy": importlib.util.find_spec("scipy") is not None, "dot": value,
                  "scipy_linalg_after_dot": "scipy.linalg" in sys.modules}))
'''


def test_the_load_does_not_import_scipy_and_numba_still_finds_blas():
    env = {**os.environ, "IKVIEWER_COMPILED": "1",
           "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run([sys.executable, "-c", _LOAD], env=env, capture_output=True,
                          text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert not result["scipy_linalg_after_load"]
    assert result["blas"] == result["scipy"]  # (numba's own check's verdict)
    assert result["dot"] == 10.0  # (np.dot compiles: numba's BLAS, through scipy)
    assert result["scipy_linalg_after_dot"] == result["scipy"]
