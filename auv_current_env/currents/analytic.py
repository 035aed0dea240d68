"""The analytic fields: uniform, linear (and the paper's shear (5.1)), the double gyre, the tidal current.

Their gradients are exact. Each has a compiled twin in the field kernels (:mod:`auv_current_env.compiled.fields`,
reached through :func:`~auv_current_env.currents.base.kernel_components`); the numpy methods here are the
reference and ``tests/test_kernels.py`` checks the kernels against them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from auv_current_env.checks import finite, pair, point, positive
from auv_current_env.currents.base import (
    KERNEL_DOUBLE_GYRE,
    KERNEL_LINEAR,
    KERNEL_TIDAL,
    KERNEL_UNIFORM,
    Field,
    KernelComponent,
    broadcast,
)

__all__ = ["UniformCurrent", "LinearCurrent", "shear_current", "DoubleGyre", "M2_PERIOD", "TidalCurrent"]


class UniformCurrent(Field):
    """A current with the same velocity ``(u, v)`` [m/s] everywhere and always.

    In a uniform current all gradients vanish, so the optimal heading ODE (2.21) gives a constant heading
    (5.4): the minimum-time path is the straight line.
    """

    def __init__(self, u: float = 0.0, v: float = 0.0):
        self.u = finite("u", u)
        self.v = finite("v", v)

    def velocity(self, x, y, t=0.0):
        x, _, _ = broadcast(x, y, t)
        return np.full(x.shape, self.u), np.full(x.shape, self.v)

    def gradient(self, x, y, t=0.0):
        x, _, _ = broadcast(x, y, t)
        z = np.zeros(x.shape)
        return z, z.copy(), z.copy(), z.copy()

    def _kernel_components(self):
        return [KernelComponent(KERNEL_UNIFORM, (self.u, self.v))]

    def __repr__(self) -> str:
        return f"UniformCurrent(u={self.u:g}, v={self.v:g})"


class LinearCurrent(Field):
    """A current varying linearly in space: ``V(r) = V0 + A (r - r0)``.

    ``A = [[du/dx, du/dy], [dv/dx, dv/dy]]`` [1/s] is constant, so the gradient is exact and uniform. The
    paper's shearing current (5.1), ``u_c = 0, v_c = -U0 x / h``, is ``LinearCurrent(A=[[0, 0], [-U0/h, 0]])``;
    see :func:`shear_current`.
    """

    def __init__(self, v0: Sequence[float] = (0.0, 0.0), A: Sequence[Sequence[float]] = ((0, 0), (0, 0)),
                 r0: Sequence[float] = (0.0, 0.0)):
        v0a = point("v0", v0, "(u, v) in m/s")
        Aa = np.asarray(A, dtype=float)
        if Aa.shape != (2, 2) or not np.all(np.isfinite(Aa)):
            raise ValueError(f"A must be a finite 2x2 matrix [[du/dx, du/dy], [dv/dx, dv/dy]] in 1/s, got {A!r}")
        r0a = point("r0", r0, "(x, y) in m")
        self.v0, self.A, self.r0 = v0a, Aa, r0a

    def velocity(self, x, y, t=0.0):
        x, y, _ = broadcast(x, y, t)
        dx, dy = x - self.r0[0], y - self.r0[1]
        u = self.v0[0] + self.A[0, 0] * dx + self.A[0, 1] * dy
        v = self.v0[1] + self.A[1, 0] * dx + self.A[1, 1] * dy
        return u, v

    def gradient(self, x, y, t=0.0):
        x, _, _ = broadcast(x, y, t)
        return tuple(np.full(x.shape, a) for a in (self.A[0, 0], self.A[0, 1], self.A[1, 0], self.A[1, 1]))

    def _kernel_components(self):
        A = self.A
        return [KernelComponent(KERNEL_LINEAR, (float(self.v0[0]), float(self.v0[1]), float(A[0, 0]), float(A[0, 1]),
                                                float(A[1, 0]), float(A[1, 1]), float(self.r0[0]), float(self.r0[1])))]

    def __repr__(self) -> str:
        return f"LinearCurrent(v0={self.v0.tolist()}, A={self.A.tolist()}, r0={self.r0.tolist()})"


def shear_current(speed: float = 1.544, h: float = 100.0) -> LinearCurrent:
    """The seed paper's shearing current (5.1): ``u_c = 0``, ``v_c = -speed * x / h``.

    ``speed`` is the vehicle's advance speed U0 [m/s] and ``h`` [m] the proportional constant (Table II:
    1.544 m/s, 100 m).
    """
    speed = positive("speed", speed, "m/s (the vehicle's advance speed U0)")
    h = finite("h", h)
    if h == 0.0:
        raise ValueError("h must be non-zero (the shear is -speed/h per metre), got 0")
    return LinearCurrent(A=((0.0, 0.0), (-speed / h, 0.0)))


class DoubleGyre(Field):
    """The double gyre of Shadden, Lekien & Marsden (2005, Physica D 212), in metres and seconds.

    On the domain ``[x0, x0 + 2L] x [y0, y0 + L]`` (``L = length`` [m]) with ``x' = (x - x0) / L``,
    ``y' = (y - y0) / L``, the stream function is ``psi = A sin(pi f(x', t)) sin(pi y')`` with
    ``f = a(t) x'^2 + (1 - 2 a(t)) x'`` and ``a(t) = epsilon sin(omega t)``, and ``u = -dpsi/dy``,
    ``v = dpsi/dx``::

        u = -U sin(pi f) cos(pi y'),    v = U cos(pi f) sin(pi y') df/dx',    U = pi A / L

    ``amplitude`` is ``U`` [m/s]: the peak speed of the steady (``epsilon = 0``) field, reached at the middle
    of the bottom and top walls and of the dividing line ``x' = 1``; the stream-function amplitude is
    ``A = U L / pi`` [m^2/s]. With ``amplitude > 0`` the left gyre turns clockwise and the right one
    anticlockwise. When perturbed, the dividing line oscillates about ``x' = 1`` with angular frequency
    ``omega`` [rad/s] and the speed can exceed ``U`` by up to a factor ``1 + 2 epsilon``. The field is
    divergence-free everywhere; the walls of the domain are streamlines, and outside it the same formula
    continues (periodically in y), so keep vehicles inside the domain.

    ``steady`` is True when ``epsilon == 0`` or ``omega == 0``.
    """

    def __init__(self, amplitude: float, length: float, epsilon: float = 0.0, omega: float = 0.0,
                 x0: float = 0.0, y0: float = 0.0):
        self.amplitude = finite("amplitude", amplitude)
        self.length = positive("length", length, "m")
        self.epsilon = finite("epsilon", epsilon)
        # |epsilon| < 1/2 keeps f monotonic on [0, 2], i.e. the two gyres keep their identity
        if abs(self.epsilon) >= 0.5:
            raise ValueError(f"epsilon must satisfy |epsilon| < 0.5 (so f(x') stays monotonic), got {epsilon!r}")
        self.omega = finite("omega", omega)
        self.x0 = finite("x0", x0)
        self.y0 = finite("y0", y0)
        self.steady = self.epsilon == 0.0 or self.omega == 0.0

    @property
    def stream_amplitude(self) -> float:
        """``A = U L / pi`` [m^2/s], the amplitude of the stream function."""
        return self.amplitude * self.length / math.pi

    def _warp(self, x, y, t):
        x, y, t = broadcast(x, y, t)
        xs = (x - self.x0) / self.length
        ys = (y - self.y0) / self.length
        a = self.epsilon * np.sin(self.omega * t)
        f = a * xs * xs + (1.0 - 2.0 * a) * xs
        df = 2.0 * a * xs + (1.0 - 2.0 * a)  # df/dx'
        return ys, a, f, df

    def stream_function(self, x, y, t=0.0) -> np.ndarray:
        """``psi`` [m^2/s] at ``(x, y)`` [m] and ``t`` [s]; ``u = -dpsi/dy``, ``v = dpsi/dx``."""
        ys, _, f, _ = self._warp(x, y, t)
        return self.stream_amplitude * np.sin(np.pi * f) * np.sin(np.pi * ys)

    def velocity(self, x, y, t=0.0):
        ys, _, f, df = self._warp(x, y, t)
        U = self.amplitude
        return -U * np.sin(np.pi * f) * np.cos(np.pi * ys), U * np.cos(np.pi * f) * np.sin(np.pi * ys) * df

    def gradient(self, x, y, t=0.0):
        ys, a, f, df = self._warp(x, y, t)
        sin_f, cos_f = np.sin(np.pi * f), np.cos(np.pi * f)
        sin_y, cos_y = np.sin(np.pi * ys), np.cos(np.pi * ys)
        U, k = self.amplitude, np.pi / self.length
        du_dx = -U * k * cos_f * df * cos_y
        du_dy = U * k * sin_f * sin_y
        # d2f/dx'2 = 2 a
        dv_dx = (U / self.length) * (-np.pi * sin_f * df * df + 2.0 * a * cos_f) * sin_y
        dv_dy = U * k * cos_f * cos_y * df
        return du_dx, du_dy, dv_dx, dv_dy

    def _kernel_components(self):
        return [KernelComponent(KERNEL_DOUBLE_GYRE, (self.amplitude, self.length, self.epsilon, self.omega, self.x0,
                                                     self.y0))]

    def __repr__(self) -> str:
        return (f"DoubleGyre(amplitude={self.amplitude:g}, length={self.length:g}, epsilon={self.epsilon:g}, "
                f"omega={self.omega:g}, x0={self.x0:g}, y0={self.y0:g})")


#: Period [s] of the principal lunar semidiurnal tide M2 rounded to 12.42 h, TidalCurrent's default.
#: (The astronomical value is 12.4206012 h = 44714.16 s; pass it explicitly for long simulations.)
M2_PERIOD = 44712.0


class TidalCurrent(Field):
    """A spatially uniform current oscillating in time: ``V(t) = mean + amplitude cos(2 pi t / period + phase)``.

    ``mean`` and ``amplitude`` are ``(u, v)`` pairs [m/s], so the tidal ellipse degenerates to a line unless a
    second constituent is added; ``period`` [s] defaults to the M2 tide (:data:`M2_PERIOD`) and ``phase``
    [rad]. All gradients vanish. ``steady`` is False unless ``amplitude`` is zero.
    """

    def __init__(self, mean: Sequence[float] = (0.0, 0.0), amplitude: Sequence[float] = (0.0, 0.0),
                 period: float = M2_PERIOD, phase: float = 0.0):
        self.mean = pair("mean", mean, "(u, v) in m/s")
        self.amplitude = pair("amplitude", amplitude, "(u, v) in m/s")
        self.period = positive("period", period, "s")
        self.phase = finite("phase", phase)
        self.steady = self.amplitude == (0.0, 0.0)

    def velocity(self, x, y, t=0.0):
        _, _, t = broadcast(x, y, t)
        tide = np.cos(2.0 * np.pi * t / self.period + self.phase)
        return self.mean[0] + self.amplitude[0] * tide, self.mean[1] + self.amplitude[1] * tide

    def gradient(self, x, y, t=0.0):
        x, _, _ = broadcast(x, y, t)
        z = np.zeros(x.shape)
        return z, z.copy(), z.copy(), z.copy()

    def _kernel_components(self):
        return [KernelComponent(KERNEL_TIDAL, (*self.mean, *self.amplitude, self.period, self.phase))]

    def __repr__(self) -> str:
        return (f"TidalCurrent(mean={self.mean}, amplitude={self.amplitude}, period={self.period:g}, "
                f"phase={self.phase:g})")
