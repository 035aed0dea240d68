"""Land as a constraint of the minimum-time problem: a global grid stage and the coast-hugging local solution.

With land the minimum-time path is no longer a single free extremal of (2.21): it is made of free extremals
joined by coast-following arcs, on which the vehicle slides along the coast at full speed with the heading
that keeps its ground velocity tangent to the coast (ground speed along the unit tangent d in a current c:
``g = c.d + sqrt(U0^2 - (c x d)^2)``), and which it joins and leaves tangentially. :func:`solve_min_time
<baselines.optimal.solve_min_time>` uses this module in two stages:

Grid stage (:func:`grid_route`)
    A shortest path on a regular grid over a box around start and goal (Dijkstra, scipy's compiled
    ``csgraph``), with a wide neighbour stencil: every offset (a, b) with max(|a|, |b|) <= ``max_offset``
    (5 by default: 80 directions, at most 11.3 deg apart) and gcd 1. The cost of an edge is the time to fly
    that straight segment at full speed in the local current, the integral of ds / g by composite Simpson on
    five points (the current sampled on a raster four times finer than the grid); an edge is dropped when the
    vehicle cannot hold the segment (|c x d| >= U0 or g <= 0) or when it crosses land (the segment sampled at
    every raster cell, land dilated by one raster cell). Start and goal are joined straight to every grid
    node within 2.5 cells. The route found is then flown again with 8-point Gauss quadrature per segment:
    that time, ``GridRoute.time``, is the time of a real route in water, so it bounds the optimum from
    above (up to the quadrature, ~1e-9 relative). A second Dijkstra on a relaxed graph gives an estimate of
    the optimum from below, ``GridRoute.lower_bound``: land eroded by one grid cell (a route may cut a coast
    by up to one cell), each edge costed at the fastest ground speed sampled on it, and the result divided by
    ``rho``, the largest factor by which a route made of stencil directions can exceed a straight segment in
    direction theta between two neighbouring stencil directions, at the domain's peak current speed and any
    current direction (1.0049 in still water with ``max_offset = 5``). It is a discretisation estimate, not a
    proof: the current is only sampled, and the lattice's corner effects are of the order of one cell.
    Time-varying fields: two passes, the second with the current at each raster point taken at the time the
    first pass reached it; the flown time is integrated in time order, so it stays an upper bound; the lower
    bound is then not defined (NaN).

Local stage (:func:`coast_route`)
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
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

__all__ = ["GridRoute", "CoastRoute", "ClearanceWater", "grid_route", "coast_route", "stencil", "stencil_rho",
           "segment_times", "tangent_arc_tangent"]

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(8)


def stencil(max_offset: int) -> np.ndarray:
    """The neighbour offsets (a, b), max(|a|, |b|) <= ``max_offset``, gcd(|a|, |b|) = 1, sorted by angle."""
    if int(max_offset) != max_offset or max_offset < 1:
        raise ValueError(f"max_offset must be an integer >= 1, got {max_offset!r}")
    m = int(max_offset)
    offs = [(a, b) for a in range(-m, m + 1) for b in range(-m, m + 1)
            if (a, b) != (0, 0) and math.gcd(abs(a), abs(b)) == 1]
    offs.sort(key=lambda ab: math.atan2(ab[1], ab[0]))
    return np.array(offs, dtype=int)


def _ground_speed(cu, cv, dx, dy, speed):
    """Ground speed along the unit direction (dx, dy) at full ``speed`` in current (cu, cv); NaN where the
    vehicle cannot hold that direction."""
    along = cu * dx + cv * dy
    cross = cu * dy - cv * dx
    disc = speed * speed - cross * cross
    with np.errstate(invalid="ignore"):
        g = along + np.sqrt(disc)
    return np.where((disc > 0) & (g > 0), g, np.nan)


def stencil_rho(offsets: np.ndarray, current_ratio: float, directions: int = 72, samples: int = 17) -> float:
    """The largest ratio of the time of a route made of the two neighbouring stencil directions to the time of
    the straight segment between them, over every direction, for currents of speed ``current_ratio`` (in
    units of the vehicle's speed) and below, in any of ``directions`` directions. inf when some direction
    the vehicle can hold is not covered by two directions it can hold."""
    ang = np.arctan2(offsets[:, 1], offsets[:, 0])
    a0, a1 = ang, np.roll(ang, -1)
    a1 = np.where(a1 <= a0, a1 + 2 * np.pi, a1)
    frac = np.linspace(0.0, 1.0, samples)[None, :]
    th = a0[:, None] + frac * (a1 - a0)[:, None]
    gap = (a1 - a0)[:, None]
    lam = np.sin(a1[:, None] - th) / np.sin(gap)
    mu = np.sin(th - a0[:, None]) / np.sin(gap)
    rho = 1.0
    for w in (0.0, 0.5 * current_ratio, current_ratio):
        for phi in np.linspace(0.0, 2 * np.pi, directions, endpoint=False) if w > 0 else (0.0,):
            cu, cv = w * math.cos(phi), w * math.sin(phi)
            ga = _ground_speed(cu, cv, np.cos(a0), np.sin(a0), 1.0)[:, None]
            gb = _ground_speed(cu, cv, np.cos(a1), np.sin(a1), 1.0)[:, None]
            gt = _ground_speed(cu, cv, np.cos(th), np.sin(th), 1.0)
            with np.errstate(invalid="ignore", divide="ignore"):
                ratio = (lam / ga + mu / gb) * gt
            reach = np.isfinite(gt)
            if np.any(reach & ~np.isfinite(ratio)):
                return math.inf
            rho = max(rho, float(np.nanmax(np.where(reach, ratio, np.nan))))
    return rho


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
        g = _ground_speed(cu, cv, ux[:, None], uy[:, None], speed)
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
            g = _ground_speed(float(np.asarray(cu).ravel()[0]), float(np.asarray(cv).ravel()[0]), ux[k], uy[k],
                              speed)
            return 1.0 / g

        for i in range(n):
            sv = i * h
            k1 = rate(sv, tk)
            k2 = rate(sv + 0.5 * h, tk + 0.5 * h * k1)
            k3 = rate(sv + 0.5 * h, tk + 0.5 * h * k2)
            k4 = rate(sv + h, tk + h * k3)
            tk = tk + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        out[k] = tk - t if np.isfinite(tk) else np.inf
        t = tk
    return out


@dataclass(frozen=True, eq=False)
class GridRoute:
    """Result of :func:`grid_route`.

    ``time``: the grid route flown (an upper bound of the optimum); ``lower_bound``: the relaxed estimate from
    below (NaN on a time-varying field or where ``rho`` is infinite); ``path`` (n, 2) the route's vertices
    [m] from start to goal, ``times`` the elapsed time at each; ``near_land`` whether each vertex lies within
    1.5 cells of land; ``spacing`` the grid cell [m]; ``rho`` the stencil factor; ``touches_edge`` whether the
    route runs along the box's edge (a wider box might hold a faster route); ``diagnostics`` sizes and times.
    """

    time: float
    lower_bound: float
    path: np.ndarray
    times: np.ndarray
    near_land: np.ndarray
    spacing: float
    rho: float
    domain: tuple[float, float, float, float]
    touches_edge: bool
    diagnostics: dict

    def to_dict(self) -> dict:
        return {"time": self.time, "lower_bound": self.lower_bound, "spacing": self.spacing, "rho": self.rho,
                "domain": list(self.domain), "touches_edge": self.touches_edge, "vertices": int(len(self.path)),
                **self.diagnostics}


def _domain(start, goal, domain, pad):
    if domain is not None:
        try:
            b = tuple(float(v) for v in domain)
        except (TypeError, ValueError):
            raise ValueError(f"land_domain must be (x_min, x_max, y_min, y_max) in m, got {domain!r}") from None
        if len(b) != 4 or not all(map(math.isfinite, b)) or not (b[0] < b[1] and b[2] < b[3]):
            raise ValueError(f"land_domain must be (x_min, x_max, y_min, y_max) in m, finite, x_min < x_max and "
                             f"y_min < y_max, got {domain!r}")
        for name, p in (("start", start), ("goal", goal)):
            if not (b[0] <= p[0] <= b[1] and b[2] <= p[1] <= b[3]):
                raise ValueError(f"land_domain {b} must contain the {name} {tuple(p)}")
        return b
    return (min(start[0], goal[0]) - pad, max(start[0], goal[0]) + pad,
            min(start[1], goal[1]) - pad, max(start[1], goal[1]) + pad)


def grid_route(field, start, goal, speed: float, valid: Callable, *, t0: float = 0.0, domain=None,
               nodes: int = 241, max_offset: int = 5) -> GridRoute | None:
    """The grid stage (module doc): the fastest route on the grid from ``start`` to ``goal`` in water, or None
    when the grid holds none. ``domain`` (x_min, x_max, y_min, y_max) [m], default the bounding box of start
    and goal padded by half their distance on every side; ``nodes`` grid nodes along its longer side."""
    wall0 = _time.perf_counter()
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    dist = float(np.hypot(*(goal - start)))
    if int(nodes) != nodes or nodes < 16:
        raise ValueError(f"land_grid must be an integer >= 16 (grid nodes along the longer side), got {nodes!r}")
    offsets = stencil(max_offset)
    x0, x1, y0, y1 = _domain(start, goal, domain, 0.5 * dist)
    h = max(x1 - x0, y1 - y0) / (nodes - 1)
    nx = int(math.ceil((x1 - x0) / h - 1e-9)) + 1
    ny = int(math.ceil((y1 - y0) / h - 1e-9)) + 1
    f = 4
    xf = x0 + np.arange(f * (nx - 1) + 1) * (h / f)
    yf = y0 + np.arange(f * (ny - 1) + 1) * (h / f)
    XF, YF = np.meshgrid(xf, yf)
    water = np.asarray(valid(XF, YF), dtype=bool)
    if water.shape != XF.shape:
        water = np.broadcast_to(water, XF.shape).copy()
    land = ~water
    land_up = ndimage.binary_dilation(land) if land.any() else land
    r = f  # erosion radius: one grid cell
    disk = np.hypot(*np.mgrid[-r:r + 1, -r:r + 1]) <= r
    land_lo = ndimage.binary_erosion(land, structure=disk, border_value=1) if land.any() else land
    # distance to land [m] at raster points (for the coast contacts)
    to_land = ndimage.distance_transform_edt(water) * (h / f) if land.any() else np.full(XF.shape, np.inf)
    steady = bool(getattr(field, "steady", False))
    cu, cv = (np.asarray(a, dtype=float) for a in field.velocity(XF, YF, t0))
    peak = float(np.nanmax(np.hypot(cu, cv)))
    rho = stencil_rho(offsets, peak / speed)
    N = nx * ny
    iS, iG = N, N + 1

    def node_xy(k):
        return np.stack([x0 + (k % nx) * h, y0 + (k // nx) * h], axis=-1)

    def terminal_edges(p, outgoing, tt):
        """Straight edges between ``p`` (start or goal) and the grid nodes within 2.5 cells, in water."""
        i = np.arange(max(0, int((p[0] - x0) / h) - 3), min(nx, int((p[0] - x0) / h) + 5))
        j = np.arange(max(0, int((p[1] - y0) / h) - 3), min(ny, int((p[1] - y0) / h) + 5))
        I, J = np.meshgrid(i, j)
        k = (J * nx + I).ravel()
        q = node_xy(k)
        near = np.hypot(q[:, 0] - p[0], q[:, 1] - p[1]) <= 2.5 * h
        k, q = k[near], q[near]
        s = np.linspace(0.0, 1.0, 33)[:, None]
        a, b = (p[None, :], q) if outgoing else (q, p[None, :])
        X = a[:, 0][None, :] + s * (b[:, 0] - a[:, 0])[None, :]
        Y = a[:, 1][None, :] + s * (b[:, 1] - a[:, 1])[None, :]
        ok = np.all(np.asarray(valid(X, Y), dtype=bool), axis=0)
        k, a, b = k[ok], a[ok] if a.shape[0] > 1 else a, b[ok] if b.shape[0] > 1 else b
        times = np.array([segment_times(field, np.array([a[min(m, a.shape[0] - 1)], b[min(m, b.shape[0] - 1)]]),
                                        speed, tt)[0] for m in range(k.size)])
        fin = np.isfinite(times) & (times > 0)
        return k[fin], times[fin]

    def build(tf, land_mask, optimistic):
        rows, cols, data = [], [], []
        gi, gj = np.meshgrid(np.arange(nx), np.arange(ny))
        node_water = ~land_mask[::f, ::f]
        for a, b in offsets:
            m = max(abs(a), abs(b))
            i_lo, i_hi = max(0, -a), nx - max(0, a)
            j_lo, j_hi = max(0, -b), ny - max(0, b)
            if i_lo >= i_hi or j_lo >= j_hi:
                continue
            sl = (slice(j_lo, j_hi), slice(i_lo, i_hi))
            ok = node_water[sl].copy()
            fj0, fi0 = f * j_lo, f * i_lo
            nj, ni = j_hi - j_lo, i_hi - i_lo
            for q in range(1, f * m + 1):
                da, db = int(round(q * a / m)), int(round(q * b / m))
                ok &= ~land_mask[fj0 + db: fj0 + db + f * (nj - 1) + 1: f, fi0 + da: fi0 + da + f * (ni - 1) + 1: f]
            L = h * math.hypot(a, b)
            dx, dy = a / math.hypot(a, b), b / math.hypot(a, b)
            gs = []
            for q in range(5):
                jj = slice(fj0 + q * b, fj0 + q * b + f * (nj - 1) + 1, f)
                ii = slice(fi0 + q * a, fi0 + q * a + f * (ni - 1) + 1, f)
                gs.append(_ground_speed(tf[0][jj, ii], tf[1][jj, ii], dx, dy, speed))
            gs = np.stack(gs)
            if optimistic:
                with np.errstate(all="ignore"):
                    gmax = np.nanmax(np.where(np.isfinite(gs), gs, -np.inf), axis=0)
                cost = np.where(gmax > 0, L / np.where(gmax > 0, gmax, 1.0), np.inf)
            else:
                cost = L / 12.0 * (1 / gs[0] + 4 / gs[1] + 2 / gs[2] + 4 / gs[3] + 1 / gs[4])
            ok &= np.isfinite(cost) & (cost > 0)
            src = (gj[sl] * nx + gi[sl])[ok]
            rows.append(src)
            cols.append(src + b * nx + a)
            data.append(cost[ok])
        ks, ts = terminal_edges(start, True, t0)
        kg, tg = terminal_edges(goal, False, t0)
        rows += [np.full(ks.size, iS), kg]
        cols += [ks, np.full(kg.size, iG)]
        data += [ts, tg]
        if np.hypot(*(goal - start)) <= 2.5 * h:
            rows.append(np.array([iS]))
            cols.append(np.array([iG]))
            data.append(segment_times(field, np.array([start, goal]), speed, t0))
        return csr_matrix((np.concatenate(data), (np.concatenate(rows), np.concatenate(cols))), shape=(N + 2, N + 2))

    passes = 1 if steady else 2
    tf = (cu, cv)
    edges = 0
    for _ in range(passes):
        G = build(tf, land_up, False)
        edges = G.nnz
        dist_s, pred = dijkstra(G, directed=True, indices=iS, return_predecessors=True)
        if not np.isfinite(dist_s[iG]):
            return None
        if not steady:
            # the current at each raster point at the time the first pass reached its nearest node
            tau = dist_s[:N].reshape(ny, nx)
            tau = np.where(np.isfinite(tau), tau, np.nanmax(np.where(np.isfinite(tau), tau, np.nan)))
            tfine = ndimage.zoom(tau, f, order=1, grid_mode=False)[:yf.size, :xf.size]
            tfine = np.pad(tfine, ((0, yf.size - tfine.shape[0]), (0, xf.size - tfine.shape[1])), mode="edge")
            tf = tuple(np.asarray(a, dtype=float) for a in field.velocity(XF, YF, t0 + tfine))
    seq = [iG]
    while seq[-1] != iS:
        seq.append(int(pred[seq[-1]]))
    seq = seq[::-1]
    pts = np.array([start] + [node_xy(np.array(k)) for k in seq[1:-1]] + [goal])
    seg = segment_times(field, pts, speed, t0)
    times = np.concatenate([[0.0], np.cumsum(seg)])
    T = float(times[-1])
    lower = math.nan
    if steady and math.isfinite(rho):
        Glo = build(tf, land_lo, True)
        d_lo = dijkstra(Glo, directed=True, indices=iS)[iG]
        lower = float(d_lo / rho) if np.isfinite(d_lo) else math.nan
    vi = np.clip(np.rint((pts[:, 0] - x0) / (h / f)).astype(int), 0, xf.size - 1)
    vj = np.clip(np.rint((pts[:, 1] - y0) / (h / f)).astype(int), 0, yf.size - 1)
    near = to_land[vj, vi] <= 1.5 * h
    inner = pts[1:-1]
    edge = bool(inner.size and np.any((inner[:, 0] <= x0 + 0.5 * h) | (inner[:, 0] >= x0 + (nx - 1.5) * h)
                                      | (inner[:, 1] <= y0 + 0.5 * h) | (inner[:, 1] >= y0 + (ny - 1.5) * h)))
    diag = {"nodes": int(N), "edges": int(edges), "directions": int(len(offsets)), "passes": passes,
            "peak_current": peak, "wall_s": _time.perf_counter() - wall0}
    return GridRoute(T, lower, pts, times, near, h, rho, (x0, x0 + (nx - 1) * h, y0, y0 + (ny - 1) * h), edge, diag)


# --------------------------------------------------------------------------------------------------------------
# the local stage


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
class CoastRoute:
    """Result of :func:`coast_route`: ``time`` [s]; ``pieces``, each ``("free", record)`` (the shooting's
    record: dict with ``T``, ``psi0``, ``psif``, ``sample(n) -> (t, x, y, psi)``) or ``("coast", points,
    times)`` (the chord vertices and the elapsed time along them); ``contacts`` the coast contacts kept."""

    time: float
    pieces: tuple
    contacts: int
    diagnostics: dict


def coast_route(field, grid: GridRoute, speed: float, valid: Callable, shoot: Callable, *, t0: float = 0.0,
                coast_step: float | None = None, water_check: Callable | None = None) -> CoastRoute | None:
    """The local stage (module doc) within the grid route's class; None when no route in water is found.

    ``shoot(a, b, psi_guess, T_guess, t_start)`` -> record (see :class:`CoastRoute`) or None: the free
    extremal from ``a`` to ``b``. ``water_check(record, a_on_coast, b_on_coast)`` -> bool: whether a free
    piece stays in water (its ends on the coast excepted within a few ``coast_step``)."""
    wall0 = _time.perf_counter()
    h = grid.spacing
    ds = 0.25 * h if coast_step is None else float(coast_step)
    if not (math.isfinite(ds) and ds > 0):
        raise ValueError(f"coast_step must be a positive finite number [m], got {coast_step!r}")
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
    chains = []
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
        chains.append({"run": (a, b), "pts": chain, "side": side})
    # chord times along every chain (at the grid's time there on a time-varying field)
    for c in chains:
        a = c["run"][0]
        tt = t0 + float(grid.times[a])
        c["chord"] = segment_times(field, c["pts"], speed, tt)
        c["cum"] = np.concatenate([[0.0], np.cumsum(c["chord"])])
        a_, b_ = c["run"]
        c["i"] = int(np.argmin(np.hypot(*(c["pts"] - P[a_]).T)))
        c["j"] = int(np.argmin(np.hypot(*(c["pts"] - P[b_]).T)))
        if c["j"] < c["i"]:
            c["i"], c["j"] = c["j"], c["i"]
    cache: dict = {}

    def grid_guess(a, b):
        """Heading and time guesses for the free piece a -> b from the straight segment."""
        d = b - a
        L = float(np.hypot(*d))
        cu, cv = (float(np.asarray(v).ravel()[0]) for v in field.velocity(np.array([a[0]]), np.array([a[1]]), t0))
        ux, uy = d / max(L, 1e-300)
        cross = cu * uy - cv * ux
        ang = math.atan2(uy, ux) - math.asin(max(-1.0, min(1.0, cross / speed)))
        g = _ground_speed(cu, cv, ux, uy, speed)
        return ang, L / (g if np.isfinite(g) and g > 0 else speed)

    def free(key, a, b, a_coast, b_coast, t_start):
        if key in cache:
            return cache[key]
        psi, T = grid_guess(a, b)
        rec = shoot(a, b, psi, T, t_start)
        if rec is not None and water_check is not None and not water_check(rec, a_coast, b_coast):
            rec = None
        cache[key] = rec
        return rec

    def t_of(rec):
        return math.inf if rec is None else rec["T"]

    start, goal = P[0], P[-1]
    for n, c in enumerate(chains):
        c["id"] = n

    reached = [0]  # pieces a failed walk got through before its first infeasible free piece

    def walk(state, order, exact):
        """The route through the (entry, exit) vertices ``state[id]`` of the chains ``order``: its time and,
        when ``exact`` (a time-varying field: each free piece shot at its exact start time), its pieces."""
        tsum = 0.0
        pieces = []
        prev, prev_key, prev_coast = start, ("S",), False
        for n in order:
            c = chains[n]
            i, j = state[n]
            if i > j:
                return math.inf, None
            q = c["pts"][i]
            key = (prev_key, (n, i)) if not exact else ("exact", prev_key, (n, i), tsum)
            rec = free(key, prev, q, prev_coast, True, t0 + tsum)
            if rec is None:
                reached[0] = len(pieces)
                return math.inf, None
            pieces.append(("free", rec))
            tsum += rec["T"]
            exact_chords = exact and not steady
            ch = segment_times(field, c["pts"][i:j + 1], speed, t0 + tsum) if exact_chords else c["chord"][i:j]
            times = tsum + np.concatenate([[0.0], np.cumsum(ch)])
            if j > i:
                pieces.append(("coast", c["pts"][i:j + 1], times))
            tsum = float(times[-1])
            prev, prev_key, prev_coast = c["pts"][j], (n, j, "x"), True
        key = (prev_key, ("G",)) if not exact else ("exact", prev_key, ("G",), tsum)
        rec = free(key, prev, goal, prev_coast, False, t0 + tsum)
        if rec is None:
            reached[0] = len(pieces)
            return math.inf, None
        pieces.append(("free", rec))
        return tsum + rec["T"], pieces

    def total(state, order):
        return walk(state, order, False)[0]

    state = {c["id"]: [c["i"], c["j"]] for c in chains}
    order = [c["id"] for c in chains]
    best = total(state, order)
    evaluations = 0

    def trial_of(n, e, value):
        trial = {k: list(v) for k, v in state.items()}
        trial[n][e] = value
        return trial

    for _sweep in range(6):
        improved = False
        for n in order:
            hi = len(chains[n]["pts"]) - 1
            for e in (0, 1):
                # an infeasible start (a free piece cuts the coast): move away from the contact until feasible,
                # or at least until the walk gets past this end's piece (a later piece may cut a coast too: the
                # other end is then moved in its turn)
                if not math.isfinite(best):
                    direction = -1 if e == 0 else 1
                    step = 1
                    total(state, order)
                    got = reached[0]
                    while 0 <= state[n][e] + direction * step <= hi:
                        trial = trial_of(n, e, state[n][e] + direction * step)
                        v = total(trial, order)
                        evaluations += 1
                        if math.isfinite(v) or reached[0] > got:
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


class ClearanceWater:
    """``valid(x, y)`` eroded by a clearance: water at least ``margin`` [m] from land, for planning a route a
    real vehicle can fly near a coast (the policies' plans; the reference t* keeps the exact coast).

    The distance to land is the Euclidean distance transform of ``valid`` sampled on a raster over ``box``
    (x_min, x_max, y_min, y_max) [m] with cells of ``resolution`` [m] (default ``margin / 4``, at most 2,048
    cells along a side), interpolated bilinearly; it is accurate to about one cell. A point is water when
    ``valid`` says so and its distance to land exceeds the clearance required there,
    ``min(margin, |p - start| + c_start, |p - goal| + c_goal)``, where ``c_start`` and ``c_goal`` are half the
    start's and the goal's own distance to land: the requirement tapers to the end points so that a start (or
    a goal) closer to land than ``margin`` stays valid and the route leaves it away from the coast. Outside
    ``box`` only ``valid`` applies. :meth:`from_start` gives the same raster with another start (a re-plan).
    """

    def __init__(self, valid: Callable, box, margin: float, start, goal, resolution: float | None = None):
        if not (isinstance(margin, (int, float, np.integer, np.floating)) and not isinstance(margin, bool)
                and math.isfinite(margin) and margin > 0):
            raise ValueError(f"clearance must be a positive finite number of metres, got {margin!r}")
        x0, x1, y0, y1 = (float(v) for v in box)
        if not (x0 < x1 and y0 < y1):
            raise ValueError(f"box must be (x_min, x_max, y_min, y_max) with x_min < x_max, y_min < y_max, got {box!r}")
        self.valid = valid
        self.margin = float(margin)
        h = 0.25 * self.margin if resolution is None else float(resolution)
        h = max(h, max(x1 - x0, y1 - y0) / 2048.0)
        self.h = h
        self.x0 = x0 - self.margin
        self.y0 = y0 - self.margin
        nx = int(math.ceil((x1 - x0 + 2 * self.margin) / h)) + 1
        ny = int(math.ceil((y1 - y0 + 2 * self.margin) / h)) + 1
        X, Y = np.meshgrid(self.x0 + h * np.arange(nx), self.y0 + h * np.arange(ny))
        water = np.asarray(valid(X, Y), dtype=bool)
        self.distance = (ndimage.distance_transform_edt(water) * h if not water.all()
                         else np.full(water.shape, np.inf))
        self.start = np.asarray(start, dtype=float)
        self.goal = np.asarray(goal, dtype=float)
        self._ends()

    def _ends(self) -> None:
        self.c_start = 0.5 * float(self.distance_to_land(self.start[None, 0], self.start[None, 1])[0])
        self.c_goal = 0.5 * float(self.distance_to_land(self.goal[None, 0], self.goal[None, 1])[0])

    def from_start(self, start) -> ClearanceWater:
        """The same clearance (and raster) for a route from ``start``."""
        out = object.__new__(ClearanceWater)
        out.__dict__.update(self.__dict__)
        out.start = np.asarray(start, dtype=float)
        out._ends()
        return out

    def distance_to_land(self, x, y) -> np.ndarray:
        """Distance [m] to land, bilinear on the raster (inf off the raster)."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        D = self.distance
        fx = (x - self.x0) / self.h
        fy = (y - self.y0) / self.h
        inside = (fx >= 0) & (fy >= 0) & (fx <= D.shape[1] - 1) & (fy <= D.shape[0] - 1)
        i = np.clip(np.floor(fx).astype(int), 0, D.shape[1] - 2)
        j = np.clip(np.floor(fy).astype(int), 0, D.shape[0] - 2)
        ax = np.clip(fx - i, 0.0, 1.0)
        ay = np.clip(fy - j, 0.0, 1.0)
        with np.errstate(invalid="ignore"):
            d = (1 - ay) * ((1 - ax) * D[j, i] + ax * D[j, i + 1]) \
                + ay * ((1 - ax) * D[j + 1, i] + ax * D[j + 1, i + 1])
        return np.where(inside, d, np.inf)

    def __call__(self, x, y) -> np.ndarray:
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        need = np.minimum(self.margin, np.minimum(np.hypot(x - self.start[0], y - self.start[1]) + self.c_start,
                                                  np.hypot(x - self.goal[0], y - self.goal[1]) + self.c_goal))
        d = self.distance_to_land(x, y)
        return np.asarray(self.valid(x, y), dtype=bool) & ((d > need) | (need <= 0.0))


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
