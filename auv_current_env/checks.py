"""The one set of input validators: every configuration, constructor and command line checks its numbers here.

Every checker takes the parameter's **name first, then the value** (``positive("speed", speed, "m/s")``), so a
call reads like the message it raises. A checker returns the value in the form the caller keeps (a Python
``float`` or ``int``, a float64 array) and raises one ``ValueError`` whose message names the parameter, states
what is allowed and quotes the value given, bounded by :func:`auv_current_env.io.short_repr` (a value from a
hostile file must not grow the message)::

    speed must be a finite number > 0 m/s, got -0.5
    shaping must be a finite number >= 0 and <= 1000, got 1e+300
    start must be two finite numbers (x, y) in m, got (nan, 0)
    episodes must be a positive integer, got 0

What counts as a number is the same everywhere (:func:`is_real`): a Python or numpy integer or float. A bool is
not one (``True`` where a number belongs is a typo, and ``float(True)`` would pass it as 1), nor is a string
(``float("1.5")`` would parse it), bytes, a complex number or an arbitrary object with ``__float__``. An integer
too large for a float is not finite.

The predicates (:func:`is_real`, :func:`is_finite_real`, :func:`is_integer`, :func:`holds_bool`) are for callers
that raise their own error class or phrase a message of their own (a hyperparameter file names the file too).
"""

from __future__ import annotations

import math

import numpy as np

from auv_current_env.io import short_repr

__all__ = ["is_real", "is_finite_real", "is_integer", "holds_bool", "finite", "positive", "non_negative",
           "integer", "seed", "flag", "point", "pair"]

_REALS = (int, float, np.integer, np.floating)
_BOOLS = (bool, np.bool_)


def is_real(value) -> bool:
    """Whether ``value`` is a real number: a Python or numpy integer or float, not a bool."""
    return isinstance(value, _REALS) and not isinstance(value, _BOOLS)


def is_finite_real(value) -> bool:
    """Whether ``value`` is a real number (:func:`is_real`) that is finite as a float (an integer too large for a
    float is not)."""
    try:
        return is_real(value) and math.isfinite(value)
    except OverflowError:
        return False


