"""What the live view costs a run: the same flight with and without ``--live``'s observer.

Each repetition runs the flight twice, interleaved (plain, then watched; the order swapped
every other repetition so neither always runs on a warmer machine): plain is
``simulate(...)``; watched adds a :class:`~quadsim.orchestrator.cosim.live.LiveObserver` to
a :class:`~quadsim.orchestrator.cosim.live.LiveFeed` (the live tab's 11 columns) *and* a client thread that fetches and
JSON-encodes what is new every 60 ms, as the page's poll does through ``/live/feed`` (so the
encoding's CPU time, in another thread of the same process, is counted). It reports the
medians of the process's CPU time (every thread) and of the wall time, and their ratios
watched/plain. The target: at most 1.05 (streaming never slows the run by more than 5 %).

Run: ``python benchmarks/bench_live.py [--repeat 5] [--flavours compiled,in-process]``
(compiled: the 150 s default flight; in-process: its first 10 s). The compiled twins need a
C compiler; the numbers are for one shared machine: read the ratios, measured side by side.
"""

from __future__ import annotations

import argparse
import json
import statistics
import threading
import time

import quadsim
from quadsim.orchestrator.cosim.live import LiveFeed, LiveObserver

try:  # the columns the live tab streams (the app extra); else every column
    from quadsim.app.server import LIVE_COLUMNS
except ImportError:
    LIVE_COLUMNS = None

HORIZON = {"compiled": 150.0, "in-process": 10.0, "native": 150.0}
POLL_S = 0.06  # the live tab's poll period (quadsim.app.server.LIVE_POLL_MS)


def _client(feed: LiveFeed, stop: threading.Event) -> None:
    """The page's poll: what is new since the last answer, encoded as the server sends it."""
    seq, run = 0, None
    while not stop.is_set():
        got = feed.since(seq, run)
        json.dumps(got)
        seq, run = got["seq"], got["run"]
        stop.wait(POLL_S)


def one(flavour: str, watched: bool) -> tuple[float, float]:
    """(CPU s, wall s) of one run."""
    observers, stop, client = [], threading.Event(), None
    if watched:
        feed = LiveFeed()
        observers = [LiveObserver(feed, LIVE_COLUMNS)]
        client = threading.Thread(target=_client, args=(feed, stop), daemon=True)
        client.start()
    cpu, wall = time.process_time(), time.perf_counter()
    quadsim.simulate("closed_loop", stop_time=HORIZON[flavour], flavour=flavour,
                     observers=observers)
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    stop.set()
    if client is not None:
        client.join()
    return cpu, wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--flavours", default="compiled,in-process")
    args = ap.parse_args()
    for flavour in args.flavours.split(","):
        one(flavour, False)  # warm-up: builds, caches, imports
        times: dict[bool, list[tuple[float, float]]] = {False: [], True: []}
        for r in range(max(3, args.repeat)):
            for watched in ((False, True) if r % 2 == 0 else (True, False)):
                times[watched].append(one(flavour, watched))
        med = {w: (statistics.median(c for c, _ in v), statistics.median(t for _, t in v))
               for w, v in times.items()}
        print(f"{flavour}, {HORIZON[flavour]:g} s flight, {len(times[False])} repetitions:")
        for w, label in ((False, "plain  "), (True, "watched")):
            print(f"  {label}  CPU {med[w][0]:.3f} s  wall {med[w][1]:.3f} s")
        print(f"  ratio watched/plain: CPU {med[True][0] / med[False][0]:.3f}, "
              f"wall {med[True][1] / med[False][1]:.3f} (target <= 1.05)")


if __name__ == "__main__":
    main()
