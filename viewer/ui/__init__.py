"""The motionscope app: Dear ImGui (imgui-bundle >= 1.92) drawn with moderngl, on a glfw window
or headless.

Pieces, one job each:

- ``imgui_renderer.ImguiRenderer`` — draws imgui's draw lists with moderngl and services the
  1.92 texture protocol (``renderer_has_textures``: create / update / destroy the font atlas
  and any other UI texture). No PyOpenGL.
- ``platform_glfw.GlfwPlatform`` (a window: mouse, keys, text, scroll, resize, high-DPI,
  file drop) and ``platform_headless.HeadlessPlatform`` (an offscreen FBO with scripted
  input and simulated time). Both feed imgui through ``platform.InputQueue``.
- ``app.App`` — the loop: menu, dock space, panels, status bar, 3D viewports
  (``viewports.Viewports`` + ``viewer.renderer.Renderer``), playback.
- ``state.AppState`` — plain data: loaded motions (``SceneItem``), the playback clock,
  layout, messages. ``actions`` — the only way state changes.
- ``timeline``, ``scene_panel`` — the built-in panels; ``shell`` — menu, status bar,
  open-file dialog, error popup; ``shortcuts`` — the key table the menus also display.
- ``probe.mark`` + ``driver.Driver`` — name widgets and click them from scripts (tests,
  benchmarks, demos).

Adding a screen (fit debugger, token scrubber, rating screen, ...)
-------------------------------------------------------------------
A screen is a small module with a draw function that *reads* the app state and *returns
actions*; it owns no widgets and never mutates the app directly (Dear ImGui style)::

    # viewer/ui/my_screen.py
    from dataclasses import dataclass
    from imgui_bundle import imgui
    from motionscope.viewer.ui import actions as A
    from motionscope.viewer.ui.panel import Panel
    from motionscope.viewer.ui.probe import mark

    @dataclass(frozen=True)
    class ShowIteration:                 # a screen-specific edit: any object with apply(app)
        uid: int
        motion: object                   # the Motion to show instead
        def apply(self, app):
            app.replace_motion(self.uid, self.motion)

    def my_screen(iterations):           # the screen's own data, closed over by draw()
        def draw(state):                 # called inside the panel's window every frame
            out = []
            imgui.text(f"{len(state.items)} motions, frame {state.playback.frame}")
            if imgui.button("Go to frame 240"):
                out.append(A.SeekFrame(240))
            mark("my_screen.goto")       # lets tests click it: Driver(app).click("my_screen.goto")
            for i, motion in enumerate(iterations):
                if state.items and imgui.button(f"iteration {i}"):
                    out.append(ShowIteration(state.items[0].uid, motion))
            return out
        return Panel(title="My screen", draw=draw, dock="right")   # or "bottom" / "left"

    # where the app is made (a CLI command):
    app = App(platform, panels=[my_screen(fit_history)])

Rules of thumb: keep screen-specific state in a small object of your own that ``draw``
closes over (see ``rating_screen.RatingSession``) rather than in ``AppState``; use the
built-in actions (``SeekFrame``, ``SetPlaying``, ``AddMotion``, ``ReplaceMotion``,
``RemoveItem``, ``EditItem``, ``SetLayout``, ``CameraPreset``, ``FrameBody``) before writing
new ones; an action that raises becomes an error message in the UI, not a crash. The
panel's window is dockable, listed in View > Panels, and docked by ``dock`` in the default
layout. Tests run the real app on ``HeadlessPlatform`` and drive it with ``Driver``
(see tests/test_ui_app.py).
"""

from motionscope.viewer.ui.panel import Panel

__all__ = ["Panel"]
