"""``motionscope align STORE [--judge NAME] [--json] [--report OUT.html]``: does the judge agree
with the humans?

Per motion, the mean of the raters' latest 1-10 scores (H) against the judge's 0-10 rubric
score (G): Pearson r with t, p, a Fisher-z 95% CI and a bootstrap 95% CI, Spearman (with a
bootstrap CI), Kendall; the same per category (single / multi-action), per action family
and per rater; each rater against the mean of the others; Krippendorff's alpha among the
raters at the nominal, ordinal, interval and ratio levels with bootstrap 95% CIs, for the
score and each rubric dimension; gold accuracy of each rater and of the judge. Gold items
and repeat trials are left out of the correlations and alpha. Degenerate cases (n < 3, a
constant rater, no overlap, a rater with no ratings) are reported with a reason.
``--report OUT.html`` writes an HTML file with the plots, and next to it the study report
(OUT.study.html: how much to trust each rater), which it links to.
"""

from __future__ import annotations

import argparse

from motionscope.cli.common import UserError, log, print_json


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "align",
        help="judge-human alignment: correlations, alpha, HTML report",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("store", metavar="STORE", help="rating store (SQLite file)")
    parser.add_argument("--judge", default=None, help="judge name (default: the study's only judge)")
    parser.add_argument("--study", default=None, help="study name (default: the store's only study)")
    parser.add_argument(
        "--body-model", default=None, metavar="PATH", help="--view: SMPL-X model .npz (default: procedural body)"
    )
    parser.add_argument("--report", default=None, metavar="OUT.html", help="write the HTML report here")
    parser.add_argument("--json", action="store_true", help="print every number as one JSON object")
    parser.add_argument(
        "--resamples",
        type=int,
        default=2000,
        metavar="B",
        help="bootstrap resamples of every interval (default 2000; 0: none)",
    )
    parser.add_argument(
        "--view",
        action="store_true",
        help="open the alignment panel in the app (live: refreshes while a study runs; "
        "click a point to see the item with the judge's and the raters' labels)",
    )
    parser.add_argument("--headless", action="store_true", help="--view offscreen; use with --screenshot")
    parser.add_argument("--screenshot", metavar="OUT.png", help="--view: save a capture after 30 frames and exit")
    parser.set_defaults(func=run)


def view(args) -> int:
    from motionscope.cli.common import body_model_from_args
    from motionscope.cli.screen import open_platform
    from motionscope.cli.study import open_store
    from motionscope.engine.io._atomic import atomic_output
    from motionscope.engine.rating.alignment_view import AlignmentView
    from motionscope.viewer.ui.screens.registry import open_app

    if args.headless and not args.screenshot:
        raise UserError("--headless needs --screenshot OUT.png")
    with open_store(args.store) as store:
        panel_view = AlignmentView(store, judge=args.judge, study=args.study)
        if panel_view.result is None:
            raise UserError(panel_view.error)
        platform = open_platform((1600, 900), args.headless)
        app = open_app(
            "alignment", panel_view, platform, body_model=body_model_from_args(args), persist=not args.headless
        )
        try:
            if args.screenshot:
                import imageio.v3 as iio

                for _ in range(29):
                    app.step()
                with atomic_output(args.screenshot) as handle:
                    handle.write(iio.imwrite("<bytes>", app.capture(), extension=".png"))
                log(f"wrote {args.screenshot}")
            else:
                app.run()
        finally:
            app.close()
    return 0


def _line(name: str, c) -> str:
    if not c.ok:
        return f"  {name:<22} n={c.n:<4} {c.status}: {c.reason}"
    ci = f"[{c.ci_low:.2f}, {c.ci_high:.2f}]" if c.ci_low is not None else "[-]"
    boot = f"[{c.pearson_boot.low:.2f}, {c.pearson_boot.high:.2f}]" if c.pearson_boot else "[-]"
    rho_boot = f" {c.spearman_boot.low:.2f}..{c.spearman_boot.high:.2f}" if c.spearman_boot else ""
    t = f"{c.t:.2f}" if c.t is not None else "inf"
    return (
        f"  {name:<22} n={c.n:<4} r={c.pearson_r:+.3f} t={t} p={c.p:.3g} 95% CI {ci} (Fisher z) {boot} (bootstrap) "
        f"rho={c.spearman_rho:+.3f}{rho_boot} tau={c.kendall_tau:+.3f}"
    )


