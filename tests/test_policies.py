"""Guidance policies flown in the environment, and the evaluator."""

import dataclasses
import json
import math

import gymnasium as gym
import numpy as np
import pytest

import auv_current_env  # noqa: F401
from auv_current_env.config import EnvConfig
from auv_current_env.vehicle import R2D4Params
from baselines.episodes import run_episode, summarize
from baselines.evaluate import evaluate, markdown_table
from baselines.policies import (
    OptimalPolicy,
    OptimalReplanPolicy,
    PNPolicy,
    Policy,
    TrackingPolicy,
    make_policy,
)
from baselines.reference import field_fingerprint, reference_for

PARAMS = R2D4Params()
U0 = PARAMS.design_speed     # m/s


def fly(scenario, policy, **env_kwargs):
    env = gym.make("auv_current_env/R2D4-v0", scenario=scenario, **{**policy.env_overrides, **env_kwargs})
    base = env.unwrapped
    return run_episode(env, policy, seed=0, reference=reference_for(base.scenario, base.params.design_speed))


@pytest.mark.parametrize("name", ["pn", "tracking", "optimal", "optimal-replan"])
def test_policies_fly_an_episode_through_the_protocol(name):
    """Each policy, driven only through the protocol (reset_options, reset, act), gives actions of the env's
    action space for its options all the way to the goal, and the same actions again after another reset."""
    policy = make_policy(name)
    assert isinstance(policy, Policy) and policy.name == name
    env = gym.make("auv_current_env/R2D4-VortexPair1-v0", **policy.env_overrides)
    base = env.unwrapped
    flights = []
    for _ in range(2):
        options = policy.reset_options(base.scenario, base.params)
        assert isinstance(options, dict)
        obs, info = env.reset(seed=0, options=options)
        policy.reset(base)
        actions, done = [], False
        while not done:
            action = np.asarray(policy.act(obs, info))
            assert env.action_space.contains(action.astype(env.action_space.dtype)), (name, action)
            actions.append(action.copy())
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        assert info["is_success"] and info["reason"] == "goal", info["reason"]
        flights.append(np.array(actions))
    np.testing.assert_array_equal(flights[0], flights[1])


def test_unknown_policy_is_rejected_with_suggestion():
    with pytest.raises(ValueError, match="did you mean 'tracking'"):
        make_policy("trackin")
    with pytest.raises(ValueError, match="does not exist"):
        make_policy("model:/no/such/model.zip")


def test_pn_starts_on_the_paper_heading_in_the_shear():
    env = gym.make("auv_current_env/R2D4-Shear-v0", action_mode="heading")
    policy = PNPolicy()
    obs, info = env.reset(seed=0)
    policy.reset(env.unwrapped)
    action = policy.act(obs, info)
    assert math.degrees(action[0] * math.pi) % 360 == pytest.approx(296.94, abs=0.01)


@pytest.mark.parametrize("mode", ["heading", "heading-los", "deflection"])
def test_pn_reaches_the_goal_in_every_action_mode(mode):
    result = fly("vortex-pair-1", PNPolicy(), action_mode=mode)
    assert result.success
    assert result.t_ratio == pytest.approx(1.0, abs=0.05)


def test_tracking_holds_the_line_in_a_uniform_cross_current():
    result = fly("uniform", TrackingPolicy())
    assert result.success
    # Straight-line tracking is optimal in a uniform current (5.4): within a few seconds of t*.
    assert result.time <= result.t_star + 10.0
    # It starts facing the goal and drifts a few metres while it turns into the current; from then on the
    # current is cancelled and only the pursuit term, slowly, brings it back onto the line.
    y = np.abs(result.series["y"])
    peak = int(np.argmax(y))
    assert y[peak] < 8.0
    assert np.all(np.diff(y[peak:]) <= 1e-9)
    assert y[-1] < 0.5


def test_optimal_policies_beat_pn_and_track_the_reference_on_vortex_pair_3():
    pn = fly("vortex-pair-3", PNPolicy())
    replan = fly("vortex-pair-3", OptimalReplanPolicy())
    assert pn.success and replan.success
    assert replan.time < pn.time
    assert replan.t_ratio < 1.03
    assert replan.peak_deflection_deg < 20.0


