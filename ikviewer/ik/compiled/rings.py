"""A key window's rings on the compiled engine: the live state and outputs of the window's F
rows made once, and each ring's kernel call a pack that points at its rows.

`ik.solve_batch_in_rings` solves a clip editor's key window ring by ring (the drag's re-solve:
60 rings of one or two rows); a ring's kernel takes about 15-20 µs, and building its live
state, outputs and argument pack per ring (`ik.driver._Run`, `CompiledEngine.run`) cost
several times that. Here every ring's pack is a row of one (rings, N_SLOTS) int64 array made
by one numpy expression from the window's pack: the addresses of the frame's and outputs'
arrays moved to the ring's first row and their row count set to the ring's (the log, which
is (n_iterations, L), keeps its address and takes the ring's count as its second axis). A
ring's call is the call a fresh run's first makes (`CompiledEngine.run` with ``fresh``): the
same values in the kernel's arrays, so the same result bit for bit
(tests/test_batch_rings.py).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ikviewer.ik.compiled import abi


def window_frame(count: int, n_values: int, n_moving: int, shapes: Any,
                 window: int) -> abi.Frame:
    """The live state of a window of `count` rows for the kernel; `shapes`: the window's
    targets (`ik.driver._Targets`: position (F, mp, 3), rotation (F, mo, 3, 3), weights
    (F, m), point (F, R, 3)), whose shapes past the first axis it takes."""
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


class WindowCall:
    """A window's kernel calls, ring by ring (`CompiledEngine.window_call` makes and keeps
    one per window size).

    `start(targets)` before a window's rings: its targets in, every row's progress history
    and outputs as a fresh run starts them; then per ring, its start values and bounds
    written into `frame`'s rows (`x_sub`, `lower`, `upper`, `reference`) and `run(k)`. The
    rows' outcome is read from `frame.x_sub`, `frame.reached`, `frame.iterations` and
    `out.status`, `out.position_error`, `out.rotation_error`, `out.row_measure`."""

    def __init__(self, frame: abi.Frame, out: abi.Outputs, pack: abi.Pack,
                 entry: Callable[[int], int]) -> None:
        """`frame`, `out`: the window's arrays (F rows; the log (n_iterations, F)), packed in
        `pack` with the engine's tables; `entry(address)` runs the kernel on a pack's ints
        (0: it failed)."""
        self.frame, self.out, self._pack, self._entry = frame, out, pack, entry
        self.count = frame.x_sub.shape[0]
        step = np.zeros(abi.N_SLOTS, dtype=np.int64)  # bytes per row at an address slot
        rows = np.zeros(abi.N_SLOTS, dtype=np.int64)  # 1 at a slot holding the row count
        for arrays in (frame, out):
            for name, array in zip(arrays._fields, arrays, strict=True):
                if not isinstance(array, np.ndarray):
                    continue
                at = abi.SLOT[name]
                axis = 1 if name == "log" else 0  # (the log is (n_iterations, L))
                if array.shape[axis] != self.count or not array.flags.c_contiguous:
                    raise ValueError(f"a window call's {name} must be C-contiguous with its "
                                     f"{self.count} rows along axis {axis}")
                rows[at + 1 + axis] = 1  # (the address, then the shape: `abi.Pack`)
                if axis == 0:  # (the log stays: a ring's is the first entries of the window's)
                    step[at] = array.strides[0]
        self._base = np.where(rows == 1, 0, pack.ints)
        self._step, self._rows = step, rows
        self._packs = self._base[None]  # (rings, N_SLOTS): each ring's pack (`start`)

    def start(self, targets: Any, rings: Sequence[slice]) -> None:
        """Before a window's rings: its (F, ...) targets (`ik.driver._Targets`) in, every
        row's progress history and outputs as a fresh run starts them
        (`Live.restart_history`; total a placeholder, a fresh call scores the start itself),
        and each ring's pack."""
        frame, out = self.frame, self.out
        np.copyto(frame.position_target, targets.position)
        np.copyto(frame.rotation_target, targets.rotation)
        np.copyto(frame.weights, targets.weights)
        np.copyto(frame.point_target, targets.point)
        fresh_history(frame)
        frame.iterations.fill(0)
        frame.total.fill(np.nan)
        frame.reached.fill(False)
        # the outputs as `CompiledEngine` makes them (zeros where it starts from zeros)
        out.position_error.fill(0.0)
        out.rotation_error.fill(0.0)
        out.status.fill(0)
        out.row_error.fill(0.0)
        out.row_measure.fill(0.0)
        out.row_reached.fill(False)
        first = np.array([ring.start for ring in rings], dtype=np.int64)
        size = np.array([ring.stop for ring in rings], dtype=np.int64) - first
        self._packs = self._base + first[:, None] * self._step + size[:, None] * self._rows

    def run(self, k: int) -> None:
        """Ring k's fresh run to its end (its budget, or every row reached or stalled), from
        the start values and bounds written into its rows."""
        packs = self._packs
        if self._entry(packs.ctypes.data + k * packs.strides[0]) == 0:
            raise RuntimeError("the compiled IK kernel failed (its error is printed above)")


def fresh_history(live: Any) -> None:
    """Every row's progress history started afresh in place (trust, stall ring, settling, the
    posture's pull on the way, released limits), as numpy's `Live.restart_history` starts
    it: `live` is a frame's arrays (`CompiledFrame`, a `WindowCall`'s frame)."""
    live.trust.fill(1.0)
    live.recent.fill(np.inf)
    live.best_before.fill(np.inf)
    live.settled.fill(False)
    live.approach_pull.fill(True)
    live.release.fill(False)
