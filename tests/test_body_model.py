"""The body model against the field's reference loader (``smplx``), its error messages, and the
procedural default body: rest joints, mesh, shape directions, caching."""

from __future__ import annotations

import os
import warnings

import numpy as np
import pytest
import torch

from motionscope.assets_procedural.body import NUM_VERTICES, generate_body_arrays
from motionscope.assets_procedural.body_landmarks import SMPLX_EXTRA_VERTEX_IDS
from motionscope.assets_procedural.body_rig import FLOOR_Y, finger_tip, rest_joints
from motionscope.defaults import default_body_path, load_body_model
from motionscope.engine.body_model import BodyModelError
from motionscope.engine.skeleton import (
    JOINT_ID,
    NUM_JOINTS,
    SMPLX_NEUTRAL_PELVIS_SHIFT,
    SMPLX_NEUTRAL_REST_JOINTS,
    SMPLX_PARENTS,
)

smplx = pytest.importorskip("smplx", reason="smplx is the test oracle (pip install -e '.[test]')")

SHIFT = np.asarray(SMPLX_NEUTRAL_PELVIS_SHIFT)


# ---------------------------------------------------------------------------- helpers
@pytest.fixture(scope="module")
def default_arrays():
    """A freshly generated default body (not the cache), as numpy arrays."""
    return generate_body_arrays()


def _random_body_arrays(seed: int, n_verts: int = NUM_VERTICES, shape_columns: int = 20) -> dict[str, np.ndarray]:
    """A random file in the SMPL-X format: every array the LBS reads is random, including
    pose correctives and the hand means, so nothing cancels by accident."""
    rng = np.random.default_rng(seed)
    v = rng.normal(0.0, 0.3, (n_verts, 3))
    weights = rng.random((n_verts, NUM_JOINTS)) ** 8  # a few dominant joints per vertex
    weights /= weights.sum(1, keepdims=True)
    reg = rng.random((NUM_JOINTS, n_verts)) * (rng.random((NUM_JOINTS, n_verts)) < 0.01)
    reg[np.arange(NUM_JOINTS), rng.integers(0, n_verts, NUM_JOINTS)] += 0.5  # no empty row
    reg /= reg.sum(1, keepdims=True)
    faces = rng.integers(0, n_verts, (2 * n_verts, 3))
    kintree = np.stack([np.asarray(SMPLX_PARENTS), np.arange(NUM_JOINTS)])
    kintree[0, 0] = -1
    return {
        "v_template": v,
        "f": faces,
        "weights": weights,
        "J_regressor": reg,
        "kintree_table": kintree,
        "shapedirs": rng.normal(0, 0.02, (n_verts, 3, shape_columns)),
        "posedirs": rng.normal(0, 0.005, (n_verts, 3, 486)),
        "hands_componentsl": np.eye(45),
        "hands_componentsr": np.eye(45),
        "hands_meanl": rng.normal(0, 0.3, 45),
        "hands_meanr": rng.normal(0, 0.3, 45),
        "lmk_faces_idx": rng.integers(0, len(faces), 51),
        "lmk_bary_coords": np.full((51, 3), 1 / 3),
        "dynamic_lmk_faces_idx": rng.integers(0, len(faces), (79, 17)),
        "dynamic_lmk_bary_coords": np.full((79, 17, 3), 1 / 3),
    }


def _random_params(batch: int, seed: int, dtype=torch.float32, num_betas: int = 10) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    r = lambda *s, scale=1.0: torch.randn(*s, generator=g, dtype=dtype) * scale  # noqa: E731
    return {
        "global_orient": r(batch, 3, scale=0.8),
        "body_pose": r(batch, 63, scale=0.5),
        "transl": r(batch, 3),
        "betas": r(batch, num_betas),
        "left_hand_pose": r(batch, 45, scale=0.4),
        "right_hand_pose": r(batch, 45, scale=0.4),
        "jaw_pose": r(batch, 3, scale=0.2),
        "leye_pose": r(batch, 3, scale=0.2),
        "reye_pose": r(batch, 3, scale=0.2),
    }


