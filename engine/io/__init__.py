"""Motion files: readers, writers, and the formats motionscope reads and writes.

Entry points::

    from motionscope.engine.io import load_motion, save_motion, MotionFormatError
    motion = load_motion("walk.bvh")                # format decided by content
    motion = load_motion("clip.npy", fps=30)         # joint arrays may need a frame rate
    save_motion(motion, "out.npz")                   # atomic (temp file + os.replace)
    with atomic_output("other.bin") as handle: ...   # the same for any other output file

Every reader returns a ``Motion`` (Y up, body facing +Z, metres, radians, its own fps)
and raises ``MotionFormatError`` (a ``MotionError``, a ``ValueError``) whose message starts
with the file path and says the problem, e.g.
``"walk.bvh: truncated BVH: MOTION section has 120 frames, expected 524"``.

Formats (``input_format``; ``auto`` detects them by content)
---------------------------------------------------------------

``params`` — the SMPL-X parameter npz motionscope writes (write these files the same way):

=====================  ===========  ===========================================================
key                    shape        meaning
=====================  ===========  ===========================================================
global_orient          (T, 3)       pelvis rotation, axis-angle (radians)
transl                 (T, 3)       translation, metres (as in ``smplx``: added to every joint;
                                    not the pelvis position). Optional on read (zeros).
body_pose              (T, 63)      joints 1..21, axis-angle ((T, 21, 3) is accepted on read)
betas                  (S,)         optional shape coefficients (one shape per clip)
left_hand_pose,        (T, 45)      optional, axis-angle, 15 joints each
right_hand_pose
jaw_pose, leye_pose,   (T, 3)       optional
reye_pose
fps                    ()           float frames per second; ``mocap_framerate`` /
                                    ``mocap_frame_rate`` are read as fps too
joints, joint_ids      (T, J, 3),   optional joint positions (metres) and the SMPL-X id of
                       (J,)         each column
meta_json              ()           optional JSON string: prompt, labels, category,
                                    segments, ... (``Motion.meta``)
=====================  ===========  ===========================================================

Joint files motionscope writes: npz with ``joints`` (T, J, 3) float32 metres, ``joint_ids`` (J,)
int64 SMPL-X ids, ``fps`` and optionally ``meta_json``. On read, joint arrays (``.npy``, or an
``.npz`` with ``joints`` or with one (T, J, 3) array) without ``joint_ids`` are recognised by J:

- ``smplx55``: all 55 SMPL-X joints in id order;
- ``smplx28``: the 28 fitting joints, ``skeleton.FIT_JOINTS_28`` order;
- ``humanml22``: the first 22 SMPL-X joints (HumanML3D's order), 20 fps when the file has none.

Other joint files need an fps in the file or ``fps=``. NaN marks a missing joint.

``amass`` — AMASS npz: ``poses`` (T, 165 SMPL-X | 156 SMPL+H | 72 SMPL), ``trans`` (T, 3),
``betas``, ``mocap_framerate`` or ``mocap_frame_rate``. AMASS is Z-up: the loader rotates it
to Y-up (-90 degrees about X) about the body's rest pelvis, t' = R (t + p) - p, with
p = ``body_model.rest_joints(betas)[0, 0]`` when a body model is passed, otherwise the
published SMPL-X neutral pelvis ``skeleton.SMPLX_NEUTRAL_PELVIS_SHIFT``.

``smplx85`` — what ``motionscope export --to smplx85`` writes: ``smplx85`` (T, 85) float32 in
the MotionMillion layout (``Motion.to_smplx85``: [0:3] global_orient, [3:66] body_pose,
[66:72] zeros, [72:75] transl, [75:85] betas) and ``fps`` (+ ``meta_json``).

``bvh`` — any BVH hierarchy (``bvh.py``): forward kinematics to metres (``bvh_scale``, or the
unit detected from the skeleton's size), the rig's name map to SMPL-X joint ids (detected from
the names: CMU, Character Creator, Mixamo-style; or the user's ``joint_map``, ``rigs.py``), and
an added T-pose before the take dropped (``cmu.py``).
"""

import importlib

# Names resolve on first use (PEP 562), so ``from motionscope.engine.io import INPUT_FORMATS``
# imports no reader and a BVH read imports no torch: a command starts with what it needs.
_SOURCE = {
    "atomic_output": "_atomic",
    "CMU_SCALE": "formats",
    "INPUT_FORMATS": "formats",
    "BVHData": "bvh",
    "parse_bvh": "bvh",
    "read_bvh": "bvh",
    "world_positions": "bvh",
    "BVH_TO_SMPLX_SYNONYMS": "rigs",
    "CC_TO_SMPLX": "rigs",
    "JointMap": "rigs",
    "JointMapError": "rigs",
    "match_rig": "rigs",
    "read_joint_map": "rigs",
    "smplx_mapping": "rigs",
    "bvh_to_motion": "cmu",
    "MotionFormatError": "errors",
    "load_motion": "loader",
    "save_motion": "loader",
    "AMASS_Z_UP_TO_Y_UP": "npz_formats",
    "HUMANML3D_FPS": "npz_formats",
    "JOINT_LAYOUTS": "npz_formats",
    "rotate_root": "npz_formats",
    "write_joints_npz": "npz_formats",
    "write_params_npz": "npz_formats",
    "write_smplx85_npz": "npz_formats",
    "npz_tag": "tagged_npz",
    "read_tagged_npz": "tagged_npz",
    "JsonFileError": "json_files",
    "read_json": "json_files",
    "read_json_lines": "json_files",
}


def __getattr__(name: str):
    if name not in _SOURCE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_SOURCE[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(list(globals()) + list(_SOURCE))


__all__ = [
    "load_motion",
    "save_motion",
    "MotionFormatError",
    "INPUT_FORMATS",
    "read_bvh",
    "parse_bvh",
    "world_positions",
    "BVHData",
    "CMU_SCALE",
    "bvh_to_motion",
    "smplx_mapping",
    "BVH_TO_SMPLX_SYNONYMS",
    "CC_TO_SMPLX",
    "JointMap",
    "JointMapError",
    "match_rig",
    "read_joint_map",
    "write_params_npz",
    "write_joints_npz",
    "write_smplx85_npz",
    "rotate_root",
    "AMASS_Z_UP_TO_Y_UP",
    "JOINT_LAYOUTS",
    "HUMANML3D_FPS",
    "atomic_output",
    "read_tagged_npz",
    "npz_tag",
    "read_json",
    "read_json_lines",
    "JsonFileError",
]
