"""Export and import of ratings (CSV or JSONL) and of judge assessments (JSONL).

A ratings file has one row per rated motion (a trial with two motions gives two rows):

    study, rater, item, prompt, category, family, method, side, position, revision, score,
    label_<dimension> (CSV; JSONL has a ``labels`` object), preference, comment,
    time_spent_s, started_at, submitted_at, app_version, client

Every revision is exported unless ``latest_only``. Import puts each (rater, position,
revision) group back as a submission of that rater's assignment at that position; the store
must hold the same study (same items, raters and seed, e.g. ``study create --demo`` with the
same options), and a row whose item or method does not match the assignment is refused with
its line. A submission already present (same assignment, revision and ``submitted_at``) is
skipped, so importing a file twice adds nothing.

No CSV text cell starts a spreadsheet formula: a cell that would begin with ``= + - @``, a
tab or a carriage return (a study's, rater's or prompt's name, a comment) is written after an
apostrophe, as spreadsheets themselves mark text, and so is one that begins with an
apostrophe; an import takes that one apostrophe off again, so the round trip is exact.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

from motionscope.engine.io.json_files import read_json_lines, read_text
from motionscope.engine.rating.store import RatingError, Store, StoreError

RATING_COLUMNS = (
    "study",
    "rater",
    "item",
    "prompt",
    "category",
    "family",
    "method",
    "side",
    "position",
    "revision",
    "score",
)
#: After the labels. ``gold``: 1 where the rated motion has known labels; ``repeat_of_position``:
#: the position of the trial a repeat shows again (empty for a first showing).
TRAILING_COLUMNS = (
    "preference",
    "comment",
    "time_spent_s",
    "started_at",
    "submitted_at",
    "app_version",
    "client",
    "gold",
    "repeat_of_position",
)
#: What a spreadsheet reads as the start of a formula (OWASP's list), and the apostrophe that marks text.
_FORMULA_START = ("=", "+", "-", "@", "\t", "\r", "'")


def csv_cell(value: Any) -> Any:
    """A value as written to a CSV cell: text that a spreadsheet would run as a formula (or
    that starts with the apostrophe) gets a leading apostrophe; numbers stay numbers."""
    if isinstance(value, str) and value.startswith(_FORMULA_START):
        return "'" + value
    return value


def csv_text(cell: str) -> str:
    """Inverse of ``csv_cell`` for a cell read back."""
    return cell[1:] if cell.startswith("'") else cell


def _format(path: Path) -> str:
    ext = path.suffix.lower()
    if ext not in (".csv", ".jsonl"):
        raise StoreError(f"{path}: must end in .csv or .jsonl")
    return ext[1:]


def _write_atomic(path: Path, text: str) -> None:
    from motionscope.engine.io import atomic_output

    with atomic_output(path) as handle:  # with the user's umask, like any file they write
        handle.write(text.encode("utf-8"))


def export_ratings(store: Store, study_name: str | None, path: str | Path, latest_only: bool = False) -> int:
    """Write the study's ratings to ``path`` (.csv or .jsonl); returns the number of rows."""
    path = Path(path)
    fmt = _format(path)
    study = store.study(study_name)
    rows = store.rating_rows(study.id, latest_only=latest_only)
    dims = list(study.rubric.keys)
    if fmt == "jsonl":
        keep = RATING_COLUMNS + ("labels",) + TRAILING_COLUMNS
        text = "".join(json.dumps({k: r[k] for k in keep}) + "\n" for r in rows)
    else:
        buf = io.StringIO()
        writer = csv.writer(buf)
        writer.writerow(RATING_COLUMNS + tuple(f"label_{d}" for d in dims) + TRAILING_COLUMNS)
        for r in rows:
            writer.writerow(
                [
                    csv_cell(v)
                    for v in [r[k] for k in RATING_COLUMNS]
                    + [r["labels"].get(d, "") for d in dims]
                    + ["" if r[k] is None else r[k] for k in TRAILING_COLUMNS]
                ]
            )
        text = buf.getvalue()
    _write_atomic(path, text)
    return len(rows)


