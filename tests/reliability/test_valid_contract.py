"""The solver's ``valid(x, y)``: a boolean per point, True in water, or a ValueError that names ``valid``; never a
float read as truth values (``bool(nan)`` is True, so NaN-for-land would read as water and a route cross the
land while saying "optimal")."""

from __future__ import annotations

import numpy as np
import pytest

from auv_current_env.currents import UniformCurrent
from auv_current_env.vehicle import R2D4Params
from baselines.optimal import solve_min_time

U0 = R2D4Params().design_speed
FIELD = UniformCurrent(0.0, 0.1)
START, GOAL = (-500.0, 37.0), (500.0, -21.0)
RADIUS = 100.0   # an island round the origin, across the straight line


def _island_floats(x, y):
    return np.where(np.hypot(x, y) < RADIUS, np.nan, 1.0)


@pytest.mark.parametrize(("valid", "message"), [
    (_island_floats, r"must return a boolean array .* got float64 values \(NaN is not 'land' to a truth test"),
    (lambda x, y: np.where(np.hypot(x, y) < RADIUS, 0.0, 1.0), r"must return a boolean array .* got float64 values"),
    (lambda x, y: None, r"must return a boolean array of the points' shape \(1,\) \(True in water\), got None"),
    (lambda x, y: True, r"must return one boolean per point, shape \(1,\), got shape \(\)"),
    (lambda x, y: np.ones(3, dtype=bool), r"must return one boolean per point, shape \(1,\), got shape \(3,\)"),
    (lambda x, y: (np.hypot(x, y) >= RADIUS).astype(int), r"must return a boolean array .* got int64 values$"),
], ids=["nan-for-land", "zero-one-floats", "none", "scalar", "wrong-shape", "integers"])
def test_a_valid_that_breaks_its_contract_is_refused_naming_valid(valid, message):
    with pytest.raises(ValueError, match=r"^valid\(x, y\) " + message):
        solve_min_time(FIELD, START, GOAL, U0, valid=valid)


def test_the_same_island_as_booleans_is_gone_round_and_no_faster_than_the_straight_line():
    sol = solve_min_time(FIELD, START, GOAL, U0, valid=lambda x, y: np.hypot(x, y) >= RADIUS)
    assert sol.status == "optimal"
    assert np.all(np.hypot(sol.x, sol.y) >= RADIUS - 1e-6)   # the path stays in water
    # slower than the straight line across the island, which is the uniform current's optimum (5.4)
    from baselines.optimal import uniform_analytic

    straight = uniform_analytic((0.0, 0.1), np.array(START), np.array(GOAL), U0)[0].time
    assert sol.time > straight
