"""Compiled iterations for the goals solver (numba), used when they are loaded and enabled.

The numpy engine (`ikviewer.ik.engine`) does each iteration as ~200 small array operations,
100-500 µs of fixed cost whatever the problem's size. `kernels.run_packed` does the same
iterations (same formulas, same acceptance, trust, limits, cap and stall rule, the same
constants from `ikviewer.ik.rules`) as compiled scalar loops, 30-40x faster, for the
problems `supports` accepts: every problem solved with the dls method (chains, several
position/orientation goals, pins, the anchor whose root is re-derived each iteration, the
posture and its settling, the clip editor's batches, the pole, aim and centre-of-mass goals:
`goal_rows`). The other methods run on numpy.
Results agree with numpy's to rounding (tests compare). Every call goes through one entry,
`entry.run_frame_entry`, which reads its arguments from one packed int64 array (`abi.Pack`;
the arguments are declared once in `abi.ARGS`, which also says how to add a goal kind): a
batch packs them per call, a `Stepper`'s one frame packs them once and calls the entry
through ctypes (`CompiledFrame`), a few µs per call. The kernels read the engine's tables
through `Engine.tables()`, never its private fields. The big kernels are compiled one by one
and call each other through their addresses (`units`; `load` compiles or loads them and
puts their addresses in every pack), so each is compiled once.

Loading costs: importing numba and the kernels takes about 0.3-0.5 s from numba's cache; the
first load after an install compiles them (about 20-23 s of CPU, on both cores of the 2-core
machine: this process and a worker process share the compile jobs, `parallel`) and fills
that cache (the viewer has a child process do it: see `enable_in_background`). So nothing
here is imported with ``ikviewer.ik``: `enable()` loads and switches the compiled path on
for the process (the benchmarks do), `enable_in_background()` does it in a thread (the viewer,
after its first frame; until then, and if numba is missing, the numpy engine runs). Set
``IKVIEWER_COMPILED=0`` to keep the numpy engine everywhere.
"""

from __future__ import annotations

import contextlib
import ctypes
import importlib.util
import math
import os
import subprocess
import sys
import threading
import time
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ikviewer.ik import rules
from ikviewer.ik.compiled import abi, choice, parallel, rings
from ikviewer.ik.evaluation import Eval, RowParts
from ikviewer.ik.reduced import Frames
from ikviewer.kinematics.fk import FKPlan
from ikviewer.kinematics.rotations import AXIS_INDEX

if TYPE_CHECKING:
    from ikviewer.ik.engine import AnchorTables, Engine, Live

_lock = threading.Lock()
_kernels = None  # the loaded kernels module
_entry = None  # kernels.run_frame_entry as a ctypes function of the pack's address
_units: abi.Units | None = None  # the addresses of the kernels' units (`units.addresses`)
_enabled = False
_failure: str | None = None  # why loading failed
_load_seconds: float | None = None
_compile_report: parallel.Report | None = None  # how the last cold load shared its jobs
_KEPT_LOG = 4096  # a CompiledFrame keeps its iterations' log up to this many entries
_KEPT_WINDOWS = 4  # a CompiledEngine keeps the window calls of this many window sizes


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
        _numba_without_scipy()
        cold = not choice.cache_is_warm()
        if cold:  # (numba's entries of other sources: see there)
            choice.forget_cached_kernels()
        try:
            if cold:  # (on both cores: a worker process compiles about half the jobs)
                global _compile_report
                _compile_report = parallel.compile_all()
            from ikviewer.ik.compiled import entry, kernels, units  # noqa: PLC0415 (numba)

            global _entry, _units
            _units = units.addresses()
            _entry = ctypes.CFUNCTYPE(ctypes.c_int64, ctypes.c_void_p)(
                entry.run_frame_entry.address)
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
        choice.mark_cache_warm()
        return True


