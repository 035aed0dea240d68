"""The ``config.json`` of a run folder: what a saved model was trained on, and with which settings.

``auv-train`` writes it when a run starts (and again as the run's status changes, and into every checkpoint),
``agents.imitate`` beside each model it saves, ``agents.export`` into an export; :mod:`baselines.model_policy`
reads it to fly the model with the env options it was trained with. :class:`RunConfig` is its one schema::

    {"algo": "ppo", "env_id": "auv_current_env/R2D4-v0", "scenario": "vortex-pair-3",
     "env_kwargs": {"action_mode": "heading-los", ...}, "hyperparameters": {...}, "seed": 0, ...}

Only ``env_kwargs`` is required (``{"env_kwargs": {}}`` beside a model trained on the env's defaults is a valid
file). A key the schema does not name (an imitation run's ``method`` and ``task``, an export's
``exported_from``, a finished run's ``wall_time_s``) is kept in :attr:`RunConfig.extra`, in file order, so a file
read and written again keeps every key.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from auv_current_env import checks
from auv_current_env.io import short_repr

__all__ = ["RunConfig"]


def _string(value) -> bool:
    return isinstance(value, str)


def _object(value) -> bool:
    return isinstance(value, dict)


def _integers(value) -> bool:
    return isinstance(value, list) and all(checks.is_integer(v) for v in value)


def _flag(value) -> bool:
    return isinstance(value, bool)


#: The JSON kind of each schema key and its test (None, or a missing key, is "absent").
_KINDS = {"algo": ("string", _string), "env_id": ("string", _string), "scenario": ("string", _string),
          "env_kwargs": ("object", _object), "hyperparameters": ("object", _object),
          "hyperparams_file": ("string", _string), "seed": ("integer", checks.is_integer),
          "timesteps": ("integer", checks.is_integer), "n_envs": ("integer", checks.is_integer),
          "randomized_scenario": ("true or false", _flag), "scenario_fingerprint": ("string", _string),
          "eval_seeds": ("list of integers", _integers), "versions": ("object", _object),
          "status": ("string", _string)}


@dataclass(frozen=True, kw_only=True)
class RunConfig:
    """One run's ``config.json`` (see the module docstring); the fields in the order the file lists them.

    ``env_kwargs`` are the env options the model was trained with, without the scenario (the scenario flown is
    the evaluator's); ``scenario_fingerprint`` is a fixed training scenario's
    :func:`baselines.reference.field_fingerprint` (None for a random one, whose ``randomized_scenario`` is
    true). ``hyperparams_file`` to ``status`` are ``auv-train``'s: its hyperparameter file, total environment
    steps, parallel envs, evaluation seeds, package versions and the run's state (``created``, ``training``,
    ``completed``, ``interrupted at N steps``). A field that is None is absent from the file, except
    ``scenario_fingerprint``, written as null.
    """

    algo: str | None = None
    env_id: str | None = None
    scenario: str | None = None
    env_kwargs: dict[str, Any]
    hyperparameters: dict[str, Any] | None = None
    hyperparams_file: str | None = None
    seed: int | None = None
    timesteps: int | None = None
    n_envs: int | None = None
    randomized_scenario: bool | None = None
    scenario_fingerprint: str | None = None
    eval_seeds: list[int] | None = None
    versions: dict[str, str] | None = None
    status: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """The JSON object of ``config.json``: the schema's fields that are set, then :attr:`extra`."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "extra"
               and (getattr(self, f.name) is not None or f.name == "scenario_fingerprint")}
        return {**out, **self.extra}

    @classmethod
    def from_json(cls, data: Any, source: str) -> RunConfig:
        """The run configuration in ``data`` (a parsed ``config.json``, from ``source``, the file's name in
        messages); ``ValueError`` unless it is a JSON object with ``env_kwargs`` and every schema key it holds has
        its JSON kind."""
        if not isinstance(data, Mapping):
            raise ValueError(f"the run configuration {source!r} must hold a JSON object, got {type(data).__name__}")
        if not isinstance(data.get("env_kwargs"), dict):
            raise ValueError(f"the run configuration {source!r} has no env_kwargs (the env options the model was "
                             "trained with, a JSON object; {} for the env's defaults)")
        for key, (kind, test) in _KINDS.items():
            value = data.get(key)
            if value is not None and not test(value):
                raise ValueError(f"the run configuration {source!r} is damaged: {key} must be a JSON {kind}, got "
                                 f"{short_repr(value)}")
        return cls(**{k: data[k] for k in _KINDS if k in data},
                   extra={k: v for k, v in data.items() if k not in _KINDS})

    def replace(self, **changes) -> RunConfig:
        """A copy with ``changes``: schema fields by name, any other key into :attr:`extra`."""
        fields = {k: v for k, v in changes.items() if k in _KINDS}
        extra = {k: v for k, v in changes.items() if k not in _KINDS}
        return dataclasses.replace(self, **fields, extra={**self.extra, **extra}) if extra else \
            dataclasses.replace(self, **fields)
