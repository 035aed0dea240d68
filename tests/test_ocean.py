"""Ocean-model currents from NetCDF / xarray: names, projection, CF units, depth, time, region, packing, land."""

import re
from pathlib import Path

import numpy as np
import pytest

xr = pytest.importorskip("xarray")

from auv_current_env.currents import GriddedField  # noqa: E402
from auv_current_env.currents.ocean.cf import velocity_scale  # noqa: E402
from auv_current_env.currents.ocean.loader import field_from_netcdf, field_from_xarray  # noqa: E402
from auv_current_env.currents.ocean.projection import (  # noqa: E402
    haversine,
    lonlat_to_xy,
    projection_error_bound,
    xy_to_lonlat,
)

SAMPLE = Path(__file__).resolve().parents[1] / "auv_current_env" / "data" / "ocean_sample.nc"


def small_dataset(u_name="uo", v_name="vo", lon_name="longitude", lat_name="latitude", depth=True, attrs=None,
                  units="m s-1"):
    lon = np.linspace(-70.0, -69.9, 11)
    lat = np.linspace(40.0, 40.08, 9)
    times = np.datetime64("2026-01-01") + np.arange(3) * np.timedelta64(3, "h")
    depths = np.array([0.0, 10.0, 30.0])
    L, La = np.meshgrid(lon, lat)
    base_u = 0.3 + 0.2 * (L - lon[0]) * 10
    base_v = -0.1 + 0.4 * (La - lat[0]) * 10
    shape = (times.size, depths.size, lat.size, lon.size) if depth else (times.size, lat.size, lon.size)
    u = np.zeros(shape)
    v = np.zeros(shape)
    for i in range(times.size):
        if depth:
            for k, d in enumerate(depths):
                u[i, k] = base_u * (1 + 0.1 * i) * (1 - d / 100)
                v[i, k] = base_v * (1 + 0.1 * i) * (1 - d / 100)
        else:
            u[i], v[i] = base_u * (1 + 0.1 * i), base_v * (1 + 0.1 * i)
    dims = ("time", "depth", lat_name, lon_name) if depth else ("time", lat_name, lon_name)
    coords = {"time": times, lat_name: lat, lon_name: lon}
    if depth:
        coords["depth"] = depths
    unit = {} if units is None else {"units": units}
    return xr.Dataset({u_name: (dims, u, {**unit, **dict(attrs or {}).get("u", {})}),
                       v_name: (dims, v, {**unit, **dict(attrs or {}).get("v", {})})}, coords=coords)


def test_sample_file_round_trips_at_the_nodes():
    ds = xr.open_dataset(SAMPLE)
    field = field_from_netcdf(SAMPLE)
    assert isinstance(field, GriddedField)
    assert field.metadata["u_var"] == "uo" and field.metadata["depth"] == pytest.approx(0.494, abs=1e-6)
    uo = ds.uo.isel(depth=0).values
    vo = ds.vo.isel(depth=0).values
    X, Y = np.meshgrid(field.x, field.y)
    for k, t in enumerate(field.t):
        u, v = field.velocity(X, Y, t)
        water = np.isfinite(uo[k])
        np.testing.assert_allclose(u[water], uo[k][water], rtol=0, atol=1e-6)
        np.testing.assert_allclose(v[water], vo[k][water], rtol=0, atol=1e-6)
        assert np.all(u[~water] == 0.0)
    assert field.land is not None and field.land.sum() == int(np.isnan(uo[0]).sum())
    assert field.t[1] == 3600.0


def test_sample_is_small():
    assert SAMPLE.stat().st_size < 400 * 1024


@pytest.mark.parametrize(("u_name", "v_name", "lon", "lat"), [
    ("uo", "vo", "longitude", "latitude"),           # Copernicus
    ("water_u", "water_v", "lon", "lat"),            # HYCOM
    ("u", "v", "lon", "lat"),
])
def test_common_names_are_detected(u_name, v_name, lon, lat):
    field = field_from_xarray(small_dataset(u_name, v_name, lon, lat))
    assert (field.metadata["u_var"], field.metadata["v_var"]) == (u_name, v_name)


def test_cf_standard_names_are_detected():
    attrs = {"u": {"standard_name": "eastward_sea_water_velocity"},
             "v": {"standard_name": "northward_sea_water_velocity"}}
    field = field_from_xarray(small_dataset("east_vel", "north_vel", attrs=attrs))
    assert field.metadata["u_var"] == "east_vel"


