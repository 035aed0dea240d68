"""Ocean-model currents from NetCDF / xarray (Copernicus Marine, HYCOM and CF conventions).

:func:`~auv_current_env.currents.ocean.loader.field_from_xarray` (and
:func:`~auv_current_env.currents.ocean.loader.field_from_netcdf`, which opens a file lazily first) turns a dataset
of eastward / northward velocities on a longitude-latitude grid into a
:class:`~auv_current_env.currents.GriddedField` in local metres; ``GriddedField.from_netcdf`` and
``GriddedField.from_xarray`` call them. One module a concern:

* :mod:`~auv_current_env.currents.ocean.cf`: CF names of variables and coordinates, velocity units, packing
  and fill values;
* :mod:`~auv_current_env.currents.ocean.cut`: the longitude-latitude axes, depth, longitude range and time
  window cut before loading, and times as seconds;
* :mod:`~auv_current_env.currents.ocean.projection`: the local projection onto metres and its origin;
* :mod:`~auv_current_env.currents.ocean.loader`: the loaders, which use the three.

Conventions:

* **Variables**: the first pair found of ``uo``/``vo`` (Copernicus), ``water_u``/``water_v`` (HYCOM), ``u``/``v``,
  or any variables whose CF ``standard_name`` is ``eastward_sea_water_velocity`` /
  ``northward_sea_water_velocity`` (also the ``surface_`` and ``baroclinic_`` variants); override with
  ``u_var=`` / ``v_var=``.
* **Coordinates**: ``longitude``/``lon``, ``latitude``/``lat`` (or by CF ``standard_name`` / ``axis``),
  ``depth`` (or ``z``, ``lev``, ``deptht``) and ``time``. A 2-D ``nav_lon(y, x)`` / ``nav_lat(y, x)`` (NEMO) is
  read when the grid is rectilinear; a curvilinear grid is a ``ValueError``: regrid it first.
* **Longitude and latitude units** (CF 4.1, 4.2; :func:`~auv_current_env.currents.ocean.cf.degrees_sign`):
  ``degrees_east`` / ``degrees_north`` in any CF spelling (``degree_E``, ``degreesN``, ..., case ignored) are
  read as they are, as are axes without ``units``; ``degrees_west`` / ``degrees_south`` (and their spellings),
  which CF does not list but which say which way the values count, are negated. Any other unit (plain
  ``degrees``, which CF gives a rotated pole's axes, ``radians``, a swapped ``degrees_north`` on the longitude)
  is a ``ValueError`` naming the coordinate and the attribute. Latitudes outside [-90, 90], longitudes beyond
  +-360 and missing values in either are a ``ValueError``; an axis stored decreasing is reversed.
* **Projection**: local equirectangular about ``origin = (lon0, lat0)`` (default: the centre of the cut
  region)::

      x = R cos(lat0) (lon - lon0),    y = R (lat - lat0),    R = 6 371 008.8 m (mean Earth radius)

  The longitude difference is taken modulo 360 into [-180, 180), so ``lon`` and ``lon0`` may be in either
  convention. A regular lon-lat grid stays a regular x-y grid. An ``origin`` within 1 deg of a pole, farther
  from the data than the data's own width or height, or 180 deg or more of longitude from part of the data, is a
  ``ValueError``. East-west distances at latitude ``lat`` are off by the
  factor ``cos(lat) / cos(lat0)``; over a domain reaching ``dphi`` radians north or south of ``lat0`` the
  relative distance error is at most about ``|tan(lat0)| dphi + dphi^2`` (plus the 0.5 % of the spherical
  Earth itself), which :func:`~auv_current_env.currents.ocean.projection.projection_error_bound` returns and the
  field records in ``metadata``. At 43 deg N over +-10 km that is 0.15 %.
* **Velocity units**: the CF ``units`` of each velocity variable are converted to m/s
  (:func:`~auv_current_env.currents.ocean.cf.velocity_scale`: ``m s-1``, ``m/s``, ``m.s-1``, ``m s**-1``,
  ``meter second-1``, ``cm s-1``, ``cm/s``, ``mm/s``, ``km/h``, ``knots``/``kt``, ...); any other unit is a
  ``ValueError`` naming the variable. A variable without ``units`` is taken as m/s with a ``UserWarning``;
  ``velocity_units=`` states (or corrects) the unit of both. Speeds above
  :data:`~auv_current_env.currents.ocean.cf.MAX_CURRENT_SPEED` after conversion are a ``ValueError``
  (mislabelled units or a fill value).
* **Packing and missing data**: xarray decodes packed variables (integers with ``scale_factor`` /
  ``add_offset`` / ``_FillValue``, as Copernicus ships them) on opening; a dataset opened undecoded
  (``mask_and_scale=False``) is decoded here. Values outside ``valid_min`` / ``valid_max`` / ``valid_range``
  (in packed units when the attribute has the packed integer type, as CF asks, else in data units), equal to an
  undeclared fill (-9999, -999, -99999) or to the netCDF default fill are missing, i.e. land. A bound that is not
  a finite number, a ``valid_range`` that is not two, a minimum above the maximum, or ``valid_range`` and
  ``valid_min`` / ``valid_max`` that disagree (CF allows one or the other) is a ``ValueError`` naming the variable
  and the attribute (:func:`~auv_current_env.currents.ocean.cf.valid_bounds`).
* **Depth**: in metres below the surface. The depth axis's CF ``units`` are converted to metres when they are
  a length (``m``, ``meters``, ``km``, ``cm``, ``mm``, ``ft``, ...; absent: metres); any other unit (a pressure
  such as ``dbar``, a model ``level``) is a ``ValueError``
  (:func:`~auv_current_env.currents.ocean.cf.depth_scale`). A depth axis with CF ``positive: up`` (heights,
  negative below the surface; taken as such also when ``positive`` is absent and every level is <= 0) is turned
  into depths first; a level that is then above the surface (``positive`` contradicting the values) is a
  ``ValueError``. The level nearest to ``depth`` (``depth_method="nearest"``; deeper than half a level spacing below
  the deepest level is a ``ValueError``) or linear interpolation between levels (``"linear"``, within the
  levels); the shallowest level when ``depth`` is None.
* **Time**: seconds from ``time_origin`` (default: the first time kept), in the file's calendar: numpy
  datetimes, or cftime dates for the CF calendars ``noleap``/``365_day``, ``all_leap``/``366_day``,
  ``360_day``, ``julian`` (a 360_day month is 30 days, so 30 May to 1 June is one day). A ``time_window =
  (start, end)`` (dates or ISO strings, both ends included) cuts the series before loading and must hold at
  least one time of the data. Undecoded numbers need CF units ``'<unit> since <date>'``; a unit without
  ``since`` is a ``ValueError``; numbers without units are seconds.
* **Region**: ``region = (lon_min, lon_max, lat_min, lat_max)`` [deg] is cut before loading, so a large file
  stays cheap. The longitudes run eastward from ``lon_min`` to ``lon_max`` and may be given in -180..180 or
  0..360 whatever the file uses; ``lon_max < lon_min`` crosses the antimeridian (``(179, -179)``) or the 0/360
  seam (``(359.9, 0.1)`` = ``(-0.1, 0.1)``). The columns kept are reassembled into one increasing, contiguous
  axis (its first longitude in [-180, 180)); a file stored across the seam (350 .. 359, 0 .. 10) is made
  contiguous the same way when no region is given. ``origin`` may also be given in either convention.
* **Land**: cells that are NaN (how these products mark land) are land. They are set to zero velocity for the
  interpolant and recorded as a land mask (land if NaN in any time slice kept); see ``GriddedField.is_land``.
"""
