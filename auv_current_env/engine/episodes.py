"""EpisodeBatch: n episodes on one engine, the step the single env (n = 1) and the vector env both run.

It holds what an episode adds to the physics -- each slot's scenario, time limit and land mask -- picks the
engine (compiled where the fields have a kernel and :func:`auv_current_env.compiled.kernels_enabled`, else
numpy), and computes each step's reward, termination, truncation and reason in one place:
:meth:`EpisodeBatch.step` is ``Engine.step`` (physics and observation), the land mask, ``Engine.outcome``
(:func:`auv_current_env.simulation.step_outcome`, compiled or on arrays) and the numerical-failure rule on
rewards beyond :data:`~auv_current_env.simulation.REWARD_LIMIT`.

Engine choice. A batch starts on the compiled engine and moves to the numpy engine, for good, when a slot gets
a field without a kernel (moving the other slots back would change their rounding mid-episode). With n = 1 every
load starts a new episode of the only slot, so the single env picks its engine afresh at every reset.
"""

from __future__ import annotations

import warnings

import numpy as np

from auv_current_env.compiled import kernels_enabled
from auv_current_env.config import EnvConfig
from auv_current_env.currents import (
    KERNEL_LINEAR,
    KERNEL_RANKINE,
    KERNEL_UNIFORM,
    KERNEL_VORTICAL,
    kernel_components,
)
from auv_current_env.engine.base import Engine, EngineSpec
from auv_current_env.engine.numpy_engine import NumpyEngine
from auv_current_env.layout import REASON_NUMERICAL, SIM_TIME
from auv_current_env.scenarios import Scenario
from auv_current_env.simulation import REWARD_LIMIT, leaving_penalty

__all__ = ["EpisodeBatch", "PATH_FIELD_KINDS", "check_path_integrator", "warn_numerical_failure"]

#: The field terms ``integrator="rk3-path"`` extrapolates: steady, analytic (finite everywhere, no land).
PATH_FIELD_KINDS = (KERNEL_UNIFORM, KERNEL_LINEAR, KERNEL_VORTICAL, KERNEL_RANKINE)


def check_path_integrator(scenario: Scenario) -> None:
    """Refuse a scenario that ``integrator="rk3-path"`` cannot fly as accurately as RK4 (a ``ValueError`` that
    says why): it samples the current every 0.2 s and extrapolates between the samples, which needs the
    compiled engine and a steady field of analytic terms (:data:`PATH_FIELD_KINDS`) without land, where no
    coast or tide can hide between two samples."""
    fix = "; use integrator='rk4' (the default) for it"
    if not kernels_enabled():
        raise ValueError("integrator='rk3-path' runs on the compiled engine only, and the compiled kernels are "
                         "off (AUV_CURRENT_ENV_NUMPY)" + fix)
    if scenario.land is not None:
        raise ValueError(f"integrator='rk3-path' does not fly scenarios with land ({scenario.name!r} has a land "
                         "mask): a coast between two current samples would go unseen" + fix)
    components = kernel_components(scenario.field)
    kinds = None if components is None else {comp.kind for comp in components}
    if kinds is None or not kinds <= set(PATH_FIELD_KINDS) or not getattr(scenario.field, "steady", False):
        raise ValueError(f"integrator='rk3-path' needs a steady field of uniform, linear and vortical terms; "
                         f"{type(scenario.field).__name__} of scenario {scenario.name!r} is not one (time-varying, "
                         "gridded with possible land, or without a compiled kernel)" + fix)


def warn_numerical_failure(who: str, stacklevel: int) -> None:
    """The ``RuntimeWarning`` of episodes that ended with reason ``"numerical_error"``; ``who`` names them (the
    env and what ended, e.g. ``"AUVCurrentVectorEnv: sub-env(s) [3]"``), ``stacklevel`` counts from the caller."""
    warnings.warn(f"{who} ended with reason 'numerical_error' (the integration gave a non-finite state, or a step "
                  f"reward beyond {REWARD_LIMIT:g}, in a finite current) and stopped at the last finite state",
                  RuntimeWarning, stacklevel=stacklevel + 1)


