"""Dear ImGui (imgui-bundle >= 1.92) drawn with moderngl, no PyOpenGL.

imgui 1.92 moved texture ownership to the renderer ("RendererHasTextures"): the font atlas
grows and changes at run time, and each frame ``ImDrawData.textures`` lists textures the
renderer must create, update (sub-rectangles) or destroy. This module services that protocol
and draws the draw lists: 20-byte vertices (pos 2 x f32, uv 2 x f32, colour 4 x u8
normalised) and 32-bit indices, one scissored draw call per ``ImDrawCmd`` -- except that large
opaque one-colour rectangles (window and bar backgrounds, most of the UI's pixels) are
written with scissored clears, which give the same pixels at a fraction of the cost on a
software rasterizer (see ``ImguiRenderer._solid_rects``).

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
_VERTEX_DTYPE = np.dtype([("pos", "<f4", 2), ("uv", "<f4", 2), ("col", "u1", 4)])
#: Opaque one-colour rectangles at least this big (pixels) are cleared instead of drawn.
_MIN_CLEAR_AREA = 1024


def _view(address: int, count: int, dtype) -> np.ndarray:
    """Zero-copy numpy view of ``count`` items of ``dtype`` at ``address`` (imgui's vectors)."""
    if count == 0:
        return np.zeros(0, dtype)
    return np.ctypeslib.as_array((ctypes.c_ubyte * (count * np.dtype(dtype).itemsize)).from_address(address)).view(
        dtype
    )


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
            f"vertex {imgui.VERTEX_SIZE} bytes, index {imgui.INDEX_SIZE} bytes"
        )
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
        self._white_texels: dict[tuple[float, float], bool] = {}  # atlas uv -> opaque white?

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
            if status in (_STATUS.want_create, _STATUS.want_updates):
                self._white_texels.clear()  # the atlas may have changed under a cached uv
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
            block = np.ascontiguousarray(pixels[r.y : r.y + r.h, r.x : r.x + r.w])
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
    def render(
        self,
        draw_data: imgui.ImDrawData,
        framebuffer: moderngl.Framebuffer,
        fill: tuple[tuple[float, float, float], list[tuple[int, int, int, int]]] | None = None,
    ) -> None:
        """Draw ``draw_data`` over the current contents of ``framebuffer``.

        Args:
            fill: ``(rgb, keep)``: first set every pixel outside the ``keep`` rectangles
                ((x0, y0, x1, y1) framebuffer pixels from the top-left: the 3D views) that no
                opaque UI rectangle will cover to ``rgb``. The app clears the whole target to
                the views' background (the one cheap clear on llvmpipe) and lets this paint
                the few pixels around them (gaps, corners) in the dock's colour.
        """
        self.update_textures(draw_data)
        width, height = draw_data.display_size.x, draw_data.display_size.y
        scale_x, scale_y = draw_data.framebuffer_scale.x, draw_data.framebuffer_scale.y
        fb_w, fb_h = int(width * scale_x), int(height * scale_y)
        if fb_w <= 0 or fb_h <= 0:
            return
        if draw_data.total_idx_count == 0:
            if fill is not None:
                self._fill(framebuffer, fill, [], fb_w, fb_h)
            return
        left, top = draw_data.display_pos.x, draw_data.display_pos.y
        right, bottom = left + width, top + height
        self.program["u_projection"].write(
            np.array(
                [
                    [2.0 / (right - left), 0.0, 0.0, 0.0],
                    [0.0, 2.0 / (top - bottom), 0.0, 0.0],
                    [0.0, 0.0, -1.0, 0.0],
                    [(right + left) / (left - right), (top + bottom) / (bottom - top), 0.0, 1.0],
                ],
                dtype="f4",
            ).tobytes()
        )

        ctx = self.ctx
        framebuffer.use()
        framebuffer.viewport = (0, 0, fb_w, fb_h)
        ctx.enable_only(moderngl.BLEND)
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA, moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA
        ctx.blend_equation = moderngl.FUNC_ADD
        depth_mask = framebuffer.depth_mask
        framebuffer.depth_mask = False  # the solid-rectangle clears (below) leave the depth alone
        # Every draw list joined (one upload per frame, and one vectorised search for solid
        # rectangles over all of them).
        vertices, indices, firsts = self._pack(draw_data)
        self._upload(self._vbo, vertices)
        self._upload(self._ibo, indices)
        solids = self._solid_rects(vertices, indices, (left, top), (scale_x, scale_y))
        # (clip rectangle in pixels from the top-left, texture, first index, end index) per command
        commands = []
        for cmd_list, first in zip(draw_data.cmd_lists, firsts, strict=True):
            for cmd in cmd_list.cmd_buffer:
                clip = cmd.clip_rect
                x0 = max(int((clip.x - left) * scale_x), 0)
                y0 = max(int((clip.y - top) * scale_y), 0)
                x1 = min(int((clip.z - left) * scale_x), fb_w)
                y1 = min(int((clip.w - top) * scale_y), fb_h)
                if x1 > x0 and y1 > y0:
                    start = first + cmd.idx_offset
                    commands.append(((x0, y0, x1, y1), cmd.tex_ref.get_tex_id(), start, start + cmd.elem_count))
        # Each solid rectangle within its clip rect, in drawing order; then what of it no later
        # one covers (a dock node's background under its window's, a bar under its own
        # colour): only that is cleared, the rest would be overwritten anyway.
        covered = [
            (k, _intersect(rect, clip))
            for clip, tex_id, start, end in commands
            for k, (rect, _, _) in solids.get(tex_id, {}).items()
            if start <= k < end
        ]
        visible = {
            k: [r for r in _subtract([rect], [later for _, later in covered[n + 1 :]]) if r[2] > r[0] and r[3] > r[1]]
            for n, (k, rect) in enumerate(covered)
        }
        if fill is not None:
            self._fill(framebuffer, fill, [rect for _, rect in covered], fb_w, fb_h)
        textures = self._textures
        bound = None
        try:
            for (x0, y0, x1, y1), tex_id, start, end in commands:
                if tex_id != bound:
                    texture = textures.get(tex_id)
                    if texture is None:  # an image whose texture was never registered
                        self._warn_unknown(tex_id)
                        continue
                    texture.use(0)
                    bound = tex_id
                scissor = (x0, fb_h - y1, x1 - x0, y1 - y0)
                # Indices are 32-bit and rebased by _pack, so imgui never needs a vertex
                # offset (it only emits one when the backend announces RendererHasVtxOffset).
                # Draw in order, with each solid rectangle in this range cleared in its place.
                next_index = start
                solid = solids.get(tex_id, {})
                for k in sorted(k for k in solid if start <= k < end) if solid else ():
                    if k > next_index:
                        framebuffer.scissor = scissor
                        self._vao.render(moderngl.TRIANGLES, vertices=k - next_index, first=next_index)
                    _, colour, strips = solid[k]
                    for cx0, cy0, cx1, cy1 in visible.get(k, ()):  # the rectangle within the clip rect
                        framebuffer.clear(*colour, viewport=(cx0, fb_h - cy1, cx1 - cx0, cy1 - cy0))
                    for strip in strips:  # the rest of the quad, drawn where the clear did not reach
                        sx0, sy0, sx1, sy1 = _intersect(strip, (x0, y0, x1, y1))
                        if sx1 > sx0 and sy1 > sy0:
                            framebuffer.scissor = (sx0, fb_h - sy1, sx1 - sx0, sy1 - sy0)
                            self._vao.render(moderngl.TRIANGLES, vertices=6, first=k)
                    next_index = k + 6
                if end > next_index:
                    framebuffer.scissor = scissor
                    self._vao.render(moderngl.TRIANGLES, vertices=end - next_index, first=next_index)
        finally:
            framebuffer.scissor = None
            framebuffer.depth_mask = depth_mask
            ctx.disable(moderngl.BLEND)

    @staticmethod
    def _fill(framebuffer, fill, covered: list, fb_w: int, fb_h: int) -> None:
        """Clear the pixels outside ``fill``'s keep rectangles and ``covered`` to its colour."""
        colour, keep = fill
        depth_mask = framebuffer.depth_mask
        framebuffer.depth_mask = False
        try:
            for x0, y0, x1, y1 in _subtract([(0, 0, fb_w, fb_h)], [*keep, *covered]):
                framebuffer.clear(*colour, 1.0, viewport=(x0, fb_h - y1, x1 - x0, y1 - y0))
        finally:
            framebuffer.depth_mask = depth_mask

    def _solid_rects(
        self, vertices: np.ndarray, indices: np.ndarray, origin: tuple[float, float], scale: tuple[float, float]
    ) -> dict:
        """Large opaque one-colour quads among the draw data, to be cleared, not drawn.

        Most of the UI's pixels are window, panel and bar backgrounds: quads of one opaque
        colour on an opaque white texel of the atlas (the white pixel, or the inside of a
        baked rounded corner). Drawn, each pixel costs a bilinear texture fetch and a blend on
        a software rasterizer; a scissored clear to the same colour writes the same bytes
        (colour c/255 times white 1.0 times alpha 1.0, i.e. c) for a fraction of the cost. The
        clear covers the whole pixels whose centres lie inside the quad's largest axis-aligned
        rectangle; what the quad covers outside it (a slanted side, a half pixel) is drawn, with
        the scissor limited to the strips around the rectangle, so every pixel gets what the
        triangles alone would give it. Drawing order is kept: the draw around each quad is split
        there.

        Args:
            vertices, indices: the joined draw lists (``_pack``).
            origin: ``display_pos``; scale: ``framebuffer_scale`` (pixels per display unit).

        Returns {texture id: {first index of the quad: ((x0, y0, x1, y1) pixels from the
        top-left, (r, g, b, a) floats, [strips (x0, y0, x1, y1) to draw the quad in])}}.
        """
        atlas = imgui.get_io().fonts.tex_data
        if atlas is None or indices.size < 6 or atlas.tex_id not in self._owned:
            return {}
        v = vertices.view(_VERTEX_DTYPE)
        tri = indices[: indices.size - indices.size % 3].reshape(-1, 3).astype(np.int64)
        # Two consecutive triangles (a, b, c), (a, c, d) make the quad a, b, c, d (PrimRect
        # emits (a, a+1, a+2), (a, a+2, a+3); baked rounded corners emit other numberings).
        pattern = (tri[1:, 0] == tri[:-1, 0]) & (tri[1:, 1] == tri[:-1, 2])
        candidates = np.nonzero(pattern)[0]
        if candidates.size == 0:
            return {}
        quad = np.stack([tri[candidates, 0], tri[candidates, 1], tri[candidates, 2], tri[candidates + 1, 2]], axis=1)
        pos = (v["pos"][quad] - np.asarray(origin, np.float32)) * np.asarray(scale, np.float32)  # (Q, 4, 2)
        lo, hi = pos.min(axis=1), pos.max(axis=1)
        big = np.nonzero(np.prod(hi - lo, axis=1) >= _MIN_CLEAR_AREA)[0]  # (most quads are glyphs)
        candidates, quad, pos, lo, hi = candidates[big], quad[big], pos[big], lo[big], hi[big]
        col = v["col"][quad]  # (Q, 4, 4) uint8
        uv = v["uv"][quad]
        keep = np.all(col == col[:, :1], axis=(1, 2)) & (col[:, 0, 3] == 255) & np.all(uv == uv[:, :1], axis=(1, 2))
        rects, ok = _inscribed_rects(pos[keep].astype(np.float64))
        area = (rects[:, 2] - rects[:, 0]) * (rects[:, 3] - rects[:, 1])
        good = ok & (area >= _MIN_CLEAR_AREA)
        chosen = np.nonzero(keep)[0][good]
        bounds = np.concatenate([np.floor(lo[chosen]), np.ceil(hi[chosen])], axis=1).astype(np.int64)
        solid = {}
        last = -2
        for t, rect, box, rgba, (u, v_) in zip(
            candidates[chosen].tolist(),
            rects[good].tolist(),
            bounds.tolist(),
            col[chosen, 0].tolist(),
            uv[chosen, 0].tolist(),
            strict=True,
        ):
            if t == last + 1 or not self._opaque_white(atlas, u, v_):
                continue  # (a fan's next pair shares a triangle with the one taken)
            rect = tuple(rect)
            solid[3 * t] = (rect, tuple(c / 255.0 for c in rgba), _subtract([tuple(box)], [rect]))
            last = t
        return {atlas.tex_id: solid} if solid else {}

    def _opaque_white(self, atlas, u: float, v: float) -> bool:
        """Whether sampling the atlas (bilinear) at (u, v) gives exactly opaque white."""
        key = (u, v)
        if key not in self._white_texels:
            width, height = atlas.width, atlas.height
            pixels = atlas.get_pixels_array().reshape(height, width, -1)
            x, y = u * width - 0.5, v * height - 0.5
            xs = np.clip([int(np.floor(x)), int(np.floor(x)) + 1], 0, width - 1)
            ys = np.clip([int(np.floor(y)), int(np.floor(y)) + 1], 0, height - 1)
            self._white_texels[key] = bool(np.all(pixels[np.ix_(ys, xs)] == 255))
        return self._white_texels[key]

    @staticmethod
    def _pack(draw_data: imgui.ImDrawData) -> tuple[np.ndarray, np.ndarray, list[int]]:
        """All draw lists in one vertex and one index array: (V * 20,) uint8 vertex bytes,
        (I,) uint32 indices shifted to point into the joined vertices, and the first index of
        each list. A few thousand vertices: well under a millisecond of copying."""
        vertex_parts, index_parts, firsts = [], [], []
        base = first = 0
        for cmd_list in draw_data.cmd_lists:
            n_vtx, n_idx = cmd_list.vtx_buffer.size(), cmd_list.idx_buffer.size()
            vertex_parts.append(_view(cmd_list.vtx_buffer.data_address(), n_vtx * _VERTEX_SIZE, np.uint8))
            index_parts.append(_view(cmd_list.idx_buffer.data_address(), n_idx, np.uint32) + np.uint32(base))
            firsts.append(first)
            base += n_vtx
            first += n_idx
        empty = np.zeros(0, np.uint8)
        vertices = np.concatenate(vertex_parts) if vertex_parts else empty
        indices = np.concatenate(index_parts) if index_parts else empty.view(np.uint32)
        return vertices, indices, firsts

    def _warn_unknown(self, tex_id: int) -> None:
        if tex_id not in self._warned:
            self._warned.add(tex_id)
            warnings.warn(
                f"imgui drew texture {tex_id}, which is not registered with ImguiRenderer.register_texture; skipped",
                RuntimeWarning,
                stacklevel=3,
            )

    @staticmethod
    def _upload(buffer: moderngl.Buffer, data: np.ndarray) -> None:
        # Orphaning gives the buffer new storage (glBufferData with no data), so the write
        # never has to wait for last frame's UI draws to finish reading the old one.
        size = buffer.size if data.nbytes <= buffer.size else max(data.nbytes, 2 * buffer.size)
        buffer.orphan(size)
        buffer.write(data)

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


