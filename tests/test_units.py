"""Unit spellings of other exporters: pint's (PythonFMU), Modelica's (OpenModelica, Dymola) and the
contract's are one unit each, in plant maps and in SSP connections (cosim/plant/mapping.py)."""

from __future__ import annotations

import zipfile

import pytest
from fmpy import read_model_description

from cosim.cli import main
from cosim.plant.mapping import normalized_unit, resolve_plant_map


@pytest.mark.parametrize(
    "spellings, unit",
    [
        (["rad/s", "rad.s-1", "radian / second", "rad*s^-1", "rad s-1"], "rad/s"),
        (["m/s2", "m.s-2", "meter / second ** 2", "m/s^2", "m/s/s", "metre.s-2"], "m/s2"),
        (["rad/s2", "rad.s-2", "radian / second ** 2"], "rad/s2"),
        (["N.m", "newton * meter", "m.N", "N m"], "N.m"),
        (["kg.m2", "kilogram * meter ** 2", "m2.kg"], "kg.m2"),
        (["1/s", "s-1", "1 / second"], "1/s"),
        (["m", "meter", " m "], "m"),
        (["deg", "degree"], "deg"),
    ],
)
def test_spellings_of_one_unit_are_one_unit(spellings, unit):
    assert [normalized_unit(s) for s in spellings] == [unit] * len(spellings)


def test_different_units_stay_different():
    assert len({normalized_unit(u) for u in ("m/s", "m.s", "s/m", "m/s2", "rad/s", "deg/s", "1", "m/(s.s)")}) == 8


def test_a_plant_declaring_modelica_units_needs_no_conversion(auv_linear_fmu):
    """AuvLinear's units written as Modelica writes them: every contract signal maps 1:1, and a
    map that declares the Modelica spelling agrees with the FMU."""
    description = read_model_description(str(auv_linear_fmu))
    modelica = {"w": "m.s-1", "q": "rad.s-1", "F_w": "m.s-2", "F_q": "rad.s-2", "F_z": "m.s-1"}
    for variable in description.modelVariables:
        if variable.name in modelica:
            variable.unit = modelica[variable.name]
    mapping = resolve_plant_map(
        description,
        fmu_name="AuvLinear.fmu",
        name_map={"q": {"name": "q", "unit": "rad.s-1"}},
        source="s.yaml",
        with_disturbance=True,
    )
    assert mapping.scales() == {} and [s.name for s in mapping.states] == ["w", "q", "theta", "z"]


def test_an_ssp_connection_between_spellings_of_one_unit_needs_no_conversion(studies, tmp_path, capsys):
    with zipfile.ZipFile(studies["lqr"].predict) as archive:
        archive.extractall(tmp_path)
    ssd = tmp_path / "SystemStructure.ssd"
    text = ssd.read_text()
    old = '<ssd:Connector name="q" kind="output">\n            <ssc:Real unit="rad/s"/>'
    assert old in text
    ssd.write_text(text.replace(old, old.replace('unit="rad/s"', 'unit="rad.s-1"')))
    assert main(["run", str(ssd), "--stop", "0.1", "-o", str(tmp_path / "q.csv")]) == 0, capsys.readouterr().err
