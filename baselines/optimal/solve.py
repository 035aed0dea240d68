"""The solve: :func:`solve_min_time` checks the problem and runs its steps in order (horizon, sweep, search with
refinement and polish, verification, the land stages), each step a method of :class:`MinTimeSolve` on the
state they share."""

from __future__ import annotations

import functools
import math
import time as _time
from collections.abc import Sequence
from typing import Any

import numpy as np

from auv_current_env import checks
from baselines.guidance import wrap_2pi
from baselines.optimal.dynamics import make_dynamics
from baselines.optimal.navigation import pn_arrival_time, tracking_arrival_time
from baselines.optimal.options import (
    MAX_SWEEP_STEPS,
    TIME_RESOLUTION,
    TWO_PI,
    SolverOptions,
    WorkLimitError,
    check_field,
    solver_options,
)
from baselines.optimal.polish import integrate, polish, polish_rtol, sampled_path
from baselines.optimal.solution import Candidate, OptimalSolution, no_path
from baselines.optimal.sweep import Sweep, cyclic_gap, initial_guesses, sweep_headings
from baselines.optimal.water import LandFilled, field_water, finite_water, land_answer, probe_non_finite, short_leg

__all__ = ["solve_min_time", "MinTimeSolve", "reference_horizon", "check_time_resolution", "LONG_HORIZON", "MIN_LEG"]


#: A user horizon above this many |goal - start| / speed is replaced by a reference navigation's bound when shorter.
LONG_HORIZON = 100.0


def reference_horizon(field_, start, goal, speed, t0, horizon, margin, factor, dist, pn_dt, compiled):
    refs: dict[str, float] = {}
    if horizon is not None:
        user = checks.positive("horizon", horizon, "s")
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


def solve_min_time(field, start: Sequence[float], goal: Sequence[float], speed: float,
                   options: SolverOptions | None = None, **overrides) -> OptimalSolution:
    """Minimum-time path from ``start`` to ``goal`` at constant ``speed`` through ``field`` (see
    :mod:`baselines.optimal`).

    Parameters
    ----------
    field : a current field (``velocity(x, y, t)`` and ``gradient(x, y, t)``), steady or time-varying. A current
        that is NaN or infinite is land (the package's rule, as in the env): when a probe of the region finds
        one, the land stages run with the water where the current at ``t0`` is finite; a start or goal in a
        non-finite current, or a field non-finite at every probe point, is a ValueError.
    start, goal : (x, y) [m], finite and distinct. Legs shorter than :data:`MIN_LEG` (1e-6 m, or 1e-9 of the
        coordinates' magnitude) are the straight line at the local current, in closed form (horizon source
        "leg").
    speed : the vehicle's advance speed U0 [m/s], positive.
    options : the solver's settings, a :class:`~baselines.optimal.SolverOptions` (each setting is documented
        there); default ``SolverOptions()``.
    **overrides : settings of :class:`~baselines.optimal.SolverOptions` by name (``valid=``, ``horizon=``, ...),
        replacing those of ``options``; an unknown name is a TypeError (and a ValueError) suggesting the closest
        setting.
    """
    wall0 = _time.perf_counter()
    check_field(field)
    start = checks.point("start", start)
    goal = checks.point("goal", goal)
    speed = checks.positive("speed", speed, "m/s")
    options = solver_options(options, overrides, "solve_min_time()")
    return MinTimeSolve(field, start, goal, speed, options, wall0).run()


