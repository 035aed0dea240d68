"""Ocean-model currents from NetCDF / xarray (Copernicus Marine, HYCOM and CF conventions).

:func:`field_from_xarray` (and :func:`field_from_netcdf`, which opens a file lazily first) turns a dataset of
eastward / northward velocities on a longitude-latitude grid into a :class:`~auv_current_env.currents.GriddedField`
in local metres. This module imports :mod:`auv_current_env.currents.gridded`, never the reverse: it attaches the
class's own loaders :meth:`GriddedField.from_netcdf <auv_current_env.currents.GriddedField.from_netcdf>` and
:meth:`~auv_current_env.currents.GriddedField.from_xarray` (below), which ``import auv_current_env.currents``
runs. Conventions:

* **Variables**: the first pair found of ``uo``/``vo`` (Copernicus), ``water_u``/``water_v`` (HYCOM), ``u``/``v``,
  or any variables whose CF ``standard_name`` is ``eastward_sea_water_velocity`` /
  ``northward_sea_water_velocity`` (also the ``surface_`` and ``baroclinic_`` variants); override with
  ``u_var=`` / ``v_var=``.
* **Coordinates**: ``longitude``/``lon``, ``latitude``/``lat`` (or by CF ``standard_name`` / ``axis``),
  ``depth`` (or ``z``, ``lev``, ``deptht``) and ``time``. A 2-D ``nav_lon(y, x)`` / ``nav_lat(y, x)`` (NEMO) is
  read when the grid is rectilinear; a curvilinear grid is a ``ValueError``: regrid it first.
* **Projection**: local equirectangular about ``origin = (lon0, lat0)`` (default: the centre of the cut
  region)::

      x = R cos(lat0) (lon - lon0),    y = R (lat - lat0),    R = 6 371 008.8 m (mean Earth radius)

  A regular lon-lat grid stays a regular x-y grid. An ``origin`` within 1 deg of a pole, or farther from the
  data than the data's own width or height, is a ``ValueError``. East-west distances at latitude ``lat`` are off by the
  factor ``cos(lat) / cos(lat0)``; over a domain reaching ``dphi`` radians north or south of ``lat0`` the
  relative distance error is at most about ``|tan(lat0)| dphi + dphi^2`` (plus the 0.5 % of the spherical
  Earth itself), which :func:`projection_error_bound` returns and the field records in ``metadata``. At 43 deg N
  over +-10 km that is 0.15 %.
* **Velocity units**: the CF ``units`` of each velocity variable are converted to m/s (:func:`velocity_scale`:
  ``m s-1``, ``m/s``, ``m.s-1``, ``m s**-1``, ``meter second-1``, ``cm s-1``, ``cm/s``, ``mm/s``, ``km/h``,
  ``knots``/``kt``, ...); any other unit is a ``ValueError`` naming the variable. A variable without ``units``
  is taken as m/s with a ``UserWarning``; ``velocity_units=`` states (or corrects) the unit of both. Speeds
  above :data:`MAX_CURRENT_SPEED` after conversion are a ``ValueError`` (mislabelled units or a fill value).
* **Packing and missing data**: xarray decodes packed variables (integers with ``scale_factor`` /
  ``add_offset`` / ``_FillValue``, as Copernicus ships them) on opening; a dataset opened undecoded
  (``mask_and_scale=False``) is decoded here. Values outside ``valid_min`` / ``valid_max`` / ``valid_range``
  (in packed units when the attribute has the packed integer type, as CF asks, else in data units), equal to an
  undeclared fill (-9999, -999, -99999) or to the netCDF default fill are missing, i.e. land.
* **Depth**: in metres below the surface. A depth axis with CF ``positive: up`` (heights, negative below the
  surface; taken as such also when ``positive`` is absent and every level is <= 0) is turned into depths
  first. The level nearest to ``depth`` (``depth_method="nearest"``; deeper than half a level spacing below
  the deepest level is a ``ValueError``) or linear interpolation between levels (``"linear"``, within the
  levels); the shallowest level when ``depth`` is None.
* **Time**: seconds from ``time_origin`` (default: the first time kept), in the file's calendar: numpy
  datetimes, or cftime dates for the CF calendars ``noleap``/``365_day``, ``all_leap``/``366_day``,
  ``360_day``, ``julian`` (a 360_day month is 30 days, so 30 May to 1 June is one day). A ``time_window =
  (start, end)`` (dates or ISO strings, both ends included) cuts the series before loading and must hold at
  least one time of the data. Undecoded numbers need CF units ``'<unit> since <date>'``; a unit without
  ``since`` is a ``ValueError``; numbers without units are seconds.
* **Region**: ``region = (lon_min, lon_max, lat_min, lat_max)`` [deg] is cut before loading, so a large file
  stays cheap. The longitudes run eastward from ``lon_min`` to ``lon_max`` and may be given in -180..180 or
  0..360 whatever the file uses; ``lon_max < lon_min`` crosses the antimeridian (``(179, -179)``) or the 0/360
  seam (``(359.9, 0.1)`` = ``(-0.1, 0.1)``). The columns kept are reassembled into one increasing, contiguous
  axis (its first longitude in [-180, 180)); a file stored across the seam (350 .. 359, 0 .. 10) is made
  contiguous the same way when no region is given. ``origin`` may also be given in either convention.
* **Land**: cells that are NaN (how these products mark land) are land. They are set to zero velocity for the
  interpolant and recorded as a land mask (land if NaN in any time slice kept); see ``GriddedField.is_land``.
"""

