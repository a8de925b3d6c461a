"""Tests of viewer/actions/clip.py: every edit at a clip frame (a handle's drag, the gizmo, a
typed angle or target) becomes a key with its fade window, one undo step, in the recovery
file."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from test_actions import make_state, run_frames

from ikviewer.edit.recovery import Recovery
from ikviewer.ik import GoalParams
from ikviewer.kinematics.rotations import axis_rotation
from ikviewer.model import Motion
from ikviewer.resources import default_skeleton_path
from ikviewer.viewer import actions
from ikviewer.viewer.document import Document
from ikviewer.viewer.goals import ViewerGoalKind
from ikviewer.viewer.state import AppState

imgui_bundle = pytest.importorskip("imgui_bundle")
imgui = imgui_bundle.imgui

FRAMES = 61
MIDDLE = 31  # the frame edited: a full 30-frame window on each side
UI_SIZE = (1280, 1000)  # tall: the left column's Target and Goals fields in view


def clip_state(tmp_path: Path, frames: int = FRAMES, shown: int = MIDDLE) -> AppState:
    """A state on `clip_document` in a UI_SIZE window, showing frame `shown`."""
    state = make_state(clip_document(tmp_path, frames))
    state.view.viewport_px = UI_SIZE
    assert actions.set_motion_frame(state, shown)
    return state


def clip_document(tmp_path: Path, frames: int = FRAMES) -> Document:
    """The built-in skeleton with a `frames`-frame AMC (the right arm rising slowly)."""
    from ikviewer.formats.amc import write_amc

    skeleton = Document.open().skeleton
    values = np.zeros((frames, skeleton.n_dofs))
    values[:, skeleton.dof_slice(skeleton.index("rhumerus"))] = np.linspace(0, 0.3, frames)[
        :, None]
    amc = tmp_path / "clip.amc"
    write_amc(amc, Motion(skeleton, values, np.arange(1, frames + 1), 1.0 / 120.0))
    return Document.open(default_skeleton_path(), motion=amc)


@pytest.fixture
def ui(monkeypatch: pytest.MonkeyPatch) -> Iterator[object]:
    from test_panels import HeadlessUi

    headless = HeadlessUi(monkeypatch, UI_SIZE)
    try:
        yield headless
    finally:
        headless.close()


def _orient_state(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> AppState:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    state = clip_state(tmp_path)
    assert actions.add_goal(state, ViewerGoalKind.ORIENT, "rhand")
    return state


def _assert_one_keyed_step(state: AppState, depth_before: int) -> None:
    """One key at MIDDLE fading over 30 frames each side, one new undo step, the clip rows
    inside the window changed smoothly and the rows outside untouched; the recovery file
    (written when due) holds the key."""
    clip_edit = state.session.clip_edit
    assert [k.frame for k in clip_edit.edit.keys] == [MIDDLE], state.ui.error_message
    key = clip_edit.edit.keys[0]
    assert (key.before, key.after) == (30, 30)
    assert any(g.orientation is not None for g in key.goals)
    assert actions.undo_depth(state) == depth_before + 1
    clip = state.session.document.clip
    changed = np.abs(clip.values - clip.original).max(axis=1)
    row = MIDDLE - 1
    assert changed[row] > 1e-3
    assert changed[row - 1] > 0.5 * changed[row] and changed[row + 1] > 0.5 * changed[row]
    assert changed[0] == 0.0 and changed[-1] == 0.0  # the window's untouched ends
    recovery = clip_edit.recovery
    recovery._last_write = None  # due now (the interval is the write rate, not the point)
    actions.tick_recovery(state)
    found = Recovery(recovery.inputs, cache_dir=recovery.cache_path.parent).load()
    assert found is not None and [k.frame for k in found.keys] == [MIDDLE]


def test_a_typed_world_angle_on_a_clip_becomes_a_key(ui, tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl+click the orientation goal's X angle and type 40: a key at that frame with its
    fade window, one undo step (undone: no key, the clip as opened), in the recovery file."""
    from test_panels import _ctrl_click_and_type

    state = _orient_state(tmp_path, monkeypatch)
    depth = actions.undo_depth(state)
    _ctrl_click_and_type(ui, state, "##rotation", "40")
    _assert_one_keyed_step(state, depth)
    assert actions.undo(state)
    assert state.session.clip_edit.edit.keys == ()
    clip = state.session.document.clip
    np.testing.assert_array_equal(clip.values, clip.original)


