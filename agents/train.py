"""``auv-train``: an algorithm, an env id and a hyperparameter file in; a self-describing run folder out.

::

    auv-train --algo ppo --env auv_current_env/R2D4-VortexPair3-v0 --seed 0 --out runs/vp3-ppo \\
              [-n/--n-timesteps/--timesteps N] [--n-envs N] [--hyperparams FILE] [--env-kwargs k=v ...] \\
              [--eval-freq N] [--eval-episodes N] [--save-freq N] [--tensorboard] [--no-progress]
    auv-train --resume runs/vp3-ppo [--timesteps N]

``--env`` is a registered id (also in the ``auv_current_env:ID`` form), a built-in scenario name or a YAML
scenario file (then the generic ``auv_current_env/R2D4-v0`` with ``scenario=...``), as ``auv-eval --scenario``
takes them (:func:`auv_current_env.ids.resolve_env`). The hyperparameter file is rl-zoo3's layout
(:mod:`agents.config`); the evaluation and checkpoint settings are flags, as in the zoo.

Run folder (every file written atomically; a checkpoint folder appears whole or not at all; files that belong
together -- the best model, its statistics and the evaluation log naming them -- are published together or not
at all; nothing but the lock file is written until training has started, so a failed start leaves nothing that
blocks a retry with the same ``--out``)::

    RUN/auv-train.lock       held (``fcntl.flock``, exclusive) by the run for as long as it runs: a second
                             auv-train on the same folder is refused with the holder's pid; the OS releases it
                             when the process ends, however it ends. POSIX only: elsewhere the folder is not
                             locked (with a warning)

    RUN/config.json          algo, env id, scenario, env_kwargs, resolved hyperparameters, seed, timesteps,
                             n_envs, evaluation seeds, versions, status
    RUN/command.txt          the exact command line of every invocation (first line: the one that made it)
    RUN/best_model.zip       best model by evaluation  } what ``ModelPolicy(RUN)`` / ``model:RUN`` loads
    RUN/vecnormalize.pkl     its normalisation stats   } (when normalising)
    RUN/final/final_model.zip, RUN/final/vecnormalize.pkl    the model at the end of training
    RUN/checkpoints/<steps>/model.zip, vecnormalize.pkl, replay_buffer.pkl, config.json, state.json
                             (state.json, written last, holds the size and SHA-256 of the others)
    RUN/evaluations.csv, RUN/evaluations.json                 the evaluation log: one row per evaluation, with
                             its ``segment`` (0, then 1 after the first resume, ...); rows of a continuation that
                             a resume abandoned (later than the checkpoint resumed from) are kept, marked
                             ``superseded``; the best row names the SHA-256 of best_model.zip and
                             vecnormalize.pkl
    RUN/tb/                  TensorBoard events (with --tensorboard)

Ctrl-C (SIGINT) or SIGTERM saves a checkpoint and exits (status 130 / 143); ``--resume RUN`` continues from
the newest intact checkpoint with the step count running on (and the replay buffer and normalisation statistics
restored), until the run's total ``--timesteps``; a damaged newest checkpoint (truncated by a crash or a full
disk) is set aside as ``checkpoints/.damaged-<steps>`` with a warning and the previous one is used. A run killed
before its first checkpoint is started afresh by the same command (what an earlier attempt left that has
value, a best model or an evaluation log, is moved to ``RUN/abandoned-<n>/``). Leftover temporary checkpoint
folders of a killed run are removed when the folder is next used. A write that fails (a full disk, a read-only
folder) ends the run with one line naming the file and the newest intact checkpoint, status 1.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import hashlib
import json
import os
import platform
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from agents.config import EVAL_CALLBACK, PIPELINE_DEFAULTS, SAVE_FREQ_DEFAULTS, int_at_least

__all__ = ["main", "build_parser", "TrainingSetupError", "latest_checkpoint", "checkpoint_problem", "RunLock",
           "HYPERPARAMS_DIR", "LOCK_NAME"]

HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"
OFF_POLICY = ("sac", "td3")
# The flags that set a run's evaluation and checkpoint settings, and their keys in config.json.
_RUN_FLAGS = {"eval_freq": "eval_freq", "eval_episodes": "eval_episodes", "eval_seed": "eval_seed",
              "save_freq": "checkpoint_freq", "keep_checkpoints": "keep_checkpoints"}
LOCK_NAME = "auv-train.lock"
# What an interrupted first attempt may leave beside config.json and command.txt, set aside on a fresh start.
_ATTEMPT_FILES = ("best_model.zip", "vecnormalize.pkl", "evaluations.csv", "evaluations.json", "final", "tb")
# The keys of config.json a resume reads, and their types.
_CONFIG_KEYS = {"algo": str, "env_id": str, "env_kwargs": dict, "hyperparameters": dict, "seed": int,
                "timesteps": int, "n_envs": int, "eval_seeds": list}


class TrainingSetupError(ValueError):
    """A bad command line, hyperparameter file, env option or run folder (reported before training starts)."""


class _Terminated(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C."""


