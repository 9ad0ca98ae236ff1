"""The body model as the page skins it: one compact binary message per body model, sent once
per session and cached by the browser under its content hash (``/api/body/<hash>``).

It holds what the desktop's ``MeshDrawable`` uploads that does not depend on the motion: the
template mesh, its faces, the top-4 skin joints and weights (``viewer.body.top_skin_weights``)
and the shape directions, so that each motion only carries its betas, its shaped rest joints
and its frames (``motion_codec``). The page shapes the template with the motion's betas
(``template + shapedirs . betas``, as ``BodyModel.shaped_vertices``), computes the rest
normals as ``viewer.gpu_data.vertex_normals`` does, and draws with ``skinned_mesh.vert``.

    offset  type              field
    0       4 bytes           magic b"MSBD"
    4       uint16            version (1)
    6       uint16            flags: bit 0 faces are uint32 (else uint16), bit 1 front face is clockwise
    8       uint32            V vertices
    12      uint32            F faces
    16      uint16            J joints (55)
    18      uint16            S shape directions
    20      float32 x S       shape direction scale (metres per unit of its int16)
    ...     int16 x J         parents (-1 for the root)
    ...     float32 x 3V      template vertices, metres
    ...     uint16|32 x 3F    faces
    ...     uint8 x 4V        skin joints (the 4 largest weights)
    ...     uint16 x 4V       their weights x 65535 (summing to 65535 +- 2)
    ...     int16 x S x 3V    shape directions, direction-major: direction s's (V, 3) block

About 1.0 MB for the 10,475-vertex SMPL-X topology with 10 shape directions.
"""

from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass

import numpy as np

from motionscope.viewer.body import top_skin_weights

MAGIC = b"MSBD"
VERSION = 1
_HEADER = struct.Struct("<4sHHIIHH")
FLAG_FACES_U32 = 1
FLAG_CLOCKWISE = 2


@dataclass(frozen=True)
class PageBody:
    """What the page skins with (numpy): shapes in the field comments."""

    template: np.ndarray  #: (V, 3) float32
    faces: np.ndarray  #: (F, 3) int
    skin_joints: np.ndarray  #: (V, 4) int
    skin_weights: np.ndarray  #: (V, 4) float32, rows summing to 1
    shapedirs: np.ndarray  #: (V, 3, S) float32
    parents: np.ndarray  #: (J,) int, -1 for the root
    clockwise: bool  #: the template's front faces wind clockwise (``MeshDrawable.front_face``)

    def shaped_vertices(self, betas: np.ndarray) -> np.ndarray:
        """(S,) betas -> (V, 3) rest vertices, as ``BodyModel.shaped_vertices``."""
        return (self.template + np.einsum("vcs,s->vc", self.shapedirs, np.asarray(betas, np.float32))).astype(
            np.float32
        )


def page_body(body_model) -> PageBody:
    """The page's form of a ``BodyModel``."""
    template = body_model.v_template.detach().cpu().numpy().astype(np.float32)
    faces = np.asarray(body_model.faces, np.int64)
    ids, weights = top_skin_weights(body_model.lbs_weights.detach().cpu().numpy())
    v = template.astype(np.float64)
    volume = np.einsum("ij,ij->i", v[faces[:, 0]], np.cross(v[faces[:, 1]], v[faces[:, 2]])).sum() / 6.0
    return PageBody(
        template=template,
        faces=faces,
        skin_joints=ids,
        skin_weights=weights,
        shapedirs=body_model.shapedirs.detach().cpu().numpy().astype(np.float32),
        parents=np.asarray(body_model.parents, np.int64),
        clockwise=bool(volume < 0),
    )


def encode(body: PageBody) -> bytes:
    v, f = len(body.template), len(body.faces)
    s = body.shapedirs.shape[2]
    j = len(body.parents)
    wide = v > 65535
    flags = (FLAG_FACES_U32 if wide else 0) | (FLAG_CLOCKWISE if body.clockwise else 0)
    dirs = np.moveaxis(np.asarray(body.shapedirs, np.float64), 2, 0)  # (S, V, 3)
    scale = np.maximum(np.abs(dirs).reshape(s, -1).max(axis=1, initial=0.0), 1e-30) / 32767.0
    scale = scale.astype(np.float32)
    q = np.round(dirs / scale.astype(np.float64)[:, None, None]).clip(-32767, 32767).astype("<i2")
    w = np.round(np.asarray(body.skin_weights, np.float64) * 65535.0).clip(0, 65535).astype("<u2")
    return b"".join(
        [
            _HEADER.pack(MAGIC, VERSION, flags, v, f, j, s),
            scale.astype("<f4").tobytes(),
            np.asarray(body.parents, "<i2").tobytes(),
            np.asarray(body.template, "<f4").tobytes(),
            np.asarray(body.faces, "<u4" if wide else "<u2").tobytes(),
            np.asarray(body.skin_joints, np.uint8).tobytes(),
            w.tobytes(),
            q.tobytes(),
        ]
    )


def decode(data: bytes) -> PageBody:
    """Inverse of ``encode`` (what the page does); ``ValueError`` for anything else."""
    if len(data) < _HEADER.size:
        raise ValueError(f"body message too short ({len(data)} bytes)")
    magic, version, flags, v, f, j, s = _HEADER.unpack_from(data)
    if magic != MAGIC or version != VERSION:
        raise ValueError(f"not a body message (magic {magic!r}, version {version})")
    face_size = 4 if flags & FLAG_FACES_U32 else 2
    sizes = [4 * s, 2 * j, 12 * v, 3 * f * face_size, 4 * v, 8 * v, 6 * v * s]
    if len(data) != _HEADER.size + sum(sizes):
        raise ValueError(f"body message is {len(data)} bytes, its header says {_HEADER.size + sum(sizes)}")
    at = _HEADER.size
    parts = []
    for size in sizes:
        parts.append(data[at : at + size])
        at += size
    scale = np.frombuffer(parts[0], "<f4")
    dirs = np.frombuffer(parts[6], "<i2").reshape(s, v, 3) * scale.astype(np.float64)[:, None, None]
    return PageBody(
        template=np.frombuffer(parts[2], "<f4").reshape(v, 3),
        faces=np.frombuffer(parts[3], "<u4" if face_size == 4 else "<u2").reshape(f, 3).astype(np.int64),
        skin_joints=np.frombuffer(parts[4], np.uint8).reshape(v, 4).astype(np.int64),
        skin_weights=(np.frombuffer(parts[5], "<u2").reshape(v, 4) / 65535.0).astype(np.float32),
        shapedirs=np.moveaxis(dirs, 0, 2).astype(np.float32),
        parents=np.frombuffer(parts[1], "<i2").astype(np.int64),
        clockwise=bool(flags & FLAG_CLOCKWISE),
    )


def content_hash(data: bytes) -> bytes:
    """The name the message is served and cached under (``/api/body/<hex>``): the first 8
    bytes of its SHA-256."""
    return hashlib.sha256(data).digest()[:8]
