"""Compiled (numba) control step for one vehicle or a batch: the fast path of the single and the vector env.

Nothing here is new physics. The kernels run the project's own sources, compiled:

* :func:`auv_current_env.vehicle.rhs`, the R2D4 model, unchanged (it is written with elementwise arithmetic
  for exactly this);
* :func:`auv_current_env.autopilot.pid_command` and :func:`auv_current_env.autopilot.wrap_angle`, compiled
  from their own code objects with ``np`` bound to :data:`_scalar_numpy`, scalar stand-ins for the handful of
  numpy functions they call (``asarray``, ``where``, ``clip``, ...), so the autopilot has one source too;
* :func:`auv_current_env.simulation.command_from_action` and
  :func:`auv_current_env.simulation.observation_terms`, the action scaling and the observation.

The control-step loop (:func:`_step_vehicle`) follows :func:`auv_current_env.simulation.advance` line by
line (RK4 substeps with the command held, the autopilot at every substep in heading modes, goal and domain
checks with the arrival time interpolated in the substep). The current fields are the exception: their numpy
methods broadcast over arrays with ``np.where`` branches, so each built-in field has a scalar kernel here
(:func:`_field_at`), fed by the compact description :func:`auv_current_env.currents.kernel_components`;
``tests/test_kernels.py`` checks every one of them, and the whole control step, against the numpy path.

The minimum-time solver (:mod:`baselines.optimal`) runs on the same field kernels: :func:`zermelo_sweep`
(its fixed-step RK4 sweep over initial headings), :func:`zermelo_dop853` (scipy's DOP853 algorithm, compiled,
for its Newton polish; :func:`dop853_evaluate` reads the dense output) and :func:`zermelo_eval`, all on
(2.1) + (2.21) as ``baselines.optimal.zermelo_rhs`` writes them.

No ``fastmath``: IEEE arithmetic in both paths, so they agree to rounding, and one compiled function serves
the single and the vector env, which therefore agree bit for bit.

This module is imported lazily (numba itself takes a few hundred milliseconds to import) and compiles on
first use; ``cache=True`` keeps the machine code in ``__pycache__``. Numba keys a cached function on its own
source file only, so :class:`_PackageCacheLocator` keys every kernel of the package on all the sources it
is compiled from: editing ``rhs`` recompiles the control step instead of silently running the old physics.
"""

from __future__ import annotations

import hashlib
import math
import os
import types
from collections import namedtuple

import numba
import numpy as np
from numba import njit, prange
from numba.core import caching as _caching
from numba.core import cgutils
from numba.core import types as _nbtypes
from numba.extending import intrinsic
from scipy.integrate import DOP853

from auv_current_env import autopilot, currents, simulation, vehicle
from auv_current_env.currents import (
    KERNEL_DOUBLE_GYRE,
    KERNEL_GRIDDED,
    KERNEL_LINEAR,
    KERNEL_RANKINE,
    KERNEL_TIDAL,
    KERNEL_UNIFORM,
    KERNEL_VORTICAL,
    kernel_components,
)
from auv_current_env.layout import (  # noqa: F401 - re-exported, the old names of the layout
    CFG_DT,
    CFG_GAINS,
    CFG_MAX_DEFLECTION,
    CFG_MODE,
    CFG_MODEL,
    CFG_MODEL_SCALARS,
    CFG_QUAD_COUNT,
    CFG_RADIUS,
    CFG_SPEED,
    FLAG_ARRIVED,
    FLAG_FAILED,
    FLAG_LAND,
    FLAG_LEFT,
    GEO_BOUNDS,
    GEO_GOAL,
    GEO_SIZE,
    GEO_TIME_LIMIT,
    SIM_CURRENT,
    SIM_DIST_AFTER,
    SIM_DIST_BEFORE,
    SIM_ELAPSED,
    SIM_INTEGRAL,
    SIM_REFERENCE,
    SIM_SIZE,
    SIM_STATE,
    SIM_TIME,
)
from auv_current_env.vehicle import ModelConstants

__all__ = ["BatchEngine", "FieldTable", "SIM_SIZE", "PARALLEL_THRESHOLD", "QUAD_TUPLE", "field_eval", "pack_config",
           "step_batch", "step_batch_parallel", "step_batch_wide", "step_batch_wide_parallel", "observe_batch",
           "outcome_batch",
           "zermelo_eval", "zermelo_sweep", "zermelo_dop853", "dop853_evaluate", "ENTRY_KERNELS", "needs_compiling"]

# ---------------------------------------------------------------------------------------------------------------
# Cache keyed on every source the kernels are compiled from
# ---------------------------------------------------------------------------------------------------------------

_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))
_SOURCES = [os.path.join(_PACKAGE_DIR, name)
            for name in ("_kernels.py", "layout.py", "vehicle.py", "autopilot.py", "simulation.py", "currents.py")]


def _sources_stamp() -> str:
    digest = hashlib.sha256(numba.__version__.encode())
    for path in _SOURCES:
        with open(path, "rb") as fh:
            digest.update(fh.read())
    return digest.hexdigest()


_STAMP = _sources_stamp()


class _PackageStampMixin:
    @classmethod
    def from_function(cls, py_func, py_file):
        if os.path.dirname(os.path.abspath(py_file)) != _PACKAGE_DIR:
            return None
        return super().from_function(py_func, py_file)

    def get_source_stamp(self):
        return _STAMP


class _PackageCacheLocator(_PackageStampMixin, _caching.InTreeCacheLocator):
    """In-tree cache (``__pycache__``) invalidated when any kernel source of the package changes."""


class _PackageUserWideCacheLocator(_PackageStampMixin, _caching.UserWideCacheLocator):
    """The same, in the user-wide cache directory, for a read-only installation."""


for _locator in (_PackageUserWideCacheLocator, _PackageCacheLocator):
    if _locator not in _caching.CacheImpl._locator_classes:
        _caching.CacheImpl._locator_classes.insert(0, _locator)

# error_model="numpy": a division by zero gives inf / nan as on the numpy path, and costs no check.
_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}
# Numba-level inlining for the small functions of the hot loop, each inlined at one call site only (inlining a
# body at many sites multiplies the compile time). Calls that stay calls pass arrays through reference counts.
_INLINE = {"cache": True, "nogil": True, "error_model": "numpy", "inline": "always"}

@intrinsic
def _borrow(typingctx, array):
    """A view of ``array`` that holds no reference count (its meminfo is null), for the hot loops.

    Numba reference-counts every array a function binds, and in the control step those counts (atomic
    increments and decrements at every inlined call, ~200 per env-step) cost 40 % of the serial kernel's time;
    with a null meminfo each is a null check. It is what numba's own ``prange`` workers get, and why the
    parallel kernel ran 1.4x faster per thread than the serial one (``docs/benchmarks.md``). Safe because the
    caller's array outlives the call and no borrowed view is stored or returned.
    """
    if not isinstance(array, _nbtypes.Array):
        return None

    def codegen(context, builder, signature, args):
        source = context.make_array(array)(context, builder, value=args[0])
        view = context.make_array(array)(context, builder)
        for name in ("parent", "nitems", "itemsize", "data", "shape", "strides"):
            setattr(view, name, getattr(source, name))
        view.meminfo = cgutils.get_null_value(view.meminfo.type)
        return view._getvalue()

    return array(array), codegen


# ---------------------------------------------------------------------------------------------------------------
# The project's sources, compiled
# ---------------------------------------------------------------------------------------------------------------


def _compile_with(fn, **globals_):
    """``fn``'s own code object compiled by numba, with some of its global names bound to other objects."""
    namespace = dict(fn.__globals__)
    namespace.update(globals_)
    clone = types.FunctionType(fn.__code__, namespace, fn.__name__, fn.__defaults__, fn.__closure__)
    clone.__qualname__ = fn.__qualname__
    clone.__module__ = fn.__module__
    return njit(**_INLINE)(clone)


