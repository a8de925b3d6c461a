"""Humanoid roles from names and hierarchy (ikviewer.model.humanoid), synthetic and real."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import WILD_IN_REPO, wild_files

from ikviewer.formats.asf import read_asf
from ikviewer.formats.bvh import read_bvh
from ikviewer.model.bone_names import NameFamily, Side, mirror_name, side_of
from ikviewer.model.humanoid import SIDED_ROLES, BoneRole, Role, find_humanoid, humanoid_of


def tree(text: str) -> tuple[list[str], list[int]]:
    """Names and parents from an indented outline (two spaces per level)."""
    names: list[str] = []
    parents: list[int] = []
    stack: list[int] = []
    for line in text.strip("\n").splitlines():
        depth = (len(line) - len(line.lstrip())) // 2
        del stack[depth:]
        parents.append(stack[-1] if stack else -1)
        names.append(line.strip())
        stack.append(len(names) - 1)
    return names, parents


def limbs(fmt: str, sides: tuple[str, str], parts: list[str], indent: int) -> str:
    """One chain per side: each part one level below the previous."""
    out = []
    for side in sides:
        for depth, part in enumerate(parts):
            out.append("  " * (indent + depth) + fmt.format(side=side, part=part))
    return "\n".join(out)


UNREAL = "pelvis\n" + limbs("{part}_{side}", ("l", "r"), ["thigh", "calf", "foot", "ball"], 1) \
    + "\n  thigh_twist_01_l\n  spine_01\n    spine_02\n      spine_03\n" \
    + limbs("{part}_{side}", ("l", "r"), ["clavicle", "upperarm", "lowerarm", "hand"], 4) \
    + "\n        lowerarm_twist_01_r\n        neck_01\n          head"
RIGIFY = "spine\n" + limbs("{part}.{side}", ("L", "R"), ["thigh", "shin", "foot", "toe"], 1) \
    + "\n  spine.001\n    spine.002\n      spine.003\n" \
    + limbs("{part}.{side}", ("L", "R"), ["shoulder", "upper_arm", "forearm", "hand"], 4) \
    + "\n        spine.004\n          spine.005\n            spine.006"
BENTO = "mPelvis\n" + limbs("m{part}{side}", ("Left", "Right"), ["Hip", "Knee", "Ankle", "Foot",
                                                                  "Toe"], 1) \
    + "\n  mTorso\n    mChest\n      mNeck\n        mHead\n" \
    + limbs("m{part}{side}", ("Left", "Right"), ["Collar", "Shoulder", "Elbow", "Wrist"], 3)


def test_unreal_names_and_twist_bones() -> None:
    """UE4 names: calf/lowerarm found by name, twist leaves skipped, hips the pelvis."""
    human = find_humanoid(*tree(UNREAL))
    assert human.is_humanoid and human.missing == ()
    assert human.bone(Role.HIPS) == "pelvis"
    assert human.bone(Role.UPPER_LEG, Side.LEFT) == "thigh_l"
    assert human.bone(Role.TOES, Side.RIGHT) == "ball_r"
    assert human.bone(Role.UPPER_ARM, Side.RIGHT) == "upperarm_r"
    assert human.bone(Role.SHOULDER, Side.LEFT) == "clavicle_l"
    assert human.chain(Role.SPINE) == ("spine_01", "spine_02", "spine_03")
    assert human.chain(Role.NECK) == ("neck_01",) and human.bone(Role.HEAD) == "head"
    assert "thigh_twist_01_l" not in human.roles and "lowerarm_twist_01_r" not in human.roles


def test_rigify_names_without_a_head() -> None:
    """Blender .L/.R names: legs and arms found; no bone says head, so it is missing and the
    spine runs to the arms' attachment."""
    human = find_humanoid(*tree(RIGIFY))
    assert human.family is NameFamily.OTHER
    assert human.bone(Role.LOWER_LEG, Side.LEFT) == "shin.L"
    assert human.bone(Role.HAND, Side.RIGHT) == "hand.R"
    assert human.bone(Role.HIPS) == "spine"
    assert human.chain(Role.SPINE) == ("spine.001", "spine.002", "spine.003")
    assert "head" in human.missing


