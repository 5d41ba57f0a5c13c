"""Disturbance observer design (paper eq. 26-30, sign corrected).

The wave exosystem and its measured output are

.. math::

    \\xi' = G \\xi,\\qquad F = H \\xi,

with H of shape (p, nxi) (p = 4: one row per state channel of the plant). The paper writes the
observer as ``xi_hat' = G xi_hat - K_o (F - H xi_hat)``, whose error dynamics are
``G + K_o H``; that sign is wrong. The observer used here is

.. math::

    \\hat\\xi' = G \\hat\\xi + K_o (F - H \\hat\\xi),\\qquad
    e = \\xi - \\hat\\xi,\\quad e' = (G - K_o H) e.

It runs in discrete time at the communication step h, in one of three forms, all stored as a
:class:`DiscreteObserver` and advanced by :func:`observer_update`:

1. :func:`discrete_observer_from_poles` (**the default**): a predictor on the exact
   exosystem,

   .. math::

       \\hat\\xi_{k+1} = \\Phi \\hat\\xi_k + L (F_k - H \\hat\\xi_k),\\qquad \\Phi = e^{G h},

   with L placing eig(Phi - L H) at exp(p_i h) for the continuous poles p_i. The exosystem is
   autonomous, so ``xi_{k+1} = Phi xi_k`` and ``F_k = H xi_k`` hold *exactly* at the sample
   instants; the error then obeys ``e_{k+1} = (Phi - L H) e_k`` exactly and decays to zero
   like ``exp(p_i t_k)``, with no discretisation bias at any step size.
2. :func:`discrete_kalman_observer`: the same predictor with the steady-state Kalman gain of
   the sampled exosystem (discrete algebraic Riccati equation).
3. :func:`zoh_observer`: the exact zero-order-hold discretisation of a given continuous
   observer. It is exact for an F held constant over each step, which a wave force is not,
   so it has a steady-state error of order h under a persistent wave. Offered to reproduce
   designs made in continuous time.

Multi-output H: pole placement works on the range of H. With the SVD
``H = U_r S_r V_r^T`` of rank r, the gain is designed for the compressed output
``H_r = S_r V_r^T`` (r x nxi, full row rank) and returned as ``K_o = K_r U_r^T`` (nxi x p), so
``K_o H = K_r H_r`` and components of F outside the range of H (which the exosystem cannot
produce) are ignored. The paper's H has rank one. The Kalman gains use the full H and V.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim.cache import remembered_array
from cosim.control import linalg
from cosim.control.block_diagonal import (
    assemble,
    block_exponentials,
    multiply,
    sandwich,
    structured_blocks,
    unobservable_modes,
    update_eigenvalues,
)
from cosim.control.block_riccati import solve_filter_riccati
from cosim.control.checks import (
    as_matrix,
    as_scalar,
    as_vector,
    check_observable,
    check_positive_definite,
    check_positive_semidefinite,
    controllable_subspace,
    format_complex,
    relative_residual,
    square_root_factor,
)
from cosim.control.synthesis import RESIDUAL_TOL
from cosim.errors import SynthesisError

__all__ = [
    "DiscreteObserver",
    "discrete_kalman_observer",
    "discrete_observer_from_poles",
    "kalman_observer_gain",
    "observer_gain",
    "observer_to_dict",
    "observer_update",
    "zoh_observer",
]

#: Placed eigenvalues must agree with the requested ones to this relative accuracy.
POLE_RTOL = 1e-6


@dataclass(frozen=True, eq=False)
class DiscreteObserver:
    """A discrete disturbance observer, plain data.

    The update (see :func:`observer_update`) is

    .. math::

        \\hat\\xi_{k+1} = \\Phi \\hat\\xi_k + L (F_k - H \\hat\\xi_k)
                       = \\Phi_e \\hat\\xi_k + L F_k,\\qquad \\Phi_e = \\Phi - L H,

    and for the predictor forms the estimation error obeys ``e_{k+1} = Phi_e e_k``.

    Attributes
    ----------
    kind : str
        ``"poles"``, ``"kalman"`` or ``"zoh"``.
    h : float
        Communication step the observer was designed for.
    Phi : numpy.ndarray
        One-step exosystem model (nxi, nxi): ``expm(G h)`` for ``"poles"`` and ``"kalman"``;
        for ``"zoh"`` the model the held-input discretisation implies, ``A_d + B_d H``, which
        differs from ``expm(G h)`` (the source of its bias).
    L : numpy.ndarray
        Output-injection gain (nxi, p).
    H : numpy.ndarray
        Exosystem output matrix (p, nxi).
    Phi_e : numpy.ndarray
        Error and update matrix ``Phi - L H`` (nxi, nxi).
    eigenvalues : numpy.ndarray
        eig(Phi_e), all inside the unit circle.
    """

    kind: str
    h: float
    Phi: np.ndarray
    L: np.ndarray
    H: np.ndarray
    Phi_e: np.ndarray
    eigenvalues: np.ndarray

    def __post_init__(self) -> None:
        # Frozen does not protect array contents; an observer shared across runs must not change.
        for name in ("Phi", "L", "H", "Phi_e", "eigenvalues"):
            array = np.array(getattr(self, name))
            array.setflags(write=False)
            object.__setattr__(self, name, array)


def observer_update(observer: DiscreteObserver, xi_hat: np.ndarray, F: np.ndarray) -> np.ndarray:
    """One observer step, ``xi_hat[k+1] = Phi_e xi_hat[k] + L F[k]``."""
    return observer.Phi_e @ xi_hat + observer.L @ F


def observer_to_dict(observer: DiscreteObserver) -> dict[str, Any]:
    """JSON-ready plain data; eigenvalues as ``[re, im]`` pairs.

    The observer of a large sea (a block-diagonal Phi of more than 32 states) is written as
    ``Phi_blocks`` (its 2x2 diagonal blocks) without ``Phi_e = Phi - L H``, which follows from
    Phi, L and H: the dense pair would be two million numbers at 512 components.
    """
    blocks = structured_blocks(observer.Phi)
    phi: dict[str, Any] = {"Phi": observer.Phi.tolist()} if blocks is None else {"Phi_blocks": blocks.tolist()}
    return {
        "kind": observer.kind,
        "h": float(observer.h),
        **phi,
        "L": observer.L.tolist(),
        "H": observer.H.tolist(),
        **({"Phi_e": observer.Phi_e.tolist()} if blocks is None else {}),
        "eigenvalues": [[float(z.real), float(z.imag)] for z in observer.eigenvalues],
    }


# --- operand checks -------------------------------------------------------------------------


def _exosystem(G: Any, H: Any) -> tuple[np.ndarray, np.ndarray]:
    G = as_matrix(G, "G")
    q = G.shape[0]
    G = as_matrix(G, "G", shape=(q, q))
    H = as_matrix(H, "H", shape=(None, q))
    if H.shape[0] == 0:
        raise SynthesisError("Incompatible dimensions of H matrix; expected at least one row")
    check_observable(G, H, names=("G", "H"), reason=" for the disturbance observer")
    return G, H


def _covariance(value: Any, name: str, size: int, *, definite: bool) -> np.ndarray:
    # A scalar means that multiple of the identity: the common "same noise on every channel".
    if np.ndim(value) == 0 and value is not None:
        value = float(value) * np.eye(size)
    M = as_matrix(value, name, shape=(size, size))
    if definite:
        return check_positive_definite(M, name)
    return check_positive_semidefinite(M, name)


def _noise_covariances(process_noise: Any, measurement_noise: Any, G: np.ndarray, H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """W (q x q, positive semidefinite) and V (p x p, positive definite) of a Kalman design."""
    W = _covariance(process_noise, "process_noise", G.shape[0], definite=False)
    V = _covariance(measurement_noise, "measurement_noise", H.shape[0], definite=True)
    return W, V


def _continuous_poles(poles: Any, q: int) -> np.ndarray:
    poles = as_vector(poles, "poles", length=q, complex_allowed=True)
    unstable = poles[poles.real >= 0.0]
    if unstable.size:
        raise SynthesisError(f"observer poles must be stable; expected Re < 0 but found {', '.join(format_complex(p) for p in unstable)}")
    _check_conjugate_pairs(poles)
    return poles


def _check_conjugate_pairs(poles: np.ndarray) -> None:
    # A real gain can only give a spectrum that is closed under conjugation.
    for p in poles[poles.imag != 0.0]:
        count = np.sum(np.isclose(poles, p, rtol=1e-12, atol=0.0))
        partners = np.sum(np.isclose(poles, np.conj(p), rtol=1e-12, atol=0.0))
        if count != partners:
            raise SynthesisError(
                f"observer poles must come in complex-conjugate pairs; found {format_complex(p)} without {format_complex(np.conj(p))}"
            )


def _check_multiplicity(poles: np.ndarray, H: np.ndarray) -> None:
    # With r independent outputs, at most r Jordan blocks (hence at most r copies of a pole)
    # can be assigned; checked on the poles as the user wrote them.
    rank = _compress_output(H)[1].shape[0]
    for p in poles:
        multiplicity = int(np.sum(np.isclose(poles, p, rtol=1e-12, atol=0.0)))
        if multiplicity > rank:
            raise SynthesisError(
                f"observer pole {format_complex(p)} is repeated {multiplicity} times but H has "
                f"rank {rank}; expected each pole at most rank(H) times"
            )


def _compress_output(H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``H = U_r H_r`` with U_r orthonormal (p, r) and H_r (r, q) of full row rank."""
    U, s, Vt = np.linalg.svd(H, full_matrices=False)
    r = int(np.sum(s > max(H.shape) * np.finfo(float).eps * s[0]))
    return U[:, :r], s[:r, None] * Vt[:r]


