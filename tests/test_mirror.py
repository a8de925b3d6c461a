"""Tests for ikviewer.kinematics.mirror: a mirrored pose puts every bone where its partner's
mirror image is (checked by FK against the reflected points), on a symmetric skeleton exactly
and on the real CMU skeleton within its own asymmetry; mirroring twice gives the pose back."""

from __future__ import annotations

import re

import numpy as np
import pytest
from conftest import mocap_file

from ikviewer.kinematics.fk import forward_kinematics
from ikviewer.kinematics.mirror import mirror_pose, partner_indices
from ikviewer.model.skeleton import Bone, Skeleton

R3 = ("rx", "ry", "rz")


def _lr_name(name: str) -> str | None:
    """CMU-style l/r prefix (test helper only; the viewer uses ikviewer.model.humanoid)."""
    match = re.match(r"^([lr])(.+)$", name)
    if not match or name in ("root", "lowerback", "lowerneck"):
        return None
    return ("r" if match.group(1) == "l" else "l") + match.group(2)


def _symmetric_skeleton() -> Skeleton:
    """Root, spine; per side hip (offset), femur (3 DOF, axis tilted), tibia (1 DOF), foot
    (2 DOF), mirrored across x = 0."""
    specs = [("root", -1, (0, 0, 0), (0, 0, 0), 0.0, (0, 0, 0),
              ("tx", "ty", "tz", "rx", "ry", "rz")),
             ("spine", 0, (0, 0, 0), (0, 1, 0), 3.0, (5, 0, 0), R3)]
    for side, sign in (("l", 1.0), ("r", -1.0)):
        specs += [
            (f"{side}hip", 0, (0, 0, 0), (sign, -0.3, 0), 1.5, (0, 0, 0), ()),
            (f"{side}femur", f"{side}hip", None, (0.1 * sign, -1, 0.05), 4.0,
             (0, 0, 20 * sign), R3),
            (f"{side}tibia", f"{side}femur", None, (0, -1, 0), 4.0, (0, 0, 20 * sign), ("rx",)),
            (f"{side}foot", f"{side}tibia", None, (0, -0.2, 1), 1.0, (-90, 0, 10 * sign),
             ("rx", "rz")),
        ]
    names = [s[0] for s in specs]
    bones, lengths, directions = [], {}, {}
    for index, (name, parent, offset, direction, length, axis, dofs) in enumerate(specs):
        parent_index = parent if isinstance(parent, int) else names.index(parent)
        direction = np.array(direction, float)
        direction /= max(np.linalg.norm(direction), 1e-12)
        lengths[name], directions[name] = length, direction
        if offset is None:  # ASF style: the parent's length * direction
            parent_name = names[parent_index]
            offset = lengths[parent_name] * directions[parent_name]
        children = tuple(i for i, s in enumerate(specs)
                         if (s[1] if isinstance(s[1], int) else names.index(s[1])) == index
                         and i != index)
        bones.append(Bone.create(name, index, parent_index if index else -1, children,
                                 offset, direction if length else (0, 0, 0), length, axis,
                                 "XYZ", dofs))
    return Skeleton("symmetric", tuple(bones))


def _pivot(skeleton: Skeleton, partners: np.ndarray) -> int:
    """The deepest bone whose subtree (walked down through children here) holds every paired
    bone: an independent version of `mirror_pivot`."""
    paired = {i for i in range(skeleton.n_bones) if partners[i] != i}

    def subtree(i: int) -> set[int]:
        out = {i}
        for child in skeleton.bones[i].children:
            out |= subtree(child)
        return out

    holders = [i for i in range(skeleton.n_bones)
               if i not in paired and paired <= subtree(i)]
    return max(holders, key=lambda i: len(skeleton.ancestors(i)))


