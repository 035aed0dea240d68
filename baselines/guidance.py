"""Heading laws of the seed paper's reference navigations, as pure vectorised functions.

Every function takes numpy arrays (or scalars) of any broadcastable shape and returns arrays of the broadcast
shape; nothing here keeps state or touches a simulator. Angles are radians, measured from the inertial x-axis,
counter-clockwise (the paper's convention: pure pursuit from (-186, 366) to the origin starts at 296.94 deg,
which :func:`pn_heading` returns as -63.06 deg; :func:`wrap_2pi` gives the paper's 0..360 reading).

* :func:`pn_heading` -- "proportional navigation" as the paper uses it against a fixed target: pure pursuit,
  the bearing from the vehicle to the goal.
* :func:`tracking_heading` -- straight-line tracking (paper Sec. IV-B, Fig. 7): the pursuit heading corrected
  so that the vehicle's own velocity cancels the current component normal to the start-goal line.
"""

from __future__ import annotations

import numpy as np

from auv_current_env.autopilot import wrap_angle  # one wrapping rule for the autopilot and the laws

__all__ = [
    "wrap_angle",
    "intercept_heading",
    "wrap_2pi",
    "heading_difference",
    "line_angle",
    "pn_heading",
    "cross_track_current",
    "tracking_correction",
    "tracking_heading",
]




def wrap_2pi(a):
    """Wrap angles [rad] to [0, 2 pi) (the paper's 0..360 deg reading of a heading)."""
    a = np.asarray(a, dtype=float)
    w = np.mod(a, 2.0 * np.pi)
    # np.mod can return 2 pi itself for tiny negative inputs; fold that back to 0.
    return np.where(w >= 2.0 * np.pi, 0.0, w)


def heading_difference(a, b):
    """The signed smallest rotation ``a - b`` [rad], in (-pi, pi]."""
    return wrap_angle(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))


def _xy(point, name: str):
    p = np.asarray(point, dtype=float)
    if p.ndim == 0 or p.shape[-1] != 2:
        raise ValueError(f"{name} must have a last axis of length 2 (x, y) in m, got shape {p.shape}")
    return p[..., 0], p[..., 1]


def line_angle(start, goal):
    """Direction angle theta_L [rad] of the line from ``start`` to ``goal`` (0 when they coincide)."""
    sx, sy = _xy(start, "start")
    gx, gy = _xy(goal, "goal")
    return np.arctan2(gy - sy, gx - sx)


def pn_heading(x, y, goal):
    """Pure-pursuit heading [rad] from ``(x, y)`` to ``goal``: ``atan2(gy - y, gx - x)``, in (-pi, pi].

    This is the paper's proportional navigation toward a fixed target (the line of sight to a non-moving
    target does not rotate on its own, so PN reduces to pointing at it). At the goal itself the bearing is
    undefined; ``atan2(0, 0) = 0`` is returned, never NaN.
    """
    gx, gy = _xy(goal, "goal")
    return np.arctan2(gy - np.asarray(y, dtype=float), gx - np.asarray(x, dtype=float))


def cross_track_current(start, goal, current_u, current_v):
    """Current component c_n [m/s] along the unit normal n = (-sin theta_L, cos theta_L) of the start-goal line.

    Positive c_n pushes the vehicle to the left of the line (seen travelling from start to goal).
    """
    th = line_angle(start, goal)
    return -np.sin(th) * np.asarray(current_u, dtype=float) + np.cos(th) * np.asarray(current_v, dtype=float)


def _check_speed(speed):
    s = np.asarray(speed, dtype=float)
    if not np.all(np.isfinite(s)) or np.any(s <= 0.0):
        raise ValueError(f"speed must be positive and finite (the vehicle's advance speed in m/s), got {speed!r}")
    return s


def _check_max_correction(max_correction):
    m = float(max_correction)
    if not (0.0 <= m <= np.pi / 2):
        raise ValueError(f"max_correction must lie in [0, pi/2] rad, got {max_correction!r}")
    return m


def tracking_correction(c_n, speed, max_correction=np.pi / 2):
    """Heading correction [rad] that cancels a cross-track current ``c_n`` with a vehicle of ``speed``.

    ``asin(clip(c_n / speed, -1, 1))``, its magnitude capped at ``max_correction``. Steering
    ``theta_L - correction`` makes the vehicle's own normal velocity ``speed * sin(psi - theta_L)`` equal to
    ``-c_n``. When ``|c_n| >= speed * sin(max_correction)`` the correction saturates: the vehicle still points
    as far into the cross current as allowed, but the uncancelled part drifts it off the line (the paper's
    explanation of why tracking does badly in Table VI).
    """
    s = _check_speed(speed)
    m = _check_max_correction(max_correction)
    corr = np.arcsin(np.clip(np.asarray(c_n, dtype=float) / s, -1.0, 1.0))
    return np.clip(corr, -m, m)


def tracking_heading(x, y, start, goal, current_u, current_v, speed, max_correction=np.pi / 2):
    """Straight-line tracking heading [rad] (paper Sec. IV-B, Fig. 7), in (-pi, pi].

    With theta_L the direction of the line from ``start`` to ``goal``, ``n = (-sin theta_L, cos theta_L)`` its
    unit normal and ``c_n = (current_u, current_v) . n`` the current normal to the line at the vehicle's
    present position, the command is::

        psi = psi_PN - asin(clip(c_n / speed, -1, 1))      (correction magnitude capped at max_correction)

    where ``psi_PN`` is the pure-pursuit heading :func:`pn_heading`. On the line (``psi_PN = theta_L``) the
    vehicle's own velocity then has normal component ``speed * sin(psi - theta_L) = -c_n``: the current's
    normal component is cancelled and the ground velocity points along the line, so the vehicle "slides on
    it". Off the line the pursuit term steers it back toward the goal.

    If ``|c_n|`` exceeds what the vehicle can cancel (``speed * sin(max_correction)``), the correction
    saturates at ``+-max_correction`` and the vehicle drifts. The result is finite for every finite input,
    including a vehicle sitting on the goal (pursuit bearing 0) and a current stronger than the vehicle.

    ``current_u, current_v`` [m/s] are the current at ``(x, y)``, which the caller evaluates (so the law stays
    a pure function); ``speed`` [m/s] must be positive.
    """
    corr = tracking_correction(cross_track_current(start, goal, current_u, current_v), speed, max_correction)
    return wrap_angle(pn_heading(x, y, goal) - corr)


def intercept_heading(x, y, goal, current_u, current_v, speed, max_correction=np.pi / 2):
    """Current-compensated line of sight [rad], in (-pi, pi]: :func:`tracking_heading` on the line from the
    vehicle's present position to the goal, so the current's component across the line of sight is cancelled
    and the ground velocity points at the goal.

    The terminal law of the optimal policies. Pure pursuit (:func:`pn_heading`) in a cross current makes the
    ground track curve into the goal, so the turn it asks for grows without bound as the distance shrinks and a
    vehicle with a finite turning rate and an autopilot lag passes the 5 m circle and loops round it; the
    intercept heading keeps the ground track straight and the heading nearly constant to the end.
    """
    return tracking_heading(x, y, (x, y), goal, current_u, current_v, speed, max_correction)
