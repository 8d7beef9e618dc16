"""Thrust-stand identification against reference values computed from the thrust-stand log."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from lxml import etree as lxml

from quadsim.analysis import identify as I

SSV_XSD = Path(__import__("fmpy").__file__).parent / "ssp" / "schema" / \
    "SystemStructureParameterValues.xsd"


@pytest.fixture(scope="module")
def ident() -> I.Identification:
    return I.identify()


@pytest.fixture(scope="module")
def log() -> I.ThrustStandLog:
    return I.read_log()


def test_read_log_shape(log):
    # exact: the file has 11 106 data rows (data/README.md)
    assert log.n_rows == 11106
    # the ESC column is empty in every row: empty cells must read as NaN
    assert np.all(np.isnan(log.columns["ESC signal (µs)"]))
    # the first time stamp is 0 and the last 103.797 s (data/README.md); 1e-3 is the quoted digits
    assert log.time[0] == 0.0
    assert log.time[-1] == pytest.approx(103.797, abs=1e-3)


def test_trim_rows(log):
    kept = I.trim(log)
    # exact: rows 1000..10106 (1-based) are kept, all with the rotor turning (the thrust-stand
    # script)
    assert kept.n_rows == 9107
    # time span quoted to 4 decimals
    assert kept.time[0] == pytest.approx(9.5212, abs=1e-4)
    assert kept.time[-1] == pytest.approx(94.5662, abs=1e-4)


def test_medians(ident):
    # the reference medians have 11 significant digits, computed from the same rows: 1e-6 relative
    expected = {"d": 1.0875500669e-9, "b": 1.2379034204e-8, "b_m": 3.0782537958e-6,
                "Kt": 2.3657307239e-3}
    for key, value in expected.items():
        assert ident.medians[key] == pytest.approx(value, rel=1e-6), key


def test_least_squares(ident):
    f = ident.fits
    # the reference least-squares fits are quoted to 7 significant digits: 1e-6 relative
    assert f["b"].slope == pytest.approx(1.237248e-8, rel=1e-6)
    assert f["b"].r2 == pytest.approx(0.997005, abs=1e-6)
    assert f["b_affine"].slope == pytest.approx(1.235740e-8, rel=1e-6)
    # intercepts quoted to 5 digits
    assert f["b_affine"].intercept == pytest.approx(1.5604e-4, rel=1e-4)
    assert f["d"].slope == pytest.approx(1.084035e-9, rel=1e-6)
    assert f["d_affine"].slope == pytest.approx(1.013399e-9, rel=1e-6)
    assert f["d_affine"].intercept == pytest.approx(7.3046e-4, rel=1e-4)
    assert f["Kt"].slope == pytest.approx(1.992224e-3, rel=1e-6)
    assert f["b_m"].slope == pytest.approx(3.436867e-6, rel=1e-6)


def test_battery(ident):
    bat = ident.battery
    # exact: the current peak is at 1-based row 5661 (Battery_Motor.slx)
    assert bat.n_rows == 5661
    # the reference fit quotes E to 0.1 mV, R_int to 1e-5 Ohm and the rms to 0.1 mV
    assert bat.E == pytest.approx(11.7798, abs=1e-4)
    assert bat.R_int == pytest.approx(0.10612, abs=1e-5)
    assert bat.rms == pytest.approx(0.0106, abs=1e-4)
    # the battery's reference values: rms(V_log - (11.777 - 0.11*I)) = 0.022 V, quoted to 1 mV
    assert ident.replay_rms == pytest.approx(0.022, abs=1e-3)
    # closed form E0 = E_full + R_b*i_nom = 11.7 + 0.11*0.7 (thesis section 2.5), float rounding
    # only
    assert I.block_open_circuit_voltage() == pytest.approx(11.777, abs=1e-12)


def test_ssv_round_trip(ident, tmp_path):
    values = I.ssv_values(ident)
    path = I.write_ssv(tmp_path / "identified.ssv", values)
    schema = lxml.XMLSchema(lxml.parse(str(SSV_XSD)))
    doc = lxml.parse(str(path))
    assert schema.validate(doc), schema.error_log
    ns = {"ssv": I.SSV_NAMESPACE}
    read = {p.get("name"): float(p.find("ssv:Real", ns).get("value"))
            for p in doc.getroot().iterfind(".//ssv:Parameter", ns)}
    # repr() of a float round-trips exactly
    assert read["plant.b"] == ident.medians["b"]
    assert read["motor4.Kt"] == ident.medians["Kt"]
    assert read["controller.d"] == ident.medians["d"]
    # E_full + R_b*i_nom gives back the fitted E (thesis section 2.5 with A = K = 0); float rounding
    # only
    e0 = I.block_open_circuit_voltage(read["battery.E_full"], read["battery.R_b"])
    assert e0 == pytest.approx(ident.battery.E, abs=1e-12)
    assert len(read) == 4 + 2 * 4 + 2


def _write_csv(path: Path, header: list[str], rows: list[list[str]]) -> Path:
    path.write_text("\ufeff" + ",".join(header) + "\n"
                    + "\n".join(",".join(r) for r in rows) + "\n", encoding="utf-8")
    return path


def test_missing_column(tmp_path):
    header = [h for h in I.REQUIRED_COLUMNS.values() if h != "Thrust (gf)"]
    path = _write_csv(tmp_path / "bad.csv", header, [["1"] * len(header)])
    with pytest.raises(I.IdentificationError, match=r"bad\.csv.*Thrust \(gf\)"):
        I.read_log(path)


def test_no_turning_rows(tmp_path):
    header = list(I.REQUIRED_COLUMNS.values())
    rows = [[str(0.01 * k), "-0.01", "50", "11.7", "1.0", "0"] for k in range(2500)]
    path = _write_csv(tmp_path / "still.csv", header, rows)
    log = I.read_log(path)
    with pytest.raises(I.IdentificationError, match=r"still\.csv.*no row with the rotor turning"):
        I.trim(log)


def test_per_row_closed_form(tmp_path):
    # one synthetic row: every coefficient is an exact quotient (float rounding only)
    header = list(I.REQUIRED_COLUMNS.values())
    rpm = 60.0 / (2 * math.pi) * 1000.0  # omega = 1000 rad/s
    rows = [[str(k), "-0.002", "12", "11.5", "0.8", repr(rpm)] for k in range(3)]
    log = I.read_log(_write_csv(tmp_path / "one.csv", header, rows))
    kept = I.trim(log, head=0, tail=0)
    m = I.medians(kept)
    assert m["d"] == pytest.approx(0.002 / 1e6, rel=1e-12)
    assert m["b"] == pytest.approx(0.012 / 1e6, rel=1e-12)
    assert m["b_m"] == pytest.approx(0.002 / 1e3, rel=1e-12)
    assert m["Kt"] == pytest.approx(0.002 / 0.8, rel=1e-12)


def test_plots(tmp_path):
    files = I.plot_all(None, tmp_path)
    # one file per figure family: 4 scatters, thrust comparison, battery replay
    assert len(files) == 6
    assert all(f.stat().st_size > 1000 for f in files)
