"""The check that a run's outputs are none of its inputs, on real files and links."""

from __future__ import annotations

import os

from cosim.sim.output_paths import overwrite_problems


def test_an_output_that_is_an_input_by_any_name_is_refused(tmp_path):
    scenario = tmp_path / "s.yaml"
    scenario.write_text("name: s\n")
    (tmp_path / "sub").mkdir()
    symbolic = tmp_path / "sub" / "link.csv"
    symbolic.symlink_to(scenario)
    hard = tmp_path / "hard.csv"
    os.link(scenario, hard)
    inputs = {scenario: "the scenario file"}
    for output in (scenario, tmp_path / "sub" / ".." / "s.yaml", symbolic, hard):
        (problem,) = overwrite_problems([output], inputs=inputs, key="output.csv")
        assert problem == f"output.csv: {output} would be written, which is the scenario file; choose another output.csv"


def test_other_files_new_files_and_directories(tmp_path):
    scenario = tmp_path / "s.yaml"
    scenario.write_text("name: s\n")
    other = tmp_path / "other.csv"
    other.write_text("time\n")
    inputs = {scenario: "the scenario file", tmp_path / "missing.fmu": "the plant FMU (plant.fmu)"}
    assert overwrite_problems([other, tmp_path / "new.csv", tmp_path / "missing.fmu"], inputs=inputs, key="output.csv") == []
    assert overwrite_problems([tmp_path], inputs=inputs, key="output.csv") == [
        f"output.csv: {tmp_path} is a directory, expected a file path"
    ]
