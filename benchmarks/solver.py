"""Speed and accuracy of the minimum-time solver against the naive AREN procedure.

The naive procedure is the paper's AREN written the obvious way: one ``scipy.integrate.solve_ivp`` (RK45,
rtol 1e-8, dense output) per initial-heading guess at 0.5 deg over [0, 2 pi), each up to the same horizon
(kinematic PN arrival time + 5 %), the closest approach to the goal found from the dense output (a 1 s scan
then a bounded scalar minimisation), and the guess of least miss reported with its closest-approach time.

Compared with it: ``solve_min_time(method="aren")`` (the same procedure, all guesses in one vectorised RK4)
and ``solve_min_time()`` (the default "extremals" method: sweep + Newton polish to a verified hit).

Usage::

    python benchmarks/solver.py                          # print the Markdown table
    python benchmarks/solver.py --write docs/benchmarks-solver.md
    python benchmarks/solver.py --no-vortex --repeats 3  # shear case only, quicker

Timings are wall-clock medians on this machine; they are reported, never asserted by the tests.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from auv_current_env.currents import VorticalSource, shear_current
from baselines.optimal import pn_arrival_time, shear_analytic, solve_min_time, zermelo_rhs

U0 = 1.544
HALF_DEGREE = float(np.deg2rad(0.5))


def naive_aren(field, start, goal, speed, horizon, heading_step=HALF_DEGREE, rtol=1e-8):
    """One solve_ivp per guess; closest approach from the dense output; least miss wins."""
    start = np.asarray(start, float)
    goal = np.asarray(goal, float)

    def rhs(t, z):
        dx, dy, dp = zermelo_rhs(field, z[0], z[1], z[2], t, speed)
        return [float(dx), float(dy), float(dp)]

    best = (np.inf, np.nan, np.nan)
    tgrid = np.linspace(0.0, horizon, int(np.ceil(horizon)) + 1)
    for psi0 in np.arange(0.0, 2 * np.pi - 1e-12, heading_step):
        sol = solve_ivp(rhs, (0.0, horizon), [start[0], start[1], psi0], rtol=rtol, atol=1e-6,
                        dense_output=True)
        z = sol.sol(tgrid)
        d = np.hypot(z[0] - goal[0], z[1] - goal[1])
        k = int(np.argmin(d))
        lo, hi = tgrid[max(k - 1, 0)], tgrid[min(k + 1, tgrid.size - 1)]

        def dist(t, sol=sol):
            p = sol.sol(t)
            return float(np.hypot(p[0] - goal[0], p[1] - goal[1]))

        r = minimize_scalar(dist, bounds=(lo, hi), method="bounded", options={"xatol": 1e-6})
        miss, tca = (r.fun, r.x) if r.fun < d[k] else (d[k], tgrid[k])
        if miss < best[0]:
            best = (miss, psi0, tca)
    return {"miss": best[0], "initial_heading": best[1], "time": best[2]}


def timed(fn, repeats):
    """Median CPU time (process_time: robust to other processes on the machine) and median wall time."""
    out, cpu, wall = None, [], []
    for _ in range(repeats):
        c, w = time.process_time(), time.perf_counter()
        out = fn()
        cpu.append(time.process_time() - c)
        wall.append(time.perf_counter() - w)
    return out, statistics.median(cpu), statistics.median(wall)


def ang(a, b):
    return abs(np.rad2deg((a - b + np.pi) % (2 * np.pi) - np.pi))


def run_case(name, field, start, goal, reference, repeats, naive_repeats):
    """Rows of the table for one case; ``reference`` = (t*, psi0) to measure errors against, or None."""
    rows = []
    ext, c_ext, w_ext = timed(lambda: solve_min_time(field, start, goal, U0), repeats)
    are, c_are, w_are = timed(lambda: solve_min_time(field, start, goal, U0, method="aren"), repeats)
    ref_t, ref_psi = reference if reference is not None else (ext.time, ext.initial_heading)
    ref_label = "analytic" if reference is not None else "extremals"

    def naive():  # the reference navigation for the horizon is part of the procedure, as in the solver
        return naive_aren(field, start, goal, U0, 1.05 * pn_arrival_time(field, start, goal, U0))

    nai, c_nai, w_nai = timed(naive, naive_repeats)
    for label, res, cpu, wall in (
        ("naive AREN (solve_ivp per guess)", nai, c_nai, w_nai),
        ('solve_min_time(method="aren")', {"time": are.time, "initial_heading": are.initial_heading,
                                          "miss": are.miss}, c_are, w_are),
        ("solve_min_time() (extremals)", {"time": ext.time, "initial_heading": ext.initial_heading,
                                          "miss": ext.miss}, c_ext, w_ext),
    ):
        rows.append({
            "case": name,
            "method": label,
            "ms": 1e3 * cpu,
            "wall_ms": 1e3 * wall,
            "time": res["time"],
            "psi0_deg": float(np.rad2deg(res["initial_heading"])),
            "dt": abs(res["time"] - ref_t),
            "dpsi": ang(res["initial_heading"], ref_psi),
            "miss": res["miss"],
            "speedup": c_nai / cpu,
            "ref": ref_label,
        })
    return rows, ext


def markdown(rows, notes):
    head = ("| case | method | CPU per solve [ms] | wall [ms] | t* [s] | psi0 [deg] | abs err t* [s] "
            "| abs err psi0 [deg] | miss [m] | speed-up vs naive (CPU) |\n"
            "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|\n")
    body = "".join(
        f"| {r['case']} | {r['method']} | {r['ms']:.1f} | {r['wall_ms']:.1f} | {r['time']:.4f} | {r['psi0_deg']:.4f} "
        f"| {r['dt']:.2e} ({r['ref']}) | {r['dpsi']:.2e} | {r['miss']:.2e} | {r['speedup']:.0f}x |\n"
        for r in rows)
    return head + body + "\n" + "\n".join(f"- {n}" for n in notes) + "\n"


def atomic_write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", type=Path, help="also write the report to this Markdown file (atomically)")
    ap.add_argument("--repeats", type=int, default=7, help="repeats of each fast solve (median reported)")
    ap.add_argument("--no-vortex", action="store_true", help="skip the vortex-pair case")
    args = ap.parse_args(argv)

    rows = []
    shear = shear_current(U0, 100.0)
    a = shear_analytic((-186.0, 366.0), (0.0, 0.0), U0, 100.0)
    r, ext = run_case("shear (Table II)", shear, (-186.0, 366.0), (0.0, 0.0), (a.time, a.initial_heading),
                      args.repeats, 1)
    rows += r
    notes = [f"Shear analytic (5.2): t* = {a.time:.4f} s, psi0 = {np.rad2deg(a.initial_heading):.4f} deg, "
             f"psi_f = {np.rad2deg(a.final_heading):.4f} deg; extremals: psi_f = "
             f"{np.rad2deg(ext.final_heading):.4f} deg (error {ang(ext.final_heading, a.final_heading):.1e} deg)."]
    if not args.no_vortex:
        pair = (VorticalSource(-100.0, 50.0, m=-20.0, K=-25.0, speed_limit=0.8004)
                + VorticalSource(100.0, -50.0, m=-20.0, K=20.0, speed_limit=0.7071))
        r, ext_v = run_case("vortex pair (Table IV strengths)", pair, (-400.0, 0.0), (400.0, 0.0), None,
                            max(1, args.repeats // 2), 1)
        rows += r
        notes.append(f"Vortex pair: sources at (-100, 50) and (100, -50), start (-400, 0), goal (400, 0); "
                     f"{len(ext_v.candidates)} extremals hit the goal; errors there are measured against the "
                     "extremals solution (verified hit, miss shown).")
        aren_row = r[1]
        if aren_row["dpsi"] > 1.0:
            notes.append(f"Vortex pair: AREN's least-miss guess ({aren_row['psi0_deg']:.1f} deg, "
                         f"{aren_row['time']:.3f} s) follows another extremal than the fastest one "
                         f"({np.rad2deg(ext_v.initial_heading):.3f} deg, {ext_v.time:.3f} s): the smallest miss "
                         "on the sweep is not the fastest path.")
    notes += [
        "naive AREN: one solve_ivp (RK45, rtol 1e-8, dense output) per 0.5 deg guess up to 1.05 x the kinematic "
        "PN time (the PN simulation included in its time, as in the solver's), closest approach by a 1 s scan + "
        "bounded minimisation; run once.",
        "The AREN rows (naive and vectorised) carry the 0.5 deg resolution error; the extremals row is a "
        "Newton-polished hit, so its speed-up is at better-than-equal accuracy.",
        f"Machine: {platform.platform()}, Python {platform.python_version()}, numpy {np.__version__}, "
        f"scipy {scipy.__version__}, {os.cpu_count()} CPUs; medians of {args.repeats} runs (vortex: "
        f"{max(1, args.repeats // 2)}); CPU time is process_time (the machine is shared, wall time can be higher "
        f"under load); "
        f"{_dt.date.today().isoformat()}.",
        "Reproduce: `python benchmarks/solver.py --write docs/benchmarks-solver.md`.",
    ]
    text = markdown(rows, notes)
    print(text)
    if args.write is not None:
        atomic_write(args.write, "# Minimum-time solver benchmark\n\n" + text)
        print(f"wrote {args.write}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
