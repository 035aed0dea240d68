"""Reconstruct and verify the geometry of the vortex-pair and arbitrary scenarios (docs/scenarios.md).

    python scripts/reconstruct_scenarios.py            # kinematic + dynamic times, inequalities, robustness
    python scripts/reconstruct_scenarios.py --quick    # the same, kinematic only
    python scripts/reconstruct_scenarios.py --search 3 # re-run the search behind a case (1, 2, 3 or arbitrary)

The seed paper gives the strengths of its two vortical sources (Table IV) and the times of Tables V and VI, but
neither the positions of the sources nor the start and goal. The geometry in ``auv_current_env/scenarios/builtin.py``
(``VORTEX_PAIR_*``, ``ARBITRARY_*``, ``arbitrary_field_analytic``) was chosen with the search below so that the
paper's orderings hold, with a margin, for the kinematic references of ``baselines/optimal/`` and for the
R2D4 dynamics of the environment. This script prints the evidence:

* kinematic: ``pn_arrival_time``, ``tracking_arrival_time`` and ``solve_min_time`` at 1.544 m/s (to the goal
  itself);
* dynamic: the registered environments (arrival = within the env's 5 m goal radius). PN is action 0 in
  ``heading-los`` mode; tracking commands ``tracking_heading`` every 1 s step in ``heading`` mode; optimal
  commands the kinematic optimum's heading series ``sol.heading_at(t + lead)`` open loop in ``heading`` mode
  from ``start_heading = sol.initial_heading``, then homes by straight-line tracking for the last
  ``--handover`` metres (or once the series is used up). The lead (default 6 s) compensates the autopilot's
  lag behind a ramped heading command (about 7 s, measured). The plain open-loop run (no lead, homing only
  after the series ends) is printed too;
* robustness: every source coordinate scaled by 0.95 / 1.05 (16 layouts per case) and every source moved
  10 m along each axis (8 layouts per case), kinematic and (without ``--quick``) dynamic.
"""

from __future__ import annotations

import argparse
import itertools
import math
import time
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

import auv_current_env  # noqa: F401  (registers the env ids)
from auv_current_env import currents as cur
from auv_current_env import scenarios as sc
from baselines.guidance import tracking_heading, wrap_angle
from baselines.optimal import pn_arrival_time, solve_min_time, tracking_arrival_time

U0 = sc.DESIGN_SPEED
STILL_WATER = float(np.hypot(*np.subtract(sc.VORTEX_PAIR_GOAL, sc.VORTEX_PAIR_START))) / U0
ENV_IDS = {1: "auv_current_env/R2D4-VortexPair1-v0", 2: "auv_current_env/R2D4-VortexPair2-v0",
           3: "auv_current_env/R2D4-VortexPair3-v0", "arbitrary": "auv_current_env/R2D4-Arbitrary-v0"}


# ---------------------------------------------------------------------------------------------------------------
# the requirements
# ---------------------------------------------------------------------------------------------------------------

def checks(case, pn: float, tr: float, opt: float) -> list[tuple[str, bool]]:
    """The required relations for ``case`` (1, 2, 3 or "arbitrary") as (label, holds) pairs."""
    gain = (pn - opt) / pn
    if case == "arbitrary":
        return [("opt <= 0.70 PN", opt <= 0.70 * pn), ("tracking > PN", tr > pn)]
    out = [("opt <= tr <= PN", opt <= tr + 1e-6 and tr <= pn + 1e-6)]
    if case == 1:
        out.append(("gain < 2%", gain < 0.02))
    elif case == 2:
        out.append(("1% <= gain <= 5%", 0.01 <= gain <= 0.05))
    else:
        out.append(("gain >= 10%", gain >= 0.10))
    return out


def paper(case) -> dict:
    return sc.PAPER_TABLE_VI if case == "arbitrary" else sc.PAPER_TABLE_V[case]


# ---------------------------------------------------------------------------------------------------------------
# kinematic references
# ---------------------------------------------------------------------------------------------------------------

@dataclass
class Kinematic:
    pn: float
    tracking: float
    optimal: float
    solve_s: float
    sol: object


def kinematic(field, start, goal) -> Kinematic:
    t0 = time.perf_counter()
    sol = solve_min_time(field, start, goal, U0)
    solve_s = time.perf_counter() - t0
    return Kinematic(pn_arrival_time(field, start, goal, U0), tracking_arrival_time(field, start, goal, U0),
                     sol.time, solve_s, sol)


