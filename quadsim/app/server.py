"""The browser app: a Dash page over :mod:`.session` (runs, metrics, downloads) and
:mod:`.figures` (the thesis plots), with a live tab fed by a
:class:`~quadsim.orchestrator.cosim.live.LiveFeed`.

Two tabs:

- *tune*: pick a scenario, edit its parameters (grouped by component, each with unit, range
  and description), ``--at`` events, a seed and the stop time; run; the figures of the run
  overlaid on a baseline (any earlier run of the session) and the flight metrics of both; the
  downloads (CSV, Parquet, MAT) and the command line of the run;
- *live*: the samples of the running flight as they come (the app's own runs, or a
  ``quadsim run --live`` that serves this page), about 20 updates a second.

``GET /live/feed?since=SEQ&run=RUN`` gives the feed as JSON (what a client is missing).
"""

from __future__ import annotations

import logging
import threading
import traceback
from pathlib import Path
from typing import Any

import dash
from dash import ALL, Input, Output, State, dcc, html, no_update

from quadsim.app import figures as F
from quadsim.app.session import (
    APP_DIR,
    DOWNLOAD_FORMATS,
    FieldErrors,
    RunRequest,
    Session,
    metrics_rows,
    parameter_groups,
    scenario_list,
)
from quadsim.orchestrator.cosim.live import LiveFeed, LiveObserver

__all__ = ["LIVE_COLUMNS", "LIVE_POLL_MS", "POLL_MS", "create_app"]

logger = logging.getLogger("quadsim.app")

#: the tune tab checks a running flight this often, ms
POLL_MS = 500
#: the live tab asks for new samples this often, ms (at most about 16 updates a second)
LIVE_POLL_MS = 60
#: what the live tab streams: (column, panel row, scale, label)
LIVE_TRACES = (("plant.z", 1, -1.0, "height"), ("pilot.z_ref", 1, -1.0, "height ref"),
               ("plant.phi", 2, 1.0, "roll"), ("plant.theta", 2, 1.0, "pitch"),
               ("pilot.phi_ref", 2, 1.0, "roll ref"), ("pilot.theta_ref", 2, 1.0, "pitch ref"),
               *[(f"motor{i}.omega", 3, F.RPM, f"motor {i}") for i in range(1, 5)],
               ("battery.v_batt", 4, 1.0, "V_batt"))
LIVE_COLUMNS = tuple(c for c, *_ in LIVE_TRACES)
LIVE_AXES = ("height -Z [m]", "attitude [rad]", "rotor speed [rpm]", "V_batt [V]")
FIGURES = ("tracking", "motors", "battery", "trajectory", "signals")


class _Job:
    """The one flight the tune tab runs in the background."""

    def __init__(self) -> None:
        self.thread: threading.Thread | None = None
        self.fraction = 0.0
        self.record: Any = None
        self.failure: str | None = None

    @property
    def running(self) -> bool:
        return self.thread is not None and self.thread.is_alive()


def _live_figure(columns: tuple[str, ...] = LIVE_COLUMNS) -> dict[str, Any]:
    from plotly.subplots import make_subplots

    fig = make_subplots(rows=4, cols=1, shared_xaxes=True, vertical_spacing=0.04)
    import plotly.graph_objects as go

    for col, row, _, label in LIVE_TRACES:
        fig.add_trace(go.Scatter(x=[], y=[], mode="lines", name=label,
                                 line={"dash": "dot"} if "ref" in label else {}), row, 1)
    for row, title in enumerate(LIVE_AXES, start=1):
        fig.update_yaxes(title_text=title, row=row, col=1)
    fig.update_xaxes(title_text="time [s]", row=4, col=1)
    fig.update_layout(height=760, margin={"t": 40}, uirevision="live")
    return fig.to_dict()


