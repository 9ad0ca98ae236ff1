"""The web rating server's API: sign-in, isolation between raters, validation, commits,
path traversal, blindness and logs (Starlette's in-process client; one test over real HTTP)."""

from __future__ import annotations

import http.client
import json
import logging
import warnings

import numpy as np
import pytest

pytest.importorskip("httpx")
with warnings.catch_warnings():  # newer Starlette suggests httpx2 for its test client; httpx works
    warnings.simplefilter("ignore")
    from starlette.testclient import TestClient  # noqa: E402

from motionscope.cli import main  # noqa: E402
from motionscope.engine.rating.store import Store  # noqa: E402
from motionscope.viewer.web import motion_codec  # noqa: E402
from motionscope.viewer.web.server import BackgroundServer, create_app  # noqa: E402
from web_fixtures import make_store, secrets_of  # noqa: E402

COMPLETE = {
    True: {"correct": "all_correct", "order": "yes", "transition": "seamless", "physical": "good"},
    False: {"correct": "all_correct", "physical": "good"},
}


@pytest.fixture()
def web(tmp_path):
    path, tokens = make_store(tmp_path / "study.db", frames=60)
    with TestClient(create_app(path), raise_server_exceptions=True) as client:
        yield path, tokens, client


def auth(token: str) -> dict:
    return {"Authorization": f"Bearer {token}"}


def submissions(path) -> int:
    with Store(path) as store:
        return store.db.execute("SELECT count(*) FROM submissions").fetchone()[0]


def valid_body(trial: dict, score: int = 7) -> dict:
    return {
        "ratings": {s: {"labels": dict(COMPLETE[trial["multi_action"]]), "score": score} for s in trial["sides"]},
        "preference": "left" if len(trial["sides"]) == 2 else None,
        "time_spent_s": 12.5,
    }


def first_trial(client, token) -> dict:
    session = client.get("/api/session", headers=auth(token)).json()
    return client.get(f"/api/trials/{session['resume']}", headers=auth(token)).json()


# ---------------------------------------------------------------------------- sign-in
API_GETS = ["/api/session", "/api/shaders", "/api/primitives", "/api/trials/1", "/api/trials/1/motion/left"]


@pytest.mark.parametrize(
    "headers",
    [
        {},
        {"Authorization": "Bearer "},
        {"Authorization": "Basic YW5uOng="},
        {"Authorization": "Bearer forged-token-1234567890abcdefghijklmnopqrs"},
    ],
    ids=["missing", "empty", "wrong-scheme", "forged"],
)
def test_every_api_request_needs_a_valid_token(web, headers):
    path, tokens, client = web
    for url in API_GETS:
        r = client.get(url, headers=headers)
        assert r.status_code == 401, url
        assert "sign" in r.json()["error"]
    r = client.post(
        "/api/trials/1/rating", headers=headers, json=valid_body({"multi_action": True, "sides": ["left", "right"]})
    )
    assert r.status_code == 401
    assert submissions(path) == 0


def test_revoked_token_is_refused_at_once(web, capsys):
    path, tokens, client = web
    trial = first_trial(client, tokens["ann"])
    assert main(["study", "revoke", str(path), "--rater", "ann"]) == 0
    assert "revoked 1 link" in capsys.readouterr().out
    assert client.get("/api/session", headers=auth(tokens["ann"])).status_code == 401
    r = client.post(f"/api/trials/{trial['id']}/rating", headers=auth(tokens["ann"]), json=valid_body(trial))
    assert r.status_code == 401
    assert submissions(path) == 0
    assert client.get("/api/session", headers=auth(tokens["bob"])).status_code == 200  # others unaffected


