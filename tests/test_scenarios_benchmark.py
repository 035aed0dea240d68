"""The benchmark's random scenarios: ``random-eddies-strong`` and ``ocean-sample-random``, the redraw
of an ``accept`` predicate, ``baselines.reachability.solver_reachable``, and the existing draws unchanged."""

from __future__ import annotations

import copy
import dataclasses
import pickle

import gymnasium as gym
import numpy as np
import pytest
from conftest import U0

import auv_current_env  # noqa: F401  (registers the ids)
from auv_current_env.scenarios import get_factory, make_scenario
from auv_current_env.scenarios.builtin import (
    OCEAN_ENDPOINT_CLEARANCE,
    OCEAN_ENDPOINT_MARGIN,
    OCEAN_ENDPOINT_SEPARATION,
)
from auv_current_env.scenarios.random_eddies import STRONG_PEAK_RANGE
from baselines.reachability import solver_reachable

GENERIC = "auv_current_env/R2D4-v0"


def _params(scenario) -> np.ndarray:
    """Everything a random-eddies scenario is made of, as one array (eddies, start, goal, bounds, limit)."""
    eddies = [[e.x0, e.y0, e.K, e.core_radius] for e in scenario.field.parts]
    return np.concatenate([np.ravel(eddies), scenario.start, scenario.goal, scenario.bounds, [scenario.time_limit]])


def _sampled_peak(scenario, size: float = 1200.0, n: int = 97, ring_points: int = 24) -> float:
    """The largest current speed on an n x n grid over the domain padded by 10 % and on every eddy's peak ring."""
    half = 0.5 * size
    grid = np.linspace(-half - 0.1 * size, half + 0.1 * size, n)
    gx, gy = np.meshgrid(grid, grid)
    xs, ys = [gx.ravel()], [gy.ravel()]
    angles = np.linspace(0.0, 2.0 * np.pi, ring_points, endpoint=False)
    for e in scenario.field.parts:
        xs.append(e.x0 + e.peak_radius * np.cos(angles))
        ys.append(e.y0 + e.peak_radius * np.sin(angles))
    return float(np.max(scenario.field.speed(np.concatenate(xs), np.concatenate(ys))))


# -- random-eddies-strong -----------------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(8))
def test_strong_peak_current_is_drawn_in_1_2_to_1_5_design_speeds(seed):
    scenario = make_scenario("random-eddies-strong", np.random.default_rng(seed))
    low, high = STRONG_PEAK_RANGE
    assert (low, high) == (1.2, 1.5)
    peak = _sampled_peak(scenario)          # the samples the factory scales on: exactly the drawn peak
    assert low * U0 * (1 - 1e-12) <= peak <= high * U0 * (1 + 1e-12)
    fine = _sampled_peak(scenario, n=385, ring_points=96)   # the true maximum, to well under 1 %
    assert peak <= fine <= 1.02 * peak
    assert f"peak current {peak / U0:.0%}" in scenario.description


def test_strong_first_draw_is_the_random_eddies_layout_scaled_up():
    for seed in range(5):
        weak = make_scenario("random-eddies", np.random.default_rng(seed))
        strong = make_scenario("random-eddies-strong", np.random.default_rng(seed))
        np.testing.assert_array_equal(strong.start, weak.start)
        np.testing.assert_array_equal(strong.goal, weak.goal)
        ratio = {e.K / w.K for e, w in zip(strong.field.parts, weak.field.parts, strict=True)}
        assert max(ratio) == pytest.approx(min(ratio), rel=1e-12) and min(ratio) > 1.2 / 0.7
        assert [e.core_radius for e in strong.field.parts] == [w.core_radius for w in weak.field.parts]


def test_strong_time_limit_holds_the_solver_optimum():
    for seed in range(3):
        scenario = make_scenario("random-eddies-strong", np.random.default_rng(seed))
        assert scenario.time_limit >= 6.0 * scenario.distance / U0
        assert solver_reachable(scenario)


def test_strong_accepted_draw_is_reproducible_from_the_seed():
    a = make_scenario("random-eddies-strong", np.random.default_rng(11), accept=solver_reachable)
    b = make_scenario("random-eddies-strong", np.random.default_rng(11), accept=solver_reachable)
    np.testing.assert_array_equal(_params(a), _params(b))


