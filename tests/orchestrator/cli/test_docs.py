"""The documentation's generated parts (``python -m quadsim.orchestrator.cli.docs``) match the code.

Regenerate with that command after changing a scenario, an FMU's variables or the command line.
"""

from __future__ import annotations

import math

import pytest

from quadsim.orchestrator.cli import docs


def test_generated_pages_are_up_to_date() -> None:
    # exact: the text is a pure function of the code (no run, no clock)
    assert docs.stale_pages() == []


def test_every_scenario_has_its_picture_from_its_definition() -> None:
    # a scenario added, removed or changed without redrawing its picture
    assert docs.stale_pictures() == []
    from quadsim.orchestrator.application.scenarios import SCENARIOS

    assert sorted(docs.read_manifest()) == sorted(SCENARIOS)


def test_pages_name_every_scenario_fmu_and_command() -> None:
    from quadsim.fmus.build import FMUS
    from quadsim.orchestrator.application.scenarios import SCENARIOS

    scenarios = (docs.DOCS / "scenarios.md").read_text(encoding="utf-8")
    for name in SCENARIOS:
        assert f"### {name}\n" in scenarios and f"images/scenarios/{name}.png" in scenarios, name
    pages = {p: (docs.DOCS / "components" / f"{p}.md").read_text() for p in docs.COMPONENT_PAGES}
    assert sorted(docs.COMPONENT_PAGES.values()) == sorted(FMUS)
    for page, fmu in docs.COMPONENT_PAGES.items():
        assert f"`{fmu}.fmu`" in pages[page]
    cli = (docs.DOCS / "cli.md").read_text(encoding="utf-8")
    for command in ("build", "validate", "scenarios", "run", "export-ssp", "compare", "truth",
                    "sweep", "identify", "tune"):
        assert f"## quadsim {command}\n" in cli, command


def test_render_refuses_a_page_without_markers() -> None:
    with pytest.raises(ValueError, match="x.md has no <!-- cli:begin -->"):
        docs.render("no markers", {"cli": lambda: ""}, "x.md")
    assert docs.render("a\n<!-- t:begin -->\nold\n<!-- t:end -->\n", {"t": lambda: "new"}) == \
        "a\n<!-- t:begin -->\nnew\n<!-- t:end -->\n"


@pytest.mark.native
def test_pictures_show_what_the_scenarios_give_now() -> None:
    """Each picture's traces (minimum, maximum, final value of every plotted column) against a
    run of its scenario now, on the compiled twins. Tolerance: the manifest keeps 6 significant
    digits, so a relative 1e-5 (plus 1e-9 absolute for values at zero) is what rounding allows;
    a model change that moves a trace by more than that makes the picture stale."""
    manifest = docs.read_manifest()
    moved = []
    for name, entry in manifest.items():
        now = docs.summary(docs.picture_run(name))
        assert sorted(now) == sorted(entry["summary"]), name
        for column, values in entry["summary"].items():
            for a, b in zip(values, now[column]):
                if not math.isclose(a, b, rel_tol=1e-5, abs_tol=1e-9):
                    moved.append(f"{name} {column}: {a} -> {b}")
    assert not moved, "redraw with python -m quadsim.orchestrator.cli.docs --images all:\n" + \
        "\n".join(moved)
