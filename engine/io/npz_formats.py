"""NumPy-based motion files: SMPL-X parameter npz, AMASS npz, joint arrays (.npz / .npy),
and the ``smplx85`` export. The formats themselves are documented in ``motionscope.engine.io``.

Every reader takes the file's arrays (already read by ``read_npz`` / ``read_npy``) and returns
a ``Motion``; every problem becomes a ``MotionFormatError`` naming the file.
"""

from __future__ import annotations

import json
import os
from typing import Any, Mapping, Sequence, TYPE_CHECKING

import numpy as np

from motionscope.engine.io._atomic import atomic_output
from motionscope.engine.io.errors import MotionFormatError
from motionscope.engine.io.formats import TOKEN_FILE_FORMAT
from motionscope.engine.io.tagged_npz import npz_tag
from motionscope.engine.motion import PARAM_FIELDS, PARAM_WIDTH, Motion
from motionscope.engine.skeleton import BODY_JOINTS_22, FIT_JOINTS_28, NUM_JOINTS, SMPLX_NEUTRAL_PELVIS_SHIFT

if TYPE_CHECKING:
    from motionscope.engine.body_model import BodyModel

#: Largest magnitude accepted in a motion array (metres or radians); beyond it a file is corrupt.
MAX_ABS_VALUE = 1e6

#: Keys that carry the frame rate, in the order they are looked up.
FPS_KEYS = ("fps", "mocap_framerate", "mocap_frame_rate")

#: Joint-array formats: name -> the SMPL-X joint ids of the J columns.
JOINT_LAYOUTS: dict[str, tuple[int, ...]] = {
    "smplx55": tuple(range(NUM_JOINTS)),
    "smplx28": FIT_JOINTS_28,
    "humanml22": BODY_JOINTS_22,
}
#: HumanML3D's joint files carry no frame rate; the dataset is 20 fps by convention.
HUMANML3D_FPS = 20.0

#: Rotation taking AMASS's Z-up world to motionscope's Y-up world: (x, y, z) -> (x, z, -y),
#: i.e. -90 degrees about X. Z (up) becomes Y; Y becomes -Z.
AMASS_Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


# ---------------------------------------------------------------------------- reading arrays
#: Keys whose content a reader uses; any other key holding pickled objects (AMASS SMPL-X files
#: carry e.g. ``markers_latent_vids``) is skipped, never unpickled.
MOTION_KEYS = frozenset(PARAM_FIELDS) | {
    "betas",
    "joints",
    "joint_ids",
    "meta_json",
    "poses",
    "trans",
    "smplx85",
    "gender",
    *FPS_KEYS,
}


def read_npz(path: str) -> dict[str, np.ndarray]:
    """The arrays of an .npz archive. Pickled (object) arrays are never unpickled: refused when
    they are a motion key, skipped otherwise."""
    try:
        with np.load(path, allow_pickle=False) as npz:
            if not hasattr(npz, "files"):
                raise MotionFormatError(path, "is a single .npy array, not an .npz archive")
            out = {}
            for key in npz.files:
                try:
                    out[key] = np.asarray(npz[key])
                except ValueError as err:
                    if "pickle" not in str(err):
                        raise
                    if key in MOTION_KEYS or len(npz.files) == 1:
                        raise MotionFormatError(
                            path, f"'{key}' holds pickled Python objects; motionscope reads only plain numeric arrays"
                        ) from None
            return out
    except MotionFormatError:
        raise
    except Exception as err:  # zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, ...
        raise MotionFormatError(path, f"not a readable .npz archive ({type(err).__name__}: {err})") from None


def read_npy(path: str) -> np.ndarray:
    """The array of a .npy file (pickled object arrays refused)."""
    try:
        arr = np.load(path, allow_pickle=False)
    except ValueError as err:
        if "pickle" in str(err):
            raise MotionFormatError(
                path, "holds pickled Python objects; motionscope reads only plain numeric arrays"
            ) from None
        raise MotionFormatError(path, f"not a readable .npy file ({err})") from None
    except Exception as err:
        raise MotionFormatError(path, f"not a readable .npy file ({type(err).__name__}: {err})") from None
    if not isinstance(arr, np.ndarray):
        raise MotionFormatError(path, "is an .npz archive, not a single .npy array")
    return arr


