"""Fitting recipes: every constant of a fit, named, with its default, overridable.

- ``PaperRecipe``: appendix A.1 as written. Kabsch of joints 0, 1, 2 for global_orient and
  transl (minus the pelvis shift), body_pose from zero; Adam, lr 1e-3, 300 iterations on
  global_orient (axis-angle), transl and body_pose; loss = joint MSE over the 28 joints of
  Table A1 + 0.03 x angular velocity. All frames together.
- ``DefaultRecipe``: the same two loss terms in least-squares form, an analytic
  initialisation of every joint rotation from bone directions, then a few
  Levenberg-Marquardt iterations with an analytic, tree-structured Jacobian
  (``gauss_newton.py``). Far more accurate and much faster (``benchmarks/bench_fit.py``).

``get_recipe("paper", iterations=100)`` returns a recipe with overrides applied.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from motionscope.engine.fitting.init import PAPER_KABSCH_JOINTS
from motionscope.engine.skeleton import FIT_JOINTS_28


class _Settings:
    """What the fitter, the history and the live fit read of any recipe (both are frozen
    dataclasses with ``name``, ``iterations`` and ``fit_joint_ids``)."""

    iterations: int

    @property
    def max_iterations(self) -> int:
        """The iteration budget (the history sizes its records by it)."""
        return self.iterations

    def settings(self) -> dict[str, Any]:
        """Every constant by name, as written into a fit's report and history."""
        return dataclasses.asdict(self)  # type: ignore[call-overload]  # subclasses are dataclasses


@dataclass(frozen=True)
class PaperRecipe(_Settings):
    """Appendix A.1. Units: lr per step on axis-angle radians and metres; angvel in rad/s."""

    name: str = "paper"
    iterations: int = 300
    lr: float = 1e-3
    angvel_weight: float = 0.03
    kabsch_joints: tuple[int, ...] = PAPER_KABSCH_JOINTS
    fit_joint_ids: tuple[int, ...] = FIT_JOINTS_28


@dataclass(frozen=True)
class DefaultRecipe(_Settings):
    """Analytic initialisation + Levenberg-Marquardt.

    angvel_weight: weight (m^2 s^2) of the squared angular velocity (rad/s) against squared
        joint error (m^2), per frame pair and joint. At 1e-6 a joint turning steadily at
        5 rad/s costs as much as 5 mm of error; it keeps directions nothing observes
        smooth and damps noise without biasing noise-free fits by more than ~0.1 mm.
    iterations: at most this many LM iterations; stops early when the cost's relative
        decrease is below ``tolerance``.
    damping: initial Marquardt factor; max_step: cap on a joint's rotation per step (rad).
    betas_prior: with ``fit_shape``, ridge weight (m^2 per frame) pulling betas to 0 (betas
        are in standard deviations); weak, so plausible shapes are recovered unbiased.
    betas_limit: with ``fit_shape``, the ridge is raised (x3 at a time) until no beta exceeds
        this many standard deviations: joints of another skeleton (CMU) place hips and spine
        differently, and unbounded betas absorb that (-6 height, +7 hip width).
    shape_iterations: with ``fit_shape``, re-solve betas after each of the first this many
        iterations (joints are linear in betas with the rotations held).
    pose_prior: weight (m^2 / rad^2) of each body joint's squared rotation angle (root
        excluded): it settles what joint positions leave open. The default 1e-5 adds about
        0.02 mm to noise-free SMPL-X fits. Joints of another skeleton need more: CMU's torso
        is about 40 cm from hip to head against SMPL-X's 65 cm, and an exact fit folds the
        spine to match it; with ``fit_shape`` and 1e-3 the spine stays within ~0.2-0.5 rad
        and the error is lower than without shape (``motionscope fit --help``).
    bone_prior: with ``fit_bones``, ridge weight (m^2 per frame per m^2) on the bones' length
        changes (``shape.solve_bone_lengths``); weak: a length is identified by the data.
    bone_rounds: with ``fit_bones``, rounds of (solve lengths, re-initialise the pose) before
        the iterations, which also re-solve them (up to ``shape_iterations``).
    """

    name: str = "default"
    iterations: int = 4
    tolerance: float = 1e-3
    angvel_weight: float = 1e-6
    damping: float = 1e-3
    max_step: float = 0.5
    betas_prior: float = 1e-5
    betas_limit: float = 3.0
    shape_iterations: int = 6
    pose_prior: float = 1e-5
    bone_prior: float = 1e-3
    bone_rounds: int = 4
    fit_joint_ids: tuple[int, ...] = FIT_JOINTS_28


RECIPES = {"default": DefaultRecipe, "paper": PaperRecipe}
Recipe = PaperRecipe | DefaultRecipe


def get_recipe(recipe: str | Recipe = "default", **overrides: Any) -> Recipe:
    """A recipe by name (``'default'``, ``'paper'``) or instance, with field overrides."""
    if isinstance(recipe, str):
        if recipe not in RECIPES:
            raise ValueError(f"unknown recipe '{recipe}' (choose from {', '.join(RECIPES)})")
        chosen: Recipe = RECIPES[recipe]()
    else:
        chosen = recipe
    unknown = set(overrides) - {f.name for f in dataclasses.fields(chosen)}
    if unknown:
        raise ValueError(f"recipe '{chosen.name}' has no setting(s) {sorted(unknown)}")
    return dataclasses.replace(chosen, **overrides) if overrides else chosen
