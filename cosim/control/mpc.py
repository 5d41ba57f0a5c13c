"""Constrained model predictive control with wave preview (``controller.type: mpc``).

At every MPC sample t_j (every ``sample_time`` Ts, a whole multiple of the communication step h)
the controller solves

.. math::

    \\min_{u_0..u_{N-1}} \\sum_{j=0}^{N-1} \\rho^j \\left((x_j - r)^T Q (x_j - r) + R u_j^2\\right) T_s
      + \\rho^N \\left((z_N - r)^T P (z_N - r) + 2 (z_N - r)^T P_\\xi \\xi_N\\right)

subject to the prediction (:mod:`cosim.control.mpc_prediction`: the design model sampled exactly,
or the nonlinear REMUS model linearised along the predicted trajectory), the fin limit
``|u_j| <= fin_limit`` and, with ``fin_rate_limit`` r, ``|u_j - u_(j-1)| <= r Ts``. ``rho =
exp(2 alpha Ts)`` is the sampled ``e^(2 alpha t)`` weight of the project's LQR design, r the
reference depth, and the terminal cost is the cost-to-go of the unconstrained problem
(:func:`~cosim.control.mpc_prediction.terminal_cost`), so that without active constraints the
MPC is the sampled LQ law with wave feedforward. The wave state over the horizon is predicted
from the estimate of the disturbance observer (the ODRC's discrete Kalman predictor,
:func:`cosim.control.observer.discrete_kalman_observer`, run at every communication step) through
``Phi = expm(G Ts)``.

The first move is applied until the next sample: held, or, with a rate limit, ramped there in
steps of h (so the recorded fin never moves faster than r). When the solver fails, or the whole
computation takes longer than ``deadline`` (none by default, so that a run is reproducible), the
controller falls back (``fallback: shift``: the previous solution's next move, and
the sampled LQR law ``-K z`` clipped to the limits when none is left; ``fallback: lqr``: always the
clipped LQR law) and counts it. ``docs/results.md`` has the study the defaults come from.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from cosim.control.checks import as_matrix, as_scalar
from cosim.control.mpc_prediction import (
    N_AUGMENTED,
    N_STATES,
    Condensed,
    LinearPrediction,
    NonlinearPrediction,
    SampledModel,
    TerminalCost,
    sample_model,
    terminal_cost,
)
from cosim.control.observer import DiscreteObserver, discrete_kalman_observer
from cosim.control.qp import QpProblem, QpSolution, solve_qp
from cosim.errors import SynthesisError

__all__ = ["DEFAULTS", "MpcController", "MpcSettings", "make"]

Prediction = Literal["linear", "nonlinear"]
Fallback = Literal["shift", "lqr"]


@dataclass(frozen=True)
class MpcSettings:
    """The MPC's choices; :data:`DEFAULTS` are those of the study in ``docs/results.md``.

    Attributes
    ----------
    horizon
        N, the moves optimised.
    sample_time
        Ts [s], a whole multiple of h; the moves are Ts apart and the QP is solved every Ts.
    prediction
        ``linear`` (the design model) or ``nonlinear`` (the REMUS model at ``speed``).
    fin_rate_limit
        r [rad/s] or None.
    alpha
        The stability degree of the cost's ``e^(2 alpha t)`` weight; None: the scenario's.
    terminal_feedforward
        Whether the terminal cost holds the wave term ``P_xi`` (the ODRC's feedforward beyond the
        horizon).
    iterations
        Linearisations per sample (``nonlinear``): 1 is the real-time iteration.
    first_iterations
        Linearisations at the first sample, which has no previous trajectory to start from.
    substeps
        RK4 steps per sample of the nonlinear prediction.
    deadline
        [s] a computation longer than this is late: its move is discarded for the fallback, as
        on a vehicle. None (the default): no deadline, so that a run does not depend on the
        machine's load and gives the same result every time.
    fallback
        ``shift`` or ``lqr``.
    iteration_limit
        The QP solver's iteration cap (None: its own).
    warm_start
        Start each QP from the previous solution, shifted.
    process_noise, measurement_noise
        The disturbance observer's Kalman covariances (per step; scalars times identity).
    speed
        Forward speed of the nonlinear model [m/s]; None: the coefficients' operating point.
    coefficients
        The nonlinear model's coefficients (a YAML file); None: the packaged REMUS data.
    """

    horizon: int = 25
    sample_time: float = 0.2
    prediction: Prediction = "linear"
    fin_rate_limit: float | None = None
    alpha: float | None = None
    terminal_feedforward: bool = True
    iterations: int = 1
    first_iterations: int = 3
    substeps: int = 2
    deadline: float | None = None
    fallback: Fallback = "shift"
    iteration_limit: int | None = None
    warm_start: bool = True
    process_noise: float = 1.0e-6
    measurement_noise: float = 1.0e-10
    speed: float | None = None
    coefficients: str | None = None


DEFAULTS = MpcSettings()


class MpcController:
    """The MPC as a controller object (``step(t, x, F, ref)``, ``reset()``, ``signals``/``report()``).

    Parameters
    ----------
    A, B
        The continuous design model ``x' = A x + B delta + F``.
    G, H
        The design exosystem ``xi' = G xi``, ``F = H xi`` (nxi may be 0: no waves).
    h
        The communication step [s].
    Q, R
        The state and fin weights.
    fin_limit
        |delta| <= fin_limit (None: no limit).
    alpha
        The stability degree of the weight (when ``settings.alpha`` is None).
    settings
        :class:`MpcSettings`.

    Raises
    ------
    SynthesisError
        Bad settings, a sample time that is not a multiple of h, or no terminal cost.
    """

    #: The values :meth:`report` gives after each step, recorded as ``controller.<name>``: the
    #: QP's wall time and iterations and the whole computation's wall time at a sample (0
    #: between samples), 1 where the fallback gave the move, 1 at a sample.
    signals = ("solve_time", "qp_iterations", "compute_time", "fallback", "sample")

    def __init__(
        self,
        A: Any,
        B: Any,
        G: Any,
        H: Any,
        *,
        h: float,
        Q: Any,
        R: Any,
        fin_limit: float | None,
        alpha: float = 0.0,
        settings: MpcSettings = DEFAULTS,
    ) -> None:
        self.settings = settings = _checked(settings)
        A = as_matrix(A, "A", shape=(N_STATES, N_STATES))
        B = as_matrix(B, "B", shape=(N_STATES, 1))
        G = np.zeros((0, 0)) if G is None else as_matrix(G, "G", shape=(None, None))
        H = np.zeros((N_STATES, 0)) if H is None else as_matrix(H, "H", shape=(N_STATES, G.shape[0]))
        Q = as_matrix(Q, "Q", shape=(N_STATES, N_STATES))
        R = float(as_matrix(R, "R", shape=(1, 1))[0, 0])
        self.h = as_scalar(h, "h", unit=" s")
        self.limit = math.inf if fin_limit is None else as_scalar(fin_limit, "fin_limit", unit=" rad")
        self.rate = math.inf if settings.fin_rate_limit is None else settings.fin_rate_limit
        self.alpha = settings.alpha if settings.alpha is not None else float(alpha)
        ramp = settings.fin_rate_limit is not None
        self.model: SampledModel = sample_model(A, B, G, H, h=self.h, Ts=settings.sample_time, ramp=ramp)
        self.terminal: TerminalCost = terminal_cost(self.model, Q, R, alpha=self.alpha, feedforward=settings.terminal_feedforward)
        self.observer: DiscreteObserver | None = (
            discrete_kalman_observer(G, H, h=self.h, process_noise=settings.process_noise, measurement_noise=settings.measurement_noise)
            if G.shape[0]
            else None
        )
        self.nxi = G.shape[0]
        N = settings.horizon
        rho = self.terminal.rho
        Ts = self.model.Ts
        Qz = np.zeros((N_AUGMENTED, N_AUGMENTED))
        Qz[:N_STATES, :N_STATES] = Q * Ts
        # Weights of z_1 .. z_N: the stage cost, then the terminal cost.
        self.W = np.stack([rho**j * Qz for j in range(1, N)] + [rho**N * self.terminal.P])
        self.r_weights = np.array([rho**j * R * Ts for j in range(N)])
        self.wave = np.stack([np.linalg.matrix_power(self.model.Phi, j) for j in range(N + 1)])
        self.terminal_wave = rho**N * self.terminal.P_xi @ self.wave[N]  # (5, nxi): on xi_0
        self.linear: LinearPrediction | None = None
        self.nonlinear: NonlinearPrediction | None = None
        if settings.prediction == "linear":
            self.linear = LinearPrediction(self.model, horizon=N)
            self._H = self._hessian(self.linear.S)
        else:
            from cosim.plant.remus_dynamics import RemusDynamics

            coefficients = Path(settings.coefficients) if settings.coefficients is not None else None
            dynamics = RemusDynamics.from_coefficients(coefficients, u=self._speed(coefficients), delta_max=self.limit)
            self.nonlinear = NonlinearPrediction(dynamics, self.model, G, H, horizon=N, substeps=settings.substeps)
        self._rate_rows = np.eye(N) - np.eye(N, k=-1) if ramp else np.zeros((0, N))
        self.reset()

    def _speed(self, coefficients: Path | None) -> float:
        if self.settings.speed is not None:
            return self.settings.speed
        from cosim.plant.coefficients import load_coefficients

        found = load_coefficients(coefficients, required={})
        if "u" not in found:
            raise SynthesisError("mpc: prediction nonlinear needs the forward speed: give speed, or coefficients with operating_point.u")
        return found["u"]

    # -------------------------------------------------------------- the run

    def reset(self) -> None:
        """Forget the run: observer at zero, no previous solution, counters at zero."""
        self._k = 0
        self._xi = np.zeros(self.nxi)
        self._previous_move = 0.0  # u_(j-1): the move of the previous sample
        self._move = 0.0  # u_j
        self._plan: np.ndarray | None = None  # the last solution, shifted as samples pass
        self._shifts = 0  # samples the fallback has taken from the plan since it was solved
        self._guess: tuple[np.ndarray, np.ndarray] | None = None  # the nonlinear trajectory
        self._report = (0.0, 0.0, 0.0, 0.0, 0.0)
        self.samples = self.failures = self.late = self.fallbacks = 0
        self.solve_times: list[float] = []
        self.compute_times: list[float] = []

    def step(self, t: float, x: np.ndarray, F: np.ndarray, ref: float) -> float:
        """The fin angle of row k: a new move at a sample, else the held (or ramping) one."""
        M = self.model.steps
        i = self._k % M
        if i == 0:
            self._sample(np.asarray(x, dtype=float), float(ref))
        else:
            self._report = (0.0, 0.0, 0.0, 0.0, 0.0)
        fraction = self.model.ramp_fraction(i)
        fin = self._previous_move + fraction * (self._move - self._previous_move)
        if self.observer is not None:  # the predictor: xi_hat(k+1) from F(k), as the ODRC's observer
            self._xi = self.observer.Phi_e @ self._xi + self.observer.L @ np.asarray(F, dtype=float)
        self._k += 1
        return fin

    def report(self) -> tuple[float, ...]:
        return self._report

    def _sample(self, x: np.ndarray, ref: float) -> None:
        began = time.perf_counter()
        self._previous_move = self._move
        z0 = np.append(x, self._previous_move)
        solution, iterations, prediction = self._solve(z0, self._xi, ref)
        elapsed = time.perf_counter() - began
        deadline = self.settings.deadline if self.settings.deadline is not None else math.inf
        self.samples += 1
        self.compute_times.append(elapsed)
        if solution.solved:
            self.solve_times.append(solution.seconds)
        accepted = solution.solved and elapsed <= deadline
        if accepted:
            assert solution.x is not None
            self._keep(solution.x, prediction)
            self._move = self._within_limits(float(solution.x[0]), z0[N_STATES])
        else:
            # A late move is discarded as it would be on the vehicle: the old plan goes on.
            self.failures += not solution.solved
            self.late += solution.solved
            self.fallbacks += 1
            self._move = self._fallback_move(z0)
        self._report = (solution.seconds, float(iterations), elapsed, 0.0 if accepted else 1.0, 1.0)

    def _fallback_move(self, z0: np.ndarray) -> float:
        plan = self._plan
        if self.settings.fallback == "shift" and plan is not None and self._shifts < self.settings.horizon:
            self._shifts += 1
            move = float(plan[0])
            self._plan = np.append(plan[1:], plan[-1])
            if self._guess is not None:  # the trajectory goes on with the plan
                self._guess = (np.vstack([self._guess[0][1:], self._guess[0][-1:]]), self._plan.copy())
        else:
            move = float(-self.terminal.K @ z0)
            self._plan = None
            self._guess = None
        return self._within_limits(move, z0[N_STATES])

    def _within_limits(self, move: float, previous: float) -> float:
        """The move inside the fin and rate limits: a fallback's law knows neither, and the QP
        solver keeps them to its tolerance (1e-11 or so), the fin must keep them exactly."""
        step = self.rate * self.model.Ts
        move = min(max(move, previous - step), previous + step)
        return min(max(move, -self.limit), self.limit)

    # -------------------------------------------------------------- the QP

    def _hessian(self, S: np.ndarray) -> np.ndarray:
        WS = np.einsum("jab,jbn->jan", self.W, S)
        H = np.einsum("jan,jam->nm", S, WS) + np.diag(self.r_weights)
        return 0.5 * (H + H.T)

    def _gradient(self, prediction: Condensed, ref: float, xi0: np.ndarray) -> np.ndarray:
        error = prediction.c.copy()
        error[:, 3] -= ref
        WS_c = np.einsum("jab,jb->ja", self.W, error)
        g = np.einsum("jan,ja->n", prediction.S, WS_c)
        if self.nxi:
            g += prediction.S[-1].T @ (self.terminal_wave @ xi0)
        return g

    def problem(self, prediction: Condensed, ref: float, xi0: np.ndarray, previous_move: float) -> QpProblem:
        """The QP of one sample: cost, fin limit and (with a rate limit) rate rows."""
        N = self.settings.horizon
        H = self._H if self.linear is not None else self._hessian(prediction.S)
        g = self._gradient(prediction, ref, xi0)
        bound = np.full(N, self.limit)
        rows = self._rate_rows
        step = np.full(rows.shape[0], self.rate * self.model.Ts)
        shift = np.zeros(rows.shape[0])
        if rows.shape[0]:
            shift[0] = previous_move  # the first row is u_0 - u_(-1)
        return QpProblem(H, g, -bound, bound, rows, shift - step, shift + step)

    def _solve(self, z0: np.ndarray, xi0: np.ndarray, ref: float) -> tuple[QpSolution, int, Condensed]:
        settings = self.settings
        warm = self._plan if settings.warm_start else None
        if self.linear is not None:
            prediction = self.linear.predict(z0, xi0)
            solution = solve_qp(self.problem(prediction, ref, xi0, z0[N_STATES]), warm_start=warm, iteration_limit=settings.iteration_limit)
            return solution, solution.iterations, prediction
        assert self.nonlinear is not None
        N = settings.horizon
        xi = self.wave[:N] @ xi0
        if self._guess is None:
            zbar, ubar = np.tile(z0, (N, 1)), np.full(N, z0[N_STATES])
            rounds = settings.first_iterations
        else:
            zbar, ubar = self._guess
            zbar[0] = z0
            rounds = settings.iterations
        iterations = 0
        for round_ in range(rounds):
            prediction = self.nonlinear.predict(zbar, ubar, xi)
            solution = solve_qp(self.problem(prediction, ref, xi0, z0[N_STATES]), warm_start=warm, iteration_limit=settings.iteration_limit)
            iterations += solution.iterations
            if not solution.solved or round_ == rounds - 1:
                break
            assert solution.x is not None
            ubar = solution.x
            zbar = np.vstack([z0, prediction.c[:-1] + prediction.S[:-1] @ ubar])
            warm = ubar
        return solution, iterations, prediction

    def _keep(self, U: np.ndarray, prediction: Condensed) -> None:
        """The solution shifted by one sample: the next warm start, fallback and trajectory."""
        self._plan = np.append(U[1:], U[-1])
        self._shifts = 0
        if self.nonlinear is not None:
            Z = prediction.c + prediction.S @ U  # z_1 .. z_N
            self._guess = (Z, self._plan.copy())

    def statistics(self) -> dict[str, Any]:
        """The run's solver record: samples, failures, late solves, fallbacks, and the median,
        99th percentile and largest QP solve and whole computation times [s]."""

        def summary(values: list[float]) -> dict[str, float]:
            if not values:
                return {"median": math.nan, "p99": math.nan, "max": math.nan}
            array = np.asarray(values)
            return {"median": float(np.median(array)), "p99": float(np.percentile(array, 99)), "max": float(array.max())}

        return {
            "samples": self.samples,
            "failures": self.failures,
            "late": self.late,
            "fallbacks": self.fallbacks,
            "solve_time": summary(self.solve_times),
            "compute_time": summary(self.compute_times),
        }


def _checked(settings: MpcSettings) -> MpcSettings:
    problems = []
    if not isinstance(settings.horizon, int) or isinstance(settings.horizon, bool) or settings.horizon < 1:
        problems.append(f"horizon: expected a whole number >= 1, found {settings.horizon!r}")
    if settings.prediction not in ("linear", "nonlinear"):
        problems.append(f"prediction: expected linear or nonlinear, found {settings.prediction!r}")
    if settings.fallback not in ("shift", "lqr"):
        problems.append(f"fallback: expected shift or lqr, found {settings.fallback!r}")
    for name in ("iterations", "first_iterations", "substeps"):
        value = getattr(settings, name)
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            problems.append(f"{name}: expected a whole number >= 1, found {value!r}")
    for name in ("fin_rate_limit", "deadline"):
        value = getattr(settings, name)
        if value is not None and not (
            isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0
        ):
            problems.append(f"{name}: expected a number > 0 (or null), found {value!r}")
    if problems:
        raise SynthesisError([f"mpc: {p}" for p in problems])
    as_scalar(settings.sample_time, "sample_time", unit=" s")
    return settings


def make(context: Any, **parameters: Any) -> MpcController:
    """The factory of the controller plug-in interface (``docs/controllers.md``):
    ``make(context, horizon=N, sample_time=Ts, prediction=..., fin_rate_limit=..., ...)``, every
    keyword a field of :class:`MpcSettings` (defaults :data:`DEFAULTS`).

    ``context`` gives the design model A, B, the design sea G, H, h, the fin limit and Q, R and
    alpha (Q = I, R = 1, alpha = 0 when the scenario gives none).
    """
    known = set(MpcSettings.__dataclass_fields__)
    unknown = sorted(set(parameters) - known)
    if unknown:
        raise SynthesisError(f"mpc: unknown parameter(s) {', '.join(unknown)}; expected some of {', '.join(sorted(known))}")
    settings = MpcSettings(**parameters)
    return MpcController(
        context.A,
        context.B,
        context.G,
        context.H,
        h=context.h,
        Q=context.Q if context.Q is not None else np.eye(N_STATES),
        R=context.R if context.R is not None else np.eye(1),
        fin_limit=context.fin_limit,
        alpha=context.alpha if context.alpha is not None else 0.0,
        settings=settings,
    )
