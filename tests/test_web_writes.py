"""The web server's write path: group commits, and waiting for another program's write lock
without stalling the other raters (real HTTP, uvicorn in a thread)."""

from __future__ import annotations

import concurrent.futures
import sqlite3
import time

import pytest

httpx = pytest.importorskip("httpx")

from motionscope.engine.rating.store import Store  # noqa: E402
from motionscope.viewer.web import server as web_server  # noqa: E402
from motionscope.viewer.web.server import BackgroundServer, create_app  # noqa: E402
from web_fixtures import make_store  # noqa: E402

COMPLETE = {True: {"correct": "all_correct", "order": "yes", "transition": "seamless", "physical": "good"},
            False: {"correct": "all_correct", "physical": "good"}}


def body(trial: dict, score: int = 6) -> dict:
    return {"ratings": {s: {"labels": dict(COMPLETE[trial["multi_action"]]), "score": score} for s in trial["sides"]},
            "preference": "tie" if len(trial["sides"]) == 2 else None, "time_spent_s": 3.0}


def first_trials(url: str, tokens: dict) -> dict:
    out = {}
    for rater, token in tokens.items():
        with httpx.Client(base_url=url, headers={"Authorization": f"Bearer {token}"}, timeout=30) as c:
            session = c.get("/api/session").json()
            out[rater] = c.get(f"/api/trials/{session['trials'][0]['id']}").json()
    return out


def post(url: str, token: str, trial_id: int, payload: dict) -> httpx.Response:
    with httpx.Client(base_url=url, headers={"Authorization": f"Bearer {token}"}, timeout=60) as c:
        return c.post(f"/api/trials/{trial_id}/rating", json=payload)


def hold_write_lock(path) -> sqlite3.Connection:
    """Another program in the middle of a write (the desktop screen, ``study invite``)."""
    other = sqlite3.connect(str(path), isolation_level=None)
    other.execute("BEGIN IMMEDIATE")
    return other


def test_ratings_wait_for_a_held_write_lock_then_commit_together(tmp_path, monkeypatch):
    raters = [f"r{i}" for i in range(6)]
    path, tokens = make_store(tmp_path / "s.db", n_items=2, frames=10, raters=raters)
    batches: list[int] = []
    real_submit_many = Store.submit_many

    def spy(self, requests):
        batches.append(len(requests))
        return real_submit_many(self, requests)

    monkeypatch.setattr(Store, "submit_many", spy)
    with BackgroundServer(create_app(path)) as url:
        trials = first_trials(url, tokens)
        payloads = {r: body(trials[r]) for r in raters}
        payloads["r3"] = body(trials["r3"], score=11)  # refused on its own, never anyone else's
        other = hold_write_lock(path)
        try:
            with concurrent.futures.ThreadPoolExecutor(len(raters)) as pool:
                sent = {r: pool.submit(post, url, tokens[r], trials[r]["id"], payloads[r]) for r in raters}
                time.sleep(0.5)
                assert not any(f.done() for f in sent.values())  # not answered: not committed yet
                # ... while the server goes on answering everyone else at once
                t0 = time.perf_counter()
                with httpx.Client(base_url=url, headers={"Authorization": f"Bearer {tokens['r0']}"}, timeout=30) as c:
                    assert c.get("/api/session").status_code == 200
                    assert c.get(f"/api/trials/{trials['r1']['id']}").status_code == 403  # checks need no lock
                assert time.perf_counter() - t0 < 5.0
                assert submissions(path) == 0
                other.execute("COMMIT")
                answers = {r: f.result(timeout=60) for r, f in sent.items()}
        finally:
            other.close()
    assert {r: a.status_code for r, a in answers.items()} == {r: 422 if r == "r3" else 200 for r in raters}
    assert "score" in answers["r3"].json()["error"]
    assert all(answers[r].json()["revision"] == 1 and answers[r].json()["done"] == 1 for r in raters if r != "r3")
    assert max(batches) == len(raters)  # the six waited together: one transaction, one disk sync
    with Store(path) as store:
        rows = store.rating_rows(store.study().id)
    assert sorted({row["rater"] for row in rows}) == [r for r in raters if r != "r3"]


def test_a_rating_refused_when_the_store_stays_locked(tmp_path, monkeypatch):
    monkeypatch.setattr(web_server, "WRITE_LOCK_WAIT_S", 0.3)
    path, tokens = make_store(tmp_path / "s.db", n_items=2, frames=10)
    with BackgroundServer(create_app(path)) as url:
        trial = first_trials(url, {"ann": tokens["ann"]})["ann"]
        other = hold_write_lock(path)
        try:
            r = post(url, tokens["ann"], trial["id"], body(trial))
        finally:
            other.execute("ROLLBACK")
            other.close()
        assert r.status_code == 503 and "not stored" in r.json()["error"]
        assert submissions(path) == 0
        again = post(url, tokens["ann"], trial["id"], body(trial))  # the lock is free: it goes through
        assert again.status_code == 200 and again.json()["revision"] == 1
    assert submissions(path) == 1


def submissions(path) -> int:
    with Store(path) as store:
        return store.db.execute("SELECT count(*) FROM submissions").fetchone()[0]
