"""The web server's write path: group commits, waiting for another program's write lock
without stalling the other raters, and retries that store nothing twice (real HTTP, uvicorn
in a thread)."""

from __future__ import annotations

import concurrent.futures
import sqlite3
import threading
import time

import pytest

httpx = pytest.importorskip("httpx")

from motionscope.engine.rating.store import RatingError, Store  # noqa: E402
from motionscope.viewer.web import server as web_server  # noqa: E402
from motionscope.viewer.web import service as web_service  # noqa: E402
from motionscope.viewer.web.server import BackgroundServer, create_app  # noqa: E402
from web_fixtures import make_store  # noqa: E402

COMPLETE = {
    True: {"correct": "all_correct", "order": "yes", "transition": "seamless", "physical": "good"},
    False: {"correct": "all_correct", "physical": "good"},
}


def body(trial: dict, score: int = 6) -> dict:
    return {
        "ratings": {s: {"labels": dict(COMPLETE[trial["multi_action"]]), "score": score} for s in trial["sides"]},
        "preference": "tie" if len(trial["sides"]) == 2 else None,
        "time_spent_s": 3.0,
    }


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
    real_stage_many = Store.stage_many

    def spy(self, requests):
        batches.append(len(requests))
        return real_stage_many(self, requests)

    monkeypatch.setattr(Store, "stage_many", spy)
    with BackgroundServer(create_app(path)) as url:
        trials = first_trials(url, tokens)
        payloads = {r: body(trials[r]) for r in raters}
        payloads["r3"] = body(trials["r3"], score=11)  # refused on its own, never joining the others' group
        other = hold_write_lock(path)
        try:
            with concurrent.futures.ThreadPoolExecutor(len(raters)) as pool:
                sent = {r: pool.submit(post, url, tokens[r], trials[r]["id"], payloads[r]) for r in raters}
                # refused while the lock is still held (checked before it joins a group); the
                # others wait: not committed yet
                assert sent["r3"].result(timeout=30).status_code == 422
                time.sleep(0.5)
                assert not any(f.done() for r, f in sent.items() if r != "r3")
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
    assert max(batches) == len(raters) - 1  # the five waited together: one transaction, one disk sync
    with Store(path) as store:
        rows = store.rating_rows(store.study().id)
    assert sorted({row["rater"] for row in rows}) == [r for r in raters if r != "r3"]


def test_a_rating_refused_when_the_store_stays_locked(tmp_path, monkeypatch):
    monkeypatch.setattr(web_service, "WRITE_LOCK_WAIT_S", 0.3)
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


def test_the_server_answers_while_a_commit_waits_for_the_disk(tmp_path, monkeypatch):
    """A slow disk sync holds back only the ratings of its group: everyone else is answered,
    the ratings arriving meanwhile are committed together next, and no rating is answered
    before it is committed."""
    raters = [f"r{i}" for i in range(4)]
    path, tokens = make_store(tmp_path / "s.db", n_items=2, frames=10, raters=raters)
    disk_busy, in_commit = threading.Event(), threading.Event()
    groups: list[int] = []
    real_stage_many, real_commit = Store.stage_many, Store.commit_staged

    def stage(self, requests):
        groups.append(len(requests))
        return real_stage_many(self, requests)

    def slow_commit(self):  # the first group's sync takes as long as the test says
        if len(groups) == 1:
            in_commit.set()
            assert disk_busy.wait(30)
        return real_commit(self)

    queued: list[int] = []
    real_queue = web_server.RatingService._queue_write

    def queue(self, write, delay_s=0.0):
        queued.append(write.request["assignment_id"])
        return real_queue(self, write, delay_s)

    monkeypatch.setattr(Store, "stage_many", stage)
    monkeypatch.setattr(Store, "commit_staged", slow_commit)
    monkeypatch.setattr(web_server.RatingService, "_queue_write", queue)
    with BackgroundServer(create_app(path)) as url:
        trials = first_trials(url, tokens)
        with concurrent.futures.ThreadPoolExecutor(len(raters)) as pool:
            first = pool.submit(post, url, tokens["r0"], trials["r0"]["id"], body(trials["r0"]))
            assert in_commit.wait(30)
            later = {r: pool.submit(post, url, tokens[r], trials[r]["id"], body(trials[r])) for r in raters[1:]}
            t0 = time.perf_counter()
            with httpx.Client(base_url=url, headers={"Authorization": f"Bearer {tokens['r1']}"}, timeout=30) as c:
                for _ in range(5):
                    assert c.get("/api/session").status_code == 200
            assert time.perf_counter() - t0 < 5.0  # the loop is not waiting for the disk
            deadline = time.monotonic() + 30
            while len(queued) < len(raters) and time.monotonic() < deadline:  # all arrived, all waiting
                time.sleep(0.02)
            assert len(queued) == len(raters)
            assert not first.done() and not any(f.done() for f in later.values())  # none answered uncommitted
            assert submissions(path) == 0
            disk_busy.set()
            answers = [first.result(timeout=30)] + [f.result(timeout=30) for f in later.values()]
    assert [a.status_code for a in answers] == [200] * len(raters)
    assert groups == [1, len(raters) - 1]  # the three that came during the sync: one group after it
    assert submissions(path) == len(raters)