def pair_field(p1, p2) -> cur.SumField:
    return cur.SumField([cur.VorticalSource.paper_table_iv(1, *p1), cur.VorticalSource.paper_table_iv(2, *p2)])


def pair_times(p1, p2) -> tuple[float, float, float, object]:
    k = kinematic(pair_field(p1, p2), sc.VORTEX_PAIR_START, sc.VORTEX_PAIR_GOAL)
    return k.pn, k.tracking, k.optimal, k.sol


# ---------------------------------------------------------------------------------------------------------------
# dynamic runs in the registered environments
# ---------------------------------------------------------------------------------------------------------------

def _make(target, mode: str):
    """An env from a registered id, or the generic id around a :class:`Scenario` (perturbed layouts)."""
    if isinstance(target, str):
        return gym.make(target, action_mode=mode)
    return gym.make("auv_current_env/R2D4-v0", scenario=target, action_mode=mode)


def _finish(info) -> float:
    return float(info["elapsed_time"]) if info["is_success"] else math.inf


def dynamic_pn(env_id) -> tuple[float, float]:
    env = _make(env_id, "heading-los")
    _, info = env.reset(seed=0)
    peak = 0.0
    while True:
        _, _, term, trunc, info = env.step(np.zeros(1, np.float32))
        peak = max(peak, abs(info["deflection"]))
        if term or trunc:
            return _finish(info), math.degrees(peak)


def dynamic_tracking(env_id) -> tuple[float, float]:
    env = _make(env_id, "heading")
    s = env.unwrapped.scenario
    _, info = env.reset(seed=0)
    peak = 0.0
    while True:
        x, y = info["position"]
        u, v = s.field.velocity(x, y, info["elapsed_time"])
        psi = tracking_heading(x, y, s.start, s.goal, float(u), float(v), U0)
        _, _, term, trunc, info = env.step(np.array([float(wrap_angle(psi)) / math.pi], np.float32))
        peak = max(peak, abs(info["deflection"]))
        if term or trunc:
            return _finish(info), math.degrees(peak)


@dataclass
class OptimalRun:
    time: float
    peak_open_loop: float    # deg, largest deflection while the heading series is flown
    peak: float              # deg, whole run (the terminal homing included)
    handover: float | None   # s, when homing took over (None: arrived on the series)
    closest: float           # m, closest approach to the goal while on the series


def dynamic_optimal(env_id, sol, lead: float, handover: float) -> OptimalRun:
    """Open-loop optimal heading series (``lead`` s ahead), then terminal homing.

    Homing starts within ``handover`` m of the goal, or once the series is used up: straight-line tracking
    from the handover point to the goal, which is the optimal law where the current is near uniform (5.4) and
    so continues the optimum's crab angle instead of turning to the line of sight as pure pursuit would.
    """
    env = _make(env_id, "heading")
    s = env.unwrapped.scenario
    _, info = env.reset(seed=0, options={"start_heading": float(sol.initial_heading)})
    peak_ol = peak = 0.0
    closest = math.inf
    switched, origin = None, None
    while True:
        t = float(info["elapsed_time"])
        x, y = info["position"]
        if switched is None and (t >= sol.time or info["distance_to_goal"] < handover):
            switched, origin = t, (float(x), float(y))
        if switched is None:
            psi = float(sol.heading_at(t + lead))
        else:
            u, v = s.field.velocity(x, y, t)
            psi = float(tracking_heading(x, y, origin, s.goal, float(u), float(v), U0))
        _, _, term, trunc, info = env.step(np.array([float(wrap_angle(psi)) / math.pi], np.float32))
        d = abs(info["deflection"])
        peak = max(peak, d)
        if switched is None:
            peak_ol = max(peak_ol, d)
            closest = min(closest, float(info["distance_to_goal"]))
        if term or trunc:
            return OptimalRun(_finish(info), math.degrees(peak_ol), math.degrees(peak), switched, closest)


# ---------------------------------------------------------------------------------------------------------------
# the report
# ---------------------------------------------------------------------------------------------------------------

def _fmt_checks(items) -> str:
    return ", ".join(f"{label} {'OK' if ok else 'FAIL'}" for label, ok in items)


