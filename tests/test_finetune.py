"""How an ``auv-train`` run starts: ``--init RUN`` fine-tuning from another run's policy (the shipped random-eddies
DAgger model), with ``--critic-warmup`` holding the policy while the value function learns; and the training env
seeds of each run seed."""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from agents.ray_local import TINY_PPO  # noqa: E402
from agents.train import main  # noqa: E402
from baselines.model_policy import ModelPolicy  # noqa: E402

INIT = Path(__file__).resolve().parent.parent / "agents" / "pretrained" / "random-eddies-dagger"
#: the sweep tests' tiny PPO file: 64-step rollouts, one epoch (its network and control period are overridden by
#: the initial model's, which is what the tests check)
HP = TINY_PPO


def _args(tmp_path: Path, out: str, steps: int, *extra: str) -> list[str]:
    hp = tmp_path / "hp.yml"
    hp.write_text(HP, encoding="utf-8")
    return ["--algo", "ppo", "--env", "random-eddies-strong", "--init", str(INIT), "--hyperparams", str(hp),
            "-n", str(steps), "--eval-freq", "0", "--out", str(tmp_path / out), "--no-progress", *extra]


def _weights(run: Path) -> dict[str, np.ndarray]:
    return {k: v.detach().numpy().copy() for k, v in ModelPolicy(run).model.policy.state_dict().items()}


def _actor(weights: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {k: v for k, v in weights.items() if not k.startswith(("value_net", "mlp_extractor.value_net"))}


def _stats(run: Path):
    with open(run / "vecnormalize.pkl", "rb") as fh:
        return pickle.load(fh).obs_rms  # noqa: S301 - written by this test


def test_a_fine_tuning_run_starts_as_the_initial_policy_and_the_warmup_trains_only_the_critic(tmp_path):
    init = _weights(INIT)
    # The warm-up covers the whole run: the policy is the initial one to the bit, the value net has learned.
    assert main(_args(tmp_path, "held", 256, "--critic-warmup", "256")) == 0
    run = tmp_path / "held"
    held = _weights(run / "final")
    assert held.keys() == init.keys()   # the initial model's network, not the file's pi=[16]
    assert all(np.array_equal(held[k], v) for k, v in _actor(init).items())
    assert any(not np.array_equal(held[k], init[k]) for k in held if k.startswith("mlp_extractor.value_net"))
    # Its observation statistics are the initial model's and stay so (also through a resume).
    ours, theirs = _stats(run / "final"), ModelPolicy(INIT).obs_rms
    assert np.array_equal(ours.mean, theirs.mean) and np.array_equal(ours.var, theirs.var)
    config = json.loads((run / "config.json").read_text())
    assert config["init"] == {"model": str(INIT / "best_model.zip"), "critic_warmup": 256}
    assert config["env_kwargs"] == ModelPolicy(INIT).env_overrides   # the initial model's env options
    assert main(["--resume", str(run), "-n", "512", "--no-progress"]) == 0
    resumed = _weights(run / "final")
    assert any(not np.array_equal(resumed[k], v) for k, v in _actor(init).items())   # warm-up over: it learns
    assert np.array_equal(_stats(run / "final").mean, theirs.mean)
    # Without a warm-up the first update already moves the policy.
    assert main(_args(tmp_path, "free", 128)) == 0
    free = _weights(tmp_path / "free" / "final")
    assert any(not np.array_equal(free[k], v) for k, v in _actor(init).items())


def test_the_fine_tuned_model_flies_the_initial_models_first_action(tmp_path):
    assert main(_args(tmp_path, "held", 128, "--critic-warmup", "128")) == 0
    import gymnasium as gym

    ours, theirs = ModelPolicy(tmp_path / "held"), ModelPolicy(INIT)
    env = gym.make("auv_current_env/R2D4-v0", scenario="random-eddies-strong", **theirs.env_overrides)
    obs, _ = env.reset(seed=2_000_000)
    assert np.array_equal(ours.act(obs, {}), theirs.act(obs, {}))


@pytest.mark.parametrize(("extra", "message"), [
    (["--algo", "sac"], "is a ppo model; it initialises --algo ppo only, got --algo sac"),
    (["--env-kwargs", "current_patch=5"], "observation space of"),
    (["--init", "no/such/run"], "--init: model file 'no/such/run' does not exist"),
])
def test_an_init_that_does_not_fit_is_refused_before_training(tmp_path, capsys, extra, message):
    argv = _args(tmp_path, "bad", 64)
    if "sac" in extra:   # the shipped SAC file, ours is PPO's
        del argv[argv.index("--hyperparams"):argv.index("--hyperparams") + 2]
    for flag, value in zip(extra[::2], extra[1::2], strict=True):
        if flag in argv:
            argv[argv.index(flag) + 1] = value
        else:
            argv += [flag, value]
    assert main(argv) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


def test_critic_warmup_needs_init_and_init_does_not_combine_with_resume(tmp_path, capsys):
    hp = tmp_path / "hp.yml"
    hp.write_text(HP, encoding="utf-8")
    assert main(["--algo", "ppo", "--env", "random-eddies-strong", "--hyperparams", str(hp), "-n", "64",
                 "--critic-warmup", "64", "--out", str(tmp_path / "x")]) == 2
    assert "--critic-warmup needs --init RUN" in capsys.readouterr().err
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "config.json").write_text("{}", encoding="utf-8")
    assert main(["--resume", str(tmp_path / "r"), "--init", str(INIT)]) == 2
    assert "--init cannot be combined with --resume" in capsys.readouterr().err


