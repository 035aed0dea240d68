"""The setup of an ``auv-train`` run, before any training: the command line (:func:`build_parser`) and its
resolution into a checked :class:`RunSetup` (:func:`prepare`: env, hyperparameters, evaluation seeds, or the run
folder and checkpoints to resume from). Nothing here trains; :func:`prepare` writes nothing. The training loop is
:mod:`agents.train`, the run folder and its lock :mod:`agents.run_folder`.
"""

from __future__ import annotations

import argparse
import contextlib
import platform
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents.config import ALGOS, EVAL_CALLBACK, PIPELINE_DEFAULTS, SAVE_FREQ_DEFAULTS, int_at_least
from agents.run_folder import TrainingSetupError, checkpoint_folders, checkpoint_problem
from baselines.model_policy import ModelPolicy
from baselines.run_config import RunConfig

__all__ = ["build_parser", "prepare", "RunSetup", "make_env_kwargs", "HYPERPARAMS_DIR"]

HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"

# The flags that set a run's evaluation and checkpoint settings, and their keys in config.json.
_RUN_FLAGS = {"eval_freq": "eval_freq", "eval_episodes": "eval_episodes", "eval_seed": "eval_seed",
              "save_freq": "checkpoint_freq", "keep_checkpoints": "keep_checkpoints"}

# The keys of config.json a resume reads (their JSON kinds are RunConfig's).
_RESUMED_KEYS = ("algo", "env_id", "hyperparameters", "seed", "timesteps", "n_envs", "eval_seeds")


@dataclass(frozen=True)
class RunSetup:
    """A checked ``auv-train`` run, before training: what :func:`prepare` resolves and :func:`agents.train.run`
    trains.

    ``run`` is the run folder, ``config`` its configuration (a fresh run's, or the one a resume read, with a new
    ``--timesteps``), ``args`` and ``argv`` the command line; ``checkpoints`` the intact checkpoints a resume may
    start from, newest first (empty for a fresh run); ``init_policy`` the policy of ``--init`` (None without it).
    """

    run: Path
    config: RunConfig
    args: argparse.Namespace
    argv: list[str]
    checkpoints: tuple[Path, ...] = ()
    init_policy: ModelPolicy | None = None

    @property
    def checkpoint(self) -> Path | None:
        """The checkpoint a resume starts from (the newest intact one); None for a fresh run."""
        return self.checkpoints[0] if self.checkpoints else None


def _versions() -> dict[str, str]:
    import gymnasium
    import numpy
    import stable_baselines3
    import torch

    import auv_current_env

    out = {"python": platform.python_version(), "auv_current_env": auv_current_env.__version__,
           "stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__,
           "gymnasium": gymnasium.__version__, "numpy": numpy.__version__}
    with contextlib.suppress(Exception):
        repo = Path(__file__).resolve().parent.parent
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True, text=True,
                                timeout=5, check=False).stdout.strip()
        if commit:
            out["git_commit"] = commit
    return out


