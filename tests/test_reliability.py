"""Reliability (issue 8): bad input, strong currents, unreachable goals, nothing lost, trust.

The bad-input table here is the one in ``docs/reliability.md``: every case names the parameter, the value and
what is allowed. Strong currents: the env stays finite, PN and tracking never produce a NaN heading or an
exception, the solver says ``unreachable`` where no path exists, and every hit it reports is re-integrated
here, independently of ``baselines.optimal``, with scipy. Property-based tests over random fields live in
``tests/test_fuzz.py``; the long soak in ``benchmarks/soak.py``.
"""

from __future__ import annotations

import ast
import json
import math
import os
import re
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from independent import reintegrate_miss
from scipy.integrate import solve_ivp

import auv_current_env  # noqa: F401  (registers the env ids)
import auv_current_env.currents as cur
from auv_current_env.env import AUVCurrentEnv
from auv_current_env.io import atomic_path, atomic_write_text
from auv_current_env.scenarios import Scenario, field_from_config, load_scenario_file, make_scenario
from auv_current_env.vector import AUVCurrentVectorEnv
from auv_current_env.vehicle import R2D4Params
from baselines import guidance
from baselines.evaluate import evaluate, run_episode, write_evaluation
from baselines.optimal import (
    pn_arrival_time,
    refine_extremal,
    solve_min_time,
    tracking_arrival_time,
    uniform_analytic,
)
from baselines.policies import (
    ModelPolicy,
    OptimalPolicy,
    OptimalReplanPolicy,
    PNPolicy,
    TrackingPolicy,
    make_policy,
)

ROOT = Path(__file__).resolve().parent.parent
U0 = 1.544
STILL = cur.UniformCurrent(0.0, 0.0)


def scenario(field, start=(-400.0, 0.0), goal=(400.0, 0.0), time_limit=1500.0, **kw):
    return Scenario("test", field, start, goal, (-800.0, 800.0, -800.0, 800.0), time_limit, **kw)


# ---------------------------------------------------------------------------------------------------------------
# Bad input: (id, call, pattern). The pattern names the parameter, the value and what is allowed.
# ---------------------------------------------------------------------------------------------------------------

def _env_step(action):
    env = AUVCurrentEnv(scenario="uniform")
    env.reset(seed=0)
    env.step(action)


def _vector_step(actions):
    venv = AUVCurrentVectorEnv(2, scenario="uniform")
    venv.reset(seed=0)
    venv.step(actions)


def _reset(options):
    AUVCurrentEnv(scenario="uniform").reset(seed=0, options=options)


def _on_land_goal():
    ocean = make_scenario("ocean-sample")  # land from the NetCDF file's NaN cells
    Scenario("x", ocean.field, ocean.start, (243.89, 1779.0), ocean.bounds, 100.0)


GRID = {"x": [0.0, 100.0, 200.0], "y": [0.0, 100.0], "u": [[0.0] * 3] * 2, "v": [[0.0] * 3] * 2}

