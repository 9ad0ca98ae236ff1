"""The web rating server: the page, a small JSON API and the motions, over one rating store.

``create_app(store_path)`` returns a Starlette app; ``motionscope serve STORE`` runs it with
uvicorn on loopback. What it guarantees (tests/test_web_api.py checks each):

- **Signed in on every API request.** A rater's link (``motionscope study invite``) carries
  a token in its ``#fragment``, which browsers never send to a server or put in a Referer;
  the page sends it as ``Authorization: Bearer ...``. The store keeps only its SHA-256 and
  revocation takes effect on the next request (the lookup is per request). Only the page's
  code (the same for everyone, no data) is served without a token.
- **A rater sees their own trials only.** Trials are addressed by assignment id and any id
  that is not the signed-in rater's is refused (403); their own earlier ratings come back so
  they can resume or revise, nobody else's ever do.
- **Blind by construction.** Nothing the page receives names a method, a file path, a motion
  id or another rater: trials carry the prompt and sides "left"/"right", motions come in
  ``motion_codec``'s binary form (joints, and for a body its shape and joint rotations), the
  body model in ``body_codec``'s, the views' cameras as numbers, all built from numbers only.
- **Drawn as the desktop draws.** The page gets the desktop's shaders (``glsl_es``), the
  renderer's constants (``page_data``), the body model once (``/api/body/<content hash>``,
  cached by the browser) and each view's camera from the desktop's framing function
  (``/api/trials/{id}/cameras``: ``camera.frame_camera`` of that view's own motion).
- **Checked, then committed, then answered.** A rating gets every check the store makes
  (``Store.check_submission``: the rubric, bounded finite numbers, a real ISO-8601
  ``started_at``, valid Unicode) before it joins a group commit, so no value one rater sends
  can fail another's rating (4xx with the reason, nothing stored). It is committed, with
  ``synchronous = FULL``, before the response is sent. The ratings that arrive in the same
  turn of the event loop are committed together in one transaction (``Store.stage_many``,
  each in its own savepoint), so fifty raters submitting at once wait for one disk sync, not
  fifty; the sync itself runs on a worker thread, so the server goes on answering while the
  disk works. Should a group still fail as a whole, each of its ratings is tried again in a
  transaction of its own. While another program holds the write lock the commit is retried
  every few ms without blocking the server.
- **No path traversal, no redirects.** Static files are a fixed name -> file table, not a
  folder lookup; every other route is a typed pattern (``/api/trials/{int}``); nothing
  redirects (a redirect would be built from the request's Host header).
- **A retry stores nothing twice.** The page names each rating it sends (``Idempotency-Key``,
  the key of its outbox entry); a retry after a lost answer gets the stored revision back,
  the same key with another rating a 409.
- **Every answer has the security headers**, and every error is JSON, unhandled ones included
  (a 500 that names no internals; the log has the traceback).
- **No secrets in logs, one line per request.** Method, path (never the query or headers),
  status and time, with control characters escaped (a path cannot forge a log line).
"""

from __future__ import annotations

import contextlib
import gzip
import json
import logging
import re
import threading
import time
from importlib import resources
from pathlib import Path
from typing import Any, Callable

import anyio.to_thread
from starlette.applications import Starlette
from starlette.exceptions import HTTPException
from starlette.middleware import Middleware
from starlette.requests import Request
from starlette.responses import JSONResponse, Response
from starlette.routing import Route

from motionscope.engine.rating import validation
from motionscope.viewer.web import page_data
from motionscope.viewer.web.service import ApiError, RatingService

log = logging.getLogger("motionscope.web")

#: The page's files: URL name -> (file in static/, content type). Nothing else is served from disk.
STATIC_FILES = {
    "index.html": ("index.html", "text/html; charset=utf-8"),
    "app.js": ("app.js", "text/javascript; charset=utf-8"),
    "gl.js": ("gl.js", "text/javascript; charset=utf-8"),
    "camera.js": ("camera.js", "text/javascript; charset=utf-8"),
    "codec.js": ("codec.js", "text/javascript; charset=utf-8"),
    "form.js": ("form.js", "text/javascript; charset=utf-8"),
    "signin.js": ("signin.js", "text/javascript; charset=utf-8"),
    "state.js": ("state.js", "text/javascript; charset=utf-8"),
    "style.css": ("style.css", "text/css; charset=utf-8"),
}
MAX_BODY_BYTES = 64 * 1024  # a rating is well under 2 kB
MAX_JSON_DEPTH = 6  # a rating is {"ratings": {side: {"labels": {dim: label}}}}: 4 deep
SUBMIT_FIELDS = {"ratings", "preference", "time_spent_s", "started_at"}
_CLIENT_KEY = re.compile(r"[\x21-\x7e]{1,128}")  # an Idempotency-Key header: visible ASCII
_SECURITY_HEADERS = {
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "X-Frame-Options": "DENY",
    "Content-Security-Policy": (
        "default-src 'none'; script-src 'self'; style-src 'self'; connect-src 'self'; "
        "img-src 'self' data:; base-uri 'none'; form-action 'none'; frame-ancestors 'none'"
    ),
}

