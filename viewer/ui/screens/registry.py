"""The screen registry: a screen is one module of this package that defines ``SCREEN``.

A screen is a panel of the app built around one model (a fit being debugged, a rating
session, a study's alignment numbers). Its module, ``viewer/ui/screens/<name>.py``, holds

- the drawing: a class ``_Screen`` whose ``draw(state)`` reads the app state and the model
  and returns actions (``viewer/ui/panel.py``);
- ``panel(model) -> Panel``: the screen as a panel of the app;
- ``SCREEN = ScreenEntry(name, title, summary, panel, layout)``: its registration.

Drawing too long for one module goes in a helper module whose name starts with ``_``
(``_fit_plots.py``: the fit debugger's plots), which the registry passes over.

The model lives in ``engine/`` when it computes anything (``engine.rating.session``,
``engine.fitting.live``, ``engine.token_session``) or in the screen module when it only
holds what is shown (``screens.fit_debugger.FitDebugger``); either way it has no imgui in
it, so tests drive it directly. ``open_app(name, model, platform)`` opens the app on a
registered screen, which is what the commands (``motionscope rate``, ``align --view``,
``debug-fit``, ``scrub-tokens``) do; the docs' screenshots (``scripts/screen_screenshots.py``)
and the registry's test go through it too.
``docs/architecture.md`` walks through adding one.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable

from motionscope.engine.registries import package_modules
from motionscope.viewer.options import LAYOUTS
from motionscope.viewer.ui.panel import Panel

if TYPE_CHECKING:
    from motionscope.viewer.ui.app import App
    from motionscope.viewer.ui.platform import Platform

#: Modules of this package that are not screens.
_NOT_SCREENS = {"registry", "common"}


@dataclass(frozen=True)
class ScreenEntry:
    """A registered screen. ``name`` is its module's name with "-" for "_" (the command and
    screenshot name); ``title`` its panel's window title; ``layout`` the app's layout when
    it opens ("single", "side-by-side", or a function of the model that says which)."""

    name: str
    title: str
    summary: str
    panel: Callable[[Any], Panel]
    layout: str | Callable[[Any], str] = "single"

    def layout_for(self, model: Any) -> str:
        layout = self.layout(model) if callable(self.layout) else self.layout
        if layout not in LAYOUTS:
            raise ValueError(f"screen '{self.name}': unknown layout {layout!r} (choose from {', '.join(LAYOUTS)})")
        return layout


def available() -> dict[str, ScreenEntry]:
    """Every registered screen by name (imports the screen modules, and so imgui)."""
    out: dict[str, ScreenEntry] = {}
    for module_name, module in package_modules("motionscope.viewer.ui.screens", _NOT_SCREENS):
        entry = getattr(module, "SCREEN", None)
        if not isinstance(entry, ScreenEntry):
            raise TypeError(f"viewer/ui/screens/{module_name}.py defines no SCREEN = ScreenEntry(...)")
        if entry.name != module_name.replace("_", "-"):
            raise ValueError(
                f"viewer/ui/screens/{module_name}.py registers '{entry.name}'; a screen is named "
                f"after its module: '{module_name.replace('_', '-')}'"
            )
        out[entry.name] = entry
    return out


def get(name: str) -> ScreenEntry:
    """The screen called ``name`` (``KeyError`` naming the known ones)."""
    module = name.replace("-", "_")
    if module in _NOT_SCREENS or module.startswith("_"):
        raise KeyError(f"unknown screen '{name}'")
    try:
        entry = getattr(importlib.import_module(f"motionscope.viewer.ui.screens.{module}"), "SCREEN", None)
    except ModuleNotFoundError as err:
        if err.name != f"motionscope.viewer.ui.screens.{module}":
            raise
        entry = None
    if not isinstance(entry, ScreenEntry):
        raise KeyError(f"unknown screen '{name}' (choose from {', '.join(sorted(available()))})")
    return entry


def open_app(name: str, model: Any, platform: "Platform", **app_options: Any) -> "App":
    """The app on ``platform`` showing screen ``name`` for ``model``, in the screen's layout.
    ``app_options`` go to ``App`` (``body_model``, ``persist``)."""
    from motionscope.viewer.ui.app import App

    entry = get(name)
    return App(platform, panels=[entry.panel(model)], layout=entry.layout_for(model), **app_options)
