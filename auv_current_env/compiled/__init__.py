"""The compiled (numba) fast path of the envs, and the switch that says whether it runs.

* :mod:`~auv_current_env.compiled.support` -- numba support: the cache keyed on every kernel source, the
  ``borrow`` intrinsic, the jit option sets, ``needs_compiling``;
* :mod:`~auv_current_env.compiled.fields` -- a scalar kernel of every built-in current field (``field_at``) and
  the per-vehicle table of field descriptions the kernels read (``FieldTable``);
* :mod:`~auv_current_env.compiled.control` -- one control step of n vehicles, their outcome and observation.

Importing this package does not import numba (a few hundred milliseconds); its modules do. The switch
:func:`kernels_enabled` is the one reader of ``AUV_CURRENT_ENV_NUMPY`` for the envs and the solver, and the
guard against a numba the kernels cannot run on: without numba, or with one older than :data:`MIN_NUMBA` or
lacking the internals :mod:`~auv_current_env.compiled.support` builds on, everything runs on the numpy path
(one ``RuntimeWarning`` says why), and importing the kernel modules raises an ``ImportError`` naming the problem.
"""

from __future__ import annotations

import functools
import importlib.metadata
import importlib.util
import os
import re
import warnings

__all__ = ["kernels_enabled", "numba_problem", "MIN_NUMBA", "NUMPY_SWITCH"]

#: The oldest numba the kernels are built for (``pyproject.toml``'s requirement).
MIN_NUMBA = (0, 59)
#: The environment variable that, set to anything but ``""`` or ``"0"``, runs everything on the numpy path.
NUMPY_SWITCH = "AUV_CURRENT_ENV_NUMPY"


def _numba_version() -> str:
    return importlib.metadata.version("numba")


@functools.lru_cache(maxsize=1)
def numba_problem() -> str | None:
    """Why the kernels cannot run in this process (numba missing, too old, or without the internals the cache
    and the ``borrow`` intrinsic use), or None when they can. Checked once per process."""
    if importlib.util.find_spec("numba") is None:
        return "numba is not installed"
    try:
        version = _numba_version()
    except importlib.metadata.PackageNotFoundError:
        return "numba is not installed"
    parts = tuple(int(p) for p in re.findall(r"\d+", version)[:2])
    if parts < MIN_NUMBA:
        return f"numba {version} is older than the {'.'.join(map(str, MIN_NUMBA))} the kernels need"
    try:
        from numba.core import caching, cgutils
        from numba.extending import intrinsic  # noqa: F401
    except ImportError as exc:
        return f"numba {version} cannot be imported ({exc})"
    missing = [name for name, ok in (
        ("numba.core.caching.CacheImpl._locator_classes", isinstance(getattr(caching.CacheImpl, "_locator_classes",
                                                                             None), list)),
        ("numba.core.caching.InTreeCacheLocator", hasattr(caching, "InTreeCacheLocator")),
        ("numba.core.caching.UserWideCacheLocator", hasattr(caching, "UserWideCacheLocator")),
        ("numba.core.cgutils.get_null_value", hasattr(cgutils, "get_null_value")),
    ) if not ok]
    if missing:
        return f"numba {version} lacks {', '.join(missing)}, which the kernels' cache and borrowed views use"
    return None


@functools.lru_cache(maxsize=1)
def _warn_unavailable(problem: str) -> None:
    warnings.warn(f"auv_current_env: {problem}; the envs and the solver run on the numpy path (same physics, "
                  f"slower)", RuntimeWarning, stacklevel=3)


def kernels_enabled() -> bool:
    """Whether the envs and the solver use the compiled kernels for fields that have one.

    Set the environment variable ``AUV_CURRENT_ENV_NUMPY=1`` to run everything on the numpy path (slower, same
    physics to rounding), e.g. to debug or to compare. Without a usable numba (:func:`numba_problem`) the answer
    is False too, with one ``RuntimeWarning`` per process.
    """
    if os.environ.get(NUMPY_SWITCH, "") not in ("", "0"):
        return False
    problem = numba_problem()
    if problem is not None:
        _warn_unavailable(problem)
        return False
    return True
