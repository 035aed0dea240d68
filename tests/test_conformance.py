"""Conformance with the tools RL users already run: Minari, torchrl, pickle / spawn workers, Gymnasium's vector API.

Each test goes through the tool that exposed the gap where that tool is installed.
"""

import copy
import functools
import gc
import multiprocessing
import pickle
import sys

import gymnasium as gym
import numpy as np
import pytest

import auv_current_env
from auv_current_env.config import EnvConfig
from auv_current_env.env import AUVCurrentEnv
from auv_current_env.vector import AUVCurrentVectorEnv

ALL_IDS = [*auv_current_env.ENV_IDS, auv_current_env.GENERIC_ENV_ID]
ZERO = np.zeros(1, dtype=np.float32)

CROSS_YAML = """name: cross
description: 0.5 m/s across an 800 m leg
field: {type: uniform, u: 0.0, v: 0.5}
start: [-400, 0]
goal: [400, 0]
bounds: [-800, 800, -800, 800]
time_limit: 1500
"""


# -- info["reason"]: one type (str) at every step ----------------------------------------------------------------

def test_reason_is_a_str_at_reset_while_running_and_at_the_end():
    env = gym.make("auv_current_env/R2D4-Shear-v0", time_limit=3.0)
    _, info = env.reset(seed=0)
    reasons = [info["reason"]]
    for _ in range(3):
        *_, info = env.step(ZERO)
        reasons.append(info["reason"])
    # 1 s control period: t = 1, 2 running, t = 3 the time limit
    assert reasons == ["", "", "", "time_limit"]
    assert all(type(r) is str for r in reasons)
    venv = AUVCurrentVectorEnv(num_envs=2, scenario="shear", time_limit=2.0)
    _, info = venv.reset(seed=0)
    assert list(info["reason"]) == ["", ""]
    _, _, _, _, info = venv.step(np.zeros((2, 1), np.float32))
    assert list(info["reason"]) == ["", ""]
    _, _, _, truncated, info = venv.step(np.zeros((2, 1), np.float32))
    assert truncated.all() and list(info["reason"]) == ["time_limit", "time_limit"]


def test_minari_records_infos_to_hdf5_and_loads_them_back(tmp_path, monkeypatch):
    """A Minari dataset with ``record_infos``: before, the reason column mixed None and str (object dtype, which
    HDF5 cannot store). Minari 0.5's ``DataCollector.step`` needs jax (its ``create`` extra, kept out), so the
    episodes are buffered as it buffers them (one list per info key) and written by ``create_dataset_from_buffers``
    into the HDF5 storage the collector uses."""
    minari = pytest.importorskip("minari")
    pytest.importorskip("h5py")
    from minari.data_collector import EpisodeBuffer

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    env = gym.make("auv_current_env/R2D4-Shear-v0", time_limit=4.0)
    buffers, recorded = [], []
    for episode in range(2):
        obs, info = env.reset(seed=episode)
        observations, actions, rewards, terminations, truncations, infos = [obs], [], [], [], [], [info]
        done = False
        while not done:
            obs, reward, terminated, truncated, info = env.step(ZERO)
            observations.append(obs)
            actions.append(ZERO.copy())
            rewards.append(reward)
            terminations.append(terminated)
            truncations.append(truncated)
            infos.append(info)
            done = terminated or truncated
        recorded.append((rewards, [i["elapsed_time"] for i in infos]))
        buffers.append(EpisodeBuffer(id=episode, seed=episode, observations=observations, actions=actions,
                                     rewards=rewards, terminations=terminations, truncations=truncations,
                                     infos={key: [i[key] for i in infos] for key in infos[0]}))
    minari.create_dataset_from_buffers("auv/shear/zero-deflection-v0", buffers, env=env, eval_env=env.spec,
                                       algorithm_name="zero deflection", author="auv-current-env tests",
                                       author_email="tests@example.invalid", code_permalink="tests/test_conformance.py",
                                       description="Two 4 s episodes of the shear case with zero deflection.",
                                       data_format="hdf5")
    dataset = minari.load_dataset("auv/shear/zero-deflection-v0")
    assert dataset.total_episodes == 2 and dataset.total_steps == 8
    for episode, (rewards, times) in zip(dataset.iterate_episodes(), recorded, strict=True):
        reasons = [r.decode() if isinstance(r, bytes) else str(r) for r in episode.infos["reason"]]
        # the reset info, three running steps, the truncation at t = 4 s
        assert reasons == ["", "", "", "", "time_limit"]
        np.testing.assert_array_equal(episode.infos["elapsed_time"], times)
        np.testing.assert_allclose(times, [0.0, 1.0, 2.0, 3.0, 4.0], rtol=0, atol=1e-12)  # ten 0.1 s substeps each
        np.testing.assert_array_equal(episode.infos["is_success"], [False] * 5)
        np.testing.assert_array_equal(episode.rewards, rewards)
        assert list(episode.truncations) == [False, False, False, True]


