"""Offscreen render tests on a headless EGL context: what is drawn lands where the camera says."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from ikviewer.errors import ResourceError
from ikviewer.viewer import renderer as renderer_module
from ikviewer.viewer.camera import OrbitCamera
from ikviewer.viewer.document import Document
from ikviewer.viewer.handles import Handle, HandleKind
from ikviewer.viewer.renderer import (
    Renderer,
    _compile_error,
    _InstanceBuffer,
    icosphere,
    load_program,
    octahedron_mesh,
    pin_diamond,
)
from ikviewer.viewer.scene import DisplayOptions, SceneArrays, build_scene, target_handle

SIZE = (640, 360)


@pytest.fixture(scope="module")
def ctx() -> Iterator[object]:
    """A standalone EGL context, or a clean skip when this machine has none."""
    moderngl = pytest.importorskip("moderngl")
    try:
        context = moderngl.create_standalone_context(require=330, backend="egl")
    except Exception as error:  # noqa: BLE001 - any failure means "no headless GL here"
        pytest.skip(f"no headless OpenGL 3.3 (EGL) context: {error}")
    yield context
    context.release()


@pytest.fixture(scope="module")
def renderer(ctx: object) -> Iterator[Renderer]:
    """One renderer shared by the tests (shaders compiled once)."""
    made = Renderer(ctx)
    yield made
    made.release()


@pytest.fixture(scope="module")
def document() -> Document:
    """The built-in skeleton with its default arm chain, the ball a little in front of and
    inside the hand (so that the hand does not cover it)."""
    document = Document.open()
    document.set_target(document.effector_world() + np.array([1.0, 0.4, 1.0]))
    return document


def _draw(ctx: object, renderer: Renderer, scene: SceneArrays, camera: OrbitCamera,
          size: tuple[int, int] = SIZE, viewport: tuple[int, int] | None = None,
          samples: int = 0) -> np.ndarray:
    from ikviewer.viewer.offscreen import OffscreenTarget

    target = OffscreenTarget(ctx, size, samples)
    target.use()
    renderer.render(scene, camera, size, viewport or size)
    image = target.read_rgb().astype(int)
    target.release()
    return image


def _scene(document: Document, state: str = "moving", **kwargs: object) -> SceneArrays:
    options = kwargs.pop("options", None)
    ball = target_handle(document.skeleton, document.target_world, state, options)
    return build_scene(document.skeleton, document.fk(), document.chain, [ball],
                       options=options, **kwargs)


def _camera(scene: SceneArrays, size: tuple[int, int] = SIZE) -> OrbitCamera:
    camera = OrbitCamera()
    camera.frame_points(scene.framing_points, aspect=size[0] / size[1])
    return camera


def _pixel(image: np.ndarray, screen: np.ndarray) -> np.ndarray:
    x, y = int(screen[0]), int(screen[1])
    return image[y, x]


def _patch(image: np.ndarray, screen: np.ndarray) -> np.ndarray:
    """(9, 3) the 3x3 pixels around a screen position (thin shapes cover few pixels)."""
    x, y = int(screen[0]), int(screen[1])
    return image[y - 1:y + 2, x - 1:x + 2].reshape(-1, 3)


def _without_bones(scene: SceneArrays) -> SceneArrays:
    """The same scene with no bones and no joints, only the ball: the background reference."""
    return dataclasses.replace(
        scene,
        bone_index=scene.bone_index[:0], bone_start=scene.bone_start[:0],
        bone_end=scene.bone_end[:0], bone_side=scene.bone_side[:0],
        bone_radius=scene.bone_radius[:0], bone_colour=scene.bone_colour[:0],
        joint_centre=scene.joint_centre[:0], joint_radius=scene.joint_radius[:0],
        joint_colour=scene.joint_colour[:0], marker_centre=scene.marker_centre[-1:],
        marker_radius=scene.marker_radius[-1:], marker_colour=scene.marker_colour[-1:],
        line_vertices=scene.line_vertices[:0], show_shadows=False,
    )


def test_meshes_are_closed_and_outward() -> None:
    """The bone has 8 outward triangles; the spheres 80 and 320 outward unit-sphere triangles."""
    bone = octahedron_mesh()
    assert bone.shape == (24, 6)
    tris = bone[:, :3].reshape(8, 3, 3)
    normals = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    centroids = tris.mean(axis=1) - [0, 0.3, 0]
    assert np.all(np.einsum("ij,ij->i", normals, centroids) > 0)
    np.testing.assert_allclose(bone[:, 3:].reshape(8, 3, 3)[:, 0],
                               normals / np.linalg.norm(normals, axis=1)[:, None], atol=1e-6)
    for level, triangles in [(1, 80), (2, 320)]:
        vertices, faces = icosphere(level)
        assert faces.shape == (triangles, 3)
        np.testing.assert_allclose(np.linalg.norm(vertices, axis=1), 1.0, atol=1e-6)
        v = vertices[faces]
        outward = np.einsum("ij,ij->i", np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]),
                            v.mean(axis=1))
        assert np.all(outward > 0)


def test_ball_appears_where_the_camera_projects_it(ctx: object, renderer: Renderer,
                                                   document: Document) -> None:
    """The ball's projected centre shows the moving colour; background a few radii above."""
    scene = _scene(document)
    camera = _camera(scene)
    image = _draw(ctx, renderer, scene, camera)
    centre = camera.project(document.target_world, SIZE).screen_px
    r, g, b = _pixel(image, centre)
    assert r > 170 and g > 130 and b < 90, (r, g, b)  # yellow, lit
    radius_px = (camera.project(document.target_world + camera._basis()[1] * scene.target_radius,
                                SIZE).screen_px - centre)[1]
    away = centre + [0, 4 * radius_px]  # radius_px < 0: upward on screen
    r, g, b = _pixel(image, away)
    assert max(r, g, b) < 90 and max(r, g, b) - min(r, g, b) < 25, (r, g, b)


