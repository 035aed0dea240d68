"""The engines that step the vehicles, and the episode batch both envs run on them.

* :class:`Engine` (:mod:`~auv_current_env.engine.base`) -- the protocol: load a scenario into slot i, start a
  vehicle, step actions for one control period, observe, outcome; :class:`EngineSpec`, what an engine is built
  from;
* :class:`NumpyEngine` -- any current field, on :func:`auv_current_env.simulation.advance`;
* :class:`~auv_current_env.engine.compiled.CompiledEngine` -- fields with a kernel, on
  :mod:`auv_current_env.compiled` (importing it imports numba, so it is not imported here);
* :class:`EpisodeBatch` -- n episodes on one engine: the single env is an n = 1 batch, the vector env an
  n = num_envs one, and both step through :meth:`EpisodeBatch.step`.
"""

from auv_current_env.engine.base import Engine, EngineSpec
from auv_current_env.engine.episodes import EpisodeBatch, warn_numerical_failure
from auv_current_env.engine.numpy_engine import NumpyEngine

__all__ = ["Engine", "EngineSpec", "EpisodeBatch", "NumpyEngine", "warn_numerical_failure"]
