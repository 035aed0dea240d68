"""The env, the vector env and the vehicle under bad input and currents faster than the vehicle
(``auv_current_env.env``, ``.vector``, ``.vehicle``): a bad value is a ``ValueError`` naming the parameter, the
value and what is allowed (the table in ``docs/reliability.md``); a strong current keeps every observation,
reward and info finite.

Moved from ``tests/test_reliability.py`` (issue 8), which was organised by the issue, not by module.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import auv_current_env  # noqa: F401  (registers the env ids)
from auv_current_env.env import AUVCurrentEnv
from auv_current_env.vector import AUVCurrentVectorEnv
from auv_current_env.vehicle import R2D4Params

from .common import STRONG_FIELDS, bad_input_tests, scenario


def _env_step(action):
    env = AUVCurrentEnv(scenario="uniform")
    env.reset(seed=0)
    env.step(action)


def _vector_step(actions):
    venv = AUVCurrentVectorEnv(2, scenario="uniform")
    venv.reset(seed=0)
    venv.step(actions)


def _reset(options):
    AUVCurrentEnv(scenario="uniform").reset(seed=0, options=options)


BAD_INPUT = [
    # negative or zero speeds
    ("vehicle-speed-zero", lambda: R2D4Params(design_speed=0.0), r"design_speed must be a finite number > 0, got 0\.0"),
    ("env-vehicle-speed-negative", lambda: AUVCurrentEnv(vehicle={"design_speed": -1.5}),
     r"design_speed must be a finite number > 0, got -1\.5"),
    ("env-action-nan", lambda: _env_step(np.array([math.nan], np.float32)), r"action must be finite, got"),
    ("env-action-two-values", lambda: _env_step(np.zeros(2)),
     r"action must hold exactly one value \(shape \(1,\)\), got shape \(2,\)"),
    ("vector-actions-misshaped", lambda: _vector_step(np.zeros((3, 1))),
     r"actions must have shape \(2, 1\), got \(3, 1\)"),
    ("vector-actions-inf", lambda: _vector_step(np.array([[0.0], [math.inf]])),
     r"actions must be finite, got non-finite values at \[1\]"),
    ("reset-start-heading-nan", lambda: _reset({"start_heading": math.nan}),
     r"start_heading must be a finite number, got nan"),
    # unknown configuration keys, with the closest valid name
    ("env-option-typo", lambda: AUVCurrentEnv(goal_radus=3.0),
     r"unknown AUVCurrentEnv option 'goal_radus'; did you mean 'goal_radius'\? \(valid: scenario, "),
    ("env-vehicle-typo", lambda: AUVCurrentEnv(vehicle={"mas": 1000.0}),
     r"unknown vehicle parameter 'mas'; did you mean 'mass'\? \(valid: mass, "),
    ("env-autopilot-typo", lambda: AUVCurrentEnv(autopilot={"kpp": 1.0}),
     r"unknown autopilot gain 'kpp'; did you mean 'kp'\? \(valid: kp, ki, kd"),
    ("reset-option-unknown", lambda: _reset({"start_headin": 0.0}),
     r"unknown reset option\(s\) \['start_headin'\] \(allowed: 'start_heading'\)"),
    ("env-goal-radius-zero", lambda: AUVCurrentEnv(goal_radius=0.0),
     r"goal_radius must be a finite number > 0 m, got 0\.0"),
    ("env-physics-dt-not-divisor", lambda: AUVCurrentEnv(control_period=1.0, physics_dt=0.3),
     r"control_period \(1 s\) must be a whole multiple of physics_dt \(0\.3 s\)"),
    ("env-current-patch-float", lambda: AUVCurrentEnv(current_patch=2.0),
     r"current_patch must be an integer >= 0 and <= 15, got 2\.0"),
    ("env-action-mode", lambda: AUVCurrentEnv(action_mode="throttle"),
     r"action_mode must be one of \('deflection', 'heading', 'heading-los'\), got 'throttle'"),
    ("vector-num-envs-zero", lambda: AUVCurrentVectorEnv(0), r"num_envs must be a positive integer, got 0"),
]


test_bad_input, test_bad_input_ids_are_unique_and_documented = bad_input_tests(BAD_INPUT)


def _assert_finite_info(info):
    for key in ("elapsed_time", "energy_kj", "distance_to_goal", "deflection", "heading"):
        assert math.isfinite(info[key]), key
    assert np.all(np.isfinite(info["current"])) and np.all(np.isfinite(info["position"]))


@pytest.mark.parametrize("mode", ["deflection", "heading", "heading-los"])
@pytest.mark.parametrize("name", list(STRONG_FIELDS))
def test_env_stays_physical_when_the_current_outruns_the_vehicle(name, mode):
    time_limit = 60.0 if name.startswith("numpy") else 600.0
    env = gym.make("auv_current_env/R2D4-v0", scenario=scenario(STRONG_FIELDS[name], time_limit=time_limit),
                   action_mode=mode, current_patch=2)
    rng = np.random.default_rng(1)
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    done, steps = False, 0
    while not done:
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
        steps += 1
        assert obs.dtype == np.float32 and np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
        assert math.isfinite(reward)
        _assert_finite_info(info)
        assert np.all(np.isfinite(env.unwrapped.state))
        done = terminated or truncated
    assert info["reason"] in ("goal", "left_domain", "time_limit")
    assert steps <= time_limit + 1


def test_soak_benchmark_runs():
    """benchmarks/soak.py (not CI: a million steps) in miniature, so it cannot rot."""
    from conftest import load_script

    soak = load_script("benchmarks/soak.py")
    results = soak.soak(steps=2000, resets=20, vector_envs=4, vector_steps=40, checkpoints=4)
    assert [r["phase"] for r in results] == ["steps", "resets", "vector"]
    for r in results:
        assert len(r["marks"]) == 4 and math.isfinite(r["drift"]) and math.isfinite(r["traced_growth_kib"])
    assert "| steps | 2,000 steps" in soak.report(results, soak._verdicts(results, 256.0, 1.25))
