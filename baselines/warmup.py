"""The one-time compilation of the numba kernels, done up front, announced and timed apart from the work.

The envs and the solver compile their kernels on first use (:mod:`auv_current_env.compiled`,
:mod:`baselines.optimal.kernels`): tens of seconds on a new installation or after an upgrade, far less to load
them from numba's cache afterwards (``docs/benchmarks.md``). Done inside
the first episode or solve, that wait would freeze a progress bar at 0 % and be counted as solve time;
:func:`compile_kernels` does it first, says so in one line when it is a real compilation, and returns the
seconds so that reports can show them separately.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

__all__ = ["compile_kernels", "needs_compiling", "COMPILE_NOTICE"]

COMPILE_NOTICE = "compiling kernels (one time, ~30 s to a minute; cached for later runs) ..."


def _stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def needs_compiling() -> bool:
    """Whether :func:`compile_kernels` would compile (not only load from numba's cache) one of the kernels it
    warms up: the envs' entry kernels (:data:`auv_current_env.compiled.control.ENTRY_KERNELS`) or the solver's
    (:data:`baselines.optimal.kernels.ENTRY_KERNELS`)."""
    from auv_current_env.compiled import control, support
    from baselines.optimal import kernels as solver_kernels

    return support.needs_compiling(control.ENTRY_KERNELS + solver_kernels.ENTRY_KERNELS)


def compile_kernels(notice: Callable[[str], None] | None = _stderr) -> float:
    """Compile, or load from numba's cache, every kernel the envs and the solver call; seconds it took.

    ``notice`` receives :data:`COMPILE_NOTICE` before a real compilation (not when the code is only loaded).
    Nothing is compiled, and 0 is returned, when the kernels are switched off (``AUV_CURRENT_ENV_NUMPY=1``).
    """
    from auv_current_env.compiled import kernels_enabled

    if not kernels_enabled():
        return 0.0
    started = time.perf_counter()
    import gymnasium as gym
    import numpy as np

    import auv_current_env
    from auv_current_env.scenarios import make_scenario
    from baselines.optimal import solve_min_time

    if notice is not None and needs_compiling():
        notice(COMPILE_NOTICE)
    # One step of the single env and of the native vector env, and one solve: every entry kernel (the envs' and
    # baselines.optimal.kernels.ENTRY_KERNELS) with the argument types the real work uses.
    env = gym.make(auv_current_env.GENERIC_ENV_ID, scenario="shear", action_mode="heading")
    env.reset(seed=0)
    env.step(np.zeros(1, dtype=np.float32))
    speed = env.unwrapped.params.design_speed
    env.close()
    envs = gym.make_vec(auv_current_env.GENERIC_ENV_ID, num_envs=1, vectorization_mode="vector_entry_point",
                        scenario="shear")
    envs.reset(seed=0)
    envs.step(np.zeros((1, 1), dtype=np.float32))
    envs.close()
    shear = make_scenario("shear")
    solve_min_time(shear.field, shear.start, shear.goal, speed)
    return time.perf_counter() - started