def is_integer(value) -> bool:
    """Whether ``value`` is a Python or numpy integer, not a bool."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, _BOOLS)


def holds_bool(value, depth: int = 0) -> bool:
    """Whether ``value`` is a bool or a list / tuple / array holding one (YAML's ``true`` where a number belongs
    would otherwise be read as 1). Nesting deeper than 8 levels is not searched."""
    if isinstance(value, _BOOLS):
        return True
    if isinstance(value, np.ndarray):
        return value.dtype == bool
    if isinstance(value, (list, tuple)) and depth < 8:
        return any(holds_bool(v, depth + 1) for v in value)
    return False


def _bound_text(bound: float) -> str:
    """A bound as written in a message: an integer-valued bound without a fraction, any other at full precision
    when ``:g`` would round it."""
    if isinstance(bound, (int, np.integer)) and not isinstance(bound, _BOOLS):
        return str(int(bound))
    short = f"{bound:g}"
    return short if float(short) == bound else repr(float(bound))


def finite(name: str, value, unit: str = "", *, above: float | None = None, at_least: float | None = None,
           below: float | None = None, at_most: float | None = None) -> float:
    """``value`` as a Python float; ``ValueError`` unless it is a finite real number (:func:`is_real`) within the
    bounds given.

    ``above`` / ``below`` are strict bounds (``>`` / ``<``), ``at_least`` / ``at_most`` inclusive ones (``>=`` /
    ``<=``); give at most one lower and one upper bound. ``unit`` (e.g. ``"m/s"``) follows each bound in the
    message, or the words "a finite number" when there is no bound.
    """
    if above is not None and at_least is not None or below is not None and at_most is not None:
        raise TypeError("finite() takes at most one lower bound (above or at_least) and one upper bound (below or "
                        "at_most)")
    suffix = f" {unit}" if unit else ""
    tests = [(op, bound) for op, bound in ((">", above), (">=", at_least), ("<", below), ("<=", at_most))
             if bound is not None]
    ok = is_finite_real(value)
    if ok:
        number = float(value)
        for op, bound in tests:
            if not (number > bound if op == ">" else number >= bound if op == ">=" else
                    number < bound if op == "<" else number <= bound):
                ok = False
                break
    if not ok:
        allowed = " and ".join(f"{op} {_bound_text(bound)}{suffix}" for op, bound in tests)
        allowed = f" {allowed}" if allowed else (f" [{unit}]" if unit else "")
        raise ValueError(f"{name} must be a finite number{allowed}, got {short_repr(value)}")
    return number


def positive(name: str, value, unit: str = "") -> float:
    """``value`` as a Python float; ``ValueError`` unless it is a finite real number > 0 (``unit`` in the
    message)."""
    return finite(name, value, unit, above=0)


def non_negative(name: str, value, unit: str = "") -> float:
    """``value`` as a Python float; ``ValueError`` unless it is a finite real number >= 0 (``unit`` in the
    message)."""
    return finite(name, value, unit, at_least=0)


def integer(name: str, value, *, at_least: int | None = None, at_most: int | None = None) -> int:
    """``value`` as a Python int; ``ValueError`` unless it is an integer (:func:`is_integer`: not a bool, not a
    float holding an integer) within ``[at_least, at_most]``.

    The message says "a positive integer" for ``at_least=1`` and "a non-negative integer" for ``at_least=0``
    (without an upper bound), else "an integer >= a and <= b".
    """
    ok = is_integer(value) and (at_least is None or value >= at_least) and (at_most is None or value <= at_most)
    if not ok:
        if at_most is None and at_least == 1:
            allowed = "a positive integer"
        elif at_most is None and at_least == 0:
            allowed = "a non-negative integer"
        else:
            bounds = [f"{op} {bound}" for op, bound in ((">=", at_least), ("<=", at_most)) if bound is not None]
            allowed = " ".join(["an integer", " and ".join(bounds)]).strip()
        raise ValueError(f"{name} must be {allowed}, got {short_repr(value)}")
    return int(value)


def seed(name: str, value, *, optional: bool = True) -> int | None:
    """``value`` as a Python int (None stays None when ``optional``); ``ValueError`` unless it is a non-negative
    integer (:func:`is_integer`: not a bool, not a float), the seeds numpy's and Gymnasium's generators take."""
    if value is None and optional:
        return None
    if not (is_integer(value) and value >= 0):
        allowed = "None or a non-negative integer" if optional else "a non-negative integer"
        raise ValueError(f"{name} must be {allowed}, got {short_repr(value)}")
    return int(value)


def flag(name: str, value) -> bool:
    """``value`` as a Python bool; ``ValueError`` unless it is ``True`` or ``False`` (a numpy bool too; ``1``, ``0``
    and ``"yes"`` are not flags)."""
    if not isinstance(value, _BOOLS):
        raise ValueError(f"{name} must be True or False, got {short_repr(value)}")
    return bool(value)


def point(name: str, value, meaning: str = "(x, y) in m") -> np.ndarray:
    """``value`` as a new float64 array of shape (2,); ``ValueError`` unless it is two finite real numbers.

    Accepted: a list, tuple or array of two integers or floats. Refused: another length or shape, a non-finite
    entry, a bool anywhere (:func:`holds_bool`), strings (numpy would parse ``["1", "2"]``), objects. ``meaning``
    says what the two numbers are, with their unit, in the message ("two finite numbers (x, y) in m").
    """
    arr = None
    try:
        if not holds_bool(value):
            raw = np.asarray(value)
            if raw.dtype.kind in "iuf":
                arr = raw.astype(np.float64)
    except (TypeError, ValueError, OverflowError):
        arr = None
    if arr is None or arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be two finite numbers {meaning}, got {short_repr(value)}")
    return arr


def pair(name: str, value, meaning: str = "(x, y) in m") -> tuple[float, float]:
    """``value`` as a tuple of two Python floats; the checks and the message of :func:`point`."""
    arr = point(name, value, meaning)
    return float(arr[0]), float(arr[1])
