"""Generated parts of the README: the scenario table and the FMU variable tables.

``python -m quadsim.orchestrator.application.docs`` rewrites the text between the ``<!-- NAME:begin -->`` and
``<!-- NAME:end -->`` markers of README.md; a test checks the committed README is up to date.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

README = Path(__file__).resolve().parents[2] / "README.md"


def scenario_table() -> str:
    from quadsim.orchestrator.application.scenarios import DEFAULT, SCENARIOS

    rows = ["| scenario | system | stop | what it runs (thesis source) | thesis figures |",
            "|---|---|---|---|---|"]
    for name, s in SCENARIOS.items():
        default = " (default)" if name == DEFAULT else ""
        rows.append(f"| `{name}`{default} | `ssp/{s.system}.ssd` | {s.stop_time:g} s | "
                    f"{s.description.replace('|', '/')} | {s.figures} |")
    return "\n".join(rows)


def fmu_tables() -> str:
    from quadsim.fmus.docs import render  # generated from the adapters' model descriptions

    return render().strip()


SECTIONS = {"scenarios": scenario_table, "fmus": fmu_tables}


def render(text: str) -> str:
    """``text`` with every generated section replaced."""
    for name, make in SECTIONS.items():
        pattern = re.compile(rf"(<!-- {name}:begin -->\n).*?(<!-- {name}:end -->)", re.S)
        if not pattern.search(text):
            raise ValueError(f"README has no <!-- {name}:begin/end --> markers")
        body = make()
        text = pattern.sub(lambda m: m.group(1) + body + "\n" + m.group(2), text)
    return text


def main(argv: list[str] | None = None) -> int:
    import argparse

    argparse.ArgumentParser(prog="python -m quadsim.orchestrator.application.docs",
                            description="Regenerate the README's scenario and FMU tables "
                            "(between their <!-- ...:begin/end --> markers) from the code."
                            ).parse_args(argv)
    text = README.read_text(encoding="utf-8")
    new = render(text)
    if new != text:
        README.write_text(new, encoding="utf-8")
        sys.stderr.write(f"updated {README}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
