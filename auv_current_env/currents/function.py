"""A current field from a user's own vectorised callables.

It has no compiled kernel (:func:`auv_current_env.currents.base.kernel_components` is None), so it runs on the
numpy path.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from auv_current_env.checks import flag, positive
from auv_current_env.currents.base import Field, broadcast

__all__ = ["FunctionField"]


class FunctionField(Field):
    """A field from a user's own vectorised callables.

    ``velocity_fn(x, y, t) -> (u, v)`` [m/s] receives numpy arrays of one broadcast shape (x, y in m, t in s)
    and must return two arrays broadcastable to it. ``gradient_fn(x, y, t) -> (du/dx, du/dy, dv/dx, dv/dy)``
    [1/s] is optional; without it the gradient is the central difference of ``velocity_fn`` with step
    ``fd_step`` [m] (error ``fd_step^2 / 6`` times the third derivative, plus rounding of order
    ``1e-16 |V| / fd_step``), computed in a single call of ``velocity_fn`` on stacked points. ``steady`` tells
    the solver whether the callables ignore ``t``.
    """

    def __init__(self, velocity_fn: Callable, gradient_fn: Callable | None = None, steady: bool = True,
                 fd_step: float = 1e-3):
        if not callable(velocity_fn):
            raise ValueError(f"velocity_fn must be callable as velocity_fn(x, y, t) -> (u, v), got {velocity_fn!r}")
        if gradient_fn is not None and not callable(gradient_fn):
            raise ValueError("gradient_fn must be None or callable as gradient_fn(x, y, t) -> "
                             f"(du/dx, du/dy, dv/dx, dv/dy), got {gradient_fn!r}")
        flag("steady", steady)
        self.velocity_fn = velocity_fn
        self.gradient_fn = gradient_fn
        self.steady = bool(steady)
        self.fd_step = positive("fd_step", fd_step, "m")

    @staticmethod
    def _conform(name: str, result, count: int, shape: tuple[int, ...]) -> tuple[np.ndarray, ...]:
        """The callable's result as ``count`` float arrays of the query ``shape``, or a ValueError saying why not."""
        try:
            parts = tuple(result)
        except TypeError:
            raise ValueError(f"{name} must return a tuple of {count} arrays, got {type(result).__name__}") from None
        if len(parts) != count:
            raise ValueError(f"{name} must return a tuple of {count} arrays, got {len(parts)} items")
        out = []
        for part in parts:
            arr = np.asarray(part, dtype=float)
            try:
                out.append(np.array(np.broadcast_to(arr, shape)))
            except ValueError:
                raise ValueError(f"{name} returned an array of shape {arr.shape}, not broadcastable to the "
                                 f"query shape {shape}") from None
        return tuple(out)

    def velocity(self, x, y, t=0.0):
        x, y, t = broadcast(x, y, t)
        return self._conform("velocity_fn", self.velocity_fn(x, y, t), 2, x.shape)

    def gradient(self, x, y, t=0.0):
        x, y, t = broadcast(x, y, t)
        if self.gradient_fn is not None:
            return self._conform("gradient_fn", self.gradient_fn(x, y, t), 4, x.shape)
        h = self.fd_step
        xs = np.stack([x + h, x - h, x, x])
        ys = np.stack([y, y, y + h, y - h])
        u, v = self.velocity(xs, ys, np.stack([t] * 4))
        return ((u[0] - u[1]) / (2 * h), (u[2] - u[3]) / (2 * h),
                (v[0] - v[1]) / (2 * h), (v[2] - v[3]) / (2 * h))

    def __repr__(self) -> str:
        fn = getattr(self.velocity_fn, "__name__", repr(self.velocity_fn))
        grad = "finite differences" if self.gradient_fn is None else "analytic gradient"
        return f"FunctionField({fn}, {grad}, steady={self.steady})"
