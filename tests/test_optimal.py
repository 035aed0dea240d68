"""The minimum-time reference (baselines.optimal) against closed forms and independent integrations."""

import json

import numpy as np
import pytest
from conftest import U0
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from auv_current_env.currents import (
    DoubleGyre,
    FunctionField,
    GriddedField,
    LinearCurrent,
    UniformCurrent,
    VorticalSource,
    shear_current,
)
from baselines.guidance import pn_heading, wrap_2pi
from baselines.optimal import (
    GRIDDED_RTOL,
    OptimalSolution,
    pn_arrival_time,
    refine_extremal,
    shear_analytic,
    shear_extremals,
    solve_min_time,
    tracking_arrival_time,
    uniform_analytic,
)

SHEAR_START, SHEAR_GOAL, SHEAR_H = (-186.0, 366.0), (0.0, 0.0), 100.0
DEG = np.pi / 180.0


def ang_err(a, b):
    """Smallest angle between two headings [rad]."""
    return abs((a - b + np.pi) % (2 * np.pi) - np.pi)


def reintegrate(field, start, psi0, T, speed, t0=0.0):
    """Independent check: (2.1) + (2.21) written out here, scipy's RK45 at tight tolerance."""

    def rhs(t, z):
        x, y, p = z
        u, v = field.velocity(np.array(x), np.array(y), t0 + t)
        ux, uy, vx, vy = (float(g) for g in field.gradient(np.array(x), np.array(y), t0 + t))
        c, s = np.cos(p), np.sin(p)
        return [speed * c + float(u), speed * s + float(v), s * s * vx + (ux - vy) * s * c - c * c * uy]

    sol = solve_ivp(rhs, (0.0, T), [start[0], start[1], psi0], method="RK45", rtol=1e-11, atol=1e-9)
    return sol.y[:, -1]


@pytest.fixture(scope="module")
def shear_solution():
    return solve_min_time(shear_current(U0, SHEAR_H), SHEAR_START, SHEAR_GOAL, U0)


@pytest.fixture(scope="module")
def vortex_pair():
    # Table IV strengths and speed limits; positions chosen for the test
    return (VorticalSource(-100.0, 50.0, m=-20.0, K=-25.0, speed_limit=0.8004)
            + VorticalSource(100.0, -50.0, m=-20.0, K=20.0, speed_limit=0.7071))


@pytest.fixture(scope="module")
def vortex_solution(vortex_pair):
    return solve_min_time(vortex_pair, (-400.0, 0.0), (400.0, 0.0), U0)


# --- the analytic shear solution (5.2) ----------------------------------------------------------------------


def test_shear_analytic_reproduces_table_ii():
    a = shear_analytic(SHEAR_START, SHEAR_GOAL, U0, SHEAR_H)
    assert a.time == pytest.approx(353.489, abs=5e-4)
    assert np.rad2deg(a.initial_heading) == pytest.approx(344.981, abs=5e-4)
    assert np.rad2deg(a.final_heading) == pytest.approx(210.018, abs=5e-4)
    # paper Table III, analytic column, to its rounding
    assert round(np.rad2deg(a.initial_heading)) == 345 and round(np.rad2deg(a.final_heading)) == 210
    # the path starts at the start and ends at the goal
    assert (a.x[0], a.y[0]) == pytest.approx(SHEAR_START, abs=1e-9)
    assert (a.x[-1], a.y[-1]) == pytest.approx(SHEAR_GOAL, abs=1e-9)
    # t = (h/U0)(cot psi_f - cot psi_0), since d(cot psi)/dt = U0/h under (2.21) in this field
    cot = 1.0 / np.tan(a.psi)
    np.testing.assert_allclose(cot - cot[0], U0 / SHEAR_H * a.t, atol=1e-9)
    # (5.2a,b) is the solution of the ODEs: integrate (2.1) + (2.21) from psi_0 and compare the whole path
    end = reintegrate(shear_current(U0, SHEAR_H), SHEAR_START, a.initial_heading, a.time, U0)
    assert np.hypot(end[0], end[1]) < 1e-6
    assert ang_err(end[2], a.final_heading) < 1e-9


def test_shear_analytic_general_goal_and_all_extremals():
    # a goal off the origin (the generalised (5.2)); every returned extremal must integrate to the goal
    goal = (120.0, -80.0)
    sols = shear_extremals((-150.0, 300.0), goal, U0, SHEAR_H)
    assert len(sols) >= 1
    assert all(s1.time <= s2.time for s1, s2 in zip(sols, sols[1:], strict=False))
    for s in sols:
        assert (s.x[0], s.y[0]) == pytest.approx((-150.0, 300.0), abs=1e-8)
        end = reintegrate(shear_current(U0, SHEAR_H), (-150.0, 300.0), s.initial_heading, s.time, U0)
        assert np.hypot(end[0] - goal[0], end[1] - goal[1]) < 1e-5
    num = solve_min_time(shear_current(U0, SHEAR_H), (-150.0, 300.0), goal, U0)
    assert abs(num.time - sols[0].time) < 0.01
    assert ang_err(num.initial_heading, sols[0].initial_heading) < 0.01 * DEG


