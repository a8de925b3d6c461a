"""The status rows and the live distance plot."""

from __future__ import annotations

import numpy as np
from imgui_bundle import imgui, implot

from ikviewer.ik import compiled
from ikviewer.viewer.actions.solve import has_reach_goal
from ikviewer.viewer.compiled_switch import COMPILE_ESTIMATE_S
from ikviewer.viewer.panels.widgets import (
    colour,
    format_length,
    tip,
)
from ikviewer.viewer.state import HISTORY_SECONDS, AppState


def draw_status_section(state: AppState) -> None:
    """IK state, distance with units, iterations, IK time, frames per second."""
    status = state.session.status
    shown = state.session.target_state
    engine = _engine_label(state)
    imgui.text("State")
    imgui.same_line(90)
    imgui.text_colored(colour(state.view.display.target_colours[shown]), shown)
    tip("converged: within epsilon; moving: iterating; unreachable: the solver stopped "
         "making progress; paused: Space to resume.")
    rows = (
        ("Distance", distance_text(state),
         "Distance from the end effector to the target (in goals mode: the first reach "
         "goal's bone to its ball; with no reach goal, how many goals are reached)."),
        ("Iterations", f"{status.iterations_total}  ({status.frame_iterations} this frame)",
         "IK iterations since the target, chain or settings last changed."),
        ("IK time", f"{status.frame_ms:.2f} ms/frame" + ("  (settled)" if status.settled else "")
         + ("  compiled" if engine == "compiled" else ""),
         "Time spent in the IK this frame; a settled solver (converged or unreachable) "
         "rests until the target, the chain or a setting changes.\n"
         f"Engine: {engine}; {compiled.status()}.\nCompiled (numba) iterations run every "
         "problem solved with damped least squares;\nthe other methods run on numpy. They "
         "load in the background after the first frame\n(the first time after an install "
         f"they compile, in two separate processes, for about {COMPILE_ESTIMATE_S:.0f} s)."),
        ("Frame rate", f"{state.view.fps:.0f} fps",
         "Frames drawn per second over the last second."),
    )
    for label, value, row_tip in rows:
        imgui.text(label)
        imgui.same_line(90)
        imgui.text_wrapped(value)  # (a narrow column wraps "(settled)  compiled", never cuts it)
        tip(row_tip)
    if state.ui.engine_progress:  # wrapped: never clipped by the column's width
        imgui.push_text_wrap_pos(0.0)
        imgui.text_colored(colour((0.75, 0.75, 0.75)), state.ui.engine_progress)
        imgui.pop_text_wrap_pos()
        tip("The compiled (numba) IK engine is being prepared beside the viewer; the numpy "
            "engine runs until it is ready, then it takes over between two frames.")


def distance_text(state: AppState) -> str:
    """The Status distance: the chain's tip (or the first reach goal's bone) to its ball, or,
    in goals mode with no reach goal (no ball drawn), what the goals there are and how many
    are reached, e.g. "no reach goal; 2 pins, 1 aim: 3 of 3 reached"."""
    session = state.session
    if has_reach_goal(state):
        return format_length(session.status.distance, session.document.loaded.skeleton,
                             float(session.params.epsilon))
    counts: dict[str, int] = {}
    for goal in session.goals:
        kind = "pin" if goal.kind.is_pin else goal.kind.value
        counts[kind] = counts.get(kind, 0) + 1
    kinds = ", ".join(f"{n} {kind}{'s' if n > 1 else ''}" for kind, n in counts.items())
    reports = session.goal_reports
    if len(reports) != len(session.goals):  # (not solved since the goals changed)
        return f"no reach goal; {kinds}"
    reached = sum(1 for report in reports if report.reached)
    return f"no reach goal; {kinds}: {reached} of {len(reports)} reached"


def _engine_label(state: AppState) -> str:
    """Which engine runs the current problem ("compiled", or "numpy" and why)."""
    stepper = state.session.stepper
    return stepper.engine_label() if stepper is not None else "numpy"


