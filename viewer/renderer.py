"""The renderer: draws a ``Scene`` from a ``Camera`` at a frame into a viewport of a target.

    renderer = Renderer(ctx)
    target = OffscreenTarget(ctx, (1280, 720))
    renderer.render(scene, camera, frame=0, viewport=(0, 0, 640, 720), target=target.fbo)
    renderer.render(other, camera2, frame=0, viewport=(640, 0, 640, 720), target=target.fbo)
    image = target.read()

- Every node is turned into a GPU drawable the first time it is drawn, with all its frames
  uploaded at once; afterwards a frame costs a few uniforms per drawable. Drawables are
  dropped when their node is garbage-collected or re-made when ``node.touch()`` was called.
- ``viewport`` is (x, y, w, h) in pixels with y from the *bottom* (GL convention); only that
  rectangle is cleared and drawn, so several scenes can share one target (side by side,
  the fit debugger, the rating screen). ``viewport_from_top`` converts from top-left origin.
- The same ``Renderer`` works for a window (``target=ctx.screen``) and headless.
- GL state the renderer changes (depth test, blending, viewport, scissor) is restored to
  what a UI pass expects afterwards: no depth test, no scissor, blending off.
"""

from __future__ import annotations

import dataclasses

import weakref

import numpy as np

from motionscope.viewer.camera import Camera, gl_bytes
from motionscope.viewer.drawables import AxesDrawable, FrameState, LinesDrawable, MarkersDrawable, SkeletonDrawable
from motionscope.viewer.gpu_data import splat_quad, unit_capsule, uv_sphere
from motionscope.viewer.ground import Ground
from motionscope.viewer.programs import load_program
from motionscope.viewer.scene import AxesNode, BodyMeshNode, LabelsNode, LinesNode, MarkersNode, Scene, SkeletonNode


#: Where the key light comes from, in view space: up-left behind the camera (``lighting.glsl``).
KEY_LIGHT_VIEW = (-0.45, 0.65, 0.6)


def viewport_from_top(x: int, y: int, w: int, h: int, target_height: int) -> tuple[int, int, int, int]:
    """A viewport given from the top-left corner (UI convention) -> GL's bottom-left one."""
    return (int(x), int(target_height - y - h), int(w), int(h))


def layout_viewports(layout: str, size: tuple[int, int], count: int) -> list[tuple[int, int, int, int]]:
    """Viewports (GL, bottom-left origin) for ``count`` views in a target of ``size``.

    ``single``: one viewport filling the target (all scenes drawn into it).
    ``side-by-side``: ``count`` equal columns, left to right.
    """
    w, h = size
    if layout == "single" or count <= 1:
        return [(0, 0, w, h)] * max(count, 1)
    if layout != "side-by-side":
        raise ValueError(f"unknown layout {layout!r} (single or side-by-side)")
    edges = [round(i * w / count) for i in range(count + 1)]
    return [(edges[i], 0, edges[i + 1] - edges[i], h) for i in range(count)]


