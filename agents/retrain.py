"""``python -m agents.retrain``: retrain a benchmark task's shipped learned method, every training seed, and score it.

::

    python -m agents.retrain --task random-eddies [--seeds 0 1 2 3 4] [--out runs/benchmark]
                             [--ray-address ADDR] [--test-fields N] [--fields N --rounds N --validation N
                             --epochs N --workers N] [--no-progress]

For each seed it runs the task's recipe (:data:`RECIPES`: the method and the exact options the shipped models were
trained with) into ``OUT/<task>-<method>-s<seed>``, then flies every trained seed on the task's test split into
``OUT/scores/<task>/`` (one score file per seed, beside copies of the shipped score files of the fixed policies) and
prints the task's table (:func:`baselines.benchmark.table`), the same table ``auv-eval benchmark --task T`` prints
from the shipped files. A seed whose run folder already holds a finished run is not trained again, so an
interrupted retrain goes on where it stopped (a seed interrupted mid-run goes on from its last finished round,
as :func:`agents.imitate.train` resumes).

Seeds run one after another here, each on ``--workers`` processes; with ``--ray-address`` (``""``: a local Ray,
or ``RAY_ADDRESS``) each seed is one Ray task of one CPU on the cluster, so five seeds run at once on five CPUs
(``OUT`` must then be a folder every node sees). A run's result does not depend on where or on how many
processes it ran: the trained models and their scores are the same.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from auv_current_env import checks, io

__all__ = ["Recipe", "RECIPES", "recipe_for", "run_folder", "finished", "train_seed", "retrain", "score",
           "learning_curves", "copy_to_pretrained", "main"]

PRETRAINED = Path(__file__).resolve().parent / "pretrained"


@dataclass(frozen=True)
class Recipe:
    """How a task's shipped learned method is trained: :func:`agents.imitate.train`'s options, and the seeds and
    folder names of the shipped models (seed 0 is ``agents/pretrained/<shipped>``, seed s ``<shipped>-s<s>``)."""

    task: str
    method: str
    shipped: str
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    fields: int = 100
    rounds: int = 6
    validation: int = 50
    epochs: int = 30
    workers: int = 2
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)

    def shipped_folder(self, seed: int) -> Path:
        return PRETRAINED / (self.shipped if seed == 0 else f"{self.shipped}-s{seed}")

    def command(self, seed: int, out: str) -> str:
        """The ``python -m agents.imitate`` command line of one seed (what the docs print)."""
        extra = " ".join(f"{k}={v}" for k, v in self.env_kwargs.items())
        return (f"python -m agents.imitate --task {self.task} --seed {seed} --out {out} --workers {self.workers} "
                f"--fields {self.fields} --rounds {self.rounds} --validation {self.validation} "
                f"--epochs {self.epochs}" + (f" --env-kwargs {extra}" if extra else ""))


RECIPES: dict[str, Recipe] = {
    "random-eddies": Recipe("random-eddies", "dagger", "random-eddies-dagger",
                            env_kwargs=MappingProxyType({"current_patch": 9, "patch_spacing": 150.0})),
    # 10 s, not the task's 30 s: the expert holding each re-solved heading for 30 s arrives at 1.8-1.9 x t* (it
    # cannot home onto the 5 m circle at 46 m a step), at 10 s within 0.1 % of t* (validation seeds 1,000,000-1)
    "vortex-pair-3": Recipe("vortex-pair-3", "dagger", "vortex-pair-3-dagger", fields=40, rounds=5, epochs=40,
                            env_kwargs=MappingProxyType({"control_period": 10.0})),
}


def recipe_for(task: str) -> Recipe:
    """The recipe of a task (a clear error for an unknown task or one without a shipped learned method)."""
    from baselines.benchmark import task_by_name

    task_by_name(task)
    if task not in RECIPES:
        raise ValueError(f"task {task!r} has no shipped learned method to retrain (tasks with one: "
                         f"{', '.join(RECIPES)}); train one with python -m agents.imitate --task {task} ...")
    return RECIPES[task]


def run_folder(out: Path, recipe: Recipe, seed: int) -> Path:
    return Path(out) / f"{recipe.task}-{recipe.method}-s{seed}"


def finished(folder: Path, recipe: Recipe) -> bool:
    """Whether ``folder`` holds a finished run of ``recipe``: its log has every round and a kept model."""
    from agents.imitate import LOG_NAME

    log_path = Path(folder) / LOG_NAME
    if not log_path.is_file() or not (Path(folder) / "best_model.zip").is_file():
        return False
    log = io.read_json(log_path, "imitation log")
    return len(log.get("rounds", [])) == recipe.rounds + 1 and "best_round" in log


def train_seed(recipe: Recipe, seed: int, folder: Path, workers: int) -> str:
    """Train one seed of ``recipe`` into ``folder`` (a no-op if it is finished); the folder, as a string."""
    from agents.imitate import train
    from baselines.benchmark import task_by_name

    folder = Path(folder)
    if not finished(folder, recipe):
        task = task_by_name(recipe.task)
        train(task, seed=seed, out=folder, fields=recipe.fields, rounds=recipe.rounds,
              validation=recipe.validation, epochs=recipe.epochs,
              agent_kwargs={**task.agent_env_kwargs, **recipe.env_kwargs}, workers=workers)
    return str(folder)


def _plain_recipe(recipe: Recipe) -> dict[str, Any]:
    """The recipe's fields as plain values (a read-only mapping does not pickle into a Ray task)."""
    from dataclasses import fields as dataclass_fields

    plain = {f.name: getattr(recipe, f.name) for f in dataclass_fields(recipe)}
    plain["env_kwargs"] = dict(recipe.env_kwargs)
    return plain


