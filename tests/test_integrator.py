"""The vehicle's integrators (``EnvConfig.integrator``): ``"rk3-path"`` against the default RK4 within the
documented tolerance, a closed form, the vector env bit for bit, the refusals, and the options an evaluation
flies (training-only options are not taken from a model)."""

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import auv_current_env  # noqa: F401
from auv_current_env.config import TRAINING_ONLY_OPTIONS, EnvConfig, evaluation_env_kwargs
from auv_current_env.env import AUVCurrentEnv
from auv_current_env.runge_kutta import INTEGRATORS, PATH_TOLERANCE_EPISODE, PATH_TOLERANCE_STEP
from auv_current_env.vector import AUVCurrentVectorEnv
from baselines.episodes import run_episode
from baselines.policies import make_policy

LOS = {"action_mode": "heading-los", "control_period": 10.0, "current_patch": 5, "patch_spacing": 100.0}
ISLAND = str(Path(auv_current_env.__file__).parent / "scenarios" / "island.yml")


def _episode(scenario: str, seed: int, integrator: str, policy: str = "pn"):
    env = gym.make("auv_current_env/R2D4-v0", scenario=scenario, integrator=integrator, **LOS)
    try:
        return run_episode(env, make_policy(policy), seed)
    finally:
        env.close()


def test_integrators_are_named_once_and_a_wrong_one_is_refused_by_name():
    assert INTEGRATORS[0] == "rk4" and EnvConfig().integrator == "rk4"
    with pytest.raises(ValueError, match=r"integrator must be one of \('rk4', 'rk3-path'\), got 'rk5'"):
        EnvConfig(integrator="rk5")


def test_straight_cruise_in_a_uniform_current_is_the_closed_form():
    # At the cruise equilibrium with the rudder held at zero nothing turns: the vehicle moves at its design speed
    # along its heading plus the current, x(t) = x0 + t (U cos psi + uc), y(t) = y0 + t (U sin psi + vc).
    uc, vc = 0.4, -0.3
    for integrator in INTEGRATORS:
        env = AUVCurrentEnv(scenario="uniform", scenario_options={"u": uc, "v": vc}, action_mode="deflection",
                            control_period=10.0, integrator=integrator)
        _, info = env.reset(seed=0)
        (x0, y0), psi, speed = info["position"], info["heading"], env.params.cruise_speed
        for _ in range(6):
            _, _, terminated, truncated, info = env.step(np.zeros(1, np.float32))
            assert not (terminated or truncated)
        t = info["elapsed_time"]
        assert t == pytest.approx(60.0)
        expected = (x0 + t * (speed * np.cos(psi) + uc), y0 + t * (speed * np.sin(psi) + vc))
        np.testing.assert_allclose(info["position"], expected, rtol=0, atol=1e-9, err_msg=integrator)
        assert info["heading"] == pytest.approx(psi, abs=1e-12)


@pytest.mark.parametrize("scenario", ["random-eddies", "random-eddies-strong", "vortex-pair-3", "shear"])
def test_rk3_path_flies_the_rk4_episode_within_the_documented_tolerance(scenario):
    for seed in range(3 if scenario.startswith("random") else 1):
        reference, fast = _episode(scenario, seed, "rk4"), _episode(scenario, seed, "rk3-path")
        assert fast.reason == reference.reason and fast.success == reference.success
        assert abs(fast.time - reference.time) <= 0.01
        n = min(len(fast.series["x"]), len(reference.series["x"]))
        gap = np.hypot(fast.series["x"][:n] - reference.series["x"][:n],
                       fast.series["y"][:n] - reference.series["y"][:n])
        assert gap[1] <= PATH_TOLERANCE_STEP, (scenario, seed)     # after the first 10 s control step
        assert gap.max() <= PATH_TOLERANCE_EPISODE, (scenario, seed)
        assert gap.max() > 0.0   # a different integration, not the same one under another name


