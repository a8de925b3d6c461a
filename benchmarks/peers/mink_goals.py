"""mink solving several IK goals at once on the MuJoCo model of a skeleton (`peers.mjcf`).

mink's standard loop, as in its humanoid examples: a `mink.Configuration` of the model, one
``FrameTask`` per goal on the bone's tip site (whose frame is the bone's G: see `peers.mjcf`),
a ``PostureTask``, a ``ConfigurationLimit`` for the joint ranges, and per iteration
``solve_ik`` (one QP over all the model's DOFs) then ``integrate_inplace``. The QP is in the
displacement ``dq = v dt``, so ``dt = 1`` makes every iteration a full Gauss-Newton step on
the tasks (smaller ``dt`` only rescales v); the limit keeps ``q + dq`` inside the ranges
(mink's default gain 0.95 of the distance to a limit per step).

Task costs (mink weighs each residual by its cost, a length for positions and a length per
radian for orientations): ``position_cost = 1`` and ``orientation_cost = orientation_scale``
(file units per radian) for every hand and foot task; a pin is a ``FrameTask`` whose target is
the bone's frame in the start pose; the posture task pulls every DOF towards the reference
with a cost ``posture_cost`` (mink adds it to the same least-squares problem, so unlike a
null-space posture it trades a little goal accuracy for posture; with the default 1e-2 that
trade is far below the tolerances here).

``solve_ik``'s Levenberg-Marquardt ``damping`` is 0.1 (mink's default 1e-12 lets the first
full steps from the T-pose overshoot: on 20 of these problems it reached 13 in a median of 45
iterations, 0.1 reached 18 in 7; 1.0, or ``lm_damping=1`` on the frame tasks, 17 in 15-24).

A goal counts as reached when its tip is within ``epsilon`` (file units) and its rotation
within ``angle_epsilon_deg`` of the target, measured by MuJoCo's kinematics every iteration
(the caller re-checks the final pose with ikviewer's FK). mink itself needs ``mujoco`` and a
QP solver for ``qpsolvers`` (daqp by default: the fastest of those installed here on these
dense, small problems).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import mink
import mujoco
import numpy as np

from peers.mjcf import Equivalent, tip_site


@dataclass(frozen=True)
class FrameGoal:
    """One goal on a bone's tip frame: a position, a rotation (its G), or both; a pin holds
    both where the start pose has them."""

    bone: str
    position: np.ndarray | None = None  # (3,) world, file units
    rotation: np.ndarray | None = None  # (3, 3) world
    pin: bool = False


@dataclass(frozen=True)
class MinkResult:
    """What `solve` did."""

    values: np.ndarray  # (n_dofs,) ikviewer values of the final configuration
    iterations: int
    seconds: float
    reached: bool  # by mink's own (MuJoCo) kinematics


def _rotation_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (radians) of a^T b."""
    cos = (np.trace(a.T @ b) - 1.0) / 2.0
    return math.acos(max(-1.0, min(1.0, cos)))


class MinkSolver:
    """mink's loop for one skeleton; `solve` runs one problem from given values."""

    def __init__(self, equivalent: Equivalent, solver: str = "daqp", posture_cost: float = 1e-2,
                 orientation_scale: float = 10.0, damping: float = 0.1,
                 lm_damping: float = 0.0) -> None:
        self.equivalent = equivalent
        self.model = equivalent.model
        self.configuration = mink.Configuration(self.model)
        self.limits = [mink.ConfigurationLimit(self.model)]
        self.solver = solver
        self.posture_cost = posture_cost
        self.orientation_scale = orientation_scale
        self.damping = damping
        self.lm_damping = lm_damping

    def solve(self, values: np.ndarray, goals: list[FrameGoal], reference: np.ndarray,
              epsilon: float = 1e-3, angle_epsilon_deg: float = 0.1,
              max_iterations: int = 500) -> MinkResult:
        """Solve from `values` (n_dofs,) with the posture pulling to `reference` (n_dofs,)."""
        eq = self.equivalent
        t0 = time.perf_counter()
        configuration = self.configuration
        configuration.update(eq.to_qpos(values))
        data = configuration.data
        tasks: list = []
        checks: list[tuple[int, np.ndarray | None, np.ndarray | None]] = []
        for goal in goals:
            site = tip_site(goal.bone)
            sid = self.model.site(site).id
            position, rotation = goal.position, goal.rotation
            if goal.pin:
                position = data.site_xpos[sid].copy()
                rotation = data.site_xmat[sid].reshape(3, 3).copy()
            task = mink.FrameTask(site, "site",
                                  position_cost=0.0 if position is None else 1.0,
                                  orientation_cost=0.0 if rotation is None
                                  else self.orientation_scale, lm_damping=self.lm_damping)
            task.set_target(mink.SE3.from_rotation_and_translation(
                mink.SO3.from_matrix(np.eye(3) if rotation is None
                                     else np.asarray(rotation, dtype=float)),
                np.zeros(3) if position is None else np.asarray(position, dtype=float)))
            tasks.append(task)
            checks.append((sid, position, rotation))
        posture = mink.PostureTask(self.model, cost=self.posture_cost)
        posture.set_target(eq.to_qpos(reference))
        tasks.append(posture)
        angle_eps = math.radians(angle_epsilon_deg)

        def reached() -> bool:
            for sid, position, rotation in checks:
                if position is not None and np.linalg.norm(data.site_xpos[sid] - position) \
                        > epsilon:
                    return False
                if rotation is not None and _rotation_angle(
                        data.site_xmat[sid].reshape(3, 3), rotation) > angle_eps:
                    return False
            return True

        iterations = 0
        done = reached()
        while not done and iterations < max_iterations:
            velocity = mink.solve_ik(configuration, tasks, 1.0, self.solver, self.damping,
                                     limits=self.limits)
            configuration.integrate_inplace(velocity, 1.0)  # also runs MuJoCo's kinematics
            iterations += 1
            done = reached()
        seconds = time.perf_counter() - t0
        return MinkResult(eq.from_qpos(configuration.q), iterations, seconds, done)


def mink_version() -> str:
    """mink's installed version (from the package metadata)."""
    from importlib.metadata import version

    return f"mink {version('mink')}, mujoco {mujoco.__version__}"
