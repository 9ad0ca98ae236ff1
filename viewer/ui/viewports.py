"""The 3D views inside the app: where they are, their cameras, mouse control, and drawing.

The dock space's central node is left transparent; each frame its rectangle is split into one
or two viewports (single / side-by-side) and ``viewer.renderer.Renderer`` draws each scene
straight into that region of the app's framebuffer, under the UI (no offscreen copy).

Mouse: left-drag orbits, right- or middle-drag pans, the wheel zooms; only when imgui does
not want the mouse (so dragging a panel never moves a camera).
"""

from __future__ import annotations

from dataclasses import dataclass

from imgui_bundle import imgui

from motionscope.viewer.camera import Camera, Extent, frame_camera
from motionscope.viewer.renderer import Renderer, viewport_from_top
from motionscope.viewer.scene import Scene

MAX_VIEWPORTS = 2
ORBIT_DEG_PER_PIXEL = 0.35
ZOOM_PER_WHEEL_STEP = 0.88
#: A framed view whose aspect changes by more than this (a resized window) is framed again.
REFRAME_ASPECT_CHANGE = 0.02


@dataclass
class Rect:
    """Display coordinates, origin top-left."""

    x: float
    y: float
    w: float
    h: float

    def contains(self, px: float, py: float) -> bool:
        return self.x <= px < self.x + self.w and self.y <= py < self.y + self.h


