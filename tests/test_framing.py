"""Framing frames the body: a root left at the world origin while its hips walk away
(Bandai-Namco's joint_Root) neither shrinks the figure into a corner nor sets the floor, and
the camera follows the hips from frame to frame; CMU files are framed as before.

`root_left_behind` writes such a file: joint_Root static at the origin, Hips (position
channels, "replace") walking from z = -400 to +400 at 10 units above it, legs down to the
hips' height less 94 units (the feet on a floor at y = 10), a spine and head up to 50 above.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import mocap_file, wild_file
from test_actions import make_state

from ikviewer.kinematics.figure import body_points
from ikviewer.kinematics.fk import forward_kinematics_batch
from ikviewer.viewer import actions
from ikviewer.viewer.document import Document
from ikviewer.viewer.offscreen import target_handle
from ikviewer.viewer.scene import build_scene
from ikviewer.viewer.state import AppState

FRAMES = 9
WALK_Z = np.linspace(-400.0, 400.0, FRAMES)
FLOOR_Y = 10.0
HIPS_Y = FLOOR_Y + 94.0

_HIERARCHY = """HIERARCHY
ROOT joint_Root
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Hips
  {
    OFFSET 0 94 -3
    CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
    JOINT Spine
    {
      OFFSET 0 20 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT Head
      {
        OFFSET 0 20 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        End Site
        {
          OFFSET 0 10 0
        }
      }
    }
%s
  }
}
"""
_LEG = """    JOINT UpperLeg_%(side)s
    {
      OFFSET %(x)s -5 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT LowerLeg_%(side)s
      {
        OFFSET 0 -45 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        End Site
        {
          OFFSET 0 -44 0
        }
      }
    }"""


def root_left_behind(folder: Path) -> Path:
    """The BVH described in the module docstring (9 frames), written into `folder`."""
    legs = "\n".join(_LEG % {"side": side, "x": x} for side, x in (("L", 10), ("R", -10)))
    rows = []
    for z in WALK_Z:
        swing = 20.0 * np.sin(z / 100.0)  # the legs swing (degrees about x), the rest still
        row = [0.0] * 6 + [0.0, HIPS_Y, z, 0.0, 0.0, 0.0] + [0.0] * 6
        row += [0.0, swing, 0.0, 0.0, 0.0, 0.0, 0.0, -swing, 0.0, 0.0, 0.0, 0.0]
        rows.append(" ".join(f"{v:.4f}" for v in row))
    path = folder / "root_left_behind.bvh"
    path.write_text(_HIERARCHY % legs + f"MOTION\nFrames: {FRAMES}\nFrame Time: 0.0333333\n"
                    + "\n".join(rows) + "\n")
    return path


def _state(document: Document) -> AppState:
    state = make_state(document)
    state.view.viewport_px = (1280, 720)
    actions.frame_scene(state)
    return state


def _body_on_screen(state: AppState) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) window pixels of the projected body of the frame shown."""
    points = body_points(state.session.fk)
    screen = state.view.camera.project(points, state.view.viewport_px).screen_px
    return screen.min(axis=0), screen.max(axis=0)


def test_the_body_fills_the_view_not_the_root_left_at_the_origin(tmp_path: Path) -> None:
    """Frame 1 (the hips 400 units from the root): the body spans most of the free part's
    height, inside it (with the root framed too it spanned under a fifth)."""
    state = _state(Document.open(root_left_behind(tmp_path), bvh_positions="replace"))
    assert np.linalg.norm(state.session.fk.start_world[1]
                          - state.session.fk.start_world[0]) > 390.0
    left, top, right, bottom = actions.free_rect_px(state)
    low, high = _body_on_screen(state)
    assert (high[1] - low[1]) / (bottom - top) > 0.7
    assert low[0] > left and high[0] < right and low[1] > top and high[1] < bottom


