"""One mass of a spring chain as an FMU from another exporter (PythonFMU): half of a coupled system.

A mass m on a spring k to the ground, coupled by a spring kc to a neighbour at position u (the
FMU's input)::

    m x'' = -k x + kc (u - x),      outputs x, v = x'.

Two instances, each fed the other's x, make the classic two-mass oscillator
``m1 x1'' = -k1 x1 + k2 (x2 - x1)``, ``m2 x2'' = -k3 x2 + k2 (x1 - x2)``. Each doStep propagates
exactly with u held over the step: ``expm`` of the augmented system ``[x, v, u]``.

The same model is an FMI 2.0 FMU (PythonFMU, :class:`SpringMass`) and an FMI 3.0 FMU (PythonFMU3,
:class:`SpringMass3`). This module is both the test helper (:func:`build_spring_mass`) and the
FMUs' model source: each builder bundles a copy of it and picks the class of its FMI version,
which the FMU imports inside the host interpreter.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu3 import Float64, Fmi3Causality, Fmi3Slave, Fmi3Variability

PARAMETERS = ("m", "k", "kc", "x0", "v0")


def propagate(state: np.ndarray, u: float, *, m: float, k: float, kc: float, h: float) -> np.ndarray:
    """[x, v] after h with u held: the top rows of expm([[0, 1, 0], [-(k + kc)/m, 0, kc/m], [0, 0, 0]] h)."""
    from scipy.linalg import expm

    system = np.array([[0.0, 1.0, 0.0], [-(k + kc) / m, 0.0, kc / m], [0.0, 0.0, 0.0]])
    return (expm(system * h) @ np.array([state[0], state[1], u]))[:2]


class _Mass:
    """The dynamics both FMI versions share (the slaves' own classes register the variables)."""

    def exit_initialization_mode(self):
        self._state = np.array([self.x0, self.v0], dtype=float)
        self.x, self.v = float(self.x0), float(self.v0)

    def _advance(self, step_size: float) -> None:
        self._state = propagate(self._state, self.u, m=self.m, k=self.k, kc=self.kc, h=step_size)
        self.x, self.v = float(self._state[0]), float(self._state[1])


class SpringMass(_Mass, Fmi2Slave):
    """A mass on a spring to the ground, coupled by a second spring to a neighbour at u."""

    author = "auv-cosim test suite"
    description = "m x'' = -k x + kc (u - x): one mass of a coupled spring chain, built with PythonFMU"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u, self.x, self.v = 0.0, 0.0, 0.0
        self.m, self.k, self.kc, self.x0, self.v0 = 1.0, 1.0, 1.0, 0.0, 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        for name in ("x", "v"):
            self.register_variable(Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous))
        for name in PARAMETERS:
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self._state = np.zeros(2)

    def do_step(self, current_time: float, step_size: float) -> bool:
        self._advance(step_size)
        return True


class SpringMass3(_Mass, Fmi3Slave):
    """The same mass as an FMI 3.0 Co-Simulation FMU."""

    author = "auv-cosim test suite"
    description = "m x'' = -k x + kc (u - x): one mass of a coupled spring chain, built with PythonFMU3"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0
        self.u, self.x, self.v = 0.0, 0.0, 0.0
        self.m, self.k, self.kc, self.x0, self.v0 = 1.0, 1.0, 1.0, 0.0, 0.0
        # FMI 3.0 wants the independent variable first.
        self.register_variable(Float64("time", causality=Fmi3Causality.independent, variability=Fmi3Variability.continuous))
        self.register_variable(Float64("u", causality=Fmi3Causality.input, variability=Fmi3Variability.continuous, start=0.0))
        for name in ("x", "v"):
            self.register_variable(Float64(name, causality=Fmi3Causality.output, variability=Fmi3Variability.continuous))
        for name in PARAMETERS:
            self.register_variable(
                Float64(name, causality=Fmi3Causality.parameter, variability=Fmi3Variability.fixed, start=getattr(self, name))
            )
        self._state = np.zeros(2)

    def do_step(self, current_time: float, step_size: float) -> bool:
        self._advance(step_size)
        self.time = current_time + step_size
        return True


def build_spring_mass(out_dir: Path, *, fmi_version: int = 2) -> Path:
    """Build the SpringMass FMU (FMI 2.0 with PythonFMU, or 3.0 with PythonFMU3) into ``out_dir``."""
    if fmi_version == 3:
        from pythonfmu3.builder import FmuBuilder
    else:
        from pythonfmu.builder import FmuBuilder  # type: ignore[no-redef]

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="spring-mass-") as temp:
        # A module name of its own, so the copy inside the FMU never clashes with this module.
        script = Path(temp) / "spring_mass_model.py"
        script.write_text(Path(__file__).read_text(encoding="utf-8"), encoding="utf-8")
        try:
            built = FmuBuilder.build_FMU(script, dest=temp)
        finally:
            sys.modules.pop(script.stem, None)
            while temp in sys.path:
                sys.path.remove(temp)
        target = out_dir / ("SpringMass.fmu" if fmi_version == 2 else "SpringMass3.fmu")
        shutil.move(str(built), target)
    return target
