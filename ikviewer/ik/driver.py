"""Solving a `Problem`: `solve` (one pose), `Stepper` (a few iterations per frame, warm) and
`solve_batch` (F frames in one call, no Python loop over frames inside an iteration).

One iteration, for every live frame at once: the goals' residuals and exact Jacobians at the
current values are stacked into one weighted system (position rows first, then orientation
rows times the problem's ``orientation_scale``); the method proposes an update; DOFs sitting
on a joint limit that the update would push further out leave the system and it is solved
again; the posture pull, projected into the goals' null space, is added; the update is scaled
so no rotation changes by more than the angle cap; DOFs the update would carry past a limit are
clamped there and the others re-solve once for what they could not do. The step is then taken
times a per-frame trust factor, but only where it does not increase the weighted total error
(or keeps every goal reached while the posture settles); otherwise the frame stays and its
trust halves (it doubles back after each accepted step). So errors never increase, and a body
reaching for an unreachable target settles instead of oscillating.

A frame stops when every goal is reached (and, with a posture, the pose has settled), when it
stalls (see `GoalParams.stall_progress`: judged against what the step size allows, so a small
step that still makes steady progress is *moving*, never *unreachable*), or at the iteration
budget. A frame that stalls with a knee or elbow nearly straight short of its end goal is
first bent off it and goes on (`ikviewer.ik.bend`, once per run, no jump). `solve` then
tries a stalled frame once more from mid-range (kept only if better); `Stepper` never does,
so the viewer's pose never jumps and a frame never runs more iterations than it was given.
Limits are widened to the start values: a DOF that starts outside its range may come back
in, never go further out (`ikviewer.ik.limits.clamp_into_limits` moves a pose inside when
that is wanted).
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from ikviewer.errors import GoalError, PoseError, UsageError
from ikviewer.ik import compiled as compiled_path
from ikviewer.ik.bend import MAX_BENDS
from ikviewer.ik.engine import Engine, Eval, Live
from ikviewer.ik.goals import PinGoal, PinMode
from ikviewer.ik.goals.base import HUGE, check_point, check_rotation
from ikviewer.ik.goals.posture import PostureReference
from ikviewer.ik.params import GoalParams
from ikviewer.ik.problem import Problem
from ikviewer.ik.reduced import Frames
from ikviewer.ik.results import BatchResult, GoalReport, IKState, SolveResult


class _Targets(NamedTuple):
    position: np.ndarray  # (F, mp, 3)
    rotation: np.ndarray  # (F, mo, 3, 3)
    weights: np.ndarray  # (F, m)
    point: np.ndarray  # (F, mx, 3) the row goals' (pole, aim, com) target points


def _check_values(values: np.ndarray, n_dofs: int, copy: bool = True) -> np.ndarray:
    """(F, n_dofs) float values, checked (PoseError otherwise); a copy, or with ``copy=False``
    `values` itself when it already is a float array (the caller then never writes to it)."""
    out = np.array(values, dtype=float) if copy else np.asarray(values, dtype=float)
    if out.ndim == 1:
        out = out[None]
    if out.ndim != 2 or out.shape[1] != n_dofs:
        raise PoseError(f"expected values of shape (frames, {n_dofs}), got {np.shape(values)}")
    if not math.isfinite(np.add.reduce(out, axis=None)) and not np.isfinite(out).all():
        raise PoseError("the start values contain NaN or infinite values")
    return out


def same_values(values: object, last: np.ndarray) -> bool:
    """`values` (any array-like) equals the array `last` (np.array_equal's answer; for the
    usual float array, first by its bytes, which is cheaper: the viewer asks every frame)."""
    if type(values) is np.ndarray and values.dtype is last.dtype and \
            values.shape == last.shape and values.tobytes() == last.tobytes():
        return True
    return bool(np.array_equal(values, last))


def _resolve_targets(engine: Engine, start: Frames | None, count: int,
                     targets: Sequence | None, weights: np.ndarray | None) -> _Targets:
    """Per-frame targets: the goals' own, the overrides, the pins' from the start frames
    (`start` may be None when there are no pins)."""
    problem = engine.problem
    goals = problem.goals
    if targets is not None and len(targets) != len(goals):
        raise GoalError(f"targets: expected {len(goals)} entries (one per goal), "
                        f"got {len(targets)}")
    position = np.empty((count, engine.position_goals.size, 3))
    rotation = np.empty((count, engine.rotation_goals.size, 3, 3))
    for slot, i in enumerate(engine.position_goals):
        goal = goals[i]
        override = None if targets is None else targets[i]
        if isinstance(override, tuple):
            override = override[0]
        if isinstance(goal, PinGoal):
            position[:, slot] = start.tip[:, engine.position_bones[slot]]
        elif override is not None:
            position[:, slot] = _per_frame(override, (3,), count, f"targets[{i}]")
        else:
            position[:, slot] = goal.target_world
    for slot, i in enumerate(engine.rotation_goals):
        goal = goals[i]
        override = None if targets is None else targets[i]
        if isinstance(override, tuple):
            override = override[1]
        if isinstance(goal, PinGoal) and goal.mode is PinMode.POSE:
            rotation[:, slot] = start.rotation[:, engine.rotation_bones[slot]]
        elif override is not None:
            rotation[:, slot] = _per_frame(override, (3, 3), count, f"targets[{i}]")
        else:
            rotation[:, slot] = goal.rotation_world
    point = np.empty((count, engine.row_goals.size, 3))
    for slot, i in enumerate(engine.row_goals):
        override = None if targets is None else targets[i]
        point[:, slot] = goals[i].target_world if override is None else \
            _per_frame(override, (3,), count, f"targets[{i}]")
    goal_weights = np.array([g.weight for g in goals], dtype=float)
    if weights is None:
        scaled = np.broadcast_to(goal_weights, (count, len(goals))).copy()
    else:
        w = np.asarray(weights, dtype=float)
        if w.shape != (count, len(goals)) or not np.isfinite(w).all() or (w < 0).any():
            raise GoalError(f"weights: expected finite values >= 0 of shape "
                            f"{(count, len(goals))}, got shape {w.shape}")
        scaled = w * goal_weights
    return _Targets(position, rotation, scaled, point)


def _per_frame(value: object, shape: tuple[int, ...], count: int, where: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape == shape:
        checker = check_point if shape == (3,) else check_rotation
        return checker(array, where)
    if array.shape != (count, *shape):
        raise GoalError(f"{where}: expected shape {shape} or {(count, *shape)}, "
                        f"got {array.shape}")
    if not np.isfinite(array).all():
        raise GoalError(f"{where}: values must be finite")
    if shape == (3, 3):
        error = np.abs(array @ np.swapaxes(array, -1, -2) - np.eye(3)).max(axis=(1, 2))
        bad = np.nonzero((error > 1e-6) | (np.linalg.det(array) < 0.0))[0]
        if bad.size:
            raise GoalError(f"{where}: frame {int(bad[0])} is not a rotation matrix "
                            "(orthonormal within 1e-6, determinant +1)")
    elif np.abs(array).max() > HUGE:
        raise GoalError(f"{where}: coordinates beyond {HUGE:g} file units")
    return array


class _Run:
    """A live state over frames and the outcome arrays it fills in."""

    def __init__(self, engine: Engine, x_sub: np.ndarray, targets: _Targets,
                 reference: np.ndarray, frames: Frames | None = None) -> None:
        self.engine = engine
        count = x_sub.shape[0]
        # compiled: the kernel scores the start itself in the run's first call (see `run`)
        self._fresh = engine.compiled() is not None
        self.engine_name = "compiled" if self._fresh else "numpy"
        if self._fresh:
            ev = Eval(x_sub.copy(), None, None, None, np.full(count, np.nan),
                      np.zeros(count, dtype=bool))
        else:
            ev = engine.evaluate(x_sub.copy(), targets.position, targets.rotation,
                                 targets.weights, frames=frames, point_target=targets.point)
            # (with an anchor the evaluation re-derived the root, equal to rounding: keep
            # the values exactly as given until a step is taken)
            ev = ev._replace(x_sub=x_sub.copy())
        lower, upper = engine.bounds(x_sub[:, engine.moving])
        self.live = Live(np.arange(count), ev, targets.position, targets.rotation,
                          targets.weights, lower, upper, reference,
                          engine.params.stall_window, targets.point)
        self.x_sub = x_sub.copy()
        self.total = ev.total.copy()
        self.reached = ev.reached.copy()
        self.iterations = np.zeros(count, dtype=int)
        self.distance = np.zeros((count, engine.position_goals.size))
        self.tips = np.zeros((count, engine.position_goals.size, 3))  # the goals' tips
        self.angle = np.zeros((count, engine.rotation_goals.size))
        self.row_measure = np.zeros((count, engine.row_goals.size))  # (angle rad, distance)
        self.row_reached = np.zeros((count, engine.row_goals.size), dtype=bool)
        self.state = np.empty(count, dtype=object)  # (np.full mangles str enums)
        self.state[:] = IKState.MOVING
        self.errors: list[np.ndarray] = []
        self.final_frames: Frames | None = None  # one frame: its frames when it retired
        if not self._fresh:
            engine.stalled(self.live)  # the start counts as the first entry of the history
            first = ev.reached
            self.state[first] = IKState.CONVERGED
            self._retire(first)
            self.flush()  # (the outcome of a run not iterated yet: its start's)

    @property
    def fresh(self) -> bool:
        """The start is not scored yet (a compiled run scores it in its first call)."""
        return self._fresh

    @property
    def finished(self) -> bool:
        """No frame is live any more."""
        return self.live.frame_index.size == 0

    def advance(self, n_iterations: int) -> np.ndarray:
        """`run`, then frame 0's weighted total after each iteration done."""
        before = len(self.errors)
        self.run(n_iterations)
        return np.array([e[0] for e in self.errors[before:]])

    def report_errors(self) -> tuple[list[float], list[float]]:
        """Frame 0's position goals' distances and rotation goals' angles (radians)."""
        return self.distance[0].tolist(), self.angle[0].tolist()

    def report_rows(self) -> tuple[list[float], list[bool]]:
        """Frame 0's row goals' measures (angle in radians, or distance) and verdicts."""
        return self.row_measure[0].tolist(), self.row_reached[0].tolist()

    def tip(self, slot: int) -> np.ndarray:
        """(3,) frame 0's tip of position goal `slot` (a copy)."""
        return self.tips[0, slot].copy()

    def set_base(self, base: np.ndarray) -> None:
        """The (n_dofs,) pose this run's values came from (`full_values` takes it each
        time: nothing to keep)."""

    def values_changed(self) -> None:
        """x_sub was written to from outside (`_restart`): nothing to follow."""

    def full_values(self, base: np.ndarray) -> np.ndarray:
        """(n_dofs,) `base` with frame 0's values in (a new array)."""
        values = base.copy()
        values[self.engine.model.value_index] = self.x_sub[0]
        return values

    def _retire(self, mask: np.ndarray) -> None:
        live = self.live
        if not mask.any():
            return
        if mask.all():  # (every live frame: plain slices, no fancy indexing)
            self._store(self._live_rows(), live.ev, live.iterations, slice(None))
        else:
            self._store(live.frame_index[mask], live.ev, live.iterations, mask)
        if self.x_sub.shape[0] == 1:
            self.final_frames = live.ev.frames
        live.keep(~mask)

    def _live_rows(self) -> np.ndarray | slice:
        """The outcome rows of the live frames (a slice while every frame is live)."""
        live = self.live
        return slice(None) if live.frame_index.size == self.x_sub.shape[0] else \
            live.frame_index

    def _store(self, where: np.ndarray | slice, ev: Eval, iterations: np.ndarray,
               mask: np.ndarray | slice) -> None:
        self.x_sub[where] = ev.x_sub[mask]
        self.total[where] = ev.total[mask]
        self.reached[where] = ev.reached[mask]
        self.iterations[where] = iterations[mask]
        self.distance[where] = np.sqrt(np.add.reduce(ev.position_error[mask] ** 2, axis=-1))
        self.tips[where] = ev.frames.tip[mask][:, self.engine.position_bones]
        self.angle[where] = np.sqrt(np.add.reduce(ev.rotation_error[mask] ** 2, axis=-1))
        if ev.rows is not None:
            self.row_measure[where] = ev.rows.measure[mask]
            self.row_reached[where] = ev.rows.reached[mask]

    def run(self, n_iterations: int) -> None:
        """Up to `n_iterations` more iterations of every live frame."""
        engine, live = self.engine, self.live
        count = self.x_sub.shape[0]
        kernel = engine.compiled()
        if kernel is not None and live.frame_index.size and (n_iterations > 0 or self._fresh):
            self._run_compiled(kernel, n_iterations)
            return
        for _ in range(n_iterations):
            if live.frame_index.size == 0:
                break
            engine.advance(live)
            stalled = engine.stalled(live)
            if live.frame_index.size == count:
                self.errors.append(live.ev.total.copy())
            else:
                log = np.full(count, np.nan)
                log[live.frame_index] = live.ev.total
                self.errors.append(log)
            done = engine.done(live)
            stalled &= ~live.ev.reached
            if np.logical_or.reduce(stalled):  # a straight limb bent off its limit goes on
                stalled &= ~engine.bend_live(live, stalled)
            finished = done | stalled
            if np.logical_or.reduce(finished):
                self.state[live.frame_index[done]] = IKState.CONVERGED
                self.state[live.frame_index[stalled]] = IKState.UNREACHABLE
                self._retire(finished)
                live = self.live
        self.flush()

    def _run_compiled(self, kernel, n_iterations: int) -> None:
        """`run` with the compiled kernel (`ikviewer.ik.compiled`): the same iterations."""
        live = self.live
        count = self.x_sub.shape[0]
        outcome = kernel.run(live, n_iterations, self._fresh)
        self._fresh = False
        live.ev = outcome.ev
        status, totals, done = outcome.status, outcome.totals, outcome.done
        again = 0
        if (status == 2).any():  # a straight limb bent off its limit goes on (`Engine.bend`)
            bent = self.engine.bend_live(live, status == 2)
            if bent.any():
                status = np.where(bent, 0, status)
                # (only when every other frame has stopped: none runs past its budget)
                if not ((status == 0) & ~bent).any():
                    again = n_iterations - int(done[bent].max())
        stopped = status != 0
        steps = n_iterations if not stopped.all() else int(done.max(initial=0))
        if live.frame_index.size == count and steps == totals.shape[0]:
            self.errors.extend(totals)  # (rows of a fresh array: no copies needed)
        else:  # (a bent frame goes on: its budget's entries, nan after the last iteration)
            entries = np.full((steps, count), np.nan)
            entries[:totals.shape[0], live.frame_index] = totals
            self.errors.extend(entries)
        if stopped.any():
            self.state[live.frame_index[status == 1]] = IKState.CONVERGED
            self.state[live.frame_index[status == 2]] = IKState.UNREACHABLE
            self._retire(stopped)
        if again > 0 and self.live.frame_index.size:
            self._run_compiled(kernel, again)
            return
        self.flush()

    def flush(self) -> None:
        """Copy the live frames' current values into the outcome arrays (they stay live)."""
        live = self.live
        if live.frame_index.size:
            self._store(self._live_rows(), live.ev, live.iterations, slice(None))