class _RejectFirst:
    """Refuses the first ``k`` scenarios it is shown, accepts every later one."""

    def __init__(self, k: int):
        self.k, self.seen = k, 0

    def __call__(self, scenario) -> bool:
        self.seen += 1
        return self.seen > self.k


@pytest.mark.parametrize("k", [0, 1, 3])
def test_a_predicate_refusing_k_draws_gives_the_next_draw_of_the_stream(k):
    accept = _RejectFirst(k)
    got = make_scenario("random-eddies-strong", np.random.default_rng(5), accept=accept)
    assert accept.seen == k + 1
    stream = np.random.default_rng(5)
    draws = [make_scenario("random-eddies-strong", stream) for _ in range(k + 1)]
    np.testing.assert_array_equal(_params(got), _params(draws[-1]))
    if k:
        assert not np.array_equal(_params(got), _params(draws[0]))


def test_accept_none_leaves_the_draw_stream_untouched():
    plain, default, taking = (np.random.default_rng(9) for _ in range(3))
    a = make_scenario("random-eddies-strong", plain)
    b = make_scenario("random-eddies-strong", default, accept=None)
    c = make_scenario("random-eddies-strong", taking, accept=lambda s: True)
    np.testing.assert_array_equal(_params(a), _params(b))
    np.testing.assert_array_equal(_params(a), _params(c))
    after = [g.bit_generator.state for g in (plain, default, taking)]
    assert after[0] == after[1] == after[2]


def test_exhausted_redraws_raise_naming_the_option():
    accept = _RejectFirst(10 ** 6)
    with pytest.raises(ValueError, match=r"accept.*refused every one; raise max_draws"):
        make_scenario("random-eddies-strong", np.random.default_rng(0), accept=accept, max_draws=3)
    assert accept.seen == 3
    with pytest.raises(ValueError, match="accept must be a callable"):
        make_scenario("random-eddies-strong", np.random.default_rng(0), accept="solver_reachable")
    with pytest.raises(ValueError, match="max_draws must be a positive integer"):
        make_scenario("random-eddies-strong", np.random.default_rng(0), max_draws=0)


@pytest.mark.parametrize("bad", [(1.5, 1.2), (0.0, 1.0), (1.2,), "strong", (1.2, float("nan"))])
def test_strong_peak_range_is_checked(bad):
    with pytest.raises(ValueError, match="peak_range must be two numbers"):
        make_scenario("random-eddies-strong", np.random.default_rng(0), peak_range=bad)


def test_env_with_solver_reachable_pickles_and_deep_copies():
    env = gym.make(GENERIC, scenario="random-eddies-strong", scenario_options={"accept": solver_reachable})
    want, _ = env.reset(seed=4)
    for copied in (pickle.loads(pickle.dumps(env)), copy.deepcopy(env)):
        assert copied.unwrapped.config.scenario_options["accept"] is solver_reachable
        got, _ = copied.reset(seed=4)
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(_params(copied.unwrapped.scenario), _params(env.unwrapped.scenario))
    assert pickle.loads(pickle.dumps(solver_reachable)) is solver_reachable


# -- solver_reachable ---------------------------------------------------------------------------------------------

def test_solver_reachable_refuses_a_short_time_limit_and_tight_bounds():
    scenario = make_scenario("vortex-pair-3")    # the optimum passes north of source No. 1, y up to ~82 m
    assert solver_reachable(scenario)
    assert not solver_reachable(dataclasses.replace(scenario, time_limit=400.0))   # t* ~ 519 s
    b = scenario.bounds
    assert not solver_reachable(dataclasses.replace(scenario, bounds=(b[0], b[1], b[2], 40.0)))


# -- ocean-sample-random ------------------------------------------------------------------------------------------