BAD_INPUT = [
    # negative or zero speeds
    ("vehicle-speed-zero", lambda: R2D4Params(design_speed=0.0), r"design_speed must be > 0, got 0\.0"),
    ("env-vehicle-speed-negative", lambda: AUVCurrentEnv(vehicle={"design_speed": -1.5}),
     r"design_speed must be > 0, got -1\.5"),
    ("solver-speed-zero", lambda: solve_min_time(STILL, (0, 0), (100, 0), 0.0),
     r"speed must be a positive finite number \[m/s\], got 0\.0"),
    ("solver-speed-negative", lambda: solve_min_time(STILL, (0, 0), (100, 0), -1.0),
     r"speed must be a positive finite number \[m/s\], got -1\.0"),
    ("pn-arrival-speed-negative", lambda: pn_arrival_time(STILL, (0, 0), (100, 0), -1.0),
     r"speed must be a positive finite number \[m/s\], got -1\.0"),
    ("tracking-law-speed-zero", lambda: guidance.tracking_heading(0, 0, (0, 0), (1, 0), 0.1, 0.2, 0.0),
     r"speed must be positive and finite .* got 0\.0"),
    ("uniform-analytic-speed-zero", lambda: uniform_analytic((0, 0), (0, 0), (1, 0), 0.0),
     r"speed must be a positive finite number \[m/s\], got 0\.0"),
    ("shear-speed-zero", lambda: cur.shear_current(0.0, 100.0), r"speed must be a finite number > 0 m/s.*got 0\.0"),
    ("yaml-shear-speed-negative", lambda: field_from_config({"type": "shear", "speed": -1.0}),
     r"speed must be a finite number > 0 m/s.*got -1\.0"),
    ("vortex-speed-limit-negative", lambda: cur.VorticalSource(0, 0, 0, 10, speed_limit=-0.5),
     r"speed_limit must be a finite number > 0 m/s, got -0\.5"),
    # start equal to goal, start or goal outside the domain
    ("scenario-start-equals-goal", lambda: scenario(STILL, start=(10, 20), goal=(10, 20)),
     r"start and goal must differ, both are \(10\.0, 20\.0\)"),
    ("solver-start-equals-goal", lambda: solve_min_time(STILL, (5, 5), (5, 5), U0), r"start and goal must differ"),
    ("refine-start-equals-goal", lambda: refine_extremal(STILL, (5, 5), (5, 5), U0, 0.0, 10.0),
     r"start and goal must differ"),
    ("refine-heading-nan", lambda: refine_extremal(STILL, (0, 0), (100, 0), U0, math.nan, 10.0),
     r"initial_heading must be a finite number, got nan"),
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
    ("solver-goal-nan", lambda: solve_min_time(STILL, (0, 0), (math.nan, 0), U0),
     r"goal must be two finite numbers \(x, y\) in m, got \(nan, 0\)"),
    ("uniform-current-inf", lambda: cur.UniformCurrent(math.inf, 0.0), r"u must be a finite number, got inf"),
    ("linear-A-misshaped", lambda: cur.LinearCurrent(A=[1.0, 2.0, 3.0]),
     r"A must be a finite 2x2 matrix \[\[du/dx, du/dy\], \[dv/dx, dv/dy\]\] in 1/s, got \[1\.0, 2\.0, 3\.0\]"),
    ("tidal-mean-misshaped", lambda: cur.TidalCurrent(mean=(0.1,)),
     r"mean must be two finite numbers \(u, v\) in m/s, got \(0\.1,\)"),
    ("gridded-u-nan", lambda: cur.GriddedField([0, 1], [0, 1], [[0, math.nan], [0, 0]], [[0, 0], [0, 0]]),
     r"u must be finite everywhere .* 1 non-finite value\(s\), the first at index \(0, 1\)"),
    ("gridded-u-misshaped", lambda: cur.GriddedField([0, 1], [0, 1], np.zeros((2, 3)), np.zeros((2, 2))),
     r"u must be shaped \(ny, nx\) = \(2, 2\) to match the coordinates, got \(2, 3\)"),
    ("env-action-nan", lambda: _env_step(np.array([math.nan], np.float32)), r"action must be finite, got"),
    ("env-action-two-values", lambda: _env_step(np.zeros(2)),
     r"action must hold exactly one value \(shape \(1,\)\), got shape \(2,\)"),
    ("vector-actions-misshaped", lambda: _vector_step(np.zeros((3, 1))),
     r"actions must have shape \(2, 1\), got \(3, 1\)"),
    ("vector-actions-inf", lambda: _vector_step(np.array([[0.0], [math.inf]])),
     r"actions must be finite, got non-finite values at \[1\]"),
    ("reset-start-heading-nan", lambda: _reset({"start_heading": math.nan}),
     r"start_heading must be a finite number, got nan"),
    # grid coordinates not strictly increasing
    ("gridded-x-decreasing", lambda: cur.GriddedField([0, 2, 1], [0, 1], np.zeros((2, 3)), np.zeros((2, 3))),
     r"x must be strictly increasing, but x\[2\]=1\.0 does not exceed x\[1\]=2\.0"),
    ("gridded-y-repeated", lambda: cur.GriddedField([0, 1], [0, 0], np.zeros((2, 2)), np.zeros((2, 2))),
     r"y must be strictly increasing, but y\[1\]=0\.0 does not exceed y\[0\]=0\.0"),
    ("gridded-t-decreasing", lambda: cur.GriddedField([0, 1], [0, 1], np.zeros((2, 2, 2)), np.zeros((2, 2, 2)),
                                                      t=[10.0, 0.0]),
     r"t must be strictly increasing, but t\[1\]=0\.0 does not exceed t\[0\]=10\.0"),
    ("gridded-x-one-point", lambda: cur.GriddedField([0], [0, 1], np.zeros((2, 1)), np.zeros((2, 1))),
     r"x must be a 1-D array of at least 2 coordinate\(s\), got shape \(1,\)"),
    ("yaml-gridded-x-decreasing", lambda: field_from_config({**GRID, "type": "gridded", "x": [0, 200, 100]}),
     r"x must be strictly increasing, but x\[2\]=100\.0 does not exceed x\[1\]=200\.0"),
    ("yaml-gridded-x-text", lambda: field_from_config({**GRID, "type": "gridded", "x": "0 100 200"}),
     r"field 'gridded': x must be an array of numbers \(nested lists\), got '0 100 200'"),
    # unknown configuration keys, with the closest valid name
    ("env-option-typo", lambda: AUVCurrentEnv(goal_radus=3.0),
     r"unknown AUVCurrentEnv option 'goal_radus'; did you mean 'goal_radius'\? \(valid: scenario, "),
    ("env-vehicle-typo", lambda: AUVCurrentEnv(vehicle={"mas": 1000.0}),
     r"unknown vehicle parameter 'mas'; did you mean 'mass'\? \(valid: mass, "),
    ("env-autopilot-typo", lambda: AUVCurrentEnv(autopilot={"kpp": 1.0}),
     r"unknown autopilot gain 'kpp'; did you mean 'kp'\? \(valid: kp, ki, kd"),
    ("scenario-option-typo", lambda: make_scenario("double-gyre", amplitde=0.5),
     r"unknown option\(s\) \['amplitde'\] for scenario 'double-gyre'; did you mean 'amplitude'\? "
     r"\(allowed: amplitude, epsilon, period\)"),
    ("scenario-option-none-allowed", lambda: make_scenario("shear", h=50.0),
     r"unknown option\(s\) \['h'\] for scenario 'shear' \(allowed: none\)"),
    ("reset-option-unknown", lambda: _reset({"start_headin": 0.0}),
     r"unknown reset option\(s\) \['start_headin'\] \(allowed: 'start_heading'\)"),
    ("yaml-field-key-typo", lambda: field_from_config({"type": "vortical-source", "x0": 0, "y0": 0, "m": 0, "K": 1,
                                                       "speed_limt": 1.0}),
     r"unknown .*'speed_limt'; did you mean 'speed_limit'\? \((valid|allowed): x0, y0, m, K, speed_limit, "),
    ("yaml-field-type-typo", lambda: field_from_config({"type": "unifrom"}),
     r"unknown field type 'unifrom'; did you mean 'uniform'\? \((valid|known): uniform, linear, "),
    # unknown scenario or policy names
    ("scenario-name-typo", lambda: AUVCurrentEnv(scenario="vortex-pair3"),
     r"unknown scenario 'vortex-pair3'; did you mean 'vortex-pair-3'\? \(built-in: shear, "),
    ("policy-name-typo", lambda: make_policy("trackin"),
     r"unknown policy 'trackin'; did you mean 'tracking'\? \(known: pn, tracking, optimal, optimal-replan, "
     r"model:PATH\)"),
    ("policy-model-missing", lambda: make_policy("model:/no/such/model.zip"),
     r"model file '/no/such/model\.zip' does not exist"),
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
    ("env-goal-radius-zero", lambda: AUVCurrentEnv(goal_radius=0.0), r"goal_radius must be > 0, got 0\.0"),
    ("env-physics-dt-not-divisor", lambda: AUVCurrentEnv(control_period=1.0, physics_dt=0.3),
     r"control_period \(1 s\) must be a whole multiple of physics_dt \(0\.3 s\)"),
    ("env-current-patch-float", lambda: AUVCurrentEnv(current_patch=2.0),
     r"current_patch must be an integer k in \[0, 15\] \(k x k samples\), got 2\.0"),
    ("env-action-mode", lambda: AUVCurrentEnv(action_mode="throttle"),
     r"action_mode must be one of \('deflection', 'heading', 'heading-los'\), got 'throttle'"),
    ("vector-num-envs-zero", lambda: AUVCurrentVectorEnv(0), r"num_envs must be a positive integer, got 0"),
    ("tracking-max-correction", lambda: TrackingPolicy(max_correction=3.0),
     r"max_correction must lie in \[0, pi/2\] rad, got 3\.0"),
    ("replan-interval-text", lambda: OptimalReplanPolicy(replan_interval="30"),
     r"replan_interval must be a positive number of seconds, got '30'"),
    ("evaluate-episodes-zero", lambda: evaluate("uniform", ["pn"], episodes=0),
     r"episodes must be a positive integer, got 0"),
]


