"""Run policies on scenarios and score them against the minimum-time reference.

:func:`evaluate` flies every policy for a number of seeded episodes of one scenario and returns an
:class:`Evaluation`: one :class:`EpisodeResult` per (policy, episode) with its metrics and time series, the
reference of each episode's field, and per-policy summaries. Episode ``i`` uses seed ``seed + i`` for every
policy, so on ``random-eddies`` all policies meet the same fields.

Metrics: success, elapsed time [s], energy [kJ] as the paper counts it, final miss [m], path length [m], peak
deflection [deg], and ``t / t*`` with ``t*`` the minimum-time reference of that episode's field
(:func:`baselines.optimal.solve_min_time`, kinematic, from the start point to the goal itself). The env ends
an episode at the 5 m goal radius, about 3 s before the point, so a perfect flight scores slightly under 1.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import auv_current_env  # noqa: F401  (registers the env ids)
from auv_current_env import checks
from auv_current_env.ids import scenario_and_kwargs
from auv_current_env.io import atomic_write_text, json_ready
from auv_current_env.scenarios import Scenario
from baselines.episodes import METRIC_FIELDS, EpisodeResult, Evaluation, run_episode
from baselines.optimal import OptimalSolution
from baselines.policies import Policy, make_policy
from baselines.reference import reference_for

__all__ = ["evaluate", "markdown_table", "write_evaluation", "summary_table", "plot_evaluation", "json_default"]


def evaluate(scenario: str | Scenario, policies: Sequence[str | Policy], *, episodes: int = 1, seed: int = 0,
             env_kwargs: Mapping[str, Any] | None = None, progress: bool | None = None,
             with_reference: bool = True, ray_address: str | None = None) -> Evaluation:
    """Fly each policy for ``episodes`` seeded episodes of ``scenario``.

    ``scenario``: a :class:`Scenario`, a built-in scenario name, a YAML scenario file or a registered env id
    (``auv_current_env/R2D4-VortexPair3-v0``; :func:`auv_current_env.ids.resolve_env`). ``env_kwargs`` are
    passed to ``gymnasium.make`` for every policy, baselines included, over the options an env id fixes; a
    policy's own ``env_overrides`` (its action mode, or the options a model was trained with) take precedence.
    Both are kept in the :class:`Evaluation` and printed by :func:`summary_table`. ``progress`` shows a tqdm bar
    (default: when there are more than 4 episodes in all). ``ray_address`` (None: here, serially) runs the
    episodes and reference solves as Ray tasks (:func:`baselines.distributed.evaluate_on_ray`; ``""``: a local
    Ray or ``RAY_ADDRESS``) with the same result.
    """
    checks.integer("episodes", episodes, at_least=1)
    checks.integer("seed", seed, at_least=0)
    resolved = [make_policy(p) if isinstance(p, str) else p for p in policies]
    if not resolved:
        raise ValueError("policies must name at least one policy")
    env_kwargs = dict(env_kwargs or {})
    env_kwargs.pop("scenario", None)
    if isinstance(scenario, str):
        scenario, fixed = scenario_and_kwargs(scenario)
        env_kwargs = {**fixed, **env_kwargs}
    if ray_address is not None:
        from baselines.distributed import evaluate_on_ray

        return evaluate_on_ray(scenario, resolved, episodes=int(episodes), seed=int(seed), env_kwargs=env_kwargs,
                               with_reference=with_reference, address=ray_address,
                               progress=progress if progress is not None else len(resolved) * episodes > 4)
    total = len(resolved) * episodes
    show = progress if progress is not None else total > 4
    bar = None
    if show:
        from tqdm.auto import tqdm

        bar = tqdm(total=total, desc="episodes", unit="ep", leave=False)
    results: list[EpisodeResult] = []
    references: dict[int, OptimalSolution] = {}
    scenarios: dict[int, Scenario] = {}
    radii: list[float] = []
    try:
        for policy in resolved:
            env = gym.make(auv_current_env.GENERIC_ENV_ID, scenario=scenario,
                           **{**env_kwargs, **policy.env_overrides})
            if env.unwrapped.config.goal_radius not in radii:
                radii.append(env.unwrapped.config.goal_radius)
            for k in range(episodes):
                env.reset(seed=seed + k)
                sc = env.unwrapped.scenario
                scenarios.setdefault(k, sc)
                if with_reference and k not in references:
                    references[k] = reference_for(sc, env.unwrapped.params.design_speed)
                results.append(run_episode(env, policy, seed + k, k, references.get(k)))
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix_str(policy.name)
            env.close()
    finally:
        if bar is not None:
            bar.close()
    name = scenario if isinstance(scenario, str) else scenario.name
    return Evaluation(scenario=name, episodes=results, references=references, scenarios=scenarios,
                      env_kwargs=env_kwargs, policy_options={p.name: dict(p.env_overrides) for p in resolved},
                      goal_radii=radii)


def _fmt(value, digits=1) -> str:
    if isinstance(value, float):
        if math.isnan(value):
            return "–"
        if math.isinf(value):
            return "∞"
        return f"{value:.{digits}f}"
    return str(value)


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[Any]], digits: int | Sequence[int] = 1) -> str:
    """A GitHub-flavoured Markdown table (floats to ``digits`` places; NaN as an en dash)."""
    per_col = [digits] * len(headers) if isinstance(digits, int) else list(digits)
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    for row in rows:
        lines.append("| " + " | ".join(_fmt(v, per_col[i]) for i, v in enumerate(row)) + " |")
    return "\n".join(lines)


def summary_table(evaluation: Evaluation) -> str:
    """The per-policy summary of an evaluation as Markdown."""
    rows = [[s["policy"], s["episodes"], f"{100 * s['success_rate']:.0f} %", s["mean_time"], s["mean_t_ratio"],
             s["worst_t_ratio"], s["mean_energy_kj"], s["peak_deflection_deg"]] for s in evaluation.summary()]
    refs = [r.time for r in evaluation.references.values() if r.has_path]
    header = f"Scenario `{evaluation.scenario}`"
    if refs:
        header += f" — minimum-time reference t* = {np.mean(refs):.1f} s" + (" (mean)" if len(refs) > 1 else "")
    table = markdown_table(
        ["policy", "episodes", "success", "mean time (s)", "mean t/t*", "worst t/t*", "mean energy (kJ)",
         "peak deflection (deg)"], rows, digits=[0, 0, 0, 1, 3, 3, 1, 1])
    return "\n\n".join([header, table, *table_notes(evaluation)])


def _options_text(options: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in options.items())


def table_notes(evaluation: Evaluation) -> list[str]:
    """The lines printed under :func:`summary_table`: why t/t* can be below 1, and which env options each
    policy flew with when they are not the scenario's defaults."""
    radii = " / ".join(f"{r:g}" for r in evaluation.goal_radii) or "5"
    notes = [f"t/t* can be below 1: an episode ends at the goal radius ({radii} m), while t* is the minimum time to "
             "the goal point itself."]
    if evaluation.env_kwargs:
        notes.append(f"Env options for every policy, baselines included: {_options_text(evaluation.env_kwargs)}.")
    own = {name: {k: v for k, v in opts.items() if evaluation.env_kwargs.get(k, object()) != v}
           for name, opts in evaluation.policy_options.items()}
    own = {name: opts for name, opts in own.items() if opts}
    if own:
        notes.append("Each policy's own options take precedence: "
                     + "; ".join(f"{name}: {_options_text(opts)}" for name, opts in own.items()) + ".")
    return notes


