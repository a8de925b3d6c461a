"""Readable text for `fk` and `solve` without ``--json`` (the JSON is the scripting format)."""

from __future__ import annotations

from collections.abc import Sequence

from ikviewer.formats import Loaded
from ikviewer.kinematics.fk import FKResult


def _point(xyz: Sequence[float]) -> str:
    return "(" + ", ".join(f"{v:.4f}" for v in xyz) + ")"


def describe_file(loaded: Loaded, frame: int | None) -> str:
    """One line: the file, its kind, size, frame and (BVH) position convention."""
    skeleton = loaded.skeleton
    name = loaded.path.name
    if skeleton.source_format == "bvh":
        rows = loaded.motion.n_frames if loaded.motion is not None else 0
        positions = skeleton.metadata.get("bvh_positions", "add")
        return (f"{name} (BVH, {skeleton.n_bones} joints and End Sites, positions {positions}),"
                f" row {1 if frame is None else frame} of {rows}")
    text = f"{name} (ASF, {skeleton.n_bones} bones)"
    if loaded.motion_path is None:
        return text + ", rest pose"
    shown = frame if frame is not None else (
        int(loaded.motion.frame_numbers[0]) if loaded.motion is not None else None)
    return text + f", frame {shown} of {loaded.motion_path.name}"


def length_unit(loaded: Loaded) -> str:
    """"file units", with metres per unit when the file says."""
    metres = loaded.skeleton.units.metres_per_unit
    return "file units" if metres is None else f"file units (1 unit = {metres:.4g} m)"


def fk_summary(loaded: Loaded, frame: int | None, fk: FKResult) -> str:
    """The `fk` table: every bone's tip (ASF) or joint origin (BVH), 4 decimals."""
    skeleton = loaded.skeleton
    bvh = skeleton.source_format == "bvh"
    points = fk.start_world if bvh else fk.end_world
    width = max(len(b.name) for b in skeleton.bones)
    lines = [f"{describe_file(loaded, frame)}",
             f"{'joint' if bvh else 'bone end'} world positions in {length_unit(loaded)}:"]
    lines += [f"  {b.name:<{width}}  {_point(points[b.index])}" for b in skeleton.bones]
    lines.append("(--json prints them at full precision"
                 + ("" if bvh else ", with each bone's start") + ")")
    return "\n".join(lines)


def solve_summary(loaded: Loaded, frame: int | None, records: list[dict],
                  saved: str | None = None) -> str:
    """A few lines per target of `ikviewer solve`: reached or not, distance, iterations."""
    lines = [describe_file(loaded, frame)]
    for k, record in enumerate(records, 1):
        chain = record["chain"]
        head = f"target {k}: " if len(records) > 1 else ""
        verdict = "reached" if record["reached"] else "NOT reached"
        lines.append(
            f"{head}{verdict}: {chain[0]} -> {chain[-1]} ({len(chain)} bones), distance "
            f"{record['distance']:.3g} file units, {record['iterations']} "
            f"iterations, {1000 * record['seconds']:.2f} ms"
        )
        lines.append(f"  target {_point(record['target'])}, end {_point(record['end_position'])}")
    if saved is not None:
        lines.append(f"saved {len(records)} frame{'s' if len(records) > 1 else ''} to {saved}")
    lines.append("(--json prints the solved pose)")
    return "\n".join(lines)