class _FrameRun:
    """One frame on the compiled kernel, its live state kept in the kernel's arrays between
    calls (`compiled.CompiledFrame`): `Stepper`'s run when the compiled path is on. The same
    iterations, outcome and retargeting as a one-frame `_Run`, with a few µs of Python per
    call instead of tens. A `Stepper` reuses one for all its runs (`start`)."""

    final_frames = None  # (a compiled run scores its start itself: no frames to hand on)
    engine_name = "compiled"

    def __init__(self, engine: Engine, kernel, targets: _Targets) -> None:
        self.engine = engine
        self.targets = targets
        self.frame = kernel.frame(targets.position, targets.rotation, targets.weights,
                                  engine.params.stall_window, targets.point)
        frame = self.frame
        self.x_sub, self.total, self.reached = frame.x_sub, frame.total, frame.reached
        self.x_row = frame.x_sub[0]  # (n_sub,) the values, a view
        self.iterations = frame.iterations
        self.state = np.empty(1, dtype=object)
        # the outcome as `_Run` has it, (1, ...) views of what the kernel writes (`_restart`
        # writes into them too): the position goals' distances and tips, the rotation goals'
        # angles (radians)
        self.distance, self.tips = frame.distance[None], frame.goal_tips[None]
        self.angle = frame.angle[None]
        self._value_index = engine.model.value_index
        self.finished = False
        self._bends = 0  # straight limbs bent in this run (`_bend`)
        # for `start_at`: the moving DOFs among the values (a slice when contiguous), the
        # bounds' rows, and what the posture reference and the bounds hold now
        self._moving = _as_slice(engine.moving)
        self._lower_row, self._upper_row = frame.lower[0], frame.upper[0]
        posture = engine.problem.posture
        self._start_reference = posture is not None and \
            posture.reference is PostureReference.START
        self._zero_reference = False
        self._unbounded = False
        # the row goals' (pole, aim, com) measures and verdicts, as the kernel writes them
        self.row_measure, self.row_reached = frame.row_measure, frame.row_reached

    def _bend(self) -> bool:
        """`Engine.bend` on the frame's values; when bent, its history restarts there."""
        frame, targets = self.frame, self.targets
        if not self.engine.params.bend_straight_limbs:
            return False
        engine = self.engine
        x_sub = frame.x_sub.copy()
        if not engine.bend(x_sub, targets.position, targets.point, frame.lower,
                           frame.upper)[0]:
            return False
        if engine.anchor is not None:  # (the root re-derived: the anchor holds, as numpy's)
            engine.evaluate(x_sub, targets.position, targets.rotation, targets.weights)
        frame.x_sub[...] = x_sub
        frame.restart_history()
        self.values_changed()
        return True

    def start(self, x_sub: np.ndarray, reference: np.ndarray) -> _FrameRun:
        """Start afresh at (1, n_sub) values with a (1, n) posture reference."""
        self._bends = 0
        engine = self.engine
        lower, upper = engine.bounds(x_sub[:, engine.moving])
        self.frame.start(x_sub[0], lower[0], upper[0], reference[0])
        self._zero_reference = False
        self.state[0] = IKState.MOVING
        self.finished = False
        return self

    def start_at(self, values: np.ndarray) -> _FrameRun:
        """Start afresh at the (n_dofs,) pose `values` (checked: finite, of the skeleton's
        size), which becomes the base: `start` with `set_base`, written into the frame's
        arrays in place (a cold call's set-up in about ten numpy operations instead of
        thirty: the chain API's cold solve, `ikviewer solve`)."""
        self._bends = 0
        engine, frame = self.engine, self.frame
        full = frame.full
        full[:] = values
        x_row = self.x_row
        x_row[:] = full[self._value_index]
        x = x_row[self._moving]  # (a view when the moving DOFs are contiguous)
        if engine.use_limits:
            np.minimum(engine.lower, x, out=self._lower_row)
            np.maximum(engine.upper, x, out=self._upper_row)
        elif not self._unbounded:
            self._lower_row.fill(-np.inf)
            self._upper_row.fill(np.inf)
            self._unbounded = True
        if self._start_reference:
            frame.reference[0] = x
        elif not self._zero_reference:
            frame.reference.fill(0.0)
            self._zero_reference = True
        frame.iterations[0] = 0
        frame.restart_history()
        self.state[0] = IKState.MOVING
        self.finished = False
        return self

    @property
    def fresh(self) -> bool:
        return self.frame.fresh

    def advance(self, n_iterations: int) -> np.ndarray:
        """Up to `n_iterations` iterations; the weighted total after each."""
        status, errors = self.frame.run(n_iterations)
        while status == 2 and self._bends < MAX_BENDS and self._bend():
            # a straight limb bent off its limit: the solve goes on (`Engine.bend`)
            self._bends += 1
            left = n_iterations - errors.size
            if left <= 0:
                status = 0
                break
            status, more = self.frame.run(left)
            errors = np.concatenate((errors, more))
        if status:
            self.state[0] = IKState.CONVERGED if status == 1 else IKState.UNREACHABLE
            self.finished = True
        return errors

    def set_base(self, base: np.ndarray) -> None:
        """The (n_dofs,) pose the frame's values came from: the frame keeps the whole pose,
        and each call writes its values into it."""
        self.frame.full[:] = base

    def values_changed(self) -> None:
        """x_sub was written to from outside (`_restart`): the whole pose follows."""
        self.frame.full[self._value_index] = self.x_row

    def full_values(self, base: np.ndarray) -> np.ndarray:
        """(n_dofs,) the whole pose (`base`, which the frame keeps, with the values in)."""
        return self.frame.full.copy()

    def tip(self, slot: int) -> np.ndarray:
        """(3,) the tip of position goal `slot` (a copy)."""
        return self.frame.goal_tips[slot].copy()

    def report_errors(self) -> tuple[list[float], list[float]]:
        """The position goals' distances and the rotation goals' angles (radians), as
        plain floats (what a call's reports read)."""
        frame = self.frame
        return frame.distance.tolist(), frame.angle.tolist()

    def report_rows(self) -> tuple[list[float], list[bool]]:
        """The row goals' measures (radians or file units) and verdicts."""
        return self.row_measure[0].tolist(), self.row_reached[0].tolist()

    def rescore(self, moved_far: bool) -> None:
        """The targets moved (written into `targets` in place) while the frame is live:
        as `Stepper._restart_history` does for a `_Run`."""
        engine, frame, targets = self.engine, self.frame, self.targets
        if moved_far:  # as a fresh run from here starts: bounds, history, the start scored
            lower, upper = engine.bounds(frame.x_sub[:, engine.moving])
            frame.lower[...], frame.upper[...] = lower, upper
            frame.restart_history()
            return
        ev = engine.evaluate(frame.x_sub.copy(), targets.position, targets.rotation,
                             targets.weights, derive=False, point_target=targets.point)
        frame.touched()
        if ev.rows is not None:
            frame.row_error[...] = ev.rows.error
            frame.row_measure[...] = ev.rows.measure
            frame.row_reached[...] = ev.rows.reached
        frame.total[0], frame.reached[0] = ev.total[0], ev.reached[0]
        frame.position_error[...] = ev.position_error
        frame.rotation_error[...] = ev.rotation_error
        frame.distance[:] = [math.sqrt(a * a + b * b + c * c)  # (as the kernel computes them)
                             for a, b, c in ev.position_error[0].tolist()]
        frame.angle[:] = [math.sqrt(a * a + b * b + c * c)
                          for a, b, c in ev.rotation_error[0].tolist()]
        if ev.reached[0]:
            self.state[0] = IKState.CONVERGED
            self.finished = True


