"""Minimum-time (fuel-optimal at fixed throttle) reference for a vehicle crossing a known current field.

The model is the seed paper's kinematics (2.1) with the heading as the control::

    dx/dt = U0 cos(psi) + u_c(x, y, t)                                                   (2.1a)
    dy/dt = U0 sin(psi) + v_c(x, y, t)                                                   (2.1b)

and every minimum-time path is an extremal of the optimal heading ODE (2.21) (Zermelo's navigation formula,
Bryson & Ho Sec. 2.7)::

    dpsi/dt = sin^2(psi) dv/dx + (du/dx - dv/dy) sin(psi) cos(psi) - cos^2(psi) du/dy     (2.21)

The paper derives (2.21) through H = 0 along the path (2.18), which needs a steady field; but (2.21) follows
from the costate equations (2.11) and the stationarity condition (2.12) alone (psi is the direction of
-lambda, and d/dt atan2(lambda_y, lambda_x) with (2.11) gives (2.21) whatever the scale of lambda), so it
holds for time-varying fields too: there H = 0 only at the final time (2.16) and fixes the unused scale of
lambda. The extremals are therefore the one-parameter family psi0 -> path; the minimum-time path is the
fastest of them that reaches the goal. :func:`solve_min_time` finds it.

Method "extremals" (default)
    1. Horizon: the arrival time of a reference navigation in the same field bounds the optimum,
       t* <= t_ref (the AREN argument, paper Sec. III-B). See :func:`solve_min_time` for the rule.
    2. Sweep: all initial headings at the paper's 0.5 deg resolution are integrated at once (one fixed-step
       RK4 on arrays of shape (N,)), and for each the closest approach to the goal within the horizon is found
       to sub-step accuracy (cubic Hermite interpolation of the RK4 steps, which uses the derivatives already
       computed, then a parabola through the squared distance).
    3. Polish: every local minimum of the miss distance over psi0 is refined to an exact hit by Newton's
       method on position(T; psi0) = goal for (psi0, T); the columns of the Jacobian are the end velocity
       (d position / dT, exact) and a forward difference in psi0, all candidates in one scipy DOP853
       integration per iteration, in normalised time s = t / T so every candidate ends at its own T. A cheap
       phase (rtol 1e-6) brings each candidate within 1e-4 |goal - start|, the accurate phase (``rtol``,
       1e-10 by default, 1e-12 on gridded fields) to 0.01 ``hit_tol``; that converged accurate integration is
       the verified path.
    4. Refinement: headings are inserted between neighbours whose closest-approach points lie far apart
       where a hit may hide unpolished (the signed miss changes sign between them, or a minimum that did not
       converge borders a guess that never closes in on the goal), and the new minima are polished.
    5. The fastest hit (miss below ``hit_tol``) whose path stays in valid water is returned; every hit is
       listed in ``candidates``, sorted by time.

With land (``valid`` given, or a field that marks land): :mod:`baselines.land` first finds the fastest route on
a grid (its flown time is the horizon and the certificate's upper ``bound``, a relaxed grid gives a
``lower_bound``), the extremal search above runs as it is, then the coast-hugging route (free extremals joined
by coast-following arcs) is polished within the grid route's class when no free hit stays in water, or the grid
route is faster than the best one, or it runs along a coast; the fastest of them is returned with its
certificate in ``diagnostics["land"]`` (see :func:`solve_min_time` and ``docs/land.md``). Without land nothing
of this runs: every open-water result is the same to the bit.

Method "aren"
    The paper's own procedure, for comparison: the same sweep at a fixed resolution, no refinement, no
    polish; the guess of least miss is reported with its closest-approach time (status "aren": it is not a
    verified hit, its ``miss`` says how close it came).

Compiled path: for a field with a compiled kernel (:func:`auv_current_env.currents.kernel_components`: every
built-in field but FunctionField) the sweep, the polish's integrations and the end velocities run in
:mod:`auv_current_env._kernels` (the kernels' own scalar field code; scipy's DOP853 algorithm, tableau and
dense output compiled), ~100x faster on gridded fields; everything else (the reference navigation, the closest
approach, Newton, the land check) is this module's numpy code. The compiled code is imported and compiled on
first use, and cached. ``compiled=False`` (or ``AUV_CURRENT_ENV_NUMPY=1``) runs numpy throughout.

Analytic references: :func:`shear_analytic` (the shear current (5.1) and its solution (5.2), Bryson & Ho)
and :func:`uniform_analytic` (a uniform current, where (2.21) gives a constant heading (5.4)).

Angles are radians; headings of a solution are reported in [0, 2 pi) (the paper's 0..360 deg reading), the
sampled ``psi`` of a path is continuous (not wrapped), starting at the initial heading.
"""

from __future__ import annotations

import functools
import math
import os
import time as _time
import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from baselines.guidance import pn_heading, tracking_heading, wrap_2pi

__all__ = [
    "Candidate",
    "OptimalSolution",
    "AnalyticSolution",
    "zermelo_rhs",
    "pn_arrival_time",
    "tracking_arrival_time",
    "solve_min_time",
    "refine_extremal",
    "shear_analytic",
    "shear_extremals",
    "uniform_analytic",
    "GRIDDED_RTOL",
    "WorkLimitError",
]

TWO_PI = 2.0 * np.pi

# --------------------------------------------------------------------------------------------------------------
# validation helpers


def _number(value) -> bool:
    """A real number: not a bool, a string or bytes (``float("1.5")`` and ``float(True)`` would pass)."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _vec2(value, name: str) -> np.ndarray:
    try:
        raw = np.asarray(value)
        a = np.asarray(value, dtype=float) if raw.dtype.kind in "iuf" else None
    except (TypeError, ValueError, OverflowError):
        a = None
    if a is None or a.shape != (2,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be two finite numbers (x, y) in m, got {value!r}")
    return a


def _positive(value, name: str, unit: str) -> float:
    try:
        v = float(value) if _number(value) else math.nan
    except (TypeError, ValueError, OverflowError):
        v = math.nan
    if not (np.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be a positive finite number [{unit}], got {value!r}")
    return v


def _finite(value, name: str) -> float:
    try:
        v = float(value) if _number(value) else math.nan
    except (TypeError, ValueError, OverflowError):
        v = math.nan
    if not np.isfinite(v):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return v


class WorkLimitError(ValueError):
    """The solver or a reference navigation would exceed its bound on work (a step that stalls next to a
    singularity of the field, or more sweep steps than :data:`MAX_SWEEP_STEPS`)."""


#: The most fixed RK4 steps of one sweep (horizon / sweep_dt).
MAX_SWEEP_STEPS = 200_000
#: A reference navigation's step below this fraction of its nominal ``dt`` counts as stalled (WorkLimitError).
STALL_FRACTION = 1e-9
#: Time resolution: ``spacing(|t0| + horizon) * speed`` must stay within this fraction of ``hit_tol``.
TIME_RESOLUTION = 0.01


def _check_field(field_) -> None:
    if not (callable(getattr(field_, "velocity", None)) and callable(getattr(field_, "gradient", None))):
        raise TypeError(f"field must be a current field with velocity(x, y, t) and gradient(x, y, t), "
                        f"got {field_!r}")


def _clean(v: Any) -> Any:
    """JSON-friendly: numpy scalars to float, non-finite floats to None."""
    if isinstance(v, (np.floating, float)):
        v = float(v)
        return v if math.isfinite(v) else None
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, np.ndarray):
        return [_clean(x) for x in v.tolist()]
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    return v


def _deg(a: float) -> float:
    return float(np.rad2deg(a)) if np.isfinite(a) else float("nan")


# --------------------------------------------------------------------------------------------------------------
# dynamics


def zermelo_rhs(field_, x, y, psi, t, speed: float):
    """Right-hand side of the kinematics (2.1) and the optimal heading ODE (2.21).

    Returns ``(dx/dt, dy/dt, dpsi/dt)`` for state arrays ``x, y, psi`` of any matching shape at time ``t``.
    """
    u, v = field_.velocity(x, y, t)
    ux, uy, vx, vy = field_.gradient(x, y, t)
    c = np.cos(psi)
    s = np.sin(psi)
    dx = speed * c + u  # (2.1a)
    dy = speed * s + v  # (2.1b)
    dpsi = s * s * vx + (ux - vy) * s * c - c * c * uy  # (2.21)
    return dx, dy, dpsi


def _kernels_enabled() -> bool:
    """The switch of :func:`auv_current_env.env.kernels_enabled` (``AUV_CURRENT_ENV_NUMPY=1``: numpy only), read
    here without importing the env."""
    return os.environ.get("AUV_CURRENT_ENV_NUMPY", "") in ("", "0")


class _Dynamics:
    """(2.1) + (2.21) in one field at one speed, on the numpy path (any field): the right-hand side on arrays,
    the fixed-step RK4 of the sweep, and the accurate DOP853 integration of the polish (scipy's solve_ivp)."""

    compiled = False

    def __init__(self, field_, speed: float):
        self.field = field_
        self.speed = speed
        self.smooth = not _has_gridded_term(field_)  # a gridded field is only C2 across its cell boundaries

    def velocity(self, x, y, t):
        return self.field.velocity(x, y, t)

    def flow(self, x, y, t):
        """Velocity and gradient: ``(u, v, du/dx, du/dy, dv/dx, dv/dy)``."""
        return (*self.field.velocity(x, y, t), *self.field.gradient(x, y, t))

    def rhs(self, x, y, psi, t):
        return zermelo_rhs(self.field, x, y, psi, t, self.speed)

    def sweep(self, start_rel, psi0, t0, h, n_steps, origin):
        """RK4 from ``start_rel`` (relative to ``origin``) for every heading of ``psi0``: position, heading and
        ground velocity at every step, each ``(n_steps + 1, N)``."""
        n = psi0.size
        X = np.empty((n_steps + 1, n))
        Y = np.empty_like(X)
        VX = np.empty_like(X)
        VY = np.empty_like(X)
        P = np.empty_like(X)
        ox, oy = origin

        def rhs(x, y, p, t):
            return self.rhs(x + ox, y + oy, p, t)

        x = np.full(n, start_rel[0])
        y = np.full(n, start_rel[1])
        p = np.asarray(psi0, dtype=float).copy()
        k1 = rhs(x, y, p, t0)
        for i in range(n_steps):
            X[i], Y[i], P[i], VX[i], VY[i] = x, y, p, k1[0], k1[1]
            t = t0 + i * h
            k2 = rhs(x + 0.5 * h * k1[0], y + 0.5 * h * k1[1], p + 0.5 * h * k1[2], t + 0.5 * h)
            k3 = rhs(x + 0.5 * h * k2[0], y + 0.5 * h * k2[1], p + 0.5 * h * k2[2], t + 0.5 * h)
            k4 = rhs(x + h * k3[0], y + h * k3[1], p + h * k3[2], t + h)
            x = x + h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
            y = y + h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
            p = p + h / 6.0 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
            k1 = rhs(x, y, p, t + h)
        X[n_steps], Y[n_steps], P[n_steps], VX[n_steps], VY[n_steps] = x, y, p, k1[0], k1[1]
        return X, Y, P, VX, VY

    def integrate(self, start, psi0, T, t0, rtol, atol_pos, dense):
        """DOP853 of all ``(psi0[j], T[j])`` at once in normalised time s = (t - t0) / T_j in [0, 1]; the
        result has ``y`` (3m, steps + 1: x rows, then y, then psi) and, when ``dense``, ``sol(s)``."""
        m = psi0.size
        z0 = np.concatenate([np.full(m, start[0]), np.full(m, start[1]), psi0])

        def fun(s, z):
            dx, dy, dp = self.rhs(z[:m], z[m:2 * m], z[2 * m:], t0 + T * s)
            return np.concatenate([T * dx, T * dy, T * dp])

        atol = np.concatenate([np.full(2 * m, atol_pos), np.full(m, rtol)])
        sol = solve_ivp(fun, (0.0, 1.0), z0, method="DOP853", rtol=rtol, atol=atol, dense_output=dense)
        if not sol.success:  # pragma: no cover - DOP853 on smooth fields
            raise RuntimeError(f"integration failed: {sol.message}")
        return sol


class _DenseSolution:
    """The compiled integration's result, read like solve_ivp's: ``t``, ``y`` (n, steps + 1) and ``sol(s)``."""

    def __init__(self, kernels, ts, ys, F, nfev):
        self._kernels = kernels
        self.t = ts
        self._ys = ys
        self.y = ys.T
        self._F = F
        self.nfev = nfev

    def sol(self, s):
        return self._kernels.dop853_evaluate(self.t, self._ys, self._F, s)


class _CompiledDynamics(_Dynamics):
    """The same on the compiled kernels (:mod:`auv_current_env._kernels`) for fields that have one: the field
    from the kernels' scalar field code, the RK4 sweep and scipy's DOP853 algorithm compiled."""

    compiled = True

    def __init__(self, field_, speed: float, kernels, arrays):
        super().__init__(field_, speed)
        self._k = kernels
        self._arrays = arrays  # kinds, params, count, blob

    def velocity(self, x, y, t):
        u, v, *_ = self.flow(x, y, t)
        return u, v

    def flow(self, x, y, t):
        x, y, t = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float),
                                      np.asarray(t, dtype=float))
        shape = x.shape
        x, y, t = (np.ascontiguousarray(a).ravel() for a in (x, y, t))
        out = np.empty((6, x.size))
        self._k.field_eval(*self._arrays, x, y, t, out)
        return tuple(component.reshape(shape) for component in out)

    def rhs(self, x, y, psi, t):
        x, y, psi, t = (np.ascontiguousarray(a, dtype=float).ravel() for a in np.broadcast_arrays(x, y, psi, t))
        out = np.empty((3, x.size))
        self._k.zermelo_eval(*self._arrays, self.speed, x, y, psi, t, out)
        return out[0], out[1], out[2]

    def sweep(self, start_rel, psi0, t0, h, n_steps, origin):
        psi0 = np.ascontiguousarray(psi0, dtype=float)
        X, Y, P, VX, VY = (np.empty((n_steps + 1, psi0.size)) for _ in range(5))
        self._k.zermelo_sweep(*self._arrays, self.speed, float(start_rel[0]), float(start_rel[1]), psi0, float(t0),
                              float(h), float(origin[0]), float(origin[1]), X, Y, P, VX, VY)
        return X, Y, P, VX, VY

    def integrate(self, start, psi0, T, t0, rtol, atol_pos, dense):
        status, ts, ys, F, nfev = self._k.zermelo_dop853(
            *self._arrays, self.speed, float(start[0]), float(start[1]), np.ascontiguousarray(psi0, dtype=float),
            np.ascontiguousarray(T, dtype=float), float(t0), float(rtol), float(atol_pos), bool(dense))
        if status != 0:  # pragma: no cover - as on the numpy path
            raise RuntimeError("integration failed: Required step size is less than spacing between numbers.")
        return _DenseSolution(self._k, ts, ys, F, nfev)