from __future__ import annotations

import math
import os
import re
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from auv_current_env.currents.gridded import GriddedField

__all__ = ["EARTH_RADIUS", "MAX_CURRENT_SPEED", "VARIABLE_PAIRS", "field_from_xarray", "field_from_netcdf",
           "lonlat_to_xy", "xy_to_lonlat", "projection_error_bound", "haversine", "find_velocity_variables",
           "velocity_scale", "MAX_ORIGIN_LATITUDE", "RECTILINEAR_TOLERANCE", "UNDECLARED_FILLS"]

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


#: Largest difference [deg] between the rows of a 2-D longitude (or the columns of a 2-D latitude) for the grid to
#: count as rectilinear (about 1 cm on the Earth).
RECTILINEAR_TOLERANCE = 1e-7
#: The projection origin's latitude must be within this many degrees of the equator: at a pole ``cos(lat0)``
#: vanishes and every longitude projects to x = 0.
MAX_ORIGIN_LATITUDE = 89.0


def _one_dimensional_axes(ds, lon_name: str, lat_name: str):
    """``ds`` with ``lon_name`` and ``lat_name`` as 1-D dimension coordinates.

    NEMO and other models store ``nav_lon(y, x)`` / ``nav_lat(y, x)``: when the longitude does not change along
    one dimension and the latitude not along the other (a rectilinear grid written in 2-D, within
    :data:`RECTILINEAR_TOLERANCE`), the axes are taken from one row and one column. A curvilinear grid (rotated
    or tripolar) cannot be projected cell by cell onto the regular x-y grid this field needs: a ``ValueError``
    says to regrid it first. A 1-D coordinate on another dimension (``lon(x)``) becomes that dimension's index.
    """
    lon, lat = ds[lon_name], ds[lat_name]
    if lon.ndim != lat.ndim or lon.ndim not in (1, 2):
        raise ValueError(f"longitude {lon_name!r} and latitude {lat_name!r} must both be 1-D or both 2-D, got "
                         f"dimensions {lon.dims} and {lat.dims}")
    if lon.ndim == 1:
        for name, coord in ((lon_name, lon), (lat_name, lat)):
            if coord.dims[0] != name:
                ds = ds.swap_dims({coord.dims[0]: name})
        return ds
    if set(lon.dims) != set(lat.dims):
        raise ValueError(f"2-D longitude {lon_name!r} {lon.dims} and latitude {lat_name!r} {lat.dims} must share "
                         "their two dimensions")
    lon_v, lat_v = np.asarray(lon.values, float), np.asarray(lat.transpose(*lon.dims).values, float)
    if not (np.all(np.isfinite(lon_v)) and np.all(np.isfinite(lat_v))):
        raise ValueError(f"2-D longitude {lon_name!r} / latitude {lat_name!r} hold missing values (NEMO land "
                         "processors?): regrid to a regular longitude-latitude grid first")
    row_dim, col_dim = lon.dims  # lon varies along col_dim, lat along row_dim, or the other way round
    spread = {order: max(float(np.ptp(a, axis=axis).max()) for a, axis in pair)
              for order, pair in (((row_dim, col_dim), ((lon_v, 0), (lat_v, 1))),
                                  ((col_dim, row_dim), ((lon_v, 1), (lat_v, 0))))}
    (y_dim, x_dim), worst = min(spread.items(), key=lambda item: item[1])
    if worst > RECTILINEAR_TOLERANCE:
        raise ValueError(f"longitude {lon_name!r} and latitude {lat_name!r} are 2-D and the grid is curvilinear "
                         f"(along a grid line of constant latitude the longitude, or vice versa, changes by up to "
                         f"{worst:.3g} deg): regrid it to a regular longitude-latitude grid first (e.g. with xESMF "
                         "or CDO remapbil); this loader projects rectilinear grids only")
    lon_1d = lon_v[0, :] if x_dim == col_dim else lon_v[:, 0]
    lat_1d = lat_v[:, 0] if y_dim == row_dim else lat_v[0, :]
    attrs = (dict(lon.attrs), dict(lat.attrs))
    out = ds.drop_vars([lon_name, lat_name]).rename({x_dim: lon_name, y_dim: lat_name})
    return out.assign_coords({lon_name: (lon_name, lon_1d, attrs[0]), lat_name: (lat_name, lat_1d, attrs[1])})


