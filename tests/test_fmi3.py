"""FMI 3.0 Co-Simulation: the project's FMUs built for both versions, and a foreign FMI 3.0 plant.

The FMI 2.0 and 3.0 builds share everything but the glue of the entry points, so the same run
must give the same bits; a plant exported with PythonFMU3 (foreign names, pitch in degrees,
pint's unit spellings) runs the paper scenario through a map and equals AuvLinear.
"""

from __future__ import annotations

import copy
import json
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu
from ssp_support import ssd_component, ssd_document

from cosim.cli import EXIT_BAD_INPUT, main
from cosim.plant.design_models import paper_model
from cosim.plant.inspect import describe_fmu, format_description
from cosim.plant.linearize import linearize_fmu
from cosim.scenario import validate
from cosim.sim.closed_loop import run_prepared
from cosim.sim.prepare import prepare

PAPER = {
    "name": "fmi3",
    "time": {"stop": 30.0, "step": 0.01},
    "plant": {"fmu": "AuvLinear", "parameters": {"theta0": 5.0}},
    "disturbance": {"G": [[0, 1], [-1, 0]], "H": [[1.1, 0], [0.8, 0], [1.3, 0], [1.5, 0]], "xi0": [1, 0]},
    "controller": {"type": "odrc", "alpha": 0.5, "observer": {"poles": [-2, -3]}},
}


def run(data: dict, tmp_path: Path):
    outcome = run_prepared(prepare(validate(copy.deepcopy(data), source="fmi3.yaml", base_dir=tmp_path)))
    assert outcome.result.status == "complete", outcome.result.reason
    return outcome


@pytest.mark.parametrize("name", ["AuvLinear", "AuvNonlinear", "WaveExosystem"])
def test_fmi3_builds_validate_and_declare_fmi3(fmi3_paths, name):
    path = fmi3_paths[name]
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    assert md.fmiVersion == "3.0" and md.coSimulation is not None and md.modelExchange is None
    independent = [v for v in md.modelVariables if v.causality == "independent"]
    assert [v.name for v in independent] == ["time"]
    with zipfile.ZipFile(path) as archive:
        names = set(archive.namelist())
    assert f"binaries/x86_64-linux/{name}.so" in names
    assert {"sources/buildDescription.xml", "sources/core.c", "sources/fmi3_glue.c", "sources/fmi3_stubs.c"} <= names
    assert "sources/fmi2_glue.c" not in names


@pytest.mark.parametrize(
    "name, outputs, start",
    [
        ("AuvLinear", ["w", "q", "theta", "z"], {"theta0": 5.0, "z0": 1.0}),
        ("AuvNonlinear", ["w", "q", "theta", "z", "delta_s_applied"], {"theta0": 0.3, "delta_s": 0.5}),
        ("WaveExosystem", ["F_w", "F_q", "F_theta", "F_z", "xi[1]", "xi[2]"], {"xi0[1]": 2.0}),
    ],
)
def test_fmi2_and_fmi3_builds_give_the_same_bits_in_fmpy(fmu_paths, fmi3_paths, name, outputs, start):
    results = [
        simulate_fmu(str(paths[name]), stop_time=5.0, output_interval=0.01, start_values=start, output=outputs)
        for paths in (fmu_paths, fmi3_paths)
    ]
    two, three = (np.array(r.tolist()) for r in results)
    assert two.shape == three.shape and two.shape[0] == 501
    assert np.array_equal(two, three)
    assert np.abs(two[-1, 1:]).max() > 0  # the run does something


def test_scenario_with_fmi3_fmus_equals_fmi2_bit_for_bit(fmi3_paths, tmp_path):
    ours = run(PAPER, tmp_path)
    data = copy.deepcopy(PAPER)
    data["plant"]["fmu"] = str(fmi3_paths["AuvLinear"])
    data["disturbance"]["fmu"] = str(fmi3_paths["WaveExosystem"])
    theirs = run(data, tmp_path)
    assert theirs.columns == ours.columns
    assert np.array_equal(theirs.result.data, ours.result.data)


