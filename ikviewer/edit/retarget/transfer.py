"""Direction transfer: the source's motion on the target's skeleton, frame by frame.

With G the world rotation of a bone (identity for every bone in its rest pose, see
`ikviewer.model.skeleton`), for a mapped target bone t driven by source bone s:

1. Rest alignment, once: ``Q`` turns the target's rest *body frame* (up: hips to head; across:
   right to left upper leg) onto the source's, so a rest lying along +X or facing another way
   needs no fixing; ``P_t`` is the smallest rotation taking ``Q d_t`` onto ``d_s``, the rest
   directions of the two bones (from the bone's start to the start of the next mapped bone
   down its limb or chain, or along its own tail at the end of one). ``R_t = P_t Q``.
2. Per frame: ``G_t = S W G_s R_t``. ``W`` turns the source's world onto the target's (its up
   axis onto the target's, y or z, `ikviewer.kinematics.figure`), ``G_s R_t`` carries the
   source's rotation with its twist, and the swing ``S`` (smallest rotation) makes the bone
   point exactly where the source's does at that frame, ``W (p_s' - p_s)``, even when the
   source has bones between s and s' that bend.
3. (`candidates`) Local rotations ``G_parent^T G_t`` are split into the bone's rotation
   DOFs (Euler angles in its order; a bone with one or two DOFs gets the closest rotation
   they can make, by a few Gauss-Newton steps on the rotation's log) and clamped into its
   limits; each child is then built on its parent's realised rotation. Unmapped bones keep
   their rest local rotation.
   The direction is what must transfer; the twist is the source's only where the target can
   hold it. A source whose joint frames are not its bones' rest frames (LaFAN1, Bandai-Namco:
   rest along +X, 90-180 degree rotations in every frame) carries twists a CMU ASF's limits
   cannot hold (a half turn about the femur's own axis), and clamping such a rotation turns
   the whole limb. So a bone with limits has more candidates: the twist-free local
   rotation (its rest direction turned onto the desired one by the smallest rotation in the
   parent's realised frame: no twist relative to the target's rest) and, when a mapped child
   has a single rotation DOF (a knee, an elbow), the two hinge-aligned ones (pointing the
   bone the same way, turned about it so that the child's axis can bend the child onto its
   desired direction; faded into the twist-free one as the child straightens, where the
   plane of the bend is not defined). All are clamped; the cost of a candidate at a frame
   is the angle it points the bone off, plus each mapped child's at the better of its own
   carried and twist-free rotations (the carried one is preferred by half a degree), and the
   candidates are chosen along the whole clip at once (`coherence.steady_path`), a degree of
   rotation between two frames costing a degree of that angle, so that a bone does not flip
   between candidates frame by frame. Bones without limits keep the carried rotation. An end
   bone without a direction (its source's tail has no length) keeps its source rotation
   relative to its nearest mapped ancestor (`_carried_below`).
4. Root path: the hips go where the source's go, scaled by the ratio of leg lengths
   (upper plus lower leg, rest pose), ``W k p_hips``: the translation DOFs of the hips, or of
   their nearest ancestor with three, take it up.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ikviewer.edit.retarget.bonemap import BoneMap
from ikviewer.edit.retarget.candidates import (
    hold_local_rotation,
    set_rotation_dofs,
    smallest_rotation,
    unit,
)
from ikviewer.kinematics.fk import FKResult, forward_kinematics_batch
from ikviewer.model.bone_names import Side
from ikviewer.model.humanoid import Humanoid, Role, humanoid_of
from ikviewer.model.skeleton import Skeleton

# Y-up to Z-up: +90 degrees about x, (x, y, z) -> (x, -z, y).
_Y_TO_Z = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
# The next role down a limb or chain (the first of these that is mapped).
_NEXT = {Role.HIPS: (Role.SPINE, Role.NECK, Role.HEAD), Role.SPINE: (Role.NECK, Role.HEAD),
         Role.NECK: (Role.HEAD,), Role.SHOULDER: (Role.UPPER_ARM,),
         Role.UPPER_ARM: (Role.FOREARM,), Role.FOREARM: (Role.HAND,),
         Role.UPPER_LEG: (Role.LOWER_LEG,), Role.LOWER_LEG: (Role.FOOT,),
         Role.FOOT: (Role.TOES,)}


def rest_values(skeleton: Skeleton) -> np.ndarray:
    """(n_dofs,) the values of the skeleton's rest pose: zeros, except the translation DOFs of
    BVH joints read as "replace", which hold the file's OFFSET there."""
    values = np.zeros(skeleton.n_dofs)
    kept = skeleton.metadata.get("bvh_file_offsets", {}) or {}
    for name, offset in kept.items():  # type: ignore[union-attr]
        bone = skeleton.bone(name)
        base = int(skeleton.dof_start[bone.index])
        for k, dof in enumerate(bone.dofs):
            if not dof.is_rotation:
                values[base + k] = offset[dof.axis]
    return values


