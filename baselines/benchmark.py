"""The benchmark protocol: tasks with fixed training, validation and test seed ranges.

A task is a scenario, the env options every policy flies it with, the options a learned agent observes and acts
with, and three disjoint seed ranges: a random scenario draws its field (and start and goal) from the env's
``reset(seed=...)``, a fixed one its start jitter. Training draws only from ``train``, model selection only from
``validation``, and the published scores come only from ``test``; the guidance laws, the optimum and every learned
agent are scored on exactly the same test seeds. ``docs/benchmark.md`` is the protocol in prose.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from auv_current_env import checks, io
from baselines.reachability import solver_reachable
from baselines.reproducibility import FLOAT64_POLICY, RowComparison, compare_rows

GENERIC_ENV_ID = "auv_current_env/R2D4-v0"
TRAIN_SEEDS_PER_RUN = 100_000   # training run s draws its fields from seeds [s * 100 000, (s + 1) * 100 000)


def run_seed_block(run_seed: int, first: int = 0) -> range:
    """The env seeds training run ``run_seed`` draws from: ``TRAIN_SEEDS_PER_RUN`` of them from
    ``first + run_seed * TRAIN_SEEDS_PER_RUN``, a block no other run seed uses."""
    lo = int(first) + int(run_seed) * TRAIN_SEEDS_PER_RUN
    return range(lo, lo + TRAIN_SEEDS_PER_RUN)


@dataclass(frozen=True)
class Task:
    """One benchmark task (see the module docstring). Seed ranges are half-open ``(first, stop)``."""

    name: str
    scenario: str
    description: str
    train: tuple[int, int]
    validation: tuple[int, int]
    test: tuple[int, int]
    randomized: bool
    eval_env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    agent_env_kwargs: Mapping[str, Any] = field(default_factory=dict)

    @property
    def env_id(self) -> str:
        return GENERIC_ENV_ID

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """The env options of a learned agent's training env: the task's, then the agent's observation/action."""
        return {"scenario": self.scenario, **_plain(self.eval_env_kwargs), **self.agent_env_kwargs}

    @property
    def eval_options(self) -> dict[str, Any]:
        """The env options every policy flies the task with (as ``gymnasium.make`` takes them)."""
        return _plain(self.eval_env_kwargs)

    @property
    def validation_seeds(self) -> range:
        return range(*self.validation)

    @property
    def test_seeds(self) -> range:
        return range(*self.test)

    def train_seeds(self, run_seed: int) -> range:
        """The training seeds of run ``run_seed``: a block of the train range no other run uses."""
        block = run_seed_block(run_seed, self.train[0])
        if run_seed < 0 or block.stop > self.train[1]:
            raise ValueError(f"run seed must be in [0, {(self.train[1] - self.train[0]) // TRAIN_SEEDS_PER_RUN}) "
                             f"for task {self.name!r}, got {run_seed!r}")
        return block


def _plain(options: Mapping[str, Any]) -> dict[str, Any]:
    """``options`` with nested read-only mappings made dicts (gymnasium.make and the env's checks want dicts)."""
    return {k: _plain(v) if isinstance(v, Mapping) else v for k, v in options.items()}


_AGENT = MappingProxyType({"action_mode": "heading-los", "control_period": 10.0, "current_patch": 5,
                           "patch_spacing": 100.0})

TASKS: dict[str, Task] = {
    "vortex-pair-3": Task(
        "vortex-pair-3", "vortex-pair-3",
        "Table V case 3 (two vortical sources close in), start jittered by 25 m (std) at every reset",
        train=(0, 1_000_000), validation=(1_000_000, 1_000_050), test=(2_000_000, 2_000_200), randomized=False,
        eval_env_kwargs=MappingProxyType({"start_position_noise": 25.0}),
        agent_env_kwargs=MappingProxyType({"action_mode": "heading-los", "control_period": 30.0})),
    "random-eddies": Task(
        "random-eddies", "random-eddies",
        "a new field of 3-8 random eddies (peak current 70 % of the vehicle's speed), start and goal per reset",
        train=(0, 1_000_000), validation=(1_000_000, 1_000_050), test=(2_000_000, 2_000_200), randomized=True,
        agent_env_kwargs=_AGENT),
    "random-eddies-strong": Task(
        "random-eddies-strong", "random-eddies-strong",
        "random eddies whose cores reach 1.2-1.5 x the vehicle's speed; draws the solver cannot finish are redrawn",
        train=(0, 1_000_000), validation=(1_000_000, 1_000_050), test=(2_000_000, 2_000_200), randomized=True,
        eval_env_kwargs=MappingProxyType({"scenario_options": MappingProxyType({"accept": solver_reachable})}),
        agent_env_kwargs=_AGENT),
    "ocean-sample": Task(
        "ocean-sample", "ocean-sample-random",
        "the shipped ocean-model sample (coastal jet, eddy, tide, headland) with a random start and goal on water; "
        "running aground is a failure",
        train=(0, 1_000_000), validation=(1_000_000, 1_000_050), test=(2_000_000, 2_000_200), randomized=True,
        eval_env_kwargs=MappingProxyType({"scenario_options": MappingProxyType({"accept": solver_reachable})}),
        agent_env_kwargs=_AGENT),
}


