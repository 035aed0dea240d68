"""Closed-form checks of the pure heading laws in baselines.guidance."""

import math

import numpy as np
import pytest
from conftest import U0

from baselines.guidance import (
    cross_track_current,
    heading_difference,
    intercept_heading,
    line_angle,
    pn_heading,
    tracking_correction,
    tracking_heading,
    wrap_2pi,
    wrap_angle,
)

START = (-186.0, 366.0)
GOAL = (0.0, 0.0)


def test_pn_heading_from_shear_start_is_paper_value():
    psi = pn_heading(START[0], START[1], GOAL)
    assert np.rad2deg(wrap_2pi(psi)) == pytest.approx(296.94, abs=0.005)  # Table III, PN initial heading
    assert -np.pi < psi <= np.pi


def test_pn_heading_points_at_goal_and_is_finite_at_goal():
    x = np.array([1.0, 0.0, -1.0, 0.0, 0.0])
    y = np.array([0.0, 1.0, 0.0, -1.0, 0.0])
    psi = pn_heading(x, y, (0.0, 0.0))
    np.testing.assert_allclose(psi[:4], [np.pi, -np.pi / 2, 0.0, np.pi / 2], atol=1e-15)
    assert psi[4] == 0.0  # at the goal: atan2(0, 0), not NaN


def test_wrap_angle_range_and_values():
    a = np.linspace(-20.0, 20.0, 4001)
    w = wrap_angle(a)
    assert np.all(w > -np.pi) and np.all(w <= np.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)
    assert wrap_angle(np.pi) == np.pi
    assert wrap_angle(-np.pi) == np.pi
    assert wrap_angle(3 * np.pi / 2) == pytest.approx(-np.pi / 2)
    w2 = wrap_2pi(np.array([-1e-18, -np.pi / 2, 2 * np.pi, 7.0]))
    assert np.all(w2 >= 0) and np.all(w2 < 2 * np.pi)
    np.testing.assert_allclose(w2[1:], [3 * np.pi / 2, 0.0, 7.0 - 2 * np.pi])


def test_heading_difference_takes_short_way_round():
    assert heading_difference(np.deg2rad(350), np.deg2rad(10)) == pytest.approx(np.deg2rad(-20))
    assert heading_difference(np.deg2rad(10), np.deg2rad(350)) == pytest.approx(np.deg2rad(20))


@pytest.mark.parametrize("line_deg", [0.0, 37.0, 135.0, -100.0])
@pytest.mark.parametrize("cross", [-1.2, -0.3, 0.0, 0.9])
def test_tracking_on_line_in_cross_current_moves_along_line(line_deg, cross):
    th = np.deg2rad(line_deg)
    start = np.array([10.0, -20.0])
    goal = start + 500.0 * np.array([np.cos(th), np.sin(th)])
    t_hat = np.array([np.cos(th), np.sin(th)])
    n_hat = np.array([-np.sin(th), np.cos(th)])
    current = cross * n_hat + 0.4 * t_hat  # a uniform current with along-line and cross-line parts
    s = np.linspace(0.05, 0.95, 7)[:, None]
    pts = start + s * (goal - start)  # points on the line
    psi = tracking_heading(pts[:, 0], pts[:, 1], start, goal, current[0], current[1], U0)
    ground = U0 * np.stack([np.cos(psi), np.sin(psi)], axis=-1) + current
    np.testing.assert_allclose(ground @ n_hat, 0.0, atol=1e-12)  # normal component cancelled exactly
    assert np.all(ground @ t_hat > 0)  # and it makes progress toward the goal