# -- unknown options: a TypeError in Python's wording that is also a ValueError ----------------------------------

@pytest.mark.parametrize(("make", "caller"), [
    (lambda: AUVCurrentEnv(frameskip=4), "AUVCurrentEnv.__init__()"),
    (lambda: gym.make("auv_current_env/R2D4-Shear-v0", frameskip=4), "AUVCurrentEnv.__init__()"),
    (lambda: AUVCurrentVectorEnv(num_envs=2, frameskip=4), "AUVCurrentVectorEnv.__init__()"),
    (lambda: gym.make_vec("auv_current_env/R2D4-Shear-v0", num_envs=2, vectorization_mode="vector_entry_point",
                          frameskip=4), "AUVCurrentVectorEnv.__init__()"),
    (lambda: EnvConfig.from_kwargs(frameskip=4), "EnvConfig.from_kwargs()"),
])
def test_unknown_option_is_caught_as_type_error_and_as_value_error(make, caller):
    from auv_current_env.io import UnexpectedKeywordError

    with pytest.raises(TypeError) as as_type_error:
        make()
    with pytest.raises(ValueError):
        make()
    assert isinstance(as_type_error.value, UnexpectedKeywordError)
    message = str(as_type_error.value)
    # Python's own wording, which probing libraries match (torchrl looks for "unexpected keyword argument
    # 'frameskip'"); gymnasium.make re-raises it with its id appended, as the same class
    assert message.startswith(f"{caller} got an unexpected keyword argument 'frameskip': unknown AUVCurrentEnv "
                              "option 'frameskip' (valid: scenario, scenario_options, ")


def test_unknown_option_keeps_the_did_you_mean():
    with pytest.raises(TypeError, match=r"AUVCurrentEnv.__init__\(\) got an unexpected keyword argument "
                                        r"'goal_radus': unknown AUVCurrentEnv option 'goal_radus'; did you mean "
                                        r"'goal_radius'\? \(valid: scenario, "):
        AUVCurrentEnv(goal_radus=3.0)


def test_torchrl_gym_env_builds_through_its_frameskip_probe_and_rolls_out():
    pytest.importorskip("torchrl")
    from torchrl.envs import GymEnv

    env = GymEnv("auv_current_env/R2D4-Shear-v0", time_limit=3.0)
    # GymEnv passes frameskip=1 first and, on the TypeError, keeps frame skipping in its own wrapper
    assert env.wrapper_frame_skip == 1
    td = env.rollout(10, break_when_any_done=True)
    assert td["next", "observation"].shape == (3, 14)
    assert td["next", "truncated"][:, 0].tolist() == [False, False, True]
    env.close()


# -- every env pickles (spawn pools, joblib), and the copy runs as the original -----------------------------------

def _rollout(env, steps=6):
    actions = np.linspace(-1.0, 1.0, steps, dtype=np.float32)
    out = []
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(np.array([a], dtype=np.float32))
        out.append((obs, reward, terminated, truncated, info["position"], info["reason"]))
    return out


