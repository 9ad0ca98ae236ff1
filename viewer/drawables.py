"""GPU drawables for the scene's point-based nodes: spheres, capsules, skeletons, markers,
lines, axes. Each uploads its node's data once (``DataTexture``) and draws a frame by
setting a uniform.

Drawables are made and cached by the ``Renderer``; user code works with scene nodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motionscope.viewer.gpu_data import DataTexture, pack_points
from motionscope.viewer.scene import AxesNode, LinesNode, MarkersNode, SkeletonNode

# Texture unit of per-frame data (the ground's shadow texture uses unit 1, fonts unit 2).
DATA_UNIT = 0
#: Casters are inflated this much in the shadow pass: the soft rim of the footprint then
#: reaches past the limb, which reads as a penumbra.
SHADOW_RADIUS_SCALE = 1.8
#: How much full contact darkens the ground (1 - strength at a touching caster).
SHADOW_STRENGTH = 0.65
#: Height (metres) over which a caster's shadow fades out.
SHADOW_FALLOFF = 0.45


@dataclass
class FrameState:
    """What every drawable needs to draw one view: matrices and viewport, set per render."""

    view_proj: bytes  # column-major mat4
    eye: tuple  # camera position (3,)
    key_dir: tuple  # unit vector towards the key light, world
    viewport: tuple  # (x, y, w, h) pixels
    shadow_pass: bool = False
    ground_height: float = 0.0


def set_uniform(program, name: str, value) -> None:
    """Set ``name`` if the (optimising) GLSL compiler kept it."""
    member = program.get(name, None)
    if member is None:
        return
    if isinstance(value, bytes):
        member.write(value)
    else:
        member.value = value


def set_view(program, state: FrameState) -> None:
    set_uniform(program, "u_view_proj", state.view_proj)
    set_uniform(program, "u_eye", tuple(float(v) for v in state.eye))
    set_uniform(program, "u_key_dir", state.key_dir)
    set_uniform(program, "u_ground_height", float(state.ground_height))
    set_uniform(program, "u_falloff", SHADOW_FALLOFF)
    set_uniform(program, "u_shadow_strength", SHADOW_STRENGTH)


class _Instanced:
    """Instanced unit mesh whose instances index into a per-frame point texture.

    Two vertex arrays over the same instance buffer: the lit unit mesh, and for the
    contact-shadow pass one quad a caster (``shadow_splat.*``: the footprint shaded
    analytically, a few triangles instead of a tessellated capsule's hundred).
    """

    def __init__(
        self,
        renderer,
        vertex_shader: str,
        unit_buffers,
        instance_format: str,
        instance_attrs: tuple[str, ...],
        instances: bytes,
        count: int,
        points: DataTexture,
        splat_defines: dict[str, object] | None = None,
    ):
        ctx = renderer.ctx
        self.renderer = renderer
        self.count = count
        self.points = points
        self.instance_buffer = ctx.buffer(instances) if count else None
        self.programs = {
            False: renderer.program(vertex_shader, "lit.frag"),
            True: renderer.program("shadow_splat.vert", "shadow_splat.frag", splat_defines),
        }
        unit_buffers = {False: unit_buffers, True: renderer.splat_quad}
        self.vaos = {}
        if count:
            for shadow, prog in self.programs.items():
                vbo_specs, ibo = unit_buffers[shadow]
                self.vaos[shadow] = ctx.vertex_array(
                    prog,
                    [*vbo_specs, (self.instance_buffer, instance_format + " /i", *instance_attrs)],
                    index_buffer=ibo,
                    index_element_size=4,
                    skip_errors=True,
                )
        self.radius_scale = 1.0
        self.ramp_length = 0.0

    def draw(self, state: FrameState, frame: int) -> None:
        if not self.count:
            return
        prog = self.programs[state.shadow_pass]
        set_view(prog, state)
        self.points.use(DATA_UNIT)
        set_uniform(prog, "u_points", DATA_UNIT)
        set_uniform(prog, "u_origin", self.points.origin(frame))
        scale = self.radius_scale * (SHADOW_RADIUS_SCALE if state.shadow_pass else 1.0)
        set_uniform(prog, "u_radius_scale", scale)
        set_uniform(prog, "u_ramp_length", self.ramp_length)
        self.vaos[state.shadow_pass].render(instances=self.count)

    def release(self) -> None:
        for vao in self.vaos.values():
            vao.release()
        if self.instance_buffer is not None:
            self.instance_buffer.release()


def sphere_set(renderer, points: DataTexture, indices: np.ndarray, colors: np.ndarray, radii: np.ndarray) -> _Instanced:
    """Spheres at points ``indices`` of each frame, with (n, 4) colours and (n,) radii."""
    n = len(indices)
    inst = np.zeros(n, dtype=[("i", "i4"), ("c", "f4", 4), ("r", "f4")])
    inst["i"], inst["c"], inst["r"] = indices, colors, radii
    return _Instanced(
        renderer,
        "spheres.vert",
        renderer.unit_sphere,
        "1i 4f 1f",
        ("in_point", "in_color", "in_radius"),
        inst.tobytes(),
        n,
        points,
        {"SPHERES": 1},
    )


def segment_set(renderer, points: DataTexture, ends: np.ndarray, colors: np.ndarray, radii: np.ndarray) -> _Instanced:
    """Capsules between point pairs ``ends`` (n, 2) of each frame."""
    n = len(ends)
    inst = np.zeros(n, dtype=[("e", "i4", 2), ("c", "f4", 4), ("r", "f4")])
    if n:
        inst["e"], inst["c"], inst["r"] = np.asarray(ends).reshape(n, 2), colors, radii
    return _Instanced(
        renderer,
        "segments.vert",
        renderer.unit_capsule,
        "2i 4f 1f",
        ("in_ends", "in_color", "in_radius"),
        inst.tobytes(),
        n,
        points,
    )


class PointsDrawable:
    """A node's points uploaded once, drawn as any number of sphere/segment sets."""

    casts_shadow = True

    def __init__(self, renderer, data: np.ndarray):
        self.texture = DataTexture(renderer.ctx, pack_points(data))
        self.num_frames, self.per_frame = data.shape[0], data.shape[1]
        self.parts: list[_Instanced] = []

    def draw(self, state: FrameState, frame: int) -> None:
        for part in self.parts:
            part.draw(state, frame)

    def release(self) -> None:
        for part in self.parts:
            part.release()
        self.texture.release()


class SkeletonDrawable(PointsDrawable):
    def __init__(self, renderer, node: SkeletonNode):
        super().__init__(renderer, node.joints)
        j = self.per_frame
        self.parts.append(
            sphere_set(
                renderer, self.texture, np.arange(j), node.joint_colors(), np.full(j, node.joint_radius, np.float32)
            )
        )
        bones = np.asarray(node.bones(), np.int32).reshape(-1, 2)
        self.parts.append(
            segment_set(
                renderer, self.texture, bones, node.bone_colors(), np.full(len(bones), node.bone_radius, np.float32)
            )
        )


class MarkersDrawable(PointsDrawable):
    def __init__(self, renderer, node: MarkersNode):
        super().__init__(renderer, node.data)
        n = self.per_frame
        self.parts.append(sphere_set(renderer, self.texture, np.arange(n), node.colors, node.radius))


class LinesDrawable(PointsDrawable):
    casts_shadow = False

    def __init__(self, renderer, node: LinesNode):
        super().__init__(renderer, node.data)
        n = node.num_lines
        ends = np.stack([np.arange(n) * 2, np.arange(n) * 2 + 1], axis=1).astype(np.int32)
        part = segment_set(renderer, self.texture, ends, node.colors, np.full(n, node.radius, np.float32))
        part.ramp_length = node.ramp_length
        self.parts.append(part)


class AxesDrawable(PointsDrawable):
    casts_shadow = False

    def __init__(self, renderer, node: AxesNode):
        super().__init__(renderer, node.data)
        ends = np.array([[0, 1], [0, 2], [0, 3]], np.int32)
        colors = np.array([[0.85, 0.2, 0.2, 1], [0.2, 0.7, 0.25, 1], [0.2, 0.35, 0.9, 1]], np.float32)
        self.parts.append(segment_set(renderer, self.texture, ends, colors, np.full(3, node.radius, np.float32)))
        self.parts.append(
            sphere_set(
                renderer,
                self.texture,
                np.array([0]),
                np.array([[0.9, 0.9, 0.9, 1]], np.float32),
                np.array([node.radius * 1.8], np.float32),
            )
        )
