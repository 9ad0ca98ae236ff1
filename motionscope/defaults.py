"""Where the CLI, the viewer and the tests get a body model from.

``load_body_model(path)`` loads an SMPL-X ``.npz`` (the licensed ``SMPLX_NEUTRAL.npz`` or any
file in that format); with ``path=None`` it loads motionscope's procedural default body,
generated once by ``motionscope.assets_procedural.body`` into the cache folder
(``$MOTIONSCOPE_CACHE``, else ``~/.cache/motionscope``). ``engine/`` never calls this: it
takes a ``BodyModel`` as an argument.
"""

from __future__ import annotations

import os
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
            raise BodyModelError(f"{path}: cannot write the default body ({err.strerror or err}); "
                                 "set MOTIONSCOPE_CACHE to a writable folder") from None
    return path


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
            raise BodyModelError(f"{path}: is a folder without SMPLX_NEUTRAL.npz (or smplx/SMPLX_NEUTRAL.npz); "
                                 "give the SMPL-X .npz file itself")
        path = found[0]
    return BodyModel.from_file(path, **kwargs)
