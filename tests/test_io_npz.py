"""Motion npz/npy files: parameter, joint, AMASS and smplx85 formats; detection; bad input."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
import torch

from motionscope.engine.body_model import BodyModel
from motionscope.engine.io import (
    AMASS_Z_UP_TO_Y_UP,
    MotionFormatError,
    load_motion,
    save_motion,
    write_joints_npz,
    write_smplx85_npz,
)
from motionscope.engine.motion import Motion, MotionError
from motionscope.engine.skeleton import FIT_JOINTS_28, NUM_JOINTS, SMPLX_NEUTRAL_PELVIS_SHIFT, SMPLX_PARENTS


def tiny_body_data(seed: int = 0, num_verts: int = 60, num_betas: int = 10) -> dict[str, np.ndarray]:
    """A small random body in the SMPL-X npz format: enough for joints (not for smplx)."""
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(num_verts, 3)) * 0.3 + np.array([0.01, -0.35, 0.02])
    reg = rng.random((NUM_JOINTS, num_verts)) ** 4
    weights = rng.random((num_verts, NUM_JOINTS)) ** 4
    return {
        "v_template": v,
        "f": rng.integers(0, num_verts, size=(40, 3)),
        "weights": weights / weights.sum(1, keepdims=True),
        "J_regressor": reg / reg.sum(1, keepdims=True),
        "kintree_table": np.stack([np.array(SMPLX_PARENTS), np.arange(NUM_JOINTS)]),
        "shapedirs": rng.normal(size=(num_verts, 3, num_betas)) * 0.02,
    }


@pytest.fixture(scope="module")
def tiny_body() -> BodyModel:
    return BodyModel(tiny_body_data(), dtype=torch.float64)


def random_params_motion(frames: int = 6, seed: int = 0, **extra) -> Motion:
    rng = np.random.default_rng(seed)
    return Motion(
        fps=30.0,
        global_orient=rng.normal(size=(frames, 3)) * 0.5,
        transl=rng.normal(size=(frames, 3)),
        body_pose=rng.normal(size=(frames, 63)) * 0.2,
        betas=rng.normal(size=10),
        left_hand_pose=rng.normal(size=(frames, 45)) * 0.1,
        right_hand_pose=rng.normal(size=(frames, 45)) * 0.1,
        jaw_pose=rng.normal(size=(frames, 3)) * 0.1,
        leye_pose=np.zeros((frames, 3)),
        reye_pose=np.zeros((frames, 3)),
        **extra,
    )


def error_of(path, **kwargs) -> str:
    with pytest.raises(MotionFormatError) as info:
        load_motion(path, **kwargs)
    msg = str(info.value)
    assert msg.startswith(str(path) + ": "), msg
    assert "\n" not in msg
    return msg


# ---------------------------------------------------------------------------- round trips
def test_params_round_trip_keeps_every_field_and_meta(tmp_path):
    meta = {
        "prompt": "a person walks then waves",
        "labels": ["walk", "wave"],
        "category": "multi",
        "segments": [[0, 3, "walk"], [3, 6, "wave"]],
    }
    m = random_params_motion(meta=dict(meta))
    path = tmp_path / "clip.npz"
    save_motion(m, path)
    back = load_motion(path)
    assert back.meta["format"] == "params" and back.meta["source"] == str(path)
    for key, value in meta.items():
        assert back.meta[key] == value
    assert back.fps == 30.0
    for name, value in m.params_dict().items():
        np.testing.assert_array_equal(getattr(back, name), value)
    with np.load(path) as npz:
        assert set(npz.files) >= {"global_orient", "transl", "body_pose", "betas", "fps", "meta_json"}
        assert npz["fps"].shape == () and json.loads(str(npz["meta_json"]))["prompt"] == meta["prompt"]


def test_params_with_joints_round_trip(tmp_path, tiny_body):
    m = random_params_motion(frames=4).with_joints(tiny_body)
    save_motion(m, tmp_path / "p.npz")
    back = load_motion(tmp_path / "p.npz")
    assert back.has_params and back.joint_ids == tuple(range(NUM_JOINTS))
    np.testing.assert_allclose(back.joints, m.joints)


def test_joint_file_round_trip_with_explicit_ids(tmp_path):
    rng = np.random.default_rng(1)
    m = Motion(fps=60.0, joints=rng.normal(size=(5, 4, 3)), joint_ids=(0, 7, 8, 15), meta={"skeleton": "cmu"})
    save_motion(m, tmp_path / "j.npz")
    back = load_motion(tmp_path / "j.npz")
    assert back.meta["format"] == "joints" and back.joint_ids == (0, 7, 8, 15) and back.fps == 60.0
    assert back.meta["skeleton"] == "cmu"
    np.testing.assert_allclose(back.joints, m.joints, atol=1e-6)


@pytest.mark.parametrize(
    "num, name, ids",
    [(55, "smplx55", tuple(range(55))), (28, "smplx28", FIT_JOINTS_28), (22, "humanml22", tuple(range(22)))],
)
def test_joint_arrays_are_recognised_by_joint_count(tmp_path, num, name, ids):
    arr = np.random.default_rng(2).normal(size=(8, num, 3)).astype(np.float32)
    np.save(tmp_path / "a.npy", arr)
    np.savez(tmp_path / "b.npz", joints=arr, fps=np.float64(25))
    a = load_motion(tmp_path / "a.npy", fps=30)
    b = load_motion(tmp_path / "b.npz")
    assert a.meta["format"] == b.meta["format"] == name
    assert a.joint_ids == b.joint_ids == ids
    assert a.fps == 30 and b.fps == 25
    np.testing.assert_array_equal(a.joints, arr)


def test_humanml3d_defaults_to_20_fps_other_joint_files_need_one(tmp_path):
    np.save(tmp_path / "h.npy", np.zeros((3, 22, 3)))
    assert load_motion(tmp_path / "h.npy").fps == 20.0
    assert load_motion(tmp_path / "h.npy", fps=30).fps == 30.0
    np.save(tmp_path / "s.npy", np.zeros((3, 55, 3)))
    assert "no frame rate" in error_of(tmp_path / "s.npy")


def test_single_unnamed_array_npz_reads_as_joints(tmp_path):
    np.savez(tmp_path / "u.npz", np.zeros((4, 28, 3)))
    assert load_motion(tmp_path / "u.npz", fps=10).joint_ids == FIT_JOINTS_28


def test_mocap_framerate_keys_are_read_as_fps(tmp_path):
    m = random_params_motion()
    for key in ("mocap_framerate", "mocap_frame_rate"):
        arrays = {k: v for k, v in m.params_dict().items()}
        arrays[key] = np.float64(59.94)
        np.savez(tmp_path / f"{key}.npz", **arrays)
        assert load_motion(tmp_path / f"{key}.npz").fps == pytest.approx(59.94)


def test_body_pose_as_joint_triplets_is_accepted(tmp_path):
    m = random_params_motion()
    arrays = m.params_dict()
    arrays["body_pose"] = arrays["body_pose"].reshape(-1, 21, 3)
    np.savez(tmp_path / "t.npz", fps=30.0, **arrays)
    np.testing.assert_array_equal(load_motion(tmp_path / "t.npz").body_pose, m.body_pose)


def test_smplx85_export_reads_back(tmp_path):
    m = random_params_motion()
    write_smplx85_npz(m, str(tmp_path / "s85.npz"))
    with np.load(tmp_path / "s85.npz") as npz:
        assert npz["smplx85"].shape == (6, 85) and npz["smplx85"].dtype == np.float32
        np.testing.assert_array_equal(npz["smplx85"][:, 66:72], 0)
        assert float(npz["fps"]) == 30.0
    back = load_motion(tmp_path / "s85.npz")
    assert back.meta["format"] == "smplx85"
    np.testing.assert_allclose(back.body_pose, m.body_pose)
    np.testing.assert_allclose(back.transl, m.transl)
    np.testing.assert_allclose(back.betas, m.betas)


# ---------------------------------------------------------------------------- AMASS
def _amass_file(path, frames=5, width=156, seed=3, upright=False):
    rng = np.random.default_rng(seed)
    poses = rng.normal(size=(frames, width)) * 0.3
    if upright:  # how AMASS stores a standing body: +90 degrees about X takes Y-up to Z-up
        poses[:, :3] = [np.pi / 2, 0, 0]
    trans = rng.normal(size=(frames, 3))
    betas = rng.normal(size=16)
    np.savez(path, poses=poses, trans=trans, betas=betas, mocap_framerate=np.float64(120), gender=np.asarray("female"))
    return poses, trans, betas


@pytest.mark.parametrize("width", [156, 165])
def test_amass_z_up_conversion_rotates_the_whole_body(tmp_path, tiny_body, width):
    """Joints of the converted motion == the AMASS joints rotated into Y-up, exactly."""
    poses, trans, betas = _amass_file(tmp_path / "a.npz", width=width)
    m = load_motion(tmp_path / "a.npz", body_model=tiny_body)
    assert m.meta["format"] == "amass" and m.fps == 120 and m.meta["gender"] == "female"
    original = Motion(
        fps=120,
        global_orient=poses[:, :3],
        body_pose=poses[:, 3:66],
        transl=trans,
        betas=betas,
        left_hand_pose=m.left_hand_pose,
        right_hand_pose=m.right_hand_pose,
        jaw_pose=m.jaw_pose,
        leye_pose=m.leye_pose,
        reye_pose=m.reye_pose,
    )
    np.testing.assert_allclose(m.body_pose, poses[:, 3:66], atol=1e-6)
    z_up = original.compute_joints(tiny_body)
    y_up = m.compute_joints(tiny_body)
    np.testing.assert_allclose(y_up, z_up @ AMASS_Z_UP_TO_Y_UP.T, atol=2e-5)
    # Rotating transl alone would be wrong by (R - I) p, which this body makes visible.
    naive = m.transl - (trans @ AMASS_Z_UP_TO_Y_UP.T)
    assert np.abs(naive).max() > 0.05


def test_amass_standing_body_becomes_upright_identity(tmp_path):
    _amass_file(tmp_path / "up.npz", upright=True)
    m = load_motion(tmp_path / "up.npz")
    np.testing.assert_allclose(m.global_orient, 0, atol=1e-6)


def test_amass_without_body_model_uses_the_published_neutral_pelvis(tmp_path):
    _, trans, _ = _amass_file(tmp_path / "n.npz")
    m = load_motion(tmp_path / "n.npz")
    p = np.asarray(SMPLX_NEUTRAL_PELVIS_SHIFT)
    np.testing.assert_allclose(m.transl, (trans + p) @ AMASS_Z_UP_TO_Y_UP.T - p, atol=1e-5)


def test_amass_with_default_body(tmp_path, default_body):
    """The same rule with the shipped default body."""
    body = default_body
    poses, trans, betas = _amass_file(tmp_path / "d.npz", frames=3, width=165)
    m = load_motion(tmp_path / "d.npz", body_model=body)
    original = Motion(
        fps=120,
        global_orient=poses[:, :3],
        body_pose=poses[:, 3:66],
        transl=trans,
        betas=betas,
        jaw_pose=m.jaw_pose,
        leye_pose=m.leye_pose,
        reye_pose=m.reye_pose,
        left_hand_pose=m.left_hand_pose,
        right_hand_pose=m.right_hand_pose,
    )
    np.testing.assert_allclose(m.compute_joints(body), original.compute_joints(body) @ AMASS_Z_UP_TO_Y_UP.T, atol=1e-4)


# ---------------------------------------------------------------------------- bad input
def test_bad_parameter_files_name_the_file_and_problem(tmp_path):
    good = random_params_motion().params_dict()

    def write(name, **changes):
        arrays = dict(good, fps=np.float64(30))
        for k, v in changes.items():
            if v is None:
                arrays.pop(k)
            else:
                arrays[k] = v
        np.savez(tmp_path / name, **arrays)
        return tmp_path / name

    assert "'body_pose' must have shape (T, 63), got (6, 60)" in error_of(write("a.npz", body_pose=np.zeros((6, 60))))
    assert "lacks 'body_pose'" in error_of(write("b.npz", body_pose=None))
    assert "'transl' has 5 frames" in error_of(write("c.npz", transl=np.zeros((5, 3))))
    nan = good["body_pose"].copy()
    nan[2, 5] = np.nan
    assert "'body_pose' contains NaN or inf" in error_of(write("d.npz", body_pose=nan))
    assert "'global_orient' contains NaN or inf" in error_of(write("e.npz", global_orient=np.full((6, 3), np.inf)))
    assert "positive frame rate, got 0.0" in error_of(write("f.npz", fps=np.float64(0)))
    assert "positive frame rate, got -30.0" in error_of(write("g.npz", fps=np.float64(-30)))
    assert "zero frames" in error_of(
        write("h.npz", **{k: np.zeros((0, v.shape[1])) for k, v in good.items() if k != "betas"})
    )
    assert "no 'fps'" in error_of(write("i.npz", fps=None))
    assert "must be numeric" in error_of(write("j.npz", body_pose=np.full((6, 63), "x")))
    assert "'fps' must be one number" in error_of(write("k.npz", fps=np.array([30.0, 60.0])))


def test_bad_fps_argument(tmp_path):
    np.save(tmp_path / "h.npy", np.zeros((3, 22, 3)))
    assert "positive frame rate" in error_of(tmp_path / "h.npy", fps=0)
    assert "positive frame rate" in error_of(tmp_path / "h.npy", fps=float("nan"))


def test_bad_joint_files(tmp_path):
    cases = {
        "shape.npy": (np.zeros((4, 22)), "must have shape (T, J, 3), got (4, 22)"),
        "count.npy": (np.zeros((4, 17, 3)), "17 joints and no 'joint_ids'"),
        "zero.npy": (np.zeros((0, 22, 3)), "zero frames"),
        "inf.npy": (np.full((2, 22, 3), np.inf), "contains inf"),
        "nan.npy": (np.full((2, 22, 3), np.nan), "all NaN"),
        "complex.npy": (np.zeros((2, 22, 3), complex), "must be numeric"),
    }
    for name, (arr, problem) in cases.items():
        np.save(tmp_path / name, arr)
        assert problem in error_of(tmp_path / name, fps=30), name
    np.savez(tmp_path / "ids.npz", joints=np.zeros((2, 3, 3)), joint_ids=np.array([0, 1, 99]), fps=30.0)
    assert "SMPL-X joint ids in [0, 55)" in error_of(tmp_path / "ids.npz")
    np.savez(tmp_path / "ids2.npz", joints=np.zeros((2, 3, 3)), joint_ids=np.array([0, 1]), fps=30.0)
    assert "'joint_ids' names 2 joints, 'joints' has 3" in error_of(tmp_path / "ids2.npz")
    np.savez(tmp_path / "nokeys.npz", foo=np.zeros(3), bar=np.zeros(2))
    assert "no 'joints' array" in error_of(tmp_path / "nokeys.npz")


def test_missing_nan_joints_are_kept(tmp_path):
    arr = np.zeros((3, 22, 3))
    arr[1, 4] = np.nan
    np.save(tmp_path / "m.npy", arr)
    assert np.isnan(load_motion(tmp_path / "m.npy").joints[1, 4]).all()


def test_pickled_arrays_are_refused_not_executed(tmp_path):
    np.save(tmp_path / "o.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    assert "pickled Python objects" in error_of(tmp_path / "o.npy")
    np.savez(tmp_path / "o.npz", joints=np.array([None, 1], dtype=object))
    assert "'joints' holds pickled Python objects" in error_of(tmp_path / "o.npz")


def test_pickled_extras_of_amass_smplx_files_are_skipped(tmp_path):
    """AMASS SMPL-X (stage II) files carry pickled extras such as ``markers_latent_vids``."""
    poses, trans, betas = _amass_file(tmp_path / "plain.npz", width=165)
    np.savez(
        tmp_path / "stageii.npz",
        poses=poses,
        trans=trans,
        betas=betas,
        mocap_frame_rate=np.float64(120),
        gender=np.asarray("male"),
        surface_model_type=np.asarray("smplx"),
        markers_latent_vids=np.array([{"C7": 3832}], dtype=object),
    )
    m = load_motion(tmp_path / "stageii.npz")
    assert m.meta["format"] == "amass" and m.meta["gender"] == "male" and m.num_frames == 5


def test_content_decides_and_contradicting_extensions_are_refused(tmp_path):
    save_motion(random_params_motion(), tmp_path / "p.npz")
    raw = (tmp_path / "p.npz").read_bytes()
    (tmp_path / "p.bvh").write_bytes(raw)
    (tmp_path / "p.npy").write_bytes(raw)
    (tmp_path / "p.motion").write_bytes(raw)
    assert "extension .bvh says BVH text, but the content is a NumPy .npz archive" in error_of(tmp_path / "p.bvh")
    assert "extension .npy says a NumPy .npy array, but the content is a NumPy .npz archive" in error_of(
        tmp_path / "p.npy"
    )
    assert load_motion(tmp_path / "p.motion").meta["format"] == "params"  # unknown extension: content decides
    (tmp_path / "t.npz").write_text("HIERARCHY\nROOT Hips\n")
    assert "the content is BVH text" in error_of(tmp_path / "t.npz")
    (tmp_path / "r.npz").write_bytes(os.urandom(300))
    assert "not a motion file" in error_of(tmp_path / "r.npz")
    (tmp_path / "e.npz").write_bytes(b"")
    assert "file is empty" in error_of(tmp_path / "e.npz")
    assert "cannot read file" in error_of(tmp_path / "missing.npz")
    assert "is a directory" in error_of(tmp_path)


def test_explicit_input_format_must_match(tmp_path):
    save_motion(random_params_motion(), tmp_path / "p.npz")
    assert "--input-format amass does not match" in error_of(tmp_path / "p.npz", input_format="amass")
    assert "expects a joint array" in error_of(tmp_path / "p.npz", input_format="smplx55")
    np.save(tmp_path / "j.npy", np.zeros((3, 22, 3)))
    assert "expects 55 joints" in error_of(tmp_path / "j.npy", input_format="smplx55", fps=30)
    assert "--input-format bvh expects BVH text" in error_of(tmp_path / "j.npy", input_format="bvh")
    assert load_motion(tmp_path / "j.npy", input_format="humanml22").fps == 20
    assert "unknown input format" in error_of(tmp_path / "j.npy", input_format="fbx")


def test_truncated_npz_is_a_format_error(tmp_path):
    save_motion(random_params_motion(), tmp_path / "p.npz")
    raw = (tmp_path / "p.npz").read_bytes()
    (tmp_path / "cut.npz").write_bytes(raw[: len(raw) // 2])
    assert "not a readable .npz archive" in error_of(tmp_path / "cut.npz")


def test_format_error_is_a_motion_error_and_value_error():
    assert issubclass(MotionFormatError, MotionError) and issubclass(MotionFormatError, ValueError)


# ---------------------------------------------------------------------------- writing
def test_writes_are_atomic_and_leave_no_temp_files(tmp_path, monkeypatch):
    m = random_params_motion()
    out = tmp_path / "out.npz"
    save_motion(m, out)
    before = out.read_bytes()

    def boom(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "savez", boom)
    with pytest.raises(MotionFormatError, match="cannot write"):
        save_motion(random_params_motion(seed=5), out)
    assert out.read_bytes() == before  # the old file is intact
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.npz"]


def test_output_names_are_checked(tmp_path):
    m = random_params_motion()
    with pytest.raises(MotionFormatError, match=r"out\.npy: motionscope writes motions as \.npz"):
        save_motion(m, tmp_path / "out.npy")
    with pytest.raises(MotionFormatError, match="output folder .* does not exist"):
        save_motion(m, tmp_path / "nope" / "out.npz")
    with pytest.raises(MotionFormatError, match="has no joints"):
        write_joints_npz(m, str(tmp_path / "j.npz"))
    save_motion(m, tmp_path / "ok.npz")
    umask = os.umask(0o022)
    os.umask(umask)
    assert os.stat(tmp_path / "ok.npz").st_mode & 0o777 == 0o666 & ~umask  # not mkstemp's 0600