# -- small helpers --------------------------------------------------------------------------------------------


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


def _write_json(path: Path, data: dict[str, Any]) -> None:
    from auv_current_env.io import atomic_write_text

    atomic_write_text(path, json.dumps(data, indent=2, sort_keys=False, default=str) + "\n")


def _append_command(run: Path, argv: list[str], fresh: bool = False) -> None:
    """Add the command line to ``RUN/command.txt`` (``fresh``: start the file anew, for a new run)."""
    from auv_current_env.io import atomic_write_text

    path = run / "command.txt"
    old = path.read_text(encoding="utf-8") if path.exists() and not fresh else ""
    atomic_write_text(path, old + shlex.join(["auv-train", *argv]) + "\n")


def _progress_bar_available() -> bool:
    """Whether SB3's progress bar can run (it needs tqdm and rich); if not, say so in one line."""
    try:
        import rich  # noqa: F401
        import tqdm.rich  # noqa: F401  (what SB3's ProgressBarCallback imports)
    except ImportError as exc:
        print(f"auv-train: warning: no progress bar ({exc.name or 'tqdm or rich'} is not installed; "
              f"pip install tqdm rich); training goes on without one", file=sys.stderr, flush=True)
        return False
    return True


def _checkpoint_folders(run: str | os.PathLike) -> list[Path]:
    """Every ``RUN/checkpoints/<steps>/`` folder, newest first (intact or not)."""
    folder = Path(run) / "checkpoints"
    if not folder.is_dir():
        return []
    return sorted((p for p in folder.iterdir() if p.is_dir() and p.name.isdigit()), key=lambda p: -int(p.name))


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def checkpoint_problem(checkpoint: Path) -> str | None:
    """Why a checkpoint folder cannot be resumed from (a missing, truncated or altered file), or None.

    ``state.json`` is written last and lists the size and SHA-256 of every other file; a checkpoint written
    before it did so must have a readable ``state.json`` and a ``model.zip`` whose members pass their CRC check.
    """
    import zipfile

    from auv_current_env.io import read_json

    try:
        state = read_json(checkpoint / "state.json", "checkpoint state")
    except ValueError as exc:
        return str(exc)
    files = state.get("files")
    if isinstance(files, dict):
        for name, (size, digest) in ((n, (f.get("bytes"), f.get("sha256"))) for n, f in files.items()
                                     if isinstance(f, dict)):
            path = checkpoint / str(name)
            if not path.is_file():
                return f"{name} is missing"
            if path.stat().st_size != size:
                return f"{name} holds {path.stat().st_size} bytes, {size} were written (truncated)"
            if _sha256(path) != digest:
                return f"{name} differs from what was written (its SHA-256 does not match)"
        return None if "model.zip" in files else "state.json lists no model.zip"
    try:
        with zipfile.ZipFile(checkpoint / "model.zip") as archive:
            bad = archive.testzip()
    except (OSError, zipfile.BadZipFile) as exc:
        return f"model.zip cannot be read: {exc}"
    return f"model.zip member {bad} is damaged" if bad else None


def latest_checkpoint(run: str | os.PathLike) -> Path | None:
    """The newest intact checkpoint folder of a run (``RUN/checkpoints/<steps>/``), or None."""
    return next((p for p in _checkpoint_folders(run) if checkpoint_problem(p) is None), None)