def _check_origin(lon0: float, lat0: float, lon: np.ndarray, lat: np.ndarray) -> None:
    """Refuse a projection origin at a pole or far from the data (lon0 already in the grid's convention).

    The origin must lie within the data's longitude-latitude box widened on each side by the box's own width
    and height (at least 0.01 deg): the projection is accurate only near its origin, and an origin elsewhere is
    a typo (a sign, a swapped pair) more often than a choice.
    """
    if abs(lat0) > MAX_ORIGIN_LATITUDE:
        raise ValueError(f"origin latitude {lat0:g} deg is too close to a pole (allowed: |lat0| <= "
                         f"{MAX_ORIGIN_LATITUDE:g}): the local projection's east-west scale cos(lat0) vanishes "
                         "there and the grid would collapse")
    width, height = max(float(lon[-1] - lon[0]), 0.01), max(float(lat[-1] - lat[0]), 0.01)
    if not (lon[0] - width <= lon0 <= lon[-1] + width and lat[0] - height <= lat0 <= lat[-1] + height):
        raise ValueError(f"origin ({_wrap180(lon0):g}, {lat0:g}) deg lies far from the data, which spans longitudes "
                         f"{_wrap180(lon[0]):g} .. {_wrap180(lon[0]) + float(lon[-1] - lon[0]):g} and latitudes "
                         f"{lat[0]:g} .. {lat[-1]:g}: the local projection is accurate only near its origin; give "
                         "one within the data's box widened by its own size (default: the box's centre)")


def _axis_increasing(values: np.ndarray, name: str) -> None:
    if values.ndim != 1 or values.size < 2 or not np.all(np.diff(values) > 0):
        raise ValueError(f"{name} must be a 1-D strictly increasing coordinate with at least 2 values after "
                         f"cutting the region, got {values.size} value(s)")


# ---- velocity units (UDUNITS spellings) ------------------------------------------------------------------------

_LENGTH_UNITS = {"m": 1.0, "meter": 1.0, "meters": 1.0, "metre": 1.0, "metres": 1.0,
                 "cm": 0.01, "centimeter": 0.01, "centimeters": 0.01, "centimetre": 0.01, "centimetres": 0.01,
                 "mm": 0.001, "millimeter": 0.001, "millimeters": 0.001, "millimetre": 0.001, "millimetres": 0.001,
                 "km": 1000.0, "kilometer": 1000.0, "kilometers": 1000.0, "kilometre": 1000.0,
                 "kilometres": 1000.0}
_TIME_UNITS = {"s": 1.0, "sec": 1.0, "second": 1.0, "seconds": 1.0, "min": 60.0, "minute": 60.0,
               "minutes": 60.0, "h": 3600.0, "hr": 3600.0, "hour": 3600.0, "hours": 3600.0, "d": 86400.0,
               "day": 86400.0, "days": 86400.0}
_KNOT = 1852.0 / 3600.0  # m/s, the international knot (one nautical mile per hour)
_KNOT_UNITS = ("knot", "knots", "kt", "kts", "kn", "international_knot")
_LENGTH = "|".join(sorted(map(re.escape, _LENGTH_UNITS), key=len, reverse=True))
_TIME = "|".join(sorted(map(re.escape, _TIME_UNITS), key=len, reverse=True))
_SPEED_FORMS = (re.compile(rf"^(?P<l>{_LENGTH})\s*/\s*(?P<t>{_TIME})$"),              # m/s, cm / s
                re.compile(rf"^(?P<l>{_LENGTH})\s+per\s+(?P<t>{_TIME})$"),            # meters per second
                re.compile(rf"^(?P<l>{_LENGTH})(?:\s+|\s*\.\s*)(?P<t>{_TIME})\s*\^?\s*-\s*1$"))  # m s-1, m.s^-1
#: Velocities faster than this [m/s] are not ocean currents (the fastest tidal races reach about 10 m/s): a file
#: holding them is mislabelled (cm/s called m/s) or carries an undeclared fill value.
MAX_CURRENT_SPEED = 20.0
#: Values that products use as fill without declaring them (``_FillValue`` / ``missing_value`` absent).
UNDECLARED_FILLS = (-9999.0, -999.0, -99999.0)
_NETCDF_DEFAULT_FILL = 9.9e36  # the netCDF default float fill is 9.969209968386869e36


