"""The sweep: every initial heading at once, fixed-step RK4 of (2.1) + (2.21), the closest approach to the goal
of each found to sub-step accuracy by cubic Hermite interpolation of the steps; and Newton's starting points at
the local minima of the miss (:func:`initial_guesses`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from baselines.optimal.dynamics import Dynamics
from baselines.optimal.options import TWO_PI

__all__ = ["Sweep", "sweep_headings", "cyclic_gap", "initial_guesses"]


@dataclass
class Sweep:
    """Closest approach to the goal (at the origin) of every swept heading."""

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

    def take(self, order: np.ndarray) -> Sweep:
        return Sweep(*(getattr(self, f)[order] for f in ("psi0", "miss", "tca", "px", "py", "vx", "vy", "psi",
                                                          "interior")), self.max_turn)

    @staticmethod
    def concat(a: Sweep, b: Sweep) -> Sweep:
        return Sweep(*(np.concatenate([getattr(a, f), getattr(b, f)])
                        for f in ("psi0", "miss", "tca", "px", "py", "vx", "vy", "psi", "interior")),
                      max(a.max_turn, b.max_turn))


def _hermite(p0, v0, p1, v1, h, s):
    """Cubic Hermite position and velocity on a step of length h at fraction s in [0, 1]."""
    s2 = s * s
    s3 = s2 * s
    pos = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * h * v0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * h * v1
    vel = ((6 * s2 - 6 * s) * p0 + (-6 * s2 + 6 * s) * p1) / h + (3 * s2 - 4 * s + 1) * v0 + (3 * s2 - 2 * s) * v1
    return pos, vel


def sweep_headings(dyn: Dynamics, start_rel, psi0, t0, dt, n_steps, valid, origin) -> Sweep:
    """Integrate (2.1) + (2.21) for all ``psi0`` at once; coordinates relative to the goal (goal = 0).

    A step too long for the field (e.g. the first sweep in a fast solid-body rotation, 16 rad per step) makes RK4 blow
    up to inf / nan: those samples count as infinitely far, and their heading change per step as infinite, so
    :func:`~baselines.optimal.solve_min_time` sweeps again with a shorter step -- without overflow warnings.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        return _sweep_unguarded(dyn, start_rel, psi0, t0, dt, n_steps, valid, origin)


def _sweep_unguarded(dyn: Dynamics, start_rel, psi0, t0, dt, n_steps, valid, origin) -> Sweep:
    n = psi0.size
    h = dt
    X, Y, P, VX, VY = dyn.sweep(start_rel, psi0, t0, h, n_steps, origin)
    D2, last = _squared_distances_in_water(X, Y, valid, origin, n_steps)
    k = np.argmin(D2, axis=0)
    cols = np.arange(n)
    tca, cx, cy, cvx, cvy, cpsi = _refined_closest_approach(X, Y, VX, VY, P, k, last, h, cols)
    t_last = np.maximum(last, 0) * h
    interior = (tca > 1e-9 * h) & (tca < t_last - 1e-9 * h) & (last > 0)
    # the largest heading change per step up to the closest approach (step-size check)
    dP = np.abs(np.diff(P, axis=0))
    dP[~np.isfinite(dP)] = np.inf
    dP = np.where(np.arange(n_steps)[:, None] < np.maximum(k, 1)[None, :], dP, 0.0)
    return Sweep(np.asarray(psi0, dtype=float), np.hypot(cx, cy), tca, cx, cy, cvx, cvy, cpsi, interior,
                 float(dP.max()) if dP.size else 0.0)


def _squared_distances_in_water(X, Y, valid, origin, n_steps):
    """``(D2, last)``: the squared distance to the goal of every sampled point (inf where non-finite or after the
    path first leaves ``valid`` water) and each path's last grid index in water."""
    ox, oy = origin
    D2 = X * X + Y * Y
    D2[~np.isfinite(D2)] = np.inf
    last = np.full(X.shape[1], n_steps)  # last grid index of valid water
    if valid is not None:
        ok = np.asarray(valid(X + ox, Y + oy), dtype=bool)
        if ok.shape != X.shape:
            ok = np.broadcast_to(ok, X.shape)
        bad = ~ok
        first_bad = np.where(bad.any(axis=0), np.argmax(bad, axis=0), n_steps + 1)
        last = first_bad - 1
        D2 = np.where(np.arange(n_steps + 1)[:, None] <= last[None, :], D2, np.inf)
    return D2, last


def _refined_closest_approach(X, Y, VX, VY, P, k, last, h, cols):
    """The closest approach of each path between its grid points ``k - 1`` and ``k + 1`` (clipped to its water):
    Hermite sampling of the two steps and a parabola in d^2, never worse than the best sample. Returns its time
    ``tca`` [s from the sweep's start], position ``(cx, cy)`` and velocity ``(cvx, cvy)`` relative to the goal,
    and heading ``cpsi``."""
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

    def at(sig_star):
        """The Hermite segment (its ends and local parameter) holding the refined point, and the point."""
        leftc = sig_star < 0
        ia1 = np.where(leftc, lo, k)
        ib1 = np.where(leftc, k, hi)
        s1 = np.where(ia1 == ib1, 0.0, np.where(leftc, sig_star + 1.0, sig_star))
        cx, cvx = _hermite(X[ia1, cols], VX[ia1, cols], X[ib1, cols], VX[ib1, cols], h, s1)
        cy, cvy = _hermite(Y[ia1, cols], VY[ia1, cols], Y[ib1, cols], VY[ib1, cols], h, s1)
        return ia1, ib1, s1, cx, cvx, cy, cvy

    ia1, ib1, s1, cx, cvx, cy, cvy = at(sig_star)
    worse = cx * cx + cy * cy > d2[best_sample, cols]
    if worse.any():
        sig_star = np.where(worse, sig[best_sample, 0], sig_star)
        ia1, ib1, s1, cx, cvx, cy, cvy = at(sig_star)
    tca = (ia1 + s1 * (ib1 - ia1)) * h
    tca = np.where(ia1 == ib1, k * h, tca)
    cpsi = P[ia1, cols] + s1 * (P[ib1, cols] - P[ia1, cols])
    return tca, cx, cy, cvx, cvy, cpsi




def cyclic_gap(psi_sorted):
    nxt = np.roll(psi_sorted, -1)
    nxt[-1] += TWO_PI
    return nxt - psi_sorted


def initial_guesses(sw: Sweep, mins: np.ndarray):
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
