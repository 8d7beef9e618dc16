"""``quadsim app``: the browser app (choose, tune, fly, compare, download)."""

from __future__ import annotations

import argparse
from typing import Any

from quadsim.orchestrator.cli.options import EXIT_OK, UsageError

APP_EXTRA = ("the browser app needs the app extra: pip install \"quadsim[app]\" (in a checkout: "
             "pip install -e \".[app]\"; dash, plotly)")


def add_app_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to serve on (default 127.0.0.1: this machine only)")
    parser.add_argument("--port", type=int, default=8050, help="port (default 8050)")
    parser.add_argument("--no-browser", action="store_true",
                        help="do not open a browser (the address is printed)")
    parser.set_defaults(execute=run_app)


def run_app(args: argparse.Namespace) -> int:
    try:
        import dash  # noqa: F401
    except ImportError:
        raise UsageError(APP_EXTRA) from None
    from quadsim.app import serve

    try:
        serve(args.host, args.port, open_browser=not args.no_browser)
    except KeyboardInterrupt:
        pass
    return EXIT_OK


def register(subparsers: Any) -> None:
    add_app_arguments(subparsers.add_parser(
        "app", help="the browser app: choose, tune, fly, compare, download",
        description="Serve the browser app: pick a scenario, tune its parameters, run, "
                    "compare with earlier runs, download; and the live view of quadsim run "
                    "--live."))
