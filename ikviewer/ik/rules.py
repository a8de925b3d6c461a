"""The goals solver's fixed rules, shared by both engines (numpy `engine.py` and the compiled
kernels, which receive them in their argument pack: see `compiled.abi`).

Each is a constant of the iteration, not a setting (settings are `GoalParams`).
"""

from __future__ import annotations

ACCEPT_SLACK = 1e-12  # a step is taken when its total is at most (1 + this) times the old one
TRUST_GROW = 2.0  # a taken step doubles the trust (the step's length factor, at most 1) ...
TRUST_SHRINK = 0.5  # ... a refused one halves it
PULL_FAR = 10.0  # on the way, the posture pulls while the total exceeds this many epsilons
SETTLED_RAD = 1e-4  # with a posture, a frame whose goals are reached settles below this step
SETTLED_GAIN = 0.98  # ... or when a step brings it less than 2% closer to the reference,
SETTLED_TRUST = 1.0 / 64  # ... or when six refusals in a row have shortened its steps so
SPOILED_TRUST = 0.25  # on the way, the posture's pull stops after three refusals in a row
SPOILED_RESTART_TRUST = 0.5  # ... and the next step is tried at full length (doubled back)
NULL_DAMPING = 1e-6  # the null space's damping, times the problem's length scale


def null_damping_sq(length_scale: float) -> float:
    """The squared damping on the null-space projection's normal matrix."""
    return (NULL_DAMPING * length_scale) ** 2 + 1e-300
