"""The compiled engine: fields with a kernel, every slot stepped by :mod:`auv_current_env.compiled.control`.

Importing this module imports numba and compiles (or loads from the cache) the kernels on first use; the envs
import it only when :func:`auv_current_env.compiled.kernels_enabled` says so.
"""

from __future__ import annotations

import numpy as np

from auv_current_env import simulation
from auv_current_env.compiled.control import (
    PARALLEL_THRESHOLD,
    QUAD_TUPLE,
    observe_batch,
    outcome_batch,
    pack_config,
    step_batch,
    step_batch_parallel,
    step_batch_wide,
    step_batch_wide_parallel,
)
from auv_current_env.compiled.fields import FieldTable
from auv_current_env.engine.base import EngineSpec, start_slot
from auv_current_env.layout import GEO_BOUNDS, GEO_GOAL, GEO_SIZE, GEO_TIME_LIMIT, SIM_SIZE

__all__ = ["CompiledEngine"]


class CompiledEngine:
    """The :class:`~auv_current_env.engine.base.Engine` of ``n`` vehicles on the compiled kernels, with the arrays
    they read and write.

    The single env runs one with ``n = 1`` and the vector env one with ``n = num_envs``; both call the same
    kernels, so their trajectories agree bit for bit. ``kernel`` is the control-step kernel it calls: serial,
    or over all cores (``parallel=True`` and at least :data:`~auv_current_env.compiled.control.PARALLEL_THRESHOLD`
    vehicles), for up to :data:`~auv_current_env.compiled.control.QUAD_TUPLE` cross-flow strips or more.
    """

    def __init__(self, n: int, spec: EngineSpec, *, parallel: bool | None = None):
        self.n = n
        self.spec = spec
        self.sim = np.zeros((n, SIM_SIZE))
        self.geo = np.zeros((n, GEO_SIZE))
        self.cfg = pack_config(spec.action_mode, spec.physics_dt, spec.goal_radius, spec.params, spec.gains,
                               spec.integrator)
        self.fields = FieldTable(n)
        if spec.patch_size:
            self.patch = np.ascontiguousarray(np.stack(simulation.patch_offsets(spec.patch_size, spec.patch_spacing)))
        else:
            self.patch = np.zeros((2, 0))
        self.obs_bounds = np.ascontiguousarray(np.stack([spec.obs_low, spec.obs_high]).astype(float))
        self.flags = np.zeros(n, dtype=np.int8)
        # One core unless asked: on a busy machine the parallel region waits for descheduled threads.
        parallel = bool(parallel) and n >= PARALLEL_THRESHOLD
        if spec.params.crossflow_nodes <= QUAD_TUPLE:
            self.kernel = step_batch_parallel if parallel else step_batch
        else:
            self.kernel = step_batch_wide_parallel if parallel else step_batch_wide
        self._gather()

    def _gather(self) -> None:
        # The arrays every kernel call reads, in the kernels' argument order, gathered once per load rather than
        # looked up at every step (the field table may replace its arrays when a field is set).
        f = self.fields
        self._arrays = (self.sim, self.geo, self.cfg, f.kinds, f.params, f.counts, f.blob, self.patch,
                        self.obs_bounds)

    def load(self, i: int, field, goal, bounds, time_limit: float) -> bool:
        """Vehicle ``i`` now crosses ``field`` to ``goal`` within ``bounds``; False if the field has no kernel."""
        if not self.fields.set(i, field):
            return False
        g = self.geo[i]
        g[GEO_GOAL], g[GEO_GOAL + 1] = goal[0], goal[1]
        g[GEO_BOUNDS:GEO_BOUNDS + 4] = bounds
        g[GEO_TIME_LIMIT] = time_limit
        self._gather()
        return True

    def start(self, i: int, state: np.ndarray) -> None:
        """Put vehicle ``i`` at ``state`` with a fresh autopilot at time 0."""
        start_slot(self.sim, i, state)

    def step(self, actions: np.ndarray, substeps: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """Advance every vehicle with ``substeps[i] > 0`` by one control step; observations into ``obs``."""
        self.kernel(actions, substeps, *self._arrays, obs, self.flags)
        return self.flags

    def outcome(self, landed, skip, out=None):
        """Reward, terminated, truncated and reason code of the last step (``simulation.step_outcome``), into
        ``out`` if given, else into new arrays."""
        if out is None:
            n = self.n
            out = (np.empty(n), np.empty(n, dtype=bool), np.empty(n, dtype=bool), np.empty(n, dtype=np.int64))
        reward, terminated, truncated, reasons = out
        spec = self.spec
        outcome_batch(self.flags, landed, skip, self.sim, self.geo, spec.time_scale, spec.shaping,
                      spec.params.design_speed, spec.reward_unit, reward, terminated, truncated, reasons)
        return out

    def observe(self, mask: np.ndarray, obs: np.ndarray) -> None:
        """Observations (and the current at the vehicle) of the vehicles in ``mask`` into ``obs``."""
        observe_batch(mask, *self._arrays, obs)
