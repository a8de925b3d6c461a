"""Tests of the mouse/keyboard mapping (input.py) on a real state, without a window."""

from __future__ import annotations

import numpy as np
import pytest
from test_actions import make_state

from ikviewer.viewer import actions, input
from ikviewer.viewer.picking import Hit, HitKind
from ikviewer.viewer.state import AppState
from ikviewer.viewer.ui import DragMode

LEFT, RIGHT, MIDDLE = input.MOUSE_LEFT, input.MOUSE_RIGHT, input.MOUSE_MIDDLE


def screen_of(state: AppState, point: np.ndarray) -> np.ndarray:
    return state.view.camera.project(np.asarray(point)[None], state.view.viewport_px).screen_px[0]


def ball_px(state: AppState) -> np.ndarray:
    return screen_of(state, state.session.document.target_world)


def bone_px(state: AppState, name: str) -> np.ndarray:
    i = state.session.document.loaded.skeleton.index(name)
    return screen_of(state, (state.session.fk.start_world[i] + state.session.fk.end_world[i]) / 2.0)


def press(state: AppState, x: float, y: float, button: int = LEFT, mods: int = 0,
          ui: bool = False) -> None:
    input.on_cursor_pos(state, x, y)
    input.on_mouse_button(state, button, True, mods, ui)


def release(state: AppState, button: int = LEFT) -> None:
    input.on_mouse_button(state, button, False, 0, False)


def empty_px(state: AppState) -> tuple[float, float]:
    """A pixel in the free region above the head, where nothing is drawn."""
    left, right = actions.free_region_px(state)
    return right - 40.0, 30.0


def test_dragged_ball_stays_exactly_under_the_cursor() -> None:
    """Press on the ball and move: the ball's projection follows the cursor pixel for pixel."""
    state = make_state()
    x, y = ball_px(state)
    view = state.view
    depth_before = view.camera.project(state.session.document.target_world[None],
                                       view.viewport_px)
    press(state, x, y)
    assert state.ui.drag is not None and state.ui.drag.mode is DragMode.HANDLE
    assert state.ui.dragging_handle
    for dx, dy in ((10, 0), (35, -20), (80, 60)):
        input.on_cursor_pos(state, x + dx, y + dy)
        assert ball_px(state) == pytest.approx([x + dx, y + dy], abs=1e-6)
    # The ball moved in the plane facing the camera: its view depth did not change.
    depth_after = view.camera.project(state.session.document.target_world[None],
                                      view.viewport_px)
    assert depth_after.depth[0] == pytest.approx(depth_before.depth[0], rel=1e-9)
    release(state)
    assert state.ui.drag is None and not state.ui.dragging_handle


def test_grabbing_the_ball_off_centre_does_not_make_it_jump() -> None:
    """Grabbed near its rim, the ball moves by exactly the cursor's motion."""
    state = make_state()
    centre = ball_px(state)
    grab = centre + np.array([2.0, 1.0])
    press(state, *grab)
    assert state.ui.dragging_handle
    input.on_cursor_pos(state, grab[0] + 50.0, grab[1] - 30.0)
    assert ball_px(state) == pytest.approx(centre + [50.0, -30.0], abs=1e-6)


def test_wheel_while_dragging_moves_the_ball_in_depth_under_the_cursor() -> None:
    """Wheel steps push the ball away from the eye while it stays under the cursor."""
    state = make_state()
    x, y = ball_px(state)
    press(state, x, y)
    eye = state.view.camera.eye
    before = np.linalg.norm(state.session.document.target_world - eye)
    input.on_scroll(state, 3.0, ui_wants_mouse=False)
    after = np.linalg.norm(state.session.document.target_world - eye)
    assert after > before * 1.1
    assert ball_px(state) == pytest.approx([x, y], abs=1e-6)
    input.on_scroll(state, -6.0, ui_wants_mouse=False)
    assert np.linalg.norm(state.session.document.target_world - eye) < before


