"""`ikviewer convert IN [--motion IN.amc] --out OUT.bvh|OUT.glb|OUT.gltf`, or many files.

glTF (`ikviewer.formats.gltf`): from an ASF/AMC clip or a BVH file; Y-up, in metres when the
file says its unit (ASF ``:units length``) or is a BVH whose height reads plainly as m, cm or mm
(`ikviewer info`'s guess), else in the file's units (the line says which).
With ``--out-dir DIR`` instead of ``--out``: any number of BVH or AMC inputs, one output each
(``--format glb`` by default), see `ikviewer.commands._batch`; `convert_file` is the per-file
work.

BVH: from an ASF/AMC clip only. The whole clip (or the rest pose without ``--motion``), joints
named as the ASF's bones, the root's position channels the only ones (root OFFSET zero: "add"
and "replace" readers agree), ``--decimals`` digits (default 6), the AMC's frame rate
(``:SAMPLES-PER-SECOND``, else 120) or ``--fps``, lengths in the file's units or ``--units
m|cm``. The written file is read back and its FK compared with the ASF/AMC's on every frame;
the summary line reports the largest difference.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ikviewer.commands._batch import (
    FileJob,
    add_batch_arguments,
    check_job,
    check_single,
    plan_jobs,
    run_batch,
)
from ikviewer.commands._options import add_bvh_positions_option
from ikviewer.errors import UsageError
from ikviewer.fileio import check_destination, print_line
from ikviewer.formats import Loaded, load
from ikviewer.formats.asf_to_bvh import BVH_DECIMALS, export_bvh
from ikviewer.formats.bvh import read_bvh
from ikviewer.formats.gltf import GLTF_EXTENSIONS, figure_up_axis, gltf_metres_per_unit, write_gltf
from ikviewer.kinematics.fk import forward_kinematics_batch
from ikviewer.model import Motion, Pose, Skeleton

UNITS_PER_METRE = {"m": 1.0, "cm": 100.0}


def add_arguments(parser: argparse.ArgumentParser, positive_float: object) -> None:
    """The convert subcommand's arguments (called from `ikviewer.cli`)."""
    parser.add_argument("inputs", nargs="+", metavar="IN",
                        help="ASF skeleton (with --motion) or BVH file; with --out-dir, any "
                        "number of BVH files or AMC motions")
    parser.add_argument("--motion", metavar="IN.amc", help="AMC clip (default: the rest pose)")
    add_batch_arguments(parser, "the file to write: .bvh (from an ASF), .glb or .gltf")
    parser.add_argument("--fps", type=positive_float, metavar="F",
                        help="frames per second (default: the AMC's, 120 when it says none)")
    parser.add_argument("--units", choices=("file", *UNITS_PER_METRE), default=None,
                        help="BVH output: lengths in the ASF's units (default), metres or "
                        "centimetres (glTF is always in metres when the unit is known)")
    parser.add_argument("--decimals", type=int, default=BVH_DECIMALS, metavar="N",
                        help=f"BVH output: digits after the point, {BVH_DECIMALS}..15 "
                        f"(default {BVH_DECIMALS})")
    parser.add_argument("--up", choices=("y", "z"), default=None,
                        help="glTF output: the input's up axis (default: measured from the "
                        "motion, see kinematics/figure.py)")
    add_bvh_positions_option(parser)


@dataclass(frozen=True)
class ConvertOptions:
    """What `convert_file` does to each file (the command line's options).

    Attributes:
        fps: frames per second, or None for the file's.
        units: BVH output's lengths: "file", "m" or "cm".
        decimals: BVH output's digits after the point.
        bvh_positions: how BVH inputs' position channels are read ("add", "replace", "auto").
        up: glTF output: the input's up axis ("y", "z"), or None to measure it.
    """

    fps: float | None = None
    units: str = "file"
    decimals: int = BVH_DECIMALS
    bvh_positions: str = "auto"
    up: str | None = None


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


def _motion_of(loaded: Loaded, fps: float | None) -> Motion:
    """The clip to write: the file's motion (its frame rate or `fps`), or one rest frame."""
    motion = loaded.motion
    if motion is None or motion.n_frames == 0:
        rest = Pose.rest(loaded.skeleton).values
        motion = Motion(loaded.skeleton, rest[None, :], np.array([1]))
    if fps is not None:
        motion = Motion(motion.skeleton, motion.frames, motion.frame_numbers, 1.0 / fps)
    return motion


def _to_bvh(loaded: Loaded, motion: Motion, out: Path, options: ConvertOptions,
            protect: tuple[Path, ...]) -> dict:
    if loaded.skeleton.source_format != "asf":
        raise UsageError(f"convert writes BVH from an ASF skeleton (with --motion IN.amc); "
                         f"{loaded.path} is already BVH (write it as .glb or .gltf)")
    scale = length_scale(loaded.skeleton, options.units)
    frame_time = None if options.fps is None else 1.0 / options.fps
    bvh = export_bvh(out, motion, scale, frame_time, protect=protect, decimals=options.decimals)
    back = read_bvh(out)
    return {"format": "bvh", "joints": loaded.skeleton.n_bones,
            "end_sites": len(bvh.skeleton.metadata["bvh_end_sites"]),  # type: ignore[arg-type]
            "frames": bvh.n_frames, "fps": 1.0 / bvh.frame_time_s, "units": options.units,
            "max_difference": max_fk_difference(motion, back.motion, scale)}