def _numba_without_scipy() -> None:
    """numba checks once per process whether a BLAS is there by importing scipy.linalg, when
    it first compiles or loads a function (in `numba.np.arraymath`): 0.25-0.45 s of a warm
    load, for kernels that call no BLAS. So that module is imported here with the import
    refused, and its verdict then set to what the check finds where scipy is installed:
    numba still imports scipy.linalg itself when a function that needs BLAS compiles
    (`numba.np.linalg.ensure_blas`)."""
    if "numba.np.arraymath" in sys.modules or "scipy.linalg" in sys.modules:
        return
    refused = "scipy.linalg.cython_blas"
    sys.modules[refused] = None  # (an import of it raises ImportError: numba's check fails)
    try:
        from numba.np import arraymath  # noqa: PLC0415 (numba is optional)
    except ImportError:
        return  # (no numba: `load` says so)
    finally:
        if refused in sys.modules and sys.modules[refused] is None:
            del sys.modules[refused]
    arraymath._HAVE_BLAS = importlib.util.find_spec("scipy") is not None


def compile_report() -> parallel.Report | None:
    """Which jobs this process and its worker compiled in this process's cold load (None:
    the kernels were loaded from the cache, or are not loaded)."""
    return _compile_report


def loaded() -> bool:
    """The kernels are loaded in this process."""
    return _kernels is not None


def switched_off() -> bool:
    """``IKVIEWER_COMPILED=0`` (or false, no, off) keeps the numpy engine everywhere."""
    return _switched_off()


def _switched_off() -> bool:
    return os.environ.get("IKVIEWER_COMPILED", "1").strip().lower() in ("0", "false", "no",
                                                                         "off")


def enable(on: bool = True) -> bool:
    """Switch the compiled path on (loading it first) or off for this process; returns
    whether it is on. An explicit choice: `choice.prepare` (auto) leaves it as it is."""
    global _enabled
    choice.mark_decided()
    if not on:
        _enabled = False
        return False
    _enabled = load()
    return _enabled


def enable_in_background() -> threading.Thread:
    """`enable()` in a daemon thread (the viewer's first frames run on numpy meanwhile).

    The kernels are first compiled, or found in numba's on-disk cache, by a child process
    (`_fill_cache`): a compile is 25-30 s of CPU that mostly holds the GIL, and in a thread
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
    with contextlib.suppress(OSError, subprocess.SubprocessError):
        subprocess.run([sys.executable, "-c", code], check=False, timeout=600,
                       env=choice.child_env(),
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


def fk_tables(plan: FKPlan) -> abi.FK:
    """The tables `kernels._fk` reads for `plan`'s skeleton (nb bones), C-contiguous:

    rot_value (nb, 3) int64: the value index of rotation slot k (the k-th factor of the bone's
        rotation order), -1 when absent; rot_axis (nb, 3) int64: that slot's axis (0, 1, 2);
    axis_frame (nb, 3, 3): C; plain (nb,) int64: 1 where C is exactly the identity;
    offset (nb, 3): in the parent's frame; trans_value (nb, 3) int64: the value index of
        the x, y, z translation DOF, -1 when absent; parents (nb,) int64 (-1: the world);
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
    return abi.FK(
        rot_value=_ints(rot_value), rot_axis=_ints(rot_axis), axis_frame=_floats(axis_frame),
        plain=_ints(plain), offset=_floats(plan.offset.reshape(nb, 3)),
        trans_value=_ints(trans_value),
        parents=_ints([b.parent for b in skeleton.bones]).reshape(nb),
        tail_axis=_floats(tail_axis))


def _ints(values) -> np.ndarray:
    """A fresh C-contiguous int64 copy (writeable: one numba type for every table)."""
    return np.array(values, dtype=np.int64, order="C")


def _floats(values) -> np.ndarray:
    """A fresh C-contiguous float64 copy."""
    return np.array(values, dtype=np.float64, order="C")


def _batch_entry(work: np.ndarray) -> abi.Entry:
    """A batch's `abi.Entry`: its work memory, and empty arrays for the rest (a batch keeps
    no frame: no whole pose to write, which is how the kernel tells)."""
    return abi.Entry(work=work, kept=False, distance=np.empty(0), angle=np.empty(0), first=0,
                     full=np.empty(0), value_index=np.empty(0, dtype=np.int64),
                     goal_tips=np.empty((0, 3)))