def _param_row(p: Any) -> html.Tr:
    unit = p.unit or "1"
    return html.Tr([
        html.Td(html.Label(p.name.split(".", 1)[1], htmlFor=p.name), title=p.name),
        html.Td(dcc.Input(id={"type": "param", "name": p.name}, value=p.value, type="text",
                          debounce=True, style={"width": "9em"})),
        html.Td(unit), html.Td(p.range_text),
        html.Td([p.description, " (tunable: --at)" if p.tunable else ""],
                className="description"),
        html.Td(id={"type": "param-error", "name": p.name}, className="error")])


def _param_groups(scenario: str) -> list[Any]:
    out = []
    for g in parameter_groups(scenario):
        rows = [_param_row(p) for p in g.params]
        out.append(html.Details([html.Summary(f"{g.instance} ({g.component}, "
                                              f"{len(g.params)} parameters)"),
                                 html.Table([html.Thead(html.Tr([html.Th(x) for x in (
                                     "parameter", "value", "unit", "range", "description",
                                     "")])), html.Tbody(rows)])],
                                open=g.instance == "controller"))
    return out


def _tune_tab(scenarios: list[dict[str, Any]], default: str) -> html.Div:
    controls = html.Div([
        html.Label("scenario", htmlFor="scenario"),
        dcc.Dropdown(id="scenario", value=default, clearable=False,
                     options=[{"label": f"{s['name']} ({s['figures']})", "value": s["name"]}
                              for s in scenarios]),
        html.P(id="scenario-description"),
        html.Div([html.Label("stop time [s] ", htmlFor="stop_time"),
                  dcc.Input(id="stop_time", type="text", value="", debounce=True, size="8"),
                  html.Span(id="stop_time-error", className="error")]),
        html.Div([html.Label("seed (every noise and turbulence seed) ", htmlFor="seed"),
                  dcc.Input(id="seed", type="text", value="", debounce=True, size="8"),
                  html.Span(id="seed-error", className="error")]),
        html.Label("events, one a line: TIME:INSTANCE.VARIABLE=VALUE (as --at)", htmlFor="at"),
        dcc.Textarea(id="at", value="", style={"width": "100%", "height": "4em"},
                     placeholder="60:motor1.health=0\n20:plant.wind_x=5"),
        html.Div(id="at-error", className="error"),
        html.Button("Run", id="run", n_clicks=0),
        html.Span(id="status", style={"marginLeft": "1em"}),
        html.Div(id="run-error", className="error"),
        html.H4("parameters"),
        html.Div(id="params"),
    ], style={"flex": "0 0 44%", "overflowY": "auto", "maxHeight": "92vh",
              "paddingRight": "1em"})
    results = html.Div([
        html.Div([html.Label("baseline ", htmlFor="baseline"),
                  dcc.Dropdown(id="baseline", options=[], value=None,
                               placeholder="an earlier run to overlay")]),
        html.Table(id="metrics"),
        html.Div([html.Button(f"download {fmt.upper()}", id=f"dl-{fmt}", n_clicks=0)
                  for fmt in DOWNLOAD_FORMATS] + [dcc.Download(id="download")]),
        html.Pre(id="command"),
        dcc.Store(id="shown", data=None),
        *[dcc.Graph(id=f"fig-{name}", style={"display": "none"}) for name in FIGURES],
    ], style={"flex": "1 1 56%"})
    return html.Div([controls, results], style={"display": "flex"})


def _live_tab() -> html.Div:
    return html.Div([html.Div(id="live-status"),
                     dcc.Graph(id="live-graph", figure=_live_figure()),
                     dcc.Store(id="live-store", data={"run": 0, "seq": 0})])


