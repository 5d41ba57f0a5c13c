"""The scenario commands: ``cosim run``, ``cosim validate`` and ``cosim waves``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from cosim.cli.arguments import add_command, output_path_type, positive_float_type, timeout_type
from cosim.errors import EXIT_OK, InputError

__all__ = ["register"]


def _prepare_each(files: list[str], *, output: str | None = None) -> tuple[list[tuple[str, Any]], list[str]]:
    """Load and prepare every scenario file, and check where each will write; nothing runs.

    Returns the prepared scenarios by file, and the problems of all files (each naming its
    file), so that one bad file does not hide the next. ``output`` is ``cosim run -o``.
    """
    from cosim.scenario import load_scenario
    from cosim.sim.output_paths import input_files, output_problems, written_files
    from cosim.sim.prepare import DesignCache, prepare
    from cosim.sim.result_files import reserved_name_problem

    designs = DesignCache()  # scenarios that differ only in their waves or output share one design
    scenario_files = {Path(f): "a scenario file of this command" for f in files}
    prepared: list[tuple[str, Any]] = []
    problems: list[str] = []
    # Every file each run may write (complete or incomplete, CSV or JSON), so that 'out/x' and
    # 'out/x.csv', or 'x' and 'x.incomplete', are seen to be one result before anything runs.
    written_by: dict[Path, str] = {}
    for file in files:
        try:
            scenario = load_scenario(file)
            if output:
                target = Path(output)
                scenario = scenario.with_output(target if len(files) == 1 else target / scenario.output.csv.name)
            ready = prepare(scenario, designs=designs)
            key = "-o" if output else "output.csv"
            inputs = {**scenario_files, Path(file): "the scenario file itself", **input_files(ready)}
            files_written = written_files(scenario.output.csv)
            found = output_problems(files_written, inputs=inputs, key=key)
            reserved = reserved_name_problem(scenario.output.csv)
            if reserved:
                found.append(f"{key}: {reserved}")
            clashes: dict[str, Path] = {}  # the other scenario -> the first file both would write
            for path in files_written:
                if written_by.get(path, file) != file:
                    clashes.setdefault(written_by[path], path)
            found += [f"{key}: {path} is written by {other} too; give each scenario its own output.csv" for other, path in clashes.items()]
            written_by.update(dict.fromkeys(files_written, file))
            if found:
                raise InputError([f"{file}: {p}" for p in found])
        except InputError as error:
            problems += error.problems
            continue
        prepared.append((file, ready))
    return prepared, problems


def _cmd_validate(args: argparse.Namespace) -> int:
    """Check scenario files: schema, shapes, the controller design, the FMUs, the plant map and where
    the results would go; or SSP systems (.ssp, .ssd files), as cosim run checks them. Nothing runs.
    Every file is checked; the problems of all bad files are reported at the end."""
    from cosim.cli.export import validate_systems

    scenarios, problems = validate_systems(args.scenarios)  # .ssp and .ssd files: docs/ssp.md
    prepared, more = _prepare_each(scenarios)
    problems += more
    for file, ready in prepared:
        design = ready.design
        summary = f"controller {ready.scenario.controller.type}"
        if design is not None:
            worst = max(e.real for e in design.closed_loop_eigenvalues)
            summary += f", closed-loop eigenvalues Re <= {worst:.6g}"
        print(f"{file}: valid ({summary})")
    if problems:
        raise InputError(problems)
    return EXIT_OK


def _cmd_run(args: argparse.Namespace) -> int:
    """Run scenarios in closed loop and write each one's CSV and metadata JSON (output.csv of the
    scenario); or run SSP systems (.ssp, .ssd files). Every scenario file is checked first, as by
    cosim validate: if any has a problem, none runs. Each run has a process of its own, so an FMU
    that crashes or hangs ends only its run, which keeps its rows."""
    from cosim.cli.export import run_systems
    from cosim.cli.runs import report_run
    from cosim.sim.isolated import ScenarioJob, run_isolated

    if (systems_status := run_systems(args)) is not None:  # .ssp and .ssd files: docs/ssp.md
        return systems_status
    prepared, problems = _prepare_each(args.scenarios, output=args.output)
    if problems:
        raise InputError(problems)
    status = EXIT_OK
    for _, ready in prepared:
        outcome = run_isolated(ScenarioJob(ready, headline=True), timeout=args.timeout)
        status = max(status, report_run(ready.scenario.name, outcome))
    return status


def _cmd_waves(args: argparse.Namespace) -> int:
    """Draw the sea state of a scenario's disturbance.spectrum: the spectrum, the components and a
    force sample."""
    from cosim.post.sea_state_figure import plot_waves
    from cosim.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    disturbance = scenario.document.get("disturbance") or {}
    if "spectrum" not in disturbance:
        raise InputError(f"{args.scenario}: disturbance.spectrum: required by 'cosim waves' (the scenario gives explicit G, H, xi0)")
    out = Path(args.output)
    plot_waves(
        disturbance["spectrum"],
        path=out,
        depth=disturbance.get("depth"),
        speed=disturbance.get("speed"),
        heading=disturbance.get("heading"),
        where="disturbance.spectrum",
    )
    print(f"wrote {out}")
    return EXIT_OK


def register(commands: Any) -> None:
    """Add ``validate``, ``run`` and ``waves`` to the ``cosim`` command."""
    validate = add_command(commands, "validate", _cmd_validate, summary="check scenario files (or SSP systems) without running them")
    validate.add_argument("scenarios", nargs="+", metavar="SCENARIO.yaml", help="scenario files or SSP systems; every one is checked")

    run = add_command(commands, "run", _cmd_run, summary="run scenarios and write CSV + metadata JSON")
    run.add_argument(
        "scenarios", nargs="+", metavar="SCENARIO.yaml", help="scenario files (or SSP systems); all are checked before any runs"
    )
    run.add_argument(
        "-o",
        "--output",
        type=output_path_type,
        metavar="PATH",
        help="CSV path (one scenario) or directory (several); default: each scenario's output.csv",
    )
    run.add_argument(
        "--timeout",
        type=timeout_type,
        metavar="SECONDS",
        help="stop a run past this wall time (incomplete, its rows kept); one stuck in an FMU call is killed (default none)",
    )
    run.add_argument("--stop", type=float, metavar="T", help="SSP systems only: the stop time (default the SSD's stopTime)")
    run.add_argument(
        "--step", type=positive_float_type, metavar="H", help="SSP systems only: the step size (default the SSD's OSP annotation)"
    )
    run.add_argument(
        "--tolerance",
        type=positive_float_type,
        metavar="TOL",
        help="SSP systems only: the relative tolerance of every FMU's solver (default the SSD's, else each FMU's own)",
    )

    waves = add_command(commands, "waves", _cmd_waves, summary="plot a scenario's sea state: spectrum, components, force sample")
    waves.add_argument("scenario", metavar="SCENARIO.yaml", help="a scenario whose disturbance is a spectrum")
    waves.add_argument("-o", "--output", default="waves.png", metavar="FILE", help="the image (default waves.png)")
