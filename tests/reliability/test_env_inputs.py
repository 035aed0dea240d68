"""Jittered starts in water, and actions and reset arguments that are refused
with a ValueError (or, for torch tensors, taken by value), as the env's docstring states."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils import seeding

import auv_current_env  # noqa: F401
from auv_current_env import currents as cur
from auv_current_env.config import START_DRAWS
from auv_current_env.env import AUVCurrentEnv
from auv_current_env.scenarios import Scenario
from auv_current_env.vector import AUVCurrentVectorEnv

# -- start_position_noise: redrawn from the same generator until the start is in water ------------------------------

def _valid_start(scenario, point) -> bool:
    """Independent check: strictly inside the bounds, off the land mask, finite current there."""
    xmin, xmax, ymin, ymax = scenario.bounds
    if not (xmin < point[0] < xmax and ymin < point[1] < ymax):
        return False
    land = scenario.land
    if land is not None and land(np.array([point[0]]), np.array([point[1]]))[0]:
        return False
    u, v = scenario.field.velocity(np.array([point[0]]), np.array([point[1]]), 0.0)
    return bool(np.isfinite(u[0]) and np.isfinite(v[0]))


def _expected_start(scenario, sigma, seed):
    rng = seeding.np_random(seed)[0]
    while True:
        point = scenario.start + rng.normal(0.0, sigma, size=2)
        if _valid_start(scenario, point):
            return point


def test_jittered_starts_on_the_ocean_sample_are_in_water_and_reproducible():
    """Before: with 1,500 m of jitter, 25 of 200 resets started on land or clipped onto the domain edge."""
    pytest.importorskip("xarray")
    env = AUVCurrentEnv(scenario="ocean-sample", start_position_noise=1500.0)
    scenario = env.scenario
    redrawn = 0
    for seed in range(200):
        obs, info = env.reset(seed=seed)
        start = info["position"]
        assert _valid_start(scenario, start), (seed, start)
        first = scenario.start + seeding.np_random(seed)[0].normal(0.0, 1500.0, size=2)
        redrawn += not _valid_start(scenario, first)
        np.testing.assert_array_equal(start, _expected_start(scenario, 1500.0, seed))
        _, _, terminated, _, info = env.step(np.zeros(1))
        assert info["reason"] not in ("land", "left_domain"), (seed, start)
    assert redrawn >= 10        # the draws the old code clipped to the edge or left on land


def test_the_vector_env_draws_the_same_starts():
    pytest.importorskip("xarray")
    venv = AUVCurrentVectorEnv(num_envs=4, scenario="ocean-sample", start_position_noise=1500.0)
    _, info = venv.reset(seed=10)
    env = AUVCurrentEnv(scenario="ocean-sample", start_position_noise=1500.0)
    for i in range(4):
        np.testing.assert_array_equal(info["position"][i], env.reset(seed=10 + i)[1]["position"])


def test_a_start_that_cannot_be_drawn_in_water_is_a_clear_error():
    class Pockets:   # water only within 1 m of the start and of the goal
        def __call__(self, x, y, t):
            near = (np.hypot(x + 400.0, y) < 1.0) | (np.hypot(x - 400.0, y) < 1.0)
            return np.where(near, 0.0, np.nan), np.where(near, 0.0, np.nan)

    scenario = Scenario("pockets", cur.FunctionField(Pockets()), (-400.0, 0.0), (400.0, 0.0),
                        (-1000.0, 1000.0, -1000.0, 1000.0), 1000.0)
    env = AUVCurrentEnv(scenario=scenario, start_position_noise=1000.0)
    with pytest.raises(ValueError, match=rf"start_position_noise=1000 m: no start in water inside the bounds in "
                                         rf"{START_DRAWS} draws round \(-400.0, 0.0\)"):
        env.reset(seed=0)
    env = AUVCurrentEnv(scenario=scenario)   # without jitter the start itself is used
    env.reset(seed=0)


# -- actions ---------------------------------------------------------------------------------------------------------

BAD_ACTIONS = {
    "string": "0.5",
    "string-array": np.array(["0.5"]),
    "bytes": b"1",
    "complex": 1 + 1j,
    "complex-array": np.array([1 + 1j]),
    "masked": np.ma.masked_array([0.5], mask=[True]),
    "huge-int": 10**400,
    "bool": True,
    "bool-array": np.array([True]),
    "object-array": np.array([0.5], dtype=object),
    "none": [None],
}


@pytest.mark.parametrize("action", list(BAD_ACTIONS.values()), ids=list(BAD_ACTIONS))
def test_actions_that_are_not_real_numbers_are_refused(action):
    env = AUVCurrentEnv(scenario="uniform")
    env.reset(seed=0)
    before = env.state
    with pytest.raises(ValueError, match="action must"):
        env.step(action)
    np.testing.assert_array_equal(env.state, before)     # the episode is untouched
    venv = AUVCurrentVectorEnv(num_envs=1, scenario="uniform")
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="actions must"):
        venv.step(action)


def _first_step(action, num_envs=None):
    if num_envs is None:
        env = AUVCurrentEnv(scenario="uniform")
        env.reset(seed=0)
        return env.step(action)[:2]
    venv = AUVCurrentVectorEnv(num_envs=num_envs, scenario="uniform")
    venv.reset(seed=0)
    return venv.step(action)[:2]


@pytest.mark.parametrize("action", [0.5, np.float32(0.5), [0.5], (0.5,), np.array([[0.5]]),
                                    np.ma.masked_array([0.5], mask=[False])],
                         ids=["float", "float32", "list", "tuple", "2d", "masked-none"])
def test_real_actions_in_any_container_give_the_same_step(action):
    obs, reward = _first_step(action)
    want_obs, want_reward = _first_step(np.array([0.5], np.float32))
    np.testing.assert_array_equal(obs, want_obs)
    assert reward == want_reward


def test_torch_tensors_are_taken_by_value_even_with_requires_grad():
    torch = pytest.importorskip("torch")
    grad = torch.tensor([0.5], dtype=torch.float32, requires_grad=True)   # before: RuntimeError from numpy()
    obs, reward = _first_step(grad)
    want_obs, want_reward = _first_step(np.array([0.5], np.float32))
    np.testing.assert_array_equal(obs, want_obs)
    assert reward == want_reward
    batch = torch.tensor([[0.5], [-0.25]], requires_grad=True)
    obs, reward = _first_step(batch, num_envs=2)
    want_obs, want_reward = _first_step(np.array([[0.5], [-0.25]], np.float32), num_envs=2)
    np.testing.assert_array_equal(obs, want_obs)
    np.testing.assert_array_equal(reward, want_reward)


def test_the_sb3_adapter_checks_actions_as_the_vector_env():
    pytest.importorskip("stable_baselines3")
    from auv_current_env.wrappers.sb3 import SB3VecEnv

    venv = SB3VecEnv(AUVCurrentVectorEnv(num_envs=2, scenario="uniform"))
    venv.reset()
    with pytest.raises(ValueError, match="actions must be real numbers"):
        venv.step(np.array([["0.5"], ["1"]]))
    with pytest.raises(ValueError, match="actions must be real numbers"):
        venv.step(np.array([[1 + 1j], [0]]))


# -- reset arguments -------------------------------------------------------------------------------------------------

@pytest.mark.parametrize(("kwargs", "message"), [
    ({"options": 42}, r"options must be None or a dict of named reset options, got 42"),
    ({"options": ["start_heading"]}, r"options must be None or a dict"),
    ({"seed": 1.5}, r"seed must be None or a non-negative integer, got 1.5"),
    ({"seed": -1}, r"seed must be None or a non-negative integer, got -1"),
    ({"seed": True}, r"seed must be None or a non-negative integer, got True"),
    ({"seed": "3"}, r"seed must be None or a non-negative integer, got '3'"),
])
def test_bad_reset_arguments_are_value_errors(kwargs, message):
    env = AUVCurrentEnv(scenario="uniform")
    with pytest.raises(ValueError, match=message):
        env.reset(**kwargs)
    venv = AUVCurrentVectorEnv(num_envs=2, scenario="uniform")
    if "seed" in kwargs:
        message = r"seed must be None(, a| or a) non-negative integer"
    with pytest.raises(ValueError, match=message):
        venv.reset(**kwargs)


def test_vector_seed_lists_are_checked_entry_by_entry_and_numpy_integers_are_seeds():
    venv = AUVCurrentVectorEnv(num_envs=2, scenario="uniform", start_position_noise=5.0)
    with pytest.raises(ValueError, match=r"seed\[0\] must be None or a non-negative integer, got 1.5"):
        venv.reset(seed=[1.5, 2])
    np.testing.assert_array_equal(venv.reset(seed=np.int64(3))[0], venv.reset(seed=3)[0])
    np.testing.assert_array_equal(venv.reset(seed=[np.int64(3), None])[0][0], venv.reset(seed=3)[0][0])
    env = AUVCurrentEnv(scenario="uniform", start_position_noise=5.0)
    np.testing.assert_array_equal(env.reset(seed=np.int64(4))[0], env.reset(seed=4)[0])


def test_gym_make_envs_refuse_the_same():
    env = gym.make("auv_current_env/R2D4-Uniform-v0")
    env.reset(seed=0)   # first (Gymnasium's passive checker cannot follow a first reset that raised)
    with pytest.raises(ValueError, match="options must be None or a dict"):
        env.reset(options=42)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must"):
        env.step("0.5")
    assert math.isfinite(env.step(np.zeros(1, np.float32))[1])
