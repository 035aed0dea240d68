"""The compiled control step of n vehicles: the fast path of the single env (n = 1) and the vector env.

Nothing here is new physics. The kernels run the project's own sources, compiled:

* :func:`auv_current_env.vehicle.rhs`, the R2D4 model, unchanged (it is written with elementwise arithmetic
  for exactly this);
* :func:`auv_current_env.autopilot.pid_command` and :func:`auv_current_env.autopilot.wrap_angle`, compiled
  from their own code objects with ``np`` bound to scalar stand-ins for the handful of numpy functions they
  call (:func:`auv_current_env.compiled.support.compile_with`), so the autopilot has one source too;
* :func:`auv_current_env.simulation.command_from_action`, :func:`auv_current_env.simulation.observation_terms`
  and :func:`auv_current_env.simulation.step_outcome`: the action scaling, the observation, and the reward,
  termination and reason of a step.

The control-step loop (:func:`_step_vehicle`, with :func:`_rk4` and :func:`_current_finite_over_step`) is the
compiled twin of :func:`auv_current_env.simulation.advance` and :func:`auv_current_env.vehicle.rk4_step`, mirrored
line by line rather than shared (the numpy loop masks a batch where this one branches per vehicle): RK4 substeps
with the command held, the autopilot at every substep in heading modes, goal and domain checks with the arrival
time interpolated in the substep, the non-finite rule. ``tests/test_kernels.py`` keeps the two equal (to
rounding, and the whole step bit for bit between the single and the vector env in ``tests/test_vector.py``).
The current fields come from :func:`auv_current_env.compiled.fields.field_at`.

No ``fastmath``: IEEE arithmetic in both paths, so they agree to rounding, and one compiled function serves
the single and the vector env, which therefore agree bit for bit. The arrays' columns are those of
:mod:`auv_current_env.layout`.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit, prange

from auv_current_env import autopilot, simulation, vehicle
from auv_current_env.compiled.fields import field_at, field_eval
from auv_current_env.compiled.support import INLINE, JIT, borrow, compile_with, scalar_numpy
from auv_current_env.layout import (
    CFG_DT,
    CFG_GAINS,
    CFG_INTEGRATOR,
    CFG_MAX_DEFLECTION,
    CFG_MODE,
    CFG_MODEL,
    CFG_MODEL_SCALARS,
    CFG_QUAD_COUNT,
    CFG_RADIUS,
    CFG_SPEED,
    FLAG_ARRIVED,
    FLAG_FAILED,
    FLAG_LAND,
    FLAG_LEFT,
    GEO_TIME_LIMIT,
    SIM_CURRENT,
    SIM_DIST_AFTER,
    SIM_DIST_BEFORE,
    SIM_ELAPSED,
    SIM_INTEGRAL,
    SIM_REFERENCE,
    SIM_TIME,
)
from auv_current_env.runge_kutta import INTEGRATORS, PATH_SAMPLE_SUBSTEPS
from auv_current_env.vehicle import ModelConstants

__all__ = ["PARALLEL_THRESHOLD", "QUAD_TUPLE", "Gains", "pack_config", "step_batch", "step_batch_parallel",
           "step_batch_wide", "step_batch_wide_parallel", "outcome_batch", "observe_batch", "ENTRY_KERNELS",
           "rhs", "wrap_angle", "pid_command", "command_from_action", "observation_terms", "step_outcome"]

# ---------------------------------------------------------------------------------------------------------------
# The project's sources, compiled
# ---------------------------------------------------------------------------------------------------------------

rhs_trig = njit(**INLINE)(vehicle.rhs_trig)


@njit(**INLINE)
def rhs(psi, u, v, r, delta, delta_cmd, uc, vc, ux, uy, vx, vy, c):
    """:func:`auv_current_env.vehicle.rhs` for scalars: its trigonometry, then
    :func:`~auv_current_env.vehicle.rhs_trig`."""
    return rhs_trig(math.cos(psi), math.sin(psi), math.cos(delta), math.sin(delta), u, v, r, delta, delta_cmd, uc, vc,
                    ux, uy, vx, vy, c)
wrap_angle = compile_with(autopilot.wrap_angle, np=scalar_numpy)
pid_command = compile_with(autopilot.pid_command, np=scalar_numpy, wrap_angle=wrap_angle)
command_from_action = compile_with(simulation.command_from_action, np=scalar_numpy, wrap_angle=wrap_angle)
body_frame = njit(**INLINE)(simulation.body_frame)
observation_terms = compile_with(simulation.observation_terms, body_frame=body_frame)
step_reward = compile_with(simulation.step_reward, leaving_penalty=njit(**INLINE)(simulation.leaving_penalty))
step_outcome = compile_with(simulation.step_outcome, step_reward=step_reward)

#: What ``pid_command`` reads of its gains (attribute names of :class:`~auv_current_env.autopilot.PIDGains`).
Gains = namedtuple("Gains", "kp ki kd setpoint_weight max_deflection")

# ---------------------------------------------------------------------------------------------------------------
# The control step
# ---------------------------------------------------------------------------------------------------------------

#: Smallest batch for which ``parallel=True`` uses the prange kernel (below it threads cost more than they give).
PARALLEL_THRESHOLD = 128


#: Cross-flow strips the fast kernels hold in registers (tuples); more (``crossflow_nodes > 8``) run from arrays.
QUAD_TUPLE = 8


def pack_config(action_mode: str, physics_dt: float, goal_radius: float, params: vehicle.R2D4Params,
                gains: autopilot.PIDGains, integrator: str = "rk4") -> np.ndarray:
    """The flat configuration vector of the kernels.

    The cross-flow stations and weights are padded with zeros to :data:`QUAD_TUPLE`: a strip of zero weight
    adds exactly zero force and moment, so the padded sum has the same bits.
    """
    c = params.constants()
    head = [float(simulation.ACTION_MODES.index(action_mode)), float(physics_dt), float(goal_radius),
            float(params.design_speed), float(params.max_deflection),
            gains.kp, gains.ki, gains.kd, gains.setpoint_weight, gains.max_deflection,
            float(INTEGRATORS.index(integrator))]
    assert len(head) == CFG_MODEL
    scalars = [float(value) for value in c[:CFG_MODEL_SCALARS]]
    pad = [0.0] * max(0, QUAD_TUPLE - len(c.quad_x))
    stations, weights = list(c.quad_x) + pad, list(c.quad_w) + pad
    return np.array(head + scalars + [float(len(stations))] + stations + weights, dtype=float)


@njit(**INLINE)
def _model(cfg, quad_x, quad_w):
    """The model constants: the scalars at ``cfg[CFG_MODEL:CFG_QUAD_COUNT]`` in :class:`ModelConstants`' field
    order (as :func:`pack_config` writes them; the one reader of their positions), and the strips given."""
    m = CFG_MODEL
    return ModelConstants(cfg[m], cfg[m + 1], cfg[m + 2], cfg[m + 3], cfg[m + 4], cfg[m + 5], cfg[m + 6],
                          cfg[m + 7], cfg[m + 8], cfg[m + 9], cfg[m + 10], cfg[m + 11], cfg[m + 12], cfg[m + 13],
                          cfg[m + 14], cfg[m + 15], cfg[m + 16], quad_x, quad_w)


@njit(**INLINE)
def _model_arrays(cfg):
    """The model constants with the strips as arrays (any number of them)."""
    nq = int(cfg[CFG_QUAD_COUNT])
    q = CFG_QUAD_COUNT + 1
    return _model(cfg, cfg[q:q + nq], cfg[q + nq:q + 2 * nq])


@njit(**INLINE)
def _model_tuples(cfg):
    """The model constants with :data:`QUAD_TUPLE` strips as tuples, which numba keeps in registers in the loop
    (``docs/benchmarks.md``: the cost of arrays instead)."""
    q = CFG_QUAD_COUNT + 1
    w = q + QUAD_TUPLE
    return _model(cfg, (cfg[q], cfg[q + 1], cfg[q + 2], cfg[q + 3], cfg[q + 4], cfg[q + 5], cfg[q + 6], cfg[q + 7]),
                  (cfg[w], cfg[w + 1], cfg[w + 2], cfg[w + 3], cfg[w + 4], cfg[w + 5], cfg[w + 6], cfg[w + 7]))


@njit(**INLINE)
def _gains(cfg):
    g = CFG_GAINS
    return Gains(cfg[g], cfg[g + 1], cfg[g + 2], cfg[g + 3], cfg[g + 4])


@njit(**INLINE)
def _derivative(x, y, psi, u, v, r, delta, command, t, c, kinds, params, count, blob):
    """``vehicle.derivative`` for one vehicle."""
    uc, vc, ux, uy, vx, vy = field_at(kinds, params, count, blob, x, y, t)
    return rhs(psi, u, v, r, delta, command, uc, vc, ux, uy, vx, vy, c)


@njit(**INLINE)
def _rk4(s0, s1, s2, s3, s4, s5, s6, command, t, dt, c, kinds, params, count, blob):
    """``vehicle.rk4_step`` for one vehicle, in the same order of operations (stages in a loop, so the
    derivative is inlined once)."""
    h = 0.5 * dt
    y0, y1, y2, y3, y4, y5, y6, time = s0, s1, s2, s3, s4, s5, s6, t
    a0 = a1 = a2 = a3 = a4 = a5 = a6 = 0.0
    for stage in range(4):
        k0, k1, k2, k3, k4, k5, k6 = _derivative(y0, y1, y2, y3, y4, y5, y6, command, time, c, kinds, params,
                                                 count, blob)
        if stage == 0:
            a0, a1, a2, a3, a4, a5, a6 = k0, k1, k2, k3, k4, k5, k6
        elif stage == 3:
            a0, a1, a2, a3, a4, a5, a6 = a0 + k0, a1 + k1, a2 + k2, a3 + k3, a4 + k4, a5 + k5, a6 + k6
        else:
            a0, a1, a2, a3 = a0 + 2.0 * k0, a1 + 2.0 * k1, a2 + 2.0 * k2, a3 + 2.0 * k3
            a4, a5, a6 = a4 + 2.0 * k4, a5 + 2.0 * k5, a6 + 2.0 * k6
        step = h if stage < 2 else dt  # k2 and k3 are taken half-way, k4 at the end
        time = t + step
        y0, y1, y2, y3, y4, y5, y6 = (s0 + step * k0, s1 + step * k1, s2 + step * k2, s3 + step * k3,
                                      s4 + step * k4, s5 + step * k5, s6 + step * k6)
    w = dt / 6.0
    return (s0 + w * a0, s1 + w * a1, s2 + w * a2, s3 + w * a3, s4 + w * a4, s5 + w * a5, s6 + w * a6)


@njit(**INLINE)
def _path_derivative(x, y, cos_psi, sin_psi, u, v, r, delta, cos_d, sin_d, command, c, f, g):
    """The model's derivative with the current extrapolated from the last sample along the path (``"rk3-path"``),
    given the cosine and sine of the heading and the deflection.

    ``f`` is the sample ``(x0, y0, u, v, du/dx, du/dy, dv/dx, dv/dy)`` and ``g`` the gradient's change per metre
    along the unit direction ``(ex, ey)`` of the last sampled displacement, ``(dux, duy, dvx, dvy, ex, ey)``: with
    ``s`` the distance from the sample along that direction and ``d`` the displacement, the gradient is
    ``G + g s`` and the current ``V + (G + g s / 2) d``, second order along the path (the path turns little
    between two samples 0.2 s apart)."""
    dx, dy = x - f[0], y - f[1]
    s = dx * g[4] + dy * g[5]
    ux, uy, vx, vy = f[4] + g[0] * s, f[5] + g[1] * s, f[6] + g[2] * s, f[7] + g[3] * s
    hs = 0.5 * s
    uc = f[2] + (f[4] + hs * g[0]) * dx + (f[5] + hs * g[1]) * dy
    vc = f[3] + (f[6] + hs * g[2]) * dx + (f[7] + hs * g[3]) * dy
    return rhs_trig(cos_psi, sin_psi, cos_d, sin_d, u, v, r, delta, command, uc, vc, ux, uy, vx, vy, c)


#: The index of ``"rk3-path"`` in ``runge_kutta.INTEGRATORS``, as :func:`pack_config` writes it.
_RK3_PATH = INTEGRATORS.index("rk3-path")

#: ``"rk3-path"`` turns the stage's cosine and sine by angle addition, with the turn's own from their Taylor
#: series, up to this turn [rad] (beyond it, it evaluates them): the series' remainders are below 1e-15 there.
TURN_SERIES_BELOW = 0.05


@njit(**INLINE)
def _turned(angle, cos_a, sin_a, turn):
    """``(cos, sin)`` of ``angle + turn`` from those of ``angle``: angle addition, the turn's cosine and sine from
    their series to ``turn^6`` and ``turn^7`` when ``|turn| <= TURN_SERIES_BELOW`` (4 stages of a 0.1 s substep
    turn the heading by a few milliradians), else evaluated."""
    if abs(turn) > TURN_SERIES_BELOW:
        return math.cos(angle + turn), math.sin(angle + turn)
    q = turn * turn
    cos_t = 1.0 - q * (0.5 - q * (1.0 / 24.0 - q * (1.0 / 720.0)))
    sin_t = turn * (1.0 - q * (1.0 / 6.0 - q * (1.0 / 120.0 - q * (1.0 / 5040.0))))
    return cos_a * cos_t - sin_a * sin_t, sin_a * cos_t + cos_a * sin_t


@njit(**INLINE)
def _rk3_path(s0, s1, s2, s3, s4, s5, s6, command, dt, c, f, g):
    """One substep of Kutta's third-order method on :func:`_path_derivative`:
    ``y + dt / 6 (k1 + 4 k2 + k3)`` with ``k2`` at ``y + dt / 2 k1`` and ``k3`` at ``y + dt (2 k2 - k1)``; the
    heading's and deflection's cosine and sine evaluated at the first stage and turned to the others
    (:func:`_turned`)."""
    cp, sp, cd, sd = math.cos(s2), math.sin(s2), math.cos(s6), math.sin(s6)
    k0, k1, k2, k3, k4, k5, k6 = _path_derivative(s0, s1, cp, sp, s3, s4, s5, s6, cd, sd, command, c, f, g)
    h = 0.5 * dt
    cp1, sp1 = _turned(s2, cp, sp, h * k2)
    cd1, sd1 = _turned(s6, cd, sd, h * k6)
    m0, m1, m2, m3, m4, m5, m6 = _path_derivative(s0 + h * k0, s1 + h * k1, cp1, sp1, s3 + h * k3, s4 + h * k4,
                                                  s5 + h * k5, s6 + h * k6, cd1, sd1, command, c, f, g)
    cp2, sp2 = _turned(s2, cp, sp, dt * (2.0 * m2 - k2))
    cd2, sd2 = _turned(s6, cd, sd, dt * (2.0 * m6 - k6))
    n0, n1, n2, n3, n4, n5, n6 = _path_derivative(
        s0 + dt * (2.0 * m0 - k0), s1 + dt * (2.0 * m1 - k1), cp2, sp2, s3 + dt * (2.0 * m3 - k3),
        s4 + dt * (2.0 * m4 - k4), s5 + dt * (2.0 * m5 - k5), s6 + dt * (2.0 * m6 - k6), cd2, sd2, command, c, f, g)
    w = dt / 6.0
    return (s0 + w * (k0 + 4.0 * m0 + n0), s1 + w * (k1 + 4.0 * m1 + n1), s2 + w * (k2 + 4.0 * m2 + n2),
            s3 + w * (k3 + 4.0 * m3 + n3), s4 + w * (k4 + 4.0 * m4 + n4), s5 + w * (k5 + 4.0 * m5 + n5),
            s6 + w * (k6 + 4.0 * m6 + n6))


@njit(**INLINE)
def _path_sample(x, y, psi, u, v, t, kinds, params, count, blob, f, g, first, ahead):
    """Sample the current at the vehicle into ``f`` and update the along-path change ``g`` (``"rk3-path"``).

    At the first sample of a control step (``first``) the change comes from a second sample ``ahead`` seconds
    ahead along the ground velocity; later ones from the displacement since the previous sample. Returns whether
    the sample was finite (a non-finite one is land: the caller stops the vehicle as the RK4 step would)."""
    uc, vc, ux, uy, vx, vy = field_at(kinds, params, count, blob, x, y, t)
    if not _finite7(uc, vc, ux, uy, vx, vy, 0.0):
        return False
    if first:
        cos_psi, sin_psi = math.cos(psi), math.sin(psi)
        px = x + ahead * (cos_psi * u - sin_psi * v + uc)
        py = y + ahead * (sin_psi * u + cos_psi * v + vc)
        qu, qv, qux, quy, qvx, qvy = field_at(kinds, params, count, blob, px, py, t)
        ex, ey = px - x, py - y
        dux, duy, dvx, dvy = qux - ux, quy - uy, qvx - vx, qvy - vy
    else:
        ex, ey = x - f[0], y - f[1]
        dux, duy, dvx, dvy = ux - f[4], uy - f[5], vx - f[6], vy - f[7]
    length = math.hypot(ex, ey)
    if length > 0.0 and _finite7(dux, duy, dvx, dvy, 0.0, 0.0, 0.0):
        inv = 1.0 / length
        g[0], g[1], g[2], g[3], g[4], g[5] = dux * inv, duy * inv, dvx * inv, dvy * inv, ex * inv, ey * inv
    else:  # no displacement (or nothing ahead to compare with): first order
        g[0] = g[1] = g[2] = g[3] = g[4] = g[5] = 0.0
    f[0], f[1], f[2], f[3], f[4], f[5], f[6], f[7] = x, y, uc, vc, ux, uy, vx, vy
    return True


@njit(**INLINE)
def _finite7(a, b, c, d, e, f, g):
    """All seven finite: ``x - x`` is 0 for a finite x and NaN for inf or NaN (one branch for the state)."""
    return (a - a) + (b - b) + (c - c) + (d - d) + (e - e) + (f - f) + (g - g) == 0.0


@njit(**JIT)
def _current_finite_over_step(s0, s1, s2, s3, s4, s5, s6, command, t, dt, c, kinds, params, count, blob):
    """``simulation.current_finite_over_step`` for one vehicle: whether the current (velocity and gradient) was
    finite at every point one :func:`_rk4` substep samples, up to the first stage point that is itself
    non-finite. Compiled apart (not inlined): it runs only after a substep gave a non-finite state."""
    y0, y1, y2, y3, y4, y5, y6, time = s0, s1, s2, s3, s4, s5, s6, t
    for stage in range(4):
        if not _finite7(y0, y1, y2, y3, y4, y5, y6):
            return True  # the state failed first: nothing more to say about the current
        uc, vc, ux, uy, vx, vy = field_at(kinds, params, count, blob, y0, y1, time)
        if not _finite7(uc, vc, ux, uy, vx, vy, 0.0):
            return False
        if stage == 3:
            break
        k0, k1, k2, k3, k4, k5, k6 = rhs(y2, y3, y4, y5, y6, command, uc, vc, ux, uy, vx, vy, c)
        step = 0.5 * dt if stage < 2 else dt
        time = t + step
        y0, y1, y2, y3, y4, y5, y6 = (s0 + step * k0, s1 + step * k1, s2 + step * k2, s3 + step * k3,
                                      s4 + step * k4, s5 + step * k5, s6 + step * k6)
    return True


@njit(**INLINE)
def _observe_vehicle(i, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs):
    """Current at vehicle ``i`` and its distance to the goal into ``sim``, its observation into ``obs[i]``
    (clipped, float32). A non-finite current is observed (and stored) as still water, as
    ``simulation.current_at`` does; returns whether the current at the vehicle was finite."""
    s = sim[i]
    g = geo[i]
    x, y, psi, t = s[0], s[1], s[2], s[SIM_TIME]
    speed = cfg[CFG_SPEED]
    uc, vc, _, _, _, _ = field_at(kinds[i], params[i], counts[i], blob, x, y, t)
    water = (uc - uc) + (vc - vc) == 0.0
    if not water:
        uc = 0.0
        vc = 0.0
    s[SIM_CURRENT] = uc
    s[SIM_CURRENT + 1] = vc
    s[SIM_DIST_AFTER] = math.hypot(x - g[0], y - g[1])
    terms = observation_terms(x, y, psi, s[3], s[4], s[5], s[6], t, g[0], g[1], g[2], g[3], g[4], g[5], uc, vc,
                              g[GEO_TIME_LIMIT], speed, cfg[CFG_MAX_DEFLECTION])
    row = obs[i]
    low, high = obs_bounds[0], obs_bounds[1]
    k = 0
    for value in terms:
        row[k] = min(max(value, low[k]), high[k]) if value == value else value
        k += 1
    if patch.shape[1]:
        cos_psi, sin_psi = math.cos(psi), math.sin(psi)
        for j in range(patch.shape[1]):
            fwd, port = patch[0, j], patch[1, j]
            pu, pv, _, _, _, _ = field_at(kinds[i], params[i], counts[i], blob, x + cos_psi * fwd - sin_psi * port,
                                           y + sin_psi * fwd + cos_psi * port, t)
            if (pu - pu) + (pv - pv) != 0.0:  # NaN too: a non-finite sample is still water
                pu = 0.0
                pv = 0.0
            bu, bv = body_frame(pu, pv, psi)
            for value in (bu / speed, bv / speed):
                row[k] = min(max(value, low[k]), high[k]) if value == value else value
                k += 1
    return water


@njit(**INLINE)
def _goal_or_outside(x, y, nx, ny, gx, gy, radius, xmin, xmax, ymin, ymax):
    """``(hit, outside, fraction)`` of a substep from ``(x, y)`` to ``(nx, ny)``: whether it reached the goal circle
    or left the bounds, and the fraction of the substep flown (less than 1 only at a hit), as
    ``simulation.advance`` finds them (distances only at a hit)."""
    ex, ey = nx - gx, ny - gy
    hit = ex * ex + ey * ey <= radius * radius
    outside = (not hit) and (nx < xmin or nx > xmax or ny < ymin or ny > ymax)
    fraction = 1.0
    if hit:
        dist, new_dist = math.hypot(x - gx, y - gy), math.hypot(ex, ey)
        fraction = min(max((dist - radius) / max(dist - new_dist, 1e-12), 0.0), 1.0)
    return hit, outside, fraction


@njit(**INLINE)
def _substep(path, j, s0, s1, s2, s3, s4, s5, s6, command, t, dt, c, kinds, params, count, blob, sample, change):
    """Substep ``j`` of a control step with the configured integrator: ``(water, *new_state)``, ``water`` False
    when ``"rk3-path"``'s current sample is not finite (land; the state is then the old one)."""
    if path:
        if j % PATH_SAMPLE_SUBSTEPS == 0 and not _path_sample(s0, s1, s2, s3, s4, t, kinds, params, count, blob,
                                                              sample, change, j == 0, PATH_SAMPLE_SUBSTEPS * dt):
            return False, s0, s1, s2, s3, s4, s5, s6
        n0, n1, n2, n3, n4, n5, n6 = _rk3_path(s0, s1, s2, s3, s4, s5, s6, command, dt, c, sample, change)
    else:
        n0, n1, n2, n3, n4, n5, n6 = _rk4(s0, s1, s2, s3, s4, s5, s6, command, t, dt, c, kinds, params, count, blob)
    return True, n0, n1, n2, n3, n4, n5, n6


