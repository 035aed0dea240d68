"""AUVCurrentEnv: the R2D4 AUV crossing an ocean current, as a Gymnasium environment."""

from __future__ import annotations

import dataclasses
import math
import os
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from auv_current_env.autopilot import PIDGains
from auv_current_env.io import unexpected_keyword_error, unknown_name_error
from auv_current_env.layout import SIM_CURRENT, SIM_DIST_AFTER, SIM_DIST_BEFORE, SIM_ELAPSED, SIM_TIME
from auv_current_env.scenarios import Scenario, ScenarioFactory, get_factory
from auv_current_env.simulation import (
    ACTION_MODES,
    FLAG_ARRIVED,
    FLAG_FAILED,
    FLAG_LAND,
    FLAG_LEFT,
    OBS_NAMES,
    REWARD_LIMIT,
    action_to_command,
    advance,
    current_at,
    initial_autopilot_state,
    observation_size,
    observe,
    step_reward,
)
from auv_current_env.vehicle import DELTA, PSI, RK4_REAL_LIMIT, R2D4Params, X, Y, cruise_state

__all__ = ["AUVCurrentEnv", "EnvConfig", "REWARD_MODES", "RENDER_MODES", "initial_condition", "step_reward",
           "kernels_enabled", "reject_unknown_options", "check_scenario", "real_array", "check_seed",
           "check_reset_options", "MAX_SUBSTEPS_PER_STEP", "MAX_STEPS_PER_EPISODE", "REWARD_TIME_SCALE_RANGE",
           "MAX_SHAPING", "MAX_STEP_REWARD", "START_DRAWS"]

REWARD_MODES = ("time", "energy")
RENDER_MODES = ("human", "rgb_array")

# Bounds that keep every accepted configuration finite and finishing (issue 16; docs/reliability.md).
MAX_SUBSTEPS_PER_STEP = 10_000        # control_period / physics_dt: one step() stays well under a second
MAX_STEPS_PER_EPISODE = 1_000_000     # time_limit / control_period: an episode ends
REWARD_TIME_SCALE_RANGE = (1e-3, 1e9)  # s, tau
MAX_SHAPING = 1e3                     # weight of the shaping term
MAX_STEP_REWARD = 1e12                # bound on |reward| of a step that the configuration may imply
START_DRAWS = 1000                    # start_position_noise: draws before giving up on a start in water


def _number(name: str, value, *, low: float | None = None, high: float | None = None, strict_low: bool = True):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if low is not None and (value <= low if strict_low else value < low):
        raise ValueError(f"{name} must be {'>' if strict_low else '>='} {low:g}, got {value!r}")
    if high is not None and value > high:
        raise ValueError(f"{name} must be <= {high:g}, got {value!r}")
    return float(value)


def _short(value, limit: int = 120) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + " ..."


def real_array(value, name: str) -> np.ndarray:
    """``value`` as a float64 array of real numbers, or a ValueError naming ``name``.

    Accepted: Python and numpy integers and floats, and arrays or nested sequences of them; torch tensors are
    taken by value (detached, also with ``requires_grad``, copied to the CPU). Refused: strings and bytes
    (numpy would parse ``'0.5'`` and ``b'1'``), booleans, complex numbers (numpy would drop the imaginary part),
    masked values of a masked array, objects, and integers too large for a float.
    """
    if type(value).__module__.partition(".")[0] == "torch" and callable(getattr(value, "detach", None)):
        value = value.detach().cpu().numpy()
    if isinstance(value, np.ma.MaskedArray):
        if np.ma.getmaskarray(value).any():
            raise ValueError(f"{name} must not hold masked values, got {_short(value)}")
        value = np.ma.getdata(value)
    try:
        array = np.asarray(value)
    except Exception:  # noqa: BLE001 - whatever a foreign object's __array__ raises, the answer is the same
        raise ValueError(f"{name} must be real numbers, got {_short(value)}") from None
    if array.dtype.kind not in "fiu":
        raise ValueError(f"{name} must be real numbers (int or float), got {_short(value)} "
                         f"(dtype {array.dtype})")
    return array.astype(np.float64, copy=False)


