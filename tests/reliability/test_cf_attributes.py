"""CF attributes that change what a coordinate or a velocity means: each is honoured (the field equals the one of
the same data written in the plain form) or refused with an error naming the variable, the attribute and what
is allowed (docs/reliability.md, "CF attributes that change a coordinate's meaning").

The files are small synthetic grids, u = 0.1 + 2 (lon - 5) - 0.002 depth, v = 0.2 + 3 (lat - 43) + 0.001 depth
[m/s] (lon in degrees east, lat in degrees north, depth in metres), written to NetCDF in tmp_path where the
attributes must survive a file, built in memory otherwise."""

import math
import re

import numpy as np
import pytest

xr = pytest.importorskip("xarray")

from auv_current_env.currents.ocean.loader import field_from_netcdf, field_from_xarray  # noqa: E402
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


def through_file(ds, tmp_path, name="currents.nc", encoding=None):
    path = tmp_path / name
    ds.to_netcdf(path, encoding=encoding)
    return path


def assert_same_field(field, expected):
    for name in ("x", "y", "u", "v"):
        np.testing.assert_array_equal(getattr(field, name), getattr(expected, name), err_msg=name)
    assert field.metadata["origin"] == expected.metadata["origin"]
    assert field.metadata["region"] == expected.metadata["region"]


def with_coord(ds, name, values, **attrs):
    """``ds`` with coordinate ``name`` replaced by ``values`` and its attributes updated by ``attrs`` (an
    attribute given as None is removed)."""
    merged = {**ds[name].attrs, **attrs}
    return ds.assign_coords({name: (name, np.asarray(values), {k: a for k, a in merged.items() if a is not None})})


# ---- longitude and latitude units ------------------------------------------------------------------------------

@pytest.mark.parametrize(("axis", "units"), [
    ("longitude", "degrees_east"), ("longitude", "degree_east"), ("longitude", "degree_E"),
    ("longitude", "degrees_E"), ("longitude", "degreeE"), ("longitude", "degreesE"), ("longitude", "Degrees_East"),
    ("longitude", None),
    ("latitude", "degree_north"), ("latitude", "degree_N"), ("latitude", "degrees_N"), ("latitude", "degreeN"),
    ("latitude", "degreesN"), ("latitude", "DEGREES_NORTH"), ("latitude", None),
])
def test_every_cf_spelling_of_degrees_east_and_north_reads_alike(tmp_path, axis, units):
    plain = dataset()
    expected = field_from_xarray(plain)
    spelled = with_coord(plain, axis, plain[axis].values, units=units)
    assert_same_field(field_from_netcdf(through_file(spelled, tmp_path)), expected)


@pytest.mark.parametrize(("axis", "units", "order"), [
    ("longitude", "degrees_west", "as stored"), ("longitude", "degrees_west", "sorted"),
    ("longitude", "degree_W", "sorted"), ("longitude", "degreesW", "as stored"),
    ("latitude", "degrees_south", "as stored"), ("latitude", "degrees_south", "sorted"),
    ("latitude", "degree_S", "sorted"),
])
def test_degrees_west_and_south_read_as_the_negated_east_and_north_file(tmp_path, axis, units, order):
    # Before: degrees_west was read as east, a silent mirror of the map 2 x 5 deg away.
    plain = dataset()
    negated = with_coord(plain, axis, -plain[axis].values, units=units)
    if order == "sorted":  # -5.06 .. -5.0 W: east to west once negated, reversed by the loader
        negated = negated.sortby(axis)
    field = field_from_netcdf(through_file(negated, tmp_path))
    assert_same_field(field, field_from_xarray(plain))
    # a region is in degrees east and north whatever the file's units
    region = (5.01, 5.05, 43.01, 43.03)
    assert_same_field(field_from_xarray(negated, region=region), field_from_xarray(plain, region=region))