_SECURITY_HEADER_BYTES = [(k.lower().encode(), v.encode()) for k, v in _SECURITY_HEADERS.items()]


class _AsciiJSON(JSONResponse):
    """JSON with every non-ASCII character escaped: a message quoting a rater's text can hold
    a lone surrogate, which has no UTF-8 form but a perfectly good JSON one."""

    def render(self, content: Any) -> bytes:
        return json.dumps(content, ensure_ascii=True, allow_nan=False, separators=(",", ":")).encode("ascii")


def _json(data: Any, status: int = 200) -> JSONResponse:
    return _AsciiJSON(data, status_code=status, headers={"Cache-Control": "no-store"})


def _static_text(name: str) -> bytes:
    return resources.files("motionscope.viewer.web").joinpath("static", name).read_bytes()


def parse_json(raw: bytes) -> Any:
    """A request body as JSON: UTF-8, no NaN or Infinity, at most ``MAX_JSON_DEPTH`` deep, and
    every string valid Unicode (``"\\ud800"`` is valid JSON but no text). Else ApiError 400."""
    try:
        body = json.loads(raw.decode("utf-8"), parse_constant=_refuse_constant)
    except RecursionError:
        raise ApiError(400, f"the rating is not valid JSON (nested more than {MAX_JSON_DEPTH} deep)") from None
    except (UnicodeDecodeError, json.JSONDecodeError, ValueError) as err:
        raise ApiError(400, f"the rating is not valid JSON ({getattr(err, 'msg', err)})") from None
    stack = [(body, 1)]
    while stack:
        value, depth = stack.pop()
        if isinstance(value, (dict, list)):
            if depth > MAX_JSON_DEPTH:
                raise ApiError(400, f"the rating is not valid JSON (nested more than {MAX_JSON_DEPTH} deep)")
            items = value.items() if isinstance(value, dict) else enumerate(value)
            for k, v in items:
                if isinstance(k, str) and not validation.is_valid_unicode(k):
                    raise ApiError(400, "the rating holds text that is not valid Unicode (a lone surrogate)")
                stack.append((v, depth + 1))
        elif isinstance(value, str) and not validation.is_valid_unicode(value):
            raise ApiError(400, "the rating holds text that is not valid Unicode (a lone surrogate)")
    return body


def check_submission(body: Any) -> dict:
    """The request's shape (the store checks the content against the rubric)."""
    if not isinstance(body, dict):
        raise ApiError(400, "the rating must be a JSON object")
    unknown = set(body) - SUBMIT_FIELDS
    if unknown:
        raise ApiError(422, f"unknown field(s) {sorted(unknown)} (allowed: {', '.join(sorted(SUBMIT_FIELDS))})")
    if "ratings" not in body:
        raise ApiError(422, "ratings: missing")
    pref = body.get("preference")
    if pref is not None and not isinstance(pref, str):
        raise ApiError(422, "preference: must be left, right, tie or null")
    return body


