"""The rating store: one SQLite file (WAL mode) holding studies, motions and every rating.

Guarantees the rating screens (desktop and web) rely on:

- ``submit`` validates a rating against the study's rubric and commits it (``synchronous =
  FULL``) before it returns; a process killed right after loses nothing it was told was saved.
- A changed rating is a new *revision* (1, 2, ...) of the same assignment, never an overwrite;
  analyses use the latest revision, the history stays.
- Many processes may write at once: every write is one ``BEGIN IMMEDIATE`` transaction and
  waits (short randomised retries, up to ``timeout_s``) for the others instead of failing.
- The schema is versioned (``PRAGMA user_version``); opening an older store migrates it in
  place, a newer one is refused with a message.

Tables: ``studies`` (rubric JSON, seed, raters per item), ``motions`` (npz blobs, deduplicated
by content hash), ``items``, ``sequences`` (item x method -> motion), ``raters``,
``assignments`` (rater, presentation position, item, left and right sequence),
``submissions`` (one per revision: preference, time spent, timestamps, app version, client),
``ratings`` (per side of a submission: rubric labels and the 1-10 score), and
``judge_assessments``.

The code is in layers, one idea each: ``store_records.py`` (errors, rows, motion blobs),
``store_connection.py`` (opening, migrating, transactions), ``store_studies.py`` (motions,
studies, raters, assignments), ``store_submit.py`` (the rating write path and idempotency) and
this module (``Store``: reading ratings back, invitations, judge assessments). Import every
name from here.
"""

from __future__ import annotations

import hashlib
import json
import secrets
from typing import Any

from motionscope.engine.rating.judges.base import Assessment
from motionscope.engine.rating.schema import MIGRATIONS, SCHEMA_VERSION  # noqa: F401  (the store's API)
from motionscope.engine.rating.store_records import (  # noqa: F401  (the store's API)
    Assignment,
    ClientKeyConflict,
    RatingError,
    StoreError,
    StudyInfo,
    motion_from_blob,
    motion_to_blob,
    utc_now,
)
from motionscope.engine.rating.store_submit import RatingWrites
from motionscope.engine.rating.validation import PREFERENCES, SCORE_RANGE, SIDES  # noqa: F401  (the store's API)


