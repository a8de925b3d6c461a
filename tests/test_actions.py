"""Tests of the viewer's actions (what panels, keys and mouse do to the state), no window."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from conftest import mocap_file

from ikviewer.edit.fade import fade_frames
from ikviewer.formats.amc import read_amc
from ikviewer.formats.asf import read_asf
from ikviewer.formats.bvh import read_bvh
from ikviewer.ik import GoalParams, IKSolver, MethodName
from ikviewer.kinematics.fk import forward_kinematics
from ikviewer.resources import default_motion_path, default_skeleton_path
from ikviewer.viewer import actions
from ikviewer.viewer.camera import OrbitCamera
from ikviewer.viewer.document import Document
from ikviewer.viewer.scene import DisplayOptions
from ikviewer.viewer.session import VIEWER_PARAMS
from ikviewer.viewer.state import AppState


def make_state(document: Document | None = None, **params: object) -> AppState:
    """A viewer state on the built-in skeleton (or `document`), 1280x720, the viewer's IK
    settings (`VIEWER_PARAMS`) with `params` changed."""
    state = actions.create_state(
        document or Document.open(), dataclasses.replace(VIEWER_PARAMS, **params), OrbitCamera(),
        DisplayOptions()
    )
    actions.update_scene(state)
    return state


def run_frames(state: AppState, count: int) -> None:
    for _ in range(count):
        actions.run_ik_frame(state)


def effector(state: AppState) -> np.ndarray:
    document = state.session.document
    return forward_kinematics(document.skeleton, document.values).end_world[document.chain.end]


# ---- IK settings ---------------------------------------------------------------------------
def test_set_end_bone_changes_the_chain_the_solver_uses() -> None:
    """A new end bone gives a new chain to the solver; the IK then moves that bone's tip."""
    state = make_state()
    assert state.session.document.chain.names[-1] == "rhand"
    assert actions.set_end_bone(state, "rradius")
    assert state.session.document.chain.names == ("rclavicle", "rhumerus", "rradius")
    chain = state.session.document.chain
    problem = state.session.stepper.problem  # (the one Stepper: the chain's reach goal)
    assert problem.goals[0].bone == "rradius"
    assert sorted(problem.moving_dofs.tolist()) == sorted(chain.dof_indices.tolist())
    skeleton = state.session.document.loaded.skeleton
    radius_tip = forward_kinematics(skeleton, state.session.document.values).end_world[
        skeleton.index("rradius")]
    actions.set_target(state, radius_tip + np.array([2.0, -1.0, 1.0]))
    run_frames(state, 30)
    assert state.session.status.state == "converged"
    tip = forward_kinematics(skeleton, state.session.document.values).end_world[
        skeleton.index("rradius")]
    assert np.linalg.norm(tip - state.session.document.target_world) <= state.session.params.epsilon


def test_an_impossible_chain_keeps_the_old_one_and_shows_the_error() -> None:
    """An unknown bone name is refused with a message; the chain does not change."""
    state = make_state()
    before = state.session.document.chain
    assert not actions.set_end_bone(state, "no-such-bone")
    assert state.session.document.chain is before
    assert "no-such-bone" in state.ui.error_message


def test_set_solver_changes_what_an_iteration_does() -> None:
    """Choosing CCD instead of DLS gives a different first step from the same pose."""
    state = make_state()
    target = effector(state) + np.array([3.0, -3.0, 2.0])
    actions.set_target(state, target)
    start = state.session.document.values.copy()
    dls_step = state.session.stepper.iterate(start, 1).values
    assert actions.set_solver(state, "ccd")
    assert state.session.params.method is MethodName.CCD
    ccd_step = state.session.stepper.iterate(start, 1).values
    expected = IKSolver(state.session.document.chain, dataclasses.replace(
        GoalParams(), method=MethodName.CCD)).iterate(start, target, 1).values
    assert ccd_step == pytest.approx(expected)
    assert np.max(np.abs(ccd_step - dls_step)) > 1e-3
    assert not actions.set_solver(state, "nonsense")
    assert state.session.params.method is MethodName.CCD


def test_every_setting_reaches_the_one_stepper_in_both_modes() -> None:
    """Each Solver setting changed through `set_params` is the running Stepper's, in the
    chain mode and in goals mode, and switching modes keeps them (one rebuild, no copy)."""
    state = make_state()
    changes = {"method": MethodName.SDLS, "step": 0.3, "epsilon": 0.02,
               "max_angle_step_deg": 12.0, "damping": 0.2, "pinv_tolerance": 1e-5,
               "use_limits": False}
    for field, value in changes.items():
        assert actions.set_params(state, **{field: value})
        assert getattr(state.session.stepper.params, field) == value, field
    assert state.session.stepper.params == state.session.params
    assert not state.session.goals_mode
    assert actions.add_goal(state, "reach", "lhand")
    assert state.session.goals_mode and state.session.stepper.params == state.session.params
    assert actions.set_params(state, epsilon=0.004)
    assert state.session.stepper.params.epsilon == 0.004
    assert actions.clear_goals(state)
    assert not state.session.goals_mode
    assert state.session.stepper.params == state.session.params
    assert state.session.stepper.params.method is MethodName.SDLS
    assert state.session.stepper.params.epsilon == 0.004


def test_a_smaller_step_takes_more_iterations() -> None:
    """Step 0.2 needs more iterations than step 1 to reach the same target."""
    counts = {}
    for step in (1.0, 0.2):
        state = make_state()
        assert actions.set_params(state, step=step)
        actions.set_target(state, effector(state) + np.array([3.0, -3.0, 2.0]))
        counts[step] = state.session.stepper.iterate(state.session.document.values,
                                                     1000).iterations
    assert counts[0.2] > counts[1.0] * 2


def test_invalid_settings_are_refused_with_a_message() -> None:
    """A step of zero is refused; the parameters stay as they were."""
    state = make_state()
    before = state.session.params
    assert not actions.set_params(state, step=0.0)
    assert state.session.params is before
    assert "step" in state.ui.error_message


def test_iterations_per_frame_bounds_each_frame() -> None:
    """The IK never runs more than the iterations-per-frame setting in one frame."""
    state = make_state(step=0.05)
    actions.set_iterations_per_frame(state, 3)
    actions.set_target(state, effector(state) + np.array([3.0, -3.0, 2.0]))
    actions.run_ik_frame(state)
    assert state.session.status.frame_iterations == 3
    assert state.session.status.state == "moving"


