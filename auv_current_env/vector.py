"""AUVCurrentVectorEnv: ``num_envs`` R2D4 environments stepped together, on the single env's physics.

Registered as the ``vector_entry_point`` of every env id, so::

    import gymnasium as gym
    import auv_current_env  # noqa: F401
    envs = gym.make_vec("auv_current_env/R2D4-VortexPair3-v0", num_envs=1024,
                        vectorization_mode="vector_entry_point")

It is :class:`~auv_current_env.env.AUVCurrentEnv` ``num_envs`` times, as ``gymnasium.vector.SyncVectorEnv``
would run it, only without the Python loop: the same config, the same compiled control step
(:mod:`auv_current_env._kernels`, which runs :func:`auv_current_env.vehicle.rhs`), the same reward function
and the same random draws (sub-env ``i`` owns its generator, seeded ``seed + i``; ``random-eddies`` draws each
sub-env's own field at its reset, kept in a padded per-env table of the field's terms). Same seeds and actions
give the single env's trajectories bit for bit (``tests/test_vector.py``).

Autoreset (``autoreset_mode``, also in ``metadata["autoreset_mode"]``) is Gymnasium's default, ``NEXT_STEP``:
the step after a sub-env ends resets it (reward 0, not terminated or truncated) instead of stepping it. With
``autoreset_mode=AutoresetMode.SAME_STEP`` (or its value ``"SameStep"``) a sub-env that ends is reset in the
same step, as ``SyncVectorEnv`` does it: the returned observation and info are the new episode's first ones,
and ``infos["final_obs"]`` (an object array, None for the others) and ``infos["final_info"]`` (the ending
step's info, each key with its ``_key`` mask) hold the ending step's, masked by ``infos["_final_obs"]`` and
``infos["_final_info"]``. ``infos`` is a dict of arrays, each key with its ``_key`` mask, as ``SyncVectorEnv``
returns them; ``infos["reason"]`` is an object array of ``str`` (``""`` while running).
:meth:`AUVCurrentVectorEnv.to_sb3` wraps the env as a stable-baselines3 ``VecEnv`` (:mod:`auv_current_env.sb3`:
same-step autoreset with ``terminal_observation``, as SB3 expects).

Fields without a compiled kernel (:class:`~auv_current_env.currents.FunctionField`, user objects) run on
the batched numpy path (:func:`auv_current_env.simulation.advance` over the envs that share a field).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from auv_current_env.env import (
    AUVCurrentEnv,
    EnvConfig,
    check_reset_options,
    check_seed,
    initial_condition,
    kernels_enabled,
    real_array,
    reject_unknown_options,
)
from auv_current_env.layout import (
    REASON_NAMES,
    SIM_CURRENT,
    SIM_DIST_AFTER,
    SIM_DIST_BEFORE,
    SIM_ELAPSED,
    SIM_SIZE,
    SIM_TIME,
)
from auv_current_env.simulation import (
    FLAG_FAILED,
    FLAG_LAND,
    REASON_NUMERICAL,
    REWARD_LIMIT,
    advance,
    current_at,
    initial_autopilot_state,
    observe,
    step_outcome,
)

__all__ = ["AUVCurrentVectorEnv"]

# Reason names by code (layout.REASON_*); "" while running, so the column holds one type (str) throughout.
_REASONS = np.array(REASON_NAMES, dtype=object)
_AUTORESET_MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)
_INFO_KEYS = ("elapsed_time", "energy_kj", "distance_to_goal", "deflection", "current", "position", "heading",
              "is_success", "reason")


class _NumpyBatch:
    """The numpy path for a batch: the same arrays as the compiled engine, advanced by ``simulation.advance``."""

    def __init__(self, n: int, env: AUVCurrentEnv):
        cfg = env.config
        self.env = env
        self.sim = np.zeros((n, SIM_SIZE))
        self.fields: list = [None] * n
        self.goal = np.zeros((n, 2))
        self.bounds = np.zeros((n, 4))
        self.time_limit = np.ones(n)
        self.integral = np.zeros(n)
        self.reference = np.full(n, np.nan)
        self.flags = np.zeros(n, dtype=np.int8)
        self.mode = cfg.action_mode

    def load(self, i, field, goal, bounds, time_limit) -> bool:
        self.fields[i], self.goal[i], self.bounds[i], self.time_limit[i] = field, goal, bounds, time_limit
        return True

    def start(self, i, state) -> None:
        self.sim[i, :7] = state
        self.sim[i, SIM_TIME] = 0.0
        self.integral[i], self.reference[i] = initial_autopilot_state()

    def _groups(self, mask):
        groups: dict[int, list[int]] = {}
        for i in np.flatnonzero(mask):
            groups.setdefault(id(self.fields[i]), []).append(int(i))
        return [np.array(g) for g in groups.values()]

    def observe(self, mask, obs) -> np.ndarray:
        """Observations of the sub-envs in ``mask``; returns where the current at the vehicle was finite."""
        env = self.env
        cfg, p = env.config, env.params
        water = np.ones(self.sim.shape[0], dtype=bool)
        for idx in self._groups(mask):
            field = self.fields[idx[0]]
            state, t = self.sim[idx, :7], self.sim[idx, SIM_TIME]
            o = observe(state, t, self.goal[idx], field, self.bounds[idx], self.time_limit[idx], p.design_speed,
                        p.max_deflection, cfg.current_patch, cfg.patch_spacing)
            obs[idx] = np.clip(o, env._obs_low, env._obs_high).astype(np.float32)
            uc, vc, water[idx] = current_at(field, state[:, 0], state[:, 1], t)
            self.sim[idx, SIM_CURRENT], self.sim[idx, SIM_CURRENT + 1] = uc, vc
            self.sim[idx, SIM_DIST_AFTER] = np.hypot(state[:, 0] - self.goal[idx, 0], state[:, 1] - self.goal[idx, 1])
        return water

    def step(self, actions, substeps, obs):
        from auv_current_env.simulation import action_to_command

        env = self.env
        cfg = env.config
        self.flags[:] = 0
        active = substeps > 0
        for idx in self._groups(active):
            for n_sub in np.unique(substeps[idx]):
                sub = idx[substeps[idx] == n_sub]
                state, t = self.sim[sub, :7], self.sim[sub, SIM_TIME]
                goal = self.goal[sub]
                command = action_to_command(actions[sub], self.mode, state, goal, env.params.max_deflection)
                self.sim[sub, SIM_DIST_BEFORE] = np.hypot(state[:, 0] - goal[:, 0], state[:, 1] - goal[:, 1])
                r = advance(state, self.integral[sub], self.reference[sub], command, self.mode, self.fields[sub[0]], t,
                            int(n_sub) * cfg.physics_dt, cfg.physics_dt, env._constants, env.gains, goal,
                            cfg.goal_radius, self.bounds[sub])
                self.sim[sub, :7] = r.state
                self.integral[sub], self.reference[sub] = r.integral, r.reference
                self.sim[sub, SIM_TIME] = t + r.elapsed
                self.sim[sub, SIM_ELAPSED] = r.elapsed
                self.flags[sub] = (r.arrived.astype(np.int8) | (2 * r.left_domain.astype(np.int8))
                                   | (FLAG_LAND * r.grounded.astype(np.int8))
                                   | (FLAG_FAILED * r.failed.astype(np.int8)))
        water = self.observe(active, obs)
        self.flags[active & ~water & (self.flags == 0)] = FLAG_LAND  # a non-finite current at the vehicle is land
        return self.flags


class AUVCurrentVectorEnv(VectorEnv):
    """``num_envs`` copies of :class:`~auv_current_env.env.AUVCurrentEnv` stepped as one batch.

    Arguments: ``num_envs`` and every field of :class:`~auv_current_env.env.EnvConfig` (or ``config=``), as
    for the single env; ``autoreset_mode``, ``AutoresetMode.NEXT_STEP`` (default) or ``SAME_STEP`` (a
    :class:`gymnasium.vector.AutoresetMode` or its value, as ``SyncVectorEnv`` takes it; see the module
    docstring); ``parallel=True`` runs the compiled step on all cores (numba ``prange``; the results are the
    same bits either way). The default is one core: on a machine busy with other work (training, tests) the
    parallel region waits for descheduled threads and was several times slower in our runs
    (docs/benchmarks.md); on an idle multi-core machine ``parallel=True`` is the faster choice for large
    batches. Rendering is not supported (``render_mode`` must be None).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, config: EnvConfig | None = None, *, parallel: bool | None = None,
                 autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP, **kwargs):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        mode = next((m for m in _AUTORESET_MODES if autoreset_mode in (m, m.value)), None)
        if mode is None:
            raise ValueError(f"autoreset_mode must be gymnasium.vector.AutoresetMode.NEXT_STEP or SAME_STEP (or "
                             f"their values {[m.value for m in _AUTORESET_MODES]}), got {autoreset_mode!r}")
        reject_unknown_options(kwargs, "AUVCurrentVectorEnv.__init__()")
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self._same_step = mode is AutoresetMode.SAME_STEP
        template = AUVCurrentEnv(config, **kwargs)
        self.config = template.config
        if self.config.render_mode is not None:
            raise ValueError("AUVCurrentVectorEnv does not render; use render_mode=None (or a single env to watch)")
        self._template = template
        self.num_envs = int(num_envs)
        self.single_observation_space = template.observation_space
        self.single_action_space = template.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        self.params, self.gains = template.params, template.gains
        self._factory = template._factory
        self.scenarios = [template.scenario] * self.num_envs
        # Land masks (ocean fields) per sub-env, looked up once per episode rather than per step.
        self._land_fns = [template.scenario.land] * self.num_envs
        self._has_land = np.array([f is not None for f in self._land_fns], dtype=bool)
        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs
        n, cfg = self.num_envs, self.config
        self._time_limit = np.full(n, template.time_limit)
        self._unit = template._unit
        self._power_kw = template._power_kw
        self._autoreset = np.zeros(n, dtype=bool)
        self._engine = None
        if kernels_enabled():
            from auv_current_env._kernels import BatchEngine

            self._engine = BatchEngine(n, action_mode=cfg.action_mode, physics_dt=cfg.physics_dt,
                                       goal_radius=cfg.goal_radius, params=self.params, gains=self.gains,
                                       obs_low=template._obs_low, obs_high=template._obs_high,
                                       patch_size=cfg.current_patch, patch_spacing=cfg.patch_spacing,
                                       parallel=parallel)
        self._numpy: _NumpyBatch | None = None
        self._backend = self._engine
        self._substeps = np.zeros(n, dtype=np.int64)
        self._obs_size = self.single_observation_space.shape[0]
        self._all = np.ones(n, dtype=bool)
        self._none = np.zeros(n, dtype=bool)
        self._no_land = np.zeros(n)
        self._running = np.zeros(n, dtype=np.int64)  # reason codes of sub-envs that have not ended
        # Until the first reset every sub-env sits at the start of the template's scenario.
        self._last_obs = np.empty((n, self._obs_size), np.float32)
        self._reset_envs(np.ones(n, dtype=bool), [None] * n, None, self._last_obs, draw=False)

    # -- the two paths ------------------------------------------------------------------------------------------
    def _use_numpy(self) -> None:
        """Move every sub-env to the numpy path (a field without a kernel appeared)."""
        if self._numpy is not None:
            return
        self._numpy = _NumpyBatch(self.num_envs, self._template)
        for i, s in enumerate(self.scenarios):
            self._numpy.load(i, s.field, s.goal, s.bounds, self._time_limit[i])
        if self._engine is not None:
            self._numpy.sim[:] = self._engine.sim
            self._numpy.integral[:] = self._engine.sim[:, 7]
            self._numpy.reference[:] = self._engine.sim[:, 8]
        self._backend = self._numpy

    def _load(self, i: int, scenario) -> None:
        self.scenarios[i] = scenario
        self._land_fns[i] = scenario.land
        self._has_land[i] = self._land_fns[i] is not None
        tl = self.config.time_limit if self.config.time_limit is not None else scenario.time_limit
        self._time_limit[i] = tl
        if self._backend is self._engine and self._engine is not None:
            if self._engine.load(i, scenario.field, scenario.goal, scenario.bounds, tl):
                return
            self._use_numpy()
        elif self._backend is None:
            self._use_numpy()
        self._numpy.load(i, scenario.field, scenario.goal, scenario.bounds, tl)

    @property
    def sim(self) -> np.ndarray:
        """Per-env simulation rows ``[x, y, psi, u_r, v_r, r, delta, integral, reference, time, ...]`` (a view)."""
        return self._backend.sim

    @property
    def states(self) -> np.ndarray:
        """A copy of the vehicle states, shape ``(num_envs, 7)``."""
        return self._backend.sim[:, :7].copy()

    @property
    def times(self) -> np.ndarray:
        """Simulated time since each sub-env's reset [s]."""
        return self._backend.sim[:, SIM_TIME].copy()

    # -- resets -------------------------------------------------------------------------------------------------
    def _reset_envs(self, mask, seeds, options, obs, draw: bool = True) -> None:
        start_heading = None
        if options:
            options = dict(options)
            start_heading = options.pop("start_heading", None)
            if options:
                raise ValueError(f"unknown reset option(s) {sorted(options)} (allowed: 'start_heading', "
                                 "'reset_mask')")
        for i in np.flatnonzero(mask):
            if draw and (seeds[i] is not None or self._rngs[i] is None):
                self._rngs[i], _ = seeding.np_random(seeds[i])
            if draw:
                scenario, state = initial_condition(self._factory, self.scenarios[i], self.config, self.params,
                                                    self._rngs[i], start_heading)
            else:
                scenario = self.scenarios[i]
                state = self._template.state
            self._load(int(i), scenario)
            self._backend.start(int(i), state)
        self._backend.observe(mask, obs)

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        n = self.num_envs
        if seed is None:
            seeds = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)):
            seeds = [check_seed(seed) + i for i in range(n)]
        elif isinstance(seed, (list, tuple, np.ndarray)):
            seeds = [check_seed(s, f"seed[{i}]") for i, s in enumerate(seed)]
            if len(seeds) != n:
                raise ValueError(f"a list of seeds must have num_envs={n} entries, got {len(seeds)}")
        else:
            raise ValueError(f"seed must be None, a non-negative integer or a list of num_envs={n} of them (or "
                             f"None), got {seed!r}")
        options = check_reset_options(options)
        mask = options.pop("reset_mask", None)
        obs = np.empty((n, self._obs_size), dtype=np.float32)
        if mask is None:
            mask = self._all
            self._autoreset[:] = False
        else:
            mask = np.asarray(mask)
            if mask.shape != (n,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(f"options['reset_mask'] must be a bool array of shape ({n},) with a True entry")
            self._autoreset[mask] = False
            obs[:] = self._last_obs
        self._reset_envs(mask, seeds, options, obs)
        self._last_obs = obs
        reasons = np.zeros(n, dtype=np.int64)
        return obs.copy(), self._infos(reasons)

    # -- steps --------------------------------------------------------------------------------------------------
    def _actions(self, actions) -> np.ndarray:
        """The actions as float64 ``(num_envs,)``, clipped; ValueError as the single env's (``env.real_array``)."""
        if type(actions) is np.ndarray and actions.dtype.kind in "fiu":
            a = actions.astype(np.float64, copy=False)  # the common case skips the checks of real_array
        else:
            a = real_array(actions, "actions")
        if a.size != self.num_envs:
            raise ValueError(f"actions must have shape ({self.num_envs}, 1), got {np.shape(actions)}")
        a = a.reshape(self.num_envs)
        if not np.isfinite(a).all():
            raise ValueError(f"actions must be finite, got non-finite values at {np.flatnonzero(~np.isfinite(a))}")
        return np.minimum(np.maximum(a, -1.0), 1.0)  # np.clip's bits, without its dispatch overhead

    def _advance(self, actions, skip):
        """Step every sub-env not in ``skip``; returns observations, rewards, terminated, truncated, reasons."""
        cfg = self.config
        sim = self._backend.sim
        t = sim[:, SIM_TIME]
        period = np.minimum(cfg.control_period, self._time_limit - t)
        substeps = np.maximum(1, np.round(period / cfg.physics_dt)).astype(np.int64)
        skip_mask = self._none if skip is None else skip
        if skip is not None:
            substeps[skip] = 0
        obs = np.empty((self.num_envs, self._obs_size), dtype=np.float32)
        flags = self._backend.step(actions, substeps, obs)
        landed = self._landed(flags, skip_mask)
        outcome = (cfg.reward_time_scale, cfg.shaping, self.params.design_speed, self._unit)
        if self._backend is self._engine:
            reward, terminated, truncated, reasons = self._engine.outcome(landed, skip_mask, self._time_limit,
                                                                          *outcome)
        else:
            reward, terminated, truncated, reasons = step_outcome(
                flags, landed, sim[:, SIM_TIME], self._time_limit, sim[:, SIM_ELAPSED], sim[:, SIM_DIST_BEFORE],
                sim[:, SIM_DIST_AFTER], *outcome)
            terminated, truncated, reasons = terminated != 0.0, truncated != 0.0, reasons.astype(np.int64)
            if skip is not None:
                reward[skip] = 0.0
                terminated[skip] = False
                truncated[skip] = False
                reasons[skip] = 0
        if not np.max(np.abs(reward)) <= REWARD_LIMIT:  # NaN too: a numerical failure, as in the single env
            bad = ~(np.abs(reward) <= REWARD_LIMIT)
            reward[bad] = -(self._time_limit[bad] / cfg.reward_time_scale + 1.0) * self._unit
            terminated[bad], truncated[bad], reasons[bad] = True, False, REASON_NUMERICAL
        if reasons.max() == REASON_NUMERICAL:  # the largest code
            warnings.warn(f"{type(self).__name__}: sub-env(s) {np.flatnonzero(reasons == REASON_NUMERICAL).tolist()} "
                          f"ended with reason 'numerical_error' (the integration gave a non-finite state, or a step "
                          f"reward beyond {REWARD_LIMIT:g}, in a finite current); each stopped at its last finite "
                          f"state", RuntimeWarning, stacklevel=3)
        return obs, reward, terminated, truncated, reasons

    def _landed(self, flags: np.ndarray, skip: np.ndarray) -> np.ndarray:
        """1.0 for the sub-envs that stand on land after this step (fields with a land mask; not those that
        arrived, left the domain or were reset), else 0.0."""
        if not self._has_land.any():
            return self._no_land
        landed = np.zeros(self.num_envs)
        sim = self._backend.sim
        for i in np.flatnonzero((flags == 0) & ~skip & self._has_land):
            landed[i] = float(self._land_fns[i](sim[i:i + 1, 0], sim[i:i + 1, 1])[0])
        return landed

    def step(self, actions):
        a = self._actions(actions)
        if self._same_step:
            return self._step_same_step(a)
        skip = self._autoreset if self._autoreset.any() else None
        obs, reward, terminated, truncated, reasons = self._advance(a, skip)
        if skip is not None:
            self._reset_envs(skip, [None] * self.num_envs, None, obs)
        self._autoreset = terminated | truncated
        self._last_obs = obs
        return obs.copy(), reward, terminated, truncated, self._infos(reasons)

    def _step_same_step(self, a: np.ndarray):
        """``AutoresetMode.SAME_STEP``: step every sub-env, then reset those that ended, as ``SyncVectorEnv`` does."""
        obs, reward, terminated, truncated, reasons = self._advance(a, None)
        done = terminated | truncated
        if not done.any():
            self._last_obs = obs
            return obs.copy(), reward, terminated, truncated, self._infos(reasons)
        final_obs = np.full(self.num_envs, None, dtype=object)
        for i in np.flatnonzero(done):
            final_obs[i] = obs[i].copy()
        ending = self._infos(reasons)
        final_info: dict[str, Any] = {}
        for key in _INFO_KEYS:
            # SyncVectorEnv's layout: the ending sub-envs' values, zeros (None for objects) elsewhere, masked.
            value = ending[key]
            kept = np.full(value.shape, None, dtype=object) if value.dtype == object else np.zeros_like(value)
            kept[done] = value[done]
            final_info[key], final_info["_" + key] = kept, done
        self._reset_envs(done, [None] * self.num_envs, None, obs)
        self._last_obs = obs
        info = self._infos(self._running)
        info.update(final_obs=final_obs, _final_obs=done, final_info=final_info, _final_info=done)
        return obs.copy(), reward, terminated, truncated, info

    def _infos(self, reasons: np.ndarray) -> dict[str, Any]:
        sim = self._backend.sim.copy()  # one snapshot; the entries are views of it, not of the live state
        time = sim[:, SIM_TIME]
        mask = np.ones(self.num_envs, dtype=bool)
        info = {
            "elapsed_time": time,
            "energy_kj": self._power_kw * time,
            "distance_to_goal": sim[:, SIM_DIST_AFTER],
            "deflection": sim[:, 6],
            "current": sim[:, SIM_CURRENT:SIM_CURRENT + 2],
            "position": sim[:, 0:2],
            "heading": sim[:, 2],
            "is_success": reasons == 1,
            "reason": _REASONS[reasons],
        }
        for key in _INFO_KEYS:
            info["_" + key] = mask
        return info

    def to_sb3(self):
        """This env as a stable-baselines3 ``VecEnv`` (:class:`auv_current_env.sb3.SB3VecEnv`; needs the ``rl``
        extra)."""
        from auv_current_env.sb3 import SB3VecEnv

        return SB3VecEnv(self)

    def close_extras(self, **kwargs) -> None:
        # A constructor that raised (a bad option) leaves no template, and Gymnasium versions whose
        # VectorEnv.__del__ calls close() would then raise from the garbage collector.
        template = self.__dict__.get("_template")
        if template is not None:
            template.close()