class RunLock:
    """An exclusive lock on a run folder: ``fcntl.flock`` on ``RUN/auv-train.lock``, held until :meth:`release`.

    The lock belongs to the open file, so the operating system drops it when the process ends, also on a crash
    or SIGKILL: a stale lock file never blocks. The file holds the holder's pid, host and start time, quoted to a
    second run that is refused. ``create``: make the folder (a new run); a folder this lock created and that still
    holds only the lock file when it is released is removed again, so a refused start leaves nothing behind.
    Without ``fcntl`` (Windows) the folder is not locked, with a warning.
    """

    def __init__(self, run: Path, flag: str, create: bool) -> None:
        self.run, self.flag, self.create = Path(run), flag, create
        self.path = self.run / LOCK_NAME
        self.fd: int | None = None
        self.created = False

    def acquire(self) -> None:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            fcntl = None
        if self.create and not self.run.exists():
            try:
                self.run.mkdir(parents=True)
                self.created = True
            except OSError as exc:
                raise TrainingSetupError(f"{self.flag}: cannot create the run folder {str(self.run)!r}: "
                                         f"{exc.strerror or exc}") from None
        for _ in range(10):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            except OSError as exc:
                self._remove_created()
                raise TrainingSetupError(f"{self.flag}: cannot write in the run folder {str(self.run)!r}: "
                                         f"{exc.strerror or exc} (a read-only folder or file system?)") from None
            if fcntl is None:  # pragma: no cover - not POSIX
                print(f"auv-train: warning: {str(self.run)!r} is not locked (no fcntl on this platform): do not "
                      "start a second run on it", file=sys.stderr)
                self.fd = fd
                return
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                holder = os.read(fd, 200).decode("utf-8", "replace").strip() or "another process"
                os.close(fd)
                if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise TrainingSetupError(f"{self.flag}: cannot lock {str(self.path)!r}: {exc.strerror}") from None
                raise TrainingSetupError(f"{self.flag}: {str(self.run)!r} is in use by another auv-train run "
                                         f"({holder}); wait for it to end or pick another folder") from None
            # A holder that released and removed the file between our open and our lock: lock the new one.
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(self.path))
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        else:  # pragma: no cover - ten races in a row
            raise TrainingSetupError(f"{self.flag}: could not lock {str(self.path)!r}")
        self.fd = fd
        try:
            os.ftruncate(fd, 0)
            os.write(fd, f"pid {os.getpid()} on {platform.node()} since {time.strftime('%Y-%m-%d %H:%M:%S')}\n"
                     .encode())
        except OSError as exc:
            self.release()
            raise TrainingSetupError(f"{self.flag}: cannot write in the run folder {str(self.run)!r}: "
                                     f"{exc.strerror or exc}") from None

    def _remove_created(self) -> None:
        if self.created:
            with contextlib.suppress(OSError):
                self.path.unlink(missing_ok=True)
                self.run.rmdir()
            self.created = False

    def release(self) -> None:
        if self.fd is None:
            return
        if self.created and {p.name for p in self.run.iterdir()} <= {LOCK_NAME}:
            self._remove_created()   # unlinked while still held, so no other run locks a file about to vanish
        os.close(self.fd)
        self.fd = None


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
    p.add_argument("--algo", choices=("ppo", "sac", "td3"), help="algorithm")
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
    p.add_argument("--tensorboard", action="store_true", help="log to RUN/tb for TensorBoard")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar (without tqdm and rich installed there is none, with a warning)")
    p.add_argument("--verbose", type=int, default=0, choices=(0, 1, 2), help="SB3 verbosity (default: 0)")
    return p


def main(argv: list[str] | None = None) -> int:
    from baselines.cli import run_reporting_errors

    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    # Bad input (TrainingSetupError is a ValueError), unreadable files and a failing disk: one line, no traceback.
    return run_reporting_errors("auv-train", _locked_main, args, argv)


def _locked_main(args: argparse.Namespace, argv: list[str]) -> int:
    """Prepare and run with the run folder locked for the whole of it (a resume of a folder that is not there
    is left to :func:`prepare` to report)."""
    lock = None
    if args.resume and Path(args.resume).is_dir():
        lock = RunLock(Path(args.resume), "--resume", create=False)
    elif not args.resume and args.out and args.algo and args.env:
        lock = RunLock(Path(args.out), "--out", create=True)
    try:
        if lock is not None:
            lock.acquire()
        return run(prepare(args, argv))
    finally:
        if lock is not None:
            lock.release()


# -- setup ----------------------------------------------------------------------------------------------------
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
    return (run / "config.json").exists() and not _checkpoint_folders(run)


def _read_run_config(path: Path) -> dict[str, Any]:
    from auv_current_env.io import read_json

    return read_json(path, "run configuration", TrainingSetupError)


def _check_run_config(config: dict[str, Any], path: Path) -> None:
    """The keys a resume reads, of the types auv-train writes them (a hand-edited or damaged file fails here)."""
    from auv_current_env.io import short_repr

    for key, kind in _CONFIG_KEYS.items():
        value = config.get(key)
        if not isinstance(value, kind) or isinstance(value, bool):
            raise TrainingSetupError(f"--resume: {str(path)!r} is damaged: {key} must be a JSON "
                                     f"{ {str: 'string', dict: 'object', int: 'integer', list: 'list'}[kind]}, got "
                                     f"{short_repr(value)}; restore the file (every checkpoint holds a copy)")
    if config["algo"] not in ("ppo", "sac", "td3"):
        raise TrainingSetupError(f"--resume: {str(path)!r} is damaged: algo {short_repr(config['algo'])}")


def _resumable_checkpoints(run: Path) -> list[Path]:
    """The run's checkpoints to try, newest first: each damaged one newer than the first intact one is set aside
    (``checkpoints/.damaged-<steps>``) with a warning."""
    found = []
    for checkpoint in _checkpoint_folders(run):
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


