"""The post-processing commands, from result files alone: ``cosim metrics``, ``plot`` and ``report``."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from cosim.cli.arguments import add_command
from cosim.errors import EXIT_OK, ResultError

__all__ = ["register"]


def _signals(text: str | None) -> list[str] | None:
    return [s.strip() for s in text.split(",") if s.strip()] if text else None


def _no_summaries(paths: list[str], command: str) -> None:
    """Refuse a batch's summary.csv given where result files are expected, saying what to use."""
    from cosim.post.batch_summary import is_batch_summary

    problems = [
        f"{path}: a batch summary (one row per run of cosim batch), not a result file; 'cosim report {Path(path).parent}' "
        f"reads it, and 'cosim {command}' the run CSVs it lists"
        for path in paths
        if is_batch_summary(path)
    ]
    if problems:
        raise ResultError(problems)


def _run_metrics(result, args: argparse.Namespace) -> dict[str, object]:
    """Fin and cost metrics of one file; the cost needs Q, R, alpha from the metadata or the options."""
    import numpy as np

    from cosim.post.metrics import cost_metrics, depth_command_metrics, fin_metrics

    row: dict[str, object] = {"name": result.name, "path": str(result.path)}
    window = {"t_from": args.t_from, "t_to": args.t_to}
    if result.has("z"):
        row.update({k: v for k, v in depth_command_metrics(result, band=args.band, **window).items() if k != "settling_time_z"})
    if "delta_s" in result.signals:
        fin = fin_metrics(result, fin_limit=args.fin_limit, **window)
        row.update({k if k.startswith("fin_") else f"fin_{k}": v for k, v in fin.items()})
    Q = np.diag(args.q_diag) if args.q_diag else None
    R = [[args.r]] if args.r is not None else None
    try:
        row.update(cost_metrics(result, Q=Q, R=R, alpha=args.alpha, **window))
    except ResultError as error:
        row["cost_weighted"] = math.nan
        row["cost_note"] = str(error)
    return row


def _cmd_metrics(args: argparse.Namespace) -> int:
    """Metrics of result CSVs, from the files alone: per signal IAE, ISE, ITAE, RMS, max, settling
    time (z's against the depth command when there is one); how z follows the command (rise,
    overshoot, steady error); fin effort and saturation; the paper's weighted cost J and the
    average cost (Q, R, alpha from the metadata)."""
    import pandas as pd

    from cosim.post.tables import format_table, metrics_table
    from cosim.sim.result_files import load_results

    _no_summaries(args.csv, "metrics")
    results = load_results(args.csv)
    signals = metrics_table(results, _signals(args.signals), t_from=args.t_from, t_to=args.t_to, band=args.band)
    runs = pd.DataFrame([_run_metrics(r, args) for r in results])
    if args.format == "json":
        print(json.dumps({"signals": json.loads(format_table(signals, "json")), "runs": json.loads(format_table(runs, "json"))}, indent=2))
    elif args.format == "csv":
        print(format_table(signals, "csv"), end="")
        print()
        print(format_table(runs, "csv"), end="")
    else:
        print(format_table(signals, args.format))
        print()
        print(format_table(runs.drop(columns=["path"]).set_index("name").T.reset_index(names="metric"), args.format))
    return EXIT_OK


def _cmd_plot(args: argparse.Namespace) -> int:
    """Overlay the signals of result CSVs, one panel per signal, into a PNG, SVG or PDF."""
    from cosim.post.plots import plot_results
    from cosim.sim.result_files import load_results

    _no_summaries(args.csv, "plot")
    results = load_results(args.csv)
    out = Path(args.output)
    plot_results(results, signals=_signals(args.signals), path=out, title=args.title)
    print(f"wrote {out}")
    return EXIT_OK


def _cmd_report(args: argparse.Namespace) -> int:
    """Write report.md and report.html of a batch directory from its summary.csv and run CSVs: metrics
    against the swept parameters, time histories, failed runs."""
    from cosim.post.report import write_report

    path = write_report(Path(args.batch_dir), out_dir=Path(args.out) if args.out else None)
    print(f"wrote {path}")
    return EXIT_OK


def register(commands: Any) -> None:
    """Add ``metrics``, ``plot`` and ``report`` to the ``cosim`` command."""
    metrics = add_command(
        commands, "metrics", _cmd_metrics, summary="metrics of result CSVs (IAE, RMS, settling, fin effort, quadratic cost)"
    )
    metrics.add_argument("csv", nargs="+", metavar="CSV", help="result CSVs (a run's, not a batch's summary.csv)")
    metrics.add_argument("--signals", help="comma-separated signals (default: w,q,theta,z,delta_s present)")
    metrics.add_argument("--from", dest="t_from", type=float, metavar="T", help="window start [s] (default: the first sample)")
    metrics.add_argument("--to", dest="t_to", type=float, metavar="T", help="window end [s] (default: the last sample)")
    metrics.add_argument("--band", type=float, help="absolute settling band (default 2 %% of the largest deviation)")
    metrics.add_argument("--fin-limit", type=float, help="fin limit [rad] for the saturated fraction (default: metadata)")
    metrics.add_argument("--alpha", type=float, help="alpha of the weighted cost (default: metadata)")
    metrics.add_argument("--q-diag", type=float, nargs=4, metavar=("QW", "QQ", "QTHETA", "QZ"), help="diagonal Q (default: metadata)")
    metrics.add_argument("--r", type=float, help="R (default: metadata)")
    metrics.add_argument("--format", choices=["table", "csv", "json", "markdown"], default="table", help="output format (default table)")

    plot = add_command(commands, "plot", _cmd_plot, summary="overlay result CSVs, one panel per signal")
    plot.add_argument("csv", nargs="+", metavar="CSV", help="result CSVs")
    plot.add_argument("--signals", help="comma-separated signals (default: those of w,q,theta,z,delta_s in every file)")
    plot.add_argument("-o", "--output", default="plot.png", metavar="FILE", help="PNG, SVG or PDF (default plot.png)")
    plot.add_argument("--title", help="figure title (default: none)")

    report = add_command(commands, "report", _cmd_report, summary="summary plots and a Markdown/HTML page for a batch directory")
    report.add_argument("batch_dir", metavar="BATCH_DIR", help="a batch's output.dir, holding summary.csv")
    report.add_argument("--out", metavar="DIR", help="where report.md, report.html and plots/ go (default: BATCH_DIR itself)")
