"""The compact binary form a motion reaches the page in (no JSON arrays of floats).

One little-endian message per motion: what the page needs to draw it as the desktop viewer
draws a skeleton (joints as spheres, bones as capsules, side colours, the ground under it)
and nothing else -- no method name, path or metadata (the page is blind by construction).

    offset  type            field
    0       4 bytes         magic b"MSMO"
    4       uint16          version (1)
    6       uint16          reserved (0)
    8       uint32          num_frames T
    12      uint16          num_joints J
    14      uint16          num_bones B
    16      float32         fps
    20      float32         ground height, metres
    24      float32         joint radius, metres
    28      float32         bone radius, metres
    32      float32 x 3     bounds min (x, y, z), metres, ground included
    44      float32 x 3     bounds max
    56      float32 x 3     quantisation origin
    68      float32 x 3     quantisation step per axis, metres
    80      uint16 x 2B     bones: (parent column, child column)
    ...     uint8 x 4J      joint colours, RGBA
    ...     uint8 x 4B      bone colours, RGBA
    ...     uint16 x 3TJ    positions: origin + q * step; q = 65535 marks a missing joint

Positions are quantised per axis over the clip's range: 65,534 steps, so the error is at most
half a step (0.05 mm on a 6 m walk) at 6 bytes a joint; a 20-second 30 fps clip of the 22
body joints is 79 kB.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

# imported here, not on first use: the server's first motion should not pay for the imports
from motionscope.viewer.body import skeleton_node
from motionscope.viewer.motion_scene import place_ground
from motionscope.viewer.scene import Scene

MAGIC = b"MSMO"
VERSION = 1
MISSING = 65535
_LEVELS = 65534  # q in 0..65534; 65535 is MISSING
_HEADER = struct.Struct("<4sHHIHH4f3f3f3f3f")
HEADER_SIZE = _HEADER.size  # 80


@dataclass(frozen=True)
class PageMotion:
    """What the page draws: (T, J, 3) joints (NaN = missing), (B, 2) bones, colours, sizes."""

    fps: float
    joints: np.ndarray          #: (T, J, 3) float32 metres
    bones: np.ndarray           #: (B, 2) int, columns of ``joints``
    joint_colors: np.ndarray    #: (J, 4) float RGBA 0..1
    bone_colors: np.ndarray     #: (B, 4) float RGBA 0..1
    joint_radius: float
    bone_radius: float
    ground_height: float

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(3,), (3,) min and max over all frames, the ground height included in y."""
        pts = self.joints.reshape(-1, 3)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if not len(pts):
            lo, hi = np.zeros(3), np.zeros(3)
        else:
            lo, hi = pts.min(axis=0).astype(np.float64), pts.max(axis=0).astype(np.float64)
        lo[1] = min(lo[1], self.ground_height)
        return lo, hi


def page_motion(motion, body_model=None) -> PageMotion:
    """A ``Motion`` as the page draws it: the desktop's skeleton of its body joints (pelvis +
    21; hands, jaw and eyes dropped) and the ground the desktop would place under it.
    A parameter-only motion needs ``body_model`` for its joints."""
    node = skeleton_node(motion, body_model, body_joints_only=True)
    if not node.joint_ids:  # a joint file without body joints: draw what it has
        node = skeleton_node(motion, body_model)
    scene = Scene(fps=float(motion.fps))
    scene.add(node)
    ground = place_ground(scene)
    return PageMotion(fps=float(motion.fps), joints=np.asarray(node.joints, np.float32),
                      bones=np.asarray(node.bones(), np.int64).reshape(-1, 2),
                      joint_colors=np.asarray(node.joint_colors(), np.float64),
                      bone_colors=np.asarray(node.bone_colors(), np.float64),
                      joint_radius=node.joint_radius, bone_radius=node.bone_radius, ground_height=float(ground))


def _u8(colors: np.ndarray) -> bytes:
    return np.clip(np.round(np.asarray(colors, np.float64) * 255.0), 0, 255).astype(np.uint8).tobytes()


def encode(m: PageMotion) -> bytes:
    """``PageMotion`` -> the binary message described in the module docstring."""
    joints = np.asarray(m.joints, np.float64)
    t, j, _ = joints.shape
    b = len(m.bones)
    if j > 65535 or b > 65535:
        raise ValueError(f"too many joints or bones for the page format ({j}, {b})")
    present = np.all(np.isfinite(joints), axis=2)
    lo, hi = m.bounds()
    finite = joints[present]
    origin = finite.min(axis=0) if len(finite) else np.zeros(3)
    span = (finite.max(axis=0) - origin) if len(finite) else np.zeros(3)
    step = np.where(span > 0, span / _LEVELS, 1.0).astype(np.float32).astype(np.float64)
    origin = origin.astype(np.float32).astype(np.float64)  # quantise against what the page will use
    q = np.clip(np.round((np.where(present[..., None], joints, origin) - origin) / step), 0, _LEVELS)
    q = np.where(present[..., None], q, MISSING).astype("<u2")
    header = _HEADER.pack(MAGIC, VERSION, 0, t, j, b, float(m.fps), float(m.ground_height),
                          float(m.joint_radius), float(m.bone_radius), *lo, *hi, *origin, *step)
    return b"".join([header, np.asarray(m.bones, "<u2").tobytes(), _u8(m.joint_colors), _u8(m.bone_colors),
                     q.tobytes()])


def decode(data: bytes) -> PageMotion:
    """Inverse of ``encode`` (what the page does in JavaScript); raises ``ValueError`` for a
    message that is not one."""
    if len(data) < HEADER_SIZE:
        raise ValueError(f"motion message too short ({len(data)} bytes)")
    magic, version, _, t, j, b, fps, ground, jr, br, *rest = _HEADER.unpack_from(data)
    if magic != MAGIC or version != VERSION:
        raise ValueError(f"not a motion message (magic {magic!r}, version {version})")
    origin, step = np.array(rest[6:9]), np.array(rest[9:12])
    expected = HEADER_SIZE + 4 * b + 4 * j + 4 * b + 6 * t * j
    if len(data) != expected:
        raise ValueError(f"motion message is {len(data)} bytes, its header says {expected}")
    at = HEADER_SIZE
    bones = np.frombuffer(data, "<u2", 2 * b, at).reshape(b, 2).astype(np.int64)
    at += 4 * b
    jc = np.frombuffer(data, np.uint8, 4 * j, at).reshape(j, 4) / 255.0
    at += 4 * j
    bc = np.frombuffer(data, np.uint8, 4 * b, at).reshape(b, 4) / 255.0
    at += 4 * b
    q = np.frombuffer(data, "<u2", 3 * t * j, at).reshape(t, j, 3)
    joints = (origin + q * step).astype(np.float32)
    joints[np.any(q == MISSING, axis=2)] = np.nan
    return PageMotion(fps=fps, joints=joints, bones=bones, joint_colors=jc, bone_colors=bc,
                      joint_radius=jr, bone_radius=br, ground_height=ground)
