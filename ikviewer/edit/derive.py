"""Derive the edited clip from the original and an edit, with the batch goals solver.

1. `resolve` the edit: the rows each key and plant acts on, and their blend weights.
2. Every acted-on row gets a *structure*: the moving DOFs (the union of its keys' default
   moving sets, as `build_problem` chooses them, and its plants' legs: the planted bone up
   to, not including, the root), the goals (one per bone and kind), the posture (the first
   active key's that has one), the fixed bones and the root mode.
3. Rows where the same keys act are solved in one `solve_batch` call, with per-row targets
   (`ikviewer.edit.resolve`), warm-started from the original values: its structure is the
   union of the rows' structures, and a goal weighs 0 in the rows where it does not act (a
   plant between its stances). A DOF that no active goal depends on gets no update, so a
   resting leg stays as captured. On the benchmark's walk, six calls of one exact structure
   each took 2.5x as long as the two merged calls. Rows where nothing acts are never
   touched: bit-equal to the original.
   With ``from_key`` (the default) a key's rows are solved from its key frame outward: the
   key frame from its original values, then ring by ring each row from its solved
   neighbour's change faded by the blend weight, with pins as goals on the original's FK
   (a pin otherwise holds the start). Neighbouring frames then land on neighbouring
   solutions: the issue's hand key on the walk had a clavicle 7.7 degrees off its
   neighbours started from the originals, 0.3 this way (benchmarks/bench_key_smoothness.py).
   A key whose ``fade`` is "pose" (the viewer's) fades the key frame's solved change
   instead, and only its pins and the plants are solved again in its window (`Fade`): a
   DOF's step then grows by at most 1.5 A / W (`ikviewer.edit.fade` fits W to it).
4. Reports come from FK of the result, independent of the solver: each key goal's error at
   its key frame, each plant's largest drift from its point over its frames (before and
   after), the largest change of a DOF's frame-to-frame step against the original's
   (`max_step_change_deg`) and how much larger than the original's a step became
   (`max_step_growth_deg`; the no-pop bound is 5 degrees), and the rows that leave a joint
   limit the original kept.

``sequential=True`` solves the same rows one by one with `solve` (same results within
epsilon; for benchmarks). ``rows=`` restricts the solve to some rows (the viewer re-solving
the window of a dragged key); other rows are then returned as the original values.
"""

from __future__ import annotations

import dataclasses
import re
import time
from dataclasses import dataclass
from enum import Enum
from typing import NamedTuple

import numpy as np

from ikviewer.edit.data import Edit, Key, KeyGoal
from ikviewer.edit.resolve import (
    Activity,
    Resolved,
    key_targets,
    plant_dofs,
    plant_targets,
    resolve,
    smoothstep,
)
from ikviewer.errors import IKViewerError, UsageError
from ikviewer.formats.clips import Clip
from ikviewer.ik.params import GoalParams
from ikviewer.kinematics.fk import FKResult, forward_kinematics_batch
from ikviewer.kinematics.rotations import rotation_log

SMOOTHNESS_BOUND_DEG = 5.0
MERGE_PLANTS = True  # False: one call per exact structure (kept to measure the difference)
RING_ROWS = 1  # rows per side solved together from the last solved ring (see from_key)


class Fade(str, Enum):
    """How the rows of a key's window (other than the key frame) are solved (`Key.fade`;
    with ``from_key``).

    POSE: the key frame's solved change faded by the blend weight,
    ``original(t) + w(t) (solved(k) - original(k))``, then only the holds (the key's pins
    and the plants, `_holds`) solved from there; a DOF's change then moves by at most
    ``1.5 A / W`` a frame (A: its change at the key, W: the window's frames on that side),
    so `ikviewer.edit.fade.fade_frames` gives the window a bound needs. TARGETS: every
    goal's target faded (`ikviewer.edit.resolve.key_targets`) and solved ring by ring from
    the key outward; the IK picks among redundant solutions frame by frame, so a longer
    window does not bring the steps down in proportion (the walk's hand key over 60-120
    frames: steps grew 0.8-1.7 degrees beyond the original's).
    """

    POSE = "pose"
    TARGETS = "targets"


@dataclass(frozen=True)
class DeriveParams:
    """How to solve.

    Attributes:
        ik: the solver settings, the one settings type every solve takes (`GoalParams`:
            method, epsilon (a plant holds when its drift is <= it), angle epsilon, iterations
            per frame, limits, ...). Its ``restart_on_stall`` is not used: a clip never
            restarts a frame from mid-range (that would be a pop), as a `Stepper` never does.
        sequential: solve frame by frame instead of one batch per structure.
        from_key: rows inside a key's window start from the key frame's solution faded by
            the blend weight (``original + w (solved_key - original_key)``), with pins held
            at the original clip's FK, so neighbouring frames land on neighbouring
            solutions (no pop); False: every row starts from its original values.
    """

    ik: GoalParams = GoalParams()
    sequential: bool = False
    from_key: bool = True


class GoalError(NamedTuple):
    """One key goal at its key frame (measured by FK of the derived clip)."""

    bone: str
    kind: str
    position_error: float | None
    orientation_error_deg: float | None
    reached: bool


