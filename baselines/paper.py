"""``auv-eval paper``: the seed paper's Tables III, V and VI recomputed beside its own numbers, with figures.

Two kinds of numbers stand beside the paper's:

* the **kinematic** answers of the guidance problem itself -- the vehicle moving by (2.1) at R2D4's design
  speed (:data:`U0`) --
  from :mod:`baselines.optimal`: the minimum time ``t*`` (verified extremal), the paper's own AREN procedure
  (fixed 0.5 deg sweep), the analytic shear solution (5.2), and kinematic PN and tracking;
* **flights of R2D4** in :class:`auv_current_env.env.AUVCurrentEnv`: the 3-DOF dynamics, the thruster's lag
  and rate limit and the PID autopilot, with the policies of :mod:`baselines.policies`. They are flown twice:
  with the current entering only through the kinematics, as in the paper's (2.1) ("paper's current model"),
  and with the full model, whose non-uniform-current terms (``docs/r2d4-model.md``) the paper does not have.

Each claim the reproduction must show is checked and printed with a tick or a cross.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from auv_current_env.io import atomic_write_text, json_ready
from auv_current_env.scenarios import PAPER_TABLE_V, PAPER_TABLE_VI, make_scenario
from auv_current_env.vehicle import R2D4Params
from baselines.episodes import Evaluation
from baselines.evaluate import evaluate, json_default, markdown_table, plot_evaluation
from baselines.guidance import wrap_2pi
from baselines.optimal import pn_arrival_time, shear_analytic, solve_min_time, tracking_arrival_time
from baselines.warmup import compile_kernels

__all__ = ["reproduce_paper", "PHYSICS"]

#: R2D4's design speed and the power the paper charges at fixed throttle (0.1984 kW: its energy is this times the
#: elapsed time), both from the vehicle's parameters (Table I).
U0 = R2D4Params().design_speed
POWER_KW = R2D4Params().propulsive_power / 1e3

#: The two vehicle models the tables are flown with.
PHYSICS: dict[str, dict[str, Any]] = {
    "paper": {"vehicle": {"current_gradient_terms": False}},
    "full": {},
}
PHYSICS_LABEL = {"paper": "R2D4, paper's current model (2.1)", "full": "R2D4, full model"}


@dataclass
class Check:
    claim: str
    passed: bool
    detail: str

    def line(self) -> str:
        return f"- {'✓' if self.passed else '✗'} {self.claim} — {self.detail}"


def _deg(rad: float) -> float:
    return float(np.degrees(wrap_2pi(rad)))


def _times(ev: Evaluation) -> dict[str, float]:
    return {e.policy: (e.time if e.success else math.inf) for e in ev.episodes}


def _run(scenario: str, policies: list[str], physics: str, progress: bool) -> Evaluation:
    return evaluate(scenario, policies, episodes=1, seed=0, env_kwargs={**PHYSICS[physics], "action_mode": "heading"},
                    progress=progress)


def _pn_final_heading(scenario, arrival: float) -> float:
    """Kinematic PN's heading [deg] at arrival: the bearing to the goal 0.1 s before it (scipy, independent of
    the sweep integrator)."""
    from scipy.integrate import solve_ivp

    goal = scenario.goal

    def rhs(t, p):
        psi = math.atan2(goal[1] - p[1], goal[0] - p[0])
        u, v = scenario.field.velocity(p[0], p[1], t)
        return [U0 * math.cos(psi) + float(u), U0 * math.sin(psi) + float(v)]

    end = max(arrival - 0.1, 0.0)
    sol = solve_ivp(rhs, (0.0, end), scenario.start, rtol=1e-10, atol=1e-8)
    x, y = sol.y[:, -1]
    return _deg(math.atan2(goal[1] - y, goal[0] - x))


def _gain(t_opt: float, t_pn: float) -> float:
    return 100.0 * (1.0 - t_opt / t_pn) if math.isfinite(t_opt) and math.isfinite(t_pn) else math.nan


#: The policies flown in Tables V and VI.
FOUR_POLICIES = ("pn", "tracking", "optimal", "optimal-replan")


@dataclass
class _Part:
    """What one table of the report adds: its Markdown lines, its checks, its entries of ``results.json`` and
    the figures it wrote."""

    sections: list[str] = field(default_factory=list)
    checks: list[Check] = field(default_factory=list)
    results: dict[str, Any] = field(default_factory=dict)
    figures: list[str] = field(default_factory=list)


def _table_iii(out: Path, plots: bool, progress: bool, say: Callable[[str], None]) -> _Part:
    """Table III: the shear's analytic and numerical optimum, AREN's, PN's, and R2D4's flights (Fig. 8)."""
    part = _Part()
    say("Table III: shearing current")
    shear = make_scenario("shear")
    analytic = shear_analytic(shear.start, shear.goal, U0, 100.0)
    t0 = time.perf_counter()
    numeric = solve_min_time(shear.field, shear.start, shear.goal, U0)
    solve_seconds = time.perf_counter() - t0
    aren = solve_min_time(shear.field, shear.start, shear.goal, U0, method="aren")
    pn_kin = pn_arrival_time(shear.field, shear.start, shear.goal, U0)
    pn_kin_final = _pn_final_heading(shear, pn_kin)
    pn_heading0 = _deg(shear.initial_heading)
    evs = {p: _run("shear", ["pn", "optimal", "optimal-replan"], p, progress) for p in PHYSICS}
    flights = {p: _times(ev) for p, ev in evs.items()}
    pn_final = {p: next(_deg(e.series["heading"][-1]) for e in ev.episodes if e.policy == "pn")
                for p, ev in evs.items()}
    paper3 = shear.paper
    rows = [
        ["initial heading", paper3["optimal_initial_heading_deg"], paper3["pn_initial_heading_deg"],
         _deg(analytic.initial_heading), _deg(numeric.initial_heading), _deg(aren.initial_heading), pn_heading0,
         "", ""],
        ["final heading", paper3["optimal_final_heading_deg"], paper3["pn_final_heading_deg"],
         _deg(analytic.final_heading), _deg(numeric.final_heading), _deg(aren.final_heading), pn_kin_final,
         pn_final["paper"], pn_final["full"]],
        ["navigation time", paper3["optimal_time"], paper3["pn_time"], analytic.time, numeric.time, aren.time,
         pn_kin, flights["paper"]["pn"], flights["full"]["pn"]],
    ]
    part.sections += ["## Table III — optimal guidance in a shearing current (Table II data)", "",
                 markdown_table(["", "paper optimal (analytic/numerical)", "paper PN", "analytic (5.2)",
                                 "optimal, verified extremal", "AREN (paper's 0.5° sweep)", "PN kinematic",
                                 "PN, R2D4 (paper's current model)", "PN, R2D4 (full model)"], rows,
                                digits=[0, 2, 2, 3, 3, 2, 2, 2, 2]),
                 "",
                 f"The paper prints 345 / 210 / 353.8 (analytic) and 345.0 / 210.1 / 353.7 (numerical). R2D4 flights "
                 f"of the optimal heading series: open loop {flights['paper']['optimal']:.1f} s (paper's current "
                 f"model) and {flights['full']['optimal']:.1f} s (full model); re-planned every 30 s: "
                 f"{flights['paper']['optimal-replan']:.1f} s and {flights['full']['optimal-replan']:.1f} s. With the "
                 "current entering only through the kinematics, R2D4 flies the optimum within about 1 % (it stops "
                 "at the 5 m goal radius and lags the schedule while turning). The full model's non-uniform-current "
                 "terms matter here: the shear's gradient (0.0154 1/s) changes the water the vehicle meets along "
                 "its path, which the kinematic optimum ignores, so the open-loop schedule drifts and only "
                 f"re-planning recovers the optimum. Solve time {solve_seconds:.3f} s (the kernels' one-time "
                 "compilation is not in it: it is reported at the end).", ""]
    part.checks += [
        Check("numeric optimum matches the analytic shear solution within 0.01 s and 0.01°",
              abs(numeric.time - analytic.time) < 0.01
              and abs(_deg(numeric.initial_heading) - _deg(analytic.initial_heading)) < 0.01
              and abs(_deg(numeric.final_heading) - _deg(analytic.final_heading)) < 0.01,
              f"t* {numeric.time:.3f} vs {analytic.time:.3f} s, ψ0 {_deg(numeric.initial_heading):.3f} vs "
              f"{_deg(analytic.initial_heading):.3f}°, ψf {_deg(numeric.final_heading):.3f} vs "
              f"{_deg(analytic.final_heading):.3f}°"),
        Check("PN's initial heading is 296.94°", abs(pn_heading0 - 296.94) < 0.005, f"{pn_heading0:.3f}°"),
        Check("PN's time within 1 % of 739.17 s", abs(pn_kin / 739.17 - 1) < 0.01,
              f"kinematic PN {pn_kin:.2f} s ({100 * (pn_kin / 739.17 - 1):+.2f} %); R2D4 PN "
              f"{flights['paper']['pn']:.2f} s (paper's current model), {flights['full']['pn']:.2f} s (full)"),
    ]
    part.results["table_iii"] = {"analytic": analytic.to_dict(), "numeric": numeric.to_dict(), "aren": aren.to_dict(),
                            "pn_kinematic_time": pn_kin, "pn_initial_heading_deg": pn_heading0,
                            "flights": flights, "pn_final_heading_deg": pn_final, "solve_seconds": solve_seconds}
    if plots:
        from auv_current_env.render import plot_paths, save_figure

        ev = evs["paper"]
        paths = {e.policy: (e.series["x"], e.series["y"]) for e in ev.episodes}
        paths["optimal, analytic (5.2)"] = (analytic.x, analytic.y)
        paths["optimal, numerical"] = (numeric.x, numeric.y)
        fig = plot_paths(shear.field, shear.bounds, paths, start=shear.start, goal=shear.goal,
                         title="Fig. 8: optimally guided navigation in a shearing current")
        save_figure(fig, out / "fig08-shear.png")
        part.figures.append("fig08-shear.png")

    return part


def _table_v(out: Path, plots: bool, progress: bool, say: Callable[[str], None]) -> _Part:
    """Table V: PN, tracking and the optimum in the three vortex-pair cases, kinematic and flown (Figs. 9a-c)."""
    part = _Part()
    rows_v: list[list[Any]] = []
    part.results["table_v"] = {}
    for case in (1, 2, 3):
        name = f"vortex-pair-{case}"
        say(f"Table V case {case}")
        sc = make_scenario(name)
        t_star = solve_min_time(sc.field, sc.start, sc.goal, U0).time
        kin = {"pn": pn_arrival_time(sc.field, sc.start, sc.goal, U0),
               "tracking": tracking_arrival_time(sc.field, sc.start, sc.goal, U0), "optimal": t_star}
        evs = {p: _run(name, list(FOUR_POLICIES), p, progress) for p in PHYSICS}
        fl = {p: _times(ev) for p, ev in evs.items()}
        paper = PAPER_TABLE_V[case]
        for label, src in (("paper", None), ("kinematic", kin), (PHYSICS_LABEL["paper"], fl["paper"]),
                           (PHYSICS_LABEL["full"], fl["full"])):
            if src is None:
                t_pn, t_tr, t_op = paper["pn_time"], paper["tracking_time"], paper["optimal_time"]
                t_re = math.nan
            else:
                t_pn, t_tr, t_op = src["pn"], src["tracking"], src["optimal"]
                t_re = src.get("optimal-replan", math.nan)
            rows_v.append([case, label, t_pn, t_tr, t_op, t_re, POWER_KW * t_pn, POWER_KW * t_tr,
                           POWER_KW * t_op, _gain(t_op, t_pn)])
        for label, src in (("kinematic", kin), (PHYSICS_LABEL["paper"], fl["paper"])):
            ok = src["optimal"] <= src["tracking"] + 1e-6 and src["tracking"] <= src["pn"] + 1e-6
            part.checks.append(Check(f"Table V case {case} ({label}): optimal ≤ tracking ≤ PN", ok,
                                f"{src['optimal']:.1f} ≤ {src['tracking']:.1f} ≤ {src['pn']:.1f}"))
            g = _gain(src["optimal"], src["pn"])
            lo, hi = {1: (-math.inf, 2.0), 2: (1.0, 5.0), 3: (10.0, math.inf)}[case]
            want = {1: "under 2 %", 2: "between 1 % and 5 %", 3: "at least 10 %"}[case]
            part.checks.append(Check(f"Table V case {case} ({label}): gain of optimal over PN {want}",
                                lo <= g <= hi if case != 1 else g < hi, f"{g:.1f} % (paper "
                                f"{_gain(paper['optimal_time'], paper['pn_time']):.1f} %)"))
        part.results["table_v"][case] = {"t_star": t_star, "kinematic": kin, "flights": fl}
        if plots:
            ev = evs["paper"]
            plot_evaluation(ev, out, prefix=f"fig09{'abc'[case - 1]}-{name}-")
            part.figures.append(f"fig09{'abc'[case - 1]}-{name}-paths.png")
    part.sections += ["## Table V — navigation in a current induced by two vortical sources", "",
                 "The source positions and the start and goal are reconstructed (the paper gives only the "
                 "strengths, Table IV): see `docs/scenarios.md`. Optimal = open-loop tracking of the optimal "
                 "heading series, as in the paper; re-plan = the same, re-solved from the vehicle's position every "
                 "30 s.", "",
                 markdown_table(["case", "", "PN (s)", "tracking (s)", "optimal (s)", "optimal re-plan (s)",
                                 "PN (kJ)", "tracking (kJ)", "optimal (kJ)", "gain opt/PN (%)"], rows_v,
                                digits=[0, 0, 1, 1, 1, 1, 1, 1, 1, 1]), ""]

    return part


def _table_vi(out: Path, plots: bool, progress: bool, say: Callable[[str], None]) -> _Part:
    """Table VI: the arbitrary field, kinematic and flown, and the optimal flight's peak deflection (Figs. 10-12)."""
    part = _Part()
    say("Table VI: arbitrary field")
    sc = make_scenario("arbitrary")
    t_star = solve_min_time(sc.field, sc.start, sc.goal, U0).time
    kin = {"pn": pn_arrival_time(sc.field, sc.start, sc.goal, U0),
           "tracking": tracking_arrival_time(sc.field, sc.start, sc.goal, U0), "optimal": t_star}
    evs = {p: _run("arbitrary", list(FOUR_POLICIES), p, progress) for p in PHYSICS}
    fl = {p: _times(ev) for p, ev in evs.items()}
    peak = {p: next(e.peak_deflection_deg for e in ev.episodes if e.policy == "optimal") for p, ev in evs.items()}
    rows_vi = []
    for label, src in (("paper", {"pn": PAPER_TABLE_VI["pn_time"], "tracking": PAPER_TABLE_VI["tracking_time"],
                                  "optimal": PAPER_TABLE_VI["optimal_time"]}),
                       ("kinematic", kin), (PHYSICS_LABEL["paper"], fl["paper"]),
                       (PHYSICS_LABEL["full"], fl["full"])):
        rows_vi.append([label, src["pn"], src["tracking"], src["optimal"], src.get("optimal-replan", math.nan),
                        POWER_KW * src["pn"], POWER_KW * src["tracking"], POWER_KW * src["optimal"],
                        _gain(src["optimal"], src["pn"])])
    part.sections += ["## Table VI — navigation in an arbitrarily distributed current", "",
                 "The field is a reconstruction of the paper's pattern (Fig. 10) on a regular grid; see "
                 "`docs/scenarios.md`.", "",
                 markdown_table(["", "PN (s)", "tracking (s)", "optimal (s)", "optimal re-plan (s)", "PN (kJ)",
                                 "tracking (kJ)", "optimal (kJ)", "gain opt/PN (%)"], rows_vi,
                                digits=[0, 1, 1, 1, 1, 1, 1, 1, 1]),
                 "",
                 f"Peak thruster deflection of the optimal flight: {peak['paper']:.1f}° (paper's current model), "
                 f"{peak['full']:.1f}° (full model); the paper reports 7.3° of the ±20° range.", ""]
    for label, src in (("kinematic", kin), (PHYSICS_LABEL["paper"], fl["paper"])):
        g = _gain(src["optimal"], src["pn"])
        part.checks.append(Check(f"Table VI ({label}): optimal at least 30 % faster than PN", g >= 30.0, f"{g:.1f} %"))
        part.checks.append(Check(f"Table VI ({label}): tracking slower than PN", src["tracking"] > src["pn"],
                            f"{src['tracking']:.1f} vs {src['pn']:.1f} s"))
    part.checks.append(Check("the optimal flight's peak deflection is well inside ±20°", peak["paper"] < 15.0,
                        f"{peak['paper']:.1f}° (paper 7.3°)"))
    part.results["table_vi"] = {"t_star": t_star, "kinematic": kin, "flights": fl, "optimal_peak_deflection_deg": peak}
    if plots:
        ev = evs["paper"]
        plot_evaluation(ev, out, prefix="fig10-arbitrary-")
        part.figures += ["fig10-arbitrary-paths.png", "fig10-arbitrary-headings.png (Fig. 11)",
                    "fig10-arbitrary-deflections.png (Fig. 12)"]

    return part


