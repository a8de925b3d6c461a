"""Tests of the viewer's state records: the drag threshold and the distance history."""

from __future__ import annotations

import numpy as np
import pytest

from ikviewer.viewer.session import DistanceHistory
from ikviewer.viewer.ui import CLICK_THRESHOLD_PX, Drag, DragMode


def test_click_threshold_separates_clicks_from_drags() -> None:
    """A press that moves at most the threshold is still a click; beyond it, a drag."""
    drag = Drag(mode=DragMode.PENDING, button=0, press_px=(100.0, 200.0), last_px=(100.0, 200.0))
    assert not drag.moved_past_threshold(100.0, 200.0)
    assert not drag.moved_past_threshold(100.0 + CLICK_THRESHOLD_PX, 200.0)
    # 3-4-5 triangle scaled just past the threshold.
    scale = CLICK_THRESHOLD_PX / 5.0 * 1.01
    assert drag.moved_past_threshold(100.0 + 3 * scale, 200.0 + 4 * scale)


def test_history_returns_recent_samples_oldest_first_relative_to_now() -> None:
    """`recent` keeps the samples inside the window, with times relative to now (<= 0)."""
    history = DistanceHistory(capacity=100)
    for i in range(10):
        history.append(i * 0.5, 10.0 - i)
    times, distances = history.recent(now_s=4.5, seconds=2.0)
    assert times == pytest.approx([-2.0, -1.5, -1.0, -0.5, 0.0])
    assert distances == pytest.approx([5.0, 4.0, 3.0, 2.0, 1.0])


def test_history_ring_buffer_wraps_and_keeps_the_newest() -> None:
    """Past its capacity the history forgets the oldest samples and keeps order."""
    history = DistanceHistory(capacity=8)
    for i in range(20):
        history.append(float(i), float(i) * 2.0)
    assert len(history) == 8
    times, distances = history.recent(now_s=19.0, seconds=100.0)
    assert times == pytest.approx(np.arange(12, 20) - 19.0)
    assert distances == pytest.approx(np.arange(12, 20) * 2.0)
    history.clear()
    assert len(history) == 0
    assert history.recent(0.0, 1.0)[0].size == 0

