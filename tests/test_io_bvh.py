"""BVH: hierarchy parsing, forward kinematics against an independent oracle, the CMU files,
and the errors for broken files."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from motionscope.engine.io import (
    CMU_SCALE,
    MotionFormatError,
    load_motion,
    parse_bvh,
    read_bvh,
    smplx_mapping,
    world_positions,
)
from motionscope.engine.skeleton import JOINT_ID

# A small skeleton with mixed channel orders and a 6-channel non-root joint.
SMALL_BVH = """HIERARCHY
ROOT Hips
{
\tOFFSET 0.5 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
\tJOINT LeftUpLeg
\t{
\t\tOFFSET 1 -1 0.5
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tJOINT LeftLeg
\t\t{
\t\t\tOFFSET 0 -4 0
\t\t\tCHANNELS 3 Xrotation Yrotation Zrotation
\t\t\tEnd Site
\t\t\t{
\t\t\t\tOFFSET 0 -4 0
\t\t\t}
\t\t}
\t}
\tJOINT Spine
\t{
\t\tOFFSET 0 2 0
\t\tCHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation
\t\tJOINT Head
\t\t{
\t\t\tOFFSET 0 3 0
\t\t\tCHANNELS 0
\t\t\tEnd Site
\t\t\t{
\t\t\t\tOFFSET 0 1 0
\t\t\t}
\t\t}
\t}
}
MOTION
Frames: 3
Frame Time: 0.0333333
"""
ORDERS = {"Hips": "ZYX", "LeftUpLeg": "ZXY", "LeftLeg": "XYZ", "Spine": "YXZ", "Head": ""}


def small_bvh_text(seed: int = 0, frames: int = 3) -> str:
    rng = np.random.default_rng(seed)
    lines = []
    for _ in range(frames):
        vals = np.concatenate(
            [
                rng.normal(size=3) * 5,
                rng.uniform(-170, 170, 3),
                rng.uniform(-170, 170, 3),
                rng.uniform(-170, 170, 3),
                rng.normal(size=3),
                rng.uniform(-170, 170, 3),
            ]
        )
        lines.append(" ".join(f"{v:.4f}" for v in vals))
    return SMALL_BVH.replace("Frames: 3", f"Frames: {frames}") + "\n".join(lines) + "\n"


def oracle_positions(text: str, scale: float) -> np.ndarray:
    """Forward kinematics frame by frame with scipy's intrinsic Euler angles (uppercase axes)."""
    bvh = parse_bvh("small.bvh", text.encode())
    out = np.zeros((bvh.num_frames, len(bvh.names), 3))
    for t in range(bvh.num_frames):
        row = list(bvh.values[t])
        world = {}
        for j, (name, parent) in enumerate(zip(bvh.names, bvh.parents, strict=False)):
            chans = bvh.channels[j]
            vals = dict(zip(chans, row[: len(chans)], strict=False))
            del row[: len(chans)]
            local_t = np.array([vals.get(f"{a}position", bvh.offsets[j][k]) for k, a in enumerate("XYZ")])
            order = ORDERS[name]
            rot = (
                Rotation.from_euler(order, [vals[f"{a}rotation"] for a in order], degrees=True).as_matrix()
                if order
                else np.eye(3)
            )
            if parent < 0:
                world[j] = (rot, local_t)
            else:
                pr, pp = world[parent]
                world[j] = (pr @ rot, pp + pr @ local_t)
            out[t, j] = world[j][1]
    return out * scale


def test_parses_the_files_own_hierarchy():
    bvh = parse_bvh("small.bvh", small_bvh_text().encode())
    assert bvh.names == ["Hips", "LeftUpLeg", "LeftLeg", "Spine", "Head"]
    assert bvh.parents.tolist() == [-1, 0, 1, 0, 3]
    assert bvh.channels[1] == ("Zrotation", "Xrotation", "Yrotation")
    assert bvh.channels[4] == ()
    assert [p for p, _ in bvh.end_sites] == [2, 4]
    assert bvh.values.shape == (3, 18)
    assert bvh.fps == 30.0  # 1 / 0.0333333 rounded


@pytest.mark.parametrize("scale", [CMU_SCALE, 0.01, 1.0])
def test_forward_kinematics_matches_scipy_oracle(scale):
    text = small_bvh_text(seed=4, frames=5)
    positions, rotations = world_positions(parse_bvh("small.bvh", text.encode()), scale=scale)
    np.testing.assert_allclose(positions, oracle_positions(text, scale), atol=1e-9)
    np.testing.assert_allclose(
        rotations @ np.swapaxes(rotations, -1, -2), np.broadcast_to(np.eye(3), rotations.shape), atol=1e-12
    )


