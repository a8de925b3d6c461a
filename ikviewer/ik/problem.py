"""An IK problem, frozen: skeleton, goals, the DOFs that move, their limits, the posture.

**Which DOFs move** (`build_problem`): by default the rotation DOFs of every bone on the path
from each goal's bone up to the root, the root excluded; the root's own DOFs (position and
rotation) join when ``root`` is FREE, or AUTO and some goal is a pin (the body moves and the
pins hold it); bones in ``fixed`` never move. ``moving_dofs`` replaces the default set
(a plant moving hip, knee and ankle only; the chain API's chains).

**Scales.** ``length_scale`` is the problem's reach (the longest polyline from a goal's
highest moving pivot through the path's joints to its tip, at rest, file units): DLS damping
is ``damping * length_scale``. Orientation rows are multiplied by ``orientation_scale`` (file
units per radian, default ``length_scale / 4``): a radian of orientation error weighs like a
quarter of the reach of position error, so with the default epsilons (1e-3 units, 0.1
degree) neither kind of row dominates the other on human-sized chains.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np

from ikviewer.errors import ChainError, GoalError
from ikviewer.ik.goals import (
    ROW_GOALS,
    ComGoal,
    Goal,
    OrientationGoal,
    PinGoal,
    PoseGoal,
    PositionGoal,
    Posture,
)
from ikviewer.ik.goals.com import bone_masses, check_masses, horizontal_axes
from ikviewer.ik.reduced import ReducedModel, reduced_model
from ikviewer.kinematics.fk import forward_kinematics
from ikviewer.model.skeleton import Skeleton


class RootMode(str, Enum):
    """Whether the root's own DOFs move."""

    AUTO = "auto"
    FREE = "free"
    FIXED = "fixed"


@dataclass(frozen=True, eq=False)
class Problem:
    """A frozen IK problem (build with `build_problem`).

    Attributes:
        skeleton: the skeleton.
        goals: the goals, in the order results report them.
        goal_bones: (m,) full bone index of each goal.
        posture: the posture term, or None.
        fixed: names of the bones held fixed.
        root: the root mode asked for.
        moving_dofs: (n,) value indices of the DOFs that move.
        moving_bones: names of the bones with a moving DOF, tree order (their children move
            with them).
        lower: (n,) lower limits of the moving DOFs (-inf when free or limits off).
        upper: (n,) upper limits.
        stiffness: (n,) per-DOF stiffness (1 by default).
        posture_dofs: (n,) bool, the DOFs the posture pulls.
        length_scale: reach, file units (DLS damping scale).
        orientation_scale: file units per radian for orientation rows.
        model: the reduced kinematic model the solver evaluates.
        depends: (m, n) bool, DOF j moves goal i's bone (a com goal: every DOF).
        masses: the problem's ``masses`` as given ({bone: mass}; empty: the length rule).
        bone_masses: (n_bones,) the mass model's masses (see `ikviewer.ik.goals.com`).
    """

    skeleton: Skeleton
    goals: tuple[Goal, ...]
    goal_bones: np.ndarray
    posture: Posture | None
    fixed: tuple[str, ...]
    root: RootMode
    moving_dofs: np.ndarray
    moving_bones: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    stiffness: np.ndarray
    posture_dofs: np.ndarray
    length_scale: float
    orientation_scale: float
    model: ReducedModel
    depends: np.ndarray
    masses: Mapping[str, float] = dataclasses.field(default_factory=dict)
    bone_masses: np.ndarray | None = None

    @property
    def n_moving(self) -> int:
        """Number of moving DOFs."""
        return int(self.moving_dofs.size)


def _path_dofs(skeleton: Skeleton, bone: int, with_root: bool, fixed: set[int]) -> list[int]:
    out = []
    for b in skeleton.ancestors(bone):
        if b in fixed:
            continue
        if skeleton.bones[b].is_root:
            if with_root:
                out.extend(range(skeleton.dof_start[b], skeleton.dof_start[b + 1]))
            continue
        for k, dof in enumerate(skeleton.bones[b].dofs):
            if dof.is_rotation:
                out.append(int(skeleton.dof_start[b]) + k)
    return out