def create_app(store_path: str | Path, body_model=None, body_model_loader: Callable | None = None) -> Starlette:
    """The Starlette app serving ``store_path`` (see the module docstring).

    ``body_model`` (or ``body_model_loader``, called once on first need) is the body the page
    draws parameter motions with (the server sends it once, and poses it per motion); the
    default is motionscope's default body.
    """
    service = RatingService(store_path, body_model, body_model_loader)
    # what every page asks for first, made now rather than on a rater's first request
    shader_payload = page_data.shaders()
    primitives_payload = page_data.primitives()

    async def in_thread(fn, *args):  # for the slow ones only (a motion's first encode)
        return await anyio.to_thread.run_sync(fn, *args)

    # Sign-in, a session and a trial are a few indexed reads (tens of us) on the event loop's own
    # connection: cheaper there than a thread hop, which under load waits for the GIL after
    # every SQL statement (it about doubles a burst's session-read p50). WAL readers
    # never wait for a writer.
    async def signed_in(request: Request) -> tuple[int, str]:
        return service.rater(request.headers.get("authorization"))

    async def page(request: Request) -> Response:
        name = request.path_params.get("name", "index.html")
        if name not in STATIC_FILES:
            raise ApiError(404, "not found")
        file, content_type = STATIC_FILES[name]
        return Response(_static_text(file), media_type=content_type, headers={"Cache-Control": "no-cache"})

    async def session(request: Request) -> Response:
        study_id, rater = await signed_in(request)
        return _json(service.session(study_id, rater))

    async def shaders(request: Request) -> Response:
        await signed_in(request)
        return _json(shader_payload)

    async def primitives(request: Request) -> Response:
        await signed_in(request)
        return Response(
            primitives_payload,
            media_type="application/octet-stream",
            headers={"Cache-Control": "private, max-age=3600"},
        )

    async def trial(request: Request) -> Response:
        study_id, rater = await signed_in(request)
        return _json(service.trial(study_id, rater, request.path_params["trial"]))

    async def motion(request: Request) -> Response:
        study_id, rater = await signed_in(request)
        side = request.path_params["side"]
        if side not in ("left", "right"):
            raise ApiError(404, "not found")
        data = await in_thread(service.motion, study_id, rater, request.path_params["trial"], side)
        return _gzipped(request, data, "private, max-age=3600")

    async def cameras(request: Request) -> Response:
        study_id, rater = await signed_in(request)
        try:
            aspect = float(request.query_params.get("aspect", "1.7778"))
        except ValueError:
            aspect = float("nan")
        if not 0.1 <= aspect <= 10.0:  # (NaN fails this too)
            raise ApiError(400, "aspect: a view's width / height, between 0.1 and 10")
        return _json(await in_thread(service.cameras, study_id, rater, request.path_params["trial"], aspect))

    async def body(request: Request) -> Response:
        await signed_in(request)
        digest, data = await in_thread(service.body)
        if request.path_params["digest"] != digest.hex():
            raise ApiError(404, "no such body (the server's body model has changed: reload the page)")
        # named by its content: a browser keeps it, and never asks again, until the body changes
        return _gzipped(request, data, "private, max-age=31536000, immutable", etag=digest.hex())

    async def rating(request: Request) -> Response:
        study_id, rater = await signed_in(request)
        declared = request.headers.get("content-length")
        if declared is not None and (not declared.isdigit() or int(declared) > MAX_BODY_BYTES):
            raise ApiError(413, f"the rating is larger than {MAX_BODY_BYTES} bytes")
        chunks, size = [], 0
        async for chunk in request.stream():  # capped while reading: a chunked upload cannot grow past it
            size += len(chunk)
            if size > MAX_BODY_BYTES:
                raise ApiError(413, f"the rating is larger than {MAX_BODY_BYTES} bytes")
            chunks.append(chunk)
        body = parse_json(b"".join(chunks))
        key = request.headers.get("idempotency-key")
        if key is not None and not _CLIENT_KEY.fullmatch(key):
            raise ApiError(400, "Idempotency-Key: must be 1-128 visible ASCII characters")
        result = await service.submit(study_id, rater, request.path_params["trial"], check_submission(body), key)
        return _json(result)

    async def api_not_found(request: Request) -> Response:
        raise ApiError(404, "not found")

    routes = [
        Route("/", page, methods=["GET"]),
        Route("/static/{name:str}", page, methods=["GET"]),
        Route("/api/session", session, methods=["GET"]),
        Route("/api/shaders", shaders, methods=["GET"]),
        Route("/api/primitives", primitives, methods=["GET"]),
        Route("/api/body/{digest:str}", body, methods=["GET"]),
        Route("/api/trials/{trial:int}", trial, methods=["GET"]),
        Route("/api/trials/{trial:int}/motion/{side:str}", motion, methods=["GET"]),
        Route("/api/trials/{trial:int}/cameras", cameras, methods=["GET"]),
        Route("/api/trials/{trial:int}/rating", rating, methods=["POST"]),
        Route("/api/{rest:path}", api_not_found),
    ]

    async def api_error(request: Request, exc: ApiError) -> Response:
        return _json({"error": exc.reason}, exc.status)

    async def http_error(request: Request, exc) -> Response:
        return _json({"error": getattr(exc, "detail", "error")}, getattr(exc, "status_code", 500))

    @contextlib.asynccontextmanager
    async def lifespan(app):
        # anyio's first hop to a worker thread costs ~50 ms (it sets its pool up): pay it now,
        # not on a rater's first motion
        await in_thread(lambda: None)
        yield
        service.close()

    app = Starlette(
        routes=routes,
        exception_handlers={ApiError: api_error, HTTPException: http_error},
        middleware=[Middleware(HeadersAndLog)],
        lifespan=lifespan,
    )
    app.router.redirect_slashes = False  # its redirect names the request's Host header: a 404 instead
    app.state.service = service
    return app