def test_foreign_fmi3_plant_runs_the_paper_scenario_through_a_map(foreign_vehicle3_fmu, tmp_path):
    from foreign_vehicle3 import CONTRACT_MAP

    ours = run(PAPER, tmp_path)
    data = copy.deepcopy(PAPER)
    data["plant"] = {"fmu": str(foreign_vehicle3_fmu), "parameters": {"pitch_deg_0": float(np.degrees(5.0))}, "map": CONTRACT_MAP}
    theirs = run(data, tmp_path)
    assert theirs.columns == ours.columns
    scale = np.maximum(np.abs(ours.result.data).max(axis=0), 1.0)
    deviation = np.abs(theirs.result.data - ours.result.data).max(axis=0) / scale
    assert deviation.max() < 1e-9, dict(zip(ours.columns, deviation))
    assert theirs.metadata["plant_map"]["states"][2]["scale"] == pytest.approx(180.0 / np.pi)


def test_an_fmi3_plant_declaring_degrees_without_unit_in_the_map_is_refused(foreign_vehicle3_fmu, tmp_path, capsys):
    from foreign_vehicle3 import CONTRACT_MAP

    data = copy.deepcopy(PAPER)
    data["plant"] = {"fmu": str(foreign_vehicle3_fmu), "map": {**CONTRACT_MAP, "theta": "pitch_deg"}}
    path = tmp_path / "deg.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["validate", str(path)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "plant.map.theta: the FMU declares unit 'deg' for 'pitch_deg'" in err  # 'degree' read as deg


def test_linearize_an_fmi3_plant(fmi3_paths):
    lin = linearize_fmu(fmi3_paths["AuvLinear"])
    A, B = paper_model()
    assert np.abs(lin.A - A).max() < 1e-8 and np.abs(lin.B - B).max() < 1e-8
    assert lin.reinitialisation == "fmi3Reset" and lin.perturbation == "fmu-state"


def test_linearize_an_fmi3_plant_finds_its_initial_state_parameters_by_name(foreign_vehicle3_fmu):
    # No w0..z0 in the map: heave_velocity_0 etc. are found from the output names, Float64 as Real.
    from foreign_vehicle3 import CONTRACT_MAP, INITIAL_STATES

    name_map = {k: v for k, v in CONTRACT_MAP.items() if k not in ("w0", "q0", "theta0", "z0")}
    lin = linearize_fmu(foreign_vehicle3_fmu, name_map=name_map, use_fmu_state=False)
    A, B = paper_model()
    assert np.abs(lin.A - A).max() < 1e-6 and np.abs(lin.B - B).max() < 1e-6
    assert {k: v["name"] for k, v in lin.variables.items() if k.endswith("0")} == dict(zip(("w0", "q0", "theta0", "z0"), INITIAL_STATES))


def test_inspect_shows_the_flags_of_the_fmus_own_version(fmi3_paths, fmu_paths):
    three = describe_fmu(fmi3_paths["AuvLinear"])["capabilities"]["Co-Simulation"]
    two = describe_fmu(fmu_paths["AuvLinear"])["capabilities"]["Co-Simulation"]
    assert "hasEventMode" in three and "canInterpolateInputs" not in three
    assert "canInterpolateInputs" in two and "hasEventMode" not in two
    text = format_description(describe_fmu(fmi3_paths["AuvLinear"]))
    assert "FMUs only" not in text and "Co-Simulation" in text  # an FMI 3.0 FMU runs: no note says it cannot


