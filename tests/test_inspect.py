"""``cosim inspect``: what an FMU offers, checked against the model tables it was built from."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest
import yaml
from fmu_support import fmu_copy
from foreign_vehicle import UNITS, build_foreign_vehicle

from cosim.cli import main
from cosim.errors import InputError
from cosim.fmu.build import model_names, sources_root
from cosim.fmu.ref import find_fmu_file as resolve_fmu
from cosim.plant.inspect import describe_fmu, format_description


@pytest.fixture(scope="session")
def foreign_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_foreign_vehicle(tmp_path_factory.mktemp("inspect-foreign"))


def model_table(name: str) -> dict:
    """The hand-written variable table of a built-in FMU (fmus/<name>/model.yaml)."""
    return yaml.safe_load((sources_root() / name / "model.yaml").read_text())


def scalar_count(entry: dict) -> int:
    return math.prod(entry.get("shape", [1]))


@pytest.mark.parametrize("name", ["AuvLinear", "AuvNonlinear", "WaveExosystem"])
def test_description_agrees_with_the_model_table(name: str, fmu_paths: dict[str, Path]) -> None:
    table = model_table(name)
    d = describe_fmu(fmu_paths[name])
    assert d["fmiVersion"] == "2.0" and d["kinds"] == ["Co-Simulation"]
    assert d["modelIdentifiers"] == {"Co-Simulation": table["modelIdentifier"]}
    assert d["guid"].startswith("{") and d["generationTool"] == "auv-cosim fmu_build"
    flags = d["capabilities"]["Co-Simulation"]
    assert flags["canInterpolateInputs"] is table["canInterpolateInputs"]
    assert flags["maxOutputDerivativeOrder"] == table["maxOutputDerivativeOrder"]
    assert flags["canGetAndSetFMUstate"] is True and flags["canHandleVariableCommunicationStepSize"] is True
    assert d["defaultExperiment"] == {k: float(v) for k, v in table["defaultExperiment"].items()}
    assert len(d["variables"]) == sum(scalar_count(e) for e in table["variables"])
    by_name = {v["name"]: v for v in d["variables"]}
    for entry in table["variables"]:
        if "shape" in entry:
            continue
        v = by_name[entry["name"]]
        assert v["causality"] == entry["causality"]
        assert v["unit"] == entry.get("unit")
        if entry["causality"] in ("input", "parameter"):
            assert v["start"] == entry["start"]


@pytest.mark.parametrize("name", ["AuvLinear", "AuvNonlinear", "WaveExosystem"])
def test_text_lists_variables_with_units_and_the_capabilities(name: str, fmu_paths: dict[str, Path]) -> None:
    table = model_table(name)
    text = format_description(describe_fmu(fmu_paths[name]))
    starts = [i for i in (text.find("\nInputs ("), text.find("\nOutputs (")) if i >= 0]
    sections = text[min(starts) :]  # the variable tables, not the header or the units
    for entry in table["variables"]:
        label = re.escape(entry["name"]) + (r"\[" if "shape" in entry else " ")
        line = next((m.group(0) for m in re.finditer(rf"^  {label}.*$", sections, re.M)), None)
        assert line is not None, f"{entry['name']} missing from\n{text}"
        if entry.get("unit"):
            assert f" {entry['unit']} " in line
        assert entry["causality"] != "parameter" or "fixed" in line
    for flag in (
        "canHandleVariableCommunicationStepSize",
        "canGetAndSetFMUstate",
        "canSerializeFMUstate",
        "canInterpolateInputs",
        "canBeInstantiatedOnlyOncePerProcess",
    ):
        assert re.search(rf"^  {flag} +(true|false)$", text, re.M), flag
    assert re.search(rf"^  maxOutputDerivativeOrder +{table['maxOutputDerivativeOrder']}$", text, re.M)
    assert re.search(r"^  default experiment +startTime 0, stopTime 30, stepSize 0\.01$", text, re.M)
    assert re.search(rf"^  model identifier +{name} \(Co-Simulation\)$", text, re.M)


def test_arrays_are_collapsed(wave_fmu: Path) -> None:
    d = describe_fmu(wave_fmu)
    text = format_description(d)
    assert len(d["variables"]) > 1200
    assert len(text.splitlines()) < 80
    assert re.search(r"^  G\[1\.\.32,1\.\.32\] \(1024\) +Real +-1 \.\. 1, 2 nonzero +fixed", text, re.M)
    assert re.search(r"^  H\[1\.\.4,1\.\.32\] \(128\) +Real +0 \.\. 1\.5, 4 nonzero", text, re.M)
    assert re.search(r"^  xi0\[1\.\.32\] \(32\) ", text, re.M)
    assert re.search(r"^  xi\[1\.\.32\] \(32\) +Real +continuous", text, re.M)
    assert re.search(r"^  n +Integer +2 +fixed +0 +32 ", text, re.M)
    everything = format_description(d, all_variables=True)
    assert re.search(r"^  G\[32,32\] +Real +0 +fixed", everything, re.M)
    assert len(everything.splitlines()) > 1200


def test_a_sparse_array_says_how_many_of_its_range_are_there() -> None:
    variable = {
        "type": "Real",
        "causality": "parameter",
        "variability": "fixed",
        "unit": "m",
        "min": None,
        "max": None,
        "nominal": None,
        "initial": None,
        "description": "",
        "valueReference": 0,
    }
    names = ["K[1,1]", "K[1,3]", "K[2,2]"]
    d = describe_like(variables=[variable | {"name": n, "start": float(i)} for i, n in enumerate(names)])
    text = format_description(d)
    assert re.search(r"^  K\[1\.\.2,1\.\.3\] \(3 of 6\) +Real +m +0 \.\. 2, 2 nonzero", text, re.M)


def describe_like(**changes) -> dict:
    base = {
        "file": "X.fmu",
        "fmiVersion": "2.0",
        "modelName": "X",
        "description": None,
        "guid": "{0}",
        "generationTool": None,
        "generationDateAndTime": None,
        "author": None,
        "version": None,
        "license": None,
        "variableNamingConvention": "structured",
        "kinds": ["Co-Simulation"],
        "modelIdentifiers": {"Co-Simulation": "X"},
        "capabilities": {"Co-Simulation": {}},
        "platforms": [],
        "defaultExperiment": None,
        "units": [],
        "variables": [],
        "counts": {"parameter": 3},
    }
    return base | changes


def test_a_foreign_fmu_with_a_suggested_map(foreign_fmu: Path) -> None:
    d = describe_fmu(foreign_fmu)
    assert d["generationTool"].startswith("PythonFMU")
    assert {v["name"]: v["unit"] for v in d["variables"] if v["unit"]} == UNITS
    text = format_description(d)
    assert re.search(r"^  pitch_deg +Real +deg +continuous", text, re.M)
    assert re.search(r"^  theta +output +rad +- +map it; candidates: pitch_deg \[deg\]", text, re.M)
    suggested = text.split("Suggested plant.map")[1]
    mapping = yaml.safe_load("\n".join(suggested.splitlines()[1:]))["map"]
    assert mapping["theta"] == {"name": "pitch_deg", "unit": "deg"}
    assert mapping["delta_s"] == "fin_angle" and mapping["z0"] == "depth_0" and mapping["F_q"] == "pitch_moment_acc"


def test_contract_section_of_a_contract_plant(auv_linear_fmu: Path, wave_fmu: Path) -> None:
    assert "every contract name is present: plant.map can stay empty" in format_description(describe_fmu(auv_linear_fmu))
    assert "Plant contract" not in format_description(describe_fmu(wave_fmu))  # no inputs: not a plant


def test_resolve_fmu(tmp_path: Path, auv_linear_fmu: Path) -> None:
    assert resolve_fmu("AuvLinear") == auv_linear_fmu
    assert resolve_fmu(str(auv_linear_fmu)) == auv_linear_fmu
    with pytest.raises(InputError, match=r"no built-in FMU of that name: 'AuvNonLinear' \(closest: AuvNonlinear"):
        resolve_fmu("AuvNonLinear")
    with pytest.raises(InputError, match=r"FMU file not found: 'x/plant\.fmu'.*built-in FMUs: " + ", ".join(model_names())):
        resolve_fmu("x/plant.fmu")
    with pytest.raises(InputError, match="is a directory"):
        resolve_fmu(tmp_path)


# ---------------------------------------------------------------------------- the command


def test_cli_inspect(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["inspect", "AuvNonlinear"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"^  delta_max +Real +rad +0\.2374 +fixed +0 +fin limit \(13\.6 deg\)$", out, re.M)
    assert re.search(r"^  delta_s_applied +Real +rad +continuous", out, re.M)


def test_cli_inspect_json_and_all(wave_fmu: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["inspect", str(wave_fmu), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["counts"] == {"output": 36, "parameter": 1 + 32 * 32 + 4 * 32 + 32}
    assert main(["inspect", "WaveExosystem", "--all"]) == 0
    assert "H[4,32]" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "pattern"),
    [
        (["inspect", "nowhere.fmu"], r"FMU file not found: 'nowhere\.fmu'"),
        (["inspect", "WaveExosytem"], r"closest: WaveExosystem"),
        (["inspect", "TEXTFILE"], r"not a readable FMU"),
    ],
)
def test_cli_inspect_bad_input(argv: list[str], pattern: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = tmp_path / "notes.fmu"
    text.write_text("not a zip archive")
    argv = [str(text) if a == "TEXTFILE" else a for a in argv]
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith("error: ") and "Traceback" not in captured.err and captured.out == ""
    assert re.search(pattern, captured.err), captured.err


# ---------------------------------------------------------------------------- FMUs of other kinds and names


def test_platforms_are_named_as_the_fmus_own_version_names_them(fmi3_paths, auv_linear_fmu, tmp_path):
    import fmpy

    assert describe_fmu(auv_linear_fmu)["platforms"] == ["c-code", fmpy.platform]  # FMI 2.0: linux64
    other = fmu_copy(fmi3_paths["AuvLinear"], tmp_path / "two.fmu", extra={"binaries/aarch64-darwin/AuvLinear.dylib": b"\0"})
    assert describe_fmu(other)["platforms"] == ["c-code", "aarch64-darwin", fmpy.platform_tuple]  # FMI 3.0: x86_64-linux


def _renamed(text: str, old: str, new: str, unit: str) -> str:
    """A Real variable renamed and its unit changed (FMI 2.0: the unit is on the type element)."""
    start = text.index(f'name="{old}"')
    end = text.index("</ScalarVariable>", start)
    block = re.sub(r'unit="[^"]*"', f'unit="{unit}"', text[start:end].replace(f'name="{old}"', f'name="{new}"', 1))
    return text[:start] + block + text[end:]


def test_a_suggested_map_is_one_that_validate_accepts(auv_linear_fmu, tmp_path, capsys):
    """pitch [deg] converts to the contract's theta [rad]: suggested with its unit, and a scenario
    with the suggested map validates. wB [rad/s] cannot be w [m/s]: no such entry is suggested."""
    plant = fmu_copy(
        auv_linear_fmu, tmp_path / "other.fmu", description=lambda t: _renamed(_renamed(t, "theta", "pitch", "deg"), "z", "depth", "m")
    )
    text = format_description(describe_fmu(plant))
    mapping = yaml.safe_load("\n".join(text.split("Suggested plant.map")[1].splitlines()[1:]))["map"]
    assert mapping == {"theta": {"name": "pitch", "unit": "deg"}, "z": "depth"}
    scenario = tmp_path / "s.yaml"
    scenario.write_text(yaml.safe_dump({"name": "s", "time": {"stop": 1.0, "step": 0.01}, "plant": {"fmu": str(plant), "map": mapping}}))
    assert main(["validate", str(scenario)]) == 0, capsys.readouterr().err
    capsys.readouterr()
    wrong = fmu_copy(auv_linear_fmu, tmp_path / "wrong.fmu", description=lambda t: _renamed(t, "w", "wB", "rad/s"))
    text = format_description(describe_fmu(wrong))
    assert re.search(r"^  w +output +m/s +- +map it; candidates: wB \[rad/s\]", text, re.M)
    assert "Suggested plant.map" not in text and "plant.map can stay empty" not in text
    same_name = fmu_copy(auv_linear_fmu, tmp_path / "same.fmu", description=lambda t: _renamed(t, "w", "w", "rad/s"))
    text = format_description(describe_fmu(same_name))
    assert "same name, unit rad/s: no known conversion to m/s; give a scale" in text
    assert "Suggested plant.map" not in text and "plant.map can stay empty" not in text


def test_a_scheduled_execution_fmu_is_called_by_its_name(fmi3_paths, tmp_path, capsys):
    def scheduled(text: str) -> str:
        return re.sub(r"<CoSimulation\b[^>]*?(/?)>", r'<ScheduledExecution modelIdentifier="AuvLinear"\1>', text).replace(
            "</CoSimulation>", "</ScheduledExecution>"
        )

    plant = fmu_copy(fmi3_paths["AuvLinear"], tmp_path / "scheduled.fmu", description=scheduled)
    assert describe_fmu(plant)["kinds"] == ["Scheduled Execution"]
    scenario = tmp_path / "s.yaml"
    scenario.write_text(yaml.safe_dump({"name": "s", "time": {"stop": 1.0, "step": 0.01}, "plant": {"fmu": str(plant)}}))
    assert main(["validate", str(scenario)]) == 2
    error = capsys.readouterr().err
    assert "expected a Co-Simulation FMU but it supports only Scheduled Execution" in error and "Model Exchange" not in error


# ---------------------------------------------------------------------------- candidates by name, description and unit

#: The map of the vehicle with Fossen's names (tests/remus100_vehicle.py): what each variable is.
FOSSEN_MAP = {
    "delta_s": "u_control[1]",
    "w": "nu[2]",
    "q": "nu[4]",
    "theta": "eta[4]",
    "z": "eta[2]",
    "w0": "nu0[2]",
    "q0": "nu0[4]",
    "theta0": "eta0[4]",
    "z0": "eta0[2]",
}


def suggested_map(text: str) -> dict:
    return yaml.safe_load("\n".join(text.split("Suggested plant.map")[1].splitlines()[1:]))["map"]


def test_a_vehicle_with_fossens_names_is_mapped_by_its_descriptions(remus100_fmu: Path, tmp_path: Path, capsys) -> None:
    """Rudder and stern plane are both inputs in rad, surge, sway and heave outputs in m/s, roll,
    pitch and yaw in rad: only the descriptions tell them apart."""
    text = format_description(describe_fmu(remus100_fmu))
    assert suggested_map(text) == FOSSEN_MAP
    assert re.search(r"^    delta_s: u_control\[1\] +# stern plane command$", text, re.M)
    # The wave loads are in N and N m: candidates, never suggested as the contract's accelerations.
    assert re.search(r"^  F_w +input +m/s2 +- +map it; candidates: tau_wave\[2\] \[N\]$", text, re.M)
    # The suggestion validates and runs.
    scenario = tmp_path / "s.yaml"
    scenario.write_text(
        yaml.safe_dump(
            {
                "name": "fossen",
                "time": {"stop": 0.5, "step": 0.01},
                "plant": {"fmu": str(remus100_fmu), "map": suggested_map(text), "parameters": {"eta0[4]": 0.05}},
                "controller": {"type": "lqr"},
                "output": {"csv": str(tmp_path / "out.csv")},
            }
        )
    )
    assert main(["run", str(scenario)]) == 0, capsys.readouterr().err
    from cosim.sim.result_files import read_csv

    rows = read_csv(tmp_path / "out.csv")
    assert rows["theta"].iloc[0] == 0.05 and rows["delta_s"].abs().max() > 0.0


def test_candidates_are_ranked_with_the_other_axes_last(remus100_fmu: Path) -> None:
    from cosim.plant.candidates import rank_candidates

    variables = describe_fmu(remus100_fmu)["variables"]
    ranked = rank_candidates(variables, "delta_s")
    assert [c.name for c in ranked] == ["u_control[1]"]  # the rudder says "rudder", the propeller is in rpm
    assert '"stern plane"' in ranked[0].reasons
    theta = rank_candidates(variables, "theta")
    assert theta[0].name == "eta[4]" and all(c.name not in ("eta[3]", "eta[5]", "u_actual[1]") for c in theta)


def test_a_map_entry_is_written_as_yaml_reads_it() -> None:
    from cosim.plant.candidates import Candidate

    plain = Candidate("w", "nu[2]", "m/s", None, 5.0, True)
    assert plain.entry == "w: nu[2]"
    converted = Candidate("theta", "att[1]", "deg", None, 5.0, True)
    assert converted.entry == 'theta: {name: "att[1]", unit: deg}'
    assert yaml.safe_load(converted.entry) == {"theta": {"name": "att[1]", "unit": "deg"}}
    odd = Candidate("z", "depth: m", "m", None, 5.0, True)
    assert yaml.safe_load(odd.entry) == {"z": "depth: m"}
    assert Candidate("w", "wB", "rad/s", None, 5.0, False).entry is None