def test_escape_cancels_a_drag_restoring_ball_and_pose() -> None:
    """Esc puts the ball (and the pose) back where they were at the press."""
    state = make_state()
    target_before = state.session.document.target_world.copy()
    values_before = state.session.document.values.copy()
    x, y = ball_px(state)
    press(state, x, y)
    input.on_cursor_pos(state, x + 60.0, y + 40.0)
    actions.run_ik_frame(state)
    assert not np.array_equal(state.session.document.values, values_before)
    input.on_key(state, input.KEY_ESCAPE, True, ui_wants_keyboard=True)
    assert state.ui.drag is None
    assert np.array_equal(state.session.document.target_world, target_before)
    assert np.array_equal(state.session.document.values, values_before)


def test_escape_cancels_a_goal_drag_putting_the_goal_back() -> None:
    """Goals mode (feet pinned, the left hand reaching): Esc during a drag of the hand's ball
    puts that goal's ball and the pose back, and the IK then leaves the pose alone (the goal
    stayed where it was dragged, and the IK pulled the hand there again)."""
    state = make_state()
    for bone, kind in (("lfoot", "pin pose"), ("rfoot", "pin pose"), ("lhand", "reach")):
        assert actions.add_goal(state, kind, bone), state.ui.error_message
    actions.run_ik_frame(state)
    hand = next(i for i, g in enumerate(state.session.goals) if g.bone == "lhand")
    target_before = state.session.goals[hand].target_world.copy()
    values_before = state.session.document.values.copy()
    x, y = screen_of(state, target_before)
    press(state, x, y)
    assert state.ui.drag is not None and state.ui.drag.handle == hand
    input.on_cursor_pos(state, x + 60.0, y - 40.0)
    actions.run_ik_frame(state)
    assert not np.array_equal(state.session.goals[hand].target_world, target_before)
    input.on_key(state, input.KEY_ESCAPE, True, ui_wants_keyboard=True)
    assert state.ui.drag is None
    np.testing.assert_array_equal(state.session.goals[hand].target_world, target_before)
    np.testing.assert_array_equal(state.session.document.values, values_before)
    for _ in range(10):
        actions.run_ik_frame(state)
    assert np.abs(state.session.document.values - values_before).max() < 1e-6


def test_left_drag_on_empty_space_orbits_only_past_the_threshold() -> None:
    """A few pixels of jitter do not turn the camera; a real drag does, the target stays."""
    state = make_state()
    yaw = state.view.camera.yaw_deg
    target = state.session.document.target_world.copy()
    x, y = empty_px(state)
    press(state, x, y)
    input.on_cursor_pos(state, x + 2.0, y + 1.0)
    assert state.view.camera.yaw_deg == yaw
    input.on_cursor_pos(state, x + 40.0, y)
    assert state.ui.drag.mode is DragMode.ORBIT
    assert state.view.camera.yaw_deg != yaw
    release(state)
    assert np.array_equal(state.session.document.target_world, target)


def test_right_drag_orbits_and_middle_or_shift_drag_pans() -> None:
    """Right-drag turns the view; middle-drag and shift+left-drag move the orbit centre."""
    state = make_state()
    x, y = ball_px(state)  # even over the ball: only the left button grabs it
    yaw = state.view.camera.yaw_deg
    press(state, x, y, RIGHT)
    input.on_cursor_pos(state, x + 30.0, y)
    release(state, RIGHT)
    assert state.view.camera.yaw_deg != yaw
    for button, mods in ((MIDDLE, 0), (LEFT, input.MOD_SHIFT)):
        centre = state.view.camera.target.copy()
        press(state, *empty_px(state), button, mods)
        input.on_cursor_pos(state, empty_px(state)[0] - 50.0, 60.0)
        release(state, button)
        assert np.linalg.norm(state.view.camera.target - centre) > 0.0


def test_clicking_a_bone_makes_it_the_end_and_shift_click_the_start() -> None:
    """Click (no drag) on the left forearm: end bone; shift-click the left humerus: start."""
    state = make_state()
    press(state, *bone_px(state, "lradius"))
    release(state)
    assert actions.chain_names(state)[1] == "lradius"
    press(state, *bone_px(state, "lhumerus"), mods=input.MOD_SHIFT)
    release(state)
    assert actions.chain_names(state) == ("lhumerus", "lradius")


