"""The training pipeline (agents/): hyperparameter validation, the CLI, run folders, resume, kill-safety, and
the shipped pretrained models.

The training runs here are smoke runs (a few hundred steps on a 200 m test crossing with a coarse physics step)
that check the plumbing, not learning; learning is measured by the runs documented in docs/results.md.
"""

from __future__ import annotations

import json
import math
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import pytest

pytest.importorskip("stable_baselines3")

from agents.config import HyperparameterError, load_hyperparams, resolve_hyperparams  # noqa: E402
from agents.run_folder import latest_checkpoint  # noqa: E402
from agents.run_setup import HYPERPARAMS_DIR  # noqa: E402
from agents.train import main  # noqa: E402
from baselines.evaluate import evaluate  # noqa: E402
from baselines.model_policy import ModelPolicy  # noqa: E402
from baselines.reference import field_fingerprint  # noqa: E402

GENERIC = "auv_current_env/R2D4-v0"
REPO = Path(__file__).resolve().parent.parent
PRETRAINED = REPO / "agents" / "pretrained"

SCENARIO = """\
name: short-crossing
description: 200 m across a 0.3 m/s cross current (test scenario)
field: {type: uniform, u: 0.0, v: 0.3}
start: [-100, 0]
goal: [100, 0]
bounds: [-300, 300, -300, 300]
time_limit: 400
"""

# Tiny networks, short rollouts, a coarse physics step: the plumbing, fast.
HYPERPARAMS = """\
default:
  policy: MlpPolicy
  env_kwargs: {action_mode: heading-los, physics_dt: 0.5, control_period: 5.0}
  normalize: true
"""
ALGO_EXTRA = {
    "ppo": "  n_steps: 64\n  batch_size: 32\n  n_epochs: 2\n  policy_kwargs: {net_arch: [16], log_std_init: -2.0}\n",
    "sac": "  learning_starts: 50\n  batch_size: 32\n  buffer_size: 2000\n  policy_kwargs: {net_arch: [16]}\n",
    "td3": "  learning_starts: 50\n  batch_size: 32\n  buffer_size: 2000\n  policy_kwargs: {net_arch: [16]}\n"
           "  noise_type: normal\n  noise_std: 0.05\n",
}
# Evaluation and checkpoints are command-line settings (as in rl-zoo3).
RUN_FLAGS = ("--eval-freq", "100", "--eval-episodes", "1", "--save-freq", "100")


@pytest.fixture()
def scenario_file(tmp_path: Path) -> Path:
    path = tmp_path / "short.yml"
    path.write_text(SCENARIO, encoding="utf-8")
    return path


def hyperparams_file(tmp_path: Path, algo: str, extra: str = "") -> Path:
    path = tmp_path / f"{algo}.yml"
    path.write_text(HYPERPARAMS + ALGO_EXTRA[algo] + extra, encoding="utf-8")
    return path


def train_args(algo, scenario_file, hp, out, timesteps=200, *extra):
    return ["--algo", algo, "--env", GENERIC, "--env-kwargs", f"scenario={str(scenario_file)!r}",
            "--timesteps", str(timesteps), "--hyperparams", str(hp), "--out", str(out), "--no-progress",
            *RUN_FLAGS, *extra]


# -- hyperparameter files ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_shipped_hyperparameter_files_resolve_for_every_entry(algo):
    table = load_hyperparams(HYPERPARAMS_DIR / f"{algo}.yml")
    assert "default" in table
    for env_id in table:
        hp = resolve_hyperparams(table, env_id, algo)
        assert hp["policy"] == "MlpPolicy"
        assert hp["eval_episodes"] >= 1


# What the shipped files resolved to before they moved to rl-zoo3's layout (read from the files of that time:
# `default` laid under each env id's entry, the pipeline keys eval_freq/eval_episodes/checkpoint_freq in them).
# Only TD3's action noise changed spelling: action_noise {type: normal, sigma: 0.1} is noise_type/noise_std now.
_RUN = {"eval_seed": 1_000_000, "keep_checkpoints": 2, "save_replay_buffer": True}
_NORM = {"norm_obs": True, "norm_reward": False}
_PPO = {"policy": "MlpPolicy", "n_timesteps": 300_000, "n_envs": 8, "normalize": _NORM,
        "env_kwargs": {"action_mode": "heading-los", "control_period": 10.0}, "eval_freq": 10_000,
        "eval_episodes": 1, **_RUN, "checkpoint_freq": 50_000, "n_steps": 256, "batch_size": 256, "n_epochs": 10,
        "gamma": 0.99, "gae_lambda": 0.95, "learning_rate": 3.0e-4, "clip_range": 0.2, "ent_coef": 0.0,
        "policy_kwargs": {"net_arch": {"pi": [64, 64], "vf": [64, 64]}, "activation_fn": "tanh",
                          "log_std_init": -1.5}}