def prepare(args: argparse.Namespace, argv: list[str]) -> dict[str, Any]:
    """Validate the command line into a resolved setup (raises :class:`TrainingSetupError`). Writes nothing."""
    from agents.config import HyperparameterError, load_hyperparams, resolve_hyperparams
    from baselines.cli import parse_env_kwargs

    if args.resume:
        run = Path(args.resume)
        cfg_path = run / "config.json"
        if not cfg_path.exists():
            raise TrainingSetupError(f"--resume: {str(run)!r} is not a run folder (no config.json)")
        config = _read_run_config(cfg_path)
        if args.algo is not None and args.algo != config.get("algo"):
            raise TrainingSetupError(f"--algo {args.algo!r} differs from the run's {config['algo']!r}; "
                                     f"a resumed run keeps its configuration")
        if args.env is not None and _resolve_env(args.env)[0] != config.get("env_id"):
            raise TrainingSetupError(f"--env {args.env!r} differs from the run's {config['env_id']!r}; "
                                     f"a resumed run keeps its configuration")
        for flag in ("hyperparams", "env_kwargs", "n_envs", "out", *_RUN_FLAGS, "no_replay_buffer"):
            if getattr(args, flag) not in (None, False, []):
                raise TrainingSetupError(f"--{flag.replace('_', '-')} cannot be combined with --resume "
                                         f"(the run keeps its configuration; start a new run instead)")
        if _failed_start(run):
            raise TrainingSetupError(f"--resume: {str(run)!r} has no complete checkpoint to resume from; it stopped "
                                     "before its first checkpoint: start it again with the same command and --out "
                                     "(a folder without a checkpoint is started afresh)")
        checkpoints = _resumable_checkpoints(run)
        if not checkpoints:
            raise TrainingSetupError(f"--resume: {str(run)!r} has no intact checkpoint to resume from (every one "
                                     "is damaged, see the warnings)")
        _check_run_config(config, cfg_path)
        if args.timesteps:
            config["timesteps"] = args.timesteps
        return {"run": run, "config": config, "checkpoint": checkpoints[0], "checkpoints": checkpoints,
                "args": args, "argv": argv}

    for flag in ("algo", "env", "out"):
        if not getattr(args, flag):
            raise TrainingSetupError(f"--{flag} is required (unless --resume RUN)")
    env_id, env_from_spec = _resolve_env(args.env)
    try:
        env_kwargs_cli = parse_env_kwargs(args.env_kwargs)
    except ValueError as exc:
        raise TrainingSetupError(str(exc)) from exc
    if env_from_spec and "scenario" in env_kwargs_cli:
        raise TrainingSetupError(f"--env {args.env} names the scenario; do not pass scenario=... in --env-kwargs "
                                 f"as well")
    hp_file = Path(args.hyperparams) if args.hyperparams else HYPERPARAMS_DIR / f"{args.algo}.yml"
    try:
        table = load_hyperparams(hp_file)
        hp = resolve_hyperparams(table, env_id, args.algo, source=str(hp_file))
    except HyperparameterError as exc:
        raise TrainingSetupError(str(exc)) from exc
    env_kwargs = {**hp.pop("env_kwargs"), **env_kwargs_cli}
    if "scenario" in env_kwargs and env_id != _generic_id():
        raise TrainingSetupError(f"--env {args.env} fixes its scenario; pass scenario=... only with "
                                 f"--env {_generic_id()} (or give the scenario as --env)")
    env_kwargs.update(env_from_spec)
    for flag, key in _RUN_FLAGS.items():
        if getattr(args, flag) is not None:
            hp[key] = getattr(args, flag)
    if args.no_replay_buffer:
        hp["save_replay_buffer"] = False
    n_envs = args.n_envs or hp["n_envs"]
    hp["n_envs"] = n_envs
    timesteps = args.timesteps or hp["n_timesteps"]
    if timesteps is None:
        raise TrainingSetupError(f"--timesteps: {hp_file} gives no n_timesteps for {env_id}; pass -n/--timesteps")
    # Build one env now so a bad env option fails here, with the env's own message.
    import gymnasium as gym

    from auv_current_env.scenarios import get_factory
    from baselines.evaluate import field_fingerprint

    try:
        probe = gym.make(env_id, **env_kwargs)
        scenario_spec = probe.unwrapped.config.scenario
        scenario = probe.unwrapped.scenario.name if not isinstance(scenario_spec, str) else scenario_spec
        randomized = bool(get_factory(scenario_spec).randomized)
        # A fixed scenario's field and geometry by value: a model trained on another geometry is detectable.
        fingerprint = None if randomized else field_fingerprint(probe.unwrapped.scenario)
        probe.close()
    except (ValueError, TypeError) as exc:
        raise TrainingSetupError(f"--env-kwargs / env_kwargs: {exc}") from exc
    # ModelPolicy lays env_kwargs over the scenario it is evaluated on: the scenario is kept apart.
    env_kwargs.pop("scenario", None)
    run = Path(args.out)
    if (run / "config.json").exists() and not _failed_start(run):
        raise TrainingSetupError(f"--out: {str(run)!r} already holds a run; pick a new folder or --resume it")
    evaluating = hp["eval_freq"] > 0
    eval_seeds = list(range(hp["eval_seed"], hp["eval_seed"] + hp["eval_episodes"])) if evaluating else []
    if evaluating and randomized and hp["eval_seed"] < args.seed + 1000 * n_envs:
        raise TrainingSetupError(
            f"--eval-seed ({hp['eval_seed']}) must be >= seed + 1000 * n_envs ({args.seed + 1000 * n_envs}) so "
            f"the evaluation fields of a random scenario stay disjoint from the training ones")
    config = {
        "algo": args.algo, "env_id": env_id, "scenario": scenario, "env_kwargs": env_kwargs,
        "hyperparameters": hp, "hyperparams_file": str(hp_file), "seed": args.seed, "timesteps": timesteps,
        "n_envs": n_envs, "randomized_scenario": randomized, "scenario_fingerprint": fingerprint,
        "eval_seeds": eval_seeds,
        "versions": _versions(), "status": "created",
    }
    return {"run": run, "config": config, "checkpoint": None, "args": args, "argv": argv}


