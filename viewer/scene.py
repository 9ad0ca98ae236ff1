"""What to draw: a ``Scene`` of nodes holding per-frame data (numpy, no GL here).

Nodes are data; the ``Renderer`` turns each into GPU drawables the first time it sees it and
uploads all frames at once. The frame to show is an argument of ``Renderer.render`` — nodes
shorter than the scene hold their last frame. To change a node's data later (a fit that
improves, an edited token sequence), assign new arrays and call ``node.touch()``; the
renderer re-uploads on its next draw.

Shapes: T frames, N points, L lines, J joints; metres; Y up.

Example::

    scene = Scene(fps=30)
    scene.add(SkeletonNode(joints))                        # (T, 55, 3)
    scene.add(MarkersNode(targets, colors=(0.1, 0.8, 0.3)))
    scene.add(LinesNode.error_vectors(targets, predicted))
    Renderer(ctx).render(scene, camera, frame=10, viewport=(0, 0, 640, 480), target=fbo)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from motionscope.engine.skeleton import JOINT_ID, NUM_JOINTS, SMPLX_JOINT_NAMES, SMPLX_PARENTS
from motionscope.viewer.camera import Extent

# Palette (sRGB 0..1), chosen to stay distinct side by side and on a light ground.
LEFT_COLOR = (0.93, 0.47, 0.27)  # warm orange: the body's left
RIGHT_COLOR = (0.23, 0.52, 0.85)  # blue: the body's right
CENTER_COLOR = (0.80, 0.81, 0.84)  # light grey: spine, head
JOINT_COLOR = (0.96, 0.96, 0.97)
BODY_COLORS = ((0.62, 0.70, 0.84), (0.86, 0.66, 0.56), (0.62, 0.80, 0.66), (0.80, 0.68, 0.86))
#: Opacity of a body mesh while its skeleton is shown inside it (the app's and the web page's x-ray view).
XRAY_ALPHA = 0.45


def side_color(joint_id: int) -> tuple[float, float, float]:
    """Colour by body side from the SMPL-X joint name."""
    name = SMPLX_JOINT_NAMES[joint_id]
    if name.startswith("left"):
        return LEFT_COLOR
    if name.startswith("right"):
        return RIGHT_COLOR
    return CENTER_COLOR


def _rgba(color, n: int) -> np.ndarray:
    """A colour (3,)/(4,) or per-item colours (n, 3)/(n, 4) -> (n, 4) float32."""
    c = np.asarray(color, np.float32)
    if c.ndim == 1:
        c = np.broadcast_to(c, (n, c.shape[0]))
    if c.shape[0] != n or c.shape[1] not in (3, 4):
        raise ValueError(f"colours must have shape (3,), (4,), ({n}, 3) or ({n}, 4), got {c.shape}")
    if c.shape[1] == 3:
        c = np.concatenate([c, np.ones((n, 1), np.float32)], axis=1)
    return np.ascontiguousarray(c, dtype=np.float32)


def _frames_points(points: np.ndarray, what: str) -> np.ndarray:
    p = np.asarray(points, np.float32)
    if p.ndim == 2:
        p = p[None]
    if p.ndim != 3 or p.shape[2] != 3 or p.shape[0] < 1:
        raise ValueError(f"{what} must have shape (T, N, 3) or (N, 3), got {np.shape(points)}")
    return p


class Node:
    """Base of scene nodes: a name, visibility, a frame count and a data version."""

    def __init__(self, name: str):
        self.name = name
        self.visible = True
        self.version = 0

    def touch(self) -> None:
        """Mark the data as changed: the renderer re-uploads it on the next draw."""
        self.version += 1

    @property
    def num_frames(self) -> int:
        return 1

    def frame_index(self, frame: int) -> int:
        """The node's own frame for scene frame ``frame`` (clamped to its range)."""
        return int(min(max(int(frame), 0), self.num_frames - 1))

    def points(self) -> np.ndarray | None:
        """(T, N, 3) positions that bound this node (for framing), or None."""
        return None

    def root(self, frame: int) -> np.ndarray | None:
        """(3,) a point the follow camera tracks, or None."""
        return None

    def roots(self) -> np.ndarray | None:
        """(T, 3) ``root`` at every frame (NaN where there is none), or None."""
        return None


