"""Foot plans: where each foot is planted and when, turned into per-frame ankle targets.

A plan is a list of ``Stance`` intervals per foot. While a stance lasts, the foot's contact
point does not move: flat on the floor, or rolling about the heel just after touchdown and
about the ball of the foot before lift-off (pivots are fixed points, so nothing slides).
Between two stances the ankle follows a cubic Hermite curve whose end velocities match the
rolling stance, with a lift bump for toe clearance. Leg IK (``ClipBuilder.solve_legs``) then
bends hips, knees and ankles to meet the targets.

Pitch convention: positive pitch lifts the toes (dorsiflexion), negative lifts the heel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motionscope.assets_procedural.motions.kinematics import rot_x, rot_y
from motionscope.assets_procedural.motions.rig import FootGeometry


@dataclass
class Stance:
    start: int  # first frame on the ground
    end: int  # last frame on the ground (inclusive)
    x: float  # floor position of the ankle with the foot flat, metres
    z: float
    yaw: float  # heading of the foot (rad; 0 = toes along +Z)
    land_pitch: float = 0.0  # pitch at touchdown (rad): >0 heel strike, <0 toe first
    land_frames: int = 0  # frames to roll flat after touchdown
    lift_pitch: float = 0.0  # pitch at lift-off (rad), <= 0: the heel rises, the ball pivots
    lift_frames: int = 0  # frames of heel rise before lift-off


@dataclass
class FootTrack:
    """Per-frame targets for one foot."""

    ankle: np.ndarray  # (T,3) world ankle target
    rot: np.ndarray  # (T,3,3) world foot rotation
    flat_rot: np.ndarray  # (T,3,3) the foot's heading only (what the toes lie flat along)
    contact: np.ndarray  # (T,) bool: on the ground (stance, heel strike included)
    pitch: np.ndarray  # (T,) rad

    @property
    def planted(self) -> np.ndarray:
        """(T,) bool: on the ground with the ball of the foot (the ``*_foot`` joint) fixed —
        flat, or heel rising. Excludes the heel-strike roll, when the heel is the pivot."""
        return self.contact & (self.pitch <= 1e-9)


def foot_rotation(yaw, pitch) -> np.ndarray:
    """(T,3,3): heading ``yaw`` about +Y, then ``pitch`` (toes up positive)."""
    return rot_y(yaw) @ rot_x(-np.asarray(pitch))


def _ease_out(u):
    return 1 - (1 - u) ** 2


def _ease_in(u):
    return u**2


def _stance_frames(st: Stance, geo: FootGeometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ankle positions (n,3), yaw (n,), pitch (n,) for the frames of one stance."""
    n = st.end - st.start + 1
    pitch = np.zeros(n)
    pivot = np.zeros((n, 3))  # offset (foot frame, flat) of the fixed point the foot rolls on
    if st.land_frames > 0 and st.land_pitch != 0.0:
        k = min(st.land_frames, n)
        u = np.arange(k) / max(st.land_frames, 1)
        pitch[:k] = st.land_pitch * (1 - _ease_out(u))
        pivot[:k] = geo.heel if st.land_pitch > 0 else geo.ball
    if st.lift_frames > 0 and st.lift_pitch != 0.0:
        k = min(st.lift_frames, n)
        u = (np.arange(k) + 1) / st.lift_frames
        pitch[n - k :] = st.lift_pitch * _ease_in(u)
        pivot[n - k :] = geo.ball if st.lift_pitch < 0 else geo.heel
    yaw = np.full(n, st.yaw)
    flat = rot_y(yaw)
    rolled = foot_rotation(yaw, pitch)
    ankle_flat = np.array([st.x, geo.ankle_height, st.z])
    # pivot_world = ankle_flat + flat @ pivot; ankle = pivot_world - rolled @ pivot
    ankle = ankle_flat + np.einsum("tij,tj->ti", flat, pivot) - np.einsum("tij,tj->ti", rolled, pivot)
    return ankle, yaw, pitch


