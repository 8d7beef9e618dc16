"""The attack suite (issue 11): hostile archives and XML, impossible values, signals.

Each case is what a careless user or a hostile file does; each must end in one line that names
the file, member, option, component or time, a defined exit status (1 for a refused input or a
failed run, 130/143 for SIGINT/SIGTERM), nothing run that should not run and no temporary
folder left behind. The FMUs are the session's (``fmu_dir``); hostile variants are copies
edited with :mod:`zipfile` in ``tmp_path``. The parameter-set unit cases are in
``tests/orchestrator/ssp/test_ssv_units.py``, the master's own non-finite and signal cases (fake
slaves) in ``tests/orchestrator/cosim/test_master_failures.py``.
"""

from __future__ import annotations

import os
import re
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import uuid
import zipfile
from pathlib import Path

import numpy as np
import pytest
from quadsim.orchestrator.cli import main
from quadsim.orchestrator.cosim.results import INCOMPLETE_MARK
from quadsim.orchestrator.cosim.recorders import read_results
from quadsim.orchestrator.base.errors import SlaveError, SspError
from quadsim.orchestrator.ssp import extraction, read_ssd
from quadsim.orchestrator.ssp.archive import ARCHIVE_SSD, extract_ssp, write_ssp
from quadsim.orchestrator.application.systems import SSP_DIR

from pty_runs import run_on_a_terminal

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
SSD = SSP_DIR / "quadcopter.ssd"
ERROR = "quadsim: error: "
EXIT_FAILURE = 1
#: a member of zeros this large deflates about 1000 times: far beyond extraction.MAX_RATIO
BOMB_BYTES = 8 << 20


def _errors(err: str) -> list[str]:
    return [line[len(ERROR):] for line in err.splitlines() if line.startswith(ERROR)]


def _run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """``main(args)``: (exit status, the one error line)."""
    status = main([*args, "--quiet"])
    errors = _errors(capsys.readouterr().err)
    assert len(errors) == 1, errors
    return status, errors[0]


def _copy_zip(src: Path, dst: Path, edit=None, extra: dict[str, bytes] | None = None,
              stored: bool = False) -> Path:
    """A copy of the ZIP ``src``: ``edit(name, data) -> data`` on each member, ``extra``
    members appended (deflated unless ``stored``)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            zout.writestr(item, edit(item.filename, data) if edit else data)
        for name, data in (extra or {}).items():
            info = zipfile.ZipInfo(name)  # ZipInfo keeps the name as given ("/abs", "../x")
            info.compress_type = zipfile.ZIP_STORED if stored else zipfile.ZIP_DEFLATED
            zout.writestr(info, data)
    return dst


def _fmu_copy(fmu_dir: Path, dest: Path) -> Path:
    dest.mkdir()
    for fmu in fmu_dir.glob("*.fmu"):
        shutil.copy2(fmu, dest / fmu.name)
    return dest


@pytest.fixture(scope="module")
def archive(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("attack_ssp") / "quadcopter.ssp"
    fmus = {n: fmu_dir / c.source.name for n, c in read_ssd(SSD).components.items()}
    return write_ssp(out, SSD, fmus)


@pytest.fixture
def private_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The temporary root of this test's extractions (to see what reached the disk)."""
    folder = tmp_path / "tmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


def _files_under(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if p.is_file()]


# --------------------------------------------------------------------------------------------
# archives
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("where", ["absolute", "climbing"])
def test_an_archive_naming_an_fmu_outside_it_is_refused(where: str, archive: Path,
                                                        fmu_dir: Path, tmp_path: Path,
                                                        capsys: pytest.CaptureFixture) -> None:
    """An .ssp is self-contained: a Component source that is absolute or climbs out with
    ``..`` is refused before anything is loaded (``quadsim run`` used to run it, exit 0)."""
    outside = (fmu_dir / "Pilot.fmu").resolve()
    uri = str(outside) if where == "absolute" else "../" * 40 + str(outside).lstrip("/")

    def edit(name: str, data: bytes) -> bytes:
        if name != ARCHIVE_SSD:
            return data
        assert data.count(b'source="resources/Pilot.fmu"') == 1
        return data.replace(b'source="resources/Pilot.fmu"', f'source="{uri}"'.encode())

    evil = _copy_zip(archive, tmp_path / "outside.ssp", edit)
    out = tmp_path / "out" / "x.csv"
    status, line = _run(["run", "--ssd", str(evil), "--output", str(out), "--no-plots"], capsys)
    assert status == EXIT_FAILURE
    assert line == (f"outside.ssp/SystemStructure.ssd: Component pilot: source '{uri}' is "
                    "outside the archive (an SSP archive is self-contained: its files are "
                    "stored in it)")
    assert not out.parent.exists()
    assert main(["validate", str(evil)]) >= 1
    assert "is outside the archive" in capsys.readouterr().out


def test_an_archive_binding_a_parameter_set_outside_it_is_refused(
        archive: Path, tmp_path: Path) -> None:
    secret = tmp_path / "elsewhere.ssv"
    shutil.copy(SSP_DIR / "quadcopter_si.ssv", secret)

    def edit(name: str, data: bytes) -> bytes:
        if name != ARCHIVE_SSD:
            return data
        old = b'source="resources/quadcopter_thesis.ssv"'
        assert data.count(old) == 1
        return data.replace(old, f'source="../../{secret}"'.encode())

    evil = _copy_zip(archive, tmp_path / "binding.ssp", edit)
    with pytest.raises(SspError, match=r"^binding\.ssp/SystemStructure\.ssd: System quadcopter: "
                                       r"ParameterBinding: source '\.\./\.\./.*elsewhere\.ssv' "
                                       r"is outside the archive"):
        read_ssd(evil)