def _train_in_ray(recipe: dict[str, Any], seed: int, folder: str) -> str:
    return train_seed(Recipe(**recipe), seed, Path(folder), workers=1)


def retrain(recipe: Recipe, seeds: Sequence[int], out: Path, *, ray_address: str | None = None,
            progress: bool = True) -> list[Path]:
    """Train every seed of ``seeds`` (skipping finished ones) into ``out``; the run folders in seed order."""
    folders = [run_folder(out, recipe, s) for s in seeds]
    todo = []
    for s, f in zip(seeds, folders, strict=True):
        if finished(f, recipe):
            print(f"seed {s}: finished run in {f}, not trained again", flush=True)
        else:
            todo.append((s, f))
    if ray_address is not None and todo:
        from baselines.distributed import ray_session

        with ray_session(ray_address) as ray:
            task = ray.remote(num_cpus=1)(_train_in_ray)
            refs = [task.remote(_plain_recipe(recipe), s, str(f)) for s, f in todo]
            _wait(ray, refs, progress)
    else:
        for k, (s, f) in enumerate(todo):
            if progress:
                print(f"seed {s} ({k + 1} of {len(todo)}): {recipe.command(s, str(f))}", flush=True)
            train_seed(recipe, s, f, recipe.workers)
    return folders


def _wait(ray, refs: list, progress: bool) -> None:
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(refs), desc="seeds", unit="seed")
    try:
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            ray.get(ready)
            if bar is not None:
                bar.update(len(ready))
    finally:
        if bar is not None:
            bar.close()


