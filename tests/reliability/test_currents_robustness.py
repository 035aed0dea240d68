"""Current fields under bad input (``auv_current_env.currents``): every refusal names the parameter, the value and
what is allowed (the table in ``docs/reliability.md``).

Moved from ``tests/test_reliability.py`` (issue 8), which was organised by the issue, not by module.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import auv_current_env  # noqa: F401  (registers the env ids)
import auv_current_env.currents as cur

from .common import bad_input_tests

BAD_INPUT = [
    ("shear-speed-zero", lambda: cur.shear_current(0.0, 100.0), r"speed must be a finite number > 0 m/s.*got 0\.0"),
    ("vortex-speed-limit-negative", lambda: cur.VorticalSource(0, 0, 0, 10, speed_limit=-0.5),
     r"speed_limit must be a finite number > 0 m/s, got -0\.5"),
    ("uniform-current-inf", lambda: cur.UniformCurrent(math.inf, 0.0), r"u must be a finite number, got inf"),
    ("tidal-mean-misshaped", lambda: cur.TidalCurrent(mean=(0.1,)),
     r"mean must be two finite numbers \(u, v\) in m/s, got \(0\.1,\)"),
    ("gridded-u-nan", lambda: cur.GriddedField([0, 1], [0, 1], [[0, math.nan], [0, 0]], [[0, 0], [0, 0]]),
     r"u must be finite everywhere .* 1 non-finite value\(s\), the first at index \(0, 1\)"),
    ("gridded-u-misshaped", lambda: cur.GriddedField([0, 1], [0, 1], np.zeros((2, 3)), np.zeros((2, 2))),
     r"u must be shaped \(ny, nx\) = \(2, 2\) to match the coordinates, got \(2, 3\)"),
    # grid coordinates not strictly increasing
    ("gridded-x-decreasing", lambda: cur.GriddedField([0, 2, 1], [0, 1], np.zeros((2, 3)), np.zeros((2, 3))),
     r"x must be strictly increasing, but x\[2\]=1\.0 does not exceed x\[1\]=2\.0"),
    ("gridded-y-repeated", lambda: cur.GriddedField([0, 1], [0, 0], np.zeros((2, 2)), np.zeros((2, 2))),
     r"y must be strictly increasing, but y\[1\]=0\.0 does not exceed y\[0\]=0\.0"),
    ("gridded-t-decreasing", lambda: cur.GriddedField([0, 1], [0, 1], np.zeros((2, 2, 2)), np.zeros((2, 2, 2)),
                                                      t=[10.0, 0.0]),
     r"t must be strictly increasing, but t\[1\]=0\.0 does not exceed t\[0\]=10\.0"),
    ("gridded-x-one-point", lambda: cur.GriddedField([0], [0, 1], np.zeros((2, 1)), np.zeros((2, 1))),
     r"x must be a 1-D array of at least 2 coordinate\(s\), got shape \(1,\)"),
]


test_bad_input, test_bad_input_ids_are_unique_and_documented = bad_input_tests(BAD_INPUT)


def test_netcdf_file_that_is_not_netcdf(tmp_path):
    path = tmp_path / "garbage.nc"
    path.write_text("not a netcdf file")
    with pytest.raises(ValueError, match=r"cannot open '.*garbage\.nc' as NetCDF"):
        cur.GriddedField.from_netcdf(path)
