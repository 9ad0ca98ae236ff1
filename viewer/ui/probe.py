"""Where named widgets were drawn, so scripted input can find them (tests, demos, benchmarks).

A panel calls ``mark("timeline.play")`` right after drawing an item; the app keeps the
rectangles (display coordinates) and optional text of everything marked during the last
frame. Only widgets that were actually drawn are there: a closed panel or a dismissed popup
leaves no mark, which is what a test of "the error is shown" needs.
"""

from __future__ import annotations

from dataclasses import dataclass

from imgui_bundle import imgui


@dataclass(frozen=True)
class Mark:
    """A drawn widget: rectangle (x0, y0)-(x1, y1) in display coordinates, optional text."""

    x0: float
    y0: float
    x1: float
    y1: float
    text: str | None = None

    @property
    def center(self) -> tuple[float, float]:
        return ((self.x0 + self.x1) / 2.0, (self.y0 + self.y1) / 2.0)

    def at(self, fx: float, fy: float = 0.5) -> tuple[float, float]:
        """The point at fractions (fx, fy) of the rectangle's width and height."""
        return (self.x0 + fx * (self.x1 - self.x0), self.y0 + fy * (self.y1 - self.y0))


class Probe:
    """Marks of the frame being drawn (``current``) and of the last finished one (``last``)."""

    def __init__(self) -> None:
        self.current: dict[str, Mark] = {}
        self.last: dict[str, Mark] = {}

    def begin_frame(self) -> None:
        self.last, self.current = self.current, {}

    def end_frame(self) -> None:
        self.last = dict(self.current)


_active: Probe | None = None


def set_active(probe: Probe | None) -> None:
    global _active
    _active = probe


def mark(name: str, text: str | None = None) -> None:
    """Record the last drawn imgui item under ``name`` (cheap; call freely in panels)."""
    if _active is not None:
        lo, hi = imgui.get_item_rect_min(), imgui.get_item_rect_max()
        _active.current[name] = Mark(lo.x, lo.y, hi.x, hi.y, text)
