"""Learning per env-step of the fast training settings against today's: PPO learning curves over several seeds.

Usage::

    python benchmarks/learning_per_step.py --run today --seeds 0 1 2 --steps 600000
    python benchmarks/learning_per_step.py --run rk3-64-big-batch-2-threads --seeds 0 1 2 --steps 600000
    python benchmarks/learning_per_step.py --report            # the table and docs/figures/learning_per_step.png

Each run trains PPO on random-eddies with the shipped file's observation, action, network and learning rule and
the setting's speed knobs (``benchmarks/training_throughput.py``'s ``SETTINGS``: envs, rollout length, minibatch,
integrator, kernel, torch threads) and evaluates it every ``--eval-freq`` env-steps on the pipeline's 50
validation fields (seeds 1,000,000 ... 1,000,049, against their minimum-time references, on the reference physics
``integrator="rk4"``, in one batch). Each finished (setting, seed) is written at once, atomically, to
``benchmarks/results/learning_per_step/<setting>-s<seed>.json``; a run that exists is skipped, so an interrupted
sweep resumes where it stopped. ``--report`` compares the settings step for step: the mean over seeds of the
validation success rate and of the mean t / t*, with the range over seeds.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

RESULTS = ROOT / "benchmarks" / "results" / "learning_per_step"
FIGURE = ROOT / "docs" / "figures" / "learning_per_step.png"
EVAL_SEEDS = range(1_000_000, 1_000_050)


def train(setting_name: str, seed: int, steps: int, eval_freq: int) -> dict:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize
    from training_throughput import ENV_KWARGS, PPO_TODAY, SETTINGS

    from agents.callbacks import ReferenceEvalCallback
    from auv_current_env.vector import AUVCurrentVectorEnv
    from auv_current_env.wrappers.sb3 import SB3VecEnv

    setting = SETTINGS[setting_name]
    torch.set_num_threads(setting["threads"])
    options = {k: v for k, v in ENV_KWARGS.items() if k != "scenario"}
    venv = VecNormalize(VecMonitor(SB3VecEnv(AUVCurrentVectorEnv(
        num_envs=setting["n_envs"], scenario="random-eddies", parallel=setting["parallel"],
        **options, **setting.get("env", {})))), norm_obs=True, norm_reward=False)
    venv.seed(seed)
    hp = {**PPO_TODAY, **setting["ppo"]}
    model = PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0,
                policy_kwargs={"net_arch": {"pi": [128, 128], "vf": [128, 128]}, "activation_fn": torch.nn.Tanh,
                               "log_std_init": -1.5}, **hp)
    callback = ReferenceEvalCallback(
        lambda: None, EVAL_SEEDS, eval_freq, None, normalizer=venv, verbose=1,
        make_vector_env=lambda n: AUVCurrentVectorEnv(num_envs=n, scenario="random-eddies", **options))
    t0 = time.perf_counter()
    model.learn(steps, callback=callback, progress_bar=False)
    wall = time.perf_counter() - t0
    callback.close()
    venv.close()
    return {"setting": setting_name, "seed": seed, "steps": steps, "eval_freq": eval_freq, "wall_s": wall,
            "hyperparameters": hp, "knobs": {k: v for k, v in setting.items() if k != "ppo"},
            "evaluations": [{k: r[k] for k in ("timesteps", "success_rate", "mean_t_ratio", "worst_t_ratio")}
                            for r in callback.history]}


def _load() -> dict[str, list[dict]]:
    runs: dict[str, list[dict]] = {}
    for path in sorted(RESULTS.glob("*.json")):
        run = json.loads(path.read_text())
        runs.setdefault(run["setting"], []).append(run)
    return runs


def report(figure: Path = FIGURE) -> int:
    """Print the comparison of the runs in :data:`RESULTS` and draw it into ``figure``; 1 without runs."""
    runs = _load()
    if not runs:
        print(f"no runs in {RESULTS}; train some first (--run SETTING --seeds ...)")
        return 1
    print("| setting | seeds | env-steps | validation success, mean [min, max] | mean t/t*, mean [min, max] | "
          "train wall s (mean) |")
    print("|---|---:|---:|---|---|---:|")
    curves = {}
    for name, seeds in runs.items():
        common = sorted(set.intersection(*[{e["timesteps"] for e in r["evaluations"]} for r in seeds]))
        table = {t: [next(e for e in r["evaluations"] if e["timesteps"] == t) for r in seeds] for t in common}
        curves[name] = table
        for t in common[3::4] + ([common[-1]] if (len(common) - 4) % 4 else []):
            success = np.array([e["success_rate"] for e in table[t]])
            ratio = np.array([e["mean_t_ratio"] for e in table[t]], dtype=float)
            print(f"| {name} | {len(seeds)} | {t:,} | {success.mean():.1%} [{success.min():.0%}, "
                  f"{success.max():.0%}] | {np.nanmean(ratio):.3f} [{np.nanmin(ratio):.3f}, {np.nanmax(ratio):.3f}] | "
                  f"{np.mean([r['wall_s'] for r in seeds]):,.0f} |")
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return 0
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for name, table in curves.items():
        steps = np.array(sorted(table))
        for ax, key in zip(axes, ("success_rate", "mean_t_ratio"), strict=True):
            values = np.array([[e[key] for e in table[t]] for t in steps], dtype=float)
            line, = ax.plot(steps, np.nanmean(values, axis=1), label=f"{name} ({values.shape[1]} seeds)")
            ax.fill_between(steps, np.nanmin(values, axis=1), np.nanmax(values, axis=1), color=line.get_color(),
                            alpha=0.2)
    axes[0].set(xlabel="env-steps", ylabel="validation success rate", ylim=(0.8, 1.01))
    axes[1].set(xlabel="env-steps", ylabel="validation mean t / t*", ylim=(1.0, 1.3))
    axes[0].legend(fontsize=8, loc="lower right")
    fig.suptitle("PPO on random-eddies: learning per env-step (mean and range over seeds)", fontsize=10)
    fig.tight_layout()
    figure.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(figure, dpi=110)
    plt.close(fig)
    print(f"\nwrote {figure}")
    return 0


def main(argv: list[str] | None = None) -> int:
    from training_throughput import SETTINGS

    from auv_current_env.io import atomic_write_text

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", choices=sorted(SETTINGS), help="the setting to train")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=600_000, help="env-steps per run (default 600,000)")
    parser.add_argument("--eval-freq", type=int, default=50_000, help="env-steps between evaluations")
    parser.add_argument("--report", action="store_true", help="print the comparison and write the figure")
    args = parser.parse_args(argv)
    if args.report:
        return report()
    if args.run is None:
        parser.error("give --run SETTING (or --report)")
    RESULTS.mkdir(parents=True, exist_ok=True)
    for seed in args.seeds:
        out = RESULTS / f"{args.run}-s{seed}.json"
        if out.exists():
            print(f"{out.relative_to(ROOT)} exists; skipped")
            continue
        result = train(args.run, seed, args.steps, args.eval_freq)
        atomic_write_text(out, json.dumps(result, indent=1) + "\n")
        print(f"wrote {out.relative_to(ROOT)} ({result['wall_s']:.0f} s)", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