def up_turn(source_up: int, target_up: int) -> np.ndarray:
    """(3, 3) W: the source world's up axis (1: y, 2: z) onto the target's."""
    if source_up == target_up:
        return np.eye(3)
    return _Y_TO_Z if (source_up, target_up) == (1, 2) else _Y_TO_Z.T


class Segment(NamedTuple):
    """Where a mapped target bone points, and where its source bone points.

    Attributes:
        target: the target bone.
        source: its source bone.
        target_next: the target bone its direction ends at (None: along its own tail; also
            when that bone starts where this one does: nothing to point with there).
        source_next: the source bone for that end (None: along the source bone's tail).
        source_tip: True when the source direction ends at `source_next`'s tip, not its
            start (which coincides with the bone's own: CMU's root and lowerback).
    """

    target: str
    source: str
    target_next: str | None
    source_next: str | None
    source_tip: bool


def _next_mapped(humanoid: Humanoid, bone: str, pairs: dict[str, str],
                 skeleton: Skeleton) -> str | None:
    """The first mapped bone down `bone`'s chain or limb (a descendant), or None."""
    role = humanoid.roles.get(bone)
    if role is None:
        return None
    candidates = [name for name in humanoid.chain(role.role, role.side)
                  if humanoid.roles[name].index > role.index]
    for follower in _NEXT.get(role.role, ()):
        side = role.side if follower not in (Role.SPINE, Role.NECK, Role.HEAD) else None
        candidates += list(humanoid.chain(follower, side))
    index = skeleton.index(bone)
    for name in candidates:
        if name in pairs and index in skeleton.ancestors(skeleton.index(name))[1:]:
            return name
    return None


def segments(source: Skeleton, target: Skeleton, bone_map: BoneMap,
             source_rest: FKResult, target_rest: FKResult) -> list[Segment]:
    """Every mapped target bone's `Segment` (target tree order)."""
    pairs = dict(bone_map.pairs)
    found_t = humanoid_of(target)
    out = []
    size_t = _size(target_rest)
    size_s = _size(source_rest)
    for t, s in pairs.items():
        t_next = _next_mapped(found_t, t, pairs, target)
        s_next = pairs[t_next] if t_next is not None else None
        if s_next is not None and source.index(s) not in source.ancestors(source.index(s_next)):
            t_next = s_next = None  # the source's pair is not below s: use the tails
        if t_next is not None and _short(target_rest, target, t, t_next, size_t):
            t_next = s_next = None  # nothing to point with (zero length): the tails, if any
        s_tip = s_next is not None and _short(source_rest, source, s, s_next, size_s)
        out.append(Segment(t, s, t_next, s_next, bool(s_tip)))
    return out


def _size(fk: FKResult) -> float:
    points = np.concatenate([fk.start_world[0], fk.end_world[0]])
    return float(np.ptp(points, axis=0).max()) or 1.0


def _short(fk: FKResult, skeleton: Skeleton, bone: str, follower: str, size: float) -> bool:
    gap = fk.start_world[0, skeleton.index(follower)] - fk.start_world[0, skeleton.index(bone)]
    return float(np.linalg.norm(gap)) < 1e-4 * size


def direction_vectors(fk: FKResult, skeleton: Skeleton, bone: str, follower: str | None,
                      tip: bool = False) -> np.ndarray:
    """(F, 3) the world vector a bone points along (to `follower`, else its own tail)."""
    index = skeleton.index(bone)
    start = fk.start_world[:, index]
    if follower is None:
        return fk.end_world[:, index] - start
    end = fk.end_world if tip else fk.start_world
    return end[:, skeleton.index(follower)] - start