def _check_contradictions(goals: Sequence[Goal], bones: list[int], skeleton: Skeleton) -> None:
    seen: dict[int, list[int]] = {}
    for i, b in enumerate(bones):
        seen.setdefault(b, []).append(i)
    for b, which in seen.items():
        if len(which) < 2:
            continue
        kinds = [goals[i] for i in which]
        name = skeleton.bones[b].name
        if any(isinstance(g, PinGoal) for g in kinds):
            raise GoalError(f"goals {which}: a pin and another goal on the same bone {name!r} "
                            "contradict each other; keep one")
        if sum(g.has_position for g in kinds) > 1 or sum(g.has_orientation for g in kinds) > 1:
            raise GoalError(f"goals {which}: two targets for the same part of bone {name!r}; "
                            "give one position and/or one orientation per bone")


def _reach(skeleton: Skeleton, bone: int, moving: set[int], rest_start: np.ndarray,
           rest_end: np.ndarray) -> float:
    """Polyline length from the highest bone with a moving DOF on bone's path to its tip."""
    path = skeleton.ancestors(bone)
    owners = [b for b in path if any(skeleton.dof_start[b] <= v < skeleton.dof_start[b + 1]
                                     for v in moving)]
    if not owners:
        return 0.0
    top = path.index(owners[-1])
    points = np.vstack([rest_start[path[: top + 1][::-1]], rest_end[bone][None]])
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def _read_only(fk):
    for array in fk:
        array.setflags(write=False)
    return fk


