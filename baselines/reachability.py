"""Whether the minimum-time solver reaches a scenario's goal: the ``accept`` predicate of the benchmark's random
scenarios.

``auv_current_env`` may not import ``baselines`` (layering), so a random factory that must skip unreachable draws
(``random-eddies-strong``, ``ocean-sample-random``) takes an ``accept`` predicate through the env's
``scenario_options``; :func:`solver_reachable` is that predicate::

    gym.make("auv_current_env/R2D4-v0", scenario="random-eddies-strong",
             scenario_options={"accept": solver_reachable})

It is a module-level function, so an env holding it pickles (by reference) and deep-copies.

``python -m baselines.reachability random-eddies-strong --seeds 0 200 --fly 40`` measures what
``docs/scenarios.md`` reports: the share of a random scenario's raw draws (the first draw of
``numpy.random.default_rng(seed)``, what ``reset(seed=seed)`` draws) the solver cannot reach, and the success
rates of ``pn`` and ``tracking`` on the first ``--fly`` accepted fields (:func:`baselines.evaluate.evaluate`).
"""

from __future__ import annotations

import argparse
from collections import Counter
from collections.abc import Sequence

import numpy as np

from auv_current_env.scenarios import DESIGN_SPEED, Scenario
from baselines.reference import reference_for

__all__ = ["solver_reachable", "REACHED", "unreachable_seeds", "main"]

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


def unreachable_seeds(scenario: str, seeds: Sequence[int], **options) -> list[int]:
    """The seeds whose raw draw of the random scenario ``scenario`` (``accept`` left out) :func:`solver_reachable`
    refuses; ``options`` are its ``scenario_options``."""
    from auv_current_env.scenarios import make_scenario

    return [int(s) for s in seeds
            if not solver_reachable(make_scenario(scenario, np.random.default_rng(int(s)), **options))]


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m baselines.reachability", description=__doc__.split("\n")[0])
    parser.add_argument("scenario", help="a random built-in scenario, e.g. random-eddies-strong")
    parser.add_argument("--seeds", nargs=2, type=int, default=(0, 200), metavar=("FIRST", "STOP"),
                        help="the raw draws of seeds FIRST..STOP-1 (default 0 200)")
    parser.add_argument("--fly", type=int, default=0, metavar="N",
                        help="also fly pn and tracking on N accepted fields (seeds FIRST..FIRST+N-1)")
    args = parser.parse_args(argv)
    seeds = range(*args.seeds)
    refused = unreachable_seeds(args.scenario, seeds)
    print(f"{args.scenario}: {len(refused)} of {len(seeds)} raw draws unreachable by the solver "
          f"({len(refused) / len(seeds):.1%}), seeds {refused}")
    if args.fly > 0:
        from baselines.evaluate import evaluate

        ev = evaluate(args.scenario, ["pn", "tracking"], episodes=args.fly, seed=args.seeds[0], progress=False,
                      env_kwargs={"scenario_options": {"accept": solver_reachable}})
        for policy in ("pn", "tracking"):
            runs = [e for e in ev.episodes if e.policy == policy]
            reached = [e for e in runs if e.success]
            ratio = np.mean([e.t_ratio for e in reached]) if reached else float("nan")
            print(f"{policy}: success {len(reached)} of {len(runs)} ({len(reached) / len(runs):.0%}), mean t/t* "
                  f"{ratio:.3f} over the fields it reaches; endings {dict(Counter(e.reason for e in runs))}")


if __name__ == "__main__":
    main()