def _smplx_model(path, batch: int, flat_hand_mean: bool = False, num_betas: int = 10):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return smplx.create(
            str(path), "smplx", use_pca=False, batch_size=batch, num_betas=num_betas, flat_hand_mean=flat_hand_mean
        )


def _compare_with_smplx(path, flat_hand_mean: bool, seed: int, batch: int = 6, num_betas: int = 10) -> None:
    oracle = _smplx_model(path, batch, flat_hand_mean, num_betas)
    ours = load_body_model(path, flat_hand_mean=flat_hand_mean, num_betas=num_betas)
    params = _random_params(batch, seed, num_betas=num_betas)
    with torch.no_grad():
        ref = oracle(**params, return_verts=True)
        out = ours(**params, return_verts=True)
    assert ref.joints.shape[1] == 127  # 55 regressed + 21 vertex joints + 51 landmarks
    np.testing.assert_allclose(out.joints.numpy(), ref.joints[:, :55].numpy(), atol=1e-5, rtol=0)
    np.testing.assert_allclose(out.vertices.numpy(), ref.vertices.numpy(), atol=1e-5, rtol=0)


# ---------------------------------------------------------------------------- smplx oracle
@pytest.mark.parametrize("flat_hand_mean", [False, True])
def test_default_body_matches_smplx(flat_hand_mean):
    path = default_body_path()
    assert os.path.basename(path).startswith("SMPLX_")  # smplx.create reads the type from it
    _compare_with_smplx(path, flat_hand_mean, seed=1)


@pytest.mark.parametrize("flat_hand_mean", [False, True])
def test_random_body_file_matches_smplx(tmp_path, flat_hand_mean):
    folder = tmp_path / "models"
    (folder / "smplx").mkdir(parents=True)
    path = folder / "smplx" / "SMPLX_NEUTRAL.npz"
    np.savez(path, **_random_body_arrays(seed=3))
    _compare_with_smplx(path, flat_hand_mean, seed=2)
    # The folder layout smplx.create takes works for load_body_model too.
    assert load_body_model(folder).num_vertices == NUM_VERTICES


def test_file_laid_out_like_the_official_release_matches_smplx(tmp_path):
    """The licensed SMPLX_NEUTRAL.npz has 300 shape + 100 expression columns, uint32 faces and
    tree (root parent 2**32 - 1), UV arrays, and pickled dicts that must be skipped, not
    unpickled."""
    arrays = _random_body_arrays(seed=4, shape_columns=400)
    arrays["shapedirs"] = arrays["shapedirs"].astype(np.float32)
    arrays["posedirs"] = arrays["posedirs"].astype(np.float32)
    arrays["f"] = arrays["f"].astype(np.uint32)
    arrays["kintree_table"] = arrays["kintree_table"].astype(np.uint32)
    arrays["kintree_table"][0, 0] = 2**32 - 1
    arrays["vt"], arrays["ft"] = np.zeros((20, 2)), np.zeros((5, 3), dtype=np.uint32)
    arrays["joint2num"] = np.array({"pelvis": 0}, dtype=object)
    arrays["part2num"] = np.array({"global": 0}, dtype=object)
    path = tmp_path / "SMPLX_NEUTRAL.npz"
    np.savez(path, **arrays)
    _compare_with_smplx(path, flat_hand_mean=False, seed=6, batch=3, num_betas=16)