class KeyReport(NamedTuple):
    """A key: its frame number and its goals' errors there."""

    frame: int
    goals: tuple[GoalError, ...]

    @property
    def reached(self) -> bool:
        """True when every goal is reached."""
        return all(g.reached for g in self.goals)


class PlantReport(NamedTuple):
    """A plant: the largest distance of the tip from its point over its frames."""

    bone: str
    frames: tuple[int, int]
    max_drift: float
    max_drift_before: float


class Derived(NamedTuple):
    """The derived clip and what it achieved.

    Attributes:
        values: (F, n_dofs) the edited clip (original values where nothing acts).
        solved_rows: (m,) rows that were solved.
        keys: one report per key, in edit order.
        plants: one report per plant.
        seconds: time spent solving (building problems and solver calls).
        structures: number of solver structures (batch calls; rows with --sequential).
        notes: messages for the user (windows cut at the clip's ends).
        max_step_change_deg: largest |edited step - original step| of a rotation DOF
            between consecutive frames, degrees.
        limit_breaks: rows where a DOF leaves a limit the original kept there.
        fk: FK of `values`, every row (None when ``report=False``).
        max_step_growth_deg: largest |edited step| - |original step| of a rotation DOF,
            degrees: a pop when above `SMOOTHNESS_BOUND_DEG` (see `Smoothness`).
        cpu_seconds: this thread's CPU time over the same span as `seconds` (what the
            other processes of a busy machine do not inflate; for benchmarks).
    """

    values: np.ndarray
    solved_rows: np.ndarray
    keys: tuple[KeyReport, ...]
    plants: tuple[PlantReport, ...]
    seconds: float
    structures: int
    notes: tuple[str, ...]
    max_step_change_deg: float
    limit_breaks: np.ndarray
    fk: FKResult | None = None
    max_step_growth_deg: float = 0.0
    cpu_seconds: float = 0.0


class _Slot(NamedTuple):
    """A goal of a structure: bone and kind ("position", "orientation", "pose", "pin-...")."""

    bone: str
    kind: str


_ROW_KINDS = ("pole", "aim", "com")  # goals whose weight fades instead of their target


def _goal_kind(goal: KeyGoal) -> str:
    """The slot's kind: the goal's, with what else makes its structure (a pin's mode, an
    aim's axis, a com's axes)."""
    if goal.kind == "aim":
        return "aim" if goal.axis is None else "aim:" + ",".join(repr(v) for v in goal.axis)
    if goal.kind == "com":
        return "com" if goal.axes is None else f"com:{goal.axes}"
    return f"pin-{goal.pin}" if goal.pin is not None else goal.kind


def _row_kind(slot_kind: str) -> str | None:
    """"pole", "aim" or "com" for those slots' kinds, else None."""
    name = slot_kind.split(":")[0]
    return name if name in _ROW_KINDS else None


def _ik():
    from ikviewer import ik

    return ik


def _make_goal(ik, slot: _Slot, weight: float, position=None, rotation=None):
    """An ikviewer.ik goal for `slot` (targets are placeholders; per-row ones go to the batch)."""
    if slot.kind.startswith("pin-"):
        mode = ik.PinMode.POSE if slot.kind == "pin-pose" else ik.PinMode.POSITION
        return ik.PinGoal(bone=slot.bone, mode=mode, weight=weight)
    row_kind = _row_kind(slot.kind)
    if row_kind is not None:
        extra = slot.kind.partition(":")[2] or None
        if row_kind == "pole":
            return ik.PoleGoal(slot.bone, position, weight)
        if row_kind == "aim":
            axis = None if extra is None else [float(v) for v in extra.split(",")]
            return ik.AimGoal(slot.bone, position, axis, weight)
        return ik.ComGoal(position, extra, weight)
    if slot.kind == "position":
        return ik.PositionGoal(bone=slot.bone, target_world=position, weight=weight)
    if slot.kind == "orientation":
        return ik.OrientationGoal(bone=slot.bone, rotation_world=rotation, weight=weight)
    return ik.PoseGoal(bone=slot.bone, target_world=position, rotation_world=rotation,
                       weight=weight)


def _posture(ik, key: Key | None):
    if key is None or key.posture is None:
        return None
    return _ik_posture(ik, key.posture)


def _ik_posture(ik, posture):
    """The ``ikviewer.ik.Posture`` of a key's `Posture` (None for None)."""
    if posture is None:
        return None
    return ik.Posture(weight=posture.weight, reference=posture.reference,
                      stiffness=dict(posture.stiffness))


def _key_default_dofs(ik, clip: Clip, key: Key, label: str, cache: dict) -> np.ndarray:
    """The DOFs `build_problem` moves for this key's goals alone."""
    signature = ("key", tuple((g.bone, _goal_kind(g)) for g in key.goals), key.posture,
                 key.fixed, key.root)
    if signature in cache:
        return cache[signature]
    goals = [_make_goal(ik, _Slot(g.bone, _goal_kind(g)), g.weight,
                        np.zeros(3), np.eye(3)) for g in key.goals]
    try:
        problem = ik.build_problem(clip.skeleton, goals, posture=_posture(ik, key),
                                   fixed=key.fixed, root=ik.RootMode(key.root))
    except IKViewerError as exc:  # the solver says "goal 0: ...": name the key's field
        message = re.sub(r"^goal (\d+):", lambda m: f"{label}.goals[{m.group(1)}]:", str(exc))
        raise UsageError(message if message != str(exc) else f"{label}: {exc}") from None
    cache[signature] = np.asarray(problem.moving_dofs, dtype=int)
    return cache[signature]


