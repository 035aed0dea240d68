"""No non-finite number reaches a state, an observation, a reward or an info.

The rule (``auv_current_env.simulation``, ``docs/reliability.md``): a non-finite current is land -- the vehicle stops
at its last finite state in the substep that would have sampled it, and the episode ends ``"land"``; a non-finite
state in a finite current (or a step reward beyond ``simulation.REWARD_LIMIT``) ends it ``"numerical_error"``, with
a ``RuntimeWarning``. Both cost the penalty of leaving the domain. Hand-computed numbers: R2D4 cruises at
sqrt(128.5 / 53.9) = 1.5441 m/s, so a straight run from x = -400 m meets a disc of radius 45 m round the origin after
355 / 1.5441 = 229.9 s.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from conftest import CRUISE_SPEED
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import auv_current_env  # noqa: F401
from auv_current_env import currents as cur
from auv_current_env.env import AUVCurrentEnv
from auv_current_env.scenarios import Scenario
from auv_current_env.vector import AUVCurrentVectorEnv

BOUNDS = (-1000.0, 1000.0, -1000.0, 1000.0)
REASONS = ("", "goal", "left_domain", "time_limit", "land", "numerical_error")
INFO_NUMBERS = ("elapsed_time", "energy_kj", "distance_to_goal", "deflection", "heading")


class Disc:
    """A user's velocity callable: ``(u0, v0)`` outside a disc, ``value`` (NaN or +-inf) inside it (module level, so
    an env holding it pickles)."""

    def __init__(self, centre, radius, value, u0=0.0, v0=0.0):
        self.centre, self.radius, self.value, self.u0, self.v0 = centre, radius, value, u0, v0

    def __call__(self, x, y, t):
        inside = (x - self.centre[0]) ** 2 + (y - self.centre[1]) ** 2 < self.radius ** 2
        return np.where(inside, self.value, self.u0), np.where(inside, self.value, self.v0)


def disc_scenario(value=math.nan, centre=(0.0, 0.0), radius=45.0, start=(-400.0, 0.0), goal=(400.0, 0.0),
                  u0=0.0, v0=0.0, time_limit=1500.0):
    field = cur.FunctionField(Disc(centre, radius, value, u0, v0))   # gradient by finite differences, as users do
    return Scenario("disc", field, start, goal, BOUNDS, time_limit)


def check_single(env, obs, reward, info):
    space = env.observation_space
    assert obs.dtype == np.float32 and np.all(np.isfinite(obs)) and space.contains(obs), obs
    assert reward is None or math.isfinite(reward)
    for key in INFO_NUMBERS:
        assert math.isfinite(info[key]), key
    assert np.all(np.isfinite(info["current"])) and np.all(np.isfinite(info["position"]))
    assert np.all(np.isfinite(env.unwrapped.state))
    assert info["reason"] in REASONS


def check_vector(venv, obs, reward, info):
    assert obs.dtype == np.float32 and np.all(np.isfinite(obs))
    assert all(venv.single_observation_space.contains(o) for o in obs)
    assert reward is None or np.all(np.isfinite(reward))
    for key in INFO_NUMBERS:
        assert np.all(np.isfinite(info[key])), key
    assert np.all(np.isfinite(info["current"])) and np.all(np.isfinite(info["position"]))
    assert np.all(np.isfinite(venv.states))
    assert set(info["reason"]) <= set(REASONS)


def run_straight(env, steps=2000):
    """Fly deflection 0 until the episode ends; every step checked. Returns (steps taken, last reward, last info)."""
    obs, info = env.reset(seed=0)
    check_single(env, obs, None, info)
    for k in range(1, steps + 1):
        obs, reward, terminated, truncated, info = env.step(np.zeros(1, np.float32))
        check_single(env, obs, reward, info)
        if terminated or truncated:
            return k, reward, info, terminated
    raise AssertionError("the episode did not end")


# -- the cases -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("patch", [0, 3])
@pytest.mark.parametrize("value", [math.nan, math.inf], ids=["nan", "inf"])
def test_a_non_finite_region_is_land_and_ends_the_episode_where_it_begins(value, patch):
    """Before: NaN in the state at step 230, 1,270 more steps of NaN observations and rewards, ``time_limit``."""
    env = AUVCurrentEnv(scenario=disc_scenario(value), current_patch=patch, patch_spacing=50.0)
    steps, reward, info, terminated = run_straight(env)
    assert terminated and info["reason"] == "land" and not info["is_success"]
    assert steps == 230
    # stopped at the last finite state: outside the disc, less than one 0.1 s substep (0.155 m) before its edge
    # (the finite-difference gradient, 1 mm wide, meets the disc 1 mm early)
    x, y = info["position"]
    assert -45.0 - 0.16 <= x <= -45.0 and y == 0.0
    assert 355.0 / CRUISE_SPEED - 0.11 <= info["elapsed_time"] <= 355.0 / CRUISE_SPEED + 1e-9
    # the penalty of leaving the domain, -(1500 / 100 + 1), plus -dt/tau + (d_before - d_after) / (U0 tau) ~ 0
    assert abs(reward + 16.0) < 1e-3


def test_the_vector_env_and_the_sb3_adapter_end_the_same_way():
    pytest.importorskip("stable_baselines3")
    from auv_current_env.wrappers.sb3 import SB3VecEnv

    venv = AUVCurrentVectorEnv(num_envs=2, scenario=disc_scenario())
    obs, info = venv.reset(seed=0)
    check_vector(venv, obs, None, info)
    for k in range(1, 300):
        obs, reward, terminated, truncated, info = venv.step(np.zeros((2, 1), np.float32))
        check_vector(venv, obs, reward, info)
        if terminated.any():
            steps = k
            break
    assert steps == 230 and terminated.all() and not truncated.any()
    assert info["reason"].tolist() == ["land", "land"]
    assert np.all(np.abs(reward + 16.0) < 1e-3)

    sb3 = SB3VecEnv(AUVCurrentVectorEnv(num_envs=2, scenario=disc_scenario()))
    sb3.seed(0)
    obs = sb3.reset()
    for k in range(1, 300):
        obs, reward, done, infos = sb3.step(np.zeros((2, 1), np.float32))
        assert np.all(np.isfinite(obs)) and reward.dtype == np.float32 and np.all(np.isfinite(reward))
        if done.any():
            steps = k
            break
    assert steps == 230 and done.all()
    assert [i["reason"] for i in infos] == ["land", "land"]
    assert all(np.all(np.isfinite(i["terminal_observation"])) for i in infos)


def test_nan_next_to_the_goal_does_not_stop_an_arrival():
    # a NaN disc of 1 m radius 3 m from the goal (2 m at its nearest), inside the 5 m goal radius: arrival first
    env = AUVCurrentEnv(scenario=disc_scenario(radius=1.0, centre=(400.0, 3.0)))
    steps, reward, info, terminated = run_straight(env)
    assert info["reason"] == "goal" and steps == math.ceil(795.0 / CRUISE_SPEED)


def test_nan_everywhere_is_refused_at_construction():
    everywhere = Scenario("nan", cur.FunctionField(lambda x, y, t: (np.full_like(x, np.nan), x * 0.0)),
                          (-400.0, 0.0), (400.0, 0.0), BOUNDS, 1500.0)
    with pytest.raises(ValueError, match=r"current at the start \(-400.0, 0.0\) is not finite"):
        AUVCurrentEnv(scenario=everywhere)
    with pytest.raises(ValueError, match=r"current at the start"):
        AUVCurrentVectorEnv(num_envs=2, scenario=everywhere)
    with pytest.raises(ValueError, match=r"current at the goal \(400.0, 0.0\) is not finite"):
        AUVCurrentEnv(scenario=disc_scenario(centre=(400.0, 0.0), radius=10.0))


@pytest.mark.parametrize(("field", "message"), [
    ("{type: linear, A: [[1e308, 0], [0, 1e308]]}", r"current at the start \(-400.0, 0.0\) is not finite"),
    ("{type: linear, A: [[1e308, 0], [0, 1e308]], r0: [-400, 0]}", r"gradient at the start .* is 1e\+308 1/s"),
    ("{type: shear, h: 1e-300}", r"gradient at the start .* is 1.544e\+300 1/s; an RK4 step of physics_dt=0.1 s "
                                 r"resolves at most 27.85 1/s"),
])
def test_absurd_yaml_fields_are_refused_at_construction(tmp_path, field, message):
    path = tmp_path / "absurd.yml"
    path.write_text(f"name: absurd\nfield: {field}\nstart: [-400, 0]\ngoal: [400, 0]\n"
                    "bounds: [-1000, 1000, -1000, 1000]\ntime_limit: 1500\n", encoding="utf-8")
    with pytest.raises(ValueError, match=message):
        AUVCurrentEnv(scenario=str(path))
    with pytest.raises(ValueError, match=message):
        AUVCurrentVectorEnv(num_envs=2, scenario=str(path))


def _nan_outside_grid(x_hi=100.0):
    x, y = np.linspace(-1000.0, x_hi, 12), np.linspace(-1000.0, 1000.0, 21)
    u = np.full((21, 12), 0.05)
    # heading east from the start, the goal (inside the grid) to the north: the vehicle leaves the grid at x = 100
    return Scenario("grid", cur.GriddedField(x, y, u, 0.0 * u, outside="nan"), (-400.0, 0.0), (-400.0, 500.0),
                    BOUNDS, 1500.0, start_heading=0.0)


@pytest.mark.parametrize("numpy_path", [False, True], ids=["compiled", "numpy"])
def test_leaving_a_grid_whose_outside_is_nan_is_land_on_both_paths(monkeypatch, numpy_path):
    if numpy_path:
        monkeypatch.setenv("AUV_CURRENT_ENV_NUMPY", "1")
    env = AUVCurrentEnv(scenario=_nan_outside_grid())
    steps, reward, info, terminated = run_straight(env)
    assert env._compiled is not numpy_path
    assert info["reason"] == "land" and terminated
    x, y = info["position"]
    assert 100.0 - 0.17 <= x <= 100.0 and abs(y) < 1e-9      # 0.05 m/s more than cruise: 0.16 m a substep
    assert steps == math.ceil(500.0 / (CRUISE_SPEED + 0.05))
    venv = AUVCurrentVectorEnv(num_envs=2, scenario=_nan_outside_grid())
    venv.reset(seed=0)
    for _ in range(steps):
        obs, reward_v, terminated_v, _, info_v = venv.step(np.zeros((2, 1)))
        check_vector(venv, obs, reward_v, info_v)
    assert terminated_v.all() and info_v["reason"].tolist() == ["land", "land"]
    np.testing.assert_array_equal(info_v["position"][0], info["position"])   # the single env's bits
    assert reward_v[0] == reward


def test_compiled_and_numpy_paths_stop_at_the_same_state(monkeypatch):
    compiled = AUVCurrentEnv(scenario=_nan_outside_grid())
    a = run_straight(compiled)
    monkeypatch.setenv("AUV_CURRENT_ENV_NUMPY", "1")
    numpy_env = AUVCurrentEnv(scenario=_nan_outside_grid())
    b = run_straight(numpy_env)
    assert a[0] == b[0] and a[2]["reason"] == b[2]["reason"] == "land"
    np.testing.assert_allclose(compiled.state, numpy_env.state, rtol=0, atol=1e-9)


# -- a non-finite state in a finite current: numerical_error --------------------------------------------------------

def _uniform(u=0.1):
    return Scenario("still", cur.UniformCurrent(u, 0.0), (-400.0, 0.0), (400.0, 0.0), BOUNDS, 1500.0)


@pytest.mark.parametrize("numpy_path", [False, True], ids=["compiled", "numpy"])
def test_a_state_that_overflows_ends_with_numerical_error(monkeypatch, numpy_path):
    if numpy_path:
        monkeypatch.setenv("AUV_CURRENT_ENV_NUMPY", "1")
    env = AUVCurrentEnv(scenario=_uniform())
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.zeros(1))
    env.unwrapped._state[3] = 1e200     # surge drag X_uu u^2 overflows in the next substep
    before, time_before = env.state, env.unwrapped.time
    with pytest.warns(RuntimeWarning, match="numerical_error"):
        obs, reward, terminated, truncated, info = env.step(np.zeros(1))
    check_single(env, obs, reward, info)
    assert terminated and not truncated and info["reason"] == "numerical_error" and not info["is_success"]
    np.testing.assert_array_equal(env.state, before)      # stopped at the last finite state: no substep taken
    assert info["elapsed_time"] == time_before
    assert reward == -(1500.0 / 100.0 + 1.0)               # no time, no distance: the penalty alone
    assert obs[5] == 10.0                                  # u / U0 clipped to the observation bound


@pytest.mark.parametrize("numpy_path", [False, True], ids=["compiled", "numpy"])
def test_the_vector_env_ends_only_the_failing_sub_env(monkeypatch, numpy_path):
    if numpy_path:
        monkeypatch.setenv("AUV_CURRENT_ENV_NUMPY", "1")
    venv = AUVCurrentVectorEnv(num_envs=3, scenario=_uniform())
    venv.reset(seed=0)
    venv.step(np.zeros((3, 1)))
    venv.sim[1, 3] = 1e200
    with pytest.warns(RuntimeWarning, match=r"sub-env\(s\) \[1\] ended with reason 'numerical_error'"):
        obs, reward, terminated, truncated, info = venv.step(np.zeros((3, 1)))
    check_vector(venv, obs, reward, info)
    assert terminated.tolist() == [False, True, False]
    assert info["reason"].tolist() == ["", "numerical_error", ""]
    assert reward[1] == -16.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        obs, reward, terminated, truncated, info = venv.step(np.zeros((3, 1)))   # autoreset of sub-env 1
    check_vector(venv, obs, reward, info)
    assert info["reason"].tolist() == ["", "", ""]


def test_a_reward_beyond_the_limit_is_a_numerical_error():
    # a 1e34 m/s current is finite and uniform (no gradient): the first substep carries the vehicle 1e33 m out,
    # and the shaping term would be ~6e30, beyond simulation.REWARD_LIMIT (1e30, finite in float32)
    env = AUVCurrentEnv(scenario=_uniform(1e34))
    env.reset(seed=0)
    with pytest.warns(RuntimeWarning, match="numerical_error"):
        obs, reward, terminated, truncated, info = env.step(np.zeros(1))
    check_single(env, obs, reward, info)
    assert terminated and info["reason"] == "numerical_error" and reward == -16.0
    venv = AUVCurrentVectorEnv(num_envs=2, scenario=_uniform(1e34))
    venv.reset(seed=0)
    with pytest.warns(RuntimeWarning, match="numerical_error"):
        obs, reward, terminated, truncated, info = venv.step(np.zeros((2, 1)))
    check_vector(venv, obs, reward, info)
    assert info["reason"].tolist() == ["numerical_error"] * 2 and reward.tolist() == [-16.0, -16.0]


# -- the property: random fields with non-finite regions ------------------------------------------------------------

coord = st.floats(-800.0, 800.0)
discs = st.tuples(st.floats(-700.0, 700.0), st.floats(-700.0, 700.0), st.floats(5.0, 400.0),
                  st.sampled_from([math.nan, math.inf, -math.inf]))
configs = st.fixed_dictionaries({
    "action_mode": st.sampled_from(["deflection", "heading", "heading-los"]),
    "current_patch": st.sampled_from([0, 2]),
    "patch_spacing": st.floats(10.0, 200.0),
    "start_position_noise": st.sampled_from([0.0, 30.0]),
    "control_period": st.sampled_from([1.0, 5.0]),
})
PROPERTY = settings(max_examples=30, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


def _clear(disc, point, margin):
    return math.hypot(point[0] - disc[0], point[1] - disc[1]) > disc[2] + margin


@PROPERTY
@given(disc=discs, start=st.tuples(coord, coord), goal=st.tuples(coord, coord), background=st.tuples(
    st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)), config=configs, seed=st.integers(0, 2**16),
    acts=st.lists(st.floats(-1.0, 1.0), min_size=1, max_size=25))
def test_property_no_non_finite_number_reaches_an_observation_or_a_reward(disc, start, goal, background, config,
                                                                          seed, acts):
    assume(math.hypot(goal[0] - start[0], goal[1] - start[1]) > 50.0)
    assume(_clear(disc, start, 100.0) and _clear(disc, goal, 1.0))   # 100 m: room for the start jitter
    scenario = disc_scenario(disc[3], disc[:2], disc[2], start, goal, *background, time_limit=200.0)
    env = AUVCurrentEnv(scenario=scenario, **config)
    obs, info = env.reset(seed=seed)
    check_single(env, obs, None, info)
    for a in acts:
        obs, reward, terminated, truncated, info = env.step(np.array([a]))
        check_single(env, obs, reward, info)
        if terminated or truncated:
            break
    venv = AUVCurrentVectorEnv(num_envs=2, scenario=scenario, **config)
    obs, info = venv.reset(seed=seed)
    check_vector(venv, obs, None, info)
    for a in acts:
        obs, reward, terminated, truncated, info = venv.step(np.array([[a], [-a]]))
        check_vector(venv, obs, reward, info)


@PROPERTY
@given(x_range=st.tuples(st.floats(-1000.0, -300.0), st.floats(300.0, 1000.0)), speed=st.floats(-1.5, 1.5),
       config=configs, seed=st.integers(0, 2**16), acts=st.lists(st.floats(-1.0, 1.0), min_size=1, max_size=40))
def test_property_compiled_path_over_grids_that_end_in_nan(x_range, speed, config, seed, acts):
    """The compiled kernel's side of the rule: gridded fields with ``outside="nan"`` smaller than the domain."""
    x, y = np.linspace(x_range[0], x_range[1], 9), np.linspace(-1000.0, 1000.0, 9)
    u = np.full((9, 9), speed)
    field = cur.GriddedField(x, y, u, 0.3 * u[::-1], outside="nan")
    scenario = Scenario("grid", field, (x_range[0] + 150.0, 0.0), (x_range[1] - 150.0, 50.0), BOUNDS, 300.0)
    env = AUVCurrentEnv(scenario=scenario, **config)
    obs, info = env.reset(seed=seed)
    assert env._compiled
    check_single(env, obs, None, info)
    for a in acts:
        obs, reward, terminated, truncated, info = env.step(np.array([a]))
        check_single(env, obs, reward, info)
        if terminated or truncated:
            break
    venv = AUVCurrentVectorEnv(num_envs=2, scenario=scenario, **config)
    obs, info = venv.reset(seed=seed)
    check_vector(venv, obs, None, info)
    for a in acts:
        obs, reward, terminated, truncated, info = venv.step(np.array([[a], [-a]]))
        check_vector(venv, obs, reward, info)
