"""A Markdown and HTML report of a batch directory, from its ``summary.csv`` and run CSVs.

Which summary columns are parameters and which are metrics is the rule of
:mod:`cosim.post.batch_summary`; parameters that take a single value are listed as fixed settings
and not plotted against, and ``write_report(parameters=...)`` overrides the rule.
"""

from __future__ import annotations

import html
import os
from collections.abc import Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import pandas as pd

from cosim.errors import ResultError
from cosim.post.batch_summary import cell_statistics, metric_columns, read_summary, swept_parameters
from cosim.post.manoeuvre import MANOEUVRE_SUMMARY
from cosim.post.metrics import HEADLINE_METRICS
from cosim.post.plots import plot_metric_sweeps, plot_results
from cosim.post.tables import markdown_table
from cosim.sim.result_files import load_results

__all__ = ["REPORT_METRICS", "write_report"]

#: Metrics plotted against the parameters by default (those the summary has): depth and pitch
#: error, fin effort, and the two costs that tell the alpha story.
REPORT_METRICS: tuple[str, ...] = (
    "iae_z",
    "rms_z",
    "max_abs_z",
    "iae_theta",
    "rms_theta",
    "max_abs_theta",
    "rms_delta_s",
    "rms_delta_s_rate",
    "cost_weighted",
    "cost_average",
)
#: Runs above this count get no overlaid time-history figure: the curves would be unreadable.
MAX_OVERLAY_RUNS = 12


def _rel(target: Path, start: Path) -> str:
    # Reports link with forward slashes on every platform (Markdown and HTML both want them).
    return Path(os.path.relpath(target, start)).as_posix()


def write_report(
    batch_dir: str | PathLike[str],
    *,
    out_dir: str | PathLike[str] | None = None,
    metrics: Sequence[str] | None = None,
    parameters: Sequence[str] | None = None,
    max_overlay: int = MAX_OVERLAY_RUNS,
) -> Path:
    """Write ``report.md`` and ``report.html`` for a batch directory.

    The report holds: run counts by status, the swept parameters and their values, the failed
    and incomplete runs with their errors, each metric plotted against each varying parameter
    (:func:`cosim.post.plots.plot_metric_sweeps`), the time histories of all complete runs overlaid
    when there are at most ``max_overlay`` of them, the summary table, and the definitions of
    the headline metrics it contains. Figures go to ``<out_dir>/plots/``; links are relative, so
    the report directory can be moved together with the batch directory.

    Parameters
    ----------
    batch_dir
        Directory holding ``summary.csv`` (and the run CSVs its ``csv`` column names, relative
        to it).
    out_dir
        Where to write; default ``batch_dir``.
    metrics
        Metric columns to plot; default those of :data:`REPORT_METRICS` the summary has (of
        :data:`~cosim.post.manoeuvre.MANOEUVRE_SUMMARY` when its runs' depth commands change), or every metric
        column if it has none of them.
    parameters
        Swept parameter columns; default by the module's rule (dotted names).
    max_overlay
        Largest number of complete runs drawn together in one time-history figure.

    Returns
    -------
    Path
        The ``report.md`` written.

    Raises
    ------
    ResultError
        If ``summary.csv`` is missing or empty, or a named metric or parameter is not in it.
    """
    batch_dir = Path(batch_dir)
    summary = read_summary(batch_dir)
    out_dir = batch_dir if out_dir is None else Path(out_dir)
    plots_dir = out_dir / "plots"
    out_dir.mkdir(parents=True, exist_ok=True)

    parameters = swept_parameters(summary) if parameters is None else list(parameters)
    all_metrics = metric_columns(summary, parameters)
    manoeuvres = "overshoot_z" in summary and pd.to_numeric(summary["overshoot_z"], errors="coerce").notna().any()
    shown = MANOEUVRE_SUMMARY if manoeuvres else REPORT_METRICS
    metrics = [m for m in shown if m in all_metrics] or all_metrics if metrics is None else list(metrics)
    missing = [c for c in (*parameters, *metrics) if c not in summary.columns]
    if missing:
        raise ResultError(
            f"{batch_dir / 'summary.csv'}: no column {', '.join(repr(m) for m in missing)} (found: {', '.join(map(str, summary.columns))})"
        )
    # A metric no run produced (nan everywhere, e.g. a cost without a design) has nothing to draw.
    metrics = [m for m in metrics if pd.to_numeric(summary[m], errors="coerce").notna().any()]
    varying = [p for p in parameters if summary[p].nunique(dropna=False) > 1]

    sweep_files = plot_metric_sweeps(summary, metrics=metrics, parameters=varying, out_dir=plots_dir) if varying and metrics else []
    overlay_file, overlay_note = _overlay(summary, batch_dir, plots_dir, max_overlay)

    status = summary["status"] if "status" in summary else pd.Series("", index=summary.index)
    status = status.fillna("").astype(str).replace("", "no status")
    counts = ", ".join(f"{n} {s}" for s, n in status.value_counts().items())
    content = _Content(
        title=f"Batch report: {batch_dir.name or batch_dir}",
        counts=f"{len(summary)} run(s): {counts}.",
        summary_link=_rel(batch_dir / "summary.csv", out_dir),
        parameters=[
            (p, ", ".join(map(str, dict.fromkeys(summary[p].tolist()))), "varied" if p in varying else "fixed") for p in parameters
        ],
        problems=[
            (str(row.get("run_id", "")), str(row.get("name", "")), status[i], "" if pd.isna(row.get("error")) else str(row.get("error")))
            for i, row in summary[status != "complete"].iterrows()
        ],
        sweeps=[(p.stem, _rel(p, out_dir)) for p in sweep_files],
        overlay=None if overlay_file is None else _rel(overlay_file, out_dir),
        overlay_note=overlay_note,
        summary=summary,
        definitions=[(m, HEADLINE_METRICS[m]) for m in summary.columns if m in HEADLINE_METRICS],
        cells=cell_statistics(summary),
    )
    md_path = out_dir / "report.md"
    md_path.write_text(_markdown(content, _linked(summary, batch_dir, out_dir)), encoding="utf-8")
    (out_dir / "report.html").write_text(_html(content), encoding="utf-8")
    return md_path


