"""Print the R2D4 model's measured behaviour: speed, turns, stability, autopilot step responses.

    python scripts/model_behaviour.py

The numbers recorded in docs/r2d4-model.md come from this script.
"""

import math

import numpy as np
from scipy.optimize import curve_fit

from auv_current_env.autopilot import HeadingAutopilot
from auv_current_env.currents import UniformCurrent
from auv_current_env.vehicle import PSI, R, R2D4Params, U, V, cruise_state, rhs, rk4_step, simulate

STILL = UniformCurrent(0.0, 0.0)


def main() -> None:
    p = R2D4Params()
    print(f"still-water speed   {p.cruise_speed:.4f} m/s")
    for deg in (7.3, 20.0):
        s = simulate(cruise_state(0, 0, 0), math.radians(deg), STILL, 0.0, 300.0, 0.1)
        speed = math.hypot(s[U], s[V])
        print(f"steady turn {deg:4.1f} deg: radius {speed / s[R]:.1f} m, yaw rate {math.degrees(s[R]):.2f} deg/s, "
              f"speed {speed:.3f} m/s")
    c = p.constants()

    def sway_yaw(vr):
        d = rhs(0.0, p.cruise_speed, vr[0], vr[1], 0.0, 0.0, 0, 0, 0, 0, 0, 0, c)
        return np.array([d[V], d[R]])

    eps = 1e-6
    jac = np.column_stack([(sway_yaw(e) - sway_yaw(-e)) / (2 * eps) for e in np.eye(2) * eps])
    print("sway-yaw eigenvalues", np.round(np.sort(np.linalg.eigvals(jac).real), 3))
    s = cruise_state(0, 0, 0)
    s[6] = math.radians(1.0)
    rates = []
    for _ in range(600):
        s = rk4_step(s, math.radians(1.0), STILL, 0.0, 0.1)
        rates.append(s[R] / math.radians(1.0))
    t = np.arange(1, 601) * 0.1
    (K, T), _ = curve_fit(lambda t, K, T: K * (1 - np.exp(-t / T)), t, np.array(rates), p0=(0.19, 2.5))
    print(f"Nomoto fit          K = {K:.3f} 1/s, T = {T:.2f} s")
    print("\nautopilot step | overshoot | rise 10-90 % | settled 2 %")
    for step in (5.0, 30.0, 90.0, 179.0):
        ap = HeadingAutopilot()
        s = cruise_state(0, 0, 0)
        headings = []
        for i in range(1500):
            s = rk4_step(s, ap(math.radians(step), s[PSI], s[R], 0.1), STILL, i * 0.1, 0.1)
            headings.append(math.degrees(s[PSI]))
        h = np.array(headings)
        tt = np.arange(1, h.size + 1) * 0.1
        rise = tt[np.argmax(h >= 0.9 * step)] - tt[np.argmax(h >= 0.1 * step)]
        outside = np.nonzero(np.abs(h - step) > 0.02 * step)[0]
        print(f"{step:14.0f} | {max(0.0, (h.max() - step) / step * 100):8.2f} % | {rise:10.1f} s | "
              f"{tt[outside[-1]] if outside.size else 0.0:9.1f} s")


if __name__ == "__main__":
    main()
