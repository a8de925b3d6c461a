"""Tests of viewer/ui_renderer.py: Dear ImGui's draw lists drawn with moderngl on a headless
(EGL) context, checked on the pixels read back."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

imgui = pytest.importorskip("imgui_bundle").imgui

SIZE = (320, 200)
WHITE = imgui.ImVec4(1.0, 1.0, 1.0, 1.0)


@pytest.fixture
def ui() -> Iterator[tuple[object, object]]:
    """A standalone EGL context (a clean skip without one), an ImGui context made current
    (display SIZE) and an ImguiRenderer on them."""
    moderngl = pytest.importorskip("moderngl")
    from ikviewer.viewer.ui_renderer import ImguiRenderer

    try:
        ctx = moderngl.create_standalone_context(require=330, backend="egl")
    except Exception as error:  # noqa: BLE001 - any failure means "no headless GL here"
        pytest.skip(f"no headless OpenGL 3.3 (EGL) context: {error}")
    context = imgui.create_context()
    imgui.set_current_context(context)
    io = imgui.get_io()
    io.set_ini_filename(None)
    io.display_size = imgui.ImVec2(*SIZE)
    io.delta_time = 1.0 / 60.0
    renderer = ImguiRenderer(ctx)
    try:
        yield ctx, renderer
    finally:
        renderer.release()
        imgui.destroy_context(context)
        ctx.release()


def _draw(ctx: object, renderer: object, text: str, text_size_px: float = 0.0,
          background: tuple[float, float, float] = (0.0, 0.0, 1.0)) -> np.ndarray:
    """One ImGui frame: an opaque black window at (20, 20) of 200x100 with `text` in white
    (at `text_size_px`: 0 the font's own), over a framebuffer cleared to `background`;
    (height, width, 3) uint8, top row first."""
    from ikviewer.viewer.offscreen import OffscreenTarget

    imgui.new_frame()
    imgui.set_next_window_pos(imgui.ImVec2(20.0, 20.0))
    imgui.set_next_window_size(imgui.ImVec2(200.0, 100.0))
    imgui.push_style_color(imgui.Col_.window_bg, imgui.ImVec4(0.0, 0.0, 0.0, 1.0))
    imgui.begin("panel", None, imgui.WindowFlags_.no_decoration)
    if text_size_px:
        imgui.push_font(None, text_size_px)
    imgui.text_colored(WHITE, text)
    if text_size_px:
        imgui.pop_font()
    imgui.end()
    imgui.pop_style_color()
    imgui.render()
    target = OffscreenTarget(ctx, SIZE, samples=0)
    target.use()
    ctx.clear(*background, 1.0)
    renderer.render(imgui.get_draw_data())
    image = target.read_rgb()
    target.release()
    return image


def test_a_window_and_its_text_land_where_imgui_placed_them(ui: tuple) -> None:
    """The window's opaque black rectangle covers exactly (20, 20)-(220, 120) over the blue
    clear colour, white text shows inside it near its top-left, and the font atlas Dear ImGui
    asked for is one of the renderer's textures (status ok)."""
    ctx, renderer = ui
    _draw(ctx, renderer, "Hello")  # (ImGui places a new window on its second frame)
    image = _draw(ctx, renderer, "Hello").astype(int)
    blue = (image[..., 2] > 200) & (image[..., 0] < 40)
    assert blue[:20].all() and blue[121:].all() and blue[:, :20].all() and blue[:, 221:].all()
    inside = image[21:119, 21:219]
    assert not ((inside[..., 2] > 200) & (inside[..., 0] < 40)).any(), \
        "the clear colour shows through the window"
    text = inside.min(axis=2) > 200  # white
    rows, columns = np.nonzero(text)
    assert len(rows) > 20, "no text drawn"
    assert rows.max() < 30 and columns.min() < 20, (rows.max(), columns.min())
    textures = list(imgui.get_platform_io().textures)
    assert textures and all(t.status == imgui.ImTextureStatus.ok for t in textures)


def test_glyphs_added_later_are_uploaded(ui: tuple) -> None:
    """Text at a size the atlas has no glyphs for makes Dear ImGui ask for a texture update
    (or a new texture); afterwards that text shows: many more white pixels than the same
    characters at the font's own size."""
    ctx, renderer = ui
    for _ in range(2):
        small = _draw(ctx, renderer, "Wide")
    for _ in range(3):
        large = _draw(ctx, renderer, "Wide", text_size_px=48.0)
    white_small = int((small.min(axis=2) > 200).sum())
    white_large = int((large.min(axis=2) > 200).sum())
    assert white_large > 4 * white_small > 0, (white_small, white_large)


def test_the_scissor_and_blend_are_left_off(ui: tuple) -> None:
    """After a frame the context draws as before it: no scissor box and no blending, so the
    next frame's clear covers the whole framebuffer (a scissor left on would clear only the
    last ImGui command's box)."""
    ctx, renderer = ui
    _draw(ctx, renderer, "x")
    from ikviewer.viewer.offscreen import OffscreenTarget

    target = OffscreenTarget(ctx, SIZE, samples=0)
    target.use()
    ctx.clear(1.0, 0.0, 0.0, 1.0)
    image = target.read_rgb().astype(int)
    target.release()
    assert (image[..., 0] > 240).all() and (image[..., 1] < 10).all()
    assert ctx.scissor is None or tuple(ctx.scissor) == (0, 0, *SIZE)
