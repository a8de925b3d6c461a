"""What ikviewer made of a file: the facts behind ``ikviewer info`` and the viewer's File
section (format, joints and End Sites, frames and rate, BVH position convention and its
evidence, up axis, figure height in file units and metres, joint limits, bone-name family and
humanoid roles, what was assumed, and warnings).

`file_report` computes them once from a `Loaded` file; `FileReport.to_json` is the JSON of
``info --json`` and `FileReport.lines` its text. Nothing here is a guess without saying so:
each assumption is listed in `assumed`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ikviewer.formats import Loaded
from ikviewer.kinematics.figure import Figure, measure_figure
from ikviewer.model.bone_names import NameFamily
from ikviewer.model.humanoid import Humanoid, humanoid_of
from ikviewer.model.skeleton import Skeleton

AMC_FRAME_RATE_HZ = 120.0  # AMC files carry no rate; CMU captured at 120 Hz
# Units a standing human's height is plainly written in: (name, metres per unit). A height is
# read in the unit that makes the person between 1.0 and 2.4 m, nearest 1.7 m.
UNIT_GUESSES = (("metres", 1.0), ("centimetres", 0.01), ("millimetres", 0.001),
                ("inches", 0.0254), ("CMU BVH units (1/0.45 inch)", 0.0254 / 0.45))
HUMAN_HEIGHT_M = (1.0, 2.4)
TYPICAL_HEIGHT_M = 1.7
# The unit a naming family's files are written in, taken first when it makes the figure
# 0.5-2.5 m tall (a kneeling or crouching clip included).
FAMILY_UNITS = {NameFamily.SECOND_LIFE: "inches", NameFamily.LTHIGH: "inches",
                NameFamily.CMU_BVH: "CMU BVH units (1/0.45 inch)",
                NameFamily.LAFAN1: "centimetres", NameFamily.BANDAI_NAMCO: "centimetres",
                NameFamily.MIXAMO: "centimetres"}
FAMILY_HEIGHT_M = (0.5, 2.5)


class Metres(NamedTuple):
    """The figure's height in metres and where the scale came from.

    Attributes:
        height_m: the height in metres, or None when no scale is known or plain.
        metres_per_unit: the scale used, or None.
        source: "file" (ASF ``:units length``), "guess" (from the height) or "none".
        how: one sentence, e.g. "guess: centimetres (a 161.2-unit person is 1.61 m)".
    """

    height_m: float | None
    metres_per_unit: float | None
    source: str
    how: str


@dataclass(frozen=True)
class FileReport:
    """The facts of one opened file (see `file_report`); every field is JSON-ready."""

    path: str
    format: str
    motion_path: str | None
    joints: int
    end_sites: dict[str, str]
    end_site_rule: str | None
    dofs: int
    frames: int
    frame_rate_hz: float | None
    frame_rate_source: str
    duration_s: float | None
    positions: str | None
    positions_rule: str | None
    positions_evidence: str | None
    figure: Figure
    metres: Metres
    limits: dict[str, int]
    family: str
    roles: dict[str, str]
    missing: tuple[str, ...]
    assumed: tuple[str, ...] = ()
    warnings: tuple[str, ...] = field(default_factory=tuple)

    def to_json(self) -> dict[str, object]:
        """The ``info --json`` object (keys documented in the README, "ikviewer info")."""
        return {
            "file": self.path,
            "format": self.format,
            "motion": self.motion_path,
            "joints": self.joints,
            "end_sites": self.end_sites,
            "end_site_rule": self.end_site_rule,
            "dofs": self.dofs,
            "frames": self.frames,
            "frame_rate_hz": self.frame_rate_hz,
            "frame_rate_source": self.frame_rate_source,
            "duration_s": self.duration_s,
            "positions": None if self.positions is None else {
                "convention": self.positions, "rule": self.positions_rule,
                "evidence": self.positions_evidence},
            "up_axis": self.figure.up_axis,
            "up_axis_source": self.figure.source,
            "up_axis_evidence": self.figure.evidence,
            "height_units": _rounded(self.figure.height_units),
            "floor_units": _rounded(self.figure.floor),
            "height_m": None if self.metres.height_m is None else _rounded(self.metres.height_m),
            "metres_per_unit": self.metres.metres_per_unit,
            "metres_source": self.metres.source,
            "metres_how": self.metres.how,
            "limits": self.limits,
            "family": self.family,
            "roles": self.roles,
            "missing_roles": list(self.missing),
            "assumed": list(self.assumed),
            "warnings": list(self.warnings),
        }

    def lines(self) -> list[str]:
        """The readable ``info`` text, one fact per line."""
        out = [f"file: {self.path}" + (f" (motion {self.motion_path})" if self.motion_path
                                       else ""),
               f"format: {self.format}",
               f"joints: {self.joints}, {self.dofs} DOFs"]
        if self.end_sites:
            shown = ", ".join(f"{name} ({joint})" for name, joint in self.end_sites.items())
            out.append(f"End Sites: {len(self.end_sites)} -> {shown}")
            out.append(f"  named: {self.end_site_rule}")
        rate = "" if self.frame_rate_hz is None else \
            f" at {self.frame_rate_hz:.4g} fps ({self.frame_rate_source})"
        duration = "" if self.duration_s is None else f", {self.duration_s:.4g} s"
        out.append(f"frames: {self.frames}{rate}{duration}")
        if self.positions is not None:
            out.append(f"BVH positions: {self.positions} ({self.positions_rule}): "
                       f"{self.positions_evidence}")
        out.append(f"up axis: {self.figure.up_axis} ({self.figure.source}: "
                   f"{self.figure.evidence})")
        metres = "" if self.metres.height_m is None else f" = {self.metres.height_m:.3g} m"
        out.append(f"figure height: {self.figure.height_units:.4g} file units{metres} "
                   f"(floor at {self.figure.floor:.4g}); metres: {self.metres.how}")
        if self.limits["dofs"]:
            out.append(f"joint limits: {self.limits['dofs']} DOFs on {self.limits['bones']} "
                       f"bones")
        else:
            out.append("joint limits: none in the file")
        out.append(f"bone names: {self.family}")
        if self.roles:
            shown = ", ".join(f"{role}={bone}" for role, bone in self.roles.items())
            out.append(f"humanoid roles: {shown}")
        if self.missing:
            out.append(f"not found: {', '.join(self.missing)}")
        out.extend(f"assumed: {text}" for text in self.assumed)
        out.extend(f"warning: {text}" for text in self.warnings)
        return out


def _rounded(value: float) -> float:
    return float(f"{value:.6g}")


def metres_of(skeleton: Skeleton, height_units: float, humanoid: bool = True,
              family: NameFamily = NameFamily.OTHER) -> Metres:
    """The height in metres: from the file's units when it says (ASF), else for a humanoid a
    guess: the unit its naming family writes (`FAMILY_UNITS`) when that gives a 0.5-2.5 m
    figure, else the plain unit of its height (`UNIT_GUESSES`), else none."""
    scale = skeleton.units.metres_per_unit
    if scale is not None:
        return Metres(height_units * scale, scale, "file",
                      f"from the file (:units length {skeleton.units.length:g}: "
                      f"{scale:.6g} m per unit)")
    if not (height_units > 0 and math.isfinite(height_units)):
        return Metres(None, None, "none", "no height to guess a unit from")
    if not humanoid:
        return Metres(None, None, "none", "no guess: not a humanoid, so its height says "
                      "nothing of the unit")
    per_unit = dict(UNIT_GUESSES)
    if family in FAMILY_UNITS:
        name = FAMILY_UNITS[family]
        metres = height_units * per_unit[name]
        if FAMILY_HEIGHT_M[0] <= metres <= FAMILY_HEIGHT_M[1]:
            return Metres(metres, per_unit[name], "guess",
                          f"guess: {name}, as {family.value} files are written (a "
                          f"{height_units:.4g}-unit figure is {metres:.3g} m)")
    low, high = HUMAN_HEIGHT_M
    fits = [(abs(math.log(height_units * per / TYPICAL_HEIGHT_M)), name, per)
            for name, per in UNIT_GUESSES if low <= height_units * per <= high]
    if not fits:
        return Metres(None, None, "none",
                      f"no plain guess: a {height_units:.4g}-unit person is not {low:g}-"
                      f"{high:g} m tall in metres, centimetres, millimetres, inches or CMU "
                      f"units")
    _, name, per = min(fits)
    return Metres(height_units * per, per, "guess",
                  f"guess: {name} (a {height_units:.4g}-unit person is "
                  f"{height_units * per:.3g} m)")


def _end_sites(skeleton: Skeleton) -> tuple[dict[str, str], str | None]:
    """{End Site bone: its joint} and the naming rule, for a BVH skeleton."""
    listed = skeleton.metadata.get("bvh_end_sites")
    if skeleton.source_format != "bvh" or not listed:
        return {}, None
    sites = {name: skeleton.bones[skeleton.bone(name).parent].name
             for name in listed}  # type: ignore[union-attr]
    clashes = [name for name, joint in sites.items() if name != f"{joint}_end"]
    rule = "<joint>_end after the joint it ends"
    if clashes:
        rule += (f"; {', '.join(clashes)} took the next free <joint>_endN because the file has "
                 "a joint of the plain name")
    return sites, rule


def _limits(skeleton: Skeleton) -> dict[str, int]:
    limits = skeleton.limits()
    limited = np.isfinite(limits).any(axis=1) if limits.size else np.zeros(0, bool)
    bones = sum(1 for bone in skeleton.bones
                if bool(limited[skeleton.dof_slice(bone.index)].any()))
    return {"dofs": int(limited.sum()), "bones": bones}


def _roles(human: Humanoid) -> dict[str, str]:
    return {role.label(): bone for bone, role in human.roles.items()}


def file_report(loaded: Loaded, up: str | None = None) -> FileReport:
    """The facts of an opened file.

    Args:
        loaded: the file as `ikviewer.formats.load` opened it.
        up: "y" | "z" to give the up axis instead of measuring it.

    Returns:
        The `FileReport` (figure measured from the motion's frames, else the rest pose).
    """
    skeleton, motion = loaded.skeleton, loaded.motion
    is_bvh = skeleton.source_format == "bvh"
    end_sites, rule = _end_sites(skeleton)
    frames = 0 if motion is None else int(motion.n_frames)
    assumed: list[str] = []
    warnings = [loaded.warning] if loaded.warning else []
    if is_bvh:
        rate: float | None = 1.0 / motion.frame_time_s if motion and motion.frame_time_s else None
        rate_source = "the file's Frame Time"
        fmt = "BVH"
    else:
        fmt = "ASF/AMC" if motion is not None else "ASF"
        rate = AMC_FRAME_RATE_HZ if motion is not None else None
        rate_source = "assumed: AMC files carry no rate, CMU's is 120" if motion else "no motion"
        if motion is not None and not math.isclose(1.0 / motion.frame_time_s,
                                                    AMC_FRAME_RATE_HZ, rel_tol=1e-9):
            # (only :SAMPLES-PER-SECOND gives an AMC another rate; it said 120 regardless)
            rate, rate_source = 1.0 / motion.frame_time_s, "the AMC's :SAMPLES-PER-SECOND"
        elif motion is not None:
            assumed.append(f"frame rate {AMC_FRAME_RATE_HZ:g} fps (an AMC file has no rate)")
    values = motion.frames if frames else None
    figure = measure_figure(skeleton, values, up)
    if figure.source == "rest pose":
        assumed.append("no motion: the rest pose was measured for the up axis and height")
    if "assumed" in figure.evidence:
        assumed.append(f"up axis {figure.up_axis}: neither the extents nor the floor decide")
    human = humanoid_of(skeleton)
    metres = metres_of(skeleton, figure.height_units, human.is_humanoid, human.family)
    if metres.source == "guess":
        assumed.append(f"metres: {metres.how}")
    meta = skeleton.metadata
    return FileReport(
        path=str(loaded.path), format=fmt,
        motion_path=None if loaded.motion_path is None else str(loaded.motion_path),
        joints=skeleton.n_bones - len(end_sites), end_sites=end_sites, end_site_rule=rule,
        dofs=skeleton.n_dofs, frames=frames, frame_rate_hz=rate, frame_rate_source=rate_source,
        duration_s=None if rate is None or not frames else frames / rate,
        positions=str(meta["bvh_positions"]) if is_bvh else None,
        positions_rule=str(meta.get("bvh_positions_rule", "")) if is_bvh else None,
        positions_evidence=str(meta.get("bvh_positions_evidence", "")) if is_bvh else None,
        figure=figure, metres=metres, limits=_limits(skeleton), family=human.family.value,
        roles=_roles(human), missing=human.missing, assumed=tuple(assumed),
        warnings=tuple(warnings))
