"""Property-based fuzzing (issue 8): random fields, starts, goals, seeds, configurations and action sequences.

Properties:

* the env (single and vector) never returns a non-finite or out-of-space observation, a non-finite reward or a
  non-finite info value, whatever the field (sums of eddies, uniform and linear currents, up to several times
  the vehicle's speed), the start, the goal, the seed, the configuration and the actions;
* it raises only the documented errors: ``ValueError`` for a bad action (non-finite, wrong size) or a bad
  configuration, ``RuntimeError`` for a step after the end of an episode -- and a rejected action leaves the
  episode untouched;
* the readers (``EnvConfig``, ``field_from_config``, ``scenario_from_dict``, ``load_scenario_file``) raise only
  ``ValueError`` on arbitrary data;
* the minimum-time solver is never slower than kinematic PN or straight-line tracking on the same field when
  they arrive, never says "unreachable" when one of them arrives, and every hit it reports re-integrates
  (independently, scipy) onto the goal.

CI-fast and deterministic (``derandomize=True``; the whole file takes well under a minute). To hunt for new
counterexamples locally: ``AUV_FUZZ_EXPLORE=1 python -m pytest tests/test_fuzz.py`` (random draws, 20x the
examples).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from independent import reintegrate_miss

import auv_current_env.currents as cur
from auv_current_env.env import AUVCurrentEnv, EnvConfig
from auv_current_env.scenarios import Scenario, field_from_config, load_scenario_file, scenario_from_dict
from auv_current_env.vector import AUVCurrentVectorEnv
from baselines.optimal import pn_arrival_time, solve_min_time, tracking_arrival_time

EXPLORE = os.environ.get("AUV_FUZZ_EXPLORE", "") not in ("", "0")


def fuzz(examples: int) -> settings:
    return settings(max_examples=examples * (20 if EXPLORE else 1), deadline=None, derandomize=not EXPLORE,
                    database=None if not EXPLORE else settings.default.database,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                           HealthCheck.data_too_large])


U0 = 1.544
HALF = 1000.0  # the fuzzed domain is [-1000, 1000]^2 m
BOUNDS = (-HALF, HALF, -HALF, HALF)
coord = st.floats(-0.9 * HALF, 0.9 * HALF)


# -- fields ------------------------------------------------------------------------------------------------------

def eddies(max_peak: float):
    """A Lamb-Oseen vortical source (5.3) with a random centre, source/vortex mix and peak speed [m/s]."""
    return st.builds(lambda x0, y0, m, k, sign, peak: cur.VorticalSource(x0, y0, m, sign * k, speed_limit=peak),
                     coord, coord, st.floats(-60.0, 60.0), st.floats(5.0, 120.0), st.sampled_from([-1.0, 1.0]),
                     st.floats(0.05, max_peak))


def uniforms(max_speed: float):
    return st.builds(cur.UniformCurrent, st.floats(-max_speed, max_speed), st.floats(-max_speed, max_speed))


def linears(max_gradient: float, max_speed: float):
    g = st.floats(-max_gradient, max_gradient)
    return st.builds(lambda v0u, v0v, a, b, c, d, x0, y0: cur.LinearCurrent((v0u, v0v), ((a, b), (c, d)), (x0, y0)),
                     st.floats(-max_speed, max_speed), st.floats(-max_speed, max_speed), g, g, g, g, coord, coord)


def fields(max_peak: float = 3.0, max_uniform: float = 2.5, max_gradient: float = 1.5e-3):
    part = st.one_of(eddies(max_peak), eddies(max_peak), uniforms(max_uniform),
                     linears(max_gradient, 0.5 * max_uniform))
    return st.lists(part, min_size=1, max_size=4).map(lambda parts: parts[0] if len(parts) == 1
                                                      else cur.SumField(parts))


legs = st.tuples(coord, coord, coord, coord).filter(lambda p: math.hypot(p[2] - p[0], p[3] - p[1]) >= 25.0)

# (control_period, physics_dt) pairs the config accepts
periods = st.sampled_from([(1.0, 0.1), (0.5, 0.25), (2.0, 0.5), (1.0, 0.5), (3.0, 0.1)])

configs = st.fixed_dictionaries({
    "action_mode": st.sampled_from(["deflection", "heading", "heading-los"]),
    "current_patch": st.integers(0, 3),
    "patch_spacing": st.floats(1.0, 300.0),
    "reward": st.sampled_from(["time", "energy"]),
    "reward_time_scale": st.floats(1.0, 1000.0),
    "shaping": st.floats(0.0, 5.0),
    "goal_radius": st.floats(1.0, 20.0),
    "start_position_noise": st.floats(0.0, 30.0),
    "start_heading_noise": st.floats(0.0, 1.0),
    "vehicle": st.sampled_from([{}, {"current_gradient_terms": False}]),
})

actions = st.lists(st.floats(-3.0, 3.0), min_size=1, max_size=40)


def _check_step(env, obs, reward, info):
    assert obs.dtype == np.float32 and obs.shape == env.observation_space.shape
    assert np.all(np.isfinite(obs)), obs
    assert env.observation_space.contains(obs)
    assert reward is None or math.isfinite(reward)
    for key in ("elapsed_time", "energy_kj", "distance_to_goal", "deflection", "heading"):
        assert math.isfinite(info[key]), key
    assert np.all(np.isfinite(info["current"])) and np.all(np.isfinite(info["position"]))
    assert np.all(np.isfinite(env.state))
    assert info["reason"] in ("", "goal", "left_domain", "time_limit", "land", "numerical_error")


@fuzz(150)
@given(field=fields(), leg=legs, config=configs, period=periods, time_limit=st.floats(5.0, 150.0),
       seed=st.integers(0, 2**31 - 1), acts=actions, numpy_path=st.booleans())
def test_env_never_returns_a_non_finite_observation_or_reward(field, leg, config, period, time_limit, seed, acts,
                                                              numpy_path):
    if numpy_path:  # no compiled kernel for a FunctionField: the numpy control step (slow, so short episodes)
        field = cur.FunctionField(field.velocity, field.gradient, steady=True)
        time_limit = min(time_limit, 12.0)
    sc = Scenario("fuzz", field, leg[:2], leg[2:], BOUNDS, time_limit)
    env = AUVCurrentEnv(scenario=sc, control_period=period[0], physics_dt=period[1], **config)
    obs, info = env.reset(seed=seed)
    first = obs.copy()
    _check_step(env, obs, None, info)
    done, steps = False, 0
    max_steps = math.ceil(time_limit / period[0]) + 1
    while not done:
        obs, reward, terminated, truncated, info = env.step(np.array([acts[steps % len(acts)]], np.float32))
        steps += 1
        _check_step(env, obs, reward, info)
        assert isinstance(terminated, bool) and isinstance(truncated, bool)
        assert not (terminated and truncated)
        done = terminated or truncated
        assert steps <= max_steps
    assert info["reason"] in ("goal", "left_domain", "time_limit", "land")
    assert info["is_success"] == (info["reason"] == "goal")
    # the last step is a whole number of physics substeps, so truncation may pass the limit by under one substep
    assert info["elapsed_time"] < time_limit + period[1] + 1e-9
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(1, np.float32))
    again, _ = env.reset(seed=seed)
    np.testing.assert_array_equal(again, first)  # same seed, same start


bad_actions = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(lambda a: np.array([a], np.float64)),
    st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), min_size=0, max_size=4)
    .map(lambda v: np.array(v, np.float32)),
    st.sampled_from([np.zeros((1, 1)), np.zeros((2, 1)), np.zeros(()), np.full((1,), np.inf), [math.nan],
                     (1.0, 2.0), [[0.5]], 0.25, "0.5", "left"]),
)


@fuzz(100)
@given(field=fields(), leg=legs, seed=st.integers(0, 1000), action=bad_actions)
def test_env_raises_only_documented_errors_for_any_action(field, leg, seed, action):
    env = AUVCurrentEnv(scenario=Scenario("fuzz", field, leg[:2], leg[2:], BOUNDS, 50.0))
    env.reset(seed=seed)
    before = (env.state, env.time)
    try:  # one real, finite number (not text, bytes, complex or a bool: those are refused)
        array = np.asarray(action)
        value = array.astype(np.float64).reshape(-1)
        valid = array.dtype.kind in "fiu" and value.size == 1 and math.isfinite(value[0])
    except (ValueError, TypeError, OverflowError):
        valid = False
    if valid:
        obs, reward, *_ = env.step(action)
        assert np.all(np.isfinite(obs)) and math.isfinite(reward)
        return
    with pytest.raises(ValueError, match="action"):
        env.step(action)
    np.testing.assert_array_equal(env.state, before[0])  # a rejected action leaves the episode as it was
    assert env.time == before[1]
    obs, reward, *_ = env.step(np.zeros(1, np.float32))
    assert np.all(np.isfinite(obs)) and math.isfinite(reward)


@fuzz(60)
@given(field=fields(), leg=legs, config=configs, n=st.integers(1, 5), seed=st.integers(0, 2**31 - 1),
       acts=st.lists(st.floats(-3.0, 3.0), min_size=5, max_size=40), time_limit=st.floats(5.0, 60.0))
def test_vector_env_never_returns_a_non_finite_observation_or_reward(field, leg, config, n, seed, acts,
                                                                     time_limit):
    sc = Scenario("fuzz", field, leg[:2], leg[2:], BOUNDS, time_limit)
    venv = AUVCurrentVectorEnv(n, scenario=sc, **config)
    obs, _ = venv.reset(seed=seed)
    assert np.all(np.isfinite(obs)) and venv.observation_space.contains(obs)
    ended = 0
    for k in range(int(2.5 * time_limit)):  # long enough for autoresets
        a = np.array([[acts[(k + i) % len(acts)]] for i in range(n)], np.float32)
        obs, reward, terminated, truncated, info = venv.step(a)
        assert obs.dtype == np.float32 and np.all(np.isfinite(obs)) and venv.observation_space.contains(obs)
        assert np.all(np.isfinite(reward))
        assert np.all(np.isfinite(info["position"])) and np.all(np.isfinite(info["current"]))
        assert np.all(np.isfinite(venv.states))
        ended += int(np.sum(terminated | truncated))
    assert ended >= n  # every sub-env ended at least once (time limit at the latest) and was reset


# -- the readers raise only ValueError ---------------------------------------------------------------------------

scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True),
                    st.text(max_size=6))
data = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                     st.dictionaries(st.text(max_size=6), inner, max_size=4)),
                    max_leaves=10)
FIELD_KEYS = ["u", "v", "v0", "A", "r0", "speed", "h", "x0", "y0", "m", "K", "speed_limit", "core_radius",
              "circulation", "amplitude", "length", "epsilon", "omega", "mean", "period", "phase", "x", "y", "t",
              "outside", "parts"]
field_configs = st.builds(lambda kind, rest: {"type": kind, **rest},
                          st.sampled_from(["uniform", "linear", "shear", "vortical-source", "rankine-vortex",
                                           "double-gyre", "tidal", "gridded", "sum", "unknown"]),
                          st.dictionaries(st.sampled_from(FIELD_KEYS), data, max_size=5))


@fuzz(300)
@given(cfg=st.one_of(field_configs, data))
def test_field_reader_raises_only_value_error(cfg):
    try:
        field = field_from_config(cfg)
    except ValueError:
        return
    assert isinstance(field, cur.CurrentField)


@fuzz(300)
@given(cfg=st.dictionaries(st.sampled_from(["name", "description", "field", "start", "goal", "bounds",
                                            "time_limit", "start_heading_deg", "extra"]),
                           st.one_of(data, field_configs), max_size=8))
def test_scenario_reader_raises_only_value_error(cfg):
    try:
        sc = scenario_from_dict(cfg)
    except ValueError:
        return
    assert isinstance(sc, Scenario)


@fuzz(150)
@given(text=st.one_of(st.text(max_size=200),
                      st.lists(st.sampled_from(["name: a", "field: {type: uniform}", "start: [0, 0]",
                                                "goal: [10, 0]", "bounds: [-50, 50, -50, 50]", "time_limit: 9",
                                                "  - x", "[", "}", "\t", ": :", "!!python/name:os.system",
                                                "start_heading_deg: 1e400", "&a [*a]"]), max_size=8)
                      .map("\n".join)))
def test_scenario_file_reader_raises_only_value_error(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("yaml") / "fuzz.yml"
    path.write_text(text, encoding="utf-8")
    with contextlib.suppress(ValueError):
        load_scenario_file(path)


ENV_FIELDS = [f.name for f in dataclasses.fields(EnvConfig)]


@fuzz(300)
@given(kwargs=st.dictionaries(st.sampled_from([*ENV_FIELDS, "goal_radus", "seed"]), data, max_size=3))
def test_env_config_raises_only_value_error(kwargs):
    with contextlib.suppress(ValueError):
        EnvConfig.from_kwargs(**kwargs)


# -- the solver against the baselines ----------------------------------------------------------------------------

# The baselines' own integration (RK4 with the step limited by the current's gradient, the last stretch of
# pursuit in closed form only where the current is locally uniform) is accurate to about 1e-7 relative in most
# fields, also with the goal inside a strong eddy core a few metres wide (where the exploration run once found
# pn_arrival_time 14 ms off, before those two limits). Its worst case found since: a crossing that makes 3 % of
# the vehicle's speed against a strong source, where position errors turn into time errors 30x magnified,
# PN 1.7 ms early in 1194.6 s (1.5e-6). The solver's time may not exceed theirs by more than 1e-5.
BASELINE_TOL = 1e-5


@fuzz(60)
@given(field=fields(max_peak=1.2, max_uniform=0.8, max_gradient=5e-4), leg=legs)
def test_solver_is_never_slower_than_pn_or_tracking(field, leg):
    start, goal = leg[:2], leg[2:]
    assume(150.0 <= math.hypot(goal[0] - start[0], goal[1] - start[1]) <= 1200.0)
    t_pn = pn_arrival_time(field, start, goal, U0)
    t_tr = tracking_arrival_time(field, start, goal, U0)
    sol = solve_min_time(field, start, goal, U0)
    assert sol.status in ("optimal", "unreachable")
    if math.isfinite(t_pn) or math.isfinite(t_tr):
        # a baseline arrived, so a path exists and the fastest extremal is no slower than it
        assert sol.status == "optimal", (t_pn, t_tr, sol.summary())
    if sol.status != "optimal":
        assert not sol.has_path and sol.time == math.inf
        return
    for t_ref in (t_pn, t_tr):
        if math.isfinite(t_ref):
            assert sol.time <= t_ref * (1.0 + BASELINE_TOL), (t_ref, sol.summary())
    assert reintegrate_miss(field, start, goal, sol.initial_heading, sol.time, U0) < 1e-3
