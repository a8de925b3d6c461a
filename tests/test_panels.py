"""Tests of the ImGui panels: real ImGui without a window (no GL; textures marked uploaded),
driven by mouse and keyboard events at the widgets' recorded positions, so a click goes
through exactly the code a user's click does."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import mocap_file
from test_actions import make_state

from ikviewer.ik import GoalParams, IKSolver, MethodName
from ikviewer.kinematics.fk import forward_kinematics
from ikviewer.model import Skeleton
from ikviewer.resources import default_skeleton_path
from ikviewer.viewer import actions, panels
from ikviewer.viewer.actions.clip import _clip_do
from ikviewer.viewer.document import Document
from ikviewer.viewer.requests import apply_requests
from ikviewer.viewer.state import AppState

imgui = pytest.importorskip("imgui_bundle").imgui
implot = pytest.importorskip("imgui_bundle").implot

RECORDED = ("button", "small_button", "slider_float", "slider_int", "checkbox", "begin_combo",
            "selectable", "input_text", "input_text_with_hint", "drag_float3",
            "menu_item_simple", "collapsing_header", "invisible_button", "text_disabled")


class HeadlessUi:
    """ImGui + ImPlot contexts with no backend; remembers where each labelled widget was."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch, size: tuple[int, int]) -> None:
        from ikviewer.viewer.window import _setup_imgui_style

        # Made current here: ImGui's create_context keeps an earlier context current, and a
        # test that left one open would otherwise lay out (and style) its panels in it.
        self.context = imgui.create_context()
        imgui.set_current_context(self.context)
        self.plot_context = implot.create_context()
        implot.set_current_context(self.plot_context)
        self.io = imgui.get_io()
        _setup_imgui_style(1.0)  # the viewer's font and style: the layout a user sees
        self.io.display_size = imgui.ImVec2(*size)
        self.io.delta_time = 1.0 / 60.0
        self.io.backend_flags |= imgui.BackendFlags_.renderer_has_textures
        self.rects: dict[str, tuple[float, float, float, float]] = {}
        # Each widget's window's visible area (its clip rect) when it was drawn.
        self.visible_in: dict[str, tuple[float, float, float, float]] = {}
        for name in RECORDED:
            monkeypatch.setattr(imgui, name, self._recording(getattr(imgui, name)))

    def _recording(self, real: Callable[..., Any]) -> Callable[..., Any]:
        def wrapper(label: str, *args: Any, **kwargs: Any) -> Any:
            result = real(label, *args, **kwargs)
            low, high = imgui.get_item_rect_min(), imgui.get_item_rect_max()
            self.rects[label] = (low.x, low.y, high.x, high.y)
            clip = imgui.internal.get_current_window().clip_rect
            self.visible_in[label] = (clip.min.x, clip.min.y, clip.max.x, clip.max.y)
            return result

        return wrapper

    def frame(self, state: AppState, count: int = 1) -> None:
        for _ in range(count):
            imgui.new_frame()
            panels.draw_panels(state)
            apply_requests(state)
            imgui.render()
            for texture in imgui.get_platform_io().textures:
                texture.status = imgui.ImTextureStatus.ok

    def click(self, state: AppState, label: str, fraction_x: float = 0.5) -> None:
        """Move to the widget called `label` (at `fraction_x` of its width) and click."""
        self.frame(state, 3)  # auto-sized windows settle over a couple of frames
        assert label in self.rects, f"no widget {label!r} was drawn"
        self.scroll_into_view(state, label)
        x0, y0, x1, y1 = self.rects[label]
        self.io.add_mouse_pos_event(x0 + (x1 - x0) * fraction_x, (y0 + y1) / 2.0)
        self.frame(state)
        self.io.add_mouse_button_event(0, True)
        self.frame(state)
        self.io.add_mouse_button_event(0, False)
        self.frame(state, 2)

    def scroll_into_view(self, state: AppState, label: str, max_turns: int = 60) -> None:
        """Turn the mouse wheel over the window of the widget called `label`, as a user
        would, until the widget's middle lies inside that window's visible area (a panel
        taller than the screen scrolls; a click outside it would hit nothing). Fails the test
        when it cannot be brought into view."""
        for _ in range(max_turns):
            x0, y0, x1, y1 = self.rects[label]
            left, top, right, bottom = self.visible_in[label]
            middle = (y0 + y1) / 2.0
            if top <= middle <= bottom and left < x1 and x0 < right:
                return
            self.io.add_mouse_pos_event((left + right) / 2.0, (top + bottom) / 2.0)
            self.io.add_mouse_wheel_event(0.0, -1.0 if middle > bottom else 1.0)
            self.frame(state)
        pytest.fail(f"widget {label!r} at {self.rects[label]} stays outside its window's "
                    f"visible area {self.visible_in[label]}")

    def drag(self, state: AppState, label: str, from_x: float, to_x: float) -> None:
        """Press on the widget called `label` at fraction `from_x` of its width, move to
        `to_x` in a few steps, release."""
        self.frame(state, 3)
        x0, y0, x1, y1 = self.rects[label]
        y = (y0 + y1) / 2.0
        self.io.add_mouse_pos_event(x0 + (x1 - x0) * from_x, y)
        self.frame(state)
        self.io.add_mouse_button_event(0, True)
        self.frame(state)
        for step in range(1, 4):
            self.io.add_mouse_pos_event(x0 + (x1 - x0) * (from_x + (to_x - from_x) * step / 3), y)
            self.frame(state)
        self.io.add_mouse_button_event(0, False)
        self.frame(state, 2)

    def type_text(self, state: AppState, text: str, enter: bool = False) -> None:
        for char in text:
            self.io.add_input_character(ord(char))
        self.frame(state)
        if enter:
            self.io.add_key_event(imgui.Key.enter, True)
            self.frame(state)
            self.io.add_key_event(imgui.Key.enter, False)
            self.frame(state, 2)

    def close(self) -> None:
        implot.destroy_context(self.plot_context)
        imgui.destroy_context(self.context)  # (no context is current after this)


@pytest.fixture
def ui(monkeypatch: pytest.MonkeyPatch) -> Iterator[HeadlessUi]:
    headless = HeadlessUi(monkeypatch, (1280, 720))
    try:
        yield headless
    finally:
        headless.close()


def _solve_iterations(state: AppState, target: np.ndarray) -> int:
    """Iterations the session's one Stepper takes to `target` from the pose shown."""
    actions.set_target(state, target)
    return state.session.stepper.iterate(state.session.document.values, 10**5).iterations


