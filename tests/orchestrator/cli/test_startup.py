"""A quick start: which heavy libraries a fresh process has NOT imported after ``import
quadsim``, after the command line parsed ``--version`` (and ``--help``), and after a compiled
run without plots. Structural, not timed (the times are benchmarks/bench_startup.py's)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration  # fresh interpreters

#: imported only where used: plots, results files in other formats, fits, fmpy's FMU loading,
#: the sweeps' cluster, the SSP reader's XML library and the linear analysis
HEAVY = ("matplotlib", "pandas", "pyarrow", "scipy", "fmpy", "dask", "distributed", "lxml",
         "control")

PROBE = """
import json, sys
{code}
print(json.dumps(sorted(m for m in {heavy!r} if m in sys.modules)))
"""


def _loaded(code: str, cwd: Path) -> list[str]:
    """The heavy modules in ``sys.modules`` of a fresh interpreter after ``code``."""
    proc = subprocess.run([sys.executable, "-c", PROBE.format(code=code, heavy=HEAVY)],
                          capture_output=True, text=True, cwd=cwd, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.splitlines()[-1])


def test_import_quadsim_loads_no_heavy_library(tmp_path: Path) -> None:
    # numpy too: the package's first import is the version and the lazy names only
    assert _loaded("import quadsim; quadsim.__version__\nassert 'numpy' not in sys.modules",
                   tmp_path) == []
    # the packages whose names are lazy: their model and spec modules load without lxml/Dask
    assert _loaded("import quadsim.orchestrator.ssp.model, quadsim.orchestrator.studies.sweep."
                   "spec", tmp_path) == []


@pytest.mark.parametrize("argv", [["--version"], ["--help"]])
def test_the_command_line_parses_without_a_heavy_library(argv: list[str], tmp_path: Path
                                                         ) -> None:
    code = ("from quadsim.orchestrator.cli import main\n"
            "import contextlib, io\n"
            "with contextlib.redirect_stdout(io.StringIO()), "
            "contextlib.redirect_stderr(io.StringIO()):\n"
            f"    status = main({argv!r})\n"
            "assert status == 0, status\n"
            "assert 'numpy' not in sys.modules and 'ctypes' not in sys.modules")
    assert _loaded(code, tmp_path) == []


def test_the_lazy_names_are_the_same_objects(tmp_path: Path) -> None:
    # every public name of the lazy packages still imports, as the object its module defines
    code = ("import quadsim.orchestrator.ssp as ssp, quadsim.orchestrator.studies.sweep as sw\n"
            "from quadsim.orchestrator.ssp import *\n"
            "from quadsim.orchestrator.studies.sweep import *\n"
            "from quadsim.orchestrator.ssp import read, units\n"
            "from quadsim.orchestrator.studies.sweep import execute, tables\n"
            "assert ssp.read_ssd_file is read.read_ssd and ssp.convert_units is units."
            "convert_units\n"
            "assert sw.run_sweep is execute.run_sweep and sw.read_table is tables.read_table\n"
            "assert all(hasattr(ssp, n) for n in ssp.__all__)\n"
            "assert all(hasattr(sw, n) for n in sw.__all__)\n"
            "import quadsim\n"
            "from quadsim.orchestrator.application import api\n"
            "assert quadsim.simulate is api.simulate and callable(quadsim.read_results)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr


@pytest.mark.native
def test_a_compiled_run_without_plots_loads_no_heavy_library_but_lxml(tmp_path: Path) -> None:
    run = (f"['run', 'basic_thrust', '--compiled', '--stop-time', '0.01', '--no-plots', "
           f"'--quiet', '--output', {str(tmp_path / 'run.csv')!r}]")
    code = ("from quadsim.orchestrator.cli import main\n"
            f"assert main({run}) == 0")
    _loaded(code, tmp_path)  # the first run may build the compiled library (fmpy's headers)
    # lxml reads and checks the SSD against the SSP schema: the one heavy library a run uses
    assert _loaded(code, tmp_path) == ["lxml"]