# ---- the per-frame IK ---------------------------------------------------------------------
def test_a_reachable_target_converges_then_costs_nothing() -> None:
    """The arm converges within epsilon; once settled a frame runs no iterations."""
    state = make_state()
    actions.set_target(state, effector(state) + np.array([2.0, -2.0, 1.5]))
    run_frames(state, 20)
    assert state.session.status.state == "converged"
    distance = np.linalg.norm(effector(state) - state.session.document.target_world)
    assert distance <= state.session.params.epsilon
    before = state.session.document.values.copy()
    actions.run_ik_frame(state)
    assert state.session.status.frame_iterations == 0
    assert np.array_equal(state.session.document.values, before)


def test_an_unreachable_target_settles_without_jitter() -> None:
    """Far beyond the arm's reach the state becomes unreachable and the pose stops changing."""
    state = make_state()
    actions.set_target(state, effector(state) + np.array([-60.0, -20.0, 0.0]))
    run_frames(state, 60)
    assert state.session.status.state == "unreachable"
    distance = state.session.status.distance
    values = state.session.document.values.copy()
    run_frames(state, 10)
    assert state.session.status.distance == distance
    assert np.array_equal(state.session.document.values, values)
    assert distance > 30.0


def test_pause_stops_the_iterations() -> None:
    """Paused, the IK does nothing and reports "paused"; resumed, it moves again."""
    state = make_state()
    actions.set_target(state, effector(state) + np.array([2.0, -2.0, 1.5]))
    actions.toggle_pause(state)
    before = state.session.document.values.copy()
    run_frames(state, 5)
    assert state.session.status.state == "paused" and state.session.target_state == "paused"
    assert np.array_equal(state.session.document.values, before)
    actions.toggle_pause(state)
    actions.run_ik_frame(state)
    assert state.session.status.frame_iterations > 0


def test_reset_pose_and_ball_to_effector() -> None:
    """Reset returns the loaded pose and it stays (the ball goes onto the hand, so the
    running IK has nothing to pull back); the ball button makes the distance zero."""
    state = make_state()
    loaded = state.session.document.values.copy()
    actions.set_target(state, effector(state) + np.array([2.0, -2.0, 1.5]))
    run_frames(state, 10)
    assert not np.array_equal(state.session.document.values, loaded)
    actions.reset_pose(state)
    run_frames(state, 10)
    assert np.array_equal(state.session.document.values, loaded)
    assert state.session.document.target_world == pytest.approx(effector(state))
    assert state.session.status.state == "converged"
    actions.set_target(state, effector(state) + np.array([1.0, 0.0, 0.0]))
    actions.ball_to_effector(state)
    assert state.session.document.target_world == pytest.approx(effector(state))
    actions.run_ik_frame(state)
    status = state.session.status
    assert status.state == "converged" and status.distance == pytest.approx(0.0)


def test_a_new_end_bone_gets_the_ball_and_keeps_the_pose() -> None:
    """Picking another end bone puts the ball on its tip: the new chain does not lunge at the
    old target (which, for the other arm, would bend the whole body)."""
    state = make_state()
    before = state.session.document.values.copy()
    assert actions.set_end_bone(state, "lradius")
    skeleton = state.session.document.loaded.skeleton
    tip = forward_kinematics(skeleton, before).end_world[skeleton.index("lradius")]
    assert state.session.document.target_world == pytest.approx(tip)
    run_frames(state, 10)
    assert np.array_equal(state.session.document.values, before)
    # A new start bone keeps the target: a longer chain may reach what a shorter could not.
    target = effector(state) + np.array([1.0, 1.0, 0.0])
    actions.set_target(state, target)
    assert actions.set_start_bone(state, "thorax")
    assert np.array_equal(state.session.document.target_world, target)


def test_the_floor_stays_when_a_through_chain_reaches_below_it() -> None:
    """A chain from the planted toes to the hand reaching below the feet leaves the grid at
    the loaded pose's feet (it used to follow the lowest bone, here the hand)."""
    state = make_state(Document.open(start="ltoes", end="rfingers"))
    floor = state.view.scene.floor_y
    actions.set_target(state, effector(state) + np.array([0.0, -30.0, 8.0]))
    run_frames(state, 40)
    actions.update_scene(state)
    assert state.session.fk.end_world[:, 1].min() < floor - 1.0
    assert state.view.scene.floor_y == floor


def test_set_target_ignores_non_finite_values() -> None:
    """A NaN coordinate typed in the target fields leaves the target unchanged."""
    state = make_state()
    before = state.session.document.target_world.copy()
    actions.set_target(state, np.array([np.nan, 0.0, 0.0]))
    assert np.array_equal(state.session.document.target_world, before)


def test_frame_scene_puts_the_skeleton_between_the_panels() -> None:
    """After framing, every joint projects inside the part of the window the panels leave."""
    state = make_state()
    left, right = actions.free_region_px(state)
    fk = state.session.fk
    points = np.vstack([fk.start_world, fk.end_world, state.session.document.target_world])
    screen = state.view.camera.project(points, state.view.viewport_px).screen_px
    assert screen[:, 0].min() > left and screen[:, 0].max() < right
    assert screen[:, 1].min() > 0 and screen[:, 1].max() < state.view.viewport_px[1]


@pytest.mark.parametrize("viewport", [(800, 600), (1280, 720)])
@pytest.mark.parametrize("which", ["cmu", "bvh"])
def test_frame_scene_keeps_the_feet_above_the_timeline(which: str, viewport, wild) -> None:  # noqa: ANN001
    """Issue 22 defect 10: on a clip, framing fits every joint into the rectangle the panels
    and the timeline strip leave visible (the feet used to sit under the timeline)."""
    if which == "cmu":
        document = Document.open(mocap_file("07-walk.asf"), motion=mocap_file("07_05-walk.amc"),
                                 frame=80)
    else:
        document = Document.open(wild.file("video2bvh/cxk.bvh"))
    state = make_state(document)
    state.view.viewport_px = viewport
    assert actions.has_timeline(state)
    actions.frame_scene(state)
    left, top, right, bottom = actions.free_rect_px(state)
    assert bottom < viewport[1]  # the timeline's strip is left out
    fk = state.session.fk
    points = np.vstack([fk.start_world, fk.end_world])
    screen = state.view.camera.project(points, viewport).screen_px
    assert screen[:, 0].min() > left and screen[:, 0].max() < right
    assert screen[:, 1].min() > top and screen[:, 1].max() < bottom
    # The timeline drawn taller than estimated (it wraps at 800 wide): framed again.
    assert not actions.framing_is_stale(state)
    state.ui.timeline_height_px = 110.0
    assert actions.framing_is_stale(state)
    actions.frame_scene(state)
    assert not actions.framing_is_stale(state)
    screen = state.view.camera.project(points, viewport).screen_px
    assert screen[:, 1].max() < viewport[1] - 110.0
    state.ui.timeline_height_px = 130.0
    state.view.camera_moved_by_user = True  # a view the user chose is kept
    assert not actions.framing_is_stale(state)


