"""Fitting benchmark: the default recipe against the paper's (A.1) on the same inputs, in one run.

    .venv/bin/python benchmarks/bench_fit.py [--quick] [--threads N] [--no-cmu]

Inputs: procedural clips (``motionscope.assets_procedural.motions``) made by the default body
(noise-free, so the truth is known), including a 600-frame one, and variants of it with
HumanML3D's 22 joints, Gaussian noise (1 cm per coordinate; once as given, once low-passed at
6 Hz as ``motionscope fit --lowpass 6`` does) and 15 % of the joints missing;
a clip made for another body shape (fitted with --fit-shape); the walk's poses on a skeleton
with other bone lengths (truth: the walk on the body's own skeleton), fitted with --fit-shape
and the pose prior, and with --fit-bones; then the CMU BVH clips (another skeleton, after the
BVH -> SMPL-X joint mapping), the paper recipe with --fit-shape against the default recipe
with --fit-shape and the pose prior (1e-3), and with what ``motionscope fit`` suggests for BVH,
--fit-bones and the pose prior. With --fit-bones, "mean mm" is the fitted skeleton's error and
"22-body mm" that of the body's own skeleton posed by the parameters.

Columns: frames, seconds, frames/s, mean error over the fitting joints against the target
the fit saw (mm; the low-passed row's is filtered), error on the 22 body joints (against the noise-free truth where there is one, mm),
mean jerk of the recovered joints and of the target (m/s^3, over the fitting joints), and
for each input the paper/default time ratio; the same in process CPU seconds, which with
``--threads 1`` approximate wall time on an idle machine when other jobs share the CPUs; and
the mean rotation of spine1-3 (rad), which shows a spine folded to fit a shorter torso.
Timings depend on the load of the machine: compare the two recipes only within one run.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

from motionscope.defaults import load_body_model
from motionscope.engine.fitting import fit_joints
from motionscope.engine.stats import mean_jerk
from motionscope.engine.skeleton import BODY_JOINTS_22

CMU_DIR = Path(__file__).resolve().parents[2] / "shared" / "data" / "cmu"


def resample(motion, frames: int):
    """The same motion at ``frames`` frames (a higher frame rate): rotations slerped, root
    translation interpolated linearly, so the joints are still made by the body model."""
    import roma

    from motionscope.engine.motion import Motion

    t_old = np.arange(motion.num_frames)
    t_new = np.linspace(0, motion.num_frames - 1, frames)
    i0 = np.minimum(np.floor(t_new).astype(int), motion.num_frames - 2)
    u = torch.as_tensor(t_new - i0, dtype=torch.float32)
    rotvec = torch.as_tensor(np.concatenate([motion.global_orient, motion.body_pose], 1)).reshape(-1, 22, 3)
    quat = roma.rotvec_to_unitquat(rotvec)
    q = _slerp(quat[i0], quat[i0 + 1], u[:, None])
    rv = roma.unitquat_to_rotvec(q).reshape(frames, 66).numpy()
    transl = np.stack([np.interp(t_new, t_old, motion.transl[:, c]) for c in range(3)], 1)
    return Motion(
        fps=motion.fps * (frames - 1) / (motion.num_frames - 1),
        global_orient=rv[:, :3],
        body_pose=rv[:, 3:],
        transl=transl,
        betas=motion.betas,
        meta=dict(motion.meta),
    )


def _slerp(q0: torch.Tensor, q1: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """Shortest-path slerp of (T, J, 4) unit quaternions by u (T, 1)."""
    dot = (q0 * q1).sum(-1, keepdim=True)
    q1 = torch.where(dot < 0, -q1, q1)
    dot = dot.abs().clamp(max=1.0)
    theta = torch.acos(dot)
    s = torch.sin(theta).clamp_min(1e-8)
    w0 = torch.where(theta < 1e-4, 1 - u[..., None], torch.sin((1 - u[..., None]) * theta) / s)
    w1 = torch.where(theta < 1e-4, u[..., None], torch.sin(u[..., None] * theta) / s)
    q = w0 * q0 + w1 * q1
    return q / q.norm(dim=-1, keepdim=True)


def procedural_clips(body, quick: bool) -> list[tuple[str, np.ndarray, float]]:
    """(name, joints (T, 55, 3), fps): clips of the procedural motion library made for the
    default body's mean shape (betas 0), and a 600-frame one (a composition resampled to
    600 frames: the same motion at a higher frame rate)."""
    from motionscope.assets_procedural.motions import generate_clip, generate_composition

    zero = np.zeros(10, np.float32)
    names = ["walk"] if quick else ["walk", "jump", "wave", "cartwheel"]
    clips = []
    for i, name in enumerate(names):
        motion = generate_clip(name, seed=i, body=body, betas=zero)
        clips.append((f"proc-{name}", motion.with_joints(body).joints, motion.fps))
    long = resample(generate_composition("squat", "sit_stand", seed=7, body=body, betas=zero), 600)
    clips.append(("proc-squat+sit_stand-600", long.with_joints(body).joints, long.fps))
    return clips


def shaped_clip(body) -> tuple[str, np.ndarray, float, np.ndarray]:
    """A clip made for a randomly shaped body (the library's own betas): --fit-shape's case."""
    from motionscope.assets_procedural.motions import generate_clip

    motion = generate_clip("run", seed=3, body=body)
    return "proc-run-other-shape", motion.with_joints(body).joints, motion.fps, motion.betas


def other_proportions_clip(body) -> tuple[str, np.ndarray, float, np.ndarray]:
    """The walk's poses on a skeleton with other bone lengths (torso -35 %, forearms +15 %,
    shins -10 %): the truth is the walk on the body's own skeleton (--fit-bones' case)."""
    from motionscope.assets_procedural.motions import generate_clip
    from motionscope.engine.fitting.shape import length_changes, rest_offsets

    motion = generate_clip("walk", seed=0, body=body, betas=np.zeros(10, np.float32))
    rest = body.rest_joints()[0]
    changes = length_changes(rest, {3: -0.35, 6: -0.35, 9: -0.35, 12: -0.35, 18: 0.15, 19: 0.15, 4: -0.1, 5: -0.1})
    as_t = lambda a: torch.as_tensor(a, dtype=torch.float32)
    other = body.joints_from_rotmats(
        body.full_pose_matrices(as_t(motion.global_orient), as_t(motion.body_pose)),
        as_t(motion.transl),
        rest_offsets=rest_offsets(rest, changes),
    ).joints.numpy()
    return "proc-walk-other-proportions", other, motion.fps, motion.with_joints(body).joints


def cmu_clips(quick: bool) -> list[tuple[str, np.ndarray, tuple, float]]:
    from motionscope.engine.io import load_motion

    if not CMU_DIR.is_dir():
        return []
    files = sorted(CMU_DIR.glob("*.bvh"))[: 1 if quick else None]
    out = []
    for f in files:
        m = load_motion(f)
        out.append((f"cmu-{f.stem}", m.joints, m.joint_ids, m.fps))
    return out


def row(name, recipe, result, target, ids, fps, truth=None) -> dict:
    fit_cols = [ids.index(j) for j in result.fit_joint_ids]
    body22 = [j for j in BODY_JOINTS_22 if j in ids]
    ref = truth if truth is not None else target
    ref_cols = [ids.index(j) for j in body22]
    err22 = np.nanmean(np.linalg.norm(result.joints[:, body22] - ref[:, ref_cols], axis=-1)) * 1e3
    return {
        "input": name,
        "recipe": recipe,
        "frames": result.joints.shape[0],
        "seconds": result.seconds,
        "fps_fit": result.joints.shape[0] / result.seconds,
        "mpjpe": result.mpjpe * 1e3,
        "err22": err22,
        "truth": truth is not None,
        "jerk": mean_jerk(result.joints[:, list(result.fit_joint_ids)], fps),
        "jerk_target": mean_jerk(target[:, fit_cols], fps),
        "iterations": result.iterations,
        # plausibility: mean rotation of spine1-3 (an exact fit to a shorter torso folds it)
        "spine": float(np.linalg.norm(result.body_pose.reshape(-1, 21, 3)[:, [2, 5, 8]], axis=-1).mean()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="fewer inputs")
    parser.add_argument("--threads", type=int, default=2, help="torch CPU threads (default 2)")
    parser.add_argument("--no-cmu", action="store_true", help="skip the CMU clips")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    body = load_body_model()
    rng = np.random.default_rng(0)
    ids55 = tuple(range(55))

    jobs = []  # (name, target, ids, fps, truth, fit_shape, default-recipe fit_joints arguments, low-pass Hz)
    clips = procedural_clips(body, args.quick)
    for name, joints, fps in clips:
        jobs.append((name, joints, ids55, fps, joints, False, {}, None))
    name, joints, fps = clips[-1]  # the 600-frame clip, degraded
    jobs.append((f"{name}-h22", joints[:, :22], BODY_JOINTS_22, fps, joints[:, :22], False, {}, None))
    noisy = joints + rng.normal(0, 0.01, joints.shape)
    jobs.append((f"{name}-noise1cm", noisy, ids55, fps, joints, False, {}, None))
    jobs.append((f"{name}-noise1cm-lowpass6", noisy, ids55, fps, joints, False, {}, 6.0))
    holed = joints.copy()
    holed[rng.random(holed.shape[:2]) < 0.15] = np.nan
    jobs.append((f"{name}-missing15%", holed, ids55, fps, joints, False, {}, None))
    name, joints, fps, _ = shaped_clip(body)
    jobs.append((name + " (fit-shape)", joints, ids55, fps, joints, True, {}, None))
    name, joints, fps, truth = other_proportions_clip(body)
    jobs.append((name + " (shape, prior)", joints, ids55, fps, truth, True, {"pose_prior": 1e-3}, None))
    jobs.append((name + " (bones)", joints, ids55, fps, truth, True, {"fit_shape": False, "fit_bones": True}, None))
    if not args.no_cmu:  # another skeleton: the settings `motionscope fit` suggests for BVH
        for name, joints, ids, fps in cmu_clips(args.quick):
            jobs.append((name + " (shape, prior)", joints, ids, fps, None, True, {"pose_prior": 1e-3}, None))
            jobs.append(
                (
                    name + " (bones, prior)",
                    joints,
                    ids,
                    fps,
                    None,
                    True,
                    {"fit_shape": False, "fit_bones": True, "pose_prior": 1e-3},
                    None,
                )
            )

    # Warm up both code paths once (first-call allocations, lazy imports).
    fit_joints(jobs[0][1][:10], jobs[0][2], jobs[0][3], body)
    fit_joints(jobs[0][1][:10], jobs[0][2], jobs[0][3], body, recipe="paper", iterations=2)

    rows = []
    for name, target, ids, fps, truth, fit_shape, overrides, lowpass_hz in jobs:
        for recipe in ("default", "paper"):
            cpu = time.process_time()
            kwargs = {"fit_shape": fit_shape, "lowpass_hz": lowpass_hz} | (overrides if recipe == "default" else {})
            result = fit_joints(target, ids, fps, body, recipe=recipe, **kwargs)
            cpu = time.process_time() - cpu
            rows.append(row(name, recipe, result, target, list(ids), fps, truth) | {"cpu": cpu})
            print(
                f"  {name:28s} {recipe:8s} {result.seconds:7.2f} s  {result.mpjpe * 1e3:7.2f} mm",
                file=sys.stderr,
                flush=True,
            )

    width = max(len(r["input"]) for r in rows)
    head = (
        f"{'input':{width}s} {'recipe':8s} {'frames':>6s} {'seconds':>8s} {'frames/s':>9s} "
        f"{'mean mm':>8s} {'22-body mm':>10s} {'jerk':>8s} {'target jerk':>11s} {'speed-up':>8s} "
        f"{'cpu s':>7s} {'cpu speed-up':>12s} {'spine rad':>9s}"
    )
    print(f"torch threads: {torch.get_num_threads()}; body: {body.source}")
    print("22-body mm is against the noise-free truth for procedural inputs (* = vs the target)")
    print(head)
    print("-" * len(head))
    for i in range(0, len(rows), 2):
        d, p = rows[i], rows[i + 1]
        for r in (d, p):
            speed = f"{p['seconds'] / d['seconds']:7.1f}x" if r is d else ""
            cpu_speed = f"{p['cpu'] / d['cpu']:11.1f}x" if r is d else ""
            mark = "" if r["truth"] else "*"
            print(
                f"{r['input']:{width}s} {r['recipe']:8s} {r['frames']:6d} {r['seconds']:8.3f} "
                f"{r['fps_fit']:9.0f} {r['mpjpe']:8.2f} {r['err22']:9.2f}{mark:1s} "
                f"{r['jerk']:8.1f} {r['jerk_target']:11.1f} {speed:>8s} {r['cpu']:7.2f} {cpu_speed:>12s} "
                f"{r['spine']:9.2f}"
            )
    total_d = sum(r["seconds"] for r in rows[0::2])
    total_p = sum(r["seconds"] for r in rows[1::2])
    print(f"total: default {total_d:.2f} s, paper {total_p:.2f} s, ratio {total_p / total_d:.1f}x")
    cpu_d = sum(r["cpu"] for r in rows[0::2])
    cpu_p = sum(r["cpu"] for r in rows[1::2])
    print(
        f"total CPU time: default {cpu_d:.2f} s, paper {cpu_p:.2f} s, ratio {cpu_p / cpu_d:.1f}x "
        "(process CPU seconds: with 1 thread, close to wall time on an idle machine)"
    )


if __name__ == "__main__":
    main()