def _generic_id() -> str:
    import auv_current_env

    return auv_current_env.GENERIC_ENV_ID


# -- environments ---------------------------------------------------------------------------------------------
def _make_kwargs(config: dict[str, Any]) -> dict[str, Any]:
    kwargs = dict(config["env_kwargs"])
    if config["env_id"] == _generic_id():
        kwargs["scenario"] = config["scenario"]
    return kwargs


@contextlib.contextmanager
def _signals_deferred():
    """Hold SIGINT and SIGTERM for the duration: a signal that arrives is recorded and, on exit, handed to the
    handler that was installed before (Python runs signal handlers in the main thread, so swapping the
    handlers works whatever threads torch has started; a thread signal mask would not)."""
    pending: list[int] = []
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}

    def record(signum, frame):
        pending.append(signum)

    for sig in previous:
        signal.signal(sig, record)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for signum in pending[:1]:
            handler = previous[signum]
            if callable(handler):
                handler(signum, None)
            elif handler == signal.SIG_DFL:
                if signum == signal.SIGINT:
                    raise KeyboardInterrupt
                signal.raise_signal(signum)


def _env_factory(env_id: str, kwargs: dict[str, Any], in_subprocess: bool):
    def make():
        import gymnasium as gym
        from stable_baselines3.common.monitor import Monitor

        import auv_current_env  # noqa: F401  (registers the ids in a fresh worker)

        if in_subprocess:
            # Ctrl-C reaches the whole process group: let the trainer handle it, not the workers.
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        return Monitor(gym.make(env_id, **kwargs), info_keywords=("is_success",))
    return make


def _native_vec_env(env_id: str, kwargs: dict[str, Any], n_envs: int):
    """The package's native batched env (:mod:`auv_current_env.vector`) as an SB3 VecEnv, or None."""
    try:
        from auv_current_env.sb3 import SB3VecEnv
    except ImportError:
        return None
    return SB3VecEnv.make(env_id, num_envs=n_envs, **kwargs)


def build_vec_env(config: dict[str, Any], kind: str, seed: int):
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    n = config["n_envs"]
    kwargs = _make_kwargs(config)
    if kind in ("auto", "native"):
        venv = _native_vec_env(config["env_id"], kwargs, n)
        if venv is not None:
            venv = VecMonitor(venv, info_keywords=("is_success",))
            venv.seed(seed)
            return venv
        if kind == "native":
            raise TrainingSetupError("--vec-env native: auv_current_env.sb3 (the native vector env) is not available")
        kind = "subproc" if n > 1 else "dummy"
    if kind == "subproc":
        venv = SubprocVecEnv([_env_factory(config["env_id"], kwargs, True) for _ in range(n)],
                             start_method="fork")
    else:
        venv = DummyVecEnv([_env_factory(config["env_id"], kwargs, False) for _ in range(n)])
    venv.seed(seed)
    return venv


# -- saving ---------------------------------------------------------------------------------------------------
def _save_model(model, path: Path) -> None:
    from auv_current_env.io import atomic_path

    with atomic_path(path) as tmp:
        model.save(str(tmp))


def _save_vecnorm(vecnorm, path: Path) -> None:
    from auv_current_env.io import atomic_path

    if vecnorm is None:
        return
    with atomic_path(path) as tmp:
        vecnorm.save(str(tmp))


def _fsync(path: Path) -> None:
    with open(path, "rb") as fh:
        os.fsync(fh.fileno())