_OFF = {"policy": "MlpPolicy", "n_timesteps": 100_000, "n_envs": 1, "normalize": _NORM,
        "env_kwargs": {"action_mode": "heading-los"}, "eval_freq": 5000, "eval_episodes": 1, **_RUN,
        "checkpoint_freq": 5000, "buffer_size": 100_000, "learning_starts": 1000, "batch_size": 256,
        "tau": 0.005, "gamma": 0.99, "train_freq": 1, "gradient_steps": 1, "policy_kwargs": {"net_arch": [64, 64]}}
_SAC = {**_OFF, "learning_rate": 3.0e-4, "ent_coef": "auto"}
_TD3 = {**_OFF, "learning_rate": 1.0e-3, "noise_type": "normal", "noise_std": 0.1}
_VP3, _RE = "auv_current_env/R2D4-VortexPair3-v0", "auv_current_env/R2D4-RandomEddies-v0"
_OCEAN = "auv_current_env/R2D4-OceanSampleRandom-v0"
_RE_OFF_KW = {"action_mode": "heading-los", "control_period": 10.0, "current_patch": 3, "patch_spacing": 100.0}
_PPO_VP3_SHORT = {k: v for k, v in _PPO.items() if k not in ("n_epochs", "gae_lambda", "clip_range", "ent_coef")}
_PPO_RE = {**_PPO, "n_timesteps": 2_000_000, "n_steps": 512, "batch_size": 512, "eval_freq": 50_000,
           "eval_episodes": 50, "env_kwargs": {"action_mode": "heading-los", "control_period": 10.0,
                                               "current_patch": 5, "patch_spacing": 100.0},
           "policy_kwargs": {"net_arch": {"pi": [128, 128], "vf": [128, 128]}, "activation_fn": "tanh",
                             "log_std_init": -1.5}}
SHIPPED_RESOLVED = {
    ("ppo.yml", "ppo", "default"): _PPO,
    ("ppo.yml", "ppo", _VP3): {**_PPO, "env_kwargs": {"action_mode": "heading-los", "control_period": 30.0},
                               "learning_rate": "lin_3.0e-4"},
    ("ppo.yml", "ppo", _RE): _PPO_RE,
    ("ppo.yml", "ppo", _OCEAN): {**_PPO_RE, "n_timesteps": 800_000, "eval_freq": 100_000},
    ("ppo-fast.yml", "ppo", _RE): {**_PPO_RE, "n_envs": 32, "n_steps": 128,
                                   "env_kwargs": {**_PPO_RE["env_kwargs"], "integrator": "rk3-path"}},
    ("sac.yml", "sac", "default"): _SAC,
    ("sac.yml", "sac", _VP3): {**_SAC, "env_kwargs": {"action_mode": "heading-los", "control_period": 10.0}},
    ("sac.yml", "sac", _RE): {**_SAC, "env_kwargs": _RE_OFF_KW, "eval_episodes": 20},
    ("td3.yml", "td3", "default"): _TD3,
    ("td3.yml", "td3", _VP3): {**_TD3, "env_kwargs": {"action_mode": "heading-los", "control_period": 10.0}},
    ("td3.yml", "td3", _RE): {**_TD3, "env_kwargs": _RE_OFF_KW, "eval_episodes": 20},
    ("ppo-vp3-robust.yml", "ppo", _VP3): {
        **_PPO_VP3_SHORT, "eval_episodes": 10, "learning_rate": "lin_3.0e-4",
        "env_kwargs": {"action_mode": "heading-los", "control_period": 30.0, "start_position_noise": 10.0,
                       "start_heading_noise": 0.1}},
    ("ppo-vp3-sde.yml", "ppo", _VP3): {
        **_PPO_VP3_SHORT, "use_sde": True, "sde_sample_freq": -1,
        "policy_kwargs": {"net_arch": {"pi": [64, 64], "vf": [64, 64]}, "activation_fn": "tanh",
                          "log_std_init": -1.0}},
}


@pytest.mark.parametrize(("file", "algo", "env_id"), sorted(SHIPPED_RESOLVED))
def test_shipped_files_resolve_to_the_hyperparameters_they_always_had(file, algo, env_id):
    table = load_hyperparams(HYPERPARAMS_DIR / file)
    assert resolve_hyperparams(table, env_id, algo) == SHIPPED_RESOLVED[(file, algo, env_id)]
    # Every entry is flat and complete (rl-zoo3 reads one entry): no env id's entry relies on `default`.
    assert "policy" in table[env_id] and "n_timesteps" in table[env_id]


def test_every_shipped_entry_is_pinned():
    entries = {(p.name, k) for p in HYPERPARAMS_DIR.glob("*.yml") for k in load_hyperparams(p)}
    assert entries == {(f, e) for f, _, e in SHIPPED_RESOLVED}


def test_an_env_id_without_an_entry_gets_default_whole():
    table = load_hyperparams(HYPERPARAMS_DIR / "ppo.yml")
    assert resolve_hyperparams(table, "auv_current_env/R2D4-Shear-v0", "ppo") == _PPO


