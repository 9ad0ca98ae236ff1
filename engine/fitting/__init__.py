"""Joints -> SMPL-X parameters (paper appendix A.1, and a faster, more accurate default).

``fit_joints`` is the API; ``recipes`` holds every constant; ``history`` the fit-debugger
file format; ``live.LiveFit`` a fit on a worker thread that a screen watches. See each
module's docstring.
"""

from motionscope.engine.fitting.fit import FitResult, fit_joints, fit_joints_batch, paper_objective
from motionscope.engine.fitting.history import FitHistory, history_path, load_history
from motionscope.engine.fitting.live import LiveFit
from motionscope.engine.fitting.recipes import DefaultRecipe, PaperRecipe, get_recipe
from motionscope.engine.fitting.targets import FitInputError

__all__ = [
    "fit_joints",
    "fit_joints_batch",
    "FitResult",
    "paper_objective",
    "FitHistory",
    "load_history",
    "history_path",
    "DefaultRecipe",
    "PaperRecipe",
    "get_recipe",
    "FitInputError",
    "LiveFit",
]
