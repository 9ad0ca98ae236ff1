"""The token scrubber: a motion's FSQ token sequence along the timeline, edited by hand and
decoded as you go.

Its model is ``engine.token_session.TokenSession`` (the tokens, the live decoder, the error
per frame, undo / redo); this module only draws it and turns clicks into its edits:

    session = TokenSession(tokenizer, body, motion=walk, source="walk.npz")
    app = App(platform, panels=[panel(session)], layout="side-by-side")

Views: the original (left, resampled to the token rate) and the decoded edit (right), or
both ghosted in one view. Above the timeline: the token strip (one cell per frame, coloured
by id or by one FSQ digit; drag to select frames, click to go to a frame; the frames the
last edit recomputed are underlined) and the reconstruction error strip. Edits: set an id,
nudge one FSQ digit up / down, copy a range and paste it at the playhead, splice a range of
a second motion's tokens. Ctrl+Z / Ctrl+Y undo / redo. The status bar shows the last edit's
decode latency. Save writes beside the session's source file by default
(``engine.token_session.default_save_paths``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from imgui_bundle import imgui

from motionscope.engine.token_session import TokenSession, default_save_paths
from motionscope.viewer.ui import actions as A
from motionscope.viewer.ui.panel import Panel
from motionscope.viewer.ui.probe import mark
from motionscope.viewer.ui.screens.registry import ScreenEntry
from motionscope.viewer.ui.shortcuts import was_pressed
from motionscope.viewer.ui.strips import cell_strip, frame_colours, timeline_strip, value_strip

ORIGINAL_COLOUR = (0.62, 0.70, 0.84)
DECODED_COLOUR = (0.92, 0.66, 0.45)
#: The error strip is red at this error, metres.
ERROR_FULL = 0.10


@dataclass(frozen=True)
class _Show:
    screen: "_Screen"

    def apply(self, app) -> None:
        s = self.screen
        s.app = app
        session = s.session
        app.set_layout("side-by-side" if s.side_by_side else "single")
        original = app.add_motion(session.original, f"{session.name} (original)", viewport=0)
        decoded = app.add_motion(session.motion(), f"{session.name} (decoded)", viewport=1)
        original.colour, decoded.colour = ORIGINAL_COLOUR, DECODED_COLOUR
        s.uids = (original.uid, decoded.uid)
        s.shown_version = session.version
        app.state.playback.seek_frame(0)


@dataclass(frozen=True)
class _ShowDecoded:
    """Swap in the decoded motion after an edit and say what it cost in the status bar."""

    screen: "_Screen"

    def apply(self, app) -> None:
        s = self.screen
        t0 = time.perf_counter()
        app.replace_motion(s.uids[1], s.session.motion())
        scene_ms = 1e3 * (time.perf_counter() - t0)
        s.shown_version = s.session.version
        last = s.session.last
        if last is not None and s.reported is not last:
            s.reported = last
            lo, hi = last.affected
            app.state.info(
                f"{last.label}: decode {last.decode_ms:.1f} ms (frames {lo}-{hi - 1}), "
                f"joints {last.joints_ms:.1f} ms, scene {scene_ms:.1f} ms"
            )


@dataclass(frozen=True)
class _SetGhost:
    screen: "_Screen"
    ghost: bool

    def apply(self, app) -> None:
        self.screen.side_by_side = not self.ghost
        app.set_layout("single" if self.ghost else "side-by-side")


class _Screen:
    def __init__(self, session: TokenSession):
        self.session = session
        self.app = None
        self.uids: tuple[int, int] | None = None
        self.shown_version = -1
        self.reported = None
        self.side_by_side = True
        self.colour_by = 0  # 0: token id, 1..5: FSQ digit 0..4
        self.selection = (0, 1)
        self._press: int | None = None
        self.set_token = 0
        self.nudge_dim = 0
        self.splice_range = (0, 1)
        self.tokens_path, self.motion_path = default_save_paths(session.source)
        self.message = ""

    def draw(self, state) -> list:
        s = self.session
        if self.uids is None:
            if self.app is None:
                return [_Show(self)]
            return []
        out: list = []
        out += self._keys()
        frame = min(state.playback.frame, s.num_frames - 1)
        imgui.text(f"{s.num_frames} tokens at {s.tokens.fps:g} fps, checkpoint {s.tokenizer.ckpt.id[:8]}")
        imgui.text_disabled(f"levels {list(s.levels)} ({s.codebook_size} ids)")
        d = s.digits()[frame]
        imgui.text(f"frame {frame}: id {int(s.ids[frame])}  digits {list(int(v) for v in d)}")
        mark("tokens.current", str(int(s.ids[frame])))
        err = s.error[frame]
        what = "this file's own decode (no original motion)" if s.original_is_decode else "original"
        imgui.text(f"error vs {what}: {err * 1e3:.1f} mm here, {s.mean_error * 1e3:.1f} mm mean")
        changed, rel = imgui.checkbox("root-relative error (pose only, no drift)", s.root_relative)
        mark("tokens.root_relative")
        if changed:
            s.set_root_relative(rel)
        imgui.separator()
        ghost = not self.side_by_side
        changed, ghost = imgui.checkbox("Ghost the decoded motion over the original", ghost)
        mark("tokens.ghost")
        if changed:
            out.append(_SetGhost(self, ghost))
        imgui.text("Colour cells by")
        imgui.same_line()
        imgui.set_next_item_width(-1)
        _, self.colour_by = imgui.combo(
            "##colour_by",
            self.colour_by,
            ["token id"] + [f"FSQ digit {i} ({n} levels)" for i, n in enumerate(s.levels)],
        )
        mark("tokens.colour_by")
        imgui.separator()
        lo, hi = self.selection
        imgui.text("Selection")
        imgui.same_line()
        imgui.set_next_item_width(-1)
        changed, pair = imgui.input_int2("##selection", [lo, hi - 1])
        mark("tokens.selection")
        if changed:
            a, b = sorted((int(np.clip(pair[0], 0, s.num_frames - 1)), int(np.clip(pair[1], 0, s.num_frames - 1))))
            self.selection = (a, b + 1)
        lo, hi = self.selection
        imgui.text_disabled(f"frames {lo}-{hi - 1} ({hi - lo}); drag on the token strip to select")
        imgui.align_text_to_frame_padding()
        imgui.text("Token id")
        imgui.same_line()
        imgui.set_next_item_width(90)
        _, self.set_token = imgui.input_int("##set_id", self.set_token, 0, 0)
        self.set_token = int(np.clip(self.set_token, 0, s.codebook_size - 1))
        mark("tokens.set_id_value")
        imgui.same_line()
        if imgui.button("Set selection"):
            out += self._do(lambda: s.set_id(lo, hi, self.set_token))
        mark("tokens.set_id")
        imgui.align_text_to_frame_padding()
        imgui.text("FSQ digit")
        for dim in range(len(s.levels)):
            imgui.same_line()
            if imgui.radio_button(f"{dim}##nudge", self.nudge_dim == dim):
                self.nudge_dim = dim
            mark(f"tokens.nudge_dim.{dim}")
        if imgui.button("Nudge down"):
            out += self._do(lambda: s.nudge(lo, hi, self.nudge_dim, -1))
        mark("tokens.nudge_down")
        imgui.same_line()
        if imgui.button("Nudge up"):
            out += self._do(lambda: s.nudge(lo, hi, self.nudge_dim, +1))
        mark("tokens.nudge_up")
        if imgui.button("Copy"):
            s.copy(lo, hi)
            self.message = f"copied {hi - lo} tokens"
        mark("tokens.copy")
        imgui.same_line()
        imgui.begin_disabled(s.clipboard is None)
        if imgui.button("Paste at playhead"):
            out += self._do(lambda: s.paste(frame))
        imgui.end_disabled()
        mark("tokens.paste")
        if s.second is not None:
            imgui.text(f"Splice from the second motion ({s.second.num_frames} tokens)")
            imgui.set_next_item_width(140)
            a, b = self.splice_range
            changed, pair = imgui.input_int2("##splice", [a, b - 1])
            if changed:
                a, b = sorted(
                    (
                        int(np.clip(pair[0], 0, s.second.num_frames - 1)),
                        int(np.clip(pair[1], 0, s.second.num_frames - 1)),
                    )
                )
                self.splice_range = (a, b + 1)
            imgui.same_line()
            if imgui.button("Splice at selection"):
                out += self._do(lambda: s.splice(*self.splice_range, lo))
            mark("tokens.splice")
        imgui.separator()
        imgui.begin_disabled(not s.undo_stack)
        if imgui.button("Undo (Ctrl+Z)"):
            s.undo()
        imgui.end_disabled()
        mark("tokens.undo")
        imgui.same_line()
        imgui.begin_disabled(not s.redo_stack)
        if imgui.button("Redo (Ctrl+Y)"):
            s.redo()
        imgui.end_disabled()
        mark("tokens.redo")
        imgui.same_line()
        if imgui.button("Full decode"):
            s.refresh()
        if imgui.is_item_hovered(imgui.HoveredFlags_.for_tooltip):
            imgui.set_tooltip(
                "Decode the whole sequence again (removes the small drift of the frozen\n"
                "normalisation statistics that live edits use)"
            )
        if s.last is not None:
            r = s.last
            imgui.text_disabled(f"last edit: {r.label}")
            imgui.text_disabled(f"decode {r.decode_ms:.1f} ms, recomputed frames {r.affected[0]}-{r.affected[1] - 1}")
            mark("tokens.latency", f"{r.decode_ms:.3f}")
        imgui.separator()
        imgui.set_next_item_width(-1)
        _, self.tokens_path = imgui.input_text_with_hint("##tokens_path", "edited tokens (.npz)", self.tokens_path)
        imgui.set_next_item_width(-1)
        _, self.motion_path = imgui.input_text_with_hint("##motion_path", "decoded motion (.npz)", self.motion_path)
        if imgui.button("Save"):
            try:
                written = s.save(self.tokens_path.strip() or None, self.motion_path.strip() or None)
                self.message = "wrote " + ", ".join(written) if written else "give a path to save to"
            except (OSError, ValueError) as err:
                self.message = f"not saved: {err}"
        mark("tokens.save")
        if self.message:
            imgui.text_wrapped(self.message)
        if s.version != self.shown_version:
            out.append(_ShowDecoded(self))
        out += self._strips(state)
        return out

    def _do(self, edit) -> list:
        try:
            edit()
            self.message = ""
        except ValueError as err:
            self.message = str(err)
        return []

    def _keys(self) -> list:
        io = imgui.get_io()
        if io.want_text_input or not io.key_ctrl:
            return []
        for _ in range(was_pressed(imgui.Key.z, ctrl=True)):
            (self.session.redo if io.key_shift else self.session.undo)()
        for _ in range(was_pressed(imgui.Key.y, ctrl=True)):
            self.session.redo()
        return []

    def _strips(self, state) -> list:
        s = self.session
        out: list = []
        frame = state.playback.frame
        digit = None if self.colour_by == 0 else self.colour_by - 1
        with timeline_strip(self.app, "tokens", 22.0, rows_above=1) as axis:
            if axis is not None:
                x0, width = axis
                colours = frame_colours(s.ids, s.levels, digit)

                def tip(f: int) -> str:
                    return f"frame {f}: id {int(s.ids[f])}, digits {list(int(v) for v in s.digits()[f])}"

                event = cell_strip("tokens.strip", colours, frame, x0, width, 22.0, self.selection, s.affected, tip)
                if event is not None:
                    kind, f = event
                    if kind == "press":
                        self._press = f
                        self.selection = (f, f + 1)
                        out += [A.SetPlaying(False), A.SeekFrame(f)]
                    elif kind in ("drag", "release") and self._press is not None:
                        a, b = sorted((self._press, f))
                        self.selection = (a, b + 1)
                        if kind == "release":
                            self._press = None
        with timeline_strip(self.app, "token_error", 22.0, rows_above=0) as axis:
            if axis is not None:
                x0, width = axis
                what = "this file's own decode (no original motion)" if s.original_is_decode else "original"
                clicked = value_strip(
                    "tokens.error_strip",
                    s.error,
                    frame,
                    x0,
                    width,
                    22.0,
                    ERROR_FULL / 2,
                    label=f"{'pose' if s.root_relative else 'world'} error vs {what}",
                    highlight=s.affected,
                )
                if clicked is not None:
                    out += [A.SetPlaying(False), A.SeekFrame(clicked)]
        return out


def panel(session: TokenSession) -> Panel:
    """The token scrubber as a panel docked on the right of the app."""
    return Panel(SCREEN.title, _Screen(session).draw, dock="right")


SCREEN = ScreenEntry(
    "token-scrubber",
    "Token scrubber",
    "edit a motion's FSQ tokens and watch the decoded motion (motionscope scrub-tokens)",
    panel,
    layout="side-by-side",
)
