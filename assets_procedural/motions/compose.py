"""Compositions "A then B": two clips joined by a blended transition window.

B is synthesised where A ends (same floor point, heading and stance), so both clips stand in
the same footprints around the seam. Over the window the two poses are blended (geodesic
blend of every joint rotation, linear blend of the pelvis, smoothstep weights), foot targets
blend the same way, and leg IK is solved again across the window so the planted feet stay
planted: root and pose are continuous through the transition.
"""

from __future__ import annotations

import numpy as np

from motionscope.assets_procedural.motions.builder import ClipBuilder
from motionscope.assets_procedural.motions.feet import FootTrack
from motionscope.assets_procedural.motions.kinematics import slerp_rotmats
from motionscope.assets_procedural.motions.poses import smoothstep
from motionscope.assets_procedural.motions.rig import SIDES


def _join(a: np.ndarray, b: np.ndarray, w: np.ndarray, blend) -> np.ndarray:
    n = len(w)
    mid = blend(a[-n:], b[:n], w)
    return np.concatenate([a[:-n], mid, b[n:]], axis=0)


def _lerp(x, y, w):
    return x + (y - x) * w.reshape((-1,) + (1,) * (x.ndim - 1))


def _slerp(x, y, w):
    return slerp_rotmats(x, y, w.reshape((-1,) + (1,) * (x.ndim - 3)) * np.ones(x.shape[:-2]))


def join(first: ClipBuilder, second: ClipBuilder, overlap: int) -> ClipBuilder:
    """One builder of ``len(first) + len(second) - overlap`` frames.

    The last ``overlap`` frames of ``first`` and the first ``overlap`` of ``second`` (both
    standing, in the same footprints when ``second`` was made from ``first``'s end) are blended.
    """
    overlap = int(min(overlap, first.frames - 1, second.frames - 1))
    w = smoothstep((np.arange(overlap) + 0.5) / overlap)
    out = ClipBuilder(first.rig, first.frames + second.frames - overlap, first.fps)
    out.local = _join(first.local, second.local, w, _slerp)
    out.pelvis_rot = _join(first.pelvis_rot, second.pelvis_rot, w, _slerp)
    out.pelvis_pos = _join(first.pelvis_pos, second.pelvis_pos, w, _lerp)
    heading_b = second.heading + np.round((first.heading[-1] - second.heading[0]) / (2 * np.pi)) * 2 * np.pi
    out.heading = _join(first.heading, heading_b, w, _lerp)
    for side in SIDES:
        fa, fb = first.feet[side], second.feet[side]
        out.feet[side] = FootTrack(
            ankle=_join(fa.ankle, fb.ankle, w, _lerp),
            rot=_join(fa.rot, fb.rot, w, _slerp),
            flat_rot=_join(fa.flat_rot, fb.flat_rot, w, _slerp),
            contact=_join(fa.contact, fb.contact, w, lambda x, y, _: x & y),
            pitch=_join(fa.pitch, fb.pitch, w, _lerp),
        )
        out.hand_contact[side] = _join(first.hand_contact[side], second.hand_contact[side], w, lambda x, y, _: x & y)
        out.knee_pole[side] = None
    window = np.zeros(out.frames, bool)
    window[first.frames - overlap : first.frames] = True
    out.solve_legs(frames=window)
    out.ik_miss = max(first.ik_miss, second.ik_miss, out.ik_miss)
    out.end_center, out.end_heading = second.end_center, second.end_heading
    out.transition = (first.frames - overlap, first.frames)
    return out
