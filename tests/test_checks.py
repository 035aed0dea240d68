"""The shared validators of :mod:`auv_current_env.checks`: what each accepts, what it returns and the message it
raises (parameter named, what is allowed, the value given, bounded)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from auv_current_env import checks
from auv_current_env.io import MAX_REPR


@pytest.mark.parametrize("value", [0, 1, -3, 1.5, np.int64(2), np.float32(0.25), np.uint8(7), math.inf, math.nan])
def test_is_real_accepts_ints_and_floats(value):
    assert checks.is_real(value)


@pytest.mark.parametrize("value", [True, False, np.bool_(True), "1.5", b"1", 1j, None, [1.0], np.array(1.0)])
def test_is_real_refuses_the_rest(value):
    assert not checks.is_real(value)


@pytest.mark.parametrize("value, expected", [(1.0, True), (10**400, False), (math.inf, False), (math.nan, False),
                                             (np.float64(-2), True), (True, False)])
def test_is_finite_real(value, expected):
    assert checks.is_finite_real(value) is expected


@pytest.mark.parametrize("value, expected", [(3, True), (np.int32(3), True), (True, False), (3.0, False),
                                             ("3", False)])
def test_is_integer(value, expected):
    assert checks.is_integer(value) is expected


@pytest.mark.parametrize("value, expected", [(True, True), ([1, [2, np.bool_(False)]], True),
                                             (np.array([True, False]), True), ([1, 2], False), (np.zeros(2), False),
                                             ("true", False)])
def test_holds_bool(value, expected):
    assert checks.holds_bool(value) is expected


def test_finite_returns_a_python_float_of_the_same_value():
    for value in (3, np.float32(0.1), np.int64(-7), 1e300):
        out = checks.finite("x", value)
        assert type(out) is float and out == float(value)


@pytest.mark.parametrize("call, message", [
    (lambda: checks.finite("x0", math.nan), "x0 must be a finite number, got nan"),
    (lambda: checks.finite("x0", math.inf, "m"), r"x0 must be a finite number \[m\], got inf"),
    (lambda: checks.finite("x0", True), "x0 must be a finite number, got True"),
    (lambda: checks.finite("x0", "1.5"), "x0 must be a finite number, got '1.5'"),
    (lambda: checks.finite("x0", 10**400), "x0 must be a finite number, got 1000"),
    (lambda: checks.positive("speed", -0.5, "m/s"), "speed must be a finite number > 0 m/s, got -0.5"),
    (lambda: checks.positive("speed", 0.0), r"speed must be a finite number > 0, got 0\.0$"),
    (lambda: checks.non_negative("depth", -1, "m"), "depth must be a finite number >= 0 m, got -1"),
    (lambda: checks.finite("shaping", 1e300, at_least=0, at_most=1e3),
     r"shaping must be a finite number >= 0 and <= 1000, got 1e\+300"),
    (lambda: checks.finite("dt", 0.2, "s", above=0, below=0.1), "dt must be a finite number > 0 s and < 0.1 s"),
    (lambda: checks.finite("f", 2, at_most=0.1 + 0.2), r"f must be a finite number <= 0\.30000000000000004, got 2"),
])
def test_finite_messages(call, message):
    with pytest.raises(ValueError, match=message):
        call()


@pytest.mark.parametrize("kwargs, value, ok", [
    ({"above": 0}, 0.0, False), ({"at_least": 0}, 0.0, True), ({"below": 1}, 1.0, False),
    ({"at_most": 1}, 1.0, True), ({"above": 0, "at_most": 1}, 0.5, True), ({"above": 0, "at_most": 1}, 1.5, False),
])
def test_finite_bounds_strict_and_inclusive(kwargs, value, ok):
    if ok:
        assert checks.finite("v", value, **kwargs) == value
    else:
        with pytest.raises(ValueError, match="v must be a finite number"):
            checks.finite("v", value, **kwargs)


def test_finite_refuses_two_lower_bounds():
    with pytest.raises(TypeError, match="at most one lower bound"):
        checks.finite("v", 1.0, above=0, at_least=0)


def test_message_is_bounded():
    with pytest.raises(ValueError) as info:
        checks.finite("v", "x" * 100_000)
    assert len(str(info.value)) < MAX_REPR + 60
    with pytest.raises(ValueError) as info:
        checks.point("start", [1.0] * 100_000)
    assert len(str(info.value)) < MAX_REPR + 80


@pytest.mark.parametrize("call, message", [
    (lambda: checks.integer("episodes", 0, at_least=1), "episodes must be a positive integer, got 0"),
    (lambda: checks.integer("seed", -1, at_least=0), "seed must be a non-negative integer, got -1"),
    (lambda: checks.integer("n", 2.0, at_least=1), r"n must be a positive integer, got 2\.0"),
    (lambda: checks.integer("n", True), "n must be an integer, got True"),
    (lambda: checks.integer("cpus", 9, at_least=2, at_most=8), "cpus must be an integer >= 2 and <= 8, got 9"),
])
def test_integer_messages(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_integer_returns_a_python_int():
    out = checks.integer("n", np.int64(5), at_least=1)
    assert type(out) is int and out == 5


def test_flag():
    assert checks.flag("steady", np.bool_(True)) is True
    with pytest.raises(ValueError, match="steady must be True or False, got 1"):
        checks.flag("steady", 1)


@pytest.mark.parametrize("value", [(1, 2), [1.5, -2.0], np.array([3.0, 4.0], dtype=np.float32), np.arange(2)])
def test_point_accepts_two_numbers(value):
    out = checks.point("start", value)
    assert out.dtype == np.float64 and out.shape == (2,)
    np.testing.assert_array_equal(out, np.asarray(value, dtype=float))


def test_point_copies_its_input():
    given = np.array([1.0, 2.0])
    out = checks.point("start", given)
    out[0] = 9.0
    assert given[0] == 1.0


@pytest.mark.parametrize("value, shown", [((math.nan, 0), r"\(nan, 0\)"), ((1, 2, 3), r"\(1, 2, 3\)"),
                                          ("ab", "'ab'"), (["1", "2"], r"\['1', '2'\]"), ([1, True], r"\[1, True\]"),
                                          (None, "None"), ([[1, 2]], r"\[\[1, 2\]\]")])
def test_point_refuses(value, shown):
    with pytest.raises(ValueError, match=rf"start must be two finite numbers \(x, y\) in m, got {shown}$"):
        checks.point("start", value)


def test_pair_names_its_meaning():
    assert checks.pair("mean", [0.5, np.int8(-1)], "(u, v) in m/s") == (0.5, -1.0)
    with pytest.raises(ValueError, match=re.escape("mean must be two finite numbers (u, v) in m/s, got (0.1,)")):
        checks.pair("mean", (0.1,), "(u, v) in m/s")



@pytest.mark.parametrize(("value", "optional", "message"), [
    (-1, True, r"s must be None or a non-negative integer, got -1"),
    (1.0, True, r"s must be None or a non-negative integer, got 1\.0"),
    (True, True, r"s must be None or a non-negative integer, got True"),
    ("3", True, r"s must be None or a non-negative integer, got '3'"),
    (None, False, r"s must be a non-negative integer, got None"),
])
def test_seed_refuses_what_a_generator_cannot_take(value, optional, message):
    with pytest.raises(ValueError, match=message):
        checks.seed("s", value, optional=optional)


def test_seed_returns_a_python_int_or_none():
    assert checks.seed("s", None) is None
    out = checks.seed("s", np.int64(7))
    assert out == 7 and type(out) is int
    assert checks.seed("s", 0, optional=False) == 0