# -- the command line -----------------------------------------------------------------------------------------
def _int_flag(name: str):
    """An argparse type: any integer (the zoo's convention for ``--eval-freq`` / ``--save-freq``: <= 0 is off)."""
    def parse(text: str) -> int:
        try:
            return int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text!r}") from None
    return parse


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="auv-train", description="Train a stable-baselines3 agent on an auv-current-env scenario.",
        epilog="Example: auv-train --algo ppo --env auv_current_env/R2D4-VortexPair3-v0 --seed 0 --out runs/vp3. "
               "The same hyperparameter files train with python -m rl_zoo3.train (see agents/config.py). "
               "--resume loads a checkpoint, which unpickles code: resume only run folders you trust.")
    p.add_argument("--algo", choices=ALGOS, help="algorithm")
    p.add_argument("--env", help="registered env id (e.g. auv_current_env/R2D4-VortexPair3-v0), built-in scenario "
                                 "name (vortex-pair-3) or YAML scenario file, as auv-eval --scenario takes")
    p.add_argument("--env-kwargs", nargs="*", metavar="KEY=VALUE",
                   help="env options (Python literals), laid over the hyperparameter file's env_kwargs")
    p.add_argument("-n", "--n-timesteps", "--timesteps", dest="timesteps", type=int_at_least("--timesteps", 1),
                   help="total environment steps of the run (default: the file's n_timesteps)")
    p.add_argument("--seed", type=int_at_least("--seed", 0), default=0, help="seed (default: %(default)s)")
    p.add_argument("--n-envs", type=int_at_least("--n-envs", 1), help="parallel envs (default: the file's n_envs)")
    p.add_argument("--vec-env", choices=("auto", "dummy", "subproc", "native"), default="auto",
                   help="how to run the parallel envs: auto = the package's native batched env "
                        "(auv_current_env.vector) when available, else subprocesses when --n-envs > 1 "
                        "(default: %(default)s)")
    p.add_argument("--hyperparams", help="hyperparameter YAML (default: agents/hyperparams/<algo>.yml)")
    p.add_argument("--eval-freq", type=_int_flag("--eval-freq"),
                   help="environment steps between evaluations against the minimum-time reference; <= 0: none "
                        f"(default: the file's {EVAL_CALLBACK} eval_freq, else {PIPELINE_DEFAULTS['eval_freq']})")
    p.add_argument("--eval-episodes", type=int_at_least("--eval-episodes", 1),
                   help="episodes per evaluation (default: the callback entry's eval_episodes, else "
                        f"{PIPELINE_DEFAULTS['eval_episodes']})")
    p.add_argument("--eval-seed", type=int_at_least("--eval-seed", 0),
                   help="seed of the first evaluation episode (default: the callback entry's eval_seed, else "
                        f"{PIPELINE_DEFAULTS['eval_seed']})")
    p.add_argument("--save-freq", type=_int_flag("--save-freq"),
                   help="environment steps between checkpoints; <= 0: only at the end and on Ctrl-C (default: "
                        + ", ".join(f"{v} for {k}" for k, v in SAVE_FREQ_DEFAULTS.items()) + ")")
    p.add_argument("--keep-checkpoints", type=int_at_least("--keep-checkpoints", 1),
                   help=f"checkpoints kept (default: {PIPELINE_DEFAULTS['keep_checkpoints']})")
    p.add_argument("--no-replay-buffer", action="store_true",
                   help="off-policy algorithms: do not keep the replay buffer in the checkpoints (a resumed run "
                        "then starts with an empty one)")
    p.add_argument("--out", help="the run folder to create")
    p.add_argument("--resume", metavar="RUN", help="continue the run in folder RUN from its newest checkpoint")
    p.add_argument("--init", metavar="RUN",
                   help="fine-tune: start from the policy of RUN (an auv-train or agents.imitate run folder, an "
                        "export or a model .zip of the same algorithm) instead of a fresh one: its network, weights "
                        "and observation statistics (held fixed), and its env options under --env-kwargs")
    p.add_argument("--critic-warmup", type=int_at_least("--critic-warmup", 0), metavar="STEPS",
                   help="with --init: for the first STEPS environment steps train only the value function (the "
                        "critic), the initial policy held, so fine-tuning starts from its value estimates "
                        "(default: 0)")
    p.add_argument("--tensorboard", action="store_true", help="log to RUN/tb for TensorBoard")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar (without tqdm and rich installed there is none, with a warning)")
    p.add_argument("--verbose", type=int, default=0, choices=(0, 1, 2), help="SB3 verbosity (default: 0)")
    return p


# -- resolving the command line into a run's configuration ---------------------------------------------------
def _resolve_env(spec: str) -> tuple[str, dict[str, Any]]:
    """``(env_id, kwargs)`` for ``--env``: a registered id as is, a scenario name or YAML file on the generic id
    (``kwargs`` then holds ``scenario``; a registered id's own kwargs are left to ``gymnasium.make``)."""
    from auv_current_env.ids import resolve_env

    try:
        env_id, kwargs = resolve_env(spec)
    except ValueError as exc:
        raise TrainingSetupError(f"--env: {exc}") from exc
    return env_id, (dict(kwargs) if env_id == _generic_id() else {})


def _failed_start(run: Path) -> bool:
    """A run folder that an interrupted start left: a config.json but no checkpoint folder (a kill before the
    first checkpoint; an evaluation may have written a best model already)."""
    return (run / "config.json").exists() and not checkpoint_folders(run)


def _read_run_config(path: Path) -> dict[str, Any]:
    from auv_current_env.io import read_json

    return read_json(path, "run configuration", TrainingSetupError)


def _resumed_config(data: dict[str, Any], path: Path) -> RunConfig:
    """The run configuration a resume reads, with the keys it needs, of the kinds auv-train writes them (a
    hand-edited or damaged file fails here)."""
    from auv_current_env.io import short_repr

    restore = "restore the file (every checkpoint holds a copy)"
    try:
        config = RunConfig.from_json(data, str(path))
    except ValueError as exc:
        raise TrainingSetupError(f"--resume: {exc}; {restore}") from None
    missing = [key for key in _RESUMED_KEYS if getattr(config, key) is None]
    if missing:
        raise TrainingSetupError(f"--resume: {str(path)!r} is damaged: it has no {', '.join(missing)}; {restore}")
    if config.algo not in ALGOS:
        raise TrainingSetupError(f"--resume: {str(path)!r} is damaged: algo {short_repr(config.algo)}")
    return config


