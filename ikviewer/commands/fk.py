"""`ikviewer fk [FILE] [--motion FILE.amc] [--frame N] [--json]`: world positions of one pose."""

from __future__ import annotations

import argparse
import json

import numpy as np

from ikviewer.commands._options import load_from_args
from ikviewer.commands._summary import fk_summary
from ikviewer.errors import PoseError
from ikviewer.fileio import print_line
from ikviewer.formats import pose_for_frame
from ikviewer.kinematics.fk import FKResult, forward_kinematics
from ikviewer.model import Skeleton

# Far beyond any capture volume (1e12 mm is a million km), and far enough below the float
# range that the solvers' squared and cubed quantities of such lengths stay finite.
MAX_COORDINATE = 1e12


def checked_fk(skeleton: Skeleton, values: np.ndarray) -> FKResult:
    """FK of one pose, checked: every world coordinate finite, at most `MAX_COORDINATE` in size.

    Raises:
        PoseError: the positions overflow (finite but huge numbers in the file).
    """
    with np.errstate(all="ignore"):  # an overflow is reported below, not as a numpy warning
        fk = forward_kinematics(skeleton, values)
    points = np.concatenate([fk.start_world, fk.end_world])
    if not (np.isfinite(points).all() and np.abs(points).max() <= MAX_COORDINATE):
        raise PoseError(f"the pose's world positions are not finite or larger than "
                        f"{MAX_COORDINATE:g} file units: the file's numbers are too large")
    return fk


def positions_json(skeleton: Skeleton, fk: FKResult) -> dict[str, object]:
    """The issue-2 JSON shape, file length units.

    ASF: ``{"bones": {name: {"start": [x, y, z], "end": [x, y, z]}}}`` (root start = end).
    BVH: ``{"joints": {name: [x, y, z]}}``, each joint's origin, End Sites as ``<joint>_end``.
    """
    starts = fk.start_world.tolist()
    if skeleton.source_format == "bvh":
        return {"joints": {b.name: starts[b.index] for b in skeleton.bones}}
    ends = fk.end_world.tolist()
    return {"bones": {b.name: {"start": starts[b.index], "end": ends[b.index]}
                      for b in skeleton.bones}}


def run(args: argparse.Namespace) -> int:
    """Load the file, pick the pose, run FK and print the JSON on one line (or a table)."""
    loaded = load_from_args(args)
    pose = pose_for_frame(loaded, args.frame)
    fk = checked_fk(loaded.skeleton, pose.values)
    if args.json:
        print_line(json.dumps(positions_json(loaded.skeleton, fk), allow_nan=False))
    else:
        print_line(fk_summary(loaded, args.frame, fk))
    return 0