def json_default(obj):
    """``json.dumps`` default for numpy arrays and scalars."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


#: The files :func:`write_evaluation` writes: an earlier result's copies are replaced as one set.
RESULT_FILES = ("episodes.csv", "evaluation.json", "timings.json", "paths.png", "headings.png", "deflections.png")


def write_evaluation(evaluation: Evaluation, out_dir: str | os.PathLike, *, plots: bool = True) -> list[Path]:
    """Write ``episodes.csv``, ``evaluation.json``, ``timings.json`` and (with ``plots``) the figures; returns the
    paths. ``evaluation.json`` holds everything but wall-clock seconds, so two runs with the same seeds (serial or
    on Ray) write it to the byte; the solves' seconds are in ``timings.json``.

    Figures (first episode of each policy): ``paths.png`` (the field with every path and the reference, as the
    paper's Figs. 8-10), ``headings.png`` (Fig. 11) and ``deflections.png`` (Fig. 12).

    The files are written into a fresh folder first and swapped in only when all are written: a new ``out_dir``
    is that folder renamed; in an existing one the earlier result's files (:data:`RESULT_FILES`, also figures
    this call does not draw) are moved out and the new ones moved in, renames that need no space, and other
    files are left alone. A failure (a full disk) leaves ``out_dir`` as it was, with no temporary behind.
    """
    import shutil
    import uuid

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"out_dir must be a folder, but {str(out)!r} is a file")
    tag = f"{os.getpid()}-{uuid.uuid4().hex[:8]}"
    if out.is_dir():
        fresh = out / f".auv-eval-new-{tag}"
    else:
        out.parent.mkdir(parents=True, exist_ok=True)
        fresh = out.parent / f".{out.name}.auv-eval-new-{tag}"
    fresh.mkdir()
    try:
        names = _write_results(evaluation, fresh, plots)
    except BaseException:
        shutil.rmtree(fresh, ignore_errors=True)
        raise
    if not out.exists():
        os.rename(fresh, out)
        return [out / n for n in names]
    old = out / f".auv-eval-old-{tag}"
    old.mkdir()
    for name in RESULT_FILES:
        if (out / name).exists():
            os.replace(out / name, old / name)
    for name in names:
        os.replace(fresh / name, out / name)
    shutil.rmtree(old, ignore_errors=True)
    shutil.rmtree(fresh, ignore_errors=True)
    return [out / n for n in names]


#: Keys of a solution's diagnostics that hold wall-clock seconds (anywhere in the nesting).
WALL_CLOCK_KEYS = frozenset({"wall_s", "reference_s"})


def split_wall_clock(data: Any) -> tuple[Any, Any]:
    """``(data without the WALL_CLOCK_KEYS, those keys alone)``, recursively through dicts, so that a result is
    the same bits on every run with the same seeds and its timings are kept apart (None when there are none)."""
    if not isinstance(data, Mapping):
        return data, None
    kept, timed = {}, {}
    for key, value in data.items():
        if key in WALL_CLOCK_KEYS:
            timed[key] = value
            continue
        kept[key], sub = split_wall_clock(value)
        if sub:
            timed[key] = sub
    return kept, (timed or None)


def _write_results(evaluation: Evaluation, out: Path, plots: bool) -> list[str]:
    """The result files written into the folder ``out``; their names."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(METRIC_FIELDS))
    writer.writeheader()
    for row in evaluation.rows():
        writer.writerow(row)
    atomic_write_text(out / "episodes.csv", buf.getvalue())
    references, timings = {}, {}
    for k, r in evaluation.references.items():
        references[str(k)], timings[str(k)] = split_wall_clock(r.to_dict())
    payload = {
        "scenario": evaluation.scenario,
        "summary": evaluation.summary(),
        "episodes": evaluation.rows(),
        "references": references,
    }
    atomic_write_text(out / "evaluation.json",
                      json.dumps(json_ready(payload), indent=2, default=json_default) + "\n")
    # How long each reference solve took, apart: it differs from run to run, the results above do not.
    atomic_write_text(out / "timings.json",
                      json.dumps(json_ready({"references": timings}), indent=2, default=json_default) + "\n")
    written = ["episodes.csv", "evaluation.json", "timings.json"]
    if plots:
        written += [p.name for p in plot_evaluation(evaluation, out)]
    return written


