"""Cutting an ocean dataset before loading: its longitude-latitude axes (in degrees east and north), depth level
(in metres below the surface), longitude range (either convention, across the seams) and time window, and its
times as seconds."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from auv_current_env.checks import is_finite_real
from auv_current_env.currents.ocean.cf import TIME_UNITS, degrees_sign, depth_scale

__all__ = ["RECTILINEAR_TOLERANCE", "MAX_LONGITUDE", "one_dimensional_axes", "east_north", "axis_increasing",
           "select_depth", "cut_longitude", "unwrap_longitude", "time_seconds", "cut_time"]

#: Largest difference [deg] between the rows of a 2-D longitude (or the columns of a 2-D latitude) for the grid to
#: count as rectilinear (about 1 cm on the Earth).
RECTILINEAR_TOLERANCE = 1e-7
#: Longitudes in a file must lie within +-this many degrees: -180..180 and 0..360 are the conventions, and
#: a value beyond a whole turn either way is a fill value or a wrong unit more often than a longitude.
MAX_LONGITUDE = 360.0

def one_dimensional_axes(ds, lon_name: str, lat_name: str):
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


def east_north(sub, lon_name: str, lat_name: str):
    """``sub`` (whose ``lon_name`` and ``lat_name`` are 1-D dimension coordinates) with both axes in degrees east
    and north, increasing.

    Each axis's CF ``units`` are read by :func:`~auv_current_env.currents.ocean.cf.degrees_sign`: degrees east /
    north (any CF spelling, or absent) as they are, degrees west / south negated (the attribute then says
    ``degrees_east`` / ``degrees_north``); other units are a ``ValueError``. The values must be finite, the
    latitudes within [-90, 90] and the longitudes within [-:data:`MAX_LONGITUDE`, :data:`MAX_LONGITUDE`], else a
    ``ValueError`` names the coordinate and the first value outside. An axis stored decreasing (north to south,
    or east to west as a degrees-west file often is) is reversed.
    """
    for name, kind, limit, canonical in ((lon_name, "longitude", MAX_LONGITUDE, "degrees_east"),
                                         (lat_name, "latitude", 90.0, "degrees_north")):
        coord = sub[name]
        sign = degrees_sign(coord.attrs.get("units"), name, kind)
        values = np.asarray(coord.values, float)
        bad = np.flatnonzero(~(np.abs(values) <= limit))
        if bad.size:
            raise ValueError(f"{kind} coordinate {name!r} holds {float(values[bad[0]])!r} (index {bad[0]}, {bad.size} "
                             f"value(s) in all); allowed are finite {kind}s within [{-limit:g}, {limit:g}] deg")
        if sign < 0:
            sub = sub.assign_coords({name: (coord.dims, -values, {**coord.attrs, "units": canonical})})
            values = -values
        if values.size > 1 and np.all(np.diff(values) < 0):
            sub = sub.isel({name: slice(None, None, -1)})
    return sub


def axis_increasing(values: np.ndarray, name: str) -> None:
    """ValueError unless ``values`` (the ``name`` axis, after cutting) is 1-D, strictly increasing, of 2 or more."""
    if values.ndim != 1 or values.size < 2 or not np.all(np.diff(values) > 0):
        raise ValueError(f"{name} must be a 1-D strictly increasing coordinate with at least 2 values after "
                         f"cutting the region, got {values.size} value(s)")


# ---- depth, longitude and time axes ----------------------------------------------------------------------------

def _depth_positive_down(sub, depth_name: str):
    """``sub`` with its depth axis in metres below the surface, increasing.

    The CF ``units`` (a length, converted by :func:`~auv_current_env.currents.ocean.cf.depth_scale`; absent:
    metres) and ``positive`` (``up``: heights, negated; absent: ``up`` when every level is <= 0 and one is
    below, else ``down``) are honoured. A level above the surface once both are applied is a ``ValueError``
    naming the attributes: the axis's sign and its ``positive`` disagree.
    """
    coord = sub[depth_name]
    units = coord.attrs.get("units")
    scale = depth_scale(units, depth_name)
    levels = np.asarray(coord.values, float)
    positive = coord.attrs.get("positive")
    if positive is None:
        # CF requires `positive` on a height axis; levels that are all <= 0, one of them below, are heights.
        positive = "up" if levels.size and np.all(levels <= 0) and np.any(levels < 0) else "down"
    if not isinstance(positive, str) or positive.strip().lower() not in ("up", "down"):
        raise ValueError(f"depth coordinate {depth_name!r} has positive={positive!r}; CF allows 'up' or 'down'")
    factor = (-1.0 if positive.strip().lower() == "up" else 1.0) * scale
    if factor != 1.0:
        levels = factor * levels
        sub = sub.assign_coords({depth_name: (coord.dims, levels, {**coord.attrs, "units": "m", "positive": "down"})})
    if np.any(levels < 0):
        raise ValueError(f"depth coordinate {depth_name!r} (units={units!r}, positive={positive!r}) puts "
                         f"level(s) {', '.join(f'{d:g}' for d in np.sort(levels[levels < 0]))} m above the sea "
                         "surface; CF positive='down' means depths (>= 0, growing downward), 'up' heights "
                         "(<= 0 below the surface): fix the attribute")
    if levels.size > 1 and not np.all(np.diff(levels) > 0):
        sub = sub.sortby(depth_name)
    return sub


def select_depth(sub, depth_name: str, depth: float | None, method: str):
    """``sub`` at ``depth`` [m below the surface, checked by the loader] by ``method`` (``"nearest"`` level or
    ``"linear"`` interpolation), the shallowest level when None, and the depth used."""
    sub = _depth_positive_down(sub, depth_name)
    levels = np.asarray(sub[depth_name].values, float)
    if depth is None:
        return sub.isel({depth_name: 0}), float(levels[0])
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


def cut_longitude(sub, lon_name: str, lon_min: float, lon_max: float):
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


def unwrap_longitude(sub, lon_name: str):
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


def time_seconds(times: np.ndarray, attrs: dict, time_name: str, time_origin: Any) -> tuple[np.ndarray, Any]:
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
        if time_origin is not None and not is_finite_real(time_origin):
            raise ValueError(f"time coordinate {time_name!r} holds plain numbers (seconds): time_origin must be a "
                             f"number of seconds, got {time_origin!r}")
        base = float(times[0]) if time_origin is None else float(time_origin)
        return np.asarray(times, float) - base, base
    unit, since, _ = str(units).strip().lower().partition(" since ")
    if not since:
        raise ValueError(f"time coordinate {time_name!r} has units {units!r} without 'since <date>': CF time "
                         "needs units such as 'hours since 2026-06-01'")
    if unit.strip() not in TIME_UNITS:
        raise ValueError(f"time coordinate {time_name!r} has units {units!r}; allowed time units are "
                         f"{', '.join(TIME_UNITS)}, followed by 'since <date>'")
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
    return time_seconds(np.asarray(dates, dtype=object), {}, time_name, time_origin)


def cut_time(sub, time_name: str, time_window: Sequence[Any]):
    """``sub`` within ``time_window = (start, end)``, both ends included; a ValueError when it holds no time."""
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

