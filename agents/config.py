"""Hyperparameter files: ``agents/hyperparams/<algo>.yml``, in rl-baselines3-zoo's (rl-zoo3's) own layout.

One flat entry per env id, and ``default`` for every env id without one; an entry is complete on its own (it is
not laid over ``default``: the zoo reads one entry, and so does ``auv-train``)::

    auv_current_env/R2D4-VortexPair3-v0:
      policy: MlpPolicy
      n_timesteps: 300000
      n_envs: 8
      normalize: {norm_obs: true, norm_reward: false}
      env_kwargs: {action_mode: heading-los, control_period: 30.0}
      learning_rate: lin_3.0e-4    # linear decay to 0
      policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh)"
      callback:
        agents.callbacks.MinTimeEvalCallback: {eval_freq: 10000, eval_episodes: 1}

The same file trains with ``auv-train --algo ppo --env ID --hyperparams FILE`` and with
``python -m rl_zoo3.train --algo ppo --env ID -conf FILE --gym-packages auv_current_env``, to the same
hyperparameters. Keys: the algorithm's constructor arguments, and the zoo's own ``policy`` (``MlpPolicy``,
required), ``n_timesteps`` (the budget unless ``--timesteps`` / ``-n`` is given), ``n_envs`` (default 1),
``normalize`` (bool, a mapping of VecNormalize's ``norm_obs``/``norm_reward``/``clip_obs``/``clip_reward``, or
the zoo's ``"dict(...)"`` string), ``env_kwargs`` (env options, under the ones given with ``--env-kwargs``),
``noise_type`` / ``noise_std`` (off-policy action noise: ``normal`` or ``ornstein-uhlenbeck``) and ``callback``.

``policy_kwargs`` is a mapping, or the string the zoo evaluates (``"dict(..., activation_fn=nn.Tanh)"``: the
only way to name an activation the zoo understands). ``auv-train`` never evaluates a string: it reads that one
with :func:`parse_python_literal`, which knows ``dict(...)``, literals and ``nn.<Activation>`` and nothing else.
Schedules are ``lin_<float>`` (a linear decay from the value to 0), as in the zoo.

``callback`` may name only :data:`EVAL_CALLBACK` (with its keyword arguments ``eval_freq``, ``eval_episodes``,
``eval_seed``, ``log_path``, ``deterministic``, ``verbose``): in the zoo it logs success and t / t* against the
minimum-time reference; ``auv-train`` runs the same evaluation itself and takes its ``eval_freq``,
``eval_episodes`` and ``eval_seed`` as the defaults of ``--eval-freq``, ``--eval-episodes`` and ``--eval-seed``.
Checkpoints are the command line's (``--save-freq``, ``--keep-checkpoints``), as in the zoo.

Every key is checked against the algorithm's constructor and the keys above and every value against its type
and range, so a typo fails with the closest valid name instead of being ignored.
"""

from __future__ import annotations

import argparse
import ast
import inspect
import math
import os
from collections.abc import Callable, Mapping
from typing import Any

from agents.run_folder import OFF_POLICY
from auv_current_env.checks import is_finite_real, is_integer
from auv_current_env.io import did_you_mean

__all__ = ["ALGOS", "HyperparameterError", "PIPELINE_DEFAULTS", "SAVE_FREQ_DEFAULTS", "EVAL_CALLBACK",
           "load_hyperparams", "select_entry", "resolve_hyperparams", "validate_hyperparams", "build_algo_kwargs",
           "linear_schedule", "normalize_kwargs", "parse_python_literal", "ACTIVATIONS"]

ALGOS = ("ppo", "sac", "td3")

# The constructor arguments the pipeline sets itself; a hyperparameter file may not.
_RESERVED = {"self", "policy", "env", "verbose", "seed", "device", "tensorboard_log", "_init_setup_model",
             "rollout_buffer_class", "replay_buffer_class"}