def velocity_scale(units: str) -> float:
    """The factor [m/s per unit] that turns a velocity in ``units`` into m/s.

    Accepted (case and spacing ignored): a length (``m``, ``cm``, ``mm``, ``km`` or their names, ``meter``,
    ``metres``, ...) over a time (``s``, ``sec``, ``second``, ``min``, ``h``, ``hr``, ``hour``, ``d``, ``day``)
    written ``m/s``, ``m per second``, ``m s-1``, ``m.s-1``, ``m s^-1`` or ``m s**-1`` (the UDUNITS forms), and
    the knot (``knot``, ``knots``, ``kt``, ``kts``, ``kn``: 1852 m per hour). Anything else is a ``ValueError``.
    """
    if not isinstance(units, str):
        raise ValueError(f"velocity units must be a string such as 'm s-1', got {units!r}")
    text = " ".join(units.strip().lower().replace("**", "^").replace("\u00b7", ".").replace("*", ".").split())
    if text in _KNOT_UNITS:
        return _KNOT
    for form in _SPEED_FORMS:
        match = form.match(text)
        if match:
            return _LENGTH_UNITS[match["l"]] / _TIME_UNITS[match["t"]]
    raise ValueError(f"unknown velocity units {units!r}: allowed are a length over a time in UDUNITS form "
                     "('m s-1', 'm/s', 'm.s-1', 'cm s-1', 'cm/s', 'mm/s', 'km/h', ...) or knots ('knot', 'kt')")


def _velocity_factors(ds, names: Sequence[str], override: str | None) -> dict[str, tuple[float, str]]:
    """(factor to m/s, unit used) of each velocity variable; a missing unit is taken as m/s, with a warning."""
    if override is not None:
        try:
            return {name: (velocity_scale(override), override) for name in names}
        except ValueError as exc:
            raise ValueError(f"velocity_units: {exc}") from None
    factors, unitless = {}, []
    for name in names:
        units = ds[name].attrs.get("units", ds[name].encoding.get("units"))
        if units is None or (isinstance(units, str) and not units.strip()):
            unitless.append(name)
            factors[name] = (1.0, "m s-1")
            continue
        try:
            factors[name] = (velocity_scale(units), str(units))
        except ValueError as exc:
            raise ValueError(f"velocity variable {name!r}: {exc}; pass velocity_units= if the attribute is "
                             "wrong") from None
    if unitless:
        warnings.warn(f"velocity variable(s) {', '.join(map(repr, unitless))} have no 'units' attribute (CF "
                      "requires one): taken as m/s; pass velocity_units='m s-1' (or the right unit) to say so",
                      UserWarning, stacklevel=3)
    return factors


def _packed(da) -> tuple[float, float] | None:
    """(scale_factor, add_offset) of a variable stored packed (integers), else None."""
    for source in (da.encoding, da.attrs):
        if "scale_factor" in source or "add_offset" in source:
            return float(source.get("scale_factor", 1.0)), float(source.get("add_offset", 0.0))
    return None


def _masked_values(da, packing: tuple[float, float] | None) -> np.ndarray:
    """The variable's values as float, NaN where CF says there is no data: outside ``valid_min``/``valid_max``/
    ``valid_range``, equal to an undeclared fill (:data:`UNDECLARED_FILLS`) or the netCDF default fill."""
    values = np.array(da.values, dtype=float)
    low, high = da.attrs.get("valid_min"), da.attrs.get("valid_max")
    if "valid_range" in da.attrs:
        low, high = np.asarray(da.attrs["valid_range"], float).ravel()[:2]
    stored = da.encoding.get("dtype")
    for bound, side in ((low, "low"), (high, "high")):
        if bound is None:
            continue
        limit = float(np.asarray(bound, float))
        # CF states valid_* in the packed type; writers that give them as floats of a packed variable mean
        # data units.
        if packing is not None and np.issubdtype(np.asarray(bound).dtype, np.integer) and (
                stored is None or np.issubdtype(np.dtype(stored), np.integer)):
            limit = limit * packing[0] + packing[1]
        values[(values < limit) if side == "low" else (values > limit)] = np.nan
    values[np.isin(values, UNDECLARED_FILLS) | (np.abs(values) >= _NETCDF_DEFAULT_FILL)] = np.nan
    return values


# ---- depth, longitude and time axes ----------------------------------------------------------------------------

def _depth_positive_down(sub, depth_name: str):
    """``sub`` with its depth axis in metres below the surface, increasing (CF ``positive`` honoured)."""
    levels = np.asarray(sub[depth_name].values, float)
    positive = sub[depth_name].attrs.get("positive")
    if positive is None:
        # CF requires `positive` on a height axis; levels that are all <= 0, one of them below, are heights.
        positive = "up" if levels.size and np.all(levels <= 0) and np.any(levels < 0) else "down"
    if not isinstance(positive, str) or positive.strip().lower() not in ("up", "down"):
        raise ValueError(f"depth coordinate {depth_name!r} has positive={positive!r}; CF allows 'up' or 'down'")
    if positive.strip().lower() == "up":
        sub = sub.assign_coords({depth_name: -sub[depth_name].astype(float)})
        levels = -levels
    if levels.size > 1 and not np.all(np.diff(levels) > 0):
        sub = sub.sortby(depth_name)
    return sub