# --- the numeric optimum on the shear case ------------------------------------------------------------------


def test_shear_numeric_matches_analytic(shear_solution):
    s, a = shear_solution, shear_analytic(SHEAR_START, SHEAR_GOAL, U0, SHEAR_H, samples=501)
    assert s.status == "optimal" and s.method == "extremals"
    assert abs(s.time - a.time) < 0.01
    assert ang_err(s.initial_heading, a.initial_heading) < 0.01 * DEG
    assert ang_err(s.final_heading, a.final_heading) < 0.01 * DEG
    assert s.miss < 1e-3
    # the path: same sampling (501 points uniform in time on [0, T]) -> compare point by point
    assert s.t.shape == a.t.shape == (501,)
    np.testing.assert_allclose(s.t, a.t, atol=1e-3)
    assert np.max(np.hypot(s.x - a.x, s.y - a.y)) < 1e-3
    assert np.max(np.abs(s.psi - a.psi)) < 1e-6
    assert len(s.candidates) == 1
    # the horizon came from proportional navigation, and the optimum is below it (t* <= t_PN)
    assert s.horizon_source == "pn"
    assert s.time < s.reference_times["pn"] < s.horizon


def test_pn_reference_on_shear():
    assert np.rad2deg(wrap_2pi(pn_heading(*SHEAR_START, SHEAR_GOAL))) == pytest.approx(296.94, abs=0.005)
    t_pn = pn_arrival_time(shear_current(U0, SHEAR_H), SHEAR_START, SHEAR_GOAL, U0)
    # kinematic pursuit; the paper's 739.17 s (Table III) was flown with the vehicle dynamics
    assert t_pn == pytest.approx(739.17, abs=1.0)


def test_aren_close_to_extremals_on_shear(shear_solution):
    s = solve_min_time(shear_current(U0, SHEAR_H), SHEAR_START, SHEAR_GOAL, U0, method="aren")
    assert s.status == "aren" and s.method == "aren" and s.candidates == ()
    # it picks a guess on the 0.5 deg grid, within the resolution of the verified optimum
    assert (np.rad2deg(s.initial_heading) / 0.5) == pytest.approx(round(np.rad2deg(s.initial_heading) / 0.5))
    assert ang_err(s.initial_heading, shear_solution.initial_heading) <= 0.25 * DEG + 1e-12
    assert abs(s.time - shear_solution.time) < 1.0
    assert ang_err(s.final_heading, shear_solution.final_heading) < 0.5 * DEG
    assert 0 < s.miss < 5.0  # an unverified pick: close, not a hit


def test_refinement_recovers_a_hit_the_coarse_sweep_cannot_polish():
    # 45 deg sweep and a 2-iteration Newton: the one local minimum next to the optimum does not converge;
    # the refinement inserts headings between it and its never-approaching neighbour and finds the hit
    kw = {"heading_step": np.deg2rad(45.0), "newton_iter": 2}
    coarse = solve_min_time(shear_current(U0, SHEAR_H), SHEAR_START, SHEAR_GOAL, U0, refine_rounds=0, **kw)
    assert coarse.status == "unreachable"
    s = solve_min_time(shear_current(U0, SHEAR_H), SHEAR_START, SHEAR_GOAL, U0, **kw)
    assert s.status == "optimal" and s.diagnostics["refine_rounds"] >= 1
    assert s.diagnostics["headings"] > 8
    a = shear_analytic(SHEAR_START, SHEAR_GOAL, U0, SHEAR_H)
    assert abs(s.time - a.time) < 0.01 and ang_err(s.initial_heading, a.initial_heading) < 0.01 * DEG


def test_reported_hit_reintegrates_independently(shear_solution):
    s = shear_solution
    end = reintegrate(shear_current(U0, SHEAR_H), SHEAR_START, s.initial_heading, s.time, U0)
    assert np.hypot(end[0] - SHEAR_GOAL[0], end[1] - SHEAR_GOAL[1]) < 1e-3
    assert ang_err(end[2], s.final_heading) < 1e-6


# --- uniform currents ---------------------------------------------------------------------------------------


def test_uniform_weak_current_one_extremal():
    c = UniformCurrent(0.5, 0.3)
    exact = uniform_analytic(c, (0.0, 0.0), (300.0, 100.0), 1.0)
    assert len(exact) == 1
    s = solve_min_time(c, (0.0, 0.0), (300.0, 100.0), 1.0)
    assert s.status == "optimal" and len(s.candidates) == 1
    assert s.time == pytest.approx(exact[0].time, abs=1e-6)
    assert ang_err(s.initial_heading, exact[0].initial_heading) < 1e-8
    np.testing.assert_allclose(s.psi, s.psi[0], atol=1e-9)  # (5.4): constant heading