class Renderer:
    """Draws scenes on one moderngl context (see module docstring).

    Args:
        ctx: moderngl context (headless or a window's).
        shadows: draw the soft contact shadow on the ground.
    """

    def __init__(self, ctx, shadows: bool = True):
        import moderngl

        self._mgl = moderngl
        self.ctx = ctx
        self.shadows = shadows
        self._drawables: dict[int, tuple[weakref.ref, int, object]] = {}
        self._unit_meshes: dict[str, tuple] = {}
        self._ground = None
        self._labels = None
        self.stats = {"draw_calls": 0}

    # ------------------------------------------------------------------ shared resources
    def program(self, vertex: str, fragment: str, defines: dict[str, object] | None = None):
        return load_program(self.ctx, vertex, fragment, defines)

    @property
    def unit_sphere(self):
        """([(vbo, format, attr)], ibo) of the unit sphere, shared by every sphere set."""
        if "sphere" not in self._unit_meshes:
            v, f = uv_sphere()
            self._unit_meshes["sphere"] = (
                [(self.ctx.buffer(v.tobytes()), "3f", "in_position")],
                self.ctx.buffer(f.tobytes()),
            )
        return self._unit_meshes["sphere"]

    @property
    def unit_capsule(self):
        if "capsule" not in self._unit_meshes:
            offsets, ts, f = unit_capsule()
            data = np.concatenate([offsets, ts[:, None]], axis=1).astype(np.float32)
            self._unit_meshes["capsule"] = (
                [(self.ctx.buffer(data.tobytes()), "3f 1f", "in_offset", "in_t")],
                self.ctx.buffer(f.tobytes()),
            )
        return self._unit_meshes["capsule"]

    @property
    def splat_quad(self):
        """The quad a contact-shadow caster is drawn as (``shadow_splat.vert``'s corners)."""
        if "splat" not in self._unit_meshes:
            corners, faces = splat_quad()
            self._unit_meshes["splat"] = (
                [(self.ctx.buffer(corners.tobytes()), "2f", "in_corner")],
                self.ctx.buffer(faces.tobytes()),
            )
        return self._unit_meshes["splat"]

    def drawable(self, node):
        """The GPU drawable of ``node``, made (and its data uploaded) on first use."""
        key = id(node)
        entry = self._drawables.get(key)
        if entry is not None:
            ref, version, drawable = entry
            if ref() is node and version == node.version:
                return drawable
            drawable.release()
        drawable = self._make(node)
        self._drawables[key] = (weakref.ref(node), node.version, drawable)
        return drawable

    def _make(self, node):
        from motionscope.viewer.draw_mesh import MeshDrawable

        if isinstance(node, BodyMeshNode):
            return MeshDrawable(self, node)
        if isinstance(node, SkeletonNode):
            return SkeletonDrawable(self, node)
        if isinstance(node, MarkersNode):
            return MarkersDrawable(self, node)
        if isinstance(node, LinesNode):
            return LinesDrawable(self, node)
        if isinstance(node, AxesNode):
            return AxesDrawable(self, node)
        if isinstance(node, LabelsNode):
            from motionscope.viewer.labels import LabelsDrawable

            return LabelsDrawable(self, node)
        raise TypeError(f"no drawable for scene node type {type(node).__name__}")

    def _collect_garbage(self) -> None:
        dead = [k for k, (ref, _, _) in self._drawables.items() if ref() is None]
        for key in dead:
            self._drawables.pop(key)[2].release()

    # ------------------------------------------------------------------ drawing
    def render(
        self,
        scene: Scene,
        camera: Camera,
        frame: int,
        viewport: tuple[int, int, int, int] | None = None,
        target=None,
        clear: bool = True,
    ) -> None:
        """Draw ``scene`` at ``frame`` seen by ``camera`` into ``viewport`` of ``target``.

        Args:
            frame: scene frame index (nodes clamp it to their own length).
            viewport: (x, y, w, h) pixels, bottom-left origin; default the whole target.
            target: a moderngl Framebuffer (``OffscreenTarget.fbo``, ``ctx.screen``);
                default the currently bound one.
            clear: clear the viewport to the scene's background first.
        """
        ctx = self.ctx
        self._collect_garbage()
        target = target if target is not None else ctx.fbo
        if viewport is None:
            viewport = (0, 0, *target.size)
        x, y, w, h = (int(v) for v in viewport)
        if w <= 0 or h <= 0:
            return
        frame = int(frame)
        view = camera.view_matrix()
        proj = camera.projection_matrix(w / h)
        key = view[:3, :3].T.astype(np.float64) @ np.array(KEY_LIGHT_VIEW)
        state = FrameState(
            view_proj=gl_bytes(proj @ view),
            eye=tuple(float(v) for v in camera.eye),
            key_dir=tuple(float(v) for v in key / np.linalg.norm(key)),
            viewport=(x, y, w, h),
            ground_height=scene.ground_height,
        )
        visible = [n for n in scene.nodes if n.visible]
        drawables = [(n, self.drawable(n)) for n in visible]

        target.use()
        ctx.viewport = (x, y, w, h)
        ctx.scissor = (x, y, w, h)
        if clear:  # alpha 0: the contact shadow is gathered there (see _shadow_pass)
            target.clear(*scene.background, 0.0, depth=1.0, viewport=(x, y, w, h))
        ctx.enable(self._mgl.DEPTH_TEST)
        ctx.disable(self._mgl.CULL_FACE)
        ctx.disable(self._mgl.BLEND)
        # Opaque drawables (body meshes) first, without blending, then the ground: where a
        # body stands in front of it the ground's fragments fail the depth test before they
        # are shaded. Then the rest, blended, and labels on top.
        labels, blended = [], []
        for node, drawable in drawables:
            if isinstance(node, LabelsNode):
                labels.append(drawable)
            elif getattr(drawable, "opaque", False):
                drawable.draw(state, frame)
            else:
                blended.append(drawable)
        if scene.ground:
            if self.shadows:
                self._shadow_pass(frame, drawables, state, target)
            self._draw_ground(scene, camera, state)
        ctx.enable(self._mgl.BLEND)
        ctx.blend_func = self._mgl.SRC_ALPHA, self._mgl.ONE_MINUS_SRC_ALPHA
        for drawable in blended:
            drawable.draw(state, frame)
        ctx.disable(self._mgl.DEPTH_TEST)
        for drawable in labels:
            drawable.draw(state, frame)
        ctx.disable(self._mgl.BLEND)
        ctx.scissor = None

    # ------------------------------------------------------------------ ground and shadow
    def _shadow_pass(self, frame: int, drawables, state: FrameState, target) -> None:
        """The contact shadow, into the view's alpha channel: every caster's footprint on the
        ground plane (one analytically shaded quad each, ``shadow_splat.*``), MAX-blended
        into alpha only, depth-tested against the bodies already drawn. The ground then
        darkens itself by it through blending (``_draw_ground``). No texture is rendered and
        sampled, so the rasterizer never has to finish earlier drawing first: on llvmpipe
        that wait cost ~4 ms of a side-by-side frame. Needs the view cleared to alpha 0."""
        casters = [d for n, d in drawables if getattr(d, "casts_shadow", False)]
        if not casters:
            return
        ctx = self.ctx
        target.depth_mask = False
        target.color_mask = (False, False, False, True)
        ctx.enable(self._mgl.BLEND)
        ctx.blend_func = self._mgl.ONE, self._mgl.ONE
        ctx.blend_equation = self._mgl.MAX
        shadow_state = dataclasses.replace(state, shadow_pass=True)
        for drawable in casters:
            drawable.draw(shadow_state, frame)
        ctx.blend_equation = self._mgl.FUNC_ADD
        ctx.disable(self._mgl.BLEND)
        target.color_mask = (True, True, True, True)
        target.depth_mask = True

    def _draw_ground(self, scene: Scene, camera: Camera, state: FrameState) -> None:
        """The ground, darkened by the shadow gathered in alpha: colour * (1 - alpha), and
        alpha back to 1."""
        if self._ground is None:
            self._ground = Ground(self)
        ctx = self.ctx
        ctx.enable(self._mgl.BLEND)
        ctx.blend_func = (self._mgl.ONE_MINUS_DST_ALPHA, self._mgl.ZERO, self._mgl.ONE, self._mgl.ZERO)
        self._ground.draw(camera, state, scene.ground_height, scene.background)
        ctx.disable(self._mgl.BLEND)

    # ------------------------------------------------------------------ clean-up
    def release(self) -> None:
        """Release every GPU object this renderer made (the context itself stays)."""
        for _, _, drawable in self._drawables.values():
            drawable.release()
        self._drawables.clear()
        for buffers, ibo in self._unit_meshes.values():
            buffers[0][0].release()
            ibo.release()
        self._unit_meshes.clear()
        if self._ground is not None:
            self._ground.release()
        if self._labels is not None:
            self._labels.release()
        self._ground = self._labels = None
