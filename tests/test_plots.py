"""Figures and batch reports (cosim.plots, cosim.report), on fabricated closed-form results."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from cosim.errors import ResultError
from cosim.post.batch_summary import metric_columns, swept_parameters
from cosim.post.metrics import headline_metrics
from cosim.post.plots import plot_metric_sweeps, plot_results, sweep_figure
from cosim.post.report import write_report
from cosim.sim.result_files import Result, load_result

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def write_run(path: Path, *, name: str, gain: float, units: dict | None = None, status: str = "complete", fin: bool = True) -> Path:
    """A closed-form 'run': decaying states, a held fin, contract CSV + metadata JSON."""
    path.parent.mkdir(parents=True, exist_ok=True)
    t = np.arange(201) * 0.05
    cols = {
        "time": t,
        "w": 0.1 * np.exp(-gain * t),
        "q": -0.2 * np.exp(-gain * t),
        "theta": 5.0 * np.exp(-gain * t) * np.cos(t),
        "z": np.sin(t) * np.exp(-gain * t),
    }
    if fin:
        cols["delta_s"] = np.clip(-0.3 * gain * np.exp(-gain * t), -0.35, 0.35)
    pd.DataFrame(cols).to_csv(path, index=False)
    meta = {
        "name": name,
        "status": status,
        "reason": None,
        "fin_limit": 0.35,
        "design": {"kind": "odrc", "Q": np.eye(4).tolist(), "R": [[1.0]], "alpha": 0.5},
    }
    if units is not None:
        meta["units"] = units
    path.with_suffix(".json").write_text(json.dumps(meta))
    return path


@pytest.fixture
def two_runs(tmp_path) -> list[Result]:
    return [
        load_result(write_run(tmp_path / "lqr.csv", name="lqr", gain=0.5)),
        load_result(write_run(tmp_path / "odrc.csv", name="odrc", gain=1.0, units={"z": "ft"})),
    ]


# ---------------------------------------------------------------------------- time histories


def test_plot_results_writes_png_with_one_axes_per_signal(tmp_path, two_runs):
    out = tmp_path / "figs" / "compare.png"
    fig = plot_results(two_runs, path=out, title="case 1")

    assert isinstance(fig, Figure)
    assert out.read_bytes()[:8] == PNG_MAGIC and out.stat().st_size > 1000
    axes = fig.get_axes()
    assert [ax.get_ylabel().split(" ")[0] for ax in axes] == ["w", "q", "theta", "z", "delta_s"]
    for ax in axes:
        assert [line.get_label() for line in ax.get_lines()] == ["lqr", "odrc"]
    # Units: the contract table, and metadata units where a run has them (odrc says ft).
    labels = {ax.get_ylabel().split(" ")[0]: ax.get_ylabel() for ax in axes}
    assert labels["w"] == "w [m/s]" and labels["theta"] == "theta [rad]"
    assert labels["z"] == "z [m | ft]"
    # The drawn data are the file's data; the held fin is drawn as a staircase.
    z_line = axes[3].get_lines()[1]
    np.testing.assert_array_equal(z_line.get_ydata(), two_runs[1].column("z"))
    assert axes[4].get_lines()[0].get_drawstyle() == "steps-post"
    assert axes[-1].get_xlabel() == "time [s]"
    assert axes[0].get_legend() is not None


@pytest.mark.parametrize("suffix, magic", [(".svg", b"<?xml"), (".pdf", b"%PDF")])
def test_plot_results_format_by_suffix(tmp_path, two_runs, suffix, magic):
    out = tmp_path / f"f{suffix}"
    plot_results(two_runs[0], signals=["z"], path=out)
    assert out.read_bytes().startswith(magic)


def test_plot_results_default_signals_are_common_ones(tmp_path, two_runs):
    bare = load_result(write_run(tmp_path / "none.csv", name="none", gain=0.2, fin=False))
    fig = plot_results([*two_runs, bare])
    assert len(fig.get_axes()) == 4
    assert all(len(ax.get_lines()) == 3 for ax in fig.get_axes())


def test_plot_results_errors(tmp_path, two_runs):
    bare = load_result(write_run(tmp_path / "none.csv", name="none", gain=0.2, fin=False))
    with pytest.raises(ResultError, match=r"none\.csv: no column 'delta_s'"):
        plot_results([two_runs[0], bare], signals=["z", "delta_s"])
    with pytest.raises(ResultError, match=r"no results"):
        plot_results([])
    with pytest.raises(ResultError, match=r"unsupported image type '\.jpg'"):
        plot_results(two_runs, path=tmp_path / "x.jpg")


def test_duplicate_run_names_are_told_apart_by_path(tmp_path):
    a = load_result(write_run(tmp_path / "a" / "run.csv", name="same", gain=0.5))
    b = load_result(write_run(tmp_path / "b" / "run.csv", name="same", gain=1.0))
    labels = [line.get_label() for line in plot_results([a, b], signals=["z"]).get_axes()[0].get_lines()]
    assert labels == [str(a.path), str(b.path)]


# ---------------------------------------------------------------------------- batches


#: The metric columns of the fabricated summaries; a few, since every figure costs ~0.15 s here.
BATCH_METRICS = ("iae_z", "cost_average", "settling_time_z")


def fabricated_batch(batch_dir: Path) -> pd.DataFrame:
    """A 2 x 2 sweep (controller.type x controller.alpha) plus one failed run."""
    rows = []
    run_id = 0
    for kind in ("lqr", "odrc"):
        for alpha in (0.3, 0.6):
            csv = f"run-{run_id:03d}.csv"
            gain = alpha * (2.0 if kind == "odrc" else 1.0)
            write_run(batch_dir / csv, name=f"{kind}-a{alpha}", gain=gain)
            full = headline_metrics(load_result(batch_dir / csv))
            head = {m: full[m] for m in BATCH_METRICS}
            rows.append(
                {
                    "run_id": run_id,
                    "name": f"{kind}-a{alpha}",
                    "status": "complete",
                    "error": None,
                    "wall_time_s": 0.1,
                    "csv": csv,
                    "controller.type": kind,
                    "controller.alpha": alpha,
                    **head,
                }
            )
            run_id += 1
    rows.append(
        {
            "run_id": run_id,
            "name": "odrc-a0.9",
            "status": "failed",
            "error": "fmi2Error in doStep | at t = 1.5",
            "wall_time_s": 0.01,
            "csv": None,
            "controller.type": "odrc",
            "controller.alpha": 0.9,
        }
    )
    summary = pd.DataFrame(rows)
    summary.to_csv(batch_dir / "summary.csv", index=False)
    return summary


def test_sweep_figure_lines_and_axes(tmp_path):
    summary = fabricated_batch(tmp_path)
    params = ["controller.type", "controller.alpha"]

    by_alpha = sweep_figure(summary, metric="iae_z", parameter="controller.alpha", parameters=params)
    (ax,) = by_alpha.get_axes()
    lines = ax.get_lines()
    assert [line.get_label() for line in lines] == ["controller.type=lqr", "controller.type=odrc"]
    lqr = summary[(summary["controller.type"] == "lqr")].sort_values("controller.alpha")
    np.testing.assert_array_equal(lines[0].get_xdata(), [0.3, 0.6])
    np.testing.assert_array_equal(lines[0].get_ydata(), lqr["iae_z"].to_numpy())
    # The failed run (alpha 0.9, no metrics) is not drawn.
    assert all(0.9 not in line.get_xdata() for line in lines)

    by_type = sweep_figure(summary, metric="iae_z", parameter="controller.type", parameters=params)
    (ax,) = by_type.get_axes()
    assert [t.get_text() for t in ax.get_xticklabels()] == ["lqr", "odrc"]
    assert [line.get_label() for line in ax.get_lines()] == ["controller.alpha=0.3", "controller.alpha=0.6", "controller.alpha=0.9"][
        : len(ax.get_lines())
    ]
    assert len(ax.get_lines()) == 2  # alpha 0.9 only has the failed run


def test_plot_metric_sweeps_writes_one_png_per_metric_and_parameter(tmp_path):
    summary = fabricated_batch(tmp_path / "batch")
    paths = plot_metric_sweeps(
        summary, metrics=["iae_z", "cost_average"], parameters=["controller.type", "controller.alpha"], out_dir=tmp_path / "plots"
    )
    assert [p.name for p in paths] == [
        "iae_z-vs-controller.type.png",
        "iae_z-vs-controller.alpha.png",
        "cost_average-vs-controller.type.png",
        "cost_average-vs-controller.alpha.png",
    ]
    assert all(p.read_bytes()[:8] == PNG_MAGIC for p in paths)
    with pytest.raises(ResultError, match=r"no metric column 'nope'"):
        plot_metric_sweeps(summary, metrics=["nope"], parameters=["controller.type"], out_dir=tmp_path)


def test_summary_column_rule(tmp_path):
    summary = fabricated_batch(tmp_path)
    params = swept_parameters(summary)
    assert params == ["controller.type", "controller.alpha"]
    metrics = metric_columns(summary, params)
    assert metrics == list(BATCH_METRICS)
    assert not {"run_id", "wall_time_s", "controller.alpha"} & set(metrics)


def test_write_report(tmp_path):
    batch = tmp_path / "batch"
    summary = fabricated_batch(batch)

    md_path = write_report(batch)

    assert md_path == batch / "report.md"
    md = md_path.read_text()
    # Every referenced image exists, and every image written is referenced.
    referenced = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert referenced, "no figures in the report"
    assert all((batch / ref).is_file() for ref in referenced)
    written = {p.relative_to(batch).as_posix() for p in (batch / "plots").glob("*.png")}
    assert written == set(referenced)
    # Default metrics: those of REPORT_METRICS in the summary (settling_time_z is not one).
    assert set(referenced) == {
        f"plots/{m}-vs-{p}.png" for m in ("iae_z", "cost_average") for p in ("controller.type", "controller.alpha")
    } | {"plots/time-histories.png"}
    # A proper pipe table: header, alignment row, one line per run.
    lines = md.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("| run_id |"))
    assert re.fullmatch(r"\|( -{3}:? \|)+", lines[header + 1])
    rows = lines[header + 2 : header + 2 + len(summary)]
    assert [row.split(" | ")[0] for row in rows] == [f"| {i}" for i in summary["run_id"]]
    assert "[run-000.csv](run-000.csv)" in rows[0]
    assert r"fmi2Error in doStep \| at t = 1.5" in rows[-1]  # escaped, still one row
    assert "odrc-a0.9" in md and "failed" in md
    assert "- `settling_time_z`: " in md  # metric definitions
    html_text = (batch / "report.html").read_text()
    assert "<table" in html_text and 'src="plots/iae_z-vs-controller.type.png"' in html_text


def test_write_report_elsewhere_links_back(tmp_path):
    batch = tmp_path / "batch"
    fabricated_batch(batch)
    md = write_report(batch, out_dir=tmp_path / "out", metrics=["cost_average"], max_overlay=2).read_text()
    refs = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert sorted(refs) == ["plots/cost_average-vs-controller.alpha.png", "plots/cost_average-vs-controller.type.png"]
    assert "4 complete runs, more than 2" in md
    assert all((tmp_path / "out" / r).is_file() for r in refs)
    assert "(../batch/run-000.csv)" in md


def test_write_report_errors(tmp_path):
    with pytest.raises(ResultError, match=r"summary\.csv: batch summary not found"):
        write_report(tmp_path)
    (tmp_path / "summary.csv").write_text("")
    with pytest.raises(ResultError, match=r"summary\.csv: empty file"):
        write_report(tmp_path)
    (tmp_path / "summary.csv").write_text("run_id,name,status,error,wall_time_s,csv,controller.alpha,iae_z\n")
    with pytest.raises(ResultError, match=r"summary\.csv: no runs, only a header"):
        write_report(tmp_path)
