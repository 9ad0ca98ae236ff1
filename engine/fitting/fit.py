"""``fit_joints``: target joint positions -> SMPL-X parameters, with either recipe.

    result = fit_joints(joints, joint_ids, fps=30, body_model=body)        # default recipe
    result = fit_joints(joints, joint_ids, fps=30, body_model=body, recipe="paper")
    motion = result.to_motion()                                            # a Motion with params

The body model is passed in (engine code never looks it up); ``device`` moves it there.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Sequence, TYPE_CHECKING

import numpy as np
import torch

from motionscope.engine.fitting.gauss_newton import LevenbergMarquardt, PoseState
from motionscope.engine.fitting.history import FitHistory
from motionscope.engine.fitting.init import analytic_init
from motionscope.engine.fitting.losses import mpjpe, paper_loss, per_frame_joint_error, per_joint_error
from motionscope.engine.fitting.paper import fit_paper
from motionscope.engine.fitting.recipes import DefaultRecipe, PaperRecipe, get_recipe
from motionscope.engine.fitting.shape import rest_offsets, solve_betas, solve_bone_lengths
from motionscope.engine.fitting.targets import POSED_JOINTS, FitTargets, prepare_targets
from motionscope.engine.motion import Motion
from motionscope.engine.rotations import matrix_to_axis_angle
from motionscope.engine.skeleton import NUM_JOINTS, SMPLX_JOINT_NAMES, SMPLX_PARENTS

if TYPE_CHECKING:
    from motionscope.engine.body_model import BodyModel
    from motionscope.engine.fitting.recipes import Recipe

Tensor = torch.Tensor


@dataclass
class FitResult:
    """A fitted sequence. Arrays are numpy float32; errors in metres.

    global_orient (T, 3), transl (T, 3), body_pose (T, 63) axis-angle; betas (S,) or None;
    joints (T, 55, 3) the body's joints for these parameters; fit_joint_ids (F,) the joints
    the loss used; per_joint_error (F,) mean error of each over the frames it was observed;
    mpjpe the mean over all observed (frame, joint) entries. With ``lowpass_hz`` the errors
    are to the low-passed targets the fit saw, and ``input_mpjpe`` is to the joints as given.
    With bone lengths fitted, ``bone_length_changes`` (55,) metres per bone (indexed by the
    bone's child joint), the errors are those of the fitted skeleton, and ``body_mpjpe`` that
    of ``joints``, the body's own skeleton posed by the parameters.
    """

    global_orient: np.ndarray
    transl: np.ndarray
    body_pose: np.ndarray
    betas: np.ndarray | None
    joints: np.ndarray
    fps: float
    fit_joint_ids: tuple[int, ...]
    per_joint_error: np.ndarray
    mpjpe: float
    iterations: int
    seconds: float
    recipe: str
    settings: dict[str, Any]
    losses: dict[str, float]
    fit_shape: bool = False
    lowpass_hz: float | None = None
    input_mpjpe: float | None = None
    bone_length_changes: np.ndarray | None = None
    body_mpjpe: float | None = None
    history: FitHistory | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    #: [first, last] (inclusive) runs of frames where every fitting joint was missing: their
    #: pose is interpolated from the frames around them, not fitted to anything.
    empty_frame_ranges: list[tuple[int, int]] = field(default_factory=list)

    def to_motion(self, meta: dict | None = None) -> Motion:
        """The fit as a ``Motion`` in parameter form (with the fit report in ``meta['fit']``)."""
        m = dict(self.meta if meta is None else meta)
        m["fit"] = self.report()
        return Motion(
            fps=self.fps,
            global_orient=self.global_orient,
            transl=self.transl,
            body_pose=self.body_pose,
            betas=self.betas,
            meta=m,
        )

    def report(self) -> dict[str, Any]:
        """JSON-ready summary: errors in millimetres, iterations, seconds, recipe settings."""
        extra: dict[str, Any] = (
            {} if self.input_mpjpe is None else {"input_mpjpe_mm": round(float(self.input_mpjpe) * 1e3, 4)}
        )
        if self.bone_length_changes is not None:
            extra["body_mpjpe_mm"] = round(float(self.body_mpjpe) * 1e3, 4)
            extra["bone_length_change_cm"] = {
                f"{SMPLX_JOINT_NAMES[SMPLX_PARENTS[j]]}-{SMPLX_JOINT_NAMES[j]}": round(float(c) * 100, 2)
                for j, c in enumerate(self.bone_length_changes)
                if c != 0
            }
        return {
            "recipe": self.recipe,
            "settings": {k: list(v) if isinstance(v, tuple) else v for k, v in self.settings.items()},
            "frames": int(self.joints.shape[0]),
            "fps": float(self.fps),
            "mpjpe_mm": round(float(self.mpjpe) * 1e3, 4),
            "per_joint_error_mm": {
                SMPLX_JOINT_NAMES[j]: round(float(e) * 1e3, 4)
                for j, e in zip(self.fit_joint_ids, self.per_joint_error, strict=True)
            },
            "fit_joint_ids": list(self.fit_joint_ids),
            "iterations": int(self.iterations),
            "seconds": round(float(self.seconds), 4),
            "losses": self.losses,
            "fit_shape": bool(self.fit_shape),
            "lowpass_hz": self.lowpass_hz,
            "fit_bones": self.bone_length_changes is not None,
            "frames_without_joints": sum(b - a + 1 for a, b in self.empty_frame_ranges),
            "frames_without_joints_ranges": [[int(a), int(b)] for a, b in self.empty_frame_ranges],
            **extra,
        }


def _fit_default(
    body: BodyModel,
    targets: FitTargets,
    fps: float,
    recipe: DefaultRecipe,
    fit_shape: bool,
    betas: Tensor | None,
    history: FitHistory | None,
    pair_mask: Tensor | None = None,
    fit_bones: bool = False,
) -> dict:
    dtype, device = targets.joints.dtype, targets.joints.device
    if fit_shape and betas is None:
        betas = torch.zeros(body.num_betas, dtype=dtype, device=device)
    rest = body.rest_joints(betas)[0]
    rotmats, transl = analytic_init(targets, rest)
    state = PoseState(body, rotmats, transl, betas)
    length_changes = torch.zeros(NUM_JOINTS, dtype=dtype, device=device)
    solver = LevenbergMarquardt(
        targets, fps, recipe.angvel_weight, recipe.damping, recipe.max_step, pair_mask, recipe.pose_prior
    )
    fit_idx = list(targets.fit_ids)

    def losses_of(r: Tensor, e: Tensor, st: PoseState) -> dict[str, float]:
        data = float((r**2).sum())
        smooth = float(recipe.angvel_weight * (e**2).sum())
        prior = float(solver.prior_cost(st).sum())
        return {"total": data + smooth + prior, "joint_sse": data, "angvel_sse": smooth, "pose_prior": prior}

    def record(it: int, st: PoseState, r: Tensor, e: Tensor):
        if history is not None:
            pred = st.joints[:, fit_idx]
            history.maybe_record(
                it, pred, per_frame_joint_error(pred, targets.joints, targets.mask), losses_of(r, e, st)
            )

    def reshape(it: int, st: PoseState) -> bool:
        nonlocal length_changes  # the bone lengths behind st.rest_offsets
        if not (fit_shape or fit_bones) or it > recipe.shape_iterations:
            return False
        # With bone lengths, betas are solved in the first rounds only: afterwards the two
        # trade off (measured: a worse pose on the body's own skeleton than lengths alone).
        if fit_shape and not (fit_bones and it > 0):
            st.betas, st.transl = solve_betas(
                body, targets, st.global_rotmats, st.joints, st.transl, st.betas, recipe.betas_prior, recipe.betas_limit
            )
            st.update_kinematics()
        if fit_bones:
            rest = body.rest_joints(st.betas)[0]
            length_changes, st.transl = solve_bone_lengths(
                rest, targets, st.global_rotmats, st.joints, st.transl, length_changes, recipe.bone_prior
            )
            st.rest_offsets = rest_offsets(rest, length_changes)
            st.update_kinematics()
        return True

    # A first skeleton from the initial pose, then re-initialise with it; bone lengths take a
    # few rounds (each pose makes the next lengths better), so they get recipe.bone_rounds.
    for _ in range(recipe.bone_rounds if fit_bones else 1 if fit_shape else 0):
        reshape(0, state)
        rest = body.rest_joints(state.betas)[0]
        rotmats, _ = analytic_init(targets, rest if state.rest_offsets is None else rest + state.rest_offsets)
        state.rotmats = rotmats
        state.update_kinematics()
    iterations = solver.run(state, recipe.iterations, recipe.tolerance, on_iteration=record, between_iterations=reshape)
    r, e = solver.residuals(state)
    g = matrix_to_axis_angle(state.rotmats)  # (T, 22, 3)
    out = {
        "global_orient": g[:, 0],
        "transl": state.transl,
        "body_pose": g[:, 1:].reshape(-1, 63),
        "betas": state.betas,
        "joints": state.joints,
        "losses": losses_of(r, e, state),
        "iterations": iterations,
    }
    if fit_bones:  # what was fitted, and the joints of the parameters on the body's own skeleton
        out["fitted_joints"] = state.joints
        out["bone_length_changes"] = length_changes
        state.rest_offsets = None
        state.update_kinematics()
        out["joints"] = state.joints
    return out


def fit_joints(
    target_joints: np.ndarray,
    joint_ids: Sequence[int],
    fps: float,
    body_model: BodyModel,
    recipe: str | Recipe = "default",
    fit_shape: bool = False,
    mask: np.ndarray | None = None,
    device: torch.device | str | None = None,
    history: bool | FitHistory | None = None,
    betas: Tensor | None = None,
    lowpass_hz: float | None = None,
    fit_bones: bool = False,
    **recipe_overrides: Any,
) -> FitResult:
    """Fit SMPL-X parameters (global_orient, transl, body_pose, optionally betas) to joints.

    Args:
        target_joints: (T, J, 3) metres, Y up; NaN marks a missing joint in a frame.
        joint_ids: (J,) SMPL-X joint id of each column (see ``engine.skeleton``).
        fps: frame rate (> 0); the angular-velocity term's time step is 1 / fps.
        body_model: a ``BodyModel``; moved to ``device`` when one is given.
        recipe: ``"default"``, ``"paper"`` or a recipe instance; ``recipe_overrides`` replace
            its fields (e.g. ``iterations=50``).
        fit_shape: also fit betas (for joints from another body or skeleton).
        fit_bones: default recipe: also fit the skeleton's bone lengths (for joints of another
            skeleton, ``shape.solve_bone_lengths``). The parameters are for the body's own
            skeleton: ``joints`` are that body's, and ``body_mpjpe`` their error, while
            ``mpjpe`` is the error of the skeleton that was fitted.
        mask: optional (T, J) bool, False = ignore that entry.
        device: ``"cpu"``, ``"cuda"``... (default: the body model's device).
        history: True (or a ``FitHistory``) to record the optimisation for the fit debugger.
        betas: a fixed shape (S,) to fit with; with ``fit_shape``, the starting shape.
        lowpass_hz: low-pass the targets over time at this cut-off first (zero-phase
            Butterworth, ``targets.lowpass``), for noisy joints; None (default) fits them as
            given. The fit debugger's targets are then the filtered ones.
    Returns:
        ``FitResult``.
    """
    recipe = get_recipe(recipe, **recipe_overrides)
    _check_fps(fps)
    if device is not None:
        body_model = body_model.to(device)
    dev, dtype = body_model.v_template.device, body_model.v_template.dtype
    start = time.perf_counter()
    targets = prepare_targets(target_joints, joint_ids, mask, recipe.fit_joint_ids, dev, dtype, lowpass_hz, fps)
    if betas is not None:
        betas = torch.as_tensor(np.asarray(betas, dtype=np.float32), dtype=dtype, device=dev).reshape(-1)
        betas = torch.nn.functional.pad(betas, (0, max(0, body_model.num_betas - len(betas))))[: body_model.num_betas]
    if history is True:
        history = FitHistory(targets.num_frames, targets.fit_ids, recipe.max_iterations, float(fps), recipe=recipe.name)
    elif history is False:
        history = None
    if history is not None:
        history.target = np.where(targets.mask.cpu().numpy()[..., None], targets.joints.cpu().numpy(), np.nan)
    out = _optimise(body_model, targets, float(fps), recipe, fit_shape, betas, history, None, fit_bones)
    if history is not None:
        history.finish()
    seconds = time.perf_counter() - start
    result = _result(out, targets, slice(None), float(fps), recipe, fit_shape, seconds, history)
    if lowpass_hz is not None:
        _add_input_error(result, target_joints, joint_ids, mask, lowpass_hz, dev, dtype)
    return result


def _add_input_error(
    result: FitResult,
    target_joints: np.ndarray,
    joint_ids: Sequence[int],
    mask: np.ndarray | None,
    lowpass_hz: float,
    device: torch.device | str | None,
    dtype: torch.dtype,
) -> None:
    """Record the cut-off and the error to the unfiltered input (what noise the filter removed
    shows there; the fit's own errors are to the filtered targets)."""
    given = prepare_targets(target_joints, joint_ids, mask, result.fit_joint_ids, device, dtype)
    pred = torch.as_tensor(result.joints[:, list(given.fit_ids)], dtype=dtype, device=device)
    result.lowpass_hz = float(lowpass_hz)
    result.input_mpjpe = float(mpjpe(pred, given.joints, given.mask))


def _check_fps(fps: float) -> None:
    if not (isinstance(fps, (int, float, np.number)) and np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a positive number, got {fps!r}")


def _optimise(
    body: BodyModel,
    targets: FitTargets,
    fps: float,
    recipe: Recipe,
    fit_shape: bool,
    betas: Tensor | None,
    history: FitHistory | None,
    pair_mask: Tensor | None,
    fit_bones: bool = False,
) -> dict:
    if isinstance(recipe, PaperRecipe):
        if fit_bones:
            raise ValueError("fit_bones: only the default recipe fits bone lengths (the paper's has none)")
        return fit_paper(body, targets, fps, recipe, fit_shape, betas, history, pair_mask)
    if isinstance(recipe, DefaultRecipe):
        with torch.no_grad():
            return _fit_default(body, targets, fps, recipe, fit_shape, betas, history, pair_mask, fit_bones)
    raise TypeError(f"unknown recipe type {type(recipe).__name__}")


def _result(
    out: dict,
    targets: FitTargets,
    frames: slice,
    fps: float,
    recipe: Recipe,
    fit_shape: bool,
    seconds: float,
    history: FitHistory | None,
) -> FitResult:
    """The ``FitResult`` of frames ``frames`` of an optimisation output."""
    np32 = lambda x: None if x is None else x.detach().cpu().numpy().astype(np.float32)
    fit_idx = list(targets.fit_ids)
    pred = out.get("fitted_joints", out["joints"])[frames][:, fit_idx]
    tgt, mask = targets.joints[frames], targets.mask[frames]
    bones = {}
    with torch.no_grad():
        pje = per_joint_error(pred, tgt, mask)
        err = float(mpjpe(pred, tgt, mask))
        if "bone_length_changes" in out:
            bones = {
                "bone_length_changes": np32(out["bone_length_changes"]),
                "body_mpjpe": float(mpjpe(out["joints"][frames][:, fit_idx], tgt, mask)),
            }
    return FitResult(
        **bones,
        global_orient=np32(out["global_orient"][frames]),
        transl=np32(out["transl"][frames]),
        body_pose=np32(out["body_pose"][frames]),
        betas=np32(out["betas"]),
        joints=np32(out["joints"][frames]),
        fps=fps,
        fit_joint_ids=targets.fit_ids,
        per_joint_error=np32(pje),
        mpjpe=err,
        iterations=int(out["iterations"]),
        seconds=seconds,
        recipe=recipe.name,
        settings=recipe.settings(),
        losses=out["losses"],
        fit_shape=bool(fit_shape),
        history=history,
        empty_frame_ranges=frame_runs(~mask.any(dim=1).cpu().numpy()),
    )


def frame_runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """[first, last] (inclusive) index of each run of True in a (T,) bool array."""
    flags = np.asarray(flags, bool)
    edges = np.diff(np.concatenate([[0], flags.astype(np.int8), [0]]))
    return [(int(a), int(b) - 1) for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True)]


def fit_joints_batch(
    sequences: Sequence[tuple[np.ndarray, Sequence[int], float]],
    body_model: BodyModel,
    recipe: str | Recipe = "default",
    device: torch.device | str | None = None,
    lowpass_hz: float | None = None,
    **recipe_overrides: Any,
) -> list[FitResult]:
    """Fit many sequences in few optimisations: the frames of sequences that share their
    fitting joints and fps are concatenated (the angular-velocity term is cut between
    sequences, so each result equals fitting it alone up to the stopping rule) -- on a GPU
    this turns thousands of short clips into a few large batches.

    Args:
        sequences: iterable of ``(target_joints (T, J, 3), joint_ids, fps)`` tuples.
        body_model, recipe, device, lowpass_hz, recipe_overrides: as in ``fit_joints`` (no
            shape fit: betas are per sequence; use ``fit_joints`` for ``fit_shape``).
    Returns:
        one ``FitResult`` per sequence, in order; ``seconds`` is the batch's time shared out
        by frame count.
    """
    recipe = get_recipe(recipe, **recipe_overrides)
    if device is not None:
        body_model = body_model.to(device)
    dev, dtype = body_model.v_template.device, body_model.v_template.dtype
    sequences = list(sequences)
    prepared = []
    for joints, joint_ids, fps in sequences:
        _check_fps(fps)
        prepared.append(
            (prepare_targets(joints, joint_ids, None, recipe.fit_joint_ids, dev, dtype, lowpass_hz, fps), float(fps))
        )
    groups: dict[tuple, list[int]] = {}
    for i, (tg, fps) in enumerate(prepared):
        groups.setdefault((tg.fit_ids, fps), []).append(i)
    results: list[FitResult | None] = [None] * len(prepared)
    for (fit_ids, fps), members in groups.items():
        start = time.perf_counter()
        parts = [prepared[i][0] for i in members]
        lengths = [p.num_frames for p in parts]
        targets = FitTargets(
            joints=torch.cat([p.joints for p in parts]),
            mask=torch.cat([p.mask for p in parts]),
            filled=torch.cat([p.filled for p in parts]),
            fit_ids=fit_ids,
        )
        pair_mask = torch.ones(max(sum(lengths) - 1, 0), dtype=torch.bool, device=dev)
        bounds = np.cumsum(lengths)
        pair_mask[torch.as_tensor(bounds[:-1] - 1, device=dev)] = False
        out = _optimise(body_model, targets, fps, recipe, False, None, None, pair_mask)
        seconds = time.perf_counter() - start
        for i, n, end in zip(members, lengths, bounds, strict=True):
            results[i] = _result(
                out, targets, slice(int(end - n), int(end)), fps, recipe, False, seconds * n / sum(lengths), None
            )
    if lowpass_hz is not None:
        for result, (joints, joint_ids, _) in zip(results, sequences, strict=True):
            _add_input_error(result, joints, joint_ids, None, lowpass_hz, dev, dtype)
    return results


def paper_objective(
    result: FitResult,
    target_joints: np.ndarray,
    joint_ids: Sequence[int],
    body_model: BodyModel,
    angvel_weight: float = 0.03,
    mask: np.ndarray | None = None,
) -> dict[str, float]:
    """The paper's loss terms evaluated on a finished fit (to compare recipes on one scale)."""
    dev, dtype = body_model.v_template.device, body_model.v_template.dtype
    targets = prepare_targets(target_joints, joint_ids, mask, result.fit_joint_ids, dev, dtype)
    as_t = lambda a: torch.as_tensor(a, dtype=dtype, device=dev)
    with torch.no_grad():
        rot = body_model.full_pose_matrices(as_t(result.global_orient), as_t(result.body_pose))
        joints = as_t(result.joints)[:, list(targets.fit_ids)]
        out = paper_loss(joints, targets.joints, targets.mask, rot[:, : len(POSED_JOINTS)], result.fps, angvel_weight)
    return {k: float(v) for k, v in out.items()}