@pytest.mark.parametrize("gradient_terms", [False, True])
def test_open_loop_optimal_flies_the_reference(gradient_terms):
    result = fly("vortex-pair-3", OptimalPolicy(), vehicle={"current_gradient_terms": gradient_terms})
    assert result.success
    assert result.t_ratio < 1.02


def test_open_loop_optimal_in_the_shear_with_the_papers_current_model():
    # Table III's numerical optimum is 353.7 s; flown by R2D4 it costs a little for the dynamics.
    result = fly("shear", OptimalPolicy(), vehicle={"current_gradient_terms": False})
    assert result.success
    assert result.t_ratio < 1.02


def test_optimal_policy_validates_its_options():
    with pytest.raises(ValueError, match="lead"):
        OptimalPolicy(lead=-1.0)
    with pytest.raises(ValueError, match="homing_distance"):
        OptimalPolicy(homing_distance=math.nan)


@pytest.mark.parametrize("scenario", ["shear", "uniform", "vortex-pair-1", "double-gyre"])
def test_reference_bounds_every_policy(scenario):
    ev = evaluate(scenario, ["pn", "tracking", "optimal-replan"], episodes=1, progress=False)
    t_star = ev.references[0].time
    for e in ev.episodes:
        if e.success:
            # The env stops at the 5 m goal radius, which can save up to about 5 m / (U0 - current) of time.
            assert t_star <= e.time + 5.0
    assert next(e for e in ev.episodes if e.policy == "optimal-replan").success


def test_evaluate_rows_and_summary():
    from auv_current_env.scenarios import make_scenario

    ev = evaluate("vortex-pair-1", ["pn", "tracking"], episodes=2, seed=3, progress=False)
    rows = ev.rows()
    assert len(rows) == 4
    assert {r["seed"] for r in rows} == {3, 4}
    scenario = make_scenario("vortex-pair-1")
    t_star = reference_for(scenario, U0).time
    radius = EnvConfig().goal_radius
    for r in rows:
        assert r["success"]
        assert r["t_star"] == t_star and r["t_ratio"] == pytest.approx(r["time"] / t_star, rel=1e-12)
        assert r["energy_kj"] == pytest.approx(PARAMS.propulsive_power * r["time"] / 1e3, rel=1e-12)
        assert r["path_length"] >= np.linalg.norm(scenario.goal - scenario.start) - radius
        assert 0.0 <= r["peak_deflection_deg"] <= 20.0
    # No arrival beats the optimum by more than the goal disc can save: from its edge the goal is at most
    # radius / (U0 - c_max) away, c_max the field's largest speed (sampled on a 201 x 201 grid, 1 % margin).
    gx, gy = np.meshgrid(np.linspace(*scenario.bounds[:2], 201), np.linspace(*scenario.bounds[2:], 201))
    c_max = 1.01 * float(np.max(scenario.field.speed(gx, gy)))
    floor = 1.0 - radius / ((U0 - c_max) * t_star)
    summary = {s["policy"]: s for s in summarize(ev.episodes)}
    for name in ("pn", "tracking"):
        ratios = [r["t_ratio"] for r in rows if r["policy"] == name]
        assert summary[name]["success_rate"] == 1.0
        assert summary[name]["mean_t_ratio"] == pytest.approx(np.mean(ratios), rel=1e-12)
        assert summary[name]["worst_t_ratio"] == max(ratios)
        assert min(ratios) >= floor
    assert 0.98 < floor < 1.0


