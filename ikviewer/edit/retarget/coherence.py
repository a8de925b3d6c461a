"""Frame-to-frame coherence of the transfer: choices made per frame that must not flip
between frames (a clamp round the circle, a candidate rotation per frame)."""

from __future__ import annotations

import numpy as np

# An angle outside its limits goes to the end nearest round the circle; where the two ends are
# within this of equally near, it stays at the end the last clear frame took.
_END_MARGIN = np.radians(30.0)


def into_limits(angles: np.ndarray, low: float, high: float) -> np.ndarray:
    """(F,) angles (radians, one DOF along the frames) clamped into [low, high] round the
    circle: each frame's angle at the turn (a multiple of 2 pi away) that is inside the range
    or, outside it, nearest an end, then clamped. A plain clamp sends an angle just past
    +180 degrees to the far end of a range like (-180, 0) and one just short to the near end:
    a half turn between two frames. Where the two ends are nearly equally near (within
    `_END_MARGIN`, the wanted angle across the range from it), a frame keeps the end of the
    last frame before it that was clear (the first clear one's at the start), so the angle
    does not flip back and forth as the wanted one wavers there."""
    turns = 2.0 * np.pi * np.arange(-2, 3)
    shifted = np.asarray(angles, float)[:, None] + turns  # (F, 5)
    gap = np.maximum(low - shifted, 0.0) + np.maximum(shifted - high, 0.0)
    order = np.argsort(gap, axis=1, kind="stable")
    best = order[:, 0]
    rows = np.arange(shifted.shape[0])
    second_gap = gap[rows, order[:, 1]]
    clamped = np.clip(shifted, low, high)
    # a near tie matters only between two turns that clamp to different ends
    tied = ((second_gap - gap[rows, best] < _END_MARGIN)
            & (np.abs(clamped[rows, best] - clamped[rows, order[:, 1]]) > 1e-12))
    if np.any(tied) and not np.all(tied):
        clear = np.where(~tied, rows, -1)
        last = np.maximum.accumulate(clear)
        last[last < 0] = int(np.flatnonzero(~tied)[0])
        end = clamped[last, best[last]]  # the end (or inside value) that clear frame took
        choice = np.argmin(np.abs(clamped - end[:, None]), axis=1)
        best = np.where(tied, choice, best)
    return clamped[rows, best]


def rotation_steps(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """(F - 1,) angles (radians) from the (F, 3, 3) rotations `first` at frame k to `second`
    at frame k + 1."""
    step = np.swapaxes(first[:-1], -1, -2) @ second[1:]
    cosine = (np.trace(step, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.arccos(np.clip(cosine, -1.0, 1.0))


def steady_path(costs: np.ndarray, steps: np.ndarray, jump_weight: float) -> np.ndarray:
    """(F,) the option taken at each frame: the path through the options that minimises the
    summed per-frame costs plus `jump_weight` times each step's cost (Viterbi).

    Args:
        costs: (F, S) each option's cost at each frame (radians of direction miss).
        steps: (F - 1, S, S) [k, i, j] the cost of going from option i at frame k to option j
            at frame k + 1 (radians of rotation between the two).
        jump_weight: direction miss worth one radian of rotation between frames.
    """
    count, options = costs.shape
    if count == 0:
        return np.zeros(0, dtype=int)
    back = np.zeros((count, options), dtype=int)
    total = costs[0].copy()
    moves = jump_weight * steps
    for k in range(1, count):
        through = total[:, None] + moves[k - 1]  # [i, j]: from i at k - 1 to j at k
        back[k] = np.argmin(through, axis=0)
        total = through[back[k], np.arange(options)] + costs[k]
    path = np.zeros(count, dtype=int)
    path[-1] = int(np.argmin(total))
    for k in range(count - 1, 0, -1):
        path[k - 1] = back[k, path[k]]
    return path