def test_a_zip_bomb_archive_is_refused_before_unpacking(archive: Path, tmp_path: Path,
                                                         private_tmp: Path) -> None:
    bomb = _copy_zip(archive, tmp_path / "bomb.ssp", extra={"resources/zeros.bin":
                                                            bytes(BOMB_BYTES)})
    with pytest.raises(SspError, match=r"^bomb\.ssp: member 'resources/zeros\.bin' expands "
                                       r"\d+ times \(0\.0 MiB -> 8\.0 MiB; at most 200 times\): "
                                       r"refused as a ZIP bomb$"):
        read_ssd(bomb)
    assert _files_under(private_tmp) == []


def test_an_archive_too_large_unpacked_is_refused(archive: Path, tmp_path: Path,
                                                   private_tmp: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    """The total limit (1 GiB) with a smaller limit for the test: random bytes, which do not
    compress, so only the total is at fault (seeded generator)."""
    limit = extraction.check_archive(archive) + (1 << 20)  # the archive itself fits
    monkeypatch.setattr(extraction, "MAX_UNPACKED_BYTES", limit)
    noise = np.random.default_rng(11).bytes(2 << 20)
    big = _copy_zip(archive, tmp_path / "big.ssp", extra={"resources/noise.bin": noise},
                    stored=True)
    with pytest.raises(SspError, match=rf"^big\.ssp: unpacks to more than {limit / 2**20:.1f} "
                                       r"MiB \(at member 'resources/noise\.bin', \d+\.\d MiB so "
                                       r"far\): refused$"):
        read_ssd(big)
    assert _files_under(private_tmp) == []


def test_a_truncated_archive_is_reported_as_truncated(archive: Path, tmp_path: Path,
                                                       capsys: pytest.CaptureFixture) -> None:
    """Cut in the middle of its stored FMUs, the tail of the file holds an FMU's own ZIP
    directory: it used to be read as that FMU ('no SystemStructure.ssd')."""
    data = archive.read_bytes()
    for fraction in (0.3, 0.6, 0.95):
        cut = tmp_path / f"cut{int(100 * fraction)}.ssp"
        cut.write_bytes(data[:int(len(data) * fraction)])
        status, line = _run(["run", "--ssd", str(cut), "--no-plots", "--output",
                             str(tmp_path / "o.csv")], capsys)
        assert status == EXIT_FAILURE
        assert re.match(rf"{cut.name}: truncated or (damaged ZIP archive|not a ZIP archive)",
                        line), line
        assert "no SystemStructure.ssd" not in line
        assert main(["validate", str(cut)]) == 1  # one problem, the same line
        assert capsys.readouterr().out.strip() == line


@pytest.mark.parametrize("member", ["/abs/evil.txt", "../../evil.txt"])
def test_an_fmu_with_a_member_outside_is_refused(member: str, fmu_dir: Path, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture) -> None:
    """Zip slip in an FMU of --fmu-dir: one line naming FMU and member; `quadsim validate`
    counts it (it used to report 0 problems for the absolute member)."""
    folder = _fmu_copy(fmu_dir, tmp_path / "fmus")
    _copy_zip(fmu_dir / "Pilot.fmu", folder / "Pilot.fmu", extra={member: b"x"})
    status, line = _run(["run", "--fmu-dir", str(folder), "--stop-time", "0.01", "--no-plots",
                         "--output", str(tmp_path / "o.csv")], capsys)
    assert status == EXIT_FAILURE
    kind = "has an absolute path" if member.startswith("/") else "points outside the archive"
    assert line.startswith(f"pilot: Pilot.fmu: member '{member}' {kind}"), line
    assert not (tmp_path / "evil.txt").exists() and not Path("/abs/evil.txt").exists()
    problems = main(["validate", str(folder)])
    out = capsys.readouterr().out.splitlines()
    assert problems >= 1
    assert f"Pilot.fmu: member '{member}' {kind}" in out[0]


@pytest.mark.parametrize("damage", ["truncated", "not_zip", "empty"])
def test_a_broken_fmu_in_the_fmu_dir_is_one_line(damage: str, fmu_dir: Path, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture) -> None:
    folder = _fmu_copy(fmu_dir, tmp_path / "fmus")
    motor = folder / "Motor.fmu"
    data = motor.read_bytes()
    motor.write_bytes({"truncated": data[:len(data) // 2], "not_zip": b"<html>404</html>" * 8,
                       "empty": b""}[damage])
    status, line = _run(["run", "--fmu-dir", str(folder), "--stop-time", "0.01", "--no-plots",
                         "--output", str(tmp_path / "o.csv")], capsys)
    assert status == EXIT_FAILURE
    assert re.match(r"motor1: Motor\.fmu: truncated or (not a ZIP archive|damaged ZIP archive)",
                    line), line
    assert main(["validate", str(folder)]) >= 1
    out = capsys.readouterr().out
    assert "Motor.fmu: truncated or" in out and "Traceback" not in out


def test_an_fmu_zip_bomb_is_refused(fmu_dir: Path, tmp_path: Path, private_tmp: Path,
                                    capsys: pytest.CaptureFixture) -> None:
    folder = _fmu_copy(fmu_dir, tmp_path / "fmus")
    _copy_zip(fmu_dir / "Plant.fmu", folder / "Plant.fmu",
              extra={"resources/zeros.bin": bytes(BOMB_BYTES)})
    status, line = _run(["run", "--fmu-dir", str(folder), "--stop-time", "0.01", "--no-plots",
                         "--output", str(tmp_path / "o.csv")], capsys)
    assert status == EXIT_FAILURE
    assert line.startswith("plant: Plant.fmu: member 'resources/zeros.bin' expands"), line
    assert "refused as a ZIP bomb" in line
    assert not any(p.name == "zeros.bin" for p in _files_under(private_tmp))


def _guarded_fmu(tmp_path: Path, binary_guid: str, declared_guid: str) -> Path:
    """The typed tests' Counter FMU compiled to refuse any GUID but ``binary_guid``, packed
    with a modelDescription.xml that declares ``declared_guid``."""
    import fmpy

    sys.path.insert(0, str(ROOT / "tests" / "orchestrator" / "application"))
    try:
        from test_foreign_system import COUNTER, HERE, _model_description
    finally:
        sys.path.pop(0)
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    assert cc, "the GUID test needs a C compiler (cc)"
    so = tmp_path / "Counter.so"
    subprocess.run([cc, "-std=c99", "-O1", "-Wall", "-Werror", "-fPIC", "-shared",
                    f'-DCORE_GUID="{binary_guid}"', "-I",
                    str(Path(fmpy.__file__).resolve().parent / "c-code"), "-I", str(HERE),
                    str(HERE / "counter.c"), "-o", str(so)], check=True, capture_output=True)
    xml = re.sub(r'guid="[^"]*"', f'guid="{declared_guid}"',
                 _model_description("Counter", COUNTER), count=1)
    fmu = tmp_path / "Counter.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", xml)
        z.write(so, "binaries/linux64/Counter.so")
    return fmu


@pytest.mark.native
def test_a_wrong_guid_is_a_clear_error(tmp_path: Path) -> None:
    from quadsim.orchestrator.cosim.slaves import FmuSlave

    good = f"{{{uuid.UUID(int=1)}}}"
    wrong = f"{{{uuid.UUID(int=2)}}}"
    (tmp_path / "ok").mkdir()
    slave = FmuSlave(_guarded_fmu(tmp_path / "ok", good, good), "counter")  # the control
    slave.free()
    (tmp_path / "bad").mkdir()
    with pytest.raises(SlaveError) as info:
        FmuSlave(_guarded_fmu(tmp_path / "bad", good, wrong), "counter")
    assert str(info.value) == (
        f"counter: Counter.fmu: fmi2Instantiate refused the instance (its modelDescription.xml "
        f"declares guid '{wrong}'; an FMU whose binary was built with another GUID refuses "
        f"it): [error] wrong GUID {wrong}, this binary is {good}")


def test_xml_entity_attacks_are_refused(tmp_path: Path) -> None:
    """An external entity (XXE) is not read and an entity-expansion bomb is stopped by the
    parser: each is one line naming the file."""
    head = '<?xml version="1.0"?>\n'
    body = ('<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/'
            'SystemStructureParameterValues" version="1.0" name="a"><ssv:Parameters>'
            '<ssv:Parameter name="plant.%s"><ssv:Real value="1"/></ssv:Parameter>'
            '</ssv:Parameters></ssv:ParameterSet>')
    from quadsim.orchestrator.ssp import read_ssv

    xxe = tmp_path / "xxe.ssv"
    xxe.write_text(head + '<!DOCTYPE ssv:ParameterSet [<!ENTITY x SYSTEM "file:///etc/'
                   'hostname">]>\n' + body % "&x;")
    with pytest.raises(SspError, match=r"^xxe\.ssv: not well-formed XML: Entity 'x' not "
                                       r"defined"):
        read_ssv(xxe)
    laughs = "".join(f'<!ENTITY {c} "{("&" + p + ";") * 10}">'
                     for p, c in zip("abcdefgh", "bcdefghi"))
    lol = tmp_path / "lol.ssv"
    lol.write_text(head + f'<!DOCTYPE ssv:ParameterSet [<!ENTITY a "aaaaaaaaaa">{laughs}]>\n'
                   + body % "&i;")
    with pytest.raises(SspError, match=r"^lol\.ssv: not well-formed XML: .*entity"):
        read_ssv(lol)


def test_zip_slip_in_an_archive_writes_nothing_outside(tmp_path: Path) -> None:
    evil = tmp_path / "slip.ssp"
    with zipfile.ZipFile(evil, "w") as zf:
        zf.writestr(ARCHIVE_SSD, "<x/>")
        zf.writestr(zipfile.ZipInfo("../../slipped.txt"), "x")
    with pytest.raises(SspError, match=r"^slip\.ssp: member '\.\./\.\./slipped\.txt' points "
                                       "outside the archive"):
        extract_ssp(evil)
    assert not any(tmp_path.parent.parent.glob("slipped.txt"))


# --------------------------------------------------------------------------------------------
# impossible values: refused before anything runs
# --------------------------------------------------------------------------------------------
@pytest.fixture
def nothing_runs(monkeypatch: pytest.MonkeyPatch):
    """Fail the test if a run gets as far as loading an FMU."""
    from quadsim.orchestrator.application import api

    def refuse(*args, **kwargs):
        raise AssertionError("a slave was instantiated: the value was not refused before "
                             "the run")
    monkeypatch.setattr(api, "instantiate", refuse)


LIMIT = "more than the limit of 1e+09: shorten the run or lengthen the step"
HORIZONS = [  # (command-line values, the one error line)
    (["--stop-time", "inf"],
     "the stop time (--stop-time) must be a finite number of seconds, got inf"),
    (["--stop-time", "nan"],
     "the stop time (--stop-time) must be a finite number of seconds, got nan"),
    (["--stop-time", "1e12"],
     f"--stop-time 1e+12 s at --step-size 0.001 s is 1e+15 macro steps, {LIMIT}"),
    (["--step-size", "1e-9"],
     f"--stop-time 150 s at --step-size 1e-09 s is 1.5e+11 macro steps, {LIMIT}"),
    (["--step-size", "0"],
     "the step size (--step-size) must be a positive number of seconds, got 0.0"),
    (["--step-size", "-0.001"],
     "the step size (--step-size) must be a positive number of seconds, got -0.001"),
    (["--stop-time", "-1"],
     "stop time -1.0 s (--stop-time) is before the start time 0.0 s"),
    (["--stop-time", "0.0005"],
     ("stop time 0.0005 s (--stop-time) is not t0 + an integer number of 0.001 s steps "
      "(--step-size)")),
    (["--record-every", "0"],
     "--record-every must be a positive integer, got 0"),
]


@pytest.mark.parametrize(("args", "message"), HORIZONS)
def test_impossible_horizons_are_refused(args: list[str], message: str, fmu_dir: Path,
                                         tmp_path: Path, nothing_runs,
                                         capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "x.csv"
    status, line = _run(["run", "--fmu-dir", str(fmu_dir), "--output", str(out),
                         "--no-plots", *args], capsys)
    assert (status, line) == (EXIT_FAILURE, message)
    assert not out.exists()


def test_the_memory_a_recording_needs_is_checked(fmu_dir: Path, tmp_path: Path, nothing_runs,
                                                 capsys: pytest.CaptureFixture) -> None:
    """10000 s at 1 ms: 1e7 rows of the closed loop's columns, more than 4 GiB, which the
    plots would read back into memory; the message says how much and the --record-every that
    fits, with which the run is accepted."""
    status, line = _run(["run", "--fmu-dir", str(fmu_dir), "--stop-time", "10000",
                         "--output", str(tmp_path / "x.csv")], capsys)
    m = re.fullmatch(r"recording 1e\+07 rows x (\d+) columns needs ([\d.]+) GiB of memory, "
                     r"more than the limit of 4 GiB: keep fewer rows with --record-every "
                     r"(\d+) or more, or shorten the run", line)
    assert status == EXIT_FAILURE and m, line
    columns, need, every = int(m[1]), float(m[2]), int(m[3])
    assert need == pytest.approx((10**7 + 1) * columns * 8 / 2**30, rel=1e-3)  # 3 digits
    assert every == int(np.ceil((10**7 + 1) * columns * 8 / 2**32))
    # with that --record-every the horizon passes the check: the run reaches the FMUs
    with pytest.raises(AssertionError, match="a slave was instantiated"):
        main(["run", "--fmu-dir", str(fmu_dir), "--stop-time", "10000", "--record-every",
              str(every), "--quiet", "--output", str(tmp_path / "x.csv")])
    # without plots the rows go to the file only (quadsim run keeps none in memory): the
    # memory limit does not apply, the run reaches the FMUs
    with pytest.raises(AssertionError, match="a slave was instantiated"):
        main(["run", "--fmu-dir", str(fmu_dir), "--stop-time", "10000", "--no-plots",
              "--quiet", "--output", str(tmp_path / "x.csv")])


@pytest.mark.parametrize("suffix, per_value", [(".csv", 8), (".parquet", 2), (".mat", 2)])
def test_a_results_file_that_cannot_fit_on_its_disk_is_refused(
        suffix: str, per_value: int, fmu_dir: Path, tmp_path: Path, nothing_runs,
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture) -> None:
    """The disk of the output folder reports 100 MiB free (shutil.disk_usage, replaced: the
    one value a test cannot set on a real disk); 1000 s at 1 ms is 1e6 rows of the closed
    loop's columns, at least 8 bytes a value in CSV (2 in the compressed formats): refused
    before the run with the estimate, the free space and the --record-every that fits; with
    that --record-every the run reaches the FMUs."""
    import shutil
    from collections import namedtuple

    usage = namedtuple("usage", "total used free")
    free = 100 * 2**20
    monkeypatch.setattr(shutil, "disk_usage", lambda path: usage(10 * free, 9 * free, free))
    out = tmp_path / f"x{suffix}"
    status, line = _run(["run", "--fmu-dir", str(fmu_dir), "--stop-time", "1000",
                         "--no-plots", "--output", str(out)], capsys)
    m = re.fullmatch(rf"--output {re.escape(str(out))}: 1e\+06 rows x (\d+) columns take at "
                     rf"least ([\d.]+) MiB, more than the 100 MiB free in "
                     rf"{re.escape(str(tmp_path))}: keep fewer rows with --record-every "
                     rf"(\d+) or more, or shorten the run", line)
    assert status == EXIT_FAILURE and m, line
    columns, need, every = int(m[1]), float(m[2]), int(m[3])
    assert need == pytest.approx((10**6 + 1) * columns * per_value / 2**20, rel=5e-3)  # 3 digits
    assert every == int(np.ceil((10**6 + 1) * columns * per_value / free))
    assert not out.exists()
    with pytest.raises(AssertionError, match="a slave was instantiated"):
        main(["run", "--fmu-dir", str(fmu_dir), "--stop-time", "1000", "--record-every",
              str(every), "--no-plots", "--quiet", "--output", str(out)])


def test_a_zero_base_step_in_an_ssd_is_refused(fmu_dir: Path, tmp_path: Path, nothing_runs,
                                               capsys: pytest.CaptureFixture) -> None:
    text = SSD.read_text().replace('source="../fmus/', f'source="{fmu_dir.resolve()}/')
    text = text.replace('source="quadcopter_thesis.ssv"',
                        f'source="{SSP_DIR / "quadcopter_thesis.ssv"}"')
    assert text.count('baseStepSize="0.001"') == 1
    ssd = tmp_path / "zero.ssd"
    ssd.write_text(text.replace('baseStepSize="0.001"', 'baseStepSize="0"'))
    status, line = _run(["run", "--ssd", str(ssd), "--no-plots", "--output",
                         str(tmp_path / "x.csv")], capsys)
    assert (status, line) == (EXIT_FAILURE, ("zero.ssd: baseStepSize must be a positive "
                                             "number of seconds, got 0.0"))


@pytest.mark.parametrize("value", ["nan", "inf"])
def test_truth_refuses_an_impossible_stop_time(value: str, tmp_path: Path,
                                               capsys: pytest.CaptureFixture) -> None:
    status, line = _run(["truth", "--stop-time", value, "--output", str(tmp_path / "t.csv")],
                        capsys)
    assert (status, line) == (EXIT_FAILURE, ("the stop time (--stop-time) must be a finite "
                                             f"number of seconds, got {value}"))


def test_setting_an_output_says_it_is_one(fmu_dir: Path, tmp_path: Path, nothing_runs,
                                          capsys: pytest.CaptureFixture) -> None:
    status, line = _run(["run", "--fmu-dir", str(fmu_dir), "--set", "plant.z=5", "--no-plots",
                         "--output", str(tmp_path / "x.csv")], capsys)
    assert status == EXIT_FAILURE
    assert line.startswith("quadcopter.ssd (scenario closed_loop): 'plant.z' is an output of "
                           "plant, it cannot be set; settable: Ax, Ay, Az, Ixx,"), line


@pytest.mark.parametrize("case", ["folder", "under_a_file"])
def test_an_unwritable_output_is_found_before_the_run(case: str, fmu_dir: Path,
                                                      tmp_path: Path, nothing_runs,
                                                      capsys: pytest.CaptureFixture) -> None:
    """(A read-only folder is the same check, a file created and removed there; the tests
    run as root, for whom permissions do not refuse, so the two cases here are those that
    refuse anyone.)"""
    blocker = tmp_path / "blocker"
    if case == "folder":
        blocker.mkdir()
        output, message = blocker, (f"--output {blocker} is a folder; give a file name "
                                    f"(e.g. {blocker / 'results.csv'})")
    else:
        blocker.write_text("not a folder")
        output = blocker / "x.csv"
        message = (f"--output {output}: cannot write in {blocker}: {blocker} is a file, not "
                   "a folder")
    status, line = _run(["run", "--fmu-dir", str(fmu_dir), "--output", str(output),
                         "--no-plots"], capsys)
    assert (status, line) == (EXIT_FAILURE, message)


@pytest.mark.parametrize("in_process", [False, True])
def test_a_non_finite_output_is_blamed_on_its_producer(in_process: bool, fmu_dir: Path,
                                                       tmp_path: Path,
                                                       capsys: pytest.CaptureFixture) -> None:
    """A headwind of 1e308 m/s with the SI set's linear drag (Ax = 0.1 kg/s): the plant's
    acceleration overflows in the first step. The IMU, next in the Gauss-Seidel order, refuses
    the NaN input; the plant is named, at t = 0."""
    out = tmp_path / "x.csv"
    args = ["run", "--fmu-dir", str(fmu_dir), "--stop-time", "1", "--set", "plant.Ax=0.1",
            "--set", "plant.wind_x=1e308", "--output", str(out), "--no-plots"]
    status, line = _run(args + (["--in-process"] if in_process else []), capsys)
    assert status == EXIT_FAILURE
    assert re.match(r"component plant failed at t=0 s: output \w+ became (nan|inf|-inf) in "
                    r"the macro step from t=0 s \(the first non-finite value of the run.*\); "
                    r"then imu failed: ", line), line
    assert "input" in line.split("then imu failed: ", 1)[1]


# --------------------------------------------------------------------------------------------
# signals, with real processes
# --------------------------------------------------------------------------------------------
def _signalled_run(signum: int, fmu_dir: Path, folder: Path, extra: list[str]
                   ) -> tuple[int, str, Path]:
    """Start ``quadsim run`` with its stderr on a pseudo-terminal (the progress display then
    updates every 0.1 %), send ``signum`` once the first progress line is there, and return
    (exit status, stderr, the run's temporary root)."""
    tmp = folder / "tmp"
    tmp.mkdir(parents=True)
    out = folder / "out" / "flight.csv"
    env = {**os.environ, "TMPDIR": str(tmp), "PYTHONPATH": str(ROOT)}
    status, text, sent = run_on_a_terminal(
        [sys.executable, "-m", "quadsim", "run", "--fmu-dir", str(fmu_dir), "--output", str(out),
         "--no-plots", *extra], env, folder, lambda proc: proc.send_signal(signum))
    assert sent is not None, text
    return status, text, tmp


SIGNAL_RUNS = [  # (signal, exit status, extra options, how many times): the same every time
    (signal.SIGINT, 130, (), 3), (signal.SIGTERM, 143, (), 2),
    (signal.SIGINT, 130, ("--in-process",), 1), (signal.SIGTERM, 143, ("--in-process",), 1),
]


@pytest.mark.parametrize(("signum", "status", "extra", "repeat"),
                         [(s, c, e, r) for s, c, e, n in SIGNAL_RUNS for r in range(n)])
def test_a_signal_mid_run_is_reported_as_an_interrupt(signum: int, status: int, extra: tuple,
                                                      repeat: int, fmu_dir: Path,
                                                      tmp_path: Path) -> None:
    """Whatever the signal lands in (most of a run's time is inside FMU calls), the same
    outcome every time: one line saying interrupted, by what, at which time and component,
    where the partial rows are; those rows marked incomplete; the temporary folders of the
    extracted FMUs removed; exit 130 (SIGINT) or 143 (SIGTERM)."""
    code, err, tmp = _signalled_run(signum, fmu_dir, tmp_path, list(extra))
    name = signal.Signals(signum).name
    lines = [ln.strip("\r") for ln in err.split("\n") if ln.strip("\r").startswith("quadsim:")]
    assert code == status, err[-2000:]
    assert len(lines) == 1, lines
    partial = tmp_path / "out" / "flight.incomplete.csv"
    m = re.fullmatch(rf"quadsim: interrupted by {name} at t=([\d.e+-]+) s \((in component "
                     rf"\w+|between component calls)\); partial results up to t=([\d.e+-]+) s "
                     rf"in {re.escape(str(partial))}", lines[0])
    assert m, lines[0]
    assert float(m[3]) == pytest.approx(float(m[1]) + 1e-3, abs=1e-9)  # that step completed
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    with open(partial) as fh:
        assert fh.readline().startswith("time,")  # plain CSV: the status is in the sidecar
    first = read_results(partial).attrs["stopped"]
    assert first.startswith(INCOMPLETE_MARK) and f"interrupted by {name}" in first
    assert not (tmp_path / "out" / "flight.csv").exists()
    assert list(tmp.iterdir()) == [], "temporary folders left behind"


@pytest.mark.native
def test_a_native_fmu_refuses_a_wrong_guid(tmp_path: Path) -> None:
    """The project's native Pilot.fmu with another GUID written into its model description:
    its fmi2Instantiate refuses, and the one line says so with both GUIDs."""
    from quadsim.fmus.native import build_one
    from quadsim.orchestrator.cosim.slaves import FmuSlave

    built = build_one("Pilot", tmp_path / "native")
    wrong = f"{{{uuid.UUID(int=9)}}}"
    evil = _copy_zip(built, tmp_path / "Pilot.fmu", lambda name, data: re.sub(
        rb'guid="[^"]*"', f'guid="{wrong}"'.encode(), data, count=1)
        if name == "modelDescription.xml" else data)
    with pytest.raises(SlaveError) as info:
        FmuSlave(evil, "pilot")
    text = str(info.value)
    assert text.startswith(f"pilot: Pilot.fmu: fmi2Instantiate refused the instance (its "
                           f"modelDescription.xml declares guid '{wrong}'"), text
    assert f"GUID {wrong} does not match this binary's" in text


class _FullDisk:
    """A file handle on a disk that fills after ``room`` characters (OSError ENOSPC, as a full
    disk gives); everything else goes to the real file."""

    def __init__(self, fh, room: int) -> None:
        self._fh, self._room = fh, room

    def write(self, text: str) -> int:
        if len(text) > self._room:
            import errno
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self._room -= len(text)
        return self._fh.write(text)

    def __getattr__(self, name: str):
        return getattr(self._fh, name)


def test_a_disk_that_fills_during_the_run_is_one_line(fmu_dir: Path, tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch,
                                                      capsys: pytest.CaptureFixture) -> None:
    """The disk fills after 1 MB of CSV, in the middle of a 3 s in-process run (the first
    block of rows is written at about 2 s): one line naming the file and the reason, exit 1,
    no temporary file left, the earlier complete result at that path untouched."""
    from quadsim.orchestrator.cosim import recorders

    out = tmp_path / "x.csv"
    assert main(["run", "--in-process", "--stop-time", "0.01", "--no-plots", "--quiet",
                 "--output", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    original = recorders.CsvRecorder._open

    def open_on_a_small_disk(self, info):
        original(self, info)
        self._fh = _FullDisk(self._fh, 10**6)
    monkeypatch.setattr(recorders.CsvRecorder, "_open", open_on_a_small_disk)
    status, line = _run(["run", "--in-process", "--stop-time", "3", "--no-plots", "--output",
                         str(out)], capsys)
    m = re.fullmatch(rf"the run stopped at t=([\d.]+) s: results file {re.escape(str(out))}: "
                     r"cannot write: No space left on device", line)
    assert status == EXIT_FAILURE and m, line
    assert 1.0 < float(m[1]) < 3.0  # mid-run, when the first block was written
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


# --------------------------------------------------------------------------------------------
# issue 20: a text in a sweep, a wide or lacking results file, negative option values, an
# unwritable sidecar, a ZIP64 archive, a type mismatch in a parameter set
# --------------------------------------------------------------------------------------------
def _quadsim(args: list[str], tmp: Path, cwd: Path, timeout: float = 120
             ) -> tuple[int, list[str], str]:
    """``quadsim ARGS`` as a real process (``TMPDIR`` = ``tmp``): (exit status, the lines
    that report a failure, all of stderr)."""
    env = {**os.environ, "TMPDIR": str(tmp), "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-m", "quadsim", *args], capture_output=True,
                          text=True, env=env, cwd=cwd, timeout=timeout)
    said = [line for line in proc.stderr.splitlines()
            if line.startswith((ERROR, "ERROR quadsim", "quadsim: "))]
    return proc.returncode, said, proc.stderr


def _folders(tmp: Path) -> list[Path]:
    return sorted(p for p in tmp.iterdir()) if tmp.exists() else []


@pytest.mark.parametrize("grid", ['["abc", 0.03]', '[0.03, "abc"]'])
def test_a_text_in_a_sweep_grid_is_refused_before_any_worker(grid: str, tmp_path: Path) -> None:
    """The value's type is checked against the variable's (Real, from the model description)
    for every value of the grid, first or not, before the cluster starts: no table, no
    scratch folder; a rerun says the same."""
    spec = tmp_path / "typo.toml"
    spec.write_text(f'name = "typo"\nstop_time = 0.01\n[parameters]\n"plant.m" = {grid}\n')
    tmp, out = tmp_path / "tmp", tmp_path / "out"
    tmp.mkdir()
    for _ in range(2):
        status, said, err = _quadsim(["sweep", str(spec), "--out", str(out), "--workers", "1"],
                                     tmp, tmp_path)
        assert status == 2, err
        assert said == [f"ERROR quadsim: {spec}: [parameters]: Parameter 'plant.m': value 'abc' "
                        "is a String, the variable is a Real; types must match, as along a "
                        "connection"], err
        assert not out.exists() and _folders(tmp) == []


def text_or_number_run(scenario: str, overrides: dict, stop_time: float,
                       in_process: bool) -> np.ndarray:
    """A run function without a check (a plain callable): ``plant.tau`` as the time constant
    of a first-order altitude step; a text fails the run (its row is recorded with the
    error)."""
    tau = float(overrides["plant.tau"])
    t = np.arange(0.0, stop_time + 5e-4, 1e-3)
    arr = np.zeros(t.size, dtype=[(c, "f8") for c in ("time", "plant.z", "pilot.z_ref",
                                                       "plant.phi", "plant.theta")])
    arr["time"], arr["plant.z"], arr["pilot.z_ref"] = t, -(1 - np.exp(-t / tau)), -1.0
    return arr


@pytest.mark.cluster
def test_a_table_that_cannot_be_written_keeps_the_finished_runs(tmp_path: Path,
                                                                private_tmp: Path) -> None:
    """A column of a text and numbers cannot be a Parquet column: the CSV (written first)
    keeps every finished run, the error names both files, the cluster's scratch folder goes."""
    from quadsim.orchestrator.base.errors import ResultsWriteError
    from quadsim.orchestrator.studies.sweep import parse_spec, read_table, run_sweep

    spec = parse_spec({"name": "mixed", "stop_time": 1.0, "metrics": ["altitude_rise_time"],
                       "windows": {"altitude": [0.0, 1.0]},
                       "parameters": {"plant.tau": ["abc", 0.2, 0.3]}}, "mixed.toml")
    out = tmp_path / "out"
    with pytest.raises(ResultsWriteError) as caught:
        run_sweep(spec, out, run_fn=text_or_number_run, n_workers=1, plot=False)
    assert str(caught.value).startswith(f"{out / 'results.parquet'}: cannot be written ")
    assert str(caught.value).endswith(f"the 3 rows are kept in {out / 'results.csv'}")
    assert sorted(p.name for p in out.iterdir()) == ["results.csv"]
    table = read_table(out)
    assert list(table["plant.tau"].astype(str)) == ["abc", "0.2", "0.3"]
    assert table["error"][0].startswith("ValueError") and list(table["error"][1:]) == ["", ""]
    # rise time (10 % -> 90 %) of 1 - exp(-t/tau) is tau ln 9, to the 1 ms grid
    assert np.allclose(table["altitude_rise_time"][1:], [0.2 * np.log(9), 0.3 * np.log(9)],
                       atol=2e-3)
    assert [p.name for p in private_tmp.iterdir() if p.name.startswith("quadsim-sweep-")] == []


def _results_csv(path: Path, columns: list[str], rows: int = 11) -> Path:
    """A results CSV: ``time`` 0..1 s and each column a line through the rows."""
    t = np.linspace(0.0, 1.0, rows)
    lines = [",".join(["time", *columns])]
    lines += [",".join([repr(float(x)), *(repr(float(x) * (k + 1)) for k in range(len(columns)))])
              for x in t]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_compare_refuses_a_million_columns_from_the_header(tmp_path: Path) -> None:
    """7 MB of header: refused on its width before pandas loads it (the load took over 10
    minutes); the limit is in the message."""
    from quadsim.orchestrator.studies.compare import MAX_COLUMNS

    ref = _results_csv(tmp_path / "ref.csv", ["plant.z"])
    wide = tmp_path / "wide.csv"
    n = 1_000_000
    wide.write_text("time," + ",".join(f"c{i}" for i in range(n)) + "\n0" + ",0" * n + "\n")
    status, said, err = _quadsim(["compare", str(ref), str(wide)], tmp_path, tmp_path,
                                 timeout=60)
    assert status == EXIT_FAILURE, err
    assert said == [f"ERROR quadsim: compare: {wide} has {n + 1} columns; compare reads at "
                    f"most {MAX_COLUMNS} (a results file of this project has a few hundred)"]


def test_compare_refuses_files_with_no_common_column(tmp_path: Path) -> None:
    a = _results_csv(tmp_path / "a.csv", ["plant.z"])
    b = _results_csv(tmp_path / "b.csv", ["battery.soc"])
    status, said, err = _quadsim(["compare", str(a), str(b)], tmp_path, tmp_path)
    assert (status, said) == (EXIT_FAILURE, ["ERROR quadsim: compare: a.csv and b.csv have no "
                                             "column in common besides time"]), err


@pytest.mark.parametrize(("signum", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_compare_interrupted_while_reading_is_one_line(signum: int, status: int,
                                                       tmp_path: Path) -> None:
    """``compare`` blocked reading A (a FIFO that the test holds open and never writes): the
    signal ends it with one line and the conventional status, not a traceback."""
    fifo = tmp_path / "a.csv"
    os.mkfifo(fifo)
    b = _results_csv(tmp_path / "b.csv", ["plant.z"])
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "quadsim", "compare", str(fifo), str(b)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=env)
    writer = None
    try:
        for _ in range(1200):  # opening the write end succeeds once compare opened the read end
            try:
                writer = os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)
                break
            except OSError:
                assert proc.poll() is None, proc.stderr.read()
                select.select([], [], [], 0.05)
        assert writer is not None, "compare never opened A"
        proc.send_signal(signum)
        err = proc.communicate(timeout=60)[1]
    finally:
        if writer is not None:
            os.close(writer)
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    name = "interrupted by SIGINT" if signum == signal.SIGINT else "terminated by SIGTERM"
    assert (proc.returncode, err) == (status, f"quadsim: {name}\n")


def test_compare_names_missing_and_duplicated_columns_and_fails_the_check(
        tmp_path: Path) -> None:
    """B lacks plant.z and battery.soc; C writes plant.z twice (pandas would read the second
    as 'plant.z.1'). Both are named; --tolerance fails on them, however close the rest."""
    a = _results_csv(tmp_path / "a.csv", ["plant.x", "plant.z", "battery.soc"])
    b = _results_csv(tmp_path / "b.csv", ["plant.x"])
    lacks = ("WARNING quadsim: compare: b.csv lacks 2 column(s) of the other file: plant.z, "
             "battery.soc")
    status, said, err = _quadsim(["compare", str(a), str(b)], tmp_path, tmp_path)
    assert status == 0 and lacks in err.splitlines(), err
    status, said, err = _quadsim(["compare", str(a), str(b), "--tolerance", "1e9"], tmp_path,
                                 tmp_path)
    assert status == EXIT_FAILURE, err
    assert said == ["ERROR quadsim: compare: a regression check needs the same columns in "
                    "both files, each once: " + lacks.split("compare: ", 1)[1]], err
    c = _results_csv(tmp_path / "c.csv", ["plant.x", "plant.z", "plant.z", "battery.soc"])
    status, said, err = _quadsim(["compare", str(a), str(c), "--tolerance", "1e9"], tmp_path,
                                 tmp_path)
    assert status == EXIT_FAILURE, err
    assert ("WARNING quadsim: compare: c.csv has 1 column name(s) written more than once in "
            "its header: plant.z") in err.splitlines()
    assert len(said) == 1 and said[0].startswith("ERROR quadsim: compare: a regression check")


@pytest.mark.parametrize(("args", "message"), [
    (["--step-size", "-1e-3"],
     "the step size (--step-size) must be a positive number of seconds, got -0.001"),
    (["--at", "-1:motor1.health=0"],
     "quadcopter.ssd (scenario closed_loop): --at -1.0:motor1.health: the time is outside the "
     "run (0 .. 0.01 s)"),
])
def test_a_negative_option_value_reaches_its_check(args: list[str], message: str, fmu_dir: Path,
                                                    tmp_path: Path) -> None:
    """``--opt -1e-3`` is the value -1e-3 (as ``--opt=-1e-3``), not an unknown option."""
    for form in (args, [f"{args[0]}={args[1]}"]):
        status, said, err = _quadsim(["run", "--fmu-dir", str(fmu_dir), "--stop-time", "0.01",
                                      "--no-plots", "--output", str(tmp_path / "x.csv"),
                                      "--quiet", *form], tmp_path, tmp_path)
        assert (status, said) == (EXIT_FAILURE, [ERROR + message]), err
    assert not (tmp_path / "x.csv").exists()


@pytest.mark.parametrize("case", ["sidecar", "plots"])
def test_every_file_a_run_writes_is_checked_before_it(case: str, fmu_dir: Path,
                                                      tmp_path: Path) -> None:
    out = tmp_path / "run.csv"
    if case == "sidecar":
        (tmp_path / "run.json").mkdir()
        extra = ["--no-plots"]
        message = (f"--output {out}: its sidecar {tmp_path / 'run.json'} (the run's metadata) "
                   "is a folder; move it or choose another --output")
    else:
        plots = tmp_path / "plots"
        plots.write_text("a file")
        extra = ["--plots", str(plots)]
        message = f"--plots {plots} is a file; the plots need a folder"
    status, said, err = _quadsim(["run", "--fmu-dir", str(fmu_dir), "--stop-time", "0.01",
                                  "--output", str(out), "--quiet", *extra], tmp_path, tmp_path)
    assert (status, said) == (EXIT_FAILURE, [ERROR + message]), err
    assert not out.exists() and not (tmp_path / "run.incomplete.csv").exists()


def test_a_sidecar_that_fails_at_the_end_keeps_the_rows(fmu_dir: Path, tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch,
                                                        capsys: pytest.CaptureFixture) -> None:
    """The sidecar fails after the flight (the disk refuses it): the CSV is there with every
    row, and the message names the sidecar, not the CSV."""
    from quadsim.orchestrator.cosim.recorders import base, read_results

    write_json = base.write_json

    def refuse(path: Path, data) -> None:
        if path.name == "run.json":
            raise PermissionError(13, "Permission denied")
        write_json(path, data)
    monkeypatch.setattr(base, "write_json", refuse)
    out = tmp_path / "run.csv"
    status, line = _run(["run", "--fmu-dir", str(fmu_dir), "--stop-time", "0.01", "--no-plots",
                         "--output", str(out)], capsys)
    # (the run had ended: the master reports a failure of its last step, t = 9 ms)
    assert (status, line) == (EXIT_FAILURE, f"the run stopped at t=0.009 s: sidecar "
                              f"{tmp_path / 'run.json'}: cannot write: Permission denied (the "
                              f"rows are in {out})")
    # 0.01 s at the 1 ms macro step: 11 rows, t = 0 included
    assert len(read_results(out)) == 11


def _zip64_copy(src: Path, dst: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """``src`` rewritten with ZIP64 end records (zipfile writes them past 65 535 members;
    the limit lowered to 1 makes it write them for a handful)."""
    monkeypatch.setattr(zipfile, "ZIP_FILECOUNT_LIMIT", 1)
    _copy_zip(src, dst)
    monkeypatch.undo()
    assert b"PK\x06\x06" in dst.read_bytes()[-200:]
    return dst


def test_a_zip64_archive_is_read(archive: Path, tmp_path: Path,
                                 monkeypatch: pytest.MonkeyPatch) -> None:
    copy = _zip64_copy(archive, tmp_path / "zip64.ssp", monkeypatch)
    assert list(read_ssd(copy).components) == list(read_ssd(archive).components)


@pytest.mark.slow
def test_an_archive_of_100008_members_is_refused_as_too_many(tmp_path: Path) -> None:
    """A valid ZIP64 archive (100 008 empty members): refused on its member count, with the
    limit, not called damaged; nothing unpacked."""
    from quadsim.orchestrator.ssp.extraction import MAX_MEMBERS

    many = tmp_path / "many.ssp"
    with zipfile.ZipFile(many, "w") as zf:
        for i in range(100_008):
            zf.writestr(f"resources/f{i}", b"")
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    status, said, err = _quadsim(["run", "--ssd", str(many), "--stop-time", "0.01",
                                  "--no-plots", "--output", str(tmp_path / "x.csv")],
                                 tmp, tmp_path)
    assert (status, said) == (EXIT_FAILURE, [
        f"{ERROR}many.ssp: 100008 members, more than the {MAX_MEMBERS} an archive may hold "
        "(each is a file written to disk when unpacked; an FMU holds tens): refused"]), err
    assert _files_under(tmp) == []


SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
                  version="1.0" name="typed">
  <ssv:Parameters><ssv:Parameter name="{name}"><ssv:{kind} value="{value}"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""


@pytest.mark.parametrize(("name", "kind", "value", "said"), [
    ("plant.m", "String", "0.5", "value '0.5' is a String, the variable is a Real"),
    ("imu.noise", "Real", "0.5", "value 0.5 is a Real, the variable is a Boolean"),
    ("pilot.profile", "String", "circle",
     "value 'circle' is a String, the variable is an Enumeration"),
])
def test_a_parameter_set_value_of_the_wrong_type_is_refused(name: str, kind: str, value: str,
                                                            said: str, fmu_dir: Path,
                                                            tmp_path: Path) -> None:
    ssv = tmp_path / "typed.ssv"
    ssv.write_text(SSV.format(name=name, kind=kind, value=value))
    out = tmp_path / "x.csv"
    status, lines, err = _quadsim(["run", "--fmu-dir", str(fmu_dir), "--params", str(ssv),
                                   "--stop-time", "0.01", "--no-plots", "--output", str(out)],
                                  tmp_path, tmp_path)
    assert (status, lines) == (EXIT_FAILURE, [f"{ERROR}typed.ssv: Parameter '{name}': {said}; "
                                              "types must match, as along a connection"]), err
    assert not out.exists()
