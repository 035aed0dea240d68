"""Tests of the current fields: exact gradients, closed-form kinematics, the paper's vortical sources (5.3) and
Table IV, the gridded interpolant, broadcasting, superposition and input validation."""

from __future__ import annotations

import math
import warnings
from decimal import Decimal, localcontext

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.interpolate import RectBivariateSpline
from scipy.optimize import brentq

from auv_current_env.currents import (
    M2_PERIOD,
    PAPER_TABLE_IV,
    CurrentField,
    DoubleGyre,
    Field,
    FunctionField,
    GriddedField,
    LinearCurrent,
    RankineVortex,
    SumField,
    TidalCurrent,
    UniformCurrent,
    VorticalSource,
    shear_current,
)

# Peak of the Lamb-Oseen speed profile g(s) = (1 - exp(-s^2)) / s, found independently of the module's
# Lambert-W closed form: g'(s) = 0 where exp(s^2) - 1 = 2 s^2 (a well-conditioned root, unlike the flat maximum).
PEAK_S = math.sqrt(brentq(lambda w: math.expm1(w) - 2.0 * w, 0.5, 2.0, xtol=1e-15, rtol=1e-15))
PEAK_G = -math.expm1(-PEAK_S ** 2) / PEAK_S

FAST = settings(max_examples=60, deadline=None)


def finite_difference_gradient(field, x, y, t, h):
    """Fourth-order central differences of ``field.velocity``: error ~ h^4 f^(5) / 30."""

    def diff(dx, dy):
        u2, v2 = field.velocity(x + 2 * dx, y + 2 * dy, t)
        u1, v1 = field.velocity(x + dx, y + dy, t)
        um1, vm1 = field.velocity(x - dx, y - dy, t)
        um2, vm2 = field.velocity(x - 2 * dx, y - 2 * dy, t)
        return ((8 * (u1 - um1) - (u2 - um2)) / (12 * h), (8 * (v1 - vm1) - (v2 - vm2)) / (12 * h))

    du_dx, dv_dx = diff(h, 0.0)
    du_dy, dv_dy = diff(0.0, h)
    return np.array([du_dx, du_dy, dv_dx, dv_dy])


def assert_gradient_matches_differences(field, x, y, t, h, scale, rtol=1e-8, atol_factor=1e-8):
    """The analytic gradient equals the finite differences within ``rtol |g| + atol_factor * scale`` [1/s]."""
    analytic = np.array(field.gradient(x, y, t))
    numeric = finite_difference_gradient(field, x, y, t, h)
    np.testing.assert_allclose(analytic, numeric, rtol=rtol, atol=atol_factor * scale)


def polar_point(x0, y0, r, angle):
    return x0 + r * math.cos(angle), y0 + r * math.sin(angle)


strengths = st.floats(-50.0, 50.0)
circulations = st.floats(-100.0, 100.0).filter(lambda c: abs(c) > 1e-3)  # [m^2/s]; no subnormal scales
centres = st.floats(-1000.0, 1000.0)
angles = st.floats(0.0, 2 * math.pi)


# --------------------------------------------------------------------------------------------------------------
# Vortical source (5.3)
# --------------------------------------------------------------------------------------------------------------

@st.composite
def cored_sources(draw):
    m, K = draw(strengths), draw(strengths)
    assume(math.hypot(m, K) > 1e-2)
    x0, y0 = draw(centres), draw(centres)
    if draw(st.booleans()):
        return VorticalSource(x0, y0, m, K, speed_limit=draw(st.floats(0.05, 3.0)))
    return VorticalSource(x0, y0, m, K, core_radius=draw(st.floats(0.5, 500.0)))


@FAST
@given(cored_sources(), st.floats(-3.0, 2.0), angles)
def test_cored_source_gradient_matches_finite_differences(source, log_r, angle):
    rc = source.core_radius
    r = rc * 10.0 ** log_r
    x, y = polar_point(source.x0, source.y0, r, angle)
    length = max(r, rc)  # the field varies on the scale of the core inside it and of r outside
    assert_gradient_matches_differences(source, x, y, 0.0, 1e-3 * length, source.strength / length ** 2)


@FAST
@given(strengths, strengths, centres, centres, st.floats(-2.0, 4.0), angles)
def test_singular_source_gradient_matches_finite_differences(m, K, x0, y0, log_r, angle):
    assume(math.hypot(m, K) > 1e-2)
    source = VorticalSource(x0, y0, m, K)
    r = 10.0 ** log_r
    x, y = polar_point(x0, y0, r, angle)
    assert_gradient_matches_differences(source, x, y, 0.0, 1e-3 * r, source.strength / r ** 2)


@FAST
@given(strengths, strengths, centres, centres, st.floats(-2.0, 4.0), angles)
def test_singular_source_is_paper_eq_5_3_and_irrotational_and_divergence_free(m, K, x0, y0, log_r, angle):
    assume(math.hypot(m, K) > 1e-2)
    source = VorticalSource(x0, y0, m, K)
    r = 10.0 ** log_r
    x, y = polar_point(x0, y0, r, angle)
    dx, dy = x - x0, y - y0
    u, v = source.velocity(x, y)
    assert u == pytest.approx((m * dx - K * dy) / (dx * dx + dy * dy), rel=1e-12, abs=1e-14 * source.strength / r)
    assert v == pytest.approx((m * dy + K * dx) / (dx * dx + dy * dy), rel=1e-12, abs=1e-14 * source.strength / r)
    scale = source.strength / r ** 2
    assert abs(source.divergence(x, y)) <= 1e-12 * scale
    assert abs(source.vorticity(x, y)) <= 1e-12 * scale


@FAST
@given(cored_sources(), st.floats(-3.0, 1.0), angles)
def test_cored_source_divergence_and_vorticity_closed_forms(source, log_r, angle):
    rc = source.core_radius
    r = rc * 10.0 ** log_r
    x, y = polar_point(source.x0, source.y0, r, angle)
    core = math.exp(-(r / rc) ** 2) / rc ** 2
    scale = source.strength / rc ** 2
    assert source.divergence(x, y) == pytest.approx(2 * source.m * core, rel=1e-9, abs=1e-12 * scale)
    assert source.vorticity(x, y) == pytest.approx(2 * source.K * core, rel=1e-9, abs=1e-12 * scale)


def line_integrals(field, x0, y0, radius, n=4096):
    """Circulation and outward flux [m^2/s] around a circle; the trapezoid rule is spectral on it."""
    theta = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    u, v = field.velocity(x0 + radius * np.cos(theta), y0 + radius * np.sin(theta))
    circulation = np.mean(-u * np.sin(theta) + v * np.cos(theta)) * 2 * np.pi * radius
    flux = np.mean(u * np.cos(theta) + v * np.sin(theta)) * 2 * np.pi * radius
    return circulation, flux