# ---- files ---------------------------------------------------------------------------------
def test_a_broken_file_shows_its_error_and_keeps_the_skeleton(tmp_path) -> None:
    """Opening a bad ASF reports "path:line: message" and changes nothing."""
    state = make_state()
    document = state.session.document
    bad = tmp_path / "bad.asf"
    bad.write_text(":version 1.10\n:name x\n:units\n  length oops\n")
    assert not actions.open_file(state, bad)
    assert state.ui.error_message.startswith(f"{bad}:4:")
    assert state.session.document is document
    assert not actions.open_file(state, tmp_path / "missing.bvh")
    assert "missing.bvh" in state.ui.error_message


def test_dropping_asf_and_amc_opens_both(tmp_path) -> None:
    """An .asf dropped with an .amc opens the skeleton with that motion."""
    state = make_state()
    actions.open_dropped(state, [str(default_motion_path()), str(default_skeleton_path())])
    assert state.ui.error_message == ""
    assert state.session.document.loaded.motion_path == default_motion_path()
    actions.open_dropped(state, [str(tmp_path / "notes.txt")])
    assert "notes.txt" in state.ui.error_message


def test_an_amc_dropped_after_an_asf_applies_as_motion_keeping_the_chain() -> None:
    """A real CMU AMC dropped on its open ASF becomes the motion; the chain stays."""
    asf, amc = mocap_file("02.asf"), mocap_file("02_01.amc")
    state = make_state()
    assert actions.open_file(state, asf)
    assert state.session.document.loaded.motion is None
    actions.set_end_bone(state, "lhand")
    start, end = actions.chain_names(state)
    actions.open_dropped(state, [str(amc)])
    assert state.ui.error_message == ""
    assert state.session.document.loaded.motion_path == amc
    assert actions.chain_names(state) == (start, end)
    numbers = actions.motion_frame_numbers(state)
    assert numbers[0] == 1 and numbers.size == state.session.document.loaded.motion.n_frames
    # The ball starts on the hand of the motion's first frame (not where it was on the
    # rest pose, metres away).
    np.testing.assert_array_equal(state.session.document.target_world, effector(state))
    # Pick frame 100: the pose is that frame's and stays so (the ball is on its hand, the
    # camera moved with the root), and "reset pose" returns to it.
    motion = read_amc(amc, read_asf(asf))
    expected = motion.pose(100).values
    camera_before = state.view.camera.target.copy()
    assert actions.set_motion_frame(state, 100)
    assert state.session.document.values == pytest.approx(expected)
    run_frames(state, 5)
    assert state.session.document.values == pytest.approx(expected)
    assert state.session.document.target_world == pytest.approx(effector(state))
    roots = forward_kinematics(read_asf(asf), motion.pose(100).values).start_world[0] - (
        forward_kinematics(read_asf(asf), motion.pose(1).values).start_world[0])
    assert state.view.camera.target - camera_before == pytest.approx(roots)
    actions.set_target(state, effector(state) + np.array([1.0, 1.0, 0.0]))
    run_frames(state, 5)
    actions.reset_pose(state)
    assert state.session.document.values == pytest.approx(expected)
    assert not actions.set_motion_frame(state, 10**6)


def test_save_pose_writes_an_amc_that_reads_back(tmp_path) -> None:
    """The edited pose saved as AMC reads back (with the ASF) to the same values."""
    state = make_state()
    actions.set_target(state, effector(state) + np.array([2.0, -2.0, 1.5]))
    run_frames(state, 20)
    out = tmp_path / "edited.amc"
    assert actions.save_pose(state, out)
    motion = read_amc(out, read_asf(default_skeleton_path()))
    assert motion.n_frames == 1
    assert motion.frames[0] == pytest.approx(state.session.document.values, abs=1e-9)
    assert actions.default_save_path(state.session.document).endswith("default_edited.amc")


def test_built_in_skeleton_edits_are_proposed_in_the_current_folder(tmp_path, monkeypatch) -> None:
    """Save never proposes the package's own assets folder for the built-in skeleton."""
    monkeypatch.chdir(tmp_path)
    state = make_state()
    proposed = Path(actions.default_save_path(state.session.document))
    assert proposed == tmp_path / "default_edited.amc"
    assert proposed.parent != default_skeleton_path().parent


def test_save_pose_asks_before_replacing_and_never_overwrites_the_input(tmp_path) -> None:
    """An existing file needs confirmation; the opened files are refused outright."""
    state = make_state()
    out = tmp_path / "edited.amc"
    out.write_text("keep me")
    assert not actions.save_pose(state, out)
    assert state.ui.file_ui.confirm_overwrite
    assert out.read_text() == "keep me"
    assert actions.save_pose(state, out, overwrite=True)
    assert out.read_text() != "keep me" and not state.ui.file_ui.confirm_overwrite
    opened = state.session.document.loaded.motion_path
    original = opened.read_bytes()
    assert not actions.save_pose(state, opened, overwrite=True)
    assert "refusing" in state.ui.error_message
    assert opened.read_bytes() == original


def test_save_pose_writes_bvh_for_a_bvh_skeleton(tmp_path) -> None:
    """A BVH skeleton's pose is saved as a one-frame BVH that reads back to the same values."""
    bvh = mocap_file("131_01.bvh")
    state = make_state()
    assert actions.open_file(state, bvh), state.ui.error_message
    assert actions.default_save_path(state.session.document).endswith("_edited.bvh")
    actions.set_target(state, effector(state) + np.array([1.0, 1.0, 1.0]))
    run_frames(state, 10)
    out = tmp_path / "edited.bvh"
    assert actions.save_pose(state, out), state.ui.error_message
    back = read_bvh(out)
    assert back.motion.n_frames == 1
    assert back.motion.frames[0] == pytest.approx(state.session.document.values, abs=1e-9)


