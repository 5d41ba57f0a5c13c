"""The nonlinear vertical-plane REMUS model in Python: the equations of the AuvNonlinear FMU.

The same equations as ``fmus/AuvNonlinear/model.c`` (seed paper eq. 1 with x_G = x_B = z_B = 0,
the rigid-body ``m z_G`` terms, quadratic crossflow drag, hydrostatics, fin saturation), with the
coefficients of :func:`cosim.plant.coefficients.load_coefficients`:

.. math::

    M \\begin{bmatrix} w' \\\\ q' \\end{bmatrix} =
    \\begin{bmatrix}
      m u q + m z_G q^2 + Z_{uq} u q + Z_{uw} u w + Z_{ww} w|w| + Z_{qq} q|q|
        + (W - B)\\cos\\theta + Z_{uu\\delta} u^2 \\delta \\\\
      -m z_G w q + M_{uq} u q + M_{uw} u w + M_{ww} w|w| + M_{qq} q|q|
        - z_G W \\sin\\theta + M_{uu\\delta} u^2 \\delta
    \\end{bmatrix},\\qquad \\theta' = q,\\qquad z' = w\\cos\\theta - u\\sin\\theta,

with ``M`` the heave-pitch block of :func:`~cosim.plant.coefficients.mass_matrix`, ``delta`` the
fin angle saturated at ``delta_max``, and the disturbance ``F`` added to each derivative. A
prediction model (the MPC's ``prediction: nonlinear``) evaluates it, its Jacobians and its RK4
steps for many points at once: every function takes arrays with any leading shape.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cosim.control.checks import as_scalar
from cosim.plant.coefficients import LINEAR_COEFFICIENTS, load_coefficients, mass_matrix

__all__ = ["NONLINEAR_COEFFICIENTS", "RemusDynamics"]

#: The coefficients of the nonlinear model: the linear ones, the buoyancy and the crossflow drag.
NONLINEAR_COEFFICIENTS: dict[str, str] = {
    **LINEAR_COEFFICIENTS,
    "B": "rigid_body",
    "Z_ww": "crossflow_drag",
    "Z_qq": "crossflow_drag",
    "M_ww": "crossflow_drag",
    "M_qq": "crossflow_drag",
}


@dataclass(frozen=True)
class RemusDynamics:
    """``x' = f(x, delta) + F`` of the vertical plane, x = [w, q, theta, z], at forward speed u.

    Build it with :meth:`from_coefficients`. ``inverse_mass`` is the inverse of the heave-pitch
    mass block; the heave force and pitch moment are divided through it as the FMU does.
    """

    u: float
    c: Mapping[str, float]
    delta_max: float
    inverse_mass: np.ndarray

    @classmethod
    def from_coefficients(
        cls, coefficients: Mapping[str, float] | str | Path | None = None, *, u: float, delta_max: float | None = None
    ) -> RemusDynamics:
        """The model of the coefficients (None: the packaged REMUS data) at forward speed ``u``.

        ``delta_max`` [rad] defaults to the coefficients' ``delta_max`` (REMUS: 0.2374), else no
        saturation.
        """
        u = as_scalar(u, "u", what="forward speed", unit=" m/s")
        c = load_coefficients(coefficients, required=NONLINEAR_COEFFICIENTS)
        limit = delta_max if delta_max is not None else c.get("delta_max", np.inf)
        return cls(u=u, c=dict(c), delta_max=float(limit), inverse_mass=np.linalg.inv(mass_matrix(c)[:2, :2]))

    def derivatives(self, x: np.ndarray, delta: np.ndarray, F: np.ndarray | None = None) -> np.ndarray:
        """``x' = f(x, delta) + F`` for states (..., 4), fin angles (...) and forces (..., 4)."""
        c, u = self.c, self.u
        x = np.asarray(x, dtype=float)
        w, q, theta = x[..., 0], x[..., 1], x[..., 2]
        d = np.clip(delta, -self.delta_max, self.delta_max)
        m, zg = c["m"], c["z_G"]
        aw, aq = np.abs(w), np.abs(q)
        cos, sin = np.cos(theta), np.sin(theta)
        heave = (
            (m * u + c["Z_uq"] * u) * q
            + m * zg * q * q
            + c["Z_uw"] * u * w
            + c["Z_ww"] * w * aw
            + c["Z_qq"] * q * aq
            + (c["W"] - c["B"]) * cos
            + c["Z_uu_delta"] * u * u * d
        )
        pitch = (
            -m * zg * w * q
            + c["M_uq"] * u * q
            + c["M_uw"] * u * w
            + c["M_ww"] * w * aw
            + c["M_qq"] * q * aq
            - zg * c["W"] * sin
            + c["M_uu_delta"] * u * u * d
        )
        (i11, i12), (i21, i22) = self.inverse_mass
        dx = np.empty(x.shape)
        dx[..., 0] = i11 * heave + i12 * pitch
        dx[..., 1] = i21 * heave + i22 * pitch
        dx[..., 2] = q
        dx[..., 3] = w * cos - u * sin
        return dx if F is None else dx + F

    def jacobians(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``df/dx`` (..., 4, 4) and ``df/d delta`` (4,) of the unsaturated model at x (..., 4).

        ``d|v| v / dv = 2 |v|``; the fin derivative is the slope inside the limit, which is where
        a constrained prediction keeps the fin.
        """
        c, u = self.c, self.u
        x = np.asarray(x, dtype=float)
        w, q, theta = x[..., 0], x[..., 1], x[..., 2]
        m, zg = c["m"], c["z_G"]
        aw, aq = np.abs(w), np.abs(q)
        cos, sin = np.cos(theta), np.sin(theta)
        # Rows: d(heave)/d(w, q, theta) and d(pitch)/d(w, q, theta); nothing depends on z.
        hw = c["Z_uw"] * u + 2.0 * c["Z_ww"] * aw
        hq = m * u + 2.0 * m * zg * q + c["Z_uq"] * u + 2.0 * c["Z_qq"] * aq
        ht = -(c["W"] - c["B"]) * sin
        pw = -m * zg * q + c["M_uw"] * u + 2.0 * c["M_ww"] * aw
        pq = -m * zg * w + c["M_uq"] * u + 2.0 * c["M_qq"] * aq
        pt = -zg * c["W"] * cos
        (i11, i12), (i21, i22) = self.inverse_mass
        J = np.zeros((*w.shape, 4, 4))
        J[..., 0, 0] = i11 * hw + i12 * pw
        J[..., 0, 1] = i11 * hq + i12 * pq
        J[..., 0, 2] = i11 * ht + i12 * pt
        J[..., 1, 0] = i21 * hw + i22 * pw
        J[..., 1, 1] = i21 * hq + i22 * pq
        J[..., 1, 2] = i21 * ht + i22 * pt
        J[..., 2, 1] = 1.0
        J[..., 3, 0] = cos
        J[..., 3, 2] = -w * sin - u * cos
        b = np.zeros(4)
        b[:2] = self.inverse_mass @ np.array([c["Z_uu_delta"], c["M_uu_delta"]]) * u * u
        return J, b

    def rk4(self, x: np.ndarray, delta: np.ndarray, forces: tuple[np.ndarray, np.ndarray, np.ndarray], dt: float) -> np.ndarray:
        """One classical Runge-Kutta step of length ``dt`` from x (..., 4), the fin held at
        ``delta`` (...), the disturbance at the step's start, middle and end ``forces``."""
        F0, Fm, F1 = forces
        k1 = self.derivatives(x, delta, F0)
        k2 = self.derivatives(x + 0.5 * dt * k1, delta, Fm)
        k3 = self.derivatives(x + 0.5 * dt * k2, delta, Fm)
        k4 = self.derivatives(x + dt * k3, delta, F1)
        return x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    def rk4_sensitivities(
        self, x: np.ndarray, delta: np.ndarray, forces: tuple[np.ndarray, np.ndarray, np.ndarray], dt: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The RK4 step of :meth:`rk4` and its exact derivatives: ``(x+, dx+/dx, dx+/d delta)``
        of shapes (..., 4), (..., 4, 4), (..., 4), by the chain rule through the four stages."""
        F0, Fm, F1 = forces
        x = np.asarray(x, dtype=float)
        eye = np.broadcast_to(np.eye(4), (*x.shape[:-1], 4, 4))
        k_sum = np.zeros(x.shape)
        dk_x_sum = np.zeros((*x.shape, 4))
        dk_u_sum = np.zeros(x.shape)
        k: np.ndarray = np.zeros(x.shape)
        dk_x: np.ndarray = np.zeros((*x.shape, 4))
        dk_u: np.ndarray = np.zeros(x.shape)
        # Stage s is evaluated at x + a_s dt k_(s-1) and enters the sum with weight w_s.
        for a, weight, F in ((0.0, 1.0, F0), (0.5, 2.0, Fm), (0.5, 2.0, Fm), (1.0, 1.0, F1)):
            point = x + a * dt * k
            dpoint_x = eye + a * dt * dk_x
            dpoint_u = a * dt * dk_u
            J, b = self.jacobians(point)
            k = self.derivatives(point, delta, F)
            dk_x = J @ dpoint_x
            dk_u = np.einsum("...ij,...j->...i", J, dpoint_u) + b
            k_sum += weight * k
            dk_x_sum += weight * dk_x
            dk_u_sum += weight * dk_u
        step = dt / 6.0
        return x + step * k_sum, eye + step * dk_x_sum, step * dk_u_sum
