"""The attack list of the web rating server, each break a test: poison values that must never
fail another rater's rating, loose fields that must not reach the CSV export, unhandled errors,
log injection, a reused idempotency key, and the Host header in redirects.

The concurrency test runs over real HTTP (uvicorn in a thread) so that ratings arriving together
share a group commit, as in production; the others use Starlette's in-process client.
"""

from __future__ import annotations

import csv
import json
import logging
import threading
import warnings

import pytest

httpx = pytest.importorskip("httpx")
with warnings.catch_warnings():  # newer Starlette suggests httpx2 for its test client; httpx works
    warnings.simplefilter("ignore")
    from starlette.testclient import TestClient  # noqa: E402

from motionscope.engine.rating.exchange import export_ratings, import_ratings  # noqa: E402
from motionscope.engine.rating.store import RatingError, Store  # noqa: E402
from motionscope.viewer.web import server as web_server  # noqa: E402
from motionscope.viewer.web.server import BackgroundServer, create_app  # noqa: E402
from web_fixtures import make_store  # noqa: E402

COMPLETE = {
    True: {"correct": "all_correct", "order": "yes", "transition": "seamless", "physical": "good"},
    False: {"correct": "all_correct", "physical": "good"},
}
SECURITY_HEADERS = ("x-content-type-options", "content-security-policy", "x-frame-options", "referrer-policy")


def auth(token: str) -> dict:
    return {"Authorization": f"Bearer {token}"}


def valid_body(trial: dict, score: int = 7) -> dict:
    return {
        "ratings": {s: {"labels": dict(COMPLETE[trial["multi_action"]]), "score": score} for s in trial["sides"]},
        "preference": "left" if len(trial["sides"]) == 2 else None,
        "time_spent_s": 12.5,
        "started_at": "2025-03-01T10:00:00.000Z",
    }


def valid_text(trial: dict) -> str:
    return json.dumps(valid_body(trial))


def poison_texts(trial: dict) -> dict[str, str]:
    """Request bodies (raw JSON text, as an attacker sends them) that the store must refuse
    on their own. Each broke a whole group commit before: an exception on insert, not a refusal."""
    good = valid_text(trial)
    first_side = trial["sides"][0]
    bad_label = good.replace('"physical"', '"\\ud800"', 1)
    return {
        "huge-int-time": good.replace('"time_spent_s": 12.5', '"time_spent_s": ' + "9" * 400),
        "surrogate-started-at": good.replace('"2025-03-01T10:00:00.000Z"', '"\\ud800"'),
        "surrogate-label-key": bad_label,
        "surrogate-label-value": good.replace('"good"', '"\\udfff"', 1),
        "bool-time": good.replace('"time_spent_s": 12.5', '"time_spent_s": true'),
        "1e308-time": good.replace('"time_spent_s": 12.5', '"time_spent_s": 1e308'),
        "negative-time": good.replace('"time_spent_s": 12.5', '"time_spent_s": -1'),
        "formula-started-at": good.replace('"2025-03-01T10:00:00.000Z"', '"=HYPERLINK(\\"http://x\\",\\"y\\")"'),
        "not-a-time": good.replace('"2025-03-01T10:00:00.000Z"', '"yesterday"'),
        "deep": "[" * 970 + "]" * 970,
        "deep-in-ratings": '{"ratings": ' + '{"a": ' * 300 + "1" + "}" * 300 + "}",
        "huge-score": good.replace('"score": 7', '"score": ' + "9" * 400, 1),
        "bool-score": good.replace('"score": 7', '"score": true', 1),
        "float-score": good.replace('"score": 7', '"score": 7.0', 1),
        "big-side": good.replace(f'"{first_side}"', '"' + "x" * 5000 + '"', 1),
    }


def assert_error_json(r: httpx.Response, statuses) -> dict:
    assert r.status_code in statuses, (r.status_code, r.text[:300])
    assert r.headers["content-type"].startswith("application/json"), r.headers
    for h in SECURITY_HEADERS:
        assert h in r.headers, (h, dict(r.headers))
    data = r.json()
    assert isinstance(data["error"], str) and data["error"]
    return data


