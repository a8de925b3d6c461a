"""Tests for ikviewer.viewer.onion: which rows are ghosted, and ghost bones that are the
figure's bones of those rows (FK of the clip), thinner, tinted by side and fading."""

from __future__ import annotations

import numpy as np

from ikviewer.kinematics.fk import forward_kinematics_batch
from ikviewer.viewer.document import Document
from ikviewer.viewer.onion import (
    AFTER_COLOUR,
    BEFORE_COLOUR,
    GHOST_WIDTH,
    OnionSettings,
    ghost_bones,
    onion_rows,
)
from ikviewer.viewer.scene import ghost_segments


def test_onion_rows_step_around_the_row_inside_the_clip() -> None:
    """count ghosts each side every step rows, farthest first, none outside the clip."""
    rows, offsets = onion_rows(50, 100, OnionSettings(True, count=2, step=5))
    assert rows.tolist() == [40, 45, 60, 55]
    assert offsets.tolist() == [-2, -1, 2, 1]
    rows, offsets = onion_rows(3, 100, OnionSettings(True, count=3, step=2))
    assert rows.tolist() == [1, 9, 7, 5] and offsets.tolist() == [-1, 3, 2, 1]
    assert onion_rows(50, 100, OnionSettings(False)).__getitem__(0).size == 0
    assert onion_rows(0, 1, OnionSettings(True)).__getitem__(0).size == 0


def _moving_fk(document: Document, n: int = 12):
    """FK of `n` rows of the built-in skeleton with the arm turning further each row."""
    skeleton = document.skeleton
    frames = np.tile(document.values, (n, 1))
    column = skeleton.dof_slice(skeleton.index("rhumerus")).start
    frames[:, column] += np.linspace(0.0, 1.2, n)
    return forward_kinematics_batch(skeleton, frames)


def test_ghost_bones_are_the_rows_poses_thinner_tinted_and_fading() -> None:
    """Each ghost's bones are the scene's bones of its row's FK, GHOST_WIDTH as wide; blue
    before, green after; the nearer ghost is more opaque than the farther."""
    document = Document.open()
    skeleton = document.skeleton
    fk_all = _moving_fk(document)
    rows, offsets = onion_rows(6, 12, OnionSettings(True, count=2, step=2))
    ghosts = ghost_bones(skeleton, fk_all, rows, offsets, 2, ghost_segments)
    per = len(ghost_segments(skeleton, type(fk_all)(*(part[0] for part in fk_all)))[0])
    assert len(ghosts.start) == per * len(rows)
    assert ghosts.rows.tolist() == rows.tolist()
    for k, (row, offset) in enumerate(zip(rows, offsets, strict=True)):
        one = type(fk_all)(*(part[row] for part in fk_all))
        start, end, _, radius = ghost_segments(skeleton, one)
        block = slice(k * per, (k + 1) * per)
        np.testing.assert_array_equal(ghosts.start[block], start)
        np.testing.assert_array_equal(ghosts.end[block], end)
        np.testing.assert_allclose(ghosts.radius[block], radius * GHOST_WIDTH)
        rgb = BEFORE_COLOUR if offset < 0 else AFTER_COLOUR
        np.testing.assert_allclose(ghosts.colour[block, :3], np.tile(rgb, (per, 1)))
    alpha = {int(o): float(ghosts.colour[k * per, 3]) for k, o in enumerate(offsets)}
    assert 0 < alpha[-2] < alpha[-1] < 1 and alpha[2] < alpha[1]
    # the ghosts differ where the arm moves: they show the motion, not the current pose
    hand = skeleton.index("rhand")
    assert np.linalg.norm(fk_all.end_world[rows[0], hand] - fk_all.end_world[6, hand]) > 0.5


def test_no_rows_gives_no_ghosts() -> None:
    """Onion skin off: an empty set of ghost bones."""
    document = Document.open()
    fk_all = _moving_fk(document, 3)
    ghosts = ghost_bones(document.skeleton, fk_all, np.zeros(0, int), np.zeros(0, int), 2,
                         ghost_segments)
    assert ghosts.start.shape == (0, 3) and ghosts.colour.shape == (0, 4)
