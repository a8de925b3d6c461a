"""A MuJoCo model (MJCF) equivalent to an ikviewer `Skeleton`, for comparing with mink.

ikviewer's model (`ikviewer.model.skeleton`): ``G_i = G_p C_i M_i C_i^T``, ``start_i = start_p
+ G_p (offset_i + t_i)``, ``end_i = start_i + G_i tail_i``, with ``M_i`` the product of the
bone's rotation DOFs in its ``rotation_order``. MuJoCo composes a body's frame as parent frame
x (pos, quat) x its joints in the order they are listed (a hinge turns about its axis in the
frame left by the joints before it). So body i's frame after its joints is ``F_i = G_p C_i
M_i = G_i C_i``, and:

* body i sits at ``pos = C_p^T offset_i`` with ``quat = C_p^T C_i`` in its parent body's frame
  (the world for the root: C = I there);
* its joints are one slide per translation DOF (x, y, z; axis ``C_i^T e_k``, so that it moves
  along the parent bone's axis as ``G_p t_i`` does), then one hinge per rotation DOF about its
  coordinate axis, in ``rotation_order`` (``"zyx"``: z, y, x): ``C_i M_i`` exactly;
* the root gets its own channels the same way (slides, then hinges): no free joint, so
  ``qpos`` maps one to one onto ikviewer's value vector (`Equivalent.qpos_index`);
* a site ``<bone>_tip`` at ``C_i^T tail_i`` with ``quat = C_i^T``: its position is the bone's
  ``end_world`` and its rotation matrix the bone's G (what mink's FrameTask on that site
  tracks); a site ``<bone>_start`` at the body origin;
* joint ranges are ikviewer's limits (radians, file units), on DOFs whose both bounds are
  finite; every body has a unit inertia (kinematics only, nothing is simulated).

`Equivalent.check_fk` compares MuJoCo's kinematics with ikviewer's `forward_kinematics` on
random poses. The XML builder needs numpy only; loading needs ``mujoco`` (the ``bench`` extra).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ikviewer.kinematics.fk import forward_kinematics
from ikviewer.model import Skeleton
from ikviewer.model.skeleton import Bone

if TYPE_CHECKING:
    import mujoco

_AXES = np.eye(3)


def joint_name(bone: str, dof: str) -> str:
    """The MJCF joint of one DOF, e.g. ``rhumerus:rx``."""
    return f"{bone}:{dof}"


def tip_site(bone: str) -> str:
    """The site at a bone's tip whose frame is the bone's G."""
    return f"{bone}_tip"


def start_site(bone: str) -> str:
    """The site at a bone's start point."""
    return f"{bone}_start"


def _num(x: float) -> str:
    return repr(float(x))  # shortest text that reads back to the same double


def _vec(v: np.ndarray) -> str:
    return " ".join(_num(x) for x in np.asarray(v, dtype=float).ravel())


