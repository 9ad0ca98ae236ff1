"""The ground under a scene: grid, contact shadow and fade (``shaders/ground.*``).

One quad centred under the view target, as large as the distance at which it has faded into
the background. It is drawn in two pieces that tile it exactly: the contact shadow's square,
whose shader takes the shadow tap, and the ring around it, whose shader leaves it out
(``CONTACT_SHADOW 0``). On a software rasterizer a branch does not skip the tap, and the
tap was the dearest part of the ground, which covers most of the pixels; the shadow is zero
outside its square anyway, so the picture is the same. The ring is four trapezoids through
the square's corners: the pieces share every edge vertex for vertex (no T-junctions), so no
pixel is left out or drawn twice.
"""

from __future__ import annotations

import numpy as np

from motionscope.viewer.camera import gl_bytes
from motionscope.viewer.drawables import set_uniform, set_view

SHADOW_STRENGTH = 0.65
BASE_COLOR = (0.86, 0.865, 0.875)
LINE_COLOR = (0.60, 0.62, 0.66)
CELL = 0.25  # minor grid spacing, metres

# Corners in the quad's units (-1..1): outer 0-3, then the shadow square's 4-7, both
# counter-clockwise from (-, -).
_RING = [(i, (i + 1) % 4, 4 + (i + 1) % 4, i, 4 + (i + 1) % 4, 4 + i) for i in range(4)]
_INDICES = np.array([k for side in _RING for k in side] + [4, 5, 6, 4, 6, 7], np.int32)
_RING_COUNT = 24


class Ground:
    """GL objects of the ground; ``draw`` once per view, after the opaque drawables."""

    def __init__(self, renderer):
        ctx = renderer.ctx
        self.ctx = ctx
        self.shadowed = renderer.program("ground.vert", "ground.frag")
        self.plain = renderer.program("ground.vert", "ground.frag", defines={"CONTACT_SHADOW": 0})
        self.corners = ctx.buffer(reserve=8 * 2 * 4, dynamic=True)
        self.indices = ctx.buffer(_INDICES.tobytes())
        self.vaos = {prog: ctx.vertex_array(prog, [(self.corners, "2f", "in_corner")], index_buffer=self.indices,
                                            index_element_size=4)
                     for prog in (self.shadowed, self.plain)}

    def draw(self, camera, state, ground_height: float, background, shadow=None) -> None:
        """Draw the ground seen by ``camera``.

        Args:
            state: the view's ``FrameState``.
            shadow: ``(texture unit, (4, 4) world -> shadow clip matrix, (cx, cz, half))`` of
                the contact shadow (the square it covers, metres), or None for no shadow.
        """
        target = np.asarray(camera.target, np.float64)
        fade_radius = float(max(6.0, 2.5 * camera.distance))
        extent = fade_radius  # beyond it the ground has faded into the clear colour anyway
        outer = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], np.float64)
        if shadow is not None:
            cx, cz, half = shadow[2]
            lo = np.clip((np.array([cx, cz]) - half - target[[0, 2]]) / extent, -1.0, 1.0)
            hi = np.clip((np.array([cx, cz]) + half - target[[0, 2]]) / extent, -1.0, 1.0)
            inner = np.array([lo, [hi[0], lo[1]], hi, [lo[0], hi[1]]])
        else:
            inner = outer
        self.corners.write(np.concatenate([outer, inner]).astype(np.float32).tobytes())
        for prog in (self.shadowed, self.plain):
            set_view(prog, state)
            set_uniform(prog, "u_center", (float(target[0]), float(target[2])))
            set_uniform(prog, "u_extent", float(extent))
            set_uniform(prog, "u_height", float(ground_height))
            set_uniform(prog, "u_base", BASE_COLOR)
            set_uniform(prog, "u_line", LINE_COLOR)
            set_uniform(prog, "u_background", tuple(float(c) for c in background))
            set_uniform(prog, "u_cell", CELL)
            set_uniform(prog, "u_fade_center", (float(target[0]), float(target[2])))
            set_uniform(prog, "u_fade_radius", fade_radius)
        if shadow is None:
            # inner == outer: the ring is degenerate and the square is the whole quad
            self.vaos[self.plain].render(vertices=6, first=_RING_COUNT)
            return
        unit, shadow_proj, _ = shadow
        set_uniform(self.shadowed, "u_shadow", unit)
        set_uniform(self.shadowed, "u_shadow_proj", gl_bytes(shadow_proj))
        set_uniform(self.shadowed, "u_shadow_strength", SHADOW_STRENGTH)
        self.vaos[self.plain].render(vertices=_RING_COUNT, first=0)
        self.vaos[self.shadowed].render(vertices=6, first=_RING_COUNT)

    def release(self) -> None:
        for vao in self.vaos.values():
            vao.release()
        self.corners.release()
        self.indices.release()