@njit(**_INLINE)
def _np_asarray(value, dtype=None):
    return float(value)


@njit(**_INLINE)
def _np_where(condition, a, b):
    return a if condition else b


@njit(**_INLINE)
def _np_isnan(value):
    return math.isnan(value)


@njit(**_INLINE)
def _np_mod(a, b):
    return a % b  # Python's float modulo has numpy's sign convention (that of the divisor)


@njit(**_INLINE)
def _np_clip(value, low, high):
    return min(max(value, low), high)


@njit(**_INLINE)
def _np_abs(value):
    return abs(value)


@njit(**_INLINE)
def _np_arctan2(y, x):
    return math.atan2(y, x)


#: Scalar stand-ins for the numpy calls of the autopilot and the action scaling (numpy returns 0-d arrays
#: there, which numba would allocate on the heap at every substep).
_scalar_numpy = types.ModuleType("auv_current_env._kernels.scalar_numpy")
for _name, _value in {"asarray": _np_asarray, "where": _np_where, "isnan": _np_isnan, "mod": _np_mod,
                      "clip": _np_clip, "abs": _np_abs, "arctan2": _np_arctan2, "pi": np.pi}.items():
    setattr(_scalar_numpy, _name, _value)

rhs = njit(**_INLINE)(vehicle.rhs)
wrap_angle = _compile_with(autopilot.wrap_angle, np=_scalar_numpy)
pid_command = _compile_with(autopilot.pid_command, np=_scalar_numpy, wrap_angle=wrap_angle)
command_from_action = _compile_with(simulation.command_from_action, np=_scalar_numpy, wrap_angle=wrap_angle)
_body_frame = njit(**_INLINE)(simulation.body_frame)
observation_terms = _compile_with(simulation.observation_terms, body_frame=_body_frame)
step_outcome = _compile_with(simulation.step_outcome, step_reward=njit(**_INLINE)(simulation.step_reward))

#: What ``pid_command`` reads of its gains (attribute names of :class:`~auv_current_env.autopilot.PIDGains`).
_Gains = namedtuple("_Gains", "kp ki kd setpoint_weight max_deflection")

# ---------------------------------------------------------------------------------------------------------------
# Current fields
# ---------------------------------------------------------------------------------------------------------------

PARAMS_PER_COMPONENT = 16   # 8 of the field's own numbers, then (offset, size) of up to 4 arrays in the blob
_ARRAY_SLOTS = 8

_PHI_SERIES = currents._PHI_SERIES
_DPHI_SERIES = currents._DPHI_SERIES
_SERIES_BELOW = currents._SERIES_BELOW


@njit(**_INLINE)
def _horner(coefficients, a):
    out = coefficients[-1]
    for k in range(len(coefficients) - 2, -1, -1):
        out = out * a + coefficients[k]
    return out


@njit(**_INLINE)
def _vortical(p, k, x, y):
    x0, y0, m, K, rc = p[k, 0], p[k, 1], p[k, 2], p[k, 3], p[k, 4]
    dx, dy = x - x0, y - y0
    q = dx * dx + dy * dy
    rc2 = rc * rc
    a = q / rc2
    # currents._core_profile scaled to h = phi(a) / rc^2 and dh = phi'(a) / rc^4, with three shortcuts (each
    # moves the result by an ulp or two). Where exp(-a) - 1 loses nothing to cancellation (a >= 1) it replaces
    # expm1, three times dearer than exp here; beyond a = 50 exp(-a) no longer changes either sum, so phi = 1/a
    # and phi' = -1/a^2 are the formula's exact values, i.e. h = 1/q and dh = -h^2; and outside the series the
    # rc^2 and a factors cancel into 1/q, one division where there were five (divisions were the largest cost of
    # the control step after the trigonometry).
    if a < _SERIES_BELOW:
        h = _horner(_PHI_SERIES, a) / rc2
        dh = _horner(_DPHI_SERIES, a) / (rc2 * rc2)
    elif a > 50.0:
        h = 1.0 / q
        dh = -h * h
    else:
        decay = math.exp(-a)
        exp_m1 = decay - 1.0 if a >= 1.0 else math.expm1(-a)
        inv_q = 1.0 / q
        h = -exp_m1 * inv_q
        dh = (exp_m1 + a * decay) * (inv_q * inv_q)
    u_num = (m * dx - K * dy) * 2.0 * dh
    v_num = (m * dy + K * dx) * 2.0 * dh
    return ((m * dx - K * dy) * h, (m * dy + K * dx) * h,
            m * h + u_num * dx, -K * h + u_num * dy, K * h + v_num * dx, m * h + v_num * dy)


@njit(**_INLINE)
def _rankine(p, k, x, y):
    x0, y0, circulation, radius = p[k, 0], p[k, 1], p[k, 2], p[k, 3]
    scale = circulation / (2.0 * math.pi)
    dx, dy = x - x0, y - y0
    q = dx * dx + dy * dy
    if q <= radius ** 2:
        h = scale * (1.0 / radius ** 2)
        dh = scale * 0.0
    else:
        h = scale * (1.0 / q)
        dh = scale * (-1.0 / (q * q))
    cross = 2.0 * dx * dy * dh
    return -dy * h, dx * h, -cross, -h - 2.0 * dy * dy * dh, h + 2.0 * dx * dx * dh, cross


@njit(**_INLINE)
def _double_gyre(p, k, x, y, t):
    U, length, epsilon, omega, x0, y0 = p[k, 0], p[k, 1], p[k, 2], p[k, 3], p[k, 4], p[k, 5]
    xs = (x - x0) / length
    ys = (y - y0) / length
    a = epsilon * math.sin(omega * t)
    f = a * xs * xs + (1.0 - 2.0 * a) * xs
    df = 2.0 * a * xs + (1.0 - 2.0 * a)
    sin_f, cos_f = math.sin(np.pi * f), math.cos(np.pi * f)
    sin_y, cos_y = math.sin(np.pi * ys), math.cos(np.pi * ys)
    k = np.pi / length
    return (-U * sin_f * cos_y, U * cos_f * sin_y * df,
            -U * k * cos_f * df * cos_y, U * k * sin_f * sin_y,
            (U / length) * (-np.pi * sin_f * df * df + 2.0 * a * cos_f) * sin_y, U * k * cos_f * cos_y * df)


@njit(**_JIT)
def _locate(blob, offset, size, uniform, cells_per_unit, clamped):
    """Cell index, local coordinate and width on a grid axis, as ``currents._CellLocator.locate``."""
    last = size - 2
    if uniform != 0.0:
        estimate = (clamped - blob[offset]) * cells_per_unit
        if estimate != estimate:
            estimate = float(last)  # np.fmin / np.fmax drop NaN
        estimate = max(min(estimate, float(last)), 0.0)
        index = int(estimate)
    else:
        index = np.searchsorted(blob[offset:offset + size], clamped, side="right") - 1
        index = min(max(index, 0), last)
    lower = blob[offset + index]
    step = blob[offset + index + 1] - lower
    return index, (clamped - lower) / step, step


@njit(**_JIT)
def _hermite(s, step):
    """Cubic Hermite basis ``[end][order]`` on a cell and its derivative, as ``currents._hermite_basis``."""
    s2 = s * s
    s3 = s2 * s
    b00 = 2 * s3 - 3 * s2 + 1
    b10 = 3 * s2 - 2 * s3
    b01 = (s3 - 2 * s2 + s) * step
    b11 = (s3 - s2) * step
    d00 = (6 * s2 - 6 * s) / step
    d10 = -d00
    d01 = 3 * s2 - 4 * s + 1
    d11 = 3 * s2 - 2 * s
    return b00, b01, b10, b11, d00, d01, d10, d11


