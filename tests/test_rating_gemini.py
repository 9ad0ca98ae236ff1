"""The Gemini judge against a loopback server that speaks the API's request/response format."""

from __future__ import annotations

import base64
import json
import logging
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import numpy as np
import pytest

from motionscope.engine.motion import Motion
from motionscope.engine.rating.judges.base import JudgeError
from motionscope.engine.rating.judges.gemini import GeminiJudge
from rating_fixtures import standing_joints

KEY = "test-key-SECRET-1234"
VIDEO = b"\x00\x00\x00\x18ftypmp42 fake mp4 bytes"
CASE2 = {"correct": "partially_correct", "order": "yes", "transition": "abrupt", "physical": "minor_issues"}


def ok_response(answer, model="gemini-test") -> dict:
    text = answer if isinstance(answer, str) else json.dumps(answer)
    return {
        "candidates": [{"content": {"parts": [{"text": text}], "role": "model"}, "finishReason": "STOP", "index": 0}],
        "usageMetadata": {"promptTokenCount": 812, "candidatesTokenCount": 40, "totalTokenCount": 852},
        "modelVersion": model,
        "responseId": "abc123",
    }


def error_response(code: int, status: str, message: str, retry_delay: str | None = None) -> dict:
    err = {"code": code, "message": message, "status": status}
    if retry_delay:
        err["details"] = [{"@type": "type.googleapis.com/google.rpc.RetryInfo", "retryDelay": retry_delay}]
    return {"error": err}


class FakeGemini:
    """Replies from a script of (status, body dict or raw bytes, headers); records requests."""

    def __init__(self):
        self.script: list[tuple[int, object, dict]] = []
        self.requests: list[dict] = []
        fake = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args):
                pass

            def do_POST(self):
                body = self.rfile.read(int(self.headers["Content-Length"]))
                fake.requests.append({"path": self.path, "headers": dict(self.headers), "body": body})
                if self.headers.get("x-goog-api-key") != KEY:
                    status, payload, headers = (
                        400,
                        error_response(400, "INVALID_ARGUMENT", "API key not valid. Please pass a valid API key."),
                        {},
                    )
                else:
                    status, payload, headers = fake.script.pop(0)
                raw = payload if isinstance(payload, bytes) else json.dumps(payload).encode()
                self.send_response(status)
                self.send_header("Content-Type", "application/json; charset=UTF-8")
                self.send_header("Content-Length", str(len(raw)))
                for k, v in headers.items():
                    self.send_header(k, v)
                self.end_headers()
                self.wfile.write(raw)

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)
        self.thread.start()
        self.url = f"http://127.0.0.1:{self.server.server_port}/v1beta"

    def close(self):
        self.server.shutdown()
        self.server.server_close()


@pytest.fixture()
def fake():
    f = FakeGemini()
    yield f
    f.close()


@pytest.fixture()
def motion():
    return Motion(fps=30.0, joints=standing_joints(frames=20))


def make_judge(fake, tmp_path, **kw):
    renders = []
    sleeps = []

    def render(m):
        renders.append(m)
        return VIDEO

    judge = GeminiJudge(
        render,
        model="gemini-test",
        api_key=kw.pop("api_key", KEY),
        base_url=fake.url,
        cache_dir=tmp_path / "cache",
        sleep=sleeps.append,
        timeout_s=10,
        **kw,
    )
    return judge, renders, sleeps


def test_request_is_well_formed_and_answer_scored(fake, tmp_path, motion):
    fake.script.append((200, ok_response(CASE2 | {"rationale": "snaps to standing"}), {}))
    judge, renders, _ = make_judge(fake, tmp_path)
    a = judge.assess(
        motion, "Perform a cartwheel and then transition into a sword dance.", ["cartwheel", "sword dance"]
    )
    assert a.score == 5 and a.labels == CASE2 and a.rationale == "snaps to standing"
    assert a.judge == "gemini" and a.judge_version == "1/gemini-test" and a.rubric == "paper@1"
    (req,) = fake.requests
    assert req["path"] == "/v1beta/models/gemini-test:generateContent"
    headers = {k.lower(): v for k, v in req["headers"].items()}
    assert headers["x-goog-api-key"] == KEY and headers["content-type"] == "application/json"
    assert KEY not in req["path"]
    body = json.loads(req["body"])
    (content,) = body["contents"]
    assert content["role"] == "user"
    video, text = content["parts"]
    assert video["inlineData"]["mimeType"] == "video/mp4"
    assert base64.b64decode(video["inlineData"]["data"]) == VIDEO
    assert "cartwheel" in text["text"] and "sword dance" in text["text"]
    for label in ("all_correct", "partially_correct", "seamless", "abrupt", "minor_issues", "major_issues"):
        assert f'"{label}"' in text["text"]
    config = body["generationConfig"]
    assert config["responseMimeType"] == "application/json"
    assert config["responseSchema"]["properties"]["physical"]["enum"] == ["good", "minor_issues", "major_issues"]
    assert set(config["responseSchema"]["required"]) == {"correct", "order", "transition", "physical", "rationale"}
    assert len(renders) == 1


