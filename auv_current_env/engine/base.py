"""The Engine protocol: what the envs ask of a back-end that steps n vehicles.

An engine holds ``n`` slots, each a vehicle with its own current field, goal, bounds and time limit, and one
simulation array ``sim`` of shape ``(n, layout.SIM_SIZE)`` (columns in :mod:`auv_current_env.layout`) that
it reads and writes in place. Two engines implement it, the numpy one
(:class:`~auv_current_env.engine.numpy_engine.NumpyEngine`, any field) and the compiled one
(:class:`~auv_current_env.engine.compiled.CompiledEngine`, fields with a kernel); both give the same physics to
rounding, each the same bits for one vehicle as for a batch. The envs do not call an engine directly but through
:class:`~auv_current_env.engine.episodes.EpisodeBatch`, which picks the engine and adds what is not physics
(land masks, the numerical-failure rule on rewards).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["Engine"]


@runtime_checkable
class Engine(Protocol):
    """A back-end that steps ``n`` vehicles one control period at a time."""

    n: int
    sim: np.ndarray   # (n, layout.SIM_SIZE), float64, updated in place

    def load(self, i: int, field, goal, bounds, time_limit: float) -> bool:
        """Slot ``i`` now crosses ``field`` to ``goal`` within ``bounds`` (``(xmin, xmax, ymin, ymax)``) in at most
        ``time_limit`` seconds; False (and nothing changed) if this engine cannot run ``field``."""
        ...

    def start(self, i: int, state: np.ndarray) -> None:
        """Put slot ``i``'s vehicle at ``state`` (``[x, y, psi, u_r, v_r, r, delta]``) at time 0 with a fresh
        autopilot."""
        ...

    def step(self, actions: np.ndarray, substeps: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """Hold ``actions[i]`` (normalised, in [-1, 1]) for ``substeps[i]`` physics substeps, every slot with
        ``substeps[i] > 0``; their observations (float32) into ``obs``. Returns the ``layout.FLAG_*`` of each slot
        (0 for slots not stepped), an array the engine owns."""
        ...

    def observe(self, mask: np.ndarray, obs: np.ndarray) -> None:
        """Observations (and the current at the vehicle, the goal distance in ``sim``) of the slots in ``mask``."""
        ...

    def outcome(self, landed: np.ndarray, skip: np.ndarray, time_limit: np.ndarray, time_scale: float,
                shaping: float, design_speed: float, unit: float, out: tuple | None = None):
        """Reward, terminated, truncated and reason code (``layout.REASON_*``) of every slot after :meth:`step`,
        by :func:`auv_current_env.simulation.step_outcome`; ``landed`` 0.0 / 1.0 (on a land mask), slots in
        ``skip`` get reward 0, neither flag, reason 0. Written into ``out`` (float64, bool, bool, int64 arrays
        of length ``n``) and returned if given, else returned in new arrays."""
        ...