def body_frame(skeleton: Skeleton, fk: FKResult) -> np.ndarray:
    """(3, 3) columns (across to the left, up, forward) of the rest pose's body."""
    found = humanoid_of(skeleton)
    start = fk.start_world[0]
    hips = found.bone(Role.HIPS)
    top = (found.bone(Role.HEAD) or (found.chain(Role.NECK) or (None,))[-1]
           or (found.chain(Role.SPINE) or (None,))[-1])
    left, right = found.bone(Role.UPPER_LEG, Side.LEFT), found.bone(Role.UPPER_LEG, Side.RIGHT)
    if hips is None or top is None or left is None or right is None:
        return np.eye(3)
    up = unit(start[skeleton.index(top)] - start[skeleton.index(hips)])
    across = start[skeleton.index(left)] - start[skeleton.index(right)]
    across = unit(across - np.dot(across, up) * up)
    if not (np.linalg.norm(up) > 0 and np.linalg.norm(across) > 0):
        return np.eye(3)
    return np.stack([across, up, np.cross(across, up)], axis=1)


def leg_length(skeleton: Skeleton, fk: FKResult) -> float | None:
    """Mean over the sides of upper plus lower leg length at rest (file units), or None."""
    found = humanoid_of(skeleton)
    start = fk.start_world[0]
    lengths = []
    for side in Side:
        chain = [found.bone(role, side) for role in (Role.UPPER_LEG, Role.LOWER_LEG, Role.FOOT)]
        if None in chain:
            continue
        p = [start[skeleton.index(name)] for name in chain]
        lengths.append(np.linalg.norm(p[1] - p[0]) + np.linalg.norm(p[2] - p[1]))
    return float(np.mean(lengths)) if lengths else None


class Transfer(NamedTuple):
    """The direction transfer's result.

    Attributes:
        values: (F, n_dofs) target values (radians, target file units).
        world_turn: (3, 3) W, source world to target world.
        scale: k, target units per source unit along the root path (leg-length ratio).
        segments: the mapped bones' directions (for the measures).
        notes: what could not be transferred.
    """

    values: np.ndarray
    world_turn: np.ndarray
    scale: float
    segments: list[Segment]
    notes: tuple[str, ...]


def transfer(source: Skeleton, source_frames: np.ndarray, target: Skeleton,
             bone_map: BoneMap, source_up: int, target_up: int) -> Transfer:
    """The source frames on the target skeleton (the module docstring's steps 1-4)."""
    frames = np.asarray(source_frames, dtype=float)
    count = frames.shape[0]
    src = forward_kinematics_batch(source, frames)
    src_rest = forward_kinematics_batch(source, rest_values(source)[None])
    rest_t = rest_values(target)
    tgt_rest = forward_kinematics_batch(target, rest_t[None])
    turn = up_turn(source_up, target_up)
    align = body_frame(source, src_rest) @ body_frame(target, tgt_rest).T  # Q
    plan = segments(source, target, bone_map, src_rest, tgt_rest)
    aims, turns, relative, chosen = {}, {}, {}, {}
    for seg in sorted(plan, key=lambda seg: target.index(seg.target)):  # parents first
        ancestors = (target.bones[a].name for a in target.ancestors(target.index(seg.target))[1:])
        held_by = next((a for a in ancestors if a in turns), None)
        aims[seg.target], own = _wanted_rotation(seg, source, target, src, src_rest, tgt_rest,
                                                 turn, align)
        if own is not None:
            turns[seg.target] = own
        elif held_by is not None:
            relative[seg.target] = (held_by, _carried_below(seg, turn, src, source,
                                                            turns[held_by]))
    values = np.tile(rest_t, (count, 1))
    world = np.zeros((count, target.n_bones, 3, 3))
    for bone in target.bones:
        parent = np.tile(np.eye(3), (count, 1, 1)) if bone.is_root else world[:, bone.parent]
        if bone.name not in aims:
            local = np.broadcast_to(np.eye(3), (count, 3, 3))  # rest local rotation
            world[:, bone.index] = parent @ set_rotation_dofs(bone, target, local, values)
            continue
        if bone.name in relative:
            held_by, carried = relative[bone.name]
            dropped = chosen[held_by] @ np.swapaxes(aims[held_by][0], -1, -2)
            aims[bone.name] = (dropped @ carried, None, None)
        children = [(target.bones[c], aims[target.bones[c].name]) for c in bone.children
                    if target.bones[c].name in aims]
        local, chosen_local = hold_local_rotation(bone, target, aims[bone.name], parent, children,
                                              values)
        world[:, bone.index] = parent @ local
        chosen[bone.name] = parent @ chosen_local
    notes = []
    scale = _place_root(source, target, src, src_rest, tgt_rest, turn, values, notes)
    return Transfer(values, turn, scale, plan, tuple(notes))