def test_single_action_prompt_asks_not_applicable(fake, tmp_path, motion):
    fake.script.append(
        (
            200,
            ok_response(
                {
                    "correct": "all_correct",
                    "order": "not_applicable",
                    "transition": "not_applicable",
                    "physical": "minor_issues",
                    "rationale": "",
                }
            ),
            {},
        )
    )
    judge, _, _ = make_judge(fake, tmp_path)
    a = judge.assess(motion, "a person waves", ["wave"])
    assert a.score == pytest.approx(10 * 5 / 6)
    schema = json.loads(fake.requests[0]["body"])["generationConfig"]["responseSchema"]
    assert schema["properties"]["order"]["enum"] == ["not_applicable"]


def test_rerun_is_served_from_cache(fake, tmp_path, motion):
    fake.script.append((200, ok_response(CASE2 | {"rationale": "x"}), {}))
    judge, renders, _ = make_judge(fake, tmp_path)
    first = judge.assess(motion, "p", ["a", "b"])
    again, renders2, _ = make_judge(fake, tmp_path)  # a new process would be a new judge
    second = again.assess(motion, "p", ["a", "b"])
    assert len(fake.requests) == 1 and renders2 == [] and again.api_calls == 0
    assert second.score == first.score and second.details["cached"] is True
    # a different prompt, model or motion is a different key
    fake.script.append((200, ok_response(CASE2 | {"rationale": "y"}), {}))
    other = Motion(fps=30.0, joints=standing_joints(frames=20) + np.float32(0.01))
    again.assess(other, "p", ["a", "b"])
    assert len(fake.requests) == 2


def test_429_honours_retry_after_and_retry_info(fake, tmp_path, motion):
    fake.script += [
        (
            429,
            error_response(429, "RESOURCE_EXHAUSTED", "Resource has been exhausted (e.g. check quota)."),
            {"Retry-After": "7"},
        ),
        (429, error_response(429, "RESOURCE_EXHAUSTED", "Quota exceeded", retry_delay="13s"), {}),
        (200, ok_response(CASE2 | {"rationale": ""}), {}),
    ]
    judge, _, sleeps = make_judge(fake, tmp_path, backoff_s=1.0)
    assert judge.assess(motion, "p", ["a", "b"]).score == 5
    assert sleeps == [7.0, 13.0] and len(fake.requests) == 3


def test_5xx_backs_off_exponentially_then_gives_up(fake, tmp_path, motion):
    fake.script += [
        (500, error_response(500, "INTERNAL", "An internal error has occurred."), {}),
        (503, error_response(503, "UNAVAILABLE", "The model is overloaded."), {}),
        (200, ok_response(CASE2 | {"rationale": ""}), {}),
    ]
    judge, _, sleeps = make_judge(fake, tmp_path, backoff_s=0.5)
    judge.assess(motion, "p", ["a", "b"])
    assert sleeps == [0.5, 1.0]
    fake.script += [(503, error_response(503, "UNAVAILABLE", "The model is overloaded."), {})] * 3
    judge2, _, sleeps2 = make_judge(fake, tmp_path / "other", max_retries=2, backoff_s=0.5)
    with pytest.raises(JudgeError, match="HTTP 503 UNAVAILABLE: The model is overloaded"):
        judge2.assess(Motion(fps=30.0, joints=standing_joints(frames=21)), "p", ["a", "b"])
    assert sleeps2 == [0.5, 1.0]


def test_client_error_fails_at_once_with_api_message(fake, tmp_path, motion):
    fake.script.append((400, error_response(400, "INVALID_ARGUMENT", "Request payload size exceeds the limit"), {}))
    judge, _, sleeps = make_judge(fake, tmp_path)
    with pytest.raises(JudgeError, match="INVALID_ARGUMENT: Request payload size exceeds"):
        judge.assess(motion, "p", ["a"])
    assert sleeps == [] and len(fake.requests) == 1


def test_malformed_json_answer_is_asked_again_then_fails(fake, tmp_path, motion):
    fake.script += [
        (200, ok_response('{"correct": "all_correct", "order": '), {}),
        (200, ok_response("```json\n" + json.dumps(CASE2 | {"rationale": ""}) + "\n```"), {}),
    ]
    judge, _, _ = make_judge(fake, tmp_path)
    assert judge.assess(motion, "p", ["a", "b"]).score == 5  # second answer, fenced, parses
    fake.script += [(200, ok_response("not json at all"), {})] * 2
    judge2, _, _ = make_judge(fake, tmp_path / "c2")
    with pytest.raises(JudgeError, match="answer is not valid JSON"):
        judge2.assess(motion, "p", ["a", "b"])
    assert list((tmp_path / "c2").glob("*.json")) == []  # failures are not cached