# The zoo's keys that auv-train reads (beside the algorithm's constructor arguments).
ZOO_KEYS = ("policy", "n_timesteps", "n_envs", "normalize", "env_kwargs", "callback", "noise_type", "noise_std")
# The zoo's keys that auv-train does not run.
_ZOO_ONLY = ("env_wrapper", "vec_env_wrapper", "frame_stack", "monitor_kwargs", "replay_buffer_class")
# Run settings that are auv-train flags, not hyperparameter keys: a file that gives one is told the flag.
_MOVED = {"eval_freq": "--eval-freq", "eval_episodes": "--eval-episodes", "eval_seed": "--eval-seed",
          "checkpoint_freq": "--save-freq", "keep_checkpoints": "--keep-checkpoints",
          "save_replay_buffer": "--no-replay-buffer"}

EVAL_CALLBACK = "agents.callbacks.MinTimeEvalCallback"
_EVAL_CALLBACK_KEYS = ("eval_freq", "eval_episodes", "eval_seed", "log_path", "deterministic", "verbose")

# The run's evaluation and checkpoint settings when neither the command line nor the callback entry gives them
# (the evaluation ones are MinTimeEvalCallback's defaults too).
PIPELINE_DEFAULTS: dict[str, Any] = {
    "eval_freq": 10_000,
    "eval_episodes": 5,
    "eval_seed": 1_000_000,
    "keep_checkpoints": 2,
    "save_replay_buffer": True,
}
# Environment steps between checkpoints (--save-freq) by algorithm: what the shipped files have always used.
SAVE_FREQ_DEFAULTS = {"ppo": 50_000, "sac": 5_000, "td3": 5_000}

ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu", "gelu", "silu")
# torch.nn class names, as the zoo's policy_kwargs strings write them (nn.Tanh), to our names.
_ACTIVATION_CLASSES = {"Tanh": "tanh", "ReLU": "relu", "ELU": "elu", "LeakyReLU": "leaky_relu", "GELU": "gelu",
                       "SiLU": "silu"}
_NORMALIZE_KEYS = {"norm_obs": bool, "norm_reward": bool, "clip_obs": float, "clip_reward": float,
                   "gamma": float}
_POLICY_KWARGS = {"net_arch", "activation_fn", "log_std_init", "ortho_init", "squash_output", "n_critics",
                  "share_features_extractor", "full_std", "use_expln", "optimizer_kwargs"}
_NOISE_TYPES = ("normal", "ornstein-uhlenbeck")


class HyperparameterError(ValueError):
    """A hyperparameter file or value that cannot be used; the message names the key and the fix."""


class _Activation(str):
    """An activation named in a policy_kwargs string (``nn.Tanh``), as opposed to a bare YAML string."""


def _algo_class(algo: str):
    import stable_baselines3 as sb3

    if algo not in ALGOS:
        raise HyperparameterError(f"unknown algorithm {algo!r}{_hint(algo, ALGOS)} (known: {', '.join(ALGOS)})")
    return getattr(sb3, algo.upper())


def algo_keys(algo: str) -> set[str]:
    """The hyperparameters of ``algo``'s constructor that a file may set."""
    return set(inspect.signature(_algo_class(algo).__init__).parameters) - _RESERVED


def valid_keys(algo: str) -> set[str]:
    return algo_keys(algo) | set(ZOO_KEYS)


def load_hyperparams(path: str | os.PathLike) -> dict[str, dict[str, Any]]:
    """Read a hyperparameter file: a mapping of env id (or ``default``) to a mapping of hyperparameters."""
    from auv_current_env.io import read_yaml

    path = os.fspath(path)
    # Duplicate keys, aliases and deep nesting are refused (rl-zoo3 would keep the last of duplicate keys).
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


def select_entry(table: Mapping[str, Mapping[str, Any]], env_id: str,
                 source: str = "hyperparameters") -> tuple[str, dict[str, Any]]:
    """``(key, entry)``: the env id's own entry, else ``default`` (the zoo's rule); no layering."""
    for key in (env_id, "default"):
        if key in table:
            return key, dict(table[key])
    raise HyperparameterError(f"{source}: no entry for {env_id!r} and no 'default' entry "
                              f"(entries: {', '.join(sorted(table)) or 'none'})")


