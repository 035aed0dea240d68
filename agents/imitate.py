"""Behaviour cloning and DAgger from the minimum-time solver onto a stable-baselines3 policy.

The expert is optimal guidance re-solved at every control step: from the vehicle's present position (and time)
:func:`baselines.optimal.solve_min_time` gives the heading that starts the fastest path to the goal, which the
env's ``heading-los`` action commands as ``(psi* - los) / pi``; within
:data:`baselines.policies.TERMINAL_DISTANCE` of the goal it flies the current-compensated line of sight (the
heading whose ground track points at the goal), as ``optimal-replan`` does: pure pursuit there misses the 5 m
circle in a cross current and loops round the goal.
Labelling a state costs one solve.

Training (Ross et al., 2011, "A reduction of imitation learning ... to no-regret online learning"):

* round 0 flies the expert on ``fields`` training fields and records (observation, expert action); the
  expert's own t/t* there is logged (``rollout_mean_t_ratio``), with a warning when it is slow;
* round k >= 1 flies the current learner on ``fields`` new training fields, labels every visited state with
  the expert's action there, adds them to the data set, and fits the policy again on all of it;
* after every round the learner is scored on the validation fields (never the test split); the best round by
  validation success, then mean t/t*, is kept as ``best_model.zip``.

A run stopped at any point goes on from its last finished round when started again with the same options and
``--out`` (more ``--rounds`` extend a finished run): the log, the weights after that round (``resume.zip``) and
the data set are in the folder, and the result is the same to the bit as a run that was never stopped.

The policy is an SB3 ``PPO`` ``MlpPolicy`` whose action mean is fitted by mean-squared error (the deterministic
action is that mean, clipped); its network and the fit's step size and batch size are :data:`LEARNER`'s. The
result loads with ``model:RUN`` like any ``auv-train`` run and can be fine-tuned with PPO (``auv-train --init
RUN``); observations are normalised with the data set's statistics, saved as ``vecnormalize.pkl``. The
``imitation`` package is not used: it pins gymnasium 0.29 and SB3 2.2.

Usage::

    python -m agents.imitate --task random-eddies --seed 0 --out runs/re-dagger-s0
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import auv_current_env  # noqa: F401  (registers the ids)
from agents.run_folder import file_sha256
from auv_current_env import checks, io
from baselines.benchmark import rank_key
from baselines.guidance import tracking_heading, wrap_angle
from baselines.optimal import solve_min_time
from baselines.policies import TERMINAL_DISTANCE
from baselines.run_config import RunConfig

#: torch threads: fixed, because a matrix product's sums are split by thread count, so fitted weights and even a
#: single observation's action differ in their last bits between thread counts (measured). The learner flies its
#: training episodes on FLY_THREADS (one process per episode) and is fitted and validated on FIT_THREADS, so a
#: run is the same bit for bit whatever the machine and ``workers``; these are the counts the shipped runs had.
FLY_THREADS = 1
FIT_THREADS = 2
#: the expert's mean t/t* on round 0's episodes above which a warning is printed (at vortex-pair-3's 30 s control
#: period it is 1.8-1.9: holding each re-solved heading for 30 s it cannot home onto the 5 m goal circle)
EXPERT_SLOW = 1.05


@dataclass(frozen=True)
class LearnerSettings:
    """The learner's network and how every round fits it: ``pi`` and ``vf`` the hidden layers of the policy and
    value networks (tanh activations), ``log_std_init`` the log standard deviation of the Gaussian policy (held:
    only the mean is fitted), ``lr`` Adam's step size and ``batch_size`` the samples of one step."""

    pi: tuple[int, ...] = (256, 256)
    vf: tuple[int, ...] = (256, 256)
    log_std_init: float = -2.0
    lr: float = 1e-3
    batch_size: int = 256

    def policy_kwargs(self) -> dict[str, Any]:
        """The ``policy_kwargs`` of SB3's ``PPO`` for this network."""
        import torch

        return {"net_arch": {"pi": list(self.pi), "vf": list(self.vf)}, "activation_fn": torch.nn.Tanh,
                "log_std_init": self.log_std_init}