def plot_evaluation(evaluation: Evaluation, out_dir: str | os.PathLike, prefix: str = "",
                    episode: int = 0) -> list[Path]:
    """The paths, headings and deflections figures of one episode index of every policy."""
    from auv_current_env.render import plot_paths, plot_time_series, save_figure

    out = Path(out_dir)
    eps = [e for e in evaluation.episodes if e.episode == episode]
    if not eps:
        return []
    sc = evaluation.scenarios[episode]
    paths = {e.policy: (e.series["x"], e.series["y"]) for e in eps}
    ref = evaluation.references.get(episode)
    if ref is not None and ref.has_path:
        paths["minimum-time reference"] = (ref.x, ref.y)
    written = []
    fig = plot_paths(sc.field, sc.bounds, paths, start=sc.start, goal=sc.goal,
                     title=f"{sc.name}: navigation trajectories")
    save_figure(fig, out / f"{prefix}paths.png")
    written.append(out / f"{prefix}paths.png")
    headings = {e.policy: (e.series["t"], np.degrees(e.series["heading"])) for e in eps}
    if ref is not None and ref.has_path:
        headings["minimum-time reference"] = (ref.t, np.degrees(ref.psi))
    fig = plot_time_series(headings, ylabel="heading (deg)", title=f"{sc.name}: headings")
    save_figure(fig, out / f"{prefix}headings.png")
    written.append(out / f"{prefix}headings.png")
    fig = plot_time_series({e.policy: (e.series["t"], np.degrees(e.series["deflection"])) for e in eps},
                           ylabel="thruster deflection (deg)", title=f"{sc.name}: actuator input",
                           hlines={"±20° limit": 20.0, "": -20.0})
    save_figure(fig, out / f"{prefix}deflections.png")
    written.append(out / f"{prefix}deflections.png")
    return written