def resolve_hyperparams(table: Mapping[str, Mapping[str, Any]], env_id: str, algo: str,
                        source: str = "hyperparameters") -> dict[str, Any]:
    """The validated settings of ``env_id``: its entry (or ``default``'s), in a normal form.

    The result holds ``policy``, ``n_timesteps`` (None when the entry has none), ``n_envs``, ``normalize``
    (bool or mapping), ``env_kwargs``, the run's ``eval_freq`` / ``eval_episodes`` / ``eval_seed`` (from the
    :data:`EVAL_CALLBACK` entry, else :data:`PIPELINE_DEFAULTS`), ``checkpoint_freq``
    (:data:`SAVE_FREQ_DEFAULTS`), ``keep_checkpoints``, ``save_replay_buffer``, then the algorithm's
    hyperparameters with ``policy_kwargs`` as a mapping naming its activation (``"tanh"``). JSON-serialisable:
    it is what a run's ``config.json`` records. The command line's flags override the run settings.
    """
    key, entry = select_entry(table, env_id, source)
    where = f"{source} [{key}]"
    validate_hyperparams(entry, algo, where)
    if "policy" not in entry:
        raise HyperparameterError(f"{where}: policy is required (rl-zoo3 passes it to the algorithm): add "
                                  f"'policy: MlpPolicy'. Each entry is complete on its own; none is laid over "
                                  f"'default'")
    out: dict[str, Any] = {"policy": entry.pop("policy"), "n_timesteps": entry.pop("n_timesteps", None),
                           "n_envs": entry.pop("n_envs", 1), "normalize": _normal_normalize(
                               entry.pop("normalize", False), where),
                           "env_kwargs": dict(entry.pop("env_kwargs", None) or {})}
    settings = _callback_settings(entry.pop("callback", None), where)
    out.update({name: settings.get(name, PIPELINE_DEFAULTS[name])
                for name in ("eval_freq", "eval_episodes", "eval_seed")})
    out["checkpoint_freq"] = SAVE_FREQ_DEFAULTS[algo]
    out["keep_checkpoints"] = PIPELINE_DEFAULTS["keep_checkpoints"]
    out["save_replay_buffer"] = PIPELINE_DEFAULTS["save_replay_buffer"]
    for name, value in entry.items():
        if name == "policy_kwargs":
            value = {k: (str(v) if isinstance(v, _Activation) else v)
                     for k, v in _normal_policy_kwargs(value, where).items()}
        out[name] = value
    return out


# -- safe reading of the zoo's Python-literal strings -------------------------------------------------------------
def parse_python_literal(text: str, where: str = "hyperparameters"):
    """The value of a zoo hyperparameter string such as ``"dict(net_arch=[64, 64], activation_fn=nn.Tanh)"``.

    Reads ``dict(key=value, ...)``, ``{...}``, lists, tuples, numbers (with a sign), strings, ``True`` /
    ``False`` / ``None`` and ``nn.<Activation>`` (``th.nn.`` and ``torch.nn.`` too) for the activations of
    :data:`ACTIVATIONS`; anything else is a :class:`HyperparameterError`. Nothing is evaluated.
    """
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise HyperparameterError(f"{where}: {text!r} is not a Python expression: {exc.msg}") from None
    return _literal(tree.body, text, where)


def _literal(node, text: str, where: str):
    def fail(part) -> HyperparameterError:
        names = ", ".join(f"nn.{c}" for c in _ACTIVATION_CLASSES)
        return HyperparameterError(
            f"{where}: cannot read {ast.unparse(part)!r} in {text!r}: auv-train never evaluates code, and reads "
            f"only dict(...), {{...}}, lists, numbers, strings, True/False/None and the activations {names}")

    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float, str, bool, type(None))):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)) \
            and isinstance(node.operand, ast.Constant) and is_finite_real(node.operand.value):
        return -node.operand.value if isinstance(node.op, ast.USub) else node.operand.value
    if isinstance(node, (ast.List, ast.Tuple)):
        return [_literal(e, text, where) for e in node.elts]
    if isinstance(node, ast.Dict):
        out = {}
        for k, v in zip(node.keys, node.values, strict=True):
            if not (isinstance(k, ast.Constant) and isinstance(k.value, str)):
                raise fail(k if k is not None else node)
            out[k.value] = _literal(v, text, where)
        return out
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" \
            and not node.args and all(kw.arg is not None for kw in node.keywords):
        return {kw.arg: _literal(kw.value, text, where) for kw in node.keywords}
    if isinstance(node, ast.Attribute) and ast.unparse(node.value) in ("nn", "th.nn", "torch.nn"):
        if node.attr in _ACTIVATION_CLASSES:
            return _Activation(_ACTIVATION_CLASSES[node.attr])
        raise HyperparameterError(f"{where}: unknown activation {ast.unparse(node)!r}"
                                  f"{_hint('nn.' + node.attr, ['nn.' + c for c in _ACTIVATION_CLASSES])} "
                                  f"(known: {', '.join('nn.' + c for c in _ACTIVATION_CLASSES)})")
    raise fail(node)