def _action_value(action) -> float:
    """The one action value, clipped to [-1, 1]; ValueError for a wrong shape, a non-number (see
    :func:`real_array`) or a non-finite value."""
    values = action  # the common case, a real array of shape (1,), skips the checks below
    if type(action) is not np.ndarray or action.shape != (1,) or action.dtype.kind not in "fiu":
        values = real_array(action, "action").reshape(-1)
        if values.size != 1:
            raise ValueError(f"action must hold exactly one value (shape (1,)), got shape {values.shape}")
    a = float(values[0])
    if not math.isfinite(a):
        raise ValueError(f"action must be finite, got {_short(action)}")
    return min(max(a, -1.0), 1.0)


def check_seed(seed, name: str = "seed") -> int | None:
    """``seed`` as a Python int (or None); ValueError unless it is None or a non-negative integer (not a bool)."""
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"{name} must be None or a non-negative integer, got {_short(seed)}")
    return int(seed)


def check_reset_options(options) -> dict[str, Any]:
    """A copy of reset's ``options`` as a dict; ValueError unless it is None or a mapping with string keys."""
    if options is None:
        return {}
    if not isinstance(options, Mapping) or not all(isinstance(k, str) for k in options):
        raise ValueError(f"options must be None or a dict of named reset options, got {_short(options)}")
    return dict(options)


@dataclass(frozen=True)
class EnvConfig:
    """Configuration of :class:`AUVCurrentEnv`; every field can be passed to ``gymnasium.make``.

    Units: seconds, metres, radians.
    """

    scenario: str | Scenario = "vortex-pair-3"   # built-in name, YAML path or Scenario object
    scenario_options: Mapping[str, Any] = field(default_factory=dict)  # e.g. {"difficulty": "hard"}
    control_period: float = 1.0       # s, one env step holds the action this long
    physics_dt: float = 0.1           # s, fixed RK4 substep; control_period must be a multiple
    goal_radius: float = 5.0          # m, reaching it ends the episode with success
    time_limit: float | None = None   # s, truncation; None = the scenario's
    action_mode: str = "deflection"   # "deflection", "heading" or "heading-los"
    current_patch: int = 0            # k: add a k x k patch of current samples to the observation (0 = none)
    patch_spacing: float = 50.0       # m between patch samples
    reward: str = "time"              # "time" or "energy"
    reward_time_scale: float = 100.0  # s; "time" reward is -elapsed / scale per step
    shaping: float = 1.0              # weight of the potential-based shaping on the goal distance (0 = off)
    start_position_noise: float = 0.0  # m, std of a Gaussian jitter of the start position at reset
    start_heading_noise: float = 0.0   # rad, std of a Gaussian jitter of the start heading at reset
    render_mode: str | None = None    # None, "human" or "rgb_array"
    vehicle: R2D4Params | Mapping[str, float] = field(default_factory=R2D4Params)
    autopilot: PIDGains | Mapping[str, float] = field(default_factory=PIDGains)

    def __post_init__(self) -> None:
        set_ = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        set_("control_period", _number("control_period", self.control_period, low=0.0))
        set_("physics_dt", _number("physics_dt", self.physics_dt, low=0.0, high=self.control_period))
        if self.control_period > MAX_SUBSTEPS_PER_STEP * self.physics_dt:
            raise ValueError(f"control_period / physics_dt must be at most {MAX_SUBSTEPS_PER_STEP:,} RK4 substeps per "
                             f"step, got control_period={self.control_period:g} s / physics_dt={self.physics_dt:g} s "
                             f"= {self.control_period / self.physics_dt:.4g}: raise physics_dt or lower control_period")
        n = round(self.control_period / self.physics_dt)
        if abs(n * self.physics_dt - self.control_period) > 1e-9 * self.control_period:
            raise ValueError(f"control_period ({self.control_period:g} s) must be a whole multiple of physics_dt "
                             f"({self.physics_dt:g} s)")
        if self.physics_dt > 0.5:
            raise ValueError(f"physics_dt must be <= 0.5 s for an accurate RK4 integration, got {self.physics_dt!r}")
        set_("goal_radius", _number("goal_radius", self.goal_radius, low=0.0))
        if self.time_limit is not None:
            set_("time_limit", _number("time_limit", self.time_limit, low=0.0))
        if self.action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {self.action_mode!r}")
        if self.reward not in REWARD_MODES:
            raise ValueError(f"reward must be one of {REWARD_MODES}, got {self.reward!r}")
        if self.render_mode is not None and self.render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be None or one of {RENDER_MODES}, got {self.render_mode!r}")
        if isinstance(self.current_patch, bool) or not isinstance(self.current_patch, (int, np.integer)) \
                or not 0 <= self.current_patch <= 15:
            raise ValueError(f"current_patch must be an integer k in [0, 15] (k x k samples), "
                             f"got {self.current_patch!r}")
        set_("patch_spacing", _number("patch_spacing", self.patch_spacing, low=0.0))
        set_("reward_time_scale", _number("reward_time_scale", self.reward_time_scale, low=0.0))
        low, high = REWARD_TIME_SCALE_RANGE
        if not low <= self.reward_time_scale <= high:
            raise ValueError(f"reward_time_scale must be in [{low:g}, {high:g}] s (the reward's unit of time), "
                             f"got {self.reward_time_scale!r}")
        set_("shaping", _number("shaping", self.shaping, low=0.0, strict_low=False, high=MAX_SHAPING))
        set_("start_position_noise", _number("start_position_noise", self.start_position_noise, low=0.0,
                                             strict_low=False))
        set_("start_heading_noise", _number("start_heading_noise", self.start_heading_noise, low=0.0,
                                            strict_low=False))
        if isinstance(self.vehicle, Mapping):
            set_("vehicle", R2D4Params.from_dict(dict(self.vehicle)))
        elif not isinstance(self.vehicle, R2D4Params):
            raise ValueError(f"vehicle must be R2D4Params or a mapping of its fields, got {self.vehicle!r}")
        stable = self.vehicle.max_stable_step()
        if self.physics_dt > stable:
            raise ValueError(f"physics_dt={self.physics_dt:g} s is beyond RK4's stability limit for this vehicle: "
                             f"the largest stable step is {stable:.4g} s (the stiffest mode of the surge/sway/yaw/"
                             f"actuator model linearised about cruise, vehicle.linearised_eigenvalues); lower "
                             f"physics_dt or check the vehicle parameters")
        if isinstance(self.autopilot, Mapping):
            names = [f.name for f in dataclasses.fields(PIDGains)]
            for key in self.autopilot:
                if key not in names:
                    raise unknown_name_error(key, names, "autopilot gain")
            set_("autopilot", PIDGains(**self.autopilot))
        elif not isinstance(self.autopilot, PIDGains):
            raise ValueError(f"autopilot must be PIDGains or a mapping of its fields, got {self.autopilot!r}")
        if not isinstance(self.scenario_options, Mapping):
            raise ValueError(f"scenario_options must be a mapping, got {self.scenario_options!r}")

    @classmethod
    def from_kwargs(cls, **kwargs) -> EnvConfig:
        """Build from keyword arguments, rejecting unknown names with the closest valid one
        (:func:`reject_unknown_options`)."""
        reject_unknown_options(kwargs, "EnvConfig.from_kwargs()")
        return cls(**kwargs)


