"""The viewer's goals (no GL): what the context menu adds (reach, orient, pin, fix, pole
target, aim at, balance) and the goals problem they make for the core's warm `Stepper`.

Balance is a centre-of-mass goal across the floor that follows the centroid of the pinned
feet's tips (`follow_pins`, applied whenever the goals change: the pins hold still while
anything is dragged); `support_polygon` is the convex hull of those tips on the floor.

The simple mode (no goals here) is the chain: one position goal, plus a pin on the start
bone for a chain through a common ancestor. The first goal added turns those into goals of
this list, so everything the user placed keeps working. Pins are held where they were
pinned (a position, or a position and rotation target recorded then), so they never creep.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from enum import Enum

import numpy as np

from ikviewer.edit.data import KeyGoal
from ikviewer.ik import (
    AimGoal,
    ComGoal,
    OrientationGoal,
    PoleGoal,
    PoseGoal,
    PositionGoal,
    Posture,
    Problem,
    RootMode,
    build_problem,
)
from ikviewer.ik.stiffness import default_stiffness
from ikviewer.kinematics.figure import UpAxis
from ikviewer.kinematics.fk import FKResult
from ikviewer.model.skeleton import Skeleton

DEFAULT_POSTURE_WEIGHT = 0.1  # on by default in the viewer, so long chains stay natural
PIN_WEIGHT = 10.0  # pins outweigh targets: a foot stays planted while a hand is dragged


def posture_stiffness(skeleton: Skeleton, stiffness: dict[str, float]) -> dict[str, float]:
    """Per-bone posture stiffness as the posture gets it: the defaults
    (`ikviewer.ik.stiffness`: the root's 100, the spine's 10) unless `stiffness` sets them,
    then `stiffness`."""
    return {**default_stiffness(skeleton), **stiffness}


class ViewerGoalKind(str, Enum):
    """What a goal asks for."""

    REACH = "reach"  # the bone's tip to a target (a ball)
    ORIENT = "orient"  # the bone's world rotation G to a target (a gizmo)
    PIN_POSITION = "pin position"  # the tip held where it was pinned
    PIN_POSE = "pin pose"  # the tip and the rotation held where they were pinned
    POSE = "pose"  # the tip and the rotation to a target (a ball; the rotation typed)
    POLE = "pole"  # a limb's knee or elbow bent towards a point (a small handle)
    AIM = "aim"  # the bone's axis pointing at a point (a handle along it)
    BALANCE = "balance"  # the centre of mass over the pinned feet (a floor marker)

    @property
    def trace_kind(self) -> str:
        """The kind as the trace and the solver reports name it."""
        return {"reach": "position", "orient": "orientation", "pose": "pose", "pole": "pole",
                "aim": "aim", "balance": "com"}.get(self.value, "pin")

    @property
    def is_point(self) -> bool:
        """True for the goals whose target is a point that is not the bone's tip (pole,
        aim, balance): their errors come from the solver's reports."""
        return self in (ViewerGoalKind.POLE, ViewerGoalKind.AIM, ViewerGoalKind.BALANCE)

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

    def core_goal(self) -> PositionGoal | OrientationGoal | PoseGoal | PoleGoal | AimGoal \
            | ComGoal:
        """The core goal object."""
        if self.kind is ViewerGoalKind.POLE:
            return PoleGoal(self.bone, self.target_world, self.weight)
        if self.kind is ViewerGoalKind.AIM:
            return AimGoal(self.bone, self.target_world, None, self.weight)
        if self.kind is ViewerGoalKind.BALANCE:
            return ComGoal(self.target_world, None, self.weight)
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
            weight: float = 1.0, masses: Mapping[str, float] | None = None) -> ViewerGoal:
    """A goal of `kind` on `bone` that the pose `fk` already meets (nothing jumps; Balance's
    centre of mass by the mass model of `masses`, as the solve measures it)."""
    if kind is ViewerGoalKind.BALANCE:
        return ViewerGoal(kind, "", centre_of_mass_world(skeleton, fk, masses), None, weight)
    index = skeleton.index(bone)
    if kind is ViewerGoalKind.POLE:
        return ViewerGoal(kind, bone, pole_point(skeleton, fk, index), None, weight)
    if kind is ViewerGoalKind.AIM:
        bone_data = skeleton.bones[index]
        direction = bone_data.direction if bone_data.length > 0 else np.array([0.0, 0.0, 1.0])
        reach = 3.0 * max(bone_data.length, 0.1 * _size(fk))
        point = fk.start_world[index] + fk.rotation_bone_to_world[index] @ direction * reach
        return ViewerGoal(kind, bone, np.array(point, dtype=float), None, weight)
    if kind.is_pin and weight == 1.0:
        weight = PIN_WEIGHT
    tip = np.array(fk.end_world[index], dtype=float)
    rotation = np.array(fk.rotation_bone_to_world[index], dtype=float)
    if kind is ViewerGoalKind.ORIENT:
        return ViewerGoal(kind, bone, None, rotation, weight)
    if kind is ViewerGoalKind.PIN_POSE:
        return ViewerGoal(kind, bone, tip, rotation, weight)
    return ViewerGoal(kind, bone, tip, None, weight)