def _normal_policy_kwargs(value, where: str) -> dict[str, Any]:
    """policy_kwargs as a mapping; activations only as named in the zoo's string form."""
    if isinstance(value, str):
        value = parse_python_literal(value, f"{where}: policy_kwargs")
    elif isinstance(value, Mapping) and "activation_fn" in value and not isinstance(value["activation_fn"],
                                                                                   _Activation):
        act = value["activation_fn"]
        cls = next((c for c, n in _ACTIVATION_CLASSES.items() if n == act), None)
        example = f"nn.{cls}" if cls else "nn.Tanh"
        raise HyperparameterError(
            f"{where}: policy_kwargs.activation_fn {act!r}: rl-zoo3 cannot read an activation named in a YAML "
            f"mapping; write policy_kwargs as the string the zoo evaluates, e.g. "
            f"\"dict(net_arch=[64, 64], activation_fn={example})\" (activations: "
            f"{', '.join('nn.' + c for c in _ACTIVATION_CLASSES)})")
    if not isinstance(value, Mapping):
        raise HyperparameterError(f"{where}: policy_kwargs must be a mapping or a \"dict(...)\" string, "
                                  f"got {value!r}")
    return dict(value)


def _normal_normalize(value, where: str):
    if isinstance(value, str) and value.strip().startswith(("dict(", "{")):   # the zoo's "dict(norm_obs=...)"
        value = parse_python_literal(value, f"{where}: normalize")
    return dict(value) if isinstance(value, Mapping) else value


def _callback_settings(value, where: str) -> dict[str, Any]:
    """The keyword arguments of the :data:`EVAL_CALLBACK` entry of ``callback`` ({} when there is none)."""
    if value is None:
        return {}
    items = value if isinstance(value, list) else [value]
    found: dict[str, Any] = {}
    for item in items:
        if isinstance(item, str):
            name, kwargs = item, {}
        elif isinstance(item, Mapping) and len(item) == 1:
            name, kwargs = next(iter(item.items()))
            kwargs = {} if kwargs is None else kwargs
        else:
            raise HyperparameterError(f"{where}: callback entries are a class name or a one-key mapping "
                                      f"{{name: {{keyword: value}}}}, got {item!r}")
        if name != EVAL_CALLBACK:
            raise HyperparameterError(f"{where}: callback {name!r}: auv-train runs only {EVAL_CALLBACK!r}"
                                      f"{_hint(name, [EVAL_CALLBACK])} (other callbacks: train with "
                                      f"python -m rl_zoo3.train)")
        if not isinstance(kwargs, Mapping):
            raise HyperparameterError(f"{where}: callback {name}: keyword arguments must be a mapping, "
                                      f"got {kwargs!r}")
        for key, val in kwargs.items():
            if key not in _EVAL_CALLBACK_KEYS:
                raise HyperparameterError(f"{where}: callback {name}: unknown keyword {key!r}"
                                          f"{_hint(key, _EVAL_CALLBACK_KEYS)} "
                                          f"(valid: {', '.join(_EVAL_CALLBACK_KEYS)})")
            label = f"callback {name}: {key}"
            if key in ("eval_freq", "eval_episodes"):
                _check(where, label, val, is_integer(val) and val > 0, "a positive integer")
            elif key == "eval_seed":
                _check(where, label, val, is_integer(val) and val >= 0, "a non-negative integer")
            elif key == "log_path":
                _check(where, label, val, val is None or isinstance(val, str), "a folder path or null")
            elif key == "deterministic":
                _check(where, label, val, isinstance(val, bool), "true or false")
            else:
                _check(where, label, val, val in (0, 1, 2) and not isinstance(val, bool), "0, 1 or 2")
        found.update(kwargs)
    return found


