"""The loader: an ocean-model dataset (xarray, or a NetCDF file opened lazily) as a
:class:`~auv_current_env.currents.GriddedField` in local metres, by the conventions of
:mod:`auv_current_env.currents.ocean`."""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from auv_current_env.checks import finite
from auv_current_env.currents.gridded import GriddedField
from auv_current_env.currents.ocean.cf import (
    DEPTH_NAMES,
    LAT_NAMES,
    LON_NAMES,
    MAX_CURRENT_SPEED,
    coordinate,
    describe_valid,
    find_velocity_variables,
    masked_values,
    packing_of,
    require_xarray,
    velocity_factors,
)
from auv_current_env.currents.ocean.cut import (
    axis_increasing,
    cut_longitude,
    cut_time,
    east_north,
    one_dimensional_axes,
    select_depth,
    time_seconds,
    unwrap_longitude,
)
from auv_current_env.currents.ocean.projection import check_origin, lonlat_to_xy, projection_error_bound, wrap180

__all__ = ["field_from_netcdf", "field_from_xarray"]

def _degrees(values: Any, count: int, name: str, layout: str) -> list[float]:
    """``count`` finite numbers [deg] from a sequence, or a ``ValueError`` naming ``name`` and its layout."""
    try:
        numbers = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        numbers = None
    if isinstance(values, (str, bytes)) or numbers is None or numbers.shape != (count,) or not np.all(
            np.isfinite(numbers)):
        raise ValueError(f"{name} must be {layout} in degrees, got {values!r}")
    return [float(n) for n in numbers]


def _cut_region(sub, lon_name: str, lat_name: str, region: Sequence[float] | None):
    """``sub`` cut to ``region`` ``(lon_min, lon_max, lat_min, lat_max)`` [deg] (``lon_max < lon_min`` crosses
    the antimeridian), or with its longitudes unwrapped to one increasing run when ``region`` is None."""
    if region is None:
        return unwrap_longitude(sub, lon_name)
    lo_min, lo_max, la_min, la_max = _degrees(region, 4, "region", "(lon_min, lon_max, lat_min, lat_max)")
    if la_min >= la_max or lo_min == lo_max:
        raise ValueError(f"region must have lat_min < lat_max and lon_min != lon_max (lon_max < lon_min "
                         f"crosses the antimeridian), got {region!r}")
    sub = cut_longitude(sub, lon_name, lo_min, lo_max)
    lat_all = np.asarray(sub[lat_name].values, float)
    sub = sub.sel({lat_name: slice(la_min, la_max)})
    if sub.sizes[lat_name] < 2:
        raise ValueError(f"region latitudes ({la_min:g}, {la_max:g}) hold {sub.sizes[lat_name]} grid row(s), "
                         f"at least 2 are needed; the grid has {lat_all.size} latitude(s) from "
                         f"{lat_all.min():g} to {lat_all.max():g}")
    return sub


def _projected_axes(lon: np.ndarray, lat: np.ndarray, origin: Sequence[float] | None):
    """``(origin, x, y)``: the projection origin ``(lon0, lat0)`` [deg] (the grid's centre when None; its
    longitude taken in the grid's convention) and the grid's axes in metres east and north of it."""
    axis_increasing(lon, "longitude")
    axis_increasing(lat, "latitude")
    if origin is None:
        origin = (0.5 * (lon[0] + lon[-1]), 0.5 * (lat[0] + lat[-1]))
    lon0, lat0 = _degrees(origin, 2, "origin", "(lon0, lat0)")
    lon0 += 360.0 * round((0.5 * (lon[0] + lon[-1]) - lon0) / 360.0)  # in the grid's convention
    check_origin(lon0, lat0, lon, lat)
    origin = (lon0, lat0)
    x, _ = lonlat_to_xy(lon, np.full_like(lon, origin[1]), origin)
    _, y = lonlat_to_xy(np.full_like(lat, origin[0]), lat, origin)
    return origin, x, y


def _velocity(xr, da, name: str, dims: list[str], factor: tuple[float, str]) -> np.ndarray:
    """One velocity variable as float64 m/s in ``dims`` order: unpacked, fills and out-of-range values NaN,
    scaled by its units' ``factor`` ``(to m/s, units as read)``; refused when faster than any ocean current."""
    packing = packing_of(da)
    if any(key in da.attrs for key in ("scale_factor", "add_offset", "_FillValue", "missing_value")):
        da = xr.decode_cf(da.to_dataset(name=name), decode_times=False, decode_coords=False)[name]
    values = masked_values(da.transpose(*dims), packing) * factor[0]
    if (np.abs(values) > MAX_CURRENT_SPEED).any():
        raise ValueError(f"velocity variable {name!r} holds {np.nanmax(np.abs(values)):g} m/s (from units "
                         f"{factor[1]!r}), faster than any ocean current ({MAX_CURRENT_SPEED:g} m/s): "
                         "wrong units (pass velocity_units=) or an undeclared fill value")
    return values


