"""``motionscope study``: create, list, export and import rating studies in a store.

    motionscope study create STORE --demo [--raters a,b,c,d] [--raters-per-item K] [--seed S]
    motionscope study create STORE --spec STUDY.json
    motionscope study list STORE [--json]
    motionscope study add-rater STORE NAME [--study NAME]
    motionscope study export STORE --out ratings.csv|ratings.jsonl [--what ratings|assessments] [--latest]
    motionscope study import STORE ratings.csv|ratings.jsonl [--study NAME]

A study spec (``--spec``) is JSON: ``{"name", "raters": [...], "raters_per_item", "seed",
"rubric": "rubric.json" (optional; default: the paper's), "items": [{"key", "prompt",
"actions": [...], "family", "motions": {"method": "motion file", ...}}, ...]}``; motion paths
are relative to the spec file and may be anything ``motionscope info`` reads.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from motionscope.cli.common import UserError, log, print_json


def register(subparsers) -> None:
    parser = subparsers.add_parser("study", help="create, list, export and import rating studies",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="study_command", metavar="ACTION", required=True)

    create = sub.add_parser("create", help="create a study in a store (the store is created if needed)")
    create.add_argument("store", metavar="STORE", help="rating store (SQLite file)")
    source = create.add_mutually_exclusive_group(required=True)
    source.add_argument("--demo", action="store_true",
                        help="the demo study from the procedural library (clean clips and degraded versions)")
    source.add_argument("--spec", metavar="FILE", help="a study spec JSON file (see `motionscope study --help`)")
    create.add_argument("--name", default=None, help="study name (default: 'demo' or the spec's)")
    create.add_argument("--raters", default=None, help="comma-separated rater names (demo default: rater1..rater4)")
    create.add_argument("--raters-per-item", type=int, default=None, help="raters who see each item (default: all)")
    create.add_argument("--seed", type=int, default=None, help="seed of the assignment order and sides (default 0)")
    create.add_argument("--prompts", type=int, default=None, help="demo: number of prompts (default 8)")
    create.add_argument("--rubric", default=None, metavar="FILE", help="rubric JSON (default: the paper's rubric)")
    create.add_argument("--tokenizer", default=None, metavar="CKPT",
                        help="demo: tokenizer checkpoint for the 'tokenizer' reconstruction version "
                             "(default: the shipped motionscope/data/tokenizer_demo.pt when present)")
    create.add_argument("--json", action="store_true", help="print the result as JSON")
    create.set_defaults(func=run_create)

    lst = sub.add_parser("list", help="list the studies in a store with their progress")
    lst.add_argument("store", metavar="STORE")
    lst.add_argument("--json", action="store_true")
    lst.set_defaults(func=run_list)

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
    from motionscope.engine.rating.study import StudyItem, StudySpec

    spec_path = Path(path)
    try:
        data = json.loads(spec_path.read_text(encoding="utf-8"))
    except OSError as err:
        raise UserError(f"{path}: cannot read ({err.strerror})") from None
    except json.JSONDecodeError as err:
        raise UserError(f"{path}: not valid JSON ({err.msg}, line {err.lineno})") from None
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
        items.append(StudyItem(key=str(it["key"]), prompt=str(it["prompt"]), actions=tuple(it["actions"]),
                               motions=motions, family=str(it.get("family", "")), category=str(it.get("category", ""))))
    rubric_file = args.rubric or (str(spec_path.parent / data["rubric"]) if data.get("rubric") else None)
    try:
        rubric = Rubric.load(rubric_file) if rubric_file else Rubric.default()
    except RubricError as err:
        raise UserError(str(err)) from None
    return StudySpec(name=args.name or str(data.get("name", spec_path.stem)), items=items,
                     raters=_raters(args.raters, list(data.get("raters") or [])),
                     raters_per_item=args.raters_per_item if args.raters_per_item is not None else data.get("raters_per_item"),
                     seed=args.seed if args.seed is not None else int(data.get("seed", 0)), rubric=rubric,
                     description=str(data.get("description", "")))


def run_create(args) -> int:
    from motionscope.engine.rating.rubric import Rubric, RubricError
    from motionscope.engine.rating.store import StoreError
    from motionscope.engine.rating.study import StudyError

    if args.demo:
        from motionscope.assets_procedural.demo_study import demo_study

        try:
            rubric = Rubric.load(args.rubric) if args.rubric else Rubric.default()
        except RubricError as err:
            raise UserError(str(err)) from None
        log("study: generating the demo study's motions ...")
        try:
            spec = demo_study(name=args.name or "demo",
                              raters=_raters(args.raters, [f"rater{i}" for i in range(1, 5)]),
                              raters_per_item=args.raters_per_item, seed=args.seed or 0,
                              num_prompts=args.prompts or 8, rubric=rubric, tokenizer_checkpoint=args.tokenizer)
        except (ValueError, FileNotFoundError) as err:
            raise UserError(f"--demo: {err}") from None
    else:
        spec = _spec_from_file(args.spec, args)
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
        print(f"{args.store}: study '{info.name}': {summary['items']} items, {summary['sequences']} motions, "
              f"{len(summary['raters'])} raters ({', '.join(summary['raters'])}), seed {info.seed}")
    return 0


def _summary(store, info) -> dict:
    raters = store.raters(info.id)
    progress = {}
    for r in raters:
        mine = store.assignments(info.id, r)
        progress[r] = {"done": sum(a.revision > 0 for a in mine), "total": len(mine)}
    return {"study": info.name, "rubric": info.rubric.identity, "seed": info.seed,
            "raters_per_item": info.raters_per_item, "items": len(store.items(info.id)),
            "sequences": len(store.sequences(info.id)), "raters": raters, "progress": progress,
            "judges": store.judges(info.id), "created_at": info.created_at}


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
        print(f"{s['study']}: {s['items']} items, {s['sequences']} motions, rubric {s['rubric']}, "
              f"{done}/{total} trials rated, judges: {', '.join(s['judges']) or 'none'}")
        for r, p in s["progress"].items():
            print(f"  {r}: {p['done']}/{p['total']}")
    return 0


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
