"""Tests for the scene arrays: what is drawn, in which colours and sizes, where the grid sits."""

from __future__ import annotations

import numpy as np
import pytest

from ikviewer.ik.chain import build_chain
from ikviewer.kinematics.fk import FKResult, forward_kinematics
from ikviewer.model import Bone, Skeleton
from ikviewer.viewer.handles import Handle, HandleKind
from ikviewer.viewer.picking import Hit, HitKind
from ikviewer.viewer.scene import (
    TARGET_STATES,
    DisplayOptions,
    build_scene,
    nice_grid_spacing,
    skeleton_size,
    target_handle,
)


def _skeleton(scale: float = 1.0) -> Skeleton:
    """root (zero length) -> spine (up 10) -> arm (+x 5) -> hand (+x 4); root -> leg (down 8)."""
    s = scale
    rot = ("rx", "ry", "rz")
    bones = (
        Bone.create("root", 0, -1, (1, 4), dofs=("tx", "ty", "tz", "rx", "ry", "rz")),
        Bone.create("spine", 1, 0, (2,), direction=(0, 1, 0), length=10 * s, dofs=rot),
        Bone.create("arm", 2, 1, (3,), offset=(0, 10 * s, 0), direction=(1, 0, 0),
                    length=5 * s, dofs=rot),
        Bone.create("hand", 3, 2, (), offset=(5 * s, 0, 0), direction=(1, 0, 0),
                    length=4 * s, dofs=("rx", "rz")),
        Bone.create("leg", 4, 0, (), direction=(0, -1, 0), length=8 * s, dofs=rot),
    )
    return Skeleton("test", bones)


def _scene(scale: float = 1.0, state: str = "moving", **kwargs: object):  # noqa: ANN202
    skeleton = _skeleton(scale)
    fk = forward_kinematics(skeleton, np.zeros(skeleton.n_dofs))
    chain = build_chain(skeleton, "arm", "hand")
    target = np.array([8.0, 12.0, 1.0]) * scale
    options = kwargs.pop("options", None)
    handles = [target_handle(skeleton, target, state, options)]
    return skeleton, fk, chain, build_scene(skeleton, fk, chain, handles, options=options,
                                            **kwargs)


def test_nice_grid_spacing_hand_worked() -> None:
    """Grid cells: 1-2-2.5-5 steps near size/8: 30 -> 5, 170 -> 20, 24 -> 2.5, 8000 -> 1000."""
    assert nice_grid_spacing(30.0) == pytest.approx(5.0)
    assert nice_grid_spacing(170.0) == pytest.approx(20.0)
    assert nice_grid_spacing(0.3) == pytest.approx(0.05)
    assert nice_grid_spacing(24.0) == pytest.approx(2.5)
    assert nice_grid_spacing(8000.0) == pytest.approx(1000.0)


def test_skeleton_size_is_rest_pose_extent() -> None:
    """The size is the largest rest-pose bounding-box extent: 18 (leg tip -8 to head 10)."""
    assert skeleton_size(_skeleton()) == pytest.approx(18.0)
    assert skeleton_size(_skeleton(100.0)) == pytest.approx(1800.0)


def test_zero_length_bones_are_not_drawn() -> None:
    """The zero-length root gets no bone shape; the four real bones do, head to tail."""
    _, fk, _, scene = _scene()
    np.testing.assert_array_equal(scene.bone_index, [1, 2, 3, 4])
    np.testing.assert_allclose(scene.bone_start[1], [0, 10, 0])
    np.testing.assert_allclose(scene.bone_end[2], [9, 10, 0])


def test_bone_side_vectors_are_unit_and_across() -> None:
    """Each bone's roll vector is a unit vector perpendicular to the bone."""
    _, _, _, scene = _scene()
    axis = scene.bone_end - scene.bone_start
    np.testing.assert_allclose(np.linalg.norm(scene.bone_side, axis=1), 1.0)
    np.testing.assert_allclose(np.einsum("ij,ij->i", scene.bone_side, axis), 0.0, atol=1e-9)


def test_chain_start_end_and_rest_colours() -> None:
    """Chain bones take the chain colours (start and end marked), others the rest colour."""
    options = DisplayOptions()
    _, _, _, scene = _scene(options=options)
    colour = {int(b): scene.bone_colour[k, :3] for k, b in enumerate(scene.bone_index)}
    np.testing.assert_allclose(colour[1], options.bone_colour)
    np.testing.assert_allclose(colour[4], options.bone_colour)
    np.testing.assert_allclose(colour[2], options.start_colour)
    np.testing.assert_allclose(colour[3], options.end_colour)
    assert not np.allclose(options.start_colour, options.bone_colour)


