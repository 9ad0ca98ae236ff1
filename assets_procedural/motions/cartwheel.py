"""The cartwheel, and the contact-driven root correction it needs.

A cartwheel is a wheel with four spokes: legs spread, arms overhead, the body turning once
about its facing axis, supported in turn by the lead foot, the lead hand, the other hand, the
other foot. It is keyed in joint angles (forward kinematics) and then grounded by
``ground_rolling``: the root translation is corrected so that the lowest contact point rests on
the floor and, while it stays the lowest, does not move — the rolling contact of a rimless
wheel, which is what keeps planted hands and feet from sliding.

Known limitation: feet roll over their edges as the body turns over them, and a landing foot
is placed by the wheel's rotation rather than set down, so the *foot joints* of a cartwheel
move fast near the floor for a few frames (the stats skating measure flags ~3-4% of its
low foot samples) even though the supporting sole or palm point never slides. The travel is
also long (about 3-5 m, a real cartwheel covers ~2-3 m): limbs are rigid spokes.
"""

from __future__ import annotations

import numpy as np

from motionscope.assets_procedural.motions.builder import ClipBuilder
from motionscope.assets_procedural.motions.feet import FootTrack
from motionscope.assets_procedural.motions.kinematics import rot_x, rot_y, rot_z, side_rot
from motionscope.assets_procedural.motions.poses import (
    DEG,
    Scene,
    hip_rot,
    keys,
    pelvis_over,
    set_arm,
    set_spine,
    smoothstep,
    stand,
    window,
)
from motionscope.assets_procedural.motions.rig import ARM, LEG, PALM_CLEARANCE, SIDES

#: Contact height (m) below which a limb counts as touching the floor.
TOUCH = 0.012


