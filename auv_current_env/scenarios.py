"""Named scenarios: a current field, a start, a goal, domain bounds and a time limit.

The built-in scenarios reproduce the seed paper's cases (section V) and add the ones a learning agent needs:

================  ============================================================================================
``shear``         Table II exactly: start (-186, 366) m, goal (0, 0), shearing current (5.1), U0 1.544 m/s,
                  h = 100 m (analytic optimum 353.49 s).
``vortex-pair-1`` The two vortical sources of Table IV far apart (Fig. 9a): near-uniform middle region.
``vortex-pair-2`` The sources closer (Fig. 9b): the optimum detours round source No. 2.
``vortex-pair-3`` The sources closest (Fig. 9c): the optimum passes on the other side; large gain.
``arbitrary``     A gridded field in Table VI's pattern: strong adverse flow in the middle, favourable flow
                  round it (Fig. 10).
``uniform``       A uniform cross current: the straight line is optimal (5.4).
``double-gyre``   The classic time-periodic double gyre scaled to a 2 km x 1 km basin.
``ocean-sample``  The shipped NetCDF sample in Copernicus layout: tide, jet, eddy, a coast with a headland.
``random-eddies`` A new field of random eddies at every reset, drawn from the env's ``np_random``, with a
                  random start and goal and a guarantee that the goal is reachable.
================  ============================================================================================

The paper gives neither the positions of its vortical sources nor the start and goal of its vortex-pair and
arbitrary-field cases. Their geometry here is a reconstruction (documented on each factory) chosen so that the
paper's findings hold: times near 518 s in case 1 (800 m at 1.544 m/s), and the gain of optimal guidance over
PN growing from case 1 to case 3.

A scenario can also be described in a YAML file (see :func:`load_scenario_file`) and used wherever a scenario
name is accepted.
"""

from __future__ import annotations

import difflib
import functools
import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from auv_current_env import currents as cur
from auv_current_env.io import read_yaml, short_repr, unknown_name_error

__all__ = ["Scenario", "ScenarioFactory", "SCENARIOS", "make_scenario", "list_scenarios", "load_scenario_file",
           "scenario_from_dict", "field_from_config", "land_check", "DESIGN_SPEED"]

DESIGN_SPEED = 1.544  # m/s, R2D4's designed speed (Table I)


def _point(name: str, value) -> np.ndarray:
    try:
        arr = None if _holds_bool(value) else np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        arr = None
    if arr is None or arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be two finite numbers (x, y) in metres, got {short_repr(value)}")
    return arr


