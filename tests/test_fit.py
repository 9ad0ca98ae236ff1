"""Joints -> SMPL-X fitting: loss terms by hand, initialisations, default-recipe accuracy
(clean, missing, 22-joint, noisy, other shape), the Jacobian against autograd, histories."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from motionscope.engine.fitting import FitHistory, FitInputError, fit_joints, get_recipe, load_history, paper_objective
from motionscope.engine.fitting.gauss_newton import LevenbergMarquardt, PoseState
from motionscope.engine.fitting.history import choose_stride, num_records, record_bytes
from motionscope.engine.fitting.init import analytic_init, kabsch_root_init
from motionscope.engine.fitting.losses import angular_velocity, joint_mse, paper_loss
from motionscope.engine.stats import mean_jerk
from motionscope.engine.fitting.targets import lowpass, prepare_targets
from motionscope.engine.rotations import axis_angle_to_matrix, geodesic_angle
from motionscope.engine.skeleton import BODY_JOINTS_22, FIT_JOINTS_28


def smooth_motion(
    body, frames: int, fps: float, seed: int = 0, amplitude: float = 0.5, betas=None
) -> tuple[dict, np.ndarray]:
    """Smooth random, anatomically plausible SMPL-X parameters and the body's 55 joints.

    Every body-pose angle is a sinusoid of up to ``amplitude`` rad (0.17-1 Hz), except knees
    and elbows, which only flex about their hinge axis, in their own direction, by 0-1.7 rad
    (real motion does not bend knees backwards); the root walks and sways.
    """
    g = torch.Generator().manual_seed(seed)
    t = torch.arange(frames, dtype=torch.float32)[:, None] / fps
    freq = 0.5 + 2.5 * torch.rand(1, 63, generator=g)
    phase = 6 * torch.rand(1, 63, generator=g)
    body_pose = amplitude * torch.sin(2 * math.pi * freq * t / 3 + phase)
    flex = 0.85 * (1 - torch.cos(2 * math.pi * freq * t / 3 + phase))  # (T, 63) in [0, 1.7]
    for joint, axis, sign in ((4, 0, 1.0), (5, 0, 1.0), (18, 1, -1.0), (19, 1, 1.0)):
        col = 3 * (joint - 1)
        body_pose[:, col : col + 3] = 0.0
        body_pose[:, col + axis] = sign * flex[:, col + axis]
    global_orient = torch.cat([0.2 * torch.sin(t), 0.8 * torch.sin(0.5 * t), 0.1 * torch.cos(t)], 1)
    transl = torch.cat([0.4 * t, 0.9 + 0.05 * torch.sin(3 * t), 0.2 * torch.sin(t)], 1)
    params = {"global_orient": global_orient, "body_pose": body_pose, "transl": transl}
    with torch.no_grad():
        joints = body(
            betas=None if betas is None else torch.as_tensor(betas, dtype=torch.float32), **params
        ).joints.numpy()
    return params, joints


def fit_error_mm(result, truth: np.ndarray, ids) -> float:
    """Mean error (mm) of the fitted joints against noise-free truth (T, 55, 3) over ``ids``."""
    ids = list(ids)
    return float(np.linalg.norm(result.joints[:, ids] - truth[:, ids], axis=-1).mean() * 1e3)


# ---------------------------------------------------------------------- paper loss by hand
def test_paper_loss_terms_match_a_hand_computation():
    # Two frames, two fitting joints, one observed coordinate error pattern.
    pred = torch.tensor([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], [[0.0, 0.1, 0.0], [1.0, 0.0, 0.2]]])
    target = torch.zeros(2, 2, 3)
    target[:, 1, 0] = 1.0
    mask = torch.tensor([[True, True], [True, False]])  # frame 1, joint 1 is missing
    # Observed squared errors: frame 0: 0, 0; frame 1 joint 0: 0.1^2 -> sum 0.01 over 9 coords.
    assert float(joint_mse(pred, target, mask)) == pytest.approx(0.01 / 9)
    # Rotations about z by 0, 0.1, 0.3 rad (joint 0) and constant (joint 1), at 10 fps:
    # relative angles 0.1 and 0.2 -> speeds 1 and 2 rad/s for joint 0, 0 for joint 1 -> mean 0.75.
    angles = torch.tensor([0.0, 0.1, 0.3])
    rv = torch.zeros(3, 2, 3)
    rv[:, 0, 2] = angles
    rv[:, 1] = torch.tensor([0.3, -0.2, 0.5])
    rot = axis_angle_to_matrix(rv)
    assert float(angular_velocity(rot, fps=10)) == pytest.approx(0.75, abs=1e-5)
    terms = paper_loss(pred, target, mask, rot[:2], fps=10, angvel_weight=0.03)
    assert float(terms["angular_velocity"]) == pytest.approx(0.5, abs=1e-5)  # only the 1 rad/s pair
    assert float(terms["total"]) == pytest.approx(0.01 / 9 + 0.03 * 0.5, abs=1e-7)


def test_paper_recipe_constants_are_the_appendix_ones_and_overridable():
    paper = get_recipe("paper")
    assert (paper.lr, paper.iterations, paper.angvel_weight) == (1e-3, 300, 0.03)
    assert paper.kabsch_joints == (0, 1, 2) and paper.fit_joint_ids == FIT_JOINTS_28
    assert get_recipe("paper", iterations=5).iterations == 5
    with pytest.raises(ValueError, match="no setting"):
        get_recipe("default", learning_rate=1.0)


def test_paper_recipe_moves_a_zero_initialised_pose_and_lowers_its_loss(default_body):
    _, joints = smooth_motion(default_body, 8, 30, seed=3)
    result = fit_joints(joints, range(55), 30, default_body, recipe="paper", iterations=20, history=True)
    losses = [d["total"] for d in result.history.losses]
    assert losses[-1] < losses[0]
    assert np.abs(result.body_pose).max() > 1e-3  # the exp map's gradient at zero is not zero
    assert result.iterations == 20 and result.recipe == "paper"
    # The paper's objective evaluated afresh on the result is the loss the optimiser ended at.
    again = paper_objective(result, joints, range(55), default_body)
    assert again["total"] == pytest.approx(result.losses["total"], rel=1e-4)


# ---------------------------------------------------------------------- initialisation
def test_kabsch_init_recovers_a_known_rigid_transform(default_body):
    rot = torch.tensor([[0.3, -1.2, 0.4], [2.5, 0.1, -0.3]])
    transl = torch.tensor([[0.5, 0.2, -1.0], [-2.0, 1.1, 3.0]])
    with torch.no_grad():
        joints = default_body(global_orient=rot, body_pose=torch.zeros(2, 63), transl=transl).joints
    targets = prepare_targets(joints.numpy(), range(55))
    got_rot, got_transl = kabsch_root_init(targets, default_body.rest_joints()[0])
    assert float(geodesic_angle(got_rot, axis_angle_to_matrix(rot)).max()) < 1e-4
    torch.testing.assert_close(got_transl, transl, atol=1e-5, rtol=0)


def test_analytic_init_puts_every_joint_on_its_target(default_body):
    _, joints = smooth_motion(default_body, 20, 30, seed=1, amplitude=0.8)
    targets = prepare_targets(joints, range(55))
    rest = default_body.rest_joints()[0]
    local, transl = analytic_init(targets, rest)
    full = torch.eye(3).repeat(20, 55, 1, 1)
    full[:, :22] = local
    pred = default_body.joints_from_rotmats(full, transl).joints[:, list(FIT_JOINTS_28)]
    assert float((pred - targets.joints).norm(dim=-1).max()) < 1e-4  # same body: exact


def test_analytic_init_keeps_an_unobserved_joint_between_observed_ones_at_rest(default_body):
    # CMU has no spine2, and its spine is shorter than the body's: the parent aims the rest
    # chain through spine2 at spine3; spine2 must not swing back (a folded spine).
    _, joints = smooth_motion(default_body, 10, 30, seed=3, amplitude=0.3)
    ids = [j for j in range(22) if j != 6]
    short = joints[:, ids].copy()
    col = {j: i for i, j in enumerate(ids)}
    pelvis = short[:, col[0] : col[0] + 1]
    torso = [col[j] for j in (9, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21)]
    short[:, torso] = pelvis + 0.62 * (short[:, torso] - pelvis)  # a 38 % shorter torso
    local, _ = analytic_init(prepare_targets(short, ids), default_body.rest_joints()[0])
    spine2 = local[:, 6]  # POSED_JOINTS are 0..21
    assert float(geodesic_angle(spine2, torch.eye(3).expand_as(spine2)).max()) < 1e-6


# ---------------------------------------------------------------------- the Jacobian
def per_frame_jacobian(residuals, t: int) -> torch.Tensor:
    """(t, R, 69): each frame's residuals against its own 69 pose-step parameters, by autograd
    at a zero step (frames do not depend on each other's steps)."""
    jac = torch.autograd.functional.jacobian(residuals, torch.zeros(t, 69, dtype=torch.float64))
    return torch.stack([jac[i, :, :, i].reshape(-1, 69) for i in range(t)])


def test_normal_equations_match_the_autograd_jacobian(default_body):
    body = default_body.double()
    try:
        t = 3
        rot = axis_angle_to_matrix(0.6 * torch.randn(t, 22, 3, generator=torch.Generator().manual_seed(0)).double())
        transl = torch.randn(t, 3, dtype=torch.float64)
        y = np.random.default_rng(0).normal(size=(t, 55, 3))
        y[1, 5] = np.nan
        targets = prepare_targets(y, range(55), dtype=torch.float64)
        state = PoseState(body, rot, transl, None)
        solver = LevenbergMarquardt(targets, 30, 0.0, 0.0, 1.0)
        r, _ = solver.residuals(state)
        hess, grad = solver.normal_equations(state, r)

        def residuals(delta):
            probe = PoseState(body, rot.clone(), transl.clone(), None)
            solver.apply(probe, delta)
            return solver.residuals(probe)[0]

        jac = per_frame_jacobian(residuals, t)
        torch.testing.assert_close(hess, jac.mT @ jac, atol=1e-9, rtol=1e-9)
        torch.testing.assert_close(grad, (jac.mT @ r.reshape(t, -1, 1)).squeeze(-1), atol=1e-9, rtol=1e-9)
    finally:
        default_body.float()


def test_pose_prior_normal_equations_match_the_autograd_jacobian(default_body):
    # The prior's Gauss-Newton blocks (w I, w G_parent log R) against autograd at small
    # angles, where the log's Jacobian is the identity the solver assumes.
    body = default_body.double()
    try:
        t, w = 2, 0.37
        g = torch.Generator().manual_seed(1)
        rot = axis_angle_to_matrix(1e-4 * torch.randn(t, 22, 3, generator=g).double())
        transl = torch.zeros(t, 3, dtype=torch.float64)
        targets = prepare_targets(np.zeros((t, 55, 3)), range(55), dtype=torch.float64)
        state = PoseState(body, rot, transl, None)
        with_prior = LevenbergMarquardt(targets, 30, 0.0, 0.0, 1.0, pose_prior=w)
        without = LevenbergMarquardt(targets, 30, 0.0, 0.0, 1.0)
        r, e = without.residuals(state)
        hess0, grad0 = without.normal_equations(state, r)

        def prior_residuals(delta):
            probe = PoseState(body, rot.clone(), transl.clone(), None)
            with_prior.apply(probe, delta)
            return (w**0.5) * with_prior.prior_residuals(probe)

        jac = per_frame_jacobian(prior_residuals, t)
        res = prior_residuals(torch.zeros(t, 69, dtype=torch.float64)).reshape(t, -1, 1)
        # step() = -(H + prior) ^-1 (g + prior); recover the prior's part from two solves.
        delta = with_prior.step(state, r, e)
        expected = -torch.linalg.solve(
            hess0 + jac.mT @ jac + LevenbergMarquardt.DAMPING_FLOOR * torch.eye(69),
            (grad0 + (jac.mT @ res).squeeze(-1)).unsqueeze(-1),
        ).squeeze(-1)
        torch.testing.assert_close(delta, expected, atol=1e-6, rtol=1e-4)
        costs = with_prior.frame_costs(r, e, state)
        torch.testing.assert_close(costs - without.frame_costs(r, e), (res**2).sum((1, 2)))
    finally:
        default_body.float()


def test_pose_prior_keeps_a_cmu_spine_straight(default_body, cmu_dir):
    from motionscope.engine.io import load_motion

    m = load_motion(cmu_dir / "12_01.bvh", keep_tpose=True)  # the input the 0.4 rad bound was set on
    spine = [2, 5, 8]  # body_pose slots of spine1, spine2, spine3
    plain = fit_joints(m.joints, m.joint_ids, m.fps, default_body)
    fitted = fit_joints(m.joints, m.joint_ids, m.fps, default_body, fit_shape=True, pose_prior=1e-3)
    angle = lambda res: np.linalg.norm(res.body_pose.reshape(-1, 21, 3)[:, spine], axis=-1).mean()
    assert angle(fitted) < 0.4 < angle(plain)  # radians: upright, where the plain fit bends
    assert fitted.mpjpe < plain.mpjpe  # the shape absorbs the proportions instead
    assert fitted.losses["pose_prior"] > 0 and fitted.report()["settings"]["pose_prior"] == 1e-3


# ---------------------------------------------------------------------- default recipe
def test_default_recipe_is_accurate_and_smooth_on_clean_joints(default_body):
    _, joints = smooth_motion(default_body, 90, 30, seed=0)
    result = fit_joints(joints, range(55), 30, default_body)
    assert result.mpjpe * 1e3 < 5.0
    assert fit_error_mm(result, joints, FIT_JOINTS_28) < 5.0
    target_jerk = mean_jerk(joints[:, list(FIT_JOINTS_28)], 30)
    assert mean_jerk(result.joints[:, list(FIT_JOINTS_28)], 30) < 1.5 * target_jerk
    report = result.report()
    assert report["frames"] == 90 and len(report["per_joint_error_mm"]) == 28
    motion = result.to_motion()
    np.testing.assert_allclose(
        motion.compute_joints(default_body)[:, list(FIT_JOINTS_28)], joints[:, list(FIT_JOINTS_28)], atol=5e-3
    )


def test_default_recipe_fits_humanml3d_22_joints(default_body):
    _, joints = smooth_motion(default_body, 60, 20, seed=2)
    result = fit_joints(joints[:, :22], BODY_JOINTS_22, 20, default_body)
    assert result.fit_joint_ids == BODY_JOINTS_22
    assert fit_error_mm(result, joints, BODY_JOINTS_22) < 5.0


def test_default_recipe_masks_missing_joints(default_body):
    _, joints = smooth_motion(default_body, 60, 30, seed=4)
    holed = joints.copy()
    rng = np.random.default_rng(0)
    holed[rng.random(holed.shape[:2]) < 0.15] = np.nan
    holed[10:16, 20] = np.nan  # the left wrist gone for 6 frames (0.2 s)
    result = fit_joints(holed, range(55), 30, default_body)
    assert np.isfinite(result.body_pose).all()
    assert fit_error_mm(result, joints, FIT_JOINTS_28) < 5.0
    # The hidden wrist is placed from its neighbours (index/ring bases): within a few cm.
    assert np.linalg.norm(result.joints[10:16, 20] - joints[10:16, 20], axis=-1).mean() < 0.05


def test_default_recipe_reduces_noise(default_body):
    _, joints = smooth_motion(default_body, 90, 30, seed=5)
    noise = np.random.default_rng(1).normal(0, 0.01, joints.shape)
    result = fit_joints(joints + noise, range(55), 30, default_body)
    ids = list(FIT_JOINTS_28)
    noise_mm = float(np.linalg.norm(noise[:, ids], axis=-1).mean() * 1e3)
    assert fit_error_mm(result, joints, ids) < 0.75 * noise_mm
    assert mean_jerk(result.joints[:, ids], 30) < mean_jerk((joints + noise)[:, ids], 30)


def test_lowpass_passes_slow_motion_and_removes_fast_jitter_without_lag():
    fps, t = 30.0, np.arange(300) / 30.0
    slow, fast = np.sin(2 * np.pi * 1.0 * t), np.sin(2 * np.pi * 12.0 * t)
    out = lowpass(np.stack([slow, fast], axis=1), fps, 6.0)
    middle = slice(30, -30)  # away from the padded ends
    np.testing.assert_allclose(out[middle, 0], slow[middle], atol=0.02)  # 1 Hz: kept, in phase
    assert np.abs(out[middle, 1]).max() < 0.05  # 12 Hz: mostly gone
    assert lowpass(np.ones((2, 3)), fps, 6.0).shape == (2, 3)  # too short to pad: still filtered
    with pytest.raises(FitInputError, match="half the frame rate"):
        lowpass(slow, fps, 15.0)


def test_lowpass_brings_a_noisy_fit_closer_to_the_truth(default_body):
    _, joints = smooth_motion(default_body, 120, 60, seed=5)  # 2 s at a mocap rate
    rng = np.random.default_rng(1)
    noisy = joints + rng.normal(0, 0.01, joints.shape)
    noisy[rng.random(noisy.shape[:2]) < 0.1] = np.nan  # gaps are filtered through, stay missing
    ids = list(FIT_JOINTS_28)
    plain = fit_joints(noisy, range(55), 60, default_body)
    filtered = fit_joints(noisy, range(55), 60, default_body, lowpass_hz=6)
    # measured: 9.8 -> 5.4 mm to the truth, jerk 8150 -> 930 m/s^3 (the truth's is 140)
    assert fit_error_mm(filtered, joints, ids) < 0.7 * fit_error_mm(plain, joints, ids)
    assert mean_jerk(filtered.joints[:, ids], 60) < 0.25 * mean_jerk(plain.joints[:, ids], 60)
    report = filtered.report()
    # the fit's own error is to what it saw; the error to the joints as given keeps the noise
    assert report["lowpass_hz"] == 6.0 and report["input_mpjpe_mm"] > 2 * report["mpjpe_mm"]
    assert plain.report()["lowpass_hz"] is None and "input_mpjpe_mm" not in plain.report()
    targets = prepare_targets(noisy, range(55), lowpass_hz=6, fps=60)
    assert not targets.mask.all() and (targets.joints[~targets.mask] == 0).all()


def test_fit_shape_recovers_body_proportions(default_body):
    betas = np.zeros(10, np.float32)
    betas[:4] = [1.5, -1.0, 1.0, 0.5]  # height, leg length, arm length, shoulder width
    _, joints = smooth_motion(default_body, 40, 30, seed=6, betas=betas)
    plain = fit_joints(joints, range(55), 30, default_body)
    shaped = fit_joints(joints, range(55), 30, default_body, fit_shape=True)
    assert shaped.mpjpe < 0.5 * plain.mpjpe and shaped.mpjpe * 1e3 < 5.0
    np.testing.assert_allclose(shaped.betas[:4], betas[:4], atol=0.25)


#: A skeleton of other proportions: the torso 35 % shorter, forearms 15 % longer, shins 10 % shorter.
OTHER_PROPORTIONS = {3: -0.35, 6: -0.35, 9: -0.35, 12: -0.35, 18: 0.15, 19: 0.15, 4: -0.1, 5: -0.1}


def other_proportions(body, params: dict) -> tuple[np.ndarray, torch.Tensor]:
    """The joints of ``params``' poses on a skeleton of ``OTHER_PROPORTIONS``. Returns
    (joints (T, 55, 3), the length changes (55,) metres)."""
    from motionscope.engine.fitting.shape import length_changes, rest_offsets

    rest = body.rest_joints()[0]
    changes = length_changes(rest, OTHER_PROPORTIONS)
    as_t = lambda a: torch.as_tensor(a, dtype=torch.float32)
    out = body.joints_from_rotmats(
        body.full_pose_matrices(as_t(params["global_orient"]), as_t(params["body_pose"])),
        as_t(params["transl"]),
        rest_offsets=rest_offsets(rest, changes),
    )
    return out.joints.numpy(), changes


def test_fit_bones_recovers_the_pose_of_a_skeleton_with_other_proportions(default_body):
    params, joints = smooth_motion(default_body, 90, 30, seed=3)
    other, changes = other_proportions(default_body, params)
    plain = fit_joints(other, range(55), 30, default_body, pose_prior=1e-3)
    bones = fit_joints(other, range(55), 30, default_body, fit_bones=True)
    np.testing.assert_allclose(bones.bone_length_changes, changes.numpy(), atol=0.005)  # within 5 mm
    assert bones.mpjpe * 1e3 < 1.0 and bones.body_mpjpe > 0.02

    # The point: the parameters, on the body's own skeleton, give the true pose's joints
    # (measured 0.2 mm root-relative; a fit on the body's own bones is 72 mm off).
    def pose_error_mm(result):
        own = result.joints[:, BODY_JOINTS_22] - result.joints[:, :1]
        true = joints[:, BODY_JOINTS_22] - joints[:, :1]
        return float(np.linalg.norm(own - true, axis=-1).mean() * 1e3)

    assert pose_error_mm(bones) < 2.0 and pose_error_mm(plain) > 30.0
    report = bones.report()
    assert report["fit_bones"] is True and report["bone_length_change_cm"]["pelvis-spine1"] < -3.0
    assert report["body_mpjpe_mm"] > report["mpjpe_mm"]
    with pytest.raises(ValueError, match="only the default recipe"):
        fit_joints(other[:5], range(55), 30, default_body, recipe="paper", fit_bones=True, iterations=1)


def test_no_bone_shrinks_to_nothing(default_body):
    from motionscope.engine.fitting.shape import MIN_LENGTH_FRACTION, bone_directions

    params, _ = smooth_motion(default_body, 20, 30, seed=1)
    other, _ = other_proportions(default_body, params)
    other[:, 18:20] = other[:, 16:18]  # elbows on the shoulders: the upper arms' length is 0
    result = fit_joints(other, range(55), 30, default_body, fit_bones=True)
    _, length = bone_directions(default_body.rest_joints()[0])
    floor = -(1 - MIN_LENGTH_FRACTION) * length[18:20].numpy()
    np.testing.assert_allclose(result.bone_length_changes[18:20], floor, atol=1e-5)  # held at the floor
    assert np.isfinite(result.body_pose).all()


def test_bad_targets_are_refused_with_a_reason(default_body):
    joints = np.zeros((5, 55, 3))
    with pytest.raises(FitInputError, match="shape"):
        fit_joints(joints[0], range(55), 30, default_body)
    no_pelvis = joints.copy()
    no_pelvis[:, 0] = np.nan
    with pytest.raises(FitInputError, match="pelvis"):
        fit_joints(no_pelvis, range(55), 30, default_body)
    with pytest.raises(ValueError, match="fps"):
        fit_joints(joints, range(55), 0, default_body)


# ---------------------------------------------------------------------- histories
def test_history_stride_keeps_memory_bounded():
    per = record_bytes(600, 28)
    assert per == 600 * 28 * 16
    stride = choose_stride(300, 600, 28)
    assert stride == 5 and num_records(300, stride) * per <= 16 * 1024 * 1024
    assert choose_stride(10, 600, 28) == 1
    assert choose_stride(300, 10**6, 28) == 300  # huge sequence: first and last only


def test_history_round_trip_and_budget(default_body, tmp_path):
    _, joints = smooth_motion(default_body, 12, 30, seed=7)
    history = FitHistory(
        12, FIT_JOINTS_28, max_iterations=30, fps=30, recipe="paper", max_bytes=4 * record_bytes(12, 28)
    )
    result = fit_joints(joints, range(55), 30, default_body, recipe="paper", iterations=30, history=history)
    assert history.nbytes <= 4 * record_bytes(12, 28)
    assert history.iterations[0] == 0 and history.iterations[-1] == 30
    path = tmp_path / "clip.history.npz"
    result.history.save(path)
    data = load_history(path)
    assert data["joints"].shape == (len(history.iterations), 12, 28, 3)
    assert list(data["iterations"]) == history.iterations
    assert list(data["loss_names"]) == ["total", "joint_mse", "angular_velocity"]
    np.testing.assert_allclose(data["joints"][-1], result.joints[:, list(FIT_JOINTS_28)], atol=1e-6)
    np.testing.assert_allclose(data["target"], joints[:, list(FIT_JOINTS_28)], atol=1e-6)
    assert np.nanmean(data["error"][-1]) == pytest.approx(result.mpjpe, rel=1e-4)


def test_load_history_refuses_other_files(tmp_path):
    other = tmp_path / "x.npz"
    np.savez(other, a=np.zeros(3))
    with pytest.raises(ValueError, match="not a motionscope fit history"):
        load_history(other)


def test_batched_sequences_fit_like_single_ones(default_body):
    from motionscope.engine.fitting import fit_joints_batch

    _, a = smooth_motion(default_body, 30, 30, seed=8)
    _, b = smooth_motion(default_body, 20, 30, seed=9)
    _, c = smooth_motion(default_body, 25, 20, seed=10)
    inputs = [(a, tuple(range(55)), 30), (b, tuple(range(55)), 30), (c[:, :22], BODY_JOINTS_22, 20)]
    batch = fit_joints_batch(inputs, default_body)
    assert [r.joints.shape[0] for r in batch] == [30, 20, 25]
    assert batch[2].fit_joint_ids == BODY_JOINTS_22 and batch[2].fps == 20
    for result, (joints, ids, fps), truth in zip(batch, inputs, (a, b, c), strict=True):
        single = fit_joints(joints, ids, fps, default_body)
        assert abs(result.mpjpe - single.mpjpe) < 1e-3
        assert fit_error_mm(result, truth, result.fit_joint_ids) < 5.0


def test_default_recipe_on_a_procedural_clip(default_body):
    from motionscope.assets_procedural.motions import generate_clip

    motion = generate_clip("kick", seed=0, body=default_body, betas=np.zeros(10, np.float32))
    joints = motion.with_joints(default_body).joints
    result = fit_joints(joints, range(55), motion.fps, default_body)
    ids = list(FIT_JOINTS_28)
    assert result.mpjpe * 1e3 < 5.0 and fit_error_mm(result, joints, ids) < 5.0
    assert mean_jerk(result.joints[:, ids], motion.fps) < 1.2 * mean_jerk(joints[:, ids], motion.fps)
    # A clip made for another body shape: --fit-shape brings the error back down.
    other = generate_clip("kick", seed=1, body=default_body)
    joints = other.with_joints(default_body).joints
    plain = fit_joints(joints, range(55), other.fps, default_body)
    shaped = fit_joints(joints, range(55), other.fps, default_body, fit_shape=True)
    assert shaped.mpjpe < plain.mpjpe and shaped.mpjpe * 1e3 < 5.0