def test_uniform_strong_current_two_extremals_fastest_chosen():
    c, start, goal = UniformCurrent(2.0, 0.0), (0.0, 0.0), (300.0, 100.0)
    exact = uniform_analytic(c, start, goal, 1.0)
    assert len(exact) == 2 and exact[0].time < exact[1].time
    s = solve_min_time(c, start, goal, 1.0, horizon=400.0)
    assert s.status == "optimal" and s.horizon_source == "user"
    assert len(s.candidates) == 2
    for cand, ex in zip(s.candidates, exact, strict=True):
        assert cand.time == pytest.approx(ex.time, abs=1e-6)
        assert ang_err(cand.initial_heading, ex.initial_heading) < 1e-8
        assert cand.miss < 1e-3
    assert s.time == pytest.approx(exact[0].time, abs=1e-6)
    assert ang_err(s.initial_heading, exact[0].initial_heading) < 1e-8
    # pursuit is swept away; straight-line tracking arrives and bounds the horizon by default
    d = solve_min_time(c, start, goal, 1.0)
    assert d.reference_times["pn"] == np.inf and d.horizon_source == "tracking"
    assert d.time == pytest.approx(exact[0].time, abs=1e-6)


def test_uniform_unreachable_goal():
    c = UniformCurrent(2.0, 0.0)
    assert uniform_analytic(c, (0.0, 0.0), (-300.0, 0.0), 1.0) == ()
    s = solve_min_time(c, (0.0, 0.0), (-300.0, 0.0), 1.0)
    assert s.status == "unreachable" and s.time == np.inf
    assert s.t is None and s.x is None and s.psi is None and not s.has_path
    assert s.candidates == () and np.isnan(s.initial_heading) and np.isnan(s.miss)
    assert s.horizon_source == "distance" and s.horizon == pytest.approx(4 * 300.0 / 1.0)
    with pytest.raises(ValueError, match="no path"):
        s.heading_at(1.0)
    json.dumps(s.to_dict(), allow_nan=False)  # JSON-clean: inf/NaN become null


def test_uniform_analytic_root_cases():
    # |c| == U0: one root from the linear equation; tangent to the reachable cone: a double root
    (one,) = uniform_analytic((1.0, 0.0), (0.0, 0.0), (100.0, 50.0), 1.0)
    d = np.array([100.0, 50.0])
    assert one.time == pytest.approx(d @ d / (2 * d[0]))
    # goal exactly on the edge of the cone of half-angle asin(U0/|c|) = 30 deg
    g = 100.0 * np.array([np.cos(np.deg2rad(30.0)), np.sin(np.deg2rad(30.0))])
    assert len(uniform_analytic((2.0, 0.0), (0.0, 0.0), g, 1.0)) in (1, 2)
    for sol in uniform_analytic((0.3, -1.7), (5.0, 5.0), (-40.0, 90.0), 1.2):
        vel = 1.2 * np.array([np.cos(sol.initial_heading), np.sin(sol.initial_heading)]) + [0.3, -1.7]
        np.testing.assert_allclose(np.array([5.0, 5.0]) + vel * sol.time, [-40.0, 90.0], atol=1e-9)


def test_zero_current_straight_line():
    s = solve_min_time(UniformCurrent(0.0, 0.0), (10.0, -20.0), (310.0, 80.0), U0)
    dist = np.hypot(300.0, 100.0)
    assert s.status == "optimal"
    assert s.time == pytest.approx(dist / U0, rel=1e-9)
    assert ang_err(s.initial_heading, np.arctan2(100.0, 300.0)) < 1e-9
    np.testing.assert_allclose(s.psi, s.psi[0], atol=1e-12)
    # the path is the straight segment
    np.testing.assert_allclose((s.y + 20.0) * 300.0 - (s.x - 10.0) * 100.0, 0.0, atol=1e-6)
    # PN is optimal here: the horizon margin keeps the optimum inside the horizon
    assert s.reference_times["pn"] == pytest.approx(s.time, rel=1e-6)


# --- time-varying fields ------------------------------------------------------------------------------------


class RampCurrent:
    """A uniform current growing linearly in time: (u, v) = a + b t. No gradients, so psi is constant."""

    steady = False

    def __init__(self, a, b):
        self.a, self.b = np.asarray(a, float), np.asarray(b, float)

    def velocity(self, x, y, t=0.0):
        x, t = np.broadcast_arrays(np.asarray(x, float), np.asarray(t, float))
        return self.a[0] + self.b[0] * t, self.a[1] + self.b[1] * t

    def gradient(self, x, y, t=0.0):
        z = np.zeros(np.broadcast(np.asarray(x), np.asarray(y), np.asarray(t)).shape)
        return z, z, z, z


