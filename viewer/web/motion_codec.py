"""The compact binary form a motion reaches the page in (no JSON arrays of floats).

One little-endian message per motion: what the page needs to draw it as the desktop rating
screen draws it -- a parameter motion as the skinned body (its x-ray skeleton on request), a
joint motion as a skeleton, the ground where the desktop puts it -- and nothing else: no
method name, path or metadata (the page is blind by construction).

    offset  type            field
    0       4 bytes         magic b"MSMO"
    4       uint16          version (2)
    6       uint16          flags: bit 0 skinned body (the rotations and shape below follow)
    8       uint32          num_frames T
    12      uint16          num_joints J (columns of the positions)
    14      uint16          num_bones B
    16      float32         fps
    20      float32         ground height, metres
    24      float32         joint radius, metres
    28      float32         bone radius, metres
    32      float32 x 3     bounds min (x, y, z), metres, ground included
    44      float32 x 3     bounds max
    56      float32 x 3     quantisation origin
    68      float32 x 3     quantisation step per axis, metres
    80      uint16          skeleton joints K: spheres are drawn at columns 0..K-1
    82      uint16          S betas (0 unless skinned)
    84      8 bytes         the body it is skinned with: ``/api/body/<these bytes in hex>`` (zeros unless skinned)
    92      uint16 x 2B     bones: (parent column, child column)
    ...     uint8 x 4J      joint colours, RGBA
    ...     uint8 x 4B      bone colours, RGBA
    ...     uint16 x 3TP    positions: origin + q * step; q = 65535 marks a missing joint. P = J
                            columns for a skeleton; for a skinned body P = 1, its root (joint 0)
    skinned only (J = 55, the body model's joints in id order):
    ...     int16 x J       parents (-1 for the root)
    ...     float32 x S     betas the body is shaped with
    ...     float32 x 3J    the shaped body's rest joints, metres
    ...     int16 x 4TJ     each joint's rotation relative to its parent (the body model's pose,
                            ``BodyModel.full_pose_matrices``), unit quaternion (x, y, z, w) x 32767

Both arrays of frames are *planar and delta-coded*: channel by channel (a joint's x over all
frames, then its y, ...), each value the difference (mod 2^16) from the frame before. A motion
changes little from frame to frame, and a joint the motion does not move (most fingers, the
eyes) not at all, so the bytes compress well: the server gzips the message once and serves it
with ``Content-Encoding: gzip``. The page chains the rotations down the tree as the body
model's forward kinematics does (``R_j = R_parent r_j``, ``J_j = J_parent + R_parent (rest_j -
rest_parent)``) and restores each joint's skinning transform as ``viewer.body.joint_transforms``
makes it: ``[R | J - R rest]``.

Positions are quantised per axis over the clip's range: 65,534 steps, so the error is at most
half a step (0.05 mm on a 6 m walk); a quaternion component is off by at most 1.5e-5.
"""

from __future__ import annotations

import dataclasses
import struct
from dataclasses import dataclass

import numpy as np

# imported here, not on first use: the server's first motion should not pay for the imports
from motionscope.viewer.body import body_mesh_node, skeleton_node
from motionscope.viewer.camera import Extent
from motionscope.viewer.motion_scene import place_ground
from motionscope.viewer.scene import Scene

MAGIC = b"MSMO"
VERSION = 2
FLAG_SKINNED = 1
MISSING = 65535
_LEVELS = 65534  # q in 0..65534; 65535 is MISSING
_HEADER = struct.Struct("<4sHHIHH4f3f3f3f3fHH8s")
HEADER_SIZE = _HEADER.size  # 92
#: The x-ray skeleton drawn inside a body (``viewer.ui.app``'s thin radii).
XRAY_JOINT_RADIUS, XRAY_BONE_RADIUS = 0.018, 0.010


