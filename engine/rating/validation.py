"""The checks a submitted rating passes before anything of it is written: its ratings against
the study's rubric, and its free fields (time spent, start time, comment). A value that
passes is one SQLite stores as given and an export writes as given.

Every check raises ``ValueError`` with a message naming the field; ``Store`` turns it into a
``RatingError``. The web server has the store run them before a rating joins a group commit
(``Store.check_submission``), so no rater's input can make a transaction fail for the others.
"""

from __future__ import annotations

import math
import re
from datetime import datetime, timezone
from numbers import Integral, Real
from typing import TYPE_CHECKING, Any, Mapping, Sequence

if TYPE_CHECKING:
    from motionscope.engine.rating.rubric import Rubric

SIDES = ("left", "right")
PREFERENCES = ("left", "right", "tie")
SCORE_RANGE = (1, 10)

#: The most time a rater can have spent on one item: a week (a page left open over a weekend
#: still counts; 1e308 seconds does not).
MAX_TIME_SPENT_S = 7 * 24 * 3600.0
MAX_COMMENT_CHARS = 10_000
#: A date, a time (hours and minutes at least) and a UTC offset: what ``datetime.isoformat`` and
#: JavaScript's ``Date.toISOString`` write. Checked before ``fromisoformat``, which accepts more.
_ISO_TIME = re.compile(r"\d{4}-\d{2}-\d{2}[T ]\d{2}:\d{2}(:\d{2}(\.\d{1,9})?)?(Z|[+-]\d{2}:?\d{2})")


def text(value: Any, field: str, max_chars: int = MAX_COMMENT_CHARS) -> str:
    """A string SQLite and UTF-8 files can hold (no lone surrogates), at most ``max_chars``."""
    if not isinstance(value, str):
        raise ValueError(f"{field}: must be text, got {type(value).__name__}")
    if len(value) > max_chars:
        raise ValueError(f"{field}: longer than {max_chars} characters")
    if not is_valid_unicode(value):
        raise ValueError(f"{field}: not valid Unicode (a lone surrogate)")
    return value


def is_valid_unicode(value: str) -> bool:
    try:
        value.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def check_ratings(
    sides: Sequence[str], multi_action: bool, rubric: Rubric, ratings: Any, preference: Any
) -> dict[str, tuple[dict, int]]:
    """A trial's ratings (``{side: {"labels": {dimension: label}, "score": 1..10}}`` for each
    of its ``sides``) and preference against ``rubric``: side -> (the rubric's labels, score)."""
    if not isinstance(ratings, Mapping):
        raise ValueError("ratings: must map sides to ratings")
    for side in ratings:
        if side not in sides:
            raise ValueError(f"ratings: side {shown(side)} is not shown in this trial (sides: {', '.join(sides)})")
    out = {}
    for side in sides:
        if side not in ratings:
            raise ValueError(f"ratings: the {side} motion is not rated")
        r = ratings[side]
        if not isinstance(r, Mapping):
            raise ValueError(f"ratings.{side}: must be an object with 'labels' and 'score'")
        unknown = set(r) - {"labels", "score"}
        if unknown:
            raise ValueError(f"ratings.{side}: unknown field(s) {sorted(unknown)}")
        score = r.get("score")
        if score is None:
            raise ValueError(f"ratings.{side}.score: missing (an integer {SCORE_RANGE[0]}-{SCORE_RANGE[1]})")
        if (
            isinstance(score, bool)
            or not isinstance(score, Integral)
            or not SCORE_RANGE[0] <= int(score) <= SCORE_RANGE[1]
        ):
            raise ValueError(
                f"ratings.{side}.score: must be an integer {SCORE_RANGE[0]}-{SCORE_RANGE[1]}, got {shown(score)}"
            )
        scored = rubric.score(r.get("labels") or {}, multi_action, source=f"ratings.{side}.labels")  # RubricError
        out[side] = (scored.labels, int(score))
    if preference is not None:
        if preference not in PREFERENCES:
            raise ValueError(f"preference: must be one of {', '.join(PREFERENCES)} or empty, got {shown(preference)}")
        if len(sides) < 2:
            raise ValueError("preference: this trial shows one motion; there is nothing to prefer")
    return out


def time_spent(value: Any) -> float:
    """Seconds spent on an item: a finite number in [0, ``MAX_TIME_SPENT_S``] (a boolean is not one)."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ValueError(f"time_spent_s: must be a number of seconds, got {shown(value)}")
    if isinstance(value, int) and not 0 <= value <= MAX_TIME_SPENT_S:  # before float(): 10**400 overflows
        raise ValueError(f"time_spent_s: must be between 0 and {MAX_TIME_SPENT_S:.0f} s, got {shown(value)}")
    seconds = float(value)
    if not math.isfinite(seconds) or not 0.0 <= seconds <= MAX_TIME_SPENT_S:
        raise ValueError(f"time_spent_s: must be between 0 and {MAX_TIME_SPENT_S:.0f} s, got {shown(value)}")
    return seconds


def started_at(value: Any) -> str | None:
    """An ISO-8601 date and time with its UTC offset, returned in UTC as ``utc_now`` writes it
    (``2025-03-01T10:30:00.250+00:00``); None stays None."""
    if value is None:
        return None
    if not isinstance(value, str) or len(value) > 40 or not _ISO_TIME.fullmatch(value):
        raise ValueError(
            "started_at: must be an ISO-8601 date and time with its UTC offset "
            f"(e.g. 2025-03-01T10:30:00Z), got {shown(value)}"
        )
    try:
        when = datetime.fromisoformat(value)
    except ValueError:
        raise ValueError(f"started_at: not a real date and time: {shown(value)}") from None
    return when.astimezone(timezone.utc).isoformat(timespec="milliseconds")


def shown(value: Any) -> str:
    """A value for an error message: short, printable, and encodable (it goes back as JSON)."""
    shown = repr(value)
    if len(shown) > 60:
        shown = shown[:57] + "..."
    return shown.encode("ascii", "backslashreplace").decode("ascii")
