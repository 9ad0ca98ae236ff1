"""Controlled defects for rating studies: each takes a clean ``Motion`` and returns a copy
with one kind of flaw a rater (and a judge) should notice.

- ``jitter``: per-frame Gaussian noise on every joint rotation and on the root (tremor);
- ``foot_sliding``: the whole body glides sideways back and forth while the legs keep their
  original motion, so planted feet skate;
- ``abrupt_cut``: frames around the action boundary are removed, so the pose snaps from the
  first action straight into the second (for a single action: a skip in the middle);
- ``penetration``: the whole body lowered into the floor (feet and shins below it);
- ``missing_action``: a composition cut to its first action, so the prompt's second action
  never happens;
- ``wrong_action`` lives in ``demo_study`` (it is another prompt's clean clip).

Parameter motions are changed in parameter space (their joints, if any, are dropped as
stale); joint-only motions in joint space. ``meta["degradation"]`` names what was done.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from motionscope.engine.motion import PARAM_FIELDS, Motion


def _copy(motion: Motion, what: str, **changes) -> Motion:
    meta = dict(motion.meta)
    meta["degradation"] = what
    if motion.has_params and "joints" not in changes:
        changes.update(joints=None, joint_ids=None)
    return dataclasses.replace(motion, meta=meta, **changes)


def jitter(motion: Motion, seed: int = 0, rotation_sigma_rad: float = 0.05, root_sigma_m: float = 0.012) -> Motion:
    """Independent per-frame noise: ``rotation_sigma_rad`` on every axis-angle component of
    the body pose and root orientation, ``root_sigma_m`` on the root translation."""
    rng = np.random.default_rng(seed)
    if motion.has_params:
        noisy = lambda a, s: (a + rng.normal(0.0, s, a.shape)).astype(np.float32)  # noqa: E731
        return _copy(
            motion,
            "jitter",
            body_pose=noisy(motion.body_pose, rotation_sigma_rad),
            global_orient=noisy(motion.global_orient, rotation_sigma_rad / 2),
            transl=noisy(motion.transl, root_sigma_m),
        )
    j = motion.joints + rng.normal(0.0, root_sigma_m, motion.joints.shape).astype(np.float32)
    return _copy(motion, "jitter", joints=j)


def foot_sliding(motion: Motion, amplitude_m: float = 0.25, frequency_hz: float = 0.6) -> Motion:
    """Add a sideways (X) glide of ``amplitude_m`` at ``frequency_hz`` to the whole body: peak
    glide speed is 2*pi*f*A (0.94 m/s by default), above the 0.5 m/s foot-skating threshold."""
    t = np.arange(motion.num_frames) / motion.fps
    glide = np.zeros((motion.num_frames, 3), np.float32)
    glide[:, 0] = amplitude_m * np.sin(2 * np.pi * frequency_hz * t)
    if motion.has_params:
        return _copy(motion, "foot_sliding", transl=motion.transl + glide)
    return _copy(motion, "foot_sliding", joints=motion.joints + glide[:, None, :])


def abrupt_cut(motion: Motion, cut_s: float = 0.8) -> Motion:
    """Remove ``cut_s`` seconds centred on the first action boundary (``meta["segments"]``;
    the clip's middle when there is none), keeping the root's horizontal path continuous, so
    only the pose snaps. Segments are moved to match."""
    n = motion.num_frames
    segments = motion.meta.get("segments") or []
    boundary = int(segments[1][0]) if len(segments) > 1 else n // 2
    half = max(1, int(round(cut_s * motion.fps / 2)))
    lo, hi = max(1, boundary - half), min(n - 1, boundary + half)
    keep = np.r_[0:lo, hi:n]
    removed = hi - lo
    changes = {}
    for name in PARAM_FIELDS + ("joints",):
        arr = getattr(motion, name)
        if arr is not None:
            changes[name] = arr[keep].copy()
    # the root would also teleport across the gap; real generators' cuts mostly snap the pose
    shift = np.zeros(3, np.float32)
    if motion.has_params:
        shift[[0, 2]] = (motion.transl[lo - 1] - motion.transl[hi])[[0, 2]]
        changes["transl"][lo:] += shift
    else:
        shift[[0, 2]] = (motion.joints[lo - 1, 0] - motion.joints[hi, 0])[[0, 2]]
        changes["joints"][lo:] += shift
    out = _copy(motion, "abrupt_cut", **changes)
    if segments:
        moved = []
        for s, e, label in segments:
            s2 = s if s < lo else max(lo, s - removed)
            e2 = e if e <= lo else max(lo, e - removed)
            moved.append((int(s2), int(e2), label))
        out.meta["segments"] = [m for m in moved if m[1] > m[0]]
    out.meta["cut_frame"] = int(lo)
    return out


def penetration(motion: Motion, depth_m: float = 0.15) -> Motion:
    """Lower the whole body by ``depth_m`` (default 15 cm, above the heuristic judge's 10 cm
    "major" penetration), so the feet sink through the floor for the whole clip."""
    drop = np.array([0.0, -depth_m, 0.0], np.float32)
    if motion.has_params:
        return _copy(motion, "penetration", transl=motion.transl + drop)
    return _copy(motion, "penetration", joints=motion.joints + drop)


def missing_action(motion: Motion) -> Motion:
    """Keep only the first action of a composition (``meta["segments"]``, at least two):
    the clip ends where the second action would begin."""
    segments = motion.meta.get("segments") or []
    if len(segments) < 2:
        raise ValueError("missing_action needs a composition (meta['segments'] with two or more actions)")
    end = int(segments[0][1])
    changes = {
        name: getattr(motion, name)[:end].copy()
        for name in PARAM_FIELDS + ("joints",)
        if getattr(motion, name) is not None
    }
    out = _copy(motion, "missing_action", **changes)
    out.meta["segments"] = [list(segments[0])]
    out.meta.pop("transition", None)
    out.meta["shown_actions"] = [segments[0][2]]
    return out
