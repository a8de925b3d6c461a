"""A key window's rings on the compiled engine: a batch call of a few rows whose argument pack
is made once per ring size and kept, its arrays refilled in place for every ring.

`ik.solve_batch_in_rings` solves a clip editor's key window ring by ring (the drag's re-solve:
60 rings of one or two rows); a ring's kernel takes about 20 µs, and building its live state,
outputs and argument pack (`ik.driver._Run`, `CompiledEngine.run`) cost several times that.
`RingCall.run` makes the same call as a fresh run's first (`CompiledEngine.run` with
``fresh``): the same arrays, values and work memory kept between calls, so the same result bit
for bit (tests/test_batch_rings.py).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ikviewer.ik.compiled import abi


def ring_frame(count: int, n_values: int, n_moving: int, shapes: Any,
               window: int) -> abi.Frame:
    """A live state of `count` rows for the kernel (its arrays refilled by `RingCall.run`);
    `shapes`: a ring's targets (`ik.driver._Targets`: position (L, mp, 3), rotation
    (L, mo, 3, 3), weights (L, m), point (L, R, 3)), whose shapes past the first axis it
    takes."""
    def rows(shape: tuple[int, ...], dtype=np.float64) -> np.ndarray:
        return np.zeros((count, *shape), dtype=dtype)

    return abi.Frame(
        x_sub=rows((n_values,)), position_target=rows(shapes.position.shape[1:]),
        rotation_target=rows(shapes.rotation.shape[1:]), weights=rows(shapes.weights.shape[1:]),
        lower=rows((n_moving,)), upper=rows((n_moving,)), reference=rows((n_moving,)),
        trust=rows(()), recent=rows((window,)), best_before=rows(()), count=0,
        iterations=rows((), np.int64), total=rows(()), reached=rows((), np.bool_),
        settled=rows((), np.bool_), approach_pull=rows((), np.bool_),
        release=rows((), np.bool_), point_target=rows(shapes.point.shape[1:]))


class RingCall:
    """One ring size's batch call, packed once (`CompiledEngine.ring_call` makes and keeps it).

    After `run`, the arrays read are `frame.x_sub`, `frame.reached`, `frame.iterations`
    (L,) and `out.status`, `out.position_error`, `out.rotation_error`, `out.row_measure`:
    valid until the next `run` (copy what is kept)."""

    def __init__(self, frame: abi.Frame, out: abi.Outputs, pack: abi.Pack,
                 call: Callable[[abi.Pack], None]) -> None:
        self.frame, self.out, self._pack, self._call = frame, out, pack, call
        self.count = frame.x_sub.shape[0]

    def run(self, x_sub: np.ndarray, targets: Any, lower: np.ndarray,
            upper: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """A fresh run of (L, n_sub) start values to its end (its budget, or every row
        reached or stalled) with these targets, (L, n) bounds and posture reference; returns
        (L,) int8 the rows' status (0 live at the budget, 1 reached, 2 stalled). `targets`:
        the ring's (`ik.driver._Targets`, the shapes this call was made for)."""
        frame, out = self.frame, self.out
        # the call's values, and the start of a run's progress history (`Live.restart_history`)
        np.copyto(frame.x_sub, x_sub)
        np.copyto(frame.position_target, targets.position)
        np.copyto(frame.rotation_target, targets.rotation)
        np.copyto(frame.weights, targets.weights)
        np.copyto(frame.point_target, targets.point)
        np.copyto(frame.lower, lower)
        np.copyto(frame.upper, upper)
        np.copyto(frame.reference, reference)
        frame.trust.fill(1.0)
        frame.recent.fill(np.inf)
        frame.best_before.fill(np.inf)
        frame.iterations.fill(0)
        frame.total.fill(np.nan)  # (placeholders: a fresh call scores the start itself)
        frame.reached.fill(False)
        frame.settled.fill(False)
        frame.approach_pull.fill(True)
        frame.release.fill(False)
        # the outputs as `CompiledEngine` makes them (zeros where it starts from zeros)
        out.position_error.fill(0.0)
        out.rotation_error.fill(0.0)
        out.status.fill(0)
        out.row_error.fill(0.0)
        out.row_measure.fill(0.0)
        out.row_reached.fill(False)
        self._call(self._pack)
        return out.status
