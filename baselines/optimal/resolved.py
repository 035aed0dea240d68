"""What one solve resolves before its steps run (:class:`Resolved`): the settings that depend on the problem,
the field as flown, the dynamics and the horizon; and the result of a solve from a dense extremal
(:meth:`Resolved.finish`)."""

from __future__ import annotations

import time as _time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from baselines.optimal.dynamics import Dynamics
from baselines.optimal.options import SolverOptions
from baselines.optimal.polish import sampled_path
from baselines.optimal.solution import OptimalSolution, no_path

if TYPE_CHECKING:
    from baselines.optimal.grid import GridRoute

__all__ = ["Resolved"]


@dataclass(frozen=True, eq=False)
class Resolved:
    """One solve's problem and everything its steps read, fixed before the first step
    (:meth:`~baselines.optimal.solve.MinTimeSolve.resolve`).

    ``field`` is the field as flown (non-finite currents filled, :class:`~baselines.optimal.land_mask.LandFilled`),
    ``valid`` the water (None: no land); ``dist`` = |goal - start| [m]; ``hit_tol``, ``separation_tol`` [m] and
    ``rtol`` the settings resolved for this problem, ``atol_pos`` [m] the integrations' absolute position
    tolerance; ``dynamics`` the numpy or compiled (2.1) + (2.21); ``grid`` the grid stage's route (with land);
    ``horizon`` [s] with its ``horizon_source`` and the ``reference_times`` behind it; ``sweep_dt`` [s] the
    sweep's step; ``wall0`` the solve's start on ``time.perf_counter``. ``diagnostics`` is the one dict the
    steps add their counts to (the result's ``diagnostics``).
    """

    options: SolverOptions
    field: Any
    valid: Callable[[np.ndarray, np.ndarray], np.ndarray] | None
    start: np.ndarray
    goal: np.ndarray
    speed: float
    dist: float
    hit_tol: float
    separation_tol: float
    dynamics: Dynamics
    rtol: float
    atol_pos: float
    grid: GridRoute | None
    horizon: float
    horizon_source: str
    reference_times: dict
    sweep_dt: float
    wall0: float
    diagnostics: dict

    @property
    def t0(self) -> float:
        return self.options.t0

    def context(self) -> dict:
        """The fields every result of this solve shares (horizon, reference times, problem, diagnostics)."""
        return {"horizon": self.horizon, "horizon_source": self.horizon_source,
                "reference_times": self.reference_times, "method": self.options.method, "start": tuple(self.start),
                "goal": tuple(self.goal), "speed": self.speed, "t0": self.t0, "diagnostics": self.diagnostics}

    def finish(self, status, psi0, T, sol, row, miss, cands, rejected) -> OptimalSolution:
        """The result; ``sol`` is a dense DOP853 solution in normalised time (None: no path), ``row`` the
        trajectory, ``T`` its time [s], ``psi0`` its initial heading."""
        if sol is None:
            self.diagnostics["wall_s"] = _time.perf_counter() - self.wall0
            return no_path(status, candidates=cands, rejected=rejected, **self.context())
        s, x, y, p = sampled_path(sol, row, self.options.samples)
        self.diagnostics["wall_s"] = _time.perf_counter() - self.wall0
        return OptimalSolution.from_path(status, T, psi0, p[-1], miss, (s * T, x, y, p), candidates=cands,
                                         rejected=rejected, **self.context())
