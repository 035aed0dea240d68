"""The minimum-time reference of a scenario, solved once and cached by the field's values.

Random scenarios build a new field object at every reset, so two envs flying the same seed hold equal but
distinct fields; the cache key is therefore a digest of the field's velocities and gradients at fixed sample
points (and of the start, goal and bounds), not the object's identity. Fields that mark land (ocean products)
are solved with the land as invalid water, so extremals that cross it are discarded.
"""

from __future__ import annotations

import hashlib

import numpy as np

from auv_current_env.scenarios import Scenario
from baselines.optimal import OptimalSolution, solve_min_time

__all__ = ["field_fingerprint", "reference_for", "water_mask"]


def water_mask(scenario: Scenario):
    """``valid(x, y)`` for the solver: True in water, or None when the scenario's field marks no land."""
    land = scenario.land
    if land is None:
        return None
    return lambda x, y: ~land(x, y)


def field_fingerprint(scenario: Scenario) -> str:
    """A digest identifying a scenario's field and geometry by its values (not by object identity)."""
    rng = np.random.default_rng(12345)
    b = scenario.bounds
    x = rng.uniform(b[0], b[1], 48)
    y = rng.uniform(b[2], b[3], 48)
    h = hashlib.sha1()
    for t in (0.0, 317.0, 1733.0):
        for arr in (*scenario.field.velocity(x, y, t), *scenario.field.gradient(x, y, t)):
            h.update(np.ascontiguousarray(arr, dtype=np.float64).tobytes())
    h.update(np.concatenate([scenario.start, scenario.goal, scenario.bounds]).tobytes())
    return h.hexdigest()


_REFERENCE_CACHE: dict[str, OptimalSolution] = {}


def reference_for(scenario: Scenario, speed: float, **solver_options) -> OptimalSolution:
    """The minimum-time reference of a scenario at the vehicle's ``speed`` [m/s] (its ``design_speed``), cached
    by :func:`field_fingerprint`, speed and options."""
    key = f"{field_fingerprint(scenario)}:{speed!r}:{sorted(solver_options.items())!r}"
    sol = _REFERENCE_CACHE.get(key)
    if sol is None:
        sol = solve_min_time(scenario.field, scenario.start, scenario.goal, speed,
                             **{"valid": water_mask(scenario), **solver_options})
        if len(_REFERENCE_CACHE) >= 1024:
            _REFERENCE_CACHE.clear()
        _REFERENCE_CACHE[key] = sol
    return sol
