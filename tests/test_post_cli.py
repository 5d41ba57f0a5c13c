"""The post-processing commands on real result files of a short paper run."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
import yaml

from cosim.cli import EXIT_BAD_INPUT, main


@pytest.fixture(scope="module")
def results(tmp_path_factory, fmu_paths) -> list[Path]:
    root = tmp_path_factory.mktemp("post")
    paths = []
    for kind in ("lqr", "odrc"):
        scenario = {
            "name": f"short-{kind}",
            "time": {"stop": 3.0, "step": 0.01},
            "plant": {"fmu": "AuvLinear", "parameters": {"theta0": 5.0}},
            "disturbance": {"G": [[0, 1], [-1, 0]], "H": [[1.1, 0], [0.8, 0], [1.3, 0], [1.5, 0]], "xi0": [1, 0]},
            "controller": {"type": kind, "alpha": 0.5, **({"observer": "ideal"} if kind == "odrc" else {})},
            "output": {"csv": f"short-{kind}.csv"},
        }
        file = root / f"{kind}.yaml"
        file.write_text(yaml.safe_dump(scenario))
        assert main(["run", str(file)]) == 0
        paths.append(root / f"short-{kind}.csv")
    return paths


def test_metrics_json_has_signal_and_run_metrics(results, capsys):
    capsys.readouterr()
    assert main(["metrics", *map(str, results), "--signals", "z,theta", "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert {row["signal"] for row in data["signals"]} == {"z", "theta"}
    assert len(data["signals"]) == 4
    runs = {row["name"]: row for row in data["runs"]}
    assert set(runs) == {"short-lqr", "short-odrc"}
    assert runs["short-lqr"]["alpha"] == 0.5 and runs["short-lqr"]["cost_weighted"] > 0


def test_plot_writes_one_panel_per_signal(results, tmp_path, capsys):
    out = tmp_path / "fig.png"
    assert main(["plot", *map(str, results), "--signals", "theta,z,delta_s", "-o", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_metrics_of_a_missing_file_is_bad_input(tmp_path, capsys):
    assert main(["metrics", str(tmp_path / "none.csv")]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "none.csv" in err and "Traceback" not in err


def test_waves_needs_a_spectrum(results, tmp_path, capsys):
    file = tmp_path / "s.yaml"
    file.write_text(
        yaml.safe_dump(
            {
                "name": "x",
                "time": {"stop": 1, "step": 0.1},
                "plant": {"fmu": "AuvLinear"},
                "disturbance": {"G": [[0, 1], [-1, 0]], "H": [[1, 0]] * 4, "xi0": [1, 0]},
            }
        )
    )
    assert main(["waves", str(file), "-o", str(tmp_path / "w.png")]) == EXIT_BAD_INPUT
    assert "disturbance.spectrum" in capsys.readouterr().err


def test_cell_statistics_are_the_mean_min_and_max_over_the_seeds_of_each_cell():
    from cosim.post.batch_summary import cell_statistics

    summary = pd.DataFrame(
        {
            "run_id": list("abcdefg"),
            "name": list("abcdefg"),
            "status": ["complete"] * 6 + ["failed"],
            "error": [""] * 7,
            "wall_time_s": [0.1] * 7,
            "csv": [""] * 7,
            "case": ["lqr", "lqr", "lqr", "odrc", "odrc", "odrc", "odrc"],
            "disturbance.spectrum.Hs": [2.0] * 7,
            "disturbance.spectrum.seed": [1, 2, 3, 1, 2, 3, 4],
            "rms_z": [0.1, 0.4, 0.7, 1.0, 2.0, 6.0, 99.0],
        }
    )
    cells = cell_statistics(summary, metrics=["rms_z"])
    assert cells is not None and list(cells.columns) == ["case", "runs", "rms_z_mean", "rms_z_min", "rms_z_max"]
    assert cells.to_dict("records") == [
        {"case": "lqr", "runs": 3, "rms_z_mean": pytest.approx(0.4), "rms_z_min": 0.1, "rms_z_max": 0.7},
        {"case": "odrc", "runs": 3, "rms_z_mean": 3.0, "rms_z_min": 1.0, "rms_z_max": 6.0},  # the failed run is left out
    ]
    assert cell_statistics(summary.drop(columns="disturbance.spectrum.seed")) is None  # no replicates, no cells
