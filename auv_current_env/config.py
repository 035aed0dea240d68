"""EnvConfig, the typed and validated configuration of the envs, and the checks of what goes into them.

Shared by the single and the vector env: the configuration (:class:`EnvConfig`), the bounds that keep every
accepted configuration finite and finishing (``docs/reliability.md``), the checks of a scenario
against a configuration (:func:`check_scenario`), the start of an episode (:func:`initial_condition`) and the
checks of ``reset``'s and ``step``'s arguments.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from auv_current_env.autopilot import PIDGains
from auv_current_env.checks import finite, integer, non_negative, positive
from auv_current_env.io import short_repr, unexpected_keyword_error, unknown_name_error
from auv_current_env.runge_kutta import INTEGRATORS
from auv_current_env.scenarios import Scenario, ScenarioFactory, get_factory
from auv_current_env.simulation import ACTION_MODES, current_at, leaving_penalty
from auv_current_env.vehicle import RK4_REAL_LIMIT, R2D4Params, cruise_state
from auv_current_env.water import water_check

__all__ = ["EnvConfig", "REWARD_MODES", "RENDER_MODES", "env_config", "reward_unit", "first_condition",
           "initial_condition", "reject_unknown_options", "check_scenario", "real_array", "check_reset_options",
           "action_value",
           "MAX_SUBSTEPS_PER_STEP", "MAX_STEPS_PER_EPISODE", "REWARD_TIME_SCALE_RANGE", "MAX_SHAPING",
           "MAX_STEP_REWARD", "START_DRAWS", "TRAINING_ONLY_OPTIONS", "evaluation_env_kwargs"]

REWARD_MODES = ("time", "energy")
RENDER_MODES = ("human", "rgb_array")

# Bounds that keep every accepted configuration finite and finishing (docs/reliability.md).
MAX_SUBSTEPS_PER_STEP = 10_000        # control_period / physics_dt: one step() stays well under a second
MAX_STEPS_PER_EPISODE = 1_000_000     # time_limit / control_period: an episode ends
REWARD_TIME_SCALE_RANGE = (1e-3, 1e9)  # s, tau
MAX_SHAPING = 1e3                     # weight of the shaping term
MAX_STEP_REWARD = 1e12                # bound on |reward| of a step that the configuration may imply
START_DRAWS = 1000                    # start_position_noise: draws before giving up on a start in water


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
            raise ValueError(f"{name} must not hold masked values, got {short_repr(value)}")
        value = np.ma.getdata(value)
    try:
        array = np.asarray(value)
    except Exception:  # noqa: BLE001 - whatever a foreign object's __array__ raises, the answer is the same
        raise ValueError(f"{name} must be real numbers, got {short_repr(value)}") from None
    if array.dtype.kind not in "fiu":
        raise ValueError(f"{name} must be real numbers (int or float), got {short_repr(value)} "
                         f"(dtype {array.dtype})")
    return array.astype(np.float64, copy=False)


def action_value(action) -> float:
    """The one action value, clipped to [-1, 1]; ValueError for a wrong shape, a non-number (see
    :func:`real_array`) or a non-finite value."""
    values = action  # the common case, a real array of shape (1,), skips the checks below
    if type(action) is not np.ndarray or action.shape != (1,) or action.dtype.kind not in "fiu":
        values = real_array(action, "action").reshape(-1)
        if values.size != 1:
            raise ValueError(f"action must hold exactly one value (shape (1,)), got shape {values.shape}")
    a = float(values[0])
    if not math.isfinite(a):
        raise ValueError(f"action must be finite, got {short_repr(action)}")
    return min(max(a, -1.0), 1.0)


def check_reset_options(options, allowed: tuple[str, ...]) -> dict[str, Any]:
    """A copy of reset's ``options`` as a dict; ValueError unless it is None or a mapping whose keys are names in
    ``allowed``."""
    if options is None:
        return {}
    if not isinstance(options, Mapping) or not all(isinstance(k, str) for k in options):
        raise ValueError(f"options must be None or a dict of named reset options, got {short_repr(options)}")
    unknown = [key for key in options if key not in allowed]
    if unknown:
        raise ValueError(f"unknown reset option(s) {sorted(unknown)} (allowed: {', '.join(map(repr, allowed))})")
    return dict(options)


@dataclass(frozen=True)
class EnvConfig:
    """Configuration of :class:`AUVCurrentEnv`; every field can be passed to ``gymnasium.make``.

    Units: seconds, metres, radians.
    """

    scenario: str | Scenario = "vortex-pair-3"   # built-in name, YAML path or Scenario object
    scenario_options: Mapping[str, Any] = field(default_factory=dict)  # e.g. {"difficulty": "hard"}
    control_period: float = 1.0       # s, one env step holds the action this long
    physics_dt: float = 0.1           # s, substep and autopilot period; control_period must be a multiple
    integrator: str = "rk4"           # "rk4" or "rk3-path" (runge_kutta.INTEGRATORS; the latter for training)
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
        set_("control_period", positive("control_period", self.control_period, "s"))
        set_("physics_dt", finite("physics_dt", self.physics_dt, "s", above=0, at_most=self.control_period))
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
        set_("goal_radius", positive("goal_radius", self.goal_radius, "m"))
        if self.time_limit is not None:
            set_("time_limit", positive("time_limit", self.time_limit, "s"))
        if self.action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {self.action_mode!r}")
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, got {self.integrator!r}")
        if self.reward not in REWARD_MODES:
            raise ValueError(f"reward must be one of {REWARD_MODES}, got {self.reward!r}")
        if self.render_mode is not None and self.render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be None or one of {RENDER_MODES}, got {self.render_mode!r}")
        set_("current_patch", integer("current_patch", self.current_patch, at_least=0, at_most=15))
        set_("patch_spacing", positive("patch_spacing", self.patch_spacing, "m"))
        set_("reward_time_scale", positive("reward_time_scale", self.reward_time_scale, "s"))
        low, high = REWARD_TIME_SCALE_RANGE
        if not low <= self.reward_time_scale <= high:
            raise ValueError(f"reward_time_scale must be in [{low:g}, {high:g}] s (the reward's unit of time), "
                             f"got {self.reward_time_scale!r}")
        set_("shaping", finite("shaping", self.shaping, at_least=0, at_most=MAX_SHAPING))
        set_("start_position_noise", non_negative("start_position_noise", self.start_position_noise, "m"))
        set_("start_heading_noise", non_negative("start_heading_noise", self.start_heading_noise, "rad"))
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


def env_config(config: EnvConfig | None, kwargs: Mapping[str, Any], caller: str) -> EnvConfig:
    """An env's configuration: ``config``, or the :class:`EnvConfig` of the keyword options ``kwargs``
    (:func:`reject_unknown_options` names ``caller``); ValueError when both are given."""
    if config is not None and kwargs:
        raise ValueError("pass either config or keyword options, not both")
    reject_unknown_options(kwargs, caller)
    return config if config is not None else EnvConfig(**kwargs)


def reward_unit(config: EnvConfig) -> float:
    """The reward's unit: 1 for ``reward="time"`` (dimensionless per ``reward_time_scale`` seconds), the
    propulsive energy of ``reward_time_scale`` seconds in kJ for ``reward="energy"``."""
    if config.reward == "energy":
        return config.vehicle.propulsive_power * config.reward_time_scale / 1e3
    return 1.0


def reject_unknown_options(kwargs: Mapping[str, Any], caller: str) -> None:
    """Raise :class:`~auv_current_env.io.UnexpectedKeywordError` (a ``TypeError`` and a ``ValueError``) for the
    first name in ``kwargs`` that is not a field of :class:`EnvConfig`, in Python's wording ("``caller`` got an
    unexpected keyword argument 'x'") with the closest valid name."""
    names = [f.name for f in dataclasses.fields(EnvConfig)]
    for key in kwargs:
        if key not in names:
            raise unexpected_keyword_error(caller, key, names, "AUVCurrentEnv option")