class _Row(NamedTuple):
    """What acts on one row: its exact structure, per slot the target source, and the part
    of the structure its keys decide (rows sharing it are solved in one batch)."""

    signature: tuple
    sources: dict  # _Slot -> (item kind "key"/"plant", item index, goal index or -1)
    batch_key: tuple


def _rows_plan(clip: Clip, resolved: Resolved, key_dofs: list[np.ndarray],
               leg_dofs: list[np.ndarray], only: np.ndarray | None) -> dict[int, _Row]:
    """For every acted-on row (within `only`), its structure signature and target sources."""
    edit = resolved.edit
    acting: dict[int, list[tuple[str, int]]] = {}
    for i, act in enumerate(resolved.keys):
        for row in act.rows.tolist():
            acting.setdefault(row, []).append(("key", i))
    for j, act in enumerate(resolved.plants):
        for row in act.rows.tolist():
            acting.setdefault(row, []).append(("plant", j))
    if only is not None:
        wanted = set(np.asarray(only, dtype=int).tolist())
        acting = {row: items for row, items in acting.items() if row in wanted}
    plan: dict[int, _Row] = {}
    by_items: dict[tuple, _Row] = {}  # rows acted on by the same items share one _Row
    for row, items in acting.items():
        combination = tuple(items)
        if combination not in by_items:
            by_items[combination] = _row_for(edit, combination, key_dofs, leg_dofs)
        plan[row] = by_items[combination]
    return plan


def _row_for(edit: Edit, items: tuple, key_dofs: list[np.ndarray],
             leg_dofs: list[np.ndarray]) -> _Row:
    """The structure and target sources of rows acted on by `items`."""
    dofs: set[int] = set()
    sources: dict[_Slot, tuple[str, int, int]] = {}
    posture_key: Key | None = None
    fixed: set[str] = set()
    for kind, index in items:
        if kind == "key":
            key = edit.keys[index]
            dofs.update(key_dofs[index].tolist())
            fixed.update(key.fixed)
            if posture_key is None and key.posture is not None:
                posture_key = key
            for g, goal in enumerate(key.goals):
                sources[_Slot(goal.bone, _goal_kind(goal))] = ("key", index, g)
        else:
            dofs.update(leg_dofs[index].tolist())
            sources[_Slot(edit.plants[index].bone, "position")] = ("plant", index, -1)
    slots = tuple(sorted(sources))
    weights = tuple(_source_weight(edit, sources[s]) for s in slots)
    posture = None if posture_key is None else posture_key.posture
    signature = (tuple(sorted(dofs)), slots, weights, posture, tuple(sorted(fixed)))
    active_keys = tuple(index for kind, index in items if kind == "key")
    return _Row(signature, sources, (active_keys, posture, tuple(sorted(fixed))))


def _source_weight(edit: Edit, source: tuple[str, int, int]) -> float:
    kind, index, goal = source
    return edit.keys[index].goals[goal].weight if kind == "key" else 1.0


class _Targets:
    """Per-row targets of every key goal and plant, computed once from the original FK."""

    def __init__(self, clip: Clip, resolved: Resolved, fk: FKResult) -> None:
        skeleton = clip.skeleton
        self.fk = fk
        self.key: dict[tuple[int, int], tuple] = {}
        for i, (key, act) in enumerate(zip(resolved.edit.keys, resolved.keys, strict=True)):
            for g, goal in enumerate(key.goals):
                bone = 0 if goal.kind == "com" else skeleton.index(goal.bone)
                position, rotation = key_targets(goal, act, fk, bone)
                self.key[(i, g)] = (act, position, rotation)
        self.plant: dict[int, tuple] = {}
        for j, (plant, act) in enumerate(zip(resolved.edit.plants, resolved.plants,
                                             strict=True)):
            self.plant[j] = (act, plant_targets(act, fk, skeleton.index(plant.bone)), None)

    def fade_rows(self, source: tuple[str, int, int], index: np.ndarray) -> np.ndarray | float:
        """The weight of a key source at the rows `index` (k,) (0 outside its window, 1 at
        the key); a plant's: 1."""
        if source[0] != "key":
            return 1.0
        act = self.key[(source[1], source[2])][0]
        return act.weight[index - int(act.rows[0])]

    def at_rows(self, parts: list, rows: np.ndarray, slot: _Slot, bone: int) -> tuple:
        """`at` for every row of `rows` (R,): ((R, 3) or None, (R, 3, 3) or None), given
        `parts`, (source, (k,) positions in `rows`) pairs covering every row (`_row_groups`),
        and gathered by source (a few array takes instead of R calls)."""
        groups: dict = {}
        for source, where in parts:
            groups.setdefault(source, []).append(where)
        position = rotation = None
        for k, (source, wheres) in enumerate(groups.items()):
            where = wheres[0] if len(wheres) == 1 else np.concatenate(wheres)
            p, q = self._take(source, rows[where], slot, bone)
            if k == 0:
                position = None if p is None else np.empty((rows.size, 3))
                rotation = None if q is None else np.empty((rows.size, 3, 3))
            if (p is None) != (position is None) or (q is None) != (rotation is None):
                raise ValueError(f"slot {slot}: its sources give different kinds of targets")
            if position is not None:
                position[where] = p
            if rotation is not None:
                rotation[where] = q
        return position, rotation

    def _take(self, source: tuple[str, int, int] | None, index: np.ndarray, slot: _Slot,
              bone: int) -> tuple:
        """`at` of one source at the rows `index` (k,): ((k, 3) or None, (k, 3, 3) or None)."""
        if source is None:
            p = self.fk.end_world[index, bone]
            q = self.fk.rotation_bone_to_world[index, bone]
            if _row_kind(slot.kind) is not None:
                q = None
            elif slot.kind == "orientation":
                p = None
            elif slot.kind == "position":
                q = None
            return p, q
        kind, item, goal = source
        act, p, q = self.key[(item, goal)] if kind == "key" else self.plant[item]
        k = index - int(act.rows[0])
        return (None if p is None else p[k]), (None if q is None else q[k])