def test_invite_prints_a_link_that_signs_in(web, capsys):
    path, tokens, client = web
    assert main(["study", "invite", str(path), "--rater", "bob", "--url", "http://127.0.0.1:9999/"]) == 0
    link = capsys.readouterr().out.strip()
    assert link.startswith("http://127.0.0.1:9999/#t=")
    token = link.split("#t=", 1)[1]
    assert len(token) >= 43  # token_urlsafe(32): 256 bits
    assert client.get("/api/session", headers=auth(token)).json()["rater"] == "bob"
    with Store(path) as store:  # only a hash is kept
        assert (
            store.db.execute("SELECT count(*) FROM invites WHERE token_sha256 LIKE ?", (f"%{token}%",)).fetchone()[0]
            == 0
        )
    assert main(["study", "invite", str(path), "--rater", "nobody"]) == 2
    assert "no rater 'nobody'" in capsys.readouterr().err
    assert main(["study", "invite", str(path), "--rater", "bob", "--url", "ftp://x"]) == 2


# ---------------------------------------------------------------------------- isolation
def test_another_raters_trial_is_refused_with_nothing_stored(web):
    path, tokens, client = web
    bobs = first_trial(client, tokens["bob"])
    for url in (f"/api/trials/{bobs['id']}", f"/api/trials/{bobs['id']}/motion/left"):
        r = client.get(url, headers=auth(tokens["ann"]))
        assert r.status_code == 403 and "not one of your trials" in r.json()["error"]
    r = client.post(f"/api/trials/{bobs['id']}/rating", headers=auth(tokens["ann"]), json=valid_body(bobs))
    assert r.status_code == 403
    assert client.get("/api/trials/99999", headers=auth(tokens["ann"])).status_code == 404
    assert submissions(path) == 0


def test_a_rater_never_sees_anyone_elses_rating(web):
    path, tokens, client = web
    bobs = first_trial(client, tokens["bob"])
    assert (
        client.post(
            f"/api/trials/{bobs['id']}/rating", headers=auth(tokens["bob"]), json=valid_body(bobs, 9)
        ).status_code
        == 200
    )
    session = client.get("/api/session", headers=auth(tokens["ann"])).json()
    assert session["done"] == 0 and session["rater"] == "ann"
    for t in session["trials"]:
        trial = client.get(f"/api/trials/{t['id']}", headers=auth(tokens["ann"])).json()
        assert trial["previous"] is None
    text = json.dumps(session)
    assert "bob" not in text


# ---------------------------------------------------------------------------- validation
def bad_bodies(trial):
    good = valid_body(trial)
    side = trial["sides"][0]

    def edit(fn):
        b = json.loads(json.dumps(good))
        fn(b)
        return b

    return {
        "score 0": edit(lambda b: b["ratings"][side].update(score=0)),
        "score 11": edit(lambda b: b["ratings"][side].update(score=11)),
        "score 7.5": edit(lambda b: b["ratings"][side].update(score=7.5)),
        "score '7'": edit(lambda b: b["ratings"][side].update(score="7")),
        "score true": edit(lambda b: b["ratings"][side].update(score=True)),
        "no score": edit(lambda b: b["ratings"][side].pop("score")),
        "unknown label": edit(lambda b: b["ratings"][side]["labels"].update(correct="mostly")),
        "unknown dimension": edit(lambda b: b["ratings"][side]["labels"].update(style="nice")),
        "missing dimension": edit(lambda b: b["ratings"][side]["labels"].pop("physical")),
        "missing side": edit(lambda b: b["ratings"].pop(trial["sides"][-1])),
        "unknown side": edit(lambda b: b["ratings"].update(middle=b["ratings"][side])),
        "unknown field": edit(lambda b: b.update(method="methodalpha7")),
        "no ratings": edit(lambda b: b.pop("ratings")),
        "bad preference": edit(lambda b: b.update(preference="A")),
        "negative time": edit(lambda b: b.update(time_spent_s=-1)),
    }


def test_invalid_ratings_are_refused_with_a_reason_and_nothing_stored(web):
    path, tokens, client = web
    trial = first_trial(client, tokens["ann"])
    assert len(trial["sides"]) == 2
    url = f"/api/trials/{trial['id']}/rating"
    for what, body in bad_bodies(trial).items():
        r = client.post(url, headers=auth(tokens["ann"]), json=body)
        assert r.status_code == 422, (what, r.text)
        assert r.json()["error"], what
    expectations = {
        b"{not json": 400,
        b"": 400,
        b"[1, 2]": 400,
        b'"text"': 400,
        b"\xff\xfe": 400,
        b'{"ratings": {"left": {"labels": {}, "score": NaN}}}': 400,
        b"{" + b" " * (70 * 1024) + b"}": 413,
    }
    for raw, status in expectations.items():
        r = client.post(url, headers={**auth(tokens["ann"]), "Content-Type": "application/json"}, content=raw)
        assert r.status_code == status, (raw[:30], r.text)
    assert submissions(path) == 0


