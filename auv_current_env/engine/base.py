"""The Engine protocol: what the envs ask of a back-end that steps n vehicles.

An engine holds ``n`` slots, each a vehicle with its own current field, goal, bounds and time limit, and one
simulation array ``sim`` of shape ``(n, layout.SIM_SIZE)`` (columns in :mod:`auv_current_env.layout`) that
it reads and writes in place; it is built from an :class:`EngineSpec` (``Engine(n, spec)``), the same for every
slot. Two engines implement it, the numpy one
(:class:`~auv_current_env.engine.numpy_engine.NumpyEngine`, any field) and the compiled one
(:class:`~auv_current_env.engine.compiled.CompiledEngine`, fields with a kernel); both give the same physics to
rounding, each the same bits for one vehicle as for a batch. The envs do not call an engine directly but through
:class:`~auv_current_env.engine.episodes.EpisodeBatch`, which picks the engine and adds what is not physics
(land masks, the numerical-failure rule on rewards).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from auv_current_env.autopilot import PIDGains
from auv_current_env.config import EnvConfig, reward_unit
from auv_current_env.layout import SIM_ELAPSED, SIM_INTEGRAL, SIM_REFERENCE, SIM_TIME
from auv_current_env.simulation import initial_autopilot_state, observation_bounds
from auv_current_env.vehicle import STATE_SIZE, R2D4Params

__all__ = ["Engine", "EngineSpec", "start_slot"]


@dataclass(frozen=True, eq=False)
class EngineSpec:
    """What an engine is built from, the same for all its slots: the control step, the vehicle, the observation
    and the reward of one :class:`~auv_current_env.config.EnvConfig` (:meth:`from_config`)."""

    action_mode: str         # EnvConfig.action_mode
    physics_dt: float        # s, integration substep and autopilot period
    goal_radius: float       # m
    params: R2D4Params
    gains: PIDGains
    obs_low: np.ndarray      # float64 observation bounds, observations are clipped to them (read-only)
    obs_high: np.ndarray
    patch_size: int          # k of the k x k current patch (0 = none)
    patch_spacing: float     # m between patch samples
    time_scale: float        # s, the reward's tau (EnvConfig.reward_time_scale)
    shaping: float           # weight of the potential-based shaping
    reward_unit: float       # config.reward_unit: 1, or kJ per unit of the time reward
    integrator: str = "rk4"  # EnvConfig.integrator (runge_kutta.INTEGRATORS)

    @classmethod
    def from_config(cls, config: EnvConfig) -> EngineSpec:
        """The spec of the envs of ``config``; the observation bounds are
        :func:`~auv_current_env.simulation.observation_bounds`' as float64."""
        low, high = (bound.astype(np.float64) for bound in observation_bounds(config.current_patch))
        low.flags.writeable = high.flags.writeable = False
        return cls(action_mode=config.action_mode, physics_dt=config.physics_dt, goal_radius=config.goal_radius,
                   params=config.vehicle, gains=config.autopilot, obs_low=low, obs_high=high,
                   patch_size=config.current_patch, patch_spacing=config.patch_spacing,
                   time_scale=config.reward_time_scale, shaping=config.shaping, reward_unit=reward_unit(config),
                   integrator=config.integrator)


def start_slot(sim: np.ndarray, i: int, state: np.ndarray) -> None:
    """:meth:`Engine.start` on a simulation array: row ``i`` at ``state`` at time 0, with the autopilot's initial
    state (:func:`~auv_current_env.simulation.initial_autopilot_state`)."""
    s = sim[i]
    s[:STATE_SIZE] = state
    s[SIM_INTEGRAL], s[SIM_REFERENCE] = initial_autopilot_state()
    s[SIM_TIME] = 0.0
    s[SIM_ELAPSED] = 0.0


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

    def outcome(self, landed: np.ndarray, skip: np.ndarray, out: tuple | None = None):
        """Reward, terminated, truncated and reason code (``layout.REASON_*``) of every slot after :meth:`step`,
        by :func:`auv_current_env.simulation.step_outcome` with the spec's reward constants and each slot's time
        limit; ``landed`` 0.0 / 1.0 (on a land mask), slots in
        ``skip`` get reward 0, neither flag, reason 0. Written into ``out`` (float64, bool, bool, int64 arrays
        of length ``n``) and returned if given, else returned in new arrays."""
        ...
