"""Params: validation (every field named in the error) and the paper's presets (Sec. 7)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rodlift_drake.params import FIELDS, PARAM_SIZE, Params, paper

BASE = dict(m=0.3, M=1.4, jxy=0.007, jzz=0.001, J=(0.01, 0.01, 0.2), l=0.5, g=9.81)
SCALARS = ("m", "M", "jxy", "jzz", "l", "g")


def make(**changes):
    kwargs = dict(BASE)
    kwargs.update(changes)
    return Params(**kwargs)


@pytest.mark.parametrize("name", SCALARS)
@pytest.mark.parametrize("bad", [0.0, -1.0, math.inf, -math.inf, math.nan])
def test_scalar_field_rejected(name, bad):
    with pytest.raises(ValueError, match=rf"Params\.{name}\b"):
        make(**{name: bad})


@pytest.mark.parametrize("name", SCALARS)
@pytest.mark.parametrize("bad", ["abc", None, [1.0, 2.0]])
def test_scalar_field_not_a_number(name, bad):
    with pytest.raises(ValueError, match=rf"Params\.{name}\b"):
        make(**{name: bad})


@pytest.mark.parametrize("index,entry", [(0, "Jxx"), (1, "Jyy"), (2, "Jzz")])
@pytest.mark.parametrize("bad", [0.0, -0.01, math.inf, math.nan])
def test_J_entry_rejected(index, entry, bad):
    J = list(BASE["J"])
    J[index] = bad
    with pytest.raises(ValueError, match=rf"Params\.{entry}\b"):
        make(J=tuple(J))


@pytest.mark.parametrize("J", [(0.01, 0.01), (0.01, 0.01, 0.2, 0.3), (), [[0.01, 0.01, 0.2]]])
def test_J_wrong_length_or_shape(J):
    with pytest.raises(ValueError, match=r"Params\.J\b"):
        make(J=J)


def test_J_not_iterable():
    with pytest.raises(ValueError, match=r"Params\.J\b"):
        make(J=0.2)


@pytest.mark.parametrize("J", [(0.01, "a", 0.2), "abc", (0.01, True, 0.2)])
def test_J_non_numeric_entry_names_J(J):
    with pytest.raises(ValueError, match=r"Params\.J"):
        make(J=J)


@pytest.mark.parametrize("value", [True, "0.3"])
def test_booleans_and_strings_are_not_numbers(value):
    with pytest.raises(ValueError, match=r"Params\.m\b"):
        make(m=value)


def test_valid_values_are_floats_and_J_a_tuple():
    p = make(m=1, J=np.array([0.1, 0.12, 0.2]))
    assert isinstance(p.m, float) and p.m == 1.0
    assert p.J == (0.1, 0.12, 0.2) and isinstance(p.J, tuple)
    assert all(isinstance(v, float) for v in p.J)


def test_vector_layout_and_roundtrip():
    p = make()
    vec = p.vector()
    assert vec.shape == (PARAM_SIZE,) and len(FIELDS) == PARAM_SIZE
    assert dict(zip(FIELDS, vec, strict=True)) == p.as_dict()
    assert p.as_dict() == {
        "m": 0.3, "M": 1.4, "jxy": 0.007, "jzz": 0.001,
        "Jxx": 0.01, "Jyy": 0.01, "Jzz": 0.2, "l": 0.5, "g": 9.81,
    }  # fmt: skip
    assert Params.from_vector(vec) == p
    with pytest.raises(ValueError, match="9 entries"):
        Params.from_vector(vec[:-1])
    bad = vec.copy()
    bad[7] = -1.0
    with pytest.raises(ValueError, match=r"Params\.l\b"):
        Params.from_vector(bad)


def test_replace_validates_again():
    p = make()
    assert p.replace(l=0.9).l == 0.9
    with pytest.raises(ValueError, match=r"Params\.M\b"):
        p.replace(M=0.0)
    with pytest.raises(ValueError, match=r"Params\.g\b"):
        p.replace(g=math.nan)


def test_from_mapping():
    p = Params.from_mapping({k: v for k, v in BASE.items() if k != "g"})
    assert p == make()
    assert Params.from_mapping({"l": 0.9}, base=p).l == 0.9
    with pytest.raises(ValueError, match="unknown parameter key.*'mass'"):
        Params.from_mapping({"mass": 1.0}, base=p)
    with pytest.raises(ValueError, match="missing parameter key.*'jzz'"):
        Params.from_mapping({k: v for k, v in BASE.items() if k != "jzz"})
    with pytest.raises(ValueError, match=r"Params\.jxy\b"):
        Params.from_mapping({"jxy": -1.0}, base=p)


def test_frozen():
    p = make()
    with pytest.raises(AttributeError):
        p.m = 2.0  # type: ignore[misc]


@pytest.mark.parametrize(
    "system,l,gamma", [("manipulator", 0.5, 1.113333), ("slung", 0.9, 1.034979)]
)
def test_paper_presets(system, l, gamma):
    p = paper(system)
    assert (p.m, p.M, p.jxy, p.jzz, p.J, p.l, p.g) == (
        0.3, 1.4, 0.007, 0.001, (0.01, 0.01, 0.2), l, 9.81,
    )  # fmt: skip
    assert p.gamma == pytest.approx(gamma, abs=5e-7)
    expected = 1.0 + p.jxy / (p.m * p.l**2) * (p.m + p.M) / p.M
    assert p.gamma == pytest.approx(expected, rel=1e-15)
    # The paper's UAV inertia violates the triangle inequality (PITFALLS.md).
    assert p.J[2] > p.J[0] + p.J[1]


def test_paper_unknown_system():
    with pytest.raises(ValueError, match="system must be one of"):
        paper("quadrotor")
