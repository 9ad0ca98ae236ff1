"""The rating store's connection: opening the SQLite file (WAL, ``synchronous = FULL``, foreign
keys), its schema version and migrations, and write transactions (``Transaction``: ``BEGIN
IMMEDIATE`` with short randomised retries). ``Store`` is built on it (``store.py``)."""

from __future__ import annotations

import sqlite3
from pathlib import Path

from motionscope.engine.rating.rubric import Rubric
from motionscope.engine.rating.schema import MIGRATIONS, SCHEMA_VERSION
from motionscope.engine.rating.store_records import StoreError
from motionscope.engine.rating.transaction import Transaction


class StoreConnection:
    """One open SQLite connection to a rating store, migrated to this version's schema."""

    def __init__(self, path: str | Path, create: bool = False, timeout_s: float = 60.0, check_same_thread: bool = True):
        """``check_same_thread=False`` lets threads take turns with the connection (never at
        once): the web server stages a group commit on its event loop and a worker thread
        waits for the disk (``stage_many``, ``commit_staged``)."""
        self.path = Path(path)
        if not create and not self.path.exists():
            raise StoreError(f"{self.path}: no such rating store (create one with `motionscope study create`)")
        try:
            self.timeout_s = timeout_s
            self._rubrics: dict[str, Rubric] = {}  # parsed rubrics by their JSON text (store_studies)
            # reads wait up to timeout_s for a lock; the write lock is waited for by Transaction
            self.db = sqlite3.connect(
                str(self.path), timeout=timeout_s, isolation_level=None, check_same_thread=check_same_thread
            )
            self.db.row_factory = sqlite3.Row
            self.db.execute("PRAGMA journal_mode = WAL")
            self.db.execute("PRAGMA synchronous = FULL")
            self.db.execute("PRAGMA foreign_keys = ON")
            self._migrate()
        except sqlite3.DatabaseError as err:
            raise StoreError(f"{self.path}: not a motionscope rating store ({err})") from None

    # -------------------------------------------------------------- plumbing
    def close(self) -> None:
        self.db.close()

    def _tx(self) -> Transaction:
        return Transaction(self.db, self.timeout_s)

    @property
    def schema_version(self) -> int:
        return int(self.db.execute("PRAGMA user_version").fetchone()[0])

    def _migrate(self) -> None:
        if self.schema_version == SCHEMA_VERSION:
            return
        with self._tx():
            version = self.schema_version  # re-read under the write lock: another process may have migrated
            if version > SCHEMA_VERSION:
                raise StoreError(
                    f"{self.path}: schema version {version} is newer than this motionscope "
                    f"understands ({SCHEMA_VERSION}); upgrade motionscope"
                )
            if version == 0 and self.db.execute("SELECT count(*) FROM sqlite_master WHERE type='table'").fetchone()[0]:
                raise StoreError(f"{self.path}: an SQLite file, but not a motionscope rating store")
            for v in range(version, SCHEMA_VERSION):
                for statement in MIGRATIONS[v].split(";"):
                    if statement.strip():
                        self.db.execute(statement)
            self.db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")

    def integrity_check(self) -> str:
        return self.db.execute("PRAGMA integrity_check").fetchone()[0]
