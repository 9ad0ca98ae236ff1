"""Rubrics as data: dimensions, the labels each allows, the points per label, and the score.

The file format (JSON, ``"format": "motionscope-rubric/1"``)::

    {
      "format": "motionscope-rubric/1",
      "name": "paper", "version": "1", "description": "...",
      "max_score": 10,
      "dimensions": [
        {"key": "correct", "question": "...", "applies_to": "all",
         "labels": [{"key": "all_correct", "points": 4, "text": "..."}, ...]},
        {"key": "order", "applies_to": "multi_action", "labels": [...]},
        ...
      ]
    }

``applies_to`` is ``"all"`` or ``"multi_action"`` (a prompt naming two or more actions).
The shipped default, ``rubrics/paper.json``, is the paper's appendix-B rubric.

**The score.** Over the *scored* dimensions -- those that apply to the prompt and that the
judge actually judged -- ``score = max_score * sum(points) / sum(max points)``. For a
multi-action prompt under the paper rubric the maximum points add up to 10, so this is the
paper's plain sum (its worked cases: 10/10 and 5/10). A single-action prompt has no order
and no transition: it is scored over ``correct`` and ``physical`` (at most 4 + 2 points) and
rescaled to 10, so ``all_correct`` + ``good`` is 10 and ``partially_correct`` +
``minor_issues`` is 10 * 3/6 = 5. A judge that cannot judge a dimension (the heuristic judge
does not judge semantics) names it in ``not_judged`` and is scored over the rest in the same
way, so its 0-10 score means "out of what it looked at".

For a dimension that does not apply, an assessment may leave it out, give ``null`` or
``"not_applicable"``; a real label there is checked but not scored.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Iterable, Mapping

RUBRIC_FORMAT = "motionscope-rubric/1"
NOT_APPLICABLE = "not_applicable"
APPLIES_TO = ("all", "multi_action")


class RubricError(ValueError):
    """A rubric file or an assessment does not fit the rubric; the message names what is wrong."""


@dataclass(frozen=True)
class Label:
    key: str
    points: float
    text: str = ""


@dataclass(frozen=True)
class Dimension:
    key: str
    labels: tuple[Label, ...]
    question: str = ""
    applies_to: str = "all"

    @property
    def label_keys(self) -> tuple[str, ...]:
        return tuple(label.key for label in self.labels)

    @property
    def max_points(self) -> float:
        return max(label.points for label in self.labels)

    def points(self, label_key: str) -> float:
        for label in self.labels:
            if label.key == label_key:
                return label.points
        raise KeyError(label_key)

    def applies(self, multi_action: bool) -> bool:
        return self.applies_to == "all" or multi_action


@dataclass(frozen=True)
class RubricScore:
    """A validated assessment and its score.

    ``labels`` holds the label of every scored dimension; ``points`` its points;
    ``scored`` the dimensions that entered the score, ``skipped`` the others with why
    (``"not_applicable"`` or ``"not_judged"``).
    """

    score: float
    labels: dict[str, str]
    points: dict[str, float]
    max_points: float
    scored: tuple[str, ...]
    skipped: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class Rubric:
    name: str
    version: str
    dimensions: tuple[Dimension, ...]
    max_score: float = 10.0
    description: str = ""

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "rubric") -> "Rubric":
        def fail(msg: str) -> None:
            raise RubricError(f"{source}: {msg}")

        if not isinstance(data, Mapping):
            fail("must be a JSON object")
        if data.get("format", RUBRIC_FORMAT) != RUBRIC_FORMAT:
            fail(f"unsupported format {data.get('format')!r} (expected {RUBRIC_FORMAT!r})")
        for key in ("name", "version", "dimensions"):
            if key not in data:
                fail(f"missing '{key}'")
        max_score = data.get("max_score", 10)
        if not isinstance(max_score, (int, float)) or max_score <= 0:
            fail(f"'max_score' must be a positive number, got {max_score!r}")
        dims = []
        seen: set[str] = set()
        if not isinstance(data["dimensions"], list) or not data["dimensions"]:
            fail("'dimensions' must be a non-empty list")
        for i, d in enumerate(data["dimensions"]):
            where = f"dimension {i}"
            if not isinstance(d, Mapping) or not isinstance(d.get("key"), str) or not d["key"]:
                fail(f"{where}: needs a string 'key'")
            where = f"dimension '{d['key']}'"
            if d["key"] in seen:
                fail(f"{where}: duplicate key")
            seen.add(d["key"])
            applies_to = d.get("applies_to", "all")
            if applies_to not in APPLIES_TO:
                fail(f"{where}: 'applies_to' must be one of {', '.join(APPLIES_TO)}, got {applies_to!r}")
            raw_labels = d.get("labels")
            if not isinstance(raw_labels, list) or len(raw_labels) < 2:
                fail(f"{where}: 'labels' must list at least two labels")
            labels = []
            for lab in raw_labels:
                if not isinstance(lab, Mapping) or not isinstance(lab.get("key"), str):
                    fail(f"{where}: every label needs a string 'key'")
                if lab["key"] == NOT_APPLICABLE:
                    fail(f"{where}: '{NOT_APPLICABLE}' is reserved")
                pts = lab.get("points")
                if not isinstance(pts, (int, float)) or isinstance(pts, bool) or pts < 0:
                    fail(f"{where}: label '{lab['key']}' needs non-negative 'points'")
                labels.append(Label(lab["key"], float(pts), str(lab.get("text", ""))))
            if len({lab.key for lab in labels}) != len(labels):
                fail(f"{where}: duplicate label keys")
            dim = Dimension(d["key"], tuple(labels), str(d.get("question", "")), applies_to)
            if dim.max_points <= 0:
                fail(f"{where}: at least one label must give points")
            dims.append(dim)
        if not any(d.applies_to == "all" for d in dims):
            fail("at least one dimension must apply to every prompt ('applies_to': 'all')")
        return cls(
            str(data["name"]), str(data["version"]), tuple(dims), float(max_score), str(data.get("description", ""))
        )

    @classmethod
    def load(cls, path: str | Path) -> "Rubric":
        from motionscope.engine.io.json_files import read_json

        return cls.from_dict(read_json(path, RubricError), source=str(path))

    @classmethod
    def from_json(cls, text: str, source: str = "rubric") -> "Rubric":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            raise RubricError(f"{source}: not valid JSON ({err.msg})") from None
        return cls.from_dict(data, source)

    @classmethod
    def default(cls) -> "Rubric":
        """The paper's rubric (``rubrics/paper.json``)."""
        text = resources.files("motionscope.engine.rating").joinpath("rubrics/paper.json").read_text("utf-8")
        return cls.from_json(text, source="rubrics/paper.json")

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": RUBRIC_FORMAT,
            "name": self.name,
            "version": self.version,
            "description": self.description,
            "max_score": self.max_score,
            "dimensions": [
                {
                    "key": d.key,
                    "question": d.question,
                    "applies_to": d.applies_to,
                    "labels": [{"key": lab.key, "points": lab.points, "text": lab.text} for lab in d.labels],
                }
                for d in self.dimensions
            ],
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)

    # ------------------------------------------------------------------ use
    @property
    def identity(self) -> str:
        """``name@version``: what caches and stored assessments are keyed by."""
        return f"{self.name}@{self.version}"

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(d.key for d in self.dimensions)

    def dimension(self, key: str) -> Dimension:
        for d in self.dimensions:
            if d.key == key:
                return d
        raise RubricError(f"rubric {self.identity}: unknown dimension '{key}' (has: {', '.join(self.keys)})")

    def applicable(self, multi_action: bool) -> tuple[Dimension, ...]:
        return tuple(d for d in self.dimensions if d.applies(multi_action))

    def score(
        self, labels: Mapping[str, Any], multi_action: bool, not_judged: Iterable[str] = (), source: str = "assessment"
    ) -> RubricScore:
        """Validate ``labels`` (dimension key -> label key) and score them.

        Raises ``RubricError`` naming ``source`` and the unknown dimension, the unknown label
        (with the allowed ones) or the missing dimension.
        """
        if not isinstance(labels, Mapping):
            raise RubricError(f"{source}: must be an object mapping dimensions to labels, got {type(labels).__name__}")
        not_judged = set(not_judged)
        for key in list(labels) + sorted(not_judged):
            if key not in self.keys:
                raise RubricError(
                    f"{source}: unknown dimension '{key}' (rubric {self.identity} has: {', '.join(self.keys)})"
                )
        out_labels: dict[str, str] = {}
        points: dict[str, float] = {}
        skipped: dict[str, str] = {}
        got = 0.0
        best = 0.0
        for d in self.dimensions:
            value = labels.get(d.key)
            applies = d.applies(multi_action)
            if value is not None and value != NOT_APPLICABLE and value not in d.label_keys:
                raise RubricError(
                    f"{source}: dimension '{d.key}': unknown label {value!r} (allowed: {', '.join(d.label_keys)})"
                )
            if not applies:
                skipped[d.key] = "not_applicable"
                continue
            if d.key in not_judged:
                skipped[d.key] = "not_judged"
                continue
            if value is None or value == NOT_APPLICABLE:
                why = "missing" if value is None else f"'{NOT_APPLICABLE}' but it applies to this prompt"
                kind = "multi-action" if multi_action else "single-action"
                raise RubricError(
                    f"{source}: dimension '{d.key}' is {why} (required for a {kind} prompt; "
                    f"allowed: {', '.join(d.label_keys)})"
                )
            out_labels[d.key] = value
            points[d.key] = d.points(value)
            got += points[d.key]
            best += d.max_points
        if best == 0:
            raise RubricError(f"{source}: no dimension left to score (all not judged or not applicable)")
        return RubricScore(
            score=self.max_score * got / best,
            labels=out_labels,
            points=points,
            max_points=best,
            scored=tuple(out_labels),
            skipped=skipped,
        )
