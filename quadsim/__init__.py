"""quadsim: the Ferry (2017) quadcopter as FMI 2.0 co-simulation components.

One installed package with four layers that import one way::

    quadsim.components   <- quadsim.fmus   <- quadsim.orchestrator (ssp, cosim, studies, cli)
                                              quadsim.analysis

The folders of the repository (``components/``, ``fmus/``, ``orchestrator/``, ``analysis/``,
``ssp/``) are these packages; ``pyproject.toml`` maps them under the one name ``quadsim``.

Most users need two calls::

    import quadsim
    results = quadsim.simulate("closed_loop", stop_time=10.0, output="run.parquet")
    df = quadsim.read_results("run.parquet")   # pandas DataFrame, df.attrs["units"]
"""

from __future__ import annotations

from typing import Any

__all__ = ["__version__", "simulate", "run_scenario", "read_results"]


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("quadsim")
    except PackageNotFoundError:  # a source tree that was not installed
        return "0+unknown"


__version__ = _version()


def __getattr__(name: str) -> Any:
    # the orchestrator is imported on first use: `import quadsim.components` stays light
    if name in ("simulate", "run_scenario"):
        from .orchestrator.application import api

        return getattr(api, name)
    if name == "read_results":
        from .orchestrator.cosim.recorders import read_results

        return read_results
    raise AttributeError(f"module 'quadsim' has no attribute {name!r}")
