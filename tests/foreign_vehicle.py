"""A vehicle FMU from another exporter (PythonFMU), with its own variable names and pitch in degrees.

It stands for the FMU a user brings from another tool: the same linear vertical-plane model as
AuvLinear (seed paper eq. 8, defaults eq. 31), but

=====================  ==================  ========================================
contract name          this FMU's name     note
=====================  ==================  ========================================
``delta_s``            ``fin_angle``       rad
``F_w`` .. ``F_z``     ``heave_force_acc``, ``pitch_moment_acc``, ``pitch_rate_dist``,
                       ``depth_rate_dist`` SI, added to w', q', theta' (rad/s), z'
``w``, ``q``           ``heave_velocity``, ``pitch_rate``
``theta``              ``pitch_deg``       **degrees**
``z``                  ``depth``           m
``w0`` .. ``z0``       ``heave_velocity_0``, ``pitch_rate_0``, ``pitch_deg_0`` (degrees),
                       ``depth_0``
``A[i,j]``, ``B[i,1]`` ``A_ij``, ``B_i``   the model's matrices, in SI (theta in rad)
=====================  ==================  ========================================

Inside, the state is SI with theta in rad, ``x' = A x + B fin + F``, propagated exactly over
each doStep with the inputs held: ``expm([[A, [B I]], [0, 0]] h)`` gives ``Phi`` and ``Gamma``
with ``x(t + h) = Phi x(t) + Gamma [fin; F]``, cached per step size. AuvLinear does the same in
C, so both agree to rounding (about 1e-12 over a run).

PythonFMU's ``Real(...)`` takes no ``unit`` argument (0.7: name, start, causality, description,
initial, variability, getter, setter), so :func:`build_foreign_vehicle` writes the units into
the built FMU's ``modelDescription.xml`` afterwards (``units=False`` leaves PythonFMU's file as
it is, without any unit).

This module is both the test helper (:func:`build_foreign_vehicle`) and the FMU's model
source: PythonFMU bundles a copy of it, which the FMU imports inside the host interpreter.
"""

from __future__ import annotations

import math
import shutil
import sys
import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

#: Whether the FMU has initial-state parameters; build_foreign_vehicle(initial_states=False)
#: builds a copy with False here, an FMU that cannot be re-initialised at another state.
WITH_INITIAL_STATES = True

#: Paper eq. 31, the defaults of the A_ij and B_i parameters.
PAPER_A = ((-1.040, 0.865, -0.020, 0.0), (6.000, -0.681, 0.708, 0.0), (0.0, 1.0, 0.0, 0.0), (1.0, 0.0, -2.0, 0.0))
PAPER_B = (-0.072, -0.722, 0.0, 0.0)

#: FMU input names in the order [fin, F_w, F_q, F_theta, F_z].
INPUTS = ("fin_angle", "heave_force_acc", "pitch_moment_acc", "pitch_rate_dist", "depth_rate_dist")
#: FMU output names in the order of the contract state [w, q, theta, z].
OUTPUTS = ("heave_velocity", "pitch_rate", "pitch_deg", "depth")
#: Initial-state parameters, same order (pitch in degrees).
INITIAL_STATES = ("heave_velocity_0", "pitch_rate_0", "pitch_deg_0", "depth_0")

#: The plant.map that connects this FMU to the contract (docs/contract.md).
CONTRACT_MAP = {
    "delta_s": "fin_angle",
    "F_w": "heave_force_acc",
    "F_q": "pitch_moment_acc",
    "F_theta": "pitch_rate_dist",
    "F_z": "depth_rate_dist",
    "w": "heave_velocity",
    "q": "pitch_rate",
    "theta": "pitch_deg",
    "z": "depth",
    "w0": "heave_velocity_0",
    "q0": "pitch_rate_0",
    "theta0": "pitch_deg_0",
    "z0": "depth_0",
}
#: FMU value = scale * contract value.
CONTRACT_SCALES = {"theta": 180.0 / math.pi, "theta0": 180.0 / math.pi}

UNITS = {
    "fin_angle": "rad",
    "heave_force_acc": "m/s2",
    "pitch_moment_acc": "rad/s2",
    "pitch_rate_dist": "rad/s",
    "depth_rate_dist": "m/s",
    "heave_velocity": "m/s",
    "pitch_rate": "rad/s",
    "pitch_deg": "deg",
    "depth": "m",
    "heave_velocity_0": "m/s",
    "pitch_rate_0": "rad/s",
    "pitch_deg_0": "deg",
    "depth_0": "m",
}
# FMI 2.0 BaseUnit exponents (and factor) of every unit above.
_BASE_UNITS = {
    "m": {"m": "1"},
    "m/s": {"m": "1", "s": "-1"},
    "m/s2": {"m": "1", "s": "-2"},
    "rad": {"rad": "1"},
    "rad/s": {"rad": "1", "s": "-1"},
    "rad/s2": {"rad": "1", "s": "-2"},
    "deg": {"rad": "1", "factor": repr(math.pi / 180.0)},
}


