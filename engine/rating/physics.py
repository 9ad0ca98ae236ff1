"""Physical-plausibility measures of a motion, as plain functions of joint positions.

Every function takes ``joints`` (T, J, 3) in metres, Y up, and the clip's ``fps``; a NaN
marks a missing joint and is ignored. ``joint_ids`` says which SMPL-X joint each column is
(default: columns are SMPL-X ids 0..J-1), so the feet can be found. The floor is the plane
``y = floor`` (0 by default: motionscope's procedural clips and loaders put the ground there).

Definitions and default thresholds (``PhysicsThresholds``), from the motion literature
(``docs/architecture.md``, "Facts that shaped the code"):

- foot skating: a foot joint (ankles and feet, ``skeleton.FOOT_JOINTS``) is *in contact*
  when it is below ``contact_height_m`` = 5 cm above the floor in two consecutive frames; it
  *skates* when, in contact, it moves horizontally faster than ``skate_speed_m_s`` =
  0.5 m/s. The skating ratio is skating foot-frames / contact foot-frames. Contact and
  speed are computed by ``stats.measures.foot_contacts``, the same code ``motionscope stats``
  uses; the judge measures against the floor plane, ``stats`` against the clip's lowest
  foot level (its clips may have a floor offset).
- ground penetration: the lowest joint below the floor; depth in metres, ratio of frames
  more than ``penetration_tolerance_m`` = 2 cm below.
- floating: the lowest joint more than ``float_height_m`` = 15 cm above the floor for a
  stretch longer than ``max_airborne_s`` = 0.8 s (a jump's flight is shorter); ratio of
  frames in such stretches.
- mean jerk: ``stats.measures.mean_jerk``, the third finite difference at the clip's own
  fps, ``|x[t+3] - 3x[t+2] + 3x[t+1] - x[t]| * fps**3`` per joint, averaged over joints and
  frames (m/s^3); NaN (``null`` in ``to_dict``) for a clip shorter than 4 frames.
- velocity discontinuity: per frame, the mean over joints of ``|v[t+1] - v[t]|`` with
  ``v = (x[t+1] - x[t]) * fps`` (m/s: how much the velocity changes in one frame). At an
  action boundary the peak of this within ``boundary_window_s`` = 0.2 s is compared with
  the clip's median: a cut is *abrupt* when the peak exceeds both ``abrupt_jump_m_s`` =
  1.0 m/s and ``abrupt_ratio`` = 2.5 times the median.
- pose snap inside an action: the mean joint speed of one frame step exceeding both its
  neighbours by more than ``snap_spike_m_s`` = 0.8 m/s (``speed_spikes``; at 30 fps, 2.7 cm of
  extra displacement of every joint in one frame). Impacts such as a landing stop the body
  without a spike; clean procedural clips spike <= 0.35 m/s, skipped stretches 1.4-4.3 m/s.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Sequence

import numpy as np

from motionscope.engine.stats import measures


@dataclass(frozen=True)
class PhysicsThresholds:
    contact_height_m: float = 0.05
    skate_speed_m_s: float = 0.5
    penetration_tolerance_m: float = 0.02
    float_height_m: float = 0.15
    max_airborne_s: float = 0.8
    boundary_window_s: float = 0.2
    abrupt_jump_m_s: float = 1.0
    abrupt_ratio: float = 2.5
    snap_spike_m_s: float = 0.8

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


DEFAULT_THRESHOLDS = PhysicsThresholds()


def _check(joints: np.ndarray, fps: float) -> np.ndarray:
    joints = np.asarray(joints, dtype=np.float64)
    if joints.ndim != 3 or joints.shape[2] != 3:
        raise ValueError(f"joints must have shape (T, J, 3), got {joints.shape}")
    if not np.isfinite(fps) or fps <= 0:
        raise ValueError(f"fps must be positive, got {fps}")
    return joints


# ---------------------------------------------------------------------------- measures
@dataclass(frozen=True)
class FootSkating:
    ratio: float  #: skating foot-frames / contact foot-frames (0 with no contact)
    contact_frames: int  #: foot-frames in contact (summed over the foot joints found)
    skating_frames: int
    max_speed_m_s: float  #: fastest horizontal speed of a foot in contact


def foot_skating(
    joints: np.ndarray,
    fps: float,
    joint_ids: Sequence[int] | None = None,
    floor: float = 0.0,
    thresholds: PhysicsThresholds = DEFAULT_THRESHOLDS,
) -> FootSkating:
    """Contact and speed as ``stats`` defines them (``measures.foot_contacts``), against the
    floor plane and this module's thresholds."""
    joints = _check(joints, fps)
    speed, contact = measures.foot_contacts(joints, fps, joint_ids, floor, thresholds.contact_height_m)
    n_contact = int(contact.sum())
    if not n_contact:
        return FootSkating(0.0, 0, 0, 0.0)
    skating = int((speed[contact] > thresholds.skate_speed_m_s).sum())
    return FootSkating(
        ratio=skating / n_contact,
        contact_frames=n_contact,
        skating_frames=skating,
        max_speed_m_s=float(speed[contact].max()),
    )


