"""PID heading autopilot on the R2D4 model."""

import math

import numpy as np
import pytest

from auv_current_env.autopilot import HeadingAutopilot, PIDGains, nomoto_gains, pid_command, wrap_angle
from auv_current_env.currents import LinearCurrent, UniformCurrent
from auv_current_env.vehicle import DELTA, PSI, R, cruise_state, rk4_step


def step_response(step_deg, field=None, seconds=120.0, start_heading=0.0):
    field = UniformCurrent(0, 0) if field is None else field
    autopilot = HeadingAutopilot()
    state = cruise_state(0.0, 0.0, start_heading)
    target = start_heading + math.radians(step_deg)
    headings, commands, deflections = [], [], []
    for i in range(round(seconds / 0.1)):
        cmd = autopilot(target, state[PSI], state[R], 0.1)
        state = rk4_step(state, cmd, field, i * 0.1, 0.1)
        headings.append(state[PSI])
        commands.append(cmd)
        deflections.append(state[DELTA])
    t = np.arange(1, len(headings) + 1) * 0.1
    error = np.degrees(wrap_angle(np.array(headings) - target))
    return t, error, np.degrees(commands), np.degrees(deflections)


def test_default_gains_are_the_nomoto_pole_placement():
    g = nomoto_gains()
    assert (PIDGains().kp, PIDGains().ki, PIDGains().kd) == pytest.approx((g.kp, g.ki, g.kd), rel=1e-4)
    assert PIDGains().setpoint_weight == pytest.approx(g.setpoint_weight, rel=1e-4)
    # Closed loop on the design model has the placed poles: double at -0.3, one at -0.03.
    K, T = 0.19, 2.5
    poles = np.roots([T, 1 + K * g.kd, K * g.kp, K * g.ki])
    assert np.sort(poles.real) == pytest.approx([-0.3, -0.3, -0.03], abs=1e-3)


@pytest.mark.parametrize("step", [30.0, -30.0])
def test_30_degree_step(step):
    t, error, commands, deflections = step_response(step)
    outside = np.nonzero(np.abs(error) > 0.02 * abs(step))[0]
    settle = t[outside[-1]] if outside.size else 0.0
    assert settle < 40.0
    overshoot = np.max(np.sign(step) * error) / abs(step)
    assert overshoot < 0.05
    assert np.max(np.abs(commands)) <= 20.0 + 1e-9
    assert np.max(np.abs(deflections)) <= 20.0 + 1e-9
    rise_start = t[np.argmax(np.abs(error) <= 0.9 * abs(step))]
    rise_end = t[np.argmax(np.abs(error) <= 0.1 * abs(step))]
    assert 8.0 < rise_end - rise_start < 18.0


def test_small_step_is_not_overshooting():
    _, error, _, _ = step_response(5.0)
    assert np.max(error) < 0.05 * 5.0


def test_step_across_the_wrap():
    # From 170 deg to -170 deg is a 20-degree turn to port, not 340 degrees to starboard.
    t, error, commands, _ = step_response(20.0, start_heading=math.radians(170.0))
    assert commands[0] > 0
    assert abs(error[-1]) < 0.1


def test_heading_held_in_beam_current():
    # A sheared beam current (non-uniform, so it does act on the hull) must not push the heading off.
    beam = LinearCurrent(v0=(0.0, 0.6), A=((0.0, 0.0), (-0.004, 0.0)))
    t, error, _, deflections = step_response(0.0, field=beam, seconds=300.0)
    # The sudden exposure to the shear's vorticity costs under 3 degrees; the integrator then removes it.
    assert np.max(np.abs(error)) < 3.0
    assert np.max(np.abs(error[t > 120])) < 0.1
    assert abs(error[-1]) < 0.02
    assert np.max(np.abs(deflections)) < 20.0


def test_integrator_does_not_wind_up_in_a_long_turn():
    # A 170-degree turn saturates for a long time; the integrator must not build up and overshoot.
    _, error, _, _ = step_response(170.0, seconds=150.0)
    assert np.max(error) < 0.05 * 170.0


def test_pid_command_is_vectorised():
    cmd, integral, ref = pid_command(np.zeros(4), np.array([0.1, -0.1, 0.5, -2.0]), np.zeros(4),
                                     np.zeros(4), np.full(4, np.nan), 0.1)
    assert cmd.shape == integral.shape == ref.shape == (4,)
    assert np.all(np.abs(cmd) <= math.radians(20.0))
    assert cmd[0] < 0 < cmd[1]


def test_wrap_angle():
    np.testing.assert_allclose(wrap_angle([math.pi, -math.pi, 3 * math.pi, 0.5]), [math.pi, math.pi, math.pi, 0.5])


@pytest.mark.parametrize("name", ["kp", "ki", "kd", "max_deflection"])
def test_gains_validation(name):
    with pytest.raises(ValueError, match=name):
        PIDGains(**{name: -1.0})