def contact_points(b: ClipBuilder, joints: np.ndarray, world: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """(T,K,3) points that can touch the floor — heel and ball under each foot's sole, the
    palm under each wrist — and their limb names."""
    pts, names = [], []
    for side in SIDES:
        _, _, ankle, _ = LEG[side]
        geo = b.rig.feet[side]
        sole_ball = np.array([geo.ball[0], geo.heel[1], geo.ball[2]])
        for offset in (geo.heel, sole_ball):
            pts.append(joints[:, ankle] + np.einsum("tij,j->ti", world[:, ankle], offset))
            names.append(f"{side}_foot")
    for side in SIDES:
        wrist = ARM[side][3]
        pts.append(joints[:, wrist] - np.array([0.0, PALM_CLEARANCE, 0.0]))
        names.append(f"{side}_hand")
    return np.stack(pts, 1), names


def ground_rolling(b: ClipBuilder, hysteresis: float = 0.004) -> dict[str, np.ndarray]:
    """Correct ``b.pelvis_pos`` so the lowest contact point is on the floor and the current
    support point stays fixed horizontally. Returns per-limb (T,) contact flags."""
    joints, world = b.fk()
    pts, names = contact_points(b, joints, world)
    t_count = b.frames
    heights = pts[..., 1]
    lowest = heights.min(axis=1)
    anchor = int(np.argmin(heights[0]))
    fixed = pts[0, anchor, [0, 2]].copy()
    shift = np.zeros((t_count, 2))
    supports = np.zeros(t_count, int)
    for t in range(t_count):
        if heights[t, anchor] > lowest[t] + hysteresis:
            # hand over to the new lowest point, fixed where it is now (continuity of the root)
            new = int(np.argmin(heights[t]))
            fixed = pts[t, new, [0, 2]] + shift[t - 1] if t > 0 else pts[t, new, [0, 2]]
            anchor = new
        shift[t] = fixed - pts[t, anchor, [0, 2]]
        supports[t] = anchor
    b.pelvis_pos[:, 0] += shift[:, 0]
    b.pelvis_pos[:, 2] += shift[:, 1]
    b.pelvis_pos[:, 1] -= lowest
    # a limb is in contact when it is the support, or on the floor and not moving
    pts = pts + np.stack([shift[:, 0], -lowest, shift[:, 1]], -1)[:, None]
    speed = np.zeros(pts.shape[:2])
    speed[1:] = np.linalg.norm(np.diff(pts[..., [0, 2]], axis=0), axis=-1) * b.fps
    still = (pts[..., 1] < TOUCH) & (speed < 0.02)
    flags = {}
    for k, name in enumerate(names):
        mask = still[:, k] | (supports == k)
        flags[name] = flags.get(name, np.zeros(t_count, bool)) | mask
    return flags


def cartwheel(sc: Scene) -> ClipBuilder:
    """A cartwheel to the left or right, from standing to standing."""
    rng = sc.rng
    d = float(rng.choice([-1.0, 1.0]))  # +1: towards the body's left (+X)
    lead = "left" if d > 0 else "right"
    trail = "right" if lead == "left" else "left"
    spread = rng.uniform(34, 42) * DEG  # each leg from vertical, over the top
    prep_spread = rng.uniform(12, 17) * DEG
    arms_open = rng.uniform(42, 52) * DEG  # arms from vertical, overhead in a Y
    t0, prep, wheel, close = 0.6, rng.uniform(0.5, 0.7), rng.uniform(1.6, 2.0), rng.uniform(0.6, 0.8)
    t_w0, t_w1 = t0 + prep, t0 + prep + wheel
    t_c1 = t_w1 + close
    total = t_c1 + 0.7
    b = ClipBuilder(sc.rig, sc.frames(total), sc.fps)
    stand(b, sc)
    t = b.time
    # legs in joint angles: a0 is the abduction of the neutral stance's feet
    rest_lat = abs(sc.rig.rest[LEG["left"][2], 0] - sc.rig.rest[LEG["left"][0], 0])
    a0 = float(np.arcsin(np.clip((sc.half_width - rest_lat - abs(sc.rig.rest[LEG["left"][0], 0])) / 0.85, -0.2, 0.2)))
    phase_w = smoothstep((t - t_w0) / wheel)
    # limbs change shape only while in the air (or while they are the support), never in
    # the frames a foot lands: rolling rigidly, a landing foot comes straight down
    lead_ab = keys(
        [0, t0, t_w0, t_w0 + 0.3 * wheel, t_w0 + 0.5 * wheel, t_w0 + 0.75 * wheel, t_w1 + 0.1 * close, t_c1, total],
        [a0, a0, prep_spread, spread, spread, prep_spread, prep_spread, a0, a0],
        t,
    )
    trail_ab = keys(
        [0, t0, t_w0, t_w0 + 0.25 * wheel, t_w0 + 0.4 * wheel, t_w0 + 0.6 * wheel, t_w1 + 0.3 * close, t_c1, total],
        [a0, a0, prep_spread, spread, spread, prep_spread, prep_spread, a0, a0],
        t,
    )
    lift_lead = np.sin(np.pi * np.clip((t - t0) / prep, 0, 1)) ** 2  # the lead foot steps out
    lift_trail = np.sin(np.pi * np.clip((t - t_w1 - 0.1 * close) / (0.9 * close), 0, 1)) ** 2  # and closes
    # the lead knee gives into a lunge as the hands go down, the trail knee as it lands
    lunge = {
        lead: 1.2 * window(t, t_w0 - 0.05, t_w0 + 0.15 * wheel, 0.2 * wheel),
        trail: 0.6 * window(t, t_w0 + 0.85 * wheel, t_w1, 0.1 * wheel),
    }
    for side, ab, lift in ((lead, lead_ab, lift_lead), (trail, trail_ab, lift_trail)):
        hip, knee, ankle, foot = LEG[side]
        twist = sc.toe_out * (1 - window(t, t_w0, t_w1, 0.3))
        b.set(hip, hip_rot(side, flex=0.45 * lift + 0.3 * lunge[side], abduct=ab, twist=twist))
        b.set(knee, side_rot(np.eye(3)[None] @ _knee(0.9 * lift + lunge[side]), side))
        b.set(ankle, side_rot(rot_z(-ab) @ _knee(-0.45 * lift), side))
        b.set(foot, np.eye(3))
    # arms: up and open during the prep, overhead through the wheel, down in the close
    raise_ = keys([0, t0, t_w0 - 0.1, t_w1, t_c1, total], [0, 0, 1, 1, 0, 0], t)
    for side in SIDES:
        abduct = 0.12 + (np.pi - arms_open - 0.12) * raise_
        set_arm(
            b,
            side,
            flex=0.1 * raise_ * (1 - raise_),
            abduct=abduct,
            twist=0.2 - 0.6 * raise_,
            elbow=0.22 * (1 - raise_) + 0.05,
        )
    # the wheel: one turn about the facing axis; the body bends a little towards the lead hand
    roll = -d * 2 * np.pi * phase_w
    b.pelvis_rot = rot_y(b.heading) @ rot_z(roll)
    tip = window(t, t_w0, t_w0 + 0.25 * wheel, 0.2 * wheel) - 0.8 * window(
        t, t_w1 - 0.3 * wheel, t_w1 - 0.1 * wheel, 0.2 * wheel
    )
    set_spine(b, flex=0.0, bend=d * 0.55 * tip)
    b.level_head(0.0)
    # grounding: where the body stands and rolls, from forward kinematics
    b.pelvis_pos = np.tile(np.array([*[0.0], 2.0, 0.0]), (b.frames, 1))
    px, pz = pelvis_over(sc.rig, sc.center, sc.heading)
    b.pelvis_pos[:, 0], b.pelvis_pos[:, 2] = px, pz
    flags = ground_rolling(b)
    joints, world = b.fk()
    # foot tracks from the result, so compositions and checks see the planted feet
    for side in SIDES:
        ankle = LEG[side][2]
        b.feet[side] = FootTrack(
            ankle=joints[:, ankle].copy(),
            rot=world[:, ankle].copy(),
            flat_rot=rot_y(b.heading),
            contact=flags[f"{side}_foot"],
            pitch=np.zeros(b.frames),
        )
        b.hand_contact[side] = flags[f"{side}_hand"]
    feet_mid = 0.5 * (joints[-1, LEG["left"][2]] + joints[-1, LEG["right"][2]])
    b.end_center, b.end_heading = (float(feet_mid[0]), float(feet_mid[2])), sc.heading
    b.legs_by_ik = False
    b.words = {"direction": "left" if d > 0 else "right"}
    return b


def _knee(angle) -> np.ndarray:
    """Hinge flexion about +x (knee; negative at the ankle lifts the toes)."""
    return rot_x(np.asarray(angle, np.float64))
