"""A straight segment flown at full speed holding its ground track: the ground speed along a unit direction d in
a current c, ``g = c.d + sqrt(U0^2 - (c x d)^2)`` (:func:`ground_speed`, the one place this formula is written),
the heading that holds it (:func:`sliding_heading`), and the time of a polyline flown that way
(:func:`segment_times`: the edges of the grid stage, the coast chords of the coast route)."""

from __future__ import annotations

import math

import numpy as np

from auv_current_env.runge_kutta import rk4

__all__ = ["ground_speed", "sliding_heading", "segment_times"]

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(8)


def ground_speed(cu, cv, dx, dy, speed):
    """Ground speed along the unit direction (dx, dy) at full ``speed`` in current (cu, cv); NaN where the
    vehicle cannot hold that direction."""
    along = cu * dx + cv * dy
    cross = cu * dy - cv * dx
    disc = speed * speed - cross * cross
    with np.errstate(invalid="ignore"):
        g = along + np.sqrt(disc)
    return np.where((disc > 0) & (g > 0), g, np.nan)


def sliding_heading(cu, cv, ux, uy, speed) -> float:
    """The heading [rad] that keeps the ground velocity along the unit vector (ux, uy) at full ``speed`` in the
    current (cu, cv) (scalars): the direction of g (ux, uy) - c, with g the :func:`ground_speed`; NaN where the
    vehicle cannot hold that direction."""
    g = float(ground_speed(cu, cv, ux, uy, speed))
    return math.atan2(g * uy - cv, g * ux - cu)


def segment_times(field, points: np.ndarray, speed: float, t0: float = 0.0) -> np.ndarray:
    """Time [s] to fly each straight segment of the polyline ``points`` (n, 2) at full ``speed`` holding the
    ground track, 8-point Gauss quadrature of ds / g per segment (in time order on a time-varying field:
    each segment's current at its start time plus the elapsed time, four sub-steps). inf where the vehicle
    cannot hold a segment."""
    p = np.asarray(points, dtype=float)
    d = np.diff(p, axis=0)
    L = np.hypot(d[:, 0], d[:, 1])
    ux, uy = d[:, 0] / np.where(L > 0, L, 1.0), d[:, 1] / np.where(L > 0, L, 1.0)
    s = 0.5 * (_GAUSS_X + 1.0)
    if getattr(field, "steady", False):
        X = p[:-1, 0, None] + s[None, :] * d[:, 0, None]
        Y = p[:-1, 1, None] + s[None, :] * d[:, 1, None]
        cu, cv = field.velocity(X, Y, t0)
        g = ground_speed(cu, cv, ux[:, None], uy[:, None], speed)
        out = 0.5 * L * np.sum(_GAUSS_W[None, :] / g, axis=1)
        return np.where(np.isfinite(out) | (L == 0), np.where(L == 0, 0.0, out), np.inf)
    out = np.empty(L.size)
    t = float(t0)
    for k in range(L.size):
        # dt/ds = 1 / g(x(s), t): RK4 over four sub-steps of the segment
        n = 4
        h = L[k] / n
        tk = t

        def rate(sv, tv, k=k):
            cu, cv = field.velocity(np.array([p[k, 0] + sv * ux[k]]), np.array([p[k, 1] + sv * uy[k]]), tv)
            g = ground_speed(float(np.asarray(cu).ravel()[0]), float(np.asarray(cv).ravel()[0]), ux[k], uy[k],
                              speed)
            return 1.0 / g

        for i in range(n):
            tk = rk4(rate, i * h, tk, h)
        out[k] = tk - t if np.isfinite(tk) else np.inf
        t = tk
    return out