@pytest.mark.parametrize("radius_in_cores", [0.3, 1.0, 2.0, 10.0])
def test_circulation_and_flux_of_cored_source(radius_in_cores):
    source = VorticalSource(12.0, -7.0, m=-20.0, K=25.0, core_radius=30.0)
    enclosed = -math.expm1(-radius_in_cores ** 2)  # fraction of the core's vorticity/divergence inside
    circulation, flux = line_integrals(source, 12.0, -7.0, radius_in_cores * 30.0)
    assert circulation == pytest.approx(2 * math.pi * 25.0 * enclosed, rel=1e-10)
    assert flux == pytest.approx(2 * math.pi * -20.0 * enclosed, rel=1e-10)


def test_circulation_and_flux_of_singular_source_at_any_radius():
    source = VorticalSource(0.0, 0.0, m=-20.0, K=-25.0)
    for radius in (0.1, 40.0, 1e4):
        circulation, flux = line_integrals(source, 0.0, 0.0, radius)
        assert circulation == pytest.approx(2 * math.pi * -25.0, rel=1e-12)
        assert flux == pytest.approx(2 * math.pi * -20.0, rel=1e-12)


def test_vorticity_integrated_over_the_core_equals_the_circulation():
    # Stokes: the area integral of 2K/rc^2 exp(-r^2/rc^2) out to R is the circulation 2 pi K (1 - exp(-R^2/rc^2))
    source = VorticalSource(0.0, 0.0, m=0.0, K=15.0, core_radius=10.0)
    r = np.linspace(0.0, 25.0, 20001)
    vorticity = source.vorticity(r, 0.0)
    area_integral = np.trapezoid(vorticity * 2 * np.pi * r, r)
    circulation, _ = line_integrals(source, 0.0, 0.0, 25.0)
    assert area_integral == pytest.approx(circulation, rel=1e-7)


@settings(max_examples=25, deadline=None)
@given(strengths, strengths, st.floats(0.05, 3.0))
def test_speed_limit_is_reached_and_never_exceeded(m, K, limit):
    assume(math.hypot(m, K) > 1e-2)
    source = VorticalSource(3.0, -4.0, m, K, speed_limit=limit)
    r = np.linspace(0.0, 20.0 * source.core_radius, 200001)
    angle = 0.7
    speed = source.speed(3.0 + r * math.cos(angle), -4.0 + r * math.sin(angle))
    assert np.max(speed) <= limit * (1 + 1e-12)
    assert np.max(speed) >= limit * (1 - 1e-6)
    assert source.peak_speed == pytest.approx(limit, rel=1e-14)
    assert source.core_radius == pytest.approx(source.strength * PEAK_G / limit, rel=1e-12)
    assert source.peak_radius == pytest.approx(PEAK_S * source.core_radius, rel=1e-9)
    assert source.speed(3.0 + source.peak_radius, -4.0) == pytest.approx(limit, rel=1e-12)


def test_table_iv_sources():
    # The limits in Table IV are the speed of (5.3) at r = 40 m, to the table's four digits ...
    for row in PAPER_TABLE_IV.values():
        assert math.hypot(row.m, row.K) / 40.0 == pytest.approx(row.speed_limit, abs=5e-5)
    first = VorticalSource.paper_table_iv(1, 100.0, -50.0)
    second = VorticalSource.paper_table_iv(2, -100.0, 50.0)
    assert (first.m, first.K, first.peak_speed) == (-20.0, -25.0, pytest.approx(0.8004, rel=1e-14))
    assert (second.m, second.K, second.peak_speed) == (-20.0, 20.0, pytest.approx(0.7071, rel=1e-14))
    assert (first.x0, first.y0, second.x0, second.y0) == (100.0, -50.0, -100.0, 50.0)
    # ... so both sources get the same core, rc = 40 g(s*) = 25.527 m, up to that rounding.
    assert first.core_radius == pytest.approx(40.0 * PEAK_G, rel=5e-5)
    assert second.core_radius == pytest.approx(40.0 * PEAK_G, rel=5e-5)
    assert first.core_radius == pytest.approx(second.core_radius, rel=5e-5)
    assert first.core_radius == pytest.approx(25.527, abs=1e-3)


@pytest.mark.parametrize("index", [1, 2])
def test_table_iv_far_field_matches_eq_5_3(index):
    cored = VorticalSource.paper_table_iv(index, 0.0, 0.0)
    singular = VorticalSource(0.0, 0.0, cored.m, cored.K)
    rc = cored.core_radius
    # the core factor (1 - exp(-a)), a = r^2/rc^2, changes the speed S/r by S/r exp(-a) and the gradient by
    # at most ~(1 + 2a) exp(-a) S/r^2
    for r_in_cores in (4.0, 10.0, 1e3):
        r = r_in_cores * rc
        a = r_in_cores ** 2
        x, y = polar_point(0.0, 0.0, r, 2.1)
        np.testing.assert_allclose(cored.velocity(x, y), singular.velocity(x, y), rtol=0,
                                   atol=(1.01 * math.exp(-a) + 1e-15) * cored.strength / r)
        np.testing.assert_allclose(cored.gradient(x, y), singular.gradient(x, y), rtol=0,
                                   atol=(3 * (1 + 2 * a) * math.exp(-a) + 1e-14) * cored.strength / r ** 2)
    # and at r = 4 rc the difference is really there, exp(-16) ~ 1e-7 relative
    x, y = 4.0 * rc, 0.0
    assert abs(cored.speed(x, y) / singular.speed(x, y) - 1 + math.exp(-16.0)) < 1e-14