# ---- pure helpers ----------------------------------------------------------------------------
def test_bone_items_are_in_tree_order_with_depths_and_filter() -> None:
    """The picker lists bones in tree order, indented by depth, filtered case-insensitively."""
    skeleton: Skeleton = Document.open().loaded.skeleton
    items = panels.bone_items(skeleton)
    assert [item.index for item in items] == list(range(skeleton.n_bones))
    assert items[0].depth == 0
    rhand = skeleton.index("rhand")
    assert items[rhand].depth == len(skeleton.ancestors(rhand)) - 1
    assert items[rhand].label == f"rhand  #{rhand}"
    matches = panels.bone_items(skeleton, "HAND")
    assert [item.label.split()[0] for item in matches] == ["lhand", "rhand"]
    assert panels.bone_items(skeleton, "zzz") == []


def test_lengths_show_file_units_and_metres() -> None:
    """Distances show the file unit and, where the file says how long it is, mm/cm/m."""
    skeleton = Document.open().loaded.skeleton
    metres = skeleton.units.metres_per_unit
    assert metres == pytest.approx(2.54 / 100 / 0.45)
    assert panels.format_length(1.0, skeleton) == f"1 units ({metres * 100:.3g} cm)"
    assert panels.format_length(0.1, skeleton) == f"0.1 units ({0.1 * metres * 1000:.3g} mm)"
    assert panels.format_length(100.0, skeleton).endswith(" m)")
    assert panels.format_length(float("nan"), skeleton) == "-"


def test_plot_limits_cover_the_data_and_epsilon() -> None:
    """The log plot's y range includes every positive sample and the epsilon line."""
    low, high = panels.plot_y_limits(np.array([0.5, 2e-5, 0.0, np.nan]), 1e-3)
    assert low < 2e-5 and high > 0.5
    low, high = panels.plot_y_limits(np.zeros(0), 1e-3)
    assert low < 1e-3 < high


# ---- the panels, clicked -----------------------------------------------------------------------
def test_panels_draw_for_every_solver(ui: HeadlessUi) -> None:
    """Every solver's settings draw; damping shows for DLS/SDLS, the tolerance for pinv."""
    state = make_state()
    for name in MethodName:
        state.session.params = GoalParams(method=name)
        ui.rects.clear()
        ui.frame(state, 2)
        assert ("Damping" in ui.rects) == (name in (MethodName.DLS, MethodName.SDLS))
        assert ("Pinv tolerance" in ui.rects) == (name is MethodName.PINV)
    x0, _, x1, _ = ui.rects["Step"]
    assert x1 <= actions.panel_width_px(state, left=True)  # the IK panel is a left column


def test_pause_button_pauses_the_ik(ui: HeadlessUi) -> None:
    """Clicking "Pause" pauses the IK; the button then offers "Resume"."""
    state = make_state()
    ui.click(state, "Pause IK (P)")
    assert state.session.paused and state.session.target_state == "paused"
    ui.click(state, "Resume IK (P)")
    assert not state.session.paused


def test_method_combo_changes_the_solver(ui: HeadlessUi) -> None:
    """Picking CCD in the Method combo makes the solver take CCD steps."""
    state = make_state()
    target = state.session.status.end_world + np.array([3.0, -3.0, 2.0])
    start = state.session.document.values.copy()
    ui.click(state, "Method")
    ui.click(state, panels.SOLVER_LABELS["ccd"])
    assert state.session.params.method is MethodName.CCD
    expected = IKSolver(state.session.document.chain, GoalParams(method="ccd")).iterate(
        start, target, 1).values
    actions.set_target(state, target)
    assert state.session.stepper.iterate(start, 1).values == pytest.approx(expected)
    dls = IKSolver(state.session.document.chain, GoalParams(method="dls")).iterate(
        start, target, 1)
    assert np.max(np.abs(expected - dls.values)) > 1e-3


def test_end_bone_picker_filters_and_changes_the_chain(ui: HeadlessUi) -> None:
    """Open the end-bone combo, type "lrad", click lradius: the solver's chain ends there."""
    state = make_state()
    skeleton = state.session.document.loaded.skeleton
    ui.click(state, "##End bone")
    ui.type_text(state, "lrad")
    label = f"lradius  #{skeleton.index('lradius')}"
    assert label in ui.rects
    ui.click(state, label)
    assert state.session.document.chain.names[-1] == "lradius"
    assert state.session.stepper.problem.goals[0].bone == "lradius"
    assert state.ui.end_filter == "lrad"


def test_escape_closes_the_bone_picker(ui: HeadlessUi) -> None:
    """Esc closes an open bone picker (its filter box has the keyboard) without a change."""
    state = make_state()
    ui.click(state, "##End bone")
    ui.type_text(state, "lrad")
    assert "##filter" in ui.rects
    ui.io.add_key_event(imgui.Key.escape, True)
    ui.frame(state)
    ui.io.add_key_event(imgui.Key.escape, False)
    ui.frame(state, 2)
    ui.rects.clear()
    ui.frame(state)
    assert "##filter" not in ui.rects
    assert state.session.document.chain.names[-1] == "rhand"


def test_start_bone_picker_enter_picks_the_first_match(ui: HeadlessUi) -> None:
    """Typing a filter and pressing Enter picks the first matching bone as the start."""
    state = make_state()
    ui.click(state, "##Start bone")
    ui.type_text(state, "rhumer", enter=True)
    assert state.session.document.chain.names[0] == "rhumerus"


def test_step_slider_changes_the_iteration_count(ui: HeadlessUi) -> None:
    """Dragging the Step slider to its low end makes the solve take more iterations."""
    state = make_state()
    target = state.session.status.end_world + np.array([3.0, -3.0, 2.0])
    before = _solve_iterations(state, target)
    ui.click(state, "Step", fraction_x=0.15)
    assert state.session.params.step < 0.1
    assert _solve_iterations(state, target) > before * 2


def test_log_slider_values_have_two_digits_and_exact_decades() -> None:
    """A log slider's position maps to a 2-significant-digit value inside its range."""
    assert panels.log_slider_value(-4.0, 1e-6, 1.0) == 1e-4
    assert panels.log_slider_value(np.log10(0.0314159), 1e-6, 1.0) == 0.031
    assert panels.log_slider_value(-9.0, 1e-6, 1.0) == 1e-6
    assert panels.log_slider_value(3.0, 1e-6, 1.0) == 1.0