def field_from_xarray(ds, *, u_var: str | None = None, v_var: str | None = None,
                      origin: Sequence[float] | None = None, depth: float | None = None,
                      depth_method: str = "nearest", region: Sequence[float] | None = None,
                      time_window: Sequence[Any] | None = None, time_origin: Any = None,
                      outside: str = "hold", velocity_units: str | None = None):
    """A :class:`~auv_current_env.currents.GriddedField` from an xarray Dataset ``ds``.

    The keywords are those of :func:`field_from_netcdf`, which states them; the package doc gives the
    conventions (units, depth, time, region, land). The returned field has ``metadata``
    (dict): variable names and their units as read, origin, depth used, time origin, the cut region and
    :func:`projection_error_bound` of the domain, and ``land`` (a boolean (ny, nx) mask).
    """
    xr = require_xarray()
    if not isinstance(ds, xr.Dataset):
        raise ValueError(f"ds must be an xarray.Dataset, got {type(ds).__name__}")
    u_name, v_name = find_velocity_variables(ds, u_var, v_var)
    lon_name = coordinate(ds, LON_NAMES, ("longitude",), "X", "longitude")
    lat_name = coordinate(ds, LAT_NAMES, ("latitude",), "Y", "latitude")
    depth_name = coordinate(ds, DEPTH_NAMES, ("depth",), "Z", "depth", required=False)
    time_name = "time" if "time" in ds.dims else coordinate(ds, ("time", "t"), ("time",), "T", "time", required=False)
    if depth is not None:
        finite("depth", depth, "m below the surface", at_least=0)
    factors = velocity_factors(ds, (u_name, v_name), velocity_units)
    ds = one_dimensional_axes(ds, lon_name, lat_name)
    sub = east_north(ds[[u_name, v_name]], lon_name, lat_name)
    sub = _cut_region(sub, lon_name, lat_name, region)
    if time_window is not None:
        if time_name is None or time_name not in sub.dims:
            raise ValueError("time_window given but the dataset has no time coordinate")
        sub = cut_time(sub, time_name, time_window)
    depth_used = None
    if depth_name is not None and depth_name in sub[u_name].dims:
        sub, depth_used = select_depth(sub, depth_name, depth, depth_method)
    lon = np.asarray(sub[lon_name].values, float)
    lat = np.asarray(sub[lat_name].values, float)
    origin, x, y = _projected_axes(lon, lat, origin)
    t = None
    dims = [lat_name, lon_name]
    time_origin_used = None
    if time_name is not None and time_name in sub[u_name].dims:
        coord = sub[time_name]
        t, time_origin_used = time_seconds(np.asarray(coord.values).ravel(), {**coord.encoding, **coord.attrs},
                                       time_name, time_origin)
        dims = [time_name, *dims]
    extra = [d for d in sub[u_name].dims if d not in dims]
    if extra:
        raise ValueError(f"{u_name} has dimensions {extra} besides time, depth, latitude and longitude; select "
                         "them first (e.g. ds.isel(...))")
    u, v = (_velocity(xr, sub[name], name, dims, factors[name]) for name in (u_name, v_name))
    if t is not None and t.size == 1:
        u, v, t = u[0], v[0], None
    nan = ~np.isfinite(u) | ~np.isfinite(v)
    land = nan if nan.ndim == 2 else np.any(nan, axis=0)
    if land.all():
        stated = [text for text in (describe_valid(sub[name]) for name in (u_name, v_name)) if text]
        raise ValueError("every grid cell is land (NaN, a fill value or outside the valid range) in the cut region"
                         + (f" ({'; '.join(stated)})" if stated else ""))
    u = np.where(nan, 0.0, u)
    v = np.where(nan, 0.0, v)
    field = GriddedField(x, y, u, v, t=t, outside=outside, land=land if land.any() else None)
    lon_first = wrap180(lon[0])
    field.metadata = {
        "u_var": u_name, "v_var": v_name, "u_units": factors[u_name][1], "v_units": factors[v_name][1],
        "origin": (wrap180(origin[0]), float(origin[1])),
        "depth": depth_used, "time_origin": time_origin_used,
        "region": (lon_first, lon_first + float(lon[-1] - lon[0]), float(lat[0]), float(lat[-1])),
        "projection_error_bound": projection_error_bound(float(origin[1]), float(lat[0]), float(lat[-1]),
                                                         float(lon[-1] - lon[0])),
        "land_cells": int(land.sum()),
    }
    return field