#: the settings every imitation run trains with (the shipped runs' settings)
LEARNER = LearnerSettings()


@contextlib.contextmanager
def torch_threads(n: int):
    """torch's intra-op thread count set to ``n`` for the block, then restored."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def expert_action(env, info: dict[str, Any], terminal_distance: float = TERMINAL_DISTANCE) -> float:
    """The expert's ``heading-los`` action in the unwrapped ``env``'s present state: the initial heading of the
    minimum-time path from here, relative to the line of sight, / pi. Within ``terminal_distance`` of the goal,
    and where the solver finds no path, the current-compensated line of sight."""
    x, y = (float(v) for v in info["position"])
    goal = env.scenario.goal
    los = math.atan2(goal[1] - y, goal[0] - x)
    speed = env.params.design_speed
    psi = math.nan
    if info["distance_to_goal"] > terminal_distance:
        try:
            sol = solve_min_time(env.scenario.field, (x, y), goal, speed, t0=float(info["elapsed_time"]))
            psi = float(sol.initial_heading) if sol.has_path else math.nan
        except ValueError:
            psi = math.nan
    if not math.isfinite(psi):
        u, v = info["current"]
        psi = float(tracking_heading(x, y, (x, y), goal, u, v, speed))
    return float(wrap_angle(psi - los) / math.pi)


def rollout(env, seed: int, act=None) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """Fly one episode of ``env`` (``gymnasium.make``, action mode ``heading-los``) from ``reset(seed=seed)``:
    the expert when ``act`` is None, else ``act(obs) -> action``; every visited state labelled by the expert.
    Returns observations, expert actions and the final info."""
    obs, info = env.reset(seed=seed)
    base = env.unwrapped
    observations, labels = [], []
    while True:
        label = expert_action(base, info)
        observations.append(np.asarray(obs, dtype=np.float32))
        labels.append(label)
        action = np.array([label], dtype=np.float32) if act is None else act(obs)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            return np.array(observations), np.array(labels, dtype=np.float32), info


def fit(policy, observations: np.ndarray, labels: np.ndarray, *, epochs: int, batch_size: int, lr: float,
        seed: int) -> float:
    """Fit the Gaussian policy's mean to ``labels`` (mean-squared error) on normalised ``observations``; the
    final epoch's mean loss. Fitted on :data:`FIT_THREADS` torch threads whatever the process has."""
    with torch_threads(FIT_THREADS):
        return _fit(policy, observations, labels, epochs=epochs, batch_size=batch_size, lr=lr, seed=seed)


def _fit(policy, observations, labels, *, epochs: int, batch_size: int, lr: float, seed: int) -> float:
    import torch

    generator = torch.Generator().manual_seed(seed)
    obs_t = torch.as_tensor(observations, dtype=torch.float32)
    target = torch.as_tensor(labels, dtype=torch.float32).reshape(-1, 1)
    params = [p for name, p in policy.named_parameters() if not name.startswith(("value_net", "mlp_extractor.value"))
              and name != "log_std"]
    optimiser = torch.optim.Adam(params, lr=lr)
    n = obs_t.shape[0]
    loss_value = math.nan
    policy.train()
    for _ in range(epochs):
        order = torch.randperm(n, generator=generator)
        total = 0.0
        for lo in range(0, n, batch_size):
            idx = order[lo:lo + batch_size]
            mean = policy.get_distribution(obs_t[idx]).distribution.mean
            loss = torch.mean((mean - target[idx]) ** 2)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += float(loss.detach()) * idx.numel()
        loss_value = total / n
    policy.eval()
    return loss_value


class _Normaliser:
    """Observation statistics of the data set, applied as VecNormalize applies them."""

    clip_obs = 10.0
    epsilon = 1e-8

    def __init__(self, observations: np.ndarray) -> None:
        self.mean = observations.mean(axis=0).astype(np.float64)
        self.var = observations.var(axis=0).astype(np.float64)
        self.count = float(observations.shape[0])

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        from baselines.model_policy import normalize_observation

        return normalize_observation(obs, self.mean, self.var, self.epsilon, self.clip_obs)


