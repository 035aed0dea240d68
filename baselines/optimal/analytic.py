"""Closed-form references: the shear current (5.1) and its extremals (5.2) (:func:`shear_extremals`,
:func:`shear_analytic`; Bryson & Ho), and a uniform current, where (2.21) gives a constant heading (5.4)
(:func:`uniform_analytic`); and the still-water island, the shortest path round a disc
(:func:`tangent_arc_tangent`)."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from auv_current_env import checks
from auv_current_env.vehicle import R2D4Params
from baselines.guidance import wrap_2pi
from baselines.optimal.solution import AnalyticSolution

__all__ = ["shear_extremals", "shear_analytic", "uniform_analytic", "tangent_arc_tangent"]


def shear_extremals(start, goal=(0.0, 0.0), speed: float = R2D4Params().design_speed, h: float = 100.0, *,
                    shear_speed: float | None = None, samples: int = 501) -> tuple[AnalyticSolution, ...]:
    """Every extremal of the shear current (5.1) from ``start`` to ``goal``, sorted by time.

    The field is ``u_c = 0, v_c = -U_c x / h`` (U_c = ``shear_speed``, default the vehicle's ``speed`` U0, as
    in the paper; ``speed`` defaults to R2D4's design speed, ``R2D4Params().design_speed``). With k = U_c / h,
    (2.21) reduces to dpsi/dt = -k sin^2(psi), so d(cot psi)/dt = k and::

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
    start = checks.point("start", start)
    goal = checks.point("goal", goal)
    speed = checks.positive("speed", speed, "m/s")
    h = checks.finite("h", h)
    if h == 0.0:
        raise ValueError("h must be non-zero, got 0")
    uc = speed if shear_speed is None else checks.finite("shear_speed", shear_speed)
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


def shear_analytic(start, goal=(0.0, 0.0), speed: float = R2D4Params().design_speed, h: float = 100.0, *,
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
        c = checks.point("current", (current.u, current.v))
    else:
        c = checks.point("current", current)
    start = checks.point("start", start)
    goal = checks.point("goal", goal)
    speed = checks.positive("speed", speed, "m/s")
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


def tangent_arc_tangent(start, goal, centre, radius: float) -> float:
    """Length [m] of the shortest path from ``start`` to ``goal`` around a disc (``centre``, ``radius``): the
    straight segment when it clears the disc, else tangent, arc, tangent (the closed form of the still-water
    island: time = length / speed)."""
    s = np.asarray(start, dtype=float) - np.asarray(centre, dtype=float)
    g = np.asarray(goal, dtype=float) - np.asarray(centre, dtype=float)
    R = float(radius)
    ds_, dg = float(np.hypot(*s)), float(np.hypot(*g))
    if ds_ <= R or dg <= R:
        raise ValueError("start and goal must lie outside the disc")
    d = g - s
    u = float(np.clip(-(s @ d) / (d @ d), 0.0, 1.0))
    if np.hypot(*(s + u * d)) >= R:
        return float(np.hypot(*d))
    ls, lg = math.sqrt(ds_ * ds_ - R * R), math.sqrt(dg * dg - R * R)
    between = math.acos(float(np.clip((s @ g) / (ds_ * dg), -1.0, 1.0)))
    arc = between - math.acos(R / ds_) - math.acos(R / dg)
    return ls + lg + R * arc
