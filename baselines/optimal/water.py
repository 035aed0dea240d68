"""Land in the solve: non-finite currents read as land (:func:`probe_non_finite`, :func:`finite_water`,
:class:`LandFilled`), the field's own land mask (:func:`field_water`), the closed-form answer of a very short leg
(:func:`short_leg`), and the answer with land (:func:`land_answer`: the free extremals, the coast route of
:mod:`~baselines.optimal.coast` or its grid route, with the certificate). Without land none of this runs but the probe.
"""

from __future__ import annotations

import functools
import math
import time as _time
from typing import Any

import numpy as np

from baselines.guidance import wrap_2pi
from baselines.optimal.ground import sliding_heading
from baselines.optimal.options import TWO_PI
from baselines.optimal.polish import polish
from baselines.optimal.solution import Candidate, OptimalSolution, no_path

__all__ = ["probe_non_finite", "finite_water", "LandFilled", "short_leg", "field_water", "land_answer"]


def probe_non_finite(field_, start, goal, t0, dist) -> bool:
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


def finite_water(field_, t0, valid, x, y):
    """Water: ``valid`` (if any) and a finite current at ``t0`` (a non-finite current is land)."""
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    with np.errstate(all="ignore"):
        cu, cv = field_.velocity(x, y, t0)
    ok = np.isfinite(np.asarray(cu, dtype=float)) & np.isfinite(np.asarray(cv, dtype=float))
    ok = np.broadcast_to(ok, x.shape)
    return ok & np.asarray(valid(x, y), dtype=bool) if valid is not None else ok.copy()


class LandFilled:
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


def short_leg(field_, start, goal, speed, t0, method, valid, wall0):
    """A leg shorter than :data:`~baselines.optimal.MIN_LEG`: the straight line at the current of its middle,
    taken as uniform there (where (2.21) gives a constant heading, (5.4)): time |goal - start| / g with the ground
    speed ``g = c.d + sqrt(U0^2 - (c x d)^2)`` along the unit direction d; "unreachable" when the vehicle cannot
    hold that direction."""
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
        return no_path("unreachable", horizon=0.0, horizon_source="leg", reference_times={}, method=method,
                       start=tuple(start), goal=tuple(goal), speed=speed, t0=t0, diagnostics=diag)
    T = L / g
    psi = float(wrap_2pi(math.atan2(g * uy - cv, g * ux - cu)))
    cand = Candidate(T, psi, psi, 0.0)
    return OptimalSolution(time=T, initial_heading=psi, final_heading=psi, status="optimal", miss=0.0,
                           t=np.array([0.0, T]), x=np.array([start[0], goal[0]]), y=np.array([start[1], goal[1]]),
                           psi=np.array([psi, psi]), candidates=(cand,), rejected=(), horizon=T, horizon_source="leg",
                           reference_times={}, method=method, start=tuple(start), goal=tuple(goal), speed=speed,
                           t0=t0, diagnostics=diag)


def field_water(field_):
    """``valid(x, y)`` from the land the field marks (a gridded field's NaN mask), or None."""
    from auv_current_env.scenarios import land_check

    land = land_check(field_)
    if land is None:
        return None
    return functools.partial(_not_land, land)


def _not_land(land, x, y):
    return ~np.asarray(land(x, y), dtype=bool)


def land_answer(solve, cands, rejected):
    """With land: the free answer, the coast route of :mod:`~baselines.optimal.coast` or the grid route, whichever is
    fastest, and its certificate (see :func:`~baselines.optimal.solve_min_time`).

    ``solve`` is the solve in progress (``baselines.optimal.solve``): its problem, settings, grid route, horizon
    and diagnostics, and its ``finish`` (the result of a free extremal); ``cands`` and ``rejected`` the verified
    free hits in water and on land, ``(Candidate, dense solution, row)`` each, fastest first.
    """
    from baselines.optimal.coast import coast_route

    field_, dyn, speed, t0 = solve.field, solve.dyn, solve.speed, solve.t0
    valid, grid, finish, diag, wall0 = solve.valid, solve.grid, solve.finish, solve.diag, solve.wall0
    rtol, hit_tol = solve.rtol, solve.hit_tol
    newton_iter, samples, coast_step = solve.options.newton_iter, solve.options.samples, solve.options.coast_step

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
        return OptimalSolution(time=float(T), initial_heading=float(wrap_2pi(psi0)),
                               final_heading=float(wrap_2pi(psif)), status=status, miss=float(miss), t=t, x=x, y=y,
                               psi=p, candidates=tuple(cand_list), rejected=tuple(rej_list), **solve.context())

    if grid is None:
        info.update(bound=math.inf, lower_bound=math.nan, gap=math.nan, route=None)
        if free_best is None:
            diag["land"] = info
            return finish("blocked" if rejected else "unreachable", np.nan, np.inf, None, 0, np.nan, [], rej_list)
        best, sol_b, row_b = free_best
        out = finish("feasible", best.initial_heading, best.time, sol_b, row_b, best.miss, cand_list, rej_list)
        out.diagnostics["land"] = info
        return out
    step = 0.25 * grid.spacing if coast_step is None else coast_step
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
                pc, tc, recs, _ = polish(dyn, a, b, np.array([g_psi]), np.array([g_T]), t_start, rtol,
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
                hd = [sliding_heading(float(a), float(b), float(dx / ll), float(dy / ll), speed)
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
    hd = np.array([sliding_heading(float(a), float(b), float(dx / ll), float(dy / ll), speed)
                   for a, b, dx, dy, ll in zip(np.atleast_1d(cu), np.atleast_1d(cv), d[:, 0], d[:, 1], L,
                                               strict=True)])
    p = np.unwrap(np.concatenate([hd[:1], hd]))
    return result("feasible", grid.time, hd[0], hd[-1], 0.0, times, P[:, 0].copy(), P[:, 1].copy(), p, "grid")
