"""The rating page end to end in Debian's Chromium (headless, software WebGL2), driven by
Playwright: sign in by link, rate one item by keyboard and one by mouse, reload and resume,
lose the server and keep the rating, and check the store holds exactly what was entered."""

from __future__ import annotations

import os
import sqlite3
import time
from pathlib import Path

import numpy as np
import pytest

from web_fixtures import CHROMIUM, CHROMIUM_ARGS, make_store, snapshot

sync_api = pytest.importorskip("playwright.sync_api")
if not os.path.exists(CHROMIUM):
    pytest.skip("Debian's chromium is not installed (scripts/setup.sh installs it)", allow_module_level=True)

from motionscope.engine.rating.store import Store  # noqa: E402
from motionscope.viewer.web.server import BackgroundServer, create_app  # noqa: E402

#: where the page's screenshot goes (a test artefact to look at); default: the test's tmp folder
SCREENSHOT_ENV = "MOTIONSCOPE_WEB_SCREENSHOT"


@pytest.fixture()
def browser_page(tmp_path, request):
    path, tokens = make_store(tmp_path / "study.db")
    errors: list[str] = []
    with BackgroundServer(create_app(path)) as url, sync_api.sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            str(tmp_path / "profile"),
            executable_path=CHROMIUM,
            args=CHROMIUM_ARGS,
            viewport={"width": 1440, "height": 1000},
            # Playwright's wait_for_function evaluates strings, which the page's CSP forbids;
            # a test marked real_csp keeps the policy on (and waits on selectors only)
            bypass_csp=not getattr(request.function, "real_csp", False),
        )
        page = context.pages[0] if context.pages else context.new_page()
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        try:
            yield path, tokens, url, context, page, errors
        finally:
            context.close()


def wait_for_item(page, index: int) -> None:
    page.wait_for_function(
        f"window.motionscope && window.motionscope.trial && window.motionscope.index === {index}"
        " && window.motionscope.trial.id === window.motionscope.session.trials["
        f"{index}].id",
        timeout=30000,
    )


def mouse_click(page, selector: str) -> None:
    """A real mouse click (move, press, release) at the middle of the element."""
    page.locator(selector).scroll_into_view_if_needed()
    box = page.locator(selector).bounding_box()
    page.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)


def canvas_pixels(page, side: str) -> np.ndarray:
    return snapshot(page)["views"][side]


def assert_figure_drawn(img: np.ndarray) -> None:
    """The skeleton's side colours are on screen (orange: the body's left, blue: its right),
    not just the grey ground and background."""
    r, b = img[..., 0], img[..., 2]
    orange = (r > 170) & (r - b > 70)
    blue = (b > 150) & (b - r > 70)
    assert orange.sum() > 50 and blue.sum() > 50, (orange.sum(), blue.sum())