def matrix_to_quat(rotation: np.ndarray) -> np.ndarray:
    """(w, x, y, z) unit quaternion of a rotation matrix (Shepperd's method, w >= 0)."""
    m = np.asarray(rotation, dtype=float)
    trace = np.trace(m)
    if trace > max(m[0, 0], m[1, 1], m[2, 2]):
        s = 2.0 * np.sqrt(1.0 + trace)
        q = np.array([0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s,
                      (m[1, 0] - m[0, 1]) / s])
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = np.zeros(4)
        q[0] = (m[k, j] - m[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (m[j, i] + m[i, j]) / s
        q[1 + k] = (m[k, i] + m[i, k]) / s
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def _joints_xml(bone: Bone, use_limits: bool, indent: str,
                free: Callable[[int], bool] = lambda k: True) -> list[str]:
    lines = []
    by_dof = {d.value: k for k, d in enumerate(bone.dofs)}
    order = [f"t{a}" for a in "xyz"] + [f"r{a}" for a in bone.rotation_order]
    for dof in order:
        if dof not in by_dof or not free(by_dof[dof]):
            continue
        k = by_dof[dof]
        axis = _AXES["xyz".index(dof[1])]
        kind = "slide" if dof[0] == "t" else "hinge"
        if kind == "slide":
            axis = bone.axis_rotation.T @ axis
        lower, upper = bone.limits[k]
        limit = ""
        if use_limits and np.isfinite(lower) and np.isfinite(upper):
            limit = f' range="{_num(lower)} {_num(upper)}"'
        lines.append(f'{indent}<joint name="{joint_name(bone.name, dof)}" type="{kind}" '
                     f'axis="{_vec(axis)}"{limit}/>')
    return lines


def skeleton_to_mjcf(skeleton: Skeleton, use_limits: bool = True,
                     free_dofs: Iterable[int] | None = None,
                     bones: Iterable[int] | None = None) -> str:
    """The MJCF text of the equivalent model (see the module docstring).

    `free_dofs` (flat ikviewer value indices; default all) are the DOFs that get a joint: the
    others are left out, which holds them at 0 (the rest pose: a zero translation or rotation
    is the identity). `bones` (bone indices, closed under parents; default all) are the bones
    written out, so a chain's model can drop the branches that do not carry it.
    """
    free = None if free_dofs is None else {int(i) for i in free_dofs}
    kept = None if bones is None else {int(i) for i in bones}
    lines = [f'<mujoco model="{skeleton.name}">',
             '  <compiler angle="radian" autolimits="true"/>',
             "  <worldbody>"]

    def body(i: int, parent_axis: np.ndarray, depth: int) -> None:
        bone = skeleton.bones[i]
        pad = "  " * depth
        pos = parent_axis.T @ bone.offset
        quat = matrix_to_quat(parent_axis.T @ bone.axis_rotation)
        lines.append(f'{pad}<body name="{bone.name}" pos="{_vec(pos)}" quat="{_vec(quat)}">')
        inner = pad + "  "
        lines.append(f'{inner}<inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>')
        base = int(skeleton.dof_start[i])
        lines.extend(_joints_xml(bone, use_limits, inner,
                                 (lambda k: True) if free is None else
                                 (lambda k: base + k in free)))
        c_t = bone.axis_rotation.T
        lines.append(f'{inner}<site name="{start_site(bone.name)}" pos="0 0 0" '
                     f'quat="{_vec(matrix_to_quat(c_t))}"/>')
        lines.append(f'{inner}<site name="{tip_site(bone.name)}" pos="{_vec(c_t @ bone.tail)}" '
                     f'quat="{_vec(matrix_to_quat(c_t))}"/>')
        for child in bone.children:
            if kept is not None and child not in kept:
                continue
            body(child, bone.axis_rotation, depth + 1)
        lines.append(f"{pad}</body>")

    body(0, np.eye(3), 2)
    lines += ["  </worldbody>", "</mujoco>"]
    return "\n".join(lines) + "\n"


@dataclass(frozen=True, eq=False)
class Equivalent:
    """A compiled MuJoCo model of a skeleton and the map between the two pose vectors.

    Attributes:
        skeleton: the ikviewer skeleton.
        model: the `mujoco.MjModel`.
        qpos_index: (n_dofs,) int, the qpos address of each ikviewer value.
        tip_site_ids: (n_bones,) int, the site id of each bone's tip site.
        start_site_ids: (n_bones,) int, the site id of each bone's start site.
    """

    skeleton: Skeleton
    model: mujoco.MjModel
    qpos_index: np.ndarray
    tip_site_ids: np.ndarray
    start_site_ids: np.ndarray

    @staticmethod
    def build(skeleton: Skeleton, use_limits: bool = True) -> Equivalent:
        """Compile `skeleton_to_mjcf` (needs ``mujoco``)."""
        import mujoco

        model = mujoco.MjModel.from_xml_string(skeleton_to_mjcf(skeleton, use_limits))
        if model.nq != skeleton.n_dofs:
            raise AssertionError(f"MJCF has {model.nq} qpos, the skeleton {skeleton.n_dofs} DOFs")
        qpos_index = np.array([model.joint(joint_name(b.name, d.value)).qposadr[0]
                               for b in skeleton.bones for d in b.dofs], dtype=int)
        tips = np.array([model.site(tip_site(b.name)).id for b in skeleton.bones], dtype=int)
        starts = np.array([model.site(start_site(b.name)).id for b in skeleton.bones], dtype=int)
        return Equivalent(skeleton, model, qpos_index, tips, starts)

    def to_qpos(self, values: np.ndarray) -> np.ndarray:
        """(nq,) MuJoCo qpos of ikviewer `values` (n_dofs,)."""
        qpos = np.zeros(self.model.nq)
        qpos[self.qpos_index] = values
        return qpos

    def from_qpos(self, qpos: np.ndarray) -> np.ndarray:
        """(n_dofs,) ikviewer values of a MuJoCo `qpos`."""
        return np.asarray(qpos, dtype=float)[self.qpos_index].copy()

    def fk(self, values: np.ndarray, data: mujoco.MjData | None = None):
        """(start (n_bones, 3), end (n_bones, 3), G (n_bones, 3, 3)) by MuJoCo's kinematics."""
        import mujoco

        if data is None:
            data = mujoco.MjData(self.model)
        data.qpos[:] = self.to_qpos(values)
        mujoco.mj_kinematics(self.model, data)
        start = data.site_xpos[self.start_site_ids].copy()
        end = data.site_xpos[self.tip_site_ids].copy()
        rotation = data.site_xmat[self.tip_site_ids].reshape(-1, 3, 3).copy()
        return start, end, rotation

    def check_fk(self, n_poses: int = 20, seed: int = 0, translation: float = 10.0) -> float:
        """Max difference between MuJoCo's and ikviewer's FK (starts, tips in file units,
        rotation matrix entries) over `n_poses` random poses: rotations uniform in
        [-pi, pi], translations in [-translation, translation]."""
        import mujoco

        rng = np.random.default_rng(seed)
        rotation_mask = self.skeleton.rotation_mask()
        data = mujoco.MjData(self.model)
        worst = 0.0
        for _ in range(n_poses):
            values = np.where(rotation_mask,
                              rng.uniform(-np.pi, np.pi, self.skeleton.n_dofs),
                              rng.uniform(-translation, translation, self.skeleton.n_dofs))
            ours = forward_kinematics(self.skeleton, values)
            start, end, rotation = self.fk(values, data)
            worst = max(worst,
                        float(np.abs(start - ours.start_world).max()),
                        float(np.abs(end - ours.end_world).max()),
                        float(np.abs(rotation - ours.rotation_bone_to_world).max()))
        return worst
