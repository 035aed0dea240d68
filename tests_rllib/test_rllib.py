"""RLlib as a training backend (agents.rllib): run only in the RLlib venv (.ci/run), which pins gymnasium==1.2.2.

``python -m pytest -q tests_rllib`` there. A real one-CPU Ray head (``ray start --block`` on 127.0.0.1, a free
port, stopped by the fixture also on failure), PPO trained two iterations with its env runner stepping the native
vector env, its checkpoint flown by ``auv-eval evaluate`` beside a baseline.
"""

from __future__ import annotations

import csv
import json
import os

import numpy as np
import pytest

os.environ.setdefault("RAY_AUTH_MODE", "disabled")    # before Ray reads its configuration (see tests/test_ray.py)
ray = pytest.importorskip("ray")
pytest.importorskip("ray.rllib")

from agents.rllib import build_config, env_spec, save_checkpoint  # noqa: E402
from baselines.rllib_policy import ENV_FILE, MODULE_PREFIX, RLlibPolicy  # noqa: E402

ENV_ID = "auv_current_env/R2D4-VortexPair3-v0"


@pytest.fixture
def cluster():
    from agents.ray_local import LocalCluster

    c = LocalCluster()
    try:
        c.start_head()
        yield c
    finally:
        c.stop()


def test_env_spec_is_the_module_form_with_the_options():
    assert env_spec(ENV_ID) == (MODULE_PREFIX + ENV_ID, {"scenario": "vortex-pair-3"})
    assert env_spec("vortex-pair-3", {"control_period": 30.0}) == (
        MODULE_PREFIX + "auv_current_env/R2D4-v0", {"scenario": "vortex-pair-3", "control_period": 30.0})
    config = build_config(ENV_ID)
    assert config.env == MODULE_PREFIX + ENV_ID
    assert config.gym_env_vectorize_mode == "vector_entry_point"
    # the PPO file's options for this id (agents/hyperparams/ppo.yml)
    assert config.env_config == {"scenario": "vortex-pair-3", "action_mode": "heading-los", "control_period": 30.0}
    with pytest.raises(ValueError, match="num_envs_per_env_runner must be a positive integer, got 0"):
        build_config(ENV_ID, num_envs_per_env_runner=0)


def test_rllib_policy_refuses_what_it_cannot_fly(tmp_path):
    with pytest.raises(ValueError, match="not an RLlib algorithm checkpoint"):
        RLlibPolicy(tmp_path)
    (tmp_path / "learner_group" / "learner" / "rl_module" / "default_policy").mkdir(parents=True)
    with pytest.raises(ValueError, match=f"no {ENV_FILE} beside the checkpoint"):
        RLlibPolicy(tmp_path)


def test_rllib_trains_on_the_native_vector_env_and_scores_through_auv_eval(cluster, tmp_path):
    import gymnasium as gym
    import torch

    from baselines.cli import main as auv_eval

    ray.init(address=cluster.address, logging_level="ERROR")
    try:
        algo = build_config(ENV_ID, num_env_runners=1, num_envs_per_env_runner=4, rollout_fragment_length=32,
                            train_batch_size=128, minibatch_size=64, num_epochs=1).build_algo()
        try:
            results = [algo.train() for _ in range(2)]
            # one remote env runner, stepping four vehicles in one native batched env
            assert algo.env_runner_group.foreach_env_runner(
                lambda runner: (type(runner.env.unwrapped).__name__, runner.num_envs),
                local_env_runner=False) == [("AUVCurrentVectorEnv", 4)]
            assert results[-1]["training_iteration"] == 2
            assert results[-1]["env_runners"]["num_env_steps_sampled_lifetime"] >= 2 * 128
            path = save_checkpoint(algo, tmp_path / "ckpt")
            module = algo.get_module()
            env = gym.make(ENV_ID, action_mode="heading-los", control_period=30.0)
            obs, _ = env.reset(seed=3)
            env.close()
            with torch.no_grad():
                inputs = module.forward_inference({"obs": torch.as_tensor(obs[None])})["action_dist_inputs"]
            # a diagonal Gaussian's inputs are [mean, log std]: the deterministic action is the mean, clipped
            expected = np.clip(inputs.numpy()[0, :1], -1.0, 1.0)
        finally:
            algo.stop()
    finally:
        ray.shutdown()
    assert json.loads((path / ENV_FILE).read_text()) == {
        "env_id": ENV_ID, "env_kwargs": {"scenario": "vortex-pair-3", "action_mode": "heading-los",
                                         "control_period": 30.0}}
    policy = RLlibPolicy(path)
    assert policy.env_overrides == {"action_mode": "heading-los", "control_period": 30.0}
    np.testing.assert_allclose(policy.act(obs, {}), expected, rtol=1e-6, atol=1e-7)

    out = tmp_path / "eval"
    status = auv_eval(["evaluate", "--scenario", "vortex-pair-3", "--policies", f"pn,rllib:{path}",
                       "--episodes", "1", "--out", str(out), "--no-plots", "--quiet"])
    assert status == 0
    with open(out / "episodes.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["policy"] for r in rows] == ["pn", "rllib:ckpt"]
    assert rows[0]["t_star"] == rows[1]["t_star"] and float(rows[1]["time"]) > 0
