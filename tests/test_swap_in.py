"""Plant swap-in: a vehicle FMU from another exporter runs the paper scenario through a YAML map."""

from __future__ import annotations

import copy
import math

import fmpy.fmi2
import numpy as np
import pytest
import yaml
from foreign_vehicle import CONTRACT_MAP

from cosim.cli import EXIT_BAD_INPUT, main
from cosim.errors import InputError
from cosim.scenario import validate
from cosim.sim.closed_loop import prepare, run_prepared

DEG = 180.0 / math.pi
PAPER = {
    "name": "swap",
    "time": {"stop": 30.0, "step": 0.01},
    "plant": {"fmu": "AuvLinear", "parameters": {"theta0": 5.0}},
    "disturbance": {"G": [[0, 1], [-1, 0]], "H": [[1.1, 0], [0.8, 0], [1.3, 0], [1.5, 0]], "xi0": [1, 0]},
    "controller": {"type": "odrc", "alpha": 0.5, "observer": {"poles": [-2, -3]}},
}


def foreign(data: dict, path) -> dict:
    data = copy.deepcopy(data)
    data["plant"] = {
        "fmu": str(path),
        # Start values are the FMU's own: its initial pitch is in degrees.
        "parameters": {"pitch_deg_0": 5.0 * DEG},
        "map": {**CONTRACT_MAP, "theta": {"name": "pitch_deg", "unit": "deg"}, "theta0": {"name": "pitch_deg_0", "unit": "deg"}},
    }
    return data


def run(data, tmp_path):
    scenario = validate(copy.deepcopy(data), source="swap.yaml", base_dir=tmp_path)
    outcome = run_prepared(prepare(scenario))
    assert outcome.result.status == "complete", outcome.result.reason
    return outcome


def test_foreign_vehicle_gives_the_same_trajectories_as_auv_linear(foreign_vehicle_fmu, tmp_path):
    ours = run(PAPER, tmp_path)
    theirs = run(foreign(PAPER, foreign_vehicle_fmu), tmp_path)
    assert theirs.columns == ours.columns  # contract names whatever the FMU calls them
    scale = np.abs(ours.result.data).max(axis=0)
    deviation = np.abs(theirs.result.data - ours.result.data).max(axis=0) / np.maximum(scale, 1.0)
    assert deviation.max() < 1e-6, dict(zip(ours.columns, deviation))
    theta = ours.columns.index("theta")
    assert theirs.result.data[0, theta] == pytest.approx(5.0, rel=1e-15)  # converted back to rad
    assert theirs.metadata["plant_map"]["states"][2] == {"contract": "theta", "name": "pitch_deg", "scale": DEG, "offset": 0.0}


def test_wave_channels_through_a_matrix_equal_the_direct_map(foreign_vehicle_fmu, tmp_path):
    direct = run(foreign(PAPER, foreign_vehicle_fmu), tmp_path)
    data = foreign(PAPER, foreign_vehicle_fmu)
    for channel in ("F_w", "F_q", "F_theta", "F_z"):
        del data["plant"]["map"][channel]
    data["plant"]["disturbance_inputs"] = {
        "heave_force_acc": [1, 0, 0, 0],
        "pitch_moment_acc": [0, 1, 0, 0],
        "pitch_rate_dist": [0, 0, 1, 0],
        "depth_rate_dist": [0, 0, 0, 1],
    }
    through_matrix = run(data, tmp_path)
    assert np.array_equal(through_matrix.result.data, direct.result.data)


def test_an_unconnected_channel_is_explicit_and_reported(tmp_path):
    data = copy.deepcopy(PAPER)
    data["plant"]["map"] = {"F_theta": None}
    outcome = run(data, tmp_path)
    assert any("F_theta is not connected" in w for w in outcome.metadata["warnings"])
    assert all(m["contract"] != "F_theta" for m in outcome.metadata["plant_map"]["disturbances"])


@pytest.mark.parametrize(
    "change, message",
    [
        (
            lambda m: m.update(z="depht"),
            r"plant\.map\.z: the FMU \S+ has no variable 'depht' \(closest: depth.*its outputs are depth, heave_velocity, pitch_deg, pitch_rate",
        ),
        (
            lambda m: m.update(theta="pitch_deg"),
            r"plant\.map\.theta: the FMU declares unit 'deg' for 'pitch_deg' but the contract expects 'rad'; "
            r"declare the conversion: theta: \{name: pitch_deg, unit: deg\}",
        ),
        (lambda m: m.update(w="fin_angle"), r"plant\.map\.w: 'fin_angle' must be a Real output but is a Real input"),
        (
            lambda m: m.update(delta_s={"name": "fin_angle", "unit": "deg"}),
            r"plant\.map\.delta_s: the map says unit 'deg' but the FMU declares 'rad'",
        ),
        (lambda m: m.update(fin="fin_angle"), r"plant\.map\.fin: not a contract name"),
    ],
)
def test_mapping_errors_are_clear_and_come_before_any_instantiation(foreign_vehicle_fmu, tmp_path, monkeypatch, capsys, change, message):
    def no_instances(*args, **kwargs):
        raise AssertionError("an FMU was instantiated before the map was checked")

    monkeypatch.setattr(fmpy.fmi2, "FMU2Slave", no_instances)
    data = foreign(PAPER, foreign_vehicle_fmu)
    change(data["plant"]["map"])
    path = tmp_path / "swap.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["validate", str(path)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert str(path) in err and "Traceback" not in err
    assert __import__("re").search(message, err), err


def test_unknown_plant_parameter_is_named_with_the_closest(foreign_vehicle_fmu, tmp_path):
    data = foreign(PAPER, foreign_vehicle_fmu)
    data["plant"]["parameters"]["pitch_deg0"] = 1.0
    with pytest.raises(InputError, match=r"plant\.parameters\.pitch_deg0: .* no variable 'pitch_deg0' \(closest: pitch_deg_0"):
        prepare(validate(data, source="swap.yaml", base_dir=tmp_path))


def test_design_model_linearised_from_the_foreign_fmu(foreign_vehicle_fmu, tmp_path):
    data = foreign(PAPER, foreign_vehicle_fmu)
    data["controller"]["design_model"] = {"model": "linearize"}
    prepared = prepare(validate(data, source="swap.yaml", base_dir=tmp_path))
    reference = prepare(validate(copy.deepcopy(PAPER), source="paper.yaml", base_dir=tmp_path))
    assert np.allclose(prepared.design.K, reference.design.K, rtol=1e-5, atol=1e-6)
    assert prepared.design_model["source"].startswith("linearised from the plant FMU")
