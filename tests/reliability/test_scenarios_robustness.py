"""Scenarios and scenario files under bad input (``auv_current_env.scenarios``, read through ``auv_current_env.io``):
every refusal names the parameter or key, the value and what is allowed (the tables in ``docs/reliability.md``);
YAML is read only with the safe loader, and Python tags never run.

Moved from ``tests/test_reliability.py`` (issue 8), which was organised by the issue, not by module.
"""

from __future__ import annotations

import ast
import math

import numpy as np
import pytest
from conftest import U0

import auv_current_env  # noqa: F401  (registers the env ids)
import auv_current_env.currents as cur
from auv_current_env.env import AUVCurrentEnv
from auv_current_env.scenarios import Scenario, field_from_config, load_scenario_file, make_scenario

from .common import (
    GRID,
    ROOT,
    SCENARIO_YAML,
    STILL,
    assert_cases_documented,
    bad_input_tests,
    calls,
    python_files,
    scenario,
)


def _on_land_goal():
    ocean = make_scenario("ocean-sample")  # land from the NetCDF file's NaN cells
    Scenario("x", ocean.field, ocean.start, (243.89, 1779.0), ocean.bounds, 100.0)


BAD_INPUT = [
    ("yaml-shear-speed-negative", lambda: field_from_config({"type": "shear", "speed": -1.0}),
     r"speed must be a finite number > 0 m/s.*got -1\.0"),
    # start equal to goal, start or goal outside the domain
    ("scenario-start-equals-goal", lambda: scenario(STILL, start=(10, 20), goal=(10, 20)),
     r"start and goal must differ, both are \(10\.0, 20\.0\)"),
    ("scenario-goal-outside", lambda: scenario(STILL, goal=(900, 0)),
     r"goal \(900\.0, 0\.0\) lies outside the domain bounds \(-800\.0, 800\.0, -800\.0, 800\.0\)"),
    ("scenario-start-outside", lambda: scenario(STILL, start=(0, -801)),
     r"start \(0\.0, -801\.0\) lies outside the domain bounds"),
    ("scenario-goal-on-land", lambda: _on_land_goal(), r"goal \(243\.89, 1779\.0\) lies on land"),
    # non-finite or mis-shaped arrays
    ("scenario-start-nan", lambda: scenario(STILL, start=(math.nan, 0)),
     r"start must be two finite numbers \(x, y\) in metres, got \(nan, 0\)"),
    ("scenario-start-three-numbers", lambda: scenario(STILL, start=(1, 2, 3)),
     r"start must be two finite numbers \(x, y\) in metres, got \(1, 2, 3\)"),
    ("scenario-start-not-numbers", lambda: scenario(STILL, start="ab"),
     r"start must be two finite numbers \(x, y\) in metres, got 'ab'"),
    ("scenario-bounds-inverted", lambda: Scenario("x", STILL, (0, 0), (1, 1), (5, -5, -5, 5), 10),
     r"bounds must be four finite numbers \(xmin, xmax, ymin, ymax\) with xmin < xmax .*got \(5, -5, -5, 5\)"),
    ("scenario-bounds-three-numbers", lambda: Scenario("x", STILL, (0, 0), (1, 1), (-5, 5, -5), 10),
     r"bounds must be four finite numbers"),
    ("scenario-time-limit-inf", lambda: scenario(STILL, time_limit=math.inf),
     r"time_limit must be a positive number of seconds, got inf"),
    ("scenario-time-limit-bool", lambda: scenario(STILL, time_limit=True),
     r"time_limit must be a positive number of seconds, got True"),
    ("scenario-start-heading-text", lambda: scenario(STILL, start_heading="north"),
     r"start_heading must be finite \(radians\) or None, got 'north'"),
    ("linear-A-misshaped", lambda: cur.LinearCurrent(A=[1.0, 2.0, 3.0]),
     r"A must be a finite 2x2 matrix \[\[du/dx, du/dy\], \[dv/dx, dv/dy\]\] in 1/s, got \[1\.0, 2\.0, 3\.0\]"),
    ("yaml-gridded-x-decreasing", lambda: field_from_config({**GRID, "type": "gridded", "x": [0, 200, 100]}),
     r"x must be strictly increasing, but x\[2\]=100\.0 does not exceed x\[1\]=200\.0"),
    ("yaml-gridded-x-text", lambda: field_from_config({**GRID, "type": "gridded", "x": "0 100 200"}),
     r"field 'gridded': x must be an array of numbers \(nested lists\), got '0 100 200'"),
    ("scenario-option-typo", lambda: make_scenario("double-gyre", amplitde=0.5),
     r"unknown option\(s\) \['amplitde'\] for scenario 'double-gyre'; did you mean 'amplitude'\? "
     r"\(allowed: amplitude, epsilon, period\)"),
    ("scenario-option-none-allowed", lambda: make_scenario("shear", h=50.0),
     r"unknown option\(s\) \['h'\] for scenario 'shear' \(allowed: none\)"),
    ("yaml-field-key-typo", lambda: field_from_config({"type": "vortical-source", "x0": 0, "y0": 0, "m": 0, "K": 1,
                                                       "speed_limt": 1.0}),
     r"unknown .*'speed_limt'; did you mean 'speed_limit'\? \((valid|allowed): x0, y0, m, K, speed_limit, "),
    ("yaml-field-type-typo", lambda: field_from_config({"type": "unifrom"}),
     r"unknown field type 'unifrom'; did you mean 'uniform'\? \((valid|known): uniform, linear, "),
    # unknown scenario or policy names
    ("scenario-name-typo", lambda: AUVCurrentEnv(scenario="vortex-pair3"),
     r"unknown scenario 'vortex-pair3'; did you mean 'vortex-pair-3'\? \(built-in: shear, "),
    ("scenario-file-missing", lambda: make_scenario("no/such/file.yml"),
     r"scenario file 'no/such/file\.yml' does not exist"),
    # ranges of scenario, env and policy options
    ("random-eddies-difficulty-list", lambda: make_scenario("random-eddies", np.random.default_rng(0),
                                                           difficulty=[0.5]),
     r"difficulty must be in \(0, 1\) \(peak current / vehicle speed\), got \[0\.5\]"),
    ("random-eddies-difficulty-name", lambda: make_scenario("random-eddies", np.random.default_rng(0),
                                                           difficulty="extreme"),
     r"difficulty must be one of \['easy', 'hard', 'medium'\] or a number in \(0, 1\), got 'extreme'"),
    ("arbitrary-resolution-zero", lambda: make_scenario("arbitrary", resolution=0),
     r"resolution must be a grid spacing in metres within \[1, 600\], got 0"),
    ("double-gyre-period-zero", lambda: make_scenario("double-gyre", period=0),
     r"period must be a positive finite number of seconds, got 0"),
]


