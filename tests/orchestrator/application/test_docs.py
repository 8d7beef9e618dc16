"""The README's generated sections (scenario table, FMU variables) match the code."""

from __future__ import annotations

from quadsim.orchestrator.application import docs


def test_readme_generated_sections_are_up_to_date() -> None:
    text = docs.README.read_text(encoding="utf-8")
    # regenerate with `python -m quadsim.orchestrator.application.docs` after changing a scenario or an FMU
    assert docs.render(text) == text


def test_readme_names_every_scenario_and_fmu() -> None:
    from quadsim.fmus.build import FMUS
    from quadsim.orchestrator.application.scenarios import SCENARIOS

    text = docs.README.read_text(encoding="utf-8")
    for name in SCENARIOS:
        assert f"`{name}`" in text, name
    for name in FMUS:
        assert f"`{name}.fmu`" in text, name