def test_end_sites_can_be_included():
    bvh = parse_bvh("small.bvh", small_bvh_text().encode())
    positions, rot = world_positions(bvh, scale=1.0, include_end_sites=True)
    assert positions.shape == (3, 7, 3)
    expected = positions[:, 2] + np.einsum("tab,b->ta", rot[:, 2], [0, -4, 0])
    np.testing.assert_allclose(positions[:, 5], expected, atol=1e-12)


def test_small_bvh_maps_by_name(tmp_path):
    (tmp_path / "s.bvh").write_text(small_bvh_text())
    m = load_motion(tmp_path / "s.bvh")
    assert m.joint_ids == (0, 1, 3, 4, 15)
    assert m.meta["bvh_joint_names"] == ["Hips", "LeftUpLeg", "Spine", "LeftLeg", "Head"]
    assert m.meta["skeleton"] == "bvh" and m.fps == 30.0
    assert load_motion(tmp_path / "s.bvh", fps=24).fps == 24


def test_mapping_resolves_reused_names_by_priority():
    # 01_01 / 12_01 conversion: LeftShoulder is the collar, LeftArm the shoulder.
    a = dict(smplx_mapping(["Hips", "Spine", "Spine1", "Neck", "Neck1", "LeftShoulder", "LeftArm"]))
    names_a = ["Hips", "Spine", "Spine1", "Neck", "Neck1", "LeftShoulder", "LeftArm"]
    assert {k: names_a[v] for k, v in a.items()} == {
        0: "Hips",
        3: "Spine",
        9: "Spine1",
        12: "Neck1",
        13: "LeftShoulder",
        16: "LeftArm",
    }
    # 131_* conversion: LeftCollar, then LeftShoulder is the shoulder; Neck is the neck.
    names_b = ["Hips", "Chest", "Chest2", "lowerneck", "Neck", "LeftCollar", "LeftShoulder"]
    b = dict(smplx_mapping(names_b))
    assert {k: names_b[v] for k, v in b.items()} == {
        0: "Hips",
        3: "Chest",
        9: "Chest2",
        12: "Neck",
        13: "LeftCollar",
        16: "LeftShoulder",
    }
    # Mixamo: three spine joints and a prefix.
    names_c = ["mixamorig:Hips", "mixamorig:Spine", "mixamorig:Spine1", "mixamorig:Spine2"]
    c = dict(smplx_mapping(names_c))
    assert {k: names_c[v] for k, v in c.items()} == {
        0: "mixamorig:Hips",
        3: "mixamorig:Spine",
        6: "mixamorig:Spine1",
        9: "mixamorig:Spine2",
    }


