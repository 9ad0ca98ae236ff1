"""The Gemini judge: the motion rendered to video, sent with a prompt that states the rubric to
the Gemini API's ``generateContent`` REST endpoint, the JSON answer validated and scored.

Wire format (Google AI Gemini API, ``v1beta``)::

    POST {base_url}/models/{model}:generateContent
    x-goog-api-key: <GEMINI_API_KEY>          (a header, so the key is never in a URL or log)
    {"contents": [{"role": "user", "parts": [
         {"inlineData": {"mimeType": "video/mp4", "data": "<base64>"}},
         {"text": "<the rubric prompt>"}]}],
     "generationConfig": {"responseMimeType": "application/json", "responseSchema": {...},
                          "temperature": 0}}

The answer is ``candidates[0].content.parts[0].text``, a JSON object with one label per
rubric dimension and a ``rationale``. Errors come back as ``{"error": {"code": 429,
"message": ..., "status": "RESOURCE_EXHAUSTED", "details": [...]}}``; 429 and 5xx (and
connection failures) are retried with exponential backoff, waiting at least what the
``Retry-After`` header or a ``google.rpc.RetryInfo`` detail asks. Other errors fail at once
with the API's message. An answer that is not valid JSON, or whose labels the rubric does
not know, is asked for once more, then fails naming the problem.

The engine does not draw: ``render`` is a callable ``Motion -> bytes`` (an MP4) passed in
by the caller (the CLI uses ``motionscope render``). Answers are cached on disk, keyed by
the motion's content hash, the full prompt text, the rubric's ``name@version`` and the model,
so re-running a study costs no API calls.
"""

from __future__ import annotations

import base64
import email.utils
import hashlib
import json
import logging
import os
import re
import socket
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any, Callable, Sequence, TYPE_CHECKING

from motionscope.engine.motion import Motion
from motionscope.engine.rating.judges.base import Assessment, Judge, JudgeError, is_multi_action, motion_content_hash
from motionscope.engine.rating.judges.registry import JudgeEntry
from motionscope.engine.rating.rubric import NOT_APPLICABLE, Rubric, RubricError

if TYPE_CHECKING:
    from motionscope.engine.rating.judges.registry import JudgeContext

log = logging.getLogger("motionscope.rating.gemini")

DEFAULT_BASE_URL = "https://generativelanguage.googleapis.com/v1beta"
DEFAULT_MODEL = "gemini-2.5-flash"
API_KEY_ENV = "GEMINI_API_KEY"
MAX_INLINE_BYTES = 20 * 1024 * 1024  # the API's limit for a whole request with inline data
PROMPT_VERSION = "1"
RETRY_STATUS = (429, 500, 502, 503, 504)