@dataclass(frozen=True)
class PageSkin:
    """A skinned body's per-motion data: its shape and every frame's joint rotations."""

    betas: np.ndarray  #: (S,) float32
    rest_joints: np.ndarray  #: (55, 3) float32, the shaped body's rest joints
    rotations: np.ndarray  #: (T, 55, 4) float32 rotations relative to the parent, unit quaternions (x, y, z, w)
    parents: np.ndarray  #: (55,) int, -1 for the root; a parent comes before its children

    def world(self, root: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(T, 55, 3, 3) world rotations and (T, 55, 3) joints, chained from ``root`` (T, 3)
        as the page does (``BodyModel``'s forward kinematics)."""
        import torch

        from motionscope.engine.rotations import quaternion_to_matrix

        local = quaternion_to_matrix(torch.as_tensor(self.rotations, dtype=torch.float64)).numpy()
        rest = self.rest_joints.astype(np.float64)
        r, p = np.empty_like(local), np.empty(local.shape[:2] + (3,))
        for j, parent in enumerate(self.parents):
            if parent < 0:
                r[:, j], p[:, j] = local[:, j], root
            else:
                r[:, j] = r[:, parent] @ local[:, j]
                p[:, j] = p[:, parent] + np.einsum("tcd,d->tc", r[:, parent], rest[j] - rest[parent])
        return r, p

    def transforms(self, root: np.ndarray) -> np.ndarray:
        """(T, 55, 3, 4) skinning transforms ``[R | J - R rest]`` (``viewer.body.joint_transforms``)."""
        r, p = self.world(root)
        t = p - np.einsum("tjcd,jd->tjc", r, self.rest_joints.astype(np.float64))
        return np.concatenate([r, t[..., None]], axis=-1).astype(np.float32)


@dataclass(frozen=True)
class PageMotion:
    """What the page draws: (T, J, 3) joints (NaN = missing), (B, 2) bones, colours, sizes,
    and for a parameter motion its skinning data."""

    fps: float
    joints: np.ndarray  #: (T, J, 3) float32 metres
    bones: np.ndarray  #: (B, 2) int, columns of ``joints``
    joint_colors: np.ndarray  #: (J, 4) float RGBA 0..1
    bone_colors: np.ndarray  #: (B, 4) float RGBA 0..1
    joint_radius: float
    bone_radius: float
    ground_height: float
    skeleton_joints: int = -1  #: spheres at columns 0..K-1 (-1: every column)
    skin: PageSkin | None = None
    body_id: bytes = bytes(8)  #: the first 8 bytes of the body message's SHA-256 (``body_codec.content_hash``)
    #: What ``camera.frame_camera`` frames the view with: the extent of the desktop's scene of
    #: this motion (``Scene.extent``). The server's, not sent.
    extent: Extent | None = None

    def __post_init__(self):
        if self.skeleton_joints < 0:
            object.__setattr__(self, "skeleton_joints", int(self.joints.shape[1]))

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


def page_motion(motion, body_model=None, body_id: bytes = bytes(8)) -> PageMotion:
    """A ``Motion`` as the desktop rating screen shows it (``viewer.ui.app``): a parameter
    motion as the skinned body of ``body_model`` with its x-ray skeleton of the 22 body joints,
    a joint motion as the skeleton of its body joints (pelvis + 21; hands, jaw and eyes
    dropped); the ground where the desktop places it (``place_ground`` over what is drawn)."""
    if motion.has_params:
        if body_model is None:
            raise ValueError("a parameter motion needs a body model to be drawn")
        mesh = body_mesh_node(body_model, motion)
        posed = dataclasses.replace(motion, joints=mesh.joints, joint_ids=tuple(range(mesh.joints.shape[1])))
        node = skeleton_node(posed, body_joints_only=True)
        scene = Scene(nodes=[mesh, node])
        ground = place_ground(scene)
        parents = np.asarray(body_model.parents, np.int64)
        if np.any(parents >= np.arange(len(parents))):
            raise ValueError("the body model's joints must come after their parents")
        skin = PageSkin(
            betas=_betas(motion, body_model),
            rest_joints=_rest_joints(body_model, motion),
            rotations=_quaternions(_local_rotations(body_model, motion)),
            parents=parents,
        )
        k = len(node.joint_ids)  # the body joints are the first columns of all 55
        colors = np.ones((mesh.joints.shape[1], 4))
        colors[:k] = node.joint_colors()
        return PageMotion(
            fps=float(motion.fps),
            joints=mesh.joints,
            bones=np.asarray(node.bones(), np.int64).reshape(-1, 2),
            joint_colors=colors,
            bone_colors=np.asarray(node.bone_colors(), np.float64),
            joint_radius=XRAY_JOINT_RADIUS,
            bone_radius=XRAY_BONE_RADIUS,
            ground_height=float(ground),
            skeleton_joints=k,
            skin=skin,
            body_id=body_id,
            extent=scene.extent(),
        )
    node = skeleton_node(motion, body_model, body_joints_only=True)
    if not node.joint_ids:  # a joint file without body joints: draw what it has
        node = skeleton_node(motion, body_model)
    scene = Scene(fps=float(motion.fps))
    scene.add(node)
    ground = place_ground(scene)
    return PageMotion(
        fps=float(motion.fps),
        joints=np.asarray(node.joints, np.float32),
        bones=np.asarray(node.bones(), np.int64).reshape(-1, 2),
        joint_colors=np.asarray(node.joint_colors(), np.float64),
        bone_colors=np.asarray(node.bone_colors(), np.float64),
        joint_radius=node.joint_radius,
        bone_radius=node.bone_radius,
        ground_height=float(ground),
        extent=scene.extent(),
    )


def _betas(motion, body_model) -> np.ndarray:
    """The ``num_betas`` shape coefficients the body model shapes this motion with (zero-padded)."""
    out = np.zeros(body_model.num_betas, np.float32)
    if motion.betas is not None:
        given = np.asarray(motion.betas, np.float32).reshape(-1)[: body_model.num_betas]
        out[: len(given)] = given
    return out


def _rest_joints(body_model, motion) -> np.ndarray:
    import torch

    with torch.no_grad():
        betas = None if motion.betas is None else torch.as_tensor(motion.betas)
        return body_model.rest_joints(betas)[0].cpu().numpy().astype(np.float32)


def _local_rotations(body_model, motion, batch: int = 1024) -> np.ndarray:
    """(T, 55, 3, 3) the body model's local joint rotations of a parameter motion."""
    import torch

    device, dtype = body_model.v_template.device, body_model.v_template.dtype
    params = {n: v for n, v in motion.params_dict().items() if n not in ("betas", "transl")}
    out = []
    with torch.no_grad():
        for s in range(0, motion.num_frames, batch):
            part = {n: torch.as_tensor(v[s : s + batch], device=device, dtype=dtype) for n, v in params.items()}
            out.append(body_model.full_pose_matrices(**part).cpu().numpy())
    return np.concatenate(out).astype(np.float64)


def _quaternions(rotations: np.ndarray) -> np.ndarray:
    """(T, J, 3, 3) -> (T, J, 4) unit quaternions, signs chosen so that each joint's runs on
    smoothly from frame to frame (q and -q are the same rotation; small deltas pack well)."""
    import torch

    from motionscope.engine.rotations import matrix_to_quaternion

    q = matrix_to_quaternion(torch.as_tensor(np.asarray(rotations, np.float64))).numpy()
    if len(q) > 1:
        flips = np.einsum("tjc,tjc->tj", q[1:], q[:-1]) < 0
        sign = np.cumprod(np.where(flips, -1.0, 1.0), axis=0)
        q[1:] *= sign[..., None]
    return q.astype(np.float32)


def _u8(colors: np.ndarray) -> bytes:
    return np.clip(np.round(np.asarray(colors, np.float64) * 255.0), 0, 255).astype(np.uint8).tobytes()


def _planar_delta(q: np.ndarray) -> bytes:
    """(T, ...) 16-bit values -> channel-major bytes, each channel delta-coded mod 2^16."""
    flat = np.asarray(q).reshape(len(q), -1).astype(np.int64).T  # (C, T)
    delta = np.diff(flat, axis=1, prepend=0) & 0xFFFF
    return delta.astype("<u2").tobytes()


def _undo_planar_delta(data: bytes, frames: int, shape: tuple[int, ...], dtype: str) -> np.ndarray:
    channels = int(np.prod(shape))
    delta = np.frombuffer(data, "<u2").reshape(channels, frames).astype(np.int64)
    values = (np.cumsum(delta, axis=1) & 0xFFFF).astype(np.uint16).view(dtype)
    return values.T.reshape((frames, *shape))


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
    if m.skin is not None:  # only the root's positions are sent: quantised over its range
        finite = joints[:, 0][present[:, 0]]
    origin = finite.min(axis=0) if len(finite) else np.zeros(3)
    span = (finite.max(axis=0) - origin) if len(finite) else np.zeros(3)
    step = np.where(span > 0, span / _LEVELS, 1.0).astype(np.float32).astype(np.float64)
    origin = origin.astype(np.float32).astype(np.float64)  # quantise against what the page will use
    q = np.clip(np.round((np.where(present[..., None], joints, origin) - origin) / step), 0, _LEVELS)
    q = np.where(present[..., None], q, MISSING).astype(np.uint16)
    skin = m.skin
    if skin is not None:
        q = q[:, :1]  # the root: the page chains the other joints from it
    s = 0 if skin is None else len(skin.betas)
    header = _HEADER.pack(
        MAGIC,
        VERSION,
        FLAG_SKINNED if skin is not None else 0,
        t,
        j,
        b,
        float(m.fps),
        float(m.ground_height),
        float(m.joint_radius),
        float(m.bone_radius),
        *lo,
        *hi,
        *origin,
        *step,
        int(m.skeleton_joints),
        s,
        bytes(m.body_id),
    )
    parts = [header, np.asarray(m.bones, "<u2").tobytes(), _u8(m.joint_colors), _u8(m.bone_colors), _planar_delta(q)]
    if skin is not None:
        if skin.rotations.shape != (t, j, 4):
            raise ValueError(f"rotations must be ({t}, {j}, 4), got {skin.rotations.shape}")
        rot = np.round(np.clip(skin.rotations, -1.0, 1.0) * 32767.0).astype(np.int16).view(np.uint16)
        parts += [
            np.asarray(skin.parents, "<i2").tobytes(),
            np.asarray(skin.betas, "<f4").tobytes(),
            np.asarray(skin.rest_joints, "<f4").tobytes(),
            _planar_delta(rot),
        ]
    return b"".join(parts)


def decode(data: bytes) -> PageMotion:
    """Inverse of ``encode`` (what the page does in JavaScript); raises ``ValueError`` for a
    message that is not one."""
    if len(data) < HEADER_SIZE:
        raise ValueError(f"motion message too short ({len(data)} bytes)")
    magic, version, flags, t, j, b, fps, ground, jr, br, *rest = _HEADER.unpack_from(data)
    if magic != MAGIC or version != VERSION:
        raise ValueError(f"not a motion message (magic {magic!r}, version {version})")
    origin, step, (k, s, body_id) = np.array(rest[6:9]), np.array(rest[9:12]), rest[12:15]
    skinned = bool(flags & FLAG_SKINNED)
    columns = 1 if skinned else j
    expected = (
        HEADER_SIZE + 4 * b + 4 * j + 4 * b + 6 * t * columns + ((2 * j + 4 * s + 12 * j + 8 * t * j) if skinned else 0)
    )
    if len(data) != expected:
        raise ValueError(f"motion message is {len(data)} bytes, its header says {expected}")
    at = HEADER_SIZE
    bones = np.frombuffer(data, "<u2", 2 * b, at).reshape(b, 2).astype(np.int64)
    at += 4 * b
    jc = np.frombuffer(data, np.uint8, 4 * j, at).reshape(j, 4) / 255.0
    at += 4 * j
    bc = np.frombuffer(data, np.uint8, 4 * b, at).reshape(b, 4) / 255.0
    at += 4 * b
    q = _undo_planar_delta(data[at : at + 6 * t * columns], t, (columns, 3), "<u2")
    at += 6 * t * columns
    joints = (origin + q * step).astype(np.float32)
    joints[np.any(q == MISSING, axis=2)] = np.nan
    skin = None
    if skinned:
        parents = np.frombuffer(data, "<i2", j, at).astype(np.int64)
        at += 2 * j
        betas = np.frombuffer(data, "<f4", s, at).copy()
        at += 4 * s
        rest_joints = np.frombuffer(data, "<f4", 3 * j, at).reshape(j, 3).copy()
        at += 12 * j
        rot = _undo_planar_delta(data[at:], t, (j, 4), "<i2").astype(np.float32) / 32767.0
        rot /= np.linalg.norm(rot, axis=-1, keepdims=True)  # the int16 rounding, as the page does
        skin = PageSkin(betas=betas, rest_joints=rest_joints, rotations=rot, parents=parents)
        joints = skin.world(joints[:, 0].astype(np.float64))[1].astype(np.float32)
    return PageMotion(
        fps=fps,
        joints=joints,
        bones=bones,
        joint_colors=jc,
        bone_colors=bc,
        joint_radius=jr,
        bone_radius=br,
        ground_height=ground,
        skeleton_joints=k,
        skin=skin,
        body_id=body_id,
    )
