"""motionscope's default body: a procedural SMPL-X-format model file.

The real SMPL-X model is licensed and cannot ship, so the default body is an *asset* in the
official SMPL-X ``.npz`` format, generated here deterministically and loaded through the one
body model (``motionscope.engine.body_model.BodyModel``) — and through the ``smplx``
package, which is the oracle in ``tests/test_body_model.py``.

What is in the file (V = 10,475 vertices, as in SMPL-X, so that ``smplx``'s fixed vertex ids
for its extra joints exist; here they are placed on the matching spots: nose tip, eyes,
ears, finger tips, big and small toes, heels):

- ``v_template`` (V, 3): a closed-part mesh of lofted tubes and ellipsoids
  (``body_mesh.py``): trunk, neck, head (its lower front skinned to the jaw), nose and
  eyeballs, arms, palms, fingers and thumbs, legs, feet. About 1.82 m tall, soles on the floor 1.0 m below the pelvis.
- rest joints (``J_regressor @ v_template``): exactly ``skeleton.SMPLX_NEUTRAL_REST_JOINTS`` (the
  published SMPL-X neutral joints) for the joints it lists, and plausible positions for the jaw,
  the other finger joints and the thumbs (``body_rig.py``). The model origin is placed as
  in the real model: the rest pelvis sits at ``SMPLX_NEUTRAL_PELVIS_SHIFT`` =
  (0.001, -0.367, 0.013) m from it, so the paper's ``transl = T - shift`` means the same.
- ``J_regressor`` (55, V): each joint a convex combination of surface vertices around it,
  so joints follow shape changes (``body_skin.py``).
- ``weights`` (V, 55): smooth skinning weights, inverse distance to the bone segments to the
  4th power, diffused over the surface, at most 4 influences (``body_skin.py``).
- ``shapedirs`` (V, 3, 20): betas 0..9 each mean one thing (``body_shape.py``), one unit
  about one standard deviation:

  ====  ==============  ==========================================================
  beta  name            one unit does (measured on the rest joints / mesh)
  ====  ==============  ==========================================================
  0     height          uniform scale about the floor under the pelvis: +4%, +7.3 cm
  1     leg_length      hip-to-ankle +3.9 cm (legs stretched, the body above rises)
  2     arm_length      shoulder-to-wrist +2.9 cm (hands carried out)
  3     shoulder_width  shoulder joints +3.7 cm apart (arms carried out)
  4     girth           trunk and limbs 8% thicker about their bones; joints unchanged
  5     torso_length    pelvis-to-spine3 +2.8 cm (chest, arms, head rise)
  6     head_size       head 6% larger about its centre
  7     hip_width       hip joints +1.9 cm apart (legs 1.5 cm out per side)
  8     hand_size       hands 8% larger about the wrist (wrist-to-middle3 +1.4 cm)
  9     foot_length     feet 6% longer about the ankle
  ====  ==============  ==========================================================

  Every direction keeps the soles on the floor. They are linear by construction and nearly
  independent, so a fit can match another skeleton's bone lengths. Columns 10..19 (SMPL-X's
  expression slots) are zero.
- ``posedirs`` (V, 3, 486): zeros — the procedural body has no pose-corrective shapes.
- ``hands_meanl/r`` (45,): zeros (the rest hand is the flat hand, so ``flat_hand_mean``
  makes no difference); ``hands_componentsl/r``: the 45x45 identity.
- ``lmk_faces_idx`` / ``lmk_bary_coords`` (51 face landmarks on the face's front, in the
  iBUG-68 order without the contour) and ``dynamic_lmk_*`` (79, 17): the jaw contour, the
  same for every head yaw — enough for ``smplx`` to load and evaluate; not a face model.
"""

from __future__ import annotations

import hashlib
import os
import zipfile
from pathlib import Path

import numpy as np

from motionscope.assets_procedural import body_landmarks
from motionscope.assets_procedural.body_mesh import build_parts
from motionscope.assets_procedural.body_rig import rest_joints, skin_segments
from motionscope.assets_procedural.body_shape import shape_directions
from motionscope.assets_procedural.body_skin import joint_regressor, skinning_weights
from motionscope.engine import skeleton
from motionscope.engine.skeleton import NUM_JOINTS, SMPLX_NEUTRAL_PELVIS_SHIFT, SMPLX_PARENTS

#: Bump when the generated file changes; the cache file name carries it.
GENERATOR_VERSION = 1
NUM_VERTICES = 10475  # SMPL-X's vertex count
_NUM_POSE_FEATURES = (NUM_JOINTS - 1) * 9


def generator_version() -> str:
    """``v<GENERATOR_VERSION>-<hash>``: the version number plus a hash of the generator's
    source files (and of the skeleton table it reads), so a cached body is regenerated
    whenever the code that makes it changes."""
    here = Path(__file__).resolve().parent
    sources = sorted(here.glob("body*.py")) + [Path(skeleton.__file__).resolve()]
    digest = hashlib.sha256()
    for path in sources:
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return f"v{GENERATOR_VERSION}-{digest.hexdigest()[:10]}"


