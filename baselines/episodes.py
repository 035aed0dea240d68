"""One flown episode and what an evaluation holds: :func:`run_episode` flies a policy for one seeded episode and
returns an :class:`EpisodeResult` (its metrics and time series); an :class:`Evaluation` gathers them with the
references, and :func:`summarize` aggregates them per policy.

The serial evaluator (:func:`baselines.evaluate.evaluate`) and the Ray one (:mod:`baselines.distributed`) both
build on this module, so a row means the same in both; it imports neither.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from auv_current_env.scenarios import Scenario
from baselines.optimal import OptimalSolution
from baselines.policies import Policy

__all__ = ["EpisodeResult", "Evaluation", "run_episode", "run_episodes_batch", "summarize", "METRIC_FIELDS"]

METRIC_FIELDS = ("policy", "scenario", "episode", "seed", "success", "reason", "time", "energy_kj", "final_miss",
                 "path_length", "peak_deflection_deg", "t_star", "t_ratio")


@dataclass
class EpisodeResult:
    """One flown episode: its metrics and its time series (1 sample per control step)."""

    policy: str
    scenario: str
    episode: int
    seed: int
    success: bool
    reason: str            # the env's info["reason"] at the end: goal, left_domain, land, time_limit
    time: float            # s
    energy_kj: float       # kJ
    final_miss: float      # m, distance to the goal at the end
    path_length: float     # m
    peak_deflection_deg: float
    t_star: float          # s, minimum-time reference of this episode's field (inf if unreachable)
    t_ratio: float         # time / t_star (NaN when it failed or there is no reference)
    series: dict[str, np.ndarray] = field(default_factory=dict, repr=False)   # t, x, y, heading, deflection

    def row(self) -> dict[str, Any]:
        d = asdict(self)
        d.pop("series")
        return d


@dataclass
class Evaluation:
    """Everything :func:`baselines.evaluate.evaluate` measured."""

    scenario: str
    episodes: list[EpisodeResult]
    references: dict[int, OptimalSolution]     # by episode index
    scenarios: dict[int, Scenario]             # the scenario each episode flew (random ones differ)
    env_kwargs: dict[str, Any] = field(default_factory=dict)   # the options given for every policy
    policy_options: dict[str, dict[str, Any]] = field(default_factory=dict)   # each policy's own, which win
    goal_radii: list[float] = field(default_factory=list)      # m, the distinct goal radii the policies flew

    def rows(self) -> list[dict[str, Any]]:
        return [e.row() for e in self.episodes]

    def summary(self) -> list[dict[str, Any]]:
        return summarize(self.episodes)


def run_episode(env: gym.Env, policy: Policy, seed: int, episode: int = 0,
                reference: OptimalSolution | None = None) -> EpisodeResult:
    """Fly one episode of ``env`` (made with ``gymnasium.make``) with ``policy``."""
    base = env.unwrapped
    obs, info = env.reset(seed=seed)
    options = policy.reset_options(base.scenario, base.params)
    if options:
        # Same seed, so a random scenario is drawn again identically; only the options change.
        obs, info = env.reset(seed=seed, options=options)
    policy.reset(base)
    ts, xs, ys, hs, ds = [0.0], [info["position"][0]], [info["position"][1]], [info["heading"]], \
        [info["deflection"]]
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
        done = terminated or truncated
        ts.append(info["elapsed_time"])
        xs.append(info["position"][0])
        ys.append(info["position"][1])
        hs.append(info["heading"])
        ds.append(info["deflection"])
    return _result(policy.name, base.scenario.name, episode, seed, info, reference, ts, xs, ys, hs, ds)


def _result(policy: str, scenario: str, episode: int, seed: int, info: Mapping[str, Any],
            reference: OptimalSolution | None, ts, xs, ys, hs, ds) -> EpisodeResult:
    """The :class:`EpisodeResult` of an episode from its last ``info`` (scalars) and its series."""
    x, y = np.array(xs, dtype=float), np.array(ys, dtype=float)
    t_star = reference.time if reference is not None else math.nan
    success = bool(info["is_success"])
    return EpisodeResult(
        policy=policy, scenario=scenario, episode=episode, seed=seed, success=success,
        reason=str(info["reason"]), time=float(info["elapsed_time"]), energy_kj=float(info["energy_kj"]),
        final_miss=float(info["distance_to_goal"]),
        path_length=float(np.sum(np.hypot(np.diff(x), np.diff(y)))),
        peak_deflection_deg=float(np.degrees(np.max(np.abs(np.array(ds, dtype=float))))),
        t_star=float(t_star),
        t_ratio=float(info["elapsed_time"] / t_star) if success and math.isfinite(t_star) and t_star > 0
        else math.nan,
        series={"t": np.array(ts, dtype=float), "x": x, "y": y, "heading": np.unwrap(np.array(hs, dtype=float)),
                "deflection": np.array(ds, dtype=float)},
    )


def run_episodes_batch(venv, act: Callable[[np.ndarray], np.ndarray], seeds: Sequence[int], policy: str,
                       references: Callable[[int, Scenario], OptimalSolution | None] | None = None,
                       episodes: Sequence[int] | None = None) -> list[EpisodeResult]:
    """Fly one episode per seed side by side on the native vector env ``venv``
    (:class:`auv_current_env.vector.AUVCurrentVectorEnv` with ``num_envs == len(seeds)``): the results of
    :func:`run_episode` for each seed, in one kernel call per control step.

    ``act(obs)`` maps the ``(num_envs, obs_size)`` observations to ``(num_envs, 1)`` actions (a batched policy:
    every row is acted on, the finished sub-envs' actions are ignored); ``policy`` names it in the results.
    ``references(seed, scenario)`` gives each episode's minimum-time reference (None: no t*), ``episodes`` the
    episode indices (default ``0, 1, ...``). Each sub-env flies the scenario the single env draws for its seed
    and steps bit for bit as it would (:meth:`~auv_current_env.vector.AUVCurrentVectorEnv.step_active` steps
    only the unfinished ones); the results equal :func:`run_episode`'s whenever ``act`` gives each row the
    action the single policy would (a batched network's rounding may differ from one row's in the last bit).
    Policies that need per-episode reset options or state (the guidance laws) fly with :func:`run_episode`.
    """
    seeds = [int(s) for s in seeds]
    n = len(seeds)
    if n == 0:
        raise ValueError("run_episodes_batch needs at least one seed")
    if getattr(venv, "num_envs", None) != n:
        raise ValueError(f"venv must have num_envs == len(seeds) = {n}, got {getattr(venv, 'num_envs', None)!r}")
    episodes = list(range(n)) if episodes is None else [int(e) for e in episodes]
    if len(episodes) != n:
        raise ValueError(f"episodes must have one index per seed ({n}), got {len(episodes)}")
    obs, info = venv.reset(seed=seeds)
    scenarios = list(venv.scenarios)
    refs = [None if references is None else references(seed, scenarios[i]) for i, seed in enumerate(seeds)]
    keys = ("elapsed_time", "position", "heading", "deflection")
    series = [([info["elapsed_time"][i]], [info["position"][i][0]], [info["position"][i][1]], [info["heading"][i]],
               [info["deflection"][i]]) for i in range(n)]
    last: list[dict[str, Any] | None] = [None] * n
    active = np.ones(n, dtype=bool)
    while active.any():
        actions = np.asarray(act(obs), dtype=np.float32).reshape(n, -1)
        obs, _, terminated, truncated, info = venv.step_active(actions, active)
        values = {k: info[k] for k in keys}
        for i in np.flatnonzero(active):
            ts, xs, ys, hs, ds = series[i]
            ts.append(values["elapsed_time"][i])
            xs.append(values["position"][i][0])
            ys.append(values["position"][i][1])
            hs.append(values["heading"][i])
            ds.append(values["deflection"][i])
        ended = (terminated | truncated) & active
        for i in np.flatnonzero(ended):
            last[i] = {k: info[k][i] for k in ("is_success", "reason", "elapsed_time", "energy_kj",
                                                "distance_to_goal")}
        active &= ~ended
    return [_result(policy, scenarios[i].name, episodes[i], seeds[i], last[i], refs[i], *series[i]) for i in range(n)]


def summarize(episodes: Sequence[EpisodeResult]) -> list[dict[str, Any]]:
    """Per-policy aggregates: success rate, mean time of the successes, mean and worst t/t*, mean energy."""
    out = []
    for name in dict.fromkeys(e.policy for e in episodes):
        eps = [e for e in episodes if e.policy == name]
        ok = [e for e in eps if e.success]
        ratios = [e.t_ratio for e in ok if math.isfinite(e.t_ratio)]
        out.append({
            "policy": name,
            "episodes": len(eps),
            "success_rate": len(ok) / len(eps),
            "mean_time": float(np.mean([e.time for e in ok])) if ok else math.nan,
            "mean_t_ratio": float(np.mean(ratios)) if ratios else math.nan,
            "worst_t_ratio": float(np.max(ratios)) if ratios else math.nan,
            "mean_energy_kj": float(np.mean([e.energy_kj for e in ok])) if ok else math.nan,
            "peak_deflection_deg": float(np.max([e.peak_deflection_deg for e in eps])),
        })
    return out