def study_report_path(report: str) -> str:
    """Where ``align --report OUT.html`` puts the study report: OUT.study.html beside it."""
    return report[: -len(".html")] + ".study.html"


def judge_notes(store, study_id: int, judge: str) -> list[str]:
    not_judged = sorted({d for a in store.assessments(study_id, judge) for d in a["not_judged"]})
    if not not_judged:
        return []
    return [
        f"Judge '{judge}' does not judge {', '.join(not_judged)}: its scores are rubric scores over the "
        "other dimensions, rescaled to 10."
    ]


def run(args) -> int:
    import os

    from motionscope.cli.study import check_html_out, open_store
    from motionscope.engine.rating.alignment import align_store
    from motionscope.engine.rating.report import write_report
    from motionscope.engine.rating.store import StoreError
    from motionscope.engine.rating.study_report import study_quality, write_study_report

    if args.view:
        return view(args)
    if args.resamples < 0:
        raise UserError(f"--resamples: must be 0 or more, got {args.resamples}")
    if args.report:
        check_html_out(args.report)
    with open_store(args.store) as store:
        try:
            result = align_store(store, args.study, args.judge, resamples=args.resamples)
        except StoreError as err:
            raise UserError(str(err)) from None
        if result.judge is None:
            notes = [
                f"study '{result.study}' has no judge scores yet: run `motionscope judge {args.store} "
                "--judge heuristic` (or another judge) first; below is the agreement among the raters only."
            ]
            log(f"align: {notes[0]}")
        else:
            notes = judge_notes(store, store.study(result.study).id, result.judge)
        quality = (
            study_quality(store, result.study, result.judge, resamples=args.resamples, alignment=result)
            if args.report
            else None
        )
    if args.report:
        study_path = study_report_path(args.report)
        write_study_report(quality, study_path, align_report=os.path.basename(args.report))
        path = write_report(result, args.report, notes, study_report=os.path.basename(study_path))
        log(f"align: report written to {path}, the study report to {study_path}")
    if args.json:
        out = result.to_dict()
        out["notes"] = notes
        if args.report:
            out["report"] = os.path.abspath(args.report)
            out["study_report"] = os.path.abspath(study_report_path(args.report))
        print_json(out)
        return 0
    if result.judge is None:
        print(f"study '{result.study}': no judge scores (run `motionscope judge` first); agreement among raters:")
    else:
        print(
            f"study '{result.study}', judge '{result.judge}': {len(result.paired())} motions with judge and human scores"
        )
        for n in notes:
            print(f"note: {n}")
        print(_line("overall", result.overall))
        for name, c in result.per_category.items():
            print(_line(f"category {name}", c))
        for name, c in result.per_family.items():
            print(_line(f"family {name}", c))
        for name, c in result.per_evaluator.items():
            print(_line(f"rater {name}", c))
    for name, c in result.per_rater_vs_others.items():
        print(_line(f"{name} vs other raters", c))
    without = result.raters.get("without_ratings") or []
    if without:
        print(f"  raters with no ratings yet: {', '.join(without)}")
    for level, rel in result.reliability_levels.items():
        alpha = (
            f"{rel.alpha:.3f}" + (f" [{rel.ci.low:.2f}, {rel.ci.high:.2f}]" if rel.ci else "")
            if rel.alpha is not None
            else f"undefined ({rel.reason})"
        )
        print(f"  Krippendorff's alpha (score, {level}): {alpha} over {rel.pairable_units} motions rated by 2+ raters")
    if any(result.excluded.values()):
        print("  left out: " + ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in result.excluded.items() if v))
    if args.report:
        print(os.path.abspath(args.report))
    return 0