def test_time_varying_uniform_current_exact():
    field, start, goal, t0 = RampCurrent((0.2, -0.3), (0.002, 0.001)), (0.0, 0.0), (400.0, 150.0), 50.0
    d = np.array(goal) - np.array(start)

    def drift(T):  # integral of the current from t0 to t0 + T
        return field.a * T + field.b * (t0 * T + 0.5 * T * T)

    T_exact = brentq(lambda T: np.linalg.norm(d - drift(T)) - U0 * T, 1.0, 1000.0)
    e = (d - drift(T_exact)) / (U0 * T_exact)
    s = solve_min_time(field, start, goal, U0, t0=t0)
    assert s.status == "optimal" and s.t0 == t0
    assert s.time == pytest.approx(T_exact, abs=1e-6)
    assert ang_err(s.initial_heading, np.arctan2(e[1], e[0])) < 1e-8
    # departing at another time gives another answer: the solver really passes t
    other = solve_min_time(field, start, goal, U0, t0=0.0)
    assert abs(other.time - s.time) > 1.0


def test_double_gyre_hit_reintegrates():
    field = DoubleGyre(amplitude=0.6, length=500.0, epsilon=0.25, omega=2 * np.pi / 300.0)
    start, goal = (150.0, 250.0), (850.0, 300.0)
    s = solve_min_time(field, start, goal, U0, t0=30.0)
    assert s.status == "optimal"
    end = reintegrate(field, start, s.initial_heading, s.time, U0, t0=30.0)
    assert np.hypot(end[0] - goal[0], end[1] - goal[1]) < 1e-3
    assert s.time <= s.reference_times["pn"]


# --- a current of two vortical sources (Table IV) -----------------------------------------------------------


def test_vortex_pair_beats_references(vortex_pair, vortex_solution):
    s = vortex_solution
    assert s.status == "optimal"
    start, goal = (-400.0, 0.0), (400.0, 0.0)
    t_pn = pn_arrival_time(vortex_pair, start, goal, U0)
    t_tr = tracking_arrival_time(vortex_pair, start, goal, U0)
    assert np.isfinite(t_pn) and np.isfinite(t_tr)
    assert s.time <= t_pn and s.time <= t_tr
    assert s.time == min(c.time for c in s.candidates)
    # every hit listed is a true hit of (2.1) + (2.21)
    for c in s.candidates:
        end = reintegrate(vortex_pair, start, c.initial_heading, c.time, U0)
        assert np.hypot(end[0] - goal[0], end[1] - goal[1]) < 1e-3


# --- land -----------------------------------------------------------------------------------------------------


def disc_island(cx, cy, r):
    return lambda x, y: (np.asarray(x) - cx) ** 2 + (np.asarray(y) - cy) ** 2 > r * r


def test_island_discards_the_faster_extremal(vortex_pair, vortex_solution):
    # (in a uniform current both extremals run along the same segment, so use the vortex pair's routes)
    free = vortex_solution
    assert len(free.candidates) >= 2
    i = free.t.size * 2 // 5  # a point on the fastest route, well away from the other routes
    island = disc_island(free.x[i], free.y[i], 15.0)
    assert not np.all(island(free.x, free.y))
    s = solve_min_time(vortex_pair, (-400.0, 0.0), (400.0, 0.0), U0, valid=island)
    assert s.status == "optimal"
    assert s.time > free.time
    # the fastest free route is gone (cut short at the coast in the sweep, or rejected after the polish)
    assert not any(abs(c.time - free.time) < 1e-3 for c in s.candidates)
    runner_up = free.candidates[1]  # and the next route of the free solve, clear of the island, wins
    assert s.time == pytest.approx(runner_up.time, abs=1e-4)
    assert ang_err(s.initial_heading, runner_up.initial_heading) < 1e-6
    assert np.all(island(s.x, s.y))


def test_island_blocking_the_only_extremal_is_passed_along_its_coast():
    """The only free extremal (the straight line) crosses the island: rejected, and the coast stage finds the
    still-water optimum round it, tangent-arc-tangent (was "blocked")."""
    from baselines.optimal.analytic import tangent_arc_tangent

    s = solve_min_time(UniformCurrent(0.0, 0.0), (0.0, 0.0), (300.0, 0.0), 1.0,
                       valid=disc_island(150.0, 0.0, 20.0))
    assert s.status == "optimal"
    assert s.time == pytest.approx(tangent_arc_tangent((0.0, 0.0), (300.0, 0.0), (150.0, 0.0), 20.0), rel=1e-4)
    assert len(s.rejected) == 1 and s.rejected[0].time == pytest.approx(300.0, rel=1e-9)
    with pytest.raises(ValueError, match="valid water"):
        solve_min_time(UniformCurrent(0.0, 0.0), (150.0, 0.0), (300.0, 0.0), 1.0, valid=disc_island(150, 0, 20))


