"""The rating screen: a rater signs in, sees two motions of one prompt side by side, fills in
the rubric and a 1-10 score for each, optionally a preference, and submits.

``RatingSession`` is the screen's state, with no imgui in it (tests drive it directly):
which assignment is shown, the form, time spent. ``rating_panel(session)`` is a
:class:`~motionscope.viewer.ui.panel.Panel` for the :class:`~motionscope.viewer.ui.app.App`:

    session = RatingSession(store, rater="ann")          # or rater=None: the panel asks
    app = App(platform, panels=[rating_panel(session)], layout="side-by-side")

Blind by construction: the scene items are named "A" and "B", never the method; the store's
method names are never read by this module, and the motions are shown without their
metadata (a timeline would otherwise show segment labels such as the wrong action's name). Motions play in sync (the app's one clock),
each viewport keeps its own camera. Every submission is committed to the store before the
screen moves on; a submission of an earlier item is a new revision.

Keys (also listed in the panel): A / B choose the motion being rated; Up / Down move between
its fields (the rubric dimensions, then the score); - / = change the value; P cycles the
preference (none, A, B, tie); Enter submits; Page Up / Page Down go to the previous / next
item; R replays from the start; , / . slower / faster; V switches which view the camera keys
(1-4: front, side, top, follow) act on; the mouse orbits a view freely.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from imgui_bundle import imgui

from motionscope import __version__
from motionscope.engine.rating.store import utc_now
from motionscope.viewer.ui import actions as A
from motionscope.viewer.ui.panel import Panel
from motionscope.viewer.ui.probe import mark
from motionscope.viewer.ui.shortcuts import key_presses, was_pressed

SIDE_NAMES = {"left": "A", "right": "B"}
PREFERENCE_CYCLE = (None, "left", "right", "tie")
SPEEDS = (0.25, 0.5, 1.0, 1.5, 2.0)


@dataclass
class SideForm:
    labels: dict[str, str] = field(default_factory=dict)
    score: int | None = None


class RatingSession:
    """One rater's session on one study of a ``Store``.

    ``index`` is the assignment shown; it starts at the first one not yet rated (pick up where
    you left off). ``form`` holds what the rater has entered for the shown assignment (filled
    from the latest revision when revisiting a rated one).
    """

    def __init__(self, store, rater: str | None = None, study: str | None = None, app_version: str = __version__):
        self.store = store
        self.study = store.study(study)
        self.rubric = self.study.rubric
        self.app_version = app_version
        self.rater: str | None = None
        self.assignments: list = []
        self.index = 0
        self.form: dict[str, SideForm] = {}
        self.preference: str | None = None
        self.comment = ""
        self.time_spent = 0.0
        self.message = ""
        self.focus_side = "left"
        self.focus_field = 0
        if rater:
            self.sign_in(rater)

    # ------------------------------------------------------------------ navigation
    def sign_in(self, rater: str) -> None:
        from motionscope.engine.rating.store import StoreError

        name = rater.strip()
        if name not in self.store.raters(self.study.id) and name.isdigit():
            row = self.store.db.execute("SELECT name FROM raters WHERE id = ? AND study_id = ?",
                                        (int(name), self.study.id)).fetchone()
            name = row[0] if row else name  # signed in by rater id
        try:
            self.assignments = self.store.assignments(self.study.id, name)
        except StoreError:
            self.message = f"no rater '{name}' in study '{self.study.name}'"
            return
        self.rater = name
        first_open = next((i for i, a in enumerate(self.assignments) if a.revision == 0), len(self.assignments) - 1)
        self.go_to(max(first_open, 0))
        self.message = f"signed in as {name}"

    @property
    def signed_in(self) -> bool:
        return self.rater is not None and bool(self.assignments)

    @property
    def current(self):
        return self.assignments[self.index] if self.signed_in else None

    @property
    def done(self) -> int:
        return sum(a.revision > 0 for a in self.assignments)

    def go_to(self, index: int) -> None:
        self.index = max(0, min(index, len(self.assignments) - 1))
        a = self.current
        self.assignments[self.index] = a = self.store.assignment(a.id)  # fresh revision count
        previous = self.store.submission(a.id) if a.revision else None
        self.form = {side: SideForm() for side in a.sides}
        self.preference = None
        self.comment = ""
        if previous:
            for side, r in previous["ratings"].items():
                self.form[side] = SideForm(dict(r["labels"]), int(r["score"]))
            self.preference = previous["preference"]
            self.comment = previous["comment"]
        self.time_spent = 0.0
        self.started_at = utc_now()
        self.focus_side, self.focus_field = "left", 0

    def motions(self) -> dict[str, Any]:
        """side -> Motion of the shown assignment, without metadata (blind: no segment labels,
        no degradation name, no source)."""
        a = self.current
        return {side: self.store.sequence_motion(a.sequence_id(side), blind=True) for side in a.sides}

    # ------------------------------------------------------------------ the form
    def dimensions(self):
        return self.rubric.applicable(self.current.multi_action)

    def fields(self) -> list[str]:
        return [d.key for d in self.dimensions()] + ["score"]

    def missing(self) -> list[str]:
        out = []
        for side in self.current.sides:
            f = self.form[side]
            out += [f"{SIDE_NAMES[side]}: {d.key}" for d in self.dimensions() if d.key not in f.labels]
            if f.score is None:
                out.append(f"{SIDE_NAMES[side]}: score")
        return out

    def set_label(self, side: str, dimension: str, label: str) -> None:
        self.form[side].labels[dimension] = label

    def set_score(self, side: str, score: int) -> None:
        self.form[side].score = max(1, min(10, int(score)))

    def nudge(self, delta: int) -> None:
        """Change the focused field's value by ``delta`` steps."""
        if self.focus_side not in self.form:
            return
        key = self.fields()[self.focus_field]
        f = self.form[self.focus_side]
        if key == "score":
            self.set_score(self.focus_side, (f.score or (5 if delta > 0 else 6)) + delta)
            return
        labels = self.rubric.dimension(key).label_keys
        i = labels.index(f.labels[key]) + delta if key in f.labels else (0 if delta > 0 else len(labels) - 1)
        f.labels[key] = labels[i % len(labels)]

    def cycle_preference(self) -> None:
        if len(self.current.sides) < 2:
            return
        self.preference = PREFERENCE_CYCLE[(PREFERENCE_CYCLE.index(self.preference) + 1) % len(PREFERENCE_CYCLE)]

    def submit(self) -> int | None:
        """Store the form (committed before this returns) and move to the next item; the
        revision number, or None (with ``message`` saying what is missing) when incomplete."""
        from motionscope.engine.rating.store import RatingError

        missing = self.missing()
        if missing:
            self.message = "not submitted: still to rate " + ", ".join(missing)
            return None
        a = self.current
        ratings = {side: {"labels": dict(self.form[side].labels), "score": self.form[side].score} for side in a.sides}
        try:
            revision = self.store.submit(a.id, ratings, preference=self.preference, time_spent_s=self.time_spent,
                                         app_version=self.app_version, client="desktop", rater=self.rater,
                                         comment=self.comment, started_at=self.started_at)
        except RatingError as err:
            self.message = f"not submitted: {err}"
            return None
        self.message = f"saved item {self.index + 1}" + (f" (revision {revision})" if revision > 1 else "")
        self.assignments[self.index] = self.store.assignment(a.id)
        nxt = next((i for i in range(self.index + 1, len(self.assignments)) if self.assignments[i].revision == 0),
                   min(self.index + 1, len(self.assignments) - 1))
        self.go_to(nxt)
        return revision