def build_problem(skeleton: Skeleton, goals: Iterable[Goal], *, posture: Posture | None = None,
                  fixed: Iterable[str] = (), root: RootMode | str = RootMode.AUTO,
                  use_limits: bool = True, moving_dofs: np.ndarray | None = None,
                  length_scale: float | None = None,
                  orientation_scale: float | None = None,
                  masses: Mapping[str, float] | None = None,
                  up_axis: str = "y") -> Problem:
    """Validate goals and build the frozen `Problem`.

    Args:
        skeleton: the skeleton.
        goals: goal objects (`PositionGoal`, `OrientationGoal`, `PoseGoal`, `PinGoal`,
            `PoleGoal`, `AimGoal`, `ComGoal`).
        posture: the posture term, or None for none.
        fixed: names of bones whose DOFs never move.
        root: AUTO (root moves iff a pin exists), FREE or FIXED.
        use_limits: respect the skeleton's joint limits.
        moving_dofs: value indices that move instead of the default set.
        length_scale: override the reach (file units).
        orientation_scale: override the orientation row scale (file units per radian).
        masses: {bone: mass} for the centre of mass (see `ikviewer.ik.goals.com`).
        up_axis: "x", "y" or "z": a com goal without axes works along the other two.

    Raises:
        GoalError: no goal, an unknown bone, contradictory goals on one bone, a target goal
            on a bone nothing can move, a bad root mode, a pole on a bone with no knee, an
            aim on a bone with no direction, bad masses.
    """
    goals = tuple(goals)
    if not goals:
        raise GoalError("a problem needs at least one goal")
    for i, goal in enumerate(goals):
        if not isinstance(goal, (PositionGoal, OrientationGoal, PoseGoal, PinGoal,
                                 *ROW_GOALS)):
            raise GoalError(f"goal {i}: not a goal object: {goal!r}")
    mass_values = check_masses(skeleton, masses)
    has_com = any(isinstance(g, ComGoal) for g in goals)
    if has_com:
        default_axes = horizontal_axes(up_axis)
        goals = tuple(dataclasses.replace(g, axes=default_axes) if isinstance(g, ComGoal)
                      and g.axes is None else g for g in goals)
    try:
        root_mode = RootMode(root)
    except ValueError:
        raise GoalError(f"root must be 'auto', 'free' or 'fixed', got {root!r}") from None

    def index(name: str, where: str) -> int:
        try:
            return skeleton.index(name)
        except ChainError:
            raise GoalError(f"{where}: unknown bone {name!r} in skeleton "
                            f"{skeleton.name!r}") from None

    bones = [0 if isinstance(g, ComGoal) else index(g.bone, f"goal {i}")
             for i, g in enumerate(goals)]
    for i, goal in enumerate(goals):
        if isinstance(goal, ROW_GOALS):
            goal.check(skeleton, f"goal {i}")
    # a com goal needs every bone's frame, and every DOF moves it
    frame_bones = bones + (list(range(skeleton.n_bones)) if has_com else [])
    fixed_names = tuple(fixed)
    fixed_set = {index(name, "fixed") for name in fixed_names}
    _check_contradictions(goals, bones, skeleton)
    with_root = root_mode is RootMode.FREE or (
        root_mode is RootMode.AUTO and any(isinstance(g, PinGoal) for g in goals))
    if moving_dofs is None:
        chosen: set[int] = set()
        for b in frame_bones:
            chosen.update(_path_dofs(skeleton, b, with_root, fixed_set))
        moving = np.array(sorted(chosen), dtype=int)
    else:
        moving = np.unique(np.asarray(moving_dofs, dtype=int))
        if moving.size and (moving.min() < 0 or moving.max() >= skeleton.n_dofs):
            raise GoalError(f"moving DOF indices must lie in [0, {skeleton.n_dofs})")
        on_paths = {int(skeleton.dof_start[a]) + k for b in frame_bones
                    for a in skeleton.ancestors(b)
                    for k in range(len(skeleton.bones[a].dofs))}
        moving = np.array([v for v in moving if int(v) in on_paths], dtype=int)
    model = reduced_model(skeleton, frame_bones, moving)
    goal_reduced = np.array([model.reduced_index[b] for b in bones], dtype=int)
    depends = model.ancestor[goal_reduced][:, model.dof_bone]
    for i, goal in enumerate(goals):
        if isinstance(goal, ComGoal):
            depends[i] = True
    for i, goal in enumerate(goals):
        if not isinstance(goal, PinGoal) and not depends[i].any():
            raise GoalError(f"goal {i}: nothing can move bone {goal.bone!r} (no free DOF on its "
                            "path to the root: fixed bones, or a root held fixed)")
    limits = skeleton.limits()[moving].reshape(-1, 2) if use_limits else \
        np.tile([-np.inf, np.inf], (moving.size, 1))
    owner = np.searchsorted(skeleton.dof_start, moving, side="right") - 1
    stiffness = np.ones(moving.size)
    posture_dofs = skeleton.rotation_mask()[moving] & (owner != 0) if moving.size else \
        np.zeros(0, dtype=bool)
    if posture is not None:
        for name, value in posture.stiffness.items():
            stiffness[owner == index(name, "posture stiffness")] = value
    owners = {int(b) for b in owner}
    changing = tuple(bone.name for bone in skeleton.bones if bone.index in owners)
    if length_scale is None:
        rest = skeleton.cached("ik.rest_fk", lambda: _read_only(forward_kinematics(
            skeleton, np.zeros(skeleton.n_dofs))))
        moving_set = {int(v) for v in moving}
        length_scale = max((_reach(skeleton, b, moving_set, rest.start_world, rest.end_world)
                            for b in frame_bones), default=0.0)
        if length_scale <= 0.0:
            length_scale = 1.0
    if orientation_scale is None:
        orientation_scale = 0.25 * length_scale
    for array in (moving, limits, stiffness, posture_dofs, depends):
        array.setflags(write=False)
    return Problem(
        skeleton=skeleton, goals=goals, goal_bones=np.array(bones, dtype=int), posture=posture,
        fixed=fixed_names, root=root_mode, moving_dofs=moving, moving_bones=changing,
        lower=limits[:, 0], upper=limits[:, 1], stiffness=stiffness, posture_dofs=posture_dofs,
        length_scale=float(length_scale), orientation_scale=float(orientation_scale),
        model=model, depends=depends, masses=mass_values,
        bone_masses=bone_masses(skeleton, mass_values) if has_com else None)