def _row_groups(rows: np.ndarray, plan: dict) -> list[tuple[_Row, np.ndarray]]:
    """The distinct `_Row`s of `rows` (rows acted on by the same items share one), each
    with its (k,) positions in `rows`, in order of first appearance: what acts where, read
    once per batch instead of once per row and slot."""
    positions: dict[int, list[int]] = {}
    shared: dict[int, _Row] = {}
    for k, r in enumerate(rows.tolist()):
        row = plan[r]
        key = id(row)
        if key not in shared:
            shared[key] = row
            positions[key] = []
        positions[key].append(k)
    return [(shared[key], np.array(where, dtype=int)) for key, where in positions.items()]


def _merge(rows: list[int], plan: dict) -> tuple:
    """The structure of a batch of rows: the union of their DOFs and slots."""
    dofs: set[int] = set()
    slot_weight: dict[_Slot, float] = {}
    distinct = {id(plan[r]): plan[r] for r in rows}  # (rows share their _Row objects)
    for signature in {row.signature for row in distinct.values()}:
        row_dofs, slots, weights, posture, fixed = signature
        dofs.update(row_dofs)
        slot_weight.update(zip(slots, weights, strict=True))
    slots = tuple(sorted(slot_weight))
    return (tuple(sorted(dofs)), slots, tuple(slot_weight[s] for s in slots), posture, fixed)


def _explicit_pins(slots: tuple) -> tuple:
    """`slots` with each pin as the goal it stands for, with targets (a pin holds the bone
    where the original clip has it: its start, which a row started elsewhere does not have)."""
    return tuple(_Slot(s.bone, "pose" if s.kind == "pin-pose" else "position")
                 if s.kind.startswith("pin-") else s for s in slots)


def _solve_structure(ik, clip: Clip, signature: tuple, rows: np.ndarray, plan: dict,
                     targets: _Targets, goal_params: GoalParams, sequential: bool,
                     cache: dict, start: np.ndarray | None = None) -> np.ndarray:
    """Solved values (len(rows), n_dofs) of rows sharing one structure (a slot that does
    not act in a row has weight 0 there). `start`: (len(rows), n_dofs) start values other
    than the original (then the pins are solved as goals on the original's FK)."""
    explicit = start is not None
    problem, goals_at, batch_targets, weights_f = _structure_batch(
        ik, clip, signature, rows, plan, targets, goal_params, cache, explicit)
    start = clip.original[rows] if start is None else start
    if sequential:  # the same problem with one frame's targets, solved frame by frame
        out = np.empty_like(start)
        for k in range(rows.size):
            one = dataclasses.replace(problem, goals=tuple(goals_at(k)))
            out[k] = ik.solve(one, start[k], goal_params).values
        return out
    result = ik.solve_batch(problem, start, goal_params, targets=batch_targets,
                            weights=weights_f)
    return np.asarray(result.values)


