"""A depth autopilot by successive loop closure, as in Fossen's Handbook of Marine Craft
Hydrodynamics and Motion Control (2021, chapter 15): an inner pitch loop that holds a commanded
pitch angle with the stern plane, inside an outer depth loop that commands the pitch.

    delta_s = -k_w w - k_q q - k_theta theta + k_r theta_d                      (inner loop)
    theta_d = sat(k_z (z - z_ref) + k_i * integral(z - z_ref), theta_max)        (outer loop)

The inner loop is designed on the heave-pitch part of the scenario's design model (the context's
A, B; x = [w, q, theta]): its poles placed at omega (-zeta +- j sqrt(1 - zeta^2)) and -omega, and
k_r chosen so that theta settles at theta_d. Heave is fed back too because REMUS's Munk moment
couples heave into pitch strongly enough that a pitch loop blind to it is unstable at cruise
speed. The outer loop is ``separation`` times slower: in the closed inner loop a steady theta_d
gives the depth rate z' = g theta_d, and k_z = -omega / (separation g) puts the depth pole at
-omega / separation. Depth is positive down, so going deeper takes a negative theta_d. The
integral stops while the pitch command is saturated (anti-windup by conditional integration).

Use it as ``controller: {type: python, factory: autopilot.py:make, parameters: {...}}``.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import place_poles


class DepthAutopilot:
    """The two loops; ``signals`` are recorded as ``controller.theta_d`` and ``controller.integral``."""

    signals = ("theta_d", "integral")

    def __init__(self, *, inner: np.ndarray, k_r: float, k_z: float, k_i: float, theta_max: float, h: float) -> None:
        self.inner, self.k_r, self.k_z, self.k_i = inner, k_r, k_z, k_i
        self.theta_max, self.h = theta_max, h
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0
        self.theta_d = 0.0

    def step(self, t: float, x: np.ndarray, F: np.ndarray, ref: float) -> float:
        error = x[3] - ref
        wanted = self.k_z * error + self.k_i * self.integral
        self.theta_d = max(-self.theta_max, min(self.theta_max, wanted))
        if wanted == self.theta_d:  # not saturated: integrate (conditional integration)
            self.integral += error * self.h
        return float(self.k_r * self.theta_d - self.inner @ x[:3])

    def report(self) -> tuple[float, float]:
        return self.theta_d, self.integral


def make(context, *, omega: float = 1.5, zeta: float = 0.8, separation: float = 3.0, integral_time: float = 20.0, theta_max: float = 0.35):
    """The autopilot for the scenario's design model.

    Parameters
    ----------
    omega, zeta
        Natural frequency [rad/s] and damping of the inner pitch loop.
    separation
        How many times slower the depth loop is than the pitch loop.
    integral_time
        The depth loop's integral time [s] (0: no integral action).
    theta_max
        The largest pitch angle the depth loop commands [rad].
    """
    A, B = np.asarray(context.A, dtype=float), np.asarray(context.B, dtype=float)
    a, b = A[:3, :3], B[:3]  # heave, pitch rate, pitch
    poles = [omega * complex(-zeta, np.sqrt(1 - zeta**2)), omega * complex(-zeta, -np.sqrt(1 - zeta**2)), -omega]
    inner = place_poles(a, b, poles).gain_matrix.ravel()
    closed = a - np.outer(b.ravel(), inner)
    steady = -np.linalg.solve(closed, b.ravel())  # [w, q, theta] per unit of k_r theta_d
    k_r = 1.0 / steady[2]  # theta settles at theta_d
    depth_rate = float(A[3, :3] @ steady) * k_r  # z' = g theta_d in the closed inner loop
    if depth_rate == 0.0:
        raise ValueError("in the design model a steady pitch gives no depth rate: the depth loop cannot be closed")
    k_z = -(omega / separation) / depth_rate
    k_i = k_z / integral_time if integral_time > 0.0 else 0.0
    return DepthAutopilot(inner=inner, k_r=k_r, k_z=k_z, k_i=k_i, theta_max=theta_max, h=context.h)
