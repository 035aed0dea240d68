"""CF conventions of ocean-model files: the names of velocity variables and coordinates, the units of velocities
and of the longitude, latitude and depth coordinates, packing, valid ranges and fill values (the conventions are
listed in :mod:`auv_current_env.currents.ocean`)."""

from __future__ import annotations

import re
import warnings
from collections.abc import Sequence

import numpy as np

__all__ = ["VARIABLE_PAIRS", "LON_NAMES", "LAT_NAMES", "DEPTH_NAMES", "TIME_UNITS", "MAX_CURRENT_SPEED",
           "UNDECLARED_FILLS", "DEGREE_UNITS", "VALID_KEYS", "require_xarray", "coordinate", "find_velocity_variables",
           "velocity_scale", "velocity_factors", "degrees_sign", "depth_scale", "packing_of", "valid_bounds",
           "describe_valid", "masked_values"]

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
                 "kilometres": 1000.0, "ft": 0.3048, "foot": 0.3048, "feet": 0.3048}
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


# ---- coordinate units: longitude, latitude (CF 4.1, 4.2) and depth (CF 4.3) ---------------------------------

#: The CF spellings of the units of a longitude or latitude (CF 4.1 and 4.2, compared with case ignored) and the
#: sign that turns a value in them into degrees east or north. CF lists the east and north forms only; the west
#: and south forms, which some instrument files (EPIC) write, say which way the values count and are negated.
DEGREE_UNITS: dict[str, dict[str, float]] = {
    "longitude": {**dict.fromkeys(("degrees_east", "degree_east", "degree_E", "degrees_E", "degreeE", "degreesE"), 1.0),
                  **dict.fromkeys(("degrees_west", "degree_west", "degree_W", "degrees_W", "degreeW", "degreesW"),
                                  -1.0)},
    "latitude": {**dict.fromkeys(("degrees_north", "degree_north", "degree_N", "degrees_N", "degreeN", "degreesN"),
                                 1.0),
                 **dict.fromkeys(("degrees_south", "degree_south", "degree_S", "degrees_S", "degreeS", "degreesS"),
                                 -1.0)},
}


def degrees_sign(units, name: str, kind: str) -> float:
    """The factor, 1.0 or -1.0, that turns the values of the ``kind`` (``"longitude"`` or ``"latitude"``)
    coordinate ``name``, whose CF ``units`` attribute is ``units``, into degrees east or north.

    Accepted, case ignored, are the spellings of :data:`DEGREE_UNITS`: ``degrees_east`` / ``degrees_north`` and
    the other CF forms (1.0), ``degrees_west`` / ``degrees_south`` and theirs (-1.0). Units absent (None or
    blank; CF requires them) are taken as degrees east / north: the coordinate was found by its name,
    ``standard_name`` or ``axis``, which say as much. Anything else is a ``ValueError`` naming the coordinate, the
    attribute and what is allowed; plain ``degrees`` is what CF gives the axes of a rotated pole.
    """
    if units is None or (isinstance(units, str) and not units.strip()):
        return 1.0
    spellings = DEGREE_UNITS[kind]
    signs = {spelling.lower(): sign for spelling, sign in spellings.items()}
    if isinstance(units, str) and units.strip().lower() in signs:
        return signs[units.strip().lower()]
    forward = [s for s, sign in spellings.items() if sign > 0]
    backward = [s for s, sign in spellings.items() if sign < 0]
    hint = ""
    if isinstance(units, str) and units.strip().lower() in ("degree", "degrees", "deg"):
        hint = (f"; CF gives plain 'degrees' to the axes of a rotated pole, which this loader cannot project: "
                f"regrid to true longitudes and latitudes, or, if these are true ones, set the attribute to "
                f"{forward[0]!r}")
    raise ValueError(f"{kind} coordinate {name!r} has units={units!r}; allowed are the CF spellings "
                     f"{', '.join(forward)} (case ignored), or {', '.join(backward)} (read negated){hint}")


def depth_scale(units, name: str) -> float:
    """Metres per unit of the depth coordinate ``name`` whose CF ``units`` attribute is ``units``.

    Accepted (case and spacing ignored) is a length in the spellings :func:`velocity_scale` accepts (``m``,
    ``meters``, ``metre``, ``km``, ``cm``, ``mm``, ``ft``, ...). Units absent (None or blank; CF requires them)
    are taken as metres. Anything else, a pressure (``dbar``) or a model level (``level``, ``sigma_level``), is a
    ``ValueError`` naming the coordinate, the attribute and what is allowed.
    """
    if units is None or (isinstance(units, str) and not units.strip()):
        return 1.0
    text = units.strip().lower() if isinstance(units, str) else None
    if text not in _LENGTH_UNITS:
        raise ValueError(f"depth coordinate {name!r} has units={units!r}; allowed is a length (m, meters, metre, "
                         "km, cm, mm, ft, ...), which is converted to metres; a pressure or model-level axis must "
                         "be converted to depths first")
    return _LENGTH_UNITS[text]


