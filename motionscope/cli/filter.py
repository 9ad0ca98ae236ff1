"""``motionscope filter DIR --out DIR [--max METRIC=X ...] [--min-seconds S] [--max-seconds S]``.

Keeps the clips that pass every given threshold (any metric ``motionscope stats`` measures,
by its key or short name: ``--max jerk=100`` or ``--max mean_jerk_m_s3=100`` in m/s³,
``--max skating=0.1``; ``--max-jerk`` and ``--max-skating`` are the same as those two;
duration in seconds), copying them into ``--out`` with the same relative paths, and writes
``--out/filter.jsonl``: one line per input clip with ``file``, ``kept``, ``reasons`` (why it
was dropped: e.g. "mean jerk 412.30 m/s³ > 100") and its measures. A clip a metric cannot
measure (too short for jerk, no foot joints) passes that threshold. Unreadable files are
dropped with the reason. A procedural ``index.jsonl`` is carried over for the kept clips.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from motionscope.cli.common import UserError, add_body_model_argument, body_model_from_args, log, print_json

MANIFEST = "filter.jsonl"


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "filter",
        help="keep the clips that pass jerk / skating / length thresholds",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("dir", metavar="DIR", help="dataset folder")
    parser.add_argument("--out", required=True, metavar="DIR", help="folder for the kept clips and filter.jsonl")
    parser.add_argument(
        "--max",
        action="append",
        default=[],
        metavar="METRIC=X",
        help="drop clips whose METRIC (a key or short name of `motionscope stats`'s metrics: jerk, skating, ...) "
        "is above X; repeatable",
    )
    parser.add_argument("--max-jerk", type=float, default=None, metavar="X", help="drop clips with mean jerk > X m/s^3")
    parser.add_argument(
        "--max-skating", type=float, default=None, metavar="Y", help="drop clips with foot-skating ratio > Y"
    )
    parser.add_argument(
        "--min-seconds", type=float, default=None, metavar="S", help="drop clips shorter than S seconds"
    )
    parser.add_argument("--max-seconds", type=float, default=None, metavar="S", help="drop clips longer than S seconds")
    parser.add_argument("--fps", type=float, default=None, help="frame rate for files that carry none")
    add_body_model_argument(parser)
    parser.add_argument("--json", action="store_true", help="print a summary as one JSON object")
    parser.set_defaults(func=run)


def metric_limits(args: argparse.Namespace) -> dict:
    """(Metric, X) for every ``--max METRIC=X`` (and ``--max-jerk``, ``--max-skating``)."""
    from motionscope.engine.stats import metrics

    given = [
        (name, getattr(args, f"max_{name}")) for name in ("jerk", "skating") if getattr(args, f"max_{name}") is not None
    ]
    for option in args.max:
        name, _, value = option.partition("=")
        try:
            given.append((name.strip(), float(value)))
        except ValueError:  # no "=", or not a number after it
            raise UserError(f"--max {option}: give METRIC=X with a number X (e.g. jerk=100)") from None
    limits = {}
    for name, value in given:
        try:
            metric = metrics.get(name)
        except metrics.MetricError as err:
            raise UserError(f"--max: {err}") from None
        if not value >= 0:
            raise UserError(f"--max {name}: must be a number >= 0, got {value}")
        limits[metric] = value
    return limits


def reasons_to_drop(stats, args, limits: dict | None = None) -> list[str]:
    """Why a clip fails the thresholds (empty: it passes). Unmeasurable values pass.
    ``limits``: ``metric_limits(args)``."""
    out = []
    for metric, limit in (limits if limits is not None else metric_limits(args)).items():
        value = stats.measurements[metric.key].value
        if value == value and value > limit:
            out.append(f"{metric.name} {metric.text(value)} > {limit:g}")
    secs = stats.seconds
    if args.min_seconds is not None and secs < args.min_seconds:
        out.append(f"{secs:.2f} s < {args.min_seconds:g} s")
    if args.max_seconds is not None and secs > args.max_seconds:
        out.append(f"{secs:.2f} s > {args.max_seconds:g} s")
    return out


def _copy_atomic(src: Path, dst: Path) -> None:
    from motionscope.engine.io import atomic_output

    dst.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(dst) as handle, open(src, "rb") as source:
        shutil.copyfileobj(source, handle)


def _write_lines(path: Path, rows: list[dict]) -> None:
    from motionscope.engine.io import atomic_output

    with atomic_output(path) as handle:
        handle.write("".join(json.dumps(row) + "\n" for row in rows).encode("utf-8"))


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from motionscope.engine.stats import motion_files, stream_dataset

    src, out = Path(args.dir), Path(args.out)
    if not src.is_dir():
        raise UserError(f"{src}: not a folder")
    for name in ("max_jerk", "max_skating", "min_seconds", "max_seconds"):
        value = getattr(args, name)
        if value is not None and not value >= 0:
            raise UserError(f"--{name.replace('_', '-')}: must be a number >= 0, got {value}")
    limits = metric_limits(args)
    if out.resolve() == src.resolve():
        raise UserError(f"{out}: the output folder must differ from the input folder")
    if out.exists() and not out.is_dir():
        raise UserError(f"{out}: exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    files = motion_files(src)
    if not files:
        raise UserError(f"{src}: holds no motion files (.npz, .npy, .bvh)")
    body = body_model_from_args(args)
    rows, kept = [], []
    for path, stats, _, error in tqdm(
        stream_dataset(src, body, args.fps, files), total=len(files), desc="filter", unit="clip"
    ):
        rel = str(path.relative_to(src))
        if error is not None:
            rows.append({"file": rel, "kept": False, "reasons": [f"unreadable: {error}"]})
            continue
        why = reasons_to_drop(stats, args, limits)
        rows.append(
            {
                "file": rel,
                "kept": not why,
                "reasons": why,
                **{k: v for k, v in stats.as_dict().items() if k not in ("file", "labels")},
            }
        )
        if not why:
            _copy_atomic(path, out / rel)
            kept.append(rel)
    _write_lines(out / MANIFEST, rows)
    index = src / "index.jsonl"
    if index.is_file():
        keep = set(kept)
        lines = [json.loads(l) for l in index.read_text(encoding="utf-8").splitlines() if l.strip()]
        _write_lines(out / "index.jsonl", [r for r in lines if r.get("file") in keep])
    dropped = len(rows) - len(kept)
    summary = {
        "input": str(src),
        "out": str(out),
        "clips": len(rows),
        "kept": len(kept),
        "dropped": dropped,
        "manifest": str(out / MANIFEST),
    }
    if args.json:
        print_json(summary)
    else:
        log(f"kept {len(kept)} of {len(rows)} clips, dropped {dropped}")
        print(out / MANIFEST)
    return 0
