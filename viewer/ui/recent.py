"""Recently opened files, persisted as a small JSON file in the user's config folder.

The folder is ``$MOTIONSCOPE_CONFIG_DIR`` when set (tests point it at a temporary folder),
else ``$XDG_CONFIG_HOME/motionscope`` or ``~/.config/motionscope`` (``%APPDATA%`` on Windows,
``~/Library/Application Support`` on macOS). A missing or corrupt file means "no recent files":
it must never stop the viewer from starting.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from motionscope.engine.io._atomic import atomic_output

MAX_RECENT = 10


def config_dir() -> Path:
    """Where motionscope keeps per-user settings (not created here)."""
    env = os.environ.get("MOTIONSCOPE_CONFIG_DIR")
    if env:
        return Path(env)
    if sys.platform == "win32" and os.environ.get("APPDATA"):
        return Path(os.environ["APPDATA"]) / "motionscope"
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Application Support" / "motionscope"
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "motionscope"


class RecentFiles:
    """Most recent first, at most ``MAX_RECENT``, absolute paths, no duplicates.

    ``persist=False`` keeps the list in memory only (tests, headless captures).
    """

    def __init__(self, path: Path | None = None, persist: bool = True):
        self.path = Path(path) if path is not None else config_dir() / "recent.json"
        self.persist = persist
        self.paths: list[str] = self._read() if persist else []

    def _read(self) -> list[str]:
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
            entries = data.get("recent", []) if isinstance(data, dict) else []
            return [str(p) for p in entries if isinstance(p, str)][:MAX_RECENT]
        except (OSError, ValueError):
            return []

    def add(self, path: str) -> None:
        full = str(Path(path).expanduser().resolve())
        self.paths = [full] + [p for p in self.paths if p != full]
        del self.paths[MAX_RECENT:]
        self._write()

    def clear(self) -> None:
        self.paths = []
        self._write()

    def _write(self) -> None:
        # Best effort and atomic: a read-only home must not break opening a file.
        if not self.persist:
            return
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with atomic_output(self.path) as handle:
                handle.write(json.dumps({"recent": self.paths}, indent=1).encode("utf-8"))
        except OSError:
            pass