def _reflected_points(skeleton: Skeleton, values: np.ndarray, mirrored: np.ndarray,
                      partners: np.ndarray, up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(mirrored pose's points, the original's points reflected and swapped by partner),
    each (2 * b, 3): the starts then the ends of the b bones from the pivot down.

    Computed here independently of the module: the reflection is across the vertical plane
    (containing `up`) through the pivot's start whose normal best fits the point pairs (the
    principal direction of original-minus-mirrored partner points, made horizontal); only
    if the mirrored pose is such a mirror image do the two agree."""
    fk = forward_kinematics(skeleton, values)
    fk_mirror = forward_kinematics(skeleton, mirrored)
    pivot = _pivot(skeleton, partners)
    body = np.array([pivot in skeleton.ancestors(i) for i in range(skeleton.n_bones)])
    body = np.r_[body, body]  # the pivot's subtree: the bones above it stay where they are
    centre = fk.start_world[pivot]
    original = np.concatenate([fk.start_world, fk.end_world]) - centre
    got = np.concatenate([fk_mirror.start_world, fk_mirror.end_world])
    swapped = np.concatenate([fk_mirror.start_world[partners],
                              fk_mirror.end_world[partners]]) - centre
    differences = (original - swapped)[body]
    differences -= np.outer(differences @ up, up)
    _, vectors = np.linalg.eigh(differences.T @ differences)
    normal = vectors[:, -1]
    reflect = np.eye(3) - 2 * np.outer(normal, normal)
    n = skeleton.n_bones
    index = np.r_[partners, partners + n]
    expected = centre + original[index] @ reflect.T
    return got[body], expected[body]


def test_mirror_on_a_symmetric_skeleton_reflects_every_point_exactly() -> None:
    """Random poses (root turned and rolled): each bone lands on its partner's mirror image."""
    skeleton = _symmetric_skeleton()
    partners = partner_indices(skeleton, _lr_name)
    assert skeleton.bones[partners[skeleton.index("lfemur")]].name == "rfemur"
    assert partners[skeleton.index("spine")] == skeleton.index("spine")
    rng = np.random.default_rng(7)
    up = np.array([0.0, 1.0, 0.0])
    for _ in range(5):
        values = rng.uniform(-0.8, 0.8, skeleton.n_dofs)
        values[:3] = rng.uniform(-5, 5, 3)
        # one-DOF and two-DOF bones can take the mirror only of what they can do themselves;
        # a symmetric skeleton makes that so
        result = mirror_pose(skeleton, values, partners, up)
        got, expected = _reflected_points(skeleton, values, result.values, partners, up)
        assert np.max(np.abs(got - expected)) < 1e-9
        assert result.max_residual_deg < 1e-6
        np.testing.assert_array_equal(result.values[:3], values[:3])  # the root stays


def test_mirror_twice_gives_the_pose_back() -> None:
    """Mirroring the mirrored pose gives the first pose's points again."""
    skeleton = _symmetric_skeleton()
    partners = partner_indices(skeleton, _lr_name)
    values = np.random.default_rng(3).uniform(-1.0, 1.0, skeleton.n_dofs)
    twice = mirror_pose(skeleton, mirror_pose(skeleton, values, partners).values, partners)
    a = forward_kinematics(skeleton, values)
    b = forward_kinematics(skeleton, twice.values)
    assert np.max(np.abs(a.end_world - b.end_world)) < 1e-9
    np.testing.assert_allclose(twice.values, values, atol=1e-9)  # nearest angles: the same


def test_mirror_on_the_cmu_walk_is_within_the_skeletons_own_asymmetry() -> None:
    """Real CMU frames: the mirrored pose's points sit within a few times the rest skeleton's
    left/right mismatch of the reflected points (and far closer than the unmirrored pose)."""
    from ikviewer.formats.clips import Clip

    clip = Clip.open(mocap_file("07-walk.asf"), mocap_file("07_05-walk.amc"))
    skeleton = clip.skeleton
    partners = partner_indices(skeleton, _lr_name)
    assert skeleton.bones[partners[skeleton.index("lhumerus")]].name == "rhumerus"
    up = np.array([0.0, 1.0, 0.0])
    rest = np.zeros(skeleton.n_dofs)
    got, expected = _reflected_points(skeleton, rest, rest, partners, up)
    asymmetry = float(np.max(np.linalg.norm(got - expected, axis=1)))
    for row in (0, 150, 300):
        values = clip.original[row]
        result = mirror_pose(skeleton, values, partners, up)
        got, expected = _reflected_points(skeleton, values, result.values, partners, up)
        error = float(np.max(np.linalg.norm(got - expected, axis=1)))
        unmirrored = forward_kinematics(skeleton, values)
        before = float(np.max(np.linalg.norm(
            np.concatenate([unmirrored.start_world, unmirrored.end_world]) - expected, axis=1)))
        assert error < 1.2 * asymmetry, (row, error, asymmetry)
        assert error < before / 4


