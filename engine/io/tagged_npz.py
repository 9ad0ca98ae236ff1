"""motionscope's own npz files: an archive whose ``format`` entry names what it is.

Fit histories (``engine.fitting.history``) and token files (``engine.tokenizer.codec``) are
numpy ``.npz`` archives with a ``format`` string and a ``version`` integer beside their
arrays. Reading one is always the same checks, so they are here once::

    data = read_tagged_npz(path, "motionscope-fit-history", 1, HistoryFormatError, "fit history")

Every refusal is the caller's error class with a message that starts with the path:
missing file, not a readable archive, another format, or a newer version than this code
reads. Pickled arrays are never loaded.
"""

from __future__ import annotations

import os
from typing import Mapping

import numpy as np


def npz_tag(data: Mapping[str, np.ndarray]) -> str:
    """The ``format`` entry of an archive's arrays ("" when it has none)."""
    return str(data["format"]) if "format" in data else ""


def read_tagged_npz(
    path: str | os.PathLike, tag: str, version: int, error: type[Exception], what: str
) -> dict[str, np.ndarray]:
    """The arrays of the ``tag`` archive at ``path``, of ``version`` or older.

    ``what`` names the kind of file in messages ("fit history", "token file"); ``error`` is
    raised (with a message starting with the path) for a missing or unreadable file, another
    format or a newer version."""
    path = os.fspath(path)
    if not os.path.exists(path):
        raise error(f"{path}: {what} not found")
    try:
        with np.load(path, allow_pickle=False) as npz:
            data = {k: npz[k] for k in npz.files}
    except Exception as err:  # zipfile, zlib, pickle refusal, a plain .npy: all "not readable"
        raise error(f"{path}: not a readable {what} ({err})") from None
    if npz_tag(data) != tag:
        raise error(f"{path}: not a motionscope {what} (no format='{tag}')")
    try:
        found = int(data["version"]) if "version" in data else 1
    except (TypeError, ValueError):
        raise error(f"{path}: 'version' must be an integer") from None
    if found > version:
        raise error(f"{path}: {what} version {found} is newer than {version}, the newest this motionscope reads")
    return data