def submissions(path) -> int:
    with Store(path) as store:
        return store.db.execute("SELECT count(*) FROM submissions").fetchone()[0]


@pytest.fixture()
def web(tmp_path):
    path, tokens = make_store(tmp_path / "study.db", frames=10)
    with TestClient(create_app(path), raise_server_exceptions=False) as client:
        yield path, tokens, client


def first_trial(client, token) -> dict:
    session = client.get("/api/session", headers=auth(token)).json()
    return client.get(f"/api/trials/{session['resume']}", headers=auth(token)).json()


# ---------------------------------------------------------------------------- 1. one rater cannot fail another
def test_poison_values_never_fail_another_raters_rating(tmp_path):
    """Ten raters submit at once, round after round, while an eleventh sends a poison value
    in every round: every valid rating is stored, exactly once, and every poison one is
    refused with a 4xx naming the problem."""
    raters = [f"r{i}" for i in range(10)]
    rounds = 6
    path, tokens = make_store(tmp_path / "s.db", n_items=rounds, frames=10, raters=raters + ["mallory"])
    with BackgroundServer(create_app(path)) as url:
        clients = {r: httpx.Client(base_url=url, headers=auth(tokens[r]), timeout=60) for r in tokens}
        try:
            trials = {}
            for r, c in clients.items():
                session = c.get("/api/session").json()
                trials[r] = [c.get(f"/api/trials/{t['id']}").json() for t in session["trials"]]
            poisons = list(poison_texts(trials["mallory"][0]).items())
            barrier = threading.Barrier(len(clients))
            answers: dict[tuple[str, int], httpx.Response] = {}
            refused: list[tuple[str, httpx.Response]] = []

            def rater(r: str) -> None:
                for k in range(rounds):
                    barrier.wait(timeout=60)
                    if r == "mallory":
                        for name, text in poisons[k::rounds]:  # every poison, spread over the rounds
                            resp = clients[r].post(
                                f"/api/trials/{trials[r][k]['id']}/rating",
                                content=text.encode("utf-8", "surrogatepass"),
                                headers={"Content-Type": "application/json", "Idempotency-Key": f"m-{name}"},
                            )
                            refused.append((name, resp))
                    else:
                        t = trials[r][k]
                        answers[(r, k)] = clients[r].post(
                            f"/api/trials/{t['id']}/rating",
                            json=valid_body(t, 1 + k),
                            headers={"Idempotency-Key": f"{r}-{k}"},
                        )

            threads = [threading.Thread(target=rater, args=(r,)) for r in clients]
            for t in threads:
                t.start()
            for t in threads:
                t.join(timeout=300)
        finally:
            for c in clients.values():
                c.close()
    bad = {key: (a.status_code, a.text[:200]) for key, a in answers.items() if a.status_code != 200}
    assert not bad, bad
    assert len(answers) == len(raters) * rounds
    assert len(refused) == len(poisons)
    for name, resp in refused:
        assert resp.status_code in (400, 413, 422), (name, resp.status_code, resp.text[:200])
        assert resp.json()["error"], name
    with Store(path) as store:
        rows = store.db.execute(
            "SELECT r.name, a.position, count(*), min(s.client_key) FROM submissions s"
            " JOIN assignments a ON a.id = s.assignment_id JOIN raters r ON r.id = a.rater_id"
            " GROUP BY a.id"
        ).fetchall()
        scores = dict(
            store.db.execute(
                "SELECT s.assignment_id, rt.score FROM ratings rt JOIN submissions s ON s.id = rt.submission_id"
            ).fetchall()
        )
    assert all(count == 1 for _, _, count, _ in rows), rows  # exactly once
    assert sorted((name, key) for name, _, _, key in rows) == sorted(
        (r, f"{r}-{k}") for r in raters for k in range(rounds)
    )
    assert all(scores[trials[r][k]["id"]] == 1 + k for r in raters for k in range(rounds))


