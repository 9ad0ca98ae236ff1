"""Whole-body actions on the spot: jump, squat, kick, sit down and stand up, pick up.

Each keys a pelvis trajectory (PCHIP through keyframes: the dip, the rise, the flight
parabola), torso and arm angles, and a foot plan; leg IK keeps planted feet exactly where
they are, so the knees bend by whatever the pelvis asks of them.
"""

from __future__ import annotations

import numpy as np

from motionscope.assets_procedural.motions.builder import ClipBuilder
from motionscope.assets_procedural.motions.feet import Stance
from motionscope.assets_procedural.motions.kinematics import rot_x, rot_y, slerp_rotmats
from motionscope.assets_procedural.motions.poses import (
    DEG,
    Scene,
    apply_foot_plan,
    foot_spot,
    keys,
    pelvis_over,
    set_arm,
    set_spine,
    smooth_noise,
    smoothstep,
    stand,
    window,
)
from motionscope.assets_procedural.motions.rig import ARM, LEG, SIDES, SPINE

GRAVITY = 9.81
_OTHER = {"left": "right", "right": "left"}


def _sgn(side: str) -> float:
    return 1.0 if side == "left" else -1.0


def _basis(heading: np.ndarray):
    h = np.asarray(heading, np.float64)
    fwd = np.stack([np.sin(h), np.zeros_like(h), np.cos(h)], -1)
    left = np.stack([np.cos(h), np.zeros_like(h), -np.sin(h)], -1)
    return fwd, left


