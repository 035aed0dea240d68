"""Gridded currents: a bicubic-spline interpolant of values on a rectilinear grid (e.g. an ocean-model product).

The spline is stored as nodal values and derivatives and evaluated cell by cell in cubic Hermite form
(:func:`_hermite_basis`, located by :class:`_CellLocator`). The compiled gridded-field kernel
(:mod:`auv_current_env.compiled.fields`) mirrors this evaluation (same nodal table, same cell location, same
Hermite basis); the numpy methods here are the reference and ``tests/test_kernels.py`` checks the kernel
against them.

Loading ocean-model files is :mod:`auv_current_env.currents.ocean`'s concern. :meth:`GriddedField.from_netcdf`
and :meth:`GriddedField.from_xarray` call its loader, imported inside them: the loader imports this module to build
the field, and this module needs neither xarray nor the loader until a file is loaded (the one coupling
``tests/test_layering.py`` allows by name).
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from auv_current_env.currents.base import KERNEL_GRIDDED, CurrentField, Field, KernelComponent, broadcast

__all__ = ["OUTSIDE_MODES", "GriddedField"]

#: What a gridded field is off its grid rectangle (see :class:`GriddedField`'s ``outside``).
OUTSIDE_MODES = ("hold", "zero", "nan", "raise")


def _grid_axis(name: str, values, min_points: int) -> np.ndarray:
    try:
        axis = np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a 1-D array of numbers, got {values!r}") from None
    if axis.ndim != 1 or axis.size < min_points:
        raise ValueError(f"{name} must be a 1-D array of at least {min_points} coordinate(s), got shape {axis.shape}")
    if not np.all(np.isfinite(axis)):
        raise ValueError(f"{name} must hold finite coordinates, got a non-finite value at index "
                         f"{int(np.flatnonzero(~np.isfinite(axis))[0])}")
    steps = np.diff(axis)
    if np.any(steps <= 0):
        i = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise ValueError(f"{name} must be strictly increasing, but {name}[{i}]={float(axis[i])!r} does not exceed "
                         f"{name}[{i - 1}]={float(axis[i - 1])!r}")
    axis.setflags(write=False)
    return axis


def _grid_values(name: str, values, shape: tuple[int, ...], order: str) -> np.ndarray:
    try:
        arr = np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of numbers shaped {order} = {shape}") from None
    if arr.shape != shape:
        raise ValueError(f"{name} must be shaped {order} = {shape} to match the coordinates, got {arr.shape}")
    bad = ~np.isfinite(arr)
    if np.any(bad):
        # NaN is how ocean products mark land: give land as the land= mask with zero velocities there (the
        # NetCDF loaders of auv_current_env.currents.ocean do this)
        first = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(f"{name} must be finite everywhere (mark land with land= and zero velocities), got "
                         f"{int(np.count_nonzero(bad))} non-finite value(s), the first at index {first}")
    arr.setflags(write=False)
    return arr


def _hermite_basis(s: np.ndarray, step: np.ndarray, derivative: bool) -> np.ndarray:
    """Cubic Hermite basis on one cell, or its derivative along the physical coordinate.

    Returns a ``(2, 2, N)`` array indexed ``[cell end, derivative order of the nodal datum, point]``, so that
    on the cell ``f(x) = sum_{e, d} basis[e, d] * (d^d f / dx^d)(x_e)``, where ``s = (x - x_0) / step`` is
    in [0, 1] and ``step`` [m] is the cell's width. (Points run along the last axis because numpy's
    element-wise work is fastest on long contiguous inner loops.)
    """
    s2 = s * s
    s3 = s2 * s
    basis = np.empty((2, 2) + s.shape)
    if not derivative:
        basis[0, 0] = 2 * s3 - 3 * s2 + 1
        basis[1, 0] = 3 * s2 - 2 * s3
        basis[0, 1] = (s3 - 2 * s2 + s) * step
        basis[1, 1] = (s3 - s2) * step
    else:
        basis[0, 0] = (6 * s2 - 6 * s) / step
        basis[1, 0] = -basis[0, 0]
        basis[0, 1] = 3 * s2 - 4 * s + 1
        basis[1, 1] = 3 * s2 - 2 * s
    return basis


class _CellLocator:
    """Which cell of a strictly increasing grid axis holds each (already clamped) coordinate, and where in it.

    Evenly spaced axes, the usual case, are located by arithmetic instead of a binary search.
    """

    def __init__(self, coords: np.ndarray):
        self.coords = coords
        self.steps = np.diff(coords)
        self.last_cell = coords.size - 2
        span = coords[-1] - coords[0]
        even = np.linspace(coords[0], coords[-1], coords.size)
        # an estimate within 1e-6 of a cell can only pick a neighbour for points within rounding of a node,
        # where the neighbouring cubic pieces agree to O(1e-18) of the cell's variation
        self.uniform = bool(np.max(np.abs(coords - even)) <= 1e-6 * span / (coords.size - 1))
        self.cells_per_unit = (coords.size - 1) / span

    def locate(self, clamped: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cell index, local coordinate in [0, 1] and the cell's width for each coordinate."""
        if self.uniform:
            # fmin/fmax drop NaN, so NaN queries get a valid index (and a NaN result) without a cast warning
            estimate = np.fmax(np.fmin((clamped - self.coords[0]) * self.cells_per_unit, self.last_cell), 0.0)
            index = estimate.astype(np.intp)
        else:
            index = np.searchsorted(self.coords, clamped, side="right") - 1
            index = np.minimum(np.maximum(index, 0), self.last_cell)
        step = self.steps[index]
        return index, (clamped - self.coords[index]) / step, step


