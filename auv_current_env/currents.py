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

Fields provided:

* :class:`UniformCurrent`, :class:`LinearCurrent` and :func:`shear_current` (the paper's shearing current (5.1));
* :class:`VorticalSource`, the paper's point source/sink plus vortex (5.3) with a smooth speed-limiting core,
  and :data:`PAPER_TABLE_IV` holding the two sources of Table IV;
* :class:`RankineVortex`, :class:`DoubleGyre` (time-periodic when perturbed) and :class:`TidalCurrent`;
* :class:`FunctionField`, wrapping a user's own callables;
* :class:`GriddedField`, a bicubic-spline interpolant of gridded data (e.g. an ocean model product).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from types import MappingProxyType
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.special import lambertw

ArrayLike = np.ndarray | float

__all__ = [
    "CurrentField",
    "Field",
    "SumField",
    "UniformCurrent",
    "LinearCurrent",
    "shear_current",
    "VorticalSource",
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
]


@runtime_checkable
class CurrentField(Protocol):
    """What the simulator and the solver need of a current field."""

    def velocity(self, x: ArrayLike, y: ArrayLike, t: ArrayLike = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Current components ``(u, v)`` [m/s] at ``(x, y)`` [m] and time ``t`` [s]."""
        ...

    def gradient(
        self, x: ArrayLike, y: ArrayLike, t: ArrayLike = 0.0
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(du/dx, du/dy, dv/dx, dv/dy)`` [1/s] at ``(x, y)`` [m] and time ``t`` [s]."""
        ...


def _broadcast(x: ArrayLike, y: ArrayLike, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    x, y, t = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float),
                                  np.asarray(t, dtype=float))
    return x, y, t


def _finite(name: str, value: float) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite real number, got {value!r}") from None
    if not np.isfinite(number):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return number


def _positive(name: str, value: float, unit: str) -> float:
    number = _finite(name, value)
    if number <= 0.0:
        raise ValueError(f"{name} must be a finite number > 0 {unit}, got {value!r}")
    return number


def _pair(name: str, value: Sequence[float], meaning: str) -> tuple[float, float]:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be two finite numbers {meaning}, got {value!r}") from None
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be two finite numbers {meaning}, got {value!r}")
    return float(arr[0]), float(arr[1])


class KernelComponent(NamedTuple):
    """A compact numeric description of one field term, for the compiled kernels (:mod:`auv_current_env._kernels`).

    ``kind`` is one of the ``KERNEL_*`` codes below, ``params`` the term's numbers in the order its kernel reads
    them, ``arrays`` any data arrays (the gridded field's axes and nodal spline coefficients). The numpy
    methods stay the reference: a test checks every kernel against them.
    """

    kind: int
    params: tuple[float, ...]
    arrays: tuple[np.ndarray, ...] = ()


KERNEL_UNIFORM = 1       # (u, v)
KERNEL_LINEAR = 2        # (v0_u, v0_v, A00, A01, A10, A11, r0_x, r0_y)
KERNEL_VORTICAL = 3      # (x0, y0, m, K, core_radius), cored only
KERNEL_RANKINE = 4       # (x0, y0, circulation, core_radius)
KERNEL_DOUBLE_GYRE = 5   # (amplitude, length, epsilon, omega, x0, y0)
KERNEL_TIDAL = 6         # (mean_u, mean_v, amplitude_u, amplitude_v, period, phase)
KERNEL_GRIDDED = 7       # (outside, steady, x_uniform, x_cells_per_unit, y_..., t_...); arrays (x, y, t, nodal)


def kernel_components(field: CurrentField) -> list[KernelComponent] | None:
    """The kernel description of ``field`` (a flat list of terms), or None when it has no compiled kernel.

    Fields without one (:class:`FunctionField`, a user's own protocol object, the singular
    :class:`VorticalSource`, a :class:`GriddedField` with ``outside="raise"``, or a sum holding any of these)
    run on the numpy path, which stays correct for every field.
    """
    describe = getattr(field, "_kernel_components", None)
    if describe is None:
        return None
    return describe()


class Field:
    """Base class of the built-in fields: addition, steadiness flag and a readable repr.

    Subclasses implement ``velocity`` and ``gradient``. ``steady`` is True when the field does not depend on
    time; the solver and the renderer use it to skip work.
    """

    steady: bool = True

    def velocity(self, x, y, t=0.0):  # pragma: no cover - abstract
        raise NotImplementedError

    def gradient(self, x, y, t=0.0):  # pragma: no cover - abstract
        raise NotImplementedError

    def _kernel_components(self) -> list[KernelComponent] | None:
        """See :func:`kernel_components`; None: no compiled kernel, the numpy path serves this field."""
        return None

    def vorticity(self, x, y, t=0.0) -> np.ndarray:
        """Vertical vorticity ``dv/dx - du/dy`` [1/s]."""
        _, uy, vx, _ = self.gradient(x, y, t)
        return vx - uy

    def divergence(self, x, y, t=0.0) -> np.ndarray:
        """Horizontal divergence ``du/dx + dv/dy`` [1/s]."""
        ux, _, _, vy = self.gradient(x, y, t)
        return ux + vy

    def speed(self, x, y, t=0.0) -> np.ndarray:
        """Current speed [m/s]."""
        u, v = self.velocity(x, y, t)
        return np.hypot(u, v)

    def __add__(self, other: CurrentField) -> SumField:
        if not isinstance(other, CurrentField):
            return NotImplemented
        return SumField([self, other])

    def __radd__(self, other):
        # sum([...]) starts from 0
        if isinstance(other, (int, float)) and other == 0:
            return self
        # a protocol-conforming object that is not a Field has no __add__ of its own
        if isinstance(other, CurrentField):
            return SumField([other, self])
        return NotImplemented


class SumField(Field):
    """The superposition of several fields: velocities and gradients add."""

    def __init__(self, parts: Sequence[CurrentField]):
        flat: list[CurrentField] = []
        for part in parts:
            if not isinstance(part, CurrentField):
                raise TypeError(f"parts must be current fields (velocity and gradient methods), got {part!r}")
            flat.extend(part.parts if isinstance(part, SumField) else [part])
        if not flat:
            raise ValueError("parts must hold at least one field")
        self.parts: tuple[CurrentField, ...] = tuple(flat)
        self.steady = all(getattr(p, "steady", False) for p in self.parts)

    def velocity(self, x, y, t=0.0):
        u, v = self.parts[0].velocity(x, y, t)
        u, v = np.array(u, dtype=float), np.array(v, dtype=float)
        for part in self.parts[1:]:
            du, dv = part.velocity(x, y, t)
            u = u + du
            v = v + dv
        return u, v

    def gradient(self, x, y, t=0.0):
        g = [np.array(c, dtype=float) for c in self.parts[0].gradient(x, y, t)]
        for part in self.parts[1:]:
            g = [a + b for a, b in zip(g, part.gradient(x, y, t), strict=True)]
        return tuple(g)

    def _kernel_components(self):
        out: list[KernelComponent] = []
        for part in self.parts:
            components = kernel_components(part)
            if components is None:
                return None
            out.extend(components)
        return out

    def __repr__(self) -> str:
        return " + ".join(repr(p) for p in self.parts)


class UniformCurrent(Field):
    """A current with the same velocity ``(u, v)`` [m/s] everywhere and always.

    In a uniform current all gradients vanish, so the optimal heading ODE (2.21) gives a constant heading
    (5.4): the minimum-time path is the straight line.
    """

    def __init__(self, u: float = 0.0, v: float = 0.0):
        self.u = _finite("u", u)
        self.v = _finite("v", v)

    def velocity(self, x, y, t=0.0):
        x, _, _ = _broadcast(x, y, t)
        return np.full(x.shape, self.u), np.full(x.shape, self.v)

    def gradient(self, x, y, t=0.0):
        x, _, _ = _broadcast(x, y, t)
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
        v0a = np.asarray(v0, dtype=float)
        Aa = np.asarray(A, dtype=float)
        r0a = np.asarray(r0, dtype=float)
        if v0a.shape != (2,) or not np.all(np.isfinite(v0a)):
            raise ValueError(f"v0 must be two finite numbers (u, v) in m/s, got {v0!r}")
        if Aa.shape != (2, 2) or not np.all(np.isfinite(Aa)):
            raise ValueError(f"A must be a finite 2x2 matrix [[du/dx, du/dy], [dv/dx, dv/dy]] in 1/s, got {A!r}")
        if r0a.shape != (2,) or not np.all(np.isfinite(r0a)):
            raise ValueError(f"r0 must be two finite numbers (x, y) in m, got {r0!r}")
        self.v0, self.A, self.r0 = v0a, Aa, r0a

    def velocity(self, x, y, t=0.0):
        x, y, _ = _broadcast(x, y, t)
        dx, dy = x - self.r0[0], y - self.r0[1]
        u = self.v0[0] + self.A[0, 0] * dx + self.A[0, 1] * dy
        v = self.v0[1] + self.A[1, 0] * dx + self.A[1, 1] * dy
        return u, v

    def gradient(self, x, y, t=0.0):
        x, _, _ = _broadcast(x, y, t)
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
    speed = _positive("speed", speed, "m/s (the vehicle's advance speed U0)")
    h = _finite("h", h)
    if h == 0.0:
        raise ValueError("h must be non-zero (the shear is -speed/h per metre), got 0")
    return LinearCurrent(A=((0.0, 0.0), (-speed / h, 0.0)))


# --------------------------------------------------------------------------------------------------------------
# Vortical source (5.3) with a Lamb-Oseen-type core
# --------------------------------------------------------------------------------------------------------------

# In units of S / rc (S = sqrt(m^2 + K^2)), the regularised speed at s = r / rc is g(s) = (1 - exp(-s^2)) / s.
# dg/ds = 0  <=>  exp(s^2) = 1 + 2 s^2, whose non-zero root is s^2 = -1/2 - W_{-1}(-exp(-1/2) / 2)
# (W_{-1}: lower branch of the Lambert W function; the principal branch gives the trivial root s = 0).
_CORE_PEAK_S2 = float(-0.5 - lambertw(-0.5 * math.exp(-0.5), -1).real)
_CORE_PEAK_S = math.sqrt(_CORE_PEAK_S2)  # 1.1209064227785...
_CORE_PEAK_G = -math.expm1(-_CORE_PEAK_S2) / _CORE_PEAK_S  # 0.6381726863389...

# Below this value of a = r^2 / rc^2 the closed forms lose digits to cancellation (phi' loses ~2 eps / a
# relative), so Taylor series take over; at a = 1e-2 seven terms leave a truncation error below 1e-18.
_SERIES_BELOW = 1e-2
# phi(a) = (1 - exp(-a)) / a = sum_n (-a)^n / (n + 1)!
_PHI_SERIES = (1.0, -1 / 2, 1 / 6, -1 / 24, 1 / 120, -1 / 720, 1 / 5040)
# phi'(a) = sum_{n>=1} (-1)^n n a^(n-1) / (n + 1)!
_DPHI_SERIES = (-1 / 2, 1 / 3, -1 / 8, 1 / 30, -1 / 144, 1 / 840, -1 / 5760)


def _horner(coefficients: Sequence[float], a: np.ndarray) -> np.ndarray:
    out = np.full_like(a, coefficients[-1])
    for c in coefficients[-2::-1]:
        out = out * a + c
    return out


def _core_profile(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``phi(a) = (1 - exp(-a)) / a`` and ``phi'(a)`` for ``a >= 0``, accurate to a few ulp, finite at 0."""
    small = a < _SERIES_BELOW
    a_series = np.where(small, a, 0.0)
    a_closed = np.where(small, 1.0, a)  # keeps the untaken branch away from 0/0
    exp_m1 = np.expm1(-a_closed)
    phi = np.where(small, _horner(_PHI_SERIES, a_series), -exp_m1 / a_closed)
    dphi = np.where(small, _horner(_DPHI_SERIES, a_series),
                    (exp_m1 + a_closed * np.exp(-a_closed)) / (a_closed * a_closed))
    return phi, dphi


class PaperVorticalSource(NamedTuple):
    """One row of the seed paper's Table IV: strengths [m^2/s] and the induced-speed limit [m/s]."""

    m: float
    K: float
    speed_limit: float


#: The two vortical sources of the seed paper's Table IV, keyed by the paper's numbering (1, 2). Their
#: positions change from case to case (Figs. 9-11) and are not part of the table.
PAPER_TABLE_IV: Mapping[int, PaperVorticalSource] = MappingProxyType({
    1: PaperVorticalSource(m=-20.0, K=-25.0, speed_limit=0.8004),
    2: PaperVorticalSource(m=-20.0, K=20.0, speed_limit=0.7071),
})


class VorticalSource(Field):
    """A point source (sink) of strength ``m`` superposed on a point vortex of strength ``K``, eq. (5.3).

    Far from the centre ``(x0, y0)`` [m] the field is the paper's (5.3)::

        u = (m dx - K dy) / r^2,    v = (m dy + K dx) / r^2,    dx = x - x0, dy = y - y0, r^2 = dx^2 + dy^2

    with ``m``, ``K`` in m^2/s: ``m < 0`` is a sink, ``K > 0`` turns anticlockwise. The volume flux out of a
    circle about the centre is ``2 pi m`` and the circulation around it ``2 pi K`` [m^2/s].

    The paper caps the induced speed at a prescribed limit (Table IV) "to prevent the infinity velocity".
    A hard cap would make the gradient, which drives the optimal heading ODE (2.21), jump; instead this class
    multiplies (5.3) by the Lamb-Oseen factor ``1 - exp(-r^2 / rc^2)``. The speed is then
    ``(S / rc) g(r / rc)`` with ``S = sqrt(m^2 + K^2)`` and ``g(s) = (1 - exp(-s^2)) / s``, smooth everywhere,
    zero at the centre and peaking at ``r = s* rc`` with ``s* = 1.12091`` where ``g(s*) = 0.638173``
    (``s*^2 = -1/2 - W_{-1}(-exp(-1/2) / 2)``, computed once at import with :func:`scipy.special.lambertw`).
    Given ``speed_limit`` the core radius is chosen so the peak speed equals it exactly:
    ``rc = S g(s*) / speed_limit``. In the core the divergence and vorticity are
    ``2m / rc^2 exp(-r^2 / rc^2)`` and ``2K / rc^2 exp(-r^2 / rc^2)``; the flux and circulation through a circle
    of radius R are ``2 pi m (1 - exp(-R^2 / rc^2))`` and ``2 pi K (1 - exp(-R^2 / rc^2))``. Beyond about
    ``3.5 rc`` the field agrees with (5.3) to better than 1e-5 relative. The Table IV limits are the speed of
    (5.3) at r = 40 m (``S / 40``), so both paper sources get ``rc = 40 g(s*) = 25.527 m``; note that the smooth
    core is 8.6% slower than the hard-capped field at r = 40 m itself.

    Parameters
    ----------
    x0, y0:
        Centre [m].
    m, K:
        Source and vortex strengths [m^2/s], any finite values.
    speed_limit:
        Peak induced speed [m/s], > 0; defines the core radius. Needs ``(m, K) != (0, 0)``.
    core_radius:
        Core radius ``rc`` [m], > 0, as an alternative to ``speed_limit`` (give at most one of the two).

    With neither, the pure singular field (5.3) is used: evaluating its velocity or gradient exactly at the
    centre raises ``ValueError`` (rather than returning NaN or inf that would silently poison an integrator),
    and points extremely close to it overflow to inf with numpy's usual warning. A source of zero strength is
    the zero field everywhere, centre included.
    """

    def __init__(self, x0: float, y0: float, m: float, K: float, speed_limit: float | None = None,
                 core_radius: float | None = None):
        self.x0 = _finite("x0", x0)
        self.y0 = _finite("y0", y0)
        self.m = _finite("m", m)
        self.K = _finite("K", K)
        if speed_limit is not None and core_radius is not None:
            raise ValueError(f"give speed_limit or core_radius, not both (got speed_limit={speed_limit!r}, "
                             f"core_radius={core_radius!r})")
        self._core_radius: float | None = None
        if speed_limit is not None:
            limit = _positive("speed_limit", speed_limit, "m/s")
            if self.strength == 0.0:
                raise ValueError(f"speed_limit={speed_limit!r} needs a non-zero strength (m, K) to define a "
                                 "core radius, got m=0 and K=0")
            self._core_radius = self.strength * _CORE_PEAK_G / limit
        elif core_radius is not None:
            self._core_radius = _positive("core_radius", core_radius, "m")

    @classmethod
    def paper_table_iv(cls, index: int, x0: float, y0: float) -> VorticalSource:
        """Vortical source No. ``index`` (1 or 2) of the seed paper's Table IV, centred at ``(x0, y0)`` [m]."""
        if index not in PAPER_TABLE_IV:
            raise ValueError(f"index must be one of {sorted(PAPER_TABLE_IV)} (Table IV numbering), got {index!r}")
        row = PAPER_TABLE_IV[index]
        return cls(x0, y0, m=row.m, K=row.K, speed_limit=row.speed_limit)

    @property
    def strength(self) -> float:
        """``S = sqrt(m^2 + K^2)`` [m^2/s]: the singular field's speed is ``S / r``."""
        return math.hypot(self.m, self.K)

    @property
    def core_radius(self) -> float | None:
        """Core radius ``rc`` [m] of the Lamb-Oseen factor, or None for the singular field."""
        return self._core_radius

    @property
    def peak_speed(self) -> float:
        """Largest induced speed [m/s] (``S g(s*) / rc``); inf for the singular field of non-zero strength."""
        if self.strength == 0.0:
            return 0.0
        if self._core_radius is None:
            return math.inf
        return self.strength * _CORE_PEAK_G / self._core_radius

    @property
    def peak_radius(self) -> float | None:
        """Distance [m] from the centre at which the speed peaks (``s* rc``), or None for the singular field."""
        return None if self._core_radius is None else _CORE_PEAK_S * self._core_radius

    def _radial_factor(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``h(q)`` with ``(u, v) = (m dx - K dy, m dy + K dx) h(r^2)`` and its derivative ``dh/dq``."""
        if self.strength == 0.0:
            return np.zeros_like(q), np.zeros_like(q)
        rc = self._core_radius
        if rc is None:
            if np.any(q == 0.0):
                raise ValueError(
                    f"the singular VorticalSource (no speed_limit or core_radius) is undefined at its centre "
                    f"({self.x0:g}, {self.y0:g}); {int(np.count_nonzero(q == 0.0))} query point(s) coincide "
                    "with it. Give speed_limit or core_radius for a finite core.")
            inverse = 1.0 / q
            return inverse, -inverse * inverse
        phi, dphi = _core_profile(q / (rc * rc))
        return phi / (rc * rc), dphi / (rc * rc) ** 2

    def velocity(self, x, y, t=0.0):
        x, y, _ = _broadcast(x, y, t)
        dx, dy = x - self.x0, y - self.y0
        h, _ = self._radial_factor(dx * dx + dy * dy)
        return (self.m * dx - self.K * dy) * h, (self.m * dy + self.K * dx) * h

    def gradient(self, x, y, t=0.0):
        x, y, _ = _broadcast(x, y, t)
        dx, dy = x - self.x0, y - self.y0
        h, dh = self._radial_factor(dx * dx + dy * dy)
        # d(h(r^2))/dx = 2 dx h'(r^2), likewise in y
        u_num = (self.m * dx - self.K * dy) * 2.0 * dh
        v_num = (self.m * dy + self.K * dx) * 2.0 * dh
        return (self.m * h + u_num * dx, -self.K * h + u_num * dy,
                self.K * h + v_num * dx, self.m * h + v_num * dy)

    def _kernel_components(self):
        if self.strength == 0.0:
            return []  # the zero field
        if self._core_radius is None:
            return None  # the singular field raises at its centre: numpy path
        return [KernelComponent(KERNEL_VORTICAL, (self.x0, self.y0, self.m, self.K, self._core_radius))]

    def __repr__(self) -> str:
        core = "singular" if self._core_radius is None else f"core_radius={self._core_radius:g}"
        return f"VorticalSource(x0={self.x0:g}, y0={self.y0:g}, m={self.m:g}, K={self.K:g}, {core})"


class RankineVortex(Field):
    """A Rankine vortex: solid-body rotation inside ``core_radius`` R [m], a potential vortex outside.

    With circulation ``Γ = circulation`` [m^2/s] (> 0 anticlockwise) centred at ``(x0, y0)`` [m], the
    azimuthal speed is ``Γ r / (2 pi R^2)`` for ``r <= R`` and ``Γ / (2 pi r)`` beyond, peaking at
    ``|Γ| / (2 pi R)`` on the rim. The vorticity is ``Γ / (pi R^2)`` in the core and 0 outside, and the
    divergence is 0 everywhere. The velocity is continuous; the gradient jumps at ``r = R`` (the rim itself
    takes the core's value), so prefer :class:`VorticalSource` with ``m = 0`` where a smooth field matters.
    """

    def __init__(self, x0: float, y0: float, circulation: float, core_radius: float):
        self.x0 = _finite("x0", x0)
        self.y0 = _finite("y0", y0)
        self.circulation = _finite("circulation", circulation)
        self.core_radius = _positive("core_radius", core_radius, "m")

    @property
    def peak_speed(self) -> float:
        """Largest azimuthal speed [m/s], reached on the rim ``r = core_radius``."""
        return abs(self.circulation) / (2.0 * math.pi * self.core_radius)

    def _radial_factor(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``h(q)`` with ``(u, v) = (-dy, dx) h(r^2)`` and ``dh/dq``."""
        scale = self.circulation / (2.0 * math.pi)
        inside = q <= self.core_radius ** 2
        q_out = np.where(inside, 1.0, q)  # keeps the untaken branch away from 1/0 at the centre
        h = scale * np.where(inside, 1.0 / self.core_radius ** 2, 1.0 / q_out)
        dh = scale * np.where(inside, 0.0, -1.0 / (q_out * q_out))
        return h, dh

    def velocity(self, x, y, t=0.0):
        x, y, _ = _broadcast(x, y, t)
        dx, dy = x - self.x0, y - self.y0
        h, _ = self._radial_factor(dx * dx + dy * dy)
        return -dy * h, dx * h

    def gradient(self, x, y, t=0.0):
        x, y, _ = _broadcast(x, y, t)
        dx, dy = x - self.x0, y - self.y0
        h, dh = self._radial_factor(dx * dx + dy * dy)
        cross = 2.0 * dx * dy * dh
        return -cross, -h - 2.0 * dy * dy * dh, h + 2.0 * dx * dx * dh, cross

    def _kernel_components(self):
        return [KernelComponent(KERNEL_RANKINE, (self.x0, self.y0, self.circulation, self.core_radius))]

    def __repr__(self) -> str:
        return (f"RankineVortex(x0={self.x0:g}, y0={self.y0:g}, circulation={self.circulation:g}, "
                f"core_radius={self.core_radius:g})")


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
        self.amplitude = _finite("amplitude", amplitude)
        self.length = _positive("length", length, "m")
        self.epsilon = _finite("epsilon", epsilon)
        # |epsilon| < 1/2 keeps f monotonic on [0, 2], i.e. the two gyres keep their identity
        if abs(self.epsilon) >= 0.5:
            raise ValueError(f"epsilon must satisfy |epsilon| < 0.5 (so f(x') stays monotonic), got {epsilon!r}")
        self.omega = _finite("omega", omega)
        self.x0 = _finite("x0", x0)
        self.y0 = _finite("y0", y0)
        self.steady = self.epsilon == 0.0 or self.omega == 0.0

    @property
    def stream_amplitude(self) -> float:
        """``A = U L / pi`` [m^2/s], the amplitude of the stream function."""
        return self.amplitude * self.length / math.pi

    def _warp(self, x, y, t):
        x, y, t = _broadcast(x, y, t)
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
        self.mean = _pair("mean", mean, "(u, v) in m/s")
        self.amplitude = _pair("amplitude", amplitude, "(u, v) in m/s")
        self.period = _positive("period", period, "s")
        self.phase = _finite("phase", phase)
        self.steady = self.amplitude == (0.0, 0.0)

    def velocity(self, x, y, t=0.0):
        _, _, t = _broadcast(x, y, t)
        tide = np.cos(2.0 * np.pi * t / self.period + self.phase)
        return self.mean[0] + self.amplitude[0] * tide, self.mean[1] + self.amplitude[1] * tide

    def gradient(self, x, y, t=0.0):
        x, _, _ = _broadcast(x, y, t)
        z = np.zeros(x.shape)
        return z, z.copy(), z.copy(), z.copy()

    def _kernel_components(self):
        return [KernelComponent(KERNEL_TIDAL, (*self.mean, *self.amplitude, self.period, self.phase))]

    def __repr__(self) -> str:
        return (f"TidalCurrent(mean={self.mean}, amplitude={self.amplitude}, period={self.period:g}, "
                f"phase={self.phase:g})")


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
        if not isinstance(steady, (bool, np.bool_)):
            raise ValueError(f"steady must be True or False, got {steady!r}")
        self.velocity_fn = velocity_fn
        self.gradient_fn = gradient_fn
        self.steady = bool(steady)
        self.fd_step = _positive("fd_step", fd_step, "m")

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
        x, y, t = _broadcast(x, y, t)
        return self._conform("velocity_fn", self.velocity_fn(x, y, t), 2, x.shape)

    def gradient(self, x, y, t=0.0):
        x, y, t = _broadcast(x, y, t)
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


# --------------------------------------------------------------------------------------------------------------
# Gridded data
# --------------------------------------------------------------------------------------------------------------

_OUTSIDE_MODES = ("hold", "zero", "nan", "raise")


def _grid_axis(name: str, values, min_points: int) -> np.ndarray:
    try:
        axis = np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a 1-D array of numbers, got {values!r}") from None
    if axis.ndim != 1 or axis.size < min_points:
        raise ValueError(f"{name} must be a 1-D array of at least {min_points} coordinate(s), got shape {axis.shape}")
    if not np.all(np.isfinite(axis)):
        raise ValueError(f"{name} must hold finite coordinates, got a non-finite value at index "
                         f"{int(np.flatnonzero(~np.isfinite(axis))[0])}")
    steps = np.diff(axis)
    if np.any(steps <= 0):
        i = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise ValueError(f"{name} must be strictly increasing, but {name}[{i}]={float(axis[i])!r} does not exceed "
                         f"{name}[{i - 1}]={float(axis[i - 1])!r}")
    axis.setflags(write=False)
    return axis


def _grid_values(name: str, values, shape: tuple[int, ...], order: str) -> np.ndarray:
    try:
        arr = np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of numbers shaped {order} = {shape}") from None
    if arr.shape != shape:
        raise ValueError(f"{name} must be shaped {order} = {shape} to match the coordinates, got {arr.shape}")
    bad = ~np.isfinite(arr)
    if np.any(bad):
        # NaN is how ocean products mark land: give land as the land= mask with zero velocities there (the
        # NetCDF loaders of auv_current_env.ocean do this)
        first = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(f"{name} must be finite everywhere (mark land with land= and zero velocities), got "
                         f"{int(np.count_nonzero(bad))} non-finite value(s), the first at index {first}")
    arr.setflags(write=False)
    return arr


def _hermite_basis(s: np.ndarray, step: np.ndarray, derivative: bool) -> np.ndarray:
    """Cubic Hermite basis on one cell, or its derivative along the physical coordinate.

    Returns a ``(2, 2, N)`` array indexed ``[cell end, derivative order of the nodal datum, point]``, so that
    on the cell ``f(x) = sum_{e, d} basis[e, d] * (d^d f / dx^d)(x_e)``, where ``s = (x - x_0) / step`` is
    in [0, 1] and ``step`` [m] is the cell's width. (Points run along the last axis because numpy's
    element-wise work is fastest on long contiguous inner loops.)
    """
    s2 = s * s
    s3 = s2 * s
    basis = np.empty((2, 2) + s.shape)
    if not derivative:
        basis[0, 0] = 2 * s3 - 3 * s2 + 1
        basis[1, 0] = 3 * s2 - 2 * s3
        basis[0, 1] = (s3 - 2 * s2 + s) * step
        basis[1, 1] = (s3 - s2) * step
    else:
        basis[0, 0] = (6 * s2 - 6 * s) / step
        basis[1, 0] = -basis[0, 0]
        basis[0, 1] = 3 * s2 - 4 * s + 1
        basis[1, 1] = 3 * s2 - 2 * s
    return basis


class _CellLocator:
    """Which cell of a strictly increasing grid axis holds each (already clamped) coordinate, and where in it.

    Evenly spaced axes, the usual case, are located by arithmetic, several times faster than a binary search.
    """

    def __init__(self, coords: np.ndarray):
        self.coords = coords
        self.steps = np.diff(coords)
        self.last_cell = coords.size - 2
        span = coords[-1] - coords[0]
        even = np.linspace(coords[0], coords[-1], coords.size)
        # an estimate within 1e-6 of a cell can only pick a neighbour for points within rounding of a node,
        # where the neighbouring cubic pieces agree to O(1e-18) of the cell's variation
        self.uniform = bool(np.max(np.abs(coords - even)) <= 1e-6 * span / (coords.size - 1))
        self.cells_per_unit = (coords.size - 1) / span

    def locate(self, clamped: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cell index, local coordinate in [0, 1] and the cell's width for each coordinate."""
        if self.uniform:
            # fmin/fmax drop NaN, so NaN queries get a valid index (and a NaN result) without a cast warning
            estimate = np.fmax(np.fmin((clamped - self.coords[0]) * self.cells_per_unit, self.last_cell), 0.0)
            index = estimate.astype(np.intp)
        else:
            index = np.searchsorted(self.coords, clamped, side="right") - 1
            index = np.minimum(np.maximum(index, 0), self.last_cell)
        step = self.steps[index]
        return index, (clamped - self.coords[index]) / step, step


class GriddedField(Field):
    """A current interpolated from values on a regular (rectilinear) grid, e.g. an ocean model product.

    Parameters
    ----------
    x, y:
        Grid coordinates [m], 1-D, strictly increasing (not necessarily evenly spaced), shapes ``(nx,)`` and
        ``(ny,)``, at least 2 points each.
    u, v:
        Current components [m/s] at the nodes, in the index order of ocean products ``(time, lat, lon)``:
        shaped ``(ny, nx)`` (``u[j, i]`` at ``(x[i], y[j])``) for a steady field, or ``(nt, ny, nx)`` when
        ``t`` is given. Every value must be finite for now.
    t:
        Times [s] of the slices, 1-D and strictly increasing, shape ``(nt,)``; None for a steady field.
    outside:
        What the field is at points off the grid rectangle ``[x[0], x[-1]] x [y[0], y[-1]]``:

        * ``"hold"`` (default): the value at the nearest point of the grid's edge, i.e. the coordinates are
          clamped to the rectangle; the gradient along each clamped direction is then zero and along the
          other the edge's own derivative;
        * ``"zero"``: no current outside (velocity and gradient 0, discontinuous at the edge);
        * ``"nan"``: velocity and gradient NaN outside;
        * ``"raise"``: a ``ValueError`` if any query point lies outside.

        Before ``t[0]`` and after ``t[-1]`` the end slices hold, whatever ``outside`` says.
    land:
        Optional boolean mask ``(ny, nx)``, True at land nodes (ocean products mark them NaN; see
        :mod:`auv_current_env.ocean`). The velocities there should be given as zero. :meth:`is_land` says
        whether points lie on land: a point is land when the node nearest to it is (so the coastline is
        resolved to half a grid cell). The environment ends an episode that enters land, and scenarios and
        the solver reject starts, goals and paths on land.

    Interpolation: in space each slice is the bicubic tensor-product interpolating spline with not-a-knot
    ends (the spline of :class:`scipy.interpolate.RectBivariateSpline` with ``kx = ky = 3, s = 0``), C2 in x
    and y and exact at the nodes, with error O(h^4) for the velocity and O(h^3) for its gradient on smooth
    data. (With 2 or 3 points along an axis it degenerates to the straight line or parabola through them.)
    The spline is stored as nodal values and derivatives ``f, f_x, f_y, f_xy`` and evaluated cell by cell in
    cubic Hermite form, so the gradient is the exact derivative of the interpolant that gives the velocity.
    In time the field is linear between slices (the gradient too); it is continuous in t but its time
    derivative jumps at the slice times.
    """

    def __init__(self, x, y, u, v, t=None, outside: str = "hold", land=None):
        self.x = _grid_axis("x", x, min_points=2)
        self.y = _grid_axis("y", y, min_points=2)
        self.metadata: dict = {}
        self.land = None
        if land is not None:
            mask = np.asarray(land)
            if mask.shape != (self.y.size, self.x.size) or mask.dtype != bool:
                raise ValueError(f"land must be a boolean mask shaped (ny, nx) = ({self.y.size}, {self.x.size}), "
                                 f"got dtype {mask.dtype} and shape {mask.shape}")
            if mask.all():
                raise ValueError("land marks every grid node: there is no water")
            self.land = mask.copy()
        self.t = None if t is None else _grid_axis("t", t, min_points=1)
        if not isinstance(outside, str) or outside not in _OUTSIDE_MODES:
            raise ValueError(f"outside must be one of {', '.join(map(repr, _OUTSIDE_MODES))}, got {outside!r}")
        self.outside = outside
        nx, ny = self.x.size, self.y.size
        if self.t is None:
            shape, order = (ny, nx), "(ny, nx)"
        else:
            shape, order = (self.t.size, ny, nx), "(nt, ny, nx)"
        self.u = _grid_values("u", u, shape, order)
        self.v = _grid_values("v", v, shape, order)
        self.steady = self.t is None or self.t.size == 1
        self._x_cells, self._y_cells = _CellLocator(self.x), _CellLocator(self.y)
        self._t_cells = None if self.steady else _CellLocator(self.t)
        # Nodal spline data f, f_x, f_y, f_xy. Along one axis the tensor spline restricted to a grid line is the
        # 1-D spline of that line's data, and its x-derivative along a y-line is the 1-D spline of the nodal
        # x-derivatives, hence these three fits.
        data = np.stack([self.u, self.v], axis=-1).reshape(-1, ny, nx, 2)  # (nt, ny, nx, component)
        fx = CubicSpline(self.x, data, axis=2)(self.x, 1)
        fy = CubicSpline(self.y, data, axis=1)(self.y, 1)
        fxy = CubicSpline(self.y, fx, axis=1)(self.y, 1)
        # Stored one row per node, the row ordered (x order, y order, component), so gathering a query's
        # corners reads whole cache lines.
        nodal = np.stack([np.stack([data, fy], axis=-2), np.stack([fx, fxy], axis=-2)], axis=-3)
        self._nodal = np.ascontiguousarray(nodal.reshape(-1, 8))
        # node-index offsets of a cell's corners from its lower-left node, indexed [x end, y end]
        self._corners = np.array([[0, nx], [1, nx + 1]])
        # ... and of the following time slice
        self._slice_offsets = np.array([0, nx * ny])

    def is_land(self, x, y) -> np.ndarray:
        """Boolean array: True where ``(x, y)`` [m] lies on land (nearest grid node is land). Points off the
        grid are water (the domain bounds are the scenario's business)."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        if self.land is None:
            return np.zeros(x.shape, dtype=bool)
        inside = (x >= self.x[0]) & (x <= self.x[-1]) & (y >= self.y[0]) & (y <= self.y[-1])
        ix = np.clip(np.searchsorted(self.x, x), 1, self.x.size - 1)
        ix = np.where(np.abs(x - self.x[ix - 1]) <= np.abs(self.x[ix] - x), ix - 1, ix)
        iy = np.clip(np.searchsorted(self.y, y), 1, self.y.size - 1)
        iy = np.where(np.abs(y - self.y[iy - 1]) <= np.abs(self.y[iy] - y), iy - 1, iy)
        return inside & self.land[iy, ix]

    @classmethod
    def from_netcdf(cls, path, **options) -> GriddedField:
        """Load the currents of an ocean-model NetCDF file (Copernicus Marine, HYCOM, any CF file), in local metres.

        Needs the ``ocean`` extra (xarray, netCDF4). The file is opened lazily: the region, time window and
        depth are cut before any velocity is read. Every keyword is optional.

        Parameters
        ----------
        path:
            The NetCDF file (str or path-like). A missing or unreadable file is a ``ValueError``.
        u_var, v_var:
            Names of the eastward and northward velocity variables, both or neither. Default: the first pair
            present of ``uo/vo`` (Copernicus), ``water_u/water_v`` (HYCOM), ``u/v``, ``ugos/vgos``,
            ``eastward_velocity/northward_velocity``, else the variables whose CF ``standard_name`` is
            ``eastward_sea_water_velocity`` / ``northward_sea_water_velocity`` (or a surface, baroclinic or
            geostrophic variant).
        velocity_units:
            Unit of both velocity variables, overriding their ``units`` attributes (for a file without or with a
            wrong attribute). Default None: each variable's own ``units``, converted to m/s. Accepted are the
            UDUNITS spellings of a length over a time (``m s-1``, ``m/s``, ``m.s-1``, ``m s**-1``,
            ``meter second-1``, ``cm s-1``, ``cm/s``, ``mm/s``, ``km/h``, ...) and knots (``knot``, ``knots``,
            ``kt``); any other unit is a ``ValueError`` naming the variable and the unit. A variable without
            ``units`` is taken as m/s, with a ``UserWarning``. Speeds above 20 m/s after conversion are a
            ``ValueError`` (wrong units or an undeclared fill value).
        depth:
            Depth [m] below the surface, >= 0. Default None: the shallowest level. A depth axis with CF
            ``positive: up`` (heights, negative below the surface) is honoured, so ``depth=10`` is 10 m down.
        depth_method:
            ``"nearest"`` (default): the level nearest to ``depth``; deeper than half a level spacing below the
            deepest level is a ``ValueError``. ``"linear"``: linear interpolation between the two levels around
            ``depth``, which must lie within the levels.
        region:
            ``(lon_min, lon_max, lat_min, lat_max)`` [deg east, deg north], in that order, cut before loading;
            both ends included. Default None: the whole grid. Longitudes run eastward from ``lon_min`` to
            ``lon_max`` in -180..180 or 0..360, whichever the file uses; ``lon_max < lon_min`` crosses the
            antimeridian (``(179, -179, ...)``) or the 0/360 seam (``(359.9, 0.1, ...)``, same as
            ``(-0.1, 0.1, ...)``). The grid kept is contiguous and increasing in longitude.
        time_window:
            ``(start, end)``, dates as ISO strings (``"2026-06-01T03:00"``) or datetimes, both ends included;
            the slices outside are dropped before loading. It must hold at least one time of the file (else a
            ``ValueError``). Default None: every time.
        time_origin:
            The date that is ``t = 0`` [s] of the field. Default None: the first time kept. Times are counted
            in the file's calendar (``standard``, ``noleap``, ``360_day``, ... through cftime).
        origin:
            ``(lon0, lat0)`` [deg] of the local frame: ``x = R cos(lat0) (lon - lon0)``, ``y = R (lat - lat0)``
            with R = 6 371 008.8 m. Default None: the centre of the region kept.
        outside:
            The field off the grid rectangle: ``"hold"`` (default, the edge value), ``"zero"``, ``"nan"`` or
            ``"raise"`` (see the class doc).

        Returns
        -------
        GriddedField
            Velocities [m/s] on the local x, y grid [m]; times [s] if the file has more than one. Land: cells
            that are NaN, ``_FillValue`` / ``missing_value``, outside ``valid_min`` / ``valid_max`` or equal to
            -9999 in any time slice kept; their velocity is zero and ``field.land`` masks them (an episode that
            enters land ends, the solver discards paths across it). Packed variables (integers with
            ``scale_factor`` / ``add_offset``) are decoded. ``field.metadata`` records the variables and their
            units, ``origin``, ``depth`` (the level used), ``time_origin``, ``region`` (as cut, lon_min, lon_max,
            lat_min, lat_max) and ``projection_error_bound`` (relative distance error of the projection over
            the domain).

        Example (the sample shipped with the package)::

            from importlib.resources import files
            field = GriddedField.from_netcdf(files("auv_current_env") / "data" / "ocean_sample.nc", depth=10.0,
                                             region=(5.0, 5.06, 43.0, 43.04))   # lon_min, lon_max, lat_min, lat_max

        The same loader takes an ``xarray.Dataset`` as :meth:`from_xarray`; the conventions are detailed in
        :mod:`auv_current_env.ocean`.
        """
        from auv_current_env.ocean import field_from_netcdf

        return field_from_netcdf(path, **options)

    @classmethod
    def from_xarray(cls, dataset, **options) -> GriddedField:
        """Build from an xarray Dataset: see :func:`auv_current_env.ocean.field_from_xarray`."""
        from auv_current_env.ocean import field_from_xarray

        return field_from_xarray(dataset, **options)

    @classmethod
    def from_field(cls, field: CurrentField, x, y, t=None, outside: str = "hold") -> GriddedField:
        """Sample ``field`` at the nodes of the grid ``x`` (nx,), ``y`` (ny,) [m] and times ``t`` (nt,) [s].

        Without ``t`` the field is sampled at ``t = 0`` into a steady grid.
        """
        if not isinstance(field, CurrentField):
            raise ValueError(f"field must be a current field (velocity and gradient methods), got {field!r}")
        xs = _grid_axis("x", x, min_points=2)
        ys = _grid_axis("y", y, min_points=2)
        X, Y = np.meshgrid(xs, ys)  # (ny, nx)
        if t is None:
            u, v = field.velocity(X, Y, 0.0)
        else:
            ts = _grid_axis("t", t, min_points=1)
            u, v = field.velocity(X[None], Y[None], ts[:, None, None])
            u, v = np.broadcast_to(u, ts.shape + X.shape), np.broadcast_to(v, ts.shape + X.shape)
        return cls(xs, ys, u, v, t=None if t is None else ts, outside=outside)

    def _evaluate(self, x, y, t, with_gradient: bool):
        x, y, t = _broadcast(x, y, t)
        shape = x.shape
        xq, yq, tq = x.ravel(), y.ravel(), t.ravel()
        x_lo, x_hi, y_lo, y_hi = self.x[0], self.x[-1], self.y[0], self.y[-1]
        off_x = (xq < x_lo) | (xq > x_hi)
        off_y = (yq < y_lo) | (yq > y_hi)
        off = off_x | off_y
        if self.outside == "raise" and np.any(off):
            k = int(np.flatnonzero(off)[0])
            raise ValueError(f"outside='raise': {int(np.count_nonzero(off))} of {off.size} query point(s) lie off "
                             f"the grid x in [{x_lo:g}, {x_hi:g}] m, y in [{y_lo:g}, {y_hi:g}] m, the first at "
                             f"({xq[k]:g}, {yq[k]:g})")
        # Every mode evaluates at clamped coordinates so no polynomial is ever extrapolated.
        xc, yc = np.minimum(np.maximum(xq, x_lo), x_hi), np.minimum(np.maximum(yq, y_lo), y_hi)
        ix, s_x, step_x = self._x_cells.locate(xc)
        iy, s_y, step_y = self._y_cells.locate(yc)
        nx, ny = self.x.size, self.y.size
        cell = iy * nx + ix
        if self._t_cells is None:
            slices = cell[None, :]  # (slice, N)
        else:
            # linear in time between the bracketing slices; the end slices hold outside the time range
            tc = np.minimum(np.maximum(tq, self.t[0]), self.t[-1])
            it, weight, _ = self._t_cells.locate(tc)
            slices = (cell + it * (nx * ny))[None, :] + self._slice_offsets[:, None]
        rows = slices[:, None, None, :] + self._corners[None, :, :, None]  # (slice, x end, y end, N)
        # (x order a, y order b, component c, slice s, x end e, y end f, point n); the transposing copy puts the
        # points last, which makes the contractions below several times faster than with points first
        corners = np.ascontiguousarray(np.take(self._nodal, rows.ravel(), axis=0).T).reshape((2, 2, 2) + rows.shape)
        bx = _hermite_basis(s_x, step_x, derivative=False)
        by = _hermite_basis(s_y, step_y, derivative=False)
        along_x = np.einsum("ean,abcsefn->bcsfn", bx, corners)
        outputs = [np.einsum("fbn,bcsfn->csn", by, along_x)]
        if with_gradient:
            d_along_x = np.einsum("ean,abcsefn->bcsfn", _hermite_basis(s_x, step_x, derivative=True), corners)
            outputs.append(np.einsum("fbn,bcsfn->csn", by, d_along_x))
            outputs.append(np.einsum("fbn,bcsfn->csn", _hermite_basis(s_y, step_y, derivative=True), along_x))
        if self._t_cells is None:
            outputs = [o[:, 0] for o in outputs]  # (component, N)
        else:
            outputs = [o[:, 0] + weight * (o[:, 1] - o[:, 0]) for o in outputs]
        if not with_gradient:
            result = [outputs[0][0], outputs[0][1]]
        else:
            d_dx, d_dy = outputs[1], outputs[2]
            if self.outside == "hold":
                d_dx[:, off_x] = 0.0
                d_dy[:, off_y] = 0.0
            result = [d_dx[0], d_dy[0], d_dx[1], d_dy[1]]
        if self.outside in ("zero", "nan") and np.any(off):
            fill = 0.0 if self.outside == "zero" else np.nan
            for component in result:
                component[off] = fill
        return tuple(component.reshape(shape) for component in result)

    def velocity(self, x, y, t=0.0):
        return self._evaluate(x, y, t, with_gradient=False)

    def gradient(self, x, y, t=0.0):
        return self._evaluate(x, y, t, with_gradient=True)

    def _kernel_components(self):
        if self.outside == "raise":
            return None  # the detailed error message lives on the numpy path
        t_cells = self._t_cells
        t_axis = np.zeros(0) if t_cells is None else self.t
        params = (float(("hold", "zero", "nan").index(self.outside)), 1.0 if t_cells is None else 0.0,
                  float(self._x_cells.uniform), self._x_cells.cells_per_unit,
                  float(self._y_cells.uniform), self._y_cells.cells_per_unit,
                  0.0 if t_cells is None else float(t_cells.uniform),
                  0.0 if t_cells is None else t_cells.cells_per_unit)
        return [KernelComponent(KERNEL_GRIDDED, params, (self.x, self.y, t_axis, self._nodal.ravel()))]

    def __repr__(self) -> str:
        nt = "" if self.t is None else f", nt={self.t.size}, t=[{self.t[0]:g}, {self.t[-1]:g}]"
        return (f"GriddedField(nx={self.x.size}, ny={self.y.size}{nt}, x=[{self.x[0]:g}, {self.x[-1]:g}], "
                f"y=[{self.y[0]:g}, {self.y[-1]:g}], outside={self.outside!r})")
