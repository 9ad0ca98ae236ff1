"""The motionscope app: one loop, any platform (a glfw window or the headless FBO).

Each frame: the platform feeds input; finished background loads join the scene; playback
advances; imgui lays out the menu, the dock space, the panels and the status bar; the actions
they returned are applied; the 3D viewports are drawn into the dock space's central area;
the UI is drawn over them.

    app = App(HeadlessPlatform((1280, 720)))
    app.open_paths(["walk.bvh"])
    for _ in range(10):
        app.step()
    image = app.platform.screenshot()
    app.close()
"""

from __future__ import annotations

import os
import sys
import time
import threading
import traceback
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Iterable

import numpy as np
from imgui_bundle import imgui, implot

from motionscope.engine.motion import Motion, MotionError
from motionscope.viewer.camera import Extent
from motionscope.viewer.options import LAYOUTS
from motionscope.viewer.renderer import Renderer
from motionscope.viewer.scene import BODY_COLORS, XRAY_ALPHA, Node, Scene
from motionscope.viewer.ui import actions as A
from motionscope.viewer.ui import probe as probe_mod
from motionscope.viewer.ui import scene_panel, shortcuts, theme, timeline
from motionscope.viewer.ui.dock import DockLayout
from motionscope.viewer.ui.imgui_renderer import ImguiRenderer
from motionscope.viewer.ui.item_nodes import ItemNodes, build_item_nodes, describe_load_error
from motionscope.viewer.ui.panel import Panel
from motionscope.viewer.ui.platform import Platform
from motionscope.viewer.ui.recent import RecentFiles, config_dir
from motionscope.viewer.ui.shell import Shell
from motionscope.viewer.ui.state import PALETTE, AppState, SceneItem
from motionscope.viewer.ui.viewport_labels import draw_viewport_labels
from motionscope.viewer.ui.viewports import Viewports

#: Colour around and between the viewports (matches the theme's docking background).
CLEAR_COLOUR = (20 / 255, 21 / 255, 24 / 255)
VIEWPORT_BACKGROUND = (0.17, 0.18, 0.2)
#: Longest playback step per frame, seconds.
MAX_PLAYBACK_STEP = 0.25


