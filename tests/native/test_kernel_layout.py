"""The ctypes mirrors of loop.c's structs are checked against the sizes and offsets the library
exports (``qs_layout``): a mirror that disagrees is refused at load, naming struct and field."""

from __future__ import annotations

import ctypes

import pytest

from quadsim.orchestrator.cosim import compiled
from quadsim.orchestrator.cosim.compiled import (MIRRORS, CompileError, QsModel, RunArgs, Unit,
                                                 check_layout, library)

pytestmark = pytest.mark.native


def _with_fields(base: type[ctypes.Structure], fields: list) -> type[ctypes.Structure]:
    return type(f"Wrong{base.__name__}", (ctypes.Structure,), {"_fields_": fields})


def test_the_mirrors_match_the_library() -> None:
    lib = library(False)
    check_layout(lib, MIRRORS)  # what library() did when it loaded
    assert set(MIRRORS) == {"qs_model", "qs_unit", "qs_run_args"}
    assert MIRRORS["qs_unit"] is Unit and MIRRORS["qs_model"] is QsModel


def test_two_swapped_fields_are_refused_naming_the_struct_and_the_field() -> None:
    fields = list(Unit._fields_)
    i = [f[0] for f in fields].index("dirty")
    fields[i], fields[i + 1] = fields[i + 1], fields[i]  # time before dirty
    with pytest.raises(CompileError, match=r"struct qs_unit \(WrongUnit\) disagrees with loop\.c "
                                           r"on field time: offset \d+, size 8 in Python, "
                                           r"offset \d+, size 8 in C"):
        check_layout(library(False), {"qs_unit": _with_fields(Unit, fields)})


def test_a_field_of_the_wrong_size_and_a_missing_field_are_refused() -> None:
    wrong = [(n, ctypes.c_int) if n == "n_units" else (n, t) for n, t in RunArgs._fields_]
    with pytest.raises(CompileError, match="qs_run_args .* on field n_units"):
        check_layout(library(False), {"qs_run_args": _with_fields(RunArgs, wrong)})
    with pytest.raises(CompileError, match="qs_model .* disagree on field check_step"):
        check_layout(library(False), {"qs_model": _with_fields(QsModel, QsModel._fields_[:-1])})


def test_the_library_refuses_to_load_with_a_wrong_mirror(monkeypatch) -> None:
    fields = [f for f in Unit._fields_ if f[0] != "time"]
    monkeypatch.setattr(compiled, "MIRRORS", {**MIRRORS, "qs_unit": _with_fields(Unit, fields)})
    monkeypatch.setattr(compiled, "_LIBS", {})  # load afresh (the built file is cached)
    with pytest.raises(CompileError, match="struct qs_unit .* field time"):
        library(False)