@dataclass
class _Content:
    """What the report says, once, for both renderings. Paths are relative to the report."""

    title: str
    counts: str
    summary_link: str
    parameters: list[tuple[str, str, str]]  # (column, distinct values, varied | fixed)
    problems: list[tuple[str, str, str, str]]  # (run_id, name, status, error)
    sweeps: list[tuple[str, str]]  # (caption, image)
    overlay: str | None
    overlay_note: str
    summary: pd.DataFrame
    definitions: list[tuple[str, str]]
    cells: pd.DataFrame | None = None  # mean, min and max over the seeds of each cell


_RULE = "Swept parameters are the summary columns whose name is a dotted scenario key."
_ONLY_COMPLETE = "Only complete runs are drawn in the figures."
_CELLS = "Each cell's metrics over its seeds (or Monte Carlo draws): mean, min and max of the complete runs (also in cells.csv)."


def _markdown(c: _Content, table: pd.DataFrame) -> str:
    md = [f"# {c.title}", "", f"Summary `{c.summary_link}`, {c.counts}", "", "## Swept parameters", ""]
    if c.parameters:
        md += [_RULE, ""]
        md.append(markdown_table(pd.DataFrame(c.parameters, columns=["parameter", "values", "role"])))
    else:
        md += ["No swept parameters (no dotted columns in the summary).", ""]
    if c.problems:
        md += ["## Failed and incomplete runs", ""]
        md += [f"- `{rid}` {name} ({st}){': ' + err if err else ''}" for rid, name, st, err in c.problems]
        md += ["", _ONLY_COMPLETE, ""]
    if c.sweeps:
        md += ["## Metrics against parameters", ""]
        for caption, image in c.sweeps:
            md += [f"![{caption}]({image})", ""]
    if c.cells is not None:
        md += ["## Over the seeds", "", _CELLS, "", markdown_table(c.cells)]
    md += ["## Time histories", ""]
    md += [f"![time histories]({c.overlay})" if c.overlay else c.overlay_note, ""]
    md += ["## Summary", "", markdown_table(table)]
    if c.definitions:
        md += ["## Metric definitions", ""]
        md += [f"- `{m}`: {text}" for m, text in c.definitions]
        md.append("")
    return "\n".join(md)