# -- value checks ---------------------------------------------------------------------------------------------
def _schedule_ok(v, low: float, high: float | None = None) -> bool:
    if isinstance(v, str) and v.startswith("lin_"):
        try:
            v = float(v[4:])
        except ValueError:
            return False
    return is_finite_real(v) and v > low and (high is None or v <= high)


def _positive_float_text(text: str) -> bool:
    try:
        value = float(text)
    except ValueError:
        return False
    return math.isfinite(value) and value > 0


def _check(where: str, key: str, value, ok: bool, expected: str) -> None:
    if not ok:
        raise HyperparameterError(f"{where}: {key} must be {expected}, got {value!r}")


def _train_freq_ok(value) -> bool:
    return (is_integer(value) and value > 0) or (
        isinstance(value, (list, tuple)) and len(value) == 2 and is_integer(value[0]) and value[0] > 0
        and value[1] in ("step", "episode"))


# The keys whose value one rule checks: key -> (whether a value is valid, what a valid value is).
_VALUE_RULES: dict[str, tuple[Callable[[Any], bool], str]] = {
    **dict.fromkeys(("n_steps", "batch_size", "n_epochs", "buffer_size", "policy_delay", "target_update_interval",
                     "n_timesteps", "n_envs", "stats_window_size"),
                    (lambda v: is_integer(v) and v > 0, "a positive integer")),
    "learning_starts": (lambda v: is_integer(v) and v >= 0, "a non-negative integer"),
    **dict.fromkeys(("gamma", "gae_lambda", "tau"),
                    (lambda v: is_finite_real(v) and 0.0 < v <= 1.0, "a number in (0, 1]")),
    **dict.fromkeys(("vf_coef", "target_policy_noise", "target_noise_clip"),
                    (lambda v: is_finite_real(v) and v >= 0, "a number >= 0")),
    **dict.fromkeys(("max_grad_norm", "target_kl"),
                    (lambda v: v is None or (is_finite_real(v) and v > 0), "a number > 0 or null")),
    **dict.fromkeys(("normalize_advantage", "use_sde", "use_sde_at_warmup", "optimize_memory_usage"),
                    (lambda v: isinstance(v, bool), "true or false")),
    "policy": (lambda v: v == "MlpPolicy", "'MlpPolicy' (observations are flat vectors)"),
    "learning_rate": (lambda v: _schedule_ok(v, 0.0), "a number > 0 or 'lin_<number>' (linear decay)"),
    # rl-zoo3 turns these into schedules and rejects null: leave clip_range_vf out for "no clipping".
    **dict.fromkeys(("clip_range", "clip_range_vf"),
                    (lambda v: _schedule_ok(v, 0.0), "a number > 0 or 'lin_<number>'")),
    "target_entropy": (lambda v: v == "auto" or is_finite_real(v), "'auto' or a number"),
    "sde_sample_freq": (lambda v: is_integer(v) and v >= -1, "an integer >= -1 (-1: one noise draw per rollout)"),
    "gradient_steps": (lambda v: is_integer(v) and (v > 0 or v == -1), "a positive integer or -1"),
    "train_freq": (_train_freq_ok, "a positive integer or [n, 'step' | 'episode']"),
    "env_kwargs": (lambda v: v is None or isinstance(v, Mapping), "a mapping of env options"),
    **dict.fromkeys(("rollout_buffer_kwargs", "replay_buffer_kwargs"),
                    (lambda v: v is None or isinstance(v, Mapping), "a mapping or null")),
}


def _hint(name, valid) -> str:
    """The "did you mean" of a hyperparameter message (a looser match than the default: keys are short)."""
    return did_you_mean(name, valid, cutoff=0.5)