def lowest_height(joints: np.ndarray, floor: float = 0.0) -> np.ndarray:
    """(T,) height of the lowest joint above the floor per frame (NaN where all are missing)."""
    joints = np.asarray(joints, dtype=np.float64)
    heights = joints[:, :, 1] - floor
    out = np.full(joints.shape[0], np.nan)
    has = np.isfinite(heights).any(axis=1)
    out[has] = np.nanmin(heights[has], axis=1)
    return out


@dataclass(frozen=True)
class GroundPenetration:
    max_depth_m: float  #: deepest the lowest joint goes below the floor (0 if never)
    ratio: float  #: frames more than the tolerance below the floor / frames


def ground_penetration(
    joints: np.ndarray, fps: float, floor: float = 0.0, thresholds: PhysicsThresholds = DEFAULT_THRESHOLDS
) -> GroundPenetration:
    joints = _check(joints, fps)
    low = lowest_height(joints, floor)
    low = low[np.isfinite(low)]
    if low.size == 0:
        return GroundPenetration(0.0, 0.0)
    return GroundPenetration(
        max_depth_m=float(max(0.0, -low.min())), ratio=float(np.mean(low < -thresholds.penetration_tolerance_m))
    )


@dataclass(frozen=True)
class Floating:
    ratio: float  #: frames in airborne stretches longer than max_airborne_s / frames
    longest_airborne_s: float


