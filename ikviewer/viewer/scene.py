"""Scene arrays (pure numpy): what to draw this frame, as instance arrays ready for the GPU.

`build_scene` turns a skeleton's forward kinematics, the IK chain and the target into flat
numpy arrays (bones, joint spheres, the target ball, lines, the ground grid); the renderer
uploads them once per frame and draws each kind with one instanced call. Sizes scale with
the skeleton (file units vary: CMU ~30 units tall, BVH often ~170 cm). Colours are RGBA in
[0, 1]; `DisplayOptions` holds them and the show/hide switches. The ground lies across the
world's up axis (`up_axis`: y or z, the document's), at the floor's height along it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ikviewer.kinematics.figure import body_points
from ikviewer.kinematics.fk import FKResult, forward_kinematics
from ikviewer.model.skeleton import Skeleton
from ikviewer.viewer.camera import orbit_to_world
from ikviewer.viewer.handles import Handle, HandleKind
from ikviewer.viewer.onion import GhostBones
from ikviewer.viewer.picking import Hit, HitKind

TARGET_STATES = ("converged", "moving", "unreachable", "paused")
GRID_HALF_EXTENT = 1.6  # grid half-width as a multiple of the skeleton size

Rgb = tuple[float, float, float]


def _default_target_colours() -> dict[str, Rgb]:
    return {
        "moving": (1.00, 0.80, 0.12),
        "converged": (0.28, 0.86, 0.40),
        "unreachable": (0.95, 0.24, 0.22),
        "paused": (0.62, 0.64, 0.68),
    }


@dataclass
class DisplayOptions:
    """What to show and how (colours RGB in [0, 1]; sizes as fractions of the skeleton size).

    Attributes:
        show_grid: draw the ground grid at the skeleton's feet.
        show_axes: draw the world axes (on the grid, and the corner gizmo).
        show_joints: draw a sphere at every joint.
        show_target_line: draw the line from the end effector to the target.
        show_shadows: draw the shapes' shadows on the floor (a light from above).
        background_gradient: a vertical gradient behind the scene instead of a flat colour
            (a full-screen pass: about 1 ms or more per frame on llvmpipe, so off by default;
            ``ikviewer render`` turns it on).
        bone_width: widest half-width of a bone as a fraction of its length.
        min_bone_radius: smallest bone half-width, fraction of the skeleton size.
        max_bone_radius: largest bone half-width, fraction of the skeleton size.
        joint_scale: joint sphere radius as a fraction of its bone's half-width.
        target_radius: target ball radius, fraction of the skeleton size.
        effector_radius: end-effector marker radius, fraction of the skeleton size.
        hover_lighten: how far hovered things move toward white (0..1).
    """

    show_grid: bool = True
    show_axes: bool = True
    show_joints: bool = True
    show_target_line: bool = True
    show_shadows: bool = True
    background_gradient: bool = False
    bone_width: float = 0.13
    min_bone_radius: float = 0.005
    max_bone_radius: float = 0.028
    joint_scale: float = 0.62
    target_radius: float = 0.027
    effector_radius: float = 0.010
    hover_lighten: float = 0.40
    bone_colour: Rgb = (0.56, 0.62, 0.72)
    joint_colour: Rgb = (0.40, 0.45, 0.54)
    chain_colour: Rgb = (0.96, 0.55, 0.18)
    chain_joint_colour: Rgb = (0.86, 0.45, 0.14)
    start_colour: Rgb = (1.00, 0.72, 0.52)
    end_colour: Rgb = (0.84, 0.36, 0.12)
    anchor_colour: Rgb = (0.35, 0.80, 0.92)
    effector_colour: Rgb = (1.00, 1.00, 1.00)
    target_colours: dict[str, Rgb] = field(default_factory=_default_target_colours)
    grid_colour: Rgb = (0.60, 0.63, 0.68)
    grid_alpha: float = 0.30
    grid_major_alpha: float = 0.55
    axis_colours: tuple[Rgb, Rgb, Rgb] = ((0.90, 0.30, 0.30), (0.35, 0.80, 0.35),
                                          (0.35, 0.50, 0.95))
    background_top: Rgb = (0.215, 0.235, 0.275)
    background_bottom: Rgb = (0.085, 0.092, 0.110)
    background_flat: Rgb = (0.135, 0.145, 0.170)


@dataclass(frozen=True)
class SceneArrays:
    """Everything the renderer draws this frame (world coordinates, file length units).

    Attributes:
        bone_index: (n,) int skeleton index of each drawn segment (zero-length bones are
            skipped; a joint drawn toward each of its children appears once per child).
        bone_start: (n, 3) head of each drawn bone.
        bone_end: (n, 3) tail of each drawn bone.
        bone_side: (n, 3) unit vector across each bone (turns with the bone's roll).
        bone_radius: (n,) widest half-width of each bone.
        bone_colour: (n, 4) RGBA.
        joint_centre: (m, 3) joint spheres (small, many: drawn with a lean mesh).
        joint_radius: (m,) radii.
        joint_colour: (m, 4) RGBA.
        marker_centre: (k, 3) the chain's anchor (start pivot) and end effector, if there is a
            chain, then every handle in order (the last `handle_count` rows).
        marker_radius: (k,) radii.
        marker_colour: (k, 4) RGBA.
        line_vertices: (2k, 7) xyz + RGBA, pairs of line ends (effector -> target, then the
            caller's extra lines: Balance's support polygon).
        grid_vertices: (2g, 7) xyz + RGBA, pairs: the ground grid and the world axes on it.
        grid_centre: (3,) where the grid fades from (its middle, at floor height).
        grid_fade_radius: distance over which the grid fades out.
        grid_spacing: grid cell size, file units.
        floor_y: the grid's height along `up_axis` (the ground the shadows fall on), file
            units.
        size: the skeleton's size used for every proportion (file units).
        pick_radius: (n_bones,) capsule radius per skeleton bone for `pick_bone`.
        effector_world: (3,) the end effector (tip of the chain's end bone), or NaN.
        target_world: (3,) the first handle's centre (NaN without handles).
        target_radius: the first handle's radius.
        framing_points: (p, 3) points the camera should fit (the body, `body_points`, and
            the handles).
        background_top: (3,) RGB of the top of the background gradient.
        background_bottom: (3,) RGB of its bottom.
        background_flat: (3,) RGB of the flat background (when there is no gradient).
        background_gradient: draw the gradient (else clear to `background_flat`).
        show_axes_gizmo: draw the corner axes gizmo.
        show_shadows: draw the shadows on the floor.
        handle_count: how many handles the markers end with.
        marker_pin: (handle_count,) True for the handles that are pins (drawn as diamonds,
            not balls; picked as the others).
        ghosts: onion-skin ghost bones (`ikviewer.viewer.onion`), drawn see-through.
        up_axis: the world's up axis, "y" or "z" (the grid lies across it, shadows fall
            along it).
        grid_key: what the grid was built from (`_grid_key`): a frame whose key is the same
            reuses the last frame's grid arrays.
    """

    bone_index: np.ndarray
    bone_start: np.ndarray
    bone_end: np.ndarray
    bone_side: np.ndarray
    bone_radius: np.ndarray
    bone_colour: np.ndarray
    joint_centre: np.ndarray
    joint_radius: np.ndarray
    joint_colour: np.ndarray
    marker_centre: np.ndarray
    marker_radius: np.ndarray
    marker_colour: np.ndarray
    line_vertices: np.ndarray
    grid_vertices: np.ndarray
    grid_centre: np.ndarray
    grid_fade_radius: float
    grid_spacing: float
    floor_y: float
    size: float
    pick_radius: np.ndarray
    effector_world: np.ndarray
    target_world: np.ndarray
    target_radius: float
    framing_points: np.ndarray
    background_top: np.ndarray
    background_bottom: np.ndarray
    show_axes_gizmo: bool
    show_shadows: bool = True
    background_flat: np.ndarray = field(default_factory=lambda: np.array([0.14, 0.15, 0.18]))
    background_gradient: bool = False
    handle_count: int = 0
    marker_pin: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    ghosts: GhostBones = field(default_factory=GhostBones.empty)
    up_axis: str = "y"
    grid_key: tuple = ()


def skeleton_size(skeleton: Skeleton) -> float:
    """Largest extent of the rest pose's bounding box (file units), > 0; cached per skeleton."""

    def build() -> float:
        fk = forward_kinematics(skeleton, np.zeros(skeleton.n_dofs))
        points = np.r_[fk.start_world, fk.end_world]
        extent = float(np.max(points.max(axis=0) - points.min(axis=0)))
        if not math.isfinite(extent) or extent <= 0.0:
            longest = max((b.length for b in skeleton.bones), default=0.0)
            extent = longest if longest > 0.0 else 1.0
        return extent

    return skeleton.cached("viewer.skeleton_size", build)


def nice_grid_spacing(size: float) -> float:
    """A 1-2-2.5-5 x 10^k cell size near an eighth of `size` (30 units -> 5, 170 cm -> 20)."""
    rough = max(size, 1e-12) / 8.0
    exponent = math.floor(math.log10(rough))
    base = 10.0**exponent
    mantissa = rough / base
    # Pick the step nearest in log scale.
    best = min((1.0, 2.0, 2.5, 5.0, 10.0), key=lambda m: abs(math.log(mantissa / m)))
    return best * base


def _rgba(rgb: Rgb | np.ndarray, alpha: float = 1.0) -> np.ndarray:
    return np.array([*rgb[:3], alpha], dtype=float)


def _lighten(rgba: np.ndarray, amount: float) -> np.ndarray:
    out = np.array(rgba, dtype=float)
    out[..., :3] = out[..., :3] + (1.0 - out[..., :3]) * amount
    return out


def _grid_key(centre_xz: np.ndarray, floor_y: float, size: float, options: DisplayOptions,
              up_axis: str) -> tuple:
    """Everything `_grid` reads: the grid cell under `centre_xz` (not the point itself, so a
    pose that moves within a cell keeps its grid), the floor, the size, the options it
    draws with and the up axis."""
    spacing = nice_grid_spacing(size)
    return (int(round(centre_xz[0] / spacing)), int(round(centre_xz[1] / spacing)),
            float(floor_y), float(size), up_axis, tuple(options.grid_colour),
            float(options.grid_alpha), float(options.grid_major_alpha),
            bool(options.show_axes), tuple(tuple(c) for c in options.axis_colours))


def _grid(
    centre_xz: np.ndarray, floor_y: float, size: float, options: DisplayOptions,
    up_axis: str = "y",
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Grid and floor-axis line vertices (2g, 7), the grid centre, fade radius and spacing.

    Built in the orbit frame (`camera.orbit_to_world`: y up, the floor across x and z;
    `centre_xz` and `floor_y` are in it), then turned into the world of `up_axis`. Reads
    only what `_grid_key` holds.
    """
    to_world = orbit_to_world(up_axis)
    spacing = nice_grid_spacing(size)
    cells = int(math.ceil(GRID_HALF_EXTENT * size / spacing))
    ix0, iz0 = _grid_key(centre_xz, floor_y, size, options, up_axis)[:2]
    x_index = np.arange(ix0 - cells, ix0 + cells + 1)
    z_index = np.arange(iz0 - cells, iz0 + cells + 1)
    x_min, x_max = x_index[0] * spacing, x_index[-1] * spacing
    z_min, z_max = z_index[0] * spacing, z_index[-1] * spacing
    centre = np.array([ix0 * spacing, floor_y, iz0 * spacing])
    minor = _rgba(options.grid_colour, options.grid_alpha)
    major = _rgba(options.grid_colour, options.grid_major_alpha)
    rows: list[np.ndarray] = []

    def add(ends: np.ndarray, colours: np.ndarray) -> None:
        # ends (k, 2, 3), colours (k, 4) -> (2k, 7)
        k = len(ends)
        if k:
            rows.append(np.c_[ends.reshape(2 * k, 3), np.repeat(colours, 2, axis=0)])

    skip_x_axis = options.show_axes and z_index[0] <= 0 <= z_index[-1]
    skip_z_axis = options.show_axes and x_index[0] <= 0 <= x_index[-1]
    zs = z_index[~((z_index == 0) & skip_x_axis)]
    xs = x_index[~((x_index == 0) & skip_z_axis)]
    # Lines along x at each z, then lines along z at each x; every fifth line is major.
    along_x = np.zeros((len(zs), 2, 3))
    along_x[:, 0] = np.c_[np.full(len(zs), x_min), np.full(len(zs), floor_y), zs * spacing]
    along_x[:, 1] = np.c_[np.full(len(zs), x_max), np.full(len(zs), floor_y), zs * spacing]
    add(along_x, np.where((zs % 5 == 0)[:, None], major, minor))
    along_z = np.zeros((len(xs), 2, 3))
    along_z[:, 0] = np.c_[xs * spacing, np.full(len(xs), floor_y), np.full(len(xs), z_min)]
    along_z[:, 1] = np.c_[xs * spacing, np.full(len(xs), floor_y), np.full(len(xs), z_max)]
    add(along_z, np.where((xs % 5 == 0)[:, None], major, minor))
    if options.show_axes:
        # The two world axes across the floor in their colours (x red, and z blue when y is
        # up, y green when z is; up is shown by the corner gizmo).
        across = int(np.flatnonzero(np.abs(to_world[:, 2]) > 0.5)[0])  # orbit z's world axis
        red, other = (_rgba(options.axis_colours[0], 0.9),
                      _rgba(options.axis_colours[across], 0.9))
        if skip_x_axis:
            add(np.array([[[x_min, floor_y, 0.0], [x_max, floor_y, 0.0]]]), red[None])
        if skip_z_axis:
            add(np.array([[[0.0, floor_y, z_min], [0.0, floor_y, z_max]]]), other[None])
    vertices = np.concatenate(rows) if rows else np.zeros((0, 7))
    vertices[:, :3] = vertices[:, :3] @ to_world.T
    return vertices, to_world @ centre, cells * spacing, spacing


class _SkeletonTables(NamedTuple):
    """Per-skeleton constants the scene needs every frame (cached on the skeleton)."""

    side_local: np.ndarray  # (n, 3) unit vector across each bone, in the bone's frame
    leaves: np.ndarray  # (n,) bool: bones without children and with a length
    longest_child: np.ndarray  # (n,) int: for zero-length bones with children, else -1


def _tables(skeleton: Skeleton) -> _SkeletonTables:
    def build() -> _SkeletonTables:
        n = skeleton.n_bones
        side_local = np.zeros((n, 3))
        lengths = np.array([b.length * np.linalg.norm(b.direction) for b in skeleton.bones])
        longest = np.full(n, -1)
        for bone in skeleton.bones:
            direction = bone.direction
            axis = np.zeros(3)
            axis[int(np.argmin(np.abs(direction)))] = 1.0
            side = axis - np.dot(axis, direction) * direction
            norm = np.linalg.norm(side)
            side_local[bone.index] = side / norm if norm > 1e-9 else [1.0, 0.0, 0.0]
            if lengths[bone.index] <= 0.0 and bone.children:
                longest[bone.index] = max(bone.children, key=lambda c: lengths[c])
        leaves = np.array([not b.children for b in skeleton.bones]) & (lengths > 0.0)
        return _SkeletonTables(side_local, leaves, longest)

    return skeleton.cached("viewer.scene_tables", build)


class BoneSegments(NamedTuple):
    """The drawn (and picked) bone segments of a pose.

    A joint whose children do not start at its tail (a BVH hips or spine with legs and a
    spine, each child at its own offset) is drawn as one segment from the joint to each
    child joint, as Blender does, instead of one bone toward the mean of its children.

    Attributes:
        bone: (m,) skeleton index each segment belongs to (its colour and its pick).
        start: (m, 3) segment starts, world.
        end: (m, 3) segment ends, world.
    """

    bone: np.ndarray
    start: np.ndarray
    end: np.ndarray


def _split_joints(skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray]:
    """(parent, child) index pairs of the joints drawn as a segment to each child."""

    def build() -> tuple[np.ndarray, np.ndarray]:
        fk = forward_kinematics(skeleton, np.zeros(skeleton.n_dofs))
        tolerance = 1e-6 * skeleton_size(skeleton)
        parents: list[int] = []
        children: list[int] = []
        for bone in skeleton.bones:
            if len(bone.children) < 2:
                continue
            gaps = np.linalg.norm(fk.start_world[list(bone.children)]
                                  - fk.end_world[bone.index], axis=1)
            if np.any(gaps > tolerance):
                parents.extend([bone.index] * len(bone.children))
                children.extend(bone.children)
        return np.array(parents, dtype=int), np.array(children, dtype=int)

    return skeleton.cached("viewer.split_joints", build)


def bone_segments(skeleton: Skeleton, fk: FKResult) -> BoneSegments:
    """The segments to draw and pick for the pose `fk` (zero-length ones left out)."""
    starts = np.asarray(fk.start_world, dtype=float)
    ends = np.asarray(fk.end_world, dtype=float)
    parents, children = _split_joints(skeleton)
    whole = np.ones(skeleton.n_bones, dtype=bool)
    whole[parents] = False
    index = np.r_[np.flatnonzero(whole), parents].astype(int)
    seg_start = np.r_[starts[whole], starts[parents]]
    seg_end = np.r_[ends[whole], starts[children]]
    keep = np.linalg.norm(seg_end - seg_start, axis=1) > 1e-6 * skeleton_size(skeleton)
    return BoneSegments(index[keep], seg_start[keep], seg_end[keep])


def _bone_colours(
    n: int, chain: object | None, hovered_bone: int | None, options: DisplayOptions
) -> tuple[np.ndarray, np.ndarray]:
    """(n, 4) bone and (n, 4) joint colours: rest, chain (start and end marked), hovered."""
    colours = np.tile(_rgba(options.bone_colour), (n, 1))
    joint_colours = np.tile(_rgba(options.joint_colour), (n, 1))
    chain_bones = np.asarray(getattr(chain, "bone_indices", ()), dtype=int)
    if chain is not None and chain_bones.size:
        colours[chain_bones] = _rgba(options.chain_colour)
        joint_colours[chain_bones] = _rgba(options.chain_joint_colour)
        colours[int(chain.start)] = _rgba(options.start_colour)
        colours[int(chain.end)] = _rgba(options.end_colour)
    if hovered_bone is not None and 0 <= hovered_bone < n:
        colours[hovered_bone] = _lighten(colours[hovered_bone], options.hover_lighten)
        joint_colours[hovered_bone] = _lighten(joint_colours[hovered_bone], options.hover_lighten)
    return colours, joint_colours


def _joint_spheres(
    tables: _SkeletonTables, starts: np.ndarray, ends: np.ndarray, radius_all: np.ndarray,
    joint_colours: np.ndarray, size: float, options: DisplayOptions,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Spheres at each bone's head and at each leaf's tail, one per place (the largest)."""
    head_radius = radius_all * options.joint_scale
    # A zero-length bone (a root) borrows the size of its longest child.
    borrow = tables.longest_child >= 0
    head_radius[borrow] = head_radius[tables.longest_child[borrow]]
    leaves = tables.leaves
    centres = np.r_[starts, ends[leaves]]
    radii = np.r_[head_radius, head_radius[leaves] * 0.8]
    colours = np.r_[joint_colours, joint_colours[leaves]]
    keys = np.round(centres / (size * 1e-4)).astype(np.int64)
    order = np.argsort(-radii, kind="stable")  # first occurrence of a place = its largest
    _, first = np.unique(keys[order], axis=0, return_index=True)
    keep = np.sort(order[first])
    return centres[keep], radii[keep], colours[keep]


def target_handle(
    skeleton: Skeleton, target_world: np.ndarray, state: str = "moving",
    options: DisplayOptions | None = None, goal: int = -1,
) -> Handle:
    """A target ball at `target_world` with the drawn size `options` give for `skeleton`."""
    options = options or DisplayOptions()
    return Handle(HandleKind.BALL, np.asarray(target_world, dtype=float).reshape(3),
                  options.target_radius * skeleton_size(skeleton), _check_state(state), goal)


def _bone_instances(skeleton: Skeleton, fk: FKResult, options: DisplayOptions
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(bone index, start, end, side, radius) of the drawn segments of the pose `fk`."""
    size = skeleton_size(skeleton)
    tables = _tables(skeleton)
    segments = bone_segments(skeleton, fk)
    drawn = segments.bone
    along = segments.end - segments.start
    seg_length = np.linalg.norm(along, axis=1)
    seg_radius = np.clip(options.bone_width * seg_length, options.min_bone_radius * size,
                         options.max_bone_radius * size)
    sides = np.einsum("nij,nj->ni", fk.rotation_bone_to_world[drawn], tables.side_local[drawn])
    # A segment toward a child is not along the bone's own direction: keep its side across it.
    unit = along / np.maximum(seg_length, 1e-300)[:, None]
    sides -= np.einsum("ni,ni->n", sides, unit)[:, None] * unit
    side_norm = np.linalg.norm(sides, axis=1)
    fallback = np.cross(unit, np.eye(3)[np.argmin(np.abs(unit), axis=1)])
    sides = np.where((side_norm > 1e-6)[:, None], sides / np.maximum(side_norm, 1e-300)[:, None],
                     fallback / np.maximum(np.linalg.norm(fallback, axis=1), 1e-300)[:, None])
    return drawn, segments.start, segments.end, sides, seg_radius


def ghost_segments(skeleton: Skeleton, fk: FKResult, options: DisplayOptions | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(start, end, side, radius) of the pose `fk`'s drawn bones, for onion-skin ghosts."""
    _, start, end, side, radius = _bone_instances(skeleton, fk, options or DisplayOptions())
    return start, end, side, radius


def _check_state(state: object) -> str:
    name = str(getattr(state, "value", state))
    if name not in TARGET_STATES:
        raise ValueError(f"target state must be one of {TARGET_STATES}, got {state!r}")
    return name


def build_scene(
    skeleton: Skeleton,
    fk: FKResult,
    chain: object | None,
    handles: Sequence[Handle],
    hovered: Hit | None = None,
    options: DisplayOptions | None = None,
    floor_y: float | None = None,
    ghosts: GhostBones | None = None,
    extra_lines: np.ndarray | None = None,
    up_axis: str = "y",
    previous: SceneArrays | None = None,
) -> SceneArrays:
    """The instance arrays for one frame.

    Args:
        skeleton: the skeleton drawn.
        fk: forward kinematics of the pose drawn.
        chain: the IK chain (`ikviewer.ik.Chain`: ``bone_indices``, ``start``, ``end``), or None.
        handles: the handles to draw (target balls, pins), any number; the first is "the
            target" the line from the effector goes to.
        hovered: what the mouse is over (a bone or a handle, lightened), or None.
        options: colours, sizes and switches (defaults when None).
        floor_y: height of the ground (grid and shadows) along `up_axis`, file units; None:
            the lowest point of this pose along it.
        ghosts: onion-skin ghosts to draw (None: none).
        extra_lines: (2k, 7) more line ends (xyz + RGBA pairs) to draw, or None.
        up_axis: the world's up axis, "y" or "z" (the document's `up_axis`).
        previous: the last frame's arrays: its grid is reused (the same arrays) when this
            frame's would be built from the same `_grid_key` (rebuilt every frame, the grid
            was the largest part of the scene's time).

    Raises:
        ValueError: a handle with an unknown colour state.
    """
    options = options or DisplayOptions()
    hovered_bone = hovered.id if hovered is not None and hovered.kind is HitKind.BONE else None
    hovered_handle = (hovered.id if hovered is not None and hovered.kind is HitKind.HANDLE
                      else None)
    size = skeleton_size(skeleton)
    tables = _tables(skeleton)
    starts = np.asarray(fk.start_world, dtype=float)
    ends = np.asarray(fk.end_world, dtype=float)
    lengths = np.linalg.norm(ends - starts, axis=1)
    radius_all = np.clip(
        options.bone_width * lengths, options.min_bone_radius * size, options.max_bone_radius * size
    )
    colours, joint_colours = _bone_colours(skeleton.n_bones, chain, hovered_bone, options)
    drawn, seg_start, seg_end, sides, seg_radius = _bone_instances(skeleton, fk, options)

    if options.show_joints:
        joints = _joint_spheres(tables, starts, ends, radius_all, joint_colours, size, options)
    else:
        joints = (np.zeros((0, 3)), np.zeros(0), np.zeros((0, 4)))

    # Markers: the chain's anchor and effector, then every handle (in the list's order).
    marker_centre: list[np.ndarray] = []
    marker_radius: list[float] = []
    marker_colour: list[np.ndarray] = []
    for index, handle in enumerate(handles):
        colour = _rgba(options.target_colours[_check_state(handle.state)])
        if index == hovered_handle:
            colour = _lighten(colour, options.hover_lighten)
        marker_centre.append(np.asarray(handle.centre_world, dtype=float).reshape(3))
        marker_radius.append(float(handle.radius))
        marker_colour.append(colour)
    target = marker_centre[0] if handles else np.full(3, np.nan)
    target_radius = marker_radius[0] if handles else options.target_radius * size
    effector = np.full(3, np.nan)
    line_vertices = np.zeros((0, 7))
    if chain is not None and len(getattr(chain, "bone_indices", ())):
        effector = ends[int(chain.end)].copy()
        anchor_radius = max(float(radius_all[int(chain.start)]) * 1.05,
                            options.effector_radius * size)
        marker_centre[:0] = [starts[int(chain.start)], effector]
        marker_radius[:0] = [anchor_radius, options.effector_radius * size]
        marker_colour[:0] = [_rgba(options.anchor_colour), _rgba(options.effector_colour)]
        if options.show_target_line and handles:
            line_colour = np.array([*marker_colour[2][:3], 0.9])
            line_vertices = np.array([[*effector, *line_colour], [*target, *line_colour]])
    if extra_lines is not None and len(extra_lines):
        line_vertices = np.concatenate([line_vertices, np.asarray(extra_lines, dtype=float)
                                        .reshape(-1, 7)])
    points = body_points(fk)  # (a root left at the origin under walking hips: not framed)
    finite = points[np.all(np.isfinite(points), axis=1)]
    to_world = orbit_to_world(up_axis)
    finite_orbit = finite @ to_world  # the points in the orbit frame: y up
    if floor_y is None:
        floor_y = float(finite_orbit[:, 1].min()) if len(finite) else 0.0
    floor_y = float(floor_y)
    centre_xz = finite_orbit[:, [0, 2]].mean(axis=0) if len(finite) else np.zeros(2)
    grid_key: tuple = ()
    if options.show_grid:
        grid_key = _grid_key(centre_xz, floor_y, size, options, up_axis)
        if previous is not None and previous.grid_key == grid_key:
            grid_vertices, grid_centre = previous.grid_vertices, previous.grid_centre
            fade, spacing = previous.grid_fade_radius, previous.grid_spacing
        else:
            grid_vertices, grid_centre, fade, spacing = _grid(centre_xz, floor_y, size,
                                                              options, up_axis)
    else:
        grid_vertices, spacing = np.zeros((0, 7)), nice_grid_spacing(size)
        grid_centre = to_world @ np.array([centre_xz[0], floor_y, centre_xz[1]])
        fade = 1.0

    return SceneArrays(
        bone_index=drawn,
        bone_start=seg_start,
        bone_end=seg_end,
        bone_side=sides,
        bone_radius=seg_radius,
        bone_colour=colours[drawn],
        joint_centre=joints[0],
        joint_radius=joints[1],
        joint_colour=joints[2],
        marker_centre=np.array(marker_centre).reshape(-1, 3),
        marker_radius=np.array(marker_radius, dtype=float),
        marker_colour=np.array(marker_colour).reshape(-1, 4),
        line_vertices=line_vertices,
        grid_vertices=grid_vertices,
        grid_centre=grid_centre,
        grid_fade_radius=float(fade),
        grid_spacing=float(spacing),
        floor_y=floor_y,
        size=size,
        pick_radius=np.maximum(radius_all * 1.4, options.min_bone_radius * size * 2.0),
        effector_world=effector,
        target_world=target,
        target_radius=target_radius,
        framing_points=np.vstack([finite, *(np.reshape(h.centre_world, (1, 3)) for h in handles)]),
        handle_count=len(handles),
        marker_pin=np.array([h.kind is HandleKind.PIN for h in handles], dtype=bool),
        background_top=np.array(options.background_top, dtype=float),
        background_bottom=np.array(options.background_bottom, dtype=float),
        show_axes_gizmo=options.show_axes,
        show_shadows=options.show_shadows,
        background_flat=np.array(options.background_flat, dtype=float),
        background_gradient=options.background_gradient,
        ghosts=ghosts if ghosts is not None else GhostBones.empty(),
        up_axis=up_axis,
        grid_key=grid_key,
    )
