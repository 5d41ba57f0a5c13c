"""An estimate of the unmodelled constant force and moment from the plant's own measurements: a
Kalman filter on the state augmented with the bias (``controller.bias_estimate``,
``docs/method.md``).

The design model with a constant bias d entering the heave and pitch accelerations,

.. math::

    x' = A x + B u + F + E d,\\qquad d' = 0,\\qquad y = x,

sampled exactly with u, F and d held over the step h, is

.. math::

    z_{k+1} = \\begin{bmatrix} A_d & E_d \\\\ 0 & I \\end{bmatrix} z_k
            + \\begin{bmatrix} B_d \\\\ 0 \\end{bmatrix} u_k
            + \\begin{bmatrix} F_d \\\\ 0 \\end{bmatrix} F_k,\\qquad z = [x; d],

and the steady-state Kalman predictor with the per-step covariances W (blockdiag of the state's and
the bias's random walk) and V (the measurement's) is

.. math::

    \\hat z_{k+1} = (A_z - L C_z) \\hat z_k + L y_k + B_z u_k + F_z F_k,\\qquad C_z = [I, 0]:

one linear state block over the inputs ``[y; u; F]`` whose last two outputs are the bias estimate,
which the law's bias feedforward (:func:`cosim.control.tracking.bias_feedforward`) cancels. On the
nonlinear plant the net buoyancy and moment, which no linear design models, are such a bias.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim.control import linalg
from cosim.control.checks import relative_residual
from cosim.control.tracking import BIAS_INPUT
from cosim.errors import SynthesisError

__all__ = ["BIAS_OUTPUTS", "BiasObserver", "design_bias_observer"]

#: The observer's outputs: the state estimate and the bias estimate (heave, pitch accelerations).
BIAS_OUTPUTS = ("w_hat", "q_hat", "theta_hat", "z_hat", "d_w", "d_q")


@dataclass(frozen=True, eq=False)
class BiasObserver:
    """The sampled Kalman predictor on ``[x; d]``: ``z_hat[k+1] = M [z_hat[k]; y_k; u_k; F_k]``.

    ``M`` is (6, 6 + 4 + 1 + n_F) with n_F = 4 with a disturbance, 0 without; ``L`` the gain;
    ``residual`` the Riccati equation's relative residual.
    """

    M: np.ndarray
    L: np.ndarray
    E: np.ndarray
    h: float
    residual: float
    with_waves: bool

    def to_dict(self) -> dict[str, Any]:
        return {"L": self.L.tolist(), "E": self.E.tolist(), "h": self.h, "residual": self.residual, "with_waves": self.with_waves}


def _sampled(A: np.ndarray, B: np.ndarray, E: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A_d, B_d, F_d, E_d of ``x' = A x + B u + F + E d`` with u, F, d held over h (one matrix exponential)."""
    n, m, r = A.shape[0], B.shape[1], E.shape[1]
    size = n + m + n + r
    augmented = np.zeros((size, size))
    augmented[:n, :n] = A
    augmented[:n, n : n + m] = B
    augmented[:n, n + m : n + m + n] = np.eye(n)
    augmented[:n, n + m + n :] = E
    sampled = linalg.expm(augmented * h)
    return sampled[:n, :n], sampled[:n, n : n + m], sampled[:n, n + m : n + m + n], sampled[:n, n + m + n :]


def design_bias_observer(
    A: Any,
    B: Any,
    *,
    h: float,
    process_noise: float,
    bias_noise: float,
    measurement_noise: float,
    taken: Sequence[bool] | None = None,
    E: Any = BIAS_INPUT,
) -> BiasObserver:
    """The Kalman predictor of the state and a constant bias, for the design model (A, B).

    Parameters
    ----------
    h
        The communication step [s].
    process_noise, bias_noise, measurement_noise
        Per-step variances of the state's model error, of the bias's random walk and of the
        measurement (scalars times identity).
    taken
        Which of the four wave channels the plant takes (None: no disturbance: no F inputs).
    E
        How the bias enters the state derivative (default: heave and pitch accelerations).

    Raises
    ------
    SynthesisError
        A variance that is not > 0 (the bias must be excited to be tracked), or a Riccati
        equation that fails or leaves a residual above 1e-9.
    """
    A, B, E = (np.asarray(M, dtype=float) for M in (A, B, E))
    for name, value in (("process_noise", process_noise), ("bias_noise", bias_noise), ("measurement_noise", measurement_noise)):
        if not (np.isfinite(value) and value > 0):
            raise SynthesisError(f"bias_estimate.{name}: expected a finite number > 0, found {value!r}")
    n, r = A.shape[0], E.shape[1]
    A_d, B_d, F_d, E_d = _sampled(A, B, E, h)
    if taken is not None:
        F_d = F_d * np.asarray(taken, dtype=float)  # a channel the plant does not take moves nothing
    A_z = np.block([[A_d, E_d], [np.zeros((r, n)), np.eye(r)]])
    C_z = np.hstack([np.eye(n), np.zeros((n, r))])
    W = np.diag([float(process_noise)] * n + [float(bias_noise)] * r)
    V = float(measurement_noise) * np.eye(n)
    try:
        Sigma = linalg.solve_discrete_are(A_z.T, C_z.T, W, V)
    except (np.linalg.LinAlgError, ValueError) as error:
        raise SynthesisError(f"bias_estimate: the Kalman Riccati equation failed: {error}") from None
    Sigma = 0.5 * (Sigma + Sigma.T)
    innovation = C_z @ Sigma @ C_z.T + V
    L = np.linalg.solve(innovation, C_z @ Sigma @ A_z.T).T
    propagated = A_z @ Sigma @ A_z.T
    correction = L @ innovation @ L.T
    residual = relative_residual(propagated - correction + W - Sigma, propagated, correction, W, Sigma)
    if not residual <= 1e-9:
        raise SynthesisError(f"bias_estimate: residual {residual:.3g} of the Kalman Riccati equation exceeds 1e-9")
    B_z = np.vstack([B_d, np.zeros((r, B.shape[1]))])
    blocks = [A_z - L @ C_z, L, B_z]
    if taken is not None:
        blocks.append(np.vstack([F_d, np.zeros((r, n))]))
    return BiasObserver(np.ascontiguousarray(np.hstack(blocks)), L, E, float(h), float(residual), taken is not None)