def test_valid_rating_is_committed_before_the_response(web):
    path, tokens, client = web
    trial = first_trial(client, tokens["ann"])
    r = client.post(f"/api/trials/{trial['id']}/rating", headers=auth(tokens["ann"]), json=valid_body(trial, 8))
    assert r.status_code == 200 and r.json()["revision"] == 1 and r.json()["done"] == 1
    with Store(path) as store:  # a fresh connection sees it: committed, not buffered
        sub = store.submission(trial["id"])
        assert sub["client"] == "web" and sub["preference"] == "left" and sub["time_spent_s"] == 12.5
        assert {s: v["score"] for s, v in sub["ratings"].items()} == {"left": 8, "right": 8}
        assert store.assignment(trial["id"]).rater == "ann"
    # resume moves on; re-submitting is a new revision, and the rater sees their own rating
    session = client.get("/api/session", headers=auth(tokens["ann"])).json()
    assert session["resume"] != trial["id"] and session["done"] == 1
    again = client.post(f"/api/trials/{trial['id']}/rating", headers=auth(tokens["ann"]), json=valid_body(trial, 4))
    assert again.json()["revision"] == 2
    mine = client.get(f"/api/trials/{trial['id']}", headers=auth(tokens["ann"])).json()
    assert mine["previous"]["revision"] == 2 and mine["previous"]["ratings"]["left"]["score"] == 4


# ---------------------------------------------------------------------------- blind, binary motions
def test_nothing_a_rater_receives_names_a_method_a_path_or_another_rater(web):
    path, tokens, client = web
    leaks = secrets_of(path) + ["bob"]
    bodies = []
    from motionscope.viewer.web.server import STATIC_FILES

    for url in ["/", *(f"/static/{name}" for name in STATIC_FILES), "/api/session", "/api/shaders", "/api/primitives"]:
        r = client.get(url, headers=auth(tokens["ann"]))
        assert r.status_code == 200, url
        bodies.append(r.content)
    session = client.get("/api/session", headers=auth(tokens["ann"])).json()
    for t in session["trials"]:
        trial = client.get(f"/api/trials/{t['id']}", headers=auth(tokens["ann"]))
        bodies.append(trial.content)
        bodies.append(client.get(f"/api/trials/{t['id']}/cameras?aspect=1.5", headers=auth(tokens["ann"])).content)
        for side in t["sides"]:
            motion = client.get(f"/api/trials/{t['id']}/motion/{side}", headers=auth(tokens["ann"]))
            assert motion.headers["content-type"] == "application/octet-stream"
            bodies.append(motion.content)
        bodies.append(
            client.post(f"/api/trials/{t['id']}/rating", headers=auth(tokens["ann"]), json={"ratings": {}}).content
        )  # error bodies too
    for body in bodies:
        text = body.decode("latin-1")
        for secret in leaks:
            assert secret not in text
    trial_keys = set(client.get(f"/api/trials/{session['resume']}", headers=auth(tokens["ann"])).json())
    assert trial_keys == {"id", "position", "total", "prompt", "actions", "multi_action", "sides", "previous"}


def test_motion_arrives_binary_and_matches_the_stored_joints(web):
    path, tokens, client = web
    trial = first_trial(client, tokens["ann"])
    data = client.get(f"/api/trials/{trial['id']}/motion/right", headers=auth(tokens["ann"])).content
    decoded = motion_codec.decode(data)
    with Store(path) as store:
        stored = store.sequence_motion(store.assignment(trial["id"]).right_sequence_id)
    assert decoded.joints.shape == (60, 22, 3) and decoded.skin is None  # a joint motion: its skeleton
    step = (stored.joints.max(axis=(0, 1)) - stored.joints.min(axis=(0, 1))) / 65534
    assert np.all(np.abs(decoded.joints - stored.joints) <= step / 2 + 1e-6)
    assert len(data) == motion_codec.HEADER_SIZE + 8 * 21 + 4 * 22 + 6 * 60 * 22
    plain = client.get(
        f"/api/trials/{trial['id']}/motion/right", headers=auth(tokens["ann"]) | {"Accept-Encoding": "identity"}
    )
    assert "content-encoding" not in plain.headers and plain.content == data  # unpacked for a client without gzip


