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
import re
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from auv_current_env import checks, io
from auv_current_env.layout import REASON_GOAL, REASON_NAMES
from baselines.reachability import solver_reachable
from baselines.reproducibility import (
    CROSS_MACHINE_RTOL,
    FLOAT64_POLICY,
    RowComparison,
    compare_rows,
    relative_deviation,
)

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


#: The fixed policies a task's table always holds; a score file of one is labelled with its name.
FIXED_POLICIES = ("pn", "tracking", "optimal", "optimal-replan")

#: A learned run's label: ``<method>-s<seed>``, the method letters, digits, ``_`` and ``-`` (starting with a letter or
#: a digit), the seed a non-negative integer without leading zeros; ``<label>.json`` is its score file.
_LEARNED_LABEL = re.compile(r"(?P<method>[A-Za-z0-9][A-Za-z0-9_-]*)-s(?P<seed>0|[1-9][0-9]*)", re.ASCII)
_LABEL_RULE = ("<method>-s<seed> (e.g. dagger-s0): a method of letters, digits, '_' and '-' that is not a fixed "
               f"policy ({', '.join(FIXED_POLICIES)}) and a seed without leading zeros; the score file is "
               "<label>.json in the scores folder")


def check_label(label, *, learned: bool | None = None) -> tuple[str, int | None]:
    """``(method, seed)`` of a score-file label: a fixed policy's name (seed None; not when ``learned`` is True) or
    a learned run's ``<method>-s<seed>`` (not when ``learned`` is False) whose method is no fixed policy. Anything
    else -- a path (``../x-s0``), a fixed policy's name with a seed (``pn-s0``, whose rows the table would merge
    into PN's) -- is a ``ValueError`` naming the label and the rule."""
    what = "model label" if learned else "score file label"
    if learned is not True and label in FIXED_POLICIES:
        return label, None
    match = _LEARNED_LABEL.fullmatch(label) if isinstance(label, str) else None
    if match is None or learned is False:
        allowed = _LABEL_RULE if learned else f"one of {', '.join(FIXED_POLICIES)}, or {_LABEL_RULE}"
        raise ValueError(f"{what} {io.short_repr(label)} is not allowed: it must be {allowed}")
    method = match["method"]
    if method in FIXED_POLICIES:
        raise ValueError(f"{what} {io.short_repr(label)} names the fixed policy {method!r} as its method (the table "
                         f"would count its rows as {method}'s runs): it must be {_LABEL_RULE}")
    return method, int(match["seed"])


def _check_target(path, task: Task, meta: Mapping[str, Any] | None) -> None:
    """Refuse to write a score file at ``path`` when its folder is a file, or when a file there holds another
    task's scores or another model's (it would be lost); a file of the same task and run is flown again."""
    from pathlib import Path

    path = Path(path)
    if path.parent.exists() and not path.parent.is_dir():
        raise ValueError(f"the scores folder {str(path.parent)!r} is a file, not a folder")
    if not path.exists() and not path.is_symlink():
        return
    try:
        old = io.read_json(path, "benchmark score file")
    except ValueError as exc:
        raise ValueError(f"{exc}; it is not replaced by a new score file: remove it or write elsewhere") from None
    model = (meta or {}).get("model")
    same_model = (old.get("model") is None and model is None) or (isinstance(old.get("model"), str) and model
                                                                   and Path(old["model"]).resolve()
                                                                   == Path(model).resolve())
    if old.get("task") != task.name or not same_model:
        held = f"task {io.short_repr(old.get('task'))}" + (f", model {old['model']!r}" if old.get("model") else "")
        raise ValueError(f"score file {str(path)!r} holds the scores of {held}; writing task {task.name!r}"
                         + (f", model {model!r}" if model else "") + " there would lose them: pick another scores "
                         "folder or label, or remove the file")


def write_scores(folder, task: Task, label: str, policy: str, rows, meta: Mapping[str, Any] | None = None):
    """Write one run's test scores to ``folder/<label>.json`` atomically; ``label`` is ``<method>`` for a fixed
    policy, ``<method>-s<seed>`` for one training seed of a learned method (:func:`check_label`). A file there of
    another task or another model is not replaced (``ValueError``); the path."""
    from pathlib import Path

    check_label(label)
    path = Path(folder) / f"{label}.json"
    _check_target(path, task, meta)
    data = {"task": task.name, "label": label, "policy": policy, "test": list(task.test),
            **dict(meta or {}), "rows": list(rows)}
    io.atomic_write_text(path, json.dumps(io.json_ready(data), indent=1) + "\n")
    return path