def test_names_can_be_overridden():
    ds = small_dataset("uo", "vo").rename({"uo": "cur_e", "vo": "cur_n"})
    field = field_from_xarray(ds, u_var="cur_e", v_var="cur_n")
    assert field.metadata["v_var"] == "cur_n"


def test_missing_or_mislabelled_variables_give_a_clear_error():
    ds = small_dataset("speed", "direction")
    with pytest.raises(ValueError, match=r"no current velocity variables found.*speed.*direction.*u_var="):
        field_from_xarray(ds)
    with pytest.raises(ValueError, match=r"\['uo'\] not in the dataset; it has: speed, direction"):
        field_from_xarray(ds, u_var="uo", v_var="direction")
    with pytest.raises(ValueError, match="both u_var and v_var"):
        field_from_xarray(ds, u_var="speed")
    with pytest.raises(ValueError, match="latitude"):
        field_from_xarray(small_dataset(lat_name="northing"))


def test_projection_matches_haversine_within_the_stated_bound():
    origin = (5.03, 43.02)
    rng = np.random.default_rng(0)
    lon = rng.uniform(4.9, 5.16, (200, 2))
    lat = rng.uniform(42.92, 43.12, (200, 2))
    x, y = lonlat_to_xy(lon, lat, origin)
    projected = np.hypot(x[:, 0] - x[:, 1], y[:, 0] - y[:, 1])
    true = haversine(lon[:, 0], lat[:, 0], lon[:, 1], lat[:, 1])
    bound = projection_error_bound(origin[1], 42.92, 43.12, 0.26)
    assert bound < 0.005
    assert np.max(np.abs(projected / true - 1)) <= bound
    lo, la = xy_to_lonlat(x, y, origin)
    np.testing.assert_allclose(lo, lon, atol=1e-9)
    np.testing.assert_allclose(la, lat, atol=1e-9)


def test_depth_nearest_and_linear():
    ds = small_dataset()
    near = field_from_xarray(ds, depth=12.0)
    lin = field_from_xarray(ds, depth=20.0, depth_method="linear")
    surface = field_from_xarray(ds)
    x0, y0 = near.x[3], near.y[4]
    u_s = surface.velocity(x0, y0, 0.0)[0]
    assert near.metadata["depth"] == 10.0
    assert near.velocity(x0, y0, 0.0)[0] == pytest.approx(u_s * 0.9, rel=1e-9)
    assert lin.velocity(x0, y0, 0.0)[0] == pytest.approx(u_s * 0.8, rel=1e-9)
    with pytest.raises(ValueError, match="outside the levels"):
        field_from_xarray(ds, depth=500.0, depth_method="linear")
    with pytest.raises(ValueError, match="depth_method"):
        field_from_xarray(ds, depth=5.0, depth_method="cubic")


def test_region_and_time_window_are_cut():
    ds = small_dataset()
    field = field_from_xarray(ds, region=(-69.985, -69.915, 40.015, 40.065),
                              time_window=("2026-01-01T02:00", "2026-01-01T07:00"))
    assert field.x.size == 7 and field.y.size == 5
    assert list(field.t) == [0.0, 3 * 3600.0]
    assert field.metadata["time_origin"].startswith("2026-01-01T03")
    with pytest.raises(ValueError, match="region"):
        field_from_xarray(ds, region=(-70.0, -69.9, 40.1, 40.0))
    with pytest.raises(ValueError, match="lon_min != lon_max"):
        field_from_xarray(ds, region=(-70.0, -70.0, 40.0, 40.1))


def test_latitude_stored_north_to_south_is_flipped():
    ds = small_dataset()
    flipped = ds.isel(latitude=slice(None, None, -1))
    a, b = field_from_xarray(ds), field_from_xarray(flipped)
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_allclose(a.velocity(10.0, 20.0, 0.0), b.velocity(10.0, 20.0, 0.0))


def test_nan_cells_are_land():
    ds = small_dataset()
    ds["uo"][:, :, -2:, -3:] = np.nan
    ds["vo"][:, :, -2:, -3:] = np.nan
    field = field_from_xarray(ds)
    assert field.land.sum() == 6
    assert field.is_land(field.x[-1], field.y[-1])
    assert not field.is_land(field.x[0], field.y[0])
    assert field.velocity(field.x[-1], field.y[-1], 0.0)[0] == 0.0


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        field_from_netcdf(tmp_path / "nope.nc")
    bad = tmp_path / "bad.nc"
    bad.write_text("not netcdf")
    with pytest.raises(ValueError, match="cannot open"):
        field_from_netcdf(bad)