def _structure_batch(ik, clip: Clip, signature: tuple, rows: np.ndarray, plan: dict,
                     targets: _Targets, goal_params: GoalParams, cache: dict,
                     explicit: bool) -> tuple:
    """(problem, goals_at, targets, weights) of rows sharing one structure: its problem
    (cached), ``goals_at(k)`` row k's goals, and `solve_batch`'s per-row targets and goal
    weights (None: all 1). `explicit`: the rows start elsewhere than the original (the pins
    are goals on the original's FK)."""
    dofs, slots, weights, posture, fixed = signature
    per_slot = []
    active = np.ones((rows.size, len(slots)))
    by_row = _row_groups(rows, plan)
    for j, slot in enumerate(slots):
        bone = 0 if _row_kind(slot.kind) == "com" else clip.skeleton.index(slot.bone)
        parts = [(row.sources.get(slot), where) for row, where in by_row]
        for source, where in parts:
            if source is None:
                active[where, j] = 0.0
            elif _row_kind(slot.kind) is not None:  # (their weight fades with the key's)
                active[where, j] *= targets.fade_rows(source, rows[where])
        if explicit and slot.kind.startswith("pin-"):
            position = targets.fk.end_world[rows, bone]
            rotation = (targets.fk.rotation_bone_to_world[rows, bone]
                        if slot.kind == "pin-pose" else None)
        else:
            position, rotation = targets.at_rows(parts, rows, slot, bone)
        per_slot.append((position, rotation))
    if explicit:
        slots = _explicit_pins(slots)
    ik_posture = _ik_posture(ik, posture)

    def goals_at(k: int) -> list:
        return [_make_goal(ik, slot, w, None if p is None else p[k], None if q is None else q[k])
                for slot, w, (p, q) in zip(slots, weights, per_slot, strict=True)]

    # The structure's problem is built once and cached (its targets come per row).
    key = ("problem", signature, goal_params.use_limits, explicit)
    if key not in cache:
        cache[key] = ik.build_problem(clip.skeleton, goals_at(0), posture=ik_posture,
                                      fixed=fixed, root=ik.RootMode.AUTO,
                                      use_limits=goal_params.use_limits,
                                      moving_dofs=np.array(dofs, dtype=int))
    problem = cache[key]
    batch_targets = []
    for slot, (p, q) in zip(slots, per_slot, strict=True):
        if slot.kind.startswith("pin-"):
            batch_targets.append(None)
        elif slot.kind == "pose":
            batch_targets.append((p, q))
        elif _row_kind(slot.kind) is not None:
            batch_targets.append(p)
        else:
            batch_targets.append(p if p is not None else q)
    weights_f = None if active.all() else active
    return problem, goals_at, batch_targets, weights_f


def _key_weights(resolved: Resolved, n_rows: int) -> tuple[np.ndarray, np.ndarray]:
    """((F,) the largest key blend weight at each row (0: no key), (k,) the key rows)."""
    weight = np.zeros(n_rows)
    for act in resolved.keys:
        weight[act.rows] = np.maximum(weight[act.rows], act.weight)
    holds = np.array(sorted({act.hold_row for act in resolved.keys}), dtype=int)
    return weight, holds


def _solve_from_keys(ik, clip: Clip, signature: tuple, group: np.ndarray, plan: dict,
                     targets: _Targets, settings, sequential: bool, cache: dict,
                     values: np.ndarray, weight: np.ndarray, holds: np.ndarray,
                     solved_rows: set[int], resolved: Resolved, phase: str) -> None:
    """Solve `group` into `values`: its key frames from the original values, then the other
    rows in rings of `RING_ROWS` away from the nearest solved key frame, each row from the
    change of the last solved row before it faded by the blend weights (``original +
    w / w_n (solved_n - original_n)``), so each solve is a small correction and the solution
    moves smoothly through the window (one call per ring: a 121-row window
    takes about 3x the solve time of starting every row from the original).
    Where every key acting is a `Fade.POSE` key: the rows are the pose fade of their
    cluster (`_pose_fade`), then only the holds solved from there (`_holds`), one call.
    `phase` "keys" solves the key frames only, "window" the other rows (every key frame of
    the edit is solved before any window: a cluster's fade needs them all)."""
    original = clip.original
    at_key = weight[group] == 1.0
    if phase == "keys":
        if at_key.any():
            rows = group[at_key]
            values[rows] = _solve_structure(ik, clip, signature, rows, plan, targets,
                                            settings, sequential, cache,
                                            start=original[rows].copy())
            solved_rows.update(rows.tolist())
        return
    rest = group[~at_key]
    if not rest.size:
        return
    known = np.array([h for h in holds.tolist() if h in solved_rows], dtype=int)
    if not known.size:  # no key frame solved: the rows start from the original
        values[rest] = _solve_structure(ik, clip, signature, rest, plan, targets, settings,
                                        sequential, cache, start=original[rest].copy())
        return
    distance = np.abs(rest[:, None] - known[None, :])
    side = np.sign(rest - known[distance.argmin(axis=1)])
    ring = distance.min(axis=1)
    limits = clip.skeleton.limits() if settings.use_limits else None
    active = set(plan[int(rest[0])].batch_key[0])
    cluster = next((c for c in _pose_clusters(resolved) if active <= set(c)), None)
    if cluster is not None:
        start = original[rest] + _pose_fade(cluster, rest, resolved, values, original)
        if limits is not None:
            start = np.clip(start, np.minimum(limits[:, 0], original[rest]),
                            np.maximum(limits[:, 1], original[rest]))
        holding = _holds(signature, rest, plan)
        values[rest] = start if holding is None else _solve_structure(
            ik, clip, holding, rest, plan, targets, settings, sequential, cache, start=start)
        return
    chunk = (ring - 1) // RING_ROWS  # rings of RING_ROWS rows per side, one solve each
    order = np.argsort(chunk, kind="stable")  # (the rows ring by ring: each ring a slice)
    bounds = np.unique(chunk[order], return_index=True)[1]
    ends = [*bounds[1:].tolist(), order.size]
    rings = [slice(a, b) for a, b in zip(bounds.tolist(), ends, strict=True)]
    ordered = rest[order]
    if limits is not None:  # inside the limits (or no further out than the original)
        low = np.minimum(limits[:, 0], original[ordered])
        high = np.maximum(limits[:, 1], original[ordered])
    # each ordered row's inner neighbour (a row of an inner ring, or a key frame) and its fade
    # from there, made once for the window (a ring's start is then a few slices)
    neighbour = ordered - side[order] * (ring[order] - chunk[order] * RING_ROWS)
    scale = (weight[ordered] / np.maximum(weight[neighbour], 1e-12))[:, None]
    original_rows, original_neighbour = original[ordered], original[neighbour]

    def start_of(k: int, solved: np.ndarray) -> np.ndarray:
        """Ring k's start: from its inner neighbours' solved values, faded."""
        if k:  # (ring k-1 is solved: its rows are the neighbours of ring k's)
            values[ordered[rings[k - 1]]] = solved[rings[k - 1]]
        where = rings[k]
        start = original_rows[where] + scale[where] * (values[neighbour[where]]
                                                       - original_neighbour[where])
        if limits is not None:
            np.clip(start, low[where], high[where], out=start)
        return start

    if sequential:  # (frame by frame: each ring's rows one `solve` each)
        solved = np.empty((order.size, original.shape[1]))
        for k, where in enumerate(rings):
            solved[where] = _solve_structure(ik, clip, signature, ordered[where], plan,
                                             targets, settings, True, cache,
                                             start=start_of(k, solved))
        values[ordered] = solved
        return
    problem, _, batch_targets, weights_f = _structure_batch(
        ik, clip, signature, ordered, plan, targets, settings, cache, True)
    result = ik.solve_batch_in_rings(problem, rings, start_of, settings,
                                     targets=batch_targets, weights=weights_f)
    values[ordered] = result.values


