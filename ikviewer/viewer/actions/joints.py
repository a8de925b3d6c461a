"""Direct joint editing and pose operations: a joint value typed or dragged in the Angles
section, and the bone menu's Reset to rest, Copy pose, Paste pose and Mirror pose.

Each is one undo step. On a single pose the values change and the IK's handles follow the
new pose. At a frame of a clip the change becomes a key, as a released drag does: the key
holds the world rotation of every bone whose values changed (an orientation goal), with
their unchanged ancestors fixed, so the solve at the key frame gives the new pose and the
window fades the change in and out by pose (`KEY_WINDOW_FRAMES`, or longer where the 1-degree
step bound needs it: `ikviewer.edit.fade`). A dragged value shows live on the frame and is
keyed when the drag ends (`end_joint_edit`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from ikviewer.errors import IKViewerError
from ikviewer.kinematics.fk import forward_kinematics
from ikviewer.viewer.actions.clip import (
    KEY_WINDOW_FRAMES,
    _clear_of_others,
    _rest_on_key,
    key_index_at,
)
from ikviewer.viewer.actions.goals import _anchor_goals
from ikviewer.viewer.actions.history import _track_edit, begin_edit, snapshot
from ikviewer.viewer.actions.keying import key_in_background
from ikviewer.viewer.actions.pose import ball_to_effector
from ikviewer.viewer.actions.solve import _refresh_fk, _unsettle
from ikviewer.viewer.state import AppState

JOINT_EDIT_LABEL = "joint angle"


def dof_display_scale(dof: object) -> float:
    """Degrees per stored unit for a rotation DOF (values are radians), 1 for a translation."""
    return 180.0 / math.pi if str(getattr(dof, "value", dof)).startswith("r") else 1.0


def _show_values(state: AppState, values: np.ndarray) -> None:
    """Show `values` on the current frame; the handles move onto the new pose (so the IK
    does not pull it back)."""
    session = state.session
    session.document.values = np.array(values, dtype=float)
    session.document.store()
    _unsettle(state)
    _refresh_fk(state)
    if session.goals_mode:
        _anchor_goals(state)
    else:
        ball_to_effector(state)


def _on_clip(state: AppState) -> bool:
    return state.session.clip_edit is not None


def set_joint_value(state: AppState, bone: str, dof: int, value_display: float) -> bool:
    """The Angles section: set DOF `dof` (its index in the bone's DOFs) of `bone` to
    `value_display` (degrees for rotations, file units for translations), clamped into the
    joint's limits with a note; a drag is one undo step. On a clip the value shows live and
    `end_joint_edit` keys it. False when nothing changed or the bone is unknown."""
    document = state.session.document
    skeleton = document.skeleton
    if not skeleton.has_bone(bone) or not math.isfinite(value_display):
        return False
    index = skeleton.index(bone)
    dofs = skeleton.bones[index].dofs
    if not 0 <= dof < len(dofs):
        return False
    column = skeleton.dof_start[index] + dof
    scale = dof_display_scale(dofs[dof])
    low, high = (float(v) for v in skeleton.limits()[column])
    name = f"{bone} {dofs[dof].value}"
    value = value_display / scale
    clamped = min(max(value, low), high)
    if clamped != value:
        state.ui.info_message = (f"{name}: {value_display:.4g} is outside its limits "
                                 f"{low * scale:.4g} .. {high * scale:.4g}, clamped to "
                                 f"{clamped * scale:.4g}")
    if clamped == document.values[column]:
        return False
    values = document.values.copy()
    values[column] = clamped
    begin_edit(state, f"{JOINT_EDIT_LABEL} {name}", merge=True)
    state.ui.edited_bone = index
    _show_values(state, values)
    _track_edit(state)
    return True


def end_joint_edit(state: AppState) -> bool:
    """The Angles section's drag or typing ended: at a clip frame the change becomes a key
    (the live step is replaced by the key's, whose undo puts back the pose from before the
    drag). False when nothing was keyed."""
    history = state.session.undo
    if not _on_clip(state) or not history.open or not history.last_label.startswith(
            JOINT_EDIT_LABEL):
        history.seal()
        return False
    history.update(snapshot(state))
    step = history.take_open()
    if step is None or step.before.same_as(step.after) or step.before.row != (
            state.session.document.row):
        if step is not None:
            history.begin(step.label, step.before)
            history.update(step.after)
            history.seal()
        return False
    new_values = state.session.document.values.copy()
    state.session.document.values = step.before.values.copy()
    state.session.document.store()

    def keep_frame_edit(state: AppState) -> None:
        """The key was refused (the reason shown): the frame's own edit stays."""
        _show_values(state, new_values)
        history.begin(step.label, step.before)
        history.update(snapshot(state))
        history.seal()

    done = _key_values(state, step.before.values, new_values, step.label.split(" ", 2)[-1],
                       before=step.before, refused=keep_frame_edit)
    if not done:
        keep_frame_edit(state)
    return done


def apply_pose(state: AppState, values: np.ndarray, label: str, note: str = "") -> bool:
    """Put the pose `values` on the current frame as one undo step (a key on a clip); `note`
    ends the message once it is done."""
    document = state.session.document
    values = np.asarray(values, dtype=float)
    if values.shape != document.values.shape or not np.all(np.isfinite(values)):
        state.ui.error_message = f"{label}: the pose does not fit this skeleton"
        return False
    if np.array_equal(values, document.values):
        state.ui.info_message = f"{label}: the pose is already so"
        return False
    if _on_clip(state):
        return _key_values(state, document.values.copy(), values, label, note=note)
    begin_edit(state, label)
    _show_values(state, values)
    _track_edit(state)
    state.session.undo.seal()
    state.ui.info_message = label + note
    return True


def _changed_bones(skeleton: object, old: np.ndarray, new: np.ndarray) -> list[int]:
    starts = skeleton.dof_start  # type: ignore[attr-defined]
    return [b for b in range(skeleton.n_bones)  # type: ignore[attr-defined]
            if not np.array_equal(old[starts[b]:starts[b + 1]], new[starts[b]:starts[b + 1]])]


def _key_values(state: AppState, old: np.ndarray, new: np.ndarray, label: str,
                before: object | None = None,
                refused: Callable[[AppState], None] | None = None, note: str = "") -> bool:
    """Key the current clip frame so that it shows `new` (see the module docstring);
    `refused` runs when a key solved in the background is refused (False says the rest)."""
    from ikviewer.edit.commands import add_key, replace_key
    from ikviewer.edit.data import Key, KeyGoal
    from ikviewer.edit.fade import fit_to_values
    from ikviewer.edit.resolve import resolve

    session = state.session
    document, clip_edit = session.document, session.clip_edit
    assert clip_edit is not None
    skeleton, clip = document.skeleton, document.clip
    changed = _changed_bones(skeleton, old, new)
    planted, planted_names = _planted_legs(state, document.row)
    held = [b for b in changed if b in planted]
    changed = [b for b in changed if b not in planted]
    if not changed:
        state.ui.error_message = (f"not keyed: at this frame the plants of "
                                  f"{', '.join(planted_names)} hold what changed")
        return False
    fk_new = forward_kinematics(skeleton, new)
    goals = []
    for b in changed:
        rotation = tuple(tuple(float(x) for x in row) for row in fk_new.rotation_bone_to_world[b])
        position = None
        if b == 0 and any(not d.is_rotation for d in skeleton.bones[0].dofs):
            position = tuple(float(x) for x in fk_new.end_world[0])
        goals.append(KeyGoal(skeleton.bones[b].name, position, rotation))
    changed_set = set(changed)
    fixed = {skeleton.bones[a].name for b in changed for a in skeleton.ancestors(b)[1:]
             if a not in changed_set and a != 0 and skeleton.bones[a].dofs
             and a not in planted}
    root = "free" if 0 in changed_set else "fixed"
    row, last = document.row, clip.n_frames - 1
    frame = int(clip.frame_numbers[row])
    index = key_index_at(state, frame)
    if index is None:
        key = Key(frame, min(KEY_WINDOW_FRAMES, row), min(KEY_WINDOW_FRAMES, last - row),
                  tuple(goals), None, tuple(sorted(fixed)), root, fade="pose")
        fitted = fit_to_values(clip, key, new)
        key = dataclasses.replace(key, before=fitted.before, after=fitted.after)
        key = _clear_of_others(key, row, clip_edit.edit, clip)
        fitted = fitted._replace(before=key.before, after=key.after)
        command = add_key(clip_edit.edit, key)
    else:
        old_key = clip_edit.edit.keys[index]
        names = {g.bone for g in goals}
        moved = {skeleton.bones[d].name for d in range(skeleton.n_bones)
                 if changed_set & set(skeleton.ancestors(d))}
        kept = tuple(g for g in old_key.goals if g.bone not in names and g.bone not in moved)
        fixed |= set(old_key.fixed)
        fixed -= names
        root = "free" if "free" in (root, old_key.root) else old_key.root
        key = dataclasses.replace(old_key, goals=kept + tuple(goals),
                                  fixed=tuple(sorted(fixed)), root=root, fade="pose")
        fitted = fit_to_values(clip, key, new)
        key = _clear_of_others(
            dataclasses.replace(key, before=fitted.before, after=fitted.after), row,
            clip_edit.edit.with_key(index, None), clip)
        fitted = fitted._replace(before=key.before, after=key.after)
        command = replace_key(clip_edit.edit, index, key)
    try:
        resolve(command.apply(clip_edit.edit), clip)
    except IKViewerError as error:
        state.ui.error_message = f"not keyed: {error}"
        return False

    def keyed(state: AppState) -> None:
        missed = _rest_on_key(state)
        state.ui.info_message = f"{label}: keyed at frame {frame}" + (
            f" (the plants of {', '.join(planted_names)} keep {len(held)} bone"
            f"{'s' * (len(held) != 1)} of the leg as planted)" if held else "") + note + (
            f"; {fitted.note()}" if fitted.frames_needed > KEY_WINDOW_FRAMES else "") + (
            f"; {missed}" if missed else "")

    return key_in_background(state, command, f"key {label} at frame {frame}",
                             snapshot(state) if before is None else before, then=keyed,
                             refused=refused)


def _planted_legs(state: AppState, row: int) -> tuple[set[int], list[str]]:
    """The bones the plants active at clip row `row` hold (each planted bone and its parents
    up to, not including, the root: the plant moves them), and the planted bones' names.
    A pose key leaves them to the plant (two goals on one bone in one frame contradict)."""
    from ikviewer.edit.resolve import resolve

    clip_edit = state.session.clip_edit
    skeleton = state.session.document.skeleton
    if clip_edit is None or not clip_edit.edit.plants:
        return set(), []
    resolved = resolve(clip_edit.edit, state.session.document.clip)
    bones: set[int] = set()
    names: list[str] = []
    for plant, act in zip(resolved.edit.plants, resolved.plants, strict=True):
        if act.rows.size and act.rows[0] <= row <= act.rows[-1]:
            index = skeleton.index(plant.bone)
            bones |= set(skeleton.ancestors(index)[:-1])
            names.append(plant.bone)
    return bones, sorted(set(names))


# ---- the bone menu's pose operations --------------------------------------------------------
def reset_bone_to_rest(state: AppState, bone: str) -> bool:
    """Bone menu "Reset to rest": the bone's rotation DOFs back to zero (its rest)."""
    skeleton = state.session.document.skeleton
    if not skeleton.has_bone(bone):
        return False
    index = skeleton.index(bone)
    values = state.session.document.values.copy()
    for k, dof in enumerate(skeleton.bones[index].dofs):
        if dof.is_rotation:
            values[skeleton.dof_start[index] + k] = 0.0
    done = apply_pose(state, values, f"reset {bone} to rest")
    if done:
        state.ui.edited_bone = index
    return done


def reset_pose_to_rest(state: AppState) -> bool:
    """Bone menu "Reset pose to rest": every rotation to zero; the root stays where it is."""
    skeleton = state.session.document.skeleton
    values = state.session.document.values.copy()
    values[skeleton.rotation_mask()] = 0.0
    return apply_pose(state, values, "reset the pose to rest")


def copy_pose(state: AppState) -> None:
    """Bone menu "Copy pose": every bone's rotation values, by bone name, to the clipboard."""
    document = state.session.document
    skeleton = document.skeleton
    copied = {}
    for bone in skeleton.bones:
        columns = [skeleton.dof_start[bone.index] + k for k, d in enumerate(bone.dofs)
                   if d.is_rotation]
        if columns:
            copied[bone.name] = (tuple(d.value for d in bone.dofs if d.is_rotation),
                                 document.values[columns].copy())
    state.ui.pose_clipboard = copied
    where = f" (frame {document.frame})" if document.frame is not None else ""
    state.ui.info_message = f"copied the pose{where}: {len(copied)} bones"


def paste_pose(state: AppState) -> bool:
    """Bone menu "Paste pose": the copied rotations onto the bones of the same names and
    DOFs (another frame, or another skeleton with the same names); the root stays put."""
    copied = state.ui.pose_clipboard
    if not copied:
        state.ui.error_message = "nothing copied: Copy pose first"
        return False
    skeleton = state.session.document.skeleton
    values = state.session.document.values.copy()
    pasted = 0
    for bone in skeleton.bones:
        entry = copied.get(bone.name)
        mine = tuple(d.value for d in bone.dofs if d.is_rotation)
        if entry is None or entry[0] != mine:
            continue
        columns = [skeleton.dof_start[bone.index] + k for k, d in enumerate(bone.dofs)
                   if d.is_rotation]
        values[columns] = entry[1]
        pasted += 1
    if not pasted:
        state.ui.error_message = "the copied pose has no bone of this skeleton"
        return False
    return apply_pose(state, values, "paste pose")


def mirror_partners(skeleton: object) -> np.ndarray:
    """Each bone's left/right partner by name (`ikviewer.model.bone_names`)."""
    from ikviewer.kinematics.mirror import partner_indices
    from ikviewer.model.bone_names import mirror_names

    def build() -> np.ndarray:
        pairs = mirror_names(list(skeleton.names))  # type: ignore[attr-defined]
        return partner_indices(skeleton, pairs.get)  # type: ignore[arg-type]

    return skeleton.cached("viewer.mirror_partners", build)  # type: ignore[attr-defined]


def mirror_pose(state: AppState) -> bool:
    """Bone menu "Mirror pose": left and right swap, reflected in the body's sagittal plane
    (`ikviewer.kinematics.mirror`); the root stays put. Refused (said) when no bone has a
    partner by name."""
    from ikviewer.kinematics.mirror import mirror_pose as mirrored

    document = state.session.document
    skeleton = document.skeleton
    partners = mirror_partners(skeleton)
    if np.all(partners == np.arange(skeleton.n_bones)):
        state.ui.error_message = "no left/right bone names to mirror"
        return False
    result = mirrored(skeleton, document.values, partners, _up_world(state))
    values = np.clip(result.values, *skeleton.limits().T)
    outside = int(np.count_nonzero(values != result.values))
    note = (f" ({outside} value{'s' * (outside != 1)} clamped into the joint limits)"
            if outside else "")
    return apply_pose(state, values, "mirror pose", note=note)


def _up_world(state: AppState) -> np.ndarray:
    """The world's up direction for this clip (the document's: ``--up`` or measured from the
    motion, `ikviewer.kinematics.figure`: Y or Z)."""
    from ikviewer.viewer.camera import up_vector

    return up_vector(state.session.document.up_axis)