def _reference_bounds_check(results: dict[str, Any]) -> Check:
    """Whether t* bounds every kinematic baseline and paper-model flight of Tables V and VI."""
    # t* is the minimum time of the kinematics (2.1), so it bounds the kinematic baselines and the flights in which
    # the current enters only through the kinematics, less the time the 5 m goal radius saves (5 m over the
    # slowest closing speed at the goal). The full model's gradient terms change the vehicle's speed through the
    # water, so its flights are not bounded by t* (reported, not checked).
    ref_ok, ref_detail = [], []
    for key in ("table_v", "table_vi"):
        blocks = results[key].items() if key == "table_v" else [("VI", results[key])]
        for label, block in blocks:
            sc = make_scenario(f"vortex-pair-{label}" if key == "table_v" else "arbitrary")
            c_goal = float(np.hypot(*sc.field.velocity(sc.goal[0], sc.goal[1], 0.0)))
            allowance = 5.0 / max(U0 - c_goal, 0.1 * U0)
            times = [t for k, t in block["flights"]["paper"].items() if k != "optimal-replan"]
            times += list(block["kinematic"].values())
            ok = all(block["t_star"] <= t + allowance + 1e-6 for t in times)
            ref_ok.append(ok)
            ref_detail.append(f"{'case ' + str(label) if key == 'table_v' else 'Table VI'}: t* {block['t_star']:.1f}"
                              f" ≤ {min(times):.1f} + {allowance:.1f} s")
    return Check("the minimum-time reference is no greater than any kinematic baseline's or paper-model "
                        "flight's time (less what the 5 m goal radius saves)", all(ref_ok), "; ".join(ref_detail))



