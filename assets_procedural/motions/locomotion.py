"""Locomotion: walk, run (a footstep planner along a path) and turning in place.

Walking and running are foot-driven, the way animators key them: footprints are laid along
a path (straight or curving) a step length apart, each foot is planted from touchdown to
lift-off, and the pelvis travels so that it is midway between the feet at each touchdown.
The gait phase psi (one unit per step) then drives the secondary motion: pelvis bob (high at
mid-stance for a walk, low for a run), lateral sway over the stance foot, pelvis yaw and roll,
counter-rotating thorax, and arms swinging opposite to the legs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motionscope.assets_procedural.motions.builder import ClipBuilder
from motionscope.assets_procedural.motions.feet import Stance
from motionscope.assets_procedural.motions.kinematics import rot_x, rot_y, rot_z
from motionscope.assets_procedural.motions.poses import (
    stand,
    step_plan,
    DEG,
    Scene,
    apply_foot_plan,
    foot_spot,
    pelvis_over,
    keys,
    set_arm,
    set_spine,
    smooth_noise,
    smoothstep,
)
from motionscope.assets_procedural.motions.rig import SIDES, Rig


@dataclass
class GaitStyle:
    speed: float  # m/s
    step_length: float  # m
    duty: float  # fraction of a stride a foot is on the ground (>0.5 walk, <0.5 run)
    half_width: float  # lateral offset of footprints from the path, m
    toe_out: float  # rad
    bob: float  # pelvis vertical amplitude, m
    sway: float  # lateral pelvis amplitude, m
    pelvis_yaw: float  # rad
    pelvis_roll: float  # rad
    lean: float  # forward torso lean, rad
    arm_swing: float  # shoulder flexion amplitude, rad
    elbow: float  # mean elbow flexion, rad
    lift: float  # swing-foot clearance, m
    heel_strike: float  # touchdown pitch, rad
    toe_off: float  # lift-off pitch, rad (negative)
    running: bool = False


def walk_style(rng: np.random.Generator, rig: Rig, speed: float | None = None) -> GaitStyle:
    v = float(speed if speed is not None else rng.uniform(0.8, 1.7))
    scale = rig.leg_length / 0.92
    step = (0.30 + 0.28 * v) * scale * rng.uniform(0.93, 1.07)
    return GaitStyle(
        speed=v,
        step_length=step,
        duty=0.62 - 0.03 * (v - 1.2),
        half_width=rng.uniform(0.07, 0.11),
        toe_out=rng.uniform(3, 10) * DEG,
        bob=0.012 + 0.012 * v,
        sway=rng.uniform(0.015, 0.035),
        pelvis_yaw=(3 + 3 * v) * DEG,
        pelvis_roll=rng.uniform(2, 5) * DEG,
        lean=(2 + 2 * v) * DEG + rng.uniform(-2, 3) * DEG,
        arm_swing=(10 + 14 * v) * DEG * rng.uniform(0.6, 1.3),
        elbow=rng.uniform(12, 28) * DEG,
        lift=0.04 + 0.02 * v,
        heel_strike=rng.uniform(12, 20) * DEG,
        toe_off=-rng.uniform(25, 40) * DEG,
    )


def run_style(rng: np.random.Generator, rig: Rig, speed: float | None = None) -> GaitStyle:
    v = float(speed if speed is not None else rng.uniform(2.4, 3.9))
    scale = rig.leg_length / 0.92
    step = (0.55 + 0.17 * v) * scale * rng.uniform(0.93, 1.07)
    return GaitStyle(
        speed=v,
        step_length=step,
        duty=0.34 - 0.03 * (v - 3.0),
        half_width=rng.uniform(0.03, 0.07),
        toe_out=rng.uniform(2, 8) * DEG,
        bob=0.03 + 0.006 * v,
        sway=rng.uniform(0.01, 0.02),
        pelvis_yaw=(6 + 2 * v) * DEG,
        pelvis_roll=rng.uniform(2, 5) * DEG,
        lean=(6 + 2 * v) * DEG,
        arm_swing=(30 + 8 * v) * DEG * rng.uniform(0.8, 1.15),
        elbow=rng.uniform(75, 100) * DEG,
        lift=0.07 + 0.025 * v,
        heel_strike=rng.uniform(0, 8) * DEG,
        toe_off=-rng.uniform(20, 30) * DEG,
        running=True,
    )


class Path:
    """A planar path from ``start`` with initial ``heading`` and constant curvature (rad/m)."""

    def __init__(self, start_xz, heading: float, curvature: float, length: float):
        self.du = 0.005
        self.u = np.arange(0.0, length + 1.0, self.du)
        self.h = heading + curvature * self.u
        dx = np.sin(self.h) * self.du
        dz = np.cos(self.h) * self.du
        self.x = start_xz[0] + np.concatenate([[0.0], np.cumsum(dx)[:-1]])
        self.z = start_xz[1] + np.concatenate([[0.0], np.cumsum(dz)[:-1]])

    def at(self, u):
        u = np.clip(np.asarray(u, np.float64), 0, self.u[-1])
        return np.interp(u, self.u, self.x), np.interp(u, self.u, self.z), np.interp(u, self.u, self.h)


IDLE_START = 0.6  # seconds of standing before the first step (and ~after the last)


def gait(
    b: ClipBuilder,
    sc: Scene,
    style: GaitStyle,
    n_steps: int,
    curvature: float = 0.0,
    lead: str = "left",
    idle_start: float = IDLE_START,
) -> None:
    """Fill ``b`` with ``n_steps`` steps of walking or running from standing to standing."""
    fps = b.fps
    rng, heading, start_xz = sc.rng, sc.heading, sc.center
    style.half_width, style.toe_out = sc.half_width, sc.toe_out
    period = style.step_length / style.speed  # seconds per step at full speed
    swing = (1 - style.duty) * 2 * period
    # step lengths and durations ramp up over the first steps and down over the last
    ramp_n = 2 if style.running else 1
    lengths, durations, ramps = [], [], []
    for k in range(1, n_steps + 1):
        r = min(1.0, k / (ramp_n + 1) + 0.35, (n_steps - k + 1) / (ramp_n + 1) + 0.35)
        # a runner shortens the last strides a lot more than a walker to stop
        lengths.append(style.step_length * ((0.3 + 0.7 * r) if style.running else (0.55 + 0.45 * r)))
        durations.append(period * (1.0 + 0.5 * (1 - r)))
        ramps.append(r)
    arcs = np.cumsum(lengths)
    t_first = idle_start + swing * 0.9
    touch = t_first + np.concatenate([[0.0], np.cumsum(durations[1:])])
    close_time = touch[-1] + max(period * 1.2, 0.45)  # the trailing foot closes beside the last
    total = close_time + idle_start
    frames = int(round(total * fps))
    if frames != b.frames:
        raise ValueError("gait: builder has the wrong length; use gait_frames()")
    path = Path(start_xz, heading, curvature, arcs[-1] + 1.0)
    sides = (lead, "right" if lead == "left" else "left")
    stances = {s: [] for s in SIDES}

    def footprint(
        arc,
        side,
    ):
        x, z, h = path.at(arc)
        s = 1.0 if side == "left" else -1.0
        fx, fz = foot_spot((x, z), h, s * style.half_width, 0.0)
        return fx, fz, h + s * style.toe_out

    # plan: both feet start side by side at arc 0; step k puts foot sides[(k-1)%2] at arcs[k-1];
    # the last step's partner closes beside it.
    last_touch = {s: 0 for s in SIDES}
    last_spot = {s: footprint(0.0, s) for s in SIDES}
    events = [(float(touch[k]), sides[k % 2], float(arcs[k])) for k in range(n_steps)]
    closer = sides[n_steps % 2]
    events.append((close_time, closer, float(arcs[-1])))
    land = max(int(round(0.12 * 2 * period * fps)), 2)
    for i, (t_td, side, arc) in enumerate(events):
        td = int(round(t_td * fps))
        if i < len(events) - 1:
            sw = swing
        elif style.running:  # the closing foot leaves before the last step lands, as in a stride
            sw = (close_time - touch[-1]) + 0.5 * durations[-1]
        else:
            sw = max(swing, 0.5 * (close_time - touch[-1]) + 0.2)
        lift_off = max(td - int(round(sw * fps)), last_touch[side] + 2)
        stance_len = lift_off - last_touch[side]
        x, z, yaw = last_spot[side]
        stances[side].append(
            Stance(
                last_touch[side],
                lift_off,
                x,
                z,
                yaw,
                land_pitch=0.0 if last_touch[side] == 0 else style.heel_strike,
                land_frames=land,
                lift_pitch=style.toe_off if i < len(events) - 1 else style.toe_off * 0.5,
                lift_frames=max(2, int(stance_len * (0.6 if style.running else 0.3))),
            )
        )
        last_touch[side] = td
        last_spot[side] = footprint(arc, side)
    for side in SIDES:
        x, z, yaw = last_spot[side]
        stances[side].append(
            Stance(
                last_touch[side],
                frames - 1,
                x,
                z,
                yaw,
                land_pitch=style.heel_strike * 0.5 if last_touch[side] > 0 else 0.0,
                land_frames=land,
            )
        )
    lifts = {
        s: [style.lift * (0.8 if i in (0, len(stances[s]) - 2) else 1.0) for i in range(len(stances[s]) - 1)]
        or [style.lift]
        for s in SIDES
    }
    apply_foot_plan(b, stances, lift=lifts)

    # pelvis progress along the path: midway between the feet at every touchdown
    t = b.time
    # (a runner lands closer under the body: the other foot is in the air)
    behind = [style.duty + 0.2 * (1 - r) if style.running else 0.5 for r in ramps]
    u_keys = [0.0, 0.0] + [arcs[k] - behind[k] * lengths[k] for k in range(n_steps)] + [arcs[-1], arcs[-1]]
    t_keys = [0.0, idle_start] + list(touch) + [close_time, total]
    u = keys(t_keys, u_keys, t)
    psi = keys(
        [0.0, idle_start] + list(touch) + [close_time, total],
        [0.0, 0.3] + list(range(1, n_steps + 1)) + [n_steps + 1, n_steps + 1.5],
        t,
    )
    speed = np.gradient(u, 1 / fps)
    env = smoothstep(np.clip(speed / style.speed, 0, 1) * 1.3)
    sigma = 1.0 if lead == "left" else -1.0
    c_heel = sigma * np.cos(np.pi * (psi - 1))  # +1 at lead-foot touchdowns
    c_mid = sigma * np.cos(np.pi * (psi - 1.5))  # +1 at mid-stance of the lead foot
    if style.running:
        vertical = -style.bob * np.cos(2 * np.pi * (psi - style.duty)) * env
    else:
        vertical = -style.bob * np.cos(2 * np.pi * psi) * env
    px, pz, ph = path.at(u)
    lateral = style.sway * c_mid * env  # towards the stance foot (+ = left)
    center = np.stack([px, pz], -1)
    pos = np.array(
        [pelvis_over(b.rig, foot_spot(c, h, l, 0.0), h) for c, h, l in zip(center, ph, lateral, strict=True)]
    )
    height = b.rig.pelvis_height - 0.01 - (0.06 if style.running else 0.015) * env
    b.pelvis_pos = np.stack([pos[:, 0], height + vertical, pos[:, 1]], -1)
    b.heading = ph
    yaw = -style.pelvis_yaw * c_heel * env
    roll = style.pelvis_roll * c_mid * env
    tilt = (3 * DEG + 0.4 * style.lean) * env
    b.pelvis_rot = rot_y(ph + yaw) @ rot_z(roll) @ rot_x(tilt)
    b.limit_pelvis_height()
    b.solve_legs()

    # upper body: lean, counter-rotation, arm swing opposite to the legs
    set_spine(b, flex=(style.lean * 0.6 - 0.0) * env + smooth_noise(rng, t, 0.01), bend=-0.6 * roll, twist=-1.6 * yaw)
    swing_amp = style.arm_swing * env
    for side in SIDES:
        s = 1.0 if side == "left" else -1.0
        arm = -s * c_heel * swing_amp  # left arm back when the left heel strikes
        elbow = style.elbow * (0.5 + 0.5 * env) + np.maximum(arm, 0) * (0.4 if not style.running else 0.3)
        set_arm(
            b,
            side,
            flex=arm + 0.06,
            abduct=(0.12 if not style.running else 0.18) + 0.02 * s * c_mid,
            twist=0.15 + (0.25 if style.running else 0.0) * env,
            elbow=elbow,
        )
    b.level_head(0.85)
    ex, ez, eh = path.at(arcs[-1])
    b.end_center, b.end_heading = (float(ex), float(ez)), float(eh)


def gait_frames(style: GaitStyle, n_steps: int, fps: float = 30.0, idle_start: float = IDLE_START) -> int:
    """Number of frames ``gait`` produces (mirrors its timing)."""
    period = style.step_length / style.speed
    swing = (1 - style.duty) * 2 * period
    ramp_n = 2 if style.running else 1
    durations = []
    for k in range(1, n_steps + 1):
        r = min(1.0, k / (ramp_n + 1) + 0.35, (n_steps - k + 1) / (ramp_n + 1) + 0.35)
        durations.append(period * (1.0 + 0.5 * (1 - r)))
    t_last = idle_start + swing * 0.9 + sum(durations[1:])
    total = t_last + max(period * 1.2, 0.45) + idle_start
    return int(round(total * fps))


# ---------------------------------------------------------------------- actions
def walk(sc: Scene) -> ClipBuilder:
    rng = sc.rng
    style = walk_style(rng, sc.rig)
    n_steps = int(rng.integers(4, 13))
    curvature = 0.0 if rng.random() < 0.6 else float(rng.choice([-1, 1]) * rng.uniform(0.15, 0.6))
    lead = str(rng.choice(["left", "right"]))
    b = ClipBuilder(sc.rig, gait_frames(style, n_steps, sc.fps), sc.fps)
    gait(b, sc, style, n_steps, curvature, lead)
    b.words = {
        "pace": "slowly" if style.speed < 1.05 else ("briskly" if style.speed > 1.45 else ""),
        "path": _path_words(curvature),
        "steps": n_steps,
        "speed_m_s": round(style.speed, 2),
    }
    return b


def run(sc: Scene) -> ClipBuilder:
    rng = sc.rng
    style = run_style(rng, sc.rig)
    n_steps = int(rng.integers(6, 15))
    curvature = 0.0 if rng.random() < 0.7 else float(rng.choice([-1, 1]) * rng.uniform(0.1, 0.3))
    lead = str(rng.choice(["left", "right"]))
    b = ClipBuilder(sc.rig, gait_frames(style, n_steps, sc.fps), sc.fps)
    gait(b, sc, style, n_steps, curvature, lead)
    b.words = {
        "pace": "fast" if style.speed > 3.6 else ("lightly" if style.speed < 2.9 else ""),
        "path": _path_words(curvature),
        "steps": n_steps,
        "speed_m_s": round(style.speed, 2),
    }
    return b


def _path_words(curvature: float) -> str:
    if curvature == 0.0:
        return "forward"
    return "in a curve to the " + ("left" if curvature > 0 else "right")


def turn(sc: Scene) -> ClipBuilder:
    """Turn in place by 90-180 degrees in small steps, the head leading the body."""
    rng = sc.rng
    direction = float(rng.choice([-1.0, 1.0]))  # +1: to the left (towards the body's +X)
    angle = direction * rng.uniform(80, 185) * DEG
    n = int(np.ceil(abs(angle) / (50 * DEG))) + 1
    step_time = rng.uniform(0.45, 0.65)
    swing = sc.frames(step_time * 0.6)
    start = sc.frames(0.6)
    frames = start + sc.frames(step_time * (n + 0.5)) + sc.frames(0.7)
    b = ClipBuilder(sc.rig, frames, sc.fps)
    stand(b, sc)
    first = "left" if direction > 0 else "right"
    other = "right" if first == "left" else "left"
    steps = []
    for k in range(1, n + 1):
        side = first if k % 2 else other
        h = sc.heading + angle * min(1.0, k / (n - 1))
        spot = sc.spots(heading=h)[side]
        steps.append((start + swing + sc.frames(step_time * (k - 1)), side, spot))
    apply_foot_plan(b, step_plan(frames, sc.spots(), steps, swing_frames=swing, lift_pitch=-0.2), lift=0.05)
    t = b.time
    t_begin, t_end = start / sc.fps, steps[-1][0] / sc.fps
    heading = sc.heading + angle * smoothstep((t - t_begin) / (t_end - t_begin))
    b.heading = heading
    look = angle * 0.25 * (smoothstep((t - t_begin + 0.3) / 0.5) - smoothstep((t - t_end + 0.2) / 0.4))
    b.pelvis_rot = rot_y(heading) @ np.swapaxes(rot_y(sc.heading), -1, -2) @ b.pelvis_rot
    b.level_head(0.9, look_yaw=look)
    set_spine(b, flex=-0.02, twist=look * 0.5)
    b.limit_pelvis_height()
    b.solve_legs()
    b.end_center, b.end_heading = sc.center, float(sc.heading + angle)
    b.words = {"direction": "left" if direction > 0 else "right", "degrees": int(round(abs(angle) / DEG / 45) * 45)}
    return b