class RunFolder:
    """Writes the files of one run folder."""

    def __init__(self, run: Path, config: dict[str, Any]) -> None:
        self.run = run
        self.config = config
        self.vecnorm = None

    def write_config(self) -> None:
        _write_json(self.run / "config.json", self.config)

    def save_best(self, model) -> None:
        """The best model and its statistics, published together (see :meth:`publish_evaluation`)."""
        self.publish_evaluation(model, lambda files: {})

    def publish_evaluation(self, model, render_logs) -> dict[str, str]:
        """Publish an evaluation: the log files ``render_logs(files)`` returns (name -> text), and, when
        ``model`` is given (a new best), ``best_model.zip`` and ``vecnormalize.pkl``, whose SHA-256 are ``files``.
        Everything is written to temporary files first and renamed into place only when all are written: a full
        disk leaves the previous best model, statistics and log as they were. Returns ``files``."""
        from auv_current_env.io import atomic_paths, write_synced

        names = ["best_model.zip", *(["vecnormalize.pkl"] if self.vecnorm is not None else [])] if model else []
        self.run.mkdir(parents=True, exist_ok=True)
        with atomic_paths([self.run / n for n in names]) as staged:
            files: dict[str, str] = {}
            for name, tmp in zip(names, staged, strict=True):
                (model if name == "best_model.zip" else self.vecnorm).save(str(tmp))
                _fsync(tmp)
                files[name] = _sha256(tmp)
            logs = render_logs(files)
            with atomic_paths([self.run / n for n in logs]) as staged_logs:
                for tmp, text in zip(staged_logs, logs.values(), strict=True):
                    write_synced(tmp, text.encode("utf-8"))
        return files

    def save_final(self, model) -> None:
        from auv_current_env.io import atomic_paths

        final = self.run / "final"
        final.mkdir(parents=True, exist_ok=True)
        names = ["final_model.zip", *(["vecnormalize.pkl"] if self.vecnorm is not None else [])]
        with atomic_paths([final / n for n in names]) as staged:
            for name, tmp in zip(names, staged, strict=True):
                (model if name == "final_model.zip" else self.vecnorm).save(str(tmp))

    def save_checkpoint(self, model, state: dict[str, Any]) -> Path:
        """Write ``checkpoints/<steps>/`` into a temporary folder and rename it into place; a failed write (a full
        disk) removes the temporary folder and re-raises."""
        hp = self.config["hyperparameters"]
        folder = self.run / "checkpoints"
        folder.mkdir(parents=True, exist_ok=True)
        steps = int(model.num_timesteps)
        final = folder / f"{steps:012d}"
        tmp = folder / f".tmp-{steps:012d}-{os.getpid()}"
        if tmp.exists():
            shutil.rmtree(tmp)
        tmp.mkdir()
        try:
            model.save(str(tmp / "model.zip"))
            if self.vecnorm is not None:
                self.vecnorm.save(str(tmp / "vecnormalize.pkl"))
            if self.config["algo"] in OFF_POLICY and hp.get("save_replay_buffer", True):
                model.save_replay_buffer(str(tmp / "replay_buffer.pkl"))
            _write_json(tmp / "config.json", self.config)
            files = {}
            for f in sorted(tmp.iterdir()):
                _fsync(f)
                files[f.name] = {"bytes": f.stat().st_size, "sha256": _sha256(f)}
            # Last: its presence and its list of sizes and digests are what make the checkpoint intact.
            _write_json(tmp / "state.json", {**state, "num_timesteps": steps, "files": files})
            _fsync(tmp / "state.json")
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        if final.exists():
            shutil.rmtree(final)
        os.rename(tmp, final)
        for old in sorted((p for p in folder.iterdir() if p.is_dir() and p.name.isdigit()),
                          key=lambda p: int(p.name))[:-hp.get("keep_checkpoints", 2)]:
            shutil.rmtree(old, ignore_errors=True)
        return final

    def remove_leftovers(self) -> list[str]:
        """Remove the temporary checkpoint folders a killed run left (``checkpoints/.tmp-<steps>-<pid>/``); the
        run holds the folder's lock, so no other process is writing them."""
        folder = self.run / "checkpoints"
        removed = []
        if folder.is_dir():
            for p in folder.iterdir():
                if p.name.startswith(".tmp-"):
                    shutil.rmtree(p, ignore_errors=True) if p.is_dir() else p.unlink(missing_ok=True)
                    removed.append(p.name)
        return removed

    def set_aside_attempt(self) -> Path | None:
        """Move what an interrupted first attempt left of value (a best model, an evaluation log, a final model)
        to ``RUN/abandoned-<n>/`` before the run starts afresh; None when there was nothing."""
        present = [n for n in _ATTEMPT_FILES if (self.run / n).exists()]
        if not any(n in present for n in ("best_model.zip", "evaluations.json", "final")):
            return None
        n = 1
        while (self.run / f"abandoned-{n}").exists():
            n += 1
        aside = self.run / f"abandoned-{n}"
        aside.mkdir()
        for name in [*present, "config.json", "command.txt"]:
            if (self.run / name).exists():
                os.replace(self.run / name, aside / name)
        return aside


def _load_history(run_dir: Path, resumed_at: int, segment: int) -> list[dict[str, Any]]:
    """The evaluation log's rows, rows later than ``resumed_at`` marked ``superseded`` (their continuation was
    abandoned by this resume; they stay, as best_model.zip may come from one of them)."""
    from auv_current_env.io import read_json

    log = run_dir / "evaluations.json"
    if not log.exists():
        return []
    payload = read_json(log, "evaluation log", TrainingSetupError)
    rows = payload.get("evaluations")
    if not isinstance(rows, list) or not all(isinstance(r, dict) and isinstance(r.get("timesteps"), int)
                                             for r in rows):
        raise TrainingSetupError(f"evaluation log {str(log)!r} is damaged: 'evaluations' must be a list of rows "
                                 "with integer timesteps; restore it, or move it aside to resume with a new log")
    for row in rows:
        row.setdefault("segment", 0)
        if row["timesteps"] > resumed_at and not row.get("superseded"):
            row["superseded"] = segment
    return rows