# ---------------------------------------------------------------------- the panel
@dataclass(frozen=True)
class _ShowAssignment:
    """Replace whatever the app shows by the two motions of the session's assignment."""

    session: RatingSession

    def apply(self, app) -> None:
        for item in list(app.state.items):
            app.remove_item(item.uid)
        app.set_layout("side-by-side")
        for side, motion in self.session.motions().items():
            app.add_motion(motion, SIDE_NAMES[side], viewport=0 if side == "left" else 1)
        app.state.playback.time = 0.0
        app.state.playback.playing = True


@dataclass(frozen=True)
class _ActiveViewport:
    viewport: int

    def apply(self, app) -> None:
        app.state.active_viewport = min(self.viewport, app.state.num_viewports - 1)


class _Screen:
    def __init__(self, session: RatingSession):
        self.session = session
        self.shown_id: int | None = None
        self.name_buffer = ""

    def draw(self, state) -> list:
        s = self.session
        actions: list = []
        if not s.signed_in:
            imgui.text("Sign in as a rater (name or id):")
            _, self.name_buffer = imgui.input_text("##rater", self.name_buffer)
            mark("rating.rater_name")
            enter = imgui.is_item_deactivated_after_edit()
            if (imgui.button("Sign in") or enter) and self.name_buffer.strip():
                s.sign_in(self.name_buffer)
            mark("rating.sign_in")
            if s.message:
                imgui.text_wrapped(s.message)
            return actions
        a = s.current
        if self.shown_id != a.id:
            self.shown_id = a.id
            actions.append(_ShowAssignment(s))
        s.time_spent += imgui.get_io().delta_time
        actions += self._keys(state)
        imgui.text(f"{s.rater}: item {s.index + 1} of {len(s.assignments)}  ({s.done} rated)")
        mark("rating.progress", f"item {s.index + 1} of {len(s.assignments)}")
        imgui.text(f"time on this item: {s.time_spent:.0f} s" + (f"  · revising (rev {a.revision})" if a.revision else ""))
        imgui.separator()
        imgui.text_wrapped(f"Prompt: {a.prompt}")
        mark("rating.prompt", a.prompt)
        imgui.separator()
        if imgui.button("Replay (R)"):
            actions += [A.SeekFrame(0), A.SetPlaying(True)]
        mark("rating.replay")
        imgui.same_line()
        imgui.text(f"speed {state.playback.speed:g}x (, .)")
        for vp, side in enumerate(a.sides):
            imgui.text(f"view {SIDE_NAMES[side]}:")
            for preset in ("front", "side", "top", "follow"):
                imgui.same_line()
                if imgui.small_button(f"{preset}##{side}"):
                    actions.append(A.CameraPreset(preset, viewport=vp))
        imgui.separator()
        for side in a.sides:
            self._side_form(side)
        if len(a.sides) == 2:
            imgui.text("Preference (P):")
            for value, label in ((None, "none"), ("left", "A"), ("right", "B"), ("tie", "tie")):
                imgui.same_line()
                if imgui.radio_button(f"{label}##pref", s.preference == value):
                    s.preference = value
                mark(f"rating.preference.{label}")
        imgui.set_next_item_width(-1)
        _, s.comment = imgui.input_text_with_hint("##comment", "comment (optional)", s.comment)
        mark("rating.comment")
        imgui.separator()
        missing = s.missing()
        imgui.begin_disabled(bool(missing))
        if imgui.button("Submit (Enter)"):
            s.submit()
        imgui.end_disabled()
        mark("rating.submit")
        imgui.same_line()
        if imgui.button("< Previous (PgUp)"):
            s.go_to(s.index - 1)
        mark("rating.previous")
        imgui.same_line()
        if imgui.button("Next > (PgDn)"):
            s.go_to(s.index + 1)
        mark("rating.next")
        if missing:
            imgui.text_wrapped("to rate: " + ", ".join(missing))
        if s.message:
            imgui.text_wrapped(s.message)
            mark("rating.message", s.message)
        imgui.separator()
        imgui.text_wrapped("Keys: A/B choose motion · Up/Down field · -/= change value · P preference · "
                           "Enter submit · PgUp/PgDn previous/next · R replay · ,/. speed · "
                           "V switch view · 1-4 camera (front, side, top, follow) · Space play/pause")
        return actions

    def _side_form(self, side: str) -> None:
        s = self.session
        f = s.form[side]
        focused = s.focus_side == side
        imgui.text(("> " if focused else "  ") + f"Motion {SIDE_NAMES[side]}")
        for i, dim in enumerate(s.dimensions()):
            cursor = "*" if focused and s.focus_field == i else " "
            imgui.text(f" {cursor} {dim.key}:")
            for label in dim.labels:
                _same_line_if_fits(label.key)
                if imgui.radio_button(f"{label.key}##{side}.{dim.key}", f.labels.get(dim.key) == label.key):
                    s.set_label(side, dim.key, label.key)
                mark(f"rating.{side}.{dim.key}.{label.key}")
        cursor = "*" if focused and s.focus_field == len(s.dimensions()) else " "
        imgui.text(f" {cursor} score (1-10):")
        imgui.same_line()
        imgui.set_next_item_width(180)
        changed, value = imgui.slider_int(f"##score.{side}", f.score or 0, 0, 10,
                                          "%d" if f.score else "not set")
        if changed and value >= 1:
            s.set_score(side, value)
        mark(f"rating.{side}.score")

    def _keys(self, state) -> list:
        io = imgui.get_io()
        if io.want_text_input or io.key_ctrl:
            return []
        s, K = self.session, imgui.Key
        pressed = was_pressed  # from the key events: quick presses at low frame rates count
        actions: list = []
        for key, side in ((K.a, "left"), (K.b, "right")):
            if pressed(key) and side in s.form and s.focus_side != side:
                s.focus_side, s.focus_field = side, 0  # a new motion: start at its first field
        n = len(s.fields())
        for _ in range(key_presses(K.down_arrow, repeat=True)):
            s.focus_field = (s.focus_field + 1) % n
        for _ in range(key_presses(K.up_arrow, repeat=True)):
            s.focus_field = (s.focus_field - 1) % n
        for _ in range(key_presses(K.equal, repeat=True)):
            s.nudge(1)
        for _ in range(key_presses(K.minus, repeat=True)):
            s.nudge(-1)
        if pressed(K.p):
            s.cycle_preference()
        if pressed(K.enter) or pressed(K.keypad_enter):
            s.submit()
        if pressed(K.page_up):
            s.go_to(s.index - 1)
        if pressed(K.page_down):
            s.go_to(s.index + 1)
        if pressed(K.r):
            actions += [A.SeekFrame(0), A.SetPlaying(True)]
        speed = state.playback.speed
        if pressed(K.comma):
            actions.append(A.SetSpeed(max([v for v in SPEEDS if v < speed] or [SPEEDS[0]])))
        if pressed(K.period):
            actions.append(A.SetSpeed(min([v for v in SPEEDS if v > speed] or [SPEEDS[-1]])))
        if pressed(K.v):
            actions.append(_ActiveViewport(1 - state.active_viewport))
        return actions


def _same_line_if_fits(text: str) -> None:
    """Continue the line when a radio button labelled ``text`` still fits, else wrap."""
    style = imgui.get_style()
    width = imgui.get_frame_height() + style.item_inner_spacing.x + imgui.calc_text_size(text).x
    imgui.same_line()
    if imgui.get_content_region_avail().x < width:
        imgui.new_line()
        imgui.set_cursor_pos_x(imgui.get_cursor_pos_x() + 24)


def rating_panel(session: RatingSession) -> Panel:
    """The rating screen as a panel docked on the right of the app."""
    return Panel("Rating", _Screen(session).draw, dock="right")
