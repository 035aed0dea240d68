"""The ``random-eddies`` scenario: a new field of Lamb-Oseen eddies, start and goal at every reset.

Every draw comes from the ``numpy.random.Generator`` passed in (the env's ``np_random``), so a seed fixes the
scenario. The current is scaled so it is everywhere slower than the vehicle's :data:`DESIGN_SPEED`, which makes
the goal reachable.
"""

from __future__ import annotations

import math

import numpy as np

from auv_current_env import currents as cur
from auv_current_env.checks import is_real
from auv_current_env.scenarios.scenario import DESIGN_SPEED, Scenario

__all__ = ["RANDOM_EDDY_DIFFICULTY", "random_eddies"]

RANDOM_EDDY_DIFFICULTY = {"easy": 0.45, "medium": 0.7, "hard": 0.9}


def random_eddies(rng: np.random.Generator, difficulty: str | float = "medium", n_eddies: int | None = None,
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
        fraction = float(difficulty) if is_real(difficulty) else math.nan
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