@pytest.mark.parametrize(("axis", "units", "message"), [
    ("longitude", "degrees", r"longitude coordinate 'longitude' has units='degrees'; allowed are the CF spellings "
                             r"degrees_east, degree_east, degree_E, degrees_E, degreeE, degreesE \(case ignored\), "
                             r"or degrees_west, .* \(read negated\); CF gives plain 'degrees' to the axes of a "
                             r"rotated pole"),
    ("longitude", "radians", r"longitude coordinate 'longitude' has units='radians'; allowed are the CF spellings"),
    ("longitude", "degrees_north", r"longitude coordinate 'longitude' has units='degrees_north'"),
    ("latitude", "degrees_east", r"latitude coordinate 'latitude' has units='degrees_east'; allowed are the CF "
                                 r"spellings degrees_north, .* or degrees_south"),
    ("latitude", "m", r"latitude coordinate 'latitude' has units='m'"),
    ("latitude", 1, r"latitude coordinate 'latitude' has units=1"),
])
def test_other_longitude_and_latitude_units_are_refused_naming_the_attribute(axis, units, message):
    ds = dataset()
    with pytest.raises(ValueError, match=message):
        field_from_xarray(with_coord(ds, axis, ds[axis].values, units=units))


@pytest.mark.parametrize(("axis", "values", "message"), [
    ("latitude", np.linspace(89.0, 91.0, 5), r"latitude coordinate 'latitude' holds 90.5 \(index 3, 2 value\(s\) "
                                             r"in all\); allowed are finite latitudes within \[-90, 90\] deg"),
    ("latitude", np.linspace(-91.0, -90.2, 5), r"latitude coordinate 'latitude' holds -91.0 \(index 0, 5 value"),
    ("latitude", np.r_[LAT[:2], np.nan, LAT[3:]], r"latitude coordinate 'latitude' holds nan \(index 2"),
    ("longitude", LON + 360.0, r"longitude coordinate 'longitude' holds 365.0 \(index 0, 7 value\(s\) in all\); "
                               r"allowed are finite longitudes within \[-360, 360\] deg"),
    ("longitude", LON - 370.0, r"longitude coordinate 'longitude' holds -365.0"),
    ("longitude", np.r_[LON[:-1], 9.96921e36], r"longitude coordinate 'longitude' holds 9.96921e\+36 \(index 6"),
])
def test_coordinates_off_the_earth_are_refused(axis, values, message):
    with pytest.raises(ValueError, match=message):
        field_from_xarray(with_coord(dataset(), axis, values))


@pytest.mark.parametrize("lon", [np.linspace(359.94, 360.0, 7), np.linspace(-360.0, -359.94, 7), LON + 180.0])
def test_longitudes_up_to_a_whole_turn_either_way_are_read(lon):
    field = field_from_xarray(with_coord(dataset(), "longitude", lon))
    np.testing.assert_allclose(field.x, K * math.cos(math.radians(43.02)) * (lon - 0.5 * (lon[0] + lon[-1])),
                               rtol=0, atol=1e-6)


# ---- depth units and positive ----------------------------------------------------------------------------------

@pytest.mark.parametrize(("units", "per_metre", "positive"), [
    ("m", 1.0, "down"), ("meters", 1.0, "down"), ("metre", 1.0, "down"), ("M", 1.0, "down"), (None, 1.0, "down"),
    ("km", 1e-3, "down"), ("kilometers", 1e-3, "down"), ("cm", 100.0, "down"), ("mm", 1000.0, "down"),
    ("km", 1e-3, "up"), ("cm", 100.0, "up"), ("m", 1.0, "UP"),
])
def test_depth_units_are_converted_to_metres(tmp_path, units, per_metre, positive):
    # Before: a depth axis in km (0, 0.01, 0.03) was read as metres: depth=12 gave the deepest level, 30 m down.
    plain = dataset(depth=True)
    levels = DEPTH * per_metre * (-1.0 if positive.lower() == "up" else 1.0)
    ds = with_coord(plain, "depth", levels, units=units, positive=positive)
    path = through_file(ds, tmp_path)
    for options in ({}, {"depth": 12.0}, {"depth": 20.0, "depth_method": "linear"}, {"depth": 30.0}):
        field, expected = field_from_netcdf(path, **options), field_from_xarray(plain, **options)
        np.testing.assert_allclose(field.u, expected.u, rtol=0, atol=1e-12)
        np.testing.assert_allclose(field.v, expected.v, rtol=0, atol=1e-12)
        assert field.metadata["depth"] == pytest.approx(expected.metadata["depth"], abs=1e-9)
    assert field_from_netcdf(path, depth=12.0).metadata["depth"] == pytest.approx(10.0, abs=1e-9)
    with pytest.raises(ValueError, match=r"depth 100.0 m lies below the deepest level 30 m"):
        field_from_netcdf(path, depth=100.0)


