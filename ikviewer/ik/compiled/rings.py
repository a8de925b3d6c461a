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


def _history_parts(memory: np.ndarray, count: int) -> tuple[np.ndarray, ...]:
    """(trust, best_before, total (L,), recent (L, window)) carved from `memory`."""
    trust, best_before, total = (memory[i * count:(i + 1) * count] for i in range(3))
    return trust, best_before, total, memory[3 * count:].reshape(count, -1)


def _flag_parts(memory: np.ndarray, count: int) -> tuple[np.ndarray, ...]:
    """(reached, settled, approach_pull, release) (L,) carved from `memory`."""
    return tuple(memory[i * count:(i + 1) * count] for i in range(4))


def ring_frame(count: int, n_values: int, n_moving: int, shapes: Any,
               window: int) -> tuple[abi.Frame, np.ndarray, np.ndarray]:
    """A live state of `count` rows for the kernel (its arrays refilled by `RingCall.run`),
    and the float and bool memory its progress history is carved from (so a run's start is
    two copies); `shapes`: a ring's targets (`ik.driver._Targets`: position (L, mp, 3),
    rotation (L, mo, 3, 3), weights (L, m), point (L, R, 3)), whose shapes past the first
    axis it takes."""
    def rows(shape: tuple[int, ...], dtype=np.float64) -> np.ndarray:
        return np.zeros((count, *shape), dtype=dtype)

    history = np.zeros(count * (3 + window))
    trust, best_before, total, recent = _history_parts(history, count)
    flags = np.zeros(4 * count, dtype=np.bool_)
    reached, settled, approach_pull, release = _flag_parts(flags, count)
    frame = abi.Frame(
        x_sub=rows((n_values,)), position_target=rows(shapes.position.shape[1:]),
        rotation_target=rows(shapes.rotation.shape[1:]), weights=rows(shapes.weights.shape[1:]),
        lower=rows((n_moving,)), upper=rows((n_moving,)), reference=rows((n_moving,)),
        trust=trust, recent=recent, best_before=best_before, count=0,
        iterations=rows((), np.int64), total=total, reached=reached, settled=settled,
        approach_pull=approach_pull, release=release,
        point_target=rows(shapes.point.shape[1:]))
    return frame, history, flags


class RingCall:
    """One ring size's batch call, packed once (`CompiledEngine.ring_call` makes and keeps it).

    After `run`, the arrays read are `frame.x_sub`, `frame.reached`, `frame.iterations`
    (L,) and `out.status`, `out.position_error`, `out.rotation_error`, `out.row_measure`:
    valid until the next `run` (copy what is kept)."""

    def __init__(self, frame: abi.Frame, history: np.ndarray, flags: np.ndarray,
                 out: abi.Outputs, pack: abi.Pack, call: Callable[[abi.Pack], None]) -> None:
        """`frame`, `history`, `flags`: `ring_frame`'s; `out` the outputs and `pack` the
        arguments packed with them; `call(pack)` runs the kernel."""
        self.frame, self.out, self._pack, self._call = frame, out, pack, call
        count = self.count = frame.x_sub.shape[0]
        self._history, self._flags = history, flags
        # a run's start, as `Live.restart_history` makes it (total a placeholder: a fresh
        # call scores the start itself)
        self._history_start = np.empty_like(history)
        trust, best_before, total, recent = _history_parts(self._history_start, count)
        trust.fill(1.0)
        best_before.fill(np.inf)
        total.fill(np.nan)
        recent.fill(np.inf)
        self._flags_start = np.zeros_like(flags)
        _flag_parts(self._flags_start, count)[2].fill(True)  # (approach_pull)

    def run(self, x_sub: np.ndarray, targets: Any, lower: np.ndarray,
            upper: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """A fresh run of (L, n_sub) start values to its end (its budget, or every row
        reached or stalled) with these targets, (L, n) bounds and posture reference; returns
        (L,) int8 the rows' status (0 live at the budget, 1 reached, 2 stalled). `targets`:
        the ring's (`ik.driver._Targets`, the shapes this call was made for)."""
        frame, out = self.frame, self.out
        np.copyto(frame.x_sub, x_sub)
        np.copyto(frame.position_target, targets.position)
        np.copyto(frame.rotation_target, targets.rotation)
        np.copyto(frame.weights, targets.weights)
        np.copyto(frame.point_target, targets.point)
        np.copyto(frame.lower, lower)
        np.copyto(frame.upper, upper)
        np.copyto(frame.reference, reference)
        np.copyto(self._history, self._history_start)
        np.copyto(self._flags, self._flags_start)
        frame.iterations.fill(0)
        # the outputs as `CompiledEngine` makes them (zeros where it starts from zeros)
        out.position_error.fill(0.0)
        out.rotation_error.fill(0.0)
        out.status.fill(0)
        out.row_error.fill(0.0)
        out.row_measure.fill(0.0)
        out.row_reached.fill(False)
        self._call(self._pack)
        return out.status
