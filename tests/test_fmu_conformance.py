"""The built FMUs are FMI 2.0 Co-Simulation FMUs that other tools can use.

Checked: FMPy's validation and simulation, the archive layout (binary and sources, rebuildable
from its sources alone), the GUID and value references that the C code and modelDescription.xml
must agree on, the source hash that keys the build cache, independence of instances in one
process, and building into a chosen directory.
"""

from __future__ import annotations

import os
import re
import shutil
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from fmu_support import LogCapture, Slave

from cosim.fmu.build import build_fmu, model_guid, model_names, source_hash, sources_root
from cosim.fmu.model_table import load_model

MODELS = model_names()  # every model in fmus/, so that a new model is checked too
PAPER_A = np.array([[-1.040, 0.865, -0.020, 0.0], [6.000, -0.681, 0.708, 0.0], [0.0, 1.0, 0.0, 0.0], [1.0, 0.0, -2.0, 0.0]])
PAPER_B = np.array([-0.072, -0.722, 0.0, 0.0])


# ---------------------------------------------------------------------------- FMPy's own checks


def test_every_model_is_built(fmu_paths: dict[str, Path]) -> None:
    assert sorted(fmu_paths) == MODELS
    assert {"AuvLinear", "AuvNonlinear", "WaveExosystem"} <= set(MODELS)


@pytest.mark.parametrize("name", MODELS)
def test_validate_fmu_finds_no_problem(fmu_paths: dict[str, Path], name: str) -> None:
    assert validate_fmu(str(fmu_paths[name])) == []


def test_simulate_fmu_auv_linear_matches_expm(fmu_paths: dict[str, Path]) -> None:
    result = simulate_fmu(str(fmu_paths["AuvLinear"]), stop_time=2.0, output_interval=0.01, start_values={"theta0": 5.0, "delta_s": 0.1})
    assert np.array_equal(result["time"], np.arange(201) * 0.01)
    m = np.zeros((5, 5))
    m[:4, :4], m[:4, 4] = PAPER_A, PAPER_B
    expected = scipy.linalg.expm(m * 2.0) @ np.array([0.0, 0.0, 5.0, 0.0, 0.1])
    found = np.array([result[name][-1] for name in ("w", "q", "theta", "z")])
    assert result["theta"][0] == 5.0
    np.testing.assert_allclose(found, expected[:4], rtol=1e-10, atol=1e-12)


def test_simulate_fmu_wave_exosystem_is_a_sinusoid(fmu_paths: dict[str, Path]) -> None:
    result = simulate_fmu(str(fmu_paths["WaveExosystem"]), stop_time=3.0, output_interval=0.01)
    t = result["time"]
    np.testing.assert_allclose(result["xi[1]"], np.cos(t), atol=1e-12)
    np.testing.assert_allclose(result["xi[2]"], -np.sin(t), atol=1e-12)
    np.testing.assert_allclose(result["F_z"], 1.5 * np.cos(t), atol=1e-12)
    assert np.all(result["xi[3]"] == 0.0)


def test_simulate_fmu_auv_nonlinear_starts_from_its_parameters(fmu_paths: dict[str, Path]) -> None:
    result = simulate_fmu(str(fmu_paths["AuvNonlinear"]), stop_time=2.0, output_interval=0.01, start_values={"theta0": 0.1, "delta_s": 1.0})
    assert len(result) == 201
    assert result["theta"][0] == 0.1
    assert np.all(np.isfinite(result["z"]))
    assert np.all(result["delta_s_applied"] == 0.2374)  # the command beyond the fin limit is saturated
    assert result["q"][-1] != 0.0


# ---------------------------------------------------------------------------- the archive


@pytest.mark.parametrize("name", MODELS)
def test_archive_holds_binary_and_sources(fmu_paths: dict[str, Path], name: str) -> None:
    with zipfile.ZipFile(fmu_paths[name]) as archive:
        names = set(archive.namelist())
        md_text = archive.read("modelDescription.xml").decode()
    md = read_model_description(str(fmu_paths[name]))
    assert f"binaries/linux64/{name}.so" in names
    assert {"sources/model_vars.h", "sources/cosim_fmu.h", "sources/integrator.h"} <= names
    listed = set(re.findall(r'<File name="([^"]+)"', md_text))
    assert listed == {"core.c", "fmi2_glue.c", "integrator.c", "model.c", "model_table.c"}
    assert {f"sources/{f}" for f in listed} <= names
    assert md.fmiVersion == "2.0" and md.modelExchange is None
    assert md.coSimulation.modelIdentifier == name
    assert not any(n.startswith("sources/fmi2") and n.endswith(".h") for n in names)  # FMI headers come from fmpy