# --- the result object and the input checks -------------------------------------------------------------------


def test_result_serialises(shear_solution):
    s = shear_solution
    assert isinstance(s, OptimalSolution)
    d = s.to_dict()
    json.dumps(d, allow_nan=False)
    assert d["status"] == "optimal" and d["horizon_source"] == "pn"
    assert d["initial_heading_deg"] == pytest.approx(np.rad2deg(s.initial_heading))
    assert d["candidates"][0]["final_heading_deg"] == pytest.approx(np.rad2deg(s.final_heading))
    assert "path" not in d and len(s.to_dict(include_path=True)["path"]["x"]) == s.x.size
    assert "344.98" in s.summary()
    assert s.heading_at(0.0) == pytest.approx(s.initial_heading)
    assert np.cos(s.heading_at(s.time)) == pytest.approx(np.cos(s.final_heading))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"speed": 0.0}, "speed"),
        ({"speed": np.nan}, "speed"),
        ({"start": (np.nan, 0.0)}, "start"),
        ({"goal": (1.0, 2.0, 3.0)}, "goal"),
        ({"goal": (0.0, 0.0), "start": (0.0, 0.0)}, "differ"),
        ({"method": "shooting"}, "method"),
        ({"horizon": -5.0}, "horizon"),
        ({"heading_step": 0.0}, "heading_step"),
        ({"hit_tol": -1.0}, "hit_tol"),
        ({"samples": 1}, "samples"),
        ({"rtol": 0.0}, "rtol"),
    ],
)
def test_invalid_inputs_raise(kwargs, match):
    args = {"start": (0.0, 0.0), "goal": (100.0, 0.0), "speed": 1.0} | kwargs
    with pytest.raises(ValueError, match=match):
        solve_min_time(UniformCurrent(0.1, 0.0), args.pop("start"), args.pop("goal"), args.pop("speed"), **args)


def test_field_must_be_a_current_field():
    with pytest.raises(TypeError, match="field"):
        solve_min_time(object(), (0.0, 0.0), (1.0, 0.0), 1.0)


def test_pn_arrival_vectorised_over_starts():
    starts = np.array([[0.0, 0.0], [100.0, 0.0], [0.0, -50.0]])
    t = pn_arrival_time(UniformCurrent(0.0, 0.0), starts, (300.0, 0.0), 2.0)
    assert t.shape == (3,)
    np.testing.assert_allclose(t, np.hypot(*(np.array([300.0, 0.0]) - starts).T) / 2.0, rtol=1e-6)


# --- gridded fields ----------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def gridded_pair(vortex_pair):
    """The vortex pair sampled on a 40 m grid: cores of ~25 m over a few cells, a hard case for the polish."""
    return GriddedField.from_field(vortex_pair, np.arange(-520.0, 520.1, 40.0), np.arange(-400.0, 400.1, 40.0))


def test_gridded_polish_finds_every_extremal(vortex_pair, gridded_pair):
    """On a gridded field DOP853's error varies with psi0 and T (the spline is only C2 across its cells); the
    default rtol there (GRIDDED_RTOL) and the retry of stalled candidates keep Newton below that noise, so the
    solve finds the extremals of a much tighter integration, and the fastest hit re-integrates."""
    start, goal = (-400.0, 0.0), (400.0, 0.0)
    s = solve_min_time(gridded_pair, start, goal, U0)
    tight = solve_min_time(gridded_pair, start, goal, U0, rtol=1e-13)
    assert s.diagnostics["rtol"] == GRIDDED_RTOL and s.status == "optimal"
    assert len(s.candidates) == len(tight.candidates) >= 5
    # Newton stops within 0.01 hit_tol = 1e-5 m of the goal, i.e. within ~1e-5 m / U0 of the time
    for a, b in zip(s.candidates, tight.candidates, strict=True):
        assert abs(a.time - b.time) < 2e-5 and ang_err(a.initial_heading, b.initial_heading) < 1e-6
    # the grid resolves the pair's fastest route: within 2 s of the analytic field's
    assert abs(s.time - solve_min_time(vortex_pair, start, goal, U0).time) < 2.0
    end = reintegrate(gridded_pair, start, s.initial_heading, s.time, U0)
    assert np.hypot(end[0] - goal[0], end[1] - goal[1]) < 1e-3


# --- the compiled path against the numpy path -----------------------------------------------------------------