def test_rate_by_keyboard_and_mouse_reload_resume_offline(browser_page, tmp_path):
    path, tokens, url, context, page, errors = browser_page
    t_start = time.perf_counter()
    page.goto(f"{url}/#t={tokens['ann']}")
    wait_for_item(page, 0)
    assert page.evaluate("location.hash") == ""  # the token left the address bar
    assert page.inner_text("#rater") == "signed in as ann"
    with Store(path) as store:
        study = store.study()
        mine = store.assignments(study.id, "ann")
    assert page.inner_text("#prompt") == mine[0].prompt
    assert page.inner_text("#progress-text") == f"0 of {len(mine)} rated"
    for side in ("left", "right"):
        assert_figure_drawn(canvas_pixels(page, side))
    load_ms = page.evaluate("window.motionscope.metrics.trialLoadMs[0]")
    print(f"first 20-second item on screen in {load_ms:.0f} ms (both motions, cold)")

    # the player: pause, scrub, speed, viewpoints, orbit with the mouse
    page.keyboard.press(" ")
    assert page.evaluate("window.motionscope.playing") is False
    t0 = page.evaluate("window.motionscope.time")
    page.keyboard.press("ArrowRight")
    t = page.evaluate("window.motionscope.time")
    assert abs(t - min(t0 + 1 / 30, page.evaluate("window.motionscope.duration"))) < 1e-6
    page.keyboard.press("Shift+ArrowRight")
    assert abs(page.evaluate("window.motionscope.time") - (t + 1)) < 1e-6
    page.keyboard.press(".")
    assert page.evaluate("window.motionscope.speed") == 3
    page.keyboard.press(",")
    page.keyboard.press(",")
    assert page.inner_text("#speeds button.on") == "0.5×"
    page.keyboard.press("2")
    assert page.evaluate("window.motionscope.viewpoint") == {"left": "side", "right": "side"}
    page.click("[data-field='view.right'][data-value='top']")
    assert page.evaluate(
        "[window.motionscope.views.right.camera.pitch, window.motionscope.views.left.camera.pitch]"
    ) == [89, 89]
    box = page.locator("#viewport-left").bounding_box()
    page.mouse.move(box["x"] + 200, box["y"] + 150)
    page.mouse.down()
    page.mouse.move(box["x"] + 300, box["y"] + 100, steps=5)
    page.mouse.up()
    assert page.evaluate("window.motionscope.viewpoint.left") == "orbit"
    page.keyboard.press("4")
    page.keyboard.press("r")
    assert page.evaluate("window.motionscope.playing") is True and page.evaluate("window.motionscope.time") < 0.5

    print(f"player checks done at {time.perf_counter() - t_start:.1f} s")
    # (paused from here on: software WebGL drawing 30 frames a second slows every step of the test)
    page.keyboard.press(" ")
    # item 1 by keyboard: every answer the first label ('=' from unset), scores 6 (A) and 7 (B), prefer A
    first = page.evaluate("window.motionscope.trial")
    n_fields = len(page.query_selector_all("#form-left .field"))
    page.keyboard.press("Enter")  # incomplete: refused on the page, nothing sent
    assert "Still to rate" in page.inner_text("#form-status")
    for side_key, extra in (("a", 0), ("b", 1)):
        page.keyboard.press(side_key)
        for _ in range(n_fields):  # all the way round, back on the first question
            page.keyboard.press("=")
            page.keyboard.press("ArrowDown")
        if extra:
            page.keyboard.press("ArrowUp")  # the score
            for _ in range(extra):
                page.keyboard.press("=")
            page.keyboard.press("ArrowDown")
    page.keyboard.press("p")
    page.keyboard.press("Enter")
    wait_for_item(page, 1)
    assert page.inner_text("#progress-text") == f"1 of {len(mine)} rated"

    print(f"item 1 done at {time.perf_counter() - t_start:.1f} s")
    # item 2 by mouse
    mouse_click(page, "#play")
    assert page.evaluate("window.motionscope.playing") is False
    second = page.evaluate("window.motionscope.trial")
    single = not second["multi_action"]
    picks = {
        "left": {"correct": "partially_correct", "physical": "minor_issues"},
        "right": {"correct": "incorrect", "physical": "major_issues"},
    }
    if not single:
        for side in picks:
            picks[side].update(order="no", transition="abrupt")
    for side, labels in picks.items():
        for dim, label in labels.items():
            mouse_click(page, f"[data-field='{side}.{dim}'][data-value='{label}']")
    mouse_click(page, "[data-field='left.score'][data-value='3']")
    mouse_click(page, "[data-field='right.score'][data-value='8']")
    mouse_click(page, "[data-field='preference'][data-value='tie']")
    mouse_click(page, "#submit")
    wait_for_item(page, 2)

    print(f"item 2 done at {time.perf_counter() - t_start:.1f} s")
    loads = page.evaluate("window.motionscope.metrics.trialLoad")
    print("item loads (ms): " + "; ".join(", ".join(f"{k} {v:.0f}" for k, v in d.items()) for d in loads))
    # reload: signed in from this browser's storage, resumed at the first unrated item
    page.reload()
    wait_for_item(page, 2)
    assert page.inner_text("#prompt") == mine[2].prompt
    assert page.inner_text("#progress-text") == f"2 of {len(mine)} rated"
    shot = Path(os.environ.get(SCREENSHOT_ENV) or tmp_path / "rating-page.png")
    page.wait_for_timeout(300)
    page.screenshot(path=str(shot))
    print(f"screenshot: {shot}")

    # the store holds exactly these two ratings, by ann, with the sides and order shown
    with Store(path) as store:
        rows = store.rating_rows(study.id, latest_only=False)
        by_trial = {a.id: a for a in store.assignments(study.id, "ann")}
        subs = {tid: store.submission(tid) for tid in (first["id"], second["id"])}
        assert store.db.execute("SELECT count(*) FROM submissions").fetchone()[0] == 2
    assert {r["rater"] for r in rows} == {"ann"} and {r["client"] for r in rows} == {"web"}
    assert {r["position"] for r in rows} == {by_trial[first["id"]].position, by_trial[second["id"]].position}
    assert [by_trial[first["id"]].position, by_trial[second["id"]].position] == [mine[0].position, mine[1].position]
    for tid in subs:
        a = by_trial[tid]
        for side, rating in subs[tid]["ratings"].items():
            assert rating["sequence_id"] == a.sequence_id(side)
    kb = subs[first["id"]]
    want_labels = {d: ls[0] for d, ls in _first_labels(path, first["multi_action"]).items()}
    assert kb["ratings"]["left"] == {
        "labels": want_labels,
        "score": 6,
        "sequence_id": by_trial[first["id"]].left_sequence_id,
    }
    assert kb["ratings"]["right"]["labels"] == want_labels and kb["ratings"]["right"]["score"] == 7
    assert kb["preference"] == "left" and kb["revision"] == 1
    ms = subs[second["id"]]
    assert ms["ratings"]["left"]["labels"] == picks["left"] and ms["ratings"]["left"]["score"] == 3
    assert ms["ratings"]["right"]["labels"] == picks["right"] and ms["ratings"]["right"]["score"] == 8
    assert ms["preference"] == "tie"
    assert kb["client_key"] and ms["client_key"] and kb["client_key"] != ms["client_key"]  # each rating named

    # the server unreachable: the rating is kept in the browser, said so, and sent once it is back
    context.set_offline(True)
    page.keyboard.press(" ")
    third = page.evaluate("window.motionscope.trial")
    for side_key in ("a", "b"):
        page.keyboard.press(side_key)
        for _ in range(len(page.query_selector_all("#form-left .field"))):
            page.keyboard.press("=")
            page.keyboard.press("ArrowDown")
    page.keyboard.press("Enter")
    page.wait_for_selector("#banner:not([hidden])", timeout=10000)
    assert "Cannot reach the rating server" in page.inner_text("#banner")
    assert "1 unsent rating" in page.inner_text("#banner")
    assert page.evaluate("JSON.parse(localStorage.getItem('motionscope.outbox')).length") == 1
    key = page.evaluate("JSON.parse(localStorage.getItem('motionscope.outbox'))[0].key")
    with Store(path) as store:
        assert store.submission(third["id"]) is None
    context.set_offline(False)
    t_back = time.perf_counter()
    page.wait_for_function("JSON.parse(localStorage.getItem('motionscope.outbox')).length === 0", timeout=40000)
    print(f"sent {time.perf_counter() - t_back:.1f} s after the server was reachable again")
    with Store(path) as store:
        assert store.submission(third["id"])["ratings"]["left"]["score"] == 6
        assert store.submission(third["id"])["client_key"] == key  # sent under its outbox key
    page.wait_for_selector("#conn:text-is('connected')", timeout=10000)
    assert page.is_hidden("#banner")
    assert not [e for e in errors if "ERR_INTERNET_DISCONNECTED" not in e], errors


