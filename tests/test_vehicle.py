"""R2D4 model against the behaviour derived in docs/r2d4-model.md and against closed-form answers."""

import dataclasses
import math

import numpy as np
import pytest

from auv_current_env.currents import LinearCurrent, UniformCurrent
from auv_current_env.vehicle import (
    DELTA,
    PSI,
    R,
    R2D4Params,
    U,
    V,
    X,
    Y,
    cruise_state,
    derivative,
    ground_velocity,
    propulsive_energy,
    rk4_step,
    simulate,
)

STILL = UniformCurrent(0.0, 0.0)
PARAMS = R2D4Params()


def steady_turn(deflection_deg: float, seconds: float = 300.0):
    state = cruise_state(0.0, 0.0, 0.0)
    state = simulate(state, math.radians(deflection_deg), STILL, 0.0, seconds, 0.1)
    speed = math.hypot(state[U], state[V])
    return speed / abs(state[R]), math.degrees(state[R]), state


def test_still_water_speed_is_design_speed():
    state = cruise_state(0.0, 0.0, 0.0)
    state[U] = 0.2
    state = simulate(state, 0.0, STILL, 0.0, 120.0, 0.1)
    assert state[U] == pytest.approx(1.544, rel=0.005)
    assert PARAMS.cruise_speed == pytest.approx(1.544, rel=0.005)


def test_surge_time_constant_about_8_seconds():
    # Linearised surge: (m + A11) / (2 |X_uu| U0).
    state = cruise_state(0.0, 0.0, 0.0)
    state[U] = PARAMS.cruise_speed - 0.01
    tau = None
    for i in range(1, 400):
        state = rk4_step(state, 0.0, STILL, 0.0, 0.05)
        if PARAMS.cruise_speed - state[U] <= 0.01 * math.exp(-1.0):
            tau = i * 0.05
            break
    assert tau == pytest.approx(8.0, abs=0.5)


@pytest.mark.parametrize(("deflection", "radius_range", "rate_range"),
                         [(20.0, (22.0, 28.0), (3.0, 3.6)), (7.3, (60.0, 76.0), (1.1, 1.45))])
def test_steady_turn(deflection, radius_range, rate_range):
    radius, rate, _ = steady_turn(deflection)
    assert radius_range[0] <= radius <= radius_range[1]
    assert rate_range[0] <= rate <= rate_range[1]  # positive deflection turns counter-clockwise


def test_turn_is_symmetric():
    radius_p, rate_p, _ = steady_turn(10.0)
    radius_m, rate_m, _ = steady_turn(-10.0)
    assert rate_m == pytest.approx(-rate_p, rel=1e-9)
    assert radius_m == pytest.approx(radius_p, rel=1e-9)


def test_straight_line_stable():
    c = PARAMS.constants()
    from auv_current_env.vehicle import rhs

    def sway_yaw(vr):
        d = rhs(0.0, PARAMS.cruise_speed, vr[0], vr[1], 0.0, 0.0, 0, 0, 0, 0, 0, 0, c)
        return np.array([d[V], d[R]])

    eps = 1e-6
    jac = np.column_stack([(sway_yaw(e) - sway_yaw(-e)) / (2 * eps) for e in np.eye(2) * eps])
    eig = np.sort(np.linalg.eigvals(jac).real)
    assert np.all(eig < 0)
    assert eig == pytest.approx([-1.17, -0.30], abs=0.05)


def test_uniform_current_enters_only_through_kinematics():
    current = UniformCurrent(0.4, -0.7)
    rng = np.random.default_rng(3)
    start = cruise_state(rng.uniform(-50, 50, 16), rng.uniform(-50, 50, 16), rng.uniform(-3, 3, 16))
    cmd = rng.uniform(-0.3, 0.3, 16)
    moved = simulate(start, cmd, current, 0.0, 60.0, 0.1)
    still = simulate(start, cmd, STILL, 0.0, 60.0, 0.1)
    # Body motion identical; position shifted by exactly the current times the time.
    np.testing.assert_allclose(moved[..., 2:], still[..., 2:], rtol=0, atol=1e-12)
    np.testing.assert_allclose(moved[..., X] - still[..., X], 0.4 * 60.0, atol=1e-9)
    np.testing.assert_allclose(moved[..., Y] - still[..., Y], -0.7 * 60.0, atol=1e-9)
    # And instantaneously: ground velocity = water-relative velocity rotated + current.
    gu, gv = ground_velocity(moved, current)
    wu, wv = ground_velocity(moved, STILL)
    np.testing.assert_allclose(gu - wu, 0.4, atol=1e-12)
    np.testing.assert_allclose(gv - wv, -0.7, atol=1e-12)