# ---------------------------------------------------------------------------- broken files
def _error(tmp_path, text: str | bytes, name: str = "bad.bvh") -> str:
    path = tmp_path / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(MotionFormatError) as info:
        load_motion(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: ") and "\n" not in msg
    return msg[len(str(path)) + 2 :]


def test_broken_bvh_files_get_clear_errors(tmp_path):
    good = small_bvh_text()
    lines = good.splitlines()
    assert _error(tmp_path, "\n".join(lines[:-1]) + "\n") == "truncated BVH: MOTION section has 2 frames, expected 3"
    assert _error(tmp_path, good[:-20]).startswith("truncated BVH: frame 2 (line 40) has 16 of 18 values")
    assert _error(tmp_path, good[: good.index("MOTION")]) == "truncated BVH: no MOTION section after the hierarchy"
    assert _error(tmp_path, good[: good.index("JOINT Spine")]) == "truncated BVH: hierarchy ends inside joint Hips"
    assert _error(tmp_path, good.replace("-1 0.5", "-1 abc", 1)) == "non-numeric OFFSET value: 'abc'"
    bad_value = good.splitlines()
    bad_value[-2] = bad_value[-2].replace(bad_value[-2].split()[4], "1.2.3", 1)
    assert _error(tmp_path, "\n".join(bad_value)) == "non-numeric value '1.2.3' in frame 1 (line 39)"
    nan_value = good.splitlines()
    nan_value[-1] = nan_value[-1].replace(nan_value[-1].split()[0], "nan", 1)
    assert _error(tmp_path, "\n".join(nan_value)) == "NaN or inf in frame 2 (line 40)"
    assert _error(tmp_path, good.replace("Frames: 3", "Frames: 0")) == "BVH has 0 frames (needs at least one)"
    assert _error(tmp_path, good.replace("Frames: 3", "Frames: x")) == "non-numeric frame count 'x'"
    assert (
        _error(tmp_path, good.replace("Frame Time: 0.0333333", "Frame Time: 0"))
        == "Frame Time must be positive, got 0.0"
    )
    assert (
        _error(tmp_path, good.replace("Frame Time: 0.0333333", "Frame Time: -1"))
        == "Frame Time must be positive, got -1.0"
    )
    assert _error(tmp_path, good.replace("Frames: 3", "Frames: 2")) == "MOTION section has 3 frames, 'Frames:' says 2"
    assert (
        _error(tmp_path, good.replace("Zrotation Xrotation Yrotation", "Zrotation Xrotation Wrotation"))
        == "joint LeftUpLeg: unknown channel 'Wrotation'"
    )
    assert (
        _error(tmp_path, good.replace("CHANNELS 0", "CHANNELS 1 Xrotation"))
        == "frame 0 (line 38) has 18 values, the hierarchy declares 19 channels"
    )
    assert _error(
        tmp_path,
        good.replace("ROOT Hips", "ROOT Bone")
        .replace("LeftUpLeg", "A")
        .replace("LeftLeg", "B")
        .replace("Spine", "C")
        .replace("Head", "D"),
    ).startswith("no BVH joint name maps to an SMPL-X joint")
    assert _error(tmp_path, b"HIERARCHY\n\x00\x01garbage") == "not a BVH text file (contains NUL bytes)"
    assert _error(tmp_path, "HIERARCHY\n\u00e9t\u00e9") == "unexpected token '\u00e9t\u00e9' in hierarchy"
    assert _error(tmp_path, b"HIERARCHY\nROOT \xff\xfe").startswith("not a BVH text file (not UTF-8")
    assert _error(tmp_path, "HELLO world").startswith("not a motion file")


def test_huge_values_do_not_leak_numpy_overflow(tmp_path):
    lines = small_bvh_text().splitlines()
    lines[-1] = " ".join(["1e308"] * 18)
    assert _error(tmp_path, "\n".join(lines) + "\n") == "BVH values too large: joint positions overflow"


# ---------------------------------------------------------------------------- CMU
CMU = {"01_01": 2752, "12_01": 524, "131_01": 994, "131_03": 1102}  # frames in the file


@pytest.fixture(scope="module")
def cmu_motions(cmu_dir):
    """The CMU takes with their added T-pose kept (frame 0 of 01_01 and 12_01)."""
    return {name: load_motion(cmu_dir / f"{name}.bvh", keep_tpose=True) for name in CMU}


def _col(m, name):
    return m.joint_ids.index(JOINT_ID[name])


def test_all_cmu_files_load_with_23_smplx_joints(cmu_motions):
    for name, m in cmu_motions.items():
        assert m.num_frames == CMU[name], name
        assert m.fps == 120.0
        assert m.meta["format"] == "bvh" and m.meta["skeleton"] == "cmu"
        assert m.joint_ids == (0, 1, 2, 3, 4, 5, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 28, 43)
        assert np.isfinite(m.joints).all()


def test_cmu_conversions_use_their_own_names(cmu_motions):
    names = {k: dict(zip(m.joint_ids, m.meta["bvh_joint_names"], strict=False)) for k, m in cmu_motions.items()}
    assert names["12_01"][12] == "Neck1" and names["131_01"][12] == "Neck"
    assert names["12_01"][16] == "LeftArm" and names["131_01"][16] == "LeftShoulder"
    assert names["12_01"][13] == "LeftShoulder" and names["131_01"][13] == "LeftCollar"
    assert names["12_01"][4] == "LeftLeg" and names["131_03"][4] == "LeftKnee"


def test_cmu_added_tpose_is_found_and_dropped_unless_kept(cmu_motions, cmu_dir):
    assert cmu_motions["01_01"].meta["tpose_frames"] == [0]
    assert cmu_motions["12_01"].meta["tpose_frames"] == [0]
    assert cmu_motions["131_01"].meta["tpose_frames"] == []
    assert cmu_motions["131_03"].meta["tpose_frames"] == []
    for name in ("01_01", "12_01", "131_01"):
        kept = cmu_motions[name]
        dropped = load_motion(cmu_dir / f"{name}.bvh")
        k = len(kept.meta["tpose_frames"])
        assert dropped.meta["bvh_tpose_frames"] == kept.meta["tpose_frames"]
        assert dropped.meta["tpose_frames"] == [] and dropped.meta["tpose_dropped"] == (k > 0)
        assert dropped.num_frames == CMU[name] - k
        np.testing.assert_array_equal(dropped.joints, kept.joints[k:])


def test_cmu_bones_are_rigid_and_human_sized(cmu_motions):
    for name, m in cmu_motions.items():
        thigh = np.linalg.norm(m.joints[:, _col(m, "left_knee")] - m.joints[:, _col(m, "left_hip")], axis=-1)
        shin = np.linalg.norm(m.joints[:, _col(m, "left_ankle")] - m.joints[:, _col(m, "left_knee")], axis=-1)
        shoulders = np.linalg.norm(
            m.joints[:, _col(m, "left_shoulder")] - m.joints[:, _col(m, "right_shoulder")], axis=-1
        )
        assert thigh.std() < 1e-5 and shin.std() < 1e-5, name  # forward kinematics keeps bones rigid
        assert 0.3 < thigh.mean() < 0.5 and 0.3 < shin.mean() < 0.5, name
        assert 0.25 < shoulders.mean() < 0.45, name


def test_cmu_is_y_up_on_a_floor_at_zero(cmu_motions):
    for name, m in cmu_motions.items():
        j = m.joints[1:]
        head, pelvis = j[:, _col(m, "head")], j[:, _col(m, "pelvis")]
        ankles = j[:, [_col(m, "left_ankle"), _col(m, "right_ankle")]].mean(1)
        upright = (head[:, 1] > pelvis[:, 1]) & (pelvis[:, 1] > ankles[:, 1])
        assert upright.mean() > 0.95, name
        assert 1.1 < np.median(head[:, 1]) < 1.8, name
        lowest = j[..., 1].min(axis=1)  # per frame
        assert -0.01 < np.percentile(lowest, 5) < 0.09, name  # toes 3-6 cm above y = 0


def test_cmu_character_faces_plus_z_with_left_at_plus_x(cmu_motions):
    m = cmu_motions["12_01"]
    rest = m.joints[0]  # the added T-pose: zero rotations, the rest orientation
    left_right = rest[_col(m, "left_hip")] - rest[_col(m, "right_hip")]
    assert left_right[0] > 0.1
    facing = np.cross(left_right, [0, 1, 0])  # SMPL-X: +X (left) x +Y (up) = +Z (forward)
    assert facing[2] / np.linalg.norm(facing) > 0.95
    # And in the walk the person moves the way it faces.
    j = m.joints[1:]
    lr = j[:, _col(m, "left_hip")] - j[:, _col(m, "right_hip")]
    face = np.cross(lr, [0, 1, 0])
    face /= np.linalg.norm(face, axis=1, keepdims=True)
    velocity = np.gradient(j[:, _col(m, "pelvis")], axis=0)
    velocity[:, 1] = 0
    speed = np.linalg.norm(velocity, axis=1)
    moving = speed > 0.5 / m.fps
    cos = (face[moving] * velocity[moving]).sum(1) / speed[moving]
    assert cos.mean() > 0.8


def test_truncated_cmu_file_message(cmu_dir, tmp_path):
    lines = (cmu_dir / "12_01.bvh").read_bytes().split(b"\n")
    motion_at = next(i for i, line in enumerate(lines) if line.strip() == b"MOTION")
    cut = tmp_path / "12_01_cut.bvh"
    cut.write_bytes(b"\n".join(lines[: motion_at + 3 + 120]) + b"\n")
    with pytest.raises(MotionFormatError) as info:
        load_motion(cut)
    assert str(info.value) == f"{cut}: truncated BVH: MOTION section has 120 frames, expected 524"


def test_read_bvh_exposes_the_full_skeleton(cmu_dir):
    bvh = read_bvh(cmu_dir / "131_01.bvh")
    assert len(bvh.names) == 31 and bvh.names[0] == "Hips" and "lowerneck" in bvh.names
    assert bvh.channels[bvh.names.index("LeftShoulder")] == ("Zrotation", "Xrotation", "Yrotation")