def test_unknown_label_and_missing_candidates(fake, tmp_path, motion):
    bad = CASE2 | {"physical": "excellent", "rationale": ""}
    fake.script += [(200, ok_response(bad), {})] * 2
    judge, _, _ = make_judge(fake, tmp_path)
    with pytest.raises(JudgeError, match="dimension 'physical': unknown label 'excellent'"):
        judge.assess(motion, "p", ["a", "b"])
    blocked = {"promptFeedback": {"blockReason": "SAFETY"}, "modelVersion": "gemini-test"}
    fake.script += [(200, blocked, {})] * 2
    with pytest.raises(JudgeError, match=r"no candidates \(prompt blocked: SAFETY\)"):
        judge.assess(motion, "p", ["a", "b"])
    fake.script += [(200, {"candidates": [{"finishReason": "MAX_TOKENS", "content": {"parts": []}}]}, {})] * 2
    with pytest.raises(JudgeError, match="no text part.*MAX_TOKENS"):
        judge.assess(motion, "p", ["a", "b"])
    fake.script += [(200, b"<html>proxy error</html>", {})]
    with pytest.raises(JudgeError, match="response body is not JSON"):
        judge.assess(motion, "p", ["a", "b"])


def test_api_key_from_environment_and_never_logged(fake, tmp_path, motion, monkeypatch, caplog):
    caplog.set_level(logging.DEBUG)
    monkeypatch.delenv("GEMINI_API_KEY", raising=False)
    judge, renders, _ = make_judge(fake, tmp_path, api_key=None)
    with pytest.raises(JudgeError, match="set the GEMINI_API_KEY environment variable"):
        judge.assess(motion, "p", ["a"])
    assert renders == []  # failed before rendering
    monkeypatch.setenv("GEMINI_API_KEY", KEY)
    fake.script += [
        (429, error_response(429, "RESOURCE_EXHAUSTED", "slow down"), {}),
        (200, ok_response({"correct": "all_correct", "physical": "good", "rationale": ""}), {}),
    ]
    assert judge.assess(motion, "p", ["a"]).score == 10
    assert caplog.records and all(KEY not in r.getMessage() for r in caplog.records)
    monkeypatch.setenv("GEMINI_API_KEY", "wrong-key")
    with pytest.raises(JudgeError) as info:
        GeminiJudge(lambda m: VIDEO, model="gemini-test", base_url=fake.url, sleep=lambda s: None).assess(
            motion, "q", ["a"]
        )
    assert "API key not valid" in str(info.value) and "wrong-key" not in str(info.value)


def test_unreachable_server_is_retried_then_reported(tmp_path, motion):
    judge = GeminiJudge(
        lambda m: VIDEO,
        model="m",
        api_key=KEY,
        base_url="http://127.0.0.1:9/v1beta",
        max_retries=2,
        sleep=lambda s: None,
        timeout_s=2,
    )
    with pytest.raises(JudgeError, match="cannot reach http://127.0.0.1:9"):
        judge.assess(motion, "p", ["a"])
    assert judge.api_calls == 3


def test_cli_judge_gemini_renders_real_video_and_reruns_free(fake, tmp_path, monkeypatch, capsys):
    from motionscope.cli import main
    from motionscope.engine.rating.store import Store
    from rating_fixtures import small_spec

    store = tmp_path / "g.db"
    with Store(store, create=True) as s:
        s.create_study(small_spec(n_items=1, methods=("a", "b"), raters=("r",)))
    answer = {
        "correct": "all_correct",
        "order": "not_applicable",
        "transition": "not_applicable",
        "physical": "minor_issues",
        "rationale": "slight sway",
    }
    fake.script += [(200, ok_response(answer), {})] * 2
    monkeypatch.setenv("GEMINI_API_KEY", KEY)
    argv = [
        "judge",
        str(store),
        "--judge",
        "gemini",
        "--base-url",
        fake.url,
        "--model",
        "gemini-test",
        "--cache",
        str(tmp_path / "cache"),
        "--video-size",
        "160x120",
        "--json",
    ]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert json.loads(out.splitlines()[-1])["assessed"] == 2 and KEY not in out + err
    video = base64.b64decode(json.loads(fake.requests[0]["body"])["contents"][0]["parts"][0]["inlineData"]["data"])
    assert video[4:8] == b"ftyp" and len(video) > 1000  # a real MP4 from the headless renderer
    assert main(argv + ["--force"]) == 0  # rerun: all from the cache
    assert len(fake.requests) == 2
    with Store(store) as s:
        rows = s.assessments(s.study().id, "gemini")
    assert [r["score"] for r in rows] == [pytest.approx(10 * 5 / 6)] * 2
    assert rows[0]["judge_version"] == "1/gemini-test" and rows[0]["rationale"] == "slight sway"
