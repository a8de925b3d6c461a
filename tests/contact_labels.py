"""Foot contacts labelled independently of the plant detector, to score it against.

Written apart from `ikviewer.edit.plants` and sharing none of its code or settings: the
truth is "the tip is low and barely moving" in the FK of the original clip, judged with the
up axis and the units the caller knows (the test builds the Z-up and scaled copies itself),
and with the figure's height measured here in the plainest way.

A frame is a contact of a bone when both hold:

- the tip's speed (central differences over +-`SPEED_SPAN_S`, whatever the frame rate) is
  below ``SPEED_PER_HEIGHT`` figure heights per second (0.2 H/s: 0.34 m/s for a 1.7 m person;
  a swinging foot moves at 2-5 m/s);
- the tip is less than ``HEIGHT_PER_HEIGHT`` (0.04 H, 7 cm) above the median height of the tip's
  slow frames within ``FLOOR_WINDOW_S`` seconds (the stance level there: follows a sloping
  floor, ignores a few glitched frames).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ikviewer.formats.clips import Clip
from ikviewer.kinematics.fk import forward_kinematics_batch

SPEED_PER_HEIGHT = 0.2
HEIGHT_PER_HEIGHT = 0.04
SPEED_SPAN_S = 1.0 / 60.0
FLOOR_WINDOW_S = 1.5


def plain_height(points_world: np.ndarray, up: int) -> float:
    """Median over frames of the body's extent along axis `up` ((F, P, 3) points)."""
    along = points_world[..., up]
    return float(np.median(along.max(axis=1) - along.min(axis=1)))


class Contacts(NamedTuple):
    """Per bone, (F,) bool contact frames, and the height the thresholds used."""

    by_bone: dict[str, np.ndarray]
    height: float


def label_contacts(clip: Clip, bones: list[str], up: int) -> Contacts:
    """Contact frames of each bone's tip in the original clip (see the module docstring)."""
    fk = forward_kinematics_batch(clip.skeleton, clip.original)
    points = np.concatenate([fk.start_world, fk.end_world], axis=1)
    height = plain_height(points, up)
    dt = clip.frame_time_s
    span = max(1, int(round(SPEED_SPAN_S / dt)))
    count = clip.n_frames
    out = {}
    for name in bones:
        tip = fk.end_world[:, clip.skeleton.index(name)]
        ahead = tip[np.minimum(np.arange(count) + span, count - 1)]
        behind = tip[np.maximum(np.arange(count) - span, 0)]
        steps = np.minimum(np.arange(count) + span, count - 1) - np.maximum(
            np.arange(count) - span, 0)
        speed = np.linalg.norm(ahead - behind, axis=1) / (np.maximum(steps, 1) * dt)
        slow = speed < SPEED_PER_HEIGHT * height
        h = tip[:, up]
        half = max(1, int(round(FLOOR_WINDOW_S / dt)))
        level = np.full(count, np.nan)
        for t in range(count):
            window = slice(max(0, t - half), min(count, t + half + 1))
            resting = h[window][slow[window]]
            level[t] = np.median(resting) if resting.size else np.nan
        out[name] = slow & (h - level < HEIGHT_PER_HEIGHT * height)
    return Contacts(out, height)


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) rows of each run of True in `mask`."""
    out, start = [], None
    for t, value in enumerate(mask.tolist() + [False]):
        if value and start is None:
            start = t
        elif not value and start is not None:
            out.append((start, t - 1))
            start = None
    return out
