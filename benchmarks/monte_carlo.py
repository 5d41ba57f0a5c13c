"""Monte Carlo of long seas: runs per second of `cosim batch` against the code before the wave.

Issue 13's last target: a 200-run Monte Carlo of 30-minute seas on 2 workers, runs per second
against today's code path, >= 4x. The sea is long_sea.py's: scenarios/sea-states/remus-jonswap-odrc.yaml
with time.stop = 1800 and disturbance.spectrum.components = 16 (180 000 steps, every column
recorded). The batch file draws disturbance.spectrum.seed from `integers: [0, 1000000]` (a fixed
monte_carlo.seed), so run i meets the same sea in every batch of at least i + 1 runs.

Two paths, each one `cosim batch BATCH.yaml --workers W -q` in a fresh process:

  new  this checkout as installed in the venv (`cosim` next to this python), or with --new-rev REV
       a `git archive` of REV on PYTHONPATH;
  old  a `git archive` of --old-rev (default dba2d9e, the last commit before the performance work)
       on PYTHONPATH, run by the same interpreter as `python -m cosim.cli`, with its FMUs built
       from its own fmus/ into an FMU cache in the temporary folder.

Each path first validates the timed batch (`--dry-run`) and runs a warm-up batch of 2 short runs
(10 s of sea), so FMU builds, the native library and bytecode caches are not timed. The timed
batches run one after the other, old first; --runs runs on the new path and --old-runs on the old
one (about 10 s and 1 GB per run per worker), and the two are compared by runs per second.

Wall time is the `cosim batch` process's, start to exit (imports, expansion, validation, the pool,
every run, the summary); "in batch" is the time the command reports for running the batch. Memory
is sampled every second over the process and all its descendants (forkserver, workers) from
/proc/PID/smaps_rollup: the peak of the summed PSS (shared pages counted once) and the largest RSS
of one process. Every run's CSV (263 MB) is deleted once its JSON is written, except run 0's,
so the disk holds a few of them rather than 53 GB for 200 runs (--keep-csv keeps them all).

Afterwards: the runs both paths made are the same runs (seed and time grid from their metadata);
run 0's CSVs are compared value by value (the integrator and the step rounding changed in the
wave, so they agree to rounding, not to the bit) and the headline metrics of every shared run.

The children run without PYTHONDONTWRITEBYTECODE (see child_process.py).

Usage: python benchmarks/monte_carlo.py [--runs 200] [--old-runs 20] [--workers 2]
                                         [--old-rev dba2d9e] [--new-rev REV] [--keep-csv]
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import resource
import shlex
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from child_process import COSIM, child_environment

ROOT = Path(__file__).resolve().parent.parent
BASE = ROOT / "scenarios" / "sea-states" / "remus-jonswap-odrc.yaml"
STOP, COMPONENTS, STEP = 1800.0, 16, 0.01
MC_SEED = 2015
WARMUP_STOP = 10.0
TARGET = 4.0
COMPARED_METRICS = ("iae_z", "rms_z", "max_abs_z", "rms_theta", "rms_delta_s", "fraction_saturated_delta_s", "cost_average")


# -- the files --------------------------------------------------------------------------------


def write_base(folder: Path) -> Path:
    """The 30-minute, 16-component sea as a scenario file of its own in ``folder``."""
    base = yaml.safe_load(BASE.read_text())
    base["time"].update(stop=STOP, step=STEP)
    base["disturbance"]["spectrum"]["components"] = COMPONENTS
    base["output"] = {"csv": str(folder / "single.csv")}  # unused: a batch writes into output.dir
    path = folder / "base.yaml"
    path.write_text(yaml.safe_dump(base, sort_keys=False))
    return path


def write_batch(folder: Path, name: str, *, runs: int, stop: float | None = None) -> Path:
    """A Monte Carlo batch over the spectrum seed on ``base.yaml``, writing into ``folder/name``."""
    document: dict[str, Any] = {"base": "base.yaml"}
    if stop is not None:
        document["set"] = {"time.stop": stop}
    document["monte_carlo"] = {"runs": runs, "seed": MC_SEED, "draw": {"disturbance.spectrum.seed": {"integers": [0, 1000000]}}}
    document["output"] = {"dir": name}
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return path


# -- the code paths ---------------------------------------------------------------------------


@dataclass
class CodePath:
    """How to run `cosim` of one version of the code."""

    label: str
    revision: str  # a commit, or "working tree"
    tree: Path | None  # a git archive on PYTHONPATH, or None for the installed checkout
    fmu_cache: Path | None = None  # COSIM_FMU_CACHE for this path, or None for the default

    def command(self, *arguments: str) -> list[str]:
        if self.tree is None:
            return [str(COSIM), *arguments]
        return [sys.executable, "-m", "cosim.cli", *arguments]

    def environment(self) -> dict[str, str]:
        environment = child_environment()
        if self.tree is not None:
            environment["PYTHONPATH"] = str(self.tree)
        if self.fmu_cache is not None:
            environment["COSIM_FMU_CACHE"] = str(self.fmu_cache)
        return environment

    def shown(self, *arguments: str) -> str:
        """The command as a shell would take it, with the variables that differ from the parent's."""
        prefix = ["env", "-u", "PYTHONDONTWRITEBYTECODE"]
        if self.tree is not None:
            prefix.append(f"PYTHONPATH={self.tree}")
        if self.fmu_cache is not None:
            prefix.append(f"COSIM_FMU_CACHE={self.fmu_cache}")
        return shlex.join(prefix + self.command(*arguments))


