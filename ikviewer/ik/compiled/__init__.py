"""Compiled iterations for the goals solver (numba), used when they are loaded and enabled.

The numpy engine (`ikviewer.ik.engine`) does each iteration as ~200 small array operations,
100-500 µs of fixed cost whatever the problem's size. `kernels.run_frames` does the same
iterations (same formulas, same acceptance, trust, limits, cap and stall rule) as compiled
scalar loops, 30-40x faster, for the problems `supports` accepts: every problem solved with
the dls method (chains, several position/orientation goals, pins, the anchor whose root is
re-derived each iteration, the posture and its settling, the clip editor's batches). The
other methods run on numpy. Results agree with numpy's to rounding (tests compare). The
iterations run in `kernels.run_frame_entry`, which reads its arguments from one packed int64
array: a batch calls `run_frames` through numba's dispatcher, which packs them in compiled
code; a `Stepper`'s one frame packs them once and calls the entry through ctypes
(`CompiledFrame`), a few µs per call.

Loading costs: importing numba and the kernels takes about 0.3-0.5 s from numba's cache; the
first load after an install compiles them (about 34 s on the 2-core machine, in a child
process: see `enable_in_background`) and fills that cache. So nothing
here is imported with ``ikviewer.ik``: `enable()` loads and switches the compiled path on
for the process (the benchmarks do), `enable_in_background()` does it in a thread (the viewer,
after its first frame; until then, and if numba is missing, the numpy engine runs). Set
``IKVIEWER_COMPILED=0`` to keep the numpy engine everywhere.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import subprocess
import sys
import threading
import time
from typing import TYPE_CHECKING

import numpy as np

from ikviewer.ik.evaluation import Eval
from ikviewer.ik.reduced import Frames
from ikviewer.kinematics.fk import FKPlan
from ikviewer.kinematics.rotations import AXIS_INDEX

if TYPE_CHECKING:
    from ikviewer.ik.engine import Engine, Live

_lock = threading.Lock()
_kernels = None  # the loaded kernels module
_entry = None  # kernels.run_frame_entry as a ctypes function of the pack's address
_enabled = False
_failure: str | None = None  # why loading failed
_load_seconds: float | None = None
_KEPT_LOG = 4096  # a CompiledFrame keeps its iterations' log up to this many entries


def load() -> bool:
    """Import numba and the kernels and run them once (compiling them if numba's cache has
    none); True when they are ready. Thread-safe; cheap once loaded."""
    global _kernels, _failure, _load_seconds
    with _lock:
        if _kernels is not None:
            return True
        if _switched_off() or _failure is not None:
            return False
        began = time.perf_counter()
        try:
            from ikviewer.ik.compiled import kernels  # noqa: PLC0415 (numba: slow import)

            global _entry
            _entry = ctypes.CFUNCTYPE(ctypes.c_int64, ctypes.c_void_p)(
                kernels.run_frame_entry.address)
            _kernels = kernels  # (no engine runs compiled before `enable` returns)
            _warm_up()
        except ImportError as exc:
            _kernels, _failure = None, f"numba is not available ({exc})"
            return False
        except Exception as exc:  # noqa: BLE001 (a broken numba/llvmlite install: run numpy)
            _kernels = None
            _failure = f"the compiled kernels failed to load ({type(exc).__name__}: {exc})"
            return False
        _load_seconds = time.perf_counter() - began
        return True


def _switched_off() -> bool:
    return os.environ.get("IKVIEWER_COMPILED", "1").strip().lower() in ("0", "false", "no",
                                                                         "off")


def enable(on: bool = True) -> bool:
    """Switch the compiled path on (loading it first) or off for this process; returns
    whether it is on."""
    global _enabled
    if not on:
        _enabled = False
        return False
    _enabled = load()
    return _enabled


def enable_in_background() -> threading.Thread:
    """`enable()` in a daemon thread (the viewer's first frames run on numpy meanwhile).

    The kernels are first compiled, or found in numba's on-disk cache, by a child process
    (`_fill_cache`): a compile is 25-40 s of work that mostly holds the GIL, and in a thread
    it cut the viewer's frame rate from 55 to 16-33 fps for that long (measured on the
    2-core machine); in a child it runs beside the viewer, and the thread then only loads
    the cached kernels."""
    def work() -> None:
        if _kernels is None and not _switched_off():
            _fill_cache()
        enable()

    thread = threading.Thread(target=work, name="ikviewer-compile", daemon=True)
    thread.start()
    return thread


def _fill_cache() -> None:
    """Load the kernels in a child Python, compiling them into numba's cache if it has none
    (failures are left to the in-process load, which reports them)."""
    code = "from ikviewer.ik import compiled; compiled.load()"
    import ikviewer  # noqa: PLC0415 (where this process found the package: the child too)

    package_parent = os.path.dirname(os.path.dirname(os.path.abspath(ikviewer.__file__)))
    path = os.environ.get("PYTHONPATH")
    env = {**os.environ, "PYTHONPATH": package_parent + (os.pathsep + path if path else "")}
    with contextlib.suppress(OSError, subprocess.SubprocessError):
        subprocess.run([sys.executable, "-c", code], check=False, timeout=600, env=env,
                       stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)


def is_enabled() -> bool:
    """True when engines built or run from now on use the compiled path where supported."""
    return _enabled


def status() -> str:
    """One line for the viewer and logs: which engine runs and why."""
    if _enabled:
        return f"compiled (numba; loaded in {_load_seconds:.2f} s)"
    if _failure is not None:
        return f"numpy ({_failure})"
    if _switched_off():
        return "numpy (switched off by IKVIEWER_COMPILED=0)"
    if _kernels is not None:
        return "numpy (compiled kernels loaded, not enabled)"
    return "numpy"


def supports(engine: Engine) -> str | None:
    """None when `engine`'s problem and params can run compiled, else why not."""
    if engine.params.method.value != "dls":
        return f"method {engine.params.method.value}"
    return None


