"""The solver's results: :class:`Candidate` (one extremal that hits the goal), :class:`OptimalSolution` (the
answer of :func:`~baselines.optimal.solve_min_time` and :func:`~baselines.optimal.refine_extremal`) and
:class:`AnalyticSolution` (a closed-form extremal)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from auv_current_env.io import json_ready
from baselines.guidance import wrap_2pi

__all__ = ["Candidate", "OptimalSolution", "AnalyticSolution", "no_path"]


def _deg(a: float) -> float:
    return float(np.rad2deg(a)) if np.isfinite(a) else float("nan")


def _timing_fields(result) -> dict:
    """Arrival time and headings of a result, the headings in radians and degrees (for ``to_dict``)."""
    return {"time": result.time,
            "initial_heading": result.initial_heading, "initial_heading_deg": _deg(result.initial_heading),
            "final_heading": result.final_heading, "final_heading_deg": _deg(result.final_heading)}


@dataclass(frozen=True)
class Candidate:
    """One extremal of (2.21) that reaches the goal: its arrival ``time`` [s], headings [rad] and ``miss`` [m]."""

    time: float
    initial_heading: float
    final_heading: float
    miss: float

    def to_dict(self) -> dict:
        return json_ready({
            **_timing_fields(self),
            "miss": self.miss,
        }, infinity=None)


@dataclass(frozen=True, eq=False)
class OptimalSolution:
    """Result of :func:`solve_min_time`.

    status
        ``"optimal"``: in open water, the fastest extremal found that hits the goal (``miss <= hit_tol``)
        within the horizon (optimal among the extremals the sweep resolves: a bundle narrower than the refined
        heading resolution could in principle go unseen). With land, the fastest of the free extremals in
        water and the coast-hugging route, and no slower than the grid stage's route (``diagnostics["land"]``:
        ``bound``, ``lower_bound``, ``gap``). ``"feasible"``: with land, a route in water that the certificate
        does not prove (slower than the grid route, the grid route itself, or no grid route to compare with);
        the gap says how far from the bound. ``"unreachable"``: no extremal of (2.21) reaches the goal
        within the horizon (``time = inf``, no path). ``"blocked"``: extremals hit the goal
        but every one of them leaves valid water (listed in ``rejected``; ``time = inf``, no path) and the
        grid stage finds no route in water either. ``"aren"``: method
        "aren", the paper's unverified pick (least miss on the fixed sweep); ``miss`` says how close it came.
        ``"local"``: :func:`refine_extremal`'s verified hit from a warm start, not compared with other extremals.
    time
        Arrival time [s] after departure (``inf`` when there is no path).
    initial_heading, final_heading
        [rad] in [0, 2 pi); NaN when there is no path.
    miss
        Distance [m] from the goal of the returned path's end point (NaN when there is no path).
    t, x, y, psi
        The sampled path (``t`` from 0, elapsed since departure at ``t0``; ``psi`` continuous), or None.
    candidates
        Every extremal found that hits the goal within the horizon in valid water, sorted by time.
    rejected
        Hits discarded because their path leaves valid water.
    horizon, horizon_source
        The integration horizon [s] and where it came from: "user", "pn", "tracking", "distance" or "grid"
        (with land: the grid route's time), or "leg" (a leg below ``MIN_LEG``, flown straight).
    reference_times
        Arrival times [s] of the reference navigations simulated for the horizon (inf = did not arrive).
    diagnostics
        Counts and settings of the solve (headings swept, refinement rounds, Newton iterations, wall time).
    """

    time: float
    initial_heading: float
    final_heading: float
    status: str
    miss: float
    t: np.ndarray | None
    x: np.ndarray | None
    y: np.ndarray | None
    psi: np.ndarray | None
    candidates: tuple[Candidate, ...]
    rejected: tuple[Candidate, ...]
    horizon: float
    horizon_source: str
    reference_times: dict
    method: str
    start: tuple[float, float]
    goal: tuple[float, float]
    speed: float
    t0: float = 0.0
    diagnostics: dict = field(default_factory=dict)

    @classmethod
    def from_path(cls, status: str, time: float, initial_heading: float, final_heading: float, miss: float, path,
                  *, candidates=(), rejected=(), **context) -> OptimalSolution:
        """The result of a solve: ``path`` the sampled ``(t, x, y, psi)`` or None (no path; ``time`` inf, headings
        and miss NaN), the headings [rad] wrapped to [0, 2 pi), ``context`` the other fields (``horizon``,
        ``horizon_source``, ``reference_times``, ``method``, ``start``, ``goal``, ``speed``, ``t0``,
        ``diagnostics``)."""
        t, x, y, psi = (None, None, None, None) if path is None else path
        return cls(time=float(time), initial_heading=float(wrap_2pi(initial_heading)),
                   final_heading=float(wrap_2pi(final_heading)), status=status, miss=float(miss), t=t, x=x, y=y,
                   psi=psi, candidates=tuple(candidates), rejected=tuple(rejected), **context)

    @property
    def has_path(self) -> bool:
        return self.t is not None

    def heading_at(self, t):
        """Heading [rad] of the path at elapsed time(s) ``t`` (linear interpolation, clamped to the ends)."""
        if self.t is None:
            raise ValueError(f"no path: status is {self.status!r}")
        return np.interp(t, self.t, self.psi)

    def to_dict(self, include_path: bool = False) -> dict:
        d = {
            "method": self.method,
            "status": self.status,
            **_timing_fields(self),
            "miss": self.miss,
            "horizon": self.horizon,
            "horizon_source": self.horizon_source,
            "reference_times": dict(self.reference_times),
            "start": list(self.start),
            "goal": list(self.goal),
            "speed": self.speed,
            "t0": self.t0,
            "candidates": [c.to_dict() for c in self.candidates],
            "rejected": [c.to_dict() for c in self.rejected],
            "diagnostics": dict(self.diagnostics),
        }
        if include_path and self.t is not None:
            d["path"] = {"t": self.t, "x": self.x, "y": self.y, "psi": self.psi}
        return json_ready(d, infinity=None)

    def summary(self) -> str:
        lines = [f"minimum-time solve ({self.method}): {self.status}"]
        if self.t is not None:
            lines.append(f"  time {self.time:.3f} s, initial heading {_deg(self.initial_heading):.3f} deg, "
                         f"final heading {_deg(self.final_heading):.3f} deg, miss {self.miss:.2e} m")
        else:
            lines.append("  no path reaches the goal within the horizon")
        lines.append(f"  horizon {self.horizon:.1f} s ({self.horizon_source})")
        for c in self.candidates:
            lines.append(f"  candidate: {c.time:.3f} s, {_deg(c.initial_heading):.3f} -> "
                         f"{_deg(c.final_heading):.3f} deg, miss {c.miss:.1e} m")
        for c in self.rejected:
            lines.append(f"  rejected (leaves valid water): {c.time:.3f} s, {_deg(c.initial_heading):.3f} deg")
        return "\n".join(lines)


@dataclass(frozen=True, eq=False)
class AnalyticSolution:
    """A closed-form extremal: arrival ``time`` [s], headings [rad] in [0, 2 pi), and the sampled path."""

    time: float
    initial_heading: float
    final_heading: float
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    psi: np.ndarray

    def to_dict(self) -> dict:
        return json_ready({
            **_timing_fields(self),
        }, infinity=None)


def no_path(status: str, *, candidates=(), rejected=(), **context) -> OptimalSolution:
    """A result without a path (:meth:`OptimalSolution.from_path` with ``path`` None)."""
    return OptimalSolution.from_path(status, np.inf, np.nan, np.nan, np.nan, None, candidates=candidates,
                                     rejected=rejected, **context)