class PointsNode(Node):
    """Shared base of nodes whose data is (T, N, 3) points."""

    def __init__(self, points: np.ndarray, name: str):
        super().__init__(name)
        self.data = _frames_points(points, name)

    @property
    def num_frames(self) -> int:
        return int(self.data.shape[0])

    def points(self) -> np.ndarray:
        return self.data

    def root(self, frame: int) -> np.ndarray | None:
        p = self.data[self.frame_index(frame)]
        ok = np.all(np.isfinite(p), axis=1)
        return p[ok].mean(axis=0) if ok.any() else None

    def roots(self) -> np.ndarray:
        ok = np.all(np.isfinite(self.data), axis=2)  # (T, N)
        total = np.where(ok[..., None], self.data, 0.0).sum(axis=1, dtype=np.float64)
        count = ok.sum(axis=1)[:, None]
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(count > 0, total / np.maximum(count, 1), np.nan)


class SkeletonNode(PointsNode):
    """Joints as spheres, bones as capsules.

    Args:
        joints: (T, J, 3) or (J, 3) positions; NaN marks a missing joint (not drawn).
        joint_ids: SMPL-X id of each of the J columns (default: 0..J-1). Bones follow the
            SMPL-X tree, linking each joint to its nearest present ancestor.
        color: one colour for all bones, or None to colour by body side.
        joint_color: colour of the joint spheres (None: a lighter shade of the bone colour).
        joint_radius, bone_radius: metres.
    """

    def __init__(
        self,
        joints: np.ndarray,
        joint_ids: Sequence[int] | None = None,
        color=None,
        joint_color=None,
        joint_radius: float = 0.026,
        bone_radius: float = 0.015,
        name: str = "skeleton",
    ):
        super().__init__(joints, name)
        j = self.data.shape[1]
        self.joint_ids = tuple(range(j)) if joint_ids is None else tuple(int(i) for i in joint_ids)
        if len(self.joint_ids) != j:
            raise ValueError(f"joint_ids names {len(self.joint_ids)} joints, joints have {j}")
        self.color = color
        self.joint_color = joint_color
        self.joint_radius = float(joint_radius)
        self.bone_radius = float(bone_radius)

    @property
    def joints(self) -> np.ndarray:
        return self.data

    def bones(self) -> list[tuple[int, int]]:
        """(start column, end column) pairs: each joint to its nearest present ancestor."""
        column = {jid: c for c, jid in enumerate(self.joint_ids)}
        pairs = []
        for c, jid in enumerate(self.joint_ids):
            parent = SMPLX_PARENTS[jid] if 0 <= jid < NUM_JOINTS else -1
            while parent >= 0 and parent not in column:
                parent = SMPLX_PARENTS[parent]
            if parent >= 0:
                pairs.append((column[parent], c))
        return pairs

    def joint_colors(self) -> np.ndarray:
        """(J, 4) sphere colours."""
        if self.joint_color is not None:
            return _rgba(self.joint_color, len(self.joint_ids))
        if self.color is not None:
            base = np.asarray(self.color, np.float32)[:3]
            return _rgba(0.55 * base + 0.45, len(self.joint_ids))
        return _rgba(JOINT_COLOR, len(self.joint_ids))

    def bone_colors(self) -> np.ndarray:
        """(B, 4) capsule colours, by the child joint's side unless ``color`` is set."""
        pairs = self.bones()
        if self.color is not None:
            return _rgba(self.color, len(pairs))
        return _rgba([side_color(self.joint_ids[c]) for _, c in pairs], len(pairs))

    def root(self, frame: int) -> np.ndarray | None:
        f = self.frame_index(frame)
        if 0 in self.joint_ids:
            p = self.data[f, self.joint_ids.index(0)]
            if np.all(np.isfinite(p)):
                return p
        return super().root(frame)

    def roots(self) -> np.ndarray:
        mean = super().roots()
        if 0 not in self.joint_ids:
            return mean
        pelvis = self.data[:, self.joint_ids.index(0)].astype(np.float64)
        return np.where(np.all(np.isfinite(pelvis), axis=1)[:, None], pelvis, mean)