class MinTimeSolve:
    """One solve of :func:`solve_min_time` in progress: the problem, the settings resolved for it, and what its
    steps share (dynamics, horizon, reference times, diagnostics). :meth:`run` runs the steps."""

    def __init__(self, field, start: np.ndarray, goal: np.ndarray, speed: float, options: SolverOptions,
                 wall0: float) -> None:
        self.field = field
        self.start = start
        self.goal = goal
        self.speed = speed
        self.options = options
        self.t0 = options.t0
        self.wall0 = wall0
        self.valid = None
        self.grid = None
        self.diag: dict[str, Any] = {}

    def run(self) -> OptimalSolution:
        o = self.options
        field, start, goal, speed, t0 = self.field, self.start, self.goal, self.speed, self.t0
        dist = float(np.hypot(*(goal - start)))
        if dist == 0.0:
            raise ValueError("start and goal must differ (the minimum time is trivially 0)")
        self.dist = dist
        hit_tol = max(1e-6 * dist, min(1e-3, 1e-3 * dist)) if o.hit_tol is None else o.hit_tol
        self.hit_tol = hit_tol
        reach = 10.0 * dist / speed  # the reference navigations' longest flight
        check_time_resolution(t0, reach if o.horizon is None else min(o.horizon, reach), speed, hit_tol)
        self.separation_tol = 0.02 * dist if o.separation_tol is None else o.separation_tol
        valid = o.valid
        if valid is None:
            valid = field_water(field)
        probe = probe_non_finite(field, start, goal, t0, dist)
        if probe is not None:
            # a non-finite current is land (the package's rule, as a gridded field's NaN cells are): the water is
            # where it is finite, and the paths are integrated in the field with its land filled with zero current
            # (as a gridded field's land nodes are), so a free piece that ends on such a coast stays finite
            valid = functools.partial(finite_water, field, t0, valid)
            field = LandFilled(field, *probe)
            self.field = field
        self.valid = valid
        if valid is not None:
            for name, pt in (("start", start), ("goal", goal)):
                if not bool(np.all(valid(np.array([pt[0]]), np.array([pt[1]])))):
                    raise ValueError(f"{name} {tuple(pt)} is not in valid water (valid(x, y) is False there)")
        if dist <= max(MIN_LEG, 1e-9 * float(np.max(np.abs(np.concatenate([start, goal]))))):
            return short_leg(field, start, goal, speed, t0, o.method, valid, self.wall0)

        self.dyn = make_dynamics(field, speed, o.compiled)
        self.rtol = polish_rtol(self.dyn, o.rtol, 1e-10)
        land_mode = valid is not None and o.method == "extremals"
        self.find_horizon(land_mode)
        self.diag = {"reference_s": _time.perf_counter() - self.wall0, "compiled": self.dyn.compiled,
                     "rtol": self.rtol}
        if self.H / self.dt > MAX_SWEEP_STEPS:
            raise WorkLimitError(f"the sweep would take {self.H / self.dt:.3g} RK4 steps (horizon {self.H:.6g} s / "
                                 f"sweep_dt {self.dt:.6g} s), more than MAX_SWEEP_STEPS = {MAX_SWEEP_STEPS}: give a "
                                 f"larger sweep_dt or a shorter horizon")
        sw, n_steps = self.initial_sweep(o.heading_step)
        self.atol_pos = self.rtol * max(dist, 1.0)
        if o.method == "aren":
            return self.aren(sw)
        hits = self.search(sw, n_steps, o.heading_step / 100.0)
        step, retries = o.heading_step, 0
        arrived = any(np.isfinite(t_ref) for t_ref in self.refs.values())
        while not hits and retries < 2 and self.grid is None and arrived:
            # A reference navigation arrived, so a path exists and "unreachable" would be false: the sweep was too
            # coarse for the bundle of extremals that reaches the goal. Sweep again four times finer.
            step, retries = step / 4.0, retries + 1
            sw, n_steps = self.initial_sweep(step)
            hits = self.search(sw, n_steps, step / 100.0)
        self.diag.update(sweep_retries=retries, heading_step=step)
        if not hits and not land_mode:
            return self.finish("unreachable", np.nan, np.inf, None, 0, np.nan, [], [])
        cands, rejected = self.verify(hits)
        if land_mode:
            return land_answer(self, cands, rejected)
        if not cands:
            return self.finish("blocked" if rejected else "unreachable", np.nan, np.inf, None, 0, np.nan, [],
                               [c for c, _, _ in rejected])
        best, sol_b, row_b = cands[0]
        # the returned path is the fastest hit's own trajectory in that accurate integration
        return self.finish("optimal", best.initial_heading, best.time, sol_b, row_b, best.miss,
                           [c for c, _, _ in cands], [c for c, _, _ in rejected])

    def find_horizon(self, land_mode: bool) -> None:
        """The horizon ``H`` [s], where it came from and the reference times; the sweep's step ``dt``. With land
        the grid route (:func:`~baselines.optimal.grid.grid_route`, kept as ``grid``) is found first: its time is the
        horizon (a route in water, so a bound; pursuit ignores land)."""
        o = self.options
        field, start, goal, speed, t0, dist = self.field, self.start, self.goal, self.speed, self.t0, self.dist
        if land_mode:
            from baselines.optimal.grid import grid_route

            self.grid = grid_route(field, start, goal, speed, self.valid, t0=t0, domain=o.land_domain,
                                   nodes=o.land_grid)
        long_user = o.horizon is not None and o.horizon > LONG_HORIZON * dist / speed
        if land_mode and (o.horizon is None or long_user) and self.grid is not None:
            H, source, refs = self.grid.time * (1.0 + o.horizon_margin), "grid", {"grid": self.grid.time}
        else:
            H, source, refs = reference_horizon(field, start, goal, speed, t0, o.horizon, o.horizon_margin,
                                                o.horizon_factor, dist, o.reference_dt, self.dyn.compiled)
        check_time_resolution(t0, H, speed, self.hit_tol)
        self.H, self.source, self.refs = H, source, refs
        self.dt = H / o.sweep_steps if o.sweep_dt is None else o.sweep_dt

    def run_sweep(self, psi, dt_) -> tuple[Sweep, int]:
        """Every heading of ``psi`` swept to the horizon in whole steps of at most ``dt_``."""
        n_steps = max(1, int(math.ceil(self.H / dt_)))
        return sweep_headings(self.dyn, self.start - self.goal, psi, self.t0, self.H / n_steps, n_steps, self.valid,
                              self.goal), n_steps

    def initial_sweep(self, step) -> tuple[Sweep, int]:
        """The sweep of [0, 2 pi) at ``step``, swept again with a shorter time step while some heading turns more
        than ``max_turn_per_step`` in one (unless ``sweep_dt`` was given)."""
        o, H = self.options, self.H
        psi_grid = np.arange(0.0, TWO_PI - 1e-12, step)
        dt_ = self.dt
        sw_, n_steps_ = self.run_sweep(psi_grid, dt_)
        reruns = 0
        while sw_.max_turn > o.max_turn_per_step and reruns < 3 and o.sweep_dt is None:
            # the turn per step scales with the step: shrink it in proportion (with 20 % to spare)
            dt_ = H / n_steps_ * max(0.8 * o.max_turn_per_step / sw_.max_turn, 0.1)
            reruns += 1
            sw_, n_steps_ = self.run_sweep(psi_grid, dt_)
        self.diag.update(sweep_dt=H / n_steps_, sweep_steps=n_steps_, sweep_reruns=reruns,
                         max_turn_per_step=sw_.max_turn)
        return sw_, n_steps_

    def context(self) -> dict:
        """The fields every result of this solve shares (horizon, reference times, problem, diagnostics)."""
        return {"horizon": self.H, "horizon_source": self.source, "reference_times": self.refs,
                "method": self.options.method, "start": tuple(self.start), "goal": tuple(self.goal),
                "speed": self.speed, "t0": self.t0, "diagnostics": self.diag}

    def finish(self, status, psi0, T, sol, row, miss, cands, rejected) -> OptimalSolution:
        """Build the result; ``sol`` is a dense DOP853 solution in normalised time, ``row`` the trajectory."""
        if sol is None:
            self.diag["wall_s"] = _time.perf_counter() - self.wall0
            return no_path(status, candidates=cands, rejected=rejected, **self.context())
        s, x, y, p = sampled_path(sol, row, self.options.samples)
        self.diag["wall_s"] = _time.perf_counter() - self.wall0
        return OptimalSolution(time=float(T), initial_heading=float(wrap_2pi(psi0)),
                               final_heading=float(wrap_2pi(p[-1])), status=status, miss=float(miss), t=s * T, x=x,
                               y=y, psi=p, candidates=tuple(cands), rejected=tuple(rejected), **self.context())

    def aren(self, sw: Sweep) -> OptimalSolution:
        """The paper's procedure: least miss on the fixed sweep, its closest-approach time; no refinement."""
        usable = np.flatnonzero(sw.tca > 0)
        pick = int(usable[np.argmin(sw.miss[usable])]) if usable.size else int(np.argmin(sw.miss))
        psi0, T = float(sw.psi0[pick]), float(sw.tca[pick])
        self.diag.update(headings=int(sw.psi0.size))
        if T <= 0:
            return self.finish("unreachable", psi0, T, None, 0, np.nan, [], [])
        sol = integrate(self.dyn, self.start, [psi0], [T], self.t0, self.rtol, self.atol_pos, dense=True)
        miss = float(np.hypot(sol.y[0, -1] - self.goal[0], sol.y[1, -1] - self.goal[1]))
        return self.finish("aren", psi0, T, sol, 0, miss, [], [])

    def search(self, sw: Sweep, n_steps: int, min_gap: float) -> list:
        """Polish every interior local minimum of the miss over psi0; then refine between neighbours where a
        hit may hide (see :func:`solve_min_time`) and no converged hit lies within one gap of them; repeat on
        the new minima. Returns the hits (psi0, T, (dense solution, row, miss))."""
        o, H = self.options, self.H
        polished: set[float] = set()
        hits: list[tuple[float, float, tuple]] = []  # (psi0, T, (dense solution, row, miss))
        rounds = 0
        iters_total = 0
        n_minima = 0
        for round_ in range(o.refine_rounds + 1):
            sw = sw.take(np.argsort(sw.psi0))
            n = sw.psi0.size
            prv_i, nxt_i = np.roll(np.arange(n), 1), np.roll(np.arange(n), -1)
            miss = sw.miss
            is_min = (miss <= miss[prv_i]) & (miss < miss[nxt_i]) & sw.interior
            mins = [j for j in np.flatnonzero(is_min) if float(sw.psi0[j]) not in polished]
            mins = sorted(mins, key=lambda j: miss[j])[:o.max_candidates]
            n_minima += len(mins)
            if mins:
                g_psi, g_T = initial_guesses(sw, np.array(mins, dtype=int))
                polished.update(float(sw.psi0[j]) for j in mins)
                psi_c, T_c, recs, iters = polish(self.dyn, self.start, self.goal, g_psi, g_T, self.t0, self.rtol,
                                                 self.atol_pos, self.hit_tol, self.dist, o.newton_iter, 2.0 * H)
                iters_total += iters
                for pc, tc, rc in zip(psi_c, T_c, recs, strict=True):
                    if tc <= H * (1 + 1e-9):
                        hits.append((float(pc), float(tc), rc))
            if round_ == o.refine_rounds:
                break
            sep = np.hypot(sw.px[nxt_i] - sw.px, sw.py[nxt_i] - sw.py)
            gap = cyclic_gap(sw.psi0)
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
            # miss by a metre on either side, and Newton from them fails.
            crossing = (a | (b & (sep > self.separation_tol))) & (gap > min_gap)
            if hits and crossing.any():
                hp = np.array([hh[0] for hh in hits])
                rel = np.mod(hp[None, :] - sw.psi0[:, None] + gap[:, None], TWO_PI)  # hit within one gap each side
                crossing &= ~np.any(rel <= 3.0 * gap[:, None], axis=1)
            if not crossing.any():
                break
            rounds += 1
            frac = np.arange(1, 8) / 8.0
            new = wrap_2pi((sw.psi0[crossing][:, None] + gap[crossing][:, None] * frac[None, :]).ravel())
            add, _ = self.run_sweep(new, H / n_steps)
            sw = Sweep.concat(sw, add)
        self.diag.update(headings=int(sw.psi0.size), refine_rounds=rounds, local_minima=n_minima,
                         newton_iterations=iters_total, hits=len(hits))
        return hits

    def verify(self, hits: list) -> tuple[list, list]:
        """The hits de-duplicated (several minima may converge to one extremal), fastest first, each checked on
        its converged accurate dense integration (the miss, the land mask): ``(in water, on land)``, each a list
        of ``(Candidate, dense solution, row)``."""
        hits.sort(key=lambda hh: hh[1])
        uniq: list[tuple[float, float, tuple]] = []
        for hh in hits:
            if not any(abs(hh[1] - u[1]) <= 1e-6 * u[1] + 1e-9
                       and abs(((hh[0] - u[0]) + np.pi) % TWO_PI - np.pi) <= 1e-6 for u in uniq):
                uniq.append(hh)
        s_dense = np.linspace(0.0, 1.0, max(4 * self.options.samples, 2001))
        cands, rejected = [], []
        for psi0_, T_, (sol_, row, miss_) in uniq:
            if miss_ > self.hit_tol:  # pragma: no cover - Newton's own tolerance is 100 x tighter
                continue
            mm = sol_.y.shape[0] // 3
            c = Candidate(T_, psi0_, float(wrap_2pi(sol_.y[2 * mm + row, -1])), miss_)
            on_land = False
            if self.valid is not None:
                zs = sol_.sol(s_dense)
                on_land = not bool(np.all(np.asarray(self.valid(zs[row], zs[mm + row]), dtype=bool)))
            (rejected if on_land else cands).append((c, sol_, row))
        return cands, rejected



#: Legs this short [m] (or below 1e-9 of the coordinates' magnitude) are flown straight (:func:`short_leg`).
MIN_LEG = 1e-6


def check_time_resolution(t0: float, horizon: float, speed: float, hit_tol: float) -> None:
    """Refuse a departure time so large that the float resolution of time there, times the speed, is not well
    below the hit tolerance (at t0 = 1e15 s a time step of 0.125 s is 0.19 m of travel)."""
    eps = float(np.finfo(float).eps)
    limit = TIME_RESOLUTION * hit_tol / (eps * speed) - horizon
    if abs(t0) > limit:
        raise ValueError(f"t0 = {t0!r} s is beyond the time resolution limit |t0| <= {max(limit, 0.0):.3g} s: there "
                         f"the float spacing of time ({np.spacing(abs(t0) + horizon):.3g} s) times the speed "
                         f"({speed:g} m/s) exceeds {TIME_RESOLUTION:g} of hit_tol ({hit_tol:.3g} m); measure time "
                         f"from a nearer origin (a field's time axis can be shifted)")