def test_ball_colour_follows_state(ctx: object, renderer: Renderer, document: Document) -> None:
    """Converged draws the ball green, unreachable red, at the projected centre."""
    for state, check in [("converged", lambda r, g, b: g > r + 60 and g > b + 60),
                         ("unreachable", lambda r, g, b: r > g + 80 and r > b + 80)]:
        scene = _scene(document, state)
        camera = _camera(scene)
        pixel = _pixel(_draw(ctx, renderer, scene, camera),
                       camera.project(document.target_world, SIZE).screen_px)
        assert check(*pixel), (state, pixel)


def test_bones_appear_at_projected_midpoints(ctx: object, renderer: Renderer,
                                             document: Document) -> None:
    """Every long bone changes the pixel at its projected midpoint versus the empty scene."""
    scene = _scene(document)
    camera = _camera(scene)
    full = _draw(ctx, renderer, scene, camera)
    empty = _draw(ctx, renderer, _without_bones(scene), camera)
    mids = (scene.bone_start + scene.bone_end) / 2
    screen = camera.project(mids, SIZE).screen_px
    ends = camera.project(np.r_[scene.bone_start, scene.bone_end], SIZE).screen_px
    length_px = np.linalg.norm(ends[: len(mids)] - ends[len(mids):], axis=1)
    checked = 0
    for k in np.flatnonzero(length_px > 12):
        diff = np.abs(_patch(full, screen[k]) - _patch(empty, screen[k])).max()
        assert diff > 30, document.skeleton.bones[scene.bone_index[k]].name
        checked += 1
    assert checked >= 15


def test_chain_colour_differs_from_the_rest(ctx: object, renderer: Renderer,
                                            document: Document) -> None:
    """The chain's upper arm is warm orange on screen, the other arm cool grey-blue."""
    scene = _scene(document)
    camera = _camera(scene)
    image = _draw(ctx, renderer, scene, camera)
    skeleton = document.skeleton
    fk = document.fk()

    def mid_pixel(name: str) -> np.ndarray:
        i = skeleton.index(name)
        return _pixel(image, camera.project((fk.start_world[i] + fk.end_world[i]) / 2,
                                            SIZE).screen_px)

    assert "rhumerus" in document.chain.names and "lhumerus" not in document.chain.names
    r, g, b = mid_pixel("rhumerus")
    assert r > b + 80, (r, g, b)
    r, g, b = mid_pixel("lhumerus")
    assert b >= r - 5, (r, g, b)


