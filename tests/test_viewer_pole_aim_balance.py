"""Tests for the viewer's pole, aim and balance goals (`ikviewer.viewer.goals`, the goals
actions and handles): added from the menus where the pose already meets them, their handles
dragged like balls, the Goals list and the trace kinds; Balance with both feet pinned keeps
the centre of mass (plain FK, length masses) over the feet while a hand reaches far forward,
the hips moving back, where without it the centre of mass follows the hand."""

from __future__ import annotations

import math

import numpy as np
from test_actions import make_state, run_frames

from ikviewer.ik.goals.com import bone_masses, centre_of_mass
from ikviewer.kinematics.fk import forward_kinematics
from ikviewer.viewer import actions
from ikviewer.viewer.actions.framing import balance_lines
from ikviewer.viewer.goals import ViewerGoalKind, support_polygon


def _fk(state):
    return forward_kinematics(state.session.document.skeleton, state.session.document.values)


def _com(state) -> np.ndarray:
    fk = _fk(state)
    return centre_of_mass(fk.start_world, fk.end_world,
                          bone_masses(state.session.document.skeleton))


def _reach_forward(balance: bool):
    """Both feet pinned, Balance on or off, solved to rest; then the right hand's ball moved
    a quarter of the body's height forward (+z, where the built-in figure faces) and solved
    again. Returns the state, the skeleton, and the FK and com before the reach."""
    state = make_state()
    skeleton = state.session.document.skeleton
    for foot in ("lfoot", "rfoot"):
        assert actions.add_goal(state, "pin pose", foot), state.ui.error_message
    if balance:
        assert actions.set_balance(state, True), state.ui.error_message
    run_frames(state, 60)
    before, com_before = _fk(state), _com(state)
    height = float(np.ptp(np.r_[before.start_world, before.end_world][:, 1]))
    hand = 0  # (the chain's ball, on rhand)
    start = state.session.goals[hand].target_world.copy()
    goal = start + np.array([0.0, 0.0, 0.25 * height])
    for step in range(1, 21):
        actions.move_handle(state, hand, start + (goal - start) * step / 20)
        run_frames(state, 3)
    run_frames(state, 120)
    return state, skeleton, before, com_before


def test_balance_keeps_the_centre_of_mass_over_the_feet_and_moves_the_hips_back():
    """Balance on: the com (FK) over the feet's centroid along x and z within 1e-3 before
    and after the reach, the feet held, the hand there, the hips (root) moved back (-z);
    Balance off: the com moves forward with the hand, as before."""
    state, skeleton, before, com_before = _reach_forward(balance=True)
    goals = state.session.goals
    tips = np.array([g.target_world for g in goals if g.kind.is_pin])
    centroid = tips.mean(axis=0)
    assert np.linalg.norm((com_before - centroid)[[0, 2]]) <= 1e-3
    assert np.linalg.norm((_com(state) - centroid)[[0, 2]]) <= 1e-3
    fk = _fk(state)
    for foot, tip in zip(("lfoot", "rfoot"), tips, strict=True):
        assert np.linalg.norm(fk.end_world[skeleton.index(foot)] - tip) <= 2e-3
    reports = actions.goal_reports(state)
    assert all(r.reached for r in reports), reports
    assert fk.start_world[0][2] - before.start_world[0][2] < -0.3
    balance = next(r for r in reports if r.kind == "com")
    assert balance.bone is None and balance.position_error <= 1e-3
    off, _, _, off_before = _reach_forward(balance=False)
    assert _com(off)[2] - off_before[2] > 0.3


def test_balance_marker_and_support_polygon_on_the_floor():
    """Balance's handle sits on the floor under the feet's centroid and is not dragged; the
    support polygon of two pinned feet is one line on the floor between their tips."""
    state = make_state()
    for foot in ("lfoot", "rfoot"):
        assert actions.add_goal(state, "pin position", foot)
    assert actions.set_balance(state, True)
    goals = state.session.goals
    tips = np.array([g.target_world for g in goals if g.kind.is_pin])
    handle = actions.handles(state)[-1]
    assert not handle.draggable
    np.testing.assert_allclose(handle.centre_world[[0, 2]], tips.mean(axis=0)[[0, 2]])
    hull = support_polygon(goals, 0.0)
    assert hull.shape == (2, 3) and np.all(hull[:, 1] == 0.0)
    lines = balance_lines(state)
    assert lines.shape == (2, 7)
    assert actions.set_balance(state, False)
    assert not any(g.kind is ViewerGoalKind.BALANCE for g in state.session.goals)
    assert balance_lines(state) is None


