"""The two reproducibility rules (baselines.reproducibility, docs/architecture.md "Reproducibility"): fingerprints
that hold on any machine, the cross-machine comparison of score rows, and bits on one machine."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from auv_current_env.currents import FunctionField
from auv_current_env.scenarios import SCENARIOS
from baselines import benchmark as bm
from baselines.reference import FINGERPRINT_RESOLUTION, field_fingerprint
from baselines.reproducibility import (
    CROSS_MACHINE_RTOL,
    FLOAT64_POLICY,
    LEARNED_POLICY,
    RowComparison,
    compare_rows,
    relative_deviation,
)

# numpy's SVML kernels (taken on AVX-512 CPUs) are within 4 ULP of libm's results (numpy pull request #19478).
SVML_ULP = 4


def _scenario(name):
    factory = SCENARIOS[name]
    return factory(np.random.default_rng(0)) if factory.randomized else factory()


def _perturbed(scenario, ulps: int, seed: int, offset: float = 0.0):
    """``scenario`` with every velocity and gradient value moved by up to ``ulps`` units in the last place (random
    per value, as another CPU's code path moves them) and the velocity by ``offset`` [m/s]."""
    rng = np.random.default_rng(seed)

    def nudge(arr):
        arr = np.asarray(arr, dtype=float)
        steps = rng.integers(-ulps, ulps + 1, arr.shape)
        return arr + steps * np.spacing(arr)

    field = scenario.field

    def velocity(x, y, t):
        return tuple(nudge(c) + offset for c in field.velocity(x, y, t))

    def gradient(x, y, t):
        return tuple(nudge(c) for c in field.gradient(x, y, t))

    return dataclasses.replace(scenario, field=FunctionField(velocity, gradient, steady=False))


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_a_fingerprint_holds_when_the_last_bits_of_the_field_move(name):
    """Every built-in scenario's fingerprint is unchanged when each sampled value moves by up to SVML's 4 ULP,
    and changes when the current changes by 1e-7 m/s (100 x the resolution) or the goal moves by 1 mm."""
    scenario = _scenario(name)
    today = field_fingerprint(scenario)
    assert len(today) == 64
    for seed in range(3):
        assert field_fingerprint(_perturbed(scenario, SVML_ULP, seed)) == today
    assert field_fingerprint(_perturbed(scenario, 0, 0, offset=100 * FINGERPRINT_RESOLUTION["velocity"])) != today
    moved = dataclasses.replace(scenario, goal=scenario.goal + np.array([1e-3, 0.0]))
    assert field_fingerprint(moved) != today


def test_a_fingerprint_marks_land_and_tells_land_from_water():
    """NaN (land) hashes as itself, whatever its bit pattern, and differs from any water value."""
    base = _scenario("uniform")

    def field_with(value):
        def velocity(x, y, t):
            u = np.where(x > 0, value, 0.3)
            return u, np.zeros_like(u)
        return dataclasses.replace(base, field=FunctionField(velocity, steady=True))

    nan_a = field_with(np.nan)
    nan_b = field_with(-np.float64(np.nan))   # another NaN bit pattern
    assert field_fingerprint(nan_a) == field_fingerprint(nan_b)
    assert field_fingerprint(nan_a) != field_fingerprint(field_with(0.0))


def test_relative_deviation_is_the_closed_form():
    assert relative_deviation(2.0, 2.0) == 0.0
    assert relative_deviation(100.0, 100.0001) == pytest.approx(1e-4 / 100.0001, rel=1e-12)
    assert relative_deviation(-1.0, 1.0) == 2.0
    assert relative_deviation(0.0, 0.0) == 0.0
    assert relative_deviation(math.inf, math.inf) == 0.0
    assert relative_deviation(math.nan, math.nan) == 0.0
    assert relative_deviation(math.inf, 1.0) == math.inf
    assert relative_deviation(None, 1.0) == math.inf
    assert relative_deviation(None, None) == 0.0
    assert relative_deviation(True, 1.0) == math.inf


def _row(seed=0, **kw):
    return {"seed": seed, "success": True, "reason": "goal", "time": 500.0, "t_star": 490.0,
            "t_ratio": 500.0 / 490.0, "energy_kj": 99.2, "final_miss": 4.9, **kw}


def test_rows_agree_within_the_tolerance_and_differ_beyond_it():
    ok = compare_rows([_row(), _row(1)], [_row(time=500.0 * (1 + 0.5 * CROSS_MACHINE_RTOL)), _row(1)])
    assert ok.ok and ok.rows == 2
    assert ok.largest["time"] == pytest.approx(0.5 * CROSS_MACHINE_RTOL / (1 + 0.5 * CROSS_MACHINE_RTOL), rel=1e-6)
    assert ok.largest["t_ratio"] == 0.0
    bad = compare_rows([_row()], [_row(time=500.0 * (1 + 2 * CROSS_MACHINE_RTOL))], label="pn")
    assert not bad.ok and bad.problems[0].startswith("pn, seed 0: time 500.0 expected")
    assert "the tolerance of a float64 policy" in bad.problems[0]


def test_a_learned_policy_s_rows_have_the_looser_tolerance_but_not_for_t_star():
    moved = _row(time=500.0 * (1 + 0.5 * LEARNED_POLICY.rtol), final_miss=4.9 + 0.5 * LEARNED_POLICY.final_miss)
    assert not compare_rows([_row()], [moved]).ok
    result = compare_rows([_row()], [moved], LEARNED_POLICY)
    assert result.ok
    assert result.largest["final_miss"] == pytest.approx(0.5 * LEARNED_POLICY.final_miss)   # metres
    far = _row(final_miss=4.9 + 2 * LEARNED_POLICY.final_miss)
    assert not compare_rows([_row()], [far], LEARNED_POLICY).ok
    t_star = _row(t_star=490.0 * (1 + 10 * CROSS_MACHINE_RTOL))
    assert not compare_rows([_row()], [t_star], LEARNED_POLICY).ok   # the solver's, not the policy's


def test_merged_comparisons_keep_every_problem_and_the_largest_deviations():
    a = compare_rows([_row()], [_row(time=500.0 * (1 + 1e-9))], label="a")
    b = compare_rows([_row()], [_row(reason="land", energy_kj=99.2 * (1 + 1e-8))], label="b")
    merged = RowComparison.merge([a, b], FLOAT64_POLICY)
    assert merged.rows == 2 and merged.problems == b.problems
    assert merged.largest["time"] == a.largest["time"] and merged.largest["energy_kj"] == b.largest["energy_kj"]


@pytest.mark.parametrize(("change", "words"), [
    ({"success": False}, "success True expected, False flown"),
    ({"reason": "timeout"}, "reason 'goal' expected"),
    ({"seed": 7}, "seed 0 expected, 7 flown"),
    ({"t_ratio": math.inf}, "t_ratio"),
    ({"extra": 1}, "keys ['extra'] in only one"),
])
def test_rows_that_differ_in_outcome_never_agree(change, words):
    result = compare_rows([_row()], [_row(**change)])
    assert not result.ok
    assert any(words in p for p in result.problems), result.problems


def test_a_missing_row_is_a_difference():
    result = compare_rows([_row(), _row(1)], [_row()])
    assert not result.ok and "2 rows expected, 1 flown" in result.problems[0]


def test_a_shipped_model_flown_twice_on_one_machine_gives_the_same_bits():
    """The same-machine rule: the same seeded episodes, twice in one process, to the last bit."""
    from baselines.model_policy import ModelPolicy

    task = bm.TASKS["random-eddies"]
    shipped = json.loads((bm.shipped_scores(task) / "dagger-s0.json").read_text())
    root = bm.shipped_scores(task).parent.parent.parent

    def fly():
        policy = ModelPolicy(root / shipped["model"])
        ev = bm.fly(task, [policy, "pn"], fields=2, progress=False)
        return [bm.score_rows(ev, name) for name in (policy.name, "pn")]

    first, second = fly(), fly()
    assert len(first[0]) == len(first[1]) == 2
    assert json.dumps(first) == json.dumps(second)     # repr of every float: the bits


def test_a_run_with_a_fingerprint_of_the_older_form_is_told_it_is_not_checked(tmp_path):
    """A run folder that records a 40-digit (SHA-1 of float bits) fingerprint: scored with a warning that says
    the scenario was not checked, not with one that claims another field."""
    import shutil
    import warnings

    from auv_current_env.scenarios import make_scenario
    from auv_current_env.vehicle import R2D4Params
    from baselines.model_policy import ModelPolicy

    folder = tmp_path / "run"
    shutil.copytree(bm.shipped_scores(bm.TASKS["vortex-pair-3"]).parent.parent.parent / "agents" / "pretrained"
                    / "vortex-pair-3", folder)
    config = json.loads((folder / "config.json").read_text())
    assert len(config["scenario_fingerprint"]) == 64
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert ModelPolicy(folder).check_scenario(make_scenario("vortex-pair-3")) is True
    config["scenario_fingerprint"] = "4732dbcb65a30db3d95e7cc071dcd989497f8e14"
    (folder / "config.json").write_text(json.dumps(config))
    policy = ModelPolicy(folder)
    with pytest.warns(UserWarning, match=r"fingerprint of another form \(4732dbcb65a3\.\.\., 40 hex digits, not "
                                         r"64\), so whether 'vortex-pair-3' is its training scenario"):
        assert policy.reset_options(make_scenario("vortex-pair-3"), R2D4Params()) == {}
