"""Adapters of the envs to other libraries' interfaces, built on the envs' public API only (the envs never import
them). :mod:`~auv_current_env.wrappers.sb3`: the stable-baselines3 ``VecEnv`` (the ``rl`` extra)."""
