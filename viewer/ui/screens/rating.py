"""The rating screen: a rater signs in, sees two motions of one prompt side by side, fills in
the rubric and a 1-10 score for each, optionally a preference, and submits.

Its model is ``engine.rating.session.RatingSession`` (which assignment is shown, the form,
time spent; tests drive it directly). ``panel(session)`` is the screen, a
:class:`~motionscope.viewer.ui.panel.Panel` for the :class:`~motionscope.viewer.ui.app.App`:

    session = RatingSession(store, rater="ann")          # or rater=None: the panel asks
    app = App(platform, panels=[panel(session)], layout="side-by-side")

Blind by construction: the scene items are named "A" and "B", never the method; the store's
method names are never read by this module, and the motions are shown without their
metadata (a timeline would otherwise show segment labels such as the wrong action's name).
Motions play in sync (the app's one clock). The two views' cameras are linked, as the app's
are (View > Link cameras): one angle, both motions framed together so they show at one scale,
each view following its own motion when one of them travels; a view's camera buttons (F S T
W) frame that view alone. Every submission is committed to the store before the screen
moves on; a submission of an earlier item is a new revision.

Keys (also listed in the panel): A / B choose the motion being rated; Up / Down move between
its fields (the rubric dimensions, then the score); - / = change the value; P cycles the
preference (none, A, B, tie); Enter submits; Page Up / Page Down go to the previous / next
item; R replays from the start; , / . slower / faster; the camera keys (1-4: front, side, top,
follow) act on both views, or with the cameras unlinked on the one V switches to; the mouse
orbits the views.
"""

from __future__ import annotations

from dataclasses import dataclass

from imgui_bundle import imgui

from motionscope.engine.rating.session import SIDE_NAMES, RatingSession
from motionscope.viewer.ui import actions as A
from motionscope.viewer.ui import theme
from motionscope.viewer.ui.panel import Panel
from motionscope.viewer.ui.probe import mark
from motionscope.viewer.ui.screens.common import ShowSideBySide
from motionscope.viewer.ui.screens.registry import ScreenEntry
from motionscope.viewer.ui.shortcuts import key_presses, was_pressed

#: The panel's width in the default layout: every label, button and key fits at 1280x720.
PANEL_WIDTH = 430
#: Width of the field-name column (fits "transition"); the label cells share the rest.
_NAME_WIDTH = 74
#: Rows of widgets in the always-visible footer (preference, comment, buttons) and its lines of text.
_FOOTER_LINES = 3
_FOCUS_COLOUR = (0.45, 0.68, 0.98, 1.0)
SPEEDS = (0.25, 0.5, 1.0, 1.5, 2.0)