@njit(**INLINE)
def _step_vehicle(i, c, actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs,
                  flags):
    """One control step of vehicle ``i``: ``simulation.advance`` for one vehicle, then its observation."""
    n_sub = substeps[i]
    if n_sub <= 0:
        return
    s = sim[i]
    g = geo[i]
    gains = _gains(cfg)
    kinds_i, params_i, count = kinds[i], params[i], counts[i]
    dt, radius = cfg[CFG_DT], cfg[CFG_RADIUS]
    mode = int(cfg[CFG_MODE])
    s0, s1, s2, s3, s4, s5, s6 = s[0], s[1], s[2], s[3], s[4], s[5], s[6]
    integral, reference, t = s[SIM_INTEGRAL], s[SIM_REFERENCE], s[SIM_TIME]
    gx, gy, xmin, xmax, ymin, ymax = g[0], g[1], g[2], g[3], g[4], g[5]
    command = command_from_action(actions[i], mode, s0, s1, gx, gy, cfg[CFG_MAX_DEFLECTION])
    s[SIM_DIST_BEFORE] = math.hypot(s0 - gx, s1 - gy)
    elapsed = 0.0
    arrived = False
    left = False
    stopped = 0  # FLAG_LAND or FLAG_FAILED: a substep would have made the state non-finite (not taken)
    path = int(cfg[CFG_INTEGRATOR]) == _RK3_PATH   # else RK4
    # the last current sample and its along-path change (_path_sample)
    sample, change = np.empty(8 if path else 0), np.empty(6 if path else 0)
    for j in range(n_sub):
        if arrived or left:
            break
        if mode != 0:
            deflection_cmd, new_integral, new_reference = pid_command(command, s2, s5, integral, reference, dt,
                                                                      gains)
        else:
            deflection_cmd, new_integral, new_reference = command, integral, reference
        water, n0, n1, n2, n3, n4, n5, n6 = _substep(path, j, s0, s1, s2, s3, s4, s5, s6, deflection_cmd, t + elapsed,
                                                     dt, c, kinds_i, params_i, count, blob, sample, change)
        if not water:
            stopped = FLAG_LAND
            break
        if not _finite7(n0, n1, n2, n3, n4, n5, n6):
            water = _current_finite_over_step(s0, s1, s2, s3, s4, s5, s6, deflection_cmd, t + elapsed, dt, c,
                                              kinds_i, params_i, count, blob)
            stopped = FLAG_FAILED if water else FLAG_LAND
            break
        integral, reference = new_integral, new_reference
        hit, outside, fraction = _goal_or_outside(s0, s1, n0, n1, gx, gy, radius, xmin, xmax, ymin, ymax)
        elapsed = elapsed + fraction * dt
        s0, s1, s2, s3, s4, s5, s6 = n0, n1, n2, n3, n4, n5, n6
        arrived = arrived or hit
        left = left or outside
    s[0], s[1], s[2], s[3], s[4], s[5], s[6] = s0, s1, s2, s3, s4, s5, s6
    s[SIM_INTEGRAL], s[SIM_REFERENCE] = integral, reference
    s[SIM_TIME] = t + elapsed
    s[SIM_ELAPSED] = elapsed
    flags[i] = (FLAG_ARRIVED if arrived else 0) | (FLAG_LEFT if left else 0) | stopped
    water = _observe_vehicle(i, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs)
    if not water and flags[i] == 0:
        flags[i] = FLAG_LAND  # a non-finite current at the vehicle is land