def _side_note(case, sol) -> str:
    """Which side of each source the optimal path passes (where the source lies within the leg's x-range)."""
    if case == "arbitrary" or not sol.has_path:
        return ""
    notes = []
    for k, (xs, ys) in enumerate(sc.VORTEX_PAIR_SOURCES[case], start=1):
        if not sol.x.min() <= xs <= sol.x.max():
            notes.append(f"No. {k} lies beyond the end of the leg")
            continue
        y = float(np.interp(xs, sol.x, sol.y)) if np.all(np.diff(sol.x) > 0) else float(
            sol.y[int(np.argmin(np.abs(sol.x - xs)))])
        notes.append(f"passes {'north' if y > ys else 'south'} of No. {k} (y = {y:.0f} m at x = {xs:g} m)")
    return f"optimum {'; '.join(notes)}; path y in [{sol.y.min():.0f}, {sol.y.max():.0f}] m"


def report(quick: bool, lead: float, handover: float) -> bool:
    all_ok = True
    rows = []
    for case in (1, 2, 3, "arbitrary"):
        name = "arbitrary" if case == "arbitrary" else f"vortex-pair-{case}"
        s = sc.make_scenario(name)
        k = kinematic(s.field, s.start, s.goal)
        p = paper(case)
        kin_checks = checks(case, k.pn, k.tracking, k.optimal)
        all_ok &= all(ok for _, ok in kin_checks)
        print(f"\n== {name}: start {tuple(s.start.tolist())}, goal {tuple(s.goal.tolist())}"
              + ("" if case == "arbitrary" else
                 f", No. 1 at {sc.VORTEX_PAIR_SOURCES[case][0]}, No. 2 at {sc.VORTEX_PAIR_SOURCES[case][1]}"))
        print(f"   kinematic solve {k.solve_s:.1f} s ({k.sol.status}, {len(k.sol.candidates)} candidate(s)); "
              f"{_side_note(case, k.sol)}")
        print(f"   kinematic checks: {_fmt_checks(kin_checks)}")
        row = {"case": name, "paper": (p["pn_time"], p["tracking_time"], p["optimal_time"]),
               "kin": (k.pn, k.tracking, k.optimal)}
        if not quick:
            env_id = ENV_IDS[case]
            pn, pk_pn = dynamic_pn(env_id)
            tr, pk_tr = dynamic_tracking(env_id)
            op = dynamic_optimal(env_id, k.sol, lead, handover)
            plain = dynamic_optimal(env_id, k.sol, 0.0, 0.0)
            dyn_checks = checks(case, pn, tr, op.time)
            all_ok &= all(ok for _, ok in dyn_checks)
            row["dyn"] = (pn, tr, op.time)
            print(f"   dynamic checks:   {_fmt_checks(dyn_checks)}")
            hand = "arrived on the series" if op.handover is None else f"homing from t = {op.handover:.0f} s"
            print(f"   peak deflection [deg]: PN {pk_pn:.1f}, tracking {pk_tr:.1f}, optimal {op.peak_open_loop:.1f} "
                  f"on the series, {op.peak:.1f} in all ({hand})")
            print(f"   plain open loop (no lead, homing only after the series ends): {plain.time:.1f} s, closest "
                  f"approach on the series {plain.closest:.1f} m, peak deflection {plain.peak:.1f} deg")
        rows.append(row)

    print(f"\nTimes [s] (still water over the 800 m leg: {STILL_WATER:.1f} s; arbitrary leg 900 m: "
          f"{900.0 / U0:.1f} s). gain = (PN - optimal) / PN.")
    head = f"{'case':<15} {'':<10} {'PN':>7} {'track':>7} {'optimal':>8} {'gain':>7} {'track/PN':>9} {'opt/PN':>7}"
    print(head)
    print("-" * len(head))
    for row in rows:
        for label in ("paper", "kin", "dyn"):
            if label not in row:
                continue
            pn, tr, op = row[label]
            print(f"{row['case'] if label == 'paper' else '':<15} {label:<10} {pn:7.1f} {tr:7.1f} {op:8.1f} "
                  f"{(pn - op) / pn:7.1%} {tr / pn:9.3f} {op / pn:7.3f}")
    return all_ok


def perturbed_layouts(case) -> list[np.ndarray]:
    """Every coordinate x 0.95 / 1.05 (16 layouts), then each source moved 10 m along each axis (8 layouts)."""
    base = np.array(sc.VORTEX_PAIR_SOURCES[case], dtype=float)
    layouts = [base * np.array(f).reshape(2, 2) for f in itertools.product((0.95, 1.05), repeat=4)]
    for i, (dx, dy) in itertools.product(range(2), ((10, 0), (-10, 0), (0, 10), (0, -10))):
        q = base.copy()
        q[i] += (dx, dy)
        layouts.append(q)
    return layouts