def test_fmi1_fmus_are_refused_naming_the_version(tmp_path, capsys):
    # An FMI 1.0 model description is enough: the version is refused before anything else.
    fmu = tmp_path / "Old.fmu"
    with zipfile.ZipFile(fmu, "w") as archive:
        archive.writestr(
            "modelDescription.xml",
            '<?xml version="1.0"?><fmiModelDescription fmiVersion="1.0" modelName="Old" modelIdentifier="Old" '
            'guid="{0}" numberOfContinuousStates="0" numberOfEventIndicators="0"><ModelVariables/>'
            "<Implementation><CoSimulation_StandAlone><Capabilities/></CoSimulation_StandAlone></Implementation>"
            "</fmiModelDescription>",
        )
    data = copy.deepcopy(PAPER)
    data["plant"]["fmu"] = str(fmu)
    path = tmp_path / "old.yaml"
    path.write_text(json.dumps(data))
    assert main(["validate", str(path)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "plant.fmu" in err and "FMI 1.0 is not supported" in err and "Traceback" not in err


# ---------------------------------------------------------------------------- FMI 3.0 ports in SSP systems


def gearboxes(first: dict[str, str] | None = None, second: dict[str, str] | None = None, gear: tuple[str, str] = ("gear", "2")) -> str:
    """Two Gearbox3: first's gear bound (an ssv:Integer), its engaged driving second's gear."""
    first = first or {"engaged": "output", "speed": "output"}
    second = second or {"gear": "input Integer", "engaged": "output", "speed": "output"}
    name, value = gear
    kind = "Integer" if name == "gear" else "Real"
    components = [
        ssd_component("first", "Gearbox3.fmu", first, {name: (kind, value)}),
        ssd_component("second", "Gearbox3.fmu", second),
    ]
    return ssd_document("gearboxes", components, connections=[("first.engaged", "second.gear")])


def test_fmi3_enumeration_ports_run_in_an_ssp_system(zoo, tmp_path):
    """Set and got as Int64 (FMI 3.0), carried as numbers, as FMI 2.0 Enumerations are: first's
    gear is bound to 2, its engaged output follows it a step later and drives second's gear."""
    (tmp_path / "Gearbox3.fmu").write_bytes(zoo["Gearbox3"].read_bytes())
    ssd = tmp_path / "gearboxes.ssd"
    ssd.write_text(gearboxes())
    assert main(["run", str(ssd), "--step", "0.01", "-o", str(tmp_path / "gears.csv")]) == 0
    found = pd.read_csv(tmp_path / "gears.csv")
    k = np.arange(11)
    assert np.array_equal(found["first.engaged"], np.where(k == 0, 1, 2))  # the start value 1, then gear 2
    assert np.array_equal(found["second.gear"], found["first.engaged"])
    assert np.array_equal(found["second.engaged"], np.where(k <= 1, 1, 2))  # one step behind its input
    # speed' = gear: first's is 2 t; second's integrates first's engaged of each step, 1 then 2.
    assert np.allclose(found["first.speed"], 0.02 * k, rtol=0, atol=1e-15)
    assert np.allclose(found["second.speed"], np.where(k == 0, 0.0, 0.01 * (2 * k - 1)), rtol=0, atol=1e-15)


@pytest.mark.parametrize(
    "ssd, message",
    [
        (gearboxes(second={"gear": "input", "engaged": "output", "y": "output"}),
         "ssd:Component 'second': ssd:Connector 'y': 'y' of Gearbox3.fmu is an array (3); expected a scalar variable"),
        (gearboxes(second={"gear": "input", "u": "input"}), "ssd:Connector 'u': 'u' of Gearbox3.fmu is an array (3)"),
        (gearboxes(gear=("u", "1.0")), "ssd:Component 'first': parameter 'u': an array (3) of Gearbox3.fmu; expected a scalar variable"),
    ],
)  # fmt: skip
def test_fmi3_arrays_are_refused_at_the_check(zoo, tmp_path, capsys, ssd, message):
    (tmp_path / "Gearbox3.fmu").write_bytes(zoo["Gearbox3"].read_bytes())
    (tmp_path / "arrays.ssd").write_text(ssd)
    ssd = tmp_path / "arrays.ssd"
    assert main(["run", str(ssd), "--step", "0.01", "-o", str(tmp_path / "out" / "x.csv")]) == EXIT_BAD_INPUT
    error = capsys.readouterr().err
    assert message in error and "Traceback" not in error, error
    assert not (tmp_path / "out").exists()