def _select_depth(sub, depth_name: str, depth: float | None, method: str):
    sub = _depth_positive_down(sub, depth_name)
    levels = np.asarray(sub[depth_name].values, float)
    if depth is None:
        return sub.isel({depth_name: 0}), float(levels[0])
    if isinstance(depth, bool) or not (isinstance(depth, (int, float)) and math.isfinite(depth)) or depth < 0:
        raise ValueError(f"depth must be a finite number of metres below the surface (>= 0), got {depth!r}")
    if method == "nearest":
        # The deepest level stands for the layer down to half a level spacing below it (from the surface when
        # there is one level); deeper than that the file has no data.
        below = levels[-1] - (levels[-2] if levels.size > 1 else 0.0)
        bottom = levels[-1] + 0.5 * below
        if depth > bottom:
            raise ValueError(f"depth {depth!r} m lies below the deepest level {levels[-1]:g} m (its layer ends "
                             f"about {bottom:g} m); the levels are {', '.join(f'{d:g}' for d in levels)} m")
        sub = sub.sel({depth_name: depth}, method="nearest")
    elif method == "linear":
        if not levels.min() <= depth <= levels.max():
            raise ValueError(f"depth {depth!r} m lies outside the levels [{levels.min():g}, "
                             f"{levels.max():g}] m; use depth_method='nearest' or a depth within them")
        sub = sub.interp({depth_name: depth})
    else:
        raise ValueError(f"depth_method must be 'nearest' or 'linear', got {method!r}")
    used = float(np.asarray(sub[depth_name].values)) if depth_name in sub.coords else float(depth)
    return sub, used


def _wrap180(lon: float) -> float:
    """``lon`` [deg] shifted by a whole number of turns into [-180, 180) (unchanged when already there)."""
    return float(lon) - 360.0 * math.floor((float(lon) + 180.0) / 360.0)


def _cut_longitude(sub, lon_name: str, lon_min: float, lon_max: float):
    """The columns of ``sub`` from ``lon_min`` eastward to ``lon_max`` [deg], in either convention (-180..180 or
    0..360) whatever the file's: a region with ``lon_max < lon_min`` crosses the antimeridian or the 0/360 seam.
    The longitudes returned are contiguous and increasing, the first in [-180, 180)."""
    lon = np.asarray(sub[lon_name].values, float)
    width = lon_max - lon_min if lon_max > lon_min else lon_max - lon_min + 360.0
    if not 0.0 < width <= 360.0:
        raise ValueError(f"region longitudes ({lon_min:g}, {lon_max:g}) span {width:g} deg eastward; allowed is "
                         "more than 0 and at most 360 (lon_max < lon_min crosses the antimeridian / 0-360 seam)")
    eps = 1e-9
    east = lon - 360.0 * np.floor((lon - lon_min + eps) / 360.0)  # each longitude in [lon_min, lon_min + 360)
    keep = np.flatnonzero(east <= lon_min + width + eps)
    if keep.size == 0:
        raise ValueError(f"region longitudes ({lon_min:g}, {lon_max:g}) hold no grid column; the grid has "
                         f"{lon.size} longitude(s) from {lon.min():g} to {lon.max():g}")
    order = keep[np.argsort(east[keep], kind="stable")]
    values = east[order]
    distinct = np.r_[True, np.diff(values) > 1e-7]  # a global grid may repeat its first column at +360
    order, values = order[distinct], values[distinct]
    values = values - 360.0 * math.floor((values[0] + 180.0) / 360.0)
    return sub.isel({lon_name: order}).assign_coords({lon_name: (lon_name, values, sub[lon_name].attrs)})


def _unwrap_longitude(sub, lon_name: str):
    """A grid stored across the seam (e.g. 350 .. 359, 0 .. 10) made increasing by adding 360 where it wraps."""
    lon = np.asarray(sub[lon_name].values, float)
    if lon.ndim == 1 and lon.size > 1 and not np.all(np.diff(lon) > 0):
        unwrapped = np.unwrap(lon, period=360.0)
        if np.all(np.diff(unwrapped) > 0):
            return sub.assign_coords({lon_name: (lon_name, unwrapped, sub[lon_name].attrs)})
    return sub