@pytest.mark.parametrize(("label", "field", "solver"), [
    ("Epsilon", "epsilon", "dls"), ("Damping", "damping", "dls"),
    ("Pinv tolerance", "pinv_tolerance", "pinv"),
])
def test_log_sliders_pick_values_inside_their_range(ui: HeadlessUi, label: str, field: str,
                                                      solver: str) -> None:
    """Clicking a log slider's track moves the value along it (ImGui's own logarithmic
    mode with a "%e" format jumped to 10 at the first touch, whatever the range)."""
    state = make_state(method=solver)
    ui.click(state, label, fraction_x=0.05)
    low_value = getattr(state.session.params, field)
    ui.click(state, label, fraction_x=0.3)
    high_value = getattr(state.session.params, field)
    reach = state.session.document.chain.reach
    top = {"epsilon": 0.1 * reach, "damping": 1.0, "pinv_tolerance": 0.1}[field]
    assert 0.0 < low_value < high_value < top / 10.0
    assert high_value / low_value > 10.0  # log scale: 25% of the track spans decades


def test_exact_log_values_are_checked_and_clamped() -> None:
    """A typed value is kept as typed inside the range, clamped outside, refused if <= 0/NaN."""
    assert panels.exact_log_value(2.5e-4, 1e-6, 1.0) == 2.5e-4
    assert panels.exact_log_value(7.0, 1e-6, 1.0) == 1.0
    assert panels.exact_log_value(1e-12, 1e-6, 1.0) == 1e-6
    for bad in (0.0, -1e-3, float("nan"), float("inf")):
        assert panels.exact_log_value(bad, 1e-6, 1.0) is None


def _ctrl_click_and_type(ui: HeadlessUi, state: AppState, label: str, text: str) -> None:
    """Ctrl+click the widget `label`, select all in the box that opens, type `text`, Enter."""
    ui.frame(state, 3)
    x0, y0, x1, y1 = ui.rects[label]
    ui.io.add_mouse_pos_event(x0 + (x1 - x0) * 0.2, (y0 + y1) / 2.0)
    ui.frame(state)
    ui.io.add_key_event(imgui.Key.mod_ctrl, True)
    ui.io.add_key_event(imgui.Key.left_ctrl, True)
    ui.io.add_mouse_button_event(0, True)
    ui.frame(state)
    ui.io.add_mouse_button_event(0, False)
    ui.frame(state)
    ui.io.add_key_event(imgui.Key.a, True)  # Ctrl+A: replace the shown value
    ui.frame(state)
    ui.io.add_key_event(imgui.Key.a, False)
    ui.io.add_key_event(imgui.Key.left_ctrl, False)
    ui.io.add_key_event(imgui.Key.mod_ctrl, False)
    ui.frame(state)
    ui.type_text(state, text, enter=True)


@pytest.mark.parametrize(("label", "field", "solver", "text", "expected"), [
    ("Epsilon", "epsilon", "dls", "2.5e-4", 2.5e-4),
    ("Damping", "damping", "dls", "0.0123", 0.0123),
    ("Damping", "damping", "sdls", "50", 1.0),  # clamped to the slider's top
    ("Pinv tolerance", "pinv_tolerance", "pinv", "3e-7", 3e-7),
])
def test_ctrl_click_types_an_exact_log_slider_value(ui: HeadlessUi, label: str, field: str,
                                                    solver: str, text: str,
                                                    expected: float) -> None:
    """Ctrl+click on a log slider opens a box; the typed value (clamped) is used exactly."""
    state = make_state(method=solver)
    before = getattr(state.session.params, field)
    _ctrl_click_and_type(ui, state, label, text)
    assert getattr(state.session.params, field) == pytest.approx(expected, rel=1e-12)
    assert getattr(state.session.params, field) != before


def test_solver_settings_reach_the_goals_solve(ui: HeadlessUi) -> None:
    """In goals mode the Solver section's epsilon (typed into its slider) and step reach the
    goals Stepper that runs: a hand's drag stops as soon as it is within the new epsilon
    (0.05, well short of the default 0.001), and "reached" is judged with it."""
    state = make_state(method="dls")
    assert actions.add_goal(state, "reach", "lhand")
    hand = len(state.session.goals) - 1
    _ctrl_click_and_type(ui, state, "Epsilon", "0.05")
    assert state.session.params.epsilon == pytest.approx(0.05)
    assert actions.set_params(state, step=0.5)
    stepper = state.session.stepper
    assert stepper.params.epsilon == pytest.approx(0.05) and stepper.params.step == 0.5
    target = state.session.goals[hand].target_world + np.array([-3.0, 2.0, 4.0])
    actions.move_handle(state, hand, target)
    for _ in range(200):
        actions.run_ik_frame(state)
    report = actions.goal_reports(state)[hand]
    assert report.reached and 1e-3 < report.position_error <= 0.05
    skeleton = state.session.document.skeleton
    tip = forward_kinematics(skeleton, state.session.document.values).end_world[
        skeleton.index("lhand")]
    assert 1e-3 < np.linalg.norm(tip - target) <= 0.05


def test_solver_settings_reach_the_chain_solve(ui: HeadlessUi) -> None:
    """In the simple (chain) mode the Solver section's epsilon (typed into its slider) and
    step reach the one Stepper that runs: a drag of the ball stops as soon as the hand is
    within the new epsilon (0.05, well short of the default 0.001)."""
    state = make_state(method="dls")
    assert not state.session.goals_mode
    _ctrl_click_and_type(ui, state, "Epsilon", "0.05")
    assert state.session.params.epsilon == pytest.approx(0.05)
    assert actions.set_params(state, step=0.5)
    stepper = state.session.stepper
    assert stepper.params is state.session.params
    target = state.session.status.end_world + np.array([2.0, -2.0, 1.5])
    actions.move_handle(state, 0, target)
    iterations = 0
    for _ in range(200):
        actions.run_ik_frame(state)
        iterations += state.session.status.frame_iterations
    assert state.session.status.state == "converged" and iterations > 0
    skeleton = state.session.document.skeleton
    tip = forward_kinematics(skeleton, state.session.document.values).end_world[
        skeleton.index(state.session.document.chain.names[-1])]
    assert 1e-3 < np.linalg.norm(tip - target) <= 0.05
    assert state.session.status.distance == pytest.approx(np.linalg.norm(tip - target))