def _resumable_checkpoints(run: Path) -> list[Path]:
    """The run's checkpoints to try, newest first: each damaged one newer than the first intact one is set aside
    (``checkpoints/.damaged-<steps>``) with a warning."""
    found = []
    for checkpoint in checkpoint_folders(run):
        problem = checkpoint_problem(checkpoint)
        if problem is None:
            found.append(checkpoint)
            continue
        aside = checkpoint.with_name(f".damaged-{checkpoint.name}")
        if not aside.exists():
            with contextlib.suppress(OSError):
                checkpoint.rename(aside)
        print(f"auv-train: warning: checkpoint {checkpoint.name} is damaged ({problem}); set aside as "
              f"{aside.name}, resuming from the previous one", file=sys.stderr, flush=True)
    return found


def prepare(args: argparse.Namespace, argv: list[str]) -> RunSetup:
    """Validate the command line into a resolved setup (raises :class:`TrainingSetupError`). Writes nothing."""
    return _prepare_resume(args, argv) if args.resume else _prepare_fresh(args, argv)


def _prepare_resume(args: argparse.Namespace, argv: list[str]) -> RunSetup:
    """The setup of ``--resume RUN``: the run's configuration (a new ``--timesteps`` laid over it) and its intact
    checkpoints."""
    run = Path(args.resume)
    cfg_path = run / "config.json"
    if not cfg_path.exists():
        raise TrainingSetupError(f"--resume: {str(run)!r} is not a run folder (no config.json)")
    data = _read_run_config(cfg_path)
    _check_resume_options(args, data)
    if _failed_start(run):
        raise TrainingSetupError(f"--resume: {str(run)!r} has no complete checkpoint to resume from; it stopped "
                                 "before its first checkpoint: start it again with the same command and --out "
                                 "(a folder without a checkpoint is started afresh)")
    checkpoints = _resumable_checkpoints(run)
    if not checkpoints:
        raise TrainingSetupError(f"--resume: {str(run)!r} has no intact checkpoint to resume from (every one "
                                 "is damaged, see the warnings)")
    config = _resumed_config(data, cfg_path)
    if args.timesteps:
        config = config.replace(timesteps=args.timesteps)
    return RunSetup(run, config, args, argv, checkpoints=tuple(checkpoints))


def _check_resume_options(args: argparse.Namespace, data: dict[str, Any]) -> None:
    """A resumed run keeps its configuration: ``--algo`` and ``--env`` may only repeat the run's, and no flag that
    sets a fresh run's configuration is given."""
    if args.algo is not None and args.algo != data.get("algo"):
        raise TrainingSetupError(f"--algo {args.algo!r} differs from the run's {data['algo']!r}; "
                                 f"a resumed run keeps its configuration")
    if args.env is not None and _resolve_env(args.env)[0] != data.get("env_id"):
        raise TrainingSetupError(f"--env {args.env!r} differs from the run's {data['env_id']!r}; "
                                 f"a resumed run keeps its configuration")
    for flag in ("hyperparams", "env_kwargs", "n_envs", "out", *_RUN_FLAGS, "no_replay_buffer", "init",
                 "critic_warmup"):
        if getattr(args, flag) not in (None, False, []):
            raise TrainingSetupError(f"--{flag.replace('_', '-')} cannot be combined with --resume "
                                     f"(the run keeps its configuration; start a new run instead)")


@dataclass(frozen=True)
class _Probe:
    """What one env built from a fresh run's options tells: its scenario's name, whether the scenario is random,
    a fixed scenario's field fingerprint (None for a random one) and the observation and action spaces."""

    scenario: str
    randomized: bool
    fingerprint: str | None
    spaces: tuple[Any, Any]


