"""PID heading autopilot: thruster-deflection command from a heading command.

The paper holds heading with a PID controller (its Fig. 6). Default gains come from pole placement on the
first-order Nomoto model of the R2D4 model, ``T r' + r = K delta`` with ``K = 0.19 1/s`` and ``T = 2.5 s``
(``docs/r2d4-model.md``), for a closed loop with natural frequency ``omega_n = 0.3 rad/s`` and damping
``zeta = 1`` (Fossen 2011, sec. 12.2), plus an integrator pole at ``omega_n / 10``::

    Kp ~ 1.42 (rad of deflection per rad of heading error),  Kd ~ 3.03 s,  Ki ~ 0.0355 1/s

and a setpoint weight ``b ~ 0.83`` on the proportional term that cancels the slow closed-loop zero of the
integral action (see :func:`nomoto_gains`). The two-pole rule of thumb ``Kp = T omega_n^2 / K ~ 1.18``,
``Kd ~ 2.6 s``, ``Ki = omega_n Kp / 10`` leaves that zero uncancelled: its 5-degree step overshoots by 16 %
and takes 80 s to settle, where these gains give a critically damped response.

The derivative acts on the measured yaw rate (no kick on heading-command steps), the heading error is wrapped
to (-pi, pi], the output saturates at the deflection limit and the integrator is clamped (it only integrates
while the output is not saturated in the same direction), so it does not wind up in long turns.

:func:`pid_command` is a pure function over arrays so a batch of vehicles shares one code path;
:class:`HeadingAutopilot` holds the integrator state for one vehicle or a batch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from auv_current_env.checks import finite, non_negative, positive
from auv_current_env.vehicle import R2D4Params

__all__ = ["PIDGains", "nomoto_gains", "wrap_angle", "pid_command", "HeadingAutopilot"]


def wrap_angle(angle):
    """Wrap angles [rad] to the interval (-pi, pi]."""
    a = np.mod(np.asarray(angle, dtype=float) + np.pi, 2.0 * np.pi) - np.pi
    return np.where(a == -np.pi, np.pi, a)


@dataclass(frozen=True)
class PIDGains:
    """PID gains of the heading autopilot (angles in radians). Defaults: :func:`nomoto_gains` ()."""

    kp: float = 1.4211         # rad/rad
    ki: float = 0.035526       # 1/s
    kd: float = 3.0263         # s
    setpoint_weight: float = 0.83333   # -, share of the command the proportional term sees at once
    max_deflection: float = R2D4Params.max_deflection  # rad, output saturation: the vehicle's limit (+-20 deg)

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd"):
            non_negative(name, getattr(self, name))
        finite("setpoint_weight", self.setpoint_weight, at_least=0, at_most=1)
        positive("max_deflection", self.max_deflection, "rad")
        if self.ki > 0 and self.kp == 0:
            raise ValueError("kp must be > 0 when ki > 0 (the setpoint filter's time constant is kp / ki)")


def nomoto_gains(K: float = 0.19, T: float = 2.5, omega_n: float = 0.3, zeta: float = 1.0,
                 slow_pole_ratio: float = 0.1, max_deflection: float = R2D4Params.max_deflection) -> PIDGains:
    """PID gains by pole placement on the Nomoto model ``T r' + r = K delta`` (Fossen 2011, sec. 12.2).

    The closed loop ``T s^3 + (1 + K Kd) s^2 + K Kp s + K Ki`` is given the poles of
    ``(s^2 + 2 zeta omega_n s + omega_n^2)(s + p)`` with the integrator pole ``p = slow_pole_ratio omega_n``.
    The integral action puts a zero at ``-Ki / Kp`` that lies inside ``p`` and would give a slow overshoot of
    about ``2 p / omega_n`` (20 % at the usual ratio 0.1) on every step; the setpoint weight
    ``b = Ki / (p Kp)`` moves that zero onto ``p``, leaving a critically damped response.
    """
    for name, value in (("K", K), ("T", T), ("omega_n", omega_n), ("zeta", zeta),
                        ("slow_pole_ratio", slow_pole_ratio)):
        positive(name, value)
    p = slow_pole_ratio * omega_n
    a2 = 2.0 * zeta * omega_n + p
    a1 = omega_n**2 + 2.0 * zeta * omega_n * p
    a0 = omega_n**2 * p
    kd = (T * a2 - 1.0) / K
    if kd < 0:
        raise ValueError(f"T (2 zeta omega_n + p) must be >= 1 for a non-negative Kd; got {T * a2:g}")
    kp, ki = T * a1 / K, T * a0 / K
    return PIDGains(kp=kp, ki=ki, kd=kd, setpoint_weight=ki / (p * kp), max_deflection=max_deflection)


def pid_command(heading_cmd, heading, yaw_rate, integral, reference, dt: float, gains: PIDGains = PIDGains()):
    """One autopilot update. Returns ``(deflection_cmd, new_integral, new_reference)``.

    ``integral`` is the integrated heading error [rad s]; it only grows while the output would not push
    further into saturation (conditional integration, the anti-windup). ``reference`` is the state of the
    setpoint-weighting filter, an angle that follows the command with time constant ``kp / ki``; pass NaN to
    start it at the present heading (so a first command is filtered like any later step). The weighting is
    done on wrapped angle differences, so 359 deg and -1 deg are the same command.
    """
    heading_cmd = np.asarray(heading_cmd, float)
    heading = np.asarray(heading, float)
    yaw_rate = np.asarray(yaw_rate, float)
    reference = np.where(np.isnan(reference), heading, reference)
    b = gains.setpoint_weight
    # Setpoint weighting u = Kp (b psi_c - psi) + Ki int(psi_c - psi) - Kd r is, for the loop, the
    # prefilter (b Kp s + Ki) / (Kp s + Ki) on the command ahead of a plain PI-D. Written as that prefilter
    # on wrapped angle differences it needs no absolute angle: the filtered command is b of a change at once
    # and the rest as the filter state catches up.
    filtered_cmd = reference + b * wrap_angle(heading_cmd - reference)
    error = wrap_angle(filtered_cmd - heading)
    integral = np.asarray(integral, dtype=float)
    candidate = integral + error * dt
    limit = gains.max_deflection
    unsaturated = gains.kp * error + gains.ki * candidate - gains.kd * yaw_rate
    pushing_out = ((unsaturated > limit) & (error > 0)) | ((unsaturated < -limit) & (error < 0))
    new_integral = np.where(pushing_out, integral, candidate)
    command = gains.kp * error + gains.ki * new_integral - gains.kd * yaw_rate
    if gains.ki > 0:
        new_reference = reference + (dt * gains.ki / gains.kp) * wrap_angle(heading_cmd - reference)
    else:
        new_reference = heading_cmd
    # While the output saturates the loop is not linear and the weighting's cancellation does not hold:
    # restart the filter from the present heading (like the frozen integrator) so it resumes cleanly.
    saturated = np.abs(unsaturated) > limit
    new_reference = np.where(saturated, heading, new_reference)
    return np.clip(command, -limit, limit), new_integral, wrap_angle(new_reference)


class HeadingAutopilot:
    """Stateful wrapper of :func:`pid_command` for one vehicle or a batch (``shape``)."""

    def __init__(self, gains: PIDGains = PIDGains(), shape: tuple[int, ...] = ()):
        self.gains = gains
        self.shape = shape
        self.reset()

    def reset(self) -> None:
        """Zero the integrator; the setpoint filter restarts at the next command."""
        self.integral = np.zeros(self.shape)
        self.reference = np.full(self.shape, np.nan)

    def __call__(self, heading_cmd, heading, yaw_rate, dt: float):
        """Deflection command [rad] for the heading command [rad], updating the autopilot's state."""
        command, self.integral, self.reference = pid_command(
            heading_cmd, heading, yaw_rate, self.integral, self.reference, dt, self.gains)
        return command