#: the training options and their least allowed values (round 0 alone is behaviour cloning)
OPTION_MINIMUMS = {"fields": 1, "rounds": 0, "validation": 1, "epochs": 1, "workers": 1}


def check_option(name: str, value) -> int:
    """``value`` of the training option ``name`` (:data:`OPTION_MINIMUMS`) checked; a clear ValueError if bad."""
    return checks.integer(name, value, at_least=OPTION_MINIMUMS[name])


def build_parser() -> argparse.ArgumentParser:
    from baselines.benchmark import TASKS

    parser = argparse.ArgumentParser(prog="python -m agents.imitate", description=__doc__.splitlines()[0])
    parser.add_argument("--task", required=True, help=f"benchmark task: {', '.join(TASKS)}")
    parser.add_argument("--seed", type=int, default=0, help="training seed (fields, network, batches)")
    parser.add_argument("--out", required=True, help="run folder to write")
    parser.add_argument("--fields", type=int, default=60, help="training episodes per round (default 60)")
    parser.add_argument("--rounds", type=int, default=5, help="DAgger rounds after the expert round (default 5)")
    parser.add_argument("--validation", type=int, default=50, help="validation episodes per round (default 50)")
    parser.add_argument("--epochs", type=int, default=40, help="fitting epochs per round (default 40)")
    parser.add_argument("--workers", type=int, default=1, help="processes flying and labelling (default 1)")
    parser.add_argument("--env-kwargs", nargs="*", metavar="KEY=VALUE",
                        help="override the task's agent env options, e.g. current_patch=9 patch_spacing=150.0")
    return parser


def main(argv: list[str] | None = None) -> int:
    from baselines.benchmark import task_by_name
    from baselines.cli_support import parse_env_kwargs

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        task = task_by_name(args.task)
        task.train_seeds(args.seed)
        for name in OPTION_MINIMUMS:
            check_option(name, getattr(args, name))
        agent_kwargs = {**task.agent_env_kwargs, **parse_env_kwargs(args.env_kwargs)}
    except ValueError as exc:
        parser.error(str(exc))
    train(task, seed=args.seed, out=Path(args.out), fields=args.fields, rounds=args.rounds,
          validation=args.validation, epochs=args.epochs, agent_kwargs=agent_kwargs, workers=args.workers)
    return 0


_WORKER: dict[str, Any] = {}


def _fly(job: tuple[str, dict[str, Any], int, str | None]) -> tuple[np.ndarray, np.ndarray, bool, float]:
    """One labelled episode in a worker process: ``(env id, env options, seed, learner run folder or None)``
    -> observations, expert labels, success, and t/t* (NaN for a failure)."""
    env_id, env_kwargs, seed, learner = job
    key = (env_id, json.dumps(env_kwargs, sort_keys=True, default=str))
    if _WORKER.get("key") != key:
        _WORKER.update(key=key, env=gym.make(env_id, **env_kwargs), learner=None, stamp=None)
    act = None
    if learner is not None:
        from baselines.model_policy import ModelPolicy

        stamp = (learner, (Path(learner) / "best_model.zip").stat().st_mtime_ns)
        if _WORKER["stamp"] != stamp:
            _WORKER.update(learner=ModelPolicy(learner), stamp=stamp)
        policy = _WORKER["learner"]

        def act(obs):
            return policy.act(obs, {})
    with torch_threads(FLY_THREADS):
        obs, labels, info = rollout(_WORKER["env"], seed, act)
    ratio = math.nan
    if info["is_success"]:
        from baselines.reference import reference_for

        base = _WORKER["env"].unwrapped
        t_star = reference_for(base.scenario, base.params.design_speed).time
        ratio = float(info["elapsed_time"]) / t_star if math.isfinite(t_star) and t_star > 0 else math.nan
    return obs, labels, bool(info["is_success"]), ratio


