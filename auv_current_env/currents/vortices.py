"""Point vortices: the paper's vortical source (5.3) with a smooth Lamb-Oseen-type core, and the Rankine vortex.

The core profile ``phi(a) = (1 - exp(-a)) / a`` and its derivative are evaluated in closed form, or by the
Taylor series :data:`PHI_SERIES` / :data:`DPHI_SERIES` below :data:`SERIES_BELOW`, where the closed forms lose
digits. Both fields have a compiled twin in the field kernels (:mod:`auv_current_env.compiled.fields`), which
use the same series constants; the numpy methods here are the reference and ``tests/test_kernels.py`` checks
the kernels against them (the singular source, without a core, has no kernel and stays on the numpy path).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from types import MappingProxyType
from typing import NamedTuple

import numpy as np
from scipy.special import lambertw

from auv_current_env.checks import finite, positive
from auv_current_env.currents.base import (
    KERNEL_RANKINE,
    KERNEL_VORTICAL,
    Field,
    KernelComponent,
    SumField,
    broadcast,
)

__all__ = ["SERIES_BELOW", "PHI_SERIES", "DPHI_SERIES", "PaperVorticalSource", "PAPER_TABLE_IV", "VorticalSource",
           "BATCH_VALUES", "VorticalSum", "RankineVortex"]

# In units of S / rc (S = sqrt(m^2 + K^2)), the regularised speed at s = r / rc is g(s) = (1 - exp(-s^2)) / s.
# dg/ds = 0  <=>  exp(s^2) = 1 + 2 s^2, whose non-zero root is s^2 = -1/2 - W_{-1}(-exp(-1/2) / 2)
# (W_{-1}: lower branch of the Lambert W function; the principal branch gives the trivial root s = 0).
_CORE_PEAK_S2 = float(-0.5 - lambertw(-0.5 * math.exp(-0.5), -1).real)
_CORE_PEAK_S = math.sqrt(_CORE_PEAK_S2)  # 1.1209064227785...
_CORE_PEAK_G = -math.expm1(-_CORE_PEAK_S2) / _CORE_PEAK_S  # 0.6381726863389...

#: Below this value of ``a = r^2 / rc^2`` the closed forms of the core profile lose digits to cancellation (phi'
#: loses ~2 eps / a relative), so Taylor series take over; at a = 1e-2 seven terms leave a truncation error below
#: 1e-18. Shared with the compiled vortical-source kernel, which reads these three constants.
SERIES_BELOW = 1e-2
#: Taylor coefficients of ``phi(a) = (1 - exp(-a)) / a = sum_n (-a)^n / (n + 1)!``, lowest order first.
PHI_SERIES = (1.0, -1 / 2, 1 / 6, -1 / 24, 1 / 120, -1 / 720, 1 / 5040)
#: Taylor coefficients of ``phi'(a) = sum_{n>=1} (-1)^n n a^(n-1) / (n + 1)!``, lowest order first.
DPHI_SERIES = (-1 / 2, 1 / 3, -1 / 8, 1 / 30, -1 / 144, 1 / 840, -1 / 5760)


def _horner(coefficients: Sequence[float], a: np.ndarray) -> np.ndarray:
    out = np.full_like(a, coefficients[-1])
    for c in coefficients[-2::-1]:
        out = out * a + c
    return out


def _core_profile(a: np.ndarray, derivative: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """``phi(a) = (1 - exp(-a)) / a`` and ``phi'(a)`` (None unless ``derivative``) for ``a >= 0``, accurate to a
    few ulp, finite at 0; arrays of the shape of ``a``.

    Each branch is evaluated only where it is taken: the closed forms everywhere but below :data:`SERIES_BELOW`
    (where ``a`` is replaced by 1, which keeps them away from 0/0), the series only on the points below it,
    written over the closed forms there. Elementwise ufuncs give an element the same value whatever else the
    array holds, so the result is bit for bit that of evaluating both branches everywhere and selecting.
    """
    shape = np.shape(a)
    a = np.reshape(a, -1)  # one dimension, so that the series points can be written in place (0-d included)
    small = a < SERIES_BELOW
    any_small = bool(small.any())
    a_closed = np.where(small, 1.0, a) if any_small else a
    exp_m1 = np.expm1(-a_closed)
    phi = -exp_m1 / a_closed
    dphi = (exp_m1 + a_closed * np.exp(-a_closed)) / (a_closed * a_closed) if derivative else None
    if any_small:
        a_series = a[small]
        phi[small] = _horner(PHI_SERIES, a_series)
        if dphi is not None:
            dphi[small] = _horner(DPHI_SERIES, a_series)
    return phi.reshape(shape), None if dphi is None else dphi.reshape(shape)


def _velocity_terms(dx, dy, m, K, h):
    """``(u, v)`` of a source-vortex of strengths ``m``, ``K`` with radial factor ``h`` at offsets ``dx, dy``.

    The one formula of :meth:`VorticalSource.velocity` and :class:`VorticalSum` (scalars or per-source columns).
    """
    return (m * dx - K * dy) * h, (m * dy + K * dx) * h


def _gradient_terms(dx, dy, m, K, h, dh):
    """``(du/dx, du/dy, dv/dx, dv/dy)`` of :func:`_velocity_terms`, with ``dh`` the derivative of ``h(r^2)``."""
    # d(h(r^2))/dx = 2 dx h'(r^2), likewise in y
    u_num = (m * dx - K * dy) * 2.0 * dh
    v_num = (m * dy + K * dx) * 2.0 * dh
    return m * h + u_num * dx, -K * h + u_num * dy, K * h + v_num * dx, m * h + v_num * dy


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
        self.x0 = finite("x0", x0)
        self.y0 = finite("y0", y0)
        self.m = finite("m", m)
        self.K = finite("K", K)
        if speed_limit is not None and core_radius is not None:
            raise ValueError(f"give speed_limit or core_radius, not both (got speed_limit={speed_limit!r}, "
                             f"core_radius={core_radius!r})")
        self._core_radius: float | None = None
        if speed_limit is not None:
            limit = positive("speed_limit", speed_limit, "m/s")
            if self.strength == 0.0:
                raise ValueError(f"speed_limit={speed_limit!r} needs a non-zero strength (m, K) to define a "
                                 "core radius, got m=0 and K=0")
            self._core_radius = self.strength * _CORE_PEAK_G / limit
        elif core_radius is not None:
            self._core_radius = positive("core_radius", core_radius, "m")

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

    def _radial_factor(self, q: np.ndarray, derivative: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """``h(q)`` with ``(u, v) = (m dx - K dy, m dy + K dx) h(r^2)`` and its derivative ``dh/dq`` (None unless
        ``derivative``: the velocity needs ``h`` only)."""
        if self.strength == 0.0:
            return np.zeros_like(q), np.zeros_like(q) if derivative else None
        rc = self._core_radius
        if rc is None:
            if np.any(q == 0.0):
                raise ValueError(
                    f"the singular VorticalSource (no speed_limit or core_radius) is undefined at its centre "
                    f"({self.x0:g}, {self.y0:g}); {int(np.count_nonzero(q == 0.0))} query point(s) coincide "
                    "with it. Give speed_limit or core_radius for a finite core.")
            inverse = 1.0 / q
            return inverse, -inverse * inverse if derivative else None
        phi, dphi = _core_profile(q / (rc * rc), derivative)
        return phi / (rc * rc), None if dphi is None else dphi / (rc * rc) ** 2

    def velocity(self, x, y, t=0.0):
        x, y, _ = broadcast(x, y, t)
        dx, dy = x - self.x0, y - self.y0
        h, _ = self._radial_factor(dx * dx + dy * dy, derivative=False)
        return _velocity_terms(dx, dy, self.m, self.K, h)

    def gradient(self, x, y, t=0.0):
        x, y, _ = broadcast(x, y, t)
        dx, dy = x - self.x0, y - self.y0
        h, dh = self._radial_factor(dx * dx + dy * dy)
        return _gradient_terms(dx, dy, self.m, self.K, h, dh)

    def _kernel_components(self):
        if self.strength == 0.0:
            return []  # the zero field
        if self._core_radius is None:
            return None  # the singular field raises at its centre: numpy path
        return [KernelComponent(KERNEL_VORTICAL, (self.x0, self.y0, self.m, self.K, self._core_radius))]

    def __repr__(self) -> str:
        core = "singular" if self._core_radius is None else f"core_radius={self._core_radius:g}"
        return f"VorticalSource(x0={self.x0:g}, y0={self.y0:g}, m={self.m:g}, K={self.K:g}, {core})"


#: The most values (sources x points) :class:`VorticalSum` evaluates in one batch; beyond it, source by source
#: as :class:`SumField` does: the batch saves the per-source Python overhead on few points (4x on a start and a
#: goal), while on many its (sources, points) temporaries cost more than the overhead (3x slower on 6 sources x
#: 10,000 points; the two cross near 9,000 values on this project's machines).
BATCH_VALUES = 1 << 13


def _add_in_order(terms):
    """``terms[0] + terms[1] + ...`` left to right, as :class:`SumField` adds its parts (the first one copied)."""
    total = np.array(terms[0], dtype=float)
    for term in terms[1:]:
        total = total + term
    return total


class VorticalSum(SumField):
    """A sum of cored :class:`VorticalSource` fields, evaluated for all sources at once.

    The field ``SumField(sources)`` is, with the same parts, kernel description and repr, and the same bits:
    each source's terms come from the arithmetic of :meth:`VorticalSource.velocity` / ``gradient`` (the same
    operations in the same order, on one ``(sources, points)`` array instead of one call per source) and are
    added in the parts' order, as :class:`SumField` adds them. That saves the per-source Python overhead, which
    dominates on a few points (a random-eddies reset samples its field at a start and a goal, and checks it
    there). It evaluates source by source, as :class:`SumField` does, beyond
    :data:`BATCH_VALUES` values and when a source has zero strength (the zero field, whose signed zeros the
    batch would not reproduce). ``ValueError`` for a part that is not a cored :class:`VorticalSource`.
    """

    def __init__(self, sources: Sequence[VorticalSource]):
        super().__init__(sources)
        for part in self.parts:
            if not (type(part) is VorticalSource and part.core_radius is not None):
                raise ValueError(f"VorticalSum holds cored VorticalSource fields (speed_limit or core_radius), got "
                                 f"{part!r}")
        self._batched = all(part.strength != 0.0 for part in self.parts)
        rc2 = [part.core_radius * part.core_radius for part in self.parts]
        # Per source, as VorticalSource computes them: x0, y0, m, K, rc^2 and (rc^2)^2 (Python floats first).
        self._columns = np.array([[p.x0, p.y0, p.m, p.K, r2, r2 ** 2] for p, r2 in zip(self.parts, rc2, strict=True)],
                                 dtype=float).T.copy()

    def _batch(self, x, y, t, derivative: bool):
        """Offsets, strengths and radial factors of every source, each array ``(sources,) + shape``; None when
        the sources are evaluated one by one (over :data:`BATCH_VALUES` values, a source of zero strength)."""
        x, y, _ = broadcast(x, y, t)
        if not self._batched or len(self.parts) * x.size > BATCH_VALUES:
            return None
        x0, y0, m, K, rc2, rc4 = (c.reshape((-1,) + (1,) * x.ndim) for c in self._columns)
        dx, dy = x - x0, y - y0
        phi, dphi = _core_profile((dx * dx + dy * dy) / rc2, derivative)
        return dx, dy, m, K, phi / rc2, None if dphi is None else dphi / rc4

    def velocity(self, x, y, t=0.0):
        batch = self._batch(x, y, t, derivative=False)
        if batch is None:
            return super().velocity(x, y, t)
        dx, dy, m, K, h, _ = batch
        return tuple(_add_in_order(c) for c in _velocity_terms(dx, dy, m, K, h))

    def gradient(self, x, y, t=0.0):
        batch = self._batch(x, y, t, derivative=True)
        if batch is None:
            return super().gradient(x, y, t)
        return tuple(_add_in_order(c) for c in _gradient_terms(*batch))


class RankineVortex(Field):
    """A Rankine vortex: solid-body rotation inside ``core_radius`` R [m], a potential vortex outside.

    With circulation ``Γ = circulation`` [m^2/s] (> 0 anticlockwise) centred at ``(x0, y0)`` [m], the
    azimuthal speed is ``Γ r / (2 pi R^2)`` for ``r <= R`` and ``Γ / (2 pi r)`` beyond, peaking at
    ``|Γ| / (2 pi R)`` on the rim. The vorticity is ``Γ / (pi R^2)`` in the core and 0 outside, and the
    divergence is 0 everywhere. The velocity is continuous; the gradient jumps at ``r = R`` (the rim itself
    takes the core's value), so prefer :class:`VorticalSource` with ``m = 0`` where a smooth field matters.
    """

    def __init__(self, x0: float, y0: float, circulation: float, core_radius: float):
        self.x0 = finite("x0", x0)
        self.y0 = finite("y0", y0)
        self.circulation = finite("circulation", circulation)
        self.core_radius = positive("core_radius", core_radius, "m")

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
        x, y, _ = broadcast(x, y, t)
        dx, dy = x - self.x0, y - self.y0
        h, _ = self._radial_factor(dx * dx + dy * dy)
        return -dy * h, dx * h

    def gradient(self, x, y, t=0.0):
        x, y, _ = broadcast(x, y, t)
        dx, dy = x - self.x0, y - self.y0
        h, dh = self._radial_factor(dx * dx + dy * dy)
        cross = 2.0 * dx * dy * dh
        return -cross, -h - 2.0 * dy * dy * dh, h + 2.0 * dx * dx * dh, cross

    def _kernel_components(self):
        return [KernelComponent(KERNEL_RANKINE, (self.x0, self.y0, self.circulation, self.core_radius))]

    def __repr__(self) -> str:
        return (f"RankineVortex(x0={self.x0:g}, y0={self.y0:g}, circulation={self.circulation:g}, "
                f"core_radius={self.core_radius:g})")
