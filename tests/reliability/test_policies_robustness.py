"""Policies, guidance laws and the evaluator under bad input and strong currents (``baselines.policies``,
``.guidance``, ``.evaluate``): a bad value is a ``ValueError`` naming it (the table in ``docs/reliability.md``);
PN and tracking never produce a NaN heading or an exception; a model file that is not one is refused by name;
the evaluation's JSON is standard and a failing write keeps the previous results.

Moved from ``tests/test_reliability.py`` (issue 8), which was organised by the issue, not by module.
"""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest
from conftest import U0

import auv_current_env  # noqa: F401  (registers the env ids)
import auv_current_env.currents as cur
from baselines import guidance
from baselines.episodes import run_episode
from baselines.evaluate import evaluate, write_evaluation
from baselines.model_policy import ModelPolicy
from baselines.optimal import (
    pn_arrival_time,
    solve_min_time,
    tracking_arrival_time,
)
from baselines.policies import (
    OptimalPolicy,
    OptimalReplanPolicy,
    PNPolicy,
    TrackingPolicy,
    make_policy,
)

from .common import ROOT, STRONG_FIELDS, bad_input_tests, scenario

BAD_INPUT = [
    ("tracking-law-speed-zero", lambda: guidance.tracking_heading(0, 0, (0, 0), (1, 0), 0.1, 0.2, 0.0),
     r"speed must be positive and finite .* got 0\.0"),
    ("policy-name-typo", lambda: make_policy("trackin"),
     r"unknown policy 'trackin'; did you mean 'tracking'\? \(known: pn, tracking, optimal, optimal-replan, "
     r"model:PATH\)"),
    ("policy-model-missing", lambda: make_policy("model:/no/such/model.zip"),
     r"model file '/no/such/model\.zip' does not exist"),
    ("tracking-max-correction", lambda: TrackingPolicy(max_correction=3.0),
     r"max_correction must lie in \[0, pi/2\] rad, got 3\.0"),
    ("replan-interval-text", lambda: OptimalReplanPolicy(replan_interval="30"),
     r"replan_interval must be a positive number of seconds, got '30'"),
    ("evaluate-episodes-zero", lambda: evaluate("uniform", ["pn"], episodes=0),
     r"episodes must be a positive integer, got 0"),
]


test_bad_input, test_bad_input_ids_are_unique_and_documented = bad_input_tests(BAD_INPUT)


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
    # A failed re-solve used to be retried at every control step (a full solve per step).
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


def test_docs_say_to_load_only_trusted_files():
    for doc in ("README.md", "docs/reliability.md"):
        text = " ".join((ROOT / doc).read_text(encoding="utf-8").split())
        assert "only files you trust" in text, doc
    assert "load only files you trust" in " ".join(ModelPolicy.__doc__.split())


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
