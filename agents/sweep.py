"""``auv-sweep``: hyperparameter and seed sweeps of ``auv-train`` runs on Ray Tune, with node failures survived.

::

    auv-sweep --algo ppo --env auv_current_env/R2D4-VortexPair3-v0 --seeds 0 1 2 \\
              [--grid KEY=V1,V2 ...] [--choice KEY=V1,V2 ...] [--uniform KEY=LO,HI ...] [--loguniform KEY=LO,HI ...]
              [--num-samples K] [--search-seed S] [--hyperparams FILE] [-n/--timesteps N] [--n-envs N]
              [--env-kwargs k=v ...] [--eval-freq N] [--eval-episodes N] [--eval-seed N] [--save-freq N]
              [--asha] [--max-failures N] [--cpus-per-trial C] [--max-concurrent N]
              [--address ADDR] [--storage PATH|URI] [--name NAME] [--out DIR]
    auv-sweep --restore EXPERIMENT [--address ADDR] [--out DIR]

A *configuration* is one set of hyperparameters laid over the file's entry for the env id (``--grid`` keys
crossed; with random keys, ``--num-samples`` draws per grid point, made here from ``--search-seed`` so that
every configuration is flown with every seed); a *trial* is one configuration with one seed. Each trial is
today's ``auv-train`` run (:mod:`agents.train`: the same run folder, the same evaluation against the
minimum-time reference), in a child process of its Tune actor so that its signal handling works as on the
command line. After every evaluation the run writes a checkpoint and reports to Tune ``timesteps``,
``success_rate``, ``mean_t_ratio`` (and the rest of the evaluation row) with the whole run folder as the Tune
checkpoint; ``score`` (:func:`tune_score`) is the scalar that ASHA (``--asha``) and the best-run choice rank by.

Where things go: Tune keeps its experiment, one folder per trial and its checkpoints (the run folders) in
``--storage`` (a path every node sees, or a ``s3://`` / ``gs://`` URI; default ``./sweeps``) under ``--name``.
A trial whose node dies is started again on another node from its last checkpoint (``--max-failures``, Tune's
``FailureConfig``) and its step count runs on; a sweep whose driver died continues with ``--restore
STORAGE/NAME``, keeping its finished trials. At the end ``--out`` (default: the experiment folder when it is a
local path) gets ``summary.md`` / ``summary.json`` -- per configuration, across seeds, the mean, the
interquartile mean and a 95 % bootstrap interval of the mean of the final evaluation's success rate and mean t/t*
(:func:`aggregate`) -- and ``best-run/``, the run folder of the best trial, ready for
``auv-eval evaluate ... --policies model:OUT/best-run``.

Ray: ``--address`` (or ``RAY_ADDRESS``) joins an existing cluster; without either, ``ray.init()`` starts one on
this machine. Restoring and loading checkpoints unpickles code: use only storage you trust.
"""

from __future__ import annotations

import argparse
import ast
import itertools
import json
import math
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.config import ALGOS, int_at_least
from auv_current_env import checks
from baselines.benchmark import BOOTSTRAP_REPS, iqm, rank_key, stratified_bootstrap

__all__ = ["main", "build_parser", "parse_values", "configurations", "tune_score", "aggregate", "summary_markdown",
           "SweepError"]

SCORE_T_RATIO_CAP = 10.0     # t/t* above this (or none: no success) counts as this in tune_score
METRIC = "score"


class SweepError(ValueError):
    """A bad sweep command line (reported before any trial starts)."""


def _checked(check, name: str, value, **bounds):
    """``check(name, value, **bounds)``, one of :mod:`auv_current_env.checks`, its ValueError a :class:`SweepError`."""
    try:
        return check(name, value, **bounds)
    except ValueError as exc:
        raise SweepError(str(exc)) from None


