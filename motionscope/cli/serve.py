"""``motionscope serve STORE``: the web rating page for remote raters.

    motionscope serve STORE [--host 127.0.0.1] [--port 8765] [--body-model PATH]

Serves the page and its JSON API over the rating store (the same file the desktop ``rate``
screen and ``align`` use). Raters sign in with their own link from
``motionscope study invite STORE --rater NAME``; ``motionscope study revoke`` cuts a link
off. Binds to loopback unless ``--host`` says otherwise (then put it behind HTTPS: the
sign-in token travels with every request). One log line per request on stderr, never a
token. Stop with Ctrl-C.
"""

from __future__ import annotations

import argparse
import gc
import ipaddress
import logging
import socket
import sys

from motionscope.cli.common import UserError, add_body_model_argument, log

DEFAULT_PORT = 8765


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "serve",
        help="serve the web rating page for remote raters",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("store", metavar="STORE", help="rating store (SQLite file)")
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to bind (default 127.0.0.1: this machine only; 0.0.0.0 for every interface)",
    )
    p.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"port (default {DEFAULT_PORT})")
    add_body_model_argument(p)
    p.add_argument("--quiet", action="store_true", help="no per-request log lines")
    p.set_defaults(func=run)


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def run(args) -> int:
    import uvicorn

    from motionscope.engine.rating.store import StoreError
    from motionscope.viewer.web.server import create_app

    if not 1 <= args.port <= 65535:
        raise UserError(f"--port: must be 1-65535, got {args.port}")
    loader = None
    if args.body_model is not None:
        from motionscope.cli.common import body_model_from_args

        loader = lambda: body_model_from_args(args)  # noqa: E731  (loaded on first parameter motion)
    try:
        app = create_app(args.store, body_model_loader=loader)
    except StoreError as err:
        raise UserError(str(err)) from None
    try:  # a clear message for a busy port, before uvicorn's traceback-y one
        family = socket.AF_INET6 if ":" in args.host else socket.AF_INET
        with socket.socket(family, socket.SOCK_STREAM) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            probe.bind((args.host, args.port))
    except OSError as err:
        raise UserError(f"{args.host}:{args.port}: cannot listen ({err.strerror})") from None
    if not _is_loopback(args.host):
        log(
            f"serve: listening on {args.host}, reachable from other machines; sign-in tokens travel with "
            "every request, so put this behind HTTPS (a reverse proxy) for raters outside your network"
        )
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(asctime)s %(message)s", "%H:%M:%S"))
    web_log = logging.getLogger("motionscope.web")
    web_log.addHandler(handler)
    web_log.setLevel(logging.WARNING if args.quiet else logging.INFO)
    shown = "127.0.0.1" if args.host in ("0.0.0.0", "::") else args.host
    url = f"http://{'[' + shown + ']' if ':' in shown else shown}:{args.port}"
    print(f"{args.store}: serving the rating page at {url}/ (Ctrl-C stops)", flush=True)
    log(f"serve: invite a rater with: motionscope study invite {args.store} --rater NAME --url {url}")
    # Everything loaded so far (numpy, the store, the page's shaders: ~180k objects) lives as
    # long as the server: frozen out of the collector's sight, so that a full collection,
    # which would walk them all for ~140 ms, does not stall the requests that arrive meanwhile.
    gc.collect()
    gc.freeze()
    # uvicorn's own access log would print query strings; ours prints paths only. No proxy
    # headers: nothing here uses the client's address. httptools parses HTTP when installed.
    uvicorn.run(app, host=args.host, port=args.port, log_level="warning", access_log=False, proxy_headers=False)
    return 0