# ---------------------------------------------------------------------------- traversal, headers, logs
def test_path_traversal_over_real_http_finds_nothing(tmp_path, caplog):
    path, tokens = make_store(tmp_path / "study.db", frames=30)
    attempts = [
        "/static/../server.py",
        "/static/..%2Fserver.py",
        "/static/%2e%2e%2fserver.py",
        "/static/..%5cserver.py",
        "/../../../etc/passwd",
        "/static/%2e%2e/%2e%2e/etc/passwd",
        "/static//etc/passwd",
        "/static/app.js%00.html",
        "/api/trials/1/motion/..%2F..%2Fstudy.db",
        "/api/trials/..%2F1",
        "/api/../study.db",
        "/study.db",
        "/static/index.html/../../server.py",
        "/api/trials/1/motion/left/../../../x",
        "/%2e%2e/%2e%2e/etc/passwd",
        "/static/%252e%252e%252fserver.py",
    ]
    caplog.set_level(logging.INFO, logger="motionscope.web")
    with BackgroundServer(create_app(path)) as url:
        host, port = url.rsplit("//", 1)[1].split(":")
        for attempt in attempts:
            conn = http.client.HTTPConnection(host, int(port), timeout=10)
            conn.putrequest("GET", attempt, skip_accept_encoding=True)
            conn.putheader("Authorization", f"Bearer {tokens['ann']}")
            conn.endheaders()
            r = conn.getresponse()
            body = r.read()
            conn.close()
            assert 400 <= r.status < 500, (attempt, r.status)
            assert b"SQLite" not in body and b"import " not in body and b"root:" not in body, attempt
        conn = http.client.HTTPConnection(host, int(port), timeout=10)
        conn.request("GET", "/api/session?t=" + tokens["bob"], headers={"Authorization": f"Bearer {tokens['ann']}"})
        r = conn.getresponse()
        r.read()
        assert r.status == 200
        for header in ("Content-Security-Policy", "X-Content-Type-Options", "Referrer-Policy"):
            assert r.getheader(header), header
        assert r.getheader("Cache-Control") == "no-store"
    logged = "\n".join(rec.getMessage() for rec in caplog.records if rec.name == "motionscope.web")
    assert "GET /api/session 200" in logged
    for token in tokens.values():
        assert token not in logged


def test_serve_refuses_a_missing_store_and_a_busy_port(tmp_path, capsys):
    assert main(["serve", str(tmp_path / "none.db")]) == 2
    assert "no such rating store" in capsys.readouterr().err
    path, _ = make_store(tmp_path / "s.db", frames=10)
    with BackgroundServer(create_app(path)) as url:
        port = url.rsplit(":", 1)[1]
        assert main(["serve", str(path), "--port", port]) == 2
        assert "cannot listen" in capsys.readouterr().err


# ---------------------------------------------------------------------------- batched commits
def test_submit_many_commits_the_valid_and_refuses_the_invalid(tmp_path):
    path, _ = make_store(tmp_path / "s.db", frames=10)
    with Store(path) as store:
        study = store.study()
        ann = store.assignments(study.id, "ann")
        good = [
            dict(
                assignment_id=a.id,
                ratings={s: {"labels": dict(COMPLETE[a.multi_action]), "score": 5} for s in a.sides},
                app_version="t",
                client="web",
                rater="ann",
            )
            for a in ann[:2]
        ]
        bad_score = dict(
            good[0], ratings={s: {"labels": dict(COMPLETE[ann[0].multi_action]), "score": 11} for s in ann[0].sides}
        )
        not_hers = dict(good[1], rater="bob")
        results = store.submit_many([good[0], bad_score, not_hers, good[1], good[0]])
    assert results[0] == 1 and results[3] == 1 and results[4] == 2  # same trial twice: revisions 1, 2
    assert "score" in str(results[1]) and "another rater" in str(results[2])
    with Store(path) as store:
        assert store.db.execute("SELECT count(*) FROM submissions").fetchone()[0] == 3
        assert store.db.execute("SELECT count(*) FROM ratings").fetchone()[0] == 3 * 2


