"""The app's page in a real browser: Debian's chromium, headless, driven by Playwright.

``quadsim app`` is started as users start it (a subprocess, in a scratch folder: its files
go to ``results/app/`` there). The test picks closed_loop, runs it, changes controller.Kp_z,
runs again, and checks that the altitude trace changed and that the metrics table shows both
runs; a bad value shows the command line's refusal next to its field; a failed run shows its
message and keeps the plots. Screenshots go to ``$QUADSIM_SCREENSHOTS`` (default: the test's
scratch folder); ``docs/images/app.png`` was made so.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
#: a run of the 150 s flight on a loaded 2-core machine, page updates included, s
RUN_TIMEOUT_MS = 240_000

pytestmark = [pytest.mark.integration, pytest.mark.native]


@pytest.fixture(scope="module")
def app_url(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    folder = tmp_path_factory.mktemp("app")
    proc = subprocess.Popen([sys.executable, "-m", "quadsim", "app", "--no-browser", "--port",
                             "0"], cwd=folder, stderr=subprocess.PIPE, text=True)
    try:
        url = None
        for line in proc.stderr:  # "quadsim app at http://127.0.0.1:PORT/ (Ctrl-C to stop)"
            if "quadsim app at " in line:
                url = line.split("quadsim app at ", 1)[1].split()[0]
                break
        assert url is not None and url.startswith("http://127.0.0.1:"), "no address printed"
        yield url
    finally:
        proc.terminate()
        proc.wait(timeout=30)


@pytest.fixture(scope="module")
def page(app_url: str) -> Iterator[Any]:
    if not os.access(CHROMIUM, os.X_OK):
        pytest.fail(f"no chromium at {CHROMIUM}: apt-get install -y chromium (the browser "
                    "tests drive Debian's chromium headless)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        pg = browser.new_page(viewport={"width": 1400, "height": 1000})
        pg.set_default_timeout(RUN_TIMEOUT_MS)
        pg.goto(app_url)
        pg.wait_for_selector("#params details[open] table")
        yield pg
        browser.close()


def _shots() -> Path:
    return Path(os.environ.get("QUADSIM_SCREENSHOTS", "."))


def _run(page: Any, number: int) -> None:
    page.click("#run")
    page.wait_for_selector(f"#status:has-text('run #{number} done')")


def _field(page: Any, name: str) -> Any:
    return page.locator(f"[id*='\"name\":\"{name}\"'][id*='\"type\":\"param\"']")


def _altitude(page: Any, label_start: str) -> list[float]:
    """The y values of the height trace of the run whose label starts so (tracking figure)."""
    find = """(label) => {
        const fig = document.querySelector('#fig-tracking .js-plotly-plot');
        const tr = fig && fig._fullData && fig._fullData.find(
            t => t.name.startsWith(label) && t.yaxis === 'y');
        return tr ? Array.from(tr.y) : null;
    }"""
    page.wait_for_function(find, arg=label_start)  # the figure follows the status
    return page.evaluate(find, label_start)


def test_tune_a_gain_and_compare_the_two_runs(page: Any, tmp_path: Path) -> None:
    _run(page, 1)
    before = _altitude(page, "#1 ")
    field = _field(page, "controller.Kp_z")
    assert float(field.input_value()) == 5.8  # the thesis gain, from the model description
    field.fill("9")
    field.press("Enter")
    _run(page, 2)
    page.wait_for_selector("#metrics th:has-text('#2 closed_loop')")
    heads = page.locator("#metrics th").all_inner_texts()
    assert heads == ["metric", "unit", "#1 closed_loop", "#2 closed_loop (controller.Kp_z=9)"]
    after = _altitude(page, "#2 ")
    assert _altitude(page, "#1 ") == before  # the baseline is overlaid as it was
    assert len(after) == len(before) and after != before  # Kp_z changed the altitude
    iae = page.locator("#metrics tr:has(td:text-is('altitude_iae')) td").all_inner_texts()
    assert iae[1] == "m.s" and iae[2] != iae[3]
    assert "--set controller.Kp_z=9" in page.inner_text("#command")
    shots = _shots() if "QUADSIM_SCREENSHOTS" in os.environ else tmp_path
    shots.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(shots / "app.png"))
    assert (shots / "app.png").stat().st_size > 10_000


def test_a_bad_value_shows_the_command_lines_refusal(page: Any) -> None:
    from quadsim.orchestrator.cli.options import UsageError, parse_set

    field = _field(page, "controller.Kp_z")
    field.fill("abc")
    field.press("Enter")
    page.click("#run")
    error = page.locator("[id*='\"name\":\"controller.Kp_z\"'][id*='param-error']")
    error.wait_for()
    page.wait_for_function("(e) => e.innerText.length > 0", arg=error.element_handle())
    with pytest.raises(UsageError) as cli:
        parse_set(["controller.Kp_z=abc"])
    assert error.inner_text() == str(cli.value)


def test_a_failed_run_shows_its_message_and_keeps_the_plots(page: Any) -> None:
    before = _altitude(page, "#2 ")
    field = _field(page, "controller.Kp_z")
    field.fill("-1")  # parses, and the controller refuses it when the run starts
    field.press("Enter")
    page.click("#run")
    page.wait_for_selector("#status:has-text('failed')")
    assert "Kp_z" in page.inner_text("#run-error")
    time.sleep(1.0)  # (a page that redrew would have done so by now)
    assert _altitude(page, "#2 ") == before


def test_the_live_tab_shows_the_last_run(page: Any, app_url: str) -> None:
    page.goto(app_url + "live")
    page.wait_for_selector("#live-status:has-text('closed_loop')")
    page.wait_for_function("""() => {
        const fig = document.querySelector('#live-graph .js-plotly-plot');
        return fig && fig._fullData && fig._fullData[0].x.length > 100; }""")
    n = page.evaluate("document.querySelector('#live-graph .js-plotly-plot')._fullData[0].x.length")
    assert 100 < n <= 3001  # a decimated copy of the run: at most about LIVE_POINTS rows
    if "QUADSIM_SCREENSHOTS" in os.environ:
        page.screenshot(path=str(_shots() / "app-live.png"))
