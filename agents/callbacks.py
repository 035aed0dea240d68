"""Training callbacks: evaluation against the minimum-time reference, and periodic checkpoints.

:class:`ReferenceEvalCallback` flies the model being trained on a separate env with fixed seeds (on a random
scenario these are held-out seeds that training never uses) through the same evaluator as the baselines
(:func:`baselines.episodes.run_episode`), so success, arrival time and t / t* mean exactly what they mean in
``auv-eval``. It logs the summary to the console and to the SB3 logger (TensorBoard when asked), appends it to
the run's evaluation log, and saves the best model so far.

:class:`MinTimeEvalCallback` is the same evaluation for rl-zoo3, which builds callbacks from a class name and
keyword arguments in the hyperparameter file::

    callback:
      agents.callbacks.MinTimeEvalCallback: {eval_freq: 10000, eval_episodes: 1}

It builds its own evaluation env from the training env's id and keyword arguments and reads the training
``VecNormalize``, so it needs nothing else from the zoo.

:class:`PeriodicCallback` calls a function every ``freq`` environment steps (the checkpoints);
:class:`TrainingStartCallback` calls one once training has started.
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from agents.config import PIPELINE_DEFAULTS
from auv_current_env import checks
from auv_current_env.config import evaluation_env_kwargs
from auv_current_env.io import atomic_write_text, json_ready
from baselines.benchmark import rank_key
from baselines.model_policy import SB3Policy

__all__ = ["LivePolicy", "ReferenceEvalCallback", "MinTimeEvalCallback", "PeriodicCallback", "TrainingStartCallback",
           "EVAL_FIELDS"]

EVAL_FIELDS = ("timesteps", "wall_time_s", "episodes", "success_rate", "mean_time", "mean_t_ratio",
               "worst_t_ratio", "mean_energy_kj", "is_best", "segment", "superseded")


class LivePolicy(SB3Policy):
    """The model being trained, behind the :class:`baselines.policies.Policy` protocol.

    ``normalizer`` is the training ``VecNormalize`` (or None): observations are normalised with its current
    statistics, as the saved model will be.
    """

    def __init__(self, model, normalizer=None, deterministic: bool = True) -> None:
        super().__init__(model, deterministic)
        self.normalizer = normalizer

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        if self.normalizer is None:
            return obs
        return self.normalizer.normalize_obs(obs).astype(np.float32)


class ReferenceEvalCallback(BaseCallback):
    """Evaluate every ``eval_freq`` environment steps on ``seeds``; save the best model with ``save_best``.

    ``make_env()`` builds the (single, unwrapped-by-VecEnv) evaluation env; ``make_vector_env(n)``, when given,
    a native vector env of ``n`` sub-envs with the same options
    (:class:`auv_current_env.vector.AUVCurrentVectorEnv`), on which all seeds are flown side by side in one
    batch (:func:`baselines.episodes.run_episodes_batch`: the same episodes, one kernel call and one batched
    policy inference per control step; the network's rounding on a batch may differ from one row's in the last
    bit). The references are solved once per seed and cached. ``log_path`` is the folder of
    ``evaluations.csv`` and ``evaluations.json`` (rewritten atomically at each evaluation; None: no files);
    ``history`` holds the rows of earlier evaluations of the same run (on resume). ``save_best(model)`` is called
    when an evaluation beats every earlier one by :func:`baselines.benchmark.rank_key`; ``on_evaluation(row)``, when
    given, with every evaluation's row once it is logged (a sweep reports it to Ray Tune). ``publish(model,
    render_logs)``, when given, replaces ``save_best`` and the log writing: it writes the new best model (``model``;
    None when the evaluation is not a new best) and the log files ``render_logs(files)`` returns together or not at
    all, ``files`` being the SHA-256 of the model files it wrote (recorded in the row). A failed publish (a full
    disk) leaves the history as it was and re-raises; the row was printed before. ``row_extra`` is added to every
    row (auv-train's ``segment``). The SB3 logger gets the summary under ``<log_prefix>/`` (``success_rate``,
    ``mean_t_ratio``, ...). ``last_evaluated`` is the step count of the latest evaluation (None before the first).
    """

    def __init__(self, make_env: Callable[[], gym.Env], seeds: Sequence[int], eval_freq: int,
                 log_path: str | Path | None, save_best: Callable[[Any], None] | None = None,
                 normalizer=None, history: Sequence[Mapping[str, Any]] = (), wall_time_offset: float = 0.0,
                 verbose: int = 1, deterministic: bool = True, log_prefix: str = "eval",
                 on_evaluation: Callable[[dict[str, Any]], None] | None = None,
                 publish: Callable[[Any, Callable[[dict[str, str]], dict[str, str]]], Any] | None = None,
                 row_extra: Mapping[str, Any] | None = None,
                 make_vector_env: Callable[[int], Any] | None = None) -> None:
        super().__init__(verbose)
        checks.integer("eval_freq", eval_freq, at_least=1)  # environment steps
        if not seeds:
            raise ValueError("the evaluation needs at least one seed")
        self.make_env = make_env
        self.make_vector_env = make_vector_env
        self.seeds = [int(s) for s in seeds]
        self.eval_freq = int(eval_freq)
        self.log_path = None if log_path is None else Path(log_path)
        self.deterministic = bool(deterministic)
        self.log_prefix = log_prefix
        self.on_evaluation = on_evaluation
        self.save_best = save_best
        self.publish = publish
        self.row_extra = dict(row_extra or {})
        self.last_evaluated: int | None = None
        self.normalizer = normalizer
        self.history: list[dict[str, Any]] = [dict(r) for r in history]
        self.best_score = max((rank_key(r) for r in self.history), default=None)
        self.wall_time_offset = wall_time_offset
        self._start = time.monotonic()
        self._next = None
        self._env: gym.Env | None = None
        self._venv: Any = None
        self._references: dict[int, Any] = {}

    @property
    def wall_time(self) -> float:
        return self.wall_time_offset + time.monotonic() - self._start

    def _on_training_start(self) -> None:
        self._start = time.monotonic()
        self._next = (self.num_timesteps // self.eval_freq + 1) * self.eval_freq

    def _on_step(self) -> bool:
        if self._next is not None and self.num_timesteps >= self._next:
            self._next = (self.num_timesteps // self.eval_freq + 1) * self.eval_freq
            self.evaluate()
        return True

    def references(self, env: gym.Env) -> dict[int, Any]:
        """The minimum-time reference of every evaluation seed's scenario (solved once, then cached)."""
        from baselines.reference import reference_for

        for seed in self.seeds:
            if seed not in self._references:
                env.reset(seed=seed)
                base = env.unwrapped
                self._references[seed] = reference_for(base.scenario, base.params.design_speed)
        return self._references

    def _reference(self, seed: int, scenario) -> Any:
        """The minimum-time reference of ``seed``'s ``scenario`` (solved once, then cached)."""
        from baselines.reference import reference_for

        if seed not in self._references:
            self._references[seed] = reference_for(scenario, self._venv.params.design_speed)
        return self._references[seed]

    def _fly(self) -> list[Any]:
        """The evaluation episodes: all seeds side by side on the vector env when there is one, else one after
        another on the single env."""
        from baselines.episodes import run_episode, run_episodes_batch

        policy = LivePolicy(self.model, self.normalizer, self.deterministic)
        if self.make_vector_env is not None:
            if self._venv is None:
                self._venv = self.make_vector_env(len(self.seeds))

            def act(obs: np.ndarray) -> np.ndarray:
                action, _ = self.model.predict(policy.normalize(obs), deterministic=self.deterministic)
                return action

            return run_episodes_batch(self._venv, act, self.seeds, policy.name, self._reference)
        if self._env is None:
            self._env = self.make_env()
        refs = self.references(self._env)
        return [run_episode(self._env, policy, seed, k, refs[seed]) for k, seed in enumerate(self.seeds)]

    def evaluate(self) -> dict[str, Any]:
        """Run the evaluation now; log it, and save the model if it is the best so far. Returns the row."""
        from baselines.episodes import summarize

        results = self._fly()
        summary = summarize(results)[0]
        row = {
            "timesteps": int(self.model.num_timesteps),
            "wall_time_s": round(self.wall_time, 1),
            "episodes": len(results),
            "success_rate": summary["success_rate"],
            "mean_time": summary["mean_time"],
            "mean_t_ratio": summary["mean_t_ratio"],
            "worst_t_ratio": summary["worst_t_ratio"],
            "mean_energy_kj": summary["mean_energy_kj"],
        }
        row.update(self.row_extra)
        score = rank_key(row)
        row["is_best"] = self.best_score is None or score > self.best_score
        self.last_evaluated = row["timesteps"]
        if self.verbose:  # first: a failing write below must not lose the result
            print(f"eval @ {row['timesteps']:>9d} steps: success {100 * row['success_rate']:5.1f} %, "
                  f"mean time {row['mean_time']:7.1f} s, mean t/t* {row['mean_t_ratio']:.3f}, "
                  f"worst t/t* {row['worst_t_ratio']:.3f}" + ("  (new best)" if row["is_best"] else ""),
                  flush=True)
        self.history.append(row)
        try:
            if self.publish is not None:
                def render(files: dict[str, str]) -> dict[str, str]:
                    if files:
                        row["files"] = dict(files)
                    return self._log_texts()

                self.publish(self.model if row["is_best"] else None, render)
            else:
                if row["is_best"] and self.save_best is not None:
                    self.save_best(self.model)
                self._write_log()
        except BaseException:
            self.history.pop()
            row.pop("files", None)
            raise
        if row["is_best"]:
            self.best_score = score
        for key in ("success_rate", "mean_time", "mean_t_ratio", "worst_t_ratio", "mean_energy_kj"):
            if row[key] is not None and math.isfinite(row[key]):
                self.logger.record(f"{self.log_prefix}/{key}", row[key])
        self.logger.dump(self.model.num_timesteps)
        if self.on_evaluation is not None:
            self.on_evaluation(row)
        return row

    def _log_texts(self) -> dict[str, str]:
        """The evaluation log files (name -> text) of the history so far ({} without a ``log_path``)."""
        if self.log_path is None:
            return {}
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=list(EVAL_FIELDS))
        writer.writeheader()
        for row in self.history:
            writer.writerow({k: json_ready(row.get(k), infinity=None) for k in EVAL_FIELDS})
        payload = {"seeds": self.seeds, "evaluations": [{k: json_ready(v, infinity=None) for k, v in r.items()}
                                                         for r in self.history]}
        return {"evaluations.csv": buf.getvalue(), "evaluations.json": json.dumps(payload, indent=1) + "\n"}

    def _write_log(self) -> None:
        if self.log_path is None:
            return
        self.log_path.mkdir(parents=True, exist_ok=True)
        for name, text in self._log_texts().items():
            atomic_write_text(self.log_path / name, text)

    def _on_training_end(self) -> None:
        pass

    def close(self) -> None:
        for env in (self._env, self._venv):
            if env is not None:
                env.close()
        self._env = self._venv = None