_last_arrays: list = [None, None]  # weak reference to the last field given a compiled path, and its kernel arrays


def _dynamics(field_, speed: float, compiled: bool | None) -> _Dynamics:
    """The compiled path when the field has a kernel (and ``compiled`` is not False, nor the kernels switched
    off by ``AUV_CURRENT_ENV_NUMPY=1`` when it is None), else numpy. ``compiled=True`` insists."""
    if compiled is False or (compiled is None and not _kernels_enabled()):
        return _Dynamics(field_, speed)
    ref, arrays = _last_arrays
    if ref is None or ref() is not field_:
        from auv_current_env.currents import kernel_components

        if kernel_components(field_) is None:
            if compiled:
                raise ValueError(f"compiled=True, but {field_!r} has no compiled kernel (see "
                                 "auv_current_env.currents.kernel_components); use compiled=None or False")
            return _Dynamics(field_, speed)
        from auv_current_env import _kernels

        table = _kernels.FieldTable(1)
        table.set(0, field_)
        arrays = (table.kinds[0].copy(), table.params[0].copy(), table.counts[0], table.blob)
        try:
            _last_arrays[:] = [weakref.ref(field_), arrays]
        except TypeError:  # not weakly referenceable: no cache
            _last_arrays[:] = [None, None]
    from auv_current_env import _kernels

    return _CompiledDynamics(field_, speed, _kernels, arrays)


# --------------------------------------------------------------------------------------------------------------
# reference navigations (kinematic: the vehicle points where the law says, at the given speed)


def _reference_arrival(field_, start, goal, speed, law: str, *, t0, dt, max_time, tol, max_correction,
                       max_steps, max_distance, compiled):
    _check_field(field_)
    goal = _vec2(goal, "goal")
    speed = _positive(speed, "speed", "m/s")
    dyn = _dynamics(field_, speed, compiled)
    current = dyn.velocity
    t0 = _finite(t0, "t0")
    starts = np.asarray(start, dtype=float)
    single = starts.shape == (2,)
    starts = np.atleast_2d(starts)
    if starts.ndim != 2 or starts.shape[1] != 2 or not np.all(np.isfinite(starts)):
        raise ValueError(f"start must be a finite (x, y) pair or an (N, 2) array in m, got shape {starts.shape}")
    dist0 = np.hypot(*(goal - starts).T)
    scale = float(max(np.max(dist0), 1e-9))
    dt = scale / (50.0 * speed) if dt is None else _positive(dt, "dt", "s")
    max_time = 10.0 * scale / speed if max_time is None else _positive(max_time, "max_time", "s")
    tol = 1e-6 * scale + 1e-9 if tol is None else _positive(tol, "tol", "m")
    max_distance = 10.0 * scale if max_distance is None else _positive(max_distance, "max_distance", "m")
    line_start = starts

    def heading_velocity(x, y, u, v, idx):
        if law == "pn":
            psi = pn_heading(x, y, goal)
        else:
            psi = tracking_heading(x, y, line_start[idx], goal, u, v, speed, max_correction)
        return speed * np.cos(psi) + u, speed * np.sin(psi) + v

    def velocity(x, y, t, idx):
        u, v = current(x, y, t)
        return (*heading_velocity(x, y, u, v, idx), u, v)

    n = starts.shape[0]
    x, y = starts[:, 0].copy(), starts[:, 1].copy()
    t = np.full(n, t0)
    out = np.full(n, np.inf)
    active = np.ones(n, dtype=bool)
    finish_radius = 0.02 * speed * dt
    steps = 0
    while active.any() and steps < max_steps:
        steps += 1
        idx = np.flatnonzero(active)
        xa, ya, ta = x[idx], y[idx], t[idx]
        rx, ry = xa - goal[0], ya - goal[1]
        r = np.hypot(rx, ry)
        cu, cv, ux, uy, vx, vy = dyn.flow(xa, ya, ta)
        u1, v1 = heading_velocity(xa, ya, cu, cv, idx)
        gradient = np.sqrt(ux * ux + uy * uy + vx * vx + vy * vy)
        closing = -(rx * u1 + ry * v1) / np.maximum(r, 1e-300)
        # the last stretch: within tol, at the present closing speed; for pursuit within a small radius, in
        # closed form for the local current c taken as uniform there: d/dt (U0 |r| + c.r) = -(U0^2 - |c|^2)
        # along a pure-pursuit path (r = position - goal), so it arrives after (U0 |r| + c.r) / (U0^2 - |c|^2)
        extra = np.where(closing > 0, r / np.maximum(closing, 1e-300), 0.0)
        arrived = r <= tol
        if law == "pn":
            c2 = cu * cu + cv * cv
            # ... where "locally uniform" holds: the current changes by less than 1e-3 of the closing-speed
            # margin U0 - |c| over the rest (beside a small strong eddy core it did not at finish_radius, and
            # the closed form was 10 ms off)
            margin = speed - np.sqrt(c2)
            pursuit = (r <= finish_radius) & (c2 < (0.9 * speed) ** 2) & (gradient * r <= 1e-3 * margin)
            extra = np.where(pursuit, (speed * r + cu * rx + cv * ry) / (speed * speed - np.where(pursuit, c2, 0.0)),
                             extra)
            arrived |= pursuit
        if arrived.any():
            out[idx[arrived]] = (ta + extra)[arrived] - t0
        # a non-finite current (land, by the package's rule) or state: this start does not arrive
        lost = ~(np.isfinite(r) & np.isfinite(u1) & np.isfinite(v1) & np.isfinite(gradient))
        timeout = ((ta - t0 >= max_time) | (r > max_distance) | lost) & ~arrived
        done = arrived | timeout
        active[idx[done]] = False
        keep = ~done
        if not keep.any():
            break
        if not keep.all():
            idx, xa, ya, ta, r, u1, v1 = idx[keep], xa[keep], ya[keep], ta[keep], r[keep], u1[keep], v1[keep]
            gradient = gradient[keep]
        # the step shrinks near the goal (pursuit turns fast there), where the current changes on a short time
        # scale (|grad V| h <= GRADIENT_STEP: in a small strong eddy core the fixed step alone erred by 1e-4
        # relative) and never passes max_time
        h = np.minimum(np.minimum(dt, 0.25 * r / speed), t0 + max_time - ta)
        h = np.minimum(h, GRADIENT_STEP / np.maximum(gradient, 1e-300))
        stalled = (h < STALL_FRACTION * dt) & (ta - t0 + h < max_time)
        if stalled.any():
            k = int(np.flatnonzero(stalled)[0])
            raise WorkLimitError(
                f"the {law} reference navigation stalled at ({xa[k]:.6g}, {ya[k]:.6g}) m, {r[k]:.3g} m from the "
                f"goal: its step fell to {h[k]:.3g} s (below {STALL_FRACTION:g} of dt = {dt:.3g} s) where the "
                f"current's gradient is {gradient[k]:.3g} 1/s; a singular field there (e.g. a VorticalSource "
                f"without a core at the goal)? Give the source a core_radius or speed_limit")
        h = np.maximum(h, 1e-12)
        u2, v2, _, _ = velocity(xa + 0.5 * h * u1, ya + 0.5 * h * v1, ta + 0.5 * h, idx)
        u3, v3, _, _ = velocity(xa + 0.5 * h * u2, ya + 0.5 * h * v2, ta + 0.5 * h, idx)
        u4, v4, _, _ = velocity(xa + h * u3, ya + h * v3, ta + h, idx)
        x[idx] = xa + h / 6.0 * (u1 + 2.0 * u2 + 2.0 * u3 + u4)
        y[idx] = ya + h / 6.0 * (v1 + 2.0 * v2 + 2.0 * v3 + v4)
        t[idx] = ta + h
    return float(out[0]) if single else out


#: Largest ``|grad V| h`` of a step of the reference navigations (the current's own time scale over the step).
GRADIENT_STEP = 0.05


def pn_arrival_time(field_, start, goal, speed, *, t0=0.0, dt=None, max_time=None, tol=None,
                    max_distance=None, max_steps=200_000, compiled=None):
    """Arrival time [s] of kinematic proportional navigation (pure pursuit) from ``start`` to ``goal``.

    The vehicle moves by (2.1) with the heading of :func:`baselines.guidance.pn_heading` at every RK4 stage.
    ``start`` may be one (x, y) pair (returns a float) or an (N, 2) array (returns N times, integrated
    together). The step is ``dt`` (default |goal - start| / (50 speed)), shrunk near the goal to a quarter of
    the remaining distance over speed and where the current changes fast to ``GRADIENT_STEP / |grad V|``
    (0.05 of the current's own time scale); within 0.02 speed dt of the goal, if the local current is below
    0.9 speed and changes by less than 1e-3 of the margin speed - |c| over the remaining distance, the rest of
    the pursuit is done in closed form for a locally uniform current, else arrival is declared within ``tol``
    metres (default 1e-6 |goal - start|), the last stretch covered at the closing speed. Accurate to ~1e-7
    relative against a tight adaptive integration, also with the goal in a strong eddy core a few metres wide
    (``docs/reliability.md``). Returns ``inf`` when the vehicle has not arrived
    after ``max_time`` (default 10 |goal - start| / speed), or has been carried farther than ``max_distance``
    from the goal (default 10 |goal - start|), or after ``max_steps`` steps -- e.g. in a current stronger than
    the vehicle. ``compiled``: the current from the field's compiled kernel (None: when it has one, as in
    :func:`solve_min_time`; the same values to rounding).
    """
    return _reference_arrival(field_, start, goal, speed, "pn", t0=t0, dt=dt, max_time=max_time, tol=tol,
                              max_correction=np.pi / 2, max_steps=max_steps, max_distance=max_distance,
                              compiled=compiled)


