"""The rating screen in the app on the headless platform, driven by scripted keys and clicks."""

from __future__ import annotations

import pytest
from imgui_bundle import imgui

from rating_fixtures import small_spec
from ui_helpers import require_gl

from motionscope.engine.rating.session import RatingSession
from motionscope.engine.rating.store import Store
from motionscope.viewer.ui.driver import Driver
from motionscope.viewer.ui.platform_headless import HeadlessPlatform
from motionscope.viewer.ui.screens.registry import open_app

K = imgui.Key


@pytest.fixture()
def store(tmp_path):
    s = Store(tmp_path / "r.db", create=True)
    s.create_study(small_spec(n_items=2, methods=("m_one", "m_two"), raters=("ann", "bob")))
    yield s
    s.close()


def make_app(session):
    require_gl()
    # tall, so the whole form fits without scrolling and every widget can be clicked
    app = open_app("rating", session, HeadlessPlatform((1100, 1000), delta_time=0.05), persist=False)
    Driver(app).frames(3)
    return app


def fill_by_keys(drive: Driver, session: RatingSession, score_steps: int) -> None:
    """Rate both motions from the keyboard: first label of every dimension, score via '='."""
    for side_key in (K.a, K.b):
        drive.press(side_key)
        for _ in session.dimensions():
            drive.press(K.equal)  # picks the first (best) label
            drive.press(K.down_arrow)
        for _ in range(score_steps):
            drive.press(K.equal)


def test_sign_in_rate_by_keyboard_and_mouse_then_revise(store):
    session = RatingSession(store)
    app = make_app(session)
    drive = Driver(app)
    try:
        drive.click("rating.rater_name")
        drive.type_text("bob")
        drive.click("rating.sign_in")
        drive.frames(2)
        assert session.rater == "bob" and session.index == 0
        assert drive.widget("rating.progress").text == "item 1 of 2"
        names = sorted(it.name for it in app.state.items)
        assert names == ["A", "B"] and app.state.layout == "side-by-side"  # blind: no method names
        assert {it.viewport for it in app.state.items} == {0, 1}
        assert all(it.motion.meta == {} and it.path is None for it in app.state.items)  # no labels, no source
        assert drive.widget("rating.prompt").text == session.current.prompt
        first = session.current

        drive.press(K.enter)  # incomplete: refused
        assert "not submitted" in session.message and store.submission(first.id) is None
        fill_by_keys(drive, session, score_steps=2)  # unset -> 5 (the middle of 1-10) -> 6
        drive.press(K.p)  # preference: A
        drive.click("rating.comment")
        drive.type_text("B slides")
        drive.click("rating.prompt")  # leave the text field
        drive.frames(8)  # 0.4 s pass
        drive.press(K.enter)
        sub = store.submission(first.id)
        assert sub is not None and sub["revision"] == 1 and sub["preference"] == "left"
        assert sub["comment"] == "B slides" and sub["started_at"] < sub["submitted_at"]
        assert {side: r["score"] for side, r in sub["ratings"].items()} == {"left": 6, "right": 6}
        assert sub["time_spent_s"] > 0.3 and sub["app_version"] and sub["client"] == "desktop"
        drive.frames(2)
        assert session.index == 1 and drive.widget("rating.progress").text == "item 2 of 2"

        # second item by mouse: click the radio buttons and the slider
        second = session.current
        for side in second.sides:
            for dim in session.dimensions():
                drive.click(f"rating.{side}.{dim.key}.{dim.labels[-1].key}")
            drive.click(f"rating.{side}.score", fx=0.3)
        drive.frames(1)
        assert not session.missing()
        drive.click("rating.submit")
        sub2 = store.submission(second.id)
        assert sub2 is not None and all(r["score"] >= 1 for r in sub2["ratings"].values())
        assert all(
            set(r["labels"]) == {d.key for d in session.rubric.applicable(second.multi_action)}
            for r in sub2["ratings"].values()
        )

        # go back and revise the first item: a new revision, the old one kept
        drive.press(K.page_up)
        drive.frames(2)
        assert session.index == 0 and session.form["left"].score == 6  # form shows the rating
        drive.press(K.a)
        drive.press(K.up_arrow)  # focus the score
        drive.press(K.minus)
        drive.press(K.enter)
        assert store.submission(first.id)["revision"] == 2
        assert store.submission(first.id)["ratings"]["left"]["score"] == 5
        assert store.submission(first.id, 1)["ratings"]["left"]["score"] == 6
    finally:
        app.close()


def test_pick_up_where_you_left_off(store):
    study = store.study()
    done = store.assignments(study.id, "ann")[0]
    from rating_fixtures import complete_rating

    store.submit(done.id, complete_rating(done), app_version="t")
    session = RatingSession(store, rater="ann")
    assert session.index == 1 and session.done == 1
    rater_id = store.db.execute("SELECT id FROM raters WHERE name = 'bob'").fetchone()[0]
    assert RatingSession(store, rater=str(rater_id)).rater == "bob"  # by id
    nobody = RatingSession(store, rater="nobody")
    assert not nobody.signed_in and nobody.message.startswith("no rater 'nobody'")


