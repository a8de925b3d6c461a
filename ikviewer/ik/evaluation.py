"""`Eval`: what one evaluation of a problem's goals gives for L live frames (the numpy
engine's and the compiled one's common currency)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ikviewer.ik.reduced import Frames


class RowParts(NamedTuple):
    """The row goals' (pole, aim, com) evaluation for L live frames."""

    error: np.ndarray  # (L, kx) their unweighted residual rows, stacked
    measure: np.ndarray  # (L, mx) per goal: angle (radians) or distance (file units)
    reached: np.ndarray  # (L, mx) bool per goal


class Eval(NamedTuple):
    """Values and what they give, for L live frames."""

    x_sub: np.ndarray  # (L, n_sub)
    frames: Frames
    position_error: np.ndarray  # (L, mp, 3) target - tip
    rotation_error: np.ndarray  # (L, mo, 3) log(R_goal G^T)
    total: np.ndarray  # (L,) weighted total error
    reached: np.ndarray  # (L,) bool
    rows: RowParts | None = None  # the row goals' parts (None: the problem has none)
