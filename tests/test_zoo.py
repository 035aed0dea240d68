"""rl-zoo3 as a supported training path: the shipped hyperparameter files are what the zoo builds, the zoo trains
from them with the t / t* callback, and ``auv-eval`` scores a zoo run folder with the env options it was trained
with (and refuses a model whose options it cannot find).
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
from collections import OrderedDict
from pathlib import Path

import pytest
import yaml

pytest.importorskip("stable_baselines3")
pytest.importorskip("rl_zoo3")

from agents.callbacks import MinTimeEvalCallback  # noqa: E402
from agents.config import build_algo_kwargs, load_hyperparams, normalize_kwargs, resolve_hyperparams  # noqa: E402
from agents.run_setup import HYPERPARAMS_DIR  # noqa: E402
from baselines.evaluate import evaluate  # noqa: E402
from baselines.model_policy import ModelPolicy  # noqa: E402
from baselines.policies import make_policy  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
VP3 = "auv_current_env/R2D4-VortexPair3-v0"
VP3_FOLDER = "auv_current_env-R2D4-VortexPair3-v0"   # the zoo's name for the id (huggingface_sb3.EnvironmentName)
SHIPPED = [(p.name, "td3" if p.name.startswith("td3") else "sac" if p.name.startswith("sac") else "ppo", env_id)
           for p in sorted(HYPERPARAMS_DIR.glob("*.yml")) for env_id in load_hyperparams(p)]


def _zoo_manager(file: Path, algo: str, env_id: str, tmp_path: Path):
    from rl_zoo3.exp_manager import ExperimentManager

    import auv_current_env  # noqa: F401  (registers the ids, as --gym-packages does)

    return ExperimentManager(argparse.Namespace(), algo, env_id, str(tmp_path), config=str(file), seed=0, verbose=0)


def _value(x, progress: float):
    return x(progress) if callable(x) else x


@pytest.mark.parametrize(("file", "algo", "env_id"), SHIPPED)
def test_shipped_files_are_what_rl_zoo3_builds(tmp_path, file, algo, env_id):
    # The zoo's own reading of the file (rl_zoo3.exp_manager): the constructor arguments it passes the algorithm
    # are those auv-train builds, and so are the env options, normalisation, budget and the callback.
    lookup = "auv_current_env/R2D4-Shear-v0" if env_id == "default" else env_id   # an id without an entry
    zoo = _zoo_manager(HYPERPARAMS_DIR / file, algo, lookup, tmp_path)
    raw, _ = zoo.read_hyperparameters()
    zoo_kwargs, env_wrapper, callbacks, vec_wrapper = zoo._preprocess_hyperparams(dict(raw))
    ours_hp = resolve_hyperparams(load_hyperparams(HYPERPARAMS_DIR / file), lookup, algo)
    ours = build_algo_kwargs(ours_hp, algo, action_dim=1)

    assert env_wrapper is None and vec_wrapper is None
    assert zoo_kwargs.pop("policy") == ours_hp["policy"] == "MlpPolicy"
    noise = {k: zoo_kwargs.pop(k) for k in ("noise_type", "noise_std") if k in zoo_kwargs}
    if noise:   # the zoo builds the noise object later, from the env's action space
        action_noise = ours.pop("action_noise")
        assert noise == {"noise_type": "normal", "noise_std": 0.1}
        assert action_noise._sigma.tolist() == [0.1]
    assert set(zoo_kwargs) == set(ours)
    for key, value in zoo_kwargs.items():
        if key in ("learning_rate", "clip_range"):
            for progress in (1.0, 0.25):
                assert _value(value, progress) == pytest.approx(_value(ours[key], progress)), key
        else:
            assert value == ours[key], key
    assert zoo.env_kwargs == ours_hp["env_kwargs"]
    assert zoo.n_envs == ours_hp["n_envs"] and zoo.n_timesteps == ours_hp["n_timesteps"]
    assert zoo.normalize and zoo.normalize_kwargs == {**normalize_kwargs(ours_hp["normalize"]),
                                                      "gamma": ours_hp["gamma"]}
    [callback] = callbacks
    assert isinstance(callback, MinTimeEvalCallback)
    assert callback.eval_freq == ours_hp["eval_freq"]
    assert callback.seeds == list(range(ours_hp["eval_seed"], ours_hp["eval_seed"] + ours_hp["eval_episodes"]))


@pytest.fixture(scope="module")
def zoo_run(tmp_path_factory):
    """A 2,048-step PPO run through ``python -m rl_zoo3.train`` with the shipped ppo.yml and its callback."""
    logs = tmp_path_factory.mktemp("zoo") / "logs"
    proc = subprocess.run(
        [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", VP3, "-conf", "agents/hyperparams/ppo.yml",
         "--gym-packages", "auv_current_env", "-n", "2000", "--eval-freq", "-1", "--seed", "0", "-f", str(logs)],
        cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return logs / "ppo" / f"{VP3_FOLDER}_1", proc.stdout


def test_zoo_trains_from_the_shipped_file_and_the_callback_scores_against_the_reference(zoo_run):
    run, out = zoo_run
    assert {p.name for p in (run / VP3_FOLDER).iterdir()} >= {"config.yml", "args.yml", "vecnormalize.pkl"}
    assert (run / f"{VP3_FOLDER}.zip").is_file()
    # One evaluation when training ended (2,048 steps: one rollout of 8 envs x 256), logged to the console and
    # to the SB3 logger under its own prefix.
    lines = re.findall(r"eval @ +(\d+) steps: success +([\d.]+) %, mean time +([\d.]+) s, mean t/t\* ([\d.]+)", out)
    assert [int(steps) for steps, *_ in lines] == [2048]
    assert "min_time_eval/" in out and "mean_t_ratio" in out


def test_auv_eval_scores_a_zoo_run_folder_with_its_env_options(zoo_run, capsys):
    from baselines.cli import main as auv_eval

    run, out = zoo_run
    [(success, mean_time, ratio)] = re.findall(
        r"eval @ +\d+ steps: success +([\d.]+) %, mean time +([\d.]+) s, mean t/t\* ([\d.]+)", out)
    policy = make_policy(f"model:{run}")
    assert policy.path.name == f"{VP3_FOLDER}.zip"   # the final model, whose statistics the zoo saved
    assert policy.algo == "PPO" and policy.obs_rms is not None
    assert policy.env_overrides == {"action_mode": "heading-los", "control_period": 30.0}
    assert policy.config.scenario == "vortex-pair-3" and policy.config.env_id == VP3
    [row] = evaluate("vortex-pair-3", [policy], episodes=1, progress=False).summary()
    # The same model, the same options and statistics as the callback's evaluation at the end of training: the
    # same deterministic episode (vortex-pair-3 is one fixed field, so the seed does not matter).
    assert float(success) == 100.0 and row["success_rate"] == 1.0
    assert f"{row['mean_time']:.1f}" == mean_time and f"{row['mean_t_ratio']:.3f}" == ratio
    # Flown with the env's defaults (deflection mode, 1 s control period), as auv-eval once did, it never arrives.
    policy.env_overrides = {}
    [wrong] = evaluate("vortex-pair-3", [policy], episodes=1, progress=False, with_reference=False).summary()
    assert wrong["success_rate"] == 0.0
    # And through the command line.
    assert auv_eval(["evaluate", "--scenario", "vortex-pair-3", "--policies", f"model:{run}"]) == 0
    table = capsys.readouterr().out
    model_row = next(line for line in table.splitlines() if line.startswith(f"| model:{run.name}"))
    assert "| 100 % |" in model_row and f"| {float(mean_time):.1f} |" in model_row


def test_a_model_whose_env_options_cannot_be_found_is_refused(zoo_run, tmp_path):
    run, _ = zoo_run
    bare = tmp_path / "bare.zip"
    shutil.copyfile(run / f"{VP3_FOLDER}.zip", bare)
    with pytest.raises(ValueError, match=r"bare\.zip'.*env options it was trained with are unknown.*"
                                         r"ModelPolicy\(path, env_kwargs="):
        ModelPolicy(bare)
    explicit = ModelPolicy(bare, env_kwargs={"action_mode": "heading-los", "control_period": 30.0})
    assert explicit.env_overrides == {"action_mode": "heading-los", "control_period": 30.0}
    assert explicit.obs_rms is None   # no statistics beside it: the caller's responsibility
    # A zoo run that normalised observations but lost its statistics.
    copy = tmp_path / "copy"
    shutil.copytree(run, copy)
    (copy / VP3_FOLDER / "vecnormalize.pkl").unlink()
    with pytest.raises(ValueError, match=r"trained on normalised observations .*config\.yml.*vecnormalize\.pkl"):
        ModelPolicy(copy)


def _fake_zoo_run(tmp_path: Path, env_id: str, config: dict, args: dict) -> Path:
    """A zoo run folder as rl_zoo3 writes it (OrderedDict YAML), holding an untrained model."""
    import gymnasium as gym
    from huggingface_sb3 import EnvironmentName
    from stable_baselines3 import PPO

    name = str(EnvironmentName(env_id))
    run = tmp_path / f"{name}_1"
    (run / name).mkdir(parents=True)
    PPO("MlpPolicy", gym.make(env_id, scenario="uniform"), n_steps=64, batch_size=32, device="cpu").save(
        str(run / name))
    for file, data in (("config.yml", config), ("args.yml", {"algo": "ppo", "env": env_id, **args})):
        with open(run / name / file, "w") as fh:
            yaml.dump(OrderedDict(sorted(data.items())), fh)
    return run


def test_zoo_env_options_come_from_config_yml_else_from_the_recorded_command_line(tmp_path):
    generic = "auv_current_env/R2D4-v0"
    # --env-kwargs on the zoo's command line, no env_kwargs in the file: args.yml has them (with a tuple).
    run = _fake_zoo_run(tmp_path / "a", generic, {"normalize": False, "policy": "MlpPolicy"},
                        {"env_kwargs": {"scenario": "uniform", "control_period": 5.0, "action_mode": "heading"},
                         "gym_packages": ("auv_current_env",)})
    policy = ModelPolicy(run)
    assert policy.env_overrides == {"control_period": 5.0, "action_mode": "heading"}   # the scenario is the evaluator's
    assert policy.config.scenario == "uniform" and policy.obs_rms is None
    # The file's env_kwargs are what the zoo trained with (it replaces them by --env-kwargs when both are given,
    # and records the result in config.yml).
    run = _fake_zoo_run(tmp_path / "b", generic, {"env_kwargs": {"scenario": "uniform", "goal_radius": 8.0},
                                                  "normalize": False}, {"env_kwargs": None})
    assert ModelPolicy(run).env_overrides == {"goal_radius": 8.0}


def test_zoo_files_are_read_without_constructing_arbitrary_objects(tmp_path):
    run = _fake_zoo_run(tmp_path, "auv_current_env/R2D4-v0", {"normalize": False}, {"env_kwargs": None})
    params = run / "auv_current_env-R2D4-v0" / "config.yml"
    params.write_text("!!python/object/apply:os.system [echo owned]\n")
    with pytest.raises(ValueError, match=r"cannot read the rl-zoo3 run file '.*config\.yml'"):
        ModelPolicy(run)
