"""`ViewerSession`: what is being edited and the IK working on it (the document, the solver
settings, the one Stepper and its outcome). No GL, no ImGui: the window and the tests share
it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ikviewer.ik import GoalParams
from ikviewer.viewer.goals import DEFAULT_POSTURE_WEIGHT
from ikviewer.viewer.history import PoseHistory

if TYPE_CHECKING:
    from ikviewer.edit.clock import PlaybackClock
    from ikviewer.edit.session import EditSession
    from ikviewer.ik import Stepper
    from ikviewer.kinematics.fk import FKResult
    from ikviewer.viewer.document import Document
    from ikviewer.viewer.goals import ViewerGoal

DEFAULT_ITERATIONS_PER_FRAME = 10
# The viewer's settings before any option or slider: GoalParams' defaults, those of `solve`
# and the clip editor too (the adaptive damping reaches a Balance with both feet pinned since
# a refused step is retried with the fixed lambda: tests/test_viewer_pole_aim_balance.py).
VIEWER_PARAMS = GoalParams()


class DistanceHistory:
    """Distance to the target over time, for the live plot (a fixed-size ring buffer)."""

    def __init__(self, capacity: int = 4096) -> None:
        self._times = np.zeros(capacity)
        self._distances = np.zeros(capacity)
        self._count = 0
        self._next = 0

    def __len__(self) -> int:
        return self._count

    def clear(self) -> None:
        """Forget everything."""
        self._count = 0
        self._next = 0

    def append(self, time_s: float, distance: float) -> None:
        """Add one sample (seconds since start, file units)."""
        self._times[self._next] = time_s
        self._distances[self._next] = distance
        self._next = (self._next + 1) % self._times.size
        self._count = min(self._count + 1, self._times.size)

    def recent(self, now_s: float, seconds: float) -> tuple[np.ndarray, np.ndarray]:
        """Samples of the last `seconds`, oldest first.

        Returns:
            (times relative to `now_s` (<= 0), distances), both (k,) float64.
        """
        if self._count == 0:
            return np.zeros(0), np.zeros(0)
        order = (np.arange(self._count) + self._next - self._count) % self._times.size
        times = self._times[order]
        keep = times >= now_s - seconds
        return times[keep] - now_s, self._distances[order][keep].copy()


@dataclass
class IKStatus:
    """The IK's outcome, updated every frame.

    Attributes:
        state: "converged" | "moving" | "unreachable" | "paused".
        distance: |end - target| in file units.
        end_world: (3,) the end effector, world, file units.
        iterations_total: iterations since the last reset of the chain or target.
        frame_iterations: iterations this frame.
        frame_ms: IK time this frame, milliseconds.
        settled: the solver reached a verdict (converged or unreachable) for this target;
            no more iterations until something changes.
    """

    state: str = "moving"
    distance: float = float("nan")
    end_world: np.ndarray = field(default_factory=lambda: np.zeros(3))
    iterations_total: int = 0
    frame_iterations: int = 0
    frame_ms: float = 0.0
    settled: bool = False


@dataclass
class ViewerSession:
    """The editing session: the document, the IK settings, the solver and its outcome.

    Attributes:
        document: the skeleton, pose, chain and target being edited.
        params: the IK settings (the Solver section's; `viewer.actions.solve._rebuild` hands
            them to `stepper`).
        iterations_per_frame: IK iterations run each frame while not paused.
        paused: the IK is paused.
        status: the IK's outcome.
        fk: forward kinematics of the current pose (refreshed after each IK step).
        history: distance over time for the plot.
        clock: the playback clock over the document's clip rows.
        saved_values: the clip's values when it was last saved (None: never saved, the
            reference for "unsaved changes" is the opened clip).
        goals: the goals placed with the context menu (empty: the simple chain mode).
        fixed: bones whose DOFs never move (goals mode).
        posture_weight: the posture term's weight in goals mode (0: none).
        posture_reference: the pose the posture pulls towards: "start" (the pose each solve
            starts from, the viewer's own) or "rest", as a ``--goals`` file's
            ``posture.reference`` says (keys made then keep it).
        stiffness: per-bone posture stiffness (goals mode; absent: 1).
        root_mode: the root in goals mode: "auto" (it moves when something is pinned), or a
            ``--goals`` file's "free" or "fixed" (keys made then keep it).
        masses: the centre of mass's mass model ({bone: mass}, a ``--goals`` file's
            ``masses``, checked against the skeleton; empty: the length rule), for Balance.
        stepper: the core's warm `Stepper` that runs, with `params`: on `goals`, or without
            goals on the chain's goals (`ikviewer.ik.chain_problem`); None until rebuilt
            (another frame shown in goals mode).
        goal_reports: the last `GoalReport` per goal (goals mode).
        convergence: the current solve's error after each iteration (the plot by iteration).
        undo: the undo/redo history of the edits.
        clip_edit: the clip's keys and plants (`ikviewer.edit.session.EditSession`: derived
            rows, their own history, the recovery file), for a motion of several frames.
    """

    document: Document
    params: GoalParams
    iterations_per_frame: int = DEFAULT_ITERATIONS_PER_FRAME
    paused: bool = False
    status: IKStatus = field(default_factory=IKStatus)
    fk: FKResult | None = None
    history: DistanceHistory = field(default_factory=DistanceHistory)
    clock: PlaybackClock | None = None
    saved_values: np.ndarray | None = None
    goals: tuple[ViewerGoal, ...] = ()
    fixed: frozenset[str] = frozenset()
    posture_weight: float = DEFAULT_POSTURE_WEIGHT
    posture_reference: str = "start"
    stiffness: dict[str, float] = field(default_factory=dict)
    masses: dict[str, float] = field(default_factory=dict)
    root_mode: str = "auto"
    stepper: Stepper | None = None
    goal_reports: tuple = ()
    convergence: list[float] = field(default_factory=list)
    undo: PoseHistory = field(default_factory=PoseHistory)
    clip_edit: EditSession | None = None
    background_keys: bool = False  # the window solves whole-pose keys off its thread
    keying: object | None = None  # the key being solved there (`viewer.actions.keying`)

    @property
    def goals_mode(self) -> bool:
        """True when the goals list drives the IK (else the chain: the simple mode)."""
        return bool(self.goals)

    @property
    def target_state(self) -> str:
        """The ball's colour state: the IK state ("paused" while paused)."""
        return "paused" if self.paused else self.status.state