def test_fmu_rebuilds_from_its_sources_alone(fmu_paths: dict[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The sources/ of the FMU are complete: FMPy's generic source-FMU build makes a working binary."""
    from fmpy.build import build_platform_binary

    # FMPy calls "cmake" from PATH; the cmake wheel installs it beside the interpreter.
    monkeypatch.setenv("PATH", str(Path(sys.executable).parent) + os.pathsep + os.environ.get("PATH", ""))
    unzipdir = tmp_path / "AuvNonlinear"
    extract(str(fmu_paths["AuvNonlinear"]), unzipdir=str(unzipdir))
    shutil.rmtree(unzipdir / "binaries")
    (tmp_path / "build").mkdir()
    build_platform_binary(unzipdir.resolve(), build_dir=tmp_path / "build")
    assert (unzipdir / "binaries" / "linux64" / "AuvNonlinear.so").is_file()
    rebuilt = simulate_fmu(str(unzipdir), stop_time=0.5, output_interval=0.01, start_values={"theta0": 0.1})
    original = simulate_fmu(str(fmu_paths["AuvNonlinear"]), stop_time=0.5, output_interval=0.01, start_values={"theta0": 0.1})
    for name in ("w", "q", "theta", "z"):
        np.testing.assert_allclose(rebuilt[name], original[name], rtol=1e-14, atol=1e-15)


# ---------------------------------------------------------------------------- C and XML agree


def _header(fmu_path: Path) -> str:
    with zipfile.ZipFile(fmu_path) as archive:
        return archive.read("sources/model_vars.h").decode()


def _defines(header: str) -> dict[str, str]:
    return dict(re.findall(r"^#define (\w+) (.+)$", header, flags=re.MULTILINE))


@pytest.mark.parametrize("name", MODELS)
def test_guid_compiled_into_binary_equals_xml(fmu_paths: dict[str, Path], open_slave, name: str) -> None:
    md = read_model_description(str(fmu_paths[name]))
    assert _defines(_header(fmu_paths[name]))["MODEL_GUID"] == f'"{md.guid}"'
    wrong = "{00000000-0000-0000-0000-000000000000}"
    log = LogCapture()
    with pytest.raises(Exception, match="Failed to instantiate"):
        open_slave(name, guid=wrong, log=log)
    assert re.search(rf"expected GUID {re.escape(md.guid)} but was {re.escape(wrong)}", log.text())
    slave = open_slave(name, log=LogCapture())
    assert slave.fmu.component  # the right GUID is accepted by the same binary


@pytest.mark.parametrize("name", MODELS)
def test_value_references_and_starts_in_header_equal_xml(fmu_paths: dict[str, Path], name: str) -> None:
    header = _header(fmu_paths[name])
    defines = _defines(header)
    md = read_model_description(str(fmu_paths[name]))
    variables = md.modelVariables
    # Shapes of the arrays from their largest indices, to locate A[i,j] from VR_A in row-major order.
    shapes: dict[str, list[int]] = {}
    for v in variables:
        if "[" in v.name:
            base, index = v.name[:-1].split("[")
            idx = [int(i) for i in index.split(",")]
            shapes[base] = [max(a, b) for a, b in zip(shapes.get(base, [0] * len(idx)), idx)]
    for v in variables:
        base, offset = v.name, 0
        if "[" in v.name:
            base, index = v.name[:-1].split("[")
            offset = int(np.ravel_multi_index([int(i) - 1 for i in index.split(",")], shapes[base]))
        assert int(defines[f"VR_{base}"]) + offset == v.valueReference, v.name
    reals = [v for v in variables if v.type == "Real"]
    assert int(defines["N_VARS"]) == len(variables)
    assert int(defines["N_REAL"]) == len(reals)
    assert sorted(v.valueReference for v in variables) == list(range(len(variables)))
    # The C start values (REAL_START, indexed by value reference) are the XML start values.
    starts = re.findall(r"^    (\S+), /\* (.+) \*/$", header, flags=re.MULTILINE)
    assert [name for _, name in starts] == [v.name for v in sorted(reals, key=lambda v: v.valueReference)]
    for (value, _), v in zip(starts, sorted(reals, key=lambda v: v.valueReference)):
        assert float(value) == (float(v.start) if v.start is not None else 0.0), v.name
    # Capability flags agree.
    assert int(defines["CAN_INTERPOLATE_INPUTS"]) == int(md.coSimulation.canInterpolateInputs)
    assert int(defines["MAX_OUTPUT_DERIVATIVE_ORDER"]) == md.coSimulation.maxOutputDerivativeOrder
    inputs = [v.valueReference for v in variables if v.causality == "input"]
    assert re.search(r"INPUT_VRS\[\d+\] = \{" + ", ".join(map(str, inputs)) + r"\}", header) or not inputs


def test_paper_defaults_of_auv_linear(fmu_paths: dict[str, Path]) -> None:
    md_a = {
        v.name: float(v.start) for v in read_model_description(str(fmu_paths["AuvLinear"])).modelVariables if v.causality == "parameter"
    }
    found_a = np.array([[md_a[f"A[{i},{j}]"] for j in range(1, 5)] for i in range(1, 5)])
    found_b = np.array([md_a[f"B[{i},1]"] for i in range(1, 5)])
    assert np.array_equal(found_a, PAPER_A) and np.array_equal(found_b, PAPER_B)


# ---------------------------------------------------------------------------- hash and GUID


@pytest.fixture
def source_copy(tmp_path: Path) -> Path:
    root = tmp_path / "fmus"
    shutil.copytree(sources_root(), root)
    return root


def test_source_hash_is_independent_of_location(source_copy: Path, fmu_paths: dict[str, Path]) -> None:
    for name in MODELS:
        original = load_model(sources_root() / name)
        copied = load_model(source_copy / name)
        assert source_hash(copied, source_copy) == source_hash(original, sources_root())
        assert model_guid(copied, source_copy) == read_model_description(str(fmu_paths[name])).guid


@pytest.mark.parametrize("edited", ["AuvLinear/model.c", "AuvLinear/model.yaml", "common/fmi2_glue.c", "common/integrator.h"])
def test_editing_a_source_changes_hash_and_guid(source_copy: Path, edited: str) -> None:
    def keys() -> dict[str, tuple[str, str]]:
        specs = {name: load_model(source_copy / name) for name in MODELS}
        return {name: (source_hash(spec, source_copy), model_guid(spec, source_copy)) for name, spec in specs.items()}

    before = keys()
    path = source_copy / edited
    path.write_text(path.read_text() + ("\n# edited\n" if path.suffix == ".yaml" else "\n/* edited */\n"))
    after = keys()
    changed = {name for name in MODELS if before[name][0] != after[name][0]}
    assert changed == ({"AuvLinear"} if edited.startswith("AuvLinear") else set(MODELS))
    for name in changed:
        assert before[name][1] != after[name][1]
        assert re.fullmatch(r"\{[0-9a-f-]{36}\}", after[name][1])


# ---------------------------------------------------------------------------- instances


def _fmu_and_vr(slave: Slave) -> tuple[FMU2Slave, dict[str, int]]:
    """The FMU2Slave of a Slave and its value references by name, to drive it by value reference."""
    return slave.fmu, slave.vr


def _run_linear(slave: FMU2Slave, vr: dict[str, int], *, theta0: float, delta: float, steps: int, h: float = 0.01):
    slave.setupExperiment(startTime=0.0)
    slave.setReal([vr["theta0"]], [theta0])
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    slave.setReal([vr["delta_s"]], [delta])
    out = []
    for k in range(steps):
        slave.doStep(k * h, h)
        out.append(slave.getReal([vr["w"], vr["q"], vr["theta"], vr["z"]]))
    return np.array(out)


def test_instances_in_one_process_are_independent(open_slave) -> None:
    a, vr = _fmu_and_vr(open_slave("AuvLinear", instance="a"))
    b, _ = _fmu_and_vr(open_slave("AuvLinear", instance="b"))
    wave, vw = _fmu_and_vr(open_slave("WaveExosystem", instance="wave"))
    nonlinear, vn = _fmu_and_vr(open_slave("AuvNonlinear", instance="nonlinear"))
    for s in (a, b, wave, nonlinear):
        s.setupExperiment(startTime=0.0)
    a.setReal([vr["theta0"]], [5.0])
    b.setReal([vr["theta0"], vr["A[1,1]"]], [-2.0, -3.0])
    wave.setReal([vw["xi0[1]"]], [2.0])
    nonlinear.setReal([vn["theta0"]], [0.2])
    for s in (a, b, wave, nonlinear):
        s.enterInitializationMode()
        s.exitInitializationMode()
    a.setReal([vr["delta_s"]], [0.1])
    b.setReal([vr["delta_s"]], [-0.3])
    outputs = [vr["w"], vr["q"], vr["theta"], vr["z"]]
    ya, yb = [], []
    for k in range(50):  # interleaved steps
        for s in (a, wave, b, nonlinear):
            s.doStep(k * 0.01, 0.01)
        ya.append(a.getReal(outputs))
        yb.append(b.getReal(outputs))
    solo_a, _ = _fmu_and_vr(open_slave("AuvLinear", instance="solo"))
    assert np.array_equal(np.array(ya), _run_linear(solo_a, vr, theta0=5.0, delta=0.1, steps=50))
    m = np.zeros((5, 5))
    m[:4, :4], m[:4, 4] = PAPER_A, PAPER_B
    m[0, 0] = -3.0
    expected_b = scipy.linalg.expm(m * 0.5) @ np.array([0.0, 0.0, -2.0, 0.0, -0.3])
    np.testing.assert_allclose(yb[-1], expected_b[:4], rtol=1e-11, atol=1e-13)
    assert wave.getReal([vw["xi[1]"]])[0] == pytest.approx(2.0 * np.cos(0.5), abs=1e-13)


def test_outputs_are_defined_in_initialization_mode(open_slave) -> None:
    """Outputs are initial unknowns (FMI 2.0, initial="calculated"): a master may read them before exit."""
    plant, vr = _fmu_and_vr(open_slave("AuvLinear"))
    plant.setupExperiment(startTime=0.0)
    plant.enterInitializationMode()
    plant.setReal([vr["theta0"], vr["z0"]], [5.0, 1.5])
    assert plant.getReal([vr["w"], vr["theta"], vr["z"]]) == [0.0, 5.0, 1.5]
    wave, vw = _fmu_and_vr(open_slave("WaveExosystem"))
    wave.setupExperiment(startTime=0.0)
    wave.enterInitializationMode()
    wave.setReal([vw["xi0[1]"], vw["xi0[2]"]], [1.0, 2.0])
    wave.setReal([vw["H[1,2]"]], [0.5])
    assert wave.getReal([vw["F_w"], vw["F_q"], vw["xi[2]"]]) == [1.1 + 0.5 * 2.0, 0.8, 2.0]
    wave.exitInitializationMode()
    assert wave.getReal([vw["F_w"], vw["F_q"], vw["xi[2]"]]) == [1.1 + 0.5 * 2.0, 0.8, 2.0]


def test_fmi_version_and_platform(open_slave) -> None:
    slave = open_slave("WaveExosystem").fmu
    assert slave.fmi2GetVersion() == b"2.0"
    assert slave.fmi2GetTypesPlatform() == b"default"


# ---------------------------------------------------------------------------- building


def test_build_fmu_into_a_directory(tmp_path: Path, fmu_paths: dict[str, Path]) -> None:
    path = build_fmu("WaveExosystem", tmp_path / "out")
    assert path == tmp_path / "out" / "WaveExosystem.fmu"
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["WaveExosystem.fmu"]  # no partial file left
    assert validate_fmu(str(path)) == []
    assert read_model_description(str(path)).guid == read_model_description(str(fmu_paths["WaveExosystem"])).guid
    result = simulate_fmu(str(path), stop_time=1.0, output_interval=0.1)
    np.testing.assert_allclose(result["F_w"], 1.1 * np.cos(result["time"]), atol=1e-12)


def test_build_fmu_refuses_an_unknown_model(tmp_path: Path) -> None:
    from cosim.errors import BuildError

    with pytest.raises(BuildError, match=r"unknown FMU 'Submarine': expected one of \['AuvLinear', "):
        build_fmu("Submarine", tmp_path)