@njit(**_JIT)
def _bicubic_slice(nodal, base, nx, s_x, step_x, s_y, step_y):
    """Velocity and its x and y derivatives on one time slice; ``base`` is the cell's lower-left node."""
    bx00, bx01, bx10, bx11, dx00, dx01, dx10, dx11 = _hermite(s_x, step_x)
    by00, by01, by10, by11, dy00, dy01, dy10, dy11 = _hermite(s_y, step_y)
    u = v = u_x = v_x = u_y = v_y = 0.0
    for f in range(2):
        r0 = (base + f * nx) * 8       # x end 0
        r1 = r0 + 8                     # x end 1
        if f == 0:
            wy0, wy1, dwy0, dwy1 = by00, by01, dy00, dy01
        else:
            wy0, wy1, dwy0, dwy1 = by10, by11, dy10, dy11
        for b in range(2):
            wy = wy0 if b == 0 else wy1
            dwy = dwy0 if b == 0 else dwy1
            for c in range(2):
                k = b * 2 + c  # row layout (x order a, y order b, component c): a * 4 + b * 2 + c
                along = (bx00 * nodal[r0 + k] + bx01 * nodal[r0 + 4 + k]
                         + bx10 * nodal[r1 + k] + bx11 * nodal[r1 + 4 + k])
                d_along = (dx00 * nodal[r0 + k] + dx01 * nodal[r0 + 4 + k]
                           + dx10 * nodal[r1 + k] + dx11 * nodal[r1 + 4 + k])
                if c == 0:
                    u += wy * along
                    u_x += wy * d_along
                    u_y += dwy * along
                else:
                    v += wy * along
                    v_x += wy * d_along
                    v_y += dwy * along
    return u, v, u_x, u_y, v_x, v_y


@njit(**_JIT)
def _gridded(p, blob, x, y, t):
    outside = p[0]
    ox, nx, oy, ny = int(p[8]), int(p[9]), int(p[10]), int(p[11])
    ot, nt, on = int(p[12]), int(p[13]), int(p[14])
    x_lo, x_hi = blob[ox], blob[ox + nx - 1]
    y_lo, y_hi = blob[oy], blob[oy + ny - 1]
    off_x = x < x_lo or x > x_hi
    off_y = y < y_lo or y > y_hi
    if outside != 0.0 and (off_x or off_y):
        fill = 0.0 if outside == 1.0 else np.nan
        return fill, fill, fill, fill, fill, fill
    xc = x_lo if x < x_lo else (x_hi if x > x_hi else x)
    yc = y_lo if y < y_lo else (y_hi if y > y_hi else y)
    ix, s_x, step_x = _locate(blob, ox, nx, p[2], p[3], xc)
    iy, s_y, step_y = _locate(blob, oy, ny, p[4], p[5], yc)
    nodal = blob[on:]
    cell = iy * nx + ix
    if p[1] != 0.0:  # steady
        u, v, u_x, u_y, v_x, v_y = _bicubic_slice(nodal, cell, nx, s_x, step_x, s_y, step_y)
    else:
        t_lo, t_hi = blob[ot], blob[ot + nt - 1]
        tc = t_lo if t < t_lo else (t_hi if t > t_hi else t)
        it, weight, _ = _locate(blob, ot, nt, p[6], p[7], tc)
        base = cell + it * (nx * ny)
        u0, v0, ux0, uy0, vx0, vy0 = _bicubic_slice(nodal, base, nx, s_x, step_x, s_y, step_y)
        u1, v1, ux1, uy1, vx1, vy1 = _bicubic_slice(nodal, base + nx * ny, nx, s_x, step_x, s_y, step_y)
        u, v = u0 + weight * (u1 - u0), v0 + weight * (v1 - v0)
        u_x, u_y = ux0 + weight * (ux1 - ux0), uy0 + weight * (uy1 - uy0)
        v_x, v_y = vx0 + weight * (vx1 - vx0), vy0 + weight * (vy1 - vy0)
    if outside == 0.0:  # "hold": the clamped direction has no gradient
        if off_x:
            u_x = 0.0
            v_x = 0.0
        if off_y:
            u_y = 0.0
            v_y = 0.0
    return u, v, u_x, u_y, v_x, v_y


@njit(**_INLINE)
def _field_at(kinds, params, count, blob, x, y, t):
    """``(u, v, du/dx, du/dy, dv/dx, dv/dy)`` of a field's ``count`` terms at one point; terms add in order."""
    u = v = u_x = u_y = v_x = v_y = 0.0
    for k in range(count):
        kind = kinds[k]
        if kind == KERNEL_VORTICAL:
            du, dv, dux, duy, dvx, dvy = _vortical(params, k, x, y)
        elif kind == KERNEL_UNIFORM:
            du, dv, dux, duy, dvx, dvy = params[k, 0], params[k, 1], 0.0, 0.0, 0.0, 0.0
        elif kind == KERNEL_LINEAR:
            dx, dy = x - params[k, 6], y - params[k, 7]
            du = params[k, 0] + params[k, 2] * dx + params[k, 3] * dy
            dv = params[k, 1] + params[k, 4] * dx + params[k, 5] * dy
            dux, duy, dvx, dvy = params[k, 2], params[k, 3], params[k, 4], params[k, 5]
        elif kind == KERNEL_RANKINE:
            du, dv, dux, duy, dvx, dvy = _rankine(params, k, x, y)
        elif kind == KERNEL_DOUBLE_GYRE:
            du, dv, dux, duy, dvx, dvy = _double_gyre(params, k, x, y, t)
        elif kind == KERNEL_TIDAL:
            tide = math.cos(2.0 * np.pi * t / params[k, 4] + params[k, 5])
            du, dv = params[k, 0] + params[k, 2] * tide, params[k, 1] + params[k, 3] * tide
            dux, duy, dvx, dvy = 0.0, 0.0, 0.0, 0.0
        elif kind == KERNEL_GRIDDED:
            du, dv, dux, duy, dvx, dvy = _gridded(params[k], blob, x, y, t)
        else:
            continue
        u += du
        v += dv
        u_x += dux
        u_y += duy
        v_x += dvx
        v_y += dvy
    return u, v, u_x, u_y, v_x, v_y


@njit(**_JIT)
def field_eval(kinds, params, count, blob, x, y, t, out):
    """Evaluate one field at many points (for tests and benchmarks): ``out`` is ``(6, N)``."""
    for n in range(x.size):
        out[0, n], out[1, n], out[2, n], out[3, n], out[4, n], out[5, n] = _field_at(
            kinds, params, count, blob, x[n], y[n], t[n])


# ---------------------------------------------------------------------------------------------------------------
# The control step
# ---------------------------------------------------------------------------------------------------------------

_MODEL_SCALARS = CFG_MODEL_SCALARS

#: Smallest batch for which ``parallel=True`` uses the prange kernel (below it threads cost more than they give).
PARALLEL_THRESHOLD = 128


#: Cross-flow strips the fast kernels hold in registers (tuples); more (``crossflow_nodes > 8``) run from arrays.
QUAD_TUPLE = 8


def pack_config(action_mode: str, physics_dt: float, goal_radius: float, params: vehicle.R2D4Params,
                gains: autopilot.PIDGains) -> np.ndarray:
    """The flat configuration vector of the kernels.

    The cross-flow stations and weights are padded with zeros to :data:`QUAD_TUPLE`: a strip of zero weight
    adds exactly zero force and moment, so the padded sum has the same bits.
    """
    c = params.constants()
    head = [float(simulation.ACTION_MODES.index(action_mode)), float(physics_dt), float(goal_radius),
            float(params.design_speed), float(params.max_deflection),
            gains.kp, gains.ki, gains.kd, gains.setpoint_weight, gains.max_deflection]
    assert len(head) == CFG_MODEL
    scalars = [float(value) for value in c[:_MODEL_SCALARS]]
    pad = [0.0] * max(0, QUAD_TUPLE - len(c.quad_x))
    stations, weights = list(c.quad_x) + pad, list(c.quad_w) + pad
    return np.array(head + scalars + [float(len(stations))] + stations + weights, dtype=float)


