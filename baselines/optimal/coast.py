"""The coast route of the solve with land (:func:`coast_route`), within the class of the grid stage's route
(:mod:`~baselines.optimal.grid`).

The grid route's vertices within 1.5 cells of land form coast contacts. For each, the coast is traced with
the exact ``valid`` function (points ``coast_step`` apart, each found by bisection on a circle around the
previous one, to 1e-9 of the step), and its reflex vertices (bays, the inner corners of a raster
staircase) are removed so the chain is taut on the water side. The route is then start -> free extremal
-> coast chain -> free extremal -> ... -> goal; each free extremal is a two-point boundary problem solved
by the solver's Newton polish (``shoot``), each coast chain is flown chord by chord with the sliding
heading. The entry and exit vertex of every contact are chosen by a descent on the total time; the time is
stationary at the tangential junction, so the vertex spacing costs only O(spacing^3 / R^2) (1e-6 relative
at the default). A contact whose removal gives a faster route in water (the route only passed near the
coast) is dropped.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from auv_current_env import checks
from baselines.optimal.grid import GridRoute
from baselines.optimal.ground import ground_speed, segment_times

__all__ = ["CoastRoute", "CoastChain", "FreePiece", "CoastPiece", "coast_route", "trace_coast", "taut"]


def _bisect(valid, pw, pl, iters=60):
    """The coast point between ``pw`` (water) and ``pl`` (land) on their segment, to rounding."""
    a, b = np.asarray(pw, dtype=float), np.asarray(pl, dtype=float)
    for _ in range(iters):
        m = 0.5 * (a + b)
        if bool(np.asarray(valid(np.array([m[0]]), np.array([m[1]])))[0]):
            a = m
        else:
            b = m
        if np.hypot(*(b - a)) <= 1e-12 * (1.0 + np.hypot(*a)):
            break
    return a


def trace_coast(valid, p_water, p_land, direction, step: float, length: float, max_points: int = 20000):
    """Coast points ``step`` apart [m] from the coast point between ``p_water`` and ``p_land``, in the sense of
    ``direction`` (land kept on the same side), over about ``length`` metres; and ``+1`` (land on the left) or
    ``-1``. Each point is the first land crossing on a circle of radius ``step`` around the previous one,
    turning from the water normal towards the land, bisected to rounding."""
    p = _bisect(valid, p_water, p_land)
    nrm = np.asarray(p_water, dtype=float) - np.asarray(p_land, dtype=float)
    nrm = nrm / np.hypot(*nrm)
    side = 1.0 if direction[0] * (-nrm[1]) - direction[1] * (-nrm[0]) > 0 else -1.0  # land left: +1
    pts = [p]
    angles = np.deg2rad(np.arange(0.0, 181.0, 7.5))
    travelled = 0.0
    while travelled < length and len(pts) < max_points:
        base = math.atan2(nrm[1], nrm[0])
        th = base + side * angles
        qx, qy = p[0] + step * np.cos(th), p[1] + step * np.sin(th)
        w = np.asarray(valid(qx, qy), dtype=bool)
        if not w[0] or w.all():
            break
        k = int(np.argmin(w))  # first land sample
        lo, hi = th[k - 1], th[k]
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            if bool(np.asarray(valid(np.array([p[0] + step * math.cos(mid)]),
                                     np.array([p[1] + step * math.sin(mid)])))[0]):
                lo = mid
            else:
                hi = mid
            if abs(hi - lo) <= 1e-12:
                break
        q = np.array([p[0] + step * math.cos(lo), p[1] + step * math.sin(lo)])
        t = (q - p) / step
        nrm = np.array([t[1], -t[0]]) if side > 0 else np.array([-t[1], t[0]])  # water side of travel
        pts.extend(_corner_points(valid, p, q, nrm, 4))
        pts.append(q)
        p = q
        travelled += step
        if len(pts) > 8 and np.hypot(*(q - pts[0])) < 0.75 * step:  # around a whole island
            break
    return np.array(pts), side


def _corner_points(valid, p, q, nrm, depth):
    """Coast points to insert between the coast points ``p`` and ``q`` where their chord cuts a corner of land
    (``nrm``: the chord's water-side normal): the coast point on the normal through the chord's middle, and so
    on recursively, ``depth`` levels, while the chord cuts land by more than 1/64 of its length."""
    s = np.array([0.25, 0.5, 0.75])
    reach = float(np.hypot(*(q - p)))
    x = p[0] + s * (q[0] - p[0]) + reach / 64.0 * nrm[0]  # a cut shallower than 1/64 of the chord is kept
    y = p[1] + s * (q[1] - p[1]) + reach / 64.0 * nrm[1]
    if depth == 0 or bool(np.all(np.asarray(valid(x, y), dtype=bool))):
        return []
    mid = 0.5 * (p + q)
    out = mid + reach * nrm
    if not bool(np.asarray(valid(np.array([out[0]]), np.array([out[1]])))[0]):
        return []
    c = _bisect(valid, out, mid)
    return _corner_points(valid, p, c, nrm, depth - 1) + [c] + _corner_points(valid, c, q, nrm, depth - 1)


def taut(chain: np.ndarray, side: float) -> np.ndarray:
    """Remove the vertices where the chain turns away from the land (reflex from the water side): the chain
    pulled taut along the coast (a bay or the inner corner of a raster staircase becomes a chord)."""
    out: list[np.ndarray] = []
    for p in chain:
        while len(out) >= 2:
            a, b = out[-2], out[-1]
            cr = (b[0] - a[0]) * (p[1] - b[1]) - (b[1] - a[1]) * (p[0] - b[0])
            if side * cr < -1e-12 * np.hypot(*(b - a)) * np.hypot(*(p - b)):
                out.pop()
            else:
                break
        out.append(p)
    return np.array(out)


@dataclass(frozen=True, eq=False)
class FreePiece:
    """A free extremal from ``a`` to ``b`` (the answer of the shooting): its ``time`` [s], initial and final
    headings [rad], ``miss`` [m], and its path ``x``, ``y``, ``psi`` at the normalised times ``s`` in [0, 1]."""

    time: float
    initial_heading: float
    final_heading: float
    miss: float
    a: np.ndarray
    b: np.ndarray
    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    psi: np.ndarray


@dataclass(frozen=True, eq=False)
class CoastPiece:
    """Coast chords flown with the sliding heading: the chord vertices ``points`` (n, 2) [m] and the elapsed
    ``times`` [s] at each."""

    points: np.ndarray
    times: np.ndarray


@dataclass(frozen=True, eq=False)
class CoastChain:
    """The coast traced near one contact of the grid route (its vertices ``run``, first and last), pulled taut:
    the chain's vertices ``points`` (n, 2) [m], each chord's flown time ``chord_times`` [s] (at the grid route's
    time at the contact), and the vertices nearest the contact's first and last grid vertex, ``entry`` <=
    ``exit``, where the descent starts."""

    run: tuple[int, int]
    points: np.ndarray
    chord_times: np.ndarray
    entry: int
    exit: int


@dataclass(frozen=True, eq=False)
class CoastRoute:
    """Result of :func:`coast_route`: ``time`` [s]; ``pieces`` from start to goal, each a :class:`FreePiece` or
    a :class:`CoastPiece`; ``contacts`` the coast contacts kept."""

    time: float
    pieces: tuple[FreePiece | CoastPiece, ...]
    contacts: int
    diagnostics: dict


def coast_route(field, grid: GridRoute, speed: float, valid: Callable, shoot: Callable, *, t0: float = 0.0,
                coast_step: float | None = None, water_check: Callable | None = None) -> CoastRoute | None:
    """The local stage (module doc) within the grid route's class; None when no route in water is found.

    ``shoot(a, b, psi_guess, T_guess, t_start)`` -> :class:`FreePiece` or None: the free extremal from ``a``
    to ``b``. ``water_check(piece, a_on_coast, b_on_coast)`` -> bool: whether a free piece stays in water (its
    ends on the coast excepted within a few ``coast_step``)."""
    wall0 = _time.perf_counter()
    h = grid.spacing
    ds = 0.25 * h if coast_step is None else checks.positive("coast_step", coast_step, "m")
    P = grid.path
    near = grid.near_land.copy()
    near[0] = near[-1] = False
    runs: list[tuple[int, int]] = []
    k = 1
    while k < len(P) - 1:
        if near[k]:
            e = k
            while e + 1 < len(P) - 1 and near[e + 1]:
                e += 1
            runs.append((k, e))
            k = e + 1
        else:
            k += 1
    steady = bool(getattr(field, "steady", False))
    chains: list[CoastChain] = []
    for (a, b) in runs:
        pa = P[max(a - 2, 0)]
        direction = P[min(a + 1, len(P) - 1)] - P[max(a - 1, 0)]
        # nearest land point to the run's first vertex: along rays from it
        th = np.linspace(0.0, 2 * np.pi, 144, endpoint=False)
        found = None
        for rr in np.linspace(0.25, 3.0, 12) * h:
            qx, qy = P[a][0] + rr * np.cos(th), P[a][1] + rr * np.sin(th)
            w = np.asarray(valid(qx, qy), dtype=bool)
            if not w.all():
                found = np.array([qx[np.argmin(w)], qy[np.argmin(w)]])
                break
        if found is None:
            continue
        back = np.hypot(*(P[a] - pa))
        seg = np.hypot(*np.diff(P[max(a - 2, 0):min(b + 3, len(P))], axis=0).T).sum()
        # start the trace a little before the run: step back along the coast by tracing the other way
        rev, _ = trace_coast(valid, P[a], found, -direction, ds, back + 2 * h)
        fwd, side = trace_coast(valid, P[a], found, direction, ds, 1.5 * seg + 4 * h)
        chain = np.concatenate([rev[::-1], fwd[1:]]) if len(rev) > 1 else fwd
        chain = taut(chain, side)
        if len(chain) < 2:
            continue
        # chord times along the chain (at the grid's time there on a time-varying field)
        chord_times = segment_times(field, chain, speed, t0 + float(grid.times[a]))
        entry = int(np.argmin(np.hypot(*(chain - P[a]).T)))
        exit_ = int(np.argmin(np.hypot(*(chain - P[b]).T)))
        chains.append(CoastChain((a, b), chain, chord_times, min(entry, exit_), max(entry, exit_)))
    cache: dict = {}

    def grid_guess(a, b):
        """Heading and time guesses for the free piece a -> b from the straight segment."""
        d = b - a
        L = float(np.hypot(*d))
        cu, cv = (float(np.asarray(v).ravel()[0]) for v in field.velocity(np.array([a[0]]), np.array([a[1]]), t0))
        ux, uy = d / max(L, 1e-300)
        cross = cu * uy - cv * ux
        ang = math.atan2(uy, ux) - math.asin(max(-1.0, min(1.0, cross / speed)))
        g = ground_speed(cu, cv, ux, uy, speed)
        return ang, L / (g if np.isfinite(g) and g > 0 else speed)

    def free(key, a, b, a_coast, b_coast, t_start) -> FreePiece | None:
        if key in cache:
            return cache[key]
        psi, T = grid_guess(a, b)
        piece = shoot(a, b, psi, T, t_start)
        if piece is not None and water_check is not None and not water_check(piece, a_coast, b_coast):
            piece = None
        cache[key] = piece
        return piece

    start, goal = P[0], P[-1]
    reached = 0  # pieces a failed walk got through before its first infeasible free piece

    def walk(state, order, exact):
        """The route through the (entry, exit) vertices ``state[n]`` of the chains ``order``: its time and,
        when ``exact`` (a time-varying field: each free piece shot at its exact start time), its pieces."""
        nonlocal reached
        tsum = 0.0
        pieces: list[FreePiece | CoastPiece] = []
        prev, prev_key, prev_coast = start, ("S",), False
        for n in order:
            chain = chains[n]
            i, j = state[n]
            if i > j:
                return math.inf, None
            key = (prev_key, (n, i)) if not exact else ("exact", prev_key, (n, i), tsum)
            piece = free(key, prev, chain.points[i], prev_coast, True, t0 + tsum)
            if piece is None:
                reached = len(pieces)
                return math.inf, None
            pieces.append(piece)
            tsum += piece.time
            exact_chords = exact and not steady
            chords = (segment_times(field, chain.points[i:j + 1], speed, t0 + tsum) if exact_chords
                      else chain.chord_times[i:j])
            times = tsum + np.concatenate([[0.0], np.cumsum(chords)])
            if j > i:
                pieces.append(CoastPiece(chain.points[i:j + 1], times))
            tsum = float(times[-1])
            prev, prev_key, prev_coast = chain.points[j], (n, j, "x"), True
        key = (prev_key, ("G",)) if not exact else ("exact", prev_key, ("G",), tsum)
        piece = free(key, prev, goal, prev_coast, False, t0 + tsum)
        if piece is None:
            reached = len(pieces)
            return math.inf, None
        pieces.append(piece)
        return tsum + piece.time, pieces

    def total(state, order):
        return walk(state, order, False)[0]

    state = {n: [chain.entry, chain.exit] for n, chain in enumerate(chains)}
    order = list(range(len(chains)))
    best = total(state, order)
    evaluations = 0

    def trial_of(n, e, value):
        trial = {k: list(v) for k, v in state.items()}
        trial[n][e] = value
        return trial

    for _sweep in range(6):
        improved = False
        for n in order:
            hi = len(chains[n].points) - 1
            for e in (0, 1):
                # an infeasible start (a free piece cuts the coast): move away from the contact until feasible,
                # or at least until the walk gets past this end's piece (a later piece may cut a coast too: the
                # other end is then moved in its turn)
                if not math.isfinite(best):
                    direction = -1 if e == 0 else 1
                    step = 1
                    total(state, order)
                    got = reached
                    while 0 <= state[n][e] + direction * step <= hi:
                        trial = trial_of(n, e, state[n][e] + direction * step)
                        v = total(trial, order)
                        evaluations += 1
                        if math.isfinite(v) or reached > got:
                            state, best = trial, v
                            break
                        step *= 2
                for direction in (-1, 1):
                    step = 1
                    while True:
                        value = state[n][e] + direction * step
                        trial = trial_of(n, e, value)
                        if not (0 <= value <= hi) or trial[n][0] > trial[n][1]:
                            if step == 1:
                                break
                            step = 1
                            continue
                        v = total(trial, order)
                        evaluations += 1
                        if v < best - 1e-12 * max(best, 1.0):
                            state, best, improved = trial, v, True
                            step *= 2
                        elif step == 1:
                            break
                        else:
                            step = 1
        if not improved:
            break
    # drop the contacts the route only passed near, when the route without them is faster and in water
    for n in list(reversed(order)):
        without = [m for m in order if m != n]
        v = total(state, without)
        evaluations += 1
        if v < best:
            order, best = without, v
    if not math.isfinite(best):
        return None
    tsum, pieces = walk(state, order, not steady)
    if pieces is None:
        return None
    diag = {"contacts": len(order), "coast_step": ds, "free_solves": len(cache), "evaluations": evaluations,
            "wall_s": _time.perf_counter() - wall0}
    return CoastRoute(float(tsum), tuple(pieces), len(order), diag)
