"""The sweep engine (orchestrator.studies.sweep) on a 2-worker dask LocalCluster.

The engine is driven by an analytic run function (no co-simulation): the altitude is the
first-order response z = -(1 - exp(-t/tau)) to z_ref = -1 m and the roll is a second-order
underdamped response to a 0.2 rad step at 2 s, so every metric has a closed form
(orchestrator.studies.metrics docstring).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pytest

from quadsim.orchestrator.cli import sweep as sweep_cli
from quadsim.orchestrator.studies import sweep

DT = 1e-3          # s, sample period of the analytic records (the 1 ms log of X_config)
STOP = 10.0        # s
ROLL_STEP_TIME = 2.0  # s, the roll step (the first roll ramp of X_config's profile starts at 2 s)
ROLL_STEP = 0.2    # rad
WN = 8.0           # rad/s, roll natural frequency
SOC_RATE = 0.01    # 1/s, analytic linear discharge

SPEC = {
    "name": "analytic",
    "scenario": "analytic",
    "stop_time": STOP,
    "seed": 1234,
    "n_samples": 2,
    "parameters": {
        "plant.tau": [0.2, 0.4, 0.8],                                   # grid axis, s
        "plant.zeta": {"dist": "uniform", "low": 0.2, "high": 0.8},     # random draw
        "battery.rate": SOC_RATE,                                       # constant
    },
    "windows": {"altitude": [0.0, STOP], "roll": [ROLL_STEP_TIME, STOP]},
}
N_RUNS = 6  # 3 grid points x 2 samples


def _second_order(t: np.ndarray, zeta: float, wn: float) -> np.ndarray:
    wd = wn * math.sqrt(1 - zeta**2)
    return 1 - np.exp(-zeta * wn * t) / math.sqrt(1 - zeta**2) * np.sin(wd * t + math.acos(zeta))


def analytic_run(scenario: str, overrides: dict, stop_time: float, in_process: bool) -> np.ndarray:
    """Seeded analytic closed loop: results array with the columns the metrics read."""
    tau = overrides["plant.tau"]
    if tau <= 0:
        raise ValueError(f"plant.tau = {tau} must be > 0")
    zeta = overrides["plant.zeta"]
    t = np.arange(0.0, stop_time + DT / 2, DT)
    on = t >= ROLL_STEP_TIME - 1e-12
    cols = {
        "plant.z": -(1 - np.exp(-t / tau)),
        "pilot.z_ref": np.full_like(t, -1.0),
        "plant.phi": np.where(on, ROLL_STEP * _second_order(t - ROLL_STEP_TIME, zeta, WN), 0.0),
        "pilot.phi_ref": np.where(on, ROLL_STEP, 0.0),
        "plant.theta": np.zeros_like(t),
        "battery.soc": 1 - overrides["battery.rate"] * t,
    }
    arr = np.zeros(t.size, dtype=[("time", "f8")] + [(k, "f8") for k in cols])
    arr["time"] = t
    for k, v in cols.items():
        arr[k] = v
    return arr


@pytest.fixture(scope="module")
def client():
    from dask.distributed import Client, LocalCluster
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


@pytest.fixture(scope="module")
def full(client, tmp_path_factory):
    out = tmp_path_factory.mktemp("full")
    return sweep.run_sweep(sweep.parse_spec(SPEC), out, client=client, run_fn=analytic_run)


@pytest.mark.cluster
def test_table_columns_and_closed_forms(full):
    df = full.table
    assert full.n_executed == N_RUNS and full.n_failed == 0 and len(df) == N_RUNS
    assert list(df.columns[:6]) == ["run_index", "run_id", "seed", "plant.tau", "plant.zeta",
                                    "battery.rate"]
    assert list(df.columns[-3:]) == ["wall_time", "error", "worker"]
    assert list(df["run_index"]) == list(range(N_RUNS))
    # grid in order, each point repeated n_samples times (exact values from the sweep spec)
    assert list(df["plant.tau"]) == [0.2, 0.2, 0.4, 0.4, 0.8, 0.8]
    tau = df["plant.tau"].to_numpy()
    zeta = df["plant.zeta"].to_numpy()
    # 1 ms interpolation error O(DT^2/tau) < 1e-5 s
    np.testing.assert_allclose(df["altitude_rise_time"], tau * math.log(9), atol=1e-5)
    np.testing.assert_allclose(df["altitude_settling_time"], tau * math.log(50), atol=1e-5)
    # trapezoid error ~DT^2/(12 tau) and tail tau*exp(-STOP/tau) <= 3e-6 relative
    np.testing.assert_allclose(df["altitude_iae"], tau, rtol=1e-5)
    # sampled-peak error <= wn^2 DT^2/8 of the step = 8e-4 % of overshoot
    np.testing.assert_allclose(df["roll_overshoot"],
                               100 * np.exp(-np.pi * zeta / np.sqrt(1 - zeta**2)), atol=1e-3)
    # last sample of the linear SOC, exact up to rounding
    np.testing.assert_allclose(df["final_soc"], 1 - SOC_RATE * STOP, rtol=1e-12)
    # pitch has no reference column: NaN, not an error
    assert df["pitch_rise_time"].isna().all() and (df["error"] == "").all()
    assert not df["crashed"].any() and df["lifted_off"].all()
    assert (df["wall_time"] > 0).all()
    # every run ran in a worker process, not in the test process
    assert not df["worker"].str.endswith(f":{__import__('os').getpid()}").any()
    # the files: same table in CSV and Parquet, and a PNG summary
    back = sweep.read_table(full.out_dir)
    np.testing.assert_array_equal(back["altitude_iae"], df["altitude_iae"])
    csv = __import__("pandas").read_csv(full.out_dir / sweep.TABLE_CSV)
    np.testing.assert_allclose(csv["altitude_iae"], df["altitude_iae"], rtol=1e-12)
    png = (full.out_dir / sweep.SUMMARY_PNG).read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_determinism_of_draws_and_seeds():
    spec = sweep.parse_spec(SPEC)
    a, b = sweep.expand(spec), sweep.expand(spec)
    assert [r.values for r in a] == [r.values for r in b]
    assert [r.run_id for r in a] == [r.run_id for r in b]
    assert len({r.run_id for r in a}) == N_RUNS
    # run seeds are SeedSequence(seed).spawn(N)[i] as documented
    children = np.random.SeedSequence(SPEC["seed"]).spawn(N_RUNS)
    expected = [int(c.generate_state(1, np.uint32)[0]) % 2**sweep.SEED_BITS for c in children]
    assert [r.seed for r in a] == expected
    # the draw of run i is the first uniform of the generator on child i
    first = [float(np.random.default_rng(c).uniform(0.2, 0.8)) for c in children]
    assert [r.values["plant.zeta"] for r in a] == first
    other = sweep.expand(sweep.parse_spec({**SPEC, "seed": 4321}))
    assert all(x.values["plant.zeta"] != y.values["plant.zeta"] for x, y in zip(a, other))


def test_relative_draws_statistics():
    nominal, pct, n = 0.0289500509683996, 10.0, 4000
    spec = sweep.parse_spec({
        "seed": 7, "n_samples": n,
        "parameters": {
            "plant.m": {"dist": "uniform", "nominal": nominal, "percent": pct, "relative": True},
            "plant.Ixx": {"dist": "normal", "nominal": 7.5e-3, "std": 5.0, "relative": True},
            "imu.seed": {"dist": "run_seed"},
        }})
    runs = sweep.expand(spec)
    m = np.array([r.values["plant.m"] for r in runs])
    ixx = np.array([r.values["plant.Ixx"] for r in runs])
    assert m.min() >= nominal * 0.9 and m.max() <= nominal * 1.1
    # uniform on +-10 %: mean within 4 sigma = 4 * 0.2/sqrt(12)/sqrt(n) of 1 (relative)
    assert abs(m.mean() / nominal - 1) < 4 * 0.2 / math.sqrt(12) / math.sqrt(n)
    # normal 5 %: relative std within 4 * 0.05/sqrt(2n) of 0.05
    assert abs(ixx.std() / 7.5e-3 - 0.05) < 4 * 0.05 / math.sqrt(2 * n)
    assert [r.values["imu.seed"] for r in runs] == [r.seed for r in runs]


@pytest.mark.cluster
def test_resume_after_interruption(client, full, tmp_path):
    spec = sweep.parse_spec(SPEC)
    part = sweep.run_sweep(spec, tmp_path, client=client, run_fn=analytic_run, max_runs=2)
    assert (part.n_executed, part.n_skipped, len(part.table)) == (2, 0, 2)
    rest = sweep.run_sweep(spec, tmp_path, client=client, run_fn=analytic_run)
    assert (rest.n_executed, rest.n_skipped, len(rest.table)) == (N_RUNS - 2, 2, N_RUNS)
    again = sweep.run_sweep(spec, tmp_path, client=client, run_fn=analytic_run)
    assert (again.n_executed, again.n_skipped, len(again.table)) == (0, N_RUNS, N_RUNS)
    # the resumed table equals the uninterrupted one (deterministic runs): exact equality
    assert list(again.table["run_id"]) == list(full.table["run_id"])
    np.testing.assert_array_equal(again.table["altitude_iae"], full.table["altitude_iae"])
    assert not list(tmp_path.glob(".*.tmp"))  # no temporary file left behind


@pytest.mark.cluster
def test_failed_run_is_recorded(client, tmp_path):
    spec = sweep.parse_spec({**SPEC, "n_samples": 1,
                             "parameters": {**SPEC["parameters"], "plant.tau": [0.5, -1.0]}})
    res = sweep.run_sweep(spec, tmp_path, client=client, run_fn=analytic_run, plot=False)
    assert (res.n_executed, res.n_failed) == (2, 1)
    bad = res.table[res.table["plant.tau"] == -1.0].iloc[0]
    assert bad["error"] == "ValueError: plant.tau = -1.0 must be > 0"
    assert math.isnan(bad["altitude_rise_time"])
    good = res.table[res.table["plant.tau"] == 0.5].iloc[0]
    # closed form as in the table test
    assert good["altitude_rise_time"] == pytest.approx(0.5 * math.log(9), abs=1e-5)
    # a rerun skips the failed run unless retry_failed
    assert sweep.run_sweep(spec, tmp_path, client=client, run_fn=analytic_run,
                           plot=False).n_executed == 0
    assert sweep.run_sweep(spec, tmp_path, client=client, run_fn=analytic_run, plot=False,
                           retry_failed=True).n_executed == 1


@pytest.mark.cluster
def test_a_progress_callable_replaces_the_progress_lines(client, tmp_path, caplog):
    # the command line's bar on a terminal: the fraction of the planned runs after each one
    spec = sweep.parse_spec(SPEC)
    seen: list[float] = []
    with caplog.at_level("INFO", logger="quadsim.orchestrator.studies.sweep"):
        res = sweep.run_sweep(spec, tmp_path, client=client, run_fn=analytic_run, plot=False,
                              progress=seen.append)
    assert res.n_executed == N_RUNS
    assert seen == [k / N_RUNS for k in range(N_RUNS + 1)]
    said = [r.getMessage() for r in caplog.records]
    assert f"sweep analytic: {N_RUNS} runs, 0 already done, {N_RUNS} to run now" in said
    assert not [m for m in said if "runs done" in m]


def test_spec_errors_and_toml(tmp_path):
    bad = {
        "unknown top key": {"stoptime": 1.0},
        "bad dist": {"parameters": {"plant.m": {"dist": "gamma"}}},
        "percent without relative": {"parameters": {"plant.m": {"dist": "uniform",
                                                                 "percent": 5}}},
        "relative without nominal": {"parameters": {"plant.m": {"dist": "normal", "std": 1,
                                                                 "relative": True}}},
        "unknown metric": {"metrics": ["rise"]},
        "bad name": {"parameters": {"mass": [1.0]}},
    }
    for why, data in bad.items():
        with pytest.raises(sweep.SpecError):
            sweep.parse_spec(data, source=why)
    path = tmp_path / "study.toml"
    path.write_text('scenario = "closed_loop"\nstop_time = 2.0\nseed = 3\n'
                    '[parameters]\n"controller.Kp_z" = { linspace = [4.0, 8.0, 3] }\n'
                    '"controller.Kd_z" = [1.0, 2.0]\n')
    spec = sweep.load_spec(path)
    assert spec.name == "study" and spec.in_process and spec.n_runs == 6
    runs = sweep.expand(spec)
    # last axis fastest; linspace values exact (4, 6, 8)
    assert [(r.values["controller.Kp_z"], r.values["controller.Kd_z"]) for r in runs] == [
        (4.0, 1.0), (4.0, 2.0), (6.0, 1.0), (6.0, 2.0), (8.0, 1.0), (8.0, 2.0)]


def test_cli_registration():
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    sweep_cli.register(sub)
    args = parser.parse_args(["sweep", "s.toml", "--scheduler", "tcp://h:8786", "--out", "o",
                              "--workers", "3", "--max-runs", "5"])
    assert (args.spec, args.scheduler, args.out, args.workers, args.max_runs) == (
        Path("s.toml"), "tcp://h:8786", Path("o"), 3, 5)
    assert args.execute is sweep_cli._execute
    assert sweep_cli._execute(argparse.Namespace(spec=Path("/nonexistent.toml"))) == 2


@pytest.mark.parametrize("path", sorted((Path(__file__).parents[3] / "sweeps").glob("*.toml")))
def test_ready_made_studies_parse(path):
    spec = sweep.load_spec(path)
    runs = sweep.expand(spec)
    assert len(runs) == spec.n_runs and spec.n_runs >= 1
    # modest stop time, as the study comments promise
    assert spec.stop_time is not None and spec.stop_time <= 20.0


# ---- the real in-process closed loop (application.api.simulate, the default run function) ----
HOVER_CURRENT = 9.44      # A, total hover current of the default flight (reference value)
CAPACITY_AS = 0.7 * 3600  # A.s, the 700 mAh pack (the thesis scripts)


@pytest.mark.cluster
def test_real_closed_loop_sweep(client, tmp_path):
    """4 runs of the default flight, 2 s each, through api.simulate on the 2 workers."""
    stop = 2.0
    spec = sweep.parse_spec({
        "name": "real", "scenario": "closed_loop", "stop_time": stop, "in_process": True,
        "parameters": {"controller.Kp_z": [4.0, 5.8], "controller.Kd_z": [1.0, 2.0]},
        "windows": {"altitude": [0.0, stop]}})
    res = sweep.run_sweep(spec, tmp_path, client=client, plot=False)
    df = res.table
    assert (res.n_executed, res.n_failed) == (4, 0), list(df["error"])
    nominal = df[(df["controller.Kp_z"] == 5.8) & (df["controller.Kd_z"] == 2.0)].iloc[0]
    # the closed loop's reference values: Z = -1.017 m at 1 s with the X_config gains, so the peak
    # overshoot of the climb is at least 1.7 % (1 % reproduction tolerance on the 0.017 m)
    assert nominal["altitude_overshoot"] >= 1.7 * 0.99
    # every run climbs, none touches down in 2 s, and with the roll ramp starting at 2 s the
    # attitude stays level: symmetric rotors give zero roll/pitch up to rounding (1e-9 rad)
    assert df["lifted_off"].all() and not df["ground_contact"].any() and not df["crashed"].any()
    assert (df["max_tilt"] < 1e-9).all()
    # SOC drop over 2 s: at least the hover draw 9.44 A * 2 s / 2520 A.s = 0.0075, and at most
    # three times it (the spin-up draws more than hover, but stays below 3x within 2 s)
    drop = 1 - df["final_soc"].to_numpy()
    assert np.all(drop > 0.8 * HOVER_CURRENT * stop / CAPACITY_AS)
    assert np.all(drop < 3 * HOVER_CURRENT * stop / CAPACITY_AS)


@pytest.mark.integration
@pytest.mark.cluster
def test_fmi_sweep_builds_the_fmus_once_before_the_workers(client, tmp_path):
    """The FMI path on 2 workers with no FMUs built yet: they are built once in the client
    (workers that each built them raced on the files: "File is not a zip file"), and every
    run's metrics equal the in-process run's exactly (the two paths are bit-identical)."""
    fmus = tmp_path / "fmus"
    fmus.mkdir()
    table = {}
    for in_process in (False, True):
        spec = sweep.parse_spec({
            "name": f"fmi{in_process}", "scenario": "closed_loop", "stop_time": 0.5,
            "in_process": in_process, "parameters": {"controller.Kp_z": [4.0, 5.0, 6.0, 7.0]},
            "windows": {"altitude": [0.0, 0.5]}, "metrics": ["altitude_iae", "final_soc"]})
        run = sweep.SimulateRun(1e-3, "jacobi", fmu_dir=str(fmus))
        res = sweep.run_sweep(spec, tmp_path / f"out{in_process}", client=client, run_fn=run,
                              plot=False)
        assert (res.n_executed, res.n_failed) == (4, 0), list(res.table["error"])
        table[in_process] = res.table
    assert sorted(p.name for p in fmus.iterdir()) == sorted(
        f"{n}.fmu" for n in ("Battery", "Controller", "Motor", "Pilot", "Plant", "Sensor"))
    for col in ("altitude_iae", "final_soc"):
        np.testing.assert_array_equal(table[False][col], table[True][col])


@pytest.mark.native
@pytest.mark.cluster
def test_a_sweep_on_the_compiled_twins_equals_one_on_the_native_fmus(tmp_path):
    """path = "compiled" (the default where every component has a C twin) and path =
    "native" (the same C code as FMUs through fmpy) give the same metrics, bit for bit."""
    from quadsim.orchestrator.studies.sweep.execute import SimulateRun

    tables = {}
    for path in ("compiled", "native"):
        spec = sweep.parse_spec({
            "name": path, "scenario": "closed_loop", "stop_time": 1.0, "path": path,
            "parameters": {"controller.Kp_z": [4.0, 6.0]}}, source=f"{path}.toml")
        assert spec.path == path
        run = SimulateRun(spec.step_size, spec.algorithm, fmu_dir=str(tmp_path / "native"),
                          path=path)
        res = sweep.run_sweep(spec, tmp_path / path, run_fn=run, n_workers=1)
        tables[path] = res.table.sort_values("controller.Kp_z").reset_index(drop=True)
    a, b = tables["compiled"], tables["native"]
    for col in ("altitude_rise_time", "final_soc", "max_tilt"):  # NaN: not reached in 1 s
        np.testing.assert_array_equal(a[col].to_numpy(), b[col].to_numpy())
    assert np.isfinite(a["final_soc"]).all()
    assert (a["error"] == "").all()