def _pose_clusters(resolved: Resolved) -> list[tuple[int, ...]]:
    """The `Fade.POSE` keys joined by overlapping windows: key indices, each cluster in
    the order of its key frames (a key alone is a cluster of one)."""
    acts = resolved.keys
    pose = sorted((i for i, key in enumerate(resolved.edit.keys)
                   if key.fade == Fade.POSE.value and acts[i].rows.size),
                  key=lambda i: int(acts[i].rows[0]))
    clusters: list[list[int]] = []
    end = -1
    for i in pose:
        if clusters and int(acts[i].rows[0]) <= end:
            clusters[-1].append(i)
        else:
            clusters.append([i])
        end = max(end, int(acts[i].rows[-1])) if len(clusters[-1]) > 1 else int(acts[i].rows[-1])
    return [tuple(sorted(c, key=lambda i: acts[i].hold_row)) for c in clusters]


def pose_fade_rows(resolved: Resolved, rows: np.ndarray) -> np.ndarray:
    """`rows` with the whole window of every pose-fade cluster they touch: a change to one
    key of a cluster changes the fade of all its rows (`ikviewer.edit.session` re-solves
    them)."""
    rows = np.asarray(rows, dtype=int)
    parts = [rows]
    for cluster in _pose_clusters(resolved):
        span = np.concatenate([resolved.keys[i].rows for i in cluster])
        if np.isin(span, rows).any():
            parts.append(span)
    return np.unique(np.concatenate(parts))


def _pose_fade(cluster: tuple[int, ...], rows: np.ndarray, resolved: Resolved,
               values: np.ndarray, original: np.ndarray) -> np.ndarray:
    """(len(rows), n_dofs) the change (edited - original) a cluster of pose-fade keys gives
    `rows`: 0 where the earliest window starts (key frame - before), each key frame's
    solved change at its frame, 0 where the latest window ends (key frame + after), and
    smoothstep between consecutive points. For one key this is ``w(t) (solved(k) -
    original(k))``, its blend weight times its change."""
    keys = resolved.edit.keys
    holds = {resolved.keys[i].hold_row: i for i in cluster}
    first = min(resolved.keys[i].hold_row - keys[i].before for i in cluster)
    last = max(resolved.keys[i].hold_row + keys[i].after for i in cluster)
    points = np.array([first, *sorted(holds), last])
    zero = np.zeros(original.shape[1])
    change = np.array([zero, *(values[h] - original[h] for h in sorted(holds)), zero])
    segment = np.clip(np.searchsorted(points, rows, side="right") - 1, 0, points.size - 2)
    length = np.maximum(points[segment + 1] - points[segment], 1)
    w = smoothstep((rows - points[segment]) / length)[:, None]
    return change[segment] + w * (change[segment + 1] - change[segment])


def _holds(signature: tuple, rows: np.ndarray, plan: dict) -> tuple | None:
    """The structure the rows of a pose fade still solve: `signature` with only its pins
    and plants (the other goals are where the faded pose puts them); None when it has
    neither (the faded pose is the result). The DOFs stay the structure's: holding a foot
    on its leg alone pops where the knee is nearly straight (a 6.5-degree foot step on the
    walk), so the root and spine share the small correction, kept near the faded pose by
    the posture."""
    dofs, slots, weights, posture, fixed = signature
    plant_slots = {slot for r in rows.tolist() for slot, source in plan[r].sources.items()
                   if source[0] == "plant"}
    keep = [(slot, w) for slot, w in zip(slots, weights, strict=True)
            if slot.kind.startswith("pin-") or slot in plant_slots]
    if not keep:
        return None
    return (dofs, tuple(s for s, _ in keep), tuple(w for _, w in keep), posture, fixed)


