"""CF conventions of ocean-model files: the names of velocity variables and coordinates, velocity units, packing
and fill values (the conventions are listed in :mod:`auv_current_env.currents.ocean`)."""

from __future__ import annotations

import re
import warnings
from collections.abc import Sequence

import numpy as np

__all__ = ["VARIABLE_PAIRS", "LON_NAMES", "LAT_NAMES", "DEPTH_NAMES", "TIME_UNITS", "MAX_CURRENT_SPEED",
           "UNDECLARED_FILLS", "require_xarray", "coordinate", "find_velocity_variables", "velocity_scale",
           "velocity_factors", "packing_of", "masked_values"]

#: Variable-name pairs recognised, in order of preference.
VARIABLE_PAIRS: tuple[tuple[str, str], ...] = (("uo", "vo"), ("water_u", "water_v"), ("u", "v"),
                                               ("ugos", "vgos"), ("eastward_velocity", "northward_velocity"))
_EAST_NAMES = ("eastward_sea_water_velocity", "surface_eastward_sea_water_velocity",
               "baroclinic_eastward_sea_water_velocity", "surface_geostrophic_eastward_sea_water_velocity")
_NORTH_NAMES = tuple(n.replace("eastward", "northward") for n in _EAST_NAMES)
LON_NAMES = ("longitude", "lon", "nav_lon", "long")
LAT_NAMES = ("latitude", "lat", "nav_lat")
DEPTH_NAMES = ("depth", "z", "lev", "deptht", "depthu", "level")


def require_xarray():
    """The xarray module, or an ImportError naming the ``ocean`` extra."""
    try:
        import xarray as xr
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError("loading NetCDF currents needs xarray and a NetCDF engine: "
                          "pip install 'auv-current-env[ocean]'") from exc
    return xr


def coordinate(ds, names: Sequence[str], standard: Sequence[str], axis: str | None, what: str,
               required: bool = True):
    """The name of ``ds``'s ``what`` coordinate: the first of ``names`` present, else a variable whose CF
    ``standard_name`` is in ``standard`` or whose ``axis`` is ``axis``; a ValueError (None unless ``required``)
    when there is none."""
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


# ---- velocity units (UDUNITS spellings) ------------------------------------------------------------------------

_LENGTH_UNITS = {"m": 1.0, "meter": 1.0, "meters": 1.0, "metre": 1.0, "metres": 1.0,
                 "cm": 0.01, "centimeter": 0.01, "centimeters": 0.01, "centimetre": 0.01, "centimetres": 0.01,
                 "mm": 0.001, "millimeter": 0.001, "millimeters": 0.001, "millimetre": 0.001, "millimetres": 0.001,
                 "km": 1000.0, "kilometer": 1000.0, "kilometers": 1000.0, "kilometre": 1000.0,
                 "kilometres": 1000.0}
TIME_UNITS = {"s": 1.0, "sec": 1.0, "second": 1.0, "seconds": 1.0, "min": 60.0, "minute": 60.0,
               "minutes": 60.0, "h": 3600.0, "hr": 3600.0, "hour": 3600.0, "hours": 3600.0, "d": 86400.0,
               "day": 86400.0, "days": 86400.0}
_KNOT = 1852.0 / 3600.0  # m/s, the international knot (one nautical mile per hour)
_KNOT_UNITS = ("knot", "knots", "kt", "kts", "kn", "international_knot")
_LENGTH = "|".join(sorted(map(re.escape, _LENGTH_UNITS), key=len, reverse=True))
_TIME = "|".join(sorted(map(re.escape, TIME_UNITS), key=len, reverse=True))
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
            return _LENGTH_UNITS[match["l"]] / TIME_UNITS[match["t"]]
    raise ValueError(f"unknown velocity units {units!r}: allowed are a length over a time in UDUNITS form "
                     "('m s-1', 'm/s', 'm.s-1', 'cm s-1', 'cm/s', 'mm/s', 'km/h', ...) or knots ('knot', 'kt')")


def velocity_factors(ds, names: Sequence[str], override: str | None) -> dict[str, tuple[float, str]]:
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


def packing_of(da) -> tuple[float, float] | None:
    """(scale_factor, add_offset) of a variable stored packed (integers), else None."""
    for source in (da.encoding, da.attrs):
        if "scale_factor" in source or "add_offset" in source:
            return float(source.get("scale_factor", 1.0)), float(source.get("add_offset", 0.0))
    return None


def masked_values(da, packing: tuple[float, float] | None) -> np.ndarray:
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