# -- the search space -----------------------------------------------------------------------------------------
def parse_values(item: str, flag: str) -> tuple[str, list[Any]]:
    """``"learning_rate=3e-4,1e-3"`` -> ``("learning_rate", [0.0003, 0.001])``.

    Values are Python literals read with :func:`ast.literal_eval` (lists and dicts may hold commas:
    ``net_arch=[64,64],[32,32]``); if the whole list is not literal, the comma-separated words are strings.
    """
    if "=" not in item:
        raise SweepError(f"{flag} entries must look like KEY=V1,V2,..., got {item!r}")
    key, raw = (part.strip() for part in item.split("=", 1))
    if not key.isidentifier():
        raise SweepError(f"{flag}: the key must be a hyperparameter name, got {key!r}")
    try:
        values = ast.literal_eval(f"[{raw}]")
    except (ValueError, SyntaxError):
        values = [v.strip() for v in raw.split(",")]
    if not values or any(v == "" for v in values):
        raise SweepError(f"{flag} {key}: give at least one value, got {raw!r}")
    return key, list(values)


def _bounds(item: str, flag: str) -> tuple[str, float, float]:
    key, values = parse_values(item, flag)
    if len(values) != 2 or not all(checks.is_real(v) for v in values):
        raise SweepError(f"{flag} {key}: give two numbers LO,HI, got {values!r}")
    low, high = float(values[0]), float(values[1])
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise SweepError(f"{flag} {key}: LO must be below HI (both finite), got {low!r}, {high!r}")
    if flag == "--loguniform" and low <= 0:
        raise SweepError(f"{flag} {key}: LO must be positive, got {low!r}")
    return key, low, high


def configurations(grid: Mapping[str, Sequence[Any]], choice: Mapping[str, Sequence[Any]] = (),
                   uniform: Mapping[str, tuple[float, float]] = (), loguniform: Mapping[str, tuple[float, float]] = (),
                   num_samples: int = 1, seed: int = 0) -> list[dict[str, Any]]:
    """The configurations of a sweep: every combination of the ``grid`` values, crossed with ``num_samples``
    draws of the random keys (uniform among ``choice`` values, uniform / log-uniform between bounds), drawn
    with ``numpy.random.default_rng(seed)``. Without random keys ``num_samples`` must be 1."""
    choice, uniform, loguniform = dict(choice), dict(uniform), dict(loguniform)
    keys = [*grid, *choice, *uniform, *loguniform]
    repeated = sorted({k for k in keys if keys.count(k) > 1})
    if repeated:
        raise SweepError(f"each hyperparameter may be swept once; repeated: {', '.join(repeated)}")
    random_keys = bool(choice or uniform or loguniform)
    _checked(checks.integer, "--num-samples", num_samples, at_least=1)
    if num_samples > 1 and not random_keys:
        raise SweepError("--num-samples > 1 needs a random key (--choice, --uniform or --loguniform); a grid "
                         "is enumerated once")
    rng = np.random.default_rng(seed)
    out = []
    for values in itertools.product(*grid.values()):
        for _ in range(num_samples):
            config = dict(zip(grid, values, strict=True))
            for key, options in choice.items():
                config[key] = options[int(rng.integers(len(options)))]
            for key, (low, high) in uniform.items():
                config[key] = float(rng.uniform(low, high))
            for key, (low, high) in loguniform.items():
                config[key] = float(np.exp(rng.uniform(np.log(low), np.log(high))))
            out.append(config)
    return out


def tune_score(row: Mapping[str, Any]) -> float:
    """:func:`baselines.benchmark.rank_key` as the one number Tune ranks by: ``success_rate - 1e-4 * min(mean
    t/t*, 10)`` (no finite t/t*: counted as 10). It orders rows as ``rank_key`` does for evaluations of up to 999
    episodes whose t/t* lie below 10."""
    success, neg_ratio = rank_key(row)
    return success - 1e-4 * min(-neg_ratio, SCORE_T_RATIO_CAP)


# -- statistics across seeds ----------------------------------------------------------------------------------
def _stats(values: Sequence[float]) -> dict[str, Any]:
    """Count, mean, IQM and the bootstrap interval of the mean of the finite ``values`` (one per seed): the
    benchmark's :func:`baselines.benchmark.stratified_bootstrap` with the seeds as its runs."""
    finite = [float(v) for v in values if v is not None and math.isfinite(v)]
    if not finite:
        return {"n": 0, "mean": math.nan, "iqm": math.nan, "ci_low": math.nan, "ci_high": math.nan}
    _, low, high = stratified_bootstrap(np.array(finite)[:, None], np.mean)
    return {"n": len(finite), "mean": float(np.mean(finite)), "iqm": iqm(finite), "ci_low": low, "ci_high": high}


