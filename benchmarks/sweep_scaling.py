"""Sweep scaling on a local Ray cluster: a 4-trial ``auv-sweep`` on one node against two, and its overheads.

Four runs back to back, each timed from its process's start to its end:

1. a standalone ``auv-train`` run (the same small PPO, seed 0, one torch thread as in a Ray trial);
2. the sweep on a one-node cluster (:class:`agents.ray_local.LocalCluster`: ``ray start`` on 127.0.0.1, one CPU);
3. the same sweep on a two-node cluster (head + one worker, one CPU each);
4. the standalone run again (with 1, it shows whether the machine's load changed during the sweeps).

The sweep is 4 trials, 2 seeds x 2 learning rates (``--seeds 0 1 --grid learning_rate=3e-4,1e-3``), of a small
PPO on vortex-pair-3 (``n_steps`` 64, one epoch, a 16-unit network), ``--steps`` env steps each, evaluated every
``--eval-freq`` steps on one episode. Derived, from ``summary.json`` of each sweep (Tune's ``time_total_s`` and
``auv-train``'s ``wall_time_s`` of each trial's final evaluation):

* **speed-up**: the one-node sweep's wall time over the two-node sweep's;
* **per-trial overhead**: a trial's time in Tune minus its training loop (a process starting, importing torch
  and stable-baselines3, building the env and its reference; the reports copying the run folder to storage);
* **per-sweep overhead**: the one-node sweep's wall time minus the sum of its trials' times (one trial at a time
  there): starting the driver, importing Ray Tune, connecting, Tune's bookkeeping, the summary;
* **trials running at once**: the sum of a sweep's trial times over its wall time less the per-sweep overhead
  (1 on one node by construction; 2 at most on two one-CPU nodes);
* **speed-up bound**: what two nodes could give with that per-sweep overhead and no other loss,
  ``(F + S) / (F + S / 2)``, ``F`` the per-sweep overhead and ``S`` the one-node sum of trial times.

The machine's load average is printed before and after (and recorded before each run): these are wall times, and
a shared machine's other work slows the two-node sweep most, since its second trial needs the second core.

Usage::

    python benchmarks/sweep_scaling.py                               # 4 trials of 32,768 steps: ~5 min, 2 idle cores
    python benchmarks/sweep_scaling.py --write docs/distributed.md   # also replace the block there
    python benchmarks/sweep_scaling.py --steps 1024 --eval-freq 512  # a smoke run (~2 min)

``--write`` replaces the text between the two marker lines (:data:`BEGIN`, :data:`END`) in the file, atomically;
a file without them is refused. Timings are reported, never asserted by the tests.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime as _dt
import importlib.metadata
import json
import os
import platform
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ENV_ID = "auv_current_env/R2D4-VortexPair3-v0"
SEEDS = ("0", "1")
LEARNING_RATES = "learning_rate=3e-4,1e-3"
# The small PPO of the sweep (the tests' tiny PPO, whose budget -n overrides): 64-step rollouts, one epoch, a
# 16-unit network, so that a trial's cost is mostly the env and the pipeline, not gradient steps.
BEGIN = "<!-- benchmarks/sweep_scaling.py: begin (generated; re-run the script to replace) -->"
END = "<!-- benchmarks/sweep_scaling.py: end -->"


class BenchmarkError(RuntimeError):
    """A run of the benchmark failed (the message carries the end of its output)."""


def _executable(name: str) -> str:
    return str(Path(sys.executable).with_name(name))


def _run(cmd: list[str], env: dict[str, str], cwd: Path, timeout: float) -> tuple[float, str]:
    """Run ``cmd`` in a session of its own; ``(wall seconds, output)``. Its whole process group is killed on a
    timeout or an interrupt, and a non-zero exit is a :class:`BenchmarkError`."""
    log = cwd / f"run-{time.monotonic_ns()}.log"
    with open(log, "w") as fh:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, env=env, cwd=cwd, start_new_session=True)
        try:
            status = proc.wait(timeout=timeout)
        except BaseException:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)
            raise
        wall = time.perf_counter() - t0
    output = log.read_text(errors="replace")
    if status != 0:
        raise BenchmarkError(f"{' '.join(cmd[:3])} ... exited with {status}:\n{output[-4000:]}")
    return wall, output


def standalone(workdir: Path, steps: int, eval_freq: int, timeout: float) -> dict:
    """One ``auv-train`` run of the sweep's PPO (seed 0): the process's wall time and its training loop's."""
    run = workdir / f"solo-{time.monotonic_ns()}"
    cmd = [_executable("auv-train"), "--algo", "ppo", "--env", ENV_ID, "--hyperparams", str(workdir / "ppo.yml"),
           "--seed", "0", "--out", str(run), "-n", str(steps), "--eval-freq", str(eval_freq), "--eval-episodes",
           "1", "--no-progress"]
    env = {**os.environ, "MPLBACKEND": "Agg", "OMP_NUM_THREADS": "1"}   # one torch thread, as in a Ray trial
    wall, _ = _run(cmd, env, workdir, timeout)
    config = json.loads((run / "config.json").read_text())
    return {"process_wall_s": wall, "train_wall_s": float(config["wall_time_s"])}


