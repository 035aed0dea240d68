"""AUVCurrentEnv: ecosystem checkers, semantics, determinism, configuration and scenario files."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import auv_current_env
from auv_current_env.config import EnvConfig
from auv_current_env.env import AUVCurrentEnv
from auv_current_env.scenarios import SCENARIOS, Scenario, load_scenario_file, make_scenario
from auv_current_env.vehicle import R2D4Params

PARAMS = R2D4Params()
U0 = PARAMS.design_speed                 # m/s, the unit of the observation's speeds
TAU = EnvConfig().reward_time_scale      # s, the time reward's unit

ALL_IDS = [*auv_current_env.ENV_IDS, auv_current_env.GENERIC_ENV_ID]


def rollout(env, actions, seed=0, options=None):
    obs, info = env.reset(seed=seed, options=options)
    observations, rewards, infos = [obs], [], [info]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(np.array([a], dtype=np.float32))
        observations.append(obs)
        rewards.append(reward)
        infos.append(info)
        if terminated or truncated:
            break
    return np.array(observations), np.array(rewards), infos


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_gymnasium_check_env_without_warnings(env_id):
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_stable_baselines3_check_env(env_id):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_checker.check_env(env.unwrapped, warn=True)
    env.close()


def test_check_env_with_patch_and_heading_mode():
    env = gym.make("auv_current_env/R2D4-RandomEddies-v0", current_patch=3, action_mode="heading")
    assert env.observation_space.shape == (14 + 18,)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)


def test_make_with_module_prefix():
    env = gym.make("auv_current_env:auv_current_env/R2D4-Shear-v0")
    assert env.unwrapped.scenario.name == "shear"


def test_registration_is_idempotent():
    before = len(gym.registry)
    auv_current_env._register()
    assert len(gym.registry) == before


def test_rollout_is_deterministic():
    actions = np.random.default_rng(1).uniform(-1, 1, 200)
    a = rollout(gym.make("auv_current_env/R2D4-VortexPair3-v0"), actions, seed=5)
    b = rollout(gym.make("auv_current_env/R2D4-VortexPair3-v0"), actions, seed=5)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_random_eddies_differ_across_seeds_and_repeat_for_a_seed():
    env = gym.make("auv_current_env/R2D4-RandomEddies-v0")
    env.reset(seed=1)
    s1 = env.unwrapped.scenario
    env.reset(seed=2)
    s2 = env.unwrapped.scenario
    env.reset(seed=1)
    s1b = env.unwrapped.scenario
    assert not np.array_equal(s1.start, s2.start)
    np.testing.assert_array_equal(s1.start, s1b.start)
    np.testing.assert_array_equal(s1.goal, s1b.goal)
    pts = np.linspace(-500, 500, 7)
    np.testing.assert_array_equal(s1.field.velocity(pts, pts)[0], s1b.field.velocity(pts, pts)[0])
    assert not np.allclose(s1.field.velocity(pts, pts)[0], s2.field.velocity(pts, pts)[0])
    # Consecutive resets without a seed draw new fields from the same generator.
    env.reset()
    assert not np.array_equal(env.unwrapped.scenario.start, s1b.start)


@pytest.mark.parametrize("difficulty", ["easy", "medium", "hard"])
def test_random_eddies_are_reachable(difficulty):
    rng = np.random.default_rng(7)
    fraction = {"easy": 0.45, "medium": 0.7, "hard": 0.9}[difficulty]
    for _ in range(5):
        s = make_scenario("random-eddies", rng, difficulty=difficulty)
        xs = np.linspace(*s.bounds[:2], 161)
        ys = np.linspace(*s.bounds[2:], 161)
        gx, gy = np.meshgrid(xs, ys)
        # The guarantee: current slower than the vehicle everywhere, so heading at the goal closes in.
        assert np.max(s.field.speed(gx, gy)) <= fraction * U0 * 1.001


def test_pn_action_reaches_goal_and_terminates_with_success():
    env = gym.make("auv_current_env/R2D4-VortexPair1-v0", action_mode="heading-los")
    _, rewards, infos = rollout(env, np.zeros(2000))
    final = infos[-1]
    assert final["is_success"] and final["reason"] == "goal"
    assert final["distance_to_goal"] <= 5.0 + 1e-9
    assert 500.0 < final["elapsed_time"] < 600.0
    # The undiscounted return is -T / tau + d0 / (U0 tau): it ranks arrivals by time.
    d0 = infos[0]["distance_to_goal"]
    assert rewards.sum() == pytest.approx(-final["elapsed_time"] / TAU + d0 / (U0 * TAU), abs=1e-9)
    assert final["energy_kj"] == pytest.approx(PARAMS.propulsive_power * final["elapsed_time"] / 1e3, rel=1e-12)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(1, np.float32))


def test_energy_reward_is_time_reward_scaled():
    actions = np.zeros(300)
    _, r_time, _ = rollout(gym.make("auv_current_env/R2D4-VortexPair1-v0", action_mode="heading-los"), actions)
    _, r_energy, _ = rollout(gym.make("auv_current_env/R2D4-VortexPair1-v0", action_mode="heading-los",
                                      reward="energy"), actions)
    np.testing.assert_allclose(r_energy, r_time * PARAMS.propulsive_power * TAU / 1e3, rtol=1e-12)


def test_leaving_the_domain_terminates_with_failure_and_penalty():
    env = gym.make("auv_current_env/R2D4-Uniform-v0")  # zero deflection drifts out with the cross current
    _, rewards, infos = rollout(env, np.zeros(3000))
    assert infos[-1]["reason"] == "left_domain" and not infos[-1]["is_success"]
    assert rewards[-1] < -15.0  # -(time_limit / tau + 1) = -16 plus the step's own terms


def test_truncation_at_time_limit():
    env = gym.make("auv_current_env/R2D4-VortexPair1-v0", time_limit=30.0, action_mode="heading-los")
    obs, info = env.reset(seed=0)
    steps = 0
    while True:
        obs, reward, terminated, truncated, info = env.step(np.zeros(1, np.float32))
        steps += 1
        if terminated or truncated:
            break
    assert truncated and not terminated
    assert info["reason"] == "time_limit"
    assert info["elapsed_time"] == pytest.approx(30.0)
    assert steps == 30
    assert obs[11] == pytest.approx(1.0)


def test_short_time_limit_last_step_is_partial():
    env = gym.make("auv_current_env/R2D4-VortexPair1-v0", time_limit=2.5, action_mode="heading-los")
    env.reset(seed=0)
    times = []
    for _ in range(3):
        *_, terminated, truncated, info = env.step(np.zeros(1, np.float32))
        times.append(info["elapsed_time"])
    assert times == pytest.approx([1.0, 2.0, 2.5])
    assert truncated


def test_action_clipping_and_non_finite_error():
    env_a = gym.make("auv_current_env/R2D4-VortexPair3-v0")
    env_b = gym.make("auv_current_env/R2D4-VortexPair3-v0")
    env_a.reset(seed=0)
    env_b.reset(seed=0)
    obs_a, *_ = env_a.unwrapped.step(np.array([7.0], np.float32))
    obs_b, *_ = env_b.unwrapped.step(np.array([1.0], np.float32))
    np.testing.assert_array_equal(obs_a, obs_b)
    for bad in (np.nan, np.inf):
        with pytest.raises(ValueError, match="finite"):
            env_a.unwrapped.step(np.array([bad], np.float32))
    with pytest.raises(ValueError, match="shape"):
        env_a.unwrapped.step(np.array([0.1, 0.2], np.float32))


def test_deflection_action_respects_actuator_limits():
    env = gym.make("auv_current_env/R2D4-VortexPair3-v0")
    _, _, infos = rollout(env, np.ones(30))
    deflections = np.degrees([i["deflection"] for i in infos])
    assert np.max(deflections) <= 20.0 + 1e-9
    assert np.max(np.diff(deflections)) <= 10.0 + 1e-6  # rate limit, 10 deg/s over a 1 s step
    assert deflections[-1] == pytest.approx(20.0, abs=0.01)


def test_heading_mode_turns_to_commanded_heading():
    env = gym.make("auv_current_env/R2D4-VortexPair1-v0", action_mode="heading")
    _, _, infos = rollout(env, np.full(90, 0.25))  # 45 degrees
    assert math.degrees(infos[-1]["heading"]) == pytest.approx(45.0, abs=0.5)


def test_observation_layout():
    env = gym.make("auv_current_env/R2D4-Shear-v0")
    obs, info = env.reset(seed=0)
    s = env.unwrapped.scenario
    diag = math.hypot(s.bounds[1] - s.bounds[0], s.bounds[3] - s.bounds[2])
    assert obs[0] == pytest.approx(math.hypot(186, 366) / diag, rel=1e-6)
    assert (obs[1], obs[2]) == pytest.approx((0.0, 1.0), abs=1e-6)  # facing the goal
    assert math.degrees(math.atan2(obs[3], obs[4])) % 360 == pytest.approx(296.94, abs=0.01)
    assert obs[5] == pytest.approx(1.0, abs=1e-3)
    # Current at the start: v = -U0 x / h = +2.873 m/s, seen in the body frame.
    psi = math.atan2(-366, 186)
    assert obs[8] == pytest.approx(2.873 * math.sin(psi) / U0, abs=1e-3)
    assert obs[9] == pytest.approx(2.873 * math.cos(psi) / U0, abs=1e-3)
    assert obs[11] == 0.0
    assert obs.dtype == np.float32


def test_current_patch_samples_the_field_in_the_body_frame():
    env = gym.make("auv_current_env/R2D4-Uniform-v0", current_patch=2)
    obs, _ = env.reset(seed=0)
    # Uniform (0, 0.6) current, vehicle facing +x: every sample is (forward 0, port +0.6) / U0.
    np.testing.assert_allclose(obs[14:].reshape(4, 2), [[0.0, 0.6 / U0]] * 4, atol=1e-6)


def test_reset_start_heading_option():
    env = gym.make("auv_current_env/R2D4-Shear-v0")
    obs, info = env.reset(seed=0, options={"start_heading": math.radians(345.0)})
    assert info["heading"] == pytest.approx(math.radians(345.0))
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"start_heading_deg": 10})


def test_start_noise_is_seeded():
    env = gym.make("auv_current_env/R2D4-Shear-v0", start_position_noise=10.0, start_heading_noise=0.1)
    _, i1 = env.reset(seed=3)
    _, i2 = env.reset(seed=3)
    _, i3 = env.reset(seed=4)
    np.testing.assert_array_equal(i1["position"], i2["position"])
    assert i1["heading"] == i2["heading"] != i3["heading"]


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"goal_radus": 5.0}, "did you mean 'goal_radius'"),
    ({"control_period": 1.0, "physics_dt": 0.3}, "whole multiple"),
    ({"control_period": -1.0}, "control_period"),
    ({"goal_radius": 0.0}, "goal_radius"),
    ({"action_mode": "throttle"}, "action_mode"),
    ({"reward": "fuel"}, "reward"),
    ({"render_mode": "ansi"}, "render_mode"),
    ({"current_patch": -1}, "current_patch"),
    ({"time_limit": math.inf}, "time_limit"),
    ({"vehicle": {"mas": 1000.0}}, "did you mean 'mass'"),
    ({"autopilot": {"kp": -1.0}}, "kp"),
    ({"scenario": "vortex-pair-4"}, "did you mean"),
    ({"scenario": "shear", "scenario_options": {"h": 50}}, "unknown option"),
])
def test_bad_configuration_is_rejected_clearly(kwargs, match):
    with pytest.raises(ValueError, match=match):
        AUVCurrentEnv(**kwargs)


def test_config_object_and_kwargs_are_equivalent():
    a = AUVCurrentEnv(EnvConfig(scenario="shear", goal_radius=3.0))
    b = gym.make("auv_current_env/R2D4-v0", scenario="shear", goal_radius=3.0).unwrapped
    assert a.config == b.config


YAML_SCENARIO = """
name: cross-current
description: 0.5 m/s across an 800 m leg, plus an eddy
field:
  type: sum
  parts:
    - {type: uniform, u: 0.0, v: 0.5}
    - {type: vortical-source, x0: 0.0, y0: 150.0, m: 0.0, K: 30.0, speed_limit: 0.6}
