"""The heuristic judge: physical plausibility and transition quality from measurements.

It needs no network and no model. It does **not** judge semantics: whether the motion shows
the requested actions (``correct``) and in the right order (``order``) is beyond what joint
measurements can tell, so those dimensions are reported as ``not_judged`` and the 0-10 score
is the rubric score over ``physical`` (and ``transition`` for a multi-action prompt), rescaled
as ``rubric.py`` describes. A wrong-action clip that moves cleanly scores 10 here.

Decision rules (``HeuristicThresholds``, measures from ``physics.py``):

- ``physical``: each measure is graded ok / minor / major and the worst grade wins:
  foot-skating ratio > 0.10 minor, > 0.30 major; penetration depth > 3 cm minor, > 10 cm
  major; floating ratio > 0.02 minor, > 0.15 major; mean jerk > 150 m/s^3 minor, > 500 m/s^3
  major (the paper's cleanest dataset averages 38 m/s^3, Motion-X 238 m/s^3).
  ``good`` / ``minor_issues`` / ``major_issues`` are the paper rubric's labels for
  ok / minor / major; another rubric maps by position (best, middle, worst label).
- ``transition`` (multi-action prompts): ``abrupt`` if the velocity discontinuity at any
  action boundary is abrupt (``physics.boundary_discontinuities``), else ``seamless``. The
  boundaries come from ``motion.meta["segments"]`` (``(start, end, label)`` triples); without
  them the whole clip is scanned for its worst frame.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Sequence

from motionscope.engine.motion import Motion
from motionscope.engine.rating import physics
from motionscope.engine.rating.judges.base import Assessment, Judge, JudgeError, is_multi_action
from motionscope.engine.rating.rubric import Rubric

OK, MINOR, MAJOR = 0, 1, 2


@dataclass(frozen=True)
class HeuristicThresholds:
    skating_minor: float = 0.10
    skating_major: float = 0.30
    penetration_minor_m: float = 0.03
    penetration_major_m: float = 0.10
    floating_minor: float = 0.02
    floating_major: float = 0.15
    jerk_minor_m_s3: float = 150.0
    jerk_major_m_s3: float = 500.0


def _grade(value: float, minor: float, major: float) -> int:
    return MAJOR if value > major else MINOR if value > minor else OK


class HeuristicJudge(Judge):
    name = "heuristic"
    version = "1"

    def __init__(self, rubric: Rubric | None = None, body_model=None, floor: float = 0.0,
                 thresholds: HeuristicThresholds = HeuristicThresholds(),
                 physics_thresholds: physics.PhysicsThresholds = physics.DEFAULT_THRESHOLDS):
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
            raise JudgeError(f"{motion.meta.get('source', 'motion')}: heuristic judge needs joints "
                             "or a body model to compute them")
        return motion.compute_joints(self.body_model), None

    def assess(self, motion: Motion, prompt: str, actions: Sequence[str]) -> Assessment:
        multi = is_multi_action(actions)
        joints, joint_ids = self._joints(motion)
        segments = motion.meta.get("segments")
        boundaries = [int(s[0]) for s in segments[1:]] if segments else None
        report = physics.measure(joints, motion.fps, joint_ids, boundaries if multi else (),
                                 self.floor, self.physics_thresholds)
        th = self.thresholds
        grades = {
            "foot_skating": _grade(report.foot_skating.ratio, th.skating_minor, th.skating_major),
            "penetration": _grade(report.penetration.max_depth_m, th.penetration_minor_m, th.penetration_major_m),
            "floating": _grade(report.floating.ratio, th.floating_minor, th.floating_major),
            "jerk": _grade(report.mean_jerk_m_s3, th.jerk_minor_m_s3, th.jerk_major_m_s3),
        }
        worst = max(grades.values())
        physical = self.rubric.dimension("physical")
        by_points = sorted(physical.labels, key=lambda lab: -lab.points)
        labels = {"physical": by_points[min(worst, len(by_points) - 1) if worst < MAJOR else -1].key}
        reasons = [f"{k}: {('ok', 'minor', 'major')[g]}" for k, g in grades.items()]
        if multi:
            transition = self.rubric.dimension("transition")
            t_sorted = sorted(transition.labels, key=lambda lab: -lab.points)
            abrupt = any(d.abrupt for d in report.discontinuities)
            labels["transition"] = (t_sorted[-1] if abrupt else t_sorted[0]).key
            peaks = ", ".join(f"{d.peak_m_s:.2f} m/s at frame {d.frame}" for d in report.discontinuities)
            reasons.append(f"transition velocity jump: {peaks or 'none measured'}")
        not_judged = tuple(k for k in self.rubric.keys if k not in labels)
        scored = self.rubric.score(labels, multi, not_judged=not_judged, source="heuristic judge")
        rationale = ("Physics only; semantics (" + ", ".join(not_judged) + ") not judged. "
                     + "; ".join(reasons) + f"; mean jerk {report.mean_jerk_m_s3:.1f} m/s^3, "
                     f"skating ratio {report.foot_skating.ratio:.2f}.")
        return Assessment(judge=self.name, judge_version=self.version, rubric=self.rubric.identity,
                          labels=scored.labels, score=scored.score, not_judged=not_judged,
                          rationale=rationale,
                          details={"measures": report.to_dict(), "grades": grades,
                                   "thresholds": asdict(th), "physics_thresholds": self.physics_thresholds.to_dict()})
