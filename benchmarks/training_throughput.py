"""Where a PPO training step goes, and end-to-end training throughput of several settings in one run.

Usage::

    python benchmarks/training_throughput.py                  # every setting, 65,536 env-steps each
    python benchmarks/training_throughput.py --steps 32768 --settings today,wide

Trains stable-baselines3 PPO on ``random-eddies`` with the observation and action of the shipped hyperparameter
file (``heading-los``, 10 s control period, 5 x 5 current patch 100 m apart) on the native vector env and
splits the wall time into: env (the vector env's steps, resets and observation normalisation), inference (the
policy's forward passes while collecting), update (``PPO.train``: the gradient epochs) and the rest (buffer,
advantages, callbacks). The evaluation of the shipped pipeline (``MinTimeEvalCallback``, 50 validation fields
every 50,000 steps, with their minimum-time references solved once per run) is timed apart, one episode after
another (today) and in one batch on the native vector env, and charged per env-step in the end-to-end table.

Settings (``--settings``):

* ``today``: the shipped file (8 envs, n_steps 512, batch 512, 10 epochs, one core for the envs);
* the others change only the pipeline's speed knobs, never the learning rule's meaning: more envs in the native
  vector env, its parallel kernel, larger minibatches, torch threads, and (``rk3-*``) the training integrator
  ``integrator="rk3-path"`` with the evaluation in one batch. Whether a knob keeps the learning per env-step is
  measured by ``benchmarks/learning_per_step.py``.

Prints a Markdown table; the numbers go to ``docs/benchmarks.md``. The machine's load average is printed: other
work on it slows every number, so compare the ratios of one run.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import throughput as tp  # noqa: E402

ENV_KWARGS = {"scenario": "random-eddies", "action_mode": "heading-los", "control_period": 10.0,
              "current_patch": 5, "patch_spacing": 100.0}
PPO_TODAY = {"n_steps": 512, "batch_size": 512, "n_epochs": 10, "gamma": 0.99, "gae_lambda": 0.95,
             "learning_rate": 3e-4, "clip_range": 0.2, "ent_coef": 0.0}
SETTINGS = {
    "today": {"n_envs": 8, "parallel": False, "threads": 1, "ppo": {}},
    "wide": {"n_envs": 32, "parallel": False, "threads": 1, "ppo": {"n_steps": 128}},
    "wide-parallel": {"n_envs": 32, "parallel": True, "threads": 1, "ppo": {"n_steps": 128}},
    "wide-big-batch": {"n_envs": 32, "parallel": True, "threads": 1, "ppo": {"n_steps": 128, "batch_size": 2048}},
    "wide-big-batch-2-threads": {"n_envs": 32, "parallel": True, "threads": 2,
                                 "ppo": {"n_steps": 128, "batch_size": 2048}},
    # integrator="rk3-path" (docs/benchmarks.md, "The integrators"); these are evaluated in one batch
    "rk3-path": {"n_envs": 8, "parallel": False, "threads": 1, "ppo": {}, "env": {"integrator": "rk3-path"}},
    "rk3-wide-2-threads": {"n_envs": 32, "parallel": True, "threads": 2, "ppo": {"n_steps": 128},
                           "env": {"integrator": "rk3-path"}},
    "rk3-wide-big-batch-2-threads": {"n_envs": 32, "parallel": True, "threads": 2,
                                     "ppo": {"n_steps": 128, "batch_size": 2048}, "env": {"integrator": "rk3-path"}},
    "rk3-64-2-threads": {"n_envs": 64, "parallel": True, "threads": 2, "ppo": {"n_steps": 64},
                         "env": {"integrator": "rk3-path"}},
    "rk3-64-big-batch-2-threads": {"n_envs": 64, "parallel": True, "threads": 2,
                                   "ppo": {"n_steps": 64, "batch_size": 2048}, "env": {"integrator": "rk3-path"}},
    "rk3-64-full-batch-2-threads": {"n_envs": 64, "parallel": True, "threads": 2,
                                    "ppo": {"n_steps": 64, "batch_size": 4096}, "env": {"integrator": "rk3-path"}},
}


def _timed_env(n_envs: int, parallel: bool, env_options: dict | None = None):
    from stable_baselines3.common.vec_env import VecEnvWrapper, VecMonitor, VecNormalize

    from auv_current_env.vector import AUVCurrentVectorEnv
    from auv_current_env.wrappers.sb3 import SB3VecEnv

    class Timed(VecEnvWrapper):
        seconds = 0.0

        def reset(self):
            t0 = time.perf_counter()
            out = self.venv.reset()
            Timed.seconds += time.perf_counter() - t0
            return out

        def step_wait(self):
            t0 = time.perf_counter()
            out = self.venv.step_wait()
            Timed.seconds += time.perf_counter() - t0
            return out

    scenario = ENV_KWARGS["scenario"]
    options = {**{k: v for k, v in ENV_KWARGS.items() if k != "scenario"}, **(env_options or {})}
    venv = SB3VecEnv(AUVCurrentVectorEnv(num_envs=n_envs, scenario=scenario, parallel=parallel, **options))
    timed = Timed(VecNormalize(VecMonitor(venv), norm_obs=True, norm_reward=False))
    timed.seed(0)
    return timed, Timed


def measure(name: str, steps: int) -> dict:
    import torch
    from stable_baselines3 import PPO

    setting = SETTINGS[name]
    torch.set_num_threads(setting["threads"])
    env, timer = _timed_env(setting["n_envs"], setting["parallel"], setting.get("env"))
    timer.seconds = 0.0
    hp = {**PPO_TODAY, **setting["ppo"]}
    update = {"seconds": 0.0}

    class TimedPPO(PPO):
        def train(self):
            t0 = time.perf_counter()
            super().train()
            update["seconds"] += time.perf_counter() - t0

    model = TimedPPO("MlpPolicy", env, seed=0, device="cpu", verbose=0,
                     policy_kwargs={"net_arch": {"pi": [128, 128], "vf": [128, 128]},
                                    "activation_fn": torch.nn.Tanh, "log_std_init": -1.5}, **hp)
    inference = {"seconds": 0.0}
    forward = model.policy.forward

    def timed_forward(*args, **kwargs):
        t0 = time.perf_counter()
        out = forward(*args, **kwargs)
        inference["seconds"] += time.perf_counter() - t0
        return out

    model.policy.forward = timed_forward
    rollout = hp["n_steps"] * setting["n_envs"]
    total = max(rollout, (steps // rollout) * rollout)
    model.learn(rollout)              # warm-up: compiled kernels loaded, torch initialised
    timer.seconds = update["seconds"] = inference["seconds"] = 0.0
    t0 = time.perf_counter()
    model.learn(total, reset_num_timesteps=False)
    wall = time.perf_counter() - t0
    env.close()
    return {"setting": name, "steps": total, "wall": wall, "rate": total / wall, "env": timer.seconds,
            "inference": inference["seconds"], "update": update["seconds"],
            "other": wall - timer.seconds - inference["seconds"] - update["seconds"],
            "n_envs": setting["n_envs"], "hp": hp, "parallel": setting["parallel"], "threads": setting["threads"]}


def evaluation_cost() -> dict:
    """The shipped pipeline's evaluation (50 validation fields, the deterministic policy of a PPO model with the
    shipped network): the t* solves (once per run; the callback caches them), and one evaluation with the
    references cached, flown one episode after another on the single env (today) and in one batch on the
    native vector env."""
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import configure

    from agents.callbacks import ReferenceEvalCallback
    from auv_current_env.vector import AUVCurrentVectorEnv

    torch.set_num_threads(1)
    options = {k: v for k, v in ENV_KWARGS.items() if k != "scenario"}
    env = gym.make("auv_current_env/R2D4-RandomEddies-v0", **options)
    model = PPO("MlpPolicy", env, seed=0, device="cpu", n_steps=64, batch_size=64,
                policy_kwargs={"net_arch": {"pi": [128, 128], "vf": [128, 128]}, "activation_fn": torch.nn.Tanh,
                               "log_std_init": -1.5})
    model.set_logger(configure(None, []))
    seeds = range(1_000_000, 1_000_050)
    out = {}
    references: dict = {}
    for name, vector in (("serial", None), ("batch", lambda n: AUVCurrentVectorEnv(num_envs=n, **ENV_KWARGS))):
        cb = ReferenceEvalCallback(lambda: gym.make("auv_current_env/R2D4-RandomEddies-v0", **options), seeds,
                                   50_000, None, verbose=0, make_vector_env=vector)
        cb.init_callback(model)
        if not references:
            t0 = time.perf_counter()
            cb.references(cb.make_env())
            out["solves"] = time.perf_counter() - t0
            references = dict(cb._references)
        cb._references = dict(references)
        cb.evaluate()   # warm-up (the vector env's kernels)
        t0 = time.perf_counter()
        cb.evaluate()
        out[name] = time.perf_counter() - t0
        cb.close()
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=65_536, help="env-steps per setting (default 65,536)")
    parser.add_argument("--settings", default=",".join(SETTINGS), help=f"comma-separated, of {', '.join(SETTINGS)}")
    args = parser.parse_args(argv)
    names = [s for s in args.settings.split(",") if s]
    unknown = [s for s in names if s not in SETTINGS]
    if unknown:
        parser.error(f"unknown settings {unknown}; known: {', '.join(SETTINGS)}")
    print(f"Machine: {tp.load()}.\n")
    rows = [measure(name, args.steps) for name in names]
    base = next((r for r in rows if r["setting"] == "today"), rows[0])
    print("| setting | envs | n_steps | batch | kernel | torch threads | env-steps/s | vs today | env | inference "
          "| update | other |")
    print("|---|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        share = {k: r[k] / r["wall"] for k in ("env", "inference", "update", "other")}
        print(f"| {r['setting']} | {r['n_envs']} | {r['hp']['n_steps']} | {r['hp']['batch_size']} | "
              f"{'parallel' if r['parallel'] else 'serial'} | {r['threads']} | {r['rate']:,.0f} | "
              f"{r['rate'] / base['rate']:.2f}x | {share['env']:.0%} | {share['inference']:.0%} | "
              f"{share['update']:.0%} | {share['other']:.0%} |")
    ev = evaluation_cost()
    run_steps, eval_freq = 2_000_000, 50_000   # the shipped random-eddies run
    print(f"\nThe shipped pipeline's evaluation (50 validation fields every {eval_freq:,} env-steps): the t* solves "
          f"{ev['solves']:.1f} s once per run; one evaluation with them cached {ev['serial']:.2f} s one episode after "
          f"another, {ev['batch']:.2f} s in one batch ({ev['serial'] / ev['batch']:.1f}x).\n")
    print(f"End to end (a {run_steps:,}-step run: training, evaluations, t* solves; today's rows evaluate one "
          "episode after another, the rk3 rows in one batch):\n")
    print("| setting | env-steps/s end to end | vs today |")
    print("|---|---:|---:|")
    e2e = {}
    for r in rows:
        evaluation = ev["batch"] if r["setting"].startswith("rk3") else ev["serial"]
        per_step = 1.0 / r["rate"] + evaluation / eval_freq + ev["solves"] / run_steps
        e2e[r["setting"]] = 1.0 / per_step
    base_e2e = e2e.get("today", next(iter(e2e.values())))
    for name, rate in e2e.items():
        print(f"| {name} | {rate:,.0f} | {rate / base_e2e:.2f}x |")
    print(f"\n{tp.load()} at the end.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
