"""Moved: the stable-baselines3 ``VecEnv`` adapter lives in :mod:`auv_current_env.wrappers.sb3`."""

from auv_current_env.wrappers.sb3 import SB3VecEnv

__all__ = ["SB3VecEnv"]
