"""The local equirectangular projection of longitude-latitude grids onto metres, and its origin's checks."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["EARTH_RADIUS", "MAX_ORIGIN_LATITUDE", "lonlat_to_xy", "xy_to_lonlat", "haversine",
           "projection_error_bound", "wrap180", "check_origin"]

EARTH_RADIUS = 6_371_008.8  # m, IUGG mean radius
#: The projection origin's latitude must be within this many degrees of the equator: at a pole ``cos(lat0)``
#: vanishes and every longitude projects to x = 0.
MAX_ORIGIN_LATITUDE = 89.0

def lonlat_to_xy(lon, lat, origin: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Local equirectangular projection [m] of ``lon, lat`` [deg] about ``origin = (lon0, lat0)`` [deg]::

        x = R cos(lat0) wrap180(lon - lon0),    y = R (lat - lat0)    (R = EARTH_RADIUS, angles in radians)

    The longitude difference is taken modulo 360 into [-180, 180) (:func:`wrap180`), so ``lon`` and ``lon0`` may
    be in either convention (-180..180 or 0..360): ``lon = 350.03`` about ``lon0 = -9.95`` is 0.02 deg west.
    """
    lon0, lat0 = float(origin[0]), float(origin[1])
    k = EARTH_RADIUS * math.pi / 180.0
    return (k * math.cos(math.radians(lat0)) * np.asarray(wrap180(np.asarray(lon, float) - lon0)),
            k * (np.asarray(lat, float) - lat0))


def xy_to_lonlat(x, y, origin: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`lonlat_to_xy`: the longitude returned is within 180 deg of the origin's, in its
    convention (``lon0 + wrap180(x / (R cos(lat0)))``), so a round trip gives back ``lon`` modulo 360."""
    lon0, lat0 = float(origin[0]), float(origin[1])
    k = EARTH_RADIUS * math.pi / 180.0
    return (lon0 + np.asarray(wrap180(np.asarray(x, float) / (k * math.cos(math.radians(lat0))))),
            lat0 + np.asarray(y, float) / k)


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


def wrap180(lon):
    """``lon`` [deg], a number (then a float) or an array, shifted by whole turns into [-180, 180); a value
    already there is returned unchanged, bit for bit."""
    values = np.asarray(lon, float)
    inside = (values >= -180.0) & (values < 180.0)
    wrapped = np.where(inside, values, values - 360.0 * np.floor((values + 180.0) / 360.0))
    wrapped = np.where(wrapped >= 180.0, wrapped - 360.0, wrapped)  # -180 - 1e-14 rounds to +180 once shifted
    return float(wrapped) if wrapped.ndim == 0 else wrapped


def check_origin(lon0: float, lat0: float, lon: np.ndarray, lat: np.ndarray) -> None:
    """Refuse a projection origin at a pole or far from the data (lon0 already in the grid's convention).

    The origin must lie within the data's longitude-latitude box widened on each side by the box's own width
    and height (at least 0.01 deg): the projection is accurate only near its origin, and an origin elsewhere is
    a typo (a sign, a swapped pair) more often than a choice. The data must also lie within [-180, 180) deg of
    longitude from it, where :func:`lonlat_to_xy` keeps the grid in one piece (a wide grid with an off-centre
    origin would be folded by the wrap).
    """
    if abs(lat0) > MAX_ORIGIN_LATITUDE:
        raise ValueError(f"origin latitude {lat0:g} deg is too close to a pole (allowed: |lat0| <= "
                         f"{MAX_ORIGIN_LATITUDE:g}): the local projection's east-west scale cos(lat0) vanishes "
                         "there and the grid would collapse")
    width, height = max(float(lon[-1] - lon[0]), 0.01), max(float(lat[-1] - lat[0]), 0.01)
    if not (lon[0] - width <= lon0 <= lon[-1] + width and lat[0] - height <= lat0 <= lat[-1] + height):
        raise ValueError(f"origin ({wrap180(lon0):g}, {lat0:g}) deg lies far from the data, which spans longitudes "
                         f"{wrap180(lon[0]):g} .. {wrap180(lon[0]) + float(lon[-1] - lon[0]):g} and latitudes "
                         f"{lat[0]:g} .. {lat[-1]:g}: the local projection is accurate only near its origin; give "
                         "one within the data's box widened by its own size (default: the box's centre)")
    if not (lon[0] - lon0 >= -180.0 and lon[-1] - lon0 < 180.0):
        raise ValueError(f"origin longitude {wrap180(lon0):g} deg lies {lon0 - lon[0]:g} deg east of the data's "
                         f"western edge and {lon[-1] - lon0:g} deg west of its eastern edge; the local projection "
                         "covers longitudes within [-180, 180) deg of its origin: give one nearer the data's "
                         "centre or cut a narrower region")