class GriddedField(Field):
    """A current interpolated from values on a regular (rectilinear) grid, e.g. an ocean model product.

    Parameters
    ----------
    x, y:
        Grid coordinates [m], 1-D, strictly increasing (not necessarily evenly spaced), shapes ``(nx,)`` and
        ``(ny,)``, at least 2 points each.
    u, v:
        Current components [m/s] at the nodes, in the index order of ocean products ``(time, lat, lon)``:
        shaped ``(ny, nx)`` (``u[j, i]`` at ``(x[i], y[j])``) for a steady field, or ``(nt, ny, nx)`` when
        ``t`` is given. Every value must be finite for now.
    t:
        Times [s] of the slices, 1-D and strictly increasing, shape ``(nt,)``; None for a steady field.
    outside:
        What the field is at points off the grid rectangle ``[x[0], x[-1]] x [y[0], y[-1]]``:

        * ``"hold"`` (default): the value at the nearest point of the grid's edge, i.e. the coordinates are
          clamped to the rectangle; the gradient along each clamped direction is then zero and along the
          other the edge's own derivative;
        * ``"zero"``: no current outside (velocity and gradient 0, discontinuous at the edge);
        * ``"nan"``: velocity and gradient NaN outside;
        * ``"raise"``: a ``ValueError`` if any query point lies outside.

        Before ``t[0]`` and after ``t[-1]`` the end slices hold, whatever ``outside`` says.
    land:
        Optional boolean mask ``(ny, nx)``, True at land nodes (ocean products mark them NaN; see
        :mod:`auv_current_env.currents.ocean`). The velocities there should be given as zero. :meth:`is_land` says
        whether points lie on land: a point is land when the node nearest to it is (so the coastline is
        resolved to half a grid cell). The environment ends an episode that enters land, and scenarios and
        the solver reject starts, goals and paths on land.

    Interpolation: in space each slice is the bicubic tensor-product interpolating spline with not-a-knot
    ends (the spline of :class:`scipy.interpolate.RectBivariateSpline` with ``kx = ky = 3, s = 0``), C2 in x
    and y and exact at the nodes, with error O(h^4) for the velocity and O(h^3) for its gradient on smooth
    data. (With 2 or 3 points along an axis it degenerates to the straight line or parabola through them.)
    The spline is stored as nodal values and derivatives ``f, f_x, f_y, f_xy`` and evaluated cell by cell in
    cubic Hermite form, so the gradient is the exact derivative of the interpolant that gives the velocity.
    In time the field is linear between slices (the gradient too); it is continuous in t but its time
    derivative jumps at the slice times.

    :meth:`from_netcdf` and :meth:`from_xarray` load ocean-model products (:mod:`auv_current_env.currents.ocean`);
    :meth:`from_field` samples any field.
    """

    def __init__(self, x, y, u, v, t=None, outside: str = "hold", land=None):
        self.x = _grid_axis("x", x, min_points=2)
        self.y = _grid_axis("y", y, min_points=2)
        self.metadata: dict = {}
        self.land = None
        if land is not None:
            mask = np.asarray(land)
            if mask.shape != (self.y.size, self.x.size) or mask.dtype != bool:
                raise ValueError(f"land must be a boolean mask shaped (ny, nx) = ({self.y.size}, {self.x.size}), "
                                 f"got dtype {mask.dtype} and shape {mask.shape}")
            if mask.all():
                raise ValueError("land marks every grid node: there is no water")
            self.land = mask.copy()
        self.t = None if t is None else _grid_axis("t", t, min_points=1)
        if not isinstance(outside, str) or outside not in OUTSIDE_MODES:
            raise ValueError(f"outside must be one of {', '.join(map(repr, OUTSIDE_MODES))}, got {outside!r}")
        self.outside = outside
        nx, ny = self.x.size, self.y.size
        if self.t is None:
            shape, order = (ny, nx), "(ny, nx)"
        else:
            shape, order = (self.t.size, ny, nx), "(nt, ny, nx)"
        self.u = _grid_values("u", u, shape, order)
        self.v = _grid_values("v", v, shape, order)
        self.steady = self.t is None or self.t.size == 1
        self._x_cells, self._y_cells = _CellLocator(self.x), _CellLocator(self.y)
        self._t_cells = None if self.steady else _CellLocator(self.t)
        # Nodal spline data f, f_x, f_y, f_xy. Along one axis the tensor spline restricted to a grid line is the
        # 1-D spline of that line's data, and its x-derivative along a y-line is the 1-D spline of the nodal
        # x-derivatives, hence these three fits.
        data = np.stack([self.u, self.v], axis=-1).reshape(-1, ny, nx, 2)  # (nt, ny, nx, component)
        fx = CubicSpline(self.x, data, axis=2)(self.x, 1)
        fy = CubicSpline(self.y, data, axis=1)(self.y, 1)
        fxy = CubicSpline(self.y, fx, axis=1)(self.y, 1)
        # Stored one row per node, the row ordered (x order, y order, component), so gathering a query's
        # corners reads whole cache lines.
        nodal = np.stack([np.stack([data, fy], axis=-2), np.stack([fx, fxy], axis=-2)], axis=-3)
        self._nodal = np.ascontiguousarray(nodal.reshape(-1, 8))
        # node-index offsets of a cell's corners from its lower-left node, indexed [x end, y end]
        self._corners = np.array([[0, nx], [1, nx + 1]])
        # ... and of the following time slice
        self._slice_offsets = np.array([0, nx * ny])

    def is_land(self, x, y) -> np.ndarray:
        """Boolean array: True where ``(x, y)`` [m] lies on land (nearest grid node is land). Points off the
        grid are water (the domain bounds are the scenario's business)."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        if self.land is None:
            return np.zeros(x.shape, dtype=bool)
        inside = (x >= self.x[0]) & (x <= self.x[-1]) & (y >= self.y[0]) & (y <= self.y[-1])
        ix = np.clip(np.searchsorted(self.x, x), 1, self.x.size - 1)
        ix = np.where(np.abs(x - self.x[ix - 1]) <= np.abs(self.x[ix] - x), ix - 1, ix)
        iy = np.clip(np.searchsorted(self.y, y), 1, self.y.size - 1)
        iy = np.where(np.abs(y - self.y[iy - 1]) <= np.abs(self.y[iy] - y), iy - 1, iy)
        return inside & self.land[iy, ix]

    @classmethod
    def from_netcdf(cls, path, **options) -> GriddedField:
        """The currents of an ocean-model NetCDF file (Copernicus Marine, HYCOM, any CF file) in local metres:
        :func:`auv_current_env.currents.ocean.loader.field_from_netcdf`, which states every keyword (variables,
        units, depth, region, time, origin, outside) and the land mask and metadata of the field. Needs the
        ``ocean`` extra (xarray, netCDF4)."""
        from auv_current_env.currents.ocean.loader import field_from_netcdf

        return field_from_netcdf(path, **options)

    @classmethod
    def from_xarray(cls, dataset, **options) -> GriddedField:
        """The currents of an xarray Dataset: :func:`auv_current_env.currents.ocean.loader.field_from_xarray`,
        with the keywords of :meth:`from_netcdf`."""
        from auv_current_env.currents.ocean.loader import field_from_xarray

        return field_from_xarray(dataset, **options)

    @classmethod
    def from_field(cls, field: CurrentField, x, y, t=None, outside: str = "hold") -> GriddedField:
        """Sample ``field`` at the nodes of the grid ``x`` (nx,), ``y`` (ny,) [m] and times ``t`` (nt,) [s].

        Without ``t`` the field is sampled at ``t = 0`` into a steady grid.
        """
        if not isinstance(field, CurrentField):
            raise ValueError(f"field must be a current field (velocity and gradient methods), got {field!r}")
        xs = _grid_axis("x", x, min_points=2)
        ys = _grid_axis("y", y, min_points=2)
        X, Y = np.meshgrid(xs, ys)  # (ny, nx)
        if t is None:
            u, v = field.velocity(X, Y, 0.0)
        else:
            ts = _grid_axis("t", t, min_points=1)
            u, v = field.velocity(X[None], Y[None], ts[:, None, None])
            u, v = np.broadcast_to(u, ts.shape + X.shape), np.broadcast_to(v, ts.shape + X.shape)
        return cls(xs, ys, u, v, t=None if t is None else ts, outside=outside)

    def _evaluate(self, x, y, t, with_gradient: bool):
        x, y, t = broadcast(x, y, t)
        shape = x.shape
        xq, yq, tq = x.ravel(), y.ravel(), t.ravel()
        x_lo, x_hi, y_lo, y_hi = self.x[0], self.x[-1], self.y[0], self.y[-1]
        off_x = (xq < x_lo) | (xq > x_hi)
        off_y = (yq < y_lo) | (yq > y_hi)
        off = off_x | off_y
        if self.outside == "raise" and np.any(off):
            k = int(np.flatnonzero(off)[0])
            raise ValueError(f"outside='raise': {int(np.count_nonzero(off))} of {off.size} query point(s) lie off "
                             f"the grid x in [{x_lo:g}, {x_hi:g}] m, y in [{y_lo:g}, {y_hi:g}] m, the first at "
                             f"({xq[k]:g}, {yq[k]:g})")
        # Every mode evaluates at clamped coordinates so no polynomial is ever extrapolated.
        xc, yc = np.minimum(np.maximum(xq, x_lo), x_hi), np.minimum(np.maximum(yq, y_lo), y_hi)
        ix, s_x, step_x = self._x_cells.locate(xc)
        iy, s_y, step_y = self._y_cells.locate(yc)
        nx, ny = self.x.size, self.y.size
        cell = iy * nx + ix
        if self._t_cells is None:
            slices = cell[None, :]  # (slice, N)
        else:
            # linear in time between the bracketing slices; the end slices hold outside the time range
            tc = np.minimum(np.maximum(tq, self.t[0]), self.t[-1])
            it, weight, _ = self._t_cells.locate(tc)
            slices = (cell + it * (nx * ny))[None, :] + self._slice_offsets[:, None]
        rows = slices[:, None, None, :] + self._corners[None, :, :, None]  # (slice, x end, y end, N)
        # (x order a, y order b, component c, slice s, x end e, y end f, point n); the transposing copy puts the
        # points last, so the contractions below run along long contiguous inner loops
        corners = np.ascontiguousarray(np.take(self._nodal, rows.ravel(), axis=0).T).reshape((2, 2, 2) + rows.shape)
        bx = _hermite_basis(s_x, step_x, derivative=False)
        by = _hermite_basis(s_y, step_y, derivative=False)
        along_x = np.einsum("ean,abcsefn->bcsfn", bx, corners)
        outputs = [np.einsum("fbn,bcsfn->csn", by, along_x)]
        if with_gradient:
            d_along_x = np.einsum("ean,abcsefn->bcsfn", _hermite_basis(s_x, step_x, derivative=True), corners)
            outputs.append(np.einsum("fbn,bcsfn->csn", by, d_along_x))
            outputs.append(np.einsum("fbn,bcsfn->csn", _hermite_basis(s_y, step_y, derivative=True), along_x))
        if self._t_cells is None:
            outputs = [o[:, 0] for o in outputs]  # (component, N)
        else:
            outputs = [o[:, 0] + weight * (o[:, 1] - o[:, 0]) for o in outputs]
        if not with_gradient:
            result = [outputs[0][0], outputs[0][1]]
        else:
            d_dx, d_dy = outputs[1], outputs[2]
            if self.outside == "hold":
                d_dx[:, off_x] = 0.0
                d_dy[:, off_y] = 0.0
            result = [d_dx[0], d_dy[0], d_dx[1], d_dy[1]]
        if self.outside in ("zero", "nan") and np.any(off):
            fill = 0.0 if self.outside == "zero" else np.nan
            for component in result:
                component[off] = fill
        return tuple(component.reshape(shape) for component in result)

    def velocity(self, x, y, t=0.0):
        return self._evaluate(x, y, t, with_gradient=False)

    def gradient(self, x, y, t=0.0):
        return self._evaluate(x, y, t, with_gradient=True)

    def _kernel_components(self):
        if self.outside == "raise":
            return None  # the detailed error message lives on the numpy path
        t_cells = self._t_cells
        t_axis = np.zeros(0) if t_cells is None else self.t
        params = (float(("hold", "zero", "nan").index(self.outside)), 1.0 if t_cells is None else 0.0,
                  float(self._x_cells.uniform), self._x_cells.cells_per_unit,
                  float(self._y_cells.uniform), self._y_cells.cells_per_unit,
                  0.0 if t_cells is None else float(t_cells.uniform),
                  0.0 if t_cells is None else t_cells.cells_per_unit)
        return [KernelComponent(KERNEL_GRIDDED, params, (self.x, self.y, t_axis, self._nodal.ravel()))]

    def __repr__(self) -> str:
        nt = "" if self.t is None else f", nt={self.t.size}, t=[{self.t[0]:g}, {self.t[-1]:g}]"
        return (f"GriddedField(nx={self.x.size}, ny={self.y.size}{nt}, x=[{self.x[0]:g}, {self.x[-1]:g}], "
                f"y=[{self.y[0]:g}, {self.y[-1]:g}], outside={self.outside!r})")