def _record_reset_seeds(monkeypatch) -> list[list[int]]:
    """A list that receives the seeds of every reset of the native vector env's SB3 adapter from now on."""
    from auv_current_env.wrappers.sb3 import SB3VecEnv

    seen: list[list[int]] = []
    reset = SB3VecEnv.reset

    def recording(self):
        seen.append(list(self._seeds))
        return reset(self)

    monkeypatch.setattr(SB3VecEnv, "reset", recording)
    return seen


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_each_run_seed_trains_on_its_own_block_of_env_seeds(tmp_path, monkeypatch, seed):
    """Run seed s resets its n training envs with seeds s * 100,000 + i (SB3 seeds them s + i, so runs 0 and 1
    shared seven of their eight env streams); run 0 keeps 0 .. n - 1."""
    from baselines.benchmark import TRAIN_SEEDS_PER_RUN

    seen = _record_reset_seeds(monkeypatch)
    hp = tmp_path / "hp.yml"
    hp.write_text(HP.replace("n_envs: 1", "n_envs: 3"), encoding="utf-8")
    assert main(["--algo", "ppo", "--env", "random-eddies", "--hyperparams", str(hp), "-n", "64",
                 "--eval-freq", "0", "--seed", str(seed), "--out", str(tmp_path / "run"), "--no-progress"]) == 0
    assert seen[0] == [seed * TRAIN_SEEDS_PER_RUN + i for i in range(3)]


@pytest.mark.parametrize("seed", [0, 1])
def test_a_resumed_run_seeds_its_envs_inside_its_own_block(tmp_path, monkeypatch, seed):
    """The fresh start and each resume take the next n seeds of the run's block (one rule on both paths): a
    resumed run 0 and a resumed run 1 share no env stream, and neither reuses its own earlier segment's."""
    from baselines.benchmark import TRAIN_SEEDS_PER_RUN

    seen = _record_reset_seeds(monkeypatch)
    hp = tmp_path / "hp.yml"
    hp.write_text(HP.replace("n_envs: 1", "n_envs: 3"), encoding="utf-8")
    run = tmp_path / "run"
    assert main(["--algo", "ppo", "--env", "random-eddies", "--hyperparams", str(hp), "-n", "64",
                 "--eval-freq", "0", "--seed", str(seed), "--out", str(run), "--no-progress"]) == 0
    assert seen[0] == [seed * TRAIN_SEEDS_PER_RUN + i for i in range(3)]
    for resumes, steps in ((1, 384), (2, 576)):   # a rollout of 3 envs x n_steps 64 is 192 steps
        seen.clear()
        assert main(["--resume", str(run), "--timesteps", str(steps), "--no-progress"]) == 0
        first = seed * TRAIN_SEEDS_PER_RUN + 3 * resumes
        assert seen[0] == [first + i for i in range(3)]
        assert all(seed * TRAIN_SEEDS_PER_RUN <= s < (seed + 1) * TRAIN_SEEDS_PER_RUN for s in seen[0])


def test_the_training_env_seeds_refuse_to_leave_the_run_s_block():
    from agents.run_folder import TrainingSetupError
    from agents.train import training_env_seed
    from baselines.benchmark import TRAIN_SEEDS_PER_RUN

    last = TRAIN_SEEDS_PER_RUN // 8 - 1
    assert training_env_seed(2, last, 8) == 3 * TRAIN_SEEDS_PER_RUN - 8
    with pytest.raises(TrainingSetupError, match="beyond the run's block of 100000 seeds"):
        training_env_seed(2, last + 1, 8)