def _iso(value) -> str:
    """A date-time as the ISO string cftime parses ('2026-06-01T00:00:00')."""
    if isinstance(value, str):
        return value.strip()
    if hasattr(value, "isoformat"):  # datetime.datetime, cftime.datetime, pandas.Timestamp
        return value.isoformat()
    if isinstance(value, np.datetime64):
        return str(np.datetime_as_string(value, unit="us"))
    raise ValueError(f"time_origin must be a date-time (ISO string, datetime, numpy.datetime64 or cftime), "
                     f"got {value!r}")


def _seconds(times: np.ndarray, attrs: dict, time_name: str, time_origin: Any) -> tuple[np.ndarray, Any]:
    """Seconds of the time values from ``time_origin`` (the first time when None), and the origin used.

    ``times`` are numpy datetimes, cftime dates (any CF calendar: ``noleap``, ``360_day``, ...) or, when the
    file was opened undecoded, numbers with CF ``units`` ``'<unit> since <date>'`` (and ``calendar``) in
    ``attrs``; plain numbers without units are seconds.
    """
    if np.issubdtype(times.dtype, np.datetime64):
        try:
            base = times[0] if time_origin is None else np.datetime64(
                time_origin if isinstance(time_origin, (str, np.datetime64)) else _iso(time_origin))
        except ValueError as exc:
            raise ValueError(f"time_origin {time_origin!r} is not a date-time: {exc}") from None
        return np.asarray((times - base) / np.timedelta64(1, "s"), float), str(base)
    if np.issubdtype(times.dtype, np.timedelta64):
        raise ValueError(f"time coordinate {time_name!r} holds durations, not dates (units without 'since'): CF "
                         "time needs units such as 'hours since 2026-06-01'")
    if times.dtype == object and times.size and hasattr(times[0], "calendar"):  # cftime dates
        calendar = times[0].calendar
        if time_origin is None:
            return np.array([(t - times[0]).total_seconds() for t in times], float), _iso(times[0])
        import cftime

        try:
            seconds = cftime.date2num(list(times), f"seconds since {_iso(time_origin)}", calendar=calendar)
        except (ValueError, TypeError) as exc:
            raise ValueError(f"time_origin {time_origin!r} is not a date of the {calendar!r} calendar of "
                             f"{time_name!r}: {exc}") from None
        return np.asarray(seconds, float), _iso(time_origin)
    if not np.issubdtype(times.dtype, np.number):
        raise ValueError(f"time coordinate {time_name!r} has values of type {times.dtype} (first {times[0]!r}); "
                         "expected dates, or numbers with CF units '<unit> since <date>'")
    units = attrs.get("units")
    if units is None:
        if time_origin is not None and not (isinstance(time_origin, (int, float)) and math.isfinite(time_origin)):
            raise ValueError(f"time coordinate {time_name!r} holds plain numbers (seconds): time_origin must be a "
                             f"number of seconds, got {time_origin!r}")
        base = float(times[0]) if time_origin is None else float(time_origin)
        return np.asarray(times, float) - base, base
    unit, since, _ = str(units).strip().lower().partition(" since ")
    if not since:
        raise ValueError(f"time coordinate {time_name!r} has units {units!r} without 'since <date>': CF time "
                         "needs units such as 'hours since 2026-06-01'")
    if unit.strip() not in _TIME_UNITS:
        raise ValueError(f"time coordinate {time_name!r} has units {units!r}; allowed time units are "
                         f"{', '.join(_TIME_UNITS)}, followed by 'since <date>'")
    calendar = str(attrs.get("calendar", "standard"))
    try:
        import cftime

        dates = cftime.num2date(np.asarray(times, float), str(units), calendar=calendar,
                                only_use_cftime_datetimes=True)
    except ImportError:  # pragma: no cover - cftime comes with netCDF4
        raise ValueError(f"time coordinate {time_name!r} is not decoded (units {units!r}, calendar "
                         f"{calendar!r}) and cftime, which would decode it, is not installed") from None
    except (ValueError, TypeError) as exc:
        raise ValueError(f"time coordinate {time_name!r} has calendar {calendar!r} and units {units!r} that "
                         f"cftime cannot decode: {exc}") from None
    return _seconds(np.asarray(dates, dtype=object), {}, time_name, time_origin)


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


def _cut_time(sub, time_name: str, time_window: Sequence[Any]):
    if isinstance(time_window, (str, bytes)) or not hasattr(time_window, "__len__") or len(time_window) != 2:
        raise ValueError(f"time_window must be (start, end), got {time_window!r}")
    first, last = sub[time_name].values[0], sub[time_name].values[-1]
    try:
        cut = sub.sel({time_name: slice(time_window[0], time_window[1])})
    except (TypeError, ValueError, KeyError) as exc:
        raise ValueError(f"time_window {tuple(time_window)!r} cannot cut the time axis ({first} .. {last}): "
                         f"{exc}") from None
    if cut.sizes[time_name] == 0:
        raise ValueError(f"time_window {tuple(time_window)!r} holds no time of the data, which runs from {first} "
                         f"to {last}")
    return cut