def _first_labels(path, multi: bool) -> dict[str, list[str]]:
    with Store(path) as store:
        rubric = store.study().rubric
    return {d.key: list(d.label_keys) for d in rubric.applicable(multi)}


def test_under_the_real_csp_the_page_draws_and_refuses_bad_links(browser_page):
    path, tokens, url, context, page, errors = browser_page
    page.goto(f"{url}/#t={tokens['ann']}")
    page.wait_for_selector("#main:not([hidden])", timeout=30000)
    page.wait_for_selector("#prompt:text('prompt')", timeout=30000)
    page.wait_for_timeout(300)
    for side in ("left", "right"):
        assert_figure_drawn(canvas_pixels(page, side))
    assert not errors, errors  # no CSP violation, no shader error
    page = context.new_page()
    page.goto(f"{url}/#t=forged-token")
    page.wait_for_selector("#signin:not([hidden])")
    assert "not valid" in page.inner_text("#signin-text")
    with Store(path) as store:
        store.revoke_invites(store.study().id, "bob")
    page.evaluate("localStorage.removeItem('motionscope.token')")
    page.reload()
    page.wait_for_selector("#signin:not([hidden])")
    assert "personal link" in page.inner_text("#signin")
    page.goto(f"{url}/?revoked#t={tokens['bob']}")
    page.wait_for_selector("#signin-text:text('not valid')", timeout=20000)
    assert page.is_hidden("#main")