def test_cored_source_is_exact_and_finite_at_its_centre():
    source = VorticalSource(5.0, 6.0, m=-20.0, K=-25.0, core_radius=25.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no 0/0 or overflow warnings either
        u, v = source.velocity(5.0, 6.0)
        gradient = source.gradient(5.0, 6.0)
    assert (u, v) == (0.0, 0.0)
    # the limit r -> 0 of (5.3) times (1 - exp(-r^2/rc^2)) is solid-body rotation plus uniform expansion
    np.testing.assert_allclose(gradient, np.array([-20.0, 25.0, -25.0, -20.0]) / 625.0, rtol=1e-15)
    # and approaching the centre the gradient tends to that value smoothly
    for r in (1e-300, 1e-150, 1e-8, 1e-4):
        np.testing.assert_allclose(source.gradient(5.0 + r, 6.0), gradient, rtol=2e-9, atol=0)


def reference_gradient_on_x_axis(m, K, rc, r):
    """``du/dx`` and ``dv/dx`` on the ray y = y0, x = x0 + r, in 50-digit decimal arithmetic."""
    with localcontext() as ctx:
        ctx.prec = 50
        m, K, rc, r = Decimal(m), Decimal(K), Decimal(rc), Decimal(r)
        q = r * r
        a = q / (rc * rc)
        h = (1 - (-a).exp()) / q
        dh = ((-a).exp() * a - (1 - (-a).exp())) / (q * q)
        return float(m * h + 2 * m * r * r * dh), float(K * h + 2 * K * r * r * dh)


@pytest.mark.parametrize("a", [1e-12, 1e-6, 3e-3, 0.00999999, 0.01, 0.0100001, 0.03, 0.5, 2.0, 30.0])
def test_cored_source_gradient_is_accurate_across_the_series_switch(a):
    # The core profile switches from a Taylor series to the closed form at r^2/rc^2 = 1e-2: no jump, no
    # cancellation on either side.
    m, K, rc = -20.0, 25.0, 7.0
    r = rc * math.sqrt(a)
    source = VorticalSource(0.0, 0.0, m, K, core_radius=rc)
    du_dx, _, dv_dx, _ = source.gradient(r, 0.0)
    ref_du_dx, ref_dv_dx = reference_gradient_on_x_axis(m, K, rc, r)
    assert du_dx == pytest.approx(ref_du_dx, rel=1e-13)
    assert dv_dx == pytest.approx(ref_dv_dx, rel=1e-13)


def test_singular_source_at_its_centre_raises_instead_of_nan():
    source = VorticalSource(1.0, 2.0, m=-20.0, K=20.0)
    with pytest.raises(ValueError, match="centre"):
        source.velocity(np.array([0.0, 1.0]), np.array([0.0, 2.0]))
    with pytest.raises(ValueError, match="speed_limit or core_radius"):
        source.gradient(1.0, 2.0)
    assert source.core_radius is None and source.peak_radius is None
    assert source.peak_speed == math.inf


def test_zero_strength_source_is_the_zero_field_even_at_its_centre():
    for source in (VorticalSource(0.0, 0.0, 0.0, 0.0), VorticalSource(0.0, 0.0, 0.0, 0.0, core_radius=3.0)):
        assert source.velocity(0.0, 0.0) == (0.0, 0.0)
        assert np.all(np.array(source.gradient([0.0, 4.0], [0.0, 1.0])) == 0.0)
        assert source.peak_speed == 0.0


def test_vortical_source_sense_of_rotation_and_sink():
    # K > 0 turns anticlockwise; m < 0 draws water in
    u, v = VorticalSource(0.0, 0.0, m=0.0, K=1.0, core_radius=1.0).velocity(10.0, 0.0)
    assert u == pytest.approx(0.0, abs=1e-15) and v > 0
    u, v = VorticalSource(0.0, 0.0, m=-1.0, K=0.0, core_radius=1.0).velocity(10.0, 0.0)
    assert u < 0 and v == pytest.approx(0.0, abs=1e-15)


# --------------------------------------------------------------------------------------------------------------
# Rankine vortex
# --------------------------------------------------------------------------------------------------------------

@FAST
@given(circulations, st.floats(1.0, 500.0), centres, centres, st.floats(-3.0, 1.5), angles)
def test_rankine_gradient_matches_finite_differences_off_the_rim(circulation, radius, x0, y0, log_r, angle):
    vortex = RankineVortex(x0, y0, circulation, radius)
    r = radius * 10.0 ** log_r
    length = max(r, radius)
    h = 1e-4 * length
    assume(abs(r - radius) > 1e-3 * length)  # the stencil (+-2h) must not straddle the rim
    x, y = polar_point(x0, y0, r, angle)
    assert_gradient_matches_differences(vortex, x, y, 0.0, h, abs(circulation) / length ** 2)


@FAST
@given(circulations, st.floats(1.0, 500.0), st.floats(-3.0, 1.5), angles)
def test_rankine_vorticity_and_divergence(circulation, radius, log_r, angle):
    vortex = RankineVortex(-3.0, 8.0, circulation, radius)
    r = radius * 10.0 ** log_r
    x, y = polar_point(-3.0, 8.0, r, angle)
    scale = abs(circulation) / max(r, radius) ** 2
    expected = circulation / (math.pi * radius ** 2) if r < radius * (1 - 1e-12) else 0.0
    if abs(r - radius) > 1e-9 * radius:
        assert vortex.vorticity(x, y) == pytest.approx(expected, rel=1e-12, abs=1e-12 * scale)
    assert abs(vortex.divergence(x, y)) <= 1e-12 * scale
    speed = abs(circulation) * (r / radius ** 2 if r <= radius else 1 / r) / (2 * math.pi)
    assert vortex.speed(x, y) == pytest.approx(speed, rel=1e-12)


def test_rankine_velocity_is_continuous_at_the_rim_and_peaks_there():
    vortex = RankineVortex(0.0, 0.0, circulation=2 * math.pi * 50.0, core_radius=50.0)
    assert vortex.peak_speed == pytest.approx(1.0)
    inside = vortex.speed(50.0 * (1 - 1e-12), 0.0)
    outside = vortex.speed(50.0 * (1 + 1e-12), 0.0)
    assert inside == pytest.approx(1.0, rel=1e-11) and outside == pytest.approx(1.0, rel=1e-11)
    r = np.linspace(0.0, 500.0, 10001)
    assert np.max(vortex.speed(r, 0.0)) == pytest.approx(1.0, rel=1e-12)
    _, v = vortex.velocity(10.0, 0.0)
    assert v > 0  # positive circulation turns anticlockwise
    np.testing.assert_allclose(line_integrals(vortex, 0.0, 0.0, 80.0), (2 * math.pi * 50.0, 0.0), atol=1e-9)


# --------------------------------------------------------------------------------------------------------------
# Double gyre
# --------------------------------------------------------------------------------------------------------------

@st.composite
def double_gyres(draw):
    omega = draw(st.sampled_from([0.0, 1.0])) * draw(st.floats(1e-4, 0.1))
    amplitude = draw(st.floats(-2.0, 2.0).filter(lambda a: abs(a) > 1e-3))
    return DoubleGyre(amplitude=amplitude, length=draw(st.floats(10.0, 1e4)),
                      epsilon=draw(st.floats(0.0, 0.49)), omega=omega,
                      x0=draw(centres), y0=draw(centres))


@FAST
@given(double_gyres(), st.floats(-0.5, 2.5), st.floats(-0.5, 1.5), st.floats(0.0, 1e4))
def test_double_gyre_gradient_matches_finite_differences(gyre, xs, ys, t):
    x, y = gyre.x0 + xs * gyre.length, gyre.y0 + ys * gyre.length
    scale = 4 * math.pi * abs(gyre.amplitude) / gyre.length
    assert_gradient_matches_differences(gyre, x, y, t, 1e-4 * gyre.length, scale)
    # and it is divergence-free everywhere
    assert abs(gyre.divergence(x, y, t)) <= 1e-12 * scale


@FAST
@given(double_gyres(), st.floats(0.0, 2.0), st.floats(0.0, 1.0), st.floats(0.0, 1e4))
def test_double_gyre_velocity_derives_from_its_stream_function(gyre, xs, ys, t):
    x, y = gyre.x0 + xs * gyre.length, gyre.y0 + ys * gyre.length
    h = 1e-4 * gyre.length

    def d(dx, dy):
        return (8 * (gyre.stream_function(x + dx, y + dy, t) - gyre.stream_function(x - dx, y - dy, t))
                - (gyre.stream_function(x + 2 * dx, y + 2 * dy, t) - gyre.stream_function(x - 2 * dx, y - 2 * dy, t))
                ) / (12 * h)

    u, v = gyre.velocity(x, y, t)
    scale = 3 * abs(gyre.amplitude)
    assert u == pytest.approx(-d(0.0, h), rel=1e-7, abs=1e-9 * scale)
    assert v == pytest.approx(d(h, 0.0), rel=1e-7, abs=1e-9 * scale)


def test_double_gyre_amplitude_is_the_steady_peak_speed():
    gyre = DoubleGyre(amplitude=0.6, length=1000.0)
    assert gyre.steady
    assert gyre.stream_amplitude == pytest.approx(0.6 * 1000.0 / math.pi)
    xs, ys = np.meshgrid(np.linspace(0, 2000, 801), np.linspace(0, 1000, 401))
    speed = gyre.speed(xs, ys)
    assert np.max(speed) <= 0.6 * (1 + 1e-12)
    for point in ((500.0, 0.0), (1500.0, 1000.0), (1000.0, 500.0)):
        assert gyre.speed(*point) == pytest.approx(0.6, rel=1e-12)
    # walls are streamlines: no flow through them
    edge = np.linspace(0, 2000, 101)
    assert np.max(np.abs(gyre.velocity(edge, 0.0)[1])) < 1e-15
    assert np.max(np.abs(gyre.velocity(0.0, edge / 2)[0])) < 1e-15
    # left gyre clockwise, right gyre anticlockwise
    assert gyre.vorticity(500.0, 500.0) < 0 < gyre.vorticity(1500.0, 500.0)


def test_double_gyre_time_dependence():
    period = 600.0
    gyre = DoubleGyre(amplitude=0.5, length=1000.0, epsilon=0.25, omega=2 * math.pi / period)
    assert not gyre.steady
    assert DoubleGyre(0.5, 1000.0, epsilon=0.25).steady and DoubleGyre(0.5, 1000.0, omega=0.1).steady
    x, y = np.meshgrid(np.linspace(0, 2000, 41), np.linspace(0, 1000, 21))
    np.testing.assert_allclose(gyre.velocity(x, y, 123.0), gyre.velocity(x, y, 123.0 + period), atol=1e-12)
    # at t = period/4 the dividing line has moved away from x' = 1 ...
    assert not np.allclose(gyre.velocity(x, y, period / 4), gyre.velocity(x, y, 0.0))
    # ... and at t = 0 the perturbed field equals the steady one
    np.testing.assert_allclose(gyre.velocity(x, y, 0.0), DoubleGyre(0.5, 1000.0).velocity(x, y), atol=1e-15)
    # the speed bound stated in the docstring
    speed = np.max([gyre.speed(x, y, t) for t in np.linspace(0, period, 25)])
    assert 0.5 < speed <= 0.5 * (1 + 2 * 0.25)


# --------------------------------------------------------------------------------------------------------------
# Tidal, linear and user fields
# --------------------------------------------------------------------------------------------------------------

@FAST
@given(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1), st.floats(60.0, 1e5),
       st.floats(-math.pi, math.pi), st.floats(-1e6, 1e6))