def git(*arguments: str) -> str:
    return subprocess.run(["git", "-C", str(ROOT), *arguments], check=True, capture_output=True, text=True).stdout.strip()


def archive(revision: str, into: Path) -> str:
    """``git archive`` of ``revision`` extracted into ``into``; its short commit."""
    commit = git("rev-parse", "--short", f"{revision}^{{commit}}")
    into.mkdir(parents=True)
    with subprocess.Popen(["git", "-C", str(ROOT), "archive", commit], stdout=subprocess.PIPE) as producer:
        subprocess.run(["tar", "-x", "-C", str(into)], stdin=producer.stdout, check=True)
    if producer.returncode != 0:
        raise RuntimeError(f"git archive {commit} failed")
    return commit


def check_imports(path: CodePath, cwd: Path) -> None:
    """The path's interpreter imports the package from where it should."""
    probe = path.command()[:1] if path.tree is not None else [sys.executable]
    found = subprocess.run(
        [*probe, "-c", "import cosim; print(cosim.__file__)"], cwd=cwd, env=path.environment(), capture_output=True, text=True, check=True
    ).stdout.strip()
    expected = (path.tree or ROOT) / "cosim" / "__init__.py"
    if Path(found).resolve() != expected.resolve():
        raise RuntimeError(f"{path.label}: imports cosim from {found}, expected {expected}")


# -- a timed batch ----------------------------------------------------------------------------


@dataclass
class Watch:
    """Peak memory of a process tree, and the CSVs deleted as their runs complete."""

    root: int
    output_dir: Path
    keep: re.Pattern[str]  # the run names whose CSV stays
    delete: bool
    peak_pss_mb: float = 0.0
    peak_rss_mb: float = 0.0
    deleted: int = 0
    seen: set[str] = field(default_factory=set)
    stop: threading.Event = field(default_factory=threading.Event)

    def tree(self) -> list[int]:
        """The root and its descendants, from /proc/PID/task/TID/children."""
        found, todo = [], [self.root]
        while todo:
            pid = todo.pop()
            found.append(pid)
            try:
                for task in os.listdir(f"/proc/{pid}/task"):
                    with open(f"/proc/{pid}/task/{task}/children") as opened:
                        todo += [int(child) for child in opened.read().split()]
            except OSError:  # gone meanwhile
                continue
        return found

    def sample(self) -> None:
        pss = 0.0
        for pid in self.tree():
            try:
                with open(f"/proc/{pid}/smaps_rollup") as opened:
                    fields = dict(line.split(":", 1) for line in opened if line[:1].isupper() and ":" in line)
            except OSError:
                continue
            rss_kb = int(fields.get("Rss", "0 kB").split()[0])
            pss += int(fields.get("Pss", "0 kB").split()[0]) / 1e3 * 1.024
            self.peak_rss_mb = max(self.peak_rss_mb, rss_kb * 1.024 / 1e3)
        self.peak_pss_mb = max(self.peak_pss_mb, pss)

    def clean(self) -> None:
        if not self.delete or not self.output_dir.is_dir():
            return
        for meta in self.output_dir.glob("*.json"):  # written last, after the run's CSV
            name = meta.stem
            if name in self.seen or name.endswith(".incomplete"):
                continue
            self.seen.add(name)
            if not self.keep.search(name) and (self.output_dir / f"{name}.csv").exists():
                (self.output_dir / f"{name}.csv").unlink()
                self.deleted += 1

    def run(self) -> None:
        while not self.stop.wait(1.0):
            self.sample()
            self.clean()