def _as_slice(indices: np.ndarray) -> slice | np.ndarray:
    """`indices` (sorted ints) as the slice it spans when they are contiguous (indexing by
    it is a view: no gather), else themselves."""
    count = indices.size
    if count and int(indices[-1]) - int(indices[0]) == count - 1 and \
            bool((np.diff(indices) == 1).all()):
        return slice(int(indices[0]), int(indices[0]) + count)
    return indices


def _reference(engine: Engine, x_sub: np.ndarray) -> np.ndarray:
    posture = engine.problem.posture
    if posture is not None and posture.reference is PostureReference.START:
        return x_sub[:, engine.moving].copy()
    return np.zeros((x_sub.shape[0], engine.moving.size))


def _restart(engine: Engine, run: _Run, targets: _Targets, rows: np.ndarray) -> None:
    """Once, from mid-range (limited DOFs) or nudged (free ones), for stalled frames."""
    lower, upper = engine.lower, engine.upper
    limited = np.isfinite(lower) & np.isfinite(upper) & engine.use_limits
    middle = 0.5 * (np.where(limited, lower, 0.0) + np.where(limited, upper, 0.0))
    nudge = np.random.default_rng(engine.moving.size).uniform(-0.25, 0.25, engine.moving.size)
    nudge = np.where(engine.is_rotation, nudge, 0.0)
    x_sub = run.x_sub[rows].copy()
    x = x_sub[:, engine.moving]
    x_sub[:, engine.moving] = np.where(limited, middle, x + nudge)
    sub_targets = _Targets(targets.position[rows], targets.rotation[rows], targets.weights[rows],
                           targets.point[rows])
    fresh = _Run(engine, x_sub, sub_targets, _reference(engine, run.x_sub[rows]))
    fresh.run(engine.params.max_iterations)
    margin = np.maximum(engine.params.epsilon, 0.01 * run.total[rows])
    better = fresh.reached | (fresh.total < run.total[rows] - margin)
    where = rows[better]
    run.x_sub[where] = fresh.x_sub[better]
    run.total[where] = fresh.total[better]
    run.reached[where] = fresh.reached[better]
    run.state[where] = fresh.state[better]
    run.distance[where] = fresh.distance[better]
    run.tips[where] = fresh.tips[better]
    run.angle[where] = fresh.angle[better]
    run.row_measure[where] = fresh.row_measure[better]
    run.row_reached[where] = fresh.row_reached[better]
    run.iterations[where] += fresh.iterations[better]


