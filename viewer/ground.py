"""The ground under a scene: grid and fade (``shaders/ground.*``), darkened by the contact
shadow that the renderer gathered in the view's alpha channel first (``Renderer._shadow_pass``).

One quad centred under the view target, as large as the distance at which it has faded into
the background. The web page draws it the same way (``viewer/web/static/gl.js``).
"""

from __future__ import annotations

import numpy as np

from motionscope.viewer.drawables import set_uniform, set_view

BASE_COLOR = (0.86, 0.865, 0.875)
LINE_COLOR = (0.60, 0.62, 0.66)
CELL = 0.25  # minor grid spacing, metres
#: The ground fades into the background at max(FADE_MIN_RADIUS, FADE_PER_DISTANCE x camera distance) metres.
FADE_MIN_RADIUS, FADE_PER_DISTANCE = 6.0, 2.5

_QUAD = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], np.float32)
_INDICES = np.array([0, 1, 2, 0, 2, 3], np.int32)


class Ground:
    """GL objects of the ground; ``draw`` once per view, after the opaque drawables."""

    def __init__(self, renderer):
        ctx = renderer.ctx
        self.program = renderer.program("ground.vert", "ground.frag")
        self.corners = ctx.buffer(_QUAD.tobytes())
        self.indices = ctx.buffer(_INDICES.tobytes())
        self.vao = ctx.vertex_array(
            self.program, [(self.corners, "2f", "in_corner")], index_buffer=self.indices, index_element_size=4
        )

    def draw(self, camera, state, ground_height: float, background) -> None:
        """Draw the ground seen by ``camera`` (``state``: the view's ``FrameState``)."""
        target = np.asarray(camera.target, np.float64)
        fade_radius = float(max(FADE_MIN_RADIUS, FADE_PER_DISTANCE * camera.distance))
        prog = self.program
        set_view(prog, state)
        set_uniform(prog, "u_center", (float(target[0]), float(target[2])))
        set_uniform(prog, "u_extent", fade_radius)  # beyond it the ground has faded out anyway
        set_uniform(prog, "u_height", float(ground_height))
        set_uniform(prog, "u_base", BASE_COLOR)
        set_uniform(prog, "u_line", LINE_COLOR)
        set_uniform(prog, "u_background", tuple(float(c) for c in background))
        set_uniform(prog, "u_cell", CELL)
        set_uniform(prog, "u_fade_center", (float(target[0]), float(target[2])))
        set_uniform(prog, "u_fade_radius", fade_radius)
        self.vao.render()

    def release(self) -> None:
        self.vao.release()
        self.corners.release()
        self.indices.release()
