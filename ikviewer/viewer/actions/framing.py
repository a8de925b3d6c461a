"""Framing and the scene: the camera on the free part of the window, handles, scene."""

from __future__ import annotations

import numpy as np

from ikviewer.kinematics.figure import UpAxis, body_points
from ikviewer.viewer.actions.goals import _goal_mode_reports
from ikviewer.viewer.goals import ViewerGoalKind, support_polygon
from ikviewer.viewer.handles import Handle, HandleKind
from ikviewer.viewer.layout import panel_layout, timeline_height_px
from ikviewer.viewer.state import AppState


def frame_scene(state: AppState) -> None:
    """F: frame the body of the frame shown (`body_points`: not a root left at the origin
    while the hips walk away) and the handles in the part of the window the panels leave
    free, orbiting about the document's up axis (``--up``, else measured from the motion)."""
    state.view.camera.set_up_axis(state.session.document.up_axis)
    points = np.vstack([body_points(state.session.fk),
                        *(h.centre_world[None, :] for h in handles(state))])
    # Fit and centre in the part the side panels and the timeline leave visible.
    rect = free_rect_px(state)
    state.view.camera.frame_points_in_rect(points, state.view.viewport_px, rect)
    state.view.framed_rect_px = rect
    state.view.camera_moved_by_user = False


def framing_is_stale(state: AppState, tolerance_px: float = 2.0) -> bool:
    """True when the visible rectangle differs from the one last framed (e.g. the timeline
    drawn taller than its estimate on the first frame) and the user has not moved the
    camera since: the loop then frames again."""
    framed = state.view.framed_rect_px
    if framed is None or state.view.camera_moved_by_user:
        return False
    return bool(np.max(np.abs(np.subtract(free_rect_px(state), framed))) > tolerance_px)


def free_rect_px(state: AppState) -> tuple[float, float, float, float]:
    """(left, top, right, bottom) window rectangle left visible by the side panels and the
    timeline strip (its drawn height, else `layout.timeline_height_px` before the first
    draw)."""
    from ikviewer.viewer.actions.playback import has_timeline

    left, right = free_region_px(state)
    height = float(state.view.viewport_px[1])
    timeline = 0.0
    if has_timeline(state):
        timeline = max(state.ui.timeline_height_px, timeline_height_px(state.view.ui_scale))
    bottom = height - timeline
    if bottom < height * 0.5:  # a tiny window: use it all
        bottom = height
    return left, 0.0, right, bottom


def free_region_px(state: AppState) -> tuple[float, float]:
    """(left, right) window x range not covered by the side panels."""
    width = float(state.view.viewport_px[0])
    layout = panel_layout(state.view.viewport_px, state.view.ui_scale)
    left = 0.0 if state.ui.left_panel_collapsed else layout.left_px
    right = width - (0.0 if state.ui.right_panel_collapsed else layout.right_px)
    if right - left < width * 0.3:  # a tiny window: use it all
        return 0.0, width
    return left, right


def panel_width_px(state: AppState, left: bool) -> float:
    """Width of the left or right panel column in window pixels (`layout.panel_layout`)."""
    layout = panel_layout(state.view.viewport_px, state.view.ui_scale)
    return layout.left_px if left else layout.right_px


def reset_camera(state: AppState) -> None:
    """The camera's default orientation, framing the skeleton."""
    state.view.camera.reset()
    frame_scene(state)


def handles(state: AppState) -> list[Handle]:
    """The session's handles, in goal order: today the target ball of the chain."""
    from ikviewer.viewer.scene import target_handle

    session = state.session
    skeleton = session.document.loaded.skeleton
    if not session.goals_mode:
        return [target_handle(skeleton, session.document.target_world, session.target_state,
                              state.view.display, goal=0)]
    radius = target_handle(skeleton, np.zeros(3), "moving", state.view.display).radius
    reports = _goal_mode_reports(state)
    out = []
    for i, goal in enumerate(session.goals):
        reached = reports[i].reached
        colour = "paused" if session.paused else ("converged" if reached else (
            "unreachable" if session.status.state == "unreachable" else "moving"))
        if goal.kind is ViewerGoalKind.ORIENT:
            tip = session.fk.end_world[skeleton.index(goal.bone)]
            out.append(Handle(HandleKind.GIZMO, np.array(tip, dtype=float), radius * 0.8, colour,
                              i, draggable=False))
        elif goal.kind.is_pin:
            out.append(Handle(HandleKind.PIN, goal.target_world, radius * 0.7, colour, i,
                              draggable=False))
        elif goal.kind is ViewerGoalKind.BALANCE:  # (a marker on the floor; it follows)
            marker = np.array(goal.target_world, dtype=float)
            marker[UpAxis.parse(state.session.document.up_axis).index] = _floor(state)
            out.append(Handle(HandleKind.PIN, marker, radius * 0.9, colour, i,
                              draggable=False))
        elif goal.kind in (ViewerGoalKind.POLE, ViewerGoalKind.AIM):
            out.append(Handle(HandleKind.BALL, goal.target_world, radius * 0.7, colour, i))
        else:
            out.append(Handle(HandleKind.BALL, goal.target_world, radius, colour, i))
    return out


def _floor(state: AppState) -> float:
    """The floor's height along the up axis (the document's, else the pose's lowest point)."""
    document = state.session.document
    if document.floor_y is not None:
        return float(document.floor_y)
    k = UpAxis.parse(document.up_axis).index
    fk = state.session.fk
    return float(min(np.min(fk.start_world[:, k]), np.min(fk.end_world[:, k])))


def balance_lines(state: AppState) -> np.ndarray | None:
    """(2k, 7) the support polygon's edges on the floor (Balance on, some pins), or None."""
    goals = state.session.goals
    if not any(g.kind is ViewerGoalKind.BALANCE for g in goals):
        return None
    hull = support_polygon(goals, _floor(state), state.session.document.up_axis)
    if len(hull) < 2:
        return None
    colour = np.array([0.95, 0.75, 0.25, 0.9])
    ends = np.stack([hull, np.roll(hull, -1, axis=0)], axis=1)  # (k, 2, 3)
    if len(hull) == 2:
        ends = ends[:1]
    return np.concatenate([ends, np.broadcast_to(colour, (*ends.shape[:2], 4))],
                          axis=2).reshape(-1, 7)


def update_scene(state: AppState) -> None:
    """Build this frame's scene arrays from the pose, chain, handles and hover state."""
    from ikviewer.viewer.scene import build_scene

    document = state.session.document
    state.view.scene = build_scene(
        document.loaded.skeleton,
        state.session.fk,
        None if state.session.goals_mode else document.chain,  # goals: no chain to show
        handles(state),
        hovered=state.ui.hover,
        options=state.view.display,
        floor_y=document.floor_y,
        ghosts=_ghosts(state),
        extra_lines=balance_lines(state),
        up_axis=document.up_axis,
        previous=state.view.scene,
    )


def _ghosts(state: AppState) -> object | None:
    """The onion skin's ghosts around the current row (the edited clip's poses), or None."""
    from ikviewer.viewer.onion import ghost_bones, onion_rows
    from ikviewer.viewer.scene import ghost_segments

    clip_edit = state.session.clip_edit
    settings = state.view.onion
    if clip_edit is None or not settings.enabled:
        return None
    document = state.session.document
    rows, offsets = onion_rows(document.row, document.clip.n_frames, settings)
    return ghost_bones(document.skeleton, clip_edit.values_fk, rows, offsets, settings.count,
                       lambda skeleton, fk: ghost_segments(skeleton, fk, state.view.display))