class Viewports:
    """Up to two views, each a camera and a rectangle; the camera preset names are shown."""

    def __init__(self) -> None:
        self.cameras = [Camera() for _ in range(MAX_VIEWPORTS)]
        self.preset_names = ["three_quarter"] * MAX_VIEWPORTS
        self.rects: list[Rect] = [Rect(0, 0, 1, 1)]
        #: The aspect each view was framed for, None once the user moved its camera: a
        #: framed view is framed again when its aspect changes (``needs_reframe``).
        self.framed_aspect: list[float | None] = [None] * MAX_VIEWPORTS
        self.hovered: int | None = None
        self._dragging: tuple[int, int] | None = None  # (viewport, mouse button)

    def layout(self, area: Rect, count: int) -> None:
        """Split ``area`` into ``count`` equal columns (1 px gap between them)."""
        count = max(1, min(count, MAX_VIEWPORTS))
        gap = 2.0 if count > 1 else 0.0
        w = (area.w - gap * (count - 1)) / count
        self.rects = [Rect(area.x + i * (w + gap), area.y, w, area.h) for i in range(count)]

    def aspect(self, index: int) -> float:
        r = self.rects[min(index, len(self.rects) - 1)]
        return max(r.w, 1.0) / max(r.h, 1.0)

    # ------------------------------------------------------------------ cameras
    def frame(self, indices: list[int], extents: list[Extent], frame: int = 0, preset: str | None = None) -> None:
        """Frame the cameras of views ``indices`` (``camera.frame_camera``) so each keeps its
        motion in view over the whole clip; several views are framed together (linked: one
        camera, the union of their motions, each following its own root).

        ``preset``: a preset name (or ``auto``); None keeps the first camera's angle (the
        user's orbit) and its follow mode.
        """
        cam = self.cameras[indices[0]]
        if preset is None:
            name, angles = ("follow" if cam.follow else cam.preset_name), (cam.yaw, cam.pitch)
        else:
            name, angles = preset, None
        framed = frame_camera(extents, self.aspect(indices[0]), name, frame=frame, angles=angles, fov_y=cam.fov_y)
        for index in indices:
            self.cameras[index].assign(framed)
            if preset is not None:
                self.preset_names[index] = framed.preset_name
            self.framed_aspect[index] = self.aspect(index)

    def needs_reframe(self, count: int) -> list[int]:
        """Views (of the first ``count``) framed for another aspect than they have now."""
        out = []
        for i in range(min(count, len(self.rects))):
            framed = self.framed_aspect[i]
            if framed is not None and abs(self.aspect(i) / framed - 1.0) > REFRAME_ASPECT_CHANGE:
                out.append(i)
        return out

    def set_preset(self, index: int, name: str) -> None:
        self.cameras[index].set_preset(name)
        self.preset_names[index] = name

    def copy_to_all(self, source: int) -> None:
        src = self.cameras[source]
        for i, cam in enumerate(self.cameras):
            if i != source:
                cam.assign(src)
                self.preset_names[i] = self.preset_names[source]
                self.framed_aspect[i] = self.framed_aspect[source]

    # ------------------------------------------------------------------ mouse
    def handle_mouse(self, io: imgui.IO, linked: bool) -> int | None:
        """Orbit / pan / zoom from this frame's mouse input; returns the hovered viewport."""
        mx, my = io.mouse_pos.x, io.mouse_pos.y
        hovered = next((i for i, r in enumerate(self.rects) if r.contains(mx, my)), None)
        self.hovered = None if io.want_capture_mouse and self._dragging is None else hovered
        if self._dragging is not None:
            index, button = self._dragging
            if not imgui.is_mouse_down(button) or index >= len(self.rects):
                self._dragging = None
            else:
                dx, dy = io.mouse_delta.x, io.mouse_delta.y
                if dx or dy:
                    cam = self.cameras[index]
                    if button == 0:
                        cam.orbit(-dx * ORBIT_DEG_PER_PIXEL, dy * ORBIT_DEG_PER_PIXEL)
                    else:
                        h = max(self.rects[index].h, 1.0)
                        cam.pan(dx / h, dy / h)
                    self.preset_names[index] = "custom"
                    self.framed_aspect[index] = None
                    if linked:
                        self.copy_to_all(index)
            return index
        if hovered is None or io.want_capture_mouse:
            return hovered
        for button in (0, 1, 2):
            if imgui.is_mouse_clicked(button):
                self._dragging = (hovered, button)
                break
        if io.mouse_wheel:
            self.cameras[hovered].zoom(ZOOM_PER_WHEEL_STEP**io.mouse_wheel)
            self.framed_aspect[hovered] = None
            if linked:
                self.copy_to_all(hovered)
        return hovered

    # ------------------------------------------------------------------ drawing
    def pixel_rects(self, fb_scale: tuple[float, float]) -> list[tuple[int, int, int, int]]:
        """Each view's (x0, y0, x1, y1) in framebuffer pixels, origin top-left."""
        sx, sy = fb_scale
        return [
            (int(round(r.x * sx)), int(round(r.y * sy)), int(round((r.x + r.w) * sx)), int(round((r.y + r.h) * sy)))
            for r in self.rects
        ]

    def draw(
        self,
        renderer: Renderer,
        passes: list[list[tuple[Scene, int]]],
        target,
        fb_scale: tuple[float, float],
        fb_height: int,
        cleared: tuple[float, float, float] | None = None,
    ) -> None:
        """Draw viewport ``i``'s passes ``[(scene, frame), ...]``: the first clears and draws the
        ground, later ones (motions at another frame rate) draw over it.

        ``cleared``: the whole target was just cleared to this RGB (depth 1): a first pass on
        that background skips its own clear (on llvmpipe a scissored clear is a drawn quad,
        a whole-target clear is nearly free).
        """
        for index, (scene_passes, (x0, y0, x1, y1)) in enumerate(zip(passes, self.pixel_rects(fb_scale), strict=False)):
            if x1 - x0 < 1 or y1 - y0 < 1:
                continue
            viewport = viewport_from_top(x0, y0, x1 - x0, y1 - y0, fb_height)
            cam = self.cameras[index]
            if scene_passes:
                first_scene, first_frame = scene_passes[0]
                cam.update(first_scene.root(first_frame))
            for n, (scene, frame) in enumerate(scene_passes):
                clear = n == 0 and (cleared is None or tuple(scene.background) != tuple(cleared))
                renderer.render(scene, cam, frame, viewport=viewport, target=target, clear=clear)
