"""Maps raw mouse and keyboard events onto the camera, the ball drag and bone picking.

Every handler takes plain values (window pixels, glfw button/key/modifier codes) and whether
ImGui wants the mouse/keyboard, so the behaviour is tested without a window. The drag plane
passes through the ball facing the camera: the grabbed point stays exactly under the cursor.
"""

from __future__ import annotations

import numpy as np

from ikviewer.viewer import actions
from ikviewer.viewer.handles import Handle
from ikviewer.viewer.picking import Hit, HitKind, drag_plane_point, pick
from ikviewer.viewer.state import AppState
from ikviewer.viewer.ui import Drag, DragMode, HoverCache

# glfw's codes (glfw.MOUSE_BUTTON_LEFT, glfw.MOD_SHIFT, glfw.KEY_SPACE...), spelled out so
# that this module (and its tests) need no glfw library.
MOUSE_LEFT, MOUSE_RIGHT, MOUSE_MIDDLE = 0, 1, 2
MOD_SHIFT, MOD_CONTROL, MOD_ALT, MOD_SUPER = 0x1, 0x2, 0x4, 0x8
KEY_SPACE, KEY_ESCAPE, KEY_F, KEY_Q, KEY_R, KEY_P = 32, 256, 70, 81, 82, 80
KEY_RIGHT, KEY_LEFT, KEY_F1, KEY_Y, KEY_Z, KEY_S = 262, 263, 290, 89, 90, 83
DEPTH_FACTOR_PER_WHEEL_STEP = 1.08


def bone_pick_radius(state: AppState) -> np.ndarray | float:
    """Per-bone capsule radius for hover and click picking (world, file units)."""
    from ikviewer.viewer.scene import skeleton_size

    if state.view.scene is not None:
        return state.view.scene.pick_radius
    return 2.0 * state.view.display.min_bone_radius * skeleton_size(
        state.session.document.loaded.skeleton)


def _ray(state: AppState, x_px: float, y_px: float):  # noqa: ANN202 - camera.Ray
    return state.view.camera.ray((x_px, y_px), state.view.viewport_px)


def hit_at(state: AppState, x_px: float, y_px: float, bones_only: bool = False,
           handles: list[Handle] | None = None) -> Hit | None:
    """What is under the window pixel (x_px, y_px): a handle, a bone, or None."""
    if handles is None:
        handles = actions.handles(state)
    from ikviewer.viewer.scene import bone_segments

    fk = state.session.fk
    segments = None if fk is None else bone_segments(state.session.document.skeleton, fk)
    return pick(_ray(state, x_px, y_px), handles, segments, bone_pick_radius(state),
                bones_only=bones_only)


# ---- mouse -------------------------------------------------------------------------------
def on_mouse_button(
    state: AppState, button: int, pressed: bool, mods: int, ui_wants_mouse: bool
) -> None:
    """A mouse button went down or up at `state.ui.cursor_px`."""
    if not pressed:
        _release(state, button)
        return
    if state.ui.drag is not None or ui_wants_mouse or state.ui.cursor_px is None:
        return
    x, y = state.ui.cursor_px
    shift = bool(mods & MOD_SHIFT)
    # Alt+click looks through the handles: it picks the bone under a ball (e.g. the fingers).
    through_handles = bool(mods & MOD_ALT)
    if button not in (MOUSE_LEFT, MOUSE_RIGHT, MOUSE_MIDDLE):
        return
    hit = hit_at(state, x, y, bones_only=through_handles) if button in (
        MOUSE_LEFT, MOUSE_RIGHT) else None
    if button == MOUSE_RIGHT:
        # A right-click (no drag) opens the context menu of what is under the cursor (on
        # nothing: the background's, with Balance).
        state.ui.drag = Drag(mode=DragMode.PENDING, button=button, press_px=(x, y),
                             last_px=(x, y),
                             context=hit if hit is not None else Hit(HitKind.BACKGROUND, -1))
        return
    if hit is not None and hit.kind is HitKind.HANDLE and not shift:
        _begin_handle_drag(state, hit.id, x, y)
        return
    pressed_bone = hit.id if hit is not None and hit.kind is HitKind.BONE else None
    if shift and hit is not None and hit.kind is HitKind.HANDLE:
        # Shift+click on a ball picks the bone behind it as the start bone.
        behind = hit_at(state, x, y, bones_only=True)
        pressed_bone = behind.id if behind is not None else None
    state.ui.drag = Drag(
        mode=DragMode.PENDING,
        button=button,
        press_px=(x, y),
        last_px=(x, y),
        pan=button == MOUSE_MIDDLE or (button == MOUSE_LEFT and shift),
        pressed_bone=pressed_bone,
        make_start=bool(mods & (MOD_SHIFT | MOD_CONTROL)),
    )


