"""Lengths as the viewer shows them: file units, with metres where the file says how long a
unit is (no GL: the panels and the actions' status lines share it)."""

from __future__ import annotations

import math

from ikviewer.model import Skeleton


def shown_error(value: float, epsilon: float) -> float:
    """An error as shown: 0 below a thousandth of `epsilon` (rounding, not a distance:
    "5.958e-15 units" said nothing a converged chain does not)."""
    return 0.0 if math.isfinite(value) and abs(value) < epsilon * 1e-3 else value


def format_length(value: float, skeleton: Skeleton, epsilon: float | None = None) -> str:
    """A length in file units, with metres (mm/cm/m) when the file says how long a unit is;
    with `epsilon`, an error: 0 below a thousandth of it (`shown_error`)."""
    if not math.isfinite(value):
        return "-"
    if epsilon is not None:
        value = shown_error(value, epsilon)
    if value == 0.0:
        return "0 units"
    text = f"{value:.4g} units"
    metres_per_unit = skeleton.units.metres_per_unit
    if metres_per_unit:
        metres = value * metres_per_unit
        if metres < 1e-5:
            text += f" ({metres * 1e6:.3g} \u00b5m)"
        elif metres < 0.01:
            text += f" ({metres * 1000.0:.3g} mm)"
        elif metres < 1.0:
            text += f" ({metres * 100.0:.3g} cm)"
        else:
            text += f" ({metres:.3g} m)"
    return text
