"""The skeleton (immutable) and pose (numpy arrays) data model."""

from ikviewer.model.pose import Motion, Pose
from ikviewer.model.skeleton import Bone, Dof, Skeleton, Units

__all__ = ["Bone", "Dof", "Motion", "Pose", "Skeleton", "Units"]
