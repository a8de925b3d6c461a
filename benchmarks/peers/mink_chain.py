"""mink's differential IK loop on one ikviewer chain, position only, for the chain benchmark.

The model is `peers.mjcf`'s MJCF of the skeleton with only the chain's DOFs as joints (every
other DOF left out, i.e. held at its rest value 0, which is the identity) and only the bones
from the root to the chain's end (the other branches do not move the tip): the same bodies,
offsets, axes, joint order and limits as the full model whose FK `peers.mjcf` checks, so
``qpos`` is exactly the chain's DOFs and mink moves nothing else. `MinkChain.check_fk`
compares the tip site with ikviewer's FK.

`solve` is mink's standard loop (as in `peers.mink_goals`): one ``FrameTask`` on the end bone's
tip site, ``position_cost = 1``, ``orientation_cost = 0`` (its target rotation is the
identity and unused), a ``ConfigurationLimit`` on the joint ranges (ikviewer's limits where
both bounds are finite, as for the Pinocchio peer; mink's default gain 0.95 of the way to a
limit per step), and per iteration ``solve_ik`` (one QP over the chain's DOFs, ``dt = 1`` so
the step is a full Gauss-Newton step) then ``integrate_inplace`` (which also runs MuJoCo's
kinematics). ``solve_ik``'s Levenberg-Marquardt ``damping`` is ikviewer's, ``(0.03 x the
chain's reach)^2``: with position cost 1 and no active limit the QP's solution is then the same
damped least-squares step ``J^T (J J^T + lambda^2 I)^-1 e`` that ikviewer's dls and the
Pinocchio loop take, up to mink's frame error (the SE(3) log in the tip frame, whose
translation part differs from the plain position error away from the target). No step cap,
no line search, no restart. It stops when the tip (MuJoCo's kinematics) is within `epsilon` of
the target or after `max_iterations`.
"""

from __future__ import annotations

from dataclasses import dataclass

import mink
import mujoco
import numpy as np

from ikviewer.ik import Chain
from peers import ChainValues, chain_tip_gap
from peers.mjcf import joint_name, skeleton_to_mjcf, tip_site


@dataclass(frozen=True, eq=False)
class MinkChain(ChainValues):
    """A chain as a MuJoCo model for mink.

    Attributes:
        chain: the ikviewer chain (an ancestor chain).
        model: the `mujoco.MjModel` (nq = nv = chain.n_dofs).
        site: name of the end bone's tip site.
        site_id: its id.
        dof_index: (nq,) the flat ikviewer value index of each qpos entry.
        base_values: (n_dofs,) the pose outside the chain (all zeros: the rest pose).
    """

    chain: Chain
    model: mujoco.MjModel
    site: str
    site_id: int
    dof_index: np.ndarray
    base_values: np.ndarray

    @staticmethod
    def build(chain: Chain, base_values: np.ndarray, use_limits: bool = True) -> MinkChain:
        """The model of an ancestor chain with the rest of the skeleton at `base_values`,
        which must be 0 outside the chain (the DOFs left out of the MJCF are held at 0)."""
        if chain.through_ancestor:
            raise ValueError("only ancestor chains have a fixed base")
        skeleton = chain.skeleton
        base_values = np.asarray(base_values, dtype=float)
        outside = np.ones(skeleton.n_dofs, dtype=bool)
        outside[chain.dof_indices] = False
        if np.any(base_values[outside] != 0.0):
            raise ValueError("the DOFs outside the chain must be at 0 (the rest pose)")
        path, i = [], chain.end
        while i >= 0:
            path.append(i)
            i = skeleton.bones[i].parent
        xml = skeleton_to_mjcf(skeleton, use_limits, free_dofs=chain.dof_indices, bones=path)
        model = mujoco.MjModel.from_xml_string(xml)
        if model.nq != chain.n_dofs or model.nv != chain.n_dofs:
            raise AssertionError(f"MJCF has {model.nq} qpos, the chain {chain.n_dofs} DOFs")
        flat = {joint_name(b.name, d.value): int(skeleton.dof_start[k]) + j
                for k, b in enumerate(skeleton.bones) for j, d in enumerate(b.dofs)}
        dof_index = np.empty(model.nq, dtype=int)
        for jnt in range(model.njnt):
            dof_index[model.jnt_qposadr[jnt]] = flat[model.joint(jnt).name]
        if sorted(dof_index.tolist()) != sorted(int(i) for i in chain.dof_indices):
            raise AssertionError("the MJCF joints are not the chain's DOFs")
        site = tip_site(skeleton.bones[chain.end].name)
        return MinkChain(chain, model, site, int(model.site(site).id), dof_index,
                         base_values.copy())

    def tip(self, q: np.ndarray, data: mujoco.MjData | None = None) -> np.ndarray:
        """(3,) the tip site's position by MuJoCo's kinematics."""
        data = data if data is not None else mujoco.MjData(self.model)
        data.qpos[:] = q
        mujoco.mj_kinematics(self.model, data)
        return data.site_xpos[self.site_id].copy()

    def check_fk(self, n_poses: int = 20, seed: int = 0) -> float:
        """Max |MuJoCo tip - ikviewer tip| over random chain poses (angles in +-pi)."""
        return chain_tip_gap(self, mujoco.MjData(self.model), n_poses, seed)


@dataclass(frozen=True)
class MinkChainResult:
    """What `solve` did."""

    q: np.ndarray
    iterations: int
    distance: float  # by MuJoCo's kinematics


class MinkChainSolver:
    """The configuration, task and limit of one chain, made once; `solve` runs one target."""

    def __init__(self, mc: MinkChain, solver: str = "daqp", damping: float = 0.03) -> None:
        self.mc = mc
        self.configuration = mink.Configuration(mc.model)
        self.task = mink.FrameTask(mc.site, "site", position_cost=1.0, orientation_cost=0.0)
        self.limits = [mink.ConfigurationLimit(mc.model)]
        self.solver = solver
        self.lm_damping = (damping * mc.chain.reach) ** 2

    def solve(self, q0: np.ndarray, target: np.ndarray, epsilon: float = 1e-3,
              max_iterations: int = 500) -> MinkChainResult:
        """mink's loop from `q0` to the position `target` (see the module docstring)."""
        configuration, task, sid = self.configuration, self.task, self.mc.site_id
        configuration.update(np.asarray(q0, dtype=float))
        task.set_target(mink.SE3.from_translation(np.asarray(target, dtype=float)))
        tip = configuration.data.site_xpos[sid]  # a view: updated by every integrate_inplace
        iterations = 0
        while True:
            distance = float(np.linalg.norm(tip - target))
            if distance <= epsilon or iterations >= max_iterations:
                return MinkChainResult(configuration.q.copy(), iterations, distance)
            velocity = mink.solve_ik(configuration, [task], 1.0, self.solver, self.lm_damping,
                                     limits=self.limits)
            configuration.integrate_inplace(velocity, 1.0)
            iterations += 1
