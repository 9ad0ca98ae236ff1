"""What the rating store hands out and takes in, apart from the store itself: its errors, the
rows it returns (``StudyInfo``, ``Assignment``), the encoding of a motion as a stored blob, and
the time stamps it writes. ``engine.rating.store`` re-exports every name here."""

from __future__ import annotations

import io
import json
from dataclasses import dataclass
from datetime import datetime, timezone
from typing import Any, Mapping

import numpy as np

from motionscope.engine.motion import PARAM_FIELDS, Motion
from motionscope.engine.rating.rubric import Rubric
from motionscope.engine.rating.validation import SIDES


class StoreError(ValueError):
    """The store file is missing, not a motionscope store, or a lookup failed."""


class RatingError(ValueError):
    """A submitted rating is incomplete or invalid; the message names the field."""


class ClientKeyConflict(RatingError):
    """A submission's ``client_key`` names a stored rating with other content (a client that
    reuses its keys): nothing is stored, the stored rating stays."""


def utc_now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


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


def meta_json(meta: Mapping[str, Any]) -> str:
    """A motion's metadata as JSON text: numpy scalars as numbers, anything else unknown as text."""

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