class HeadersAndLog:
    """Pure ASGI middleware: the security headers on every response, and one log line per
    request with the path only (tokens travel in a header, never in a URL; the query string
    and headers are never logged)."""

    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        start = time.perf_counter()
        status = [0]

        async def send_with_headers(message):
            if message["type"] == "http.response.start":
                status[0] = message["status"]
                headers = list(message.get("headers", []))
                have = {k.lower() for k, _ in headers}
                message = dict(message, headers=headers + [h for h in _SECURITY_HEADER_BYTES if h[0] not in have])
            await send(message)

        method, path = printable(scope.get("method", "?")), printable(scope.get("path", "?"))
        try:
            await self.app(scope, receive, send_with_headers)
        except Exception as err:  # a bug: the page still gets JSON, with the headers, and the log says what
            log.error("%s %s: unhandled %s", method, path, type(err).__name__, exc_info=err)
            if status[0]:  # the response had started: all that is left is to end it
                raise
            response = _json(
                {"error": "the server failed on this request (an internal error); nothing was changed"}, 500
            )
            await response(scope, receive, send_with_headers)
        finally:
            log.info("%s %s %d %.1f ms", method, path, status[0], (time.perf_counter() - start) * 1000.0)


_ESCAPES = {"\\": "\\\\", "\n": "\\n", "\r": "\\r", "\t": "\\t"}


def printable(text: str) -> str:
    """``text`` with every character that is not printable (controls, line and paragraph
    separators, format characters) and the backslash escaped: one request, one log line."""
    if text.isprintable() and "\\" not in text:
        return text
    return "".join(
        c
        if c.isprintable() and c != "\\"
        else _ESCAPES.get(c)
        or (f"\\x{ord(c):02x}" if ord(c) < 0x100 else f"\\u{ord(c):04x}" if ord(c) < 0x10000 else f"\\U{ord(c):08x}")
        for c in text
    )


def _gzipped(request: Request, data: bytes, cache_control: str, etag: str | None = None) -> Response:
    """A gzipped binary message as it is (``Content-Encoding: gzip``) to a client that takes
    gzip (every browser), else unpacked."""
    headers = {"Cache-Control": cache_control, "Vary": "Accept-Encoding"} | ({"ETag": f'"{etag}"'} if etag else {})
    accepted = {
        part.split(";")[0].strip()
        for part in request.headers.get("accept-encoding", "").split(",")
        if not part.replace(" ", "").endswith(";q=0")
    }
    if "gzip" in accepted or "*" in accepted:
        return Response(data, media_type="application/octet-stream", headers=headers | {"Content-Encoding": "gzip"})
    return Response(gzip.decompress(data), media_type="application/octet-stream", headers=headers)


def _refuse_constant(name: str):
    raise ValueError(f"{name} is not a number JSON allows")


class BackgroundServer:
    """Run an app with uvicorn in a thread (tests, the benchmark): ``with BackgroundServer(app) as url``."""

    def __init__(self, app, host: str = "127.0.0.1", port: int = 0):
        import uvicorn

        self.config = uvicorn.Config(
            app, host=host, port=port, log_level="warning", access_log=False, lifespan="on", proxy_headers=False
        )
        self.server = uvicorn.Server(self.config)
        self.thread = threading.Thread(target=self.server.run, daemon=True, name="motionscope-web")
        self.url = ""

    def __enter__(self) -> str:
        self.thread.start()
        deadline = time.monotonic() + 30
        while not self.server.started:
            if not self.thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError("the web server did not start")
            time.sleep(0.01)
        host, port = self.server.servers[0].sockets[0].getsockname()[:2]
        self.url = f"http://{host}:{port}"
        return self.url

    def __exit__(self, *exc) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=30)
