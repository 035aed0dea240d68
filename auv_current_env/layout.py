"""The numbers the engines, the envs and the adapters share: array columns, outcome flags and reason codes.

Defined once here, numba-free, and imported by everything that reads or writes these arrays: the compiled
kernels (:mod:`auv_current_env.compiled`, where numba freezes them into the machine code, so this file is part
of the kernels' cache stamp), the numpy engine, the single and the vector env, and the SB3 adapter.

**Simulation array** ``sim``, one row of :data:`SIM_SIZE` float64 per vehicle: the state
``[x, y, psi, u_r, v_r, r, delta]`` (:mod:`auv_current_env.vehicle`), the autopilot's state, the simulated time,
and what the last control step measured (its duration, the goal distance before and after it, the current at
the vehicle). The envs' ``info`` is read from these columns.

**Geometry array** ``geo``, one row of :data:`GEO_SIZE` per vehicle: goal ``(x, y)``, bounds
``(xmin, xmax, ymin, ymax)`` and the time limit of the vehicle's episode.

**Configuration vector** ``cfg``, shared by all vehicles of an engine: action mode (index into
``simulation.ACTION_MODES``), ``physics_dt``, goal radius, design speed, deflection limit, the five autopilot
gains, the integrator (index into ``runge_kutta.INTEGRATORS``), then the model constants
(:class:`~auv_current_env.vehicle.ModelConstants` in field order, all but the cross-flow strips), the strip
count, the strip stations and the strip weights.

**Flags** (one per vehicle and control step, at most one set) say how the step ended; **reason codes** are
what the envs report, as integers in the engines' arrays and as the strings of :data:`REASON_NAMES` in
``info["reason"]``.
"""

from __future__ import annotations

import numpy as np

from auv_current_env.vehicle import ModelConstants

__all__ = [
    "SIM_STATE", "SIM_INTEGRAL", "SIM_REFERENCE", "SIM_TIME", "SIM_ELAPSED", "SIM_DIST_BEFORE", "SIM_DIST_AFTER",
    "SIM_CURRENT", "SIM_SIZE",
    "GEO_GOAL", "GEO_BOUNDS", "GEO_TIME_LIMIT", "GEO_SIZE",
    "CFG_MODE", "CFG_DT", "CFG_RADIUS", "CFG_SPEED", "CFG_MAX_DEFLECTION", "CFG_GAINS", "CFG_INTEGRATOR", "CFG_MODEL",
    "CFG_MODEL_SCALARS", "CFG_QUAD_COUNT",
    "FLAG_ARRIVED", "FLAG_LEFT", "FLAG_LAND", "FLAG_FAILED",
    "REASON_NONE", "REASON_GOAL", "REASON_LEFT", "REASON_TIME", "REASON_LAND", "REASON_NUMERICAL", "REASON_NAMES",
    "reason_name", "reason_names",
]

# -- the simulation array: one row per vehicle ------------------------------------------------------------------
SIM_STATE = 0          # 0..6: x, y, psi, u_r, v_r, r, delta
SIM_INTEGRAL = 7       # autopilot integrator [rad s]
SIM_REFERENCE = 8      # autopilot setpoint-filter state [rad] (NaN: unset, starts at the heading)
SIM_TIME = 9           # simulated time since reset [s]
SIM_ELAPSED = 10       # time spent in the last control step [s] (shorter on arrival)
SIM_DIST_BEFORE = 11   # distance to the goal before the last step [m]
SIM_DIST_AFTER = 12    # ... and after it (also after a reset)
SIM_CURRENT = 13       # 13, 14: current (u, v) at the vehicle now [m/s], still water where it is not finite
SIM_SIZE = 16          # one spare column

# -- the geometry array: one row per vehicle --------------------------------------------------------------------
GEO_GOAL = 0           # 0, 1: goal (x, y) [m]
GEO_BOUNDS = 2         # 2..5: xmin, xmax, ymin, ymax [m]
GEO_TIME_LIMIT = 6     # [s]
GEO_SIZE = 7

# -- the configuration vector -------------------------------------------------------------------------------------
CFG_MODE = 0
CFG_DT = 1
CFG_RADIUS = 2
CFG_SPEED = 3
CFG_MAX_DEFLECTION = 4
CFG_GAINS = 5                                       # 5..9: kp, ki, kd, setpoint_weight, max_deflection
CFG_INTEGRATOR = 10                                 # index into runge_kutta.INTEGRATORS
CFG_MODEL = 11                                      # the model constants start here
CFG_MODEL_SCALARS = len(ModelConstants._fields) - 2  # all fields but the strips (quad_x, quad_w)
CFG_QUAD_COUNT = CFG_MODEL + CFG_MODEL_SCALARS      # the strip count; stations and weights follow

# -- how a control step ended (one flag per vehicle, at most one set) ------------------------------------------
#: Reached the goal radius, left the domain, met a non-finite current (land), or the integration gave a
#: non-finite state in a finite current.
FLAG_ARRIVED, FLAG_LEFT, FLAG_LAND, FLAG_FAILED = 1, 2, 4, 8

# -- why an episode ended -----------------------------------------------------------------------------------------
#: Reason codes of ``simulation.step_outcome``, indices into :data:`REASON_NAMES`.
REASON_NONE, REASON_GOAL, REASON_LEFT, REASON_TIME, REASON_LAND, REASON_NUMERICAL = 0, 1, 2, 3, 4, 5
#: ``info["reason"]`` by code: ``""`` while running, so the key holds one type (``str``) at every step.
REASON_NAMES = ("", "goal", "left_domain", "time_limit", "land", "numerical_error")

_NAMES = np.array(REASON_NAMES, dtype=object)


def reason_name(code) -> str:
    """The ``info["reason"]`` string of one reason code."""
    return REASON_NAMES[int(code)]


def reason_names(codes: np.ndarray) -> np.ndarray:
    """The ``info["reason"]`` strings of an array of reason codes, as an object array of ``str``."""
    return _NAMES[codes]
