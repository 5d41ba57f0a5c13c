"""The check that a run's outputs are none of its inputs, on real files and links."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest

from cosim.files import partial_path
from cosim.sim.output_paths import name_problem, output_problems, overwrite_problems, written_files, written_name_problem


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


def test_the_longest_csv_name_allowed_is_the_longest_whose_files_the_file_system_creates(tmp_path):
    """The limit is checked against the file system itself: with the longest CSV name allowed,
    every file a run may write (and its partial file, with the largest pid) can be created; with
    one byte more, the longest of them cannot (ENAMETOOLONG)."""
    name_max = os.pathconf(tmp_path, "PC_NAME_MAX")
    too_long = written_name_problem(tmp_path / ("a" * name_max + ".csv"))
    allowed = int(too_long.split("more than the ")[1].split(" ")[0])
    longest = tmp_path / ("b" * (allowed - len(".csv")) + ".csv")
    assert written_name_problem(longest) is None
    for written in written_files(longest):
        for path in (written, partial_path(written, 4_194_304)):
            path.write_text("")
    over = tmp_path / ("c" * (allowed + 1 - len(".csv")) + ".csv")
    assert written_name_problem(over) is not None
    created = [partial_path(f, 4_194_304) for f in written_files(over)]
    with pytest.raises(OSError) as error:
        for path in created:
            path.write_text("")
    assert error.value.errno == errno.ENAMETOOLONG


def test_a_path_too_long_is_named_with_the_limit_and_never_touched(tmp_path):
    deep = Path("/cosim-nowhere", *["abcd"] * 1000, "x.fmu")
    assert name_problem(deep, what="plant.fmu") == (
        f"plant.fmu has {len(str(deep)):,} bytes, more than the {os.pathconf('/', 'PC_PATH_MAX') - 1:,} a path may have (PATH_MAX): "
        f"{str(deep)[:60]!r}... ({len(str(deep)):,} characters)"
    )
    assert name_problem(tmp_path / "x.fmu") is None
    problems = output_problems(written_files(Path("/cosim-nowhere", *["abcd"] * 1000, "r.csv")), inputs={}, key="-o")
    assert len(problems) == 1 and problems[0].startswith("-o: the path has 5,020 bytes, more than the 4,066 it may have")
