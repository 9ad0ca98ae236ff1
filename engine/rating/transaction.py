"""A write transaction on a rating store's SQLite connection that waits for the write lock
in short steps, and never leaves a half-open transaction behind."""

from __future__ import annotations

from types import TracebackType
import random
import sqlite3
import time


class Transaction:
    """``BEGIN IMMEDIATE`` ... ``COMMIT`` (rollback on error).

    Taking the write lock is retried here with short randomised sleeps (0.5-3 ms) until
    ``timeout_s``, instead of SQLite's busy handler, whose sleeps grow to 100 ms and made the
    slowest of several concurrent submits wait ~200 ms (benchmarks/bench_rating_store.py).
    """

    def __init__(self, db: sqlite3.Connection, timeout_s: float):
        self.db = db
        self.timeout_s = timeout_s
        self.nested = False

    def begin(self) -> "Transaction":
        if self.db.in_transaction:  # inside another one (submit_many): a savepoint of it
            self.nested = True
            self.db.execute("SAVEPOINT nested")
            return self
        deadline = time.monotonic() + self.timeout_s
        self.db.execute("PRAGMA busy_timeout = 0")
        try:
            while True:
                try:
                    self.db.execute("BEGIN IMMEDIATE")
                    return self
                except sqlite3.OperationalError as err:
                    if ("locked" not in str(err) and "busy" not in str(err)) or time.monotonic() > deadline:
                        raise
                    time.sleep(random.uniform(0.0005, 0.003))
        finally:
            self.db.execute(f"PRAGMA busy_timeout = {int(self.timeout_s * 1000)}")

    def end(self, failed: bool) -> None:
        """Commit (roll back when ``failed``); a commit that fails is rolled back too, so the
        connection never keeps a half-open transaction that later ones would nest in."""
        if self.nested:
            if failed:
                self.db.execute("ROLLBACK TO nested")
            self.db.execute("RELEASE nested")
            return
        if failed:
            self.db.execute("ROLLBACK")
            return
        try:
            self.db.execute("COMMIT")
        except BaseException:
            if self.db.in_transaction:
                self.db.execute("ROLLBACK")
            raise

    def __enter__(self):
        return self.begin()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None):
        self.end(failed=exc_type is not None)
        return False