def reject_unknown_options(kwargs: Mapping[str, Any], caller: str) -> None:
    """Raise :class:`~auv_current_env.io.UnexpectedKeywordError` (a ``TypeError`` and a ``ValueError``) for the
    first name in ``kwargs`` that is not a field of :class:`EnvConfig`, in Python's wording ("``caller`` got an
    unexpected keyword argument 'x'") with the closest valid name."""
    names = [f.name for f in dataclasses.fields(EnvConfig)]
    for key in kwargs:
        if key not in names:
            raise unexpected_keyword_error(caller, key, names, "AUVCurrentEnv option")


def kernels_enabled() -> bool:
    """Whether the envs use the compiled control step (:mod:`auv_current_env._kernels`) for fields that have one.

    Set the environment variable ``AUV_CURRENT_ENV_NUMPY=1`` to run everything on the numpy path (slower, same
    physics to rounding), e.g. to debug or to compare.
    """
    return os.environ.get("AUV_CURRENT_ENV_NUMPY", "") in ("", "0")


def _in_water(scenario: Scenario, land, point: np.ndarray) -> bool:
    """Strictly inside the bounds, off the land mask, and where the current is finite (a non-finite current is
    land)."""
    xmin, xmax, ymin, ymax = scenario.bounds
    if not (xmin < point[0] < xmax and ymin < point[1] < ymax):
        return False
    if land is not None and bool(land(point[:1], point[1:2])[0]):
        return False
    return bool(current_at(scenario.field, point[:1], point[1:2], 0.0)[2][0])


