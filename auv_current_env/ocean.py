"""Ocean-model currents from NetCDF / xarray (Copernicus Marine, HYCOM and CF conventions).

:func:`field_from_xarray` (and :func:`field_from_netcdf`, which opens a file lazily first) turns a dataset of
eastward / northward velocities on a longitude-latitude grid into a :class:`~auv_current_env.currents.GriddedField`
in local metres:

* **Variables**: the first pair found of ``uo``/``vo`` (Copernicus), ``water_u``/``water_v`` (HYCOM), ``u``/``v``,
  or any variables whose CF ``standard_name`` is ``eastward_sea_water_velocity`` /
  ``northward_sea_water_velocity`` (also the ``surface_`` and ``baroclinic_`` variants); override with
  ``u_var=`` / ``v_var=``.
* **Coordinates**: ``longitude``/``lon``, ``latitude``/``lat`` (or by CF ``standard_name`` / ``axis``),
  ``depth`` (or ``z``, ``lev``, ``deptht``) and ``time``.
* **Projection**: local equirectangular about ``origin = (lon0, lat0)`` (default: the centre of the cut
  region)::

      x = R cos(lat0) (lon - lon0),    y = R (lat - lat0),    R = 6 371 008.8 m (mean Earth radius)

  A regular lon-lat grid stays a regular x-y grid. East-west distances at latitude ``lat`` are off by the
  factor ``cos(lat) / cos(lat0)``; over a domain reaching ``dphi`` radians north or south of ``lat0`` the
  relative distance error is at most about ``|tan(lat0)| dphi + dphi^2`` (plus the 0.5 % of the spherical
  Earth itself), which :func:`projection_error_bound` returns and the field records in ``metadata``. At 43 deg N
  over +-10 km that is 0.15 %.
* **Depth**: the level nearest to ``depth`` [m, positive down] (``depth_method="nearest"``) or linear
  interpolation between levels (``"linear"``); the shallowest level when ``depth`` is None.
* **Time**: seconds from ``time_origin`` (default: the first time kept); a ``time_window`` of two datetimes cuts
  the series before loading.
* **Region**: ``region = (lon_min, lon_max, lat_min, lat_max)`` [deg] is cut before loading, so a large file
  stays cheap.
* **Land**: cells that are NaN (how these products mark land) are land. They are set to zero velocity for the
  interpolant and recorded as a land mask (land if NaN in any time slice kept); see ``GriddedField.is_land``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["EARTH_RADIUS", "VARIABLE_PAIRS", "field_from_xarray", "field_from_netcdf", "lonlat_to_xy",
           "xy_to_lonlat", "projection_error_bound", "haversine", "find_velocity_variables"]

EARTH_RADIUS = 6_371_008.8  # m, IUGG mean radius

#: Variable-name pairs recognised, in order of preference.
VARIABLE_PAIRS: tuple[tuple[str, str], ...] = (("uo", "vo"), ("water_u", "water_v"), ("u", "v"),
                                               ("ugos", "vgos"), ("eastward_velocity", "northward_velocity"))
_EAST_NAMES = ("eastward_sea_water_velocity", "surface_eastward_sea_water_velocity",
               "baroclinic_eastward_sea_water_velocity", "surface_geostrophic_eastward_sea_water_velocity")
_NORTH_NAMES = tuple(n.replace("eastward", "northward") for n in _EAST_NAMES)
_LON_NAMES = ("longitude", "lon", "nav_lon", "long")
_LAT_NAMES = ("latitude", "lat", "nav_lat")
_DEPTH_NAMES = ("depth", "z", "lev", "deptht", "depthu", "level")


def _require_xarray():
    try:
        import xarray as xr
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError("loading NetCDF currents needs xarray and a NetCDF engine: "
                          "pip install 'auv-current-env[ocean]'") from exc
    return xr


def lonlat_to_xy(lon, lat, origin: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Local equirectangular projection [m] of ``lon, lat`` [deg] about ``origin = (lon0, lat0)`` [deg]."""
    lon0, lat0 = float(origin[0]), float(origin[1])
    k = EARTH_RADIUS * math.pi / 180.0
    return (k * math.cos(math.radians(lat0)) * (np.asarray(lon, float) - lon0),
            k * (np.asarray(lat, float) - lat0))


