"""``quadsim export-ssp``: the system as one SSP archive, read by three tools.

The archive is checked by what reads it: fmpy's own SSP reader (``fmpy.ssp.ssd.read_ssd``,
with its XSD validation), libcosim (``CosimExecution.from_ssp_file`` on the ``.ssp`` file,
compared with our Jacobi run as in test_libcosim_ssd), and our master, whose run of the
archive must equal its run of the loose files bit for bit (same FMU bytes, same parameters).
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np
import pytest

from quadsim.orchestrator.application.api import simulate
from quadsim.orchestrator.cli import EXIT_FAILURE, EXIT_OK, main
from quadsim.orchestrator.base.errors import SspError
from quadsim.orchestrator.application.systems import SSP_DIR
from quadsim.orchestrator.ssp.archive import ARCHIVE_SSD, extract_ssp, write_ssp
from quadsim.orchestrator.ssp import read_ssd

from test_libcosim_ssd import CHECKED, libcosim_run

pytestmark = pytest.mark.integration

SSD = SSP_DIR / "quadcopter.ssd"
FMU_NAMES = ("Battery", "Controller", "Motor", "Pilot", "Plant", "Sensor")


@pytest.fixture(scope="module")
def archive(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("ssp") / "quadcopter.ssp"
    status = main(["export-ssp", "--fmu-dir", str(fmu_dir), "--out", str(out), "--quiet"])
    assert status == EXIT_OK
    return out


def test_archive_layout_and_contents(archive: Path, fmu_dir: Path) -> None:
    umask = os.umask(0)
    os.umask(umask)
    assert archive.stat().st_mode & 0o777 == 0o666 & ~umask  # shareable, not mkstemp's 0600
    with zipfile.ZipFile(archive) as zf:
        names = set(zf.namelist())
        assert names == {ARCHIVE_SSD, "resources/quadcopter_thesis.ssv",
                         *(f"resources/{n}.fmu" for n in FMU_NAMES)}
        for n in FMU_NAMES:  # stored unchanged
            assert zf.read(f"resources/{n}.fmu") == (fmu_dir / f"{n}.fmu").read_bytes()
        assert zf.read("resources/quadcopter_thesis.ssv") == \
            (SSP_DIR / "quadcopter_thesis.ssv").read_bytes()
    packed, loose = read_ssd(archive), read_ssd(SSD)
    assert {c.name: c.source_uri for c in packed.components.values()} == {
        c.name: f"resources/{c.source.name}" for c in loose.components.values()}
    assert packed.connections == loose.connections
    assert packed.parameters == loose.parameters
    assert packed.step_size == loose.step_size == 1e-3


def test_fmpy_reads_the_archive(archive: Path) -> None:
    from fmpy.ssp.ssd import read_ssd as fmpy_read_ssd

    ssd = fmpy_read_ssd(str(archive), validate=True)
    loose = read_ssd(SSD)
    assert [e.name for e in ssd.system.elements] == list(loose.components)
    assert {e.name: e.source for e in ssd.system.elements} == {
        c.name: f"resources/{c.source.name}" for c in loose.components.values()}
    assert len(ssd.system.connections) == len(loose.connections)


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_running_the_archive_equals_running_the_files(archive: Path, fmu_dir: Path,
                                                      algorithm: str) -> None:
    """Gauss-Seidel included: the archive has the scenario system's instances, so it runs in
    that system's causal order (api.causal_order), not in a graph-sorted one."""
    loose = simulate("closed_loop", stop_time=0.4, algorithm=algorithm, fmu_dir=fmu_dir)
    packed = simulate("closed_loop", stop_time=0.4, algorithm=algorithm, ssd=archive)
    assert packed.dtype.names == loose.dtype.names
    assert float(loose["motor1.omega"][-1]) > 1000.0  # the loop spun up
    for name in loose.dtype.names:
        np.testing.assert_array_equal(packed[name], loose[name], err_msg=name)


def test_libcosim_runs_the_archive(archive: Path, fmu_dir: Path) -> None:
    stop = 0.3
    cosim = libcosim_run(archive, stop, CHECKED)
    # the SSD alone: the closed_loop scenario's one override undone (test_libcosim_ssd)
    ours = simulate("closed_loop", stop_time=stop, algorithm="jacobi", fmu_dir=fmu_dir,
                    overrides={"imu.cf_specific_force": False})
    for key in CHECKED:
        a, b = cosim[key], float(ours[key][-1])
        assert abs(a - b) <= 1e-9 * max(1.0, abs(b)), (key, a, b)


def test_extra_parameter_set_is_bound_last(fmu_dir: Path, tmp_path: Path) -> None:
    si = SSP_DIR / "quadcopter_si.ssv"
    out = write_ssp(tmp_path / "si.ssp", SSD, {n: fmu_dir / c.source.name for n, c in
                                                read_ssd(SSD).components.items()}, [si])
    packed = read_ssd(out)
    from quadsim.orchestrator.ssp.read import read_ssv

    expected = {**read_ssd(SSD).parameters, **read_ssv(si)}
    assert packed.parameters == expected
    assert packed.parameters["plant.Ax"] != read_ssd(SSD).parameters.get("plant.Ax")