@njit(**_INLINE)
def _model_arrays(cfg):
    """The model constants with the strips as arrays (any number of them)."""
    m = CFG_MODEL
    nq = int(cfg[CFG_QUAD_COUNT])
    q = CFG_QUAD_COUNT + 1
    return ModelConstants(cfg[m], cfg[m + 1], cfg[m + 2], cfg[m + 3], cfg[m + 4], cfg[m + 5], cfg[m + 6],
                          cfg[m + 7], cfg[m + 8], cfg[m + 9], cfg[m + 10], cfg[m + 11], cfg[m + 12], cfg[m + 13],
                          cfg[m + 14], cfg[m + 15], cfg[m + 16], cfg[q:q + nq], cfg[q + nq:q + 2 * nq])


@njit(**_INLINE)
def _model_tuples(cfg):
    """The model constants with :data:`QUAD_TUPLE` strips as tuples: ~25 % faster than arrays in the loop."""
    m = CFG_MODEL
    q = CFG_QUAD_COUNT + 1
    w = q + QUAD_TUPLE
    return ModelConstants(cfg[m], cfg[m + 1], cfg[m + 2], cfg[m + 3], cfg[m + 4], cfg[m + 5], cfg[m + 6],
                          cfg[m + 7], cfg[m + 8], cfg[m + 9], cfg[m + 10], cfg[m + 11], cfg[m + 12], cfg[m + 13],
                          cfg[m + 14], cfg[m + 15], cfg[m + 16],
                          (cfg[q], cfg[q + 1], cfg[q + 2], cfg[q + 3], cfg[q + 4], cfg[q + 5], cfg[q + 6], cfg[q + 7]),
                          (cfg[w], cfg[w + 1], cfg[w + 2], cfg[w + 3], cfg[w + 4], cfg[w + 5], cfg[w + 6], cfg[w + 7]))


@njit(**_INLINE)
def _gains(cfg):
    g = CFG_GAINS
    return _Gains(cfg[g], cfg[g + 1], cfg[g + 2], cfg[g + 3], cfg[g + 4])


@njit(**_INLINE)
def _derivative(x, y, psi, u, v, r, delta, command, t, c, kinds, params, count, blob):
    """``vehicle.derivative`` for one vehicle."""
    uc, vc, ux, uy, vx, vy = _field_at(kinds, params, count, blob, x, y, t)
    return rhs(psi, u, v, r, delta, command, uc, vc, ux, uy, vx, vy, c)


@njit(**_INLINE)
def _rk4(s0, s1, s2, s3, s4, s5, s6, command, t, dt, c, kinds, params, count, blob):
    """``vehicle.rk4_step`` for one vehicle, in the same order of operations (stages in a loop, so the
    derivative is inlined once)."""
    h = 0.5 * dt
    y0, y1, y2, y3, y4, y5, y6, time = s0, s1, s2, s3, s4, s5, s6, t
    a0 = a1 = a2 = a3 = a4 = a5 = a6 = 0.0
    for stage in range(4):
        k0, k1, k2, k3, k4, k5, k6 = _derivative(y0, y1, y2, y3, y4, y5, y6, command, time, c, kinds, params,
                                                 count, blob)
        if stage == 0:
            a0, a1, a2, a3, a4, a5, a6 = k0, k1, k2, k3, k4, k5, k6
        elif stage == 3:
            a0, a1, a2, a3, a4, a5, a6 = a0 + k0, a1 + k1, a2 + k2, a3 + k3, a4 + k4, a5 + k5, a6 + k6
        else:
            a0, a1, a2, a3 = a0 + 2.0 * k0, a1 + 2.0 * k1, a2 + 2.0 * k2, a3 + 2.0 * k3
            a4, a5, a6 = a4 + 2.0 * k4, a5 + 2.0 * k5, a6 + 2.0 * k6
        step = h if stage < 2 else dt  # k2 and k3 are taken half-way, k4 at the end
        time = t + step
        y0, y1, y2, y3, y4, y5, y6 = (s0 + step * k0, s1 + step * k1, s2 + step * k2, s3 + step * k3,
                                      s4 + step * k4, s5 + step * k5, s6 + step * k6)
    w = dt / 6.0
    return (s0 + w * a0, s1 + w * a1, s2 + w * a2, s3 + w * a3, s4 + w * a4, s5 + w * a5, s6 + w * a6)


@njit(**_INLINE)
def _finite7(a, b, c, d, e, f, g):
    """All seven finite: ``x - x`` is 0 for a finite x and NaN for inf or NaN (one branch for the state)."""
    return (a - a) + (b - b) + (c - c) + (d - d) + (e - e) + (f - f) + (g - g) == 0.0


@njit(**_JIT)
def _current_finite_over_step(s0, s1, s2, s3, s4, s5, s6, command, t, dt, c, kinds, params, count, blob):
    """``simulation.current_finite_over_step`` for one vehicle: whether the current (velocity and gradient) was
    finite at every point one :func:`_rk4` substep samples, up to the first stage point that is itself
    non-finite. Compiled apart (not inlined): it runs only after a substep gave a non-finite state."""
    y0, y1, y2, y3, y4, y5, y6, time = s0, s1, s2, s3, s4, s5, s6, t
    for stage in range(4):
        if not _finite7(y0, y1, y2, y3, y4, y5, y6):
            return True  # the state failed first: nothing more to say about the current
        uc, vc, ux, uy, vx, vy = _field_at(kinds, params, count, blob, y0, y1, time)
        if not _finite7(uc, vc, ux, uy, vx, vy, 0.0):
            return False
        if stage == 3:
            break
        k0, k1, k2, k3, k4, k5, k6 = rhs(y2, y3, y4, y5, y6, command, uc, vc, ux, uy, vx, vy, c)
        step = 0.5 * dt if stage < 2 else dt
        time = t + step
        y0, y1, y2, y3, y4, y5, y6 = (s0 + step * k0, s1 + step * k1, s2 + step * k2, s3 + step * k3,
                                      s4 + step * k4, s5 + step * k5, s6 + step * k6)
    return True


@njit(**_INLINE)
def _observe_vehicle(i, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs):
    """Current at vehicle ``i`` and its distance to the goal into ``sim``, its observation into ``obs[i]``
    (clipped, float32). A non-finite current is observed (and stored) as still water, as
    ``simulation.current_at`` does; returns whether the current at the vehicle was finite."""
    s = sim[i]
    g = geo[i]
    x, y, psi, t = s[0], s[1], s[2], s[SIM_TIME]
    speed = cfg[CFG_SPEED]
    uc, vc, _, _, _, _ = _field_at(kinds[i], params[i], counts[i], blob, x, y, t)
    water = (uc - uc) + (vc - vc) == 0.0
    if not water:
        uc = 0.0
        vc = 0.0
    s[SIM_CURRENT] = uc
    s[SIM_CURRENT + 1] = vc
    s[SIM_DIST_AFTER] = math.hypot(x - g[0], y - g[1])
    terms = observation_terms(x, y, psi, s[3], s[4], s[5], s[6], t, g[0], g[1], g[2], g[3], g[4], g[5], uc, vc,
                              g[GEO_TIME_LIMIT], speed, cfg[CFG_MAX_DEFLECTION])
    row = obs[i]
    low, high = obs_bounds[0], obs_bounds[1]
    k = 0
    for value in terms:
        row[k] = min(max(value, low[k]), high[k]) if value == value else value
        k += 1
    if patch.shape[1]:
        cos_psi, sin_psi = math.cos(psi), math.sin(psi)
        for j in range(patch.shape[1]):
            fwd, port = patch[0, j], patch[1, j]
            pu, pv, _, _, _, _ = _field_at(kinds[i], params[i], counts[i], blob, x + cos_psi * fwd - sin_psi * port,
                                           y + sin_psi * fwd + cos_psi * port, t)
            if (pu - pu) + (pv - pv) != 0.0:  # NaN too: a non-finite sample is still water
                pu = 0.0
                pv = 0.0
            bu, bv = _body_frame(pu, pv, psi)
            for value in (bu / speed, bv / speed):
                row[k] = min(max(value, low[k]), high[k]) if value == value else value
                k += 1
    return water