start: [-400, 0]
goal: [400, 0]
bounds: [-800, 800, -800, 800]
time_limit: 1500
start_heading_deg: 10
"""


def test_yaml_scenario_round_trip(tmp_path):
    path = tmp_path / "cross.yml"
    path.write_text(YAML_SCENARIO)
    s = load_scenario_file(path)
    assert s.name == "cross-current"
    assert s.start_heading == pytest.approx(math.radians(10))
    u, v = s.field.velocity(400.0, -600.0)
    assert v == pytest.approx(0.5 + 30.0 * 400.0 / (400.0**2 + 750.0**2), rel=1e-3)
    env = gym.make("auv_current_env/R2D4-v0", scenario=str(path), action_mode="heading-los")
    _, _, infos = rollout(env, np.zeros(1500))
    assert infos[-1]["is_success"]


@pytest.mark.parametrize(("text", "match"), [
    ("name: [unclosed", "not valid YAML"),
    ("- just\n- a list\n", "mapping"),
    (YAML_SCENARIO.replace("time_limit: 1500", "time_limt: 1500"), "did you mean 'time_limit'"),
    (YAML_SCENARIO.replace("type: uniform", "type: uniformm"), "did you mean 'uniform'"),
    (YAML_SCENARIO.replace("goal: [400, 0]", "goal: [4000, 0]"), "outside the domain"),
    (YAML_SCENARIO.replace("goal: [400, 0]", "goal: [-400, 0]"), "start and goal must differ"),
    (YAML_SCENARIO.replace("speed_limit: 0.6", "speed_limit: -0.6"), "speed_limit"),
    (YAML_SCENARIO.replace("start: [-400, 0]", "start: [-400]"), "start"),
])
def test_bad_scenario_files_are_rejected_clearly(tmp_path, text, match):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        load_scenario_file(path)


def test_missing_scenario_file():
    with pytest.raises(ValueError, match="does not exist"):
        make_scenario("no/such/file.yml")


def test_every_builtin_scenario_is_valid():
    rng = np.random.default_rng(0)
    for name, factory in SCENARIOS.items():
        s = factory(rng) if factory.randomized else factory()
        assert isinstance(s, Scenario) and s.name == name
        assert s.distance > 0 and s.time_limit > 0


def test_paper_scenario_geometry():
    s = make_scenario("shear")
    np.testing.assert_array_equal(s.start, [-186.0, 366.0])
    np.testing.assert_array_equal(s.goal, [0.0, 0.0])
    assert s.field.velocity(100.0, 0.0)[1] == pytest.approx(-U0)
    assert math.degrees(s.initial_heading) % 360 == pytest.approx(296.94, abs=0.005)


def test_a_jittered_start_is_the_episode_scenario_s_start_and_the_centre_stays_nominal():
    """With start_position_noise the episode's scenario starts where the vehicle does (its t*, the optimal plans
    and tracking's line are from there), and every episode's jitter is drawn round the nominal start."""
    from baselines.reference import reference_for

    env = gym.make("auv_current_env/R2D4-VortexPair3-v0", start_position_noise=30.0)
    nominal = env.unwrapped.scenario.start.copy()
    starts = []
    for seed in range(6):
        _, info = env.reset(seed=seed)
        sc = env.unwrapped.scenario
        np.testing.assert_array_equal(sc.start, info["position"])
        np.testing.assert_array_equal(sc.nominal.start, nominal)
        starts.append(sc.start)
    # drawn round the nominal start, not round the previous episode's (which would random-walk away)
    assert np.max(np.hypot(*(np.array(starts) - nominal).T)) < 4 * 30.0 * 1.5
    env.reset(seed=0)
    again = env.unwrapped.scenario
    np.testing.assert_array_equal(again.start, starts[0])
    # the reference is the minimum time from the real start: another start, another t*
    t_jittered = reference_for(again, env.unwrapped.params.design_speed).time
    t_nominal = reference_for(again.nominal, env.unwrapped.params.design_speed).time
    assert t_jittered != t_nominal
    venv = gym.make_vec("auv_current_env/R2D4-VortexPair3-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        start_position_noise=30.0)
    venv.reset(seed=0)
    np.testing.assert_array_equal(venv.unwrapped.scenarios[0].start, starts[0])
    np.testing.assert_array_equal(venv.unwrapped.scenarios[1].start, starts[1])
