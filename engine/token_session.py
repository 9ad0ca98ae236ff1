"""One motion's FSQ tokens under live edits: the model of the token scrubber
(``viewer/ui/screens/token_scrubber.py``), with no imgui in it, so tests drive it directly.

``TokenSession`` holds the tokens, a ``LiveDecoder`` (``engine.tokenizer.live``) that
re-decodes only the frames an edit can reach, the decoded motion and its joints, the
per-frame reconstruction error against the original, undo / redo (snapshots, so undo is
exact, not a re-decode), the clipboard, and the latency of the last edit:

    tok = MotionTokenizer(load_checkpoint(path))
    session = TokenSession(tok, body, motion=walk)       # or tokens=load_tokens("walk.tokens.npz")
    session.set_id(10, 13, 777)                           # frames [10, 13) -> id 777, decoded
    session.nudge(10, 13, dim=2, delta=+1)                # one FSQ digit up a level
    session.undo()
    session.save("walk.edited.tokens.npz", "walk.edited.npz")

Edits: set an id, nudge one FSQ digit, copy a range and paste it, splice a range of a second
motion's tokens, a full decode. Frame ranges are [lo, hi) token frames.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from motionscope.engine.body_model import BodyModel
from motionscope.engine.motion import Motion
from motionscope.engine.tokenizer.codec import MotionTokenizer, TokenSequence, save_tokens
from motionscope.engine.tokenizer.live import DecoderState, LiveDecoder

#: Joints the reconstruction error is measured on (the 22 body joints).
ERROR_JOINTS = tuple(range(22))


def fsq_digits(ids: np.ndarray, levels: tuple[int, ...]) -> np.ndarray:
    """(T,) ids -> (T, D) digits, first dimension fastest (the FSQ module's order)."""
    out = np.zeros((len(ids), len(levels)), np.int64)
    rest = np.asarray(ids, np.int64).copy()
    for d, n in enumerate(levels):
        out[:, d] = rest % n
        rest //= n
    return out


def fsq_ids(digits: np.ndarray, levels: tuple[int, ...]) -> np.ndarray:
    """Inverse of ``fsq_digits``."""
    ids = np.zeros(len(digits), np.int64)
    base = 1
    for d, n in enumerate(levels):
        ids += digits[:, d] * base
        base *= n
    return ids


@dataclass
class _Snapshot:
    """Everything an edit changes, so undo puts it back bit for bit."""

    decoder: DecoderState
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
        name: what the views and the decoded motion's ``meta["source"]`` call it.
        source: the file it was opened from, if any (``default_save_paths`` puts the
            edited files beside it).
    """

    def __init__(
        self,
        tokenizer: MotionTokenizer,
        body_model: BodyModel,
        motion: Motion | None = None,
        tokens: TokenSequence | None = None,
        second: Motion | TokenSequence | None = None,
        name: str = "motion",
        source: str | os.PathLike | None = None,
    ):
        if (motion is None) == (tokens is None):
            raise ValueError("give a motion or a token sequence")
        self.tokenizer = tokenizer
        self.body = body_model
        self.name = name
        self.source = os.fspath(source) if source is not None else None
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
        """(T, D) FSQ digits of the current ids (D = len(levels))."""
        return fsq_digits(self.ids, self.levels)

    @property
    def mean_error(self) -> float:
        """Mean of ``error`` over the frames it is defined on, metres."""
        return float(np.nanmean(self.error))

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

    def set_second(self, second: Motion | TokenSequence) -> None:
        self.second = second if isinstance(second, TokenSequence) else self.tokenizer.encode(second, source="second")

    # ------------------------------------------------------------------ edits
    def _check_range(self, lo: int, hi: int) -> tuple[int, int]:
        lo, hi = int(lo), int(hi)
        if not 0 <= lo < hi <= self.num_frames:
            raise ValueError(f"frames [{lo}, {hi}) are outside the clip's {self.num_frames} frames")
        return lo, hi

    def edit(self, start: int, new_ids: ArrayLike, label: str = "edit") -> EditReport:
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
        return _Snapshot(self.live.snapshot(), self.affected, self.joints.copy(), label)

    def _restore(self, s: _Snapshot) -> None:
        self.live.restore(s.decoder)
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


def default_save_paths(source: str | None) -> tuple[str, str]:
    """Where Save writes by default: beside the input, ``<stem>.edited.tokens.npz`` and
    ``<stem>.edited.npz`` (never the input itself); empty without an input file."""
    if not source:
        return "", ""
    folder, name = os.path.split(os.fspath(source))
    stem = name.split(".")[0] or "motion"
    return (os.path.join(folder, f"{stem}.edited.tokens.npz"), os.path.join(folder, f"{stem}.edited.npz"))