def sweep(workdir: Path, nodes: int, steps: int, eval_freq: int, timeout: float) -> dict:
    """The 4-trial sweep on a fresh local cluster of ``nodes`` one-CPU nodes, stopped afterwards.

    Returns the driver's wall time and, per trial, Tune's ``time_total_s``, the training loop's ``wall_time_s``,
    the steps trained and the node of its last evaluation."""
    from agents.ray_local import LocalCluster

    with LocalCluster() as cluster:
        for _ in range(nodes - 1):
            cluster.add_worker()
        name = f"nodes{nodes}-{time.monotonic_ns()}"
        cmd = [_executable("auv-sweep"), "--algo", "ppo", "--env", ENV_ID, "--hyperparams", str(workdir / "ppo.yml"),
               "--seeds", *SEEDS, "--grid", LEARNING_RATES, "-n", str(steps), "--eval-freq", str(eval_freq),
               "--eval-episodes", "1", "--address", cluster.address, "--storage", str(workdir / "store"),
               "--name", name]
        wall, _ = _run(cmd, cluster.env, workdir, timeout)
    summary = json.loads((workdir / "store" / name / "summary.json").read_text())
    trials = []
    for trial in summary["trials"]:
        final = trial["final"]
        if final is None:
            raise BenchmarkError(f"a trial of the {nodes}-node sweep has no result: {trial.get('path')}")
        trials.append({"time_total_s": float(final["time_total_s"]), "train_wall_s": float(final["wall_time_s"]),
                       "timesteps": int(final["timesteps"]), "node_id": trial["evaluations"][-1]["node_id"]})
    return {"nodes": nodes, "wall_s": wall, "trials": trials}


def derive(measured: dict) -> dict:
    """The derived numbers (module docstring) from ``measured`` = ``{"one_node": sweep, "two_nodes": sweep}``."""
    one, two = measured["one_node"], measured["two_nodes"]
    work_one = sum(t["time_total_s"] for t in one["trials"])
    per_sweep = one["wall_s"] - work_one
    out = {"speedup": one["wall_s"] / two["wall_s"], "per_sweep_s": per_sweep,
           "speedup_bound": (per_sweep + work_one) / (per_sweep + work_one / 2)}
    for key, run in (("one_node", one), ("two_nodes", two)):
        times = [t["time_total_s"] for t in run["trials"]]
        busy = run["wall_s"] - per_sweep
        per_node: dict[str, int] = {}
        for t in run["trials"]:
            per_node[t["node_id"]] = per_node.get(t["node_id"], 0) + 1
        out[key] = {
            "trial_mean_s": statistics.fmean(times), "trial_min_s": min(times), "trial_max_s": max(times),
            "train_mean_s": statistics.fmean(t["train_wall_s"] for t in run["trials"]),
            "per_trial_s": statistics.fmean(t["time_total_s"] - t["train_wall_s"] for t in run["trials"]),
            "at_once": sum(times) / busy if busy > 0 else float("nan"),
            "trials_per_node": sorted(per_node.values(), reverse=True),
        }
    return out


