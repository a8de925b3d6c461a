"""Bending a straight limb off its straight limit when a solve stalls there.

A limb (hip P, knee K, ankle E: a middle bone with a length whose parent, not the root, has
one too) that reaches for a target closer than full stretch can stall with the knee on the
limit where the limb is straight: bending the knee moves the foot across the line to the
target first (the shortening is second order), so every step the linear model proposes
pushes the knee past its limit, and the hip alone cannot shorten the leg. When a frame stalls
like that, `LimbBender.bend` bends the knee off the limit, towards the side its limits allow
(or, with a pole goal on the limb, the side the pole asks for), by the angle that makes the
limb as long as the distance from P to its end goal's target (law of cosines on P-K and K to
the end goal's tip; at most the iteration's angle cap). The solve then goes on from there:
the same run, its progress history restarted for that frame (no restart from mid-range, so
the viewer's pose does not jump; once per run: `MAX_BENDS`).

A limb counts as straight when the angle between P-K and K-E is at most `STRAIGHT_DEG`
(the built-in skeleton's knees stop at 5 degrees past straight). A limb with a pole goal and
no end goal (nothing to reach) that stalls within a degree of straight, where the pole has
no bend direction to turn, is bent `FREE_BEND_DEG` towards the pole.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ikviewer.ik.goals import PoleGoal
from ikviewer.ik.reduced import Frames

STRAIGHT_DEG = 30.0
FREE_BEND_DEG = 15.0  # a straight limb with a pole and no end goal: bent this far to it
MAX_BENDS = 1


class _Limb(NamedTuple):
    bone: int  # reduced index of the middle bone (the knee's)
    parent: int  # reduced index of its parent (the thigh)
    dofs: np.ndarray  # variables (engine column indices) of the knee's rotations
    end_slot: int  # the position-goal slot of its end goal
    end_bone: int  # that goal's reduced bone
    pole_slot: int  # the row-goal slot of a pole goal on it, or -1


class LimbBender:
    """The limbs of an engine's problem that can stall straight, and the bend that frees
    them."""

    def __init__(self, engine) -> None:
        self.engine = engine
        problem, model = engine.problem, engine.model
        sub = model.sub
        limbs = []
        pole_slots = {int(problem.goal_bones[g]): k for k, g in enumerate(engine.row_goals)
                      if isinstance(problem.goals[g], PoleGoal)}
        for b in range(1, model.n_bones):
            parent = sub.bones[b].parent
            if parent <= 0 or sub.bones[b].length <= 0 or sub.bones[parent].length <= 0:
                continue
            dofs = np.nonzero((engine.dof_bone == b) & engine.is_rotation)[0]
            # (a knee or elbow hangs from a ball joint: a wrist below a one-DOF forearm
            # is not a limb's middle)
            swings = np.count_nonzero((engine.dof_bone == parent) & engine.is_rotation)
            if not dofs.size or swings < 2:
                continue
            ends = [(slot, int(engine.position_bones[slot]))
                    for slot in range(engine.position_bones.size)
                    if model.ancestor[int(engine.position_bones[slot]), b]]
            full = int(model.bones[b])
            pole = pole_slots.get(full, -1)
            if not ends and pole < 0:
                continue
            end_slot, end_bone = ends[0] if ends else (-1, b)
            limbs.append(_Limb(b, parent, dofs, end_slot, end_bone, pole))
        self.limbs = limbs
        self.cos_straight = math.cos(math.radians(STRAIGHT_DEG))
        self.cos_free = math.cos(math.radians(1.0))

    def bend(self, x_sub: np.ndarray, frames: Frames, axes: np.ndarray,
             position_target: np.ndarray, point_target: np.ndarray, lower: np.ndarray,
             upper: np.ndarray) -> np.ndarray:
        """Bend the straight limbs of the (L,) frames at (L, n_sub) values, in place;
        returns (L,) bool, the frames bent. `axes`: (L, n, 3) the variables' world axes."""
        engine = self.engine
        count = x_sub.shape[0]
        bent = np.zeros(count, dtype=bool)
        for limb in self.limbs:
            hip = frames.start[:, limb.parent]
            knee = frames.start[:, limb.bone]
            ankle = frames.tip[:, limb.bone]
            thigh, shin = knee - hip, ankle - knee
            cos_bend = np.einsum("li,li->l", thigh, shin) / np.maximum(
                np.linalg.norm(thigh, axis=1) * np.linalg.norm(shin, axis=1), 1e-300)
            tip = frames.tip[:, limb.end_bone]
            free = limb.end_slot < 0  # (a pole and no end goal: the limb is free to bend)
            goal = tip if free else position_target[:, limb.end_slot]
            straight = cos_bend >= (self.cos_free if free else self.cos_straight)
            for f in np.nonzero(straight)[0]:
                if free:
                    now, wanted = math.pi, math.pi - math.radians(FREE_BEND_DEG)
                else:
                    now, wanted = self._angles(hip[f], knee[f], tip[f], goal[f])
                if wanted is None:
                    continue  # the end goal lies at full stretch: straight is right
                x = x_sub[f, engine.moving]
                choice = self._choose(limb, f, x, lower[f], upper[f], axes[f], hip[f], knee[f],
                                      ankle[f], point_target)
                if choice is None:
                    continue
                j, sign, crosses = choice
                # (crossing straight: unfold to it, then fold on the other side)
                angle = (2.0 * math.pi - now - wanted) if crosses else (now - wanted)
                room = (upper[f, j] - x[j]) if sign > 0 else (x[j] - lower[f, j])
                turn = min(angle, engine.cap, room)
                if not turn > 0.0:
                    continue
                x_sub[f, engine.moving[j]] = x[j] + sign * turn
                bent[f] = True
        return bent

    @staticmethod
    def _angles(hip: np.ndarray, knee: np.ndarray, tip: np.ndarray, goal: np.ndarray
                ) -> tuple[float, float | None]:
        """The knee's interior angle now (hip-knee-end, radians) and the one that puts the
        end at the goal's distance from the hip (None when that is at or beyond where the
        end is: nothing to fold)."""
        upper_length = float(np.linalg.norm(knee - hip))
        lower_length = float(np.linalg.norm(tip - knee))
        distance = float(np.linalg.norm(goal - hip))
        if upper_length <= 0.0 or lower_length <= 0.0 or \
                distance >= float(np.linalg.norm(tip - hip)):
            return math.pi, None
        cos_now = float(np.dot(hip - knee, tip - knee)) / (upper_length * lower_length)
        cos_wanted = (upper_length ** 2 + lower_length ** 2 - distance ** 2) / (
            2.0 * upper_length * lower_length)
        now = math.acos(min(1.0, max(-1.0, cos_now)))
        wanted = math.acos(min(1.0, max(-1.0, cos_wanted)))
        return now, wanted

    def _choose(self, limb: _Limb, f: int, x: np.ndarray, lower: np.ndarray,
                upper: np.ndarray, axes: np.ndarray, hip: np.ndarray, knee: np.ndarray,
                ankle: np.ndarray, point_target: np.ndarray
                ) -> tuple[int, float, bool] | None:
        """(variable, +1 or -1, whether the turn first unfolds the knee through straight):
        which knee DOF to turn and which way, or None. With a pole: the DOF that bends the
        limb most towards it; else the one with the most room within its limits, the way
        that room lies (a knee's fold, off its straight limit); None without limits."""
        thigh = knee - hip

        def unfolds(j: int, sign: float) -> bool:  # (the turn first straightens the knee)
            return sign * float(np.dot(thigh, np.cross(axes[j], ankle - knee))) > 0.0

        if limb.pole_slot >= 0:
            line = ankle - hip
            line = line / max(float(np.linalg.norm(line)), 1e-300)
            pole = point_target[f, limb.pole_slot] - hip
            pole = pole - np.dot(pole, line) * line
            best = None
            for j in limb.dofs:
                # the ankle moves by m; the bend direction then points the other way
                m = np.cross(axes[j], ankle - knee)
                along = -float(np.dot(m, pole))
                sign = 1.0 if along > 0.0 else -1.0
                room = (upper[j] - x[j]) if sign > 0 else (x[j] - lower[j])
                if room > 0.0 and (best is None or abs(along) > best[2]):
                    best = (int(j), sign, abs(along))
            if best is not None and best[2] > 0.0:
                return best[0], best[1], unfolds(best[0], best[1])
        best = None
        for j in limb.dofs:  # towards the side its limits allow most room to fold into
            for sign in (1.0, -1.0):
                room = (upper[j] - x[j]) if sign > 0 else (x[j] - lower[j])
                if room > 0.0 and (best is None or room > best[2]):
                    best = (int(j), sign, float(room))
        if best is not None and math.isfinite(best[2]):
            return best[0], best[1], unfolds(best[0], best[1])
        return None