def fk_tables(plan: FKPlan) -> tuple[np.ndarray, ...]:
    """The tables `kernels._fk` reads for `plan`'s skeleton (nb bones), C-contiguous:

    rot_value (nb, 3) int64: the value index of rotation slot k (the k-th factor of the bone's
        rotation order), -1 when absent; rot_axis (nb, 3) int64: that slot's axis (0, 1, 2);
    axis_frame (nb, 3, 3): C; plain (nb,) int64: 1 where C is exactly the identity;
    offset (nb, 3): in the parent's frame; trans_value (nb, 3) int64: the value index of the
        x, y, z translation DOF, -1 when absent; parents (nb,) int64 (-1: the world);
    tail_axis (nb, 3): C^T tail, the tail in the frame the elementary rotations turn.
    """
    skeleton = plan.skeleton
    nb = skeleton.n_bones
    absent = plan.n_dofs  # (FKPlan's index of "no DOF")
    rot_value = np.where(plan.rot_value_index[:nb] < absent, plan.rot_value_index[:nb], -1)
    trans_value = np.where(plan.trans_value_index[:nb] < absent, plan.trans_value_index[:nb],
                           -1)
    rot_axis = np.array([[AXIS_INDEX[c] for c in b.rotation_order] for b in skeleton.bones],
                        dtype=np.int64).reshape(nb, 3)
    axis_frame = plan.axis.reshape(nb, 3, 3)
    plain = np.array([np.array_equal(c, np.eye(3)) for c in axis_frame], dtype=np.int64)
    tail_axis = np.einsum("bki,bk->bi", axis_frame, plan.tail.reshape(nb, 3))

    def c(array: np.ndarray, dtype: type) -> np.ndarray:
        return np.ascontiguousarray(array, dtype=dtype)

    return (c(rot_value, np.int64), c(rot_axis, np.int64), c(axis_frame, float),
            c(plain, np.int64), c(plan.offset.reshape(nb, 3), float), c(trans_value, np.int64),
            c([b.parent for b in skeleton.bones], np.int64).reshape(nb), c(tail_axis, float))


