"""`ikviewer info FILE [--motion FILE.amc] [--json]`: what ikviewer made of a file."""

from __future__ import annotations

import argparse
import json

from ikviewer.commands._options import add_bvh_positions_option
from ikviewer.fileio import print_line
from ikviewer.formats import load
from ikviewer.formats.report import file_report


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``info`` on the CLI's subparsers."""
    info = sub.add_parser(
        "info", help="what ikviewer made of a file: format, joints, frames, position "
        "convention, up axis, height, names (JSON with --json)")
    info.add_argument("file", metavar="FILE", help="ASF or BVH file")
    info.add_argument("--motion", metavar="FILE.amc", help="AMC motion of an ASF skeleton")
    add_bvh_positions_option(info)
    info.add_argument("--up", choices=("y", "z"), default=None,
                      help="take this axis as up instead of measuring it from the motion")
    info.add_argument("--json", action="store_true", help="print JSON (else readable lines)")


def run(args: argparse.Namespace) -> int:
    """Open the file (never modifying it) and print the report; a file cut short is reported
    on its complete frames, with a warning."""
    loaded = load(args.file, args.motion, bvh_positions=args.bvh_positions,
                  keep_complete_frames=True)
    report = file_report(loaded, args.up)
    if args.json:
        print_line(json.dumps(report.to_json(), allow_nan=False))
    else:
        print_line("\n".join(report.lines()))
    return 0
