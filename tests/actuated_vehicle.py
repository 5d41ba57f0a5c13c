"""A linear vehicle whose fin acts through a servo: a first-order lag, a rate limit or a delay (PythonFMU).

The plant ``x' = A x + B d + F`` with the contract's names (``docs/contract.md``), x = [w, q,
theta, z], where the fin angle applied, ``d`` (output ``delta_s_applied``), follows the
commanded ``delta_s`` through the servo its parameters choose:

==================  =====================================================  ===========
parameter           the servo                                              default
==================  =====================================================  ===========
``fin_lag``         ``d' = (c - d) / fin_lag`` (0: none)                   0 s
``fin_rate_limit``  ``d`` moves towards ``c`` at this rate (0: at once)    0 rad/s
``fin_delay``       ``c(t) = delta_s(t - fin_delay)``                      0 s
==================  =====================================================  ===========

(``fin_lag`` and ``fin_rate_limit`` are not combined: the lag wins.) The servo starts settled:
at initialisation ``d`` is the command's start value, and the command's history before the start
is that value too.

Every doStep is exact: the command is held, so the delayed command is piecewise constant with
breaks at the command times plus the delay; inside each piece ``z = [x, d]`` obeys
``z' = M z + v`` (M with the lag's ``-1/T`` or a ramp's constant rate in v), propagated by
``expm([[M, v], [0, 0]] s)``; a rate-limited ramp is split where it reaches the command.

This module is both the test helper (:func:`build_actuated_vehicle`) and the FMU's model
source, which PythonFMU bundles.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

#: Paper eq. 31, the defaults of the A_ij and B_i parameters.
PAPER_A = ((-1.040, 0.865, -0.020, 0.0), (6.000, -0.681, 0.708, 0.0), (0.0, 1.0, 0.0, 0.0), (1.0, 0.0, -2.0, 0.0))
PAPER_B = (-0.072, -0.722, 0.0, 0.0)

INPUTS = ("delta_s", "F_w", "F_q", "F_theta", "F_z")
OUTPUTS = ("w", "q", "theta", "z", "delta_s_applied")
SERVO = ("fin_lag", "fin_rate_limit", "fin_delay")


def matrix_parameters(A: np.ndarray, B: np.ndarray) -> dict[str, float]:
    """Start values that give the vehicle these A (4, 4) and B (4,) or (4, 1)."""
    values = {f"A_{i + 1}{j + 1}": float(A[i][j]) for i in range(4) for j in range(4)}
    return values | {f"B_{i + 1}": float(np.ravel(B)[i]) for i in range(4)}


class ActuatedVehicle(Fmi2Slave):
    """Linear vertical-plane vehicle with a fin servo (lag, rate limit or delay)."""

    author = "auv-cosim test suite"
    description = "Linear vertical-plane vehicle x' = A x + B d + F whose fin d follows delta_s through a servo, built with PythonFMU"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name in INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        for name in OUTPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous))
        for i in range(4):
            for j in range(4):
                setattr(self, f"A_{i + 1}{j + 1}", PAPER_A[i][j])
                self.register_variable(Real(f"A_{i + 1}{j + 1}", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        for i in range(4):
            setattr(self, f"B_{i + 1}", PAPER_B[i])
            self.register_variable(Real(f"B_{i + 1}", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        for name in ("w0", "q0", "theta0", "z0", *SERVO):
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self._x = np.zeros(4)
        self._d = 0.0
        self._history: list[tuple[float, float]] = [(-math.inf, 0.0)]  # (time, command) of each doStep
        self._propagators: dict[tuple[float, str], np.ndarray] = {}

    # -------------------------------------------------------------- model

    def _matrices(self) -> tuple[np.ndarray, np.ndarray]:
        A = np.array([[getattr(self, f"A_{i + 1}{j + 1}") for j in range(4)] for i in range(4)], dtype=float)
        B = np.array([getattr(self, f"B_{i + 1}") for i in range(4)], dtype=float)
        return A, B

    def _propagator(self, length: float, mode: str) -> np.ndarray:
        """E with [z(t + length); 1] = E [z(t); 1] for z = [x, d], z' = M z + v, the inputs held.

        ``mode`` is ``lag`` (d' = (c - d)/T), ``hold`` (d constant) or ``up``/``down`` (d' = +-R);
        the command c and F enter through v, which the caller puts into the last column."""
        key = (length, mode)
        cached = self._propagators.get(key)
        if cached is None:
            from scipy.linalg import expm

            A, B = self._matrices()
            M = np.zeros((10, 10))  # z (5), then the constants [c, F_w, F_q, F_theta, F_z]
            M[:4, :4] = A
            M[:4, 4] = B
            M[:4, 6:10] = np.eye(4)
            if mode == "lag":
                M[4, 4] = -1.0 / self.fin_lag
                M[4, 5] = 1.0 / self.fin_lag
            elif mode in ("up", "down"):
                # d' = +-R: the constant slot of c is reused as "1" scaled by the rate below.
                M[4, 5] = self.fin_rate_limit if mode == "up" else -self.fin_rate_limit
            cached = expm(M * length)
            self._propagators[key] = cached
        return cached

    def _advance(self, length: float, command: float, forces: np.ndarray) -> None:
        """Propagate over ``length`` with the (delayed) command held."""
        if length <= 0.0:
            return
        if self.fin_lag > 0.0:
            self._apply(length, "lag", command, forces)
            return
        if self.fin_rate_limit <= 0.0 or self._d == command:
            self._d = command
            self._apply(length, "hold", command, forces)
            return
        ramp = abs(command - self._d) / self.fin_rate_limit
        if ramp >= length:
            self._apply(length, "up" if command > self._d else "down", 1.0, forces)
            return
        self._apply(ramp, "up" if command > self._d else "down", 1.0, forces)
        self._d = command  # reached: exact up to rounding
        self._apply(length - ramp, "hold", command, forces)

    def _apply(self, length: float, mode: str, constant: float, forces: np.ndarray) -> None:
        E = self._propagator(length, mode)
        z = np.concatenate([self._x, [self._d], [constant], forces])
        z = E @ z
        self._x, self._d = z[:4], float(z[4])

    def _write_outputs(self) -> None:
        self.w, self.q, self.theta, self.z = (float(v) for v in self._x)
        self.delta_s_applied = float(self._d)

    def exit_initialization_mode(self):
        self._x = np.array([self.w0, self.q0, self.theta0, self.z0], dtype=float)
        self._d = float(self.delta_s)
        self._history = [(-math.inf, float(self.delta_s))]
        self._propagators = {}
        self._write_outputs()

    def _command_at(self, time: float) -> float:
        """The command given last at or before ``time``."""
        return next(c for t, c in reversed(self._history) if t <= time + 1e-12)

    def do_step(self, current_time: float, step_size: float) -> bool:
        forces = np.array([self.F_w, self.F_q, self.F_theta, self.F_z], dtype=float)
        # Forget the commands no longer needed: all but the last one in force at t - delay.
        cut = current_time - self.fin_delay
        first = max(k for k, (t, _) in enumerate(self._history) if t <= cut + 1e-12)
        self._history = [*self._history[first:], (current_time, float(self.delta_s))]
        end = current_time + step_size
        # Breaks of the delayed command inside the step.
        breaks = sorted({t + self.fin_delay for t, _ in self._history if current_time < t + self.fin_delay < end})
        time = current_time
        for point in [*breaks, end]:
            self._advance(point - time, self._command_at(time - self.fin_delay), forces)
            time = point
        self._write_outputs()
        return True

    # The state and the command history are saved with the FMU state, bit for bit.
    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        state["_x"] = [float(v) for v in self._x]
        state["_d"] = float(self._d)
        state["_history"] = [[float(t), float(c)] for t, c in self._history]
        return state

    def _set_fmu_state(self, state):
        state = dict(state)
        x, d, history = state.pop("_x", None), state.pop("_d", None), state.pop("_history", None)
        super()._set_fmu_state(state)
        if x is not None:
            self._x = np.array(x, dtype=float)
            self._d = float(d)
            self._history = [(t, c) for t, c in history]


def build_actuated_vehicle(out_dir: Path, *, name: str = "ActuatedVehicle") -> Path:
    """Build the ActuatedVehicle FMU with PythonFMU (with FMU state handling) into ``out_dir``."""
    from fmu_support import build_python_fmu

    return build_python_fmu(Path(__file__), out_dir, name=name, stem="actuated_vehicle_model")
