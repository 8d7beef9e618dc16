"""The live view: the samples of a running flight reach a client in order, and a run watched
live has the numbers of the same run unwatched (the observer only reads the rows)."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from quadsim.orchestrator.cosim.live import LIVE_RATE, LiveFeed, LiveObserver

import quadsim


def _samples(feed: LiveFeed) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    got = feed.since(0)
    seqs = [b["seq"] for b in got["batches"]]
    assert seqs == list(range(1, len(seqs) + 1))  # numbered in order, none missing
    t = np.array([x for b in got["batches"] for x in b["time"]])
    cols = {c: np.array([x for b in got["batches"] for x in b["values"][c]])
            for c in got["columns"]}
    return t, cols


def _check_equal_rows(t: np.ndarray, cols: dict[str, np.ndarray], data: np.ndarray) -> None:
    assert np.all(np.diff(t) > 0)  # in time order, each row once
    rows = np.searchsorted(data["time"], t)
    np.testing.assert_array_equal(data["time"][rows], t)
    for c, values in cols.items():  # the values themselves, unrounded: exactly
        np.testing.assert_array_equal(data[c][rows], values, err_msg=c)


def test_in_process_run_streams_every_row_in_order_and_unchanged() -> None:
    feed = LiveFeed()
    started = time.perf_counter()
    watched = quadsim.simulate("closed_loop", stop_time=2.0, flavour="in-process",
                               observers=[LiveObserver(feed, label="closed_loop")])
    wall = time.perf_counter() - started
    plain = quadsim.simulate("closed_loop", stop_time=2.0, flavour="in-process")
    for name in plain.dtype.names:  # watched or not: the same numbers, bit for bit
        np.testing.assert_array_equal(watched[name], plain[name], err_msg=name)
    t, cols = _samples(feed)
    assert len(t) == len(plain)  # 2001 rows < LIVE_POINTS: every one is streamed
    _check_equal_rows(t, cols, plain)
    got = feed.since(0)
    assert got["done"] and got["error"] is None and got["fraction"] == 1.0
    # at most LIVE_RATE batches a second of wall time, plus the last one at the end
    assert len(got["batches"]) <= LIVE_RATE * wall + 2


@pytest.mark.native
def test_compiled_run_streams_a_decimated_copy_ending_with_the_last_row() -> None:
    feed = LiveFeed()
    watched = quadsim.simulate("closed_loop", stop_time=5.0, flavour="compiled",
                               observers=[LiveObserver(feed, points=700)])
    plain = quadsim.simulate("closed_loop", stop_time=5.0, flavour="compiled")
    for name in plain.dtype.names:
        np.testing.assert_array_equal(watched[name], plain[name], err_msg=name)
    t, cols = _samples(feed)
    # 5001 rows // 700 points: one row in 7 (rows 0, 7, 14, ...), then the last
    np.testing.assert_array_equal(t, np.r_[plain["time"][::7], plain["time"][-1]])
    _check_equal_rows(t, cols, plain)


@pytest.mark.integration
def test_pythonfmu_fmus_stream_too(pythonfmu_fmus: Path) -> None:
    feed = LiveFeed()
    watched = quadsim.simulate("closed_loop", stop_time=0.2, fmu_dir=pythonfmu_fmus,
                               observers=[LiveObserver(feed)])
    t, cols = _samples(feed)
    assert len(t) == len(watched)
    _check_equal_rows(t, cols, watched)


def _poll(url: str, out: list[dict], stop: threading.Event) -> None:
    import json
    import urllib.request

    seq, run = 0, None
    while not stop.is_set():
        query = f"{url}?since={seq}" + (f"&run={run}" if run is not None else "")
        try:
            with urllib.request.urlopen(query, timeout=5) as r:
                got = json.load(r)
        except OSError:
            time.sleep(0.05)
            continue
        if got["run"]:
            out.append(got)
            seq, run = got["seq"], got["run"]
            if got["done"]:
                return
        time.sleep(0.05)


@pytest.mark.integration
def test_quadsim_run_live_serves_the_samples_to_a_client(tmp_path: Path) -> None:
    """``quadsim run --live`` in a subprocess (its browser: a no-op command); this test is the
    page: it polls the live feed until the run is done."""
    env = dict(os.environ, BROWSER="true")  # webbrowser runs `true URL`: no window
    live_csv, plain_csv = tmp_path / "live.csv", tmp_path / "plain.csv"
    common = ["closed_loop", "--in-process", "--stop-time", "1", "--no-plots", "--quiet"]
    proc = subprocess.Popen([sys.executable, "-m", "quadsim", "run", *common, "--live",
                             "--output", str(live_csv)], env=env, cwd=tmp_path,
                            stderr=subprocess.PIPE, text=True)
    url = None
    lines = []
    for line in proc.stderr:  # "live view: http://127.0.0.1:PORT/live"
        lines.append(line)
        if "live view:" in line:
            url = line.split("live view:", 1)[1].strip().replace("/live", "/live/feed")
            break
    assert url is not None, "".join(lines)
    assert url.startswith("http://127.0.0.1:")  # loopback only
    answers: list[dict] = []
    stop = threading.Event()
    client = threading.Thread(target=_poll, args=(url, answers, stop))
    client.start()
    try:
        rest = proc.stderr.read()
        assert proc.wait(timeout=300) == 0, "".join(lines) + rest
    finally:
        stop.set()
        client.join(10)
    subprocess.run([sys.executable, "-m", "quadsim", "run", *common, "--output",
                    str(plain_csv)], env=env, cwd=tmp_path, check=True)
    plain = quadsim.read_results(plain_csv)
    live = quadsim.read_results(live_csv)
    for c in plain.columns:  # --live or not: the same numbers (17 digits: exact)
        np.testing.assert_array_equal(live[c].to_numpy(), plain[c].to_numpy(), err_msg=c)
    batches = [b for a in answers for b in a["batches"]]
    assert answers[-1]["done"] and answers[-1]["error"] is None
    assert [b["seq"] for b in batches] == list(range(1, len(batches) + 1))
    t = np.array([x for b in batches for x in b["time"]])
    z = np.array([x for b in batches for x in b["values"]["plant.z"]])
    np.testing.assert_array_equal(t, plain["time"].to_numpy())  # 1001 rows: all of them
    np.testing.assert_array_equal(z, plain["plant.z"].to_numpy())
