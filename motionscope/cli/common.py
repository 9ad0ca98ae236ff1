"""Helpers every subcommand shares: user-facing errors, stderr logging, JSON output."""

from __future__ import annotations

import json
import sys
from typing import Any


class UserError(Exception):
    """Bad usage or bad input. The CLI prints the message on one line and exits with 2.

    The message must name the file (or argument) and the problem.
    """


def log(message: str) -> None:
    """Write one log line to stderr (stdout is reserved for results)."""
    print(message, file=sys.stderr, flush=True)


def print_json(obj: Any) -> None:
    """Print one JSON object on one line of stdout."""
    print(json.dumps(obj, sort_keys=False, default=_json_default), flush=True)


def _json_default(value: Any) -> Any:
    try:
        import numpy as np

        if isinstance(value, np.generic):
            return value.item()
        if isinstance(value, np.ndarray):
            return value.tolist()
    except ImportError:  # pragma: no cover - numpy is a hard dependency
        pass
    if hasattr(value, "__fspath__"):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
