"""A copied env is the same env.

Every registered id, a YAML scenario, and an island across the path (the issue's case: the original ran aground, the
copy flew through the island and reported ``goal``): copied by pickle and by ``copy.deepcopy`` in the middle of an
episode, original and copy give identical observations, rewards, flags and infos, step for step, to the end.
"""

from __future__ import annotations

import copy
import pickle
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import auv_current_env
from auv_current_env import currents as cur
from auv_current_env.scenarios import Scenario
from auv_current_env.vector import AUVCurrentVectorEnv

ALL_IDS = sorted(i for i in gym.registry if i.startswith("auv_current_env/") and ":" not in i)
DUPLICATES = {"pickle": lambda e: pickle.loads(pickle.dumps(e)), "deepcopy": copy.deepcopy}

HARBOUR = str(Path(auv_current_env.__file__).parent / "scenarios" / "ocean-harbour.yml")


def island_scenario():
    """An island of land nodes (|x| <= 50 m, |y| <= 100 m) across the straight line from (-600, 0) to (600, 0), in a
    0.1 m/s current along it; a point is land when its nearest grid node (50 m apart) is, so from x = -75 m on."""
    nodes = np.linspace(-1000.0, 1000.0, 41)
    X, Y = np.meshgrid(nodes, nodes)
    field = cur.GriddedField(nodes, nodes, np.full(X.shape, 0.1), np.zeros(X.shape),
                             land=(np.abs(X) <= 50.0) & (np.abs(Y) <= 100.0))
    return Scenario("island", field, (-600.0, 0.0), (600.0, 0.0), (-1000.0, 1000.0, -1000.0, 1000.0), 1500.0)


def _assert_same_step(got, want):
    obs, reward, terminated, truncated, info = got
    np.testing.assert_array_equal(obs, want[0])
    np.testing.assert_array_equal(reward, want[1])
    np.testing.assert_array_equal(terminated, want[2])
    np.testing.assert_array_equal(truncated, want[3])
    assert info.keys() == want[4].keys()
    for key, value in want[4].items():
        if isinstance(value, dict):          # final_info of the same-step autoreset
            assert value.keys() == info[key].keys()
            for k, v in value.items():
                np.testing.assert_array_equal(info[key][k], v, err_msg=f"{key}[{k}]")
        elif isinstance(value, np.ndarray) and value.dtype == object:
            assert [None if x is None else np.asarray(x).tolist() for x in info[key]] == \
                   [None if x is None else np.asarray(x).tolist() for x in value], key
        else:
            np.testing.assert_array_equal(info[key], value, err_msg=key)


def _action(k, shape=(1,)):
    return np.full(shape, np.sin(0.7 * k), np.float32)


def _run_single_copies(make, before, after, action=_action):
    """Step ``before`` steps, copy both ways, then step original and copies alike for ``after`` steps or to the end.
    Returns the original's last info."""
    env = make()
    env.reset(seed=3)
    for k in range(before):
        env.step(action(k))
    copies = {name: dup(env) for name, dup in DUPLICATES.items()}
    info = None
    for k in range(before, before + after):
        want = env.step(action(k))
        for c in copies.values():
            _assert_same_step(c.step(action(k)), want)
            np.testing.assert_array_equal(c.unwrapped.state, env.unwrapped.state)
            np.testing.assert_array_equal(c.unwrapped.trajectory, env.unwrapped.trajectory)
        info = want[4]
        if want[2] or want[3]:
            break
    return info, k + 1


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_every_single_env_copied_mid_episode_continues_as_the_original(env_id):
    _run_single_copies(lambda: gym.make(env_id, render_mode=None), before=7, after=40)


@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
@pytest.mark.parametrize("env_id", ALL_IDS)
def test_every_vector_env_copied_mid_episode_continues_as_the_original(env_id, mode):
    venv = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", autoreset_mode=mode,
                        time_limit=12.0)
    venv.reset(seed=3)
    for k in range(7):
        venv.step(_action(k, (2, 1)))
    copies = [dup(venv) for dup in DUPLICATES.values()]
    ended = 0
    for k in range(7, 30):                  # through the 12 s time limit and the autoresets after it
        want = venv.step(_action(k, (2, 1)))
        ended += int(np.sum(want[3]))
        for c in copies:
            _assert_same_step(c.step(_action(k, (2, 1))), want)
            np.testing.assert_array_equal(c.states, venv.states)
    assert ended >= 2


def test_a_copy_runs_aground_on_the_island_where_the_original_does():
    """Before: the copy's land check read a frozen position, so it flew through the island and reported ``goal``."""
    info, steps = _run_single_copies(lambda: gym.make("auv_current_env/R2D4-v0", scenario=island_scenario()),
                                     before=100, after=2000, action=lambda k: np.zeros(1, np.float32))
    assert info["reason"] == "land" and not info["is_success"]
    # 525 m to the coast at x = -75 m, at 1.544 + 0.1 m/s: the control step ending at 320 s is the first on land
    assert steps == 320 and -75.0 <= info["position"][0] <= -75.0 + 1.7


def test_a_vector_copy_runs_aground_on_the_island_too():
    venv = AUVCurrentVectorEnv(num_envs=2, scenario=island_scenario())
    venv.reset(seed=0)
    for _ in range(100):
        venv.step(np.zeros((2, 1)))
    copies = [dup(venv) for dup in DUPLICATES.values()]
    for k in range(100, 400):
        want = venv.step(np.zeros((2, 1)))
        for c in copies:
            _assert_same_step(c.step(np.zeros((2, 1))), want)
        if want[2].all():
            steps = k + 1
            break
    assert steps == 320 and want[4]["reason"].tolist() == ["land", "land"]


def test_a_copy_of_an_env_on_a_yaml_scenario_with_land_runs_aground_with_the_original():
    """The shipped ocean-harbour.yml (land from the NetCDF sample's NaN cells): an 18 degree heading runs onto the
    headland; copied half-way, the copy ends there at the same step."""
    pytest.importorskip("xarray")
    make = lambda: gym.make("auv_current_env/R2D4-v0", scenario=HARBOUR, action_mode="heading")  # noqa: E731
    info, steps = _run_single_copies(make, before=600, after=3000, action=lambda k: np.full(1, 0.1, np.float32))
    assert info["reason"] == "land" and steps == 1153
    venv = AUVCurrentVectorEnv(num_envs=2, scenario=HARBOUR, action_mode="heading")
    venv.reset(seed=3)
    for _ in range(600):
        venv.step(np.full((2, 1), 0.1))
    copies = [dup(venv) for dup in DUPLICATES.values()]
    for k in range(600, 1200):
        want = venv.step(np.full((2, 1), 0.1))
        for c in copies:
            _assert_same_step(c.step(np.full((2, 1), 0.1)), want)
        if want[2].any():
            steps = k + 1
            break
    assert steps == 1153 and want[4]["reason"].tolist() == ["land", "land"]