class PeriodicCallback(BaseCallback):
    """Call ``fn(model)`` whenever the step count crosses a multiple of ``freq`` environment steps."""

    def __init__(self, freq: int, fn: Callable[[Any], None]) -> None:
        super().__init__(0)
        if freq < 1:
            raise ValueError(f"freq must be a positive number of environment steps, got {freq!r}")
        self.freq = int(freq)
        self.fn = fn
        self._next: int | None = None

    def _on_training_start(self) -> None:
        self._next = (self.num_timesteps // self.freq + 1) * self.freq

    def _on_step(self) -> bool:
        if self._next is not None and self.num_timesteps >= self._next:
            self._next = (self.num_timesteps // self.freq + 1) * self.freq
            self.fn(self.model)
        return True


class MinTimeEvalCallback(ReferenceEvalCallback):
    """:class:`ReferenceEvalCallback` as rl-zoo3 builds it from a hyperparameter file's ``callback:`` entry.

    Every ``eval_freq`` environment steps (all parallel envs counted, as for the zoo's own ``--eval-freq``),
    and once more when training ends, it flies the model on ``eval_episodes`` episodes
    seeded ``eval_seed, eval_seed + 1, ...`` (held-out fields on a random scenario) and logs success, mean time
    and mean / worst t / t* against the minimum-time reference: to the console, and to the SB3 logger under
    ``min_time_eval/`` (TensorBoard with the zoo's ``--tensorboard-log``; a prefix of its own, beside the zoo's
    ``eval/``). ``log_path``: a folder for ``evaluations.csv`` / ``evaluations.json`` (default: none). The
    defaults of ``eval_freq``, ``eval_episodes`` and ``eval_seed`` are ``auv-train``'s
    (:data:`agents.config.PIPELINE_DEFAULTS`).

    The evaluation env is ``gymnasium.make(id, **kwargs)`` with the id and keyword arguments of the training
    env's spec (so the env options of the file's ``env_kwargs`` apply, but for the training-only ones,
    :data:`auv_current_env.config.TRAINING_ONLY_OPTIONS`: it flies the reference physics), and observations are
    normalised with the training ``VecNormalize`` when there is one. On this project's envs all episodes fly in
    one batch on the native vector env.
    """

    def __init__(self, eval_freq: int = PIPELINE_DEFAULTS["eval_freq"],
                 eval_episodes: int = PIPELINE_DEFAULTS["eval_episodes"],
                 eval_seed: int = PIPELINE_DEFAULTS["eval_seed"],
                 log_path: str | None = None, deterministic: bool = True, verbose: int = 1) -> None:
        checks.integer("eval_episodes", eval_episodes, at_least=1)
        checks.integer("eval_seed", eval_seed, at_least=0)
        super().__init__(self._make_eval_env, range(int(eval_seed), int(eval_seed) + int(eval_episodes)),
                         eval_freq, log_path, verbose=verbose, deterministic=deterministic,
                         log_prefix="min_time_eval")
        self.env_id: str | None = None
        self.env_kwargs: dict[str, Any] = {}

    def _init_callback(self) -> None:
        [spec] = self.training_env.get_attr("spec", indices=[0])
        if spec is None:
            raise ValueError("MinTimeEvalCallback: the training env has no spec (it was not made by "
                             "gymnasium.make), so its id and env options are unknown")
        self.env_id, self.env_kwargs = spec.id, evaluation_env_kwargs(spec.kwargs)
        if str(spec.id).startswith("auv_current_env/"):
            self.make_vector_env = self._make_eval_vector_env
        self.normalizer = self.model.get_vec_normalize_env()

    def _make_eval_env(self) -> gym.Env:
        import auv_current_env  # noqa: F401  (registers the ids)

        return gym.make(self.env_id, **self.env_kwargs)

    def _make_eval_vector_env(self, n: int):
        import auv_current_env  # noqa: F401  (registers the ids)

        return gym.make_vec(self.env_id, num_envs=n, vectorization_mode="vector_entry_point", **self.env_kwargs)

    def _on_training_end(self) -> None:
        # rl-zoo3 calls its first callback's on_training_end once more after training: evaluate once per step count.
        if self.last_evaluated != int(self.model.num_timesteps):
            self.evaluate()
        self.close()


class CriticWarmupCallback(BaseCallback):
    """Train only the value function (the critic) until ``steps`` environment steps: the policy's (actor's)
    parameters take no gradient, so the optimiser leaves them as they are. For fine-tuning from a policy whose
    critic was never trained (an imitation run): PPO's first updates would otherwise follow advantages of a random
    value function away from the initial policy. PPO: every parameter but the value network's is held; SAC / TD3:
    the actor's."""

    def __init__(self, steps: int) -> None:
        super().__init__(verbose=0)
        self.steps = int(steps)
        self.held: list[Any] = []

    def _actor_parameters(self) -> list[Any]:
        policy = self.model.policy
        if hasattr(policy, "actor"):
            return list(policy.actor.parameters())
        return [p for name, p in policy.named_parameters()
                if not name.startswith(("value_net", "mlp_extractor.value_net", "vf_features_extractor"))]

    def _on_training_start(self) -> None:
        if self.model.num_timesteps < self.steps:
            self.held = [p for p in self._actor_parameters() if p.requires_grad]
            for p in self.held:
                p.requires_grad_(False)

    def _on_rollout_start(self) -> None:
        if self.held and self.model.num_timesteps >= self.steps:
            self.release()

    def release(self) -> None:
        for p in self.held:
            p.requires_grad_(True)
        self.held = []

    def _on_training_end(self) -> None:
        self.release()

    def _on_step(self) -> bool:
        return True


class TrainingStartCallback(BaseCallback):
    """Call ``fn()`` once, when training has started (after SB3 has set up the run and its callbacks)."""

    def __init__(self, fn: Callable[[], None]) -> None:
        super().__init__(0)
        self.fn = fn

    def _on_training_start(self) -> None:
        self.fn()

    def _on_step(self) -> bool:
        return True