def field_from_xarray(ds, *, u_var: str | None = None, v_var: str | None = None,
                      origin: Sequence[float] | None = None, depth: float | None = None,
                      depth_method: str = "nearest", region: Sequence[float] | None = None,
                      time_window: Sequence[Any] | None = None, time_origin: Any = None,
                      outside: str = "hold", velocity_units: str | None = None):
    """A :class:`~auv_current_env.currents.GriddedField` from an xarray Dataset ``ds``.

    The keywords are those of :meth:`auv_current_env.currents.GriddedField.from_netcdf`, which states them;
    the module doc gives the conventions (units, depth, time, region, land). The returned field has ``metadata``
    (dict): variable names and their units as read, origin, depth used, time origin, the cut region and
    :func:`projection_error_bound` of the domain, and ``land`` (a boolean (ny, nx) mask).
    """
    xr = _require_xarray()
    if not isinstance(ds, xr.Dataset):
        raise ValueError(f"ds must be an xarray.Dataset, got {type(ds).__name__}")
    u_name, v_name = find_velocity_variables(ds, u_var, v_var)
    lon_name = _coord(ds, _LON_NAMES, ("longitude",), "X", "longitude")
    lat_name = _coord(ds, _LAT_NAMES, ("latitude",), "Y", "latitude")
    depth_name = _coord(ds, _DEPTH_NAMES, ("depth",), "Z", "depth", required=False)
    time_name = "time" if "time" in ds.dims else _coord(ds, ("time", "t"), ("time",), "T", "time", required=False)
    if depth is not None and (isinstance(depth, (bool, np.bool_)) or not isinstance(depth, (int, float, np.number))
                              or not math.isfinite(depth) or depth < 0):
        raise ValueError(f"depth must be a finite number of metres below the surface (>= 0), got {depth!r}")
    factors = _velocity_factors(ds, (u_name, v_name), velocity_units)
    ds = _one_dimensional_axes(ds, lon_name, lat_name)
    sub = ds[[u_name, v_name]]
    if sub[lat_name].size > 1 and float(sub[lat_name][0]) > float(sub[lat_name][-1]):
        sub = sub.isel({lat_name: slice(None, None, -1)})  # some products store latitude north to south
    if region is not None:
        lo_min, lo_max, la_min, la_max = _degrees(region, 4, "region", "(lon_min, lon_max, lat_min, lat_max)")
        if la_min >= la_max or lo_min == lo_max:
            raise ValueError(f"region must have lat_min < lat_max and lon_min != lon_max (lon_max < lon_min "
                             f"crosses the antimeridian), got {region!r}")
        sub = _cut_longitude(sub, lon_name, lo_min, lo_max)
        lat_all = np.asarray(sub[lat_name].values, float)
        sub = sub.sel({lat_name: slice(la_min, la_max)})
        if sub.sizes[lat_name] < 2:
            raise ValueError(f"region latitudes ({la_min:g}, {la_max:g}) hold {sub.sizes[lat_name]} grid row(s), "
                             f"at least 2 are needed; the grid has {lat_all.size} latitude(s) from "
                             f"{lat_all.min():g} to {lat_all.max():g}")
    else:
        sub = _unwrap_longitude(sub, lon_name)
    if time_window is not None:
        if time_name is None or time_name not in sub.dims:
            raise ValueError("time_window given but the dataset has no time coordinate")
        sub = _cut_time(sub, time_name, time_window)
    depth_used = None
    if depth_name is not None and depth_name in sub[u_name].dims:
        sub, depth_used = _select_depth(sub, depth_name, depth, depth_method)
    lon = np.asarray(sub[lon_name].values, float)
    lat = np.asarray(sub[lat_name].values, float)
    _axis_increasing(lon, "longitude")
    _axis_increasing(lat, "latitude")
    if origin is None:
        origin = (0.5 * (lon[0] + lon[-1]), 0.5 * (lat[0] + lat[-1]))
    lon0, lat0 = _degrees(origin, 2, "origin", "(lon0, lat0)")
    lon0 += 360.0 * round((0.5 * (lon[0] + lon[-1]) - lon0) / 360.0)  # in the grid's convention
    _check_origin(lon0, lat0, lon, lat)
    origin = (lon0, lat0)
    x, _ = lonlat_to_xy(lon, np.full_like(lon, origin[1]), origin)
    _, y = lonlat_to_xy(np.full_like(lat, origin[0]), lat, origin)
    t = None
    dims = [lat_name, lon_name]
    time_origin_used = None
    if time_name is not None and time_name in sub[u_name].dims:
        coord = sub[time_name]
        t, time_origin_used = _seconds(np.asarray(coord.values).ravel(), {**coord.encoding, **coord.attrs},
                                       time_name, time_origin)
        dims = [time_name, *dims]
    extra = [d for d in sub[u_name].dims if d not in dims]
    if extra:
        raise ValueError(f"{u_name} has dimensions {extra} besides time, depth, latitude and longitude; select "
                         "them first (e.g. ds.isel(...))")
    components = []
    for name in (u_name, v_name):
        da = sub[name]
        packing = _packed(da)
        if any(key in da.attrs for key in ("scale_factor", "add_offset", "_FillValue", "missing_value")):
            da = xr.decode_cf(da.to_dataset(name=name), decode_times=False, decode_coords=False)[name]
        values = _masked_values(da.transpose(*dims), packing) * factors[name][0]
        fast = np.abs(values) > MAX_CURRENT_SPEED
        if fast.any():
            raise ValueError(f"velocity variable {name!r} holds {np.nanmax(np.abs(values)):g} m/s (from units "
                             f"{factors[name][1]!r}), faster than any ocean current ({MAX_CURRENT_SPEED:g} m/s): "
                             "wrong units (pass velocity_units=) or an undeclared fill value")
        components.append(values)
    u, v = components
    if t is not None and t.size == 1:
        u, v, t = u[0], v[0], None
    nan = ~np.isfinite(u) | ~np.isfinite(v)
    land = nan if nan.ndim == 2 else np.any(nan, axis=0)
    if land.all():
        raise ValueError("every grid cell is land (NaN) in the cut region")
    u = np.where(nan, 0.0, u)
    v = np.where(nan, 0.0, v)
    field = GriddedField(x, y, u, v, t=t, outside=outside, land=land if land.any() else None)
    lon_first = _wrap180(lon[0])
    field.metadata = {
        "u_var": u_name, "v_var": v_name, "u_units": factors[u_name][1], "v_units": factors[v_name][1],
        "origin": (_wrap180(origin[0]), float(origin[1])),
        "depth": depth_used, "time_origin": time_origin_used,
        "region": (lon_first, lon_first + float(lon[-1] - lon[0]), float(lat[0]), float(lat[-1])),
        "projection_error_bound": projection_error_bound(float(origin[1]), float(lat[0]), float(lat[-1]),
                                                         float(lon[-1] - lon[0])),
        "land_cells": int(land.sum()),
    }
    return field