test_bad_input, test_bad_input_ids_are_unique_and_documented = bad_input_tests(BAD_INPUT)


BAD_FILES = [
    ("yaml-syntax", "name: [unclosed\n", r"scenario file '.*bad\.yml' is not valid YAML"),
    ("yaml-tab-indent", "name: a\n\tfield: 1\n",
     r"is not valid YAML: while scanning for the next token\nfound character '\\t' that cannot start any token"),
    ("yaml-list", "- a\n- b\n", r"scenario file '.*': a scenario must be a mapping of keys to values, got list"),
    ("yaml-empty", "", r"a scenario must be a mapping of keys to values, got NoneType"),
    ("yaml-key-typo", SCENARIO_YAML.replace("time_limit", "time_limt"),
     r"unknown .*'time_limt'; did you mean 'time_limit'\? \((valid|allowed): name, description, field, "),
    ("yaml-missing-key", SCENARIO_YAML.replace("time_limit: 1500\n", ""), r"scenario needs key\(s\) \['time_limit'\]"),
    ("yaml-heading-text", SCENARIO_YAML + "start_heading_deg: north\n",
     r"start_heading_deg must be a finite number of degrees \(or absent\), got 'north'"),
    ("yaml-start-equals-goal", SCENARIO_YAML.replace("goal: [400, 0]", "goal: [-400, 0]"),
     r"start and goal must differ, both are \(-400\.0, 0\.0\)"),
    ("yaml-goal-outside", SCENARIO_YAML.replace("goal: [400, 0]", "goal: [4000, 0]"),
     r"goal \(4000\.0, 0\.0\) lies outside the domain bounds"),
]