@pytest.mark.parametrize(("call", "pattern"), [c[1:] for c in BAD_INPUT], ids=[c[0] for c in BAD_INPUT])
def test_bad_input(call, pattern):
    with pytest.raises(ValueError, match=pattern):
        call()


def test_bad_input_ids_are_unique_and_documented():
    ids = [c[0] for c in BAD_INPUT]
    assert len(ids) == len(set(ids))
    table = (ROOT / "docs" / "reliability.md").read_text(encoding="utf-8")
    missing = [i for i in ids if f"test_bad_input[{i}]" not in table]
    assert not missing, f"docs/reliability.md does not list {missing}"


SCENARIO_YAML = """name: cross
field: {type: uniform, u: 0.0, v: 0.5}
start: [-400, 0]
goal: [400, 0]
bounds: [-800, 800, -800, 800]
time_limit: 1500
"""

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
    table = (ROOT / "docs" / "reliability.md").read_text(encoding="utf-8")
    missing = [c[0] for c in BAD_FILES if f"test_bad_scenario_file[{c[0]}]" not in table]
    assert not missing, f"docs/reliability.md does not list {missing}"


def test_scenario_file_that_is_not_utf8(tmp_path):
    path = tmp_path / "latin1.yml"
    path.write_bytes("name: caf\xe9\n".encode("latin-1"))
    with pytest.raises(ValueError, match=r"scenario file '.*latin1\.yml' is not UTF-8 text: invalid continuation"):
        load_scenario_file(path)


def test_scenario_path_that_is_a_folder(tmp_path):
    (tmp_path / "folder.yml").mkdir()
    with pytest.raises(ValueError, match=r"cannot read scenario file '.*folder\.yml': Is a directory"):
        make_scenario(str(tmp_path / "folder.yml"))


def test_netcdf_file_that_is_not_netcdf(tmp_path):
    path = tmp_path / "garbage.nc"
    path.write_text("not a netcdf file")
    with pytest.raises(ValueError, match=r"cannot open '.*garbage\.nc' as NetCDF"):
        cur.GriddedField.from_netcdf(path)


def test_model_files_that_are_not_models(tmp_path):
    (tmp_path / "model.zip").write_text("garbage")
    with pytest.raises(ValueError, match=r"cannot load '.*model\.zip' as a stable-baselines3 model"):
        ModelPolicy(tmp_path)
    (tmp_path / "config.json").write_text("{broken")
    with pytest.raises(ValueError, match=r"cannot read the model's run configuration '.*config\.json'"):
        ModelPolicy(tmp_path)
    (tmp_path / "config.json").write_text("[1, 2]")
    with pytest.raises(ValueError, match=r"run configuration '.*config\.json' must hold a JSON object, got list"):
        ModelPolicy(tmp_path)
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ValueError, match=r"model folder '.*empty' holds no best_model\.zip, final_model\.zip"):
        ModelPolicy(empty)


