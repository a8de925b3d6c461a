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
budget. `solve` then tries a stalled frame once more from mid-range (kept only if better);
`Stepper` never does, so the viewer's pose never jumps and a frame never runs more iterations
than it was given. Limits are widened to the start values: a DOF that starts outside its range
may come back in, never go further out (`ikviewer.ik.limits.clamp_into_limits` moves a pose
inside when that is wanted).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ikviewer.errors import GoalError, PoseError, UsageError
from ikviewer.ik.goals import PinGoal, PinMode
from ikviewer.ik.goals.base import HUGE, check_point, check_rotation
from ikviewer.ik.goals.orientation import orientation_jacobian, orientation_residual
from ikviewer.ik.goals.position import position_jacobian
from ikviewer.ik.goals.posture import PostureReference
from ikviewer.ik.methods import make_method
from ikviewer.ik.methods.base import Geometry, StackedSystem
from ikviewer.ik.params import GoalParams
from ikviewer.ik.problem import Problem
from ikviewer.ik.reduced import Frames
from ikviewer.ik.results import BatchResult, GoalReport, IKState, SolveResult
from ikviewer.kinematics.rotations import matrix_to_euler_batch

_SETTLED_RAD = 1e-4  # with a posture, a frame whose goals are reached settles below this step
_SETTLED_TRUST = 1.0 / 64  # ... or when six refusals in a row have shortened its steps so


class _Eval(NamedTuple):
    """Values and what they give, for L live frames."""

    x_sub: np.ndarray  # (L, n_sub)
    frames: Frames
    position_error: np.ndarray  # (L, mp, 3) target - tip
    rotation_error: np.ndarray  # (L, mo, 3) log(R_goal G^T)
    total: np.ndarray  # (L,) weighted total error
    reached: np.ndarray  # (L,) bool


class _Live:
    """The frames still iterating and everything per frame they need (compacted on exit)."""

    def __init__(self, frame_index: np.ndarray, ev: _Eval, position_target: np.ndarray,
                 rotation_target: np.ndarray, weights: np.ndarray, lower: np.ndarray,
                 upper: np.ndarray, reference: np.ndarray, window: int) -> None:
        count = frame_index.size
        self.frame_index = frame_index
        self.ev = ev
        self.position_target = position_target
        self.rotation_target = rotation_target
        self.weights = weights
        self.lower, self.upper = lower, upper
        self.reference = reference
        self.trust = np.ones(count)
        self.recent = np.full((count, window), np.inf)
        self.best_before = np.full(count, np.inf)
        self.count = 0  # iterations recorded (the same for every live frame)
        self.iterations = np.zeros(count, dtype=int)
        self.settled = np.zeros(count, dtype=bool)

    def keep(self, mask: np.ndarray) -> None:
        """Drop the frames where `mask` is False."""
        ev = self.ev
        frames = Frames(ev.frames.rotation[mask], ev.frames.start[mask], ev.frames.tip[mask])
        self.ev = _Eval(ev.x_sub[mask], frames, ev.position_error[mask],
                        ev.rotation_error[mask], ev.total[mask], ev.reached[mask])
        for name in ("frame_index", "position_target", "rotation_target", "weights", "lower",
                     "upper", "reference", "trust", "recent", "best_before",
                     "iterations", "settled"):
            setattr(self, name, getattr(self, name)[mask])


class _Probe:
    """A live state seen at other values (for the posture's goal corrections)."""

    def __init__(self, live: _Live, ev: _Eval) -> None:
        self.ev = ev
        self.lower, self.upper = live.lower, live.upper
        self.reference, self.weights = live.reference, live.weights
        self.position_target = live.position_target
        self.rotation_target = live.rotation_target


def _merge(take: np.ndarray, new: _Eval, old: _Eval) -> _Eval:
    """Per frame, `new` where `take` (L,) else `old`."""
    frames = Frames(*(np.where(take.reshape(-1, *([1] * (a.ndim - 1))), a, b)
                      for a, b in zip(new.frames, old.frames, strict=True)))
    return _Eval(np.where(take[:, None], new.x_sub, old.x_sub), frames,
                 np.where(take[:, None, None], new.position_error, old.position_error),
                 np.where(take[:, None, None], new.rotation_error, old.rotation_error),
                 np.where(take, new.total, old.total), np.where(take, new.reached, old.reached))


class _Outcome(NamedTuple):
    """Per-frame outcome of a run (full F arrays)."""

    x_sub: np.ndarray
    ev_total: np.ndarray
    iterations: np.ndarray
    state: np.ndarray  # object array of IKState
    errors: list[np.ndarray]  # per iteration, (F,) totals (nan where a frame was done)