def _size(fk: FKResult) -> float:
    points = np.r_[fk.start_world, fk.end_world]
    return float(np.ptp(points, axis=0).max()) or 1.0


def is_limb_middle(skeleton: Skeleton, bone: str) -> bool:
    """True when a pole goal can take `bone`: its parent is not the root and both have a
    length (a knee or an elbow)."""
    b = skeleton.bone(bone)
    return b.length > 0 and b.parent > 0 and skeleton.bones[b.parent].length > 0


def pole_point(skeleton: Skeleton, fk: FKResult, index: int) -> np.ndarray:
    """(3,) a pole point in front of the knee or elbow `index`, along the limb's current bend
    direction (half the upper bone's length out; a straight limb: across it, sideways)."""
    parent = skeleton.bones[index].parent
    hip, knee, end = fk.start_world[parent], fk.start_world[index], fk.end_world[index]
    line = (end - hip) / max(float(np.linalg.norm(end - hip)), 1e-12)
    bend = (knee - hip) - np.dot(knee - hip, line) * line
    if np.linalg.norm(bend) < 1e-6 * np.linalg.norm(knee - hip):
        bend = np.cross(line, [0.0, 1.0, 0.0] if abs(line[1]) < 0.9 else [1.0, 0.0, 0.0])
    bend = bend / np.linalg.norm(bend)
    return np.array(knee + 0.5 * np.linalg.norm(knee - hip) * bend, dtype=float)


def centre_of_mass_world(skeleton: Skeleton, fk: FKResult,
                         masses: Mapping[str, float] | None = None) -> np.ndarray:
    """(3,) the pose's centre of mass (`ikviewer.ik.goals.com`'s mass model: `masses`
    ({bone: mass}) for the bones it lists, the length rule for the others)."""
    from ikviewer.ik.goals.com import bone_masses, centre_of_mass

    return centre_of_mass(np.asarray(fk.start_world), np.asarray(fk.end_world),
                          bone_masses(skeleton, masses))


def pinned_tips(goals: Sequence[ViewerGoal]) -> np.ndarray:
    """(k, 3) where the pins hold their bones' tips."""
    return np.array([g.target_world for g in goals if g.kind.is_pin]).reshape(-1, 3)


def follow_pins(goals: Sequence[ViewerGoal]) -> tuple[ViewerGoal, ...]:
    """`goals` with a Balance goal's target on the centroid of the pinned tips (unchanged
    without pins: it holds the centre of mass where it was)."""
    tips = pinned_tips(goals)
    if not tips.size:
        return tuple(goals)
    centroid = tips.mean(axis=0)
    return tuple(g.moved(centroid) if g.kind is ViewerGoalKind.BALANCE else g for g in goals)