def test_nonuniform_current_term_acts():
    # A pure strain (no vorticity): moving along +x through dv/dx = s the water the vehicle meets carries
    # a growing +y current, so the water-relative sway falls at exactly -s u (the -G_b nu_r term).
    strain = LinearCurrent(A=((0.0, 0.01), (0.01, 0.0)))
    state = cruise_state(0.0, 0.0, 0.0)
    d = derivative(state, 0.0, strain, 0.0)
    assert d[V] == pytest.approx(-0.01 * PARAMS.cruise_speed, rel=1e-12)
    assert d[R] == 0.0
    # With vorticity the hull feels a yaw rate relative to the water and the fins and cross flow react.
    shear = LinearCurrent(A=((0.0, 0.0), (-0.01544, 0.0)))
    assert derivative(state, 0.0, shear, 0.0)[R] != 0.0
    assert derivative(state, 0.0, UniformCurrent(0.3, 0.3), 0.0)[R] == 0.0
    # Without the terms, the current enters only through the kinematics, as in (2.1).
    kinematic = R2D4Params(current_gradient_terms=False)
    d_kin = derivative(state, 0.0, shear, 0.0, kinematic)
    d_still = derivative(state, 0.0, STILL, 0.0, kinematic)
    np.testing.assert_array_equal(d_kin[2:], d_still[2:])


def test_batch_matches_single():
    rng = np.random.default_rng(0)
    states = cruise_state(rng.uniform(-10, 10, 5), rng.uniform(-10, 10, 5), rng.uniform(-3, 3, 5))
    cmds = rng.uniform(-0.35, 0.35, 5)
    field = LinearCurrent(v0=(0.1, 0.2), A=((0.001, -0.002), (0.003, -0.001)))
    batch = simulate(states, cmds, field, 0.0, 10.0, 0.1)
    for k in range(5):
        single = simulate(states[k], cmds[k], field, 0.0, 10.0, 0.1)
        np.testing.assert_array_equal(batch[k], single)


def test_rk4_error_falls_sixteenfold_when_step_halves():
    field = LinearCurrent(v0=(0.2, 0.0), A=((0.0, 0.002), (-0.003, 0.0)))
    start = cruise_state(0.0, 0.0, 0.3)
    start[DELTA] = math.radians(5.0)
    # Smooth manoeuvre: constant command equal to the present deflection (no actuator kink).
    cmd = math.radians(5.0)
    ref = simulate(start, cmd, field, 0.0, 40.0, 0.0125)
    errors = [np.max(np.abs(simulate(start, cmd, field, 0.0, 40.0, dt) - ref)[:3]) for dt in (0.4, 0.2, 0.1)]
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    for ratio in ratios:
        assert 12.0 < ratio < 20.0


def test_actuator_lag_rate_and_saturation():
    state = cruise_state(0.0, 0.0, 0.0)
    # A 45-degree command saturates at 20 degrees and is reached at no more than 10 deg/s.
    history = []
    for _ in range(60):
        state = rk4_step(state, math.radians(45.0), STILL, 0.0, 0.1)
        history.append(state[DELTA])
    history = np.degrees(history)
    assert max(history) <= 20.0 + 1e-9
    assert history[-1] == pytest.approx(20.0, abs=0.05)
    assert np.max(np.diff(history)) <= 10.0 * 0.1 + 1e-9
    assert history[9] == pytest.approx(10.0, abs=1e-6)  # rate-limited for the first second


def test_energy_as_the_paper_counts_it():
    assert PARAMS.propulsive_power == pytest.approx(198.4, abs=0.05)
    assert propulsive_energy(518.2) / 1e3 == pytest.approx(102.8, abs=0.05)
    assert propulsive_energy(630.6) / 1e3 == pytest.approx(125.1, abs=0.05)


@pytest.mark.parametrize(("name", "value"), [("mass", 0.0), ("thrust", -1.0), ("water_density", math.nan),
                                             ("surge_drag", 10.0), ("max_deflection", 2.0),
                                             ("crossflow_nodes", 0), ("fin_area", -0.1),
                                             ("current_gradient_terms", 1.0)])
def test_params_validation_names_the_parameter(name, value):
    with pytest.raises(ValueError, match=name):
        dataclasses.replace(PARAMS, **{name: value})


def test_params_from_dict_rejects_unknown_keys_with_suggestion():
    with pytest.raises(ValueError, match="did you mean 'thrust'"):
        R2D4Params.from_dict({"thrustt": 100.0})
    assert R2D4Params.from_dict({"thrust": 100.0}).thrust == 100.0


def test_simulate_rejects_non_multiple_duration():
    with pytest.raises(ValueError, match="multiple of dt"):
        simulate(cruise_state(0, 0, 0), 0.0, STILL, 0.0, 1.05, 0.1)


def test_heading_state_indices():
    state = cruise_state(1.0, 2.0, 0.5)
    assert (state[X], state[Y], state[PSI]) == (1.0, 2.0, 0.5)