def create_app(session: Session | None = None, feed: LiveFeed | None = None,
               app_dir: str | Path = APP_DIR) -> dash.Dash:
    """The Dash app (its Flask server: ``app.server``) over ``session`` and ``feed``."""
    session = session if session is not None else Session(app_dir)
    feed = feed if feed is not None else LiveFeed()
    scenarios = scenario_list()
    app = dash.Dash(__name__, title="quadsim", suppress_callback_exceptions=True,
                    update_title=None)
    app.layout = html.Div([
        dcc.Location(id="url"),
        html.H2("quadsim: fly and tune"),
        dcc.Tabs(id="tabs", value="tune", children=[
            dcc.Tab(label="tune", value="tune", children=_tune_tab(scenarios, "closed_loop")),
            dcc.Tab(label="live", value="live", children=_live_tab())]),
        dcc.Interval(id="poll", interval=POLL_MS, disabled=True),  # while a run goes
        dcc.Interval(id="live-poll", interval=LIVE_POLL_MS, disabled=True),  # on the live tab
    ], style={"fontFamily": "sans-serif", "fontSize": "13px", "margin": "0.5em"})
    app.index_string = app.index_string.replace(
        "{%css%}", "{%css%}<style>.error{color:#b00020} td{padding:0 4px}"
        " .description{color:#555}</style>")
    job = _Job()
    app.quadsim = {"session": session, "feed": feed, "job": job}  # type: ignore[attr-defined]
    _register(app, session, feed, job, {s["name"]: s for s in scenarios})
    return app


def _register(app: dash.Dash, session: Session, feed: LiveFeed, job: _Job,
              scenarios: dict[str, dict[str, Any]]) -> None:
    from flask import jsonify, request

    @app.server.route("/live/feed")
    def live_feed() -> Any:
        got = feed.since(int(request.args.get("since", 0)),
                         int(request.args["run"]) if "run" in request.args else None)
        wanted = request.args.get("columns")
        if wanted:  # only these columns (the live tab's)
            keep = set(wanted.split(","))
            got["batches"] = [dict(b, values={c: v for c, v in b["values"].items()
                                              if c in keep}) for b in got["batches"]]
        return jsonify(got)

    @app.callback(Output("tabs", "value"), Input("url", "pathname"))
    def tab_of_path(path: str | None) -> str:
        return "live" if (path or "").rstrip("/").endswith("live") else "tune"

    @app.callback(Output("live-poll", "disabled"), Input("tabs", "value"))
    def live_polling(tab: str) -> bool:
        return tab != "live"

    @app.callback(Output("params", "children"), Output("scenario-description", "children"),
                  Input("scenario", "value"))
    def show_scenario(name: str) -> tuple[Any, Any]:
        sc = scenarios[name]
        return _param_groups(name), (f"{sc['description']}. Thesis: {sc['figures']}. "
                                     f"Stop time {sc['stop_time']:g} s.")

    _register_run(app, session, feed, job)
    _register_results(app, session, job)
    _register_live(app, feed)


def _request(scenario: str, values: list[Any], ids: list[dict[str, str]], at: str, seed: str,
             stop: str) -> RunRequest:
    defaults = {p.name: p.value for g in parameter_groups(scenario) for p in g.params}
    sets = {i["name"]: str(v if v is not None else "") for v, i in zip(values, ids)
            if str(v if v is not None else "").strip() != defaults.get(i["name"], "")}
    return RunRequest(scenario, sets, [x for x in (at or "").splitlines() if x.strip()],
                      seed or "", stop or "")