# ---- defect 1: a file opens showing exactly its own pose -----------------------------------
def _fk_cli(*args: str) -> dict:
    """`ikviewer fk --json` in a subprocess: an independent computation of the file's pose."""
    import json
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "ikviewer", "fk", "--json", *args],
                         capture_output=True, text=True, check=True, timeout=60).stdout
    return json.loads(out)


@pytest.mark.parametrize(("files", "motion"), [
    (("02.asf",), "02_01.amc"), (("02_lowerbody_trimmed.asf",), None), (("131_01.bvh",), None),
])
def test_a_file_opens_showing_its_own_pose(files: tuple[str, ...], motion: str | None,
                                           tmp_path: Path) -> None:
    """Opened (first frame), 30 IK frames later the pose is the file's bit for bit, every bone
    where `ikviewer fk --frame 1` puts it; the ball sits on the effector; saving untouched
    writes the same numbers back (to the file format's precision)."""
    path = mocap_file(files[0])
    motion_path = mocap_file(motion) if motion else None
    document = Document.open(path, motion=motion_path)
    state = make_state(document)
    loaded_values = document.values.copy()
    run_frames(state, 30)
    assert state.session.status.state == "converged"
    np.testing.assert_array_equal(state.session.document.values, loaded_values)
    cli = _fk_cli(str(path), *(["--motion", str(motion_path), "--frame", "1"] if motion else []))
    fk = state.session.fk
    skeleton = document.skeleton
    if "bones" in cli:
        for name, ends in cli["bones"].items():
            np.testing.assert_allclose(fk.end_world[skeleton.index(name)], ends["end"],
                                       atol=1e-6)
    else:
        for name, position in cli["joints"].items():
            if not name.endswith("_end"):
                np.testing.assert_allclose(fk.start_world[skeleton.index(name)], position,
                                           atol=1e-6)
    np.testing.assert_array_equal(state.session.document.target_world,
                                  fk.end_world[document.chain.end])
    suffix = ".bvh" if skeleton.source_format == "bvh" else ".amc"
    out = tmp_path / f"untouched{suffix}"
    assert actions.save_pose(state, out), state.ui.error_message
    if suffix == ".bvh":
        saved = read_bvh(out).motion.frames[0]
    else:
        saved = read_amc(out, skeleton).frames[0]
    np.testing.assert_allclose(saved, loaded_values, atol=1e-5)


# ---- goals (the context menu) --------------------------------------------------------------
def test_goals_pins_hold_while_a_second_handle_moves() -> None:
    """Pin both feet (pose), reach with the left hand and move its ball: the hand gets there
    and, in every frame, both feet stay within epsilon of where they were pinned (checked
    with a fresh FK); the first goal is still the chain's ball."""
    state = make_state()
    skeleton = state.session.document.skeleton
    assert actions.add_goal(state, "pin pose", "lfoot")
    assert actions.add_goal(state, "pin pose", "rfoot")
    assert actions.add_goal(state, "reach", "lhand")
    goals = state.session.goals
    assert [g.kind.value for g in goals] == ["reach", "pin pose", "pin pose", "reach"]
    assert goals[0].bone == "rhand"
    pins = {g.bone: g.target_world.copy() for g in goals if g.kind.is_pin}
    hand = len(goals) - 1
    target = goals[hand].target_world + np.array([-3.0, 2.0, 4.0])  # in reach
    handles = actions.handles(state)
    assert [h.kind.value for h in handles] == ["ball", "pin", "pin", "ball"]
    assert not handles[1].draggable and handles[3].draggable
    for step in range(1, 11):
        actions.move_handle(state, hand, goals[hand].target_world + (target - goals[
            hand].target_world) * step / 10)
        actions.run_ik_frame(state)
        fk = forward_kinematics(skeleton, state.session.document.values)
        for bone, point in pins.items():
            assert np.linalg.norm(fk.end_world[skeleton.index(bone)] - point) <= 1e-3 * 1.01
    run_frames(state, 60)
    fk = forward_kinematics(skeleton, state.session.document.values)
    assert np.linalg.norm(fk.end_world[skeleton.index("lhand")] - target) <= 1e-3
    for bone, point in pins.items():
        assert np.linalg.norm(fk.end_world[skeleton.index(bone)] - point) <= 1e-3
    reports = actions.goal_reports(state)
    assert [r.kind for r in reports] == ["position", "pin", "pin", "position"]
    assert reports[3].reached and reports[3].position_error <= 1e-3


def test_fix_orient_unpin_and_delete_goals() -> None:
    """Fix keeps a bone's DOFs still; an orientation goal turns the bone to its rotation;
    unpin and delete remove goals; deleting the last target goal returns to the chain."""
    from ikviewer.kinematics.rotations import axis_rotation

    state = make_state()
    skeleton = state.session.document.skeleton
    assert actions.set_fixed(state, "rhumerus", True)
    assert "rhumerus" in state.session.fixed and state.session.goals_mode
    actions.move_handle(state, 0, state.session.document.target_world + np.array([0, 2.0, 1]))
    before = state.session.document.values[skeleton.dof_slice(skeleton.index("rhumerus"))]
    run_frames(state, 30)
    after = state.session.document.values[skeleton.dof_slice(skeleton.index("rhumerus"))]
    np.testing.assert_array_equal(before, after)
    assert actions.add_goal(state, "orient", "lhand")
    index = len(state.session.goals) - 1
    turned = axis_rotation(2, 0.4) @ state.session.goals[index].rotation_world
    assert actions.set_goal_rotation(state, index, turned)
    run_frames(state, 80)
    fk = forward_kinematics(skeleton, state.session.document.values)
    rotation = fk.rotation_bone_to_world[skeleton.index("lhand")]
    angle = np.degrees(np.arccos(np.clip((np.trace(rotation.T @ turned) - 1) / 2, -1, 1)))
    assert angle <= 0.2
    assert actions.add_goal(state, "pin position", "lfoot")
    assert any(g.bone == "lfoot" for g in state.session.goals)
    assert actions.unpin(state, "lfoot")
    assert not any(g.bone == "lfoot" for g in state.session.goals)
    assert actions.delete_goal(state, index)
    assert actions.delete_goal(state, 0)
    assert not state.session.goals_mode  # nothing left to reach: the simple chain again
    assert len(actions.handles(state)) == 1


