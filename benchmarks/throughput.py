"""Throughput of the environments beside their peers, scaling, memory, import time and PPO training speed.

Every comparison is a ratio of two measurements taken by the same code in the same run, on this machine as
it is (its load average is printed with the results: other work on the machine slows both sides).

* single env: ``gymnasium.make`` of the default env and of ``Pendulum-v1``, random actions, steps/s;
* native vector env (``vectorization_mode="vector_entry_point"``) against ``SyncVectorEnv`` of the single
  env, env-steps/s at 1, 64, 1024 and 16384 envs (SyncVectorEnv up to 1024);
* scaling: vector env-steps/s against the number of envs (1 ... 16384) and against the gridded field's
  node count, as a table and a PNG plot;
* memory: tracemalloc over a million env-steps (vector env) and 200,000 single-env steps;
* ``import auv_current_env`` time in a fresh interpreter (warm cache);
* PPO (stable-baselines3) training time on the native env (:class:`auv_current_env.wrappers.sb3.SB3VecEnv`) against
  ``DummyVecEnv`` of single envs, same hyperparameters and steps.

Usage::

    python benchmarks/throughput.py [--quick]
"""

from __future__ import annotations

import gc
import os
import statistics
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import gymnasium as gym
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import auv_current_env  # noqa: E402,F401

DEFAULT_ID = "auv_current_env/R2D4-VortexPair3-v0"


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.1f} (1 min), {five:.1f} (5 min) on {os.cpu_count()} cores"


def single_env_rate(env_id: str, seconds: float) -> float:
    env = gym.make(env_id)
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(1000)]
    for a in actions[:50]:  # warm-up (first step runs the passive checker; compiled kernels load)
        *_, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for a in actions:
            *_, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
        steps += len(actions)
    return steps / (time.perf_counter() - t0)


def vector_rate(env_id: str, num_envs: int, mode: str, seconds: float, **kwargs) -> float:
    envs = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode=mode, **kwargs)
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = [rng.uniform(-1, 1, (num_envs, 1)).astype(np.float32) for _ in range(8)]
    envs.step(actions[0])
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds or steps == 0:
        for a in actions:
            envs.step(a)
        steps += len(actions)
    rate = steps * num_envs / (time.perf_counter() - t0)
    envs.close()
    return rate


def interleaved(measure_a, measure_b, rounds: int = 3) -> tuple[float, float]:
    """Medians of ``rounds`` alternating measurements, so a change of machine load hits both sides."""
    a, b = [], []
    for _ in range(rounds):
        a.append(measure_a())
        b.append(measure_b())
    return statistics.median(a), statistics.median(b)


def single_vs_pendulum(seconds: float) -> dict:
    ours, pendulum = interleaved(lambda: single_env_rate(DEFAULT_ID, seconds),
                                 lambda: single_env_rate("Pendulum-v1", seconds))
    return {"ours": ours, "pendulum": pendulum}


def vector_vs_sync(counts, seconds: float, sync_up_to: int = 1024, rounds: int = 5) -> list[dict]:
    """Medians of ``rounds`` interleaved measurements (native, native parallel, sync) per count: the parallel
    kernel's rate moves from one second to the next with the machine's other work (``docs/benchmarks.md``)."""
    from auv_current_env.compiled.control import PARALLEL_THRESHOLD

    rows = []
    for n in counts:
        samples = {"native": [], "native_parallel": [], "sync": []}
        for _ in range(rounds):
            samples["native"].append(vector_rate(DEFAULT_ID, n, "vector_entry_point", seconds))
            if n >= PARALLEL_THRESHOLD:
                samples["native_parallel"].append(vector_rate(DEFAULT_ID, n, "vector_entry_point", seconds,
                                                              parallel=True))
            if n <= sync_up_to:
                samples["sync"].append(vector_rate(DEFAULT_ID, n, "sync", seconds))
        row = {"num_envs": n}
        for key, values in samples.items():
            row[key] = statistics.median(values) if values else float("nan")
        if row["native_parallel"] != row["native_parallel"]:
            row["native_parallel"] = row["native"]  # below the threshold parallel=True runs the serial kernel
        rows.append(row)
    return rows


def scaling(counts, seconds: float) -> list[dict]:
    """env-steps/s on one core (the default) and, from the parallel kernel's threshold up, on all cores."""
    from auv_current_env.compiled.control import PARALLEL_THRESHOLD

    rows = []
    for n in counts:
        rate = vector_rate(DEFAULT_ID, n, "vector_entry_point", seconds)
        parallel = (vector_rate(DEFAULT_ID, n, "vector_entry_point", seconds, parallel=True)
                    if n >= PARALLEL_THRESHOLD else float("nan"))
        rows.append({"num_envs": n, "rate": rate, "us_per_env_step": 1e6 / rate, "rate_parallel": parallel})
    return rows


def gridded_scaling(resolutions, seconds: float, num_envs: int = 1024) -> list[dict]:
    from auv_current_env.scenarios import make_scenario

    rows = []
    for res in resolutions:
        field = make_scenario("arbitrary", resolution=res).field
        rate = vector_rate("auv_current_env/R2D4-Arbitrary-v0", num_envs, "vector_entry_point", seconds,
                           scenario_options={"resolution": res})
        rows.append({"resolution": res, "nodes": field.x.size * field.y.size, "rate": rate})
    return rows


