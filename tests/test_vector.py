"""The native vector env: the single env's trajectories bit for bit, Gymnasium's vector API, the SB3 adapter."""

import warnings

import gymnasium as gym
import numpy as np
import pytest

import auv_current_env  # noqa: F401
from auv_current_env.compiled import control
from auv_current_env.currents import FunctionField, UniformCurrent
from auv_current_env.engine import NumpyEngine
from auv_current_env.scenarios import Scenario
from auv_current_env.vector import AUVCurrentVectorEnv

NUMERIC_INFO = ("elapsed_time", "energy_kj", "distance_to_goal", "deflection", "current", "position", "heading",
                "is_success")


def single_env_rollouts(env_id, num_envs, actions, seed, **kwargs):
    """What SyncVectorEnv would return, from independent single envs with next-step autoreset, per step."""
    envs = [gym.make(env_id, **kwargs) for _ in range(num_envs)]
    first = [env.reset(seed=seed + i) for i, env in enumerate(envs)]
    done = [False] * num_envs
    steps = []
    for a in actions:
        row = []
        for i, env in enumerate(envs):
            if done[i]:
                obs, info = env.reset()
                row.append((obs, 0.0, False, False, info))
                done[i] = False
            else:
                obs, reward, terminated, truncated, info = env.step(a[i])
                row.append((obs, reward, terminated, truncated, info))
                done[i] = terminated or truncated
        steps.append(row)
    return first, steps


def assert_same(vector_out, single_row):
    obs, reward, terminated, truncated, info = vector_out
    for i, (s_obs, s_reward, s_term, s_trunc, s_info) in enumerate(single_row):
        np.testing.assert_array_equal(obs[i], s_obs)
        assert reward[i] == s_reward
        assert terminated[i] == s_term and truncated[i] == s_trunc
        for key in NUMERIC_INFO:
            np.testing.assert_array_equal(info[key][i], s_info[key], err_msg=key)
        assert info["reason"][i] == s_info["reason"]


def vector_equals_single_envs(env_id, kwargs, num_envs, steps, seed, action_seed) -> int:
    """Step the native vector env and independent single envs with the same random actions and assert every step
    equal bit for bit; returns how many episodes ended (autoresets)."""
    actions = np.random.default_rng(action_seed).uniform(-1, 1, (steps, num_envs, 1)).astype(np.float32)
    first, single = single_env_rollouts(env_id, num_envs, actions, seed=seed, **kwargs)
    venv = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)
    assert isinstance(venv, AUVCurrentVectorEnv)
    obs, info = venv.reset(seed=seed)
    for i, (s_obs, s_info) in enumerate(first):
        np.testing.assert_array_equal(obs[i], s_obs)
        for key in NUMERIC_INFO:
            np.testing.assert_array_equal(info[key][i], s_info[key], err_msg=key)
    ended = 0
    for a, row in zip(actions, single, strict=True):
        out = venv.step(a)
        assert_same(out, row)
        ended += int(np.sum(out[2] | out[3]))
    return ended


@pytest.mark.parametrize(("env_id", "kwargs", "num_envs", "steps"), [
    ("auv_current_env/R2D4-VortexPair3-v0", {}, 3, 60),
    # each sub-env draws its own eddies at every reset; a short time limit forces autoresets (truncation)
    ("auv_current_env/R2D4-RandomEddies-v0", {"time_limit": 25.5}, 4, 70),
    ("auv_current_env/R2D4-DoubleGyre-v0", {"action_mode": "heading", "current_patch": 2}, 2, 40),
    ("auv_current_env/R2D4-Arbitrary-v0", {"action_mode": "heading-los", "start_position_noise": 20.0}, 2, 40),
    # drifts out of the domain: termination and the leaving penalty
    ("auv_current_env/R2D4-v0", {"scenario": "uniform", "scenario_options": {"v": 3.0}}, 2, 400),
])
def test_vector_env_equals_single_envs_bit_for_bit(env_id, kwargs, num_envs, steps):
    ended = vector_equals_single_envs(env_id, kwargs, num_envs, steps, seed=11, action_seed=3)
    if "time_limit" in kwargs or "scenario_options" in kwargs:
        assert ended >= num_envs  # the autoreset path was exercised


