"""IK goals: one file per kind (position, orientation, pose, pin, posture); data, no solving."""

from ikviewer.ik.goals.base import GoalKind
from ikviewer.ik.goals.orientation import OrientationGoal
from ikviewer.ik.goals.pin import PinGoal, PinMode
from ikviewer.ik.goals.pose import PoseGoal
from ikviewer.ik.goals.position import PositionGoal
from ikviewer.ik.goals.posture import Posture, PostureReference

Goal = PositionGoal | OrientationGoal | PoseGoal | PinGoal

__all__ = ["Goal", "GoalKind", "OrientationGoal", "PinGoal", "PinMode", "PoseGoal",
           "PositionGoal", "Posture", "PostureReference"]