def jump(sc: Scene) -> ClipBuilder:
    """Countermovement jump, straight up or forward, landing toes first and absorbing."""
    rng = sc.rng
    height = rng.uniform(0.12, 0.4)  # rise of the pelvis in flight, m
    distance = 0.0 if rng.random() < 0.4 else rng.uniform(0.3, 0.9)
    crouch = rng.uniform(0.15, 0.3)
    flight = 2 * np.sqrt(2 * height / GRAVITY)
    t_dip0, t_dip, t_off = 0.6, 0.6 + rng.uniform(0.45, 0.7), 0.0
    t_off = t_dip + rng.uniform(0.2, 0.28)
    t_land = t_off + flight
    t_absorb = t_land + rng.uniform(0.15, 0.25)
    t_up = t_absorb + rng.uniform(0.45, 0.7)
    total = t_up + 0.7
    b = ClipBuilder(sc.rig, sc.frames(total), sc.fps)
    stand(b, sc)
    t = b.time
    fwd2 = np.array([np.sin(sc.heading), np.cos(sc.heading)])
    end_center = np.array(sc.center) + fwd2 * distance
    # feet: planted until take-off (heels rising in the push), land toes first at the far spot
    f_off, f_land = sc.frames(t_off), sc.frames(t_land)
    push = max(3, f_off - sc.frames(t_dip))
    home, far = sc.spots(), sc.spots(center=tuple(end_center))
    plan = {
        s: [
            Stance(0, f_off, *home[s], lift_pitch=-40 * DEG, lift_frames=push),
            Stance(f_land, b.frames - 1, *far[s], land_pitch=-25 * DEG, land_frames=4),
        ]
        for s in SIDES
    }
    apply_foot_plan(b, plan, lift=0.0)
    # pelvis: dip, extend, ballistic flight, absorb, stand
    y0 = b.pelvis_pos[0, 1]
    y_off = y0 + 0.05
    tf = np.linspace(t_off, t_land, 9)
    yf = y_off + height * (1 - ((tf - t_off) / flight * 2 - 1) ** 2)
    tk = [0, t_dip0, t_dip] + list(tf) + [t_absorb, t_up, total]
    yk = [y0, y0, y0 - crouch] + list(yf) + [y0 - crouch * rng.uniform(0.6, 1.0), y0, y0]
    b.pelvis_pos[:, 1] = keys(tk, yk, t)
    p0, p1 = pelvis_over(sc.rig, sc.center, sc.heading), pelvis_over(sc.rig, end_center, sc.heading)
    prog = (
        keys([0, t_dip0, t_dip, t_off, t_land, t_absorb, total], [0, 0, -0.05, 0.05, 0.95, 1.0, 1.0], t)
        if distance > 0
        else np.zeros_like(t)
    )
    xz = p0 + (p1 - p0) * prog[:, None]
    b.pelvis_pos[:, 0], b.pelvis_pos[:, 2] = xz[:, 0], xz[:, 1]
    # in the air the feet follow the pelvis, tucked up a little
    air = ~b.feet["left"].contact  # both feet leave and land together
    tuck = rng.uniform(0.05, 0.2) * np.sin(np.pi * np.clip((t - t_off) / flight, 0, 1))
    for s in SIDES:
        tr = b.feet[s]
        a0, a1 = tr.ankle[f_off], tr.ankle[min(f_land, b.frames - 1)]
        lin = a0 + (a1 - a0) * np.clip((t - t_off) / flight, 0, 1)[:, None]
        rise = b.pelvis_pos[:, 1] - y_off  # how far the pelvis is above its take-off height
        tr.ankle[air] = lin[air] + np.stack([0 * t, np.maximum(rise, 0) + tuck, 0 * t], -1)[air]
    # torso folds in the dip and on landing; arms swing back, then up through the flight
    dip = window(t, t_dip - 0.05, t_dip + 0.02, 0.35) + 0.7 * window(t, t_absorb - 0.02, t_absorb + 0.05, 0.25)
    lean = 0.15 if distance > 0 else 0.05
    b.pelvis_rot = rot_y(b.heading) @ rot_x(0.05 + 0.45 * dip + lean * window(t, t_off, t_land, 0.2))
    set_spine(b, flex=0.25 * dip - 0.05 * window(t, t_off, t_land, 0.15))
    arm = keys(
        [0, t_dip0, t_dip, t_off + 0.05, t_land, t_absorb, t_up, total],
        [0.05, 0.05, -0.7, 2.4 if rng.random() < 0.5 else 1.6, 1.2, 0.4, 0.05, 0.05],
        t,
    )
    for s in SIDES:
        set_arm(b, s, flex=arm, abduct=0.15 + 0.1 * np.clip(arm, 0, None), twist=0.2, elbow=0.3 + 0.1 * np.abs(arm))
    b.level_head(0.8)
    b.limit_pelvis_height()
    b.solve_legs()
    b.end_center, b.end_heading = (float(end_center[0]), float(end_center[1])), sc.heading
    b.words = {"forward": distance > 0, "high": height > 0.3, "distance_m": round(float(distance), 2)}
    return b


def squat(sc: Scene) -> ClipBuilder:
    """One to three squats: hips back and down, torso leaning, arms forward for balance."""
    rng = sc.rng
    reps = int(rng.integers(1, 4))
    depth = rng.uniform(0.22, 0.42)
    rep_time = rng.uniform(1.4, 2.2)
    arms = str(rng.choice(["forward", "hips", "chest"]))
    total = 0.6 + reps * rep_time + 0.8
    b = ClipBuilder(sc.rig, sc.frames(total), sc.fps)
    stand(b, sc)
    t = b.time
    u = np.zeros_like(t)
    for k in range(reps):
        t0 = 0.6 + k * rep_time
        hold = rng.uniform(0.0, 0.3)
        u = np.maximum(u, window(t, t0 + rep_time * 0.45 - hold / 2, t0 + rep_time * 0.45 + hold / 2, rep_time * 0.4))
    fwd, _ = _basis(b.heading)
    b.pelvis_pos[:, 1] -= depth * u
    b.pelvis_pos -= fwd * (0.35 * depth * u)[:, None]
    b.pelvis_rot = b.pelvis_rot @ rot_x(0.5 * u * depth / 0.3)
    set_spine(b, flex=(0.1 + 0.1 * depth / 0.3) * u)
    for s in SIDES:
        b.knee_pole[s] = None
        if arms == "forward":
            set_arm(b, s, flex=0.1 + 1.35 * u, abduct=0.12 + 0.05 * u, twist=0.1, elbow=0.25 - 0.1 * u)
        elif arms == "hips":
            set_arm(b, s, flex=-0.25 + 0.1 * u, abduct=0.45, twist=0.5, elbow=1.6)
        else:
            set_arm(b, s, flex=0.6 + 0.3 * u, abduct=0.25, twist=0.7, elbow=2.2)
    b.level_head(0.7, look_pitch=0.15 * u)
    b.limit_pelvis_height()
    b.solve_legs()
    b.words = {"count": reps, "deep": depth > 0.34, "arms": arms}
    return b


