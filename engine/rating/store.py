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
"""

from __future__ import annotations

import hashlib
import io
import json
import secrets
import sqlite3
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from motionscope.engine.motion import PARAM_FIELDS, Motion
from motionscope.engine.rating import validation
from motionscope.engine.rating.judges.base import Assessment, motion_content_hash
from motionscope.engine.rating.rubric import Rubric
from motionscope.engine.rating.schema import MIGRATIONS, SCHEMA_VERSION
from motionscope.engine.rating.study import (
    DEFAULT_REPEAT_GAP,
    StudyDesign,
    StudyError,
    StudySpec,
    Trial,
    core_item_keys,
    plan_assignments,
    plan_rater_trials,
)
from motionscope.engine.rating.transaction import Transaction
from motionscope.engine.rating.validation import PREFERENCES, SCORE_RANGE, SIDES  # noqa: F401  (the store's API)


class StoreError(ValueError):
    """The store file is missing, not a motionscope store, or a lookup failed."""


class RatingError(ValueError):
    """A submitted rating is incomplete or invalid; the message names the field."""


class ClientKeyConflict(RatingError):
    """A submission's ``client_key`` names a stored rating with other content (a client that
    reuses its keys): nothing is stored, the stored rating stays."""


def utc_now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


# ---------------------------------------------------------------------------- rows
@dataclass(frozen=True)
class StudyInfo:
    id: int
    name: str
    description: str
    rubric: Rubric
    seed: int
    raters_per_item: int | None
    created_at: str


@dataclass(frozen=True)
class Assignment:
    id: int
    rater: str
    position: int
    item_id: int
    item_key: str
    prompt: str
    category: str
    family: str
    actions: tuple[str, ...]
    left_sequence_id: int
    right_sequence_id: int | None
    revision: int  #: latest submitted revision, 0 when not rated yet

    @property
    def multi_action(self) -> bool:
        return len(self.actions) > 1

    @property
    def sides(self) -> tuple[str, ...]:
        return SIDES if self.right_sequence_id is not None else SIDES[:1]

    def sequence_id(self, side: str) -> int | None:
        return self.left_sequence_id if side == "left" else self.right_sequence_id


def motion_to_blob(motion: Motion) -> bytes:
    arrays = {n: getattr(motion, n) for n in PARAM_FIELDS + ("betas", "joints") if getattr(motion, n) is not None}
    if motion.joints is not None:
        arrays["joint_ids"] = np.asarray(motion.joint_ids, np.int64)
    buf = io.BytesIO()
    np.savez_compressed(buf, fps=np.float64(motion.fps), **arrays)
    return buf.getvalue()


def motion_from_blob(blob: bytes, meta: dict | None = None) -> Motion:
    with np.load(io.BytesIO(blob)) as data:
        kwargs = {k: data[k] for k in data.files if k not in ("fps", "joint_ids")}
        ids = tuple(int(i) for i in data["joint_ids"]) if "joint_ids" in data.files else None
        return Motion(fps=float(data["fps"]), joint_ids=ids, meta=dict(meta or {}), **kwargs)


def _json_meta(meta: Mapping[str, Any]) -> str:
    def clean(v: Any) -> Any:
        if isinstance(v, (str, int, float, bool)) or v is None:
            return v
        if isinstance(v, np.generic):
            return v.item()
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        if isinstance(v, Mapping):
            return {str(k): clean(x) for k, x in v.items()}
        return str(v)

    return json.dumps(clean(dict(meta)))


# ---------------------------------------------------------------------------- store
class Store:
    """One open rating store. Not shared across threads; each process opens its own."""

    def __init__(self, path: str | Path, create: bool = False, timeout_s: float = 60.0, check_same_thread: bool = True):
        """``check_same_thread=False`` lets threads take turns with the connection (never at
        once): the web server stages a group commit on its event loop and a worker thread
        waits for the disk (``stage_many``, ``commit_staged``)."""
        self.path = Path(path)
        if not create and not self.path.exists():
            raise StoreError(f"{self.path}: no such rating store (create one with `motionscope study create`)")
        try:
            self.timeout_s = timeout_s
            self._rubrics: dict[str, Rubric] = {}
            # reads wait up to timeout_s for a lock; the write lock is waited for by Transaction
            self.db = sqlite3.connect(
                str(self.path), timeout=timeout_s, isolation_level=None, check_same_thread=check_same_thread
            )
            self._staged: Transaction | None = None
            self.db.row_factory = sqlite3.Row
            self.db.execute("PRAGMA journal_mode = WAL")
            self.db.execute("PRAGMA synchronous = FULL")
            self.db.execute("PRAGMA foreign_keys = ON")
            self._migrate()
        except sqlite3.DatabaseError as err:
            raise StoreError(f"{self.path}: not a motionscope rating store ({err})") from None

    # -------------------------------------------------------------- plumbing
    def close(self) -> None:
        self.db.close()

    def __enter__(self) -> "Store":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _tx(self):
        return Transaction(self.db, self.timeout_s)

    @property
    def schema_version(self) -> int:
        return int(self.db.execute("PRAGMA user_version").fetchone()[0])

    def _migrate(self) -> None:
        if self.schema_version == SCHEMA_VERSION:
            return
        with self._tx():
            version = self.schema_version  # re-read under the write lock: another process may have migrated
            if version > SCHEMA_VERSION:
                raise StoreError(
                    f"{self.path}: schema version {version} is newer than this motionscope "
                    f"understands ({SCHEMA_VERSION}); upgrade motionscope"
                )
            if version == 0 and self.db.execute("SELECT count(*) FROM sqlite_master WHERE type='table'").fetchone()[0]:
                raise StoreError(f"{self.path}: an SQLite file, but not a motionscope rating store")
            for v in range(version, SCHEMA_VERSION):
                for statement in MIGRATIONS[v].split(";"):
                    if statement.strip():
                        self.db.execute(statement)
            self.db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")

    def integrity_check(self) -> str:
        return self.db.execute("PRAGMA integrity_check").fetchone()[0]

    # -------------------------------------------------------------- motions
    def put_motion(self, motion: Motion) -> int:
        digest = motion_content_hash(motion)
        row = self.db.execute("SELECT id FROM motions WHERE content_hash = ?", (digest,)).fetchone()
        if row:
            return int(row[0])
        cur = self.db.execute(
            "INSERT INTO motions (content_hash, fps, num_frames, data, meta_json) VALUES (?, ?, ?, ?, ?)",
            (digest, float(motion.fps), motion.num_frames, motion_to_blob(motion), _json_meta(motion.meta)),
        )
        return int(cur.lastrowid)

    def motion(self, motion_id: int) -> Motion:
        row = self.db.execute("SELECT data, meta_json FROM motions WHERE id = ?", (motion_id,)).fetchone()
        if row is None:
            raise StoreError(f"{self.path}: no motion {motion_id}")
        return motion_from_blob(row["data"], json.loads(row["meta_json"]))

    def motion_ids(self, limit: int | None = None) -> list[int]:
        """Ids of the stored motions, oldest first (at most ``limit``)."""
        return [r[0] for r in self.db.execute("SELECT id FROM motions ORDER BY id LIMIT ?", (_limit(limit),))]

    def sequence_ids(self, limit: int | None = None) -> list[int]:
        """Ids of every study's sequences, oldest first (at most ``limit``)."""
        return [r[0] for r in self.db.execute("SELECT id FROM sequences ORDER BY id LIMIT ?", (_limit(limit),))]

    def sequence_motion(self, sequence_id: int, blind: bool = False) -> Motion:
        """The motion of a sequence. ``blind=True`` drops its metadata (segment labels, the
        degradation applied, its source...): what a rating screen may show a rater."""
        row = self.db.execute("SELECT motion_id FROM sequences WHERE id = ?", (sequence_id,)).fetchone()
        if row is None:
            raise StoreError(f"{self.path}: no sequence {sequence_id}")
        motion = self.motion(int(row[0]))
        if blind:
            motion.meta = {}
        return motion

    # -------------------------------------------------------------- studies
    def create_study(self, spec: StudySpec) -> StudyInfo:
        """Store ``spec`` with its motions, its design (gold labels, the planned overlap,
        repeats) and every rater's planned assignments."""
        spec.validate()
        trials = plan_assignments(spec)
        core = core_item_keys(spec.items, spec.core_items, spec.seed)
        now = utc_now()
        with self._tx():
            if self.db.execute("SELECT 1 FROM studies WHERE name = ?", (spec.name,)).fetchone():
                raise StoreError(f"{self.path}: a study named '{spec.name}' already exists")
            study_id = self.db.execute(
                "INSERT INTO studies (name, description, rubric_json, rubric_id, seed, raters_per_item, created_at,"
                " design_json) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    spec.name,
                    spec.description,
                    spec.rubric.to_json(),
                    spec.rubric.identity,
                    int(spec.seed),
                    spec.split_raters_per_item,
                    now,
                    json.dumps(spec.design),
                ),
            ).lastrowid
            seq_ids: dict[tuple[str, str], int] = {}
            item_ids: dict[str, int] = {}
            for it in spec.items:
                item_id = self.db.execute(
                    "INSERT INTO items (study_id, key, prompt, category, family, actions_json, core)"
                    " VALUES (?, ?, ?, ?, ?, ?, ?)",
                    (
                        study_id,
                        it.key,
                        it.prompt,
                        it.category,
                        it.family,
                        json.dumps(list(it.actions)),
                        int(it.key in core),
                    ),
                ).lastrowid
                item_ids[it.key] = item_id
                for method, motion in sorted(it.motions.items()):
                    gold = it.gold.get(method)
                    seq_ids[(it.key, method)] = self.db.execute(
                        "INSERT INTO sequences (item_id, method, motion_id, gold_json) VALUES (?, ?, ?, ?)",
                        (item_id, method, self.put_motion(motion), json.dumps(dict(gold)) if gold else None),
                    ).lastrowid
            rater_ids = {
                name: self.db.execute(
                    "INSERT INTO raters (study_id, name, created_at) VALUES (?, ?, ?)", (study_id, name, now)
                ).lastrowid
                for name in spec.raters
            }
            self._insert_trials(trials, rater_ids, item_ids, seq_ids)
        return self.study(spec.name)

    def _insert_trials(
        self,
        trials: Sequence[Trial],
        rater_ids: dict[str, int],
        item_ids: dict[str, int],
        seq_ids: dict[tuple[str, str], int],
    ) -> None:
        """Insert planned trials (each rater's in position order, so assignment ids follow the
        presentation order and say nothing about which trials are repeats)."""
        ids: dict[tuple[str, int], int] = {}
        for t in sorted(trials, key=lambda t: (rater_ids[t.rater], t.position)):
            ids[(t.rater, t.position)] = self.db.execute(
                "INSERT INTO assignments (rater_id, position, item_id, left_sequence_id, right_sequence_id, repeat_of)"
                " VALUES (?, ?, ?, ?, ?, ?)",
                (
                    rater_ids[t.rater],
                    t.position,
                    item_ids[t.item_key],
                    seq_ids[(t.item_key, t.left)],
                    seq_ids[(t.item_key, t.right)] if t.right else None,
                    ids[(t.rater, t.repeat_of)] if t.repeat_of is not None else None,
                ),
            ).lastrowid

    def _study_from_row(self, row: sqlite3.Row) -> StudyInfo:
        # parsed once per text (a Rubric is immutable): the web server reads the study on every request
        rubric = self._rubrics.get(row["rubric_json"])
        if rubric is None:
            rubric = Rubric.from_json(row["rubric_json"], source=f"{self.path}: study '{row['name']}' rubric")
            self._rubrics[row["rubric_json"]] = rubric
        return StudyInfo(
            row["id"], row["name"], row["description"], rubric, row["seed"], row["raters_per_item"], row["created_at"]
        )

    def studies(self) -> list[StudyInfo]:
        return [self._study_from_row(r) for r in self.db.execute("SELECT * FROM studies ORDER BY id")]

    def study(self, name: str | None = None) -> StudyInfo:
        """The study called ``name``; with None, the store's only study."""
        studies = self.studies()
        if name is None:
            if len(studies) != 1:
                names = ", ".join(s.name for s in studies) or "none"
                raise StoreError(f"{self.path}: holds {len(studies)} studies ({names}); name one with --study")
            return studies[0]
        for s in studies:
            if s.name == name:
                return s
        raise StoreError(f"{self.path}: no study named '{name}' (has: {', '.join(s.name for s in studies) or 'none'})")

    def items(self, study_id: int) -> list[dict[str, Any]]:
        rows = self.db.execute("SELECT * FROM items WHERE study_id = ? ORDER BY id", (study_id,))
        return [dict(r) | {"actions": tuple(json.loads(r["actions_json"]))} for r in rows]

    def sequences(self, study_id: int) -> list[dict[str, Any]]:
        """Every sequence with its item's fields: id, method, motion_id, item_id, key, prompt,
        category, family, actions."""
        rows = self.db.execute(
            "SELECT s.id, s.method, s.motion_id, s.item_id, i.key, i.prompt, i.category, i.family, i.actions_json"
            " FROM sequences s JOIN items i ON i.id = s.item_id WHERE i.study_id = ? ORDER BY s.id",
            (study_id,),
        )
        return [dict(r) | {"actions": tuple(json.loads(r["actions_json"]))} for r in rows]

    def study_design(self, study_id: int) -> StudyDesign:
        """The study's design: the planned overlap, gold labels, which trials are repeats. For
        the analyses and the study report; no rating screen reads it."""
        row = self.db.execute("SELECT raters_per_item, design_json FROM studies WHERE id = ?", (study_id,)).fetchone()
        if row is None:
            raise StoreError(f"{self.path}: no study {study_id}")
        design = json.loads(row["design_json"] or "{}")
        items = self.db.execute("SELECT key, core FROM items WHERE study_id = ?", (study_id,)).fetchall()
        gold_rows = self.db.execute(
            "SELECT s.id, i.key, s.gold_json FROM sequences s JOIN items i ON i.id = s.item_id"
            " WHERE i.study_id = ? AND s.gold_json IS NOT NULL",
            (study_id,),
        ).fetchall()
        repeats = self.db.execute(
            "SELECT a.id, a.repeat_of FROM assignments a JOIN raters r ON r.id = a.rater_id"
            " WHERE r.study_id = ? AND a.repeat_of IS NOT NULL",
            (study_id,),
        ).fetchall()
        return StudyDesign(
            core_items=int(design.get("core_items", 0)),
            repeats=int(design.get("repeats", 0)),
            repeat_gap=int(design.get("repeat_gap", DEFAULT_REPEAT_GAP)),
            raters_per_item=row["raters_per_item"],
            core=frozenset(r["key"] for r in items if r["core"]),
            gold_items=frozenset(r["key"] for r in gold_rows),
            gold={int(r["id"]): json.loads(r["gold_json"]) for r in gold_rows},
            repeat_of={int(r["id"]): int(r["repeat_of"]) for r in repeats},
        )

    # -------------------------------------------------------------- raters and assignments
    def raters(self, study_id: int) -> list[str]:
        return [r[0] for r in self.db.execute("SELECT name FROM raters WHERE study_id = ? ORDER BY id", (study_id,))]

    def add_rater(self, study_id: int, name: str) -> None:
        """Enrol a rater after creation: they see every item, in their own seeded order, with
        the study's repeats."""
        name = name.strip()
        if not name:
            raise StoreError("rater name must not be empty")
        study = next((s for s in self.studies() if s.id == study_id), None)
        if study is None:
            raise StoreError(f"{self.path}: no study {study_id}")
        with self._tx():
            if self.db.execute("SELECT 1 FROM raters WHERE study_id = ? AND name = ?", (study_id, name)).fetchone():
                raise StoreError(f"{self.path}: study '{study.name}' already has a rater '{name}'")
            index = self.db.execute("SELECT count(*) FROM raters WHERE study_id = ?", (study_id,)).fetchone()[0]
            rater_id = self.db.execute(
                "INSERT INTO raters (study_id, name, created_at) VALUES (?, ?, ?)", (study_id, name, utc_now())
            ).lastrowid
            seqs = self.sequences(study_id)
            by_item: dict[str, dict[str, int]] = {}
            item_id = {}
            for s in seqs:
                by_item.setdefault(s["key"], {})[s["method"]] = s["id"]
                item_id[s["key"]] = s["item_id"]
            design = self.study_design(study_id)
            try:
                trials = plan_rater_trials(
                    name,
                    index,
                    [(k, sorted(m)) for k, m in by_item.items()],
                    study.seed,
                    design.repeats,
                    design.repeat_gap,
                    design.gold_items,
                )
            except StudyError as err:
                raise StoreError(f"{self.path}: study '{study.name}': {err}") from None
            self._insert_trials(
                trials,
                {name: rater_id},
                item_id,
                {(k, m): sid for k, methods in by_item.items() for m, sid in methods.items()},
            )

    _ASSIGNMENT_SQL = (
        "SELECT a.id, r.name AS rater, a.position, a.item_id, i.key AS item_key, i.prompt, i.category,"
        " i.family, i.actions_json, a.left_sequence_id, a.right_sequence_id,"
        " coalesce((SELECT max(revision) FROM submissions s WHERE s.assignment_id = a.id), 0) AS revision"
        " FROM assignments a JOIN raters r ON r.id = a.rater_id JOIN items i ON i.id = a.item_id"
    )

    @staticmethod
    def _assignment(row: sqlite3.Row) -> Assignment:
        d = dict(row)
        d["actions"] = tuple(json.loads(d.pop("actions_json")))
        return Assignment(**d)

    def assignments(self, study_id: int, rater: str) -> list[Assignment]:
        """The rater's assignments in presentation order (``StoreError`` for an unknown rater)."""
        if not self.db.execute("SELECT 1 FROM raters WHERE study_id = ? AND name = ?", (study_id, rater)).fetchone():
            raise StoreError(f"{self.path}: no rater '{rater}' in this study (has: {', '.join(self.raters(study_id))})")
        rows = self.db.execute(
            self._ASSIGNMENT_SQL + " WHERE r.study_id = ? AND r.name = ? ORDER BY a.position", (study_id, rater)
        )
        return [self._assignment(r) for r in rows]

    def progress(self, study_id: int, rater: str) -> tuple[int, int]:
        """(rated, total): how many of ``rater``'s assignments have a submission, of how many."""
        row = self.db.execute(
            "SELECT count(*), coalesce(sum(EXISTS (SELECT 1 FROM submissions s WHERE s.assignment_id = a.id)), 0)"
            " FROM assignments a JOIN raters r ON r.id = a.rater_id WHERE r.study_id = ? AND r.name = ?",
            (study_id, rater),
        ).fetchone()
        return int(row[1]), int(row[0])

    def trial_states(self, study_id: int, rater: str) -> list[tuple[int, int, int | None, int]]:
        """``rater``'s assignments in presentation order as (id, left sequence id, right sequence
        id or None, latest revision or 0): a list to show, without the items (``assignments``
        costs ~10x more: ~0.9 ms for 100 trials, which a web server pays on every request)."""
        return [
            tuple(r)
            for r in self.db.execute(
                "SELECT a.id, a.left_sequence_id, a.right_sequence_id,"
                " coalesce((SELECT max(revision) FROM submissions s WHERE s.assignment_id = a.id), 0)"
                " FROM assignments a JOIN raters r ON r.id = a.rater_id WHERE r.study_id = ? AND r.name = ?"
                " ORDER BY a.position",
                (study_id, rater),
            )
        ]

    def assignment(self, assignment_id: int) -> Assignment:
        row = self.db.execute(self._ASSIGNMENT_SQL + " WHERE a.id = ?", (assignment_id,)).fetchone()
        if row is None:
            raise StoreError(f"{self.path}: no assignment {assignment_id}")
        return self._assignment(row)

    def study_of_assignment(self, assignment_id: int) -> StudyInfo:
        row = self.db.execute(
            "SELECT st.* FROM assignments a JOIN raters r ON r.id = a.rater_id"
            " JOIN studies st ON st.id = r.study_id WHERE a.id = ?",
            (assignment_id,),
        ).fetchone()
        if row is None:
            raise StoreError(f"{self.path}: no assignment {assignment_id}")
        return self._study_from_row(row)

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

    # -------------------------------------------------------------- ratings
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
        score, labels, preference, time spent, timestamps, app version, client, assignment id
        and ``repeat_of`` (the assignment a repeat trial repeats, else None)."""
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
            " sub.app_version, sub.client, a.id AS assignment_id, a.repeat_of"
            " FROM ratings rt JOIN submissions sub ON sub.id = rt.submission_id"
            " JOIN assignments a ON a.id = sub.assignment_id JOIN raters r ON r.id = a.rater_id"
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


def _limit(limit: int | None) -> int:
    return -1 if limit is None else max(int(limit), 0)  # SQLite: LIMIT -1 is no limit