def test_random_eddies_episodes_share_fields_across_policies():
    ev = evaluate("random-eddies", ["pn", "tracking"], episodes=3, seed=10, progress=False)
    by_episode = {}
    for e in ev.episodes:
        by_episode.setdefault(e.episode, set()).add(round(e.t_star, 9))
    assert all(len(v) == 1 for v in by_episode.values())  # one reference per field
    assert len({next(iter(v)) for v in by_episode.values()}) == 3  # three different fields
    # the summary's statistics over fields that differ: the mean and the worst of the rows' t/t*
    summary = {s["policy"]: s for s in summarize(ev.episodes)}
    for name in ("pn", "tracking"):
        ratios = [r["t_ratio"] for r in ev.rows() if r["policy"] == name and r["success"]]
        assert len(set(ratios)) == 3
        assert summary[name]["mean_t_ratio"] == pytest.approx(np.mean(ratios), rel=1e-12)
        assert summary[name]["worst_t_ratio"] == max(ratios)


def test_field_fingerprint_tells_fields_apart():
    from auv_current_env.scenarios import make_scenario

    a, b = make_scenario("vortex-pair-1"), make_scenario("vortex-pair-2")
    assert field_fingerprint(a) == field_fingerprint(make_scenario("vortex-pair-1"))
    assert field_fingerprint(a) != field_fingerprint(b)


def test_write_evaluation(tmp_path):
    from baselines.evaluate import write_evaluation

    ev = evaluate("uniform", ["pn"], episodes=1, progress=False)
    written = write_evaluation(ev, tmp_path, plots=False)
    assert {p.name for p in written} == {"episodes.csv", "evaluation.json", "timings.json"}
    data = json.loads((tmp_path / "evaluation.json").read_text())
    assert data["summary"][0]["policy"] == "pn"
    assert (tmp_path / "episodes.csv").read_text().splitlines()[0].startswith("policy,scenario,episode")
    assert not list(tmp_path.glob("*.tmp*"))


def test_markdown_table():
    text = markdown_table(["a", "b"], [["x", 1.23456], ["y", math.nan]], digits=2)
    assert text.splitlines() == ["| a | b |", "|---|---|", "| x | 1.23 |", "| y | – |"]


def test_evaluate_rejects_bad_arguments():
    with pytest.raises(ValueError, match="episodes"):
        evaluate("uniform", ["pn"], episodes=0)
    with pytest.raises(ValueError, match="seed"):
        evaluate("uniform", ["pn"], seed=-1)
    with pytest.raises(ValueError, match="unknown scenario"):
        evaluate("vortex", ["pn"])


@pytest.mark.parametrize("name", ["optimal", "optimal-replan"])
def test_optimal_policies_plan_at_the_vehicle_s_design_speed(name):
    """With ``design_speed`` overridden, the plan is the minimum-time solution at that speed (it was planned at
    1.544 m/s whatever the vehicle, while the evaluator scored against the vehicle's own speed)."""
    from baselines.optimal import uniform_analytic

    slow = 1.2
    policy = make_policy(name)
    env = gym.make("auv_current_env/R2D4-v0", scenario="uniform", vehicle={"design_speed": slow},
                   **policy.env_overrides)
    env.reset(seed=0)
    base = env.unwrapped
    sc = base.scenario
    # (5.4): in a uniform current the optimum is a straight line, its time in closed form
    t_slow = uniform_analytic(sc.field.velocity(0.0, 0.0, 0.0), sc.start, sc.goal, slow)[0].time
    t_nominal = uniform_analytic(sc.field.velocity(0.0, 0.0, 0.0), sc.start, sc.goal, U0)[0].time
    assert abs(t_slow - t_nominal) > 10.0
    options = policy.reset_options(sc, base.params)
    env.reset(seed=0, options=options)
    policy.reset(base)
    plan = policy.solution if name == "optimal" else policy.plan
    assert plan.time == pytest.approx(t_slow, rel=1e-6)
    if name == "optimal-replan":
        # a re-plan mid-course is at the same speed: from the start again it finds the same time
        again = policy._replan(*sc.start, sc.goal, 0.0)
        assert again.time == pytest.approx(t_slow, rel=1e-6)


@pytest.mark.parametrize("cls", [OptimalPolicy, OptimalReplanPolicy])
@pytest.mark.parametrize("clearance", [-1.0, float("nan"), True, "25"])
def test_clearance_is_checked(cls, clearance):
    with pytest.raises(ValueError, match="clearance"):
        cls(clearance=clearance)


