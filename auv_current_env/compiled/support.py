"""numba support for the kernels: a cache keyed on every source they are compiled from, borrowed array views,
the jit option sets, and compiling the project's numpy-written elementwise sources as scalar kernels.

Importing this module imports numba; it raises ``ImportError`` naming the problem when the installed numba is
missing, too old or lacks the internals used below (:func:`auv_current_env.compiled.numba_problem`), so a caller
that checked :func:`auv_current_env.compiled.kernels_enabled` first never gets here without a usable numba.

**The cache.** ``cache=True`` keeps each kernel's machine code in ``__pycache__``, and numba keys it on the
kernel's own source file only. The kernels inline code from several files (the vehicle model, the autopilot,
the observation, the field kernels, the array layout frozen in as constants), so a locator installed ahead of
numba's own keys every registered file on a content hash of all of them (:data:`KERNEL_SOURCES`): editing
``vehicle.rhs`` recompiles the control step instead of silently running the old physics. Another package's
kernel module that inlines these kernels (the solver's, in ``baselines``) registers itself before its first
``@njit(cache=True)`` with :func:`register_kernel_module`, and is then keyed on its own file, any extra sources
it names and :data:`KERNEL_SOURCES`.
"""

from __future__ import annotations

import glob
import hashlib
import math
import os
import types
from collections.abc import Iterable, Sequence

from auv_current_env.compiled import numba_problem

_PROBLEM = numba_problem()
if _PROBLEM is not None:
    raise ImportError(f"auv_current_env.compiled: {_PROBLEM}; install numba>=0.59, or run the numpy path "
                      f"(auv_current_env.compiled.kernels_enabled() is then False)")

import numba  # noqa: E402
import numpy as np  # noqa: E402
from numba import njit  # noqa: E402
from numba.core import caching as _caching  # noqa: E402
from numba.core import cgutils  # noqa: E402
from numba.core import types as _nbtypes  # noqa: E402
from numba.extending import intrinsic  # noqa: E402

__all__ = ["JIT", "INLINE", "borrow", "compile_with", "scalar_numpy", "KERNEL_SOURCES", "sources_stamp",
           "register_kernel_module", "registered_stamp", "KernelCacheLocator", "needs_compiling"]

# ---------------------------------------------------------------------------------------------------------------
# Cache keyed on every source the kernels are compiled from
# ---------------------------------------------------------------------------------------------------------------

_ENV_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))   # auv_current_env/


def _python_files(name: str) -> list[str]:
    """Every ``.py`` file of the package ``auv_current_env/<name>/``, or the module ``auv_current_env/<name>.py``
    (a package shadows a module of the same name, as the import system does)."""
    package = os.path.join(_ENV_DIR, name)
    if os.path.isfile(os.path.join(package, "__init__.py")):
        return sorted(glob.glob(os.path.join(package, "**", "*.py"), recursive=True))
    return [os.path.join(_ENV_DIR, name + ".py")]


#: The files the env's kernels are compiled from or read constants of (absolute paths, a fixed order).
KERNEL_SOURCES: tuple[str, ...] = tuple(
    _python_files("compiled") + _python_files("layout") + _python_files("vehicle") + _python_files("autopilot")
    + _python_files("simulation") + _python_files("currents") + _python_files("runge_kutta"))


def sources_stamp(paths: Iterable[str]) -> str:
    """SHA-256 of the numba version and the contents of ``paths``, in order: the key of a cached kernel."""
    digest = hashlib.sha256(numba.__version__.encode())
    for path in paths:
        with open(path, "rb") as fh:
            digest.update(fh.read())
    return digest.hexdigest()


_STAMPS: dict[str, str] = {}   # absolute path of a kernel file -> the stamp its cached kernels are keyed on


def register_kernel_module(path: str, sources: Sequence[str] = ()) -> str:
    """Key numba's cache of every kernel defined in the file ``path`` on that file, ``sources`` and
    :data:`KERNEL_SOURCES` (whose kernels it may inline); returns the stamp.

    Call it at the top of a kernel module, before its first ``@njit(cache=True)`` (numba picks a function's
    cache locator when it is decorated)::

        from auv_current_env.compiled import support
        support.register_kernel_module(__file__)
    """
    path = os.path.abspath(path)
    extra = [os.path.abspath(s) for s in sources]
    stamp = sources_stamp(list(KERNEL_SOURCES) + [p for p in [path, *extra] if p not in KERNEL_SOURCES])
    _STAMPS[path] = stamp
    return stamp


def registered_stamp(path: str) -> str | None:
    """The stamp the cached kernels of the file ``path`` are keyed on, or None if it is not registered."""
    return _STAMPS.get(os.path.abspath(path))


_ENV_STAMP = sources_stamp(KERNEL_SOURCES)
for _path in KERNEL_SOURCES:   # the kernels compile functions of these files (vehicle.rhs, ...) with cache=True
    _STAMPS[_path] = _ENV_STAMP


class _StampMixin:
    @classmethod
    def from_function(cls, py_func, py_file):
        stamp = _STAMPS.get(os.path.abspath(py_file))
        if stamp is None:
            return None   # not a kernel file: numba's own locators
        locator = super().from_function(py_func, py_file)
        if locator is not None:
            locator._kernel_stamp = stamp
        return locator

    def get_source_stamp(self):
        return self._kernel_stamp