@njit(**_INLINE)
def _step_vehicle(i, c, actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs,
                  flags):
    """One control step of vehicle ``i``: ``simulation.advance`` for one vehicle, then its observation."""
    n_sub = substeps[i]
    if n_sub <= 0:
        return
    s = sim[i]
    g = geo[i]
    gains = _gains(cfg)
    kinds_i, params_i, count = kinds[i], params[i], counts[i]
    dt, radius = cfg[CFG_DT], cfg[CFG_RADIUS]
    mode = int(cfg[CFG_MODE])
    s0, s1, s2, s3, s4, s5, s6 = s[0], s[1], s[2], s[3], s[4], s[5], s[6]
    integral, reference, t = s[SIM_INTEGRAL], s[SIM_REFERENCE], s[SIM_TIME]
    gx, gy, xmin, xmax, ymin, ymax = g[0], g[1], g[2], g[3], g[4], g[5]
    command = command_from_action(actions[i], mode, s0, s1, gx, gy, cfg[CFG_MAX_DEFLECTION])
    s[SIM_DIST_BEFORE] = math.hypot(s0 - gx, s1 - gy)
    radius_sq = radius * radius
    elapsed = 0.0
    arrived = False
    left = False
    stopped = 0  # FLAG_LAND or FLAG_FAILED: a substep would have made the state non-finite (not taken)
    for _ in range(n_sub):
        if arrived or left:
            break
        if mode != 0:
            deflection_cmd, new_integral, new_reference = pid_command(command, s2, s5, integral, reference, dt,
                                                                      gains)
        else:
            deflection_cmd, new_integral, new_reference = command, integral, reference
        n0, n1, n2, n3, n4, n5, n6 = _rk4(s0, s1, s2, s3, s4, s5, s6, deflection_cmd, t + elapsed, dt, c, kinds_i,
                                          params_i, count, blob)
        if not _finite7(n0, n1, n2, n3, n4, n5, n6):
            water = _current_finite_over_step(s0, s1, s2, s3, s4, s5, s6, deflection_cmd, t + elapsed, dt, c,
                                              kinds_i, params_i, count, blob)
            stopped = FLAG_FAILED if water else FLAG_LAND
            break
        integral, reference = new_integral, new_reference
        ex, ey = n0 - gx, n1 - gy
        hit = ex * ex + ey * ey <= radius_sq  # as simulation.advance: distances only at a hit
        outside = (not hit) and (n0 < xmin or n0 > xmax or n1 < ymin or n1 > ymax)
        fraction = 1.0
        if hit:
            dist, new_dist = math.hypot(s0 - gx, s1 - gy), math.hypot(ex, ey)
            fraction = min(max((dist - radius) / max(dist - new_dist, 1e-12), 0.0), 1.0)
        elapsed = elapsed + fraction * dt
        s0, s1, s2, s3, s4, s5, s6 = n0, n1, n2, n3, n4, n5, n6
        arrived = arrived or hit
        left = left or outside
    s[0], s[1], s[2], s[3], s[4], s[5], s[6] = s0, s1, s2, s3, s4, s5, s6
    s[SIM_INTEGRAL], s[SIM_REFERENCE] = integral, reference
    s[SIM_TIME] = t + elapsed
    s[SIM_ELAPSED] = elapsed
    flags[i] = (FLAG_ARRIVED if arrived else 0) | (FLAG_LEFT if left else 0) | stopped
    water = _observe_vehicle(i, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs)
    if not water and flags[i] == 0:
        flags[i] = FLAG_LAND  # a non-finite current at the vehicle is land


@njit(**_JIT)
def _step_range(lo, hi, c, actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs,
                flags):
    actions, substeps, sim, geo, cfg = _borrow(actions), _borrow(substeps), _borrow(sim), _borrow(geo), _borrow(cfg)
    kinds, params, counts, blob, patch = _borrow(kinds), _borrow(params), _borrow(counts), _borrow(blob), _borrow(patch)
    obs_bounds, obs, flags = _borrow(obs_bounds), _borrow(obs), _borrow(flags)
    for i in range(lo, hi):
        _step_vehicle(i, c, actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs,
                      flags)


@njit(**_JIT)
def _step_range_tuples(lo, hi, actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs,
                       flags):
    _step_range(lo, hi, _model_tuples(cfg), actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch,
                obs_bounds, obs, flags)


@njit(**_JIT)
def _step_range_arrays(lo, hi, actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs,
                       flags):
    _step_range(lo, hi, _model_arrays(cfg), actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch,
                obs_bounds, obs, flags)


_CHUNK = 16


@njit(**_JIT)
def step_batch(actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs, flags):
    """One control step of every vehicle with ``substeps[i] > 0``, one after another.

    ``cfg`` from :func:`pack_config` with at most :data:`QUAD_TUPLE` strips; see :func:`step_batch_wide`.
    """
    _step_range_tuples(0, actions.shape[0], actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch,
                       obs_bounds, obs, flags)


