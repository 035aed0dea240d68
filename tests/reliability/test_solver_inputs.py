"""The solver's inputs: non-finite currents are land, singular fields and tiny or huge scales end with
a named error or the right answer, in seconds.

Cases where the failure was a hang (the solver ran 120-389 s) run in a subprocess with a timeout, so a
regression fails the test instead of stalling the suite.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from conftest import U0

from auv_current_env.currents import FunctionField, UniformCurrent, VorticalSource, shear_current
from baselines.optimal import MAX_SWEEP_STEPS, WorkLimitError, pn_arrival_time, solve_min_time

START, GOAL = (-400.0, 0.0), (400.0, 0.0)

# A uniform 0.3 m/s current along x with a disc where it is non-finite (NaN or +inf): by the rule, an island.
PRELUDE = """
import json, math, time
import numpy as np
from auv_current_env.currents import FunctionField, UniformCurrent, VorticalSource
from baselines.optimal import solve_min_time

def holed(cx, cy, r, value=float("nan"), u=0.3):
    def vel(x, y, t):
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        inside = (x - cx) ** 2 + (y - cy) ** 2 < r * r
        return np.where(inside, value, u), np.where(inside, value, 0.0)
    return FunctionField(vel)

def report(fn):
    t = time.perf_counter()
    try:
        s = fn()
        out = {"status": s.status, "time": s.time, "route": s.diagnostics.get("land", {}).get("route")}
    except Exception as exc:
        out = {"error": type(exc).__name__, "message": str(exc)}
    out["wall"] = time.perf_counter() - t
    print(json.dumps(out))
