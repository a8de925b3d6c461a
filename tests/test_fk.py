"""Tests for ikviewer.kinematics.fk: hand-worked poses, a naive reference, real motion files."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import mocap_file

from ikviewer.errors import PoseError
from ikviewer.kinematics.fk import (
    FKPlan,
    FKResult,
    fk_plan,
    forward_kinematics,
    forward_kinematics_batch,
)
from ikviewer.model import Bone, Dof, Skeleton

DEG = math.pi / 180.0


# --- an independent reference, written from the formulas in ikviewer/model/skeleton.py ---------
#   G_i     = G_p @ C_i @ M_i @ C_i.T
#   start_i = start_p + G_p @ (offset_i + t_i)
#   end_i   = start_i + G_i @ (length_i * direction_i)
# M_i multiplies elementary rotations in rotation_order, left to right; absent DOFs are 0.
# The elementary matrices are written out here instead of imported.


def _elementary(axis: str, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    if axis == "x":
        return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    if axis == "y":
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def naive_fk(skeleton: Skeleton, values: np.ndarray) -> FKResult:
    """Bone-by-bone FK in plain loops (the textbook recursion)."""
    n = skeleton.n_bones
    rotation = np.zeros((n, 3, 3))
    start = np.zeros((n, 3))
    end = np.zeros((n, 3))
    for i, bone in enumerate(skeleton.bones):
        own = values[skeleton.dof_slice(i)]
        angle = {"x": 0.0, "y": 0.0, "z": 0.0}
        translation = np.zeros(3)
        for dof, value in zip(bone.dofs, own, strict=True):
            if dof.value[0] == "r":
                angle[dof.value[1]] = float(value)
            else:
                translation["xyz".index(dof.value[1])] = float(value)
        m = np.eye(3)
        for letter in bone.rotation_order:
            m = m @ _elementary(letter, angle[letter])
        c = bone.axis_rotation
        if bone.parent < 0:
            g_parent, s_parent = np.eye(3), np.zeros(3)
        else:
            g_parent, s_parent = rotation[bone.parent], start[bone.parent]
        rotation[i] = g_parent @ c @ m @ c.T
        start[i] = s_parent + g_parent @ (bone.offset + translation)
        end[i] = start[i] + rotation[i] @ (bone.length * bone.direction)
    return FKResult(rotation, start, end)


def random_skeleton(rng: np.random.Generator, n_bones: int, chain: bool = False) -> Skeleton:
    """A random tree: random parents, offsets, axes, axis tokens, DOF subsets and orders."""
    parents = [-1] + [i - 1 if chain else int(rng.integers(0, i)) for i in range(1, n_bones)]
    all_dofs = ["tx", "ty", "tz", "rx", "ry", "rz"]
    orders = ["xyz", "xzy", "yxz", "yzx", "zxy", "zyx"]
    bones = []
    for i, parent in enumerate(parents):
        k = int(rng.integers(0, 7))
        dofs = tuple(rng.permutation(all_dofs)[:k]) if k else ()
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        bones.append(
            Bone.create(
                name=f"b{i}",
                index=i,
                parent=parent,
                children=tuple(j for j, p in enumerate(parents) if p == i),
                offset=rng.normal(size=3),
                direction=direction,
                length=float(rng.uniform(0.0, 3.0)),
                axis_deg=rng.uniform(-180.0, 180.0, size=3),
                axis_order=str(rng.choice([o.upper() for o in orders])),
                dofs=dofs,
                rotation_order=str(rng.choice(orders)),
            )
        )
    return Skeleton("random", tuple(bones))


def assert_fk_equal(a: FKResult, b: FKResult, atol: float = 1e-10) -> None:
    """All three arrays agree to `atol`."""
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(x, y, rtol=0.0, atol=atol)


# --- hand-worked examples ------------------------------------------------------------------------


def _two_bone_planar() -> Skeleton:
    """root: rz, +x, length 2.  arm: starts at the root's tail, rz, +x, length 1."""
    return Skeleton(
        "planar",
        (
            Bone.create("root", 0, -1, (1,), direction=(1, 0, 0), length=2.0, dofs=("rz",)),
            Bone.create(
                "arm", 1, 0, (), offset=(2, 0, 0), direction=(1, 0, 0), length=1.0, dofs=("rz",)
            ),
        ),
    )