def test_alignment_panel_lists_disagreements_and_opens_the_item(tmp_path):
    from motionscope.engine.rating.judges.heuristic import HeuristicJudge
    from motionscope.engine.rating.alignment_view import AlignmentView
    from test_rating_cli import jitter_spec, rate_all

    with Store(tmp_path / "a.db", create=True) as s:
        s.create_study(jitter_spec())
        rate_all(s)
        study = s.study()
        judge = HeuristicJudge()
        for q in s.sequences(study.id):
            s.add_assessment(q["id"], judge.assess(s.motion(q["motion_id"]), q["prompt"], q["actions"]))
        view = AlignmentView(s, refresh_s=0.0)
        worst = view.result.disagreements()[0]
        assert view.nearest(worst.judge + 0.1, worst.human_mean - 0.1).sequence_id == worst.sequence_id
        assert view.nearest(-5, 50) is None
        require_gl()
        app = open_app("alignment", view, HeadlessPlatform((1100, 1000), delta_time=0.05), persist=False)
        try:
            drive = Driver(app)
            drive.frames(3)
            assert drive.widget("alignment.headline").text.startswith(f"r = {view.result.overall.pearson_r:.3f}")
            assert drive.widget("alignment.row.0").text == f"{worst.item}/{worst.method}"
            drive.click("alignment.row.0")
            drive.frames(1)
            assert view.selected == worst.sequence_id
            for rater in worst.humans:
                assert drive.widget(f"alignment.rater.{rater}").text.startswith(f"{int(worst.humans[rater])}:")
            drive.click("alignment.show")
            drive.frames(2)
            names = [it.name for it in app.state.items]
            assert names[0] == worst.method and len(names) == 2 and app.state.layout == "side-by-side"
            # live: a new rating shows up at the next refresh
            before = view.result.overall.n
            s.add_rater(study.id, "late")
            a = s.assignments(study.id, "late")[0]
            from rating_fixtures import complete_rating

            s.submit(a.id, complete_rating(a, 9), app_version="t")
            drive.frames(2)
            assert "late" in view.result.per_evaluator and view.result.overall.n == before
        finally:
            app.close()


def signed_in_app_1280x720(store):
    """ann signed in, the rating screen in a 1280x720 app: the size the screen must fit."""
    session = RatingSession(store, rater="ann")
    require_gl()
    app = open_app("rating", session, HeadlessPlatform((1280, 720), delta_time=0.05), persist=False)
    return session, app


def test_at_1280x720_nothing_is_cut_off_and_the_labels_stay_put(store):
    session, app = signed_in_app_1280x720(store)
    drive = Driver(app)
    try:
        drive.frames(4)
        w = app.widgets
        names = [
            "rating.next",
            "rating.previous",
            "rating.submit",
            "rating.preference.tie",
            "rating.keys",
            "rating.comment",
            "rating.right.score",
        ]
        names += [n for n in w if n.startswith("rating.left.") or n.startswith("rating.right.")]
        for name in names:
            m = w[name]
            assert 0 <= m.x0 and m.x1 <= 1280 and 0 <= m.y0 and m.y1 <= 720 - 110, f"{name} cut off: {m}"
        before = {
            n: (m.x0, m.y0) for n, m in w.items() if n.startswith("rating.left.") or n.startswith("rating.right.")
        }
        drive.press(K.b)  # the keyboard focus moves to the other motion and down its fields
        drive.press(K.down_arrow)
        after = {n: (m.x0, m.y0) for n, m in app.widgets.items() if n in before}
        assert after == before  # no radio button moved
    finally:
        app.close()


def test_first_equals_on_an_unset_score_starts_at_the_middle(store):
    session = RatingSession(store, rater="ann")
    session.focus_side, session.focus_field = "left", len(session.fields()) - 1
    session.nudge(1)
    assert session.form["left"].score == 5
    session.nudge(1)
    assert session.form["left"].score == 6
    session.form["right"].score = None
    session.focus_side = "right"
    session.nudge(-1)
    assert session.form["right"].score == 5


def test_ctrl_q_on_a_half_filled_item_asks_before_discarding(store):
    session, app = signed_in_app_1280x720(store)
    drive = Driver(app)
    try:
        drive.frames(3)
        drive.press(K.q, ctrl=True)  # nothing entered: quits at once
        assert app.state.quit_requested
        app.state.quit_requested = False
        drive.press(K.equal)  # one label set: half filled
        drive.press(K.q, ctrl=True)
        drive.frames(1)
        assert not app.state.quit_requested and "not submitted" in app.state.confirm_quit
        assert "not submitted" in drive.widget("quit.message").text
        drive.press(K.escape)  # keep working
        assert app.state.confirm_quit is None and not app.state.quit_requested
        assert session.form["left"].labels  # nothing lost
        drive.press(K.q, ctrl=True)
        drive.frames(1)
        drive.click("quit.discard")
        assert app.state.quit_requested
    finally:
        app.close()
