"""Command line: argparse subcommands (view, render, fk, solve, convert, edit, info, retarget)
that call the core and viewer."""

from __future__ import annotations

import argparse
import importlib
import os
import re
import sys
from collections.abc import Sequence

from ikviewer import __version__
from ikviewer.commands._options import (
    add_bvh_positions_option,
    add_engine_option,
    add_up_option,
    positive_int,
)
from ikviewer.errors import IKViewerError, SkeletonFormatError

SOLVER_NAMES = ("pinv", "dls", "sdls", "transpose", "ccd")
SIZE_RANGE = (16, 16384)  # window/image width and height, pixels
# What argparse takes for a negative number rather than an option: its own pattern misses
# exponents, so `--target 1 -2e-3 0` would fail with "expected 3 arguments".
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-inf(inity)?$", re.I)


def _size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like 1280x720, got {text!r}") from None
    low, high = SIZE_RANGE
    if not (low <= width <= high and low <= height <= high):
        raise argparse.ArgumentTypeError(
            f"size {text!r} out of range: width and height must each be {low}..{high} pixels"
        )
    return width, height


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0 or value != value or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive finite number: {text!r}")
    return value


def _add_pose_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--motion", metavar="FILE.amc", help="AMC motion to take a frame from")
    parser.add_argument(
        "--frame", type=int, metavar="N", help="AMC frame number, or BVH data row counted from 1"
    )
    add_bvh_positions_option(parser)


def _add_solver_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--solver", choices=SOLVER_NAMES, help="IK method (default: dls)")
    parser.add_argument("--step", type=_positive_float, metavar="S", help="factor on each update")
    parser.add_argument(
        "--epsilon", type=_positive_float, metavar="E",
        help="distance at which the target counts as reached (file length units)",
    )


def _add_scene_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", nargs="?", metavar="FILE", help="ASF or BVH (default: built-in)")
    _add_pose_options(parser)
    parser.add_argument("--start", metavar="NAME", help="chain start bone (the last that moves)")
    parser.add_argument("--end", metavar="NAME", help="chain end bone (its tip is the effector)")
    parser.add_argument("--target", type=float, nargs=3, metavar=("X", "Y", "Z"))
    _add_solver_options(parser)
    parser.add_argument("--size", type=_size, default=(1280, 720), metavar="WxH")
    add_engine_option(parser)


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser (subcommands view, render, fk, solve, convert, edit)."""
    parser = argparse.ArgumentParser(
        prog="ikviewer",
        description="Interactive inverse-kinematics viewer for ASF/AMC and BVH skeletons. "
        "With no subcommand, opens the viewer on the built-in skeleton.",
    )
    parser.add_argument("--version", action="version", version=f"ikviewer {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    view = sub.add_parser("view", help="open the interactive viewer (the default)")
    _add_scene_options(view)
    view.add_argument("--no-vsync", action="store_true", help="render as fast as possible")
    view.add_argument("--frames", type=positive_int, metavar="N", help="exit after N frames")
    view.add_argument("--trace", metavar="OUT.jsonl", help="write one JSON object per frame")
    view.add_argument("--play", action="store_true", help="start playing the motion")
    view.add_argument("--edits", metavar="EDITS.json",
                      help="start with the keys and plants of an `edit --edits` file")
    view.add_argument("--goals", metavar="GOALS.json",
                      help="start with the goals of a `solve --goals` file (its first problem)")
    add_up_option(view)

    render = sub.add_parser("render", help="draw one frame offscreen to a PNG (no window)")
    _add_scene_options(render)
    render.add_argument("--out", required=True, metavar="FILE.png", help="PNG to write")
    render.add_argument("--solve", action="store_true", help="run the IK to convergence first")
    add_up_option(render)

    fk = sub.add_parser("fk", help="print world positions of a pose (JSON with --json)")
    fk.add_argument("file", nargs="?", metavar="FILE", help="ASF or BVH (default: built-in)")
    _add_pose_options(fk)
    fk.add_argument("--json", action="store_true", help="print JSON (else a readable table)")

    solve = sub.add_parser("solve", help="solve IK for one or more targets (JSON with --json)")
    solve.add_argument("file", nargs="?", metavar="FILE", help="ASF or BVH (default: built-in)")
    solve.add_argument("--start", metavar="NAME", help="chain start bone (chain form)")
    solve.add_argument("--end", metavar="NAME", help="chain end bone (chain form)")
    targets = solve.add_mutually_exclusive_group()
    targets.add_argument("--target", type=float, nargs=3, metavar=("X", "Y", "Z"))
    targets.add_argument("--targets", metavar="FILE.json", help="JSON list of [x, y, z]")
    targets.add_argument("--goals", metavar="GOALS.json",
                         help="several goals at once (positions, orientations, pins, posture)")
    _add_pose_options(solve)
    _add_solver_options(solve)
    solve.add_argument("--angle-epsilon", type=_positive_float, metavar="DEG",
                       help="angle at which an orientation counts as reached (default 0.1)")
    solve.add_argument("--max-iterations", type=positive_int, metavar="N")
    solve.add_argument("--no-limits", action="store_true", help="ignore joint limits")
    solve.add_argument("--no-restart", action="store_true",
                       help="no second try from mid-range after a stall (the viewer's way)")
    add_engine_option(solve)
    saves = solve.add_mutually_exclusive_group()
    saves.add_argument("--save-amc", metavar="OUT.amc", help="write the solved poses as AMC")
    saves.add_argument("--save-bvh", metavar="OUT.bvh", help="write the solved poses as BVH")
    solve.add_argument("--json", action="store_true", help="print JSON (else a short summary)")
    convert = sub.add_parser("convert", help="write a clip as glTF (.glb, .gltf) or an ASF/AMC "
                             "clip as BVH; many files with --out-dir")
    from ikviewer.commands.convert import add_arguments as add_convert_arguments

    add_convert_arguments(convert, _positive_float)

    from ikviewer.commands.edit import add_parser as add_edit_parser

    add_edit_parser(sub, SOLVER_NAMES, _positive_float)
    from ikviewer.commands.info import add_parser as add_info_parser

    add_info_parser(sub)
    from ikviewer.commands.retarget import add_parser as add_retarget_parser

    add_retarget_parser(sub, SOLVER_NAMES)
    for each in (parser, *sub.choices.values()):
        each._negative_number_matcher = _NEGATIVE_NUMBER  # argparse's private hook, 3.10-3.13
    return parser


def _report(error: IKViewerError) -> None:
    if isinstance(error, SkeletonFormatError):
        print(str(error), file=sys.stderr)
    else:
        print(f"ikviewer: error: {error}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `ikviewer` console script; returns the exit status."""
    parser = build_parser()
    args_list = list(sys.argv[1:] if argv is None else argv)
    if not args_list or args_list[0].startswith("-") and args_list[0] not in (
        "-h", "--help", "--version"
    ):
        args_list = ["view", *args_list]
    args = parser.parse_args(args_list)
    module = importlib.import_module(f"ikviewer.commands.{args.command}")
    try:
        return int(module.run(args))
    except IKViewerError as error:
        _report(error)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # the reader closed stdout early (`| head`): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, what a shell reports for a killed writer


if __name__ == "__main__":
    sys.exit(main())