def tracking_arrival_time(field_, start, goal, speed, *, t0=0.0, dt=None, max_time=None, tol=None,
                          max_correction=np.pi / 2, max_distance=None, max_steps=200_000, compiled=None):
    """Arrival time [s] of kinematic straight-line tracking (:func:`baselines.guidance.tracking_heading`).

    Same integration, arrival rule and defaults as :func:`pn_arrival_time`; the line runs from each start to
    the goal. ``inf`` when it does not arrive within ``max_time``.
    """
    return _reference_arrival(field_, start, goal, speed, "tracking", t0=t0, dt=dt, max_time=max_time,
                              tol=tol, max_correction=max_correction, max_steps=max_steps,
                              max_distance=max_distance, compiled=compiled)


# --------------------------------------------------------------------------------------------------------------
# result types


def _timing_fields(result) -> dict:
    """Arrival time and headings of a result, the headings in radians and degrees (for ``to_dict``)."""
    return {"time": result.time,
            "initial_heading": result.initial_heading, "initial_heading_deg": _deg(result.initial_heading),
            "final_heading": result.final_heading, "final_heading_deg": _deg(result.final_heading)}


@dataclass(frozen=True)
class Candidate:
    """One extremal of (2.21) that reaches the goal: its arrival ``time`` [s], headings [rad] and ``miss`` [m]."""

    time: float
    initial_heading: float
    final_heading: float
    miss: float

    def to_dict(self) -> dict:
        return _clean({
            **_timing_fields(self),
            "miss": self.miss,
        })


@dataclass(frozen=True, eq=False)
class OptimalSolution:
    """Result of :func:`solve_min_time`.

    status
        ``"optimal"``: in open water, the fastest extremal found that hits the goal (``miss <= hit_tol``)
        within the horizon (optimal among the extremals the sweep resolves: a bundle narrower than the refined
        heading resolution could in principle go unseen). With land, the fastest of the free extremals in
        water and the coast-hugging route, and no slower than the grid stage's route (``diagnostics["land"]``:
        ``bound``, ``lower_bound``, ``gap``). ``"feasible"``: with land, a route in water that the certificate
        does not prove (slower than the grid route, the grid route itself, or no grid route to compare with);
        the gap says how far from the bound. ``"unreachable"``: no extremal of (2.21) reaches the goal
        within the horizon (``time = inf``, no path). ``"blocked"``: extremals hit the goal
        but every one of them leaves valid water (listed in ``rejected``; ``time = inf``, no path) and the
        grid stage finds no route in water either. ``"aren"``: method
        "aren", the paper's unverified pick (least miss on the fixed sweep); ``miss`` says how close it came.
        ``"local"``: :func:`refine_extremal`'s verified hit from a warm start, not compared with other extremals.
    time
        Arrival time [s] after departure (``inf`` when there is no path).
    initial_heading, final_heading
        [rad] in [0, 2 pi); NaN when there is no path.
    miss
        Distance [m] from the goal of the returned path's end point (NaN when there is no path).
    t, x, y, psi
        The sampled path (``t`` from 0, elapsed since departure at ``t0``; ``psi`` continuous), or None.
    candidates
        Every extremal found that hits the goal within the horizon in valid water, sorted by time.
    rejected
        Hits discarded because their path leaves valid water.
    horizon, horizon_source
        The integration horizon [s] and where it came from: "user", "pn", "tracking", "distance" or "grid"
        (with land: the grid route's time), or "leg" (a leg below ``MIN_LEG``, flown straight).
    reference_times
        Arrival times [s] of the reference navigations simulated for the horizon (inf = did not arrive).
    diagnostics
        Counts and settings of the solve (headings swept, refinement rounds, Newton iterations, wall time).
    """

    time: float
    initial_heading: float
    final_heading: float
    status: str
    miss: float
    t: np.ndarray | None
    x: np.ndarray | None
    y: np.ndarray | None
    psi: np.ndarray | None
    candidates: tuple[Candidate, ...]
    rejected: tuple[Candidate, ...]
    horizon: float
    horizon_source: str
    reference_times: dict
    method: str
    start: tuple[float, float]
    goal: tuple[float, float]
    speed: float
    t0: float = 0.0
    diagnostics: dict = field(default_factory=dict)

    @property
    def has_path(self) -> bool:
        return self.t is not None

    def heading_at(self, t):
        """Heading [rad] of the path at elapsed time(s) ``t`` (linear interpolation, clamped to the ends)."""
        if self.t is None:
            raise ValueError(f"no path: status is {self.status!r}")
        return np.interp(t, self.t, self.psi)

    def to_dict(self, include_path: bool = False) -> dict:
        d = {
            "method": self.method,
            "status": self.status,
            **_timing_fields(self),
            "miss": self.miss,
            "horizon": self.horizon,
            "horizon_source": self.horizon_source,
            "reference_times": dict(self.reference_times),
            "start": list(self.start),
            "goal": list(self.goal),
            "speed": self.speed,
            "t0": self.t0,
            "candidates": [c.to_dict() for c in self.candidates],
            "rejected": [c.to_dict() for c in self.rejected],
            "diagnostics": dict(self.diagnostics),
        }
        if include_path and self.t is not None:
            d["path"] = {"t": self.t, "x": self.x, "y": self.y, "psi": self.psi}
        return _clean(d)

    def summary(self) -> str:
        lines = [f"minimum-time solve ({self.method}): {self.status}"]
        if self.t is not None:
            lines.append(f"  time {self.time:.3f} s, initial heading {_deg(self.initial_heading):.3f} deg, "
                         f"final heading {_deg(self.final_heading):.3f} deg, miss {self.miss:.2e} m")
        else:
            lines.append("  no path reaches the goal within the horizon")
        lines.append(f"  horizon {self.horizon:.1f} s ({self.horizon_source})")
        for c in self.candidates:
            lines.append(f"  candidate: {c.time:.3f} s, {_deg(c.initial_heading):.3f} -> "
                         f"{_deg(c.final_heading):.3f} deg, miss {c.miss:.1e} m")
        for c in self.rejected:
            lines.append(f"  rejected (leaves valid water): {c.time:.3f} s, {_deg(c.initial_heading):.3f} deg")
        return "\n".join(lines)


# --------------------------------------------------------------------------------------------------------------
# the sweep: every heading at once, fixed-step RK4, closest approach by Hermite interpolation


@dataclass
class _Sweep:
    psi0: np.ndarray  # (N,) initial headings
    miss: np.ndarray  # closest-approach distance
    tca: np.ndarray  # closest-approach elapsed time
    px: np.ndarray  # closest-approach point
    py: np.ndarray
    vx: np.ndarray  # ground velocity there
    vy: np.ndarray
    psi: np.ndarray  # heading there
    interior: np.ndarray  # closest approach strictly inside (0, end of valid integration)
    max_turn: float  # the largest heading change over one step before the closest approach

    @property
    def sigma(self) -> np.ndarray:
        """Signed miss: (closest point - goal) x unit velocity (changes sign where a bundle crosses the goal)."""
        sp = np.hypot(self.vx, self.vy)
        return (self.px * self.vy - self.py * self.vx) / np.maximum(sp, 1e-300)

    def take(self, order: np.ndarray) -> _Sweep:
        return _Sweep(*(getattr(self, f)[order] for f in ("psi0", "miss", "tca", "px", "py", "vx", "vy", "psi",
                                                          "interior")), self.max_turn)

    @staticmethod
    def concat(a: _Sweep, b: _Sweep) -> _Sweep:
        return _Sweep(*(np.concatenate([getattr(a, f), getattr(b, f)])
                        for f in ("psi0", "miss", "tca", "px", "py", "vx", "vy", "psi", "interior")),
                      max(a.max_turn, b.max_turn))


def _hermite(p0, v0, p1, v1, h, s):
    """Cubic Hermite position and velocity on a step of length h at fraction s in [0, 1]."""
    s2 = s * s
    s3 = s2 * s
    pos = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * h * v0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * h * v1
    vel = ((6 * s2 - 6 * s) * p0 + (-6 * s2 + 6 * s) * p1) / h + (3 * s2 - 4 * s + 1) * v0 + (3 * s2 - 2 * s) * v1
    return pos, vel


