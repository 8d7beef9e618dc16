"""The analysis subcommands: parsing, exit status, printed numbers and written plots."""

from __future__ import annotations

import argparse

import pytest
from quadsim.analysis import cli


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="quadsim")
    cli.register(parser.add_subparsers(dest="command", required=True))
    return parser


def _run(argv, capsys):
    """Exit status and everything the command wrote (results on stdout, errors on stderr)."""
    args = _parser().parse_args(argv)
    capsys.readouterr()
    rc = args.execute(args)
    out, err = capsys.readouterr()
    return rc, out + err


def test_identify(tmp_path, capsys):
    ssv = tmp_path / "id.ssv"
    rc, text = _run(["identify", "--plots", str(tmp_path / "p"), "--ssv", str(ssv)], capsys)
    assert rc == 0
    # the Kt median and the battery values identified from the thrust-stand log, as printed
    assert "2.3657307239e-03" in text and "E = 11.7798 V" in text and "0.10612 Ohm" in text
    assert ssv.exists() and len(list((tmp_path / "p").glob("*.png"))) == 6


def test_identify_bad_csv(tmp_path, capsys, caplog):
    bad = tmp_path / "bad.csv"
    bad.write_text("Time (s),Thrust (gf)\n0,1\n", encoding="utf-8")
    rc, _ = _run(["identify", str(bad), "--plots", str(tmp_path)], capsys)
    text = caplog.text  # the error goes through the logger (stderr under quadsim)
    # a clear error naming the file and the missing column, non-zero exit
    assert rc == 1 and "bad.csv" in text and "Torque" in text


@pytest.mark.slow
def test_other_commands(tmp_path, capsys):
    rc, text = _run(["motor-analysis", "--plots", str(tmp_path / "m")], capsys)
    assert rc == 0 and "27.19 dB at 1000 rad/s" in text
    rc, text = _run(["inertia", "--plots", str(tmp_path / "i")], capsys)
    assert rc == 0 and "ratio" in text
    assert (tmp_path / "i" / "inertia.png").is_file()
    rc, text = _run(["propeller", "--plots", str(tmp_path / "pr")], capsys)
    assert rc == 0 and "3.300 W" in text
    rc, text = _run(["linearize", "--plots", str(tmp_path / "l")], capsys)
    assert rc == 0 and "2491.2434" in text


def test_tune_parsing():
    args = _parser().parse_args(["tune", "--q", "2", "--r", "1"])
    assert (args.q, args.r, args.all) == (2.0, 1.0, False)
    assert _parser().parse_args(["tune", "--all"]).all


@pytest.mark.slow
def test_tune_runs(tmp_path, capsys, caplog):
    caplog.set_level("INFO", logger="quadsim.analysis")
    rc, text = _run(["tune", "--plots", str(tmp_path)], capsys)
    # the (1, 10) case of the reference optima, printed to 4 / 3 decimals
    assert rc == 0 and "J(x0) = 46.608" in text and "0.6003" in text and "J = 44.607" in text
    assert (tmp_path / "tune_Q1_R10.png").exists()
    # progress: the case, then a line every 50 evaluations with the best cost so far
    assert "case 1 of 1" in caplog.text
    assert "50 evaluations (budget 600), best J so far" in caplog.text


def test_tune_options_that_need_a_scenario(capsys, caplog):
    rc, _ = _run(["tune", "--gains", "controller.Kp_z", "--x0", "1"], capsys)
    assert rc == 2 and "--gains, --x0 need(s) --scenario" in caplog.text
    rc, _ = _run(["tune", "--scenario", "closed_loop", "--gains", "controller.Kp_z", "--x0",
                  "a"], capsys)
    assert rc == 2 and "--x0 'a' is not a comma-separated list of numbers" in caplog.text
