"""Landmarks the SMPL-X format expects, placed on the procedural body.

- ``smplx_vertex_placements``: ``smplx`` reads 21 extra joints (nose, eyes, ears, finger
  tips, toes, heels) from fixed vertex ids of the real mesh. We choose which of our
  vertices gets each of those ids so the extra joints land on the matching spot.
- ``face_landmarks``: the 51 static face landmarks (iBUG-68 order minus the 17 contour
  points) and the 79 x 17 dynamic contour, as faces with barycentric coordinates on the
  front of the head. Enough for ``smplx`` to load and evaluate, not a face model.

Coordinates are relative to the pelvis (before the model-origin shift).
"""

from __future__ import annotations

import numpy as np

from motionscope.assets_procedural.body_rig import FINGERS, FLOOR_Y, finger_direction
from motionscope.engine.skeleton import JOINT_ID

#: smplx's vertex ids for its extra joints (smplx/vertex_ids.py, 'smplx' table).
SMPLX_EXTRA_VERTEX_IDS: dict[str, int] = {
    "nose": 9120,
    "reye": 9929,
    "leye": 9448,
    "rear": 616,
    "lear": 6,
    "rthumb": 8079,
    "rindex": 7669,
    "rmiddle": 7794,
    "rring": 7905,
    "rpinky": 8022,
    "lthumb": 5361,
    "lindex": 4933,
    "lmiddle": 5058,
    "lring": 5169,
    "lpinky": 5286,
    "LBigToe": 5770,
    "LSmallToe": 5780,
    "LHeel": 8846,
    "RBigToe": 8463,
    "RSmallToe": 8474,
    "RHeel": 8635,
}


def _part_ids(part_of_vertex: np.ndarray, names: list[str], name: str) -> np.ndarray:
    return np.flatnonzero(part_of_vertex == names.index(name))


def _nearest(vertices: np.ndarray, ids: np.ndarray, target: np.ndarray) -> int:
    return int(ids[np.argmin(np.linalg.norm(vertices[ids] - target, axis=1))])


def smplx_vertex_placements(
    vertices: np.ndarray, part_of_vertex: np.ndarray, names: list[str], joints: np.ndarray
) -> dict[int, int]:
    """{smplx vertex id: our vertex index} for the 21 extra-joint vertices."""
    ids = lambda name: _part_ids(part_of_vertex, names, name)  # noqa: E731
    out: dict[str, int] = {}
    nose = ids("nose")
    out["nose"] = int(nose[np.argmax(vertices[nose, 2])])
    for s, key in (("left", "leye"), ("right", "reye")):
        eye = ids(f"{s}_eye")
        out[key] = int(eye[np.argmax(vertices[eye, 2])])
    head = ids("head")
    eye_y = joints[JOINT_ID["left_eye_smplhf"], 1]
    for s, key in ((1.0, "lear"), (-1.0, "rear")):
        out[key] = _nearest(vertices, head, np.array([0.2 * s, eye_y - 0.01, -0.03]))
    for s, pre in (("left", "l"), ("right", "r")):
        for finger in FINGERS:
            fid = ids(f"{s}_{finger}")
            out[f"{pre}{finger}"] = int(fid[np.argmax(vertices[fid] @ finger_direction(s, finger))])
    for s, pre, sx in (("left", "L", 1.0), ("right", "R", -1.0)):
        foot_ids = ids(f"{s}_foot")
        toe = joints[JOINT_ID[f"{s}_foot"]]
        ankle = joints[JOINT_ID[f"{s}_ankle"]]
        out[f"{pre}BigToe"] = _nearest(
            vertices, foot_ids, np.array([toe[0] - 0.02 * sx, FLOOR_Y + 0.015, toe[2] + 0.08])
        )
        out[f"{pre}SmallToe"] = _nearest(
            vertices, foot_ids, np.array([toe[0] + 0.04 * sx, FLOOR_Y + 0.01, toe[2] + 0.04])
        )
        out[f"{pre}Heel"] = _nearest(vertices, foot_ids, np.array([ankle[0], FLOOR_Y, ankle[2] - 0.12]))
    assert len(set(out.values())) == len(out), "extra-joint vertices must be distinct"
    return {SMPLX_EXTRA_VERTEX_IDS[k]: v for k, v in out.items()}