@dataclass(frozen=True)
class Timed:
    path: CodePath
    runs: int
    workers: int
    seconds: float  # the process, start to exit
    in_batch: float  # as the command reports it
    one_run: float  # median wall_time_s of a run in its worker
    peak_pss_mb: float
    peak_rss_mb: float
    deleted: int  # CSVs deleted as their runs completed
    watch_cpu: float  # CPU time of this process meanwhile (the watch: memory samples, deletions) [s]
    load_before: str
    load_after: str
    command: str
    output_dir: Path


def uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def run_batch(path: CodePath, batch: Path, workers: int, *, keep: re.Pattern[str], delete: bool, children: list[subprocess.Popen]) -> Timed:
    arguments = ("batch", str(batch), "--workers", str(workers), "-q")
    output_dir = batch.with_suffix("")
    load_before = uptime()
    cpu_before = resource.getrusage(resource.RUSAGE_SELF)
    began = time.perf_counter()
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        process = subprocess.Popen(
            path.command(*arguments), cwd=batch.parent, env=path.environment(), stdout=out, stderr=err, start_new_session=True
        )
        children.append(process)
        watch = Watch(process.pid, output_dir, keep, delete)
        watcher = threading.Thread(target=watch.run, daemon=True)
        watcher.start()
        process.wait()
        seconds = time.perf_counter() - began
        cpu_after = resource.getrusage(resource.RUSAGE_SELF)
        watch.stop.set()
        watcher.join()
        watch.clean()
        children.remove(process)
        out.seek(0)
        err.seek(0)
        stdout, stderr = out.read().decode(), err.read().decode()
    if process.returncode != 0:
        raise RuntimeError(f"{path.shown(*arguments)} exited with {process.returncode}:\n{stdout}\n{stderr[-3000:]}")
    reported = re.search(r"\) in ([0-9.]+) s", stdout)
    rows = summary(output_dir)
    statuses = {row["status"] for row in rows}
    if statuses != {"complete"}:
        raise RuntimeError(f"{path.label}: not every run complete: {sorted(statuses)}")
    return Timed(
        path,
        len(rows),
        workers,
        seconds,
        float(reported.group(1)) if reported else float("nan"),
        statistics.median(float(row["wall_time_s"]) for row in rows),
        watch.peak_pss_mb,
        watch.peak_rss_mb,
        watch.deleted,
        cpu_after.ru_utime + cpu_after.ru_stime - cpu_before.ru_utime - cpu_before.ru_stime,
        load_before,
        uptime(),
        path.shown(*arguments),
        output_dir,
    )


def summary(output_dir: Path) -> list[dict[str, str]]:
    with (output_dir / "summary.csv").open(newline="") as opened:
        return list(csv.DictReader(opened))


