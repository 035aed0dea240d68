"""Ocean-model currents from NetCDF / xarray: the code now lives in :mod:`auv_current_env.currents.ocean`."""

from auv_current_env.currents.ocean import (
    EARTH_RADIUS,
    MAX_CURRENT_SPEED,
    MAX_ORIGIN_LATITUDE,
    RECTILINEAR_TOLERANCE,
    UNDECLARED_FILLS,
    VARIABLE_PAIRS,
    field_from_netcdf,
    field_from_xarray,
    find_velocity_variables,
    haversine,
    lonlat_to_xy,
    projection_error_bound,
    velocity_scale,
    xy_to_lonlat,
)

__all__ = ["EARTH_RADIUS", "MAX_CURRENT_SPEED", "VARIABLE_PAIRS", "field_from_xarray", "field_from_netcdf",
           "lonlat_to_xy", "xy_to_lonlat", "projection_error_bound", "haversine", "find_velocity_variables",
           "velocity_scale", "MAX_ORIGIN_LATITUDE", "RECTILINEAR_TOLERANCE", "UNDECLARED_FILLS"]