class MarkersNode(PointsNode):
    """Point / marker sets drawn as spheres with per-point colours.

    Args:
        points: (T, N, 3) or (N, 3); NaN = missing.
        colors: (3,), (4,), (N, 3) or (N, 4) RGBA in 0..1.
        radius: metres (one for all, or (N,)).
    """

    def __init__(self, points: np.ndarray, colors=(0.15, 0.75, 0.40), radius=0.02, name: str = "markers"):
        super().__init__(points, name)
        n = self.data.shape[1]
        self.colors = _rgba(colors, n)
        self.radius = np.broadcast_to(np.asarray(radius, np.float32), (n,)).copy()


class LinesNode(Node):
    """Line sets: thin capsules from ``starts`` to ``ends`` of the same frame.

    Args:
        starts, ends: (T, L, 3) or (L, 3); NaN = missing line.
        colors: (3,), (4,), (L, 3) or (L, 4).
        radius: metres.
        ramp_length: when > 0, colour each line by its length (green at 0 -> yellow -> red
            at ``ramp_length`` metres) instead of ``colors``: error vectors read at a glance.
    """

    def __init__(
        self,
        starts: np.ndarray,
        ends: np.ndarray,
        colors=(0.9, 0.2, 0.2),
        radius: float = 0.006,
        ramp_length: float = 0.0,
        name: str = "lines",
    ):
        super().__init__(name)
        a = _frames_points(starts, "starts")
        b = _frames_points(ends, "ends")
        if a.shape != b.shape:
            raise ValueError(f"starts and ends must have the same shape, got {a.shape} and {b.shape}")
        # Interleaved (T, 2L, 3): line l goes from point 2l to point 2l+1.
        self.data = np.stack([a, b], axis=2).reshape(a.shape[0], -1, 3)
        self.colors = _rgba(colors, a.shape[1])
        self.radius = float(radius)
        self.ramp_length = float(ramp_length)

    @classmethod
    def error_vectors(
        cls,
        target: np.ndarray,
        predicted: np.ndarray,
        ramp_length: float = 0.10,
        radius: float = 0.006,
        name: str = "errors",
    ) -> "LinesNode":
        """Lines from each target joint to its predicted joint, coloured by error length."""
        return cls(target, predicted, radius=radius, ramp_length=ramp_length, name=name)

    @property
    def num_lines(self) -> int:
        return self.data.shape[1] // 2

    @property
    def num_frames(self) -> int:
        return int(self.data.shape[0])

    def points(self) -> np.ndarray:
        return self.data


