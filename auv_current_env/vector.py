"""AUVCurrentVectorEnv: ``num_envs`` R2D4 environments stepped together, on the single env's physics.

Registered as the ``vector_entry_point`` of every env id, so::

    import gymnasium as gym
    import auv_current_env  # noqa: F401
    envs = gym.make_vec("auv_current_env/R2D4-VortexPair3-v0", num_envs=1024,
                        vectorization_mode="vector_entry_point")

It is :class:`~auv_current_env.env.AUVCurrentEnv` ``num_envs`` times, as ``gymnasium.vector.SyncVectorEnv``
would run it, only without the Python loop: the same config, the same step
(:meth:`auv_current_env.engine.EpisodeBatch.step` on an n = ``num_envs`` batch where the single env runs an
n = 1 one: the same engines, outcome and reason codes) and the same random draws (sub-env ``i`` owns its
generator, seeded ``seed + i``; ``random-eddies`` draws each sub-env's own field at its reset, kept in a padded
per-env table of the field's terms). Same seeds and actions
give the single env's trajectories bit for bit (``tests/test_vector.py``).

Autoreset (``autoreset_mode``, also in ``metadata["autoreset_mode"]``) is Gymnasium's default, ``NEXT_STEP``:
the step after a sub-env ends resets it (reward 0, not terminated or truncated) instead of stepping it. With
``autoreset_mode=AutoresetMode.SAME_STEP`` (or its value ``"SameStep"``) a sub-env that ends is reset in the
same step, as ``SyncVectorEnv`` does it: the returned observation and info are the new episode's first ones,
and ``infos["final_obs"]`` (an object array, None for the others) and ``infos["final_info"]`` (the ending
step's info, each key with its ``_key`` mask) hold the ending step's, masked by ``infos["_final_obs"]`` and
``infos["_final_info"]``. ``infos`` is a dict of arrays, each key with its ``_key`` mask, as ``SyncVectorEnv``
returns them; ``infos["reason"]`` is an object array of ``str`` (``""`` while running).
:meth:`AUVCurrentVectorEnv.step_and_reset` is the same-step autoreset without the info dicts, for adapters such
as the stable-baselines3 ``VecEnv`` :class:`auv_current_env.wrappers.sb3.SB3VecEnv`.

Fields without a compiled kernel (:class:`~auv_current_env.currents.FunctionField`, user objects) run on
the numpy engine (:func:`auv_current_env.simulation.advance` over the envs that share a field).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from auv_current_env import checks
from auv_current_env.config import (
    EnvConfig,
    check_reset_options,
    env_config,
    first_condition,
    initial_condition,
    real_array,
)
from auv_current_env.engine import Engine, EpisodeBatch, warn_numerical_failure
from auv_current_env.env import RESET_OPTIONS, env_spaces, step_info
from auv_current_env.layout import REASON_NUMERICAL, SIM_TIME
from auv_current_env.vehicle import STATE_SIZE

__all__ = ["AUVCurrentVectorEnv"]

_AUTORESET_MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)
#: The vector env's reset options: the single env's and the sub-envs to reset.
_RESET_OPTIONS = RESET_OPTIONS + ("reset_mask",)


class AUVCurrentVectorEnv(VectorEnv):
    """``num_envs`` copies of :class:`~auv_current_env.env.AUVCurrentEnv` stepped as one batch.

    Arguments: ``num_envs`` and every field of :class:`~auv_current_env.config.EnvConfig` (or ``config=``), as
    for the single env; ``autoreset_mode``, ``AutoresetMode.NEXT_STEP`` (default) or ``SAME_STEP`` (a
    :class:`gymnasium.vector.AutoresetMode` or its value, as ``SyncVectorEnv`` takes it; see the module
    docstring); ``parallel=True`` runs the compiled step on all cores (numba ``prange``; the results are the
    same bits either way). The default is one core: on a machine busy with other work (training, tests) the
    parallel region waits for descheduled threads (``docs/benchmarks.md``); on an idle multi-core machine
    ``parallel=True`` is the faster choice for large batches. Rendering is not supported (``render_mode`` must
    be None).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, config: EnvConfig | None = None, *, parallel: bool | None = None,
                 autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP, **kwargs):
        num_envs = checks.integer("num_envs", num_envs, at_least=1)
        mode = next((m for m in _AUTORESET_MODES if autoreset_mode in (m, m.value)), None)
        if mode is None:
            raise ValueError(f"autoreset_mode must be gymnasium.vector.AutoresetMode.NEXT_STEP or SAME_STEP (or "
                             f"their values {[m.value for m in _AUTORESET_MODES]}), got {autoreset_mode!r}")
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self._same_step = mode is AutoresetMode.SAME_STEP
        self.config = env_config(config, kwargs, "AUVCurrentVectorEnv.__init__()")
        self._factory, first_scenario, first_state = first_condition(self.config)
        if self.config.render_mode is not None:
            raise ValueError("AUVCurrentVectorEnv does not render; use render_mode=None (or a single env to watch)")
        self.num_envs = n = num_envs
        self.single_observation_space, self.single_action_space = env_spaces(self.config)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self.render_mode = None
        self.params, self.gains = self.config.vehicle, self.config.autopilot
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._batch = EpisodeBatch(n, self.config, parallel=parallel)
        self._autoreset = np.zeros(n, dtype=bool)
        self._obs_size = self.single_observation_space.shape[0]
        self._all = np.ones(n, dtype=bool)
        self._running = np.zeros(n, dtype=np.int64)  # reason codes of sub-envs that have not ended
        # Until the first reset every sub-env sits at the start of the first scenario.
        self._last_obs = np.empty((n, self._obs_size), np.float32)
        for i in range(n):
            self._batch.load(i, first_scenario)
            self._batch.start(i, first_state)
        self._batch.observe(self._all, self._last_obs)

    # -- what the batch holds -----------------------------------------------------------------------------------
    @property
    def engine(self) -> Engine:
        """The engine the sub-envs run on (:mod:`auv_current_env.engine`): compiled, or numpy once a field without
        a kernel appeared."""
        return self._batch.engine

    @property
    def scenarios(self) -> list:
        """Each sub-env's scenario of its current episode."""
        return self._batch.scenarios

    @property
    def sim(self) -> np.ndarray:
        """Per-env simulation rows ``[x, y, psi, u_r, v_r, r, delta, integral, reference, time, ...]`` (a view;
        columns in :mod:`auv_current_env.layout`)."""
        return self._batch.sim

    @property
    def states(self) -> np.ndarray:
        """A copy of the vehicle states, shape ``(num_envs, 7)``."""
        return self._batch.sim[:, :STATE_SIZE].copy()

    @property
    def times(self) -> np.ndarray:
        """Simulated time since each sub-env's reset [s]."""
        return self._batch.sim[:, SIM_TIME].copy()

    # -- resets -------------------------------------------------------------------------------------------------
    def _reset_envs(self, mask, seeds, start_heading, obs) -> None:
        batch = self._batch
        for i in np.flatnonzero(mask):
            if seeds[i] is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(seeds[i])
            scenario, state = initial_condition(self._factory, batch.scenarios[i].nominal, self.config, self.params,
                                                self._rngs[i], start_heading)
            batch.load(int(i), scenario)
            batch.start(int(i), state)
        batch.observe(mask, obs)

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        n = self.num_envs
        if seed is None:
            seeds = [None] * n
        elif checks.is_integer(seed):
            seeds = [checks.seed("seed", seed) + i for i in range(n)]
        elif isinstance(seed, (list, tuple, np.ndarray)):
            seeds = [checks.seed(f"seed[{i}]", s) for i, s in enumerate(seed)]
            if len(seeds) != n:
                raise ValueError(f"a list of seeds must have num_envs={n} entries, got {len(seeds)}")
        else:
            raise ValueError(f"seed must be None, a non-negative integer or a list of num_envs={n} of them (or "
                             f"None), got {seed!r}")
        options = check_reset_options(options, _RESET_OPTIONS)
        mask = options.get("reset_mask")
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
        self._reset_envs(mask, seeds, options.get("start_heading"), obs)
        self._last_obs = obs
        reasons = np.zeros(n, dtype=np.int64)
        return obs.copy(), self._infos(reasons)

    # -- steps --------------------------------------------------------------------------------------------------
    def _actions(self, actions) -> np.ndarray:
        """The actions as float64 ``(num_envs,)``, clipped; ValueError as the single env's (``config.real_array``)."""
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
        """:meth:`EpisodeBatch.step` of every sub-env not in ``skip``, and the numerical-failure warning."""
        obs, reward, terminated, truncated, reasons = self._batch.step(actions, skip)
        if reasons.max() == REASON_NUMERICAL:  # the largest code
            warn_numerical_failure(f"{type(self).__name__}: sub-env(s) "
                                   f"{np.flatnonzero(reasons == REASON_NUMERICAL).tolist()}", stacklevel=3)
        return obs, reward, terminated, truncated, reasons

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

    def step_active(self, actions, active) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One step of the sub-envs in ``active`` (a bool array of shape ``(num_envs,)``) only, without autoreset.

        The others stay as they are: their observation is the last one, reward 0, neither flag, and their
        ``info`` describes where they stand (reason ``"none"``). For flying a fixed set of episodes to their ends
        side by side (the batched evaluation, :func:`baselines.episodes.run_episodes_batch`), where a finished
        sub-env must neither move nor start a new episode. ``actions`` as for :meth:`step` (entries of inactive
        sub-envs are ignored). A sub-env that ended and is stepped again continues its ended episode, as the
        single env would; call :meth:`reset` for new episodes.
        """
        a = self._actions(actions)
        active = np.asarray(active)
        if active.shape != (self.num_envs,) or active.dtype != np.bool_:
            raise ValueError(f"active must be a bool array of shape ({self.num_envs},), got "
                             f"{getattr(active, 'dtype', type(active))} of shape {np.shape(active)}")
        skip = ~active
        obs, reward, terminated, truncated, reasons = self._advance(a, skip if skip.any() else None)
        obs[skip] = self._last_obs[skip]
        self._autoreset[:] = False
        self._last_obs = obs
        return obs.copy(), reward, terminated, truncated, self._infos(reasons)

    def _step_same_step(self, a: np.ndarray):
        """``AutoresetMode.SAME_STEP``: :meth:`step_and_reset` with ``SyncVectorEnv``'s infos."""
        obs, reward, terminated, truncated, _, final_obs, ending = self._step_and_reset(a, infos=True)
        if not final_obs:
            return obs.copy(), reward, terminated, truncated, _masked(ending)
        done = terminated | truncated
        final = np.full(self.num_envs, None, dtype=object)
        for i, value in final_obs.items():
            final[i] = value
        final_info: dict[str, Any] = {}
        for key, value in ending.items():
            # SyncVectorEnv's layout: the ending sub-envs' values, zeros (None for objects) elsewhere, masked.
            kept = np.full(value.shape, None, dtype=object) if value.dtype == object else np.zeros_like(value)
            kept[done] = value[done]
            final_info[key], final_info["_" + key] = kept, done
        info = self._infos(self._running)
        info.update(final_obs=final, _final_obs=done, final_info=final_info, _final_info=done)
        return obs.copy(), reward, terminated, truncated, info

    def step_and_reset(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                               dict[int, np.ndarray]]:
        """One same-step-autoreset step without the info dicts, whatever ``autoreset_mode`` is.

        Steps every sub-env, then resets the ones that ended at once (their generators continue, as in any
        autoreset). Returns ``(obs, reward, terminated, truncated, reasons, final_obs)``: ``obs`` the new
        episodes' first observations where a sub-env ended, ``reasons`` the ``layout.REASON_*`` codes of the step
        (``layout.reason_names`` gives their strings), ``final_obs`` the ending observation of each sub-env that
        ended, by index. For adapters whose own autoreset is same-step (stable-baselines3's ``VecEnv``), where a
        full ``info`` per step would cost more than the physics.
        """
        return self._step_and_reset(self._actions(actions), infos=False)[:6]

    def _step_and_reset(self, a: np.ndarray, infos: bool):
        """:meth:`step_and_reset` of the checked actions ``a``, and with ``infos`` the ending step's
        :func:`~auv_current_env.env.step_info` (read before the resets, without masks; else None) as a seventh
        entry."""
        obs, reward, terminated, truncated, reasons = self._advance(a, None)
        ending = step_info(self._batch.sim.copy(), self.params, reasons) if infos else None
        done = terminated | truncated
        final_obs: dict[int, np.ndarray] = {}
        if done.any():
            final_obs = {int(i): obs[i].copy() for i in np.flatnonzero(done)}
            self._reset_envs(done, [None] * self.num_envs, None, obs)
            self._autoreset[done] = False
        self._last_obs = obs
        return obs, reward, terminated, truncated, reasons, final_obs, ending

    def _infos(self, reasons: np.ndarray) -> dict[str, Any]:
        """:func:`~auv_current_env.env.step_info` of every sub-env, each key with its ``_key`` mask (all True)."""
        # one snapshot of the simulation rows; the entries are views of it, not of the live state
        return _masked(step_info(self._batch.sim.copy(), self.params, reasons))


def _masked(info: dict[str, Any]) -> dict[str, Any]:
    """``info`` (of every sub-env) with ``SyncVectorEnv``'s ``_key`` mask of each key, all True."""
    mask = np.ones(len(info["reason"]), dtype=bool)
    for key in list(info):
        info["_" + key] = mask
    return info
