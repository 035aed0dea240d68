"""Soak test (issue 8): a million steps and ten thousand resets with bounded memory and no drift in step cost.

Not run in CI (minutes, and timings are never asserted); ``tests/reliability/test_env_robustness.py`` runs a tiny
version so the script cannot rot. Three phases:

* **steps**: one env (``gymnasium.make``, compiled control step), ``--steps`` steps of random actions on
  ``vortex-pair-3`` with start jitter, resetting whenever an episode ends;
* **resets**: ``--resets`` resets of ``random-eddies`` (a new random field, start and goal each time, handed to
  the compiled engine), a few steps each;
* **vector**: the native vector env, ``--vector-envs`` sub-envs of ``random-eddies`` (sub-envs redraw their field
  at every autoreset), ``--vector-steps`` batch steps.

Memory: Python allocations traced with ``tracemalloc`` (from before the phase builds its env; readings from
after a warm-up, so compilation and first allocations are not counted as growth) and the process's resident
set size (RSS, which also sees numba and numpy buffers), read at
``--checkpoints`` even points; "bounded" means the traced memory after the first quarter grows by less than
``--memory-tolerance`` KiB. Cost: wall time per chunk between checkpoints (tracemalloc on, which slows Python
allocations about 2x; ``--no-tracemalloc`` for plain timings); "no drift" means the median cost of the last quarter
of the chunks is within ``--drift-tolerance`` of the first quarter's.

Usage::

    python benchmarks/soak.py                         # ~5-10 minutes on a loaded 2-core machine
    python benchmarks/soak.py --quick                 # 50,000 steps, 500 resets: a smoke run
    python benchmarks/soak.py --json soak.json        # also write the numbers

Exit status 0 when every phase is bounded and drift-free, 1 otherwise.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import json
import os
import resource
import statistics
import sys
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import gymnasium as gym  # noqa: E402

import auv_current_env  # noqa: E402, F401  (registers the env ids)

__all__ = ["soak", "main"]


def _rss_kib() -> float:
    """Current resident set size [KiB] (Linux /proc), else the peak from getrusage."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1024
    except (OSError, ValueError, IndexError):  # pragma: no cover - not Linux
        return float(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)


