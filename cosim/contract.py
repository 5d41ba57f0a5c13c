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
#: The depth command [m] (``reference``), a column of the result and an input of the controllers.
REFERENCE = "z_ref"
#: The fin angle the plant applies (after its own saturation, lag or rate limit), recorded when
#: the plant reports it: an output of this name, or ``plant.map.delta_s_applied``.
FIN_APPLIED = "delta_s_applied"
#: Prefixes of ``output.signals`` entries that record any variable of the plant or wave FMU.
FMU_SIGNAL_PREFIXES: tuple[str, ...] = ("plant.", "waves.")
#: Plant disturbance inputs, one per state derivative, in state order.
DISTURBANCES: tuple[str, ...] = ("F_w", "F_q", "F_theta", "F_z")
#: Plant parameters that set the initial state, in state order.
INITIAL_STATES: tuple[str, ...] = ("w0", "q0", "theta0", "z0")

#: Units of the states, in state order; an initial state has its state's unit.
STATE_UNITS: tuple[str, ...] = ("m/s", "rad/s", "rad", "m")
#: Units of the disturbances: each is added to a state derivative, so it carries the state's
#: unit per second (spelled as the FMUs declare them in modelDescription.xml: ``m/s2``).
DISTURBANCE_UNITS: tuple[str, ...] = ("m/s2", "rad/s2", "rad/s", "m/s")

#: Every contract signal: name -> (causality, unit), in the order inputs, outputs, parameters.
CONTRACT: dict[str, tuple[Causality, str]] = {
    FIN: ("input", "rad"),
    **{name: ("input", unit) for name, unit in zip(DISTURBANCES, DISTURBANCE_UNITS)},
    **{name: ("output", unit) for name, unit in zip(STATES, STATE_UNITS)},
    **{name: ("parameter", unit) for name, unit in zip(INITIAL_STATES, STATE_UNITS)},
}

#: Unit of every contract signal and of the result file's ``time`` column.
UNITS: dict[str, str] = {"time": "s", REFERENCE: "m", FIN_APPLIED: "rad", **{name: unit for name, (_, unit) in CONTRACT.items()}}

#: States a wave exosystem can have: two per wave component, so at most 512 components. The
#: dense WaveExosystem FMU holds 32 of them, the block-diagonal WaveBlocks FMU all
#: (:mod:`cosim.waves.wave_fmu`).
MAX_EXOSYSTEM_STATES = 1024

#: The regulated output of the ``regulator`` controller: y = C x = z.
DEPTH_ROW: tuple[float, ...] = (0.0, 0.0, 0.0, 1.0)


def exosystem_states(n: int) -> tuple[str, ...]:
    """The names of the exosystem's first ``n`` states, as the wave FMU and the result call them:
    ``xi[1]`` .. ``xi[n]``."""
    return tuple(f"xi[{i + 1}]" for i in range(n))


def estimates(n: int) -> tuple[str, ...]:
    """The names of the observer's estimate of the exosystem state: ``xi_hat[1]`` .. ``xi_hat[n]``."""
    return tuple(f"xi_hat[{i + 1}]" for i in range(n))