def _real(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _check_row(row, index: int, first_seed: int) -> str | None:
    """What is wrong with score row ``index`` of a file whose first test seed is ``first_seed``, or None."""
    if not isinstance(row, dict):
        return f"must be a JSON object of {', '.join(SCORE_KEYS)}, got {io.short_repr(row)}"
    missing = [k for k in SCORE_KEYS if k not in row]
    extra = [k for k in row if k not in SCORE_KEYS]
    if missing or extra:
        return (f"has {'no ' + ', '.join(missing) if missing else ''}{'; ' if missing and extra else ''}"
                f"{'unknown key(s) ' + ', '.join(map(io.short_repr, extra)) if extra else ''} "
                f"(a row holds exactly {', '.join(SCORE_KEYS)})")
    seed, success, reason = row["seed"], row["success"], row["reason"]
    if not checks.is_integer(seed) or seed != first_seed + index:
        return f"seed must be {first_seed + index} (the test seeds in order from the first), got {io.short_repr(seed)}"
    if not isinstance(success, bool):
        return f"success must be true or false, got {io.short_repr(success)}"
    ended = [r for r in REASON_NAMES if r]
    if reason not in ended:
        return f"reason must be one of {', '.join(ended)}, got {io.short_repr(reason)}"
    if success != (reason == REASON_NAMES[REASON_GOAL]):
        return f"success {str(success).lower()} does not match reason {reason!r} (success is reason goal)"
    t_star = math.inf if row["t_star"] == "inf" else row["t_star"]
    for key, value, rule in (("time", row["time"], "a finite number of seconds > 0"),
                             ("t_star", t_star, "a number of seconds > 0 (\"inf\": unreachable)"),
                             ("energy_kj", row["energy_kj"], "a finite number of kJ >= 0"),
                             ("final_miss", row["final_miss"], "a finite number of metres >= 0")):
        ok = _real(value) and (value > 0 if key in ("time", "t_star") else value >= 0) and (
            math.isfinite(value) or key == "t_star")
        if not ok:
            return f"{key} must be {rule}, got {io.short_repr(value)}"
    ratio = row["t_ratio"]
    if not success:
        return None if ratio is None else f"t_ratio must be null for a failure (no t/t*), got {io.short_repr(ratio)}"
    if not (_real(ratio) and math.isfinite(ratio) and ratio > 0):
        return f"t_ratio must be a finite number > 0 for a success, got {io.short_repr(ratio)}"
    if not math.isfinite(t_star) or relative_deviation(ratio, row["time"] / t_star) > CROSS_MACHINE_RTOL:
        return (f"t_ratio {ratio!r} is not time / t_star = {row['time']!r} / {row['t_star']!r} (within "
                f"{CROSS_MACHINE_RTOL:g} relative)")
    return None


def check_score_file(data, path, task: Task) -> dict[str, Any]:
    """``data`` (the parsed score file ``path``) if it is a valid score file of ``task``, else a ``ValueError``
    naming the file and its first bad key or row: a JSON object with ``task`` (this task's name), ``label`` (the
    file's name without ``.json``, :func:`check_label`), ``policy`` (a string; a fixed policy's own name),
    ``test`` (the task's test range) and ``rows`` (the first 1 to all test seeds in order, each row
    exactly :data:`SCORE_KEYS`: ``success`` a bool that is ``reason == "goal"``, ``reason`` an ended episode's
    reason of :data:`auv_current_env.layout.REASON_NAMES`, ``time`` > 0 finite, ``t_star`` > 0 (``"inf"`` when
    unreachable), ``energy_kj`` and ``final_miss`` >= 0 finite, ``t_ratio`` null for a failure and, for a success,
    finite > 0 and ``time / t_star`` within :data:`~baselines.reproducibility.CROSS_MACHINE_RTOL`). Other
    top-level keys (``model``, ``note``) are the run's notes."""
    from pathlib import Path

    where = f"score file {str(path)!r}"
    for key in ("task", "label", "policy", "test", "rows"):
        if key not in data:
            raise ValueError(f"{where} has no {key!r} (a score file holds task, label, policy, test and rows)")
    if data["task"] != task.name:
        raise ValueError(f"{where} holds scores of task {io.short_repr(data['task'])}, not {task.name!r}: a scores "
                         "folder holds the files of one task")
    label = data["label"]
    if label != Path(path).stem:
        raise ValueError(f"{where}: label {io.short_repr(label)} must be the file's name, {Path(path).stem!r}")
    try:
        method, seed = check_label(label)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
    if not isinstance(data["policy"], str) or (seed is None and data["policy"] != label):
        raise ValueError(f"{where}: policy must be " + (f"{label!r} (the fixed policy's name)" if seed is None else
                                                         "the flown policy's name (a string)")
                         + f", got {io.short_repr(data['policy'])}")
    if data["test"] != list(task.test):
        raise ValueError(f"{where}: test must be the task's test range {list(task.test)}, got "
                         f"{io.short_repr(data['test'])}")
    rows = data["rows"]
    n = len(task.test_seeds)
    if not isinstance(rows, list) or not 1 <= len(rows) <= n:
        raise ValueError(f"{where}: rows must be a list of 1 to {n} score rows (one per test seed), got "
                         f"{io.short_repr(rows) if not isinstance(rows, list) else f'{len(rows)} rows'}")
    for i, row in enumerate(rows):
        problem = _check_row(row, i, task.test[0])
        if problem is not None:
            seed_note = f" (seed {row['seed']})" if isinstance(row, dict) and checks.is_integer(row.get("seed")) else ""
            raise ValueError(io.one_line(f"{where}: rows[{i}]{seed_note} {problem}", 600))
    return data


def read_scores(folder, task: Task) -> dict[str, list[dict[str, Any]]]:
    """The score files of ``task`` in ``folder`` (every ``*.json`` there), grouped by method: ``{method: [file data,
    ...]}`` (one entry per training seed for a learned method). Each file is read as a bounded regular file
    (:func:`auv_current_env.io.read_json`) and checked by :func:`check_score_file` -- a file of another task is
    an error, not left out -- and all of them must cover the same test seeds."""
    from pathlib import Path

    files = sorted(Path(folder).glob("*.json"))
    methods: dict[str, list[dict[str, Any]]] = {}
    seeds = None
    for path in files:
        data = check_score_file(io.read_json(path, "benchmark score file"), path, task)
        these = [r["seed"] for r in data["rows"]]
        if seeds is None:
            seeds = these
        elif these != seeds:
            raise ValueError(f"{path}: scores test seeds {these[:3]}... ({len(these)}), the other files of {folder} "
                             f"{seeds[:3]}... ({len(seeds)}) (every run of a table must fly the same test fields)")
        methods.setdefault(check_label(data["label"])[0], []).append(data)
    if not methods:
        raise ValueError(f"no score files of task {task.name!r} in {str(folder)!r}")
    return methods


#: The tail the tables count: the share of episodes slower than this t/t* (a failure counts as slower).
TAIL_T_RATIO = 1.3
#: The method every other one is paired with, field by field, in the tables' win rate.
PAIRED_AGAINST = "pn"


def _ratio_matrix(files: list[dict[str, Any]]) -> np.ndarray:
    """``(runs, fields)`` t/t* of one method's score files, a failure as ``inf``."""
    return np.array([[r["t_ratio"] if r["success"] else math.inf for r in f["rows"]] for f in files], dtype=float)


def method_summary(files: list[dict[str, Any]], *, reps: int = BOOTSTRAP_REPS,
                   paired: list[dict[str, Any]] | None = None) -> dict[str, Any]:
    """Success rate, IQM of t/t* with its stratified-bootstrap interval (a failure scores inf), mean and worst
    t/t* of the successes and mean energy, over every run and test field of one method; and the tail a user meets:
    the 90th percentile of t/t* over all episodes (a failure is inf: an order statistic, so it is inf when more
    than a tenth fail) and the share of episodes above :data:`TAIL_T_RATIO` (failures included). With ``paired``
    (the score files of the method to pair with, :data:`PAIRED_AGAINST`'s), the paired win rate: the share of
    runs x fields where this method is strictly faster than the paired one on the same field (arriving where it
    fails counts; both failing does not), with its stratified-bootstrap interval."""
    ratio = _ratio_matrix(files)
    success = np.array([[bool(r["success"]) for r in f["rows"]] for f in files], dtype=float)
    ok = ratio[np.isfinite(ratio)]
    energy = np.array([r["energy_kj"] for f in files for r in f["rows"] if r["success"]], dtype=float)
    point, lo, hi = stratified_bootstrap(ratio, reps=reps)
    s_point, s_lo, s_hi = stratified_bootstrap(success, statistic=lambda m: float(np.mean(m)), reps=reps)
    out = {"runs": len(files), "fields": ratio.shape[1], "success": s_point, "success_ci": (s_lo, s_hi),
           "iqm_t_ratio": point, "iqm_ci": (lo, hi),
           "mean_t_ratio": float(np.mean(ok)) if ok.size else math.nan,
           "p90_t_ratio": float(np.quantile(ratio, 0.9, method="inverted_cdf")),
           "share_above_tail": float(np.mean(ratio > TAIL_T_RATIO)),
           "worst_t_ratio": float(np.max(ok)) if ok.size else math.nan,
           "mean_energy_kj": float(np.mean(energy)) if energy.size else math.nan,
           "win_rate": None, "win_ci": None}
    if paired is not None:
        other = _ratio_matrix(paired)
        if other.shape[1] != ratio.shape[1]:
            raise ValueError(f"the paired method scores {other.shape[1]} fields, this one {ratio.shape[1]}")
        # every run of this method against the paired method's first run (a fixed law has one)
        wins = (ratio < other[0][None, :]).astype(float)
        w_point, w_lo, w_hi = stratified_bootstrap(wins, statistic=lambda m: float(np.mean(m)), reps=reps)
        out["win_rate"], out["win_ci"] = w_point, (w_lo, w_hi)
    return out


def table(folder, task: Task, *, reps: int = BOOTSTRAP_REPS) -> str:
    """The task's Markdown results table from its score files in ``folder`` (see :func:`method_summary`)."""
    methods = read_scores(folder, task)
    paired = methods.get(PAIRED_AGAINST)
    rows = []
    for method, files in methods.items():
        s = method_summary(files, reps=reps, paired=None if method == PAIRED_AGAINST else paired)
        rows.append((method, s))
    rows.sort(key=lambda r: r[1]["iqm_t_ratio"])
    lines = [f"| policy | runs | success [95 % CI] | IQM t/t* [95 % CI] | mean t/t* | p90 t/t* | > {TAIL_T_RATIO:g} | "
             f"worst t/t* | faster than {PAIRED_AGAINST.upper()} [95 % CI] | mean energy (kJ) |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for method, s in rows:
        win = ("--" if s["win_rate"] is None else
               f"{100 * s['win_rate']:.1f} % [{100 * s['win_ci'][0]:.1f}, {100 * s['win_ci'][1]:.1f}]")
        lines.append(f"| {method} | {s['runs']} | {100 * s['success']:.1f} % [{100 * s['success_ci'][0]:.1f}, "
                     f"{100 * s['success_ci'][1]:.1f}] | {s['iqm_t_ratio']:.3f} [{s['iqm_ci'][0]:.3f}, "
                     f"{s['iqm_ci'][1]:.3f}] | {s['mean_t_ratio']:.3f} | {s['p90_t_ratio']:.3f} | "
                     f"{100 * s['share_above_tail']:.1f} % | {s['worst_t_ratio']:.3f} | {win} | "
                     f"{s['mean_energy_kj']:.1f} |")
    fields = rows[0][1]["fields"]
    lines.append("")
    lines.append(f"{task.name}: {fields} test fields (seeds {task.test[0]:,} - {task.test[0] + fields - 1:,}); IQM = "
                 "interquartile mean over runs x fields, a failure counting as t/t* = inf; intervals: stratified "
                 f"bootstrap over fields and runs ({reps} replicates). Mean and worst t/t* over the successes; p90 "
                 f"and > {TAIL_T_RATIO:g} (the share of episodes slower than that) over all episodes, a failure "
                 f"counting as inf; faster than {PAIRED_AGAINST.upper()}: the share of runs x fields on which the "
                 f"policy arrives strictly sooner than {PAIRED_AGAINST.upper()} on the same field (arriving where it "
                 "fails counts, both failing does not).")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------------------------
# Running a task, and its figures
# ---------------------------------------------------------------------------------------------------------------

def run(task: Task, out, *, policies=FIXED_POLICIES, models: Mapping[str, str] | None = None,
        fields: int | None = None, progress: bool | None = None, ray_address: str | None = None) -> list:
    """Fly the fixed ``policies`` and the learned ``models`` (``{label: run folder}``, labels
    ``<method>-s<seed>``, :func:`check_label`) on ``task``'s test split and write one score file per run into
    ``out``; the paths.

    Every run flies the same test seeds with the task's env options (a model adds the options it was trained
    with, e.g. its observation), so the rows of one test seed are the same field for every policy. Before
    anything is flown: every label is checked, every model loaded, every target file checked
    (:func:`write_scores` would not replace it: another task's or model's), and a model whose run records
    another training scenario or task than ``task``'s gets a ``UserWarning``.
    """
    from pathlib import Path

    from baselines.model_policy import ModelPolicy
    from baselines.policies import make_policy

    runs = []
    for name in policies:
        check_label(name, learned=False)
        runs.append((name, make_policy(name), {}))
    for label, folder in (models or {}).items():
        check_label(label, learned=True)
        policy = ModelPolicy(folder)
        _warn_if_trained_elsewhere(label, folder, policy.config, task)
        runs.append((label, policy, {"model": str(folder)}))
    for label, _, meta in runs:
        _check_target(Path(out) / f"{label}.json", task, meta)
    written = []
    for label, policy, meta in runs:
        ev = fly(task, [policy], fields=fields, progress=progress, ray_address=ray_address)
        written.append(write_scores(out, task, label, policy.name, score_rows(ev, policy.name), meta))
    return written


def _warn_if_trained_elsewhere(label: str, folder, config, task: Task) -> None:
    """A ``UserWarning`` when the run configuration ``config`` of model ``label`` records a training scenario other
    than ``task``'s, or a benchmark task other than ``task`` (what ``ModelPolicy.check_scenario`` warns for a fixed
    scenario, for the random ones too); nothing when neither is recorded."""
    trained_task = config.extra.get("task") if isinstance(config.extra.get("task"), str) else None
    if (config.scenario is None or config.scenario == task.scenario) and trained_task in (None, task.name):
        return
    what = (f"task {trained_task!r}" + (f" (scenario {config.scenario!r})" if config.scenario else "")
            if trained_task else f"scenario {config.scenario!r}")
    warnings.warn(f"{label}: model {str(folder)!r} was trained on {what} and is scored on task {task.name!r} "
                  f"(scenario {task.scenario!r}): its scores say how it generalises, not how it does on its own task",
                  UserWarning, stacklevel=3)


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


def _models(items: list[str]) -> dict[str, str]:
    """``--model LABEL=RUN`` items as ``{label: run}``: each LABEL a learned run's (:func:`check_label`), once."""
    models: dict[str, str] = {}
    for item in items:
        label, sep, run_dir = item.partition("=")
        if not sep or not run_dir:
            raise ValueError(f"--model takes LABEL=RUN (e.g. dagger-s0=runs/re-dagger-s0), got {io.short_repr(item)}")
        check_label(label, learned=True)
        if label in models:
            raise ValueError(f"--model gives label {label!r} twice ({models[label]!r} and {run_dir!r}): each run "
                             "needs a label of its own (its score file is <label>.json)")
        models[label] = run_dir
    return models


def command(args) -> int:
    """``auv-eval benchmark``: the task's table from its score files; ``--fly`` writes them (``--fields`` and
    ``--model`` only with it), ``--check`` re-flies the fixed policies and compares."""
    from pathlib import Path

    task = task_by_name(args.task)
    folder = Path(args.scores) if args.scores else shipped_scores(task)
    if not args.fly:
        for flag, given in (("--fields", args.fields is not None), ("--model", bool(args.model))):
            if given:
                raise ValueError(f"{flag} is used only with --fly (it says what to fly): add --fly, or leave "
                                 f"{flag} out to print the table of the score files")
    models = _models(args.model)
    if args.fields is not None:
        checks.integer("--fields", args.fields, at_least=1, at_most=len(task.test_seeds))
    if args.fly or args.check is not None:
        from baselines.warmup import compile_kernels

        compile_kernels()
    if args.fly:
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
