"""Bone names: side markers, mirror names and naming families (ikviewer.model.bone_names)."""

from __future__ import annotations

import pytest

from ikviewer.model.bone_names import (
    NameFamily,
    Side,
    mirror_name,
    mirror_names,
    name_family,
    side_of,
    strip_side,
)

SIDED = [
    # (name, side, stripped, mirror)
    ("LeftUpLeg", Side.LEFT, "upleg", "RightUpLeg"),
    ("mixamorig:RightHand", Side.RIGHT, "hand", "mixamorig:LeftHand"),
    ("mHipLeft", Side.LEFT, "mhip", "mHipRight"),
    ("mHandIndex2Right", Side.RIGHT, "mhandindex2", "mHandIndex2Left"),
    ("left_foot", Side.LEFT, "foot", "right_foot"),
    ("LEFT_ARM", Side.LEFT, "arm", "RIGHT_ARM"),
    ("thigh.L", Side.LEFT, "thigh", "thigh.R"),
    ("Shoulder_R", Side.RIGHT, "shoulder", "Shoulder_L"),
    ("calf_l", Side.LEFT, "calf", "calf_r"),
    ("L_Hand", Side.LEFT, "hand", "R_Hand"),
    ("Bip01 R Thigh", Side.RIGHT, "bip01thigh", "Bip01 L Thigh"),
    ("lThigh", Side.LEFT, "thigh", "rThigh"),
    ("rShldr", Side.RIGHT, "shldr", "lShldr"),
    ("LHipJoint", Side.LEFT, "hipjoint", "RHipJoint"),
    ("LThumb", Side.LEFT, "thumb", "RThumb"),
    ("lfemur", Side.LEFT, "femur", "rfemur"),
    ("rhumerus", Side.RIGHT, "humerus", "lhumerus"),
    ("ThighL", Side.LEFT, "thigh", "ThighR"),
]
CENTRE = ["Hips", "root", "RootJoint", "lowerback", "LowerBack", "LOWERBACK", "lowerneck",
          "Spine2", "mixamorig:Spine", "mPelvis", "hip", "abdomen", "joint_Root", "Head",
          "pelvis_lowerback", "Chest", "thorax", "Neck1"]


@pytest.mark.parametrize(("name", "side", "stripped", "mirror"), SIDED)
def test_sided_names(name: str, side: Side, stripped: str, mirror: str) -> None:
    """Every side convention in the wild gives its side, its bare name and its mirror."""
    assert side_of(name) is side
    assert strip_side(name) == stripped
    assert mirror_name(name, [name, mirror, "Hips"]) == mirror


@pytest.mark.parametrize("name", CENTRE)
def test_centre_names(name: str) -> None:
    """Centre bones, including ones starting with l/r/L/R, have no side and no mirror."""
    assert side_of(name) is None
    assert mirror_name(name, [name, "Hips"]) is None


def test_mirror_needs_the_other_bone() -> None:
    """A mirror is given only when the skeleton has it; case may differ."""
    assert mirror_name("LeftArm", ["LeftArm", "Hips"]) is None
    assert mirror_name("LeftArm", ["LeftArm", "rightarm"]) == "rightarm"
    assert mirror_names(["Hips", "lfemur", "rfemur", "ltibia"]) == {"lfemur": "rfemur",
                                                                    "rfemur": "lfemur"}


FAMILIES = [
    (["root", "lhipjoint", "lfemur", "ltibia", "rfemur", "lowerback", "lhumerus"],
     NameFamily.CMU_ASF),
    (["Hips", "LHipJoint", "LeftUpLeg", "LeftLeg", "LowerBack", "Spine", "LThumb"],
     NameFamily.CMU_BVH),
    (["Hips", "LeftHipJoint", "LeftUpLeg", "LowerBack", "Neck1"], NameFamily.CMU_BVH),
    (["mixamorig:Hips", "mixamorig:LeftUpLeg", "mixamorig:Spine2"], NameFamily.MIXAMO),
    (["mixamorig12:Hips", "mixamorig12:Spine"], NameFamily.MIXAMO),
    (["Hips", "LeftUpLeg", "LeftLeg", "LeftToeBase", "Spine", "Spine1", "Spine2"],
     NameFamily.MIXAMO),
    (["Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToe", "Spine", "Spine1", "Spine2"],
     NameFamily.LAFAN1),
    (["joint_Root", "Hips", "Spine", "UpperLeg_L", "LowerLeg_L", "Foot_L", "Toes_L"],
     NameFamily.BANDAI_NAMCO),
    (["mPelvis", "mTorso", "mChest", "mHipLeft", "mKneeLeft", "mCollarLeft"],
     NameFamily.SECOND_LIFE),
    (["hip", "mSpine1", "abdomen", "chest", "lThigh", "lShin", "mHandIndex1Left"],
     NameFamily.SECOND_LIFE),
    (["hip", "abdomen", "chest", "lCollar", "lShldr", "lThigh", "lShin"], NameFamily.LTHIGH),
    (["Character1:Hips", "Character1:LeftUpLeg", "Character1:LeftLeg"],
     NameFamily.LEFT_UP_LEG),
    (["pelvis", "thigh_l", "calf_l", "spine_01"], NameFamily.OTHER),
    (["RootJoint", "lHip", "lKnee", "pelvis_lowerback"], NameFamily.OTHER),
]


@pytest.mark.parametrize(("names", "family"), FAMILIES, ids=[f.name for _, f in FAMILIES])
def test_name_family(names: list[str], family: NameFamily) -> None:
    """Each family is recognised from a few of its characteristic names."""
    assert name_family(names) is family
