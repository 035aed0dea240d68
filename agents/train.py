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

This module is the command and the training loop (vector envs, checkpoints, signals); the command line and its
resolution into a configuration are :mod:`agents.setup`, the run folder's files :mod:`agents.run_folder`.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import signal
import sys
import time
from pathlib import Path
from typing import Any

from agents.run_folder import RunFolder, append_command, latest_checkpoint
from agents.setup import RunLock, TrainingSetupError, build_parser, make_env_kwargs, prepare

__all__ = ["main", "run", "build_vec_env", "training_env_seed", "start_from"]


class _Terminated(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C."""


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

def main(argv: list[str] | None = None) -> int:
    from baselines.cli_support import run_reporting_errors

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


# -- environments ---------------------------------------------------------------------------------------------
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
        from auv_current_env.wrappers.sb3 import SB3VecEnv
    except ImportError:
        return None
    return SB3VecEnv.make(env_id, num_envs=n_envs, **kwargs)

def build_vec_env(config: dict[str, Any], kind: str):
    """The run's training envs, not yet seeded: :func:`run` seeds them once, after the model is built or loaded
    (SB3 reseeds a model's envs when it builds one), by :func:`training_env_seed`."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    n = config["n_envs"]
    kwargs = make_env_kwargs(config)
    if kind in ("auto", "native"):
        venv = _native_vec_env(config["env_id"], kwargs, n)
        if venv is not None:
            return VecMonitor(venv, info_keywords=("is_success",))
        if kind == "native":
            raise TrainingSetupError("--vec-env native: auv_current_env.wrappers.sb3 (the native vector env) is not "
                                     "available")
        kind = "subproc" if n > 1 else "dummy"
    if kind == "subproc":
        return SubprocVecEnv([_env_factory(config["env_id"], kwargs, True) for _ in range(n)], start_method="fork")
    return DummyVecEnv([_env_factory(config["env_id"], kwargs, False) for _ in range(n)])


# -- resuming -------------------------------------------------------------------------------------------------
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
            venv = build_vec_env(config, setup["args"].vec_env)
            if normalize_kwargs(hp["normalize"]) is not None:
                if not (checkpoint / "vecnormalize.pkl").exists():
                    raise TrainingSetupError("vecnormalize.pkl is missing")
                venv = VecNormalize.load(str(checkpoint / "vecnormalize.pkl"), venv)
                venv.training = "init" not in config   # a fine-tuning run holds its initial statistics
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

def training_env_seed(seed: int, resumes: int, n_envs: int) -> int:
    """The seed of training env 0 of run ``seed`` after ``resumes`` resumes (env ``i`` gets this + ``i``): the run's
    own block of :data:`baselines.benchmark.TRAIN_SEEDS_PER_RUN` seeds, as the benchmark's training runs draw
    theirs, from its start on a fresh run and ``resumes * n_envs`` further on each resume, so no two runs, and no
    two segments of one run, share an env stream. Run 0 keeps seeds 0 .. n - 1 on its fresh start."""
    from baselines.benchmark import run_seed_block

    block = run_seed_block(seed)
    first = block.start + int(resumes) * int(n_envs)
    if first + int(n_envs) > block.stop:
        raise TrainingSetupError(f"resume {resumes} of run seed {seed} with {n_envs} envs would seed its envs beyond "
                                 f"the run's block of {len(block)} seeds; start a new run")
    return first


def start_from(model, venv, init) -> None:
    """Fine-tuning's start: ``model`` (built with ``init``'s network) takes the weights of ``init`` (a
    :class:`baselines.model_policy.ModelPolicy` of the same algorithm) and ``venv`` (a ``VecNormalize`` when ``init``
    normalised observations) its observation statistics, held fixed: the new run's first action in any state is
    the initial model's."""
    import copy

    from stable_baselines3.common.vec_env import VecNormalize

    model.policy.load_state_dict(init.model.policy.state_dict())
    if init.obs_rms is not None:
        if not isinstance(venv, VecNormalize):   # prepare() sets normalize to match; a guard, not a path
            raise TypeError("a model trained on normalised observations needs a VecNormalize env")
        venv.obs_rms = copy.deepcopy(init.obs_rms)
        venv.clip_obs, venv.epsilon = init.clip_obs, init.epsilon
        venv.training = False


def run(setup: dict[str, Any]) -> int:
    import gymnasium as gym
    import stable_baselines3 as sb3
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.callbacks import CriticWarmupCallback, PeriodicCallback, ReferenceEvalCallback, TrainingStartCallback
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
        venv = build_vec_env(config, args.vec_env)
        norm = normalize_kwargs(hp["normalize"])
        if norm is not None:
            venv = VecNormalize(venv, **{"gamma": hp.get("gamma", 0.99), **norm})
            folder.vecnorm = venv
        kwargs = build_algo_kwargs(hp, config["algo"], int(venv.action_space.shape[0]))
        init = setup.get("init_policy")
        if init is not None:
            kwargs["policy_kwargs"] = dict(init.model.policy_kwargs)   # the initial model's network
        try:
            model = algo_cls(hp["policy"], venv, seed=config["seed"], verbose=args.verbose, device="cpu",
                             tensorboard_log=tb, **kwargs)
        except (ValueError, TypeError, AssertionError) as exc:
            venv.close()
            print(f"auv-train: error: the hyperparameters do not fit {config['algo']}: {exc}", file=sys.stderr)
            return 2
        if init is not None:
            start_from(model, venv, init)
            print(f"initialised from {init.path}", flush=True)
    # Seeded once, here: SB3 seeds a model's envs seed + i when it builds one (runs 0 and 1 would share seven
    # of eight streams); each (re)start takes the next envs' worth of the run's block, never the evaluation seeds.
    venv.seed(training_env_seed(config["seed"], state["resumes"], config["n_envs"]))

    def started() -> None:
        # The run folder is written only now, so a failed start (a missing progress-bar package, a bad
        # hyperparameter) leaves nothing that blocks a retry with the same --out.
        run_dir.mkdir(parents=True, exist_ok=True)
        if checkpoint is None:
            aside = folder.set_aside_attempt()
            if aside is not None:
                print(f"auv-train: note: {run_dir} held an attempt stopped before its first checkpoint; its "
                      f"files are in {aside}", file=sys.stderr, flush=True)
        append_command(run_dir, setup["argv"], fresh=checkpoint is None)
        config["status"] = "training"
        folder.write_config()

    def make_eval_env():
        return gym.make(config["env_id"], **make_env_kwargs(config))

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
    warmup = int(config.get("init", {}).get("critic_warmup", 0))
    if warmup > int(model.num_timesteps):
        callbacks.append(CriticWarmupCallback(warmup))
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
