"""Ocean current fields in the horizontal plane.

Every field answers two questions at any points ``(x, y)`` [m] and time ``t`` [s], on numpy arrays of any
matching (broadcastable) shape:

* ``velocity(x, y, t) -> (u, v)``: the current's inertial components [m/s];
* ``gradient(x, y, t) -> (du/dx, du/dy, dv/dx, dv/dy)`` [1/s].

The gradient is exact for analytic fields, and for gridded fields it is the derivative of the very interpolant
that gives the velocity, so the vehicle simulator and the minimum-time solver (which integrates the optimal
heading ODE (2.21) of the seed paper, a function of these gradients) see one consistent field.

Fields add: ``UniformCurrent(0.2, 0) + VorticalSource(...)`` is a field whose velocity and gradient are the
sums of its parts.

Fields provided, one module a concern:

* :mod:`~auv_current_env.currents.base`: the :class:`CurrentField` protocol, :class:`Field` (addition),
  :class:`SumField`, and :func:`kernel_components`, the description the compiled kernels read;
* :mod:`~auv_current_env.currents.analytic`: :class:`UniformCurrent`, :class:`LinearCurrent` and
  :func:`shear_current` (the paper's shearing current (5.1)), :class:`DoubleGyre` (time-periodic when
  perturbed) and :class:`TidalCurrent`;
* :mod:`~auv_current_env.currents.vortices`: :class:`VorticalSource`, the paper's point source/sink plus vortex
  (5.3) with a smooth speed-limiting core, :data:`PAPER_TABLE_IV` holding the two sources of Table IV,
  :class:`VorticalSum` (a sum of cored sources evaluated in one batch, the random eddies), and
  :class:`RankineVortex`;
* :mod:`~auv_current_env.currents.function`: :class:`FunctionField`, wrapping a user's own callables;
* :mod:`~auv_current_env.currents.gridded`: :class:`GriddedField`, a bicubic-spline interpolant of gridded data;
* :mod:`~auv_current_env.currents.ocean`: ocean-model products (NetCDF / xarray) as a :class:`GriddedField`
  (``GriddedField.from_netcdf``), a package by concern (CF conventions, cuts, projection, the loader).

The numpy methods are the reference; every field with a compiled kernel is checked against them in
``tests/test_kernels.py``.
"""

from auv_current_env.currents.analytic import (
    M2_PERIOD,
    DoubleGyre,
    LinearCurrent,
    TidalCurrent,
    UniformCurrent,
    shear_current,
)
from auv_current_env.currents.base import (
    KERNEL_DOUBLE_GYRE,
    KERNEL_GRIDDED,
    KERNEL_LINEAR,
    KERNEL_RANKINE,
    KERNEL_TIDAL,
    KERNEL_UNIFORM,
    KERNEL_VORTICAL,
    ArrayLike,
    CurrentField,
    Field,
    KernelComponent,
    SumField,
    broadcast,
    is_current_field,
    kernel_components,
)
from auv_current_env.currents.function import FunctionField
from auv_current_env.currents.gridded import OUTSIDE_MODES, GriddedField
from auv_current_env.currents.vortices import (
    DPHI_SERIES,
    PAPER_TABLE_IV,
    PHI_SERIES,
    SERIES_BELOW,
    PaperVorticalSource,
    RankineVortex,
    VorticalSource,
    VorticalSum,
)

__all__ = [
    "CurrentField",
    "Field",
    "SumField",
    "UniformCurrent",
    "LinearCurrent",
    "shear_current",
    "VorticalSource",
    "VorticalSum",
    "PaperVorticalSource",
    "PAPER_TABLE_IV",
    "RankineVortex",
    "DoubleGyre",
    "TidalCurrent",
    "M2_PERIOD",
    "FunctionField",
    "GriddedField",
    "KernelComponent",
    "kernel_components",
    # the kernel codes, broadcasting, the grid's outside
    # modes and the core-profile series
    "KERNEL_UNIFORM",
    "KERNEL_LINEAR",
    "KERNEL_VORTICAL",
    "KERNEL_RANKINE",
    "KERNEL_DOUBLE_GYRE",
    "KERNEL_TIDAL",
    "KERNEL_GRIDDED",
    "ArrayLike",
    "broadcast",
    "is_current_field",
    "OUTSIDE_MODES",
    "PHI_SERIES",
    "DPHI_SERIES",
    "SERIES_BELOW",
]