def test_gridded_field_classmethods_delegate():
    assert GriddedField.from_netcdf(SAMPLE).metadata["u_var"] == "uo"
    assert GriddedField.from_xarray(small_dataset()).metadata["u_var"] == "uo"


def test_land_mask_validation():
    with pytest.raises(ValueError, match="land must be a boolean mask"):
        GriddedField([0, 1, 2], [0, 1], np.zeros((2, 3)), np.zeros((2, 3)), land=np.zeros((3, 2), bool))


# ---- land in scenarios, the environment, the solver and the CLI ---------------------------------------------

def test_ocean_sample_scenario_is_registered_and_checked():
    import warnings

    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    import auv_current_env  # noqa: F401

    env = gym.make("auv_current_env/R2D4-OceanSample-v0")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
    assert env.unwrapped.scenario.land is not None


def test_entering_land_ends_the_episode_as_a_failure():
    import gymnasium as gym

    import auv_current_env  # noqa: F401

    env = gym.make("auv_current_env/R2D4-OceanSample-v0", action_mode="heading")
    env.reset(seed=0, options={"start_heading": np.pi / 2})
    for _ in range(3000):
        _, reward, terminated, truncated, info = env.step(np.array([0.5], np.float32))  # due north
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert info["reason"] == "land" and not info["is_success"]
    assert env.unwrapped.scenario.land(*info["position"][:, None])[0]
    assert reward < -50.0  # the same penalty as leaving the domain (time limit / tau + 1)


