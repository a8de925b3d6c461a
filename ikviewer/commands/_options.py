"""Command-line options shared by several subcommands (one definition, one help text)."""

from __future__ import annotations

import argparse

from ikviewer.formats import Loaded, load
from ikviewer.formats.bvh_positions import BVHPositions
from ikviewer.resources import default_motion_path, default_skeleton_path


def add_bvh_positions_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--bvh-positions add|replace|auto`` (default auto) as ``args.bvh_positions``.

    Pass the value on as ``load(path, ..., bvh_positions=args.bvh_positions)``.
    """
    parser.add_argument(
        "--bvh-positions",
        choices=[p.value for p in BVHPositions],
        default=BVHPositions.AUTO.value,
        help="how a BVH file's position channels combine with OFFSET: add them (three.js), "
        "replace it (Blender), or auto: decide from the file (default)",
    )


def add_up_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--up y|z`` (default: measured from the motion) as ``args.up`` (None or "y"/"z").

    Pass it on as ``measure_figure(..., up=args.up)`` or ``DetectParams(up=args.up)``: the
    up axis that floors and heights are measured along (`ikviewer.kinematics.figure`).
    """
    parser.add_argument(
        "--up", choices=("y", "z"), default=None,
        help="the world's up axis for floors and heights (default: measured from the motion: "
        "the axis the body is tallest along)",
    )


def load_from_args(args: argparse.Namespace) -> Loaded:
    """The file a command was given (``args.file``, ``args.motion``, ``args.bvh_positions``).

    Without FILE: the built-in skeleton with its rest AMC (or ``--motion``), as the viewer.
    """
    file, motion = args.file, args.motion
    if file is None:
        file = default_skeleton_path()
        if motion is None:
            motion = default_motion_path()
    return load(file, motion, bvh_positions=args.bvh_positions)