def _auv_train_runs() -> list[Path]:
    """The shipped models trained by auv-train (an imitation run, ``"method": "dagger"``, has no hyperparameter
    file: ``tests/test_benchmark.py`` checks it reproduces its scores)."""
    folders = sorted(p for p in PRETRAINED.glob("*") if (p / "config.json").exists())
    return [p for p in folders if json.loads((p / "config.json").read_text()).get("method") is None]


def test_every_shipped_model_is_an_auv_train_run_or_a_scored_imitation_run():
    for p in sorted(p for p in PRETRAINED.glob("*") if (p / "config.json").exists()):
        method = json.loads((p / "config.json").read_text()).get("method")
        assert method in (None, "dagger"), (p, method)
    assert len(_auv_train_runs()) >= 3


def test_rank_key_orders_success_then_t_ratio_with_no_t_ratio_last():
    from baselines.benchmark import rank_key

    ordered = [{"success_rate": 1.0, "mean_t_ratio": 1.01}, {"success_rate": 1.0, "mean_t_ratio": 1.2},
               {"success_rate": 1.0, "mean_t_ratio": math.nan, "mean_time": 100.0},
               {"success_rate": 0.5, "mean_t_ratio": 1.0}, {"success_rate": 0.0, "mean_t_ratio": None}]
    assert sorted(ordered, key=rank_key, reverse=True) == ordered
    # the mean time is no tie-breaker: two rows without a t/t* tie, whatever their times
    assert rank_key({"success_rate": 1.0, "mean_t_ratio": math.nan, "mean_time": 90.0}) == \
        rank_key({"success_rate": 1.0, "mean_t_ratio": math.inf, "mean_time": 100.0})


def test_the_shipped_best_models_are_the_best_by_rank_key():
    """Every shipped evaluation log, replayed with rank_key, marks the same rows best (auv-train's ``is_best``)
    and keeps the same imitation round (``best_round``): no shipped model depends on the ranking's tie-breaks."""
    import csv

    from baselines.benchmark import rank_key

    def replay(keys):
        best, marks = None, []
        for key in keys:
            marks.append(best is None or key > best)
            best = key if marks[-1] else best
        return marks

    logs = sorted(PRETRAINED.glob("*/evaluations.csv"))
    for path in logs:
        rows = list(csv.DictReader(path.open(encoding="utf-8")))
        keys = [rank_key({"success_rate": float(r["success_rate"]),
                          "mean_t_ratio": float(r["mean_t_ratio"]) if r["mean_t_ratio"] else None}) for r in rows]
        assert replay(keys) == [r["is_best"] == "True" for r in rows], path
    imitation = sorted(PRETRAINED.glob("*/imitation-log.json"))
    for path in imitation:
        log = json.loads(path.read_text(encoding="utf-8"))
        keys = [rank_key({"success_rate": e["validation_success"], "mean_t_ratio": e["validation_mean_t_ratio"]})
                for e in log["rounds"]]
        kept = [e["round"] for e, best in zip(log["rounds"], replay(keys), strict=True) if best][-1]
        assert kept == log["best_round"], path
    assert len(logs) >= 5 and len(imitation) >= 10


@pytest.mark.parametrize("folder", _auv_train_runs(), ids=lambda p: p.name)
def test_pretrained_models_were_trained_with_what_the_shipped_files_resolve_to(folder):
    # The run records of the shipped models: the same file and env id resolve to the same hyperparameters and
    # env options today, so retraining reproduces them.
    config = json.loads((folder / "config.json").read_text())
    hp = resolve_hyperparams(load_hyperparams(HYPERPARAMS_DIR / Path(config["hyperparams_file"]).name),
                             config["env_id"], config["algo"])
    assert hp.pop("env_kwargs") == config.get("training_env_kwargs", config["env_kwargs"])
    assert hp == config["hyperparameters"]


def test_policy_kwargs_strings_are_read_not_evaluated():
    from agents.config import parse_python_literal

    value = parse_python_literal("dict(net_arch=dict(pi=[64, 64], vf=[32]), activation_fn=th.nn.ReLU, "
                                 "log_std_init=-1.5, ortho_init=False, optimizer_kwargs={'eps': 1e-5})")
    assert value == {"net_arch": {"pi": [64, 64], "vf": [32]}, "activation_fn": "relu", "log_std_init": -1.5,
                     "ortho_init": False, "optimizer_kwargs": {"eps": 1e-5}}
    for text in ("__import__('os').system('true')", "dict(**x)", "nn.Tanh()", "[i for i in range(3)]"):
        with pytest.raises(HyperparameterError, match="never evaluates code"):
            parse_python_literal(text)


def test_an_entry_without_policy_says_entries_are_not_layered(tmp_path):
    path = tmp_path / "old.yml"
    path.write_text(f"default:\n  policy: MlpPolicy\n  n_steps: 64\n{GENERIC}:\n  n_steps: 32\n", encoding="utf-8")
    with pytest.raises(HyperparameterError, match="policy is required .* none is laid over 'default'"):
        resolve_hyperparams(load_hyperparams(path), GENERIC, "ppo")