"""


def run_bounded(body: str, timeout: float = 90.0) -> dict:
    """Run ``body`` after PRELUDE in a fresh interpreter; its last stdout line is a JSON report."""
    code = PRELUDE + textwrap.dedent(body)
    try:
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        pytest.fail(f"the solve did not finish within {timeout} s")
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def disc_water(r):
    return lambda x, y: np.asarray(x) ** 2 + np.asarray(y) ** 2 >= r * r


@pytest.mark.parametrize("value", ["float('nan')", "float('inf')"])
def test_non_finite_region_is_an_island_the_route_goes_round(value):
    # was: 281 s and "unreachable" (NaN), no answer after 120 s (+inf in a disc)
    out = run_bounded(f"report(lambda: solve_min_time(holed(0, 0, 100, {value}), {START}, {GOAL}, {U0}))")
    exact = solve_min_time(UniformCurrent(0.3, 0.0), START, GOAL, U0, valid=disc_water(100.0))
    assert out.get("status") == "optimal", out
    assert out["route"] == "coast"
    # the same island given as valid= in the same current: the same route class and time
    assert out["time"] == pytest.approx(exact.time, rel=1e-6)
    assert out["wall"] < 30.0


def test_non_finite_rock_beside_the_goal():
    # was: 389 s, then "Required step size is less than spacing"; the rock (0.5 m, 1 m beyond the goal) is off
    # the straight line, which in the uniform current is optimal: 800 / (U0 + 0.3)
    out = run_bounded(f"report(lambda: solve_min_time(holed(401, 0, 0.5), {START}, {GOAL}, {U0}))")
    assert out.get("status") == "optimal", out
    assert out["time"] == pytest.approx(800.0 / (U0 + 0.3), rel=1e-9)
    assert out["wall"] < 30.0


def test_non_finite_everywhere_is_a_named_error_at_once():
    # was: no answer after 120 s
    out = run_bounded(f"""
        f = FunctionField(lambda x, y, t: (np.full(np.shape(x), np.nan), np.full(np.shape(x), np.nan)))
        report(lambda: solve_min_time(f, {START}, {GOAL}, {U0}))""", timeout=60.0)
    assert out.get("error") == "ValueError" and "non-finite everywhere" in out["message"], out
    assert out["wall"] < 5.0


@pytest.mark.parametrize("where, name", [((-400.0, 0.0), "start"), ((400.0, 0.0), "goal")])
def test_start_or_goal_in_non_finite_current_is_a_named_error(where, name):
    def vel(x, y, t):
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        inside = np.hypot(x - where[0], y - where[1]) < 5.0
        return np.where(inside, np.nan, 0.3), np.zeros(x.shape)

    with pytest.raises(ValueError, match=f"{name} .* non-finite current"):
        solve_min_time(FunctionField(vel), START, GOAL, U0)


def test_singular_source_at_the_goal_raises_and_one_metre_from_it_stops_with_a_work_limit():
    # documented to raise, but ran > 120 s: the reference navigation crawled at 1e-12 s steps
    at_centre = run_bounded(f"report(lambda: solve_min_time(VorticalSource(0, 0, -20.0, 60.0), {START}, (0, 0), "
                            f"{U0}))", timeout=60.0)
    assert at_centre.get("error") == "ValueError" and "centre" in at_centre["message"], at_centre
    near = run_bounded(f"report(lambda: solve_min_time(VorticalSource(0, 0, -20.0, 60.0), {START}, (1, 0), {U0}))",
                       timeout=60.0)
    assert near.get("error") == "WorkLimitError" and "stalled" in near["message"], near
    assert at_centre["wall"] < 5.0 and near["wall"] < 10.0


def test_reference_navigation_stall_is_a_work_limit_error():
    with pytest.raises(WorkLimitError, match="stalled"):
        pn_arrival_time(VorticalSource(0, 0, -20.0, 60.0), START, (1.0, 0.0), U0)
    assert issubclass(WorkLimitError, ValueError)


@pytest.mark.parametrize("leg", [1e-13, 1e-12, 1e-9, 1e-7])
def test_tiny_legs_are_flown_straight(leg):
    # was "unreachable" at 1e-12 m and below, although pursuit arrived; below MIN_LEG (1e-6 m) the answer is
    # the straight line at the local current, closed form (5.4): d / (c.d + sqrt(U0^2 - (c x d)^2))
    a = (100.0, 50.0)
    b = (100.0 + leg, 50.0)
    s = solve_min_time(UniformCurrent(0.3, 0.4), a, b, U0)
    d = b[0] - a[0]  # the leg as floats represent it
    assert s.status == "optimal" and s.has_path and s.horizon_source == "leg"
    assert s.time == pytest.approx(d / (0.3 + math.sqrt(U0**2 - 0.4**2)), rel=1e-12)
    # the heading cancels the cross current: U0 sin(psi) = -0.4
    assert math.sin(s.initial_heading) == pytest.approx(-0.4 / U0, rel=1e-12)


def test_short_legs_above_the_minimum_are_solved():
    s = solve_min_time(UniformCurrent(0.3, 0.4), (100.0, 50.0), (100.0 + 1e-5, 50.0), U0)
    assert s.status == "optimal" and s.horizon_source == "pn"
    assert s.time == pytest.approx(1e-5 / (0.3 + math.sqrt(U0**2 - 0.4**2)), rel=1e-6)


def test_a_huge_horizon_is_replaced_by_the_reference_bound():
    # was "unreachable" for horizon=1e12 (the sweep's 1.6e10 s steps stepped over the goal)
    field = shear_current(U0, 100.0)
    plain = solve_min_time(field, (-186.0, 366.0), (0.0, 0.0), U0)
    huge = solve_min_time(field, (-186.0, 366.0), (0.0, 0.0), U0, horizon=1e12)
    assert huge.status == "optimal" and huge.horizon_source == "pn"
    assert huge.time == pytest.approx(plain.time, rel=1e-9)
    assert huge.time == pytest.approx(353.4887, abs=1e-4)  # the analytic (5.2)


def test_sweep_work_is_bounded():
    with pytest.raises(WorkLimitError, match="MAX_SWEEP_STEPS"):
        solve_min_time(UniformCurrent(0.3, 0.0), START, GOAL, U0, sweep_dt=600.0 / (2 * MAX_SWEEP_STEPS))


def test_departure_time_beyond_the_time_resolution_is_refused():
    # was "optimal" at t0 = 1e15 while missing by 9.5 mm: the float spacing of time there is 0.125 s
    field = shear_current(U0, 100.0)
    with pytest.raises(ValueError, match=r"t0 .* time resolution limit \|t0\| <= 2.9\d*e\+10 s"):
        solve_min_time(field, (-186.0, 366.0), (0.0, 0.0), U0, t0=1e15)
    # the limit: spacing(|t0| + horizon) * speed <= 0.01 hit_tol = 1e-5 m, i.e. |t0| <~ 1e-5 / (eps U0)
    assert 1e-5 / (np.finfo(float).eps * U0) == pytest.approx(2.92e10, rel=1e-2)
    s = solve_min_time(field, (-186.0, 366.0), (0.0, 0.0), U0, t0=1e9)  # well inside: the steady answer
    assert s.status == "optimal" and s.time == pytest.approx(353.4887, abs=1e-4)


@pytest.mark.parametrize("kwargs, match", [
    ({"speed": "1.5"}, "speed"),
    ({"speed": True}, "speed"),
    ({"speed": np.bool_(True)}, "speed"),
    ({"speed": b"1.5"}, "speed"),
    ({"speed": U0, "horizon": "600"}, "horizon"),
    ({"speed": U0, "t0": True}, "t0"),
])
def test_speed_and_numbers_must_be_numbers(kwargs, match):
    with pytest.raises(ValueError, match=match):
        solve_min_time(UniformCurrent(0.3, 0.0), START, GOAL, **kwargs)


@pytest.mark.parametrize("start", [("-400", "0"), (True, False)])
def test_points_must_be_numbers(start):
    with pytest.raises(ValueError, match="start"):
        solve_min_time(UniformCurrent(0.3, 0.0), start, GOAL, U0)
