"""The rating store's studies: motions (deduplicated by content), studies with their items,
sequences and design, raters, and each rater's assignments. ``Store`` is built on it."""

from __future__ import annotations

import json
import sqlite3
from typing import Any, Sequence

from motionscope.engine.motion import Motion
from motionscope.engine.rating.judges.base import motion_content_hash
from motionscope.engine.rating.rubric import Rubric
from motionscope.engine.rating.store_connection import StoreConnection
from motionscope.engine.rating.store_records import (
    Assignment,
    StoreError,
    StudyInfo,
    meta_json,
    motion_from_blob,
    motion_to_blob,
    utc_now,
)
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


class StudyTables(StoreConnection):
    """Reading and writing what a study is made of (everything but its ratings and judges)."""

    # -------------------------------------------------------------- motions
    def put_motion(self, motion: Motion) -> int:
        digest = motion_content_hash(motion)
        row = self.db.execute("SELECT id FROM motions WHERE content_hash = ?", (digest,)).fetchone()
        if row:
            return int(row[0])
        cur = self.db.execute(
            "INSERT INTO motions (content_hash, fps, num_frames, data, meta_json) VALUES (?, ?, ?, ?, ?)",
            (digest, float(motion.fps), motion.num_frames, motion_to_blob(motion), meta_json(motion.meta)),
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

    def rater_name(self, study_id: int, rater_id: int) -> str | None:
        """The name of rater ``rater_id`` of study ``study_id`` (None: no such rater there)."""
        row = self.db.execute("SELECT name FROM raters WHERE id = ? AND study_id = ?", (rater_id, study_id)).fetchone()
        return str(row[0]) if row else None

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


def _limit(limit: int | None) -> int:
    return -1 if limit is None else max(int(limit), 0)  # SQLite: LIMIT -1 is no limit
