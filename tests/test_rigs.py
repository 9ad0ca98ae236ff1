"""BVH files of other rigs, on real takes: the Character Creator rig and CMU's own skeleton
(../shared/data/cmu_more), the user's joint map, the length unit, the added T-pose, and the
same take on both skeletons fitted to the same motion."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from motionscope.cli import main
from motionscope.engine.io import MotionFormatError, load_motion, parse_bvh, read_bvh, read_joint_map, world_positions
from motionscope.engine.io.cmu import bvh_to_motion
from motionscope.engine.skeleton import BODY_JOINTS_22, JOINT_ID, SMPLX_JOINT_NAMES


def _cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _col(motion, name):
    return motion.joint_ids.index(JOINT_ID[name])


def test_every_ccrig_take_reads_as_a_person_on_the_floor(cmu_more_dir):
    for path in sorted((cmu_more_dir / "ccrig").glob("*.bvh")):
        m = load_motion(path)
        assert m.meta["skeleton"] == "character_creator", path
        assert m.fps == 60.0 and m.meta["bvh_scale"] == 0.01, path  # centimetres, detected
        assert len(m.joint_ids) == 53 and set(BODY_JOINTS_22) - {JOINT_ID["spine2"]} <= set(m.joint_ids)
        head, pelvis = m.joints[:, _col(m, "head")], m.joints[:, _col(m, "pelvis")]
        assert (head[:, 1] > pelvis[:, 1]).mean() > 0.8, path  # the dances bend over at times
        assert 1.3 < np.median(head[:, 1]) < 2.1, path  # 03_01/03_02 walk on raised ground
        lowest = np.percentile(m.joints[..., 1].min(axis=1), 5)
        assert -0.02 < lowest < 0.25, path  # read as the format says, 51 of them stood 1 m below the floor
        thigh = np.linalg.norm(m.joints[:, _col(m, "left_knee")] - m.joints[:, _col(m, "left_hip")], axis=-1)
        assert thigh.std() < 1e-4 and 0.4 < thigh.mean() < 0.55, path


def test_cc_root_offset_is_added_only_where_the_exporter_wrote_a_displacement(cmu_more_dir):
    with_scene_root = load_motion(cmu_more_dir / "ccrig" / "02_01.bvh")  # RL_BoneRoot above the hips
    hip_root = load_motion(cmu_more_dir / "ccrig" / "02_04.bvh")  # CC_Base_Hip is the root
    assert not with_scene_root.meta["bvh_root_offset_added"] and hip_root.meta["bvh_root_offset_added"]
    bvh = read_bvh(cmu_more_dir / "ccrig" / "02_04.bvh")
    as_the_format_says = world_positions(bvh, scale=0.01)[0][
        :, [bvh.names.index(n) for n in hip_root.meta["bvh_joint_names"]]
    ]
    shift = hip_root.joints - as_the_format_says
    np.testing.assert_allclose(shift, np.broadcast_to([0.0, 1.052142, 0.0], shift.shape), atol=1e-5)


def test_cmu31_reads_like_the_cmu_folder(cmu_more_dir):
    for name, frames in (("02_01", 343), ("05_06", 885)):
        m = load_motion(cmu_more_dir / "cmu31" / f"{name}.bvh")
        assert m.meta["skeleton"] == "cmu" and m.fps == 120.0 and m.num_frames == frames
        assert m.meta["bvh_scale"] == pytest.approx(0.056444) and m.meta["bvh_units"].startswith("CMU units")
        assert len(m.joint_ids) == 23 and not m.meta["bvh_tpose_frames"]


def test_units_are_detected_from_the_skeleton_size(cmu_more_dir):
    bvh = read_bvh(cmu_more_dir / "cmu31" / "02_01.bvh")
    reference = bvh_to_motion(bvh, "cmu.bvh")
    position_columns = [
        col
        for chans, cols in zip(bvh.channels, bvh.channel_columns(), strict=True)
        for name, col in zip(chans, cols, strict=True)
        if name.endswith("position")
    ]
    for unit, metres in (("metres", 1.0), ("centimetres", 0.01), ("millimetres", 0.001)):
        values = bvh.values.copy()
        values[:, position_columns] *= 0.056444 / metres
        rewritten = dataclasses.replace(bvh, offsets=bvh.offsets * 0.056444 / metres, values=values)
        m = bvh_to_motion(rewritten, f"{unit}.bvh")
        assert m.meta["bvh_units"].startswith(unit) and m.meta["bvh_scale"] == metres
        np.testing.assert_allclose(m.joints, reference.joints, atol=1e-5)
    given = bvh_to_motion(bvh, "cmu.bvh", scale=2 * 0.056444)
    assert given.meta["bvh_units"] == "given"
    np.testing.assert_allclose(given.joints, 2 * reference.joints, rtol=1e-5, atol=1e-6)


def test_info_reports_units_and_a_dropped_tpose(capsys, cmu_more_dir):
    path = cmu_more_dir / "ccrig" / "07_03.bvh"  # frame 0: an added T-pose, the take 2 m away
    code, out, _ = _cli(capsys, "info", path)
    assert code == 0
    rows = dict(line.split(None, 1) for line in out.splitlines())
    assert rows["frames"] == "207" and rows["skeleton"] == "character_creator"
    assert rows["units"].startswith("0.01 m per unit, centimetres (detected")
    assert rows["t-pose"] == "added before the take: file frame 0, dropped (--keep-tpose keeps it)"
    code, out, _ = _cli(capsys, "info", path, "--keep-tpose", "--json")
    info = json.loads(out)
    assert info["frames"] == 208 and info["meta"]["tpose_frames"] == [0] and not info["meta"]["tpose_dropped"]


def test_leading_tpose_run_is_dropped_and_a_dance_that_starts_arms_out_is_not(cmu_more_dir):
    kept = load_motion(cmu_more_dir / "ccrig" / "03_02.bvh", keep_tpose=True)
    dropped = load_motion(cmu_more_dir / "ccrig" / "03_02.bvh")
    assert kept.meta["tpose_frames"] == list(range(25))  # arms held out while the legs walk, then a snap
    assert dropped.num_frames == kept.num_frames - 25
    np.testing.assert_array_equal(dropped.joints, kept.joints[25:])
    for name in ("05_11", "05_04", "02_01"):  # 05_11 and 05_04 open with the arms spread: no snap
        assert load_motion(cmu_more_dir / "ccrig" / f"{name}.bvh").meta["bvh_tpose_frames"] == [], name


def _written_map(motion) -> dict[str, str]:
    return {b: SMPLX_JOINT_NAMES[i] for b, i in zip(motion.meta["bvh_joint_names"], motion.joint_ids, strict=True)}


def test_joint_map_file_round_trip(capsys, tmp_path, cmu_more_dir):
    path = cmu_more_dir / "ccrig" / "05_06.bvh"
    detected = load_motion(path)
    mapping = tmp_path / "cc.json"
    mapping.write_text(json.dumps(_written_map(detected)))
    code, out, _ = _cli(capsys, "info", path, "--joint-map", mapping, "--json")
    info = json.loads(out)
    assert code == 0 and info["meta"]["skeleton"] == "joint_map"
    assert info["joints"]["ids"] == list(detected.joint_ids)
    assert info["joints"]["source_names"] == detected.meta["bvh_joint_names"]
    assert info["joints"]["extent_m"] == json.loads(_cli(capsys, "info", path, "--json")[1])["joints"]["extent_m"]
    # A map of three joints keeps exactly those.
    mapping.write_text(json.dumps({"CC_Base_Waist": "pelvis", "CC_Base_L_Thigh": "left_hip", "CC_Base_Head": "head"}))
    code, out, _ = _cli(capsys, "info", path, "--joint-map", mapping, "--json")
    assert json.loads(out)["joints"]["source_names"] == ["CC_Base_Waist", "CC_Base_L_Thigh", "CC_Base_Head"]
    # Any rig: a CMU take read through a map that calls its joints by other SMPL-X names.
    mapping.write_text(json.dumps({"Hips": "pelvis", "LeftUpLeg": "right_hip", "RightUpLeg": "left_hip"}))
    swapped = load_motion(cmu_more_dir / "cmu31" / "02_01.bvh", joint_map=read_joint_map(mapping))
    plain = load_motion(cmu_more_dir / "cmu31" / "02_01.bvh")
    np.testing.assert_array_equal(
        swapped.joints[:, _col(swapped, "left_hip")], plain.joints[:, _col(plain, "right_hip")]
    )


@pytest.mark.parametrize(
    ("content", "problem"),
    [
        ("{not json", "not valid JSON (Expecting property name enclosed in double quotes, line 1)"),
        (
            '["Hips", "pelvis"]',
            "a joint map is a JSON object from BVH joint names to SMPL-X joint names, not a JSON list",
        ),
        ("{}", "the joint map is empty"),
        ('{"Hips": 0}', "the SMPL-X joint for 'Hips' must be a name (a JSON string)"),
        ('{"Hips": "hips"}', "not SMPL-X joint names: hips (names as in engine/skeleton.py"),
        ('{"Hips": "pelvis", "LowerBack": "pelvis"}', "'Hips' and 'LowerBack' both map to pelvis"),
    ],
)
def test_bad_joint_map_is_a_clear_error(capsys, tmp_path, cmu_more_dir, content, problem):
    mapping = tmp_path / "map.json"
    mapping.write_text(content)
    for command in (
        ["info"],
        ["render", "--out", tmp_path / "x.png"],
        ["scrub-tokens", "--headless", "--screenshot", tmp_path / "s.png"],
    ):
        code, out, err = _cli(
            capsys, command[0], cmu_more_dir / "cmu31" / "02_01.bvh", *command[1:], "--joint-map", mapping
        )
        assert code == 2 and out == ""
        assert err.startswith(f"error: --joint-map {mapping}: {problem}"), err
        assert len(err.strip().splitlines()) == 1


def test_joint_map_naming_joints_the_file_lacks(capsys, tmp_path, cmu_more_dir):
    mapping = tmp_path / "map.json"
    mapping.write_text('{"Hips": "pelvis", "LeftThigh": "left_hip"}')
    bvh = cmu_more_dir / "cmu31" / "02_01.bvh"
    code, _, err = _cli(capsys, "info", bvh, "--joint-map", mapping)
    assert code == 2
    assert err.startswith(f"error: {bvh}: the joint map {mapping}: names BVH joints the file lacks: LeftThigh")
    code, _, err = _cli(capsys, "fit", bvh, "--out", tmp_path / "out", "--joint-map", mapping)
    assert code == 1 and "names BVH joints the file lacks: LeftThigh" in err  # fit reports it per input


def test_an_unknown_rig_is_told_about_joint_maps(tmp_path):
    text = (
        "HIERARCHY\nROOT Root\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n"
        " JOINT Thing\n {\n  OFFSET 0 1 0\n  CHANNELS 1 Xrotation\n  End Site\n  {\n   OFFSET 0 1 0\n  }\n }\n}\n"
        "MOTION\nFrames: 2\nFrame Time: 0.1\n0 0 0 0\n0 0 0 5\n"
    )
    with pytest.raises(MotionFormatError) as info:
        bvh_to_motion(parse_bvh("odd.bvh", text.encode()), "odd.bvh")
    assert str(info.value).endswith(
        "give a joint map (--joint-map FILE, a JSON object from BVH joint names to SMPL-X names)"
    )


def _fitted_body_joints(capsys, tmp_path, path, name, body):
    code, _, err = _cli(
        capsys, "fit", path, "--out", tmp_path / name, "--fit-bones", "--pose-prior", "1e-3", "--threads", "1"
    )
    assert code == 0, err
    fitted = load_motion(tmp_path / name / path.with_suffix(".npz").name)
    return fitted.fps, fitted.compute_joints(body)[:, :22].astype(np.float64)


def _agreement(a_fps, a, b_fps, b, max_shift=10):
    """Mean distance (m) between two fits' root-relative body joints, after taking ``a`` to
    ``b``'s frame rate, the start offset (frames) and the constant heading that match best."""
    a = a[:: int(round(a_fps / b_fps))]
    a, b = a - a[:, :1], b - b[:, :1]
    best = (np.inf, None)
    for shift in range(-max_shift, max_shift + 1):
        x, y = a[max(shift, 0) :], b[max(-shift, 0) :]
        n = min(len(x), len(y))
        x, y = x[:n], y[:n]
        h = y[..., [0, 2]].reshape(-1, 2).T @ x[..., [0, 2]].reshape(-1, 2)
        yaw = np.arctan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1])
        c, s = np.cos(yaw), np.sin(yaw)
        turned = y @ np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]).T
        per_joint = np.linalg.norm(x - turned, axis=-1).mean(axis=0)
        if per_joint.mean() < best[0]:
            best = (float(per_joint.mean()), per_joint)
    return best