@njit(**JIT)
def _step_range(lo, hi, c, actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs,
                flags):
    actions, substeps, sim, geo, cfg = borrow(actions), borrow(substeps), borrow(sim), borrow(geo), borrow(cfg)
    kinds, params, counts, blob, patch = borrow(kinds), borrow(params), borrow(counts), borrow(blob), borrow(patch)
    obs_bounds, obs, flags = borrow(obs_bounds), borrow(obs), borrow(flags)
    for i in range(lo, hi):
        _step_vehicle(i, c, actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs,
                      flags)


@njit(**JIT)
def _step_range_tuples(lo, hi, actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs,
                       flags):
    _step_range(lo, hi, _model_tuples(cfg), actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch,
                obs_bounds, obs, flags)


@njit(**JIT)
def _step_range_arrays(lo, hi, actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs,
                       flags):
    _step_range(lo, hi, _model_arrays(cfg), actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch,
                obs_bounds, obs, flags)


_CHUNK = 16


@njit(**JIT)
def step_batch(actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs, flags):
    """One control step of every vehicle with ``substeps[i] > 0``, one after another.

    ``cfg`` from :func:`pack_config` with at most :data:`QUAD_TUPLE` strips; see :func:`step_batch_wide`.
    """
    _step_range_tuples(0, actions.shape[0], actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch,
                       obs_bounds, obs, flags)