def _real(value) -> bool:
    """A real number (not a bool)."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _finite(value) -> bool:
    """A real number (not a bool) that is finite as a float (an integer too large for a float is not)."""
    try:
        return _real(value) and math.isfinite(value)
    except OverflowError:
        return False


def _holds_bool(value, depth: int = 0) -> bool:
    """Whether ``value`` is a bool or a list / tuple / array holding one (YAML's ``true`` where a number belongs
    would otherwise be read as 1)."""
    if isinstance(value, (bool, np.bool_)):
        return True
    if isinstance(value, np.ndarray):
        return value.dtype == bool
    if isinstance(value, (list, tuple)) and depth < 8:
        return any(_holds_bool(v, depth + 1) for v in value)
    return False


def land_check(field_: cur.CurrentField) -> Callable[[np.ndarray, np.ndarray], np.ndarray] | None:
    """``land(x, y) -> bool array`` from the parts of a field that mark land, or None when none does."""
    parts = field_.parts if isinstance(field_, cur.SumField) else (field_,)
    masks = [p.is_land for p in parts if getattr(p, "land", None) is not None and hasattr(p, "is_land")]
    if not masks:
        return None
    if len(masks) == 1:
        return masks[0]
    return functools.partial(_on_any_land, tuple(masks))


def _on_any_land(masks, x, y) -> np.ndarray:
    # Module level (bound with functools.partial), not a closure: an env holding it must pickle.
    return np.logical_or.reduce([m(x, y) for m in masks])


@dataclass(frozen=True, eq=False)
class Scenario:
    """One navigation task. Positions in metres, times in seconds, headings in radians."""

    name: str
    field: cur.CurrentField
    start: np.ndarray
    goal: np.ndarray
    bounds: np.ndarray            # (xmin, xmax, ymin, ymax) [m]; leaving them ends the episode
    time_limit: float             # [s]; the episode is truncated there
    start_heading: float | None = None   # [rad]; None = facing the goal (the paper's PN start)
    description: str = ""
    paper: Mapping[str, Any] = field(default_factory=dict)   # the paper's published numbers, if any

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _point("start", self.start))
        object.__setattr__(self, "goal", _point("goal", self.goal))
        try:
            bounds = np.zeros(0) if _holds_bool(self.bounds) else np.asarray(self.bounds, dtype=float)
        except (TypeError, ValueError, OverflowError):
            bounds = np.zeros(0)
        if bounds.shape != (4,) or not np.all(np.isfinite(bounds)) or bounds[0] >= bounds[1] \
                or bounds[2] >= bounds[3]:
            raise ValueError(f"bounds must be four finite numbers (xmin, xmax, ymin, ymax) with xmin < xmax and "
                             f"ymin < ymax, got {short_repr(self.bounds)}")
        object.__setattr__(self, "bounds", bounds)
        if not isinstance(self.field, cur.CurrentField):
            raise ValueError(f"field must be a current field (velocity and gradient methods), got "
                             f"{short_repr(self.field)}")
        if not (_finite(self.time_limit) and self.time_limit > 0):
            raise ValueError(f"time_limit must be a positive number of seconds, got {short_repr(self.time_limit)}")
        object.__setattr__(self, "time_limit", float(self.time_limit))
        for label, p in (("start", self.start), ("goal", self.goal)):
            if not (bounds[0] <= p[0] <= bounds[1] and bounds[2] <= p[1] <= bounds[3]):
                raise ValueError(f"{label} {tuple(p.tolist())} lies outside the domain bounds "
                                 f"{tuple(bounds.tolist())}")
        if np.array_equal(self.start, self.goal):
            raise ValueError(f"start and goal must differ, both are {tuple(self.start.tolist())}")
        land = land_check(self.field)
        if land is not None:
            for label, p in (("start", self.start), ("goal", self.goal)):
                if bool(land(np.array([p[0]]), np.array([p[1]]))[0]):
                    raise ValueError(f"{label} {tuple(p.tolist())} lies on land")
        if self.start_heading is not None:
            if not _finite(self.start_heading):
                raise ValueError(f"start_heading must be finite (radians) or None, got "
                                 f"{short_repr(self.start_heading)}")
            object.__setattr__(self, "start_heading", float(self.start_heading))

    @property
    def land(self) -> Callable[[np.ndarray, np.ndarray], np.ndarray] | None:
        """``land(x, y) -> bool array`` when the field marks land (a gridded field with a land mask), else None."""
        return land_check(self.field)

    @property
    def distance(self) -> float:
        """Straight-line distance from start to goal [m]."""
        return float(np.hypot(*(self.goal - self.start)))

    @property
    def initial_heading(self) -> float:
        """The heading the vehicle starts with [rad]."""
        if self.start_heading is not None:
            return self.start_heading
        d = self.goal - self.start
        return float(math.atan2(d[1], d[0]))


@dataclass(frozen=True)
class ScenarioFactory:
    """A named way to build scenarios; ``randomized`` ones draw a new one from ``rng`` at every reset."""

    name: str
    build: Callable[..., Scenario]
    summary: str
    randomized: bool = False
    options: tuple[str, ...] = ()

    def __call__(self, rng: np.random.Generator | None = None, **options) -> Scenario:
        unknown = [k for k in options if k not in self.options]
        if unknown:
            allowed = ", ".join(self.options) if self.options else "none"
            close = difflib.get_close_matches(str(unknown[0]), self.options, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ValueError(f"unknown option(s) {unknown} for scenario {self.name!r}{hint} (allowed: {allowed})")
        if self.randomized:
            if rng is None:
                raise ValueError(f"scenario {self.name!r} is random: pass rng (a numpy Generator)")
            return self.build(rng, **options)
        return self.build(**options)


# ---------------------------------------------------------------------------------------------------------------
# The paper's cases
# ---------------------------------------------------------------------------------------------------------------

def _shear() -> Scenario:
    """Table II of the seed paper, exactly: the shearing current (5.1) with h = 100 m."""
    return Scenario(
        name="shear",
        field=cur.shear_current(DESIGN_SPEED, 100.0),
        start=(-186.0, 366.0), goal=(0.0, 0.0),
        bounds=(-450.0, 350.0, -250.0, 750.0),
        time_limit=1500.0,
        description="Seed paper Table II: shearing current v = -U0 x / h, h = 100 m (analytic optimum, (5.2)).",
        paper={"table": "III", "optimal_time": 353.8, "optimal_initial_heading_deg": 345.0,
               "optimal_final_heading_deg": 210.0, "pn_time": 739.17, "pn_initial_heading_deg": 296.94,
               "pn_final_heading_deg": 274.16, "analytic_time": 353.489,
               "analytic_initial_heading_deg": 344.981, "analytic_final_heading_deg": 210.018},
    )


# Reconstructed geometry of Figs. 9a-c (the paper gives neither the source positions nor the start and goal;
# docs/scenarios.md explains the choice, scripts/reconstruct_scenarios.py reproduces and checks it). The same
# 800 m leg in all three cases (518.1 s in still water at 1.544 m/s); the sources close in from case to case
# (1000 m, 470 m and 145 m apart):
#   case 1: on the leg's axis 100 m beyond its ends, No. 1 past the goal and No. 2 behind the start. The middle
#           region sees only their far field, a near-uniform cross current of 0.09-0.11 m/s.
#   case 2: No. 1 70 m north of the axis just past the goal, No. 2 100 m south of the middle of the leg; the
#           optimum detours round No. 2 on its south side.
#   case 3: straddling the downstream half of the leg, No. 1 50 m north of it and No. 2 55 m south. The leg runs
#           through the adverse flow between the two vortices; the optimum passes on the opposite (north) side
#           of No. 1.
# Positions in metres.
VORTEX_PAIR_START = (-400.0, 0.0)
VORTEX_PAIR_GOAL = (400.0, 0.0)
VORTEX_PAIR_SOURCES: Mapping[int, tuple[tuple[float, float], tuple[float, float]]] = {
    1: ((500.0, 0.0), (-500.0, 0.0)),
    2: ((470.0, 70.0), (30.0, -100.0)),
    3: ((300.0, 50.0), (200.0, -55.0)),
}
# The paper's Table V: elapsed time [s] and energy [kJ] for PN, tracking and optimal guidance.
PAPER_TABLE_V = {
    1: {"pn_time": 523.8, "tracking_time": 518.4, "optimal_time": 518.2,
        "pn_energy": 103.9, "tracking_energy": 102.9, "optimal_energy": 102.8},
    2: {"pn_time": 534.6, "tracking_time": 534.6, "optimal_time": 523.2,
        "pn_energy": 106.1, "tracking_energy": 106.1, "optimal_energy": 103.8},
    3: {"pn_time": 583.2, "tracking_time": 577.8, "optimal_time": 493.8,
        "pn_energy": 115.7, "tracking_energy": 114.6, "optimal_energy": 98.0},
}


def vortex_pair_field(case: int) -> cur.SumField:
    """The two Table IV vortical sources (5.3) at the reconstructed positions of case 1, 2 or 3."""
    if case not in VORTEX_PAIR_SOURCES:
        raise ValueError(f"case must be 1, 2 or 3, got {case!r}")
    (x1, y1), (x2, y2) = VORTEX_PAIR_SOURCES[case]
    return cur.SumField([cur.VorticalSource.paper_table_iv(1, x1, y1), cur.VorticalSource.paper_table_iv(2, x2, y2)])


def _vortex_pair(case: int) -> Scenario:
    """Table V case ``case`` (reconstructed geometry, see VORTEX_PAIR_SOURCES).

    The factories bind ``case`` with ``functools.partial``: a module-level function pickles (by reference), so an
    env built on it can go to a spawned worker, a ``multiprocessing`` pool or joblib; a closure would not.
    """
    (x1, y1), (x2, y2) = VORTEX_PAIR_SOURCES[case]
    return Scenario(
        name=f"vortex-pair-{case}",
        field=vortex_pair_field(case),
        start=VORTEX_PAIR_START, goal=VORTEX_PAIR_GOAL,
        bounds=(-800.0, 800.0, -800.0, 800.0),
        time_limit=1500.0,
        description=(f"Seed paper Table IV/V case {case}: vortical sources No. 1 at ({x1:g}, {y1:g}) m and "
                     f"No. 2 at ({x2:g}, {y2:g}) m (positions reconstructed; the paper does not give them)."),
        paper={"table": "V", "case": case, **PAPER_TABLE_V[case]},
    )


PAPER_TABLE_VI = {"pn_time": 977.4, "tracking_time": 1117.8, "optimal_time": 630.6,
                  "pn_energy": 193.9, "tracking_energy": 221.8, "optimal_energy": 125.1,
                  "optimal_peak_deflection_deg": 7.3}

ARBITRARY_START = (-450.0, 0.0)
ARBITRARY_GOAL = (450.0, 0.0)


def arbitrary_field_analytic(jet: float = 1.05, cross: float = 0.44, flank: float = 0.72) -> cur.FunctionField:
    """The analytic pattern behind the ``arbitrary`` grid: an adverse jet in the middle, favourable flanks.

    A jet flowing in -x along the start-goal line, ``u = -jet exp(-(yc/110)^2) exp(-(x/330)^2)`` (yc = y minus
    a 40 m sinusoidal meander, which makes the pattern asymmetric so the optimum has a preferred side), with a
    cross-flow ``v = cross cos(pi x / 600)`` in its core that straight-line tracking must cancel, and favourable
    return flows of ``flank`` (north, ``yc ~ +300`` m) and ``0.8 flank`` (south, ``yc ~ -300`` m) on the
    flanks, fading beyond ``|x| ~ 530`` m. Speeds in m/s. The defaults (1.05, 0.44, 0.72 m/s) were tuned
    (``scripts/reconstruct_scenarios.py --search arbitrary``, ``docs/scenarios.md``) so the kinematic times
    match Table VI: PN 979 s, tracking 1125 s (1.15 x PN), optimal 630.5 s round the north flank (0.64 x PN).
    Sampled onto a grid by :func:`_arbitrary`, so the gridded path is exercised end to end.
    """
    width, length = 110.0, 330.0
    flank_y, flank_w = 300.0, 120.0

    def velocity(x, y, t=0.0):
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        meander = 40.0 * np.sin(np.pi * x / 600.0)
        yc = y - meander
        core = np.exp(-(yc / width) ** 2) * np.exp(-(x / length) ** 2)
        flanks = (np.exp(-((yc - flank_y) / flank_w) ** 2) + 0.8 * np.exp(-((yc + flank_y) / flank_w) ** 2))
        u = -jet * core + flank * flanks * np.exp(-(x / (1.6 * length)) ** 2)
        v = cross * np.cos(np.pi * x / 600.0) * core
        return u, v

    return cur.FunctionField(velocity, steady=True)


def _arbitrary(resolution: float = 25.0) -> Scenario:
    """Table VI's arbitrarily distributed current, reconstructed as a gridded field (25 m cells by default).

    The analytic pattern (:func:`arbitrary_field_analytic`) sampled on a 25 m grid over the domain and
    interpolated bicubically; its features are 110 m wide or more, so the grid reproduces the analytic velocity
    to 1e-4 m/s and gives the same PN, tracking and optimal times to 0.1 s.
    """
    if not (_real(resolution) and 1.0 <= resolution <= 600.0):
        raise ValueError(f"resolution must be a grid spacing in metres within [1, 600], got {resolution!r}")
    xs = np.arange(-700.0, 700.0 + 0.5 * resolution, resolution)
    ys = np.arange(-600.0, 600.0 + 0.5 * resolution, resolution)
    field = cur.GriddedField.from_field(arbitrary_field_analytic(), xs, ys)
    return Scenario(
        name="arbitrary",
        field=field,
        start=ARBITRARY_START, goal=ARBITRARY_GOAL,
        bounds=(-700.0, 700.0, -600.0, 600.0),
        time_limit=2500.0,
        description=("Seed paper Table VI pattern (reconstructed): a strong adverse jet in the middle region "
                     f"with favourable flows round it, sampled on a {resolution:g} m grid (bicubic interpolation)."),
        paper={"table": "VI", **PAPER_TABLE_VI},
    )


def _uniform(u: float = 0.0, v: float = 0.6) -> Scenario:
    """A uniform cross current: the optimal path is the straight line (paper eq. (5.4))."""
    return Scenario(
        name="uniform", field=cur.UniformCurrent(u, v), start=(-400.0, 0.0), goal=(400.0, 0.0),
        bounds=(-800.0, 800.0, -800.0, 800.0), time_limit=1500.0,
        description=f"Uniform current ({u:g}, {v:g}) m/s across an 800 m leg: straight-line tracking is optimal.",
    )


def _double_gyre(amplitude: float = 0.6, epsilon: float = 0.25, period: float = 1000.0) -> Scenario:
    """The time-periodic double gyre (Shadden et al. 2005) on a 2 km x 1 km basin."""
    if not (_real(period) and math.isfinite(period) and period > 0):
        raise ValueError(f"period must be a positive finite number of seconds, got {period!r}")
    return Scenario(
        name="double-gyre",
        field=cur.DoubleGyre(amplitude=amplitude, length=1000.0, epsilon=epsilon, omega=2 * math.pi / period),
        start=(200.0, 250.0), goal=(1800.0, 750.0),
        bounds=(0.0, 2000.0, 0.0, 1000.0), time_limit=3000.0,
        description=(f"Time-periodic double gyre, peak speed about {amplitude:g} m/s, epsilon {epsilon:g}, "
                     f"period {period:g} s, crossing the basin diagonally."),
    )


# ---------------------------------------------------------------------------------------------------------------
# Random eddies
# ---------------------------------------------------------------------------------------------------------------

RANDOM_EDDY_DIFFICULTY = {"easy": 0.45, "medium": 0.7, "hard": 0.9}


def _random_eddies(rng: np.random.Generator, difficulty: str | float = "medium", n_eddies: int | None = None,
                   size: float = 1200.0) -> Scenario:
    """A sum of Lamb-Oseen eddies with random centres, strengths and cores; random start and goal.

    ``difficulty`` ("easy", "medium", "hard" or a number in (0, 1)) is the peak current speed over the
    domain as a fraction of the vehicle's speed. Because the current is everywhere slower than the vehicle,
    heading straight at the goal always closes the distance at ``U0 (1 - fraction)`` at least: the goal is
    reachable and PN arrives within ``distance / (U0 (1 - fraction))``, which sets the time limit.
    """
    if isinstance(difficulty, str):
        if difficulty not in RANDOM_EDDY_DIFFICULTY:
            raise ValueError(f"difficulty must be one of {sorted(RANDOM_EDDY_DIFFICULTY)} or a number in (0, 1), "
                             f"got {difficulty!r}")
        fraction = RANDOM_EDDY_DIFFICULTY[difficulty]
    else:
        fraction = float(difficulty) if _real(difficulty) else math.nan
        if not 0.0 < fraction < 1.0:
            raise ValueError(f"difficulty must be in (0, 1) (peak current / vehicle speed), got {difficulty!r}")
    if not (isinstance(size, (int, float)) and 200.0 <= size <= 1e5):
        raise ValueError(f"size must be a domain side in metres within [200, 1e5], got {size!r}")
    half = 0.5 * size
    if n_eddies is None:
        n_eddies = int(rng.integers(3, 9))
    if not (isinstance(n_eddies, (int, np.integer)) and 1 <= n_eddies <= 64):
        raise ValueError(f"n_eddies must be an integer in [1, 64], got {n_eddies!r}")
    centres = rng.uniform(-half, half, size=(n_eddies, 2))
    cores = rng.uniform(0.06, 0.18, size=n_eddies) * size
    signs = rng.choice([-1.0, 1.0], size=n_eddies)
    weights = rng.uniform(0.5, 1.0, size=n_eddies)
    # Each eddy alone peaks at weight x 1 m/s: a unit-strength eddy's peak speed sets the scale.
    unit_peak = cur.VorticalSource(0.0, 0.0, 0.0, 1.0, core_radius=1.0).peak_speed
    strengths = signs * weights * cores / unit_peak
    eddies = [cur.VorticalSource(cx, cy, 0.0, k, core_radius=rc)
              for (cx, cy), k, rc in zip(centres, strengths, cores, strict=True)]
    raw = cur.SumField(eddies)
    grid = np.linspace(-half - 0.1 * size, half + 0.1 * size, 97)
    gx, gy = np.meshgrid(grid, grid)
    # Sample densely, and on every eddy's peak ring, so the measured maximum is the true one to ~1 %.
    ring = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    radii = np.array([e.peak_radius for e in eddies])[:, None]
    px = np.concatenate([gx.ravel(), (centres[:, :1] + radii * np.cos(ring)).ravel()])
    py = np.concatenate([gy.ravel(), (centres[:, 1:] + radii * np.sin(ring)).ravel()])
    peak = float(np.max(raw.speed(px, py)))
    scale = 0.98 * fraction * DESIGN_SPEED / peak
    field = cur.SumField([cur.VorticalSource(e.x0, e.y0, 0.0, e.K * scale, core_radius=e.core_radius)
                          for e in eddies])
    # Start and goal: at least 60 % of the domain side apart.
    while True:
        start = rng.uniform(-0.85 * half, 0.85 * half, size=2)
        goal = rng.uniform(-0.85 * half, 0.85 * half, size=2)
        if np.hypot(*(goal - start)) >= 0.6 * size:
            break
    distance = float(np.hypot(*(goal - start)))
    return Scenario(
        name="random-eddies", field=field, start=start, goal=goal,
        bounds=(-half - 0.25 * size, half + 0.25 * size, -half - 0.25 * size, half + 0.25 * size),
        time_limit=float(np.ceil(1.5 * distance / (DESIGN_SPEED * (1.0 - fraction)))),
        description=(f"{n_eddies} random eddies, peak current {fraction:.0%} of the vehicle speed, "
                     f"{distance:.0f} m leg."),
    )


OCEAN_SAMPLE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "ocean_sample.nc")


def _ocean_sample(depth: float | None = None) -> Scenario:
    """The shipped synthetic ocean-model file (Copernicus layout, NaN land): a headland to pass."""
    field = cur.GriddedField.from_netcdf(OCEAN_SAMPLE, depth=depth)
    b = (float(field.x[0]), float(field.x[-1]), float(field.y[0]), float(field.y[-1]))
    return Scenario(
        name="ocean-sample", field=field, start=(-2000.0, -300.0), goal=(1800.0, 300.0), bounds=b,
        time_limit=6000.0,
        description=("Synthetic ocean-model sample (auv_current_env/data/ocean_sample.nc, Copernicus layout): a "
                     "coastal jet, an eddy and a tide off a coast with a headland; land from the file's NaN cells."),
    )


SCENARIOS: dict[str, ScenarioFactory] = {
    "shear": ScenarioFactory("shear", _shear, "Table II shearing current (5.1); analytic optimum 353.49 s"),
    "vortex-pair-1": ScenarioFactory("vortex-pair-1", functools.partial(_vortex_pair, 1),
                                     "Table V case 1: two vortical sources far apart (Fig. 9a)"),
    "vortex-pair-2": ScenarioFactory("vortex-pair-2", functools.partial(_vortex_pair, 2),
                                     "Table V case 2: sources closer, optimum detours (Fig. 9b)"),
    "vortex-pair-3": ScenarioFactory("vortex-pair-3", functools.partial(_vortex_pair, 3),
                                     "Table V case 3: sources closest, large optimal gain (Fig. 9c)"),
    "arbitrary": ScenarioFactory("arbitrary", _arbitrary, "Table VI arbitrary gridded field (Fig. 10)",
                                 options=("resolution",)),
    "uniform": ScenarioFactory("uniform", _uniform, "Uniform cross current; straight line is optimal (5.4)",
                               options=("u", "v")),
    "double-gyre": ScenarioFactory("double-gyre", _double_gyre, "Time-periodic double gyre, 2 km x 1 km",
                                   options=("amplitude", "epsilon", "period")),
    "ocean-sample": ScenarioFactory("ocean-sample", _ocean_sample,
                                    "Sample NetCDF ocean product (Copernicus layout) with a coastline",
                                    options=("depth",)),
    "random-eddies": ScenarioFactory("random-eddies", _random_eddies,
                                     "New random eddy field, start and goal at every reset (reachable)",
                                     randomized=True, options=("difficulty", "n_eddies", "size")),
}


def list_scenarios() -> list[tuple[str, str]]:
    """(name, one-line summary) of every built-in scenario."""
    return [(name, f.summary) for name, f in SCENARIOS.items()]


def _unknown_name(name: str) -> ValueError:
    close = difflib.get_close_matches(name, list(SCENARIOS), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return ValueError(f"unknown scenario {name!r}{hint} (built-in: {', '.join(SCENARIOS)}; or a path to a "
                      ".yml/.yaml scenario file)")


def get_factory(spec: str | Scenario) -> ScenarioFactory:
    """The factory behind a scenario name, a YAML path or a :class:`Scenario` (fixed ones wrap it)."""
    if isinstance(spec, Scenario):
        return ScenarioFactory(spec.name, functools.partial(_same, spec), spec.description or spec.name)
    if not isinstance(spec, str):
        raise ValueError(f"scenario must be a name, a YAML path or a Scenario, got {spec!r}")
    if spec in SCENARIOS:
        return SCENARIOS[spec]
    if spec.endswith((".yml", ".yaml")) or os.sep in spec:
        if not os.path.exists(spec):
            raise ValueError(f"scenario file {spec!r} does not exist")
        scenario = load_scenario_file(spec)
        return ScenarioFactory(scenario.name, functools.partial(_same, scenario), scenario.description or scenario.name)
    raise _unknown_name(spec)


def _same(scenario: Scenario) -> Scenario:
    # The build of a fixed scenario's factory, bound with functools.partial so the factory (and an env) pickles.
    return scenario


def make_scenario(spec: str | Scenario, rng: np.random.Generator | None = None, **options) -> Scenario:
    """Build a scenario from a built-in name, a YAML file path or a :class:`Scenario`."""
    return get_factory(spec)(rng, **options)


# ---------------------------------------------------------------------------------------------------------------
# Fields and scenarios from plain data (YAML)
# ---------------------------------------------------------------------------------------------------------------

# Keys whose values are text, dates or flags (a gridded field's land mask: true/false or 1/0); every other key of a
# field or scenario takes numbers (or a field), where a YAML boolean is refused rather than read as 0 or 1.
_TEXT_KEYS = frozenset({"type", "name", "description", "field", "parts", "outside", "path", "u_var", "v_var",
                        "depth_method", "velocity_units", "time_window", "time_origin", "land"})


def _take(cfg: Mapping, allowed: Mapping[str, Any], what: str) -> dict:
    unknown = [k for k in cfg if not isinstance(k, str) or (k not in allowed and k != "type")]
    if unknown:
        raise unknown_name_error(unknown[0], list(allowed), f"{what} key")
    out = dict(allowed)
    out.update({k: v for k, v in cfg.items() if k != "type"})
    missing = [k for k, v in out.items() if v is _REQUIRED]
    if missing:
        raise ValueError(f"{what} needs key(s) {missing}")
    for key, value in out.items():
        if key not in _TEXT_KEYS and _holds_bool(value):
            raise ValueError(f"{what}: {key} must be a number (or numbers), got the boolean {short_repr(value)}")
    return out


_REQUIRED = object()

_FIELD_TYPES: dict[str, tuple[dict[str, Any], Callable[..., cur.CurrentField]]] = {
    "uniform": ({"u": 0.0, "v": 0.0}, lambda u, v: cur.UniformCurrent(u, v)),
    "linear": ({"v0": (0.0, 0.0), "A": ((0.0, 0.0), (0.0, 0.0)), "r0": (0.0, 0.0)},
               lambda v0, A, r0: cur.LinearCurrent(v0=v0, A=A, r0=r0)),
    "shear": ({"speed": DESIGN_SPEED, "h": 100.0}, lambda speed, h: cur.shear_current(speed, h)),
    "vortical-source": ({"x0": _REQUIRED, "y0": _REQUIRED, "m": _REQUIRED, "K": _REQUIRED, "speed_limit": None,
                         "core_radius": None},
                        lambda **k: cur.VorticalSource(**k)),
    "rankine-vortex": ({"x0": _REQUIRED, "y0": _REQUIRED, "circulation": _REQUIRED, "core_radius": _REQUIRED},
                       lambda **k: cur.RankineVortex(**k)),
    "double-gyre": ({"amplitude": _REQUIRED, "length": _REQUIRED, "epsilon": 0.0, "omega": 0.0, "x0": 0.0,
                     "y0": 0.0}, lambda **k: cur.DoubleGyre(**k)),
    "tidal": ({"mean": (0.0, 0.0), "amplitude": (0.0, 0.0), "period": 44712.0, "phase": 0.0},
              lambda **k: cur.TidalCurrent(**k)),
    "gridded": ({"x": _REQUIRED, "y": _REQUIRED, "u": _REQUIRED, "v": _REQUIRED, "t": None, "outside": "hold",
                 "land": None},
                lambda **k: cur.GriddedField(**k)),
    "netcdf": ({"path": _REQUIRED, "u_var": None, "v_var": None, "origin": None, "depth": None,
                "depth_method": "nearest", "region": None, "time_window": None, "time_origin": None,
                "outside": "hold", "velocity_units": None},
               lambda path, **k: cur.GriddedField.from_netcdf(path, **k)),
}


def field_from_config(cfg: Mapping, base_dir: str | os.PathLike | None = None) -> cur.CurrentField:
    """Build a current field from plain data: ``{"type": ..., parameters}``; ``"sum"`` takes ``parts``.

    Types: ``uniform``, ``linear``, ``shear``, ``vortical-source``, ``rankine-vortex``, ``double-gyre``,
    ``tidal``, ``gridded`` (inline arrays), ``netcdf`` (an ocean-model file, options of
    :func:`auv_current_env.ocean.field_from_netcdf`; a relative ``path`` is taken relative to ``base_dir``, the
    YAML file's folder) and ``sum``. Lengths in metres, speeds in m/s, times in seconds, the tidal phase in
    radians.
    """
    if not isinstance(cfg, Mapping) or "type" not in cfg:
        raise ValueError(f"a field must be a mapping with a 'type' key, got {short_repr(cfg)}")
    kind = cfg["type"]
    if not isinstance(kind, str):
        raise ValueError(f"a field's type must be a name ({', '.join([*_FIELD_TYPES, 'sum'])}), got "
                         f"{short_repr(kind)}")
    if kind == "sum":
        _take(cfg, {"parts": _REQUIRED}, "field 'sum'")
        parts = cfg["parts"]
        if not isinstance(parts, list) or not parts:
            raise ValueError("field 'sum' needs 'parts', a non-empty list of fields")
        return cur.SumField([field_from_config(p, base_dir) for p in parts])
    if kind not in _FIELD_TYPES:
        raise unknown_name_error(kind, [*_FIELD_TYPES, "sum"], "field type")
    defaults, build = _FIELD_TYPES[kind]
    kwargs = _take(cfg, defaults, f"field {kind!r}")
    if kind == "gridded":
        for key in ("x", "y", "u", "v", "t"):
            if kwargs[key] is not None:
                try:
                    kwargs[key] = np.asarray(kwargs[key], dtype=float)
                except (TypeError, ValueError, OverflowError):
                    raise ValueError(f"field 'gridded': {key} must be an array of numbers (nested lists), got "
                                     f"{short_repr(kwargs[key])}") from None
        if kwargs["land"] is not None:
            # the land mask (ny, nx): 1 (or true) at land nodes, 0 (or false) in water
            try:
                mask = np.asarray(kwargs["land"])
                ok = mask.dtype == bool or (mask.dtype.kind in "iuf" and bool(np.all((mask == 0) | (mask == 1))))
            except (TypeError, ValueError, OverflowError):
                ok = False
            if not ok:
                raise ValueError(f"field 'gridded': land must be an array (ny, nx) of 0/1 or true/false (1 at land "
                                 f"nodes), got {short_repr(kwargs['land'])}")
            kwargs["land"] = np.asarray(mask, dtype=bool)
    if kind == "netcdf":
        if not isinstance(kwargs["path"], str) or not kwargs["path"]:
            raise ValueError(f"field 'netcdf': path must be a file name (a string), got {short_repr(kwargs['path'])}")
        path = kwargs["path"]
        if base_dir is not None and not os.path.isabs(path):
            path = os.path.join(os.fspath(base_dir), path)
        kwargs["path"] = path
        kwargs = {k: v for k, v in kwargs.items() if v is not None or k == "path"}
    try:
        return build(**kwargs)
    except (TypeError, OverflowError) as exc:  # a wrong value type, or an integer too large for a float
        raise ValueError(f"field {kind!r}: {short_repr(str(exc), 400)}") from None


_SCENARIO_KEYS = {"name": None, "description": "", "field": _REQUIRED, "start": _REQUIRED, "goal": _REQUIRED,
                  "bounds": _REQUIRED, "time_limit": _REQUIRED, "start_heading_deg": None}


def scenario_from_dict(cfg: Mapping, default_name: str = "custom",
                       base_dir: str | os.PathLike | None = None) -> Scenario:
    """Build a scenario from plain data (the YAML layout; ``start_heading_deg`` in degrees)."""
    if not isinstance(cfg, Mapping):
        raise ValueError(f"a scenario must be a mapping of keys to values, got {type(cfg).__name__}")
    kw = _take(cfg, _SCENARIO_KEYS, "scenario")
    heading = kw["start_heading_deg"]
    if heading is not None and not _finite(heading):
        raise ValueError(f"start_heading_deg must be a finite number of degrees (or absent), got "
                         f"{short_repr(heading)}")
    for key in ("name", "description"):
        if kw[key] is not None and not isinstance(kw[key], str):
            raise ValueError(f"scenario {key} must be text, got {short_repr(kw[key])}")
    return Scenario(
        name=str(kw["name"] or default_name), field=field_from_config(kw["field"], base_dir),
        start=kw["start"], goal=kw["goal"], bounds=kw["bounds"], time_limit=kw["time_limit"],
        start_heading=None if heading is None else math.radians(float(heading)),
        description=str(kw["description"]),
    )


def load_scenario_file(path: str | os.PathLike) -> Scenario:
    """Read a scenario from a YAML file (:func:`auv_current_env.io.read_yaml`: a regular file, ``yaml.SafeLoader``
    without aliases or duplicate keys)::

        name: cross-current
        description: 0.5 m/s across an 800 m leg
        field: {type: uniform, u: 0.0, v: 0.5}
        start: [-400, 0]
        goal: [400, 0]
        bounds: [-800, 800, -800, 800]
        time_limit: 1500
    """
    path = os.fspath(path)
    data = read_yaml(path, "scenario file")
    try:
        return scenario_from_dict(data, default_name=os.path.splitext(os.path.basename(path))[0],
                                  base_dir=os.path.dirname(os.path.abspath(path)))
    except ValueError as exc:
        raise ValueError(f"scenario file {short_repr(path)}: {exc}") from exc
    except (TypeError, OverflowError, RecursionError, ZeroDivisionError) as exc:
        # A value of a type or size no check above foresaw: still the file's fault, and still a ValueError.
        raise ValueError(f"scenario file {short_repr(path)}: a value of the wrong type or size "
                         f"({type(exc).__name__}: {short_repr(str(exc), 300)})") from exc
