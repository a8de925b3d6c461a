"""Plants you can shape: a plant's frames set (its ends dragged on the timeline, or typed),
"Plant here" on either foot (by the humanoid roles of `ikviewer.model.humanoid`), and the
toe pivot: the plant moves to the foot's toe bone, so the toe stays while the heel lifts.
Each is one undo step of the clip edit."""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

from ikviewer.viewer.actions.clip import _clip_do, add_plant_here
from ikviewer.viewer.state import AppState


class PlantFoot(NamedTuple):
    """A foot that can be planted: its bone, side ("left", "right" or "") and toe bone."""

    bone: str
    side: str
    toe: str | None


def plant_feet(state: AppState) -> list[PlantFoot]:
    """The skeleton's feet, left then right, with their toe bones: the humanoid roles, else
    the viewer's foot names (then no toe is known)."""
    from ikviewer.model.bone_names import Side
    from ikviewer.model.humanoid import Role, humanoid_of
    from ikviewer.viewer.actions.clip import foot_bones

    skeleton = state.session.document.skeleton
    body = humanoid_of(skeleton)
    feet = []
    for side in (Side.LEFT, Side.RIGHT):
        foot = body.bone(Role.FOOT, side)
        if foot is not None:
            feet.append(PlantFoot(foot, side.value, body.bone(Role.TOES, side)))
    if feet:
        return feet
    return [PlantFoot(name, "", None) for name in foot_bones(state)]


def toe_pivot_bone(state: AppState, bone: str) -> str | None:
    """The toe bone of the foot `bone` (for the toe pivot), or None."""
    return next((f.toe for f in plant_feet(state) if f.bone == bone), None)


def foot_of_toe(state: AppState, bone: str) -> str | None:
    """The foot whose toe is `bone`, or None."""
    return next((f.bone for f in plant_feet(state) if f.toe == bone), None)


def plant_foot_here(state: AppState, bone: str, half_frames: int = 10) -> bool:
    """"Plant here" for any foot (or any bone): `bone` over the current frame +- 10."""
    if not state.session.document.skeleton.has_bone(bone):
        state.ui.error_message = f"no bone {bone!r} to plant"
        return False
    return add_plant_here(state, bone, half_frames)


def set_plant_range(state: AppState, index: int, first: int, last: int) -> bool:
    """Plant `index` holds over frames `first`..`last` (file numbers, cut to the clip, at
    least one frame), one undo step; False when nothing changed or it does not fit (the
    reason shown)."""
    from ikviewer.edit.commands import replace_plant

    clip_edit = state.session.clip_edit
    if clip_edit is None or not 0 <= index < len(clip_edit.edit.plants):
        return False
    numbers = state.session.document.clip.frame_numbers
    first = int(min(max(first, numbers[0]), numbers[-1]))
    last = int(min(max(last, numbers[0]), numbers[-1]))
    if last < first:
        first, last = last, first
    plant = clip_edit.edit.plants[index]
    if (first, last) == (plant.first, plant.last):
        return False
    new = dataclasses.replace(plant, first=first, last=last)
    return _clip_do(state, replace_plant(clip_edit.edit, index, new),
                    f"plant {index} frames {first}..{last}")


def set_plant_toe_pivot(state: AppState, index: int, on: bool) -> bool:
    """Plant `index` on the foot's toe (on: the toe tip stays, the heel may lift) or back on
    the foot; one undo step. False (said) when the foot has no toe bone."""
    from ikviewer.edit.commands import replace_plant

    clip_edit = state.session.clip_edit
    if clip_edit is None or not 0 <= index < len(clip_edit.edit.plants):
        return False
    plant = clip_edit.edit.plants[index]
    bone = toe_pivot_bone(state, plant.bone) if on else foot_of_toe(state, plant.bone)
    if bone is None:
        if on and foot_of_toe(state, plant.bone) is None:
            state.ui.error_message = f"{plant.bone} has no toe bone to pivot on"
        return False
    new = dataclasses.replace(plant, bone=bone)
    label = f"plant {index} on {bone}" + (" (toe pivot)" if on else "")
    return _clip_do(state, replace_plant(clip_edit.edit, index, new), label)