def _prepare_fresh(args: argparse.Namespace, argv: list[str]) -> RunSetup:
    """The setup of a new run: its env options, hyperparameters, ``--init`` policy and evaluation seeds, checked
    in that order, and its configuration."""
    for flag in ("algo", "env", "out"):
        if not getattr(args, flag):
            raise TrainingSetupError(f"--{flag} is required (unless --resume RUN)")
    env_id, env_from_spec = _resolve_env(args.env)
    env_kwargs_cli = _command_line_env_kwargs(args, env_from_spec)
    hp_file, hp = _hyperparameters(args, env_id)
    init = _init_policy(args, hp)
    env_kwargs = {**hp.pop("env_kwargs"), **(init.env_overrides if init is not None else {}), **env_kwargs_cli}
    if "scenario" in env_kwargs and env_id != _generic_id():
        raise TrainingSetupError(f"--env {args.env} fixes its scenario; pass scenario=... only with "
                                 f"--env {_generic_id()} (or give the scenario as --env)")
    env_kwargs.update(env_from_spec)
    _apply_run_flags(args, hp)
    timesteps = args.timesteps or hp["n_timesteps"]
    if timesteps is None:
        raise TrainingSetupError(f"--timesteps: {hp_file} gives no n_timesteps for {env_id}; pass -n/--timesteps")
    probe = _probe_env(env_id, env_kwargs)
    if init is not None:
        _check_init_spaces(init, probe.spaces)
    # ModelPolicy lays env_kwargs over the scenario it is evaluated on: the scenario is kept apart.
    env_kwargs.pop("scenario", None)
    run = Path(args.out)
    if (run / "config.json").exists() and not _failed_start(run):
        raise TrainingSetupError(f"--out: {str(run)!r} already holds a run; pick a new folder or --resume it")
    eval_seeds = _eval_seeds(hp, args.seed, probe.randomized)
    config = _fresh_config(args, env_id, env_kwargs, hp, hp_file, timesteps, probe, eval_seeds, init)
    return RunSetup(run, config, args, argv, init_policy=init)


def _command_line_env_kwargs(args: argparse.Namespace, env_from_spec: dict[str, Any]) -> dict[str, Any]:
    """``--env-kwargs`` parsed; a scenario named both by ``--env`` and there is refused."""
    from baselines.cli_support import parse_env_kwargs

    try:
        env_kwargs_cli = parse_env_kwargs(args.env_kwargs)
    except ValueError as exc:
        raise TrainingSetupError(str(exc)) from exc
    if env_from_spec and "scenario" in env_kwargs_cli:
        raise TrainingSetupError(f"--env {args.env} names the scenario; do not pass scenario=... in --env-kwargs "
                                 f"as well")
    return env_kwargs_cli


def _hyperparameters(args: argparse.Namespace, env_id: str) -> tuple[Path, dict[str, Any]]:
    """The hyperparameter file (``--hyperparams``, else the algorithm's shipped one) and its checked entry for
    ``env_id``."""
    from agents.config import HyperparameterError, load_hyperparams, resolve_hyperparams

    hp_file = Path(args.hyperparams) if args.hyperparams else HYPERPARAMS_DIR / f"{args.algo}.yml"
    try:
        table = load_hyperparams(hp_file)
        hp = resolve_hyperparams(table, env_id, args.algo, source=str(hp_file))
    except HyperparameterError as exc:
        raise TrainingSetupError(str(exc)) from exc
    return hp_file, hp


def _apply_run_flags(args: argparse.Namespace, hp: dict[str, Any]) -> None:
    """The evaluation, checkpoint and ``--n-envs`` flags given on the command line, laid over ``hp``."""
    for flag, key in _RUN_FLAGS.items():
        if getattr(args, flag) is not None:
            hp[key] = getattr(args, flag)
    if args.no_replay_buffer:
        hp["save_replay_buffer"] = False
    hp["n_envs"] = args.n_envs or hp["n_envs"]


def _probe_env(env_id: str, env_kwargs: dict[str, Any]) -> _Probe:
    """Build one env now, so a bad env option fails here with the env's own message, and read the run's scenario
    from it."""
    import gymnasium as gym

    from auv_current_env.scenarios import get_factory
    from baselines.reference import field_fingerprint

    try:
        probe = gym.make(env_id, **env_kwargs)
        scenario_spec = probe.unwrapped.config.scenario
        scenario = probe.unwrapped.scenario.name if not isinstance(scenario_spec, str) else scenario_spec
        randomized = bool(get_factory(scenario_spec).randomized)
        # A fixed scenario's field and geometry by value: a model trained on another geometry is detectable.
        fingerprint = None if randomized else field_fingerprint(probe.unwrapped.scenario)
        spaces = probe.observation_space, probe.action_space
        probe.close()
    except (ValueError, TypeError) as exc:
        raise TrainingSetupError(f"--env-kwargs / env_kwargs: {exc}") from exc
    return _Probe(scenario, randomized, fingerprint, spaces)


