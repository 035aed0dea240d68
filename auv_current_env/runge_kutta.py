"""One classical Runge-Kutta step on numpy arrays or floats (:func:`rk4`), the one numpy copy of the method's
arithmetic: the vehicle's substep (:func:`auv_current_env.vehicle.rk4_step`) and the solver's fixed-step
integrations (the sweep, the reference navigations, the segment times of :mod:`baselines.optimal`) take it.
The compiled kernels (:mod:`auv_current_env.compiled.control`, :mod:`baselines.optimal.kernels`) are its
scalar twins."""

from __future__ import annotations

__all__ = ["rk4"]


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