def test_in_goals_mode_the_target_fields_are_the_first_reach_goals_ball() -> None:
    """Goals mode with the left hand's reach first (the chain ends at rhand): the Target
    fields show that ball, typing them moves it (they moved nothing: the ball stayed and the
    IK pulled the hand back to it), the Status distance and effector are the left hand's, and
    "Put ball at end effector" puts that ball on the left hand."""
    from ikviewer.kinematics.fk import forward_kinematics

    state = make_state()
    assert actions.add_goal(state, "reach", "lhand")
    assert actions.delete_goal(state, 0)  # (the chain's rhand reach)
    assert actions.add_goal(state, "pin pose", "lfoot")
    assert [g.bone for g in state.session.goals] == ["lhand", "lfoot"]
    document, status = state.session.document, state.session.status
    start = state.session.goals[0].target_world.copy()
    np.testing.assert_array_equal(document.target_world, start)
    actions.type_target(state, start + [0.0, 1.0, 0.0])
    np.testing.assert_allclose(state.session.goals[0].target_world, start + [0.0, 1.0, 0.0])
    run_frames(state, 40)
    skeleton = document.skeleton
    hand = forward_kinematics(skeleton, document.values).end_world[skeleton.index("lhand")]
    assert np.linalg.norm(hand - (start + [0.0, 1.0, 0.0])) <= 1e-3  # the hand went there
    np.testing.assert_allclose(status.end_world, hand, atol=1e-12)
    assert status.distance == pytest.approx(np.linalg.norm(hand - document.target_world))
    actions.ball_to_effector(state)  # (the button: the ball onto the hand)
    np.testing.assert_allclose(state.session.goals[0].target_world, hand, atol=1e-12)


def test_goals_file_starts_the_session_with_its_first_problem(tmp_path: Path) -> None:
    """`view --goals` takes the first problem of a list: its position goal is reached, its
    pin holds (fresh FK), its posture weight and fixed bones are used."""
    import json

    from ikviewer.formats.goals_json import read_goals_file

    state = make_state()
    skeleton = state.session.document.skeleton
    lhand = state.session.fk.end_world[skeleton.index("lhand")]
    lfoot = state.session.fk.end_world[skeleton.index("lfoot")].copy()
    target = (lhand + np.array([-3.0, 2.0, 4.0])).tolist()
    path = tmp_path / "goals.json"
    path.write_text(json.dumps([
        {"goals": [{"bone": "lhand", "position": target}, {"bone": "lfoot", "pin": "pose"}],
         "posture": {"weight": 0.05}, "fixed": ["head"]},
        {"goals": [{"bone": "rhand", "position": [0, 0, 0]}]},
    ]))
    specs, is_list = read_goals_file(path)
    assert is_list and actions.apply_goal_spec(state, specs[0])
    assert [(g.bone, g.kind.value) for g in state.session.goals] == [
        ("lhand", "reach"), ("lfoot", "pin pose")]
    assert state.session.posture_weight == 0.05 and state.session.fixed == {"head"}
    run_frames(state, 80)
    fk = forward_kinematics(skeleton, state.session.document.values)
    assert np.linalg.norm(fk.end_world[skeleton.index("lhand")] - target) <= 1e-3
    assert np.linalg.norm(fk.end_world[skeleton.index("lfoot")] - lfoot) <= 1e-3
    np.testing.assert_allclose(state.session.document.target_world, target)


def _root_moves_under(tmp_path: Path, root: str) -> tuple[float, AppState]:
    """`view --goals` with both feet pinned, the left hand reaching 6 units forward, the
    file's "root" `root` and the lowerback's posture stiffness 5: how far the root's start
    moved once solved, and the state."""
    import json

    from ikviewer.formats.goals_json import read_goals_file

    state = make_state()
    skeleton = state.session.document.skeleton
    before = state.session.fk.start_world[0].copy()
    hand = state.session.fk.end_world[skeleton.index("lhand")] + np.array([0.0, 0.0, 6.0])
    path = tmp_path / f"goals-{root}.json"
    path.write_text(json.dumps({"goals": [
        {"bone": "lhand", "position": hand.tolist()}, {"bone": "lfoot", "pin": "pose"},
        {"bone": "rfoot", "pin": "pose"}], "root": root,
        "posture": {"weight": 0.1, "stiffness": {"lowerback": 5.0}}}))
    assert actions.apply_goal_spec(state, read_goals_file(path)[0][0]), state.ui.error_message
    run_frames(state, 100)
    after = forward_kinematics(skeleton, state.session.document.values).start_world[0]
    return float(np.linalg.norm(after - before)), state


def test_a_goals_files_root_mode_and_stiffness_reach_the_viewers_solve(tmp_path: Path) -> None:
    """`view --goals` honours the file's "root" (fixed: the root stays put although the feet
    are pinned; auto: the pins free it and it moves, as before) and its posture stiffness
    (the bones it lists; the viewer's defaults for the others)."""
    moved_fixed, fixed = _root_moves_under(tmp_path, "fixed")
    moved_auto, auto = _root_moves_under(tmp_path, "auto")
    assert moved_fixed == 0.0 and moved_auto > 0.05
    assert fixed.session.root_mode == "fixed" and auto.session.root_mode == "auto"
    assert fixed.session.stiffness == {"lowerback": 5.0}
    stiffness = dict(fixed.session.stepper.problem.posture.stiffness)
    assert stiffness["lowerback"] == 5.0 and stiffness["root"] == 100.0  # (the default)


def _posture_solve(tmp_path: Path, reference: str) -> tuple[AppState, np.ndarray, np.ndarray]:
    """`view --goals` from a bent left arm (30 degrees on each of its DOFs), the left hand
    reaching 1.5 units up, posture weight 0.5 towards `reference`: the state once solved,
    the start values and the moving DOFs."""
    import json

    from ikviewer.formats.goals_json import read_goals_file

    state = make_state()
    skeleton = state.session.document.skeleton
    bent = state.session.document.values.copy()
    arm = [i for b in ("lclavicle", "lhumerus", "lradius", "lwrist", "lhand")
           for i in range(skeleton.dof_slice(skeleton.index(b)).start,
                          skeleton.dof_slice(skeleton.index(b)).stop)]  # (rotations only)
    bent[arm] += np.radians(30.0)
    assert actions.apply_pose(state, bent, "bend")
    start = state.session.document.values.copy()
    hand = state.session.fk.end_world[skeleton.index("lhand")] + np.array([0.0, 1.5, 0.0])
    path = tmp_path / f"goals-{reference}.json"
    path.write_text(json.dumps({"goals": [{"bone": "lhand", "position": hand.tolist()}],
                                "posture": {"weight": 0.5, "reference": reference}}))
    assert actions.apply_goal_spec(state, read_goals_file(path)[0][0]), state.ui.error_message
    run_frames(state, 200)
    assert state.session.status.state == "converged"
    moving = state.session.stepper.problem.moving_dofs
    return state, start, moving


