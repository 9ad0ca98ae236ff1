"""GPU drawable of a ``BodyMeshNode``: linear blend skinning in the vertex shader.

Uploaded once: rest vertices, rest normals, top-4 skin joints and weights, faces, and all
frames' joint transforms (``T x 55 x 3`` RGBA32F texels). A frame costs one uniform.
"""

from __future__ import annotations

import numpy as np

from motionscope.viewer.drawables import DATA_UNIT, FrameState, set_uniform, set_view
from motionscope.viewer.gpu_data import DataTexture
from motionscope.viewer.scene import BodyMeshNode


class MeshDrawable:
    casts_shadow = True

    def __init__(self, renderer, node: BodyMeshNode):
        ctx = renderer.ctx
        normals = node.rest_normals
        v = len(node.rest_vertices)
        vert = np.zeros(v, dtype=[("p", "f4", 3), ("n", "f4", 3), ("j", "i4", 4), ("w", "f4", 4)])
        vert["p"], vert["n"], vert["j"], vert["w"] = node.rest_vertices, normals, node.skin_joints, node.skin_weights
        self.vbo = ctx.buffer(vert.tobytes())
        self.ibo = ctx.buffer(np.ascontiguousarray(node.faces, np.int32).tobytes())
        self.texture = DataTexture(ctx, node.transforms.reshape(-1, 4))
        self.num_frames = node.num_frames
        self.joints_per_frame = node.transforms.shape[1]
        self.color = node.color if len(node.color) == 4 else (*node.color, 1.0)
        self.programs = {False: renderer.program("skinned_mesh.vert", "lit.frag"),
                         True: renderer.program("skinned_mesh.vert", "shadow.frag")}
        self.vaos = {
            shadow: ctx.vertex_array(prog, [(self.vbo, "3f 3f 4i 4f", "in_position", "in_normal",
                                             "in_joints", "in_weights")],
                                     index_buffer=self.ibo, index_element_size=4, skip_errors=True)
            for shadow, prog in self.programs.items()}

    def draw(self, state: FrameState, frame: int) -> None:
        prog = self.programs[state.shadow_pass]
        set_view(prog, state)
        self.texture.use(DATA_UNIT)
        set_uniform(prog, "u_transforms", DATA_UNIT)
        set_uniform(prog, "u_frame", int(min(max(frame, 0), self.num_frames - 1)))
        set_uniform(prog, "u_joints_per_frame", self.joints_per_frame)
        set_uniform(prog, "u_color", tuple(float(c) for c in self.color))
        self.vaos[state.shadow_pass].render()

    def release(self) -> None:
        for vao in self.vaos.values():
            vao.release()
        for obj in (self.vbo, self.ibo, self.texture):
            obj.release()