@dataclass
class _Run:
    """An imitation run in progress: its options, the learner (``model``, built on the one-env ``vec``), the fixed
    scenario's field fingerprint (None for a random one), the data set so far (one array per episode), the log and
    the key (:func:`_key`) of the round kept as ``best_model.zip``."""

    task: Any
    out: Path
    seed: int
    epochs: int
    validation: int
    agent_kwargs: dict[str, Any]
    env_kwargs: dict[str, Any]
    control_period: float
    model: Any
    vec: Any
    fingerprint: str | None
    log: dict[str, Any]
    data_obs: list[np.ndarray] = field(default_factory=list)
    data_act: list[np.ndarray] = field(default_factory=list)
    best_key: tuple[float, float] | None = None


def train(task, *, seed: int, out: Path, fields: int, rounds: int, validation: int, epochs: int,
          agent_kwargs: dict[str, Any], workers: int = 1) -> dict[str, Any]:
    """DAgger on ``task``'s training seeds; writes the run folder ``out`` and returns its log. ``agent_kwargs``
    are the learner's observation and action options (the task's, or overridden), flown over the task's own env
    options. ``workers`` processes fly and label the episodes (the result does not depend on their number). The
    learner's network and fit are :data:`LEARNER`."""
    import multiprocessing

    run = _build(task, seed=seed, out=out, fields=fields, validation=validation, epochs=epochs,
                 agent_kwargs=agent_kwargs)
    train_seeds = iter(task.train_seeds(seed))
    first = _resume(run) if (out / LOG_NAME).exists() else 0
    for _ in range(first * fields):
        next(train_seeds)
    if first > rounds:
        print(f"{out}: all {rounds + 1} rounds done; nothing to do", flush=True)
        return run.log
    if first:   # the learner the next round flies: RUN/last may hold a stopped round's newer weights
        _save(run, _Normaliser(np.concatenate(run.data_obs)), out / "last")
        print(f"resuming {out} after round {first - 1} ({first} of {rounds + 1} rounds done)", flush=True)
    pool = multiprocessing.get_context("spawn").Pool(workers) if workers > 1 else None
    try:
        for round_ in range(first, rounds + 1):
            entry, norm = _round(run, round_, [next(train_seeds) for _ in range(fields)], pool)
            _end_round(run, round_, entry, norm)
    finally:
        if pool is not None:
            pool.close()
            pool.join()
    return run.log