class BodyMeshNode(Node):
    """A skinned body mesh, skinned on the GPU from per-frame joint transforms.

    Args:
        rest_vertices: (V, 3) the body's rest vertices for its shape (betas applied).
        faces: (F, 3) int triangle indices.
        skin_joints: (V, 4) int, the 4 joints with the largest skin weight per vertex.
        skin_weights: (V, 4) float, their weights (renormalised to sum to 1).
        transforms: (T, 55, 3, 4) per-frame world affine of each joint: a rest vertex x
            bound to joint j goes to ``R_j x + t_j``.
        joints: (T, 55, 3) world joint positions (for framing, follow camera, skeleton).
        color: RGB(A).
        rest_normals: (V, 3) normals of the rest mesh (computed from it when None).

    Build one from a BodyModel and a Motion with ``viewer.body.body_mesh_node``.
    """

    def __init__(
        self,
        rest_vertices: np.ndarray,
        faces: np.ndarray,
        skin_joints: np.ndarray,
        skin_weights: np.ndarray,
        transforms: np.ndarray,
        joints: np.ndarray,
        color=BODY_COLORS[0],
        rest_normals: np.ndarray | None = None,
        name: str = "body",
    ):
        super().__init__(name)
        self.rest_vertices = np.ascontiguousarray(rest_vertices, np.float32)
        self.faces = np.ascontiguousarray(faces, np.int32)
        self.skin_joints = np.ascontiguousarray(skin_joints, np.int32)
        self.skin_weights = np.ascontiguousarray(skin_weights, np.float32)
        self.transforms = np.ascontiguousarray(transforms, np.float32)
        self.joints = np.ascontiguousarray(joints, np.float32)
        v = len(self.rest_vertices)
        t = self.transforms.shape[0]
        if self.skin_joints.shape != (v, 4) or self.skin_weights.shape != (v, 4):
            raise ValueError(f"skin_joints and skin_weights must have shape ({v}, 4)")
        if self.transforms.shape[1:] != (NUM_JOINTS, 3, 4) or self.joints.shape != (t, NUM_JOINTS, 3):
            raise ValueError(
                f"transforms must be (T, {NUM_JOINTS}, 3, 4) and joints (T, {NUM_JOINTS}, 3), "
                f"got {self.transforms.shape} and {self.joints.shape}"
            )
        self.color = tuple(float(c) for c in color)
        if rest_normals is None:
            from motionscope.viewer.gpu_data import vertex_normals

            rest_normals = vertex_normals(self.rest_vertices, self.faces)
        self.rest_normals = np.ascontiguousarray(rest_normals, np.float32)

    @property
    def num_frames(self) -> int:
        return int(self.transforms.shape[0])

    def points(self) -> np.ndarray:
        return self.joints

    def root(self, frame: int) -> np.ndarray:
        return self.joints[self.frame_index(frame), 0]

    def roots(self) -> np.ndarray:
        return self.joints[:, 0].astype(np.float64)


class AxesNode(Node):
    """An axes gizmo: x red, y green, z blue capsules from ``origin``, ``length`` metres."""

    def __init__(self, origin=(0.0, 0.0, 0.0), length: float = 0.3, radius: float = 0.008, name: str = "axes"):
        super().__init__(name)
        o = np.asarray(origin, np.float32)
        self.data = np.stack([o, o + (length, 0, 0), o + (0, length, 0), o + (0, 0, length)])[None]
        self.radius = float(radius)


class LabelsNode(PointsNode):
    """Text next to points (e.g. joint names), drawn on top, a fixed size in pixels.

    Args:
        points: (T, N, 3) or (N, 3) anchors; NaN hides a label.
        texts: N strings (ASCII; other characters show as '?').
        color: RGB(A) of the text (it gets a dark outline for contrast).
        offset_px: (dx, dy) from the projected anchor to the text's left edge, pixels.
    """

    def __init__(
        self,
        points: np.ndarray,
        texts: Sequence[str],
        color=(1.0, 1.0, 1.0),
        offset_px=(6.0, -6.0),
        name: str = "labels",
    ):
        super().__init__(points, name)
        if len(texts) != self.data.shape[1]:
            raise ValueError(f"{len(texts)} texts for {self.data.shape[1]} points")
        self.texts = [str(t) for t in texts]
        self.color = tuple(float(c) for c in color)
        self.offset_px = (float(offset_px[0]), float(offset_px[1]))

    @classmethod
    def joint_names(cls, skeleton: SkeletonNode, joint_ids: Sequence[int] | None = None, **kwargs) -> "LabelsNode":
        """Labels with the SMPL-X names of ``joint_ids`` (default: the skeleton's body joints)."""
        ids = [j for j in skeleton.joint_ids if j < 22] if joint_ids is None else list(joint_ids)
        cols = [skeleton.joint_ids.index(j) for j in ids]
        return cls(skeleton.joints[:, cols], [SMPLX_JOINT_NAMES[j] for j in ids], **kwargs)