def _stopped_early(final: Mapping[str, Any]) -> bool:
    budget = final.get("budget_timesteps")
    return budget is not None and int(final["timesteps"]) < int(budget)


def aggregate(trials: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per configuration (trials grouped by ``config_id``, in order): its hyperparameters, its seeds, and the
    mean, IQM and 95 % bootstrap interval across seeds of the final ``success_rate`` and ``mean_t_ratio``.

    A trial is a mapping with ``config_id``, ``hyperparameters``, ``seed`` and ``final`` (its last evaluation
    row, or None when it failed). A trial that ASHA stopped early (its last row's ``timesteps`` below its
    ``budget_timesteps``) is listed in ``stopped_seeds`` and left out of the statistics: its last evaluation is
    at a smaller budget. t/t* counts the seeds that had one (``t_ratio.n``).
    """
    rows: dict[int, dict[str, Any]] = {}
    for trial in trials:
        row = rows.setdefault(int(trial["config_id"]), {"config_id": int(trial["config_id"]),
                                                        "hyperparameters": dict(trial["hyperparameters"]),
                                                        "seeds": [], "failed_seeds": [], "stopped_seeds": [],
                                                        "success": [], "ratio": []})
        final = trial.get("final")
        if final is None:
            row["failed_seeds"].append(trial["seed"])
            continue
        if _stopped_early(final):
            row["stopped_seeds"].append(trial["seed"])
            continue
        row["seeds"].append(trial["seed"])
        row["success"].append(final["success_rate"])
        row["ratio"].append(final.get("mean_t_ratio"))
    out = []
    for config_id in sorted(rows):
        row = rows[config_id]
        out.append({"config_id": config_id, "hyperparameters": row["hyperparameters"], "seeds": row["seeds"],
                    "failed_seeds": row["failed_seeds"], "stopped_seeds": row["stopped_seeds"],
                    "success_rate": _stats(row.pop("success")),
                    "t_ratio": _stats(row.pop("ratio"))})
    return out


def _fmt(value: float, digits: int) -> str:
    return "–" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def _counted(n: int, of: int) -> str:
    return "" if n == of else f" ({n} of {of} seeds)"


def summary_markdown(rows: Sequence[Mapping[str, Any]], best: Mapping[str, Any] | None = None) -> str:
    """The per-configuration table as Markdown (success in %, t/t* to three places)."""
    lines = ["| config | hyperparameters | seeds | success mean | success IQM | success 95 % CI | t/t* mean | "
             "t/t* IQM | t/t* 95 % CI |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        s, t = r["success_rate"], r["t_ratio"]
        hp = ", ".join(f"{k}={v!r}" for k, v in r["hyperparameters"].items()) or "(the file's)"
        seeds = ((",".join(str(x) for x in r["seeds"]) or "none")
                 + (f" (failed: {r['failed_seeds']})" if r["failed_seeds"] else "")
                 + (f" (stopped early: {r['stopped_seeds']})" if r["stopped_seeds"] else ""))
        lines.append(f"| {r['config_id']} | {hp} | {seeds} | {_fmt(100 * s['mean'], 0)} % | "
                     f"{_fmt(100 * s['iqm'], 0)} % | [{_fmt(100 * s['ci_low'], 0)}, {_fmt(100 * s['ci_high'], 0)}] % "
                     f"| {_fmt(t['mean'], 3)} | {_fmt(t['iqm'], 3)} | [{_fmt(t['ci_low'], 3)}, {_fmt(t['ci_high'], 3)}]"
                     f"{_counted(t['n'], len(r['seeds']))} |")
    notes = ["Final evaluation of each trial that trained to its budget (trials stopped early by ASHA are listed, "
             "not counted); IQM = mean of the middle half; the interval is a percentile bootstrap of the mean across "
             f"seeds ({BOOTSTRAP_REPS} resamples)."]
    if best is not None:
        notes.append(f"Best run: trial {best['trial_id']} (config {best['config_id']}, seed {best['seed']}), "
                     f"best evaluation score {best['score']:.4f}; its run folder: `{best['folder']}` "
                     f"(auv-eval evaluate --scenario ... --policies model:{best['folder']}).")
    return "\n".join(lines) + "\n\n" + "\n".join(notes) + "\n"


# -- one trial --------------------------------------------------------------------------------------------------
def _die_with_parent() -> None:
    """Linux: this process gets SIGKILL when its parent (the trial's Tune actor) dies, as with its node."""
    import contextlib
    import ctypes
    import signal

    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, int(signal.SIGKILL))   # PR_SET_PDEATHSIG


def _train_process(argv: list[str], conn) -> None:
    """The child process of a trial: ``auv-train`` with ``argv``, each evaluation sent to the parent, which
    answers once it has reported it (the run folder holds still meanwhile)."""
    _die_with_parent()
    from agents.run_folder import TrainingSetupError, latest_checkpoint
    from agents.run_setup import build_parser, prepare
    from agents.train import run as train_run

    try:
        setup = prepare(build_parser().parse_args(argv), argv)
    except TrainingSetupError as exc:
        conn.send(("error", f"auv-train: {exc}"))
        return
    start = latest_checkpoint(setup.run) if setup.checkpoint is not None else None
    start_steps = int(start.name) if start is not None else 0
    # auv-train counts a resume in the state of the checkpoint it writes next
    resumes = 0 if start is None else int(json.loads((start / "state.json").read_text()).get("resumes", 0)) + 1

    def on_evaluation(row: dict[str, Any], checkpoint: Path) -> None:
        conn.send(("evaluation", {**row, "start_timesteps": start_steps, "checkpoint_steps": int(checkpoint.name),
                                  "resumes": resumes, "budget_timesteps": int(setup.config.timesteps)}))
        conn.recv()

    status = train_run(setup, on_evaluation=on_evaluation)
    conn.send(("done", status))


#: The file of a Tune checkpoint (a run-folder snapshot) that holds the evaluation row reported with it.
REPORTED_FILE = "sweep-reported.json"


def _snapshot(run: Path, folder: Path, reported: Mapping[str, Any] | None = None) -> Path:
    """A copy of the run folder (without TensorBoard events) to hand to Tune as the checkpoint, with the row
    ``reported`` with it in :data:`REPORTED_FILE` (so that a trial restored from it knows its last evaluation)."""
    from auv_current_env.io import atomic_write_text, json_ready

    target = folder / "run"
    shutil.copytree(run, target, ignore=shutil.ignore_patterns("tb", ".tmp-*", REPORTED_FILE))
    if reported is not None:
        atomic_write_text(target / REPORTED_FILE, json.dumps(json_ready(dict(reported))) + "\n")
    return target


def restored_evaluation(run: Path) -> dict[str, Any] | None:
    """The last evaluation a trial reported before it was lost, read from the run folder restored from its Tune
    checkpoint (:data:`REPORTED_FILE`); None for a fresh trial or a checkpoint without it.

    The recovery of a node lost after a trial's last evaluation depends on it: the resumed ``auv-train`` then has
    no evaluation left to run (at its budget it has nothing to train, or it trains the last steps after the last
    evaluation step), and without this row the trial had nothing to report as final and failed on every retry."""
    from auv_current_env.io import read_json

    path = run / REPORTED_FILE
    if not path.is_file():
        return None
    row = read_json(path, "the sweep's last reported evaluation")
    return {**row, "final": False}


def _final_row(status, exitcode, last: Mapping[str, Any] | None, run: Path) -> dict[str, Any]:
    """The row a trial reports once its ``auv-train`` ended with ``status``: its last evaluation (this attempt's, or
    the one restored with its checkpoint, :func:`restored_evaluation`) marked final; a ``RuntimeError`` when
    training failed or no evaluation was ever reported."""
    if status != 0:
        raise RuntimeError(f"auv-train ended with status {status} (exit code {exitcode}); its run folder: {run}")
    if last is None:
        raise RuntimeError("auv-train finished without an evaluation (the sweep needs --eval-freq > 0)")
    return {**last, "final": True}


def _trial_argv(config: Mapping[str, Any], run: Path, hp_file: Path) -> list[str]:
    s = config["settings"]
    argv = ["--algo", s["algo"], "--env", s["env"], "--seed", str(config["seed"]), "--out", str(run),
            "--hyperparams", str(hp_file), "--no-progress"]
    for flag, key in (("--timesteps", "timesteps"), ("--n-envs", "n_envs"), ("--eval-freq", "eval_freq"),
                      ("--eval-episodes", "eval_episodes"), ("--eval-seed", "eval_seed"),
                      ("--save-freq", "save_freq")):
        if s.get(key) is not None:
            argv += [flag, str(s[key])]
    if s.get("env_kwargs"):
        argv += ["--env-kwargs", *s["env_kwargs"]]
    return argv


def _trial_hyperparams(settings: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """The trial's hyperparameter file: the base file's entry for the env id with the overrides laid over it."""
    from agents.config import load_hyperparams, select_entry
    from auv_current_env.ids import resolve_env

    env_id, _ = resolve_env(settings["env"])
    _, entry = select_entry(load_hyperparams(settings["hyperparams"]), env_id, settings["hyperparams"])
    return {env_id: {**entry, **overrides}}


def _trial_run_folder(config: dict[str, Any], run: Path, checkpoint) -> list[str]:
    """The trial's run folder made afresh (the Tune ``checkpoint`` restored into it, or a new hyperparameter
    file beside it); the ``auv-train`` arguments that resume or start it."""
    import yaml

    run.parent.mkdir(parents=True, exist_ok=True)     # on another machine than the driver's it may not exist yet
    if run.exists():
        shutil.rmtree(run)
    if checkpoint is not None:
        checkpoint.to_directory(str(run))
        return ["--resume", str(run), "--no-progress"]
    hp_file = run.parent / "hyperparams.yml"
    overrides = config["configs"][int(config["config_id"])]
    hp_file.write_text(yaml.safe_dump(_trial_hyperparams(config["settings"], overrides), sort_keys=False),
                       encoding="utf-8")
    return _trial_argv(config, run, hp_file)


def trial(config: dict[str, Any]) -> None:
    """The Tune trainable: one ``auv-train`` run (fresh, or resumed from the trial's last Tune checkpoint)."""
    import multiprocessing

    import ray
    from ray import tune

    ctx = tune.get_context()
    run = Path(ctx.get_trial_dir()) / "run"
    checkpoint = tune.get_checkpoint()
    argv = _trial_run_folder(config, run, checkpoint)
    labels = {"config_id": int(config["config_id"]), "seed": int(config["seed"]),
              "node_id": ray.get_runtime_context().get_node_id(), "raylet_pid": os.getppid()}
    # spawn: the actor has gRPC threads, which a fork would copy in an unusable state.
    mp = multiprocessing.get_context("spawn")
    parent, child = mp.Pipe()
    process = mp.Process(target=_train_process, args=(argv, child), daemon=True)
    process.start()
    child.close()
    restored = restored_evaluation(run) if checkpoint is not None else None
    last: dict[str, Any] | None = None if restored is None else {**restored, **labels}
    status = None
    try:
        while True:
            try:
                kind, payload = parent.recv()
            except EOFError:
                break
            if kind == "evaluation":
                last = {**payload, **labels, "score": tune_score(payload), "final": False}
                with tempfile.TemporaryDirectory() as tmp:
                    tune.report(last, checkpoint=tune.Checkpoint.from_directory(str(_snapshot(run, Path(tmp),
                                                                                              last))))
                parent.send("reported")
            elif kind == "error":
                raise SweepError(payload)
            else:
                status = payload
                break
    finally:
        process.join(timeout=60)
        if process.is_alive():
            process.kill()
    done = _final_row(status, process.exitcode, last, run)
    # The run folder as it stands after training (status completed, final model), reported once more.
    with tempfile.TemporaryDirectory() as tmp:
        tune.report(done, checkpoint=tune.Checkpoint.from_directory(str(_snapshot(run, Path(tmp), done))))


# -- the sweep ---------------------------------------------------------------------------------------------------
def _init_ray(address: str | None, num_cpus: int | None) -> None:
    """Join the cluster at ``address`` (else ``RAY_ADDRESS``), checked and probed first
    (:func:`baselines.distributed.check_ray_address`: a :class:`SweepError` in seconds where nothing answers), or
    start a Ray here."""
    from baselines.distributed import check_ray_address

    try:
        address = check_ray_address(address, "--address")
    except ValueError as exc:
        raise SweepError(str(exc)) from None
    import ray

    if ray.is_initialized():
        return
    if address is not None:
        ray.init(address=address, logging_level="WARNING")
    else:
        ray.init(num_cpus=num_cpus, include_dashboard=False, logging_level="WARNING")


def _storage(text: str) -> str:
    return text if "://" in text else str(Path(text).expanduser().resolve())


def _param_space(args: argparse.Namespace) -> dict[str, Any]:
    from ray import tune

    from agents.config import HyperparameterError, resolve_hyperparams
    from agents.run_setup import HYPERPARAMS_DIR

    grid = dict(parse_values(item, "--grid") for item in args.grid or [])
    choice = dict(parse_values(item, "--choice") for item in args.choice or [])
    uniform = {k: (lo, hi) for k, lo, hi in (_bounds(item, "--uniform") for item in args.uniform or [])}
    loguniform = {k: (lo, hi) for k, lo, hi in (_bounds(item, "--loguniform") for item in args.loguniform or [])}
    configs = configurations(grid, choice, uniform, loguniform, args.num_samples, args.search_seed)
    # Trials run in their own working folders: a scenario file is named by its absolute path.
    env = str(Path(args.env).resolve()) if Path(args.env).is_file() else args.env
    settings = {"algo": args.algo, "env": env,
                "hyperparams": str(Path(args.hyperparams or HYPERPARAMS_DIR / f"{args.algo}.yml").resolve()),
                "timesteps": args.timesteps, "n_envs": args.n_envs, "eval_freq": args.eval_freq,
                "eval_episodes": args.eval_episodes, "eval_seed": args.eval_seed, "save_freq": args.save_freq,
                "env_kwargs": list(args.env_kwargs or [])}
    # Every configuration's hyperparameters checked now: a typo fails before the cluster does any work.
    for config in configs:
        try:
            table = _trial_hyperparams(settings, config)
            [(env_id, _)] = table.items()
            resolve_hyperparams(table, env_id, args.algo, source=f"configuration {config}")
        except (HyperparameterError, ValueError) as exc:
            raise SweepError(str(exc)) from exc
    return {"settings": settings, "seed": tune.grid_search(list(args.seeds)),
            "config_id": tune.grid_search(list(range(len(configs)))),
            "configs": configs}


def _trials_of(results) -> list[dict[str, Any]]:
    trials = []
    for result in results:
        config = result.config
        history = result.metrics_dataframe
        evaluations = [] if history is None else history.to_dict("records")
        final = dict(result.metrics) if result.error is None and result.metrics else None
        trials.append({"trial_id": (result.metrics or {}).get("trial_id", Path(result.path).name),
                       "config_id": int(config["config_id"]), "seed": int(config["seed"]),
                       "hyperparameters": config["configs"][int(config["config_id"])],
                       "final": final, "evaluations": evaluations, "path": result.path,
                       "error": None if result.error is None else str(result.error), "result": result})
    return trials


def _write_summary(results, out: Path) -> dict[str, Any]:
    from auv_current_env.io import atomic_write_text, json_ready

    trials = sorted(_trials_of(results), key=lambda t: (t["config_id"], t["seed"]))
    rows = aggregate(trials)
    # The best run among those that trained to their budget (an early stop's first evaluation may score well).
    done = [t for t in trials if t["final"] is not None and not _stopped_early(t["final"])] or \
        [t for t in trials if t["final"] is not None]
    best = None
    if done:
        top = max(done, key=lambda t: max(float(e.get("score", -math.inf)) for e in t["evaluations"]))
        folder = out / "best-run"
        tmp = out / f".best-run-{os.getpid()}"
        if tmp.exists():
            shutil.rmtree(tmp)
        top["result"].checkpoint.to_directory(str(tmp))
        if folder.exists():
            shutil.rmtree(folder)
        os.replace(tmp, folder)
        best = {"trial_id": top["trial_id"], "config_id": top["config_id"], "seed": top["seed"],
                "score": max(float(e["score"]) for e in top["evaluations"]), "folder": str(folder)}
    text = summary_markdown(rows, best)
    atomic_write_text(out / "summary.md", text)
    payload = {"configurations": rows, "best": best,
               "trials": [{k: v for k, v in t.items() if k != "result"} for t in trials]}
    atomic_write_text(out / "summary.json", json.dumps(json_ready(payload), indent=1, default=str) + "\n")
    return {"text": text, "rows": rows, "best": best, "trials": trials}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="auv-sweep", description="Sweep hyperparameters and seeds of auv-train runs on Ray Tune.",
        epilog="Example: auv-sweep --algo ppo --env auv_current_env/R2D4-VortexPair3-v0 --seeds 0 1 2 "
               "--grid learning_rate=1e-4,3e-4 -n 100000 --eval-freq 10000 --storage /shared/sweeps --name vp3. "
               "Restoring unpickles code: restore only experiments you trust.")
    p.add_argument("--algo", choices=ALGOS, help="algorithm")
    p.add_argument("--env", help="env id, scenario name or YAML scenario file, as auv-train --env takes")
    p.add_argument("--seeds", nargs="+", type=int_at_least("--seeds", 0), default=[0],
                   help="training seeds; every configuration is run with each (default: 0)")
    for flag, what in (("--grid", "KEY=V1,V2,... every value (crossed with the other grid keys)"),
                       ("--choice", "KEY=V1,V2,... one value drawn per sample"),
                       ("--uniform", "KEY=LO,HI drawn uniformly per sample"),
                       ("--loguniform", "KEY=LO,HI drawn log-uniformly per sample")):
        p.add_argument(flag, nargs="+", action="extend", metavar="KEY=VALUES", help=what)
    p.add_argument("--num-samples", type=int_at_least("--num-samples", 1), default=1,
                   help="draws of the random keys per grid point (default: %(default)s)")
    p.add_argument("--search-seed", type=int_at_least("--search-seed", 0), default=0,
                   help="seed of the random draws (default: %(default)s)")
    p.add_argument("--hyperparams", help="base hyperparameter file (default: agents/hyperparams/<algo>.yml)")
    p.add_argument("-n", "--n-timesteps", "--timesteps", dest="timesteps", type=int_at_least("--timesteps", 1),
                   help="environment steps per trial")
    p.add_argument("--n-envs", type=int_at_least("--n-envs", 1), help="parallel envs per trial")
    p.add_argument("--env-kwargs", nargs="*", metavar="KEY=VALUE", help="env options, as auv-train takes them")
    p.add_argument("--eval-freq", type=int_at_least("--eval-freq", 1), help="environment steps between evaluations")
    p.add_argument("--eval-episodes", type=int_at_least("--eval-episodes", 1), help="episodes per evaluation")
    p.add_argument("--eval-seed", type=int_at_least("--eval-seed", 0), help="seed of the first evaluation episode")
    p.add_argument("--save-freq", type=int,
                   help="environment steps between auv-train's own checkpoints (Tune's are at every evaluation)")
    p.add_argument("--asha", action="store_true", help="stop poor trials early (ASHA on the score, by timesteps)")
    p.add_argument("--max-failures", type=int_at_least("--max-failures", 0), default=3,
                   help="restarts of a failed trial from its last checkpoint (default: %(default)s)")
    p.add_argument("--cpus-per-trial", type=float, default=1.0, help="CPUs a trial reserves (default: 1)")
    p.add_argument("--max-concurrent", type=int_at_least("--max-concurrent", 1),
                   help="trials at once (default: as many as the CPUs allow)")
    p.add_argument("--num-cpus", type=int_at_least("--num-cpus", 1),
                   help="CPUs of a local Ray started here (default: all)")
    p.add_argument("--address", help="Ray cluster address (default: RAY_ADDRESS, else a local Ray)")
    p.add_argument("--storage", default="sweeps", help="Tune storage: a shared path or a URI (default: ./sweeps)")
    p.add_argument("--name", help="experiment name (default: sweep-<algo>-<time>)")
    p.add_argument("--restore", metavar="EXPERIMENT", help="continue the sweep at STORAGE/NAME (path or URI)")
    p.add_argument("--out", help="folder for summary.md, summary.json and best-run/ (default: the experiment "
                                 "folder when local)")
    return p


def _scheduler(args: argparse.Namespace):
    """ASHA with ``--asha`` (rungs from the first evaluation to the trial's budget, in environment steps), else None."""
    if not args.asha:
        return None
    from ray.tune.schedulers import ASHAScheduler

    return ASHAScheduler(time_attr="timesteps", max_t=args.timesteps or 10**12,
                         grace_period=args.eval_freq or 10_000, reduction_factor=2)


def _tuner(args: argparse.Namespace):
    from ray import tune

    if args.restore:
        for flag in ("algo", "env", "grid", "choice", "uniform", "loguniform", "hyperparams", "timesteps", "name"):
            if getattr(args, flag) not in (None, []):
                raise SweepError(f"--{flag.replace('_', '-')} cannot be combined with --restore (a restored sweep "
                                 f"keeps its configuration)")
        path = _storage(args.restore)
        if not tune.Tuner.can_restore(path):
            raise SweepError(f"--restore: {args.restore!r} holds no Tune experiment")
        return tune.Tuner.restore(path, trainable=tune.with_resources(trial, {"cpu": args.cpus_per_trial}),
                                  resume_errored=True), path
    for flag in ("algo", "env"):
        if not getattr(args, flag):
            raise SweepError(f"--{flag} is required (unless --restore EXPERIMENT)")
    space = _param_space(args)
    scheduler = _scheduler(args)
    name = args.name or f"sweep-{args.algo}-{time.strftime('%Y%m%d-%H%M%S')}"
    storage = _storage(args.storage)
    tuner = tune.Tuner(
        tune.with_resources(trial, {"cpu": args.cpus_per_trial}), param_space=space,
        tune_config=tune.TuneConfig(metric=METRIC, mode="max", scheduler=scheduler, num_samples=1,
                                    max_concurrent_trials=args.max_concurrent),
        run_config=tune.RunConfig(name=name, storage_path=storage,
                                  failure_config=tune.FailureConfig(max_failures=args.max_failures),
                                  checkpoint_config=tune.CheckpointConfig(num_to_keep=2), verbose=1))
    return tuner, (f"{storage.rstrip('/')}/{name}")


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    try:
        _checked(checks.positive, "--cpus-per-trial", args.cpus_per_trial)
        _init_ray(args.address, args.num_cpus)
        tuner, experiment = _tuner(args)
    except SweepError as exc:
        print(f"auv-sweep: error: {exc}", file=sys.stderr)
        return 2
    print(f"auv-sweep: experiment {experiment} (continue an interrupted sweep with: auv-sweep --restore "
          f"{experiment})", flush=True)
    results = tuner.fit()
    if args.out:
        out = Path(args.out)
    elif "://" not in experiment:
        out = Path(experiment)
    else:
        out = Path(experiment.rsplit("/", 1)[-1])
    out.mkdir(parents=True, exist_ok=True)
    summary = _write_summary(results, out)
    print(summary["text"])
    print(f"wrote {out / 'summary.md'}, {out / 'summary.json'}" + (f", {out / 'best-run'}" if summary["best"] else ""))
    failed = [t for t in summary["trials"] if t["final"] is None]
    if failed:
        print(f"auv-sweep: {len(failed)} trial(s) failed: " + "; ".join(f"{t['trial_id']}: {t['error']}"
                                                                         for t in failed), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