class EpisodeBatch:
    """``n`` episodes of one :class:`~auv_current_env.config.EnvConfig`, stepped together on one engine.

    Its engines are built from :meth:`EngineSpec.from_config` of ``config`` (:attr:`spec`); ``parallel`` is the
    compiled engine's all-cores switch.

    ``single=True`` (the single env's batch, ``n = 1``): :meth:`step` (without ``skip``) returns reward,
    terminated, truncated and reasons in arrays the batch owns, overwritten by the next step, so the caller must
    read them at once (the single env turns them into Python scalars); the observation array is new at every
    step either way.
    """

    def __init__(self, n: int, config: EnvConfig, parallel: bool | None = None, single: bool = False):
        if single and n != 1:
            raise ValueError(f"single=True is the single env's batch and needs n = 1, got n = {n}")
        self.n = n
        self.config = config
        self.spec = EngineSpec.from_config(config)
        self.parallel = parallel
        self.obs_size = self.spec.obs_low.shape[0]
        self.scenarios: list[Scenario | None] = [None] * n
        self.time_limit = np.ones(n)
        self.land: list = [None] * n
        self.has_land = np.zeros(n, dtype=bool)
        self.compiled_engine: Engine | None = None
        self.numpy_engine: NumpyEngine | None = None
        self.engine: Engine = self._numpy()
        self._numpy_for_good = False   # a batch (n > 1) that met a field without a kernel
        self._none = np.zeros(n, dtype=bool)
        self._no_land = np.zeros(n)
        self._any_land = False   # has_land.any(), kept as a Python bool: a numpy reduction per step costs more
        # The single env's step: its substeps and outcome buffers, made once (see step()).
        self._single = single
        self._substeps = np.zeros(n, dtype=np.int64)
        self._outputs = (np.empty(n), np.empty(n, dtype=bool), np.empty(n, dtype=bool), np.empty(n, dtype=np.int64))

    # -- the engines ----------------------------------------------------------------------------------------------
    def _numpy(self) -> NumpyEngine:
        if self.numpy_engine is None:
            self.numpy_engine = NumpyEngine(self.n, self.spec)
        return self.numpy_engine

    def _compiled(self, field) -> Engine | None:
        """The compiled engine, made at the first field with a kernel; None on the numpy path."""
        if self.compiled_engine is None:
            if not kernels_enabled() or kernel_components(field) is None:
                return None
            from auv_current_env.engine.compiled import CompiledEngine  # imports numba: only when it runs

            self.compiled_engine = CompiledEngine(self.n, self.spec, parallel=self.parallel)
        return self.compiled_engine

    @property
    def compiled(self) -> bool:
        """Whether the batch runs on the compiled engine."""
        return self.engine is self.compiled_engine

    @property
    def sim(self) -> np.ndarray:
        """The engine's simulation array ``(n, layout.SIM_SIZE)``, a view (columns: :mod:`auv_current_env.layout`)."""
        return self.engine.sim

    # -- episodes -------------------------------------------------------------------------------------------------
    def load(self, i: int, scenario: Scenario) -> None:
        """Slot ``i`` now runs ``scenario`` (call :meth:`start` next)."""
        config = self.config
        if config.integrator != "rk4":
            check_path_integrator(scenario)
        self.scenarios[i] = scenario
        self.land[i] = scenario.land
        self.has_land[i] = scenario.land is not None
        self._any_land = bool(self.has_land.any())
        tl = config.time_limit if config.time_limit is not None else scenario.time_limit
        self.time_limit[i] = tl
        args = (scenario.field, scenario.goal, scenario.bounds, tl)
        if self.n == 1 or not self._numpy_for_good:
            compiled = self._compiled(scenario.field)
            if compiled is not None and compiled.load(i, *args):
                self.engine = compiled
                return
            if self.n > 1:
                self._move_to_numpy()
        self.engine = self._numpy()
        self.engine.load(i, *args)

    def _move_to_numpy(self) -> None:
        """Every slot to the numpy engine, with its state (a field without a kernel appeared)."""
        numpy_engine = self._numpy()
        for j, s in enumerate(self.scenarios):
            if s is not None:
                numpy_engine.load(j, s.field, s.goal, s.bounds, self.time_limit[j])
        if self.compiled_engine is not None:
            numpy_engine.sim[:] = self.compiled_engine.sim
        self._numpy_for_good = True

    def start(self, i: int, state: np.ndarray) -> None:
        """Slot ``i``'s vehicle at ``state`` at time 0 (``Engine.start``)."""
        self.engine.start(i, state)

    def observe(self, mask: np.ndarray, obs: np.ndarray) -> None:
        """Observations of the slots in ``mask`` into ``obs`` (``Engine.observe``)."""
        self.engine.observe(mask, obs)

    # -- the step -------------------------------------------------------------------------------------------------
    def step(self, actions: np.ndarray, skip: np.ndarray | None = None):
        """One control step of every slot not in ``skip``: ``(obs, reward, terminated, truncated, reasons)``.

        ``actions`` float64 ``(n,)``, clipped to [-1, 1]. The last step of an episode may be shorter than a control
        period so truncation falls on the time limit; it stays a whole number of physics substeps. Slots in
        ``skip`` are not stepped (reward 0, neither flag, reason 0; their observations are left unwritten).
        ``reasons`` are ``layout.REASON_*`` codes.
        """
        cfg = self.config
        engine = self.engine
        if self._single and skip is None:
            # The single env's step, the same step in scalar arithmetic: each numpy call on a length-1 array has a
            # fixed overhead that, summed, rivals the kernel itself, and so does an allocation per output. Python's
            # min/max/round on floats give the array expressions' bits (IEEE subtraction and division, rounding
            # half to even); the outcome is the same kernel call, into the batch's own buffers.
            period = min(cfg.control_period, float(self.time_limit[0]) - float(engine.sim[0, SIM_TIME]))
            substeps = self._substeps
            substeps[0] = max(1, round(period / cfg.physics_dt))
            skip_mask, out = self._none, self._outputs
        else:
            t = engine.sim[:, SIM_TIME]
            period = np.minimum(cfg.control_period, self.time_limit - t)
            substeps = np.maximum(1, np.round(period / cfg.physics_dt)).astype(np.int64)
            skip_mask, out = (self._none if skip is None else skip), None
            if skip is not None:
                substeps[skip] = 0
        obs = np.empty((self.n, self.obs_size), dtype=np.float32)
        flags = engine.step(actions, substeps, obs)
        landed = self._landed(flags, skip_mask) if self._any_land else self._no_land
        reward, terminated, truncated, reasons = engine.outcome(landed, skip_mask, out)
        largest = abs(reward[0]) if self.n == 1 else np.max(np.abs(reward))
        if not largest <= REWARD_LIMIT:  # NaN too: a numerical failure
            bad = ~(np.abs(reward) <= REWARD_LIMIT)
            spec = self.spec
            reward[bad] = -leaving_penalty(self.time_limit[bad], spec.time_scale) * spec.reward_unit
            terminated[bad], truncated[bad], reasons[bad] = True, False, REASON_NUMERICAL
        return obs, reward, terminated, truncated, reasons

    def _landed(self, flags: np.ndarray, skip: np.ndarray) -> np.ndarray:
        """1.0 for the slots that stand on land after this step (fields with a land mask; not those that arrived,
        left the domain or were skipped), else 0.0."""
        landed = np.zeros(self.n)
        sim = self.engine.sim
        for i in np.flatnonzero((flags == 0) & ~skip & self.has_land):
            landed[i] = float(self.land[i](sim[i:i + 1, 0], sim[i:i + 1, 1])[0])
        return landed
