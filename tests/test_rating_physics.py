"""Physics measures on analytic motions, the heuristic judge's decisions, and the demo defects."""

from __future__ import annotations

import numpy as np
import pytest

from motionscope.assets_procedural import degrade
from motionscope.engine.motion import Motion
from motionscope.engine.rating import physics
from motionscope.engine.stats import measures
from motionscope.engine.rating.judges.heuristic import HeuristicJudge
from rating_fixtures import standing_joints

FPS = 30.0


def test_the_report_measures_jerk_as_stats_does():
    t = np.arange(60) / FPS
    a = 12.0  # m/s^3: x = a t^3 / 6 has jerk a everywhere
    joints = np.zeros((60, 5, 3))
    joints[:, :, 0] = (a * t**3 / 6)[:, None]
    assert physics.measure(joints, FPS).mean_jerk_m_s3 == pytest.approx(a, rel=1e-6)
    joints[:, :, 0] = 2.0 * t[:, None]  # constant velocity: no jerk
    assert physics.measure(joints, FPS).mean_jerk_m_s3 == pytest.approx(0.0, abs=1e-9)
    rng = np.random.default_rng(0)
    noisy = rng.normal(size=(50, 4, 3))
    assert physics.measure(noisy, 60.0).mean_jerk_m_s3 == pytest.approx(8 * physics.measure(noisy, 30.0).mean_jerk_m_s3)


def test_a_clip_too_short_for_jerk_is_still_judged_and_says_so():
    """Three frames have no third difference: the jerk is not measured (NaN, null in JSON),
    as motionscope stats reports it, and the judge grades the rest."""
    from motionscope.engine.motion import Motion
    from motionscope.engine.rating.judges.heuristic import HeuristicJudge

    joints = np.zeros((3, 55, 3))
    joints[:, :, 1] = 0.9
    report = physics.measure(joints, FPS)
    assert np.isnan(report.mean_jerk_m_s3) and report.to_dict()["mean_jerk_m_s3"] is None
    verdict = HeuristicJudge().assess(Motion(fps=FPS, joints=joints, joint_ids=tuple(range(55))), "stand", ["stand"])
    assert verdict.details["grades"]["jerk"] == 0 and verdict.details["measures"]["mean_jerk_m_s3"] is None
    assert "mean jerk not measured (fewer than 4 frames)" in verdict.rationale


def _feet(height: float, speed: float, frames: int = 30) -> np.ndarray:
    """Only the four foot joints (ids 7, 8, 10, 11) at ``height``, moving along X at ``speed``."""
    j = np.zeros((frames, 4, 3))
    j[:, :, 1] = height
    j[:, :, 0] = (speed * np.arange(frames) / FPS)[:, None]
    return j


def test_foot_skating_thresholds():
    ids = (7, 8, 10, 11)
    assert physics.foot_skating(_feet(0.02, 1.0), FPS, ids).ratio == 1.0
    assert physics.foot_skating(_feet(0.02, 0.3), FPS, ids).ratio == 0.0  # slower than 0.5 m/s
    lifted = physics.foot_skating(_feet(0.30, 1.0), FPS, ids)
    assert lifted.ratio == 0.0 and lifted.contact_frames == 0  # not in contact
    s = physics.foot_skating(_feet(0.02, 1.0), FPS, ids)
    assert s.max_speed_m_s == pytest.approx(1.0)
    assert physics.foot_skating(_feet(0.02, 1.0), FPS, (0, 1, 2, 3)).contact_frames == 0  # no feet found


def test_penetration_and_floating():
    j = standing_joints(frames=60).astype(np.float64)
    base = physics.measure(j, FPS)
    assert base.penetration.max_depth_m == 0 and base.floating.ratio == 0
    sunk = j - np.array([0, 0.10, 0])
    p = physics.ground_penetration(sunk, FPS)
    assert p.max_depth_m == pytest.approx(0.07, abs=1e-5) and p.ratio == 1.0
    floating = j + np.array([0, 0.5, 0])
    assert physics.floating(floating, FPS).ratio == 1.0
    jump = j.copy()
    jump[20:32] += np.array([0, 0.4, 0])  # 0.4 s flight: a jump
    f = physics.floating(jump, FPS)
    assert f.ratio == 0.0 and f.longest_airborne_s == pytest.approx(0.4)


def arms_up_clip(frames: int = 90, transition_s: float = 1.0) -> Motion:
    """Stand, then raise both arms over ``transition_s`` (smoothstep) around frame 45."""
    j = standing_joints(frames=frames).copy()
    t = np.arange(frames) / FPS
    u = np.clip((t - (1.5 - transition_s / 2)) / transition_s, 0, 1)
    w = (u * u * (3 - 2 * u))[:, None]
    for joint in (18, 19, 20, 21):  # elbows and wrists rise 0.5 m
        j[:, joint, 1] += (0.5 * w[:, 0]).astype(np.float32)
    return Motion(FPS, joints=j, meta={"segments": [(0, 45, "stand"), (45, frames, "raise arms")]})