def test_pole_handle_starts_in_front_of_the_knee_and_turns_it():
    """Pole target on the right knee: its handle lies in the knee's bend direction (the goal
    reached as added); dragged to the other side of the leg with the foot pinned, the knee
    turns to follow within a degree (swivel by FK)."""
    from test_goals_pole_aim_com import swivel_deg

    state = make_state()
    skeleton = state.session.document.skeleton
    values = state.session.document.values.copy()
    values[skeleton.dof_start[skeleton.index("rtibia")]] = math.radians(60.0)
    actions.set_pose_values(state, values)
    assert actions.add_goal(state, "pin position", "rfoot")
    assert actions.add_goal(state, ViewerGoalKind.POLE, "rtibia"), state.ui.error_message
    index = len(state.session.goals) - 1
    pole = state.session.goals[index].target_world
    assert abs(swivel_deg(skeleton, state.session.document.values, "rtibia", pole)) < 1e-6
    run_frames(state, 2)
    assert actions.goal_reports(state)[index].kind == "pole"
    fk = _fk(state)
    b = skeleton.index("rtibia")
    knee = fk.start_world[b]
    side = np.cross(fk.end_world[b] - fk.start_world[skeleton.bones[b].parent], pole - knee)
    target = knee + 5.0 * side / np.linalg.norm(side)
    actions.move_handle(state, index, target)
    run_frames(state, 150)
    assert abs(swivel_deg(skeleton, state.session.document.values, "rtibia", target)) <= 1.0
    report = actions.goal_reports(state)[index]
    assert report.reached and report.orientation_error_deg <= 0.1


def test_aim_handle_along_the_bone_turns_it_to_look():
    """Aim at on the head: the handle lies along the bone (reached as added); dragged
    sideways, the head turns to it (angle by FK within the angle epsilon)."""
    state = make_state()
    skeleton = state.session.document.skeleton
    assert actions.add_goal(state, ViewerGoalKind.AIM, "head"), state.ui.error_message
    index = len(state.session.goals) - 1
    run_frames(state, 1)
    assert actions.goal_reports(state)[index].reached
    point = state.session.goals[index].target_world + np.array([4.0, -1.0, 3.0])
    actions.move_handle(state, index, point)
    run_frames(state, 100)
    fk = _fk(state)
    b = skeleton.index("head")
    aim = fk.rotation_bone_to_world[b] @ skeleton.bones[b].direction
    to = point - fk.start_world[b]
    angle = math.degrees(math.acos(np.clip(np.dot(aim, to) / np.linalg.norm(to)
                                           / np.linalg.norm(aim), -1.0, 1.0)))
    assert angle <= 0.1
    assert [r.kind for r in actions.goal_reports(state)][-1] == "aim"



HAND_MASS = 20.0  # the right hand twice as heavy as the length rule makes it, the left
# a tenth as heavy: the centre of mass moves towards the right hand
MASSES = {"rhand": HAND_MASS, "lhand": 1.0}


def _masses_by_hand(skeleton) -> np.ndarray:
    """README's mass model for MASSES, written out: the listed bones' masses; every other
    bone its length times (the listed masses' sum / the listed bones' lengths' sum)."""
    lengths = np.array([b.length for b in skeleton.bones])
    listed = [skeleton.index(name) for name in MASSES]
    out = lengths * (sum(MASSES.values()) / lengths[listed].sum())
    for name, mass in MASSES.items():
        out[skeleton.index(name)] = mass
    return out