def test_parallel_kernel_equals_serial_bit_for_bit():
    n = control.PARALLEL_THRESHOLD + 5
    actions = np.random.default_rng(0).uniform(-1, 1, (30, n, 1)).astype(np.float32)
    big = AUVCurrentVectorEnv(num_envs=n, scenario="random-eddies", parallel=True)
    assert big.engine.kernel is control.step_batch_parallel
    big_obs, _ = big.reset(seed=2)
    outs = [big.step(a) for a in actions]
    for i in (0, n // 2, n - 1):
        small = AUVCurrentVectorEnv(num_envs=1, scenario="random-eddies")
        assert small.engine.kernel is control.step_batch
        obs, _ = small.reset(seed=2 + i)
        np.testing.assert_array_equal(obs[0], big_obs[i])
        for a, out in zip(actions, outs, strict=True):
            o, r, *_ = small.step(a[i:i + 1])
            np.testing.assert_array_equal(o[0], out[0][i])
            assert r[0] == out[1][i]


def test_random_eddies_each_sub_env_draws_its_own_field():
    venv = AUVCurrentVectorEnv(num_envs=3, scenario="random-eddies")
    venv.reset(seed=0)
    fields = [s.field for s in venv.scenarios]
    pts = np.linspace(-400, 400, 9)
    speeds = [f.speed(pts, pts[::-1]) for f in fields]
    assert not np.allclose(speeds[0], speeds[1]) and not np.allclose(speeds[1], speeds[2])
    # the padded table holds each sub-env's own terms
    counts = venv.engine.fields.counts
    assert list(counts) == [len(f.parts) for f in fields]


def test_function_field_falls_back_to_numpy_and_matches_the_single_env():
    def swirl(x, y, t):
        return -0.3 * np.sin(y / 200.0), 0.3 * np.sin(x / 200.0)

    scenario = Scenario(name="swirl", field=FunctionField(swirl) + UniformCurrent(0.1, 0.0), start=(-300, 0),
                        goal=(300, 50), bounds=(-600, 600, -600, 600), time_limit=400.0)
    actions = np.random.default_rng(1).uniform(-1, 1, (25, 2, 1)).astype(np.float32)
    first, single = single_env_rollouts("auv_current_env/R2D4-v0", 2, actions, seed=4, scenario=scenario)
    venv = AUVCurrentVectorEnv(num_envs=2, scenario=scenario)
    obs, _ = venv.reset(seed=4)
    assert isinstance(venv.engine, NumpyEngine)
    np.testing.assert_allclose(obs, np.array([f[0] for f in first]), rtol=1e-6, atol=1e-6)
    for a, row in zip(actions, single, strict=True):
        o, r, te, tr, info = venv.step(a)
        np.testing.assert_allclose(o, np.array([s[0] for s in row]), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(r, [s[1] for s in row], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize(("env_id", "kwargs", "num_envs", "steps"), [
    ("auv_current_env/R2D4-VortexPair3-v0", {"action_mode": "heading"}, 3, 40),
    ("auv_current_env/R2D4-RandomEddies-v0", {"time_limit": 15.5}, 2, 40),
])
def test_numpy_path_of_the_vector_env_equals_single_envs_bit_for_bit(monkeypatch, env_id, kwargs, num_envs, steps):
    """The single env is an n = 1 batch on the same engines: on the numpy path too, a batch gives its bits."""
    monkeypatch.setenv("AUV_CURRENT_ENV_NUMPY", "1")
    actions = np.random.default_rng(6).uniform(-1, 1, (steps, num_envs, 1)).astype(np.float32)
    first, single = single_env_rollouts(env_id, num_envs, actions, seed=5, **kwargs)
    venv = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)
    obs, _ = venv.reset(seed=5)
    assert isinstance(venv.engine, NumpyEngine)
    np.testing.assert_array_equal(obs, np.array([f[0] for f in first]))
    for a, row in zip(actions, single, strict=True):
        assert_same(venv.step(a), row)


def test_numpy_path_of_the_vector_env_matches_the_compiled_one(monkeypatch):
    actions = np.random.default_rng(5).uniform(-1, 1, (40, 3, 1)).astype(np.float32)
    compiled = AUVCurrentVectorEnv(num_envs=3, scenario="vortex-pair-3", action_mode="heading")
    monkeypatch.setenv("AUV_CURRENT_ENV_NUMPY", "1")
    plain = AUVCurrentVectorEnv(num_envs=3, scenario="vortex-pair-3", action_mode="heading")
    assert isinstance(plain.engine, NumpyEngine)
    a_obs, _ = compiled.reset(seed=9)
    b_obs, _ = plain.reset(seed=9)
    np.testing.assert_allclose(a_obs, b_obs, rtol=1e-6)
    for a in actions:
        ca, cb = compiled.step(a), plain.step(a)
        np.testing.assert_allclose(ca[0], cb[0], rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(ca[1], cb[1], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(compiled.states, plain.states, rtol=1e-9, atol=1e-9)


def test_vector_api_spaces_reset_mask_and_errors():
    venv = gym.make_vec("auv_current_env/R2D4-Shear-v0", num_envs=4, vectorization_mode="vector_entry_point")
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    assert venv.observation_space.shape == (4, 14) and venv.action_space.shape == (4, 1)
    obs, info = venv.reset(seed=0)
    assert obs.dtype == np.float32 and venv.observation_space.contains(obs)
    assert info["_elapsed_time"].all() and list(info["reason"]) == [""] * 4
    for _ in range(5):
        obs, *_ = venv.step(venv.action_space.sample())
    mask = np.array([True, False, False, True])
    reset_obs, info = venv.reset(options={"reset_mask": mask})
    np.testing.assert_array_equal(info["elapsed_time"][mask], 0.0)
    np.testing.assert_array_equal(reset_obs[~mask], obs[~mask])
    with pytest.raises(ValueError, match="finite"):
        venv.step(np.full((4, 1), np.nan, np.float32))
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((3, 1), np.float32))
    with pytest.raises(ValueError, match="num_envs"):
        AUVCurrentVectorEnv(num_envs=0)
    with pytest.raises(ValueError, match="did you mean 'goal_radius'"):
        AUVCurrentVectorEnv(num_envs=2, goal_radus=3.0)


def test_sb3_adapter_steps_resets_and_trains():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_checker import check_env as sb3_check_env  # noqa: F401
    from stable_baselines3.common.vec_env import VecEnv

    from auv_current_env.wrappers.sb3 import SB3VecEnv

    venv = SB3VecEnv.make("auv_current_env/R2D4-VortexPair1-v0", num_envs=3, time_limit=12.0)
    assert isinstance(venv, VecEnv)
    venv.seed(5)
    obs = venv.reset()
    assert obs.shape == (3, 14)
    dones_seen = 0
    for _ in range(13):
        obs, rewards, dones, infos = venv.step(np.zeros((3, 1), np.float32))
        assert rewards.shape == (3,) and dones.shape == (3,)
        for done, info in zip(dones, infos, strict=True):
            if done:
                dones_seen += 1
                assert info["TimeLimit.truncated"] and info["reason"] == "time_limit"
                assert info["terminal_observation"].shape == (14,)
                assert info["terminal_observation"][11] == pytest.approx(1.0)  # time fraction at the limit
    assert dones_seen == 3
    assert obs[:, 11].max() < 0.2  # already the next episode's first observations
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = PPO("MlpPolicy", venv, n_steps=16, batch_size=24, n_epochs=1, seed=0, device="cpu")
        model.learn(48)


def assert_same_infos(got, want, path="info"):
    """The vector env's infos equal SyncVectorEnv's: the same keys (``_key`` masks, ``final_obs``, ``final_info``),
    dtypes and values."""
    assert set(got) == set(want), (path, sorted(set(got) ^ set(want)))
    for key, w in want.items():
        g = got[key]
        if isinstance(w, dict):
            assert_same_infos(g, w, f"{path}[{key!r}]")
            continue
        assert g.dtype == w.dtype and g.shape == w.shape, (path, key, g.dtype, w.dtype, g.shape, w.shape)
        if w.dtype == object:
            for i, (gi, wi) in enumerate(zip(g, w, strict=True)):
                if wi is None or isinstance(wi, str):
                    assert gi == wi and type(gi) is type(wi), (path, key, i, gi, wi)
                else:
                    np.testing.assert_array_equal(gi, wi, err_msg=f"{path}[{key!r}][{i}]")
        else:
            np.testing.assert_array_equal(g, w, err_msg=f"{path}[{key!r}]")


@pytest.mark.parametrize("mode", [gym.vector.AutoresetMode.NEXT_STEP, gym.vector.AutoresetMode.SAME_STEP])
@pytest.mark.parametrize(("env_id", "kwargs", "steps"), [
    # a short time limit: truncations, and each autoreset draws new eddies from the sub-env's generator
    ("auv_current_env/R2D4-RandomEddies-v0", {"time_limit": 12.5}, 40),
    # drifts out of the domain: terminations with the leaving penalty, each sub-env at its own step (partial masks)
    ("auv_current_env/R2D4-v0", {"scenario": "uniform", "scenario_options": {"v": 6.0}, "time_limit": 400.0}, 150),
])
def test_autoreset_modes_equal_sync_vector_env_of_the_single_env(mode, env_id, kwargs, steps):
    n = 3
    actions = np.random.default_rng(8).uniform(-1, 1, (steps, n, 1)).astype(np.float32)
    sync = gym.vector.SyncVectorEnv([lambda: gym.make(env_id, **kwargs)] * n, autoreset_mode=mode)
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode=mode, **kwargs)
    assert venv.autoreset_mode is mode and venv.metadata["autoreset_mode"] is mode
    s_obs, s_info = sync.reset(seed=21)
    obs, info = venv.reset(seed=21)
    np.testing.assert_array_equal(obs, s_obs)
    assert_same_infos(info, s_info)
    ended = 0
    for a in actions:
        got, want = venv.step(a), sync.step(a)
        for g, w in zip(got[:4], want[:4], strict=True):
            np.testing.assert_array_equal(g, w)
        assert_same_infos(got[4], want[4])
        ended += int(np.sum(got[2] | got[3]))
    assert ended >= n  # every sub-env ended at least once: the autoreset path ran


def test_autoreset_mode_attribute_default_and_bad_values():
    venv = AUVCurrentVectorEnv(num_envs=2, scenario="shear")
    assert venv.autoreset_mode is gym.vector.AutoresetMode.NEXT_STEP
    assert venv.metadata["autoreset_mode"] is gym.vector.AutoresetMode.NEXT_STEP
    same = AUVCurrentVectorEnv(num_envs=2, scenario="shear", autoreset_mode="SameStep")
    assert same.autoreset_mode is gym.vector.AutoresetMode.SAME_STEP
    assert AUVCurrentVectorEnv.metadata["autoreset_mode"] is gym.vector.AutoresetMode.NEXT_STEP  # class untouched
    for bad in (gym.vector.AutoresetMode.DISABLED, "same_step", 1):
        with pytest.raises(ValueError, match=r"autoreset_mode must be gymnasium\.vector\.AutoresetMode\.NEXT_STEP "
                                             r"or SAME_STEP \(or their values \['NextStep', 'SameStep'\]\), got "):
            AUVCurrentVectorEnv(num_envs=2, scenario="shear", autoreset_mode=bad)