def derive(clip: Clip, edit: Edit, params: DeriveParams = DeriveParams(),
           rows: np.ndarray | None = None, original_fk: FKResult | None = None,
           base: np.ndarray | None = None, report: bool = True,
           cache: dict | None = None, base_fk: FKResult | None = None) -> Derived:
    """The edited clip of `edit` (see the module docstring).

    Args:
        clip: the clip; only its `original` is read.
        edit: keys and plants.
        params: solver settings.
        rows: solve only these rows (the others come back from `base`).
        original_fk: FK of ``clip.original`` when the caller has it (the session caches it).
        base: (F, n_dofs) values of the rows not solved (default: the original); a session
            passes its current clip when it re-solves some rows.
        report: measure the keys and plants (FK of their rows); False returns empty reports.
        cache: a dict kept between calls on the same clip (the session's): the problems of
            the structures seen, so re-solving a dragged key builds none.
        base_fk: FK of `base` (every row) when the caller has it; then only the solved rows'
            FK is computed for the reports (not modified).

    Raises:
        UsageError: the edit does not fit the clip (see `resolve`), or a goal the solver
            refuses; the message names the key or plant.
    """
    ik = _ik()
    resolved = resolve(edit, clip)
    fk = forward_kinematics_batch(clip.skeleton, clip.original) if original_fk is None \
        else original_fk
    cache = {} if cache is None else cache
    key_dofs = [_key_default_dofs(ik, clip, key, f"key {i}", cache)
                for i, key in enumerate(edit.keys)]
    leg_dofs = [plant_dofs(clip, plant.bone) for plant in edit.plants]
    plan = _rows_plan(clip, resolved, key_dofs, leg_dofs, rows)
    # Batch: rows whose keys agree share one call (plants there weigh 0 where they rest);
    # sequential: each row's own exact structure.
    groups: dict[tuple, list[int]] = {}
    for row in sorted(plan):
        groups.setdefault(plan[row].signature if params.sequential or not MERGE_PLANTS
                          else plan[row].batch_key, []).append(row)
    targets = _Targets(clip, resolved, fk)
    values = np.array(clip.original if base is None else base, dtype=float)
    # (no restart from mid-range after a stall: in a clip that would be a pop)
    settings = dataclasses.replace(params.ik, restart_on_stall=False)
    weight, holds = _key_weights(resolved, clip.n_frames)
    from_key = params.from_key
    if from_key:  # the key frames first: the rows around them start from their solutions
        order = sorted(groups, key=lambda g: not any(weight[r] == 1.0 for r in groups[g]))
        groups = {g: groups[g] for g in order}
    started, started_cpu = time.perf_counter(), time.thread_time()
    solved_rows: set[int] = set()
    # Key frames not solved here (outside `rows`) keep their values from `base`.
    solved_rows.update(act.hold_row for act in resolved.keys if act.hold_row not in plan)
    batches = [(rows_, np.array(rows_, dtype=int), _merge(rows_, plan))
               for rows_ in groups.values()]
    with np.errstate(all="ignore"):
        for phase in ("keys", "window") if from_key else ("all",):
            for group_rows, group, signature in batches:
                try:
                    if from_key and weight[group].max() > 0.0:
                        _solve_from_keys(ik, clip, signature, group, plan, targets, settings,
                                         params.sequential, cache, values, weight, holds,
                                         solved_rows, resolved, phase)
                    elif phase != "keys":
                        values[group] = _solve_structure(ik, clip, signature, group, plan,
                                                         targets, settings,
                                                         params.sequential, cache)
                except IKViewerError as exc:
                    labels = sorted({f"{s[0]} {s[1]}" for r in group_rows[:1]
                                     for s in plan[r].sources.values()})
                    raise UsageError(f"{', '.join(labels)}: {exc}") from None
    seconds = time.perf_counter() - started
    cpu_seconds = time.thread_time() - started_cpu
    solved = np.array(sorted(plan), dtype=int)
    if not report:
        return Derived(values, solved, (), (), seconds, len(groups), resolved.notes, 0.0,
                       np.zeros(0, dtype=int), cpu_seconds=cpu_seconds)
    if base_fk is None:
        base_fk = fk if base is None else forward_kinematics_batch(clip.skeleton, values)
    return _report(clip, resolved, values, solved, fk, base_fk, params, seconds, len(groups),
                   cpu_seconds)


def _row_goal_report(skeleton, goal: KeyGoal, values: np.ndarray, params: DeriveParams
                     ) -> GoalError:
    """A pole's, aim's or com's error at the key (the goals engine's own evaluation, no
    iteration): angle for pole and aim, distance for com."""
    ik = _ik()
    slot = _Slot(goal.bone, _goal_kind(goal))
    point = np.asarray(goal.pole or goal.aim or goal.com, dtype=float)
    problem = ik.build_problem(skeleton, [_make_goal(ik, slot, 1.0, point)], use_limits=False)
    report = ik.Stepper(problem, params.ik).iterate(values, 0).goals[0]
    return GoalError(goal.bone or None, goal.kind, report.position_error,
                     report.orientation_error_deg, report.reached)