def robustness(dynamic: bool, lead: float, handover: float) -> bool:
    """The checks over perturbed source layouts (kinematic, and dynamic unless ``dynamic`` is False)."""
    ok_all = True
    what = "kinematic and dynamic" if dynamic else "kinematic"
    print(f"\nRobustness ({what}): coordinates x 0.95 / 1.05 (16 layouts) and 10 m moves (8 layouts) per case")
    for case in (1, 2, 3):
        for mode in ("kinematic", "dynamic") if dynamic else ("kinematic",):
            res = []
            for q in perturbed_layouts(case):
                field = pair_field(tuple(q[0]), tuple(q[1]))
                k = kinematic(field, sc.VORTEX_PAIR_START, sc.VORTEX_PAIR_GOAL)
                if mode == "kinematic":
                    pn, tr, opt = k.pn, k.tracking, k.optimal
                else:
                    scenario = sc.Scenario(name=f"vortex-pair-{case}-perturbed", field=field,
                                           start=sc.VORTEX_PAIR_START, goal=sc.VORTEX_PAIR_GOAL,
                                           bounds=(-800.0, 800.0, -800.0, 800.0), time_limit=1500.0)
                    pn, tr = dynamic_pn(scenario)[0], dynamic_tracking(scenario)[0]
                    opt = dynamic_optimal(scenario, k.sol, lead, handover).time
                res.append((pn, tr, opt, all(ok for _, ok in checks(case, pn, tr, opt))))
            r = np.array([x[:3] for x in res])
            gains = (r[:, 0] - r[:, 2]) / r[:, 0]
            n_ok = sum(x[3] for x in res)
            ok_all &= n_ok == len(res)
            print(f"   case {case} {mode:<9}: {n_ok}/{len(res)} layouts satisfy the checks; gain {gains.min():.1%} .. "
                  f"{gains.max():.1%}; tracking - PN <= {np.max(r[:, 1] - r[:, 0]):+.1f} s; optimal - tracking <= "
                  f"{np.max(r[:, 2] - r[:, 1]):+.1f} s; optimal {r[:, 2].min():.1f} .. {r[:, 2].max():.1f} s")
    return ok_all


# ---------------------------------------------------------------------------------------------------------------
# the search (how the geometry was found)
# ---------------------------------------------------------------------------------------------------------------

# Paper targets and the boxes the random stage samples (x1, y1, x2, y2 ranges in metres): case 2 keeps No. 1
# north of the leg near the goal's end and No. 2 south of it, case 3 makes them straddle the downstream half.
SEARCH_BOXES = {2: ((250, 650), (0, 300), (-600, 250), (-250, -20)),
                3: ((-100, 300), (15, 150), (-100, 300), (-150, -15))}


def _score(case, pn, tr, opt) -> float:
    p = paper(case)
    s = ((pn - p["pn_time"]) / 15) ** 2 + ((tr - p["tracking_time"]) / 15) ** 2 + ((opt - p["optimal_time"]) / 10) ** 2
    paper_gain = (p["pn_time"] - p["optimal_time"]) / p["pn_time"]
    s += (((pn - opt) / pn - paper_gain) / 0.01) ** 2
    return s + 100.0 * (not all(ok for _, ok in checks(case, pn, tr, opt)))


