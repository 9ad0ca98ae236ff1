"""The store side of the web rating server: sign-in, trials, motions, the body and ratings,
with no HTTP (``server.py`` maps requests onto it). See ``server.py`` for what it guarantees.
"""

from __future__ import annotations

import asyncio
import gzip
import logging
import random
import sqlite3
import threading
import time
from collections import OrderedDict
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from motionscope import __version__
from motionscope.engine.rating.store import (
    PREFERENCES,
    SCORE_RANGE,
    SIDES,
    ClientKeyConflict,
    RatingError,
    Store,
    StoreError,
)
from motionscope.viewer.camera import CAMERA_CHOICES, PRESETS, Extent, frame_camera
from motionscope.viewer.web import body_codec, motion_codec

log = logging.getLogger("motionscope.web")

MAX_BATCH = 256  # ratings committed together at most
WRITE_LOCK_WAIT_S = 60.0  # how long a rating waits for another program's write lock
MOTION_CACHE_SIZE = 64  # encoded motions kept in memory (gzipped: ~60-190 kB each for 20 s)
MAX_ID = 2**63 - 1  # the largest id SQLite can hold
GZIP_LEVEL = 6


class ApiError(Exception):
    def __init__(self, status: int, reason: str):
        super().__init__(reason)
        self.status = status
        self.reason = reason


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
        self._body_message: tuple[bytes, bytes] | None = None  # (content hash, gzipped message)
        self._motions: OrderedDict[int, _Prepared] = OrderedDict()  # sequence id -> its page form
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

    def body(self) -> tuple[bytes, bytes]:
        """(content hash, gzipped ``body_codec`` message) of the body model, made once."""
        with self._body_lock:
            if self._body_message is not None:
                return self._body_message
        message = body_codec.encode(body_codec.page_body(self.body_model()))
        with self._body_lock:
            if self._body_message is None:
                self._body_message = (body_codec.content_hash(message), gzip.compress(message, GZIP_LEVEL, mtime=0))
            return self._body_message

    def body_url(self) -> str | None:
        """Where the page gets the body (``/api/body/<hash>``), once it is made (never waits)."""
        made = self._body_message
        return None if made is None else f"/api/body/{made[0].hex()}"

    def _prepare_body_model(self) -> None:
        """Load the body model and make its page form now if the store holds parameter motions
        (seconds, the first time), so no rater waits for it."""
        try:
            store = self.store()
            if any(store.motion(i).has_params for i in store.motion_ids(limit=4)):
                self.body()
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
            raise ApiError(
                401, "this sign-in link is not valid (unknown or revoked); ask the study's organiser for a new one"
            )
        return found

    def _own(self, study_id: int, rater: str, assignment_id: int):
        """The signed-in rater's assignment ``assignment_id`` (403 when it is anyone else's)."""
        return self._owned(study_id, rater, assignment_id)[0]

    def _owned(self, study_id: int, rater: str, assignment_id: int):
        """``_own``'s assignment and its study."""
        store = self.store()
        if not 0 < assignment_id <= MAX_ID:  # SQLite's integers are 64-bit: a larger id names nothing
            raise ApiError(404, f"no trial {assignment_id}")
        try:
            a = store.assignment(assignment_id)
        except StoreError:
            raise ApiError(404, f"no trial {assignment_id}") from None
        study = store.study_of_assignment(assignment_id) if a.rater == rater else None
        if study is None or study.id != study_id:
            raise ApiError(403, f"trial {assignment_id} is not one of your trials")
        return a, study

    # -------------------------------------------------------------- reads
    def session(self, study_id: int, rater: str) -> dict:
        store = self.store()
        study = next(s for s in store.studies() if s.id == study_id)
        mine = store.trial_states(study_id, rater)  # (id, left, right, revision), in order
        done = sum(revision > 0 for *_, revision in mine)
        at = next((i for i, (*_, revision) in enumerate(mine) if revision == 0), len(mine) - 1)
        for _, *sequences, _ in mine[max(at, 0) : at + 2]:  # the page asks for these motions next: have them ready
            for sequence_id in sequences:
                if sequence_id is not None and sequence_id not in self._motions:  # (membership needs no lock)
                    self._warmer.submit(self._warm, sequence_id)
        return {
            "rater": rater,
            "study": {"name": study.name},  # not the description: an organiser may name the methods there
            "rubric": {
                "name": study.rubric.name,
                "version": study.rubric.version,
                "dimensions": [
                    {
                        "key": d.key,
                        "question": d.question,
                        "applies_to": d.applies_to,
                        "labels": [{"key": lab.key, "text": lab.text} for lab in d.labels],
                    }
                    for d in study.rubric.dimensions
                ],
            },
            "score_range": list(SCORE_RANGE),
            "preferences": list(PREFERENCES),
            "trials": [
                {"id": a_id, "position": i + 1, "done": revision > 0, "sides": _sides(right)}
                for i, (a_id, _, right, revision) in enumerate(mine)
            ],
            "done": done,
            "total": len(mine),
            "resume": mine[at][0] if mine else None,
            "camera_presets": {
                k: list(v) for k, v in PRESETS.items() if k in ("front", "side", "top", "three_quarter")
            },
            "body": self.body_url(),  # null until made: each skinned motion names its body too
        }

    def trial(self, study_id: int, rater: str, assignment_id: int) -> dict:
        a = self._own(study_id, rater, assignment_id)
        store = self.store()
        mine = store.trial_states(study_id, rater)
        position = next(i + 1 for i, m in enumerate(mine) if m[0] == a.id)
        previous = None
        if a.revision:
            sub = store.submission(a.id)
            previous = {
                "revision": sub["revision"],
                "preference": sub["preference"],
                "ratings": {side: {"labels": r["labels"], "score": r["score"]} for side, r in sub["ratings"].items()},
            }
        return {
            "id": a.id,
            "position": position,
            "total": len(mine),
            "prompt": a.prompt,
            "actions": list(a.actions),
            "multi_action": a.multi_action,
            "sides": list(a.sides),
            "previous": previous,
        }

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
        return self._encoded(a.sequence_id(side)).data

    def cameras(self, study_id: int, rater: str, assignment_id: int, aspect: float) -> dict:
        """Each view's camera at every preset for views of ``aspect`` (width / height): what
        ``camera.frame_camera`` gives the desktop for the same motion, each view framed on its
        own motion (``auto``: the preset the desktop opens with, named in its ``preset``)."""
        a = self._own(study_id, rater, assignment_id)
        out: dict = {"aspect": aspect}
        for side in a.sides:
            extent = self._encoded(a.sequence_id(side)).extent
            out[side] = {name: frame_camera([extent], aspect, name).to_dict() for name in ("auto", *CAMERA_CHOICES)}
        return out

    def _encoded(self, sequence_id: int) -> "_Prepared":
        """The page's binary form of a sequence's motion, gzipped, and its extent (cached; one
        encode at a time each)."""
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
            if motion.has_params:
                body_id = self.body()[0]
                page = motion_codec.page_motion(motion, self.body_model(), body_id=body_id)
            else:
                page = motion_codec.page_motion(motion)
            data = _Prepared(gzip.compress(motion_codec.encode(page), GZIP_LEVEL, mtime=0), page.extent)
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
        a, study = self._owned(study_id, rater, assignment_id)  # 403/404 before it is queued (an owner never changes)
        request = dict(
            assignment_id=a.id,
            ratings=body["ratings"],
            preference=body.get("preference"),
            time_spent_s=body.get("time_spent_s", 0.0),
            started_at=body.get("started_at"),
            app_version=__version__,
            client="web",
            rater=rater,
            client_key=key,
        )
        try:  # every check the store makes, before the rating joins a group: it cannot fail the group
            request |= self.store().check_submission(**{k: request[k] for k in _CHECKED}, assignment=a, study=study)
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
        the GIL back from the busy loop, which roughly doubles the submit p50 under a burst on
        a 2-core machine. Only the commit, which waits for the disk with the GIL released, goes
        to the thread, so a slow disk sync (10-50 ms on the dev machine, now and then) does not
        stop the loop. One group at a time: the ratings that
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
                        w.future.set_result(
                            ApiError(
                                503,
                                "the rating store stayed busy (another program is "
                                "writing to it), so this rating was not stored",
                            )
                        )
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
            self._failed_group(
                batch,
                ApiError(
                    503,
                    "the rating store could not save it (an error on the server's disk), so this rating was not stored",
                ),
                cause=failed,
            )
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


@dataclass(frozen=True)
class _Prepared:
    data: bytes  #: the gzipped ``motion_codec`` message
    extent: Extent  #: what its views are framed on


@dataclass
class _Write:
    future: asyncio.Future  #: resolved with the revision, or the exception refusing it
    queued_at: float  #: time.monotonic() when the request arrived
    request: dict  #: ``Store.submit`` arguments
    alone: bool = False  #: its group failed as a whole: commit it in a transaction of its own


#: The ``Store.submit`` arguments ``Store.check_submission`` takes.
_CHECKED = ("assignment_id", "ratings", "preference", "time_spent_s", "started_at", "rater")


def _sides(right_sequence_id: int | None) -> list[str]:
    return list(SIDES if right_sequence_id is not None else SIDES[:1])