def _to_gltf(loaded: Loaded, motion: Motion, out: Path, options: ConvertOptions,
             protect: tuple[Path, ...]) -> dict:
    metres = gltf_metres_per_unit(loaded.skeleton, motion.frames)
    up = figure_up_axis(motion, options.up)
    written = write_gltf(out, motion, up_axis=up, metres_per_unit=metres, protect=protect,
                         animate=loaded.motion is not None)
    return {"format": out.suffix.lower()[1:], "source_format": loaded.skeleton.source_format,
            "joints": written.n_joints,
            "frames": written.n_frames, "fps": written.fps,
            "units": "file units" if metres is None else "metres", "metres_per_unit": metres,
            "up": "xyz"[up], "rotation_channels": written.n_rotation_channels,
            "translation_channels": written.n_translation_channels}


def convert_file(job: FileJob, options: ConvertOptions) -> dict:
    """Convert one file (the per-file work of `convert`, plain and picklable); its report.

    Raises:
        IKViewerError: unreadable input, a refused output (see `run`).
    """
    suffix = job.out.suffix.lower()
    if suffix not in (".bvh", *GLTF_EXTENSIONS):
        raise UsageError(f"--out must name a .bvh, .glb or .gltf file, got {job.out}")
    if suffix == ".bvh" and not BVH_DECIMALS <= options.decimals <= 15:
        raise UsageError(f"--decimals must be {BVH_DECIMALS}..15, got {options.decimals}")
    skeleton, motion_path = check_job(job)
    protect = tuple(p for p in (skeleton, motion_path) if p is not None)
    check_destination(job.out, protect)
    loaded = load(skeleton, motion_path, bvh_positions=options.bvh_positions)
    motion = _motion_of(loaded, options.fps)
    if suffix == ".bvh":
        return _to_bvh(loaded, motion, job.out, options, protect)
    if options.units not in ("file",):
        raise UsageError("--units is for BVH output: glTF is in metres when the file's unit "
                         "is known, else in the file's units")
    return _to_gltf(loaded, motion, job.out, options, protect)


def _summary(report: dict, out: str) -> str:
    """The one line a single conversion prints."""
    frames = report["frames"]
    plural = "s" if frames != 1 else ""
    if report["format"] == "bvh":
        unit = {"file": "file units", "m": "metres", "cm": "centimetres"}[report["units"]]
        return (f"wrote {out}: {report['joints']} joints and {report['end_sites']} End Sites, "
                f"{frames} frame{plural} at {report['fps']:.6g} fps, lengths in {unit}; read "
                f"back, every joint within {report['max_difference']:.2g} {unit} of the "
                "ASF/AMC forward kinematics")
    per = report["metres_per_unit"]
    guessed = {1.0: " (a BVH in metres, from its height)",
               0.01: " (a BVH in centimetres, from its height)",
               0.001: " (a BVH in millimetres, from its height)"}
    units = ("file units (the file does not say its length unit)" if per is None else
             "metres" + (guessed.get(per, "") if report["source_format"] == "bvh" else ""))
    animation = (f"{frames} frame{plural} at {report['fps']:.6g} fps "
                 f"({report['rotation_channels']} rotation and "
                 f"{report['translation_channels']} translation channels)"
                 if frames else "rest pose, no animation")
    turned = "y-up" if report["up"] == "y" else f"{report['up']}-up turned to glTF's y-up"
    return f"wrote {out}: {report['joints']} joints, {animation}, lengths in {units}, {turned}"


def run(args: argparse.Namespace) -> int:
    """Convert one file (print one line) or, with --out-dir, many (JSON lines)."""
    check_single(args, args.inputs)
    options = ConvertOptions(fps=args.fps, units=args.units or "file", decimals=args.decimals,
                             bvh_positions=args.bvh_positions, up=args.up)
    if args.out_dir is not None:
        if args.motion is not None:
            raise UsageError("--motion names one AMC; with --out-dir give the AMC files as "
                             "inputs (and --skeleton FILE.asf)")
        suffix = (args.out_format or "glb").lower().lstrip(".")
        if suffix not in ("bvh", "glb", "gltf"):
            raise UsageError(f"--format: convert writes bvh, glb or gltf, got {args.out_format}")
        jobs = plan_jobs(args.inputs, args.out_dir, suffix, args.skeleton)
        return run_batch(convert_file, jobs, options, args.jobs, args.force)
    source = Path(args.inputs[0])
    if source.suffix.lower() not in (".asf", ".bvh"):
        raise UsageError(f"convert reads an ASF skeleton (with --motion IN.amc) or a BVH "
                         f"file; got {source}")
    motion = None if args.motion is None else Path(args.motion)
    job = FileJob(source, source, motion, Path(args.out))
    report = convert_file(job, options)
    print_line(_summary(report, args.out))
    return 0