def agreement_case(name, vortex_pair, gridded_pair):
    pair_route = ((-400.0, 0.0), (400.0, 0.0))
    if name == "shear":
        return shear_current(U0, SHEAR_H), SHEAR_START, SHEAR_GOAL, {}
    if name == "vortex-pair":
        return vortex_pair, *pair_route, {}
    if name == "double-gyre":
        field = DoubleGyre(amplitude=0.6, length=500.0, epsilon=0.25, omega=2 * np.pi / 300.0)
        return field, (150.0, 250.0), (850.0, 300.0), {"t0": 30.0}
    if name == "island":
        return vortex_pair, *pair_route, {"valid": disc_island(-150.0, 120.0, 40.0)}
    # the numpy path is slow on a gridded field: few candidates, no refinement
    return gridded_pair, *pair_route, {"heading_step": np.deg2rad(2.0), "max_candidates": 3, "refine_rounds": 0}


@pytest.mark.parametrize("name", ["shear", "vortex-pair", "double-gyre", "island", "gridded"])
def test_compiled_and_numpy_solvers_agree(name, vortex_pair, gridded_pair):
    field, start, goal, kw = agreement_case(name, vortex_pair, gridded_pair)
    fast = solve_min_time(field, start, goal, U0, compiled=True, **kw)
    ref = solve_min_time(field, start, goal, U0, compiled=False, **kw)
    assert fast.diagnostics["compiled"] and not ref.diagnostics["compiled"]
    assert fast.status == ref.status == "optimal"
    assert len(fast.candidates) == len(ref.candidates) >= 1
    # smooth fields: the same steps to rounding; gridded: the same extremals, each within Newton's tolerance
    # (0.01 hit_tol = 1e-5 m, ~1e-5 m / U0 in time) as the integrations differ by their accuracy
    tol_t, tol_psi, tol_path = (2e-5, 1e-6, 1e-4) if name == "gridded" else (1e-8, 1e-9, 1e-6)
    for a, b in zip(fast.candidates, ref.candidates, strict=True):
        assert abs(a.time - b.time) < tol_t
        assert ang_err(a.initial_heading, b.initial_heading) < tol_psi
    assert np.max(np.hypot(fast.x - ref.x, fast.y - ref.y)) < tol_path
    assert fast.horizon == pytest.approx(ref.horizon, rel=1e-12)  # the reference navigation too
    assert fast.diagnostics["headings"] == ref.diagnostics["headings"]


def test_refine_extremal_compiled_and_numpy_agree(vortex_pair, vortex_solution):
    s = vortex_solution
    args = (vortex_pair, (-400.0, 0.0), (400.0, 0.0), U0, s.initial_heading + 0.01, s.time + 2.0)
    fast, ref = refine_extremal(*args, compiled=True), refine_extremal(*args, compiled=False)
    assert fast.status == ref.status == "local"
    assert fast.diagnostics["compiled"] and not ref.diagnostics["compiled"]
    assert abs(fast.time - ref.time) < 1e-8 and abs(fast.time - s.time) < 1e-6
    assert np.max(np.hypot(fast.x - ref.x, fast.y - ref.y)) < 1e-6


def test_fields_without_a_kernel_run_on_numpy(monkeypatch):
    field = FunctionField(lambda x, y, t: (np.full_like(x, 0.3), np.zeros_like(x)))
    s = solve_min_time(field, (0.0, 0.0), (300.0, 100.0), 1.0)
    assert s.status == "optimal" and not s.diagnostics["compiled"]
    (exact,) = uniform_analytic((0.3, 0.0), (0.0, 0.0), (300.0, 100.0), 1.0)
    assert abs(s.time - exact.time) < 1e-6
    with pytest.raises(ValueError, match="no compiled kernel"):
        solve_min_time(field, (0.0, 0.0), (300.0, 100.0), 1.0, compiled=True)
    # the env's switch turns the compiled path off here too
    monkeypatch.setenv("AUV_CURRENT_ENV_NUMPY", "1")
    assert not solve_min_time(UniformCurrent(0.3, 0.0), (0.0, 0.0), (300.0, 100.0), 1.0).diagnostics["compiled"]


@pytest.mark.slow
def test_compiled_and_numpy_solvers_agree_on_the_gridded_scenarios():
    from auv_current_env.scenarios import make_scenario

    for name in ("arbitrary", "ocean-sample"):
        sc = make_scenario(name)
        kw = {} if sc.land is None else {"valid": lambda x, y, sc=sc: ~sc.land(x, y)}
        fast = solve_min_time(sc.field, sc.start, sc.goal, U0, **kw)
        ref = solve_min_time(sc.field, sc.start, sc.goal, U0, compiled=False, **kw)
        assert fast.diagnostics["compiled"] and fast.status == ref.status == "optimal"
        assert len(fast.candidates) == len(ref.candidates)
        for a, b in zip(fast.candidates, ref.candidates, strict=True):
            assert abs(a.time - b.time) < 1e-4 and ang_err(a.initial_heading, b.initial_heading) < 1e-6


# --- numpy and compiled twins: the Zermelo right-hand side and the sweep (baselines.optimal.dynamics and
# baselines.optimal.kernels mirror each other; these keep them equal) ------------------------------------------