def _reports(engine: Engine, run: _Run) -> tuple[np.ndarray, ...]:
    """(F, m) position errors and (F, m) angle errors (deg), nan where a goal has none."""
    return _goal_reports(engine, run.distance, run.angle, run.row_measure)


def _goal_reports(engine: Engine, distance: np.ndarray, angle_rad: np.ndarray,
                  row_measure: np.ndarray) -> tuple[np.ndarray, ...]:
    """`_reports` of (F, mp) distances, (F, mo) angles (rad), (F, R) row goals' measures."""
    count, m = distance.shape[0], len(engine.problem.goals)
    position = np.full((count, m), np.nan)
    angle = np.full((count, m), np.nan)
    position[:, engine.position_goals] = distance
    angle[:, engine.rotation_goals] = np.degrees(angle_rad)
    for slot, i in enumerate(engine.row_goals):
        if engine.terms[slot].angular:
            angle[:, i] = np.degrees(row_measure[:, slot])
        else:
            position[:, i] = row_measure[:, slot]
    return position, angle


def _state_values(states: np.ndarray) -> np.ndarray:
    """(F,) str: the values of (F,) `IKState`s (read as each member's ``_value_``: the
    ``.value`` property costs 0.5 µs a frame, 0.25 ms on a 517-frame clip)."""
    return np.array([state._value_ for state in states.tolist()])


def _full_values(engine: Engine, values: np.ndarray, x_sub: np.ndarray) -> np.ndarray:
    out = values.copy()
    out[:, engine.model.value_index] = x_sub
    return out


def solve_batch(problem: Problem, values: np.ndarray, params: GoalParams | None = None,
                targets: Sequence | None = None, weights: np.ndarray | None = None
                ) -> BatchResult:
    """Solve the same problem on F frames at once.

    Args:
        problem: the problem (its goals give the structure and default targets).
        values: (F, n_dofs) per-frame start values (radians, file units); not mutated.
        params: parameters (defaults when None).
        targets: None, or one entry per goal: None (the goal's own target), (F, 3) or (3,)
            for a position goal, (F, 3, 3) for an orientation goal, a pair for a pose goal;
            pins ignore it (they hold their start).
        weights: None, or (F, m) factors >= 0 on the goals' weights (0: inactive there).

    Returns:
        The `BatchResult`.
    """
    began = time.perf_counter()
    params = params if params is not None else GoalParams()
    full = _check_values(values, problem.skeleton.n_dofs, copy=False)  # (only read)
    compiled_path.choice.prepare(_NUMPY_SECONDS_PER_FRAME * full.shape[0])
    key = _batch_structure_key(problem, params)
    engine = _take_engine(key, problem, params)
    try:
        return _solve_batch(engine, full, params, targets, weights, began)
    finally:
        _give_back_engine(key, engine)


def _solve_batch(engine: Engine, full: np.ndarray, params: GoalParams,
                 targets: Sequence | None, weights: np.ndarray | None,
                 began: float) -> BatchResult:
    """`solve_batch` with its engine."""
    x_sub = engine.model.sub_values(full)
    start = engine.frames(x_sub) if engine.has_pins else None  # (pins hold the start)
    resolved = _resolve_targets(engine, start, x_sub.shape[0], targets, weights)
    if engine.compiled() is not None and x_sub.shape[0] <= _RING_CALL_ROWS:
        return _rings_result(engine, [slice(0, x_sub.shape[0])], lambda k, values: full,
                             resolved, params, began)
    run = _solved_run(engine, x_sub, resolved, params, start)
    position, angle = _reports(engine, run)
    return BatchResult(
        values=_full_values(engine, full, run.x_sub), reached=run.reached.copy(),
        states=_state_values(run.state), iterations=run.iterations.copy(),
        position_error=position, orientation_error_deg=angle,
        seconds=time.perf_counter() - began, engine=run.engine_name)