class Store(RatingWrites):
    """One open rating store. Not shared across threads; each process opens its own.

    ``Store(path, create=False, timeout_s=60.0, check_same_thread=True)``: see
    ``StoreConnection``."""

    def __enter__(self) -> "Store":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -------------------------------------------------------------- invitations (web page)
    def create_invite(self, study_id: int, rater: str) -> str:
        """A new sign-in token for ``rater`` (``secrets.token_urlsafe(32)``: 256 random bits).

        The token itself is returned once and never stored, only its SHA-256.
        """
        row = self.db.execute("SELECT id FROM raters WHERE study_id = ? AND name = ?", (study_id, rater)).fetchone()
        if row is None:
            raise StoreError(f"{self.path}: no rater '{rater}' in this study (has: {', '.join(self.raters(study_id))})")
        token = secrets.token_urlsafe(32)
        with self._tx():
            self.db.execute(
                "INSERT INTO invites (rater_id, token_sha256, created_at) VALUES (?, ?, ?)",
                (row[0], _token_digest(token), utc_now()),
            )
        return token

    def revoke_invites(self, study_id: int, rater: str) -> int:
        """Revoke every live token of ``rater``; returns how many were live."""
        with self._tx():
            return self.db.execute(
                "UPDATE invites SET revoked_at = ? WHERE revoked_at IS NULL AND rater_id ="
                " (SELECT id FROM raters WHERE study_id = ? AND name = ?)",
                (utc_now(), study_id, rater),
            ).rowcount

    def rater_for_token(self, token: str) -> tuple[int, str] | None:
        """(study id, rater name) a live token signs in as, or None (unknown or revoked)."""
        if not isinstance(token, str) or not token:
            return None
        row = self.db.execute(
            "SELECT r.study_id, r.name FROM invites v JOIN raters r ON r.id = v.rater_id"
            " WHERE v.token_sha256 = ? AND v.revoked_at IS NULL",
            (_token_digest(token),),
        ).fetchone()
        return (int(row[0]), str(row[1])) if row else None

    # -------------------------------------------------------------- ratings read back
    def submission(self, assignment_id: int, revision: int | None = None) -> dict[str, Any] | None:
        """A submitted rating (the latest revision by default) with its per-side ratings."""
        q = "SELECT * FROM submissions WHERE assignment_id = ?"
        args: tuple = (assignment_id,)
        if revision is None:
            q += " ORDER BY revision DESC LIMIT 1"
        else:
            q += " AND revision = ?"
            args += (revision,)
        sub = self.db.execute(q, args).fetchone()
        if sub is None:
            return None
        out = dict(sub)
        out["ratings"] = {
            r["side"]: {"labels": json.loads(r["labels_json"]), "score": r["score"], "sequence_id": r["sequence_id"]}
            for r in self.db.execute("SELECT * FROM ratings WHERE submission_id = ?", (sub["id"],))
        }
        return out

    def rating_rows(self, study_id: int, latest_only: bool = True) -> list[dict[str, Any]]:
        """One flat row per rated motion: study, rater, item, method, side, position, revision,
        score, labels, preference, time spent, timestamps, app version, client, assignment id,
        ``repeat_of`` (the assignment a repeat trial repeats, else None), ``repeat_of_position``
        (that assignment's position in the rater's list) and ``gold`` (1 where the rated motion
        has known labels, else 0)."""
        latest = (
            (
                " AND sub.revision = (SELECT max(revision) FROM submissions s2"
                " WHERE s2.assignment_id = sub.assignment_id)"
            )
            if latest_only
            else ""
        )
        rows = self.db.execute(
            "SELECT st.name AS study, r.name AS rater, i.key AS item, i.prompt, i.category, i.family,"
            " sq.method, sq.id AS sequence_id, rt.side, a.position, sub.revision, rt.score, rt.labels_json,"
            " sub.preference, sub.comment, sub.time_spent_s, sub.started_at, sub.submitted_at,"
            " sub.app_version, sub.client, a.id AS assignment_id, a.repeat_of, orig.position AS repeat_of_position,"
            " (sq.gold_json IS NOT NULL) AS gold"
            " FROM ratings rt JOIN submissions sub ON sub.id = rt.submission_id"
            " JOIN assignments a ON a.id = sub.assignment_id JOIN raters r ON r.id = a.rater_id"
            " LEFT JOIN assignments orig ON orig.id = a.repeat_of"
            " JOIN sequences sq ON sq.id = rt.sequence_id JOIN items i ON i.id = sq.item_id"
            " JOIN studies st ON st.id = r.study_id WHERE st.id = ?"
            + latest
            + " ORDER BY r.id, a.position, sub.revision, rt.side",
            (study_id,),
        )
        out = []
        for row in rows:
            d = dict(row)
            d["labels"] = json.loads(d.pop("labels_json"))
            out.append(d)
        return out

    def submission_count(self) -> int:
        """How many submissions (revisions) the store holds, of every study."""
        return int(self.db.execute("SELECT count(*) FROM submissions").fetchone()[0])

    def submission_keys(self) -> list[tuple[str, int, int]]:
        """(rater name, assignment id, revision) of every stored submission, of every study,
        in that order: what a test or benchmark checks was stored exactly once."""
        rows = self.db.execute(
            "SELECT r.name, sub.assignment_id, sub.revision FROM submissions sub"
            " JOIN assignments a ON a.id = sub.assignment_id JOIN raters r ON r.id = a.rater_id"
            " LEFT JOIN assignments orig ON orig.id = a.repeat_of"
            " ORDER BY r.name, sub.assignment_id, sub.revision"
        )
        return [(str(name), int(assignment_id), int(revision)) for name, assignment_id, revision in rows]

    # -------------------------------------------------------------- judges
    def add_assessment(self, sequence_id: int, assessment: Assessment) -> int:
        with self._tx():
            return int(
                self.db.execute(
                    "INSERT INTO judge_assessments (sequence_id, judge, judge_version, rubric_id, labels_json,"
                    " not_judged_json, score, rationale, details_json, created_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                    (
                        sequence_id,
                        assessment.judge,
                        assessment.judge_version,
                        assessment.rubric,
                        json.dumps(assessment.labels),
                        json.dumps(list(assessment.not_judged)),
                        float(assessment.score),
                        assessment.rationale,
                        json.dumps(assessment.details, default=str),
                        utc_now(),
                    ),
                ).lastrowid
            )

    def judges(self, study_id: int) -> list[str]:
        return [
            r[0]
            for r in self.db.execute(
                "SELECT DISTINCT ja.judge FROM judge_assessments ja JOIN sequences s ON s.id = ja.sequence_id"
                " JOIN items i ON i.id = s.item_id WHERE i.study_id = ? ORDER BY ja.judge",
                (study_id,),
            )
        ]

    def assessments(self, study_id: int, judge: str | None = None) -> list[dict[str, Any]]:
        """The latest assessment per (sequence, judge), with the sequence's item fields."""
        q = (
            "SELECT ja.*, s.method, i.key AS item, i.category, i.family FROM judge_assessments ja"
            " JOIN sequences s ON s.id = ja.sequence_id JOIN items i ON i.id = s.item_id"
            " WHERE i.study_id = ? AND ja.id = (SELECT max(id) FROM judge_assessments j2"
            " WHERE j2.sequence_id = ja.sequence_id AND j2.judge = ja.judge)"
        )
        args: tuple = (study_id,)
        if judge is not None:
            q += " AND ja.judge = ?"
            args += (judge,)
        out = []
        for row in self.db.execute(q + " ORDER BY ja.sequence_id", args):
            d = dict(row)
            d["labels"] = json.loads(d.pop("labels_json"))
            d["not_judged"] = json.loads(d.pop("not_judged_json"))
            d["details"] = json.loads(d.pop("details_json"))
            out.append(d)
        return out


def _token_digest(token: str) -> str:
    return hashlib.sha256(token.encode("utf-8")).hexdigest()