def test_a_group_that_fails_as_a_whole_is_retried_rating_by_rating(tmp_path, monkeypatch):
    """Should a rating get past validation and still fail its group's transaction, the others
    of the group are committed again, each on its own, and only that one is refused."""
    raters = [f"r{i}" for i in range(5)]
    path, tokens = make_store(tmp_path / "s.db", n_items=2, frames=10, raters=raters)
    real_submit = Store.submit
    groups: list[int] = []
    real_stage = Store.stage_many

    def stage(self, requests):
        groups.append(len(requests))
        return real_stage(self, requests)

    def submit(self, assignment_id, ratings, **kw):  # r3's rating breaks the transaction it is in
        if kw.get("client_key") == "r3-poison":
            self.db.execute("ROLLBACK")  # as SQLite does on a full disk or an I/O error
            raise OSError("disk I/O error")
        return real_submit(self, assignment_id, ratings, **kw)

    monkeypatch.setattr(Store, "submit", submit)
    monkeypatch.setattr(Store, "stage_many", stage)
    with BackgroundServer(create_app(path)) as url:
        clients = {r: httpx.Client(base_url=url, headers=auth(tokens[r]), timeout=60) for r in raters}
        trials = {}
        for r, c in clients.items():
            trials[r] = c.get(f"/api/trials/{c.get('/api/session').json()['resume']}").json()
        barrier = threading.Barrier(len(raters))
        answers = {}

        def send(r):
            barrier.wait(timeout=30)
            key = "r3-poison" if r == "r3" else f"{r}-ok"
            answers[r] = clients[r].post(
                f"/api/trials/{trials[r]['id']}/rating", json=valid_body(trials[r]), headers={"Idempotency-Key": key}
            )

        threads = [threading.Thread(target=send, args=(r,)) for r in raters]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=60)
        for c in clients.values():
            c.close()
    assert {r: a.status_code for r, a in answers.items()} == {r: 500 if r == "r3" else 200 for r in raters}, {
        r: a.text[:200] for r, a in answers.items()
    }
    assert "not stored" in answers["r3"].json()["error"]
    assert submissions(path) == len(raters) - 1
    assert max(groups) > 1  # they did arrive together


# ---------------------------------------------------------------------------- 3. loose fields
@pytest.mark.parametrize(
    "field,value,why",
    [
        ("time_spent_s", True, "time_spent_s"),
        ("time_spent_s", 1e308, "time_spent_s"),
        ("time_spent_s", 10**40, "time_spent_s"),
        ("time_spent_s", -0.5, "time_spent_s"),
        ("time_spent_s", "12", "time_spent_s"),
        ("started_at", '=HYPERLINK("http://evil","x")', "started_at"),
        ("started_at", "2025-13-01T00:00:00Z", "started_at"),
        ("started_at", "1 March 2025", "started_at"),
        ("started_at", "2025-03-01", "started_at"),
        ("started_at", 1740823200, "started_at"),
        ("preference", True, "preference"),
    ],
)
def test_loose_fields_are_refused_with_nothing_stored(web, field, value, why):
    path, tokens, client = web
    trial = first_trial(client, tokens["ann"])
    body = valid_body(trial) | {field: value}
    r = client.post(f"/api/trials/{trial['id']}/rating", headers=auth(tokens["ann"]), json=body)
    assert why in assert_error_json(r, (422,))["error"]
    assert submissions(path) == 0


def test_started_at_is_stored_as_a_utc_iso_time(web):
    path, tokens, client = web
    trial = first_trial(client, tokens["ann"])
    r = client.post(
        f"/api/trials/{trial['id']}/rating",
        headers=auth(tokens["ann"]),
        json=valid_body(trial) | {"started_at": "2025-03-01T11:30:00.250+01:00"},
    )
    assert r.status_code == 200, r.text
    with Store(path) as store:
        assert store.submission(trial["id"])["started_at"] == "2025-03-01T10:30:00.250+00:00"


