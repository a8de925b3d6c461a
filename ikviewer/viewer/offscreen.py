"""Offscreen rendering without a window: a standalone EGL context, framebuffers, PNG encoding."""

from __future__ import annotations

import struct
import zlib
from typing import NamedTuple

import moderngl
import numpy as np

from ikviewer.errors import ResourceError
from ikviewer.viewer.camera import OrbitCamera
from ikviewer.viewer.document import Document
from ikviewer.viewer.renderer import Renderer
from ikviewer.viewer.scene import DisplayOptions, SceneArrays, build_scene, target_handle


def create_standalone_context() -> moderngl.Context:
    """A headless OpenGL 3.3+ core context through EGL (Mesa's llvmpipe works).

    Raises:
        ResourceError: when no EGL/OpenGL 3.3 context can be made on this machine.
    """
    try:
        ctx = moderngl.create_standalone_context(require=330, backend="egl")
    except Exception as error:  # moderngl/glcontext raise plain Exception subclasses
        raise ResourceError(f"cannot create a headless OpenGL 3.3 context (EGL): {error}") from None
    return ctx


class OffscreenTarget:
    """A colour + depth framebuffer of a given size, multisampled when `samples` > 1.

    Draw after `use()`; `read_rgb()` resolves the samples and returns the image.
    """

    def __init__(self, ctx: moderngl.Context, size_px: tuple[int, int], samples: int = 4) -> None:
        """Allocate the framebuffers; `samples` is clamped to what the driver offers.

        Raises:
            ResourceError: the size is beyond the driver's limit or memory runs out.
        """
        self.ctx = ctx
        self.size_px = (int(size_px[0]), int(size_px[1]))
        self.samples = 0 if samples <= 1 else min(int(samples), int(ctx.max_samples))
        limit = int(ctx.info.get("GL_MAX_RENDERBUFFER_SIZE", 16384))
        width, height = self.size_px
        if not (1 <= width <= limit and 1 <= height <= limit):
            raise ResourceError(f"image size {width}x{height} is beyond this OpenGL's "
                                f"limit of {limit}x{limit}")
        self._resolve: moderngl.Framebuffer | None = None
        try:
            self._colour = ctx.renderbuffer(self.size_px, 4, samples=self.samples)
            self._depth = ctx.depth_renderbuffer(self.size_px, samples=self.samples)
            self.fbo = ctx.framebuffer(color_attachments=[self._colour],
                                       depth_attachment=self._depth)
            if self.samples:
                self._resolve_colour = ctx.renderbuffer(self.size_px, 4)
                self._resolve = ctx.framebuffer(color_attachments=[self._resolve_colour])
        except moderngl.Error as error:
            raise ResourceError(
                f"cannot allocate a {width}x{height} framebuffer ({self.samples} samples): "
                f"{' '.join(str(error).split())}"
            ) from None

    def use(self) -> None:
        """Bind this framebuffer for drawing."""
        self.fbo.use()

    def read_rgb(self) -> np.ndarray:
        """(height, width, 3) uint8 image, top row first."""
        source = self.fbo
        if self._resolve is not None:
            self.ctx.copy_framebuffer(self._resolve, self.fbo)
            source = self._resolve
        width, height = self.size_px
        data = source.read(components=3, alignment=1)
        image = np.frombuffer(data, dtype=np.uint8).reshape(height, width, 3)
        return image[::-1].copy()

    def release(self) -> None:
        """Free the framebuffers."""
        self.fbo.release()
        self._colour.release()
        self._depth.release()
        if self._resolve is not None:
            self._resolve.release()
            self._resolve_colour.release()


def encode_png(image_rgb: np.ndarray) -> bytes:
    """PNG bytes (8-bit RGB, no filtering) of a (height, width, 3) uint8 image."""
    image = np.ascontiguousarray(image_rgb, dtype=np.uint8)
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"expected a (height, width, 3) image, got {image.shape}")
    height, width = image.shape[:2]
    rows = np.concatenate([np.zeros((height, 1), dtype=np.uint8), image.reshape(height, -1)],
                          axis=1)

    def chunk(kind: bytes, payload: bytes) -> bytes:
        body = kind + payload
        return struct.pack(">I", len(payload)) + body + struct.pack(">I", zlib.crc32(body))

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(rows.tobytes(), 6))
        + chunk(b"IEND", b"")
    )


class RenderedImage(NamedTuple):
    """One offscreen frame.

    Attributes:
        image_rgb: (height, width, 3) uint8, top row first.
        camera: the camera used (framing the skeleton), for projecting points onto the image.
        scene: the scene arrays drawn.
    """

    image_rgb: np.ndarray
    camera: OrbitCamera
    scene: SceneArrays


def render_document(
    ctx: moderngl.Context,
    document: Document,
    target_state: str,
    size_px: tuple[int, int] = (1280, 720),
    samples: int = 4,
    options: DisplayOptions | None = None,
    camera: OrbitCamera | None = None,
    renderer: Renderer | None = None,
) -> RenderedImage:
    """Draw `document` once into an offscreen framebuffer and read the image back.

    Args:
        ctx: a context (e.g. `create_standalone_context`).
        document: skeleton, pose, chain and target.
        target_state: the ball's state ("converged", "moving", "unreachable", "paused").
        size_px: image (width, height).
        samples: multisampling (1 or 0 for none; clamped to the driver's maximum).
        options: display options (None: the defaults with the background gradient on).
        camera: the view; None frames the skeleton and the target.
        renderer: reuse a renderer made on `ctx` (None: make one and release it after).
    """
    if options is None:
        options = DisplayOptions(background_gradient=True)
    scene = build_scene(
        document.skeleton, document.fk(), document.chain,
        [target_handle(document.skeleton, document.target_world, target_state, options)],
        options=options, floor_y=document.floor_y, up_axis=document.up_axis,
    )
    if camera is None:
        camera = OrbitCamera(up_axis=document.up_axis)
        camera.frame_points(scene.framing_points, aspect=size_px[0] / size_px[1])
    own_renderer = renderer is None
    renderer = renderer or Renderer(ctx)
    target = OffscreenTarget(ctx, size_px, samples)
    try:
        target.use()
        renderer.render(scene, camera, size_px, size_px)
        image = target.read_rgb()
    finally:
        target.release()
        if own_renderer:
            renderer.release()
    return RenderedImage(image, camera, scene)