def test_discontinuity_found_at_the_cut_boundary_only():
    clip = arms_up_clip()
    (smooth,) = physics.boundary_discontinuities(clip.joints, FPS, [45])
    assert not smooth.abrupt
    cut = degrade.abrupt_cut(clip, cut_s=1.0)
    assert cut.num_frames == 60 and cut.meta["segments"] == [(0, 30, "stand"), (30, 60, "raise arms")]
    far, at_cut = physics.boundary_discontinuities(cut.joints, FPS, [10, 30])
    assert at_cut.abrupt and at_cut.peak_m_s > 1.0 and not far.abrupt
    (scan,) = physics.boundary_discontinuities(cut.joints, FPS, None)
    assert scan.abrupt and abs(scan.frame - 30) <= 1


def test_heuristic_judge_scores_defects_apart():
    judge = HeuristicJudge()
    clean = arms_up_clip()
    actions = ("stand", "raise arms")
    good = judge.assess(clean, "stand, then raise your arms", actions)
    assert good.labels == {"physical": "good", "transition": "seamless"} and good.score == 10
    assert good.not_judged == ("correct", "order") and "not judged" in good.rationale
    jit = judge.assess(degrade.jitter(clean, seed=1), "p", actions)
    assert jit.labels["physical"] == "major_issues" and jit.details["measures"]["mean_jerk_m_s3"] > 500
    slide = judge.assess(degrade.foot_sliding(clean), "p", actions)
    assert slide.labels["physical"] != "good" and slide.details["measures"]["foot_skating"]["ratio"] > 0.3
    cut = judge.assess(degrade.abrupt_cut(clean), "p", actions)
    assert cut.labels["transition"] == "abrupt" and cut.score == pytest.approx(5.0)  # not counted twice
    skip = judge.assess(degrade.abrupt_cut(clean), "p", ("raise arms",))  # a single action
    assert skip.labels == {"physical": "minor_issues"} and skip.details["grades"]["snap"] == 1
    single = judge.assess(Motion(FPS, joints=standing_joints(frames=60)), "stand", ("stand",))
    assert single.labels == {"physical": "good"} and single.score == 10
    assert jit.score < good.score and slide.score < good.score


def test_heuristic_needs_joints_or_a_body():
    params = Motion(FPS, global_orient=np.zeros((5, 3)), body_pose=np.zeros((5, 63)))
    with pytest.raises(Exception, match="needs joints or a body model"):
        HeuristicJudge().assess(params, "p", ("a",))


def test_heuristic_on_param_motion_with_default_body(default_body):
    rng = np.random.default_rng(0)
    frames = 40
    params = Motion(
        FPS, global_orient=np.zeros((frames, 3)), body_pose=np.zeros((frames, 63)), transl=np.zeros((frames, 3))
    )
    rest = params.compute_joints(default_body)
    params.transl[:, 1] -= rest[:, :, 1].min()  # stand on the floor
    a = HeuristicJudge(body_model=default_body).assess(params, "stand still", ("stand",))
    assert a.labels == {"physical": "good"}
    shaky = degrade.jitter(params, seed=int(rng.integers(1 << 30)))
    assert shaky.joints is None and shaky.meta["degradation"] == "jitter"
    b = HeuristicJudge(body_model=default_body).assess(shaky, "stand still", ("stand",))
    assert b.labels == {"physical": "major_issues"} and b.score < a.score


def test_resample_keeps_duration_and_linear_motion():
    t = np.arange(121) / 120.0
    joints = np.zeros((121, 2, 3))
    joints[:, :, 0] = (1.5 * t)[:, None]
    out = measures.resample_joints(joints, 120.0, 30.0)
    assert out.shape == (31, 2, 3)
    np.testing.assert_allclose(out[:, 0, 0], 1.5 * np.arange(31) / 30.0, atol=1e-12)
    np.testing.assert_array_equal(measures.resample_joints(joints, 30.0, 30.0), joints)


def test_real_mocap_is_physically_good_and_the_added_tpose_is_a_cut(cmu_dir):
    from motionscope.engine.io import load_motion

    judge = HeuristicJudge()
    walk = load_motion(cmu_dir / "12_01.bvh", keep_tpose=True)  # frame 0, an added T-pose: a snap into the walk
    trimmed = walk.slice(1, walk.num_frames)
    for m in (trimmed, load_motion(cmu_dir / "131_03.bvh")):
        a = judge.assess(m, "walk", ("walk",))
        assert a.labels == {"physical": "good"}, a.rationale
    snapped = judge.assess(walk, "walk", ("walk",))
    assert snapped.labels == {"physical": "minor_issues"} and snapped.details["grades"]["snap"] == 1
    assert judge.assess(walk, "p", ("a", "b")).labels["transition"] == "abrupt"  # no segments: scanned
    assert judge.assess(trimmed, "p", ("a", "b")).labels["transition"] == "seamless"
