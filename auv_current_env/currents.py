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
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

ArrayLike = np.ndarray | float

__all__ = [
    "CurrentField",
    "Field",
    "SumField",
    "UniformCurrent",
    "LinearCurrent",
    "shear_current",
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
    value = float(value)
    if not np.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return value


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

    def __repr__(self) -> str:
        return f"LinearCurrent(v0={self.v0.tolist()}, A={self.A.tolist()}, r0={self.r0.tolist()})"


def shear_current(speed: float = 1.544, h: float = 100.0) -> LinearCurrent:
    """The seed paper's shearing current (5.1): ``u_c = 0``, ``v_c = -speed * x / h``.

    ``speed`` is the vehicle's advance speed U0 [m/s] and ``h`` [m] the proportional constant (Table II:
    1.544 m/s, 100 m).
    """
    speed = _finite("speed", speed)
    h = _finite("h", h)
    if h == 0.0:
        raise ValueError("h must be non-zero (the shear is -speed/h per metre), got 0")
    return LinearCurrent(A=((0.0, 0.0), (-speed / h, 0.0)))