def _wanted_rotation(seg: Segment, source: Skeleton, target: Skeleton, src: FKResult,
                     src_rest: FKResult, tgt_rest: FKResult, turn: np.ndarray,
                     align: np.ndarray
                     ) -> tuple[tuple[np.ndarray, np.ndarray | None, np.ndarray | None],
                                np.ndarray | None]:
    """(F, 3, 3) the world rotation the target bone should have (steps 1-2), with the
    bone's rest direction d_t (3,) and the (F, 3) unit world directions it should point
    along (both None when the bone has no direction: the twist transfer alone, with the
    body alignment Q for R_t; see `_carried_below` for the bones below one with a
    direction); and the bone's swing S (F, 3, 3) and rest turn R_t (3, 3), None without a
    direction."""
    d_t = unit(direction_vectors(tgt_rest, target, seg.target, seg.target_next)[0])
    d_s = unit(direction_vectors(src_rest, source, seg.source, seg.source_next,
                                  seg.source_tip)[0])
    g_source = src.rotation_bone_to_world[:, source.index(seg.source)]
    if not (np.linalg.norm(d_t) > 0 and np.linalg.norm(d_s) > 0):
        return (turn @ g_source @ align, None, None), None
    rest_turn = smallest_rotation(align @ d_t, d_s) @ align  # R_t
    carried = turn @ g_source @ rest_turn
    desired = unit(direction_vectors(src, source, seg.source, seg.source_next,
                                      seg.source_tip) @ turn.T)
    current = carried @ d_t
    moving = np.linalg.norm(desired, axis=-1) > 0
    aim = np.where(moving[:, None], desired, current)
    swing = np.where(moving[:, None, None], smallest_rotation(current, aim), np.eye(3))
    return (swing @ carried, d_t, aim), (swing, rest_turn)


def _carried_below(seg: Segment, turn: np.ndarray, src: FKResult, source: Skeleton,
                   held: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """(F, 3, 3) the world rotation wanted for a bone without a direction (an end bone whose
    source tail has no length: Bandai-Namco's hands, head and toes; the CMU BVH's hands) below
    a mapped bone with one: its source rotation carried with that bone's swing and rest turn,
    ``S_a W G_s R_a``, so that it keeps its source's rotation relative to the bone above.
    Carried with the body alignment Q alone, it kept the offset between the two skeletons' rest
    frames of the bone above: Bandai-Namco's toes wanted a rotation far outside CMU's rx range
    and flipped between its ends. Where the bone above took its twist-free candidate, the
    twist that one dropped is dropped here too (the caller's ``dropped``); the twist its
    limits could not hold is not: a CMU wrist's ry takes up the forearm's twist."""
    swing, rest_turn = held
    return swing @ turn @ src.rotation_bone_to_world[:, source.index(seg.source)] @ rest_turn


def _place_root(source: Skeleton, target: Skeleton, src: FKResult, src_rest: FKResult,
                tgt_rest: FKResult, turn: np.ndarray, values: np.ndarray,
                notes: list[str]) -> float:
    """Step 4 in place on `values`; returns the scale k."""
    found_s, found_t = humanoid_of(source), humanoid_of(target)
    hips_s, hips_t = found_s.bone(Role.HIPS), found_t.bone(Role.HIPS)
    legs_s, legs_t = leg_length(source, src_rest), leg_length(target, tgt_rest)
    if legs_s and legs_t:
        scale = legs_t / legs_s
    else:
        scale = _size(tgt_rest) / _size(src_rest)
        notes.append("no legs found on both skeletons: the root path is scaled by the "
                     "figures' sizes")
    if hips_s is None or hips_t is None:
        notes.append("no hips found: the root path is not transferred")
        return scale
    carrier = next((b for b in [target.index(hips_t), *target.ancestors(target.index(hips_t))]
                    if sum(not d.is_rotation for d in target.bones[b].dofs) == 3), None)
    if carrier is None:
        notes.append(f"the target has no translation DOFs above {hips_t}: its root stays put")
        return scale
    desired = scale * src.start_world[:, source.index(hips_s)] @ turn.T
    now = forward_kinematics_batch(target, values)
    shift = desired - now.start_world[:, target.index(hips_t)]
    bone = target.bones[carrier]
    parent = (np.eye(3) if bone.is_root else now.rotation_bone_to_world[:, bone.parent])
    local_shift = np.einsum("fji,fj->fi", np.broadcast_to(parent, shift.shape + (3,)), shift)
    base = int(target.dof_start[carrier])
    for k, dof in enumerate(bone.dofs):
        if not dof.is_rotation:
            values[:, base + k] += local_shift[:, dof.axis]
    return scale