def _html(c: _Content) -> str:
    e = html.escape
    body = [f"<h1>{e(c.title)}</h1>", f'<p>Summary <a href="{e(c.summary_link)}"><code>{e(c.summary_link)}</code></a>, {e(c.counts)}</p>']
    if c.parameters:
        body.append(f"<h2>Swept parameters</h2><p>{e(_RULE)}</p><ul>")
        body += [f"<li><code>{e(p)}</code> ({e(role)}): {e(values)}</li>" for p, values, role in c.parameters]
        body.append("</ul>")
    if c.problems:
        body.append("<h2>Failed and incomplete runs</h2><ul>")
        body += [f"<li><code>{e(rid)}</code> {e(name)} ({e(st)}){': ' + e(err) if err else ''}</li>" for rid, name, st, err in c.problems]
        body.append(f"</ul><p>{e(_ONLY_COMPLETE)}</p>")
    if c.sweeps:
        body.append("<h2>Metrics against parameters</h2>")
        body += [f'<p><img src="{e(image)}" alt="{e(caption)}"></p>' for caption, image in c.sweeps]
    if c.cells is not None:
        body.append(f"<h2>Over the seeds</h2><p>{e(_CELLS)}</p>")
        body.append(c.cells.to_html(index=False, na_rep="", float_format=lambda v: f"{v:.6g}", border=0))
    body.append("<h2>Time histories</h2>")
    body.append(f'<p><img src="{e(c.overlay)}" alt="time histories"></p>' if c.overlay else f"<p>{e(c.overlay_note)}</p>")
    body.append("<h2>Summary</h2>")
    body.append(c.summary.to_html(index=False, na_rep="", float_format=lambda v: f"{v:.6g}", border=0))
    if c.definitions:
        body.append("<h2>Metric definitions</h2><ul>")
        body += [f"<li><code>{e(m)}</code>: {e(text)}</li>" for m, text in c.definitions]
        body.append("</ul>")
    return (
        '<!DOCTYPE html>\n<html><head><meta charset="utf-8">'
        f"<title>{e(c.title)}</title>"
        "<style>body{font-family:sans-serif;max-width:80em;margin:auto}"
        "table{border-collapse:collapse;font-size:small}"
        "td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}img{max-width:100%}</style>"
        "</head><body>\n" + "\n".join(body) + "\n</body></html>\n"
    )


def _linked(summary: pd.DataFrame, batch_dir: Path, out_dir: Path) -> pd.DataFrame:
    """The summary with its ``csv`` column turned into Markdown links relative to the report."""
    if "csv" not in summary.columns:
        return summary

    def link(value: object) -> object:
        if not isinstance(value, str) or not value:
            return value
        return f"[{value}]({_rel(batch_dir / value, out_dir)})"

    return summary.assign(csv=summary["csv"].map(link))


def _overlay(summary: pd.DataFrame, batch_dir: Path, plots_dir: Path, max_overlay: int) -> tuple[Path | None, str]:
    """The overlaid time histories of the complete runs, or why there are none."""
    if "csv" not in summary.columns:
        return None, "No time histories: the summary has no `csv` column."
    rows = summary
    if "status" in rows.columns:
        rows = rows[rows["status"] == "complete"]
    rows = rows[rows["csv"].notna()]
    if rows.empty:
        return None, "No time histories: no complete run."
    if len(rows) > max_overlay:
        return None, (
            f"No overlaid time histories: {len(rows)} complete runs, more than {max_overlay}; plot a selection with `cosim plot`."
        )
    try:
        results = load_results(batch_dir / str(p) for p in rows["csv"])
        path = plots_dir / "time-histories.png"
        plot_results(results, path=path, title=batch_dir.name or None)
    except ResultError as exc:
        return None, f"No time histories: {exc}"
    return path, ""
