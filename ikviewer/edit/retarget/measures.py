"""The figures a retarget reports: limb-direction angles, foot skate, planted share, limits.

- **limb angle**: per frame and mapped bone, the angle between the output bone's direction
  (to its next mapped bone, or along its tail; `transfer.Segment`) and the source's, turned
  into the target's world; mean and 95th percentile over every frame and bone, degrees.
- **foot skate** (as in the motion-generation literature): the share of frames where a foot
  (the tip of a bone with the foot role) within 5 cm of the floor (the median over frames of
  the lower foot's height) moves faster than 0.5 m/s, both scaled to the figure: 5 cm and
  0.5 m/s are taken for a 1.75 m person, so the limits are 0.05/1.75 and 0.5/1.75 of the
  figure's standing height (`kinematics.figure`).
- **rotation jump**: per bone and pair of consecutive frames, the angle of the bone's local
  rotation at frame k+1 relative to frame k (``G_parent^T G`` from the FK), degrees: a wrist
  that flips between frames shows as a jump near 180 where its source's is a few degrees.
- **planted share**: over the source's foot-contact frames (its detected plants), the share
  where the output's mapped foot moves slower than a quarter of the output figure's height
  per second.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ikviewer.edit.retarget.coherence import rotation_steps
from ikviewer.edit.retarget.transfer import Segment, direction_vectors
from ikviewer.kinematics.figure import measure_figure
from ikviewer.kinematics.fk import FKResult
from ikviewer.model.skeleton import Skeleton

REFERENCE_HEIGHT_M = 1.75  # the person the literature's 5 cm and 0.5 m/s are meant for
SKATE_HEIGHT_M = 0.05
SKATE_SPEED_M_S = 0.5
PLANTED_SPEED_HEIGHTS_S = 0.25  # a planted foot moves slower than this many heights a second


def limb_angles_deg(source: Skeleton, source_fk: FKResult, target: Skeleton,
                    target_fk: FKResult, plan: Sequence[Segment],
                    turn: np.ndarray) -> np.ndarray:
    """(F, len(plan)) angles between each mapped bone's direction and its source's, degrees
    (NaN where either direction has no length)."""
    columns = []
    for seg in plan:
        a = direction_vectors(target_fk, target, seg.target, seg.target_next)
        b = direction_vectors(source_fk, source, seg.source, seg.source_next,
                              seg.source_tip) @ turn.T
        norms = np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1)
        cosine = np.einsum("fi,fi->f", a, b) / np.where(norms > 0, norms, np.nan)
        columns.append(np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))))
    return np.stack(columns, axis=1) if columns else np.zeros((target_fk.start_world.shape[0],
                                                              0))


def rotation_jumps_deg(skeleton: Skeleton, fk: FKResult) -> np.ndarray:
    """(F - 1, n_bones) angle of each bone's local rotation at frame k + 1 relative to frame k,
    degrees (the angle is the same in any fixed frame of the bone or its parent)."""
    world = fk.rotation_bone_to_world
    parents = np.array([b.parent if not b.is_root else -1 for b in skeleton.bones])
    parent_world = np.where((parents < 0)[None, :, None, None], np.eye(3),
                            world[:, np.maximum(parents, 0)])
    local = np.swapaxes(parent_world, -1, -2) @ world
    return np.degrees(rotation_steps(local, local))


def foot_speeds(fk: FKResult, skeleton: Skeleton, feet: Sequence[str],
                frame_time_s: float) -> np.ndarray:
    """(F, len(feet)) speed of each foot's tip, file units per second."""
    tips = np.stack([fk.end_world[:, skeleton.index(name)] for name in feet], axis=1)
    if tips.shape[0] < 2:
        return np.zeros(tips.shape[:2])
    return np.linalg.norm(np.gradient(tips, frame_time_s, axis=0), axis=-1)


def foot_skate_share(skeleton: Skeleton, values: np.ndarray, fk: FKResult,
                     feet: Sequence[str], frame_time_s: float) -> float:
    """Share of frames where some foot is within 5 cm of the floor and faster than 0.5 m/s
    (both scaled to the figure, see the module docstring); 0 without feet."""
    if not feet:
        return 0.0
    figure = measure_figure(skeleton, values, fk=fk)
    per_metre = figure.height_units / REFERENCE_HEIGHT_M
    tips = np.stack([fk.end_world[:, skeleton.index(name)] for name in feet], axis=1)
    heights = tips[..., figure.up_index]
    floor = float(np.median(heights.min(axis=1)))  # the feet's floor (not a root at 0)
    low = heights - floor < SKATE_HEIGHT_M * per_metre
    fast = foot_speeds(fk, skeleton, feet, frame_time_s) > SKATE_SPEED_M_S * per_metre
    return float(np.mean(np.any(low & fast, axis=1)))


def planted_share(skeleton: Skeleton, values: np.ndarray, fk: FKResult,
                  contacts: dict[str, np.ndarray], frame_time_s: float) -> float | None:
    """Share of contact frames (rows per target foot) where that foot moves slower than a
    quarter of the figure's height per second; None without contacts."""
    rows = {foot: r for foot, r in contacts.items() if r.size}
    if not rows:
        return None
    height = measure_figure(skeleton, values, fk=fk).height_units
    limit = PLANTED_SPEED_HEIGHTS_S * height
    slow = total = 0
    for foot, r in rows.items():
        speed = foot_speeds(fk, skeleton, [foot], frame_time_s)[:, 0]
        slow += int(np.count_nonzero(speed[r] < limit))
        total += r.size
    return slow / total


def limit_breaks(skeleton: Skeleton, values: np.ndarray, tolerance: float = 1e-9) -> int:
    """Number of (frame, DOF) values outside the limits the skeleton declares."""
    limits = skeleton.limits()
    if limits.size == 0:
        return 0
    below = values < limits[:, 0] - tolerance
    above = values > limits[:, 1] + tolerance
    return int(np.count_nonzero(below | above))
