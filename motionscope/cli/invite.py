"""``motionscope study invite`` / ``study revoke``: per-rater links to the web rating page.

    motionscope study invite STORE --rater NAME [--study S] [--url http://127.0.0.1:8765] [--json]
    motionscope study revoke STORE --rater NAME [--study S]

``invite`` prints a link carrying a new sign-in token (256 random bits) after ``#``, which a
browser never sends to a server or to other sites; the store keeps only the token's SHA-256,
so the link printed here is the only copy. A rater may hold several live links (one per
device). ``revoke`` cuts every link of a rater off at once; their ratings stay.
Registered under ``motionscope study`` (see ``motionscope/cli/study.py``).
"""

from __future__ import annotations

from motionscope.cli.common import UserError, print_json

DEFAULT_URL = "http://127.0.0.1:8765"


def register_study_actions(sub) -> None:
    """Add ``invite`` and ``revoke`` to the ``motionscope study`` sub-parsers ``sub``."""
    inv = sub.add_parser("invite", help="print a rater's personal link to the web rating page (motionscope serve)")
    inv.add_argument("store", metavar="STORE")
    inv.add_argument("--rater", required=True, metavar="NAME", help="an enrolled rater (see `study add-rater`)")
    inv.add_argument("--study", default=None, help="study name (default: the store's only study)")
    inv.add_argument(
        "--url", default=DEFAULT_URL, help=f"the address raters reach `motionscope serve` at (default {DEFAULT_URL})"
    )
    inv.add_argument("--json", action="store_true", help="print {rater, study, link} as JSON")
    inv.set_defaults(func=run_invite)

    rev = sub.add_parser("revoke", help="revoke every web link of a rater (their ratings stay)")
    rev.add_argument("store", metavar="STORE")
    rev.add_argument("--rater", required=True, metavar="NAME")
    rev.add_argument("--study", default=None)
    rev.set_defaults(func=run_revoke)


def _check_url(url: str) -> str:
    if not url.startswith(("http://", "https://")) or "#" in url or "?" in url:
        raise UserError(f"--url: expected the server's address like {DEFAULT_URL}, got {url!r}")
    return url.rstrip("/")


def run_invite(args) -> int:
    from motionscope.cli.study import open_store
    from motionscope.engine.rating.store import StoreError

    base = _check_url(args.url)
    with open_store(args.store) as store:
        try:
            info = store.study(args.study)
            token = store.create_invite(info.id, args.rater)
        except StoreError as err:
            raise UserError(str(err)) from None
    link = f"{base}/#t={token}"
    if args.json:
        print_json({"rater": args.rater, "study": info.name, "link": link})
    else:
        print(link)
    return 0


def run_revoke(args) -> int:
    from motionscope.cli.study import open_store
    from motionscope.engine.rating.store import StoreError

    with open_store(args.store) as store:
        try:
            info = store.study(args.study)
            if args.rater not in store.raters(info.id):
                raise StoreError(f"{args.store}: no rater '{args.rater}' in study '{info.name}'")
            n = store.revoke_invites(info.id, args.rater)
        except StoreError as err:
            raise UserError(str(err)) from None
    print(f"{args.store}: revoked {n} link(s) of '{args.rater}' in '{info.name}'")
    return 0