def _disk_error(exc: OSError, run_dir: Path) -> str:
    newest = latest_checkpoint(run_dir)
    where = f" to {exc.filename!r}" if getattr(exc, "filename", None) else ""
    reason = "the disk is full" if exc.errno == errno.ENOSPC else exc.strerror or str(exc)
    resume = (f"the newest intact checkpoint is {newest.name}: free space (or fix the folder), then "
              f"auv-train --resume {run_dir}" if newest is not None else "no checkpoint was written yet")
    return (f"auv-train: error: writing the run folder failed{where}: {reason}; nothing half-written was kept "
            f"(the files it would have replaced are as they were); {resume}")


# -- training -------------------------------------------------------------------------------------------------
def _load_checkpoint(setup: dict[str, Any], algo_cls, hp: dict[str, Any], tb: str | None, verbose: int):
    """``(venv, model, checkpoint, state)`` from the newest checkpoint that loads; a checkpoint that does not
    (checked intact, yet unloadable) is reported and the previous one tried."""
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.config import normalize_kwargs
    from auv_current_env.io import read_json

    config = setup["config"]
    failures = []
    for checkpoint in setup["checkpoints"]:
        venv = None
        try:
            state = read_json(checkpoint / "state.json", "checkpoint state", TrainingSetupError)
            resumes = int(state.get("resumes", 0)) + 1
            venv = build_vec_env(config, setup["args"].vec_env, config["seed"] + config["n_envs"] * resumes)
            if normalize_kwargs(hp["normalize"]) is not None:
                if not (checkpoint / "vecnormalize.pkl").exists():
                    raise TrainingSetupError("vecnormalize.pkl is missing")
                venv = VecNormalize.load(str(checkpoint / "vecnormalize.pkl"), venv)
                venv.training = True
            model = algo_cls.load(str(checkpoint / "model.zip"), env=venv, device="cpu", tensorboard_log=tb,
                                  verbose=verbose)
            if (checkpoint / "replay_buffer.pkl").exists():
                model.load_replay_buffer(str(checkpoint / "replay_buffer.pkl"))
        except Exception as exc:  # noqa: BLE001 - any failure to unpickle: try the previous checkpoint
            if venv is not None:
                venv.close()
            failures.append(f"{checkpoint.name}: {type(exc).__name__}: {exc}")
            print(f"auv-train: warning: checkpoint {checkpoint.name} does not load ({type(exc).__name__}: "
                  f"{str(exc)[:300]}); trying the previous one", file=sys.stderr, flush=True)
            continue
        state["resumes"] = resumes
        return venv, model, checkpoint, state
    raise TrainingSetupError(f"--resume: no checkpoint of {str(setup['run'])!r} loads ({'; '.join(failures)[:800]})")