def test_ctrl_click_refuses_a_non_positive_value(ui: HeadlessUi) -> None:
    """Typing 0 or a negative number in the exact box leaves epsilon as it was."""
    state = make_state(method="dls")
    before = state.session.params.epsilon
    _ctrl_click_and_type(ui, state, "Epsilon", "-1e-3")
    assert state.session.params.epsilon == before


def test_iterations_slider_is_logarithmic(ui: HeadlessUi) -> None:
    """The iterations-per-frame slider (1..100) is logarithmic: its middle is about 10."""
    state = make_state()
    ui.click(state, "Iterations/frame", fraction_x=0.05)
    assert state.session.iterations_per_frame < 3
    # The widget's rect holds the track (1 - LABEL_WIDTH of it) and the label.
    ui.click(state, "Iterations/frame", fraction_x=(1.0 - panels.LABEL_WIDTH) / 2.0)
    assert 5 <= state.session.iterations_per_frame <= 20


def test_limits_checkbox_and_ball_button(ui: HeadlessUi) -> None:
    """The limits checkbox toggles use_limits; the ball button puts the ball on the hand."""
    state = make_state()
    assert state.session.params.use_limits
    ui.click(state, "Joint limits")
    assert not state.session.params.use_limits
    ui.click(state, "Put ball at end effector")
    assert state.session.document.target_world == pytest.approx(state.session.status.end_world)


def test_save_asks_before_replacing_an_existing_file(ui: HeadlessUi, tmp_path: Path) -> None:
    """Save onto an existing file opens a confirmation; "Replace" writes the AMC."""
    state = make_state()
    out = tmp_path / "pose.amc"
    out.write_text("old")
    state.ui.file_ui.save_path = str(out)
    ui.click(state, "Save pose")
    assert state.ui.file_ui.confirm_overwrite
    assert out.read_text() == "old"
    ui.click(state, "Replace")
    assert out.read_text().startswith("# AMC")
    assert "saved" in state.ui.info_message


def test_errors_show_until_dismissed(ui: HeadlessUi, tmp_path: Path) -> None:
    """A failed open shows its message in the window; "Dismiss" hides it."""
    state = make_state()
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT\n")
    assert not actions.open_file(state, bad)
    assert state.ui.error_message.startswith(str(bad))
    ui.click(state, "Dismiss")
    assert state.ui.error_message == ""


def test_open_through_the_built_in_browser(ui: HeadlessUi, monkeypatch) -> None:
    """"Open skeleton..." without a native dialog shows the browser; a typed path opens."""
    monkeypatch.setattr("ikviewer.viewer.filebrowser.native_dialog_available", lambda: False)
    asf = mocap_file("02.asf")
    state = make_state()
    ui.click(state, "Open skeleton...")
    assert state.ui.file_ui.browser is not None
    assert "##typedpath" in ui.rects
    # The built-in skeleton lives in the package: the browser lists the current folder.
    assert state.ui.file_ui.browser.folder == str(Path.cwd())
    ui.click(state, "##typedpath")
    ui.io.add_key_event(imgui.Key.mod_ctrl, True)
    ui.io.add_key_event(imgui.Key.a, True)
    ui.frame(state)
    ui.io.add_key_event(imgui.Key.a, False)
    ui.io.add_key_event(imgui.Key.mod_ctrl, False)
    ui.type_text(state, str(asf), enter=True)
    assert state.ui.file_ui.browser is None
    assert state.session.document.loaded.path == asf, state.ui.error_message
    assert state.session.document.loaded.skeleton.name != "ikviewer-default"


def test_panels_post_requests_that_the_loop_applies(monkeypatch: pytest.MonkeyPatch) -> None:
    """Drawing the panels with a click on a solver changes nothing in the session; the change
    is a request, applied by `apply_requests` (as the loop does after the panels)."""
    state = make_state()
    ui = HeadlessUi(monkeypatch, (1280, 720))
    applied: list[int] = []
    real_apply = apply_requests
    monkeypatch.setattr(f"{__name__}.apply_requests",
                        lambda s: applied.append(len(s.ui.requests)) or 0)
    try:
        ui.click(state, "Reset pose (R)")
    finally:
        ui.close()  # (left open, later tests' panels were drawn in this context)
    assert sum(applied) >= 1 and state.ui.requests
    assert all(action is actions.reset_pose for action, _, _ in state.ui.requests)
    values = state.session.document.values.copy()
    values[5] += 0.3
    actions.set_pose_values(state, values)
    real_apply(state)
    assert not state.ui.requests
    np.testing.assert_array_equal(state.session.document.values,
                                  state.session.document._initial_values)


