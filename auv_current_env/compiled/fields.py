"""Scalar kernels of the built-in current fields, and the per-vehicle table of field descriptions they read.

Each built-in field describes itself to the kernels (:func:`auv_current_env.currents.kernel_components`: a
kind code, up to 8 numbers and up to 4 data arrays per term); :class:`FieldTable` packs those descriptions for
``n`` vehicles into arrays, and :func:`field_at` evaluates one vehicle's field at one point. These kernels are
the compiled twin of the fields' numpy methods, mirrored rather than shared (the numpy methods broadcast with
``np.where`` branches); ``tests/test_kernels.py`` keeps each equal to its numpy field to rounding, and
the :mod:`auv_current_env.currents` modules point back here.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from auv_current_env.compiled.support import INLINE, JIT
from auv_current_env.currents import (
    DPHI_SERIES,
    KERNEL_DOUBLE_GYRE,
    KERNEL_GRIDDED,
    KERNEL_LINEAR,
    KERNEL_RANKINE,
    KERNEL_TIDAL,
    KERNEL_UNIFORM,
    KERNEL_VORTICAL,
    PHI_SERIES,
    SERIES_BELOW,
    kernel_components,
)

__all__ = ["PARAMS_PER_COMPONENT", "field_at", "field_eval", "FieldTable"]

PARAMS_PER_COMPONENT = 16   # 8 of the field's own numbers, then (offset, size) of up to 4 arrays in the blob
_ARRAY_SLOTS = 8


@njit(**INLINE)
def _horner(coefficients, a):
    out = coefficients[-1]
    for k in range(len(coefficients) - 2, -1, -1):
        out = out * a + coefficients[k]
    return out


@njit(**INLINE)
def _vortical(p, k, x, y):
    x0, y0, m, K, rc = p[k, 0], p[k, 1], p[k, 2], p[k, 3], p[k, 4]
    dx, dy = x - x0, y - y0
    q = dx * dx + dy * dy
    rc2 = rc * rc
    a = q / rc2
    # currents.vortices._core_profile scaled to h = phi(a) / rc^2 and dh = phi'(a) / rc^4, with three shortcuts
    # (each moves the result by an ulp or two). Where exp(-a) - 1 loses nothing to cancellation (a >= 1) it
    # replaces expm1, which is dearer than exp; beyond a = 50 exp(-a) no longer changes either sum, so phi = 1/a
    # and phi' = -1/a^2 are the formula's exact values, i.e. h = 1/q and dh = -h^2; and outside the series the
    # rc^2 and a factors cancel into 1/q, one division where there were five (divisions dominate the control
    # step's cost after the trigonometry; docs/benchmarks.md).
    if a < SERIES_BELOW:
        h = _horner(PHI_SERIES, a) / rc2
        dh = _horner(DPHI_SERIES, a) / (rc2 * rc2)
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


@njit(**INLINE)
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


@njit(**INLINE)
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


@njit(**JIT)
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


@njit(**JIT)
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


@njit(**JIT)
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


@njit(**JIT)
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


@njit(**INLINE)
def field_at(kinds, params, count, blob, x, y, t):
    """``(u, v, du/dx, du/dy, dv/dx, dv/dy)`` of a field's ``count`` terms at one point; terms add in order.

    The scalar twin of the fields' numpy ``velocity`` and ``gradient`` (which broadcast over arrays with
    ``np.where`` branches, so they cannot be compiled as they are); ``tests/test_kernels.py`` checks every
    built-in field against them. The row of ``kinds`` / ``params`` and the ``blob`` come from a
    :class:`FieldTable`; the control step and the solver's kernels (``baselines``) call this.
    """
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


@njit(**JIT)
def field_eval(kinds, params, count, blob, x, y, t, out):
    """Evaluate one field at many points (for tests and benchmarks): ``out`` is ``(6, N)``."""
    for n in range(x.size):
        out[0, n], out[1, n], out[2, n], out[3, n], out[4, n], out[5, n] = field_at(
            kinds, params, count, blob, x[n], y[n], t[n])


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