def check_scenario(scenario: Scenario, config: EnvConfig) -> None:
    """ValueError for a scenario that this configuration cannot run to a finite, finishing episode.

    * ``time_limit / control_period`` at most :data:`MAX_STEPS_PER_EPISODE` steps;
    * a finite current at the start and the goal (a non-finite current is land);
    * a current gradient there that an RK4 step resolves, ``||grad V|| physics_dt <= 2.785`` (the current the
      vehicle meets changes at that rate, and the gradient enters its accelerations, vehicle.rhs);
    * a bound on the step reward's magnitude, ``((time_limit + control_period) / tau + 1 + w D / (U0 tau))`` times
      the energy unit, at most :data:`MAX_STEP_REWARD` (``D`` the domain diagonal).
    """
    time_limit = config.time_limit if config.time_limit is not None else scenario.time_limit
    if time_limit > MAX_STEPS_PER_EPISODE * config.control_period:
        raise ValueError(f"time_limit / control_period must be at most {MAX_STEPS_PER_EPISODE:,} steps per episode, "
                         f"got time_limit={time_limit:g} s / control_period={config.control_period:g} s = "
                         f"{time_limit / config.control_period:.4g}: raise control_period or lower time_limit")
    field_ = scenario.field
    # start and goal in one evaluation of the field (this runs at every reset of a random scenario)
    x = np.array([scenario.start[0], scenario.goal[0]], dtype=float)
    y = np.array([scenario.start[1], scenario.goal[1]], dtype=float)
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow is reported below, as what it means
        us, vs = field_.velocity(x, y, 0.0)
        all_grads = field_.gradient(x, y, 0.0)
    for k, (label, point) in enumerate((("start", scenario.start), ("goal", scenario.goal))):
        u, v = float(us[k]), float(vs[k])
        if not (np.isfinite(u) and np.isfinite(v)):
            raise ValueError(f"the current at the {label} {tuple(point.tolist())} is not finite (u={u!r}, "
                             f"v={v!r} m/s); a non-finite current counts as land: put the {label} in water")
        gradient = np.array([float(g[k]) for g in all_grads])
        if not np.isfinite(gradient).all():
            raise ValueError(f"the current's gradient at the {label} {tuple(point.tolist())} is not finite "
                             f"({gradient.tolist()} 1/s); a non-finite current counts as land: put the {label} "
                             f"further from it")
        norm = float(np.linalg.norm(gradient.reshape(2, 2), 2))
        if not norm * config.physics_dt <= RK4_REAL_LIMIT:
            raise ValueError(f"the current's gradient at the {label} {tuple(point.tolist())} is {norm:.4g} 1/s; an "
                             f"RK4 step of physics_dt={config.physics_dt:g} s resolves at most "
                             f"{RK4_REAL_LIMIT / config.physics_dt:.4g} 1/s "
                             f"(||grad V|| physics_dt <= {RK4_REAL_LIMIT})")
    params: R2D4Params = config.vehicle  # type: ignore[assignment]
    tau = config.reward_time_scale
    diagonal = math.hypot(scenario.bounds[1] - scenario.bounds[0], scenario.bounds[3] - scenario.bounds[2])
    unit = params.propulsive_power * tau / 1e3 if config.reward == "energy" else 1.0
    bound = unit * ((time_limit + config.control_period) / tau + 1.0
                    + config.shaping * diagonal / (params.design_speed * tau))
    if not bound <= MAX_STEP_REWARD:
        raise ValueError(f"a step reward could reach {bound:.4g}, beyond {MAX_STEP_REWARD:g}: ((time_limit + "
                         f"control_period) / reward_time_scale + 1 + shaping x domain diagonal / (design_speed x "
                         f"reward_time_scale)) with time_limit={time_limit:g} s, reward_time_scale={tau:g} s, "
                         f"shaping={config.shaping:g}, diagonal={diagonal:.4g} m: raise reward_time_scale, lower "
                         f"shaping or use a smaller domain")