def test_default_body_extra_joints_sit_where_smplx_names_them(default_arrays):
    """smplx reads nose, eyes, ears, finger tips, toes, heels from fixed vertex ids."""
    v = default_arrays["v_template"] - SHIFT
    at = {name: v[vid] for name, vid in SMPLX_EXTRA_VERTEX_IDS.items()}
    joints = rest_joints()
    eye_l, eye_r = joints[JOINT_ID["left_eye_smplhf"]], joints[JOINT_ID["right_eye_smplhf"]]
    assert at["nose"][2] > max(eye_l[2], eye_r[2]) + 0.01 and abs(at["nose"][0]) < 0.005
    assert np.linalg.norm(at["leye"] - eye_l) < 0.015 and at["leye"][2] > eye_l[2]
    assert at["lear"][0] > 0.06 and at["rear"][0] < -0.06
    for side, pre in (("left", "l"), ("right", "r")):
        for finger in ("thumb", "index", "middle", "ring", "pinky"):
            assert np.linalg.norm(at[pre + finger] - finger_tip(joints, side, finger)) < 0.006
    for pre, side in (("L", "left"), ("R", "right")):
        foot, ankle = joints[JOINT_ID[f"{side}_foot"]], joints[JOINT_ID[f"{side}_ankle"]]
        assert at[pre + "BigToe"][2] > foot[2] and at[pre + "SmallToe"][2] > foot[2]
        assert at[pre + "Heel"][2] < ankle[2] - 0.03
        assert max(at[pre + k][1] for k in ("BigToe", "SmallToe", "Heel")) < FLOOR_Y + 0.03
    # the big toe is on the inside of the foot
    assert abs(at["LBigToe"][0]) < abs(at["LSmallToe"][0])


# ---------------------------------------------------------------------------- bad files
@pytest.fixture
def small_valid(tmp_path):
    return _random_body_arrays(seed=5, n_verts=60)


def _write(tmp_path, arrays, name="body.npz"):
    path = tmp_path / name
    np.savez(path, **arrays)
    return path


def test_missing_file_names_the_file(tmp_path):
    path = tmp_path / "nope" / "SMPLX_NEUTRAL.npz"
    with pytest.raises(BodyModelError, match="SMPLX_NEUTRAL.npz.*not found"):
        load_body_model(path)


def test_not_an_npz(tmp_path):
    path = tmp_path / "SMPLX_NEUTRAL.npz"
    path.write_text("this is not a zip archive\n")
    with pytest.raises(BodyModelError, match=str(path).replace(".", r"\.") + ".*not a readable"):
        load_body_model(path)


def test_folder_without_model(tmp_path):
    with pytest.raises(BodyModelError, match="SMPLX_NEUTRAL"):
        load_body_model(tmp_path)


@pytest.mark.parametrize("key", ["v_template", "weights", "J_regressor", "kintree_table", "shapedirs", "f"])
def test_missing_key_is_named(tmp_path, small_valid, key):
    del small_valid[key]
    path = _write(tmp_path, small_valid)
    with pytest.raises(BodyModelError, match=rf"body\.npz: missing key '{key}'"):
        load_body_model(path)


@pytest.mark.parametrize(
    "key, bad_shape",
    [
        ("weights", (60, 54)),
        ("J_regressor", (55, 59)),
        ("v_template", (60, 2)),
        ("shapedirs", (60, 2, 10)),
        ("posedirs", (60, 3, 100)),
        ("hands_meanl", (44,)),
        ("kintree_table", (2, 52)),
    ],
)
def test_wrong_shape_is_named(tmp_path, small_valid, key, bad_shape):
    small_valid[key] = np.zeros(bad_shape)
    path = _write(tmp_path, small_valid)
    with pytest.raises(BodyModelError, match=rf"body\.npz: '{key}'.*{bad_shape[-1]}"):
        load_body_model(path)


@pytest.mark.parametrize("key", ["v_template", "weights", "J_regressor", "shapedirs"])
def test_nan_is_named(tmp_path, small_valid, key):
    small_valid[key] = small_valid[key].copy()
    small_valid[key].flat[7] = np.nan
    path = _write(tmp_path, small_valid)
    with pytest.raises(BodyModelError, match=rf"body\.npz: '{key}' contains NaN"):
        load_body_model(path)


def test_pickled_object_in_a_needed_key(tmp_path, small_valid):
    bad = dict(small_valid, weights=np.array({"not": "an array"}, dtype=object))
    with pytest.raises(BodyModelError, match=r"body\.npz: key 'weights' is a pickled object"):
        load_body_model(_write(tmp_path, bad))