def test_a_root_left_at_the_origin_is_no_floor_and_the_camera_follows_the_hips(
        tmp_path: Path) -> None:
    """The floor is the feet's (y = 10), not the root's origin; going to the last frame
    (the hips 800 units on) moves the camera with the hips, so the body stays framed."""
    document = Document.open(root_left_behind(tmp_path), bvh_positions="replace")
    assert document.floor_y == pytest.approx(FLOOR_Y, abs=1e-6)
    assert document.skeleton.bones[document.followed_bone].name == "Hips"
    state = _state(document)
    target = state.view.camera.target.copy()
    hips_px = _hips_on_screen(state)
    assert actions.set_motion_frame(state, FRAMES)
    np.testing.assert_allclose(state.view.camera.target - target, [0.0, 0.0, 800.0],
                               atol=1e-6)
    np.testing.assert_allclose(_hips_on_screen(state), hips_px, atol=1e-6)
    left, top, right, bottom = actions.free_rect_px(state)
    low, high = _body_on_screen(state)
    assert low[0] > left and high[0] < right and low[1] > top and high[1] < bottom


def _hips_on_screen(state: AppState) -> np.ndarray:
    hips = state.session.fk.start_world[state.session.document.skeleton.index("Hips")]
    return state.view.camera.project(hips[None, :], state.view.viewport_px).screen_px[0]


def test_the_render_frames_the_body(tmp_path: Path) -> None:
    """`ikviewer render`'s scene: its framing points are the body's and the ball, none at the
    root left at the origin."""
    document = Document.open(root_left_behind(tmp_path), bvh_positions="replace")
    fk = document.fk()
    scene = build_scene(document.skeleton, fk, document.chain,
                        [target_handle(document.skeleton, document.target_world)],
                        floor_y=document.floor_y)
    assert scene.framing_points[:, 2].max() < WALK_Z[0] + 100.0  # (the root: z = 0)
    assert scene.floor_y == pytest.approx(FLOOR_Y, abs=1e-6)


def _framed_as_before(state: AppState) -> None:
    """The camera is where framing every bone point and the handles (the framing before the
    body rule) puts it: the root's points add nothing to a CMU figure's box."""
    fk = state.session.fk
    old = np.vstack([fk.start_world, fk.end_world,
                     *(h.centre_world[None, :] for h in actions.handles(state))])
    camera = state.view.camera
    before = type(camera)(up_axis=camera.up_axis)
    before.frame_points_in_rect(old, state.view.viewport_px, actions.free_rect_px(state))
    np.testing.assert_allclose(camera.target, before.target, rtol=1e-9, atol=1e-9)
    assert camera.distance == pytest.approx(before.distance, rel=1e-9)


def test_the_built_in_cmu_skeleton_is_framed_as_before() -> None:
    """The built-in CMU skeleton: the same camera as framing every point; the root is
    followed."""
    state = _state(Document.open())
    _framed_as_before(state)
    assert state.session.document.followed_bone == 0


def test_the_cmu_walk_is_framed_as_before_and_its_root_followed() -> None:
    """CMU 07_05 at frame 80: the same camera as framing every point; its root walks, so the
    camera follows the root; the floor is unchanged (the root is above the feet)."""
    document = Document.open(mocap_file("07-walk.asf"), motion=mocap_file("07_05-walk.amc"),
                             frame=80)
    assert document.followed_bone == 0
    fk = forward_kinematics_batch(document.skeleton, document.clip.original)  # every frame
    lowest = min(fk.start_world[..., 1].min(), fk.end_world[..., 1].min())
    assert document.floor_y == pytest.approx(float(lowest), abs=1e-9)
    _framed_as_before(_state(document))


def test_the_bandai_walk_opens_framed_on_its_body() -> None:
    """Bandai-Namco's walk (joint_Root at the origin, the Hips 4 m away at frame 1): the body
    spans most of the free part's height, and the camera follows the Hips."""
    document = Document.open(wild_file("bandai/dataset-1_walk_normal_001.bvh"))
    assert document.skeleton.bones[document.followed_bone].name == "Hips"
    state = _state(document)
    _, top, _, bottom = actions.free_rect_px(state)
    low, high = _body_on_screen(state)
    assert (high[1] - low[1]) / (bottom - top) > 0.7