def test_a_goals_files_posture_reference_reaches_the_viewers_solve(tmp_path: Path) -> None:
    """`view --goals` honours the file's posture "reference" as `solve` does: "rest" pulls
    the arm's DOFs towards the rest pose (all zeros), "start" (the viewer's own) towards the
    pose the solve started from; before, the viewer always pulled towards the start, so the
    two ended in the same pose. Keys made then keep the reference."""
    from ikviewer.ik.goals.posture import PostureReference

    rest_state, start, moving = _posture_solve(tmp_path, "rest")
    start_state, start_again, _ = _posture_solve(tmp_path, "start")
    np.testing.assert_array_equal(start, start_again)
    to_rest = rest_state.session.document.values[moving]
    to_start = start_state.session.document.values[moving]
    # each ends nearer its own reference than the other does (measured: 0.34 vs 1.51 rad
    # from the rest pose, 1.47 vs 0.21 from the start)
    assert np.linalg.norm(to_rest) < np.linalg.norm(to_start) - 0.5
    assert np.linalg.norm(to_start - start[moving]) < np.linalg.norm(to_rest - start[moving]) - 0.5
    assert rest_state.session.posture_reference == "rest"
    assert rest_state.session.stepper.problem.posture.reference is PostureReference.REST
    assert start_state.session.stepper.problem.posture.reference is PostureReference.START
    key = actions.clip._key_of_goals(rest_state, 10, 10)  # (no clip here: the key it would make)
    assert key.posture.reference == "rest"


# ---- keys and plants (the clip edit) -------------------------------------------------------
def test_foot_plants_detected_applied_undone(tmp_path: Path, monkeypatch) -> None:  # noqa: ANN001
    """On the CMU walk: "Detect foot plants" adds plants for lfoot and rfoot whose drift
    shrinks; the shown frame takes the derived values; Ctrl+Z restores every row bit for
    bit, redo applies it again."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))  # recovery files go here
    asf, amc = mocap_file("07-walk.asf"), mocap_file("07_05-walk.amc")
    state = make_state(Document.open(asf, motion=amc))
    assert actions.foot_bones(state) == ["lfoot", "rfoot"]
    before = state.session.document.clip.values.copy()
    assert actions.detect_foot_plants(state)
    clip_edit = state.session.clip_edit
    plants = clip_edit.edit.plants
    assert plants and {p.bone for p in plants} == {"lfoot", "rfoot"}
    for report in clip_edit.report.plants:
        assert report.max_drift <= report.max_drift_before + 1e-9
    after = state.session.document.clip.values.copy()
    assert np.any(after != before)
    row = state.session.document.row
    np.testing.assert_array_equal(state.session.document.values, after[row])
    assert actions.undo(state)
    np.testing.assert_array_equal(state.session.document.clip.values, before)
    assert not state.session.clip_edit.edit.plants
    assert actions.redo(state)
    np.testing.assert_array_equal(state.session.document.clip.values, after)


def test_edits_file_is_derived_at_open(tmp_path: Path, monkeypatch) -> None:  # noqa: ANN001
    """`view --edits`: a key moving the right hand at frame 3 of a five-frame clip is solved
    when the session starts: frame 3 has the hand at the key's target."""
    import json

    from ikviewer.edit.data import read_edit
    from ikviewer.formats.amc import write_amc
    from ikviewer.model import Motion

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    skeleton = Document.open().skeleton
    frames = np.zeros((5, skeleton.n_dofs))
    amc = tmp_path / "five.amc"
    write_amc(amc, Motion(skeleton, frames, np.arange(1, 6), 1.0 / 120.0))
    state = make_state(Document.open(default_skeleton_path(), motion=amc))
    hand = state.session.fk.end_world[skeleton.index("rhand")]
    target = (hand + np.array([1.0, 1.0, 2.0])).tolist()
    edits = tmp_path / "edits.json"
    edits.write_text(json.dumps({"keys": [{"frame": 3, "before": 1, "after": 1, "goals": [
        {"bone": "rhand", "position": target}]}]}))
    assert actions.open_clip_edit(state, read_edit(str(edits)))
    actions.set_motion_frame(state, 3)
    fk = forward_kinematics(skeleton, state.session.document.values)
    assert np.linalg.norm(fk.end_world[skeleton.index("rhand")] - target) <= 1e-3
    changed = state.session.document.clip.changed_rows().tolist()
    assert changed[2] and not changed[0] and not changed[4]


def test_switching_limits_on_moves_the_pose_into_them() -> None:
    """With limits off a DOF goes past its range (as a drag through the chest would); turning
    limits on puts every DOF back inside, says so, and the IK then runs from there."""
    state = make_state(use_limits=False)
    skeleton = state.session.document.loaded.skeleton
    limits = skeleton.limits()
    elbow = int(skeleton.dof_start[skeleton.index("rradius")])
    values = state.session.document.values.copy()
    values[elbow] = limits[elbow, 1] + 0.5  # half a radian past the elbow's limit
    state.session.document.values = values
    assert actions.set_params(state, use_limits=True)
    inside = state.session.document.values
    assert inside[elbow] == limits[elbow, 1]
    assert np.all(inside >= limits[:, 0]) and np.all(inside <= limits[:, 1])
    assert "moved into their ranges" in state.ui.info_message
    assert state.session.status.settled is False
    assert actions.set_params(state, use_limits=True)  # already on: nothing moves again
    np.testing.assert_array_equal(state.session.document.values, inside)