def _report(clip: Clip, resolved: Resolved, values: np.ndarray, solved: np.ndarray,
            fk: FKResult, base_fk: FKResult, params: DeriveParams, seconds: float,
            structures: int, cpu_seconds: float) -> Derived:
    skeleton = clip.skeleton
    after = FKResult(*(np.array(part) for part in base_fk))
    if solved.size:
        fresh = forward_kinematics_batch(skeleton, values[solved])
        for whole, part in zip(after, fresh, strict=True):
            whole[solved] = part

    def tip(row: int, bone: int) -> tuple[np.ndarray, np.ndarray]:
        return after.end_world[row, bone], after.rotation_bone_to_world[row, bone]

    keys = []
    for key, act in zip(resolved.edit.keys, resolved.keys, strict=True):
        reports = []
        for goal in key.goals:
            if goal.kind in _ROW_KINDS:
                reports.append(_row_goal_report(skeleton, goal, values[act.hold_row], params))
                continue
            b = skeleton.index(goal.bone)
            end, rot = tip(act.hold_row, b)
            pos_err = rot_err = None
            if goal.pin is not None:
                pos_err = float(np.linalg.norm(end - fk.end_world[act.hold_row, b]))
                if goal.pin == "pose":
                    rot_err = _angle_deg(fk.rotation_bone_to_world[act.hold_row, b] @ rot.T)
            else:
                if goal.position is not None:
                    pos_err = float(np.linalg.norm(end - np.asarray(goal.position)))
                if goal.orientation is not None:
                    rot_err = _angle_deg(np.asarray(goal.orientation) @ rot.T)
            reached = ((pos_err is None or pos_err <= params.ik.epsilon)
                       and (rot_err is None or rot_err <= params.ik.angle_epsilon_deg))
            reports.append(GoalError(goal.bone, goal.kind, pos_err, rot_err, reached))
        keys.append(KeyReport(key.frame, tuple(reports)))
    plants = []
    for plant, act in zip(resolved.edit.plants, resolved.plants, strict=True):
        b = skeleton.index(plant.bone)
        point = fk.end_world[act.hold_row, b]
        span = slice(act.span[0], act.span[1] + 1)
        drift = float(np.linalg.norm(after.end_world[span, b] - point, axis=1).max())
        before = float(np.linalg.norm(fk.end_world[act.span[0]:act.span[1] + 1, b] - point,
                                      axis=1).max())
        plants.append(PlantReport(plant.bone, (plant.first, plant.last), drift, before))
    smooth = smoothness(clip.original, values, skeleton)
    return Derived(values, solved, tuple(keys), tuple(plants), seconds, structures,
                   resolved.notes, smooth.max_step_change_deg, smooth.limit_breaks, after,
                   smooth.max_step_growth_deg, cpu_seconds)


def _angle_deg(rotation: np.ndarray) -> float:
    return float(np.degrees(np.linalg.norm(rotation_log(rotation))))


class Smoothness(NamedTuple):
    """How the edit changed the clip's frame-to-frame steps (rotation DOFs, degrees; steps
    unwrapped: an angle going from 179.9 to -179.9 degrees steps 0.2).

    Attributes:
        max_step_change_deg: largest |edited step - original step|.
        max_step_growth_deg: largest |edited step| - |original step|: how much larger than
            the captured one a step became (a pop; the bound is `SMOOTHNESS_BOUND_DEG`).
            Smoothing a captured jitter makes steps smaller, not larger.
        limit_breaks: rows where a DOF leaves a joint limit the original keeps there.
    """

    max_step_change_deg: float
    max_step_growth_deg: float
    limit_breaks: np.ndarray


def smoothness(original: np.ndarray, values: np.ndarray, skeleton) -> Smoothness:
    """The step changes and limit breaks of `values` against `original` (see `Smoothness`)."""
    rotation = skeleton.rotation_mask()
    if original.shape[0] > 1 and rotation.any():
        edited = _wrapped(np.diff(values[:, rotation], axis=0))
        captured = _wrapped(np.diff(original[:, rotation], axis=0))
        change = float(np.degrees(np.abs(_wrapped(edited - captured)).max()))
        growth = float(np.degrees(max((np.abs(edited) - np.abs(captured)).max(), 0.0)))
    else:
        change = growth = 0.0
    limits = skeleton.limits()
    tolerance = 1e-9
    kept = (original >= limits[:, 0] - tolerance) & (original <= limits[:, 1] + tolerance)
    inside = (values >= limits[:, 0] - tolerance) & (values <= limits[:, 1] + tolerance)
    breaks = np.nonzero(np.any(kept & ~inside, axis=1))[0]
    return Smoothness(change, growth, breaks)


def _wrapped(angles_rad: np.ndarray) -> np.ndarray:
    """Angles mapped to [-pi, pi)."""
    return (angles_rad + np.pi) % (2.0 * np.pi) - np.pi


def activity_rows(resolved: Resolved) -> np.ndarray:
    """All rows some key or plant acts on."""
    parts: list[Activity] = list(resolved.keys) + list(resolved.plants)
    if not parts:
        return np.zeros(0, dtype=int)
    return np.unique(np.concatenate([a.rows for a in parts]))
