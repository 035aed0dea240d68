"""Hyperparameter files: ``agents/hyperparams/<algo>.yml``, keyed by env id with a ``default`` entry.

The layout follows rl-baselines3-zoo::

    default:                       # used for every env id without its own entry
      policy: MlpPolicy
      normalize: true
      learning_rate: 3.0e-4
    auv_current_env/R2D4-VortexPair3-v0:
      env_kwargs: {action_mode: heading-los, control_period: 5.0}
      learning_rate: lin_3.0e-4    # linear decay to 0
      policy_kwargs: {net_arch: [64, 64], activation_fn: tanh}

An env id's entry is laid over ``default`` (key by key), so it only names what differs. Files are read with
``yaml.safe_load``; every key is checked against the algorithm's constructor and the pipeline's own keys
(below) and every value against its type and range, so a typo fails with the closest valid name instead of
being ignored. Strings are never evaluated: schedules (``lin_<float>``), activation functions and action
noise are looked up by name.

Pipeline keys (not passed to the algorithm):

``policy`` (``MlpPolicy``), ``n_timesteps`` (default budget when ``--timesteps`` is not given), ``n_envs``,
``normalize`` (bool, or a mapping of VecNormalize's ``norm_obs``/``norm_reward``/``clip_obs``/
``clip_reward``), ``env_kwargs`` (env options, under the ones given with ``--env-kwargs``), ``eval_freq``
(environment steps between evaluations), ``eval_episodes``, ``eval_seed`` (seed of the first evaluation
episode; random scenarios evaluate on seeds ``eval_seed ..`` disjoint from the training seeds),
``checkpoint_freq`` (environment steps between checkpoints), ``keep_checkpoints`` (how many to keep),
``save_replay_buffer`` (off-policy algorithms: keep the replay buffer in the latest checkpoint).
"""

from __future__ import annotations

import difflib
import inspect
import math
import os
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["ALGOS", "HyperparameterError", "PIPELINE_DEFAULTS", "load_hyperparams", "resolve_hyperparams",
           "validate_hyperparams", "build_algo_kwargs", "linear_schedule", "normalize_kwargs", "ACTIVATIONS"]

ALGOS = ("ppo", "sac", "td3")

# The constructor arguments the pipeline sets itself; a hyperparameter file may not.
_RESERVED = {"self", "policy", "env", "verbose", "seed", "device", "tensorboard_log", "_init_setup_model",
             "rollout_buffer_class", "replay_buffer_class"}

PIPELINE_DEFAULTS: dict[str, Any] = {
    "policy": "MlpPolicy",
    "n_timesteps": 100_000,
    "n_envs": 1,
    "normalize": False,
    "env_kwargs": {},
    "eval_freq": 10_000,
    "eval_episodes": 5,
    "eval_seed": 1_000_000,
    "checkpoint_freq": 10_000,
    "keep_checkpoints": 2,
    "save_replay_buffer": True,
}

ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu", "gelu", "silu")
_NORMALIZE_KEYS = {"norm_obs": bool, "norm_reward": bool, "clip_obs": float, "clip_reward": float,
                   "gamma": float}
_POLICY_KWARGS = {"net_arch", "activation_fn", "log_std_init", "ortho_init", "squash_output", "n_critics",
                  "share_features_extractor", "full_std", "use_expln", "optimizer_kwargs"}
_NOISE_TYPES = ("normal", "ornstein-uhlenbeck")


class HyperparameterError(ValueError):
    """A hyperparameter file or value that cannot be used; the message names the key and the fix."""


def _closest(key: str, valid) -> str:
    close = difflib.get_close_matches(str(key), sorted(valid), n=1, cutoff=0.5)
    return f"; did you mean {close[0]!r}?" if close else ""


def _algo_class(algo: str):
    import stable_baselines3 as sb3

    if algo not in ALGOS:
        raise HyperparameterError(f"unknown algorithm {algo!r}{_closest(algo, ALGOS)} (known: {', '.join(ALGOS)})")
    return getattr(sb3, algo.upper())