def test_wrong_tree_and_bad_faces(tmp_path, small_valid):
    bad = dict(small_valid, kintree_table=small_valid["kintree_table"][:, ::-1].copy())
    with pytest.raises(BodyModelError, match="kintree_table"):
        load_body_model(_write(tmp_path, bad, "tree.npz"))
    bad = dict(small_valid, f=np.array([[0, 1, 60]]))
    with pytest.raises(BodyModelError, match="'f' indexes vertices"):
        load_body_model(_write(tmp_path, bad, "faces.npz"))


# ---------------------------------------------------------------------------- gradients
def test_zero_body_pose_gets_a_gradient(default_body):
    """A body pose initialised at zero must move under gradient descent (docs/architecture.md, Conventions)."""
    body_pose = torch.zeros(2, 63, requires_grad=True)
    target = torch.randn(2, NUM_JOINTS, 3, generator=torch.Generator().manual_seed(0)) * 0.1
    out = default_body(torch.zeros(2, 3), body_pose, return_verts=True)
    rest = default_body.rest_joints()
    loss = (
        ((out.joints - rest - target) ** 2).sum()
        + out.vertices[:, ::7].pow(2).sum() * 1e-3
        + (out.vertices * torch.linspace(-1, 1, 3)).sum() * 1e-3
    )
    loss.backward()
    per_joint = body_pose.grad.reshape(2, 21, 3).norm(dim=-1)
    assert torch.all(per_joint > 1e-6), per_joint


# ---------------------------------------------------------------------------- the default body
def test_rest_joints_match_the_published_table(default_body):
    rest = default_body.rest_joints()[0].double().numpy()
    np.testing.assert_allclose(rest[0], SHIFT, atol=2e-6)  # pelvis where the real model has it
    for jid, xyz in SMPLX_NEUTRAL_REST_JOINTS.items():
        np.testing.assert_allclose(rest[jid] - SHIFT, xyz, atol=2e-6, err_msg=f"joint {jid}")


def test_unpublished_joints_are_plausible(default_body):
    j = default_body.rest_joints()[0].double().numpy() - SHIFT
    jid = JOINT_ID
    head, eye = j[jid["head"]], j[jid["left_eye_smplhf"]]
    jaw = j[jid["jaw"]]
    assert head[1] - 0.05 < jaw[1] < eye[1] and jaw[2] > head[2]  # below the eyes, in front of the head
    for side, sx in (("left", 1), ("right", -1)):
        wrist = j[jid[f"{side}_wrist"]]
        for finger in ("index", "middle", "ring", "pinky", "thumb"):
            chain = [wrist] + [j[jid[f"{side}_{finger}{k}"]] for k in (1, 2, 3)]
            steps = np.diff(np.asarray(chain), axis=0)
            assert np.all(steps[:, 0] * sx > 0), (side, finger)  # proximal to distal, outward
            assert np.all(np.linalg.norm(steps[1:], axis=1) < 0.045)  # phalanges, not bones of an arm
        assert j[jid[f"{side}_thumb1"]][2] > j[jid[f"{side}_index1"]][2]  # thumb on the front side
        assert sx * j[jid[f"{side}_thumb1"]][0] < sx * j[jid[f"{side}_index1"]][0]
    # left and right hands mirror each other
    for finger in ("middle", "pinky", "thumb"):
        for k in (1, 2, 3):
            left, right = j[jid[f"left_{finger}{k}"]], j[jid[f"right_{finger}{k}"]]
            wl, wr = j[jid["left_wrist"]], j[jid["right_wrist"]]
            np.testing.assert_allclose((left - wl) * [-1, 1, 1], right - wr, atol=2e-6)


