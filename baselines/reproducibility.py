"""What "reproduced" means for a result made on another machine, and the one comparison that says it.

Two rules (docs/architecture.md, "Reproducibility"):

- **One machine and installation: bit for bit.** A seeded run gives the same bits every time; tests that run the
  same thing twice in one process compare bits.
- **Across machines: within a tolerance.** The last bits of a float depend on the CPU's code path: numpy's
  ``exp``/``sin``/``cos`` take Intel's SVML kernels on AVX-512 CPUs and libm elsewhere, glibc's libm picks FMA or
  non-FMA variants, and torch's MKL kernels differ by instruction set (``MKL_CBWR``). A closed-loop episode
  carries such a difference along, so a score file made on another machine is reproduced when every row has
  the same seed, success and reason, and every number (time, t*, t/t*, energy, final miss) agrees with it
  within the :class:`Tolerance` of its kind of policy: :data:`FLOAT64_POLICY` (1e-6 relative) for the guidance
  laws and the optimum, :data:`LEARNED_POLICY` (1e-2 relative) for a float32 network flown in the loop. Tests
  that compare with shipped files use :func:`compare_rows`, and so does ``auv-eval benchmark --check``, which
  prints the largest deviation it saw.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["Tolerance", "FLOAT64_POLICY", "LEARNED_POLICY", "CROSS_MACHINE_RTOL", "EXACT_KEYS", "CLOSE_KEYS",
           "RowComparison", "relative_deviation", "compare_rows"]

#: Score-row fields that must be equal on every machine.
EXACT_KEYS = ("seed", "success", "reason")
#: Score-row fields compared within a :class:`Tolerance`.
CLOSE_KEYS = ("time", "t_star", "t_ratio", "energy_kj", "final_miss")


@dataclass(frozen=True)
class Tolerance:
    """How far a score row made on another machine may lie from one flown here and still be the same result:
    ``rtol`` relative on time, t/t* and energy, ``final_miss`` [m] absolute on the distance to the goal at the
    end; t* (the solver's, whatever the policy) always within :data:`CROSS_MACHINE_RTOL`."""

    name: str
    rtol: float
    final_miss: float


#: The cross-machine tolerance of everything computed in float64: the solver, the guidance laws, the env. Seen:
#: 3e-11 relative (docs/architecture.md, "Reproducibility").
CROSS_MACHINE_RTOL = 1e-6
#: Policies in float64 (PN, tracking, optimal, optimal-replan).
FLOAT64_POLICY = Tolerance("float64 policy", CROSS_MACHINE_RTOL, 1e-6)
#: A learned policy: a float32 torch network in the closed loop, whose last-bit differences (MKL's kernels differ
#: by instruction set) the loop carries along; seen: 1.6e-3 relative in time and 0.09 m in the final miss.
LEARNED_POLICY = Tolerance("learned policy", 1e-2, 0.25)


def relative_deviation(a: Any, b: Any) -> float:
    """``|a - b| / max(|a|, |b|)`` for two numbers (0 when both are 0, or equal and not finite); inf when only
    one is finite, one is missing (None) or they are not numbers."""
    if a is None or b is None or isinstance(a, bool) or isinstance(b, bool):
        return 0.0 if a is b else math.inf
    try:
        a, b = float(a), float(b)
    except (TypeError, ValueError):
        return math.inf
    if a == b or (math.isnan(a) and math.isnan(b)):
        return 0.0
    if not (math.isfinite(a) and math.isfinite(b)):
        return math.inf
    return abs(a - b) / max(abs(a), abs(b))


def _deviation(key: str, a: Any, b: Any) -> float:
    """The deviation a :class:`Tolerance` bounds: absolute [m] for the final miss, relative for the rest."""
    if key != "final_miss":
        return relative_deviation(a, b)
    rel = relative_deviation(a, b)
    return rel if not math.isfinite(rel) or rel == 0.0 else abs(float(a) - float(b))


@dataclass(frozen=True)
class RowComparison:
    """The outcome of :func:`compare_rows`: the rows that differ (empty: reproduced), and the largest deviation
    of each :data:`CLOSE_KEYS` number over all rows compared (relative; the final miss in metres)."""

    problems: tuple[str, ...]
    largest: dict[str, float]
    rows: int
    tolerance: Tolerance

    @property
    def ok(self) -> bool:
        return not self.problems

    def summary(self) -> str:
        """One line: how many rows, the largest deviations and the tolerance."""
        parts = ", ".join(f"{k} {v:.2g}" + (" m" if k == "final_miss" else "") for k, v in self.largest.items())
        return (f"{self.rows} rows, largest deviations: {parts or 'none'} (tolerance of a "
                f"{self.tolerance.name}: {self.tolerance.rtol:g} relative, final miss {self.tolerance.final_miss:g} m)")

    @staticmethod
    def merge(results: Sequence[RowComparison], tolerance: Tolerance) -> RowComparison:
        """One comparison of several (the problems of all, the largest deviation of each number)."""
        largest: dict[str, float] = {}
        for r in results:
            for k, v in r.largest.items():
                largest[k] = max(largest.get(k, 0.0), v)
        return RowComparison(tuple(p for r in results for p in r.problems), largest,
                             sum(r.rows for r in results), tolerance)


def compare_rows(expected: Sequence[Mapping[str, Any]], actual: Sequence[Mapping[str, Any]],
                 tolerance: Tolerance = FLOAT64_POLICY, *, label: str = "") -> RowComparison:
    """Compare score rows made elsewhere (``expected``, e.g. a shipped file's) with rows flown here
    (``actual``): the same number of rows and keys, :data:`EXACT_KEYS` equal, :data:`CLOSE_KEYS` within
    ``tolerance`` (t* within :data:`CROSS_MACHINE_RTOL` whatever the policy)."""
    prefix = f"{label}, " if label else ""
    problems = []
    if len(expected) != len(actual):
        problems.append(f"{prefix}{len(expected)} rows expected, {len(actual)} flown")
    largest: dict[str, float] = {}
    for old, new in zip(expected, actual, strict=False):
        where = f"{prefix}seed {old.get('seed')}"
        if set(old) != set(new):
            problems.append(f"{where}: keys {sorted(set(old) ^ set(new))} in only one of the rows")
        for key in EXACT_KEYS:
            if old.get(key) != new.get(key):
                problems.append(f"{where}: {key} {old.get(key)!r} expected, {new.get(key)!r} flown")
        for key in CLOSE_KEYS:
            if key not in old and key not in new:
                continue
            dev = _deviation(key, old.get(key), new.get(key))
            largest[key] = max(largest.get(key, 0.0), dev)
            bound = {"final_miss": tolerance.final_miss, "t_star": CROSS_MACHINE_RTOL}.get(key, tolerance.rtol)
            if not dev <= bound:
                unit = " m" if key == "final_miss" else " relative"
                problems.append(f"{where}: {key} {old.get(key)!r} expected, {new.get(key)!r} flown "
                                f"(deviation {dev:.3g}{unit} > {bound:g}, the tolerance of a {tolerance.name})")
    return RowComparison(tuple(problems), largest, min(len(expected), len(actual)), tolerance)
