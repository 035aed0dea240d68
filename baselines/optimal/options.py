"""The solver's options (:class:`SolverOptions`, frozen and validated like ``EnvConfig``), its bounds on work,
and the input checks it shares with the reference navigations and the analytic solutions.

The checks are :mod:`auv_current_env.checks` (the one set of validators: what counts as a number, a point);
:func:`positive` keeps the solver's own wording ("speed must be a positive finite number [m/s], got 0.0"),
which ``tests/reliability/test_optimal_robustness.py`` and ``tests/reliability/test_solver_inputs.py`` pin.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from auv_current_env import checks
from auv_current_env.io import short_repr

__all__ = ["SolverOptions", "WorkLimitError", "MAX_SWEEP_STEPS", "STALL_FRACTION", "TIME_RESOLUTION", "TWO_PI",
           "positive", "check_field"]

TWO_PI = 2.0 * np.pi


def positive(name: str, value, unit: str) -> float:
    """``value`` as a float; ValueError naming ``name`` unless it is a finite real number (:func:`checks.is_real`:
    not a bool, a string or bytes) above 0."""
    if not (checks.is_finite_real(value) and float(value) > 0.0):
        raise ValueError(f"{name} must be a positive finite number [{unit}], got {short_repr(value)}")
    return float(value)


class WorkLimitError(ValueError):
    """The solver or a reference navigation would exceed its bound on work (a step that stalls next to a
    singularity of the field, or more sweep steps than :data:`MAX_SWEEP_STEPS`)."""


#: The most fixed RK4 steps of one sweep (horizon / sweep_dt).
MAX_SWEEP_STEPS = 200_000
#: A reference navigation's step below this fraction of its nominal ``dt`` counts as stalled (WorkLimitError).
STALL_FRACTION = 1e-9
#: Time resolution: ``spacing(|t0| + horizon) * speed`` must stay within this fraction of ``hit_tol``.
TIME_RESOLUTION = 0.01


def check_field(field_) -> None:
    if not (callable(getattr(field_, "velocity", None)) and callable(getattr(field_, "gradient", None))):
        raise TypeError(f"field must be a current field with velocity(x, y, t) and gradient(x, y, t), "
                        f"got {field_!r}")


@dataclass(frozen=True)
class SolverOptions:
    """The settings of :func:`baselines.optimal.solve_min_time` beyond the problem (field, start, goal, speed);
    each is documented there. Frozen and validated on construction: a bad value is a ValueError naming it (a
    ``valid`` that is not callable a TypeError); numbers are kept as floats.

    ``None`` means the default that depends on the problem (``horizon``: the reference-navigation rule;
    ``hit_tol``, ``separation_tol``: fractions of |goal - start|; ``sweep_dt``: horizon / sweep_steps; ``rtol``:
    1e-10, or :data:`~baselines.optimal.GRIDDED_RTOL` on a gridded field; ``reference_dt``: |goal - start| /
    (50 speed); ``valid``: the field's own land mask; ``compiled``: the kernels when the field has one;
    ``coast_step``: a quarter of the land grid's cell). ``land_domain`` is checked by
    :mod:`~baselines.optimal.grid` when there is land.
    """

    method: str = "extremals"                      # "extremals" or "aren"
    horizon: float | None = None                   # [s]
    heading_step: float = float(np.deg2rad(0.5))   # [rad], at most pi/4
    t0: float = 0.0                                # departure time [s]
    valid: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None   # valid(x, y) -> bool array
    hit_tol: float | None = None                   # [m]
    sweep_dt: float | None = None                  # [s]
    sweep_steps: int = 64                          # >= 8
    max_turn_per_step: float = 0.45                # [rad], > 0 (inf: never sweep again)
    refine_rounds: int = 4                         # >= 0
    separation_tol: float | None = None            # [m]
    max_candidates: int = 32                       # >= 1
    newton_iter: int = 12                          # >= 1
    rtol: float | None = None                      # [-]
    samples: int = 501                             # >= 2
    horizon_margin: float = 0.05                   # [-], >= 0
    horizon_factor: float = 4.0                    # [-], > 0
    reference_dt: float | None = None              # [s]
    compiled: bool | None = None
    land_grid: int = 241                           # >= 16
    land_domain: Sequence[float] | None = None     # (x_min, x_max, y_min, y_max) [m]
    coast_step: float | None = None                # [m]

    def __post_init__(self) -> None:
        def keep(name, value):
            object.__setattr__(self, name, value)

        keep("t0", checks.finite("t0", self.t0))
        if self.method not in ("extremals", "aren"):
            raise ValueError(f"method must be 'extremals' or 'aren', got {self.method!r}")
        keep("heading_step", positive("heading_step", self.heading_step, "rad"))
        if self.heading_step > np.pi / 4:
            raise ValueError(f"heading_step must be at most pi/4 rad, got {self.heading_step!r}")
        for name, unit in (("hit_tol", "m"), ("horizon", "s"), ("separation_tol", "m")):
            if getattr(self, name) is not None:
                keep(name, positive(name, getattr(self, name), unit))
        keep("horizon_margin", checks.finite("horizon_margin", self.horizon_margin))
        if self.horizon_margin < 0:
            raise ValueError(f"horizon_margin must be >= 0, got {self.horizon_margin!r}")
        keep("horizon_factor", positive("horizon_factor", self.horizon_factor, "-"))
        if self.rtol is not None:
            keep("rtol", positive("rtol", self.rtol, "-"))
        for name, lo in (("sweep_steps", 8), ("samples", 2), ("newton_iter", 1), ("max_candidates", 1),
                         ("refine_rounds", 0)):
            val = getattr(self, name)
            if int(val) != val or val < lo:
                raise ValueError(f"{name} must be an integer >= {lo}, got {val!r}")
        if self.valid is not None and not callable(self.valid):
            raise TypeError(f"valid must be a callable valid(x, y) -> bool array, got {self.valid!r}")
        for name, unit in (("sweep_dt", "s"), ("reference_dt", "s"), ("coast_step", "m")):
            if getattr(self, name) is not None:
                keep(name, positive(name, getattr(self, name), unit))
        turn = self.max_turn_per_step
        if not (checks.is_real(turn) and float(turn) > 0.0):
            raise ValueError(f"max_turn_per_step must be a number > 0 rad (inf: never sweep again), "
                             f"got {short_repr(turn)}")
        keep("max_turn_per_step", float(turn))
        if self.compiled is not None and not isinstance(self.compiled, (bool, np.bool_)):
            raise ValueError(f"compiled must be None, True or False, got {short_repr(self.compiled)}")
        if int(self.land_grid) != self.land_grid or self.land_grid < 16:
            raise ValueError(f"land_grid must be an integer >= 16 (grid nodes along the longer side), "
                             f"got {self.land_grid!r}")


def _plain(value) -> bool:
    """A value compared with ``==`` without surprises (not an array or a callable)."""
    return isinstance(value, (str, int, float, np.integer, np.floating)) or value is None


def options_from_keywords(options: SolverOptions | None, keywords: dict) -> SolverOptions:
    """``options`` when given (the ``keywords`` then must all be at their defaults), else the options the
    ``keywords`` name."""
    if options is None:
        return SolverOptions(**keywords)
    if not isinstance(options, SolverOptions):
        raise TypeError(f"options must be a SolverOptions, got {type(options).__name__}")
    default = SolverOptions()
    clash = [name for name, value in keywords.items()
             if not (value is getattr(default, name)
                     or (_plain(value) and _plain(getattr(default, name)) and value == getattr(default, name)))]
    if clash:
        raise TypeError(f"give the solver's settings either as options=SolverOptions(...) or as keywords, not both "
                        f"(keywords given with options: {', '.join(clash)}); use dataclasses.replace(options, ...)")
    return options