def _build(task, *, seed: int, out: Path, fields: int, validation: int, epochs: int,
           agent_kwargs: dict[str, Any]) -> _Run:
    """A new run in ``out`` (created): the learner seeded with ``seed``, its env checked for the expert's action
    mode, and the fresh log."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from baselines.reference import field_fingerprint

    env_kwargs = {**task.env_kwargs, **agent_kwargs}
    torch.manual_seed(seed)
    out.mkdir(parents=True, exist_ok=True)
    env = gym.make(task.env_id, **env_kwargs)
    if env.unwrapped.config.action_mode != "heading-los":
        raise ValueError(f"the expert commands action_mode 'heading-los', the task's env has "
                         f"{env.unwrapped.config.action_mode!r}")
    # a fixed scenario's field and geometry by value, recorded with every saved model (as auv-train records it)
    fingerprint = None if task.randomized else field_fingerprint(env.unwrapped.scenario.nominal)
    vec = DummyVecEnv([lambda: gym.make(task.env_id, **env_kwargs)])
    with torch_threads(FIT_THREADS):   # the orthogonal initialisation's QR depends on the thread count too
        model = PPO("MlpPolicy", vec, seed=seed, device="cpu", policy_kwargs=LEARNER.policy_kwargs())
    log = {"task": task.name, "seed": seed, "env_kwargs": agent_kwargs, "fields_per_round": fields,
           "epochs": epochs, "validation": validation, "rounds": []}
    return _Run(task, out, seed, epochs, validation, agent_kwargs, env_kwargs,
                env.unwrapped.config.control_period, model, vec, fingerprint, log)


def _round(run: _Run, round_: int, seeds: list[int], pool) -> tuple[dict[str, Any], _Normaliser]:
    """Round ``round_`` on the training fields ``seeds``: fly them (the expert in round 0, else the learner in
    ``RUN/last``) on ``pool`` (None: here), add the labelled states to the data set (saved as ``dataset.npz``),
    fit the learner on all of it, save it to ``RUN/last`` and validate it. The round's log entry and the data
    set's normaliser."""
    from baselines.evaluate import evaluate
    from baselines.model_policy import ModelPolicy

    started = time.perf_counter()
    learner = None if round_ == 0 else str(run.out / "last")
    jobs = [(run.task.env_id, run.env_kwargs, s, learner) for s in seeds]
    flown = pool.map(_fly, jobs, chunksize=1) if pool is not None else [_fly(j) for j in jobs]
    successes, ratios = [], []
    for o, a, ok, ratio in flown:
        run.data_obs.append(o)
        run.data_act.append(a)
        successes.append(ok)
        ratios.append(ratio)
    observations, labels = np.concatenate(run.data_obs), np.concatenate(run.data_act)
    with io.atomic_path(run.out / "dataset.npz") as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, observations=observations, labels=labels)
    norm = _Normaliser(observations)
    loss = fit(run.model.policy, norm(observations), labels, epochs=run.epochs, batch_size=LEARNER.batch_size,
               lr=LEARNER.lr, seed=run.seed + round_)
    _save(run, norm, run.out / "last")
    with torch_threads(FIT_THREADS):
        ev = evaluate(run.task.scenario, [ModelPolicy(run.out / "last")], episodes=run.validation,
                      seed=run.task.validation_seeds[0], env_kwargs=run.task.eval_options, progress=False)
    row = ev.summary()[0]
    entry = {"round": round_, "samples": int(labels.size), "loss": loss,
             "rollout_success": float(np.mean(successes)),
             "rollout_mean_t_ratio": float(np.nanmean(ratios)) if any(map(math.isfinite, ratios)) else math.nan,
             "validation_success": row["success_rate"], "validation_mean_t_ratio": row["mean_t_ratio"],
             "seconds": time.perf_counter() - started}
    return entry, norm


def _end_round(run: _Run, round_: int, entry: dict[str, Any], norm: _Normaliser) -> None:
    """Log round ``round_``'s ``entry`` (a warning when round 0's expert is slow), keep its learner as
    ``best_model.zip`` when it ranks above the kept one, and publish the log with the weights to go on from."""
    run.log["rounds"].append(entry)
    print(json.dumps(io.json_ready(entry)), flush=True)
    if round_ == 0 and entry["rollout_mean_t_ratio"] > EXPERT_SLOW:
        print(f"warning: the expert itself flies {entry['rollout_mean_t_ratio']:.3f} x t* on the training "
              f"fields with these env options (control period {run.control_period:g} s): the learner cannot do "
              "better than its teacher; a shorter control period lets it home onto the goal", flush=True)
    key = _key(entry)
    if run.best_key is None or key > run.best_key:
        run.best_key = key
        _save(run, norm, run.out)
        run.log["best_round"] = round_
    with io.atomic_paths([run.out / RESUME_NAME, run.out / LOG_NAME]) as (weights_tmp, log_tmp):
        run.model.save(weights_tmp)
        entry["resume_sha256"] = file_sha256(weights_tmp)
        log_tmp.write_text(json.dumps(io.json_ready(run.log), indent=1), encoding="utf-8")


#: the run's log: its options and one entry per finished round
LOG_NAME = "imitation-log.json"
#: the files of a saved learner, in ``RUN`` (the kept round's) and ``RUN/last`` (the latest round's)
MODEL_FILES = ("best_model.zip", "vecnormalize.pkl", "config.json")
#: the policy's weights after the last logged round (``RUN/last`` is rewritten mid-round, before the log)
RESUME_NAME = "resume.zip"
#: the options a resumed run must share with the run in its folder (``rounds`` may grow)
RESUMED_OPTIONS = ("task", "seed", "env_kwargs", "fields_per_round", "epochs", "validation")


