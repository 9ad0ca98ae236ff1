"""The rating store's write path for ratings: ``submit`` (one rating, validated and committed
before it returns), ``check_submission`` (every check without writing), the group commit the
web server uses (``stage_many`` then ``commit_staged``, or ``submit_many``), and idempotency
(a retry under the same ``client_key`` returns the stored revision; other content under it is
a ``ClientKeyConflict``). ``Store`` is built on it."""

from __future__ import annotations

import json
import sqlite3
from typing import Any, Mapping

from motionscope.engine.rating import validation
from motionscope.engine.rating.store_records import (
    Assignment,
    ClientKeyConflict,
    RatingError,
    StoreError,
    StudyInfo,
    utc_now,
)
from motionscope.engine.rating.store_studies import StudyTables
from motionscope.engine.rating.transaction import Transaction


class RatingWrites(StudyTables):
    """Submitting ratings: each one a new revision of its assignment, never an overwrite."""

    #: The transaction ``stage_many`` left open for ``commit_staged``.
    _staged: Transaction | None = None

    def submit(
        self,
        assignment_id: int,
        ratings: Mapping[str, Mapping[str, Any]],
        *,
        preference: str | None = None,
        time_spent_s: float = 0.0,
        started_at: str | None = None,
        app_version: str,
        client: str = "desktop",
        comment: str = "",
        rater: str | None = None,
        submitted_at: str | None = None,
        client_key: str | None = None,
    ) -> int:
        """Validate and commit one rating of an assignment; return its revision number.

        ``ratings`` maps each shown side ("left", and "right" when the trial has two motions)
        to ``{"labels": {dimension: label}, "score": 1..10}``. ``rater``, when given, must own
        the assignment (the web server passes the signed-in rater). ``submitted_at`` defaults
        to now (an import keeps the original time). ``client_key`` names the submission for the
        client that sent it: a retry with the same key (its answer was lost) returns the stored
        revision instead of adding one. Raises ``RatingError``
        naming the field for anything incomplete or invalid; nothing is stored then.
        """
        a, clean, time_spent_s, started_at, comment = self._checked(
            assignment_id, ratings, preference, time_spent_s, started_at, comment, rater
        )
        if client_key is not None and not (
            isinstance(client_key, str) and 0 < len(client_key) <= 128 and validation.is_valid_unicode(client_key)
        ):
            raise RatingError("client_key: must be 1-128 characters of text")
        with self._tx():
            if client_key is not None:
                stored = self.db.execute(
                    "SELECT id, revision, preference, comment, time_spent_s, started_at"
                    " FROM submissions WHERE assignment_id = ? AND client_key = ?",
                    (assignment_id, client_key),
                ).fetchone()
                if stored:
                    self._same_as_stored(stored, clean, preference, comment, time_spent_s, started_at)
                    return int(stored["revision"])
            revision = (
                1
                + self.db.execute(
                    "SELECT coalesce(max(revision), 0) FROM submissions WHERE assignment_id = ?", (assignment_id,)
                ).fetchone()[0]
            )
            sub_id = self.db.execute(
                "INSERT INTO submissions (assignment_id, revision, preference, comment, time_spent_s, started_at,"
                " submitted_at, app_version, client, client_key) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    assignment_id,
                    revision,
                    preference,
                    comment,
                    time_spent_s,
                    started_at,
                    submitted_at or utc_now(),
                    str(app_version),
                    client,
                    client_key,
                ),
            ).lastrowid
            for side, (labels, score) in clean.items():
                self.db.execute(
                    "INSERT INTO ratings (submission_id, sequence_id, side, score, labels_json) VALUES (?, ?, ?, ?, ?)",
                    (sub_id, a.sequence_id(side), side, score, json.dumps(labels)),
                )
        return revision

    def submit_many(self, requests: list[Mapping[str, Any]]) -> list[int | Exception]:
        """Several ``submit`` calls (each a dict of its arguments) committed in one transaction.

        One disk sync for the lot: the web server's writer batches the ratings that arrive
        together, so fifty raters submitting at once wait for one commit, not fifty. Each
        result is the revision, or the ``RatingError`` / ``StoreError`` that refused that
        request (nothing of it stored), or another exception its insert raised (rolled back to
        its own savepoint); all accepted ones are committed when this returns.
        """
        results = self.stage_many(requests)
        self.commit_staged()
        return results

    def stage_many(self, requests: list[Mapping[str, Any]]) -> list[int | Exception]:
        """``submit_many`` up to its commit: every request validated and written inside one
        open transaction (the write lock taken, as ``submit`` takes it), nothing committed
        yet. Finish with ``commit_staged``, which may run on another thread (with
        ``check_same_thread=False``): the web server stages on its event loop, and a worker
        thread waits for the disk while the loop goes on answering."""
        if self._staged is not None:
            raise StoreError(f"{self.path}: a staged group of ratings is not committed yet")
        tx = self._tx().begin()
        results: list[int | Exception] = []
        try:
            for request in requests:
                try:
                    results.append(self.submit(**request))
                except (RatingError, StoreError) as err:
                    results.append(err)
                except Exception as err:  # rolled back to its savepoint: the others stay staged
                    if not self.db.in_transaction:  # SQLite ended the whole transaction (I/O error, full disk)
                        raise
                    results.append(err)
        except BaseException:
            if self.db.in_transaction:
                tx.end(failed=True)
            raise
        self._staged = tx
        return results

    def commit_staged(self) -> None:
        """Commit what ``stage_many`` wrote (one disk sync). If the commit fails, nothing of
        it is stored and the error is raised."""
        tx, self._staged = self._staged, None
        if tx is None:
            raise StoreError(f"{self.path}: no staged ratings to commit")
        tx.end(failed=False)

    def _same_as_stored(
        self,
        stored: sqlite3.Row,
        clean: dict,
        preference: str | None,
        comment: str,
        time_spent_s: float,
        started_at: str | None,
    ) -> None:
        """Raise ``ClientKeyConflict`` unless the stored submission ``stored`` (a row) holds
        what this request holds: a retry of one rating, not a new rating under an old key."""
        sides = {
            r["side"]: (json.loads(r["labels_json"]), r["score"])
            for r in self.db.execute(
                "SELECT side, labels_json, score FROM ratings WHERE submission_id = ?", (stored["id"],)
            )
        }
        if (
            sides != clean
            or stored["preference"] != preference
            or stored["comment"] != comment
            or stored["time_spent_s"] != time_spent_s
            or stored["started_at"] != started_at
        ):
            raise ClientKeyConflict(
                f"this Idempotency-Key already names revision {stored['revision']} of this "
                "trial, with other content: a new rating needs a new key (nothing stored)"
            )

    def check_submission(
        self,
        assignment_id: int,
        ratings: Mapping[str, Mapping[str, Any]],
        *,
        preference: str | None = None,
        time_spent_s: float = 0.0,
        started_at: str | None = None,
        comment: str = "",
        rater: str | None = None,
        assignment: Assignment | None = None,
        study: StudyInfo | None = None,
    ) -> dict[str, Any]:
        """Every check ``submit`` makes, without writing: raises ``RatingError`` naming the
        field (``StoreError`` for an unknown assignment), else returns the fields as ``submit``
        stores them (``time_spent_s`` a float, ``started_at`` in UTC). The web server checks a
        rating here before it joins a group commit, so no value can fail the group; it passes
        the ``assignment`` and its ``study``, which it has read already."""
        _, _, time_spent_s, started_at, comment = self._checked(
            assignment_id, ratings, preference, time_spent_s, started_at, comment, rater, assignment, study
        )
        return {"time_spent_s": time_spent_s, "started_at": started_at, "comment": comment}

    def _checked(
        self,
        assignment_id: int,
        ratings: Mapping[str, Mapping[str, Any]],
        preference: str | None,
        time_spent_s: Any,
        started_at: Any,
        comment: Any,
        rater: str | None,
        a: Assignment | None = None,
        study: StudyInfo | None = None,
    ) -> tuple:
        if a is None or a.id != assignment_id:
            a = self.assignment(assignment_id)
        if study is None:
            study = self.study_of_assignment(assignment_id)
        if rater is not None and rater != a.rater:
            raise RatingError(f"assignment {assignment_id} belongs to another rater")
        try:
            clean = validation.check_ratings(a.sides, a.multi_action, study.rubric, ratings, preference)
            time_spent_s, started_at = validation.time_spent(time_spent_s), validation.started_at(started_at)
            comment = validation.text(comment, "comment")
        except ValueError as err:  # (a RubricError too)
            raise RatingError(str(err)) from None
        return a, clean, time_spent_s, started_at, comment
