"""Frame-to-frame coherence of the transfer: choices made per frame that must not flip
between frames (a clamp round the circle, a candidate rotation per frame)."""

from __future__ import annotations

import numpy as np

# Two frames in a row outside the range clamped this far apart are at its two ends.
_END_STEP = np.pi / 4


def into_limits(angles: np.ndarray, low: float, high: float,
                jump_weight: float = 1.0) -> np.ndarray:
    """(F,) angles (radians, one DOF along the frames) clamped into [low, high] round the
    circle: each frame's angle at the turn (a multiple of 2 pi away) that is inside the range
    or, outside it, nearest an end, then clamped. A plain clamp sends an angle just past
    +180 degrees to the far end of a range like (-180, 0) and one just short to the near end:
    a half turn between two frames. Where the wanted angle wavers across the range from it,
    where the two ends are about equally near, the per-frame choice flips between the ends;
    then the ends are chosen along the frames at once (`steady_path`: each frame's distance
    outside the range, plus `jump_weight` times each step between frames)."""
    turns = 2.0 * np.pi * np.arange(-2, 3)
    shifted = np.asarray(angles, float)[:, None] + turns  # (F, 5)
    gap = np.maximum(low - shifted, 0.0) + np.maximum(shifted - high, 0.0)
    clamped = np.clip(shifted, low, high)
    rows = np.arange(shifted.shape[0])
    best = np.argmin(gap, axis=1)
    chosen = clamped[rows, best]
    outside = gap[rows, best] > 0.0
    flips = outside[:-1] & outside[1:] & (np.abs(np.diff(chosen)) > _END_STEP)
    if not np.any(flips):  # no two frames in a row outside the range at different ends
        return chosen
    steps = np.abs(clamped[:-1, :, None] - clamped[1:, None, :])  # (F - 1, 5, 5)
    return clamped[rows, steady_path(gap, steps, jump_weight)]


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
        costs: (F, S) each option's cost at each frame (radians: of direction miss, or of
            angle outside a range).
        steps: (F - 1, S, S) [k, i, j] the cost of going from option i at frame k to option j
            at frame k + 1 (radians of rotation between the two).
        jump_weight: cost worth one radian of rotation between frames.
    """
    count, options = costs.shape
    if count == 0:
        return np.zeros(0, dtype=int)
    back = np.zeros((count, options), dtype=int)
    total = costs[0].copy()
    moves = jump_weight * steps
    for k in range(1, count):
        through = total[:, None] + moves[k - 1]  # [i, j]: from i at k - 1 to j at k
        back[k] = through.argmin(axis=0)
        total = through.min(axis=0) + costs[k]
    path = np.zeros(count, dtype=int)
    path[-1] = int(np.argmin(total))
    for k in range(count - 1, 0, -1):
        path[k - 1] = back[k, path[k]]
    return path
