"""Markdown tables of every FMU's inputs, outputs and parameters (``python -m quadsim.fmus.docs``).

The tables are generated from the model descriptions: from the built ``.fmu`` files when a
folder is given (``python -m quadsim.fmus.docs fmus/``), else from the adapters' ``to_xml()`` in-process
(no build needed). Columns: name, unit, start, description. The output goes to stdout; the
component pages of the documentation take them (``python -m quadsim.orchestrator.cli.docs``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Iterable, Sequence
from xml.etree.ElementTree import Element, fromstring

from .build import FMUS

__all__ = ["model_description", "markdown", "main"]

SECTIONS = (("Inputs", "input"), ("Outputs", "output"), ("Parameters", "parameter"))


def model_description(name: str, fmu_dir: Path | None = None) -> Element:
    """The ``modelDescription.xml`` root of FMU ``name`` (built file, or in-process)."""
    if fmu_dir is not None:
        import zipfile

        with zipfile.ZipFile(Path(fmu_dir) / f"{name}.fmu") as zf:
            return fromstring(zf.read("modelDescription.xml"))
    from .adapters import model_description as adapter_description

    return adapter_description(name)


def _cell(text: str | None) -> str:
    return (text or "").replace("|", "\\|").replace("\n", " ")


def markdown(name: str, root: Element) -> str:
    """One ``### name`` section with an inputs, an outputs and a parameters table."""
    lines = [f"### {name}", ""]
    if root.get("description"):
        lines += [root.get("description"), ""]
    variables = root.find("ModelVariables")
    items = {t.get("name"): {i.get("value"): i.get("name") for i in t.iter("Item")}
             for t in root.iter("SimpleType")}
    for title, causality in SECTIONS:
        rows = [sv for sv in variables if sv.get("causality") == causality]
        if not rows:
            lines += [f"{title}: none.", ""]
            continue
        lines += [f"{title}:", "", "| name | unit | start | description |", "|---|---|---|---|"]
        for sv in rows:
            (typed,) = list(sv)
            unit = typed.get("unit") or ("bool" if typed.tag == "Boolean" else
                                         "int" if typed.tag == "Integer" else "")
            start = typed.get("start", "")
            text = sv.get("description") or ""
            if typed.tag == "Enumeration":  # the value and its item name; the items
                unit = "enum"
                named = items.get(typed.get("declaredType"), {})
                start = f"{start} ({named[start]})" if start in named else start
                text += "; " + ", ".join(f"{v} = {n}" for v, n in named.items())
            if causality == "parameter" and sv.get("variability") == "tunable":
                start += " (tunable)"
            lines.append(f"| `{sv.get('name')}` | {_cell(unit)} | {_cell(start)} | "
                         f"{_cell(text)} |")
        lines.append("")
    return "\n".join(lines)


def render(names: Iterable[str] | None = None, fmu_dir: Path | None = None) -> str:
    """The Markdown of every FMU in ``names`` (default: all of :data:`quadsim.fmus.build.FMUS`)."""
    return "\n".join(markdown(n, model_description(n, fmu_dir)) for n in (names or FMUS))


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m quadsim.fmus.docs", description=__doc__.split("\n")[0])
    parser.add_argument("fmu_dir", nargs="?", default=None,
                        help="folder of built FMUs (default: generate in-process)")
    parser.add_argument("--only", nargs="*", choices=list(FMUS))
    args = parser.parse_args(argv)
    sys.stdout.write(render(args.only, Path(args.fmu_dir) if args.fmu_dir else None) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