def test_a_pose_outside_its_limits_opens_with_a_warning(tmp_path: Path) -> None:
    """An AMC frame past a limit opens as it is (not snapped) with a warning naming the bone,
    the DOF, the value and the range."""
    from ikviewer.formats.amc import write_amc
    from ikviewer.model import Motion

    skeleton = read_asf(default_skeleton_path())
    limits = skeleton.limits()
    elbow = int(skeleton.dof_start[skeleton.index("rradius")])
    frame = np.zeros((1, skeleton.n_dofs))
    frame[0, 1] = 17.0
    frame[0, elbow] = limits[elbow, 1] + 0.2
    amc = tmp_path / "past.amc"
    write_amc(amc, Motion(skeleton, frame, np.array([1]), 1 / 120))
    state = make_state()
    assert actions.open_file(state, default_skeleton_path(), motion=amc)
    assert state.session.document.values[elbow] == pytest.approx(limits[elbow, 1] + 0.2)
    message = state.ui.info_message
    assert "breaks its file's joint limits" in message and "rradius rx" in message
    assert f"{np.degrees(limits[elbow, 1] + 0.2):.4g} deg" in message


# ---- a drag at a clip frame makes a key ---------------------------------------------------
def _long_clip_state(tmp_path: Path, monkeypatch, n_frames: int = 90) -> AppState:  # noqa: ANN001
    """The built-in skeleton on an `n_frames` AMC (frames 1..n, the arms swinging)."""
    from ikviewer.formats.amc import write_amc
    from ikviewer.model import Motion

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))  # recovery files go here
    skeleton = Document.open().skeleton
    frames = np.zeros((n_frames, skeleton.n_dofs))
    swing = 20.0 * np.sin(np.arange(n_frames) / 9.0)
    frames[:, skeleton.dof_slice(skeleton.index("rhumerus"))] = swing[:, None]
    frames[:, skeleton.dof_slice(skeleton.index("lhumerus"))] = -swing[:, None]
    amc = tmp_path / "long.amc"
    write_amc(amc, Motion(skeleton, frames, np.arange(1, n_frames + 1), 1.0 / 120.0))
    return make_state(Document.open(default_skeleton_path(), motion=amc))


def _drag_handle(state: AppState, handle: int, by_units: tuple[float, float],
                 ik_frames: int = 5) -> None:
    """Press on handle `handle`, move the cursor by `by_units` (right, down on the screen, in
    world units at the handle's depth: the pixels come from the current projection, so the
    drag does not depend on how the view was framed) in steps with IK frames between (as the
    loop runs them), release. The view is framed first (F, as a user does to see the pose of
    this frame), and the press and the release must fall inside the visible rectangle."""
    from ikviewer.viewer import input as viewer_input

    actions.frame_scene(state)
    camera, viewport = state.view.camera, state.view.viewport_px
    centre = actions.handles(state)[handle].centre_world
    right, up = camera.view_matrix()[0, :3], camera.view_matrix()[1, :3]
    end = centre + right * by_units[0] - up * by_units[1]
    (x, y), (end_x, end_y) = camera.project(np.stack([centre, end]), viewport).screen_px
    by_px = (end_x - x, end_y - y)
    left, top, right, bottom = actions.free_rect_px(state)
    for px, py in ((x, y), (end_x, end_y)):
        assert left < px < right and top < py < bottom, (px, py)
    viewer_input.on_cursor_pos(state, x, y)
    viewer_input.on_mouse_button(state, viewer_input.MOUSE_LEFT, True, 0, False)
    assert state.ui.dragging_handle
    for step in range(1, 5):
        viewer_input.on_cursor_pos(state, x + by_px[0] * step / 4, y + by_px[1] * step / 4)
        run_frames(state, ik_frames)
    viewer_input.on_mouse_button(state, viewer_input.MOUSE_LEFT, False, 0, False)


def _tip(state: AppState, row: int, bone: str) -> np.ndarray:
    skeleton = state.session.document.skeleton
    values = state.session.document.clip.values[row]
    return forward_kinematics(skeleton, values).end_world[skeleton.index(bone)]


def test_a_ball_drag_at_a_frame_makes_a_key_undo_removes_it(tmp_path: Path,
                                                            monkeypatch) -> None:  # noqa: ANN001
    """Simple mode, frame 45 of 90: dragging the ball and letting go adds key 0 at frame 45
    (window 30/30) holding the ball's target; the edited clip reaches it there (plain FK),
    frames outside the window are bit-equal to the original, the recovery file holds the
    key; one undo removes it and restores the clip bit for bit, redo brings it back."""
    from ikviewer.edit.recovery import Recovery

    state = _long_clip_state(tmp_path, monkeypatch)
    assert actions.set_motion_frame(state, 45)
    document, clip_edit = state.session.document, state.session.clip_edit
    row = document.row
    before = document.clip.values.copy()
    depth = actions.undo_depth(state)
    _drag_handle(state, 0, (2.3, 0.7))
    keys = clip_edit.edit.keys
    assert len(keys) == 1
    key = keys[0]
    # The window follows the change (ikviewer.edit.fade): 30 frames or what the 1-degree
    # step bound needs for the keyed row's largest DOF change, cut at the clip's ends.
    change = document.clip.values[row] - document.clip.original[row]
    need = fade_frames(np.degrees(np.abs(change[document.skeleton.rotation_mask()]).max()))
    assert (key.frame, key.before, key.after) == (
        45, min(max(30, need), row), min(max(30, need), document.clip.n_frames - 1 - row))
    assert key.fade == "pose"
    assert [(g.bone, g.kind) for g in key.goals] == [("rhand", "position")]
    target = np.array(key.goals[0].position)
    assert np.linalg.norm(target - _tip(state, row, "rhand")) <= 1e-3
    original_tip = forward_kinematics(document.skeleton, before[row]).end_world[
        document.skeleton.index("rhand")]
    assert np.linalg.norm(target - original_tip) > 1.0  # the drag moved it
    np.testing.assert_array_equal(document.values, document.clip.values[row])
    outside = np.r_[0:max(row - key.before + 1, 0), row + key.after:document.clip.n_frames]
    np.testing.assert_array_equal(document.clip.values[outside], before[outside])
    assert np.any(document.clip.values[row - 29:row + 30] != before[row - 29:row + 30])
    assert state.session.status.settled and state.session.status.state == "converged"
    assert actions.undo_depth(state) == depth + 1
    recovered = Recovery(document.clip.source.inputs).load()
    assert recovered is not None and recovered.keys == keys
    assert actions.undo(state)
    assert clip_edit.edit.keys == ()
    np.testing.assert_array_equal(document.clip.values, before)
    np.testing.assert_array_equal(document.values, before[row])
    assert actions.redo(state)
    assert clip_edit.edit.keys == keys
    assert np.linalg.norm(target - _tip(state, row, "rhand")) <= 1e-3