def test_unknown_key_fails_naming_it_and_the_closest_valid_one(tmp_path):
    path = tmp_path / "bad.yml"
    path.write_text("default:\n  learning_rat: 0.001\n", encoding="utf-8")
    with pytest.raises(HyperparameterError, match=r"unknown hyperparameter 'learning_rat'.*did you mean "
                                                  r"'learning_rate'"):
        resolve_hyperparams(load_hyperparams(path), GENERIC, "ppo")


def test_unknown_key_through_the_cli_exits_2_with_the_message(tmp_path, scenario_file, capsys):
    path = tmp_path / "bad.yml"
    path.write_text(f"{GENERIC}:\n  n_step: 64\n", encoding="utf-8")
    assert main(train_args("ppo", scenario_file, path, tmp_path / "run")) == 2
    err = capsys.readouterr().err
    assert "unknown hyperparameter 'n_step'" in err and "did you mean 'n_steps'" in err
    assert not (tmp_path / "run" / "config.json").exists()


@pytest.mark.parametrize(("entry", "message"), [
    ("gamma: 1.5", "gamma must be a number in (0, 1]"),
    ("n_steps: -8", "n_steps must be a positive integer"),
    ("batch_size: 64.0", "batch_size must be a positive integer"),
    ("learning_rate: fast", "learning_rate must be a number > 0 or 'lin_<number>'"),
    ('policy_kwargs: "dict(activation_fn=nn.Tanhh)"', "unknown activation 'nn.Tanhh'; did you mean 'nn.Tanh'"),
    ("policy_kwargs: {activation_fn: tanh}", "rl-zoo3 cannot read an activation named in a YAML mapping"),
    ('policy_kwargs: "dict(net_arch=__import__(\'os\').getcwd())"', "auv-train never evaluates code"),
    ("clip_range_vf: null", "clip_range_vf must be a number > 0"),   # the zoo rejects null: leave it out
    ("eval_freq: 1000", "eval_freq is not a hyperparameter (rl-zoo3 layout): give --eval-freq"),
    ("checkpoint_freq: 1000", "give --save-freq on the command line"),
    ("env_wrapper: gymnasium.wrappers.TimeLimit", "rl-zoo3 option auv-train does not run"),
    ("callback: stable_baselines3.common.callbacks.CheckpointCallback",
     "auv-train runs only 'agents.callbacks.MinTimeEvalCallback'"),
    ("callback: {agents.callbacks.MinTimeEvalCallback: {eval_frq: 10}}", "unknown keyword 'eval_frq'"),
    ("policy_kwargs: {net_arch: '64'}", "net_arch must be a list of layer widths"),
    ("policy_kwargs: {net_arc: [64]}", "unknown policy_kwargs key 'net_arc'"),
    ("normalize: {norm_ob: true}", "unknown normalize option 'norm_ob'"),
    ("normalize: 'yes'", "normalize must be true, false or a mapping"),
    ("ent_coef: auto", "ent_coef must be a number >= 0"),   # 'auto' is SAC's, not PPO's
    ("sde_sample_freq: -2", "sde_sample_freq must be an integer >= -1"),
])
def test_bad_values_fail_clearly(tmp_path, entry, message):
    path = tmp_path / "bad.yml"
    path.write_text(f"default:\n  {entry}\n", encoding="utf-8")
    with pytest.raises(HyperparameterError) as info:
        resolve_hyperparams(load_hyperparams(path), GENERIC, "ppo")
    assert message in str(info.value)


def test_sac_accepts_auto_entropy_and_td3_rejects_unknown_noise(tmp_path):
    path = tmp_path / "ok.yml"
    path.write_text("default:\n  policy: MlpPolicy\n  ent_coef: auto_0.1\n  train_freq: [1, episode]\n",
                    encoding="utf-8")
    assert resolve_hyperparams(load_hyperparams(path), GENERIC, "sac")["ent_coef"] == "auto_0.1"
    path.write_text("default:\n  policy: MlpPolicy\n  noise_type: pink\n  noise_std: 0.1\n", encoding="utf-8")
    with pytest.raises(HyperparameterError, match="noise_type must be one of normal, ornstein-uhlenbeck"):
        resolve_hyperparams(load_hyperparams(path), GENERIC, "td3")
    path.write_text("default:\n  policy: MlpPolicy\n  action_noise: {type: normal, sigma: 0.1}\n", encoding="utf-8")
    with pytest.raises(HyperparameterError, match="give the zoo's noise_type"):
        resolve_hyperparams(load_hyperparams(path), GENERIC, "td3")


def test_yaml_that_is_not_a_mapping_fails(tmp_path):
    path = tmp_path / "list.yml"
    path.write_text("- a\n- b\n", encoding="utf-8")
    with pytest.raises(HyperparameterError, match="must map env ids"):
        load_hyperparams(path)


