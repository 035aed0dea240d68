"""Accuracy and cost of the vehicle's integrators (``EnvConfig.integrator``), in one run.

Usage::

    python benchmarks/integration.py              # the study of docs/benchmarks.md ("The integrators")
    python benchmarks/integration.py --quick      # fewer fields and steps

1. **Open loop against a tight reference.** On random-eddies and random-eddies-strong fields, from the env's
   start, a sequence of 10 s control steps with the commands that stress an integrator most: deflection steps
   (the rudder slews between its limits), full turns (heading commands of +-90 deg, alternating: the rudder
   saturates and its rate limit binds) and random headings. The reference keeps the model's autopilot at its
   0.1 s period and integrates the vehicle between autopilot samples with 16 RK4 steps of 6.25 ms (compiled
   from the control kernel's own autopilot, RK4 stage and field evaluation); ``rk4`` (the default) and
   ``rk3-path`` fly the same commands in the compiled engine.
   Reported: the position error after the first 10 s step and the worst over the sequence.
2. **Closed loop, the benchmark's own episodes.** Pure pursuit (PN) on test-split fields with each integrator:
   the largest position gap between the two trajectories, the change of the arrival time, and the change of the
   mean arrival time (the benchmark tables print t / t* to 3 decimals).
3. **Cost.** One 10 s control step of 32 vehicles on random-eddies (heading-los, 5 x 5 patch), the engine only,
   median of alternating repeats, and the vector env's step with its resets.

The tolerances the tests hold are ``runge_kutta.PATH_TOLERANCE_STEP`` / ``PATH_TOLERANCE_EPISODE``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from auv_current_env.layout import SIM_INTEGRAL, SIM_REFERENCE, SIM_TIME  # noqa: E402
from auv_current_env.runge_kutta import INTEGRATORS, PATH_TOLERANCE_EPISODE, PATH_TOLERANCE_STEP  # noqa: E402
from auv_current_env.simulation import command_from_action  # noqa: E402
from auv_current_env.vector import AUVCurrentVectorEnv  # noqa: E402

REFERENCE_SPLIT = 16          # RK4 steps per 0.1 s autopilot sample in the reference
COMMANDS = {"deflection steps": "deflection", "full turns": "heading", "random headings": "heading"}
LOS = {"action_mode": "heading-los", "control_period": 10.0, "current_patch": 5, "patch_spacing": 100.0}


def _actions(kind: str, steps: int, rng) -> np.ndarray:
    if kind == "deflection steps":
        return np.where(np.arange(steps) % 2 == 0, 1.0, -1.0)
    if kind == "full turns":   # heading mode, action * pi: +-90 deg, each held two steps (turn, then settle)
        return np.where(np.arange(steps) // 2 % 2 == 0, 0.5, -0.5)
    return rng.uniform(-1.0, 1.0, steps)


def _reference_kernel():
    """The reference integration, compiled from the control kernel's own pieces (its autopilot, RK4 stage and
    field evaluation): per control step, the autopilot every ``dt`` and ``split`` RK4 steps of ``dt / split``
    between its samples, the command held."""
    from numba import njit

    from auv_current_env.compiled import control

    @njit(cache=False)
    def run(state, integral, reference, commands, heading_mode, n_sub, dt, split, cfg, kinds, params, count, blob):
        c = control._model_tuples(cfg)
        gains = control._gains(cfg)
        s0, s1, s2, s3, s4, s5, s6 = state[0], state[1], state[2], state[3], state[4], state[5], state[6]
        h = dt / split
        t = 0.0
        out = np.empty((commands.shape[0], 2))
        for k in range(commands.shape[0]):
            for _ in range(n_sub):
                if heading_mode:
                    deflection, integral, reference = control.pid_command(commands[k], s2, s5, integral, reference,
                                                                          dt, gains)
                else:
                    deflection = commands[k]
                for m in range(split):
                    s0, s1, s2, s3, s4, s5, s6 = control._rk4(s0, s1, s2, s3, s4, s5, s6, deflection, t + m * h, h,
                                                              c, kinds, params, count, blob)
                t += dt
            out[k, 0], out[k, 1] = s0, s1
        return out

    return run


_REFERENCE = None


def _reference(env: AUVCurrentVectorEnv, actions: np.ndarray) -> np.ndarray:
    """Positions after each control step of the tight reference (no goal or boundary: the caller stops at the
    env's end), from the env's first sub-env as it was reset."""
    global _REFERENCE
    if _REFERENCE is None:
        _REFERENCE = _reference_kernel()
    cfg = env.config
    mode = ("deflection", "heading", "heading-los").index(cfg.action_mode)
    if mode == 2:
        raise ValueError("the open-loop reference takes deflection or heading commands")
    commands = np.array([command_from_action(float(a), mode, 0.0, 0.0, 0.0, 0.0, cfg.vehicle.max_deflection)
                         for a in actions], dtype=float)
    engine = env.engine
    table = engine.fields
    return _REFERENCE(env.sim[0, :7].copy(), float(env.sim[0, SIM_INTEGRAL]), float(env.sim[0, SIM_REFERENCE]),
                      commands, mode == 1, round(cfg.control_period / cfg.physics_dt), cfg.physics_dt,
                      REFERENCE_SPLIT, engine.cfg, table.kinds[0], table.params[0], int(table.counts[0]), table.blob)


def open_loop(fields: int, steps: int) -> list[dict]:
    rows = []
    for scenario in ("random-eddies", "random-eddies-strong"):
        for kind, mode in COMMANDS.items():
            errors = {i: ([], []) for i in INTEGRATORS}
            for seed in range(fields):
                actions = _actions(kind, steps, np.random.default_rng(seed))
                ref = None
                for integrator in INTEGRATORS:
                    env = AUVCurrentVectorEnv(num_envs=1, scenario=scenario, action_mode=mode, control_period=10.0,
                                              time_limit=1e5, integrator=integrator)
                    env.reset(seed=seed)
                    if ref is None:
                        ref = _reference(env, actions)
                    gaps = []
                    for k, a in enumerate(actions):
                        _, _, terminated, truncated, info = env.step_active(np.array([[a]], np.float32),
                                                                            np.ones(1, bool))
                        gaps.append(float(np.hypot(*(info["position"][0] - ref[k]))))
                        if terminated[0] or truncated[0]:
                            break
                    errors[integrator][0].append(gaps[0])
                    errors[integrator][1].append(max(gaps))
            rows.append({"scenario": scenario, "commands": kind,
                         **{f"{i} 10 s": max(errors[i][0]) for i in INTEGRATORS},
                         **{f"{i} worst": max(errors[i][1]) for i in INTEGRATORS}})
    return rows


def closed_loop(fields: int) -> list[dict]:
    import gymnasium as gym

    from baselines.episodes import run_episode
    from baselines.policies import make_policy

    rows = []
    for scenario in ("random-eddies", "random-eddies-strong"):
        gaps, dts, times, reasons = [], [], {i: [] for i in INTEGRATORS}, 0
        for seed in range(1_000_000, 1_000_000 + fields):   # the benchmark's test seeds
            results = {}
            for integrator in INTEGRATORS:
                env = gym.make("auv_current_env/R2D4-v0", scenario=scenario, integrator=integrator, **LOS)
                results[integrator] = run_episode(env, make_policy("pn"), seed)
                env.close()
            a, b = results["rk4"], results["rk3-path"]
            n = min(len(a.series["x"]), len(b.series["x"]))
            gaps.append(float(np.max(np.hypot(a.series["x"][:n] - b.series["x"][:n],
                                              a.series["y"][:n] - b.series["y"][:n]))))
            dts.append(abs(a.time - b.time))
            reasons += a.reason != b.reason
            for i in INTEGRATORS:
                times[i].append(results[i].time)
        rows.append({"scenario": scenario, "episodes": fields, "worst gap": max(gaps), "worst dt": max(dts),
                     "reasons differ": reasons,
                     "mean time rk4": statistics.fmean(times["rk4"]),
                     "mean time rk3-path": statistics.fmean(times["rk3-path"])})
    return rows


def _engine_step_cost(integrator: str, n: int, repeats: int) -> tuple[float, float]:
    """(engine-only seconds per env-step, vector env seconds per env-step with resets), medians."""
    env = AUVCurrentVectorEnv(num_envs=n, scenario="random-eddies", integrator=integrator, **LOS)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (200, n, 1)).astype(np.float32)
    eng = env.engine
    substeps = np.full(n, 100, dtype=np.int64)
    obs = np.zeros((n, env.single_observation_space.shape[0]), np.float32)
    start = env.sim.copy()
    engine_times, env_times = [], []
    for _ in range(repeats):
        eng.sim[:] = start
        eng.sim[:, SIM_TIME] = 0.0
        t0 = time.perf_counter()
        for k in range(5):
            eng.step(actions[k, :, 0].astype(np.float64), substeps, obs)
        engine_times.append((time.perf_counter() - t0) / (5 * n))
    env.reset(seed=1)
    for _ in range(repeats):
        t0 = time.perf_counter()
        for k in range(40):
            env.step(actions[k])
        env_times.append((time.perf_counter() - t0) / (40 * n))
    return statistics.median(engine_times), statistics.median(env_times)


def cost(repeats: int) -> dict:
    for integrator in INTEGRATORS:  # compile and warm up
        _engine_step_cost(integrator, 32, 1)
    samples = {i: ([], []) for i in INTEGRATORS}
    for _ in range(3):   # alternate, so a change of the machine's load hits both
        for integrator in INTEGRATORS:
            engine, env = _engine_step_cost(integrator, 32, repeats)
            samples[integrator][0].append(engine)
            samples[integrator][1].append(env)
    return {i: (statistics.median(samples[i][0]), statistics.median(samples[i][1])) for i in INTEGRATORS}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 fields, 10 steps, 10 closed-loop episodes")
    args = parser.parse_args(argv)
    fields, steps, episodes, repeats = (3, 10, 10, 5) if args.quick else (8, 30, 40, 15)
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import throughput as tp

    print(f"Machine: {tp.load()}.\n")
    print(f"### Open loop against the tight reference ({fields} fields per row, {steps} control steps of 10 s)\n")
    print("| scenario | commands | rk4 after 10 s | rk3-path after 10 s | rk4 worst | rk3-path worst |")
    print("|---|---|---:|---:|---:|---:|")
    for r in open_loop(fields, steps):
        print(f"| {r['scenario']} | {r['commands']} | {r['rk4 10 s']:.1e} m | {r['rk3-path 10 s']:.1e} m | "
              f"{r['rk4 worst']:.1e} m | {r['rk3-path worst']:.1e} m |")
    print(f"\nTolerances: {PATH_TOLERANCE_STEP:g} m after a 10 s step, {PATH_TOLERANCE_EPISODE:g} m over an episode.\n")
    print(f"### Closed loop: PN on the test split's first {episodes} fields, rk3-path against rk4\n")
    print("| scenario | episodes | worst position gap | worst arrival-time change | reasons differ | "
          "mean time rk4 | mean time rk3-path |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for r in closed_loop(episodes):
        print(f"| {r['scenario']} | {r['episodes']} | {r['worst gap']:.1e} m | {r['worst dt']:.1e} s | "
              f"{r['reasons differ']} | {r['mean time rk4']:.3f} s | {r['mean time rk3-path']:.3f} s |")
    print("\n### Cost of one 10 s control step, 32 vehicles, random-eddies (heading-los, 5 x 5 patch)\n")
    costs = cost(repeats)
    base = costs["rk4"]
    print("| integrator | engine per env-step | vs rk4 | vector env step with resets | vs rk4 |")
    print("|---|---:|---:|---:|---:|")
    for integrator, (engine, env) in costs.items():
        print(f"| {integrator} | {engine * 1e6:.1f} µs | {base[0] / engine:.2f}x | {env * 1e6:.1f} µs | "
              f"{base[1] / env:.2f}x |")
    print(f"\n{tp.load()} at the end.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