def _begin_handle_drag(state: AppState, handle: int, x_px: float, y_px: float) -> None:
    actions.begin_edit(state, "drag")
    target = np.array(actions.handles(state)[handle].centre_world, dtype=float)
    normal = state.view.camera.forward.copy()
    grabbed = drag_plane_point(_ray(state, x_px, y_px), target, normal)
    offset = target - grabbed if grabbed is not None else np.zeros(3)
    state.ui.drag = Drag(
        mode=DragMode.HANDLE,
        button=MOUSE_LEFT,
        handle=handle,
        press_px=(x_px, y_px),
        last_px=(x_px, y_px),
        plane_point=target,
        plane_normal=normal,
        grab_offset=offset,
        target_before=target.copy(),
        values_before=state.session.document.values.copy(),
    )
    state.ui.hover = Hit(HitKind.HANDLE, handle)


def _release(state: AppState, button: int) -> None:
    drag = state.ui.drag
    if drag is None or drag.button != button:
        return
    state.ui.drag = None
    if drag.mode is DragMode.HANDLE:
        actions.key_this_frame(state)  # on a clip: the drag becomes a key at this frame
        return
    if drag.mode is DragMode.PENDING and drag.context is not None:
        state.ui.context = drag.context
        return
    if drag.mode is DragMode.PENDING and drag.pressed_bone is not None:
        name = state.session.document.loaded.skeleton.bones[drag.pressed_bone].name
        if drag.make_start:
            actions.set_start_bone(state, name)
        else:
            actions.set_end_bone(state, name)


def on_cursor_pos(state: AppState, x_px: float, y_px: float) -> None:
    """The cursor moved to (x_px, y_px), window pixels from the top-left."""
    state.ui.cursor_px = (float(x_px), float(y_px))
    drag = state.ui.drag
    if drag is None:
        return
    if drag.mode is DragMode.HANDLE:
        _move_handle_under_cursor(state)
    elif drag.mode is DragMode.PENDING:
        if drag.moved_past_threshold(x_px, y_px):
            drag.mode = DragMode.PAN if drag.pan else DragMode.ORBIT
            drag.pressed_bone = None
            drag.context = None
            _camera_motion(state, drag, x_px, y_px)
    else:
        _camera_motion(state, drag, x_px, y_px)
    drag.last_px = (float(x_px), float(y_px))


def _camera_motion(state: AppState, drag: Drag, x_px: float, y_px: float) -> None:
    dx, dy = x_px - drag.last_px[0], y_px - drag.last_px[1]
    state.view.camera_moved_by_user = True
    if drag.mode is DragMode.PAN:
        state.view.camera.pan(dx, dy, state.view.viewport_px)
    else:
        state.view.camera.orbit(dx, dy)


def _move_handle_under_cursor(state: AppState) -> None:
    drag = state.ui.drag
    if drag is None or state.ui.cursor_px is None or drag.plane_point is None:
        return
    x, y = free_point_px(state, *state.ui.cursor_px)
    point = drag_plane_point(_ray(state, x, y), drag.plane_point, drag.plane_normal)
    if point is not None:
        actions.move_handle(state, drag.handle, point + drag.grab_offset)


HANDLE_MARGIN_PX = 12.0  # a dragged handle stays this far inside the part panels leave free


def free_point_px(state: AppState, x_px: float, y_px: float) -> tuple[float, float]:
    """The cursor kept out of the side columns and the timeline: a handle dragged toward a
    panel stops at its edge, where it can still be grabbed."""
    left, right = actions.free_region_px(state)
    bottom = float(state.view.viewport_px[1]) - state.ui.timeline_height_px
    x = min(max(x_px, left + HANDLE_MARGIN_PX), right - HANDLE_MARGIN_PX)
    y = min(max(y_px, HANDLE_MARGIN_PX), bottom - HANDLE_MARGIN_PX)
    return x, y


def on_scroll(state: AppState, wheel_steps: float, ui_wants_mouse: bool) -> None:
    """Mouse wheel: depth of the ball while dragging it, otherwise zoom toward the cursor."""
    drag = state.ui.drag
    if drag is not None and drag.mode is DragMode.HANDLE:
        eye = state.view.camera.eye
        depth = float(np.dot(drag.plane_point - eye, drag.plane_normal))
        depth *= DEPTH_FACTOR_PER_WHEEL_STEP ** float(wheel_steps)
        drag.plane_point = eye + drag.plane_normal * max(depth, state.view.camera.near * 2.0)
        _move_handle_under_cursor(state)
        return
    if ui_wants_mouse:
        return
    state.view.camera.zoom(wheel_steps, state.ui.cursor_px, state.view.viewport_px)
    state.view.camera_moved_by_user = True


