"""Steps/s of two checkouts of the project, measured interleaved in one run: an A/B test of a speed change.

Each checkout runs in its own worker process (``PYTHONPATH`` at the checkout, so its own code and numba cache),
started once; the parent asks the workers in turn for one measurement of each case, several rounds, and prints
the median steps/s of both and their ratio (new / old). Interleaving makes a change of the machine's load hit
both sides alike, so the ratio holds on a shared machine where the absolute rates do not. The clock is the
worker's CPU time (``time.process_time``) unless ``--wall``: on a busy machine the wall clock also counts the
time the worker waits for a core, which moves from one second to the next.

Cases: the single env through ``gymnasium.make`` with random actions (``single``), ``SyncVectorEnv`` of 64
single envs (``sync64``) and the native vector env at 64 and 1024 envs (``native64``, ``native1024``).

Usage::

    python benchmarks/single_step_ab.py --old /work/golden-base [--new .] [--rounds 5] [--seconds 2]
        [--cases single,sync64,native64,native1024] [--wall]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ENV_ID = "auv_current_env/R2D4-VortexPair3-v0"
CASES = ("single", "sync64", "native64", "native1024")
clock = time.process_time


def _single_rate(seconds: float) -> float:
    import gymnasium as gym

    env = gym.make(ENV_ID)
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(1000)]
    for a in actions[:50]:  # warm-up: the passive checker's first step, the kernels' first calls
        *_, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    steps, t0 = 0, clock()
    while clock() - t0 < seconds:
        for a in actions:
            *_, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
        steps += len(actions)
    return steps / (clock() - t0)


def _vector_rate(num_envs: int, mode: str, seconds: float) -> float:
    import gymnasium as gym
    import numpy as np

    envs = gym.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode=mode)
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = [rng.uniform(-1, 1, (num_envs, 1)).astype(np.float32) for _ in range(8)]
    envs.step(actions[0])
    steps, t0 = 0, clock()
    while clock() - t0 < seconds or steps == 0:
        for a in actions:
            envs.step(a)
        steps += len(actions)
    rate = steps * num_envs / (clock() - t0)
    envs.close()
    return rate


def measure(case: str, seconds: float) -> float:
    """Steps/s (env-steps/s for the vector cases) of one case, in this process's checkout."""
    if case == "single":
        return _single_rate(seconds)
    if case == "sync64":
        return _vector_rate(64, "sync", seconds)
    if case.startswith("native"):
        return _vector_rate(int(case[len("native"):]), "vector_entry_point", seconds)
    raise ValueError(f"unknown case {case!r} (allowed: {', '.join(CASES)})")


def worker(wall: bool) -> None:
    """Answer ``case seconds`` lines on stdin with one JSON rate a line."""
    global clock
    clock = time.perf_counter if wall else time.process_time
    import auv_current_env  # noqa: F401  (registers the env ids)

    print(json.dumps({"ready": auv_current_env.__file__}), flush=True)
    for line in sys.stdin:
        case, seconds = line.split()
        print(json.dumps({"rate": measure(case, float(seconds))}), flush=True)


class Worker:
    """A worker process running the checkout at ``path``."""

    def __init__(self, path: Path, wall: bool):
        env = {**os.environ, "PYTHONPATH": str(path)}
        command = [sys.executable, __file__, "--worker"] + (["--wall"] if wall else [])
        self.proc = subprocess.Popen(command, cwd=path, env=env, text=True,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        self.origin = json.loads(self.proc.stdout.readline())["ready"]

    def measure(self, case: str, seconds: float) -> float:
        self.proc.stdin.write(f"{case} {seconds}\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())["rate"]

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--old", type=Path, help="the checkout to compare against (e.g. a frozen older commit)")
    parser.add_argument("--new", type=Path, default=ROOT, help="the checkout under test (default: this one)")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--cases", default=",".join(CASES))
    parser.add_argument("--wall", action="store_true", help="time by the wall clock, not the workers' CPU time")
    args = parser.parse_args()
    if args.worker:
        worker(args.wall)
        return
    if args.old is None:
        parser.error("--old is required")
    cases = [c for c in args.cases.split(",") if c]
    for c in cases:
        if c not in CASES:
            parser.error(f"unknown case {c!r} (allowed: {', '.join(CASES)})")
    old, new = Worker(args.old.resolve(), args.wall), Worker(args.new.resolve(), args.wall)
    print(f"old: {old.origin}\nnew: {new.origin}\nload average {os.getloadavg()[0]:.1f}, {args.rounds} rounds "
          f"of {args.seconds:g} s, interleaved, {'wall' if args.wall else 'CPU'} time\n")
    print("| case | old steps/s | new steps/s | new / old |\n|---|---:|---:|---:|")
    try:
        for case in cases:
            a, b = [], []
            for _ in range(args.rounds):
                a.append(old.measure(case, args.seconds))
                b.append(new.measure(case, args.seconds))
            ma, mb = statistics.median(a), statistics.median(b)
            ratios = sorted(y / x for x, y in zip(a, b, strict=True))
            print(f"| {case} | {ma:,.0f} | {mb:,.0f} | {mb / ma:.2f} (rounds {ratios[0]:.2f} .. {ratios[-1]:.2f}) |",
                  flush=True)
    finally:
        old.close()
        new.close()


if __name__ == "__main__":
    main()