def _intersect(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> tuple[int, int, int, int]:
    """Intersection of two (x0, y0, x1, y1) rectangles (empty ones have x1 <= x0 or y1 <= y0)."""
    return max(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), min(a[3], b[3])


def _subtract(rects: list[tuple[int, int, int, int]], cuts: list[tuple[int, int, int, int]]) -> list:
    """What of ``rects`` (disjoint (x0, y0, x1, y1)) lies outside every rectangle of ``cuts``,
    as disjoint rectangles: each cut splits what it overlaps into up to four bands."""
    for cx0, cy0, cx1, cy1 in cuts:
        if cx1 <= cx0 or cy1 <= cy0:
            continue
        out = []
        for x0, y0, x1, y1 in rects:
            if cx0 >= x1 or cx1 <= x0 or cy0 >= y1 or cy1 <= y0:
                out.append((x0, y0, x1, y1))
                continue
            if cy0 > y0:
                out.append((x0, y0, x1, cy0))  # above the cut
            if cy1 < y1:
                out.append((x0, cy1, x1, y1))  # below
            my0, my1 = max(y0, cy0), min(y1, cy1)
            if cx0 > x0:
                out.append((x0, my0, cx0, my1))  # left of it
            if cx1 < x1:
                out.append((cx1, my0, x1, my1))  # right of it
        rects = out
    return rects


def _inscribed_rects(quads: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each convex quad ((Q, 4, 2) corners in order), the whole pixels (x0, y0, x1, y1)
    whose centres lie strictly inside it within its second-smallest to second-largest x and y
    (the largest axis-aligned rectangle of a rectangle or of imgui's slanted nine-slice quads).

    Returns (Q, 4) int64 rectangles and (Q,) bool: convex, non-empty and all inside.
    """
    edges = np.roll(quads, -1, axis=1) - quads  # (Q, 4, 2)
    nxt = np.roll(edges, -1, axis=1)
    turn = edges[..., 0] * nxt[..., 1] - edges[..., 1] * nxt[..., 0]  # (Q, 4)
    orientation = np.where(np.all(turn > 0, axis=1), 1.0, np.where(np.all(turn < 0, axis=1), -1.0, 0.0))
    xs, ys = np.sort(quads[..., 0], axis=1), np.sort(quads[..., 1], axis=1)
    # pixel i's centre is i + 0.5: the first strictly right of xs[1], the last strictly left of xs[2]
    x0, x1 = np.floor(xs[:, 1] - 0.5) + 1, np.ceil(xs[:, 2] + 0.5) - 1
    y0, y1 = np.floor(ys[:, 1] - 0.5) + 1, np.ceil(ys[:, 2] + 0.5) - 1
    centres = np.stack(
        [
            np.stack([x0 + 0.5, y0 + 0.5], -1),
            np.stack([x1 - 0.5, y0 + 0.5], -1),
            np.stack([x1 - 0.5, y1 - 0.5], -1),
            np.stack([x0 + 0.5, y1 - 0.5], -1),
        ],
        axis=1,
    )  # (Q, 4, 2)
    rel = centres[:, :, None, :] - quads[:, None, :, :]  # (Q, corner, edge start, 2)
    side = edges[:, None, :, 0] * rel[..., 1] - edges[:, None, :, 1] * rel[..., 0]
    # inside every edge by a margin (no pixel centre on an edge, where the fill rule decides)
    margin = 1e-3 * np.linalg.norm(edges, axis=2)[:, None, :]
    inside = np.all(side * orientation[:, None, None] > margin, axis=(1, 2))
    ok = (orientation != 0) & (x1 > x0) & (y1 > y0) & inside
    return np.stack([x0, y0, x1, y1], axis=1).astype(np.int64), ok
