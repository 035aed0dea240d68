"""Every performance benchmark of issue 6 in one run, printed as Markdown (under five minutes on this machine).

Usage::

    python benchmarks/run_all.py                 # print the tables
    python benchmarks/run_all.py --quick         # shorter timings (about a minute)
    python benchmarks/run_all.py --plot docs/benchmarks-scaling.png   # also write the scaling plot

Sections: where the time of a step goes (profile), the cost of one control step (``step_cost.py``), the single
env against ``Pendulum-v1``, the native vector env against ``SyncVectorEnv``, scaling with the number of envs
and the gridded field's size, memory over a million steps, the import time and PPO on the native env against
``DummyVecEnv``. The minimum-time solver has its own script (``benchmarks/solver.py``). Ratios are measured
in the same run; the machine's load average is printed because other work on it slows every number.
"""

from __future__ import annotations

import cProfile
import io
import pstats
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import step_cost  # noqa: E402
import throughput as tp  # noqa: E402


def _fmt(rate: float) -> str:
    return "n/a" if rate != rate else f"{rate:,.0f}"


def profile_section(steps: int = 300) -> str:
    """cProfile of single-env steps on the numpy path and on the compiled path (top functions by own time)."""
    import os

    out = []
    for label, numpy_path in (("numpy path (AUV_CURRENT_ENV_NUMPY=1)", True), ("compiled path", False)):
        if numpy_path:
            os.environ["AUV_CURRENT_ENV_NUMPY"] = "1"
        try:
            env = gym.make(tp.DEFAULT_ID)
            env.reset(seed=0)
            env.action_space.seed(0)
            actions = [env.action_space.sample() for _ in range(steps)]
            env.step(actions[0])
            profiler = cProfile.Profile()
            t0 = time.perf_counter()
            profiler.enable()
            for a in actions:
                *_, te, tr, _ = env.step(a)
                if te or tr:
                    env.reset()
            profiler.disable()
            wall = (time.perf_counter() - t0) / steps
        finally:
            os.environ.pop("AUV_CURRENT_ENV_NUMPY", None)
        buffer = io.StringIO()
        stats = pstats.Stats(profiler, stream=buffer).sort_stats("tottime")
        total = sum(v[2] for v in stats.stats.values())
        rows = sorted(stats.stats.items(), key=lambda kv: -kv[1][2])[:6]
        out.append(f"**{label}**: {wall * 1e6:,.1f} µs per step under the profiler\n")
        out.append("| function | calls per step | own time share |")
        out.append("|---|---:|---:|")
        for (filename, line, name), (_, calls, own, _cum, _) in rows:
            where = f"{Path(filename).name}:{line} {name}" if line else name
            out.append(f"| `{where}` | {calls / steps:,.1f} | {own / total:.0%} |")
        out.append("")
    return "\n".join(out)


def main() -> None:
    quick = "--quick" in sys.argv
    plot_path = None
    if "--plot" in sys.argv:
        plot_path = Path(sys.argv[sys.argv.index("--plot") + 1])
    seconds = 0.4 if quick else 1.0
    started = time.perf_counter()
    print("# auv-current-env performance benchmarks\n")
    print(f"Machine: {tp.load()}; numpy {np.__version__}, gymnasium {gym.__version__}.\n")

    print("## Where the time of a step goes\n")
    print(profile_section(100 if quick else 300))

    print("## Cost of one 1 s control step (10 RK4 substeps of 0.1 s), vortex-pair-3\n")
    print(step_cost.table(0.3 if quick else 1.0))
    print()

    print("## Single env through gymnasium.make, random actions\n")
    single = tp.single_vs_pendulum(seconds)
    print("| env | steps/s |\n|---|---:|")
    print(f"| `{tp.DEFAULT_ID}` | {_fmt(single['ours'])} |")
    print(f"| `Pendulum-v1` | {_fmt(single['pendulum'])} |")
    print(f"\nRatio to Pendulum-v1: **{single['ours'] / single['pendulum']:.2f}** (target >= 1).\n")

    print("## Native vector env against SyncVectorEnv (env-steps/s, random actions)\n")
    print("Medians of five interleaved measurements per row (the host's other tenants move one by up to 30 %).\n")
    rows = tp.vector_vs_sync([1, 64, 1024, 16384], seconds)
    print("| envs | native (default, one core) | native, all cores | SyncVectorEnv | best native / sync |")
    print("|---:|---:|---:|---:|---:|")
    for r in rows:
        best = max(r["native"], r["native_parallel"])
        ratio = "n/a" if r["sync"] != r["sync"] else f"{best / r['sync']:.1f}x"
        print(f"| {r['num_envs']:,} | {_fmt(r['native'])} | {_fmt(r['native_parallel'])} | {_fmt(r['sync'])} | "
              f"{ratio} |")
    print("\nTargets at 1,024 envs: >= 300,000 env-steps/s and >= 20x SyncVectorEnv.\n")

    print("## Scaling\n")
    scale = tp.scaling([1, 4, 16, 64, 256, 1024, 4096, 16384], seconds / 2)
    print("| envs | env-steps/s, one core | µs per env-step | env-steps/s, parallel=True |\n|---:|---:|---:|---:|")
    for r in scale:
        print(f"| {r['num_envs']:,} | {_fmt(r['rate'])} | {r['us_per_env_step']:.2f} | {_fmt(r['rate_parallel'])} |")
    grid = tp.gridded_scaling([80.0, 40.0, 20.0, 10.0, 5.0], seconds / 2)
    print("\n| gridded cell [m] | nodes | env-steps/s (1,024 envs) |\n|---:|---:|---:|")
    for r in grid:
        print(f"| {r['resolution']:g} | {r['nodes']:,} | {_fmt(r['rate'])} |")
    if plot_path is not None:
        tp.plot(scale, grid, plot_path)
        print(f"\nPlot: `{plot_path}`")
    print()

    print("## Memory (tracemalloc) and import time\n")
    mem = tp.memory(vector_steps=200 if quick else 977, single_steps=20_000 if quick else 200_000)
    print("Traced from before each env is built; growth = end minus the first quarter (after the warm-up).\n")
    print("| run | env-steps | traced memory at 1/4, 1/2, 3/4, end (KiB above start) | growth | peak |")
    print("|---|---:|---|---:|---:|")
    for key, label in (("vector", "vector env, 1,024 vortex-pair-3 envs"),
                       ("vector-random", "vector env, 1,024 random-eddies envs"), ("single", "single env")):
        m = mem[key]
        marks = ", ".join(f"{v:,.1f}" for v in m["marks_kib"])
        print(f"| {label} | {m['env_steps']:,} | {marks} | {m['growth_kib']:+,.1f} KiB | {m['peak_kib']:,.1f} KiB |")
    print(f"\n`import auv_current_env` in a fresh interpreter: **{tp.import_time():.3f} s** (best of 5; target < 1 s)."
          "\n")

    print("## PPO (stable-baselines3) on the native env against DummyVecEnv\n")
    ppo = tp.ppo_ratio(iterations=2 if quick else 8)
    if ppo is None:
        print("stable-baselines3 not installed: skipped.\n")
    else:
        print(f"{ppo['num_envs']} envs, {ppo['timesteps']:,} timesteps, n_steps 64, 2 epochs, one torch thread: "
              f"native {ppo['native_s']:.1f} s, DummyVecEnv {ppo['dummy_s']:.1f} s, **{ppo['ratio']:.2f}x** "
              "faster.\n")
    print(f"Total benchmark time: {time.perf_counter() - started:.0f} s; {tp.load()} at the end.")


if __name__ == "__main__":
    main()
