"""The generated parts of the documentation site: ``python -m quadsim.orchestrator.cli.docs``.

One command regenerates, from the code, everything of ``docs/`` that is not written by hand:

- the scenario table of ``docs/scenarios.md`` and one picture of each scenario,
  ``docs/images/scenarios/<name>.png``, drawn from a real run on the compiled twins (the
  scenario's whole flight, every 10th row), with ``docs/images/scenarios/manifest.json``: what
  each picture was made from (the scenario's definition and a summary of the plotted traces);
- each component page's variable table (``docs/components/<name>.md``), from the FMUs' model
  descriptions;
- the command-line reference ``docs/cli.md``, from the argparse parser.

The text sits between ``<!-- NAME:begin -->`` and ``<!-- NAME:end -->`` markers; everything else
of a page is written by hand. A picture is redrawn when its scenario's definition changed or its
file is missing (``--images all`` redraws every one, ``--images none`` none). ``--check`` writes
nothing and exits 1 when any generated part is out of date (tests/orchestrator/cli/test_docs.py).

This module is in the command-line layer because the command-line reference reads the parser;
the scenario and variable tables come from the layers below.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
import sys
from pathlib import Path
from typing import Any, Callable, Iterator

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
IMAGES = DOCS / "images" / "scenarios"
MANIFEST = IMAGES / "manifest.json"
#: component page -> the FMU whose variables it lists
COMPONENT_PAGES = {"plant": "Plant", "motor": "Motor", "battery": "Battery", "sensor": "Sensor",
                   "controller": "Controller", "pilot": "Pilot", "wind": "Wind"}
#: rows kept for a picture (every n-th macro step)
PICTURE_EVERY = 10
#: significant digits of the manifest's trace summaries
SUMMARY_DIGITS = 6


# -- the scenario table -----------------------------------------------------------------------

def scenario_table() -> str:
    """The Markdown table of every scenario, each with its picture."""
    from quadsim.orchestrator.application.scenarios import DEFAULT, SCENARIOS

    rows = ["| scenario | system | stop | what it runs (thesis source) | thesis figures |",
            "|---|---|---|---|---|"]
    for name, s in SCENARIOS.items():
        default = " (default)" if name == DEFAULT else ""
        rows.append(f"| [`{name}`](#{name}){default} | `ssp/{s.system}.ssd` | "
                    f"{s.stop_time:g} s | {s.description.replace('|', '/')} | {s.figures} |")
    rows.append("")
    for name, s in SCENARIOS.items():
        rows += [f"### {name}", "", f"`quadsim run {name}`: {s.stop_time:g} s of "
                 f"`ssp/{s.system}.ssd`; {s.figures}.", "",
                 f"![{name}](images/scenarios/{name}.png)", ""]
    return "\n".join(rows).rstrip()


# -- the variable tables ----------------------------------------------------------------------

def variable_table(fmu: str) -> str:
    """The inputs, outputs and parameters of FMU ``fmu`` (its model description)."""
    from quadsim.fmus.docs import markdown, model_description

    text = markdown(fmu, model_description(fmu)).strip()
    lines = text.split("\n")
    if lines and lines[0].startswith("### "):  # the page has its own title
        lines = lines[1:]
    body = "\n".join(lines).strip()
    return re.sub(r"^(Inputs|Outputs|Parameters):$", r"### \1", body, flags=re.M)


# -- the command-line reference ---------------------------------------------------------------

def _cell(text: str) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def _argument_rows(parser: argparse.ArgumentParser) -> list[str]:
    rows = ["| argument | meaning | default |", "|---|---|---|"]
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        if action.help == argparse.SUPPRESS:
            continue
        if action.option_strings:
            name = ", ".join(action.option_strings)
            if action.nargs != 0:
                metavar = action.metavar or (action.dest.upper() if not action.choices else
                                             "{" + ",".join(map(str, action.choices)) + "}")
                name += f" {metavar if isinstance(metavar, str) else ' '.join(metavar)}"
        else:
            name = action.metavar or action.dest
            if isinstance(name, tuple):
                name = " ".join(name)
        default = action.default
        shown = "" if default in (None, False, argparse.SUPPRESS) or action.nargs == 0 \
            else f"`{default}`"
        helptext = (action.help or "") % {"default": default, "prog": parser.prog} \
            if action.help and "%(" in action.help else (action.help or "")
        rows.append(f"| `{_cell(name)}` | {_cell(helptext)} | {_cell(shown)} |")
    return rows if len(rows) > 2 else ["No arguments."]


def _subcommands(parser: argparse.ArgumentParser) -> Iterator[tuple[str, str,
                                                                     argparse.ArgumentParser]]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help or "" for a in action._choices_actions}
            for name, sub in action.choices.items():
                yield name, helps.get(name, ""), sub


def cli_reference() -> str:
    """Every subcommand of ``quadsim`` with its arguments, from the parser itself."""
    from quadsim.orchestrator.cli import EXIT_CODES_HELP, build_parser

    parser = build_parser()
    out = ["Generated from the parser (`quadsim COMMAND --help` prints the same).", "",
           "## quadsim", "", _cell(parser.description or ""), "", *_argument_rows(parser), "",
           "```text", EXIT_CODES_HELP, "```", ""]
    for name, summary, sub in _subcommands(parser):
        out += [f"## quadsim {name}", ""]
        if summary:
            out += [_cell(summary), ""]
        if sub.description and _cell(sub.description) != _cell(summary):
            out += [_cell(sub.description), ""]
        out += [*_argument_rows(sub), ""]
        if sub.epilog:
            out += ["```text", sub.epilog.strip("\n"), "```", ""]
    return "\n".join(out).rstrip()


# -- the pages and their markers --------------------------------------------------------------

def sections() -> dict[Path, dict[str, Callable[[], str]]]:
    """page -> {marker name -> the function that makes its text}."""
    out: dict[Path, dict[str, Callable[[], str]]] = {
        DOCS / "scenarios.md": {"scenarios": scenario_table},
        DOCS / "cli.md": {"cli": cli_reference}}
    for page, fmu in COMPONENT_PAGES.items():
        out[DOCS / "components" / f"{page}.md"] = {"variables": lambda f=fmu: variable_table(f)}
    return out


def render(text: str, makers: dict[str, Callable[[], str]], page: str = "page") -> str:
    """``text`` with every generated section of ``makers`` replaced."""
    for name, make in makers.items():
        pattern = re.compile(rf"(<!-- {name}:begin -->\n).*?(<!-- {name}:end -->)", re.S)
        if not pattern.search(text):
            raise ValueError(f"{page} has no <!-- {name}:begin --> ... <!-- {name}:end --> markers")
        body = make()
        text = pattern.sub(lambda m: m.group(1) + body + "\n" + m.group(2), text)
    return text


def stale_pages() -> list[Path]:
    """The pages whose generated text differs from what the code gives now."""
    stale = []
    for page, makers in sections().items():
        text = page.read_text(encoding="utf-8")
        if render(text, makers, page.name) != text:
            stale.append(page)
    return stale


# -- the scenario pictures --------------------------------------------------------------------

def definition(scenario: Any) -> str:
    """A digest of what a scenario runs (its fields; a callable by its qualified name)."""
    fields = {}
    for key, value in sorted(vars(scenario).items()):
        fields[key] = (getattr(value, "__qualname__", repr(value)) if callable(value)
                       else repr(value))
    return hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()[:16]


#: the panels a picture may have: title, unit, the column a run must have for the panel, the
#: columns drawn (a leading "-" negates: the NED altitude is drawn up)
PANELS = (
    ("altitude", "m", "plant.z", ("-pilot.z_ref", "-plant.z")),
    ("attitude", "rad", "plant.phi", ("plant.phi", "plant.theta", "plant.psi")),
    ("position", "m", "plant.x", ("plant.x", "plant.y")),
    ("rotor speed", "rad/s", "", ("motor1.omega", "motor2.omega", "motor3.omega",
                                  "motor4.omega", "motor.omega")),
    ("motor current", "A", "", ("motor1.current", "motor.current")),
    ("battery", "V", "battery.v_batt", ("battery.v_batt",)),
    ("gyro", "rad/s", "imu.gyro_phi_dot", ("imu.gyro_phi_dot", "imu.gyro_theta_dot")),
    ("accelerometer", "m/s2", "imu.accel_x", ("imu.accel_x", "imu.accel_z")),
    ("filter attitude", "rad", "imu.phi_cf", ("imu.phi_cf", "imu.theta_cf")),
    ("speed command", "rad/s", "controller.omega_cmd_1", ("controller.omega_cmd_1",
                                                          "controller.omega_cmd_3")),
    ("pilot", "1", "pilot.throttle", ("pilot.throttle", "pilot.stick_yaw")),
    ("wind", "m/s", "wind.wind_x", ("wind.wind_x", "wind.wind_y", "wind.wind_z")),
)


def _trace(res: Any, column: str) -> Any:
    sign = -1.0 if column.startswith("-") else 1.0
    return sign * res[column.lstrip("-")]


def panels(res: Any) -> list[tuple[str, str, list[str]]]:
    """The (at most four) panels of a run's picture: those whose columns the run has."""
    names = set(res.dtype.names)
    out = []
    for title, unit, needs, columns in PANELS:
        present = [c for c in columns if c.lstrip("-") in names]
        if present and (not needs or needs in names):
            out.append((title, unit, present))
    return out[:4]