def floating(
    joints: np.ndarray, fps: float, floor: float = 0.0, thresholds: PhysicsThresholds = DEFAULT_THRESHOLDS
) -> Floating:
    joints = _check(joints, fps)
    low = lowest_height(joints, floor)
    airborne = np.nan_to_num(low, nan=0.0) > thresholds.float_height_m
    runs = _runs(airborne)
    longest = max((n for _, n in runs), default=0)
    too_long = sum(n for _, n in runs if n / fps > thresholds.max_airborne_s)
    return Floating(ratio=float(too_long / len(low)) if len(low) else 0.0, longest_airborne_s=longest / fps)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, length) of every run of True."""
    out, start = [], None
    for i, m in enumerate(mask):
        if m and start is None:
            start = i
        elif not m and start is not None:
            out.append((start, i - start))
            start = None
    if start is not None:
        out.append((start, len(mask) - start))
    return out


def velocity_change(joints: np.ndarray, fps: float) -> np.ndarray:
    """(T-2,) mean over joints of |v[t+1] - v[t]| in m/s, entry t for the change at frame t+1."""
    joints = _check(joints, fps)
    if joints.shape[0] < 3:
        return np.zeros(0)
    vel = np.diff(joints, axis=0) * fps
    change = np.linalg.norm(np.diff(vel, axis=0), axis=-1)
    with np.errstate(all="ignore"):
        out = np.nanmean(change, axis=1)
    return np.nan_to_num(out, nan=0.0)


@dataclass(frozen=True)
class Discontinuity:
    frame: int  #: the boundary frame checked (or the frame of the peak for a scan)
    peak_m_s: float  #: largest one-frame velocity change near it
    median_m_s: float  #: the clip's median one-frame velocity change
    abrupt: bool


def boundary_discontinuities(
    joints: np.ndarray, fps: float, boundaries: Sequence[int] | None, thresholds: PhysicsThresholds = DEFAULT_THRESHOLDS
) -> list[Discontinuity]:
    """One ``Discontinuity`` per boundary frame (where one action hands over to the next).

    With ``boundaries=None`` (not known) the whole clip is scanned and the single worst frame
    is reported, so a cut anywhere is still found.
    """
    change = velocity_change(joints, fps)
    if change.size == 0:
        return []
    median = float(np.median(change))

    def judge(frame: int, peak: float) -> Discontinuity:
        abrupt = peak > thresholds.abrupt_jump_m_s and peak > thresholds.abrupt_ratio * max(median, 1e-9)
        return Discontinuity(frame, peak, median, bool(abrupt))

    if boundaries is None:
        t = int(np.argmax(change))
        return [judge(t + 1, float(change[t]))]
    half = max(1, int(round(thresholds.boundary_window_s * fps)))
    out = []
    for b in boundaries:
        lo, hi = max(0, b - 1 - half), min(change.size, b - 1 + half + 1)
        peak = float(change[lo:hi].max()) if hi > lo else 0.0
        out.append(judge(int(b), peak))
    return out


def speed_spikes(joints: np.ndarray, fps: float) -> np.ndarray:
    """(T-1,) how far the mean joint speed between frames t and t+1 exceeds both neighbouring
    speeds (m/s; 0 padding at the ends). A pose snap moves every joint in one frame and then
    stops: a spike. An impact (a landing) only drops the speed, so it does not spike."""
    joints = _check(joints, fps)
    if joints.shape[0] < 2:
        return np.zeros(0)
    with np.errstate(all="ignore"):
        speed = np.nan_to_num(np.nanmean(np.linalg.norm(np.diff(joints, axis=0), axis=-1), axis=1) * fps)
    padded = np.pad(speed, 1)
    return speed - np.maximum(padded[:-2], padded[2:])


@dataclass(frozen=True)
class Snap:
    frame: int  #: the frame the pose jumps to
    spike_m_s: float  #: its speed spike (``speed_spikes``)
    snap: bool  #: spike above ``snap_spike_m_s``


def worst_snap(
    joints: np.ndarray, fps: float, exclude: Sequence[int] = (), thresholds: PhysicsThresholds = DEFAULT_THRESHOLDS
) -> Snap | None:
    """The largest speed spike in the clip, except within ``boundary_window_s`` of the
    ``exclude`` frames (action boundaries, judged on their own): a pose snap inside an action,
    e.g. a skipped stretch. None for clips shorter than 2 frames."""
    spikes = speed_spikes(joints, fps)
    if spikes.size == 0:
        return None
    half = max(1, int(round(thresholds.boundary_window_s * fps)))
    for b in exclude:
        spikes[max(0, b - 1 - half) : max(0, b + half)] = -np.inf
    if not np.isfinite(spikes).any():
        return None
    t = int(np.argmax(spikes))
    return Snap(t + 1, float(spikes[t]), bool(spikes[t] > thresholds.snap_spike_m_s))


@dataclass(frozen=True)
class PhysicsReport:
    """All measures for one clip (what the heuristic judge decides from)."""

    foot_skating: FootSkating
    penetration: GroundPenetration
    floating: Floating
    mean_jerk_m_s3: float  #: NaN when the clip is too short to have one (< 4 frames)
    discontinuities: list[Discontinuity]
    #: the worst pose snap away from the checked boundaries (None when not measured)
    interior: Snap | None = None

    def to_dict(self) -> dict:
        return {
            "foot_skating": asdict(self.foot_skating),
            "penetration": asdict(self.penetration),
            "floating": asdict(self.floating),
            "mean_jerk_m_s3": (float(self.mean_jerk_m_s3) if np.isfinite(self.mean_jerk_m_s3) else None),
            "discontinuities": [asdict(d) for d in self.discontinuities],
            "interior": asdict(self.interior) if self.interior else None,
        }


def measure(
    joints: np.ndarray,
    fps: float,
    joint_ids: Sequence[int] | None = None,
    boundaries: Sequence[int] | None = (),
    floor: float = 0.0,
    thresholds: PhysicsThresholds = DEFAULT_THRESHOLDS,
) -> PhysicsReport:
    """Every measure above for one clip. ``boundaries=()`` checks no boundary; ``None`` scans
    the whole clip for its worst frame (and then no separate interior snap is measured)."""
    return PhysicsReport(
        foot_skating=foot_skating(joints, fps, joint_ids, floor, thresholds),
        penetration=ground_penetration(joints, fps, floor, thresholds),
        floating=floating(joints, fps, floor, thresholds),
        mean_jerk_m_s3=measures.mean_jerk(_check(joints, fps), fps),
        discontinuities=boundary_discontinuities(joints, fps, boundaries, thresholds) if boundaries != () else [],
        interior=worst_snap(joints, fps, boundaries, thresholds) if boundaries is not None else None,
    )