def test_ocean_random_endpoints_are_on_water_inside_the_bounds_and_apart():
    angles = np.linspace(0.0, 2.0 * np.pi, 8, endpoint=False)
    for seed in range(50):
        scenario = make_scenario("ocean-sample-random", np.random.default_rng(seed))
        b = scenario.bounds
        span = np.array([b[1] - b[0], b[3] - b[2]])
        low = np.array([b[0], b[2]]) + OCEAN_ENDPOINT_MARGIN * span
        high = np.array([b[1], b[3]]) - OCEAN_ENDPOINT_MARGIN * span
        for p in (scenario.start, scenario.goal):
            assert np.all(low <= p) and np.all(p <= high)
            x = np.concatenate([[p[0]], p[0] + OCEAN_ENDPOINT_CLEARANCE * np.cos(angles)])
            y = np.concatenate([[p[1]], p[1] + OCEAN_ENDPOINT_CLEARANCE * np.sin(angles)])
            assert not scenario.land(x, y).any()
        assert scenario.distance >= OCEAN_ENDPOINT_SEPARATION * span.min()
        assert scenario.time_limit >= 2.5 * scenario.distance / U0


def test_ocean_random_endpoints_are_reproducible_and_vary():
    a = make_scenario("ocean-sample-random", np.random.default_rng(3))
    b = make_scenario("ocean-sample-random", np.random.default_rng(3))
    c = make_scenario("ocean-sample-random", np.random.default_rng(4))
    np.testing.assert_array_equal(np.concatenate([a.start, a.goal]), np.concatenate([b.start, b.goal]))
    assert not np.array_equal(a.start, c.start)
    env = gym.make(GENERIC, scenario="ocean-sample-random")
    first = [env.reset(seed=s)[1]["position"].copy() for s in (3, 4, 3)]
    np.testing.assert_array_equal(first[0], first[2])
    np.testing.assert_array_equal(first[0], a.start)
    assert not np.array_equal(first[0], first[1])


def test_ocean_random_accept_redraws_from_the_same_stream():
    accept = _RejectFirst(2)
    got = make_scenario("ocean-sample-random", np.random.default_rng(8), accept=accept)
    stream = np.random.default_rng(8)
    third = [make_scenario("ocean-sample-random", stream) for _ in range(3)][-1]
    np.testing.assert_array_equal(np.concatenate([got.start, got.goal]), np.concatenate([third.start, third.goal]))


# -- the existing draws, unchanged (values computed with the code before these scenarios) ------------------------

RANDOM_EDDIES_BEFORE = {
    0: (8, [302.2507556930401, -274.7449468263776], [-456.9382729143022, -97.35712338204121], 2525.0,
        [-276.2559434833556, -550.8317712765663, 79.1835762282164, 149.9704157158692], -76.34537423785238),
    1: (5, [-227.57097187372176, -346.13495104937056], [479.32392148045517, 16.38995725883626], 2573.0,
        [540.5564355911224, -427.0084647364395, 84.18594404537431, 149.49263710357607], -95.4232865427915),
    7: (8, [165.45903310522283, -375.75186787552815], [351.975807292044, 453.84713456787915], 2754.0,
        [476.65656116349055, 330.8228282942322, 166.89275009177192, 186.14331636678045], 62.55645131751302),
}


@pytest.mark.parametrize("seed", sorted(RANDOM_EDDIES_BEFORE))
def test_random_eddies_draws_unchanged(seed):
    n, start, goal, limit, first, last_k = RANDOM_EDDIES_BEFORE[seed]
    scenario = make_scenario("random-eddies", np.random.default_rng(seed))
    e = scenario.field.parts
    assert len(e) == n
    assert scenario.start.tolist() == start and scenario.goal.tolist() == goal and scenario.time_limit == limit
    assert [e[0].x0, e[0].y0, e[0].K, e[0].core_radius] == first and last_k == e[-1].K
    hard = make_scenario("random-eddies", np.random.default_rng(3), difficulty="hard")
    assert hard.start.tolist() == [-72.85563761556881, 263.8795703780173] and hard.time_limit == 7886.0
    assert hard.field.parts[0].K == -145.81139668897293


def test_ocean_sample_unchanged_and_fixed():
    assert not get_factory("ocean-sample").randomized
    scenario = make_scenario("ocean-sample")
    assert scenario.start.tolist() == [-2000.0, -300.0] and scenario.goal.tolist() == [1800.0, 300.0]
    assert scenario.bounds.tolist() == [-2438.8913723857067, 2438.8913723857067, -2223.9525057388805,
                                        2223.9525057388805]
    assert scenario.time_limit == 6000.0 and scenario.name == "ocean-sample"