class BatchOutcome(NamedTuple):
    """What `CompiledEngine.run` leaves: the live frames' new evaluation and progress.

    Attributes:
        ev: the new `Eval` of the live frames.
        status: (L,) int8, 0 still live, 1 reached, 2 stalled.
        totals: (steps, L) the weighted total after each iteration of this call (steps: the
            most any frame did), nan after a frame stopped.
        done: (L,) int64, the iterations each frame did in this call.
    """

    ev: Eval
    status: np.ndarray
    totals: np.ndarray
    done: np.ndarray


class CompiledEngine:
    """An engine's tables as the kernel reads them (`abi.FK`, `abi.Goals`, `abi.Options`,
    from `Engine.tables()` and its params), and the calls that run live frames."""

    def __init__(self, engine: Engine) -> None:
        model, plan = engine.model, engine.model.plan
        tables = engine.tables()
        n = tables.moving.size
        self.fk = fk_tables(plan)
        anchor_ints, anchor_floats = _anchor_tables(tables.anchor)
        has_posture = tables.posture_gain is not None
        self.goals = abi.Goals(
            dof_bone=_ints(tables.dof_bone), is_rotation=np.array(tables.is_rotation,
                                                                  dtype=np.bool_),
            anchor_ints=anchor_ints, anchor_floats=anchor_floats, moving=_ints(tables.moving),
            pos_goals=_ints(tables.position_goals), pos_bones=_ints(tables.position_bones),
            pos_depends=_floats(tables.position_depends).reshape(-1, n),
            row_p=_ints(tables.position_rows), rot_goals=_ints(tables.rotation_goals),
            rot_bones=_ints(tables.rotation_bones),
            rot_depends=_floats(tables.rotation_depends).reshape(-1, n),
            row_o=_ints(tables.rotation_rows), column_scale=_floats(tables.column_scale),
            posture_gain=_floats(tables.posture_gain) if has_posture else np.zeros(n),
            posture_full=_floats(tables.posture_full) if has_posture else np.zeros(n),
            **_row_tables(engine, n))
        params, problem = engine.params, engine.problem
        self.options = abi.Options(
            has_posture=has_posture, orientation_scale=float(problem.orientation_scale),
            epsilon=float(params.epsilon),
            angle_epsilon=math.radians(params.angle_epsilon_deg),
            damping=float(params.damping * problem.length_scale),
            adaptive=bool(params.adaptive_damping), step=float(params.step),
            cap=math.radians(params.max_angle_step_deg), use_limits=bool(engine.use_limits),
            needed_progress=float(params.needed_progress),
            null_damping_sq=rules.null_damping_sq(problem.length_scale),
            release_limits=bool(params.release_limits), accept_slack=rules.ACCEPT_SLACK,
            trust_grow=rules.TRUST_GROW, trust_shrink=rules.TRUST_SHRINK,
            pull_far=rules.PULL_FAR, settled_rad=rules.SETTLED_RAD,
            settled_gain=rules.SETTLED_GAIN, settled_trust=rules.SETTLED_TRUST,
            spoiled_trust=rules.SPOILED_TRUST,
            spoiled_restart_trust=rules.SPOILED_RESTART_TRUST)
        self.n_bones = model.n_bones
        self.n_values = model.value_index.size
        self.value_index = _ints(model.value_index)
        self.n_dofs = engine.problem.skeleton.n_dofs
        self.n_row_terms = int(self.goals.row_kind.size)
        self.n_rows = int(self.goals.row_count.sum())
        self._no_points = np.zeros((1, 0, 3))
        self._work_size: int | None = None
        self._batch_calls = 0  # batch calls packed so far (a template from the second on)
        self._batch_template: abi.Pack | None = None
        self._evaluate_template: abi.Pack | None = None  # (`evaluate`'s, of blank frames)
        self._window_calls: dict[tuple, rings.WindowCall] = {}

    def pack(self, frame: abi.Frame, out: abi.Outputs, n_iterations: int, fresh: bool,
             entry: abi.Entry | None = None) -> abi.Pack:
        """The kernel's whole argument pack: these frames and outputs, this engine's tables
        and options, the call's and the kept frame's (None: a batch's, with fresh work
        memory). From a batch's second call on, made from a template of this engine's tables
        (`abi.Pack.replaced`: the 38 arguments of the call instead of all 106; a clip
        editor's key window makes dozens of calls of one structure)."""
        call = {"frame": frame, "outputs": out, "n_iterations": int(n_iterations),
                "fresh": bool(fresh)}
        if entry is None:
            if self._batch_template is not None:
                return self._batch_template.replaced(call)
            if self._batch_calls:  # (the second batch call: worth a template, which keeps
                # its batch entry and work memory: an engine runs one call at a time, taken
                # out of `ik.driver`'s cache while it solves)
                self._batch_template = abi.Pack(self._tables_for_pack(
                    {name: abi.blank(name) for name in ("frame", "outputs")}
                    | {"entry": _batch_entry(np.empty(self.work_size())),
                       "n_iterations": 0, "fresh": False}))
                return self._batch_template.replaced(call)
            call["entry"] = _batch_entry(np.empty(self.work_size()))
            self._batch_calls += 1
        else:
            call["entry"] = entry
        return abi.Pack(self._tables_for_pack(call))

    def window_call(self, shapes, n_iterations: int, window: int) -> rings.WindowCall:
        """The kept `rings.WindowCall` of a window shaped as `shapes` (its targets,
        `ik.driver._Targets`: its rows and goals), each ring running `n_iterations` with a
        stall `window`; made, with its own pack and work memory, at the first ask (the last
        few sizes kept: a drag solves one window again and again)."""
        count = shapes.weights.shape[0]
        key = (count, shapes.weights.shape[1], n_iterations, window)
        call = self._window_calls.pop(key, None)
        if call is None:
            frame = rings.window_frame(count, self.n_values, self.goals.moving.size, shapes,
                                       window)
            out = self._out(count, np.empty((n_iterations, count)))
            pack = abi.Pack(self._tables_for_pack(
                {"frame": frame, "outputs": out, "n_iterations": int(n_iterations),
                 "fresh": True, "entry": _batch_entry(np.empty(self.work_size()))}))
            call = rings.WindowCall(frame, out, pack, _call)
        self._window_calls[key] = call  # (the newest last)
        while len(self._window_calls) > _KEPT_WINDOWS:
            del self._window_calls[next(iter(self._window_calls))]
        return call

    def _tables_for_pack(self, call: dict) -> dict:
        """`call`'s arguments with this engine's tables and options and the units."""
        return {**call, "fk": self.fk, "goals": self.goals, "options": self.options,
                "units": _units}

    def work_size(self) -> int:
        """The float64 work memory a call carves its arrays from (a batch's frames take turns
        in it)."""
        if self._work_size is None:
            goals = self.goals
            self._work_size = int(_kernels.work_memory(
                self.n_values, self.n_bones, goals.moving, goals.pos_bones, goals.rot_bones,
                goals.row_p, goals.row_o, goals.row_count, _units))
        return self._work_size

    def _out(self, count: int, log: np.ndarray | None = None) -> abi.Outputs:
        nb, goals = self.n_bones, self.goals
        return abi.Outputs(
            rotation=np.empty((count, nb + 1, 3, 3)), start=np.empty((count, nb, 3)),
            tip=np.empty((count, nb, 3)),
            position_error=np.zeros((count, goals.pos_bones.size, 3)),
            rotation_error=np.zeros((count, goals.rot_bones.size, 3)),
            status=np.zeros(count, dtype=np.int8),
            log=np.empty((count, 0)) if log is None else log,
            row_error=np.zeros((count, self.n_rows)),
            row_measure=np.zeros((count, self.n_row_terms)),
            row_reached=np.zeros((count, self.n_row_terms), dtype=np.bool_))

    def _points(self, point_target: np.ndarray | None, count: int) -> np.ndarray:
        """(L, R, 3) the row goals' points as the kernel reads them."""
        if point_target is None:
            if self.n_row_terms:
                raise ValueError("the row goals' (pole, aim, com) targets are missing")
            return self._no_points if count == 1 else np.zeros((count, 0, 3))
        return _c(point_target)

    def _rows(self, out: abi.Outputs) -> RowParts | None:
        """The row goals' parts of a call's outputs (None without row goals, as numpy's)."""
        if not self.n_row_terms:
            return None
        return RowParts(out.row_error, out.row_measure, out.row_reached)

    def frames(self, x_sub: np.ndarray) -> Frames:
        """`ReducedModel.frames` at (L, n_sub) values."""
        return self.frames_and_axes(x_sub)[0]

    def frames_and_axes(self, x_sub: np.ndarray) -> tuple[Frames, np.ndarray]:
        """`frames` and (L, n_sub, 3) the world axis of every value's DOF (what the kernels'
        Jacobians use; `ReducedModel.axes` gives the moving DOFs' by its own formula)."""
        out = self._out(x_sub.shape[0])
        axes = np.empty((*x_sub.shape, 3))
        nb = self.n_bones
        _kernels.fk_frames(_own(x_sub, float), self.fk, out.rotation, out.start, out.tip, axes,
                           np.empty((nb + 1, 4, 4)), np.empty((nb, 3)), _units)
        return Frames(out.rotation, out.start, out.tip), axes

    def evaluate(self, x_sub: np.ndarray, position_target: np.ndarray,
                 rotation_target: np.ndarray, weights: np.ndarray, derive: bool = False,
                 point_target: np.ndarray | None = None) -> Eval:
        """`Engine.evaluate` at (L, n_sub) values (with an anchor and `derive`, the root's
        values re-derived in place); `point_target` (L, R, 3): the row goals' points."""
        count = x_sub.shape[0]
        out = self._out(count)
        total = np.empty(count)
        reached = np.empty(count, dtype=np.bool_)
        # (writeable C float64 arrays: the one type the kernels are compiled for)
        values = _own(x_sub, float)
        if self._evaluate_template is None:  # (its work memory: one call at a time)
            self._evaluate_template = abi.Pack(self._tables_for_pack(
                {name: abi.blank(name) for name in ("frame", "outputs")}
                | {"entry": _batch_entry(np.empty(self.work_size())), "n_iterations": 0,
                   "fresh": False}))
        pack = self._evaluate_template.replaced({
            "x_sub": values, "position_target": _own(position_target, float),
            "rotation_target": _own(rotation_target, float), "weights": _own(weights, float),
            "point_target": _own(self._points(point_target, count), float), "total": total,
            "reached": reached, "outputs": out})
        _kernels.evaluate_frames(pack.address, bool(derive))
        if derive and values is not x_sub:
            x_sub[...] = values
        return Eval(x_sub, Frames(out.rotation, out.start, out.tip), out.position_error,
                    out.rotation_error, total, reached, self._rows(out))

    def run(self, live: Live, n_iterations: int, fresh: bool = False) -> BatchOutcome:
        """Up to `n_iterations` iterations of every live frame; updates `live`'s progress
        history in place and returns the `BatchOutcome`. `fresh`: the run's first call; the
        kernel scores the start (live.ev's total and reached are placeholders then) and a
        frame reached there stops with status 1."""
        ev = live.ev
        count = ev.x_sub.shape[0]
        iterations_before = np.array(live.iterations, dtype=np.int64)
        # the live state's own arrays, updated in place (the old Eval's total and reached
        # too: it is replaced by the new one); x_sub a copy: the old Eval stays as it was
        frame = abi.Frame(
            x_sub=np.array(ev.x_sub, dtype=float), position_target=_c(live.position_target),
            rotation_target=_c(live.rotation_target), weights=_c(live.weights),
            lower=_c(live.lower), upper=_c(live.upper), reference=_c(live.reference),
            trust=_own(live.trust, float), recent=_own(live.recent, float),
            best_before=_own(live.best_before, float), count=int(live.count),
            iterations=_own(live.iterations, np.int64), total=_own(ev.total, float),
            reached=_own(ev.reached, np.bool_), settled=_own(live.settled, np.bool_),
            approach_pull=_own(live.approach_pull, np.bool_),
            release=_own(live.release, np.bool_),
            point_target=self._points(live.point_target, count))
        # (iteration-major and not prefilled: the kernel writes each frame's iterations, so
        # only the rows of the iterations done are touched, not L x n_iterations of memory)
        out = self._out(count, np.empty((n_iterations, count)))
        pack = self.pack(frame, out, n_iterations, fresh)
        if _entry(pack.address) == 0:
            raise RuntimeError("the compiled IK kernel failed (its error is printed above)")
        live.settled, live.approach_pull, live.release = frame.settled, frame.approach_pull, \
            frame.release
        live.recent, live.best_before = frame.recent, frame.best_before
        live.iterations = frame.iterations
        live.set_trust_unchecked(frame.trust)
        live.count += n_iterations + (1 if fresh else 0)  # (what every live frame has done)
        done = frame.iterations - iterations_before
        steps = int(done.max(initial=0))
        totals = out.log[:steps]
        totals[np.arange(steps)[:, None] >= done] = np.nan  # (after a frame stopped)
        return BatchOutcome(
            Eval(frame.x_sub, Frames(out.rotation, out.start, out.tip), out.position_error,
                 out.rotation_error, frame.total, frame.reached, self._rows(out)),
            out.status, totals, done)

    def frame(self, position_target: np.ndarray, rotation_target: np.ndarray,
              weights: np.ndarray, window: int, point_target: np.ndarray | None = None
              ) -> CompiledFrame:
        """A one-frame live state for these targets, (1, m) weights and (1, R, 3) row goals'
        points (read in place, so a retarget that writes into them is seen by the next
        call)."""
        return CompiledFrame(self, position_target, rotation_target, weights, window,
                             point_target)


