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
  id or another rater: trials carry the prompt and sides "left"/"right", motions come as
  joint positions in ``motion_codec``'s binary form, built from numbers only.
- **Validated, then committed, then answered.** A rating is checked against the study's
  rubric by ``Store.submit`` (4xx with the reason, nothing stored) and is committed, with
  ``synchronous = FULL``, before the response is sent. The ratings that arrive in the same
  turn of the event loop are committed together in one transaction (``Store.stage_many``,
  each in its own savepoint: one refused rating refuses nobody else's), so fifty raters
  submitting at once wait for one disk sync, not fifty; the sync itself runs on a worker
  thread, so the server goes on answering while the disk works. While another program
  holds the write lock the commit is retried every few ms without blocking the server.
- **No path traversal.** Static files are a fixed name -> file table, not a folder lookup;
  every other route is a typed pattern (``/api/trials/{int}``).
- **A retry stores nothing twice.** The page names each rating it sends (``Idempotency-Key``,
  the key of its outbox entry); a retry after a lost answer gets the stored revision back.
- **No secrets in logs.** One line per request: method, path (never the query or headers),
  status and time.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import random
import re
import sqlite3
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from concurrent.futures import Future, ThreadPoolExecutor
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

from motionscope import __version__
from motionscope.engine.rating import fields
from motionscope.engine.rating.store import (PREFERENCES, SCORE_RANGE, SIDES, ClientKeyConflict, RatingError, Store,
                                             StoreError)
from motionscope.viewer.camera import PRESETS
from motionscope.viewer.web import glsl_es, motion_codec

log = logging.getLogger("motionscope.web")

#: The page's files: URL name -> (file in static/, content type). Nothing else is served from disk.
STATIC_FILES = {
    "index.html": ("index.html", "text/html; charset=utf-8"),
    "app.js": ("app.js", "text/javascript; charset=utf-8"),
    "gl.js": ("gl.js", "text/javascript; charset=utf-8"),
    "style.css": ("style.css", "text/css; charset=utf-8"),
}
MAX_BODY_BYTES = 64 * 1024          # a rating is well under 2 kB
MAX_BATCH = 256                     # ratings committed together at most
WRITE_LOCK_WAIT_S = 60.0            # how long a rating waits for another program's write lock
MOTION_CACHE_SIZE = 64              # encoded motions kept in memory (~80 kB each for 20 s)
MAX_ID = 2 ** 63 - 1                # the largest id SQLite can hold
MAX_JSON_DEPTH = 6                  # a rating is {"ratings": {side: {"labels": {dim: label}}}}: 4 deep
SUBMIT_FIELDS = {"ratings", "preference", "time_spent_s", "started_at"}
_CLIENT_KEY = re.compile(r"[\x21-\x7e]{1,128}")  # an Idempotency-Key header: visible ASCII
_SECURITY_HEADERS = {
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "X-Frame-Options": "DENY",
    "Content-Security-Policy": ("default-src 'none'; script-src 'self'; style-src 'self'; connect-src 'self'; "
                                "img-src 'self' data:; base-uri 'none'; form-action 'none'; frame-ancestors 'none'"),
}

_SECURITY_HEADER_BYTES = [(k.lower().encode(), v.encode()) for k, v in _SECURITY_HEADERS.items()]


class ApiError(Exception):
    def __init__(self, status: int, reason: str):
        super().__init__(reason)
        self.status = status
        self.reason = reason


class _AsciiJSON(JSONResponse):
    """JSON with every non-ASCII character escaped: a message quoting a rater's text can hold
    a lone surrogate, which has no UTF-8 form but a perfectly good JSON one."""

    def render(self, content: Any) -> bytes:
        return json.dumps(content, ensure_ascii=True, allow_nan=False, separators=(",", ":")).encode("ascii")


def _json(data: Any, status: int = 200) -> JSONResponse:
    return _AsciiJSON(data, status_code=status, headers={"Cache-Control": "no-store"})


def _static_text(name: str) -> bytes:
    return resources.files("motionscope.viewer.web").joinpath("static", name).read_bytes()


class RatingService:
    """The store side of the server: sign-in, trials, motions and ratings (no HTTP here).

    Every thread has its own ``Store`` connection (WAL: readers never wait for a writer). The
    quick reads and the group commits run on the event loop's thread; only a motion's first
    encode (ms to seconds) goes to a worker thread.
    """

    def __init__(self, store_path: str | Path, body_model=None, body_model_loader: Callable | None = None):
        self.store_path = Path(store_path)
        Store(self.store_path).close()  # fail now, with the store's message, if it is not one
        self._local = threading.local()
        self._stores: list[Store] = []
        self._stores_lock = threading.Lock()
        self._body_model = body_model
        self._body_model_loader = body_model_loader
        self._body_lock = threading.Lock()
        self._motions: OrderedDict[int, bytes] = OrderedDict()
        self._motions_lock = threading.Lock()
        self._encoding: dict[int, Future] = {}  # sequence id -> the encode in progress
        # encodes the motions a rater is about to see while the page is still starting up
        self._warmer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="motionscope-web-warm")
        # waits for the disk while the event loop goes on (``_commit_pending``)
        self._committer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="motionscope-web-commit")
        self._warmer.submit(self._prepare_body_model)

    # -------------------------------------------------------------- plumbing
    def store(self) -> Store:
        """This thread's connection to the store."""
        s = getattr(self._local, "store", None)
        if s is None:
            s = self._local.store = Store(self.store_path)
            with self._stores_lock:
                self._stores.append(s)
        return s

    def close(self) -> None:
        self._warmer.shutdown(wait=False, cancel_futures=True)
        self._committer.shutdown(wait=True)  # a commit under way finishes before its connection closes
        with self._stores_lock:
            for s in self._stores:
                try:
                    s.close()
                except Exception:  # a connection made in another thread: sqlite refuses; it dies with it
                    pass
            self._stores.clear()

    def body_model(self):
        with self._body_lock:
            if self._body_model is None:
                if self._body_model_loader is None:
                    from motionscope.defaults import load_body_model

                    self._body_model_loader = load_body_model
                self._body_model = self._body_model_loader()
            return self._body_model

    def _prepare_body_model(self) -> None:
        """Load the body model now if the store holds parameter motions (seconds, the first
        time), so no rater waits for it."""
        try:
            store = self.store()
            if any(store.motion(i).joints is None for i in store.motion_ids(limit=4)):
                self.body_model()
            # then the first motions of the store, while no rater is waiting yet
            for sequence_id in store.sequence_ids(limit=MOTION_CACHE_SIZE // 2):
                self._encoded(sequence_id)
        except Exception as err:  # reported again, with its message, when a motion needs it
            log.warning("could not prepare the motions: %s", err)

    # -------------------------------------------------------------- sign-in
    def rater(self, authorization: str | None) -> tuple[int, str]:
        """(study id, rater) for an ``Authorization: Bearer <token>`` header, else ApiError 401."""
        if not authorization:
            raise ApiError(401, "not signed in: open the link you were given (it carries your sign-in token)")
        scheme, _, token = authorization.partition(" ")
        if scheme.lower() != "bearer" or not token.strip():
            raise ApiError(401, "not signed in: expected 'Authorization: Bearer <token>'")
        found = self.store().rater_for_token(token.strip())
        if found is None:
            raise ApiError(401, "this sign-in link is not valid (unknown or revoked); ask the study's organiser for a new one")
        return found

    def _own(self, study_id: int, rater: str, assignment_id: int):
        """The signed-in rater's assignment ``assignment_id`` (403 when it is anyone else's)."""
        store = self.store()
        if not 0 < assignment_id <= MAX_ID:  # SQLite's integers are 64-bit: a larger id names nothing
            raise ApiError(404, f"no trial {assignment_id}")
        try:
            a = store.assignment(assignment_id)
        except StoreError:
            raise ApiError(404, f"no trial {assignment_id}") from None
        if a.rater != rater or store.study_of_assignment(assignment_id).id != study_id:
            raise ApiError(403, f"trial {assignment_id} is not one of your trials")
        return a

    # -------------------------------------------------------------- reads
    def session(self, study_id: int, rater: str) -> dict:
        store = self.store()
        study = next(s for s in store.studies() if s.id == study_id)
        mine = store.trial_states(study_id, rater)  # (id, left, right, revision), in order
        done = sum(revision > 0 for *_, revision in mine)
        at = next((i for i, (*_, revision) in enumerate(mine) if revision == 0), len(mine) - 1)
        for _, *sequences, _ in mine[max(at, 0):at + 2]:  # the page asks for these motions next: have them ready
            for sequence_id in sequences:
                if sequence_id is not None and sequence_id not in self._motions:  # (membership needs no lock)
                    self._warmer.submit(self._warm, sequence_id)
        return {
            "rater": rater,
            "study": {"name": study.name},  # not the description: an organiser may name the methods there
            "rubric": {
                "name": study.rubric.name, "version": study.rubric.version,
                "dimensions": [{"key": d.key, "question": d.question, "applies_to": d.applies_to,
                                "labels": [{"key": lab.key, "text": lab.text} for lab in d.labels]}
                               for d in study.rubric.dimensions],
            },
            "score_range": list(SCORE_RANGE),
            "preferences": list(PREFERENCES),
            "trials": [{"id": a_id, "position": i + 1, "done": revision > 0, "sides": _sides(right)}
                       for i, (a_id, _, right, revision) in enumerate(mine)],
            "done": done,
            "total": len(mine),
            "resume": mine[at][0] if mine else None,
            "camera_presets": {k: list(v) for k, v in PRESETS.items() if k in ("front", "side", "top", "three_quarter")},
        }

    def trial(self, study_id: int, rater: str, assignment_id: int) -> dict:
        a = self._own(study_id, rater, assignment_id)
        store = self.store()
        mine = store.trial_states(study_id, rater)
        position = next(i + 1 for i, m in enumerate(mine) if m[0] == a.id)
        previous = None
        if a.revision:
            sub = store.submission(a.id)
            previous = {"revision": sub["revision"], "preference": sub["preference"],
                        "ratings": {side: {"labels": r["labels"], "score": r["score"]}
                                    for side, r in sub["ratings"].items()}}
        return {"id": a.id, "position": position, "total": len(mine), "prompt": a.prompt,
                "actions": list(a.actions), "multi_action": a.multi_action, "sides": list(a.sides),
                "previous": previous}

    def _warm(self, sequence_id: int) -> None:
        """Encode one of the signed-in rater's next motions (only ever called with their own)."""
        try:
            self._encoded(sequence_id)
        except Exception as err:  # the real request will report it
            log.warning("could not prepare a motion: %s", type(err).__name__)

    def motion(self, study_id: int, rater: str, assignment_id: int, side: str) -> bytes:
        a = self._own(study_id, rater, assignment_id)
        if side not in a.sides:
            raise ApiError(404, f"trial {assignment_id} has no {side} motion")
        return self._encoded(a.sequence_id(side))

    def _encoded(self, sequence_id: int) -> bytes:
        """The page's binary form of a sequence's motion (cached; one encode at a time each)."""
        with self._motions_lock:
            if sequence_id in self._motions:
                self._motions.move_to_end(sequence_id)
                return self._motions[sequence_id]
            running = self._encoding.get(sequence_id)
            if running is None:
                mine = self._encoding[sequence_id] = Future()
        if running is not None:  # another thread is encoding it (the warm-up): wait for that one
            return running.result(timeout=300)
        try:
            motion = self.store().sequence_motion(sequence_id)
            body = None if motion.joints is not None else self.body_model()
            data = motion_codec.encode(motion_codec.page_motion(motion, body))
        except BaseException as err:
            mine.set_exception(err)
            raise
        finally:
            with self._motions_lock:
                self._encoding.pop(sequence_id, None)
        with self._motions_lock:
            self._motions[sequence_id] = data
            while len(self._motions) > MOTION_CACHE_SIZE:
                self._motions.popitem(last=False)
        mine.set_result(data)
        return data

    # -------------------------------------------------------------- writes
    async def submit(self, study_id: int, rater: str, assignment_id: int, body: dict, key: str | None = None) -> dict:
        """Validate and commit one rating, together with every other rating that arrived in
        the same turn of the event loop; returns once it is committed, with the rater's progress.

        ``key`` (the request's ``Idempotency-Key``) names this submission: sent again with the
        same key (a retry after a lost answer), it returns the stored revision, storing nothing new."""
        a = self._own(study_id, rater, assignment_id)  # 403/404 before it is queued (an owner never changes)
        request = dict(assignment_id=a.id, ratings=body["ratings"], preference=body.get("preference"),
                       time_spent_s=body.get("time_spent_s", 0.0), started_at=body.get("started_at"),
                       app_version=__version__, client="web", rater=rater, client_key=key)
        try:  # every check the store makes, before the rating joins a group: it cannot fail the group
            request |= self.store().check_submission(**{k: request[k] for k in _CHECKED})
        except (RatingError, StoreError) as err:
            raise ApiError(422, str(err)) from None
        future = asyncio.get_running_loop().create_future()
        self._queue_write(_Write(future, time.monotonic(), request))
        revision = await future
        if isinstance(revision, ClientKeyConflict):
            raise ApiError(409, str(revision))
        if isinstance(revision, (RatingError, StoreError)):
            raise ApiError(422, str(revision))
        if isinstance(revision, ApiError):  # 503: not stored
            raise revision
        if isinstance(revision, BaseException):
            log.error("a rating could not be stored: %s: %s", type(revision).__name__, revision)
            raise ApiError(500, "the server could not store this rating (an error on the server), so it was not stored")
        done, total = self.store().progress(study_id, rater)
        return {"id": a.id, "revision": revision, "done": done, "total": total}

    def _queue_write(self, write: "_Write", delay_s: float = 0.0) -> None:
        """Add ``write`` to this loop's next group commit, scheduling it if none is. A write
        marked ``alone`` is committed in a transaction of its own."""
        pending = self._local.__dict__.setdefault("pending", [])
        pending.append(write)
        if len(pending) == 1:
            loop = asyncio.get_running_loop()
            if delay_s:
                loop.call_later(delay_s, self._commit_pending)
            else:  # after the callbacks already waiting: the requests that arrived with this one join it
                loop.call_soon(self._commit_pending)

    def _commit_pending(self) -> None:
        """On the event loop: stage every waiting rating in one transaction (``Store.stage_many``),
        then let a worker thread commit it (one disk sync) while the loop goes on answering;
        ``_committed`` then resolves each request's future with its revision or its refusal.

        The statements run on the loop itself: on a worker thread each one would have to win
        the GIL back from the busy loop (the submit p50 under a burst went from ~35 to ~19 ms
        on the 2-core dev machine when they moved to the loop). Only the commit, which waits
        for the disk with the GIL released, goes to the thread: a slow disk sync (10-50 ms
        here, now and then) no longer stops the loop. One group at a time: the ratings that
        arrive meanwhile form the next. Waiting for the write lock does not block the loop
        either: while another process (the desktop screen, ``study invite``) holds it, the
        attempt fails at once and is repeated a few ms later, with whatever ratings arrived
        meanwhile.
        """
        if self._local.__dict__.get("committing"):
            return  # the group being committed starts the next one when it is done
        waiting = [w for w in self._local.__dict__.pop("pending", []) if not w.future.cancelled()]
        alone = next((w for w in waiting if w.alone), None)
        batch = [alone] if alone is not None else waiting[:MAX_BATCH]
        chosen = {id(w) for w in batch}
        for w in waiting:
            if id(w) not in chosen:
                self._queue_write(w)
        if not batch:
            return
        writer = self._write_store()
        try:
            results: list = writer.stage_many([w.request for w in batch])
        except sqlite3.OperationalError as err:
            if "locked" in str(err) or "busy" in str(err):
                now = time.monotonic()
                for w in batch:
                    if now - w.queued_at > WRITE_LOCK_WAIT_S:
                        w.future.set_result(ApiError(503, "the rating store stayed busy (another program is "
                                                          "writing to it), so this rating was not stored"))
                    else:
                        self._queue_write(w, delay_s=random.uniform(0.001, 0.003))
                return
            self._failed_group(batch, err)
            return
        except Exception as err:  # the transaction failed as a whole: nothing of it is stored
            self._failed_group(batch, err)
            return
        self._local.committing = True
        commit = asyncio.get_running_loop().run_in_executor(self._committer, writer.commit_staged)
        commit.add_done_callback(lambda done: self._committed(batch, results, done))

    def _committed(self, batch: list["_Write"], results: list, commit: asyncio.Future) -> None:
        """On the event loop, when a staged group's commit has ended: answer its requests, then
        stage the ratings that arrived meanwhile."""
        self._local.committing = False
        failed = commit.exception() if not commit.cancelled() else asyncio.CancelledError()
        if failed is not None:  # rolled back: none of the group is stored
            self._failed_group(batch, ApiError(503, "the rating store could not save it (an error on the server's "
                                                    "disk), so this rating was not stored"), cause=failed)
        else:
            self._resolve(batch, results)
        if self._local.__dict__.get("pending"):
            self._commit_pending()

    def _failed_group(self, batch: list["_Write"], err: BaseException, cause: BaseException | None = None) -> None:
        """A group's transaction failed as a whole (nothing of it stored). One rating alone:
        it is refused with ``err``. Several: each is tried again in a transaction of its own,
        so whatever failed the group fails only its own rating."""
        cause = cause or err
        log.error("a group of %d rating(s) could not be committed: %s: %s", len(batch), type(cause).__name__, cause)
        if len(batch) == 1:
            self._resolve(batch, [err])
            return
        for w in batch:
            w.alone = True
            self._queue_write(w)

    @staticmethod
    def _resolve(batch: list["_Write"], results: list) -> None:
        for w, result in zip(batch, results, strict=True):
            if not w.future.done():
                w.future.set_result(result)

    def _write_store(self) -> Store:
        """This thread's writing connection: it never waits for the write lock (``_commit_pending``
        retries without blocking the loop), and its commits run on ``_committer``."""
        s = getattr(self._local, "writer", None)
        if s is None:
            s = self._local.writer = Store(self.store_path, timeout_s=0.0, check_same_thread=False)
            with self._stores_lock:
                self._stores.append(s)
        return s


@dataclass
class _Write:
    future: asyncio.Future   #: resolved with the revision, or the exception refusing it
    queued_at: float         #: time.monotonic() when the request arrived
    request: dict            #: ``Store.submit`` arguments
    alone: bool = False      #: its group failed as a whole: commit it in a transaction of its own


#: The ``Store.submit`` arguments ``Store.check_submission`` takes.
_CHECKED = ("assignment_id", "ratings", "preference", "time_spent_s", "started_at", "rater")


def _sides(right_sequence_id: int | None) -> list[str]:
    return list(SIDES if right_sequence_id is not None else SIDES[:1])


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
                if isinstance(k, str) and not fields.is_valid_unicode(k):
                    raise ApiError(400, "the rating holds text that is not valid Unicode (a lone surrogate)")
                stack.append((v, depth + 1))
        elif isinstance(value, str) and not fields.is_valid_unicode(value):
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

    ``body_model`` (or ``body_model_loader``, called once on first need) turns parameter-only
    motions into joints; the default is motionscope's default body.
    """
    service = RatingService(store_path, body_model, body_model_loader)
    # what every page asks for first, made now rather than on a rater's first request
    shader_payload = {"programs": glsl_es.page_programs(), "sources": glsl_es.page_shaders()}
    primitives_payload = _primitives()

    async def in_thread(fn, *args):  # for the slow ones only (a motion's first encode)
        return await anyio.to_thread.run_sync(fn, *args)

    # Sign-in, a session and a trial are a few indexed reads (tens of us) on the event loop's own
    # connection: cheaper there than a thread hop, which under load waits for the GIL after
    # every SQL statement (a burst's session reads went from p50 ~18 to ~9 ms). WAL readers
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
        return Response(primitives_payload, media_type="application/octet-stream",
                        headers={"Cache-Control": "private, max-age=3600"})

    async def trial(request: Request) -> Response:
        study_id, rater = await signed_in(request)
        return _json(service.trial(study_id, rater, request.path_params["trial"]))

    async def motion(request: Request) -> Response:
        study_id, rater = await signed_in(request)
        side = request.path_params["side"]
        if side not in ("left", "right"):
            raise ApiError(404, "not found")
        data = await in_thread(service.motion, study_id, rater, request.path_params["trial"], side)
        return Response(data, media_type="application/octet-stream", headers={"Cache-Control": "private, max-age=3600"})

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
        Route("/api/trials/{trial:int}", trial, methods=["GET"]),
        Route("/api/trials/{trial:int}/motion/{side:str}", motion, methods=["GET"]),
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

    app = Starlette(routes=routes, exception_handlers={ApiError: api_error, HTTPException: http_error},
                    middleware=[Middleware(HeadersAndLog)], lifespan=lifespan)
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
            response = _json({"error": "the server failed on this request (an internal error); nothing was changed"},
                             500)
            await response(scope, receive, send_with_headers)
        finally:
            log.info("%s %s %d %.1f ms", method, path, status[0], (time.perf_counter() - start) * 1000.0)


_ESCAPES = {"\\": "\\\\", "\n": "\\n", "\r": "\\r", "\t": "\\t"}


def printable(text: str) -> str:
    """``text`` with every character that is not printable (controls, line and paragraph
    separators, format characters) and the backslash escaped: one request, one log line."""
    if text.isprintable() and "\\" not in text:
        return text
    return "".join(c if c.isprintable() and c != "\\" else _ESCAPES.get(c) or
                   (f"\\x{ord(c):02x}" if ord(c) < 0x100 else f"\\u{ord(c):04x}" if ord(c) < 0x10000
                    else f"\\U{ord(c):08x}") for c in text)


def _refuse_constant(name: str):
    raise ValueError(f"{name} is not a number JSON allows")


_PRIMITIVES: bytes | None = None


def _primitives() -> bytes:
    """The desktop's unit sphere and capsule (``gpu_data``), little-endian:
    uint32 counts (sphere vertices, sphere indices, capsule vertices, capsule indices), then
    sphere positions f32x3, sphere indices u32, capsule offsets f32x3, capsule t f32, capsule indices u32."""
    global _PRIMITIVES
    if _PRIMITIVES is None:
        import numpy as np

        from motionscope.viewer.gpu_data import unit_capsule, uv_sphere

        sv, sf = uv_sphere()
        co, ct, cf = unit_capsule()
        counts = np.array([len(sv), sf.size, len(co), cf.size], "<u4")
        _PRIMITIVES = b"".join([counts.tobytes(), sv.astype("<f4").tobytes(), sf.astype("<u4").tobytes(),
                                co.astype("<f4").tobytes(), ct.astype("<f4").tobytes(), cf.astype("<u4").tobytes()])
    return _PRIMITIVES


class BackgroundServer:
    """Run an app with uvicorn in a thread (tests, the benchmark): ``with BackgroundServer(app) as url``."""

    def __init__(self, app, host: str = "127.0.0.1", port: int = 0):
        import uvicorn

        self.config = uvicorn.Config(app, host=host, port=port, log_level="warning", access_log=False,
                                     lifespan="on", proxy_headers=False)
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