@pytest.mark.parametrize("relpath", [
    "bandai/dataset-1_walk_normal_001.bvh",  # Bandai-Namco: bone lengths in position channels
    "lafan1/walk1_subject1_first18.bvh",     # LaFAN1 / Ubisoft names, rest along +X
    "cmu_bvh/example_cgspeed.bvh",           # CMU BVH names (LeftUpLeg, RightHand)
    "games105/walk60.bvh",
])
def test_mirror_on_real_bvh_files_reflects_every_point(relpath: str) -> None:
    """Real files of each naming family, paired by ikviewer.model.bone_names: the mirrored
    frames put every bone on its partner's mirror image within 2.5% of the figure's height
    (CMU's subjects differ that much left to right at rest: 0.46 of 24.9 units; the others
    are exact to 1e-3), far closer than the unmirrored pose."""
    from conftest import wild_file

    from ikviewer.formats.clips import Clip
    from ikviewer.kinematics.figure import measure_figure
    from ikviewer.model.bone_names import mirror_names

    clip = Clip.open(wild_file(relpath))
    skeleton = clip.skeleton
    partners = partner_indices(skeleton, mirror_names(list(skeleton.names)).get)
    assert np.count_nonzero(partners != np.arange(skeleton.n_bones)) >= 8  # both legs, arms
    figure = measure_figure(skeleton, clip.original)
    up = np.zeros(3)
    up[figure.up_index] = 1.0
    errors, befores = [], []
    for row in np.linspace(0, clip.n_frames - 1, 6).astype(int):
        values = clip.original[row]
        result = mirror_pose(skeleton, values, partners, up)
        got, expected = _reflected_points(skeleton, values, result.values, partners, up)
        errors.append(float(np.max(np.linalg.norm(got - expected, axis=1))))
        unmirrored, _ = _reflected_points(skeleton, values, values, partners, up)
        befores.append(float(np.max(np.linalg.norm(unmirrored - expected, axis=1))))
    assert max(errors) < 0.025 * figure.height_units, (errors, figure.height_units)
    assert max(errors) < max(befores) / 5, (errors, befores)  # the mirror moved things


def test_mixamo_names_pair_and_mirror() -> None:
    """The symmetric skeleton renamed the Mixamo way ("mixamorig:LeftUpLeg"): bone_names
    pairs every side bone and the mirror is exact."""
    from ikviewer.model.bone_names import mirror_names

    base = _symmetric_skeleton()
    rename = {"root": "mixamorig:Hips", "spine": "mixamorig:Spine"}
    for side, word in (("l", "Left"), ("r", "Right")):
        rename.update({f"{side}hip": f"mixamorig:{word}HipJoint",
                       f"{side}femur": f"mixamorig:{word}UpLeg",
                       f"{side}tibia": f"mixamorig:{word}Leg",
                       f"{side}foot": f"mixamorig:{word}Foot"})
    bones = tuple(Bone.create(rename[b.name], b.index, b.parent, b.children, b.offset,
                              b.direction, b.length, b.axis_deg, b.axis_order,
                              b.dofs, b.rotation_order) for b in base.bones)
    skeleton = Skeleton("mixamo", bones)
    partners = partner_indices(skeleton, mirror_names(list(skeleton.names)).get)
    expected = partner_indices(base, _lr_name)
    np.testing.assert_array_equal(partners, expected)
    values = np.random.default_rng(11).uniform(-0.7, 0.7, skeleton.n_dofs)
    result = mirror_pose(skeleton, values, partners)
    got, reflected = _reflected_points(skeleton, values, result.values, partners,
                                       np.array([0.0, 1.0, 0.0]))
    assert np.max(np.abs(got - reflected)) < 1e-9
