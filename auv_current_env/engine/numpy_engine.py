"""The numpy engine: any current field, every slot advanced by :func:`auv_current_env.simulation.advance`.

The slots that share a field and a substep count are advanced as one batch. The goal distances stored in
``sim`` are Python's ``math.hypot`` of each vehicle, as the compiled engine's, so one vehicle and a batch give
the same bits here too.
"""

from __future__ import annotations

import math

import numpy as np

from auv_current_env.engine.base import EngineSpec, start_slot
from auv_current_env.layout import (
    FLAG_FAILED,
    FLAG_LAND,
    FLAG_LEFT,
    SIM_CURRENT,
    SIM_DIST_AFTER,
    SIM_DIST_BEFORE,
    SIM_ELAPSED,
    SIM_INTEGRAL,
    SIM_REFERENCE,
    SIM_SIZE,
    SIM_TIME,
)
from auv_current_env.simulation import (
    action_to_command,
    advance,
    current_at,
    observe,
    step_outcome,
)
from auv_current_env.vehicle import STATE_SIZE

__all__ = ["NumpyEngine"]


class NumpyEngine:
    """The :class:`~auv_current_env.engine.base.Engine` of ``n`` vehicles on the numpy path."""

    def __init__(self, n: int, spec: EngineSpec):
        self.n = n
        self.spec = spec
        self.sim = np.zeros((n, SIM_SIZE))
        self.fields: list = [None] * n
        self.goal = np.zeros((n, 2))
        self.bounds = np.zeros((n, 4))
        self.time_limit = np.ones(n)
        self.flags = np.zeros(n, dtype=np.int8)
        self.constants = spec.params.constants()

    def load(self, i: int, field, goal, bounds, time_limit: float) -> bool:
        if self.spec.integrator != "rk4":   # EpisodeBatch refuses such fields first (check_path_integrator)
            raise ValueError(f"the numpy engine integrates with RK4 only, got integrator={self.spec.integrator!r}")
        self.fields[i], self.goal[i], self.bounds[i], self.time_limit[i] = field, goal, bounds, time_limit
        return True

    def start(self, i: int, state: np.ndarray) -> None:
        start_slot(self.sim, i, state)

    def _groups(self, mask) -> list[np.ndarray]:
        groups: dict[int, list[int]] = {}
        for i in np.flatnonzero(mask):
            groups.setdefault(id(self.fields[i]), []).append(int(i))
        return [np.array(g) for g in groups.values()]

    def _distances(self, idx: np.ndarray, state: np.ndarray) -> list[float]:
        goal = self.goal
        return [math.hypot(state[k, 0] - goal[i, 0], state[k, 1] - goal[i, 1]) for k, i in enumerate(idx)]

    def _observe(self, mask, obs) -> np.ndarray:
        """:meth:`observe`; returns where the current at the vehicle was finite."""
        spec = self.spec
        p = spec.params
        water = np.ones(self.n, dtype=bool)
        for idx in self._groups(mask):
            field = self.fields[idx[0]]
            state, t = self.sim[idx, :STATE_SIZE], self.sim[idx, SIM_TIME]
            o = observe(state, t, self.goal[idx], field, self.bounds[idx], self.time_limit[idx], p.design_speed,
                        p.max_deflection, spec.patch_size, spec.patch_spacing)
            obs[idx] = np.clip(o, spec.obs_low, spec.obs_high).astype(np.float32)
            uc, vc, water[idx] = current_at(field, state[:, 0], state[:, 1], t)
            self.sim[idx, SIM_CURRENT], self.sim[idx, SIM_CURRENT + 1] = uc, vc
            self.sim[idx, SIM_DIST_AFTER] = self._distances(idx, state)
        return water

    def observe(self, mask: np.ndarray, obs: np.ndarray) -> None:
        self._observe(mask, obs)

    def step(self, actions: np.ndarray, substeps: np.ndarray, obs: np.ndarray) -> np.ndarray:
        spec = self.spec
        dt, mode = spec.physics_dt, spec.action_mode
        self.flags[:] = 0
        active = substeps > 0
        for idx in self._groups(active):
            for n_sub in np.unique(substeps[idx]):
                sub = idx[substeps[idx] == n_sub]
                s = self.sim[sub]
                state, t = s[:, :STATE_SIZE], s[:, SIM_TIME]
                goal = self.goal[sub]
                command = action_to_command(actions[sub], mode, state, goal, spec.params.max_deflection)
                self.sim[sub, SIM_DIST_BEFORE] = self._distances(sub, state)
                r = advance(state, s[:, SIM_INTEGRAL], s[:, SIM_REFERENCE], command, mode, self.fields[sub[0]],
                            t, int(n_sub) * dt, dt, self.constants, spec.gains, goal, spec.goal_radius,
                            self.bounds[sub])
                self.sim[sub, :STATE_SIZE] = r.state
                self.sim[sub, SIM_INTEGRAL], self.sim[sub, SIM_REFERENCE] = r.integral, r.reference
                self.sim[sub, SIM_TIME] = t + r.elapsed
                self.sim[sub, SIM_ELAPSED] = r.elapsed
                self.flags[sub] = (r.arrived.astype(np.int8) | (FLAG_LEFT * r.left_domain.astype(np.int8))
                                   | (FLAG_LAND * r.grounded.astype(np.int8))
                                   | (FLAG_FAILED * r.failed.astype(np.int8)))
        water = self._observe(active, obs)
        self.flags[active & ~water & (self.flags == 0)] = FLAG_LAND  # a non-finite current at the vehicle is land
        return self.flags

    def outcome(self, landed, skip, out=None):
        sim, spec = self.sim, self.spec
        reward, terminated, truncated, reasons = step_outcome(
            self.flags, landed, sim[:, SIM_TIME], self.time_limit, sim[:, SIM_ELAPSED], sim[:, SIM_DIST_BEFORE],
            sim[:, SIM_DIST_AFTER], spec.time_scale, spec.shaping, spec.params.design_speed, spec.reward_unit)
        terminated, truncated, reasons = terminated != 0.0, truncated != 0.0, reasons.astype(np.int64)
        reward = np.asarray(reward, dtype=float)
        if skip.any():
            reward[skip] = 0.0
            terminated[skip] = False
            truncated[skip] = False
            reasons[skip] = 0
        if out is None:
            return reward, terminated, truncated, reasons
        for buffer, value in zip(out, (reward, terminated, truncated, reasons), strict=True):
            buffer[:] = value
        return out
