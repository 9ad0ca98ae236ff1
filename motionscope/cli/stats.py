"""``motionscope stats DIR... [--names A,B] [--json] [--report OUT.html]``: dataset statistics.

For each dataset (a folder of motion files in any format ``motionscope info`` reads): clip
count, total duration, mean jerk (m/s³: third finite difference of the body-joint positions
at the clip's own fps times fps³, norm averaged over joints and frames, all clips' samples
pooled; ``--measure-fps F`` measures every clip at F fps instead: jerk grows with the
sampling rate, so datasets recorded at different rates compare only at one rate),
foot-skating ratio (foot joints within 2.5 cm of the clip's lowest foot-joint level moving
faster than 0.5 m/s), every other registered metric (``engine/stats/metrics/``), length
histogram with its cumulative curve, per-action counts (from the clips' labels), and a t-SNE
of body-part poses on a uniform sample of ``--tsne-sample`` pose frames per dataset. Clips
are streamed one at a time. ``--json`` prints every number (a metric under its key, e.g.
``mean_jerk_m_s3``, per dataset and with ``--per-clip`` per clip); ``--report`` writes an
HTML page with the plots.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from motionscope.cli.common import (
    UserError,
    add_body_model_argument,
    add_threads_argument,
    body_model_from_args,
    log,
    print_json,
    use_threads,
)


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "stats",
        help="dataset statistics: jerk, skating, lengths, actions, pose t-SNE",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("dirs", nargs="+", metavar="DIR", help="dataset folders")
    parser.add_argument("--names", default=None, metavar="A,B", help="display names, one per DIR")
    parser.add_argument("--report", default=None, metavar="OUT.html", help="write an HTML report with plots")
    parser.add_argument(
        "--tsne-sample",
        type=int,
        default=1000,
        metavar="N",
        help="pose frames per dataset for the t-SNE (default 1000; 0 skips it)",
    )
    parser.add_argument("--fps", type=float, default=None, help="frame rate for files that carry none")
    parser.add_argument(
        "--measure-fps",
        type=float,
        default=None,
        metavar="F",
        help="resample every clip's joints to F fps before measuring jerk and foot "
        "skating (datasets at different rates compare only at one rate; "
        "default: each clip's own rate)",
    )
    parser.add_argument("--per-clip", action="store_true", help="include every clip's numbers in --json")
    add_body_model_argument(parser)
    add_threads_argument(parser)
    parser.add_argument("--json", action="store_true", help="print the statistics as one JSON object")
    parser.set_defaults(func=run)


def dataset_names(dirs: list[str], names: str | None) -> list[str]:
    if names is None:
        return [Path(d).resolve().name for d in dirs]
    parts = [n.strip() for n in names.split(",")]
    if len(parts) != len(dirs) or not all(parts):
        raise UserError(f"--names: give {len(dirs)} non-empty comma-separated names, one per DIR (got {names!r})")
    return parts


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from motionscope.engine.stats import compute_dataset_stats, motion_files, tsne_embedding

    names = dataset_names(args.dirs, args.names)
    for d in args.dirs:
        if not Path(d).is_dir():
            raise UserError(f"{d}: not a folder")
        if not motion_files(d):
            raise UserError(f"{d}: holds no motion files (.npz, .npy, .bvh)")
    if args.measure_fps is not None and not args.measure_fps > 0:
        raise UserError(f"--measure-fps: must be positive, got {args.measure_fps}")
    if args.tsne_sample < 0:
        raise UserError(f"--tsne-sample: must be >= 0, got {args.tsne_sample}")
    if args.report and not Path(args.report).resolve().parent.is_dir():
        raise UserError(f"{args.report}: output folder does not exist")
    use_threads(args)  # clip by clip: one thread unless told (see common.default_threads)
    body = body_model_from_args(args)
    progress = lambda it, total, desc: tqdm(it, total=total, desc=desc, unit="clip")
    datasets = [
        compute_dataset_stats(
            d,
            name=n,
            body_model=body,
            fps=args.fps,
            tsne_sample=args.tsne_sample,
            progress=progress,
            measure_fps=args.measure_fps,
        )
        for d, n in zip(args.dirs, names, strict=True)
    ]
    for ds in datasets:
        for fail in ds.failed:
            log(f"skipped {fail['error']}")
    tsne = tsne_embedding(datasets) if args.tsne_sample > 0 else {}
    summaries = [ds.summary() for ds in datasets]
    if args.report:
        from motionscope.engine.stats.report import write_report

        write_report(summaries, tsne, args.report)
        log(f"report: {args.report}")
    if args.json:
        for s in summaries:
            if not args.per_clip:
                s.pop("per_clip")
            s["tsne_points"] = tsne[s["name"]].round(4).tolist() if s["name"] in tsne else []
        print_json({"datasets": summaries, "report": args.report, "measure_fps": args.measure_fps})
    else:
        from motionscope.engine.stats import metrics

        for s in summaries:
            measured = "".join(f", {m.name} {m.text(s[key])}" for key, m in metrics.available().items())
            print(
                f"{s['name']}: {s['clips']} clips, {s['total_seconds'] / 60:.1f} min{measured}, "
                f"{len(s['actions'])} actions"
                + (f" (measured at {args.measure_fps:g} fps)" if args.measure_fps else "")
            )
    return 0
