r"""Wave loads in newtons for a plant that takes forces: the long-wave heave force and pitch moment
on the plant's own hull (``plant.disturbance_inputs: {INPUT: {load: heave_force}}``,
``docs/contract.md``).

With ``force_model: long_wave`` every wave channel is a multiple of the water's vertical
acceleration a_z along the hull (:func:`cosim.waves.forces.long_wave_gain_matrix`): the sea's
F_w = r_w a_z, with r_w the heave response of the design vehicle (REMUS, the coefficients the sea
is built with). On a vehicle of displaced volume V and added masses Z_wdot, M_wdot the same water
motion makes

.. math::

    Z_\text{wave} = (\rho V - Z_{\dot w})\, a_z \;[\mathrm{N}],\qquad
    M_\text{wave} = -M_{\dot w}\, a_z \;[\mathrm{N\,m}],

(the Froude-Krylov heave force with the added-mass reaction, and the added-mass moment: with the
acceleration uniform along the hull the pressure force has no arm), so each load is one row of
coefficients on [F_w, F_q, F_theta, F_z], ``[(rho V - Z_wdot) / r_w, 0, 0, 0]`` and
``[-M_wdot / r_w, 0, 0, 0]``, which the loop applies like any ``disturbance_inputs`` row. On the
REMUS vehicle itself the heave force is the first row of its mass matrix times [F_w, F_q]: the
accelerations the contract channels carry, multiplied back into a force.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim.errors import InputError
from cosim.plant.coefficients import LONG_WAVE_COEFFICIENTS, load_coefficients, mass_matrix
from cosim.waves.exosystem import GRAVITY
from cosim.waves.forces import RHO_SEAWATER

__all__ = ["LOADS", "LOAD_UNITS", "VEHICLE_KEYS", "VehicleLoads", "heave_response", "load_rows", "remus_vehicle"]

#: The loads a plant input can take, and their units.
LOAD_UNITS: dict[str, str] = {"heave_force": "N", "pitch_moment": "N.m"}
LOADS: tuple[str, ...] = tuple(LOAD_UNITS)
#: ``plant.vehicle`` keys: the hull's displaced volume [m^3] and added masses [kg], [kg m].
VEHICLE_KEYS: dict[str, str] = {"volume": "m3", "added_mass_heave": "kg", "added_mass_pitch": "kg.m"}


@dataclass(frozen=True)
class VehicleLoads:
    """What the long-wave loads need of a hull: its displaced volume V [m^3], Z_wdot [kg] (the
    heave added mass, negative) and M_wdot [kg m] (the pitch moment per heave acceleration)."""

    volume: float
    added_mass_heave: float
    added_mass_pitch: float

    def per_acceleration(self) -> dict[str, float]:
        """Each load per unit of the water's vertical acceleration a_z."""
        return {"heave_force": RHO_SEAWATER * self.volume - self.added_mass_heave, "pitch_moment": -self.added_mass_pitch}


def remus_vehicle(coefficients: Mapping[str, Any] | None = None) -> VehicleLoads:
    """The REMUS hull of the coefficient file (the package's by default): V = B / (rho g)."""
    c = load_coefficients(coefficients, required=LONG_WAVE_COEFFICIENTS)
    return VehicleLoads(c["B"] / (RHO_SEAWATER * GRAVITY), c["Z_wdot"], c["M_wdot"])


def heave_response(coefficients: Mapping[str, Any] | None = None) -> float:
    """r_w: the sea's F_w per unit a_z, the long-wave model's heave response of the design vehicle."""
    c = load_coefficients(coefficients, required=LONG_WAVE_COEFFICIENTS)
    vehicle = remus_vehicle(c)
    load = np.array([vehicle.per_acceleration()["heave_force"], 0.0])
    return float(np.linalg.solve(mass_matrix(c)[:2, :2], load)[0])


def load_rows(loads: Mapping[str, str], vehicle: VehicleLoads, *, factors: Mapping[str, float] | None = None) -> dict[str, list[float]]:
    """FMU input -> its row of coefficients on [F_w, F_q, F_theta, F_z] for the load it takes,
    times its unit's factor (``factors``: FMU value per N or N m, default 1).

    Raises
    ------
    InputError
        A load name that is not one of :data:`LOADS`.
    """
    per_acceleration = vehicle.per_acceleration()
    r_w = heave_response()
    rows = {}
    for name, load in loads.items():
        if load not in per_acceleration:
            raise InputError(f"plant.disturbance_inputs.{name}.load: expected one of {', '.join(LOADS)}, found {load!r}")
        factor = 1.0 if factors is None else float(factors.get(name, 1.0))
        rows[name] = [factor * per_acceleration[load] / r_w, 0.0, 0.0, 0.0]
    return rows
