"""`ikviewer convert IN.asf [--motion IN.amc] --out OUT.bvh`: an ASF/AMC clip as BVH.

The whole clip (or the rest pose without ``--motion``), joints named as the ASF's bones, the
root's position channels the only ones (root OFFSET zero: "add" and "replace" readers agree),
``--decimals`` digits (default 6), the AMC's frame rate (``:SAMPLES-PER-SECOND``, else 120)
or ``--fps``, lengths in the file's units or ``--units m|cm``. The written file is read back
and its FK compared with the ASF/AMC's on every frame; the summary line reports the largest
difference.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ikviewer.errors import UsageError
from ikviewer.fileio import check_destination, print_line
from ikviewer.formats import load
from ikviewer.formats.asf_to_bvh import BVH_DECIMALS, export_bvh
from ikviewer.formats.bvh import read_bvh
from ikviewer.kinematics.fk import forward_kinematics_batch
from ikviewer.model import Motion, Pose, Skeleton

UNITS_PER_METRE = {"m": 1.0, "cm": 100.0}


def add_arguments(parser: argparse.ArgumentParser, positive_float: object) -> None:
    """The convert subcommand's arguments (called from `ikviewer.cli`)."""
    parser.add_argument("file", metavar="IN.asf", help="ASF skeleton")
    parser.add_argument("--motion", metavar="IN.amc", help="AMC clip (default: the rest pose)")
    parser.add_argument("--out", required=True, metavar="OUT.bvh", help="BVH file to write")
    parser.add_argument("--fps", type=positive_float, metavar="F",
                        help="frames per second (default: the AMC's, 120 when it says none)")
    parser.add_argument("--units", choices=("file", *UNITS_PER_METRE), default="file",
                        help="lengths in the ASF's units (default), metres or centimetres")
    parser.add_argument("--decimals", type=int, default=BVH_DECIMALS, metavar="N",
                        help=f"digits after the point, {BVH_DECIMALS}..15 "
                        f"(default {BVH_DECIMALS})")


def length_scale(skeleton: Skeleton, units: str) -> float:
    """Factor from the ASF's length units to `units` ("file", "m" or "cm")."""
    if units == "file":
        return 1.0
    metres = skeleton.units.metres_per_unit
    if metres is None:
        raise UsageError(f"--units {units}: the ASF declares no ':units length', so its length "
                         "unit in metres is unknown")
    return metres * UNITS_PER_METRE[units]


def max_fk_difference(asf_motion: Motion, bvh_motion: Motion, scale: float) -> float:
    """Largest distance, over every frame, between a BVH joint and its ASF point x `scale`.

    A joint named as an ASF bone is compared with the bone's start, an End Site with its
    bone's end (the tip of a leaf bone).
    """
    asf, bvh = asf_motion.skeleton, bvh_motion.skeleton
    a = forward_kinematics_batch(asf, asf_motion.frames)
    b = forward_kinematics_batch(bvh, bvh_motion.frames).start_world
    worst = 0.0
    for bone in bvh.bones:
        if asf.has_bone(bone.name):
            expected = a.start_world[:, asf.index(bone.name)]
        else:  # an End Site: the tip of its (leaf) bone
            expected = a.end_world[:, asf.index(bvh.bones[bone.parent].name)]
        distance = np.linalg.norm(b[:, bone.index] - scale * expected, axis=-1)
        worst = max(worst, float(distance.max(initial=0.0)))
    return worst


def run(args: argparse.Namespace) -> int:
    """Read the ASF/AMC, write the BVH, check it by reading it back; print one line."""
    if Path(args.file).suffix.lower() != ".asf":
        raise UsageError(f"convert reads an ASF skeleton (with --motion IN.amc); got {args.file}")
    if Path(args.out).suffix.lower() != ".bvh":
        raise UsageError(f"--out must name a .bvh file, got {args.out}")
    if not BVH_DECIMALS <= args.decimals <= 15:
        raise UsageError(f"--decimals must be {BVH_DECIMALS}..15, got {args.decimals}")
    inputs = [p for p in (args.file, args.motion) if p is not None]
    check_destination(args.out, inputs)
    loaded = load(args.file, args.motion)
    motion = loaded.motion
    if motion is None:
        rest = Pose.rest(loaded.skeleton).values
        motion = Motion(loaded.skeleton, rest[None, :], np.array([1]))
    scale = length_scale(loaded.skeleton, args.units)
    frame_time = None if args.fps is None else 1.0 / args.fps
    bvh = export_bvh(args.out, motion, scale, frame_time, protect=tuple(inputs),
                     decimals=args.decimals)
    back = read_bvh(args.out)
    difference = max_fk_difference(motion, back.motion, scale)
    n_ends = len(bvh.skeleton.metadata["bvh_end_sites"])  # type: ignore[arg-type]
    unit = {"file": "file units", "m": "metres", "cm": "centimetres"}[args.units]
    print_line(
        f"wrote {args.out}: {loaded.skeleton.n_bones} joints and {n_ends} End Sites, "
        f"{bvh.n_frames} frame{'s' if bvh.n_frames != 1 else ''} at "
        f"{1.0 / bvh.frame_time_s:.6g} fps, lengths in {unit}; read back, every joint within "
        f"{difference:.2g} {unit} of the ASF/AMC forward kinematics"
    )
    return 0
