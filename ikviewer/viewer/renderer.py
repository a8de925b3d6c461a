"""moderngl renderer: draws `SceneArrays` with instanced bones and spheres, lines and a grid.

Works on whatever framebuffer is bound (a window's default framebuffer or an offscreen
one); the caller chooses multisampling. Each instance kind is packed into one interleaved
float32 array and written to its buffer once per frame (buffers grow when needed), then
drawn with a single instanced call. OpenGL 3.3 core; shaders come from top-level shaders/.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import NamedTuple

import moderngl
import numpy as np

from ikviewer.errors import ResourceError
from ikviewer.resources import shader_path
from ikviewer.viewer.camera import OrbitCamera, look_at, orbit_to_world, perspective, up_vector
from ikviewer.viewer.scene import SceneArrays

# Icosphere levels: llvmpipe's cost grows with triangles, so the many small joints get 80
# triangles and the few markers the user looks at (target ball, effector, anchor) 320.
JOINT_SUBDIVISIONS = 1
MARKER_SUBDIVISIONS = 2
KEY_LIGHT_VIEW = np.array([-0.45, 0.75, 0.50]) / np.linalg.norm([-0.45, 0.75, 0.50])
# The shadow light's direction in the orbit frame (y up; `camera.orbit_to_world` turns it
# into the world of the scene's up axis).
SHADOW_LIGHT_ORBIT = np.array([0.12, -1.0, -0.08]) / np.linalg.norm([0.12, -1.0, -0.08])
SHADOW_ALPHA = 0.36
HIDDEN_MARKER_ALPHA = 0.45  # the ball, effector and anchor where something hides them
GIZMO_SIZE_PX = 84
GIZMO_MARGIN_PX = (14, 14)

_LOG_LINE = re.compile(r"^\s*\d+:(\d+)\(\d+\):\s*(.*)$|^\s*\d+\((\d+)\)\s*:\s*(.*)$")


# ---- meshes (numpy) --------------------------------------------------------------------
def octahedron_mesh() -> np.ndarray:
    """(24, 6) float32 rows (position xyz, face normal xyz) of the unit octahedral bone.

    Head at y=0, tail at y=1, widest square section (half-width 1) at y=0.1; 8 triangles,
    counter-clockwise seen from outside.
    """
    head, tail = np.array([0.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    ring = np.array([[1.0, 0.1, 0.0], [0.0, 0.1, 1.0], [-1.0, 0.1, 0.0], [0.0, 0.1, -1.0]])
    inside = np.array([0.0, 0.3, 0.0])
    rows = []
    for i in range(4):
        a, b = ring[i], ring[(i + 1) % 4]
        for tri in ((head, a, b), (tail, a, b)):
            p0, p1, p2 = tri
            normal = np.cross(p1 - p0, p2 - p0)
            if np.dot(normal, (p0 + p1 + p2) / 3.0 - inside) < 0.0:
                p1, p2, normal = p2, p1, -normal
            normal = normal / np.linalg.norm(normal)
            rows += [[*p, *normal] for p in (p0, p1, p2)]
    return np.array(rows, dtype="f4")


def icosphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit icosphere: vertices (v, 3) float32 and triangles (t, 3) int32, CCW outside."""
    phi = (1.0 + math.sqrt(5.0)) / 2.0
    verts = [
        [-1, phi, 0], [1, phi, 0], [-1, -phi, 0], [1, -phi, 0],
        [0, -1, phi], [0, 1, phi], [0, -1, -phi], [0, 1, -phi],
        [phi, 0, -1], [phi, 0, 1], [-phi, 0, -1], [-phi, 0, 1],
    ]
    faces = [
        [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
        [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
        [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
        [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
    ]
    points = [np.array(v, dtype=float) / np.linalg.norm(v) for v in verts]
    for _ in range(subdivisions):
        midpoint: dict[tuple[int, int], int] = {}

        def middle(i: int, j: int, midpoint: dict[tuple[int, int], int] = midpoint) -> int:
            key = (min(i, j), max(i, j))
            if key not in midpoint:
                m = points[i] + points[j]
                points.append(m / np.linalg.norm(m))
                midpoint[key] = len(points) - 1
            return midpoint[key]

        new_faces = []
        for a, b, c in faces:
            ab, bc, ca = middle(a, b), middle(b, c), middle(c, a)
            new_faces += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        faces = new_faces
    return np.array(points, dtype="f4"), np.array(faces, dtype="i4")


# ---- shaders -----------------------------------------------------------------------------
def _compile_error(message: str, stages: dict[str, Path]) -> ResourceError:
    """Turn the driver's log into "file:line: message" for the first error reported."""
    stage = None
    for line in message.splitlines():
        if line.strip() in stages:
            stage = line.strip()
            continue
        match = _LOG_LINE.match(line)
        if match and stage is not None:
            number = match.group(1) or match.group(3)
            text = match.group(2) or match.group(4)
            return ResourceError(f"{stages[stage]}:{number}: {text.strip()}")
    files = ", ".join(str(p) for p in stages.values())
    detail = " ".join(message.split())
    return ResourceError(f"cannot build the shader program from {files}: {detail}")


def load_program(ctx: moderngl.Context, vertex: str, fragment: str) -> moderngl.Program:
    """Compile and link a program from two files in shaders/, by name.

    Raises:
        ResourceError: a file is missing or fails to compile ("path:line: message").
    """
    paths = {"vertex_shader": shader_path(vertex), "fragment_shader": shader_path(fragment)}
    try:
        sources = {stage: path.read_text(encoding="utf-8") for stage, path in paths.items()}
    except (OSError, UnicodeDecodeError) as error:
        raise ResourceError(f"cannot read shader: {error}") from None
    try:
        return ctx.program(**sources)
    except moderngl.Error as error:
        raise _compile_error(str(error), paths) from None


def _mat(matrix: np.ndarray) -> bytes:
    """A numpy (4, 4) column-vector matrix as GLSL's column-major float32 bytes."""
    return np.ascontiguousarray(matrix.T, dtype="f4").tobytes()


class _InstanceBuffer:
    """A GL buffer written once per frame, grown (orphaned to a larger size) when needed."""

    def __init__(self, ctx: moderngl.Context, row_floats: int, rows: int = 64) -> None:
        self.row_bytes = 4 * row_floats
        self.buffer = ctx.buffer(reserve=self.row_bytes * rows, dynamic=True)
        self.count = 0

    def write(self, rows: np.ndarray) -> None:
        data = np.ascontiguousarray(rows, dtype="f4")
        size = data.nbytes
        if size > self.buffer.size:
            self.buffer.orphan(max(size, 2 * self.buffer.size))
        if size:
            self.buffer.write(data.tobytes())
        self.count = len(data)


def pin_diamond() -> tuple[np.ndarray, np.ndarray]:
    """The pins' shape: an octahedron (a diamond) with its 6 tips on the unit sphere
    (vertices double as normals, as the sphere shader expects; its pointed outline tells it
    from a ball), (6, 3) float32 vertices and (8, 3) int32 triangles, CCW seen from outside."""
    vertices = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
                        dtype=np.float32)
    faces = []
    for x in (0, 1):
        for y in (2, 3):
            for z in (4, 5):
                tri = (x, y, z)
                p0, p1, p2 = vertices[list(tri)]
                outward = np.dot(np.cross(p1 - p0, p2 - p0), p0 + p1 + p2) > 0
                faces.append(tri if outward else tri[::-1])
    return vertices, np.array(faces, dtype=np.int32)


class _SphereMesh:
    """An icosphere (or `shape`'s mesh) in GL buffers (vertices double as normals), drawn
    indexed."""

    def __init__(self, ctx: moderngl.Context, subdivisions: int,
                 shape: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        vertices, faces = icosphere(subdivisions) if shape is None else shape
        self.vertices = ctx.buffer(vertices.tobytes())
        self.indices = ctx.buffer(faces.tobytes())
        self.index_count = faces.size


class _SphereDraw(NamedTuple):
    """One instanced sphere draw: its VAO, mesh, instance buffer and pass."""

    vao: moderngl.VertexArray
    mesh: _SphereMesh
    instances: _InstanceBuffer
    shaded: bool



def shadows_visible(scene: SceneArrays, camera: OrbitCamera) -> bool:
    """Shadows are drawn only when asked for and seen from above the floor: from below, the
    floor's far side would show them printed over the body."""
    up = up_vector(scene.up_axis)
    return bool(scene.show_shadows) and float(camera.eye @ up) > float(scene.floor_y)

class Renderer:
    """Draws a scene with one instanced call per kind; owns the programs, meshes and buffers.

    Attributes:
        gizmo_margin_px: (x, y) of the corner axes gizmo from the window's bottom-left, in
            window pixels (move it clear of a side panel).
    """

    def __init__(self, ctx: moderngl.Context) -> None:
        """Load every shader and build the meshes. Raises ResourceError on a shader error."""
        self.ctx = ctx
        self.gizmo_margin_px = GIZMO_MARGIN_PX
        self._lit_bone = load_program(ctx, "bone.vert", "lit.frag")
        self._lit_sphere = load_program(ctx, "sphere.vert", "lit.frag")
        self._shadow_bone = load_program(ctx, "bone.vert", "shadow.frag")
        self._shadow_sphere = load_program(ctx, "sphere.vert", "shadow.frag")
        self._line = load_program(ctx, "line.vert", "line.frag")
        self._background = load_program(ctx, "background.vert", "background.frag")

        self._bone_mesh = ctx.buffer(octahedron_mesh().tobytes())
        self._bone_mesh_vertices = 24
        self._joint_mesh = _SphereMesh(ctx, JOINT_SUBDIVISIONS)
        self._marker_mesh = _SphereMesh(ctx, MARKER_SUBDIVISIONS)
        self._pin_mesh = _SphereMesh(ctx, 0, shape=pin_diamond())

        self._bones = _InstanceBuffer(ctx, 14)
        self._ghosts = _InstanceBuffer(ctx, 14)
        self._joints = _InstanceBuffer(ctx, 8)
        self._markers = _InstanceBuffer(ctx, 8, rows=4)
        self._pins = _InstanceBuffer(ctx, 8, rows=4)
        self._grid = _InstanceBuffer(ctx, 7, rows=512)
        self._lines = _InstanceBuffer(ctx, 7, rows=16)
        self._gizmo = ctx.buffer(self._gizmo_vertices().tobytes())
        self._last_grid: np.ndarray | None = None

        self._bone_vao = self._bone_vertex_array(self._lit_bone)
        self._ghost_vao = self._bone_vertex_array(self._lit_bone, instances=self._ghosts)
        self._shadow_bone_vao = self._bone_vertex_array(self._shadow_bone, shaded=False)
        self._sphere_vaos = [
            self._sphere_vertex_array(program, mesh, instances, shaded)
            for program, shaded in ((self._lit_sphere, True), (self._shadow_sphere, False))
            for mesh, instances in ((self._joint_mesh, self._joints),
                                    (self._marker_mesh, self._markers),
                                    (self._pin_mesh, self._pins))
        ]
        self._grid_vao = ctx.vertex_array(
            self._line, [(self._grid.buffer, "3f 4f", "in_position", "in_colour")]
        )
        self._lines_vao = ctx.vertex_array(
            self._line, [(self._lines.buffer, "3f 4f", "in_position", "in_colour")]
        )
        self._gizmo_vao = ctx.vertex_array(
            self._line, [(self._gizmo, "3f 4f", "in_position", "in_colour")]
        )
        self._background_vao = ctx.vertex_array(self._background, [])

    def _bone_vertex_array(
        self, program: moderngl.Program, shaded: bool = True,
        instances: _InstanceBuffer | None = None,
    ) -> moderngl.VertexArray:
        """Bone mesh + bone instances (the figure's, or `instances`, e.g. the ghosts'); the
        shadow pass skips normals and colours (padding)."""
        buffer = (instances or self._bones).buffer
        if shaded:
            mesh = (self._bone_mesh, "3f 3f", "in_position", "in_normal")
            layout = (buffer, "3f 3f 3f 1f 4f/i",
                      "in_start", "in_end", "in_side", "in_radius", "in_colour")
        else:
            mesh = (self._bone_mesh, "3f 3x4", "in_position")
            layout = (buffer, "3f 3f 3f 1f 4x4/i", "in_start", "in_end", "in_side", "in_radius")
        return self.ctx.vertex_array(program, [mesh, layout])

    def _sphere_vertex_array(
        self, program: moderngl.Program, mesh: _SphereMesh, instances: _InstanceBuffer,
        shaded: bool,
    ) -> _SphereDraw:
        """Sphere mesh (indexed) + sphere instances; the shadow pass skips colours."""
        if shaded:
            layout = (instances.buffer, "3f 1f 4f/i", "in_centre", "in_radius", "in_colour")
        else:
            layout = (instances.buffer, "3f 1f 4x4/i", "in_centre", "in_radius")
        vao = self.ctx.vertex_array(
            program,
            [(mesh.vertices, "3f", "in_position"), layout],
            index_buffer=mesh.indices,
            index_element_size=4,
        )
        return _SphereDraw(vao, mesh, instances, shaded)

    @staticmethod
    def _gizmo_vertices() -> np.ndarray:
        colours = [(0.95, 0.33, 0.33), (0.40, 0.85, 0.40), (0.40, 0.58, 1.0)]
        rows = []
        for axis, rgb in enumerate(colours):
            tip = np.zeros(3)
            tip[axis] = 1.0
            rows += [[0, 0, 0, *rgb, 1.0], [*tip, *rgb, 1.0]]
        return np.array(rows, dtype="f4")

    def upload(self, scene: SceneArrays) -> None:
        """Write this frame's instance arrays to the GPU: one buffer write per array."""
        self._bones.write(
            np.concatenate(
                [scene.bone_start, scene.bone_end, scene.bone_side,
                 scene.bone_radius[:, None], scene.bone_colour],
                axis=1,
            ).reshape(-1, 14)
        )
        pin = np.zeros(len(scene.marker_centre), dtype=bool)
        pin[len(pin) - len(scene.marker_pin):] = scene.marker_pin  # pins: diamonds, not balls
        for buffer, centre, radius, colour in (
            (self._joints, scene.joint_centre, scene.joint_radius, scene.joint_colour),
            (self._markers, scene.marker_centre[~pin], scene.marker_radius[~pin],
             scene.marker_colour[~pin]),
            (self._pins, scene.marker_centre[pin], scene.marker_radius[pin],
             scene.marker_colour[pin]),
        ):
            buffer.write(np.concatenate([centre, radius[:, None], colour], axis=1).reshape(-1, 8))
        ghosts = scene.ghosts
        self._ghosts.write(np.concatenate(
            [ghosts.start, ghosts.end, ghosts.side, ghosts.radius[:, None], ghosts.colour],
            axis=1).reshape(-1, 14))
        grid = scene.grid_vertices
        if self._last_grid is None or not np.array_equal(grid, self._last_grid):
            self._grid.write(grid)
            self._last_grid = np.array(grid)
        self._lines.write(scene.line_vertices)

    def render(
        self,
        scene: SceneArrays,
        camera: OrbitCamera,
        framebuffer_size_px: tuple[int, int],
        viewport_px: tuple[int, int],
    ) -> None:
        """Draw `scene` into the bound framebuffer (``ctx.fbo``), clearing it first.

        Args:
            scene: this frame's arrays.
            camera: the view.
            framebuffer_size_px: the framebuffer's size in pixels (HiDPI: larger than the
                window).
            viewport_px: the window's size in window pixels (the camera's coordinates).
        """
        ctx = self.ctx
        fb_w, fb_h = int(framebuffer_size_px[0]), int(framebuffer_size_px[1])
        pixel_scale = fb_h / max(float(viewport_px[1]), 1.0)
        aspect = max(float(viewport_px[0]), 1.0) / max(float(viewport_px[1]), 1.0)
        self.upload(scene)
        ctx.viewport = (0, 0, fb_w, fb_h)
        ctx.fbo.depth_mask = True
        ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE | moderngl.BLEND)
        if scene.background_gradient:
            ctx.clear(depth=1.0)
            self._background["u_top"].value = tuple(scene.background_top)
            self._background["u_bottom"].value = tuple(scene.background_bottom)
            self._background_vao.render(moderngl.TRIANGLES, vertices=3)
        else:
            ctx.clear(*scene.background_flat, 1.0, depth=1.0)

        view = camera.view_matrix()
        proj = camera.projection_matrix(aspect)
        up_world = up_vector(scene.up_axis)
        up_view = tuple(view[:3, :3] @ up_world)
        shapes = (self._lit_bone, self._lit_sphere, self._shadow_bone, self._shadow_sphere)
        for program in (*shapes, self._line):
            program["u_view"].write(_mat(view))
            program["u_proj"].write(_mat(proj))
        for program in shapes:
            program["u_flatten"].value = 1.0 if program in shapes[2:] else 0.0
            program["u_light_dir"].value = tuple(orbit_to_world(scene.up_axis)
                                                 @ SHADOW_LIGHT_ORBIT)
            program["u_up"].value = tuple(up_world)
            program["u_floor_height"].value = float(scene.floor_y)
        for program in shapes[:2]:
            program["u_up_view"].value = up_view
            program["u_key_view"].value = tuple(KEY_LIGHT_VIEW)
            program["u_alpha"].value = 1.0
        for program in shapes[2:]:
            program["u_shadow_alpha"].value = SHADOW_ALPHA

        # The floor first (grid, then shadows darkening it once), then the shapes over it.
        ctx.enable(moderngl.DEPTH_TEST | moderngl.BLEND)
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        if self._grid.count:
            ctx.fbo.depth_mask = False
            self._line["u_fade_centre"].value = tuple(scene.grid_centre)
            self._line["u_fade_radius"].value = float(scene.grid_fade_radius)
            ctx.line_width = 1.0 * pixel_scale
            self._grid_vao.render(moderngl.LINES, vertices=self._grid.count)
            ctx.fbo.depth_mask = True
        if shadows_visible(scene, camera):
            self._draw_shapes(shaded=False)
        ctx.disable(moderngl.BLEND)
        ctx.enable(moderngl.CULL_FACE)
        self._draw_shapes(shaded=True)
        self._draw_ghosts()
        self._draw_hidden_markers()

        ctx.disable(moderngl.CULL_FACE | moderngl.DEPTH_TEST)
        ctx.enable(moderngl.BLEND)
        self._line["u_fade_radius"].value = 1e30
        if self._lines.count:
            # The effector-to-target line stays visible through the bones.
            ctx.line_width = 2.0 * pixel_scale
            self._lines_vao.render(moderngl.LINES, vertices=self._lines.count)
        if scene.show_axes_gizmo:
            self._draw_gizmo(camera, pixel_scale, float(viewport_px[1]))

        ctx.line_width = 1.0
        ctx.fbo.depth_mask = True
        ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
        ctx.viewport = (0, 0, fb_w, fb_h)

    def _draw_shapes(self, shaded: bool) -> None:
        """One instanced call for all bones, one for the joints, one for the markers."""
        if self._bones.count:
            bones = self._bone_vao if shaded else self._shadow_bone_vao
            bones.render(
                moderngl.TRIANGLES, vertices=self._bone_mesh_vertices, instances=self._bones.count
            )
        for draw in self._sphere_vaos:
            if draw.shaded == shaded and draw.instances.count:
                draw.vao.render(moderngl.TRIANGLES, vertices=draw.mesh.index_count,
                                instances=draw.instances.count)

    def _draw_ghosts(self) -> None:
        """Onion-skin ghosts, see-through: the figure (drawn first) hides what is behind it,
        and without depth writes no ghost hides another."""
        if not self._ghosts.count:
            return
        ctx = self.ctx
        ctx.enable(moderngl.BLEND)
        ctx.fbo.depth_mask = False
        self._ghost_vao.render(moderngl.TRIANGLES, vertices=self._bone_mesh_vertices,
                               instances=self._ghosts.count)
        ctx.fbo.depth_mask = True
        ctx.disable(moderngl.BLEND)

    def _draw_hidden_markers(self) -> None:
        """The markers again, faintly, only where something in front hides them: the ball
        behind the body and the effector inside the ball stay visible."""
        ctx = self.ctx
        ctx.enable(moderngl.BLEND)
        ctx.fbo.depth_mask = False
        ctx.depth_func = ">"
        self._lit_sphere["u_alpha"].value = HIDDEN_MARKER_ALPHA
        for draw in self._sphere_vaos:
            if (draw.shaded and draw.mesh in (self._marker_mesh, self._pin_mesh)
                    and draw.instances.count):
                draw.vao.render(moderngl.TRIANGLES, vertices=draw.mesh.index_count,
                                instances=draw.instances.count)
        self._lit_sphere["u_alpha"].value = 1.0
        ctx.depth_func = "<"
        ctx.fbo.depth_mask = True
        ctx.disable(moderngl.BLEND)

    def _draw_gizmo(self, camera: OrbitCamera, pixel_scale: float, viewport_h: float) -> None:
        """World axes seen with the camera's orientation, in a small bottom-left viewport.

        Its side is GIZMO_SIZE_PX window pixels, at most 18% of the window's height.
        """
        size = int(round(min(GIZMO_SIZE_PX, 0.18 * viewport_h) * pixel_scale))
        x0 = int(round(self.gizmo_margin_px[0] * pixel_scale))
        y0 = int(round(self.gizmo_margin_px[1] * pixel_scale))
        offset = -camera.forward * 3.4
        view = look_at(offset, np.zeros(3), camera.up)
        self.ctx.disable(moderngl.DEPTH_TEST)
        self.ctx.viewport = (x0, y0, size, size)
        self._line["u_view"].write(_mat(view))
        self._line["u_proj"].write(_mat(perspective(40.0, 1.0, 0.1, 10.0)))
        self.ctx.line_width = 2.0 * pixel_scale
        self._gizmo_vao.render(moderngl.LINES, vertices=6)

    def release(self) -> None:
        """Free the GL objects (the context itself belongs to the caller)."""
        for obj in (
            self._bone_vao, self._shadow_bone_vao, self._ghost_vao,
            *(d.vao for d in self._sphere_vaos), self._grid_vao, self._lines_vao,
            self._gizmo_vao, self._background_vao,
            self._bone_mesh, self._joint_mesh.vertices, self._joint_mesh.indices,
            self._marker_mesh.vertices, self._marker_mesh.indices, self._gizmo,
            self._pin_mesh.vertices, self._pin_mesh.indices, self._pins.buffer,
            self._bones.buffer, self._joints.buffer, self._markers.buffer, self._grid.buffer,
            self._lines.buffer, self._ghosts.buffer, self._lit_bone, self._lit_sphere,
            self._shadow_bone, self._shadow_sphere, self._line, self._background,
        ):
            obj.release()
