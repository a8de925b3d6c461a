"""IK goals: one file per kind (position, orientation, pose, pin, pole, aim, com, posture);
data and their rows' kernels, no solving."""

from ikviewer.ik.goals.aim import AimGoal
from ikviewer.ik.goals.base import GoalKind
from ikviewer.ik.goals.com import ComGoal
from ikviewer.ik.goals.orientation import OrientationGoal
from ikviewer.ik.goals.pin import PinGoal, PinMode
from ikviewer.ik.goals.pole import PoleGoal
from ikviewer.ik.goals.pose import PoseGoal
from ikviewer.ik.goals.position import PositionGoal
from ikviewer.ik.goals.posture import Posture, PostureReference

RowGoal = PoleGoal | AimGoal | ComGoal  # goals with rows of their own (`RowTerm`)
Goal = PositionGoal | OrientationGoal | PoseGoal | PinGoal | PoleGoal | AimGoal | ComGoal
ROW_GOALS = (PoleGoal, AimGoal, ComGoal)

__all__ = ["ROW_GOALS", "AimGoal", "ComGoal", "Goal", "GoalKind", "OrientationGoal",
           "PinGoal", "PinMode", "PoleGoal", "PoseGoal", "PositionGoal", "Posture",
           "PostureReference", "RowGoal"]