def _split_longest_edges(vertices: np.ndarray, faces: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Add ``count`` vertices to a closed surface by splitting its longest edges (stays closed)."""
    vertices, faces = vertices.copy(), faces.copy()
    for _ in range(count):
        edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], 0)
        lengths = np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1)
        a, b = edges[int(np.argmax(lengths))]
        m = len(vertices)
        vertices = np.concatenate([vertices, 0.5 * (vertices[a] + vertices[b])[None]], 0)
        new_faces = []
        for fi in np.flatnonzero(np.isin(faces, [a, b]).sum(axis=1) == 2):
            f = faces[fi].tolist()
            k = next(i for i in range(3) if {f[i], f[(i + 1) % 3]} == {a, b})
            p, q, r = f[k], f[(k + 1) % 3], f[(k + 2) % 3]  # edge p->q, opposite r
            faces[fi] = [p, m, r]
            new_faces.append([m, q, r])
        faces = np.concatenate([faces, np.asarray(new_faces, dtype=faces.dtype)], 0)
    return vertices, faces


def _assemble_mesh(joints: np.ndarray):
    """Parts -> one mesh of exactly NUM_VERTICES vertices (relative to the pelvis)."""
    probe = build_parts(joints)
    torso_ring = 32
    others = sum(len(p.vertices) for p in probe if p.name != "torso")
    torso_verts_wanted = NUM_VERTICES - others
    n_along = (torso_verts_wanted - 2) // torso_ring - 8  # 8 = rings in the two caps
    parts = build_parts(joints, torso_rings=n_along)
    torso = next(p for p in parts if p.name == "torso")
    short = NUM_VERTICES - sum(len(p.vertices) for p in parts)
    torso.vertices, torso.faces = _split_longest_edges(torso.vertices, torso.faces, short)
    verts, faces, part_of_vertex = [], [], []
    offset = 0
    for i, p in enumerate(parts):
        verts.append(p.vertices)
        faces.append(p.faces + offset)
        part_of_vertex.append(np.full(len(p.vertices), i))
        offset += len(p.vertices)
    verts = np.concatenate(verts)
    assert len(verts) == NUM_VERTICES, len(verts)
    return parts, verts, np.concatenate(faces), np.concatenate(part_of_vertex)


def _permute(vertices, faces, part_of_vertex, placements: dict[int, int]):
    """Reorder vertices so that old vertex ``placements[new_id]`` gets id ``new_id``."""
    perm = np.arange(len(vertices))  # perm[new] = old
    where = np.arange(len(vertices))  # where[old] = new
    for new_id, old in placements.items():
        pos = where[old]
        displaced = perm[new_id]
        perm[new_id], perm[pos] = old, displaced
        where[old], where[displaced] = new_id, pos
    return vertices[perm], where[faces], part_of_vertex[perm]


def generate_body_arrays() -> dict[str, np.ndarray]:
    """All arrays of the procedural SMPL-X-format body (see the module docstring).

    Deterministic: the generator has no random element, so every call (and machine) gives
    the same arrays. Variety between bodies comes from the betas, not from a seed.
    """
    joints = rest_joints()
    parts, verts, faces, part_of_vertex = _assemble_mesh(joints)
    placements = body_landmarks.smplx_vertex_placements(verts, part_of_vertex, [p.name for p in parts], joints)
    verts, faces, part_of_vertex = _permute(verts, faces, part_of_vertex, placements)

    segments = skin_segments(joints)
    part_joints = [p.skin_joints for p in parts]
    weights = skinning_weights(verts, part_of_vertex, part_joints, segments, faces=faces)
    candidates = [
        np.flatnonzero(np.isin(part_of_vertex, [i for i, p in enumerate(parts) if j in p.skin_joints]))
        for j in range(NUM_JOINTS)
    ]
    regressor = joint_regressor(verts, joints, candidates)
    shapedirs = shape_directions(verts, joints, weights, segments)
    lmk = body_landmarks.face_landmarks(verts, faces, part_of_vertex, [p.name for p in parts], joints)

    shift = np.asarray(SMPLX_NEUTRAL_PELVIS_SHIFT, dtype=np.float64)
    kintree = np.stack([np.asarray(SMPLX_PARENTS, dtype=np.int64), np.arange(NUM_JOINTS)])
    kintree[0, 0] = -1  # smplx reads kintree_table[0] as the parents and resets the root
    return {
        "v_template": verts + shift,
        "f": faces.astype(np.int64),
        "weights": weights,
        "J_regressor": regressor,
        "kintree_table": kintree,
        "shapedirs": shapedirs,
        "posedirs": np.zeros((NUM_VERTICES, 3, _NUM_POSE_FEATURES), dtype=np.float32),
        "hands_componentsl": np.eye(45),
        "hands_componentsr": np.eye(45),
        "hands_meanl": np.zeros(45),
        "hands_meanr": np.zeros(45),
        **lmk,
    }


def write_body_file(path: str | os.PathLike) -> Path:
    """Generate the body and write it as an SMPL-X ``.npz`` (atomically: temp file, then rename).

    Returns the path. Pass a name starting with ``SMPLX_`` if ``smplx.create`` is to be
    given the file itself (it reads the model type from the name).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = generate_body_arrays()
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.npz")
    try:
        # np.savez_compressed at zlib's default level takes seconds on the 61 MB of zero
        # posedirs; level 1 takes a tenth of a second for a file of about the same size.
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
            for key, value in arrays.items():
                with zf.open(f"{key}.npy", "w", force_zip64=True) as member:
                    np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path