test_under_the_real_csp_the_page_draws_and_refuses_bad_links.real_csp = True


def test_a_rating_the_store_could_not_take_is_kept_and_sent_again(browser_page, monkeypatch):
    """The server is reachable but answers 503 (here: another program holds the store's write
    lock for longer than a rating waits): the page keeps the rating, says so, and sends it
    again by itself; it is stored once, under the key it was first sent with."""
    from motionscope.viewer.web import service as web_service

    monkeypatch.setattr(web_service, "WRITE_LOCK_WAIT_S", 0.3)
    path, tokens, url, context, page, errors = browser_page
    page.goto(f"{url}/#t={tokens['ann']}")
    wait_for_item(page, 0)
    page.keyboard.press(" ")  # paused: software WebGL drawing slows every step
    trial = page.evaluate("window.motionscope.trial")
    for side_key in ("a", "b")[: len(trial["sides"])]:
        page.keyboard.press(side_key)
        for _ in range(len(page.query_selector_all(f"#form-{'left' if side_key == 'a' else 'right'} .field"))):
            page.keyboard.press("=")
            page.keyboard.press("ArrowDown")
    other = sqlite3.connect(str(path), isolation_level=None)
    other.execute("BEGIN IMMEDIATE")  # the desktop screen in the middle of a long write, say
    try:
        page.keyboard.press("Enter")
        page.wait_for_selector("#banner:not([hidden])", timeout=10000)
        banner = page.inner_text("#banner")
        assert "could not store your rating just now" in banner and "1 unsent rating" in banner, banner
        assert page.evaluate("JSON.parse(localStorage.getItem('motionscope.outbox')).length") == 1
        key = page.evaluate("JSON.parse(localStorage.getItem('motionscope.outbox'))[0].key")
    finally:
        other.execute("ROLLBACK")
        other.close()
    page.wait_for_function("JSON.parse(localStorage.getItem('motionscope.outbox')).length === 0", timeout=40000)
    with Store(path) as store:
        sub = store.submission(trial["id"])
        assert sub["revision"] == 1 and sub["client_key"] == key
        assert store.db.execute("SELECT count(*) FROM submissions").fetchone()[0] == 1
    page.wait_for_selector("#conn:text-is('connected')", timeout=10000)
    assert page.is_hidden("#banner")
    assert not [e for e in errors if "503" not in e], errors


