"""``motionscope judge STORE --judge NAME [FILE]``: score a study's motions.

- ``heuristic``: physics measurements (foot skating, ground penetration, floating, jerk,
  velocity jumps at action boundaries); no network; does not judge semantics.
- ``gemini``: each motion rendered to an MP4 (``motionscope render``, headless) and judged by
  the Gemini API; key from ``GEMINI_API_KEY`` (never printed); answers cached under
  ``--cache`` so a rerun costs nothing.
- ``import FILE``: assessments from a JSONL file (see ``engine/rating/judges/imported.py``).
- any other judge in the registry (``engine/rating/judges/registry.py``: a module defining
  ``JUDGE``, or a ``motionscope.judges`` entry point); its options with ``--set KEY=VALUE``.
  ``--judge list`` lists them.

Assessments are stored in the store; ``motionscope align`` compares them with the ratings.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import tempfile
from pathlib import Path

from motionscope.cli.common import UserError, add_threads_argument, log, print_json, use_threads


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "judge",
        help="score a study's motions with a rubric judge",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("store", metavar="STORE", help="rating store (SQLite file)")
    parser.add_argument(
        "--judge",
        nargs="+",
        required=True,
        metavar="NAME",
        help="heuristic | gemini | import FILE | another registered judge | list",
    )
    parser.add_argument("--study", default=None, help="study name (default: the store's only study)")
    parser.add_argument(
        "--body-model",
        default=None,
        metavar="PATH",
        help="SMPL-X model .npz for joints and rendering (default: the procedural body)",
    )
    parser.add_argument("--model", default=None, help="gemini: model name (default gemini-2.5-flash)")
    parser.add_argument("--base-url", default=None, help="gemini: API base URL (default the public v1beta endpoint)")
    parser.add_argument(
        "--cache",
        default=None,
        metavar="DIR",
        help="gemini: answer cache (default: STORE's folder/.motionscope-gemini-cache)",
    )
    parser.add_argument("--video-size", default="640x480", help="gemini: rendered video size (default 640x480)")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="an option of the judge (repeatable; `--judge list` shows each judge's)",
    )
    parser.add_argument(
        "--force", action="store_true", help="re-judge motions that already have an assessment from this judge version"
    )
    parser.add_argument("--json", action="store_true", help="print a JSON summary")
    add_threads_argument(parser)
    parser.set_defaults(func=run)


def _parse_judge(values: list[str]):
    """(registry entry, file argument or None) for ``--judge NAME [FILE]``."""
    from motionscope.engine.rating.judges.base import JudgeError
    from motionscope.engine.rating.judges.registry import get

    name, rest = values[0], values[1:]
    try:
        entry = get(name)
    except JudgeError as err:
        raise UserError(f"--judge: {err}") from None
    if "file" in entry.needs:
        if len(rest) != 1:
            raise UserError(f"--judge {name}: give exactly one file, e.g. --judge {name} assessments.jsonl")
        return entry, rest[0]
    if rest:
        raise UserError(f"--judge {name}: takes no file (got {' '.join(rest)})")
    return entry, None


def _options(args, entry) -> dict[str, str]:
    """The judge's options: the named flags that were given, then ``--set KEY=VALUE``."""
    named = {
        "model": args.model,
        "base_url": args.base_url,
        "cache": args.cache,
        "video_size": args.video_size if args.video_size != "640x480" else None,
    }
    options = {k: v for k, v in named.items() if v is not None}
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise UserError(f"--set {item}: expected KEY=VALUE")
        options[key.strip().replace("-", "_")] = value
    unknown = sorted(set(options) - set(entry.options))
    if unknown:
        known = ", ".join(entry.options) or "none"
        raise UserError(f"--judge {entry.name}: no option {', '.join(unknown)} (its options: {known})")
    return options


def list_judges() -> int:
    from motionscope.engine.rating.judges.registry import available

    for name, entry in sorted(available().items()):
        needs = f" [needs: {', '.join(sorted(entry.needs))}]" if entry.needs else ""
        print(f"{name}: {entry.summary}{needs}")
        for key, text in entry.options.items():
            print(f"    --set {key}=...  {text}")
    return 0