def _key(entry: dict[str, Any]) -> tuple[float, float]:
    """A round's rank for the kept model (the larger the better): its validation's
    :func:`baselines.benchmark.rank_key`."""
    return rank_key({"success_rate": entry["validation_success"], "mean_t_ratio": entry["validation_mean_t_ratio"]})


def _resume(run: _Run) -> int:
    """Go on from the last finished round of the run in ``run.out``: the next round, with ``run``'s log and kept
    key read from the folder, its model given that round's weights and the data set's first ``samples`` rows
    appended to its data (the data set only grows, and a kill mid-round may have saved the next round's). The
    same run then follows to the bit as if it had not stopped. A folder of a run with other options is
    refused."""
    out, fresh = run.out, run.log
    log = io.read_json(out / LOG_NAME, "imitation log")
    differ = [k for k in RESUMED_OPTIONS if io.json_ready(log.get(k)) != io.json_ready(fresh[k])]
    if differ:
        raise ValueError(f"out: {str(out)!r} holds an imitation run with other options ("
                         + ", ".join(f"{k} {log.get(k)!r}, asked {fresh[k]!r}" for k in differ)
                         + "); pick a new folder, or the same options to resume it")
    rounds = log.get("rounds", [])
    if not rounds:
        return 0
    weights, last = out / RESUME_NAME, rounds[-1]
    if not weights.is_file() or file_sha256(weights) != last.get("resume_sha256"):
        raise ValueError(f"out: {str(out)!r} cannot be resumed: {RESUME_NAME} is missing or is not the weights "
                         f"of round {last['round']} its log ends with; start it in a new folder")
    run.model.set_parameters(str(weights), exact_match=True, device="cpu")
    with np.load(out / "dataset.npz") as data:
        n = int(last["samples"])
        if data["labels"].shape[0] < n:
            raise ValueError(f"out: {str(out)!r} cannot be resumed: dataset.npz holds "
                             f"{data['labels'].shape[0]} samples, its log {n}")
        run.data_obs.append(data["observations"][:n])
        run.data_act.append(data["labels"][:n])
    kept = [r for r in rounds if r["round"] == log.get("best_round")]
    run.log, run.best_key = log, _key(kept[0]) if kept else None
    return len(rounds)


def _save(run: _Run, norm: _Normaliser, folder: Path) -> None:
    """The run's model in ``folder``, with its normalisation ``norm`` and its config, published together
    (``io.atomic_paths``): a run killed while saving keeps the previous round's files whole. The fixed scenario's
    fingerprint is recorded, so a model scored on a changed field or geometry is detected
    (``ModelPolicy.check_scenario``)."""
    from stable_baselines3.common.vec_env import VecNormalize

    task = run.task
    vn = VecNormalize(run.vec, norm_obs=True, norm_reward=False, clip_obs=norm.clip_obs, epsilon=norm.epsilon)
    vn.obs_rms.mean, vn.obs_rms.var, vn.obs_rms.count = norm.mean, norm.var, norm.count
    config = RunConfig(algo="ppo", env_id=task.env_id, scenario=task.scenario, env_kwargs=run.agent_kwargs,
                       hyperparameters={"normalize": {"norm_obs": True, "norm_reward": False}}, seed=run.seed,
                       randomized_scenario=task.randomized, scenario_fingerprint=run.fingerprint,
                       extra={"method": "dagger", "task": task.name})
    with io.atomic_paths([folder / n for n in MODEL_FILES]) as (model_tmp, norm_tmp, config_tmp):
        run.model.save(model_tmp)
        vn.save(str(norm_tmp))
        config_tmp.write_text(json.dumps(io.json_ready(config.to_json()), indent=1), encoding="utf-8")


if __name__ == "__main__":
    raise SystemExit(main())
