"""Cost of one 1-second control step (10 RK4 substeps of 0.1 s) for 1 vehicle and for 1024 at once.

Three engines on the same physics: the numpy path (:func:`auv_current_env.simulation.advance`, as the env
ran before the kernels and still runs for fields without one), and the compiled control step
(:class:`auv_current_env.engine.compiled.CompiledEngine` on :mod:`auv_current_env.compiled.control`) serially and
on all cores. Scenario ``vortex-pair-3`` (two Lamb-Oseen
vortical sources), deflection commands, vehicles spread round the start.

Usage::

    python benchmarks/step_cost.py            # print the Markdown table

Timings are wall-clock medians on this machine; they are reported, never asserted by the tests.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from auv_current_env.autopilot import PIDGains  # noqa: E402
from auv_current_env.compiled import control  # noqa: E402
from auv_current_env.config import EnvConfig  # noqa: E402
from auv_current_env.engine import EngineSpec  # noqa: E402
from auv_current_env.engine.compiled import CompiledEngine  # noqa: E402
from auv_current_env.layout import SIM_TIME  # noqa: E402
from auv_current_env.scenarios import make_scenario  # noqa: E402
from auv_current_env.simulation import advance, initial_autopilot_state  # noqa: E402
from auv_current_env.vehicle import R2D4Params, cruise_state  # noqa: E402


def _median_time(fn, repeats: int, budget: float = 1.0) -> float:
    fn()  # warm-up (and compilation)
    times = []
    deadline = time.perf_counter() + budget
    while len(times) < repeats or (time.perf_counter() < deadline and len(times) < 50 * repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _setup(n: int, rng):
    s = make_scenario("vortex-pair-3")
    params = R2D4Params()
    start = s.start + rng.normal(0.0, 40.0, (n, 2))
    heading = np.arctan2(s.goal[1] - start[:, 1], s.goal[0] - start[:, 0])
    return s, params, cruise_state(start[:, 0], start[:, 1], heading, params)


def step_cost(n: int, engine: str, budget: float = 1.0) -> float:
    """Median wall time [s] of one control step of ``n`` vehicles with ``engine`` ("numpy", "serial", "parallel")."""
    rng = np.random.default_rng(0)
    s, params, state = _setup(n, rng)
    gains = PIDGains()
    command = rng.uniform(-1, 1, n) * params.max_deflection
    if engine == "numpy":
        integral, reference = initial_autopilot_state(n)
        c = params.constants()

        def run():
            advance(state, integral, reference, command, "deflection", s.field, np.zeros(n), 1.0, 0.1, c, gains,
                    s.goal, 5.0, s.bounds)
        return _median_time(run, 5 if n > 1 else 30, budget)
    eng = CompiledEngine(n, EngineSpec.from_config(EnvConfig(vehicle=params, autopilot=gains)))
    eng.kernel = control.step_batch_parallel if engine == "parallel" else control.step_batch
    for i in range(n):
        eng.load(i, s.field, s.goal, s.bounds, s.time_limit)
    actions = command / params.max_deflection
    substeps = np.full(n, 10, dtype=np.int64)
    obs = np.zeros((n, 14), np.float32)

    def run():
        for i in range(n):  # restart from the same states so every repeat does the same work
            eng.sim[i, :7] = state[i]
        eng.sim[:, SIM_TIME] = 0.0
        eng.step(actions, substeps, obs)

    # the restart loop is Python; time it alone and subtract
    def restart_only():
        for i in range(n):
            eng.sim[i, :7] = state[i]
        eng.sim[:, SIM_TIME] = 0.0
    return max(_median_time(run, 30, budget) - _median_time(restart_only, 30, budget / 4), 0.0)


def table(budget: float = 1.0) -> str:
    rows = ["| engine | 1 vehicle | per vehicle | 1024 vehicles | per vehicle |", "|---|---:|---:|---:|---:|"]
    results = {}
    for engine, label in (("numpy", "numpy path (`simulation.advance`)"), ("serial", "compiled, one core"),
                          ("parallel", "compiled, all cores (prange)")):
        one = step_cost(1, engine, budget)
        many = step_cost(1024, engine, budget)
        results[engine] = (one, many)
        rows.append(f"| {label} | {one * 1e6:,.1f} µs | {one * 1e6:,.1f} µs | {many * 1e3:,.2f} ms | "
                    f"{many / 1024 * 1e6:,.2f} µs |")
    speed = results["numpy"][0] / results["serial"][0], results["numpy"][1] / results["parallel"][1]
    rows.append("")
    rows.append(f"Compiled vs numpy: {speed[0]:,.0f}x for one vehicle (serial), {speed[1]:,.0f}x for 1024 "
                "(all cores).")
    return "\n".join(rows)


def main() -> None:
    print("## Cost of one 1 s control step (10 RK4 substeps), vortex-pair-3\n")
    print(table())


if __name__ == "__main__":
    main()