def test_tidal_current(mean_u, mean_v, amp_u, amp_v, period, phase, t):
    tide = TidalCurrent(mean=(mean_u, mean_v), amplitude=(amp_u, amp_v), period=period, phase=phase)
    factor = math.cos(2 * math.pi * t / period + phase)
    x = np.array([-500.0, 0.0, 3e4])
    u, v = tide.velocity(x, 7.0, t)
    np.testing.assert_allclose(u, mean_u + amp_u * factor, atol=1e-9)
    np.testing.assert_allclose(v, mean_v + amp_v * factor, atol=1e-9)
    assert np.all(np.array(tide.gradient(x, 7.0, t)) == 0.0)
    assert np.all(finite_difference_gradient(tide, x, 7.0, t, 1.0) == 0.0)
    assert tide.steady == (amp_u == 0.0 and amp_v == 0.0)


def test_tidal_current_defaults_to_m2_and_varies_in_time():
    tide = TidalCurrent(mean=(0.1, 0.0), amplitude=(0.5, -0.2))
    assert tide.period == M2_PERIOD == 44712.0
    assert not tide.steady
    np.testing.assert_allclose(tide.velocity(0.0, 0.0, 0.0), (0.6, -0.2))
    np.testing.assert_allclose(tide.velocity(0.0, 0.0, M2_PERIOD / 2), (-0.4, 0.2))
    t = np.linspace(0, 3 * M2_PERIOD, 7)
    np.testing.assert_allclose(tide.velocity(0.0, 0.0, t)[0], 0.1 + 0.5 * np.cos(2 * np.pi * t / M2_PERIOD))


@FAST
@given(st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4), st.floats(-1e3, 1e3), st.floats(-1e3, 1e3))
def test_linear_current_divergence_vorticity_and_gradient(entries, x, y):
    A = np.array(entries).reshape(2, 2)
    field = LinearCurrent(v0=(0.3, -0.1), A=A, r0=(10.0, -20.0))
    assert field.divergence(x, y) == pytest.approx(A[0, 0] + A[1, 1], abs=1e-15)
    assert field.vorticity(x, y) == pytest.approx(A[1, 0] - A[0, 1], abs=1e-15)
    assert_gradient_matches_differences(field, x, y, 0.0, 1.0, 1.0, atol_factor=1e-10)
    u, v = field.velocity(x, y)
    assert u == pytest.approx(0.3 + A[0, 0] * (x - 10) + A[0, 1] * (y + 20), abs=1e-10)
    assert v == pytest.approx(-0.1 + A[1, 0] * (x - 10) + A[1, 1] * (y + 20), abs=1e-10)


def test_shear_current_is_eq_5_1():
    field = shear_current(1.544, 100.0)
    u, v = field.velocity(np.array([-186.0, 0.0, 50.0]), 366.0)
    np.testing.assert_allclose(u, 0.0)
    np.testing.assert_allclose(v, -1.544 * np.array([-186.0, 0.0, 50.0]) / 100.0)


def wave(k, l):
    def velocity(x, y, t):
        return np.sin(k * x + l * y + 0.1 * t), np.cos(k * x) * np.sin(l * y)

    def gradient(x, y, t):
        c = np.cos(k * x + l * y + 0.1 * t)
        return k * c, l * c, -k * np.sin(k * x) * np.sin(l * y), l * np.cos(k * x) * np.cos(l * y)

    return velocity, gradient


@FAST
@given(st.floats(1e-3, 0.3), st.floats(1e-3, 0.3), st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(0, 100))
def test_function_field_finite_difference_gradient(k, l, x, y, t):
    velocity, gradient = wave(k, l)
    step = 1e-3
    field = FunctionField(velocity, steady=False, fd_step=step)
    # truncation of central differences: step^2 / 6 * |third derivative| <= step^2 / 6 * wavenumber^3;
    # rounding: a few ulp of the phase k x + l y + 0.1 t, divided by the step
    rounding = 8 * np.finfo(float).eps * (1 + k * abs(x) + l * abs(y) + 0.1 * t) / step
    bound = step ** 2 / 6 * max(k, l) ** 3 * 1.001 + rounding
    np.testing.assert_allclose(field.gradient(x, y, t), gradient(x, y, t), rtol=0, atol=bound)
    np.testing.assert_allclose(field.velocity(x, y, t), velocity(x, y, t), rtol=0, atol=0)
    assert not field.steady