def _heavy_com(state) -> np.ndarray:
    """The pose's centre of mass by `_masses_by_hand` (world, file units)."""
    fk, masses = _fk(state), _masses_by_hand(state.session.document.skeleton)
    middle = (fk.start_world + fk.end_world) / 2.0
    return (masses[:, None] * middle).sum(axis=0) / masses.sum()


def _spec_with_masses(tmp_path, goals: list[dict]):
    """The first problem of a GOALS.json with `goals`, MASSES and a 0.1 posture."""
    import json

    from ikviewer.formats.goals_json import read_goals_file

    path = tmp_path / "goals.json"
    path.write_text(json.dumps({"goals": goals, "masses": MASSES, "posture": {"weight": 0.1}}))
    return read_goals_file(path)[0][0]


def test_view_goals_balance_uses_the_files_masses(tmp_path):
    """`view --goals` with "masses" (a heavy right hand, a light left one), both feet
    pinned and Balance: the solve's problem carries the masses, and the centre of mass held
    over the feet is the one of that mass model (worked out by hand), not the length rule's
    (more than 0.1 units off; it was the one held)."""
    state = make_state()
    spec = _spec_with_masses(tmp_path, [
        {"bone": "lfoot", "pin": "pose"}, {"bone": "rfoot", "pin": "pose"},
        {"com": _com(state).tolist()}])
    assert np.linalg.norm((_heavy_com(state) - _com(state))[[0, 2]]) > 0.3  # (they differ)
    assert actions.apply_goal_spec(state, spec), state.ui.error_message
    assert state.session.masses == MASSES
    assert state.session.stepper.problem.masses == MASSES
    run_frames(state, 300)
    centroid = np.array([g.target_world for g in state.session.goals if g.kind.is_pin]
                        ).mean(axis=0)
    assert all(r.reached for r in actions.goal_reports(state)), actions.goal_reports(state)
    assert np.linalg.norm((_heavy_com(state) - centroid)[[0, 2]]) <= 2e-3
    assert np.linalg.norm((_com(state) - centroid)[[0, 2]]) > 0.1


def test_balance_added_under_the_files_masses_starts_where_the_pose_is(tmp_path):
    """Balance switched on after a --goals file with masses (the hand held, no pins): its
    target is the pose's centre of mass by those masses, so nothing moves (at the length
    rule's the body leaned)."""
    state = make_state()
    hand = _fk(state).end_world[state.session.document.skeleton.index("rhand")]
    spec = _spec_with_masses(tmp_path, [{"bone": "rhand", "position": hand.tolist()}])
    assert actions.apply_goal_spec(state, spec), state.ui.error_message
    run_frames(state, 10)
    values = state.session.document.values.copy()
    assert actions.set_balance(state, True), state.ui.error_message
    balance = next(g for g in state.session.goals if g.kind is ViewerGoalKind.BALANCE)
    np.testing.assert_allclose(balance.target_world, _heavy_com(state), atol=1e-9)
    run_frames(state, 30)
    assert np.abs(state.session.document.values - values).max() < 1e-6


def test_a_key_made_under_the_files_masses_says_its_balance_uses_the_length_rule(
        tmp_path, monkeypatch):
    """On a clip, --goals with masses and Balance, the hand's ball moved and let go: the key
    is made, and its note says the key's Balance is solved with the length mass model (keys
    take no masses)."""
    from test_actions_clip import clip_state

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    state = clip_state(tmp_path)
    hand = _fk(state).end_world[state.session.document.skeleton.index("rhand")]
    spec = _spec_with_masses(tmp_path, [
        {"bone": "lfoot", "pin": "pose"}, {"bone": "rfoot", "pin": "pose"},
        {"com": _com(state).tolist()}, {"bone": "rhand", "position": hand.tolist()}])
    assert actions.apply_goal_spec(state, spec), state.ui.error_message
    run_frames(state, 100)
    reach = next(i for i, g in enumerate(state.session.goals) if g.bone == "rhand")
    actions.begin_edit(state, "drag")
    actions.move_handle(state, reach, hand + [0.0, 1.0, 0.0])
    run_frames(state, 20)
    assert actions.key_this_frame(state), state.ui.error_message
    assert "length mass model" in state.ui.info_message, state.ui.info_message
