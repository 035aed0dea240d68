"""Vehicle and reward parameters that make the model meaningless are refused at construction.

Hand-computed references: RK4's amplification on y' = lambda y is R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24 with
z = lambda dt; on the negative real axis |R| <= 1 until z = -2.7853 (the real root of 1 + z/2 + z^2/6 + z^3/24).
R2D4's stiffest mode at cruise is its actuator, lambda = -1 / deflection_lag = -2 1/s, so the largest stable step
is 2.7853 / 2 = 1.3927 s; its surge mode is 2 X_uu U / (m + A11) = 2 (-53.9) (1.5441) / 1330.2 = -0.12513 1/s.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import auv_current_env  # noqa: F401
from auv_current_env.config import EnvConfig
from auv_current_env.env import AUVCurrentEnv
from auv_current_env.vector import AUVCurrentVectorEnv
from auv_current_env.vehicle import R2D4Params, linearised_eigenvalues, max_stable_step, simulate

ROOT = Path(__file__).resolve().parents[2]
RK4_LIMIT = 2.785293563405282   # the real root of 1 + z/2 + z^2/6 + z^3/24 = 0, negated


def test_the_rk4_limit_is_the_root_of_the_amplification_polynomial():
    roots = np.roots([1 / 24, 1 / 6, 1 / 2, 1.0])
    real = roots[np.abs(roots.imag) < 1e-12].real
    assert real.size == 1 and abs(-real[0] - RK4_LIMIT) < 1e-12


def test_default_eigenvalues_and_stable_step_match_the_hand_computation():
    p = R2D4Params()
    values = np.sort_complex(linearised_eigenvalues(p))
    speed = math.sqrt(128.5 / 53.90)
    surge = 2 * -53.90 * speed / (1178.0 + 152.2)
    np.testing.assert_allclose(values.real, sorted([-2.0, surge, -1.1687, -0.2948]), rtol=0, atol=5e-4)
    assert np.all(values.imag == 0.0)
    assert abs(min(values.real, key=lambda v: abs(v - surge)) - surge) < 1e-7
    assert abs(max_stable_step(p) - RK4_LIMIT / 2.0) < 1e-9


@pytest.mark.parametrize(("dt", "grows"), [(0.030, True), (0.025, False)])
def test_beyond_the_stable_step_rk4_grows_within_it_decays(dt, grows):
    """The actuator mode with a 10 ms lag (lambda = -100 1/s, stable step 27.85 ms), integrated by vehicle.simulate
    from a 1e-4 rad deflection error (linear region: 1e-4 / 0.01 s is below the 0.175 rad/s rate limit)."""
    p = R2D4Params(deflection_lag=0.01)
    assert abs(max_stable_step(p) - RK4_LIMIT / 100.0) < 1e-12
    state = np.array([0.0, 0.0, 0.0, p.cruise_speed, 0.0, 0.0, 1e-4])
    z = -100.0 * dt
    amplification = 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24       # 1.375 at 30 ms, 0.648 at 25 ms
    from auv_current_env.currents import UniformCurrent

    end = simulate(state, 0.0, UniformCurrent(0.0, 0.0), 0.0, 5 * dt, dt, p)
    assert abs(end[6] - 1e-4 * amplification**5) < 1e-15
    assert bool(abs(end[6]) > 1e-4) == grows


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"mass": 50.0}, r"mass must be in \[494.612, 7913.8\] kg, 0.25 to 4 times the 1978.45 kg of water the hull "
                     r"displaces .* got 50"),
    ({"mass": 10.0}, r"mass must be in \[494.612, 7913.8\] kg.* got 10"),
    ({"inertia_zz": 1.0}, r"inertia_zz must be in \[249.171, 3986.73\] kg m\^2.* got 1"),
    ({"thrust": 1e300}, r"thrust=1e\+300 N and surge_drag=-53.9 kg/m give a still-water speed .* = 1.36209e\+149 "
                        r"m/s; it must be in \[0.05, 25\] m/s"),
    ({"surge_drag": -1e-300}, r"thrust=128.5 N and surge_drag=-1e-300 kg/m give a still-water speed .* "
                              r"1.13358e\+151 m/s; it must be in \[0.05, 25\] m/s"),
    ({"water_density": 1e300}, r"water_density must be in \[500, 2000\] kg/m\^3 .* got 1e\+300"),
    ({"design_speed": 1e-308}, r"design_speed must be in \[0.05, 25\] m/s .* got 1e-308"),
])
def test_meaningless_vehicle_parameters_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        R2D4Params(**kwargs)
    with pytest.raises(ValueError, match=message):
        AUVCurrentEnv(vehicle=kwargs)
    with pytest.raises(ValueError, match=message):
        gym.make_vec("auv_current_env/R2D4-v0", num_envs=2, vectorization_mode="vector_entry_point", vehicle=kwargs)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"reward_time_scale": 5e-324}, r"reward_time_scale must be in \[0.001, 1e\+09\] s .* got 5e-324"),
    ({"reward_time_scale": 1e300}, r"reward_time_scale must be in \[0.001, 1e\+09\] s"),
    ({"shaping": 1e300}, r"shaping must be a finite number >= 0 and <= 1000, got 1e\+300"),
    ({"vehicle": {"deflection_lag": 0.01}}, r"physics_dt=0.1 s is beyond RK4's stability limit for this vehicle: "
                                            r"the largest stable step is 0.02785 s"),
    ({"vehicle": {"thrust": 1.2e4}, "physics_dt": 0.5}, r"physics_dt=0.5 s is beyond RK4's stability limit"),
])
def test_meaningless_configurations_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        EnvConfig(**kwargs)
    with pytest.raises(ValueError, match=message):
        AUVCurrentVectorEnv(num_envs=2, **kwargs)


def test_configurations_at_the_limits_are_accepted_and_run():
    env = AUVCurrentEnv(vehicle={"deflection_lag": 0.01}, physics_dt=0.025)
    env.reset(seed=0)
    for _ in range(20):
        obs, reward, *_ = env.step(np.array([1.0]))
    assert np.all(np.isfinite(env.state)) and abs(env.state[6] - math.radians(20.0)) < 1e-9
    for kwargs in ({"reward_time_scale": 1e-3}, {"reward_time_scale": 1e9}, {"shaping": 1e3},
                   {"vehicle": {"mass": 494.7, "inertia_zz": 450.0}}, {"vehicle": {"design_speed": 0.05}}):
        env = AUVCurrentEnv(**kwargs)
        env.reset(seed=0)
        obs, reward, *_ = env.step(np.array([0.2]))
        assert np.all(np.isfinite(obs)) and math.isfinite(reward)


def test_a_reward_scale_that_would_overflow_with_the_domain_is_refused():
    from auv_current_env import currents as cur
    from auv_current_env.scenarios import Scenario

    huge = Scenario("huge", cur.UniformCurrent(0.0, 0.0), (0.0, 0.0), (1e14, 0.0), (-1e15, 1e15, -1e15, 1e15),
                    1000.0)
    # (1000 + 1) / 0.1 + 1 + 2.828e15 m / (1.544 m/s x 0.1 s) = 1.832e16
    with pytest.raises(ValueError, match=r"a step reward could reach 1.832e\+16, beyond 1e\+12"):
        AUVCurrentEnv(scenario=huge, reward_time_scale=0.1)


# -- everything shipped is still accepted ---------------------------------------------------------------------------

def _shipped_env_options():
    from agents.config import load_hyperparams

    for path in sorted((ROOT / "agents" / "hyperparams").glob("*.yml")):
        for key, entry in load_hyperparams(path).items():
            env_id = key if key.startswith("auv_current_env/") else "auv_current_env/R2D4-v0"
            yield f"{path.name}:{key}", env_id, dict(entry.get("env_kwargs") or {})
    import json

    for config in sorted((ROOT / "agents" / "pretrained").glob("*/config.json")):
        data = json.loads(config.read_text())
        for name in ("env_kwargs", "training_env_kwargs"):
            yield f"{config.parent.name}:{name}", data["env_id"], dict(data.get(name) or {})


@pytest.mark.parametrize(("where", "env_id", "options"), list(_shipped_env_options()),
                         ids=[w for w, _, _ in _shipped_env_options()])
def test_every_shipped_hyperparameter_and_pretrained_configuration_is_accepted(where, env_id, options):
    env = gym.make(env_id, **options)
    obs, _ = env.reset(seed=0)
    obs, reward, *_ = env.step(env.action_space.sample() * 0)
    assert np.all(np.isfinite(obs)) and math.isfinite(reward)


@pytest.mark.parametrize("path", sorted(str(p) for p in (ROOT / "auv_current_env" / "scenarios").glob("*.yml")),
                         ids=os.path.basename)
def test_every_shipped_scenario_file_is_accepted(path):
    pytest.importorskip("xarray")
    env = AUVCurrentEnv(scenario=path)
    env.reset(seed=0)
    obs, reward, *_ = env.step(np.array([0.0]))
    assert np.all(np.isfinite(obs)) and math.isfinite(reward)


@pytest.mark.parametrize("name", ["thruster_x", "fin_x"])
def test_lever_arms_off_the_hull_are_refused(name):
    # found by test_fuzz: thruster_x=-1e30 with no added masses was accepted and ended in numerical_error
    from auv_current_env.vehicle import R2D4Params

    with pytest.raises(ValueError, match=rf"{name} must be on the hull, in \[-2, 2\] m"):
        R2D4Params(**{name: -1e30})
    assert R2D4Params(**{name: -2.0}).hull_half_length == 2.0


@pytest.mark.parametrize("name", ["added_mass_surge", "added_mass_sway", "added_inertia_yaw"])
def test_added_masses_beyond_the_displaced_water_s_are_refused(name):
    # found by test_fuzz's exploration: added_mass_sway=1e300 was accepted; from ~1e10 kg the first step ended
    # left_domain ~1e7 m away (a silent wrong result)
    from auv_current_env.vehicle import R2D4Params

    with pytest.raises(ValueError, match=rf"{name} must be in \[0, "):
        R2D4Params(**{name: 1e300})
    R2D4Params(**{name: 0.0})  # none at all is a (poor) model, but a meaningful one