def _check_init_spaces(init: ModelPolicy, spaces: tuple[Any, Any]) -> None:
    """The ``--init`` model's observation and action spaces have the shapes of this run's env's ``spaces``."""
    for what, ours, theirs in zip(("observation", "action"), spaces,
                                  (init.model.observation_space, init.model.action_space), strict=True):
        if ours.shape != theirs.shape:
            raise TrainingSetupError(
                f"--init: the {what} space of {str(init.path)!r} has shape {theirs.shape}, this run's env "
                f"{ours.shape}: the env options that set it (current_patch, action_mode, ...) must be the "
                f"initial model's ({init.env_overrides})")


def _eval_seeds(hp: dict[str, Any], seed: int, randomized: bool) -> list[int]:
    """The evaluation episodes' seeds (none when ``eval_freq`` <= 0); on a random scenario they must lie outside
    the training env seeds of run seed ``seed``."""
    if hp["eval_freq"] <= 0:
        return []
    first, stop = hp["eval_seed"], hp["eval_seed"] + hp["eval_episodes"]
    if randomized:
        from baselines.benchmark import TRAIN_SEEDS_PER_RUN, run_seed_block

        block = run_seed_block(seed)
        low, high = block.start, block.stop
        if first < high and stop > low:
            raise TrainingSetupError(
                f"--eval-seed: the evaluation seeds [{first}, {stop}) overlap the training env seeds of --seed "
                f"{seed}, [{low}, {high}) (run seed s trains on the block s * {TRAIN_SEEDS_PER_RUN} ..): pick "
                f"--eval-seed >= {high} or a run seed whose block lies below it, so the evaluation fields of a "
                f"random scenario stay disjoint from the training ones")
    return list(range(first, stop))


def _fresh_config(args: argparse.Namespace, env_id: str, env_kwargs: dict[str, Any], hp: dict[str, Any],
                  hp_file: Path, timesteps: int, probe: _Probe, eval_seeds: list[int],
                  init: ModelPolicy | None) -> RunConfig:
    """A new run's configuration, as ``config.json`` records it (status ``created``)."""
    return RunConfig(
        algo=args.algo, env_id=env_id, scenario=probe.scenario, env_kwargs=env_kwargs, hyperparameters=hp,
        hyperparams_file=str(hp_file), seed=args.seed, timesteps=timesteps, n_envs=hp["n_envs"],
        randomized_scenario=probe.randomized, scenario_fingerprint=probe.fingerprint, eval_seeds=eval_seeds,
        versions=_versions(), status="created",
        extra={} if init is None else {"init": {"model": str(init.path),
                                                "critic_warmup": int(args.critic_warmup or 0)}})


def _init_policy(args: argparse.Namespace, hp: dict[str, Any]) -> ModelPolicy | None:
    """The :class:`baselines.model_policy.ModelPolicy` of ``--init`` (None without it), checked against the run: the
    same algorithm; the run normalises observations exactly when the initial model did (``hp['normalize']`` is
    set to match, with the statistics held fixed, so no reward normalisation)."""
    if args.init is None:
        if args.critic_warmup:
            raise TrainingSetupError("--critic-warmup needs --init RUN (a fresh policy has nothing to hold)")
        return None
    try:
        init = ModelPolicy(args.init)
    except (ValueError, OSError) as exc:
        raise TrainingSetupError(f"--init: {exc}") from exc
    if init.algo.lower() != args.algo:
        raise TrainingSetupError(f"--init: {str(init.path)!r} is a {init.algo.lower()} model; it initialises "
                                 f"--algo {init.algo.lower()} only, got --algo {args.algo}")
    from agents.config import normalize_kwargs

    norm = normalize_kwargs(hp["normalize"]) or {}
    if norm.get("norm_reward"):
        raise TrainingSetupError("--init holds the initial model's observation statistics fixed, so the "
                                 "hyperparameters' normalize.norm_reward must be false")
    hp["normalize"] = {"norm_obs": True, "norm_reward": False} if init.obs_rms is not None else False
    return init


def _generic_id() -> str:
    import auv_current_env

    return auv_current_env.GENERIC_ENV_ID


def make_env_kwargs(config: RunConfig) -> dict[str, Any]:
    """The keyword arguments of ``gymnasium.make`` for a run's env: its env_kwargs, with the scenario on the
    generic id."""
    kwargs = dict(config.env_kwargs)
    if config.env_id == _generic_id():
        kwargs["scenario"] = config.scenario
    return kwargs