class _Engine:
    """Everything fixed for one problem and one set of params."""

    def __init__(self, problem: Problem, params: GoalParams) -> None:
        if not isinstance(params, GoalParams):
            raise UsageError(f"params must be a GoalParams, got {type(params).__name__}")
        self.problem = problem
        self.params = params
        self.method = make_method(params.method)
        model = problem.model
        self.model = model
        goals = problem.goals
        self.position_goals = np.array([i for i, g in enumerate(goals) if g.has_position],
                                       dtype=int)
        self.rotation_goals = np.array([i for i, g in enumerate(goals) if g.has_orientation],
                                       dtype=int)
        goal_reduced = np.array([model.reduced_index[int(b)] for b in problem.goal_bones])
        self.position_bones = goal_reduced[self.position_goals]
        self.rotation_bones = goal_reduced[self.rotation_goals]
        self.anchor = _find_anchor(problem)
        variables = np.arange(model.moving.size)
        depends = problem.depends.astype(float)
        row_weight = np.ones(len(goals))
        if self.anchor is not None:
            variables = np.nonzero(model.dof_bone != 0)[0]
            depends = depends - depends[self.anchor]  # see _find_anchor
            row_weight[self.anchor] = 0.0  # held exactly, no rows
            self._setup_anchor()
        depends = depends[:, variables]
        self.row_weight = row_weight
        self.position_depends = depends[self.position_goals]
        self.rotation_depends = depends[self.rotation_goals]
        mp, mo = self.position_goals.size, self.rotation_goals.size
        self.blocks = tuple(slice(3 * i, 3 * i + 3) for i in range(mp + mo))
        self.moving = model.moving[variables]
        self.is_rotation = model.is_rotation[variables]
        self.dof_bone = model.dof_bone[variables]
        self.variables = variables
        self.lower, self.upper = problem.lower[variables], problem.upper[variables]
        self.cap = math.radians(params.max_angle_step_deg)
        self.use_limits = params.use_limits and bool(
            np.isfinite(self.lower).any() or np.isfinite(self.upper).any())
        stiffness = problem.stiffness[variables]
        posture_dofs = problem.posture_dofs[variables]
        self.column_scale = None if np.all(stiffness == 1.0) else 1.0 / np.sqrt(stiffness)
        self.posture = problem.posture if problem.posture is not None and \
            problem.posture.weight > 0.0 and posture_dofs.any() else None
        if self.posture is not None:
            self.posture_gain = self.posture.weight * stiffness * posture_dofs
            self.posture_full = np.minimum(1.0, stiffness) * posture_dofs
        self.epsilon = params.epsilon
        self.angle_epsilon = math.radians(params.angle_epsilon_deg)
        rotation_slot = {int(g): k for k, g in enumerate(self.rotation_goals)}
        self.partner = np.array([rotation_slot.get(int(g), -1) for g in self.position_goals],
                                dtype=int)
        self.ccd_order = [self._sweep_order(row) for row in
                          (*self.position_depends, *self.rotation_depends)]

    def _sweep_order(self, signs: np.ndarray) -> np.ndarray:
        """CCD's visiting order for one goal: the DOFs that move it, from the goal inwards
        (distal bone first, a bone's last product factor first), then those that move the
        rest of the body about the anchor, from the anchor's far side towards it."""
        slot = self.problem.model.dof_slot[self.variables]
        plus = [j for j in np.nonzero(signs > 0)[0]]
        minus = [j for j in np.nonzero(signs < 0)[0]]
        plus.sort(key=lambda j: (-self.dof_bone[j], -slot[j]))
        minus.sort(key=lambda j: (self.dof_bone[j], slot[j]))
        return np.array(plus + minus, dtype=int)

    def _setup_anchor(self) -> None:
        sub = self.model.sub
        root = sub.bones[0]
        base = int(sub.dof_start[0])
        order = root.rotation_order
        self._root_rotation = np.zeros(3, dtype=int)
        self._root_translation = np.zeros(3, dtype=int)
        for k, dof in enumerate(root.dofs):
            if dof.is_rotation:
                self._root_rotation[order.index("xyz"[dof.axis])] = base + k
            else:
                self._root_translation[dof.axis] = base + k
        self._root_order = order
        self._root_axis = root.axis_rotation
        self._root_offset = root.offset
        anchor_bone = self.problem.model.reduced_index[int(self.problem.goal_bones[self.anchor])]
        self._anchor_bone = anchor_bone
        self._anchor_tail = sub.bones[anchor_bone].tail
        self._anchor_position_slot = int(np.nonzero(self.position_goals == self.anchor)[0][0])
        self._anchor_rotation_slot = int(np.nonzero(self.rotation_goals == self.anchor)[0][0])

    def _derive_root(self, x_sub: np.ndarray, position_target: np.ndarray,
                     rotation_target: np.ndarray) -> Frames:
        """Set the root's DOFs in `x_sub` (in place) so the anchor's frame is its target's;
        return the frames there."""
        frames = self.model.frames(x_sub)
        a = self._anchor_bone
        held_rotation = rotation_target[:, self._anchor_rotation_slot]
        held_start = position_target[:, self._anchor_position_slot] - held_rotation @ \
            self._anchor_tail
        g_anchor, g_root = frames.rotation[:, a], frames.rotation[:, 0]
        turn = np.matmul(held_rotation, np.swapaxes(g_anchor, -1, -2))
        rotation_root = np.matmul(turn, g_root)
        start_root = held_start + np.matmul(turn, (frames.start[:, 0] - frames.start[:, a])
                                            [..., None])[..., 0]
        axis = self._root_axis
        angles = matrix_to_euler_batch(axis.T @ rotation_root @ axis, self._root_order)
        previous = x_sub[:, self._root_rotation]
        angles += 2.0 * np.pi * np.round((previous - angles) / (2.0 * np.pi))
        x_sub[:, self._root_rotation] = angles
        x_sub[:, self._root_translation] = start_root - self._root_offset
        return self.model.frames(x_sub)

    # --- evaluation -----------------------------------------------------------------------

    def evaluate(self, x_sub: np.ndarray, position_target: np.ndarray,
                 rotation_target: np.ndarray, weights: np.ndarray,
                 derive: bool = True, frames: Frames | None = None) -> _Eval:
        """FK at (L, n_sub) values and the goals' residuals there. With an anchor (and
        `derive`), the root's DOFs in `x_sub` are first re-derived in place. `frames`: FK
        of `x_sub` already computed (then nothing is re-derived)."""
        if frames is not None:
            pass
        elif self.anchor is not None and derive:
            frames = self._derive_root(x_sub, position_target, rotation_target)
        else:
            frames = self.model.frames(x_sub)
        position_error = position_target - frames.tip[:, self.position_bones]
        if self.rotation_goals.size:
            rotation_error = orientation_residual(rotation_target,
                                                  frames.rotation[:, self.rotation_bones])
        else:
            rotation_error = np.zeros((x_sub.shape[0], 0, 3))
        total, reached = self._score(position_error, rotation_error, weights)
        return _Eval(x_sub, frames, position_error, rotation_error, total, reached)

    def _score(self, position_error: np.ndarray, rotation_error: np.ndarray,
               weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        distance_sq = np.add.reduce(position_error * position_error, axis=-1)
        w_pos = weights[:, self.position_goals]
        total_sq = np.add.reduce(w_pos * w_pos * distance_sq, axis=-1)
        ok = ((distance_sq <= self.epsilon * self.epsilon) | (w_pos <= 0.0)).all(axis=-1)
        if self.rotation_goals.size:
            angle_sq = np.add.reduce(rotation_error * rotation_error, axis=-1)
            w_rot = weights[:, self.rotation_goals] * self.problem.orientation_scale
            total_sq += np.add.reduce(w_rot * w_rot * angle_sq, axis=-1)
            ok &= ((angle_sq <= self.angle_epsilon * self.angle_epsilon)
                   | (w_rot <= 0.0)).all(axis=-1)
        return np.sqrt(total_sq), ok

    def system(self, live: _Live) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(J (L, k, n), e (L, k), axes (L, n, 3)) weighted, at the live values."""
        ev = live.ev
        axes = self.model.axes(ev.x_sub, ev.frames)[:, self.variables]
        pivots = ev.frames.start[:, self.dof_bone]
        count, n = axes.shape[0], axes.shape[1]
        parts_j, parts_e = [], []
        w_pos = live.weights[:, self.position_goals] * self.row_weight[self.position_goals]
        if self.position_goals.size:
            tips = ev.frames.tip[:, self.position_bones]
            jac = position_jacobian(axes, pivots, tips, self.position_depends, self.is_rotation)
            parts_j.append((jac * w_pos[..., None, None]).reshape(count, -1, n))
            parts_e.append((ev.position_error * w_pos[..., None]).reshape(count, -1))
        if self.rotation_goals.size:
            w_rot = live.weights[:, self.rotation_goals] * (
                self.problem.orientation_scale * self.row_weight[self.rotation_goals])
            jac = orientation_jacobian(axes, ev.rotation_error, self.rotation_depends,
                                       self.is_rotation)
            parts_j.append((jac * w_rot[..., None, None]).reshape(count, -1, n))
            parts_e.append((ev.rotation_error * w_rot[..., None]).reshape(count, -1))
        jacobian = parts_j[0] if len(parts_j) == 1 else np.concatenate(parts_j, axis=1)
        error = parts_e[0] if len(parts_e) == 1 else np.concatenate(parts_e, axis=1)
        return jacobian, error, axes

    # --- one iteration ----------------------------------------------------------------------

    def _solve(self, jacobian: np.ndarray, error: np.ndarray,
               free: np.ndarray | None = None) -> np.ndarray:
        """The method's update with only `free` (L, n) DOFs moving (None: all)."""
        if free is not None:
            jacobian = jacobian * free[:, None, :]
        if self.column_scale is not None:
            jacobian = jacobian * self.column_scale
        delta = self.method.update(StackedSystem(jacobian, error, self.problem.length_scale,
                                                 self.blocks), self.params)
        return delta if self.column_scale is None else delta * self.column_scale

    def _capped(self, delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        turns = np.abs(delta[:, self.is_rotation])
        largest = turns.max(axis=1) if turns.shape[1] else np.zeros(delta.shape[0])
        scale = np.where(largest > self.cap, self.cap / np.maximum(largest, 1e-300), 1.0)
        return delta * scale[:, None], scale

    def _null_space(self, jacobian: np.ndarray, vector: np.ndarray,
                    free: np.ndarray | None) -> np.ndarray:
        """(L, n) `vector` minus its part that would change the goal rows (damped)."""
        if free is not None:
            jacobian = jacobian * free[:, None, :]
            vector = vector * free
        normal = np.matmul(jacobian, np.swapaxes(jacobian, -1, -2))
        k = normal.shape[-1]
        normal[:, np.arange(k), np.arange(k)] += (1e-6 * self.problem.length_scale) ** 2 + 1e-300
        moved = np.matmul(jacobian, vector[..., None])
        try:
            weights = np.linalg.solve(normal, moved)
        except np.linalg.LinAlgError:
            weights = np.matmul(np.linalg.pinv(normal, hermitian=True), moved)
        return vector - np.matmul(np.swapaxes(jacobian, -1, -2), weights)[..., 0]

    def propose(self, live: _Live, posture: bool = True) -> np.ndarray:
        """(L, n) the next values of the moving DOFs (finite; where not, no move)."""
        x = live.ev.x_sub[:, self.moving]
        jacobian, error, axes = self.system(live)
        lower, upper = live.lower, live.upper
        if self.method.clamps_each_dof:
            return self._ccd_proposal(live, x, jacobian, error, axes)
        update = self._solve(jacobian, error)
        pull = None
        if self.posture is not None and posture:
            # The posture pulls while the goals are far (it shapes the path) and once they
            # are reached (it settles the pose); not in between, where its second-order
            # effect would slow the goals' final, fast convergence. Once reached, the pull
            # is the whole way (a Gauss-Newton step of "closest to the reference" in the
            # goals' null space), shortened by the trust factor (see `advance`).
            reached = live.ev.reached
            pulling = (live.ev.total > 10.0 * self.epsilon) | reached
            if pulling.any():
                gain = np.where(reached[:, None], self.posture_full, self.posture_gain)
                pull = gain * (live.reference - x) * pulling[:, None]
        free = None
        if self.use_limits:
            wanted = update if pull is None else update + pull
            stay = ((x <= lower) & (wanted <= 0.0)) | ((x >= upper) & (wanted >= 0.0))
            if stay.any():
                free = ~stay
                rows = _rows(stay)
                if rows is None:
                    update = self._solve(jacobian, error, free)
                else:
                    update[rows] = self._solve(jacobian[rows], error[rows], free[rows])
        if pull is not None:
            shaped = self._null_space(jacobian, pull, free)
            if self.use_limits:  # DOFs the posture move would push past a limit sit it out
                ahead = x + update + shaped
                out = (ahead < lower) | (ahead > upper)
                if out.any():
                    free = ~out if free is None else (free & ~out)
                    update = self._solve(jacobian, error, free)
                    shaped = self._null_space(jacobian, pull, free)
            update = update + shaped
        step, scale = self._capped(update)
        moved = x + step
        if self.use_limits:
            over = (moved < lower) | (moved > upper)
            if over.any():
                rows = _rows(over)
                if rows is None:
                    moved = self._resolve_over(x, moved, over, scale, jacobian, error, lower,
                                               upper, free)
                else:
                    moved[rows] = self._resolve_over(
                        x[rows], moved[rows], over[rows], scale[rows], jacobian[rows],
                        error[rows], lower[rows], upper[rows],
                        None if free is None else free[rows])
        if not np.isfinite(np.add.reduce(moved, axis=None)):
            bad = ~np.isfinite(moved).all(axis=1)
            moved[bad] = x[bad]
        return moved

    def _resolve_over(self, x: np.ndarray, moved: np.ndarray, over: np.ndarray,
                      scale: np.ndarray, jacobian: np.ndarray, error: np.ndarray,
                      lower: np.ndarray, upper: np.ndarray, free: np.ndarray | None
                      ) -> np.ndarray:
        """Clamp the DOFs the step carries past a limit and let the others re-solve once for
        what they could not do (further overshoots are clamped too, and pinned next time)."""
        delta = (np.clip(moved, lower, upper) - x) * over
        still = ~over if free is None else (free & ~over)
        goal = error * scale[:, None] - np.matmul(jacobian, delta[..., None])[..., 0]
        again, _ = self._capped(self._solve(jacobian, goal, still))
        return np.clip(x + delta + again * still, lower, upper)

    def _ccd_proposal(self, live: _Live, x: np.ndarray, jacobian: np.ndarray,
                      error: np.ndarray, axes: np.ndarray) -> np.ndarray:
        ev = live.ev
        cap = np.where(self.is_rotation, self.cap, np.inf)
        low, high = np.maximum(live.lower - x, -cap), np.minimum(live.upper - x, cap)
        if not self.use_limits:
            low, high = np.broadcast_to(-cap, x.shape), np.broadcast_to(cap, x.shape)
        weights = np.concatenate([live.weights[:, self.position_goals],
                                  live.weights[:, self.rotation_goals]], axis=1)
        weights = weights * np.concatenate([self.row_weight[self.position_goals],
                                            self.row_weight[self.rotation_goals]])
        geometry = Geometry(
            axes=axes, pivots=ev.frames.start[:, self.dof_bone],
            is_rotation=self.is_rotation, tips=ev.frames.tip[:, self.position_bones],
            targets=live.position_target, position_depends=self.position_depends,
            rotation_error=ev.rotation_error, rotation_depends=self.rotation_depends,
            weights=weights, delta_low=low, delta_high=high, order=self.ccd_order,
            partner=self.partner, orientation_scale=self.problem.orientation_scale)
        delta = self.method.update(StackedSystem(jacobian, error, self.problem.length_scale,
                                                 self.blocks, geometry), self.params)
        moved = x + delta
        if self.use_limits:
            moved = np.clip(moved, live.lower, live.upper)
        bad = ~np.isfinite(moved).all(axis=1)
        if bad.any():
            moved[bad] = x[bad]
        return moved

    def advance(self, live: _Live) -> None:
        """One iteration of every live frame, in place (see the module docstring)."""
        ev = live.ev
        x = ev.x_sub[:, self.moving]
        proposal = self.propose(live)
        trust = live.trust[:, None]
        candidate = ev.x_sub.copy()
        candidate[:, self.moving] = x + trust * (proposal - x)
        new = self.evaluate(candidate, live.position_target, live.rotation_target,
                            live.weights)
        accept = new.total <= ev.total * (1.0 + 1e-12)
        if self.posture is not None and ev.reached.any():
            # Once reached, each iteration is a posture move in the goals' null space, then
            # up to two goal-only corrections of its second-order effect (Newton steps); it
            # is taken when every goal is reached again and the pose is closer to the
            # reference. A refused one shortens the next (trust); the frame has settled when
            # a taken one barely moves or six refusals in a row have made it tiny.
            refining = ev.reached
            for _ in range(2):
                rows = refining & ~new.reached
                if not rows.any():
                    break
                corrected = new.x_sub.copy()
                corrected[:, self.moving] = self.propose(_Probe(live, new), posture=False)
                again = self.evaluate(corrected, live.position_target, live.rotation_target,
                                      live.weights)
                new = _merge(rows & (again.total <= new.total), again, new)
            moved = new.x_sub[:, self.moving]
            closer = self._posture_cost(live.reference, moved) < \
                self._posture_cost(live.reference, x)
            accept = np.where(refining, new.reached & closer, accept)
            step_size = np.max(np.abs(moved - x), axis=1, initial=0.0)
            live.settled = refining & ((accept & (step_size <= _SETTLED_RAD))
                                       | (~accept & (live.trust < _SETTLED_TRUST)))
        if accept.all():
            live.ev = new
        elif accept.any():
            live.ev = _merge(accept, new, ev)
        live.trust = np.where(accept, np.minimum(1.0, 2.0 * live.trust), 0.5 * live.trust)
        live.iterations += 1

    def _posture_cost(self, reference: np.ndarray, x: np.ndarray) -> np.ndarray:
        """(L,) the posture's squared, stiffness-weighted distance from the reference."""
        gap = (reference - x) * self.posture_full
        return np.add.reduce(gap * gap, axis=1)

    def stalled(self, live: _Live) -> np.ndarray:
        """Record the live totals; (L,) bool where progress over the window is too small.

        Every live frame has done the same number of iterations (frames only leave), so the
        history is a ring of the last `window` totals per frame and one counter."""
        window = self.params.stall_window
        slot = live.count % window
        if live.count >= window:  # the value leaving the window joins "before"
            np.minimum(live.best_before, live.recent[:, slot], out=live.best_before)
        live.recent[:, slot] = live.ev.total
        live.count += 1
        if live.count <= window:
            return np.zeros(live.recent.shape[0], dtype=bool)
        recent = live.recent.min(axis=1)
        return live.best_before - recent <= self.params.needed_progress * recent

    def done(self, live: _Live) -> np.ndarray:
        """(L,) bool: every goal reached (and, with a posture, settled)."""
        if self.posture is None:
            return live.ev.reached
        return live.ev.reached & live.settled


def _rows(mask: np.ndarray) -> np.ndarray | None:
    """The rows of an (L, n) mask with any True, or None when that is every row."""
    rows = mask.any(axis=1)
    return None if rows.all() else rows


def _find_anchor(problem: Problem) -> int | None:
    """The goal whose bone the root is re-derived to hold exactly, or None.

    The first pose pin, when the root moves with all six DOFs: after every update of the
    other DOFs the root's position and rotation are set so that the pinned bone's world
    frame is exactly where it started (the planted foot of a through chain). A DOF on the
    anchor's path then turns the rest of the body about its joint the opposite way, and one
    on the path of both the anchor and a goal moves neither: the goal's Jacobian column is
    ``(d_goal - d_anchor)`` times the usual one (``d``: 1 on the path, 0 off it).
    """
    skeleton = problem.skeleton
    root = skeleton.root
    root_values = set(range(int(skeleton.dof_start[0]), int(skeleton.dof_start[1])))
    if len(root.dofs) != 6 or not root_values <= {int(v) for v in problem.moving_dofs}:
        return None
    for i, goal in enumerate(problem.goals):
        if isinstance(goal, PinGoal) and goal.mode is PinMode.POSE and problem.goal_bones[i]:
            return i
    return None


class _Targets(NamedTuple):
    position: np.ndarray  # (F, mp, 3)
    rotation: np.ndarray  # (F, mo, 3, 3)
    weights: np.ndarray  # (F, m)


def _check_values(values: np.ndarray, n_dofs: int) -> np.ndarray:
    out = np.array(values, dtype=float)
    if out.ndim == 1:
        out = out[None]
    if out.ndim != 2 or out.shape[1] != n_dofs:
        raise PoseError(f"expected values of shape (frames, {n_dofs}), got {np.shape(values)}")
    if not np.isfinite(out).all():
        raise PoseError("the start values contain NaN or infinite values")
    return out


def _resolve_targets(engine: _Engine, start: Frames, count: int, targets: Sequence | None,
                     weights: np.ndarray | None) -> _Targets:
    """Per-frame targets: the goals' own, the overrides, the pins' from the start frames."""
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
    goal_weights = np.array([g.weight for g in goals], dtype=float)
    if weights is None:
        scaled = np.broadcast_to(goal_weights, (count, len(goals))).copy()
    else:
        w = np.asarray(weights, dtype=float)
        if w.shape != (count, len(goals)) or not np.isfinite(w).all() or (w < 0).any():
            raise GoalError(f"weights: expected finite values >= 0 of shape "
                            f"{(count, len(goals))}, got shape {w.shape}")
        scaled = w * goal_weights
    return _Targets(position, rotation, scaled)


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

    def __init__(self, engine: _Engine, x_sub: np.ndarray, targets: _Targets,
                 reference: np.ndarray, frames: Frames | None = None) -> None:
        self.engine = engine
        count = x_sub.shape[0]
        ev = engine.evaluate(x_sub.copy(), targets.position, targets.rotation, targets.weights,
                             frames=frames)
        # (with an anchor the evaluation re-derived the root, equal to rounding: keep the
        # values exactly as given until a step is taken)
        ev = ev._replace(x_sub=x_sub.copy())
        x = x_sub[:, engine.moving]
        lower = np.minimum(engine.lower, x) if engine.use_limits else \
            np.full_like(x, -np.inf)
        upper = np.maximum(engine.upper, x) if engine.use_limits else np.full_like(x, np.inf)
        self.live = _Live(np.arange(count), ev, targets.position, targets.rotation,
                          targets.weights, lower, upper, reference,
                          engine.params.stall_window)
        self.x_sub = x_sub.copy()
        self.total = ev.total.copy()
        self.reached = ev.reached.copy()
        self.iterations = np.zeros(count, dtype=int)
        self.distance = np.zeros((count, engine.position_goals.size))
        self.tips = np.zeros((count, engine.position_goals.size, 3))  # the goals' tips
        self.angle = np.zeros((count, engine.rotation_goals.size))
        self.state = np.empty(count, dtype=object)  # (np.full mangles str enums)
        self.state[:] = IKState.MOVING
        self.errors: list[np.ndarray] = []
        engine.stalled(self.live)  # the start counts as the first entry of the history
        first = ev.reached
        self.state[first] = IKState.CONVERGED
        self._retire(first)

    def _retire(self, mask: np.ndarray) -> None:
        live = self.live
        if not mask.any():
            return
        where = live.frame_index[mask]
        self._store(where, live.ev, live.iterations, mask)
        live.keep(~mask)

    def _store(self, where: np.ndarray, ev: _Eval, iterations: np.ndarray,
               mask: np.ndarray | slice) -> None:
        self.x_sub[where] = ev.x_sub[mask]
        self.total[where] = ev.total[mask]
        self.reached[where] = ev.reached[mask]
        self.iterations[where] = iterations[mask]
        self.distance[where] = np.sqrt(np.add.reduce(ev.position_error[mask] ** 2, axis=-1))
        self.tips[where] = ev.frames.tip[mask][:, self.engine.position_bones]
        self.angle[where] = np.sqrt(np.add.reduce(ev.rotation_error[mask] ** 2, axis=-1))

    def run(self, n_iterations: int) -> None:
        """Up to `n_iterations` more iterations of every live frame."""
        engine, live = self.engine, self.live
        count = self.x_sub.shape[0]
        for _ in range(n_iterations):
            if live.frame_index.size == 0:
                break
            engine.advance(live)
            stalled = engine.stalled(live)
            log = np.full(count, np.nan)
            log[live.frame_index] = live.ev.total
            self.errors.append(log)
            done = engine.done(live)
            stalled &= ~live.ev.reached
            self.state[live.frame_index[done]] = IKState.CONVERGED
            self.state[live.frame_index[stalled]] = IKState.UNREACHABLE
            self._retire(done | stalled)
            live = self.live
        self.flush()

    def flush(self) -> None:
        """Copy the live frames' current values into the outcome arrays (they stay live)."""
        live = self.live
        self._store(live.frame_index, live.ev, live.iterations, slice(None))


def _reference(engine: _Engine, x_sub: np.ndarray) -> np.ndarray:
    posture = engine.problem.posture
    if posture is not None and posture.reference is PostureReference.START:
        return x_sub[:, engine.moving].copy()
    return np.zeros((x_sub.shape[0], engine.moving.size))


def _restart(engine: _Engine, run: _Run, targets: _Targets, rows: np.ndarray) -> None:
    """Once, from mid-range (limited DOFs) or nudged (free ones), for stalled frames."""
    lower, upper = engine.lower, engine.upper
    limited = np.isfinite(lower) & np.isfinite(upper) & engine.use_limits
    middle = 0.5 * (np.where(limited, lower, 0.0) + np.where(limited, upper, 0.0))
    nudge = np.random.default_rng(engine.moving.size).uniform(-0.25, 0.25, engine.moving.size)
    nudge = np.where(engine.is_rotation, nudge, 0.0)
    x_sub = run.x_sub[rows].copy()
    x = x_sub[:, engine.moving]
    x_sub[:, engine.moving] = np.where(limited, middle, x + nudge)
    sub_targets = _Targets(targets.position[rows], targets.rotation[rows], targets.weights[rows])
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
    run.iterations[where] += fresh.iterations[better]
    run.iterations[rows[~better]] += 0


def _reports(engine: _Engine, run: _Run) -> tuple[np.ndarray, ...]:
    """(F, m) position errors and (F, m) angle errors (deg), nan where a goal has none."""
    count, m = run.x_sub.shape[0], len(engine.problem.goals)
    position = np.full((count, m), np.nan)
    angle = np.full((count, m), np.nan)
    position[:, engine.position_goals] = run.distance
    angle[:, engine.rotation_goals] = np.degrees(run.angle)
    return position, angle


def _goal_reports(engine: _Engine, position: np.ndarray, angle: np.ndarray,
                  weights: np.ndarray) -> tuple[GoalReport, ...]:
    out = []
    epsilon, angle_epsilon = engine.params.epsilon, engine.params.angle_epsilon_deg
    for i, goal in enumerate(engine.problem.goals):
        p = None if math.isnan(position[i]) else float(position[i])
        a = None if math.isnan(angle[i]) else float(angle[i])
        ok = weights[i] <= 0.0 or ((p is None or p <= epsilon) and
                                   (a is None or a <= angle_epsilon))
        out.append(GoalReport(goal.bone, goal.kind, p, a, bool(ok)))
    return tuple(out)


def _full_values(engine: _Engine, values: np.ndarray, x_sub: np.ndarray) -> np.ndarray:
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
    engine = _Engine(problem, params)
    full = _check_values(values, problem.skeleton.n_dofs)
    x_sub = engine.model.sub_values(full)
    start = engine.model.frames(x_sub)
    resolved = _resolve_targets(engine, start, x_sub.shape[0], targets, weights)
    run = _Run(engine, x_sub, resolved, _reference(engine, x_sub), frames=start)
    run.run(params.max_iterations)
    stalled = np.nonzero(run.state == IKState.UNREACHABLE)[0]
    if params.restart_on_stall and stalled.size:
        _restart(engine, run, resolved, stalled)
    position, angle = _reports(engine, run)
    return BatchResult(
        values=_full_values(engine, full, run.x_sub), reached=run.reached.copy(),
        states=np.array([s.value for s in run.state]), iterations=run.iterations.copy(),
        position_error=position, orientation_error_deg=angle,
        seconds=time.perf_counter() - began)


def solve(problem: Problem, values: np.ndarray, params: GoalParams | None = None
          ) -> SolveResult:
    """Solve one pose: iterate until every goal is reached, the solve stalls, or the
    iteration budget is used; after a stall, try once from mid-range (kept if better).

    Args:
        problem: the problem.
        values: (n_dofs,) start values (radians, file units); not mutated.
        params: parameters (defaults when None).
    """
    stepper = Stepper(problem, params)
    return stepper.iterate(values, stepper.params.max_iterations, restart=True)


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
        self._engine = _Engine(problem, self.params)
        self._targets: list = [None] * len(problem.goals)
        self._run: _Run | None = None
        self._resolved: _Targets | None = None
        self._last: np.ndarray | None = None
        self._idle: SolveResult | None = None  # the answer of a call that can do nothing

    def reset(self) -> None:
        """Forget the warm state."""
        self._run = None
        self._last = None
        self._idle = None

    def retarget(self, goal_index: int, target_world: np.ndarray | None = None,
                 rotation_world: np.ndarray | None = None) -> None:
        """Move goal `goal_index`'s target (position and/or rotation), keeping warm state."""
        goal = self.problem.goals[goal_index]
        if isinstance(goal, PinGoal):
            raise GoalError(f"goal {goal_index} is a pin: it holds its start, no target")
        where = f"goal {goal_index}"
        point = None if target_world is None else check_point(target_world, where)
        rotation = None if rotation_world is None else check_rotation(rotation_world, where)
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
        if run is None or resolved is None:
            return
        engine = self._engine
        moved_far = False
        if point is not None:
            slot = int(np.nonzero(engine.position_goals == goal_index)[0][0])
            moved_far |= float(np.linalg.norm(resolved.position[0, slot] - point)) > \
                self.params.epsilon
            resolved.position[0, slot] = point
        if rotation is not None:
            slot = int(np.nonzero(engine.rotation_goals == goal_index)[0][0])
            resolved.rotation[0, slot] = rotation
            moved_far = True
        self._restart_history(moved_far)

    def _restart_history(self, moved_far: bool) -> None:
        run, resolved = self._run, self._resolved
        assert run is not None and resolved is not None
        self._idle = None
        finished = run.live.frame_index.size == 0
        if not moved_far and finished:
            return  # a stall (or convergence) stands until the target moves beyond epsilon
        x_sub = run.x_sub.copy()
        if not finished:
            x_sub[run.live.frame_index] = run.live.ev.x_sub
        fresh = _Run(self._engine, x_sub, resolved, run.live.reference if not finished
                     else _reference(self._engine, x_sub))
        if not moved_far and fresh.live.frame_index.size:
            fresh.live.trust = run.live.trust  # the same run, residuals re-evaluated
            fresh.live.recent = run.live.recent
            fresh.live.best_before = run.live.best_before
            fresh.live.count = run.live.count
        self._run = fresh

    def iterate(self, values: np.ndarray, n_iterations: int, *,
                restart: bool = False) -> SolveResult:
        """At most `n_iterations` iterations from `values` (warm if they are the last result).

        Args:
            values: (n_dofs,) pose; not mutated.
            n_iterations: iterations allowed (>= 0).
            restart: after a stall, try once from mid-range (`solve` does; the viewer not).
        """
        began = time.perf_counter()
        if isinstance(n_iterations, bool) or not isinstance(n_iterations, (int, np.integer)) \
                or n_iterations < 0:
            raise UsageError(f"n_iterations must be an integer >= 0, got {n_iterations!r}")
        last = self._last
        warm = last is not None and self._run is not None and (
            values is last or np.array_equal(values, last))
        engine = self._engine
        if not warm:
            full = _check_values(values, self.problem.skeleton.n_dofs)
            x_sub = engine.model.sub_values(full)
            start = engine.model.frames(x_sub)
            self._resolved = _resolve_targets(engine, start, 1, self._targets, None)
            self._run = _Run(engine, x_sub, self._resolved, _reference(engine, x_sub),
                             frames=start)
            self._full = full
            self._idle = None
        run = self._run
        assert run is not None and self._resolved is not None
        if n_iterations == 0 or run.live.frame_index.size == 0:
            if self._idle is None:
                self._idle = self._result(np.zeros(0), 0, 0.0)
                self._last = self._idle.values.copy()
            return self._idle  # nothing can change: the same answer, no work
        before = len(run.errors)
        start_iterations = int(run.live.iterations[0])
        run.run(n_iterations)
        if restart and run.state[0] is IKState.UNREACHABLE and self.params.restart_on_stall:
            _restart(engine, run, self._resolved, np.array([0]))
        errors = np.array([e[0] for e in run.errors[before:]])
        result = self._result(errors, int(run.iterations[0]) - start_iterations,
                              time.perf_counter() - began)
        self._last = result.values.copy()
        self._full = self._last[None].copy()
        self._idle = None
        return result

    def tip_world(self, goal_index: int) -> np.ndarray:
        """(3,) where the last result put goal `goal_index`'s tip (it must have a position)."""
        assert self._run is not None
        slot = int(np.nonzero(self._engine.position_goals == goal_index)[0][0])
        return self._run.tips[0, slot].copy()

    def _result(self, errors: np.ndarray, iterations: int, seconds: float) -> SolveResult:
        run, resolved, engine = self._run, self._resolved, self._engine
        assert run is not None and resolved is not None
        position, angle = _reports(engine, run)
        return SolveResult(
            values=_full_values(engine, self._full, run.x_sub)[0], state=run.state[0],
            iterations=iterations, seconds=seconds, errors=errors,
            goals=_goal_reports(engine, position[0], angle[0], resolved.weights[0]))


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
    engine = _Engine(problem, params if params is not None else GoalParams())
    full = _check_values(values, problem.skeleton.n_dofs)
    origin = full if start is None else _check_values(start, problem.skeleton.n_dofs)
    x_start = engine.model.sub_values(origin)
    targets = _resolve_targets(engine, engine.model.frames(x_start), x_start.shape[0], None,
                               None)
    x_sub = engine.model.sub_values(full)
    ev = engine.evaluate(x_sub, targets.position, targets.rotation, targets.weights)
    live = _Live(np.arange(x_sub.shape[0]), ev, targets.position, targets.rotation,
                 targets.weights, np.zeros(0), np.zeros(0), np.zeros(0), 2)
    jacobian, error, _ = engine.system(live)
    value_index = engine.model.value_index
    return GoalSystem(jacobian, error, value_index[engine.moving],
                      _full_values(engine, full, ev.x_sub))