def test_tracking_correction_saturates():
    start, goal = (0.0, 0.0), (100.0, 0.0)  # line along +x, normal +y
    # cross current 2 m/s > speed: the correction saturates at -pi/2 (point straight into it)
    psi = tracking_heading(50.0, 0.0, start, goal, 0.0, 2.0, 1.0)
    assert psi == pytest.approx(-np.pi / 2)
    # a cap below pi/2 binds before the vehicle's speed does
    cap = np.deg2rad(30.0)
    psi = tracking_heading(50.0, 0.0, start, goal, 0.0, 0.9, 1.0, max_correction=cap)
    assert psi == pytest.approx(-cap)
    psi = tracking_heading(50.0, 0.0, start, goal, 0.0, -0.4, 1.0, max_correction=cap)
    assert psi == pytest.approx(np.arcsin(0.4))  # within the cap: exact cancellation
    assert tracking_correction(5.0, 1.0) == pytest.approx(np.pi / 2)
    assert tracking_correction(-5.0, 1.0, max_correction=0.1) == pytest.approx(-0.1)


def test_tracking_no_nan_for_strong_currents_and_degenerate_geometry():
    rng = np.random.default_rng(0)
    x, y = rng.normal(0, 300, (2, 1000))
    u, v = rng.normal(0, 50, (2, 1000))  # currents up to ~30 x the vehicle speed
    psi = tracking_heading(x, y, START, GOAL, u, v, U0)
    assert np.all(np.isfinite(psi))
    # at the goal, and with start == goal, and with huge currents
    assert np.isfinite(tracking_heading(0.0, 0.0, START, GOAL, 1e300, -1e300, U0))
    assert np.isfinite(tracking_heading(3.0, 4.0, GOAL, GOAL, 2.0, 2.0, U0))
    assert np.isfinite(line_angle(GOAL, GOAL))


def test_vectorised_shapes_broadcast():
    x = np.zeros((4, 1))
    y = np.linspace(-1, 1, 5)[None, :]
    assert pn_heading(x, y, GOAL).shape == (4, 5)
    u = np.full((4, 5), 0.3)
    assert tracking_heading(x, y, START, GOAL, u, 0.1, U0).shape == (4, 5)
    goals = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])
    np.testing.assert_allclose(pn_heading(np.zeros(3), np.zeros(3), goals), [0.0, np.pi / 2, np.pi])
    assert cross_track_current(START, GOAL, np.ones(6), np.zeros(6)).shape == (6,)
    assert wrap_angle(np.zeros((2, 3))).shape == (2, 3)


def test_invalid_parameters_raise():
    with pytest.raises(ValueError, match="speed"):
        tracking_heading(0.0, 0.0, START, GOAL, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="max_correction"):
        tracking_heading(0.0, 0.0, START, GOAL, 0.0, 0.0, 1.0, max_correction=2.0)
    with pytest.raises(ValueError, match="goal"):
        pn_heading(0.0, 0.0, (1.0, 2.0, 3.0))


@pytest.mark.parametrize("los_deg", [0.0, 35.0, -120.0, 180.0])
@pytest.mark.parametrize("cross", [-0.9, -0.3, 0.0, 0.6])
def test_intercept_heading_makes_the_ground_velocity_point_at_the_goal(los_deg, cross):
    """In a current with component ``cross`` across the line of sight and 0.4 m/s along it, the intercept heading
    psi = los - asin(cross / U0) cancels the cross component: the ground velocity is along the line of sight."""
    los = math.radians(los_deg)
    x, y = 10.0, -20.0
    goal = (x + 300.0 * math.cos(los), y + 300.0 * math.sin(los))
    n = (-math.sin(los), math.cos(los))
    u = cross * n[0] + 0.4 * math.cos(los)
    v = cross * n[1] + 0.4 * math.sin(los)
    psi = float(intercept_heading(x, y, goal, u, v, U0))
    assert psi == pytest.approx(float(wrap_angle(los - math.asin(cross / U0))), abs=1e-12)
    gx, gy = U0 * math.cos(psi) + u, U0 * math.sin(psi) + v
    assert -math.sin(los) * gx + math.cos(los) * gy == pytest.approx(0.0, abs=1e-12)
    assert math.cos(los) * gx + math.sin(los) * gy > 0
