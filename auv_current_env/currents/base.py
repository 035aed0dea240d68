"""The current-field protocol, the base class that makes fields add, and the fields' compiled description.

Every field answers two questions at any points ``(x, y)`` [m] and time ``t`` [s], on numpy arrays of any
matching (broadcastable) shape:

* ``velocity(x, y, t) -> (u, v)``: the current's inertial components [m/s];
* ``gradient(x, y, t) -> (du/dx, du/dy, dv/dx, dv/dy)`` [1/s].

:class:`Field` gives the built-in fields addition (:class:`SumField`), ``vorticity``, ``divergence`` and
``speed``. :func:`kernel_components` is how a field describes itself to the compiled kernels (one
:class:`KernelComponent` per term, kinds ``KERNEL_*``); a field without a description runs on the numpy path.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

__all__ = ["ArrayLike", "CurrentField", "is_current_field", "broadcast", "KernelComponent", "KERNEL_UNIFORM",
           "KERNEL_LINEAR", "KERNEL_VORTICAL", "KERNEL_RANKINE", "KERNEL_DOUBLE_GYRE", "KERNEL_TIDAL", "KERNEL_GRIDDED",
           "kernel_components", "Field", "SumField"]

ArrayLike = np.ndarray | float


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


def is_current_field(obj) -> bool:
    """``isinstance(obj, CurrentField)``, the same answer, asked of the class first.

    A runtime protocol's instance check collects the protocol's members anew at every call (~8 us), while a
    class check is cached; an instance of a class that has the protocol's methods is an instance of the
    protocol, so only the other objects (e.g. one that gained its methods as attributes) take the full check.
    """
    return issubclass(type(obj), CurrentField) or isinstance(obj, CurrentField)


def broadcast(x: ArrayLike, y: ArrayLike, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``x, y, t`` as float arrays broadcast to one shape: every field's numpy methods start here."""
    x, y, t = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float),
                                  np.asarray(t, dtype=float))
    return x, y, t


class KernelComponent(NamedTuple):
    """A compact numeric description of one field term, for the compiled field kernels.

    ``kind`` is one of the ``KERNEL_*`` codes below, ``params`` the term's numbers in the order its kernel reads
    them, ``arrays`` any data arrays (the gridded field's axes and nodal spline coefficients).

    Every field with a description exists twice: its numpy methods (the reference, and the path of every field
    without a kernel) and its compiled twin in the field kernels (:mod:`auv_current_env.compiled.fields`), which
    mirror the numpy arithmetic rather than share it; ``tests/test_kernels.py`` checks each kernel against the
    numpy methods.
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
        if not is_current_field(other):
            return NotImplemented
        return SumField([self, other])

    def __radd__(self, other):
        # sum([...]) starts from 0
        if isinstance(other, (int, float)) and other == 0:
            return self
        # a protocol-conforming object that is not a Field has no __add__ of its own
        if is_current_field(other):
            return SumField([other, self])
        return NotImplemented


class SumField(Field):
    """The superposition of several fields: velocities and gradients add."""

    def __init__(self, parts: Sequence[CurrentField]):
        flat: list[CurrentField] = []
        for part in parts:
            if not is_current_field(part):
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