def test_open_water_plans_are_the_reference():
    # without land the policies' plan is the reference itself (the same cached object): open water unchanged
    from auv_current_env.scenarios import make_scenario
    from baselines.reference import plan_for, reference_for

    sc = make_scenario("vortex-pair-3")
    assert plan_for(sc, U0) is reference_for(sc, U0)
    assert plan_for(sc, U0, 0.0) is reference_for(sc, U0)


def test_observation_normalisation_is_vecnormalize_s():
    # ModelPolicy (and agents.imitate's data set statistics) normalise as the VecNormalize the model trained behind
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from baselines.model_policy import normalize_observation

    venv = VecNormalize(DummyVecEnv([lambda: gym.make("auv_current_env/R2D4-Shear-v0")]), norm_reward=False,
                        clip_obs=3.0)
    rng = np.random.default_rng(5)
    shape = venv.obs_rms.mean.shape
    venv.obs_rms.mean, venv.obs_rms.var = rng.normal(size=shape), rng.uniform(0.1, 4.0, size=shape)
    obs = rng.normal(scale=4.0, size=(3, venv.obs_rms.mean.size)).astype(np.float32)
    got = normalize_observation(obs, venv.obs_rms.mean, venv.obs_rms.var, venv.epsilon, venv.clip_obs)
    assert got.dtype == np.float32 and np.any(np.abs(got) == 3.0)
    np.testing.assert_array_equal(got, venv.normalize_obs(obs).astype(np.float32))
    venv.close()


# -- the terminal phase and the re-plan rule -------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["optimal", "optimal-replan"])
@pytest.mark.parametrize("seed", [2000045, 2000058])
def test_optimal_policies_do_not_loop_round_the_goal(name, seed):
    """On these random-eddies test fields pure pursuit in the last 30 m (optimal-replan) and start-goal tracking
    in the last 50 m (optimal) passed the 5 m circle 8-10 m off in the cross current and looped round the goal:
    t/t* 1.22-1.32. Homing on the current-compensated line of sight hits it at the first pass."""
    policy = make_policy(name)
    env = gym.make("auv_current_env/R2D4-v0", scenario="random-eddies", **policy.env_overrides)
    env.reset(seed=seed)
    ref = reference_for(env.unwrapped.scenario, env.unwrapped.params.design_speed)
    result = run_episode(env, policy, seed, 0, ref)
    assert result.success
    assert result.t_ratio <= 1.01
    # no loop: within 60 m of the goal the distance only shrinks (by at most 0.5 m of jitter per step)
    goal = env.unwrapped.scenario.goal
    d = np.hypot(result.series["x"] - goal[0], result.series["y"] - goal[1])
    assert np.all(np.diff(d)[d[1:] < 60.0] <= 0.5)


def test_a_slower_full_re_solve_is_not_adopted(monkeypatch):
    """When the warm start from the present plan fails and the full sweep returns a slower extremal than the rest
    of the present plan, the policy keeps the present plan (it was throwing away the faster route)."""
    import baselines.policies as pol

    policy = make_policy("optimal-replan")
    env = gym.make("auv_current_env/R2D4-v0", scenario="vortex-pair-3", **policy.env_overrides)
    env.reset(seed=0)
    policy.reset(env.unwrapped)
    plan = policy.plan
    assert plan.has_path
    slower = dataclasses.replace(plan, time=plan.time * 1.01)
    monkeypatch.setattr(pol, "refine_extremal", lambda *a, **k: (_ for _ in ()).throw(ValueError("no warm start")))
    monkeypatch.setattr(pol, "solve_min_time", lambda *a, **k: slower)
    x, y = env.unwrapped.scenario.start
    assert policy._replan(float(x), float(y), env.unwrapped.scenario.goal, 0.0) is None
    faster = dataclasses.replace(plan, time=plan.time * 0.99)
    monkeypatch.setattr(pol, "solve_min_time", lambda *a, **k: faster)
    assert policy._replan(float(x), float(y), env.unwrapped.scenario.goal, 0.0) is faster