def validate_hyperparams(entry: Mapping[str, Any], algo: str, where: str = "hyperparameters") -> None:
    """Raise :class:`HyperparameterError` for an unknown key or a value of the wrong type or range."""
    keys = valid_keys(algo)
    for key, value in entry.items():
        _validate_key(key, value, algo, keys, where)
        _validate_value(entry, key, value, algo, where)


def _validate_key(key: str, value, algo: str, keys: set[str], where: str) -> None:
    """``key`` is one of ``algo``'s hyperparameters ``keys``; a run flag, an rl-zoo3 option auv-train does not
    run, SB3's own ``action_noise`` and an unknown key are refused, each with its fix."""
    if key in _MOVED:
        flag = _MOVED[key]
        hint = (f" or in the callback entry ({EVAL_CALLBACK}: {{{key}: ...}})"
                if key in _EVAL_CALLBACK_KEYS else "")
        raise HyperparameterError(f"{where}: {key} is not a hyperparameter (rl-zoo3 layout): give "
                                  f"{flag} on the command line{hint}")
    if key in _ZOO_ONLY:
        raise HyperparameterError(f"{where}: {key} is an rl-zoo3 option auv-train does not run: train with "
                                  f"python -m rl_zoo3.train, or drop it")
    if key == "action_noise" and value is not None:
        raise HyperparameterError(f"{where}: action_noise: give the zoo's noise_type (normal or "
                                  f"ornstein-uhlenbeck) and noise_std instead, e.g. noise_type: normal, "
                                  f"noise_std: 0.1")
    if key not in keys:
        raise HyperparameterError(f"{where}: unknown hyperparameter {key!r} for {algo}{_hint(key, keys)} "
                                  f"(valid: {', '.join(sorted(keys))})")


def _validate_value(entry: Mapping[str, Any], key: str, value, algo: str, where: str) -> None:
    """``value`` is of the type and in the range ``key`` takes (:data:`_VALUE_RULES`, else the key's own check)."""
    rule = _VALUE_RULES.get(key)
    if rule is not None:
        ok, expected = rule
        _check(where, key, value, ok(value), expected)
    elif key == "ent_coef":
        _validate_ent_coef(value, algo, where)
    elif key in ("noise_type", "noise_std"):
        _validate_noise(entry, key, value, algo, where)
    elif key == "normalize":
        _validate_normalize(_normal_normalize(value, where), where)
    elif key == "policy_kwargs":
        _validate_policy_kwargs(_normal_policy_kwargs(value, where), where)
    elif key == "callback":
        _callback_settings(value, where)


def _validate_ent_coef(value, algo: str, where: str) -> None:
    """A number >= 0; for SAC also ``auto`` or ``auto_<initial>``."""
    ok = is_finite_real(value) and value >= 0
    if algo == "sac" and isinstance(value, str):
        ok = value == "auto" or (value.startswith("auto_") and _positive_float_text(value[5:]))
    _check(where, "ent_coef", value, ok, "a number >= 0" + (" or 'auto' / 'auto_<initial>'" if algo == "sac"
                                                          else ""))


def _validate_noise(entry: Mapping[str, Any], key: str, value, algo: str, where: str) -> None:
    """The zoo's action noise: ``noise_type`` (off-policy algorithms only) and ``noise_std``, each given with the
    other."""
    if key == "noise_type":
        if algo not in OFF_POLICY:
            raise HyperparameterError(f"{where}: noise_type is for the off-policy algorithms "
                                      f"({', '.join(OFF_POLICY)})")
        _check(where, key, value, value in _NOISE_TYPES, f"one of {', '.join(_NOISE_TYPES)}")
        if "noise_std" not in entry:
            raise HyperparameterError(f"{where}: noise_type needs noise_std (the noise's standard deviation, "
                                      f"in normalised action units)")
    else:
        _check(where, key, value, is_finite_real(value) and value > 0, "a number > 0")
        if "noise_type" not in entry:
            raise HyperparameterError(f"{where}: noise_std needs noise_type ({', '.join(_NOISE_TYPES)})")


