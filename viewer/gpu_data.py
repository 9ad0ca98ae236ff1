"""GPU-side storage: per-frame data textures uploaded once, and unit primitive meshes.

A motion's per-frame data (joint positions, joint transforms, marker positions) goes to the
GPU once, in a 2D RGBA32F texture; the shaders read frame ``f`` with ``texelFetch``
(``shaders/frame_data.glsl``). Changing frame is a uniform, never an upload, so a
20,000-frame clip plays without allocating anything per frame.
"""

from __future__ import annotations

import math

import numpy as np

#: Widest row of a data texture. Frames are packed whole into rows (as many as fit), so a
#: 20,000-frame clip of 55 joints x 3 texels (165 a frame, 24 frames a row) takes 834 rows,
#: well under the 16384 limit of llvmpipe and of the WebGL2 implementations we care about.
DATA_TEXTURE_WIDTH = 4096


def pack_points(points: np.ndarray) -> np.ndarray:
    """(T, N, 3) positions, NaN where missing -> (T, N, 4) float32 with w = 1 present, 0 missing."""
    points = np.asarray(points, dtype=np.float32)
    if points.ndim == 2:
        points = points[None]
    if points.ndim != 3 or points.shape[2] != 3:
        raise ValueError(f"points must have shape (T, N, 3) or (N, 3), got {points.shape}")
    present = np.all(np.isfinite(points), axis=2, keepdims=True)
    return np.concatenate([np.where(present, points, 0.0), present.astype(np.float32)], axis=2)


class DataTexture:
    """All frames of per-frame data in one RGBA32F texture, uploaded once.

    Args:
        frames: (T, K, 4) float32: K texels per frame (e.g. N points, or 55 joints x 3 rows).

    Frame f's K texels are contiguous in one row, starting at ``origin(f)``; shaders add the
    texel offset to the ``u_origin`` uniform (``shaders/frame_data.glsl``).
    """

    def __init__(self, ctx, frames: np.ndarray):
        frames = np.asarray(frames, dtype=np.float32)
        if frames.ndim == 2:
            frames = frames[None]
        t, k = frames.shape[0], max(frames.shape[1], 1)
        limit = int(ctx.info.get("GL_MAX_TEXTURE_SIZE", 16384))
        if k > limit:
            raise ValueError(f"{k} texels per frame do not fit one texture row (max {limit})")
        self.texels_per_frame = k
        self.num_frames = t
        self.frames_per_row = max(1, min(DATA_TEXTURE_WIDTH, limit) // k)
        rows = -(-t // self.frames_per_row)
        if rows > limit:
            raise ValueError(f"too many frames for one texture: {t} frames of {k} texels")
        width = k * min(self.frames_per_row, t)
        padded = np.zeros((rows * self.frames_per_row, k, 4), np.float32)
        padded[:t, : frames.shape[1]] = frames
        image = padded.reshape(rows, self.frames_per_row * k, 4)[:, :width]
        self.texture = ctx.texture((width, rows), 4, np.ascontiguousarray(image).tobytes(), dtype="f4")
        self.texture.filter = (_nearest(), _nearest())
        self.texture.repeat_x = self.texture.repeat_y = False
        self.nbytes = image.nbytes

    def origin(self, frame: int) -> tuple[int, int]:
        """(x, y) texel where frame ``frame`` (clamped to the clip) starts."""
        f = min(max(int(frame), 0), self.num_frames - 1)
        return (f % self.frames_per_row) * self.texels_per_frame, f // self.frames_per_row

    def use(self, location: int) -> None:
        self.texture.use(location)

    def release(self) -> None:
        self.texture.release()


def _nearest():
    import moderngl

    return moderngl.NEAREST


# ---------------------------------------------------------------------- unit primitives
def uv_sphere(rings: int = 10, segments: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """Unit sphere: (V, 3) float32 positions (equal to the normals), (F, 3) int32 faces."""
    verts = [(0.0, 1.0, 0.0)]
    for i in range(1, rings):
        theta = math.pi * i / rings
        for j in range(segments):
            phi = 2 * math.pi * j / segments
            verts.append((math.sin(theta) * math.cos(phi), math.cos(theta), math.sin(theta) * math.sin(phi)))
    verts.append((0.0, -1.0, 0.0))
    faces = []
    for j in range(segments):  # top cap
        faces.append((0, 1 + (j + 1) % segments, 1 + j))
    for i in range(rings - 2):
        a0 = 1 + i * segments
        b0 = a0 + segments
        for j in range(segments):
            a, a1 = a0 + j, a0 + (j + 1) % segments
            b, b1 = b0 + j, b0 + (j + 1) % segments
            faces += [(a, a1, b), (a1, b1, b)]
    last = len(verts) - 1
    base = 1 + (rings - 2) * segments
    for j in range(segments):  # bottom cap
        faces.append((last, base + j, base + (j + 1) % segments))
    return np.asarray(verts, np.float32), np.asarray(faces, np.int32)


def unit_capsule(rings: int = 4, segments: int = 12) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A capsule between t = 0 and t = 1 for ``segments.vert``.

    Returns (V, 3) unit-sphere offsets (+y along the axis; also the normals), (V,) t values
    (0 for the start half, 1 for the end half) and (F, 3) int32 faces. The two hemispheres'
    equators are joined, which makes the cylinder.
    """
    offsets, ts = [], []
    # Start hemisphere from its pole (-y) to the equator, then the end one from equator to pole.
    lat = [(-math.pi / 2 + (math.pi / 2) * i / rings, 0.0) for i in range(rings + 1)]
    lat += [((math.pi / 2) * i / rings, 1.0) for i in range(rings + 1)]
    for angle, t in lat:
        for j in range(segments):
            phi = 2 * math.pi * j / segments
            offsets.append((math.cos(angle) * math.cos(phi), math.sin(angle), math.cos(angle) * math.sin(phi)))
            ts.append(t)
    faces = []
    for i in range(len(lat) - 1):
        a0, b0 = i * segments, (i + 1) * segments
        for j in range(segments):
            a, a1 = a0 + j, a0 + (j + 1) % segments
            b, b1 = b0 + j, b0 + (j + 1) % segments
            faces += [(a, b, a1), (a1, b, b1)]
    return np.asarray(offsets, np.float32), np.asarray(ts, np.float32), np.asarray(faces, np.int32)


def splat_quad() -> tuple[np.ndarray, np.ndarray]:
    """The quad a contact-shadow caster is drawn as: (4, 2) float32 corners (0 | 1 along the
    caster's axis, -1 | 1 across it: ``shadow_splat.vert``'s ``in_corner``), (2, 3) int32 faces."""
    corners = np.array([[0, -1], [0, 1], [1, -1], [1, 1]], np.float32)
    return corners, np.array([[0, 1, 2], [2, 1, 3]], np.int32)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V, 3) area-weighted unit vertex normals of a triangle mesh."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    face_n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    normals = np.zeros_like(v)
    for k in range(3):
        np.add.at(normals, f[:, k], face_n)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return (normals / np.maximum(length, 1e-12)).astype(np.float32)