@pytest.mark.parametrize(("take", "limit_m", "limit_without_feet_m"), [("02_01", 0.065, 0.06), ("05_06", 0.09, 0.075)])
def test_same_take_on_both_skeletons_fits_to_the_same_motion(
    capsys, tmp_path, cmu_more_dir, default_body, take, limit_m, limit_without_feet_m
):
    """cmu31/TAKE (CMU's skeleton, 120 fps) and ccrig/TAKE (the same capture retargeted onto a
    Character Creator rig, 60 fps), each fitted with ``fit --fit-bones --pose-prior 1e-3``: the
    SMPL-X body's 22 joints, relative to the pelvis, after matching frame rate, start (1 frame)
    and heading (about 1 degree). Measured: 02_01 5.7 cm (5.4 cm without the feet), 05_06 8.0 cm
    (6.5 cm). The feet differ most (05_06: 20-24 cm) because the retarget changed them: the
    inputs' own ankle-to-toe directions differ by a median 22 degrees (02_01) and 85 degrees
    (05_06, a dance on the toes in CMU's take, flat-footed on the CC rig), while thighs, shins
    and arms agree within 4-6 degrees."""
    a_fps, a = _fitted_body_joints(capsys, tmp_path, cmu_more_dir / "cmu31" / f"{take}.bvh", "cmu31", default_body)
    b_fps, b = _fitted_body_joints(capsys, tmp_path, cmu_more_dir / "ccrig" / f"{take}.bvh", "ccrig", default_body)
    assert (a_fps, b_fps) == (120.0, 60.0)
    mean, per_joint = _agreement(a_fps, a, b_fps, b)
    without_feet = np.delete(per_joint, [JOINT_ID["left_foot"], JOINT_ID["right_foot"]]).mean()  # ankles kept
    assert mean < limit_m, per_joint
    assert without_feet < limit_without_feet_m, per_joint