def kick(sc: Scene) -> ClipBuilder:
    """Front kicks: shift onto the standing leg, chamber the knee, snap the foot out, recoil,
    and put the foot back where it was."""
    rng = sc.rng
    side = str(rng.choice(["right", "left"], p=[0.65, 0.35]))
    stand_side = _OTHER[side]
    n = int(rng.integers(1, 4))
    kick_time = rng.uniform(0.9, 1.3)
    height = rng.uniform(0.55, 1.05)  # ankle height at full extension, m
    t_shift = 0.6
    t0 = t_shift + 0.45
    total = t0 + n * kick_time + 0.9
    b = ClipBuilder(sc.rig, sc.frames(total), sc.fps)
    stand(b, sc)
    t = b.time
    fwd, left = _basis(b.heading)
    spots = sc.spots()
    lift_f, down_f = sc.frames(t0), sc.frames(t0 + n * kick_time)
    plan = {
        stand_side: [Stance(0, b.frames - 1, *spots[stand_side])],
        side: [Stance(0, lift_f, *spots[side]), Stance(down_f, b.frames - 1, *spots[side], land_frames=3)],
    }
    apply_foot_plan(b, plan, lift=0.1)
    # weight over the standing foot, slight crouch
    shift = window(t, t_shift + 0.3, t0 + n * kick_time + 0.1, 0.35)
    b.pelvis_pos += left * (_sgn(stand_side) * sc.half_width * 0.9 * shift)[:, None]
    b.pelvis_pos[:, 1] -= 0.03 * shift
    hip = b.hip_world(side)
    reach = (
        np.linalg.norm(sc.rig.offset(LEG[side][1], LEG[side][0]))
        + np.linalg.norm(sc.rig.offset(LEG[side][2], LEG[side][1]))
    ) * 0.97
    rest_ankle = b.feet[side].ankle.copy()
    ext_dir_y = np.clip(height - hip[:, 1], -0.6 * reach, 0.9 * reach)
    ext = (
        hip + fwd * np.sqrt(np.maximum(reach**2 - ext_dir_y**2, 0.0))[:, None] + np.stack([0 * t, ext_dir_y, 0 * t], -1)
    )
    chamber = hip + fwd * 0.25 + np.array([0.0, -0.45, 0.0])
    ankle = rest_ankle.copy()
    extension = np.zeros_like(t)
    for k in range(n):
        k0 = t0 + k * kick_time
        tk = [
            k0,
            k0 + 0.3 * kick_time,
            k0 + 0.48 * kick_time,
            k0 + 0.62 * kick_time,
            k0 + 0.8 * kick_time,
            k0 + kick_time,
        ]
        ext_w = keys(tk, [0, 0, 1, 1, 0, 0], t)
        cham_w = keys(tk, [0, 1, 1, 1, 1, 0 if k == n - 1 else 1], t)
        inside = (t > k0) & (t < k0 + kick_time)
        path = rest_ankle + (chamber - rest_ankle) * cham_w[:, None]
        path = path + (ext - chamber) * ext_w[:, None]
        ankle[inside] = path[inside]
        extension = np.maximum(extension, ext_w * inside)
    tr = b.feet[side]
    swing = ~tr.contact
    tr.ankle[swing] = ankle[swing]
    b.knee_pole[side] = fwd + np.array([0.0, 0.8, 0.0])
    from scipy.ndimage import distance_transform_edt

    in_air = smoothstep(distance_transform_edt(~tr.contact) / 6.0)  # 0 on the ground, ramps in the air
    # counterbalance: the torso leans back as the leg extends; guard up
    b.pelvis_rot = rot_y(b.heading) @ rot_x(0.05 - 0.12 * extension)
    set_spine(b, flex=-0.12 * extension + 0.05 * shift, twist=-_sgn(side) * 0.1 * extension)
    for s in SIDES:
        set_arm(
            b, s, flex=0.05 + 0.8 * shift, abduct=0.12 + 0.3 * shift, twist=0.15 + 0.6 * shift, elbow=0.22 + 1.6 * shift
        )
    b.level_head(0.9)
    b.limit_pelvis_height()
    b.solve_legs()
    # in the air the foot points relative to the shin (plantarflexed), not to the floor
    ankle = LEG[side][2]
    b.local[:, ankle] = slerp_rotmats(b.local[:, ankle], rot_x(0.25 + 0.45 * extension), in_air)
    b.words = {"side": side, "count": n, "high": height > 0.9}
    return b


