"""Every accepted configuration finishes.

Before, ``physics_dt=1e-7`` made one ``step()`` take over 40 s (ten million RK4 substeps) and
``control_period=physics_dt=1e-300`` never ended an episode (1.5e303 steps). Now at most
``MAX_SUBSTEPS_PER_STEP`` (10,000) substeps per step and ``MAX_STEPS_PER_EPISODE`` (1,000,000) steps per episode.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from auv_current_env.config import MAX_STEPS_PER_EPISODE, MAX_SUBSTEPS_PER_STEP, EnvConfig
from auv_current_env.env import AUVCurrentEnv
from auv_current_env.vector import AUVCurrentVectorEnv


def test_the_limits_are_the_documented_ones():
    assert MAX_SUBSTEPS_PER_STEP == 10_000 and MAX_STEPS_PER_EPISODE == 1_000_000


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"physics_dt": 1e-7}, r"control_period / physics_dt must be at most 10,000 RK4 substeps per step, got "
                           r"control_period=1 s / physics_dt=1e-07 s = 1e\+07"),
    ({"control_period": 10.0, "physics_dt": 1e-3}, r"at most 10,000 RK4 substeps per step, got .* = 1e\+04"),
])
def test_too_many_substeps_per_step_are_refused(kwargs, message):
    if kwargs.get("physics_dt") == 1e-3:
        message = r"at most 10,000 RK4 substeps per step"
        kwargs = {"control_period": 10.001, "physics_dt": 1e-3}   # 10,001 substeps: one too many
    with pytest.raises(ValueError, match=message):
        EnvConfig(**kwargs)


@pytest.mark.parametrize(("kwargs", "steps"), [
    ({"control_period": 1e-300, "physics_dt": 1e-300}, r"1.5e\+303"),
    ({"control_period": 1e-3, "physics_dt": 1e-3}, r"1.5e\+06"),
    ({"time_limit": 2e6}, r"2e\+06"),
])
def test_too_many_steps_per_episode_are_refused(kwargs, steps):
    # the default scenario, vortex-pair-3, has a 1500 s time limit
    message = (r"time_limit / control_period must be at most 1,000,000 steps per episode, got time_limit=.* s / "
               rf"control_period=.* s = {steps}: raise control_period or lower time_limit")
    with pytest.raises(ValueError, match=message):
        AUVCurrentEnv(**kwargs)
    with pytest.raises(ValueError, match=message):
        AUVCurrentVectorEnv(num_envs=2, **kwargs)


def test_random_scenarios_are_checked_at_every_reset():
    """random-eddies draws its time limit (1.5 x distance / the worst closing speed) at every reset: with a control
    period that allows 1e6 steps of the median drawn limit, the resets whose drawn limit is longer are refused."""
    from gymnasium.utils import seeding

    from auv_current_env.scenarios import get_factory

    factory = get_factory("random-eddies")
    limits = [factory(seeding.np_random(seed)[0]).time_limit for seed in range(20)]
    template = factory(np.random.default_rng(0)).time_limit       # what the constructor draws and checks
    period = max(sorted(limits)[10], template) * (1 + 1e-9) / MAX_STEPS_PER_EPISODE
    env = AUVCurrentEnv(scenario="random-eddies", control_period=period, physics_dt=period)
    refused = []
    for seed in range(20):
        try:
            env.reset(seed=seed)
        except ValueError as error:
            assert "time_limit / control_period must be at most 1,000,000 steps per episode" in str(error)
            refused.append(seed)
    assert refused == [seed for seed, limit in enumerate(limits) if limit > MAX_STEPS_PER_EPISODE * period]
    assert 0 < len(refused) < 20


def test_the_largest_accepted_step_runs_in_well_under_a_second():
    env = AUVCurrentEnv(physics_dt=1e-4)                        # 10,000 substeps per step, the limit
    env.reset(seed=0)
    env.step(np.array([0.1]))                                   # compilation, if any
    t0 = time.perf_counter()
    obs, reward, terminated, truncated, info = env.step(np.array([0.1]))
    assert time.perf_counter() - t0 < 1.0
    assert abs(info["elapsed_time"] - 2.0) < 1e-9 and np.all(np.isfinite(obs))