def algo_keys(algo: str) -> set[str]:
    """The hyperparameters of ``algo``'s constructor that a file may set."""
    return set(inspect.signature(_algo_class(algo).__init__).parameters) - _RESERVED


def valid_keys(algo: str) -> set[str]:
    return algo_keys(algo) | set(PIPELINE_DEFAULTS)


def load_hyperparams(path: str | os.PathLike) -> dict[str, dict[str, Any]]:
    """Read a hyperparameter file: a mapping of env id (or ``default``) to a mapping of hyperparameters."""
    from auv_current_env.io import read_yaml

    path = os.fspath(path)
    data = read_yaml(path, "hyperparameter file", HyperparameterError)
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise HyperparameterError(f"hyperparameter file {path!r} must map env ids (or 'default') to settings, "
                                  f"got {type(data).__name__}")
    for env_id, entry in data.items():
        if entry is not None and not isinstance(entry, Mapping):
            raise HyperparameterError(f"{path}: entry {env_id!r} must be a mapping of hyperparameters, "
                                      f"got {type(entry).__name__}")
    return {str(k): dict(v or {}) for k, v in data.items()}


def resolve_hyperparams(table: Mapping[str, Mapping[str, Any]], env_id: str, algo: str,
                        source: str = "hyperparameters") -> dict[str, Any]:
    """The validated hyperparameters of ``env_id``: pipeline defaults < ``default`` < the env id's entry."""
    merged: dict[str, Any] = dict(PIPELINE_DEFAULTS)
    merged["env_kwargs"] = {}
    for key in ("default", env_id):
        entry = table.get(key)
        if entry:
            validate_hyperparams(entry, algo, f"{source} [{key}]")
            for name, value in entry.items():
                if name == "env_kwargs":
                    merged["env_kwargs"] = {**merged["env_kwargs"], **dict(value)}
                else:
                    merged[name] = value
    return merged


# -- value checks ---------------------------------------------------------------------------------------------
def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _schedule_ok(v, low: float, high: float | None = None) -> bool:
    if isinstance(v, str) and v.startswith("lin_"):
        try:
            v = float(v[4:])
        except ValueError:
            return False
    return _is_number(v) and v > low and (high is None or v <= high)


def _positive_float_text(text: str) -> bool:
    try:
        value = float(text)
    except ValueError:
        return False
    return math.isfinite(value) and value > 0


def _check(where: str, key: str, value, ok: bool, expected: str) -> None:
    if not ok:
        raise HyperparameterError(f"{where}: {key} must be {expected}, got {value!r}")


_POSITIVE_INTS = {"n_steps", "batch_size", "n_epochs", "buffer_size", "policy_delay", "target_update_interval",
                  "n_timesteps", "n_envs", "eval_freq", "eval_episodes", "checkpoint_freq", "keep_checkpoints",
                  "stats_window_size"}
_NONNEG_INTS = {"learning_starts", "eval_seed"}
_UNIT_FLOATS = {"gamma": (0.0, 1.0), "gae_lambda": (0.0, 1.0), "tau": (0.0, 1.0)}
_NONNEG_FLOATS = {"vf_coef", "target_policy_noise", "target_noise_clip"}
_POSITIVE_FLOATS = {"max_grad_norm", "target_kl"}
_BOOLS = {"normalize_advantage", "use_sde", "use_sde_at_warmup", "optimize_memory_usage", "save_replay_buffer"}


