"""`ikviewer retarget`: a clip's motion on another character's skeleton (`ikviewer.edit.retarget`).

``ikviewer retarget SOURCE [--motion SOURCE.amc] --to TARGET [--map MAP.json]
[--save-map MAP.json] --out OUT.bvh|OUT.amc|OUT.glb [--plants auto|none] [--solver NAME]
[--engine auto|compiled|numpy] [--json]``

SOURCE is a clip (ASF with ``--motion``, or BVH); TARGET a skeleton file (ASF, or a BVH whose
hierarchy and OFFSETs are the character: its motion is ignored). The output is every frame of
SOURCE's motion on TARGET's skeleton at SOURCE's frame rate: ``.bvh`` (a BVH or ASF target),
``.amc`` (an ASF target), ``.glb``/``.gltf`` (glTF, `ikviewer.formats.gltf`). ``--json``
prints one line::

    {"source", "target", "out", "frames", "fps", "families": {"source", "target"},
     "map": {target: source}, "unmapped": [...], "coverage", "shared_roles": [...],
     "angle_mean_deg", "angle_p95_deg", "skate_source", "skate_output", "planted_share",
     "plants", "limit_breaks", "scale", "seconds", "notes": [...]}

With ``--out-dir DIR`` instead of ``--out``: any number of BVH or AMC sources onto one TARGET
(``--format bvh|amc|glb|gltf``, default the target's own type; see
`ikviewer.commands._batch`); `retarget_file` is the per-file work. Exit 0, 2 for bad input.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

from ikviewer.commands._batch import (
    FileJob,
    add_batch_arguments,
    check_job,
    check_single,
    plan_jobs,
    run_batch,
)
from ikviewer.commands._options import add_bvh_positions_option
from ikviewer.edit.retarget import RetargetParams, auto_map, read_map, retarget, write_map
from ikviewer.edit.retarget.transfer import rest_values
from ikviewer.errors import UsageError
from ikviewer.fileio import check_destination, print_line
from ikviewer.formats import load
from ikviewer.formats.clips import Clip
from ikviewer.formats.gltf import GLTF_EXTENSIONS, gltf_metres_per_unit, write_gltf
from ikviewer.kinematics.figure import measure_figure
from ikviewer.model.humanoid import humanoid_of

ENGINES = ("auto", "compiled", "numpy")


def add_parser(sub: argparse._SubParsersAction, solver_names: tuple[str, ...]) -> None:
    """The ``retarget`` subcommand's arguments."""
    parser = sub.add_parser("retarget", help="put a clip's motion on another skeleton")
    parser.add_argument("inputs", nargs="+", metavar="SOURCE",
                        help="the clip: ASF (with --motion) or BVH; with --out-dir, any number "
                        "of BVH files or AMC motions")
    parser.add_argument("--motion", metavar="SOURCE.amc", help="the AMC motion of an ASF")
    parser.add_argument("--to", required=True, metavar="TARGET",
                        help="the character: ASF, or BVH (its hierarchy and OFFSETs; its motion "
                        "is ignored)")
    parser.add_argument("--map", metavar="MAP.json", help="the bone map to use (default: by "
                        "humanoid roles from the names)")
    parser.add_argument("--save-map", metavar="MAP.json", help="write the bone map used")
    add_batch_arguments(parser, "OUT.bvh, OUT.amc (ASF target) or OUT.glb/.gltf")
    parser.add_argument("--plants", choices=("auto", "none"), default="auto",
                        help="auto: plant the target's feet on the source's contacts (default)")
    parser.add_argument("--solver", choices=solver_names, help="IK method (default: dls)")
    parser.add_argument("--engine", choices=ENGINES, default="auto",
                        help="IK engine for the plants: compiled (numba), numpy, or auto (the "
                        "process default)")
    parser.add_argument("--json", action="store_true", help="print JSON (else a summary)")
    add_bvh_positions_option(parser)


@dataclass(frozen=True)
class RetargetOptions:
    """What `retarget_file` does to each clip.

    Attributes:
        target: the target skeleton file.
        map_path: a bone map JSON file, or None for the automatic map.
        save_map: where to write the map used, or None.
        plants: plant the feet on the source's contacts.
        solver: IK method.
        engine: "auto", "compiled" or "numpy".
        bvh_positions: how BVH sources' position channels are read.
    """

    target: str
    map_path: str | None = None
    save_map: str | None = None
    plants: bool = True
    solver: str = "dls"
    engine: str = "auto"
    bvh_positions: str = "auto"


def _engine(name: str) -> None:
    from ikviewer.ik import compiled

    if name == "numpy":
        compiled.enable(False)
    elif name == "compiled" and not compiled.enable(True):
        raise UsageError(f"--engine compiled: the compiled engine is unavailable "
                         f"({compiled.status()})")


def _save(clip: Clip, out: Path, target_kind: str, up_index: int,
          protect: tuple[Path, ...]) -> None:
    suffix = out.suffix.lower()
    if suffix in GLTF_EXTENSIONS:
        write_gltf(out, clip.motion(), up_axis=up_index,
                   metres_per_unit=gltf_metres_per_unit(clip.skeleton, clip.values),
                   protect=protect)
        return
    wants = (".amc", ".bvh") if target_kind == "asf" else (".bvh",)
    if suffix not in wants:
        raise UsageError(f"--out: a retarget onto this {target_kind.upper()} target is saved as "
                         f"{', '.join(wants)}, .glb or .gltf; got {out}")
    clip.save(out, protect=protect)