class ForeignVehicle(Fmi2Slave):
    """Linear vertical-plane vehicle with foreign variable names and pitch in degrees."""

    author = "auv-cosim test suite"
    description = "Linear vertical-plane vehicle x' = A x + B fin + F (pitch output in degrees), built with PythonFMU"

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
        for name in INITIAL_STATES:
            setattr(self, name, 0.0)
            if WITH_INITIAL_STATES:
                self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self._x = np.zeros(4)  # SI state, theta in rad
        self._propagators: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    # -------------------------------------------------------------- model

    def _matrices(self) -> tuple[np.ndarray, np.ndarray]:
        A = np.array([[getattr(self, f"A_{i + 1}{j + 1}") for j in range(4)] for i in range(4)], dtype=float)
        B = np.array([getattr(self, f"B_{i + 1}") for i in range(4)], dtype=float)
        return A, B

    def _propagator(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        # x(t + h) = Phi x + Gamma v with v = [fin, F] held: the top blocks of
        # expm([[A, [B I]], [0, 0]] h). Parameters are fixed after initialisation, so h is the key.
        cached = self._propagators.get(h)
        if cached is None:
            from scipy.linalg import expm

            A, B = self._matrices()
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
        self.heave_velocity = float(w)
        self.pitch_rate = float(q)
        self.pitch_deg = float(math.degrees(theta))
        self.depth = float(z)

    def exit_initialization_mode(self):
        self._x = np.array([self.heave_velocity_0, self.pitch_rate_0, math.radians(self.pitch_deg_0), self.depth_0], dtype=float)
        self._propagators = {}
        self._write_outputs()

    def do_step(self, current_time: float, step_size: float) -> bool:
        phi, gamma = self._propagator(step_size)
        v = np.array([getattr(self, name) for name in INPUTS], dtype=float)
        self._x = phi @ self._x + gamma @ v
        self._write_outputs()
        return True

    # The SI state is not an FMI variable (the pitch output is in degrees), so it is saved with
    # the FMU state beside the variables, bit for bit.
    def _get_fmu_state(self):
        state = super()._get_fmu_state()
        state["_x"] = [float(v) for v in self._x]
        return state

    def _set_fmu_state(self, state):
        state = dict(state)
        x = state.pop("_x", None)
        super()._set_fmu_state(state)
        if x is not None:
            self._x = np.array(x, dtype=float)


# ------------------------------------------------------------------ building


def write_units(fmu: Path, units: dict[str, str] = UNITS) -> None:
    """Write ``units`` (variable name -> unit, default :data:`UNITS`) into the FMU's
    modelDescription.xml (PythonFMU cannot), each unit declared in UnitDefinitions (with its base
    units where :data:`_BASE_UNITS` knows them)."""
    with zipfile.ZipFile(fmu) as archive:
        members = {info.filename: archive.read(info.filename) for info in archive.infolist()}
    root = ET.fromstring(members["modelDescription.xml"])
    definitions = ET.Element("UnitDefinitions")
    for unit in sorted(set(units.values())):
        element = ET.SubElement(definitions, "Unit", {"name": unit})
        if unit in _BASE_UNITS:
            ET.SubElement(element, "BaseUnit", _BASE_UNITS[unit])
    # FMI 2.0 element order: CoSimulation, then UnitDefinitions.
    position = list(root).index(root.find("CoSimulation")) + 1
    root.insert(position, definitions)
    for variable in root.iter("ScalarVariable"):
        unit = units.get(variable.get("name"))
        if unit is not None:
            variable.find("Real").set("unit", unit)
    ET.indent(root)
    members["modelDescription.xml"] = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    partial = fmu.with_name(fmu.name + ".partial")
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    partial.replace(fmu)


def build_foreign_vehicle(
    out_dir: Path,
    *,
    state_handling: bool = True,
    units: bool = True,
    initial_states: bool = True,
    name: str = "ForeignVehicle",
) -> Path:
    """Build the ForeignVehicle FMU with PythonFMU into ``out_dir`` and return its path.

    Parameters
    ----------
    out_dir
        Directory for the ``.fmu`` file (created if needed).
    state_handling
        Declare ``canGetAndSetFMUstate`` and ``canSerializeFMUstate`` (PythonFMU's
        ``--handle-state`` and ``--serialize-state``).
    units
        Write the units of :data:`UNITS` into the model description.
    initial_states
        Give the FMU its initial-state parameters; without them it always starts at rest.
    name
        File name stem of the FMU (the model identifier stays ``ForeignVehicle``).
    """
    from pythonfmu.builder import FmuBuilder

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="foreign-vehicle-") as temp:
        # A module name of its own, so the copy inside the FMU never clashes with this module
        # as the test suite imported it.
        script = Path(temp) / "foreign_vehicle_model.py"
        text = Path(__file__).read_text(encoding="utf-8")
        if not initial_states:
            text = text.replace("\nWITH_INITIAL_STATES = True\n", "\nWITH_INITIAL_STATES = False\n", 1)
        script.write_text(text, encoding="utf-8")
        try:
            built = FmuBuilder.build_FMU(
                script,
                dest=temp,
                canGetAndSetFMUstate=state_handling,
                canSerializeFMUstate=state_handling,
            )
        finally:
            # The builder imports the script from its directory and leaves both behind.
            sys.modules.pop(script.stem, None)
            while temp in sys.path:
                sys.path.remove(temp)
        if units:
            write_units(Path(built), UNITS)
        target = out_dir / f"{name}.fmu"
        shutil.move(str(built), target)
    return target


if __name__ == "__main__":  # python tests/foreign_vehicle.py OUT_DIR: build it for the README walkthrough
    print(build_foreign_vehicle(Path(sys.argv[1] if len(sys.argv) > 1 else "build")))