def run(setup: dict[str, Any]) -> int:
    import gymnasium as gym
    import stable_baselines3 as sb3
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.callbacks import PeriodicCallback, ReferenceEvalCallback, TrainingStartCallback
    from agents.config import build_algo_kwargs, normalize_kwargs

    args, config, run_dir, checkpoint = setup["args"], setup["config"], setup["run"], setup["checkpoint"]
    hp = config["hyperparameters"]
    algo_cls = getattr(sb3, config["algo"].upper())
    folder = RunFolder(run_dir, config)
    if run_dir.is_dir():
        folder.remove_leftovers()
    tb = str(run_dir / "tb") if args.tensorboard else None

    state: dict[str, Any] = {"resumes": 0, "wall_time_s": 0.0}
    history: list[dict[str, Any]] = []
    if checkpoint is not None:
        venv, model, checkpoint, state = _load_checkpoint(setup, algo_cls, hp, tb, args.verbose)
        try:
            # All of it, also evaluations after the checkpoint: best_model.zip may come from one of them.
            history = _load_history(run_dir, int(model.num_timesteps), state["resumes"])
        except TrainingSetupError:
            venv.close()
            raise
        if isinstance(venv, VecNormalize):
            folder.vecnorm = venv
        print(f"resuming {run_dir} from {checkpoint.name} ({model.num_timesteps} steps)", flush=True)
    else:
        # Each (re)start seeds its training envs afresh, on seeds that never reach the evaluation seeds.
        venv = build_vec_env(config, args.vec_env, config["seed"])
        norm = normalize_kwargs(hp["normalize"])
        if norm is not None:
            venv = VecNormalize(venv, **{"gamma": hp.get("gamma", 0.99), **norm})
            folder.vecnorm = venv
        kwargs = build_algo_kwargs(hp, config["algo"], int(venv.action_space.shape[0]))
        try:
            model = algo_cls(hp["policy"], venv, seed=config["seed"], verbose=args.verbose, device="cpu",
                             tensorboard_log=tb, **kwargs)
        except (ValueError, TypeError, AssertionError) as exc:
            venv.close()
            print(f"auv-train: error: the hyperparameters do not fit {config['algo']}: {exc}", file=sys.stderr)
            return 2

    def started() -> None:
        # The run folder is written only now, so a failed start (a missing progress-bar package, a bad
        # hyperparameter) leaves nothing that blocks a retry with the same --out.
        run_dir.mkdir(parents=True, exist_ok=True)
        if checkpoint is None:
            aside = folder.set_aside_attempt()
            if aside is not None:
                print(f"auv-train: note: {run_dir} held an attempt stopped before its first checkpoint; its "
                      f"files are in {aside}", file=sys.stderr, flush=True)
        _append_command(run_dir, setup["argv"], fresh=checkpoint is None)
        config["status"] = "training"
        folder.write_config()

    def make_eval_env():
        return gym.make(config["env_id"], **_make_kwargs(config))

    eval_cb = None
    if hp["eval_freq"] > 0:
        eval_cb = ReferenceEvalCallback(make_eval_env, config["eval_seeds"], hp["eval_freq"], run_dir,
                                        publish=folder.publish_evaluation, normalizer=folder.vecnorm,
                                        history=history, wall_time_offset=float(state.get("wall_time_s", 0.0)),
                                        row_extra={"segment": state["resumes"]}, verbose=1)
    t_start = time.monotonic()

    def checkpoint_now(model_) -> Path:
        wall = float(state.get("wall_time_s", 0.0)) + time.monotonic() - t_start
        # A Ctrl-C or SIGTERM arriving mid-write would raise inside torch's zip writer and leave it unable to
        # finish; hold the signals until the checkpoint is on disk, then they interrupt at a safe point.
        with _signals_deferred():
            return folder.save_checkpoint(model_, {"resumes": state["resumes"], "wall_time_s": round(wall, 1)})

    # Hook of a sweep (agents.sweep): setup["on_evaluation"](row, checkpoint) after every evaluation, with a
    # checkpoint of that step written first, so the reported checkpoint resumes the run exactly there.
    on_evaluation = setup.get("on_evaluation")
    if eval_cb is not None and on_evaluation is not None:
        eval_cb.on_evaluation = lambda row: on_evaluation(row, checkpoint_now(model))

    callbacks = [TrainingStartCallback(started)]
    if hp["checkpoint_freq"] > 0:
        callbacks.append(PeriodicCallback(hp["checkpoint_freq"], checkpoint_now))
    if eval_cb is not None:
        callbacks.append(eval_cb)
    remaining = int(config["timesteps"]) - int(model.num_timesteps)
    if remaining <= 0:
        print(f"{run_dir}: already at {model.num_timesteps} of {config['timesteps']} steps; nothing to do")
        venv.close()
        return 0
    progress = not args.no_progress and _progress_bar_available()

    def on_term(signum, frame):
        raise _Terminated()

    previous = signal.signal(signal.SIGTERM, on_term)
    status = 0
    try:
        try:
            model.learn(total_timesteps=remaining, callback=CallbackList(callbacks),
                        reset_num_timesteps=checkpoint is None, progress_bar=progress, tb_log_name="tb")
        except KeyboardInterrupt as exc:
            # Ignore a second signal while the checkpoint is written.
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
            path = checkpoint_now(model)
            status = 143 if isinstance(exc, _Terminated) else 130
            config["status"] = f"interrupted at {model.num_timesteps} steps"
            folder.write_config()
            print(f"\ninterrupted: checkpoint saved to {path}; continue with: auv-train --resume {run_dir}",
                  file=sys.stderr, flush=True)
        else:
            checkpoint_now(model)
            folder.save_final(model)
            if eval_cb is not None and eval_cb.last_evaluated != int(model.num_timesteps):
                eval_cb.evaluate()   # the last step, unless an evaluation fell on it
            if not (run_dir / "best_model.zip").exists():
                folder.save_best(model)
            wall = float(state.get("wall_time_s", 0.0)) + time.monotonic() - t_start
            config["status"] = "completed"
            config["wall_time_s"] = round(wall, 1)
            config["trained_timesteps"] = int(model.num_timesteps)
            folder.write_config()
            print(f"done: {model.num_timesteps} steps in {wall:.0f} s; best model {run_dir / 'best_model.zip'}",
                  flush=True)
    except OSError as exc:
        # A full disk or a folder made read-only mid-run: every write is atomic, so what is there is whole.
        print(_disk_error(exc, run_dir), file=sys.stderr, flush=True)
        status = 1
    finally:
        signal.signal(signal.SIGTERM, previous)
        if eval_cb is not None:
            eval_cb.close()
        venv.close()
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