@njit(parallel=True, **JIT)
def step_batch_parallel(actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs,
                        flags):
    """:func:`step_batch` over all cores, in chunks; every vehicle runs the same compiled code, so the results
    do not depend on the thread."""
    n = actions.shape[0]
    for chunk in prange((n + _CHUNK - 1) // _CHUNK):
        _step_range_tuples(chunk * _CHUNK, min(n, (chunk + 1) * _CHUNK), actions, substeps, sim, geo, cfg, kinds,
                           params, counts, blob, patch, obs_bounds, obs, flags)


@njit(**JIT)
def step_batch_wide(actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs, flags):
    """:func:`step_batch` for more than :data:`QUAD_TUPLE` cross-flow strips (compiled only if used)."""
    _step_range_arrays(0, actions.shape[0], actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch,
                       obs_bounds, obs, flags)


@njit(parallel=True, **JIT)
def step_batch_wide_parallel(actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs,
                             flags):
    """:func:`step_batch_parallel` for more than :data:`QUAD_TUPLE` cross-flow strips."""
    n = actions.shape[0]
    for chunk in prange((n + _CHUNK - 1) // _CHUNK):
        _step_range_arrays(chunk * _CHUNK, min(n, (chunk + 1) * _CHUNK), actions, substeps, sim, geo, cfg, kinds,
                           params, counts, blob, patch, obs_bounds, obs, flags)


@njit(**JIT)
def outcome_batch(flags, landed, skip, sim, geo, time_scale, shaping, design_speed, unit, reward, terminated,
                  truncated, reasons):
    """:func:`auv_current_env.simulation.step_outcome` of every vehicle after :func:`step_batch` (its time limit
    from ``geo``); the vehicles in ``skip`` (reset this step) get reward 0, not terminated or truncated, reason 0."""
    flags, landed, skip, sim, geo = borrow(flags), borrow(landed), borrow(skip), borrow(sim), borrow(geo)
    reward, terminated, truncated, reasons = borrow(reward), borrow(terminated), borrow(truncated), \
        borrow(reasons)
    for i in range(flags.shape[0]):
        if skip[i]:
            reward[i], terminated[i], truncated[i], reasons[i] = 0.0, False, False, 0
            continue
        s = sim[i]
        r, te, tr, why = step_outcome(flags[i], landed[i], s[SIM_TIME], geo[i, GEO_TIME_LIMIT], s[SIM_ELAPSED],
                                      s[SIM_DIST_BEFORE], s[SIM_DIST_AFTER], time_scale, shaping, design_speed,
                                      unit)
        reward[i], terminated[i], truncated[i], reasons[i] = r, te != 0.0, tr != 0.0, int(why)


@njit(**JIT)
def observe_batch(mask, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs):
    """Observation (and current at the vehicle) of every vehicle with ``mask[i]``."""
    mask, sim, geo, cfg, kinds = borrow(mask), borrow(sim), borrow(geo), borrow(cfg), borrow(kinds)
    params, counts, blob, patch = borrow(params), borrow(counts), borrow(blob), borrow(patch)
    obs_bounds, obs = borrow(obs_bounds), borrow(obs)
    for i in range(mask.shape[0]):
        if mask[i]:
            _observe_vehicle(i, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs)


#: The kernels the envs call first; the ones they call are compiled with them (``support.needs_compiling``).
ENTRY_KERNELS = (step_batch, observe_batch, outcome_batch, field_eval)