def test_concurrent_raters_over_http_lose_nothing(tmp_path):
    import concurrent.futures

    import httpx

    raters = [f"r{i}" for i in range(12)]
    path, tokens = make_store(tmp_path / "s.db", n_items=2, frames=10, raters=raters)
    with BackgroundServer(create_app(path)) as url:

        def rate_all(rater):
            with httpx.Client(base_url=url, headers=auth(tokens[rater]), timeout=60) as c:
                session = c.get("/api/session").json()
                codes = []
                for t in session["trials"]:
                    trial = c.get(f"/api/trials/{t['id']}").json()
                    codes.append(c.post(f"/api/trials/{t['id']}/rating", json=valid_body(trial)).status_code)
                return codes

        with concurrent.futures.ThreadPoolExecutor(len(raters)) as pool:
            codes = [c for cs in pool.map(rate_all, raters) for c in cs]
    assert codes == [200] * (2 * len(raters))
    with Store(path) as store:
        rows = store.rating_rows(store.study().id)
    assert sorted({(r["rater"], r["item"]) for r in rows}) == sorted(
        (r, f"key-{i}-hidden") for r in raters for i in range(2)
    )


def test_parameter_motions_reach_the_page_as_the_body_models_joints(tmp_path, default_body):
    from motionscope.engine.motion import Motion
    from motionscope.engine.rating.study import StudyItem, StudySpec

    frames = 20

    def clip(seed):
        r = np.random.default_rng(seed)
        return Motion(
            fps=30.0,
            global_orient=np.zeros((frames, 3)),
            transl=np.tile([0.0, 0.9, 0.0], (frames, 1)),
            body_pose=r.normal(0, 0.2, (frames, 63)),
            meta={"source": "/secret/params.npz"},
        )

    spec = StudySpec("params", [StudyItem("k", "wave", ("wave",), {"m1": clip(1), "m2": clip(2)})], raters=["ann"])
    with Store(tmp_path / "p.db", create=True) as store:
        info = store.create_study(spec)
        token = store.create_invite(info.id, "ann")
        a = store.assignments(info.id, "ann")[0]
        stored = store.sequence_motion(a.left_sequence_id)
    with TestClient(create_app(tmp_path / "p.db", body_model=default_body)) as client:
        r = client.get(f"/api/trials/{a.id}/motion/left", headers=auth(token))
        assert r.headers["content-encoding"] == "gzip"
        page = motion_codec.decode(r.content)
        session = client.get("/api/session", headers=auth(token)).json()
        body_url = f"/api/body/{page.body_id.hex()}"
        assert session["body"] == body_url  # made at start-up: the page can fetch it at once
        body = client.get(body_url, headers=auth(token))
        assert body.status_code == 200 and "immutable" in body.headers["cache-control"]
        assert body.headers["etag"] == f'"{page.body_id.hex()}"'
        assert client.get("/api/body/0123456789abcdef", headers=auth(token)).status_code == 404
        assert client.get(body_url).status_code == 401
    # the body as the desktop skins it: the page's vertices, skinned with the page's
    # transforms, are the desktop's (``viewer.body.body_mesh_node``) to a fraction of a millimetre
    from motionscope.viewer.body import body_mesh_node
    from motionscope.viewer.web import body_codec

    want = body_mesh_node(default_body, stored)
    got_body = body_codec.decode(body.content)
    assert page.joints.shape == (frames, 55, 3) and page.skeleton_joints == 22
    # chained from the root and the int16 local rotations, as the page chains them
    assert np.abs(page.joints - want.joints).max() < 2e-4  # metres
    rest = got_body.shaped_vertices(page.skin.betas)
    assert np.abs(rest - want.rest_vertices).max() < 1e-5
    assert np.array_equal(got_body.faces, want.faces) and np.array_equal(got_body.skin_joints, want.skin_joints)

    def skin(transforms, ids, weights, vertices):  # linear blend skinning, as skinned_mesh.vert
        blended = np.einsum("vk,tvkcd->tvcd", weights, transforms[:, ids])
        return np.einsum("tvcd,vd->tvc", blended, np.concatenate([vertices, np.ones((len(vertices), 1))], axis=1))

    desktop = skin(want.transforms, want.skin_joints, want.skin_weights, want.rest_vertices)
    web = skin(page.skin.transforms(page.joints[:, 0]), got_body.skin_joints, got_body.skin_weights, rest)
    assert np.abs(web - desktop).max() < 5e-4  # metres