class _TurningGizmo:
    """ImGuizmo, except that the user holds it for `frames` frames, turning it 3 degrees a
    frame about world Y, then lets go."""

    def __init__(self, real: object, frames: int) -> None:
        self._real = real
        self.left = frames

    def __getattr__(self, name: str) -> object:
        return getattr(self._real, name)

    def manipulate(self, view, projection, operation, mode, matrix) -> bool:  # noqa: ANN001
        if self.left <= 0:
            return False
        self.left -= 1
        values = np.asarray(matrix.values, dtype=float).reshape(4, 4).T.copy()
        values[:3, :3] = axis_rotation(1, np.radians(3.0)) @ values[:3, :3]
        matrix.values[:] = values.T.ravel()
        return True

    def is_using(self) -> bool:
        return self.left > 0

    def is_over(self) -> bool:
        return self.left > 0


def test_letting_go_of_the_gizmo_on_a_clip_makes_a_key(ui, tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    """The gizmo turned over 8 frames (the IK running between) and let go: one key at the
    frame, one undo step, in the recovery file; playback no longer jumps at that frame."""
    from ikviewer.viewer.panels import gizmo

    state = _orient_state(tmp_path, monkeypatch)
    depth = actions.undo_depth(state)
    fake = _TurningGizmo(gizmo.GIZMO, 8)
    monkeypatch.setattr(gizmo, "GIZMO", fake)
    for _ in range(12):
        ui.frame(state)
        actions.run_ik_frame(state)
    assert fake.left == 0
    _assert_one_keyed_step(state, depth)


def test_a_typed_target_on_a_clip_becomes_a_key(ui, tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    """The chain's Target X typed (Ctrl+click) at a clip frame: a key there holding the
    chain's reach with its fade window, one undo step."""
    from test_panels import _ctrl_click_and_type

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    state = clip_state(tmp_path)
    depth = actions.undo_depth(state)
    x = float(state.session.document.target_world[0])
    _ctrl_click_and_type(ui, state, "Target", f"{x + 1.5:.3f}")
    keys = state.session.clip_edit.edit.keys
    assert [k.frame for k in keys] == [MIDDLE], state.ui.error_message
    assert keys[0].goals[0].position[0] == pytest.approx(x + 1.5, abs=1e-3)
    assert actions.undo_depth(state) == depth + 1
    clip = state.session.document.clip
    assert np.abs(clip.values[MIDDLE - 2] - clip.original[MIDDLE - 2]).max() > 1e-4


def _drag_out_of_reach(state: AppState, hand: int, start: np.ndarray) -> None:
    """Drag handle `hand` from `start` 40 units up (out of the arm's reach) in 10 moves, the
    IK running between, and let go: the drag becomes a key at the frame shown."""
    actions.begin_edit(state, "drag")
    for step in range(1, 11):
        actions.move_handle(state, hand, start + np.array([0.0, 4.0 * step, 0.0]))
        run_frames(state, 3)
    assert state.session.status.state == "unreachable"
    assert actions.key_this_frame(state), state.ui.error_message


def _tip_errors(state: AppState) -> dict[str, float]:
    """Each reach or pin goal's tip distance from its target at the pose shown (by FK)."""
    from ikviewer.kinematics.fk import forward_kinematics

    document = state.session.document
    ends = forward_kinematics(document.skeleton, document.values).end_world
    return {g.bone: float(np.linalg.norm(ends[document.skeleton.index(g.bone)] - g.target_world))
            for g in state.session.goals if g.target_world is not None}


def test_letting_go_of_an_unreachable_chain_drag_says_what_the_ball_shows(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The chain's ball dragged out of reach and let go: the key holds what was reached and
    the ball goes back onto the hand, so the State reads converged beside a distance of 0
    (it read unreachable), the IK rests, and the note says the key's goal was not reached."""
    from ikviewer.kinematics.fk import forward_kinematics

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    state = clip_state(tmp_path)
    _drag_out_of_reach(state, 0, state.session.document.target_world.copy())
    document, status = state.session.document, state.session.status
    hand = forward_kinematics(document.skeleton, document.values).end_world[document.chain.end]
    assert np.linalg.norm(hand - document.target_world) <= 1e-9  # the ball on the hand
    assert status.distance <= 1e-9
    assert (status.state, status.settled, state.session.target_state) == (
        "converged", True, "converged")
    assert "not reached" in state.ui.info_message and "rhand" in state.ui.info_message
    run_frames(state, 3)
    assert status.state == "converged" and status.frame_iterations == 0


def test_letting_go_of_an_unreachable_goal_drag_reports_how_far(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Goals mode, feet pinned, the hand's reach goal dragged out of reach and let go: its
    ball stays where it was dragged, the State reads unreachable and the distance is the
    hand's from that ball at the key's pose (it read 0), as the Goals rows say."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    state = clip_state(tmp_path)
    for foot in ("lfoot", "rfoot"):
        assert actions.add_goal(state, ViewerGoalKind.PIN_POSE, foot)
    assert actions.add_goal(state, ViewerGoalKind.REACH, "rhand")
    hand = next(i for i, g in enumerate(state.session.goals) if g.bone == "rhand")
    start = state.session.goals[hand].target_world.copy()
    _drag_out_of_reach(state, hand, start)
    status = state.session.status
    np.testing.assert_allclose(state.session.goals[hand].target_world, start + [0, 40.0, 0])
    error = _tip_errors(state)["rhand"]
    assert error > 10.0
    assert status.distance == pytest.approx(error, rel=1e-9)
    assert (status.state, status.settled) == ("unreachable", True)
    shown = {r.bone: r for r in actions.goal_reports(state)}
    assert shown["rhand"].position_error == pytest.approx(error, rel=1e-9)
    assert not shown["rhand"].reached
    assert actions.undo(state)  # back to before the drag: the goals on their bones
    assert max(_tip_errors(state).values()) <= state.session.params.epsilon
    assert (status.state, status.distance) == ("converged", pytest.approx(0.0, abs=1e-9))


def _pin_feet_and_key_the_hand(state: AppState, lift: np.ndarray) -> None:
    """Goals mode: both feet pinned, the right hand's ball moved by `lift` and let go (the
    drag becomes a key at the frame shown)."""
    for foot in ("lfoot", "rfoot"):
        assert actions.add_goal(state, ViewerGoalKind.PIN_POSE, foot), state.ui.error_message
    hand = next(i for i, g in enumerate(state.session.goals) if g.bone == "rhand")
    actions.begin_edit(state, "drag")
    start = state.session.goals[hand].target_world.copy()
    for step in range(1, 6):
        actions.move_handle(state, hand, start + lift * step / 5)
        actions.run_ik_frame(state)
    assert actions.key_this_frame(state), state.ui.error_message


def test_plants_go_around_a_key_that_pins_the_foot(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    """A key pinning both feet at frame 61 of 121 (acting on frames 32..90): planting lfoot
    over the whole clip is split around the key's window (no row where both act), the edit
    resolves, and the note says so in plain words."""
    from ikviewer.edit.data import Plant
    from ikviewer.edit.resolve import resolve

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    state = clip_state(tmp_path, 121, 61)
    _pin_feet_and_key_the_hand(state, np.array([0.0, 1.0, 0.0]))
    clip_edit = state.session.clip_edit
    clip = state.session.document.clip
    plants, notes = actions.plants_around_keys([Plant("lfoot", 1, 121, blend=3)],
                                               clip_edit.edit, clip)
    key_rows = resolve(clip_edit.edit, clip).keys[0].rows
    assert [(p.first, p.last) for p in plants] == [
        (1, int(key_rows[0]) + 1 - 3), (int(key_rows[-1]) + 1 + 3, 121)]
    edit = clip_edit.edit
    for plant in plants:
        edit = edit.with_plant(len(edit.plants), plant)
    resolved = resolve(edit, clip)  # raises on a contradiction
    for act in resolved.plants:
        assert not set(act.rows.tolist()) & set(key_rows.tolist())
    assert notes == ["lfoot is planted around the key at frame 61 (not in frames "
                     f"{key_rows[0] + 1}..{key_rows[-1] + 1}, where the key holds it)."]


def test_plant_here_inside_a_pinning_key_says_why_not(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """"Plant here" on a foot at the very frame of a key that pins it: no plant, no error
    in internal notation, a plain reason."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    state = clip_state(tmp_path)
    _pin_feet_and_key_the_hand(state, np.array([0.0, 1.0, 0.0]))
    assert not actions.add_plant_here(state, "lfoot")
    assert state.session.clip_edit.edit.plants == ()
    assert "contradicts" not in state.ui.error_message
    assert "a key holds it" in state.ui.info_message
    assert "lfoot is planted around the key at frame 31" in state.ui.plants_note


def test_detecting_plants_on_the_cmu_walk_with_a_key_pinning_the_feet(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """07_05 walk, a hand key at frame 100 with both feet pinned: Detect foot plants adds
    plants (it used to refuse them all), none acting inside the key's window on its feet,
    and the Plants section's note names the feet planted around it."""
    from conftest import mocap_file

    from ikviewer.edit.resolve import resolve

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    state = make_state(Document.open(mocap_file("07-walk.asf"),
                                     motion=mocap_file("07_05-walk.amc")))
    assert actions.set_motion_frame(state, 100)
    _pin_feet_and_key_the_hand(state, np.array([0.0, 5.4, 0.0]))
    assert actions.detect_foot_plants(state), state.ui.error_message
    clip_edit = state.session.clip_edit
    assert len(clip_edit.edit.plants) >= 2
    resolved = resolve(clip_edit.edit, state.session.document.clip)
    key_rows = set(resolved.keys[0].rows.tolist())
    for plant, act in zip(clip_edit.edit.plants, resolved.plants, strict=True):
        assert plant.bone in ("lfoot", "rfoot")
        assert not set(act.rows.tolist()) & key_rows
    assert "planted around the key at frame 100" in state.ui.plants_note


def _raise_the_left_hand_on_the_walk(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                     frame: int) -> AppState:
    """07_05 walk at `frame`: both feet pinned, the left hand's ball raised 5.4 units (the
    issue's edit) and let go: a key there."""
    from conftest import mocap_file

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    state = make_state(Document.open(mocap_file("07-walk.asf"),
                                     motion=mocap_file("07_05-walk.amc")))
    assert actions.set_motion_frame(state, frame)
    for foot in ("lfoot", "rfoot"):
        assert actions.add_goal(state, ViewerGoalKind.PIN_POSE, foot)
    assert actions.add_goal(state, ViewerGoalKind.REACH, "lhand")
    hand = next(i for i, g in enumerate(state.session.goals) if g.bone == "lhand")
    actions.begin_edit(state, "drag")
    start = state.session.goals[hand].target_world.copy()
    for step in range(1, 6):
        actions.move_handle(state, hand, start + np.array([0.0, 5.4 * step / 5, 0.0]))
        actions.run_ik_frame(state)
    assert actions.key_this_frame(state), state.ui.error_message
    return state


def _root_turn_and_pop_deg(state: AppState, frame: int) -> tuple[float, float]:
    """(the root's turn at `frame` against the original, the largest distance of a rotation
    DOF's change from the mean of its neighbours' inside the key's window), degrees."""
    from ikviewer.edit.resolve import resolve
    from ikviewer.kinematics.fk import forward_kinematics_batch
    from ikviewer.kinematics.rotations import rotation_log

    clip = state.session.document.clip
    row = clip.index(frame)
    fk = forward_kinematics_batch(clip.skeleton, np.stack([clip.original[row],
                                                           clip.values[row]]))
    turn = rotation_log(fk.rotation_bone_to_world[1, 0] @ fk.rotation_bone_to_world[0, 0].T)
    rows = resolve(state.session.clip_edit.edit, clip).keys[0].rows
    window = np.arange(rows[0] - 1, rows[-1] + 2)
    rotation = clip.skeleton.rotation_mask()
    delta = clip.values[window][:, rotation] - clip.original[window][:, rotation]
    pop = np.abs(delta[1:-1] - 0.5 * (delta[:-2] + delta[2:]))
    return float(np.degrees(np.linalg.norm(turn))), float(np.degrees(pop.max()))


def test_a_hand_key_with_the_feet_pinned_does_not_tilt_the_body(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The issue's edit at frame 100: the root turns under 2 degrees (it pitched 7.8, placed
    by the pinned feet) and every goal of the key is reached."""
    state = _raise_the_left_hand_on_the_walk(tmp_path, monkeypatch, 100)
    turn, _ = _root_turn_and_pop_deg(state, 100)
    assert turn < 2.0
    assert all(r.reached for r in state.session.clip_edit.report.keys)


def test_a_hand_key_window_has_no_frame_off_its_neighbours(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The same edit at frame 400 (where every row solved from its own original values
    left a clavicle 7.7 degrees off its neighbours): no rotation DOF's change is more than
    1 degree off the mean of its neighbours' inside the window, and the root turns under
    6 degrees (19 before)."""
    state = _raise_the_left_hand_on_the_walk(tmp_path, monkeypatch, 400)
    turn, pop = _root_turn_and_pop_deg(state, 400)
    assert pop < 1.0 and turn < 6.0
    assert all(r.reached for r in state.session.clip_edit.report.keys)



def test_goals_mode_does_not_highlight_the_chain() -> None:
    """With goals placed, no bone wears the chain's colour (the chain no longer drives the
    IK); back in the simple mode the chain's bones do again."""
    state = make_state()
    chain_colour = np.array([*state.view.display.chain_colour, 1.0])

    def chain_coloured() -> int:
        actions.update_scene(state)
        return int(np.sum(np.all(np.isclose(state.view.scene.bone_colour, chain_colour),
                                 axis=1)))

    assert chain_coloured() > 0
    assert actions.add_goal(state, ViewerGoalKind.PIN_POSE, "lfoot")
    assert state.session.goals_mode and chain_coloured() == 0
    assert actions.clear_goals(state)
    assert chain_coloured() > 0


def test_a_right_click_on_the_ball_offers_the_hand_under_it(ui) -> None:
    """The chain's ball sits on the hand: its menu offers the hand's items too (not only
    "Delete goal"), and "Pin pose" there pins the hand."""
    from ikviewer.viewer.picking import Hit, HitKind

    state = make_state()
    state.ui.context = Hit(HitKind.HANDLE, 0)
    ui.frame(state, 2)
    assert "Delete goal" in ui.rects and "Reach with this bone" in ui.rects
    ui.click(state, "Pin pose")
    assert ("rhand", "pin pose") in [(g.bone, g.kind.value) for g in state.session.goals]


def test_the_error_banner_sits_above_the_timeline(ui, tmp_path: Path) -> None:
    """On a clip, an error message's banner ends above the timeline's top edge (it covered
    the timeline's frame slider)."""
    state = clip_state(tmp_path)
    state.view.viewport_px = (1280, 720)
    state.ui.error_message = "a long message " * 8
    ui.frame(state, 3)
    assert state.ui.timeline_height_px > 0
    x0, y0, x1, y1 = ui.rects["Dismiss"]
    assert y1 < 720 - state.ui.timeline_height_px


def test_a_key_made_in_the_viewer_is_solved_with_the_solver_sections_settings(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The Solver section's settings reach the clip editor's derive of a key made in the
    viewer (through the one rebuild): epsilon 0.05 and damping 0.1 set before the key, the
    derive runs with exactly the session's GoalParams, and the key frame's hand (FK of the
    derived clip) is within 0.05 of the key's target; the defaults' derive gets GoalParams()."""
    from ikviewer.edit import session as edit_session
    from ikviewer.kinematics.fk import forward_kinematics

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    seen: list[GoalParams] = []
    real = edit_session.derive

    def spy(clip, edit, params, **options):
        seen.append(params.ik)
        return real(clip, edit, params, **options)

    monkeypatch.setattr(edit_session, "derive", spy)
    for changes in ({}, {"epsilon": 0.05, "damping": 0.1}):
        seen.clear()
        folder = tmp_path / str(len(changes))
        folder.mkdir()
        state = clip_state(folder, 61, MIDDLE)
        assert state.session.clip_edit.params.ik == state.session.params
        if changes:
            assert actions.set_params(state, **changes)
        _pin_feet_and_key_the_hand(state, np.array([0.0, 1.0, 0.0]))
        assert seen and all(params == state.session.params for params in seen)
        assert (seen[-1] == GoalParams()) is not bool(changes)
        key = state.session.clip_edit.edit.keys[0]
        goal = next(g for g in key.goals if g.bone == "rhand")
        skeleton = state.session.document.skeleton
        values = state.session.document.clip.values[state.session.document.row]
        tip = forward_kinematics(skeleton, values).end_world[skeleton.index("rhand")]
        assert np.linalg.norm(tip - goal.position) <= state.session.params.epsilon


def test_a_key_made_under_a_goals_files_fixed_root_keeps_it(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """`view --goals` with "root": "fixed" on a clip: a hand drag let go makes a key whose
    root is fixed (the clip core then holds the root still over the key's window)."""
    import json

    from ikviewer.formats.goals_json import read_goals_file

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    state = clip_state(tmp_path)
    skeleton = state.session.document.skeleton
    hand = state.session.fk.end_world[skeleton.index("rhand")]
    path = tmp_path / "goals.json"
    path.write_text(json.dumps({"goals": [
        {"bone": "rhand", "position": hand.tolist()}, {"bone": "lfoot", "pin": "pose"}],
        "root": "fixed"}))
    assert actions.apply_goal_spec(state, read_goals_file(path)[0][0]), state.ui.error_message
    _drag_out_of_reach(state, 0, hand.copy())
    key = state.session.clip_edit.edit.keys[0]
    assert key.root == "fixed"
    clip = state.session.document.clip
    root_dofs = skeleton.dof_slice(0)
    np.testing.assert_array_equal(clip.values[:, root_dofs], clip.original[:, root_dofs])


def test_the_key_note_of_a_goal_not_reached_gives_metres_where_the_file_says(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The note after a key that did not reach its goal says how far short in file units and,
    as the Status distance does (`format_length`), in metres where the ASF gives its unit
    (CMU: 1 unit = 0.0564 m); it said only "units"."""
    import re

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    state = clip_state(tmp_path)
    metres_per_unit = state.session.document.skeleton.units.metres_per_unit
    assert metres_per_unit == pytest.approx(0.0254 / 0.45)
    for foot in ("lfoot", "rfoot"):
        assert actions.add_goal(state, ViewerGoalKind.PIN_POSE, foot)
    assert actions.add_goal(state, ViewerGoalKind.REACH, "rhand")
    hand = next(i for i, g in enumerate(state.session.goals) if g.bone == "rhand")
    _drag_out_of_reach(state, hand, state.session.goals[hand].target_world.copy())
    note = state.ui.info_message
    found = re.search(r"rhand ([0-9.e+-]+) units \(([0-9.e+-]+) (cm|m)\) short", note)
    assert found, note
    units, metres = float(found.group(1)), float(found.group(2)) / (
        100.0 if found.group(3) == "cm" else 1.0)
    assert units == pytest.approx(_tip_errors(state)["rhand"], rel=1e-3)
    assert metres == pytest.approx(units * metres_per_unit, rel=5e-3)  # (3 digits shown)