def _hermite(p0, m0, p1, m1, u):
    u = u[:, None]
    h00 = 2 * u**3 - 3 * u**2 + 1
    h10 = u**3 - 2 * u**2 + u
    h01 = -2 * u**3 + 3 * u**2
    h11 = u**3 - u**2
    return h00 * p0 + h10 * m0 + h01 * p1 + h11 * m1


def plan_foot(stances: list[Stance], frames: int, geo: FootGeometry, lift: float | list[float] = 0.06) -> FootTrack:
    """Per-frame targets from a time-ordered list of stances covering frame 0 and the last.

    ``lift`` is the extra ankle height at mid-swing (one value, or one per swing).
    """
    if not stances:
        raise ValueError("a foot plan needs at least one stance")
    stances = sorted(stances, key=lambda s: s.start)
    ankle = np.zeros((frames, 3))
    yaw = np.zeros(frames)
    pitch = np.zeros(frames)
    contact = np.zeros(frames, bool)
    pieces = [_stance_frames(st, geo) for st in stances]
    for st, (a, y, p) in zip(stances, pieces, strict=True):
        lo, hi = max(st.start, 0), min(st.end, frames - 1)
        if hi < lo:
            continue
        sl = slice(lo - st.start, hi - st.start + 1)
        ankle[lo : hi + 1], yaw[lo : hi + 1], pitch[lo : hi + 1] = a[sl], y[sl], p[sl]
        contact[lo : hi + 1] = True
    first, last = stances[0], stances[-1]
    if first.start > 0:  # hold the first pose before it (a clip normally starts planted)
        ankle[: first.start], yaw[: first.start], pitch[: first.start] = pieces[0][0][0], first.yaw, pieces[0][2][0]
    if last.end < frames - 1:
        ankle[last.end + 1 :], yaw[last.end + 1 :], pitch[last.end + 1 :] = (
            pieces[-1][0][-1],
            last.yaw,
            pieces[-1][2][-1],
        )
    lifts = lift if isinstance(lift, (list, tuple, np.ndarray)) else [lift] * len(stances)
    for i, (s0, s1) in enumerate(zip(stances[:-1], stances[1:], strict=True)):
        a0, y0, p0 = pieces[i]
        a1, y1, p1 = pieces[i + 1]
        span = s1.start - s0.end
        if span <= 1:
            continue
        # end velocities (per frame) of the rolling stance, so the swing leaves and lands smoothly
        v0 = a0[-1] - a0[-2] if len(a0) > 1 else np.zeros(3)
        v1 = a1[1] - a1[0] if len(a1) > 1 else np.zeros(3)
        w0 = p0[-1] - p0[-2] if len(p0) > 1 else 0.0
        w1 = p1[1] - p1[0] if len(p1) > 1 else 0.0
        u = np.arange(1, span) / span
        # half-strength tangents: the swing leaves and lands along the roll without bulging
        seg = _hermite(a0[-1], 0.5 * v0 * span, a1[0], 0.5 * v1 * span, u)
        seg[:, 1] += lifts[min(i, len(lifts) - 1)] * np.sin(np.pi * u) ** 2
        dyaw = (y1[0] - y0[-1] + np.pi) % (2 * np.pi) - np.pi
        frames_idx = np.arange(s0.end + 1, s1.start)
        keep = (frames_idx >= 0) & (frames_idx < frames)
        ankle[frames_idx[keep]] = seg[keep]
        smooth = 3 * u**2 - 2 * u**3
        yaw[frames_idx[keep]] = (y0[-1] + dyaw * smooth)[keep]
        pitch[frames_idx[keep]] = _hermite(
            np.array([p0[-1]]), np.array([0.5 * w0 * span]), np.array([p1[0]]), np.array([0.5 * w1 * span]), u
        )[keep, 0]
    return FootTrack(ankle=ankle, rot=foot_rotation(yaw, pitch), flat_rot=rot_y(yaw), contact=contact, pitch=pitch)


def contact_intervals(contact: np.ndarray) -> list[tuple[int, int]]:
    """[(start, end_exclusive), ...] runs of True in a (T,) bool array."""
    padded = np.concatenate([[False], contact.astype(bool), [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=False)]