def _solved_run(engine: Engine, x_sub: np.ndarray, resolved: _Targets, params: GoalParams,
                start: Frames | None) -> _Run:
    """The run of (F, n_sub) start values to its end (stalled frames restarted once)."""
    run = _Run(engine, x_sub, resolved, _reference(engine, x_sub), frames=start)
    run.run(params.max_iterations)
    stalled = np.nonzero(run.state == IKState.UNREACHABLE)[0]
    if params.restart_on_stall and stalled.size:
        _restart(engine, run, resolved, stalled)
    return run


def solve_batch_in_rings(problem: Problem, rings: Sequence[slice],
                         start_of: Callable[[int, np.ndarray], np.ndarray],
                         params: GoalParams | None = None, targets: Sequence | None = None,
                         weights: np.ndarray | None = None) -> BatchResult:
    """Solve F frames in turns: `rings` (slices of the F rows, in order, covering them) one
    after another, each ring's start made from the rings solved before it (a clip editor's key
    window solved from the key frame outward, each frame from its inner neighbour's result).
    Each ring is solved as `solve_batch` solves its rows, with the same result bit for bit;
    this call makes the set-up (the engine, the targets, their checks) once for all rings.

    Args:
        problem: the problem; without pins (a pin holds its start, which a ring does not have
            before `start_of` gives it: make it a goal with the target it holds).
        rings: slices of the rows 0..F-1, in the order they are solved.
        start_of: ``start_of(k, values)`` gives ring k's (len(ring), n_dofs) start values;
            `values` (F, n_dofs) holds the solved rows of rings 0..k-1 (the others unset).
        params, targets, weights: as `solve_batch`'s, over the F rows.
    """
    began = time.perf_counter()
    params = params if params is not None else GoalParams()
    count = sum(ring.stop - ring.start for ring in rings)
    if any(isinstance(goal, PinGoal) for goal in problem.goals):
        raise GoalError("solve_batch_in_rings: the problem has pins (they hold their start): "
                        "give each the target it holds as a goal")
    compiled_path.choice.prepare(_NUMPY_SECONDS_PER_FRAME * count)
    key = _batch_structure_key(problem, params)
    engine = _take_engine(key, problem, params)
    try:
        resolved = _resolve_targets(engine, None, count, targets, weights)
        return _rings_result(engine, rings, start_of, resolved, params, began)
    finally:
        _give_back_engine(key, engine)


# A batch of this many rows at most runs as one ring, through a kept window call on the
# compiled engine (a key frame's solve; a call is kept per batch size, so not for every size)
_RING_CALL_ROWS = 2


def _rings_result(engine: Engine, rings: Sequence[slice],
                  start_of: Callable[[int, np.ndarray], np.ndarray], resolved: _Targets,
                  params: GoalParams, began: float) -> BatchResult:
    """`solve_batch_in_rings` with its engine and (F, ...) targets. On the compiled engine
    each ring runs through the engine's kept window call (`compiled.rings`: no live state or
    pack built per ring); a ring in which a row stalls (a straight limb may be bent off, a
    restart tried) is solved again as `_solved_run` solves it, from the same start, with the
    same result."""
    count = resolved.weights.shape[0]
    n_dofs = engine.problem.skeleton.n_dofs
    values = np.full((count, n_dofs), np.nan)
    # the outcome of the rows solved the general way (`general`: numpy's, a stalled ring's)
    general = np.zeros(count, dtype=bool)
    reached = np.zeros(count, dtype=bool)
    states = np.empty(count, dtype=object)
    iterations = np.zeros(count, dtype=int)
    distance = np.zeros((count, engine.position_goals.size))
    angle_rad = np.zeros((count, engine.rotation_goals.size))
    row_measure = np.zeros((count, engine.row_goals.size))
    value_index = engine.model.value_index
    kernel = engine.compiled()
    name = "numpy" if kernel is None else "compiled"
    call = None if kernel is None or not count else \
        kernel.window_call(resolved, params.max_iterations, params.stall_window)
    if call is not None:
        call.start(resolved, rings)
        frame, out = call.frame, call.out
    for k, ring in enumerate(rings):
        size = ring.stop - ring.start
        full = _check_values(start_of(k, values), n_dofs, copy=False)
        if full.shape[0] != size:
            raise PoseError(f"ring {k}: expected {size} start rows, got {full.shape[0]}")
        x_sub = engine.model.sub_values(full)
        solved = values[ring]  # (a view: `_full_values` written in place)
        solved[...] = full
        if call is not None and size:
            live = frame.x_sub[ring]  # (the ring's rows: the kernel updates them in place)
            live[...] = x_sub
            frame.lower[ring], frame.upper[ring] = engine.bounds(x_sub[:, engine.moving])
            frame.reference[ring] = _reference(engine, x_sub)
            call.run(k)
            if not np.logical_or.reduce(out.status[ring] == 2):
                solved[:, value_index] = live
                continue
        run = _solved_run(engine, x_sub, _Targets(resolved.position[ring],
                                                  resolved.rotation[ring],
                                                  resolved.weights[ring],
                                                  resolved.point[ring]), params, None)
        general[ring] = True
        solved[:, value_index] = run.x_sub
        reached[ring] = run.reached
        states[ring] = run.state
        iterations[ring] = run.iterations
        distance[ring], angle_rad[ring] = run.distance, run.angle
        row_measure[ring] = run.row_measure
        name = run.engine_name
    if call is not None and not general.all():  # (the norms as `_Run._store` takes them)
        kept = ~general
        reached[kept] = frame.reached[kept]
        states[kept] = _KERNEL_STATES[out.status[kept]]
        iterations[kept] = frame.iterations[kept]
        distance[kept] = np.sqrt(np.add.reduce(out.position_error[kept] ** 2, axis=-1))
        angle_rad[kept] = np.sqrt(np.add.reduce(out.rotation_error[kept] ** 2, axis=-1))
        row_measure[kept] = out.row_measure[kept]
    position, angle = _goal_reports(engine, distance, angle_rad, row_measure)
    return BatchResult(values=values, reached=reached, states=_state_values(states),
                       iterations=iterations, position_error=position,
                       orientation_error_deg=angle, seconds=time.perf_counter() - began,
                       engine=name)


# a ring's kernel status (0 live at the budget, 1 reached, 2 stalled) as its `IKState`
_KERNEL_STATES = np.array([IKState.MOVING, IKState.CONVERGED, IKState.UNREACHABLE],
                          dtype=object)


def solve(problem: Problem, values: np.ndarray, params: GoalParams | None = None
          ) -> SolveResult:
    """Solve one pose: iterate until every goal is reached, the solve stalls, or the
    iteration budget is used; after a stall, try once from mid-range (kept if better).
    The set-up (engine, compiled binding, pack) is kept per problem structure and reused by
    the next problem of that structure (see `_structure_key`): the same result, bit for bit.

    Args:
        problem: the problem.
        values: (n_dofs,) start values (radians, file units); not mutated.
        params: parameters (defaults when None).
    """
    params = params if params is not None else GoalParams()
    compiled_path.choice.prepare(_NUMPY_SECONDS_PER_FRAME * 20)  # (before the key reads it)
    key = _structure_key(problem, params)
    stepper = _take_stepper(key, problem)
    if stepper is None:
        stepper = Stepper(problem, params)
    else:
        stepper.adopt(problem)
    try:
        return stepper.iterate(values, params.max_iterations, restart=True)
    finally:
        _give_back(key, stepper)


