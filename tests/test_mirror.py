"""Tests for ikviewer.kinematics.mirror: a mirrored pose puts every bone where its partner's
mirror image is (checked by FK against the reflected points), on a symmetric skeleton exactly
and on the real CMU skeleton within its own asymmetry; mirroring twice gives the pose back."""

from __future__ import annotations

import re

import numpy as np
from conftest import mocap_file

from ikviewer.kinematics.fk import forward_kinematics
from ikviewer.kinematics.mirror import mirror_pose, partner_indices, rest_lateral_axis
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


def _reflected_points(skeleton: Skeleton, values: np.ndarray, mirrored: np.ndarray,
                      partners: np.ndarray, up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(mirrored pose's points, the original's points reflected and swapped by partner),
    each (2 * n_bones, 3): starts then ends. The reflection is computed here independently:
    across the plane through the root containing `up` and the root's heading."""
    fk = forward_kinematics(skeleton, values)
    fk_mirror = forward_kinematics(skeleton, mirrored)
    root = fk.start_world[0]
    lateral = fk.rotation_bone_to_world[0] @ rest_lateral_axis(skeleton, partners)
    lateral -= up * (up @ lateral)
    lateral /= np.linalg.norm(lateral)
    reflect = np.eye(3) - 2 * np.outer(lateral, lateral)
    expected = np.concatenate([
        root + (fk.start_world[partners] - root) @ reflect.T,
        root + (fk.end_world[partners] - root) @ reflect.T])
    got = np.concatenate([fk_mirror.start_world, fk_mirror.end_world])
    return got, expected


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
