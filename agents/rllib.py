"""RLlib as a training backend: PPO on the package's native vector env, and RLlib checkpoints flown by ``auv-eval``.

For users who scale sampling rather than trials (``agents.sweep`` scales trials). The ``rllib`` extra; RLlib pins
``gymnasium==1.2.2``, so it lives in a venv of its own (``.ci/run`` tests it there)::

    import ray
    from agents.rllib import build_config, save_checkpoint

    ray.init()
    algo = build_config("vortex-pair-3", num_env_runners=4, num_envs_per_env_runner=64).build_algo()
    for _ in range(100):
        result = algo.train()
    save_checkpoint(algo, "runs/vp3-rllib")

    auv-eval evaluate --scenario vortex-pair-3 --policies pn,optimal,rllib:runs/vp3-rllib

:func:`build_config` makes RLlib's PPO config (new API stack) for an env id, scenario name or YAML file
(:func:`auv_current_env.ids.resolve_env`): the env is named in Gymnasium's ``module:id`` form,
``auv_current_env:auv_current_env/R2D4-...-v0``, so each remote env runner imports the package (and registers its
ids) before making it -- a plain id fails there with ``NamespaceNotFound``; and every env runner steps
``num_envs_per_env_runner`` vehicles in one native batched env (``gym_env_vectorize_mode="vector_entry_point"``,
:class:`auv_current_env.vector.AUVCurrentVectorEnv`), not in that many Python envs. The env options of the
hyperparameter files' entry (``agents/hyperparams/ppo.yml``: the action mode and control period) are the default
``env_kwargs``.

:class:`~baselines.rllib_policy.RLlibPolicy` (``rllib:PATH`` in ``auv-eval --policies``) loads
the RL module of a checkpoint that :func:`save_checkpoint` wrote (an algorithm checkpoint with
``auv_current_env.json`` beside it naming the env options it was trained with) and flies its deterministic
action; it lives in :mod:`baselines.rllib_policy`, beside the other policies, so that the evaluator does not
import the training side. Loading a checkpoint unpickles code: load only checkpoints you trust.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from auv_current_env import checks
from baselines.rllib_policy import ENV_FILE, MODULE_PREFIX

__all__ = ["build_config", "env_spec", "save_checkpoint"]


def env_spec(env: str, env_kwargs: Mapping[str, Any] | None = None) -> tuple[str, dict[str, Any]]:
    """``(module-form id, env_config)`` for ``env`` (an id, a scenario name or a YAML file): the id RLlib's env
    runners make and the keyword arguments they pass (``env_kwargs`` over the id's own; a scenario name or file
    is the generic id's ``scenario``)."""
    from auv_current_env.ids import resolve_env

    env_id, kwargs = resolve_env(env)
    scenario = kwargs.get("scenario")
    if isinstance(scenario, str) and os.path.isfile(scenario):
        kwargs["scenario"] = str(Path(scenario).resolve())      # env runners have their own working folders
    return MODULE_PREFIX + env_id, {**kwargs, **dict(env_kwargs or {})}


def _default_env_kwargs(env: str) -> dict[str, Any]:
    """The env options of ``agents/hyperparams/ppo.yml``'s entry for the env (the zoo's entry-or-default rule)."""
    from agents.config import load_hyperparams, select_entry
    from agents.run_setup import HYPERPARAMS_DIR
    from auv_current_env.ids import resolve_env

    env_id, _ = resolve_env(env)
    _, entry = select_entry(load_hyperparams(HYPERPARAMS_DIR / "ppo.yml"), env_id)
    return dict(entry.get("env_kwargs") or {})


def build_config(env: str, *, env_kwargs: Mapping[str, Any] | None = None, num_env_runners: int = 1,
                 num_envs_per_env_runner: int = 8, rollout_fragment_length: int | str = "auto",
                 train_batch_size: int = 4000, minibatch_size: int = 128, num_epochs: int = 10,
                 lr: float = 3e-4, gamma: float = 0.99, hidden: Sequence[int] = (64, 64), seed: int | None = 0):
    """RLlib's ``PPOConfig`` for ``env`` with the native vector env in every env runner (see the module
    docstring). ``env_kwargs``: env options (default: the PPO hyperparameter file's for this env); the other
    arguments are RLlib's (``num_env_runners=0`` samples in the driver)."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    for name, value, low in (("num_env_runners", num_env_runners, 0),
                             ("num_envs_per_env_runner", num_envs_per_env_runner, 1),
                             ("train_batch_size", train_batch_size, 1), ("minibatch_size", minibatch_size, 1),
                             ("num_epochs", num_epochs, 1)):
        checks.integer(name, value, at_least=low)
    checks.positive("lr", lr)
    options = _default_env_kwargs(env) if env_kwargs is None else dict(env_kwargs)
    env_id, env_config = env_spec(env, options)
    return (
        PPOConfig()
        .environment(env_id, env_config=env_config)
        .env_runners(num_env_runners=num_env_runners, num_envs_per_env_runner=num_envs_per_env_runner,
                     gym_env_vectorize_mode="vector_entry_point", rollout_fragment_length=rollout_fragment_length)
        .training(train_batch_size=train_batch_size, minibatch_size=minibatch_size, num_epochs=num_epochs,
                  lr=lr, gamma=gamma)
        .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=list(hidden), fcnet_activation="tanh"))
        .debugging(seed=seed)
    )


def save_checkpoint(algo, path: str | os.PathLike) -> Path:
    """``algo.save_to_path(path)`` plus ``auv_current_env.json`` (the env id and options) for
    :class:`~baselines.rllib_policy.RLlibPolicy`."""
    from auv_current_env.io import atomic_write_text

    path = Path(path).resolve()
    algo.save_to_path(str(path))
    env = str(algo.config.env)
    atomic_write_text(path / ENV_FILE, json.dumps(
        {"env_id": env[len(MODULE_PREFIX):] if env.startswith(MODULE_PREFIX) else env,
         "env_kwargs": dict(algo.config.env_config)}, indent=2, default=str) + "\n")
    return path
