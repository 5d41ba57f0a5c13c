"""The foreign vehicle of tests/foreign_vehicle.py exported as FMI 3.0 Co-Simulation with PythonFMU3.

The same linear model (paper eq. 31), the same foreign names and the pitch in degrees, as a
user's FMI 3.0 plant: Float64 variables with units as PythonFMU3 writes them, the independent
variable ``time``. It runs the paper scenario through a ``plant.map`` and must equal AuvLinear.

This module is both the test helper (:func:`build_foreign_vehicle3`) and the FMU's model source.
"""

from __future__ import annotations

import math
import sys
import tempfile
from pathlib import Path

import numpy as np
from pythonfmu3 import Float64, Fmi3Causality, Fmi3Slave, Fmi3Variability

# The model's constants and dynamics repeat tests/foreign_vehicle.py's on purpose: PythonFMU3
# bundles this one script into the FMU, which cannot import its FMI 2.0 twin (nor PythonFMU).
PAPER_A = ((-1.040, 0.865, -0.020, 0.0), (6.000, -0.681, 0.708, 0.0), (0.0, 1.0, 0.0, 0.0), (1.0, 0.0, -2.0, 0.0))
PAPER_B = (-0.072, -0.722, 0.0, 0.0)
INPUTS = ("fin_angle", "heave_force_acc", "pitch_moment_acc", "pitch_rate_dist", "depth_rate_dist")
OUTPUTS = ("heave_velocity", "pitch_rate", "pitch_deg", "depth")
INITIAL_STATES = ("heave_velocity_0", "pitch_rate_0", "pitch_deg_0", "depth_0")
# Units as PythonFMU3 users write them with pint: whole words.
UNITS = {
    "fin_angle": "radian",
    "heave_force_acc": "meter / second ** 2",
    "pitch_moment_acc": "radian / second ** 2",
    "pitch_rate_dist": "radian / second",
    "depth_rate_dist": "meter / second",
    "heave_velocity": "meter / second",
    "pitch_rate": "radian / second",
    "pitch_deg": "degree",
    "depth": "meter",
    "heave_velocity_0": "meter / second",
    "pitch_rate_0": "radian / second",
    "pitch_deg_0": "degree",
    "depth_0": "meter",
}

#: The plant.map of this FMU: the same names as the FMI 2.0 one, the pitch declared in degrees.
CONTRACT_MAP = {
    "delta_s": "fin_angle",
    "F_w": "heave_force_acc",
    "F_q": "pitch_moment_acc",
    "F_theta": "pitch_rate_dist",
    "F_z": "depth_rate_dist",
    "w": "heave_velocity",
    "q": "pitch_rate",
    "theta": {"name": "pitch_deg", "unit": "deg"},
    "z": "depth",
    "w0": "heave_velocity_0",
    "q0": "pitch_rate_0",
    "theta0": {"name": "pitch_deg_0", "unit": "deg"},
    "z0": "depth_0",
}


class ForeignVehicle3(Fmi3Slave):
    """Linear vertical-plane vehicle, FMI 3.0, foreign names, pitch in degrees."""

    author = "auv-cosim test suite"
    description = "Linear vertical-plane vehicle x' = A x + B fin + F (pitch in degrees), built with PythonFMU3"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0
        self.register_variable(Float64("time", causality=Fmi3Causality.independent, variability=Fmi3Variability.continuous))
        for name in INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Float64(name, causality=Fmi3Causality.input, variability=Fmi3Variability.continuous, unit=UNITS[name]))
        for name in OUTPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Float64(name, causality=Fmi3Causality.output, variability=Fmi3Variability.continuous, unit=UNITS[name]))
        for i in range(4):
            for j in range(4):
                setattr(self, f"A_{i + 1}{j + 1}", PAPER_A[i][j])
                self.register_variable(Float64(f"A_{i + 1}{j + 1}", causality=Fmi3Causality.parameter, variability=Fmi3Variability.fixed))
        for i in range(4):
            setattr(self, f"B_{i + 1}", PAPER_B[i])
            self.register_variable(Float64(f"B_{i + 1}", causality=Fmi3Causality.parameter, variability=Fmi3Variability.fixed))
        for name in INITIAL_STATES:
            setattr(self, name, 0.0)
            self.register_variable(Float64(name, causality=Fmi3Causality.parameter, variability=Fmi3Variability.fixed, unit=UNITS[name]))
        self._x = np.zeros(4)
        self._propagators: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    def _propagator(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        # x(t + h) = Phi x + Gamma v with v = [fin, F] held: expm([[A, [B I]], [0, 0]] h).
        cached = self._propagators.get(h)
        if cached is None:
            from scipy.linalg import expm

            A = np.array([[getattr(self, f"A_{i + 1}{j + 1}") for j in range(4)] for i in range(4)], dtype=float)
            B = np.array([getattr(self, f"B_{i + 1}") for i in range(4)], dtype=float)
            M = np.zeros((9, 9))
            M[:4, :4] = A
            M[:4, 4] = B
            M[:4, 5:] = np.eye(4)
            E = expm(M * h)
            cached = (E[:4, :4].copy(), E[:4, 4:].copy())
            self._propagators[h] = cached
        return cached

    def _write_outputs(self) -> None:
        w, q, theta, z = self._x
        self.heave_velocity, self.pitch_rate, self.pitch_deg, self.depth = float(w), float(q), float(math.degrees(theta)), float(z)

    def exit_initialization_mode(self):
        self._x = np.array([self.heave_velocity_0, self.pitch_rate_0, math.radians(self.pitch_deg_0), self.depth_0], dtype=float)
        self._propagators = {}
        self._write_outputs()

    def do_step(self, current_time: float, step_size: float) -> bool:
        phi, gamma = self._propagator(step_size)
        v = np.array([getattr(self, name) for name in INPUTS], dtype=float)
        self._x = phi @ self._x + gamma @ v
        self._write_outputs()
        self.time = current_time + step_size
        return True


def build_foreign_vehicle3(out_dir: Path) -> Path:
    """Build the FMI 3.0 foreign vehicle with PythonFMU3 into ``out_dir`` and return its path."""
    from pythonfmu3.builder import FmuBuilder

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="foreign-vehicle3-") as temp:
        script = Path(temp) / "foreign_vehicle3_model.py"
        script.write_text(Path(__file__).read_text(encoding="utf-8"), encoding="utf-8")
        try:
            built = Path(FmuBuilder.build_FMU(script, dest=out_dir))
        finally:
            sys.modules.pop(script.stem, None)
            while temp in sys.path:
                sys.path.remove(temp)
    target = out_dir / "ForeignVehicle3.fmu"
    if built != target:
        built.replace(target)
    return target