class CompiledEngine:
    """An engine's tables as the kernel reads them, and the call that runs live frames."""

    def __init__(self, engine: Engine) -> None:
        model, plan = engine.model, engine.model.plan
        nb = model.n_bones
        as_int = np.ascontiguousarray

        def ints(values) -> np.ndarray:
            return as_int(np.asarray(values, dtype=np.int64).reshape(-1))

        self.fk_tables = fk_tables(plan)
        # per moving DOF (with an anchor, all but the root's): its bone, and whether it turns
        self.axis_tables = (ints(engine.dof_bone), as_int(engine.is_rotation, dtype=np.bool_))
        self.anchor_ints, self.anchor_floats = _anchor_tables(engine)
        n = engine.moving.size
        self.moving = ints(engine.moving)

        def part(goals, bones, depends, rows) -> tuple[np.ndarray, ...]:
            """A goal part's tables: its goals, their bones, (m, n) which DOFs move them,
            the goals with rows in the system (all but the anchor's)."""
            return (ints(goals), ints(bones), as_int(depends, dtype=float).reshape(goals.size, n),
                    ints(np.arange(goals.size) if rows is None else rows))

        self.pos_goals, self.pos_bones, self.pos_depends, self.row_p = part(
            engine.position_goals, engine.position_bones, engine.position_depends,
            engine._row_p)
        self.rot_goals, self.rot_bones, self.rot_depends, self.row_o = part(
            engine.rotation_goals, engine.rotation_bones, engine.rotation_depends,
            engine._row_o)
        self.column_scale = np.ones(n) if engine.column_scale is None \
            else as_int(engine.column_scale, dtype=float)
        self.has_posture = engine.posture is not None
        self.posture_gain = as_int(engine.posture_gain, dtype=float) if self.has_posture \
            else np.zeros(n)
        self.posture_full = as_int(engine.posture_full, dtype=float) if self.has_posture \
            else np.zeros(n)
        params, problem = engine.params, engine.problem
        self.scalars = (
            float(problem.orientation_scale), float(params.epsilon),
            math.radians(params.angle_epsilon_deg), float(params.damping * problem.length_scale),
            bool(params.adaptive_damping), float(params.step), float(engine.cap),
            bool(engine.use_limits), float(params.needed_progress),
            (1e-6 * problem.length_scale) ** 2 + 1e-300, bool(params.release_limits))
        self._run_tables = (  # run_frames' arguments fixed for the problem, in its order
            self.fk_tables, self.axis_tables, self.anchor_ints, self.anchor_floats, self.moving,
            self.pos_goals, self.pos_bones, self.pos_depends, self.row_p, self.rot_goals,
            self.rot_bones, self.rot_depends, self.row_o, self.column_scale, self.posture_gain,
            self.posture_full, self.has_posture, *self.scalars)
        self.n_bones = nb
        self.n_values = model.value_index.size
        self.value_index = ints(model.value_index)
        self.n_dofs = engine.problem.skeleton.n_dofs

    def _outputs(self, count: int) -> tuple[np.ndarray, ...]:
        nb = self.n_bones
        return (np.empty((count, nb + 1, 3, 3)), np.empty((count, nb, 3)),
                np.empty((count, nb, 3)))

    def frames(self, x_sub: np.ndarray) -> Frames:
        """`ReducedModel.frames` at (L, n_sub) values."""
        return self.frames_and_axes(x_sub)[0]

    def frames_and_axes(self, x_sub: np.ndarray) -> tuple[Frames, np.ndarray]:
        """`frames` and (L, n_sub, 3) the world axis of every value's DOF (what the kernels'
        Jacobians use; `ReducedModel.axes` gives the moving DOFs' by its own formula)."""
        out = self._outputs(x_sub.shape[0])
        axes = np.empty((*x_sub.shape, 3))
        _kernels.fk_frames(_c(x_sub), self.fk_tables, *out, axes)
        return Frames(*out), axes

    def evaluate(self, x_sub: np.ndarray, position_target: np.ndarray,
                 rotation_target: np.ndarray, weights: np.ndarray, derive: bool = False
                 ) -> Eval:
        """`Engine.evaluate` at (L, n_sub) values (with an anchor and `derive`, the root's
        values re-derived in place)."""
        count = x_sub.shape[0]
        out = self._outputs(count)
        position_error = np.empty((count, self.pos_bones.size, 3))
        rotation_error = np.empty((count, self.rot_bones.size, 3))
        total = np.empty(count)
        reached = np.empty(count, dtype=np.bool_)
        values = _c(x_sub)
        _kernels.evaluate_frames(
            values, _c(position_target), _c(rotation_target), _c(weights), *out,
            position_error, rotation_error, total, reached, self.fk_tables, self.anchor_ints,
            self.anchor_floats, bool(derive), self.pos_goals, self.pos_bones, self.rot_goals,
            self.rot_bones, *self.scalars[:3])
        if derive and values is not x_sub:
            x_sub[...] = values
        return Eval(x_sub, Frames(*out), position_error, rotation_error, total, reached)

    def run(self, live: Live, n_iterations: int, fresh: bool = False
            ) -> tuple[Eval, np.ndarray, np.ndarray]:
        """Up to `n_iterations` iterations of every live frame; updates `live`'s progress
        history in place and returns (the new Eval, (L,) status 0 live / 1 reached / 2
        stalled, (L, n_iterations) totals after each iteration, nan once stopped). `fresh`:
        the run's first call; the kernel scores the start (live.ev's total and reached are
        placeholders then) and a frame reached there stops with status 1."""
        ev = live.ev
        count = ev.x_sub.shape[0]
        x_sub = np.array(ev.x_sub, dtype=float)  # (a copy: the old Eval stays as it was)
        # the live state's own arrays, updated in place (the old Eval's total and reached
        # too: it is replaced by the new one)
        trust, total, reached = _own(live.trust, float), _own(ev.total, float), \
            _own(ev.reached, np.bool_)
        recent, best_before = _own(live.recent, float), _own(live.best_before, float)
        iterations = _own(live.iterations, np.int64)
        settled, approach_pull = _own(live.settled, np.bool_), _own(live.approach_pull, np.bool_)
        release = _own(live.release, np.bool_)
        out = self._outputs(count)
        position_error = np.empty((count, self.pos_bones.size, 3))
        rotation_error = np.empty((count, self.rot_bones.size, 3))
        status = np.zeros(count, dtype=np.int8)
        log = np.full((count, n_iterations), np.nan)
        _kernels.run_frames(
            x_sub, _c(live.position_target), _c(live.rotation_target), _c(live.weights),
            _c(live.lower), _c(live.upper), _c(live.reference), trust, recent, best_before,
            int(live.count), iterations, total, reached, settled, approach_pull, release, *out,
            position_error, rotation_error, status, log, *self._run_tables, int(n_iterations),
            bool(fresh), _kernels.run_frame_entry.address)
        live.settled, live.approach_pull, live.release = settled, approach_pull, release
        live.recent, live.best_before, live.iterations = recent, best_before, iterations
        live.set_trust_unchecked(trust)
        live.count += n_iterations + (1 if fresh else 0)  # (what every live frame has done)
        return Eval(x_sub, Frames(*out), position_error, rotation_error, total, reached), \
            status, log

    def frame(self, position_target: np.ndarray, rotation_target: np.ndarray,
              weights: np.ndarray, window: int) -> CompiledFrame:
        """A one-frame live state for these targets and (1, m) weights (read in place, so a
        retarget that writes into them is seen by the next call)."""
        return CompiledFrame(self, position_target, rotation_target, weights, window)