def _numeric(path: str, key: str, value: np.ndarray) -> np.ndarray:
    arr = np.asarray(value)
    if arr.dtype.kind not in "fiu":
        raise MotionFormatError(path, f"'{key}' must be numeric, got dtype {arr.dtype}")
    arr = arr.astype(np.float64)
    if not np.all(np.isfinite(arr)):
        raise MotionFormatError(path, f"'{key}' contains NaN or inf")
    _check_magnitude(path, key, arr)
    return arr


def _check_magnitude(path: str, key: str, arr: np.ndarray) -> None:
    """Refuse absurd magnitudes (they would also overflow the float32 Motion arrays)."""
    with np.errstate(invalid="ignore"):
        big = np.nanmax(np.abs(arr), initial=0.0)
    if big > MAX_ABS_VALUE:
        raise MotionFormatError(
            path, f"'{key}' holds a value of {big:.3g}; motion values must stay below {MAX_ABS_VALUE:.0e} in magnitude"
        )


def _frames_by_width(path: str, key: str, value: np.ndarray, width: int) -> np.ndarray:
    """(T, width) from (T, width), (T, width/3, 3), or a single frame (width,)."""
    arr = _numeric(path, key, value)
    if arr.ndim == 3 and arr.shape[1] * arr.shape[2] == width:
        arr = arr.reshape(arr.shape[0], width)
    elif arr.ndim == 1 and arr.shape[0] == width:
        arr = arr.reshape(1, width)
    if arr.ndim != 2 or arr.shape[1] != width:
        raise MotionFormatError(path, f"'{key}' must have shape (T, {width}), got {arr.shape}")
    if arr.shape[0] == 0:
        raise MotionFormatError(path, f"'{key}' has zero frames")
    return arr


def read_fps(path: str, data: Mapping[str, np.ndarray]) -> float | None:
    """The frame rate stored under one of ``FPS_KEYS``, or None. Must be a positive number."""
    for key in FPS_KEYS:
        if key in data:
            value = np.asarray(data[key])
            if value.dtype.kind not in "fiu" or value.size != 1:
                raise MotionFormatError(
                    path, f"'{key}' must be one number (frames per second), got dtype {value.dtype} shape {value.shape}"
                )
            fps = float(value.reshape(-1)[0])
            if not np.isfinite(fps) or fps <= 0:
                raise MotionFormatError(path, f"'{key}' must be a positive frame rate, got {fps}")
            return fps
    return None


def check_fps(path: str, fps: float | None, what: str = "fps") -> float | None:
    """Validate a caller-given frame rate (e.g. ``--fps``)."""
    if fps is None:
        return None
    try:
        fps = float(fps)
    except (TypeError, ValueError):
        raise MotionFormatError(path, f"{what} must be a number, got {fps!r}") from None
    if not np.isfinite(fps) or fps <= 0:
        raise MotionFormatError(path, f"{what} must be a positive frame rate, got {fps}")
    return fps


