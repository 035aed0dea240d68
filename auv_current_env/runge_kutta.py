"""One classical Runge-Kutta step on numpy arrays or floats (:func:`rk4`), the one numpy copy of the method's
arithmetic: the vehicle's substep (:func:`auv_current_env.vehicle.rk4_step`) and the solver's fixed-step
integrations (the sweep, the reference navigations, the segment times of :mod:`baselines.optimal`) take it.
The compiled kernels (:mod:`auv_current_env.compiled.control`, :mod:`baselines.optimal.kernels`) are its
scalar twins.

It also names the vehicle's integrators (:data:`INTEGRATORS`, the env option ``integrator``):

* ``"rk4"`` (the default): one classical RK4 step per ``physics_dt`` substep, the current and its gradient
  evaluated at each of the four stages;
* ``"rk3-path"``: Kutta's third-order method per substep, with the current evaluated only every
  :data:`PATH_SAMPLE_SUBSTEPS` substeps and, between those samples, extrapolated to second order along the
  vehicle's path (the gradient plus its change per metre along the last sampled displacement). Compiled engine,
  steady fields with a kernel and without land only (``docs/benchmarks.md``, "Training throughput": its error
  against a tight reference, and why the autopilot's 0.1 s period is kept either way).
"""

from __future__ import annotations

__all__ = ["INTEGRATORS", "PATH_SAMPLE_SUBSTEPS", "PATH_TOLERANCE_STEP", "PATH_TOLERANCE_EPISODE", "rk4"]

#: The vehicle's integrators (``EnvConfig.integrator``); the kernels read the index.
INTEGRATORS = ("rk4", "rk3-path")
#: ``"rk3-path"`` samples the current at every this many ``physics_dt`` substeps (and once ahead of the vehicle
#: at the start of every control step, for the first extrapolation).
PATH_SAMPLE_SUBSTEPS = 2
#: The documented accuracy of ``"rk3-path"`` against ``"rk4"`` (and of both against a tight reference), which
#: ``benchmarks/integration_accuracy.py`` measures and the tests hold: the position after one 10 s control step
#: [m], and over a whole closed-loop episode [m].
PATH_TOLERANCE_STEP = 1e-3
PATH_TOLERANCE_EPISODE = 0.1


def rk4(fun, t, y, h, f=None):
    """One step of length ``h`` of dy/dt = ``fun(t, y)`` from ``(t, y)``: ``y + h / 6 (k1 + 2 k2 + 2 k3 + k4)``
    with the stages at ``t``, ``t + h / 2`` (twice) and ``t + h``.

    ``y`` and ``fun``'s values are arrays of one shape, or floats; ``t`` and ``h`` floats or arrays that
    broadcast against them (a step per column). ``f`` is ``fun(t, y)`` when the caller has it already. The
    operations and their order are fixed (a stage point is ``y + (0.5 h) k``, the update
    ``y + (h / 6) (((k1 + 2 k2) + 2 k3) + k4)``), so a caller's bits do not depend on how it holds its state.
    """
    k1 = fun(t, y) if f is None else f
    k2 = fun(t + 0.5 * h, y + 0.5 * h * k1)
    k3 = fun(t + 0.5 * h, y + 0.5 * h * k2)
    k4 = fun(t + h, y + h * k3)
    return y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
