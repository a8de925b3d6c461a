"""Test characters for the retarget tests: one humanoid body written as BVH with the bone names,
spine length, units, proportions and rest pose of a naming family (not a test module).

The body is a table of joint positions in metres (T-pose, Y-up, facing +Z, left at +X);
each family renames it, drops or keeps spine bones, scales it, poses its rest (T-pose, A-pose
with the arms 45 degrees down, or the whole body lying along +X as LaFAN1's rest does) and
writes OFFSETs, CHANNELS (6 on the root, 3 elsewhere, Z X Y) and one frame of zeros.
`truth` gives each family's ground-truth role of every named bone.
"""

from __future__ import annotations

import numpy as np

# joint: (parent, position in metres), parents first. spine0..2 are dropped by some families.
BODY = {
    "hips": (None, (0.0, 0.95, 0.0)),
    "l_upper_leg": ("hips", (0.09, 0.91, 0.0)),
    "l_lower_leg": ("l_upper_leg", (0.09, 0.50, 0.01)),
    "l_foot": ("l_lower_leg", (0.09, 0.08, 0.0)),
    "l_toes": ("l_foot", (0.09, 0.015, 0.13)),
    "r_upper_leg": ("hips", (-0.09, 0.91, 0.0)),
    "r_lower_leg": ("r_upper_leg", (-0.09, 0.50, 0.01)),
    "r_foot": ("r_lower_leg", (-0.09, 0.08, 0.0)),
    "r_toes": ("r_foot", (-0.09, 0.015, 0.13)),
    "spine0": ("hips", (0.0, 1.04, -0.01)),
    "spine1": ("spine0", (0.0, 1.16, -0.01)),
    "spine2": ("spine1", (0.0, 1.29, 0.0)),
    "neck": ("spine2", (0.0, 1.49, 0.0)),
    "head": ("neck", (0.0, 1.59, 0.02)),
    "l_shoulder": ("spine2", (0.03, 1.44, 0.0)),
    "l_upper_arm": ("l_shoulder", (0.17, 1.45, 0.0)),
    "l_forearm": ("l_upper_arm", (0.45, 1.45, 0.0)),
    "l_hand": ("l_forearm", (0.70, 1.45, 0.0)),
    "l_thumb": ("l_hand", (0.74, 1.44, 0.04)),
    "r_shoulder": ("spine2", (-0.03, 1.44, 0.0)),
    "r_upper_arm": ("r_shoulder", (-0.17, 1.45, 0.0)),
    "r_forearm": ("r_upper_arm", (-0.45, 1.45, 0.0)),
    "r_hand": ("r_forearm", (-0.70, 1.45, 0.0)),
    "r_thumb": ("r_hand", (-0.74, 1.44, 0.04)),
}
END_SITES = {"head": (0.0, 0.18, 0.0), "l_hand": (0.10, 0.0, 0.0),
             "r_hand": (-0.10, 0.0, 0.0), "l_toes": (0.0, 0.0, 0.07),
             "r_toes": (0.0, 0.0, 0.07), "l_thumb": (0.04, 0.0, 0.02),
             "r_thumb": (-0.04, 0.0, 0.02)}

_SIDES = {"l": ("Left", "L", "l"), "r": ("Right", "R", "r")}

FAMILIES = {
    # name maker per body joint (None: the family has no such bone), units per metre,
    # rest pose, leg scale (proportions differ from the source's)
    "mixamo": dict(names={
        "hips": "mixamorig:Hips", "spine0": "mixamorig:Spine", "spine1": "mixamorig:Spine1",
        "spine2": "mixamorig:Spine2", "neck": "mixamorig:Neck", "head": "mixamorig:Head",
        "shoulder": "mixamorig:{S}Shoulder", "upper_arm": "mixamorig:{S}Arm",
        "forearm": "mixamorig:{S}ForeArm", "hand": "mixamorig:{S}Hand",
        "thumb": "mixamorig:{S}HandThumb1", "upper_leg": "mixamorig:{S}UpLeg",
        "lower_leg": "mixamorig:{S}Leg", "foot": "mixamorig:{S}Foot",
        "toes": "mixamorig:{S}ToeBase"}, units=100.0, rest="a", legs=1.08),
    "lafan1": dict(names={
        "hips": "Hips", "spine0": "Spine", "spine1": "Spine1", "spine2": "Spine2",
        "neck": "Neck", "head": "Head", "shoulder": "{S}Shoulder", "upper_arm": "{S}Arm",
        "forearm": "{S}ForeArm", "hand": "{S}Hand", "thumb": None, "upper_leg": "{S}UpLeg",
        "lower_leg": "{S}Leg", "foot": "{S}Foot", "toes": "{S}Toe"},
        units=100.0, rest="x", legs=0.95),
    "bandai": dict(names={
        "root": "joint_Root", "hips": "Hips", "spine0": "Spine", "spine1": None,
        "spine2": "Chest", "neck": "Neck", "head": "Head", "shoulder": "Shoulder_{s}",
        "upper_arm": "UpperArm_{s}", "forearm": "LowerArm_{s}", "hand": "Hand_{s}",
        "thumb": None, "upper_leg": "UpperLeg_{s}", "lower_leg": "LowerLeg_{s}",
        "foot": "Foot_{s}", "toes": "Toes_{s}"}, units=100.0, rest="t", legs=1.0),
}