# ---------------------------------------------------------------------- the panel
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
            actions.append(ShowSideBySide(tuple((SIDE_NAMES[side], motion) for side, motion in s.motions().items())))
        s.time_spent += imgui.get_io().delta_time
        actions += self._keys(state)
        imgui.text(
            f"{s.rater}: item {s.index + 1} of {len(s.assignments)}  ({s.done} rated)  "
            f"· {s.time_spent:.0f} s" + (f" · revising (rev {a.revision})" if a.revision else "")
        )
        mark("rating.progress", f"item {s.index + 1} of {len(s.assignments)}")
        imgui.text_wrapped(f"Prompt: {a.prompt}")
        mark("rating.prompt", a.prompt)
        if imgui.small_button("Replay (R)"):
            actions += [A.SeekFrame(0), A.SetPlaying(True)]
        mark("rating.replay")
        imgui.same_line()
        imgui.text(f"{state.playback.speed:g}x (, .)")
        for vp, side in enumerate(a.sides):
            imgui.same_line()
            imgui.text(f"· {SIDE_NAMES[side]}:")
            for preset, short in (("front", "F"), ("side", "S"), ("top", "T"), ("follow", "W")):
                imgui.same_line(0, 2)
                if imgui.small_button(f"{short}##{preset}.{side}"):
                    actions.append(A.CameraPreset(preset, viewport=vp))
                if imgui.is_item_hovered():
                    imgui.set_tooltip(f"view {SIDE_NAMES[side]}: {preset} camera")
        # The form scrolls if it must; the footer (preference, comment, buttons, keys) is
        # always in view, whatever the window's height.
        footer = _FOOTER_LINES * imgui.get_frame_height_with_spacing() + 4 * imgui.get_text_line_height_with_spacing()
        if imgui.begin_child("##rating.form", imgui.ImVec2(0, -footer)):
            for side in a.sides:
                self._side_form(side)
        imgui.end_child()
        if len(a.sides) == 2:
            if imgui.begin_table("##rating.preference", 5, imgui.TableFlags_.sizing_stretch_same):
                imgui.table_setup_column("label", imgui.TableColumnFlags_.width_fixed, _NAME_WIDTH)
                imgui.table_next_row()
                imgui.table_next_column()
                imgui.text("prefer (P)")
                for value, label in ((None, "none"), ("left", "A"), ("right", "B"), ("tie", "tie")):
                    imgui.table_next_column()
                    if imgui.radio_button(f"{label}##pref", s.preference == value):
                        s.preference = value
                    mark(f"rating.preference.{label}")
                imgui.end_table()
        imgui.set_next_item_width(-1)
        _, s.comment = imgui.input_text_with_hint("##comment", "comment (optional)", s.comment)
        mark("rating.comment")
        missing = s.missing()
        imgui.begin_disabled(bool(missing))
        if imgui.button("Submit (Enter)"):
            s.submit()
        imgui.end_disabled()
        mark("rating.submit")
        imgui.same_line()
        if imgui.button("< Prev"):
            s.go_to(s.index - 1)
        mark("rating.previous")
        imgui.same_line()
        if imgui.button("Next >"):
            s.go_to(s.index + 1)
        mark("rating.next")
        status = s.message or ("to rate: " + ", ".join(missing) if missing else "ready to submit")
        imgui.text_disabled(status if len(status) < 60 else status[:57] + "...")
        if imgui.is_item_hovered() and len(status) >= 60:
            imgui.set_tooltip(status)
        if s.message:
            mark("rating.message", s.message)
        imgui.text_wrapped(
            "Keys: A/B motion · Up/Down field · -/= value · P prefer · Enter submit · "
            "PgUp/PgDn prev/next · R replay · V view · 1-4 camera · Space play"
        )
        mark("rating.keys")
        return actions

    def _side_form(self, side: str) -> None:
        """One motion's fields as a table: the field name, then one cell per label (fixed
        columns, so nothing moves as the keyboard focus does; long labels wrap in their cell)."""
        s = self.session
        f = s.form[side]
        focused = s.focus_side == side
        dims = s.dimensions()
        columns = max(len(d.labels) for d in dims)
        imgui.text_colored(
            _FOCUS_COLOUR if focused else theme.DIM_TEXT,
            f"Motion {SIDE_NAMES[side]}" + ("  (keys act here)" if focused else ""),
        )
        flags = imgui.TableFlags_.sizing_stretch_same | imgui.TableFlags_.pad_outer_x
        if not imgui.begin_table(f"##rating.{side}", 1 + columns, flags):
            return
        imgui.table_setup_column("field", imgui.TableColumnFlags_.width_fixed, _NAME_WIDTH)
        highlight = imgui.get_color_u32(imgui.Col_.header)
        for i, dim in enumerate(dims):
            imgui.table_next_row()
            if focused and s.focus_field == i:
                imgui.table_set_bg_color(imgui.TableBgTarget_.row_bg0, highlight)
            imgui.table_next_column()
            imgui.text(("* " if dim.key not in f.labels else "") + dim.key)
            if imgui.is_item_hovered() and dim.question:
                imgui.set_tooltip(dim.question)
            for label in dim.labels:
                imgui.table_next_column()
                if _radio_wrapped(
                    f"{side}.{dim.key}.{label.key}",
                    label.key.replace("_", " "),
                    f.labels.get(dim.key) == label.key,
                    label.text,
                ):
                    s.set_label(side, dim.key, label.key)
                mark(f"rating.{side}.{dim.key}.{label.key}")
        imgui.end_table()
        # The score spans the label columns (a table cell would give it a third of the width).
        name = ("* " if f.score is None else "") + "score"
        if focused and s.focus_field == len(dims):
            imgui.text_colored(_FOCUS_COLOUR, name)
        else:
            imgui.text(name)
        imgui.same_line(_NAME_WIDTH + imgui.get_style().cell_padding.x * 2)
        imgui.set_next_item_width(-1)
        changed, value = imgui.slider_int(
            f"##score.{side}", f.score or 0, 0, 10, "%d / 10" if f.score else "not set (1-10)"
        )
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


def _radio_wrapped(id_: str, text: str, active: bool, tooltip: str = "") -> bool:
    """A radio button whose label wraps inside its table cell; the label clicks too."""
    clicked = imgui.radio_button(f"##{id_}", active)
    if imgui.is_item_hovered() and tooltip:
        imgui.set_tooltip(tooltip)
    imgui.same_line(0, imgui.get_style().item_inner_spacing.x)
    imgui.text_wrapped(text)
    if imgui.is_item_hovered() and tooltip:
        imgui.set_tooltip(tooltip)
    return clicked or imgui.is_item_clicked()


def panel(session: RatingSession) -> Panel:
    """The rating screen as a panel docked on the right of the app."""
    return Panel(SCREEN.title, _Screen(session).draw, dock="right", quit_guard=session.unsaved, min_width=PANEL_WIDTH)


SCREEN = ScreenEntry(
    "rating",
    "Rating",
    "blind side-by-side rating of a study's motions (motionscope rate)",
    panel,
    layout="side-by-side",
)