def score(recipe: Recipe, folders: Mapping[int, Path], scores: Path, *, fields: int | None = None,
          progress: bool = True, ray_address: str | None = None) -> str:
    """Fly each run on the task's test split (its first ``fields``) into ``scores/<method>-s<seed>.json``, with
    the shipped fixed-policy score files copied beside them (all of them, or their first ``fields`` rows); the
    task's table."""
    from baselines import benchmark

    task = benchmark.task_by_name(recipe.task)
    scores = Path(scores)
    scores.mkdir(parents=True, exist_ok=True)
    for method, files in benchmark.read_scores(benchmark.shipped_scores(task), task).items():
        if method not in benchmark.FIXED_POLICIES:
            continue
        data = files[0]
        meta = {k: v for k, v in data.items() if k not in ("task", "label", "policy", "test", "rows")}
        benchmark.write_scores(scores, task, method, data["policy"], data["rows"][:fields], meta)
    models = {f"{recipe.method}-s{s}": str(f) for s, f in folders.items()}
    benchmark.run(task, scores, policies=(), models=models, fields=fields, progress=progress,
                  ray_address=ray_address)
    return benchmark.table(scores, task)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m agents.retrain", description=__doc__.splitlines()[0])
    parser.add_argument("--task", required=True, help=f"a task with a shipped learned method: {', '.join(RECIPES)}")
    parser.add_argument("--seeds", type=int, nargs="+", default=None,
                        help="training seeds (default: the shipped ones, 0 1 2 3 4)")
    parser.add_argument("--out", default="runs/benchmark", help="folder of the run folders and scores/ "
                        "(default runs/benchmark)")
    parser.add_argument("--ray-address", default=None, metavar="ADDR",
                        help="train the seeds as Ray tasks on this cluster ('' for a local Ray or RAY_ADDRESS)")
    parser.add_argument("--test-fields", type=int, default=None, metavar="N",
                        help="score on the first N test fields only (default: the whole test split)")
    for name, help_text in (("fields", "training episodes per round"), ("rounds", "DAgger rounds after the "
                            "expert round"), ("validation", "validation episodes per round"),
                            ("epochs", "fitting epochs per round"), ("workers", "processes per seed here")):
        parser.add_argument(f"--{name}", type=int, default=None, help=f"{help_text} (default: the recipe's)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        recipe = recipe_for(args.task)
        overrides = {}
        from agents.imitate import OPTION_MINIMUMS, check_option

        for name in OPTION_MINIMUMS:
            value = getattr(args, name)
            if value is not None:
                overrides[name] = check_option(name, value)
        if overrides:
            from dataclasses import replace

            recipe = replace(recipe, **overrides)
        seeds = args.seeds if args.seeds is not None else list(recipe.seeds)
        for s in seeds:
            checks.integer("seeds", s, at_least=0)
        if len(set(seeds)) != len(seeds):
            raise ValueError(f"seeds must not repeat, got {seeds}")
        from baselines.benchmark import task_by_name

        for s in seeds:
            task_by_name(recipe.task).train_seeds(s)   # the seed's training block exists
        if args.test_fields is not None:
            checks.integer("test_fields", args.test_fields, at_least=1,
                           at_most=len(task_by_name(recipe.task).test_seeds))
    except ValueError as exc:
        parser.error(str(exc))
    out = Path(args.out)
    progress = not args.no_progress
    folders = retrain(recipe, seeds, out, ray_address=args.ray_address, progress=progress)
    scores = out / "scores" / recipe.task   # a folder per task: score files are named by method and seed only
    print(score(recipe, dict(zip(seeds, folders, strict=True)), scores, fields=args.test_fields, progress=progress))
    print(f"\nrun folders: {', '.join(str(f) for f in folders)}; score files: {scores}")
    return 0


def learning_curves(recipe: Recipe, folders: Sequence[Path] | None = None) -> dict[str, list[tuple[list, list]]]:
    """The validation curves of a recipe's runs (default: its shipped seeds) from their imitation logs, as
    :func:`baselines.benchmark.plot_learning_curves` takes them: ``{label: [(rounds, mean t/t*), ...]}``, one
    pair per seed; round 0 is behaviour cloning on the expert's episodes, round k the k-th DAgger round."""
    from agents.imitate import LOG_NAME

    if folders is None:
        folders = [recipe.shipped_folder(s) for s in recipe.seeds]
    runs = []
    for folder in folders:
        log = io.read_json(Path(folder) / LOG_NAME, "imitation log")
        rounds = [e["round"] for e in log["rounds"]]
        ratio = [e["validation_mean_t_ratio"] if e["validation_mean_t_ratio"] is not None else float("nan")
                 for e in log["rounds"]]
        runs.append((rounds, ratio))
    return {f"{recipe.method} ({recipe.task})": runs}


def copy_to_pretrained(folder: Path, recipe: Recipe, seed: int) -> Path:
    """Copy a finished run's shipped files (model, normaliser, config, imitation log) to its
    ``agents/pretrained`` folder; the destination."""
    from agents.imitate import LOG_NAME, MODEL_FILES

    if not finished(folder, recipe):
        raise ValueError(f"{folder} is not a finished {recipe.task} {recipe.method} run")
    dest = recipe.shipped_folder(seed)
    dest.mkdir(parents=True, exist_ok=True)
    for name in (*MODEL_FILES, LOG_NAME):
        shutil.copyfile(Path(folder) / name, dest / name)
    return dest


if __name__ == "__main__":
    sys.exit(main())