def _cli(argv, capsys):
    from baselines.cli import main

    try:
        code = main(argv)
    except SystemExit as exc:  # argparse usage errors
        code = exc.code
    return code, capsys.readouterr().err


CLI_BAD = [
    ("episodes-zero", ["evaluate", "--scenario", "uniform", "--episodes", "0"], 2,
     r"--episodes must be a positive integer, got 0"),
    ("episodes-text", ["evaluate", "--scenario", "uniform", "--episodes", "two"], 2,
     r"argument --episodes: invalid int value: 'two'"),
    ("seed-negative", ["solve", "--scenario", "random-eddies", "--seed", "-1"], 2,
     r"--seed must be a non-negative integer, got -1"),
    ("time-nan", ["plot-field", "--scenario", "double-gyre", "--time", "nan"], 2,
     r"--time must be a finite number of seconds, got nan"),
    ("method-unknown", ["solve", "--scenario", "uniform", "--method", "newton"], 2,
     r"argument --method: invalid choice: 'newton' \(choose from"),
    ("policies-empty", ["evaluate", "--scenario", "uniform", "--policies", ","], 2,
     r"--policies needs at least one policy name"),
    ("policy-typo", ["evaluate", "--scenario", "uniform", "--policies", "pm"], 2, r"did you mean 'pn'"),
    ("scenario-typo", ["solve", "--scenario", "unifrom"], 2, r"unknown scenario 'unifrom'; did you mean 'uniform'"),
    ("env-kwargs-typo", ["evaluate", "--scenario", "uniform", "--policies", "pn", "--env-kwargs", "goal_radus=3"],
     2, r"unknown AUVCurrentEnv option 'goal_radus'; did you mean 'goal_radius'"),
    ("env-kwargs-value", ["evaluate", "--scenario", "uniform", "--policies", "pn", "--env-kwargs",
                          "vehicle={'design_speed': 0}"], 2, r"design_speed must be > 0, got 0"),
    ("env-kwargs-no-equals", ["evaluate", "--scenario", "uniform", "--env-kwargs", "goal_radius"], 2,
     r"--env-kwargs entries must look like key=value, got 'goal_radius'"),
]


@pytest.mark.parametrize(("argv", "code", "pattern"), [c[1:] for c in CLI_BAD], ids=[c[0] for c in CLI_BAD])
def test_cli_bad_input(argv, code, pattern, capsys):
    got, err = _cli(argv, capsys)
    assert got == code
    assert re.search(pattern, err), err


def test_cli_out_is_checked_before_the_work(tmp_path, capsys, monkeypatch):
    import baselines.evaluate

    def never(*args, **kwargs):  # pragma: no cover - must not be reached
        raise AssertionError("the evaluation ran although --out cannot be written")

    monkeypatch.setattr(baselines.evaluate, "evaluate", never)
    a_file = tmp_path / "results"
    a_file.write_text("not a folder")
    code, err = _cli(["evaluate", "--scenario", "uniform", "--policies", "pn", "--out", str(a_file)], capsys)
    assert code == 2 and re.search(r"--out must be a folder, but '.*results' is a file", err)
    code, err = _cli(["plot-field", "--scenario", "uniform", "--out", str(tmp_path)], capsys)
    assert code == 2 and re.search(r"--out must be an image file, but '.*' is a folder", err)


def test_cli_write_errors_exit_1_with_a_message(tmp_path, capsys, monkeypatch):
    import auv_current_env.render as render

    def full(fig, path, dpi=120):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(render, "save_figure", full)
    code, err = _cli(["plot-field", "--scenario", "uniform", "--out", str(tmp_path / "f.png")], capsys)
    assert code == 1
    assert "auv-eval: error: [Errno 28] No space left on device" in err


def test_auv_train_rejects_bad_input_clearly(capsys):
    pytest.importorskip("stable_baselines3")
    from agents.train import main as train_main

    for argv, pattern in ((["--algo", "ppo", "--env", "auv_current_env/R2D4-v0", "--timesteps", "0"],
                           r"--timesteps must be a positive integer, got '0'"),
                          (["--algo", "ppo", "--env", "auv_current_env/R2D4-v0", "--seed", "-2"],
                           r"--seed must be a non-negative integer, got '-2'"),
                          (["--algo", "dqn"], r"argument --algo: invalid choice: 'dqn'")):
        with pytest.raises(SystemExit) as exc:
            train_main(argv)
        assert exc.value.code == 2
        assert re.search(pattern, capsys.readouterr().err)


# ---------------------------------------------------------------------------------------------------------------
# Strong currents: faster than the vehicle
# ---------------------------------------------------------------------------------------------------------------

