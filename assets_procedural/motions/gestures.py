"""Upper-body actions on planted feet: waving, punching, sword-dance slashing.

Arms are keyed in anatomical shoulder/elbow angles (``poses.shoulder_rot``) or reach for
targets by two-bone IK (punches, sword cuts); the lower body stands, shifts its weight, and
for punches and slashes steps into a stance and back out of it.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from motionscope.assets_procedural.motions.builder import ClipBuilder
from motionscope.assets_procedural.motions.kinematics import rot_y, rot_z
from motionscope.assets_procedural.motions.poses import (
    DEG,
    Scene,
    apply_foot_plan,
    collar_rot,
    elbow_rot,
    foot_spot,
    pelvis_over,
    set_arm,
    set_spine,
    shoulder_rot,
    smooth_noise,
    smoothstep,
    stand,
    step_plan,
    window,
)
from motionscope.assets_procedural.motions.rig import ARM, SIDES

_OTHER = {"left": "right", "right": "left"}


def _sgn(side: str) -> float:
    return 1.0 if side == "left" else -1.0


def _lerp_angle(base, target, w):
    return base + (target - base) * w


def wave(sc: Scene) -> ClipBuilder:
    """Raise one hand (or both) and wave it side to side a few times, then lower it."""
    rng = sc.rng
    side = str(rng.choice(["left", "right"], p=[0.35, 0.65]))
    both = rng.random() < 0.15
    high = rng.random() < 0.4  # overhead wave vs. "hello" wave at head height
    n_waves = int(rng.integers(3, 7))
    freq = rng.uniform(1.6, 2.6)  # side-to-side cycles per second
    t_up, t_raise = 0.6, rng.uniform(0.45, 0.7)
    t_wave = n_waves / freq
    total = t_up + t_raise + t_wave + t_raise + 0.7
    b = ClipBuilder(sc.rig, sc.frames(total), sc.fps)
    stand(b, sc)
    t = b.time
    up = window(t, t_up + t_raise, t_up + t_raise + t_wave, t_raise)
    phase = 2 * np.pi * freq * np.clip(t - t_up - t_raise, 0, None)
    amp = rng.uniform(18, 30) * DEG
    for s in [side, _OTHER[side]] if both else [side]:
        collar, shoulder, elbow, wrist = ARM[s]
        abduct = (150 if high else 95) * DEG + rng.uniform(-8, 8) * DEG
        flex = rng.uniform(5, 25) * DEG
        oscillation = amp * np.sin(phase + (np.pi if s != side else 0.0)) * up
        # raise by blending the anatomical angles from the hanging arm (a geodesic blend of
        # the two rotations would pass near 180 deg and could flip between frames)
        hang = {"flex": 0.05, "abduct": 0.12, "twist": 0.15, "elbow": 0.22}
        if high:  # whole arm sways overhead from the shoulder, elbow slightly bent
            goal = {"flex": flex, "abduct": abduct + oscillation, "twist": -60 * DEG, "elbow": 25 * DEG}
        else:  # upper arm out to the side, forearm up, waving at the elbow
            goal = {"flex": flex, "abduct": abduct, "twist": -80 * DEG, "elbow": 95 * DEG - oscillation * 1.3}
        mix = {k: hang[k] + (goal[k] - hang[k]) * up for k in hang}
        b.set(
            shoulder,
            shoulder_rot(s, flex=mix["flex"], abduct=mix["abduct"], twist=mix["twist"], slope=sc.rig.arm_slope(s)),
        )
        b.set(elbow, elbow_rot(s, mix["elbow"], sc.rig.elbow_kink(s)))
        b.post(collar, collar_rot(s, elevate=0.12 * up))
        b.set(wrist, rot_z(_sgn(s) * 0.3 * np.sin(phase + 0.6) * up))
    # the body leans away from the raised arm a little; the head turns towards whom it greets
    set_spine(b, flex=-0.02, bend=-_sgn(side) * 0.06 * up, twist=smooth_noise(rng, t, 0.04, 3.0) * up)
    b.level_head(0.85, look_yaw=rng.uniform(-0.3, 0.3) * up)
    b.solve_legs()
    b.words = {"side": "both" if both else side, "high": high, "count": n_waves}
    return b


def _stance_step(sc: Scene, rear: str, back: float, turn: float):
    """Spots of a fighting stance: the ``rear`` foot a step back and turned out."""
    spots = sc.spots()
    x, z = foot_spot(sc.center, sc.heading, _sgn(rear) * (sc.half_width + 0.04), -back)
    spots[rear] = (x, z, sc.heading + _sgn(rear) * turn)
    return spots


def _step_into_and_out(
    b: ClipBuilder, sc: Scene, rear: str, stance: dict, t_in: float, t_out: float, swing: float = 0.35
) -> None:
    sw = sc.frames(swing)
    home = sc.spots()
    steps = [(sc.frames(t_in) + sw, rear, stance[rear]), (sc.frames(t_out) + sw, rear, home[rear])]
    apply_foot_plan(b, step_plan(b.frames, home, steps, swing_frames=sw, lift_pitch=-0.2), lift=0.05)


def punch(sc: Scene) -> ClipBuilder:
    """Step into a boxing guard, throw a few jabs and crosses, step back out."""
    rng = sc.rng
    lead = str(rng.choice(["left", "right"], p=[0.7, 0.3]))  # orthodox: left lead
    rear = _OTHER[lead]
    n = int(rng.integers(2, 7))
    gap = rng.uniform(0.45, 0.8)
    t_in, t_guard = 0.6, 1.1
    t_first = t_in + t_guard
    total = t_first + n * gap + 0.5 + 1.1
    b = ClipBuilder(sc.rig, sc.frames(total), sc.fps)
    stand(b, sc)
    t = b.time
    t_out = t_first + n * gap + 0.3
    stance = _stance_step(sc, rear, back=rng.uniform(0.25, 0.35), turn=rng.uniform(20, 35) * DEG)
    _step_into_and_out(b, sc, rear, stance, t_in, t_out)
    guard = window(t, t_in + 0.45, t_out, 0.4)
    # pelvis: turned towards the rear side in the guard, dropped a little, weight centred
    px, pz = pelvis_over(sc.rig, np.mean([[stance[s][0], stance[s][1]] for s in SIDES], 0), sc.heading)
    hx, hz = pelvis_over(sc.rig, sc.center, sc.heading)
    b.pelvis_pos[:, 0] += (px - hx) * guard
    b.pelvis_pos[:, 2] += (pz - hz) * guard
    b.pelvis_pos[:, 1] -= 0.05 * guard
    body_turn = _sgn(rear) * 0.35 * guard  # facing a little towards the rear side
    throws = []
    for k in range(n):
        hand = lead if (k % 2 == 0 or rng.random() < 0.3) else rear
        throws.append((t_first + k * gap, hand))
    twist = np.zeros_like(t)
    for t0, hand in throws:
        out = window(t, t0 + 0.1, t0 + 0.12, 0.1)
        twist += -_sgn(hand) * (0.45 if hand == rear else 0.15) * out
    b.pelvis_rot = rot_y(body_turn + twist * 0.4) @ b.pelvis_rot
    set_spine(b, flex=0.12 * guard, twist=twist * 0.6 - body_turn * 0.3)
    for s in SIDES:
        set_arm(
            b,
            s,
            flex=_lerp_angle(0.05, 0.95, guard),
            abduct=_lerp_angle(0.12, 0.35, guard),
            twist=_lerp_angle(0.15, 0.9, guard),
            elbow=_lerp_angle(0.22, 2.2, guard),
            collar_elevate=0.06 * guard,
        )
    joints, _ = b.fk()
    fwd = np.stack([np.sin(b.heading), np.zeros(b.frames), np.cos(b.heading)], -1)
    for t0, hand in throws:
        out = window(t, t0 + 0.1, t0 + 0.12, 0.1)
        shoulder = ARM[hand][1]
        reach = np.linalg.norm(sc.rig.offset(ARM[hand][2], shoulder)) + np.linalg.norm(
            sc.rig.offset(ARM[hand][3], ARM[hand][2])
        )
        target = (
            joints[:, shoulder]
            + fwd * reach * 0.95
            + np.array([0.0, 0.03, 0.0])
            - np.stack([np.cos(b.heading), np.zeros(b.frames), -np.sin(b.heading)], -1) * _sgn(hand) * 0.12
        )
        pole = np.array([0.0, -0.3, 0.0]) + np.stack(
            [np.cos(b.heading), np.zeros(b.frames), -np.sin(b.heading)], -1
        ) * _sgn(hand)
        b.solve_arm(hand, target, pole, out)
    b.level_head(0.9)
    b.limit_pelvis_height()
    b.solve_legs()
    b.words = {"count": n, "lead": lead}
    return b


def slash(sc: Scene) -> ClipBuilder:
    """Sword-dance-like slashing: an imaginary sword cut through diagonals and horizontals,
    the torso winding up and unwinding, stepping forward into some of the cuts."""
    rng = sc.rng
    hand = str(rng.choice(["right", "left"], p=[0.8, 0.2]))
    n = int(rng.integers(3, 8))
    cut_time = rng.uniform(0.55, 0.85)
    t_ready = 0.6 + 0.5
    total = t_ready + n * cut_time + 1.3
    b = ClipBuilder(sc.rig, sc.frames(total), sc.fps)
    stand(b, sc)
    t = b.time
    # footwork: step forward with alternating feet on some cuts, close at the end
    home = sc.spots()
    spots = dict(home)
    center = np.array(sc.center)
    steps = []
    fwd2 = np.array([np.sin(sc.heading), np.cos(sc.heading)])
    advance = 0.0
    foot = _OTHER[hand]
    for k in range(n):
        if rng.random() < 0.55:
            length = rng.uniform(0.25, 0.45)
            advance += length * 0.5
            x, z = foot_spot(center + fwd2 * advance, sc.heading, _sgn(foot) * sc.half_width * 1.3, length * 0.5)
            spots[foot] = (x, z, sc.heading + _sgn(foot) * sc.toe_out)
            steps.append((sc.frames(t_ready + k * cut_time + 0.05), foot, spots[foot]))
            foot = _OTHER[foot]
    end_center = center + fwd2 * (advance + 0.1)
    final = sc.spots(center=tuple(end_center))
    t_close = t_ready + n * cut_time + 0.35
    for i, side in enumerate(SIDES):
        steps.append((sc.frames(t_close + 0.35 * i), side, final[side]))
    steps.sort(key=lambda s: s[0])
    # keep successive touchdowns of one foot apart
    cleaned, last = [], {s: -99 for s in SIDES}
    for td, side, spot in steps:
        if td - last[side] >= sc.frames(0.4):
            cleaned.append((td, side, spot))
            last[side] = td
    apply_foot_plan(b, step_plan(b.frames, home, cleaned, swing_frames=sc.frames(0.28), lift_pitch=-0.2), lift=0.05)
    # the pelvis follows the feet, lower in the fighting stance
    mid = 0.5 * (b.feet["left"].ankle[:, [0, 2]] + b.feet["right"].ankle[:, [0, 2]])
    mid = gaussian_filter1d(mid, 4.0, axis=0, mode="nearest")
    ready = window(t, t_ready, t_ready + n * cut_time, 0.45)
    over = np.array([pelvis_over(sc.rig, m, sc.heading) for m in mid])
    b.pelvis_pos[:, 0], b.pelvis_pos[:, 2] = over[:, 0], over[:, 1]
    b.pelvis_pos[:, 1] -= rng.uniform(0.04, 0.09) * ready
    # cuts: the sword hand travels on an arc around the shoulder from a wind-up to a finish
    kinds = ["down_diagonal", "up_diagonal", "horizontal", "overhead"]
    cuts = [(t_ready + k * cut_time, str(rng.choice(kinds)), 1 if k % 2 == 0 else -1) for k in range(n)]
    twist = np.zeros_like(t)
    for t0, _kind, d in cuts:
        u = smoothstep((t - t0) / (cut_time * 0.55))
        env = window(t, t0, t0 + cut_time * 0.6, 0.15)
        twist += d * _sgn(hand) * (0.5 - u) * 0.7 * env
    b.pelvis_rot = rot_y(twist * 0.35) @ b.pelvis_rot
    set_spine(b, flex=0.1 * ready, twist=twist * 0.65, bend=0.0)
    joints, _ = b.fk()
    sh = ARM[hand][1]
    reach = np.linalg.norm(sc.rig.offset(ARM[hand][2], sh)) + np.linalg.norm(sc.rig.offset(ARM[hand][3], ARM[hand][2]))
    h = b.heading
    fwd = np.stack([np.sin(h), np.zeros_like(h), np.cos(h)], -1)
    left = np.stack([np.cos(h), np.zeros_like(h), -np.sin(h)], -1)
    up = np.array([0.0, 1.0, 0.0])
    out_side = left * _sgn(hand)
    # unit directions from the sword shoulder, in the body's frame (fwd, side, up)
    # (cuts stay within ~45 deg across the body's midline: further needs the shoulder girdle,
    # and the arm's rotation from the T-pose would near 180 deg, where axis-angle flips)
    poses = {
        "down_diagonal": ((0.35, 0.55, 0.75), (0.8, -0.3, -0.5)),
        "up_diagonal": ((0.7, -0.3, -0.45), (0.45, 0.55, 0.65)),
        "horizontal": ((0.4, 0.85, 0.25), (0.85, -0.35, 0.1)),
        "overhead": ((0.2, 0.15, 1.0), (0.9, 0.0, -0.4)),
    }
    direction = np.tile(np.array([0.6, 0.1, -0.6]), (b.frames, 1))  # ready: blade held in front
    weight = ready.copy()
    for t0, kind, d in cuts:
        start, end = (np.array(p) for p in poses[kind])
        if d < 0:  # the way back: cut from the finish to the start
            start, end = end, start
        u = smoothstep((t - t0) / (cut_time * 0.55))
        arc = np.where((t >= t0 - cut_time * 0.4)[:, None], (1 - u)[:, None] * start + u[:, None] * end, direction)
        inside = (t >= t0 - cut_time * 0.4) & (t < t0 + cut_time * 0.6)
        direction = np.where(inside[:, None], arc, direction)
    direction = np.apply_along_axis(
        lambda c: np.convolve(np.pad(c, 3, mode="edge"), np.ones(7) / 7, "valid"), 0, direction
    )
    dirs = direction[:, :1] * fwd + direction[:, 1:2] * out_side + direction[:, 2:3] * up
    dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
    target = joints[:, sh] + dirs * reach * 0.88
    pole = -fwd * 0.3 + out_side - up * 0.5
    b.solve_arm(hand, target, pole, weight)
    other = _OTHER[hand]  # the off arm opens for balance
    set_arm(b, other, flex=0.4 * ready, abduct=0.12 + 0.7 * ready, twist=0.3, elbow=0.2 + 0.5 * ready)
    b.level_head(0.9, look_yaw=-twist * 0.3)
    b.limit_pelvis_height()
    b.solve_legs()
    b.end_center, b.end_heading = (float(end_center[0]), float(end_center[1])), sc.heading
    b.words = {"count": n, "hand": hand}
    return b
