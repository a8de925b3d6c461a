"""Where the panels go for a window size and UI scale (pure: tested without a window).

Wide windows get two columns (the IK panel on the left, status and files on the right);
narrower ones, or large UI scales, one docked column on the left holding every section, so
that the scene keeps at least 60% of the width from 800x600 to 1920x1080, HiDPI included.
"""

from __future__ import annotations

from dataclasses import dataclass

LEFT_PANEL_WIDTH_PX = 310.0  # at UI scale 1
RIGHT_PANEL_WIDTH_PX = 290.0
SINGLE_COLUMN_WIDTH_PX = 320.0
MAX_PANEL_FRACTION = 0.5  # two columns only while they take at most half the width
MAX_SINGLE_FRACTION = 0.4  # the one column is foldable (its title bar) where that is tight
TIMELINE_HEIGHT_PX = 64.0  # at UI scale 1: the transport row and the frame slider


@dataclass(frozen=True)
class Layout:
    """The side columns, in window pixels.

    Attributes:
        columns: 2 (IK left, status and files right) or 1 (everything on the left).
        left_px: the left column's width.
        right_px: the right column's width (0 with one column).
    """

    columns: int
    left_px: float
    right_px: float


def panel_layout(viewport_px: tuple[int, int], ui_scale: float = 1.0) -> Layout:
    """The columns for a window of `viewport_px` (width, height) at `ui_scale`."""
    width = float(viewport_px[0])
    scale = max(float(ui_scale), 1.0)
    left, right = LEFT_PANEL_WIDTH_PX * scale, RIGHT_PANEL_WIDTH_PX * scale
    if left + right <= MAX_PANEL_FRACTION * width:
        return Layout(2, left, right)
    return Layout(1, min(SINGLE_COLUMN_WIDTH_PX * scale, MAX_SINGLE_FRACTION * width), 0.0)


def timeline_height_px(ui_scale: float = 1.0) -> float:
    """The timeline strip's height before it was first drawn (its two rows of widgets)."""
    return TIMELINE_HEIGHT_PX * max(float(ui_scale), 1.0)