STRONG_FIELDS = {
    "adverse-3": cur.UniformCurrent(-3.0, 0.0),
    "cross-3": cur.UniformCurrent(0.0, 3.0),
    "cross-20": cur.UniformCurrent(0.0, 20.0),
    "eddy-5": cur.VorticalSource(0.0, 30.0, 0.0, 60.0, speed_limit=5.0),
    "sink-4": cur.VorticalSource(0.0, 0.0, -200.0, 50.0, speed_limit=4.0),
    "rankine-6": cur.RankineVortex(0.0, -20.0, 400.0, 10.0),
    "strain-0.02": cur.LinearCurrent(A=((0.02, 0.0), (0.0, -0.02))),
    "rotation-0.5": cur.LinearCurrent(A=((0.0, 0.5), (-0.5, 0.0))),
    "eddies+jet": cur.UniformCurrent(0.0, 2.0) + cur.VorticalSource(-150, 0, 0, -80, speed_limit=2.5)
    + cur.VorticalSource(200, 50, 30, 90, speed_limit=3.0),
    "numpy-path-cross-3": cur.FunctionField(lambda x, y, t: (0.0 * x, 3.0 + 0.0 * y), steady=True),
}


def _assert_finite_info(info):
    for key in ("elapsed_time", "energy_kj", "distance_to_goal", "deflection", "heading"):
        assert math.isfinite(info[key]), key
    assert np.all(np.isfinite(info["current"])) and np.all(np.isfinite(info["position"]))


@pytest.mark.parametrize("mode", ["deflection", "heading", "heading-los"])
@pytest.mark.parametrize("name", list(STRONG_FIELDS))
def test_env_stays_physical_when_the_current_outruns_the_vehicle(name, mode):
    time_limit = 60.0 if name.startswith("numpy") else 600.0
    env = gym.make("auv_current_env/R2D4-v0", scenario=scenario(STRONG_FIELDS[name], time_limit=time_limit),
                   action_mode=mode, current_patch=2)
    rng = np.random.default_rng(1)
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    done, steps = False, 0
    while not done:
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
        steps += 1
        assert obs.dtype == np.float32 and np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
        assert math.isfinite(reward)
        _assert_finite_info(info)
        assert np.all(np.isfinite(env.unwrapped.state))
        done = terminated or truncated
    assert info["reason"] in ("goal", "left_domain", "time_limit")
    assert steps <= time_limit + 1


class _Recorder:
    """Wraps a policy; records every action it returns."""

    def __init__(self, policy):
        self.policy, self.actions = policy, []
        self.name, self.env_overrides = policy.name, policy.env_overrides

    def reset_options(self, scenario, params):
        return self.policy.reset_options(scenario, params)

    def reset(self, env):
        self.policy.reset(env)

    def act(self, obs, info):
        a = self.policy.act(obs, info)
        self.actions.append(np.asarray(a, dtype=float).copy())
        return a


@pytest.mark.parametrize("mode", ["deflection", "heading", "heading-los"])
@pytest.mark.parametrize("policy", [PNPolicy, TrackingPolicy])
@pytest.mark.parametrize("name", ["adverse-3", "cross-3", "cross-20", "eddy-5", "sink-4", "eddies+jet"])
def test_pn_and_tracking_degrade_gracefully(name, policy, mode):
    env = gym.make("auv_current_env/R2D4-v0", scenario=scenario(STRONG_FIELDS[name], time_limit=900.0),
                   action_mode=mode)
    rec = _Recorder(policy())
    result = run_episode(env, rec, seed=0)
    actions = np.array(rec.actions)
    assert actions.size and np.all(np.isfinite(actions)) and np.all(np.abs(actions) <= 1.0)
    for key, series in result.series.items():
        assert np.all(np.isfinite(series)), key
    assert result.reason in ("goal", "left_domain", "time_limit")


def test_guidance_laws_stay_finite_for_any_current():
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-500, 500, (2, 10_000))
    u, v = rng.uniform(-100, 100, (2, 10_000))  # up to 65 times the vehicle's speed
    psi = guidance.tracking_heading(x, y, (-400, 0), (400, 0), u, v, U0)
    assert np.all(np.isfinite(psi)) and np.all(np.abs(psi) <= np.pi)
    # saturated: the vehicle points straight into a cross current it cannot cancel
    assert guidance.tracking_heading(0.0, 0.0, (-400, 0), (400, 0), 0.0, 10.0, U0) == pytest.approx(-np.pi / 2)
    # on the goal itself the pursuit bearing is 0, never NaN
    assert guidance.pn_heading(400.0, 0.0, (400.0, 0.0)) == 0.0
    assert np.isfinite(guidance.tracking_heading(400.0, 0.0, (-400, 0), (400, 0), 5.0, -5.0, U0))


def test_kinematic_baselines_report_inf_in_a_current_they_cannot_beat():
    adverse = cur.UniformCurrent(-2.0, 0.0)
    assert pn_arrival_time(adverse, (-400, 0), (400, 0), U0) == math.inf
    assert tracking_arrival_time(adverse, (-400, 0), (400, 0), U0) == math.inf
    # a batch: the first start is downstream of the goal (never arrives), the second upstream (carried to it)
    times = pn_arrival_time(adverse, [(-400, 0), (800, 0)], (400, 0), U0)
    assert times[0] == math.inf and times[1] == pytest.approx(400 / (U0 + 2.0), rel=1e-6)


# A uniform current w = 2 m/s along +x: the vehicle (1.544 m/s) can only make good the directions within
# asin(U0 / w) = 50.55 deg of the current. Goals inside the cone are reachable (the fastest of uniform_analytic's
# two straight lines), goals outside are not.
CONE = math.degrees(math.asin(U0 / 2.0))