def render_video_bytes(motion, body_model_path: str | None, size: str) -> bytes:
    """MP4 bytes of ``motion`` through ``motionscope render`` (headless), its stdout kept off ours."""
    from motionscope.cli import build_parser
    from motionscope.engine.io import save_motion

    with tempfile.TemporaryDirectory(prefix="motionscope-judge-") as tmp:
        src, out = os.path.join(tmp, "motion.npz"), os.path.join(tmp, "motion.mp4")
        save_motion(motion, src)
        argv = ["render", src, "--out", out, "--size", size, "--video-fps", "15", "--camera", "three_quarter"]
        if body_model_path:
            argv += ["--body-model", body_model_path]
        args = build_parser().parse_args(argv)
        with contextlib.redirect_stdout(sys.stderr):
            args.func(args)
        return Path(out).read_bytes()


class _LazyBody:
    """Loads the body model the first time a parameter-only motion needs joints."""

    def __init__(self, path: str | None):
        self.path, self.model = path, None

    def joints_for(self, motion):
        if motion.has_joints:
            return motion
        if self.model is None:
            from motionscope.cli.common import load_body

            self.model = load_body(self.path)
        return motion.with_joints(self.model)  # threads: --threads (use_threads in run)


def run(args) -> int:
    from tqdm import tqdm

    from motionscope.cli.study import open_store
    from motionscope.engine.rating.judges.base import JudgeError
    from motionscope.engine.rating.judges.registry import JudgeContext
    from motionscope.engine.rating.store import StoreError

    if args.judge == ["list"]:
        return list_judges()
    entry, file = _parse_judge(args.judge)
    options = _options(args, entry)
    use_threads(args)  # a few hundred frames of FK per motion: one thread unless told
    with open_store(args.store) as store:
        try:
            study = store.study(args.study)
        except StoreError as err:
            raise UserError(str(err)) from None
        seqs = store.sequences(study.id)
        by_key = {(s["key"], s["method"]): s for s in seqs}
        size = options.get("video_size", args.video_size)
        context = JudgeContext(
            study.rubric,
            args.store,
            options,
            file=file,
            render_video=(lambda m: render_video_bytes(m, args.body_model, size)) if "video" in entry.needs else None,
        )
        try:
            judge = entry.make(context)
        except JudgeError as err:
            raise UserError(str(err)) from None
        written = skipped = 0
        if "file" in entry.needs:
            try:
                records = judge.assess_study(seqs)
            except JudgeError as err:
                raise UserError(str(err)) from None
            for item, method, assessment in records:
                store.add_assessment(by_key[(item, method)]["id"], assessment)
                written += 1
            judges = sorted({a.judge for _, _, a in records})
        else:
            body = _LazyBody(args.body_model)
            done = {(a["sequence_id"], a["judge_version"]) for a in store.assessments(study.id, judge.name)}
            failures = []
            for s in tqdm(seqs, desc=f"judge {entry.name}", unit="motion", file=sys.stderr):
                if not args.force and (s["id"], judge.version) in done:
                    skipped += 1
                    continue
                try:
                    motion = store.motion(s["motion_id"])
                    if "joints" in entry.needs:
                        motion = body.joints_for(motion)
                    assessment = judge.assess(motion, s["prompt"], s["actions"])
                except JudgeError as err:
                    failures.append(f"{s['key']}/{s['method']}: {err}")
                    if len(failures) == 1 and "API key" in str(err):
                        raise UserError(str(err)) from None
                    continue
                store.add_assessment(s["id"], assessment)
                written += 1
            for f in failures:
                log(f"judge: {f}")
            if failures and not written:
                raise UserError(
                    f"{args.store}: judge '{entry.name}' failed on all {len(failures)} motions (first: {failures[0]})"
                )
            judges = [judge.name]
    summary = {
        "store": args.store,
        "study": study.name,
        "judges": judges,
        "assessed": written,
        "skipped_already_assessed": skipped,
    }
    if args.json:
        print_json(summary)
    else:
        print(
            f"{args.store}: {written} assessments by {', '.join(judges)} stored"
            + (f" ({skipped} already there; --force to redo)" if skipped else "")
        )
    return 0