def test_vector_env_ends_land_crossings_too():
    import gymnasium as gym

    import auv_current_env  # noqa: F401

    envs = gym.make_vec("auv_current_env/R2D4-OceanSample-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        action_mode="heading")
    envs.reset(seed=0)
    actions = np.array([[0.5], [0.0]], dtype=np.float32)  # one north into the coast, one east along the water
    for _ in range(3000):
        _, _, terminated, truncated, info = envs.step(actions)
        if terminated[0]:
            break
    assert terminated[0] and info["reason"][0] == "land"
    assert not terminated[1] or info["reason"][1] != "land"


def test_start_or_goal_on_land_is_rejected():
    from auv_current_env.scenarios import Scenario, make_scenario

    s = make_scenario("ocean-sample")
    with pytest.raises(ValueError, match="start .* lies on land"):
        Scenario(name="x", field=s.field, start=(0.0, 1800.0), goal=s.goal, bounds=s.bounds, time_limit=100.0)
    with pytest.raises(ValueError, match="goal .* lies on land"):
        Scenario(name="x", field=s.field, start=s.start, goal=(0.0, 2000.0), bounds=s.bounds, time_limit=100.0)


def test_yaml_scenario_can_point_at_a_netcdf_file(tmp_path):
    import shutil

    from auv_current_env.scenarios import load_scenario_file

    shutil.copy(SAMPLE, tmp_path / "currents.nc")
    (tmp_path / "harbour.yml").write_text(
        "name: harbour\n"
        "field: {type: netcdf, path: currents.nc, depth: 9.0, outside: hold}\n"
        "start: [-2000, -300]\ngoal: [1800, 300]\nbounds: [-2400, 2400, -2200, 2200]\ntime_limit: 6000\n")
    s = load_scenario_file(tmp_path / "harbour.yml")
    assert s.field.metadata["depth"] == pytest.approx(9.573, abs=1e-3)
    assert s.land is not None
    (tmp_path / "bad.yml").write_text((tmp_path / "harbour.yml").read_text().replace("currents.nc", "none.nc"))
    with pytest.raises(ValueError, match="does not exist"):
        load_scenario_file(tmp_path / "bad.yml")


def test_solver_discards_extremals_through_land():
    from auv_current_env.scenarios import make_scenario
    from baselines.optimal import solve_min_time

    s = make_scenario("ocean-sample")
    # From the west of the headland to its east, close under the coast: the straight line crosses land.
    start, goal = (-700.0, 900.0), (700.0, 900.0)
    assert s.land(np.linspace(start[0], goal[0], 50), np.full(50, 900.0)).any()
    sol = solve_min_time(s.field, start, goal, 1.544, valid=lambda x, y: ~s.land(x, y), horizon=3000.0,
                         heading_step=np.radians(1.0))
    assert sol.status in ("optimal", "blocked")
    if sol.has_path:
        assert not s.land(sol.x, sol.y).any()
    else:
        assert sol.rejected  # every hit crossed land, and none is returned as a path


def test_plot_field_draws_land(tmp_path, capsys):
    from baselines.cli import main

    out = tmp_path / "field.png"
    assert main(["plot-field", "--scenario", str(SAMPLE), "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    import matplotlib.image

    img = matplotlib.image.imread(out)
    sand = np.all(np.abs(img[..., :3] - np.array([0.82, 0.74, 0.55])) < 0.02, axis=-1)
    assert sand.sum() > 1000  # land is drawn


# ---- CF conventions, each on a transformed copy of the shipped sample ---------------------------------------
#
# The reference numbers are read from the original file with netCDF4 (not through the loader) at one water node;
# a transformed copy must give the same current there, at the point computed by hand from the projection
# x = R cos(lat0) (lon - lon0), y = R (lat - lat0) about the origin (5.03 E, 43.02 N).

ORIGIN = (5.03, 43.02)
K, J, I = 2, 10, 12  # time, latitude, longitude index of the reference node (water)


def sample():
    return xr.open_dataset(SAMPLE).load()


def reference(depth_index=0, time_index=K):
    """(u, v) [m/s] of the reference node in the original file, the node's lon, lat [deg] and time [s]."""
    netCDF4 = pytest.importorskip("netCDF4")
    with netCDF4.Dataset(SAMPLE) as nc:
        u = float(nc["uo"][time_index, depth_index, J, I])
        v = float(nc["vo"][time_index, depth_index, J, I])
        lon, lat = float(nc["longitude"][I]), float(nc["latitude"][J])
    assert np.isfinite(u) and np.isfinite(v) and abs(u) > 1e-3
    return u, v, lon, lat, 3600.0 * time_index


def node_xy(lon, lat, origin=ORIGIN):
    k = 6_371_008.8 * np.pi / 180.0
    return k * np.cos(np.radians(origin[1])) * (lon - origin[0]), k * (lat - origin[1])


def velocity_at_reference(field, lon, lat, t, origin=ORIGIN):
    return field.velocity(*node_xy(lon, lat, origin), t)


def write(ds, path, encoding=None):
    ds.to_netcdf(path, encoding=encoding)
    return path


@pytest.mark.parametrize(("units", "factor"), [
    ("m s-1", 1.0), ("m/s", 1.0), ("m.s-1", 1.0), ("m s**-1", 1.0), ("m s^-1", 1.0), ("meter second-1", 1.0),
    ("metres per second", 1.0), ("M/S", 1.0), ("m sec-1", 1.0), ("cm/s", 0.01), ("cm s-1", 0.01),
    ("centimeter/second", 0.01), ("mm s-1", 0.001), ("km/h", 1 / 3.6), ("knots", 1852 / 3600),
    ("kt", 1852 / 3600), ("knot", 1852 / 3600), ("m day-1", 1 / 86400),
])
def test_velocity_unit_spellings(units, factor):
    assert velocity_scale(units) == pytest.approx(factor, rel=1e-15)


@pytest.mark.parametrize("units", ["degC", "m", "s-1", "m2 s-1", "ms-1", "m s-2", "1", "m s", "furlongs/fortnight"])
def test_other_velocity_units_are_rejected_naming_variable_and_unit(units):
    ds = sample()
    ds["vo"].attrs["units"] = units
    with pytest.raises(ValueError, match=rf"velocity variable 'vo': unknown velocity units '{re.escape(units)}'"):
        field_from_xarray(ds)


@pytest.mark.parametrize(("units", "per_metre_per_second"), [("cm s-1", 100.0), ("cm/s", 100.0),
                                                            ("knots", 3600 / 1852), ("mm.s-1", 1000.0)])
def test_a_file_in_other_velocity_units_loads_at_the_right_speed(tmp_path, units, per_metre_per_second):
    u0, v0, lon, lat, t = reference()
    ds = sample()
    for name in ("uo", "vo"):
        ds[name] = ds[name] * per_metre_per_second
        ds[name].attrs.update(units=units, valid_min=-5.0 * per_metre_per_second, valid_max=5.0 * per_metre_per_second)
    field = field_from_netcdf(write(ds, tmp_path / "converted.nc"), origin=ORIGIN)
    assert field.metadata["u_units"] == units
    u, v = velocity_at_reference(field, lon, lat, t)
    assert u == pytest.approx(u0, rel=1e-6) and v == pytest.approx(v0, rel=1e-6)


def test_missing_velocity_units_warn_and_are_m_per_s_and_velocity_units_overrides():
    u0, v0, lon, lat, t = reference()
    ds = sample()
    del ds["uo"].attrs["units"]
    with pytest.warns(UserWarning, match=r"'uo' have no 'units' attribute .* taken as m/s"):
        field = field_from_xarray(ds, origin=ORIGIN)
    assert velocity_at_reference(field, lon, lat, t)[0] == pytest.approx(u0, rel=1e-6)
    for name in ("uo", "vo"):
        ds[name] = ds[name] * 100.0
        ds[name].attrs = {}  # the file says nothing
    field = field_from_xarray(ds, origin=ORIGIN, velocity_units="cm s-1")
    u, v = velocity_at_reference(field, lon, lat, t)
    assert (u, v) == (pytest.approx(u0, rel=1e-6), pytest.approx(v0, rel=1e-6))
    with pytest.raises(ValueError, match="velocity_units: unknown velocity units 'm'"):
        field_from_xarray(ds, velocity_units="m")


def test_speeds_no_ocean_has_are_rejected_as_wrong_units():
    ds = sample()
    ds["uo"] = ds["uo"] * 100.0
    ds["uo"].attrs = {"units": "m s-1"}  # a cm/s file labelled m/s
    with pytest.raises(ValueError, match=r"'uo' holds .* m/s \(from units 'm s-1'\), faster than any ocean current"):
        field_from_xarray(ds)


@pytest.mark.parametrize("order", ["surface-first", "bottom-first", "no-attribute"])
def test_depth_axis_positive_up_is_honoured(tmp_path, order):
    u_surface, _, lon, lat, t = reference(depth_index=0)
    u_deep, v_deep, *_ = reference(depth_index=1)
    ds = sample()
    heights = ds.assign_coords(depth=("depth", -ds.depth.values.astype(float),
                                      {"standard_name": "depth", "units": "m", "positive": "up"}))
    if order == "bottom-first":  # z increasing upward, as many models store it
        heights = heights.isel(depth=slice(None, None, -1))
    if order == "no-attribute":  # negative levels are heights even when the file forgets to say so
        del heights["depth"].attrs["positive"]
    path = write(heights, tmp_path / "heights.nc")
    ten = field_from_netcdf(path, depth=10.0, origin=ORIGIN)
    assert ten.metadata["depth"] == pytest.approx(9.573, abs=1e-5)
    assert velocity_at_reference(ten, lon, lat, t) == (pytest.approx(u_deep, rel=1e-6), pytest.approx(v_deep, rel=1e-6))
    surface = field_from_netcdf(path, origin=ORIGIN)
    assert surface.metadata["depth"] == pytest.approx(0.494, abs=1e-5)
    assert velocity_at_reference(surface, lon, lat, t)[0] == pytest.approx(u_surface, rel=1e-6)
    w = (5.0 - 0.494) / (9.573 - 0.494)
    linear = field_from_netcdf(path, depth=5.0, depth_method="linear", origin=ORIGIN)
    assert velocity_at_reference(linear, lon, lat, t)[0] == pytest.approx((1 - w) * u_surface + w * u_deep, rel=1e-5)


def test_bad_positive_attribute_is_rejected():
    ds = sample()
    ds["depth"].attrs["positive"] = "upward"
    with pytest.raises(ValueError, match=r"depth coordinate 'depth' has positive='upward'; CF allows 'up' or 'down'"):
        field_from_xarray(ds, depth=5.0)


def shifted_longitudes(ds, shift, convention):
    """The sample moved ``shift`` degrees east, stored in ``convention`` ("180": -180..180, "360": 0..360) with
    the longitude axis sorted as such files are (so a region across the seam is split in two pieces)."""
    lon = ds.longitude.values.astype(float) + shift
    lon = (lon + 180.0) % 360.0 - 180.0 if convention == "180" else lon % 360.0
    return ds.assign_coords(longitude=("longitude", lon, ds.longitude.attrs)).sortby("longitude")


@pytest.mark.parametrize(("shift", "convention", "region_lon", "origin_lon"), [
    (350.0, "360", (-5.0001, -4.9399), -4.97),        # HYCOM 0-360 grid, region in -180..180
    (-10.0, "180", (354.9999, 355.0601), 355.03),     # -180..180 grid, region in 0..360
    (174.97, "180", (179.9699, -179.9699), 180.0),    # across the antimeridian, grid in -180..180
    (174.97, "360", (179.9699, -179.9699), -180.0),   # ... grid in 0..360
    (-5.03, "360", (-0.0301, 0.0301), 0.0),           # across the 0/360 seam, grid in 0..360
    (-5.03, "360", (359.9699, 0.0301), 360.0),        # ... region in 0..360
    (-5.03, "180", (359.9699, 0.0301), 0.0),          # ... grid in -180..180
])
def test_longitude_conventions_and_seams(shift, convention, region_lon, origin_lon):
    u0, v0, lon, lat, t = reference()
    ds = shifted_longitudes(sample(), shift, convention)
    field = field_from_xarray(ds, region=(*region_lon, 43.0, 43.04), origin=(origin_lon, ORIGIN[1]))
    assert field.x.size == 41  # every column, once, in order: no gap or jump of 360 deg
    np.testing.assert_allclose(field.x - field.x[0], node_xy(sample().longitude.values.astype(float), 0.0)[0]
                               - node_xy(5.0, 0.0)[0], rtol=0, atol=1e-4)
    origin = (5.03 + shift, ORIGIN[1])
    u, v = velocity_at_reference(field, lon + shift, lat, t, origin)
    assert (u, v) == (pytest.approx(u0, rel=1e-6), pytest.approx(v0, rel=1e-6))
    lo_min, lo_max = field.metadata["region"][:2]
    assert -180.0 <= lo_min < 180.0 and lo_max - lo_min == pytest.approx(0.06, abs=1e-6)


def test_grid_stored_across_the_seam_is_made_contiguous_without_a_region():
    u0, v0, lon, lat, t = reference()
    ds = shifted_longitudes(sample(), -5.03, "360").roll(longitude=20, roll_coords=True)  # 359.97 .. 0.03
    field = field_from_xarray(ds, origin=(0.0, ORIGIN[1]))
    np.testing.assert_allclose(field.x - field.x[0], node_xy(sample().longitude.values.astype(float), 0.0)[0]
                               - node_xy(5.0, 0.0)[0], rtol=0, atol=1e-4)
    assert velocity_at_reference(field, lon - 5.03, lat, t, (0.0, ORIGIN[1]))[0] == pytest.approx(u0, rel=1e-6)


def test_region_outside_the_grid_names_the_grid():
    with pytest.raises(ValueError, match=r"hold no grid column; the grid has 41 longitude\(s\) from 5 to 5.06"):
        field_from_xarray(sample(), region=(10.0, 11.0, 43.0, 43.04))
    with pytest.raises(ValueError, match=r"hold 0 grid row\(s\), at least 2 .* 41 latitude\(s\) from 43 to 43.04"):
        field_from_xarray(sample(), region=(5.0, 5.06, 44.0, 45.0))


@pytest.mark.parametrize(("calendar", "origin", "origin_seconds"), [
    ("noleap", "2026-05-30", 2 * 86400.0),     # 31 May exists
    ("360_day", "2026-05-30", 86400.0),        # every month has 30 days: 30 May -> 1 June is one day
    ("360_day", "2026-02-30T12:00", 90.5 * 86400.0),  # half a day, then March, April, May
    ("standard", "2026-05-31T23:00", 3600.0),
])
def test_cftime_calendars_count_seconds_in_their_calendar(tmp_path, calendar, origin, origin_seconds):
    u_k, _, lon, lat, _ = reference(time_index=K)
    u_k1, *_ = reference(time_index=K + 1)
    ds = sample()
    ds = ds.assign_coords(time=("time", np.arange(6.0), {"standard_name": "time", "calendar": calendar,
                                                         "units": "hours since 2026-06-01 00:00:00"}))
    path = write(ds, tmp_path / f"{calendar}.nc")
    field = field_from_netcdf(path, origin=ORIGIN)
    np.testing.assert_array_equal(field.t, 3600.0 * np.arange(6))
    u = velocity_at_reference(field, lon, lat, 3600.0 * (K + 0.5))[0]  # halfway between slices K and K+1
    assert u == pytest.approx(0.5 * (u_k + u_k1), rel=1e-6)
    shifted = field_from_netcdf(path, time_origin=origin)
    np.testing.assert_allclose(shifted.t, origin_seconds + 3600.0 * np.arange(6), rtol=0, atol=1e-6)
    cut = field_from_netcdf(path, time_window=("2026-06-01T01:00", "2026-06-01T03:00"))
    np.testing.assert_array_equal(cut.t, [0.0, 3600.0, 7200.0])
    # opened undecoded, the numbers are converted with their units and calendar
    raw = xr.open_dataset(path, decode_times=False)
    np.testing.assert_allclose(field_from_xarray(raw, time_origin=origin).t, shifted.t, rtol=0, atol=1e-6)


def test_time_origin_that_the_calendar_lacks_names_the_calendar(tmp_path):
    ds = sample().assign_coords(time=("time", np.arange(6.0), {"calendar": "noleap",
                                                              "units": "hours since 2026-06-01"}))
    path = write(ds, tmp_path / "noleap.nc")
    with pytest.raises(ValueError, match=r"time_origin '2024-02-29' is not a date of the 'noleap' calendar"):
        field_from_netcdf(path, time_origin="2024-02-29")


def test_time_units_without_since_are_rejected():
    ds = sample().assign_coords(time=("time", np.arange(6.0), {"units": "hours"}))
    with pytest.raises(ValueError, match=r"time coordinate 'time' has units 'hours' without 'since <date>'"):
        field_from_xarray(ds)


PACKING = {"dtype": "int16", "scale_factor": 1e-4, "add_offset": 0.1, "_FillValue": -32767}


def test_packed_int16_variables_decode(tmp_path):
    u0, v0, lon, lat, t = reference()
    path = write(sample(), tmp_path / "packed.nc", encoding={"uo": PACKING, "vo": PACKING})
    netCDF4 = pytest.importorskip("netCDF4")
    with netCDF4.Dataset(path) as nc:
        nc.set_auto_maskandscale(False)
        assert nc["uo"].dtype == np.int16 and nc["uo"][K, 0, J, I] == round((u0 - 0.1) / 1e-4)
    packed = {name: round((value - 0.1) / 1e-4) * 1e-4 + 0.1 for name, value in (("u", u0), ("v", v0))}
    original = field_from_netcdf(SAMPLE)
    for ds in (xr.open_dataset(path), xr.open_dataset(path, mask_and_scale=False)):  # decoded here if not on open
        field = field_from_xarray(ds, origin=ORIGIN)
        u, v = velocity_at_reference(field, lon, lat, t)
        assert u == pytest.approx(packed["u"], abs=1e-9) and v == pytest.approx(packed["v"], abs=1e-9)
        assert abs(u - u0) <= 0.5e-4 + 1e-9
        np.testing.assert_array_equal(field.land, original.land)  # the fill value is land, as NaN was


def test_packed_valid_range_in_packed_units_masks(tmp_path):
    u0, *_ = reference()
    ds = sample()
    packed_u0 = round((u0 - 0.1) / 1e-4)
    limit = packed_u0 - 1 if u0 > 0.1 else packed_u0 + 1  # just excludes the reference node
    key = "valid_max" if u0 > 0.1 else "valid_min"
    ds["uo"].attrs.pop("valid_min"), ds["uo"].attrs.pop("valid_max")
    ds["uo"].attrs[key] = np.int16(limit)
    path = write(ds, tmp_path / "packed.nc", encoding={"uo": PACKING, "vo": PACKING})
    field = field_from_netcdf(path)
    assert field.land[J, I] and field.metadata["land_cells"] > field_from_netcdf(SAMPLE).metadata["land_cells"]


@pytest.mark.parametrize("bad", [7.0, -9999.0])
def test_out_of_range_and_undeclared_fill_values_are_land(tmp_path, bad):
    ds = sample()
    ds["uo"][:, 0, J, I] = bad  # valid_max is 5 m/s; -9999 is no declared fill
    field = field_from_netcdf(write(ds, tmp_path / "filled.nc"))
    assert field.land[J, I] and field.metadata["land_cells"] == field_from_netcdf(SAMPLE).metadata["land_cells"] + 1


def test_depth_below_the_deepest_level_is_rejected():
    ds = sample()
    assert field_from_xarray(ds, depth=14.0).metadata["depth"] == pytest.approx(9.573, abs=1e-5)
    with pytest.raises(ValueError, match=r"depth 500.0 m lies below the deepest level 9.573 m"):
        field_from_xarray(ds, depth=500.0)
    with pytest.raises(ValueError, match=r"depth must be a finite number >= 0 m below the surface, got "):
        field_from_xarray(ds, depth=-10.0)


@pytest.mark.parametrize(("options", "message"), [
    ({"region": 5}, r"region must be \(lon_min, lon_max, lat_min, lat_max\) in degrees, got 5"),
    ({"region": ["a", 1, 2, 3]}, r"region must be \(lon_min, lon_max, lat_min, lat_max\) in degrees"),
    ({"region": (5.0, 5.06, 43.0, 43.04, 0.0)}, r"region must be \(lon_min, lon_max, lat_min, lat_max\)"),
    ({"region": (5.0, 5.06, 43.0, float("nan"))}, r"region must be"),
    ({"origin": (5.0,)}, r"origin must be \(lon0, lat0\) in degrees, got \(5.0,\)"),
    ({"time_window": 5}, r"time_window must be \(start, end\), got 5"),
    ({"time_window": ("soon", "later")}, r"time_window \('soon', 'later'\) cannot cut the time axis"),
    ({"time_origin": 12}, r"time_origin must be a date-time .* got 12"),
    ({"velocity_units": 1.0}, r"velocity_units: velocity units must be a string such as 'm s-1', got 1.0"),
    ({"depth": True}, r"depth must be a finite number >= 0 m below the surface, got True"),
])
def test_bad_loader_options_are_value_errors_naming_the_option(options, message):
    with pytest.raises(ValueError, match=message):
        field_from_netcdf(SAMPLE, **options)


def test_plain_number_times_are_seconds():
    ds = sample().assign_coords(time=("time", 600.0 * np.arange(6)))
    assert list(field_from_xarray(ds, time_origin=-100.0).t) == list(100.0 + 600.0 * np.arange(6))
    with pytest.raises(ValueError, match="time_origin must be a number of seconds"):
        field_from_xarray(ds, time_origin="2026-06-01")


def test_time_window_outside_the_data_is_a_value_error():
    with pytest.raises(ValueError, match=r"time_window .* holds no time of the data, which runs from 2026-06-01"):
        field_from_netcdf(SAMPLE, time_window=("2027-01-01", "2027-01-02"))


# ---- the README and the loader's own documentation ------------------------------------------------------------

README = Path(__file__).resolve().parents[1] / "README.md"
SCENARIO_FILE = Path(__file__).resolve().parents[1] / "auv_current_env" / "scenarios" / "ocean-harbour.yml"


def readme_section(title="### Real ocean currents"):
    text = README.read_text(encoding="utf-8")
    start = text.index(title + "\n")
    following = re.search(r"^#{2,3} ", text[start + len(title):], flags=re.MULTILINE)
    return text[start: start + len(title) + (following.start() if following else len(text))]


def fenced(section, language):
    return re.findall(rf"^```{language}\n(.*?)^```$", section, flags=re.MULTILINE | re.DOTALL)


def test_readme_ocean_block_runs_as_written_from_any_folder(tmp_path, monkeypatch, capsys):
    (code,) = fenced(readme_section(), "python")
    monkeypatch.chdir(tmp_path)  # nothing relative to the repository
    namespace: dict = {}
    exec(compile(code, "README.md:Real ocean currents", "exec"), namespace)
    assert namespace["field"].metadata["depth"] == pytest.approx(9.573, abs=1e-5)
    env = namespace["env"]
    assert env.unwrapped.scenario.name == "ocean-harbour" and env.unwrapped.scenario.land is not None
    assert env.observation_space.contains(namespace["obs"])
    assert "9.57" in capsys.readouterr().out


def test_readme_shows_the_shipped_scenario_file_verbatim():
    (shown,) = fenced(readme_section(), "yaml")
    assert shown == SCENARIO_FILE.read_text(encoding="utf-8")
    assert "(lon_min, lon_max, lat_min, lat_max)" in readme_section()


def test_the_loaders_help_states_every_parameter():
    import inspect

    doc = inspect.getdoc(field_from_netcdf)
    keywords = [p for p in inspect.signature(field_from_xarray).parameters if p != "ds"]
    for name in ["path", *keywords]:
        assert re.search(rf"^{name}(, \w+)*:$|^\w+, {name}:$", doc, flags=re.MULTILINE), name
    assert "(lon_min, lon_max, lat_min, lat_max)" in doc and doc.count("see ") <= 1
