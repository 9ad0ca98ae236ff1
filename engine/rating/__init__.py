"""Rating: rubrics and scores, judges, studies and the SQLite rating store, judge-human alignment.

Pure computation and storage: no GL, no viewer. What a judge needs from outside (a body
model, a renderer) is passed in by the caller.
"""

from motionscope.engine.rating.rubric import NOT_APPLICABLE, Rubric, RubricError, RubricScore

__all__ = ["NOT_APPLICABLE", "Rubric", "RubricError", "RubricScore"]
