"""Reading JSON and JSON-lines files a user wrote (rubrics, study specs, imported judge
scores, imported ratings), with one set of messages: each starts with the file (and line) and
says what is wrong, in the caller's error class. ``read_text`` reads any other text file a
user wrote (an imported ratings CSV) with the same messages::

    spec = read_json("study.json", UserError)
    for number, record in read_json_lines("scores.jsonl", JudgeError, comments=True): ...
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any


class JsonFileError(ValueError):
    """A JSON file that cannot be read (the default error class here)."""


def read_text(path: str | os.PathLike, error: type[Exception] = JsonFileError) -> str:
    """The text of the UTF-8 file at ``path`` (a CSV file is read here too, so a file that
    cannot be read gets the same message whatever its format)."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except OSError as err:
        raise error(f"{path}: cannot read ({err.strerror or err})") from None
    except UnicodeDecodeError:
        raise error(f"{path}: not a UTF-8 text file") from None


def read_json(path: str | os.PathLike, error: type[Exception] = JsonFileError) -> Any:
    """The value in the JSON file at ``path``."""
    path = Path(path)
    try:
        return json.loads(read_text(path, error))
    except json.JSONDecodeError as err:
        raise error(f"{path}: not valid JSON ({err.msg}, line {err.lineno})") from None


def read_json_lines(
    path: str | os.PathLike, error: type[Exception] = JsonFileError, comments: bool = False
) -> list[tuple[int, Any]]:
    """(line number, value) for each non-blank line of the JSON-lines file at ``path``;
    with ``comments``, lines starting with ``#`` are skipped too."""
    path = Path(path)
    out = []
    for number, line in enumerate(read_text(path, error).splitlines(), 1):
        if not line.strip() or (comments and line.lstrip().startswith("#")):
            continue
        try:
            out.append((number, json.loads(line)))
        except json.JSONDecodeError as err:
            raise error(f"{path}:{number}: not valid JSON ({err.msg})") from None
    return out