def test_a_chunked_oversized_body_is_cut_off(web):
    path, tokens, client = web
    trial = first_trial(client, tokens["ann"])

    def chunks():
        yield b'{"ratings": "'
        for _ in range(100):
            yield b"x" * 1024
        yield b'"}'

    r = client.post(
        f"/api/trials/{trial['id']}/rating",
        headers={**auth(tokens["ann"]), "Content-Type": "application/json"},
        content=chunks(),
    )
    assert r.status_code == 413
    assert submissions(path) == 0


def test_session_lists_the_same_trials_as_the_store(web):
    path, tokens, client = web
    trial = first_trial(client, tokens["bob"])
    client.post(f"/api/trials/{trial['id']}/rating", headers=auth(tokens["bob"]), json=valid_body(trial))
    session = client.get("/api/session", headers=auth(tokens["bob"])).json()
    with Store(path) as store:
        mine = store.assignments(store.study().id, "bob")
        assert store.trial_states(store.study().id, "bob") == [
            (a.id, a.left_sequence_id, a.right_sequence_id, a.revision) for a in mine
        ]
    assert session["trials"] == [
        {"id": a.id, "position": i + 1, "done": a.revision > 0, "sides": list(a.sides)} for i, a in enumerate(mine)
    ]
    assert session["resume"] == next(a.id for a in mine if a.revision == 0) and session["done"] == 1
    last = client.get(f"/api/trials/{mine[-1].id}", headers=auth(tokens["bob"])).json()
    assert (last["position"], last["total"]) == (len(mine), len(mine))


def test_each_view_gets_the_desktops_framing_of_its_own_motion(web):
    """``/api/trials/{id}/cameras``: per view and preset, ``camera.frame_camera`` of that view's
    motion alone (a motion far from the other is framed in its own view, not shrunk into a
    shared box), for the aspect the page asks for."""
    from motionscope.viewer.camera import CAMERA_CHOICES, Extent, frame_camera

    path, tokens, client = web
    trial = first_trial(client, tokens["ann"])
    got = client.get(f"/api/trials/{trial['id']}/cameras?aspect=1.6", headers=auth(tokens["ann"])).json()
    assert got["aspect"] == 1.6 and set(got) == {"aspect", *trial["sides"]}
    for side in trial["sides"]:
        page = motion_codec.decode(
            client.get(f"/api/trials/{trial['id']}/motion/{side}", headers=auth(tokens["ann"])).content
        )
        extent = Extent.of_points(page.joints, ground=page.ground_height)
        assert set(got[side]) == {"auto", *CAMERA_CHOICES}
        for preset, cam in got[side].items():
            want = frame_camera([extent], 1.6, preset)
            assert cam["preset"] == want.preset_name and cam["follow"] == want.follow
            assert np.allclose(cam["target"], want.target, atol=1e-3) and abs(cam["distance"] - want.distance) < 1e-3
    bobs = first_trial(client, tokens["bob"])
    assert client.get(f"/api/trials/{bobs['id']}/cameras", headers=auth(tokens["ann"])).status_code == 403
    for bad in ("0", "nan", "inf", "x", "11"):
        r = client.get(f"/api/trials/{trial['id']}/cameras?aspect={bad}", headers=auth(tokens["ann"]))
        assert r.status_code == 400 and "aspect" in r.json()["error"], bad
