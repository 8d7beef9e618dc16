"""The thrust-stand log shipped with the project: a real motor/propeller test of the thesis's
propulsion set (RCbenchmark stand, 2017; BSD-3-Clause, notice in ``data/``).

The scenario ``battery_replay`` replays its motor command and battery current; ``quadsim
identify`` fits the thesis's motor and propeller constants to it (:mod:`quadsim.analysis`).
"""

from __future__ import annotations

import csv
import logging
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import numpy.typing as npt
from quadsim.orchestrator.base.errors import IdentificationError

__all__ = ["IdentificationError", "ThrustStandLog", "DEFAULT_LOG_NAME", "REQUIRED_COLUMNS",
           "default_log_path", "read_log", "GF_TO_KGF", "RPM_TO_RAD_S"]

logger = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]

GF_TO_KGF = 1e-3       # kgf per gram-force
RPM_TO_RAD_S = 2.0 * math.pi / 60.0  # rad/s per rpm (thesis eq. 2.3)

DEFAULT_LOG_NAME = "Continuous_2017-11-01_145046_10inc_0to2000andBack.csv"

#: header text of the columns the identification needs (spec data/README.md), keyed by role
REQUIRED_COLUMNS: dict[str, str] = {
    "time": "Time (s)",
    "torque": "Torque (N·m)",
    "thrust_gf": "Thrust (gf)",
    "voltage": "Voltage (V)",
    "current": "Current (A)",
    "rpm": "Motor Optical Speed (RPM)",
}


@dataclass(frozen=True)
class ThrustStandLog:
    """The columns of a thrust-stand log the identification uses (one value per row).

    Attributes
    ----------
    path : str
        file read
    time : ndarray
        s
    torque : ndarray
        reaction torque, N.m (negative while turning)
    thrust_gf : ndarray
        thrust, gram-force
    voltage, current : ndarray
        battery voltage V and current A at the stand
    rpm : ndarray
        optical rotor speed, rpm
    columns : dict
        every numeric column by header (empty cells NaN)
    """

    path: str
    time: Array
    torque: Array
    thrust_gf: Array
    voltage: Array
    current: Array
    rpm: Array
    columns: dict[str, Array] = field(repr=False, default_factory=dict)

    @property
    def n_rows(self) -> int:
        return int(self.time.size)

    @property
    def omega(self) -> Array:
        """Rotor speed, rad/s."""
        return self.rpm * RPM_TO_RAD_S

    @property
    def thrust_kgf(self) -> Array:
        """Thrust, kgf."""
        return self.thrust_gf * GF_TO_KGF

    def rows(self, sl: slice) -> "ThrustStandLog":
        """The same log restricted to a row slice."""
        return ThrustStandLog(self.path, self.time[sl], self.torque[sl], self.thrust_gf[sl],
                              self.voltage[sl], self.current[sl], self.rpm[sl],
                              {k: v[sl] for k, v in self.columns.items()})


def default_log_path() -> Path:
    """Path of the packaged thrust-stand log (importlib.resources)."""
    res = resources.files("quadsim.orchestrator.application").joinpath("data", DEFAULT_LOG_NAME)
    return Path(str(res))


def _to_float(cell: str) -> float:
    cell = cell.strip()
    if not cell:
        return math.nan
    try:
        return float(cell)
    except ValueError:
        return math.nan


def read_log(path: str | Path | None = None) -> ThrustStandLog:
    """Read a thrust-stand CSV (UTF-8, optional byte-order mark, one header row).

    Parameters
    ----------
    path : str or Path, optional
        CSV file; default the packaged log

    Returns
    -------
    ThrustStandLog
        empty cells are NaN; text columns become NaN

    Raises
    ------
    IdentificationError
        file missing, empty, or without a required column (the message names both)
    """
    path = Path(path) if path is not None else default_log_path()
    try:
        with open(path, encoding="utf-8-sig", newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise IdentificationError(f"{path}: cannot read the log ({exc})") from exc
    if not rows:
        raise IdentificationError(f"{path}: empty file, no header row")
    header = [h.strip() for h in rows[0]]
    index = {name: k for k, name in enumerate(header) if name}
    for role, name in REQUIRED_COLUMNS.items():
        if name not in index:
            raise IdentificationError(f"{path}: missing required column '{name}' ({role})")
    data = rows[1:]
    columns: dict[str, Array] = {}
    for name, k in index.items():
        columns[name] = np.array([_to_float(r[k]) if k < len(r) else math.nan for r in data],
                                 dtype=float)
    get = {role: columns[name] for role, name in REQUIRED_COLUMNS.items()}
    logger.debug("read %d rows from %s", len(data), path)
    return ThrustStandLog(str(path), get["time"], get["torque"], get["thrust_gf"],
                          get["voltage"], get["current"], get["rpm"], columns)