def validate_hyperparams(entry: Mapping[str, Any], algo: str, where: str = "hyperparameters") -> None:
    """Raise :class:`HyperparameterError` for an unknown key or a value of the wrong type or range."""
    keys = valid_keys(algo)
    for key, value in entry.items():
        if key not in keys:
            raise HyperparameterError(f"{where}: unknown hyperparameter {key!r} for {algo}{_closest(key, keys)} "
                                      f"(valid: {', '.join(sorted(keys))})")
        if key in _POSITIVE_INTS:
            _check(where, key, value, _is_int(value) and value > 0, "a positive integer")
        elif key in _NONNEG_INTS:
            _check(where, key, value, _is_int(value) and value >= 0, "a non-negative integer")
        elif key in _UNIT_FLOATS:
            _check(where, key, value, _is_number(value) and 0.0 < value <= 1.0, "a number in (0, 1]")
        elif key in _NONNEG_FLOATS:
            _check(where, key, value, _is_number(value) and value >= 0, "a number >= 0")
        elif key in _POSITIVE_FLOATS:
            _check(where, key, value, value is None or (_is_number(value) and value > 0), "a number > 0 or null")
        elif key in _BOOLS:
            _check(where, key, value, isinstance(value, bool), "true or false")
        elif key == "policy":
            _check(where, key, value, value == "MlpPolicy", "'MlpPolicy' (observations are flat vectors)")
        elif key == "learning_rate":
            _check(where, key, value, _schedule_ok(value, 0.0), "a number > 0 or 'lin_<number>' (linear decay)")
        elif key in ("clip_range", "clip_range_vf"):
            ok = (key == "clip_range_vf" and value is None) or _schedule_ok(value, 0.0)
            _check(where, key, value, ok, "a number > 0 or 'lin_<number>'" + (" or null" if key != "clip_range"
                                                                             else ""))
        elif key == "ent_coef":
            ok = _is_number(value) and value >= 0
            if algo == "sac" and isinstance(value, str):
                ok = value == "auto" or (value.startswith("auto_") and _positive_float_text(value[5:]))
            _check(where, key, value, ok, "a number >= 0" + (" or 'auto' / 'auto_<initial>'" if algo == "sac"
                                                            else ""))
        elif key == "target_entropy":
            _check(where, key, value, value == "auto" or _is_number(value), "'auto' or a number")
        elif key == "sde_sample_freq":
            _check(where, key, value, _is_int(value) and value >= -1,
                   "an integer >= -1 (-1: one noise draw per rollout)")
        elif key == "gradient_steps":
            _check(where, key, value, _is_int(value) and (value > 0 or value == -1), "a positive integer or -1")
        elif key == "train_freq":
            ok = (_is_int(value) and value > 0) or (
                isinstance(value, (list, tuple)) and len(value) == 2 and _is_int(value[0]) and value[0] > 0
                and value[1] in ("step", "episode"))
            _check(where, key, value, ok, "a positive integer or [n, 'step' | 'episode']")
        elif key == "normalize":
            if isinstance(value, Mapping):
                for sub, val in value.items():
                    if sub not in _NORMALIZE_KEYS:
                        raise HyperparameterError(f"{where}: unknown normalize option {sub!r}"
                                                  f"{_closest(sub, _NORMALIZE_KEYS)} "
                                                  f"(valid: {', '.join(sorted(_NORMALIZE_KEYS))})")
                    kind = _NORMALIZE_KEYS[sub]
                    ok = isinstance(val, bool) if kind is bool else (_is_number(val) and val > 0)
                    _check(where, f"normalize.{sub}", val, ok, "true or false" if kind is bool else "a number > 0")
            else:
                _check(where, key, value, isinstance(value, bool), "true, false or a mapping of VecNormalize options")
        elif key == "env_kwargs":
            _check(where, key, value, isinstance(value, Mapping), "a mapping of env options")
        elif key == "policy_kwargs":
            _validate_policy_kwargs(value, where)
        elif key == "action_noise":
            _validate_noise(value, where)
        elif key in ("rollout_buffer_kwargs", "replay_buffer_kwargs"):
            _check(where, key, value, value is None or isinstance(value, Mapping), "a mapping or null")