def test_a_second_drag_at_the_frame_updates_its_key(tmp_path: Path,
                                                    monkeypatch) -> None:  # noqa: ANN001
    """A second drag at frame 45 changes key 0 (no second key, its window kept); undo goes
    back to the first key's clip bit for bit. A drag at frame 3 makes a key whose window is
    cut at the clip's start (before = 2) and ends before key 0's window (rows 15..73 have
    w > 0): after = 15 - 2 = 13; a drag at frame 50, inside key 0's window, is not keyed
    (the reason shown)."""
    state = _long_clip_state(tmp_path, monkeypatch)
    assert actions.set_motion_frame(state, 45)
    document, clip_edit = state.session.document, state.session.clip_edit
    row = document.row
    _drag_handle(state, 0, (2.3, 0.7))
    first_key, first_clip = clip_edit.edit.keys[0], document.clip.values.copy()
    _drag_handle(state, 0, (-1.15, -1.4))
    assert len(clip_edit.edit.keys) == 1
    second = clip_edit.edit.keys[0]
    assert second.frame == 45 and second != first_key
    assert np.linalg.norm(np.array(second.goals[0].position)
                          - np.array(first_key.goals[0].position)) > 0.5
    assert np.linalg.norm(np.array(second.goals[0].position) - _tip(state, row, "rhand")) <= 1e-3
    assert actions.undo(state)
    assert clip_edit.edit.keys == (first_key,)
    np.testing.assert_array_equal(document.clip.values, first_clip)
    assert actions.set_key_window(state, 0, 30, 30)  # (its fitted window spans the clip)
    assert actions.set_motion_frame(state, 3)
    _drag_handle(state, 0, (1.7, 1.15))
    assert len(clip_edit.edit.keys) == 2, state.ui.error_message
    assert [(k.frame, k.before, k.after) for k in clip_edit.edit.keys] == [(45, 30, 30),
                                                                          (3, 2, 13)]
    assert actions.set_motion_frame(state, 50)
    _drag_handle(state, 0, (1.7, 1.15))
    assert len(clip_edit.edit.keys) == 2
    assert "not keyed" in state.ui.error_message and "key 0" in state.ui.error_message
    keys, clip_before = clip_edit.edit.keys, document.clip.values.copy()
    assert not actions.set_key_window(state, 1, 2, 20)  # would reach into key 0's window
    assert "contradicts" in state.ui.error_message
    assert state.session.undo.redo_depth == 0  # the refused change left nothing to redo
    assert clip_edit.edit.keys == keys
    np.testing.assert_array_equal(document.clip.values, clip_before)
    assert actions.set_key_window(state, 1, 5, 4)  # cut to the 2 rows before frame 3
    assert (clip_edit.edit.keys[1].before, clip_edit.edit.keys[1].after) == (2, 4)


def test_a_goal_drag_at_a_frame_keys_every_goal(tmp_path: Path,
                                                monkeypatch) -> None:  # noqa: ANN001
    """Goals mode with the left foot pinned: dragging the left hand's ball at frame 40 makes
    a key with the three goals (the pin as a key pin); at frame 40 the edited clip has the
    left hand at its target and the left foot where the original has it (plain FK)."""
    state = _long_clip_state(tmp_path, monkeypatch)
    assert actions.set_motion_frame(state, 40)
    assert actions.add_goal(state, "pin pose", "lfoot")
    assert actions.add_goal(state, "reach", "lhand")
    document, clip_edit = state.session.document, state.session.clip_edit
    row = document.row
    _drag_handle(state, 2, (-1.7, -1.7))
    (key,) = clip_edit.edit.keys
    assert [(g.bone, g.kind, g.pin) for g in key.goals] == [
        ("rhand", "position", None), ("lfoot", "pin", "pose"), ("lhand", "position", None)]
    assert key.posture is not None and key.posture.reference == "start"
    hand = np.array(key.goals[2].position)
    assert np.linalg.norm(hand - state.session.goals[2].target_world) == 0.0
    assert np.linalg.norm(hand - _tip(state, row, "lhand")) <= 1e-3
    skeleton = document.skeleton
    foot = forward_kinematics(skeleton, document.clip.original[row]).end_world[
        skeleton.index("lfoot")]
    assert np.linalg.norm(foot - _tip(state, row, "lfoot")) <= 1e-3


def test_goals_mode_with_no_reach_goal_has_no_distance_to_an_old_ball() -> None:
    """Goals mode with the reach goal deleted (a pin and an orientation left): no ball is
    drawn, so the Status distance is not the chain end's to the old ball (it was: 0 at once,
    then whatever the hand's drift from a ball nobody sees). It is NaN, the Status row says
    there is no reach goal and how many of the goals there are reached, and the trace's
    distance is null."""
    import json
    import math

    from ikviewer.kinematics.rotations import axis_rotation
    from ikviewer.viewer.app import _trace_record
    from ikviewer.viewer.panels.status import distance_text

    state = make_state()
    assert actions.add_goal(state, "pin pose", "lfoot")
    assert actions.add_goal(state, "orient", "lhand")
    assert actions.delete_goal(state, 0)  # (the chain's rhand reach: no ball left)
    assert state.session.goals_mode
    assert [g.kind.value for g in state.session.goals] == ["pin pose", "orient"]
    assert math.isnan(state.session.status.distance)
    assert distance_text(state).startswith("no reach goal; 1 pin, 1 orient")
    turned = axis_rotation(2, 0.4) @ state.session.goals[1].rotation_world
    assert actions.set_goal_rotation(state, 1, turned)
    actions.move_handle(state, 0, np.array([1.0, 2.0, 3.0]))  # (a pin: not a handle that moves)
    run_frames(state, 80)
    assert state.session.status.state == "converged"
    assert math.isnan(state.session.status.distance)
    assert distance_text(state) == "no reach goal; 1 pin, 1 orient: 2 of 2 reached"
    record = json.loads(_trace_record(state, 0, 0.0).to_json())
    assert record["distance"] is None
    assert actions.add_goal(state, "reach", "rhand")  # a ball again: its distance
    run_frames(state, 1)
    assert math.isfinite(state.session.status.distance)
    assert not distance_text(state).startswith("no reach goal")