class CompiledFrame:
    """One frame's live state, kept in the kernel's own arrays between calls (the viewer's
    per-frame IK and the chain API). Its arguments are packed once (`pack`: addresses and
    shapes in one int64 array) and a call hands `kernels.run_frame_entry` the pack's address
    through ctypes: no type checks of 54 arguments by numba's dispatcher (4 µs), no
    allocation (the kernel's work arrays are carved from memory the frame keeps), and a warm
    call goes on from the evaluation the last one left there instead of evaluating its start
    again. The kernel keeps the frame's bookkeeping in the pack (the stall history's count,
    fresh, kept), and writes the goals' distances, angles, tips and the whole pose, so the
    Python around a call reads plain results. Measured on the thorax chain: about 1.2 µs
    for a call with no iteration, 1.4 µs per iteration (`benchmarks/bench_call.py`).

    The arrays a caller reads: `x_sub` (1, n_sub) the current values, `full` (n_dofs,) the
    whole pose (its caller sets it when it starts the frame), `total` and `reached` (1,),
    `iterations` (1,) done since `start`, `tip` (1, nb, 3) and `goal_tips` (mp, 3),
    `position_error` (1, mp, 3) and `rotation_error` (1, mo, 3), `distance` (mp,) and `angle`
    (mo,) their norms."""

    def __init__(self, compiled: CompiledEngine, position_target: np.ndarray,
                 rotation_target: np.ndarray, weights: np.ndarray, window: int) -> None:
        n = compiled.moving.size
        n_sub = compiled.n_values
        self.compiled = compiled
        self.x_sub = np.zeros((1, n_sub))
        self.lower, self.upper = np.empty((1, n)), np.empty((1, n))
        self.reference = np.zeros((1, n))
        self.trust, self.recent = np.ones(1), np.full((1, window), np.inf)
        self.best_before = np.full(1, np.inf)
        self.iterations = np.zeros(1, dtype=np.int64)
        self.total, self.reached = np.full(1, np.nan), np.zeros(1, dtype=np.bool_)
        self.settled, self.approach_pull = np.zeros(1, dtype=np.bool_), np.ones(1, np.bool_)
        self.release = np.zeros(1, dtype=np.bool_)
        self.rotation, self.start_world, self.tip = compiled._outputs(1)
        self.position_error = np.zeros((1, compiled.pos_bones.size, 3))
        self.rotation_error = np.zeros((1, compiled.rot_bones.size, 3))
        self.status = np.zeros(1, dtype=np.int8)
        self._log = np.full((1, 1), np.nan)
        self._args = [
            self.x_sub, _c(position_target), _c(rotation_target), _c(weights), self.lower,
            self.upper, self.reference, self.trust, self.recent, self.best_before, 0,
            self.iterations, self.total, self.reached, self.settled, self.approach_pull,
            self.release, self.rotation, self.start_world, self.tip, self.position_error,
            self.rotation_error, self.status, self._log, *compiled._run_tables, 0, True]
        if self._args[1] is not position_target or self._args[2] is not rotation_target or \
                self._args[3] is not weights:
            raise ValueError("CompiledFrame reads its targets in place: pass C-contiguous "
                             "float64 arrays")
        # the kernel's work arrays, carved from this memory (no allocation in a call)
        self._work = np.zeros(_kernels.work_size(*_kernels._work_dims(
            self.x_sub, self.tip, compiled.moving, compiled.pos_bones, compiled.rot_bones,
            compiled.row_p, compiled.row_o)))
        # the goals' distances and angles (radians) after a call, as the kernel computes them
        self.distance = np.zeros(compiled.pos_bones.size)
        self.angle = np.zeros(compiled.rot_bones.size)
        # the position goals' tips, and the whole pose: the caller sets it (`full[...] =`)
        # when it starts the frame, a call writes the values into it
        self.goal_tips = np.zeros((compiled.pos_bones.size, 3))
        self.full = np.zeros(compiled.n_dofs)
        # kept: the work memory's first state is the evaluation at x_sub (the pack holds the
        # frame's count of stall-history entries, fresh and kept: the kernel updates them)
        self._pack, self._floats, self._at = pack(
            [*self._args, self._work, False, self.distance, self.angle, 0, self.full,
             compiled.value_index, self.goal_tips], _kernels.ENTRY_KINDS)
        self._pack_address = self._pack.ctypes.data
        self._count_at, self._n_at, self._fresh_at, self._kept_at = (
            self._at[k] for k in (_COUNT, _N_ITERATIONS, _FRESH, _KEPT))
        self._pack[self._fresh_at] = 1
        self._log_row, self._log_size = self._log[0], 1

    def start(self, x_sub: np.ndarray, lower: np.ndarray, upper: np.ndarray,
              reference: np.ndarray | None) -> None:
        """Start afresh at (n_sub,) values with (n,) bounds and posture reference (None:
        zeros): the next `run` scores the start first."""
        self.x_sub[0] = x_sub
        self.lower[0], self.upper[0] = lower, upper
        if reference is None:
            self.reference.fill(0.0)
        else:
            self.reference[0] = reference
        self.iterations[0] = 0
        self.restart_history()

    def restart_history(self) -> None:
        """Forget the progress history (trust, stall ring, settling, the posture's pull on
        the way): the next `run` scores the current values afresh (`Live.restart_history`
        followed by the start's `Engine.stalled`)."""
        self.trust[0] = 1.0
        self.recent.fill(np.inf)
        self.best_before[0] = np.inf
        self.settled[0], self.approach_pull[0], self.release[0] = False, True, False
        pack = self._pack
        pack[self._count_at], pack[self._fresh_at], pack[self._kept_at] = 0, 1, 0

    @property
    def fresh(self) -> bool:
        """The next `run` scores the current values first (after `start` or
        `restart_history`, until a run)."""
        return bool(self._pack[self._fresh_at])

    @property
    def count(self) -> int:
        """Entries of the stall history since it restarted (the start's included)."""
        return int(self._pack[self._count_at])

    def touched(self) -> None:
        """The values or the targets were written to from outside (a retarget's re-score):
        the next `run` evaluates the current values again before it iterates."""
        self._pack[self._kept_at] = 0

    def run(self, n_iterations: int) -> tuple[int, np.ndarray]:
        """Up to `n_iterations` iterations (a fresh state scores its start first); returns
        (status: 0 live, 1 reached, 2 stalled; the weighted total after each iteration)."""
        log = self._log_row
        if n_iterations > self._log_size:  # (a long solve's log is not kept: 8 bytes each)
            log = self._set_log(np.empty((1, n_iterations)), n_iterations <= _KEPT_LOG)
        self._pack[self._n_at] = n_iterations
        code = _entry(self._pack_address) - 1  # (status + 4 * iterations done)
        if code < 0:
            raise RuntimeError("the compiled IK kernel failed (its error is printed above)")
        if log is not self._log_row:
            self._set_log(self._log, True)  # (back to the kept one)
        return code & 3, log[:code >> 2].copy()

    def _set_log(self, log: np.ndarray, keep: bool) -> np.ndarray:
        """Make (1, L) `log` the one the kernel writes (kept for later calls or not);
        returns its row."""
        self._args[_LOG] = log
        at = self._at[_LOG]
        self._pack[at:at + 3] = (log.ctypes.data, 1, log.shape[1])
        if keep:
            self._log, self._log_row, self._log_size = log, log[0], log.shape[1]
        return log[0]


