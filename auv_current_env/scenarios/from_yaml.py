"""Fields and scenarios from plain data: the YAML scenario files.

:func:`field_from_config` builds a current field from ``{"type": ..., parameters}``, :func:`scenario_from_dict`
a scenario from the file's layout, :func:`load_scenario_file` reads a file. Unknown keys are refused with the
closest valid name, a YAML boolean where a number belongs is refused rather than read as 0 or 1, and a number
PyYAML leaves as text because YAML 1.1 wants a dot in it (``h: 1e3``) is read as YAML 1.2 reads it, a float.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from auv_current_env import currents as cur
from auv_current_env.checks import holds_bool, is_finite_real
from auv_current_env.io import read_yaml, short_repr, unknown_name_error
from auv_current_env.scenarios.scenario import DESIGN_SPEED, Scenario

__all__ = ["field_from_config", "scenario_from_dict", "load_scenario_file"]

# Keys whose values are text, dates or flags (a gridded field's land mask: true/false or 1/0); every other key of a
# field or scenario takes numbers (or a field), where a YAML boolean is refused rather than read as 0 or 1.
_TEXT_KEYS = frozenset({"type", "name", "description", "field", "parts", "outside", "path", "u_var", "v_var",
                        "depth_method", "velocity_units", "time_window", "time_origin", "land"})


# YAML 1.2's float (core schema, without .inf/.nan): PyYAML reads YAML 1.1, where a float needs a dot and a signed
# exponent, so ``1e3`` or ``1.5e3`` arrive as text.
_YAML12_FLOAT = re.compile(r"[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?")


def _yaml12_numbers(value: Any) -> Any:
    """``value`` with every string that YAML 1.2 reads as a finite number (``1e3``) read as a float, in lists too
    (an overflowing one, ``1e999``, stays text for the checks to refuse by its own spelling)."""
    if isinstance(value, str):
        return float(value) if _YAML12_FLOAT.fullmatch(value) and math.isfinite(float(value)) else value
    if isinstance(value, list):
        return [_yaml12_numbers(v) for v in value]
    return value


def _take(cfg: Mapping, allowed: Mapping[str, Any], what: str) -> dict:
    unknown = [k for k in cfg if not isinstance(k, str) or (k not in allowed and k != "type")]
    if unknown:
        raise unknown_name_error(unknown[0], list(allowed), f"{what} key")
    out = dict(allowed)
    out.update({k: v for k, v in cfg.items() if k != "type"})
    missing = [k for k, v in out.items() if v is _REQUIRED]
    if missing:
        raise ValueError(f"{what} needs key(s) {missing}")
    for key, value in out.items():
        if key not in _TEXT_KEYS and holds_bool(value):
            raise ValueError(f"{what}: {key} must be a number (or numbers), got the boolean {short_repr(value)}")
    return {k: v if k in _TEXT_KEYS else _yaml12_numbers(v) for k, v in out.items()}


_REQUIRED = object()

_FIELD_TYPES: dict[str, tuple[dict[str, Any], Callable[..., cur.CurrentField]]] = {
    "uniform": ({"u": 0.0, "v": 0.0}, lambda u, v: cur.UniformCurrent(u, v)),
    "linear": ({"v0": (0.0, 0.0), "A": ((0.0, 0.0), (0.0, 0.0)), "r0": (0.0, 0.0)},
               lambda v0, A, r0: cur.LinearCurrent(v0=v0, A=A, r0=r0)),
    "shear": ({"speed": DESIGN_SPEED, "h": 100.0}, lambda speed, h: cur.shear_current(speed, h)),
    "vortical-source": ({"x0": _REQUIRED, "y0": _REQUIRED, "m": _REQUIRED, "K": _REQUIRED, "speed_limit": None,
                         "core_radius": None},
                        lambda **k: cur.VorticalSource(**k)),
    "rankine-vortex": ({"x0": _REQUIRED, "y0": _REQUIRED, "circulation": _REQUIRED, "core_radius": _REQUIRED},
                       lambda **k: cur.RankineVortex(**k)),
    "double-gyre": ({"amplitude": _REQUIRED, "length": _REQUIRED, "epsilon": 0.0, "omega": 0.0, "x0": 0.0,
                     "y0": 0.0}, lambda **k: cur.DoubleGyre(**k)),
    "tidal": ({"mean": (0.0, 0.0), "amplitude": (0.0, 0.0), "period": cur.M2_PERIOD, "phase": 0.0},
              lambda **k: cur.TidalCurrent(**k)),
    "gridded": ({"x": _REQUIRED, "y": _REQUIRED, "u": _REQUIRED, "v": _REQUIRED, "t": None, "outside": "hold",
                 "land": None},
                lambda **k: cur.GriddedField(**k)),
    "netcdf": ({"path": _REQUIRED, "u_var": None, "v_var": None, "origin": None, "depth": None,
                "depth_method": "nearest", "region": None, "time_window": None, "time_origin": None,
                "outside": "hold", "velocity_units": None},
               lambda path, **k: cur.GriddedField.from_netcdf(path, **k)),
}


def field_from_config(cfg: Mapping, base_dir: str | os.PathLike | None = None) -> cur.CurrentField:
    """Build a current field from plain data: ``{"type": ..., parameters}``; ``"sum"`` takes ``parts``.

    Types: ``uniform``, ``linear``, ``shear``, ``vortical-source``, ``rankine-vortex``, ``double-gyre``,
    ``tidal``, ``gridded`` (inline arrays), ``netcdf`` (an ocean-model file, options of
    :func:`auv_current_env.currents.ocean.loader.field_from_netcdf`; a relative ``path`` is taken relative to
    ``base_dir``, the YAML file's folder) and ``sum``. Lengths in metres, speeds in m/s, times in seconds, the
    tidal phase in radians.
    """
    if not isinstance(cfg, Mapping) or "type" not in cfg:
        raise ValueError(f"a field must be a mapping with a 'type' key, got {short_repr(cfg)}")
    kind = cfg["type"]
    if not isinstance(kind, str):
        raise ValueError(f"a field's type must be a name ({', '.join([*_FIELD_TYPES, 'sum'])}), got "
                         f"{short_repr(kind)}")
    if kind == "sum":
        _take(cfg, {"parts": _REQUIRED}, "field 'sum'")
        parts = cfg["parts"]
        if not isinstance(parts, list) or not parts:
            raise ValueError("field 'sum' needs 'parts', a non-empty list of fields")
        return cur.SumField([field_from_config(p, base_dir) for p in parts])
    if kind not in _FIELD_TYPES:
        raise unknown_name_error(kind, [*_FIELD_TYPES, "sum"], "field type")
    defaults, build = _FIELD_TYPES[kind]
    kwargs = _take(cfg, defaults, f"field {kind!r}")
    if kind == "gridded":
        for key in ("x", "y", "u", "v", "t"):
            if kwargs[key] is not None:
                try:
                    kwargs[key] = np.asarray(kwargs[key], dtype=float)
                except (TypeError, ValueError, OverflowError):
                    raise ValueError(f"field 'gridded': {key} must be an array of numbers (nested lists), got "
                                     f"{short_repr(kwargs[key])}") from None
        if kwargs["land"] is not None:
            # the land mask (ny, nx): 1 (or true) at land nodes, 0 (or false) in water
            try:
                mask = np.asarray(kwargs["land"])
                ok = mask.dtype == bool or (mask.dtype.kind in "iuf" and bool(np.all((mask == 0) | (mask == 1))))
            except (TypeError, ValueError, OverflowError):
                ok = False
            if not ok:
                raise ValueError(f"field 'gridded': land must be an array (ny, nx) of 0/1 or true/false (1 at land "
                                 f"nodes), got {short_repr(kwargs['land'])}")
            kwargs["land"] = np.asarray(mask, dtype=bool)
    if kind == "netcdf":
        if not isinstance(kwargs["path"], str) or not kwargs["path"]:
            raise ValueError(f"field 'netcdf': path must be a file name (a string), got {short_repr(kwargs['path'])}")
        path = kwargs["path"]
        if base_dir is not None and not os.path.isabs(path):
            path = os.path.join(os.fspath(base_dir), path)
        kwargs["path"] = path
        kwargs = {k: v for k, v in kwargs.items() if v is not None or k == "path"}
    try:
        return build(**kwargs)
    except (TypeError, OverflowError) as exc:  # a wrong value type, or an integer too large for a float
        raise ValueError(f"field {kind!r}: {short_repr(str(exc), 400)}") from None


_SCENARIO_KEYS = {"name": None, "description": "", "field": _REQUIRED, "start": _REQUIRED, "goal": _REQUIRED,
                  "bounds": _REQUIRED, "time_limit": _REQUIRED, "start_heading_deg": None}


def scenario_from_dict(cfg: Mapping, default_name: str = "custom",
                       base_dir: str | os.PathLike | None = None) -> Scenario:
    """Build a scenario from plain data (the YAML layout; ``start_heading_deg`` in degrees)."""
    if not isinstance(cfg, Mapping):
        raise ValueError(f"a scenario must be a mapping of keys to values, got {type(cfg).__name__}")
    kw = _take(cfg, _SCENARIO_KEYS, "scenario")
    heading = kw["start_heading_deg"]
    if heading is not None and not is_finite_real(heading):
        raise ValueError(f"start_heading_deg must be a finite number of degrees (or absent), got "
                         f"{short_repr(heading)}")
    for key in ("name", "description"):
        if kw[key] is not None and not isinstance(kw[key], str):
            raise ValueError(f"scenario {key} must be text, got {short_repr(kw[key])}")
    return Scenario(
        name=str(kw["name"] or default_name), field=field_from_config(kw["field"], base_dir),
        start=kw["start"], goal=kw["goal"], bounds=kw["bounds"], time_limit=kw["time_limit"],
        start_heading=None if heading is None else math.radians(float(heading)),
        description=str(kw["description"]),
    )


def load_scenario_file(path: str | os.PathLike) -> Scenario:
    """Read a scenario from a YAML file (:func:`auv_current_env.io.read_yaml`: a regular file, ``yaml.SafeLoader``
    without aliases or duplicate keys)::

        name: cross-current
        description: 0.5 m/s across an 800 m leg
        field: {type: uniform, u: 0.0, v: 0.5}
        start: [-400, 0]
        goal: [400, 0]
        bounds: [-800, 800, -800, 800]
        time_limit: 1500
    """
    path = os.fspath(path)
    data = read_yaml(path, "scenario file")
    try:
        return scenario_from_dict(data, default_name=os.path.splitext(os.path.basename(path))[0],
                                  base_dir=os.path.dirname(os.path.abspath(path)))
    except ValueError as exc:
        raise ValueError(f"scenario file {short_repr(path)}: {exc}") from exc
    except (TypeError, OverflowError, RecursionError, ZeroDivisionError) as exc:
        # A value of a type or size no check above foresaw: still the file's fault, and still a ValueError.
        raise ValueError(f"scenario file {short_repr(path)}: a value of the wrong type or size "
                         f"({type(exc).__name__}: {short_repr(str(exc), 300)})") from exc