# `solve`'s per-call set-up (the engine, its compiled binding, the frame's argument pack:
# about as long as a full-body solve itself) is kept for the last few problem structures and
# reused by the next problem of the same structure (`_structure_key`), whose targets and
# start pose are refilled (`Stepper.adopt`). A Stepper is taken out while it solves (a second
# thread, or a solve inside a solve, builds its own) and put back after.
_STEPPER_CACHE_SIZE = 8
_steppers: dict[tuple, Stepper] = {}
_steppers_lock = threading.Lock()


def _array_key(array: np.ndarray | None) -> tuple | None:
    if array is None:
        return None
    array = np.asarray(array)
    return (array.dtype.str, array.shape, array.tobytes())


def _goal_key(goal) -> tuple:
    """A goal's type and every field but its targets (a target is refilled, not built)."""
    parts: list = [type(goal)]
    for field in dataclasses.fields(goal):
        if field.name in _TARGET_FIELDS:
            continue
        value = getattr(goal, field.name)
        parts.append(_array_key(value) if isinstance(value, np.ndarray) else value)
    return tuple(parts)


_TARGET_FIELDS = frozenset({"target_world", "rotation_world"})


def _structure_key(problem: Problem, params: GoalParams) -> tuple | None:
    """What `Engine` and its compiled binding are built from: everything in the problem but
    the goals' targets (weights included: the engine keeps what it derives from them), the
    params, and whether the compiled path is on (an engine binds it once). None when some
    part cannot be a key (then nothing is cached)."""
    posture = problem.posture
    key = (id(problem.skeleton), tuple(_goal_key(g) for g in problem.goals),
           None if posture is None else (posture.weight, posture.reference,
                                         tuple(sorted(posture.stiffness.items()))),
           problem.fixed, problem.root, _array_key(problem.goal_bones),
           _array_key(problem.moving_dofs), _array_key(problem.lower),
           _array_key(problem.upper), _array_key(problem.stiffness),
           _array_key(problem.posture_dofs), problem.length_scale, problem.orientation_scale,
           _array_key(problem.depends), tuple(sorted(problem.masses.items())),
           _array_key(problem.bone_masses), params, compiled_path.is_enabled())
    try:
        hash(key)
    except TypeError:
        return None
    return key


# The last batch problem's key: the same problem object again (a key window's rings, one call
# each) takes it without hashing its arrays' bytes again (a problem is frozen; its arrays are
# not written after it is built).
_last_batch_key: tuple = (None, None, None, None)


def _batch_structure_key(problem: Problem, params: GoalParams) -> tuple | None:
    """`_structure_key`, kept for the last problem object `solve_batch` was given."""
    global _last_batch_key
    last_problem, last_params, enabled, key = _last_batch_key
    if last_problem is problem and last_params == params and \
            enabled == compiled_path.is_enabled():
        return key
    key = _structure_key(problem, params)
    _last_batch_key = (problem, params, compiled_path.is_enabled(), key)
    return key


def _take_stepper(key: tuple | None, problem: Problem) -> Stepper | None:
    if key is None:
        return None
    with _steppers_lock:
        stepper = _steppers.pop(key, None)
    if stepper is not None and stepper.problem.skeleton is not problem.skeleton:
        return None  # (an id reused by another skeleton: never while the entry holds its own)
    return stepper


def _give_back(key: tuple | None, stepper: Stepper) -> None:
    if key is None:
        return
    with _steppers_lock:
        _steppers.pop(key, None)
        _steppers[key] = stepper  # (the newest last)
        while len(_steppers) > _STEPPER_CACHE_SIZE:
            del _steppers[next(iter(_steppers))]


# `solve_batch` keeps its engine (with its compiled binding: the tables the kernel reads) for
# the last few problem structures the same way: the clip editor solves a key's window ring
# by ring, one call of a few rows per ring, 61 calls of one structure for the walk's hand key,
# where building the engine and binding it took longer than the kernel.
_batch_engines: dict[tuple, Engine] = {}


def _take_engine(key: tuple | None, problem: Problem, params: GoalParams) -> Engine:
    """The kept engine of `problem`'s structure, taking `problem` (its targets), or a new
    one; taken out of the cache while it solves (`_give_back_engine`)."""
    if key is not None:
        with _steppers_lock:
            engine = _batch_engines.pop(key, None)
        if engine is not None and engine.problem.skeleton is problem.skeleton:
            engine.problem = problem  # (the goals' own targets are read from it)
            return engine
    return Engine(problem, params)


def _give_back_engine(key: tuple | None, engine: Engine) -> None:
    if key is None:
        return
    with _steppers_lock:
        _batch_engines.pop(key, None)
        _batch_engines[key] = engine  # (the newest last)
        while len(_batch_engines) > _STEPPER_CACHE_SIZE:
            del _batch_engines[next(iter(_batch_engines))]


def clear_solve_cache() -> None:
    """Forget `solve`'s and `solve_batch`'s kept set-ups (tests; a process that wants the
    memory back)."""
    global _last_batch_key
    with _steppers_lock:
        _steppers.clear()
        _batch_engines.clear()
        _last_batch_key = (None, None, None, None)