# run_frames' arguments a kept frame changes between calls (their positions)
_COUNT, _LOG, _N_ITERATIONS, _FRESH = 10, 23, 52, 53
_KEPT = 55  # (after the work memory: see kernels.ENTRY_KINDS)


def pack(args: list, kinds: tuple) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """run_frames' arguments and the entry's own as `kernels.run_frame_entry` reads them:
    (the int64 pack, the float64 array of its floats, where each argument starts in the
    pack). Each argument's type is checked against `kinds` (`kernels.ENTRY_KINDS`) first,
    then `kernels.pack_frames` (the one packer, which the batch's `run_frames` uses too)
    writes the pack. The pack holds addresses: the caller keeps the arrays alive."""
    dtypes = {"f": np.float64, "i": np.int64, "b": np.bool_, "s": np.int8}
    starts: list[int] = []
    slot = 2  # (the floats' address and count come first)

    def check(value: object, kind: str | tuple, where: str) -> int:
        """Slots taken by `value` (raising when it is not of `kind`)."""
        if isinstance(kind, tuple):
            return sum(check(item, item_kind, f"{where}[{k}]")
                       for k, (item, item_kind) in enumerate(zip(value, kind, strict=True)))
        if kind == "f":
            return 0  # (into the floats)
        if kind in ("i", "b"):
            return 1
        dtype, ndim = dtypes[kind[0]], int(kind[1:])
        if not isinstance(value, np.ndarray) or value.dtype != dtype or \
                value.ndim != ndim or not value.flags.c_contiguous:
            raise TypeError(f"run_frames argument {where}: expected a C-contiguous "
                            f"{np.dtype(dtype).name} array of {ndim} dimensions")
        return 1 + ndim

    for k, (value, kind) in enumerate(zip(args, kinds, strict=True)):
        starts.append(slot)
        slot += check(value, kind, str(k))
    packed = np.zeros(_kernels._PACK_SLOTS, dtype=np.int64)
    floats = np.empty(8)
    used = _kernels.pack_frames(packed, floats, *args)
    if used != slot:  # (the kinds and the packer disagree: never hand the kernel that)
        raise AssertionError(f"pack_frames wrote {used} slots, the kinds say {slot}")
    return packed, floats, starts


