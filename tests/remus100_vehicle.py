"""A 6-DOF torpedo vehicle with the variable names and descriptions of Fossen's Python Vehicle Simulator (PythonFMU).

It stands for the REMUS 100 a user wraps from Fossen's simulator: the same names (``eta`` the
position and Euler angles, ``nu`` the body velocities, ``u_control`` the commands and
``u_actual`` the actuators: tail rudder, stern plane, propeller), the same kind of descriptions,
a fin servo and a propeller with their own time constants, surge set by the propeller, and a
roll the propeller's torque tilts. The equations are this module's own, simple enough that the
equilibrium and the linear model are known in closed form (:func:`trim_point`,
:func:`vertical_plane_model`); the coefficients are in the range of the REMUS 100 (issue: a fin
effectiveness of B = [-0.187, -1.215] at 2 m/s, a 0.1 s fin lag).

==========  ==========================  =========================================================
variable    description                 dynamics
==========  ==========================  =========================================================
eta[0..5]   north, east, depth, roll,   kinematics of nu (depth positive down)
            pitch, yaw
nu[0]       surge velocity              m_u u' = k_prop n |n| - X_uu u |u|
nu[1]       sway velocity               v' = -v
nu[2]       heave velocity              w' = s (a11 w + a12 q) + s^2 b1 d_s + g_b cos(theta) cos(phi)
nu[3]       roll rate                   p' = K_prop n |n| - K_p p - K_phi sin(phi)
nu[4]       pitch rate                  q' = s (a21 w + a22 q) - k_theta sin(theta) + s^2 b2 d_s + m_b
nu[5]       yaw rate                    r' = -r + s^2 N_delta d_r
u_actual    rudder, stern plane angle,  d' = (sat(c) - d) / T_delta, n' = (c_n - n) / T_n
            propeller speed
==========  ==========================  =========================================================

with s = u / u0 (u0 = 2 m/s). Initial states are parameters ``eta0[i]``, ``nu0[i]``,
``u_actual0[i]``. Integrated with RK4 in internal steps of at most 1 ms.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

ETA = ("north position", "east position", "depth (positive down)", "roll angle", "pitch angle", "yaw angle")
ETA_UNITS = ("m", "m", "m", "rad", "rad", "rad")
NU = ("surge velocity", "sway velocity", "heave velocity", "roll rate", "pitch rate", "yaw rate")
NU_UNITS = ("m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s")
ACTUATORS = ("tail rudder", "stern plane", "propeller speed")
ACTUATOR_UNITS = ("rad", "rad", "rpm")

#: Coefficients (parameter name -> default, unit, description).
COEFFICIENTS = {
    "u0": (2.0, "m/s", "speed of the coefficients"),
    "a11": (-1.2, "1/s", "heave damping at u0"),
    "a12": (0.6, "m/s/rad", "heave from pitch rate at u0"),
    "a21": (1.5, "rad/(m.s)", "pitch from heave at u0"),
    "a22": (-2.1, "1/s", "pitch damping at u0"),
    "b1": (-0.187, "m/s2/rad", "heave from the stern plane at u0"),
    "b2": (-1.215, "1/s2", "pitch from the stern plane at u0"),
    "k_theta": (0.7, "1/s2", "pitch restoring"),
    "g_b": (-0.05, "m/s2", "net buoyancy (negative: buoyant)"),
    "m_b": (0.02, "rad/s2", "net pitch moment"),
    "m_u": (40.0, "kg", "surge mass with added mass"),
    "X_uu": (10.0, "kg/m", "surge drag"),
    "k_prop": (1.72e-5, "N/rpm2", "propeller thrust"),
    "K_prop": (1.935e-8, "rad/s2/rpm2", "propeller roll torque"),
    "K_p": (1.0, "1/s", "roll damping"),
    "K_phi": (1.5, "1/s2", "roll restoring"),
    "N_delta": (-0.5, "1/s2", "yaw from the rudder at u0"),
    "T_delta": (0.1, "s", "fin time constant"),
    "T_n": (0.5, "s", "propeller time constant"),
    "delta_max": (math.radians(15.0), "rad", "maximum fin angle"),
    "n_max": (1525.0, "rpm", "maximum propeller speed"),
}
#: Nominal propeller speed: 2 m/s.
N_NOMINAL = 1525.0


def derivatives(state: np.ndarray, commands: np.ndarray, c: dict[str, float]) -> np.ndarray:
    """The state derivative: state = [eta (6), nu (6), u_actual (3)], commands = u_control (3)."""
    _, _, _, phi, theta, psi = state[:6]
    u, v, w, p, q, r = state[6:12]
    d_r, d_s, n = state[12:15]
    s = u / c["u0"]
    out = np.empty(15)
    out[0] = u * math.cos(theta) * math.cos(psi) + w * math.sin(theta) * math.cos(psi) - v * math.sin(psi)
    out[1] = u * math.cos(theta) * math.sin(psi) + v * math.cos(psi)
    out[2] = -u * math.sin(theta) + w * math.cos(theta) * math.cos(phi)
    out[3] = p
    out[4] = q * math.cos(phi) - r * math.sin(phi)
    out[5] = r * math.cos(phi) / math.cos(theta)
    out[6] = (c["k_prop"] * n * abs(n) - c["X_uu"] * u * abs(u)) / c["m_u"]
    out[7] = -v
    out[8] = s * (c["a11"] * w + c["a12"] * q) + s * s * c["b1"] * d_s + c["g_b"] * math.cos(theta) * math.cos(phi)
    out[9] = c["K_prop"] * n * abs(n) - c["K_p"] * p - c["K_phi"] * math.sin(phi)
    out[10] = s * (c["a21"] * w + c["a22"] * q) - c["k_theta"] * math.sin(theta) + s * s * c["b2"] * d_s + c["m_b"]
    out[11] = -r + s * s * c["N_delta"] * d_r
    limit = c["delta_max"]
    out[12] = (min(max(commands[0], -limit), limit) - d_r) / c["T_delta"]
    out[13] = (min(max(commands[1], -limit), limit) - d_s) / c["T_delta"]
    out[14] = (min(max(commands[2], -c["n_max"]), c["n_max"]) - n) / c["T_n"]
    return out


def coefficients(**changes: float) -> dict[str, float]:
    return {k: v[0] for k, v in COEFFICIENTS.items()} | changes


def trim_point(*, depth: float, n: float = N_NOMINAL, **changes: float) -> dict[str, float]:
    """The equilibrium at a depth, from the equations above (scipy's fsolve on the three
    conditions that do not separate: z' = w' = q' = 0 in w, theta and the stern plane)."""
    from scipy.optimize import fsolve

    c = coefficients(**changes)
    u = n * math.sqrt(c["k_prop"] / c["X_uu"])
    phi = math.asin(c["K_prop"] * n * abs(n) / c["K_phi"])
    s = u / c["u0"]

    def conditions(x: np.ndarray) -> list[float]:
        w, theta, d = x
        return [
            -u * math.sin(theta) + w * math.cos(theta) * math.cos(phi),
            s * c["a11"] * w + s * s * c["b1"] * d + c["g_b"] * math.cos(theta) * math.cos(phi),
            s * c["a21"] * w - c["k_theta"] * math.sin(theta) + s * s * c["b2"] * d + c["m_b"],
        ]

    w, theta, d = fsolve(conditions, [0.0, 0.0, 0.0], xtol=1e-14)
    return {"u": u, "w": float(w), "theta": float(theta), "phi": phi, "delta_s": float(d), "n": n, "z": depth}


def vertical_plane_model(point: dict[str, float], **changes: float) -> tuple[np.ndarray, np.ndarray]:
    """A and B of x = [w, q, theta, z], u = the stern plane applied, at an equilibrium (closed form)."""
    c = coefficients(**changes)
    u, w, theta, phi = point["u"], point["w"], point["theta"], point["phi"]
    s = u / c["u0"]
    A = np.array(
        [
            [s * c["a11"], s * c["a12"], -c["g_b"] * math.sin(theta) * math.cos(phi), 0.0],
            [s * c["a21"], s * c["a22"], -c["k_theta"] * math.cos(theta), 0.0],
            [0.0, math.cos(phi), 0.0, 0.0],
            [math.cos(theta) * math.cos(phi), 0.0, -u * math.cos(theta) - w * math.sin(theta) * math.cos(phi), 0.0],
        ]
    )
    B = np.array([[s * s * c["b1"]], [s * s * c["b2"]], [0.0], [0.0]])
    return A, B


class Remus100(Fmi2Slave):
    """6-DOF torpedo vehicle with Fossen's variable names."""

    author = "auv-cosim test suite"
    description = "REMUS 100-like 6-DOF vehicle with the names of Fossen's Python Vehicle Simulator, built with PythonFMU"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._v: dict[str, float] = {}

        def add(name: str, start: float, causality, variability, description: str) -> None:
            self._v[name] = float(start)
            self.register_variable(
                Real(
                    name,
                    causality=causality,
                    variability=variability,
                    description=description,
                    getter=lambda: self._v[name],
                    setter=lambda value: self._v.__setitem__(name, float(value)),
                )
            )

        inputs, outputs, parameters = Fmi2Causality.input, Fmi2Causality.output, Fmi2Causality.parameter
        continuous, fixed = Fmi2Variability.continuous, Fmi2Variability.fixed
        for i, what in enumerate(ACTUATORS):
            add(f"u_control[{i}]", N_NOMINAL if i == 2 else 0.0, inputs, continuous, f"{what} command")
        add("tau_wave[2]", 0.0, inputs, continuous, "wave heave force")
        add("tau_wave[4]", 0.0, inputs, continuous, "wave pitch moment")
        for i, what in enumerate(ETA):
            add(f"eta[{i}]", 0.0, outputs, continuous, what)
        for i, what in enumerate(NU):
            add(f"nu[{i}]", 0.0, outputs, continuous, what)
        for i, what in enumerate(ACTUATORS):
            add(f"u_actual[{i}]", 0.0, outputs, continuous, what if i == 2 else f"{what} angle")
        for i, what in enumerate(ETA):
            add(f"eta0[{i}]", 0.0, parameters, fixed, f"initial {what}")
        for i, what in enumerate(NU):
            add(f"nu0[{i}]", 2.0 if i == 0 else 0.0, parameters, fixed, f"initial {what}")
        for i, what in enumerate(ACTUATORS):
            add(f"u_actual0[{i}]", N_NOMINAL if i == 2 else 0.0, parameters, fixed, f"initial {what}" + ("" if i == 2 else " angle"))
        for name, (start, _, description) in COEFFICIENTS.items():
            add(name, start, parameters, fixed, description)
        add("mass", 30.48, parameters, fixed, "mass")
        add("max_step", 1e-3, parameters, fixed, "internal RK4 step")
        self._state = np.zeros(15)

    def _names(self) -> list[str]:
        return [f"eta[{i}]" for i in range(6)] + [f"nu[{i}]" for i in range(6)] + [f"u_actual[{i}]" for i in range(3)]

    def exit_initialization_mode(self):
        initial = [f"eta0[{i}]" for i in range(6)] + [f"nu0[{i}]" for i in range(6)] + [f"u_actual0[{i}]" for i in range(3)]
        self._state = np.array([self._v[name] for name in initial])
        self._write()

    def _write(self) -> None:
        for name, value in zip(self._names(), self._state):
            self._v[name] = float(value)

    def do_step(self, current_time: float, step_size: float) -> bool:
        c = {name: self._v[name] for name in COEFFICIENTS}
        # The outputs are the state: read back, so that a restored FMU state is the state.
        x = np.array([self._v[name] for name in self._names()])
        commands = np.array([self._v[f"u_control[{i}]"] for i in range(3)])
        substeps = max(1, math.ceil(step_size / self._v["max_step"] - 1e-9))
        h = step_size / substeps
        for _ in range(substeps):
            k1 = derivatives(x, commands, c)
            k2 = derivatives(x + h / 2 * k1, commands, c)
            k3 = derivatives(x + h / 2 * k2, commands, c)
            k4 = derivatives(x + h * k3, commands, c)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        self._state = x
        self._write()
        return True


#: The variable names, units and descriptions, for the model description (PythonFMU's Real takes no unit).
def units() -> dict[str, str]:
    table = {f"u_control[{i}]": ACTUATOR_UNITS[i] for i in range(3)}
    table |= {"tau_wave[2]": "N", "tau_wave[4]": "N.m"}
    for base in ("eta", "eta0"):
        table |= {f"{base}[{i}]": ETA_UNITS[i] for i in range(6)}
    for base in ("nu", "nu0"):
        table |= {f"{base}[{i}]": NU_UNITS[i] for i in range(6)}
    for base in ("u_actual", "u_actual0"):
        table |= {f"{base}[{i}]": ACTUATOR_UNITS[i] for i in range(3)}
    return table | {name: unit for name, (_, unit, _) in COEFFICIENTS.items()} | {"mass": "kg", "max_step": "s"}


def build_remus100(out_dir: Path, *, name: str = "Remus100") -> Path:
    """Build the vehicle with PythonFMU (with FMU state handling) into ``out_dir``, with its units."""
    from fmu_support import build_python_fmu
    from foreign_vehicle import write_units

    target = build_python_fmu(Path(__file__), out_dir, name=name, stem="remus100_model")
    write_units(target, units())
    return target