@dataclass(eq=False)
class Scene:
    """Nodes to draw together, and the ground and background they stand on.

    Attributes:
        nodes: drawn in order (opaque first is best; labels always go on top).
        fps: playback rate of frame indices (the first motion's fps by convention).
        ground: draw the ground grid with contact shadows.
        ground_height: y of the floor, metres.
        background: RGB clear colour.
    """

    nodes: list[Node] = field(default_factory=list)
    fps: float = 30.0
    ground: bool = True
    ground_height: float = 0.0
    background: tuple[float, float, float] = (0.925, 0.93, 0.945)

    def add(self, node: Node) -> Node:
        self.nodes.append(node)
        return node

    @property
    def num_frames(self) -> int:
        return max((n.num_frames for n in self.nodes), default=1)

    def bounds(self, frame: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) world box of the visible nodes' points over all frames, or at ``frame``.
        A unit box around the origin when there is nothing to bound."""
        los, his = [], []
        for node in self.nodes:
            pts = node.points() if node.visible else None
            if pts is None:
                continue
            if frame is not None:
                pts = pts[node.frame_index(frame)][None]
            lo, hi = _nan_bounds(node, pts, whole=frame is None)
            if lo is not None:
                los.append(lo)
                his.append(hi)
        if not los:
            return np.array([-0.5, 0.0, -0.5]), np.array([0.5, 1.8, 0.5])
        return np.min(los, axis=0), np.max(his, axis=0)

    def extent(self) -> Extent:
        """What ``camera.frame_camera`` needs to frame this scene: each frame's box of the
        visible nodes' points, the root the follow camera tracks (``root``), the ground."""
        t = self.num_frames
        lo = np.full((t, 3), np.inf)
        hi = np.full((t, 3), -np.inf)
        roots = np.full((t, 3), np.nan)
        for node in self.nodes:
            pts = node.points() if node.visible else None
            if pts is None:
                continue
            node_lo, node_hi, node_roots = _node_extent(node, pts)
            index = np.minimum(np.arange(t), node.num_frames - 1)  # shorter nodes hold their last frame
            lo = np.fmin(lo, node_lo[index])
            hi = np.fmax(hi, node_hi[index])
            if node_roots is not None:
                fill = ~np.isfinite(roots).all(axis=1)
                roots[fill] = node_roots[index][fill]
        empty = ~np.isfinite(lo).all(axis=1)
        lo[empty], hi[empty] = np.nan, np.nan
        return Extent(lo, hi, roots, self.ground_height)

    def root(self, frame: int) -> np.ndarray | None:
        """The first node's root at ``frame`` (what the follow camera tracks)."""
        for node in self.nodes:
            if node.visible:
                r = node.root(frame)
                if r is not None:
                    return r
        return None


def _node_extent(node: Node, pts: np.ndarray):
    # Framing asks for a long motion's extent on every F press: cache per data version.
    cached = getattr(node, "_extent_cache", None)
    if cached is not None and cached[0] == node.version:
        return cached[1]
    e = Extent.of_points(pts)
    node_roots = node.roots()
    value = (e.lo, e.hi, None if node_roots is None else np.asarray(node_roots, np.float64))
    node._extent_cache = (node.version, value)
    return value


def _nan_bounds(node: Node, pts: np.ndarray, whole: bool):
    # Whole-clip bounds of a long motion are asked for often (framing): cache per version.
    if whole:
        cached = getattr(node, "_bounds_cache", None)
        if cached is not None and cached[0] == node.version:
            return cached[1], cached[2]
    flat = pts.reshape(-1, 3)
    ok = np.all(np.isfinite(flat), axis=1)
    lo = flat[ok].min(axis=0) if ok.any() else None
    hi = flat[ok].max(axis=0) if ok.any() else None
    if whole:
        node._bounds_cache = (node.version, lo, hi)
    return lo, hi


def default_joint_labels() -> tuple[int, ...]:
    """Joint ids labelled when a user asks for labels without naming joints."""
    return tuple(
        JOINT_ID[n]
        for n in ("pelvis", "left_knee", "right_knee", "left_wrist", "right_wrist", "head", "left_ankle", "right_ankle")
    )
