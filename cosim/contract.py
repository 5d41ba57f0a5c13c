"""The plant contract: the names, causalities, units and order every plant FMU is driven by.

A plant is ``x' = A x + B delta_s + F`` in the vertical plane with the state
``x = [w, q, theta, z]`` (heave velocity, pitch rate, pitch angle, depth positive down); the wave
disturbance ``F = [F_w, F_q, F_theta, F_z]`` is added to each state derivative, so its channels
carry derivative units. A plant FMU that uses other names or units is mapped onto these in a
scenario's ``plant.map`` (``docs/contract.md``). Everything that needs a contract name, unit or
order imports it from here.
"""

from __future__ import annotations

from typing import Literal

Causality = Literal["input", "output", "parameter"]

#: Plant outputs: the state, in this order.
STATES: tuple[str, ...] = ("w", "q", "theta", "z")
#: Plant control input: the stern-plane (fin) angle.
FIN = "delta_s"
#: Plant disturbance inputs, one per state derivative, in state order.
DISTURBANCES: tuple[str, ...] = ("F_w", "F_q", "F_theta", "F_z")
#: Plant parameters that set the initial state, in state order.
INITIAL_STATES: tuple[str, ...] = ("w0", "q0", "theta0", "z0")

#: Every contract signal: name -> (causality, unit). Units are spelled as the FMUs declare them
#: in their modelDescription.xml (``m/s2``, not ``m/s^2``).
CONTRACT: dict[str, tuple[Causality, str]] = {
    "delta_s": ("input", "rad"),
    "F_w": ("input", "m/s2"),
    "F_q": ("input", "rad/s2"),
    "F_theta": ("input", "rad/s"),
    "F_z": ("input", "m/s"),
    "w": ("output", "m/s"),
    "q": ("output", "rad/s"),
    "theta": ("output", "rad"),
    "z": ("output", "m"),
    "w0": ("parameter", "m/s"),
    "q0": ("parameter", "rad/s"),
    "theta0": ("parameter", "rad"),
    "z0": ("parameter", "m"),
}

#: Unit of every contract signal and of the result file's ``time`` column.
UNITS: dict[str, str] = {"time": "s", **{name: unit for name, (_, unit) in CONTRACT.items()}}

#: States the WaveExosystem FMU can hold: two per wave component, so at most 16 components.
MAX_EXOSYSTEM_STATES = 32

#: The regulated output of the ``regulator`` controller: y = C x = z.
DEPTH_ROW: tuple[float, ...] = (0.0, 0.0, 0.0, 1.0)