def test_rk3_path_full_rate_turns_stay_within_a_millimetre_per_step():
    # Commanded heading flips of +-90 degrees every step: the rudder saturates and the rate limit binds.
    envs = {i: AUVCurrentEnv(scenario="random-eddies-strong", action_mode="heading", control_period=10.0,
                             integrator=i) for i in INTEGRATORS}
    for env in envs.values():
        env.reset(seed=5)
    for k in range(12):
        action = np.array([0.5 if k % 2 else -0.5], np.float32)   # +-90 deg in heading mode's [-1, 1] = [-pi, pi]
        infos = {i: env.step(action)[4] for i, env in envs.items()}
        gap = float(np.hypot(*(infos["rk4"]["position"] - infos["rk3-path"]["position"])))
        assert gap <= PATH_TOLERANCE_STEP * (k + 1), k


@pytest.mark.parametrize(("env_id", "kwargs", "num_envs", "steps"), [
    ("auv_current_env/R2D4-RandomEddies-v0", {**LOS, "time_limit": 300.0}, 3, 70),
    ("auv_current_env/R2D4-VortexPair3-v0", {"control_period": 5.0, "time_limit": 100.0}, 2, 40),
])
def test_rk3_path_vector_env_equals_single_envs_bit_for_bit(env_id, kwargs, num_envs, steps):
    from tests.test_vector import vector_equals_single_envs

    assert vector_equals_single_envs(env_id, {**kwargs, "integrator": "rk3-path"}, num_envs, steps, seed=21,
                                     action_seed=4) >= 1   # the autoreset path was exercised


@pytest.mark.parametrize(("scenario", "message"), [
    (ISLAND, "does not fly scenarios with land"),
    ("double-gyre", "needs a steady field of uniform, linear and vortical terms"),
])
def test_rk3_path_refuses_what_it_cannot_fly_as_rk4_does(scenario, message):
    with pytest.raises(ValueError, match=message):
        AUVCurrentEnv(scenario=scenario, scenario_options={"epsilon": 0.25} if scenario == "double-gyre" else {},
                      integrator="rk3-path").reset(seed=0)
    AUVCurrentEnv(scenario=scenario, scenario_options={"epsilon": 0.25} if scenario == "double-gyre" else {}
                  ).reset(seed=0)   # the default integrator flies it


def test_rk3_path_refuses_the_numpy_engine(monkeypatch):
    from auv_current_env.engine import episodes

    monkeypatch.setattr(episodes, "kernels_enabled", lambda: False)
    with pytest.raises(ValueError, match="runs on the compiled engine only"):
        AUVCurrentVectorEnv(num_envs=1, scenario="random-eddies", integrator="rk3-path")


def test_training_only_options_are_not_flown_by_an_evaluation(tmp_path):
    assert TRAINING_ONLY_OPTIONS == ("integrator",)
    assert evaluation_env_kwargs({"integrator": "rk3-path", **LOS}) == LOS
    # A model's recorded integrator is not flown: ModelPolicy's env options are the evaluation's.
    from stable_baselines3 import PPO

    from agents.callbacks import MinTimeEvalCallback  # noqa: F401  (the zoo's evaluation strips them too)
    from baselines.model_policy import ModelPolicy

    env = gym.make("auv_current_env/R2D4-RandomEddies-v0", **LOS)
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, seed=0, device="cpu")
    model.save(tmp_path / "model.zip")
    (tmp_path / "config.json").write_text('{"env_kwargs": {"action_mode": "heading-los", "control_period": 10.0, '
                                          '"current_patch": 5, "patch_spacing": 100.0, "integrator": "rk3-path"}}')
    policy = ModelPolicy(tmp_path / "model.zip")
    assert "integrator" not in policy.env_overrides and policy.env_overrides["control_period"] == 10.0
    # ... unless the caller asks for it
    assert ModelPolicy(tmp_path / "model.zip", env_kwargs={"integrator": "rk3-path"}).env_overrides["integrator"] \
        == "rk3-path"
