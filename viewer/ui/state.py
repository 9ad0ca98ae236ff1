"""What the app shows, as plain data: loaded motions, the playback clock, layout, messages.

Panels read an :class:`AppState` and return actions (``viewer/ui/actions.py``); only actions
change it. Nothing here touches GL or imgui, so the state is easy to inspect in tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from motionscope.engine.motion import Motion

#: Keys 1-4 select these camera presets (names from ``viewer.camera.PRESETS``).
CAMERA_SHORTCUTS = ("front", "side", "top", "follow")
SPEED_RANGE = (0.1, 4.0)

#: Colours given to motions in load order (RGB 0-1): blue, orange, green, purple, red, teal.
PALETTE = (
    (0.36, 0.60, 0.90),
    (0.95, 0.60, 0.25),
    (0.40, 0.78, 0.45),
    (0.70, 0.50, 0.90),
    (0.90, 0.38, 0.40),
    (0.30, 0.80, 0.80),
)


@dataclass
class SceneItem:
    """One loaded motion and how it is shown.

    ``uid`` is stable for the item's life (GPU resources are keyed by it); ``viewport`` is the
    index of the viewport it is drawn in (0 = left/only, 1 = right in side-by-side).
    """

    uid: int
    name: str
    motion: Motion
    path: str | None = None
    visible: bool = True
    colour: tuple[float, float, float] = PALETTE[0]
    viewport: int = 0
    show_mesh: bool = True
    show_skeleton: bool = False
    #: Names of the main joints next to them (pelvis, knees, ankles, wrists, head).
    show_labels: bool = False

    @property
    def num_frames(self) -> int:
        return self.motion.num_frames

    @property
    def fps(self) -> float:
        return float(self.motion.fps)

    def frame_at(self, time: float) -> int:
        """The frame this motion shows at ``time`` seconds (clamped to its last frame)."""
        return min(max(int(math.floor(time * self.fps + 1e-6)), 0), self.num_frames - 1)


@dataclass
class Playback:
    """The shared clock. Time is in seconds so motions with different fps stay in sync;
    frame numbers shown in the UI are those of the reference (longest) motion."""

    time: float = 0.0
    playing: bool = False
    loop: bool = True
    speed: float = 1.0
    #: Reference clock: fps and frame count of the longest loaded motion.
    fps: float = 30.0
    num_frames: int = 1

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame of the reference motion."""
        return max(self.num_frames - 1, 0) / self.fps

    @property
    def frame(self) -> int:
        return min(max(int(math.floor(self.time * self.fps + 1e-6)), 0), self.num_frames - 1)

    def seek_frame(self, frame: int) -> None:
        self.time = min(max(int(frame), 0), self.num_frames - 1) / self.fps

    def advance(self, dt: float) -> None:
        """Move the clock by ``dt`` wall seconds (times speed) while playing; wrap or stop at the end."""
        if not self.playing or self.num_frames <= 1:
            return
        self.time += dt * self.speed
        end = self.duration
        if self.time > end + 0.5 / self.fps:
            if self.loop:
                # Wrap onto the frame grid so a loop shows frame 0 exactly once.
                self.time = math.fmod(self.time, end + 1.0 / self.fps)
            else:
                self.time = end
                self.playing = False


@dataclass
class AppState:
    items: list[SceneItem] = field(default_factory=list)
    playback: Playback = field(default_factory=Playback)
    layout: str = "single"
    #: When True, camera moves in one viewport are applied to all of them (side by side,
    #: the default: comparing two motions needs the same viewpoint on both).
    link_cameras: bool = True
    #: The viewport keyboard camera commands apply to (the last one hovered).
    active_viewport: int = 0
    #: Messages for the user: (text, is_error); the newest error is shown in a popup.
    messages: list[tuple[str, bool]] = field(default_factory=list)
    pending_error: str | None = None
    pending_error_title: str = ""
    recent_files: list[str] = field(default_factory=list)
    #: Files being read in the background (shown in the status bar and scene panel).
    loading: list[str] = field(default_factory=list)
    fps_measured: float = 0.0
    #: What draws the frames (GL_RENDERER / GL_VERSION), for Help > About and bug reports.
    gl_info: str = ""
    quit_requested: bool = False
    #: Set when a quit would lose unsaved work: what would be lost (the shell asks first).
    confirm_quit: str | None = None
    _next_uid: int = 0

    @property
    def num_viewports(self) -> int:
        return 2 if self.layout == "side-by-side" else 1

    def new_uid(self) -> int:
        self._next_uid += 1
        return self._next_uid

    def items_in(self, viewport: int) -> list[SceneItem]:
        """Items drawn in ``viewport`` (all of them in the single layout)."""
        if self.num_viewports == 1:
            return list(self.items)
        return [it for it in self.items if it.viewport == viewport]

    def item(self, uid: int) -> SceneItem | None:
        return next((it for it in self.items if it.uid == uid), None)

    def sync_clock(self) -> None:
        """Make the reference clock follow the longest motion (call after items change)."""
        pb = self.playback
        if not self.items:
            pb.fps, pb.num_frames, pb.time, pb.playing = 30.0, 1, 0.0, False
            return
        longest = max(self.items, key=lambda it: it.num_frames / it.fps)
        pb.fps, pb.num_frames = longest.fps, longest.num_frames
        pb.time = min(pb.time, pb.duration)

    def error(self, text: str, title: str = "Something went wrong") -> None:
        """Show ``text`` in the error popup under the headline ``title`` (and in the status bar)."""
        self.messages.append((text, True))
        self.pending_error = text
        self.pending_error_title = title

    def info(self, text: str) -> None:
        self.messages.append((text, False))
