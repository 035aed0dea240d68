"""Water: the complement of the land a field marks (:func:`water_check`), the one place land is inverted into
water. The solver's ``valid(x, y)``, the reference's water and the env's start draws read it."""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np

from auv_current_env.currents import CurrentField
from auv_current_env.scenarios.scenario import land_check

__all__ = ["water_check"]


def water_check(field_: CurrentField) -> Callable[[np.ndarray, np.ndarray], np.ndarray] | None:
    """``water(x, y) -> bool array``: True off the land of :func:`~auv_current_env.scenarios.land_check`; None
    when the field marks no land."""
    land = land_check(field_)
    if land is None:
        return None
    return functools.partial(_off_land, land)


def _off_land(land, x, y) -> np.ndarray:
    # Module level (bound with functools.partial), not a closure: an env or a policy holding it must pickle.
    return ~np.asarray(land(x, y), dtype=bool)
