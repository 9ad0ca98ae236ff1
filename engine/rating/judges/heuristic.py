"""The heuristic judge: physical plausibility and transition quality from measurements.

It needs no network and no model. It does **not** judge semantics: whether the motion shows
the requested actions (``correct``) and in the right order (``order``) is beyond what joint
measurements can tell, so those dimensions are reported as ``not_judged`` and the 0-10 score
is the rubric score over ``physical`` (and ``transition`` for a multi-action prompt), rescaled
as ``rubric.py`` describes. A wrong-action clip that moves cleanly scores 10 here.

Decision rules (``HeuristicThresholds``, measures from ``physics.py``). Every measure is taken
on the clip resampled to ``MEASURE_FPS`` = 30 fps, so the thresholds mean the same for a
120 fps capture and a 20 fps generation (jerk grows with fps^3 on capture noise):

- ``physical``: each measure is graded ok / minor / major and the worst grade wins:
  foot-skating ratio > 0.10 minor, > 0.30 major; penetration depth > 3 cm minor, > 10 cm
  major; floating ratio > 0.02 minor, > 0.15 major; mean jerk > 800 m/s^3 minor, > 2000 m/s^3
  major (per clip: the CMU samples measure 120-175 m/s^3 at 30 fps, clean procedural clips
  40-650 -- vigorous actions such as a cartwheel are legitimately jerkier -- and the demo's
  jitter ~8000; the paper's dataset averages are 38 to 238 m/s^3); a snap inside an action
  (``physics.worst_snap``, away from the action boundaries) is minor.
  ``good`` / ``minor_issues`` / ``major_issues`` are the paper rubric's labels for
  ok / minor / major; another rubric maps by position (best, middle, worst label).
- ``transition`` (multi-action prompts): ``abrupt`` if the velocity discontinuity at any
  action boundary is abrupt (``physics.boundary_discontinuities``), else ``seamless``. The
  boundaries come from ``motion.meta["segments"]`` (``(start, end, label)`` triples); without
  them the whole clip is scanned for its worst frame.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Sequence, TYPE_CHECKING

import numpy as np

from motionscope.engine.motion import Motion
from motionscope.engine.rating import physics
from motionscope.engine.rating.judges.base import Assessment, Judge, JudgeError, is_multi_action
from motionscope.engine.rating.judges.registry import JudgeEntry
from motionscope.engine.rating.rubric import Rubric
from motionscope.engine.stats import measures

if TYPE_CHECKING:
    from motionscope.engine.body_model import BodyModel
    from motionscope.engine.rating.judges.registry import JudgeContext

OK, MINOR, MAJOR = 0, 1, 2
MEASURE_FPS = 30.0


@dataclass(frozen=True)
class HeuristicThresholds:
    skating_minor: float = 0.10
    skating_major: float = 0.30
    penetration_minor_m: float = 0.03
    penetration_major_m: float = 0.10
    floating_minor: float = 0.02
    floating_major: float = 0.15
    jerk_minor_m_s3: float = 800.0
    jerk_major_m_s3: float = 2000.0


def _grade(value: float, minor: float, major: float) -> int:
    """OK, MINOR or MAJOR; a measure the clip is too short for (NaN) is OK: nothing against it."""
    return MAJOR if value > major else MINOR if value > minor else OK


class HeuristicJudge(Judge):
    name = "heuristic"
    version = "1"

    def __init__(
        self,
        rubric: Rubric | None = None,
        body_model: BodyModel | None = None,
        floor: float = 0.0,
        thresholds: HeuristicThresholds = HeuristicThresholds(),
        physics_thresholds: physics.PhysicsThresholds = physics.DEFAULT_THRESHOLDS,
    ):
        """``body_model`` (a ``BodyModel``) turns parameter-only motions into joints."""
        super().__init__(rubric)
        self.body_model = body_model
        self.floor = floor
        self.thresholds = thresholds
        self.physics_thresholds = physics_thresholds
        for key in ("physical", "transition"):
            self.rubric.dimension(key)  # a rubric without them cannot be judged this way

    def _joints(self, motion: Motion):
        if motion.joints is not None:
            return motion.joints, motion.joint_ids
        if self.body_model is None:
            raise JudgeError(
                f"{motion.meta.get('source', 'motion')}: heuristic judge needs joints or a body model to compute them"
            )
        return motion.compute_joints(self.body_model), None

    def assess(self, motion: Motion, prompt: str, actions: Sequence[str]) -> Assessment:
        multi = is_multi_action(actions)
        joints, joint_ids = self._joints(motion)
        segments = motion.meta.get("segments")
        scale = MEASURE_FPS / motion.fps
        boundaries = [int(round(s[0] * scale)) for s in segments[1:]] if segments else None
        joints = measures.resample_joints(joints, motion.fps, MEASURE_FPS)
        report = physics.measure(
            joints, MEASURE_FPS, joint_ids, boundaries if multi else (), self.floor, self.physics_thresholds
        )
        th = self.thresholds
        grades = {
            "foot_skating": _grade(report.foot_skating.ratio, th.skating_minor, th.skating_major),
            "penetration": _grade(report.penetration.max_depth_m, th.penetration_minor_m, th.penetration_major_m),
            "floating": _grade(report.floating.ratio, th.floating_minor, th.floating_major),
            "jerk": _grade(report.mean_jerk_m_s3, th.jerk_minor_m_s3, th.jerk_major_m_s3),
            "snap": MINOR if report.interior is not None and report.interior.snap else OK,
        }
        worst = max(grades.values())
        physical = self.rubric.dimension("physical")
        by_points = sorted(physical.labels, key=lambda lab: -lab.points)
        # ok -> the best label, major -> the worst, minor -> the one in between (or the worst)
        labels = {"physical": by_points[{OK: 0, MINOR: min(1, len(by_points) - 1), MAJOR: -1}[worst]].key}
        reasons = [f"{k}: {('ok', 'minor', 'major')[g]}" for k, g in grades.items()]
        if multi:
            transition = self.rubric.dimension("transition")
            t_sorted = sorted(transition.labels, key=lambda lab: -lab.points)
            abrupt = any(d.abrupt for d in report.discontinuities)
            labels["transition"] = (t_sorted[-1] if abrupt else t_sorted[0]).key
            peaks = ", ".join(f"{d.peak_m_s:.2f} m/s at frame {d.frame}" for d in report.discontinuities)
            reasons.append(f"transition velocity jump: {peaks or 'none measured'}")
        not_judged = tuple(d.key for d in self.rubric.applicable(multi) if d.key not in labels)
        scored = self.rubric.score(labels, multi, not_judged=not_judged, source="heuristic judge")
        rationale = (
            "Physics only; semantics ("
            + ", ".join(not_judged)
            + ") not judged. "
            + "; ".join(reasons)
            + f"; mean jerk {_jerk_text(report.mean_jerk_m_s3)}, "
            f"skating ratio {report.foot_skating.ratio:.2f}."
        )
        return Assessment(
            judge=self.name,
            judge_version=self.version,
            rubric=self.rubric.identity,
            labels=scored.labels,
            score=scored.score,
            not_judged=not_judged,
            rationale=rationale,
            details={
                "measures": report.to_dict(),
                "grades": grades,
                "measured_at_fps": MEASURE_FPS,
                "thresholds": asdict(th),
                "physics_thresholds": self.physics_thresholds.to_dict(),
            },
        )


def _jerk_text(jerk: float) -> str:
    return f"{jerk:.1f} m/s^3" if np.isfinite(jerk) else "not measured (fewer than 4 frames)"


def _make(context: JudgeContext) -> HeuristicJudge:
    return HeuristicJudge(context.rubric)


JUDGE = JudgeEntry(
    "heuristic",
    "physics measurements (foot skating, penetration, floating, jerk, transitions); "
    "no network; does not judge semantics",
    _make,
    needs=frozenset({"joints"}),
)
