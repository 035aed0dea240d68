"""The minimum-time solver under bad input and currents faster than the vehicle (``baselines.optimal``): a bad value
is a ``ValueError`` naming it (the table in ``docs/reliability.md``); the solver says ``unreachable`` where no path
exists, and every hit it reports is re-integrated here, independently of ``baselines.optimal``, with scipy.

Moved from ``tests/test_reliability.py`` (issue 8), which was organised by the issue, not by module.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from conftest import U0
from independent import reintegrate_miss
from scipy.integrate import solve_ivp

import auv_current_env  # noqa: F401  (registers the env ids)
import auv_current_env.currents as cur
from baselines.optimal import (
    pn_arrival_time,
    refine_extremal,
    solve_min_time,
    tracking_arrival_time,
    uniform_analytic,
)

from .common import ROOT, STILL, STRONG_FIELDS, bad_input_tests

BAD_INPUT = [
    ("solver-speed-zero", lambda: solve_min_time(STILL, (0, 0), (100, 0), 0.0),
     r"speed must be a finite number > 0 m/s, got 0\.0"),
    ("solver-speed-negative", lambda: solve_min_time(STILL, (0, 0), (100, 0), -1.0),
     r"speed must be a finite number > 0 m/s, got -1\.0"),
    ("pn-arrival-speed-negative", lambda: pn_arrival_time(STILL, (0, 0), (100, 0), -1.0),
     r"speed must be a finite number > 0 m/s, got -1\.0"),
    ("uniform-analytic-speed-zero", lambda: uniform_analytic((0, 0), (0, 0), (1, 0), 0.0),
     r"speed must be a finite number > 0 m/s, got 0\.0"),
    ("solver-start-equals-goal", lambda: solve_min_time(STILL, (5, 5), (5, 5), U0), r"start and goal must differ"),
    ("refine-start-equals-goal", lambda: refine_extremal(STILL, (5, 5), (5, 5), U0, 0.0, 10.0),
     r"start and goal must differ"),
    ("refine-heading-nan", lambda: refine_extremal(STILL, (0, 0), (100, 0), U0, math.nan, 10.0),
     r"initial_heading must be a finite number, got nan"),
    ("solver-goal-nan", lambda: solve_min_time(STILL, (0, 0), (math.nan, 0), U0),
     r"goal must be two finite numbers \(x, y\) in m, got \(nan, 0\)"),
]


test_bad_input, test_bad_input_ids_are_unique_and_documented = bad_input_tests(BAD_INPUT)


# A uniform current w = 2 m/s along +x: the vehicle (1.544 m/s) can only make good the directions within
# asin(U0 / w) = 50.55 deg of the current. Goals inside the cone are reachable (the fastest of uniform_analytic's
# two straight lines), goals outside are not.
CONE = math.degrees(math.asin(U0 / 2.0))


@pytest.mark.parametrize("angle", [52.0, 60.0, 90.0, 135.0, 180.0])
def test_solver_says_unreachable_outside_the_reachable_cone(angle):
    assert angle > CONE
    field = cur.UniformCurrent(2.0, 0.0)
    goal = (500 * math.cos(math.radians(angle)), 500 * math.sin(math.radians(angle)))
    assert uniform_analytic((2.0, 0.0), (0, 0), goal, U0) == ()
    sol = solve_min_time(field, (0.0, 0.0), goal, U0)
    assert sol.status == "unreachable"
    assert sol.time == math.inf and not sol.has_path and sol.candidates == ()
    assert math.isnan(sol.initial_heading)
    with pytest.raises(ValueError, match="no path"):
        sol.heading_at(0.0)


@pytest.mark.parametrize("angle", [0.0, 30.0, 45.0, 50.0])
def test_solver_hits_inside_the_cone_and_the_hit_is_real(angle):
    field = cur.UniformCurrent(2.0, 0.0)
    goal = (500 * math.cos(math.radians(angle)), 500 * math.sin(math.radians(angle)))
    sol = solve_min_time(field, (0.0, 0.0), goal, U0)
    assert sol.status == "optimal"
    fastest = min(a.time for a in uniform_analytic((2.0, 0.0), (0, 0), goal, U0))
    assert sol.time == pytest.approx(fastest, rel=1e-7)
    assert reintegrate_miss(field, (0.0, 0.0), goal, sol.initial_heading, sol.time, U0) < 1e-3


def test_solver_in_an_adverse_current_stronger_than_the_vehicle():
    sol = solve_min_time(cur.UniformCurrent(-2.0, 0.0), (-400, 0), (400, 0), U0)
    assert sol.status == "unreachable" and not sol.has_path
    assert sol.horizon_source == "distance"  # neither PN nor tracking arrived


@pytest.mark.parametrize("name", ["eddy-5", "sink-4", "eddies+jet", "rotation-0.5"])
def test_every_hit_in_a_strong_field_truly_hits(name):
    field = STRONG_FIELDS[name]
    start, goal = (-400.0, 0.0), (400.0, 0.0)
    with warnings.catch_warnings():
        # the first sweep of the 0.5 1/s rotation blows up (16 rad per step); it is swept again with a shorter
        # step, and the blown-up samples raise no overflow warning
        warnings.simplefilter("error", RuntimeWarning)
        sol = solve_min_time(field, start, goal, U0)
    assert sol.status in ("optimal", "unreachable")
    if sol.status == "unreachable":
        assert not sol.has_path and sol.candidates == ()
        return
    assert sol.has_path and np.all(np.isfinite(sol.x)) and np.all(np.isfinite(sol.y))
    for cand in sol.candidates[:4]:  # the reported path and a few others, all re-integrated independently
        assert reintegrate_miss(field, start, goal, cand.initial_heading, cand.time, U0) < 1e-3
    t_pn = pn_arrival_time(field, start, goal, U0)
    t_tr = tracking_arrival_time(field, start, goal, U0)
    for t_ref in (t_pn, t_tr):
        assert sol.time <= t_ref * (1 + 1e-6)


def test_solver_finds_the_path_pn_proves_exists_next_to_a_small_strong_core():
    # found by tests/fuzz/ in exploration mode (AUV_FUZZ_EXPLORE=1)
    core = cur.VorticalSource(150, 3, 3, -5, core_radius=3.30769) + cur.VorticalSource(148, 3, 3, -5,
                                                                                          core_radius=3.30769)
    start, goal = (0.0, 0.0), (150.0, 2.0)
    assert pn_arrival_time(core, start, goal, U0) == pytest.approx(118.5, abs=0.1)
    sol = solve_min_time(core, start, goal, U0)
    assert sol.status == "optimal"
    assert sol.time == pytest.approx(113.842, abs=0.01)
    assert reintegrate_miss(core, start, goal, sol.initial_heading, sol.time, U0) < 1e-3
    # The 0.5 deg sweep brackets the hit by a sign change of the miss between closest approaches only
    # ~3 m apart; the refinement now splits it (it used to require separation_tol = 3 m) ...
    assert sol.diagnostics["refine_rounds"] >= 1 and sol.diagnostics["sweep_retries"] == 0
    # ... and without refinement the search is repeated on a finer sweep, because PN proved a path exists.
    coarse = solve_min_time(core, start, goal, U0, refine_rounds=0)
    assert coarse.status == "optimal" and coarse.diagnostics["sweep_retries"] == 1
    assert coarse.time == pytest.approx(113.842, abs=0.01)
    # With a user horizon there is no reference to prove a path, so no retry: "not within that horizon".
    assert solve_min_time(core, start, goal, U0, refine_rounds=0, horizon=130.0).diagnostics["sweep_retries"] == 0


def _pursuit_arrival(field, start, goal, speed=U0) -> float:
    """Independent pure-pursuit arrival time: the kinematics written out here, DOP853 at rtol 1e-12, an event
    0.1 micrometre from the goal."""
    gx, gy = goal

    def rhs(t, z):
        dx, dy = gx - z[0], gy - z[1]
        r = math.hypot(dx, dy)
        u, v = field.velocity(np.array([z[0]]), np.array([z[1]]), t)
        return [speed * dx / r + float(u[0]), speed * dy / r + float(v[0])]

    def near(t, z):
        return math.hypot(z[0] - gx, z[1] - gy) - 1e-7

    near.terminal = True
    sol = solve_ivp(rhs, (0.0, 1e4), list(start), method="DOP853", rtol=1e-12, atol=1e-12, events=near)
    assert sol.status == 1
    return float(sol.t_events[0][0])


@pytest.mark.parametrize("case", ["goal-in-pair-core", "goal-at-pair-core-edge", "goal-in-core", "goal-in-core-2",
                                  "stalling-against-a-source"])
def test_pn_arrival_time_agrees_with_a_tight_integration_next_to_strong_cores(case):
    # Found by fuzzing: with the goal inside a small strong core the fixed RK4 step and the closed-form finish
    # (locally uniform current) made pn_arrival_time up to 14 ms (1.2e-4 relative) off. Now the step is limited
    # by the current's gradient and the closed form is used only where the current is locally uniform.
    pair = cur.VorticalSource(150, 3, 3, -5, core_radius=3.30769) + cur.VorticalSource(148, 3, 3, -5,
                                                                                          core_radius=3.30769)
    core = cur.VorticalSource(300, 0, 0, 7, core_radius=3.3)
    source = cur.VorticalSource(185, 0, 65.5, -70, core_radius=27.1906)
    field, start, goal, rel = {
        "goal-in-pair-core": (pair, (0.0, 0.0), (150.0, 2.0), 1e-6),
        "goal-at-pair-core-edge": (pair, (0.0, 0.0), (149.0, 3.5), 1e-6),
        "goal-in-core": (core, (0.0, 0.0), (301.0, 1.0), 1e-6),
        "goal-in-core-2": (core, (0.0, 0.0), (300.5, -1.5), 1e-6),
        # 3 % of the vehicle's speed made good against the source: position errors cost 30x in time
        "stalling-against-a-source": (source, (0.0, 0.0), (185.0, 0.0), 3e-6),
    }[case]
    assert pn_arrival_time(field, start, goal, U0) == pytest.approx(_pursuit_arrival(field, start, goal), rel=rel)


def test_compiled_integration_of_a_nan_state_fails_instead_of_hanging():
    # A NaN state (a NaN heading, or a field that answers NaN, e.g. a grid with outside="nan") made the compiled
    # DOP853's step NaN, and its step-size loop never ended. Run in a subprocess so a regression fails, not hangs.
    import subprocess
    import sys

    code = ("import numpy as np, auv_current_env.currents as cur\n"
            "from baselines.optimal import make_dynamics\n"
            f"dyn = make_dynamics(cur.UniformCurrent(0.3, 0.0), {U0!r}, True)\n"
            "try:\n"
            "    dyn.integrate(np.zeros(2), np.array([np.nan]), np.array([10.0]), 0.0, 1e-9, 1e-9, False)\n"
            "except RuntimeError as error:\n"
            "    print('failed:', error)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert "failed: integration failed" in done.stdout