# -- command line -----------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("argv", "message"), [
    (["--algo", "ppo", "--env", "auv_current_env/R2D4-VortexPiar3-v0", "--out", "X"],
     "did you mean 'auv_current_env/R2D4-VortexPair3-v0'"),
    (["--algo", "ppo", "--env", GENERIC, "--env-kwargs", "goal_radus=3", "--out", "X"],
     "did you mean 'goal_radius'"),
    (["--algo", "ppo", "--env", GENERIC, "--env-kwargs", "action_mode=sideways", "--out", "X"],
     "action_mode must be one of"),
    (["--algo", "ppo", "--env", GENERIC, "--env-kwargs", "noequals", "--out", "X"], "key=value"),
    (["--algo", "ppo", "--env", GENERIC], "--out is required"),
    (["--algo", "ppo", "--env", "auv_current_env/R2D4-Shear-v0", "--env-kwargs", "scenario=uniform", "--out", "X"],
     "fixes its scenario"),
    (["--resume", "no/such/run"], "is not a run folder"),
    (["--algo", "ppo", "--env", "auv_current_env/R2D4-RandomEddies-v0", "--hyperparams", "{hp}", "--eval-seed", "3",
      "-n", "100", "--out", "Y"], "disjoint from the training ones"),
    (["--algo", "ppo", "--env", "vortex-pair3", "--out", "X"], "did you mean 'vortex-pair-3'"),
    (["--algo", "ppo", "--env", "shear", "--env-kwargs", "scenario='uniform'", "--out", "X"],
     "--env shear names the scenario"),
    (["--algo", "ppo", "--env", GENERIC, "--hyperparams", "{hp}", "--out", "X"], "gives no n_timesteps"),
    (["--resume", "X", "--eval-freq", "5"], "--eval-freq cannot be combined with --resume"),
])
def test_bad_cli_values_exit_2_with_a_clear_message(tmp_path, monkeypatch, capsys, argv, message):
    monkeypatch.chdir(tmp_path)
    hp = tmp_path / "hp.yml"
    hp.write_text("default:\n  policy: MlpPolicy\n", encoding="utf-8")
    (tmp_path / "X").mkdir()
    (tmp_path / "X" / "config.json").write_text("{}", encoding="utf-8")
    assert main([a.replace("{hp}", str(hp)) for a in argv]) == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize(("argv", "message"), [
    (["--algo", "a2c"], "invalid choice: 'a2c'"),
    (["--timesteps", "-5"], "--timesteps must be a positive integer, got '-5'"),
    (["--n-envs", "two"], "--n-envs must be a positive integer, got 'two'"),
    (["--seed", "-1"], "--seed must be a non-negative integer"),
])
def test_bad_argument_types_are_argparse_errors(capsys, argv, message):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    assert message in capsys.readouterr().err


# -- training, saving, loading, evaluating ---------------------------------------------------------------------------
@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_short_training_run_saves_loads_and_evaluates(tmp_path, scenario_file, algo):
    run = tmp_path / "run"
    hp = hyperparams_file(tmp_path, algo)
    assert main(train_args(algo, scenario_file, hp, run, 200)) == 0
    for name in ("config.json", "command.txt", "best_model.zip", "vecnormalize.pkl", "final/final_model.zip",
                 "final/vecnormalize.pkl", "evaluations.csv", "evaluations.json"):
        assert (run / name).is_file(), name
    config = json.loads((run / "config.json").read_text())
    assert config["algo"] == algo and config["env_id"] == GENERIC and config["scenario"] == str(scenario_file)
    assert "scenario" not in config["env_kwargs"]   # ModelPolicy lays env_kwargs over the evaluated scenario
    assert config["env_kwargs"]["action_mode"] == "heading-los"
    assert config["status"] == "completed" and config["trained_timesteps"] >= 200
    assert {"stable_baselines3", "torch", "auv_current_env"} <= set(config["versions"])
    assert (run / "command.txt").read_text().startswith("auv-train --algo " + algo)
    log = json.loads((run / "evaluations.json").read_text())["evaluations"]
    assert [r["timesteps"] for r in log][:2] == [100, 200]
    assert sum(r["is_best"] for r in log) >= 1
    ckpt = latest_checkpoint(run)
    assert ckpt is not None and int(ckpt.name) == config["trained_timesteps"]
    assert (ckpt / "replay_buffer.pkl").exists() == (algo != "ppo")
    # Through the evaluator, as `auv-eval evaluate --policies model:RUN` flies it.
    policy = ModelPolicy(run)
    assert policy.algo == algo.upper() and policy.obs_rms is not None
    assert policy.env_overrides["control_period"] == 5.0
    ev = evaluate(str(scenario_file), [policy], episodes=1, progress=False)
    [row] = ev.summary()
    # heading-los starts near pure pursuit, which crosses this field: the smoke agent arrives.
    assert row["success_rate"] == 1.0 and 0.9 < row["mean_t_ratio"] < 1.5