class GeminiJudge(Judge):
    name = "gemini"

    def __init__(
        self,
        render: Callable[[Motion], bytes],
        rubric: Rubric | None = None,
        model: str = DEFAULT_MODEL,
        api_key: str | None = None,
        base_url: str = DEFAULT_BASE_URL,
        cache_dir: str | Path | None = None,
        max_retries: int = 5,
        backoff_s: float = 2.0,
        max_backoff_s: float = 60.0,
        timeout_s: float = 180.0,
        answer_retries: int = 1,
        sleep: Callable[[float], None] = time.sleep,
        video_mime_type: str = "video/mp4",
    ):
        super().__init__(rubric)
        self.render = render
        self.model = model
        self._api_key = api_key
        self.base_url = base_url.rstrip("/")
        self.cache_dir = Path(cache_dir) if cache_dir else None
        self.max_retries = max_retries
        self.backoff_s = backoff_s
        self.max_backoff_s = max_backoff_s
        self.timeout_s = timeout_s
        self.answer_retries = answer_retries
        self.sleep = sleep
        self.video_mime_type = video_mime_type
        self.version = f"{PROMPT_VERSION}/{model}"
        self.api_calls = 0  #: requests actually sent (cache hits send none)

    # ------------------------------------------------------------------ prompt
    def build_prompt(self, prompt: str, actions: Sequence[str]) -> str:
        multi = is_multi_action(actions)
        lines = [
            "You are an expert evaluator of 3D human motion. The video shows a motion generated for this text prompt:",
            f'"{prompt}"',
            f"The prompt asks for {len(actions)} action(s), in this order: "
            + ", then ".join(a.replace("_", " ") for a in actions)
            + ".",
            "",
            "Assess the motion on each dimension of the rubric below and answer with one JSON object whose keys "
            'are the dimension keys and whose values are label keys, plus a short "rationale" string.',
        ]
        for d in self.rubric.dimensions:
            applies = d.applies(multi)
            lines.append("")
            lines.append(
                f'- "{d.key}": {d.question}'
                + ("" if applies else f' This prompt has a single action, so answer "{NOT_APPLICABLE}".')
            )
            if applies:
                for lab in d.labels:
                    lines.append(f'    "{lab.key}" ({lab.points:g} points): {lab.text}')
        lines += ["", "Judge only what is visible. Answer with the JSON object only."]
        return "\n".join(lines)

    def response_schema(self, multi: bool) -> dict[str, Any]:
        props: dict[str, Any] = {}
        for d in self.rubric.dimensions:
            props[d.key] = {"type": "STRING", "enum": list(d.label_keys) if d.applies(multi) else [NOT_APPLICABLE]}
        props["rationale"] = {"type": "STRING"}
        return {
            "type": "OBJECT",
            "properties": props,
            "required": list(self.rubric.keys) + ["rationale"],
            "propertyOrdering": list(self.rubric.keys) + ["rationale"],
        }

    def request_body(self, video: bytes, text: str, multi: bool) -> dict[str, Any]:
        return {
            "contents": [
                {
                    "role": "user",
                    "parts": [
                        {
                            "inlineData": {
                                "mimeType": self.video_mime_type,
                                "data": base64.b64encode(video).decode("ascii"),
                            }
                        },
                        {"text": text},
                    ],
                }
            ],
            "generationConfig": {
                "responseMimeType": "application/json",
                "responseSchema": self.response_schema(multi),
                "temperature": 0,
            },
        }

    # ------------------------------------------------------------------ cache
    def cache_key(self, motion: Motion, text: str) -> str:
        parts = [
            motion_content_hash(motion),
            hashlib.sha256(text.encode()).hexdigest(),
            self.rubric.identity,
            self.model,
            PROMPT_VERSION,
        ]
        return hashlib.sha256("\n".join(parts).encode()).hexdigest()

    def _cache_read(self, key: str) -> dict | None:
        if self.cache_dir is None:
            return None
        path = self.cache_dir / f"{key}.json"
        try:
            return json.loads(path.read_text("utf-8"))["response"]
        except (OSError, ValueError, KeyError):
            return None

    def _cache_write(self, key: str, response: dict, fields: dict) -> None:
        if self.cache_dir is None:
            return
        self.cache_dir.mkdir(parents=True, exist_ok=True)
        from motionscope.engine.io import atomic_output

        with atomic_output(self.cache_dir / f"{key}.json") as f:
            f.write(json.dumps({"key": fields, "response": response}).encode("utf-8"))

    # ------------------------------------------------------------------ judging
    def assess(self, motion: Motion, prompt: str, actions: Sequence[str]) -> Assessment:
        multi = is_multi_action(actions)
        text = self.build_prompt(prompt, actions)
        key = self.cache_key(motion, text)
        cached = self._cache_read(key)
        if cached is not None:
            try:
                return self._assessment(cached, multi, cached=True)
            except JudgeError:
                log.warning("gemini: cached answer %s no longer parses; asking again", key[:12])
        self._key()  # fail before the (slow) render when there is no key
        video = self.render(motion)
        if not isinstance(video, (bytes, bytearray)) or not video:
            raise JudgeError("gemini: the renderer returned no video bytes")
        body = self.request_body(bytes(video), text, multi)
        size = len(json.dumps(body))
        if size > MAX_INLINE_BYTES:
            raise JudgeError(
                f"gemini: request is {size / 2**20:.1f} MiB, over the API's 20 MiB inline limit "
                "(render smaller or shorter video)"
            )
        last: JudgeError | None = None
        for _ in range(1 + self.answer_retries):
            response = self._post(body)
            try:
                assessment = self._assessment(response, multi, cached=False)
            except JudgeError as err:
                last = err
                log.warning("%s; asking again", err)
                continue
            self._cache_write(
                key,
                response,
                {
                    "motion": motion_content_hash(motion),
                    "rubric": self.rubric.identity,
                    "model": self.model,
                    "prompt_sha256": hashlib.sha256(text.encode()).hexdigest(),
                },
            )
            return assessment
        raise last

    def _assessment(self, response: dict, multi: bool, cached: bool) -> Assessment:
        answer = parse_answer(response)
        rationale = str(answer.pop("rationale", "") or "")
        try:
            scored = self.rubric.score(answer, multi, source="gemini answer")
        except RubricError as err:
            raise JudgeError(str(err)) from None
        return Assessment(
            judge=self.name,
            judge_version=self.version,
            rubric=self.rubric.identity,
            labels=scored.labels,
            score=scored.score,
            rationale=rationale,
            details={
                "model": self.model,
                "model_version": response.get("modelVersion"),
                "usage": response.get("usageMetadata"),
                "cached": cached,
                "answer": answer,
            },
        )

    # ------------------------------------------------------------------ HTTP
    def _key(self) -> str:
        key = self._api_key or os.environ.get(API_KEY_ENV, "")
        if not key:
            raise JudgeError(f"gemini: no API key; set the {API_KEY_ENV} environment variable")
        return key

    def _post(self, body: dict) -> dict:
        url = f"{self.base_url}/models/{self.model}:generateContent"
        data = json.dumps(body).encode("utf-8")
        for attempt in range(self.max_retries + 1):
            request = urllib.request.Request(
                url,
                data=data,
                method="POST",
                headers={"Content-Type": "application/json", "x-goog-api-key": self._key()},
            )
            self.api_calls += 1
            try:
                with urllib.request.urlopen(request, timeout=self.timeout_s) as resp:
                    raw = resp.read()
                try:
                    return json.loads(raw)
                except ValueError:
                    raise JudgeError(f"gemini: response body is not JSON ({raw[:80]!r})") from None
            except urllib.error.HTTPError as err:
                payload = err.read()
                message, wait = describe_error(err.code, payload, err.headers)
                if err.code not in RETRY_STATUS or attempt == self.max_retries:
                    raise JudgeError(f"gemini: {message}") from None
            except (urllib.error.URLError, socket.timeout, ConnectionError) as err:
                reason = getattr(err, "reason", err)
                message, wait = f"cannot reach {self.base_url} ({reason})", None
                if attempt == self.max_retries:
                    raise JudgeError(f"gemini: {message}") from None
            delay = min(self.max_backoff_s, self.backoff_s * 2**attempt)
            if wait is not None:
                delay = max(delay, wait)
            log.warning("gemini: %s; retry %d/%d in %.1f s", message, attempt + 1, self.max_retries, delay)
            self.sleep(delay)
        raise JudgeError("gemini: retries exhausted")  # pragma: no cover - the loop returns or raises