def support_polygon(goals: Sequence[ViewerGoal], floor_y: float,
                    up_axis: str = "y") -> np.ndarray:
    """(k, 3) the convex hull of the pinned tips on the floor (the coordinate along `up_axis`,
    "y" or "z", set to `floor_y`), in order around it (a segment for two tips, a point for
    one; empty without pins)."""
    tips = pinned_tips(goals)
    if not tips.size:
        return np.zeros((0, 3))
    up = UpAxis.parse(up_axis).index
    across = [k for k in range(3) if k != up]  # the floor's two axes
    points = sorted({(float(a), float(b)) for a, b in tips[:, across]})

    def turn(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    upper: list = []
    for p in points:  # (Andrew's monotone chain)
        while len(lower) >= 2 and turn(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(points):
        while len(upper) >= 2 and turn(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    hull = lower[:-1] + upper[:-1] if len(points) > 2 else points
    out = np.full((len(hull), 3), float(floor_y))
    out[:, across] = np.array(hull, dtype=float).reshape(-1, 2)
    return out


def build_goal_problem(skeleton: Skeleton, goals: Sequence[ViewerGoal], fixed: Iterable[str],
                       posture_weight: float, use_limits: bool,
                       stiffness: dict[str, float] | None = None, up_axis: str = "y",
                       masses: Mapping[str, float] | None = None,
                       root: RootMode | str = RootMode.AUTO,
                       posture_reference: str = "start") -> Problem:
    """The core problem of the viewer's goals (`root` "auto": the root free when something
    is pinned, else fixed; "free" or "fixed" as a goals file's ``root`` says; Balance works
    across `up_axis` with the mass model of `masses`, as `solve`'s problem `masses`; the
    posture towards `posture_reference`: "start", the pose each solve starts from, or
    "rest", as a goals file's ``posture.reference`` says).

    Raises:
        GoalError: as `build_problem` (unknown bone, a bone nothing can move, ...).
    """
    pinned = any(goal.kind.is_pin for goal in goals)
    root = RootMode(root)
    if root is RootMode.AUTO:  # (the viewer's pins are pose goals: the core's rule sees none)
        root = RootMode.FREE if pinned else RootMode.AUTO
    posture = (Posture(posture_weight, posture_reference,
                       posture_stiffness(skeleton, stiffness or {}))
               if posture_weight > 0 else None)
    return build_problem(skeleton, [goal.core_goal() for goal in goals], posture=posture,
                         fixed=tuple(sorted(fixed)),
                         root=root,
                         use_limits=use_limits, up_axis=up_axis, masses=masses)


def goals_from_spec(spec: object, skeleton: Skeleton, fk: FKResult) -> tuple[ViewerGoal, ...]:
    """The viewer's goals of one `solve --goals` problem (`formats.goals_json.ProblemSpec`);
    its pins hold where the pose `fk` has the bone."""
    from ikviewer.ik import PinGoal, PinMode

    out = []
    for goal in spec.goals:  # type: ignore[attr-defined]
        if isinstance(goal, (PoleGoal, AimGoal, ComGoal)):
            kind = {PoleGoal: ViewerGoalKind.POLE, AimGoal: ViewerGoalKind.AIM,
                    ComGoal: ViewerGoalKind.BALANCE}[type(goal)]
            out.append(ViewerGoal(kind, goal.bone or "", np.array(goal.target_world), None,
                                  goal.weight))
        elif isinstance(goal, PinGoal):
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
        if goal.kind.is_point:
            name = {"balance": "com"}.get(goal.kind.value, goal.kind.value)
            out.append(KeyGoal(goal.bone, weight=float(goal.weight),
                               **{name: point(goal.target_world)}))
            continue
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