@pytest.mark.parametrize("units", ["dbar", "decibar", "level", "sigma_level", "1", "degC", "kilofurlong", 10])
def test_other_depth_units_are_refused_naming_the_attribute(units):
    ds = with_coord(dataset(depth=True), "depth", DEPTH, units=units)
    with pytest.raises(ValueError, match=rf"depth coordinate 'depth' has units={re.escape(repr(units))}; allowed "
                                         r"is a length \(m, meters, metre, km, cm, mm, ft, \.\.\.\), which is "
                                         r"converted to metres; a pressure or model-level axis must be converted"):
        field_from_xarray(ds)


@pytest.mark.parametrize(("levels", "positive", "above"), [
    (DEPTH, "up", "-30, -10"),             # depths 0, 10, 30 labelled heights: 10 and 30 m above the sea
    (-DEPTH, "down", "-30, -10"),          # heights 0, -10, -30 labelled depths
    (np.array([-5.0, 0.0, 10.0]), None, "-5"),   # mixed signs without the attribute: depths, one above
])
def test_positive_that_contradicts_the_levels_is_refused(levels, positive, above):
    # Before: the levels were sorted and the "shallowest" was 30 m above the surface, silently.
    ds = with_coord(dataset(depth=True), "depth", levels, positive=positive)
    said = re.escape(repr(positive or "down"))
    with pytest.raises(ValueError, match=rf"depth coordinate 'depth' \(units='m', positive={said}\) "
                                         rf"puts level\(s\) {above} m above the sea surface; CF positive='down'"):
        field_from_xarray(ds)


# ---- valid_range, valid_min, valid_max ---------------------------------------------------------------------------

@pytest.mark.parametrize(("attrs", "message"), [
    ({"valid_range": np.array([5.0, -5.0])},
     r"variable 'uo' has valid_range=\[5.0, -5.0\], whose minimum exceeds its maximum; CF's valid_range is "
     r"\[smallest, largest\] valid value: fix or delete the attribute"),
    ({"valid_min": 5.0, "valid_max": -5.0},
     r"variable 'uo' has valid_min=5.0 > valid_max=-5.0; CF wants valid_min <= valid_max"),
    ({"valid_range": np.array([-5.0, 5.0]), "valid_min": -3.0},
     r"variable 'uo' has valid_range=\[-5.0, 5.0\] and valid_min=-3.0, which disagree; CF allows valid_range or "
     r"valid_min/valid_max, not both"),
    ({"valid_range": np.array([-5.0, 0.0, 5.0])},
     r"variable 'uo' has valid_range=\[-5.0, 0.0, 5.0\]; CF allows 2 finite numbers \[smallest, largest\]"),
    ({"valid_range": "-5 5"}, r"variable 'uo' has valid_range='-5 5'; CF allows 2 finite numbers"),
    ({"valid_min": np.nan}, r"variable 'uo' has valid_min=nan; CF allows one finite number"),
    ({"valid_max": "5"}, r"variable 'uo' has valid_max='5'; CF allows one finite number \(in the variable's "
                         r"stored type\)"),
])
def test_inconsistent_valid_bounds_are_refused_naming_the_attribute(tmp_path, attrs, message):
    # Before: an inverted valid_range said "every grid cell is land"; a string bound was parsed as a number.
    ds = dataset()
    ds["uo"].attrs.update(attrs)
    with pytest.raises(ValueError, match=message):
        field_from_xarray(ds)
    if not isinstance(next(iter(attrs.values())), str):  # the same through a file
        with pytest.raises(ValueError, match=message):
            field_from_netcdf(through_file(ds, tmp_path))


@pytest.mark.parametrize("attrs", [
    {"valid_range": np.array([-5.0, 5.0])},
    {"valid_range": np.array([-5.0, 5.0]), "valid_min": -5.0, "valid_max": 5.0},   # both, stating the same
    {"valid_min": np.float32(-5.0)}, {"valid_max": 5},
])
def test_consistent_valid_bounds_mask_nothing_in_range(tmp_path, attrs):
    ds = dataset()
    ds["uo"].attrs.update(attrs)
    assert_same_field(field_from_netcdf(through_file(ds, tmp_path)), field_from_xarray(dataset()))


