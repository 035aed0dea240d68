"""What "reproduced" means for a result made on another machine, and the one comparison that says it.

Two rules (docs/architecture.md, "Reproducibility"):

- **One machine and installation: bit for bit.** A seeded run gives the same bits every time; tests that run the
  same thing twice in one process compare bits.
- **Across machines: within a tolerance.** The last bits of a float depend on the CPU's code path: numpy's
  ``exp``/``sin``/``cos`` take Intel's SVML kernels on AVX-512 CPUs and libm elsewhere, glibc's libm picks FMA or
  non-FMA variants, and torch's MKL kernels differ by instruction set (``MKL_CBWR``). A closed-loop episode
  carries such a difference along, so a score file made on another machine is reproduced when every row has
  the same seed, success and reason, and every number (time, t*, t/t*, energy, final miss) agrees with it to
  :data:`CROSS_MACHINE_RTOL` relative. Tests that compare with shipped files use :func:`compare_rows`, and so
  does ``auv-eval benchmark --check``, which prints the largest deviation it saw.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["CROSS_MACHINE_RTOL", "EXACT_KEYS", "CLOSE_KEYS", "RowComparison", "relative_deviation", "compare_rows"]

#: Largest relative difference of a number of a score row between two machines (or code paths) that still
#: counts as the same result. The deviations seen are of order 1e-9 (docs/architecture.md, "Reproducibility").
CROSS_MACHINE_RTOL = 1e-6

#: Score-row fields that must be equal on every machine.
EXACT_KEYS = ("seed", "success", "reason")
#: Score-row fields compared within :data:`CROSS_MACHINE_RTOL`.
CLOSE_KEYS = ("time", "t_star", "t_ratio", "energy_kj", "final_miss")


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


@dataclass(frozen=True)
class RowComparison:
    """The outcome of :func:`compare_rows`: the rows that differ (empty: reproduced), and the largest relative
    deviation of a :data:`CLOSE_KEYS` number over all rows compared, with where it was."""

    problems: tuple[str, ...]
    largest: float
    largest_at: str
    rows: int

    @property
    def ok(self) -> bool:
        return not self.problems

    def summary(self) -> str:
        """One line: how many rows, and the largest deviation and where."""
        where = f" ({self.largest_at})" if self.largest_at else ""
        return (f"{self.rows} rows, largest relative deviation {self.largest:.3g}{where}, "
                f"tolerance {CROSS_MACHINE_RTOL:g}")


def compare_rows(expected: Sequence[Mapping[str, Any]], actual: Sequence[Mapping[str, Any]], *,
                 rtol: float = CROSS_MACHINE_RTOL, label: str = "") -> RowComparison:
    """Compare score rows made elsewhere (``expected``, e.g. a shipped file's) with rows flown here
    (``actual``): the same number of rows, :data:`EXACT_KEYS` equal, :data:`CLOSE_KEYS` within ``rtol``
    relative, and no other key (a row with a key the other lacks is a problem)."""
    prefix = f"{label}, " if label else ""
    problems = []
    if len(expected) != len(actual):
        problems.append(f"{prefix}{len(expected)} rows expected, {len(actual)} flown")
    largest, largest_at = 0.0, ""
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
            dev = relative_deviation(old.get(key), new.get(key))
            if dev > largest:
                largest, largest_at = dev, f"{where}, {key}"
            if not dev <= rtol:
                problems.append(f"{where}: {key} {old.get(key)!r} expected, {new.get(key)!r} flown "
                                f"(relative deviation {dev:.3g} > {rtol:g})")
    return RowComparison(tuple(problems), largest, largest_at, min(len(expected), len(actual)))