def _name(family: dict, joint: str) -> str | None:
    table = family["names"]
    if joint[:2] in ("l_", "r_"):
        pattern = table[joint[2:]]
        if pattern is None:
            return None
        word, letter, _ = _SIDES[joint[0]]
        return pattern.format(S=word, s=letter)
    return table.get(joint)


def truth(family_name: str) -> dict[str, str]:
    """{bone name: body joint} of a generated family ("l_forearm", "spine1", ...)."""
    family = FAMILIES[family_name]
    return {name: joint for joint in BODY if (name := _name(family, joint)) is not None}


def _posed(family: dict) -> dict[str, np.ndarray]:
    """Joint positions (metres) after the family's proportions and rest pose."""
    points = {joint: np.array(p, dtype=float) for joint, (_, p) in BODY.items()}
    legs = family["legs"]
    hips_y = points["hips"][1]
    for joint in points:  # longer or shorter legs: stretch everything below the hips
        if points[joint][1] < hips_y:
            points[joint][1] = hips_y - legs * (hips_y - points[joint][1])
    lift = (legs - 1.0) * hips_y
    for joint in points:
        points[joint][1] += lift
    if family["rest"] == "a":  # arms 45 degrees down about each shoulder
        for side, sign in (("l", -1.0), ("r", 1.0)):
            pivot = points[f"{side}_upper_arm"].copy()
            c, s = np.cos(sign * np.pi / 4), np.sin(sign * np.pi / 4)
            turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            for joint in (f"{side}_forearm", f"{side}_hand", f"{side}_thumb"):
                points[joint] = pivot + turn @ (points[joint] - pivot)
    return points


# +90 degrees about x: a Y-up world's (x, y, z) becomes (x, -z, y), so up is +z.
Y_TO_Z = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def humanoid_bvh(family_name: str, z_up: bool = False) -> str:
    """The family's character as BVH text (one frame of zeros); `z_up` stands it along +z."""
    family = FAMILIES[family_name]
    points = _posed(family)
    lying = family["rest"] == "x"
    # (x, y, z) -> (y, -x, z): up along +X for a rest lying as LaFAN1's does
    turn = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]) if lying else np.eye(3)
    if z_up:
        turn = Y_TO_Z @ turn
    scale = family["units"]
    kept = [j for j in BODY if _name(family, j) is not None]

    def kept_parent(joint: str) -> str | None:
        parent = BODY[joint][0]
        while parent is not None and parent not in kept:
            parent = BODY[parent][0]
        return parent

    children = {j: [k for k in kept if kept_parent(k) == j] for j in kept}
    lines = ["HIERARCHY"]
    root_name = family["names"].get("root")
    depth = 0
    if root_name:
        lines += [f"ROOT {root_name}", "{", "\tOFFSET 0.000000 0.000000 0.000000",
                  "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"]
        depth = 1

    def write(joint: str, parent_point: np.ndarray, level: int) -> None:
        pad = "\t" * level
        offset = scale * turn @ (points[joint] - parent_point)
        is_root = level == 0
        lines.append(f"{pad}{'ROOT' if is_root else 'JOINT'} {_name(family, joint)}")
        lines.append(pad + "{")
        lines.append(f"{pad}\tOFFSET " + " ".join(f"{v:.6f}" for v in offset))
        if is_root or (root_name and joint == "hips"):
            lines.append(f"{pad}\tCHANNELS 6 Xposition Yposition Zposition Zrotation "
                         "Xrotation Yrotation")
        else:
            lines.append(f"{pad}\tCHANNELS 3 Zrotation Xrotation Yrotation")
        for child in children[joint]:
            write(child, points[joint], level + 1)
        if not children[joint]:
            end = scale * turn @ np.array(END_SITES.get(joint, (0.0, 0.05, 0.0)))
            lines.extend([f"{pad}\tEnd Site", pad + "\t{",
                          f"{pad}\t\tOFFSET " + " ".join(f"{v:.6f}" for v in end),
                          pad + "\t}"])
        lines.append(pad + "}")

    write("hips", np.zeros(3), depth)
    if root_name:
        lines.append("}")
    n_channels = 6 * (2 if root_name else 1) + 3 * (len(kept) - 1)
    lines += ["MOTION", "Frames: 1", "Frame Time: 0.033333",
              " ".join(["0.000000"] * n_channels)]
    return "\n".join(lines) + "\n"