def test_missing_fmu_leaves_no_archive(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "x.ssp"
    empty = tmp_path / "empty"
    empty.mkdir()
    fmus = {n: empty / c.source.name for n, c in read_ssd(SSD).components.items()}
    with pytest.raises(SspError, match=r"quadcopter\.ssd: Component pilot: file .*Pilot\.fmu "
                                       r"not found"):
        write_ssp(out, SSD, fmus)
    assert list(tmp_path.glob("x.ssp*")) == [] and list(tmp_path.glob(".x.ssp*")) == []


def test_broken_archives_are_named_in_one_line(tmp_path: Path) -> None:
    not_zip = tmp_path / "a.ssp"
    not_zip.write_text("hello")
    with pytest.raises(SspError, match=r"^a\.ssp: truncated or not a ZIP archive"):
        read_ssd(not_zip)
    no_ssd = tmp_path / "b.ssp"
    with zipfile.ZipFile(no_ssd, "w") as zf:
        zf.writestr("resources/x.txt", "x")
    with pytest.raises(SspError, match=r"^b\.ssp: no SystemStructure\.ssd"):
        read_ssd(no_ssd)
    evil = tmp_path / "c.ssp"
    with zipfile.ZipFile(evil, "w") as zf:
        zf.writestr(ARCHIVE_SSD, "<x/>")
        zf.writestr("../escape.txt", "x")
    with pytest.raises(SspError, match=r"^c\.ssp: member '\.\./escape\.txt' points outside"):
        extract_ssp(evil)
    assert not (tmp_path.parent / "escape.txt").exists()
    bad_xml = tmp_path / "d.ssp"
    with zipfile.ZipFile(bad_xml, "w") as zf:
        zf.writestr(ARCHIVE_SSD, "<unclosed")
    with pytest.raises(SspError, match=r"^d\.ssp/SystemStructure\.ssd: not well-formed XML"):
        read_ssd(bad_xml)


def test_cli_reports_a_missing_ssd(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    status = main(["export-ssp", "--ssd", str(tmp_path / "none.ssd"), "--out",
                   str(tmp_path / "o.ssp"), "--quiet"])
    assert status == EXIT_FAILURE
    err = capsys.readouterr().err
    assert "none.ssd" in err and not (tmp_path / "o.ssp").exists()


def test_validate_checks_an_archive(archive: Path, tmp_path: Path,
                                    capsys: pytest.CaptureFixture) -> None:
    assert main(["validate", str(archive)]) == 0
    # the same archive with one connection from a length into a voltage input
    broken = tmp_path / "broken.ssp"
    with zipfile.ZipFile(archive) as src, zipfile.ZipFile(broken, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == ARCHIVE_SSD:
                anchor = b"    </ssd:Connections>"
                assert data.count(anchor) == 1
                data = data.replace(anchor, b'      <ssd:Connection startElement="plant" '
                                    b'startConnector="x" endElement="motor1" '
                                    b'endConnector="v_cmd"/>\n' + anchor)
            dst.writestr(item, data)
    capsys.readouterr()
    assert main(["validate", str(broken)]) == 1
    out = capsys.readouterr().out.strip().splitlines()
    assert out == ["broken.ssp/SystemStructure.ssd: Connection plant.x -> motor1.v_cmd: "
                   "unit 'm' != 'V'"]


def test_export_refuses_what_would_not_run(fmu_dir: Path, tmp_path: Path,
                                           capsys: pytest.CaptureFixture) -> None:
    """The archive is checked as `quadsim run` checks a system before it writes anything: a
    parameter set for components the system does not have is refused, as are an --out that
    is not an .ssp and an --out that is one of the packed files; an --out folder gets
    <system>.ssp inside."""
    out = tmp_path / "plant_si.ssp"
    status = main(["export-ssp", "--ssd", str(SSP_DIR / "plant.ssd"), "--fmu-dir", str(fmu_dir),
                   "--params", str(SSP_DIR / "quadcopter_si.ssv"), "--out", str(out)])
    err = capsys.readouterr().err
    assert status == EXIT_FAILURE and not out.exists()
    assert "plant_si.ssp/SystemStructure.ssd: Parameter 'pilot." in err
    assert main(["export-ssp", "--fmu-dir", str(fmu_dir), "--out", str(tmp_path / "x.ssd")]) \
        == EXIT_FAILURE
    assert "an SSP archive's name ends in .ssp" in capsys.readouterr().err
    ssv = tmp_path / "mine.ssv"
    ssv.write_bytes((SSP_DIR / "quadcopter_si.ssv").read_bytes())
    assert main(["export-ssp", "--fmu-dir", str(fmu_dir), "--params", str(ssv), "--out",
                 str(ssv)]) == 2
    assert "is one of the files being packed" in capsys.readouterr().err
    folder = tmp_path / "into"
    folder.mkdir()
    assert main(["export-ssp", "--fmu-dir", str(fmu_dir), "--out", str(folder)]) == EXIT_OK
    assert [p.name for p in folder.iterdir()] == ["quadcopter.ssp"]