@pytest.mark.parametrize(("text", "pattern"), [c[1:] for c in BAD_FILES], ids=[c[0] for c in BAD_FILES])
def test_bad_scenario_file(tmp_path, text, pattern):
    path = tmp_path / "bad.yml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ValueError, match=pattern):
        load_scenario_file(path)


def test_bad_file_ids_are_documented():
    assert_cases_documented(BAD_FILES, "test_bad_scenario_file")


def test_numbers_yaml_1_1_leaves_as_text_are_read_as_yaml_1_2_reads_them(tmp_path):
    # PyYAML reads YAML 1.1, where a float needs a dot and a signed exponent: ``1e3`` and ``1.5e3`` arrive as text.
    # The number keys read them as YAML 1.2 does; booleans are still refused, words and overflows still text.
    text = (SCENARIO_YAML.replace("time_limit: 1500", "time_limit: 1.5e3")
            .replace("start: [-400, 0]", "start: [-4e2, 0]")
            .replace("field: {type: uniform, u: 0.0, v: 0.5}", "field: {type: shear, h: 1e3}"))
    path = tmp_path / "exponents.yml"
    path.write_text(text, encoding="utf-8")
    loaded = load_scenario_file(path)
    assert loaded.time_limit == 1500.0 and loaded.start.tolist() == [-400.0, 0.0]
    np.testing.assert_array_equal(loaded.field.A, cur.shear_current(U0, 1000.0).A)
    assert field_from_config({"type": "shear", "h": "1e3"}).A.tolist() == field_from_config(
        {"type": "shear", "h": 1000.0}).A.tolist()
    assert field_from_config({"type": "tidal", "mean": ["1e-1", 0]}).mean == (0.1, 0.0)
    for value, message in ((True, "got the boolean True"), ("north", "got 'north'"), ("1e999", "got '1e999'")):
        with pytest.raises(ValueError, match=message):
            field_from_config({"type": "uniform", "u": value})


def test_scenario_file_that_is_not_utf8(tmp_path):
    path = tmp_path / "latin1.yml"
    path.write_bytes("name: caf\xe9\n".encode("latin-1"))
    with pytest.raises(ValueError, match=r"scenario file '.*latin1\.yml' is not UTF-8 text: invalid continuation"):
        load_scenario_file(path)


def test_scenario_path_that_is_a_folder(tmp_path):
    (tmp_path / "folder.yml").mkdir()
    with pytest.raises(ValueError, match=r"cannot read scenario file '.*folder\.yml': Is a directory"):
        make_scenario(str(tmp_path / "folder.yml"))


def test_yaml_is_read_with_safe_load_only():
    unsafe = []
    for path in python_files():
        for call in calls(path):
            f = call.func
            if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) and f.value.id == "yaml" \
                    and f.attr in ("load", "load_all", "full_load", "full_load_all", "unsafe_load",
                                   "unsafe_load_all"):
                unsafe.append(f"{path.relative_to(ROOT)}:{call.lineno} yaml.{f.attr}")
            if any(k.arg == "Loader" for k in call.keywords):
                unsafe.append(f"{path.relative_to(ROOT)}:{call.lineno} Loader=")
    assert not unsafe, unsafe


def test_yaml_python_tags_are_refused_and_never_run(tmp_path):
    marker = tmp_path / "pwned"
    payload = f"!!python/object/apply:os.system ['touch {marker}']\n"
    for text in (payload, SCENARIO_YAML + f"description: {payload}"):
        path = tmp_path / "evil.yml"
        path.write_text(text)
        with pytest.raises(ValueError, match=r"is not valid YAML: could not determine a constructor for the tag "
                                             r"'tag:yaml\.org,2002:python/object/apply:os\.system'"):
            load_scenario_file(path)
    pytest.importorskip("stable_baselines3")
    from agents.config import load_hyperparams

    path = tmp_path / "evil-hyperparams.yml"
    path.write_text(payload)
    with pytest.raises(ValueError, match="not valid YAML"):
        load_hyperparams(path)
    assert not marker.exists()
