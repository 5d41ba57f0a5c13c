"""Wave loads in newtons for a plant that takes forces (``plant.disturbance_inputs: {INPUT: {load:
...}}``, cosim/waves/loads.py): the heave force on the REMUS hull is its mass matrix times the
accelerations the contract channels carry, the rows follow the hull given, units are checked."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.errors import InputError
from cosim.plant.coefficients import load_coefficients, mass_matrix
from cosim.scenario import validate
from cosim.sim.closed_loop import run_prepared
from cosim.sim.prepare import prepare
from cosim.waves.exosystem import GRAVITY
from cosim.waves.forces import RHO_SEAWATER, long_wave_gain_matrix
from cosim.waves.loads import VehicleLoads, heave_response, load_rows, remus_vehicle

FOSSEN = {"delta_s": "u_control[1]", "w": "nu[2]", "q": "nu[4]", "theta": "eta[4]", "z": "eta[2]"}
SEA = {
    "spectrum": {"type": "jonswap", "Hs": 2.0, "Tp": 8.0, "components": 8, "omega": [0.3, 2.5], "seed": 3, "force_model": "long_wave"},
    "depth": 10.0,
}


def test_on_the_remus_hull_the_heave_force_is_its_mass_matrix_times_the_channels():
    omega, attenuation = np.linspace(0.3, 2.5, 9), np.exp(-(np.linspace(0.3, 2.5, 9) ** 2) / GRAVITY * 10.0)
    gain = long_wave_gain_matrix(omega, attenuation)  # F = gain @ v: the contract's accelerations
    (row,) = load_rows({"force": "heave_force"}, remus_vehicle()).values()
    force = np.asarray(row) @ gain
    assert np.allclose(force, (mass_matrix(load_coefficients(None))[:2, :2] @ gain[:2])[0], rtol=1e-12, atol=0)
    c = load_coefficients(None)
    water = -(omega**2) * attenuation  # the water's vertical acceleration per unit elevation
    assert np.allclose(force, (c["B"] / GRAVITY - c["Z_wdot"]) * water, rtol=1e-12)  # (rho V - Z_wdot) a_z
    (moment,) = load_rows({"moment": "pitch_moment"}, remus_vehicle()).values()
    assert np.allclose(np.asarray(moment) @ gain, -c["M_wdot"] * water, rtol=1e-12)


def test_the_rows_follow_the_hull_and_the_inputs_unit():
    hull = VehicleLoads(volume=0.05, added_mass_heave=-60.0, added_mass_pitch=-2.5)
    rows = load_rows({"Z": "heave_force", "M": "pitch_moment"}, hull, factors={"Z": 1e-3})
    r_w = heave_response()
    assert rows["Z"] == pytest.approx([1e-3 * (RHO_SEAWATER * 0.05 + 60.0) / r_w, 0, 0, 0], rel=1e-14)
    assert rows["M"] == pytest.approx([2.5 / r_w, 0, 0, 0], rel=1e-14)


def _fossen(tmp_path, remus100_fmu, **plant):
    document = {
        "name": "loads",
        "time": {"start": 0.0, "stop": 2.0, "step": 0.01},
        "plant": {"fmu": str(remus100_fmu), "map": FOSSEN, **plant},
        "disturbance": SEA,
        "controller": {"type": "none"},
        "output": {"csv": "unused.csv"},
    }
    return prepare(validate(document, source="s.yaml", base_dir=tmp_path))


def test_a_plant_that_takes_forces_gets_the_loads_on_its_own_hull(tmp_path, remus100_fmu):
    loads = {"tau_wave[2]": {"load": "heave_force"}, "tau_wave[4]": {"load": "pitch_moment"}}
    vehicle = {"volume": 0.031, "added_mass_heave": -35.5, "added_mass_pitch": "mass"}  # a parameter by name
    prepared = _fossen(tmp_path, remus100_fmu, disturbance_inputs=loads, vehicle=vehicle)
    r_w = heave_response()
    matrix = prepared.plant_map.disturbance_matrix
    assert matrix["tau_wave[2]"] == pytest.approx([(RHO_SEAWATER * 0.031 + 35.5) / r_w, 0, 0, 0], rel=1e-14)
    assert matrix["tau_wave[4]"] == pytest.approx([-30.48 / r_w, 0, 0, 0], rel=1e-14)  # the FMU's "mass" start value
    record = run_prepared(prepared).metadata["wave"]["loads"]
    assert record["vehicle"]["from"] == {
        "volume": "plant.vehicle",
        "added_mass_heave": "plant.vehicle",
        "added_mass_pitch": f"{remus100_fmu.name}'s parameter mass",
    }


@pytest.mark.parametrize(
    "plant, message",
    [
        (
            {"disturbance_inputs": {"tau_wave[2]": [31.2, 0, 0, 0]}},
            r"plant\.disturbance_inputs\.tau_wave\[2\]: .*'s tau_wave\[2\] is a load in N, and the coefficients act on the wave "
            r"channels, which are accelerations; expected \{load: heave_force\}",
        ),
        (
            {"disturbance_inputs": {"tau_wave[2]": {"load": "pitch_moment"}}},
            r"plant\.disturbance_inputs\.tau_wave\[2\]: the pitch_moment is in N\.m, but .*'s tau_wave\[2\] is in N; expected an input in N\.m or kN\.m",
        ),
        (
            {"disturbance_inputs": {"tau_wave[2]": {"load": "heave_force"}}, "vehicle": {"volume": "volum"}},
            r"plant\.vehicle\.volume: .* has no numeric parameter 'volum'",
        ),
    ],
)
def test_loads_and_their_units_are_checked(tmp_path, remus100_fmu, plant, message):
    with pytest.raises(InputError, match=message):
        _fossen(tmp_path, remus100_fmu, **plant)


def test_a_load_needs_the_long_wave_model(tmp_path, remus100_fmu):
    document = {
        "name": "loads",
        "time": {"start": 0.0, "stop": 1.0, "step": 0.01},
        "plant": {"fmu": str(remus100_fmu), "map": FOSSEN, "disturbance_inputs": {"tau_wave[2]": {"load": "heave_force"}}},
        "disturbance": {"G": [[0, 1], [-1, 0]], "H": [[1, 0], [0, 0], [0, 0], [0, 0]], "xi0": [1, 0]},
        "controller": {"type": "none"},
        "output": {"csv": "unused.csv"},
    }
    with pytest.raises(InputError, match=r"a wave load in newtons comes from the water's motion.*force_model: long_wave"):
        prepare(validate(document, source="s.yaml", base_dir=tmp_path))
