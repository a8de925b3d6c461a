"""Window test of the bone menu's pose operations under Xvfb with real X input: drag the
right hand away, right-click the left shin, "Mirror pose": the right hand goes to the
mirror image of the left one (which did not move), one undo step; Ctrl+Z brings the drag's
pose back. Checked on what `--trace` recorded."""

from __future__ import annotations

import time

import numpy as np
import pytest
from test_app_xvfb import SIZE, Viewer, display, viewer, xdotool  # noqa: F401 (fixtures)
from xvfb import drag

pytestmark = pytest.mark.gui

# "Mirror pose" is the context menu's last item. Opened low in the window, the menu is moved
# up to fit, so its last item sits just above the window's bottom edge whatever other items
# (goal kinds) the menu gains above it.
LAST_ITEM_ABOVE_BOTTOM_PX = 19


def test_mirror_pose_from_the_bone_menu_then_undo(viewer: Viewer, xdotool) -> None:  # noqa: F811
    from ikviewer.viewer import actions
    from ikviewer.viewer.camera import OrbitCamera
    from ikviewer.viewer.document import Document
    from ikviewer.viewer.scene import DisplayOptions
    from ikviewer.viewer.session import VIEWER_PARAMS

    state = actions.create_state(Document.open(), VIEWER_PARAMS, OrbitCamera(),
                                 DisplayOptions())
    state.view.viewport_px = SIZE
    actions.frame_scene(state)
    skeleton = state.session.document.skeleton
    fk = state.session.fk
    left_hand = fk.end_world[skeleton.index("lhand")]
    mirrored_left = left_hand * np.array([-1.0, 1.0, 1.0])  # the built-in skeleton: x = 0

    start = viewer.records()[-1]
    x0, y0 = start["target_screen"]
    drag(xdotool, (x0, y0), (x0 + 60, y0 + 70))
    records = viewer.wait_for(lambda r: not r["dragging"] and r["state"] == "converged",
                              after=len(viewer.records()) - 1)
    dragged = records[-1]
    assert np.linalg.norm(np.array(dragged["end"]) - mirrored_left) > 2.0
    depth = dragged["undo_depth"]

    shin = skeleton.index("ltibia")
    middle = (fk.start_world[shin] + fk.end_world[shin]) / 2.0
    x, y = state.view.camera.project(middle[None], SIZE).screen_px[0]
    assert y > SIZE[1] * 0.6  # low enough for the menu to be moved up
    xdotool("mousemove", round(x), round(y))
    time.sleep(0.5)
    xdotool("click", 3)
    time.sleep(0.8)
    xdotool("mousemove", round(x + 40), SIZE[1] - LAST_ITEM_ABOVE_BOTTOM_PX)
    time.sleep(0.3)
    xdotool("click", 1)
    records = viewer.wait_for(
        lambda r: np.linalg.norm(np.array(r["end"]) - mirrored_left) < 1e-3,
        after=len(viewer.records()) - 1, timeout_s=20.0)
    mirrored = records[-1]
    assert mirrored["end"] == pytest.approx(mirrored_left.tolist(), abs=1e-3)
    assert mirrored["undo_depth"] == depth + 1

    xdotool("mousemove", SIZE[0] - 420, SIZE[1] - 200)  # off the panels and handles
    xdotool("key", "ctrl+z")
    records = viewer.wait_for(
        lambda r: np.linalg.norm(np.array(r["end"]) - np.array(dragged["end"])) < 1e-6,
        after=len(viewer.records()) - 1)
    assert records[-1]["end"] == pytest.approx(dragged["end"], abs=1e-6)