class Stepper:
    """Solves one pose a few iterations at a time (the viewer's per-frame IK), warm.

    Warm: a call with the values the last call returned continues where it stopped (history,
    trust, stall verdict kept); other values start afresh. `retarget` moves a goal's target
    (a dragged handle) without losing the warm state; a move beyond epsilon restarts the
    stall history. Never restarts from mid-range (the pose never jumps) and never runs more
    iterations than asked.
    """

    def __init__(self, problem: Problem, params: GoalParams | None = None) -> None:
        self.problem = problem
        self.params = params if params is not None else GoalParams()
        compiled_path.choice.prepare(_NUMPY_SECONDS_PER_FRAME * 20)
        self._engine = Engine(problem, self.params)
        self._targets: list = [None] * len(problem.goals)
        self._run: _Run | _FrameRun | None = None
        self._frame_run: _FrameRun | None = None  # (reused by every compiled run)
        self._resolved: _Targets | None = None
        self._last: bytes | None = None  # the last result's values, as bytes
        self._shape = (problem.skeleton.n_dofs,)
        self._epsilons = (self.params.epsilon, self.params.angle_epsilon_deg)
        # per goal: _report_plan's entry and whether its weight is positive (set with the
        # targets)
        self._plan: list[tuple] = []
        self._idle: SolveResult | None = None  # the answer of a call that can do nothing
        self._stale = False  # the finished run's targets moved: a fresh run is due
        engine = self._engine
        self._position_slot = {g: k for k, g in enumerate(engine.position_goals.tolist())}
        self._rotation_slot = {g: k for k, g in enumerate(engine.rotation_goals.tolist())}
        self._row_slot = {g: k for k, g in enumerate(engine.row_goals.tolist())}
        # per goal: bone, kind, and its slots among the position and the rotation parts
        self._report_plan = [(goal.bone, goal.kind, self._position_slot.get(i, -1),
                              self._rotation_slot.get(i, -1))
                             for i, goal in enumerate(problem.goals)]
        # per row goal (pole, aim, com): its goal index, slot and whether it is an angle
        self._row_plan = [(i, k, engine.terms[k].angular)
                          for i, k in self._row_slot.items()]

    def adopt(self, problem: Problem) -> None:
        """Take `problem`, of the same structure as this Stepper's (`_structure_key`: only
        the goals' targets differ), cold: its targets are written where the runs read them,
        the engine and its compiled binding and pack are kept (`solve`'s cache)."""
        self.reset()
        self.problem = problem
        engine = self._engine
        engine.problem = problem  # (the goals' own targets are read from it)
        self._targets = [None] * len(problem.goals)
        resolved = self._resolved
        if resolved is not None and not engine.has_pins:  # (with pins `iterate` refills them)
            new = _resolve_targets(engine, None, 1, self._targets, None)
            for mine, value in zip(resolved, new, strict=True):
                mine[...] = value

    def engine_label(self) -> str:
        """Which engine iterates: "compiled", or "numpy" (with why, when the compiled path
        is on but does not support this problem)."""
        if not compiled_path.is_enabled():
            return "numpy"
        why = compiled_path.supports(self._engine)
        return "compiled" if why is None else f"numpy ({why})"

    def reset(self) -> None:
        """Forget the warm state."""
        self._run = None
        self._last = None
        self._idle = None
        self._stale = False

    def retarget(self, goal_index: int, target_world: np.ndarray | None = None,
                 rotation_world: np.ndarray | None = None) -> None:
        """Move goal `goal_index`'s target (position and/or rotation), keeping warm state."""
        goal = self.problem.goals[goal_index]
        if isinstance(goal, PinGoal):
            raise GoalError(f"goal {goal_index} is a pin: it holds its start, no target")
        where = f"goal {goal_index}"
        point = None if target_world is None else check_point(target_world, where)
        rotation = None if rotation_world is None else check_rotation(rotation_world, where)
        if goal_index in self._row_slot:
            if rotation is not None:
                raise GoalError(f"{where}: a {goal.kind.value} goal's target is a point")
            self._move_point(goal_index, point)
            return
        self._move_target(goal, goal_index, point, rotation)

    def move_position(self, goal_index: int, target_world: np.ndarray) -> None:
        """`retarget` of a position goal's point, `target_world` already checked by the
        caller ((3,) finite, within `HUGE`, read-only: the chain API's cold call)."""
        goal = self.problem.goals[goal_index]
        resolved = self._resolved
        if self._run is None and resolved is not None and not goal.has_orientation:
            # (no run to restart: the target is written where the next run reads it)
            self._targets[goal_index] = target_world
            resolved.position[0, self._position_slot[goal_index]] = target_world
            return
        self._move_target(goal, goal_index, target_world, None)

    def _move_point(self, goal_index: int, point: np.ndarray | None) -> None:
        """`retarget` for a row goal (pole, aim, com): its target point."""
        if point is None:
            return
        self._targets[goal_index] = point
        run, resolved = self._run, self._resolved
        if resolved is None:
            return
        slot = self._row_slot[goal_index]
        old = resolved.point[0, slot].tolist()
        resolved.point[0, slot] = point
        if run is not None:
            self._restart_history(math.dist(old, point.tolist()) > self.params.epsilon)

    def _move_target(self, goal, goal_index: int, point: np.ndarray | None,
                     rotation: np.ndarray | None) -> None:
        """`retarget` once its arguments are checked (the chain API checks them itself)."""
        old = self._targets[goal_index]
        old_point = old[0] if isinstance(old, tuple) else (old if goal.has_position else None)
        old_rotation = old[1] if isinstance(old, tuple) else (
            old if not goal.has_position else None)
        point = point if point is not None else old_point
        rotation = rotation if rotation is not None else old_rotation
        new = (point, rotation) if goal.has_position and goal.has_orientation else (
            point if goal.has_position else rotation)
        self._targets[goal_index] = new
        run, resolved = self._run, self._resolved
        if resolved is None:
            return
        moved_far = False  # (the resolved targets follow even without a run: a cold call
        if point is not None:  # without pins starts from them)
            slot = self._position_slot[goal_index]
            moved_far |= math.dist(resolved.position[0, slot].tolist(), point.tolist()) > \
                self.params.epsilon
            resolved.position[0, slot] = point
        if rotation is not None:
            slot = self._rotation_slot[goal_index]
            resolved.rotation[0, slot] = rotation
            moved_far = True
        if run is not None:
            self._restart_history(moved_far)

    def _restart_history(self, moved_far: bool) -> None:
        run, resolved = self._run, self._resolved
        assert run is not None and resolved is not None
        self._idle = None
        finished = run.finished
        if not moved_far and finished:
            return  # a stall (or convergence) stands until the target moves beyond epsilon
        engine = self._engine
        if not finished and isinstance(run, _FrameRun):
            run.rescore(moved_far)
            return
        if not finished and run.x_sub.shape[0] == 1:  # the live frame re-scored in place
            live = run.live
            live.position_target, live.rotation_target = resolved.position, resolved.rotation
            live.point_target = resolved.point
            ev = engine.evaluate(live.ev.x_sub, resolved.position, resolved.rotation,
                                 live.weights, frames=live.ev.frames,
                                 point_target=resolved.point)
            live.ev = ev
            if moved_far:  # as a fresh run from here would start (see _Run)
                live.lower, live.upper = engine.bounds(ev.x_sub[:, engine.moving])
                live.restart_history()
                engine.stalled(live)
            if ev.reached[0]:
                run.state[0] = IKState.CONVERGED
                run._retire(ev.reached)
            return
        # finished, moved beyond epsilon: a fresh run from the values it left, built when
        # the next call continues from them (an IKSolver's cold solve never does)
        self._stale = True

    def _fresh_run(self) -> _Run | _FrameRun:
        """A run starting afresh from the finished run's values and the current targets."""
        run = self._run
        assert run is not None
        x_sub = run.x_sub.copy()
        return self._new_run(x_sub, _reference(self._engine, x_sub), run.final_frames)

    def _new_run(self, x_sub: np.ndarray, reference: np.ndarray, frames: Frames | None
                 ) -> _Run | _FrameRun:
        """A run from (1, n_sub) values towards the resolved targets: on the compiled path
        the Stepper's one `_FrameRun`, started afresh (its arrays are reused), else a `_Run`."""
        resolved, engine = self._resolved, self._engine
        assert resolved is not None
        if engine.compiled() is None:
            return _Run(engine, x_sub, resolved, reference, frames=frames)
        return self._compiled_run().start(x_sub, reference)

    def _compiled_run(self) -> _FrameRun:
        """The Stepper's one `_FrameRun` for the resolved targets (built the first time)."""
        frame_run, resolved = self._frame_run, self._resolved
        if frame_run is None or frame_run.targets is not resolved:
            kernel = self._engine.compiled()
            frame_run = self._frame_run = _FrameRun(self._engine, kernel, resolved)
        return frame_run

    def iterate(self, values: np.ndarray, n_iterations: int, *,
                restart: bool = False) -> SolveResult:
        """At most `n_iterations` iterations from `values` (warm if they are the last result).

        Args:
            values: (n_dofs,) pose; not mutated.
            n_iterations: iterations allowed (>= 0).
            restart: after a stall, try once from mid-range (`solve` does; the viewer not).
        """
        began = _clock()
        if type(n_iterations) is not int and (isinstance(n_iterations, bool) or
                                              not isinstance(n_iterations, np.integer)) \
                or n_iterations < 0:
            raise UsageError(f"n_iterations must be an integer >= 0, got {n_iterations!r}")
        run, last = self._run, self._last
        # warm: the values the last call returned (compared by their bytes: the usual case
        # costs no numpy call); they are then the base of the result's pose too
        base = None
        if run is not None and last is not None:
            if type(values) is np.ndarray and values.dtype is _FLOAT and \
                    values.shape == self._shape and values.tobytes() == last:
                base = values
            elif np.array_equal(values, np.frombuffer(last)):
                base = np.frombuffer(last)
        engine = self._engine
        if base is not None and self._stale:
            run = self._run = self._fresh_run()
        self._stale = False
        if base is None and not engine.has_pins and self._resolved is not None and \
                type(values) is np.ndarray and values.dtype is _FLOAT and \
                values.shape == self._shape and engine.compiled() is not None:
            # cold, compiled, the targets resolved already (the chain API's cold solve):
            # the frame takes the pose in place
            if not math.isfinite(np.add.reduce(values)) and not np.isfinite(values).all():
                raise PoseError("the start values contain NaN or infinite values")
            run = self._run = self._compiled_run().start_at(values)
            base = run.frame.full
            self._idle = None
        if base is None:
            full = _check_values(values, self.problem.skeleton.n_dofs)
            x_sub = engine.model.sub_values(full)
            start = None
            if engine.has_pins or self._resolved is None:  # (pins hold where the start puts them)
                start = engine.frames(x_sub)
                resolved = _resolve_targets(engine, start, 1, self._targets, None)
                if self._resolved is None:
                    self._resolved = resolved
                else:  # (in place: a compiled run reads them there)
                    for mine, new in zip(self._resolved, resolved, strict=True):
                        mine[...] = new
                self._plan = [(*plan, w > 0.0) for plan, w in zip(
                    self._report_plan, self._resolved.weights[0].tolist(), strict=True)]
            run = self._run = self._new_run(x_sub, _reference(engine, x_sub), start)
            base = full[0]
            run.set_base(base)
            self._idle = None
        if n_iterations == 0 and run.fresh:
            run.advance(0)  # (a compiled run scores its start in its first call)
        if n_iterations == 0 or run.finished:
            if self._idle is None:
                self._idle = self._result(base, _NO_ERRORS, 0, 0.0)
            return self._idle  # nothing can change: the same answer, no work
        if restart and self.params.restart_on_stall:
            start_iterations = int(run.iterations[0])
            errors = run.advance(n_iterations)
            if run.state[0] is IKState.UNREACHABLE:
                _restart(engine, run, self._resolved, np.array([0]))
                run.values_changed()
            done = int(run.iterations[0]) - start_iterations
        else:
            errors = run.advance(n_iterations)
            done = errors.size  # (one total per iteration done)
        self._idle = None
        return self._result(base, errors, done, _clock() - began)

    def tip_world(self, goal_index: int) -> np.ndarray:
        """(3,) where the last result put goal `goal_index`'s tip (it must have a position)."""
        assert self._run is not None
        return self._run.tip(self._position_slot[goal_index])

    def _result(self, base: np.ndarray, errors: np.ndarray, iterations: int, seconds: float
                ) -> SolveResult:
        """The call's result: `base` (n_dofs,) the pose it started from, with the run's
        values in (`_pose`); the reports from the run's outcome."""
        run = self._run
        assert run is not None
        distance, angle = run.report_errors()
        epsilon, angle_epsilon = self._epsilons
        reports = []
        for bone, kind, p_slot, o_slot, active in self._plan:
            p = None if p_slot < 0 else distance[p_slot]
            a = None if o_slot < 0 else math.degrees(angle[o_slot])
            ok = not active or ((p is None or p <= epsilon) and
                                (a is None or a <= angle_epsilon))
            reports.append(_new_tuple(GoalReport, (bone, kind, p, a, ok)))
        if self._row_plan:
            measure, verdict = run.report_rows()
            for i, slot, angular in self._row_plan:
                bone, kind, active = reports[i][0], reports[i][1], self._plan[i][4]
                value = measure[slot]
                reports[i] = GoalReport(bone, kind, None if angular else value,
                                        math.degrees(value) if angular else None,
                                        not active or verdict[slot])
        return _new_tuple(SolveResult, (self._pose(base), run.state[0], iterations, seconds,
                                        errors, tuple(reports), run.engine_name))

    def _pose(self, base: np.ndarray) -> np.ndarray:
        """(n_dofs,) a new array: `base` with the run's values in, remembered (as bytes)
        for the next call's warm test."""
        assert self._run is not None
        values = self._run.full_values(base)
        self._last = values.tobytes()
        return values


