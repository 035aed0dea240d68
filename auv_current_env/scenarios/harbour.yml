# Harbour approach on the shipped ocean-model sample (NaN land): the straight line from start to goal crosses
# the headland, so pure pursuit and line tracking run aground, and the minimum-time route hugs the headland.
name: harbour
description: Ocean-model sample at 10 m depth, west to east along the coast; the straight line crosses the headland
field:
  type: netcdf
  path: ../data/ocean_sample.nc      # relative to this file
  depth: 10.0                        # m below the surface (nearest level: 9.573 m)
  region: [5.0, 5.06, 43.0, 43.04]   # lon_min, lon_max, lat_min, lat_max [deg]
  origin: [5.03, 43.02]              # lon0, lat0 [deg] of x = y = 0
  outside: hold
start: [-2000, 700]                  # x, y [m]: east and north of the origin
goal: [2000, 700]
bounds: [-2400, 2400, -2200, 2200]   # x_min, x_max, y_min, y_max [m]
time_limit: 6000                     # s