def initial_condition(factory: ScenarioFactory, scenario: Scenario, config: EnvConfig, params: R2D4Params,
                      rng: np.random.Generator, start_heading=None) -> tuple[Scenario, np.ndarray]:
    """The scenario and start state of a new episode, drawn from ``rng`` (shared by the single and vector env).

    A random factory draws a new scenario first (checked by :func:`check_scenario`), then the start-position
    and start-heading jitter. A jittered start is redrawn from the same generator until it lies strictly inside
    the bounds, off land and where the current is finite (at most :data:`START_DRAWS` draws, then a
    ValueError): a truncated Gaussian, so the same seed gives the same start.
    """
    if factory.randomized:
        scenario = factory(rng, **config.scenario_options)
        check_scenario(scenario, config)
    heading = scenario.initial_heading if start_heading is None else _number("start_heading", start_heading)
    start = scenario.start.copy()
    if config.start_position_noise > 0:
        land = scenario.land
        for _ in range(START_DRAWS):
            start = scenario.start + rng.normal(0.0, config.start_position_noise, size=2)
            if _in_water(scenario, land, start):
                break
        else:
            raise ValueError(f"start_position_noise={config.start_position_noise:g} m: no start in water inside the "
                             f"bounds in {START_DRAWS} draws round {tuple(scenario.start.tolist())}; lower "
                             f"start_position_noise")
    if config.start_heading_noise > 0:
        heading = heading + float(rng.normal(0.0, config.start_heading_noise))
    return scenario, cruise_state(start[0], start[1], heading, params)


