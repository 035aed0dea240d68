"""Named scenarios: a current field, a start, a goal, domain bounds and a time limit.

The built-in scenarios reproduce the seed paper's cases (section V) and add the ones a learning agent needs
(:mod:`~auv_current_env.scenarios.builtin` lists them). The paper gives neither the positions of its vortical
sources nor the start and goal of its vortex-pair and arbitrary-field cases. Their geometry here is a
reconstruction (documented on each factory) chosen so that the paper's findings hold: times near 518 s in case 1
(800 m at 1.544 m/s), and the gain of optimal guidance over PN growing from case 1 to case 3.

A scenario can also be described in a YAML file (see :func:`load_scenario_file`) and used wherever a scenario
name is accepted; this folder also ships such files (``harbour.yml``, ``island.yml``, ``ocean-harbour.yml``,
package data: ``importlib.resources.files("auv_current_env") / "scenarios" / "harbour.yml"``).

One module a concern, each importing only those before it:

* :mod:`~auv_current_env.scenarios.scenario`: :class:`Scenario`, :class:`ScenarioFactory`, :func:`land_check`,
  :data:`DESIGN_SPEED` (the data types every other module builds), :func:`draw_accepted` (a random factory's
  redraw until its ``accept`` predicate holds);
* :mod:`~auv_current_env.scenarios.random_eddies`: the ``random-eddies`` and ``random-eddies-strong`` scenarios;
* :mod:`~auv_current_env.scenarios.from_yaml`: fields and scenarios from plain data (YAML);
* :mod:`~auv_current_env.scenarios.builtin`: the paper's cases, the other built-ins and the registry
  :data:`SCENARIOS` with :func:`get_factory` and :func:`make_scenario` (which read YAML paths too).
"""

from auv_current_env.scenarios.builtin import (
    ARBITRARY_GOAL,
    ARBITRARY_START,
    OCEAN_SAMPLE,
    PAPER_TABLE_V,
    PAPER_TABLE_VI,
    SCENARIOS,
    VORTEX_PAIR_GOAL,
    VORTEX_PAIR_SOURCES,
    VORTEX_PAIR_START,
    arbitrary_field_analytic,
    get_factory,
    list_scenarios,
    make_scenario,
    vortex_pair_field,
)
from auv_current_env.scenarios.from_yaml import field_from_config, load_scenario_file, scenario_from_dict
from auv_current_env.scenarios.random_eddies import (
    RANDOM_EDDY_DIFFICULTY,
    STRONG_PEAK_RANGE,
    random_eddies,
    random_eddies_strong,
)
from auv_current_env.scenarios.scenario import (
    DESIGN_SPEED,
    MAX_DRAWS,
    Scenario,
    ScenarioFactory,
    draw_accepted,
    land_check,
)

__all__ = ["Scenario", "ScenarioFactory", "SCENARIOS", "make_scenario", "list_scenarios", "load_scenario_file",
           "scenario_from_dict", "field_from_config", "land_check", "DESIGN_SPEED",
           # the built-ins' constants and builders
           "get_factory", "ARBITRARY_GOAL", "ARBITRARY_START", "OCEAN_SAMPLE", "PAPER_TABLE_V", "PAPER_TABLE_VI",
           "VORTEX_PAIR_GOAL", "VORTEX_PAIR_SOURCES", "VORTEX_PAIR_START", "RANDOM_EDDY_DIFFICULTY",
           "arbitrary_field_analytic", "vortex_pair_field", "random_eddies",
           # the benchmark's random scenarios
           "random_eddies_strong", "STRONG_PEAK_RANGE", "MAX_DRAWS", "draw_accepted"]