def test_second_life_bento_foot_is_toes() -> None:
    """SL Bento: mKnee is the lower leg, so mAnkle is the foot and mFoot the toes."""
    human = find_humanoid(*tree(BENTO))
    assert human.family is NameFamily.SECOND_LIFE
    assert human.bone(Role.UPPER_LEG, Side.LEFT) == "mHipLeft"
    assert human.bone(Role.FOOT, Side.LEFT) == "mAnkleLeft"
    assert human.bone(Role.TOES, Side.LEFT) == "mFootLeft"
    assert human.bone(Role.UPPER_ARM, Side.RIGHT) == "mShoulderRight"
    assert human.bone(Role.SHOULDER, Side.RIGHT) == "mCollarRight"
    assert human.chain(Role.SPINE) == ("mTorso", "mChest")


def test_end_sites_get_no_role() -> None:
    """A BVH End Site below the toes is never the toes."""
    names, parents = tree("Hips\n" + limbs("{side}{part}", ("Left", "Right"),
                                            ["UpLeg", "Leg", "Foot", "Foot_end"], 1))
    human = find_humanoid(names, parents, end_sites=[4, 8])
    assert human.bone(Role.FOOT, Side.LEFT) == "LeftFoot"
    assert human.bone(Role.TOES, Side.LEFT) is None and "left toes" in human.missing


def test_no_body() -> None:
    """A two-bone arm chain is not a humanoid and says what is missing."""
    human = find_humanoid(["root", "lower"], [-1, 0])
    assert not human.is_humanoid and human.bone(Role.HIPS) == "root"
    assert "left lower_leg" in human.missing
    assert find_humanoid([], []).roles == {}
    with pytest.raises(ValueError, match="2 names but 1 parents"):
        find_humanoid(["a", "b"], [-1])


def test_labels() -> None:
    """A role reads as side, role and (for chains) index."""
    assert BoneRole(Role.LOWER_LEG, Side.LEFT).label() == "left lower_leg"
    assert BoneRole(Role.SPINE, None, 2).label() == "spine 2"
    assert BoneRole(Role.INDEX, Side.RIGHT, 1).label() == "right index 1"


def test_cmu_asf(mocap) -> None:
    """CMU ASF: root is the hips, lwrist then lhand the hand, lthumb a thumb."""
    human = humanoid_of(read_asf(mocap.file("02.asf")))
    assert human.family is NameFamily.CMU_ASF and human.missing == ()
    assert human.bone(Role.HIPS) == "root"
    assert human.chain(Role.SPINE) == ("lowerback", "upperback", "thorax")
    assert human.chain(Role.NECK) == ("lowerneck", "upperneck")
    assert human.chain(Role.HAND, Side.LEFT) == ("lwrist", "lhand")
    assert human.bone(Role.THUMB, Side.LEFT) == "lthumb"
    assert human.bone(Role.UPPER_LEG, Side.RIGHT) == "rfemur"


FAMILY_OF_FOLDER = {"bandai": NameFamily.BANDAI_NAMCO, "xia": NameFamily.CMU_BVH,
                    "cmu_bvh": NameFamily.CMU_BVH, "video2bvh": NameFamily.CMU_BVH,
                    "lafan1": NameFamily.LAFAN1, "games105": NameFamily.OTHER}


@pytest.mark.parametrize("path", wild_files() + sorted(WILD_IN_REPO.glob("*.bvh")),
                         ids=lambda p: f"{p.parent.name}/{p.name}")
def test_real_files(path: Path) -> None:
    """Every real file is a humanoid of its family, and roles mirror across the sides."""
    skeleton = read_bvh(path).skeleton
    human = humanoid_of(skeleton)
    assert human.is_humanoid, human.missing
    if path.parent.name in FAMILY_OF_FOLDER:
        assert human.family is FAMILY_OF_FOLDER[path.parent.name]
    assert human.bone(Role.HIPS) is not None
    for side in Side:
        for role in (Role.UPPER_ARM, Role.FOREARM, Role.HAND, Role.UPPER_LEG, Role.LOWER_LEG,
                     Role.FOOT):
            assert human.bone(role, side) is not None, (role, side)
    for name, role in human.roles.items():
        if role.role in SIDED_ROLES:
            assert side_of(name) is role.side, name
            other = mirror_name(name, skeleton.names)
            assert other is not None and human.roles[other] == BoneRole(
                role.role, role.side.other, role.index), name  # type: ignore[union-attr]
