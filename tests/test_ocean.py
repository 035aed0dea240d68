"""Ocean-model currents from NetCDF / xarray: names, projection, depth, time, region and land."""

from pathlib import Path

import numpy as np
import pytest

xr = pytest.importorskip("xarray")

from auv_current_env.currents import GriddedField  # noqa: E402
from auv_current_env.ocean import (  # noqa: E402
    field_from_netcdf,
    field_from_xarray,
    haversine,
    lonlat_to_xy,
    projection_error_bound,
    xy_to_lonlat,
)

SAMPLE = Path(__file__).resolve().parents[1] / "auv_current_env" / "data" / "ocean_sample.nc"


def small_dataset(u_name="uo", v_name="vo", lon_name="longitude", lat_name="latitude", depth=True, attrs=None):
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
    return xr.Dataset({u_name: (dims, u, dict(attrs or {}).get("u", {})),
                       v_name: (dims, v, dict(attrs or {}).get("v", {}))}, coords=coords)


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
        field_from_xarray(ds, region=(-69.9, -70.0, 40.0, 40.1))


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