def sit_stand(sc: Scene) -> ClipBuilder:
    """Sit down on a seat behind (an invisible chair at knee height), stay, stand back up."""
    rng = sc.rng
    seat = sc.rig.rest[LEG["left"][1], 1] - sc.rig.floor_y + rng.uniform(-0.05, 0.04)  # knee height
    back = rng.uniform(0.22, 0.3)
    t_down0 = 0.6
    down = rng.uniform(1.0, 1.5)
    sit = rng.uniform(0.8, 2.5)
    up = rng.uniform(0.9, 1.4)
    t_sat, t_up0 = t_down0 + down, t_down0 + down + sit
    t_stood = t_up0 + up
    total = t_stood + 0.7
    b = ClipBuilder(sc.rig, sc.frames(total), sc.fps)
    stand(b, sc)
    t = b.time
    fwd, _ = _basis(b.heading)
    y0 = b.pelvis_pos[0, 1]
    # pelvis path: hips back first, then down onto the seat; forward over the feet to rise
    tk = [0, t_down0, t_down0 + 0.45 * down, t_sat, t_up0, t_up0 + 0.4 * up, t_stood, total]
    yk = [y0, y0, y0 - 0.12, seat, seat, seat + 0.1, y0, y0]
    zk = [0, 0, -0.45 * back, -back, -back, -0.55 * back, 0, 0]
    b.pelvis_pos[:, 1] = keys(tk, yk, t)
    b.pelvis_pos += fwd * keys(tk, zk, t)[:, None]
    lean = keys(tk, [0, 0, 0.55, 0.1, 0.05, 0.7, 0.05, 0.0], t)  # trunk forward over the knees
    seated = window(t, t_sat, t_up0, 0.3)
    b.pelvis_rot = rot_y(b.heading) @ rot_x(0.05 + 0.55 * lean - 0.12 * seated)
    set_spine(b, flex=0.35 * lean + 0.05 * seated + smooth_noise(rng, t, 0.02, 3.0) * seated)
    hands_on_thighs = rng.random() < 0.6
    for s in SIDES:
        set_arm(b, s, flex=0.05 + 0.6 * lean + 0.4 * seated, abduct=0.15, twist=0.3, elbow=0.25 + 0.9 * seated)
    b.level_head(0.85)
    b.limit_pelvis_height()
    b.solve_legs()
    if hands_on_thighs:  # rest the hands on the thighs while seated
        joints, _ = b.fk()
        for s in SIDES:
            hip, knee = LEG[s][0], LEG[s][1]
            target = 0.35 * joints[:, hip] + 0.65 * joints[:, knee] + np.array([0.0, 0.07, 0.0])
            _, lft = _basis(b.heading)
            b.solve_arm(s, target, -fwd + lft * _sgn(s) * 0.5, seated)
    b.hold = {"seat": (sc.frames(t_sat), sc.frames(t_up0))}
    b.words = {"seconds": round(sit, 1)}
    return b