def test_middle_chain_bone_has_chain_colour() -> None:
    """A bone strictly inside the chain is drawn in the chain colour."""
    skeleton = _skeleton()
    fk = forward_kinematics(skeleton, np.zeros(skeleton.n_dofs))
    chain = build_chain(skeleton, "spine", "hand")
    scene = build_scene(skeleton, fk, chain, [target_handle(skeleton, np.zeros(3))])
    k = list(scene.bone_index).index(2)
    np.testing.assert_allclose(scene.bone_colour[k, :3], DisplayOptions().chain_colour)


@pytest.mark.parametrize("state", TARGET_STATES)
def test_target_ball_colour_by_state(state: str) -> None:
    """The ball (last marker) is drawn at the target in its state's colour."""
    _, _, _, scene = _scene(state=state)
    np.testing.assert_allclose(scene.marker_centre[-1], [8, 12, 1])
    np.testing.assert_allclose(scene.marker_colour[-1, :3], DisplayOptions().target_colours[state])
    assert scene.marker_radius[-1] == pytest.approx(scene.target_radius)


def test_target_colours_all_differ() -> None:
    """Moving, converged, unreachable and paused are four distinct colours."""
    colours = np.array(list(DisplayOptions().target_colours.values()))
    distances = np.linalg.norm(colours[:, None] - colours[None], axis=2)
    assert np.all(distances[~np.eye(len(colours), dtype=bool)] > 0.2)


def test_unknown_state_rejected() -> None:
    """A state outside the four names is a ValueError."""
    with pytest.raises(ValueError, match="target state"):
        _scene(state="done")


def test_hover_lightens_bone_and_ball() -> None:
    """The hovered bone and the hovered ball are drawn lighter than normal."""
    _, _, _, plain = _scene()
    _, _, _, bone = _scene(hovered=Hit(HitKind.BONE, 4))
    _, _, _, ball = _scene(hovered=Hit(HitKind.HANDLE, 0))
    k = list(plain.bone_index).index(4)
    assert bone.bone_colour[k, :3].sum() > plain.bone_colour[k, :3].sum() + 0.1
    assert ball.marker_colour[-1, :3].sum() > plain.marker_colour[-1, :3].sum() + 0.1
    np.testing.assert_allclose(ball.bone_colour, plain.bone_colour)


def test_effector_anchor_markers_and_line_to_target() -> None:
    """Markers: the anchor at the start bone's head, the effector at the hand's tip, the ball;
    a line runs from the effector to the target."""
    _, _, _, scene = _scene()
    np.testing.assert_allclose(scene.effector_world, [9, 10, 0])
    np.testing.assert_allclose(scene.line_vertices[:, :3], [[9, 10, 0], [8, 12, 1]])
    np.testing.assert_allclose(scene.marker_centre, [[0, 10, 0], [9, 10, 0], [8, 12, 1]])
    options = DisplayOptions()
    np.testing.assert_allclose(scene.marker_colour[0, :3], options.anchor_colour)
    np.testing.assert_allclose(scene.marker_colour[1, :3], options.effector_colour)


def test_joint_spheres_one_per_place() -> None:
    """Joint spheres sit once at each distinct joint (root, spine top, elbow, hand tip, foot)."""
    _, _, _, scene = _scene()
    joints = scene.joint_centre
    expected = {(0, 0, 0), (0, 10, 0), (5, 10, 0), (9, 10, 0), (0, -8, 0)}
    assert {tuple(np.round(p, 6)) for p in joints} == expected
    assert len(joints) == len(expected)
    # The zero-length root's sphere takes the size of its longest child's (the spine's) head,
    # which is the largest of the spheres placed there.
    options = DisplayOptions()
    spine_radius = min(options.bone_width * 10.0, options.max_bone_radius * 18.0)
    root = int(np.flatnonzero(np.all(np.isclose(joints, 0.0), axis=1))[0])
    assert scene.joint_radius[root] == pytest.approx(spine_radius * options.joint_scale)