def test_a_failed_commit_stores_nothing_and_tells_each_rater(tmp_path, monkeypatch):
    path, tokens = make_store(tmp_path / "s.db", n_items=2, frames=10)
    real_commit = Store.commit_staged
    failures = [1]

    def failing_commit(self):  # a real COMMIT that fails (a deferred constraint), once
        if failures.pop() if failures else 0:
            self.db.execute("PRAGMA defer_foreign_keys = ON")
            self.db.execute(
                "INSERT INTO ratings (submission_id, sequence_id, side, score, labels_json)"
                " VALUES (999999, 1, 'left', 5, '{}')"
            )
        return real_commit(self)

    monkeypatch.setattr(Store, "commit_staged", failing_commit)
    with BackgroundServer(create_app(path)) as url:
        trial = first_trials(url, {"ann": tokens["ann"]})["ann"]
        r = post(url, tokens["ann"], trial["id"], body(trial))
        assert r.status_code == 503 and "not stored" in r.json()["error"]
        assert submissions(path) == 0
        again = post(url, tokens["ann"], trial["id"], body(trial))  # the connection is usable again
        assert again.status_code == 200 and again.json()["revision"] == 1
    assert submissions(path) == 1


def test_a_retry_with_the_same_key_stores_nothing_new(tmp_path):
    path, tokens = make_store(tmp_path / "s.db", n_items=2, frames=10)
    with BackgroundServer(create_app(path)) as url:
        trial = first_trials(url, {"ann": tokens["ann"]})["ann"]

        def send(key=None, score=6):
            headers = {"Authorization": f"Bearer {tokens['ann']}"} | ({"Idempotency-Key": key} if key else {})
            return httpx.post(
                f"{url}/api/trials/{trial['id']}/rating", headers=headers, json=body(trial, score), timeout=30
            )

        first = send("entry-1")
        assert first.status_code == 200 and first.json()["revision"] == 1
        retry = send("entry-1")  # its answer was lost: the page sends it again
        assert retry.status_code == 200 and retry.json() == first.json()
        assert submissions(path) == 1
        assert send("entry-2", score=3).json()["revision"] == 2  # a new rating of the same trial: a revision
        assert send().json()["revision"] == 3  # no key: every request stores
        for bad in ("x" * 129, "has space", "tab\tkey"):
            r = send(bad)
            assert r.status_code == 400 and "Idempotency-Key" in r.json()["error"], bad
    with Store(path) as store:
        assert [store.submission(trial["id"], rev)["client_key"] for rev in (1, 2, 3)] == ["entry-1", "entry-2", None]
        assert store.submission(trial["id"])["ratings"]["left"]["score"] == 6


def test_store_keys_are_per_assignment_and_a_refused_retry_stays_refused(tmp_path):
    path, _ = make_store(tmp_path / "s.db", n_items=2, frames=10)
    with Store(path) as store:
        a, b = store.assignments(store.study().id, "ann")[:2]

        def req(x, key, score=5):
            return dict(
                assignment_id=x.id,
                ratings={s: {"labels": dict(COMPLETE[x.multi_action]), "score": score} for s in x.sides},
                app_version="t",
                client="web",
                client_key=key,
            )

        # the same key twice in one batch (a retry arriving while the first waits), and on another trial
        assert store.submit_many([req(a, "k"), req(a, "k"), req(b, "k")]) == [1, 1, 1]
        assert isinstance(store.submit_many([req(a, "bad", score=0)])[0], RatingError)
        assert isinstance(store.submit_many([req(a, "bad", score=0)])[0], RatingError)
        assert store.db.execute("SELECT count(*) FROM submissions").fetchone()[0] == 2
        with pytest.raises(sqlite3.IntegrityError):  # the index holds even for a writer that skips the check
            store.db.execute(
                "INSERT INTO submissions (assignment_id, revision, time_spent_s, submitted_at, app_version,"
                " client_key) VALUES (?, 9, 0, 'now', 't', 'k')",
                (a.id,),
            )


def submissions(path) -> int:
    with Store(path) as store:
        return store.db.execute("SELECT count(*) FROM submissions").fetchone()[0]
