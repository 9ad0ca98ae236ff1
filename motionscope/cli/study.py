"""``motionscope study``: create, list, export and import rating studies in a store.

    motionscope study create STORE --demo [--raters a,b,c,d] [--raters-per-item K] [--seed S]
                                        [--gold N] [--repeats R] [--repeat-gap G] [--core-items K]
    motionscope study create STORE --spec STUDY.json
    motionscope study list STORE [--json]
    motionscope study report STORE [--out REPORT.html] [--json] [--judge NAME]
    motionscope study add-rater STORE NAME [--study NAME]
    motionscope study export STORE --out ratings.csv|ratings.jsonl [--what ratings|assessments] [--latest]
    motionscope study import STORE ratings.csv|ratings.jsonl [--study NAME]

A study spec (``--spec``) is JSON: ``{"name", "raters": [...], "raters_per_item", "seed",
"rubric": "rubric.json" (optional; default: the paper's), "core_items", "repeats",
"repeat_gap", "items": [{"key", "prompt", "actions": [...], "family", "motions": {"method":
"motion file", ...}, "gold": {"method": {"dimension": "label"}}}, ...]}``; motion paths are
relative to the spec file and may be anything ``motionscope info`` reads.

Study design (the options override the spec's): an item with ``gold`` labels is a gold item
(every rater sees it; its known labels check each rater); ``core_items`` K: a planned overlap
of K items every rater sees, the rest split ``raters_per_item`` ways (1 by default);
``repeats`` R: R of each rater's trials shown again later with the sides swapped, at least
``repeat_gap`` (default 5, at least 2) trials after the first showing. Raters are never told
which trials are gold or repeats. ``study report`` shows what they tell about each rater.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from motionscope.cli.common import UserError, log, print_json


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "study",
        help="create, list, export and import rating studies",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="study_command", metavar="ACTION", required=True)

    create = sub.add_parser("create", help="create a study in a store (the store is created if needed)")
    create.add_argument("store", metavar="STORE", help="rating store (SQLite file)")
    source = create.add_mutually_exclusive_group(required=True)
    source.add_argument(
        "--demo",
        action="store_true",
        help="the demo study from the procedural library (clean clips and degraded versions)",
    )
    source.add_argument("--spec", metavar="FILE", help="a study spec JSON file (see `motionscope study --help`)")
    create.add_argument("--name", default=None, help="study name (default: 'demo' or the spec's)")
    create.add_argument("--raters", default=None, help="comma-separated rater names (demo default: rater1..rater4)")
    create.add_argument("--raters-per-item", type=int, default=None, help="raters who see each item (default: all)")
    create.add_argument("--seed", type=int, default=None, help="seed of the assignment order and sides (default 0)")
    create.add_argument("--prompts", type=int, default=None, help="demo: number of prompts (default 8)")
    create.add_argument("--rubric", default=None, metavar="FILE", help="rubric JSON (default: the paper's rubric)")
    create.add_argument(
        "--gold",
        type=int,
        default=None,
        metavar="N",
        help="demo: gold items (a clean clip against one with a known defect; default 4, at most 4)",
    )
    create.add_argument(
        "--repeats",
        type=int,
        default=None,
        metavar="R",
        help="trials per rater shown again later, sides swapped (demo default 2, spec default 0)",
    )
    create.add_argument(
        "--repeat-gap",
        type=int,
        default=None,
        metavar="G",
        help="a repeat comes at least G trials after its original (default: demo 3, spec 5; at least 2)",
    )
    create.add_argument(
        "--core-items",
        type=int,
        default=None,
        metavar="K",
        help="planned overlap: K items every rater sees; the rest go to --raters-per-item raters (default 1)",
    )
    create.add_argument(
        "--tokenizer",
        default=None,
        metavar="CKPT",
        help="demo: tokenizer checkpoint for the 'tokenizer' reconstruction version "
        "(default: the shipped motionscope/data/tokenizer_demo.pt when present)",
    )
    create.add_argument("--json", action="store_true", help="print the result as JSON")
    create.set_defaults(func=run_create)

    lst = sub.add_parser("list", help="list the studies in a store with their progress")
    lst.add_argument("store", metavar="STORE")
    lst.add_argument("--json", action="store_true")
    lst.set_defaults(func=run_list)

    report = sub.add_parser(
        "report",
        help="the study report: progress, rater quality, alpha and r with intervals",
        description="Progress per rater, gold accuracy per rubric dimension, repeat consistency "
        "(test-retest), side bias, time per item, agreement with the other raters, "
        "flags, Krippendorff's alpha at every level and the judge-human r, with 95% "
        "intervals. Writes one self-contained HTML file.",
    )
    report.add_argument("store", metavar="STORE")
    report.add_argument(
        "--out",
        default=None,
        metavar="REPORT.html",
        help="HTML output (default: STORE's name with .report.html, next to it; with --json: none)",
    )
    report.add_argument("--json", action="store_true", help="print every number as one JSON object")
    report.add_argument("--judge", default=None, help="judge to align with the humans (default: the study's only one)")
    report.add_argument("--study", default=None, help="study name (default: the store's only study)")
    report.add_argument(
        "--resamples",
        type=int,
        default=2000,
        metavar="B",
        help="bootstrap resamples of every interval (default 2000; 0: none)",
    )
    report.set_defaults(func=run_report)

    add = sub.add_parser("add-rater", help="enrol a rater (they see every item, in their own seeded order)")
    add.add_argument("store", metavar="STORE")
    add.add_argument("rater", metavar="NAME")
    add.add_argument("--study", default=None, help="study name (default: the store's only study)")
    add.set_defaults(func=run_add_rater)

    exp = sub.add_parser("export", help="export ratings (CSV or JSONL) or judge assessments (JSONL)")
    exp.add_argument("store", metavar="STORE")
    exp.add_argument("--out", required=True, help="output .csv or .jsonl")
    exp.add_argument("--what", choices=("ratings", "assessments"), default="ratings")
    exp.add_argument("--latest", action="store_true", help="ratings: only the latest revision of each")
    exp.add_argument("--judge", default=None, help="assessments: only this judge's")
    exp.add_argument("--study", default=None)
    exp.set_defaults(func=run_export)

    imp = sub.add_parser("import", help="import ratings exported from a store holding the same study")
    imp.add_argument("store", metavar="STORE")
    imp.add_argument("file", metavar="FILE", help="ratings .csv or .jsonl")
    imp.add_argument("--study", default=None)
    imp.set_defaults(func=run_import)

    from motionscope.cli.invite import register_study_actions  # invite / revoke: web page links

    register_study_actions(sub)


def open_store(path: str, create: bool = False):
    from motionscope.engine.rating.store import Store, StoreError

    try:
        return Store(path, create=create)
    except StoreError as err:
        raise UserError(str(err)) from None


def _raters(text: str | None, default: list[str]) -> list[str]:
    if text is None:
        return default
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise UserError("--raters: give at least one name")
    return names


def _spec_from_file(path: str, args):
    from motionscope.engine.io import load_motion
    from motionscope.engine.motion import MotionError
    from motionscope.engine.rating.rubric import Rubric, RubricError
    from motionscope.engine.rating.study import DEFAULT_REPEAT_GAP, StudyItem, StudySpec

    from motionscope.engine.io.json_files import read_json

    spec_path = Path(path)
    data = read_json(spec_path, UserError)
    if not isinstance(data, dict) or not isinstance(data.get("items"), list):
        raise UserError(f"{path}: needs an 'items' list")
    items = []
    for i, it in enumerate(data["items"]):
        if not isinstance(it, dict) or not all(k in it for k in ("key", "prompt", "actions", "motions")):
            raise UserError(f"{path}: item {i} needs key, prompt, actions and motions")
        motions = {}
        for method, file in it["motions"].items():
            try:
                motions[method] = load_motion(str(spec_path.parent / file))
            except (MotionError, OSError) as err:
                raise UserError(f"{path}: item '{it['key']}': {err}") from None
        gold = it.get("gold") or {}
        if not isinstance(gold, dict):
            raise UserError(f"{path}: item '{it['key']}': 'gold' must map methods to {{dimension: label}}")
        items.append(
            StudyItem(
                key=str(it["key"]),
                prompt=str(it["prompt"]),
                actions=tuple(it["actions"]),
                motions=motions,
                family=str(it.get("family", "")),
                category=str(it.get("category", "")),
                gold={str(m): dict(v) if isinstance(v, dict) else v for m, v in gold.items()},
            )
        )
    rubric_file = args.rubric or (str(spec_path.parent / data["rubric"]) if data.get("rubric") else None)
    try:
        rubric = Rubric.load(rubric_file) if rubric_file else Rubric.default()
    except RubricError as err:
        raise UserError(str(err)) from None
    return StudySpec(
        name=args.name or str(data.get("name", spec_path.stem)),
        items=items,
        raters=_raters(args.raters, list(data.get("raters") or [])),
        raters_per_item=args.raters_per_item if args.raters_per_item is not None else data.get("raters_per_item"),
        seed=args.seed if args.seed is not None else int(data.get("seed", 0)),
        rubric=rubric,
        description=str(data.get("description", "")),
        core_items=_design_value(args.core_items, data, "core_items", 0, path),
        repeats=_design_value(args.repeats, data, "repeats", 0, path),
        repeat_gap=_design_value(args.repeat_gap, data, "repeat_gap", DEFAULT_REPEAT_GAP, path),
    )


def _design_value(option, data: dict, key: str, default: int, path: str) -> int:
    value = option if option is not None else data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int):
        raise UserError(f"{path}: '{key}' must be an integer, got {value!r}")
    return value


def run_create(args) -> int:
    from motionscope.engine.rating.rubric import Rubric, RubricError
    from motionscope.engine.rating.store import StoreError
    from motionscope.engine.rating.study import StudyError, plan_assignments

    if args.demo:
        from motionscope.assets_procedural.demo_study import demo_study

        try:
            rubric = Rubric.load(args.rubric) if args.rubric else Rubric.default()
        except RubricError as err:
            raise UserError(str(err)) from None
        log("study: generating the demo study's motions ...")
        try:
            spec = demo_study(
                name=args.name or "demo",
                raters=_raters(args.raters, [f"rater{i}" for i in range(1, 5)]),
                raters_per_item=args.raters_per_item,
                seed=args.seed or 0,
                num_prompts=args.prompts or 8,
                rubric=rubric,
                tokenizer_checkpoint=args.tokenizer,
                num_gold=4 if args.gold is None else args.gold,
                repeats=args.repeats,
                repeat_gap=args.repeat_gap,
                core_items=args.core_items or 0,
            )
        except (ValueError, FileNotFoundError) as err:
            raise UserError(f"--demo: {err}") from None
    else:
        if args.gold is not None:
            raise UserError("--gold: only with --demo (a spec marks its gold items with 'gold' labels)")
        spec = _spec_from_file(args.spec, args)
    try:
        plan_assignments(spec)  # every design error before the store file is touched
    except StudyError as err:
        raise UserError(f"{args.spec or 'demo'}: {err}") from None
    with open_store(args.store, create=True) as store:
        try:
            info = store.create_study(spec)
        except StoreError as err:
            raise UserError(str(err)) from None
        except StudyError as err:
            raise UserError(f"{args.spec or 'demo'}: {err}") from None
        summary = _summary(store, info)
    if args.json:
        print_json(summary)
    else:
        d = summary["design"]
        print(
            f"{args.store}: study '{info.name}': {summary['items']} items ({d['gold_items']} gold), "
            f"{summary['sequences']} motions, {len(summary['raters'])} raters ({', '.join(summary['raters'])}), "
            f"{d['repeats']} repeats per rater, {d['core_items']} core items, seed {info.seed}"
        )
    return 0


def _summary(store, info) -> dict:
    raters = store.raters(info.id)
    progress = {}
    for r in raters:
        mine = store.assignments(info.id, r)
        progress[r] = {"done": sum(a.revision > 0 for a in mine), "total": len(mine)}
    design = store.study_design(info.id)
    return {
        "study": info.name,
        "rubric": info.rubric.identity,
        "seed": info.seed,
        "raters_per_item": info.raters_per_item,
        "items": len(store.items(info.id)),
        "design": {
            "gold_items": len(design.gold_items),
            "core_items": design.core_items,
            "repeats": design.repeats,
            "repeat_gap": design.repeat_gap,
        },
        "sequences": len(store.sequences(info.id)),
        "raters": raters,
        "progress": progress,
        "judges": store.judges(info.id),
        "created_at": info.created_at,
    }


def run_list(args) -> int:
    with open_store(args.store) as store:
        summaries = [_summary(store, s) for s in store.studies()]
    if args.json:
        print_json({"store": args.store, "studies": summaries})
        return 0
    if not summaries:
        print(f"{args.store}: no studies")
    for s in summaries:
        done = sum(p["done"] for p in s["progress"].values())
        total = sum(p["total"] for p in s["progress"].values())
        print(
            f"{s['study']}: {s['items']} items, {s['sequences']} motions, rubric {s['rubric']}, "
            f"{done}/{total} trials rated, judges: {', '.join(s['judges']) or 'none'}"
        )
        for r, p in s["progress"].items():
            print(f"  {r}: {p['done']}/{p['total']}")
    return 0


def run_report(args) -> int:
    from motionscope.engine.rating.store import StoreError
    from motionscope.engine.rating.study_report import study_quality, write_study_report

    out = args.out
    if out is None and not args.json:
        out = str(Path(args.store).with_suffix("")) + ".report.html"
    if out is not None:
        check_html_out(out)
    if args.resamples < 0:
        raise UserError(f"--resamples: must be 0 or more, got {args.resamples}")
    with open_store(args.store) as store:
        try:
            log(f"study report: computing (bootstrap intervals: {args.resamples} resamples) ...")
            quality = study_quality(store, args.study, args.judge, resamples=args.resamples)
        except StoreError as err:
            raise UserError(str(err)) from None
    if out is not None:
        write_study_report(quality, out)
        log(f"study report: written to {Path(out).resolve()}")
    if args.json:
        data = quality.to_dict()
        if out is not None:
            data["report"] = str(Path(out).resolve())
        print_json(data)
        return 0
    done = sum(r.done for r in quality.raters)
    total = sum(r.total for r in quality.raters)
    alpha = quality.alpha_levels["interval"]
    ci = f" [{alpha.ci.low:.2f}, {alpha.ci.high:.2f}]" if alpha.ci else ""
    print(
        f"study '{quality.study}': {done}/{total} trials rated; Krippendorff's alpha (score, interval) "
        + (f"{alpha.alpha:.3f}{ci}" if alpha.alpha is not None else alpha.reason)
    )
    for r in quality.raters:
        flags = "; ".join(f"{f.code}: {f.message}" for f in r.flags) or "no flags"
        print(f"  {r.rater:<12} {r.done}/{r.total}  {flags}")
    print(Path(out).resolve())
    return 0


def check_html_out(path: str) -> None:
    """Exit with a clear error, before any work, when ``path`` cannot take an HTML report."""
    import os

    if not path.lower().endswith(".html"):
        raise UserError(f"{path}: the report must end in .html")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise UserError(f"{path}: folder {folder} does not exist")


def run_add_rater(args) -> int:
    from motionscope.engine.rating.store import StoreError

    with open_store(args.store) as store:
        try:
            info = store.study(args.study)
            store.add_rater(info.id, args.rater)
            n = len(store.assignments(info.id, args.rater.strip()))
        except StoreError as err:
            raise UserError(str(err)) from None
    print(f"{args.store}: rater '{args.rater.strip()}' enrolled in '{info.name}' with {n} trials")
    return 0


def run_export(args) -> int:
    from motionscope.engine.rating.exchange import export_assessments, export_ratings
    from motionscope.engine.rating.store import StoreError

    with open_store(args.store) as store:
        try:
            if args.what == "ratings":
                n = export_ratings(store, args.study, args.out, latest_only=args.latest)
            else:
                n = export_assessments(store, args.study, args.out, judge=args.judge)
        except StoreError as err:
            raise UserError(str(err)) from None
    log(f"study export: {n} {args.what} rows")
    print(Path(args.out).resolve())
    return 0


def run_import(args) -> int:
    from motionscope.engine.rating.exchange import import_ratings
    from motionscope.engine.rating.store import StoreError

    with open_store(args.store) as store:
        try:
            counts = import_ratings(store, args.study, args.file)
        except StoreError as err:
            raise UserError(str(err)) from None
    print(f"{args.file}: {counts['added']} ratings added, {counts['skipped']} already present")
    return 0