def test_sizes_scale_with_the_skeleton() -> None:
    """Scaling the skeleton by 100 scales every radius, the grid cell and the floor by 100."""
    _, _, _, small = _scene(1.0)
    _, _, _, big = _scene(100.0)
    np.testing.assert_allclose(big.bone_radius, small.bone_radius * 100)
    np.testing.assert_allclose(big.joint_radius, small.joint_radius * 100)
    np.testing.assert_allclose(big.marker_radius, small.marker_radius * 100)
    assert big.grid_spacing == pytest.approx(small.grid_spacing * 100)
    assert big.floor_y == pytest.approx(small.floor_y * 100)
    # Bones are thin but visible: half-width between 0.4% and 3% of the skeleton size.
    assert np.all(small.bone_radius >= 0.004 * small.size)
    assert np.all(small.bone_radius <= 0.03 * small.size)


def test_grid_lies_at_the_feet() -> None:
    """Every grid line is at the lowest bone point (the leg tip, y = -8), around the body."""
    _, _, _, scene = _scene()
    assert scene.floor_y == pytest.approx(-8.0)
    np.testing.assert_allclose(scene.grid_vertices[:, 1], -8.0)
    assert scene.grid_vertices[:, 0].min() < -10 and scene.grid_vertices[:, 0].max() > 10
    spacing_multiples = scene.grid_vertices[:, [0, 2]] / scene.grid_spacing
    np.testing.assert_allclose(spacing_multiples, np.round(spacing_multiples), atol=1e-9)


def test_a_given_floor_height_is_used_whatever_the_pose() -> None:
    """With floor_y given, the grid stays there even when a bone reaches below it."""
    _, _, _, scene = _scene(floor_y=-3.0)
    assert scene.floor_y == -3.0
    np.testing.assert_allclose(scene.grid_vertices[:, 1], -3.0)


def test_the_last_frames_grid_is_reused_only_while_it_would_be_the_same() -> None:
    """Given the last frame's scene, a frame whose grid would be built from the same cell,
    floor, size and options takes the same arrays; a pose moved a grid cell along, another
    floor or the axes switched off builds it afresh, equal to a scene built without a
    previous one."""
    skeleton, fk, chain, first = _scene()
    handles = [target_handle(skeleton, np.array([8.0, 12.0, 1.0]), "moving")]
    again = build_scene(skeleton, fk, chain, handles, previous=first)
    assert again.grid_vertices is first.grid_vertices

    def fresh_and_reused(values: np.ndarray, **kwargs: object) -> tuple:
        moved = forward_kinematics(skeleton, values)
        return (build_scene(skeleton, moved, chain, handles, **kwargs),
                build_scene(skeleton, moved, chain, handles, previous=first, **kwargs))

    step = np.zeros(skeleton.n_dofs)
    step[0] = first.grid_spacing * 1.2  # the root's tx: the body's centre a cell along
    for values, kwargs in ((step, {}), (np.zeros(skeleton.n_dofs), {"floor_y": -3.0}),
                           (np.zeros(skeleton.n_dofs),
                            {"options": DisplayOptions(show_axes=False)})):
        fresh, reused = fresh_and_reused(values, **kwargs)
        assert reused.grid_vertices is not first.grid_vertices
        np.testing.assert_array_equal(reused.grid_vertices, fresh.grid_vertices)
        np.testing.assert_array_equal(reused.grid_centre, fresh.grid_centre)
    within = np.zeros(skeleton.n_dofs)
    within[0] = first.grid_spacing * 0.3  # within the cell: the same grid
    fresh, reused = fresh_and_reused(within)
    assert reused.grid_vertices is first.grid_vertices
    np.testing.assert_array_equal(reused.grid_vertices, fresh.grid_vertices)


def test_axes_drawn_in_rgb() -> None:
    """With axes on, the floor carries a red x axis (z = 0) and a blue z axis (x = 0)."""
    _, _, _, scene = _scene()
    grid = scene.grid_vertices
    red = grid[np.all(np.isclose(grid[:, 3:6], DisplayOptions().axis_colours[0]), axis=1)]
    blue = grid[np.all(np.isclose(grid[:, 3:6], DisplayOptions().axis_colours[2]), axis=1)]
    assert len(red) == 2 and np.allclose(red[:, 2], 0.0)
    assert len(blue) == 2 and np.allclose(blue[:, 0], 0.0)
    _, _, _, no_axes = _scene(options=DisplayOptions(show_axes=False, show_grid=False))
    assert len(no_axes.grid_vertices) == 0 and not no_axes.show_axes_gizmo


