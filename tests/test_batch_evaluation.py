"""The batched evaluation: all seeds side by side on the native vector env give the serial evaluator's episodes,
and the training callbacks use it."""

import math

import gymnasium as gym
import numpy as np
import pytest

import auv_current_env  # noqa: F401
from auv_current_env.vector import AUVCurrentVectorEnv
from baselines.episodes import run_episode, run_episodes_batch

LOS = {"action_mode": "heading-los", "control_period": 10.0, "current_patch": 5, "patch_spacing": 100.0}


def _act_rows(obs: np.ndarray) -> np.ndarray:
    """A row-wise policy of elementwise arithmetic only: a row's action does not depend on the other rows."""
    return np.tanh(0.8 * obs[:, 1:2] - 0.5 * obs[:, 0:1] + 0.1).astype(np.float32)


class _RowPolicy:
    name = "rows"

    def reset_options(self, scenario, params):
        return {}

    def reset(self, env):
        pass

    def act(self, obs, info):
        return _act_rows(obs[None, :])[0]


@pytest.mark.parametrize("kwargs", [LOS, {**LOS, "time_limit": 450.0}, {"action_mode": "deflection"}])
def test_batched_episodes_are_the_serial_episodes_bit_for_bit(kwargs):
    seeds = [3, 10, 11, 40, 41]
    env = gym.make("auv_current_env/R2D4-RandomEddies-v0", **kwargs)
    serial = [run_episode(env, _RowPolicy(), seed, k) for k, seed in enumerate(seeds)]
    venv = AUVCurrentVectorEnv(num_envs=len(seeds), scenario="random-eddies", **kwargs)
    batched = run_episodes_batch(venv, _act_rows, seeds, "rows")
    if "time_limit" in kwargs:
        assert {r.reason for r in batched} == {"time_limit"}
    else:   # episodes of different lengths, so some waited for others
        assert len({r.time for r in batched}) > 1
    for a, b in zip(serial, batched, strict=True):
        assert a.row().keys() == b.row().keys()
        for key, value in a.row().items():
            other = b.row()[key]
            assert (value == other) or (isinstance(value, float) and math.isnan(value) and math.isnan(other)), key
        for key, series in a.series.items():
            np.testing.assert_array_equal(series, b.series[key], err_msg=key)


def test_batched_episodes_take_their_references_by_seed_and_scenario():
    seen = []

    class Ref:
        time = 250.0

    def references(seed, scenario):
        seen.append((seed, scenario.name))
        return Ref()

    venv = AUVCurrentVectorEnv(num_envs=2, scenario="random-eddies", **LOS)
    results = run_episodes_batch(venv, _act_rows, [7, 8], "rows", references, episodes=[4, 5])
    assert seen == [(7, "random-eddies"), (8, "random-eddies")]
    assert [r.episode for r in results] == [4, 5] and all(r.t_star == 250.0 for r in results)
    for r in results:
        assert math.isnan(r.t_ratio) if not r.success else r.t_ratio == r.time / 250.0


def test_batched_episodes_refuse_a_wrong_batch():
    venv = AUVCurrentVectorEnv(num_envs=2, scenario="random-eddies", **LOS)
    with pytest.raises(ValueError, match="num_envs == len"):
        run_episodes_batch(venv, _act_rows, [1, 2, 3], "rows")
    with pytest.raises(ValueError, match="at least one seed"):
        run_episodes_batch(venv, _act_rows, [], "rows")
    with pytest.raises(ValueError, match="one index per seed"):
        run_episodes_batch(venv, _act_rows, [1, 2], "rows", episodes=[0])


def test_step_active_leaves_the_others_where_they_are():
    venv = AUVCurrentVectorEnv(num_envs=3, scenario="random-eddies", **LOS)
    obs, info = venv.reset(seed=0)
    before = venv.states
    active = np.array([True, False, True])
    new_obs, reward, terminated, truncated, info = venv.step_active(np.zeros((3, 1), np.float32), active)
    after = venv.states
    np.testing.assert_array_equal(after[1], before[1])
    np.testing.assert_array_equal(new_obs[1], obs[1])
    assert reward[1] == 0.0 and not terminated[1] and not truncated[1] and info["elapsed_time"][1] == 0.0
    assert not np.array_equal(after[0], before[0]) and info["elapsed_time"][0] == pytest.approx(10.0)
    for bad in (np.array([1, 0, 1]), np.array([True, False])):
        with pytest.raises(ValueError, match=r"active must be a bool array of shape \(3,\)"):
            venv.step_active(np.zeros((3, 1), np.float32), bad)


def test_the_callback_evaluates_in_one_batch_as_it_did_one_episode_after_another():
    from stable_baselines3 import PPO

    from agents.callbacks import ReferenceEvalCallback

    env = gym.make("auv_current_env/R2D4-RandomEddies-v0", **LOS)
    from stable_baselines3.common.logger import configure

    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, seed=0, device="cpu")
    model.set_logger(configure(None, []))
    seeds = [1_000_000, 1_000_001, 1_000_002]
    rows = {}
    for name, vector in (("serial", None), ("batch", lambda n: AUVCurrentVectorEnv(num_envs=n,
                                                                                   scenario="random-eddies", **LOS))):
        cb = ReferenceEvalCallback(lambda: gym.make("auv_current_env/R2D4-RandomEddies-v0", **LOS), seeds, 1000,
                                   None, verbose=0, make_vector_env=vector)
        cb.init_callback(model)
        rows[name] = cb.evaluate()
        cb.close()
    serial, batch = rows["serial"], rows["batch"]
    assert batch["episodes"] == serial["episodes"] == 3
    assert batch["success_rate"] == serial["success_rate"]
    for key in ("mean_time", "mean_t_ratio", "worst_t_ratio", "mean_energy_kj"):
        # a batched network's float32 rounding may differ from one row's in the last bit
        assert batch[key] == pytest.approx(serial[key], rel=1e-6, nan_ok=True), key
