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

Screens (fit debugger, rating, alignment, ...)
----------------------------------------------
A screen is one module in ``viewer/ui/screens/``: a draw function that *reads* the app state
and its model and *returns actions* (Dear ImGui style), ``panel(model)``, and
``SCREEN = ScreenEntry(...)``, which registers it (``screens/registry.py``;
``docs/architecture.md`` walks through adding one). Tests run the real app on
``HeadlessPlatform`` and drive it with ``Driver`` (see tests/test_ui_app.py).
"""

from motionscope.viewer.ui.panel import Panel

__all__ = ["Panel"]