def test_export_and_learning_curve_of_a_run(tmp_path, scenario_file):
    from agents.export import export_run
    from agents.plot import plot_runs, read_log

    run = tmp_path / "run"
    assert main(train_args("ppo", scenario_file, hyperparams_file(tmp_path, "ppo"), run, 128)) == 0
    shipped = export_run(run, tmp_path / "shipped", drop=("physics_dt",), test_seed=7)
    assert {p.name for p in shipped.iterdir()} == {"best_model.zip", "vecnormalize.pkl", "config.json"}
    config = json.loads((shipped / "config.json").read_text())
    assert "physics_dt" not in config["env_kwargs"] and config["training_env_kwargs"]["physics_dt"] == 0.5
    assert config["test_seed"] == 7 and config["best_evaluation"]["is_best"]
    policy = ModelPolicy(shipped)
    assert "physics_dt" not in policy.env_overrides and policy.obs_rms is not None
    with pytest.raises(ValueError, match="not among the run's env_kwargs"):
        export_run(run, tmp_path / "other", drop=("goal_radius",))
    assert read_log(run)["timesteps"] == [100.0, 128.0]
    png = plot_runs([run], tmp_path / "curve.png", baselines={"pn": 1.1}, target=1.05)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_resume_continues_the_step_count(tmp_path, scenario_file):
    run = tmp_path / "run"
    hp = hyperparams_file(tmp_path, "ppo")
    assert main(train_args("ppo", scenario_file, hp, run, 128)) == 0
    first = latest_checkpoint(run)
    assert int(first.name) == 128
    assert main(["--resume", str(run), "--timesteps", "256", "--no-progress"]) == 0
    last = latest_checkpoint(run)
    assert int(last.name) == 256
    state = json.loads((last / "state.json").read_text())
    assert state["resumes"] == 1 and state["num_timesteps"] == 256
    log = json.loads((run / "evaluations.json").read_text())["evaluations"]
    steps = [r["timesteps"] for r in log]
    assert steps == sorted(steps) and steps[-1] == 256 and 100 in steps and 200 in steps
    from stable_baselines3 import PPO

    assert PPO.load(str(run / "final" / "final_model.zip"), device="cpu").num_timesteps == 256
    assert (run / "command.txt").read_text().splitlines()[1].startswith("auv-train --resume")
    # A finished run resumes to nothing; a run folder cannot be created twice.
    assert main(["--resume", str(run), "--no-progress"]) == 0
    assert main(train_args("ppo", scenario_file, hp, run, 128)) == 2


def _auv_train_command() -> list[str]:
    """The installed console script (as the README runs it), else the module."""
    script = Path(sys.executable).parent / "auv-train"
    return [str(script)] if script.exists() else [sys.executable, "-m", "agents.train"]


