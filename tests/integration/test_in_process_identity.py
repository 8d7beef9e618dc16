"""The in-process fast path equals the FMI path bit for bit (issue 4, item 1).

Both runs go through :func:`quadsim.orchestrator.application.api.simulate` with the same scenario, SSD, parameters
and master; only the transport differs (fmpy + pythonfmu C wrapper vs the adapter classes called
in this process). The CSV files they write are compared byte for byte, for both exchange
algorithms (and the ``ramp`` coupling, whose sub-steps go through the same transports): any difference in a single float would change at least one character of the
17-significant-digit CSV text.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from quadsim.orchestrator.application.api import simulate

pytestmark = pytest.mark.integration

STOP_TIME = 0.5  # s: 500 macro steps, through the spin-up (every component active)


@pytest.mark.parametrize("algorithm,coupling", [("jacobi", "zoh"), ("gauss-seidel", "zoh"),
                                                ("gauss-seidel", "ramp")])
def test_in_process_csv_equals_fmi_csv(fmu_dir: Path, tmp_path: Path, algorithm: str,
                                       coupling: str) -> None:
    fmi_csv = tmp_path / f"fmi_{algorithm}.csv"
    local_csv = tmp_path / f"local_{algorithm}.csv"
    fmi = simulate("closed_loop", stop_time=STOP_TIME, algorithm=algorithm, fmu_dir=fmu_dir,
                   output=fmi_csv, coupling=coupling)
    local = simulate("closed_loop", stop_time=STOP_TIME, algorithm=algorithm, in_process=True,
                     output=local_csv, coupling=coupling)
    # the run really moved (a comparison of two idle runs would prove nothing): the motors
    # spin up to about 2500 rad/s within 0.5 s (the reference hover speed 2491 rad/s)
    assert fmi["motor1.omega"][-1] > 1000.0
    assert len(fmi) == round(STOP_TIME / 1e-3) + 1
    # exact: same floats, same CSV bytes
    assert fmi.dtype.names == local.dtype.names
    assert np.array_equal(fmi.view(np.float64), local.view(np.float64))
    assert fmi_csv.read_bytes() == local_csv.read_bytes()
    # and the regression check a user would run says the same: zero tolerance passes
    from quadsim.orchestrator.cli import main

    assert main(["compare", str(fmi_csv), str(local_csv), "--tolerance", "0"]) == 0
