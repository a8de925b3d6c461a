"""The viewer's goals (no GL): what the context menu adds (reach, orient, pin, fix) and the
goals problem they make for the core's warm `Stepper`.

The simple mode (no goals here) is the chain: one position goal, plus a pin on the start
bone for a chain through a common ancestor. The first goal added turns those into goals of
this list, so everything the user placed keeps working. Pins are held where they were
pinned (a position, or a position and rotation target recorded then), so they never creep.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from enum import Enum

import numpy as np

from ikviewer.edit.data import KeyGoal
from ikviewer.ik import (
    GoalParams,
    OrientationGoal,
    PoseGoal,
    PositionGoal,
    Posture,
    Problem,
    RootMode,
    build_problem,
)
from ikviewer.kinematics.fk import FKResult
from ikviewer.model.skeleton import Skeleton

DEFAULT_POSTURE_WEIGHT = 0.1  # on by default in the viewer, so long chains stay natural
PIN_WEIGHT = 10.0  # pins outweigh targets: a foot stays planted while a hand is dragged


class ViewerGoalKind(str, Enum):
    """What a goal asks for."""

    REACH = "reach"  # the bone's tip to a target (a ball)
    ORIENT = "orient"  # the bone's world rotation G to a target (a gizmo)
    PIN_POSITION = "pin position"  # the tip held where it was pinned
    PIN_POSE = "pin pose"  # the tip and the rotation held where they were pinned
    POSE = "pose"  # the tip and the rotation to a target (a ball; the rotation typed)

    @property
    def trace_kind(self) -> str:
        """The kind as the trace and the solver reports name it."""
        return {"reach": "position", "orient": "orientation", "pose": "pose"}.get(
            self.value, "pin")

    @property
    def is_pin(self) -> bool:
        """True for the two pins."""
        return self in (ViewerGoalKind.PIN_POSITION, ViewerGoalKind.PIN_POSE)


@dataclass(frozen=True)
class ViewerGoal:
    """One goal of the session.

    Attributes:
        kind: reach, orient, pin position or pin pose.
        bone: the bone's name.
        target_world: (3,) tip target, world, file units (None for orient).
        rotation_world: (3, 3) world rotation target G (orient, pin pose), else None.
        weight: > 0.
    """

    kind: ViewerGoalKind
    bone: str
    target_world: np.ndarray | None = None
    rotation_world: np.ndarray | None = None
    weight: float = 1.0

    def core_goal(self) -> PositionGoal | OrientationGoal | PoseGoal:
        """The core goal object."""
        if self.kind is ViewerGoalKind.ORIENT:
            return OrientationGoal(self.bone, self.rotation_world, self.weight)
        if self.kind in (ViewerGoalKind.PIN_POSE, ViewerGoalKind.POSE):
            return PoseGoal(self.bone, self.target_world, self.rotation_world, self.weight)
        return PositionGoal(self.bone, self.target_world, self.weight)

    def moved(self, target_world: np.ndarray) -> ViewerGoal:
        """The same goal with a new tip target."""
        return replace(self, target_world=np.array(target_world, dtype=float).reshape(3))

    def turned(self, rotation_world: np.ndarray) -> ViewerGoal:
        """The same goal with a new rotation target."""
        return replace(self, rotation_world=np.array(rotation_world, dtype=float).reshape(3, 3))


def goal_at(kind: ViewerGoalKind, skeleton: Skeleton, fk: FKResult, bone: str,
            weight: float = 1.0) -> ViewerGoal:
    """A goal of `kind` on `bone` that the pose `fk` already meets (nothing jumps)."""
    index = skeleton.index(bone)
    if kind.is_pin and weight == 1.0:
        weight = PIN_WEIGHT
    tip = np.array(fk.end_world[index], dtype=float)
    rotation = np.array(fk.rotation_bone_to_world[index], dtype=float)
    if kind is ViewerGoalKind.ORIENT:
        return ViewerGoal(kind, bone, None, rotation, weight)
    if kind is ViewerGoalKind.PIN_POSE:
        return ViewerGoal(kind, bone, tip, rotation, weight)
    return ViewerGoal(kind, bone, tip, None, weight)


def build_goal_problem(skeleton: Skeleton, goals: Sequence[ViewerGoal], fixed: Iterable[str],
                       posture_weight: float, use_limits: bool,
                       stiffness: dict[str, float] | None = None) -> Problem:
    """The core problem of the viewer's goals (root free when something is pinned).

    Raises:
        GoalError: as `build_problem` (unknown bone, a bone nothing can move, ...).
    """
    pinned = any(goal.kind.is_pin for goal in goals)
    posture = (Posture(posture_weight, "start", dict(stiffness or {}))
               if posture_weight > 0 else None)
    return build_problem(skeleton, [goal.core_goal() for goal in goals], posture=posture,
                         fixed=tuple(sorted(fixed)),
                         root=RootMode.FREE if pinned else RootMode.AUTO,
                         use_limits=use_limits)


def goal_params(params: object, use_limits: bool) -> GoalParams:
    """The core's parameters from the viewer's solver settings (`SolverParams`)."""
    core = params.goal_params()  # type: ignore[attr-defined]
    return replace(core, use_limits=use_limits, restart_on_stall=False)


def goals_from_spec(spec: object, skeleton: Skeleton, fk: FKResult) -> tuple[ViewerGoal, ...]:
    """The viewer's goals of one `solve --goals` problem (`formats.goals_json.ProblemSpec`);
    its pins hold where the pose `fk` has the bone."""
    from ikviewer.ik import PinGoal, PinMode

    out = []
    for goal in spec.goals:  # type: ignore[attr-defined]
        if isinstance(goal, PinGoal):
            kind = (ViewerGoalKind.PIN_POSE if PinMode(goal.mode) is PinMode.POSE
                    else ViewerGoalKind.PIN_POSITION)
            out.append(goal_at(kind, skeleton, fk, goal.bone, goal.weight))
        elif isinstance(goal, PoseGoal):
            out.append(ViewerGoal(ViewerGoalKind.POSE, goal.bone, np.array(goal.target_world),
                                  np.array(goal.rotation_world), goal.weight))
        elif isinstance(goal, OrientationGoal):
            out.append(ViewerGoal(ViewerGoalKind.ORIENT, goal.bone, None,
                                  np.array(goal.rotation_world), goal.weight))
        else:
            out.append(ViewerGoal(ViewerGoalKind.REACH, goal.bone, np.array(goal.target_world),
                                  None, goal.weight))
    return tuple(out)


def key_goals(goals: Sequence[ViewerGoal]) -> tuple[KeyGoal, ...]:
    """The goals of a clip key (`ikviewer.edit.data.KeyGoal`, as EDITS.json keys give them):
    a ball's target, a rotation's target, both for a pose goal; a pin becomes a key pin
    ("position" | "pose": the bone held where the original clip has it in each frame)."""

    def point(v: np.ndarray) -> tuple[float, float, float]:
        return tuple(float(x) for x in np.asarray(v).reshape(3))  # type: ignore[return-value]

    def matrix(m: np.ndarray) -> tuple:
        return tuple(point(row) for row in np.asarray(m).reshape(3, 3))

    out: list[KeyGoal] = []
    for goal in goals:
        if goal.kind.is_pin:
            pin = "pose" if goal.kind is ViewerGoalKind.PIN_POSE else "position"
            out.append(KeyGoal(goal.bone, pin=pin, weight=float(goal.weight)))
            continue
        position = None if goal.kind is ViewerGoalKind.ORIENT else point(goal.target_world)
        orientation = (matrix(goal.rotation_world) if goal.kind in (
            ViewerGoalKind.ORIENT, ViewerGoalKind.POSE) else None)
        # A reach and an orientation on one bone (the chain's ball and the gizmo on the
        # hand) are one key goal with both targets: a key holds one goal per bone.
        same = next((i for i, g in enumerate(out) if g.bone == goal.bone and g.pin is None
                     and (g.position is None) != (position is None)), None)
        if same is not None:
            other = out[same]
            out[same] = KeyGoal(goal.bone, other.position or position,
                                other.orientation or orientation, None, other.weight)
            continue
        out.append(KeyGoal(goal.bone, position, orientation, None, float(goal.weight)))
    return tuple(out)