def test_rest_pose_puts_bones_along_their_directions() -> None:
    """All zeros: G = I, arm starts at (2,0,0) and ends at (3,0,0)."""
    result = forward_kinematics(_two_bone_planar(), np.zeros(2))
    np.testing.assert_allclose(result.rotation_bone_to_world, np.broadcast_to(np.eye(3), (2, 3, 3)))
    np.testing.assert_allclose(result.start_world, [[0, 0, 0], [2, 0, 0]], atol=1e-15)
    np.testing.assert_allclose(result.end_world, [[2, 0, 0], [3, 0, 0]], atol=1e-15)


def test_two_bone_planar_chain_by_hand() -> None:
    """root rz = 90, arm rz = 90: root ends at (0,2,0); arm ends at (-1,2,0)."""
    # G0 = Rz(90) maps x -> y: end0 = G0 (2,0,0) = (0,2,0).
    # start1 = start0 + G0 offset1 = G0 (2,0,0) = (0,2,0).
    # G1 = G0 Rz(90) = Rz(180) maps x -> -x: end1 = (0,2,0) + (-1,0,0) = (-1,2,0).
    result = forward_kinematics(_two_bone_planar(), np.radians([90.0, 90.0]))
    np.testing.assert_allclose(result.end_world[0], [0, 2, 0], atol=1e-12)
    np.testing.assert_allclose(result.start_world[1], [0, 2, 0], atol=1e-12)
    np.testing.assert_allclose(result.end_world[1], [-1, 2, 0], atol=1e-12)
    np.testing.assert_allclose(result.rotation_bone_to_world[1], np.diag([-1, -1, 1]), atol=1e-12)