def packing_of(da) -> tuple[float, float] | None:
    """(scale_factor, add_offset) of a variable stored packed (integers), else None."""
    for source in (da.encoding, da.attrs):
        if "scale_factor" in source or "add_offset" in source:
            return float(source.get("scale_factor", 1.0)), float(source.get("add_offset", 0.0))
    return None


#: The CF attributes that bound a variable's valid values (CF 2.5.1).
VALID_KEYS = ("valid_min", "valid_max", "valid_range")


def _shown(value) -> str:
    """An attribute's value as a message quotes it: numbers as Python numbers (a list when more than one), anything
    else by its repr."""
    numbers = np.asarray(value)
    if numbers.dtype.kind not in "iufb":
        return repr(value)
    listed = numbers.ravel().tolist()
    return repr(listed[0]) if numbers.ndim == 0 else repr(listed)


def describe_valid(da) -> str | None:
    """``"'uo' has valid_min=-5.0, valid_max=5.0"``: the variable's :data:`VALID_KEYS` attributes, None when it
    has none."""
    given = [f"{key}={_shown(da.attrs[key])}" for key in VALID_KEYS if key in da.attrs]
    return f"{da.name!r} has {', '.join(given)}" if given else None


def _attribute_numbers(da, key: str, size: int) -> np.ndarray:
    """The CF attribute ``key`` of variable ``da`` as an array of ``size`` finite numbers (its stored type kept),
    or a ValueError naming the variable, the attribute, its value and what is allowed."""
    value = da.attrs[key]
    numbers = np.asarray(value).ravel()
    if numbers.dtype.kind not in "iuf" or numbers.size != size or not np.all(np.isfinite(numbers)):
        raise ValueError(f"variable {da.name!r} has {key}={_shown(value)}; CF allows "
                         + ("one finite number" if size == 1 else f"{size} finite numbers [smallest, largest]")
                         + " (in the variable's stored type): fix or delete the attribute")
    return numbers


def valid_bounds(da) -> tuple[np.ndarray | None, np.ndarray | None]:
    """``(low, high)``: the smallest and largest valid value of variable ``da`` as its CF attributes state them
    (``valid_min`` / ``valid_max``, or the two numbers of ``valid_range``), each a 0-d array of the attribute's
    own type, None when not given.

    CF 2.5.1 allows ``valid_range`` or ``valid_min`` / ``valid_max``, not both; both are accepted when they
    state the same numbers. A ``ValueError`` names the variable and the attribute when a value is not a finite
    number, ``valid_range`` is not two of them, the two attributes disagree or the minimum exceeds the maximum.
    """
    low = _attribute_numbers(da, "valid_min", 1)[0] if "valid_min" in da.attrs else None
    high = _attribute_numbers(da, "valid_max", 1)[0] if "valid_max" in da.attrs else None
    if "valid_range" in da.attrs:
        pair = _attribute_numbers(da, "valid_range", 2)
        for given, key, stated in ((low, "valid_min", pair[0]), (high, "valid_max", pair[1])):
            if given is not None and float(given) != float(stated):
                raise ValueError(f"variable {da.name!r} has valid_range={_shown(pair)} and {key}={_shown(given)}, "
                                 "which disagree; CF allows valid_range or valid_min/valid_max, not both: delete "
                                 "one")
        low, high = pair[0], pair[1]
        if float(low) > float(high):
            raise ValueError(f"variable {da.name!r} has valid_range={_shown(pair)}, whose minimum exceeds its "
                             "maximum; CF's valid_range is [smallest, largest] valid value: fix or delete the "
                             "attribute")
    elif low is not None and high is not None and float(low) > float(high):
        raise ValueError(f"variable {da.name!r} has valid_min={_shown(low)} > valid_max={_shown(high)}; CF wants "
                         "valid_min <= valid_max: fix or delete the attributes")
    return (None if low is None else np.asarray(low)), (None if high is None else np.asarray(high))


def masked_values(da, packing: tuple[float, float] | None) -> np.ndarray:
    """The variable's values as float, NaN where CF says there is no data: outside its :func:`valid_bounds`,
    equal to an undeclared fill (:data:`UNDECLARED_FILLS`) or the netCDF default fill.

    A bound of a packed variable is in packed units when the attribute has the packed integer type, as CF asks
    (then unpacked, and with a negative ``scale_factor`` the packed minimum is the largest value), else in data
    units.
    """
    values = np.array(da.values, dtype=float)
    low, high = valid_bounds(da)
    stored = da.encoding.get("dtype")
    for bound, side in ((low, "low"), (high, "high")):
        if bound is None:
            continue
        limit = float(bound)
        # CF states valid_* in the packed type; writers that give them as floats of a packed variable mean
        # data units.
        if packing is not None and np.issubdtype(bound.dtype, np.integer) and (
                stored is None or np.issubdtype(np.dtype(stored), np.integer)):
            limit = limit * packing[0] + packing[1]
            if packing[0] < 0:
                side = "high" if side == "low" else "low"
        values[(values < limit) if side == "low" else (values > limit)] = np.nan
    values[np.isin(values, UNDECLARED_FILLS) | (np.abs(values) >= _NETCDF_DEFAULT_FILL)] = np.nan
    return values
