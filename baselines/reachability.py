"""Whether the minimum-time solver reaches a scenario's goal: the ``accept`` predicate of the benchmark's random
scenarios.

``auv_current_env`` may not import ``baselines`` (layering), so a random factory that must skip unreachable draws
(``random-eddies-strong``, ``ocean-sample-random``) takes an ``accept`` predicate through the env's
``scenario_options``; :func:`solver_reachable` is that predicate::

    gym.make("auv_current_env/R2D4-v0", scenario="random-eddies-strong",
             scenario_options={"accept": solver_reachable})

It is a module-level function, so an env holding it pickles (by reference) and deep-copies.
"""

from __future__ import annotations

import numpy as np

from auv_current_env.scenarios import DESIGN_SPEED, Scenario
from baselines.reference import reference_for

__all__ = ["solver_reachable", "REACHED"]

#: The solver statuses that come with a path to the goal in water (``"optimal"``, and ``"feasible"`` with land).
REACHED = ("optimal", "feasible")


def solver_reachable(scenario: Scenario) -> bool:
    """True when the minimum-time solver finds a path from the start to the goal within the time limit, inside
    the bounds (and, where the field marks land, in water).

    The solve is :func:`baselines.reference.reference_for` at the vehicle's design speed
    (:data:`~auv_current_env.scenarios.DESIGN_SPEED`, ``R2D4Params().design_speed``) with its default options:
    the same call, and the same cache, as the reference t* an evaluation divides by, so an accepted field always
    has a finite t*. With land, ``reference_for`` solves in the water of the field's mask (the land-aware
    stages: grid route, coast route). A path that leaves the bounds is refused, since the env ends an episode
    there. The solver searches up to its own horizon (1.05 x pure pursuit's arrival, else tracking's, else
    4 distance / U0), so "unreachable" means "not within that horizon".
    """
    sol = reference_for(scenario, DESIGN_SPEED)
    if sol.status not in REACHED or not sol.has_path or not np.isfinite(sol.time):
        return False
    if sol.time > scenario.time_limit:
        return False
    xmin, xmax, ymin, ymax = scenario.bounds
    return bool(np.all((sol.x >= xmin) & (sol.x <= xmax) & (sol.y >= ymin) & (sol.y <= ymax)))