TWIN_FIELDS = {
    "uniform": UniformCurrent(0.3, -0.2),
    "linear": LinearCurrent(v0=(0.1, -0.2), A=((1e-3, -2e-3), (3e-3, 4e-4)), r0=(10.0, -20.0)),
    "shear": shear_current(U0, 100.0),
    "vortical": VorticalSource(20.0, -30.0, m=-20.0, K=25.0, speed_limit=0.8),
    "double-gyre": DoubleGyre(0.6, 400.0, epsilon=0.25, omega=2 * np.pi / 500.0, x0=-400.0, y0=-200.0),
    "gridded-time": GriddedField(np.linspace(-300.0, 300.0, 13), np.linspace(-250.0, 250.0, 8),
                                 0.4 * np.sin(np.linspace(0, 3, 4 * 8 * 13)).reshape(4, 8, 13),
                                 0.3 * np.cos(np.linspace(0, 2, 4 * 8 * 13)).reshape(4, 8, 13),
                                 np.linspace(0.0, 600.0, 4)),
    "sum": VorticalSource.paper_table_iv(1, -40, 60) + VorticalSource.paper_table_iv(2, 40, -60)
    + UniformCurrent(0.1, 0.05),
}


@pytest.mark.parametrize("name", TWIN_FIELDS)
def test_compiled_zermelo_rhs_is_the_numpy_one(name):
    from baselines.optimal import kernels
    from baselines.optimal.dynamics import make_dynamics, zermelo_rhs

    field = TWIN_FIELDS[name]
    rng = np.random.default_rng(len(name) + 1)
    x, y = rng.uniform(-420.0, 420.0, 300), rng.uniform(-320.0, 320.0, 300)
    psi, t = rng.uniform(-7.0, 7.0, 300), rng.uniform(-100.0, 800.0, 300)
    expected = np.vstack([np.broadcast_to(a, x.shape) for a in zermelo_rhs(field, x, y, psi, t, U0)])
    table = kernels.FieldTable(1)
    assert table.set(0, field)
    got = np.zeros((3, x.size))
    kernels.zermelo_eval(table.kinds[0], table.params[0], table.counts[0], table.blob, U0, x, y, psi, t, got)
    dyn = make_dynamics(field, U0, True)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-13 * max(1.0, np.nanmax(np.abs(expected))))
    np.testing.assert_array_equal(np.vstack(dyn.rhs(x, y, psi, t)), got)


@pytest.mark.parametrize("name", ["vortical", "double-gyre", "gridded-time"])
def test_compiled_sweep_is_the_numpy_sweep(name):
    from baselines.optimal.dynamics import Dynamics, make_dynamics

    field = TWIN_FIELDS[name]
    psi = np.linspace(0.0, 2 * np.pi, 48, endpoint=False)
    args = (np.array([-250.0, 30.0]), psi, 5.0, 7.0, 40, (20.0, -10.0))
    numpy_path = Dynamics(field, U0).sweep(*args)
    compiled = make_dynamics(field, U0, True).sweep(*args)
    for a, b in zip(numpy_path, compiled, strict=True):
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("name", ["vortical", "double-gyre", "sum", "linear"])
def test_compiled_dop853_is_scipys_dop853(name):
    """On a smooth field the compiled port takes scipy's steps and ends at the same point, with the same dense
    output.

    The step sizes agree to ~1e-6 only, not to rounding: the error estimate is a difference of stage
    derivatives that cancels to ~1e-10 of them, so rounding in the right-hand side moves it by ~1e-6.
    """
    from baselines.optimal.dynamics import Dynamics, make_dynamics

    field = TWIN_FIELDS[name]
    psi0, T = np.array([0.3, 0.3 + 1e-6, 2.0, 4.5]), np.array([300.0, 300.0, 250.0, 420.0])
    args = ((-200.0, 50.0), psi0, T, 12.0, 1e-10, 1e-10 * 400.0)
    a = Dynamics(field, U0).integrate(*args, dense=True)
    b = make_dynamics(field, U0, True).integrate(*args, dense=True)
    assert b.t.shape == a.t.shape
    np.testing.assert_allclose(b.t, a.t, rtol=0, atol=1e-5)
    # ... which moves the solution by far less than its global error (metres and radians)
    np.testing.assert_allclose(b.y[:, -1], a.y[:, -1], rtol=0, atol=1e-9)
    s = np.concatenate([np.linspace(0.0, 1.0, 333), a.t[1:-1]])   # at the step boundaries too
    np.testing.assert_allclose(b.sol(s), a.sol(s), rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.sol(0.37), a.sol(0.37), rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.sol(b.t), b.y, rtol=0, atol=1e-9)   # the interpolant passes through the steps
    assert b.sol(0.37).shape == (12,)
    # without dense output: the same steps, no interpolant
    c = make_dynamics(field, U0, True).integrate(*args, dense=False)
    np.testing.assert_array_equal(c.y, b.y)