def _register_run(app: dash.Dash, session: Session, feed: LiveFeed, job: _Job) -> None:
    @app.callback(Output({"type": "param-error", "name": ALL}, "children"),
                  Output("at-error", "children"), Output("seed-error", "children"),
                  Output("stop_time-error", "children"), Output("run-error", "children",
                                                                allow_duplicate=True),
                  Output("poll", "disabled", allow_duplicate=True),
                  Input("run", "n_clicks"),
                  State("scenario", "value"), State({"type": "param", "name": ALL}, "value"),
                  State({"type": "param", "name": ALL}, "id"), State("at", "value"),
                  State("seed", "value"), State("stop_time", "value"),
                  prevent_initial_call=True)
    def start_run(_: int, scenario: str, values: list[Any], ids: list[dict[str, str]],
                  at: str, seed: str, stop: str) -> tuple[Any, ...]:
        blank = [""] * len(ids)
        if job.running:
            return blank, "", "", "", "a run is going: wait for it to end", no_update
        req = _request(scenario, values, ids, at, seed, stop)
        try:
            from quadsim.app.session import check_request

            check_request(req)
        except FieldErrors as exc:
            f = exc.fields
            return ([f.get(i["name"], "") for i in ids], f.get("at", ""), f.get("seed", ""),
                    f.get("stop_time", ""), f.get("", ""), no_update)
        _launch(session, feed, job, req)
        return blank, "", "", "", "", False


def _launch(session: Session, feed: LiveFeed, job: _Job, req: RunRequest) -> None:
    job.fraction, job.record, job.failure = 0.0, None, None

    def work() -> None:
        try:
            def progress(x: float) -> None:
                job.fraction = x

            job.record = session.run(req, observers=[LiveObserver(feed, LIVE_COLUMNS,
                                                                  label=req.scenario)],
                                     progress=progress)
        except FieldErrors as exc:
            job.failure = str(exc)
        except Exception as exc:  # noqa: BLE001 (any failure is shown; the plots stay)
            logger.error("app run failed: %s", traceback.format_exc())
            job.failure = " ".join(str(exc).split()) or type(exc).__name__

    job.thread = threading.Thread(target=work, name="quadsim-app-run", daemon=True)
    job.thread.start()


def _register_results(app: dash.Dash, session: Session, job: _Job) -> None:
    outputs = [Output("status", "children"), Output("run-error", "children"),
               Output("baseline", "options"), Output("baseline", "value"),
               Output("command", "children"), Output("shown", "data"), Output("poll", "disabled")]

    @app.callback(*outputs, Input("poll", "n_intervals"), State("baseline", "value"),
                  State("shown", "data"), prevent_initial_call=True)
    def poll(_: int, baseline: Any, shown: Any) -> tuple[Any, ...]:
        # idempotent: the page may drop the answer of a poll overtaken by the next one
        nothing = (no_update,) * 5
        if job.running:
            return (f"running: {100 * job.fraction:.0f} %", *nothing, no_update)
        rec = job.record
        if job.failure is not None or (rec is not None and rec.error is not None):
            text = job.failure if rec is None else f"run #{rec.number} failed: {rec.error}"
            return ("failed", text, *nothing[1:], True)
        if rec is None or rec.number == shown:
            return (no_update, *nothing, True)
        ok = [r for r in session.runs.values() if r.error is None and r.data is not None]
        options = [{"label": r.label, "value": r.number} for r in ok if r is not rec]
        if baseline is None and options:
            baseline = options[0]["value"]
        return (f"run #{rec.number} done in {rec.wall:.2f} s ({rec.flavour.value})", "",
                options, baseline, rec.command, rec.number, True)

    @app.callback(*[Output(f"fig-{n}", "figure") for n in FIGURES],
                  *[Output(f"fig-{n}", "style") for n in FIGURES], Output("metrics", "children"),
                  Input("shown", "data"), Input("baseline", "value"),
                  prevent_initial_call=True)
    def show(_: Any, baseline: Any) -> tuple[Any, ...]:
        current = _current(session)
        if current is None:
            return tuple([no_update] * (2 * len(FIGURES) + 1))
        runs = [(current.label, current.data)]
        base = session.runs.get(baseline) if baseline is not None else None
        if base is not None and base is not current and base.data is not None:
            runs.append((base.label, base.data))
        figs = F.figures_for(runs)
        hidden, shown = {"display": "none"}, {"display": "block"}
        return (*[figs.get(n, no_update) for n in FIGURES],
                *[shown if n in figs else hidden for n in FIGURES], _metrics_table(runs))

    @app.callback(Output("download", "data"),
                  *[Input(f"dl-{fmt}", "n_clicks") for fmt in DOWNLOAD_FORMATS],
                  prevent_initial_call=True)
    def download(*_: int) -> Any:
        fmt = dash.ctx.triggered_id.split("-", 1)[1]
        current = _current(session)
        if current is None:
            return no_update
        return dcc.send_file(str(session.download(current.number, fmt)))


