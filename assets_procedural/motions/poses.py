"""Building blocks shared by the actions: curves (keyframes, envelopes, smooth noise) and
posture pieces (arms hanging, a standing foot plan, torso bends) in anatomical angles.

Angles in the helpers' arguments are radians, named anatomically (flexion, abduction...);
the sign conventions of SMPL-X joint frames live here and in ``kinematics.py`` only.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PchipInterpolator

from motionscope.assets_procedural.motions.builder import ClipBuilder
from motionscope.assets_procedural.motions.feet import Stance, plan_foot
from motionscope.assets_procedural.motions.kinematics import rot_x, rot_y, rot_z, side_rot
from motionscope.assets_procedural.motions.rig import ARM, LEG, SIDES, SPINE

DEG = np.pi / 180.0


# ---------------------------------------------------------------------- curves
def keys(times, values, t: np.ndarray) -> np.ndarray:
    """Shape-preserving (PCHIP) curve through keyframes, held flat outside them.
    ``values`` may be (K,) or (K,D)."""
    times = np.asarray(times, np.float64)
    values = np.asarray(values, np.float64)
    order = np.argsort(times, kind="stable")
    times, values = times[order], values[order]
    keep = np.concatenate([[True], np.diff(times) > 1e-9])
    times, values = times[keep], values[keep]
    if len(times) == 1:
        return np.broadcast_to(values[0], t.shape + values.shape[1:]).copy()
    return PchipInterpolator(times, values, axis=0, extrapolate=False)(np.clip(t, times[0], times[-1]))


def smoothstep(u) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3 - 2 * u)


def window(t: np.ndarray, start: float, end: float, ramp: float) -> np.ndarray:
    """1 inside [start, end], smooth ramps of ``ramp`` seconds either side, 0 outside."""
    return smoothstep((t - start + ramp) / ramp) * smoothstep((end + ramp - t) / ramp)


def smooth_noise(rng: np.random.Generator, t: np.ndarray, amplitude: float, period: float = 2.0) -> np.ndarray:
    """Band-limited random curve (a few sines with random phases), for idle sway."""
    out = np.zeros_like(t)
    for k in range(3):
        f = (1.0 + k * 0.7) / period * rng.uniform(0.8, 1.25)
        out += np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi)) / (1 + k)
    return amplitude * out / 1.83


# ---------------------------------------------------------------------- torso and arms
def set_spine(b: ClipBuilder, flex=0.0, bend=0.0, twist=0.0, weights=(0.4, 0.3, 0.3)) -> None:
    """Distribute a torso flexion (forward +), lateral bend (to the left +) and twist (to the
    left +) over spine1..spine3, replacing their rotations."""
    for j, w in zip(SPINE, weights, strict=True):
        b.set(j, rot_y(np.asarray(twist) * w) @ rot_z(-np.asarray(bend) * w) @ rot_x(np.asarray(flex) * w))


def shoulder_rot(side: str, flex=0.0, abduct=0.0, twist=0.0, slope: float = 0.0) -> np.ndarray:
    """Shoulder local rotation from anatomical angles (radians).

    flex: arm forward/up in the sagittal plane (0 = hanging, pi/2 = forward horizontal,
    pi = overhead). abduct: out to the side in the frontal plane (pi/2 = T-pose).
    twist: internal (+) rotation of the upper arm about its own axis.
    slope: how far the body's rest upper arm already points below horizontal (``Rig.arm_slope``).
    """
    flex, abduct, twist = np.broadcast_arrays(
        *(np.atleast_1d(np.asarray(v, np.float64)) for v in (flex, abduct, twist))
    )
    # from the T-pose: turn the arm about its own axis, lower it to the side, swing it forward
    lower = -(np.pi / 2 - abduct - slope)
    left = rot_x(-flex) @ rot_z(lower) @ rot_x(twist)
    return side_rot(left, side)


#: Natural outward angle of the forearm against the upper arm (the carrying angle).
CARRYING_ANGLE = 8 * DEG


def elbow_rot(side: str, flex, kink: float = 0.0) -> np.ndarray:
    """Elbow flexion (radians, 0 = straight). ``kink`` is the body's rest elbow kink
    (``Rig.elbow_kink``); all but the natural carrying angle of it is taken out first."""
    straighten = rot_z(-(kink - CARRYING_ANGLE))
    return side_rot(rot_y(-np.asarray(flex, np.float64)) @ straighten, side)


def collar_rot(side: str, elevate=0.0, protract=0.0) -> np.ndarray:
    """Shrug (elevate +) and reach forward (protract +) of the shoulder girdle."""
    return side_rot(rot_y(-np.asarray(protract, np.float64)) @ rot_z(np.asarray(elevate, np.float64)), side)


def hip_rot(side: str, flex=0.0, abduct=0.0, twist=0.0) -> np.ndarray:
    """Hip local rotation: flexion (leg forward +), abduction (outward +), external twist +."""
    left = (
        rot_z(np.asarray(abduct, np.float64))
        @ rot_x(-np.asarray(flex, np.float64))
        @ rot_y(np.asarray(twist, np.float64))
    )
    return side_rot(left, side)


def set_arm(
    b: ClipBuilder, side: str, flex=0.0, abduct=0.1, twist=0.0, elbow=0.2, collar_elevate=0.0, collar_protract=0.0
) -> None:
    collar, shoulder, elbow_j, _ = ARM[side]
    b.set(collar, collar_rot(side, collar_elevate, collar_protract))
    b.set(shoulder, shoulder_rot(side, flex, abduct, twist, b.rig.arm_slope(side)))
    b.set(elbow_j, elbow_rot(side, elbow, b.rig.elbow_kink(side)))


def hanging_arms(b: ClipBuilder, rng: np.random.Generator, relax: float = 1.0) -> None:
    """Arms hanging relaxed at the sides with a little idle drift."""
    t = b.time
    for side in SIDES:
        set_arm(
            b,
            side,
            flex=0.05 + smooth_noise(rng, t, 0.03 * relax, 3.0),
            abduct=0.12 + smooth_noise(rng, t, 0.02 * relax, 3.5),
            twist=0.15,
            elbow=0.22 + smooth_noise(rng, t, 0.05 * relax, 2.5),
        )


# ---------------------------------------------------------------------- feet
def foot_spot(center_xz, heading: float, lateral: float, forward: float) -> tuple[float, float]:
    """World floor point ``lateral`` to the body's left and ``forward`` ahead of a centre."""
    fx, fz = np.sin(heading), np.cos(heading)
    lx, lz = np.cos(heading), -np.sin(heading)  # the body's left, +X at heading 0
    return (float(center_xz[0] + lateral * lx + forward * fx), float(center_xz[1] + lateral * lz + forward * fz))


