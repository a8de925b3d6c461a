"""Lengths as the viewer shows them: file units, with metres where the unit is known (no GL:
the panels and the actions' status lines share it).

The unit is known where the file says it (ASF ``:units length``: CMU 0.0564 m) or, for a
BVH humanoid, where its height reads plainly as metres, centimetres or millimetres: the rule
`convert` uses for glTF (`ikviewer.formats.gltf.gltf_metres_per_unit`), measured on the
opened motion (`remember_metres_per_unit`, when a document opens). Inches and CMU BVH units
are too close to tell apart: those files show file units alone."""

from __future__ import annotations

import math

import numpy as np

from ikviewer.model import Skeleton

_KEY = "viewer.metres_per_unit"


def remember_metres_per_unit(skeleton: Skeleton, frames: np.ndarray | None = None,
                             height_units: float | None = None) -> float | None:
    """Decide `skeleton`'s metres per unit once, from `frames` (its motion; None: the rest
    pose) or the figure's standing height measured on them, as the glTF export does; later
    calls (and `metres_per_unit`) return that."""
    from ikviewer.formats.gltf import gltf_metres_per_unit

    return skeleton.cached(_KEY, lambda: gltf_metres_per_unit(skeleton, frames, height_units))


def metres_per_unit(skeleton: Skeleton) -> float | None:
    """Metres per file length unit as the viewer shows lengths, or None (units alone)."""
    return remember_metres_per_unit(skeleton)


def shown_error(value: float, epsilon: float) -> float:
    """An error as shown: 0 below a thousandth of `epsilon` (rounding, not a distance:
    "5.958e-15 units" said nothing a converged chain does not)."""
    return 0.0 if math.isfinite(value) and abs(value) < epsilon * 1e-3 else value


def format_length(value: float, skeleton: Skeleton, epsilon: float | None = None) -> str:
    """A length in file units, with metres (mm/cm/m) where the unit is known;
    with `epsilon`, an error: 0 below a thousandth of it (`shown_error`)."""
    if not math.isfinite(value):
        return "-"
    if epsilon is not None:
        value = shown_error(value, epsilon)
    if value == 0.0:
        return "0 units"
    text = f"{value:.4g} units"
    scale = metres_per_unit(skeleton)
    if scale:
        metres = value * scale
        if metres < 1e-5:
            text += f" ({metres * 1e6:.3g} \u00b5m)"
        elif metres < 0.01:
            text += f" ({metres * 1000.0:.3g} mm)"
        elif metres < 1.0:
            text += f" ({metres * 100.0:.3g} cm)"
        else:
            text += f" ({metres:.3g} m)"
    return text