def plot(scale_rows, grid_rows, path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    n = [r["num_envs"] for r in scale_rows]
    ax1.loglog(n, [r["rate"] for r in scale_rows], "o-", label="one core (default)")
    par = [(r["num_envs"], r["rate_parallel"]) for r in scale_rows if r["rate_parallel"] == r["rate_parallel"]]
    if par:
        ax1.loglog([p[0] for p in par], [p[1] for p in par], "^--", label=f"parallel=True ({os.cpu_count()} cores)")
    ax1.legend()
    ax1.set_xlabel("number of envs")
    ax1.set_ylabel("throughput (env-steps/s)")
    ax1.set_title("Throughput vs number of envs (vortex-pair-3)")
    ax1.grid(True, which="both", alpha=0.3)
    nodes = [r["nodes"] for r in grid_rows]
    ax2.semilogx(nodes, [r["rate"] for r in grid_rows], "s-", color="C1")
    ax2.set_xlabel("gridded field nodes (nx * ny)")
    ax2.set_ylabel("throughput (env-steps/s, 1,024 envs)")
    ax2.set_title("Throughput vs gridded field size (arbitrary)")
    ax2.grid(True, which="both", alpha=0.3)
    ax2.set_ylim(0, 1.15 * max(r["rate"] for r in grid_rows))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def _traced_run(setup, steps: int, checkpoints: int = 4) -> dict:
    """Traced memory (KiB above the start) at ``checkpoints`` even points of ``steps`` calls of ``step``.

    ``setup()`` builds and warms up the env and returns ``step(k)``; tracing starts before it, so objects that
    replace ones allocated earlier are counted on both sides (traced from mid-run, every new random field counted
    but not the untraced one it replaced, and memory seemed to grow by ~400 KiB over a million steps). Growth is
    the last checkpoint minus the first (after the warm-up), as in ``benchmarks/soak.py``.
    """
    gc.collect()
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    step = setup()
    marks = []
    for k in range(steps):
        step(k)
        if (k + 1) % max(1, steps // checkpoints) == 0:
            gc.collect()
            marks.append((tracemalloc.get_traced_memory()[0] - base) / 1024)
    peak = (tracemalloc.get_traced_memory()[1] - base) / 1024
    tracemalloc.stop()
    return {"marks_kib": marks, "growth_kib": marks[-1] - marks[0], "peak_kib": peak}


def memory(vector_steps: int = 977, num_envs: int = 1024, single_steps: int = 200_000) -> dict:
    """tracemalloc over a million env-steps of the vector env (fixed and random fields) and a single env.

    Traced memory is read at four even checkpoints: flat means no growth. With random eddies it moves by the
    size of the fields alive at the moment (each sub-env holds 3 to 8 eddies, redrawn at its resets).
    """
    out = {}
    rng = np.random.default_rng(0)
    actions = [rng.uniform(-1, 1, (num_envs, 1)).astype(np.float32) for _ in range(16)]
    envs = []
    for key, scenario in (("vector", "vortex-pair-3"), ("vector-random", "random-eddies")):
        def setup(scenario=scenario):
            venv = gym.make_vec(DEFAULT_ID, num_envs=num_envs, vectorization_mode="vector_entry_point",
                                scenario=scenario)
            envs.append(venv)
            venv.reset(seed=0)
            for k in range(20):
                venv.step(actions[k % 16])
            return lambda k: venv.step(actions[k % 16])

        out[key] = _traced_run(setup, vector_steps)
        out[key]["env_steps"] = vector_steps * num_envs
        envs.pop().close()

    def setup_single():
        env = gym.make(DEFAULT_ID)
        envs.append(env)
        env.reset(seed=0)
        action = np.zeros(1, np.float32)

        def single(k):
            action[0] = ((k * 7919) % 2001) / 1000.0 - 1.0
            *_, te, tr, _ = env.step(action)
            if te or tr:
                env.reset()

        for k in range(1000):
            single(k)
        return single

    out["single"] = _traced_run(setup_single, single_steps)
    out["single"]["env_steps"] = single_steps
    envs.pop().close()
    return out


def import_time(repeats: int = 5) -> float:
    code = "import time; t = time.perf_counter(); import auv_current_env; print(time.perf_counter() - t)"
    times = []
    for _ in range(repeats):
        result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                                cwd=str(ROOT))
        times.append(float(result.stdout.strip()))
    return min(times)


def ppo_ratio(num_envs: int = 32, n_steps: int = 64, iterations: int = 4) -> dict | None:
    try:
        import torch
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import DummyVecEnv
    except ImportError:
        return None
    from auv_current_env.wrappers.sb3 import SB3VecEnv

    torch.set_num_threads(1)
    total = num_envs * n_steps * iterations
    kwargs = {"n_steps": n_steps, "batch_size": num_envs * n_steps // 4, "n_epochs": 2, "seed": 0, "device": "cpu",
              "verbose": 0}

    def train(venv) -> float:
        model = PPO("MlpPolicy", venv, **kwargs)
        t0 = time.perf_counter()
        model.learn(total)
        return time.perf_counter() - t0

    native = train(SB3VecEnv.make(DEFAULT_ID, num_envs))
    dummy = train(DummyVecEnv([lambda: gym.make(DEFAULT_ID) for _ in range(num_envs)]))
    return {"num_envs": num_envs, "timesteps": total, "native_s": native, "dummy_s": dummy,
            "ratio": dummy / native}


def main() -> None:
    quick = "--quick" in sys.argv
    seconds = 0.5 if quick else 1.5
    print(load())
    print(single_vs_pendulum(seconds))
    for row in vector_vs_sync([1, 64, 1024, 16384], seconds):
        print(row)


if __name__ == "__main__":
    main()
