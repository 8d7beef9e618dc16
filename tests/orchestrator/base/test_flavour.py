"""One word for what runs the components: :class:`Flavour`, its older spellings (the keyword
booleans of ``simulate``, ``fmi`` in a sweep spec, ``in_process`` in a results file's
metadata) mapped onto it, and two at once refused."""

from __future__ import annotations

import pytest
from quadsim.orchestrator.application.assemble import assemble
from quadsim.orchestrator.base.errors import ScenarioError
from quadsim.orchestrator.base.flavour import Flavour, resolve_flavour


def test_parse_takes_the_values_and_lists_them_when_wrong() -> None:
    for f in Flavour:
        assert Flavour.parse(f.value) is f and Flavour.parse(f) is f
        assert str(f) == f.value == f"{f}"
    assert Flavour.parse("fmi") is Flavour.PYTHONFMU
    with pytest.raises(ScenarioError) as err:
        Flavour.parse("cuda")
    message = str(err.value)
    assert "\n" not in message and "'cuda'" in message
    assert all(f.value in message for f in Flavour)


def test_the_older_booleans_map_onto_the_flavour() -> None:
    assert resolve_flavour() is Flavour.PYTHONFMU
    assert resolve_flavour(in_process=True) is Flavour.IN_PROCESS
    assert resolve_flavour(native=True) is Flavour.NATIVE
    assert resolve_flavour(compiled=True) is Flavour.COMPILED
    assert resolve_flavour("compiled", compiled=True) is Flavour.COMPILED
    with pytest.raises(ScenarioError, match="choose one"):
        resolve_flavour(in_process=True, compiled=True)
    with pytest.raises(ScenarioError, match="contradicts"):
        resolve_flavour("native", in_process=True)


@pytest.mark.parametrize("kwargs", [{"flavour": "in-process"}, {"in_process": True},
                                    {"flavour": Flavour.IN_PROCESS}])
def test_assemble_takes_either_spelling(kwargs: dict) -> None:
    plan = assemble("closed_loop", stop_time=0.01, **kwargs)
    assert plan.flavour is Flavour.IN_PROCESS and plan.in_process
    assert plan.adapters and not plan.fmus


def test_assemble_refuses_two_flavours_at_once() -> None:
    with pytest.raises(ScenarioError, match="choose one"):
        assemble("closed_loop", stop_time=0.01, in_process=True, compiled=True)
    with pytest.raises(ScenarioError, match="unknown flavour"):
        assemble("closed_loop", stop_time=0.01, flavour="gpu")


def test_the_metadata_says_the_flavour_and_older_files_still_read() -> None:
    from quadsim.orchestrator.cosim.recorders import metadata_flavour, run_metadata

    meta = run_metadata(assemble("closed_loop", stop_time=0.01, flavour="in-process"))
    assert meta["flavour"] == "in-process" and "in_process" not in meta
    assert all("transport" not in m for m in meta["fmus"].values())
    assert metadata_flavour({"in_process": True})["flavour"] == "in-process"
    assert metadata_flavour({"in_process": False,
                             "fmus": {"plant": {"transport": "FMI"}}})["flavour"] == "pythonfmu"
    assert metadata_flavour({"flavour": "compiled", "in_process": False})["flavour"] == "compiled"
    assert "flavour" not in metadata_flavour({"scenario": "x"})  # a ground truth, say


@pytest.mark.parametrize("word,expected", [("fmi", "pythonfmu"), ("pythonfmu", "pythonfmu"),
                                           ("native", "native"), ("compiled", "compiled"),
                                           ("in-process", "in-process"), ("auto", "auto")])
def test_a_sweep_spec_names_the_flavour(word: str, expected: str) -> None:
    from quadsim.orchestrator.studies.sweep.spec import parse_spec

    spec = parse_spec({"name": "s", "path": word, "parameters": {"controller.Kp_z": [4.0]}})
    assert spec.path == expected


def test_a_sweep_spec_refuses_an_unknown_path() -> None:
    from quadsim.orchestrator.base.errors import SpecError
    from quadsim.orchestrator.studies.sweep.spec import PATHS, parse_spec

    with pytest.raises(SpecError) as err:
        parse_spec({"name": "s", "path": "gpu", "parameters": {"controller.Kp_z": [4.0]}})
    assert all(p in str(err.value) for p in PATHS)


def test_a_renamed_path_keeps_the_run_ids_of_older_studies() -> None:
    from quadsim.orchestrator.studies.sweep.expansion import run_id
    from quadsim.orchestrator.studies.sweep.spec import parse_spec

    def spec(word: str):
        return parse_spec({"name": "s", "path": word, "parameters": {"controller.Kp_z": [4.0]}})

    values = {"controller.Kp_z": 4.0}
    assert run_id(spec("fmi"), values) == run_id(spec("pythonfmu"), values)
    assert run_id(spec("fmi"), values) != run_id(spec("native"), values)