_FLOAT = np.dtype(np.float64)
_clock = time.perf_counter
# what a frame costs the numpy engine, for the first job's choice of engine (auto: see
# `compiled.choice`): a full-body frame's solve takes 8 ms, a batch's frame 0.03-0.5 ms
_NUMPY_SECONDS_PER_FRAME = 5e-4
_new_tuple = tuple.__new__  # (a named tuple from all its fields, without its Python __new__)
_NO_ERRORS = np.zeros(0)
_NO_ERRORS.flags.writeable = False


class GoalSystem(NamedTuple):
    """The stacked, weighted system a method sees, at some values (see `goal_system`).

    Attributes:
        jacobian: (F, k, n) d(tip, orientation)/d(DOF), weighted: solving ``J dq = error``
            reduces the error; equals ``-d error / d q`` (checked by finite differences).
        error: (F, k) weighted residuals: position rows ``w (target - tip)``, then orientation
            rows ``w * orientation_scale * log(R_goal G^T)``.
        variables: (n,) value indices of the DOFs the columns belong to (the root's are
            left out when it is re-derived for an anchored pose pin).
        values: (F, n_dofs) the values evaluated (with an anchor: the root re-derived).
    """

    jacobian: np.ndarray
    error: np.ndarray
    variables: np.ndarray
    values: np.ndarray


def goal_system(problem: Problem, values: np.ndarray, start: np.ndarray | None = None,
                params: GoalParams | None = None) -> GoalSystem:
    """The goals' stacked residuals and exact Jacobian at `values` (F, n_dofs) or (n_dofs,),
    with pins holding where `start` (default: `values`) puts them."""
    engine = Engine(problem, params if params is not None else GoalParams())
    full = _check_values(values, problem.skeleton.n_dofs)
    origin = full if start is None else _check_values(start, problem.skeleton.n_dofs)
    x_start = engine.model.sub_values(origin)
    targets = _resolve_targets(engine, engine.model.frames(x_start), x_start.shape[0], None,
                               None)
    x_sub = engine.model.sub_values(full)
    ev = engine.evaluate(x_sub, targets.position, targets.rotation, targets.weights,
                         point_target=targets.point)
    live = Live(np.arange(x_sub.shape[0]), ev, targets.position, targets.rotation,
                 targets.weights, np.zeros(0), np.zeros(0), np.zeros(0), 2, targets.point)
    jacobian, error, _ = engine.system(live)
    value_index = engine.model.value_index
    return GoalSystem(jacobian, error, value_index[engine.moving],
                      _full_values(engine, full, ev.x_sub))
