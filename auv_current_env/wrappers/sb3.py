"""A stable-baselines3 ``VecEnv`` over :class:`~auv_current_env.vector.AUVCurrentVectorEnv` (the ``rl`` extra).

SB3 trains on its own ``VecEnv`` interface, whose autoreset is same-step: a sub-env that ends is reset at
once, its last observation handed over in ``info["terminal_observation"]`` and a truncation flagged in
``info["TimeLimit.truncated"]`` (so PPO bootstraps it). ::

    from stable_baselines3 import PPO
    from auv_current_env.wrappers.sb3 import SB3VecEnv

    venv = SB3VecEnv.make("auv_current_env/R2D4-VortexPair3-v0", num_envs=64)
    PPO("MlpPolicy", venv).learn(100_000)
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from auv_current_env.layout import REASON_GOAL, reason_name
from auv_current_env.vector import AUVCurrentVectorEnv

__all__ = ["SB3VecEnv"]


class SB3VecEnv(VecEnv):
    """stable-baselines3 view of an :class:`~auv_current_env.vector.AUVCurrentVectorEnv`.

    ``infos`` holds, for the sub-envs that ended in the step, ``terminal_observation``,
    ``TimeLimit.truncated``, ``is_success`` and ``reason`` (a ``str``: ``"goal"``, ``"left_domain"``,
    ``"land"``, ``"numerical_error"`` or ``"time_limit"``); the others get empty dicts (building the single env's
    full info for every sub-env at every step would cost more than the physics). Observations and rewards follow
    the envs' rule for non-finite numbers (:mod:`auv_current_env.simulation`): never non-finite, rewards within
    ``simulation.REWARD_LIMIT`` so their float32 cast is finite too; actions are checked as the vector env's.
    Built on the vector env's public API: :meth:`~auv_current_env.vector.AUVCurrentVectorEnv.step_and_reset` and
    ``reset``.
    """

    def __init__(self, venv: AUVCurrentVectorEnv):
        self.venv = venv
        self._pending: np.ndarray | None = None
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)

    @classmethod
    def make(cls, env_id: str, num_envs: int, **kwargs) -> SB3VecEnv:
        """``gymnasium.make_vec(env_id, num_envs, vectorization_mode="vector_entry_point", **kwargs)`` for SB3."""
        return cls(gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs))

    def reset(self) -> np.ndarray:
        seeds = list(self._seeds) if any(s is not None for s in self._seeds) else None
        options = self._options[0] if self._options and self._options[0] else None
        obs, _ = self.venv.reset(seed=seeds, options=options)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._pending = actions

    def step_wait(self):
        obs, reward, terminated, truncated, reasons, final_obs = self.venv.step_and_reset(self._pending)
        done = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for i, last in final_obs.items():
            infos[i] = {"terminal_observation": last, "TimeLimit.truncated": bool(truncated[i]),
                        "is_success": bool(reasons[i] == REASON_GOAL), "reason": reason_name(reasons[i])}
        return obs, reward.astype(np.float32), done, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self.venv, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        raise NotImplementedError("AUVCurrentVectorEnv holds no per-sub-env objects to call methods on")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]
