"""Tests of the panel layout: columns and widths from 800x600 to 1920x1080, HiDPI scales."""

from __future__ import annotations

import pytest

from ikviewer.viewer.layout import panel_layout


@pytest.mark.parametrize("size", [(800, 600), (1024, 768), (1280, 720), (1366, 768),
                                  (1600, 900), (1920, 1080)])
@pytest.mark.parametrize("scale", [1.0, 1.5, 2.0])
def test_the_scene_keeps_most_of_the_width(size: tuple[int, int], scale: float) -> None:
    """At every size and scale the columns leave the scene at least 60% of the width (50%
    with two columns on a wide window), and a column is never narrower than 220 px."""
    layout = panel_layout(size, scale)
    covered = layout.left_px + layout.right_px
    assert covered <= (0.5 if layout.columns == 2 else 0.4) * size[0] + 1e-9
    assert min(layout.left_px, layout.right_px or layout.left_px) >= min(220.0, 0.4 * size[0])


def test_columns_by_size() -> None:
    """1280x720 and 1920x1080 at scale 1 keep two columns (310 + 290 px); 800x600 and 1024
    wide get one of at most 40%; 1920 at scale 2 one column of 640 px."""
    assert panel_layout((1280, 720)) == panel_layout((1920, 1080))
    assert panel_layout((1280, 720)).columns == 2
    assert (panel_layout((1280, 720)).left_px, panel_layout((1280, 720)).right_px) == (310, 290)
    small = panel_layout((800, 600))
    assert small.columns == 1 and small.right_px == 0.0 and small.left_px == 320.0
    assert panel_layout((1024, 768)).columns == 1
    hidpi = panel_layout((1920, 1080), 2.0)
    assert hidpi.columns == 1 and hidpi.left_px == 640.0