def _assert_same_rollouts(a, b):
    for (oa, ra, ta, ua, pa, wa), (ob, rb, tb, ub, pb, wb) in zip(a, b, strict=True):
        np.testing.assert_array_equal(oa, ob)
        assert ra == rb and ta == tb and ua == ub and wa == wb
        np.testing.assert_array_equal(pa, pb)


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_single_env_pickles_and_the_copy_steps_as_a_fresh_env(env_id):
    env = gym.make(env_id)
    copied = pickle.loads(pickle.dumps(env))
    copied.reset(seed=7)
    fresh = gym.make(env_id)
    fresh.reset(seed=7)
    _assert_same_rollouts(_rollout(copied), _rollout(fresh))


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_vector_env_pickles_and_the_copy_steps_as_a_fresh_env(env_id):
    make = lambda: gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")  # noqa: E731
    copied = pickle.loads(pickle.dumps(make()))
    fresh = make()
    np.testing.assert_array_equal(copied.reset(seed=3)[0], fresh.reset(seed=3)[0])
    for a in np.linspace(-1.0, 1.0, 5):
        action = np.array([[a], [-a]], dtype=np.float32)
        got, want = copied.step(action), fresh.step(action)
        for g, w in zip(got[:4], want[:4], strict=True):
            np.testing.assert_array_equal(g, w)
        np.testing.assert_array_equal(got[4]["position"], want[4]["position"])


def test_env_on_a_yaml_scenario_pickles(tmp_path):
    path = tmp_path / "cross.yml"
    path.write_text(CROSS_YAML, encoding="utf-8")
    env = gym.make("auv_current_env/R2D4-v0", scenario=str(path))
    copied = pickle.loads(pickle.dumps(env))
    assert copied.unwrapped.scenario.name == "cross"
    copied.reset(seed=1)
    env.reset(seed=1)
    _assert_same_rollouts(_rollout(copied), _rollout(env))
    venv = AUVCurrentVectorEnv(num_envs=2, scenario=str(path))
    vcopy = pickle.loads(pickle.dumps(venv))
    np.testing.assert_array_equal(vcopy.reset(seed=1)[0], venv.reset(seed=1)[0])


def test_env_on_a_field_with_two_land_masks_pickles():
    from auv_current_env import currents as cur
    from auv_current_env.scenarios import Scenario

    x = y = np.linspace(-1000.0, 1000.0, 21)
    u = np.zeros((21, 21))
    west, east = np.zeros((21, 21), dtype=bool), np.zeros((21, 21), dtype=bool)
    west[:, 0], east[:, -1] = True, True   # land along the west and the east edge, one per field
    field = cur.GriddedField(x, y, u, u, land=west) + cur.GriddedField(x, y, u, u, land=east)
    scenario = Scenario(name="two-coasts", field=field, start=(-300.0, 0.0), goal=(300.0, 0.0),
                        bounds=(-1000.0, 1000.0, -1000.0, 1000.0), time_limit=600.0)
    land = pickle.loads(pickle.dumps(scenario.land))   # the env keeps it for the per-step grounding check
    assert land(np.array([-990.0, 0.0, 990.0]), np.zeros(3)).tolist() == [True, False, True]
    env = gym.make("auv_current_env/R2D4-v0", scenario=scenario)
    copied = pickle.loads(pickle.dumps(env))
    copied.reset(seed=0)
    env.reset(seed=0)
    _assert_same_rollouts(_rollout(copied), _rollout(env))


@pytest.mark.parametrize("duplicate", [lambda e: pickle.loads(pickle.dumps(e)), copy.deepcopy],
                         ids=["pickle", "deepcopy"])
def test_copy_made_mid_episode_continues_as_the_original(duplicate):
    """The compiled env's state is a view of its engine's row; a copy rebinds it to its own engine (before, the copy's
    info reported the position at the time of the copy for ever after)."""
    env = gym.make("auv_current_env/R2D4-Shear-v0")
    env.reset(seed=2)
    _rollout(env, 4)
    copied = duplicate(env)
    _assert_same_rollouts(_rollout(copied), _rollout(env))
    np.testing.assert_array_equal(copied.unwrapped.state, env.unwrapped.state)