class KernelCacheLocator(_StampMixin, _caching.InTreeCacheLocator):
    """In-tree cache (``__pycache__``) of a registered kernel file, invalidated when any of its sources changes."""


class _UserWideKernelCacheLocator(_StampMixin, _caching.UserWideCacheLocator):
    """The same, in the user-wide cache directory, for a read-only installation."""


for _locator in (_UserWideKernelCacheLocator, KernelCacheLocator):
    if _locator not in _caching.CacheImpl._locator_classes:
        _caching.CacheImpl._locator_classes.insert(0, _locator)

# ---------------------------------------------------------------------------------------------------------------
# jit options and borrowed views
# ---------------------------------------------------------------------------------------------------------------

#: The kernels' options. No ``fastmath``: IEEE arithmetic on both paths, so they agree to rounding.
#: ``error_model="numpy"``: a division by zero gives inf / nan as on the numpy path, and costs no check.
JIT = {"cache": True, "nogil": True, "error_model": "numpy"}
#: The same with numba-level inlining, for the small functions of the hot loop, each inlined at one call site
#: only (inlining a body at many sites multiplies the compile time). Calls that stay calls pass arrays through
#: reference counts.
INLINE = {"cache": True, "nogil": True, "error_model": "numpy", "inline": "always"}


@intrinsic
def borrow(typingctx, array):
    """A view of ``array`` that holds no reference count (its meminfo is null), for the hot loops.

    Numba reference-counts every array a function binds: atomic increments and decrements at every inlined
    call of the control step (``docs/benchmarks.md`` has their cost). With a null meminfo each is a null check;
    it is what numba's own ``prange`` workers get. Safe because the caller's array outlives the call and no
    borrowed view is stored or returned.
    """
    if not isinstance(array, _nbtypes.Array):
        return None

    def codegen(context, builder, signature, args):
        source = context.make_array(array)(context, builder, value=args[0])
        view = context.make_array(array)(context, builder)
        for name in ("parent", "nitems", "itemsize", "data", "shape", "strides"):
            setattr(view, name, getattr(source, name))
        view.meminfo = cgutils.get_null_value(view.meminfo.type)
        return view._getvalue()

    return array(array), codegen


# ---------------------------------------------------------------------------------------------------------------
# The project's elementwise numpy sources, compiled as scalar kernels
# ---------------------------------------------------------------------------------------------------------------


def compile_with(fn, **globals_):
    """``fn``'s own code object compiled by numba (:data:`INLINE`), with some of its global names bound to other
    objects (``np=scalar_numpy``, its compiled callees): one source for the numpy path and the kernels."""
    namespace = dict(fn.__globals__)
    namespace.update(globals_)
    clone = types.FunctionType(fn.__code__, namespace, fn.__name__, fn.__defaults__, fn.__closure__)
    clone.__qualname__ = fn.__qualname__
    clone.__module__ = fn.__module__
    return njit(**INLINE)(clone)


@njit(**INLINE)
def _np_asarray(value, dtype=None):
    return float(value)


@njit(**INLINE)
def _np_where(condition, a, b):
    return a if condition else b


@njit(**INLINE)
def _np_isnan(value):
    return math.isnan(value)


@njit(**INLINE)
def _np_mod(a, b):
    # Python's float modulo has numpy's sign convention (that of the divisor). Inside (0, b) it is ``a`` itself,
    # exactly (fmod of a smaller positive number), so the common case of wrap_angle skips the library call.
    if 0.0 < a < b:
        return a
    return a % b


@njit(**INLINE)
def _np_clip(value, low, high):
    return min(max(value, low), high)


@njit(**INLINE)
def _np_abs(value):
    return abs(value)


@njit(**INLINE)
def _np_arctan2(y, x):
    return math.atan2(y, x)


#: Scalar stand-ins for the numpy calls of the autopilot and the action scaling (numpy returns 0-d arrays
#: there, which numba would allocate on the heap at every substep).
scalar_numpy = types.ModuleType("auv_current_env.compiled.support.scalar_numpy")
for _name, _value in {"asarray": _np_asarray, "where": _np_where, "isnan": _np_isnan, "mod": _np_mod,
                      "clip": _np_clip, "abs": _np_abs, "arctan2": _np_arctan2, "pi": np.pi}.items():
    setattr(scalar_numpy, _name, _value)

# ---------------------------------------------------------------------------------------------------------------
# Is there machine code to load?
# ---------------------------------------------------------------------------------------------------------------


def needs_compiling(kernels: Iterable) -> bool:
    """True when one of ``kernels`` (numba dispatchers) has neither machine code in this process nor any in
    numba's cache for today's sources (:class:`KernelCacheLocator`): its first call compiles instead of loading
    the cached code (``docs/benchmarks.md`` has the times). For a one-line notice before that wait; an unreadable
    cache counts as compiling."""
    for kernel in kernels:
        if kernel.signatures:
            continue
        try:
            if not kernel._cache._cache_file._load_index():
                return True
        except Exception:  # noqa: BLE001 - numba's private cache layout: when in doubt, say it compiles
            return True
    return False