def xy_to_lonlat(x, y, origin: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`lonlat_to_xy`."""
    lon0, lat0 = float(origin[0]), float(origin[1])
    k = EARTH_RADIUS * math.pi / 180.0
    return (lon0 + np.asarray(x, float) / (k * math.cos(math.radians(lat0))), lat0 + np.asarray(y, float) / k)


def haversine(lon1, lat1, lon2, lat2) -> np.ndarray:
    """Great-circle distance [m] on the sphere of radius :data:`EARTH_RADIUS`."""
    p1, p2 = np.radians(lat1), np.radians(lat2)
    dp, dl = p2 - p1, np.radians(np.asarray(lon2, float) - np.asarray(lon1, float))
    a = np.sin(dp / 2) ** 2 + np.cos(p1) * np.cos(p2) * np.sin(dl / 2) ** 2
    return 2 * EARTH_RADIUS * np.arcsin(np.sqrt(np.clip(a, 0.0, 1.0)))


def projection_error_bound(lat0: float, lat_min: float, lat_max: float, lon_extent: float = 0.0) -> float:
    """Upper bound on the relative distance error of :func:`lonlat_to_xy` over a domain (degrees in).

    Scale along x is exact at ``lat0`` and off by ``cos(lat) / cos(lat0) - 1 ~ -tan(lat0) dphi`` at latitude
    ``lat0 + dphi``; the second-order terms of the meridian convergence add about ``dphi^2 + dlambda^2 / 4``
    (dlambda the longitude half-extent in radians). The bound is their sum over the domain.
    """
    dphi = math.radians(max(abs(lat_max - lat0), abs(lat0 - lat_min)))
    dlam = math.radians(0.5 * abs(lon_extent))
    return abs(math.tan(math.radians(lat0))) * dphi + dphi**2 + 0.25 * dlam**2 * math.cos(math.radians(lat0)) ** 2


def _coord(ds, names: Sequence[str], standard: Sequence[str], axis: str | None, what: str, required: bool = True):
    for name in names:
        if name in ds.coords or name in ds.dims or name in ds.variables:
            return name
    for name, var in ds.variables.items():
        if var.attrs.get("standard_name") in standard or (axis and var.attrs.get("axis") == axis):
            return name
    if required:
        raise ValueError(f"no {what} coordinate found (looked for {', '.join(names)} or standard_name "
                         f"{', '.join(standard)}); the dataset has {', '.join(map(str, ds.variables)) or 'none'}")
    return None


def find_velocity_variables(ds, u_var: str | None = None, v_var: str | None = None) -> tuple[str, str]:
    """The names of the eastward and northward velocity variables of ``ds`` (see the module doc)."""
    names = list(map(str, ds.data_vars))
    if (u_var is None) != (v_var is None):
        raise ValueError("give both u_var and v_var, or neither")
    if u_var is not None:
        missing = [n for n in (u_var, v_var) if n not in ds.variables]
        if missing:
            raise ValueError(f"variable(s) {missing} not in the dataset; it has: {', '.join(names) or 'none'}")
        return u_var, v_var
    for u, v in VARIABLE_PAIRS:
        if u in ds.data_vars and v in ds.data_vars:
            return u, v
    east = [n for n in names if ds[n].attrs.get("standard_name") in _EAST_NAMES]
    north = [n for n in names if ds[n].attrs.get("standard_name") in _NORTH_NAMES]
    if east and north:
        return east[0], north[0]
    described = [f"{n} ({ds[n].attrs.get('standard_name') or ds[n].attrs.get('long_name') or 'no standard_name'})"
                 for n in names]
    raise ValueError("no current velocity variables found: looked for "
                     + ", ".join(f"{u}/{v}" for u, v in VARIABLE_PAIRS)
                     + " and CF standard names eastward_/northward_sea_water_velocity; the dataset has: "
                     + (", ".join(described) or "no data variables") + ". Pass u_var= and v_var=.")


def _axis_increasing(values: np.ndarray, name: str) -> None:
    if values.ndim != 1 or values.size < 2 or not np.all(np.diff(values) > 0):
        raise ValueError(f"{name} must be a 1-D strictly increasing coordinate with at least 2 values after "
                         f"cutting the region, got {values.size} value(s)")


def field_from_xarray(ds, *, u_var: str | None = None, v_var: str | None = None,
                      origin: Sequence[float] | None = None, depth: float | None = None,
                      depth_method: str = "nearest", region: Sequence[float] | None = None,
                      time_window: Sequence[Any] | None = None, time_origin: Any = None,
                      outside: str = "hold"):
    """A :class:`~auv_current_env.currents.GriddedField` from an xarray Dataset (see the module doc).

    The returned field has ``metadata`` (dict): variable names, origin, depth used, time origin, the cut
    region and :func:`projection_error_bound` of the domain, and ``land`` (a boolean (ny, nx) mask).
    """
    from auv_current_env.currents import GriddedField

    xr = _require_xarray()
    if not isinstance(ds, xr.Dataset):
        raise ValueError(f"ds must be an xarray.Dataset, got {type(ds).__name__}")
    u_name, v_name = find_velocity_variables(ds, u_var, v_var)
    lon_name = _coord(ds, _LON_NAMES, ("longitude",), "X", "longitude")
    lat_name = _coord(ds, _LAT_NAMES, ("latitude",), "Y", "latitude")
    depth_name = _coord(ds, _DEPTH_NAMES, ("depth",), "Z", "depth", required=False)
    time_name = "time" if "time" in ds.dims else _coord(ds, ("time", "t"), ("time",), "T", "time", required=False)
    sub = ds[[u_name, v_name]]
    if sub[lat_name].size > 1 and float(sub[lat_name][0]) > float(sub[lat_name][-1]):
        sub = sub.isel({lat_name: slice(None, None, -1)})  # some products store latitude north to south
    if region is not None:
        if len(region) != 4 or not all(np.isfinite(np.asarray(region, float))):
            raise ValueError(f"region must be (lon_min, lon_max, lat_min, lat_max) in degrees, got {region!r}")
        lo_min, lo_max, la_min, la_max = map(float, region)
        if lo_min >= lo_max or la_min >= la_max:
            raise ValueError(f"region must have lon_min < lon_max and lat_min < lat_max, got {region!r}")
        sub = sub.sel({lon_name: slice(lo_min, lo_max), lat_name: slice(la_min, la_max)})
    if time_window is not None:
        if time_name is None:
            raise ValueError("time_window given but the dataset has no time coordinate")
        if len(time_window) != 2:
            raise ValueError(f"time_window must be (start, end), got {time_window!r}")
        sub = sub.sel({time_name: slice(time_window[0], time_window[1])})
    depth_used = None
    if depth_name is not None and depth_name in sub[u_name].dims:
        if depth is None:
            sub = sub.isel({depth_name: 0})
        else:
            if not (isinstance(depth, (int, float)) and math.isfinite(depth)):
                raise ValueError(f"depth must be a finite number of metres, got {depth!r}")
            if depth_method == "nearest":
                sub = sub.sel({depth_name: depth}, method="nearest")
            elif depth_method == "linear":
                levels = np.asarray(sub[depth_name].values, float)
                if not levels.min() <= depth <= levels.max():
                    raise ValueError(f"depth {depth!r} m lies outside the levels [{levels.min():g}, "
                                     f"{levels.max():g}] m; use depth_method='nearest' or a depth within them")
                sub = sub.interp({depth_name: depth})
            else:
                raise ValueError(f"depth_method must be 'nearest' or 'linear', got {depth_method!r}")
        depth_used = float(np.asarray(sub[depth_name].values)) if depth_name in sub.coords else depth
    lon = np.asarray(sub[lon_name].values, float)
    lat = np.asarray(sub[lat_name].values, float)
    _axis_increasing(lon, "longitude")
    _axis_increasing(lat, "latitude")
    if origin is None:
        origin = (0.5 * (lon[0] + lon[-1]), 0.5 * (lat[0] + lat[-1]))
    if len(origin) != 2 or not all(np.isfinite(np.asarray(origin, float))):
        raise ValueError(f"origin must be (lon0, lat0) in degrees, got {origin!r}")
    x, _ = lonlat_to_xy(lon, np.full_like(lon, origin[1]), origin)
    _, y = lonlat_to_xy(np.full_like(lat, origin[0]), lat, origin)
    t = None
    dims = [lat_name, lon_name]
    time_origin_used = None
    if time_name is not None and time_name in sub[u_name].dims:
        times = sub[time_name].values
        if np.issubdtype(times.dtype, np.datetime64):
            base = times[0] if time_origin is None else np.datetime64(time_origin)
            t = (times - base) / np.timedelta64(1, "s")
            time_origin_used = str(base)
        else:
            base = float(times[0]) if time_origin is None else float(time_origin)
            t = np.asarray(times, float) - base
            time_origin_used = base
        t = np.asarray(t, float)
        dims = [time_name, *dims]
    extra = [d for d in sub[u_name].dims if d not in dims]
    if extra:
        raise ValueError(f"{u_name} has dimensions {extra} besides time, depth, latitude and longitude; select "
                         "them first (e.g. ds.isel(...))")
    u = np.asarray(sub[u_name].transpose(*dims).values, float)
    v = np.asarray(sub[v_name].transpose(*dims).values, float)
    if t is not None and t.size == 1:
        u, v, t = u[0], v[0], None
    nan = ~np.isfinite(u) | ~np.isfinite(v)
    land = nan if nan.ndim == 2 else np.any(nan, axis=0)
    if land.all():
        raise ValueError("every grid cell is land (NaN) in the cut region")
    u = np.where(nan, 0.0, u)
    v = np.where(nan, 0.0, v)
    field = GriddedField(x, y, u, v, t=t, outside=outside, land=land if land.any() else None)
    field.metadata = {
        "u_var": u_name, "v_var": v_name, "origin": (float(origin[0]), float(origin[1])),
        "depth": depth_used, "time_origin": time_origin_used,
        "region": (float(lon[0]), float(lon[-1]), float(lat[0]), float(lat[-1])),
        "projection_error_bound": projection_error_bound(float(origin[1]), float(lat[0]), float(lat[-1]),
                                                         float(lon[-1] - lon[0])),
        "land_cells": int(land.sum()),
    }
    return field


def field_from_netcdf(path: str | os.PathLike, **options):
    """:func:`field_from_xarray` of a NetCDF file, opened lazily (the region and time window are cut before
    any data is read)."""
    xr = _require_xarray()
    path = os.fspath(path)
    if not os.path.exists(path):
        raise ValueError(f"NetCDF file {path!r} does not exist")
    try:
        ds = xr.open_dataset(path)
    except (OSError, ValueError) as exc:
        raise ValueError(f"cannot open {path!r} as NetCDF: {exc}") from exc
    with ds:
        return field_from_xarray(ds, **options)