class App:
    """The interactive viewer.

    Args:
        platform: a ``GlfwPlatform`` or ``HeadlessPlatform``.
        body_model: the ``BodyModel`` used to pose SMPL-X parameter motions; None loads the
            default body (or ``body_model_path``) the first time one is opened.
        panels: extra panels after the built-in Scene and Timeline ones.
        layout: "single" or "side-by-side".
        persist: keep recent files and the window layout in the user config folder; off
            for tests so they neither read nor write it (recent files go to a throwaway list).
    """

    def __init__(
        self,
        platform: Platform,
        body_model=None,
        body_model_path: str | None = None,
        panels: Iterable[Panel] = (),
        layout: str = "single",
        persist: bool = True,
        load_options: dict | None = None,
    ):
        if layout not in LAYOUTS:
            raise ValueError(f"unknown layout {layout!r} (choose from {', '.join(LAYOUTS)})")
        self.platform = platform
        self.ctx = platform.ctx
        self._body_model = body_model
        self._body_model_path = body_model_path
        #: Keywords for ``load_motion`` on every file opened (the command line's BVH options).
        self.load_options: dict = dict(load_options or {})
        self.imgui_context = imgui.create_context()
        imgui.set_current_context(self.imgui_context)
        # Panels may plot (implot); the app owns that context so it dies with the imgui one.
        self.implot_context = implot.create_context()
        io = imgui.get_io()
        io.config_flags |= imgui.ConfigFlags_.docking_enable
        io.config_windows_move_from_title_bar_only = True
        ini = None
        if persist:
            try:  # a read-only home only costs the saved layout, never the app
                config_dir().mkdir(parents=True, exist_ok=True)
                ini = str(config_dir() / "imgui.ini")
            except OSError:
                ini = None
        io.set_ini_filename(ini)
        scale = float(getattr(platform, "content_scale", 1.0))
        theme.apply_theme(scale)
        theme.load_fonts(scale)
        platform.attach()
        self.ui_renderer = ImguiRenderer(self.ctx)
        self.renderer = Renderer(self.ctx)
        self.shell = Shell()
        self.panels: list[Panel] = [scene_panel.PANEL, timeline.PANEL, *panels]
        # Panel objects are module-level defaults: give each app its own copies.
        self.panels = [
            Panel(p.title, p.draw, p.dock, p.open, p.window_flags, p.quit_guard, p.min_width) for p in self.panels
        ]
        self.viewports = Viewports()
        self.recent = RecentFiles(persist=persist)
        self.state = AppState(
            layout=layout,
            recent_files=list(self.recent.paths),
            gl_info=f"{self.ctx.info['GL_RENDERER']}, OpenGL {self.ctx.info['GL_VERSION']}",
        )
        self.probe = probe_mod.Probe()
        self._nodes: dict[int, ItemNodes] = {}
        self.dock = DockLayout()
        self._closed = False
        self.frame_count = 0
        self.last_capture = None
        #: Seconds spent in the last frame: "ui" building the UI (Python + imgui), "draw"
        #: submitting GL work (3D scenes + UI), "scene_draw" the 3D part of it.
        self.timings: dict[str, float] = {}
        self._scene_draw_time = 0.0
        self._title: str | None = None
        self._quiet_frames = 0
        self._body_lock = threading.Lock()
        self._loader: ThreadPoolExecutor | None = None
        self._loading: list[tuple[str, Future]] = []
        self._frame_pending: set[int] = set()
        self._preset_pending: set[int] = set()
        #: ``time.perf_counter()`` of the command's start: the first frame that shows a file
        #: opened from disk logs how long it took (None: no report).
        self.report_first_frame_since: float | None = None
        self._first_frame_file: str | None = None  # views whose first motion just arrived: auto preset
        self._screenshot_path: str | None = None
        #: Extra scene nodes from screens (fit debugger, token scrubber): callables
        #: ``viewport -> list[Node]``, drawn after that viewport's motions at their frame.
        self.overlays: list = []
        #: Callables ``() -> str | None`` from screens: what a quit now would lose (None: nothing);
        #: Ctrl+Q then asks before quitting.
        self.quit_guards: list = [p.quit_guard for p in self.panels if p.quit_guard is not None]

    # ------------------------------------------------------------------ content
    @property
    def body_model(self):
        """The body model for parameter motions (loaded on first use, from any thread)."""
        with self._body_lock:
            if self._body_model is None:
                from motionscope.defaults import load_body_model

                self._body_model = load_body_model(self._body_model_path)
            return self._body_model

    def _load(self, path: str) -> tuple[Motion, ItemNodes]:
        """Read a file and build its scene nodes (numpy/torch only: safe off the main thread)."""
        from motionscope.engine.io import load_motion

        motion = load_motion(path, body_model=self._body_model, **self.load_options)
        return motion, self._build_nodes(motion)

    def open_paths(self, paths: list[str]) -> list[SceneItem]:
        """Load files now; each one that fails becomes an error message in the UI (never raises)."""
        opened = []
        for path in paths:
            path = os.fspath(path)
            try:
                motion, nodes = self._load(path)
            except Exception as err:  # noqa: BLE001 - any unreadable file is a message, not a crash
                self._load_failed(path, err)
                continue
            opened.append(self._loaded(path, motion, nodes))
        return opened

    def open_paths_async(self, paths: list[str]) -> None:
        """Load files on a worker thread; the UI keeps drawing and shows them as they arrive
        (menu, drag and drop). ``loading`` lists what is still being read."""
        if self._loader is None:
            self._loader = ThreadPoolExecutor(max_workers=1, thread_name_prefix="motionscope-load")
        for path in paths:
            path = os.fspath(path)
            self._loading.append((path, self._loader.submit(self._load, path)))

    @property
    def loading(self) -> list[str]:
        """Files being read in the background."""
        return [path for path, _ in self._loading]

    def wait_for_loads(self, timeout: float = 120.0) -> None:
        """Run frames until every background load has finished (scripts, tests, screenshots)."""
        deadline = time.monotonic() + timeout
        while self._loading and time.monotonic() < deadline:
            self.step()
            time.sleep(0.005)
        self.step()

    def _collect_loads(self) -> None:
        still = []
        for path, future in self._loading:
            if not future.done():
                still.append((path, future))
                continue
            try:
                motion, nodes = future.result()
            except Exception as err:  # noqa: BLE001
                self._load_failed(path, err)
                continue
            self._loaded(path, motion, nodes)
        self._loading = still

    def _loaded(self, path: str, motion: Motion, nodes: ItemNodes) -> SceneItem:
        item = self.add_motion(motion, Path(path).name, path=path, nodes=nodes)
        if self.report_first_frame_since is not None and self._first_frame_file is None:
            self._first_frame_file = path
        self.recent.add(path)
        self.state.recent_files = list(self.recent.paths)
        self.state.info(f"opened {path}")
        return item

    def _load_failed(self, path: str, err: Exception) -> None:
        if not isinstance(err, (MotionError, OSError, ValueError)):
            traceback.print_exception(err, file=sys.stderr)  # unexpected: keep the trace for a bug report
        message = describe_load_error(path, err)
        print(f"error: {message}", file=sys.stderr, flush=True)
        self.state.error(message, title="The file could not be read")

    def add_motion(
        self,
        motion: Motion,
        name: str,
        path: str | None = None,
        viewport: int | None = None,
        nodes: ItemNodes | None = None,
    ) -> SceneItem:
        """Show ``motion``; raises when its nodes cannot be built (e.g. no body model)."""
        state = self.state
        index = len(state.items)
        if viewport is None:
            viewport = index % state.num_viewports
        palette = BODY_COLORS if motion.has_params else PALETTE
        item = SceneItem(
            uid=state.new_uid(),
            name=name,
            motion=motion,
            path=path,
            colour=palette[index % len(palette)],
            viewport=viewport,
            show_skeleton=not motion.has_params,
        )
        self._nodes[item.uid] = nodes if nodes is not None else self._build_nodes(motion)
        first_in_viewport = not state.items_in(viewport)
        state.items.append(item)
        state.sync_clock()
        if first_in_viewport:
            vp = min(viewport, state.num_viewports - 1)
            self._preset_pending.add(vp)
            self._frame_pending.add(vp)  # framed once the viewport's size is known
        return item

    def _build_nodes(self, motion: Motion, previous: ItemNodes | None = None) -> ItemNodes:
        return build_item_nodes(motion, lambda: self.body_model, previous)

    def replace_motion(self, uid: int, motion: Motion) -> None:
        item = self.state.item(uid)
        if item is None:
            return
        item.motion = motion
        self._nodes[uid] = self._build_nodes(motion, previous=self._nodes.get(uid))
        self.state.sync_clock()

    def remove_item(self, uid: int) -> None:
        self.state.items = [it for it in self.state.items if it.uid != uid]
        self._nodes.pop(uid, None)
        self.state.sync_clock()

    def set_layout(self, layout: str) -> None:
        state = self.state
        if layout == state.layout:
            return
        state.layout = layout
        if layout == "side-by-side" and len(state.items) > 1 and all(it.viewport == 0 for it in state.items):
            for i, item in enumerate(state.items):
                item.viewport = i % 2
        self._frame_pending.update(range(state.num_viewports))
        self._preset_pending.update(range(state.num_viewports))  # the views show other motions now
        state.active_viewport = min(state.active_viewport, state.num_viewports - 1)

    def reset_layout(self) -> None:
        for panel in self.panels:
            panel.open = True
        self.dock.reset()

    # ------------------------------------------------------------------ cameras
    def camera_targets(self, viewport: int | None) -> list[int]:
        """Viewports a camera command applies to: the given one; else every view when cameras
        are linked, or the one under the mouse (the active one when the mouse is elsewhere)."""
        n = self.state.num_viewports
        if viewport is None and self.state.link_cameras and n > 1:
            return list(range(n))
        if viewport is None:
            hovered = self.viewports.hovered
            viewport = hovered if hovered is not None else self.state.active_viewport
        return [min(viewport, n - 1)]

    def set_camera_preset(self, name: str, viewport: int | None = None) -> None:
        self.frame_body(viewport, preset=name)

    def frame_body(self, viewport: int | None = None, preset: str | None = None) -> None:
        """Frame the motions of ``viewport`` (see ``camera_targets``) over the whole clip:
        linked views together, on the union of their motions. ``preset``: also put the
        camera at that preset (or ``auto``); None keeps its angle."""
        targets = self.camera_targets(viewport)
        extents = [self._view_extent(i) for i in targets]
        frame = self._scene_passes(targets[0])[0][1]
        self.viewports.frame(targets, extents, frame, preset)

    def _view_extent(self, viewport: int) -> Extent:
        """The extent (``camera.Extent``) of what ``viewport`` shows, on the time grid of its
        first scene (the one whose root its camera follows while drawing)."""
        passes = self._scene_passes(viewport)
        first = passes[0][0]
        base = first.extent()
        if len(passes) == 1:
            return base
        duration = max(scene.num_frames / scene.fps for scene, _ in passes)
        grid = np.arange(int(np.ceil(duration * first.fps)) + 1) / first.fps

        def on_grid(extent: Extent, fps: float) -> Extent:
            index = np.minimum((grid * fps + 1e-6).astype(int), extent.num_frames - 1)
            return Extent(extent.lo[index], extent.hi[index], extent.roots[index], extent.ground)

        out = on_grid(base, first.fps)
        for scene, _ in passes[1:]:
            other = on_grid(scene.extent(), scene.fps)
            out = Extent(np.fmin(out.lo, other.lo), np.fmax(out.hi, other.hi), out.roots, out.ground)
        return out

    def copy_camera_to_all(self, source: int) -> None:
        self.viewports.copy_to_all(source)

    # ------------------------------------------------------------------ scenes
    def _scene_passes(self, viewport: int) -> list[tuple[Scene, int]]:
        """The scenes of ``viewport`` with their frame: one per frame rate among its motions
        (a Scene plays all its nodes at one frame index)."""
        time = self.state.playback.time
        groups: dict[float, list[SceneItem]] = {}
        for item in self.state.items_in(viewport):
            if item.visible:
                groups.setdefault(item.fps, []).append(item)
        if not groups:
            empty = Scene(background=VIEWPORT_BACKGROUND)
            for overlay in self.overlays:
                empty.nodes.extend(overlay(viewport))
            return [(empty, 0)]
        passes = []
        ground = min(self._nodes[it.uid].ground_height for items in groups.values() for it in items)
        for n, (fps, items) in enumerate(groups.items()):
            scene = Scene(fps=fps, ground=n == 0, ground_height=ground, background=VIEWPORT_BACKGROUND)
            for item in items:
                nodes = self._nodes[item.uid]
                self._sync_node_colours(item, nodes)
                mesh = nodes.mesh if item.show_mesh else None
                skeleton = nodes.skeleton if (item.show_skeleton or nodes.mesh is None) else None
                # Mesh and skeleton together: the skeleton first, then the mesh see-through, so
                # the skeleton shows inside it (an opaque mesh would hide it entirely).
                if skeleton is not None:
                    scene.add(skeleton)
                if mesh is not None:
                    self._set_mesh_alpha(mesh, XRAY_ALPHA if skeleton is not None else 1.0)
                    scene.add(mesh)
                if item.show_labels:
                    scene.add(nodes.label_node())
            passes.append((scene, items[0].frame_at(time)))
        for overlay in self.overlays:
            passes[0][0].nodes.extend(overlay(viewport))
        return passes

    def _set_mesh_alpha(self, mesh: Node, alpha: float) -> None:
        drawable = self.renderer.drawable(mesh)
        if drawable.color[3] != alpha:
            drawable.color = (*drawable.color[:3], alpha)

    def _sync_node_colours(self, item: SceneItem, nodes: ItemNodes) -> None:
        colour = tuple(float(c) for c in item.colour)
        if nodes.mesh is not None and tuple(nodes.mesh.color[:3]) != colour:
            nodes.mesh.color = colour
            # The mesh drawable keeps a copy of the colour; updating it avoids a re-upload.
            drawable = self.renderer.drawable(nodes.mesh)
            drawable.color = (*colour, drawable.color[3])
        skeleton = nodes.skeleton
        if nodes.mesh is None and skeleton is not None and (skeleton.color is None or tuple(skeleton.color) != colour):
            skeleton.color = colour
            skeleton.touch()  # joint data is small: re-upload is cheap

    # ------------------------------------------------------------------ frame loop
    @property
    def widgets(self) -> dict[str, probe_mod.Mark]:
        """Named widgets drawn in the last frame (see ``probe.mark``)."""
        return self.probe.last

    def capture(self):
        """Run one frame and return it as drawn: (H, W, 3) uint8 RGB, top row first, at
        framebuffer resolution (read before the window swaps buffers)."""
        self.step(capture=True)
        return self.last_capture

    def step(self, capture: bool = False) -> bool:
        """Run one frame. Returns False once the app should stop (quit or window closed)."""
        if self._closed:
            return False
        imgui.set_current_context(self.imgui_context)
        implot.set_current_context(self.implot_context)
        probe_mod.set_active(self.probe)
        io = imgui.get_io()
        # Nothing moving and no input for a few frames: let the window wait for events
        # (a viewer left open for hours should not keep a CPU core busy).
        idle = (
            self._quiet_frames > 3
            and not self.state.playback.playing
            and not self._loading
            and not imgui.is_any_mouse_down()
        )
        self.platform.begin_frame(io, wait=idle)
        self._quiet_frames = 0 if self.platform.input.last_flush_count else self._quiet_frames + 1
        shortcuts.begin_frame(self.platform.input.last_presses)
        dropped = self.platform.take_dropped_files()
        self._collect_loads()
        self.state.loading = self.loading
        # Advance before the UI is built, so the panels and the viewports show the same frame.
        # A stall (loading a file, compiling shaders) must not make playback jump ahead.
        self.state.playback.advance(min(io.delta_time, MAX_PLAYBACK_STEP))
        t0 = time.perf_counter()
        imgui.new_frame()
        self.probe.current = {}

        actions: list = []
        if dropped:
            actions.append(A.OpenFiles(tuple(dropped)))
        actions.extend(shortcuts.pressed(self.state))
        actions.extend(self.shell.draw_menu_bar(self.state, self.panels))
        self.shell.draw_status_bar(self.state)
        self._dockspace()
        for panel in self.panels:
            if not panel.open:
                continue
            slot = self.dock.slot(panel.dock)
            if slot:  # a panel the saved layout has never seen goes where its ``dock`` says
                imgui.set_next_window_dock_id(slot, imgui.Cond_.first_use_ever)
            expanded, still_open = imgui.begin(panel.title, True, panel.window_flags)
            if expanded:
                actions.extend(panel.draw(self.state) or [])
            imgui.end()
            if not still_open:
                panel.open = False
        actions.extend(self.shell.draw_dialogs(self.state))
        hovered = self.viewports.handle_mouse(io, self.state.link_cameras and self.state.num_viewports > 1)
        if hovered is not None:
            self.state.active_viewport = hovered
        draw_viewport_labels(self.viewports, self.state)
        imgui.render()
        self.probe.end_frame()

        for action in actions:
            self._apply(action)
        self.state.fps_measured = io.framerate
        t1 = time.perf_counter()
        self._draw(imgui.get_draw_data())
        if self._first_frame_file is not None and self.report_first_frame_since is not None:
            print(
                f"view: {self._first_frame_file} on screen {time.perf_counter() - self.report_first_frame_since:.2f} s "
                "after start",
                file=sys.stderr,
                flush=True,
            )
            self.report_first_frame_since = None
        if self._screenshot_path is not None:
            self._save_screenshot(self._screenshot_path)
            self._screenshot_path = None
        t2 = time.perf_counter()
        self.timings = {"ui": t1 - t0, "draw": t2 - t1, "scene_draw": self._scene_draw_time}
        if capture:
            self.last_capture = self.platform.screenshot()
        self.platform.end_frame()
        self.frame_count += 1
        self._update_title()
        if self.state.quit_requested:
            self.platform.request_close()
        return not self.platform.should_close()

    def request_screenshot(self, path: str | None = None) -> None:
        """Save the next frame to ``path`` (default: motionscope-<date>-<time>.png here)."""
        self._screenshot_path = path or time.strftime("motionscope-%Y%m%d-%H%M%S.png")

    def _save_screenshot(self, path: str) -> None:
        import imageio.v3 as iio

        try:
            folder = os.path.dirname(os.path.abspath(path))
            tmp = os.path.join(folder, f".{os.path.basename(path)}.tmp.png")
            iio.imwrite(tmp, self.platform.screenshot())
            os.replace(tmp, path)  # never a half-written PNG under the real name
        except OSError as err:
            self.state.error(
                f"{path}: cannot save the screenshot ({err.strerror or err})", title="The screenshot could not be saved"
            )
            return
        self.state.info(f"saved {os.path.abspath(path)}")

    def _update_title(self) -> None:
        names = ", ".join(it.name for it in self.state.items)
        if names != self._title and hasattr(self.platform, "set_title"):
            self.platform.set_title(f"motionscope \u2014 {names}" if names else "motionscope")
        self._title = names

    def _apply(self, action) -> None:
        """Apply one action; a failing one becomes an error message, never a crash."""
        try:
            action.apply(self)
        except Exception as err:  # noqa: BLE001 - the app must keep running (panels by others)
            traceback.print_exc(file=sys.stderr)
            self.state.error(f"{type(action).__name__} failed: {err}")

    def run(self, max_frames: int | None = None) -> None:
        """Loop until the window closes, Quit, or ``max_frames`` frames."""
        while self.step():
            if max_frames is not None and self.frame_count >= max_frames:
                break

    def _dockspace(self) -> None:
        self.viewports.layout(self.dock.begin(self.panels, self.frame_count), self.state.num_viewports)
        if self.frame_count > 0:  # frame 0 has no dock layout yet
            # A resized window: views still as framed are framed again for their new aspect.
            self._frame_pending.update(self.viewports.needs_reframe(self.state.num_viewports))
        if self._frame_pending and self.frame_count > 0:
            linked = self.state.link_cameras and self.state.num_viewports > 1
            groups = [None] if linked else sorted(i for i in self._frame_pending if i < self.state.num_viewports)
            for index in groups:
                targets = self.camera_targets(index)
                fresh = any(i in self._preset_pending for i in targets)
                self.frame_body(index, preset="auto" if fresh else None)
            self._frame_pending.clear()
            self._preset_pending.clear()

    def _draw(self, draw_data) -> None:
        fb = self.platform.framebuffer()
        fb.use()
        fb_w, fb_h = self.platform.framebuffer_size
        self.ctx.scissor = None
        fb.viewport = (0, 0, fb_w, fb_h)
        t0 = time.perf_counter()
        passes = [self._scene_passes(i) for i in range(len(self.viewports.rects))]
        scale = (draw_data.framebuffer_scale.x, draw_data.framebuffer_scale.y)
        # One clear of the whole target to the 3D views' background (on llvmpipe the only
        # cheap clear: a scissored one is a drawn quad); the UI then fills what neither the
        # views nor its own opaque rectangles cover with the dock's colour.
        background = tuple(passes[0][0][0].background) if passes and passes[0] else CLEAR_COLOUR
        fb.clear(*background, 0.0, depth=1.0)  # alpha 0: the views gather their contact shadow there
        self.viewports.draw(self.renderer, passes, fb, scale, fb_h, cleared=background)
        self._scene_draw_time = time.perf_counter() - t0
        views = [r for r, p in zip(self.viewports.pixel_rects(scale), passes, strict=False) if p]
        self.ui_renderer.render(draw_data, fb, fill=(CLEAR_COLOUR, views))

    def close(self) -> None:
        """Release GL objects, the imgui context and the platform (window or FBO)."""
        if self._closed:
            return
        self._closed = True
        imgui.set_current_context(self.imgui_context)
        if self._loader is not None:
            self._loader.shutdown(wait=True, cancel_futures=True)
        self.ui_renderer.shutdown()
        self.renderer.release()
        probe_mod.set_active(None)
        implot.destroy_context(self.implot_context)
        imgui.destroy_context(self.imgui_context)
        self.platform.close()
