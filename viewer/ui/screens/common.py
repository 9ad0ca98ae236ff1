"""What several screens share: the action that puts a screen's motions side by side."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from motionscope.engine.motion import Motion

if TYPE_CHECKING:
    from motionscope.viewer.ui.app import App


@dataclass(frozen=True)
class ShowSideBySide:
    """Replace whatever the app shows by ``motions`` ((name, Motion) pairs), the first in
    view A and the second in view B, playing from the start."""

    motions: tuple[tuple[str, Motion], ...]

    def apply(self, app: "App") -> None:
        for item in list(app.state.items):
            app.remove_item(item.uid)
        app.set_layout("side-by-side")
        for viewport, (name, motion) in enumerate(self.motions):
            app.add_motion(motion, name, viewport=viewport)
        app.state.playback.time = 0.0
        app.state.playback.playing = True