@pytest.mark.parametrize("scale", [1e-4, -1e-4])
def test_integer_valid_range_of_a_packed_variable_is_in_packed_units(tmp_path, scale):
    # CF states valid_range in the packed type. Before: an integer valid_range was read in data units (990 ..
    # 1910 m/s), so every cell was land; with a negative scale_factor the packed minimum is the largest value.
    ds = dataset()
    packed = sorted((round(0.099 / scale), round(0.191 / scale)))   # data 0.099 .. 0.191 m/s
    ds["uo"].attrs["valid_range"] = np.array(packed, dtype=np.int16)
    packing = {"dtype": "int16", "scale_factor": scale, "add_offset": 0.0, "_FillValue": -32767}
    field = field_from_netcdf(through_file(ds, tmp_path, encoding={"uo": packing, "vo": packing}))
    u = ds["uo"].values
    np.testing.assert_array_equal(field.land, (u < 0.099) | (u > 0.191))   # columns 5 and 6: 0.2, 0.22 m/s
    assert field.metadata["land_cells"] == 10


def test_a_valid_range_that_excludes_every_value_says_so():
    ds = dataset()
    ds["uo"].attrs.update(valid_min=9.0, valid_max=9.0)
    with pytest.raises(ValueError, match=r"every grid cell is land \(NaN, a fill value or outside the valid "
                                         r"range\) in the cut region \('uo' has valid_min=9.0, valid_max=9.0\)"):
        field_from_xarray(ds)


# ---- velocity units ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize(("u_units", "v_units", "u_per_ms", "v_per_ms"), [
    ("m s-1", "m s-1", 1.0, 1.0), ("  m/s ", "M S-1", 1.0, 1.0),
    ("cm s-1", "m s-1", 100.0, 1.0),                       # each variable by its own units
    ("knots", "mm/s", 3600.0 / 1852.0, 1000.0), ("ft/s", "ft s-1", 1 / 0.3048, 1 / 0.3048),
])
def test_velocity_units_convert_each_variable_by_its_own(tmp_path, u_units, v_units, u_per_ms, v_per_ms):
    plain = dataset()
    ds = plain.copy(deep=True)
    ds["uo"] = ds["uo"] * u_per_ms
    ds["vo"] = ds["vo"] * v_per_ms
    ds["uo"].attrs, ds["vo"].attrs = {"units": u_units}, {"units": v_units}
    field, expected = field_from_netcdf(through_file(ds, tmp_path)), field_from_xarray(plain)
    np.testing.assert_allclose(field.u, expected.u, rtol=1e-14, atol=0)
    np.testing.assert_allclose(field.v, expected.v, rtol=1e-14, atol=0)
    assert (field.metadata["u_units"], field.metadata["v_units"]) == (u_units, v_units)


@pytest.mark.parametrize("units", [None, "", "   "])
def test_missing_or_blank_velocity_units_are_m_per_s_with_a_warning(units):
    ds = dataset()
    if units is None:
        del ds["uo"].attrs["units"]
    else:
        ds["uo"].attrs["units"] = units
    with pytest.warns(UserWarning, match=r"velocity variable\(s\) 'uo' have no 'units' attribute \(CF requires "
                                         r"one\): taken as m/s; pass velocity_units="):
        field = field_from_xarray(ds)
    assert_same_field(field, field_from_xarray(dataset()))
    assert field.metadata["u_units"] == "m s-1"


@pytest.mark.parametrize(("units", "message"), [
    (1, r"velocity variable 'uo': velocity units must be a string such as 'm s-1', got 1; pass velocity_units="),
    ("m", r"velocity variable 'uo': unknown velocity units 'm': allowed are a length over a time"),
    ("cm", r"velocity variable 'uo': unknown velocity units 'cm'"),
])
def test_velocity_units_that_are_no_speed_are_refused(units, message):
    ds = dataset()
    ds["uo"].attrs["units"] = units
    with pytest.raises(ValueError, match=message):
        field_from_xarray(ds)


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