def _load(values) -> str:
    return ", ".join(f"{v:.2f}" for v in values)


def markdown(measured: dict, derived: dict, steps: int, eval_freq: int) -> str:
    """The block written to the docs: the table and the conditions it was measured under."""
    one, two = derived["one_node"], derived["two_nodes"]

    def trial(d: dict) -> str:
        return f"{d['trial_mean_s']:.1f} s ({d['trial_min_s']:.1f}–{d['trial_max_s']:.1f})"

    rows = [
        ("sweep wall time (driver start to summary written)", f"{measured['one_node']['wall_s']:.0f} s",
         f"{measured['two_nodes']['wall_s']:.0f} s"),
        ("speed-up", "1", f"**{derived['speedup']:.2f}×**"),
        ("trial time in Tune, mean (min–max)", trial(one), trial(two)),
        ("of which `auv-train`'s training loop, mean", f"{one['train_mean_s']:.1f} s", f"{two['train_mean_s']:.1f} s"),
        ("per-trial overhead (trial time − training loop), mean", f"{one['per_trial_s']:.1f} s",
         f"{two['per_trial_s']:.1f} s"),
        ("trials running at once, on average", f"{one['at_once']:.2f}", f"**{two['at_once']:.2f}**"),
        ("trials per node", " + ".join(map(str, one["trials_per_node"])),
         " + ".join(map(str, two["trials_per_node"]))),
        ("per-sweep overhead (one node: wall time − sum of trial times)", f"{derived['per_sweep_s']:.1f} s",
         "(the one-node value, used for both)"),
        ("speed-up bound from the per-sweep overhead alone", "–", f"{derived['speedup_bound']:.2f}×"),
    ]
    table = "| | one node | two nodes |\n|---|---|---|\n" + "".join(f"| {a} | {b} | {c} |\n" for a, b, c in rows)
    before, after = measured["standalone"], measured["standalone_again"]
    loads = measured["load"]
    notes = [
        f"4 trials (seeds 0, 1 × learning rates 3e-4, 1e-3) of {steps:,} steps, evaluated every {eval_freq:,} "
        f"steps on one episode; nodes are `ray start` processes on 127.0.0.1 with one CPU each.",
        f"Standalone `auv-train` (seed 0, one torch thread), before the sweeps: {before['process_wall_s']:.1f} s, "
        f"of which training loop {before['train_wall_s']:.1f} s; after them: {after['process_wall_s']:.1f} s, "
        f"training loop {after['train_wall_s']:.1f} s.",
        f"Load average (1, 5, 15 min) before: {_load(loads['before'])}; before the one-node sweep: "
        f"{_load(loads['one_node'])}; before the two-node sweep: {_load(loads['two_nodes'])}; after: "
        f"{_load(loads['after'])}; {os.cpu_count()} CPUs.",
        f"{platform.platform()}, Python {platform.python_version()}, ray {measured['versions']['ray']}, "
        f"{_dt.date.today().isoformat()}; the benchmark took {measured['total_s']:.0f} s.",
        f"Reproduce: `python benchmarks/sweep_scaling.py --steps {steps} --eval-freq {eval_freq} --write "
        "docs/distributed.md`.",
    ]
    return table + "\n" + "".join(textwrap.fill(n, 120, initial_indent="- ", subsequent_indent="  ",
                                                break_on_hyphens=False, break_long_words=False) + "\n"
                                  for n in notes)