def test_the_documented_command_trains_with_the_default_progress_bar(tmp_path, scenario_file):
    # The README's command shape with its default settings (a progress bar): it once crashed with "You must
    # install tqdm and rich" because the rl extra did not bring rich. Here with a scenario file as --env.
    run = tmp_path / "runs" / "short"
    hp = hyperparams_file(tmp_path, "ppo")
    proc = subprocess.run([*_auv_train_command(), "--algo", "ppo", "--env", str(scenario_file), "--seed", "0",
                           "--out", str(run), "-n", "256", "--hyperparams", str(hp), "--eval-freq", "128",
                           "--eval-episodes", "1"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "no progress bar" not in proc.stderr
    config = json.loads((run / "config.json").read_text())
    assert config["status"] == "completed" and config["trained_timesteps"] == 256
    assert config["env_id"] == GENERIC and config["scenario"] == str(scenario_file)
    assert (run / "best_model.zip").is_file()


def _without_progress_bar_packages(monkeypatch) -> None:
    """What an install without rich looks like: SB3's progress bar has no tqdm, and rich does not import."""
    import stable_baselines3.common.callbacks as sb3_callbacks

    monkeypatch.setattr(sb3_callbacks, "tqdm", None)
    monkeypatch.setitem(sys.modules, "rich", None)
    monkeypatch.setitem(sys.modules, "tqdm.rich", None)


def test_without_tqdm_or_rich_training_goes_on_with_one_warning(tmp_path, scenario_file, monkeypatch, capsys):
    _without_progress_bar_packages(monkeypatch)
    run = tmp_path / "run"
    argv = [a for a in train_args("ppo", scenario_file, hyperparams_file(tmp_path, "ppo"), run, 64)
            if a != "--no-progress"]
    assert main(argv) == 0
    warnings = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
    assert len(warnings) == 1 and "no progress bar" in warnings[0] and "pip install tqdm rich" in warnings[0]
    assert json.loads((run / "config.json").read_text())["status"] == "completed"


@pytest.mark.filterwarnings("ignore:rich is experimental")
def test_a_failed_start_leaves_nothing_that_blocks_the_retry(tmp_path, scenario_file, monkeypatch):
    # The crash of the issue: SB3 raises when it builds its progress bar, at the start of learn().
    import stable_baselines3.common.callbacks as sb3_callbacks

    run = tmp_path / "run"
    hp = hyperparams_file(tmp_path, "ppo")
    argv = [a for a in train_args("ppo", scenario_file, hp, run, 64) if a != "--no-progress"]
    with monkeypatch.context() as m:
        m.setattr(sb3_callbacks, "tqdm", None)
        with pytest.raises(ImportError, match="tqdm and rich"):
            main(argv)
    assert not (run / "config.json").exists() and not (run / "command.txt").exists()
    assert main(argv) == 0
    assert json.loads((run / "config.json").read_text())["status"] == "completed"
    assert len((run / "command.txt").read_text().splitlines()) == 1


def test_a_folder_left_by_a_failed_start_is_started_afresh(tmp_path, scenario_file, capsys):
    # What an earlier auv-train left after such a crash: config.json and command.txt, no checkpoint, no model.
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text(json.dumps({"algo": "ppo", "env_id": GENERIC, "status": "training"}))
    (run / "command.txt").write_text("auv-train --algo ppo (the failed start)\n")
    assert main(["--resume", str(run), "--no-progress"]) == 2
    assert "stopped before its first checkpoint: start it again with the same command" in capsys.readouterr().err
    argv = train_args("ppo", scenario_file, hyperparams_file(tmp_path, "ppo"), run, 64)
    assert main(argv) == 0
    assert (run / "command.txt").read_text().splitlines() == [shlex.join(["auv-train", *argv])]
    # A folder with a checkpoint is a run: still refused.
    assert main(argv) == 2
    assert "already holds a run" in capsys.readouterr().err


@pytest.mark.parametrize(("env", "env_id", "scenario"), [
    ("auv_current_env/R2D4-Shear-v0", "auv_current_env/R2D4-Shear-v0", "shear"),
    ("auv_current_env:auv_current_env/R2D4-Shear-v0", "auv_current_env/R2D4-Shear-v0", "shear"),
    ("shear", GENERIC, "shear"),
    ("{file}", GENERIC, "{file}"),
])
def test_env_takes_an_id_a_scenario_name_or_a_scenario_file(tmp_path, scenario_file, env, env_id, scenario):
    from agents.run_setup import build_parser, prepare

    argv = ["--algo", "ppo", "--env", env.replace("{file}", str(scenario_file)), "--out", str(tmp_path / "run")]
    setup = prepare(build_parser().parse_args(argv), argv)
    config = setup.config
    assert config.env_id == env_id and config.scenario == scenario.replace("{file}", str(scenario_file))
    assert "scenario" not in config.env_kwargs
    # The hyperparameters are those of the resolved id: the Shear id and the generic one both get `default`.
    assert config.env_kwargs == {"action_mode": "heading-los", "control_period": 10.0}
    assert not (tmp_path / "run").exists()   # preparing writes nothing


def test_run_flags_override_the_callback_entry_and_the_defaults(tmp_path):
    from agents.run_setup import build_parser, prepare

    base = ["--algo", "sac", "--env", "auv_current_env/R2D4-VortexPair3-v0", "--out", str(tmp_path / "run")]
    hp = prepare(build_parser().parse_args(base), base).config.hyperparameters
    assert (hp["eval_freq"], hp["eval_episodes"], hp["checkpoint_freq"], hp["save_replay_buffer"]) == (5000, 1, 5000,
                                                                                                       True)
    argv = [*base, "--eval-freq", "7", "--eval-episodes", "3", "--eval-seed", "5", "--save-freq", "11",
            "--keep-checkpoints", "4", "--no-replay-buffer"]
    config = prepare(build_parser().parse_args(argv), argv).config
    hp = config.hyperparameters
    assert (hp["eval_freq"], hp["eval_episodes"], hp["eval_seed"], hp["checkpoint_freq"], hp["keep_checkpoints"],
            hp["save_replay_buffer"]) == (7, 3, 5, 11, 4, False)
    assert config.eval_seeds == [5, 6, 7]


def test_eval_and_checkpoint_flags_as_in_the_zoo(tmp_path, scenario_file):
    run = tmp_path / "run"
    hp = hyperparams_file(tmp_path, "ppo")
    argv = train_args("ppo", scenario_file, hp, run, 64)[:-len(RUN_FLAGS)]
    argv = [a if a != "--timesteps" else "-n" for a in argv] + ["--eval-freq", "-1", "--save-freq", "0"]
    assert main(argv) == 0
    config = json.loads((run / "config.json").read_text())
    assert config["timesteps"] == 64 and config["trained_timesteps"] == 64
    assert config["hyperparameters"]["eval_freq"] == -1 and config["eval_seeds"] == []
    assert not (run / "evaluations.json").exists()          # no evaluation at all
    assert [p.name for p in (run / "checkpoints").iterdir()] == [f"{64:012d}"]   # only the final checkpoint
    assert (run / "best_model.zip").is_file()               # the final model stands in


def _warm_kernel_cache(scenario_file) -> None:
    """Compile (or load) the env's kernels in this process first, so the training subprocess finds them in the
    on-disk numba cache: on a fresh clone the first compilation is slow, and a signal arriving during it would
    test the compiler rather than the training loop."""
    import gymnasium as gym

    import auv_current_env  # noqa: F401

    env = gym.make("auv_current_env/R2D4-v0", scenario=str(scenario_file))
    env.reset(seed=0)
    env.step(env.action_space.sample())
    env.close()


def _spawn_training(tmp_path, scenario_file, algo, timesteps, checkpoint_freq):
    _warm_kernel_cache(scenario_file)
    run = tmp_path / "run"
    hp = hyperparams_file(tmp_path, algo)
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    # A shell starts background jobs with SIGINT ignored, and a child inherits that; restore the default so
    # the test sends Ctrl-C to the training loop whatever started pytest (CI runs it without a terminal).
    proc = subprocess.Popen([sys.executable, "-m", "agents.train",
                             *train_args(algo, scenario_file, hp, run, timesteps, "--save-freq",
                                         str(checkpoint_freq), "--eval-freq", "100000")],
                            cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    return run, proc


def _wait_for_checkpoint(run: Path, proc: subprocess.Popen, minimum: int, timeout: float = 240.0) -> Path:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        ckpt = latest_checkpoint(run)
        if ckpt is not None and int(ckpt.name) >= minimum:
            return ckpt
        if proc.poll() is not None:
            raise AssertionError(f"training ended early ({proc.returncode}): {proc.stderr.read()}")
        time.sleep(0.1)
    proc.kill()
    raise AssertionError("no checkpoint appeared in time")


def test_sigkill_leaves_a_loadable_last_checkpoint_that_resumes(tmp_path, scenario_file):
    run, proc = _spawn_training(tmp_path, scenario_file, "sac", 100_000, 40)
    try:
        _wait_for_checkpoint(run, proc, 80)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    ckpt = latest_checkpoint(run)
    assert {p.name for p in ckpt.iterdir()} == {"model.zip", "vecnormalize.pkl", "replay_buffer.pkl",
                                                "config.json", "state.json"}
    policy = ModelPolicy(ckpt)  # self-contained: config.json and vecnormalize.pkl beside the model
    assert policy.algo == "SAC" and policy.obs_rms is not None
    steps = int(ckpt.name)
    assert policy.model.num_timesteps == steps
    total = steps + 40
    assert main(["--resume", str(run), "--timesteps", str(total), "--no-progress"]) == 0
    from stable_baselines3 import SAC
    from stable_baselines3.common.save_util import load_from_pkl

    assert SAC.load(str(run / "final" / "final_model.zip"), device="cpu").num_timesteps == total
    # The replay buffer came back on resume: it holds the transitions from before the kill too, not only the
    # 40 after it. (One fewer than the steps: SB3 calls callbacks, so the checkpoint, before it stores the
    # step's transition.)
    assert load_from_pkl(str(latest_checkpoint(run) / "replay_buffer.pkl")).size() == total - 1


def test_sigint_saves_a_checkpoint_and_exits_130(tmp_path, scenario_file):
    run, proc = _spawn_training(tmp_path, scenario_file, "ppo", 100_000, 64)
    try:
        _wait_for_checkpoint(run, proc, 64)
    finally:
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=240)
    assert proc.returncode == 130, err
    assert "checkpoint saved" in err and "--resume" in err
    config = json.loads((run / "config.json").read_text())
    assert config["status"].startswith("interrupted at")
    steps = int(config["status"].split()[2])
    assert int(latest_checkpoint(run).name) == steps


# -- shipped models ----------------------------------------------------------------------------------------------
PRETRAINED_RUNS = sorted(p for p in PRETRAINED.glob("*") if (p / "config.json").exists()) \
    if PRETRAINED.is_dir() else []


@pytest.mark.cross_machine
@pytest.mark.parametrize("folder", PRETRAINED_RUNS, ids=[p.name for p in PRETRAINED_RUNS])
def test_pretrained_model_loads_and_reaches_the_goal(folder):
    config = json.loads((folder / "config.json").read_text())
    size = sum(f.stat().st_size for f in folder.rglob("*") if f.is_file())
    assert size < 5_000_000, f"{folder.name} ships {size / 1e6:.1f} MB"
    if not config["randomized_scenario"]:
        scenario = gym.make(GENERIC, scenario=config["scenario"]).unwrapped.scenario
        assert field_fingerprint(scenario) == config["scenario_fingerprint"], \
            f"{config['scenario']} changed since {folder.name} was trained: retrain and re-export it"
    policy = ModelPolicy(folder)
    ev = evaluate(config["scenario"], [policy], episodes=1, seed=config.get("test_seed", 2_000_000),
                  progress=False, with_reference=False)
    assert ev.summary()[0]["success_rate"] == 1.0


def test_checkpoint_writes_hold_signals_until_they_finish():
    # A Ctrl-C arriving while torch writes a checkpoint must wait until the write is done (it once broke
    # torch's zip writer mid-file and the run died with a RuntimeError instead of saving and exiting 130).
    import os

    from agents.train import _signals_deferred

    finished = False
    # pytest may run with SIGINT ignored (a background shell's job); give it Python's usual handler here.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt), _signals_deferred():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
            finished = True  # reached: the signal was held
    finally:
        signal.signal(signal.SIGINT, previous)
    assert finished