@pytest.mark.parametrize("angle", [52.0, 60.0, 90.0, 135.0, 180.0])
def test_solver_says_unreachable_outside_the_reachable_cone(angle):
    assert angle > CONE
    field = cur.UniformCurrent(2.0, 0.0)
    goal = (500 * math.cos(math.radians(angle)), 500 * math.sin(math.radians(angle)))
    assert uniform_analytic((2.0, 0.0), (0, 0), goal, U0) == ()
    sol = solve_min_time(field, (0.0, 0.0), goal, U0)
    assert sol.status == "unreachable"
    assert sol.time == math.inf and not sol.has_path and sol.candidates == ()
    assert math.isnan(sol.initial_heading)
    with pytest.raises(ValueError, match="no path"):
        sol.heading_at(0.0)


@pytest.mark.parametrize("angle", [0.0, 30.0, 45.0, 50.0])
def test_solver_hits_inside_the_cone_and_the_hit_is_real(angle):
    field = cur.UniformCurrent(2.0, 0.0)
    goal = (500 * math.cos(math.radians(angle)), 500 * math.sin(math.radians(angle)))
    sol = solve_min_time(field, (0.0, 0.0), goal, U0)
    assert sol.status == "optimal"
    fastest = min(a.time for a in uniform_analytic((2.0, 0.0), (0, 0), goal, U0))
    assert sol.time == pytest.approx(fastest, rel=1e-7)
    assert reintegrate_miss(field, (0.0, 0.0), goal, sol.initial_heading, sol.time, U0) < 1e-3


def test_solver_in_an_adverse_current_stronger_than_the_vehicle():
    sol = solve_min_time(cur.UniformCurrent(-2.0, 0.0), (-400, 0), (400, 0), U0)
    assert sol.status == "unreachable" and not sol.has_path
    assert sol.horizon_source == "distance"  # neither PN nor tracking arrived


@pytest.mark.parametrize("name", ["eddy-5", "sink-4", "eddies+jet", "rotation-0.5"])
def test_every_hit_in_a_strong_field_truly_hits(name):
    field = STRONG_FIELDS[name]
    start, goal = (-400.0, 0.0), (400.0, 0.0)
    with warnings.catch_warnings():
        # the first sweep of the 0.5 1/s rotation blows up (16 rad per step); it is swept again with a shorter
        # step, and the blown-up samples raise no overflow warning
        warnings.simplefilter("error", RuntimeWarning)
        sol = solve_min_time(field, start, goal, U0)
    assert sol.status in ("optimal", "unreachable")
    if sol.status == "unreachable":
        assert not sol.has_path and sol.candidates == ()
        return
    assert sol.has_path and np.all(np.isfinite(sol.x)) and np.all(np.isfinite(sol.y))
    for cand in sol.candidates[:4]:  # the reported path and a few others, all re-integrated independently
        assert reintegrate_miss(field, start, goal, cand.initial_heading, cand.time, U0) < 1e-3
    t_pn = pn_arrival_time(field, start, goal, U0)
    t_tr = tracking_arrival_time(field, start, goal, U0)
    for t_ref in (t_pn, t_tr):
        assert sol.time <= t_ref * (1 + 1e-6)


def test_solver_finds_the_path_pn_proves_exists_next_to_a_small_strong_core():
    # found by tests/test_fuzz.py in exploration mode (AUV_FUZZ_EXPLORE=1)
    core = cur.VorticalSource(150, 3, 3, -5, core_radius=3.30769) + cur.VorticalSource(148, 3, 3, -5,
                                                                                          core_radius=3.30769)
    start, goal = (0.0, 0.0), (150.0, 2.0)
    assert pn_arrival_time(core, start, goal, U0) == pytest.approx(118.5, abs=0.1)
    sol = solve_min_time(core, start, goal, U0)
    assert sol.status == "optimal"
    assert sol.time == pytest.approx(113.842, abs=0.01)
    assert reintegrate_miss(core, start, goal, sol.initial_heading, sol.time, U0) < 1e-3
    # The 0.5 deg sweep brackets the hit by a sign change of the miss between closest approaches only
    # ~3 m apart; the refinement now splits it (it used to require separation_tol = 3 m) ...
    assert sol.diagnostics["refine_rounds"] >= 1 and sol.diagnostics["sweep_retries"] == 0
    # ... and without refinement the search is repeated on a finer sweep, because PN proved a path exists.
    coarse = solve_min_time(core, start, goal, U0, refine_rounds=0)
    assert coarse.status == "optimal" and coarse.diagnostics["sweep_retries"] == 1
    assert coarse.time == pytest.approx(113.842, abs=0.01)
    # With a user horizon there is no reference to prove a path, so no retry: "not within that horizon".
    assert solve_min_time(core, start, goal, U0, refine_rounds=0, horizon=130.0).diagnostics["sweep_retries"] == 0


def _pursuit_arrival(field, start, goal, speed=U0) -> float:
    """Independent pure-pursuit arrival time: the kinematics written out here, DOP853 at rtol 1e-12, an event
    0.1 micrometre from the goal."""
    gx, gy = goal

    def rhs(t, z):
        dx, dy = gx - z[0], gy - z[1]
        r = math.hypot(dx, dy)
        u, v = field.velocity(np.array([z[0]]), np.array([z[1]]), t)
        return [speed * dx / r + float(u[0]), speed * dy / r + float(v[0])]

    def near(t, z):
        return math.hypot(z[0] - gx, z[1] - gy) - 1e-7

    near.terminal = True
    sol = solve_ivp(rhs, (0.0, 1e4), list(start), method="DOP853", rtol=1e-12, atol=1e-12, events=near)
    assert sol.status == 1
    return float(sol.t_events[0][0])