def search(case, samples: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    if case == "1":
        print("case 1: both sources on the leg's axis, a beyond each end (No. 1 past the goal, No. 2 behind the start)")
        for a in (500.0, 550.0, 600.0, 700.0):
            pn, tr, opt, _ = pair_times((a, 0.0), (-a, 0.0))
            print(f"   a = {a:5.0f} m: PN {pn:.1f}  tracking {tr:.1f}  optimal {opt:.1f}  gain {(pn - opt) / pn:.1%}")
        return
    if case in ("2", "3"):
        c = int(case)
        box = SEARCH_BOXES[c]
        found = []
        for _ in range(samples):
            x1, y1, x2, y2 = (float(rng.uniform(*b)) for b in box)
            pn, tr, opt, sol = pair_times((x1, y1), (x2, y2))
            if not np.isfinite(opt):
                continue
            i2 = int(np.argmin(np.abs(sol.x - x2)))
            if c == 2 and sol.y[i2] > y2:   # case 2 must detour round No. 2 (pass south of it)
                continue
            found.append((_score(c, pn, tr, opt), (x1, y1), (x2, y2), pn, tr, opt))
        found.sort(key=lambda f: f[0])
        print(f"case {case}: {len(found)} of {samples} random layouts kept; best by closeness to Table V:")
        for f in found[:10]:
            print(f"   No. 1 ({f[1][0]:.0f}, {f[1][1]:.0f})  No. 2 ({f[2][0]:.0f}, {f[2][1]:.0f}):  PN {f[3]:.1f}  "
                  f"tracking {f[4]:.1f}  optimal {f[5]:.1f}  gain {(f[3] - f[5]) / f[3]:.1%}  score {f[0]:.2f}")
        if c == 2:
            print("case 2, the margin scan: No. 1 at (470, 70), No. 2 at (30, y2)")
            for y2 in (-80.0, -90.0, -100.0, -110.0, -120.0):
                pn, tr, opt, _ = pair_times((470.0, 70.0), (30.0, y2))
                print(f"   y2 = {y2:4.0f} m: PN {pn:.1f}  tracking {tr:.1f} ({tr - pn:+.1f})  optimal {opt:.1f}  "
                      f"gain {(pn - opt) / pn:.1%}")
        if c == 3:
            print("case 3, grid scan of the straddling layout (No. 1 north, No. 2 south of the leg), by gain:")
            grid = []
            for x1, x2, y1, y2 in itertools.product((100, 200, 300), (100, 200, 300), (50, 70, 90), (-60, -90, -120)):
                pn, tr, opt, _ = pair_times((x1, y1), (x2, y2))
                if tr <= pn - 5.0:
                    grid.append(((pn - opt) / pn, (x1, y1), (x2, y2), pn, tr, opt))
            for g, p1, p2, pn, tr, opt in sorted(grid, reverse=True)[:8]:
                print(f"   No. 1 {p1}  No. 2 {p2}:  PN {pn:.1f}  tracking {tr:.1f}  optimal {opt:.1f}  gain {g:.1%}")
            print("case 3, the margin scan: No. 1 at (300, y1), No. 2 at (200, -55)")
            for y1 in (35.0, 40.0, 45.0, 50.0, 55.0, 60.0, 65.0):
                pn, tr, opt, _ = pair_times((300.0, y1), (200.0, -55.0))
                print(f"   y1 = {y1:3.0f} m: PN {pn:.1f}  tracking {tr:.1f} ({tr - pn:+.1f})  optimal {opt:.1f}  "
                      f"gain {(pn - opt) / pn:.1%}")
        return
    if case == "arbitrary":
        from scipy.optimize import minimize

        print("arbitrary: Nelder-Mead on (jet, cross-flow, flank) of the analytic pattern against Table VI")
        p = sc.PAPER_TABLE_VI

        def objective(z):
            k = kinematic(sc.arbitrary_field_analytic(*z), sc.ARBITRARY_START, sc.ARBITRARY_GOAL)
            j = (((k.pn - p["pn_time"]) / 20) ** 2 + ((k.tracking - p["tracking_time"]) / 20) ** 2
                 + ((k.optimal - p["optimal_time"]) / 10) ** 2)
            print(f"   jet {z[0]:.4f} cross {z[1]:.4f} flank {z[2]:.4f}: PN {k.pn:.1f} tracking {k.tracking:.1f} "
                  f"optimal {k.optimal:.1f}  J {j:.4f}", flush=True)
            return j

        r = minimize(objective, [1.03, 0.45, 0.8], method="Nelder-Mead",
                     options={"maxfev": samples, "xatol": 0.005, "fatol": 0.01})
        print(f"   best: jet {r.x[0]:.4f}, cross {r.x[1]:.4f}, flank {r.x[2]:.4f} (J {r.fun:.4f}); "
              "scenarios/builtin.py uses 1.05, 0.44, 0.72, rounded from a 60-evaluation run (--samples 60)")
        return
    raise SystemExit(f"--search takes 1, 2, 3 or arbitrary, got {case!r}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="kinematic times and checks only")
    ap.add_argument("--search", metavar="CASE", help="re-run the search for case 1, 2, 3 or arbitrary")
    ap.add_argument("--samples", type=int, default=200, help="random layouts (cases 2, 3) or NM evaluations")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--lead", type=float, default=6.0, help="s, lead of the open-loop heading series")
    ap.add_argument("--handover", type=float, default=50.0, help="m, homing takes over this close to the goal")
    args = ap.parse_args()
    if args.search:
        search(args.search, args.samples, args.seed)
        return
    ok = report(args.quick, args.lead, args.handover)
    ok &= robustness(not args.quick, args.lead, args.handover)
    print("\nall checks hold" if ok else "\nSOME CHECKS FAIL")
    raise SystemExit(0 if ok else 1)


if __name__ == "__main__":
    main()