def replace_block(text: str, block: str) -> str:
    """``text`` with the lines between the :data:`BEGIN` and :data:`END` marker lines replaced by ``block``."""
    lines = text.splitlines(keepends=True)
    starts = [i for i, line in enumerate(lines) if line.strip() == BEGIN]
    ends = [i for i, line in enumerate(lines) if line.strip() == END]
    if len(starts) != 1 or len(ends) != 1 or ends[0] < starts[0]:
        raise ValueError(f"the file must hold the line {BEGIN!r} once, and after it the line {END!r} once; found "
                         f"{len(starts)} begin and {len(ends)} end markers")
    return "".join(lines[:starts[0] + 1]) + block + "".join(lines[ends[0]:])


def _positive_int(text: str) -> int:
    try:
        value = int(text.replace(",", "").replace("_", ""))
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="sweep_scaling.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=_positive_int, default=32_768, help="env steps a trial (default 32,768)")
    p.add_argument("--eval-freq", type=_positive_int, default=8_192,
                   help="env steps between evaluations, at most --steps (default 8,192)")
    p.add_argument("--timeout", type=float, default=1800.0, help="seconds allowed for each of the four runs")
    p.add_argument("--write", type=Path, help="replace the marked block of this Markdown file with the result")
    p.add_argument("--json", type=Path, help="also write the measurements and derived numbers to this file")
    p.add_argument("--workdir", type=Path,
                   help="keep the runs and sweeps in this folder (default: a temporary one, removed at the end)")
    return p


def main(argv: list[str] | None = None) -> int:
    p = build_parser()
    args = p.parse_args(argv)
    if args.eval_freq > args.steps:
        p.error(f"--eval-freq must be at most --steps ({args.steps}), got {args.eval_freq}")
    if not args.timeout > 0:
        p.error(f"--timeout must be a positive number of seconds, got {args.timeout}")
    if args.write is not None:
        replace_block(args.write.read_text(encoding="utf-8"), "")   # refuse a file without markers before running
    started = time.perf_counter()
    workdir = Path(tempfile.mkdtemp(prefix="sweep-scaling-")) if args.workdir is None else args.workdir
    workdir.mkdir(parents=True, exist_ok=True)
    workdir = workdir.resolve()
    from agents.ray_local import TINY_PPO

    (workdir / "ppo.yml").write_text(TINY_PPO, encoding="utf-8")
    measured: dict = {"steps": args.steps, "eval_freq": args.eval_freq,
                      "versions": {"ray": importlib.metadata.version("ray")}, "load": {"before": os.getloadavg()}}
    print(f"load average before: {_load(measured['load']['before'])}", file=sys.stderr, flush=True)
    try:
        measured["standalone"] = standalone(workdir, args.steps, args.eval_freq, args.timeout)
        measured["load"]["one_node"] = os.getloadavg()
        measured["one_node"] = sweep(workdir, 1, args.steps, args.eval_freq, args.timeout)
        measured["load"]["two_nodes"] = os.getloadavg()
        measured["two_nodes"] = sweep(workdir, 2, args.steps, args.eval_freq, args.timeout)
        measured["standalone_again"] = standalone(workdir, args.steps, args.eval_freq, args.timeout)
    except BenchmarkError as exc:
        print(f"sweep_scaling.py: {exc}", file=sys.stderr)
        return 1
    finally:
        if args.workdir is None:
            shutil.rmtree(workdir, ignore_errors=True)
    measured["load"]["after"] = os.getloadavg()
    measured["total_s"] = time.perf_counter() - started
    derived = derive(measured)
    text = markdown(measured, derived, args.steps, args.eval_freq)
    print(text)
    print(f"load average after: {_load(measured['load']['after'])}", file=sys.stderr)
    from auv_current_env.io import atomic_write_text

    if args.json is not None:
        atomic_write_text(args.json, json.dumps({"measured": measured, "derived": derived}, indent=1) + "\n")
    if args.write is not None:
        atomic_write_text(args.write, replace_block(args.write.read_text(encoding="utf-8"), text))
        print(f"wrote {args.write}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