def test_compiled_dop853_on_a_gridded_field_agrees_to_its_accuracy():
    """On a gridded field the step sequence is sensitive to rounding (the spline is only C2 across cells), so
    the two integrations agree to the integration's accuracy, not bit for bit."""
    from baselines.optimal.dynamics import Dynamics, make_dynamics

    field = TWIN_FIELDS["gridded-time"]
    psi0, T = np.array([0.3, 0.3 + 1e-6, 2.0]), np.array([300.0, 300.0, 250.0])
    args = ((-200.0, 50.0), psi0, T, 12.0, 1e-12, 1e-12 * 400.0)
    a = Dynamics(field, U0).integrate(*args, dense=True)
    b = make_dynamics(field, U0, True).integrate(*args, dense=True)
    np.testing.assert_allclose(b.y[:, -1], a.y[:, -1], rtol=0, atol=1e-5)
    s = np.linspace(0.0, 1.0, 101)
    np.testing.assert_allclose(b.sol(s), a.sol(s), rtol=0, atol=1e-5)


def test_the_solver_kernels_are_warmed_up_and_stamped_on_their_sources():
    from baselines.optimal import kernels

    assert {kernels.zermelo_eval, kernels.zermelo_sweep, kernels.zermelo_dop853} <= set(kernels.ENTRY_KERNELS)
    solve_min_time(shear_current(U0, 100.0), SHEAR_START, SHEAR_GOAL, U0)   # compiles or loads them
    assert not kernels.needs_compiling()


# --- SolverOptions ----------------------------------------------------------------------------------------------


def test_solver_options_are_the_keywords():
    from auv_current_env.io import UnexpectedKeywordError
    from baselines.optimal import SolverOptions

    field = shear_current(U0, 100.0)
    by_keywords = solve_min_time(field, SHEAR_START, SHEAR_GOAL, U0, heading_step=np.deg2rad(1.0), samples=101)
    options = SolverOptions(heading_step=np.deg2rad(1.0), samples=101)
    by_options = solve_min_time(field, SHEAR_START, SHEAR_GOAL, U0, options=options)
    assert by_options.time == by_keywords.time and by_options.initial_heading == by_keywords.initial_heading
    np.testing.assert_array_equal(by_options.x, by_keywords.x)
    # a keyword replaces the setting of the options given
    replaced = solve_min_time(field, SHEAR_START, SHEAR_GOAL, U0, options, samples=51)
    assert replaced.x.size == 51 and replaced.time == by_options.time
    with pytest.raises(TypeError, match="SolverOptions"):
        solve_min_time(field, SHEAR_START, SHEAR_GOAL, U0, options={"samples": 101})
    with pytest.raises(UnexpectedKeywordError, match=r"solve_min_time\(\) got an unexpected keyword argument "
                                                     r"'sampels'.*did you mean 'samples'\?"):
        solve_min_time(field, SHEAR_START, SHEAR_GOAL, U0, sampels=101)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"heading_step": 1.0}, r"heading_step must be a finite number > 0 rad and <= 0.785\d* rad, got 1.0"),
    ({"horizon_margin": -0.1}, "horizon_margin must be a finite number >= 0, got -0.1"),
    ({"sweep_steps": 4}, "sweep_steps must be an integer >= 8, got 4"),
    ({"samples": 64.0}, "samples must be an integer >= 2, got 64.0"),
    ({"newton_iter": True}, "newton_iter must be a positive integer, got True"),
    ({"refine_rounds": False}, "refine_rounds must be a non-negative integer, got False"),
    ({"max_turn_per_step": 0.0}, "max_turn_per_step"),
    ({"compiled": "yes"}, "compiled must be True or False, got 'yes'"),
    ({"land_grid": 8}, "land_grid must be an integer >= 16, got 8"),
    ({"reference_dt": -1.0}, "reference_dt must be a finite number > 0 s, got -1.0"),
    ({"t0": np.nan}, "t0 must be a finite number"),
])
def test_solver_options_are_validated(kwargs, match):
    from baselines.optimal import SolverOptions

    with pytest.raises(ValueError, match=match):
        SolverOptions(**kwargs)
    with pytest.raises(ValueError, match=match):
        solve_min_time(UniformCurrent(0.1, 0.0), (0.0, 0.0), (100.0, 0.0), 1.0, **kwargs)


def test_solver_options_are_frozen():
    import dataclasses

    from baselines.optimal import SolverOptions

    options = SolverOptions(samples=101)
    with pytest.raises(dataclasses.FrozenInstanceError):
        options.samples = 3
    assert dataclasses.replace(options, rtol=1e-9).rtol == 1e-9
    assert SolverOptions(heading_step=np.float64(0.01)).heading_step == 0.01