# ---- defects 2 and 5: typed frame numbers and one clamping rule ----------------------------
TINY_BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 0 10 0
    }
  }
}
MOTION
Frames: 1
Frame Time: 0.0333333
0 0 0 0 0 0 0 0 0
"""


def _five_frame_document(tmp_path: Path) -> Document:
    """The built-in skeleton with a 5-frame AMC (frames 1..5, each a different pose)."""
    from ikviewer.formats.amc import write_amc
    from ikviewer.model import Motion

    skeleton = Document.open().skeleton
    frames = np.zeros((5, skeleton.n_dofs))
    frames[:, skeleton.dof_slice(skeleton.index("rhumerus"))] = np.arange(5)[:, None] * 0.1
    amc = tmp_path / "five.amc"
    write_amc(amc, Motion(skeleton, frames, np.arange(1, 6), 1.0 / 120.0))
    return Document.open(default_skeleton_path(), motion=amc)


@pytest.mark.parametrize(("typed", "expected"), [("1", 1), ("3", 3), ("5", 5), ("99", 5)])
def test_typing_a_frame_number_shows_that_frame(ui: HeadlessUi, tmp_path: Path, typed: str,
                                                expected: int) -> None:
    """Ctrl+click on the Frame slider and typing N shows frame N (not N + 1); a number past
    the last frame shows the last one and says it was clamped."""
    state = make_state(_five_frame_document(tmp_path))
    actions.set_motion_frame(state, 2)
    _ctrl_click_and_type(ui, state, "##Frame", typed)
    assert state.session.document.frame == expected
    if typed == "99":
        assert state.ui.clamp_note is not None and "clamped to 5" in state.ui.clamp_note[1]
    else:
        assert state.ui.clamp_note is None


@pytest.mark.parametrize(("label", "typed", "field", "expected"), [
    ("Step", "17", "step", 1.0),
    ("Angle cap", "100", "max_angle_step_deg", 90.0),
    ("Epsilon", "1e9", "epsilon", None),  # the top of its range (10% of the reach)
])
def test_typed_values_are_clamped_to_the_slider_with_a_note(
    ui: HeadlessUi, label: str, typed: str, field: str, expected: float | None
) -> None:
    """Every slider follows one rule: a typed value outside the range is clamped to it and a
    note under the slider says so."""
    state = make_state()
    _ctrl_click_and_type(ui, state, label, typed)
    value = getattr(state.session.params, field)
    if expected is None:
        expected = 0.1 * state.session.document.chain.reach
    assert value == pytest.approx(expected, rel=1e-9)
    assert state.ui.clamp_note is not None and state.ui.clamp_note[0] == label
    assert "clamped" in state.ui.clamp_note[1] and typed.replace("1e9", "1e+09") in (
        state.ui.clamp_note[1])


def test_iterations_typed_past_the_slider_are_clamped(ui: HeadlessUi) -> None:
    """Iterations/frame typed as 500 (the slider ends at 100) is 100, with the note."""
    state = make_state()
    _ctrl_click_and_type(ui, state, "Iterations/frame", "500")
    assert state.session.iterations_per_frame == 100
    assert state.ui.clamp_note is not None and "clamped to 100" in state.ui.clamp_note[1]


def test_joint_limits_disabled_for_a_file_without_limits(ui: HeadlessUi, tmp_path: Path) -> None:
    """A BVH (no limits) shows "Joint limits" unchecked and disabled: a click changes nothing;
    the built-in ASF (limits) toggles it."""
    bvh = tmp_path / "tiny.bvh"
    bvh.write_text(TINY_BVH)
    state = make_state(Document.open(bvh, start="Spine", end="Spine_end"))
    assert not panels.file_has_limits(state.session.document.skeleton)
    before = state.session.params.use_limits
    ui.click(state, "Joint limits")
    assert state.session.params.use_limits == before and not state.ui.requests
    asf = make_state()
    assert panels.file_has_limits(asf.session.document.skeleton)
    ui.click(asf, "Joint limits")
    assert asf.session.params.use_limits is not before


@pytest.mark.parametrize("size", [(800, 600), (1920, 1080)])
def test_every_widget_fits_its_column(monkeypatch: pytest.MonkeyPatch, size: tuple[int, int],
                                      tmp_path: Path) -> None:
    """At 800x600 one column holds every section (the File and solver widgets too) and no
    widget reaches past it; at 1920x1080 two columns. A long BVH bone name fits the picker."""
    from ikviewer.viewer.layout import panel_layout

    bvh = tmp_path / "long.bvh"
    bvh.write_text(TINY_BVH.replace("Spine", "mixamorig:RightForeArmTwist"))
    state = make_state(Document.open(bvh))
    state.view.viewport_px = size
    headless = HeadlessUi(monkeypatch, size)
    try:
        headless.frame(state, 4)
        layout = panel_layout(size)
        assert layout.columns == (1 if size[0] == 800 else 2)
        assert "Frame (F)" in headless.rects and "Method" not in ("",)
        for label, (x0, _, x1, _) in headless.rects.items():
            if x0 < size[0] / 2:
                assert x1 <= layout.left_px + 0.5, f"{label} reaches past the left column"
            else:
                assert x0 >= size[0] - layout.right_px - 0.5, label
        x0, _, x1, _ = headless.rects["##End bone"]
        name = state.session.document.skeleton.bones[state.session.document.chain.end].name
        assert "mixamorig:RightForeArmTwist" in name
        needed = imgui.calc_text_size(f"{name}  #99").x + imgui.get_frame_height()
        assert x1 - x0 >= needed
    finally:
        headless.close()


def test_the_lengths_line_wraps_inside_the_file_section(ui: HeadlessUi, tmp_path: Path) -> None:
    """A BVH whose height reads as metres says so in a line longer than the right column: it
    wraps inside the column (it was cut at the edge, "... from its he"), and the buttons
    below it still take a click (Save pose writes the file)."""
    bvh = Path(__file__).parent / "data" / "wild" / "games105_walk60.bvh"
    state = make_state(Document.open(bvh))
    ui.frame(state, 3)
    line = next(label for label in ui.rects if label.startswith("Lengths in file units"))
    assert "from its height" in line
    _, _, right, _ = ui.visible_in[line]
    x0, y0, x1, y1 = ui.rects[line]
    assert x1 <= right + 0.5, f"{line!r} reaches past the column ({x1} > {right})"
    assert y1 - y0 > 1.5 * imgui.get_text_line_height(), "the line did not wrap"
    out = tmp_path / "pose.bvh"
    state.ui.file_ui.save_path = str(out)
    ui.click(state, "Save pose")
    assert out.exists(), state.ui.error_message


def test_a_click_below_the_panels_edge_scrolls_to_the_widget(monkeypatch: pytest.MonkeyPatch,
                                                              tmp_path: Path) -> None:
    """In a window too short for the right column, Save clip lies below the panel's visible
    area; the headless click turns the wheel over the panel, as a user would, and then the
    click saves (a click at its recorded place would hit nothing)."""
    state = make_state(_five_frame_document(tmp_path))
    state.view.viewport_px = (1280, 420)
    headless = HeadlessUi(monkeypatch, (1280, 420))
    try:
        headless.frame(state, 3)
        _, top, _, bottom = headless.visible_in["Save clip"]
        assert headless.rects["Save clip"][1] > bottom, "Save clip is not below the edge"
        out = tmp_path / "scrolled.amc"
        state.ui.file_ui.save_path = str(out)
        headless.click(state, "Save clip")
    finally:
        headless.close()
    assert out.exists(), state.ui.error_message


# ---- defect 7: the small ones --------------------------------------------------------------
def test_slider_grabs_are_thin_and_translucent(ui: HeadlessUi) -> None:
    """The viewer's style: slider grabs at most 6 px wide and half transparent, so the value
    printed on a slider shows through; sizes scale with the UI."""
    from ikviewer.viewer.panels.style import apply_style

    style = imgui.get_style()
    apply_style(style)
    assert style.grab_min_size <= 6.0
    assert style.color_(imgui.Col_.slider_grab).w <= 0.5
    assert style.color_(imgui.Col_.slider_grab_active).w <= 0.5
    apply_style(style, 2.0)
    assert style.grab_min_size == pytest.approx(10.0)


def test_frame_counts_read_as_english() -> None:
    """"1 frame", "2 frames", in the File section's motion line."""
    from types import SimpleNamespace

    from ikviewer.viewer.panels.file import frames_text, motion_summary

    assert frames_text(1) == "1 frame" and frames_text(517) == "517 frames"
    one = SimpleNamespace(motion=SimpleNamespace(n_frames=1), motion_path=None)
    assert motion_summary(one) == "Motion: 1 frame in the BVH"
    amc = SimpleNamespace(motion=SimpleNamespace(n_frames=1), motion_path=Path("/x/a.amc"))
    assert motion_summary(amc) == "Motion: a.amc (1 frame)"
    assert motion_summary(SimpleNamespace(motion=None, motion_path=None)) == ""


