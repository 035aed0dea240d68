"""One reading of "which environment" for every command line: a Gymnasium id or a scenario.

``auv-eval --scenario`` and ``auv-train --env`` accept the same three spellings:

* a registered id, ``auv_current_env/R2D4-VortexPair3-v0``, also in Gymnasium's ``module:id`` form
  ``auv_current_env:auv_current_env/R2D4-VortexPair3-v0``;
* a built-in scenario name, ``vortex-pair-3`` (``auv-eval scenarios`` lists them);
* a YAML scenario file, ``my-scenario.yml``.

:func:`resolve_env` turns any of them into the registered id to make and the keyword arguments to make it
with; a scenario name or file becomes the generic ``auv_current_env/R2D4-v0`` with ``scenario=...``.
"""

from __future__ import annotations

import re
from typing import Any

import gymnasium as gym

from auv_current_env import ENV_IDS, GENERIC_ENV_ID

__all__ = ["resolve_env", "scenario_and_kwargs"]

_PACKAGE_PREFIX = "auv_current_env:"
# namespace/Name-vN: what Gymnasium ids look like (a YAML file ends in .yml / .yaml)
_ID_SHAPE = re.compile(r"^(?:[\w.-]+:)?[\w.-]+/[\w.-]+-v\d+$")


def resolve_env(spec: str) -> tuple[str, dict[str, Any]]:
    """``(env_id, kwargs)`` for a registered id (``module:id`` form too), a scenario name or a YAML file.

    ``kwargs`` are the id's registered keyword arguments (for a scenario, ``{"scenario": spec}`` on the generic
    id): ``gymnasium.make(env_id, **kwargs)`` builds the env. An id of another package or an unknown name is a
    ``ValueError`` that names the closest valid spelling.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(f"an env must be a registered id, a scenario name or a YAML file, got {spec!r}")
    text = spec.strip()
    if text.startswith(_PACKAGE_PREFIX):
        text = text[len(_PACKAGE_PREFIX):]
    if text in ENV_IDS or text == GENERIC_ENV_ID:
        return text, dict(gym.spec(text).kwargs)
    if _ID_SHAPE.match(text):
        from auv_current_env.io import unknown_name_error

        raise unknown_name_error(text, [*ENV_IDS, GENERIC_ENV_ID], "env id", cutoff=0.4)
    from auv_current_env.scenarios import get_factory

    get_factory(text)  # a scenario name or an existing YAML file, else a ValueError naming the closest name
    return GENERIC_ENV_ID, {"scenario": text}


def scenario_and_kwargs(spec: str) -> tuple[str, dict[str, Any]]:
    """The scenario (name or YAML path) behind ``spec`` and the other keyword arguments its id fixes."""
    _, kwargs = resolve_env(spec)
    kwargs = dict(kwargs)
    return kwargs.pop("scenario"), kwargs
