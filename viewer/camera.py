"""An orbit camera: target point, yaw, pitch, distance; presets; framing; projection math.

Framing a view is one function, ``frame_camera(extents, aspect, preset)``: every view that
shows motion (``motionscope render``, ``view``, each screen, the web page) gets its camera
from it, so they all frame a clip alike. Its input, ``Extent``, is plain numpy (each frame's
box of the motion's points and the root a follow camera tracks), and nothing here imports GL,
so the web server frames its pages with it too.

World conventions (docs/architecture.md, Conventions): metres, Y up, a body in its rest pose faces +Z, its left is +X.
So ``front`` looks at the face from +Z, ``side`` looks at the body's left side from +X,
``top`` looks down from +Y (the body's front towards the bottom of the image), and
``three_quarter`` (the default) sits between front and side, a little above.

All matrices are numpy float32 (4, 4) in the usual row-major maths layout (``M @ p`` with
column vectors); ``gl_bytes`` transposes them into the column-major order GL expects.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from motionscope.viewer.options import CAMERA_CHOICES, PRESETS

#: ``auto`` picks ``follow`` when a clip's root travels further than this horizontally
#: (metres: the diagonal of its x, z range), else ``three_quarter``.
FOLLOW_TRAVEL = 2.5
#: Room around joint bounds for the flesh and the joint spheres (metres; below / above):
#: joints sit inside the body, the head joint ~0.15 m under the top of the head.
FLESH_PAD_LO = (0.08, 0.04, 0.08)
FLESH_PAD_HI = (0.08, 0.18, 0.08)
#: Framed when a view shows nothing: a standing person at the origin.
EMPTY_BOX = (np.array([-0.5, 0.0, -0.5]), np.array([0.5, 1.8, 0.5]))


def gl_bytes(matrix: np.ndarray) -> bytes:
    """A (4, 4) maths-layout matrix as the 64 column-major float32 bytes of a GLSL mat4."""
    return np.ascontiguousarray(np.asarray(matrix, dtype=np.float32).T).tobytes()


def look_at(eye: np.ndarray, target: np.ndarray, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """(4, 4) world -> view matrix (the camera looks down its -Z axis)."""
    eye = np.asarray(eye, np.float64)
    forward = np.asarray(target, np.float64) - eye
    forward /= max(np.linalg.norm(forward), 1e-12)
    right = np.cross(forward, np.asarray(up, np.float64))
    if np.linalg.norm(right) < 1e-9:  # looking straight along up: pick any right
        right = np.cross(forward, (0.0, 0.0, -1.0))
    right /= np.linalg.norm(right)
    true_up = np.cross(right, forward)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = right, true_up, -forward
    m[:3, 3] = -m[:3, :3] @ eye
    return m.astype(np.float32)


def perspective(fov_y_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """(4, 4) OpenGL perspective projection (clip z in [-w, w])."""
    f = 1.0 / math.tan(math.radians(fov_y_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m.astype(np.float32)


@dataclass
class Camera:
    """Orbit camera around ``target``.

    Attributes:
        target: (3,) metres, the point looked at.
        yaw, pitch: degrees (see ``PRESETS``); distance: metres from target to eye.
        fov_y: vertical field of view, degrees.
        follow: when True, ``update`` moves the target with the scene's root each frame.
    """

    target: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.9, 0.0]))
    yaw: float = 35.0
    pitch: float = 15.0
    distance: float = 4.0
    fov_y: float = 40.0
    follow: bool = False
    #: Height (y) the follow mode keeps the target at; set by ``frame`` and ``pan``.
    follow_height: float = 0.9
    #: (dx, dz) the follow mode keeps between the root and the target; ``frame`` sets it to
    #: its re-centring shift, ``pan`` adds to it.
    follow_offset: tuple[float, float] = (0.0, 0.0)
    #: The preset the camera was last set to (``set_preset``); views show it.
    preset_name: str = "three_quarter"

    # ------------------------------------------------------------------ geometry
    @property
    def direction(self) -> np.ndarray:
        """(3,) unit vector from the target towards the eye."""
        yaw, pitch = math.radians(self.yaw), math.radians(self.pitch)
        return np.array([math.cos(pitch) * math.sin(yaw), math.sin(pitch), math.cos(pitch) * math.cos(yaw)])

    @property
    def eye(self) -> np.ndarray:
        return np.asarray(self.target, np.float64) + self.distance * self.direction

    def view_matrix(self) -> np.ndarray:
        up = (0.0, 1.0, 0.0)
        if abs(self.pitch) > 89.5:  # straight down: the screen's up is the body's back (-Z)
            up = (-math.sin(math.radians(self.yaw)), 0.0, -math.cos(math.radians(self.yaw)))
        return look_at(self.eye, self.target, up)

    def clip_planes(self) -> tuple[float, float]:
        near = max(0.02, 0.02 * self.distance)
        return near, max(60.0, 30.0 * self.distance)

    def projection_matrix(self, aspect: float) -> np.ndarray:
        near, far = self.clip_planes()
        return perspective(self.fov_y, aspect, near, far)

    def view_projection(self, aspect: float) -> np.ndarray:
        return self.projection_matrix(aspect) @ self.view_matrix()

    def project(self, points: np.ndarray, size: tuple[int, int]) -> np.ndarray:
        """World points (..., 3) -> pixel coordinates (..., 2) in an image of ``size``
        (width, height): x to the right, y down from the top row, pixel centres at +0.5."""
        points = np.asarray(points, np.float64)
        w, h = size
        mvp = self.view_projection(w / h).astype(np.float64)
        homo = np.concatenate([points, np.ones(points.shape[:-1] + (1,))], axis=-1)
        clip = homo @ mvp.T
        ndc = clip[..., :3] / clip[..., 3:4]
        x = (ndc[..., 0] + 1.0) * 0.5 * w
        y = (1.0 - ndc[..., 1]) * 0.5 * h
        return np.stack([x, y], axis=-1)

    # ------------------------------------------------------------------ interaction
    def orbit(self, d_yaw: float, d_pitch: float) -> None:
        """Turn around the target by degrees (pitch kept within [-89, 89])."""
        self.yaw = (self.yaw + d_yaw) % 360.0
        self.pitch = float(np.clip(self.pitch + d_pitch, -89.0, 89.0))

    def pan(self, dx: float, dy: float) -> None:
        """Move target and eye in the view plane; dx, dy in units of the view height
        at the target (so a drag across the whole viewport moves by one screen)."""
        view = self.view_matrix()
        right, up = view[0, :3].astype(np.float64), view[1, :3].astype(np.float64)
        scale = 2.0 * self.distance * math.tan(math.radians(self.fov_y) / 2.0)
        move = scale * (-dx * right + dy * up)
        self.target = np.asarray(self.target, np.float64) + move
        self.follow_height = float(self.target[1])
        self.follow_offset = (self.follow_offset[0] + float(move[0]), self.follow_offset[1] + float(move[2]))

    def zoom(self, factor: float) -> None:
        """Multiply the distance by ``factor`` (< 1 moves closer)."""
        self.distance = float(np.clip(self.distance * factor, 0.05, 500.0))

    # ------------------------------------------------------------------ framing
    def frame(self, lo: np.ndarray, hi: np.ndarray, aspect: float = 4 / 3, margin: float = 1.12) -> None:
        """Point at the box [lo, hi] (world, metres) and move back until all its corners
        fit in the view (with ``margin`` > 1 of room) for the given aspect ratio."""
        lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
        self.target = (lo + hi) / 2.0
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        view = self.view_matrix()[:3, :3].astype(np.float64)  # rotation part only
        tan_y = math.tan(math.radians(self.fov_y) / 2.0) / margin
        tan_x = tan_y * aspect
        # For a fixed target the closest distance that keeps every corner inside is exact:
        # corner (x, y, z) in view axes (z towards the eye) needs d >= z + |x| / tan.
        # Perspective makes the near side look bigger, so the box's centre is not the
        # centre of its image: re-centre the image of the box and solve again, a few rounds.
        for round_ in range(4):
            local = (corners - self.target) @ view.T
            need = np.maximum(local[:, 2] + np.abs(local[:, 0]) / tan_x, local[:, 2] + np.abs(local[:, 1]) / tan_y)
            self.distance = float(max(need.max(), 0.3))
            if round_ == 3:
                break
            depth = self.distance - local[:, 2]
            if np.any(depth <= 1e-3):
                break
            ndc_x, ndc_y = local[:, 0] / (depth * tan_x), local[:, 1] / (depth * tan_y)
            mid_x = (ndc_x.min() + ndc_x.max()) / 2.0
            mid_y = (ndc_y.min() + ndc_y.max()) / 2.0
            self.target = self.target + self.distance * (mid_x * tan_x * view[0] + mid_y * tan_y * view[1])
        self.follow_height = float(self.target[1])
        center = (lo + hi) / 2.0
        self.follow_offset = (float(self.target[0] - center[0]), float(self.target[2] - center[2]))

    def update(self, root: np.ndarray | None) -> None:
        """Per-frame hook: in follow mode, keep the target over ``root`` (3,) (plus the
        framing's ``follow_offset``, at ``follow_height``)."""
        if self.follow and root is not None and np.all(np.isfinite(root)):
            self.target = self.target_at(root)

    @classmethod
    def preset(
        cls, name: str, lo: np.ndarray | None = None, hi: np.ndarray | None = None, aspect: float = 4 / 3
    ) -> "Camera":
        """A camera at preset ``name`` (``CAMERA_CHOICES``), framing [lo, hi] when given."""
        if name not in PRESETS:
            raise ValueError(f"unknown camera preset {name!r} (choose from {', '.join(CAMERA_CHOICES)})")
        cam = cls()
        cam.set_preset(name)
        if lo is not None and hi is not None:
            cam.frame(lo, hi, aspect)
        return cam

    def set_preset(self, name: str) -> None:
        """Change the viewing angle (and follow mode) to preset ``name``; keeps the target."""
        if name not in PRESETS:
            raise ValueError(f"unknown camera preset {name!r} (choose from {', '.join(CAMERA_CHOICES)})")
        self.yaw, self.pitch = PRESETS[name]
        self.follow = name == "follow"
        self.preset_name = name

    def assign(self, other: "Camera") -> None:
        """Take every setting of ``other`` (views keep their own Camera objects)."""
        self.target = np.array(other.target, np.float64)
        self.yaw, self.pitch, self.distance, self.fov_y = other.yaw, other.pitch, other.distance, other.fov_y
        self.follow, self.follow_height, self.follow_offset = other.follow, other.follow_height, other.follow_offset
        self.preset_name = other.preset_name

    def target_at(self, root: np.ndarray | None) -> np.ndarray:
        """(3,) where the camera looks when the tracked root is at ``root``: the follow
        target over it, or the fixed target (no follow, or no root)."""
        if self.follow and root is not None and np.all(np.isfinite(root)):
            dx, dz = self.follow_offset
            return np.array([root[0] + dx, self.follow_height, root[2] + dz], np.float64)
        return np.asarray(self.target, np.float64)

    def to_dict(self) -> dict:
        """The camera as JSON-ready numbers (what the web page needs to draw the same view)."""
        return {
            "target": [float(v) for v in self.target],
            "yaw": float(self.yaw),
            "pitch": float(self.pitch),
            "distance": float(self.distance),
            "fov_y": float(self.fov_y),
            "follow": bool(self.follow),
            "follow_height": float(self.follow_height),
            "follow_offset": [float(v) for v in self.follow_offset],
            "preset": self.preset_name,
        }


@dataclass(frozen=True)
class Extent:
    """What framing needs of the motion one view shows.

    Attributes:
        lo, hi: (T, 3) each frame's box of the motion's points (joints or vertices), metres;
            a frame with no finite point is NaN.
        roots: (T, 3) the point the view's follow camera tracks at each frame (what
            ``Camera.update`` is given while drawing); NaN where there is none.
        ground: y of the floor drawn under it (the framing keeps it in view), or None.
    """

    lo: np.ndarray
    hi: np.ndarray
    roots: np.ndarray
    ground: float | None = None

    @classmethod
    def of_points(cls, points: np.ndarray, roots: np.ndarray | None = None, ground: float | None = None) -> "Extent":
        """From (T, N, 3) points (NaN = missing) and their (T, 3) roots (default: column 0
        where finite, else the mean of the frame's finite points)."""
        pts = np.asarray(points, np.float64)
        if pts.ndim == 2:
            pts = pts[None]
        finite = np.all(np.isfinite(pts), axis=-1)  # (T, N)
        masked_lo = np.where(finite[..., None], pts, np.inf)
        masked_hi = np.where(finite[..., None], pts, -np.inf)
        any_point = finite.any(axis=1)[:, None]
        lo = np.where(any_point, masked_lo.min(axis=1), np.nan)
        hi = np.where(any_point, masked_hi.max(axis=1), np.nan)
        if roots is None:
            count = np.maximum(finite.sum(axis=1), 1)[:, None]
            mean = np.where(finite[..., None], pts, 0.0).sum(axis=1) / count
            mean[~any_point[:, 0]] = np.nan
            roots = np.where(finite[:, :1], pts[:, 0], mean)
        return cls(lo, hi, np.asarray(roots, np.float64), ground)

    @property
    def num_frames(self) -> int:
        return int(self.lo.shape[0])

    @property
    def empty(self) -> bool:
        return not bool(np.isfinite(self.lo).all(axis=1).any())

    def whole(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) box of the whole clip."""
        ok = np.isfinite(self.lo).all(axis=1) & np.isfinite(self.hi).all(axis=1)
        return self.lo[ok].min(axis=0), self.hi[ok].max(axis=0)

    def around_root(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) box of the motion relative to its root's horizontal position (x, z), over
        every frame: the box a follow camera has to keep in view; y stays absolute."""
        flat = np.array([1.0, 0.0, 1.0])
        # A frame without a root: the camera keeps its last target there (and before the
        # first root, the first one); measure against that.
        has = np.isfinite(self.roots).all(axis=1)
        if not has.any():
            return self.whole()
        last = np.maximum.accumulate(np.where(has, np.arange(len(has)), -1))
        roots = self.roots[np.where(last >= 0, last, np.flatnonzero(has)[0])]
        ok = np.isfinite(self.lo).all(axis=1)
        rel_lo, rel_hi = self.lo[ok] - roots[ok] * flat, self.hi[ok] - roots[ok] * flat
        return rel_lo.min(axis=0), rel_hi.max(axis=0)

    def travel(self) -> float:
        """How far the root travels horizontally: the diagonal of its x, z range (metres)."""
        ok = np.isfinite(self.roots).all(axis=1)
        if not ok.any():
            return 0.0
        span = self.roots[ok].max(axis=0) - self.roots[ok].min(axis=0)
        return float(np.hypot(span[0], span[2]))

    def first_root(self, frame: int = 0) -> np.ndarray | None:
        """The root at ``frame``, or the nearest frame's that has one."""
        ok = np.flatnonzero(np.isfinite(self.roots).all(axis=1))
        if not ok.size:
            return None
        return self.roots[ok[np.argmin(np.abs(ok - frame))]]


def _extents(extents: "Extent | Sequence[Extent]") -> list[Extent]:
    items = [extents] if isinstance(extents, Extent) else list(extents)
    return [e for e in items if not e.empty]


def choose_preset(extents: "Extent | Sequence[Extent]") -> str:
    """What ``auto`` means for these views: ``follow`` when any of them travels further than
    ``FOLLOW_TRAVEL`` (a walk across the room), else ``three_quarter``."""
    items = _extents(extents)
    return "follow" if any(e.travel() > FOLLOW_TRAVEL for e in items) else "three_quarter"


def frame_camera(
    extents: "Extent | Sequence[Extent]",
    aspect: float,
    preset: str = "auto",
    frame: int = 0,
    angles: tuple[float, float] | None = None,
    fov_y: float = 40.0,
    margin: float = 1.12,
) -> Camera:
    """The camera for a view of ``aspect`` (width / height) showing the motion of ``extents``,
    at ``preset`` (``CAMERA_CHOICES`` or ``auto``: see ``choose_preset``).

    The motion stays inside the view at every frame:

    - a fixed preset frames the whole clip's box (a travelling clip: its whole path), floor
      included;
    - ``follow`` frames the motion's box around its root over every frame (``Extent.around_root``)
      and keeps that framing as the root moves: a renderer calls ``camera.update(root)`` with
      the view's root each frame, which puts the target ``follow_offset`` from it.

    Several extents (linked views) are framed together: the returned camera keeps each of
    them in view when given to each view, each following its own root. Joint bounds are
    padded for the flesh around them (``FLESH_PAD_LO`` / ``FLESH_PAD_HI``). ``frame`` is the
    frame whose root places a follow camera's initial target. ``angles``: (yaw, pitch) in
    degrees instead of the preset's (a view the user has orbited, framed again).

    Returns a new ``Camera``; its ``preset_name`` says which preset ``auto`` chose.
    """
    items = _extents(extents)
    if preset == "auto":
        preset = choose_preset(items) if items else "three_quarter"
    cam = Camera(fov_y=fov_y)
    cam.set_preset(preset)
    if angles is not None:
        cam.yaw, cam.pitch = float(angles[0]), float(angles[1])
    pad_lo, pad_hi = np.array(FLESH_PAD_LO), np.array(FLESH_PAD_HI)
    if not items:
        cam.frame(EMPTY_BOX[0], EMPTY_BOX[1], aspect, margin)
        return cam
    grounds = [e.ground for e in items if e.ground is not None]
    if cam.follow:
        boxes = [e.around_root() for e in items]
    else:
        boxes = [e.whole() for e in items]
    lo = np.min([b[0] for b in boxes], axis=0) - pad_lo
    hi = np.max([b[1] for b in boxes], axis=0) + pad_hi
    if grounds:
        lo[1] = min(lo[1], min(grounds))
    cam.frame(lo, hi, aspect, margin)
    if cam.follow:
        # Framed in root-relative x, z: the target's x, z is its offset from the root.
        cam.follow_offset = (float(cam.target[0]), float(cam.target[2]))
        cam.follow_height = float(cam.target[1])
        cam.target = cam.target_at(items[0].first_root(frame))
    return cam