def test_a_drag_that_starts_on_a_bone_orbits_and_keeps_the_chain() -> None:
    """Pressing on a bone and moving away orbits the camera instead of selecting the bone."""
    state = make_state()
    chain = actions.chain_names(state)
    yaw = state.view.camera.yaw_deg
    x, y = bone_px(state, "lradius")
    press(state, x, y)
    input.on_cursor_pos(state, x + 30.0, y)
    release(state)
    assert actions.chain_names(state) == chain
    assert state.view.camera.yaw_deg != yaw


def test_imgui_keeps_the_mouse_and_keyboard_it_wants() -> None:
    """With ImGui wanting input, presses, wheel and keys leave the scene alone (Esc aside)."""
    state = make_state()
    x, y = ball_px(state)
    press(state, x, y, ui=True)
    assert state.ui.drag is None
    distance = state.view.camera.distance
    input.on_scroll(state, 2.0, ui_wants_mouse=True)
    assert state.view.camera.distance == distance
    input.on_key(state, input.KEY_P, True, ui_wants_keyboard=True)
    assert not state.session.paused
    input.update_hover(state, ui_wants_mouse=True)
    assert state.ui.hovered_handle is None and state.ui.hovered_bone is None


def test_wheel_zooms_toward_the_cursor() -> None:
    """The wheel moves the camera closer; the point under the cursor keeps its pixel."""
    state = make_state()
    x, y = ball_px(state)
    input.on_cursor_pos(state, x, y)
    distance = state.view.camera.distance
    input.on_scroll(state, 2.0, ui_wants_mouse=False)
    assert state.view.camera.distance < distance
    assert ball_px(state) == pytest.approx([x, y], abs=0.5)


def test_keys_pause_reset_frame_and_quit() -> None:
    """P toggles the IK (Space is playback now), R resets the pose, F frames the skeleton
    again, Ctrl+Q quits."""
    state = make_state()
    input.on_key(state, input.KEY_P, True, False)
    assert state.session.paused
    input.on_key(state, input.KEY_P, False, False)  # releases do nothing
    assert state.session.paused
    input.on_key(state, input.KEY_P, True, False)
    assert not state.session.paused
    input.on_key(state, input.KEY_SPACE, True, False)  # one frame: nothing to play
    assert not state.session.paused and not state.session.clock.playing
    loaded = state.session.document.values.copy()
    actions.set_target(state, state.session.status.end_world + np.array([2.0, -2.0, 1.5]))
    actions.run_ik_frame(state)
    input.on_key(state, input.KEY_R, True, False)
    assert np.array_equal(state.session.document.values, loaded)
    state.view.camera.zoom(5.0)
    input.on_key(state, input.KEY_F, True, False)
    left, right = actions.free_region_px(state)
    assert left < ball_px(state)[0] < right
    input.on_key(state, input.KEY_Q, True, False)
    assert not state.ui.quit_requested
    input.on_key(state, input.KEY_Q, True, True, input.MOD_CONTROL)
    assert state.ui.quit_requested