@pytest.mark.parametrize("case", ["goal-in-pair-core", "goal-at-pair-core-edge", "goal-in-core", "goal-in-core-2",
                                  "stalling-against-a-source"])
def test_pn_arrival_time_agrees_with_a_tight_integration_next_to_strong_cores(case):
    # Found by fuzzing: with the goal inside a small strong core the fixed RK4 step and the closed-form finish
    # (locally uniform current) made pn_arrival_time up to 14 ms (1.2e-4 relative) off. Now the step is limited
    # by the current's gradient and the closed form is used only where the current is locally uniform.
    pair = cur.VorticalSource(150, 3, 3, -5, core_radius=3.30769) + cur.VorticalSource(148, 3, 3, -5,
                                                                                          core_radius=3.30769)
    core = cur.VorticalSource(300, 0, 0, 7, core_radius=3.3)
    source = cur.VorticalSource(185, 0, 65.5, -70, core_radius=27.1906)
    field, start, goal, rel = {
        "goal-in-pair-core": (pair, (0.0, 0.0), (150.0, 2.0), 1e-6),
        "goal-at-pair-core-edge": (pair, (0.0, 0.0), (149.0, 3.5), 1e-6),
        "goal-in-core": (core, (0.0, 0.0), (301.0, 1.0), 1e-6),
        "goal-in-core-2": (core, (0.0, 0.0), (300.5, -1.5), 1e-6),
        # 3 % of the vehicle's speed made good against the source: position errors cost 30x in time
        "stalling-against-a-source": (source, (0.0, 0.0), (185.0, 0.0), 3e-6),
    }[case]
    assert pn_arrival_time(field, start, goal, U0) == pytest.approx(_pursuit_arrival(field, start, goal), rel=rel)