class AUVCurrentEnv(gym.Env):
    """The R2D4 AUV navigating from a start to a goal through an ocean current in minimum time.

    ## Description

    The seed paper (Kim & Ura, "Fuel-optimally guided navigation and tracking control of AUV under current
    interaction") steers the AUV R2D4 (4.0 m, 1178 kg, 1.544 m/s) across strong currents with its throttle
    fixed, so minimum time is minimum fuel. This environment simulates R2D4's 3-DOF surge-sway-yaw dynamics
    relative to the water (:mod:`auv_current_env.vehicle`) in a configurable current field
    (:mod:`auv_current_env.currents`), stepping a fixed RK4 integrator at ``physics_dt`` (0.1 s) within each
    ``control_period`` (1 s). The throttle is fixed; the agent steers, by deflecting the main thruster
    (R2D4's only lateral actuator, within +-20 deg) or by commanding a heading to a built-in PID autopilot.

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
      :mod:`auv_current_env.ocean`) is checked at the end of every control step. Both cost the same penalty.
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
        if config is not None and kwargs:
            raise ValueError("pass either config or keyword options, not both")
        reject_unknown_options(kwargs, "AUVCurrentEnv.__init__()")
        self.config = config if config is not None else EnvConfig(**kwargs)
        cfg = self.config
        self.metadata = {**type(self).metadata, "render_fps": self.RENDER_SPEEDUP / cfg.control_period}
        self.render_mode = cfg.render_mode
        self._factory: ScenarioFactory = get_factory(cfg.scenario)
        self.params: R2D4Params = cfg.vehicle  # type: ignore[assignment]
        self._constants = self.params.constants()
        self.gains: PIDGains = cfg.autopilot  # type: ignore[assignment]
        # A fixed scenario is built once (and validated now); a random one is drawn at each reset.
        self.scenario: Scenario = (self._factory(np.random.default_rng(0), **cfg.scenario_options)
                                   if self._factory.randomized else self._factory(**cfg.scenario_options))
        check_scenario(self.scenario, cfg)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        n = observation_size(cfg.current_patch)
        high = np.full(n, 10.0, dtype=np.float32)
        low = -high
        low[0], high[0] = 0.0, 2.0                  # distance / diagonal
        low[1:5], high[1:5] = -1.0, 1.0             # sines and cosines
        low[10], high[10] = -1.0, 1.0               # deflection
        low[11], high[11] = 0.0, 1.0                # time fraction
        low[12:14], high[12:14] = -1.0, 1.0         # position in domain
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._obs_low, self._obs_high = low.astype(np.float64), high.astype(np.float64)
        self._state = cruise_state(*self.scenario.start, self.scenario.initial_heading, self.params)
        self._integral, self._reference = initial_autopilot_state()
        self._time = 0.0
        self._done = False
        self._trajectory: list[tuple[float, float, float]] = []
        self._renderer = None
        self._power_kw = self.params.propulsive_power / 1e3
        self._unit = self._reward_unit()
        self._time_limit = self.time_limit
        self._land = self.scenario.land
        # The compiled control step (one vehicle), made at the first reset whose field has a kernel; None until
        # then, and _compiled False for episodes whose field has none (they run on the numpy path).
        self._engine = None
        self._compiled = False
        self._action_buffer = np.zeros(1)
        self._substeps = np.zeros(1, dtype=np.int64)
        self._current = (0.0, 0.0)

    def __setstate__(self, state: dict[str, Any]) -> None:
        # pickle and deepcopy copy the vehicle state apart from the compiled engine's row it is a view of: bind it
        # to the copy's own engine again, or the copy's info would report a stale position after its next step.
        self.__dict__.update(state)
        if self._compiled:
            self._state = self._engine.sim[0, :7]

    # -- helpers ------------------------------------------------------------------------------------------------
    @property
    def time_limit(self) -> float:
        return self.config.time_limit if self.config.time_limit is not None else self.scenario.time_limit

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
        """Recorded ``(t, x, y)`` rows since reset (recorded when rendering or ``record_trajectory``)."""
        return np.asarray(self._trajectory, dtype=float).reshape(-1, 3)

    def _distance(self) -> float:
        return float(math.hypot(self._state[X] - self.scenario.goal[0], self._state[Y] - self.scenario.goal[1]))

    def _reward_unit(self) -> float:
        # "time": dimensionless per tau seconds; "energy": kJ (P tau / 1000 per unit of the time reward).
        if self.config.reward == "energy":
            return self.params.propulsive_power * self.config.reward_time_scale / 1e3
        return 1.0

    def _observation(self) -> np.ndarray:
        s = self.scenario
        obs = observe(self._state, self._time, s.goal, s.field, s.bounds, self.time_limit,
                      self.params.design_speed, self.params.max_deflection, self.config.current_patch,
                      self.config.patch_spacing)
        return np.clip(obs, self._obs_low, self._obs_high).astype(np.float32)

    def _current_here(self) -> tuple[tuple[float, float], bool]:
        """The current at the vehicle (still water where it is not finite) and whether it was finite."""
        uc, vc, finite = current_at(self.scenario.field, self._state[X], self._state[Y], self._time)
        return (float(uc), float(vc)), bool(finite)

    def _info(self, reason: str, distance: float) -> dict[str, Any]:
        state = self._state
        return {
            "elapsed_time": self._time,
            "energy_kj": self._power_kw * self._time,
            "distance_to_goal": distance,
            "deflection": float(state[DELTA]),
            "current": np.array(self._current),
            "position": np.array((state[X], state[Y])),
            "heading": float(state[PSI]),
            "is_success": reason == "goal",
            "reason": reason,
        }

    # -- Gymnasium API ------------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        seed = check_seed(seed)
        options = check_reset_options(options)
        super().reset(seed=seed)
        start_heading = options.pop("start_heading", None)
        if options:
            raise ValueError(f"unknown reset option(s) {sorted(options)} (allowed: 'start_heading')")
        self.scenario, state = initial_condition(self._factory, self.scenario, self.config, self.params,
                                                 self.np_random, start_heading)
        self._time_limit = self.time_limit
        self._land = self.scenario.land
        self._integral, self._reference = initial_autopilot_state()
        self._time = 0.0
        self._done = False
        self._trajectory = [(0.0, float(state[X]), float(state[Y]))]
        self._compiled = self._load_engine(state)
        if self._compiled:
            obs = np.empty((1, self.observation_space.shape[0]), dtype=np.float32)
            self._engine.observe(np.ones(1, dtype=bool), obs)
            obs = obs[0]
            sim = self._engine.sim[0]
            self._current = (float(sim[SIM_CURRENT]), float(sim[SIM_CURRENT + 1]))
            distance = float(sim[SIM_DIST_AFTER])
        else:
            self._state = state
            obs = self._observation()
            self._current = self._current_here()[0]
            distance = self._distance()
        if self._renderer is not None:
            self._renderer.reset(self)
        if self.render_mode == "human":
            self.render()
        return obs, self._info("", distance)

    def _load_engine(self, state: np.ndarray) -> bool:
        """Hand the episode to the compiled control step if the field has a kernel (see :func:`kernels_enabled`)."""
        if not kernels_enabled():
            return False
        s = self.scenario
        if self._engine is None:
            from auv_current_env.currents import kernel_components

            if kernel_components(s.field) is None:
                return False
            from auv_current_env._kernels import BatchEngine

            cfg = self.config
            self._engine = BatchEngine(1, action_mode=cfg.action_mode, physics_dt=cfg.physics_dt,
                                       goal_radius=cfg.goal_radius, params=self.params, gains=self.gains,
                                       obs_low=self._obs_low, obs_high=self._obs_high, patch_size=cfg.current_patch,
                                       patch_spacing=cfg.patch_spacing)
        if not self._engine.load(0, s.field, s.goal, s.bounds, self._time_limit):
            return False
        self._engine.start(0, state)
        self._state = self._engine.sim[0, :7]  # a view: the kernel updates it in place
        return True

    def step(self, action):
        if self._done:
            raise RuntimeError("step() called after the episode ended; call reset() first")
        a = _action_value(action)
        cfg = self.config
        # The last step may be shorter than a control period so truncation falls on the time limit; it stays a
        # whole number of physics substeps.
        period = min(cfg.control_period, self._time_limit - self._time)
        n_sub = max(1, round(period / cfg.physics_dt))
        if self._compiled:
            self._action_buffer[0] = a
            self._substeps[0] = n_sub
            obs = np.empty((1, self.observation_space.shape[0]), dtype=np.float32)
            flags = int(self._engine.step(self._action_buffer, self._substeps, obs)[0])
            obs = obs[0]
            sim = self._engine.sim[0]
            self._time = float(sim[SIM_TIME])
            dt, distance_before = float(sim[SIM_ELAPSED]), float(sim[SIM_DIST_BEFORE])
            distance_after = float(sim[SIM_DIST_AFTER])
            self._current = (float(sim[SIM_CURRENT]), float(sim[SIM_CURRENT + 1]))
            arrived, left = flags == FLAG_ARRIVED, flags == FLAG_LEFT
            grounded, failed = flags == FLAG_LAND, flags == FLAG_FAILED
        else:
            s = self.scenario
            command = action_to_command(a, cfg.action_mode, self._state, s.goal, self.params.max_deflection)
            distance_before = self._distance()
            result = advance(self._state, self._integral, self._reference, command, cfg.action_mode, s.field,
                             self._time, n_sub * cfg.physics_dt, cfg.physics_dt, self._constants, self.gains,
                             s.goal, cfg.goal_radius, s.bounds)
            self._state, self._integral, self._reference = result.state, result.integral, result.reference
            dt = float(result.elapsed)
            self._time += dt
            arrived, left = bool(result.arrived), bool(result.left_domain)
            grounded, failed = bool(result.grounded), bool(result.failed)
            distance_after = self._distance()
            obs = self._observation()
            self._current, water = self._current_here()
            grounded = grounded or not (water or arrived or left or failed)
        on_land = grounded
        if self._land is not None and not (arrived or left or grounded or failed):
            on_land = bool(self._land(np.array([self._state[X]]), np.array([self._state[Y]]))[0])
        left = left or on_land or failed  # a grounding or a failure costs what leaving the domain costs
        reason = ("goal" if arrived else "numerical_error" if failed else "land" if on_land
                  else "left_domain" if left else "")
        terminated = arrived or left
        truncated = not terminated and self._time >= self._time_limit - 1e-9
        if truncated:
            reason = "time_limit"
        reward = step_reward(dt, distance_before, distance_after, float(arrived), float(left), self._time_limit,
                             cfg.reward_time_scale, cfg.shaping, self.params.design_speed, self._unit)
        if not abs(reward) <= REWARD_LIMIT:  # NaN too
            reward, terminated, truncated, failed = self._failure_reward(), True, False, True
            reason = "numerical_error"
        if failed:
            warnings.warn(f"{type(self).__name__}: the episode ended with reason 'numerical_error' at t = "
                          f"{self._time:g} s (the integration gave a non-finite state, or a step reward beyond "
                          f"{REWARD_LIMIT:g}, in a finite current); the vehicle stopped at its last finite state",
                          RuntimeWarning, stacklevel=2)
        self._done = terminated or truncated
        if self.render_mode is not None:
            self._trajectory.append((self._time, float(self._state[X]), float(self._state[Y])))
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), terminated, truncated, self._info(reason, distance_after)

    def _failure_reward(self) -> float:
        """The reward of a step that ended in a numerical failure: the penalty of leaving the domain alone."""
        return -(self._time_limit / self.config.reward_time_scale + 1.0) * self._unit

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


OBSERVATION_NAMES = OBS_NAMES
