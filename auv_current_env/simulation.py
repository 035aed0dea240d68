"""One control step of R2D4 in a current: the shared engine of the single and the batched environment.

Everything here is a pure function over arrays with any leading batch shape (``()`` for one vehicle,
``(n,)`` for a vector of environments), so the environments orchestrate and this module models:

* :func:`advance` holds an action for one control period, integrating fixed RK4 substeps
  (:func:`auv_current_env.vehicle.rk4_step`), running the heading autopilot at every substep when the action
  is a heading, and stopping each vehicle at the substep where it reaches the goal radius (with the arrival
  time interpolated inside that substep) or leaves the domain;
* :func:`observe` builds the observation vector documented in :mod:`auv_current_env.env`.

Non-finite numbers follow one rule, here and in the compiled step alike: a vehicle whose RK4 substep
would give a non-finite state stops at its last finite state. If the current was non-finite where that substep
sampled it (:func:`current_finite_over_step`), the vehicle ran aground (``FLAG_LAND``: a non-finite current is
land, as the NaN cells of an ocean grid are); otherwise the integration itself failed (``FLAG_FAILED``, the
envs' ``"numerical_error"``). A non-finite current at the vehicle after a step is land too, and is observed as
still water (:func:`current_at`), as land cells of an ocean grid hold zero velocity. So no state, observation or
reward is ever non-finite.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from auv_current_env.autopilot import PIDGains, pid_command, wrap_angle
from auv_current_env.currents import CurrentField
from auv_current_env.layout import (
    FLAG_ARRIVED,
    FLAG_FAILED,
    FLAG_LAND,
    FLAG_LEFT,
    REASON_GOAL,
    REASON_LAND,
    REASON_LEFT,
    REASON_NUMERICAL,
    REASON_TIME,
)
from auv_current_env.vehicle import DELTA, PSI, ModelConstants, R, U, V, X, Y, rhs, rk4_step

__all__ = ["ACTION_MODES", "StepResult", "action_to_command", "command_from_action", "advance", "observe",
           "observation_terms", "observation_size", "observation_bounds", "OBSERVATION", "OBS_NAMES",
           "PATCH_BOUND", "YAW_RATE_SCALE", "step_reward", "leaving_penalty", "step_outcome",
           "current_at", "current_finite_over_step", "body_frame", "patch_offsets", "initial_autopilot_state",
           "REWARD_LIMIT"]

ACTION_MODES = ("deflection", "heading", "heading-los")

# Observation scales: the yaw rate of a full-deflection steady turn is about 0.058 rad/s.
YAW_RATE_SCALE = 0.06  # rad/s

#: The observation's entries in order, each ``(name, low, high)``: what it is (comments) and the bounds the envs
#: clip it to and declare in their observation space. The current patch follows, each entry in
#: ``[-PATCH_BOUND, PATCH_BOUND]``.
OBSERVATION = (
    ("goal_distance", 0.0, 2.0),        # distance to goal / domain diagonal
    ("goal_bearing_sin", -1.0, 1.0),    # sin of the goal's bearing in the body frame
    ("goal_bearing_cos", -1.0, 1.0),
    ("heading_sin", -1.0, 1.0),         # sin psi
    ("heading_cos", -1.0, 1.0),
    ("surge", -10.0, 10.0),             # u_r / U0
    ("sway", -10.0, 10.0),              # v_r / U0
    ("yaw_rate", -10.0, 10.0),          # r / 0.06 rad/s
    ("current_surge", -10.0, 10.0),     # current at the vehicle in the body frame / U0
    ("current_sway", -10.0, 10.0),
    ("deflection", -1.0, 1.0),          # delta / max deflection
    ("time_fraction", 0.0, 1.0),        # elapsed time / time limit
    ("position_x", -1.0, 1.0),          # position within the domain, -1 .. 1
    ("position_y", -1.0, 1.0),
)
OBS_NAMES = tuple(name for name, _, _ in OBSERVATION)
#: Bound of each current-patch entry, (forward, port) / U0.
PATCH_BOUND = 10.0


#: A step reward beyond this magnitude (or NaN) is a numerical failure; the envs' configuration checks keep
#: every step reward of a sane episode many orders below it (and it is finite in float32, SB3's reward type).
REWARD_LIMIT = 1e30


def observation_size(patch_size: int) -> int:
    """Length of the observation vector with a ``patch_size`` x ``patch_size`` current patch (0 = none)."""
    return len(OBS_NAMES) + 2 * patch_size * patch_size


def observation_bounds(patch_size: int) -> tuple[np.ndarray, np.ndarray]:
    """The observation space's bounds (float32) with a ``patch_size`` x ``patch_size`` current patch: those of
    :data:`OBSERVATION`, then :data:`PATCH_BOUND` for each patch entry."""
    patch = 2 * patch_size * patch_size
    low = np.array([lo for _, lo, _ in OBSERVATION] + [-PATCH_BOUND] * patch, dtype=np.float32)
    high = np.array([hi for _, _, hi in OBSERVATION] + [PATCH_BOUND] * patch, dtype=np.float32)
    return low, high


@dataclass
class StepResult:
    """What one control period did to each vehicle (arrays with the batch shape)."""

    state: np.ndarray          # (..., 7) state at the end of the period (or at arrival / exit)
    integral: np.ndarray       # autopilot integrator
    reference: np.ndarray      # autopilot setpoint-filter state
    elapsed: np.ndarray        # simulated time spent in this period [s] (shorter on arrival / exit)
    arrived: np.ndarray        # bool: reached the goal radius in this period
    left_domain: np.ndarray    # bool: left the domain in this period
    grounded: np.ndarray       # bool: met a non-finite current (land); stopped at the last finite state
    failed: np.ndarray         # bool: the integration gave a non-finite state in a finite current; stopped likewise


def action_to_command(action, mode: str, state: np.ndarray, goal: np.ndarray, max_deflection: float):
    """Map a normalised action in [-1, 1] to the physical command of ``mode``.

    * ``"deflection"``: thruster-deflection command ``action * max_deflection`` [rad];
    * ``"heading"``: absolute heading command ``action * pi`` [rad];
    * ``"heading-los"``: heading command relative to the line of sight to the goal, ``los + action * pi``
      (action 0 is pure pursuit, the paper's PN).
    """
    if mode not in ACTION_MODES:
        raise ValueError(f"action mode must be one of {ACTION_MODES}, got {mode!r}")
    action = np.asarray(action, dtype=float)
    return command_from_action(action, ACTION_MODES.index(mode), state[..., X], state[..., Y], goal[..., 0],
                               goal[..., 1], max_deflection)


def command_from_action(action, mode_code: int, x, y, goal_x, goal_y, max_deflection: float):
    """:func:`action_to_command` on components, ``mode_code`` the index of the mode in :data:`ACTION_MODES`.

    Elementwise only, like :func:`auv_current_env.vehicle.rhs`, so the compiled control step runs this source.
    """
    if mode_code == 0:
        return action * max_deflection
    if mode_code == 1:
        return wrap_angle(action * np.pi)
    los = np.arctan2(goal_y - y, goal_x - x)
    return wrap_angle(los + action * np.pi)


def advance(state: np.ndarray, integral: np.ndarray, reference: np.ndarray, command, mode: str,
            field: CurrentField, t, control_period: float, physics_dt: float, constants: ModelConstants,
            gains: PIDGains, goal: np.ndarray, goal_radius: float, bounds: np.ndarray) -> StepResult:
    """Hold ``command`` for one control period of fixed RK4 substeps.

    ``command`` is a deflection [rad] in mode ``"deflection"`` and a heading [rad] otherwise (then the
    autopilot turns it into a deflection at every substep). ``goal`` has shape (..., 2), ``bounds`` is
    ``(xmin, xmax, ymin, ymax)`` (shape (..., 4) or (4,)). A vehicle that reaches the goal or leaves the
    domain stops there; its ``elapsed`` time is interpolated to the crossing inside the substep. A substep that
    would make a vehicle's state non-finite is not taken: the vehicle stops at its last finite state, ``grounded``
    if the current was non-finite where the substep sampled it, else ``failed`` (see the module docstring).

    Numpy twin of the compiled control step (``auv_current_env.compiled.control._step_vehicle``), mirrored line
    by line; ``tests/test_kernels.py`` keeps the two equal.
    """
    n_sub = round(control_period / physics_dt)
    state = np.array(state, dtype=float)
    integral = np.array(integral, dtype=float)
    reference = np.array(reference, dtype=float)
    shape = state.shape[:-1]
    elapsed = np.zeros(shape)
    arrived = np.zeros(shape, dtype=bool)
    left = np.zeros(shape, dtype=bool)
    grounded = np.zeros(shape, dtype=bool)
    failed = np.zeros(shape, dtype=bool)
    t = np.asarray(t, dtype=float)
    gx, gy = goal[..., 0], goal[..., 1]
    xmin, xmax, ymin, ymax = (bounds[..., k] for k in range(4))
    radius_sq = goal_radius * goal_radius
    heading_mode = mode != "deflection"
    # The time argument of the field must be scalar for a single env; vectors may share or differ.
    with np.errstate(over="ignore", invalid="ignore"):  # non-finite results are handled below, by the rule
        for _ in range(n_sub):
            active = ~(arrived | left | grounded | failed)
            if not np.any(active):
                break
            if heading_mode:
                deflection_cmd, new_integral, new_reference = pid_command(
                    command, state[..., PSI], state[..., R], integral, reference, physics_dt, gains)
            else:
                deflection_cmd = command
            new_state = rk4_step(state, deflection_cmd, field, t + elapsed, physics_dt, constants)
            finite = np.isfinite(new_state).all(axis=-1)
            if not np.all(finite):  # rare: those vehicles stop at their last finite state; say why
                broken = active & ~finite
                water = current_finite_over_step(state, deflection_cmd, field, t + elapsed, physics_dt, constants)
                grounded |= broken & ~water
                failed |= broken & water
                active = active & finite
            if heading_mode:
                integral = np.where(active, new_integral, integral)
                reference = np.where(active, new_reference, reference)
            ex, ey = new_state[..., X] - gx, new_state[..., Y] - gy
            # the goal test on squared distances (the compiled step takes square roots only at a hit)
            hit = active & (ex * ex + ey * ey <= radius_sq)
            outside = active & ~hit & ((new_state[..., X] < xmin) | (new_state[..., X] > xmax)
                                       | (new_state[..., Y] < ymin) | (new_state[..., Y] > ymax))
            # Arrival time inside the substep: the distance is close to linear over 0.1 s.
            if np.any(hit):
                dist = np.hypot(state[..., X] - gx, state[..., Y] - gy)
                new_dist = np.hypot(ex, ey)
                fraction = np.where(hit, np.clip((dist - goal_radius) / np.maximum(dist - new_dist, 1e-12), 0.0,
                                                 1.0), 1.0)
            else:
                fraction = 1.0
            elapsed = np.where(active, elapsed + fraction * physics_dt, elapsed)
            state = np.where(active[..., None], new_state, state)
            arrived |= hit
            left |= outside
    return StepResult(state=state, integral=integral, reference=reference, elapsed=elapsed, arrived=arrived,
                      left_domain=left, grounded=grounded, failed=failed)


def _current_finite(field: CurrentField, x, y, t) -> tuple[np.ndarray, tuple]:
    """Whether velocity and gradient of ``field`` are finite at the points, and their values."""
    uc, vc = field.velocity(x, y, t)
    grads = field.gradient(x, y, t)
    finite = np.isfinite(uc) & np.isfinite(vc)
    for g in grads:
        finite = finite & np.isfinite(g)
    return finite, (uc, vc) + tuple(grads)


def current_finite_over_step(state: np.ndarray, delta_cmd, field: CurrentField, t, dt: float,
                             constants: ModelConstants) -> np.ndarray:
    """True where the current (velocity and gradient) was finite at every point where one RK4 substep from
    ``state`` (:func:`auv_current_env.vehicle.rk4_step`, the same stages) samples it, up to its first stage point
    that is itself non-finite (from there on the state, not the current, is what failed). Bool, batch shape.

    Called only for a substep that gave a non-finite state, to tell land (a non-finite current) from a
    numerical failure.
    """
    state = np.asarray(state, dtype=float)
    water = np.ones(state.shape[:-1], dtype=bool)
    sampling = np.ones(state.shape[:-1], dtype=bool)
    point, time = state, t
    for stage in range(4):
        sampling = sampling & np.isfinite(point).all(axis=-1)
        here = np.where(sampling[..., None], point, state)  # evaluate the field at finite points only
        finite, (uc, vc, ux, uy, vx, vy) = _current_finite(field, here[..., X], here[..., Y], time)
        water = water & (~sampling | finite)
        if stage == 3:
            break
        k = np.stack(np.broadcast_arrays(*rhs(here[..., PSI], here[..., U], here[..., V], here[..., R],
                                                here[..., DELTA], delta_cmd, uc, vc, ux, uy, vx, vy, constants)),
                     axis=-1)
        step = 0.5 * dt if stage < 2 else dt
        point, time = state + step * k, t + step
    return water


def current_at(field: CurrentField, x, y, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The current ``(u, v)`` [m/s] at the points and whether it is finite; a non-finite current (land, by the
    envs' rule) is returned as still water, ``(0, 0)``, as the land cells of an ocean grid hold."""
    uc, vc = field.velocity(x, y, t)
    finite = np.isfinite(uc) & np.isfinite(vc)
    if not np.all(finite):
        uc, vc = np.where(finite, uc, 0.0), np.where(finite, vc, 0.0)
    return uc, vc, finite


def body_frame(u, v, psi):
    """Inertial ``(u, v)`` in the body frame of heading ``psi``: (forward, port). Elementwise (compiled too)."""
    c, s = np.cos(psi), np.sin(psi)
    return c * u + s * v, -s * u + c * v


def patch_offsets(patch_size: int, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Body-frame offsets (forward, port) [m] of a ``patch_size`` x ``patch_size`` sampling grid."""
    k = (np.arange(patch_size) - 0.5 * (patch_size - 1)) * spacing
    fwd, port = np.meshgrid(k, k, indexing="ij")
    return fwd.ravel(), port.ravel()


def observation_terms(x, y, psi, u, v, r, delta, t, goal_x, goal_y, xmin, xmax, ymin, ymax, current_u, current_v,
                      time_limit, speed_scale: float, max_deflection: float):
    """The 14 entries of :data:`OBS_NAMES` from the state's components and the current at the vehicle.

    Elementwise only, like :func:`auv_current_env.vehicle.rhs`: :func:`observe` calls it on arrays and the
    compiled step on scalars, so both build the observation from this one source.
    """
    diagonal = np.hypot(xmax - xmin, ymax - ymin)
    dx, dy = goal_x - x, goal_y - y
    bearing = np.arctan2(dy, dx) - psi
    cu, cv = body_frame(current_u, current_v, psi)
    return (
        np.hypot(dx, dy) / diagonal,
        np.sin(bearing), np.cos(bearing),
        np.sin(psi), np.cos(psi),
        u / speed_scale, v / speed_scale, r / YAW_RATE_SCALE,
        cu / speed_scale, cv / speed_scale,
        delta / max_deflection,
        t / time_limit,
        2.0 * (x - xmin) / (xmax - xmin) - 1.0,
        2.0 * (y - ymin) / (ymax - ymin) - 1.0,
    )


def observe(state: np.ndarray, t, goal: np.ndarray, field: CurrentField, bounds: np.ndarray,
            time_limit, speed_scale: float, max_deflection: float, patch_size: int,
            patch_spacing: float) -> np.ndarray:
    """Observation vector(s) (float64; the env casts to float32). Layout in :data:`OBS_NAMES`, then the patch.

    The patch holds ``patch_size**2`` current samples on a body-aligned grid centred on the vehicle
    (``patch_spacing`` metres apart), each as (forward, port) components / U0, forward rows first. A non-finite
    current, at the vehicle or in the patch, is observed as still water (:func:`current_at`).
    """
    x, y, psi = state[..., X], state[..., Y], state[..., PSI]
    uc, vc, _ = current_at(field, x, y, t)
    parts = observation_terms(x, y, psi, state[..., U], state[..., V], state[..., R], state[..., DELTA],
                              np.asarray(t, dtype=float), goal[..., 0], goal[..., 1], bounds[..., 0],
                              bounds[..., 1], bounds[..., 2], bounds[..., 3], uc, vc, time_limit, speed_scale,
                              max_deflection)
    obs = np.stack(np.broadcast_arrays(*parts), axis=-1)
    if patch_size:
        fwd, port = patch_offsets(patch_size, patch_spacing)
        c, s = np.cos(psi)[..., None], np.sin(psi)[..., None]
        px = x[..., None] + c * fwd - s * port
        py = y[..., None] + s * fwd + c * port
        pu, pv, _ = current_at(field, px, py, np.asarray(t, dtype=float)[..., None] if np.ndim(t) else t)
        bu, bv = body_frame(pu, pv, psi[..., None])
        patch = np.stack([bu, bv], axis=-1).reshape(state.shape[:-1] + (2 * fwd.size,)) / speed_scale
        obs = np.concatenate([obs, patch], axis=-1)
    return obs


def step_reward(elapsed, distance_before, distance_after, arrived, left, time_limit, time_scale, shaping,
                design_speed, unit):
    """The reward of a step (see the env's Rewards section), on floats or on arrays of a batch alike.

    ``arrived`` and ``left`` are 0.0 / 1.0 (floats or float arrays); ``time_scale`` is the config's
    ``reward_time_scale`` tau [s], ``shaping`` its shaping weight. Written as arithmetic rather than branches,
    so the single env (floats), the numpy batch (arrays) and the compiled batch compute the same bits.
    """
    potential_before = -distance_before / (design_speed * time_scale)
    potential_after = (1.0 - arrived) * (-distance_after / (design_speed * time_scale))  # Phi = 0 at the goal
    reward = -elapsed / time_scale + shaping * (potential_after - potential_before)
    reward = reward - left * leaving_penalty(time_limit, time_scale)
    return reward * unit


def leaving_penalty(time_limit, time_scale):
    """What ending without arriving (leaving the domain, land, a numerical failure) costs, in units of the time
    reward: ``time_limit / tau + 1``, more than any arrival within the time limit. Elementwise (compiled too)."""
    return time_limit / time_scale + 1.0


def step_outcome(flags, landed, time, time_limit, elapsed, distance_before, distance_after, time_scale, shaping,
                 design_speed, unit):
    """Reward, terminated, truncated and reason code of a step of the vector env, elementwise.

    ``flags`` from the control step (0 or one of the ``FLAG_*``), ``landed`` 0.0 / 1.0 (ran aground on a land
    mask). Land, a non-finite current (``FLAG_LAND``) and a failed integration (``FLAG_FAILED``) cost what
    leaving the domain costs. Returns floats (terminated and truncated 0.0 / 1.0, the reason one of the
    ``REASON_*`` codes): arithmetic only, so numpy arrays and the compiled batch share this source.
    """
    arrived = 1.0 * (flags == FLAG_ARRIVED)
    landed = np.maximum(landed, 1.0 * (flags == FLAG_LAND))
    failed = 1.0 * (flags == FLAG_FAILED)
    left = np.maximum(np.maximum(1.0 * (flags == FLAG_LEFT), landed), failed)
    terminated = np.maximum(arrived, left)
    truncated = (1.0 - terminated) * (1.0 * (time >= time_limit - 1e-9))
    reward = step_reward(elapsed, distance_before, distance_after, arrived, left, time_limit, time_scale, shaping,
                         design_speed, unit)
    not_arrived, not_failed, not_landed, not_left = 1.0 - arrived, 1.0 - failed, 1.0 - landed, 1.0 - left
    reason = (REASON_GOAL * arrived + not_arrived * (REASON_NUMERICAL * failed + not_failed * (
        REASON_LAND * landed + not_landed * (REASON_LEFT * left + not_left * REASON_TIME * truncated))))
    return reward, terminated, truncated, reason


def initial_autopilot_state(shape=()) -> tuple[np.ndarray, np.ndarray]:
    """Zero integrator and an unset setpoint filter (it starts at the vehicle's heading)."""
    return np.zeros(shape), np.full(shape, np.nan)