def _in_water(scenario: Scenario, water, point: np.ndarray) -> bool:
    """Strictly inside the bounds, in the ``water`` of the field's land mask (None: no mask), and where the
    current is finite (a non-finite current is land)."""
    xmin, xmax, ymin, ymax = scenario.bounds
    if not (xmin < point[0] < xmax and ymin < point[1] < ymax):
        return False
    if water is not None and not bool(water(point[:1], point[1:2])[0]):
        return False
    return bool(current_at(scenario.field, point[:1], point[1:2], 0.0)[2][0])


#: Env options that change how the model is computed, not the model (within a documented tolerance,
#: ``docs/benchmarks.md``): training may set them, while evaluations, benchmarks and a saved model's recorded
#: options fly the defaults (:func:`evaluation_env_kwargs`).
TRAINING_ONLY_OPTIONS = ("integrator",)


def evaluation_env_kwargs(kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """``kwargs`` without the :data:`TRAINING_ONLY_OPTIONS`: the env options an evaluation flies."""
    return {k: v for k, v in kwargs.items() if k not in TRAINING_ONLY_OPTIONS}


def check_scenario(scenario: Scenario, config: EnvConfig) -> None:
    """ValueError for a scenario that this configuration cannot run to a finite, finishing episode.

    * ``time_limit / control_period`` at most :data:`MAX_STEPS_PER_EPISODE` steps;
    * a finite current at the start and the goal (a non-finite current is land);
    * a current gradient there that an RK4 step resolves, ``||grad V|| physics_dt <= 2.785`` (the current the
      vehicle meets changes at that rate, and the gradient enters its accelerations, vehicle.rhs);
    * a bound on the step reward's magnitude, the leaving penalty of ``time_limit + control_period`` plus
      ``w D / (U0 tau)``, times :func:`reward_unit`, at most :data:`MAX_STEP_REWARD` (``D`` the domain diagonal).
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
        # The spectral norm is at most the Frobenius norm (math.hypot, to an ulp): one within the limit by a margin
        # far beyond rounding passes as the spectral norm would, without its SVD; the others take the SVD.
        if math.hypot(*gradient.tolist()) * config.physics_dt > (1.0 - 1e-9) * RK4_REAL_LIMIT:
            norm = float(np.linalg.norm(gradient.reshape(2, 2), 2))
            if not norm * config.physics_dt <= RK4_REAL_LIMIT:
                raise ValueError(f"the current's gradient at the {label} {tuple(point.tolist())} is {norm:.4g} 1/s; "
                                 f"an RK4 step of physics_dt={config.physics_dt:g} s resolves at most "
                                 f"{RK4_REAL_LIMIT / config.physics_dt:.4g} 1/s "
                                 f"(||grad V|| physics_dt <= {RK4_REAL_LIMIT})")
    params: R2D4Params = config.vehicle  # type: ignore[assignment]
    tau = config.reward_time_scale
    diagonal = math.hypot(scenario.bounds[1] - scenario.bounds[0], scenario.bounds[3] - scenario.bounds[2])
    bound = reward_unit(config) * (leaving_penalty(time_limit + config.control_period, tau)
                                   + config.shaping * diagonal / (params.design_speed * tau))
    if not bound <= MAX_STEP_REWARD:
        raise ValueError(f"a step reward could reach {bound:.4g}, beyond {MAX_STEP_REWARD:g}: ((time_limit + "
                         f"control_period) / reward_time_scale + 1 + shaping x domain diagonal / (design_speed x "
                         f"reward_time_scale)) with time_limit={time_limit:g} s, reward_time_scale={tau:g} s, "
                         f"shaping={config.shaping:g}, diagonal={diagonal:.4g} m: raise reward_time_scale, lower "
                         f"shaping or use a smaller domain")


def first_condition(config: EnvConfig) -> tuple[ScenarioFactory, Scenario, np.ndarray]:
    """The scenario factory of ``config``, and the scenario and vehicle state an env holds from its construction
    to its first reset: the fixed scenario (a random factory's draw from seed 0), checked by
    :func:`check_scenario`, with the vehicle at its start cruising along its initial heading."""
    factory = get_factory(config.scenario)
    scenario = (factory(np.random.default_rng(0), **config.scenario_options) if factory.randomized
                else factory(**config.scenario_options))
    check_scenario(scenario, config)
    return factory, scenario, cruise_state(*scenario.start, scenario.initial_heading, config.vehicle)


def initial_condition(factory: ScenarioFactory, scenario: Scenario, config: EnvConfig, params: R2D4Params,
                      rng: np.random.Generator, start_heading=None) -> tuple[Scenario, np.ndarray]:
    """The scenario and start state of a new episode, drawn from ``rng`` (shared by the single and vector env).

    A random factory draws a new scenario first (checked by :func:`check_scenario`), then the start-position
    and start-heading jitter; ``scenario`` is the fixed scenario itself, never an earlier episode's jittered copy
    (:attr:`Scenario.nominal` gives it back). With a start-position jitter the scenario returned is the episode's
    copy starting at the jittered start (:meth:`Scenario.jittered`), so everything that reads an episode's
    ``scenario.start`` sees the vehicle's real start. A jittered start is redrawn from the same generator until
    it lies strictly inside the bounds, off land and where the current is finite (at most :data:`START_DRAWS`
    draws, then a ValueError): a truncated Gaussian, so the same seed gives the same start.
    """
    if factory.randomized:
        scenario = factory(rng, **config.scenario_options)
        check_scenario(scenario, config)
    heading = scenario.initial_heading if start_heading is None else finite("start_heading", start_heading)
    start = scenario.start.copy()
    if config.start_position_noise > 0:
        water = water_check(scenario.field)
        for _ in range(START_DRAWS):
            start = scenario.start + rng.normal(0.0, config.start_position_noise, size=2)
            if _in_water(scenario, water, start):
                break
        else:
            raise ValueError(f"start_position_noise={config.start_position_noise:g} m: no start in water inside the "
                             f"bounds in {START_DRAWS} draws round {tuple(scenario.start.tolist())}; lower "
                             f"start_position_noise")
    if config.start_position_noise > 0:
        # The episode's scenario starts where the vehicle does: its reference t*, the optimal policies' plans and
        # tracking's start-goal line are from there (from the nominal start, t/t* would be wrong).
        scenario = scenario.jittered(start, heading)
    if config.start_heading_noise > 0:
        heading = heading + float(rng.normal(0.0, config.start_heading_noise))
    return scenario, cruise_state(start[0], start[1], heading, params)