def apply_foot_plan(b: ClipBuilder, plan: dict, lift=0.06) -> None:
    for side in SIDES:
        b.feet[side] = plan_foot(
            plan[side], b.frames, b.rig.feet[side], lift=lift[side] if isinstance(lift, dict) else lift
        )


# ---------------------------------------------------------------------- scenes and standing
class Scene:
    """Where and how a clip is set: the body rig, the random stream, the floor point the feet
    start around, the heading the body faces, and the stance (shared by all the actions of a
    composition so that one action ends exactly where the next begins)."""

    def __init__(
        self,
        rig,
        rng: np.random.Generator,
        center_xz=(0.0, 0.0),
        heading: float = 0.0,
        half_width: float | None = None,
        toe_out: float | None = None,
        fps: float = 30.0,
    ):
        self.rig = rig
        self.rng = rng
        self.center = (float(center_xz[0]), float(center_xz[1]))
        self.heading = float(heading)
        self.half_width = float(half_width if half_width is not None else rng.uniform(0.075, 0.11))
        self.toe_out = float(toe_out if toe_out is not None else rng.uniform(4, 10) * DEG)
        self.fps = fps

    def frames(self, seconds: float) -> int:
        return int(round(seconds * self.fps))

    def spots(self, center=None, heading=None) -> dict:
        """(x, z, yaw) of each foot of the neutral stance about ``center`` facing ``heading``."""
        c = self.center if center is None else center
        h = self.heading if heading is None else heading
        out = {}
        for side in SIDES:
            s = 1.0 if side == "left" else -1.0
            x, z = foot_spot(c, h, s * self.half_width, 0.0)
            out[side] = (x, z, h + s * self.toe_out)
        return out


def pelvis_over(rig, center_xz, heading) -> np.ndarray:
    """(x, z) of the pelvis standing upright over feet centred on ``center_xz``."""
    ank = 0.5 * (rig.rest[LEG["left"][2]] + rig.rest[LEG["right"][2]]) - rig.rest[0]
    return np.array(foot_spot(center_xz, heading, 0.0, -float(ank[2])))


STAND_DROP = 0.012  # pelvis below its straight-leg height when standing (soft knees), m


def stand(b: ClipBuilder, sc: Scene, sway: float = 0.008) -> None:
    """Neutral standing for the whole clip: feet planted in the scene's stance, pelvis over
    them with a little idle sway, arms hanging, gaze level. Actions start from this."""
    t = b.time
    rng = sc.rng
    px, pz = pelvis_over(sc.rig, sc.center, sc.heading)
    lx, lz = np.cos(sc.heading), -np.sin(sc.heading)
    side_sway = smooth_noise(rng, t, sway, 4.0)
    y = sc.rig.pelvis_height - STAND_DROP + smooth_noise(rng, t, 0.003, 3.0)
    b.pelvis_pos = np.stack([px + lx * side_sway, np.broadcast_to(y, t.shape), pz + lz * side_sway], -1)
    b.heading = np.full(b.frames, sc.heading)
    b.pelvis_rot = (
        rot_y(b.heading + smooth_noise(rng, t, 0.02, 5.0)) @ rot_z(-side_sway * 1.5) @ rot_x(np.full(b.frames, 0.05))
    )
    apply_foot_plan(b, {s: [Stance(0, b.frames - 1, *sc.spots()[s])] for s in SIDES})
    set_spine(
        b, flex=-0.03 + smooth_noise(rng, t, 0.01, 4.0), bend=side_sway * 1.5, twist=-smooth_noise(rng, t, 0.015, 5.0)
    )
    hanging_arms(b, rng)
    b.end_center, b.end_heading = sc.center, sc.heading


def step_plan(
    frames: int, start_spots: dict, steps: list, land_frames: int = 3, swing_frames: int = 12, lift_pitch: float = -0.25
) -> dict:
    """Stances for a sequence of steps.

    ``steps``: list of (touchdown_frame, side, (x, z, yaw)) in time order; each foot starts
    planted at ``start_spots[side]`` and lifts ``swing_frames`` before its next touchdown.
    """
    last = {s: (0, start_spots[s]) for s in SIDES}
    out = {s: [] for s in SIDES}
    for td, side, spot in steps:
        t0, sp = last[side]
        lift = max(td - swing_frames, t0 + 2)
        out[side].append(
            Stance(
                t0,
                lift,
                *sp,
                land_pitch=0.0,
                land_frames=0,
                lift_pitch=lift_pitch,
                lift_frames=max(2, min(6, (lift - t0) // 3)),
            )
        )
        last[side] = (td, spot)
    for side in SIDES:
        t0, sp = last[side]
        out[side].append(Stance(t0, frames - 1, *sp, land_pitch=0.0, land_frames=land_frames))
    return out
