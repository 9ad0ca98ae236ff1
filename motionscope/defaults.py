"""Where the CLI, the viewer and the tests get a body model from.

``load_body_model(path)`` loads an SMPL-X ``.npz`` (the licensed ``SMPLX_NEUTRAL.npz`` or any
file in that format); with ``path=None`` it loads motionscope's procedural default body,
generated once by ``motionscope.assets_procedural.body`` into the cache folder
(``$MOTIONSCOPE_CACHE``, else ``~/.cache/motionscope``). ``engine/`` never calls this: it
takes a ``BodyModel`` as an argument.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from motionscope.engine.body_model import BodyModel, BodyModelError


def cache_dir() -> Path:
    """motionscope's cache folder: ``$MOTIONSCOPE_CACHE`` or ``~/.cache/motionscope``."""
    env = os.environ.get("MOTIONSCOPE_CACHE")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "motionscope"


def default_body_path() -> Path:
    """Path of the procedural default body, generating it on first use.

    The file name carries the generator version (a number plus a hash of the generator's
    source), so a changed generator never reads a stale file; it starts with ``SMPLX_`` so ``smplx.create(path)`` accepts it. Written
    atomically, so concurrent first uses (parallel tests, several CLI runs) are safe.
    """
    from motionscope.assets_procedural.body import generator_version, write_body_file

    path = cache_dir() / f"SMPLX_PROCEDURAL_{generator_version()}.npz"
    if not path.exists():
        try:
            write_body_file(path)
        except OSError as err:
            raise BodyModelError(
                f"{path}: cannot write the default body ({err.strerror or err}); "
                "set MOTIONSCOPE_CACHE to a writable folder"
            ) from None
        remove_stale_bodies(path)
    return path


#: Other versions' default bodies (1.6 MB each) unused for this long are removed when a new
#: one is written; younger ones may belong to another checkout sharing the cache.
STALE_BODY_DAYS = 14


def remove_stale_bodies(current: Path, max_age_days: float = STALE_BODY_DAYS) -> list[Path]:
    """Delete ``SMPLX_PROCEDURAL_*.npz`` next to ``current`` whose last use (access or
    modification time) is older than ``max_age_days``; returns the deleted paths."""
    cutoff = time.time() - max_age_days * 86400
    removed = []
    for old in current.parent.glob("SMPLX_PROCEDURAL_*.npz"):
        try:
            st = old.stat()
            if old != current and max(st.st_atime, st.st_mtime) < cutoff:
                old.unlink()
                removed.append(old)
        except OSError:  # another process removed it first, or no permission: leave it
            continue
    return removed


def load_body_model(path: str | os.PathLike | None = None, **kwargs) -> BodyModel:
    """A ``BodyModel`` from an SMPL-X ``.npz`` file, or the default body when ``path`` is None.

    ``path`` may also be a models folder holding ``SMPLX_NEUTRAL.npz`` (directly or in
    ``smplx/``), as ``smplx.create`` accepts.

    kwargs go to ``BodyModel`` (``num_betas``, ``flat_hand_mean``, ``dtype``). Errors are
    ``BodyModelError`` naming the file and the problem (missing, unreadable, wrong key/shape).
    """
    if path is None:
        path = default_body_path()
    path = Path(path).expanduser()
    if path.is_dir():  # a models folder, as smplx.create takes: <dir>/[smplx/]SMPLX_NEUTRAL.npz
        found = [p for p in (path / "SMPLX_NEUTRAL.npz", path / "smplx" / "SMPLX_NEUTRAL.npz") if p.is_file()]
        if not found:
            raise BodyModelError(
                f"{path}: is a folder without SMPLX_NEUTRAL.npz (or smplx/SMPLX_NEUTRAL.npz); "
                "give the SMPL-X .npz file itself"
            )
        path = found[0]
    return BodyModel.from_file(path, **kwargs)
