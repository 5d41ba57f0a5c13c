"""Loading and validating result files (cosim.results)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cosim.contract import UNITS as CONTRACT_UNITS
from cosim.errors import ResultError
from cosim.sim.result_files import Result, load_result, load_results, metadata_path


def write_csv(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def good_frame(n: int = 11, h: float = 0.1) -> pd.DataFrame:
    t = np.arange(n) * h
    return pd.DataFrame({"time": t, "z": np.sin(t), "delta_s": np.cos(t) / 3.0})


def test_loads_float64_with_full_precision_and_metadata(tmp_path):
    frame = good_frame()
    path = tmp_path / "run.csv"
    frame.to_csv(path, index=False)
    meta = {"name": "paper-case1-odrc", "status": "complete", "units": {"z": "ft"}}
    metadata_path(path).write_text(json.dumps(meta))

    result = load_result(path)

    assert list(result.data.columns) == ["time", "z", "delta_s"]
    assert all(result.data.dtypes == np.float64)
    # Every bit survives the round trip (cos(t)/3 has no short decimal form).
    np.testing.assert_array_equal(result.data.to_numpy(), frame.to_numpy())
    assert result.metadata == meta
    assert result.name == "paper-case1-odrc"
    assert result.path == path
    assert result.unit("z") == "ft"  # metadata wins over the contract table
    assert result.unit("delta_s") == CONTRACT_UNITS["delta_s"] == "rad"
    assert result.signals == ["z", "delta_s"]


def test_without_json_metadata_is_empty_and_name_is_stem(tmp_path):
    path = tmp_path / "sub" / "lonely-run.csv"
    path.parent.mkdir()
    good_frame().to_csv(path, index=False)
    result = load_result(path)
    assert result.metadata == {}
    assert result.name == "lonely-run"
    assert result.unit("z") == "m"


def test_json_path_means_the_csv_beside_it(tmp_path):
    path = tmp_path / "run.csv"
    good_frame().to_csv(path, index=False)
    assert load_result(tmp_path / "run.json").path == path


def test_missing_file(tmp_path):
    with pytest.raises(ResultError, match=r"nope\.csv: result file not found"):
        load_result(tmp_path / "nope.csv")


def test_missing_time_column(tmp_path):
    path = write_csv(tmp_path / "a.csv", "t,z\n0,1\n1,2\n")
    with pytest.raises(ResultError, match=r"a\.csv: no 'time' column.*found: t, z"):
        load_result(path)


def test_time_not_first(tmp_path):
    path = write_csv(tmp_path / "a.csv", "z,time\n1,0\n2,1\n")
    with pytest.raises(ResultError, match=r"a\.csv: column 'time' must be the first column, found at position 2"):
        load_result(path)


def test_time_not_strictly_increasing_names_row_and_times(tmp_path):
    t = [0.0, 0.01, 0.02, 0.02, 0.04]
    path = write_csv(tmp_path / "a.csv", "time,z\n" + "".join(f"{v!r},0\n" for v in t))
    with pytest.raises(
        ResultError,
        match=r"a\.csv: column 'time' is not strictly increasing at row 3 \(t = 0\.02 after 0\.02\)",
    ):
        load_result(path)


def test_time_going_back(tmp_path):
    path = write_csv(tmp_path / "a.csv", "time,z\n0.15,0\n0.17,0\n0.16,0\n")
    with pytest.raises(ResultError, match=r"at row 2 \(t = 0\.16 after 0\.17\)"):
        load_result(path)


@pytest.mark.parametrize("cell", ["nan", "", "inf", "-inf"])
def test_non_finite_value_names_column_and_row(tmp_path, cell):
    path = write_csv(tmp_path / "a.csv", f"time,w,z\n0,0,0\n0.1,0,0\n0.2,0,{cell}\n0.3,0,0\n")
    with pytest.raises(ResultError, match=r"a\.csv: column 'z' is not finite at row 2 \(t = 0\.2\)"):
        load_result(path)


def test_non_numeric_value(tmp_path):
    path = write_csv(tmp_path / "a.csv", "time,z\n0,0\n0.1,abc\n")
    with pytest.raises(ResultError, match=r"a\.csv: column 'z' is not a number at row 1 \(found 'abc'\)"):
        load_result(path)


def test_single_row(tmp_path):
    path = write_csv(tmp_path / "a.csv", "time,z\n0,1\n")
    with pytest.raises(ResultError, match=r"a\.csv: at least 2 rows are needed, found 1"):
        load_result(path)


def test_header_only_and_empty_file(tmp_path):
    with pytest.raises(ResultError, match=r"found 0"):
        load_result(write_csv(tmp_path / "a.csv", "time,z\n"))
    with pytest.raises(ResultError, match=r"b\.csv: empty file"):
        load_result(write_csv(tmp_path / "b.csv", ""))


def test_repeated_column(tmp_path):
    path = write_csv(tmp_path / "a.csv", "time,z,z\n0,1,1\n1,2,2\n")
    with pytest.raises(ResultError, match=r"column name repeated in the header: z"):
        load_result(path)


def test_malformed_json_names_the_json_file(tmp_path):
    path = tmp_path / "a.csv"
    good_frame().to_csv(path, index=False)
    metadata_path(path).write_text('{"name": "x",\n "status": }')
    with pytest.raises(ResultError, match=r"a\.json: malformed metadata JSON at line 2"):
        load_result(path)


def test_json_not_an_object(tmp_path):
    path = tmp_path / "a.csv"
    good_frame().to_csv(path, index=False)
    metadata_path(path).write_text("[1, 2]")
    with pytest.raises(ResultError, match=r"a\.json: metadata JSON must be an object, found list"):
        load_result(path)


def test_load_results_reports_every_bad_file(tmp_path):
    good = tmp_path / "good.csv"
    good_frame().to_csv(good, index=False)
    assert [r.name for r in load_results([good, good])] == ["good", "good"]
    bad = write_csv(tmp_path / "bad.csv", "time,z\n0,1\n")
    with pytest.raises(ResultError) as info:
        load_results([bad, good, tmp_path / "gone.csv"])
    lines = str(info.value).splitlines()
    assert len(lines) == 2
    assert "bad.csv" in lines[0] and "gone.csv" in lines[1]


def test_column_accessor_names_file_on_missing_signal(tmp_path):
    result = Result(good_frame(), {}, tmp_path / "r.csv")
    np.testing.assert_array_equal(result.column("z"), np.sin(result.time))
    with pytest.raises(ResultError, match=r"r\.csv: no column 'theta' \(found: time, z, delta_s\)"):
        result.column("theta")