def test_a_hidden_ball_shows_through_what_hides_it(ctx: object, renderer: Renderer,
                                                  document: Document,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """A (green) ball right behind the spine tints the spine's pixels green; without the
    see-through pass those pixels are the spine's own grey."""
    skeleton, fk = document.skeleton, document.fk()
    spine = skeleton.index("lowerback")
    middle = (fk.start_world[spine] + fk.end_world[spine]) / 2
    camera = _camera(_scene(document))
    behind = middle + camera.forward * 2.0  # 2 units further from the eye, same pixel
    scene = build_scene(skeleton, fk, document.chain,
                        [target_handle(skeleton, behind, "converged")])
    centre = camera.project(behind, SIZE).screen_px
    r, g, b = _pixel(_draw(ctx, renderer, scene, camera), centre)
    monkeypatch.setattr(renderer_module, "HIDDEN_MARKER_ALPHA", 0.0)
    r0, g0, b0 = _pixel(_draw(ctx, renderer, scene, camera), centre)
    assert b0 >= g0 >= r0, (r0, g0, b0)  # the grey-blue spine
    assert (g - r) > (g0 - r0) + 25 and (g - b) > (g0 - b0) + 25, ((r, g, b), (r0, g0, b0))


def test_resize_changes_output_size(ctx: object, document: Document) -> None:
    """Rendering at another size gives an image of that size, ball still at its projection."""
    from ikviewer.viewer.offscreen import render_document

    for size in [(320, 240), (500, 180)]:
        rendered = render_document(ctx, document, "moving", size, samples=4)
        assert rendered.image_rgb.shape == (size[1], size[0], 3)
        centre = rendered.camera.project(document.target_world, size).screen_px
        r, g, b = _pixel(rendered.image_rgb.astype(int), centre)
        assert r > 150 and b < 100


def test_hidpi_framebuffer_scales_positions(ctx: object, renderer: Renderer,
                                            document: Document) -> None:
    """A framebuffer twice the window size draws the ball at twice the window coordinates."""
    scene = _scene(document)
    camera = _camera(scene)
    viewport = SIZE
    big = (SIZE[0] * 2, SIZE[1] * 2)
    image = _draw(ctx, renderer, scene, camera, size=big, viewport=viewport)
    centre = camera.project(document.target_world, viewport).screen_px * 2
    r, g, b = _pixel(image, centre)
    assert r > 170 and b < 90


def test_grid_drawn_below_the_skeleton(ctx: object, renderer: Renderer,
                                       document: Document) -> None:
    """Turning the grid off changes pixels below the feet; the grid is brighter than the floor."""
    scene = _scene(document)
    camera = _camera(scene)
    with_grid = _draw(ctx, renderer, scene, camera)
    without = _draw(ctx, renderer, _scene(document, options=DisplayOptions(show_grid=False)),
                    camera)
    feet_row = int(camera.project([*scene.grid_centre], SIZE).screen_px[1])
    band = slice(feet_row, SIZE[1])
    changed = np.abs(with_grid[band] - without[band]).max(axis=2) > 12
    assert changed.mean() > 0.01
    assert (with_grid[band].sum() > without[band].sum())


def test_buffers_grow_for_large_scenes(ctx: object, renderer: Renderer,
                                       document: Document) -> None:
    """A scene with many more bones than the initial buffers still draws them all."""
    buffer = _InstanceBuffer(ctx, 8, rows=4)
    buffer.write(np.ones((1000, 8)))
    assert buffer.buffer.size >= 1000 * 32 and buffer.count == 1000
    buffer.buffer.release()
    scene = _scene(document)
    n = 600
    rng = np.random.default_rng(0)
    starts = scene.target_world + rng.normal(size=(n, 3)) * scene.size * 0.05
    ends = starts + [0, scene.size * 0.02, 0]
    crowded = dataclasses.replace(
        scene, bone_index=np.arange(n), bone_start=starts, bone_end=ends,
        bone_side=np.tile([1.0, 0, 0], (n, 1)), bone_radius=np.full(n, scene.size * 0.01),
        bone_colour=np.tile([0.1, 0.9, 0.9, 1.0], (n, 1)),
    )
    image = _draw(ctx, renderer, crowded, _camera(scene))
    cyan = (image[..., 1] > 120) & (image[..., 2] > 120) & (image[..., 0] < 90)
    assert cyan.sum() > 2000


def test_shader_error_names_file_and_line(ctx: object, tmp_path: Path,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    """A broken shader raises ResourceError "path:line: message" for the right file."""
    good = renderer_module.shader_path("line.frag")
    bad = tmp_path / "broken.vert"
    bad.write_text("#version 330 core\nin vec3 in_position;\nvoid main() {\n"
                   "    gl_Position = vec4(in_position, 1.0)\n}\n")
    monkeypatch.setattr(renderer_module, "shader_path",
                        lambda name: bad if name == "broken.vert" else good)
    with pytest.raises(ResourceError) as caught:
        load_program(ctx, "broken.vert", "line.frag")
    message = str(caught.value)
    assert message.startswith(f"{bad}:5:"), message
    assert "error" in message


def test_missing_shader_is_resource_error(ctx: object) -> None:
    """Asking for a shader file that does not exist raises ResourceError naming it."""
    with pytest.raises(ResourceError, match="nope.vert"):
        load_program(ctx, "nope.vert", "line.frag")


def test_compile_log_parsing_other_driver_format() -> None:
    """An NVIDIA-style log ("0(12) : error ...") is mapped onto the fragment file's line 12."""
    paths = {"vertex_shader": Path("a.vert"), "fragment_shader": Path("b.frag")}
    log = ("GLSL Compiler failed\n\nfragment_shader\n===============\n"
           "0(12) : error C1008: undefined variable \"x\"\n")
    assert str(_compile_error(log, paths)) == 'b.frag:12: error C1008: undefined variable "x"'
    fallback = _compile_error("link failed: something", paths)
    assert "a.vert" in str(fallback) and "b.frag" in str(fallback)


def test_shadows_darken_the_floor_only(ctx: object, renderer: Renderer,
                                       document: Document) -> None:
    """Shadows darken some floor pixels below the skeleton and never brighten any."""
    scene = _scene(document)
    camera = _camera(scene)
    lit = _draw(ctx, renderer, scene, camera)
    plain = _draw(ctx, renderer, _scene(document, options=DisplayOptions(show_shadows=False)),
                  camera)
    difference = lit.sum(axis=2) - plain.sum(axis=2)
    assert (difference < -20).sum() > 200
    assert difference.max() <= 3
    rows = np.nonzero(difference < -20)[0]
    feet_row = camera.project(scene.grid_centre, SIZE).screen_px[1]
    assert np.median(rows) > feet_row - 0.1 * SIZE[1]  # on the floor, not on the body


def test_gradient_background_is_lighter_at_the_top(ctx: object, renderer: Renderer,
                                                   document: Document) -> None:
    """With the gradient on, the top row is lighter than the bottom; flat is one colour."""
    scene = _scene(document, options=DisplayOptions(background_gradient=True, show_grid=False))
    image = _draw(ctx, renderer, scene, _camera(scene))
    assert image[1, 2].sum() > image[-2, -2].sum() + 40
    flat = _scene(document, options=DisplayOptions(show_grid=False, show_axes=False))
    image = _draw(ctx, renderer, flat, _camera(flat))
    np.testing.assert_array_equal(image[1, 2], image[-2, -2])
    np.testing.assert_allclose(image[1, 2], np.array(DisplayOptions().background_flat) * 255,
                               atol=1.5)


def test_no_egl_is_resource_error(monkeypatch: pytest.MonkeyPatch) -> None:
    """When no headless context can be made the error is a ResourceError saying so."""
    import moderngl

    from ikviewer.viewer import offscreen

    def refuse(**kwargs: object) -> None:
        raise RuntimeError("no EGL display")

    monkeypatch.setattr(moderngl, "create_standalone_context", refuse)
    with pytest.raises(ResourceError, match="EGL.*no EGL display"):
        offscreen.create_standalone_context()


def test_offscreen_size_beyond_limit_is_resource_error(ctx: object) -> None:
    """An image larger than the driver's renderbuffer limit raises ResourceError, no crash."""
    from ikviewer.viewer.offscreen import OffscreenTarget

    limit = int(ctx.info["GL_MAX_RENDERBUFFER_SIZE"])
    with pytest.raises(ResourceError, match="beyond"):
        OffscreenTarget(ctx, (limit + 1, 16), samples=0)


def test_no_shadow_over_the_body_seen_from_below(ctx: object, renderer: Renderer,
                                                document: Document) -> None:
    """From below the floor the image is the same with shadows on or off (they would print
    over the body); from above, shadows change it."""
    from ikviewer.viewer.renderer import shadows_visible

    with_shadows = _scene(document, options=DisplayOptions(show_shadows=True))
    without = _scene(document, options=DisplayOptions(show_shadows=False))
    below = OrbitCamera(pitch_deg=-35.0)
    below.frame_points(with_shadows.framing_points, aspect=SIZE[0] / SIZE[1])
    assert below.eye[1] < with_shadows.floor_y
    assert not shadows_visible(with_shadows, below)
    np.testing.assert_array_equal(_draw(ctx, renderer, with_shadows, below),
                                  _draw(ctx, renderer, without, below))
    above = OrbitCamera(pitch_deg=35.0)
    above.frame_points(with_shadows.framing_points, aspect=SIZE[0] / SIZE[1])
    assert shadows_visible(with_shadows, above)
    assert np.abs(_draw(ctx, renderer, with_shadows, above)
                  - _draw(ctx, renderer, without, above)).sum() > 1000


def test_onion_ghosts_tint_the_background_and_hide_behind_the_figure(
        ctx: object, renderer: Renderer, document: Document) -> None:
    """A ghost arm raised away from the figure tints the background blue, see-through (not
    the solid ghost colour); where the figure is in front, the figure's pixel is unchanged."""
    from ikviewer.kinematics.fk import forward_kinematics_batch
    from ikviewer.viewer.onion import ghost_bones
    from ikviewer.viewer.scene import ghost_segments

    skeleton = document.skeleton
    frames = np.tile(document.values, (2, 1))
    frames[0, skeleton.dof_slice(skeleton.index("rhumerus")).start] += 1.4
    fk_all = forward_kinematics_batch(skeleton, frames)
    ghosts = ghost_bones(skeleton, fk_all, np.array([0]), np.array([-1]), 1, ghost_segments)
    plain = _scene(document, options=DisplayOptions(show_shadows=False, show_grid=False))
    ghosted = dataclasses.replace(plain, ghosts=ghosts)
    camera = _camera(plain)
    before = _draw(ctx, renderer, plain, camera)
    after = _draw(ctx, renderer, ghosted, camera)
    changed = np.abs(after - before).max(axis=2) > 12
    assert changed.sum() > 100
    tinted = after[changed]
    assert np.mean(tinted[:, 2] - tinted[:, 0]) > 15  # blue ghost
    assert np.all(tinted.max(axis=1) < 235)  # see-through: never the full ghost colour
    hand = skeleton.index("lhumerus")  # the other arm is not ghosted away: same pixels
    fk = document.fk()
    mid = camera.project((fk.start_world[hand] + fk.end_world[hand]) / 2, SIZE).screen_px
    np.testing.assert_array_equal(_patch(after, mid), _patch(before, mid))


def test_the_pin_diamond_is_closed_and_outward() -> None:
    """8 outward triangles over 6 tips on the unit sphere, every edge shared twice."""
    vertices, faces = pin_diamond()
    assert vertices.shape == (6, 3) and faces.shape == (8, 3)
    np.testing.assert_allclose(np.linalg.norm(vertices, axis=1), 1.0, atol=1e-6)
    v = vertices[faces]
    outward = np.einsum("ij,ij->i", np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]),
                        v.mean(axis=1))
    assert np.all(outward > 0)
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), 1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.all(counts == 2)