def _anchor_tables(engine: Engine) -> tuple[np.ndarray, np.ndarray]:
    """The anchor as the kernels read it: ints (anchor bone, its position and rotation slots,
    the root's three rotation and three translation values, its rotation order's axes) and
    floats (5, 3): the root's axis frame C (rows 0-2), offset, the anchor's tail. Without an
    anchor the bone is -1 (nothing is re-derived)."""
    ints = np.full(12, -1, dtype=np.int64)
    floats = np.zeros((5, 3))
    if engine.anchor is not None:
        order = engine.model.sub.bones[0].rotation_order.lower()
        ints[:] = (engine._anchor_bone, engine._anchor_position_slot,
                   engine._anchor_rotation_slot, *engine._root_rotation,
                   *engine._root_translation, *("xyz".index(axis) for axis in order))
        floats[:3] = engine._root_axis
        floats[3] = engine._root_offset
        floats[4] = engine._anchor_tail
    return ints, floats


def _own(array: np.ndarray, dtype) -> np.ndarray:
    """`array` itself when the kernels can update it in place, else a copy they can."""
    if array.dtype == dtype and array.flags.c_contiguous and array.flags.writeable:
        return array
    return np.array(array, dtype=dtype, order="C")


def _c(array: np.ndarray) -> np.ndarray:
    """`array` as the kernels take it: C-contiguous float64 (no copy when it already is)."""
    if array.dtype == np.float64 and array.flags.c_contiguous:
        return array
    return np.ascontiguousarray(array, dtype=np.float64)