def _count_picks(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Count the picks `update_hover` runs (each call appends 1)."""
    calls: list[int] = []
    real = input.pick

    def counting(*args: object, **kwargs: object) -> object:
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(input, "pick", counting)
    return calls


def test_hover_is_not_recomputed_while_nothing_moves(monkeypatch: pytest.MonkeyPatch) -> None:
    """A still cursor over a still pose and camera picks once; moving any of them re-picks."""
    state = make_state()
    calls = _count_picks(monkeypatch)
    lradius = state.session.document.loaded.skeleton.index("lradius")
    input.on_cursor_pos(state, *bone_px(state, "lradius"))
    for _ in range(5):
        input.update_hover(state, ui_wants_mouse=False)
        assert state.ui.hovered_bone == lradius and state.ui.hovered_handle is None
    assert len(calls) == 1
    input.on_cursor_pos(state, *empty_px(state))  # the mouse moves: re-pick, nothing there
    input.update_hover(state, ui_wants_mouse=False)
    assert len(calls) == 2 and state.ui.hovered_bone is None
    input.on_cursor_pos(state, *bone_px(state, "lradius"))
    input.update_hover(state, ui_wants_mouse=False)
    assert len(calls) == 3 and state.ui.hovered_bone == lradius
    state.view.camera.orbit(120.0, 0.0)  # the camera turns: the forearm is elsewhere on screen
    input.update_hover(state, ui_wants_mouse=False)
    assert len(calls) == 4
    state.view.camera.orbit(-120.0, 0.0)
    input.update_hover(state, ui_wants_mouse=False)
    assert len(calls) == 5 and state.ui.hovered_bone == lradius
    # The pose changes (a new FK result): the forearm swings away from under the cursor.
    values = state.session.document.values.copy()
    values[state.session.document.loaded.skeleton.dof_slice(lradius)] += 1.2
    values[state.session.document.loaded.skeleton.dof_slice(state.session.document.loaded.skeleton.index(
        "lhumerus"))] += 1.0
    actions.set_pose_values(state, values)
    input.update_hover(state, ui_wants_mouse=False)
    assert len(calls) == 6 and state.ui.hovered_bone != lradius
    input.update_hover(state, ui_wants_mouse=False)
    assert len(calls) == 6


def test_hover_sees_the_ball_arrive_under_a_still_cursor() -> None:
    """Moving the ball (panel fields) under a still cursor makes it hovered: not cached away."""
    state = make_state()
    x, y = empty_px(state)
    input.on_cursor_pos(state, x, y)
    input.update_hover(state, ui_wants_mouse=False)
    assert state.ui.hovered_handle is None
    ray = state.view.camera.ray((x, y), state.view.viewport_px)
    depth = float(np.linalg.norm(state.session.document.target_world - ray.origin))
    actions.set_target(state, ray.origin + depth * ray.direction)
    actions.update_scene(state)
    input.update_hover(state, ui_wants_mouse=False)
    assert state.ui.hovered_handle == 0


def test_alt_click_picks_the_bone_under_the_ball() -> None:
    """rfingers lies under the ball at start-up: a click drags the ball, an Alt+click (Alt
    held while hovering too) does not grab the ball and makes rfingers the end bone."""
    state = make_state()
    rfingers = state.session.document.loaded.skeleton.index("rfingers")
    x, y = bone_px(state, "rfingers")
    assert input.hit_at(state, x, y) == Hit(HitKind.HANDLE, 0)  # the ball covers the fingers
    input.on_cursor_pos(state, x, y)
    input.update_hover(state, ui_wants_mouse=False)
    assert state.ui.hovered_handle == 0 and state.ui.hovered_bone is None
    input.update_hover(state, ui_wants_mouse=False, bones_only=True)
    assert state.ui.hovered_handle is None and state.ui.hovered_bone == rfingers
    press(state, x, y)
    assert state.ui.dragging_handle  # a plain press still grabs the ball, as before
    release(state)
    assert state.session.document.chain.names[-1] == "rhand"
    target = state.session.document.target_world.copy()
    press(state, x, y, mods=input.MOD_ALT)
    assert not state.ui.dragging_handle
    input.on_cursor_pos(state, x + 1.0, y)  # a jitter below the click threshold
    np.testing.assert_array_equal(state.session.document.target_world, target)  # not dragged
    release(state)
    assert state.session.document.chain.names[-1] == "rfingers"
    press(state, *bone_px(state, "rhumerus"), mods=input.MOD_ALT | input.MOD_SHIFT)
    release(state)
    assert state.session.document.chain.names[0] == "rhumerus"


def test_hover_finds_the_ball_first_then_bones() -> None:
    """Over the ball the ball is hovered; over the forearm that bone; nothing in empty space."""
    state = make_state()
    input.on_cursor_pos(state, *ball_px(state))
    input.update_hover(state, ui_wants_mouse=False)
    assert state.ui.hovered_handle == 0 and state.ui.hovered_bone is None
    input.on_cursor_pos(state, *bone_px(state, "lradius"))
    input.update_hover(state, ui_wants_mouse=False)
    assert state.ui.hovered_handle is None
    assert state.ui.hovered_bone == state.session.document.loaded.skeleton.index("lradius")
    input.on_cursor_pos(state, *empty_px(state))
    input.update_hover(state, ui_wants_mouse=False)
    assert state.ui.hovered_handle is None and state.ui.hovered_bone is None
    input.on_cursor_leave(state)
    assert state.ui.cursor_px is None


def _clip_state(tmp_path, frames: int = 6):  # noqa: ANN001, ANN202
    """The built-in skeleton with a `frames`-frame AMC numbered from 11 (rhumerus turning)."""
    from ikviewer.formats.amc import write_amc
    from ikviewer.model import Motion
    from ikviewer.resources import default_skeleton_path
    from ikviewer.viewer.document import Document

    skeleton = Document.open().skeleton
    values = np.zeros((frames, skeleton.n_dofs))
    values[:, skeleton.dof_slice(skeleton.index("rhumerus"))] = np.arange(frames)[:, None] * 0.1
    amc = tmp_path / "clip.amc"
    write_amc(amc, Motion(skeleton, values, np.arange(11, 11 + frames), 1.0 / 120.0))
    return make_state(Document.open(default_skeleton_path(), motion=amc)), values


def test_arrow_keys_step_and_jump_through_the_clip(tmp_path) -> None:  # noqa: ANN001
    """Right/Left step one frame (wrapping when looping), Shift+Right/Left go to the last/first
    frame; each shows that frame's values."""
    state, values = _clip_state(tmp_path)
    document = state.session.document
    assert document.frame == 11
    input.on_key(state, input.KEY_RIGHT, True, False)
    assert document.frame == 12
    np.testing.assert_allclose(document.values, values[1], atol=1e-9)
    input.on_key(state, input.KEY_RIGHT, True, False, repeat=True)  # held: repeats
    assert document.frame == 13
    input.on_key(state, input.KEY_RIGHT, True, False, mods=input.MOD_SHIFT)
    assert document.frame == 16
    input.on_key(state, input.KEY_RIGHT, True, False)
    assert document.frame == 11  # looping wraps
    input.on_key(state, input.KEY_LEFT, True, False)
    assert document.frame == 16
    input.on_key(state, input.KEY_LEFT, True, False, mods=input.MOD_SHIFT)
    assert document.frame == 11
    input.on_key(state, input.KEY_SPACE, True, False)
    assert state.session.clock.playing
    input.on_key(state, input.KEY_SPACE, True, False, repeat=True)  # a held Space: once
    assert state.session.clock.playing
    input.on_key(state, input.KEY_SPACE, True, False)
    assert not state.session.clock.playing


def test_edits_to_a_frame_survive_choosing_another(tmp_path) -> None:  # noqa: ANN001
    """Defect 3: move the ball at frame 12, go to 14 and back: frame 12 still has the edit,
    frame 14 its own values; R at 12 brings back its original values."""
    state, values = _clip_state(tmp_path)
    actions.set_motion_frame(state, 12)
    actions.set_target(state, state.session.status.end_world + np.array([1.5, -1.0, 1.0]))
    for _ in range(40):
        actions.run_ik_frame(state)
    edited = state.session.document.values.copy()
    assert np.abs(edited - values[1]).max() > 1e-3
    actions.set_motion_frame(state, 14)
    np.testing.assert_allclose(state.session.document.values, values[3], atol=1e-9)
    actions.set_motion_frame(state, 12)
    np.testing.assert_array_equal(state.session.document.values, edited)
    assert state.session.document.clip.changed_rows().tolist() == [False, True] + [False] * 4
    input.on_key(state, input.KEY_R, True, False)
    np.testing.assert_allclose(state.session.document.values, values[1], atol=1e-9)
    assert not state.session.document.clip.changed_rows().any()


def test_playback_follows_the_clock(tmp_path) -> None:  # noqa: ANN001
    """While playing, each loop frame shows the clock's row; a fake clock at 2.5 frame times
    shows the third frame, and past the end it loops."""
    state, values = _clip_state(tmp_path)
    now = [0.0]
    clock = state.session.clock
    clock._now = lambda: now[0]  # a fake time source
    actions.set_playing(state, True)
    now[0] = 2.5 / 120.0
    actions.update_playback(state)
    assert state.session.document.frame == 13
    np.testing.assert_allclose(state.session.document.values, values[2], atol=1e-9)
    now[0] = 7.5 / 120.0
    actions.update_playback(state)
    assert state.session.document.frame == 12


def test_ctrl_z_undoes_a_drag_as_one_step_and_ctrl_y_redoes_it() -> None:
    """A ball drag and the solve after it are one step: Ctrl+Z puts the ball and the pose
    back bit for bit, Ctrl+Shift+Z and Ctrl+Y redo; goal changes undo too."""
    state = make_state()
    target0 = state.session.document.target_world.copy()
    values0 = state.session.document.values.copy()
    x, y = ball_px(state)
    press(state, x, y)
    for dx in (5, 10, 20, 30):
        input.on_cursor_pos(state, x - dx, y + dx)
        actions.run_ik_frame(state)
    release(state)
    for _ in range(20):
        actions.run_ik_frame(state)
    target1 = state.session.document.target_world.copy()
    values1 = state.session.document.values.copy()
    assert not np.array_equal(target1, target0) and actions.undo_depth(state) == 1
    ctrl = input.MOD_CONTROL
    input.on_key(state, input.KEY_Z, True, False, mods=ctrl)
    np.testing.assert_array_equal(state.session.document.target_world, target0)
    np.testing.assert_array_equal(state.session.document.values, values0)
    assert actions.undo_depth(state) == 0
    input.on_key(state, input.KEY_Z, True, False, mods=ctrl | input.MOD_SHIFT)
    np.testing.assert_array_equal(state.session.document.target_world, target1)
    np.testing.assert_array_equal(state.session.document.values, values1)
    input.on_key(state, input.KEY_Z, True, False, mods=ctrl)
    input.on_key(state, input.KEY_Y, True, False, mods=ctrl)
    np.testing.assert_array_equal(state.session.document.values, values1)
    assert actions.add_goal(state, "pin pose", "lfoot")
    assert actions.undo_depth(state) == 2 and state.session.goals_mode
    input.on_key(state, input.KEY_Z, True, False, mods=ctrl)
    assert not state.session.goals_mode
    np.testing.assert_array_equal(state.session.document.values, values1)


def test_goals_follow_the_frame_shown(tmp_path) -> None:  # noqa: ANN001
    """In goals mode another frame shows its own pose: its values, the goals on its bones,
    and no IK iteration changes it."""
    state, values = _clip_state(tmp_path)
    assert actions.add_goal(state, "reach", "lhand")
    input.on_key(state, input.KEY_RIGHT, True, False)
    actions.run_ik_frame(state)
    np.testing.assert_allclose(state.session.document.values, values[1], atol=1e-9)
    skeleton = state.session.document.skeleton
    lhand = state.session.fk.end_world[skeleton.index("lhand")]
    np.testing.assert_allclose(state.session.goals[-1].target_world, lhand, atol=1e-12)
    assert state.session.status.frame_iterations == 0


def test_a_dragged_ball_stops_at_the_panel_edge() -> None:
    """Dragging the ball over the left panel (or below the window) leaves it at the free
    region's edge, where it can still be grabbed; a drag inside stays under the cursor."""
    state = make_state()
    left, right = actions.free_region_px(state)
    x, y = ball_px(state)
    press(state, x, y)
    input.on_cursor_pos(state, 60.0, y)  # over the left panel
    bx, by = ball_px(state)
    assert bx == pytest.approx(left + input.HANDLE_MARGIN_PX, abs=0.5)
    assert by == pytest.approx(y, abs=0.5)
    input.on_cursor_pos(state, x + 10.0, 5000.0)  # far below the window
    assert ball_px(state)[1] <= state.view.viewport_px[1] - input.HANDLE_MARGIN_PX + 0.5
    input.on_cursor_pos(state, x + 10.0, y + 5.0)
    assert ball_px(state) == pytest.approx([x + 10.0, y + 5.0], abs=1e-6)
    release(state)