def _run(name: str, work: Callable[[int], int], total: int, checkpoints: int, trace: bool) -> dict:
    """Call ``work(n)`` (does ``n`` units, returns the units actually done) in ``checkpoints`` even chunks.

    The readings go into an array allocated before the first reading, so the measurement adds nothing to the
    traced memory it measures. Tracing (when on) was started by the phase before it built its env: tracemalloc
    sees only allocations made after it starts, so objects built before and replaced during the run (a
    sub-env's field, redrawn at its reset) would look like growth until the last of them is gone.
    """
    chunk = max(1, total // checkpoints)
    n_marks = -(-total // chunk)
    readings = np.full((n_marks, 4), np.nan)  # units done, seconds, traced bytes, RSS KiB
    gc.collect()
    if trace:
        tracemalloc.reset_peak()
    base_traced = tracemalloc.get_traced_memory()[0] if trace else 0
    base_rss = _rss_kib()
    done, i = 0, 0
    t_start = time.perf_counter()
    while done < total:
        n = min(chunk, total - done)
        t0 = time.perf_counter()
        done += work(n)
        readings[i, 1] = time.perf_counter() - t0
        readings[i, 0] = done
        gc.collect()
        if trace:
            readings[i, 2] = tracemalloc.get_traced_memory()[0] - base_traced
        readings[i, 3] = _rss_kib() - base_rss
        i += 1
    wall = time.perf_counter() - t_start
    peak = (tracemalloc.get_traced_memory()[1] - base_traced) / 1024 if trace else None
    units_per_chunk = np.diff(np.concatenate([[0.0], readings[:, 0]]))
    marks = [{"units": int(r[0]), "us_per_unit": 1e6 * r[1] / u,
              "traced_kib": float(r[2]) / 1024 if trace else None, "rss_kib": float(r[3])}
             for r, u in zip(readings, units_per_chunk, strict=True)]
    q = max(1, len(marks) // 4)
    cost_first = statistics.median(m["us_per_unit"] for m in marks[:q])
    cost_last = statistics.median(m["us_per_unit"] for m in marks[-q:])
    out = {"phase": name, "units": done, "wall_s": wall, "marks": marks, "peak_traced_kib": peak,
           "cost_first_us": cost_first, "cost_last_us": cost_last, "drift": cost_last / cost_first}
    if trace:
        out["traced_growth_kib"] = marks[-1]["traced_kib"] - marks[q - 1]["traced_kib"]
    out["rss_growth_kib"] = marks[-1]["rss_kib"] - marks[q - 1]["rss_kib"]
    return out


@contextlib.contextmanager
def _tracing(on: bool):
    """tracemalloc for one phase, from before its env is built to its end."""
    if on:
        gc.collect()
        tracemalloc.start()
    try:
        yield
    finally:
        if on:
            tracemalloc.stop()


def _steps_phase(steps: int, checkpoints: int, trace: bool, seed: int = 0) -> dict:
    env = gym.make("auv_current_env/R2D4-VortexPair3-v0", start_position_noise=20.0, start_heading_noise=0.3)
    rng = np.random.default_rng(seed)
    pool = rng.uniform(-1.0, 1.0, (4096, 1)).astype(np.float32)
    env.reset(seed=seed)
    reasons = ("goal", "left_domain", "time_limit", "land")
    counts = np.zeros(len(reasons) + 1, dtype=np.int64)  # the last slot counts episodes
    state = {"k": 0}

    def work(n: int) -> int:
        k = state["k"]
        for _ in range(n):
            _, reward, terminated, truncated, info = env.step(pool[k & 4095])
            k += 1
            if terminated or truncated:
                counts[reasons.index(info["reason"])] += 1
                counts[-1] += 1
                env.reset()
        state["k"] = k
        return n

    work(2000)  # warm-up: compilation, first allocations
    counts[:] = 0
    out = _run("steps", work, steps, checkpoints, trace)
    out.update(episodes=int(counts[-1]), reasons={r: int(c) for r, c in zip(reasons, counts, strict=False) if c})
    env.close()
    return out


def _resets_phase(resets: int, checkpoints: int, trace: bool, steps_per_episode: int = 5, seed: int = 1) -> dict:
    env = gym.make("auv_current_env/R2D4-RandomEddies-v0")
    action = np.zeros(1, np.float32)
    env.reset(seed=seed)
    counter = {"steps": 0}

    def work(n: int) -> int:
        for _ in range(n):
            env.reset()
            for _ in range(steps_per_episode):
                _, _, terminated, truncated, _ = env.step(action)
                counter["steps"] += 1
                if terminated or truncated:
                    break
        return n

    work(50)
    out = _run("resets", work, resets, checkpoints, trace)
    out["steps_between_resets"] = steps_per_episode
    env.close()
    return out


def _vector_phase(num_envs: int, steps: int, checkpoints: int, trace: bool, seed: int = 2) -> dict:
    venv = gym.make_vec("auv_current_env/R2D4-RandomEddies-v0", num_envs=num_envs,
                        vectorization_mode="vector_entry_point")
    rng = np.random.default_rng(seed)
    pool = [rng.uniform(-1.0, 1.0, (num_envs, 1)).astype(np.float32) for _ in range(16)]
    venv.reset(seed=seed)
    state = {"k": 0, "ended": 0}

    def work(n: int) -> int:
        k = state["k"]
        for _ in range(n):
            _, _, terminated, truncated, _ = venv.step(pool[k & 15])
            state["ended"] += int(np.count_nonzero(terminated | truncated))
            k += 1
        state["k"] = k
        return n

    # Warm up until every sub-env has ended an episode and drawn its own new field (steady state).
    ended = np.zeros(num_envs, dtype=bool)
    warm = 0
    while not ended.all() and warm < 50_000:
        _, _, terminated, truncated, _ = venv.step(pool[warm & 15])
        ended |= terminated | truncated
        warm += 1
    venv.step(pool[0])  # the autoreset of the last sub-envs to end
    state["ended"], state["k"] = 0, warm + 1
    out = _run("vector", work, steps, checkpoints, trace)
    out.update(num_envs=num_envs, env_steps=steps * num_envs, episodes=state["ended"], warm_up_steps=warm + 1)
    venv.close()
    return out


def soak(steps: int = 1_000_000, resets: int = 10_000, vector_envs: int = 256, vector_steps: int = 4000,
         checkpoints: int = 20, trace: bool = True) -> list[dict]:
    """Run the phases (a phase with a count of 0 is skipped); returns one result dict per phase."""
    results = []
    if steps:
        with _tracing(trace):
            results.append(_steps_phase(steps, checkpoints, trace))
    if resets:
        with _tracing(trace):
            results.append(_resets_phase(resets, checkpoints, trace))
    if vector_steps and vector_envs:
        with _tracing(trace):
            results.append(_vector_phase(vector_envs, vector_steps, checkpoints, trace))
    return results


def _verdicts(results: list[dict], memory_tolerance: float, drift_tolerance: float) -> list[tuple[str, bool, str]]:
    out = []
    for r in results:
        if r.get("traced_growth_kib") is not None:
            g = r["traced_growth_kib"]
            out.append((f"{r['phase']}: traced memory bounded", bool(g < memory_tolerance),
                        f"{g:+.1f} KiB after the first quarter (tolerance {memory_tolerance:g} KiB)"))
        out.append((f"{r['phase']}: no drift in cost", bool(r["drift"] < drift_tolerance),
                    f"last/first quarter median {r['drift']:.3f} (tolerance {drift_tolerance:g})"))
    return out


def report(results: list[dict], verdicts) -> str:
    lines = [f"load average {os.getloadavg()[0]:.1f} (1 min) on {os.cpu_count()} cores", "",
             "| phase | units | wall | cost first -> last quarter (median) | drift | traced memory at 1/4, 1/2, "
             "3/4, end (KiB) | growth after 1/4 | peak traced | RSS growth after 1/4 |",
             "|---|---:|---:|---|---:|---|---:|---:|---:|"]
    unit = {"steps": "step", "resets": "reset", "vector": "batch step"}
    for r in results:
        m = r["marks"]
        idx = [max(0, len(m) * k // 4 - 1) for k in (1, 2, 3, 4)]
        traced = ", ".join(f"{m[i]['traced_kib']:.1f}" for i in idx) if m[0]["traced_kib"] is not None else "n/a"
        growth = f"{r['traced_growth_kib']:+.1f} KiB" if r.get("traced_growth_kib") is not None else "n/a"
        peak = f"{r['peak_traced_kib']:.0f} KiB" if r["peak_traced_kib"] is not None else "n/a"
        if r["phase"] == "steps":
            what = f"{r['units']:,} steps ({r['episodes']:,} episodes)"
        elif r["phase"] == "resets":
            what = f"{r['units']:,} resets"
        else:
            what = f"{r['units']:,} x {r['num_envs']} envs = {r['env_steps']:,} env-steps ({r['episodes']:,} episodes)"
        lines.append(f"| {r['phase']} | {what} | {r['wall_s']:.0f} s | {r['cost_first_us']:.1f} -> "
                     f"{r['cost_last_us']:.1f} µs/{unit[r['phase']]} | {r['drift']:.3f} | {traced} | {growth} | "
                     f"{peak} | {r['rss_growth_kib']:+.0f} KiB |")
    lines.append("")
    lines += [f"- {'PASS' if ok else 'FAIL'} {claim}: {detail}" for claim, ok, detail in verdicts]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="soak.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=1_000_000, help="single-env steps (default: %(default)s)")
    p.add_argument("--resets", type=int, default=10_000, help="random-eddies resets (default: %(default)s)")
    p.add_argument("--vector-envs", type=int, default=256, help="vector env size (default: %(default)s)")
    p.add_argument("--vector-steps", type=int, default=4000, help="vector batch steps (default: %(default)s)")
    p.add_argument("--checkpoints", type=int, default=20, help="memory/cost readings per phase (default: 20)")
    p.add_argument("--no-tracemalloc", action="store_true", help="plain timings, RSS only")
    p.add_argument("--memory-tolerance", type=float, default=256.0, help="KiB (default: %(default)s)")
    p.add_argument("--drift-tolerance", type=float, default=1.25, help="cost ratio (default: %(default)s)")
    p.add_argument("--quick", action="store_true", help="50,000 steps, 500 resets, 500 vector steps")
    p.add_argument("--json", help="also write the results to this JSON file")
    args = p.parse_args(argv)
    for name in ("steps", "resets", "vector_envs", "vector_steps"):
        if getattr(args, name) < 0:
            p.error(f"--{name.replace('_', '-')} must be >= 0, got {getattr(args, name)}")
    if args.checkpoints < 4:
        p.error(f"--checkpoints must be >= 4, got {args.checkpoints}")
    if args.quick:
        args.steps, args.resets, args.vector_steps = 50_000, 500, 500
    results = soak(args.steps, args.resets, args.vector_envs, args.vector_steps, args.checkpoints,
                   trace=not args.no_tracemalloc)
    verdicts = _verdicts(results, args.memory_tolerance, args.drift_tolerance)
    print(report(results, verdicts))
    if args.json:
        from auv_current_env.io import atomic_write_text

        atomic_write_text(args.json, json.dumps({"results": results, "verdicts": verdicts}, indent=1) + "\n")
    return 0 if all(ok for _, ok, _ in verdicts) else 1


if __name__ == "__main__":
    sys.exit(main())