def describe_error(status: int, payload: bytes, headers: Any) -> tuple[str, float | None]:
    """(message, seconds to wait or None) from an error response."""
    message = f"HTTP {status}"
    wait = None
    try:
        err = json.loads(payload)["error"]
        message = f"HTTP {status} {err.get('status', '')}: {err.get('message', '')}".strip()
        for detail in err.get("details") or []:
            if str(detail.get("@type", "")).endswith("google.rpc.RetryInfo"):
                m = re.fullmatch(r"([0-9.]+)s", str(detail.get("retryDelay", "")))
                if m:
                    wait = float(m.group(1))
    except (ValueError, KeyError, TypeError, AttributeError):
        if payload:
            message += f" ({payload[:120].decode('utf-8', 'replace')})"
    retry_after = headers.get("Retry-After") if headers is not None else None
    if retry_after:
        try:
            wait = max(wait or 0.0, float(retry_after))
        except ValueError:
            when = email.utils.parsedate_to_datetime(retry_after)
            if when is not None:
                wait = max(wait or 0.0, when.timestamp() - time.time(), 0.0)
    return message, wait


def parse_answer(response: dict) -> dict:
    """The JSON object in ``candidates[0].content.parts[0].text`` (JudgeError when absent or
    malformed, with the block or finish reason when the API gives one)."""
    candidates = response.get("candidates") if isinstance(response, dict) else None
    if not candidates:
        block = (response.get("promptFeedback") or {}).get("blockReason") if isinstance(response, dict) else None
        raise JudgeError("gemini: response has no candidates" + (f" (prompt blocked: {block})" if block else ""))
    first = candidates[0]
    try:
        text = first["content"]["parts"][0]["text"]
    except (KeyError, IndexError, TypeError):
        raise JudgeError(f"gemini: candidate has no text part (finishReason: {first.get('finishReason')})") from None
    stripped = re.sub(r"^\s*```(?:json)?\s*|\s*```\s*$", "", text)
    try:
        answer = json.loads(stripped)
    except ValueError as err:
        raise JudgeError(f"gemini: answer is not valid JSON ({err}): {text[:80]!r}") from None
    if not isinstance(answer, dict):
        raise JudgeError(f"gemini: answer is JSON but not an object: {text[:80]!r}")
    return answer


def _make(context: JudgeContext) -> GeminiJudge:
    """The CLI's Gemini judge: videos from ``context.render_video``; options ``model``,
    ``base_url`` and ``cache`` (default: ``.motionscope-gemini-cache`` beside the store)."""
    o = context.options
    cache = o.get("cache") or str(Path(context.store_path).resolve().parent / ".motionscope-gemini-cache")
    return GeminiJudge(
        context.render_video,
        context.rubric,
        model=o.get("model") or DEFAULT_MODEL,
        base_url=o.get("base_url") or DEFAULT_BASE_URL,
        cache_dir=cache,
    )


JUDGE = JudgeEntry(
    "gemini",
    f"each motion rendered to MP4 and judged by the Gemini API (key from {API_KEY_ENV})",
    _make,
    needs=frozenset({"video"}),
    options={
        "model": f"model name (default {DEFAULT_MODEL})",
        "base_url": "API base URL (default the public v1beta endpoint)",
        "cache": "answer cache folder (default: the store's folder/.motionscope-gemini-cache)",
        "video_size": "rendered video size, WxH (default 640x480)",
    },
)