def test_the_store_refuses_loose_fields_from_any_client(tmp_path):
    """The desktop screen and imports go through the same checks as the web server."""
    path, _ = make_store(tmp_path / "s.db", n_items=1, frames=10)
    with Store(path) as store:
        a = store.assignments(store.study().id, "ann")[0]
        ratings = {s: {"labels": dict(COMPLETE[a.multi_action]), "score": 5} for s in a.sides}
        for kwargs in (
            {"time_spent_s": True},
            {"time_spent_s": float("inf")},
            {"time_spent_s": 10**400},
            {"started_at": "=1+1"},
            {"started_at": "\ud800"},
            {"comment": "\ud800"},
            {"comment": "x" * 20000},
        ):
            with pytest.raises(RatingError):
                store.submit(a.id, ratings, app_version="t", **kwargs)
        with pytest.raises(RatingError, match="labels"):
            store.submit(a.id, {s: {"labels": {"\ud800": "good"}, "score": 5} for s in a.sides}, app_version="t")
        assert store.db.execute("SELECT count(*) FROM submissions").fetchone()[0] == 0


def test_no_exported_text_cell_starts_a_formula(tmp_path):
    """Text a study's organiser or a rater chose (study and rater names, prompts, comments)
    cannot start a spreadsheet formula in the CSV export; an import reads it back unchanged."""
    from motionscope.engine.rating.study import StudyItem, StudySpec
    from rating_fixtures import standing_joints
    from motionscope.engine.motion import Motion

    tricky = ['=HYPERLINK("http://evil","x")', "+1+1", "-2+3", "@SUM(A1)", "\tTAB", "\rCR"]
    items = [
        StudyItem(
            key=f"=k{i}",
            prompt=p,
            actions=("walk",),
            motions={
                m: Motion(fps=30.0, joints=standing_joints(frames=10, seed=i + k))
                for k, m in enumerate(("=cmd|' /C calc'!A0", "+m2"))
            },
        )
        for i, p in enumerate(tricky)
    ]
    spec = StudySpec(name="=study", items=items, raters=["@rater"], seed=1)
    out = tmp_path / "ratings.csv"
    with Store(tmp_path / "s.db", create=True) as store:
        info = store.create_study(spec)
        for a in store.assignments(info.id, "@rater"):
            store.submit(
                a.id,
                {s: {"labels": dict(COMPLETE[False]), "score": 4} for s in a.sides},
                app_version="-1.0",
                comment="=2*3",
                started_at="2025-03-01T10:00:00Z",
            )
        assert export_ratings(store, None, out) == 2 * len(tricky)
        with out.open(newline="", encoding="utf-8") as f:
            cells = [c for row in csv.reader(f) for c in row]
        for cell in cells:
            assert not cell or cell[0] not in "=+-@\t\r", cell
        assert '\'=HYPERLINK("http://evil","x")' in cells and "'=2*3" in cells
        assert "-1.0" not in cells  # app_version is text too
    with Store(tmp_path / "t.db", create=True) as again:
        again.create_study(spec)
        assert import_ratings(again, None, out) == {"added": len(tricky), "skipped": 0}
        rows = again.rating_rows(again.study().id)
        assert sorted({r["prompt"] for r in rows}) == sorted(tricky)
        assert {r["comment"] for r in rows} == {"=2*3"} and {r["app_version"] for r in rows} == {"-1.0"}


# ---------------------------------------------------------------------------- 4. every error is JSON, with the headers
def test_huge_ids_are_404s(web):
    path, tokens, client = web
    for url in (
        "/api/trials/9223372036854775808",
        "/api/trials/9223372036854775807",
        "/api/trials/0",
        "/api/trials/" + "9" * 400,
        "/api/trials/9223372036854775808/motion/left",
    ):
        assert_error_json(client.get(url, headers=auth(tokens["ann"])), (404,))
    r = client.post("/api/trials/9223372036854775808/rating", headers=auth(tokens["ann"]), json={"ratings": {}})
    assert_error_json(r, (404,))