def _current(session: Session) -> Any:
    ok = [r for r in session.runs.values() if r.error is None and r.data is not None]
    return ok[-1] if ok else None


def _metrics_table(runs: list[tuple[str, Any]]) -> list[Any]:
    """The flight metrics of the run and its baseline, as ``quadsim compare`` gives them
    (baseline first, as compare's A)."""
    pair = runs[::-1] if len(runs) > 1 else runs
    rows = metrics_rows(pair[0][1], pair[-1][1])
    if not rows:
        return []
    heads = ["metric", "unit", *[label for label, _ in pair]]
    body = [html.Tr([html.Td(r["metric"]), html.Td(r["unit"]), html.Td(r["a"]),
                     *([html.Td(r["b"])] if len(pair) > 1 else [])]) for r in rows]
    return [html.Thead(html.Tr([html.Th(h) for h in heads])), html.Tbody(body)]


#: the live tab's poll, in the browser: one synchronous request at a time to /live/feed (a
#: server callback overtaken by the next poll would be dropped by the page on a busy machine)
LIVE_JS = """
function(n, store, tab) {
    const none = window.dash_clientside.no_update;
    if (tab !== "live") { return [none, none, none, none]; }
    const spec = %(spec)s;
    const xhr = new XMLHttpRequest();
    xhr.open("GET", "/live/feed?since=" + store.seq + "&run=" + store.run + "&columns="
             + encodeURIComponent(spec.columns.join(",")), false);
    try { xhr.send(null); } catch (e) { return [none, none, none, "the run has ended"]; }
    if (xhr.status !== 200) { return [none, none, none, none]; }
    const got = JSON.parse(xhr.responseText);
    let status = (got.label || "no run yet") + ": " + Math.round(100 * got.fraction) + " %%";
    if (got.done && !got.error) { status += " (done)"; }
    if (got.error) { status += " stopped: " + got.error; }
    const fresh = got.run !== store.run;
    const next = {run: got.run, seq: got.seq};
    const xs = spec.columns.map(() => []), ys = spec.columns.map(() => []);
    for (const b of got.batches) {
        spec.columns.forEach((c, i) => {
            const v = b.values[c];
            if (v === undefined) { return; }
            for (let k = 0; k < v.length; k++) {
                xs[i].push(b.time[k]);
                ys[i].push(spec.scale[i] * v[k]);
            }
        });
    }
    if (fresh) {
        const fig = JSON.parse(JSON.stringify(spec.figure));
        fig.data.forEach((t, i) => { t.x = xs[i]; t.y = ys[i]; });
        return [none, fig, next, status];
    }
    if (!got.batches.length) { return [none, none, next, status]; }
    return [[{x: xs, y: ys}, spec.columns.map((c, i) => i), %(keep)d], none, next, status];
}
"""


def _register_live(app: dash.Dash, feed: LiveFeed) -> None:
    import json

    spec = {"columns": list(LIVE_COLUMNS), "scale": [s for _, _, s, _ in LIVE_TRACES],
            "figure": _live_figure()}
    app.clientside_callback(LIVE_JS % {"spec": json.dumps(spec), "keep": 20000},
                            Output("live-graph", "extendData"), Output("live-graph", "figure"),
                            Output("live-store", "data"), Output("live-status", "children"),
                            Input("live-poll", "n_intervals"), State("live-store", "data"),
                            State("tabs", "value"), prevent_initial_call=True)