def test_compiled_integration_of_a_nan_state_fails_instead_of_hanging():
    # A NaN state (a NaN heading, or a field that answers NaN, e.g. a grid with outside="nan") made the compiled
    # DOP853's step NaN, and its step-size loop never ended. Run in a subprocess so a regression fails, not hangs.
    import subprocess
    import sys

    code = ("import numpy as np, auv_current_env.currents as cur\n"
            "from baselines.optimal import _dynamics\n"
            "dyn = _dynamics(cur.UniformCurrent(0.3, 0.0), 1.544, True)\n"
            "try:\n"
            "    dyn.integrate(np.zeros(2), np.array([np.nan]), np.array([10.0]), 0.0, 1e-9, 1e-9, False)\n"
            "except RuntimeError as error:\n"
            "    print('failed:', error)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert "failed: integration failed" in done.stdout


def test_policies_fly_an_unreachable_goal_without_exceptions():
    # The goal lies outside the reachable cone: the reference is "unreachable", OptimalPolicy falls back to
    # PN, and every policy ends the episode without reaching it and without NaN.
    field = cur.UniformCurrent(2.0, 0.0)
    sc = scenario(field, start=(-200.0, -300.0), goal=(-200.0, 300.0), time_limit=400.0)
    assert solve_min_time(field, sc.start, sc.goal, U0).status == "unreachable"
    env = gym.make("auv_current_env/R2D4-v0", scenario=sc, action_mode="heading")
    for policy in (PNPolicy(), TrackingPolicy(), OptimalPolicy(), OptimalReplanPolicy(replan_interval=50.0)):
        rec = _Recorder(policy)
        result = run_episode(env, rec, seed=0)
        assert not result.success and result.reason in ("left_domain", "time_limit")
        assert np.all(np.isfinite(np.array(rec.actions)))


def test_replanning_toward_an_unreachable_goal_retries_once_per_interval(monkeypatch):
    # A failed re-solve used to be retried at every control step (a full solve per step, ~40 s per episode).
    import baselines.policies as policies_module

    calls = []
    real = policies_module.solve_min_time

    def counting(*args, **kwargs):
        calls.append(kwargs.get("t0"))
        return real(*args, **kwargs)

    monkeypatch.setattr(policies_module, "solve_min_time", counting)
    sc = scenario(cur.UniformCurrent(2.0, 0.0), start=(-200.0, -300.0), goal=(-200.0, 300.0), time_limit=400.0)
    env = gym.make("auv_current_env/R2D4-v0", scenario=sc, action_mode="heading")
    result = run_episode(env, OptimalReplanPolicy(replan_interval=100.0), seed=0)
    assert result.reason in ("left_domain", "time_limit")
    assert 1 <= len(calls) <= math.ceil(result.time / 100.0)


# ---------------------------------------------------------------------------------------------------------------
# Nothing lost: writes are atomic
# ---------------------------------------------------------------------------------------------------------------

def test_a_failing_write_leaves_the_old_file_intact(tmp_path):
    target = tmp_path / "results.json"
    atomic_write_text(target, '{"good": true}')
    with pytest.raises(RuntimeError, match="crash"), atomic_path(target) as tmp:
        tmp.write_text('{"half')
        raise RuntimeError("crash mid-write")
    assert target.read_text() == '{"good": true}'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.json"]  # no temporary left behind


def test_a_failing_rename_leaves_the_old_file_intact(tmp_path, monkeypatch):
    import auv_current_env.io as io_module

    target = tmp_path / "report.md"
    atomic_write_text(target, "old report")

    def broken_replace(src, dst):
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(io_module.os, "replace", broken_replace)
    with pytest.raises(OSError, match="Input/output"):
        atomic_write_text(target, "new report")
    assert target.read_text() == "old report"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.md"]


def test_atomic_writes_get_the_usual_permissions(tmp_path):
    umask = os.umask(0o022)
    os.umask(umask)
    atomic_write_text(tmp_path / "a.txt", "x")
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o666 & ~umask


def test_a_failing_evaluation_write_keeps_the_previous_results(tmp_path, monkeypatch):
    import baselines.evaluate as ev_module

    ev = evaluate("uniform", ["pn"], episodes=1, with_reference=False, progress=False)
    write_evaluation(ev, tmp_path, plots=False)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert set(before) == {"episodes.csv", "evaluation.json", "timings.json"}

    def broken(obj):
        raise RuntimeError("killed while serialising")

    monkeypatch.setattr(ev_module, "json_ready", broken)
    with pytest.raises(RuntimeError, match="killed"):
        write_evaluation(ev, tmp_path, plots=False)
    after = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert after == before  # evaluation.json as it was, no temporary left


def _calls(path: Path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            yield node


@pytest.mark.parametrize("module", ["baselines/evaluate.py", "baselines/paper.py", "baselines/cli.py",
                                    "auv_current_env/render.py", "agents/train.py", "agents/callbacks.py",
                                    "agents/export.py"])
def test_result_writers_go_through_the_atomic_helpers(module):
    """No plain writes of results: files are written by auv_current_env.io or render.save_figure (whose own
    ``savefig`` goes to a temporary file it renames)."""
    plain = []
    for call in _calls(ROOT / module):
        f = call.func
        name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
        if name in ("write_text", "write_bytes", "to_csv") or (name == "dump" and "json" in ast.unparse(f)):
            plain.append((name, call.lineno))
        if name == "open" and len(call.args) > 1 and isinstance(call.args[1], ast.Constant) \
                and any(c in str(call.args[1].value) for c in "wax"):
            plain.append((name, call.lineno))
        if name == "savefig" and module != "auv_current_env/render.py":
            plain.append((name, call.lineno))
    assert not plain, f"{module}: plain writes at {plain}"


def test_soak_benchmark_runs():
    """benchmarks/soak.py (not CI: a million steps) in miniature, so it cannot rot."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("soak", ROOT / "benchmarks" / "soak.py")
    soak = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(soak)
    results = soak.soak(steps=2000, resets=20, vector_envs=4, vector_steps=40, checkpoints=4)
    assert [r["phase"] for r in results] == ["steps", "resets", "vector"]
    for r in results:
        assert len(r["marks"]) == 4 and math.isfinite(r["drift"]) and math.isfinite(r["traced_growth_kib"])
    assert "| steps | 2,000 steps" in soak.report(results, soak._verdicts(results, 256.0, 1.25))


def test_sigkill_resume_is_tested_by_the_training_suite():
    source = (ROOT / "tests" / "test_agents.py").read_text(encoding="utf-8")
    assert "def test_sigkill_leaves_a_loadable_last_checkpoint_that_resumes" in source
    assert "signal.SIGKILL" in source


# ---------------------------------------------------------------------------------------------------------------
# Trust: YAML only through safe_load; loading a model unpickles code and says so
# ---------------------------------------------------------------------------------------------------------------

def _python_files():
    for folder in ("auv_current_env", "baselines", "agents", "benchmarks", "scripts", "tests"):
        yield from sorted((ROOT / folder).rglob("*.py"))


def test_yaml_is_read_with_safe_load_only():
    unsafe = []
    for path in _python_files():
        for call in _calls(path):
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


def test_auv_eval_help_says_to_load_only_trusted_models(capsys):
    from baselines.cli import build_parser

    assert "load only files you trust" in build_parser().format_help()
    from baselines.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["evaluate", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "model:PATH unpickles code: load only files you trust" in " ".join(out.split())


def test_auv_train_help_says_to_load_only_trusted_checkpoints():
    pytest.importorskip("stable_baselines3")
    from agents.train import build_parser

    text = " ".join(build_parser().format_help().split())
    assert "unpickles code: resume only run folders you trust" in text


def test_docs_say_to_load_only_trusted_files():
    for doc in ("README.md", "docs/reliability.md"):
        text = " ".join((ROOT / doc).read_text(encoding="utf-8").split())
        assert "only files you trust" in text, doc
    assert "load only files you trust" in " ".join(ModelPolicy.__doc__.split())


def test_evaluation_json_is_standard_json(tmp_path):
    # An unreachable reference (time inf) must not produce the non-standard tokens Infinity / NaN.
    field = cur.UniformCurrent(2.0, 0.0)
    sc = scenario(field, start=(-200.0, -300.0), goal=(-200.0, 300.0), time_limit=200.0)
    ev = evaluate(sc, ["pn"], episodes=1, progress=False)
    write_evaluation(ev, tmp_path, plots=False)
    text = (tmp_path / "evaluation.json").read_text()
    assert "Infinity" not in text and "NaN" not in text
    data = json.loads(text)
    assert data["references"]["0"]["status"] == "unreachable"