class CompiledFrame:
    """One frame's live state, kept in the kernel's own arrays between calls (the viewer's
    per-frame IK and the chain API). Its arguments are packed once (`CompiledEngine.pack`)
    and a call hands `entry.run_frame_entry` the pack's address through ctypes: no type
    checks of 70-odd arguments by numba's dispatcher (4 µs), no allocation (the kernel's work
    arrays are carved from memory the frame keeps), and a warm call goes on from the
    evaluation the last one left there instead of evaluating its start again. The kernel
    keeps the frame's bookkeeping in the pack (the stall history's count, fresh, kept,
    first), and writes the goals' distances, angles, tips and the whole pose, so the Python
    around a call reads plain results. Measured on the thorax chain: about 1.2 µs for a call
    with no iteration, 1.4 µs per iteration (`benchmarks/bench_call.py`).

    The arrays a caller reads: `x_sub` (1, n_sub) the current values, `full` (n_dofs,) the
    whole pose (its caller sets it when it starts the frame), `total` and `reached` (1,),
    `iterations` (1,) done since `start`, `tip` (1, nb, 3) and `goal_tips` (mp, 3),
    `position_error` (1, mp, 3) and `rotation_error` (1, mo, 3), `distance` (mp,) and `angle`
    (mo,) their norms."""

    def __init__(self, compiled: CompiledEngine, position_target: np.ndarray,
                 rotation_target: np.ndarray, weights: np.ndarray, window: int,
                 point_target: np.ndarray | None = None) -> None:
        goals = compiled.goals
        n = goals.moving.size
        mp, mo = goals.pos_bones.size, goals.rot_bones.size
        self.compiled = compiled
        point_target = compiled._points(point_target, 1)
        for name, array in (("position_target", position_target),
                            ("rotation_target", rotation_target), ("weights", weights),
                            ("point_target", point_target)):
            if _c(array) is not array:
                raise ValueError(f"CompiledFrame reads its targets in place: pass {name} as "
                                 "a C-contiguous float64 array")
        self.x_sub = np.zeros((1, compiled.n_values))
        self.lower, self.upper = np.empty((1, n)), np.empty((1, n))
        self.reference = np.zeros((1, n))
        self.trust, self.recent = np.ones(1), np.full((1, window), np.inf)
        self.best_before = np.full(1, np.inf)
        self.iterations = np.zeros(1, dtype=np.int64)
        self.total, self.reached = np.full(1, np.nan), np.zeros(1, dtype=np.bool_)
        self.settled, self.approach_pull = np.zeros(1, dtype=np.bool_), np.ones(1, np.bool_)
        self.release = np.zeros(1, dtype=np.bool_)
        self._log = np.full((1, 1), np.nan)
        out = compiled._out(1, self._log)
        self.rotation, self.start_world, self.tip = out.rotation, out.start, out.tip
        self.position_error, self.rotation_error = out.position_error, out.rotation_error
        self.status = out.status
        # the row goals' rows, measures (radians or file units) and verdicts after a call
        self.row_error, self.row_measure = out.row_error, out.row_measure
        self.row_reached = out.row_reached
        # the kernel's work arrays, carved from this memory (no allocation in a call)
        self._work = np.zeros(compiled.work_size())
        # the goals' distances and angles (radians) after a call, as the kernel computes them
        self.distance = np.zeros(mp)
        self.angle = np.zeros(mo)
        # the position goals' tips, and the whole pose: the caller sets it (`full[...] =`)
        # when it starts the frame, a call writes the values into it
        self.goal_tips = np.zeros((mp, 3))
        self.full = np.zeros(compiled.n_dofs)
        frame = abi.Frame(
            x_sub=self.x_sub, position_target=position_target, rotation_target=rotation_target,
            weights=weights, lower=self.lower, upper=self.upper, reference=self.reference,
            trust=self.trust, recent=self.recent, best_before=self.best_before, count=0,
            iterations=self.iterations, total=self.total, reached=self.reached,
            settled=self.settled, approach_pull=self.approach_pull, release=self.release,
            point_target=point_target)
        # kept: the work memory's first state is the evaluation at x_sub (the pack holds the
        # frame's count of stall-history entries, fresh, kept and first: the kernel updates
        # them)
        entry = abi.Entry(work=self._work, kept=False, distance=self.distance, angle=self.angle,
                          first=0, full=self.full, value_index=compiled.value_index,
                          goal_tips=self.goal_tips)
        self._pack = compiled.pack(frame, out, 0, True, entry)
        self._pack_address = self._pack.address
        self._n_at = abi.SLOT["n_iterations"]
        self._log_row, self._log_size = self._log[:, 0], 1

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
        rings.fresh_history(self)  # (its one row)
        pack = self._pack
        pack["count"], pack["fresh"], pack["kept"] = 0, 1, 0

    @property
    def fresh(self) -> bool:
        """The next `run` scores the current values first (after `start` or
        `restart_history`, until a run)."""
        return bool(self._pack["fresh"])

    @property
    def count(self) -> int:
        """Entries of the stall history since it restarted (the start's included)."""
        return self._pack["count"]

    @property
    def kept(self) -> bool:
        """The work memory holds the evaluation of the current values (the next warm `run`
        goes on from it)."""
        return bool(self._pack["kept"])

    def touched(self) -> None:
        """The values or the targets were written to from outside (a retarget's re-score):
        the next `run` evaluates the current values again before it iterates."""
        self._pack["kept"] = 0

    def run(self, n_iterations: int) -> tuple[int, np.ndarray]:
        """Up to `n_iterations` iterations (a fresh state scores its start first); returns
        (status: 0 live, 1 reached, 2 stalled; the weighted total after each iteration)."""
        log = self._log_row
        if n_iterations > self._log_size:  # (a long solve's log is not kept: 8 bytes each)
            log = self._set_log(np.empty((n_iterations, 1)), n_iterations <= _KEPT_LOG)
        self._pack.ints[self._n_at] = n_iterations
        code = _entry(self._pack_address) - 1  # (status + 4 * iterations done)
        if code < 0:
            raise RuntimeError("the compiled IK kernel failed (its error is printed above)")
        if log is not self._log_row:
            self._set_log(self._log, True)  # (back to the kept one)
        return code & 3, log[:code >> 2].copy()

    def _set_log(self, log: np.ndarray, keep: bool) -> np.ndarray:
        """Make (N, 1) `log` the one the kernel writes (kept for later calls or not);
        returns its column (N,)."""
        self._pack.set_array("log", log)
        if keep:
            self._log, self._log_row, self._log_size = log, log[:, 0], log.shape[0]
        return log[:, 0]