# +90 degrees about x: the Y-up world's (x, y, z) is the Z-up world's (x, -z, y).
_Y_TO_Z = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def _z_up_scene(**kwargs: object):  # noqa: ANN202
    """The test skeleton's pose and ball turned to Z-up, drawn with up_axis="z"."""
    skeleton, fk, chain, _ = _scene()
    turned = FKResult(_Y_TO_Z @ fk.rotation_bone_to_world, fk.start_world @ _Y_TO_Z.T,
                      fk.end_world @ _Y_TO_Z.T)
    target = _Y_TO_Z @ np.array([8.0, 12.0, 1.0])
    return build_scene(skeleton, turned, chain, [target_handle(skeleton, target)],
                       up_axis="z", **kwargs)


def test_z_up_grid_lies_across_z_at_the_feet() -> None:
    """With Z up the grid lies in the x-y plane at the lowest point along z (the leg tip,
    z = -8), its lines on the grid spacing across x and y, with a red x and a green y axis."""
    scene = _z_up_scene()
    grid = scene.grid_vertices
    assert scene.floor_y == pytest.approx(-8.0) and scene.up_axis == "z"
    np.testing.assert_allclose(grid[:, 2], -8.0)
    np.testing.assert_allclose(scene.grid_centre[2], -8.0)
    assert np.ptp(grid[:, 0]) > 20 and np.ptp(grid[:, 1]) > 20
    multiples = grid[:, [0, 1]] / scene.grid_spacing
    np.testing.assert_allclose(multiples, np.round(multiples), atol=1e-9)
    colours = DisplayOptions().axis_colours
    red = grid[np.all(np.isclose(grid[:, 3:6], colours[0]), axis=1)]
    green = grid[np.all(np.isclose(grid[:, 3:6], colours[1]), axis=1)]
    assert len(red) == 2 and np.allclose(red[:, 1], 0.0) and np.ptp(red[:, 0]) > 20
    assert len(green) == 2 and np.allclose(green[:, 0], 0.0) and np.ptp(green[:, 1]) > 20


def test_z_up_scene_is_the_y_up_scene_turned() -> None:
    """Turning the pose to Z-up turns every drawn point, the grid and its centre with it."""
    _, _, _, y_scene = _scene()
    z_scene = _z_up_scene()
    assert y_scene.up_axis == "y"
    for name in ("bone_start", "bone_end", "joint_centre", "marker_centre", "grid_centre"):
        np.testing.assert_allclose(getattr(z_scene, name), getattr(y_scene, name) @ _Y_TO_Z.T,
                                   atol=1e-9, err_msg=name)
    y_grid, z_grid = y_scene.grid_vertices, z_scene.grid_vertices
    turned = {tuple(np.round(row, 9)) for row in y_grid[:, :3] @ _Y_TO_Z.T}
    assert turned == {tuple(np.round(row, 9)) for row in z_grid[:, :3]}
    given = _z_up_scene(floor_y=-3.0)
    np.testing.assert_allclose(given.grid_vertices[:, 2], -3.0)


def test_pick_radius_covers_every_bone() -> None:
    """The picking radius has one positive entry per skeleton bone, at least the drawn width."""
    skeleton, _, _, scene = _scene()
    assert scene.pick_radius.shape == (skeleton.n_bones,)
    assert np.all(scene.pick_radius[scene.bone_index] >= scene.bone_radius)


def test_no_chain_still_draws_skeleton_and_ball() -> None:
    """Without a chain the skeleton and the ball are drawn, and no effector line."""
    skeleton = _skeleton()
    fk = forward_kinematics(skeleton, np.zeros(skeleton.n_dofs))
    scene = build_scene(skeleton, fk, None,
                        [target_handle(skeleton, np.array([1.0, 2.0, 3.0]), "paused")])
    assert len(scene.bone_index) == 4 and len(scene.line_vertices) == 0
    assert np.all(np.isnan(scene.effector_world))
    np.testing.assert_allclose(scene.marker_centre, [[1, 2, 3]])