def bind(engine: Engine) -> CompiledEngine | None:
    """The compiled form of `engine` when the compiled path is on and supports it."""
    if not _enabled or supports(engine) is not None:
        return None
    return CompiledEngine(engine)


def _warm_up() -> None:
    """One call on a two-bone chain, so the kernels are compiled (or loaded) before use."""
    from ikviewer.formats.asf import read_asf  # noqa: PLC0415
    from ikviewer.ik.engine import Engine, Live  # noqa: PLC0415
    from ikviewer.ik.goals import OrientationGoal, PositionGoal  # noqa: PLC0415
    from ikviewer.ik.params import GoalParams  # noqa: PLC0415
    from ikviewer.ik.problem import build_problem  # noqa: PLC0415
    from ikviewer.resources import default_skeleton_path  # noqa: PLC0415

    skeleton = read_asf(default_skeleton_path())
    problem = build_problem(skeleton, [PositionGoal("rhand", np.array([-5.0, 15.0, 5.0])),
                                       OrientationGoal("lhand", np.eye(3))])
    engine = Engine(problem, GoalParams())
    compiled = CompiledEngine(engine)
    x_sub = np.zeros((1, engine.model.value_index.size))
    frames = engine.model.frames(x_sub)
    targets = (np.array([[[-5.0, 15.0, 5.0]]]), np.eye(3)[None, None])
    ev = engine.evaluate(x_sub, targets[0], targets[1], np.ones((1, 2)), frames=frames)
    lower, upper = engine.bounds(x_sub[:, engine.moving])
    live = Live(np.arange(1), ev, targets[0], targets[1], np.ones((1, 2)), lower, upper,
                np.zeros((1, engine.moving.size)), 5)
    compiled.run(live, 3)
    compiled.frames(x_sub)  # (every kernel, so none compiles later, in the middle of a frame)
    compiled.evaluate(x_sub.copy(), targets[0], targets[1], np.ones((1, 2)), derive=True)