def _match_spectra(achieved: np.ndarray, requested: np.ndarray) -> float:
    """Largest relative distance between the two spectra after an optimal pairing."""
    from scipy.optimize import linear_sum_assignment  # a quarter of a second to import: only here

    distance = np.abs(achieved[:, None] - requested[None, :])
    rows, cols = linear_sum_assignment(distance)
    scale = np.maximum(np.abs(requested[cols]), 1.0)
    return float(np.max(distance[rows, cols] / scale))


def _place_dual(F: np.ndarray, H: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Gain L (q, p) with eig(F - L H) = targets, by pole placement on the dual (F^T, H^T).

    Remembered on disk by its exact inputs (:func:`cosim.cache.remembered_array`): scipy.signal
    takes longer to import than the paper's whole run, and a gain found again is the same bits.
    Only a gain that passed the accuracy check below is remembered.
    """
    return remembered_array("place-dual", [F, H, np.asarray(targets, dtype=complex)], lambda: _computed_place_dual(F, H, targets))


def _computed_place_dual(F: np.ndarray, H: np.ndarray, targets: np.ndarray) -> np.ndarray:
    from scipy.signal import place_poles

    U_r, H_r = _compress_output(H)
    try:
        result = place_poles(F.T, H_r.T, targets)
    except ValueError as exc:
        raise SynthesisError(f"observer pole placement failed: {exc}") from exc
    L = result.gain_matrix.T @ U_r.T
    achieved = np.linalg.eigvals(F - L @ H)
    mismatch = _match_spectra(achieved, targets)
    if mismatch > POLE_RTOL:
        raise SynthesisError(
            f"observer pole placement is inaccurate (relative error {mismatch:.1e}, allowed "
            f"{POLE_RTOL:.0e}): requested {_format(targets)} but achieved {_format(achieved)}; "
            "the problem is ill-conditioned, use a Kalman gain instead"
        )
    return L


def _format(values: np.ndarray) -> str:
    return "[" + ", ".join(format_complex(v) for v in values) + "]"


# --- continuous gains -----------------------------------------------------------------------


def observer_gain(G: Any, H: Any, poles: Any) -> np.ndarray:
    """Continuous observer gain by pole placement.

    Finds ``K_o`` (nxi, p) with

    .. math::

        \\operatorname{eig}(G - K_o H) = \\{p_1, \\dots, p_{n_\\xi}\\}

    for the observer ``xi_hat' = G xi_hat + K_o (F - H xi_hat)``, by placing the poles of the
    dual pair (G^T, H_r^T) (``scipy.signal.place_poles``) on the compressed output ``H_r``
    (see the module notes).

    Parameters
    ----------
    G, H
        Exosystem (nxi, nxi) and output (p, nxi); (G, H) must be observable.
    poles
        nxi stable poles (Re < 0), complex ones in conjugate pairs, none repeated more than
        rank(H) times.

    Raises
    ------
    SynthesisError
        Bad shapes or entries, (G, H) unobservable (naming the eigenvalue), wrong number of
        poles, unstable or unpaired poles, or a placement that misses the poles.
    """
    G, H = _exosystem(G, H)
    poles = _continuous_poles(poles, G.shape[0])
    _check_multiplicity(poles, H)
    return _place_dual(G, H, poles)


def _check_noise_excites_marginal_modes(F: np.ndarray, W: np.ndarray, *, discrete: bool) -> None:
    # The Riccati equation has a stabilising solution only if process noise reaches every
    # mode on the stability boundary (imaginary axis / unit circle): a noiseless marginal mode
    # would be "known exactly" and never corrected.
    blocks = structured_blocks(F)
    if blocks is None:
        _, unexcited = controllable_subspace(F, square_root_factor(W).T)
    else:
        # The uncontrollable modes of (F, W^(1/2)) are the unobservable ones of the transposed pair,
        # tested block by block; the staircase's default tolerance, with ||W^(1/2)||.
        n = F.shape[0]
        tol = n * n * np.finfo(float).eps * max(float(np.abs(blocks).sum(axis=1).max()), float(np.sqrt(np.abs(W).sum(axis=0).max())), 1.0)
        unexcited = unobservable_modes(np.swapaxes(blocks, 1, 2), gram=W, tol=tol)
    if discrete:
        on_boundary = unexcited[np.abs(np.abs(unexcited) - 1.0) <= 1e-8]
        where = "on the unit circle"
    else:
        on_boundary = unexcited[np.abs(unexcited.real) <= 1e-8 * max(float(np.linalg.norm(F, 2)), 1.0)]
        where = "on the imaginary axis"
    if on_boundary.size:
        raise SynthesisError(
            f"process_noise does not excite the exosystem eigenvalue(s) {_format(on_boundary)} "
            f"{where}; the steady-state Kalman gain does not exist. Expected process noise on "
            "every marginally stable mode"
        )


def kalman_observer_gain(G: Any, H: Any, *, process_noise: Any, measurement_noise: Any) -> np.ndarray:
    """Continuous steady-state Kalman gain of the exosystem, by the dual Riccati equation.

    For ``xi' = G xi + v``, ``F = H xi + n`` with intensities ``E[v v^T] = W delta``,
    ``E[n n^T] = V delta``, solves

    .. math::

        G \\Sigma + \\Sigma G^T - \\Sigma H^T V^{-1} H \\Sigma + W = 0,\\qquad
        K_o = \\Sigma H^T V^{-1},

    so that ``G - K_o H`` is stable.

    Parameters
    ----------
    G, H
        Exosystem (nxi, nxi) and output (p, nxi); (G, H) must be observable.
    process_noise
        W (nxi, nxi), symmetric positive semidefinite; a scalar means that times identity.
    measurement_noise
        V (p, p), symmetric positive definite; a scalar means that times identity.

    Raises
    ------
    SynthesisError
        Bad operands, (G, H) unobservable, a marginally stable exosystem mode not excited by W,
        or a Riccati residual above the tolerance.
    """
    G, H = _exosystem(G, H)
    W, V = _noise_covariances(process_noise, measurement_noise, G, H)
    _check_noise_excites_marginal_modes(G, W, discrete=False)
    # No output compression here: with V positive definite the full H is well posed (H^T V^-1 H
    # is merely singular), and compressing would discard information when V correlates the
    # range of H with its complement.
    try:
        Sigma = linalg.solve_continuous_are(G.T, H.T, W, V)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise SynthesisError(f"Kalman Riccati equation failed: {exc}") from exc
    Sigma = 0.5 * (Sigma + Sigma.T)
    K_o = np.linalg.solve(V, H @ Sigma).T
    gain_term = K_o @ V @ K_o.T
    residual = relative_residual(G @ Sigma + Sigma @ G.T - gain_term + W, G @ Sigma, Sigma @ G.T, gain_term, W)
    _check_residual("Kalman Riccati equation G S + S G^T - S H^T V^-1 H S + W = 0", residual)
    _check_stable(np.linalg.eigvals(G - K_o @ H), discrete=False)
    return K_o


def _check_residual(equation: str, residual: float) -> None:
    if not residual <= RESIDUAL_TOL:
        raise SynthesisError(f"{equation}: relative residual {residual:.3e} exceeds {RESIDUAL_TOL:.0e}")


def _check_stable(eigenvalues: np.ndarray, *, discrete: bool) -> None:
    if discrete:
        bad = eigenvalues[np.abs(eigenvalues) >= 1.0]
        expected = "|z| < 1"
    else:
        bad = eigenvalues[eigenvalues.real >= 0.0]
        expected = "Re < 0"
    if bad.size:
        raise SynthesisError(f"observer error dynamics are not stable; expected every eigenvalue in {expected} but found {_format(bad)}")


# --- discrete observers ---------------------------------------------------------------------


def _sampled_exosystem(G: np.ndarray, H: np.ndarray, h: float) -> np.ndarray:
    blocks = structured_blocks(G)
    with np.errstate(all="ignore"):  # an overflow is reported below, by the matrix it spoiled
        # A large sea block by block: e^{G h} = blockdiag(e^{G_k h}), exactly the same matrix.
        Phi = linalg.expm(G * h) if blocks is None else assemble(block_exponentials(blocks, h))
    if not np.all(np.isfinite(Phi)):
        growth = float(np.max(np.linalg.eigvals(G).real))
        raise SynthesisError(
            f"expm(G h) is not finite at the communication step h = {h:g}: the largest real part of eig(G) is "
            f"{growth:.6g}, so the exosystem grows by about e^({growth * h:.3g}) over one step; expected a finite "
            "one-step model: choose a smaller h (or a G whose modes do not grow)"
        )
    # Sampling can destroy observability: a sinusoid of frequency omega sampled with
    # omega h = k pi looks like a constant sign flip and its phase is lost.
    check_observable(
        Phi,
        H,
        names=("expm(G h)", "H"),
        reason=f" at the communication step h = {h:g} (pathological sampling: choose another h)",
    )
    return Phi


def discrete_observer_from_poles(G: Any, H: Any, poles: Any, *, h: float) -> DiscreteObserver:
    """Predictor observer on the exact sampled exosystem, from continuous poles (default).

    .. math::

        \\hat\\xi_{k+1} = \\Phi \\hat\\xi_k + L (F_k - H \\hat\\xi_k),\\qquad
        \\Phi = e^{G h},\\qquad \\operatorname{eig}(\\Phi - L H) = \\{e^{p_i h}\\}.

    Because the exosystem is autonomous, ``xi_{k+1} = Phi xi_k`` is exact and the estimation
    error obeys ``e_{k+1} = (Phi - L H) e_k`` exactly: it decays like ``exp(p_i t_k)``, the
    continuous design's rate, with no bias from holding F over the step. This is the default
    observer of the workbench.

    Parameters
    ----------
    G, H
        Exosystem (nxi, nxi) and output (p, nxi); (G, H) and (expm(G h), H) observable.
    poles
        nxi continuous poles, as for :func:`observer_gain`.
    h
        Communication step, > 0.

    Raises
    ------
    SynthesisError
        As :func:`observer_gain`, plus a bad h or a sampling that loses observability.
    """
    G, H = _exosystem(G, H)
    h = as_scalar(h, "h")
    poles = _continuous_poles(poles, G.shape[0])
    _check_multiplicity(poles, H)
    Phi = _sampled_exosystem(G, H, h)
    L = _place_dual(Phi, H, np.exp(poles * h))
    return _predictor("poles", h, Phi, L, H)


def _predictor(kind: str, h: float, Phi: np.ndarray, L: np.ndarray, H: np.ndarray) -> DiscreteObserver:
    Phi_e = Phi - L @ H
    blocks = structured_blocks(Phi)
    # A large sea's error dynamics are block diagonal less a rank-r term: their eigenvalues by the
    # roots of its characteristic polynomial, the dense eigenvalue solver where that fails.
    eigenvalues = update_eigenvalues(blocks, L, H) if blocks is not None else None
    if eigenvalues is None:
        eigenvalues = np.linalg.eigvals(Phi_e)
    _check_stable(eigenvalues, discrete=True)
    return DiscreteObserver(kind=kind, h=h, Phi=Phi, L=L, H=H.copy(), Phi_e=Phi_e, eigenvalues=eigenvalues)


def discrete_kalman_observer(G: Any, H: Any, *, h: float, process_noise: Any, measurement_noise: Any) -> DiscreteObserver:
    """Predictor observer with the steady-state Kalman gain of the sampled exosystem.

    For ``xi_{k+1} = Phi xi_k + v_k``, ``F_k = H xi_k + n_k`` with per-step covariances
    ``E[v v^T] = W`` and ``E[n n^T] = V``, solves the discrete Riccati equation for the
    a-priori error covariance

    .. math::

        \\Sigma = \\Phi \\Sigma \\Phi^T
                 - \\Phi \\Sigma H^T (H \\Sigma H^T + V)^{-1} H \\Sigma \\Phi^T + W,
        \\qquad L = \\Phi \\Sigma H^T (H \\Sigma H^T + V)^{-1},

    (``scipy.linalg.solve_discrete_are`` on the dual) and returns the predictor
    ``xi_hat_{k+1} = Phi xi_hat_k + L (F_k - H xi_hat_k)`` with ``Phi = expm(G h)``.

    Parameters
    ----------
    G, H, h
        As in :func:`discrete_observer_from_poles`.
    process_noise
        W (nxi, nxi) per-step covariance, symmetric positive semidefinite (scalar: times I).
        It must excite every exosystem mode on the unit circle.
    measurement_noise
        V (p, p), symmetric positive definite (scalar: times I).

    Raises
    ------
    SynthesisError
        Bad operands, lost observability, unexcited marginal modes, or a residual above the
        tolerance.
    """
    # The same steps as kalman_observer_gain, on the sampled exosystem: the discrete Riccati
    # equation replaces the continuous one, and the gain formula differs.
    G, H = _exosystem(G, H)
    h = as_scalar(h, "h")
    W, V = _noise_covariances(process_noise, measurement_noise, G, H)
    Phi = _sampled_exosystem(G, H, h)
    _check_noise_excites_marginal_modes(Phi, W, discrete=True)
    blocks = structured_blocks(Phi)
    # A large sea's Riccati equation by Newton's method on its block structure
    # (cosim.control.block_riccati); the dense solver where that does not apply.
    Sigma = solve_filter_riccati(blocks, H, W, V) if blocks is not None else None
    if Sigma is None:
        try:
            Sigma = linalg.solve_discrete_are(Phi.T, H.T, W, V)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise SynthesisError(f"discrete Kalman Riccati equation failed: {exc}") from exc
    Sigma = 0.5 * (Sigma + Sigma.T)
    innovation = H @ Sigma @ H.T + V
    if blocks is None:
        L = np.linalg.solve(innovation, H @ Sigma @ Phi.T).T
        propagated = Phi @ Sigma @ Phi.T
    else:
        L = np.linalg.solve(innovation, multiply(blocks, (H @ Sigma).T).T).T  # H Sigma Phi^T
        propagated = sandwich(blocks, Sigma)
    correction = L @ innovation @ L.T
    residual = relative_residual(propagated - correction + W - Sigma, propagated, correction, W, Sigma)
    _check_residual("discrete Kalman Riccati equation", residual)
    return _predictor("kalman", h, Phi, L, H)


def zoh_observer(G: Any, H: Any, K_o: Any, *, h: float) -> DiscreteObserver:
    """Exact zero-order-hold discretisation of a continuous observer.

    The continuous observer ``xi_hat' = (G - K_o H) xi_hat + K_o F`` with F held constant over
    each step gives

    .. math::

        \\hat\\xi_{k+1} = A_d \\hat\\xi_k + B_d F_k,\\qquad
        \\exp\\left(\\begin{bmatrix} G - K_o H & K_o \\\\ 0 & 0 \\end{bmatrix} h\\right)
        = \\begin{bmatrix} A_d & B_d \\\\ 0 & I \\end{bmatrix}.

    Stored in the common form with ``Phi_e = A_d``, ``L = B_d``, ``Phi = A_d + B_d H``.
    A wave force is not constant over the step, and ``Phi`` is not ``expm(G h)``, so under a
    persistent wave this observer keeps an error of order h; prefer
    :func:`discrete_observer_from_poles`.

    Parameters
    ----------
    G, H
        Exosystem (nxi, nxi) and output (p, nxi).
    K_o
        Continuous gain (nxi, p) with G - K_o H stable.
    h
        Communication step, > 0.

    Raises
    ------
    SynthesisError
        Bad shapes or entries, bad h, or G - K_o H not stable.
    """
    G, H = _exosystem(G, H)
    h = as_scalar(h, "h")
    q, p = G.shape[0], H.shape[0]
    K_o = as_matrix(K_o, "K_o", shape=(q, p), kind="gain")
    A_o = G - K_o @ H
    _check_stable(np.linalg.eigvals(A_o), discrete=False)
    augmented = np.zeros((q + p, q + p))
    augmented[:q, :q] = A_o
    augmented[:q, q:] = K_o
    transition = linalg.expm(augmented * h)
    A_d = transition[:q, :q]
    B_d = transition[:q, q:]
    return DiscreteObserver(
        kind="zoh",
        h=h,
        Phi=A_d + B_d @ H,
        L=B_d,
        H=H.copy(),
        Phi_e=A_d,
        eigenvalues=np.linalg.eigvals(A_d),
    )
