"""The judge registry: a judge is one module that defines ``JUDGE = JudgeEntry(...)``.

``motionscope judge STORE --judge NAME`` finds ``NAME`` among

- the modules of this package (``engine/rating/judges/*.py``) that define ``JUDGE``, and
- the ``motionscope.judges`` entry points of installed packages (each names a ``JudgeEntry``),

so adding a judge is adding one file (``docs/judges.md`` walks through one). An entry says
what its judge needs from the command, and the command provides it:

- ``"joints"``: motions in parameter form get joint positions from the body model first
  (``--body-model``, default the procedural body);
- ``"video"``: ``JudgeContext.render_video`` renders a motion to MP4 bytes (the engine never
  draws; the CLI passes ``motionscope render``);
- ``"file"``: the judge takes one file argument (``--judge import FILE``) and judges the
  whole study at once: its ``make`` returns a ``StudyJudge`` instead of a ``Judge``.

Options: ``JudgeContext.options`` holds ``--set KEY=VALUE`` pairs (and the named options the
command keeps for the shipped judges: ``--model``, ``--base-url``, ``--cache``,
``--video-size``); an entry lists the keys it reads in ``options`` (key -> help), and the
command refuses a key no entry reads.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Protocol, Sequence

from motionscope.engine.rating.judges.base import Assessment, Judge, JudgeError
from motionscope.engine.registries import entry_point_objects, package_modules
from motionscope.engine.rating.rubric import Rubric

NEEDS = ("joints", "video", "file")
ENTRY_POINT_GROUP = "motionscope.judges"
_NOT_JUDGES = {"base", "registry"}


@dataclass
class JudgeContext:
    """What a judge's ``make`` gets from the command."""

    rubric: Rubric
    store_path: str
    options: dict[str, str] = field(default_factory=dict)
    render_video: Callable[[Any], bytes] | None = None  #: Motion -> MP4 bytes ("video")
    file: str | None = None  #: the judge's file argument ("file")


class StudyJudge(Protocol):
    """A judge that reads a whole study at once (``needs`` "file"): ``assess_study`` gets the
    study's sequences (dicts with ``key``, ``method``, ``actions``...) and returns (item key,
    method, Assessment) for the ones it judged."""

    def assess_study(self, sequences: Sequence[Mapping]) -> list[tuple[str, str, Assessment]]: ...


@dataclass(frozen=True)
class JudgeEntry:
    name: str  #: what ``--judge`` takes
    summary: str  #: one line for listings
    make: Callable[[JudgeContext], Judge | StudyJudge]
    needs: frozenset[str] = frozenset()  #: of NEEDS
    options: Mapping[str, str] = field(default_factory=dict)  #: option key -> help

    def __post_init__(self) -> None:
        unknown = set(self.needs) - set(NEEDS)
        if unknown:
            raise ValueError(f"judge '{self.name}': unknown needs {sorted(unknown)} (known: {', '.join(NEEDS)})")


def _package_entries() -> Iterable[JudgeEntry]:
    for _, module in package_modules("motionscope.engine.rating.judges", _NOT_JUDGES):
        entry = getattr(module, "JUDGE", None)
        if isinstance(entry, JudgeEntry):
            yield entry


def available() -> dict[str, JudgeEntry]:
    """Every registered judge by name (imports the judge modules: call it when judging)."""
    out: dict[str, JudgeEntry] = {}
    for entry in [*_package_entries(), *entry_point_objects(ENTRY_POINT_GROUP, JudgeEntry, JudgeError, "judge")]:
        if entry.name in out:
            raise JudgeError(f"two judges are called '{entry.name}'")
        out[entry.name] = entry
    return out


def get(name: str) -> JudgeEntry:
    judges = available()
    if name not in judges:
        raise JudgeError(f"unknown judge '{name}' (choose from {', '.join(sorted(judges))})")
    return judges[name]
