"""A panel: a titled, dockable window whose contents are one function of the app state.

``draw(state)`` is called inside the panel's window every frame it is visible; it reads the
:class:`~motionscope.viewer.ui.state.AppState` and returns the actions the user asked for
(or None). It keeps no widgets and mutates nothing: Dear ImGui style.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable, Optional

from motionscope.viewer.ui.actions import Action
from motionscope.viewer.ui.state import AppState

DOCK_SLOTS = ("right", "bottom", "left")


@dataclass
class Panel:
    """``title`` is the window title (unique); ``dock`` is where the default layout puts it:
    "right" (tabbed with the scene panel), "bottom" (with the timeline) or "left"."""

    title: str
    draw: Callable[[AppState], Optional[Iterable[Action]]]
    dock: str = "right"
    open: bool = True
    #: Extra ``imgui.WindowFlags_`` for the panel's window.
    window_flags: int = 0
    #: ``() -> str | None``: what quitting now would lose (the app asks before quitting).
    quit_guard: Optional[Callable[[], Optional[str]]] = None
    #: Width (display pixels) the default layout gives the panel's dock slot at least.
    min_width: int = 0

    def __post_init__(self) -> None:
        if self.dock not in DOCK_SLOTS:
            raise ValueError(f"panel {self.title!r}: dock must be one of {DOCK_SLOTS}, got {self.dock!r}")
