"""``quadsim run --live`` and ``--realtime [FACTOR]``: a run watched against the wall clock.

Both add observers to the run (:mod:`quadsim.orchestrator.cosim.live`); neither changes its
numbers. ``--live`` serves the browser app from this process (loopback, port 8050 or a free
one), opens its live tab, waits up to :data:`CONNECT_WAIT` s for the page before the run
starts and up to :data:`LINGER` s after it for the page to have every sample, then stops
serving. ``--realtime`` paces the run and logs the lag and the overruns.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
from collections.abc import Iterator
from typing import Any

from quadsim.orchestrator.cli.options import UsageError

__all__ = ["CONNECT_WAIT", "LINGER", "LIVE_OPTIONS", "add_live_arguments", "watching"]

logger = logging.getLogger("quadsim")

#: s of wall time a ``--live`` run waits for the page to connect before it starts
CONNECT_WAIT = 15.0
#: s of wall time a ``--live`` run waits after it ends for the page to fetch the last samples
LINGER = 15.0
#: the options of this module (they change how a run is shown, never its numbers)
LIVE_OPTIONS = ("live", "realtime")
APP_EXTRA = ("--live needs the app extra: pip install \"quadsim[app]\" (in a checkout: "
             "pip install -e \".[app]\"; dash, plotly)")


def _factor(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: the factor must be a positive number")
    return value


def add_live_arguments(parser: argparse.ArgumentParser) -> None:
    """``--live`` and ``--realtime [FACTOR]`` of ``quadsim run``."""
    parser.add_argument("--live", action="store_true",
                        help="watch the run in the browser app's live tab as it goes (needs "
                        "the app extra)")
    parser.add_argument("--realtime", nargs="?", type=_factor, const=1.0, default=None,
                        metavar="FACTOR", help="pace the run to the wall clock, FACTOR "
                        "simulated seconds per second (default 1); reports the lag and any "
                        "overrun (put it after the scenario name)")


def _report(report: Any) -> None:
    """The pacing's one line: a warning when a step overran its real-time budget."""
    logger.log(logging.WARNING if report.overruns else logging.INFO, "%s", report.text())


@contextlib.contextmanager
def watching(args: argparse.Namespace, label: str) -> Iterator[list[Any]]:
    """The observers ``--live`` and ``--realtime`` add to a run (none without them); the live
    view's server runs for the body of the ``with``."""
    from quadsim.orchestrator.cosim.live import LiveFeed, LiveObserver, RealtimePacer

    observers: list[Any] = []
    factor = getattr(args, "realtime", None)
    if factor is not None:
        observers.append(RealtimePacer(factor, on_report=_report))
    if not getattr(args, "live", False):
        yield observers
        return
    try:
        from quadsim.app import LiveServer
        from quadsim.app.server import LIVE_COLUMNS
    except ImportError:
        raise UsageError(APP_EXTRA) from None
    feed = LiveFeed()
    server = LiveServer(feed)
    try:
        logger.warning("live view: %s", server.url)
        if server.open():
            feed.wait_client(CONNECT_WAIT)
        observers.append(LiveObserver(feed, LIVE_COLUMNS, label=label))
        yield observers
        if feed.done and not feed.wait_delivered(LINGER):
            logger.info("live view: no page fetched the end of the run within %g s", LINGER)
    finally:
        server.close()