def field_from_netcdf(path: str | os.PathLike, **options):
    """Load the currents of an ocean-model NetCDF file (Copernicus Marine, HYCOM, any CF file), in local metres.

    Needs the ``ocean`` extra (xarray, netCDF4). The file is opened lazily: the region, time window and
    depth are cut before any velocity is read. Every keyword is optional.

    Parameters
    ----------
    path:
        The NetCDF file (str or path-like). A missing or unreadable file is a ``ValueError``.
    u_var, v_var:
        Names of the eastward and northward velocity variables, both or neither. Default: the first pair
        present of ``uo/vo`` (Copernicus), ``water_u/water_v`` (HYCOM), ``u/v``, ``ugos/vgos``,
        ``eastward_velocity/northward_velocity``, else the variables whose CF ``standard_name`` is
        ``eastward_sea_water_velocity`` / ``northward_sea_water_velocity`` (or a surface, baroclinic or
        geostrophic variant).
    velocity_units:
        Unit of both velocity variables, overriding their ``units`` attributes (for a file without or with a
        wrong attribute). Default None: each variable's own ``units``, converted to m/s. Accepted are the
        UDUNITS spellings of a length over a time (``m s-1``, ``m/s``, ``m.s-1``, ``m s**-1``,
        ``meter second-1``, ``cm s-1``, ``cm/s``, ``mm/s``, ``km/h``, ...) and knots (``knot``, ``knots``,
        ``kt``); any other unit is a ``ValueError`` naming the variable and the unit. A variable without
        ``units`` is taken as m/s, with a ``UserWarning``. Speeds above 20 m/s after conversion are a
        ``ValueError`` (wrong units or an undeclared fill value).
    depth:
        Depth [m] below the surface, >= 0. Default None: the shallowest level. The depth axis's CF ``units``
        (a length: m, km, cm, ...) are converted to metres and CF ``positive: up`` (heights, negative below the
        surface) is honoured, so ``depth=10`` is 10 m down whatever the file's axis.
    depth_method:
        ``"nearest"`` (default): the level nearest to ``depth``; deeper than half a level spacing below the
        deepest level is a ``ValueError``. ``"linear"``: linear interpolation between the two levels around
        ``depth``, which must lie within the levels.
    region:
        ``(lon_min, lon_max, lat_min, lat_max)`` [deg east, deg north, also for a file in degrees west or
        south], in that order, cut before loading;
        both ends included. Default None: the whole grid. Longitudes run eastward from ``lon_min`` to
        ``lon_max`` in -180..180 or 0..360, whichever the file uses; ``lon_max < lon_min`` crosses the
        antimeridian (``(179, -179, ...)``) or the 0/360 seam (``(359.9, 0.1, ...)``, same as
        ``(-0.1, 0.1, ...)``). The grid kept is contiguous and increasing in longitude.
    time_window:
        ``(start, end)``, dates as ISO strings (``"2026-06-01T03:00"``) or datetimes, both ends included;
        the slices outside are dropped before loading. It must hold at least one time of the file (else a
        ``ValueError``). Default None: every time.
    time_origin:
        The date that is ``t = 0`` [s] of the field. Default None: the first time kept. Times are counted
        in the file's calendar (``standard``, ``noleap``, ``360_day``, ... through cftime).
    origin:
        ``(lon0, lat0)`` [deg east, deg north] of the local frame: ``x = R cos(lat0) (lon - lon0)`` (the
        difference taken modulo 360 into [-180, 180)), ``y = R (lat - lat0)`` with R = 6 371 008.8 m. Default
        None: the centre of the region kept.
    outside:
        The field off the grid rectangle: ``"hold"`` (default, the edge value), ``"zero"``, ``"nan"`` or
        ``"raise"`` (see the class doc).

    Returns
    -------
    GriddedField
        Velocities [m/s] on the local x, y grid [m]; times [s] if the file has more than one. Land: cells
        that are NaN, ``_FillValue`` / ``missing_value``, outside ``valid_min`` / ``valid_max`` or equal to
        -9999 in any time slice kept; their velocity is zero and ``field.land`` masks them (an episode that
        enters land ends, the solver discards paths across it). Packed variables (integers with
        ``scale_factor`` / ``add_offset``) are decoded. ``field.metadata`` records the variables and their
        units, ``origin``, ``depth`` (the level used), ``time_origin``, ``region`` (as cut, lon_min, lon_max,
        lat_min, lat_max) and ``projection_error_bound`` (relative distance error of the projection over
        the domain).

    Example (the sample shipped with the package)::

        from importlib.resources import files
        field = GriddedField.from_netcdf(files("auv_current_env") / "data" / "ocean_sample.nc", depth=10.0,
                                         region=(5.0, 5.06, 43.0, 43.04))   # lon_min, lon_max, lat_min, lat_max

    :func:`field_from_xarray` takes an ``xarray.Dataset`` with the same keywords; the conventions are detailed
    in :mod:`auv_current_env.currents.ocean`. ``GriddedField.from_netcdf`` and ``GriddedField.from_xarray`` call
    these two.
    """
    import stat

    xr = require_xarray()
    if not isinstance(path, (str, os.PathLike)):
        raise ValueError(f"path must be a NetCDF file name (a string), got {type(path).__name__}")
    path = os.fspath(path)
    if not os.path.exists(path):
        raise ValueError(f"NetCDF file {path!r} does not exist")
    if not stat.S_ISREG(os.stat(path).st_mode):
        # A FIFO would block the NetCDF library's open for good; a folder is no file.
        raise ValueError(f"NetCDF file {path!r} is not a regular file")
    try:
        ds = xr.open_dataset(path)
    except (OSError, ValueError) as exc:
        raise ValueError(f"cannot open {path!r} as NetCDF: {exc}") from exc
    with ds:
        return field_from_xarray(ds, **options)