def field_from_netcdf(path: str | os.PathLike, **options):
    """:func:`field_from_xarray` of the NetCDF file ``path``, opened lazily (the region, time window and depth
    are cut before any velocity is read); the keywords are those :meth:`GriddedField.from_netcdf
    <auv_current_env.currents.GriddedField.from_netcdf>` states. A missing or unreadable file is a
    ``ValueError``."""
    import stat

    xr = _require_xarray()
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


# The loaders as GriddedField's own classmethods (``GriddedField.from_netcdf(path, ...)``), attached here so that
# the gridded module needs nothing of this one: the import runs one way, ocean -> gridded.
def _gridded_from_netcdf(cls, path, **options) -> GriddedField:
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
        Depth [m] below the surface, >= 0. Default None: the shallowest level. A depth axis with CF
        ``positive: up`` (heights, negative below the surface) is honoured, so ``depth=10`` is 10 m down.
    depth_method:
        ``"nearest"`` (default): the level nearest to ``depth``; deeper than half a level spacing below the
        deepest level is a ``ValueError``. ``"linear"``: linear interpolation between the two levels around
        ``depth``, which must lie within the levels.
    region:
        ``(lon_min, lon_max, lat_min, lat_max)`` [deg east, deg north], in that order, cut before loading;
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
        ``(lon0, lat0)`` [deg] of the local frame: ``x = R cos(lat0) (lon - lon0)``, ``y = R (lat - lat0)``
        with R = 6 371 008.8 m. Default None: the centre of the region kept.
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

    The same loader takes an ``xarray.Dataset`` as :meth:`from_xarray`; the conventions are detailed in
    :mod:`auv_current_env.currents.ocean`.
    """
    return field_from_netcdf(path, **options)


def _gridded_from_xarray(cls, dataset, **options) -> GriddedField:
    """Build from an xarray Dataset: see :func:`auv_current_env.currents.ocean.field_from_xarray`."""
    return field_from_xarray(dataset, **options)


for _name, _loader in (("from_netcdf", _gridded_from_netcdf), ("from_xarray", _gridded_from_xarray)):
    _loader.__name__, _loader.__qualname__ = _name, f"GriddedField.{_name}"
    setattr(GriddedField, _name, classmethod(_loader))
del _name, _loader