def test_axis_frame_turns_rx_into_a_rotation_about_world_y() -> None:
    """axis 0 0 90 XYZ: C = Rz(90), local x is world y, so rx = 90 swings +x to -z."""
    # C = Rz(90); G = C Rx(90) C.T is the rotation by 90 about C e_x = e_y, i.e. Ry(90),
    # and Ry(90) (1,0,0) = (cos 90, 0, -sin 90) = (0,0,-1). Length 2: end = (0,0,-2).
    skeleton = Skeleton(
        "axis",
        (
            Bone.create("root", 0, -1, (1,)),
            Bone.create(
                "a", 1, 0, (), direction=(1, 0, 0), length=2.0, axis_deg=(0, 0, 90), dofs=("rx",)
            ),
        ),
    )
    result = forward_kinematics(skeleton, np.array([90.0 * DEG]))
    np.testing.assert_allclose(result.end_world[1], [0, 0, -2], atol=1e-12)
    np.testing.assert_allclose(
        result.rotation_bone_to_world[1], [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-12
    )


def test_axis_frame_rz_with_x_tilted_axis() -> None:
    """axis 90 0 0 XYZ: C = Rx(90), local z is world -y, so rz = 90 swings +x to +z."""
    # C e_z = Rx(90) (0,0,1) = (0, -sin 90, cos 90) = (0,-1,0). A +90 turn about -y is
    # Ry(-90): (1,0,0) -> (cos(-90), 0, -sin(-90)) = (0,0,1).
    skeleton = Skeleton(
        "tilt",
        (
            Bone.create("root", 0, -1, (1,)),
            Bone.create(
                "a", 1, 0, (), direction=(1, 0, 0), length=1.0, axis_deg=(90, 0, 0), dofs=("rz",)
            ),
        ),
    )
    result = forward_kinematics(skeleton, np.array([90.0 * DEG]))
    np.testing.assert_allclose(result.end_world[1], [0, 0, 1], atol=1e-12)


def test_axis_token_order_changes_the_axis_frame() -> None:
    """axis 90 0 90: XYZ gives C = Rz Rx, ZYX gives C = Rx Rz; rx turns about other axes."""

    # XYZ: C = Rz(90) Rx(90); C e_x = Rz(90) e_x = e_y   -> rx = 90 acts as Ry(90): +z -> +x.
    # ZYX: C = Rx(90) Rz(90); C e_x = Rx(90) e_y = e_z   -> rx = 90 acts as Rz(90): +z stays.
    def tip(token: str) -> np.ndarray:
        skeleton = Skeleton(
            "token",
            (
                Bone.create("root", 0, -1, (1,)),
                Bone.create(
                    "a",
                    1,
                    0,
                    (),
                    direction=(0, 0, 1),
                    length=1.0,
                    axis_deg=(90, 0, 90),
                    axis_order=token,
                    dofs=("rx",),
                ),
            ),
        )
        return forward_kinematics(skeleton, np.array([90.0 * DEG])).end_world[1]

    np.testing.assert_allclose(tip("XYZ"), [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(tip("ZYX"), [0, 0, 1], atol=1e-12)


def test_translation_dofs_move_the_root_and_rotate_the_children() -> None:
    """root tx ty tz = (1,2,3), ry = 90: child offset (0,0,1) lands at (2,2,3), ends at (4,2,3)."""
    # start0 = (1,2,3). G0 = Ry(90) maps z -> (sin 90, 0, cos 90) = (1,0,0).
    # start1 = start0 + G0 (0,0,1) = (2,2,3); child has no DOFs so G1 = G0;
    # end1 = (2,2,3) + G0 (0,0,2) = (4,2,3).
    skeleton = Skeleton(
        "trans",
        (
            Bone.create("root", 0, -1, (1,), dofs=("tx", "ty", "tz", "ry")),
            Bone.create("c", 1, 0, (), offset=(0, 0, 1), direction=(0, 0, 1), length=2.0),
        ),
    )
    result = forward_kinematics(skeleton, np.array([1.0, 2.0, 3.0, 90.0 * DEG]))
    np.testing.assert_allclose(result.start_world[0], [1, 2, 3], atol=1e-12)
    np.testing.assert_allclose(result.end_world[0], [1, 2, 3], atol=1e-12)
    np.testing.assert_allclose(result.start_world[1], [2, 2, 3], atol=1e-12)
    np.testing.assert_allclose(result.end_world[1], [4, 2, 3], atol=1e-12)


def test_translation_dof_on_a_child_is_in_the_parent_frame() -> None:
    """A child's ty = 0.5 is applied after the parent's rotation: parent rz = 90 turns it to -x."""
    # start1 = start0 + G0 (offset1 + t1) = Rz(90) ((1,0,0) + (0,0.5,0)) = Rz(90) (1,0.5,0)
    #        = (-0.5, 1, 0). Child has no rotation: end1 = start1 + Rz(90) (1,0,0) = (-0.5,2,0).
    skeleton = Skeleton(
        "childtrans",
        (
            Bone.create("root", 0, -1, (1,), dofs=("rz",)),
            Bone.create(
                "c", 1, 0, (), offset=(1, 0, 0), direction=(1, 0, 0), length=1.0, dofs=("ty",)
            ),
        ),
    )
    result = forward_kinematics(skeleton, np.array([90.0 * DEG, 0.5]))
    np.testing.assert_allclose(result.start_world[1], [-0.5, 1, 0], atol=1e-12)
    np.testing.assert_allclose(result.end_world[1], [-0.5, 2, 0], atol=1e-12)


@pytest.mark.parametrize(
    ("order", "expected"),
    [("zyx", [1.0, 0.0, 0.0]), ("xyz", [0.0, 0.0, 1.0])],
)
def test_rotation_order_sets_which_rotation_acts_first(order: str, expected: list[float]) -> None:
    """rx = ry = 90 on a +y bone: "zyx" (Rx first) ends at +x, "xyz" (Ry first) ends at +z."""
    # zyx: M = Ry(90) Rx(90). Rx(90) y = z, then Ry(90) z = x.
    # xyz: M = Rx(90) Ry(90). Ry(90) y = y, then Rx(90) y = z.
    skeleton = Skeleton(
        "order",
        (
            Bone.create(
                "root",
                0,
                -1,
                (),
                direction=(0, 1, 0),
                length=1.0,
                dofs=("rx", "ry"),
                rotation_order=order,
            ),
        ),
    )
    result = forward_kinematics(skeleton, np.radians([90.0, 90.0]))
    np.testing.assert_allclose(result.end_world[0], expected, atol=1e-12)


def test_value_order_follows_the_dof_tuple_not_the_rotation_order() -> None:
    """dofs (ry, rx) with values (b, a) give the same pose as dofs (rx, ry) with (a, b)."""

    def tip(dofs: tuple[str, str], values: list[float]) -> np.ndarray:
        skeleton = Skeleton(
            "dofs",
            (Bone.create("root", 0, -1, (), direction=(0, 1, 0), length=1.0, dofs=dofs),),
        )
        return forward_kinematics(skeleton, np.array(values)).end_world[0]

    np.testing.assert_allclose(tip(("ry", "rx"), [0.4, -1.2]), tip(("rx", "ry"), [-1.2, 0.4]))


def test_three_bone_chain_with_axes_and_mixed_dofs_by_hand() -> None:
    """root at (0,1,0) turned rz = 90; a (axis 0 0 90, rx = -90); b (ry = 90) ends at (0,2,2)."""
    # root: tx ty tz rz = (0, 1, 0, 90): start0 = (0,1,0), G0 = Rz(90) (x -> y, y -> -x).
    # a: offset (0,0,0), direction +x, length 2, C = Rz(90), rx = -90:
    #    C Rx(-90) C.T = rotation by -90 about C e_x = e_y = Ry(-90); G_a = Rz(90) Ry(-90).
    #    Ry(-90) x = (0,0,1), so G_a x = Rz(90) (0,0,1) = (0,0,1): end_a = (0,1,0) + 2 (0,0,1).
    # b: offset = a's tail (2,0,0), direction +x, length 1, ry = 90, C = I:
    #    start_b = start_a + G_a (2,0,0) = (0,1,2).
    #    G_b x = G_a Ry(90) x = G_a (0,0,-1) = Rz(90) Ry(-90) (0,0,-1) = Rz(90) (1,0,0) = (0,1,0).
    #    end_b = (0,1,2) + (0,1,0) = (0,2,2).
    skeleton = Skeleton(
        "three",
        (
            Bone.create("root", 0, -1, (1,), dofs=("tx", "ty", "tz", "rz")),
            Bone.create(
                "a", 1, 0, (2,), direction=(1, 0, 0), length=2.0, axis_deg=(0, 0, 90), dofs=("rx",)
            ),
            Bone.create(
                "b", 2, 1, (), offset=(2, 0, 0), direction=(1, 0, 0), length=1.0, dofs=("ry",)
            ),
        ),
    )
    values = np.array([0.0, 1.0, 0.0, 90 * DEG, -90 * DEG, 90 * DEG])
    result = forward_kinematics(skeleton, values)
    np.testing.assert_allclose(result.end_world[1], [0, 1, 2], atol=1e-12)
    np.testing.assert_allclose(result.start_world[2], [0, 1, 2], atol=1e-12)
    np.testing.assert_allclose(result.end_world[2], [0, 2, 2], atol=1e-12)


# --- against the naive reference -----------------------------------------------------------------


@pytest.mark.parametrize("seed", range(12))
def test_fk_matches_naive_loop_on_random_skeletons(seed: int) -> None:
    """Random trees, axes, DOF subsets, orders and values: fk equals the bone-by-bone loop."""
    rng = np.random.default_rng(seed)
    skeleton = random_skeleton(rng, int(rng.integers(1, 40)))
    for _ in range(5):
        values = rng.uniform(-4.0, 4.0, size=skeleton.n_dofs)
        assert_fk_equal(forward_kinematics(skeleton, values), naive_fk(skeleton, values))


def test_fk_matches_naive_loop_on_a_deep_chain() -> None:
    """A 70-bone chain (7 pointer-jumping steps) still equals the naive recursion."""
    rng = np.random.default_rng(99)
    skeleton = random_skeleton(rng, 70, chain=True)
    assert len(fk_plan(skeleton).jump_ancestors) == 7  # 2**7 = 128 >= 70 transforms
    values = rng.uniform(-1.0, 1.0, size=skeleton.n_dofs)
    assert_fk_equal(forward_kinematics(skeleton, values), naive_fk(skeleton, values), atol=1e-9)


def test_single_bone_and_dofless_skeletons() -> None:
    """A lone root (no parents to compose) and a skeleton with no DOFs at all both work."""
    lone = Skeleton(
        "lone",
        (Bone.create("root", 0, -1, (), direction=(0, 0, 1), length=2.0, dofs=("tx", "rx")),),
    )
    values = np.array([1.5, 90 * DEG])
    # start = (1.5,0,0); Rx(90) z = (0,-1,0): end = (1.5,-2,0).
    np.testing.assert_allclose(
        forward_kinematics(lone, values).end_world[0], [1.5, -2, 0], atol=1e-12
    )
    rigid = random_skeleton(np.random.default_rng(5), 6)
    rigid = Skeleton(
        "rigid",
        tuple(
            Bone.create(
                b.name,
                b.index,
                b.parent,
                b.children,
                b.offset,
                b.direction,
                b.length,
                b.axis_deg,
                b.axis_order,
            )
            for b in rigid.bones
        ),
    )
    assert rigid.n_dofs == 0
    assert_fk_equal(forward_kinematics(rigid, np.zeros(0)), naive_fk(rigid, np.zeros(0)))


def test_batch_equals_frame_by_frame() -> None:
    """forward_kinematics_batch row f equals forward_kinematics of frame f, bit for bit
    (nothing in FK depends on how many frames are evaluated together); so does the level
    walk the IK uses, for one frame and for many."""
    rng = np.random.default_rng(21)
    skeleton = random_skeleton(rng, 25)
    frames = rng.uniform(-3.0, 3.0, size=(40, skeleton.n_dofs))
    batch = forward_kinematics_batch(skeleton, frames)
    assert batch.rotation_bone_to_world.shape == (40, 25, 3, 3)
    assert batch.start_world.shape == batch.end_world.shape == (40, 25, 3)
    plan = fk_plan(skeleton)
    walked = plan.world_by_levels(frames)
    for f in (0, 17, 39):
        single = forward_kinematics(skeleton, frames[f])
        for a, b in zip(batch, single, strict=True):
            np.testing.assert_array_equal(a[f], b)
        np.testing.assert_array_equal(plan.world_by_levels(frames[f:f + 1])[0], walked[f])
        np.testing.assert_allclose(walked[f, :25, :3, :3], single.rotation_bone_to_world,
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(walked[f, :25, :3, 3], single.start_world, rtol=0,
                                   atol=1e-12)


def test_long_batches_are_evaluated_in_blocks_without_seams() -> None:
    """A 300-frame batch (several internal blocks) matches the naive loop at block edges."""
    rng = np.random.default_rng(31)
    skeleton = random_skeleton(rng, 15)
    frames = rng.uniform(-3.0, 3.0, size=(300, skeleton.n_dofs))
    batch = forward_kinematics_batch(skeleton, frames)
    assert batch.end_world.shape == (300, 15, 3)
    for f in (0, 127, 128, 255, 256, 299):
        assert_fk_equal(FKResult(*(a[f] for a in batch)), naive_fk(skeleton, frames[f]))


def test_bone_lengths_and_rotations_are_preserved_under_any_pose() -> None:
    """|end - start| = length for every bone and G is orthonormal with det 1, in any pose."""
    rng = np.random.default_rng(8)
    skeleton = random_skeleton(rng, 30)
    frames = rng.uniform(-10.0, 10.0, size=(50, skeleton.n_dofs))
    result = forward_kinematics_batch(skeleton, frames)
    lengths = np.array([b.length for b in skeleton.bones])
    measured = np.linalg.norm(result.end_world - result.start_world, axis=-1)
    np.testing.assert_allclose(measured, np.broadcast_to(lengths, measured.shape), atol=1e-9)
    g = result.rotation_bone_to_world
    np.testing.assert_allclose(
        np.swapaxes(g, -1, -2) @ g, np.broadcast_to(np.eye(3), g.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(g), 1.0, atol=1e-12)


def test_results_are_independent_arrays() -> None:
    """A second FK call does not overwrite the arrays returned by the first one."""
    skeleton = random_skeleton(np.random.default_rng(4), 10)
    a_values = np.full(skeleton.n_dofs, 0.3)
    first = forward_kinematics(skeleton, a_values)
    kept = [x.copy() for x in first]
    forward_kinematics(skeleton, -a_values)
    for x, y in zip(first, kept, strict=True):
        np.testing.assert_array_equal(x, y)


def test_wrong_number_of_values_is_a_pose_error() -> None:
    """Too few or too many values raise PoseError (single and batch)."""
    skeleton = _two_bone_planar()
    with pytest.raises(PoseError):
        forward_kinematics(skeleton, np.zeros(3))
    with pytest.raises(PoseError):
        forward_kinematics_batch(skeleton, np.zeros((4, 1)))
    with pytest.raises(PoseError):
        forward_kinematics_batch(skeleton, np.zeros(2))


def test_plan_is_cached_and_exposes_world_transforms() -> None:
    """fk_plan returns the same plan twice; its 4x4 world transforms hold [G | start]."""
    skeleton = random_skeleton(np.random.default_rng(12), 12)
    plan = fk_plan(skeleton)
    assert isinstance(plan, FKPlan)
    assert fk_plan(skeleton) is plan
    values = np.random.default_rng(13).uniform(-2, 2, size=(3, skeleton.n_dofs))
    world = plan.world_transforms(values)
    local = plan.local_transforms(values)
    assert world.shape == local.shape == (3, skeleton.n_bones, 4, 4)
    reference = naive_fk(skeleton, values[1])
    np.testing.assert_allclose(world[1, :, :3, :3], reference.rotation_bone_to_world, atol=1e-10)
    np.testing.assert_allclose(world[1, :, :3, 3], reference.start_world, atol=1e-10)
    np.testing.assert_allclose(world[..., 3, :], np.broadcast_to([0, 0, 0, 1.0], (3, 12, 4)))
    # Local transform of a child = inverse(parent world) @ child world.
    child = next(b for b in skeleton.bones if b.parent >= 0)
    np.testing.assert_allclose(
        np.linalg.inv(world[1, child.parent]) @ world[1, child.index],
        local[1, child.index],
        atol=1e-10,
    )


def test_dof_enum_values_are_accepted_like_strings() -> None:
    """Bones built with Dof members and with their strings give the same FK."""

    def build(dofs: tuple) -> Skeleton:
        return Skeleton(
            "e", (Bone.create("root", 0, -1, (), direction=(1, 0, 0), length=1.0, dofs=dofs),)
        )

    values = np.array([0.2, -0.7])
    assert_fk_equal(
        forward_kinematics(build((Dof.RY, Dof.RZ)), values),
        forward_kinematics(build(("ry", "rz")), values),
    )


# --- real files ----------------------------------------------------------------------------------


def _asf_motion(asf: str, amc: str):
    from ikviewer.formats.amc import read_amc
    from ikviewer.formats.asf import read_asf

    skeleton = read_asf(mocap_file(asf))
    return skeleton, read_amc(mocap_file(amc), skeleton)


def _stance_foot_speed_ratio(start: np.ndarray, toe_tips: np.ndarray) -> float:
    """Median horizontal speed of the lower toe tip over the root's median speed."""
    lower = np.argmin(toe_tips[:, :, 1], axis=1)[:-1]
    speed = np.linalg.norm(np.diff(toe_tips[..., [0, 2]], axis=0), axis=-1)
    stance = speed[np.arange(lower.size), lower]
    root_speed = np.linalg.norm(np.diff(start[:, [0, 2]], axis=0), axis=-1)
    return float(np.median(stance) / np.median(root_speed))


@pytest.mark.parametrize(
    ("asf", "amc"), [("02.asf", "02_01.amc"), ("07-walk.asf", "07_05-walk.amc")]
)
def test_cmu_walks_look_like_walks(asf: str, amc: str) -> None:
    """CMU walks: feet stay on one ground height, the planted foot doesn't slide, root travels."""
    skeleton, motion = _asf_motion(asf, amc)
    result = forward_kinematics_batch(skeleton, motion.frames)
    names = ["lfoot", "ltoes", "rfoot", "rtoes"]
    feet = [skeleton.index(n) for n in names]
    lowest = np.minimum(result.end_world[:, feet, 1], result.start_world[:, feet, 1]).min(axis=1)
    # Ground contact: the lowest foot point keeps within a few cm of its median height
    # (CMU units: 1 unit = 5.6 cm), while the root is ~16 units up.
    assert np.percentile(lowest, 95) - np.percentile(lowest, 5) < 1.6
    assert np.ptp(lowest) < 3.5
    root = result.start_world[:, 0]
    assert np.median(root[:, 1]) - np.median(lowest) > 12.0
    # The root travels more than 40 units (2.3 m) horizontally.
    assert np.linalg.norm(root[-1, [0, 2]] - root[0, [0, 2]]) > 40.0
    # The head stays well above the root in every frame.
    head = result.end_world[:, skeleton.index("head"), 1]
    assert np.all(head - root[:, 1] > 8.0)
    # A planted foot stays put: its toe tip moves far slower than the body.
    toes = result.end_world[:, [skeleton.index("ltoes"), skeleton.index("rtoes")]]
    assert _stance_foot_speed_ratio(root, toes) < 0.25


@pytest.mark.parametrize(
    ("asf", "amc"), [("02.asf", "02_01.amc"), ("07-walk.asf", "07_05-walk.amc")]
)
def test_cmu_bone_lengths_are_constant_and_fk_matches_reference(asf: str, amc: str) -> None:
    """On real clips every bone keeps its ASF length and fk equals the naive loop."""
    skeleton, motion = _asf_motion(asf, amc)
    result = forward_kinematics_batch(skeleton, motion.frames)
    # CMU directions are written to 6 digits, so |tail| = length * |direction| ~ length.
    lengths = np.array([np.linalg.norm(b.tail) for b in skeleton.bones])
    np.testing.assert_allclose(lengths, [b.length for b in skeleton.bones], rtol=1e-5)
    measured = np.linalg.norm(result.end_world - result.start_world, axis=-1)
    np.testing.assert_allclose(measured, np.broadcast_to(lengths, measured.shape), atol=1e-9)
    for f in (0, motion.n_frames // 2, motion.n_frames - 1):
        single = FKResult(*(a[f] for a in result))
        assert_fk_equal(single, naive_fk(skeleton, motion.frames[f]), atol=1e-9)


def test_cmu_02_first_frame_root_is_the_amc_translation() -> None:
    """Frame 1 of 02_01: the root starts exactly at the AMC's root tx ty tz."""
    skeleton, motion = _asf_motion("02.asf", "02_01.amc")
    result = forward_kinematics(skeleton, motion.frames[0])
    translation = [motion.frames[0][skeleton.dof_slice(0)][k] for k in range(3)]
    np.testing.assert_allclose(result.start_world[0], translation, atol=1e-12)


def test_bvh_131_01_walk_and_bone_lengths() -> None:
    """BVH 131_01: joint-to-child distances are constant, feet keep a ground, hips travel."""
    from ikviewer.formats.bvh import read_bvh

    loaded = read_bvh(mocap_file("131_01.bvh"))
    skeleton, motion = loaded.skeleton, loaded.motion
    result = forward_kinematics_batch(skeleton, motion.frames)
    lengths = np.array([np.linalg.norm(b.tail) for b in skeleton.bones])
    measured = np.linalg.norm(result.end_world - result.start_world, axis=-1)
    np.testing.assert_allclose(measured, np.broadcast_to(lengths, measured.shape), atol=1e-9)
    # In BVH each child starts at its parent's end when the parent has one child.
    for bone in skeleton.bones[1:]:
        if len(skeleton.bones[bone.parent].children) == 1:
            np.testing.assert_allclose(
                result.start_world[:, bone.index], result.end_world[:, bone.parent], atol=1e-9
            )
    toes = result.start_world[:, [skeleton.index("LeftToe_end"), skeleton.index("RightToe_end")]]
    lowest = toes[:, :, 1].min(axis=1)
    assert np.percentile(lowest, 95) - np.percentile(lowest, 5) < 2.0
    hips = result.start_world[:, 0]
    assert np.all(result.start_world[:, skeleton.index("Head"), 1] > hips[:, 1])
    assert np.linalg.norm(hips[-1, [0, 2]] - hips[0, [0, 2]]) > 20.0
    f = motion.n_frames // 3
    assert_fk_equal(
        FKResult(*(a[f] for a in result)), naive_fk(skeleton, motion.frames[f]), atol=1e-9
    )