@njit(parallel=True, **_JIT)
def step_batch_parallel(actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs,
                        flags):
    """:func:`step_batch` over all cores, in chunks; every vehicle runs the same compiled code, so the results
    do not depend on the thread."""
    n = actions.shape[0]
    for chunk in prange((n + _CHUNK - 1) // _CHUNK):
        _step_range_tuples(chunk * _CHUNK, min(n, (chunk + 1) * _CHUNK), actions, substeps, sim, geo, cfg, kinds,
                           params, counts, blob, patch, obs_bounds, obs, flags)


@njit(**_JIT)
def step_batch_wide(actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs, flags):
    """:func:`step_batch` for more than :data:`QUAD_TUPLE` cross-flow strips (compiled only if used)."""
    _step_range_arrays(0, actions.shape[0], actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch,
                       obs_bounds, obs, flags)


@njit(parallel=True, **_JIT)
def step_batch_wide_parallel(actions, substeps, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs,
                             flags):
    """:func:`step_batch_parallel` for more than :data:`QUAD_TUPLE` cross-flow strips."""
    n = actions.shape[0]
    for chunk in prange((n + _CHUNK - 1) // _CHUNK):
        _step_range_arrays(chunk * _CHUNK, min(n, (chunk + 1) * _CHUNK), actions, substeps, sim, geo, cfg, kinds,
                           params, counts, blob, patch, obs_bounds, obs, flags)


@njit(**_JIT)
def outcome_batch(flags, landed, skip, sim, time_limit, time_scale, shaping, design_speed, unit, reward, terminated,
                  truncated, reasons):
    """:func:`auv_current_env.simulation.step_outcome` of every vehicle after :func:`step_batch`; the vehicles in
    ``skip`` (reset this step) get reward 0, not terminated or truncated, reason 0."""
    flags, landed, skip, sim, time_limit = _borrow(flags), _borrow(landed), _borrow(skip), _borrow(sim), \
        _borrow(time_limit)
    reward, terminated, truncated, reasons = _borrow(reward), _borrow(terminated), _borrow(truncated), \
        _borrow(reasons)
    for i in range(flags.shape[0]):
        if skip[i]:
            reward[i], terminated[i], truncated[i], reasons[i] = 0.0, False, False, 0
            continue
        s = sim[i]
        r, te, tr, why = step_outcome(flags[i], landed[i], s[SIM_TIME], time_limit[i], s[SIM_ELAPSED],
                                      s[SIM_DIST_BEFORE], s[SIM_DIST_AFTER], time_scale, shaping, design_speed,
                                      unit)
        reward[i], terminated[i], truncated[i], reasons[i] = r, te != 0.0, tr != 0.0, int(why)


@njit(**_JIT)
def observe_batch(mask, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs):
    """Observation (and current at the vehicle) of every vehicle with ``mask[i]``."""
    mask, sim, geo, cfg, kinds = _borrow(mask), _borrow(sim), _borrow(geo), _borrow(cfg), _borrow(kinds)
    params, counts, blob, patch = _borrow(params), _borrow(counts), _borrow(blob), _borrow(patch)
    obs_bounds, obs = _borrow(obs_bounds), _borrow(obs)
    for i in range(mask.shape[0]):
        if mask[i]:
            _observe_vehicle(i, sim, geo, cfg, kinds, params, counts, blob, patch, obs_bounds, obs)


# ---------------------------------------------------------------------------------------------------------------
# The arrays the kernels work on
# ---------------------------------------------------------------------------------------------------------------


class FieldTable:
    """The current field of each of ``n`` vehicles as kernel arrays (padded to the longest sum of terms).

    ``kinds`` ``(n, C)``, ``params`` ``(n, C, 16)`` and ``counts`` ``(n,)``; data arrays (gridded fields) live
    in one shared ``blob``, rebuilt from the fields in use whenever a new one appears, so it never grows
    beyond what the live fields hold.
    """

    def __init__(self, n: int, capacity: int = 2):
        self.n = n
        self.kinds = np.zeros((n, capacity), dtype=np.int64)
        self.params = np.zeros((n, capacity, PARAMS_PER_COMPONENT))
        self.counts = np.zeros(n, dtype=np.int64)
        self.blob = np.zeros(1)
        self._fields: list = [None] * n
        self._blob_offsets: dict[int, list[list[int]]] = {}   # id(field) -> per component (offset, size) pairs
        self._last: tuple | None = None                        # (field, components) of the last field set

    def _components(self, field):
        if self._last is not None and self._last[0] is field:
            return self._last[1]
        components = kernel_components(field)
        self._last = (field, components)
        return components

    def set(self, i: int, field) -> bool:
        """Describe ``field`` for vehicle ``i``; False (and nothing changed) if it has no kernel."""
        components = self._components(field)
        if components is None:
            return False
        if len(components) > self.kinds.shape[1]:
            self._grow(len(components))
        self._fields[i] = field
        has_arrays = any(comp.arrays for comp in components)
        if has_arrays and id(field) not in self._blob_offsets:
            self._rebuild_blob(extra=field)
        self._write_row(i, field, components)
        return True

    def _grow(self, capacity: int) -> None:
        n, old = self.kinds.shape
        kinds = np.zeros((n, capacity), dtype=np.int64)
        params = np.zeros((n, capacity, PARAMS_PER_COMPONENT))
        kinds[:, :old], params[:, :old] = self.kinds, self.params
        self.kinds, self.params = kinds, params

    def _write_row(self, i: int, field, components) -> None:
        offsets = self._blob_offsets.get(id(field))
        self.counts[i] = len(components)
        for k, comp in enumerate(components):
            row = self.params[i, k]
            row[:] = 0.0
            row[:len(comp.params)] = comp.params
            if comp.arrays:
                row[_ARRAY_SLOTS:_ARRAY_SLOTS + 2 * len(comp.arrays)] = offsets[k]
            self.kinds[i, k] = comp.kind

    def _rebuild_blob(self, extra) -> None:
        live = {id(f): f for f in self._fields if f is not None}
        live[id(extra)] = extra
        chunks, offsets, position = [np.zeros(1)], {}, 1
        for key, field in live.items():
            components = kernel_components(field)
            if components is None or not any(comp.arrays for comp in components):
                continue
            per_component = []
            for comp in components:
                pairs = []
                for array in comp.arrays:
                    flat = np.ascontiguousarray(array, dtype=float).ravel()
                    pairs += [position, flat.size]
                    chunks.append(flat)
                    position += flat.size
                per_component.append(pairs)
            offsets[key] = per_component
        self.blob = np.concatenate(chunks)
        self._blob_offsets = offsets
        for j, field in enumerate(self._fields):
            if field is not None and id(field) in offsets:
                self._write_row(j, field, kernel_components(field))


class BatchEngine:
    """The compiled control step of ``n`` vehicles, with the arrays it reads and writes.

    The single env holds one with ``n = 1`` and the vector env one with ``n = num_envs``; both call the same
    kernels, so their trajectories agree bit for bit.
    """

    def __init__(self, n: int, *, action_mode: str, physics_dt: float, goal_radius: float,
                 params: vehicle.R2D4Params, gains: autopilot.PIDGains, obs_low: np.ndarray, obs_high: np.ndarray,
                 patch_size: int = 0, patch_spacing: float = 50.0, parallel: bool | None = None):
        self.n = n
        self.sim = np.zeros((n, SIM_SIZE))
        self.geo = np.zeros((n, GEO_SIZE))
        self.cfg = pack_config(action_mode, physics_dt, goal_radius, params, gains)
        self.fields = FieldTable(n)
        if patch_size:
            self.patch = np.ascontiguousarray(np.stack(simulation.patch_offsets(patch_size, patch_spacing)))
        else:
            self.patch = np.zeros((2, 0))
        self.obs_bounds = np.ascontiguousarray(np.stack([obs_low, obs_high]).astype(float))
        self.flags = np.zeros(n, dtype=np.int8)
        # One core unless asked: on a busy machine the parallel region waits for descheduled threads.
        parallel = bool(parallel) and n >= PARALLEL_THRESHOLD
        if params.crossflow_nodes <= QUAD_TUPLE:
            self._step = step_batch_parallel if parallel else step_batch
        else:
            self._step = step_batch_wide_parallel if parallel else step_batch_wide

    def load(self, i: int, field, goal, bounds, time_limit: float) -> bool:
        """Vehicle ``i`` now crosses ``field`` to ``goal`` within ``bounds``; False if the field has no kernel."""
        if not self.fields.set(i, field):
            return False
        g = self.geo[i]
        g[0], g[1] = goal[0], goal[1]
        g[2:6] = bounds
        g[GEO_TIME_LIMIT] = time_limit
        return True

    def start(self, i: int, state: np.ndarray) -> None:
        """Put vehicle ``i`` at ``state`` with a fresh autopilot at time 0."""
        s = self.sim[i]
        s[:7] = state
        s[SIM_INTEGRAL] = 0.0
        s[SIM_REFERENCE] = np.nan
        s[SIM_TIME] = 0.0
        s[SIM_ELAPSED] = 0.0

    def step(self, actions: np.ndarray, substeps: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """Advance every vehicle with ``substeps[i] > 0`` by one control step; observations into ``obs``."""
        f = self.fields
        self._step(actions, substeps, self.sim, self.geo, self.cfg, f.kinds, f.params, f.counts, f.blob, self.patch,
                   self.obs_bounds, obs, self.flags)
        return self.flags

    def outcome(self, landed, skip, time_limit, time_scale, shaping, design_speed, unit):
        """Reward, terminated, truncated and reason code of the last step (``simulation.step_outcome``)."""
        n = self.n
        reward, reasons = np.empty(n), np.empty(n, dtype=np.int64)
        terminated, truncated = np.empty(n, dtype=bool), np.empty(n, dtype=bool)
        outcome_batch(self.flags, landed, skip, self.sim, time_limit, time_scale, shaping, design_speed, unit,
                      reward, terminated, truncated, reasons)
        return reward, terminated, truncated, reasons

    def observe(self, mask: np.ndarray, obs: np.ndarray) -> None:
        """Observations (and the current at the vehicle) of the vehicles in ``mask`` into ``obs``."""
        f = self.fields
        observe_batch(mask, self.sim, self.geo, self.cfg, f.kinds, f.params, f.counts, f.blob, self.patch,
                      self.obs_bounds, obs)


# ---------------------------------------------------------------------------------------------------------------
# The minimum-time solver's integrations (baselines.optimal)
# ---------------------------------------------------------------------------------------------------------------
#
# The field comes from _field_at, as in the control step; the kinematics (2.1) and the optimal heading ODE
# (2.21) are those of baselines.optimal.zermelo_rhs (three lines, checked against it by tests/test_kernels.py
# and tests/test_optimal.py). The adaptive integrator is scipy's DOP853 (scipy.integrate.DOP853: same tableau,
# read from the class, same initial step, error norm, step control and dense output), run compiled so that the
# RHS costs a field evaluation instead of a numpy call: on a gridded field its steps are short (the bicubic
# spline's third derivative jumps at every cell boundary), and each one cost ~12 numpy field calls.

_DOP_STAGES = DOP853.n_stages                                # 12
_DOP_A = np.ascontiguousarray(DOP853.A, dtype=float)         # (12, 12)
_DOP_B = np.ascontiguousarray(DOP853.B, dtype=float)         # (12,)
_DOP_C = np.ascontiguousarray(DOP853.C, dtype=float)         # (12,)
_DOP_E3 = np.ascontiguousarray(DOP853.E3, dtype=float)       # (13,)
_DOP_E5 = np.ascontiguousarray(DOP853.E5, dtype=float)       # (13,)
_DOP_D = np.ascontiguousarray(DOP853.D, dtype=float)         # (4, 16): the interpolant's higher coefficients
_DOP_A_EXTRA = np.ascontiguousarray(DOP853.A_EXTRA, dtype=float)   # (3, 16): the three extra dense-output stages
_DOP_C_EXTRA = np.ascontiguousarray(DOP853.C_EXTRA, dtype=float)
_DOP_EXTENDED = _DOP_A_EXTRA.shape[1]                        # 16 stages with the dense-output ones
DOP_INTERPOLATOR_POWER = 3 + _DOP_D.shape[0]                 # 7 coefficient rows per step of the interpolant
_DOP_EXPONENT = -1.0 / (DOP853.error_estimator_order + 1)   # of the error in the step-size update
_DOP_INITIAL_ROOT = 1.0 / (DOP853.error_estimator_order + 1)  # ... and in the initial step's
_SAFETY, _MIN_FACTOR, _MAX_FACTOR = 0.9, 0.2, 10.0           # scipy.integrate._ivp.rk's step control


@njit(**_JIT)
def _zermelo_at(kinds, params, count, blob, speed, x, y, psi, t):
    """``baselines.optimal.zermelo_rhs`` at one point: ``(dx/dt, dy/dt, dpsi/dt)`` of (2.1) and (2.21)."""
    u, v, ux, uy, vx, vy = _field_at(kinds, params, count, blob, x, y, t)
    c = math.cos(psi)
    s = math.sin(psi)
    return speed * c + u, speed * s + v, s * s * vx + (ux - vy) * s * c - c * c * uy


@njit(**_JIT)
def zermelo_eval(kinds, params, count, blob, speed, x, y, psi, t, out):
    """(2.1) and (2.21) at many points (``t`` one per point): ``out`` is ``(3, N)``."""
    for n in range(x.size):
        out[0, n], out[1, n], out[2, n] = _zermelo_at(kinds, params, count, blob, speed, x[n], y[n], psi[n], t[n])


@njit(**_JIT)
def zermelo_sweep(kinds, params, count, blob, speed, x0, y0, psi0, t0, h, ox, oy, X, Y, P, VX, VY):
    """Fixed-step RK4 of (2.1) + (2.21) for every initial heading ``psi0[j]``, as ``baselines.optimal._sweep``.

    Positions relative to ``(ox, oy)`` (the field is evaluated at ``x + ox``); ``X, Y, P, VX, VY`` are
    ``(n_steps + 1, N)``: position, heading and ground velocity at every step (the same operations in the
    same order as the numpy sweep).
    """
    kinds, params, blob, psi0 = _borrow(kinds), _borrow(params), _borrow(blob), _borrow(psi0)
    X, Y, P, VX, VY = _borrow(X), _borrow(Y), _borrow(P), _borrow(VX), _borrow(VY)
    n_steps = X.shape[0] - 1
    for j in range(psi0.size):
        x, y, p = x0, y0, psi0[j]
        k1x, k1y, k1p = _zermelo_at(kinds, params, count, blob, speed, x + ox, y + oy, p, t0)
        for i in range(n_steps):
            X[i, j], Y[i, j], P[i, j], VX[i, j], VY[i, j] = x, y, p, k1x, k1y
            t = t0 + i * h
            k2x, k2y, k2p = _zermelo_at(kinds, params, count, blob, speed, x + 0.5 * h * k1x + ox,
                                        y + 0.5 * h * k1y + oy, p + 0.5 * h * k1p, t + 0.5 * h)
            k3x, k3y, k3p = _zermelo_at(kinds, params, count, blob, speed, x + 0.5 * h * k2x + ox,
                                        y + 0.5 * h * k2y + oy, p + 0.5 * h * k2p, t + 0.5 * h)
            k4x, k4y, k4p = _zermelo_at(kinds, params, count, blob, speed, x + h * k3x + ox, y + h * k3y + oy,
                                        p + h * k3p, t + h)
            x = x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
            y = y + h / 6.0 * (k1y + 2.0 * k2y + 2.0 * k3y + k4y)
            p = p + h / 6.0 * (k1p + 2.0 * k2p + 2.0 * k3p + k4p)
            k1x, k1y, k1p = _zermelo_at(kinds, params, count, blob, speed, x + ox, y + oy, p, t + h)
        X[n_steps, j], Y[n_steps, j], P[n_steps, j], VX[n_steps, j], VY[n_steps, j] = x, y, p, k1x, k1y


@njit(**_JIT)
def _zermelo_scaled(kinds, params, count, blob, speed, T, t0, s, z, out):
    """(2.1) + (2.21) in normalised time ``s = (t - t0) / T_j``: ``out = T_j * f(z, t0 + T_j s)``, the state
    ``z`` laid out ``(x_0..x_m-1, y_0.., psi_0..)`` as in ``baselines.optimal._integrate``."""
    kinds, params, blob = _borrow(kinds), _borrow(params), _borrow(blob)
    T, z, out = _borrow(T), _borrow(z), _borrow(out)
    m = T.size
    for j in range(m):
        dx, dy, dp = _zermelo_at(kinds, params, count, blob, speed, z[j], z[m + j], z[2 * m + j], t0 + T[j] * s)
        out[j] = T[j] * dx
        out[m + j] = T[j] * dy
        out[2 * m + j] = T[j] * dp


@njit(**_INLINE)
def _stage_state(K, coefficients, stages, y, h, out):
    """``out = y + h * sum_r coefficients[r] K[r]`` over the first ``stages`` rows (scipy's ``y + h K^T a``,
    accumulated in the same order)."""
    for i in range(y.shape[0]):
        acc = 0.0
        for r in range(stages):
            acc += K[r, i] * coefficients[r]
        out[i] = y[i] + acc * h


@njit(**_INLINE)
def _py_min(a, b):
    return b if b < a else a  # Python's min(a, b): NaN in b loses, as in scipy's step control


@njit(**_INLINE)
def _py_max(a, b):
    return b if b > a else a


@njit(**_INLINE)
def _rms(v):
    return math.sqrt(np.sum(v * v)) / math.sqrt(v.size)


@njit(**_JIT)
def zermelo_dop853(kinds, params, count, blob, speed, x0, y0, psi0, T, t0, rtol, atol_pos, dense):
    """Integrate (2.1) + (2.21) from ``(x0, y0, psi0[j])`` over ``[t0, t0 + T[j]]`` for every ``j`` at once, in
    normalised time s in [0, 1] (one step sequence for all), by scipy's DOP853 algorithm.

    Tolerances as ``solve_ivp(..., rtol=rtol, atol=[atol_pos] * 2m + [rtol] * m)``. Returns ``(status, ts, ys,
    F, nfev)``: status 0 on success, -1 when the step fell below scipy's minimum (its "Required step size is
    less than spacing between numbers"); ``ts`` ``(k + 1,)`` the step boundaries in s, ``ys`` ``(k + 1, 3m)``
    the states there, ``F`` ``(k, 7, 3m)`` the coefficients of scipy's DOP853 interpolant on each step (empty
    unless ``dense``).
    """
    m = psi0.size
    n = 3 * m
    y = np.empty(n)
    y[:m] = x0
    y[m:2 * m] = y0
    y[2 * m:] = psi0
    atol = np.empty(n)
    atol[:2 * m] = atol_pos
    atol[2 * m:] = rtol
    K = np.empty((_DOP_EXTENDED, n))
    f = np.empty(n)
    _zermelo_scaled(kinds, params, count, blob, speed, T, t0, 0.0, y, f)
    nfev = 1
    # scipy.integrate._ivp.common.select_initial_step (t_bound = 1, no max_step)
    scale = atol + np.abs(y) * rtol
    d0 = _rms(y / scale)
    d1 = _rms(f / scale)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = _py_min(h0, 1.0)
    f1 = np.empty(n)
    _zermelo_scaled(kinds, params, count, blob, speed, T, t0, h0, y + h0 * f, f1)
    nfev += 1
    d2 = _rms((f1 - f) / scale) / h0
    flat = d1 <= 1e-15 and d2 <= 1e-15
    h1 = _py_max(1e-6, h0 * 1e-3) if flat else (0.01 / _py_max(d1, d2)) ** _DOP_INITIAL_ROOT
    h_abs = _py_min(_py_min(100.0 * h0, h1), 1.0)

    capacity = 64
    ts = np.empty(capacity + 1)
    ys = np.empty((capacity + 1, n))
    Fs = np.empty((capacity if dense else 0, DOP_INTERPOLATOR_POWER, n))
    ts[0] = 0.0
    ys[0] = y
    k = 0
    t = 0.0
    stage_y = np.empty(n)
    y_new = np.empty(n)
    while t != 1.0:
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        if h_abs < min_step:
            h_abs = min_step
        accepted = False
        rejected = False
        h = 0.0
        t_new = t
        while not accepted:
            if not h_abs >= min_step:  # also a NaN step (a NaN state or field): scipy's "step size" failure
                return -1, ts[:k + 1].copy(), ys[:k + 1].copy(), Fs[:0].copy(), nfev
            h = h_abs
            t_new = t + h
            if t_new - 1.0 > 0:
                t_new = 1.0
            h = t_new - t
            h_abs = abs(h)
            # scipy.integrate._ivp.rk.rk_step
            K[0] = f
            for s in range(1, _DOP_STAGES):
                _stage_state(K, _DOP_A[s], s, y, h, stage_y)
                _zermelo_scaled(kinds, params, count, blob, speed, T, t0, t + _DOP_C[s] * h, stage_y, K[s])
            _stage_state(K, _DOP_B, _DOP_STAGES, y, h, y_new)
            _zermelo_scaled(kinds, params, count, blob, speed, T, t0, t + h, y_new, K[_DOP_STAGES])
            nfev += _DOP_STAGES
            # DOP853._estimate_error_norm
            e5 = 0.0
            e3 = 0.0
            for i in range(n):
                a, b = abs(y[i]), abs(y_new[i])
                sc = atol[i] + (a if (a > b or a != a) else b) * rtol   # np.maximum (NaN propagates)
                a5 = 0.0
                a3 = 0.0
                for r in range(_DOP_STAGES + 1):
                    a5 += K[r, i] * _DOP_E5[r]
                    a3 += K[r, i] * _DOP_E3[r]
                a5 /= sc
                a3 /= sc
                e5 += a5 * a5
                e3 += a3 * a3
            exact = e5 == 0.0 and e3 == 0.0
            error_norm = 0.0 if exact else abs(h) * e5 / math.sqrt((e5 + 0.01 * e3) * n)
            if error_norm < 1.0:
                if error_norm == 0.0:
                    factor = _MAX_FACTOR
                else:
                    factor = _py_min(_MAX_FACTOR, _SAFETY * error_norm ** _DOP_EXPONENT)
                if rejected:
                    factor = _py_min(1.0, factor)
                h_abs *= factor
                accepted = True
            else:
                h_abs *= _py_max(_MIN_FACTOR, _SAFETY * error_norm ** _DOP_EXPONENT)
                rejected = True
        if k == capacity:  # grow the step storage
            capacity *= 2
            ts_new = np.empty(capacity + 1)
            ts_new[:k + 1] = ts[:k + 1]
            ys_new = np.empty((capacity + 1, n))
            ys_new[:k + 1] = ys[:k + 1]
            ts, ys = ts_new, ys_new
            if dense:
                Fs_new = np.empty((capacity, DOP_INTERPOLATOR_POWER, n))
                Fs_new[:k] = Fs[:k]
                Fs = Fs_new
        if dense:  # DOP853._dense_output_impl on the step just taken
            for e in range(_DOP_A_EXTRA.shape[0]):
                s = _DOP_STAGES + 1 + e
                _stage_state(K, _DOP_A_EXTRA[e], s, y, h, stage_y)
                _zermelo_scaled(kinds, params, count, blob, speed, T, t0, t + _DOP_C_EXTRA[e] * h, stage_y, K[s])
            nfev += _DOP_A_EXTRA.shape[0]
            F = Fs[k]
            for i in range(n):
                delta = y_new[i] - y[i]
                F[0, i] = delta
                F[1, i] = h * K[0, i] - delta
                F[2, i] = 2.0 * delta - h * (K[_DOP_STAGES, i] + K[0, i])
                for q in range(_DOP_D.shape[0]):
                    acc = 0.0
                    for r in range(_DOP_EXTENDED):
                        acc += _DOP_D[q, r] * K[r, i]
                    F[3 + q, i] = h * acc
        f[:] = K[_DOP_STAGES]
        y[:] = y_new
        t = t_new
        k += 1
        ts[k] = t
        ys[k] = y
    return 0, ts[:k + 1].copy(), ys[:k + 1].copy(), Fs[:k].copy() if dense else Fs[:0].copy(), nfev


def dop853_evaluate(ts: np.ndarray, ys: np.ndarray, F: np.ndarray, s) -> np.ndarray:
    """The dense output of :func:`zermelo_dop853` at ``s`` (scalar or 1-D): shape ``(n,)`` or ``(n, len(s))``,
    as ``scipy.integrate.OdeSolution`` over scipy's ``Dop853DenseOutput`` pieces (same segment choice)."""
    s = np.asarray(s, dtype=float)
    flat = np.atleast_1d(s)
    segments = np.clip(np.searchsorted(ts, flat, side="left") - 1, 0, ts.size - 2)
    t_old = ts[segments]
    x = ((flat - t_old) / (ts[segments + 1] - t_old))[:, None]
    coefficients = F[segments]                      # (N, 7, n)
    out = np.zeros((flat.size, ys.shape[1]))
    for i in range(DOP_INTERPOLATOR_POWER):
        out += coefficients[:, DOP_INTERPOLATOR_POWER - 1 - i]
        if i % 2 == 0:
            out *= x
        else:
            out *= 1 - x
    out += ys[segments]
    return out[0] if s.ndim == 0 else out.T


# ---------------------------------------------------------------------------------------------------------------
# Is there machine code to load?
# ---------------------------------------------------------------------------------------------------------------

#: The kernels the envs and the solver call first; the ones they call are compiled with them.
ENTRY_KERNELS = (step_batch, observe_batch, outcome_batch, field_eval, zermelo_eval, zermelo_sweep, zermelo_dop853)


def needs_compiling(kernels=ENTRY_KERNELS) -> bool:
    """True when one of ``kernels`` has neither machine code in this process nor any in numba's cache for
    today's sources (:class:`_PackageCacheLocator`): its first call compiles (tens of seconds in all), instead
    of loading the cached code (about a second). For a one-line notice before that wait; an unreadable cache
    counts as compiling."""
    for kernel in kernels:
        if kernel.signatures:
            continue
        try:
            if not kernel._cache._cache_file._load_index():
                return True
        except Exception:  # noqa: BLE001 - numba's private cache layout: when in doubt, say it compiles
            return True
    return False