def _call(address: int) -> int:
    """The kernel's entry on the pack of ints at `address` (0: it failed)."""
    return _entry(address)


def _anchor_tables(anchor: AnchorTables | None) -> tuple[np.ndarray, np.ndarray]:
    """The anchor as the kernels read it: ints (anchor bone, its position and rotation slots,
    the root's three rotation and three translation values, its rotation order's axes) and
    floats (5, 3): the root's axis frame C (rows 0-2), offset, the anchor's tail. Without an
    anchor the bone is -1 (nothing is re-derived)."""
    ints = np.full(12, -1, dtype=np.int64)
    floats = np.zeros((5, 3))
    if anchor is not None:
        ints[:] = (anchor.bone, anchor.position_slot, anchor.rotation_slot,
                   *anchor.root_rotation, *anchor.root_translation,
                   *("xyz".index(axis) for axis in anchor.root_order.lower()))
        floats[:3] = anchor.root_axis
        floats[3] = anchor.root_offset
        floats[4] = anchor.tail
    return ints, floats


def _row_tables(engine: Engine, n: int) -> dict[str, np.ndarray]:
    """The row goals' (pole, aim, com) tables (`abi`'s goals group) from the engine's terms
    (`PoleTerm`, `AimTerm`, `ComTerm`), as `goal_rows` reads them."""
    from ikviewer.ik.goals.aim import AimTerm  # noqa: PLC0415
    from ikviewer.ik.goals.pole import PoleTerm  # noqa: PLC0415

    terms = engine.terms
    count = len(terms)
    kind, goal = np.zeros(count, np.int64), _ints(engine.row_goals).reshape(count)
    start, rows = np.zeros(count, np.int64), np.zeros(count, np.int64)
    bones = np.full((count, 2), -1, np.int64)
    masks, axis = np.zeros((count, 2, n)), np.zeros((count, 3))
    select = np.full((count, 3), -1, np.int64)
    width = max([1] + [t.end_slots.size for t in terms if isinstance(t, PoleTerm)])
    ends = np.full((count, width), -1, np.int64)
    masses, carried = np.zeros(0), np.zeros((0, n))
    for r, term in enumerate(terms):
        start[r] = engine.row_slices[r].start
        rows[r] = term.n_rows
        if isinstance(term, PoleTerm):
            bones[r] = term.bone, term.parent
            masks[r, 0], masks[r, 1] = term.mask_hip, term.mask_limb
            ends[r, :term.end_slots.size] = term.end_slots
        elif isinstance(term, AimTerm):
            kind[r] = 1
            bones[r, 0] = term.bone
            masks[r, 0] = term.mask
            axis[r] = term.axis
        else:
            kind[r] = 2
            select[r, :term.n_rows] = term.select
            masses, carried = _floats(term.masses), _floats(term.carried)
    return {"row_kind": kind, "row_goal": goal, "row_start": start, "row_count": rows,
            "row_bones": bones, "row_masks": masks, "row_axis": axis, "row_select": select,
            "row_ends": ends, "masses": masses, "carried": carried}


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
    compiled.work_size()
    compiled.frames(x_sub)  # (every kernel, so none compiles later, in the middle of a frame)
    compiled.evaluate(x_sub.copy(), targets[0], targets[1], np.ones((1, 2)), derive=True)
