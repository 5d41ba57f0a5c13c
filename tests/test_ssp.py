"""SSP 1.0: the exported closed loop is a valid system that libcosim and `cosim run` run alike, it is
the scenario's own loop, and `cosim run` runs SSP systems it did not write (docs/ssp.md)."""

from __future__ import annotations

import copy
import math
import re
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import fmpy.ssp
import numpy as np
import pandas as pd
import pytest
import scipy.linalg
from fmpy import simulate_fmu
from fmpy.ssp.ssd import read_ssd
from fmpy.validation import validate_fmu
from foreign_vehicle import CONTRACT_MAP
from lxml import etree
from ssp_support import CONTROLLER_VARIANTS, PAPER_CASE_1, run_in_libcosim, ssd_component, ssd_document, write_scenario

from cosim.cli import EXIT_BAD_INPUT, main
from cosim.fmu.ref import sha256_file
from cosim.scenario import load_scenario
from cosim.sim.closed_loop import run_scenario
from cosim.sim.prepare import prepare
from cosim.sim.result_files import read_csv
from cosim.ssp.export import export_study

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
NS = {
    "ssd": SSD,
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": SSV,
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
SCHEMAS = Path(fmpy.ssp.__file__).parent / "schema"
STATES = ["w", "q", "theta", "z"]
FORCES = ["F_w", "F_q", "F_theta", "F_z"]


def _ssd(archive: Path) -> bytes:
    with zipfile.ZipFile(archive) as opened:
        return opened.read("SystemStructure.ssd")


def _cosim_run(archive: Path, out: Path, *options: str) -> pd.DataFrame:
    assert main(["run", str(archive), "-o", str(out), *options]) == 0
    return read_csv(out)


def _unpacked(archive: Path, directory: Path) -> Path:
    with zipfile.ZipFile(archive) as opened:
        opened.extractall(directory)
    return directory / "SystemStructure.ssd"


# ---------------------------------------------------------------------------- the exported archive


def test_the_exported_ssd_is_valid_against_the_ssp_1_0_schemas(studies):
    """Checked with the standard's XSDs directly (lxml), the inline parameter sets against their own."""
    document = etree.fromstring(_ssd(studies["odrc-poles"].predict))
    ssd_schema = etree.XMLSchema(etree.parse(str(SCHEMAS / "SystemStructureDescription.xsd")))
    assert ssd_schema.validate(document), ssd_schema.error_log
    ssv_schema = etree.XMLSchema(etree.parse(str(SCHEMAS / "SystemStructureParameterValues.xsd")))
    parameter_sets = document.findall(".//ssv:ParameterSet", NS)
    assert len(parameter_sets) == 3
    for parameter_set in parameter_sets:
        assert ssv_schema.validate(etree.ElementTree(copy.deepcopy(parameter_set))), ssv_schema.error_log
    broken = copy.deepcopy(document)
    broken.find(".//ssd:Connector", NS).set("kind", "in")
    assert not ssd_schema.validate(broken)  # the check can fail


#: The SI base-unit exponents of the units the exported loop names, written out independently.
SI = {
    "m": {"m": "1"},
    "m/s": {"m": "1", "s": "-1"},
    "m/s2": {"m": "1", "s": "-2"},
    "rad": {"rad": "1"},
    "rad/s": {"rad": "1", "s": "-1"},
    "rad/s2": {"rad": "1", "s": "-2"},
}


def _declared_units(ssd: bytes) -> tuple[set[str], dict[str, dict[str, str]]]:
    """The units the SSD's connectors name, and its ssd:Units by name (BaseUnit attributes)."""
    root = ET.fromstring(ssd)
    named = {e.get("unit") for e in root.iter() if e.get("unit") is not None}
    declared = {u.get("name"): dict(u.find("ssc:BaseUnit", NS).attrib) for u in root.iterfind("ssd:Units/ssc:Unit", NS)}
    return named, declared


def test_the_exported_ssd_declares_every_unit_it_names(studies):
    """SSP 1.0.1 sections 4.5.1.1 and 5.1: a unit a connector names is declared in ssd:Units."""
    named, declared = _declared_units(_ssd(studies["odrc-poles"].predict))
    assert named == set(SI) and declared == SI


def test_the_archive_holds_the_three_fmus_and_the_scenarios_values(studies, fmu_paths):
    archive = studies["odrc-poles"].predict
    with zipfile.ZipFile(archive) as opened:
        names = set(opened.namelist())
        opened.extractall(archive.parent / "unpacked-layout")
    assert names == {"SystemStructure.ssd", "resources/plant.fmu", "resources/waves.fmu", "resources/controller.fmu"}
    resources = archive.parent / "unpacked-layout" / "resources"
    assert sha256_file(resources / "plant.fmu") == sha256_file(fmu_paths["AuvLinear"])
    assert sha256_file(resources / "waves.fmu") == sha256_file(fmu_paths["WaveExosystem"])
    root = ET.fromstring(_ssd(archive))  # the standard library's parser, by namespace
    components = {c.get("name"): c for c in root.iterfind("ssd:System/ssd:Elements/ssd:Component", NS)}
    assert {name: c.get("source") for name, c in components.items()} == {
        "plant": "resources/plant.fmu",
        "waves": "resources/waves.fmu",
        "controller": "resources/controller.fmu",
    }

    def bound(component: str) -> dict[str, tuple[str, str]]:
        parameters = components[component].iterfind(".//ssv:Parameter", NS)
        return {p.get("name"): (p[0].tag.rpartition("}")[2], p[0].get("value")) for p in parameters}

    assert bound("plant") == {"theta0": ("Real", "5.0")}
    waves = bound("waves")
    assert waves["n"] == ("Integer", "2") and waves["G[1,2]"] == ("Real", "1.0") and waves["G[2,1]"] == ("Real", "-1.0")
    assert waves["H[3,1]"] == ("Real", "1.3") and waves["xi0[1]"] == ("Real", "1.0")
    assert bound("controller")["predict"] == ("Integer", "1") and bound("controller")["x_hat0[3]"] == ("Real", "5.0")
    connections = {(c.get("startElement") + "." + c.get("startConnector"), c.get("endElement") + "." + c.get("endConnector"))
                   for c in root.iterfind(".//ssd:Connection", NS)}  # fmt: skip
    assert ("controller.delta_s", "plant.delta_s") in connections and ("plant.z", "controller.z") in connections
    assert {("waves." + f, "plant." + f) for f in FORCES} | {("waves." + f, "controller." + f) for f in FORCES} <= connections
    assert len(connections) == 13
    experiment = root.find("ssd:DefaultExperiment", NS)
    assert (experiment.get("startTime"), experiment.get("stopTime")) == ("0.0", "30.0")
    assert experiment.find(".//osp:FixedStepAlgorithm", NS).get("baseStepSize") == "0.01"
    # FMPy's own SSP reader (which validates with the SSP 1.0 schema) reads the same structure.
    system = read_ssd(str(archive)).system
    assert sorted(e.name for e in system.elements) == ["controller", "plant", "waves"] and len(system.connections) == 13


def test_the_exported_fmus_run_one_by_one_in_fmpy(studies, tmp_path):
    resources = _unpacked(studies["odrc-poles"].predict, tmp_path).parent / "resources"
    for name in ("plant", "waves", "controller"):
        assert validate_fmu(str(resources / f"{name}.fmu")) == [], name
    waves = simulate_fmu(str(resources / "waves.fmu"), stop_time=3.0, output_interval=0.01, output=["F_w"])
    assert np.allclose(waves["F_w"], 1.1 * np.cos(waves["time"]), atol=1e-12)  # xi' = G xi of case (1)
    plant = simulate_fmu(str(resources / "plant.fmu"), stop_time=1.0, output_interval=0.01, start_values={"z0": 2.0}, output=["z"])
    assert np.all(plant["z"] == 2.0)  # at rest, no input: the depth stays
    controller = simulate_fmu(str(resources / "controller.fmu"), stop_time=1.0, output_interval=0.01, output=["delta_s"])
    assert controller["delta_s"][0] == pytest.approx(-5.0 * -19.630701, rel=1e-6)  # -K x_hat0 with theta0 = 5


# ---------------------------------------------------------------------------- run elsewhere, run here


def test_libcosim_and_cosim_run_agree_over_the_paper_case(studies, tmp_path):
    """The done-when of the issue: the paper's case (1) exported, in libcosim and in `cosim run`, to 1e-9."""
    archive = studies["odrc-poles"].predict
    ours = _cosim_run(archive, tmp_path / "case1.csv")
    record = {"plant": STATES, "waves": FORCES + ["xi[1]", "xi[2]"], "controller": ["delta_s", "xi_hat[1]", "xi_hat[2]"]}
    theirs = run_in_libcosim(archive, 3000, record)
    assert len(ours) == 3001 and ours["time"].iloc[-1] == 30.0
    for instance, names in record.items():
        expected = ours[[f"{instance}.{n}" for n in names]].to_numpy()[1:]  # libcosim reports t_1 .. t_N
        scale = np.maximum(np.abs(expected).max(axis=0), 1.0)
        assert np.max(np.abs(theirs[instance] - expected) / scale) <= 1e-9, instance
    assert np.max(np.abs(ours["plant.theta"])) > 4.9  # the run moved: theta0 = 5 reached the plant


@pytest.mark.parametrize("variant", sorted(CONTROLLER_VARIANTS))
def test_the_exported_loop_is_the_scenarios_own_loop(studies, variant, tmp_path):
    """With the delay compensated and the plant equal to the design model, the exported loop in
    `cosim run` reproduces the scenario's Python-block loop to rounding; the observer's estimate is
    the same to the bit (one C function computes both)."""
    study = studies[variant]
    ours = _cosim_run(study.predict, tmp_path / f"{variant}.csv")
    own = run_scenario(load_scenario(study.scenario)).to_frame()
    assert len(ours) == len(own) == 3001
    for name in STATES + ["delta_s"]:
        expected = own[name].to_numpy()
        found = ours[f"{'controller' if name == 'delta_s' else 'plant'}.{name}"].to_numpy()
        assert np.max(np.abs(found - expected)) <= 1e-9 * max(1.0, np.max(np.abs(expected))), name
    if "xi_hat[1]" in own:
        assert np.array_equal(ours[["controller.xi_hat[1]", "controller.xi_hat[2]"]].to_numpy(), own[["xi_hat[1]", "xi_hat[2]"]].to_numpy())
    limit = CONTROLLER_VARIANTS[variant]["controller"].get("fin_limit")
    if limit:
        assert np.max(np.abs(ours["controller.delta_s"].to_numpy())) == limit  # the limit was reached, in both loops alike


def test_accepting_the_delay_keeps_the_depth_within_5_percent(studies, tmp_path):
    study = studies["odrc-poles"]
    delayed = _cosim_run(study.accept, tmp_path / "accept.csv")
    own = run_scenario(load_scenario(study.scenario)).to_frame()
    assert len(delayed) == len(own) == 3001
    z = own["z"].to_numpy()
    rms = math.sqrt(np.mean(z**2))
    difference = math.sqrt(np.mean((delayed["plant.z"].to_numpy() - z) ** 2))
    assert 1e-3 * rms < difference < 0.05 * rms  # a different loop, but within 5 % RMS
    # The measurement acts one step later: the first two commands are both computed from x(t_0).
    assert delayed["controller.delta_s"].iloc[1] != own["delta_s"].iloc[1]
    assert np.array_equal(delayed["controller.xi_hat[1]"], own["xi_hat[1]"])  # the estimate does not depend on the control


def test_a_plant_with_other_names_and_units_exports_through_linear_transformations(foreign_vehicle_fmu, tmp_path):
    document = copy.deepcopy(PAPER_CASE_1)
    document["name"] = "foreign-case1"
    document["plant"] = {
        "fmu": str(foreign_vehicle_fmu),
        "parameters": {"pitch_deg_0": math.degrees(5.0)},
        "map": {**CONTRACT_MAP, "theta": {"name": "pitch_deg", "unit": "deg"}, "theta0": {"name": "pitch_deg_0", "unit": "deg"}},
    }
    scenario = write_scenario(tmp_path, document)
    archive = export_study(prepare(load_scenario(scenario)), tmp_path / "foreign.ssp").path
    root = ET.fromstring(_ssd(archive))
    pitch = next(c for c in root.iterfind(".//ssd:Connection", NS) if c.get("startConnector") == "pitch_deg")
    assert float(pitch.find("ssc:LinearTransformation", NS).get("factor")) == pytest.approx(math.pi / 180, rel=1e-15)
    assert pitch.get("suppressUnitConversion") == "true"
    named, declared = _declared_units(_ssd(archive))
    assert named == set(SI) | {"deg"} and {k: v for k, v in declared.items() if k != "deg"} == SI
    assert declared["deg"]["rad"] == "1" and float(declared["deg"]["factor"]) == math.pi / 180  # as the FMU defines it
    ours = _cosim_run(archive, tmp_path / "foreign.csv")
    own = run_scenario(load_scenario(scenario)).to_frame()
    assert len(ours) == len(own) == 3001
    assert np.allclose(ours["plant.pitch_deg"], np.degrees(own["theta"]), rtol=1e-12, atol=1e-9)
    assert np.allclose(ours["controller.theta"], own["theta"], rtol=1e-12, atol=1e-12)  # converted on the way
    assert np.max(np.abs(ours["controller.delta_s"] - own["delta_s"])) <= 1e-9 * np.abs(own["delta_s"]).max()


def test_an_unpacked_ssd_runs_like_its_archive(studies, tmp_path):
    ssd = _unpacked(studies["odrc-poles"].predict, tmp_path / "unpacked")
    whole = _cosim_run(studies["odrc-poles"].predict, tmp_path / "whole.csv", "--stop", "2")
    unpacked = _cosim_run(ssd, tmp_path / "unpacked.csv", "--stop", "2")
    assert len(whole) == 201 and whole.equals(unpacked)
    metadata = pd.read_json(tmp_path / "unpacked.json", typ="series")
    assert metadata["status"] == "complete" and metadata["experiment"]["stop_from"] == "--stop"
    assert metadata["system"]["components"]["controller"]["model_name"] == "DepthController"


# ---------------------------------------------------------------------------- a system we did not write

TWO_MASSES = """<?xml version="1.0" encoding="UTF-8"?>
<!-- Written by hand: an FMI 2.0 and an FMI 3.0 FMU, a default namespace and other prefixes than
     ours, connections stated from the input's side, one carrying a linear transformation, one
     parameter set in its own file, no step size. -->
<SystemStructureDescription xmlns="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:c="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:v="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="TwoMasses">
  <System name="TwoMasses" description="m1 x1'' = -k1 x1 + k2 (x2 - x1), m2 x2'' = -k3 x2 + k2 (x1 - x2)">
    <Elements>
      <Component name="left" source="resources/SpringMass.fmu">
        <Connectors>
          <Connector name="u" kind="input"><c:Real/></Connector>
          <Connector name="x" kind="output"/>
          <Connector name="v" kind="output"><c:Real/></Connector>
          <Connector name="kc" kind="parameter"><c:Real/></Connector>
        </Connectors>
        <ParameterBindings>
          <ParameterBinding>
            <ParameterValues>
              <v:ParameterSet version="1.0" name="left">
                <v:Parameters>
                  <v:Parameter name="k"><v:Real value="K1"/></v:Parameter>
                  <v:Parameter name="kc"><v:Real value="K2"/></v:Parameter>
                  <v:Parameter name="v0"><v:Real value="1.0"/></v:Parameter>
                </v:Parameters>
              </v:ParameterSet>
            </ParameterValues>
          </ParameterBinding>
        </ParameterBindings>
      </Component>
      <Component name="right" type="application/x-fmu-sharedlibrary" source="resources/SpringMass3.fmu">
        <Connectors>
          <Connector name="u" kind="input"><c:Real/></Connector>
          <Connector name="x" kind="output"><c:Real/></Connector>
        </Connectors>
        <ParameterBindings><ParameterBinding source="right.ssv"/></ParameterBindings>
      </Component>
    </Elements>
    <Connections>
      <Connection startElement="right" startConnector="u" endElement="left" endConnector="x">
        <c:LinearTransformation factor="FACTOR" offset="OFFSET"/>
      </Connection>
      <Connection startElement="left" startConnector="u" endElement="right" endConnector="x"/>
    </Connections>
  </System>
  <DefaultExperiment startTime="0.0" stopTime="1.0"/>
</SystemStructureDescription>
"""
RIGHT_SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="right">
  <ssv:Parameters>
    <ssv:Parameter name="k"><ssv:Real value="K3"/></ssv:Parameter>
    <ssv:Parameter name="kc"><ssv:Real value="K2"/></ssv:Parameter>
    <ssv:Parameter name="x0"><ssv:Real value="1.0"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""
K1, K2, K3 = 2.0, 0.5, 1.5
FACTOR, OFFSET = 2.0, 0.25  # the right mass feels u = FACTOR x1 + OFFSET


@pytest.fixture
def two_masses(spring_mass_fmus, tmp_path) -> Path:
    """A hand-written SSP archive of two spring masses coupled both ways: FMI 2.0 (PythonFMU) on the
    left, FMI 3.0 (PythonFMU3) on the right."""
    fill = {"K1": repr(K1), "K2": repr(K2), "K3": repr(K3), "FACTOR": repr(FACTOR), "OFFSET": repr(OFFSET)}
    ssd, ssv = TWO_MASSES, RIGHT_SSV
    for key, value in fill.items():
        ssd, ssv = ssd.replace(f'"{key}"', f'"{value}"'), ssv.replace(f'"{key}"', f'"{value}"')
    archive = tmp_path / "two-masses.ssp"
    with zipfile.ZipFile(archive, "w") as opened:
        opened.writestr("SystemStructure.ssd", ssd)
        opened.writestr("right.ssv", ssv)
        opened.write(spring_mass_fmus[2], "resources/SpringMass.fmu")
        opened.write(spring_mass_fmus[3], "resources/SpringMass3.fmu")
    return archive


def _jacobi_reference(h: float, steps: int) -> np.ndarray:
    """Each mass over [t_k, t_k + h] with the other's position of t_k held: the closed form of a
    harmonic oscillator under a constant force, x = x_eq + (x - x_eq) cos(wt) + v sin(wt) / w."""
    masses = [(K1, 0.0, 1.0), (K3, 1.0, 0.0)]  # (k, x0, v0); m = 1, kc = K2
    state = np.array([[x0, v0] for _, x0, v0 in masses])
    rows = [state.ravel().copy()]
    for _ in range(steps):
        held = np.array([state[1, 0], FACTOR * state[0, 0] + OFFSET])  # the other's position at t_k
        for i, (k, _, _) in enumerate(masses):
            omega = math.sqrt(k + K2)
            equilibrium = K2 * held[i] / (k + K2)
            x, v = state[i]
            state[i] = (
                equilibrium + (x - equilibrium) * math.cos(omega * h) + v * math.sin(omega * h) / omega,
                -(x - equilibrium) * omega * math.sin(omega * h) + v * math.cos(omega * h),
            )
        rows.append(state.ravel().copy())
    return np.array(rows)  # columns x1, v1, x2, v2


def test_a_third_party_system_runs_through_cosim_run(two_masses, tmp_path):
    found = _cosim_run(two_masses, tmp_path / "two.csv", "--step", "0.001")
    assert list(found.columns) == ["time", "left.u", "left.x", "left.v", "left.kc", "right.u", "right.x"]
    metadata = pd.read_json(tmp_path / "two.json", typ="series")
    assert {name: c["fmi_version"] for name, c in metadata["system"]["components"].items()} == {"left": "2.0", "right": "3.0"}
    reference = _jacobi_reference(0.001, 1000)
    assert np.allclose(found[["left.x", "left.v", "right.x"]].to_numpy(), reference[:, [0, 1, 2]], rtol=0, atol=1e-12)
    assert np.array_equal(found["left.u"], found["right.x"]) and np.all(found["left.kc"] == K2)
    assert np.array_equal(found["right.u"], FACTOR * found["left.x"] + OFFSET)
    # Jacobi coupling with held inputs is first order in h: against the exact solution of the
    # coupled system (state x1, v1, x2, v2 and the constant 1), halving the step halves the error.
    coupled = np.zeros((5, 5))
    coupled[0, 1] = coupled[2, 3] = 1.0
    coupled[1, [0, 2]] = -(K1 + K2), K2
    coupled[3, [0, 2, 4]] = K2 * FACTOR, -(K3 + K2), K2 * OFFSET
    exact = scipy.linalg.expm(coupled * 1.0) @ np.array([0.0, 1.0, 1.0, 0.0, 1.0])
    coarse = _cosim_run(two_masses, tmp_path / "coarse.csv", "--step", "0.002")
    errors = [abs(frame["left.x"].iloc[-1] - exact[0]) for frame in (coarse, found)]
    assert errors[1] < 2e-3 and errors[0] / errors[1] == pytest.approx(2.0, rel=0.05)


# ---------------------------------------------------------------------------- bad input


def _variant(ssd: Path, old: str, new: str, name: str) -> Path:
    text = ssd.read_text()
    assert old in text, old
    path = ssd.with_name(name)
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize(
    "old, new, message",
    [
        ('endElement="plant"', 'endElement="plnat"', r"line \d+: ssd:Connection controller\.delta_s -> plnat\.delta_s: no component 'plnat' \(closest: plant\)"),
        ('name="theta0"', 'name="theta_0"', r"ssd:Component 'plant': parameter 'theta_0': plant\.fmu has no variable of that name \(closest: theta0"),
        ('<ssd:Connector name="z" kind="output">', '<ssd:Connector name="depth" kind="output">', r"ssd:Connector 'depth': plant\.fmu has no variable"),
        ('source="resources/plant.fmu"', 'source="resources/missing.fmu"', r"ssd:Component 'plant': FMU 'resources/missing\.fmu' not found"),
        ('kind="input"', 'kind="in"', r"line \d+: Element 'ssd:Connector', attribute 'kind': .*'in' is not an element of the set"),
        ('<ssd:Elements>', '<ssd:Elements><ssd:System name="inner"/>', r"ssd:System 'inner': nested systems and signal dictionaries are not supported"),
        ('<ssc:Real/>', '<ssc:String/>', r"ssc:String connectors are not supported"),
        ('endConnector="F_w"/>', 'endConnector="F_w"><ssc:BooleanMappingTransformation><ssc:MapEntry source="true" target="false"/></ssc:BooleanMappingTransformation></ssd:Connection>',
         r"ssc:BooleanMappingTransformation is not supported"),
        ('startElement="plant" startConnector="z" endElement="controller"', 'startElement="plant" startConnector="w" endElement="controller"',
         r"ssd:Connection plant\.w -> controller\.z: unit 'm/s' to unit 'm': unit conversion is not supported"),
        ('startElement="waves" startConnector="F_q" endElement="controller" endConnector="F_q"',
         'startElement="waves" startConnector="F_w" endElement="controller" endConnector="F_w"',
         r"ssd:Connection waves\.F_w -> controller\.F_w: input controller\.F_w is already driven by waves\.F_w"),
        ('<ssd:Component name="waves"', '<ssd:Component name="waves" implementation="ModelExchange"', r"implementation 'ModelExchange' is not supported"),
        # xs:double admits NaN and INF, which no factor, offset, start value or time can be.
        ('endConnector="F_w"/>', 'endConnector="F_w"><ssc:LinearTransformation factor="NaN"/></ssd:Connection>',
         r"ssd:Connection waves\.F_w -> plant\.F_w: ssc:LinearTransformation: factor 'NaN': expected a finite number"),
        ('endConnector="F_w"/>', 'endConnector="F_w"><ssc:LinearTransformation offset="INF"/></ssd:Connection>',
         r"ssc:LinearTransformation: offset 'INF': expected a finite number"),
        ('<ssv:Real value="5.0"/>', '<ssv:Real value="NaN"/>', r"ssv:Parameter 'theta0': ssv:Real: value 'NaN': expected a finite number"),
        ('stopTime="30.0"', 'stopTime="INF"', r"ssd:DefaultExperiment: stopTime 'INF': expected a finite number"),
        ('baseStepSize="0.01"', 'baseStepSize="-INF"', r"osp:FixedStepAlgorithm: baseStepSize '-INF': expected a finite number"),
    ],
)  # fmt: skip
def test_bad_or_unsupported_ssp_content_is_refused_naming_the_element(studies, tmp_path, capsys, old, new, message):
    ssd = _variant(_unpacked(studies["odrc-poles"].predict, tmp_path), old, new, "broken.ssd")
    assert main(["run", str(ssd), "-o", str(tmp_path / "out" / "broken.csv")]) == EXIT_BAD_INPUT
    error = capsys.readouterr().err
    assert str(ssd) in error and re.search(message, error), error
    assert not (tmp_path / "out").exists()  # nothing written


def test_an_ssp_archive_gets_the_checks_of_an_fmu_archive_before_anything_is_extracted(studies, tmp_path, capsys, monkeypatch):
    # A link entry, and an entry declaring more than the limit uncompressed (a zip bomb), beside a
    # good SystemStructure.ssd: refused, exit 2, nothing extracted, nothing written.
    import struct

    from cosim.fmu.archive import MAX_EXTRACTED_BYTES

    monkeypatch.setattr("tempfile.tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    with zipfile.ZipFile(studies["lqr"].predict) as good:
        members = {name: good.read(name) for name in good.namelist()}
    link = zipfile.ZipInfo("resources/link")
    link.external_attr = 0o120777 << 16  # S_IFLNK
    with zipfile.ZipFile(tmp_path / "link.ssp", "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
        archive.writestr(link, "/etc/passwd")
    with zipfile.ZipFile(tmp_path / "bomb.ssp", "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
        archive.writestr("resources/zeros.bin", bytes(1024))
    data = bytearray((tmp_path / "bomb.ssp").read_bytes())
    struct.pack_into("<I", data, data.rfind(b"PK\x01\x02") + 24, MAX_EXTRACTED_BYTES)
    (tmp_path / "bomb.ssp").write_bytes(bytes(data))
    for name, problem in (("link.ssp", "entry 'resources/link' is a symbolic link"), ("bomb.ssp", "a zip bomb?")):
        assert main(["run", str(tmp_path / name), "-o", str(tmp_path / "out" / "x.csv")]) == EXIT_BAD_INPUT
        error = capsys.readouterr().err
        assert f"{tmp_path / name}: " in error and problem in error and "Traceback" not in error, error
    assert list((tmp_path / "tmp").iterdir()) == [] and not (tmp_path / "out").exists()


def test_a_system_without_step_or_stop_needs_the_options(studies, tmp_path, capsys):
    ssd = _unpacked(studies["odrc-poles"].predict, tmp_path)
    text = ssd.read_text()
    start = text.index("<ssd:DefaultExperiment")
    bare = ssd.with_name("bare.ssd")
    bare.write_text(text[:start] + "</ssd:SystemStructureDescription>\n")
    assert main(["run", str(bare)]) == EXIT_BAD_INPUT
    error = capsys.readouterr().err
    assert "ssd:DefaultExperiment has no stopTime; give one with --stop T" in error and "no step size: give one with --step H" in error
    assert main(["run", str(bare), "--stop", "0.105", "--step", "0.01"]) == EXIT_BAD_INPUT
    assert "multiple of step" in capsys.readouterr().err
    assert main(["run", str(bare), "--stop", "0.1", "--step", "0.01", "-o", str(tmp_path / "bare.csv")]) == 0
    assert len(read_csv(tmp_path / "bare.csv")) == 11


def test_scenarios_and_systems_do_not_mix(studies, tmp_path, capsys):
    scenario = studies["lqr"].scenario
    assert main(["run", str(scenario), str(studies["lqr"].predict)]) == EXIT_BAD_INPUT
    assert "give scenario files or SSP systems (.ssp, .ssd), not both" in capsys.readouterr().err
    assert main(["run", str(scenario), "--stop", "1"]) == EXIT_BAD_INPUT
    assert "--stop: for SSP systems (.ssp, .ssd) only" in capsys.readouterr().err


def test_a_run_that_cannot_complete_is_exit_1_with_its_rows(studies, tmp_path, capsys):
    """The controller is discretised for h = 0.01 s: another step is a run that starts and fails."""
    out = tmp_path / "other-step.csv"
    assert main(["run", str(studies["odrc-poles"].predict), "-o", str(out), "--step", "0.02"]) == 1
    assert "discretised for communicationStepSize = 0.01" in capsys.readouterr().err
    assert not out.exists() and len(read_csv(tmp_path / "other-step.incomplete.csv")) == 1


@pytest.mark.parametrize(
    "source, problem",
    [
        ("../../elsewhere/AuvLinear.fmu", "points outside"),
        ("ELSEWHERE", "an absolute path"),
        ("file://ELSEWHERE", "a URI with scheme 'file'"),
        ("https://example.invalid/AuvLinear.fmu", "a URI with scheme 'https'"),
    ],
)
def test_a_component_source_outside_the_archive_is_refused(studies, tmp_path, capsys, monkeypatch, source, problem):
    """An FMU that lies beside the archive, reached by '..', an absolute path or a URI, is never
    loaded: the system is refused (exit 2) before any FMU is read, and nothing is written."""
    elsewhere = tmp_path / "elsewhere" / "AuvLinear.fmu"
    elsewhere.parent.mkdir()
    with zipfile.ZipFile(studies["lqr"].predict) as good:
        members = {name: good.read(name) for name in good.namelist()}
    elsewhere.write_bytes(members["resources/plant.fmu"])
    source = source.replace("ELSEWHERE", str(elsewhere))
    ssd = members["SystemStructure.ssd"].decode().replace('source="resources/plant.fmu"', f'source="{source}"')
    # The archive is extracted into tmp/cosim-ssp-*/, from where ../../elsewhere is the FMU above.
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    archive = tmp_path / "outside.ssp"
    with zipfile.ZipFile(archive, "w") as opened:
        for name, data in members.items():
            opened.writestr(name, ssd if name == "SystemStructure.ssd" else data)
    bare = tmp_path / "a" / "b" / "SystemStructure.ssd"  # ../../elsewhere is the FMU from here too
    bare.parent.mkdir(parents=True)
    bare.write_text(ssd)
    for system in (archive, bare):
        assert main(["run", str(system), "-o", str(tmp_path / "out" / "x.csv")]) == EXIT_BAD_INPUT
        error = capsys.readouterr().err
        inside = "inside the archive" if system == archive else "inside the SSD's folder"
        assert f"ssd:Component 'plant' source {source!r}: {problem}" in error and inside in error, error
        assert "Traceback" not in error
    assert not (tmp_path / "out").exists()


def test_a_source_that_leaves_the_folder_through_a_link_is_refused(studies, tmp_path, capsys):
    ssd = _unpacked(studies["lqr"].predict, tmp_path / "unpacked")
    outside = tmp_path / "outside"
    (ssd.parent / "resources").rename(outside)
    (ssd.parent / "resources").symlink_to(outside)
    assert main(["run", str(ssd), "-o", str(tmp_path / "out" / "x.csv")]) == EXIT_BAD_INPUT
    error = capsys.readouterr().err
    assert "source 'resources/plant.fmu': points outside" in error, error
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "declaration, use, problem",
    [
        ('<!DOCTYPE x [<!ENTITY secret SYSTEM "file://SECRET">]>', "&secret;", "declaring the entity 'secret' (SYSTEM 'file://SECRET')"),
        ('<!DOCTYPE x [<!ENTITY inner "plant">]>', "&inner;", "declaring the entity 'inner'"),
        ('<!DOCTYPE x SYSTEM "https://example.invalid/ssd.dtd">', "", "referring to 'https://example.invalid/ssd.dtd'"),
    ],
)
def test_a_document_type_declaration_is_refused_and_its_entities_never_opened(studies, tmp_path, capsys, declaration, use, problem):
    """An entity in element content once gave lxml's 'Internal error in XML Schema validation'
    traceback; in an attribute, the parser's own error. Either way the file is never opened."""
    secret = tmp_path / "secret.txt"
    secret.write_text("not for the SSD\n")
    ssd = _unpacked(studies["lqr"].predict, tmp_path)
    text = ssd.read_text().replace("?>", "?>\n" + declaration.replace("SECRET", str(secret)), 1)
    ssd.write_text(text.replace("<ssd:Elements>", f"<ssd:Elements>{use}", 1))
    assert main(["run", str(ssd), "-o", str(tmp_path / "out" / "x.csv")]) == EXIT_BAD_INPUT
    error = capsys.readouterr().err
    assert f"{ssd}: a document type declaration (<!DOCTYPE>) " in error and problem.replace("SECRET", str(secret)) in error, error
    assert "Traceback" not in error and not (tmp_path / "out").exists()


SET_ONCE = ssd_document(
    "set-once",
    [
        ssd_component("bound", "SetOnce.fmu", {"charge": "input Real", "y": "output", "sets": "output"}, {"charge": ("Real", "3.0")}),
        ssd_component("default", "SetOnce.fmu", {"charge": "input", "y": "output"}),
    ],
)


def test_unconnected_inputs_get_their_start_value_before_initialisation_and_never_again(zoo, tmp_path):
    """SetOnce consumes its input's start value at initialisation and answers fmi2Fatal to a set
    during the run (as crane-fmu's MobileCrane): libcosim and FMPy never set an unconnected
    input during the run, and neither does cosim run. Its column is the start value, bound or
    the FMU's own."""
    (tmp_path / "SetOnce.fmu").write_bytes(zoo["SetOnce"].read_bytes())
    ssd = tmp_path / "set-once.ssd"
    ssd.write_text(SET_ONCE)
    assert main(["run", str(ssd), "--step", "0.01", "-o", str(tmp_path / "once.csv")]) == 0
    found = read_csv(tmp_path / "once.csv")
    assert list(found.columns) == ["time", "bound.charge", "bound.y", "bound.sets", "default.charge", "default.y"]
    assert np.all(found["bound.sets"] == 0)  # never set during the run
    assert np.all(found["bound.charge"] == 3.0) and np.all(found["default.charge"] == 2.0)
    assert np.allclose(found["bound.y"], 3.0 * found["time"], rtol=0, atol=1e-14)  # y' = charge, from the bound value
    assert np.allclose(found["default.y"], 2.0 * found["time"], rtol=0, atol=1e-14)
    warnings = pd.read_json(tmp_path / "once.json", typ="series")["warnings"]
    assert "input bound.charge is not connected: it keeps its start value 3, set before initialisation" in warnings
    assert "input default.charge is not connected: it keeps its start value 2, set before initialisation" in warnings


def probe(annotations: str = "") -> str:
    return ssd_document("probe", [ssd_component("probe", "ToleranceProbe.fmu", {"tolerance_seen": "output"})], annotations=annotations)


#: As OMSimulator writes it on the system (its FixedStepMaster, or a solver element).
OMS_TOLERANCE = """<ssd:Annotations><ssc:Annotation type="org.openmodelica"><oms:Annotations><oms:SimulationInformation>
      <oms:FixedStepMaster description="oms-ma" stepSize="0.100000" absoluteTolerance="0.000100" relativeTolerance="TOL"/>
    </oms:SimulationInformation></oms:Annotations></ssc:Annotation></ssd:Annotations>"""


@pytest.mark.parametrize(
    "annotation, options, seen, source",
    [
        ("", [], 1e-7, "each FMU's DefaultExperiment tolerance (system.components.*.tolerance)"),
        (OMS_TOLERANCE.replace("TOL", "1e-05"), [], 1e-5, "ssc:Annotation org.openmodelica relativeTolerance"),
        (OMS_TOLERANCE.replace("TOL", "1e-05"), ["--tolerance", "1e-9"], 1e-9, "--tolerance"),
        ("", ["--tolerance", "2e-6"], 2e-6, "--tolerance"),
    ],
)
def test_the_tolerance_of_a_system_reaches_its_fmus(zoo, tmp_path, annotation, options, seen, source):
    """ToleranceProbe reports the tolerance fmi2SetupExperiment gave it (its own default 1e-7)."""
    (tmp_path / "ToleranceProbe.fmu").write_bytes(zoo["ToleranceProbe"].read_bytes())
    ssd = tmp_path / "probe.ssd"
    ssd.write_text(probe(annotation))
    found = _cosim_run(ssd, tmp_path / "probe.csv", "--step", "0.1", *options)
    assert found["probe.tolerance_seen"].iloc[-1] == seen
    metadata = pd.read_json(tmp_path / "probe.json", typ="series")
    assert metadata["experiment"]["tolerance_from"] == source
    assert metadata["system"]["components"]["probe"]["tolerance"] == seen


def test_a_bad_tolerance_is_refused(zoo, tmp_path, capsys):
    (tmp_path / "ToleranceProbe.fmu").write_bytes(zoo["ToleranceProbe"].read_bytes())
    ssd = tmp_path / "probe.ssd"
    ssd.write_text(probe(OMS_TOLERANCE.replace("TOL", "-1e-4")))
    assert main(["run", str(ssd), "--step", "0.1", "-o", str(tmp_path / "out" / "x.csv")]) == EXIT_BAD_INPUT
    assert "ssc:Annotation org.openmodelica: FixedStepMaster: relativeTolerance '-1e-4': expected a number > 0" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["run", str(ssd), "--tolerance", "0"])
    assert "argument --tolerance: expected a finite number > 0" in capsys.readouterr().err
    assert main(["run", str(tmp_path / "s.yaml"), "--tolerance", "1e-6"]) == EXIT_BAD_INPUT
    assert "--tolerance: for SSP systems (.ssp, .ssd) only" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_cosim_validate_checks_ssp_systems_as_cosim_run_does(studies, tmp_path, capsys):
    archive = studies["lqr"].predict
    ssd = _unpacked(archive, tmp_path / "unpacked")
    assert main(["validate", str(archive), str(ssd), str(studies["lqr"].scenario)]) == 0
    out = capsys.readouterr().out
    assert f"{archive}: valid (SSP system case1-lqr: 3 components, 13 connections, t = 0 .. 30 s, h = 0.01 s)" in out
    assert f"{ssd}: valid (SSP system case1-lqr: " in out and f"{studies['lqr'].scenario}: valid (controller lqr" in out
    text, bare = ssd.read_text(), ssd.with_name("bare.ssd")
    bare.write_text(text[: text.index("<ssd:DefaultExperiment")] + "</ssd:SystemStructureDescription>\n")
    assert main(["validate", str(bare)]) == 0
    assert (
        f"{bare}: valid (SSP system case1-lqr: 3 components, 13 connections, cosim run needs --stop T and --step H)"
        in capsys.readouterr().out
    )
    broken = _variant(ssd, 'endElement="plant"', 'endElement="plnat"', "broken.ssd")
    off_grid = _variant(ssd, 'stopTime="30.0"', 'stopTime="30.005"', "off-grid.ssd")
    assert main(["validate", str(broken), str(off_grid), str(archive)]) == EXIT_BAD_INPUT
    captured = capsys.readouterr()
    assert "no component 'plnat' (closest: plant)" in captured.err and "multiple of step" in captured.err
    assert f"{archive}: valid" in captured.out and "codec" not in captured.err and "mapping of scenario keys" not in captured.err


def test_a_connector_of_the_wrong_kind_is_one_problem(studies, tmp_path, capsys):
    """The connector's kind is the problem; its connections are not reported again as 'no connector'."""
    ssd = _variant(
        _unpacked(studies["lqr"].predict, tmp_path),
        '<ssd:Connector name="z" kind="output">',
        '<ssd:Connector name="z" kind="input">',
        "kind.ssd",
    )
    assert main(["run", str(ssd)]) == EXIT_BAD_INPUT
    error = capsys.readouterr().err
    assert "ssd:Connector 'z': kind 'input' but 'z' of plant.fmu has causality output" in error, error
    assert "has no connector" not in error and len(error.strip().splitlines()) == 1


def test_a_unit_the_plant_does_not_define_is_not_named(auv_linear_fmu, tmp_path):
    """A plant FMU whose z is in 'fathom', a unit it does not define: the archive's connector names
    no unit (every unit named must be declared, and nothing says what a fathom is)."""
    plant = tmp_path / "fathoms.fmu"
    with zipfile.ZipFile(auv_linear_fmu) as original, zipfile.ZipFile(plant, "w") as edited:
        for info in original.infolist():
            data = original.read(info)
            if info.filename == "modelDescription.xml":
                text = data.decode()
                start = text.index('name="z"')
                data = (text[:start] + text[start:].replace('unit="m"', 'unit="fathom"', 1)).encode()
            edited.writestr(info, data)
    document = copy.deepcopy(CONTROLLER_VARIANTS["lqr"])
    # The contract's z in m, taken as it is (an explicit scale: no unit compared).
    document["plant"] = {"fmu": str(plant), "parameters": {"theta0": 5.0}, "map": {"z": {"name": "z", "scale": 1.0}}}
    study = export_study(prepare(load_scenario(write_scenario(tmp_path, document))), tmp_path / "fathoms.ssp")
    assert "the plant's z has unit 'fathom', which its FMU does not define: its connector names no unit" in study.warnings
    named, declared = _declared_units(_ssd(study.path))
    assert "fathom" not in named and named == set(declared) == set(SI) - {"m"}  # z was the one in m


def test_a_parameter_file_outside_the_folder_is_refused(studies, tmp_path, capsys):
    """A binding's .ssv source resolves like a component's: inside the SSD's folder or refused."""
    ssd = _unpacked(studies["lqr"].predict, tmp_path / "system")
    (tmp_path / "outside.ssv").write_text(RIGHT_SSV.replace('"K3"', '"1.5"').replace('"K2"', '"0.5"'))
    text = ssd.read_text().replace('<ssd:Component name="plant"', "X", 1)
    start = text.index("<ssd:ParameterBindings>", text.index("X"))
    end = text.index("</ssd:ParameterBindings>", start) + len("</ssd:ParameterBindings>")
    text = text[:start] + '<ssd:ParameterBindings><ssd:ParameterBinding source="../outside.ssv"/></ssd:ParameterBindings>' + text[end:]
    ssd.write_text(text.replace("X", '<ssd:Component name="plant"', 1))
    assert main(["run", str(ssd), "-o", str(tmp_path / "out" / "x.csv")]) == EXIT_BAD_INPUT
    error = capsys.readouterr().err
    assert "ssd:ParameterBinding source '../outside.ssv': points outside" in error and "inside the SSD's folder" in error, error
    assert not (tmp_path / "out").exists()
