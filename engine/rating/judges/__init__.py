"""Judges: the Gemini video judge, the physics heuristic judge, and imported assessments."""

from motionscope.engine.rating.judges.base import Assessment, Judge, JudgeError, motion_content_hash

__all__ = ["Assessment", "Judge", "JudgeError", "motion_content_hash"]
