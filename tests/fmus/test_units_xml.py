"""quadsim.fmus._units: unit strings -> FMI BaseUnit exponents and factors (exact for these units)."""

import math

import pytest

from quadsim.fmus._units import BASE_NAMES, UnitSyntaxError, base_unit


def exps(**kw):
    return tuple(kw.get(n, 0) for n in BASE_NAMES)


@pytest.mark.parametrize("unit, factor, exponents", [
    ("1", 1.0, exps()),
    ("m/s2", 1.0, exps(m=1, s=-2)),
    ("kg.m2", 1.0, exps(kg=1, m=2)),
    ("N.m.s/rad", 1.0, exps(kg=1, m=2, s=-1, rad=-1)),
    ("V.s/rad", 1.0, exps(kg=1, m=2, s=-2, A=-1, rad=-1)),
    ("N.m/A", 1.0, exps(kg=1, m=2, s=-2, A=-1)),
    ("Ohm", 1.0, exps(kg=1, m=2, s=-3, A=-2)),
    ("H", 1.0, exps(kg=1, m=2, s=-2, A=-2)),
    ("A.h", 3600.0, exps(A=1, s=1)),
    ("kgf/(rad/s)2", 9.80665, exps(kg=1, m=1, s=0, rad=-2)),
    ("N.m/(rad/s)2", 1.0, exps(kg=1, m=2, rad=-2)),
    ("1/h", 1.0 / 3600.0, exps(s=-1)),
])
def test_base_unit(unit, factor, exponents):
    bu = base_unit(unit)
    assert bu.exponents == exponents
    # factors are products of at most three exact table entries: 1 ulp-level agreement
    assert math.isclose(bu.factor, factor, rel_tol=1e-15)


def test_unknown_symbol_and_syntax():
    assert base_unit("furlong/s") is None  # declared without BaseUnit, not an error
    with pytest.raises(UnitSyntaxError):
        base_unit("m/(s")
    with pytest.raises(UnitSyntaxError):
        base_unit("m//s")
