"""Dear ImGui's draw lists drawn with moderngl (instead of imgui_bundle's PyOpenGL backend).

The Python backend issued 60-100 PyOpenGL calls a frame (a GL state backup of 17 queries,
then three calls per draw command), about 1-1.3 ms of the loop's thread under Xvfb; here a
frame is one buffer write per draw list and one moderngl call per command. It also honours
``ImGuiBackendFlags_RendererHasTextures``: the textures Dear ImGui asks for (the font atlas,
grown on demand) are created, updated and destroyed as moderngl textures.
"""

from __future__ import annotations

import ctypes

import moderngl
import numpy as np
from imgui_bundle import imgui

from ikviewer.viewer.renderer import load_program

# ImDrawVert: position (2 float32), uv (2 float32), colour (4 normalised bytes: RGBA).
VERTEX_FORMAT = "2f 2f 4f1"


class ImguiRenderer:
    """Draws `imgui.get_draw_data()` into the bound framebuffer with moderngl.

    Args:
        ctx: the window's moderngl context.
    """

    def __init__(self, ctx: moderngl.Context) -> None:
        if imgui.VERTEX_SIZE != 20:
            raise RuntimeError(f"unexpected ImDrawVert size {imgui.VERTEX_SIZE}")
        self.ctx = ctx
        self._program = load_program(ctx, "imgui.vert", "imgui.frag")
        self._program["u_texture"].value = 0
        self._vertices = ctx.buffer(reserve=1 << 16, dynamic=True)
        self._indices = ctx.buffer(reserve=1 << 15, dynamic=True)
        self._vao = ctx.vertex_array(
            self._program, [(self._vertices, VERTEX_FORMAT, "in_position", "in_uv",
                             "in_colour")],
            index_buffer=self._indices, index_element_size=imgui.INDEX_SIZE)
        self._textures: dict[int, moderngl.Texture] = {}  # by GL name (ImGui's texture id)
        io = imgui.get_io()
        io.backend_flags |= imgui.BackendFlags_.renderer_has_textures
        platform = imgui.get_platform_io()
        largest = int(ctx.info.get("GL_MAX_TEXTURE_SIZE", 4096))
        platform.renderer_texture_max_width = largest
        platform.renderer_texture_max_height = largest

    # ---- textures -----------------------------------------------------------------------
    def update_textures(self) -> None:
        """Create, update or destroy the textures Dear ImGui asks for this frame."""
        for texture in imgui.get_platform_io().textures:
            status = texture.status
            if status == imgui.ImTextureStatus.ok or status == imgui.ImTextureStatus.destroyed:
                continue
            if status == imgui.ImTextureStatus.want_create:
                self._create(texture)
            elif status == imgui.ImTextureStatus.want_updates:
                self._update(texture)
            elif status == imgui.ImTextureStatus.want_destroy:
                self._destroy(texture)

    def _pixels(self, texture: imgui.ImTextureData) -> np.ndarray:
        if texture.format != imgui.ImTextureFormat.rgba32:
            raise RuntimeError(f"unsupported ImGui texture format {texture.format}")
        return np.asarray(texture.get_pixels_array(), dtype=np.uint8).reshape(
            texture.height, texture.width, 4)

    def _create(self, texture: imgui.ImTextureData) -> None:
        made = self.ctx.texture((texture.width, texture.height), 4,
                                np.ascontiguousarray(self._pixels(texture)).tobytes())
        made.filter = (moderngl.LINEAR, moderngl.LINEAR)
        made.repeat_x = made.repeat_y = False
        self._textures[made.glo] = made
        texture.set_tex_id(made.glo)
        texture.status = imgui.ImTextureStatus.ok

    def _update(self, texture: imgui.ImTextureData) -> None:
        made = self._textures.get(texture.tex_id)
        if made is None:  # (not one of ours: made afresh)
            texture.set_tex_id(0)
            self._create(texture)
            return
        pixels = self._pixels(texture)
        for rect in texture.updates:
            block = np.ascontiguousarray(pixels[rect.y:rect.y + rect.h, rect.x:rect.x + rect.w])
            made.write(block.tobytes(), viewport=(rect.x, rect.y, rect.w, rect.h))
        texture.status = imgui.ImTextureStatus.ok

    def _destroy(self, texture: imgui.ImTextureData) -> None:
        made = self._textures.pop(texture.tex_id, None)
        if made is not None:
            made.release()
        texture.set_tex_id(0)
        texture.status = imgui.ImTextureStatus.destroyed

    # ---- drawing -----------------------------------------------------------------------
    def render(self, draw_data: imgui.ImDrawData) -> None:
        """Draw `draw_data` (this frame's `imgui.get_draw_data()`) over the bound framebuffer."""
        self.update_textures()
        width, height = draw_data.display_size.x, draw_data.display_size.y
        scale_x, scale_y = draw_data.framebuffer_scale.x, draw_data.framebuffer_scale.y
        fb_width, fb_height = int(width * scale_x), int(height * scale_y)
        if fb_width <= 0 or fb_height <= 0 or draw_data.cmd_lists_count == 0:
            return
        ctx = self.ctx
        left, top = draw_data.display_pos.x, draw_data.display_pos.y
        proj = np.array([[2.0 / width, 0.0, 0.0, 0.0],
                         [0.0, -2.0 / height, 0.0, 0.0],
                         [0.0, 0.0, -1.0, 0.0],
                         [-(2.0 * left + width) / width, (2.0 * top + height) / height, 0.0, 1.0]],
                        dtype="f4")  # (rows are GLSL's columns)
        self._program["u_proj"].write(proj.tobytes())
        ctx.viewport = (0, 0, fb_width, fb_height)
        ctx.enable_only(moderngl.BLEND)
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        ctx.blend_equation = moderngl.FUNC_ADD
        bound = None
        try:
            for commands in draw_data.cmd_lists:
                vertex_bytes = commands.vtx_buffer.size() * imgui.VERTEX_SIZE
                index_bytes = commands.idx_buffer.size() * imgui.INDEX_SIZE
                self._write(self._vertices, commands.vtx_buffer.data_address(), vertex_bytes)
                self._write(self._indices, commands.idx_buffer.data_address(), index_bytes)
                for command in commands.cmd_buffer:
                    clip = command.clip_rect
                    x0, y0 = (clip.x - left) * scale_x, (clip.y - top) * scale_y
                    x1, y1 = (clip.z - left) * scale_x, (clip.w - top) * scale_y
                    if x1 <= x0 or y1 <= y0:
                        continue
                    texture_id = command.tex_ref.get_tex_id()
                    if texture_id != bound:
                        texture = self._textures.get(texture_id)
                        if texture is None:
                            continue  # (a texture this renderer did not make: nothing to bind)
                        texture.use(0)
                        bound = texture_id
                    ctx.scissor = (int(x0), int(fb_height - y1), int(x1 - x0), int(y1 - y0))
                    self._vao.render(moderngl.TRIANGLES, vertices=command.elem_count,
                                     first=command.idx_offset)
        finally:
            ctx.scissor = None
            ctx.disable(moderngl.BLEND)

    @staticmethod
    def _write(buffer: moderngl.Buffer, address: int, size: int) -> None:
        if size > buffer.size:
            buffer.orphan(max(size, 2 * buffer.size))
        if size:
            buffer.write((ctypes.c_char * size).from_address(address))

    def release(self) -> None:
        """Free the GL objects (the textures too: Dear ImGui is told they are gone)."""
        for texture in imgui.get_platform_io().textures:
            if texture.tex_id in self._textures:
                texture.set_tex_id(0)
                texture.status = imgui.ImTextureStatus.destroyed
        for made in self._textures.values():
            made.release()
        self._textures.clear()
        self._vao.release()
        self._vertices.release()
        self._indices.release()
        self._program.release()
