"""The live token scrubber: a motion's FSQ token sequence along the timeline, edited by hand
and decoded as you go.

``TokenSession`` holds the state with no imgui in it (tests drive it directly): the tokens,
a ``LiveDecoder`` that re-decodes only the frames an edit can reach, the decoded motion and
its joints, the per-frame reconstruction error against the original, undo / redo, and the
latency of the last edit. ``token_scrubber_panel(session)`` is the screen:

    tok = MotionTokenizer(load_checkpoint(path))             # the shipped demo checkpoint by default
    session = TokenSession(tok, body, motion=walk)           # or tokens=load_tokens("walk.tokens.npz")
    app = App(platform, panels=[token_scrubber_panel(session)], layout="side-by-side")

Views: the original (left, resampled to the token rate) and the decoded edit (right), or
both ghosted in one view. Above the timeline: the token strip (one cell per frame, coloured
by id or by one FSQ digit; drag to select frames, click to go to a frame; the frames the
last edit recomputed are underlined) and the reconstruction error strip. Edits: set an id,
nudge one FSQ digit up / down, copy a range and paste it at the playhead, splice a range of
a second motion's tokens. Ctrl+Z / Ctrl+Y undo / redo (exactly: snapshots, not re-decodes).
The status bar shows the last edit's decode latency.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, replace

import numpy as np
from imgui_bundle import imgui

from motionscope.engine.motion import Motion
from motionscope.engine.tokenizer.codec import MotionTokenizer, TokenSequence, save_tokens
from motionscope.engine.tokenizer.live import LiveDecoder
from motionscope.viewer.ui import actions as A
from motionscope.viewer.ui.panel import Panel
from motionscope.viewer.ui.probe import mark
from motionscope.viewer.ui.shortcuts import was_pressed
from motionscope.viewer.ui.strips import cell_strip, frame_colours, fsq_digits, fsq_ids, timeline_strip, value_strip

ORIGINAL_COLOUR = (0.62, 0.70, 0.84)
DECODED_COLOUR = (0.92, 0.66, 0.45)
#: Joints the reconstruction error is measured on (the 22 body joints).
ERROR_JOINTS = tuple(range(22))
ERROR_FULL = 0.10


@dataclass
class _Snapshot:
    """Everything an edit changes, so undo puts it back bit for bit."""

    ids: np.ndarray
    model_features: np.ndarray
    features: np.ndarray
    stats: list
    stale: bool
    affected: tuple[int, int] | None
    joints: np.ndarray
    label: str = ""


@dataclass
class EditReport:
    """What the last edit did: frames asked for, frames recomputed, milliseconds."""

    label: str
    edited: tuple[int, int]
    affected: tuple[int, int]
    decode_ms: float
    joints_ms: float = 0.0


class TokenSession:
    """One motion's tokens under live edits.

    Args:
        tokenizer: a ``MotionTokenizer``.
        body_model: a ``BodyModel`` (joints of the decoded motion; the mesh in the app).
        motion: the original motion (parameters); its tokens are encoded here. Or
        tokens: a ``TokenSequence`` (a token file): then the original is its decode.
        second: another motion (or ``TokenSequence``) whose tokens can be spliced in.
    """

    def __init__(
        self,
        tokenizer: MotionTokenizer,
        body_model,
        motion: Motion | None = None,
        tokens: TokenSequence | None = None,
        second=None,
        name: str = "motion",
    ):
        if (motion is None) == (tokens is None):
            raise ValueError("give a motion or a token sequence")
        self.tokenizer = tokenizer
        self.body = body_model
        self.name = name
        self.levels = tuple(int(v) for v in tokenizer.model.config.levels)
        self.codebook_size = int(np.prod(self.levels))
        if tokens is None:
            from motionscope.engine.tokenizer.data import motion_to_clip
            from motionscope.engine.tokenizer.representation import features_to_motion

            tokens = tokenizer.encode(motion, source=name)
            clip = motion_to_clip(motion, tokenizer.ckpt.fps, name)
            self.original = features_to_motion(
                clip.features, clip.fps, clip.origin, clip.heading, meta={"source": name}
            )
            self.original_is_decode = False
        else:
            self.original = tokenizer.decode(tokens)
            self.original_is_decode = True
        self.tokens = tokens
        self.live = LiveDecoder(tokenizer, tokens)
        #: Error of root-relative joints by default: root drift (which an edit passes on to
        #: every later frame) would otherwise hide where the pose changed.
        self.root_relative = True
        self.original_joints = self._joints(self.original)
        self.joints = self._joints(self.live.motion())
        self.error = self._error(self.joints)
        self.second: TokenSequence | None = None
        if second is not None:
            self.set_second(second)
        self.undo_stack: list[_Snapshot] = []
        self.redo_stack: list[_Snapshot] = []
        self.clipboard: np.ndarray | None = None
        self.last: EditReport | None = None
        self.affected: tuple[int, int] | None = None
        self.version = 0
        self._warm_up()

    def _warm_up(self) -> None:
        """One throw-away windowed decode (undone), so the user's first edit is not the one
        that pays for allocations and kernel selection."""
        if self.num_frames < 2:
            return
        before = self._snapshot("warm-up")
        self.live.edit(self.num_frames // 2, self.ids[self.num_frames // 2 : self.num_frames // 2 + 1].copy())
        self._restore(before)
        self.version = 0

    # ------------------------------------------------------------------ derived
    @property
    def ids(self) -> np.ndarray:
        return self.live.ids

    @property
    def num_frames(self) -> int:
        return self.live.num_frames

    def motion(self) -> Motion:
        """The decoded motion of the current tokens."""
        m = self.live.motion()
        m.meta["source"] = f"{self.name} (decoded)"
        return m

    def digits(self) -> np.ndarray:
        """(T, 5) FSQ digits of the current ids."""
        return fsq_digits(self.ids, self.levels)

    def _joints(self, motion: Motion) -> np.ndarray:
        return motion.compute_joints(self.body)[:, list(ERROR_JOINTS)]

    def _error(self, joints: np.ndarray) -> np.ndarray:
        """(T,) mean distance of the 22 body joints to the original's, metres: world positions
        (Table A2's global_pos), or root-relative ones (local_pos) when ``root_relative``."""
        n = min(len(joints), len(self.original_joints))
        a, b = joints[:n], self.original_joints[:n]
        if self.root_relative:
            a, b = a - a[:, :1], b - b[:, :1]
        out = np.full(len(joints), np.nan)
        out[:n] = np.linalg.norm(a - b, axis=-1).mean(axis=1)
        return out

    def set_root_relative(self, on: bool) -> None:
        self.root_relative = bool(on)
        self.error = self._error(self.joints)

    def set_second(self, second) -> None:
        self.second = second if isinstance(second, TokenSequence) else self.tokenizer.encode(second, source="second")

    # ------------------------------------------------------------------ edits
    def _check_range(self, lo: int, hi: int) -> tuple[int, int]:
        lo, hi = int(lo), int(hi)
        if not 0 <= lo < hi <= self.num_frames:
            raise ValueError(f"frames [{lo}, {hi}) are outside the clip's {self.num_frames} frames")
        return lo, hi

    def edit(self, start: int, new_ids, label: str = "edit") -> EditReport:
        """Write ``new_ids`` from frame ``start`` and decode; the undo stack keeps what was."""
        new_ids = np.asarray(new_ids, np.int64).reshape(-1)
        lo, hi = self._check_range(start, start + len(new_ids))
        if new_ids.min() < 0 or new_ids.max() >= self.codebook_size:
            raise ValueError(f"token ids must lie in [0, {self.codebook_size}), got [{new_ids.min()}, {new_ids.max()}]")
        before = self._snapshot(label)
        t0 = time.perf_counter()
        _, affected = self.live.edit(lo, new_ids)
        t1 = time.perf_counter()
        self.joints = self._joints(self.live.motion())
        self.error = self._error(self.joints)
        t2 = time.perf_counter()
        self.undo_stack.append(before)
        self.redo_stack.clear()
        self.affected = (int(affected[0]), int(affected[1]))
        self.last = EditReport(label, (lo, hi), self.affected, 1e3 * (t1 - t0), 1e3 * (t2 - t1))
        self.version += 1
        return self.last

    def set_id(self, lo: int, hi: int, token: int) -> EditReport:
        lo, hi = self._check_range(lo, hi)
        return self.edit(lo, np.full(hi - lo, int(token)), f"set frames {lo}-{hi - 1} to id {int(token)}")

    def nudge(self, lo: int, hi: int, dim: int, delta: int) -> EditReport:
        """Move FSQ digit ``dim`` of frames [lo, hi) by ``delta`` levels (clamped to its range)."""
        lo, hi = self._check_range(lo, hi)
        if not 0 <= dim < len(self.levels):
            raise ValueError(f"FSQ dimension {dim} does not exist (0..{len(self.levels) - 1})")
        digits = fsq_digits(self.ids[lo:hi], self.levels)
        digits[:, dim] = np.clip(digits[:, dim] + int(delta), 0, self.levels[dim] - 1)
        return self.edit(lo, fsq_ids(digits, self.levels), f"nudge dim {dim} by {int(delta):+d} on {lo}-{hi - 1}")

    def copy(self, lo: int, hi: int) -> None:
        lo, hi = self._check_range(lo, hi)
        self.clipboard = self.ids[lo:hi].copy()

    def paste(self, at: int) -> EditReport:
        if self.clipboard is None:
            raise ValueError("nothing copied yet")
        ids = self.clipboard[: max(self.num_frames - int(at), 0)]
        return self.edit(int(at), ids, f"paste {len(ids)} tokens at {int(at)}")

    def splice(self, src_lo: int, src_hi: int, at: int) -> EditReport:
        """Copy the second motion's tokens [src_lo, src_hi) over frames from ``at``."""
        if self.second is None:
            raise ValueError("no second motion loaded to splice from")
        n = self.second.num_frames
        if not 0 <= src_lo < src_hi <= n:
            raise ValueError(f"source frames [{src_lo}, {src_hi}) are outside the second motion's {n} frames")
        ids = self.second.ids[src_lo:src_hi][: max(self.num_frames - int(at), 0)]
        return self.edit(int(at), ids, f"splice second {src_lo}-{src_hi - 1} at {int(at)}")

    def refresh(self) -> None:
        """Full decode (drops the frozen normalisation statistics' drift); undoable."""
        self.undo_stack.append(self._snapshot("full decode"))
        self.redo_stack.clear()
        self.live.refresh()
        self.joints = self._joints(self.live.motion())
        self.error = self._error(self.joints)
        self.affected = (0, self.num_frames)
        self.version += 1

    # ------------------------------------------------------------------ undo
    def _snapshot(self, label: str) -> _Snapshot:
        lv = self.live
        return _Snapshot(
            lv.ids.copy(),
            lv.model_features.copy(),
            lv.features.copy(),
            list(lv.stats),
            lv.stale,
            self.affected,
            self.joints.copy(),
            label,
        )

    def _restore(self, s: _Snapshot) -> None:
        import torch

        lv = self.live
        lv.ids = s.ids.copy()
        lv._codes = lv.model.fsq.indices_to_codes(torch.as_tensor(lv.ids)).to(lv.device)
        lv.model_features, lv.features = s.model_features.copy(), s.features.copy()
        lv.stats, lv.stale = list(s.stats), s.stale
        self.joints = s.joints.copy()
        self.error = self._error(self.joints)
        self.affected = s.affected
        self.version += 1

    def undo(self) -> bool:
        if not self.undo_stack:
            return False
        s = self.undo_stack.pop()
        self.redo_stack.append(self._snapshot(s.label))
        self._restore(s)
        return True

    def redo(self) -> bool:
        if not self.redo_stack:
            return False
        s = self.redo_stack.pop()
        self.undo_stack.append(self._snapshot(s.label))
        self._restore(s)
        return True

    # ------------------------------------------------------------------ files
    def current_tokens(self) -> TokenSequence:
        return replace(self.tokens, ids=self.ids.copy())

    def save(self, tokens_path: str | None = None, motion_path: str | None = None) -> list[str]:
        """Write the edited tokens and / or the decoded motion (each atomically)."""
        from motionscope.engine.io import save_motion

        written = []
        if tokens_path:
            save_tokens(tokens_path, self.current_tokens())
            written.append(os.fspath(tokens_path))
        if motion_path:
            save_motion(self.motion(), motion_path)
            written.append(os.fspath(motion_path))
        return written


# ---------------------------------------------------------------------- the panel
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
    def __init__(self, session: TokenSession, source: str | None = None):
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
        self.tokens_path, self.motion_path = default_save_paths(source)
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
        imgui.text(f"error vs {what}: {err * 1e3:.1f} mm here, {np.nanmean(s.error) * 1e3:.1f} mm mean")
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


def default_save_paths(source: str | None) -> tuple[str, str]:
    """Where Save writes by default: beside the input, ``<stem>.edited.tokens.npz`` and
    ``<stem>.edited.npz`` (never the input itself); empty without an input file."""
    if not source:
        return "", ""
    folder, name = os.path.split(os.fspath(source))
    stem = name.split(".")[0] or "motion"
    return (os.path.join(folder, f"{stem}.edited.tokens.npz"), os.path.join(folder, f"{stem}.edited.npz"))


def token_scrubber_panel(session: TokenSession, source: str | None = None) -> Panel:
    """The token scrubber as a panel docked on the right of the app; ``source``: the file it
    was opened on (Save offers paths beside it)."""
    return Panel("Token scrubber", _Screen(session, source).draw, dock="right")