def test_function_field_uses_the_given_gradient_and_broadcasts_constants():
    velocity, gradient = wave(0.01, 0.02)
    field = FunctionField(velocity, gradient_fn=gradient)
    x, y = np.linspace(0, 100, 7), np.linspace(-50, 50, 7)
    np.testing.assert_array_equal(field.gradient(x, y, 3.0), gradient(x, y, 3.0))
    assert field.steady
    constant = FunctionField(lambda x, y, t: (0.2, -0.1))
    u, v = constant.velocity(np.zeros((3, 4)), 0.0)
    assert u.shape == v.shape == (3, 4) and np.all(u == 0.2) and np.all(v == -0.1)
    assert np.all(np.array(constant.gradient(np.zeros(5), 1.0)) == 0.0)


def test_function_field_rejects_bad_callables_and_results():
    with pytest.raises(ValueError, match="velocity_fn must be callable"):
        FunctionField(3.0)
    with pytest.raises(ValueError, match="gradient_fn must be None or callable"):
        FunctionField(lambda x, y, t: (x, y), gradient_fn="grad")
    with pytest.raises(ValueError, match="fd_step must be a finite number > 0 m, got 0"):
        FunctionField(lambda x, y, t: (x, y), fd_step=0)
    with pytest.raises(ValueError, match="steady must be True or False, got 'yes'"):
        FunctionField(lambda x, y, t: (x, y), steady="yes")
    with pytest.raises(ValueError, match="velocity_fn must return a tuple of 2 arrays, got 3 items"):
        FunctionField(lambda x, y, t: (x, y, t)).velocity(1.0, 2.0)
    with pytest.raises(ValueError, match="not broadcastable to the query shape"):
        FunctionField(lambda x, y, t: (np.zeros(3), np.zeros(3))).velocity(np.zeros(4), 0.0)
    with pytest.raises(ValueError, match="gradient_fn must return a tuple of 4 arrays"):
        FunctionField(lambda x, y, t: (x, y), gradient_fn=lambda x, y, t: 0.0).gradient(1.0, 2.0)


# --------------------------------------------------------------------------------------------------------------
# Gridded field
# --------------------------------------------------------------------------------------------------------------

SMOOTH = DoubleGyre(amplitude=1.0, length=1000.0)


def smooth_grid(cells_along_y, outside="hold"):
    return GriddedField.from_field(SMOOTH, np.linspace(0, 2000, 2 * cells_along_y + 1),
                                   np.linspace(0, 1000, cells_along_y + 1), outside=outside)


