"""The minimum-time reference of a scenario, solved once and cached by the field's values.

Random scenarios build a new field object at every reset, so two envs flying the same seed hold equal but
distinct fields; the cache key is therefore a digest of the field's velocities and gradients at fixed sample
points, rounded well above the float noise between machines (and of the start, goal and bounds), not the
object's identity. Fields that mark land (ocean products) are solved with the land as invalid water, so
extremals that cross it are discarded.
"""

from __future__ import annotations

import hashlib

import numpy as np

from auv_current_env.scenarios import Scenario
from auv_current_env.water import water_check
from baselines.optimal import OptimalSolution, solve_min_time

__all__ = ["field_fingerprint", "FINGERPRINT_RESOLUTION", "reference_for", "clearance_water", "plan_for",
           "PLAN_CLEARANCE"]


#: Resolution of the values :func:`field_fingerprint` hashes: velocities to 1e-9 m/s, gradients to 1e-12 1/s.
#: Far above the float noise between CPUs (numpy's ``exp``/``sin``/``cos`` differ in the last bit or two between
#: its AVX-512 and its other code paths: 1e-16 m/s on a 1 m/s current), far below any change of a field that
#: matters (a 1e-9 m/s current moves a vehicle 1 um in a 1000 s episode).
FINGERPRINT_RESOLUTION = {"velocity": 1e-9, "gradient": 1e-12}


def _quantised(values, step: float) -> bytes:
    """``values`` as multiples of ``step`` (float64 integers, exact below 2**53 steps), non-finite values kept
    as they are (NaN marks land) and -0 made +0: the bytes a fingerprint hashes."""
    arr = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(arr)
    out = np.where(finite, np.rint(np.where(finite, arr, 0.0) / step), arr) + 0.0
    out[np.isnan(out)] = np.nan          # one NaN bit pattern
    return np.ascontiguousarray(out).tobytes()


def field_fingerprint(scenario: Scenario) -> str:
    """A digest identifying a scenario's field and geometry by its values (not by object identity), the same on
    every machine: the velocities and gradients at 48 fixed points and three times, each rounded to
    :data:`FINGERPRINT_RESOLUTION`, and the start, goal and bounds exactly (SHA-256, 64 hex digits).

    The values are rounded because the last bits of sampled floats are not a property of the scenario: they
    depend on the CPU's code path (docs/architecture.md, "Reproducibility"). A value that lies within the noise
    of a rounding boundary could still tip; at a resolution of 1e-9 m/s over 864 values of order 1 m/s with
    noise of order 1e-16 m/s, that is a chance of order 1e-4 per scenario.
    """
    rng = np.random.default_rng(12345)
    b = scenario.bounds
    x = rng.uniform(b[0], b[1], 48)
    y = rng.uniform(b[2], b[3], 48)
    h = hashlib.sha256(b"field_fingerprint/2")
    for t in (0.0, 317.0, 1733.0):
        for arr in scenario.field.velocity(x, y, t):
            h.update(_quantised(arr, FINGERPRINT_RESOLUTION["velocity"]))
        for arr in scenario.field.gradient(x, y, t):
            h.update(_quantised(arr, FINGERPRINT_RESOLUTION["gradient"]))
    h.update(np.concatenate([scenario.start, scenario.goal, scenario.bounds]).astype(np.float64).tobytes())
    return h.hexdigest()


def _cached(cache: dict, key: str, size: int, make):
    """``cache[key]``, made by ``make()`` when missing; a cache holding ``size`` entries is emptied first, so its
    memory stays bounded (references and eroded water are cheap to make again next to a long evaluation)."""
    value = cache.get(key)
    if value is None:
        value = make()
        if len(cache) >= size:
            cache.clear()
        cache[key] = value
    return value


_REFERENCE_CACHE: dict[str, OptimalSolution] = {}


def reference_for(scenario: Scenario, speed: float, **solver_options) -> OptimalSolution:
    """The minimum-time reference of a scenario at the vehicle's ``speed`` [m/s] (its ``design_speed``), cached
    by :func:`field_fingerprint`, speed and options."""
    key = f"{field_fingerprint(scenario)}:{speed!r}:{sorted(solver_options.items())!r}"
    return _cached_solve(key, scenario, speed, lambda: water_check(scenario.field), solver_options)


def _cached_solve(key: str, scenario: Scenario, speed: float, water, solver_options) -> OptimalSolution:
    """``solve_min_time`` from the scenario's start to its goal in the water ``water()`` returns (called only
    when ``key`` is not cached yet), cached under ``key``."""
    return _cached(_REFERENCE_CACHE, key, 1024, lambda: solve_min_time(
        scenario.field, scenario.start, scenario.goal, speed, **{"valid": water(), **solver_options}))


#: Default clearance [m] of the optimal policies' plans near land (docs/land.md, "Flying it").
PLAN_CLEARANCE = 25.0

_WATER_CACHE: dict[str, object] = {}


def clearance_water(scenario: Scenario, clearance: float):
    """The scenario's water eroded by ``clearance`` [m] (:class:`baselines.optimal.clearance.ClearanceWater` over
    its bounds, from its start to its goal), cached by :func:`field_fingerprint`; None when the field marks no
    land."""
    from baselines.optimal.clearance import ClearanceWater

    in_water = water_check(scenario.field)
    if in_water is None:
        return None
    key = f"{field_fingerprint(scenario)}:{clearance!r}"
    return _cached(_WATER_CACHE, key, 64,
                   lambda: ClearanceWater(in_water, scenario.bounds, clearance, scenario.start, scenario.goal))


def plan_for(scenario: Scenario, speed: float, clearance: float | None = PLAN_CLEARANCE,
             **solver_options) -> OptimalSolution:
    """The plan an optimal policy flies: :func:`reference_for` in open water (or with ``clearance`` None or 0),
    else the minimum-time route in the water at least ``clearance`` [m] from land (:func:`clearance_water`),
    cached likewise. Its time is above the reference t*, which keeps the exact coast."""
    if clearance is None or clearance == 0 or scenario.land is None:
        return reference_for(scenario, speed, **solver_options)
    key = f"plan:{field_fingerprint(scenario)}:{speed!r}:{clearance!r}:{sorted(solver_options.items())!r}"
    return _cached_solve(key, scenario, speed, lambda: clearance_water(scenario, clearance), solver_options)