@pytest.mark.parametrize("typed", ["x.amcfr ", "x.amcfr", " x.amc", "x.amc ", "x.bvh", ".amc",
                                   "", "   "])
def test_save_refuses_a_name_that_is_not_an_amc(tmp_path: Path, typed: str,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    """The save field's "x.amcfr " (or spaces, another extension, no name) is refused with a
    message and nothing is written; "x.AMC" is fine."""
    monkeypatch.chdir(tmp_path)
    state = make_state()
    assert not actions.save_pose(state, typed)
    assert state.ui.error_message
    assert list(tmp_path.iterdir()) == []
    assert actions.save_pose(state, "x.AMC"), state.ui.error_message
    assert [p.name for p in tmp_path.iterdir()] == ["x.AMC"]


def test_file_browser_starts_in_the_current_or_last_folder(tmp_path: Path,
                                                           monkeypatch: pytest.MonkeyPatch
                                                           ) -> None:
    """With the built-in skeleton (inside the package) the chooser opens in the current
    folder, not site-packages; after a file was chosen, in that file's folder."""
    from ikviewer.viewer.panels.file_browser import _use_chosen_path

    monkeypatch.chdir(tmp_path)
    state = make_state()
    loaded = state.session.document.loaded
    assert actions.browser_start(state, loaded.path) == tmp_path
    other = tmp_path / "elsewhere"
    other.mkdir()
    _use_chosen_path(state, "save", str(other / "pose.amc"))
    assert actions.browser_start(state, loaded.path) == other
    fresh = make_state()
    outside = tmp_path / "a.asf"
    assert actions.browser_start(fresh, outside) == outside


def test_save_clip_writes_every_frame_with_the_edits(ui: HeadlessUi, tmp_path: Path) -> None:
    """"Save clip" writes all five frames with the file's numbers, frame 3 edited and the
    others as opened; "unsaved changes" shows until then."""
    from ikviewer.formats.amc import read_amc

    state = make_state(_five_frame_document(tmp_path))
    original = state.session.document.clip.original.copy()
    actions.set_motion_frame(state, 3)
    actions.set_target(state, state.session.status.end_world + np.array([1.0, -1.0, 1.0]))
    for _ in range(30):
        actions.run_ik_frame(state)
    edited = state.session.document.values.copy()
    actions.set_motion_frame(state, 4)
    assert actions.unsaved(state)
    out = tmp_path / "whole.amc"
    state.ui.file_ui.save_path = str(out)
    ui.click(state, "Save clip")
    assert not actions.unsaved(state), state.ui.error_message
    saved = read_amc(out, state.session.document.skeleton)
    assert saved.frame_numbers.tolist() == [1, 2, 3, 4, 5]
    np.testing.assert_allclose(saved.frames[2], edited, atol=1e-5)
    np.testing.assert_allclose(np.delete(saved.frames, 2, axis=0), np.delete(original, 2, axis=0),
                               atol=1e-5)


def test_right_click_a_bone_opens_the_goal_menu(ui: HeadlessUi) -> None:
    """A right-click (no drag) on the left forearm opens its menu; "Pin pose" there adds a
    pin on that bone (goals mode: the chain's ball first); the Goals section lists both with
    a delete button, and its "x" deletes."""
    from ikviewer.viewer import input as viewer_input
    from ikviewer.viewer.picking import Hit, HitKind

    state = make_state()
    lradius = state.session.document.skeleton.index("lradius")
    fk = state.session.fk
    middle = (fk.start_world[lradius] + fk.end_world[lradius]) / 2.0
    x, y = state.view.camera.project(middle[None], state.view.viewport_px).screen_px[0]
    viewer_input.on_cursor_pos(state, float(x), float(y))
    viewer_input.on_mouse_button(state, viewer_input.MOUSE_RIGHT, True, 0, False)
    viewer_input.on_mouse_button(state, viewer_input.MOUSE_RIGHT, False, 0, False)
    assert state.ui.context == Hit(HitKind.BONE, lradius)
    ui.click(state, "Pin pose")
    assert [(g.bone, g.kind.value) for g in state.session.goals] == [
        ("rhand", "reach"), ("lradius", "pin pose")]
    ui.frame(state, 2)
    assert "x" in ui.rects and "Posture" in ui.rects
    ui.click(state, "x")  # the last drawn "x": the pin's
    assert [g.bone for g in state.session.goals] == []  # a pin alone: back to the chain


def test_unsaved_changes_are_asked_about_before_quit_and_open(ui: HeadlessUi,
                                                              tmp_path: Path) -> None:
    """With an edited frame, Ctrl+Q opens the prompt instead of quitting: Cancel stays,
    Discard quits; opening another file waits for the answer too, and Save clip saves and
    then opens it."""
    from ikviewer.viewer import input as viewer_input

    state = make_state(_five_frame_document(tmp_path))
    actions.set_target(state, state.session.status.end_world + np.array([1.0, -1.0, 1.0]))
    for _ in range(10):
        actions.run_ik_frame(state)
    assert actions.unsaved(state)
    viewer_input.on_key(state, viewer_input.KEY_Q, True, False, mods=viewer_input.MOD_CONTROL)
    assert not state.ui.quit_requested and state.ui.pending is not None
    ui.click(state, "Cancel")
    assert not state.ui.quit_requested and state.ui.pending is None
    viewer_input.on_key(state, viewer_input.KEY_Q, True, False, mods=viewer_input.MOD_CONTROL)
    ui.click(state, "Discard")
    assert state.ui.quit_requested
    # Opening another file: asked first; "Save clip" writes the clip, then opens.
    state.ui.quit_requested = False
    out = tmp_path / "kept.amc"
    state.ui.file_ui.save_path = str(out)
    actions.guarded(state, actions.open_file, default_skeleton_path())
    assert state.ui.pending is not None and state.session.document.clip.n_frames == 5
    ui.click(state, "Save clip")
    assert out.is_file() and state.session.document.clip.n_frames == 1


def test_curves_and_the_iteration_plot_draw(ui: HeadlessUi, tmp_path: Path) -> None:
    """With a clip, the Curves section opens and draws the curves of the bone the IK turned
    most (one of the chain's, issue 22 defect 8); the plot by iteration shows the current
    solve (its points are the iterations run)."""
    state = make_state(_five_frame_document(tmp_path))
    actions.set_target(state, state.session.status.end_world + np.array([1.0, -1.0, 1.0]))
    for _ in range(5):
        actions.run_ik_frame(state)
    assert len(state.session.convergence) == state.session.status.iterations_total > 0
    ui.click(state, "by iteration")
    assert state.ui.plot_by_iteration
    ui.click(state, "Curves")  # unfold: the curves draw (original, edited, limits, frame)
    ui.frame(state, 2)
    from ikviewer.viewer.panels.curves import bone_under_edit, curve_bone

    assert curve_bone(state) == bone_under_edit(state)
    assert curve_bone(state) in set(state.session.document.chain.bone_indices)


def test_bvh_position_convention_shows_and_switches(ui: HeadlessUi, tmp_path: Path) -> None:
    """A BVH shows the position convention it was read with; choosing the other opens the
    file again that way (the skeleton's metadata says so)."""
    bvh = tmp_path / "tiny.bvh"
    bvh.write_text(TINY_BVH)
    state = make_state(Document.open(bvh))
    current = state.session.document.skeleton.metadata["bvh_positions"]
    other = "replace" if current == "add" else "add"
    assert actions.reopen_bvh(state, other)
    assert state.session.document.skeleton.metadata["bvh_positions"] == other
    assert state.session.document.loaded.path == bvh


def test_recovery_prompt_restores_an_unsaved_plant(ui: HeadlessUi, tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    """A plant added (and not saved) leaves a recovery file; opening the same files again
    shows the prompt, and "Restore" brings the plant back (listed in the Plants section)."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    document = _five_frame_document(tmp_path)
    state = make_state(document)
    assert actions.add_plant_here(state, "rhand")
    assert state.session.clip_edit.recovery.path.is_file()
    again = make_state(Document.open(document.loaded.path, motion=document.loaded.motion_path))
    assert again.session.clip_edit.recovered is not None
    ui.click(again, "Restore")
    assert [p.bone for p in again.session.clip_edit.edit.plants] == ["rhand"]
    assert again.session.clip_edit.recovered is None
    ui.click(again, "Plants")
    ui.frame(again, 2)
    assert "Detect foot plants" in ui.rects


def test_rotation_gizmo_matrices_and_drawing(ui: HeadlessUi) -> None:
    """The gizmo's matrices are OpenGL column-major (translation in values 12..14) and come
    back exactly; a rotation read back is orthonormal; with an orientation goal the gizmo
    draws (headless) on that goal."""
    from ikviewer.kinematics.rotations import axis_rotation
    from ikviewer.viewer.panels import gizmo

    rotation = axis_rotation(1, 0.7) @ axis_rotation(0, -0.3)
    matrix = gizmo.goal_matrix(rotation, np.array([1.0, 2.0, 3.0]))
    values = gizmo.to_gl(matrix)
    assert values[12:15] == [1.0, 2.0, 3.0]
    np.testing.assert_array_equal(gizmo.from_gl(np.array(values)), matrix)
    noisy = matrix.copy()
    noisy[:3, :3] *= 1.001
    back = gizmo.rotation_of(noisy)
    np.testing.assert_allclose(back.T @ back, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(back, rotation, atol=1e-9)
    state = make_state()
    assert gizmo.gizmo_goal(state) is None
    assert actions.add_goal(state, "orient", "lhand")
    assert gizmo.gizmo_goal(state) == len(state.session.goals) - 1
    ui.frame(state, 3)
    assert not state.ui.requests  # drawn, not turned


def test_angles_table_marks_fixed_pinned_and_limits(ui: HeadlessUi) -> None:
    """The Angles rows are the chain's DOFs in degrees (from the pose values); a fixed bone,
    a pinned bone and a DOF at its limit are marked; a bone's stiffness reaches the posture
    term of the goals problem."""
    from ikviewer.viewer.panels.angles import angle_rows

    state = make_state()
    skeleton = state.session.document.skeleton
    rows = angle_rows(state)
    chain = [skeleton.bones[b].name for b in state.session.document.chain.bone_indices
             if skeleton.bones[b].dofs]
    assert list(dict.fromkeys(r[0] for r in rows)) == chain
    rhumerus = skeleton.index("rhumerus")
    values = state.session.document.values.copy()
    column = skeleton.dof_slice(rhumerus).start
    values[column] = skeleton.limits()[column, 1]  # at its upper limit
    actions.set_pose_values(state, values)
    row = next(r for r in angle_rows(state) if r[0] == "rhumerus")
    assert row[2] == pytest.approx(np.degrees(values[column])) and row[5] == "at limit"
    assert actions.set_fixed(state, "rradius", True)
    assert actions.add_goal(state, "pin position", "rwrist")
    marks = {r[0]: r[5] for r in angle_rows(state)}
    assert marks.get("rradius") == "fixed" and marks.get("rwrist") == "pinned"
    assert actions.set_stiffness(state, "rhumerus", 4.0)
    assert dict(state.session.stepper.problem.posture.stiffness)["rhumerus"] == 4.0
    from ikviewer.viewer.panels.angles import draw_angles_section

    imgui.new_frame()  # the section alone in a window (the column may scroll it away)
    imgui.begin("angles")
    draw_angles_section(state)
    imgui.end()
    imgui.render()
    assert "rhumerus" in ui.rects  # its stiffness slider is drawn


def test_clicking_a_key_on_the_timeline_goes_there(ui: HeadlessUi, tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    """The strip under the timeline's slider: a click at a plant's first frame (frames 1..5
    clip, plant over 2..4) shows frame 2; a click far from any mark does nothing."""
    from ikviewer.edit.commands import add_plant
    from ikviewer.edit.data import Plant

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    state = make_state(_five_frame_document(tmp_path))
    clip_edit = state.session.clip_edit
    assert _clip_do(state, add_plant(clip_edit.edit, Plant("rhand", 2, 4, 1)), "plant")
    actions.set_motion_frame(state, 5)
    ui.frame(state, 3)
    x0, _, x1, _ = ui.rects["##keys"]
    grab = imgui.get_style().grab_min_size
    fraction = (grab / 2.0 + (x1 - x0 - grab) * 1 / 4) / (x1 - x0)  # row 1 = frame 2
    ui.click(state, "##keys", fraction_x=fraction)
    assert state.session.document.frame == 2
    actions.set_motion_frame(state, 5)
    ui.click(state, "##keys", fraction_x=0.5 + 1 / 8)  # between frames 3 and 4: no mark
    assert state.session.document.frame == 5


def test_the_viewer_loop_writes_a_pending_recovery_change_when_due(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A change made less than the interval after the last recovery write waits; the
    per-frame `tick_recovery` writes it once the interval has passed (a crash then loses at
    most that interval)."""
    from ikviewer.edit.recovery import Recovery

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    state = make_state(_five_frame_document(tmp_path))
    edit = state.session.clip_edit
    now = [0.0]
    edit.recovery = Recovery(edit.recovery.inputs, tmp_path / "o.amc", interval_s=2.0,
                             now=lambda: now[0])
    assert actions.add_plant_here(state, "rhand")  # the first change is written at once
    assert actions.add_plant_here(state, "lhand")  # the second waits for the interval
    assert edit.recovery.pending
    actions.tick_recovery(state)
    assert edit.recovery.pending  # not due yet
    now[0] = 2.5
    actions.tick_recovery(state)
    assert not edit.recovery.pending
    assert [p.bone for p in edit.recovery.load().plants] == ["rhand", "lhand"]


def test_dragging_a_key_window_end_on_the_timeline_moves_it(
        ui: HeadlessUi, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A key at frame 41 of 81 (window 30/30): dragging its "after" end on the strip from
    row 70 to row 50 makes the window 30/10 in one undo step; the rows past the new window
    are the original ones again, bit for bit, the rows up to the key unchanged; undo gives
    30/30 back and the clip bit for bit."""
    from ikviewer.edit.commands import add_key
    from ikviewer.edit.data import Key, KeyGoal
    from ikviewer.formats.amc import write_amc
    from ikviewer.model import Motion

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    skeleton = Document.open().skeleton
    frames = np.zeros((81, skeleton.n_dofs))
    frames[:, skeleton.dof_slice(skeleton.index("rhumerus"))] = (
        np.sin(np.arange(81) / 9.0)[:, None] * 20.0)
    amc = tmp_path / "long.amc"
    write_amc(amc, Motion(skeleton, frames, np.arange(1, 82), 1.0 / 120.0))
    state = make_state(Document.open(default_skeleton_path(), motion=amc))
    clip_edit, clip = state.session.clip_edit, state.session.document.clip
    hand = state.session.fk.end_world[skeleton.index("rhand")]  # frame 1
    key = Key(41, 30, 30, (KeyGoal("rhand", tuple(float(v) for v in hand + [2.0, 3.0, 1.0])),))
    assert _clip_do(state, add_key(clip_edit.edit, key), "key")
    keyed = clip.values.copy()
    assert np.any(keyed[51:70] != clip.original[51:70])
    depth = actions.undo_depth(state)
    ui.frame(state, 3)
    x0, _, x1, _ = ui.rects["##keys"]
    grab = imgui.get_style().grab_min_size

    def at(row: int) -> float:
        return (grab / 2.0 + (x1 - x0 - grab) * row / 80) / (x1 - x0)

    ui.drag(state, "##keys", at(70), at(50))
    assert state.ui.key_window_drag is None
    (moved,) = clip_edit.edit.keys
    assert (moved.before, moved.after) == (30, 10), state.ui.error_message
    assert actions.undo_depth(state) == depth + 1
    np.testing.assert_array_equal(clip.values[50:], clip.original[50:])
    np.testing.assert_array_equal(clip.values[:41], keyed[:41])  # up to the key (row 40)
    assert np.any(clip.values[41:50] != keyed[41:50])  # the shorter fade-out
    assert actions.undo(state)
    assert clip_edit.edit.keys == (key,)
    np.testing.assert_array_equal(clip.values, keyed)


def test_file_section_facts_are_info_lines() -> None:
    """The File section's "What was read" shows `ikviewer info`'s lines, worked out once."""
    from ikviewer.formats.report import file_report
    from ikviewer.viewer.panels.file import file_facts

    loaded = make_state().session.document.loaded
    facts = file_facts(loaded)
    assert facts == file_report(loaded).lines()
    assert file_facts(loaded) is facts
    assert any(line.startswith("bone names: CMU ASF") for line in facts)


def test_right_click_the_background_offers_balance(ui: HeadlessUi) -> None:
    """A right-click on empty space opens the background menu; "Balance" there adds the
    centre-of-mass goal (listed as the body's balance), and again takes it away."""
    from ikviewer.viewer import input as viewer_input
    from ikviewer.viewer.picking import Hit, HitKind

    state = make_state()
    width, height = state.view.viewport_px
    for on in (True, False):
        viewer_input.on_cursor_pos(state, float(width * 0.65), float(height * 0.2))
        viewer_input.on_mouse_button(state, viewer_input.MOUSE_RIGHT, True, 0, False)
        viewer_input.on_mouse_button(state, viewer_input.MOUSE_RIGHT, False, 0, False)
        assert state.ui.context == Hit(HitKind.BACKGROUND, -1)
        ui.click(state, "Balance")
        kinds = [g.kind.value for g in state.session.goals]
        assert ("balance" in kinds) is on


def test_a_long_info_line_wraps_inside_the_panel(ui: HeadlessUi, monkeypatch) -> None:
    """The File section's info line (a key's notes run to several hundred characters) wraps
    at the panel's edge onto several lines instead of running past it (seen at 1280x720:
    "key frame 1: window 0/32 frames: rradius rx tur" cut at the edge)."""
    state = make_state()
    state.ui.info_message = "key frame 1: " + "a note on the key's window; " * 12
    seen: list[tuple[float, float, float]] = []
    real = imgui.text_colored

    def spy(colour, text, *args, **kwargs):
        real(colour, text, *args, **kwargs)
        if text == state.ui.info_message:
            low, high = imgui.get_item_rect_min(), imgui.get_item_rect_max()
            right = imgui.get_window_pos().x + imgui.get_window_size().x
            seen.append((high.x, right, high.y - low.y))

    monkeypatch.setattr(imgui, "text_colored", spy)
    ui.frame(state, 3)
    assert seen, "the info line was not drawn"
    text_right, panel_right, height = seen[-1]
    assert text_right <= panel_right
    assert height > 3 * imgui.get_text_line_height()
