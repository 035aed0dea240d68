"""AUVCurrentEnv: the R2D4 AUV crossing an ocean current, as a Gymnasium environment.

The env orchestrates; it does not model. Its episodes run on an n = 1
:class:`~auv_current_env.engine.EpisodeBatch` -- the same step, engines, outcome and reason codes as the vector
env's (:mod:`auv_current_env.vector`), which is why the two agree bit for bit -- and it adds what a single
Gymnasium env has of its own: the ``info`` dict, the recorded trajectory and rendering. The configuration and
its checks are :mod:`auv_current_env.config`.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from auv_current_env import checks
from auv_current_env.autopilot import PIDGains
from auv_current_env.config import (
    RENDER_MODES,
    EnvConfig,
    action_value,
    check_reset_options,
    env_config,
    first_condition,
    initial_condition,
)
from auv_current_env.engine import Engine, EpisodeBatch, warn_numerical_failure
from auv_current_env.layout import (
    REASON_GOAL,
    REASON_NAMES,
    REASON_NUMERICAL,
    SIM_CURRENT,
    SIM_DIST_AFTER,
    SIM_TIME,
    reason_names,
)
from auv_current_env.scenarios import Scenario, ScenarioFactory
from auv_current_env.simulation import observation_bounds
from auv_current_env.vehicle import DELTA, PSI, STATE_SIZE, R2D4Params, X, Y

__all__ = ["AUVCurrentEnv", "env_spaces", "step_info"]

#: The reset options of the single env.
RESET_OPTIONS = ("start_heading",)


def env_spaces(config: EnvConfig) -> tuple[spaces.Box, spaces.Box]:
    """The single env's observation and action spaces (float32) under ``config``: the observation bounded by
    :func:`~auv_current_env.simulation.observation_bounds`, the action in [-1, 1]."""
    low, high = observation_bounds(config.current_patch)
    return spaces.Box(low, high, dtype=np.float32), spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)


def step_info(sim, params: R2D4Params, reasons) -> dict[str, Any]:
    """The ``info`` of a step (or a reset), read from the engine's simulation rows (columns in
    :mod:`auv_current_env.layout`) and the reason codes: the one layout of the single and the vector env.

    ``sim`` is one row as a list of Python floats with ``reasons`` one code (the single env: a Python scalar per
    key, ``current`` and ``position`` arrays of shape (2,), ``reason`` a ``str``), or an ``(n, SIM_SIZE)`` array
    with ``reasons`` an array of codes (the vector env: an array per key, views of ``sim``; ``reason`` an object
    array of ``str``). ``energy_kj`` is the propulsive energy of ``params`` over the elapsed time.
    """
    if isinstance(sim, list):
        column = sim.__getitem__

        def pair(k):
            return np.array((sim[k], sim[k + 1]))
        reason = REASON_NAMES[reasons]
    else:
        def column(k):
            return sim[:, k]

        def pair(k):
            return sim[:, k:k + 2]
        reason = reason_names(reasons)
    time = column(SIM_TIME)
    return {
        "elapsed_time": time,
        "energy_kj": params.propulsive_power / 1e3 * time,
        "distance_to_goal": column(SIM_DIST_AFTER),
        "deflection": column(DELTA),
        "current": pair(SIM_CURRENT),
        "position": pair(X),
        "heading": column(PSI),
        "is_success": reasons == REASON_GOAL,
        "reason": reason,
    }


class AUVCurrentEnv(gym.Env):
    """The R2D4 AUV navigating from a start to a goal through an ocean current in minimum time.

    ## Description

    The seed paper (Kim & Ura, "Fuel-optimally guided navigation and tracking control of AUV under current
    interaction") steers the AUV R2D4 (4.0 m, 1178 kg, 1.544 m/s) across strong currents with its throttle
    fixed, so minimum time is minimum fuel. This environment simulates R2D4's 3-DOF surge-sway-yaw dynamics
    relative to the water (:mod:`auv_current_env.vehicle`) in a configurable current field
    (:mod:`auv_current_env.currents`), stepping a fixed RK4 integrator at ``physics_dt`` (0.1 s) within each
    ``control_period`` (1 s); the autopilot runs at ``physics_dt`` too (part of the model). For training,
    ``integrator="rk3-path"`` computes the same model 2-3x cheaper on steady analytic fields without land (Kutta's
    RK3 per substep, the current sampled every 0.2 s and extrapolated along the path), within 1 mm of RK4 after a
    10 s step and 0.1 m over an episode (:data:`auv_current_env.runge_kutta.INTEGRATORS`; ``docs/benchmarks.md``,
    "The integrators"); it is a training-only option, which evaluations and saved models never fly. The throttle
    is fixed; the agent steers, by deflecting the main thruster (R2D4's only lateral actuator, within +-20 deg) or
    by commanding a heading to a built-in PID autopilot.

    ## Action Space

    ``Box(-1, 1, (1,), float32)``, clipped to [-1, 1]. The action is one real number: a float or integer, or
    an array or sequence holding one; a torch tensor is taken by value (detached, so ``requires_grad`` is
    fine). Anything else raises ``ValueError``: a non-finite value, strings and bytes (``'0.5'``, ``b'1'``),
    booleans, complex numbers, masked values, integers too large for a float (:func:`real_array`).

    * ``action_mode="deflection"`` (default): thruster-deflection command ``a * 20 deg``. The actuator follows
      with a 0.5 s lag and a 10 deg/s rate limit; positive turns the vehicle counter-clockwise.
    * ``action_mode="heading"``: absolute heading command ``a * 180 deg`` (from the inertial x-axis,
      counter-clockwise); the PID autopilot (:mod:`auv_current_env.autopilot`) turns it into deflection at
      every physics substep.
    * ``action_mode="heading-los"``: heading command relative to the line of sight to the goal,
      ``los + a * 180 deg``: action 0 is proportional navigation (pure pursuit) as the paper flies it.

    ## Observation Space

    ``Box(float32)`` of length ``14 + 2 k^2``, clipped to its bounds:

    ====  ==================  ====================================================================
    idx   name                meaning
    ====  ==================  ====================================================================
    0     goal_distance       distance to the goal / domain diagonal
    1-2   goal_bearing        sin, cos of the goal's bearing in the body frame (0 = dead ahead)
    3-4   heading             sin, cos of the heading psi
    5-6   surge, sway         water-relative body velocities / 1.544 m/s
    7     yaw_rate            r / 0.06 rad/s
    8-9   current             current at the vehicle in the body frame (forward, port) / 1.544 m/s
    10    deflection          thruster deflection / 20 deg
    11    time_fraction       elapsed time / time limit
    12-13 position            position within the domain bounds, -1 .. 1
    14-   current patch       (``current_patch=k``) k x k current samples on a body-aligned grid
                              centred on the vehicle, ``patch_spacing`` apart, each (forward, port) / U0
    ====  ==================  ====================================================================

    ## Rewards

    ``reward="time"`` (default), per step::

        r = -dt / tau + w (Phi(s') - Phi(s)),     Phi(s) = -d(s) / (U0 tau)

    with ``dt`` the simulated time of the step, ``tau = reward_time_scale`` (100 s), ``d`` the distance to
    the goal, ``U0 = 1.544 m/s`` and ``w = shaping``. Arrival is terminal with ``Phi = 0``, so an episode
    that arrives at time ``T`` returns ``-T / tau + w d0 / (U0 tau)``: for a given start the return ranks
    successful episodes exactly in the order of their arrival times, and the shaping (potential-based, Ng et
    al. 1999) does not change which policy is optimal. Leaving the domain adds ``-(time_limit / tau + 1)``,
    so it is worse than any arrival. ``reward="energy"`` counts the paper's propulsive energy in kJ instead:
    the same formula times ``P tau / 1000`` with ``P = 128.5 N x 1.544 m/s = 198.4 W``; at fixed throttle it
    ranks episodes identically, which is the paper's argument that minimum time is minimum fuel.

    ## Starting State

    At the scenario's start, cruising at the still-water speed (1.544 m/s) with zero sway, yaw rate and
    deflection, facing the goal (or the scenario's ``start_heading``). ``start_position_noise`` and
    ``start_heading_noise`` add Gaussian jitter drawn from ``np_random``; ``reset(options={"start_heading":
    psi})`` sets the heading [rad] for one episode. ``random-eddies`` draws a new field, start and goal from
    ``np_random`` at every reset.

    ## Episode End

    * Terminated with success (``info["is_success"] = True``, ``info["reason"] = "goal"``) when the vehicle
      comes within ``goal_radius`` (5 m) of the goal; the check runs at every physics substep and the arrival
      time is interpolated inside it.
    * Terminated with failure (``reason = "left_domain"``) when it leaves the scenario's bounds, or
      (``reason = "land"``) when it runs aground: a field with a land mask (NaN cells of an ocean product,
      :mod:`auv_current_env.currents.ocean`) is checked at the end of every control step. Both cost the same penalty.
      A non-finite current is land too (``reason = "land"``): where the field gives NaN or inf (a
      :class:`~auv_current_env.currents.FunctionField` returning NaN over a region, a gridded field with
      ``outside="nan"``), the vehicle stops at its last finite state, in the physics substep that would have
      sampled it.
    * Terminated with failure (``reason = "numerical_error"``, the same penalty, a ``RuntimeWarning``) when the
      integration would give a non-finite state in a finite current, or a step reward beyond
      ``simulation.REWARD_LIMIT``: the vehicle stops at its last finite state. The configuration checks below
      make this a safety net that no accepted configuration is known to reach.
    * Truncated (``reason = "time_limit"``) when the simulated time reaches the time limit.

    No observation, reward or info value is ever non-finite: a non-finite current at the vehicle, or in the
    current patch, is observed and reported as still water (0, 0), as the land cells of an ocean grid are.

    ``info`` always carries ``elapsed_time`` [s], ``energy_kj`` [kJ], ``distance_to_goal`` [m],
    ``deflection`` [rad], ``current`` (u, v) [m/s] at the vehicle, ``position`` [m], ``heading`` [rad],
    ``is_success`` and ``reason``, always a ``str``: ``""`` while running (at reset and on every step that does
    not end the episode), else ``"goal"``, ``"left_domain"``, ``"land"``, ``"numerical_error"`` or
    ``"time_limit"``: one type at every step, as dataset recorders need (Minari's ``record_infos`` writes each
    key as one HDF5 column).

    ## Arguments

    Every field of :class:`EnvConfig`, as keyword arguments of ``gymnasium.make``, e.g.
    ``gymnasium.make("auv_current_env/R2D4-v0", scenario="shear", action_mode="heading")``. An unknown name
    raises :class:`~auv_current_env.io.UnexpectedKeywordError`, a ``TypeError`` in Python's wording ("got an
    unexpected keyword argument 'x'", which libraries that probe constructors, such as torchrl's ``GymEnv``,
    catch) that is also a ``ValueError``, naming the closest valid one.

    Configurations whose numbers would make the model meaningless or an episode endless are refused at
    construction (and, for random scenarios, at reset) with a ``ValueError`` naming the parameter and the limit:
    ``physics_dt`` beyond RK4's stability limit for the vehicle (:meth:`R2D4Params.max_stable_step`), vehicle
    coefficients outside their plausible ranges (:class:`R2D4Params`), more than
    :data:`MAX_SUBSTEPS_PER_STEP` substeps per step or :data:`MAX_STEPS_PER_EPISODE` steps per episode,
    ``reward_time_scale`` outside :data:`REWARD_TIME_SCALE_RANGE`, ``shaping`` above :data:`MAX_SHAPING`, and
    scenarios with a non-finite current or an unresolvable gradient at the start or goal
    (:func:`check_scenario`). ``reset`` takes ``seed`` None or a non-negative integer and ``options`` None or a
    dict (else ``ValueError``).

    ## Version History

    * v0: initial release.
    """

    #: Playback speed of rendered episodes [s of simulated time per s of video or window time]. A frame is drawn
    #: once per control step, so an instance's ``metadata["render_fps"]`` is ``RENDER_SPEEDUP / control_period``
    #: (set in ``__init__``; gymnasium's RecordVideo reads it); the class value is the default 1 s period's.
    RENDER_SPEEDUP = 10.0
    metadata = {"render_modes": list(RENDER_MODES), "render_fps": RENDER_SPEEDUP / EnvConfig.control_period}

    def __init__(self, config: EnvConfig | None = None, **kwargs):
        self.config = env_config(config, kwargs, "AUVCurrentEnv.__init__()")
        cfg = self.config
        self.metadata = {**type(self).metadata, "render_fps": self.RENDER_SPEEDUP / cfg.control_period}
        self.render_mode = cfg.render_mode
        self.params: R2D4Params = cfg.vehicle  # type: ignore[assignment]
        self.gains: PIDGains = cfg.autopilot  # type: ignore[assignment]
        # A fixed scenario is built once (and validated now); a random one is drawn at each reset.
        self._factory: ScenarioFactory
        self.scenario: Scenario
        self._factory, self.scenario, state = first_condition(cfg)
        self.observation_space, self.action_space = env_spaces(cfg)
        # The episode runs on an n = 1 batch (compiled engine where the field has a kernel, else numpy); until the
        # first reset the vehicle sits at the start of the scenario.
        self._batch = EpisodeBatch(1, cfg, single=True)
        self._batch.load(0, self.scenario)
        self._batch.start(0, state)
        self._time_limit = self.time_limit
        self._done = False
        self._trajectory: list[tuple[float, float, float]] = []
        self._renderer = None
        self._one = np.ones(1, dtype=bool)
        self._action_buffer = np.zeros(1)

    # -- helpers ------------------------------------------------------------------------------------------------
    @property
    def time_limit(self) -> float:
        return self.config.time_limit if self.config.time_limit is not None else self.scenario.time_limit

    @property
    def engine(self) -> Engine:
        """The engine the episode runs on (:mod:`auv_current_env.engine`): compiled or numpy."""
        return self._batch.engine

    @property
    def _compiled(self) -> bool:
        return self._batch.compiled

    @property
    def _state(self) -> np.ndarray:
        # the engine's row (a view): writing it moves the vehicle, as the tests of the non-finite rule do
        return self._batch.sim[0, :STATE_SIZE]

    @property
    def _time(self) -> float:
        return float(self._batch.sim[0, SIM_TIME])

    @property
    def state(self) -> np.ndarray:
        """A copy of the vehicle state ``[x, y, psi, u_r, v_r, r, delta]``."""
        return self._state.copy()

    @property
    def time(self) -> float:
        """Simulated time since reset [s]."""
        return self._time

    @property
    def trajectory(self) -> np.ndarray:
        """Recorded ``(t, x, y)`` rows since reset (recorded only when the env renders: ``render_mode`` set)."""
        return np.asarray(self._trajectory, dtype=float).reshape(-1, 3)

    def _info(self, reason: int) -> dict[str, Any]:
        # the engine's row as Python floats, at once (the info reads it per key)
        return step_info(self._batch.sim[0].tolist(), self.params, reason)

    # -- Gymnasium API ------------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        seed = checks.seed("seed", seed)
        options = check_reset_options(options, RESET_OPTIONS)
        super().reset(seed=seed)
        start_heading = options.get("start_heading")
        self.scenario, state = initial_condition(self._factory, self.scenario.nominal, self.config, self.params,
                                                 self.np_random, start_heading)
        self._time_limit = self.time_limit
        self._done = False
        self._trajectory = [(0.0, float(state[X]), float(state[Y]))]
        batch = self._batch
        batch.load(0, self.scenario)
        batch.start(0, state)
        obs = np.empty((1, self.observation_space.shape[0]), dtype=np.float32)
        batch.observe(self._one, obs)
        if self._renderer is not None:
            self._renderer.reset(self)
        if self.render_mode == "human":
            self.render()
        return obs[0], self._info(0)

    def step(self, action):
        if self._done:
            raise RuntimeError("step() called after the episode ended; call reset() first")
        self._action_buffer[0] = action_value(action)
        obs, reward, terminated, truncated, reasons = self._batch.step(self._action_buffer)
        reason = int(reasons[0])
        if reason == REASON_NUMERICAL:
            warn_numerical_failure(f"{type(self).__name__}: the episode at t = {self._time:g} s", stacklevel=2)
        terminated, truncated = bool(terminated[0]), bool(truncated[0])
        self._done = terminated or truncated
        if self.render_mode is not None:
            self._trajectory.append((self._time, float(self._state[X]), float(self._state[Y])))
        if self.render_mode == "human":
            self.render()
        return obs[0], float(reward[0]), terminated, truncated, self._info(reason)

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self._renderer is None:
            from auv_current_env.render import EnvRenderer

            self._renderer = EnvRenderer(self.render_mode)
            self._renderer.reset(self)
        return self._renderer.draw(self)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