def export_assessments(store: Store, study_name: str | None, path: str | Path, judge: str | None = None) -> int:
    """Write the latest assessment per (sequence, judge) as JSONL (the import format)."""
    path = Path(path)
    if path.suffix.lower() != ".jsonl":
        raise StoreError(f"{path}: assessments are exported as .jsonl")
    study = store.study(study_name)
    rows = store.assessments(study.id, judge)
    text = "".join(
        json.dumps(
            {
                "item": a["item"],
                "method": a["method"],
                "judge": a["judge"],
                "judge_version": a["judge_version"],
                "labels": a["labels"],
                "score": a["score"],
                "not_judged": a["not_judged"],
                "rationale": a["rationale"],
            }
        )
        + "\n"
        for a in rows
    )
    _write_atomic(path, text)
    return len(rows)


def _read_rows(path: Path, dims: list[str]) -> list[tuple[int, dict[str, Any]]]:
    if _format(path) == "jsonl":
        return read_json_lines(path, StoreError)
    out = []
    reader = csv.DictReader(io.StringIO(read_text(path, StoreError)))
    missing = [
        c
        for c in ("rater", "item", "method", "side", "position", "revision", "score")
        if c not in (reader.fieldnames or [])
    ]
    if missing:
        raise StoreError(f"{path}: missing column(s) {', '.join(missing)}")
    for n, row in enumerate(reader, 2):
        row = {k: csv_text(v) if isinstance(v, str) else v for k, v in row.items()}
        row["labels"] = {d: row.pop(f"label_{d}") for d in dims if row.get(f"label_{d}")}
        for k in [k for k in row if k.startswith("label_")]:
            row.pop(k)
        out.append((n, row))
    return out


def import_ratings(store: Store, study_name: str | None, path: str | Path) -> dict[str, int]:
    """Import a ratings file into the study; returns counts of added and skipped submissions."""
    path = Path(path)
    study = store.study(study_name)
    rows = _read_rows(path, list(study.rubric.keys))
    groups: dict[tuple[str, int, int], list[tuple[int, dict]]] = {}
    for n, row in rows:
        try:
            key = (str(row["rater"]), int(row["position"]), int(row["revision"]))
        except (KeyError, TypeError, ValueError):
            raise StoreError(f"{path}:{n}: needs rater, integer position and integer revision") from None
        groups.setdefault(key, []).append((n, row))
    assignments: dict[str, dict[int, Any]] = {}
    added = skipped = 0
    for (rater, position, revision), members in sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][2], kv[0][1])):
        line = members[0][0]
        if rater not in assignments:
            try:
                assignments[rater] = {a.position: a for a in store.assignments(study.id, rater)}
            except StoreError as err:
                raise StoreError(f"{path}:{line}: {err}") from None
        a = assignments[rater].get(position)
        if a is None:
            raise StoreError(f"{path}:{line}: rater '{rater}' has no assignment at position {position}")
        ratings = {}
        seq_method = {s["id"]: s["method"] for s in store.sequences(study.id) if s["item_id"] == a.item_id}
        for n, row in members:
            if row["item"] != a.item_key:
                raise StoreError(
                    f"{path}:{n}: rater '{rater}' position {position} is item '{a.item_key}' in this "
                    f"store, the file says '{row['item']}' (was the study created with the same seed?)"
                )
            side = row["side"]
            if side not in a.sides or seq_method.get(a.sequence_id(side)) != row["method"]:
                raise StoreError(f"{path}:{n}: method '{row['method']}' is not on the {side} of this assignment")
            try:
                score = int(row["score"])
            except (TypeError, ValueError):
                raise StoreError(f"{path}:{n}: score must be an integer, got {row['score']!r}") from None
            ratings[side] = {"labels": row.get("labels") or {}, "score": score}
        first = members[0][1]
        submitted_at = first.get("submitted_at") or None
        existing = store.submission(a.id, revision)
        if existing is not None and existing["submitted_at"] == submitted_at:
            skipped += 1
            continue
        try:
            store.submit(
                a.id,
                ratings,
                preference=first.get("preference") or None,
                time_spent_s=float(first.get("time_spent_s") or 0.0),
                started_at=first.get("started_at") or None,
                app_version=str(first.get("app_version") or "import"),
                client=str(first.get("client") or "import"),
                comment=str(first.get("comment") or ""),
                submitted_at=submitted_at,
            )
        except RatingError as err:
            raise StoreError(f"{path}:{line}: {err}") from None
        added += 1
    return {"added": added, "skipped": skipped}
