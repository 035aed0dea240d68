"""CF attributes that change what a coordinate or a velocity means: each is honoured (the field equals the one of
the same data written in the plain form) or refused with an error naming the variable, the attribute and what
is allowed (docs/reliability.md, "CF attributes that change a coordinate's meaning").

The files are small synthetic grids, u = 0.1 + 2 (lon - 5) - 0.002 depth, v = 0.2 + 3 (lat - 43) + 0.001 depth
[m/s] (lon in degrees east, lat in degrees north, depth in metres), written to NetCDF in tmp_path where the
attributes must survive a file, built in memory otherwise."""

import math

import numpy as np
import pytest

xr = pytest.importorskip("xarray")

from auv_current_env.currents.ocean.loader import field_from_xarray  # noqa: E402
from auv_current_env.currents.ocean.projection import EARTH_RADIUS, lonlat_to_xy, xy_to_lonlat  # noqa: E402

LON = np.linspace(5.0, 5.06, 7)
LAT = np.linspace(43.0, 43.04, 5)
DEPTH = np.array([0.0, 10.0, 30.0])
K = EARTH_RADIUS * math.pi / 180.0  # metres per degree of latitude


def dataset(lon=LON, lat=LAT, depth=False):
    """The closed-form grid in its plain form: degrees east / north, depth in metres (positive down), m/s."""
    La, Lo = np.meshgrid(lat, lon, indexing="ij")
    u, v = 0.1 + 2.0 * (Lo - 5.0), 0.2 + 3.0 * (La - 43.0)
    dims = ("latitude", "longitude")
    coords = {"longitude": ("longitude", lon, {"units": "degrees_east", "standard_name": "longitude"}),
              "latitude": ("latitude", lat, {"units": "degrees_north", "standard_name": "latitude"})}
    if depth:
        u = u[None] - 0.002 * DEPTH[:, None, None]
        v = v[None] + 0.001 * DEPTH[:, None, None]
        dims = ("depth", *dims)
        coords["depth"] = ("depth", DEPTH, {"units": "m", "positive": "down", "standard_name": "depth"})
    return xr.Dataset({"uo": (dims, u, {"units": "m s-1"}), "vo": (dims, v, {"units": "m s-1"})}, coords=coords)


# ---- the projection's longitude wrap -----------------------------------------------------------------------------

@pytest.mark.parametrize(("lon", "lon0", "east"), [
    (350.03, -9.95, -0.02),        # the red team's case: 29,255,564 m before, -1,625 m now
    (-9.97, 350.05, -0.02),
    (179.99, -179.99, -0.02),      # across the antimeridian
    (-179.99, 179.99, 0.02),
    (0.01, 359.99, 0.02),          # across the 0/360 seam
    (725.01, 5.0, 0.01),           # two turns out
    (-354.99, 5.0, 0.01),
    (185.0, 5.0, -180.0),          # exactly half a turn: -180 (the interval is [-180, 180))
])
def test_projection_wraps_the_longitude_difference_against_the_origin(lon, lon0, east):
    lat0 = 43.04
    x, y = lonlat_to_xy(lon, lat0, (lon0, lat0))
    assert float(x) == pytest.approx(K * math.cos(math.radians(lat0)) * east, abs=1e-6)
    assert float(y) == 0.0
    back, lat = xy_to_lonlat(x, y, (lon0, lat0))
    assert float(back) == pytest.approx(lon0 + east, abs=1e-9)   # in the origin's convention, within 180 deg
    assert float(lat) == lat0
    # arrays, and differences already within [-180, 180) exactly as the plain formula gives them
    lons = np.array([5.0, 5.01, 5.0299999713897705, 5.06])
    xs, _ = lonlat_to_xy(lons, np.full(4, 43.02), (5.03, 43.02))
    np.testing.assert_array_equal(xs, K * math.cos(math.radians(43.02)) * (lons - 5.03))


def test_an_origin_that_would_fold_a_wide_grid_is_refused():
    lon = np.linspace(0.0, 200.0, 5)
    ds = dataset(lon=lon, lat=np.linspace(10.0, 30.0, 5))
    ds["uo"][:], ds["vo"][:] = 0.1, 0.2   # the closed form would reach 390 m/s over 200 deg
    assert field_from_xarray(ds).x.size == 5   # centred: within 100 deg either side
    with pytest.raises(ValueError, match=r"origin longitude 10 deg lies 10 deg east of the data's western edge "
                                         r"and 190 deg west of its eastern edge; the local projection covers "
                                         r"longitudes within \[-180, 180\) deg of its origin"):
        field_from_xarray(ds, origin=(10.0, 20.0))