def retarget_file(job: FileJob, options: RetargetOptions) -> dict:
    """Retarget one clip and save it (the per-file work of `retarget`); its JSON report."""
    skeleton_path, motion_path = check_job(job)
    protect = tuple(Path(p) for p in (skeleton_path, motion_path, options.target,
                                      options.map_path) if p is not None)
    check_destination(job.out, protect)
    if options.save_map is not None:
        check_destination(options.save_map, protect + (job.out,))
    if job.out.suffix.lower() not in (".bvh", ".amc", *GLTF_EXTENSIONS):
        raise UsageError(f"--out must name a .bvh, .amc, .glb or .gltf file, got {job.out}")
    _engine(options.engine)
    source = Clip.open(skeleton_path, motion_path, bvh_positions=options.bvh_positions)
    target_loaded = load(options.target)
    target = target_loaded.skeleton
    bone_map = (read_map(options.map_path, source.skeleton, target)
                if options.map_path is not None else auto_map(source.skeleton, target))
    if not bone_map.pairs:
        raise UsageError(f"no bone of {options.target} maps onto {job.input}: give --map")
    done = retarget(source, target, bone_map,
                    RetargetParams(plants=options.plants, method=options.solver))
    up = measure_figure(target, rest_values(target)[None]).up_index
    _save(done.clip, job.out, target.source_format, up, protect)
    if options.save_map is not None:
        write_map(options.save_map, bone_map, protect + (job.out,))
    return {
        "source": str(job.input), "target": str(options.target), "out": str(job.out),
        "frames": done.clip.n_frames, "fps": 1.0 / done.clip.frame_time_s,
        "families": {"source": humanoid_of(source.skeleton).family.value,
                     "target": humanoid_of(target).family.value},
        "map": dict(bone_map.pairs), "unmapped": list(bone_map.unmapped),
        "coverage": bone_map.coverage, "shared_roles": list(bone_map.shared_roles),
        "angle_mean_deg": done.angle_mean_deg, "angle_p95_deg": done.angle_p95_deg,
        "skate_source": done.skate_source, "skate_output": done.skate_output,
        "planted_share": done.planted_share, "plants": len(done.plants),
        "limit_breaks": done.limit_breaks, "scale": done.scale, "seconds": done.seconds,
        "notes": list(done.notes),
    }


def _summary(report: dict) -> str:
    planted = ("no contacts" if report["planted_share"] is None
               else f"{100 * report['planted_share']:.1f}% of the source's contact frames")
    lines = [
        f"wrote {report['out']}: {report['frames']} frames at {report['fps']:.6g} fps, "
        f"{report['families']['source']} -> {report['families']['target']}",
        f"  map: {len(report['map'])} bones, {100 * report['coverage']:.0f}% of the "
        f"{len(report['shared_roles'])} shared roles; unmapped: "
        f"{', '.join(report['unmapped']) or 'none'}",
        f"  limb directions: mean {report['angle_mean_deg']:.2f} deg, p95 "
        f"{report['angle_p95_deg']:.2f} deg",
        f"  foot skate: source {100 * report['skate_source']:.1f}%, output "
        f"{100 * report['skate_output']:.1f}% of frames; {report['plants']} plants, feet still "
        f"on {planted}",
        f"  joint limits broken: {report['limit_breaks']}; root path x {report['scale']:.4g}; "
        f"{report['seconds']:.2f} s",
    ]
    lines += [f"  note: {note}" for note in report["notes"]]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Retarget one clip (a summary or one JSON line) or, with --out-dir, many."""
    check_single(args, args.inputs)
    options = RetargetOptions(target=args.to, map_path=args.map, save_map=args.save_map,
                              plants=args.plants == "auto", solver=args.solver or "dls",
                              engine=args.engine, bvh_positions=args.bvh_positions)
    if args.out_dir is not None:
        if args.motion is not None or args.save_map is not None:
            raise UsageError("with --out-dir give the AMC files as inputs (and --skeleton "
                             "FILE.asf); --save-map goes with a single --out")
        target_kind = Path(args.to).suffix.lower().lstrip(".")
        suffix = (args.out_format or target_kind).lower().lstrip(".")
        if suffix not in ("bvh", "amc", "glb", "gltf"):
            raise UsageError(f"--format: retarget writes bvh, amc, glb or gltf, got {suffix}")
        jobs = plan_jobs(args.inputs, args.out_dir, suffix, args.skeleton)
        return run_batch(retarget_file, jobs, options, args.jobs, args.force)
    source = Path(args.inputs[0])
    if source.suffix.lower() not in (".asf", ".bvh"):
        raise UsageError(f"SOURCE must be an ASF (with --motion) or a BVH file; got {source}")
    motion = None if args.motion is None else Path(args.motion)
    report = retarget_file(FileJob(source, source, motion, Path(args.out)), options)
    print_line(json.dumps(report, allow_nan=False) if args.json else _summary(report))
    return 0