def test_any_number_of_handles_drawn_in_order() -> None:
    """Three handles (two balls and a pin) become the last three markers, in order, each in its
    own state's colour; the line goes to the first; framing includes every handle."""
    skeleton = _skeleton()
    fk = forward_kinematics(skeleton, np.zeros(skeleton.n_dofs))
    chain = build_chain(skeleton, "arm", "hand")
    handles = [
        Handle(HandleKind.BALL, np.array([8.0, 12.0, 1.0]), 0.5, "moving", 0),
        Handle(HandleKind.BALL, np.array([-3.0, 2.0, 0.0]), 0.4, "converged", 1),
        Handle(HandleKind.PIN, np.array([0.0, -8.0, 0.0]), 0.3, "unreachable", 2, False),
    ]
    scene = build_scene(skeleton, fk, chain, handles, hovered=Hit(HitKind.HANDLE, 1))
    colours = DisplayOptions().target_colours
    assert scene.handle_count == 3 and len(scene.marker_centre) == 5
    assert scene.marker_pin.tolist() == [False, False, True]  # the pin is drawn as a diamond
    np.testing.assert_allclose(scene.marker_centre[-3:], [h.centre_world for h in handles])
    np.testing.assert_allclose(scene.marker_radius[-3:], [0.5, 0.4, 0.3])
    np.testing.assert_allclose(scene.marker_colour[-3, :3], colours["moving"])
    np.testing.assert_allclose(scene.marker_colour[-1, :3], colours["unreachable"])
    assert scene.marker_colour[-2, :3].sum() > np.sum(colours["converged"]) + 0.1  # hovered
    np.testing.assert_allclose(scene.line_vertices[1, :3], [8, 12, 1])
    assert np.any(np.all(np.isclose(scene.framing_points, [-3.0, 2.0, 0.0]), axis=1))


MIXAMO_LIKE_BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 100 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT LeftUpLeg
  {
    OFFSET 10 -5 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 0 -45 0
    }
  }
  JOINT RightUpLeg
  {
    OFFSET -10 -5 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 0 -45 0
    }
  }
  JOINT Spine
  {
    OFFSET 0 12 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 0 30 0
    }
  }
}
MOTION
Frames: 1
Frame Time: 0.0333333
0 0 0 0 0 30 0 0 0 0 0 0 0 0 0
"""


def test_a_joint_with_several_children_is_drawn_to_each_child(tmp_path) -> None:  # noqa: ANN001
    """BVH hips with two legs and a spine (each at its own offset): three segments from the
    hips to each child joint (as Blender draws them), none toward their mean; a pick on the
    segment to the left leg is the hips."""
    from ikviewer.formats.bvh import read_bvh
    from ikviewer.viewer.camera import Ray
    from ikviewer.viewer.picking import pick
    from ikviewer.viewer.scene import bone_segments

    path = tmp_path / "mixamo_like.bvh"
    path.write_text(MIXAMO_LIKE_BVH)
    loaded = read_bvh(path)
    skeleton = loaded.skeleton
    fk = forward_kinematics(skeleton, loaded.motion.frames[0])
    scene = build_scene(skeleton, fk, None, [])
    hips = skeleton.index("Hips")
    mine = scene.bone_index == hips
    assert mine.sum() == 3
    heads = {tuple(np.round(end, 9)) for end in scene.bone_end[mine]}
    children = [skeleton.index(n) for n in ("LeftUpLeg", "RightUpLeg", "Spine")]
    assert heads == {tuple(np.round(fk.start_world[c], 9)) for c in children}
    np.testing.assert_allclose(scene.bone_start[mine], np.tile(fk.start_world[hips], (3, 1)))
    # The sides stay across each segment (the renderer's box needs it).
    along = scene.bone_end - scene.bone_start
    np.testing.assert_allclose(np.einsum("ij,ij->i", scene.bone_side, along), 0.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(scene.bone_side, axis=1), 1.0)
    # A ray through the middle of hips -> LeftUpLeg, from the front, picks the hips.
    middle = (fk.start_world[hips] + fk.start_world[children[0]]) / 2.0
    ray = Ray(middle + np.array([0.0, 0.0, 200.0]), np.array([0.0, 0.0, -1.0]))
    segments = bone_segments(skeleton, fk)
    hit = pick(ray, [], segments, scene.pick_radius)
    assert hit is not None and hit.id == hips
    # The ASF-style test skeleton (children start at the tail) keeps one segment per bone.
    _, _, _, plain = _scene()
    assert sorted(plain.bone_index) == sorted(set(plain.bone_index))
