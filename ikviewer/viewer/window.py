"""The glfw window: OpenGL 3.3 core context, moderngl on it, and the imgui-bundle glfw backend."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ikviewer.errors import IKViewerError

logger = logging.getLogger(__name__)

SOFTWARE_RENDERERS = ("llvmpipe", "softpipe", "swrast")
FONT_SIZE_PX = 15.0


class WindowError(IKViewerError):
    """The window or its OpenGL context could not be created (no display, no OpenGL 3.3)."""


@dataclass
class Window:
    """An open window with its contexts.

    Attributes:
        handle: the glfw window.
        ctx: the moderngl context made on the window's OpenGL context.
        imgui_renderer: the imgui-bundle python backend: the loop uses its input handling
            (`process_inputs`) and draws ImGui with `ui_renderer.ImguiRenderer` (moderngl)
            instead of its PyOpenGL drawing.
        software_gl: True on Mesa's CPU renderers (llvmpipe...), where MSAA is too slow.
        gl_renderer: the GL_RENDERER string.
        ui_scale: how much the UI is enlarged for the monitor's DPI (1 on ordinary screens).
    """

    handle: Any
    ctx: Any
    imgui_renderer: Any
    software_gl: bool
    gl_renderer: str
    ui_scale: float = 1.0

    def window_size(self) -> tuple[int, int]:
        """Size in window (screen) coordinates: the mouse's coordinates."""
        import glfw

        width, height = glfw.get_window_size(self.handle)
        return int(width), int(height)

    def framebuffer_size(self) -> tuple[int, int]:
        """Size in framebuffer pixels (larger than the window size on HiDPI screens)."""
        import glfw

        width, height = glfw.get_framebuffer_size(self.handle)
        return int(width), int(height)

    def close(self) -> None:
        """Shut down ImGui/ImPlot, destroy the window and terminate glfw."""
        import glfw
        from imgui_bundle import imgui, implot

        try:
            self.imgui_renderer.shutdown()
        finally:
            implot.destroy_context()
            imgui.destroy_context()
            glfw.destroy_window(self.handle)
            glfw.terminate()


def is_software_renderer(gl_renderer: str) -> bool:
    """True when the GL_RENDERER string names one of Mesa's CPU rasterisers."""
    lowered = gl_renderer.lower()
    return any(name in lowered for name in SOFTWARE_RENDERERS)


def ui_scale(content_scale: float, window_width: int, framebuffer_width: int) -> float:
    """How much to enlarge the UI, in window coordinates, for the monitor's DPI.

    Where window coordinates are already logical points (macOS: the framebuffer is larger
    than the window), the content scale is absorbed by that ratio; where they are pixels
    (X11, Windows: window and framebuffer agree) the UI grows by the content scale.
    """
    if content_scale <= 0 or window_width <= 0 or framebuffer_width <= 0:
        return 1.0
    return max(1.0, float(content_scale) / (framebuffer_width / window_width))


def _font_path() -> Path | None:
    try:
        import imgui_bundle
    except ImportError:  # pragma: no cover - imgui-bundle is a dependency
        return None
    path = Path(imgui_bundle.__file__).parent / "assets" / "fonts" / "Roboto" / "Roboto-Regular.ttf"
    return path if path.is_file() else None


def _setup_imgui_style(content_scale: float) -> None:
    from imgui_bundle import imgui

    io = imgui.get_io()
    io.set_ini_filename(None)  # no imgui.ini litter in the working directory
    font = _font_path()
    if font is not None:
        io.fonts.add_font_from_file_ttf(str(font), FONT_SIZE_PX * content_scale)
    from ikviewer.viewer.panels.style import apply_style

    apply_style(imgui.get_style(), content_scale)


def open_window(size_px: tuple[int, int], title: str = "ikviewer", vsync: bool = True) -> Window:
    """Open a window with an OpenGL 3.3 core context, moderngl and ImGui/ImPlot on it.

    Args:
        size_px: (width, height) in window coordinates.
        title: the window title.
        vsync: swap interval 1 when True, 0 (as fast as possible) when False.

    Raises:
        WindowError: when glfw cannot start (e.g. no DISPLAY) or the context is unusable.
    """
    import glfw  # before imgui_bundle, so that the pip glfw library is the one loaded

    errors: list[str] = []

    def on_error(code: int, description: bytes) -> None:
        errors.append(description.decode("utf-8", "replace"))

    glfw.set_error_callback(on_error)
    if not glfw.init():
        detail = errors[-1] if errors else "unknown reason"
        raise WindowError(f"cannot open a window: {detail}")
    glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
    glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
    glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
    glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
    glfw.window_hint(glfw.SCALE_TO_MONITOR, True)
    handle = glfw.create_window(int(size_px[0]), int(size_px[1]), title, None, None)
    if not handle:
        detail = errors[-1] if errors else "unknown reason"
        glfw.terminate()
        raise WindowError(f"cannot open a {size_px[0]}x{size_px[1]} OpenGL 3.3 window: {detail}")
    glfw.make_context_current(handle)
    glfw.swap_interval(1 if vsync else 0)
    try:
        import moderngl

        ctx = moderngl.create_context()
    except Exception as error:  # moderngl raises plain Exception subclasses
        glfw.destroy_window(handle)
        glfw.terminate()
        raise WindowError(f"cannot use the window's OpenGL context: {error}") from error
    gl_renderer = str(ctx.info.get("GL_RENDERER", ""))

    import OpenGL

    # The imgui backend issues a few hundred GL calls per frame through PyOpenGL; its
    # per-call error checking (a glGetError after each) costs more than the drawing itself.
    OpenGL.ERROR_CHECKING = False
    from imgui_bundle import imgui, implot
    from imgui_bundle.python_backends.glfw_backend import GlfwRenderer

    imgui.create_context()
    implot.create_context()
    scale = ui_scale(glfw.get_window_content_scale(handle)[0], glfw.get_window_size(handle)[0],
                     glfw.get_framebuffer_size(handle)[0])
    _setup_imgui_style(scale)
    renderer = GlfwRenderer(handle, attach_callbacks=False)
    logger.info("OpenGL renderer: %s", gl_renderer)
    return Window(
        handle=handle,
        ctx=ctx,
        imgui_renderer=renderer,
        software_gl=is_software_renderer(gl_renderer),
        gl_renderer=gl_renderer,
        ui_scale=scale,
    )
