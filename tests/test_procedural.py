"""The procedural motion library: determinism, labels, planted feet, floor contact,
continuous compositions, walking that goes somewhere, human joint limits, and the CLI."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from motionscope.assets_procedural.motions import (
    ACTION_NAMES,
    CATEGORIES,
    generate_clip,
    generate_composition,
    generate_dataset,
)
from motionscope.cli import main
from motionscope.engine.io import load_motion
from motionscope.engine.skeleton import JOINT_ID

FOOT = {"left": JOINT_ID["left_foot"], "right": JOINT_ID["right_foot"]}
ANKLE = {"left": JOINT_ID["left_ankle"], "right": JOINT_ID["right_ankle"]}
FPS = 30.0


@pytest.fixture(scope="module")
def clips(default_body):
    """One clip per action (seed 11) with its joints, made once for the module."""
    out = {}
    for action in ACTION_NAMES:
        motion = generate_clip(action, 11, body=default_body)
        out[action] = (motion, motion.compute_joints(default_body))
    return out


def test_same_seed_same_arrays_different_seed_different(default_body):
    a = generate_clip("walk", 3, body=default_body)
    b = generate_clip("walk", 3, body=default_body)
    c = generate_clip("walk", 4, body=default_body)
    for name in ("global_orient", "transl", "body_pose", "betas"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.meta == b.meta
    assert a.num_frames != c.num_frames or not np.array_equal(a.body_pose, c.body_pose)
    assert not np.array_equal(a.betas, c.betas)


def test_every_action_generates_labelled_30fps_clips(clips):
    assert len(ACTION_NAMES) >= 12
    for action, (m, joints) in clips.items():
        assert m.fps == FPS
        t = m.num_frames
        assert m.body_pose.shape == (t, 63) and m.global_orient.shape == (t, 3) and m.transl.shape == (t, 3)
        assert m.betas.shape == (10,)
        assert 1.0 < m.duration < 20.0, action
        assert m.meta["labels"] == [action] and m.meta["multi_action"] is False
        assert m.meta["category"] in CATEGORIES
        assert m.meta["segments"] == [[0, t, action]]
        assert isinstance(m.meta["prompt"], str) and len(m.meta["prompt"].split()) >= 2
        assert np.all(np.isfinite(joints))


def _horizontal_speed(points: np.ndarray) -> np.ndarray:
    return np.linalg.norm(np.diff(points[:, [0, 2]], axis=0), axis=-1) * FPS


def test_planted_feet_do_not_slide_or_sink(clips, default_body):
    """While the clip says a foot is planted, the ball of the foot (the *_foot joint, where a
    rising heel pivots) stays put (< 2 cm/s) and at its standing height."""
    checked = 0
    for action, (m, joints) in clips.items():
        if action == "cartwheel":  # hands and feet roll on sole points; checked below
            continue
        for side in ("left", "right"):
            toe_height_flat = None
            for start, end in m.meta["contacts"][f"{side}_foot"]:
                seg = joints[start:end, FOOT[side]]
                if len(seg) < 2:
                    continue
                assert _horizontal_speed(seg).max() < 0.02, (action, side, start, end)
                toe_height_flat = seg[:, 1] if toe_height_flat is None else np.r_[toe_height_flat, seg[:, 1]]
                checked += 1
            # the ball sits at the same height whenever planted (within 5 mm), and low (< 5 cm)
            assert np.ptp(toe_height_flat) < 0.005 and toe_height_flat.max() < 0.05, (action, side)
    assert checked > 30


def test_cartwheel_rolls_on_planted_hands_and_feet(clips, default_body):
    """The body turns over once, both hands take its weight, and whatever supports it does
    not slide: the lowest contact point (sole or palm), while it stays the lowest, is fixed.
    (Feet pivot on their edges as the body rolls over them, so the *foot joints* do move
    near the floor; that is a known limitation, see the module docstring of cartwheel.py.)"""
    from motionscope.assets_procedural.motions import cartwheel
    from motionscope.assets_procedural.motions.builder import ClipBuilder
    from motionscope.assets_procedural.motions.rig import Rig

    m, joints = clips["cartwheel"]
    contacts = m.meta["contacts"]
    assert contacts.get("left_hand") and contacts.get("right_hand"), "both hands touch the floor"
    assert np.any(joints[:, JOINT_ID["head"], 1] < joints[:, 0, 1] - 0.3), "upside down at some point"
    # the support points, from forward kinematics of the saved parameters
    b = ClipBuilder(Rig(default_body, m.betas), m.num_frames)
    import torch

    with torch.no_grad():
        out = default_body(
            global_orient=torch.as_tensor(m.global_orient),
            body_pose=torch.as_tensor(m.body_pose),
            transl=torch.as_tensor(m.transl),
            betas=torch.as_tensor(m.betas),
        )
    points, _ = cartwheel.contact_points(b, out.joints.double().numpy(), out.rotmats.double().numpy())
    lowest = points[..., 1].argmin(axis=1)
    assert np.abs(points[np.arange(len(lowest)), lowest, 1]).max() < 0.002, "the support is on the floor"
    # frames where one point alone carries the body (lower than every other by 5 mm)
    ordered = np.sort(points[..., 1], axis=1)
    alone = ordered[:, 1] - ordered[:, 0] > 0.005
    same = (lowest[1:] == lowest[:-1]) & alone[1:] & alone[:-1]
    assert same.sum() > 0.3 * len(same)
    k = lowest[1:][same]
    idx = np.flatnonzero(same)
    slide = np.linalg.norm(points[idx + 1, k][:, [0, 2]] - points[idx, k][:, [0, 2]], axis=-1) * FPS
    assert slide.max() < 0.02


def test_nothing_goes_through_the_floor_and_feet_touch_it(clips, default_body):
    import torch

    for action, (m, joints) in clips.items():
        assert joints[:, :22, 1].min() > -0.01, action
        # the feet are on the floor in the first frame (standing): the lowest vertex of the
        # mesh is at the floor (+-1.5 cm), so the rendered soles neither float nor sink
        with torch.no_grad():
            out = default_body(
                global_orient=torch.as_tensor(m.global_orient[:1]),
                body_pose=torch.as_tensor(m.body_pose[:1]),
                transl=torch.as_tensor(m.transl[:1]),
                betas=torch.as_tensor(m.betas),
                return_verts=True,
            )
        assert abs(float(out.vertices[0, :, 1].min())) < 0.015, action


def test_walk_advances_along_its_heading(default_body):
    for seed in range(40):
        m = generate_clip("walk", seed, body=default_body)
        if m.meta["params"][0]["path"] == "forward":
            break
    joints = m.compute_joints(default_body)
    from motionscope.engine.rotations import axis_angle_to_matrix
    import torch

    facing = axis_angle_to_matrix(torch.as_tensor(m.global_orient[0]))[:, 2].numpy()
    facing = facing[[0, 2]] / np.linalg.norm(facing[[0, 2]])
    travel = joints[-1, 0, [0, 2]] - joints[0, 0, [0, 2]]
    steps = m.meta["params"][0]["steps"]
    assert travel @ facing > 0.35 * steps, "a step is longer than 35 cm"
    assert abs(facing[0] * travel[1] - facing[1] * travel[0]) < 0.15 * np.linalg.norm(travel), (
        "a straight walk stays on its line"
    )
    speed = np.linalg.norm(np.diff(joints[:, 0, [0, 2]], axis=0), axis=-1) * FPS
    assert 0.5 < np.percentile(speed, 75) < 2.2
    # arms swing opposite to the legs: left wrist forward when the right ankle is forward
    rel = lambda j: (joints[:, j, [0, 2]] - joints[:, 0, [0, 2]]) @ facing
    corr = np.corrcoef(
        rel(JOINT_ID["left_wrist"]) - rel(JOINT_ID["right_wrist"]), rel(ANKLE["left"]) - rel(ANKLE["right"])
    )[0, 1]
    assert corr < -0.5


#: Largest plausible rotation (deg) of each joint from the rest T-pose, and for knees and
#: elbows the flexion range (no hyperextension).
LIMITS = {
    "left_hip": 145,
    "right_hip": 145,
    "spine1": 45,
    "spine2": 45,
    "spine3": 45,
    "left_knee": 150,
    "right_knee": 150,
    "left_ankle": 70,
    "right_ankle": 70,
    "neck": 60,
    "head": 60,
    "left_collar": 40,
    "right_collar": 40,
    "left_elbow": 150,
    "right_elbow": 150,
    "left_wrist": 80,
    "right_wrist": 80,
}


def test_joint_angles_stay_within_human_limits_and_are_continuous(clips):
    from motionscope.engine.skeleton import SMPLX_JOINT_NAMES

    for action, (m, _) in clips.items():
        pose = m.body_pose.reshape(-1, 21, 3)
        angle = np.degrees(np.linalg.norm(pose, axis=-1))
        for j in range(21):
            name = SMPLX_JOINT_NAMES[j + 1]
            if name in LIMITS:
                assert angle[:, j].max() <= LIMITS[name], (action, name, angle[:, j].max())
        for name in ("left_knee", "right_knee"):  # knees bend one way only (+x)
            assert pose[:, JOINT_ID[name] - 1, 0].min() > -0.15, (action, name)
        # parameters move smoothly: no axis-angle flips or IK swivel flips (jumps of several
        # radians) between frames; 1.5 rad/frame = 2600 deg/s is beyond any human joint (a
        # punch's elbow peaks near 1900 deg/s)
        assert np.abs(np.diff(m.body_pose, axis=0)).max() < 1.5, action
        _assert_root_turns_smoothly(m, action)


def _assert_root_turns_smoothly(m, what) -> None:
    """The root's rotation (not its axis-angle vector: a cartwheel's full turn must wrap once)
    changes by less than 0.5 rad per frame, and its parameters jump at most once."""
    import torch

    from motionscope.engine.rotations import axis_angle_to_matrix, geodesic_angle

    rot = axis_angle_to_matrix(torch.as_tensor(m.global_orient, dtype=torch.float64))
    assert float(geodesic_angle(rot[1:], rot[:-1]).max()) < 0.5, what
    assert int((np.abs(np.diff(m.global_orient, axis=0)).max(axis=1) > 1.5).sum()) <= 1, what


def test_composition_is_continuous_through_the_transition(default_body):
    m = generate_composition("walk", "wave", 5, body=default_body)
    assert m.meta["labels"] == ["walk", "wave"] and m.meta["multi_action"] is True
    (s0, e0, l0), (s1, e1, l1) = m.meta["segments"]
    assert (s0, l0, l1, e1) == (0, "walk", "wave", m.num_frames) and e0 == s1
    start, end = m.meta["transition"]
    assert start < s1 < end
    joints = m.compute_joints(default_body)
    step = np.linalg.norm(np.diff(joints[:, :22], axis=0), axis=-1).max(axis=1)  # (T-1,) m/frame
    around = step[start - 2 : end + 2]
    elsewhere = np.r_[step[: start - 2], step[end + 2 :]]
    assert around.max() <= 1.05 * elsewhere.max()
    # feet stay planted through the blend
    for side in ("left", "right"):
        seg = joints[start:end, FOOT[side]]
        assert _horizontal_speed(seg).max() < 0.05, side
    assert np.linalg.norm(np.diff(m.transl, axis=0), axis=-1).max() < 0.1


def test_composition_of_every_pair_kind_runs(default_body):
    for first, second in (("cartwheel", "slash"), ("run", "pick_up"), ("sit_stand", "jump")):
        m = generate_composition(first, second, 2, body=default_body)
        assert m.meta["labels"] == [first, second]
        step = np.abs(np.diff(m.body_pose, axis=0)).max()
        assert step < 1.5, (first, second)
        _assert_root_turns_smoothly(m, (first, second))
    # a cartwheel that ends facing the way the parameters' zero faces (seed found by a sweep)
    _assert_root_turns_smoothly(generate_composition("cartwheel", "squat", 1677258572, body=default_body), "wrap")


def test_dataset_mixes_singles_and_compositions(default_body):
    clips = list(generate_dataset(8, 1, actions=["walk", "wave", "squat"], multi_fraction=0.5, body=default_body))
    assert [c.meta["index"] for c in clips] == list(range(8))
    assert {c.meta["multi_action"] for c in clips} == {True, False}
    assert all(set(c.meta["labels"]) <= {"walk", "wave", "squat"} for c in clips)
    again = next(iter(generate_dataset(1, 1, actions=["walk", "wave", "squat"], multi_fraction=0.5, body=default_body)))
    np.testing.assert_array_equal(again.body_pose, clips[0].body_pose)


def _digest(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


def test_cli_writes_a_byte_reproducible_dataset(tmp_path, default_body, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["procedural", "--out", str(a), "--n", "3", "--seed", "9", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["clips"] == 3
    assert main(["procedural", "--out", str(b), "--n", "3", "--seed", "9"]) == 0
    assert _digest(a) == _digest(b)
    rows = [json.loads(line) for line in (a / "index.jsonl").read_text().splitlines()]
    assert len(rows) == 3
    for row in rows:
        motion = load_motion(a / row["file"])
        assert motion.num_frames == row["frames"] and motion.meta["prompt"] == row["prompt"]
        assert motion.meta["labels"] == row["labels"] and abs(motion.duration - row["seconds"]) < 1e-3


def test_cli_rejects_bad_arguments(tmp_path, capsys):
    assert main(["procedural", "--out", str(tmp_path / "x"), "--n", "2", "--actions", "walk,fly"]) == 2
    assert "fly" in capsys.readouterr().err
    assert main(["procedural", "--out", str(tmp_path / "x"), "--n", "0"]) == 2
    assert main(["procedural", "--out", str(tmp_path / "x"), "--multi-fraction", "1.5"]) == 2
    (tmp_path / "file").write_text("")
    assert main(["procedural", "--out", str(tmp_path / "file"), "--n", "1"]) == 2
    assert "file" in capsys.readouterr().err


def test_unknown_action_is_a_clear_error(default_body):
    with pytest.raises(ValueError, match="unknown action 'fly'"):
        generate_clip("fly", 0, body=default_body)
