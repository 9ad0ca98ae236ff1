"""``load_motion`` / ``save_motion``: one entry point for every motion file format.

The format is decided by the file's content (zip magic -> .npz, ``\\x93NUMPY`` -> .npy,
``HIERARCHY`` -> BVH; then the archive's keys), not by its extension alone; a file whose
content contradicts its extension is refused with a message saying both.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np

from motionscope.engine.io import npz_formats as nf
from motionscope.engine.io.bvh import parse_bvh
from motionscope.engine.io.cmu import bvh_to_motion
from motionscope.engine.io.errors import MotionFormatError
from motionscope.engine.io.formats import INPUT_FORMATS
from motionscope.engine.io.rigs import JointMap
from motionscope.engine.motion import Motion, MotionError

if TYPE_CHECKING:
    from motionscope.engine.body_model import BodyModel


_CONTAINER_OF_FORMAT = {
    "params": "npz",
    "amass": "npz",
    "smplx85": "npz",
    "joints": "npz",
    "smplx55": "npz|npy",
    "smplx28": "npz|npy",
    "humanml22": "npz|npy",
    "bvh": "bvh",
}
_CONTAINER_WORDS = {"npz": "a NumPy .npz archive", "npy": "a NumPy .npy array", "bvh": "BVH text"}
_EXTENSION_CONTAINER = {".npz": "npz", ".npy": "npy", ".bvh": "bvh"}


def sniff_container(path: str, head: bytes) -> str:
    """'npz', 'npy' or 'bvh' from the first bytes of a file, else MotionFormatError."""
    if head.startswith((b"PK\x03\x04", b"PK\x05\x06")):
        return "npz"
    if head.startswith(b"\x93NUMPY"):
        return "npy"
    text = head.lstrip(b"\xef\xbb\xbf").lstrip()
    if text.startswith(b"HIERARCHY"):
        return "bvh"
    if not head:
        raise MotionFormatError(path, "file is empty")
    raise MotionFormatError(
        path,
        f"not a motion file: the content is neither a NumPy .npz/.npy archive nor BVH text (starts with {head[:16]!r})",
    )


def npz_format(data: dict[str, np.ndarray]) -> str:
    """The motion format of an .npz archive, from its keys."""
    if "poses" in data:
        return "amass"
    if "smplx85" in data:
        return "smplx85"
    if "body_pose" in data or "global_orient" in data:
        return "params"
    return "joints"


def load_motion(
    path: str | os.PathLike,
    fps: float | None = None,
    input_format: str = "auto",
    body_model: BodyModel | None = None,
    bvh_scale: float | None = None,
    joint_map: JointMap | None = None,
    keep_tpose: bool = False,
) -> Motion:
    """Read a motion file into a ``Motion`` (Y-up, metres, radians).

    Args:
        path: the file.
        fps: frames per second; overrides the file's frame rate, required for joint files
            that carry none (HumanML3D ``humanml22`` files default to 20).
        input_format: one of ``INPUT_FORMATS``; ``auto`` decides by content.
        body_model: a ``BodyModel``; AMASS files use its rest pelvis for the Z-up -> Y-up
            rotation (otherwise the published SMPL-X neutral pelvis).
        bvh_scale: BVH length unit in metres; None (default) detects it from the skeleton's
            size (``cmu.py``: metres, CMU units x 0.056444, centimetres or millimetres).
        joint_map: a BVH joint map (``rigs.read_joint_map``) instead of the detected rig's names.
        keep_tpose: keep a BVH's added T-pose frames (dropped by default, ``cmu.py``).

    Returns a Motion with ``meta['source']`` = path and ``meta['format']`` = the format read.
    Raises ``MotionFormatError`` (a ``MotionError``) naming the file and the problem.
    """
    path = os.fspath(path)
    if input_format not in INPUT_FORMATS:
        raise MotionFormatError(path, f"unknown input format {input_format!r} (choose from {', '.join(INPUT_FORMATS)})")
    fps = nf.check_fps(path, fps)
    if bvh_scale is not None:
        try:
            bvh_scale = float(bvh_scale)
        except (TypeError, ValueError):
            bvh_scale = float("nan")
        if not (np.isfinite(bvh_scale) and bvh_scale > 0):
            raise MotionFormatError(path, f"BVH scale must be a positive number of metres per unit, got {bvh_scale!r}")
    try:
        with open(path, "rb") as handle:
            head = handle.read(64)
    except IsADirectoryError:
        raise MotionFormatError(path, "is a directory, not a motion file") from None
    except OSError as err:
        raise MotionFormatError(path, f"cannot read file ({err.strerror or err})") from None
    container = sniff_container(path, head)
    ext = os.path.splitext(path)[1].lower()
    if ext in _EXTENSION_CONTAINER and _EXTENSION_CONTAINER[ext] != container:
        raise MotionFormatError(
            path,
            f"the extension {ext} says {_CONTAINER_WORDS[_EXTENSION_CONTAINER[ext]]}, "
            f"but the content is {_CONTAINER_WORDS[container]}",
        )
    if input_format != "auto" and container not in _CONTAINER_OF_FORMAT[input_format].split("|"):
        raise MotionFormatError(
            path,
            f"--input-format {input_format} expects "
            f"{' or '.join(_CONTAINER_WORDS[c] for c in _CONTAINER_OF_FORMAT[input_format].split('|'))}, "
            f"but the content is {_CONTAINER_WORDS[container]}",
        )
    try:
        name, motion = _read(path, container, fps, input_format, body_model, bvh_scale, joint_map, keep_tpose)
    except MotionFormatError:
        raise
    except MotionError as err:
        msg = str(err)
        raise MotionFormatError(path, msg[len(path) + 2 :] if msg.startswith(path + ": ") else msg) from None
    motion.meta["source"] = path
    motion.meta["format"] = name
    return motion


def _read(
    path: str,
    container: str,
    fps: float | None,
    input_format: str,
    body_model: BodyModel | None,
    bvh_scale: float | None,
    joint_map: JointMap | None,
    keep_tpose: bool,
) -> tuple[str, Motion]:
    wanted = None if input_format == "auto" else input_format
    if container == "bvh":
        try:
            with open(path, "rb") as handle:
                raw = handle.read()
        except OSError as err:
            raise MotionFormatError(path, f"cannot read file ({err.strerror or err})") from None
        bvh = parse_bvh(path, raw)
        return "bvh", bvh_to_motion(bvh, path, scale=bvh_scale, fps=fps, joint_map=joint_map, keep_tpose=keep_tpose)
    if container == "npy":
        return nf.joints_from_array(path, nf.read_npy(path), fps=fps, expected_format=wanted)
    data = nf.read_npz(path)
    found = npz_format(data)
    if wanted in nf.JOINT_LAYOUTS or wanted == "joints":
        if found != "joints":
            raise MotionFormatError(
                path,
                f"--input-format {wanted} expects a joint array, the file is a {found} archive (keys: {sorted(data)})",
            )
    elif wanted is not None and wanted != found:
        raise MotionFormatError(
            path,
            f"--input-format {wanted} does not match the file, which looks like "
            f"a {found} archive (keys: {sorted(data)})",
        )
    if found == "amass":
        return "amass", nf.amass_from_npz(path, data, fps, body_model)
    if found == "smplx85":
        return "smplx85", nf.smplx85_from_npz(path, data, fps)
    if found == "params":
        return "params", nf.params_from_npz(path, data, fps)
    return nf.joints_from_npz(path, data, fps, wanted if wanted != "joints" else None)


def save_motion(motion: Motion, path: str | os.PathLike) -> None:
    """Write ``motion`` to ``path`` (.npz), atomically (temp file in the same folder, then
    ``os.replace``): a parameter npz when it has SMPL-X parameters (its joints included if
    present), else a joint npz. Formats in the ``motionscope.engine.io`` docstring."""
    path = os.fspath(path)
    if motion.has_params:
        nf.write_params_npz(motion, path)
    else:
        nf.write_joints_npz(motion, path)