def plot_y_limits(distances: np.ndarray, epsilon: float) -> tuple[float, float]:
    """Log-scale y range of the distance plot: the data and epsilon, with some margin."""
    finite = distances[np.isfinite(distances) & (distances > 0)]
    low = min(float(finite.min()) if finite.size else epsilon, epsilon)
    high = max(float(finite.max()) if finite.size else epsilon * 10.0, epsilon * 10.0)
    return low / 3.0, high * 3.0


def draw_plot_section(state: AppState) -> None:
    """A live plot of the distance to the target (log scale) over the last seconds, or of
    the current solve's error by iteration (steps and methods compare there)."""
    _, state.ui.plot_by_iteration = imgui.checkbox("by iteration", state.ui.plot_by_iteration)
    tip("Show the current solve's error after each iteration instead of the distance over "
        "time (a solve is a thin spike on the time axis).")
    if state.ui.plot_by_iteration:
        _draw_iteration_plot(state)
        return
    times, distances = state.session.history.recent(state.view.time_s, HISTORY_SECONDS)
    epsilon = float(state.session.params.epsilon)
    low, high = plot_y_limits(distances, epsilon)
    flags = implot.Flags_.no_inputs | implot.Flags_.no_menus | implot.Flags_.no_mouse_text
    if implot.begin_plot("##distance", imgui.ImVec2(-1, 160), flags):
        implot.setup_axes("seconds", "", implot.AxisFlags_.no_menus, implot.AxisFlags_.no_menus)
        implot.setup_axis_scale(implot.ImAxis_.y1, implot.Scale_.log10)
        implot.setup_axis_format(implot.ImAxis_.y1, "%.0e")
        implot.setup_axis_limits(implot.ImAxis_.x1, -HISTORY_SECONDS, 0.0, implot.Cond_.always)
        implot.setup_axis_limits(implot.ImAxis_.y1, low, high, implot.Cond_.always)
        implot.setup_legend(implot.Location_.north,
                            implot.LegendFlags_.horizontal | implot.LegendFlags_.outside)
        if len(times):
            implot.plot_line("distance", times, np.maximum(distances, low))
        spec = implot.Spec()
        spec.flags = implot.InfLinesFlags_.horizontal
        implot.plot_inf_lines("epsilon", np.array([epsilon]), spec)
        implot.end_plot()
    tip("Distance from the end effector to the target over the last seconds (file units, "
         "log scale); the horizontal line is epsilon.")


def _draw_iteration_plot(state: AppState) -> None:
    errors = np.asarray(state.session.convergence, dtype=float)
    epsilon = float(state.session.params.epsilon)
    low, high = plot_y_limits(errors, epsilon)
    flags = implot.Flags_.no_inputs | implot.Flags_.no_menus | implot.Flags_.no_mouse_text
    if implot.begin_plot("##convergence", imgui.ImVec2(-1, 160), flags):
        implot.setup_axes("iteration", "", implot.AxisFlags_.no_menus, implot.AxisFlags_.no_menus)
        implot.setup_axis_scale(implot.ImAxis_.y1, implot.Scale_.log10)
        implot.setup_axis_format(implot.ImAxis_.y1, "%.0e")
        implot.setup_axis_limits(implot.ImAxis_.x1, 0.0, max(float(errors.size), 5.0),
                                 implot.Cond_.always)
        implot.setup_axis_limits(implot.ImAxis_.y1, low, high, implot.Cond_.always)
        if errors.size:
            implot.plot_line("error", np.arange(1, errors.size + 1, dtype=float),
                             np.maximum(errors, low))
        spec = implot.Spec()
        spec.flags = implot.InfLinesFlags_.horizontal
        implot.plot_inf_lines("epsilon", np.array([epsilon]), spec)
        implot.end_plot()
    tip("The current solve's error after each iteration (the distance for the chain, the "
        "weighted total for goals; log scale); it restarts when a new solve starts.")