def on_cursor_leave(state: AppState) -> None:
    """The cursor left the window: nothing is hovered."""
    state.ui.cursor_px = None
    state.ui.hover = None


def _hover_key(state: AppState, x_px: float, y_px: float, handles: list[Handle]) -> tuple:
    """Everything the hover pick depends on except the FK result (compared by identity)."""
    camera = state.view.camera
    return (
        x_px, y_px, tuple(state.view.viewport_px),
        camera.target.tobytes(), camera.distance, camera.yaw_deg, camera.pitch_deg,
        camera.fov_deg,
        tuple((h.centre_world.tobytes(), h.radius, h.draggable) for h in handles),
        np.asarray(bone_pick_radius(state), dtype=float).tobytes(),
    )


def update_hover(state: AppState, ui_wants_mouse: bool, bones_only: bool = False) -> None:
    """Once per frame: what is under the cursor (handles win over bones, unless
    `bones_only`: Alt is held, and an Alt+click would pick the bone under the ball).

    The picks are redone only when the cursor, the camera, the viewport, the handles, the
    pick sizes or the pose (`session.fk`, a new object whenever the pose changes) differ
    from the last time; a still mouse over a settled pose costs a key comparison.
    """
    ui = state.ui
    if ui.dragging_handle:
        ui.hover = Hit(HitKind.HANDLE, ui.drag.handle)
        return
    if ui.cursor_px is None or ui_wants_mouse or (
        ui.drag is not None and ui.drag.mode is not DragMode.PENDING
    ):
        ui.hover = None
        return
    x, y = ui.cursor_px
    handles = actions.handles(state)
    key = (*_hover_key(state, x, y, handles), bones_only)
    cached = ui.hover_cache
    if cached is not None and cached.fk is state.session.fk and cached.key == key:
        ui.hover = cached.hit
        return
    ui.hover = hit_at(state, x, y, bones_only=bones_only, handles=handles)
    ui.hover_cache = HoverCache(key, state.session.fk, ui.hover)


# ---- keyboard ----------------------------------------------------------------------------
def on_key(
    state: AppState, key: int, pressed: bool, ui_wants_keyboard: bool, mods: int = 0,
    repeat: bool = False,
) -> None:
    """The keys (as in Blender where it has one): Space plays/pauses the motion, Left/Right
    step a frame (held: repeat), Shift+Left/Right go to the first/last frame, P pauses the
    IK, R resets the pose, F frames, F1 shows the help, Esc cancels a drag (or closes the
    help), Ctrl+S saves the clip (as "Save clip": asks before replacing), Ctrl+Q quits."""
    if not pressed:
        return
    if repeat and key not in (KEY_LEFT, KEY_RIGHT, KEY_Z, KEY_Y):
        return
    if key == KEY_ESCAPE:
        if state.ui.show_help:
            state.ui.show_help = False
        cancel_drag(state)
        return
    if key == KEY_Q and mods & MOD_CONTROL:
        actions.request_quit(state)
        return
    if key == KEY_S and mods & MOD_CONTROL:  # as the File section's Save clip (asks first)
        actions.save_clip(state, state.ui.file_ui.save_path)
        return
    if key == KEY_F1:
        state.ui.show_help = not state.ui.show_help
        return
    if ui_wants_keyboard:
        return
    shift = bool(mods & MOD_SHIFT)
    if mods & MOD_CONTROL and key in (KEY_Z, KEY_Y):
        if key == KEY_Y or mods & MOD_SHIFT:
            actions.redo(state)
        else:
            actions.undo(state)
    elif key == KEY_SPACE:
        actions.toggle_playback(state)
    elif key in (KEY_LEFT, KEY_RIGHT):
        if shift:
            actions.go_to_end(state, last=key == KEY_RIGHT)
        else:
            actions.step_frames(state, 1 if key == KEY_RIGHT else -1)
    elif key == KEY_P:
        actions.toggle_pause(state)
    elif key == KEY_R:
        actions.reset_pose(state)
    elif key == KEY_F:
        actions.frame_scene(state)


def cancel_drag(state: AppState) -> None:
    """End any drag; a ball drag puts the ball and the pose back as they were at the press."""
    drag = state.ui.drag
    state.ui.drag = None
    if drag is None or drag.mode is not DragMode.HANDLE:
        return
    if drag.values_before is not None:
        actions.set_pose_values(state, drag.values_before)
    if drag.target_before is not None:  # (the dragged handle: the chain's ball or a goal's)
        actions.move_handle(state, drag.handle, drag.target_before)
