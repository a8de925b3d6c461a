"""The viewer's loop: poll -> update state -> IK iterations -> scene -> render -> panels -> swap."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ikviewer.errors import IKViewerError
from ikviewer.ik import compiled
from ikviewer.ik.compiled import choice
from ikviewer.viewer import actions, input
from ikviewer.viewer.compiled_switch import CompiledSwitch
from ikviewer.viewer.requests import apply_requests
from ikviewer.viewer.state import AppState
from ikviewer.viewer.trace import (
    EditTrace,
    FpsCounter,
    GizmoTrace,
    GoalTrace,
    ScreenItem,
    TraceRecord,
    TraceWriter,
)
from ikviewer.viewer.window import Window

logger = logging.getLogger(__name__)

MSAA_SAMPLES = 4
NO_MOUSE = -3.4e38  # ImGui's "mouse outside the window" (-FLT_MAX)


def _guarded(state: AppState, what: str, call: Callable[..., None]) -> Callable[..., None]:
    """Wrap a glfw callback so an unexpected error shows in the UI instead of ending the app."""

    def wrapper(*args: Any) -> None:
        try:
            call(*args)
        except IKViewerError as error:
            state.ui.error_message = str(error)
        except Exception as error:  # noqa: BLE001 - a bug must not kill the user's session
            logger.exception("error while handling %s", what)
            state.ui.error_message = f"internal error while handling {what}: {error}"

    return wrapper


def install_callbacks(window: Window, state: AppState) -> None:
    """Send glfw events to ImGui first, then to the camera, drag and picking (input.py)."""
    import glfw
    from imgui_bundle import imgui

    io = imgui.get_io()
    impl = window.imgui_renderer

    def on_cursor(_win: Any, x: float, y: float) -> None:
        io.add_mouse_pos_event(float(x), float(y))
        input.on_cursor_pos(state, float(x), float(y))

    def on_button(_win: Any, button: int, action: int, mods: int) -> None:
        pressed = action == glfw.PRESS
        io.add_key_event(imgui.Key.mod_shift, bool(mods & glfw.MOD_SHIFT))
        io.add_key_event(imgui.Key.mod_ctrl, bool(mods & glfw.MOD_CONTROL))
        if 0 <= button < 5:
            io.add_mouse_button_event(button, pressed)
        if state.ui.cursor_px is None:
            x, y = glfw.get_cursor_pos(window.handle)
            input.on_cursor_pos(state, float(x), float(y))
        input.on_mouse_button(state, button, pressed, mods,
                             io.want_capture_mouse or state.ui.gizmo_active)

    def on_scroll(_win: Any, dx: float, dy: float) -> None:
        io.add_mouse_wheel_event(float(dx), float(dy))
        input.on_scroll(state, float(dy), io.want_capture_mouse)

    def on_key(win: Any, key: int, scancode: int, action: int, mods: int) -> None:
        impl.keyboard_callback(win, key, scancode, action, mods)
        input.on_key(state, key, action in (glfw.PRESS, glfw.REPEAT), io.want_capture_keyboard,
                     mods, repeat=action == glfw.REPEAT)

    def on_char(win: Any, char: int) -> None:
        impl.char_callback(win, char)

    def on_enter(_win: Any, entered: int) -> None:
        if not entered:
            io.add_mouse_pos_event(NO_MOUSE, NO_MOUSE)
            input.on_cursor_leave(state)

    def on_drop(_win: Any, paths: list[str]) -> None:
        actions.guarded(state, actions.open_dropped, [str(p) for p in paths])

    handle = window.handle
    glfw.set_cursor_pos_callback(handle, _guarded(state, "the mouse", on_cursor))
    glfw.set_mouse_button_callback(handle, _guarded(state, "a mouse button", on_button))
    glfw.set_scroll_callback(handle, _guarded(state, "the mouse wheel", on_scroll))
    glfw.set_key_callback(handle, _guarded(state, "a key", on_key))
    glfw.set_char_callback(handle, _guarded(state, "typing", on_char))
    glfw.set_cursor_enter_callback(handle, _guarded(state, "the mouse", on_enter))
    glfw.set_drop_callback(handle, _guarded(state, "dropped files", on_drop))


@dataclass
class _Msaa:
    """An offscreen multisampled framebuffer the scene is drawn into on a real GPU."""

    size_px: tuple[int, int]
    framebuffer: Any

    @staticmethod
    def create(ctx: Any, size_px: tuple[int, int]) -> _Msaa:
        colour = ctx.renderbuffer(size_px, 4, samples=MSAA_SAMPLES)
        depth = ctx.depth_renderbuffer(size_px, samples=MSAA_SAMPLES)
        return _Msaa(size_px, ctx.framebuffer(color_attachments=[colour], depth_attachment=depth))

    def release(self) -> None:
        for attachment in (*self.framebuffer.color_attachments, self.framebuffer.depth_attachment):
            attachment.release()
        self.framebuffer.release()


def _msaa_samples(ctx: Any) -> int:
    try:
        return min(MSAA_SAMPLES, int(ctx.max_samples))
    except Exception:  # noqa: BLE001 - a driver that cannot say: no multisampling
        return 0


def _trace_record(state: AppState, frame: int, time_s: float,
                  windows: tuple[ScreenItem, ...] = (), kernels: str = "idle") -> TraceRecord:
    target = state.session.document.target_world
    end = state.session.status.end_world
    view = state.view
    projected = view.camera.project(np.vstack([target, end]), view.viewport_px).screen_px
    return TraceRecord(
        frame=frame,
        time=time_s,
        fps=state.view.fps,
        target=tuple(float(v) for v in target),
        target_screen=(float(projected[0, 0]), float(projected[0, 1])),
        end=tuple(float(v) for v in end),
        end_screen=(float(projected[1, 0]), float(projected[1, 1])),
        distance=float(state.session.status.distance),
        ik_iterations=state.session.status.frame_iterations,
        ik_ms=state.session.status.frame_ms,
        state=state.session.target_state,
        dragging=state.ui.dragging_handle,
        clip_frame=state.session.document.frame,
        playing=actions.has_timeline(state) and state.session.clock.playing,
        undo_depth=actions.undo_depth(state),
        goals=_goal_traces(state),
        windows=windows,
        widgets=tuple(ScreenItem(name, rect) for name, rect in state.ui.widget_rects.items()),
        gizmo=_gizmo_trace(state),
        edit=_edit_trace(state),
        error=state.ui.error_message,
        kernels=kernels,
    )


def shown_windows() -> tuple[ScreenItem, ...]:
    """The ImGui windows drawn this frame (not their child regions), back to front: panels,
    dialogs, menus, tooltips. Call between the panels and `imgui.render`."""
    from imgui_bundle import imgui

    shown = []
    for window in imgui.get_current_context().windows:
        if (not window.active or window.hidden or window.is_fallback_window
                or window.flags & imgui.WindowFlags_.child_window):
            continue
        x, y, w, h = window.pos.x, window.pos.y, window.size.x, window.size.y
        shown.append(ScreenItem(window.name, (x, y, x + w, y + h)))
    return tuple(shown)


def _gizmo_trace(state: AppState) -> GizmoTrace | None:
    screen = state.ui.gizmo_screen
    if screen is None:
        return None
    from ikviewer.viewer.panels.gizmo import gizmo_goal

    index = gizmo_goal(state)
    return GizmoTrace(-1 if index is None else index, screen.centre_px, screen.screen_ring_px,
                      screen.grab_px, state.ui.gizmo_dragging)


def _edit_trace(state: AppState) -> EditTrace | None:
    clip_edit = state.session.clip_edit
    if clip_edit is None:
        return None
    edit = clip_edit.edit
    return EditTrace(
        keys=tuple((k.frame, k.before, k.after, tuple(g.bone for g in k.goals))
                   for k in edit.keys),
        plants=tuple((p.bone, p.first, p.last) for p in edit.plants),
        plants_note=state.ui.plants_note,
    )


def _goal_traces(state: AppState) -> tuple[GoalTrace, ...]:
    """The trace's goals: every handle's goal, with its screen position."""
    goals = actions.goal_reports(state)
    points = np.array([g.target for g in goals if g.target is not None]).reshape(-1, 3)
    screens = iter(state.view.camera.project(points, state.view.viewport_px).screen_px)
    traced = []
    session_goals = state.session.goals if state.session.goals_mode else ()
    for i, goal in enumerate(goals):
        screen = None if goal.target is None else tuple(float(v) for v in next(screens))
        rotation = session_goals[i].rotation_world if i < len(session_goals) else None
        traced.append(GoalTrace(goal.bone, goal.kind, goal.target, screen, goal.position_error,
                                goal.orientation_error_deg, goal.reached,
                                None if rotation is None else tuple(
                                    tuple(float(v) for v in row) for row in rotation)))
    return tuple(traced)


def _idle(state: AppState) -> bool:
    """Nothing moves: no drag, no playback, the IK settled (the compiled engine may load)."""
    playing = actions.has_timeline(state) and state.session.clock.playing
    return state.ui.drag is None and not playing and state.session.status.settled


def _ik_step_guarded(state: AppState) -> None:
    try:
        actions.run_ik_frame(state)
    except IKViewerError as error:
        actions.set_paused(state, True)
        state.ui.error_message = f"IK stopped: {error}"


def run_loop(
    window: Window, state: AppState, frames: int | None = None, trace: TraceWriter | None = None
) -> None:
    """Run the viewer until the window closes (or after `frames` frames).

    Each frame: poll events (mouse and keys update the state through input.py), run the IK
    iterations, build the scene arrays, render them, draw the panels, swap, trace.
    """
    import glfw
    from imgui_bundle import imgui

    from ikviewer.viewer.panels import draw_panels
    from ikviewer.viewer.renderer import Renderer
    from ikviewer.viewer.ui_renderer import ImguiRenderer

    ctx = window.ctx
    renderer = Renderer(ctx)
    ui_renderer = ImguiRenderer(ctx)  # (the backend's own GL drawing cost 1-1.3 ms a frame)
    impl = window.imgui_renderer  # input only
    samples = 0 if window.software_gl else _msaa_samples(ctx)
    msaa: _Msaa | None = None
    install_callbacks(window, state)
    state.session.background_keys = True  # whole-pose keys solve off this thread
    state.view.viewport_px = window.window_size()
    state.view.framebuffer_px = window.framebuffer_size()
    actions.frame_scene(state)
    fps = FpsCounter()
    switch = CompiledSwitch()
    titled = state.session.document.loaded.path
    first_frame_s: float | None = None
    frame = 0
    try:
        while not state.ui.quit_requested:
            if glfw.window_should_close(window.handle):
                glfw.set_window_should_close(window.handle, False)
                actions.request_quit(state)  # asks first when something is unsaved
                if state.ui.quit_requested:
                    break
            frame_start_s = time.perf_counter()
            if first_frame_s is None:
                first_frame_s = frame_start_s
            state.view.time_s = frame_start_s - first_frame_s
            glfw.poll_events()
            actions.poll_keying(state)  # a key solved off this thread swaps in
            viewport_px = window.window_size()
            resized = viewport_px != state.view.viewport_px
            state.view.viewport_px = viewport_px
            state.view.framebuffer_px = window.framebuffer_size()
            if resized and not state.view.camera_moved_by_user and min(viewport_px) > 0:
                actions.frame_scene(state)
            if min(state.view.framebuffer_px) <= 0:  # minimised: nothing to draw
                glfw.wait_events_timeout(0.05)
                continue
            impl.process_inputs()
            imgui.new_frame()
            input.update_hover(state, imgui.get_io().want_capture_mouse,
                               bones_only=imgui.get_io().key_alt)
            actions.update_playback(state)
            switch.poll(_idle(state))  # between frames: the compiled engine swaps in
            state.ui.engine_progress = switch.progress()
            _ik_step_guarded(state)
            actions.record_history(state)
            actions.update_scene(state)

            if samples:
                if msaa is None or msaa.size_px != state.view.framebuffer_px:
                    if msaa is not None:
                        msaa.release()
                    msaa = _Msaa.create(ctx, state.view.framebuffer_px)
                msaa.framebuffer.use()
            else:
                ctx.screen.use()
            gizmo_margin = renderer.gizmo_margin_px[1]
            renderer.gizmo_margin_px = (actions.free_region_px(state)[0] + gizmo_margin,
                                        gizmo_margin)
            view = state.view
            renderer.render(view.scene, view.camera, view.framebuffer_px, view.viewport_px)
            if msaa is not None:
                ctx.copy_framebuffer(ctx.screen, msaa.framebuffer)
                ctx.screen.use()

            draw_panels(state)
            if actions.framing_is_stale(state):  # the timeline drawn taller than estimated
                actions.frame_scene(state)
            windows = shown_windows() if trace is not None else ()
            apply_requests(state)
            if state.session.document.loaded.path != titled:  # another file was opened
                titled = state.session.document.loaded.path
                glfw.set_window_title(window.handle, window_title(state.session.document))
            imgui.render()
            ui_renderer.render(imgui.get_draw_data())
            glfw.swap_buffers(window.handle)

            state.view.fps = fps.tick(time.perf_counter())
            actions.tick_recovery(state)
            if trace is not None:
                kernels = "on" if compiled.is_enabled() else switch.phase.value
                trace.write(_trace_record(state, frame, state.view.time_s, windows, kernels))
            frame += 1
            state.view.frame = frame
            if frame == 1 and choice.loads_in_background():  # the first frame is up:
                switch.start()  # prepare the compiled IK (numpy till then)
            if frames is not None and frame >= frames:
                actions.finish_keying(state)
                break
    finally:
        if msaa is not None:
            msaa.release()
        ui_renderer.release()
        renderer.release()


def run_viewer(
    document: Any,
    params: Any,
    size_px: tuple[int, int] = (1280, 720),
    vsync: bool = True,
    frames: int | None = None,
    trace: TraceWriter | None = None,
    iterations_per_frame: int | None = None,
    play: bool = False,
    goal_spec: Any = None,
    edit: Any = None,
) -> None:
    """Open the window on `document` and run the loop until it closes.

    Raises:
        WindowError: when no window can be opened (e.g. no DISPLAY).
    """
    from ikviewer.viewer.camera import OrbitCamera
    from ikviewer.viewer.scene import DisplayOptions
    from ikviewer.viewer.window import open_window

    window = open_window(size_px, title=window_title(document), vsync=vsync)
    try:
        state = actions.create_state(
            document, params, OrbitCamera(), DisplayOptions(), iterations_per_frame
        )
        state.view.viewport_px = window.window_size()
        state.view.ui_scale = window.ui_scale
        if edit is not None:
            actions.open_clip_edit(state, edit)
        if goal_spec is not None:
            actions.apply_goal_spec(state, goal_spec)
        if play:
            actions.set_playing(state, True)
        run_loop(window, state, frames=frames, trace=trace)
    finally:
        window.close()


def window_title(document: Any) -> str:
    """"ikviewer - <file name>" for the window's title bar."""
    from pathlib import Path

    return f"ikviewer - {Path(document.loaded.path).name}"