def test_a_pin_is_drawn_as_a_diamond_not_a_ball(ctx: object, renderer: Renderer,
                                             document: Document) -> None:
    """Issue 22 defect 10: a pin of the same radius, place and state as a ball covers its
    colour at the centre but clearly fewer pixels (an octahedron inside the ball's sphere:
    from 2 r^2 to about 2.6 r^2 projected, against pi r^2)."""
    centre = np.asarray(document.target_world, dtype=float)
    radius = target_handle(document.skeleton, centre, "moving").radius

    def covered(kind: HandleKind) -> tuple[int, np.ndarray]:
        handle = Handle(kind, centre, radius, "moving", 0, kind is HandleKind.BALL)
        scene = _without_bones(build_scene(document.skeleton, document.fk(), None, [handle]))
        camera = OrbitCamera()
        camera.frame_points(np.array([centre - 4 * radius, centre + 4 * radius]),
                            aspect=SIZE[0] / SIZE[1])
        image = _draw(ctx, renderer, scene, camera)
        background = _draw(ctx, renderer, dataclasses.replace(
            scene, marker_centre=scene.marker_centre[:0], marker_radius=scene.marker_radius[:0],
            marker_colour=scene.marker_colour[:0], marker_pin=scene.marker_pin[:0]), camera)
        mask = np.abs(image - background).sum(axis=2) > 30
        return int(mask.sum()), _pixel(image, camera.project(centre, SIZE).screen_px)

    ball_px, ball_centre = covered(HandleKind.BALL)
    pin_px, pin_centre = covered(HandleKind.PIN)
    assert ball_px > 200
    assert pin_px < 0.85 * ball_px and pin_px > 0.4 * ball_px, (pin_px, ball_px)
    r, g, b = pin_centre
    assert r > 150 and g > 110 and b < 110, (r, g, b)  # the moving colour, lit
