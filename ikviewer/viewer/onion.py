"""Onion skin (pure numpy): see-through ghosts of the pose a few frames before and after.

`onion_rows` picks the clip rows to ghost (every `step` rows, `count` on each side of the
current row, inside the clip); `ghost_bones` turns their FK into bone instances for the
renderer: thinner than the figure, tinted blue before and green after (the convention of
Blender's and Maya's onion skins), fading with the distance in time. The renderer draws
them see-through after the figure, so the figure hides the ghosts behind it but no ghost
hides another.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ikviewer.kinematics.fk import FKResult
from ikviewer.model.skeleton import Skeleton

BEFORE_COLOUR = (0.35, 0.55, 1.00)
AFTER_COLOUR = (0.35, 0.95, 0.50)
NEAREST_ALPHA = 0.45  # the ghosts next to the current frame; the farthest fade toward 1/3 of it
GHOST_WIDTH = 0.6  # a ghost bone's half-width, as a fraction of the figure's


@dataclass(frozen=True)
class OnionSettings:
    """The onion skin setting (View section).

    Attributes:
        enabled: draw the ghosts.
        count: ghosts on each side (1..5).
        step: rows between two ghosts (1..30).
    """

    enabled: bool = False
    count: int = 2
    step: int = 5


@dataclass(frozen=True)
class GhostBones:
    """Bone instances of the ghosts (the same layout as the figure's bones).

    Attributes:
        start: (g, 3) bone heads, world, file units.
        end: (g, 3) bone tails.
        side: (g, 3) unit vectors across the bones.
        radius: (g,) half-widths.
        colour: (g, 4) RGBA (alpha < 1).
        rows: (k,) the clip rows ghosted (in drawing order), for tests and tooltips.
    """

    start: np.ndarray
    end: np.ndarray
    side: np.ndarray
    radius: np.ndarray
    colour: np.ndarray
    rows: np.ndarray

    @staticmethod
    def empty() -> GhostBones:
        """No ghosts."""
        return GhostBones(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0),
                          np.zeros((0, 4)), np.zeros(0, dtype=int))


def onion_rows(row: int, n_rows: int, settings: OnionSettings) -> tuple[np.ndarray, np.ndarray]:
    """The rows to ghost around `row` and their signed distance in ghosts.

    Returns:
        (rows, offsets): rows inside 0..n_rows-1, farthest first on each side (so nearer
        ghosts draw over farther ones); offsets -count..-1 before, 1..count after.
    """
    if not settings.enabled or n_rows < 2:
        return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    count = int(np.clip(settings.count, 1, 5))
    step = int(np.clip(settings.step, 1, 30))
    offsets = np.r_[np.arange(-count, 0), np.arange(count, 0, -1)]
    rows = row + offsets * step
    keep = (rows >= 0) & (rows < n_rows)
    return rows[keep].astype(int), offsets[keep].astype(int)


def ghost_bones(skeleton: Skeleton, fk_all: FKResult, rows: np.ndarray, offsets: np.ndarray,
                count: int, segments_of: Callable[[Skeleton, FKResult], tuple[np.ndarray, ...]]
                ) -> GhostBones:
    """Bone instances for the ghost poses.

    Args:
        skeleton: the skeleton.
        fk_all: FK of every clip row (leading axis: rows), e.g. the edited clip's.
        rows: (k,) the rows to ghost, from `onion_rows`.
        offsets: (k,) each ghost's signed distance in ghosts (negative: before).
        count: the setting's ghosts per side (for the fade).
        segments_of: ``(skeleton, fk) -> (start, end, side, radius)``: one pose's drawn bones
            (the scene's own function, so the ghosts have the figure's shape).
    """
    parts: list[tuple[np.ndarray, ...]] = []
    for row, offset in zip(np.asarray(rows, dtype=int), np.asarray(offsets, dtype=int),
                           strict=True):
        one = FKResult(fk_all.rotation_bone_to_world[row], fk_all.start_world[row],
                       fk_all.end_world[row])
        start, end, side, radius = segments_of(skeleton, one)
        fade = 1.0 - (abs(int(offset)) - 1) / max(count, 1) * (2.0 / 3.0)
        rgb = BEFORE_COLOUR if offset < 0 else AFTER_COLOUR
        colour = np.tile([*rgb, NEAREST_ALPHA * fade], (len(start), 1))
        parts.append((start, end, side, radius * GHOST_WIDTH, colour))
    if not parts:
        return GhostBones.empty()
    start, end, side, radius, colour = (np.concatenate(p) for p in zip(*parts, strict=True))
    return GhostBones(start, end, side, radius, colour, np.asarray(rows, dtype=int).copy())


__all__ = ["GhostBones", "OnionSettings", "ghost_bones", "onion_rows"]
