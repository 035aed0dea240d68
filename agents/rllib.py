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

:class:`RLlibPolicy` (``rllib:PATH`` in ``auv-eval --policies``) loads the RL module of a checkpoint that
:func:`save_checkpoint` wrote (an algorithm checkpoint with ``auv_current_env.json`` beside it naming the env
options it was trained with) and flies its deterministic action: the mean of its Gaussian, clipped to the
action space, as RLlib's env runners do with ``normalize_actions`` on a [-1, 1] space. Loading a checkpoint
unpickles code: load only checkpoints you trust.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["build_config", "env_spec", "save_checkpoint", "RLlibPolicy", "ENV_FILE", "MODULE_PREFIX"]

MODULE_PREFIX = "auv_current_env:"
ENV_FILE = "auv_current_env.json"      # beside the checkpoint: the env id and options it was trained with
_MODULE_PATH = ("learner_group", "learner", "rl_module", "default_policy")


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
    from agents.setup import HYPERPARAMS_DIR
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
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    if not (isinstance(lr, (int, float)) and lr > 0):
        raise ValueError(f"lr must be a positive number, got {lr!r}")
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
    """``algo.save_to_path(path)`` plus ``auv_current_env.json`` (the env id and options) for :class:`RLlibPolicy`."""
    from auv_current_env.io import atomic_write_text

    path = Path(path).resolve()
    algo.save_to_path(str(path))
    env = str(algo.config.env)
    atomic_write_text(path / ENV_FILE, json.dumps(
        {"env_id": env[len(MODULE_PREFIX):] if env.startswith(MODULE_PREFIX) else env,
         "env_kwargs": dict(algo.config.env_config)}, indent=2, default=str) + "\n")
    return path


class RLlibPolicy:
    """An RLlib checkpoint behind the :class:`baselines.policies.Policy` protocol (``rllib:PATH``).

    ``path``: the folder :func:`save_checkpoint` wrote. ``env_overrides`` are the env options the checkpoint was
    trained with, except ``scenario`` (the evaluated scenario is the evaluator's).
    """

    env_overrides: dict[str, Any]

    def __init__(self, path: str | os.PathLike, deterministic: bool = True) -> None:
        try:
            from ray.rllib.core.rl_module.rl_module import RLModule
        except ImportError as exc:
            raise ValueError(f"rllib:{path}: RLlib is not installed (pip install -e '.[rllib]', in a venv of its "
                             f"own: RLlib pins gymnasium==1.2.2)") from exc
        import torch

        folder = Path(path)
        module_dir = folder.joinpath(*_MODULE_PATH)
        if not module_dir.is_dir():
            raise ValueError(f"rllib:{path}: not an RLlib algorithm checkpoint (no {'/'.join(_MODULE_PATH)} in it)")
        env_file = folder / ENV_FILE
        if not env_file.is_file():
            raise ValueError(f"rllib:{path}: no {ENV_FILE} beside the checkpoint naming the env options it was "
                             f"trained with (agents.rllib.save_checkpoint writes it); flying it with the env's "
                             f"defaults would be silently wrong")
        from auv_current_env.io import read_json

        meta = read_json(env_file, "the checkpoint's env file")
        if not isinstance(meta.get("env_kwargs"), dict):
            raise ValueError(f"{env_file}: env_kwargs must be a JSON object of env options")
        self.env_overrides = {k: v for k, v in meta["env_kwargs"].items() if k != "scenario"}
        self.module = RLModule.from_checkpoint(str(module_dir))
        self.module.eval()
        self._dist = self.module.get_inference_action_dist_cls()
        self._torch = torch
        self.deterministic = bool(deterministic)
        self.name = f"rllib:{folder.resolve().name}"

    def reset_options(self, scenario, params) -> dict[str, Any]:
        return {}

    def reset(self, env) -> None:
        pass

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        torch = self._torch
        with torch.no_grad():
            out = self.module.forward_inference({"obs": torch.as_tensor(np.asarray(obs, np.float32)[None])})
            dist = self._dist.from_logits(out["action_dist_inputs"])
            action = (dist.to_deterministic() if self.deterministic else dist).sample()
        return np.clip(action.numpy().reshape(1), -1.0, 1.0).astype(np.float32)
