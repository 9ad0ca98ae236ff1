"""Dear ImGui (imgui-bundle >= 1.92) drawn with moderngl, no PyOpenGL.

imgui 1.92 moved texture ownership to the renderer ("RendererHasTextures"): the font atlas
grows and changes at run time, and each frame ``ImDrawData.textures`` lists textures the
renderer must create, update (sub-rectangles) or destroy. This module services that protocol
and draws the draw lists: 20-byte vertices (pos 2 x f32, uv 2 x f32, colour 4 x u8
normalised) and 32-bit indices, one scissored draw call per ``ImDrawCmd``.

It draws into whatever framebuffer it is given, so the same code renders into a window's
default framebuffer or into an offscreen FBO (the headless platform, tests, screenshots).
"""

from __future__ import annotations

import ctypes
import warnings

import moderngl
import numpy as np
from imgui_bundle import imgui

from motionscope.viewer.programs import load_program

_VERTEX_SIZE = 20
_INDEX_SIZE = 4
_STATUS = imgui.ImTextureStatus


class ImguiRenderer:
    """Renders imgui draw data with a moderngl context and owns the UI's textures.

    Create it after ``imgui.create_context()`` and with the imgui context current; call
    :meth:`render` after ``imgui.render()`` every frame and :meth:`shutdown` before the imgui
    context is destroyed.
    """

    def __init__(self, ctx: moderngl.Context):
        if imgui.get_current_context() is None:
            raise RuntimeError("ImguiRenderer needs a current imgui context (imgui.create_context())")
        assert imgui.VERTEX_SIZE == _VERTEX_SIZE and imgui.INDEX_SIZE == _INDEX_SIZE, (
            "imgui-bundle's vertex/index layout changed: "
            f"vertex {imgui.VERTEX_SIZE} bytes, index {imgui.INDEX_SIZE} bytes")
        self.ctx = ctx
        self.program = load_program(ctx, "imgui.vert", "imgui.frag")
        self.program["u_texture"].value = 0
        self._vbo = ctx.buffer(reserve=1 << 16, dynamic=True)
        self._ibo = ctx.buffer(reserve=1 << 15, dynamic=True)
        self._vao = ctx.vertex_array(
            self.program,
            [(self._vbo, "2f 2f 4f1", "in_pos", "in_uv", "in_color")],
            index_buffer=self._ibo,
            index_element_size=_INDEX_SIZE,
        )
        #: GL texture name -> moderngl texture, for UI textures and registered user images.
        self._textures: dict[int, moderngl.Texture] = {}
        self._owned: set[int] = set()  # the subset imgui asked us to create
        self._warned: set[int] = set()

        io = imgui.get_io()
        io.backend_flags |= imgui.BackendFlags_.renderer_has_textures
        max_size = int(ctx.info["GL_MAX_TEXTURE_SIZE"])
        platform_io = imgui.get_platform_io()
        platform_io.renderer_texture_max_width = max_size
        platform_io.renderer_texture_max_height = max_size

    # ------------------------------------------------------------------ user textures
    def register_texture(self, texture: moderngl.Texture) -> imgui.ImTextureRef:
        """Make a moderngl texture drawable with ``imgui.image(ref, size, uv0, uv1)``.

        GL textures are stored bottom row first, so pass ``uv0=(0, 1), uv1=(1, 0)`` to show
        a rendered image upright. The caller keeps ownership; call :meth:`unregister_texture`
        before releasing it.
        """
        self._textures[texture.glo] = texture
        return imgui.ImTextureRef(texture.glo)

    def unregister_texture(self, texture: moderngl.Texture) -> None:
        self._textures.pop(texture.glo, None)

    # ------------------------------------------------------------------ texture protocol
    def update_textures(self, draw_data: imgui.ImDrawData) -> None:
        """Create / update / destroy the textures imgui queued this frame."""
        queued = draw_data.textures
        textures = queued if queued is not None else imgui.get_platform_io().textures
        for tex in textures:
            status = tex.status
            if status == _STATUS.want_create:
                self._create(tex)
            elif status == _STATUS.want_updates:
                self._update(tex)
            elif status == _STATUS.want_destroy and tex.unused_frames > 0:
                self._destroy(tex)

    def _create(self, tex: imgui.ImTextureData) -> None:
        components = tex.bytes_per_pixel  # 4 (RGBA32) or 1 (Alpha8)
        pixels = tex.get_pixels_array()
        gl_tex = self.ctx.texture((tex.width, tex.height), components, pixels.tobytes())
        if components == 1:
            gl_tex.swizzle = "111R"  # Alpha8 means white with coverage in alpha
        # Linear filtering: imgui relies on it for anti-aliased lines baked into the atlas.
        gl_tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        gl_tex.repeat_x = gl_tex.repeat_y = False
        self._textures[gl_tex.glo] = gl_tex
        self._owned.add(gl_tex.glo)
        tex.set_tex_id(gl_tex.glo)
        tex.status = _STATUS.ok

    def _update(self, tex: imgui.ImTextureData) -> None:
        gl_tex = self._textures[tex.tex_id]
        bpp = tex.bytes_per_pixel
        pixels = tex.get_pixels_array().reshape(tex.height, tex.width, bpp)
        for r in tex.updates:
            block = np.ascontiguousarray(pixels[r.y:r.y + r.h, r.x:r.x + r.w])
            gl_tex.write(block, viewport=(r.x, r.y, r.w, r.h))
        tex.status = _STATUS.ok

    def _destroy(self, tex: imgui.ImTextureData) -> None:
        gl_tex = self._textures.pop(tex.tex_id, None)
        self._owned.discard(tex.tex_id)
        if gl_tex is not None:
            gl_tex.release()
        tex.set_tex_id(0)
        tex.status = _STATUS.destroyed

    # ------------------------------------------------------------------ drawing
    def render(self, draw_data: imgui.ImDrawData, framebuffer: moderngl.Framebuffer) -> None:
        """Draw ``draw_data`` over the current contents of ``framebuffer``."""
        self.update_textures(draw_data)
        width, height = draw_data.display_size.x, draw_data.display_size.y
        scale_x, scale_y = draw_data.framebuffer_scale.x, draw_data.framebuffer_scale.y
        fb_w, fb_h = int(width * scale_x), int(height * scale_y)
        if fb_w <= 0 or fb_h <= 0 or draw_data.total_idx_count == 0:
            return
        left, top = draw_data.display_pos.x, draw_data.display_pos.y
        right, bottom = left + width, top + height
        self.program["u_projection"].write(np.array([
            [2.0 / (right - left), 0.0, 0.0, 0.0],
            [0.0, 2.0 / (top - bottom), 0.0, 0.0],
            [0.0, 0.0, -1.0, 0.0],
            [(right + left) / (left - right), (top + bottom) / (bottom - top), 0.0, 1.0],
        ], dtype="f4").tobytes())

        ctx = self.ctx
        framebuffer.use()
        framebuffer.viewport = (0, 0, fb_w, fb_h)
        ctx.enable_only(moderngl.BLEND)
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA, moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA
        ctx.blend_equation = moderngl.FUNC_ADD
        textures = self._textures
        bound = None
        try:
            for cmd_list in draw_data.cmd_lists:
                self._upload(self._vbo, cmd_list.vtx_buffer.data_address(),
                             cmd_list.vtx_buffer.size() * _VERTEX_SIZE)
                self._upload(self._ibo, cmd_list.idx_buffer.data_address(),
                             cmd_list.idx_buffer.size() * _INDEX_SIZE)
                for cmd in cmd_list.cmd_buffer:
                    clip = cmd.clip_rect
                    x0 = max(int((clip.x - left) * scale_x), 0)
                    y0 = max(int((clip.y - top) * scale_y), 0)
                    x1 = min(int((clip.z - left) * scale_x), fb_w)
                    y1 = min(int((clip.w - top) * scale_y), fb_h)
                    if x1 <= x0 or y1 <= y0:
                        continue
                    tex_id = cmd.tex_ref.get_tex_id()
                    if tex_id != bound:
                        texture = textures.get(tex_id)
                        if texture is None:  # an image whose texture was never registered
                            self._warn_unknown(tex_id)
                            continue
                        texture.use(0)
                        bound = tex_id
                    framebuffer.scissor = (x0, fb_h - y1, x1 - x0, y1 - y0)
                    # Indices are 32-bit, so imgui never needs a vertex offset (it only emits
                    # one when the backend announces RendererHasVtxOffset).
                    self._vao.render(moderngl.TRIANGLES, vertices=cmd.elem_count, first=cmd.idx_offset)
        finally:
            framebuffer.scissor = None
            ctx.disable(moderngl.BLEND)

    def _warn_unknown(self, tex_id: int) -> None:
        if tex_id not in self._warned:
            self._warned.add(tex_id)
            warnings.warn(f"imgui drew texture {tex_id}, which is not registered with "
                          "ImguiRenderer.register_texture; skipped", RuntimeWarning, stacklevel=3)

    @staticmethod
    def _upload(buffer: moderngl.Buffer, address: int, size: int) -> None:
        if size > buffer.size:
            buffer.orphan(max(size, 2 * buffer.size))
        # Zero-copy view of imgui's vector; moderngl reads it through the buffer protocol.
        buffer.write((ctypes.c_ubyte * size).from_address(address))

    def shutdown(self) -> None:
        """Release the GL objects; mark imgui's textures destroyed so a new renderer can rebuild
        them. Safe to call twice."""
        if self._vao is None:
            return
        if imgui.get_current_context() is not None:
            for tex in imgui.get_platform_io().textures:
                if tex.tex_id in self._owned:
                    self._destroy(tex)
            imgui.get_io().backend_flags &= ~imgui.BackendFlags_.renderer_has_textures
        for glo in list(self._owned):
            self._textures.pop(glo).release()
        self._owned.clear()
        self._textures.clear()
        self._vao.release()
        self._vbo.release()
        self._ibo.release()
        self._vao = self._vbo = self._ibo = None
        # The program belongs to the context's shared program cache (viewer.programs).
