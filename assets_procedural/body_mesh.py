"""The procedural body's surface: lofted tubes and ellipsoids, one closed part per body region.

Every part is a closed triangle surface (checked with trimesh): a *loft* is a generalised
cylinder swept along a smooth curve through key points, with an elliptical cross-section
whose two radii are interpolated between key points (shape-preserving PCHIP, so a calf
bulges without overshoot) and rounded caps; an *ellipsoid* is the same with one ring of
latitude per row. Parts overlap where they meet (the arm starts inside the chest), the way
mannequins are built; linear blend skinning with smooth weights then bends each tube as one
piece at the elbows and knees.

Coordinates are relative to the pelvis (metres, Y up, facing +Z, left on +X); ``Part`` also
says which joints may skin it, so fingers never pick up a neighbour's bone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.interpolate import PchipInterpolator

from motionscope.assets_procedural.body_rig import FINGERS, FLOOR_Y, finger_direction, finger_tip
from motionscope.engine.skeleton import JOINT_ID


@dataclass
class Part:
    """One closed surface of the body.

    vertices: (N, 3) float64, relative to the pelvis; faces: (F, 3) int64, outward winding.
    skin_joints: joint ids allowed to influence this part's skinning weights.
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    skin_joints: tuple[int, ...]


def _normalise(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _ring_faces(n_rings: int, n_around: int, offset: int = 0) -> np.ndarray:
    """Quads between consecutive rings (ring r has vertices r*n_around ...), as triangles."""
    r = np.arange(n_rings - 1)[:, None]
    a = np.arange(n_around)[None, :]
    v00 = r * n_around + a
    v01 = r * n_around + (a + 1) % n_around
    v10 = v00 + n_around
    v11 = v01 + n_around
    tris = np.concatenate([np.stack([v00, v01, v11], -1), np.stack([v00, v11, v10], -1)], 0)
    return tris.reshape(-1, 3) + offset


def _close(rings: np.ndarray, start_pole: np.ndarray, end_pole: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R, A, 3) rings plus two pole points -> a closed surface (vertices, faces)."""
    n_rings, n_around, _ = rings.shape
    verts = np.concatenate([rings.reshape(-1, 3), start_pole[None], end_pole[None]], 0)
    faces = [_ring_faces(n_rings, n_around)]
    a = np.arange(n_around)
    s, e = n_rings * n_around, n_rings * n_around + 1
    last = (n_rings - 1) * n_around
    faces.append(np.stack([np.full(n_around, s), (a + 1) % n_around, a], -1))
    faces.append(np.stack([np.full(n_around, e), last + a, last + (a + 1) % n_around], -1))
    faces = np.concatenate(faces, 0).astype(np.int64)
    return _outward(verts, faces)


def _outward(verts: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flip the winding if the closed surface's signed volume is negative."""
    mesh = trimesh.Trimesh(verts, faces, process=False)
    if mesh.volume < 0:
        faces = faces[:, ::-1].copy()
    return verts, faces


def loft(
    points, radii, up, n_around: int, n_along: int, cap_start: float = 1.0, cap_end: float = 1.0, n_cap: int = 4
) -> tuple[np.ndarray, np.ndarray]:
    """A closed tube through key points.

    Args:
        points: (K, 3) key points the tube's axis passes through (K >= 2).
        radii: (K, 2) cross-section radii along ``u`` (the ``up`` hint made normal to the
            axis) and along ``v = axis x u``.
        up: (3,) hint for the ``u`` direction.
        n_around / n_along: vertices per ring / rings between the first and last key point.
        cap_start / cap_end: length of each rounded end cap, in units of the end radius.
        n_cap: rings in each cap (plus one pole vertex).
    Returns:
        vertices (N, 3), faces (F, 3) with N = n_around * (n_along + 2 n_cap) + 2.
    """
    points = np.asarray(points, dtype=np.float64)
    radii = np.asarray(radii, dtype=np.float64)
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    s = np.linspace(0.0, chord[-1], n_along)
    if len(points) > 2:
        centre_fn = PchipInterpolator(chord, points, axis=0)
        centres, tangents = centre_fn(s), centre_fn(s, 1)
    else:
        t = s / chord[-1]
        centres = points[0] + t[:, None] * (points[1] - points[0])
        tangents = np.repeat((points[1] - points[0])[None], n_along, 0)
    tangents = _normalise(tangents)
    rad = (
        PchipInterpolator(chord, radii, axis=0)(s)
        if len(points) > 2
        else (radii[0] + (s / chord[-1])[:, None] * (radii[1] - radii[0]))
    )
    up = np.asarray(up, dtype=np.float64)
    u = _normalise(up - (tangents @ up)[:, None] * tangents)
    v = np.cross(tangents, u)
    theta = np.linspace(0.0, 2 * np.pi, n_around, endpoint=False)
    cos, sin = np.cos(theta), np.sin(theta)

    def ring(c, uu, vv, r):
        return c + r[0] * cos[:, None] * uu + r[1] * sin[:, None] * vv

    rings = [ring(centres[i], u[i], v[i], rad[i]) for i in range(n_along)]
    # Rounded caps: quarter-ellipse profile beyond each end.
    phis = np.linspace(0.0, np.pi / 2, n_cap + 2)[1:-1]
    start_caps, end_caps = [], []
    for phi in phis:
        lc = cap_start * rad[0].mean()
        start_caps.append(ring(centres[0] - tangents[0] * lc * np.sin(phi), u[0], v[0], rad[0] * np.cos(phi)))
        lc = cap_end * rad[-1].mean()
        end_caps.append(ring(centres[-1] + tangents[-1] * lc * np.sin(phi), u[-1], v[-1], rad[-1] * np.cos(phi)))
    all_rings = np.stack(start_caps[::-1] + rings + end_caps, 0)
    start_pole = centres[0] - tangents[0] * cap_start * rad[0].mean()
    end_pole = centres[-1] + tangents[-1] * cap_end * rad[-1].mean()
    return _close(all_rings, start_pole, end_pole)


def ellipsoid(centre, radii, n_around: int, n_rows: int) -> tuple[np.ndarray, np.ndarray]:
    """Closed ellipsoid, axis-aligned, poles on +-Y. N = n_around * n_rows + 2 vertices."""
    centre = np.asarray(centre, dtype=np.float64)
    radii = np.asarray(radii, dtype=np.float64)
    lat = np.linspace(-np.pi / 2, np.pi / 2, n_rows + 2)[1:-1]
    theta = np.linspace(0.0, 2 * np.pi, n_around, endpoint=False)
    x = np.cos(lat)[:, None] * np.sin(theta)[None]
    z = np.cos(lat)[:, None] * np.cos(theta)[None]
    y = np.repeat(np.sin(lat)[:, None], n_around, 1)
    rings = centre + np.stack([x, y, z], -1) * radii
    return _close(rings, centre - [0, radii[1], 0], centre + [0, radii[1], 0])


def build_parts(joints: np.ndarray, torso_rings: int = 36) -> list[Part]:
    """All body parts around the (55, 3) rest joints (relative to the pelvis)."""
    j = lambda name: joints[JOINT_ID[name]]  # noqa: E731
    parts: list[Part] = []

    def add(name, vf, skin):
        parts.append(Part(name, vf[0], vf[1], tuple(JOINT_ID[s] if isinstance(s, str) else s for s in skin)))

    # Torso: pelvis to the base of the neck, elliptical sections (half-depth z, half-width x).
    torso = np.array(
        [  # y, z-centre, half-depth, half-width
            [-0.115, -0.010, 0.085, 0.125],
            [-0.060, -0.015, 0.098, 0.155],
            [0.000, -0.015, 0.102, 0.160],
            [0.100, -0.010, 0.092, 0.138],
            [0.200, -0.005, 0.098, 0.145],
            [0.300, 0.000, 0.108, 0.160],
            [0.380, -0.012, 0.100, 0.168],
            [0.445, -0.025, 0.082, 0.160],
            [0.490, -0.035, 0.062, 0.110],
        ]
    )
    pts = np.stack([np.zeros(len(torso)), torso[:, 0], torso[:, 1]], 1)
    add(
        "torso",
        loft(pts, torso[:, 2:4], up=(0, 0, 1), n_around=32, n_along=torso_rings, cap_start=0.5, cap_end=0.45, n_cap=4),
        [
            "pelvis",
            "left_hip",
            "right_hip",
            "spine1",
            "spine2",
            "spine3",
            "neck",
            "left_collar",
            "right_collar",
            "left_shoulder",
            "right_shoulder",
        ],
    )

    neck_pts = [j("neck") + [0, -0.04, 0.005], j("neck") + [0, 0.04, 0.01], j("head") + [0, -0.005, 0.0]]
    add(
        "neck",
        loft(
            neck_pts,
            [[0.064, 0.062], [0.056, 0.058], [0.050, 0.052]],
            up=(0, 0, 1),
            n_around=24,
            n_along=10,
            cap_end=0.3,
            n_cap=2,
        ),
        ["spine3", "neck", "head"],
    )

    # Head: a loft up the face, elliptical sections (half-depth z, half-width x) whose centre
    # moves forward at the chin and back at the skull, so jaw, cheeks and brow read.
    eye_y = j("left_eye_smplhf")[1]
    head = np.array(
        [  # y relative to the eyes, z-centre, half-depth, half-width
            [-0.098, 0.026, 0.026, 0.032],
            [-0.086, 0.016, 0.046, 0.046],
            [-0.064, -0.002, 0.068, 0.062],
            [-0.035, -0.018, 0.082, 0.070],
            [0.000, -0.030, 0.090, 0.076],
            [0.040, -0.032, 0.097, 0.079],
            [0.075, -0.034, 0.093, 0.075],
        ]
    )
    hpts = np.stack([np.full(len(head), j("head")[0] * 0.0), eye_y + head[:, 0], head[:, 1]], 1)
    add(
        "head",
        loft(hpts, head[:, 2:4], up=(0, 0, 1), n_around=32, n_along=22, cap_start=0.5, cap_end=0.62, n_cap=5),
        ["neck", "head", "jaw"],
    )
    nose_tip = np.array([0.0, j("left_eye_smplhf")[1] - 0.030, 0.0])
    nose_tip[2] = j("left_eye_smplhf")[2] + 0.026
    add("nose", ellipsoid(nose_tip - [0, 0, 0.012], [0.0078, 0.015, 0.012], n_around=12, n_rows=8), ["head"])
    for side in ("left", "right"):
        eye = f"{side}_eye_smplhf"
        add(f"{side}_eye", ellipsoid(j(eye), [0.0105, 0.0105, 0.0105], n_around=16, n_rows=10), [eye])

    for side, sx in (("left", 1.0), ("right", -1.0)):
        hip, knee, ankle = j(f"{side}_hip"), j(f"{side}_knee"), j(f"{side}_ankle")
        leg_pts = [
            hip + [0.004 * sx, 0.07, -0.005],
            hip + [0.006 * sx, 0, 0],
            0.5 * (hip + knee),
            0.82 * knee + 0.18 * hip,
            knee,
            0.7 * knee + 0.3 * ankle,
            0.2 * knee + 0.8 * ankle,
            ankle,
        ]
        leg_r = [
            [0.084, 0.086],
            [0.088, 0.088],
            [0.071, 0.069],
            [0.056, 0.054],
            [0.050, 0.049],
            [0.054, 0.050],
            [0.036, 0.034],
            [0.034, 0.032],
        ]
        add(
            f"{side}_leg",
            loft(leg_pts, leg_r, up=(0, 0, 1), n_around=24, n_along=36, cap_start=0.6, cap_end=0.9, n_cap=4),
            ["pelvis", f"{side}_hip", f"{side}_knee", f"{side}_ankle"],
        )

        foot = j(f"{side}_foot")
        toe_tip = foot + [0.008 * sx, 0.0, 0.07]
        heel = np.array([ankle[0] - 0.004 * sx, 0.0, ankle[2] - 0.035])
        stations = np.array([heel, [ankle[0], 0, ankle[2] + 0.02], [foot[0], 0, foot[2]], toe_tip])
        half_h = np.array([0.036, 0.040, 0.021, 0.014])
        half_w = np.array([0.030, 0.040, 0.046, 0.040])
        stations[:, 1] = FLOOR_Y + half_h
        add(
            f"{side}_foot",
            loft(
                stations,
                np.stack([half_h, half_w], 1),
                up=(0, 1, 0),
                n_around=16,
                n_along=18,
                cap_start=0.9,
                cap_end=0.6,
                n_cap=4,
            ),
            [f"{side}_knee", f"{side}_ankle", f"{side}_foot"],
        )

        collar, shoulder, elbow, wrist = (
            j(f"{side}_collar"),
            j(f"{side}_shoulder"),
            j(f"{side}_elbow"),
            j(f"{side}_wrist"),
        )
        arm_pts = [
            collar + [0.04 * sx, 0.03, -0.01],
            shoulder,
            0.55 * shoulder + 0.45 * elbow,
            elbow,
            0.7 * elbow + 0.3 * wrist,
            wrist,
            wrist + [0.012 * sx, 0, 0],
        ]
        arm_r = [
            [0.062, 0.060],
            [0.055, 0.056],
            [0.042, 0.043],
            [0.034, 0.036],
            [0.036, 0.040],
            [0.022, 0.029],
            [0.020, 0.030],
        ]
        add(
            f"{side}_arm",
            loft(arm_pts, arm_r, up=(0, 1, 0), n_around=20, n_along=34, cap_start=0.6, cap_end=0.5, n_cap=3),
            ["spine3", f"{side}_collar", f"{side}_shoulder", f"{side}_elbow", f"{side}_wrist"],
        )

        knuckle = j(f"{side}_middle1")
        palm_pts = [wrist + [0.005 * sx, 0.0, 0.0], 0.5 * (wrist + knuckle), knuckle - [0.006 * sx, 0, 0]]
        palm_pts = [p + [0, 0.0, -0.006] for p in palm_pts]
        add(
            f"{side}_palm",
            loft(
                palm_pts,
                [[0.016, 0.034], [0.016, 0.044], [0.013, 0.047]],
                up=(0, 1, 0),
                n_around=16,
                n_along=8,
                cap_start=0.4,
                cap_end=0.35,
                n_cap=3,
            ),
            [f"{side}_elbow", f"{side}_wrist"] + [f"{side}_{f}1" for f in FINGERS],
        )
        for finger in FINGERS:
            d = finger_direction(side, finger)
            f1, f2, f3 = (j(f"{side}_{finger}{k}") for k in (1, 2, 3))
            tip = finger_tip(joints, side, finger)
            base = f1 - d * (0.018 if finger == "thumb" else 0.008)
            r = (
                np.array([0.0125, 0.0115, 0.0100, 0.0090, 0.0080])
                if finger == "thumb"
                else np.array([0.0095, 0.0092, 0.0085, 0.0078, 0.0070])
            )
            if finger == "pinky":
                r = r * 0.85
            fpts = [base, f1, f2, f3, tip - d * 0.006]
            add(
                f"{side}_{finger}",
                loft(
                    fpts,
                    np.stack([r * 0.9, r], 1),
                    up=(0, 1, 0),
                    n_around=8,
                    n_along=10,
                    cap_start=0.6,
                    cap_end=1.0,
                    n_cap=3,
                ),
                [f"{side}_wrist"] + [f"{side}_{finger}{k}" for k in (1, 2, 3)],
            )
    return parts