def _face_targets(joints: np.ndarray) -> np.ndarray:
    """(51, 2) x, y of the static landmarks on the face (iBUG-68 points 17..67)."""
    ey = joints[JOINT_ID["left_eye_smplhf"], 1]
    ex = abs(joints[JOINT_ID["left_eye_smplhf"], 0])
    pts = []
    for s in (-1.0, 1.0):  # brows: subject's right first, outer to inner then inner to outer
        xs = np.linspace(0.056, 0.012, 5) if s < 0 else np.linspace(0.012, 0.056, 5)
        pts += [(s * x, ey + 0.022 + 0.006 * np.cos((x - 0.034) / 0.022 * np.pi / 2)) for x in xs]
    pts += [(0.0, ey - k * 0.009) for k in range(4)]  # nose bridge
    pts += [(x, ey - 0.038) for x in np.linspace(-0.015, 0.015, 5)]  # nostrils
    for s in (-1.0, 1.0):  # eye outlines, 6 each
        a = np.linspace(np.pi, -np.pi, 7)[:-1] if s < 0 else np.linspace(0, 2 * np.pi, 7)[:-1]
        pts += [(s * ex + 0.013 * np.cos(t), ey + 0.005 * np.sin(t)) for t in a]
    my = ey - 0.066
    a = np.linspace(np.pi, -np.pi, 13)[:-1]
    pts += [(0.025 * np.cos(t), my + 0.010 * np.sin(t)) for t in a]  # outer lips
    a = np.linspace(np.pi, -np.pi, 9)[:-1]
    pts += [(0.016 * np.cos(t), my + 0.004 * np.sin(t)) for t in a]  # inner lips
    return np.asarray(pts)


def face_landmarks(
    vertices: np.ndarray, faces: np.ndarray, part_of_vertex: np.ndarray, names: list[str], joints: np.ndarray
) -> dict[str, np.ndarray]:
    """Landmark arrays of the SMPL-X format, on the faces of the head and nose."""
    head_parts = [names.index(n) for n in ("head", "nose")]
    on_head = np.all(np.isin(part_of_vertex[faces], head_parts), axis=1)
    face_ids = np.flatnonzero(on_head)
    centroids = vertices[faces[face_ids]].mean(axis=1)

    def frontmost(x: float, y: float) -> int:
        # The face nearest to (x, y) seen from the front: small xy distance, large z.
        score = (centroids[:, 0] - x) ** 2 + (centroids[:, 1] - y) ** 2 - 0.01 * centroids[:, 2]
        return int(face_ids[np.argmin(score)])

    static = np.array([frontmost(x, y) for x, y in _face_targets(joints)], dtype=np.int64)
    # Jaw contour: 17 points from the right ear round the chin to the left ear.
    head = joints[JOINT_ID["head"]]
    ey = joints[JOINT_ID["left_eye_smplhf"], 1]
    contour = []
    for t in np.linspace(-np.pi / 2, np.pi / 2, 17):
        p = np.array([0.075 * np.sin(t), ey - 0.02 - 0.075 * np.cos(t), head[2] + 0.08 * np.cos(t)])
        contour.append(int(face_ids[np.argmin(np.linalg.norm(centroids - p, axis=1))]))
    contour = np.asarray(contour, dtype=np.int64)
    third = np.full(3, 1.0 / 3.0)
    return {
        "lmk_faces_idx": static,
        "lmk_bary_coords": np.tile(third, (len(static), 1)),
        "dynamic_lmk_faces_idx": np.tile(contour, (79, 1)),
        "dynamic_lmk_bary_coords": np.tile(third, (79, 17, 1)),
    }