def run_quietly(path: CodePath, cwd: Path, *arguments: str, children: list[subprocess.Popen]) -> str:
    process = subprocess.Popen(
        path.command(*arguments),
        cwd=cwd,
        env=path.environment(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    children.append(process)
    output, _ = process.communicate()
    children.remove(process)
    if process.returncode != 0:
        raise RuntimeError(f"{path.shown(*arguments)} exited with {process.returncode}:\n{output[-3000:]}")
    return output


# -- the same runs, the same numbers ----------------------------------------------------------


def run_metadata(output_dir: Path) -> dict[int, dict[str, Any]]:
    """Each run's metadata by its Monte Carlo sample index."""
    found = {}
    for meta in output_dir.glob("*.json"):
        data = json.loads(meta.read_text())
        found[int(data["batch"]["sample"])] = data
    return found


def same_runs(new: Timed, old: Timed) -> tuple[int, list[str]]:
    """How many runs both made, and the differences in what they ran (none expected)."""
    new_meta, old_meta = run_metadata(new.output_dir), run_metadata(old.output_dir)
    shared = sorted(set(new_meta) & set(old_meta))
    problems = []
    for i in shared:
        a, b = new_meta[i], old_meta[i]
        if a["batch"]["overrides"] != b["batch"]["overrides"]:
            problems.append(f"run {i}: overrides {a['batch']['overrides']} (new) against {b['batch']['overrides']} (old)")
        for key in ("start", "stop", "step"):
            if a["scenario"]["time"][key] != b["scenario"]["time"][key]:
                problems.append(f"run {i}: time.{key} {a['scenario']['time'][key]} against {b['scenario']['time'][key]}")
        sea_a, sea_b = a["scenario"]["disturbance"]["spectrum"], b["scenario"]["disturbance"]["spectrum"]
        for key in sorted(set(sea_a) & set(sea_b)):
            if sea_a[key] != sea_b[key]:
                problems.append(f"run {i}: disturbance.spectrum.{key} {sea_a[key]} against {sea_b[key]}")
    return len(shared), problems


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    import polars as pl

    frame = pl.read_csv(path, infer_schema_length=0).cast(pl.Float64)
    return frame.columns, frame.to_numpy()


def compare_csv(new_csv: Path, old_csv: Path) -> list[str]:
    """Run 0 of both paths, value by value."""
    new_columns, a = read_csv(new_csv)
    old_columns, b = read_csv(old_csv)
    if new_columns != old_columns or a.shape != b.shape:
        return [f"columns or shape differ: {len(new_columns)} columns x {a.shape[0]} rows against {len(old_columns)} x {b.shape[0]}"]
    scale = np.maximum(np.max(np.abs(b), axis=0), np.finfo(float).tiny)
    by_column = np.max(np.abs(a - b), axis=0) / scale
    worst = int(np.argmax(by_column))
    nonzero = np.abs(b) > 1e-6 * scale
    elementwise = np.where(nonzero, np.abs(a - b) / np.where(nonzero, np.abs(b), 1.0), 0.0)
    row, column = np.unravel_index(int(np.argmax(elementwise)), elementwise.shape)
    lines = [
        f"run 0's CSV, {a.shape[1]} columns x {a.shape[0]} rows: bit-identical: {'yes' if np.array_equal(a, b) else 'no'}; "
        f"time column identical: {'yes' if np.array_equal(a[:, 0], b[:, 0]) else 'no'}",
        f"  largest difference relative to the column's largest magnitude: {by_column[worst]:.2e} ({new_columns[worst]})",
        f"  largest elementwise relative difference (values above 1e-6 of their column's largest): "
        f"{elementwise[row, column]:.2e} ({new_columns[column]} at t = {b[row, 0]:g} s: {b[row, column]:.6g}, its column's largest {scale[column]:.3g})",
    ]
    for rtol in (1e-12, 1e-9, 1e-6):
        atol = rtol * scale
        lines.append(
            f"  np.allclose(new, old, rtol={rtol:g}, atol={rtol:g} x column scale): {bool(np.all(np.abs(a - b) <= atol + rtol * np.abs(b)))}"
        )
    return lines


def first_csv(output_dir: Path) -> Path:
    """The CSV of run 0 (sample 0) of a batch, from its summary."""
    (row,) = (r for r in summary(output_dir) if int(r["monte_carlo.sample"]) == 0)
    return output_dir / row["csv"]


def compare_metrics(new: Timed, old: Timed) -> str:
    rows_new = {int(r["monte_carlo.sample"]): r for r in summary(new.output_dir)}
    rows_old = {int(r["monte_carlo.sample"]): r for r in summary(old.output_dir)}
    worst, where = 0.0, ""
    for i in sorted(set(rows_new) & set(rows_old)):
        for metric in COMPARED_METRICS:
            x, y = float(rows_new[i][metric]), float(rows_old[i][metric])
            relative = abs(x - y) / abs(y) if y else abs(x - y)
            if relative > worst:
                worst, where = relative, f"{metric} of run {i}"
    shared = len(set(rows_new) & set(rows_old))
    return f"headline metrics ({', '.join(COMPARED_METRICS)}) of the {shared} shared runs: largest relative difference {worst:.2e} ({where or '-'})"


# -- the report -------------------------------------------------------------------------------


def dirty() -> str:
    """What the installed checkout has beyond its commit, in the package, the FMUs and the project."""
    changes = git("status", "--porcelain", "--", "cosim", "fmus", "pyproject.toml")
    return f" + uncommitted changes to {len(changes.splitlines())} files" if changes else ""


def print_timings(timed: list[Timed]) -> None:
    old, new = timed
    ratio = (new.runs / new.seconds) / (old.runs / old.seconds)
    print(
        f"Monte Carlo of 30-min seas: {BASE.relative_to(ROOT)}, time.stop {STOP:g} s, h = {STEP:g} s ({round(STOP / STEP)} steps), "
        f"JONSWAP of {COMPONENTS} components, every column recorded"
    )
    print(
        f"disturbance.spectrum.seed drawn from integers [0, 1000000), monte_carlo.seed {MC_SEED}; each path one fresh `cosim batch` process"
    )
    print(f"{datetime.now(UTC):%Y-%m-%d %H:%M} UTC, {os.cpu_count()} CPUs, Python {sys.version.split()[0]}")
    print()
    print(
        f"{'path':<4} {'code':<24} {'runs':>5} {'workers':>8} {'wall [s]':>9} {'in batch [s]':>13} {'runs/s':>8} "
        f"{'one run [s]':>12} {'peak PSS [MB]':>14} {'peak RSS/process [MB]':>22}"
    )
    for t in timed:
        print(
            f"{t.path.label:<4} {t.path.revision:<24} {t.runs:>5} {t.workers:>8} {t.seconds:>9.1f} {t.in_batch:>13.1f} "
            f"{t.runs / t.seconds:>8.3f} {t.one_run:>12.2f} {t.peak_pss_mb:>14.0f} {t.peak_rss_mb:>22.0f}"
        )
    print(f"ratio new/old of runs/s: {ratio:.2f}x (target >= {TARGET:g}x: {'met' if ratio >= TARGET else 'MISSED'})")
    print(flush=True)


def print_checks(new: Timed, old: Timed) -> None:
    """The same runs, the same numbers; a check that cannot be made says why."""
    try:
        shared, problems = same_runs(new, old)
        print(f"same runs on both paths (seed, time grid, sea) for the {shared} shared runs: {'yes' if not problems else 'NO'}")
        for problem in problems[:10]:
            print(f"  {problem}")
    except Exception as error:
        print(f"same runs: could not check: {error!r}")
    try:
        for line in compare_csv(first_csv(new.output_dir), first_csv(old.output_dir)):
            print(line)
    except Exception as error:
        print(f"run 0's CSV: could not compare: {error!r}")
    try:
        print(compare_metrics(new, old))
    except Exception as error:
        print(f"headline metrics: could not compare: {error!r}")


def print_commands(timed: list[Timed], keep_csv: bool) -> None:
    if not keep_csv:
        deleted = sum(t.deleted for t in timed)
        print(f"CSVs deleted once their run's JSON was written (all but run 0's of each path): {deleted}")
    print()
    for t in timed:
        print(f"{t.path.label}: {t.command}")
        print(f"  this script's CPU meanwhile (memory samples, deletions): {t.watch_cpu:.1f} s of {t.seconds:.1f} s")
        print(f"  uptime before: {t.load_before}")
        print(f"  uptime after:  {t.load_after}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=200, help="runs on the new path (default 200)")
    parser.add_argument("--old-runs", type=int, default=20, help="runs on the old path (default 20; about 10 s each)")
    parser.add_argument("--workers", type=int, default=2, help="worker processes of each batch (default 2)")
    parser.add_argument("--old-rev", default="dba2d9e", help="the code before the performance work (default dba2d9e)")
    parser.add_argument("--new-rev", help="measure this revision (git archive) instead of the installed checkout")
    parser.add_argument("--keep-csv", action="store_true", help="keep every run's CSV (263 MB each) instead of run 0's only")
    args = parser.parse_args()

    children: list[subprocess.Popen] = []

    def terminated(signum: int, _frame: Any) -> None:
        raise SystemExit(f"stopped by signal {signum}")

    signal.signal(signal.SIGTERM, terminated)
    folder = Path(tempfile.mkdtemp(prefix="cosim-monte-carlo-"))
    try:
        old_tree = folder / "old-tree"
        old = CodePath("old", archive(args.old_rev, old_tree), old_tree, fmu_cache=folder / "old-fmu-cache")
        if args.new_rev:
            new_tree = folder / "new-tree"
            new = CodePath("new", archive(args.new_rev, new_tree), new_tree)
        else:
            new = CodePath("new", git("rev-parse", "--short", "HEAD") + dirty(), None)
        work = folder / "work"
        work.mkdir()
        write_base(work)
        batches = {
            "old": write_batch(work, "old", runs=args.old_runs),
            "new": write_batch(work, "new", runs=args.runs),
        }
        paths = {"old": old, "new": new}
        for label, path in paths.items():
            check_imports(path, work)
            run_quietly(path, work, "batch", str(batches[label]), "--dry-run", children=children)  # the path accepts the files
            warmup = write_batch(work, f"warmup-{label}", runs=2, stop=WARMUP_STOP)
            run_quietly(path, work, "batch", str(warmup), "--workers", str(args.workers), "-q", children=children)
        keep = re.compile(r"_mc0+$")  # run 0, however many digits its batch numbers runs with
        timed = []
        for label in ("old", "new"):
            t = run_batch(paths[label], batches[label], args.workers, keep=keep, delete=not args.keep_csv, children=children)
            timed.append(t)
            print(f"{label}: {t.runs} runs in {t.seconds:.1f} s", file=sys.stderr, flush=True)
        print_timings(timed)
        print_checks(timed[1], timed[0])
        print_commands(timed, args.keep_csv)
    finally:
        for process in children:  # interrupted: stop what this script started, by its process group
            try:
                os.killpg(process.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            process.wait()
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