@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
def test_vector_env_copied_mid_episode_continues_as_the_original_through_autoresets(mode):
    venv = AUVCurrentVectorEnv(num_envs=3, scenario="random-eddies", time_limit=6.5, autoreset_mode=mode)
    venv.reset(seed=0)
    for _ in range(4):
        venv.step(np.full((3, 1), 0.3, np.float32))
    copies = [pickle.loads(pickle.dumps(venv)), copy.deepcopy(venv)]
    ended = 0
    for k in range(8):   # the 6.5 s limit ends every sub-env at the 7th step
        action = np.full((3, 1), -0.2 + 0.1 * k, np.float32)
        want = venv.step(action)
        ended += int(np.sum(want[3]))
        for c in copies:
            got = c.step(action)
            for g, w in zip(got[:4], want[:4], strict=True):
                np.testing.assert_array_equal(g, w)
            np.testing.assert_array_equal(got[4]["position"], want[4]["position"])
    assert ended == 3


# -- a constructor that fails leaves nothing that raises later ----------------------------------------------------

def test_vector_env_with_a_bad_option_raises_cleanly_and_leaves_no_unraisable_error(monkeypatch):
    unraisable = []
    monkeypatch.setattr(sys, "unraisablehook", unraisable.append)
    with pytest.raises(TypeError, match="unexpected keyword argument 'goal_radus'"):
        gym.make_vec("auv_current_env/R2D4-Shear-v0", num_envs=2, vectorization_mode="vector_entry_point",
                     goal_radus=3.0)
    with pytest.raises(ValueError, match="does not render"):
        AUVCurrentVectorEnv(num_envs=2, render_mode="rgb_array")
    gc.collect()
    assert unraisable == []


def test_a_vector_env_whose_constructor_raised_closes_quietly():
    # What VectorEnv.__del__ does in the Gymnasium versions that have one (close() -> close_extras()).
    half_built = AUVCurrentVectorEnv.__new__(AUVCurrentVectorEnv)
    with pytest.raises(ValueError, match="unknown AUVCurrentEnv option 'goal_radus'"):
        half_built.__init__(num_envs=2, goal_radus=3.0)
    half_built.close()
    assert half_built.closed


# -- the "module:id" form, for workers that have not imported the package -----------------------------------------

PREFIXED_ID = "auv_current_env:auv_current_env/R2D4-Shear-v0"


def test_a_spawned_worker_finds_the_env_only_by_the_module_prefixed_id():
    # A spawned worker starts with an empty registry; the "auv_current_env:" prefix makes gymnasium import the
    # package (which registers the ids) before it looks the id up. The callables are gymnasium's own, pickled by
    # reference, so nothing else imports the package in the worker.
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        with pytest.raises(gym.error.NamespaceNotFound):
            pool.apply(gym.make, ("auv_current_env/R2D4-Shear-v0",))
        env = pool.apply(gym.make, (PREFIXED_ID,))   # and the env comes back pickled
    assert env.unwrapped.scenario.name == "shear"


def test_async_vector_env_with_spawn_and_the_module_prefixed_id():
    envs = gym.vector.AsyncVectorEnv([functools.partial(gym.make, PREFIXED_ID, time_limit=5.0)] * 2,
                                     context="spawn")
    try:
        obs, info = envs.reset(seed=4)
        assert obs.shape == (2, 14) and list(info["reason"]) == ["", ""]
        local = gym.make("auv_current_env/R2D4-Shear-v0", time_limit=5.0)
        np.testing.assert_array_equal(obs[1], local.reset(seed=5)[0])
        obs, reward, terminated, truncated, info = envs.step(np.zeros((2, 1), np.float32))
        local_obs, local_reward, *_, local_info = local.step(ZERO)
        np.testing.assert_array_equal(obs[1], local_obs)
        assert reward[1] == local_reward and info["elapsed_time"][1] == local_info["elapsed_time"]
        assert not (terminated.any() or truncated.any()) and list(info["reason"]) == ["", ""]
        np.testing.assert_allclose(info["elapsed_time"], 1.0, rtol=1e-12)  # one 1 s control period
    finally:
        envs.close()
    assert envs.closed
