"""Independent references for the tests: the equations written out again here, integrated by scipy at tight
tolerance, never through the project's own integrators."""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp


def _zermelo(field, speed):
    """(2.1) + (2.21) written out here, independent of the solver's own right-hand side: ``rhs(t, (x, y, psi))``."""

    def rhs(t, z):
        x, y, p = z
        u, v = field.velocity(np.array(x), np.array(y), t)
        ux, uy, vx, vy = (float(g) for g in field.gradient(np.array(x), np.array(y), t))
        c, s = math.cos(p), math.sin(p)
        return [speed * c + float(u), speed * s + float(v), s * s * vx + (ux - vy) * s * c - c * c * uy]

    return rhs


def reintegrate_miss(field, start, goal, psi0, T, speed, t0=0.0) -> float:
    """Independent check of a reported hit: (2.1) + (2.21) written out here, scipy DOP853 at tight tolerance;
    returns the distance [m] from the goal at the reported time."""

    rhs = _zermelo(field, speed)

    sol = solve_ivp(rhs, (t0, t0 + T), [start[0], start[1], psi0], method="DOP853", rtol=1e-11, atol=1e-9)
    assert sol.success
    return float(math.hypot(sol.y[0, -1] - goal[0], sol.y[1, -1] - goal[1]))


def reintegrate_path(field, start, psi0, T, speed, t0=0.0, samples=2001):
    """Independent re-integration of an extremal, as :func:`reintegrate_miss`: the positions ``(x, y)`` [m] at
    ``samples`` evenly spaced times over ``[t0, t0 + T]`` (scipy DOP853, dense output, tight tolerance)."""

    rhs = _zermelo(field, speed)

    times = np.linspace(t0, t0 + T, samples)
    sol = solve_ivp(rhs, (t0, t0 + T), [start[0], start[1], psi0], method="DOP853", rtol=1e-11, atol=1e-9,
                    t_eval=times)
    assert sol.success
    return sol.y[0], sol.y[1]
