"""A plant's step responses against its linear model: the free response, the states, and how each input acts.

The state derivative of a plant FMU is estimated from probe steps of a few microseconds
(:mod:`cosim.plant.linearize`). An input that acts through dynamics of its own (a fin servo's
lag, a rate limit, a transport delay) barely moves the state over such a step, and the column of
B found there is wrong by orders of magnitude. So the responses are also measured over a horizon
of about a second, sampled at ``t_k = k h``, and checked against the linear model:

* the **free response** from the trim point against the affine model ``x' = f(x*, u*) + A (x - x*)``:
  :func:`linear_range` is how long the plant stays where its linearisation holds (all the
  horizon at an equilibrium; a nonlinear plant away from one drifts out of it);
* the **state responses** ``(y(t; x* + a e_j) - y(t; x* - a e_j)) / (2 a)`` against ``e^{A t} e_j``;
* each **input's response** against the models of its path, :func:`classify_input`.

The input's central-difference response per unit input,

.. math::

    r(t_k) = \\frac{y(t_k; u^* + a) - y(t_k; u^* - a)}{2 a},

to a step of amplitude ``a`` applied from the trim state at t = 0 is measured for one or more
amplitudes. Each model of the input path predicts ``r(t) = Lambda(t; theta) b``, linear in the
input column ``b`` for a given value of its one parameter ``theta``:

* direct, ``x' = A x + b u``: ``Lambda = Gamma(t) = int_0^t e^{A s} ds``;
* first-order lag T, ``x' = A x + b d``, ``d' = (u - d) / T``:
  ``Lambda = Gamma(t) - Y_T(t)``, ``Y_T(t) = int_0^t e^{A (t - s)} e^{-s / T} ds``;
* pure delay L, ``x' = A x + b u(t - L)``: ``Lambda = Gamma(t - L)``, zero before L;
* rate limit R, the applied input ramping at R to the command: with the ramp time
  ``t_r = a / R`` of amplitude a, ``Lambda = Gamma_2(t) / t_r`` while ramping and
  ``Gamma(t) - e^{A (t - t_r)} Psi(t_r) / t_r`` after, where
  ``Gamma_2(t) = int_0^t e^{A s} (t - s) ds`` and ``Psi(t) = t Gamma(t) - Gamma_2(t)``.
  It is the only model whose response depends on the amplitude.

``e^{A t}``, ``Gamma`` and ``Gamma_2`` are the first block row of
``expm([[A, I, 0], [0, 0, I], [0, 0, 0]] t)``, on the grid by powers of one exponential and
between grid points by ``Gamma(a + b) = Gamma(a) + e^{A a} Gamma(b)``; ``Y_T`` by its
recursion over a step with Gauss-Legendre quadrature inside it. For a given ``theta``, ``b``
solves the weighted least-squares problem over every sample, each state weighted by the
inverse of its peak response so that all four count alike; ``theta`` minimises the residual,
first on a grid, then by :func:`scipy.optimize.minimize_scalar` between the grid neighbours of
the best point.

A model *predicts* a response when no state deviates from it by more than ``tolerance`` of the
state's peak response anywhere on the horizon.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from scipy.linalg import expm
from scipy.optimize import minimize_scalar

from cosim.plant.differences import DEFAULT_TOLERANCE

__all__ = [
    "DEFAULT_TOLERANCE",
    "Fit",
    "InputModel",
    "classify_input",
    "grid_integrals",
    "linear_range",
    "predicted_range",
    "prediction_error",
    "state_errors",
    "unchecked_input",
]

#: A response below this (state units per unit input, anywhere on the horizon) is no response.
_NO_RESPONSE = 1e-9

Kind = Literal["none", "lag", "delay", "rate limit", "unexplained"]

#: The parameter of each model of the input path, and its unit in messages.
PARAMETERS = {"lag": ("time_constant", "s"), "delay": ("delay", "s"), "rate limit": ("rate", "per s")}


@dataclass(frozen=True)
class Fit:
    """One model of the input path fitted to the responses.

    Attributes
    ----------
    kind
        ``"direct"``, ``"lag"``, ``"delay"`` or ``"rate limit"``.
    parameter
        T [s], L [s] or R [input unit per s]; None for ``direct``.
    B
        The input column fitted with it.
    error
        Largest deviation from the measured response, as a fraction of each state's peak.
    residual
        Relative weighted RMS of the deviation.
    """

    kind: str
    parameter: float | None
    B: np.ndarray
    error: float
    residual: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "parameter": self.parameter,
            "B": [float(v) for v in self.B],
            "error": self.error,
            "residual": self.residual,
        }


@dataclass(frozen=True)
class InputModel:
    """How one input acts on the states, and whether ``x' = A x + B u`` says so.

    Attributes
    ----------
    input
        The input's contract name.
    kind
        ``"none"`` (no input dynamics the horizon can see), ``"lag"``, ``"delay"``,
        ``"rate limit"`` (identified: its fit predicts the response), or ``"unexplained"``.
    B
        The input column: the probe steps' where it predicts the response, else the one the
        identified dynamics multiply (or the best fit of the direct model).
    parameter
        The time constant, delay [s] or rate of ``kind``; None for ``none`` and ``unexplained``.
    predicts
        Whether ``x' = A x + B u`` (no input dynamics, this B) predicts the measured response
        within the tolerance.
    probe_B, probe_B_2tau
        The column from the probe steps tau and 2 tau: equal when the input acts directly.
    probe_error
        The largest deviation of the response from that of ``(A, probe_B)``.
    fits
        Every model fitted (empty when the probe steps' B predicted the response at once).
    amplitude_error, amplitude
        Where the response to the largest steps (``amplitude``) strays from the model found at
        the smallest and no rate limit explains it, by how much: the plant is nonlinear at that
        amplitude (0 and None otherwise).
    """

    input: str
    kind: Kind
    B: np.ndarray
    parameter: float | None
    predicts: bool
    probe_B: np.ndarray
    probe_B_2tau: np.ndarray
    probe_error: float
    fits: tuple[Fit, ...] = field(default=())
    amplitude_error: float = 0.0
    amplitude: float | None = None

    @property
    def probe_consistent(self) -> bool:
        """B from tau and from 2 tau agree (their difference is O(tau^2 |A|^2) for a direct input)."""
        return _consistent(self.probe_B, self.probe_B_2tau)

    def fit(self, kind: str) -> Fit | None:
        return next((f for f in self.fits if f.kind == kind), None)

    def describe(self) -> str:
        """One line: what the input path is, in words and numbers."""
        if self.kind == "none":
            return f"{self.input} acts directly (no input dynamics within the horizon)"
        if self.kind == "unexplained":
            best = min(self.fits, key=lambda f: f.error) if self.fits else None
            tail = f"; the closest model, {_model_text(best)}, deviates by {best.error:.1%}" if best is not None else ""
            return f"{self.input}: the response is explained by no model of the input path (direct, lag, delay, rate limit){tail}"
        fit = self.fit(self.kind)
        assert fit is not None
        return f"{self.input} acts through {_model_text(fit)} (fitted within {_fraction(fit.error)} of the peak response)"

    def to_dict(self) -> dict[str, Any]:
        data: dict[str, Any] = {
            "kind": self.kind,
            "B": [float(v) for v in self.B],
            "predicts": self.predicts,
            "probe": {
                "B_tau": [float(v) for v in self.probe_B],
                "B_2tau": [float(v) for v in self.probe_B_2tau],
                "consistent": self.probe_consistent,
                "error": self.probe_error,
            },
            "fits": [f.to_dict() for f in self.fits],
            "amplitude_error": self.amplitude_error,
            "amplitude": self.amplitude,
        }
        if self.kind in PARAMETERS:
            data[PARAMETERS[self.kind][0]] = self.parameter
        return data


def _fraction(value: float) -> str:
    """A deviation as a percentage, small ones in powers of ten (``3.2%``, ``2e-08``)."""
    return f"{value:.1%}" if value >= 1e-3 else f"{value:.0e}"


def _model_text(fit: Fit) -> str:
    if fit.kind == "direct":
        return "x' = A x + B u"
    if fit.kind == "lag":
        return f"a first-order lag of {fit.parameter:.4g} s"
    if fit.kind == "delay":
        return f"a delay of {fit.parameter:.4g} s"
    return f"a rate limit of {fit.parameter:.4g} per s"


def _consistent(b1: np.ndarray, b2: np.ndarray) -> bool:
    scale = float(np.abs(b1).max(initial=0.0))
    return float(np.abs(b2 - b1).max(initial=0.0)) <= 1e-3 * scale + _NO_RESPONSE


# ---------------------------------------------------------------------------- integrals of e^{At}


@dataclass(frozen=True)
class GridIntegrals:
    """``e^{A t_k}``, ``Gamma(t_k)`` and ``Gamma_2(t_k)`` on the grid ``t_k = k h``, k = 0..K."""

    A: np.ndarray
    h: float
    E: np.ndarray  # (K+1, n, n)
    Gamma: np.ndarray
    Gamma2: np.ndarray
    node_exponentials: np.ndarray | None = field(default=None, compare=False)  # e^{A h s_i} at the quadrature nodes

    @property
    def times(self) -> np.ndarray:
        return self.h * np.arange(self.E.shape[0])

    def head(self, samples: int) -> GridIntegrals:
        """The first ``samples`` grid points."""
        if samples >= len(self.E):
            return self
        return GridIntegrals(self.A, self.h, self.E[:samples], self.Gamma[:samples], self.Gamma2[:samples], self.node_exponentials)


def _short(A: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``e^{A t}``, ``Gamma(t)``, ``Gamma_2(t)`` for t within one grid step: the Taylor series
    ``sum (A t)^k / k!``, ``t sum (A t)^k / (k+1)!``, ``t^2 sum (A t)^k / (k+2)!`` while
    ``|A t| <= 1/2`` (20 terms reach the rounding error), else the first block row of
    ``expm([[A, I, 0], [0, 0, I], [0, 0, 0]] t)``."""
    n = A.shape[0]
    if float(np.abs(A).sum(axis=1).max(initial=0.0)) * t > 0.5:
        M = np.zeros((3 * n, 3 * n))
        M[:n, :n] = A
        M[:n, n : 2 * n] = np.eye(n)
        M[n : 2 * n, 2 * n :] = np.eye(n)
        E = expm(M * t)
        return E[:n, :n], E[:n, n : 2 * n], E[:n, 2 * n :]
    term = np.eye(n)
    E, G, G2 = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    for k in range(20):
        E += term / math.factorial(k)
        G += term / math.factorial(k + 1)
        G2 += term / math.factorial(k + 2)
        term = term @ (A * t)
    return E, t * G, t * t * G2


def grid_integrals(A: np.ndarray, *, h: float, steps: int) -> GridIntegrals:
    """The integrals of ``e^{A t}`` the models need, at ``t_k = k h`` (powers of one exponential)."""
    n = A.shape[0]
    M = np.zeros((3 * n, 3 * n))
    M[:n, :n] = A
    M[:n, n : 2 * n] = np.eye(n)
    M[n : 2 * n, 2 * n :] = np.eye(n)
    step = expm(M * h)
    Z = np.eye(3 * n)
    E, G, G2 = np.zeros((steps + 1, n, n)), np.zeros((steps + 1, n, n)), np.zeros((steps + 1, n, n))
    for k in range(steps + 1):
        E[k], G[k], G2[k] = Z[:n, :n], Z[:n, n : 2 * n], Z[:n, 2 * n :]
        Z = step @ Z
    return GridIntegrals(np.array(A, dtype=float), float(h), E, G, G2)


#: Gauss-Legendre nodes and weights on [0, 1] for the lag's integral over one step: exact for
#: polynomials of degree 63, so for e^{-(h - s)/T} down to T = h / 20 to the rounding error.
_NODES, _WEIGHTS = (np.polynomial.legendre.leggauss(32)[0] + 1.0) / 2.0, np.polynomial.legendre.leggauss(32)[1] / 2.0


def _lag(g: GridIntegrals, T: float) -> np.ndarray:
    """``Gamma(t_k) - Y_T(t_k)``, ``Y_T(t) = int_0^t e^{A (t - s)} e^{-s/T} ds``, from
    ``Y_T(t + h) = e^{A h} Y_T(t) + e^{-t/T} Y_T(h)`` and ``Y_T(h)`` by Gauss-Legendre quadrature."""
    if g.node_exponentials is None:
        object.__setattr__(g, "node_exponentials", np.array([_short(g.A, s * g.h)[0] for s in _NODES]))
    assert g.node_exponentials is not None
    # Y_T(h) = int_0^h e^{A s} e^{-(h - s)/T} ds with s = h * node.
    Y_h = g.h * np.einsum("i,ijk->jk", _WEIGHTS * np.exp(-(1.0 - _NODES) * g.h / T), g.node_exponentials)
    Y = np.zeros_like(g.Gamma)
    for k in range(len(Y) - 1):
        Y[k + 1] = g.E[1] @ Y[k] + math.exp(-k * g.h / T) * Y_h
    return g.Gamma - Y


def _offset(g: GridIntegrals, s: float) -> tuple[int, np.ndarray, np.ndarray]:
    """For ``t_k - s``: the index offset m and ``e^{A rest}``, ``Gamma(rest)`` with
    ``t_k - s = (k - m) h + rest``, ``0 < rest <= h``."""
    m = math.floor(s / g.h) + 1
    rest = m * g.h - s
    E, G, _ = _short(g.A, rest)
    return m, E, G


def _delay(g: GridIntegrals, L: float) -> np.ndarray:
    """``Gamma(t_k - L)``, zero before L, from the grid: ``Gamma(j h + rest) = Gamma_j + e^{A j h} Gamma(rest)``."""
    out = np.zeros_like(g.Gamma)
    m, _, G_rest = _offset(g, L)
    if m < len(out):
        out[m:] = g.Gamma[: len(out) - m] + g.E[: len(out) - m] @ G_rest
    if L <= 0.0:
        out[0] = 0.0
    return out


def _ramp(g: GridIntegrals, ramp_time: float) -> np.ndarray:
    """The response per unit command to a command reached at a constant rate after ``ramp_time``:
    ``Gamma_2(t) / t_r`` while ramping, ``Gamma(t) - e^{A (t - t_r)} Psi(t_r) / t_r`` after."""
    j = math.floor(ramp_time / g.h)
    _, G_f, G2_f = _short(g.A, ramp_time - j * g.h)
    if j >= len(g.E):  # a ramp longer than the horizon
        return g.Gamma2 / ramp_time
    # Gamma(a + b) = Gamma(a) + e^{A a} Gamma(b), Gamma_2(a + b) = Gamma_2(a) + b Gamma(a) + e^{A a} Gamma_2(b).
    G_r = g.Gamma[j] + g.E[j] @ G_f
    G2_r = g.Gamma2[j] + (ramp_time - j * g.h) * g.Gamma[j] + g.E[j] @ G2_f
    psi = ramp_time * G_r - G2_r
    out = g.Gamma2 / ramp_time
    m, E_rest, _ = _offset(g, ramp_time)
    if m < len(out):
        out[m:] = g.Gamma[m:] - (g.E[: len(out) - m] @ E_rest) @ psi / ramp_time
    return out


# ---------------------------------------------------------------------------- the free and state responses


def linear_range(free: np.ndarray, *, x: np.ndarray, f: np.ndarray, integrals: GridIntegrals, tolerance: float) -> int:
    """The last sample up to which the free response follows the affine model.

    The free response from the trim point is predicted by ``x(t_k) = x* + Gamma(t_k) f(x*, u*)``.
    A sample k counts while, in every state i and at every sample j <= k, the deviation is at
    most ``tolerance / 4`` of the state's drift so far, ``max_{l <= j} |x_i(t_l) - x*_i|``, or
    within the rounding error ``1e-9 (1 + |x*_i|)``. (The step responses are measured along the
    free trajectory, so where it leaves the linear model they do too; a quarter of the tolerance
    keeps their deviation within it, as measured on AuvNonlinear away from equilibrium.)

    Parameters
    ----------
    free
        (K + 1, n): the free response, row 0 the trim state.
    x, f
        The trim state and the state derivative there.
    integrals
        :func:`grid_integrals` of A on the same grid.

    Returns
    -------
    int
        K when the whole horizon follows the model; 0 when not even the first step does.
    """
    predicted = x + integrals.Gamma[: len(free)] @ f
    drift = np.maximum.accumulate(np.abs(free - x), axis=0)
    allowed = tolerance / 4.0 * drift + 1e-9 * (1.0 + np.abs(x))
    bad = np.flatnonzero((np.abs(free - predicted) > allowed).any(axis=1))
    return len(free) - 1 if bad.size == 0 else max(int(bad[0]) - 1, 0)


def predicted_range(responses: np.ndarray, integrals: GridIntegrals, *, limit: float) -> int:
    """The last sample up to which every state response stays within ``limit`` of
    ``e^{A t} e_j`` (:func:`state_errors` over the samples so far); 0 when not even the first."""
    for k in range(1, responses.shape[1]):
        if float(state_errors(responses[:, : k + 1], integrals).max(initial=0.0)) > limit:
            return k - 1
    return responses.shape[1] - 1


def state_errors(responses: np.ndarray, integrals: GridIntegrals) -> np.ndarray:
    """How far the responses to initial-state perturbations stray from ``e^{A t} e_j``.

    Parameters
    ----------
    responses
        (n, K + 1, n): row j the central-difference response to a perturbation of state j.

    Returns
    -------
    numpy.ndarray
        (n,): :func:`prediction_error` of each state's response.
    """
    n = responses.shape[0]
    steps = responses.shape[1]
    return np.array([prediction_error(responses[j], integrals.E[:steps, :, j]) for j in range(n)])


# ---------------------------------------------------------------------------- fitting


def _weights(responses: np.ndarray) -> np.ndarray:
    """Per state, the inverse of its peak response (0 for a state that does not respond)."""
    peak = np.abs(responses).max(axis=(0, 1))
    return np.where(peak > _NO_RESPONSE, 1.0 / np.where(peak > 0.0, peak, 1.0), 0.0)


def prediction_error(responses: np.ndarray, predicted: np.ndarray) -> float:
    """The largest deviation of ``predicted`` from ``responses`` (same shape, ``(..., n)``), as a
    fraction of each state's peak response; states that do not respond count against the peak
    of the others."""
    weights = _weights(responses.reshape(1, -1, responses.shape[-1]))
    deviation = np.abs(np.asarray(predicted) - responses).reshape(-1, responses.shape[-1])
    silent = weights == 0.0
    error = float((deviation[:, ~silent] * weights[~silent]).max(initial=0.0))
    if silent.any():
        scale = float(np.abs(responses).max(initial=0.0))
        error = max(error, float(deviation[:, silent].max(initial=0.0)) / scale if scale > _NO_RESPONSE else 0.0)
    return error


def _solve(responses: np.ndarray, Lambda: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, float, float]:
    """b minimising sum w_i^2 (r - Lambda b)_i^2 over every sample; (b, error, residual)."""
    n = responses.shape[-1]
    rows = (Lambda * weights[:, None]).reshape(-1, n)
    rhs = (responses * weights).reshape(-1)
    b = np.linalg.lstsq(rows, rhs, rcond=None)[0]
    predicted = Lambda @ b
    residual = float(np.linalg.norm(rows @ b - rhs)) / max(float(np.linalg.norm(rhs)), _NO_RESPONSE)
    return b, prediction_error(responses, predicted), residual


def _profile(
    kind: str,
    responses: np.ndarray,
    weights: np.ndarray,
    model: Callable[[float], np.ndarray],
    grid: np.ndarray,
    *,
    log: bool,
    to_parameter: Callable[[float], float],
) -> Fit:
    """The model's best fit over its parameter: the best grid point, refined between its neighbours."""

    def residual(value: float) -> float:
        return _solve(responses, model(value), weights)[2]

    values = [residual(v) for v in grid]
    best = int(np.argmin(values))
    low, high = grid[max(best - 1, 0)], grid[min(best + 1, len(grid) - 1)]
    choice = float(grid[best])
    if high > low:
        if log:
            found = minimize_scalar(
                lambda s: residual(math.exp(s)), bounds=(math.log(low), math.log(high)), method="bounded", options={"xatol": 1e-9}
            )
            candidate = math.exp(float(found.x))
        else:
            found = minimize_scalar(residual, bounds=(float(low), float(high)), method="bounded", options={"xatol": 1e-9 * float(high)})
            candidate = float(found.x)
        if found.fun < values[best]:
            choice = candidate
    b, error, res = _solve(responses, model(choice), weights)
    return Fit(kind, to_parameter(choice), b, error, res)


def classify_input(
    name: str,
    *,
    A: np.ndarray,
    h: float,
    responses: np.ndarray,
    amplitudes: Sequence[float],
    probe_B: np.ndarray,
    probe_B_2tau: np.ndarray,
    tolerance: float = DEFAULT_TOLERANCE,
    integrals: GridIntegrals | None = None,
) -> InputModel:
    """How the input ``name`` acts on the states, from its step responses.

    Parameters
    ----------
    A
        (n, n) state matrix (from the state perturbations, which do not pass through the input).
    h
        Sampling step of the responses [s].
    responses
        (len(amplitudes), K + 1, n): the central-difference response per unit input to steps of
        each amplitude, sampled at ``t_k = k h`` from the step (row 0 is zero).
    amplitudes
        The step amplitudes, in the input's unit.
    probe_B, probe_B_2tau
        The input column from probe steps tau and 2 tau.
    tolerance
        Largest deviation, as a fraction of each state's peak response, that counts as predicted.
    integrals
        :func:`grid_integrals` of A (computed here if not given).

    Returns
    -------
    InputModel
        First at the smallest amplitude, where the plant is most nearly linear: ``kind``
        ``none`` with the probe steps' B when ``(A, probe_B)`` predicts the response and B from
        tau and 2 tau agree; otherwise the fits of the direct, lag and delay models, and the
        best one that predicts the response (``unexplained`` if none does). ``predicts`` is
        whether the direct model (the probe steps' B, or the least-squares B when the probe
        steps' B disagree) predicts it. Then at every amplitude: where that model misses the
        larger steps, a rate limit fitted to all of them that predicts them is the input's path
        (``rate limit``, not predicted); otherwise the plant itself is nonlinear at that
        amplitude, which ``amplitude_error`` records.
    """
    responses = np.asarray(responses, dtype=float)
    steps = responses.shape[1] - 1
    g = integrals.head(steps + 1) if integrals is not None else grid_integrals(A, h=h, steps=steps)
    probe_B, probe_B_2tau = np.asarray(probe_B, dtype=float), np.asarray(probe_B_2tau, dtype=float)
    smallest = int(np.argmin(amplitudes))
    small = responses[smallest : smallest + 1]
    n = responses.shape[-1]
    Gamma = np.broadcast_to(g.Gamma, small.shape + (n,))
    probe_error = prediction_error(small, Gamma @ probe_B)
    common: dict[str, Any] = {"input": name, "probe_B": probe_B, "probe_B_2tau": probe_B_2tau, "probe_error": probe_error}
    silent = float(np.abs(responses).max(initial=0.0)) <= _NO_RESPONSE
    if silent:
        # No response over the horizon: fine if the probe steps saw none either.
        quiet = float(np.abs(probe_B).max(initial=0.0)) <= _NO_RESPONSE and float(np.abs(probe_B_2tau).max(initial=0.0)) <= _NO_RESPONSE
        return InputModel(kind="none" if quiet else "unexplained", B=probe_B, parameter=None, predicts=quiet, **common)
    horizon = h * steps
    fits: list[Fit] = []
    if _consistent(probe_B, probe_B_2tau) and probe_error <= tolerance:
        base = InputModel(kind="none", B=probe_B, parameter=None, predicts=True, **common)
    else:
        base = _path(small, g, tolerance, horizon, fits, common)
    if len(set(amplitudes)) == 1 or base.kind == "unexplained":
        return base
    # Every amplitude: the same response per unit input (linear), or one that depends on the
    # amplitude (a rate limit, or a nonlinear plant).
    amplitude_error = prediction_error(responses, np.broadcast_to(small, responses.shape))
    if amplitude_error <= tolerance:
        return base
    amplitude = float(max(amplitudes))

    def ramp(time_of_largest: float) -> np.ndarray:
        # The ramp of each amplitude takes a / R: the same rate R = amplitude / time_of_largest.
        return np.stack([_ramp(g, time_of_largest * a / amplitude) for a in amplitudes])

    rate = _profile(
        "rate limit",
        responses,
        _weights(responses),
        ramp,
        np.geomspace(h / 20.0, 2.0 * horizon, 49),
        log=True,
        to_parameter=lambda time_of_largest: amplitude / time_of_largest,
    )
    fits.append(rate)
    if rate.error <= tolerance:
        return InputModel(kind="rate limit", B=rate.B, parameter=rate.parameter, predicts=False, fits=tuple(fits), **common)
    return dataclasses.replace(base, fits=tuple(fits), amplitude_error=amplitude_error, amplitude=amplitude)


def _path(small: np.ndarray, g: GridIntegrals, tolerance: float, horizon: float, fits: list[Fit], common: dict[str, Any]) -> InputModel:
    """The direct, lag and delay models fitted to the smallest steps' response (appended to
    ``fits``): the input's path, and whether x' = A x + B u predicts the response."""
    n = small.shape[-1]
    h = g.h
    Gamma = np.broadcast_to(g.Gamma, small.shape + (n,))
    weights = _weights(small)
    direct_b, direct_error, direct_residual = _solve(small, Gamma, weights)
    fits.append(Fit("direct", None, direct_b, direct_error, direct_residual))

    def lag(T: float) -> np.ndarray:
        return np.broadcast_to(_lag(g, T), Gamma.shape)

    def delay(L: float) -> np.ndarray:
        return np.broadcast_to(_delay(g, L), Gamma.shape)

    fits.append(_profile("lag", small, weights, lag, np.geomspace(h / 20.0, 20.0 * horizon, 31), log=True, to_parameter=float))
    fits.append(_profile("delay", small, weights, delay, np.linspace(0.0, 0.8 * horizon, 81), log=False, to_parameter=float))
    dynamic = [f for f in fits if f.kind != "direct" and f.error <= tolerance]
    best = min(dynamic, key=lambda f: f.residual) if dynamic else None
    if direct_error <= tolerance:
        # The input's dynamics are faster than the horizon resolves: x' = A x + B u predicts the
        # response (though the probe steps' B does not) with the B the dynamics multiply, if that
        # does, else with the least-squares B.
        kind: Kind = "none" if best is None or best.residual >= direct_residual else best.kind  # type: ignore[assignment]
        parameter = best.parameter if kind != "none" and best is not None else None
        chosen = direct_b
        if best is not None and kind != "none" and prediction_error(small, Gamma @ best.B) <= tolerance:
            chosen = best.B
        return InputModel(kind=kind, B=chosen, parameter=parameter, predicts=True, fits=tuple(fits), **common)
    if best is not None:
        return InputModel(kind=best.kind, B=best.B, parameter=best.parameter, predicts=False, fits=tuple(fits), **common)  # type: ignore[arg-type]
    return InputModel(kind="unexplained", B=common["probe_B"], parameter=None, predicts=False, fits=tuple(fits), **common)


def unchecked_input(name: str, *, probe_B: np.ndarray, probe_B_2tau: np.ndarray) -> InputModel:
    """An input whose responses were not measured: only B from tau and 2 tau can be compared
    (``none`` where they agree, ``unexplained`` where they do not)."""
    probe_B, probe_B_2tau = np.asarray(probe_B, dtype=float), np.asarray(probe_B_2tau, dtype=float)
    consistent = _consistent(probe_B, probe_B_2tau)
    return InputModel(
        input=name,
        kind="none" if consistent else "unexplained",
        B=probe_B,
        parameter=None,
        predicts=consistent,
        probe_B=probe_B,
        probe_B_2tau=probe_B_2tau,
        probe_error=math.nan,
    )
