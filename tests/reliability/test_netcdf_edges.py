"""NetCDF layouts and options beyond the common ones (2-D NEMO axes, the projection origin,
depth of the wrong type, files that are not regular files). The items the ecosystem work fixed are covered in
tests/test_ocean.py (named in docs/reliability.md)."""

import math
import os
import re
import threading

import numpy as np
import pytest

xr = pytest.importorskip("xarray")

from auv_current_env.currents.ocean.loader import field_from_netcdf, field_from_xarray  # noqa: E402
from auv_current_env.currents.ocean.projection import EARTH_RADIUS  # noqa: E402

LON = np.linspace(5.0, 5.06, 7)
LAT = np.linspace(43.0, 43.04, 5)


def one_d(lon=LON):
    L, La = np.meshgrid(lon, LAT)
    u = 0.1 + 2.0 * (L - lon[0])
    v = 0.2 + 3.0 * (La - LAT[0])
    return xr.Dataset({"uo": (("latitude", "longitude"), u, {"units": "m s-1"}),
                       "vo": (("latitude", "longitude"), v, {"units": "m s-1"})},
                      coords={"longitude": lon, "latitude": LAT})


def nemo(transposed=False, skew=0.0):
    """The same field in NEMO's layout: dimensions (y, x), 2-D nav_lon / nav_lat data variables."""
    ds = one_d()
    L, La = np.meshgrid(LON, LAT)
    L = L + skew * (La - LAT[0])
    dims = ("y", "x")
    arrays = {"uo": ds.uo.values, "vo": ds.vo.values, "nav_lon": L, "nav_lat": La}
    if transposed:
        dims, arrays = ("x", "y"), {k: a.T for k, a in arrays.items()}
    return xr.Dataset({k: (dims, a, {"units": "m s-1"} if k in ("uo", "vo") else {}) for k, a in arrays.items()})


@pytest.mark.parametrize("transposed", [False, True])
def test_rectilinear_grid_written_in_2d_loads_as_its_1d_form(transposed):
    # Before: TypeError (float() of a 2-D latitude row).
    expected = field_from_xarray(one_d())
    field = field_from_xarray(nemo(transposed))
    np.testing.assert_array_equal(field.x, expected.x)
    np.testing.assert_array_equal(field.y, expected.y)
    np.testing.assert_array_equal(field.u, expected.u)
    np.testing.assert_array_equal(field.v, expected.v)
    assert field.metadata["origin"] == expected.metadata["origin"]


def test_curvilinear_grid_is_a_value_error_that_says_regrid():
    with pytest.raises(ValueError, match=r"'nav_lon' and latitude 'nav_lat' are 2-D and the grid is curvilinear "
                                         r".* changes by up to 0.0004 deg\): regrid it"):
        field_from_xarray(nemo(skew=0.01))  # 0.01 deg of longitude per deg of latitude over 0.04 deg


def test_origin_in_minus_180_convention_for_a_0_360_file_projects_onto_the_data():
    # HYCOM-style longitudes 355.00 .. 355.06; origin given as -4.97 (= 355.03). Before the ecosystem fix the
    # field sat 29,000 km away; x of each node is R cos(lat0) (lon - lon0) in radians.
    ds = one_d(LON + 350.0)
    field = field_from_xarray(ds, origin=(-4.97, 43.02))
    expected = EARTH_RADIUS * math.cos(math.radians(43.02)) * np.radians(LON + 350.0 - 355.03)
    np.testing.assert_allclose(field.x, expected, rtol=0, atol=1e-6)
    assert abs(field.x).max() < 3000.0


@pytest.mark.parametrize(("origin", "message"), [
    ((0.0, 90.0), r"origin latitude 90 deg is too close to a pole \(allowed: \|lat0\| <= 89\)"),
    ((5.03, -89.5), r"origin latitude -89.5 deg is too close to a pole"),
    ((10.0, 43.02), r"origin \(10, 43.02\) deg lies far from the data, which spans longitudes 5 .. 5.06"),
    ((5.03, 43.2), r"origin \(5.03, 43.2\) deg lies far from the data"),
    ((-5.03, 43.02), r"lies far from the data"),   # the sign of the longitude lost
])
def test_origin_at_a_pole_or_far_from_the_data_is_refused(origin, message):
    # Before: origin=(0, 90) gave every column x = 0 (cos 90 deg) and a grid that is not increasing.
    with pytest.raises(ValueError, match=message):
        field_from_xarray(one_d(), origin=origin)


def test_origin_near_the_data_is_accepted_with_the_closed_form_projection():
    field = field_from_xarray(one_d(), origin=(5.11, 43.07))   # nearly a box width east and a box height north
    np.testing.assert_allclose(field.x, EARTH_RADIUS * math.cos(math.radians(43.07)) * np.radians(LON - 5.11),
                               rtol=0, atol=1e-6)
    np.testing.assert_allclose(field.y, EARTH_RADIUS * np.radians(LAT - 43.07), rtol=0, atol=1e-6)


@pytest.mark.parametrize("depth", [True, False, "5", [5.0], float("nan")])
def test_depth_of_the_wrong_type_is_a_value_error_also_without_a_depth_axis(depth):
    # Before: a file without a depth axis ignored it; with one, True went on to pandas' TypeError.
    with pytest.raises(ValueError, match=r"depth must be a finite number >= 0 m below the surface, got "):
        field_from_xarray(one_d(), depth=depth)


def test_netcdf_path_that_is_a_fifo_is_refused_without_blocking(tmp_path):
    # Before: open() of the FIFO blocked for good. Run in a thread so a regression fails instead of hanging.
    fifo = tmp_path / "currents.nc"
    os.mkfifo(fifo)
    outcome = []

    def load():
        try:
            field_from_netcdf(fifo)
        except Exception as exc:  # noqa: BLE001 - recorded and checked below
            outcome.append(exc)

    worker = threading.Thread(target=load, daemon=True)
    worker.start()
    worker.join(timeout=20)
    if worker.is_alive():  # unblock the reader: a writer opens and closes the FIFO
        os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
        worker.join(timeout=5)
        pytest.fail("loading a FIFO as NetCDF blocked")
    assert len(outcome) == 1 and type(outcome[0]) is ValueError
    assert re.search(r"NetCDF file '.*currents\.nc' is not a regular file", str(outcome[0]))


@pytest.mark.parametrize("path", [5, None, ["a.nc"]])
def test_netcdf_path_of_the_wrong_type_is_a_value_error(path):
    with pytest.raises(ValueError, match=r"path must be a NetCDF file name \(a string\)"):
        field_from_netcdf(path)