def test_a_link_for_another_rater_asks_before_switching(browser_page):
    """Opening bob's link in a browser signed in as ann asks first; staying keeps ann in every
    tab, switching signs this browser in as bob, and a tab still open as ann is told."""
    path, tokens, url, context, page, errors = browser_page
    token_now = "localStorage.getItem('motionscope.token')"
    page.goto(f"{url}/#t={tokens['ann']}")
    wait_for_item(page, 0)
    page.keyboard.press(" ")
    second = context.new_page()
    second.goto(f"{url}/#t={tokens['bob']}")
    second.wait_for_selector("#switch:not([hidden])", timeout=30000)
    text = second.inner_text("#switch")
    assert "This link signs in as bob" in text and "signed in as ann" in text, text
    assert second.evaluate("location.hash") == ""
    assert second.evaluate(token_now) == tokens["ann"]  # nothing switched while it asks
    assert second.is_hidden("#main")
    second.click("#switch-stay")
    second.wait_for_selector("#rater:text-is('signed in as ann')", timeout=30000)
    assert second.evaluate(token_now) == tokens["ann"]
    second.close()
    third = context.new_page()
    third.goto(f"{url}/#t={tokens['bob']}")
    third.wait_for_selector("#switch:not([hidden])", timeout=30000)
    third.click("#switch-to")
    third.wait_for_selector("#rater:text-is('signed in as bob')", timeout=30000)
    assert third.evaluate(token_now) == tokens["bob"]
    page.wait_for_selector("#banner:not([hidden])", timeout=10000)  # the tab still rating as ann says so
    assert "rates as ann" in page.inner_text("#banner")
    assert page.inner_text("#rater") == "signed in as ann"
    # a new link of the same rater (the organiser sent another) switches without asking
    with Store(path) as store:
        fresh = store.create_invite(store.study().id, "bob")
    third.goto(f"{url}/#t={fresh}")  # the same page: only its #fragment changes
    third.wait_for_function(f"location.hash === '' && {token_now} === '{fresh}'", timeout=30000)
    third.wait_for_selector("#rater:text-is('signed in as bob')", timeout=30000)
    assert third.is_hidden("#switch")
    # a link that is not valid leaves the sign-in this browser keeps alone
    third.goto(f"{url}/#t=forged-token-0123456789")
    third.wait_for_selector("#signin:not([hidden])", timeout=30000)
    assert "not valid" in third.inner_text("#signin-text")
    assert third.evaluate(token_now) == fresh
    assert not errors, errors


def _rgb(css: str) -> tuple[float, ...]:
    return tuple(float(v) for v in css[css.index("(") + 1 : css.index(")")].split(",")[:3])


def _contrast(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    """WCAG 2 contrast ratio of two sRGB colours (0-255)."""

    def lum(c):
        lin = [(v / 255) / 12.92 if v / 255 <= 0.03928 else ((v / 255 + 0.055) / 1.055) ** 2.4 for v in c]
        return 0.2126 * lin[0] + 0.7152 * lin[1] + 0.0722 * lin[2]

    hi, lo = sorted((lum(a), lum(b)), reverse=True)
    return (hi + 0.05) / (lo + 0.05)


def test_the_submit_label_stays_readable_under_the_mouse(browser_page):
    path, tokens, url, context, page, errors = browser_page
    page.goto(f"{url}/#t={tokens['ann']}")
    wait_for_item(page, 0)
    page.keyboard.press(" ")
    style = "(() => { const s = getComputedStyle(document.getElementById('submit')); return [s.color, s.backgroundColor]; })()"
    for state in ("incomplete", "complete"):
        if state == "complete":
            for side_key, side in (("a", "left"), ("b", "right")):
                page.keyboard.press(side_key)
                for _ in range(len(page.query_selector_all(f"#form-{side} .field"))):
                    page.keyboard.press("=")
                    page.keyboard.press("ArrowDown")
            assert "ready" in page.get_attribute("#submit", "class")
        page.mouse.move(0, 0)
        away = page.evaluate(style)
        page.hover("#submit")
        page.wait_for_timeout(100)
        over = page.evaluate(style)
        for colour, background in (away, over):
            assert _contrast(_rgb(colour), _rgb(background)) >= 4.5, (state, away, over)