def _validate_normalize(value, where: str) -> None:
    if isinstance(value, Mapping):
        for sub, val in value.items():
            if sub not in _NORMALIZE_KEYS:
                raise HyperparameterError(f"{where}: unknown normalize option {sub!r}{_hint(sub, _NORMALIZE_KEYS)} "
                                          f"(valid: {', '.join(sorted(_NORMALIZE_KEYS))})")
            kind = _NORMALIZE_KEYS[sub]
            ok = isinstance(val, bool) if kind is bool else (is_finite_real(val) and val > 0)
            _check(where, f"normalize.{sub}", val, ok, "true or false" if kind is bool else "a number > 0")
    else:
        _check(where, "normalize", value, isinstance(value, bool), "true, false or a mapping of VecNormalize options")


def _validate_policy_kwargs(value: Mapping[str, Any], where: str) -> None:
    for key, val in value.items():
        if key not in _POLICY_KWARGS:
            raise HyperparameterError(f"{where}: unknown policy_kwargs key {key!r}{_hint(key, _POLICY_KWARGS)} "
                                      f"(valid: {', '.join(sorted(_POLICY_KWARGS))})")
        if key == "net_arch":
            def layers(v):
                return isinstance(v, list) and all(is_integer(n) and n > 0 for n in v)
            ok = layers(val) or (isinstance(val, Mapping) and val and all(
                k in ("pi", "vf", "qf") and layers(v) for k, v in val.items()))
            _check(where, "policy_kwargs.net_arch", val, ok,
                   "a list of layer widths or a mapping with pi/vf/qf lists (e.g. dict(pi=[64, 64], vf=[64, 64]))")
        elif key == "activation_fn":
            if not isinstance(val, _Activation):
                raise HyperparameterError(f"{where}: policy_kwargs.activation_fn must be one of "
                                          f"{', '.join('nn.' + c for c in _ACTIVATION_CLASSES)}, got {val!r}")
        elif key == "log_std_init":
            _check(where, "policy_kwargs.log_std_init", val, is_finite_real(val), "a number")
        elif key == "n_critics":
            _check(where, "policy_kwargs.n_critics", val, is_integer(val) and val > 0, "a positive integer")
        elif key == "optimizer_kwargs":
            _check(where, "policy_kwargs.optimizer_kwargs", val, isinstance(val, Mapping), "a mapping")
        else:
            _check(where, f"policy_kwargs.{key}", val, isinstance(val, bool), "true or false")


# -- building the algorithm's arguments -----------------------------------------------------------------------
def linear_schedule(initial: float) -> Callable[[float], float]:
    """A schedule from ``initial`` (start of training) linearly down to 0 (end): rl-zoo3's ``lin_<x>``."""
    initial = float(initial)

    def schedule(progress_remaining: float) -> float:
        return progress_remaining * initial

    return schedule


def _schedule(value):
    if isinstance(value, str) and value.startswith("lin_"):
        return linear_schedule(float(value[4:]))
    return float(value)


def build_algo_kwargs(hp: Mapping[str, Any], algo: str, action_dim: int) -> dict[str, Any]:
    """The constructor keyword arguments of ``algo`` from resolved hyperparameters (pipeline keys dropped)."""
    import numpy as np
    import torch.nn as nn

    out: dict[str, Any] = {}
    for key, value in hp.items():
        if key not in algo_keys(algo):
            continue
        if key in ("learning_rate", "clip_range", "clip_range_vf"):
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
        out[key] = value
    noise = hp.get("noise_type")
    if noise is not None:
        from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

        cls = NormalActionNoise if noise == "normal" else OrnsteinUhlenbeckActionNoise
        out["action_noise"] = cls(mean=np.zeros(action_dim), sigma=float(hp["noise_std"]) * np.ones(action_dim))
    return out


def normalize_kwargs(value) -> dict[str, Any] | None:
    """VecNormalize options from the ``normalize`` hyperparameter (None = no normalisation)."""
    if value is False:
        return None
    if value is True:
        return {}
    return dict(value)


def int_at_least(name: str, low: int):
    """An argparse type of auv-train and auv-sweep: an integer >= ``low`` (1: "a positive integer", 0: "a
    non-negative integer")."""
    allowed = "a positive integer" if low == 1 else "a non-negative integer" if low == 0 else f"an integer >= {low}"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be {allowed}, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"{name} must be {allowed}, got {text!r}")
        return value
    return parse
