"""Joint limits outside the solver: which values break them, and moving a pose inside.

Inside a solve, a DOF that reaches its limit is clamped and leaves the system while the
update would push it further out (`ikviewer.ik.driver`); a DOF that starts outside its range
may come back in, never go further out. A loaded pose can break its file's limits (an AMC
frame slightly past a limit): `limit_violations` names each case, and `clamp_into_limits`
moves chosen DOFs inside (the viewer does it when limits are switched on).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ikviewer.model.skeleton import Skeleton


class LimitViolation(NamedTuple):
    """One DOF outside its range: bone, DOF name, value and range in degrees for rotations
    (file units for translations), and the unit used."""

    bone: str
    dof: str
    value: float
    lower: float
    upper: float
    unit: str

    def message(self) -> str:
        """A plain sentence, e.g. ``rtibia rx = 172.3 deg is outside [0, 170] deg``."""
        return (f"{self.bone} {self.dof} = {self.value:.4g} {self.unit} is outside "
                f"[{self.lower:.4g}, {self.upper:.4g}] {self.unit}")


def limit_violations(skeleton: Skeleton, values: np.ndarray,
                     tolerance_rad: float = 1e-9) -> list[LimitViolation]:
    """The DOFs of a pose outside the skeleton's limits (beyond `tolerance_rad`)."""
    values = np.asarray(values, dtype=float)
    limits = skeleton.limits()
    out = []
    for bone in skeleton.bones:
        for k, dof in enumerate(bone.dofs):
            v = int(skeleton.dof_start[bone.index]) + k
            low, high = limits[v]
            if values[v] < low - tolerance_rad or values[v] > high + tolerance_rad:
                scale = 180.0 / np.pi if dof.is_rotation else 1.0
                out.append(LimitViolation(bone.name, dof.value, float(values[v] * scale),
                                          float(low * scale), float(high * scale),
                                          "deg" if dof.is_rotation else "units"))
    return out


def clamp_into_limits(skeleton: Skeleton, values: np.ndarray,
                      dofs: np.ndarray | None = None) -> np.ndarray:
    """A copy of `values` with the chosen DOFs (default: all) clipped into their limits."""
    out = np.array(values, dtype=float)
    limits = skeleton.limits()
    where = np.arange(skeleton.n_dofs) if dofs is None else np.asarray(dofs, dtype=int)
    out[where] = np.clip(out[where], limits[where, 0], limits[where, 1])
    return out