def _sweep(dyn: _Dynamics, start_rel, psi0, t0, dt, n_steps, valid, origin) -> _Sweep:
    """Integrate (2.1) + (2.21) for all ``psi0`` at once; coordinates relative to the goal (goal = 0).

    A step too long for the field (e.g. the first sweep in a fast solid-body rotation, 16 rad per step) makes
    RK4 blow up to inf / nan: those samples count as infinitely far, and their heading change per step as
    infinite, so :func:`solve_min_time` sweeps again with a shorter step -- without overflow warnings.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        return _sweep_unguarded(dyn, start_rel, psi0, t0, dt, n_steps, valid, origin)


def _sweep_unguarded(dyn: _Dynamics, start_rel, psi0, t0, dt, n_steps, valid, origin) -> _Sweep:
    n = psi0.size
    ox, oy = origin
    h = dt
    X, Y, P, VX, VY = dyn.sweep(start_rel, psi0, t0, h, n_steps, origin)

    D2 = X * X + Y * Y
    D2[~np.isfinite(D2)] = np.inf
    last = np.full(n, n_steps)  # last grid index of valid water
    if valid is not None:
        ok = np.asarray(valid(X + ox, Y + oy), dtype=bool)
        if ok.shape != X.shape:
            ok = np.broadcast_to(ok, X.shape)
        bad = ~ok
        first_bad = np.where(bad.any(axis=0), np.argmax(bad, axis=0), n_steps + 1)
        last = first_bad - 1
        D2 = np.where(np.arange(n_steps + 1)[:, None] <= last[None, :], D2, np.inf)
    k = np.argmin(D2, axis=0)
    cols = np.arange(n)
    # refine on [k-1, k] and [k, k+1] (clipped to the valid range) by Hermite sampling + a parabola in d^2
    lo = np.maximum(k - 1, 0)
    hi = np.minimum(k + 1, np.maximum(last, 0))
    m = 16
    sig = np.linspace(-1.0, 1.0, 2 * m + 1)[:, None]  # time offset in steps from grid point k
    left = sig < 0
    ia = np.where(left, lo, k)  # step start index
    ib = np.where(left, k, hi)
    s = np.where(left, sig + 1.0, sig)
    # where the neighbouring step does not exist (ia == ib), stay on the grid point
    s = np.where(ia == ib, 0.0, s)
    px, _ = _hermite(X[ia, cols], VX[ia, cols], X[ib, cols], VX[ib, cols], h, s)
    py, _ = _hermite(Y[ia, cols], VY[ia, cols], Y[ib, cols], VY[ib, cols], h, s)
    d2 = px * px + py * py
    j = np.clip(np.argmin(d2, axis=0), 1, 2 * m - 1)
    f0, f1, f2 = d2[j - 1, cols], d2[j, cols], d2[j + 1, cols]
    curv = f0 - 2 * f1 + f2
    shift = np.where(curv > 0, 0.5 * (f0 - f2) / np.where(curv > 0, curv, 1.0), 0.0)
    shift = np.clip(shift, -1.0, 1.0)
    sig_star = sig[j, 0] + shift * (sig[1, 0] - sig[0, 0])
    # make sure the refined point is no worse than the best sample
    best_sample = np.argmin(d2, axis=0)
    leftc = sig_star < 0
    ia1 = np.where(leftc, lo, k)
    ib1 = np.where(leftc, k, hi)
    s1 = np.where(ia1 == ib1, 0.0, np.where(leftc, sig_star + 1.0, sig_star))
    cx, cvx = _hermite(X[ia1, cols], VX[ia1, cols], X[ib1, cols], VX[ib1, cols], h, s1)
    cy, cvy = _hermite(Y[ia1, cols], VY[ia1, cols], Y[ib1, cols], VY[ib1, cols], h, s1)
    worse = cx * cx + cy * cy > d2[best_sample, cols]
    if worse.any():
        sig_star = np.where(worse, sig[best_sample, 0], sig_star)
        leftc = sig_star < 0
        ia1 = np.where(leftc, lo, k)
        ib1 = np.where(leftc, k, hi)
        s1 = np.where(ia1 == ib1, 0.0, np.where(leftc, sig_star + 1.0, sig_star))
        cx, cvx = _hermite(X[ia1, cols], VX[ia1, cols], X[ib1, cols], VX[ib1, cols], h, s1)
        cy, cvy = _hermite(Y[ia1, cols], VY[ia1, cols], Y[ib1, cols], VY[ib1, cols], h, s1)
    tca = (ia1 + s1 * (ib1 - ia1)) * h
    tca = np.where(ia1 == ib1, k * h, tca)
    cpsi = P[ia1, cols] + s1 * (P[ib1, cols] - P[ia1, cols])
    t_last = np.maximum(last, 0) * h
    interior = (tca > 1e-9 * h) & (tca < t_last - 1e-9 * h) & (last > 0)
    # the largest heading change per step up to the closest approach (step-size check)
    dP = np.abs(np.diff(P, axis=0))
    dP[~np.isfinite(dP)] = np.inf
    dP = np.where(np.arange(n_steps)[:, None] < np.maximum(k, 1)[None, :], dP, 0.0)
    return _Sweep(np.asarray(psi0, dtype=float), np.hypot(cx, cy), tca, cx, cy, cvx, cvy, cpsi, interior,
                  float(dP.max()) if dP.size else 0.0)


def _segment_distance(ax, ay, bx, by):
    """Distance from the origin to segments [a, b]."""
    dx, dy = bx - ax, by - ay
    L2 = dx * dx + dy * dy
    u = np.clip(-(ax * dx + ay * dy) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
    return np.hypot(ax + u * dx, ay + u * dy)


def _cyclic_gap(psi_sorted):
    nxt = np.roll(psi_sorted, -1)
    nxt[-1] += TWO_PI
    return nxt - psi_sorted


# --------------------------------------------------------------------------------------------------------------
# accurate integration in normalised time (each trajectory ends at its own T)


def _integrate(dyn: _Dynamics, start, psi0, T, t0, rtol, atol_pos, dense=False):
    return dyn.integrate(start, np.asarray(psi0, dtype=float), np.asarray(T, dtype=float), t0, rtol, atol_pos,
                         dense)


def _initial_guesses(sw: _Sweep, mins: np.ndarray):
    """Newton starting points at local minima of the miss: where the signed miss changes sign next to the
    minimum, interpolate heading and time linearly to its zero; else take the sample itself."""
    sigma = sw.sigma
    n = sw.psi0.size
    g_psi = sw.psi0[mins].copy()
    g_T = sw.tca[mins].copy()
    for i, j in enumerate(mins):
        nbs = [nb for nb in ((j - 1) % n, (j + 1) % n) if sw.interior[nb] and sigma[nb] * sigma[j] < 0]
        if nbs:
            nb = min(nbs, key=lambda q: abs(sigma[q]))
            dpsi = (sw.psi0[nb] - sw.psi0[j] + np.pi) % TWO_PI - np.pi
            w = sigma[j] / (sigma[j] - sigma[nb])
            g_psi[i] = sw.psi0[j] + w * dpsi
            g_T[i] = sw.tca[j] + w * (sw.tca[nb] - sw.tca[j])
    return g_psi, np.maximum(g_T, 1e-9 * max(float(np.max(sw.tca)), 1.0))


def _newton(dyn, start, goal, psi0, T, t0, rtol, atol_pos, tol, max_iter, T_max, dense):
    """Newton on position(T; psi0) = goal for (psi0, T), all candidates in one integration per iteration.

    The Jacobian's columns are d position / d psi0 (forward difference, the companion trajectory in the same
    integration so both see one step sequence) and d position / dT = the ground velocity at T (exact).
    Returns ``(psi0, T, converged, failed, iterations, records, last_residual)``; ``records[i]`` is
    ``(sol, row, miss)`` of the evaluation that converged (its dense output when ``dense``), else None. A
    candidate fails when the Jacobian is singular, the step leaves 0 < T <= T_max, or the residual stalls.
    """
    psi0 = np.asarray(psi0, dtype=float).copy()
    T = np.asarray(T, dtype=float).copy()
    k = psi0.size
    conv = np.zeros(k, dtype=bool)
    failed = np.zeros(k, dtype=bool)
    records: list = [None] * k
    r_best = np.full(k, np.inf)
    r_last = np.full(k, np.inf)
    strikes = np.zeros(k, dtype=int)
    delta = 1e-6
    iters = 0
    for _ in range(max_iter):
        act = np.flatnonzero(~conv & ~failed)
        if act.size == 0:
            break
        iters += 1
        pa, Ta = psi0[act], T[act]
        sol = _integrate(dyn, start, np.concatenate([pa, pa + delta]), np.concatenate([Ta, Ta]), t0, rtol,
                         atol_pos, dense=dense)
        z = sol.y[:, -1]
        na = act.size
        m = 2 * na
        xe, ye, pe = z[:m], z[m:2 * m], z[2 * m:]
        rx, ry = xe[:na] - goal[0], ye[:na] - goal[1]
        jx, jy = (xe[na:] - xe[:na]) / delta, (ye[na:] - ye[:na]) / delta
        vx, vy, _ = dyn.rhs(xe[:na], ye[:na], pe[:na], t0 + Ta)  # d position / dT
        r = np.hypot(rx, ry)
        r_last[act] = r
        # stagnation: three iterations in a row without a 10 % gain on the best residual -> give up
        stalled = r > 0.9 * r_best[act]
        strikes[act] = np.where(stalled, strikes[act] + 1, 0)
        r_best[act] = np.minimum(r_best[act], r)
        done = r <= tol
        for i in np.flatnonzero(done):
            conv[act[i]] = True
            records[act[i]] = (sol, int(i), float(r[i]))
        det = jx * vy - jy * vx
        scale = np.hypot(jx, jy) * np.hypot(vx, vy)
        sing = np.abs(det) <= 1e-12 * np.maximum(scale, 1e-300)
        det = np.where(sing, 1.0, det)
        dpsi = -(vy * rx - vx * ry) / det
        dT = -(-jy * rx + jx * ry) / det
        # damping: at most 0.2 rad of heading and 30 % of the time per step
        f = np.minimum(1.0, np.minimum(0.2 / np.maximum(np.abs(dpsi), 1e-300),
                                       0.3 * Ta / np.maximum(np.abs(dT), 1e-300)))
        new_T = Ta + f * dT
        bad = sing | ~np.isfinite(new_T) | (new_T <= 0) | (new_T > T_max) | (strikes[act] >= 3)
        upd = ~done & ~bad
        psi0[act[upd]] = pa[upd] + f[upd] * dpsi[upd]
        T[act[upd]] = new_T[upd]
        failed[act[~done & bad]] = True
    return wrap_2pi(psi0), T, conv, failed, iters, records, r_last


def _polish(dyn, start, goal, psi0, T, t0, rtol, atol_pos, hit_tol, dist, max_iter, T_max):
    """Two-phase Newton: a cheap DOP853 (rtol 1e-6, 1e-8 on a gridded field) gets within 1e-4 |d| of the goal,
    then the accurate one (``rtol``, dense output) converges to 0.01 hit_tol; its converged evaluation is the
    verified path.

    A candidate of the accurate phase that stops within ``hit_tol`` of the goal without converging (Newton
    stalls when the integration's error varies with psi0 and T by more than its tolerance, as across the cells
    of a gridded field) is tried again at 100 x tighter rtol, down to :data:`RTOL_FLOOR`.
    """
    rtol_a = max(rtol, 1e-6 if dyn.smooth else 1e-8)
    iters = 0
    if rtol_a > rtol:
        psi0, T, conv, failed, it, _, r = _newton(dyn, start, goal, psi0, T, t0, rtol_a,
                                                  rtol_a * max(dist, 1.0), max(1e-4 * dist, 0.01 * hit_tol),
                                                  max_iter, T_max, False)
        iters += it
        # on to the accurate phase: those that converged, or came close (the cheap integration may be the
        # limit there)
        go = conv | (~failed & (r <= 1e-2 * dist))
        psi0, T = psi0[go], T[go]
    psi0, T, conv, _, it, rec, r = _newton(dyn, start, goal, psi0, T, t0, rtol, atol_pos,
                                           0.01 * hit_tol, max_iter, T_max, True)
    iters += it
    while rtol > RTOL_FLOOR:
        retry = np.flatnonzero(~conv & (r <= hit_tol))
        if retry.size == 0:
            break
        tighter = max(0.01 * rtol, RTOL_FLOOR)
        atol_pos, rtol = atol_pos * tighter / rtol, tighter
        p_, T_, c_, _, it, rec_, r_ = _newton(dyn, start, goal, psi0[retry], T[retry], t0, rtol, atol_pos,
                                              0.01 * hit_tol, max_iter, T_max, True)
        iters += it
        psi0[retry], T[retry], conv[retry], r[retry] = p_, T_, c_, r_
        for k, j in enumerate(retry):
            rec[j] = rec_[k]
    return psi0[conv], T[conv], [r for r, c in zip(rec, conv, strict=True) if c], iters


# --------------------------------------------------------------------------------------------------------------
# the solver


#: The polish's default rtol on a field with a gridded term (see :func:`solve_min_time`).
GRIDDED_RTOL = 1e-12
#: The tightest rtol a stalled candidate is retried at (scipy's DOP853 accepts down to 100 machine epsilons).
RTOL_FLOOR = 1e-13


def _has_gridded_term(field_) -> bool:
    """Whether ``field_`` is, or sums, a GriddedField (a C2 spline: not smooth across its cell boundaries)."""
    from auv_current_env.currents import GriddedField, SumField

    parts = field_.parts if isinstance(field_, SumField) else (field_,)
    return any(isinstance(p, GriddedField) for p in parts)


def _polish_rtol(dyn: _Dynamics, rtol, smooth_default: float) -> float:
    if rtol is None:
        return smooth_default if dyn.smooth else GRIDDED_RTOL
    return _positive(rtol, "rtol", "-")


#: A user horizon above this many |goal - start| / speed is replaced by a reference navigation's bound when shorter.
LONG_HORIZON = 100.0


def _horizon(field_, start, goal, speed, t0, horizon, margin, factor, dist, pn_dt, compiled):
    refs: dict[str, float] = {}
    if horizon is not None:
        user = _positive(horizon, "horizon", "s")
        if user <= LONG_HORIZON * dist / speed:
            return user, "user", refs
        # far beyond the crossing's scale the sweep's steps (horizon / sweep_steps) step over the goal: a
        # reference navigation that arrives sooner bounds t* and replaces it
        for law, fn in (("pn", pn_arrival_time), ("tracking", tracking_arrival_time)):
            t_ref = fn(field_, start, goal, speed, t0=t0, dt=pn_dt, compiled=compiled)
            refs[law] = t_ref
            if np.isfinite(t_ref):
                return min(user, t_ref * (1.0 + margin)), law if t_ref * (1.0 + margin) < user else "user", refs
        return user, "user", refs
    t_pn = pn_arrival_time(field_, start, goal, speed, t0=t0, dt=pn_dt, compiled=compiled)
    refs["pn"] = t_pn
    if np.isfinite(t_pn):
        return t_pn * (1.0 + margin), "pn", refs
    t_tr = tracking_arrival_time(field_, start, goal, speed, t0=t0, dt=pn_dt, compiled=compiled)
    refs["tracking"] = t_tr
    if np.isfinite(t_tr):
        return t_tr * (1.0 + margin), "tracking", refs
    return factor * dist / speed, "distance", refs


def solve_min_time(
    field,
    start: Sequence[float],
    goal: Sequence[float],
    speed: float,
    *,
    method: str = "extremals",
    horizon: float | None = None,
    heading_step: float = np.deg2rad(0.5),
    t0: float = 0.0,
    valid: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    hit_tol: float | None = None,
    sweep_dt: float | None = None,
    sweep_steps: int = 64,
    max_turn_per_step: float = 0.45,
    refine_rounds: int = 4,
    separation_tol: float | None = None,
    max_candidates: int = 32,
    newton_iter: int = 12,
    rtol: float | None = None,
    samples: int = 501,
    horizon_margin: float = 0.05,
    horizon_factor: float = 4.0,
    reference_dt: float | None = None,
    compiled: bool | None = None,
    land_grid: int = 241,
    land_domain: Sequence[float] | None = None,
    coast_step: float | None = None,
) -> OptimalSolution:
    """Minimum-time path from ``start`` to ``goal`` at constant ``speed`` through ``field`` (see module doc).

    Parameters
    ----------
    field : a current field (``velocity(x, y, t)`` and ``gradient(x, y, t)``), steady or time-varying.
    start, goal : (x, y) [m], finite and distinct.
    speed : the vehicle's advance speed U0 [m/s], positive.
    method : "extremals" (sweep, refine, Newton polish; verified hits) or "aren" (the paper's fixed sweep).
    horizon : integration horizon [s]. Default (None): the reference-navigation rule --
        the arrival time of kinematic pure pursuit (:func:`pn_arrival_time`) in the same field, times
        ``1 + horizon_margin``, since t* <= t_PN by optimality (paper Sec. III-B); if pursuit never arrives,
        the arrival time of kinematic straight-line tracking (also an upper bound on t*); if neither arrives,
        ``horizon_factor * |goal - start| / speed`` -- a heuristic, not a bound: "unreachable" then means
        "not reachable within that horizon". A given horizon above ``LONG_HORIZON`` (100) |goal - start| / speed
        is replaced by a reference navigation's bound when that is shorter (the sweep's steps, horizon /
        ``sweep_steps``, would step over the goal). A sweep of more than ``MAX_SWEEP_STEPS`` steps, or a
        reference navigation whose step stalls next to a singularity of the field, raises
        :class:`WorkLimitError` (a ValueError). Legs shorter than ``MIN_LEG`` (1e-6 m, or 1e-9 of the
        coordinates' magnitude) are the straight line at the local current, in closed form (horizon source
        "leg").
    Non-finite currents: a current that is NaN or infinite is land (the package's rule, as in the env): when a
        probe of the region finds one, the land stages run with the water where the current at ``t0`` is
        finite; a start or goal in a non-finite current, or a field non-finite at every probe point, is a
        ValueError.
    heading_step : initial sweep resolution [rad] over [0, 2 pi) (the paper's 0.5 deg).
    t0 : departure time [s] (matters in time-varying fields; the path's ``t`` is elapsed time). Refused (ValueError
        naming the limit) beyond ``|t0| <= 0.01 hit_tol / (eps speed) - horizon`` (2.9e10 s at the defaults),
        where the float spacing of time, times the speed, is no longer well below the hit tolerance.
    valid : optional ``valid(x, y) -> bool array`` (False = land); default: the water of the field's own land
        mask (a :class:`~auv_current_env.currents.GriddedField` with ``land``, e.g. an ocean product's NaN
        cells), or no land. Extremals whose path enters land before the goal are discarded; start and goal
        must be valid. With land the solve has two more stages (:mod:`baselines.land`, ``docs/land.md``): the
        grid stage (Dijkstra on ``land_grid`` nodes along the longer side of ``land_domain``, 80 directions)
        gives a route in water whose flown time is the default horizon (times ``1 + horizon_margin``) and
        the certificate's ``bound``, and on a steady field a relaxed ``lower_bound``; after the extremal
        search, the coast-hugging route (free extremals and coast chords ``coast_step`` apart, default a
        quarter of the grid cell) is polished within the grid route's class when no free hit is in water,
        the grid route is faster than the best one, or it runs along a coast. The fastest is returned:
        "optimal" when it is no slower than the grid route, else "feasible"; "blocked" only when the grid
        finds no route either. ``diagnostics["land"]``: ``bound``, ``lower_bound``, ``gap`` (time / lower
        bound - 1), ``route`` ("free", "coast" or "grid"), the grid's and the coast stage's sizes and times.
    land_grid, land_domain, coast_step : the land stages' grid nodes along the longer side (default 241), box
        (x_min, x_max, y_min, y_max) [m] (default: start and goal's bounding box padded by half their
        distance) and coast vertex spacing [m]; unused without land.
    hit_tol : the largest miss [m] that counts as a hit; default 1e-3 m, but at least 1e-6 |goal - start| (long
        crossings) and at most 1e-3 |goal - start| (short ones).
    sweep_dt : RK4 step [s] of the sweep; default ``horizon / sweep_steps``, and the sweep is run again (up
        to 3 times) with a proportionally smaller step while some heading turns more than
        ``max_turn_per_step`` rad in one step before its closest approach (RK4 stays accurate enough to
        locate the extremals; the polish does not depend on this step).
    refine_rounds, separation_tol : adaptive refinement: up to ``refine_rounds`` times, seven headings are
        inserted between neighbours near which no hit was found yet and which either (a) lie on opposite
        sides of the goal (the signed miss changes sign, so on a continuous branch a hit lies between them,
        however close the two closest approaches are) or (b) are a polished local minimum next to a guess
        that never closes in on the goal, with closest-approach points more than ``separation_tol`` apart
        (default 0.02 |goal - start|); the new local minima are polished in turn. Gaps below
        heading_step / 100 are not split further. If no hit is found although the reference navigation
        arrived (so a path exists), the whole search is repeated with a four times finer sweep, at most
        twice (``diagnostics["sweep_retries"]``); "unreachable" is returned only after that.
    max_candidates : at most this many local minima of the miss (the least misses first) are polished.
    newton_iter : Newton iterations per candidate.
    rtol : relative tolerance of the DOP853 polish and path integration. Default (None): 1e-10, or
        :data:`GRIDDED_RTOL` (1e-12) when the field has a :class:`~auv_current_env.currents.GriddedField` term.
        There the bicubic spline's third derivative jumps at every cell boundary; DOP853's error estimate
        misses most of the error of the steps that cross one, so over ~1 km at 1e-10 the computed end point
        carries 1e-5 to 1e-4 m of error that changes with the step sequence, i.e. with psi0 and T: noise of
        the order of Newton's tolerance (0.01 ``hit_tol``), which then stalls and loses extremals. At 1e-12
        it is 1e-7 to 1e-5 m (``docs/benchmarks-solver.md``), and stalled candidates are retried tighter.
    samples : points of the returned path.
    reference_dt : RK4 step [s] of the reference navigation (default |goal - start| / (50 speed)).
    compiled : where the sweep and the polish run. None (default): on the compiled kernels
        (:mod:`auv_current_env._kernels`, the field's own scalar kernel, the RK4 sweep and scipy's DOP853
        algorithm compiled) when the field has one (:func:`auv_current_env.currents.kernel_components`) and
        ``AUV_CURRENT_ENV_NUMPY`` is not set, else on numpy (any field, e.g. a FunctionField). True: compiled
        (ValueError if the field has no kernel). False: numpy. The two agree to the integration's accuracy
        (the same steps to rounding on smooth fields); ``diagnostics["compiled"]`` says which ran.
    """
    wall0 = _time.perf_counter()
    _check_field(field)
    start = _vec2(start, "start")
    goal = _vec2(goal, "goal")
    speed = _positive(speed, "speed", "m/s")
    t0 = _finite(t0, "t0")
    if method not in ("extremals", "aren"):
        raise ValueError(f"method must be 'extremals' or 'aren', got {method!r}")
    dist = float(np.hypot(*(goal - start)))
    if dist == 0.0:
        raise ValueError("start and goal must differ (the minimum time is trivially 0)")
    heading_step = _positive(heading_step, "heading_step", "rad")
    if heading_step > np.pi / 4:
        raise ValueError(f"heading_step must be at most pi/4 rad, got {heading_step!r}")
    hit_tol = max(1e-6 * dist, min(1e-3, 1e-3 * dist)) if hit_tol is None else _positive(hit_tol, "hit_tol", "m")
    reach = 10.0 * dist / speed  # the reference navigations' longest flight
    _check_time_resolution(t0, reach if horizon is None else min(_positive(horizon, "horizon", "s"), reach), speed,
                           hit_tol)
    separation_tol = 0.02 * dist if separation_tol is None else _positive(separation_tol, "separation_tol", "m")
    horizon_margin = _finite(horizon_margin, "horizon_margin")
    if horizon_margin < 0:
        raise ValueError(f"horizon_margin must be >= 0, got {horizon_margin!r}")
    horizon_factor = _positive(horizon_factor, "horizon_factor", "-")
    if rtol is not None:
        rtol = _positive(rtol, "rtol", "-")
    for name, val, lo in (("sweep_steps", sweep_steps, 8), ("samples", samples, 2), ("newton_iter", newton_iter, 1),
                          ("max_candidates", max_candidates, 1), ("refine_rounds", refine_rounds, 0)):
        if int(val) != val or val < lo:
            raise ValueError(f"{name} must be an integer >= {lo}, got {val!r}")
    if valid is None:
        valid = _field_water(field)
    if valid is not None and not callable(valid):
        raise TypeError(f"valid must be a callable valid(x, y) -> bool array, got {valid!r}")
    probe = _probe_non_finite(field, start, goal, t0, dist)
    if probe is not None:
        # a non-finite current is land (the package's rule, as a gridded field's NaN cells are): the water is
        # where it is finite, and the paths are integrated in the field with its land filled with zero current
        # (as a gridded field's land nodes are), so a free piece that ends on such a coast stays finite
        valid = functools.partial(_finite_water, field, t0, valid)
        field = _LandFilled(field, *probe)
    if valid is not None:
        for name, pt in (("start", start), ("goal", goal)):
            if not bool(np.all(valid(np.array([pt[0]]), np.array([pt[1]])))):
                raise ValueError(f"{name} {tuple(pt)} is not in valid water (valid(x, y) is False there)")
    if dist <= max(MIN_LEG, 1e-9 * float(np.max(np.abs(np.concatenate([start, goal]))))):
        return _short_leg(field, start, goal, speed, t0, method, valid, wall0)

    dyn = _dynamics(field, speed, compiled)
    rtol = _polish_rtol(dyn, rtol, 1e-10)
    if coast_step is not None:
        coast_step = _positive(coast_step, "coast_step", "m")
    land_mode = valid is not None and method == "extremals"
    grid = None
    if land_mode:
        from baselines.land import grid_route

        grid = grid_route(field, start, goal, speed, valid, t0=t0, domain=land_domain, nodes=land_grid)
    long_user = horizon is not None and _positive(horizon, "horizon", "s") > LONG_HORIZON * dist / speed
    if land_mode and (horizon is None or long_user) and grid is not None:
        # with land the horizon is the grid route's time: a route in water, so a bound (pursuit ignores land)
        H, source, refs = grid.time * (1.0 + horizon_margin), "grid", {"grid": grid.time}
    else:
        H, source, refs = _horizon(field, start, goal, speed, t0, horizon, horizon_margin, horizon_factor, dist,
                                   reference_dt, dyn.compiled)
    _check_time_resolution(t0, H, speed, hit_tol)
    dt = H / sweep_steps if sweep_dt is None else _positive(sweep_dt, "sweep_dt", "s")
    start_rel = start - goal
    diag: dict[str, Any] = {"reference_s": _time.perf_counter() - wall0, "compiled": dyn.compiled, "rtol": rtol}

    if H / dt > MAX_SWEEP_STEPS:
        raise WorkLimitError(f"the sweep would take {H / dt:.3g} RK4 steps (horizon {H:.6g} s / sweep_dt {dt:.6g} s), "
                             f"more than MAX_SWEEP_STEPS = {MAX_SWEEP_STEPS}: give a larger sweep_dt or a shorter "
                             f"horizon")

    def run_sweep(psi, dt_):
        n_steps = max(1, int(math.ceil(H / dt_)))
        return _sweep(dyn, start_rel, psi, t0, H / n_steps, n_steps, valid, goal), n_steps

    def initial_sweep(step):
        psi_grid = np.arange(0.0, TWO_PI - 1e-12, step)
        dt_ = dt
        sw_, n_steps_ = run_sweep(psi_grid, dt_)
        reruns = 0
        while sw_.max_turn > max_turn_per_step and reruns < 3 and sweep_dt is None:
            # the turn per step scales with the step: shrink it in proportion (with 20 % to spare)
            dt_ = H / n_steps_ * max(0.8 * max_turn_per_step / sw_.max_turn, 0.1)
            reruns += 1
            sw_, n_steps_ = run_sweep(psi_grid, dt_)
        diag.update(sweep_dt=H / n_steps_, sweep_steps=n_steps_, sweep_reruns=reruns,
                    max_turn_per_step=sw_.max_turn)
        return sw_, n_steps_

    sw, n_steps = initial_sweep(heading_step)

    def finish(status, psi0, T, sol, row, miss, cands, rejected):
        """Build the result; ``sol`` is a dense DOP853 solution in normalised time, ``row`` the trajectory."""
        if sol is None:
            diag["wall_s"] = _time.perf_counter() - wall0
            return OptimalSolution(np.inf, np.nan, np.nan, status, np.nan, None, None, None, None, tuple(cands),
                                   tuple(rejected), H, source, refs, method, tuple(start), tuple(goal), speed,
                                   t0, diag)
        m = sol.y.shape[0] // 3
        s = np.linspace(0.0, 1.0, samples)
        z = sol.sol(s)
        x, y, p = z[row], z[m + row], z[2 * m + row]
        diag["wall_s"] = _time.perf_counter() - wall0
        return OptimalSolution(float(T), float(wrap_2pi(psi0)), float(wrap_2pi(p[-1])), status, float(miss),
                               s * T, x, y, p, tuple(cands), tuple(rejected), H, source, refs, method,
                               tuple(start), tuple(goal), speed, t0, diag)

    atol_pos = rtol * max(dist, 1.0)

    if method == "aren":
        # the paper's procedure: least miss on the fixed sweep, its closest-approach time; no refinement
        usable = np.flatnonzero(sw.tca > 0)
        pick = int(usable[np.argmin(sw.miss[usable])]) if usable.size else int(np.argmin(sw.miss))
        psi0, T = float(sw.psi0[pick]), float(sw.tca[pick])
        diag.update(headings=int(sw.psi0.size))
        if T <= 0:
            return finish("unreachable", psi0, T, None, 0, np.nan, [], [])
        sol = _integrate(dyn, start, [psi0], [T], t0, rtol, atol_pos, dense=True)
        miss = float(np.hypot(sol.y[0, -1] - goal[0], sol.y[1, -1] - goal[1]))
        return finish("aren", psi0, T, sol, 0, miss, [], [])

    def search(sw, n_steps, min_gap):
        """Polish every interior local minimum of the miss over psi0; then refine between neighbours where a
        hit may hide (see the docstring) and no converged hit lies within one gap of them; repeat on the new
        minima. Returns the hits (psi0, T, (dense solution, row, miss))."""
        polished: set[float] = set()
        hits: list[tuple[float, float, tuple]] = []  # (psi0, T, (dense solution, row, miss))
        rounds = 0
        iters_total = 0
        n_minima = 0
        for round_ in range(refine_rounds + 1):
            sw = sw.take(np.argsort(sw.psi0))
            n = sw.psi0.size
            prv_i, nxt_i = np.roll(np.arange(n), 1), np.roll(np.arange(n), -1)
            miss = sw.miss
            is_min = (miss <= miss[prv_i]) & (miss < miss[nxt_i]) & sw.interior
            mins = [j for j in np.flatnonzero(is_min) if float(sw.psi0[j]) not in polished]
            mins = sorted(mins, key=lambda j: miss[j])[:max_candidates]
            n_minima += len(mins)
            if mins:
                g_psi, g_T = _initial_guesses(sw, np.array(mins, dtype=int))
                polished.update(float(sw.psi0[j]) for j in mins)
                psi_c, T_c, recs, iters = _polish(dyn, start, goal, g_psi, g_T, t0, rtol, atol_pos, hit_tol,
                                                  dist, newton_iter, 2.0 * H)
                iters_total += iters
                for pc, tc, rc in zip(psi_c, T_c, recs, strict=True):
                    if tc <= H * (1 + 1e-9):
                        hits.append((float(pc), float(tc), rc))
            if round_ == refine_rounds:
                break
            sep = np.hypot(sw.px[nxt_i] - sw.px, sw.py[nxt_i] - sw.py)
            gap = _cyclic_gap(sw.psi0)
            sigma = sw.sigma
            inner, inner_n = sw.interior, sw.interior[nxt_i]
            # (a) the signed miss changes sign between two interior neighbours, and they lie far enough apart
            #     for the bundle between them to cross the goal: on a continuous branch there is a hit in between
            a = inner & inner_n & (sigma * sigma[nxt_i] < 0) & (sep >= 0.5 * (miss + miss[nxt_i]))
            # (b) a polished local minimum next to a guess that never closes in on the goal (the branch ends in
            #     the gap, the optimum may lie beyond the last sample of the branch)
            was_min = np.isin(sw.psi0, np.array(sorted(polished)))
            b = (inner & ~inner_n & was_min) | (~inner & inner_n & was_min[nxt_i])
            # A sign change is refined however close its two closest-approach points lie: next to a fold of the
            # bundle (a small strong core beside the goal) the hit hides in a sliver of headings whose neighbours
            # miss by a metre on either side, and Newton from them fails (tests/test_reliability.py).
            crossing = (a | (b & (sep > separation_tol))) & (gap > min_gap)
            if hits and crossing.any():
                hp = np.array([hh[0] for hh in hits])
                rel = np.mod(hp[None, :] - sw.psi0[:, None] + gap[:, None], TWO_PI)  # hit within one gap each side
                crossing &= ~np.any(rel <= 3.0 * gap[:, None], axis=1)
            if not crossing.any():
                break
            rounds += 1
            frac = np.arange(1, 8) / 8.0
            new = wrap_2pi((sw.psi0[crossing][:, None] + gap[crossing][:, None] * frac[None, :]).ravel())
            add, _ = run_sweep(new, H / n_steps)
            sw = _Sweep.concat(sw, add)
        diag.update(headings=int(sw.psi0.size), refine_rounds=rounds, local_minima=n_minima,
                    newton_iterations=iters_total, hits=len(hits))
        return hits

    hits = search(sw, n_steps, heading_step / 100.0)
    step, retries = heading_step, 0
    while not hits and retries < 2 and grid is None and any(np.isfinite(t_ref) for t_ref in refs.values()):
        # A reference navigation arrived, so a path exists and "unreachable" would be false: the sweep was too
        # coarse for the bundle of extremals that reaches the goal. Sweep again four times finer.
        step, retries = step / 4.0, retries + 1
        sw, n_steps = initial_sweep(step)
        hits = search(sw, n_steps, step / 100.0)
    diag.update(sweep_retries=retries, heading_step=step)
    if not hits and not land_mode:
        return finish("unreachable", np.nan, np.inf, None, 0, np.nan, [], [])
    # de-duplicate (several minima may converge to one extremal), fastest first
    hits.sort(key=lambda hh: hh[1])
    uniq: list[tuple[float, float, tuple]] = []
    for hh in hits:
        if not any(abs(hh[1] - u[1]) <= 1e-6 * u[1] + 1e-9
                   and abs(((hh[0] - u[0]) + np.pi) % TWO_PI - np.pi) <= 1e-6 for u in uniq):
            uniq.append(hh)
    # each hit's converged evaluation is an accurate dense integration: check the miss, the land mask
    s_dense = np.linspace(0.0, 1.0, max(4 * samples, 2001))
    cands, rejected = [], []
    for psi0_, T_, (sol_, row, miss_) in uniq:
        if miss_ > hit_tol:  # pragma: no cover - Newton's own tolerance is 100 x tighter
            continue
        mm = sol_.y.shape[0] // 3
        c = Candidate(T_, psi0_, float(wrap_2pi(sol_.y[2 * mm + row, -1])), miss_)
        on_land = False
        if valid is not None:
            zs = sol_.sol(s_dense)
            on_land = not bool(np.all(np.asarray(valid(zs[row], zs[mm + row]), dtype=bool)))
        (rejected if on_land else cands).append((c, sol_, row))
    if land_mode:
        return _land_answer(field, dyn, start, goal, speed, t0, valid, grid, cands, rejected, finish, diag,
                            rtol=rtol, atol_pos=atol_pos, hit_tol=hit_tol, newton_iter=newton_iter,
                            samples=samples, coast_step=coast_step, wall0=wall0, H=H, source=source, refs=refs,
                            method=method)
    if not cands:
        return finish("blocked" if rejected else "unreachable", np.nan, np.inf, None, 0, np.nan, [],
                      [c for c, _, _ in rejected])
    best, sol_b, row_b = cands[0]
    # the returned path is the fastest hit's own trajectory in that accurate integration
    return finish("optimal", best.initial_heading, best.time, sol_b, row_b, best.miss, [c for c, _, _ in cands],
                  [c for c, _, _ in rejected])


#: Legs this short [m] (or below 1e-9 of the coordinates' magnitude) are flown straight (:func:`_short_leg`).
MIN_LEG = 1e-6


def _check_time_resolution(t0: float, horizon: float, speed: float, hit_tol: float) -> None:
    """Refuse a departure time so large that the float resolution of time there, times the speed, is not well
    below the hit tolerance (at t0 = 1e15 s a time step of 0.125 s is 0.19 m of travel)."""
    eps = float(np.finfo(float).eps)
    limit = TIME_RESOLUTION * hit_tol / (eps * speed) - horizon
    if abs(t0) > limit:
        raise ValueError(f"t0 = {t0!r} s is beyond the time resolution limit |t0| <= {max(limit, 0.0):.3g} s: there "
                         f"the float spacing of time ({np.spacing(abs(t0) + horizon):.3g} s) times the speed "
                         f"({speed:g} m/s) exceeds {TIME_RESOLUTION:g} of hit_tol ({hit_tol:.3g} m); measure time "
                         f"from a nearer origin (a field's time axis can be shifted)")


def _probe_non_finite(field_, start, goal, t0, dist) -> bool:
    """None when the current is finite everywhere on a probe of the solve's region at ``t0`` (a 65 x 65 raster
    over start and goal's bounding box padded by half their distance, and rings round start and goal, radii
    from 1e-4 to 0.3 of the distance, 48 directions), else the probe points in water and their currents.
    ValueError when the start or the goal, or every probe point, lies in a non-finite current."""
    pad = 0.5 * dist
    xs = np.linspace(min(start[0], goal[0]) - pad, max(start[0], goal[0]) + pad, 65)
    ys = np.linspace(min(start[1], goal[1]) - pad, max(start[1], goal[1]) + pad, 65)
    X, Y = np.meshgrid(xs, ys)
    rr = dist * np.geomspace(1e-4, 0.3, 16)[:, None]
    th = np.linspace(0.0, TWO_PI, 48, endpoint=False)[None, :]
    px = np.concatenate([X.ravel(), (start[0] + rr * np.cos(th)).ravel(), (goal[0] + rr * np.cos(th)).ravel(),
                         start[:1], goal[:1]])
    py = np.concatenate([Y.ravel(), (start[1] + rr * np.sin(th)).ravel(), (goal[1] + rr * np.sin(th)).ravel(),
                         start[1:], goal[1:]])
    with np.errstate(all="ignore"):
        cu, cv = field_.velocity(px, py, t0)
    ok = np.isfinite(np.asarray(cu, dtype=float)) & np.isfinite(np.asarray(cv, dtype=float))
    ok = np.broadcast_to(ok, px.shape)
    if not ok.any():
        raise ValueError(f"the current is non-finite everywhere the solver probed ({px.size} points round start "
                         f"and goal at t0 = {t0:g} s): a non-finite current is land, so there is no water")
    for name, k in (("start", -2), ("goal", -1)):
        if not ok[k]:
            raise ValueError(f"{name} {tuple(float(v) for v in (start if k == -2 else goal))} lies in a non-finite "
                             f"current ({float(np.ravel(cu)[k])!r}, {float(np.ravel(cv)[k])!r}) m/s: a non-finite "
                             f"current is land")
    if ok.all():
        return None
    return np.stack([px[ok], py[ok]], axis=-1), np.stack([np.ravel(cu)[ok], np.ravel(cv)[ok]], axis=-1)


def _finite_water(field_, t0, valid, x, y):
    """Water: ``valid`` (if any) and a finite current at ``t0`` (a non-finite current is land)."""
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    with np.errstate(all="ignore"):
        cu, cv = field_.velocity(x, y, t0)
    ok = np.isfinite(np.asarray(cu, dtype=float)) & np.isfinite(np.asarray(cv, dtype=float))
    ok = np.broadcast_to(ok, x.shape)
    return ok & np.asarray(valid(x, y), dtype=bool) if valid is not None else ok.copy()


class _LandFilled:
    """A field whose non-finite current (land, by the package's rule) reads as the current of the nearest probe
    point in water (``points`` (n, 2), ``currents`` (n, 2)) and zero gradient: never flown (it is land), but
    continuous with the water for the integrator's stages that overshoot a coast (a uniform current stays
    uniform; a zero fill made DOP853 crawl across a 0.3 m/s jump at every coast vertex)."""

    def __init__(self, field_, points, currents):
        from scipy.spatial import cKDTree

        self.field = field_
        self.steady = bool(getattr(field_, "steady", False))
        self._tree = cKDTree(points)
        self._fill = np.asarray(currents, dtype=float)

    def velocity(self, x, y, t):
        with np.errstate(all="ignore"):
            u, v = self.field.velocity(x, y, t)
        x, y, u, v = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float),
                                         np.asarray(u, dtype=float), np.asarray(v, dtype=float))
        bad = ~(np.isfinite(u) & np.isfinite(v))
        if not bad.any():
            return u, v
        u, v = u.copy(), v.copy()
        _, k = self._tree.query(np.stack([x[bad], y[bad]], axis=-1))
        u[bad], v[bad] = self._fill[k, 0], self._fill[k, 1]
        return u, v

    def gradient(self, x, y, t):
        with np.errstate(all="ignore"):
            g = [np.asarray(a, dtype=float) for a in self.field.gradient(x, y, t)]
            u, v = self.field.velocity(x, y, t)
        bad = ~(np.isfinite(np.asarray(u, dtype=float)) & np.isfinite(np.asarray(v, dtype=float)))
        for a in g:
            bad = bad | ~np.isfinite(a)
        return tuple(np.where(bad, 0.0, a) for a in g)


def _short_leg(field_, start, goal, speed, t0, method, valid, wall0):
    """A leg shorter than :data:`MIN_LEG`: the straight line at the current of its middle, taken as uniform
    there (where (2.21) gives a constant heading, (5.4)): time |goal - start| / g with the ground speed
    ``g = c.d + sqrt(U0^2 - (c x d)^2)`` along the unit direction d; "unreachable" when the vehicle cannot hold
    that direction."""
    d = goal - start
    L = float(np.hypot(*d))
    ux, uy = d / L
    mid = 0.5 * (start + goal)
    cu, cv = (float(np.ravel(a)[0]) for a in field_.velocity(np.array([mid[0]]), np.array([mid[1]]), t0))
    cross = cu * uy - cv * ux
    disc = speed * speed - cross * cross
    g = cu * ux + cv * uy + math.sqrt(disc) if disc > 0 else -1.0
    diag = {"short_leg": True, "wall_s": _time.perf_counter() - wall0}
    if not g > 0:
        return OptimalSolution(np.inf, np.nan, np.nan, "unreachable", np.nan, None, None, None, None, (), (), 0.0,
                               "leg", {}, method, tuple(start), tuple(goal), speed, t0, diag)
    T = L / g
    psi = float(wrap_2pi(math.atan2(g * uy - cv, g * ux - cu)))
    cand = Candidate(T, psi, psi, 0.0)
    return OptimalSolution(T, psi, psi, "optimal", 0.0, np.array([0.0, T]), np.array([start[0], goal[0]]),
                           np.array([start[1], goal[1]]), np.array([psi, psi]), (cand,), (), T, "leg", {}, method,
                           tuple(start), tuple(goal), speed, t0, diag)


def _field_water(field_):
    """``valid(x, y)`` from the land the field marks (a gridded field's NaN mask), or None."""
    from auv_current_env.scenarios import land_check

    land = land_check(field_)
    if land is None:
        return None
    return functools.partial(_not_land, land)


def _not_land(land, x, y):
    return ~np.asarray(land(x, y), dtype=bool)


def _sliding_heading(cu, cv, ux, uy, speed):
    """The heading [rad] that keeps the ground velocity along the unit vector (ux, uy) at full speed."""
    cross = cu * uy - cv * ux
    along = cu * ux + cv * uy
    g = along + math.sqrt(max(speed * speed - cross * cross, 0.0))
    return math.atan2(g * uy - cv, g * ux - cu)


def _land_answer(field_, dyn, start, goal, speed, t0, valid, grid, cands, rejected, finish, diag, *, rtol,
                 atol_pos, hit_tol, newton_iter, samples, coast_step, wall0, H, source, refs, method):
    """With land: the free answer, the coast route of :mod:`baselines.land` or the grid route, whichever is
    fastest, and its certificate (see :func:`solve_min_time`)."""
    from baselines.land import coast_route

    land_wall = _time.perf_counter()
    free_best = cands[0] if cands else None
    cand_list = [c for c, _, _ in cands]
    rej_list = [c for c, _, _ in rejected]
    info: dict[str, Any] = {"grid": None if grid is None else grid.to_dict(),
                            "free_time": free_best[0].time if free_best else math.inf}

    def result(status, T, psi0, psif, miss, t, x, y, p, route):
        bound = grid.time if grid is not None else math.inf
        lower = grid.lower_bound if grid is not None else math.nan
        info.update(route=route, bound=bound, lower_bound=lower,
                    gap=(T / lower - 1.0) if math.isfinite(lower) and lower > 0 else math.nan,
                    land_s=_time.perf_counter() - land_wall)
        diag["land"] = info
        diag["wall_s"] = _time.perf_counter() - wall0
        return OptimalSolution(float(T), float(wrap_2pi(psi0)), float(wrap_2pi(psif)), status, float(miss),
                               t, x, y, p, tuple(cand_list), tuple(rej_list), H, source, refs, method,
                               tuple(start), tuple(goal), speed, t0, diag)

    if grid is None:
        info.update(bound=math.inf, lower_bound=math.nan, gap=math.nan, route=None)
        if free_best is None:
            diag["land"] = info
            return finish("blocked" if rejected else "unreachable", np.nan, np.inf, None, 0, np.nan, [], rej_list)
        best, sol_b, row_b = free_best
        out = finish("feasible", best.initial_heading, best.time, sol_b, row_b, best.miss, cand_list, rej_list)
        out.diagnostics["land"] = info
        return out
    step = 0.25 * grid.spacing if coast_step is None else _positive(coast_step, "coast_step", "m")
    exclude = step
    s_dense = np.linspace(0.0, 1.0, 1601)

    def shoot(a, b, psi, T, t_start):
        d = float(np.hypot(*(b - a)))
        if d == 0.0:
            return None
        guesses = np.array([psi, psi + 0.05, psi - 0.05])
        Ts = np.full(3, T)
        for g_psi, g_T in zip(guesses, Ts, strict=True):
            try:
                pc, tc, recs, _ = _polish(dyn, a, b, np.array([g_psi]), np.array([g_T]), t_start, rtol,
                                          rtol * max(d, 1.0), hit_tol, d, newton_iter, 4.0 * g_T + 1.0)
            except RuntimeError:  # pragma: no cover - DOP853 failure
                continue
            if recs and recs[0][2] <= hit_tol:
                sol, row, miss = recs[0]
                m = sol.y.shape[0] // 3
                z = sol.sol(s_dense)
                return {"T": float(tc[0]), "psi0": float(pc[0]), "psif": float(sol.y[2 * m + row, -1]),
                        "miss": float(miss), "a": a, "b": b, "x": z[row], "y": z[m + row], "psi": z[2 * m + row],
                        "s": s_dense}
        return None

    def water_check(rec, a_coast, b_coast):
        x, y = rec["x"], rec["y"]
        keep = np.ones(x.size, dtype=bool)
        if a_coast:
            keep &= np.hypot(x - rec["a"][0], y - rec["a"][1]) > exclude
        if b_coast:
            keep &= np.hypot(x - rec["b"][0], y - rec["b"][1]) > exclude
        return bool(np.all(np.asarray(valid(x[keep], y[keep]), dtype=bool)))

    coast = None
    contact = bool(np.any(grid.near_land[1:-1]))
    run = free_best is None or grid.time < free_best[0].time or contact
    info["coast_stage"] = bool(run)
    if run:
        coast = coast_route(field_, grid, speed, valid, shoot, t0=t0, coast_step=step, water_check=water_check)
        if coast is not None:
            info.update(coast_time=coast.time, contacts=coast.contacts, coast=coast.diagnostics)
    t_free = free_best[0].time if free_best else math.inf
    t_coast = coast.time if coast is not None else math.inf
    tol = 1e-9 * grid.time
    if free_best is not None and t_free <= t_coast:
        best, sol_b, row_b = free_best
        out = finish("optimal" if t_free <= grid.time + tol else "feasible", best.initial_heading, best.time,
                     sol_b, row_b, best.miss, cand_list, rej_list)
        lower = grid.lower_bound
        info.update(route="free", bound=grid.time, lower_bound=lower,
                    gap=(t_free / lower - 1.0) if math.isfinite(lower) and lower > 0 else math.nan,
                    land_s=_time.perf_counter() - land_wall)
        out.diagnostics["land"] = info
        return out
    if coast is not None:
        ts, xs, ys, ps = [], [], [], []
        total = coast.time
        elapsed = 0.0
        for piece in coast.pieces:
            if piece[0] == "free":
                rec = piece[1]
                n = max(2, int(round(samples * rec["T"] / total)))
                s = np.linspace(0.0, 1.0, n)
                ts.append(elapsed + s * rec["T"])
                xs.append(np.interp(s, rec["s"], rec["x"]))
                ys.append(np.interp(s, rec["s"], rec["y"]))
                ps.append(np.interp(s, rec["s"], rec["psi"]))
                elapsed += rec["T"]
            else:
                pts, times = piece[1], piece[2]
                mid = 0.5 * (pts[1:] + pts[:-1])
                cu, cv = field_.velocity(mid[:, 0], mid[:, 1], t0 + 0.5 * (times[1:] + times[:-1]))
                d = np.diff(pts, axis=0)
                L = np.hypot(d[:, 0], d[:, 1])
                hd = [_sliding_heading(float(a), float(b), float(dx / ll), float(dy / ll), speed)
                      for a, b, dx, dy, ll in zip(np.atleast_1d(cu), np.atleast_1d(cv), d[:, 0], d[:, 1], L,
                                                  strict=True)]
                ts.append(times[1:])
                xs.append(pts[1:, 0])
                ys.append(pts[1:, 1])
                ps.append(np.array(hd))
                elapsed = float(times[-1])
        t = np.concatenate(ts)
        p = np.unwrap(np.concatenate(ps))
        first, last = coast.pieces[0][1], coast.pieces[-1][1]
        xs_, ys_ = np.concatenate(xs), np.concatenate(ys)
        info["samples_on_land"] = int(np.count_nonzero(~np.asarray(valid(xs_, ys_), dtype=bool)))
        status = "optimal" if coast.time <= grid.time + tol else "feasible"
        return result(status, coast.time, first["psi0"], last["psif"], last["miss"], t, np.concatenate(xs),
                      np.concatenate(ys), p, "coast")
    # neither: the grid route itself (a route in water, flown segment by segment)
    P, times = grid.path, grid.times
    d = np.diff(P, axis=0)
    L = np.hypot(d[:, 0], d[:, 1])
    mid = 0.5 * (P[1:] + P[:-1])
    cu, cv = field_.velocity(mid[:, 0], mid[:, 1], t0 + times[:-1])
    hd = np.array([_sliding_heading(float(a), float(b), float(dx / ll), float(dy / ll), speed)
                   for a, b, dx, dy, ll in zip(np.atleast_1d(cu), np.atleast_1d(cv), d[:, 0], d[:, 1], L,
                                               strict=True)])
    p = np.unwrap(np.concatenate([hd[:1], hd]))
    return result("feasible", grid.time, hd[0], hd[-1], 0.0, times, P[:, 0].copy(), P[:, 1].copy(), p, "grid")


# --------------------------------------------------------------------------------------------------------------
# analytic references


def refine_extremal(field, start, goal, speed: float, initial_heading: float, time_guess: float, *,
                    t0: float = 0.0, rtol: float | None = None, hit_tol: float | None = None, newton_iter: int = 12,
                    samples: int = 201, compiled: bool | None = None) -> OptimalSolution | None:
    """Polish one guess ``(initial_heading, time_guess)`` to an extremal of (2.21) that hits ``goal``.

    A warm start for re-planning: no sweep, only the Newton polish of :func:`solve_min_time` from the guess
    (e.g. the previous plan's heading and remaining time). Returns a solution with status ``"local"`` -- a
    verified hit, but not compared against other extremals, so not certified as the fastest -- or None when
    Newton does not converge within ``2 * time_guess``. ``rtol`` defaults to 1e-9, or :data:`GRIDDED_RTOL` on a
    field with a gridded term (see :func:`solve_min_time`); ``compiled`` as there.
    """
    _check_field(field)
    start = _vec2(start, "start")
    goal = _vec2(goal, "goal")
    speed = _positive(speed, "speed", "m/s")
    t0 = _finite(t0, "t0")
    initial_heading = _finite(initial_heading, "initial_heading")
    time_guess = _positive(time_guess, "time_guess", "s")
    dist = float(np.hypot(*(goal - start)))
    if dist == 0.0:
        raise ValueError("start and goal must differ")
    hit_tol = max(1e-6 * dist, min(1e-3, 1e-3 * dist)) if hit_tol is None else _positive(hit_tol, "hit_tol", "m")
    wall0 = _time.perf_counter()
    dyn = _dynamics(field, speed, compiled)
    rtol = _polish_rtol(dyn, rtol, 1e-9)
    psi_c, T_c, recs, iters = _polish(dyn, start, goal, np.array([float(initial_heading)]),
                                      np.array([time_guess]), t0, rtol, rtol * max(dist, 1.0), hit_tol, dist,
                                      newton_iter, 2.0 * time_guess)
    if not recs or recs[0][2] > hit_tol:
        return None
    sol, row, miss = recs[0]
    psi0, T = float(psi_c[0]), float(T_c[0])
    m = sol.y.shape[0] // 3
    s_ = np.linspace(0.0, 1.0, samples)
    z = sol.sol(s_)
    x, y, p = z[row], z[m + row], z[2 * m + row]
    cand = Candidate(T, float(wrap_2pi(psi0)), float(wrap_2pi(p[-1])), float(miss))
    return OptimalSolution(T, float(wrap_2pi(psi0)), float(wrap_2pi(p[-1])), "local", float(miss), s_ * T, x, y, p,
                           (cand,), (), 2.0 * time_guess, "user", {}, "extremals", tuple(start), tuple(goal), speed,
                           t0, {"newton_iterations": iters, "compiled": dyn.compiled,
                                "wall_s": _time.perf_counter() - wall0})


@dataclass(frozen=True, eq=False)
class AnalyticSolution:
    """A closed-form extremal: arrival ``time`` [s], headings [rad] in [0, 2 pi), and the sampled path."""

    time: float
    initial_heading: float
    final_heading: float
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    psi: np.ndarray

    def to_dict(self) -> dict:
        return _clean({
            **_timing_fields(self),
        })


def shear_extremals(start, goal=(0.0, 0.0), speed: float = 1.544, h: float = 100.0, *,
                    shear_speed: float | None = None, samples: int = 501) -> tuple[AnalyticSolution, ...]:
    """Every extremal of the shear current (5.1) from ``start`` to ``goal``, sorted by time.

    The field is ``u_c = 0, v_c = -U_c x / h`` (U_c = ``shear_speed``, default the vehicle's ``speed`` U0, as
    in the paper). With k = U_c / h, (2.21) reduces to dpsi/dt = -k sin^2(psi), so d(cot psi)/dt = k and::

        T = (cot psi_f - cot psi_0) / k                      (= (h/U0)(cot psi_f - cot psi_0) in the paper)

    psi never crosses a multiple of pi (those are equilibria), so sin(psi) keeps its sign s. Integrating
    (2.1) against psi (Bryson & Ho; the paper's (5.2) for a goal at the origin), with a = U0 / k::

        x = x_f + a (csc psi - csc psi_f)                                                          (5.2a)
        y = y_f - a [G(psi) - G(psi_f)],   G = 1/2 csc cot - 1/2 ln|csc + cot| - c cot,
        c = csc psi_f - x_f / a                                                                    (5.2b)

    which for x_f = y_f = 0 and U_c = U0 is exactly (5.2b). In u = cot psi: csc = s sqrt(1 + u^2) and
    ln|csc + cot| = s asinh(u). The two boundary conditions at the start are solved for (psi_0, psi_f) by
    eliminating csc psi_f with (5.2a) and bracketing the root of (5.2b) in psi_0 on a fine scan of each
    branch (s = +-1, sign of cot psi_f), then Brent's method; only roots with T > 0 are kept.
    """
    start = _vec2(start, "start")
    goal = _vec2(goal, "goal")
    speed = _positive(speed, "speed", "m/s")
    h = _finite(h, "h")
    if h == 0.0:
        raise ValueError("h must be non-zero, got 0")
    uc = speed if shear_speed is None else _finite(shear_speed, "shear_speed")
    if uc == 0.0:
        raise ValueError("shear_speed must be non-zero (a zero shear is a uniform current: use uniform_analytic)")
    if np.array_equal(start, goal):
        raise ValueError("start and goal must differ")
    k = uc / h
    a = speed / k
    X = (start[0] - goal[0]) / a
    Yd = start[1] - goal[1]

    def parts(w, s, branch):
        u0 = np.sinh(w)
        R = np.sqrt(1.0 + u0 * u0) - s * X  # = sqrt(1 + uf^2), so it must be >= 1 (not merely R^2 >= 1)
        with np.errstate(invalid="ignore"):
            uf = np.where(R >= 1.0, branch * np.sqrt(R * R - 1.0), np.nan)
        return u0, uf

    def G(u, s, c):
        return 0.5 * s * np.sqrt(1.0 + u * u) * u - 0.5 * s * np.arcsinh(u) - c * u

    def resid(w, s, branch):
        u0, uf = parts(w, s, branch)
        c = s * np.sqrt(1.0 + uf * uf) - goal[0] / a
        return Yd + a * (G(u0, s, c) - G(uf, s, c))

    sols = []
    wgrid = np.linspace(-12.0, 12.0, 4801)
    for s in (1.0, -1.0):
        for branch in (1.0, -1.0):
            with np.errstate(invalid="ignore"):
                f = resid(wgrid, s, branch)
            ok = np.isfinite(f)
            for i in np.flatnonzero(ok[:-1] & ok[1:] & (np.sign(f[:-1]) * np.sign(f[1:]) <= 0)):
                if f[i] == 0.0 and i > 0 and f[i - 1] == 0.0:
                    continue
                w = brentq(resid, wgrid[i], wgrid[i + 1], args=(s, branch), xtol=1e-15, rtol=1e-15)
                u0, uf = parts(w, s, branch)
                if abs(resid(w, s, branch)) > 1e-6 * max(abs(Yd), 1.0) + 1e-6:
                    continue
                T = (uf - u0) / k
                if T <= 0:
                    continue
                sols.append((float(T), float(u0), float(uf), s))
    out = []
    for T, u0, uf, s in sorted(sols):
        if out and abs(T - out[-1].time) <= 1e-9 * T:
            continue
        out.append(_shear_path(T, u0, uf, s, k, a, goal, samples))
    return tuple(out)


def _cot_to_psi(u, s):
    """Heading with cot(psi) = u and sign(sin psi) = s: in (0, pi) for s > 0, (pi, 2 pi) for s < 0."""
    p = np.arctan2(1.0, u)  # in (0, pi)
    return p if s > 0 else p + np.pi


def _shear_path(T, u0, uf, s, k, a, goal, samples):
    t = np.linspace(0.0, T, samples)
    u = u0 + k * t  # d(cot psi)/dt = k
    csc = s * np.sqrt(1.0 + u * u)
    cscf = s * np.sqrt(1.0 + uf * uf)
    c = cscf - goal[0] / a

    def G(uu, cc):
        return 0.5 * s * np.sqrt(1.0 + uu * uu) * uu - 0.5 * s * np.arcsinh(uu) - cc * uu

    x = goal[0] + a * (csc - cscf)  # (5.2a)
    y = goal[1] - a * (G(u, c) - G(uf, c))  # (5.2b)
    psi = _cot_to_psi(u, s)
    return AnalyticSolution(float(T), float(_cot_to_psi(u0, s)), float(_cot_to_psi(uf, s)), t, x, y, psi)


def shear_analytic(start, goal=(0.0, 0.0), speed: float = 1.544, h: float = 100.0, *,
                   shear_speed: float | None = None, samples: int = 501) -> AnalyticSolution:
    """The minimum-time solution in the shear current (5.1): the fastest of :func:`shear_extremals`.

    Table II (start (-186, 366), goal (0, 0), U0 = 1.544 m/s, h = 100 m) gives t* = 353.489 s,
    psi_0 = 344.981 deg, psi_f = 210.018 deg (the paper's Table III rounds to 353.8 s, 345 deg, 210 deg).
    Raises ValueError when no extremal reaches the goal.
    """
    sols = shear_extremals(start, goal, speed, h, shear_speed=shear_speed, samples=samples)
    if not sols:
        raise ValueError(f"no extremal of the shear current reaches {tuple(goal)} from {tuple(start)}")
    return sols[0]


def uniform_analytic(current, start, goal, speed: float, *, samples: int = 201) -> tuple[AnalyticSolution, ...]:
    """Every constant-heading extremal (5.4) in a uniform ``current`` (a UniformCurrent or (u, v) [m/s]).

    From d = goal - start = (U0 e + c) T with |e| = 1: |d - c T| = U0 T, i.e.::

        (U0^2 - |c|^2) T^2 + 2 (c . d) T - |d|^2 = 0,      heading e = (d - c T) / (U0 T)

    One positive root when the vehicle is faster than the current; zero, one (tangent) or two when it is
    slower (then the goal must lie in the downstream cone of half-angle asin(U0 / |c|)). Returned sorted by
    time (possibly empty).
    """
    if hasattr(current, "u") and hasattr(current, "v"):
        c = _vec2((current.u, current.v), "current")
    else:
        c = _vec2(current, "current")
    start = _vec2(start, "start")
    goal = _vec2(goal, "goal")
    speed = _positive(speed, "speed", "m/s")
    d = goal - start
    dd = float(d @ d)
    if dd == 0.0:
        raise ValueError("start and goal must differ")
    A = speed * speed - float(c @ c)
    B = 2.0 * float(c @ d)
    C = -dd
    roots: list[float] = []
    if abs(A) <= 1e-14 * speed * speed:
        if B > 0:
            roots = [-C / B]
    else:
        disc = B * B - 4.0 * A * C
        if disc >= 0:
            sq = math.sqrt(disc)
            q = -0.5 * (B + math.copysign(sq, B))  # numerically stable pair
            cand = [q / A]
            if q != 0:
                cand.append(C / q)
            roots = sorted({r for r in cand if r > 0 and math.isfinite(r)})
    out = []
    for T in roots:
        e = (d - c * T) / (speed * T)
        psi = float(wrap_2pi(np.arctan2(e[1], e[0])))
        t = np.linspace(0.0, T, samples)
        vel = speed * np.array([np.cos(psi), np.sin(psi)]) + c
        out.append(AnalyticSolution(float(T), psi, psi, t, start[0] + vel[0] * t, start[1] + vel[1] * t,
                                    np.full(samples, psi)))
    return tuple(out)