def test_deep_nesting_and_bad_unicode_are_400s(web):
    path, tokens, client = web
    trial = first_trial(client, tokens["ann"])
    url = f"/api/trials/{trial['id']}/rating"
    for name, text in poison_texts(trial).items():
        r = client.post(
            url,
            headers=auth(tokens["ann"]) | {"Content-Type": "application/json"},
            content=text.encode("utf-8", "surrogatepass"),
        )
        assert r.status_code != 200, name
        assert_error_json(r, (400, 413, 422))
    for raw in (b"\xff\xfe{}", b'{"ratings": "\xed\xa0\x80"}', b"{" * 40000):
        assert_error_json(client.post(url, headers=auth(tokens["ann"]), content=raw), (400, 413))
    assert submissions(path) == 0


def test_an_unexpected_error_is_a_json_500_with_the_headers_and_logged(web, monkeypatch, caplog):
    path, tokens, client = web

    def broken(*args, **kwargs):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(web_server.RatingService, "session", broken)
    with caplog.at_level(logging.INFO, logger="motionscope.web"):
        r = client.get("/api/session", headers=auth(tokens["ann"]))
    data = assert_error_json(r, (500,))
    assert "a bug" not in data["error"]  # no internals to the page
    lines = [rec.getMessage() for rec in caplog.records if rec.name == "motionscope.web"]
    assert any(line.startswith("GET /api/session 500 ") for line in lines), lines
    assert any("ZeroDivisionError" in (rec.exc_text or rec.getMessage()) for rec in caplog.records), lines


def test_errors_outside_the_api_are_json_with_the_headers(web):
    path, tokens, client = web
    assert_error_json(client.get("/nothing/here"), (404,))
    assert_error_json(client.delete("/api/session", headers=auth(tokens["ann"])), (405,))
    assert_error_json(client.get("/static/../../etc/passwd"), (404,))


# ---------------------------------------------------------------------------- 5. log injection
def test_request_lines_are_logged_with_control_characters_escaped(web, caplog):
    path, tokens, client = web
    with caplog.at_level(logging.INFO, logger="motionscope.web"):
        client.get("/api/x%0a15:04:27%20POST%20/api/trials/1/rating%20200")
        client.get("/api/y%0d%1b[31mred%e2%80%a8z")
    lines = [rec.getMessage() for rec in caplog.records if rec.name == "motionscope.web"]
    assert len(lines) == 2, lines
    for line in lines:
        assert line.isprintable(), repr(line)
    assert lines[0].startswith("GET /api/x\\n15:04:27 POST /api/trials/1/rating 200 404 ")
    assert "\\x1b" in lines[1] and "\\u2028" in lines[1]


# ---------------------------------------------------------------------------- 6. idempotency keys, redirects
def test_an_idempotency_key_reused_with_another_body_is_a_409(web):
    path, tokens, client = web
    trial = first_trial(client, tokens["ann"])
    url = f"/api/trials/{trial['id']}/rating"
    headers = auth(tokens["ann"]) | {"Idempotency-Key": "entry-1"}
    first = client.post(url, headers=headers, json=valid_body(trial, 4))
    assert first.status_code == 200
    assert client.post(url, headers=headers, json=valid_body(trial, 4)).json() == first.json()  # a retry
    other = client.post(url, headers=headers, json=valid_body(trial, 9))
    assert "Idempotency-Key" in assert_error_json(other, (409,))["error"]
    with Store(path) as store:
        assert store.submission(trial["id"])["ratings"]["left"]["score"] == 4
    assert submissions(path) == 1


def test_redirects_never_echo_the_host_header(web):
    path, tokens, client = web
    evil = {"Host": "evil.example"}
    for url in ("/api/session/", "/static/app.js/", "/api/trials/1/", "/static/", "/index.html", "//evil.example/"):
        r = client.get(url, headers=evil | auth(tokens["ann"]), follow_redirects=False)
        assert "evil.example" not in r.headers.get("location", ""), (url, r.status_code, r.headers)
        assert "evil.example" not in r.text, url
        if r.status_code >= 400:
            assert_error_json(r, (r.status_code,))
