"""GPU drawable of a ``BodyMeshNode``: linear blend skinning in the vertex shader.

Uploaded once: rest vertices, rest normals, top-4 skin joints and weights, faces, and all
frames' joint transforms (``T x 55 x 3`` RGBA32F texels). A frame costs one uniform.

On llvmpipe the mesh's cost is mostly per (small) triangle, so the colour is a uniform of the
fragment stage (``mesh.frag``) rather than a varying, and an opaque mesh is drawn without
blending.
"""

from __future__ import annotations

import numpy as np

from motionscope.engine.skeleton import SMPLX_PARENTS
from motionscope.viewer.drawables import DATA_UNIT, FrameState, segment_set, set_uniform, set_view, sphere_set
from motionscope.viewer.gpu_data import DataTexture, pack_points
from motionscope.viewer.scene import BodyMeshNode

#: Shadow proxy: the mesh's contact shadow is cast by fat capsules along the body bones
#: (the shadow is soft anyway), which costs a few hundred vertices instead of the mesh's
#: ten thousand skinned ones. Radius (m) of the capsule ending at each body joint.
SHADOW_PROXY_RADIUS = {
    1: 0.09,
    2: 0.09,
    3: 0.12,
    4: 0.065,
    5: 0.065,
    6: 0.13,
    7: 0.05,
    8: 0.05,
    9: 0.13,
    10: 0.04,
    11: 0.04,
    12: 0.05,
    13: 0.06,
    14: 0.06,
    15: 0.09,
    16: 0.05,
    17: 0.05,
    18: 0.045,
    19: 0.045,
    20: 0.04,
    21: 0.04,
}
#: ... and a sphere (joint, radius in m) for the head.
SHADOW_PROXY_HEAD = (15, 0.11)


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
        self.texture = DataTexture(ctx, node.transforms.reshape(node.num_frames, -1, 4))
        self.num_frames = node.num_frames
        self.joints_per_frame = node.transforms.shape[1]
        self.color = node.color if len(node.color) == 4 else (*node.color, 1.0)
        # A closed body mesh hides its back faces: cull them (half the triangles llvmpipe
        # rasterises). Which side is the back follows from the sign of the mesh's volume.
        v, f = node.rest_vertices.astype(np.float64), node.faces
        volume = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6.0
        self.front_face = "ccw" if volume >= 0 else "cw"
        self.program = renderer.program("skinned_mesh.vert", "mesh.frag")
        self.vao = ctx.vertex_array(
            self.program,
            [(self.vbo, "3f 3f 4i 4f", "in_position", "in_normal", "in_joints", "in_weights")],
            index_buffer=self.ibo,
            index_element_size=4,
        )
        # Shadow proxy over the joints (uploaded once too, T x 55 texels).
        self.joints = DataTexture(ctx, pack_points(node.joints))
        ids = np.array(sorted(SHADOW_PROXY_RADIUS), np.int32)
        radii = np.array([SHADOW_PROXY_RADIUS[j] for j in ids], np.float32)
        ends = np.stack([[SMPLX_PARENTS[j] for j in ids], ids], axis=1).astype(np.int32)
        white = np.ones((len(ids), 4), np.float32)
        self.proxy = [
            segment_set(renderer, self.joints, ends, white, radii),
            sphere_set(
                renderer,
                self.joints,
                np.array([SHADOW_PROXY_HEAD[0]], np.int32),
                white[:1],
                np.array([SHADOW_PROXY_HEAD[1]], np.float32),
            ),
        ]

    @property
    def opaque(self) -> bool:
        """Drawn before the ground with blending off (the renderer asks); ``color`` may change
        between frames (the app makes a mesh see-through to show its skeleton)."""
        return self.color[3] >= 1.0

    def draw(self, state: FrameState, frame: int) -> None:
        if state.shadow_pass:
            for part in self.proxy:
                part.draw(state, frame)
            return
        prog = self.program
        set_view(prog, state)
        self.texture.use(DATA_UNIT)
        set_uniform(prog, "u_transforms", DATA_UNIT)
        set_uniform(prog, "u_origin", self.texture.origin(frame))
        set_uniform(prog, "u_color", tuple(float(c) for c in self.color))
        import moderngl

        ctx = self.program.ctx
        ctx.front_face = self.front_face
        ctx.cull_face = "back"
        ctx.enable(moderngl.CULL_FACE)
        self.vao.render()
        ctx.disable(moderngl.CULL_FACE)

    def release(self) -> None:
        for part in self.proxy:
            part.release()
        for obj in (self.vao, self.vbo, self.ibo, self.texture, self.joints):
            obj.release()
