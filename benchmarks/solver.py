"""Speed and accuracy of the minimum-time solver against the naive AREN procedure.

The naive procedure is the paper's AREN written the obvious way: one ``scipy.integrate.solve_ivp`` (RK45,
rtol 1e-8, dense output) per initial-heading guess at 0.5 deg over [0, 2 pi), each up to the same horizon
(kinematic PN arrival time + 5 %), the closest approach to the goal found from the dense output (a 1 s scan
then a bounded scalar minimisation), and the guess of least miss reported with its closest-approach time.

Compared with it: ``solve_min_time(method="aren")`` (the same procedure, all guesses in one vectorised RK4)
and ``solve_min_time()`` (the default "extremals" method: sweep + Newton polish to a verified hit), on the
compiled kernels (the default for fields that have one) and on the numpy path (``compiled=False``). Cases: the
shear current (analytic optimum), a vortex pair, and the gridded ``arbitrary`` scenario (Table VI).

Two more tables: the compiled against the numpy path on the solver's scenarios (``vortex-pair-3``,
``arbitrary``, ``ocean-sample`` with its land mask), and the end-point error of the polish's DOP853 against
its rtol on a smooth and on a gridded field (why the polish is tighter, not looser, on gridded fields).

Usage::

    python benchmarks/solver.py                          # print the Markdown tables
    python benchmarks/solver.py --write docs/benchmarks-solver.md
    python benchmarks/solver.py --no-vortex --no-gridded --repeats 3  # shear case only, quicker

Timings are wall-clock medians on this machine; they are reported, never asserted by the tests.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from auv_current_env.currents import VorticalSource, shear_current
from auv_current_env.scenarios import make_scenario
from auv_current_env.vehicle import R2D4Params
from baselines.optimal import make_dynamics, pn_arrival_time, shear_analytic, solve_min_time, zermelo_rhs

#: R2D4's design speed [m/s], the speed of every solve here.
U0 = R2D4Params().design_speed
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
    num, c_num, w_num = timed(lambda: solve_min_time(field, start, goal, U0, compiled=False),
                              max(1, repeats // 3))
    ref_t, ref_psi = reference if reference is not None else (ext.time, ext.initial_heading)
    ref_label = "analytic" if reference is not None else "extremals"

    def naive():  # the reference navigation for the horizon is part of the procedure, as in the solver
        return naive_aren(field, start, goal, U0, 1.05 * pn_arrival_time(field, start, goal, U0))

    nai, c_nai, w_nai = timed(naive, naive_repeats)
    for label, res, cpu, wall in (
        ("naive AREN (solve_ivp per guess)", nai, c_nai, w_nai),
        ('solve_min_time(method="aren")', {"time": are.time, "initial_heading": are.initial_heading,
                                          "miss": are.miss}, c_are, w_are),
        ("solve_min_time(compiled=False) (extremals, numpy path)",
         {"time": num.time, "initial_heading": num.initial_heading, "miss": num.miss}, c_num, w_num),
        ("solve_min_time() (extremals, compiled)", {"time": ext.time, "initial_heading": ext.initial_heading,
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


def scenario_rows(names, repeats):
    """The compiled against the numpy path on the solver's scenarios (land mask as the evaluator passes it)."""
    rows = []
    for name in names:
        sc = make_scenario(name)
        kw = {} if sc.land is None else {"valid": lambda x, y, sc=sc: ~sc.land(x, y)}
        fast, c_f, w_f = timed(lambda sc=sc, kw=kw: solve_min_time(sc.field, sc.start, sc.goal, U0, **kw), repeats)
        ref, c_r, w_r = timed(lambda sc=sc, kw=kw: solve_min_time(sc.field, sc.start, sc.goal, U0, compiled=False,
                                                                  **kw), max(1, repeats // 3))
        rows.append({"scenario": name, "field": type(sc.field).__name__, "cpu_c": c_f, "wall_c": w_f,
                     "cpu_n": c_r, "wall_n": w_r, "time": fast.time, "dt": abs(fast.time - ref.time),
                     "cands": f"{len(fast.candidates)} / {len(ref.candidates)}", "rtol": fast.diagnostics["rtol"]})
    return rows


def scenario_markdown(rows):
    head = ("| scenario | field | CPU compiled [ms] | wall [ms] | CPU numpy path [ms] | wall [ms] | speed-up (CPU) "
            "| t* [s] | abs diff t* [s] | hits compiled / numpy | polish rtol |\n"
            "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n")
    return head + "".join(
        f"| {r['scenario']} | {r['field']} | {1e3 * r['cpu_c']:.1f} | {1e3 * r['wall_c']:.1f} | "
        f"{1e3 * r['cpu_n']:.0f} | {1e3 * r['wall_n']:.0f} | {r['cpu_n'] / r['cpu_c']:.0f}x | {r['time']:.4f} | "
        f"{r['dt']:.1e} | {r['cands']} | {r['rtol']:.0e} |\n" for r in rows)


def noise_rows(rtols=(1e-6, 1e-8, 1e-10, 1e-11, 1e-12, 1e-13)):
    """End-point error of the polish's integration (compiled DOP853, four extremal-like trajectories in one
    integration, as Newton runs them) against a 1e-14 reference, on a smooth and on a gridded field."""
    pair = make_scenario("vortex-pair-3")
    grid = make_scenario("arbitrary")
    rows = []
    for label, sc in (("vortex-pair-3 (analytic)", pair), ("arbitrary (gridded)", grid)):
        dyn = make_dynamics(sc.field, U0, True)
        dist = float(np.hypot(*(sc.goal - sc.start)))
        t_ref = dist / U0 * 0.7
        psi0 = np.deg2rad([20.0, 20.0 + 1e-4, -30.0, 50.0])
        T = np.array([1.0, 1.0, 1.1, 0.9]) * t_ref
        args = (sc.start, psi0, T, 0.0)
        ref = dyn.integrate(*args, 1e-14, 1e-14 * dist, False).y[:, -1]
        for rtol in rtols:
            sol = dyn.integrate(*args, rtol, rtol * dist, False)
            end = sol.y[:, -1]
            err = np.hypot(end[:4] - ref[:4], end[4:8] - ref[4:8])
            rows.append({"field": label, "rtol": rtol, "steps": sol.t.size - 1, "err": float(err.max()),
                         "err_rel": float(err.max() / dist)})
    return rows


def noise_markdown(rows):
    head = ("| field | rtol | DOP853 steps | max end-point error [m] | / distance | / rtol |\n"
            "|---|---:|---:|---:|---:|---:|\n")
    return head + "".join(f"| {r['field']} | {r['rtol']:.0e} | {r['steps']} | {r['err']:.1e} | {r['err_rel']:.1e} | "
                          f"{r['err_rel'] / r['rtol']:.2g} |\n" for r in rows)


def first_solve_in_a_new_process():
    """CPU and wall time of importing the solver and its first solve in a fresh interpreter (cached kernels)."""
    code = ("import time; c, w = time.process_time(), time.perf_counter(); "
            "from auv_current_env.scenarios import make_scenario; from baselines.optimal import solve_min_time; "
            f"s = make_scenario('arbitrary'); solve_min_time(s.field, s.start, s.goal, {U0!r}); "
            "print(time.process_time() - c, time.perf_counter() - w)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    cpu, wall = (float(v) for v in out.stdout.split())
    return cpu, wall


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
    ap.add_argument("--no-gridded", action="store_true", help="skip the gridded cases and tables")
    args = ap.parse_args(argv)
    solve_min_time(shear_current(U0, 100.0), (-186.0, 366.0), (0.0, 0.0), U0)  # load the compiled kernels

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
    if not args.no_gridded:
        sc = make_scenario("arbitrary")
        r, ext_g = run_case("arbitrary (Table VI, gridded)", sc.field, sc.start, sc.goal, None,
                            max(1, args.repeats // 2), 1)
        rows += r
        notes.append(f"Arbitrary: {sc.field!r}, start {tuple(map(float, sc.start))}, goal "
                     f"{tuple(map(float, sc.goal))}; {len(ext_g.candidates)} extremals hit the goal; errors measured "
                     "against the compiled extremals solution.")
        if r[1]["dpsi"] > 1.0:
            notes.append(f"Arbitrary: AREN's least-miss guess ({r[1]['psi0_deg']:.1f} deg, {r[1]['time']:.3f} s, "
                         f"miss {r[1]['miss']:.1f} m) is another extremal than the fastest "
                         f"({np.rad2deg(ext_g.initial_heading):.3f} deg, {ext_g.time:.3f} s).")
    notes += [
        "naive AREN: one solve_ivp (RK45, rtol 1e-8, dense output) per 0.5 deg guess up to 1.05 x the kinematic "
        "PN time (the PN simulation included in its time, as in the solver's), closest approach by a 1 s scan + "
        "bounded minimisation; run once.",
        "The AREN rows (naive and vectorised) carry the 0.5 deg resolution error; the extremals rows are "
        "Newton-polished hits, so their speed-up is at better-than-equal accuracy.",
        "compiled: the sweep, the polish's DOP853 and the reference navigation on the field kernels "
        "(baselines.optimal.kernels, the default for fields that have one); numpy path: compiled=False, "
        "run max(1, repeats // 3) times.",
        f"Machine: {platform.platform()}, Python {platform.python_version()}, numpy {np.__version__}, "
        f"scipy {scipy.__version__}, {os.cpu_count()} CPUs; medians of {args.repeats} runs (vortex: "
        f"{max(1, args.repeats // 2)}); CPU time is process_time (the machine is shared, wall time can be higher "
        f"under load); "
        f"{_dt.date.today().isoformat()}.",
        "Reproduce: `python benchmarks/solver.py --write docs/benchmarks-solver.md`.",
    ]
    text = markdown(rows, notes)
    if not args.no_gridded:
        first_cpu, first_wall = first_solve_in_a_new_process()
        text += ("\n## Compiled and numpy path on the solver's scenarios\n\n"
                 + scenario_markdown(scenario_rows(("vortex-pair-3", "arbitrary", "ocean-sample"),
                                                   max(1, args.repeats // 2)))
                 + "\n- ocean-sample is solved with its land mask, `valid=lambda x, y: ~s.land(x, y)`, as the "
                 "evaluator does.\n"
                 "- Hits: the extremals found by each path (they agree to Newton's tolerance, 0.01 hit_tol, "
                 "~1e-5 s).\n"
                 f"- First solve in a new process (arbitrary, import included, kernels cached): CPU "
                 f"{first_cpu:.2f} s, wall {first_wall:.2f} s: importing numba and loading the cached machine "
                 "code. After an edit of a kernel source (any of the package's kernel files) the first solve "
                 "compiles the solver kernels again, once.\n")
        text += ("\n## Polish accuracy on a gridded field\n\n" + noise_markdown(noise_rows())
                 + "\n- Four trajectories integrated together in normalised time as the polish does (the "
                 "compiled DOP853), end points against rtol 1e-14. On the analytic field the error stays below rtol "
                 "times the distance; on the gridded field it is tens to hundreds of times that, the more so the "
                 "tighter the rtol: the bicubic spline is C2, "
                 "its third derivative jumps at every cell boundary, and DOP853's error estimate misses most "
                 "of the error of the steps that cross one. That error also changes with the step sequence, "
                 "i.e. with psi0 and T, so Newton (tolerance 0.01 hit_tol = 1e-5 m here) sees it as noise.\n"
                 "- Hence no looser rtol on gridded fields, though the interpolant itself is far less accurate "
                 "than 1e-10: the hit is verified on the field as given, and at 1e-10 Newton already stalled "
                 "and lost extremals. The default there is 1e-12 (GRIDDED_RTOL), and a candidate that stalls "
                 "within hit_tol is retried at 100x tighter rtol, down to 1e-13; the compiled path makes "
                 "that cheap.\n")
    print(text)
    if args.write is not None:
        atomic_write(args.write, "# Minimum-time solver benchmark\n\n" + text)
        print(f"wrote {args.write}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
