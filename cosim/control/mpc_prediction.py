"""The MPC's predictions over its horizon, condensed: linear (exact sampling of the design model)
and nonlinear (the REMUS model, linearised along the predicted trajectory), and its terminal cost.

Both predict the augmented state ``z = [x; u_prev]`` (x = [w, q, theta, z], u_prev the move of
the previous sample) at the MPC's samples t_j = t_0 + j Ts, for the moves u_0 .. u_(N-1):

.. math::

    z_{j+1} = A_j z_j + B_j u_j + d_j,\\qquad
    A_j = \\begin{bmatrix} A^x_j & b^0_j \\\\ 0 & 0 \\end{bmatrix},\\quad
    B_j = \\begin{bmatrix} b^1_j \\\\ 1 \\end{bmatrix}.

Between two samples the fin is held at the move (``hold``), or, with a fin-rate limit, ramps from
the previous move to the new one in steps of the communication step h, reaching it at the last
step of the sample (``ramp``: at substep i of M = Ts / h the fin is u_prev + (i + 1) / M (u -
u_prev)); u_prev enters only then (b^0 = 0 for ``hold``). The wave forces the plant receives are
held over each communication step (the master samples them at t_k), so the wave state is predicted
as ``xi_(j+1) = Phi xi_j`` with ``Phi = expm(G Ts)`` and its effect over a sample is summed step by
step. Condensing gives the predicted samples z_1 .. z_N as an affine function of the moves,
``Z = c + S U`` (:class:`Condensed`).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from cosim.control.checks import as_matrix, as_scalar
from cosim.control.linalg import expm, solve_discrete_are
from cosim.errors import SynthesisError
from cosim.plant.remus_dynamics import RemusDynamics

__all__ = [
    "Condensed",
    "LinearPrediction",
    "NonlinearPrediction",
    "SampledModel",
    "TerminalCost",
    "condense",
    "sample_model",
    "terminal_cost",
]

N_STATES = 4
N_AUGMENTED = N_STATES + 1  # the state and the previous move


@dataclass(frozen=True)
class SampledModel:
    """The design model sampled at Ts: ``z+ = A z + B u + E xi``, ``xi+ = Phi xi``.

    Attributes
    ----------
    A, B, E
        (5, 5), (5,), (5, nxi) of the augmented state; exact for the linear plant under the
        hold (or ramp) of the fin and the sample-and-hold of the wave forces at ``h``.
    Phi
        ``expm(G Ts)`` (nxi, nxi).
    steps
        M = Ts / h, the communication steps in one sample.
    ramp
        Whether the fin ramps to the move over the sample (with a rate limit) or is held.
    """

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    Phi: np.ndarray
    Ts: float
    h: float
    steps: int
    ramp: bool

    def ramp_fraction(self, i: int) -> float:
        """The fraction of the way from the previous move to the new one at substep i."""
        return (i + 1) / self.steps if self.ramp else 1.0


def sample_steps(Ts: float, h: float) -> int:
    """M = Ts / h, which must be a whole number >= 1."""
    Ts = as_scalar(Ts, "sample_time", unit=" s")
    steps = round(Ts / h)
    if steps < 1 or abs(steps * h - Ts) > 1e-9 * max(Ts, h):
        raise SynthesisError(f"sample_time must be a whole multiple of the communication step h = {h:g} s; found {Ts:g} s")
    return steps


def sample_model(A: np.ndarray, B: np.ndarray, G: np.ndarray, H: np.ndarray, *, h: float, Ts: float, ramp: bool) -> SampledModel:
    """Sample ``x' = A x + B delta + F``, ``F = H xi``, ``xi' = G xi`` at the MPC's sample time.

    Over one communication step the fin and the force are held (the master's sample and hold):
    ``expm([[A, B, I], [0, 0, 0]] h)`` gives ``A_h``, ``B_h``, ``Gamma_h``; over the M steps of a
    sample (F_i = H Phi_h^i xi, fin ``u_prev + lambda_i (u - u_prev)``)

    .. math::

        A^x = A_h^M,\\quad b^1 = \\sum_i A_h^{M-1-i} B_h \\lambda_i,\\quad
        b^0 = \\sum_i A_h^{M-1-i} B_h (1 - \\lambda_i),\\quad
        E^x = \\sum_i A_h^{M-1-i} \\Gamma_h H \\Phi_h^i.
    """
    A = as_matrix(A, "A", shape=(N_STATES, N_STATES))
    B = as_matrix(B, "B", shape=(N_STATES, 1))
    G = as_matrix(G, "G", shape=(None, None))
    H = as_matrix(H, "H", shape=(N_STATES, G.shape[0]))
    h = as_scalar(h, "h", unit=" s")
    steps = sample_steps(Ts, h)
    n = N_STATES
    block = np.zeros((2 * n + 1, 2 * n + 1))
    block[:n, :n] = A
    block[:n, n] = B[:, 0]
    block[:n, n + 1 :] = np.eye(n)
    transition = expm(block * h)
    A_h, B_h, Gamma_h = transition[:n, :n], transition[:n, n], transition[:n, n + 1 :]
    Phi_h = expm(G * h)
    model = SampledModel(np.zeros((0, 0)), np.zeros(0), np.zeros((0, 0)), expm(G * (steps * h)), steps * h, h, steps, ramp)
    b1 = np.zeros(n)
    b0 = np.zeros(n)
    E = np.zeros((n, G.shape[0]))
    power = np.eye(n)  # A_h^(M-1-i), built from the last substep backwards
    wave = [np.linalg.matrix_power(Phi_h, i) for i in range(steps)]
    for i in reversed(range(steps)):
        fraction = model.ramp_fraction(i)
        b1 += power @ B_h * fraction
        b0 += power @ B_h * (1.0 - fraction)
        E += power @ Gamma_h @ H @ wave[i]
        power = power @ A_h
    A_aug = np.zeros((N_AUGMENTED, N_AUGMENTED))
    A_aug[:n, :n] = power
    A_aug[:n, n] = b0
    B_aug = np.append(b1, 1.0)
    E_aug = np.vstack([E, np.zeros((1, G.shape[0]))])
    return SampledModel(A_aug, B_aug, E_aug, model.Phi, model.Ts, h, steps, ramp)


@dataclass(frozen=True)
class TerminalCost:
    """``rho^N [(z_N - r)^T P (z_N - r) + 2 (z_N - r)^T P_xi xi_N]``: the cost-to-go of the
    unconstrained sampled problem, and its control law ``u = -K z - K_xi xi``.

    ``residuals`` are the relative residuals of the Riccati and Stein equations.
    """

    P: np.ndarray
    P_xi: np.ndarray
    K: np.ndarray
    K_xi: np.ndarray
    rho: float
    residuals: dict[str, float]


def terminal_cost(model: SampledModel, Q: np.ndarray, R: float, *, alpha: float, feedforward: bool = True) -> TerminalCost:
    """The infinite-horizon cost of the sampled model with the stage cost
    ``rho^j (z_j^T Q_z z_j + R u_j^2) Ts``, ``rho = exp(2 alpha Ts)``, ``Q_z = diag(Q, 0)``.

    The weight rho^j is the sampled ``e^(2 alpha t)`` of the project's LQR design, so the scaled
    system ``(sqrt(rho) A, sqrt(rho) B, sqrt(rho) E, sqrt(rho) Phi)`` has the ordinary cost. For
    it: the discrete Riccati equation ``P = Q_z Ts + A^T P A - A^T P B (R Ts + B^T P B)^-1 B^T P A``,
    ``K = (R Ts + B^T P B)^-1 B^T P A``; the wave term from the Stein equation

    .. math::

        P_\\xi = A_{cl}^T (P E + P_\\xi \\Phi),\\qquad A_{cl} = A - B K,\\qquad
        K_\\xi = (R T_s + B^T P B)^{-1} B^T (P E + P_\\xi \\Phi)

    (the discrete counterpart of the ODRC's Sylvester equation); without ``feedforward``,
    ``P_xi = 0`` and ``K_xi = 0``.
    """
    Ts = model.Ts
    rho = float(np.exp(2.0 * alpha * Ts))
    s = np.sqrt(rho)
    A, B, E, Phi = s * model.A, s * model.B[:, None], s * model.E, s * model.Phi
    Qz = np.zeros((N_AUGMENTED, N_AUGMENTED))
    Qz[:N_STATES, :N_STATES] = Q * Ts
    Rd = np.array([[R * Ts]])
    try:
        P = solve_discrete_are(A, B, Qz, Rd)
    except (np.linalg.LinAlgError, ValueError) as error:
        raise SynthesisError(f"the MPC's terminal cost: the discrete Riccati equation has no stabilising solution ({error})") from None
    P = 0.5 * (P + P.T)
    gain = Rd + B.T @ P @ B
    K = np.linalg.solve(gain, B.T @ P @ A)
    riccati = Qz + A.T @ P @ A - A.T @ P @ B @ K - P
    residuals = {"riccati": float(np.linalg.norm(riccati)) / max(float(np.linalg.norm(P)), 1e-300)}
    nxi = Phi.shape[0]
    if feedforward and nxi:
        closed = A - B @ K
        # vec(Acl^T P_xi Phi) = (Phi^T kron Acl^T) vec(P_xi), column-major.
        lhs = np.eye(N_AUGMENTED * nxi) - np.kron(Phi.T, closed.T)
        P_xi = np.linalg.solve(lhs, (closed.T @ P @ E).reshape(-1, order="F")).reshape(N_AUGMENTED, nxi, order="F")
        stein = closed.T @ (P @ E + P_xi @ Phi) - P_xi
        residuals["stein"] = float(np.linalg.norm(stein)) / max(float(np.linalg.norm(P_xi)), 1e-300)
        K_xi = np.linalg.solve(gain, B.T @ (P @ E + P_xi @ Phi))
    else:
        P_xi = np.zeros((N_AUGMENTED, nxi))
        K_xi = np.zeros((1, nxi))
    return TerminalCost(P, P_xi, K[0], K_xi[0], rho, residuals)


@dataclass(frozen=True)
class Condensed:
    """The predicted samples ``Z = c + S U``: ``c`` (N, 5) and ``S`` (N, 5, N), row j being
    z_(j+1)."""

    c: np.ndarray
    S: np.ndarray


def condense(A: np.ndarray, B: np.ndarray, d: np.ndarray, z0: np.ndarray) -> Condensed:
    """Eliminate the states of ``z_(j+1) = A_j z_j + B_j u_j + d_j`` from z_0 = ``z0``.

    ``A`` (N, 5, 5) or (5, 5) for all j, ``B`` (N, 5) or (5,), ``d`` (N, 5).
    """
    N = d.shape[0]
    A = np.broadcast_to(A, (N, N_AUGMENTED, N_AUGMENTED))
    B = np.broadcast_to(B, (N, N_AUGMENTED))
    c = np.empty((N, N_AUGMENTED))
    S = np.zeros((N, N_AUGMENTED, N))
    state = z0
    for j in range(N):
        state = A[j] @ state + d[j]
        c[j] = state
        if j:
            S[j, :, :j] = A[j] @ S[j - 1, :, :j]
        S[j, :, j] = B[j]
    return Condensed(c, S)


class LinearPrediction:
    """The sampled design model: ``Z = c(z_0, xi_0) + S U`` with S fixed, built once."""

    def __init__(self, model: SampledModel, *, horizon: int) -> None:
        self.model = model
        self.horizon = N = horizon
        nxi = model.Phi.shape[0]
        self.wave = np.stack([np.linalg.matrix_power(model.Phi, j) for j in range(N + 1)])  # Phi^j
        # c is linear in p = [z_0; xi_0]: condense the unit responses once.
        basis = np.eye(N_AUGMENTED + nxi)
        self.free = np.empty((N, N_AUGMENTED, N_AUGMENTED + nxi))
        for column in range(N_AUGMENTED + nxi):
            z0, xi0 = basis[column, :N_AUGMENTED], basis[column, N_AUGMENTED:]
            d = np.einsum("ik,jk->ji", model.E, self.wave[:N] @ xi0)
            self.free[:, :, column] = condense(model.A, model.B, d, z0).c
        self.S = condense(model.A, model.B, np.zeros((N, N_AUGMENTED)), np.zeros(N_AUGMENTED)).S

    def predict(self, z0: np.ndarray, xi0: np.ndarray) -> Condensed:
        """The prediction from the sample's state and wave estimate."""
        return Condensed(self.free @ np.concatenate([z0, xi0]), self.S)


class NonlinearPrediction:
    """The REMUS model linearised along a trajectory (a real-time iteration, multiple shooting).

    Each sample j of the guess ``(zbar_j, ubar_j)`` is integrated over Ts by ``substeps`` RK4
    steps of the nonlinear model (the fin as in :class:`SampledModel`, the wave forces
    ``H expm(G tau) xi_j`` at the RK4 stage times), all samples at once, with the exact
    derivatives of the integration; then

    .. math::

        z_{j+1} \\approx f_j + A_j (z_j - \\bar z_j) + B_j (u_j - \\bar u_j)

    is condensed. The guess is the previous sample's prediction shifted by one sample, its
    first state the measured one.
    """

    def __init__(self, dynamics: RemusDynamics, model: SampledModel, G: np.ndarray, H: np.ndarray, *, horizon: int, substeps: int) -> None:
        self.dynamics = dynamics
        self.model = model
        self.horizon = horizon
        self.substeps = substeps
        dt = model.Ts / substeps
        self.dt = dt
        # The forces at the stage times of each substep, as matrices of xi_j: H expm(G tau).
        self.stage_forces = [tuple(H @ expm(G * (s * dt + f * dt)) for f in (0.0, 0.5, 1.0)) for s in range(substeps)]
        # The fin's fraction of the way to the new move, averaged over each substep's h-steps.
        per_step = np.array([model.ramp_fraction(i) for i in range(model.steps)])
        edges = np.linspace(0.0, model.steps, substeps + 1)
        self.fractions = np.array(
            [np.mean(per_step[int(np.floor(a)) : max(int(np.ceil(b)), int(np.floor(a)) + 1)]) for a, b in itertools.pairwise(edges)]
        )

    def linearise(self, zbar: np.ndarray, ubar: np.ndarray, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``f_j``, ``A_j``, ``B_j`` at the guess: zbar (N, 5), ubar (N,), xi (N, nxi).

        Returns the end points f (N, 5), A (N, 5, 5), B (N, 5) and the affine term
        ``d_j = f_j - A_j zbar_j - B_j ubar_j`` (N, 5).
        """
        N = zbar.shape[0]
        x = zbar[:, :N_STATES]
        previous, move = zbar[:, N_STATES], ubar
        dx_dx = np.broadcast_to(np.eye(N_STATES), (N, N_STATES, N_STATES)).copy()
        dx_du = np.zeros((N, N_STATES))
        dx_dprev = np.zeros((N, N_STATES))
        for s in range(self.substeps):
            fraction = self.fractions[s]
            fin = previous + fraction * (move - previous)
            forces = tuple(xi @ M.T for M in self.stage_forces[s])
            x, step_x, step_fin = self.dynamics.rk4_sensitivities(x, fin, forces, self.dt)
            dx_dx = step_x @ dx_dx
            dx_du = np.einsum("nij,nj->ni", step_x, dx_du) + fraction * step_fin
            dx_dprev = np.einsum("nij,nj->ni", step_x, dx_dprev) + (1.0 - fraction) * step_fin
        f = np.concatenate([x, move[:, None]], axis=1)
        A = np.zeros((N, N_AUGMENTED, N_AUGMENTED))
        A[:, :N_STATES, :N_STATES] = dx_dx
        A[:, :N_STATES, N_STATES] = dx_dprev
        B = np.concatenate([dx_du, np.ones((N, 1))], axis=1)
        d = f - np.einsum("nij,nj->ni", A, zbar) - B * ubar[:, None]
        return f, A, B, d

    def predict(self, zbar: np.ndarray, ubar: np.ndarray, xi: np.ndarray) -> Condensed:
        """The prediction linearised at the guess; ``zbar[0]`` is the measured sample state."""
        _, A, B, d = self.linearise(zbar, ubar, xi)
        return condense(A, B, d, zbar[0])
