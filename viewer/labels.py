"""Text labels: a bitmap font baked at start-up into a texture, one quad per character.

The font is Pillow's built-in one (``ImageFont.load_default(size)``, no font file to ship or
find), rasterised once with a 1-pixel dark outline so labels read on the light ground and on
bodies alike. Printable ASCII only; anything else shows as '?'.
"""

from __future__ import annotations

import math

import numpy as np

from motionscope.viewer.drawables import DATA_UNIT, FrameState, set_uniform, set_view
from motionscope.viewer.gpu_data import DataTexture, pack_points
from motionscope.viewer.scene import LabelsNode

FONT_UNIT = 2
FONT_SIZE = 13
_FIRST, _LAST = 32, 126


class FontAtlas:
    """Glyphs 32..126 in a 2-channel texture (fill, outline) with their metrics in pixels."""

    def __init__(self, ctx, size: int = FONT_SIZE, width: int = 512):
        from PIL import Image, ImageDraw, ImageFont

        import moderngl

        font = ImageFont.load_default(size=size)
        ascent, descent = font.getmetrics()
        self.line_height = ascent + descent + 2
        pad = 1
        chars = [chr(c) for c in range(_FIRST, _LAST + 1)]
        advances = [font.getlength(ch) for ch in chars]
        cells, x, y = [], 0, 0
        for adv in advances:
            w = int(math.ceil(adv)) + 2 * pad + 1
            if x + w > width:
                x, y = 0, y + self.line_height
            cells.append((x, y, w, self.line_height))
            x += w
        height = y + self.line_height
        fill = Image.new("L", (width, height), 0)
        outline = Image.new("L", (width, height), 0)
        draw_fill, draw_outline = ImageDraw.Draw(fill), ImageDraw.Draw(outline)
        for ch, (cx, cy, _, _) in zip(chars, cells, strict=True):
            draw_fill.text((cx + pad, cy + pad), ch, font=font, fill=255)
            draw_outline.text((cx + pad, cy + pad), ch, font=font, fill=255, stroke_width=1, stroke_fill=255)
        data = np.stack([np.asarray(fill), np.asarray(outline)], axis=-1)
        self.size = (width, height)
        self.texture = ctx.texture(self.size, 2, np.ascontiguousarray(data).tobytes(), dtype="f1")
        self.texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.cells = {ch: cell for ch, cell in zip(chars, cells, strict=True)}
        self.advances = {ch: adv for ch, adv in zip(chars, advances, strict=True)}

    def layout(self, text: str) -> list[tuple[float, tuple[int, int, int, int]]]:
        """[(pen x in pixels, atlas cell)] for each character of ``text``."""
        out, pen = [], 0.0
        for ch in text:
            ch = ch if ch in self.cells else "?"
            out.append((round(pen), self.cells[ch]))
            pen += self.advances[ch]
        return out

    def release(self) -> None:
        self.texture.release()


class LabelsDrawable:
    casts_shadow = False

    def __init__(self, renderer, node: LabelsNode):
        ctx = renderer.ctx
        if renderer._labels is None:
            renderer._labels = FontAtlas(ctx)
        self.font = renderer._labels
        self.texture = DataTexture(ctx, pack_points(node.data))
        self.num_frames, self.per_frame = node.data.shape[0], node.data.shape[1]
        rows = []
        dx, dy = node.offset_px
        top = dy - self.font.line_height / 2.0  # the text's middle sits at dy (y down)
        for point, text in enumerate(node.texts):
            for pen, (gx, gy, gw, gh) in self.font.layout(text):
                rows.append((point, dx + pen, top, gx, gy, gw, gh))
        inst = np.zeros(len(rows), dtype=[("i", "i4"), ("o", "f4", 2), ("g", "f4", 4)])
        for k, (point, ox, oy, gx, gy, gw, gh) in enumerate(rows):
            inst[k] = (point, (ox, oy), (gx, gy, gw, gh))
        self.count = len(rows)
        self.color = node.color if len(node.color) == 4 else (*node.color, 1.0)
        self.program = renderer.program("labels.vert", "labels.frag")
        corners = np.array([[0, 0], [1, 0], [0, 1], [1, 1]], np.float32)
        self.corner_buffer = ctx.buffer(corners.tobytes())
        self.instance_buffer = ctx.buffer(inst.tobytes()) if self.count else None
        self.vao = None
        if self.count:
            self.vao = ctx.vertex_array(
                self.program,
                [
                    (self.corner_buffer, "2f", "in_corner"),
                    (self.instance_buffer, "1i 2f 4f /i", "in_point", "in_offset", "in_glyph"),
                ],
            )

    def draw(self, state: FrameState, frame: int) -> None:
        if self.vao is None or state.shadow_pass:
            return
        import moderngl

        prog = self.program
        set_view(prog, state)
        self.texture.use(DATA_UNIT)
        self.font.texture.use(FONT_UNIT)
        set_uniform(prog, "u_points", DATA_UNIT)
        set_uniform(prog, "u_atlas", FONT_UNIT)
        set_uniform(prog, "u_origin", self.texture.origin(frame))
        set_uniform(prog, "u_viewport_size", (float(state.viewport[2]), float(state.viewport[3])))
        set_uniform(prog, "u_atlas_size", (float(self.font.size[0]), float(self.font.size[1])))
        set_uniform(prog, "u_color", tuple(float(c) for c in self.color))
        self.vao.render(moderngl.TRIANGLE_STRIP, instances=self.count)

    def release(self) -> None:
        if self.vao is not None:
            self.vao.release()
            self.instance_buffer.release()
        self.corner_buffer.release()
        self.texture.release()