def _validate_policy_kwargs(value, where: str) -> None:
    if not isinstance(value, Mapping):
        raise HyperparameterError(f"{where}: policy_kwargs must be a mapping, got {value!r}")
    for key, val in value.items():
        if key not in _POLICY_KWARGS:
            raise HyperparameterError(f"{where}: unknown policy_kwargs key {key!r}{_closest(key, _POLICY_KWARGS)} "
                                      f"(valid: {', '.join(sorted(_POLICY_KWARGS))})")
        if key == "net_arch":
            def layers(v):
                return isinstance(v, list) and all(_is_int(n) and n > 0 for n in v)
            ok = layers(val) or (isinstance(val, Mapping) and val and all(
                k in ("pi", "vf", "qf") and layers(v) for k, v in val.items()))
            _check(where, "policy_kwargs.net_arch", val, ok,
                   "a list of layer widths or a mapping with pi/vf/qf lists (e.g. {pi: [64, 64], vf: [64, 64]})")
        elif key == "activation_fn":
            if val not in ACTIVATIONS:
                raise HyperparameterError(f"{where}: policy_kwargs.activation_fn must be one of "
                                          f"{', '.join(ACTIVATIONS)}{_closest(str(val), ACTIVATIONS)}, got {val!r}")
        elif key == "log_std_init":
            _check(where, "policy_kwargs.log_std_init", val, _is_number(val), "a number")
        elif key == "n_critics":
            _check(where, "policy_kwargs.n_critics", val, _is_int(val) and val > 0, "a positive integer")
        elif key == "optimizer_kwargs":
            _check(where, "policy_kwargs.optimizer_kwargs", val, isinstance(val, Mapping), "a mapping")
        else:
            _check(where, f"policy_kwargs.{key}", val, isinstance(val, bool), "true or false")


def _validate_noise(value, where: str) -> None:
    if value is None:
        return
    if not isinstance(value, Mapping) or value.get("type") not in _NOISE_TYPES:
        raise HyperparameterError(f"{where}: action_noise must be null or a mapping with type one of "
                                  f"{', '.join(_NOISE_TYPES)} and sigma, e.g. {{type: normal, sigma: 0.1}}; "
                                  f"got {value!r}")
    extra = set(value) - {"type", "sigma"}
    if extra:
        raise HyperparameterError(f"{where}: unknown action_noise key(s) {sorted(extra)} (valid: type, sigma)")
    sigma = value.get("sigma", 0.1)
    _check(where, "action_noise.sigma", sigma, _is_number(sigma) and sigma > 0, "a number > 0")


# -- building the algorithm's arguments -----------------------------------------------------------------------
def linear_schedule(initial: float) -> Callable[[float], float]:
    """A schedule from ``initial`` (start of training) linearly down to 0 (end)."""
    initial = float(initial)

    def schedule(progress_remaining: float) -> float:
        return progress_remaining * initial

    return schedule


def _schedule(value):
    if isinstance(value, str) and value.startswith("lin_"):
        return linear_schedule(float(value[4:]))
    return float(value)


def build_algo_kwargs(hp: Mapping[str, Any], algo: str, action_dim: int) -> dict[str, Any]:
    """The constructor keyword arguments of ``algo`` from validated hyperparameters (pipeline keys dropped)."""
    import numpy as np
    import torch.nn as nn

    out: dict[str, Any] = {}
    for key, value in hp.items():
        if key not in algo_keys(algo):
            continue
        if key in ("learning_rate", "clip_range") or (key == "clip_range_vf" and value is not None):
            value = _schedule(value)
        elif key == "train_freq" and isinstance(value, list):
            value = tuple(value)
        elif key == "policy_kwargs":
            value = dict(value)
            if "activation_fn" in value:
                value["activation_fn"] = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU,
                                          "leaky_relu": nn.LeakyReLU, "gelu": nn.GELU,
                                          "silu": nn.SiLU}[value["activation_fn"]]
            if isinstance(value.get("net_arch"), Mapping):
                value["net_arch"] = dict(value["net_arch"])
        elif key == "action_noise" and value is not None:
            from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

            cls = NormalActionNoise if value["type"] == "normal" else OrnsteinUhlenbeckActionNoise
            sigma = float(value.get("sigma", 0.1))
            value = cls(mean=np.zeros(action_dim), sigma=sigma * np.ones(action_dim))
        out[key] = value
    return out


def normalize_kwargs(value) -> dict[str, Any] | None:
    """VecNormalize options from the ``normalize`` hyperparameter (None = no normalisation)."""
    if value is False:
        return None
    if value is True:
        return {}
    return dict(value)