def reproduce_paper(out_dir: str | Path = "paper-results", *, plots: bool = True, progress: bool = True,
                    log: Callable[[str], None] | None = None) -> str:
    """Recompute Tables III, V and VI; write ``report.md``, ``results.json`` and figures to ``out_dir``.

    Returns the Markdown report (also written to ``report.md``).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    say = log or (lambda msg: None)
    # The kernels first, timed apart: on a first run their compilation would otherwise count as solve time.
    compile_seconds = compile_kernels()
    started = time.perf_counter()
    checks: list[Check] = []
    results: dict[str, Any] = {}
    sections: list[str] = ["# The seed paper reproduced", "",
                           "Kim & Ura, *Fuel-optimally guided navigation and tracking control of AUV under current "
                           "interaction*. Times in seconds, headings in degrees (counter-clockwise from +x), energy "
                           f"in kJ ({POWER_KW * 1e3:.1f} W x time, as the paper counts it). Kinematic = the vehicle "
                           f"moving by (2.1) at {U0:g} m/s; R2D4 = flown in the environment (3-DOF dynamics, "
                           "actuator, PID autopilot), "
                           "with the current entering only through the kinematics as in (2.1) (\"paper's current "
                           "model\") or with the full model's non-uniform-current terms.", ""]
    figures: list[str] = []

    for number, table in enumerate((_table_iii, _table_v, _table_vi)):
        part = table(out, plots, progress, say)
        sections += part.sections
        checks += part.checks
        figures += part.figures
        results.update(part.results)
        if number == 0:
            results["kernel_compile_seconds"] = compile_seconds
    checks.append(_reference_bounds_check(results))

    elapsed = time.perf_counter() - started
    sections += ["## Checks", "", *[c.line() for c in checks], ""]
    if figures:
        sections += ["## Figures", "", *[f"- `{f}`" for f in figures], ""]
    sections += [f"_Computed in {elapsed:.0f} s, after {compile_seconds:.0f} s loading or compiling the kernels "
                 f"(compiled once per installation, then loaded from numba's cache in about a second)._", ""]
    report = "\n".join(sections)
    atomic_write_text(out / "report.md", report)
    results["checks"] = [{"claim": c.claim, "passed": c.passed, "detail": c.detail} for c in checks]
    atomic_write_text(out / "results.json", json.dumps(json_ready(results), indent=2, default=json_default) + "\n")
    return report