def test_mesh_is_a_closed_body_standing_on_the_floor(default_arrays):
    import trimesh

    v, f = default_arrays["v_template"], default_arrays["f"]
    assert v.shape == (NUM_VERTICES, 3)
    mesh = trimesh.Trimesh(v, f, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    assert mesh.area_faces.min() > 1e-9  # no degenerate triangles
    assert len(np.unique(f)) == NUM_VERTICES  # every vertex is on the surface
    rel = v - SHIFT
    np.testing.assert_allclose(rel[:, 1].min(), FLOOR_Y, atol=1e-3)  # soles on the floor
    height = np.ptp(rel[:, 1])
    assert 1.7 < height < 1.9
    # about 60-80 litres of body (the parts overlap, so a bit more than a person's 70 l)
    assert 0.05 < mesh.volume < 0.12
    # left/right symmetric in extent
    assert abs(rel[:, 0].max() + rel[:, 0].min()) < 0.02


def test_skin_weights_are_smooth_convex_and_local(default_arrays):
    w = default_arrays["weights"]
    assert w.min() >= 0 and np.allclose(w.sum(1), 1.0)
    assert (w > 0).sum(1).max() <= 4
    f = default_arrays["f"]
    # neighbouring vertices have similar weights: no seams where a bend would tear
    jump = np.abs(w[f[:, 0]] - w[f[:, 1]]).sum(1)
    assert np.quantile(jump, 0.9) < 0.35 and np.quantile(jump, 0.99) < 0.6
    # vertices beside the middle of the left forearm follow the elbow, not the wrist
    j = rest_joints()
    mid = 0.5 * (j[JOINT_ID["left_elbow"]] + j[JOINT_ID["left_wrist"]]) + SHIFT
    near = np.linalg.norm(default_arrays["v_template"] - mid, axis=1) < 0.05
    assert w[near, JOINT_ID["left_elbow"]].mean() > 0.8


def test_posing_bends_the_mesh_smoothly(default_body):
    """Bending the left knee 90 degrees moves the shin but not the right leg or the head."""
    pose = torch.zeros(1, 21, 3)
    pose[0, JOINT_ID["left_knee"] - 1, 0] = np.pi / 2
    rest = default_body(torch.zeros(1, 3), torch.zeros(1, 63), return_verts=True)
    bent = default_body(torch.zeros(1, 3), pose.reshape(1, 63), return_verts=True)
    moved = (bent.vertices - rest.vertices).norm(dim=-1)[0]
    w = default_body.lbs_weights
    right_leg = w[:, [JOINT_ID[n] for n in ("right_knee", "right_ankle", "right_foot")]].sum(1) > 0.5
    assert moved[right_leg].max() < 1e-6
    left_shin = w[:, JOINT_ID["left_knee"]] > 0.9
    assert moved[left_shin].mean() > 0.1
    ankle = bent.joints[0, JOINT_ID["left_ankle"]] - bent.joints[0, JOINT_ID["left_knee"]]
    assert ankle[2] < -0.3 and abs(ankle[1]) < 0.1  # the shin now points backwards


def _bone(joints, a, b):
    return float((joints[:, JOINT_ID[a]] - joints[:, JOINT_ID[b]]).norm(dim=-1).mean())


def _measures(body, betas):
    j = body.rest_joints(torch.as_tensor(betas, dtype=torch.float32)[None])
    v = body.shaped_vertices(torch.as_tensor(betas, dtype=torch.float32)[None])[0]
    legs = 0.5 * (
        _bone(j, "left_hip", "left_knee")
        + _bone(j, "left_knee", "left_ankle")
        + _bone(j, "right_hip", "right_knee")
        + _bone(j, "right_knee", "right_ankle")
    )
    arms = 0.5 * (
        _bone(j, "left_shoulder", "left_elbow")
        + _bone(j, "left_elbow", "left_wrist")
        + _bone(j, "right_shoulder", "right_elbow")
        + _bone(j, "right_elbow", "right_wrist")
    )
    hip, knee = j[0, JOINT_ID["left_hip"]], j[0, JOINT_ID["left_knee"]]
    axis = (knee - hip) / (knee - hip).norm()
    t = (v - hip) @ axis / (knee - hip).norm()
    mid_thigh = (t > 0.4) & (t < 0.6) & (body.lbs_weights[:, JOINT_ID["left_hip"]] > 0.9)
    off_axis = (v - hip) - ((v - hip) @ axis)[:, None] * axis
    return {
        "height": float(v[:, 1].max() - v[:, 1].min()),
        "floor": float(v[:, 1].min()),
        "legs": legs,
        "arms": arms,
        "shoulders": _bone(j, "left_shoulder", "right_shoulder"),
        "hips": _bone(j, "left_hip", "right_hip"),
        "torso": _bone(j, "pelvis", "spine3"),
        "thigh_radius": float(off_axis[mid_thigh].norm(dim=-1).mean()),
        "head_width": float(v[:, 0][(v[:, 1] > j[0, JOINT_ID["head"], 1])].abs().max()),
        "hand": _bone(j, "left_wrist", "left_middle3"),
        "foot": _bone(j, "left_ankle", "left_foot"),
    }


# beta -> (the measure it must change, by how much per unit, roughly)
_SHAPE_EFFECTS = {
    0: ("height", 0.04 * 1.82),
    1: ("legs", 0.04),
    2: ("arms", 0.03),
    3: ("shoulders", 0.04),
    5: ("torso", 0.03),
    7: ("hips", 0.02),
    8: ("hand", 0.08 * 0.175),
}
# girth, head size, foot length: relative growth of a measure per unit
_RELATIVE_EFFECTS = {
    4: ("thigh_radius", 0.08),
    6: ("head_width", 0.06),
    9: ("foot", 0.06),
}


@pytest.mark.parametrize("beta", sorted(_SHAPE_EFFECTS))
def test_shape_directions_do_what_their_names_say(default_body, beta):
    name, per_unit = _SHAPE_EFFECTS[beta]
    base = _measures(default_body, np.zeros(10))
    betas = np.zeros(10)
    betas[beta] = 1.0
    up = _measures(default_body, betas)
    change = up[name] - base[name]
    assert 0.7 * per_unit < change < 1.3 * per_unit, (name, change)
    # the other bone-length measures barely move (height follows legs and torso, that's fine)
    for other in ("legs", "arms", "shoulders", "torso", "hips"):
        if other != name and beta != 0:
            assert abs(up[other] - base[other]) < 0.006, (other, up[other] - base[other])
    if beta == 0:  # height scales about the floor: the feet stay on it, bones all grow ~4%
        assert abs(up["floor"] - base["floor"]) < 1e-4
        assert up["legs"] / base["legs"] == pytest.approx(1.04, abs=0.005)


@pytest.mark.parametrize("beta", sorted(_RELATIVE_EFFECTS))
def test_girth_head_and_foot_directions(default_body, beta):
    name, per_unit = _RELATIVE_EFFECTS[beta]
    base = _measures(default_body, np.zeros(10))
    betas = np.zeros(10)
    betas[beta] = 1.0
    up = _measures(default_body, betas)
    growth = up[name] / base[name] - 1.0
    assert 0.6 * per_unit < growth < 1.4 * per_unit, (name, growth)
    for other in ("legs", "arms", "shoulders", "torso", "hips"):
        assert abs(up[other] - base[other]) < 0.006, (other, up[other] - base[other])


def test_every_shape_keeps_the_soles_on_the_floor(default_body):
    floor = float(default_body.v_template[:, 1].min())
    for beta in range(10):
        for value in (-2.0, 2.0):
            betas = torch.zeros(1, 10)
            betas[0, beta] = value
            lowest = float(default_body.shaped_vertices(betas)[0, :, 1].min())
            assert abs(lowest - floor) < 1e-3, (beta, value, lowest - floor)


def test_expression_columns_and_posedirs_are_zero(default_arrays):
    assert not np.any(default_arrays["shapedirs"][:, :, 10:])
    assert not np.any(default_arrays["posedirs"])
    assert not np.any(default_arrays["hands_meanl"]) and not np.any(default_arrays["hands_meanr"])


# ---------------------------------------------------------------------------- generation and cache
def test_generation_is_deterministic_and_matches_the_cache(default_arrays):
    with np.load(default_body_path()) as cached:
        for key, value in default_arrays.items():
            np.testing.assert_array_equal(cached[key], value, err_msg=key)


def test_default_body_path_is_cached_atomically(tmp_path, monkeypatch):
    monkeypatch.setenv("MOTIONSCOPE_CACHE", str(tmp_path / "cache"))
    path = default_body_path()
    assert path.parent == tmp_path / "cache" and path.name.startswith("SMPLX_PROCEDURAL_v")
    stamp = path.stat().st_mtime_ns
    assert default_body_path() == path and path.stat().st_mtime_ns == stamp  # not regenerated
    assert [p.name for p in path.parent.iterdir()] == [path.name]  # no temp files left
    assert load_body_model().num_vertices == NUM_VERTICES
    assert _smplx_model(path, batch=1).v_template.shape == (NUM_VERTICES, 3)


def test_unwritable_cache_is_a_body_model_error(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("MOTIONSCOPE_CACHE", str(blocker / "sub"))
    with pytest.raises(BodyModelError, match="MOTIONSCOPE_CACHE"):
        default_body_path()


_BONES = [
    ("left_hip", "left_knee"),
    ("left_knee", "left_ankle"),
    ("right_hip", "right_knee"),
    ("right_knee", "right_ankle"),
    ("left_shoulder", "left_elbow"),
    ("left_elbow", "left_wrist"),
    ("right_shoulder", "right_elbow"),
    ("right_elbow", "right_wrist"),
    ("left_shoulder", "right_shoulder"),
    ("left_hip", "right_hip"),
    ("pelvis", "spine3"),
    ("spine3", "head"),
    ("left_ankle", "left_foot"),
]


def _bone_lengths(body, betas):
    j = body.rest_joints(betas)
    return torch.stack([(j[:, JOINT_ID[a]] - j[:, JOINT_ID[b]]).norm(dim=-1) for a, b in _BONES], -1)[0]


def test_bone_lengths_of_another_skeleton_can_be_matched_with_betas(default_body):
    """What ``--fit-shape`` relies on: the betas span bone-length changes well enough that
    Gauss-Newton on bone lengths alone recovers a different skeleton's proportions."""
    rng = np.random.default_rng(7)
    for _ in range(3):
        truth = torch.zeros(1, 10)
        truth[0, [0, 1, 2, 3, 5, 7, 9]] = torch.as_tensor(rng.uniform(-2, 2, 7), dtype=torch.float32)
        target = _bone_lengths(default_body, truth)
        betas = torch.zeros(1, 10)
        for _ in range(4):
            jac = torch.autograd.functional.jacobian(lambda b: _bone_lengths(default_body, b), betas)[:, 0]
            step = torch.linalg.lstsq(jac, (target - _bone_lengths(default_body, betas))[:, None]).solution
            betas = betas + step.T
        residual = (_bone_lengths(default_body, betas) - target).abs().max()
        assert residual < 1e-3, residual


def test_cli_body_model_argument(tmp_path):
    """``--body-model``: absent means the default body; a bad path is a one-line UserError."""
    import argparse

    from motionscope.cli.common import UserError, add_body_model_argument, body_model_from_args

    parser = argparse.ArgumentParser()
    add_body_model_argument(parser)
    assert "default: the generated procedural body" in " ".join(parser.format_help().split())
    assert parser.parse_args([]).body_model is None
    assert body_model_from_args(parser.parse_args([])).num_vertices == NUM_VERTICES
    missing = tmp_path / "SMPLX_NEUTRAL.npz"
    with pytest.raises(UserError, match=f"{missing}: body model file not found"):
        body_model_from_args(parser.parse_args(["--body-model", str(missing)]))


def test_writing_a_new_default_body_removes_long_unused_old_versions(tmp_path):
    import os
    import time

    from motionscope.defaults import remove_stale_bodies

    current = tmp_path / "SMPLX_PROCEDURAL_v9-new.npz"
    old, recent, other = (
        tmp_path / "SMPLX_PROCEDURAL_v1-old.npz",
        tmp_path / "SMPLX_PROCEDURAL_v8-recent.npz",
        tmp_path / "SMPLX_NEUTRAL.npz",
    )
    for p in (current, old, recent, other):
        p.write_bytes(b"x")
    month_ago = time.time() - 30 * 86400
    for p in (old, other):
        os.utime(p, (month_ago, month_ago))
    assert remove_stale_bodies(current) == [old]
    assert current.exists() and recent.exists() and other.exists() and not old.exists()
