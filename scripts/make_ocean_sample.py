"""Write the synthetic ocean-model sample shipped with the package (auv_current_env/data/ocean_sample.nc).

    python scripts/make_ocean_sample.py [--out PATH]

The file imitates the layout of a Copernicus Marine physics product -- variables ``uo`` and ``vo`` (eastward
and northward sea-water velocity, m s-1, CF standard names) on dimensions (time, depth, latitude, longitude),
NaN over land -- but its values are made up: a divergence-free flow (an eddy, a coastal jet and a tidal
modulation with the M2 period) off a coast with a headland, 5.00-5.06 E, 43.00-43.04 N, hourly for 6 hours,
two depth levels. It is small (tens of kB, compressed) and fully deterministic.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

DEFAULT_OUT = Path(__file__).resolve().parents[1] / "auv_current_env" / "data" / "ocean_sample.nc"

LON = np.round(np.arange(5.0, 5.06 + 1e-9, 0.0015), 6)
LAT = np.round(np.arange(43.0, 43.04 + 1e-9, 0.001), 6)
DEPTH = np.array([0.494, 9.573], dtype=np.float32)   # the first levels of the Copernicus Mediterranean grid
M2 = 44714.16  # s


def coast_latitude(lon):
    """Latitude of the northern coast [deg]: a straight shore at 43.034 N with a headland near 5.03 E."""
    return 43.034 - 0.012 * np.exp(-((lon - 5.03) / 0.006) ** 2)


def stream_function(x, y, t):
    """Stream function [m^2/s] in local metres about (5.03 E, 43.02 N): eddy + coastal jet, tidally modulated."""
    eddy = 260.0 * np.exp(-((x + 1200.0) ** 2 + (y + 900.0) ** 2) / 900.0**2)
    jet = -0.35 * 600.0 * np.tanh((y - 700.0) / 600.0)
    tide = 1.0 + 0.35 * np.cos(2 * math.pi * t / M2)
    return eddy * tide + jet * (2.0 - tide)


def build_dataset():
    import xarray as xr

    k = 6_371_008.8 * math.pi / 180.0
    lon0, lat0 = 5.03, 43.02
    lon2, lat2 = np.meshgrid(LON, LAT)
    x = k * math.cos(math.radians(lat0)) * (lon2 - lon0)
    y = k * (lat2 - lat0)
    times = np.datetime64("2026-06-01T00:00:00") + np.arange(6) * np.timedelta64(1, "h")
    seconds = (times - times[0]) / np.timedelta64(1, "s")
    h = 1.0
    uo = np.empty((times.size, DEPTH.size, LAT.size, LON.size), dtype=np.float32)
    vo = np.empty_like(uo)
    land = lat2 >= coast_latitude(lon2)
    for i, t in enumerate(seconds):
        psi = stream_function
        u = -(psi(x, y + h, t) - psi(x, y - h, t)) / (2 * h)
        v = (psi(x + h, y, t) - psi(x - h, y, t)) / (2 * h)
        # The flow slows towards the coast (within ~150 m) so the shore is not a wall of fast water.
        distance = (coast_latitude(lon2) - lat2) * k
        taper = np.clip(distance / 150.0, 0.0, 1.0)
        for j, d in enumerate(DEPTH):
            decay = math.exp(-float(d) / 40.0)
            uo[i, j] = np.where(land, np.nan, u * taper * decay)
            vo[i, j] = np.where(land, np.nan, v * taper * decay)
    attrs = {"units": "m s-1", "valid_min": -5.0, "valid_max": 5.0}
    ds = xr.Dataset(
        {
            "uo": (("time", "depth", "latitude", "longitude"), uo,
                   {**attrs, "standard_name": "eastward_sea_water_velocity", "long_name": "Eastward velocity"}),
            "vo": (("time", "depth", "latitude", "longitude"), vo,
                   {**attrs, "standard_name": "northward_sea_water_velocity", "long_name": "Northward velocity"}),
        },
        coords={
            "time": ("time", times, {"standard_name": "time", "axis": "T"}),
            "depth": ("depth", DEPTH, {"standard_name": "depth", "units": "m", "positive": "down", "axis": "Z"}),
            "latitude": ("latitude", LAT.astype(np.float32), {"standard_name": "latitude", "units": "degrees_north",
                                                              "axis": "Y"}),
            "longitude": ("longitude", LON.astype(np.float32), {"standard_name": "longitude",
                                                                "units": "degrees_east", "axis": "X"}),
        },
        attrs={"title": "auv-current-env synthetic sample in the layout of a Copernicus Marine physics product",
               "source": "scripts/make_ocean_sample.py (synthetic values, not an ocean model)",
               "Conventions": "CF-1.8"},
    )
    return ds


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = parser.parse_args(argv)
    from auv_current_env.io import atomic_path

    ds = build_dataset()
    encoding = {name: {"zlib": True, "complevel": 5, "_FillValue": np.float32(np.nan)} for name in ("uo", "vo")}
    with atomic_path(args.out) as tmp:
        ds.to_netcdf(tmp, encoding=encoding, engine="netcdf4")
    print(f"wrote {args.out} ({args.out.stat().st_size / 1024:.0f} kB)")


if __name__ == "__main__":
    main()