def picture_run(name: str) -> Any:
    """The run a picture is drawn from: the whole scenario on the compiled twins."""
    from quadsim.orchestrator.application.api import simulate

    return simulate(name, flavour="compiled", record_every=PICTURE_EVERY)


def summary(res: Any) -> dict[str, list[float]]:
    """Per plotted trace: minimum, maximum and final value, to ``SUMMARY_DIGITS`` digits."""
    import numpy as np

    out = {}
    for _, _, columns in panels(res):
        for c in columns:
            v = np.asarray(_trace(res, c), dtype=float)
            out[c] = [float(f"{x:.{SUMMARY_DIGITS}g}") for x in (v.min(), v.max(), v[-1])]
    return out


def draw(name: str, res: Any, path: Path) -> None:
    """A small PNG of a run: up to four panels over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    chosen = panels(res)
    rows, cols = (1, len(chosen)) if len(chosen) <= 2 else (2, 2)
    fig, axes = plt.subplots(rows, cols, figsize=(8, 2.4 * rows + 0.4), dpi=72, squeeze=False)
    for ax, (title, unit, columns) in zip(axes.flat, chosen):
        for c in columns:
            ax.plot(res["time"], _trace(res, c), lw=1.0, label=c)
        ax.set_ylabel(f"{title} [{unit}]", fontsize=8)
        ax.set_xlabel("time [s]", fontsize=8)
        ax.legend(fontsize=6, loc="best")
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(chosen):]:
        ax.set_visible(False)
    fig.suptitle(f"{name} (compiled twins)", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, metadata={"Software": None})
    plt.close(fig)


def read_manifest() -> dict[str, Any]:
    return json.loads(MANIFEST.read_text(encoding="utf-8")) if MANIFEST.exists() else {}


def stale_pictures() -> list[str]:
    """Scenarios whose picture is missing or was drawn from another definition."""
    from quadsim.orchestrator.application.scenarios import SCENARIOS

    manifest = read_manifest()
    return [name for name, s in SCENARIOS.items()
            if not (IMAGES / f"{name}.png").exists()
            or manifest.get(name, {}).get("definition") != definition(s)]


def update_pictures(which: str = "stale") -> list[str]:
    """Redraw the pictures (``"stale"``, ``"all"`` or ``"none"``); returns the names drawn."""
    from quadsim.orchestrator.application.scenarios import SCENARIOS

    names = {"all": list(SCENARIOS), "stale": stale_pictures(), "none": []}[which]
    manifest = {k: v for k, v in read_manifest().items() if k in SCENARIOS}
    for name in names:
        res = picture_run(name)
        draw(name, res, IMAGES / f"{name}.png")
        manifest[name] = {"definition": definition(SCENARIOS[name]), "summary": summary(res)}
        sys.stderr.write(f"drew {IMAGES / (name + '.png')}\n")
    if names:
        MANIFEST.write_text(json.dumps(dict(sorted(manifest.items())), indent=1) + "\n",
                            encoding="utf-8")
    return names


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m quadsim.orchestrator.cli.docs",
        description="Regenerate the documentation's generated parts from the code: the "
        "scenario table and pictures, the component variable tables, the CLI reference.")
    parser.add_argument("--images", choices=("stale", "all", "none"), default="stale",
                        help="which scenario pictures to redraw (default: missing or stale)")
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 when a generated part is out of date")
    args = parser.parse_args(argv)
    if args.check:
        problems = [str(p) for p in stale_pages()] + [f"picture of {n}" for n in
                                                      stale_pictures()]
        for p in problems:
            sys.stderr.write(f"out of date: {p}\n")
        return 1 if problems else 0
    for page, makers in sections().items():
        text = page.read_text(encoding="utf-8")
        new = render(text, makers, page.name)
        if new != text:
            page.write_text(new, encoding="utf-8")
            sys.stderr.write(f"updated {page}\n")
    update_pictures(args.images)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