def task_by_name(name: str) -> Task:
    if name not in TASKS:
        raise io.unknown_name_error(name, list(TASKS), "benchmark task")
    return TASKS[name]


# ---------------------------------------------------------------------------------------------------------------
# Statistics (Agarwal et al., 2021, "Deep reinforcement learning at the edge of the statistical precipice")
# ---------------------------------------------------------------------------------------------------------------

CONFIDENCE = 0.95
BOOTSTRAP_REPS = 2000


def iqm(scores) -> float:
    """Interquartile mean: the mean of the middle half of all ``scores`` pooled (the best and the worst quarter
    dropped; with ``n`` scores, ``n // 4`` from each end, as ``scipy.stats.trim_mean(scores, 0.25)``). A failed
    episode scores ``inf``: the IQM stays finite while at most a quarter of the episodes fail."""
    from scipy.stats import trim_mean

    flat = np.sort(np.ravel(np.asarray(scores, dtype=float)))
    if flat.size == 0:
        return math.nan
    return float(trim_mean(flat, 0.25))


def stratified_bootstrap(scores, statistic=iqm, *, reps: int = BOOTSTRAP_REPS, confidence: float = CONFIDENCE,
                         seed: int = 0) -> tuple[float, float, float]:
    """Point estimate and percentile interval of ``statistic`` over a ``(runs, fields)`` score matrix.

    Each bootstrap replicate draws the test fields with replacement and then, for every drawn field (the
    stratum), the runs with replacement among that field's scores, so the interval covers both the spread
    over training seeds and the finite test set; with one run (a deterministic guidance law) it is the
    bootstrap over fields alone. Seeded: the same matrix gives the same interval.
    """
    s = np.asarray(scores, dtype=float)
    if s.ndim == 1:
        s = s[None, :]
    if s.ndim != 2 or s.size == 0:
        raise ValueError(f"scores must be a non-empty (runs, fields) matrix, got shape {np.shape(scores)}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    runs, fields = s.shape
    rng = np.random.default_rng(seed)
    estimates = np.empty(reps)
    for k in range(reps):
        f = rng.integers(0, fields, size=fields)
        r = rng.integers(0, runs, size=(runs, fields))
        estimates[k] = statistic(s[r, f[None, :]])
    # "inverted_cdf": an order statistic, never an interpolation (which would make inf - inf = nan when more
    # than a quarter of a replicate's episodes failed and its IQM is inf)
    alpha = 0.5 * (1.0 - confidence)
    lo, hi = np.quantile(estimates, [alpha, 1.0 - alpha], method="inverted_cdf")
    return statistic(s), float(lo), float(hi)


def rank_key(row: Mapping[str, Any]) -> tuple[float, float]:
    """The order of evaluations of one policy, the larger key the better: the higher ``success_rate`` first,
    then the lower ``mean_t_ratio``; a missing or non-finite mean t/t* (no success, or no finite t*) ranks below
    every finite one, and two such rows of equal success tie. It chooses the best model of ``auv-train``
    (``agents.callbacks``), of a sweep (``agents.sweep.tune_score``) and of an imitation run
    (``agents.imitate``)."""
    ratio = row.get("mean_t_ratio")
    ratio = float(ratio) if ratio is not None and math.isfinite(ratio) else math.inf
    return float(row["success_rate"]), -ratio


# ---------------------------------------------------------------------------------------------------------------
# Scores: flying a task's test split, the per-run files, the table
# ---------------------------------------------------------------------------------------------------------------

SCORE_KEYS = ("seed", "success", "reason", "time", "t_star", "t_ratio", "energy_kj", "final_miss")


def fly(task: Task, policies, *, fields: int | None = None, progress: bool | None = None,
        ray_address: str | None = None):
    """Fly ``policies`` (names or :class:`~baselines.policies.Policy` objects) on the first ``fields`` test seeds of
    ``task`` (all of them by default) with the task's env options; the :class:`~baselines.evaluate.Evaluation`."""
    from baselines.evaluate import evaluate

    n = len(task.test_seeds)
    if fields is None:
        fields = n
    fields = checks.integer("fields", fields, at_least=1, at_most=n)   # n: the size of the task's test split
    return evaluate(task.scenario, policies, episodes=fields, seed=task.test[0], env_kwargs=task.eval_options,
                    progress=progress, ray_address=ray_address)


def score_rows(evaluation, policy: str) -> list[dict[str, Any]]:
    """The per-episode scores of ``policy`` in ``evaluation``, one row per test seed."""
    rows = [{k: getattr(e, k) for k in SCORE_KEYS} for e in evaluation.episodes if e.policy == policy]
    if not rows:
        raise ValueError(f"policy {policy!r} is not in the evaluation (it has "
                         f"{sorted({e.policy for e in evaluation.episodes})})")
    return rows


def write_scores(folder, task: Task, label: str, policy: str, rows, meta: Mapping[str, Any] | None = None):
    """Write one run's test scores to ``folder/<label>.json`` atomically; ``label`` is ``<method>`` for a fixed
    policy, ``<method>-s<seed>`` for one training seed of a learned method."""
    from pathlib import Path

    path = Path(folder) / f"{label}.json"
    data = {"task": task.name, "label": label, "policy": policy, "test": list(task.test),
            **dict(meta or {}), "rows": list(rows)}
    io.atomic_write_text(path, json.dumps(io.json_ready(data), indent=1) + "\n")
    return path


def _method(label: str) -> tuple[str, int | None]:
    head, sep, tail = label.rpartition("-s")
    return (head, int(tail)) if sep and tail.isdigit() else (label, None)


def read_scores(folder, task: Task) -> dict[str, list[dict[str, Any]]]:
    """The score files of ``task`` in ``folder``, grouped by method: ``{method: [file data, ...]}`` (one entry per
    training seed for a learned method), every file checked to cover the same test seeds."""
    from pathlib import Path

    files = sorted(Path(folder).glob("*.json"))
    methods: dict[str, list[dict[str, Any]]] = {}
    seeds = None
    for path in files:
        data = io.read_json(path, "benchmark score file")
        if data.get("task") != task.name or "rows" not in data:
            continue
        these = [int(r["seed"]) for r in data["rows"]]
        if seeds is None:
            seeds = these
        elif these != seeds:
            raise ValueError(f"{path}: scores test seeds {these[:3]}..., the other files of {folder} "
                             f"{seeds[:3]}... (every run of a table must fly the same test fields)")
        methods.setdefault(_method(data["label"])[0], []).append(data)
    if not methods:
        raise ValueError(f"no score files of task {task.name!r} in {str(folder)!r}")
    return methods


def method_summary(files: list[dict[str, Any]], *, reps: int = BOOTSTRAP_REPS) -> dict[str, Any]:
    """Success rate, IQM of t/t* with its stratified-bootstrap interval (a failure scores inf), mean and worst
    t/t* of the successes and mean energy, over every run and test field of one method."""
    ratio = np.array([[r["t_ratio"] if r["success"] else math.inf for r in f["rows"]] for f in files], dtype=float)
    success = np.array([[bool(r["success"]) for r in f["rows"]] for f in files], dtype=float)
    ok = ratio[np.isfinite(ratio)]
    energy = np.array([r["energy_kj"] for f in files for r in f["rows"] if r["success"]], dtype=float)
    point, lo, hi = stratified_bootstrap(ratio, reps=reps)
    s_point, s_lo, s_hi = stratified_bootstrap(success, statistic=lambda m: float(np.mean(m)), reps=reps)
    return {"runs": len(files), "fields": ratio.shape[1], "success": s_point, "success_ci": (s_lo, s_hi),
            "iqm_t_ratio": point, "iqm_ci": (lo, hi),
            "mean_t_ratio": float(np.mean(ok)) if ok.size else math.nan,
            "worst_t_ratio": float(np.max(ok)) if ok.size else math.nan,
            "mean_energy_kj": float(np.mean(energy)) if energy.size else math.nan}


def table(folder, task: Task, *, reps: int = BOOTSTRAP_REPS) -> str:
    """The task's Markdown results table from its score files in ``folder`` (see :func:`method_summary`)."""
    rows = []
    for method, files in read_scores(folder, task).items():
        s = method_summary(files, reps=reps)
        rows.append((method, s))
    rows.sort(key=lambda r: r[1]["iqm_t_ratio"])
    lines = ["| policy | runs | success [95 % CI] | IQM t/t* [95 % CI] | mean t/t* | worst t/t* | mean energy (kJ) |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    for method, s in rows:
        lines.append(f"| {method} | {s['runs']} | {100 * s['success']:.1f} % [{100 * s['success_ci'][0]:.1f}, "
                     f"{100 * s['success_ci'][1]:.1f}] | {s['iqm_t_ratio']:.3f} [{s['iqm_ci'][0]:.3f}, "
                     f"{s['iqm_ci'][1]:.3f}] | {s['mean_t_ratio']:.3f} | {s['worst_t_ratio']:.3f} | "
                     f"{s['mean_energy_kj']:.1f} |")
    fields = rows[0][1]["fields"]
    lines.append("")
    lines.append(f"{task.name}: {fields} test fields (seeds {task.test[0]:,} - {task.test[0] + fields - 1:,}); IQM = "
                 "interquartile mean over runs x fields, a failure counting as t/t* = inf; intervals: stratified "
                 f"bootstrap over fields and runs ({reps} replicates). Mean and worst t/t* over the successes.")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------------------------
# Running a task, and its figures
# ---------------------------------------------------------------------------------------------------------------

FIXED_POLICIES = ("pn", "tracking", "optimal", "optimal-replan")


def run(task: Task, out, *, policies=FIXED_POLICIES, models: Mapping[str, str] | None = None,
        fields: int | None = None, progress: bool | None = None, ray_address: str | None = None) -> list:
    """Fly the fixed ``policies`` and the learned ``models`` (``{label: run folder}``, labels
    ``<method>-s<seed>``) on ``task``'s test split and write one score file per run into ``out``; the paths.

    Every run flies the same test seeds with the task's env options (a model adds the options it was trained
    with, e.g. its observation), so the rows of one test seed are the same field for every policy.
    """
    from baselines.model_policy import ModelPolicy
    from baselines.policies import make_policy

    written = []
    runs = [(name, make_policy(name), {}) for name in policies]
    for label, folder in (models or {}).items():
        if _method(label)[1] is None:
            raise ValueError(f"model label {label!r} must end in -s<seed> (e.g. dagger-s0): the table groups a "
                             "learned method's training seeds")
        runs.append((label, ModelPolicy(folder), {"model": str(folder)}))
    for label, policy, meta in runs:
        ev = fly(task, [policy], fields=fields, progress=progress, ray_address=ray_address)
        written.append(write_scores(out, task, label, policy.name, score_rows(ev, policy.name), meta))
    return written


def plot_distribution(folder, task: Task, path) -> None:
    """The empirical distribution of t/t* per method (every run and field pooled; failures at the right edge)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from auv_current_env.render import save_figure

    fig, ax = plt.subplots(figsize=(7.0, 4.2))
    for method, files in read_scores(folder, task).items():
        r = np.sort([row["t_ratio"] if row["success"] else math.inf for f in files for row in f["rows"]])
        finite = r[np.isfinite(r)]
        y = np.arange(1, r.size + 1) / r.size
        ax.step(finite, y[:finite.size], where="post", label=f"{method} ({len(files)} run{'s' * (len(files) > 1)})")
    ax.set_xlabel("t / t*  (time over the minimum time of the same field)")
    ax.set_ylabel("share of test episodes at or below")
    ax.set_title(f"{task.name}: distribution of t/t* on the test split")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    save_figure(fig, path)


def curve_bands(runs: list[tuple[Any, Any]]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(x, median, 25th percentile, 75th percentile)`` over the seeds' curves ``[(x, y), ...]``, on the first
    seed's x cut to the shortest curve; a point missing in a seed (NaN) is left out of that point's statistics."""
    if not runs:
        raise ValueError("runs must hold at least one (x, y) curve")
    n = min(len(x) for x, _ in runs)
    x = np.asarray(runs[0][0][:n], dtype=float)
    for other, _ in runs[1:]:
        if not np.array_equal(np.asarray(other[:n], dtype=float), x):
            raise ValueError("every seed's curve must be evaluated at the same x")
    ys = np.array([np.asarray(y[:n], dtype=float) for _, y in runs])
    lo, med, hi = np.nanpercentile(ys, [25, 50, 75], axis=0)
    return x, med, lo, hi


def plot_learning_curves(curves: Mapping[str, list[tuple[np.ndarray, np.ndarray]]], path, *, ylabel: str,
                         title: str, xlabel: str = "environment steps") -> None:
    """Learning curves of learned methods: the median over training seeds and the band between the seeds'
    25th and 75th percentiles (``curves``: ``{method: [(x, y) per seed]}``, x shared by a method's seeds)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from auv_current_env.render import save_figure

    fig, ax = plt.subplots(figsize=(7.0, 4.2))
    for method, runs in curves.items():
        x, med, lo, hi = curve_bands(runs)
        line, = ax.plot(x, med, marker="o", label=f"{method}: median of {len(runs)} seeds")
        ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.25, linewidth=0,
                        label="25th-75th percentile of the seeds")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, path)


# ---------------------------------------------------------------------------------------------------------------
# The shipped score files, and reproducing them
# ---------------------------------------------------------------------------------------------------------------

def shipped_scores(task: Task):
    """The folder of ``task``'s shipped score files (package data ``baselines/scores/<task>/``)."""
    from pathlib import Path

    return Path(__file__).resolve().parent / "scores" / task.name


def check_against(folder, task: Task, fields: int, *, progress: bool | None = None) -> RowComparison:
    """Re-fly the fixed policies whose score files are in ``folder`` on the first ``fields`` test seeds and compare
    with the files by the cross-machine rule (:func:`baselines.reproducibility.compare_rows`: seed, success and
    reason equal, every number within :data:`~baselines.reproducibility.FLOAT64_POLICY`'s tolerance); the
    comparison over all of them, with the largest deviation of each number."""
    results = []
    for method, files in read_scores(folder, task).items():
        if method not in FIXED_POLICIES:
            continue
        ev = fly(task, [method], fields=fields, progress=progress)
        new = json.loads(json.dumps(io.json_ready(score_rows(ev, method))))
        results.append(compare_rows(files[0]["rows"][:fields], new, FLOAT64_POLICY, label=method))
    return RowComparison.merge(results, FLOAT64_POLICY)


def add_arguments(parser) -> None:
    """The ``auv-eval benchmark`` options."""
    parser.add_argument("--task", required=True, help=f"one of {', '.join(TASKS)}")
    parser.add_argument("--scores", default=None,
                        help="folder of score files (default: the shipped ones, baselines/scores/<task>)")
    parser.add_argument("--fly", action="store_true",
                        help="fly the fixed policies (and --model runs) on the test split and write score files")
    parser.add_argument("--check", type=int, default=None, metavar="N",
                        help="re-fly the fixed policies on the first N test fields and compare with the score files "
                             "(seed, success and reason equal, numbers within the cross-machine tolerance)")
    parser.add_argument("--fields", type=int, default=None, help="with --fly: the first N test fields only")
    parser.add_argument("--model", action="append", default=[], metavar="LABEL=RUN",
                        help="with --fly: a learned run to score, LABEL = <method>-s<seed> (repeatable)")
    parser.add_argument("--figures", default=None, metavar="DIR", help="also draw the t/t* distribution there")


def command(args) -> int:
    """``auv-eval benchmark``: the task's table from its score files; ``--fly`` writes them, ``--check``
    re-flies the fixed policies and compares."""
    from pathlib import Path

    task = task_by_name(args.task)
    folder = Path(args.scores) if args.scores else shipped_scores(task)
    if args.fly:
        models = {}
        for item in args.model:
            label, sep, run_dir = item.partition("=")
            if not sep or not run_dir:
                raise ValueError(f"--model takes LABEL=RUN (e.g. dagger-s0=runs/re-dagger-s0), got {item!r}")
            models[label] = run_dir
        for path in run(task, folder, models=models, fields=args.fields):
            print(f"wrote {path}")
    if args.check is not None:
        result = check_against(folder, task, args.check)
        for p in result.problems:
            print(p)
        verdict = ("reproduce the score files" if result.ok
                   else f"differ from the score files (values outside the tolerance: {len(result.problems)})")
        print(f"{task.name}: the fixed policies' first {args.check} test fields {verdict} ({result.summary()})")
        if not result.ok:
            return 1
    print(table(folder, task))
    if args.figures:
        path = Path(args.figures) / f"{task.name}-t-ratio.png"
        plot_distribution(folder, task, path)
        print(f"figure: {path}")
    return 0
