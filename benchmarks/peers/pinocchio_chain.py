"""A Pinocchio model of one ikviewer chain and a hand-written CLIK loop, for the chain benchmark.

The model has one revolute joint (``JointModelRX/RY/RZ``) per chain DOF, composed exactly as
ikviewer composes a bone, ``T(offset) C M C^T`` with ``M`` the rotation DOFs in
``rotation_order``: the fixed parts (offset, C, the previous bone's C^T, and the world frame
of the start bone's parent) go into the next joint's placement, DOFs outside the chain are
folded in at their base values, and a frame ``tip`` sits at the end bone's tip. `check_fk`
compares it with ikviewer's FK.

`clik` is the loop of Pinocchio's own inverse-kinematics example, position only, with
ikviewer's defaults where it has a choice: per iteration one ``computeJointJacobians`` (FK and
joint Jacobians), ``updateFramePlacement``, ``getFrameJacobian`` (LOCAL_WORLD_ALIGNED, rows
0-2), a damped least-squares step ``J^T (J J^T + lambda^2 I)^-1 e`` with lambda = 0.03 x the
chain's reach, the same 45-degree cap on any joint per iteration, joints at a limit that the
step would push further left out (their Jacobian columns zeroed, the step solved again), and
the step clipped to the joint limits; it stops when the distance is <= epsilon or after
``max_iterations``. No line search, no stall test, no restart: what a user writes in twenty
lines.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ikviewer.ik import Chain
from ikviewer.kinematics.fk import forward_kinematics
from peers import ChainValues, chain_tip_gap

_JOINTS = (pin.JointModelRX, pin.JointModelRY, pin.JointModelRZ)


def _se3(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = rotation
    out[:3, 3] = translation
    return out


@dataclass(frozen=True, eq=False)
class PinocchioChain(ChainValues):
    """A chain as a Pinocchio model.

    Attributes:
        chain: the ikviewer chain (an ancestor chain).
        model: the `pinocchio.Model` (nq = nv = chain.n_dofs).
        frame_id: id of the ``tip`` frame.
        dof_index: (nq,) the flat ikviewer value index of each configuration entry.
        base_values: (n_dofs,) the pose that fixes everything outside the chain.
    """

    chain: Chain
    model: pin.Model
    frame_id: int
    dof_index: np.ndarray
    base_values: np.ndarray

    @staticmethod
    def build(chain: Chain, base_values: np.ndarray, use_limits: bool = True) -> PinocchioChain:
        """The model of an ancestor chain with the rest of the skeleton at `base_values`."""
        if chain.through_ancestor:
            raise ValueError("only ancestor chains have a fixed base for Pinocchio")
        skeleton = chain.skeleton
        base_values = np.asarray(base_values, dtype=float)
        moving = {int(i) for i in chain.dof_indices}
        first = skeleton.bones[chain.bone_indices[0]]
        if first.parent >= 0:
            fk = forward_kinematics(skeleton, base_values)
            pending = _se3(fk.rotation_bone_to_world[first.parent], fk.start_world[first.parent])
        else:
            pending = np.eye(4)
        model = pin.Model()
        parent_joint = 0
        dof_index: list[int] = []
        lower: list[float] = []
        upper: list[float] = []
        for i in chain.bone_indices:
            bone = skeleton.bones[i]
            base = int(skeleton.dof_start[i])
            translation = np.zeros(3)
            for k, dof in enumerate(bone.dofs):
                if not dof.is_rotation:
                    if base + k in moving:
                        raise ValueError("translation DOFs are not modelled")
                    translation[dof.axis] = base_values[base + k]
            pending = pending @ _se3(np.eye(3), bone.offset + translation) \
                @ _se3(bone.axis_rotation, np.zeros(3))
            for letter in bone.rotation_order:
                for k, dof in enumerate(bone.dofs):
                    if not (dof.is_rotation and dof.value[1] == letter):
                        continue
                    if base + k in moving:
                        placement = pin.SE3(pending[:3, :3].copy(), pending[:3, 3].copy())
                        parent_joint = model.addJoint(parent_joint, _JOINTS[dof.axis](),
                                                      placement, f"{bone.name}.{dof.value}")
                        pending = np.eye(4)
                        dof_index.append(base + k)
                        low, high = bone.limits[k] if use_limits else (-np.inf, np.inf)
                        lower.append(low)
                        upper.append(high)
                    else:
                        angle = base_values[base + k]
                        pending = pending @ _se3(pin.utils.rotate("xyz"[dof.axis], angle),
                                                 np.zeros(3))
            pending = pending @ _se3(bone.axis_rotation.T, np.zeros(3))
        pending = pending @ _se3(np.eye(3), skeleton.bones[chain.end].tail)
        frame_id = model.addFrame(pin.Frame("tip", parent_joint, 0,
                                            pin.SE3(pending[:3, :3].copy(), pending[:3, 3].copy()),
                                            pin.FrameType.OP_FRAME))
        model.lowerPositionLimit = np.array(lower)
        model.upperPositionLimit = np.array(upper)
        return PinocchioChain(chain, model, frame_id, np.array(dof_index, dtype=int),
                              base_values.copy())

    def tip(self, q: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
        """(3,) the tip frame's position."""
        data = data if data is not None else self.model.createData()
        pin.framesForwardKinematics(self.model, data, q)
        return data.oMf[self.frame_id].translation.copy()

    def check_fk(self, n_poses: int = 20, seed: int = 0) -> float:
        """Max |Pinocchio tip - ikviewer tip| over random chain poses (angles in +-pi)."""
        return chain_tip_gap(self, self.model.createData(), n_poses, seed)


@dataclass(frozen=True)
class ClikResult:
    """What `clik` did."""

    q: np.ndarray
    iterations: int
    distance: float


def clik(pc: PinocchioChain, data: pin.Data, q0: np.ndarray, target: np.ndarray,
         epsilon: float = 1e-3, max_iterations: int = 500, damping: float = 0.03,
         max_angle_step_deg: float = 45.0) -> ClikResult:
    """Damped least-squares CLIK from `q0` to `target` (see the module docstring)."""
    model, fid = pc.model, pc.frame_id
    lam2 = (damping * pc.chain.reach) ** 2
    cap = np.radians(max_angle_step_deg)
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    eye = np.eye(3)
    q = np.array(q0, dtype=float)
    iterations = 0
    while True:
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacement(model, data, fid)
        err = target - data.oMf[fid].translation
        distance = float(np.sqrt(err @ err))
        if distance <= epsilon or iterations >= max_iterations:
            return ClikResult(q, iterations, distance)
        J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        v = J.T @ np.linalg.solve(J @ J.T + lam2 * eye, err)
        pinned = ((q <= lower) & (v < 0.0)) | ((q >= upper) & (v > 0.0))
        if pinned.any():  # joints at a limit that the step pushes further: leave them out
            J = J * ~pinned
            v = J.T @ np.linalg.solve(J @ J.T + lam2 * eye, err)
        largest = np.abs(v).max()
        if largest > cap:
            v *= cap / largest
        q = np.clip(q + v, lower, upper)
        iterations += 1