def test_gridded_is_exact_at_nodes():
    rng = np.random.default_rng(4)
    x = np.sort(np.concatenate([[0.0, 2000.0], rng.uniform(0, 2000, 20)]))  # uneven spacing
    y = np.linspace(0, 1000, 11)
    grid = GriddedField.from_field(SMOOTH, x, y)
    X, Y = np.meshgrid(x, y)
    u, v = grid.velocity(X, Y)
    ref_u, ref_v = SMOOTH.velocity(X, Y)
    np.testing.assert_allclose(u, ref_u, rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(v, ref_v, rtol=1e-13, atol=1e-14)
    assert u.shape == (11, 22)


@pytest.mark.parametrize("uneven", [False, True])
def test_gridded_is_the_bicubic_not_a_knot_spline(uneven):
    # cross-check against FITPACK's interpolating bicubic spline, on even and uneven grids
    rng = np.random.default_rng(5)
    if uneven:
        x, y = np.sort(rng.uniform(-300, 300, 9)), np.sort(rng.uniform(0, 50, 7))
    else:
        x, y = np.linspace(-300, 300, 9), np.linspace(0, 50, 7)
    u, v = rng.normal(size=(7, 9)), rng.normal(size=(7, 9))
    grid = GriddedField(x, y, u, v)
    xq, yq = rng.uniform(x[0], x[-1], 500), rng.uniform(y[0], y[-1], 500)
    splines = [RectBivariateSpline(x, y, c.T, kx=3, ky=3, s=0) for c in (u, v)]
    got_u, got_v = grid.velocity(xq, yq)
    np.testing.assert_allclose(got_u, splines[0].ev(xq, yq), atol=1e-12)
    np.testing.assert_allclose(got_v, splines[1].ev(xq, yq), atol=1e-12)
    expected = [splines[0].ev(xq, yq, dx=1), splines[0].ev(xq, yq, dy=1),
                splines[1].ev(xq, yq, dx=1), splines[1].ev(xq, yq, dy=1)]
    np.testing.assert_allclose(grid.gradient(xq, yq), expected, atol=1e-12)


def test_gridded_reproduces_bicubic_polynomials_exactly():
    # a not-a-knot cubic spline reproduces cubics, so the tensor spline reproduces any bicubic polynomial,
    # velocity and gradient, on any grid of at least 4 x 4 nodes
    def velocity(x, y, t):
        return x ** 3 - 2 * x * y ** 2 + y ** 3 + x ** 2 * y ** 3 / 100, (x * y) ** 3 / 1000 - y ** 2

    def gradient(x, y, t):
        return (3 * x ** 2 - 2 * y ** 2 + x * y ** 3 / 50, -4 * x * y + 3 * y ** 2 + 3 * x ** 2 * y ** 2 / 100,
                3 * x ** 2 * y ** 3 / 1000, 3 * x ** 3 * y ** 2 / 1000 - 2 * y)

    polynomial = FunctionField(velocity, gradient_fn=gradient)
    rng = np.random.default_rng(13)
    x = np.sort(np.concatenate([[-5.0, 7.0], rng.uniform(-5, 7, 4)]))
    grid = GriddedField.from_field(polynomial, x, [-2.0, -0.5, 1.0, 4.0, 4.5])
    xq, yq = rng.uniform(-5, 7, 300), rng.uniform(-2, 4.5, 300)
    np.testing.assert_allclose(grid.velocity(xq, yq), polynomial.velocity(xq, yq), rtol=0, atol=1e-11)
    np.testing.assert_allclose(grid.gradient(xq, yq), polynomial.gradient(xq, yq), rtol=0, atol=1e-10)


def test_gridded_with_two_or_three_nodes_per_axis_is_the_interpolating_polynomial():
    # 2 nodes: the straight line; 3 nodes: the parabola (the not-a-knot spline's degenerate cases)
    def velocity(x, y, t):
        return 3 + 2 * x - x * y ** 2 + 0.5 * y, x * y - y ** 2

    field = FunctionField(velocity)
    grid = GriddedField.from_field(field, [0.0, 10.0], [0.0, 3.0, 5.0])
    rng = np.random.default_rng(14)
    xq, yq = rng.uniform(0, 10, 50), rng.uniform(0, 5, 50)
    np.testing.assert_allclose(grid.velocity(xq, yq), field.velocity(xq, yq), rtol=0, atol=1e-12)


def test_gridded_converges_at_fourth_order_and_its_gradient_at_third():
    rng = np.random.default_rng(6)
    xq, yq = rng.uniform(0, 2000, 3000), rng.uniform(0, 1000, 3000)
    ref_velocity, ref_gradient = np.array(SMOOTH.velocity(xq, yq)), np.array(SMOOTH.gradient(xq, yq))
    errors = []
    for cells in (16, 32, 64):
        grid = smooth_grid(cells)
        errors.append((np.max(np.abs(np.array(grid.velocity(xq, yq)) - ref_velocity)),
                       np.max(np.abs(np.array(grid.gradient(xq, yq)) - ref_gradient))))
    for coarse, fine in zip(errors, errors[1:], strict=False):
        assert coarse[0] / fine[0] > 12.0  # ~16 for O(h^4)
        assert coarse[1] / fine[1] > 6.5  # ~8 for O(h^3)
    assert errors[-1][0] < 2e-7  # m/s, on a 15.6 m grid of a 1 m/s, 1 km gyre


@settings(max_examples=40, deadline=None)
@given(st.floats(0.0, 2000.0), st.floats(0.0, 1000.0), st.floats(0.0, 300.0))
def test_gridded_gradient_matches_finite_differences_of_its_velocity(x, y, t):
    rng = np.random.default_rng(7)
    xs, ys, ts = np.linspace(0, 2000, 21), np.linspace(0, 1000, 11), np.array([0.0, 100.0, 250.0, 300.0])
    grid = GriddedField(xs, ys, rng.normal(size=(4, 11, 21)), rng.normal(size=(4, 11, 21)), t=ts)
    h = 1e-3  # m, a 1e-5 fraction of a cell: the C2 spline's stencil error is ~h^2 |f'''|, far below atol
    assume(2 * h < x < 2000 - 2 * h and 2 * h < y < 1000 - 2 * h)
    assert_gradient_matches_differences(grid, x, y, t, h, scale=4.0 / 100.0, rtol=1e-6, atol_factor=1e-6)


def test_gridded_gradient_is_continuous_across_cell_boundaries():
    rng = np.random.default_rng(8)
    xs, ys = np.linspace(0, 100, 11), np.linspace(0, 50, 6)
    grid = GriddedField(xs, ys, rng.normal(size=(6, 11)), rng.normal(size=(6, 11)))
    delta = 1e-7  # m
    y_line = rng.uniform(0, 50, 9)
    for node in xs[1:-1]:
        left = np.array(grid.gradient(node - delta, y_line))
        right = np.array(grid.gradient(node + delta, y_line))
        # a jump would be O(1/cell) = 0.1 /s; C1 (indeed C2) continuity leaves O(delta) differences
        np.testing.assert_allclose(left, right, atol=1e-6)
    x_line = rng.uniform(0, 100, 9)
    for node in ys[1:-1]:
        np.testing.assert_allclose(grid.gradient(x_line, node - delta), grid.gradient(x_line, node + delta),
                                   atol=1e-6)


def test_gridded_outside_hold_clamps_to_the_edge():
    grid = smooth_grid(8, outside="hold")
    for outside_point, edge_point in (((2500.0, 300.0), (2000.0, 300.0)), ((700.0, -40.0), (700.0, 0.0)),
                                      ((-1.0, 1200.0), (0.0, 1000.0))):
        np.testing.assert_array_equal(grid.velocity(*outside_point), grid.velocity(*edge_point))
    du_dx, du_dy, dv_dx, dv_dy = grid.gradient(2500.0, 300.0)  # clamped in x only
    edge = grid.gradient(2000.0, 300.0)
    assert du_dx == 0.0 and dv_dx == 0.0
    assert (du_dy, dv_dy) == (edge[1], edge[3]) and edge[1] != 0.0
    du_dx, du_dy, dv_dx, dv_dy = grid.gradient(700.0, -40.0)  # clamped in y only
    edge = grid.gradient(700.0, 0.0)
    assert du_dy == 0.0 and dv_dy == 0.0 and (du_dx, dv_dx) == (edge[0], edge[2])
    assert np.all(np.array(grid.gradient(-1.0, 1200.0)) == 0.0)  # clamped in both
    # the clamped gradient is the finite difference of the clamped velocity
    assert_gradient_matches_differences(grid, 2500.0, 300.0, 0.0, 1e-2, 1e-3, rtol=1e-6, atol_factor=1e-6)


@pytest.mark.parametrize("mode, fill", [("zero", 0.0), ("nan", np.nan)])
def test_gridded_outside_zero_and_nan(mode, fill):
    grid = smooth_grid(8, outside=mode)
    hold = smooth_grid(8)
    x = np.array([500.0, 2000.1, -5.0, 1000.0, 1000.0])
    y = np.array([300.0, 500.0, 500.0, 1000.5, 1000.0])
    off = np.array([False, True, True, True, False])
    for got, inside in ((grid.velocity(x, y), hold.velocity(x, y)), (grid.gradient(x, y), hold.gradient(x, y))):
        for component, reference in zip(got, inside, strict=True):
            np.testing.assert_array_equal(component[off], fill)
            np.testing.assert_array_equal(component[~off], reference[~off])


def test_gridded_outside_raise():
    grid = smooth_grid(8, outside="raise")
    grid.velocity(np.array([0.0, 2000.0]), np.array([0.0, 1000.0]))  # the edges themselves are inside
    with pytest.raises(ValueError, match=r"outside='raise': 2 of 3 query point\(s\) lie off the grid"):
        grid.velocity(np.array([0.0, 2000.5, 10.0]), np.array([0.0, 10.0, -0.5]))
    with pytest.raises(ValueError, match="outside='raise'"):
        grid.gradient(-1.0, 5.0)


def test_gridded_time_interpolation_is_linear_and_holds_the_end_slices():
    x, y, t = np.linspace(0, 30, 4), np.linspace(0, 20, 3), np.array([10.0, 20.0, 60.0])
    rng = np.random.default_rng(9)
    u, v = rng.normal(size=(3, 3, 4)), rng.normal(size=(3, 3, 4))
    grid = GriddedField(x, y, u, v, t=t)
    assert not grid.steady
    slices = [GriddedField(x, y, u[k], v[k]) for k in range(3)]
    xq, yq = rng.uniform(0, 30, 50), rng.uniform(0, 20, 50)

    def blend(a, b, w, what):
        return [(1 - w) * p + w * q for p, q in zip(getattr(a, what)(xq, yq), getattr(b, what)(xq, yq),
                                                    strict=True)]

    for what in ("velocity", "gradient"):
        np.testing.assert_allclose(getattr(grid, what)(xq, yq, 12.5), blend(slices[0], slices[1], 0.25, what),
                                   atol=1e-12)
        np.testing.assert_allclose(getattr(grid, what)(xq, yq, 50.0), blend(slices[1], slices[2], 0.75, what),
                                   atol=1e-12)
        np.testing.assert_allclose(getattr(grid, what)(xq, yq, 20.0), getattr(slices[1], what)(xq, yq), atol=1e-12)
        np.testing.assert_allclose(getattr(grid, what)(xq, yq, -1e5), getattr(slices[0], what)(xq, yq), atol=1e-12)
        np.testing.assert_allclose(getattr(grid, what)(xq, yq, 1e9), getattr(slices[2], what)(xq, yq), atol=1e-12)
    # each point may have its own time
    tq = rng.uniform(0, 70, 50)
    u_each = np.array([grid.velocity(a, b, c)[0] for a, b, c in zip(xq, yq, tq, strict=True)])
    np.testing.assert_allclose(grid.velocity(xq, yq, tq)[0], u_each, atol=1e-13)


def test_gridded_from_unsteady_field_and_single_slice():
    tide = TidalCurrent(mean=(0.2, 0.0), amplitude=(0.3, 0.1), period=1000.0)
    x, y = np.linspace(0, 100, 5), np.linspace(0, 100, 5)
    times = np.linspace(0, 1000, 101)
    grid = GriddedField.from_field(tide, x, y, t=times)
    assert grid.u.shape == (101, 5, 5) and not grid.steady
    t = 123.4
    # linear in time: error <= dt^2 / 8 |d2u/dt2| = 10^2 / 8 * 0.3 (2 pi / 1000)^2
    np.testing.assert_allclose(grid.velocity(50.0, 50.0, t), tide.velocity(50.0, 50.0, t), atol=1.5e-3)
    np.testing.assert_allclose(grid.velocity(50.0, 50.0, 500.0), tide.velocity(50.0, 50.0, 500.0), atol=1e-13)
    single = GriddedField(x, y, np.ones((1, 5, 5)), np.zeros((1, 5, 5)), t=[42.0])
    assert single.steady and single.velocity(3.0, 4.0, 1e6)[0] == pytest.approx(1.0)
    snapshot = GriddedField.from_field(tide, x, y)  # no t: sampled at t = 0
    assert snapshot.steady and snapshot.velocity(10.0, 10.0)[0] == pytest.approx(0.5)


def test_gridded_nan_queries_give_nan_not_errors():
    grid = smooth_grid(8)
    u, v = grid.velocity(np.array([np.nan, 100.0]), np.array([5.0, 5.0]))
    assert np.isnan(u[0]) and np.isfinite(u[1])


@pytest.mark.parametrize("kwargs, message", [
    ({"x": [0, 1, 1, 2]}, r"x must be strictly increasing, but x\[2\]=1.0 does not exceed x\[1\]=1.0"),
    ({"x": [3, 2, 1, 0]}, "x must be strictly increasing"),
    ({"y": [0, 2, 1]}, r"y must be strictly increasing, but y\[2\]=1.0"),
    ({"x": [0, np.nan, 2, 3]}, "x must hold finite coordinates"),
    ({"x": [0.0]}, r"x must be a 1-D array of at least 2 coordinate\(s\)"),
    ({"y": [[0, 1, 2]]}, "y must be a 1-D array"),
    ({"u": np.zeros((4, 3))}, r"u must be shaped \(ny, nx\) = \(3, 4\) to match the coordinates, got \(4, 3\)"),
    ({"v": np.zeros((3, 5))}, r"v must be shaped \(ny, nx\) = \(3, 4\)"),
    ({"u": np.where(np.eye(3, 4) > 0, np.nan, 0.0)}, r"u must be finite everywhere .* 3 non-finite value\(s\)"),
    ({"v": np.full((3, 4), np.inf)}, "v must be finite everywhere"),
    ({"t": [0.0, 1.0]}, r"u must be shaped \(nt, ny, nx\) = \(2, 3, 4\)"),
    ({"t": [1.0, 0.0], "u": np.zeros((2, 3, 4)), "v": np.zeros((2, 3, 4))}, "t must be strictly increasing"),
    ({"u": np.zeros((2, 3, 4)), "v": np.zeros((2, 3, 4))}, r"u must be shaped \(ny, nx\)"),
    ({"outside": "extrapolate"}, "outside must be one of 'hold', 'zero', 'nan', 'raise', got 'extrapolate'"),
    ({"u": "abc"}, "u must be an array of numbers"),
])
def test_gridded_rejects_bad_grids(kwargs, message):
    arguments = {"x": [0.0, 1.0, 2.0, 3.0], "y": [0.0, 1.0, 2.0], "u": np.zeros((3, 4)), "v": np.zeros((3, 4))}
    arguments.update(kwargs)
    with pytest.raises(ValueError, match=message):
        GriddedField(**arguments)


def test_gridded_grid_arrays_are_read_only_copies():
    x = np.linspace(0, 3, 4)
    u = np.zeros((3, 4))
    grid = GriddedField(x, [0.0, 1.0, 2.0], u, u)
    x[0] = -10.0
    u[0, 0] = 5.0
    assert grid.x[0] == 0.0 and grid.velocity(0.0, 0.0)[0] == 0.0
    with pytest.raises(ValueError):
        grid.u[0, 0] = 1.0
    with pytest.raises(ValueError, match="field must be a current field"):
        GriddedField.from_field(object(), x, [0.0, 1.0])


# --------------------------------------------------------------------------------------------------------------
# Every field: protocol, broadcasting, superposition
# --------------------------------------------------------------------------------------------------------------

def all_fields():
    rng = np.random.default_rng(10)
    return {
        "uniform": UniformCurrent(0.2, -0.1),
        "linear": LinearCurrent(v0=(0.1, 0.0), A=((0.01, 0.002), (-0.003, 0.0))),
        "vortical": VorticalSource.paper_table_iv(1, 10.0, 20.0),
        "vortical-singular": VorticalSource(1e-3, 2e-3, -20.0, 20.0),
        "rankine": RankineVortex(0.0, 5.0, 100.0, 30.0),
        "gyre": DoubleGyre(0.5, 100.0, epsilon=0.2, omega=0.05),
        "tidal": TidalCurrent((0.1, 0.0), (0.2, 0.1), period=600.0),
        "function": FunctionField(wave(0.01, 0.02)[0], steady=False),
        "gridded": GriddedField(np.linspace(-100, 100, 9), np.linspace(-50, 60, 8), rng.normal(size=(3, 8, 9)),
                                rng.normal(size=(3, 8, 9)), t=[0.0, 10.0, 30.0]),
        "sum": UniformCurrent(0.1, 0.0) + VorticalSource(0.0, 0.0, 3.0, 4.0, core_radius=10.0),
    }


FIELDS = all_fields()


@pytest.mark.parametrize("name", sorted(FIELDS))
def test_every_field_broadcasts(name):
    field = FIELDS[name]
    assert isinstance(field, Field) and isinstance(field, CurrentField)
    rng = np.random.default_rng(11)
    x, y, t = rng.uniform(-40, 40, (3, 5)), rng.uniform(-40, 40, (3, 5)), rng.uniform(0, 20, (3, 5))
    for method, count in ((field.velocity, 2), (field.gradient, 4)):
        scalar = method(float(x[0, 0]), float(y[0, 0]), float(t[0, 0]))
        assert len(scalar) == count and all(np.shape(c) == () for c in scalar)
        assert all(np.shape(c) == (5,) for c in method(x[0], y[0], t[0]))
        full = method(x, y, t)
        assert all(np.shape(c) == (3, 5) for c in full)
        # mixed shapes broadcast: (3, 1) x (1, 5) and a scalar time
        assert all(np.shape(c) == (3, 5) for c in method(x[:, :1], y[:1, :], 4.0))
        # and each element is the value of a scalar query
        element = method(float(x[2, 3]), float(y[2, 3]), float(t[2, 3]))
        np.testing.assert_allclose([c[2, 3] for c in full], element, rtol=1e-12, atol=1e-15)
    assert np.shape(field.speed(x, y, t)) == (3, 5)
    assert np.shape(field.vorticity(x[0], y[0], t[0])) == (5,)


@pytest.mark.parametrize("name", sorted(FIELDS))
def test_every_field_gradient_matches_differences_at_random_points(name):
    # a coarse cross-check of all fields through the one protocol (the property tests above are sharper)
    field = FIELDS[name]
    rng = np.random.default_rng(12)
    x, y, t = rng.uniform(-40, 40, 64), rng.uniform(-40, 40, 64), rng.uniform(0, 20, 64)
    if name == "rankine":
        r = np.hypot(x, y - 5.0)
        x, y, t = x[np.abs(r - 30.0) > 0.5], y[np.abs(r - 30.0) > 0.5], t[np.abs(r - 30.0) > 0.5]
    analytic = np.array(field.gradient(x, y, t))
    numeric = finite_difference_gradient(field, x, y, t, 1e-3)
    np.testing.assert_allclose(analytic, numeric, rtol=1e-6, atol=1e-8)


def test_sum_field_sums_flattens_and_propagates_steady():
    a = UniformCurrent(0.3, 0.1)
    b = VorticalSource(5.0, 5.0, m=-2.0, K=3.0, core_radius=4.0)
    c = RankineVortex(-5.0, 0.0, 10.0, 3.0)
    tide = TidalCurrent(amplitude=(0.1, 0.0))
    total = (a + b) + c
    assert isinstance(total, SumField) and total.parts == (a, b, c)
    assert SumField([a, SumField([b, c])]).parts == (a, b, c)
    x, y = np.linspace(-10, 10, 13), np.linspace(3, -3, 13)
    expected_u = sum(f.velocity(x, y)[0] for f in (a, b, c))
    np.testing.assert_allclose(total.velocity(x, y)[0], expected_u, rtol=1e-14)
    expected_gradient = sum(np.array(f.gradient(x, y)) for f in (a, b, c))
    np.testing.assert_allclose(total.gradient(x, y), expected_gradient, rtol=1e-14)
    assert total.steady
    assert not (total + tide).steady and not (tide + a).steady
    assert sum([a, b]).parts == (a, b)  # sum() starts from 0

    class Plain:  # protocol-conforming, not a Field
        steady = True

        def velocity(self, x, y, t=0.0):
            return np.ones(np.shape(x)), np.zeros(np.shape(x))

        def gradient(self, x, y, t=0.0):
            return tuple(np.zeros(np.shape(x)) for _ in range(4))

    mixed = Plain() + a
    assert isinstance(mixed, SumField)
    np.testing.assert_allclose(mixed.velocity(0.0, 0.0), (1.3, 0.1))
    with pytest.raises(TypeError):
        a + 1.0  # noqa: B018
    with pytest.raises(ValueError, match="parts must hold at least one field"):
        SumField([])


# --------------------------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("build, message", [
    (lambda: VorticalSource(np.nan, 0, 1, 1), "x0 must be a finite number, got nan"),
    (lambda: VorticalSource(0, "north", 1, 1), "y0 must be a finite number, got 'north'"),
    (lambda: VorticalSource(0, 0, np.inf, 1), "m must be a finite number, got inf"),
    (lambda: VorticalSource(0, 0, 1, None), "K must be a finite number, got None"),
    (lambda: VorticalSource(0, 0, 1, 1, speed_limit=-0.5), "speed_limit must be a finite number > 0 m/s, got -0.5"),
    (lambda: VorticalSource(0, 0, 1, 1, core_radius=0.0), "core_radius must be a finite number > 0 m, got 0.0"),
    (lambda: VorticalSource(0, 0, 1, 1, speed_limit=1, core_radius=2),
     "give speed_limit or core_radius, not both"),
    (lambda: VorticalSource(0, 0, 0, 0, speed_limit=1), "speed_limit=1 needs a non-zero strength"),
    (lambda: VorticalSource.paper_table_iv(3, 0, 0), r"index must be one of \[1, 2\] .*got 3"),
    (lambda: RankineVortex(0, 0, np.inf, 1), "circulation must be a finite number, got inf"),
    (lambda: RankineVortex(0, 0, 1, -1), "core_radius must be a finite number > 0 m, got -1"),
    (lambda: DoubleGyre(np.nan, 1), "amplitude must be a finite number, got nan"),
    (lambda: DoubleGyre(1, 0), "length must be a finite number > 0 m, got 0"),
    (lambda: DoubleGyre(1, 1, epsilon=0.5), r"epsilon must satisfy \|epsilon\| < 0.5 .*got 0.5"),
    (lambda: DoubleGyre(1, 1, omega=np.inf), "omega must be a finite number, got inf"),
    (lambda: TidalCurrent(mean=(1.0,)), r"mean must be two finite numbers \(u, v\) in m/s, got \(1.0,\)"),
    (lambda: TidalCurrent(amplitude=(0, np.nan)), "amplitude must be two finite numbers"),
    (lambda: TidalCurrent(amplitude="strong"), "amplitude must be two finite numbers .*got 'strong'"),
    (lambda: TidalCurrent(period=0), "period must be a finite number > 0 s, got 0"),
    (lambda: TidalCurrent(phase=np.nan), "phase must be a finite number, got nan"),
    (lambda: UniformCurrent("fast"), "u must be a finite number, got 'fast'"),
    (lambda: shear_current(h=0), "h must be non-zero"),
])
def test_validation_errors_name_the_parameter_and_value(build, message):
    with pytest.raises(ValueError, match=message):
        build()


def test_reprs_are_informative():
    assert "core_radius=25.5266" in repr(VorticalSource.paper_table_iv(1, 0, 0))
    assert "singular" in repr(VorticalSource(0, 0, 1, 1))
    assert repr(smooth_grid(4)).startswith("GriddedField(nx=9, ny=5")
    assert " + " in repr(FIELDS["sum"])