def pick_up(sc: Scene) -> ClipBuilder:
    """Bend down (squatting or stooping), take something from the floor in front with one or
    both hands, and straighten up holding it in front of the waist."""
    rng = sc.rng
    hand = str(rng.choice(["right", "left", "both"], p=[0.5, 0.3, 0.2]))
    squat_style = rng.random() < 0.5
    dist = rng.uniform(0.25, 0.4)  # object ahead of the feet' centre, m
    t_bend0 = 0.6
    bend = rng.uniform(0.9, 1.3)
    grasp = rng.uniform(0.3, 0.6)
    rise = rng.uniform(0.9, 1.3)
    t_low, t_rise0 = t_bend0 + bend, t_bend0 + bend + grasp
    t_top = t_rise0 + rise
    total = t_top + 0.8
    b = ClipBuilder(sc.rig, sc.frames(total), sc.fps)
    stand(b, sc)
    t = b.time
    fwd, left = _basis(b.heading)
    low = keys([0, t_bend0, t_low, t_rise0, t_top, total], [0, 0, 1, 1, 0, 0], t)
    if squat_style:
        drop, hips_back, trunk = rng.uniform(0.36, 0.42), 0.14, 1.3
    else:
        drop, hips_back, trunk = rng.uniform(0.25, 0.32), 0.2, 1.5
    b.pelvis_pos[:, 1] -= drop * low
    b.pelvis_pos -= fwd * (hips_back * low)[:, None]
    b.pelvis_rot = rot_y(b.heading) @ rot_x(0.05 + trunk * 0.5 * low)
    set_spine(b, flex=trunk * 0.5 * low)
    b.level_head(0.6, look_pitch=0.5 * low)
    # the reach: the wrist goes to the object (just above the floor), then to the waist
    obj_x, obj_z = foot_spot(sc.center, sc.heading, 0.0, dist)
    hands = list(SIDES) if hand == "both" else [hand]
    arms_before = b.local.copy()
    reached = window(t, t_low - 0.05, t_top + 0.1, 0.35)
    at_floor = (t > t_low) & (t < t_rise0)
    after = smoothstep((t - t_rise0) / rise)
    wrist_height = 0.16  # wrist above the floor when the fingers hold something lying there
    for _attempt in range(3):
        b.local = arms_before.copy()
        b.limit_pelvis_height()
        b.solve_legs()
        targets = {}
        for s in hands:
            lat = _sgn(s) * (0.12 if hand == "both" else 0.08)
            ox, oz = foot_spot((obj_x, obj_z), sc.heading, lat, 0.0)
            carry = b.pelvis_pos + fwd * 0.32 + np.array([0.0, 0.1, 0.0]) + left * _sgn(s) * 0.1
            targets[s] = np.array([ox, wrist_height, oz]) * (1 - after)[:, None] + carry * after[:, None]
            b.solve_arm(s, targets[s], -fwd * 0.5 + left * _sgn(s) + np.array([0, 0.3, 0]), reached)
        joints, _ = b.fk()
        short = max(float(np.max(joints[at_floor, ARM[s][3], 1] - wrist_height)) for s in hands)
        if short < 0.01:
            break
        # the arm could not reach: bend the back further and crouch a little deeper
        extra = np.arctan2(short + 0.01, 0.45)
        for j, w in zip(SPINE, (0.4, 0.3, 0.3), strict=True):
            arms_before[:, j] = rot_x(extra * w * low) @ arms_before[:, j]
        b.pelvis_pos[:, 1] -= 0.3 * (short + 0.01) * low
    b.words = {"hand": hand, "squat": squat_style, "wrist_above_floor_m": round(wrist_height + short, 3)}
    b.hold = {"object": (sc.frames(t_low), b.frames - 1)}
    return b
