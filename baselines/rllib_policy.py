"""An RLlib checkpoint flown as a :class:`baselines.policies.Policy`: ``rllib:PATH`` in ``auv-eval --policies``.

:class:`RLlibPolicy` loads the RL module of a checkpoint that :func:`agents.rllib.save_checkpoint` wrote (an
algorithm checkpoint with ``auv_current_env.json`` beside it naming the env options it was trained with) and flies
its deterministic action: the mean of its Gaussian, clipped to the action space, as RLlib's env runners do with
``normalize_actions`` on a [-1, 1] space. Loading a checkpoint unpickles code: load only checkpoints you trust.

Ray and torch are imported when a policy is made (the ``rllib`` extra, in a venv of its own: RLlib pins
``gymnasium==1.2.2``); training lives in :mod:`agents.rllib`, which imports the file names below from here.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["RLlibPolicy", "ENV_FILE", "MODULE_PREFIX", "MODULE_PATH"]

#: The prefix of Gymnasium's ``module:id`` form that makes each remote env runner import the package.
MODULE_PREFIX = "auv_current_env:"
#: Beside the checkpoint: the env id and options it was trained with.
ENV_FILE = "auv_current_env.json"
#: Where the RL module lies inside an algorithm checkpoint.
MODULE_PATH = ("learner_group", "learner", "rl_module", "default_policy")


class RLlibPolicy:
    """An RLlib checkpoint behind the :class:`baselines.policies.Policy` protocol (``rllib:PATH``).

    ``path``: the folder :func:`agents.rllib.save_checkpoint` wrote. ``env_overrides`` are the env options the
    checkpoint was trained with, except ``scenario`` (the evaluated scenario is the evaluator's).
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
        module_dir = folder.joinpath(*MODULE_PATH)
        if not module_dir.is_dir():
            raise ValueError(f"rllib:{path}: not an RLlib algorithm checkpoint (no {'/'.join(MODULE_PATH)} in it)")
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
