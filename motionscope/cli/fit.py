"""``motionscope fit INPUT... --out DIR``: joint positions -> SMPL-X parameters, many files.

Each input (a joint file, a BVH, or a folder searched for *.npz, *.npy and *.bvh) is fitted
and written to ``DIR/<input stem>.npz``: the SMPL-X parameter npz of ``motionscope.engine.io``
(global_orient, transl, body_pose, betas with ``--fit-shape``, fps) whose ``meta_json``
holds the fit report under ``"fit"``: mean and per-joint error (mm), iterations, seconds,
recipe and all its settings. ``--history`` also writes ``DIR/<stem>.history.npz`` for the
viewer's fit debugger (format: ``motionscope.engine.fitting.history``).

At scale: outputs are written atomically, and a rerun skips inputs whose output is
complete and up to date: newer than the input, and made the same way (its report records
the recipe and its settings, --fit-shape, --fit-bones, --lowpass, the body model's content
hash, --fps and --input-format; any change refits), so an interrupted job just runs again.
Frames in which every fitting joint is missing are interpolated, not fitted: the report
counts them (``frames_without_joints``) and names their ranges. ``--shard K/N`` (K = 0..N-1) takes every
N-th of the sorted inputs, starting at the K-th: N jobs given the same input list convert
disjoint parts that together cover it, e.g. a SLURM array with
``--shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT``. A bad input is reported and
skipped; the run goes on and exits with status 1 at the end, listing what failed.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from motionscope.cli.common import (
    UserError,
    add_bvh_arguments,
    add_body_model_argument,
    add_threads_argument,
    body_model_from_args,
    bvh_options,
    log,
    print_json,
    use_threads,
)

INPUT_SUFFIXES = (".npz", ".npy", ".bvh")
#: What joints of another skeleton need: its bones have other lengths (CMU's torso is about
#: 40 cm hip to head against SMPL-X's 65 cm), and a fit on SMPL-X's own bones folds the spine
#: to match them.
FOREIGN_SKELETON_HINT = "--fit-bones --pose-prior 1e-3"
FIT_INPUT_FORMATS = ("auto", "smplx55", "smplx28", "humanml22", "joints", "bvh", "params", "amass", "smplx85")


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "fit",
        help="fit SMPL-X parameters to joint positions (joint files, BVH), in bulk",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "inputs", nargs="+", metavar="INPUT", help="joint files (.npz/.npy), BVH files, or folders of them"
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder (created if needed)")
    parser.add_argument(
        "--recipe",
        choices=("default", "paper"),
        default="default",
        help="default: analytic init + Levenberg-Marquardt (fast, accurate); "
        "paper: appendix A.1 (Kabsch + Adam lr 1e-3, 300 iterations)",
    )
    parser.add_argument(
        "--input-format",
        choices=FIT_INPUT_FORMATS,
        default="auto",
        help="input format (default auto: decided by content); SMPL-X parameter "
        "files are turned into joints through the body model first",
    )
    parser.add_argument("--fps", type=float, default=None, help="frame rate of the inputs (overrides theirs)")
    parser.add_argument(
        "--fit-shape",
        action="store_true",
        help="also fit the body's shape (betas), for joints of another body or skeleton",
    )
    parser.add_argument(
        "--fit-bones",
        action="store_true",
        help="default recipe: also fit the skeleton's bone lengths, for joints of another "
        "skeleton (BVH): the pose is fitted on bones as long as the input's, and "
        "written for the body's own skeleton. The report gives the length change of "
        "each bone (bone_length_change_cm, e.g. left_hip-left_knee for the thigh), "
        "the fitted skeleton's error (mpjpe_mm) "
        "and the body's own joints' error (body_mpjpe_mm)",
    )
    parser.add_argument(
        "--pose-prior",
        type=float,
        default=None,
        metavar="W",
        help="default recipe: weight (m^2/rad^2) pulling joint rotations to rest "
        "(default 1e-5, no measurable bias on SMPL-X joints); for joints of "
        f"another skeleton (CMU BVH) use {FOREIGN_SKELETON_HINT}",
    )
    parser.add_argument(
        "--lowpass",
        type=float,
        default=None,
        metavar="HZ",
        help="low-pass the input joints over time at HZ before fitting (zero-phase "
        "Butterworth, 4th-order roll-off), for noisy joints from video or "
        "markers; 6 is the usual cut-off for walking. Off by default: it also "
        "blunts fast motion (jumps, cartwheels). The report gives the error to "
        "the filtered targets and, as input_mpjpe_mm, to the joints as given",
    )
    parser.add_argument(
        "--history",
        action="store_true",
        help="also write DIR/<stem>.history.npz (per-iteration joints, losses, errors)",
    )
    parser.add_argument("--device", default="cpu", help="torch device: cpu or cuda (default cpu)")
    parser.add_argument(
        "--shard", default=None, metavar="K/N", help="process only shard K of N (0 <= K < N) of the sorted inputs"
    )
    parser.add_argument(
        "--batch-frames",
        type=int,
        default=None,
        metavar="N",
        help="fit inputs together in batches of about N frames (one optimisation "
        "per batch; default 200000 on cuda, 0 = one input at a time on cpu); "
        "not with --fit-shape, --fit-bones or --history",
    )
    parser.add_argument("--force", action="store_true", help="refit even when the output is up to date")
    parser.add_argument("--json", action="store_true", help="print one JSON object per input on stdout")
    add_bvh_arguments(parser)
    add_threads_argument(parser)
    add_body_model_argument(parser)
    parser.set_defaults(func=run)


def parse_shard(text: str | None) -> tuple[int, int]:
    """'K/N' -> (K, N) with 0 <= K < N; None -> (0, 1)."""
    if text is None:
        return 0, 1
    try:
        k, n = (int(v) for v in text.split("/"))
    except ValueError:
        raise UserError(f"--shard: expected K/N such as 3/100, got {text!r}") from None
    if n < 1 or not 0 <= k < n:
        raise UserError(f"--shard: need 0 <= K < N, got {text!r}")
    return k, n


def collect_inputs(paths: list[str]) -> list[Path]:
    """Files given, plus motion files found (recursively) in folders given; sorted, unique."""
    found: set[Path] = set()
    for p in map(Path, paths):
        if p.is_dir():
            found.update(
                f
                for f in p.rglob("*")
                if f.is_file() and f.suffix.lower() in INPUT_SUFFIXES and not f.name.endswith(".history.npz")
            )
        else:
            found.add(p)  # a missing file is reported per input, not fatal
    return sorted(found, key=lambda f: str(f))


def shard_of(inputs: list[Path], k: int, n: int) -> list[Path]:
    """Every n-th input starting at k (balanced, deterministic for the same input list)."""
    return inputs[k::n]


def output_path(out_dir: Path, source: Path) -> Path:
    return out_dir / (source.stem + ".npz")


def _wanted_report(recipe, fit_shape: bool, lowpass_hz: float | None, fit_bones: bool, body_model, args) -> dict:
    """What a fit is made from besides its input file: an output whose report differs in any
    of these is stale (the input itself: by modification time)."""
    return {
        "recipe": recipe.name,
        "settings": json.loads(json.dumps(recipe.settings())),
        "fit_shape": fit_shape,
        "lowpass_hz": lowpass_hz,
        "fit_bones": fit_bones,
        "body_model_sha256": body_model.content_hash(),
        "fps_option": args.fps,
        "input_format": args.input_format,
        **_bvh_report(args),
    }


def _bvh_report(args) -> dict:
    """How BVH inputs were read, for the report: a change refits."""
    options = bvh_options(args)
    joint_map = options["joint_map"]
    return {
        "bvh_scale_option": options["bvh_scale"],
        "joint_map": None if joint_map is None else [list(pair) for pair in joint_map.pairs],
        "keep_tpose": options["keep_tpose"],
    }


def existing_fit(out: Path, source: Path, wanted: dict, need_history: bool) -> dict | None:
    """The fit report of ``out`` when it is complete and up to date for ``source``, else None."""
    from motionscope.engine.fitting.history import history_path

    try:
        if out.stat().st_mtime < source.stat().st_mtime:
            return None
        if need_history and not Path(history_path(out)).exists():
            return None
        import numpy as np

        with np.load(out, allow_pickle=False) as npz:
            if not {"global_orient", "body_pose", "transl", "meta_json"} <= set(npz.files):
                return None
            report = json.loads(str(npz["meta_json"])).get("fit")
    except Exception:  # unreadable, truncated (BadZipFile), no report: not complete, refit
        return None
    if not report or any(report.get(k) != v for k, v in wanted.items()):
        return None
    return report


def _load_joints(path: Path, args, body_model):
    """(joints (T, J, 3), joint_ids, fps, motion) from any input the io layer reads."""
    from motionscope.engine.io import load_motion

    motion = load_motion(path, fps=args.fps, input_format=args.input_format, body_model=body_model, **bvh_options(args))
    if not motion.has_joints:  # SMPL-X parameters: their joints are the target
        motion = motion.with_joints(body_model)
    return motion.joints, motion.joint_ids, motion.fps, motion


def _message(path: Path, err: Exception) -> str:
    return str(err) if str(err).startswith(str(path)) else f"{path}: {err}"


def _write(result, motion, path: Path, out: Path, made_from: dict) -> dict:
    """Save a FitResult (and its history) for input ``path``; returns the fit report, which
    also records ``made_from`` (body model hash and source, --fps, --input-format)."""
    from motionscope.engine.fitting import history_path
    from motionscope.engine.io import save_motion

    meta = {k: v for k, v in motion.meta.items() if k != "fit"}
    meta["source"] = str(path)
    fitted = result.to_motion(meta)
    fitted.meta["fit"].update(made_from)
    if result.empty_frame_ranges:
        runs = ", ".join(f"{a}-{b}" if b > a else f"{a}" for a, b in result.empty_frame_ranges[:8])
        more = " ..." if len(result.empty_frame_ranges) > 8 else ""
        log(
            f"fit: {path}: {fitted.meta['fit']['frames_without_joints']} frames have no joint at all "
            f"(frames {runs}{more}); their pose is interpolated, not fitted"
        )
    out.parent.mkdir(parents=True, exist_ok=True)
    if result.history is not None:
        result.history.save(history_path(out))
    save_motion(fitted, out)  # last, so a complete output implies a complete history
    return fitted.meta["fit"]


def _made_from(args, body_model) -> dict:
    return {
        "body_model_sha256": body_model.content_hash(),
        "body_model": str(body_model.source),
        "fps_option": args.fps,
        "input_format": args.input_format,
        **_bvh_report(args),
    }


def _fit_one(path: Path, out: Path, args, recipe, body_model) -> dict:
    from motionscope.engine.fitting import fit_joints

    joints, joint_ids, fps, motion = _load_joints(path, args, body_model)
    use_threads(args, joints.shape[0])
    result = fit_joints(
        joints,
        joint_ids,
        fps,
        body_model,
        recipe=recipe,
        fit_shape=args.fit_shape,
        device=args.device,
        history=bool(args.history),
        lowpass_hz=args.lowpass,
        fit_bones=args.fit_bones,
    )
    return _write(result, motion, path, out, _made_from(args, body_model))


def run(args) -> int:
    import torch

    from motionscope.engine.fitting import get_recipe

    k, n = parse_shard(args.shard)
    if args.fps is not None and not args.fps > 0:
        raise UserError(f"--fps: must be positive, got {args.fps}")
    if args.lowpass is not None and not args.lowpass > 0:
        raise UserError(f"--lowpass: must be a positive frequency in Hz, got {args.lowpass}")
    if args.threads is not None and args.threads < 1:
        raise UserError(f"--threads: must be at least 1, got {args.threads}")
    if args.device.startswith("cuda") and not torch.cuda.is_available():
        raise UserError(f"--device {args.device}: CUDA is not available on this machine")
    out_dir = Path(args.out)
    if out_dir.exists() and not out_dir.is_dir():
        raise UserError(f"--out {out_dir}: exists and is not a folder")
    everything = collect_inputs(args.inputs)
    stems: dict[str, Path] = {}
    for p in everything:  # over all shards: two shards must never write the same output
        if p.stem in stems:
            raise UserError(
                f"{p}: has the same stem as {stems[p.stem]}; both would write "
                f"{output_path(out_dir, p)} (fit them into different --out folders)"
            )
        stems[p.stem] = p
    inputs = shard_of(everything, k, n)
    if args.batch_frames is None:
        args.batch_frames = 200_000 if args.device.startswith("cuda") else 0
    overrides = {}
    if args.pose_prior is not None:
        if args.recipe != "default":
            raise UserError("--pose-prior: only the default recipe has a pose prior (the paper's has none)")
        if not args.pose_prior >= 0:
            raise UserError(f"--pose-prior: must be >= 0, got {args.pose_prior}")
        overrides["pose_prior"] = args.pose_prior
    if args.fit_bones and args.recipe != "default":
        raise UserError("--fit-bones: only the default recipe fits bone lengths (the paper's has none)")
    recipe = get_recipe(args.recipe, **overrides)
    if any(p.suffix.lower() == ".bvh" for p in inputs) and not (args.fit_bones and args.pose_prior):
        log(
            f"fit: hint: BVH joints come from another skeleton; {FOREIGN_SKELETON_HINT} fits its bone "
            "lengths instead of folding the spine to match its proportions"
        )
    body_model = body_model_from_args(args).to(args.device)
    wanted = _wanted_report(recipe, bool(args.fit_shape), args.lowpass, bool(args.fit_bones), body_model, args)

    from tqdm import tqdm

    failed: list[tuple[Path, str]] = []
    counts = {"fitted": 0, "skipped": 0, "failed": 0}
    batching = args.batch_frames > 0 and not (args.fit_shape or args.fit_bones or args.history)
    pending: list[tuple[Path, Path, tuple]] = []  # loaded inputs waiting for a batch

    def emit(
        path: Path, out: Path, report: dict | None, status: str, error: str | None = None, wall: float | None = None
    ) -> None:
        row = {
            "file": str(path),
            "output": str(out),
            "frames": None,
            "recipe": recipe.name,
            "mpjpe_mm": None,
            "seconds": None,
            "status": status,
        }
        if report is not None:
            row.update(
                frames=report["frames"],
                fps=report["fps"],
                mpjpe_mm=report["mpjpe_mm"],
                seconds=report["seconds"],
                iterations=report["iterations"],
            )
            for key in ("input_mpjpe_mm", "body_mpjpe_mm"):
                if key in report:
                    row[key] = report[key]
        if wall is not None:
            row["wall_seconds"] = round(wall, 4)
        if error is not None:
            failed.append((path, error))
            row["error"] = error
            tqdm.write(f"error: {error}", file=sys.stderr)
        counts[status] += 1
        if args.json:
            print_json(row)
        elif status != "failed":
            to_input = f" ({row['input_mpjpe_mm']:.2f} mm to the unfiltered input)" if "input_mpjpe_mm" in row else ""
            print(
                f"{out}\t{row['frames']} frames\t{row['mpjpe_mm']:.2f} mm{to_input}\t{row['seconds']:.2f} s"
                + ("\t(up to date)" if status == "skipped" else ""),
                flush=True,
            )

    def flush() -> None:
        from motionscope.engine.fitting import fit_joints_batch

        if not pending:
            return
        start = time.perf_counter()
        use_threads(args, sum(item[2][0].shape[0] for item in pending))
        try:
            results = fit_joints_batch(
                [item[2][:3] for item in pending], body_model, recipe=recipe, lowpass_hz=args.lowpass
            )
        except Exception as err:  # e.g. out of GPU memory: fall back to one input at a time
            log(f"fit: batch of {len(pending)} failed ({err}); fitting them one by one")
            results = [None] * len(pending)
        wall = (time.perf_counter() - start) / len(pending)
        for (path, out, (_, _, _, motion)), result in zip(pending, results, strict=False):
            try:
                if result is None:
                    t0 = time.perf_counter()
                    emit(
                        path,
                        out,
                        _fit_one(path, out, args, recipe, body_model),
                        "fitted",
                        wall=time.perf_counter() - t0,
                    )
                else:
                    emit(
                        path, out, _write(result, motion, path, out, _made_from(args, body_model)), "fitted", wall=wall
                    )
            except (ValueError, OSError) as err:
                emit(path, out, None, "failed", _message(path, err))
        pending.clear()

    bar = tqdm(inputs, desc="fit", unit="file", file=sys.stderr, disable=len(inputs) < 2 or None)
    for path in bar:
        out = output_path(out_dir, path)
        report = None if args.force or not path.exists() else existing_fit(out, path, wanted, args.history)
        if report is not None:
            emit(path, out, report, "skipped")
            continue
        try:
            if batching:
                pending.append((path, out, _load_joints(path, args, body_model)))
                if sum(item[2][0].shape[0] for item in pending) >= args.batch_frames:
                    flush()
            else:
                start = time.perf_counter()
                report = _fit_one(path, out, args, recipe, body_model)
                emit(path, out, report, "fitted", wall=time.perf_counter() - start)
        except (ValueError, OSError) as err:  # MotionFormatError, FitInputError, BodyModelError...
            emit(path, out, None, "failed", _message(path, err))
    flush()
    log(
        f"fit: {counts['fitted']} fitted, {counts['skipped']} up to date, {counts['failed']} failed"
        + (f" (shard {k}/{n} of the inputs)" if n > 1 else "")
    )
    for _, msg in failed:
        log(f"  failed: {msg}")
    return 1 if failed else 0
