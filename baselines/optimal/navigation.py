"""Reference navigations (kinematic: the vehicle points where the law says, at the given speed): the arrival
times of pure pursuit (:func:`pn_arrival_time`) and straight-line tracking (:func:`tracking_arrival_time`) in a
field. Either one bounds the minimum time from above (t* <= t_ref, paper Sec. III-B), which gives the solver its
horizon."""

from __future__ import annotations

import numpy as np

from auv_current_env import checks
from auv_current_env.runge_kutta import rk4
from baselines.guidance import pn_heading, tracking_heading
from baselines.optimal.dynamics import make_dynamics
from baselines.optimal.options import STALL_FRACTION, WorkLimitError, check_field

__all__ = ["pn_arrival_time", "tracking_arrival_time", "GRADIENT_STEP"]


def _reference_arrival(field_, start, goal, speed, law: str, *, t0, dt, max_time, tol, max_correction,
                       max_steps, max_distance, compiled):
    """Arrival times [s] of the reference navigation ``law`` ("pn" or "tracking") from every start of ``start``
    to ``goal``: a float for one (x, y) pair, N times for an (N, 2) array (integrated together). The inputs are
    checked and the defaults resolved by :class:`_Navigation`, whose :meth:`~_Navigation.arrival_times` flies
    at most ``max_steps`` steps; the rules are those of :func:`pn_arrival_time`."""
    navigation = _Navigation(field_, start, goal, speed, law, t0=t0, dt=dt, max_time=max_time, tol=tol,
                             max_correction=max_correction, max_distance=max_distance, compiled=compiled)
    out = navigation.arrival_times(max_steps)
    return float(out[0]) if navigation.single else out