def read_meta(path: str, data: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """The ``meta_json`` dictionary (empty when absent)."""
    if "meta_json" not in data:
        return {}
    raw = np.asarray(data["meta_json"])
    if raw.dtype.kind not in "US" or raw.size != 1:
        raise MotionFormatError(path, f"'meta_json' must be one JSON string, got dtype {raw.dtype} shape {raw.shape}")
    text = raw.reshape(-1)[0]
    if isinstance(text, bytes):
        text = text.decode("utf-8", errors="replace")
    try:
        meta = json.loads(str(text))
    except json.JSONDecodeError as err:
        raise MotionFormatError(path, f"'meta_json' is not valid JSON ({err})") from None
    if not isinstance(meta, dict):
        raise MotionFormatError(path, f"'meta_json' must hold a JSON object, got {type(meta).__name__}")
    return meta


def _betas(path: str, data: Mapping[str, np.ndarray], meta: dict) -> np.ndarray | None:
    if "betas" not in data:
        return None
    betas = _numeric(path, "betas", data["betas"])
    if betas.ndim == 2 and betas.shape[0] >= 1:
        if betas.shape[0] > 1 and not np.allclose(betas, betas[:1], atol=1e-6):
            meta["betas_note"] = f"per-frame betas {betas.shape} averaged to one shape"
            betas = betas.mean(axis=0)
        else:
            betas = betas[0]
    if betas.ndim != 1 or betas.size == 0:
        raise MotionFormatError(path, f"'betas' must have shape (S,), got {betas.shape}")
    return betas


def _motion(path: str, **kwargs: Any) -> Motion:
    """Build the Motion; its own validation errors are re-raised naming the file."""
    from motionscope.engine.motion import MotionError

    kwargs.setdefault("meta", {})["source"] = path
    try:
        return Motion(**kwargs)
    except MotionFormatError:
        raise
    except MotionError as err:
        msg = str(err)
        prefix = f"{path}: "
        raise MotionFormatError(path, msg[len(prefix) :] if msg.startswith(prefix) else msg) from None


# ---------------------------------------------------------------------------- joints
def joint_layout(
    path: str, joints: np.ndarray, joint_ids: np.ndarray | Sequence[int] | None, expected_format: str | None = None
) -> tuple[str, tuple[int, ...]]:
    """Decide (format name, joint ids) for a (T, J, 3) joint array.

    With ``joint_ids`` in the file they are used (and checked); otherwise J picks the layout:
    55 -> ``smplx55``, 28 -> ``smplx28`` (``skeleton.FIT_JOINTS_28``), 22 -> ``humanml22``.
    """
    j = joints.shape[1]
    if joint_ids is not None:
        ids = np.asarray(joint_ids)
        if ids.dtype.kind not in "iu" or ids.ndim != 1:
            raise MotionFormatError(
                path, f"'joint_ids' must be a 1-D integer array, got dtype {ids.dtype} shape {ids.shape}"
            )
        if ids.shape[0] != j:
            raise MotionFormatError(path, f"'joint_ids' names {ids.shape[0]} joints, 'joints' has {j}")
        if np.any(ids < 0) or np.any(ids >= NUM_JOINTS) or len(set(ids.tolist())) != j:
            raise MotionFormatError(path, "'joint_ids' must be distinct SMPL-X joint ids in [0, 55)")
        ids_t = tuple(int(i) for i in ids)
        name = next((n for n, lay in JOINT_LAYOUTS.items() if lay == ids_t), "joints")
    else:
        name = next((n for n, lay in JOINT_LAYOUTS.items() if len(lay) == j), None)
        if name is None:
            raise MotionFormatError(
                path,
                f"joint array has {j} joints and no 'joint_ids'; expected 55 (smplx55), 28 (smplx28) or 22 (humanml22)",
            )
        ids_t = JOINT_LAYOUTS[name]
    if expected_format in JOINT_LAYOUTS and JOINT_LAYOUTS[expected_format] != ids_t:
        want = len(JOINT_LAYOUTS[expected_format])
        raise MotionFormatError(
            path,
            f"--input-format {expected_format} expects {want} joints in "
            f"its order, the file has {j} joints" + (" with other joint_ids" if j == want else ""),
        )
    return name, ids_t


def _joint_array(path: str, value: np.ndarray, key: str = "joints") -> np.ndarray:
    arr = np.asarray(value)
    if arr.dtype.kind not in "fiu":
        raise MotionFormatError(path, f"'{key}' must be numeric, got dtype {arr.dtype}")
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise MotionFormatError(path, f"'{key}' must have shape (T, J, 3), got {arr.shape}")
    if arr.shape[0] == 0:
        raise MotionFormatError(path, f"'{key}' has zero frames")
    if arr.shape[1] == 0:
        raise MotionFormatError(path, f"'{key}' has zero joints")
    arr = arr.astype(np.float64)
    if np.any(np.isinf(arr)):
        raise MotionFormatError(path, f"'{key}' contains inf")
    if np.all(np.isnan(arr)):
        raise MotionFormatError(path, f"'{key}' is all NaN")
    _check_magnitude(path, key, arr)
    return arr


def joints_from_array(
    path: str,
    joints: np.ndarray,
    joint_ids: np.ndarray | Sequence[int] | None = None,
    fps: float | None = None,
    meta: dict | None = None,
    expected_format: str | None = None,
) -> tuple[str, Motion]:
    """(format name, Motion) from a (T, J, 3) array. ``fps`` None: 20 for humanml22, else an
    error asking for one. NaN marks a missing joint (kept); inf is refused."""
    joints = _joint_array(path, joints)
    name, ids = joint_layout(path, joints, joint_ids, expected_format)
    if fps is None:
        if name != "humanml22":
            raise MotionFormatError(path, "joint file has no frame rate; pass one (--fps N)")
        fps = HUMANML3D_FPS
    return name, _motion(path, fps=fps, joints=joints, joint_ids=ids, meta=dict(meta or {}))


def joints_from_npz(
    path: str, data: Mapping[str, np.ndarray], fps: float | None, expected_format: str | None = None
) -> tuple[str, Motion]:
    """A joint archive: ``joints`` (T, J, 3) [+ ``joint_ids``, ``fps``, ``meta_json``], or an
    archive holding one (T, J, 3) array under any name (``np.savez(path, arr)``)."""
    key = "joints"
    if key not in data:
        candidates = [k for k, v in data.items() if np.asarray(v).ndim == 3]
        if len(data) != 1 or len(candidates) != 1:
            if npz_tag(data) == TOKEN_FILE_FORMAT:
                raise MotionFormatError(
                    path,
                    "a motionscope token file, not a motion: `motionscope info` "
                    "describes it, `motionscope tokenizer decode` makes a motion of it, "
                    "`motionscope scrub-tokens` opens it",
                )
            raise MotionFormatError(path, f"no 'joints' array (keys: {sorted(data)})")
        key = candidates[0]
    joints = _joint_array(path, data[key], key)
    fps = fps if fps is not None else read_fps(path, data)
    return joints_from_array(path, joints, data.get("joint_ids"), fps, read_meta(path, data), expected_format)


# ---------------------------------------------------------------------------- parameters
def params_from_npz(path: str, data: Mapping[str, np.ndarray], fps: float | None) -> Motion:
    """A SMPL-X parameter archive (format in the package docstring)."""
    missing = [k for k in ("global_orient", "body_pose") if k not in data]
    if missing:
        raise MotionFormatError(
            path, f"SMPL-X parameter file lacks {', '.join(map(repr, missing))} (keys: {sorted(data)})"
        )
    meta = read_meta(path, data)
    params = {
        name: _frames_by_width(path, name, data[name], PARAM_WIDTH[name]) for name in PARAM_FIELDS if name in data
    }
    frames = params["body_pose"].shape[0]
    for name, arr in params.items():
        if arr.shape[0] != frames:
            raise MotionFormatError(path, f"'{name}' has {arr.shape[0]} frames, 'body_pose' has {frames}")
    fps = fps if fps is not None else read_fps(path, data)
    if fps is None:
        raise MotionFormatError(path, "parameter file has no 'fps'; pass one (--fps N)")
    extra: dict[str, Any] = {}
    if "joints" in data:
        joints = _joint_array(path, data["joints"])
        if joints.shape[0] != frames:
            raise MotionFormatError(path, f"'joints' has {joints.shape[0]} frames, parameters have {frames}")
        _, extra["joint_ids"] = joint_layout(path, joints, data.get("joint_ids"))
        extra["joints"] = joints
    return _motion(path, fps=fps, betas=_betas(path, data, meta), meta=meta, **params, **extra)


# ---------------------------------------------------------------------------- AMASS
def rotate_root(
    global_orient: np.ndarray, transl: np.ndarray, rotation: np.ndarray, pelvis: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Rotate a whole SMPL-X motion by ``rotation`` (3, 3) about the world origin.

    The body rotates about its rest pelvis ``pelvis`` (3,) (the root joint's position with
    zero translation), not about ``transl``, so rotating ``transl`` alone would be wrong:
    world joints are x = G(pose) + t with G's root at p, and R x = G'(pose') + t' holds for
    global_orient' = R global_orient and t' = R (t + p) - p.

    Args: global_orient (T, 3) axis-angle, transl (T, 3) metres. Returns both, rotated.
    """
    import torch  # AMASS only: reading other formats needs no torch

    from motionscope.engine.rotations import axis_angle_to_matrix, matrix_to_axis_angle

    r = torch.as_tensor(rotation, dtype=torch.float64)
    orient = matrix_to_axis_angle(r @ axis_angle_to_matrix(torch.as_tensor(global_orient, dtype=torch.float64)))
    p = np.asarray(pelvis, dtype=np.float64).reshape(1, 3)
    new_t = (np.asarray(transl, dtype=np.float64) + p) @ np.asarray(rotation).T - p
    return orient.numpy(), new_t


def rest_pelvis(body_model: BodyModel | None = None, betas: np.ndarray | None = None) -> np.ndarray:
    """(3,) rest pelvis of ``body_model`` with ``betas``; without a body model the published
    SMPL-X neutral pelvis (``skeleton.SMPLX_NEUTRAL_PELVIS_SHIFT``)."""
    if body_model is None:
        return np.asarray(SMPLX_NEUTRAL_PELVIS_SHIFT, dtype=np.float64)
    import torch

    b = None if betas is None else torch.as_tensor(np.asarray(betas), dtype=body_model.v_template.dtype)
    with torch.no_grad():
        return body_model.rest_joints(b)[0, 0].double().cpu().numpy()


#: AMASS ``poses`` widths -> slices of (name, start, stop).
_AMASS_LAYOUTS = {
    165: (
        ("global_orient", 0, 3),
        ("body_pose", 3, 66),
        ("jaw_pose", 66, 69),
        ("leye_pose", 69, 72),
        ("reye_pose", 72, 75),
        ("left_hand_pose", 75, 120),
        ("right_hand_pose", 120, 165),
    ),  # SMPL-X
    156: (
        ("global_orient", 0, 3),
        ("body_pose", 3, 66),
        ("left_hand_pose", 66, 111),
        ("right_hand_pose", 111, 156),
    ),  # SMPL+H
    72: (("global_orient", 0, 3), ("body_pose", 3, 66)),  # SMPL (the two hand slots dropped)
}


def amass_from_npz(
    path: str, data: Mapping[str, np.ndarray], fps: float | None, body_model: BodyModel | None = None
) -> Motion:
    """An AMASS archive, rotated from AMASS's Z-up world to motionscope's Y-up world.

    Keys: ``poses`` (T, 165 SMPL-X | 156 SMPL+H | 72 SMPL) axis-angle, ``trans`` (T, 3) m,
    ``betas`` (S,), ``mocap_framerate`` or ``mocap_frame_rate``; ``gender`` kept in meta.
    The rotation is ``AMASS_Z_UP_TO_Y_UP`` applied by ``rotate_root`` about the body's rest
    pelvis: ``body_model.rest_joints(betas)[0, 0]`` when a body model is given, otherwise
    the published SMPL-X neutral pelvis ``skeleton.SMPLX_NEUTRAL_PELVIS_SHIFT``
    (exact only for that body; with another body the feet may sit a few mm off).
    """
    for key in ("poses", "trans"):
        if key not in data:
            raise MotionFormatError(path, f"AMASS file lacks '{key}' (keys: {sorted(data)})")
    poses = _numeric(path, "poses", data["poses"])
    if poses.ndim != 2 or poses.shape[1] not in _AMASS_LAYOUTS:
        raise MotionFormatError(path, f"'poses' must have shape (T, 165), (T, 156) or (T, 72), got {poses.shape}")
    if poses.shape[0] == 0:
        raise MotionFormatError(path, "'poses' has zero frames")
    trans = _frames_by_width(path, "trans", data["trans"], 3)
    if trans.shape[0] != poses.shape[0]:
        raise MotionFormatError(path, f"'trans' has {trans.shape[0]} frames, 'poses' has {poses.shape[0]}")
    meta: dict[str, Any] = {"up_axis_converted": "AMASS Z-up -> Y-up (-90 deg about X)"}
    if "gender" in data and np.asarray(data["gender"]).dtype.kind in "US":
        meta["gender"] = str(np.asarray(data["gender"]).reshape(-1)[0])
    fps = fps if fps is not None else read_fps(path, data)
    if fps is None:
        raise MotionFormatError(path, "AMASS file has no 'mocap_framerate'; pass one (--fps N)")
    betas = _betas(path, data, meta)
    params = {name: poses[:, a:b] for name, a, b in _AMASS_LAYOUTS[poses.shape[1]]}
    params["global_orient"], params["transl"] = rotate_root(
        params["global_orient"], trans, AMASS_Z_UP_TO_Y_UP, rest_pelvis(body_model, betas)
    )
    return _motion(path, fps=fps, betas=betas, meta=meta, **params)


# ---------------------------------------------------------------------------- smplx85
def smplx85_from_npz(path: str, data: Mapping[str, np.ndarray], fps: float | None) -> Motion:
    """An ``smplx85`` archive: ``smplx85`` (T, 85) + ``fps`` (+ ``meta_json``)."""
    arr = _numeric(path, "smplx85", data["smplx85"])
    if arr.ndim != 2 or arr.shape[1] != 85 or arr.shape[0] == 0:
        raise MotionFormatError(path, f"'smplx85' must have shape (T, 85) with T > 0, got {arr.shape}")
    fps = fps if fps is not None else read_fps(path, data)
    if fps is None:
        raise MotionFormatError(path, "smplx85 file has no 'fps'; pass one (--fps N)")
    # Same split as Motion.from_smplx85 (betas averaged: one shape per clip).
    return _motion(
        path,
        fps=fps,
        global_orient=arr[:, 0:3],
        body_pose=arr[:, 3:66],
        transl=arr[:, 72:75],
        betas=arr[:, 75:85].mean(axis=0),
        meta=read_meta(path, data),
    )


# ---------------------------------------------------------------------------- writing
def _json_ready(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    return value


def _meta_entry(motion: Motion) -> dict[str, np.ndarray]:
    meta = {k: v for k, v in motion.meta.items() if k != "source"}
    if "source" in motion.meta:
        meta["derived_from"] = str(motion.meta["source"])
    if not meta:
        return {}
    try:
        text = json.dumps(_json_ready(meta))
    except TypeError as err:
        raise MotionFormatError(motion.meta.get("source", "motion"), f"meta is not JSON-serialisable ({err})") from None
    return {"meta_json": np.asarray(text)}


def check_output_path(path: str) -> None:
    """An output must be named .npz (``np.savez`` would silently add it) in an existing folder."""
    if os.path.splitext(path)[1].lower() != ".npz":
        raise MotionFormatError(path, "motionscope writes motions as .npz; give the output a .npz name")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise MotionFormatError(path, f"output folder {folder} does not exist")
    if os.path.isdir(path):
        raise MotionFormatError(path, "is a directory; give an output file name")


def _write_npz(path: str, arrays: dict[str, np.ndarray]) -> None:
    check_output_path(path)
    try:
        with atomic_output(path) as handle:
            np.savez(handle, **arrays)  # type: ignore[arg-type]  # numpy stubs take **kwds as allow_pickle
    except OSError as err:
        raise MotionFormatError(path, f"cannot write ({err.strerror or err})") from None


def params_arrays(motion: Motion) -> dict[str, np.ndarray]:
    """What a parameter npz holds for ``motion`` (joints included when present)."""
    arrays: dict[str, np.ndarray] = {k: np.asarray(v, np.float32) for k, v in motion.params_dict().items()}
    arrays["fps"] = np.asarray(float(motion.fps))
    if motion.joints is not None:
        arrays["joints"] = np.asarray(motion.joints, np.float32)
        arrays["joint_ids"] = np.asarray(motion.joint_ids, np.int64)
    arrays.update(_meta_entry(motion))
    return arrays


def write_params_npz(motion: Motion, path: str) -> None:
    """Write ``motion``'s SMPL-X parameters (and joints, if any) as a parameter npz, atomically."""
    if not motion.has_params:
        raise MotionFormatError(
            path, "cannot write a parameter file: the motion has only joints (fit them first: motionscope fit)"
        )
    _write_npz(path, params_arrays(motion))


def write_joints_npz(motion: Motion, path: str) -> None:
    """Write ``joints``, ``joint_ids``, ``fps`` (+ ``meta_json``) atomically."""
    if motion.joints is None:
        raise MotionFormatError(
            path, "cannot write a joint file: the motion has no joints (compute them with a body model first)"
        )
    arrays: dict[str, np.ndarray] = {
        "joints": np.asarray(motion.joints, np.float32),
        "joint_ids": np.asarray(motion.joint_ids, np.int64),
        "fps": np.asarray(float(motion.fps)),
    }
    arrays.update(_meta_entry(motion))
    _write_npz(path, arrays)


def write_smplx85_npz(motion: Motion, path: str) -> None:
    """Write ``smplx85`` (T, 85) float32 + ``fps`` (+ ``meta_json``) atomically."""
    if not motion.has_params:
        raise MotionFormatError(
            path, "cannot write smplx85: the motion has only joints (fit them first: motionscope fit)"
        )
    arrays = {"smplx85": motion.to_smplx85(), "fps": np.asarray(float(motion.fps))}
    arrays.update(_meta_entry(motion))
    _write_npz(path, arrays)
