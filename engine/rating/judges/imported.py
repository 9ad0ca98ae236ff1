"""Assessments produced elsewhere, read from JSONL, so any judge's output can be analysed.

One JSON object per line::

    {"item": "p03-walk-then-wave", "method": "clean", "judge": "my-vlm", "judge_version": "2",
     "labels": {"correct": "all_correct", "order": "yes", "transition": "abrupt", "physical": "good"},
     "rationale": "...", "not_judged": []}

``item`` and ``method`` name a sequence of the study. ``labels`` are validated against the
study's rubric and scored by it; a line may instead (or also) give ``score`` (0..max_score) —
when both are given they must agree. ``judge_version``, ``rationale`` and ``not_judged`` are
optional. Blank lines and lines starting with ``#`` are skipped. Errors name the file and line.
This is also the format ``motionscope study export --what assessments`` writes.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping, Sequence

from motionscope.engine.rating.judges.base import Assessment, JudgeError
from motionscope.engine.rating.judges.registry import JudgeEntry
from motionscope.engine.io.json_files import read_json_lines
from motionscope.engine.rating.rubric import Rubric, RubricError

FIELDS = {
    "item",
    "method",
    "judge",
    "judge_version",
    "labels",
    "score",
    "rationale",
    "not_judged",
    "rubric",
    "details",
    "created_at",
    "study",
    "category",
    "family",
}


def read_assessments(
    path: str | Path, rubric: Rubric, actions: Mapping[str, Sequence[str]], methods: Mapping[str, Sequence[str]]
) -> list[tuple[str, str, Assessment]]:
    """(item key, method, Assessment) per line. ``actions``: item key -> its actions;
    ``methods``: item key -> its method names."""
    path = Path(path)
    out = []
    for number, rec in read_json_lines(path, JudgeError, comments=True):
        where = f"{path}:{number}"
        if not isinstance(rec, dict):
            raise JudgeError(f"{where}: each line must be a JSON object")
        unknown = set(rec) - FIELDS
        if unknown:
            raise JudgeError(f"{where}: unknown field(s) {sorted(unknown)}")
        for key in ("item", "method", "judge"):
            if not isinstance(rec.get(key), str) or not rec[key]:
                raise JudgeError(f"{where}: needs a string '{key}'")
        item, method = rec["item"], rec["method"]
        if item not in actions:
            raise JudgeError(f"{where}: the study has no item '{item}'")
        if method not in methods[item]:
            raise JudgeError(f"{where}: item '{item}' has no method '{method}' (has: {', '.join(methods[item])})")
        multi = len(actions[item]) > 1
        not_judged = tuple(rec.get("not_judged") or ())
        labels, score = rec.get("labels"), rec.get("score")
        if labels is None and score is None:
            raise JudgeError(f"{where}: needs 'labels' or 'score'")
        if score is not None and (
            isinstance(score, bool)
            or not isinstance(score, (int, float))
            or not math.isfinite(score)
            or not 0 <= score <= rubric.max_score
        ):
            raise JudgeError(f"{where}: 'score' must be a number in 0..{rubric.max_score:g}, got {score!r}")
        scored_labels: dict[str, str] = {}
        if labels is not None:
            try:
                scored = rubric.score(labels, multi, not_judged=not_judged, source=where)
            except RubricError as err:
                raise JudgeError(str(err)) from None
            if score is not None and abs(score - scored.score) > 1e-6:
                raise JudgeError(
                    f"{where}: 'score' {score:g} disagrees with the rubric score {scored.score:g} of its labels"
                )
            score, scored_labels = scored.score, scored.labels
        out.append(
            (
                item,
                method,
                Assessment(
                    judge=rec["judge"],
                    judge_version=str(rec.get("judge_version", "")),
                    rubric=rubric.identity,
                    labels=scored_labels,
                    score=float(score),
                    not_judged=not_judged,
                    rationale=str(rec.get("rationale", "")),
                    details={"imported_from": str(path), "line": number},
                ),
            )
        )
    if not out:
        raise JudgeError(f"{path}: no assessments in the file")
    return out


class ImportedAssessments:
    """The ``import`` judge: a study's assessments read from ``file`` (``read_assessments``)."""

    def __init__(self, file: str, rubric: Rubric):
        self.file, self.rubric = file, rubric

    def assess_study(self, sequences: Sequence[Mapping]) -> list[tuple[str, str, Assessment]]:
        actions = {s["key"]: s["actions"] for s in sequences}
        methods: dict[str, list[str]] = {}
        for s in sequences:
            methods.setdefault(s["key"], []).append(s["method"])
        return read_assessments(self.file, self.rubric, actions, methods)


JUDGE = JudgeEntry(
    "import",
    "assessments from a JSONL file, any judge's (--judge import FILE)",
    lambda context: ImportedAssessments(context.file, context.rubric),
    needs=frozenset({"file"}),
)