class _Navigation:
    """One reference navigation of a batch of starts: the checked inputs, the resolved defaults (``dt``,
    ``max_time``, ``tol``, ``max_distance``, as :func:`pn_arrival_time` states them), the field's dynamics, and
    the steps of :meth:`arrival_times` (the law's velocity, the arrival test, the step size, the RK4 step)."""

    def __init__(self, field_, start, goal, speed, law: str, *, t0, dt, max_time, tol, max_correction,
                 max_distance, compiled):
        check_field(field_)
        self.law = law
        self.goal = goal = checks.point("goal", goal)
        self.speed = speed = checks.positive("speed", speed, "m/s")
        self.dyn = make_dynamics(field_, speed, compiled)
        self.t0 = checks.finite("t0", t0)
        starts = np.asarray(start, dtype=float)
        self.single = starts.shape == (2,)
        starts = np.atleast_2d(starts)
        if starts.ndim != 2 or starts.shape[1] != 2 or not np.all(np.isfinite(starts)):
            raise ValueError(f"start must be a finite (x, y) pair or an (N, 2) array in m, got shape {starts.shape}")
        self.starts = starts
        scale = float(max(np.max(np.hypot(*(goal - starts).T)), 1e-9))
        self.dt = scale / (50.0 * speed) if dt is None else checks.positive("dt", dt, "s")
        self.max_time = 10.0 * scale / speed if max_time is None else checks.positive("max_time", max_time, "s")
        self.tol = 1e-6 * scale + 1e-9 if tol is None else checks.positive("tol", tol, "m")
        self.max_distance = (10.0 * scale if max_distance is None
                             else checks.positive("max_distance", max_distance, "m"))
        self.max_correction = max_correction
        self.finish_radius = 0.02 * speed * self.dt

    def heading_velocity(self, x, y, u, v, idx):
        """The ground velocity of the starts ``idx`` at (x, y) in the current (u, v), heading as the law says."""
        if self.law == "pn":
            psi = pn_heading(x, y, self.goal)
        else:
            psi = tracking_heading(x, y, self.starts[idx], self.goal, u, v, self.speed, self.max_correction)
        return self.speed * np.cos(psi) + u, self.speed * np.sin(psi) + v

    def velocity(self, x, y, t, idx):
        """The ground velocity of the starts ``idx`` at (x, y) at time ``t``."""
        u, v = self.dyn.velocity(x, y, t)
        return self.heading_velocity(x, y, u, v, idx)

    def arrival(self, rx, ry, r, cu, cv, u1, v1, gradient):
        """Which starts arrive in this step (``r`` = |(rx, ry)|, the distance from the goal), and the time
        ``extra`` [s] they still take."""
        closing = -(rx * u1 + ry * v1) / np.maximum(r, 1e-300)
        # the last stretch: within tol, at the present closing speed; for pursuit within a small radius, in
        # closed form for the local current c taken as uniform there: d/dt (U0 |r| + c.r) = -(U0^2 - |c|^2)
        # along a pure-pursuit path (r = position - goal), so it arrives after (U0 |r| + c.r) / (U0^2 - |c|^2)
        extra = np.where(closing > 0, r / np.maximum(closing, 1e-300), 0.0)
        arrived = r <= self.tol
        if self.law == "pn":
            speed = self.speed
            c2 = cu * cu + cv * cv
            # ... where "locally uniform" holds: the current changes by less than 1e-3 of the closing-speed
            # margin U0 - |c| over the rest (beside a small strong eddy core it does not hold at finish_radius,
            # and the closed form would be off)
            margin = speed - np.sqrt(c2)
            pursuit = (r <= self.finish_radius) & (c2 < (0.9 * speed) ** 2) & (gradient * r <= 1e-3 * margin)
            extra = np.where(pursuit, (speed * r + cu * rx + cv * ry) / (speed * speed - np.where(pursuit, c2, 0.0)),
                             extra)
            arrived |= pursuit
        return arrived, extra

    def step_size(self, xa, ya, ta, r, gradient):
        """The step of each start: ``dt``, shrunk near the goal (pursuit turns fast there), where the current
        changes on a short time scale (|grad V| h <= GRADIENT_STEP: in a small strong eddy core the fixed step
        alone is not accurate enough), and never past ``max_time``. WorkLimitError where it stalls."""
        t0, dt = self.t0, self.dt
        h = np.minimum(np.minimum(dt, 0.25 * r / self.speed), t0 + self.max_time - ta)
        h = np.minimum(h, GRADIENT_STEP / np.maximum(gradient, 1e-300))
        stalled = (h < STALL_FRACTION * dt) & (ta - t0 + h < self.max_time)
        if stalled.any():
            k = int(np.flatnonzero(stalled)[0])
            raise WorkLimitError(
                f"the {self.law} reference navigation stalled at ({xa[k]:.6g}, {ya[k]:.6g}) m, {r[k]:.3g} m from "
                f"the goal: its step fell to {h[k]:.3g} s (below {STALL_FRACTION:g} of dt = {dt:.3g} s) where the "
                f"current's gradient is {gradient[k]:.3g} 1/s; a singular field there (e.g. a VorticalSource "
                f"without a core at the goal)? Give the source a core_radius or speed_limit")
        return np.maximum(h, 1e-12)

    def advance(self, idx, xa, ya, ta, u1, v1, h):
        """One RK4 step (:func:`~auv_current_env.runge_kutta.rk4`) of length ``h`` of the starts ``idx`` from
        (xa, ya) at ``ta``, velocity (u1, v1) there: the new positions (2, m)."""
        return rk4(lambda t, z: np.array(self.velocity(z[0], z[1], t, idx)), ta, np.array([xa, ya]), h,
                   np.array([u1, v1]))

    def arrival_times(self, max_steps):
        """The arrival time [s] of every start (inf where it does not arrive), after at most ``max_steps``
        steps: each step records the starts that arrive, ends those that time out, are carried beyond
        ``max_distance`` or meet a non-finite current or state, and moves the others."""
        goal, t0 = self.goal, self.t0
        n = self.starts.shape[0]
        x, y = self.starts[:, 0].copy(), self.starts[:, 1].copy()
        t = np.full(n, t0)
        out = np.full(n, np.inf)
        active = np.ones(n, dtype=bool)
        steps = 0
        while active.any() and steps < max_steps:
            steps += 1
            idx = np.flatnonzero(active)
            xa, ya, ta = x[idx], y[idx], t[idx]
            rx, ry = xa - goal[0], ya - goal[1]
            r = np.hypot(rx, ry)
            cu, cv, ux, uy, vx, vy = self.dyn.flow(xa, ya, ta)
            u1, v1 = self.heading_velocity(xa, ya, cu, cv, idx)
            gradient = np.sqrt(ux * ux + uy * uy + vx * vx + vy * vy)
            arrived, extra = self.arrival(rx, ry, r, cu, cv, u1, v1, gradient)
            if arrived.any():
                out[idx[arrived]] = (ta + extra)[arrived] - t0
            # a non-finite current (land, by the package's rule) or state: this start does not arrive
            lost = ~(np.isfinite(r) & np.isfinite(u1) & np.isfinite(v1) & np.isfinite(gradient))
            timeout = ((ta - t0 >= self.max_time) | (r > self.max_distance) | lost) & ~arrived
            done = arrived | timeout
            active[idx[done]] = False
            keep = ~done
            if not keep.any():
                break
            if not keep.all():
                idx, xa, ya, ta, r, u1, v1 = idx[keep], xa[keep], ya[keep], ta[keep], r[keep], u1[keep], v1[keep]
                gradient = gradient[keep]
            h = self.step_size(xa, ya, ta, r, gradient)
            x[idx], y[idx] = self.advance(idx, xa, ya, ta, u1, v1, h)
            t[idx] = ta + h
        return out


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
    metres (default 1e-6 |goal - start|), the last stretch covered at the closing speed. Checked against a
    tight adaptive integration, also with the goal in a strong eddy core a few metres wide
    (``docs/reliability.md`` has the accuracy). Returns ``inf`` when the vehicle has not arrived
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
