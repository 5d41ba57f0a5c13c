"""The commands that take the loop elsewhere: ``cosim export-controller``, ``cosim export``, and
``cosim run`` on SSP systems (``docs/ssp.md``, ``docs/cli.md``).

``cosim export-controller SCENARIO.yaml -o CONTROLLER.fmu`` writes the scenario's designed
controller and observer as an FMI 2.0 Co-Simulation FMU; ``cosim export SCENARIO.yaml -o
STUDY.ssp`` writes the closed loop (plant, waves, controller) as an SSP 1.0 archive; ``cosim run
STUDY.ssp`` runs any SSP 1.0 system of Co-Simulation FMUs in the workbench's master
(:func:`run_systems`, called by ``cosim run`` for ``.ssp`` and ``.ssd`` files).
"""

from __future__ import annotations

import argparse
import sys
from contextlib import ExitStack
from pathlib import Path
from typing import Any

from cosim.cli.arguments import add_command, output_path_type
from cosim.errors import EXIT_OK, InputError

__all__ = ["register", "run_systems", "validate_systems"]

#: ``--delay`` choices: how the exported controller meets a standard master's one-step delay.
DELAY_CHOICES = {"predict": True, "accept": False}


def _prepared(file: str, output: str) -> Any:
    """The prepared scenario of ``file``, once ``output`` is known to be a file it may write: not
    one of its inputs (the scenario, an FMU: the same file by device and inode, as for ``cosim
    run``), not a directory, in a directory that can be written."""
    from cosim.scenario import load_scenario
    from cosim.sim.output_paths import input_files, output_problems
    from cosim.sim.prepare import prepare

    prepared = prepare(load_scenario(file))
    inputs = {Path(file): "the scenario file itself", **input_files(prepared)}
    problems = output_problems([Path(output)], inputs=inputs, key="-o")
    if problems:
        raise InputError([f"{file}: {p}" for p in problems])
    return prepared


def _print_warnings(warnings: list[str]) -> None:
    for warning in warnings:
        print(f"  warning: {warning}", file=sys.stderr)


def _cmd_export_controller(args: argparse.Namespace) -> int:
    """Write a scenario's designed controller and observer as an FMI 2.0 Co-Simulation FMU (C, sources
    inside): inputs w, q, theta, z and F_w .. F_z (and xi[i] for the ideal feedforward), outputs
    delta_s and xi_hat[i], the gains and matrices as parameters, the design in its description and
    resources/design.json."""
    from cosim.ssp.controller_fmu import export_controller

    prepared = _prepared(args.scenario, args.output)
    exported = export_controller(prepared, Path(args.output), predict=DELAY_CHOICES[args.delay])
    law = exported.law
    print(f"{prepared.scenario.name}: wrote {exported.path}")
    print(f"  {prepared.scenario.controller.type}, feedforward {law.feedforward}, h = {law.h:g} s, delay: {args.delay}")
    _print_warnings(exported.warnings)
    return EXIT_OK


def _cmd_export(args: argparse.Namespace) -> int:
    """Write a scenario's closed loop as an SSP 1.0 archive: SystemStructure.ssd with the components
    plant, waves and controller, their FMUs in resources/, the scenario's start values, the
    connections and the default experiment (the step size in the Open Simulation Platform's
    annotation), ready for libcosim or cosim run."""
    from cosim.ssp.export import export_study

    prepared = _prepared(args.scenario, args.output)
    study = export_study(prepared, Path(args.output), predict=DELAY_CHOICES[args.delay])
    print(f"{prepared.scenario.name}: wrote {study.path}")
    print("  components " + ", ".join(f"{c.name} ({Path(c.source).name})" for c in study.system.components))
    print(
        f"  {len(study.system.connections)} connections, t = {study.system.experiment.start:g} .. {study.system.experiment.stop:g} s, h = {study.law.h:g} s, delay: {args.delay}"
    )
    _print_warnings(study.warnings)
    return EXIT_OK


def _output_path(file: Path, args: argparse.Namespace, *, several: bool) -> Path:
    """``-o`` (a CSV for one system, a directory for several), else ``results/<stem>.csv`` beside it."""
    if args.output is None:
        return file.parent / "results" / f"{file.stem}.csv"
    output = Path(args.output)
    return output / f"{file.stem}.csv" if several else output


def _grid_note(system: Any) -> str:
    """The time grid a system runs on without options, or what ``cosim run`` will need."""
    experiment = system.experiment
    missing = [option for option, value in (("--stop T", experiment.stop), ("--step H", experiment.step)) if value is None]
    if missing:
        return f"cosim run needs {' and '.join(missing)}"
    return f"t = {experiment.start:g} .. {experiment.stop:g} s, h = {experiment.step:g} s"


def validate_systems(files: list[str]) -> tuple[list[str], list[str]]:
    """``cosim validate`` for SSP systems: each ``.ssp`` and ``.ssd`` of ``files`` is read and
    checked as ``cosim run`` checks it (every FMU located, connectors, bindings, connections, the
    time grid), and ``FILE: valid (...)`` printed for a good one.

    Returns the other files (scenarios, for the caller) and the problems of the bad systems.
    """
    from cosim.ssp import SSP_SUFFIXES

    if not any(Path(file).suffix.lower() in SSP_SUFFIXES for file in files):
        return list(files), []  # the SSP reader is not even loaded
    from cosim.ssp.reading import open_system
    from cosim.ssp.running import time_grid

    others, problems = [], []
    for file in files:
        if Path(file).suffix.lower() not in SSP_SUFFIXES:
            others.append(file)
            continue
        try:
            with open_system(file) as system:
                experiment = system.experiment
                if experiment.stop is not None and experiment.step is not None:
                    time_grid(system, stop=None, step=None)
                size = f"{len(system.components)} components, {len(system.connections)} connections"
                print(f"{file}: valid (SSP system {system.name}: {size}, {_grid_note(system)})")
        except InputError as error:
            problems += error.problems
    return others, problems


def run_systems(args: argparse.Namespace) -> int | None:
    """``cosim run`` for SSP systems: the exit code, or None when no file is one (then ``cosim run``
    runs its scenario files, and ``--stop``, ``--step`` and ``--tolerance`` are refused).

    Every system is read and checked before any runs, so bad input (exit 2) runs and writes nothing.
    """
    from cosim.ssp import SSP_SUFFIXES

    files = [Path(f) for f in args.scenarios]
    systems = [f for f in files if f.suffix.lower() in SSP_SUFFIXES]
    if not systems:
        options = (("--stop", args.stop), ("--step", args.step), ("--tolerance", args.tolerance))
        given = [option for option, value in options if value is not None]
        if given:
            raise InputError(
                f"{', '.join(given)}: for SSP systems (.ssp, .ssd) only; a scenario's times are its time.stop and time.step, "
                "its FMUs' tolerances plant.tolerance and disturbance.tolerance"
            )
        return None
    if len(systems) != len(files):
        scenarios = [str(f) for f in files if f not in systems]
        raise InputError(
            f"cosim run: give scenario files or SSP systems (.ssp, .ssd), not both; scenario files here: {', '.join(scenarios)}"
        )
    from cosim.cli.runs import report_run
    from cosim.sim.isolated import run_isolated
    from cosim.ssp.reading import open_system

    status = EXIT_OK
    with ExitStack() as stack:
        opened = [stack.enter_context(open_system(f)) for f in files]
        jobs = _system_jobs(files, opened, args)
        for job in jobs:
            outcome = run_isolated(job, timeout=args.timeout)
            status = max(status, report_run(job.name, outcome))
    return status


def _system_jobs(files: list[Path], systems: list[Any], args: argparse.Namespace) -> list[Any]:
    """Every system made ready to run (grid, tolerance, size, output), each problem of each at
    once; nothing runs and nothing is written when one has a problem."""
    from cosim.sim.output_paths import output_problems, written_files
    from cosim.sim.result_files import reserved_name_problem
    from cosim.ssp.running import SystemJob

    jobs, problems = [], []
    written_by: dict[Path, Path] = {}
    for file, system in zip(files, systems):
        csv = _output_path(file, args, several=len(files) > 1).resolve()
        key = "-o" if args.output else "the result"
        try:
            job = SystemJob(system, csv=csv, stop=args.stop, step=args.step, tolerance=args.tolerance)
        except InputError as error:
            problems += error.problems
            continue
        inputs = {file.resolve(): "the system file itself"}
        inputs.update({c.fmu.path: f"the FMU of component {c.name}" for c in system.components if c.fmu is not None})
        found = output_problems(written_files(csv), inputs=inputs, key=key)
        if (reserved := reserved_name_problem(csv)) is not None:
            found.append(f"{key}: {reserved}")
        found += [f"{key}: {path} is written by {written_by[path]} too" for path in written_files(csv) if path in written_by][:1]
        written_by.update(dict.fromkeys(written_files(csv), file))
        if found:
            problems += [f"{file}: {p}" for p in found]
            continue
        jobs.append(job)
    if problems:
        raise InputError(problems)
    return jobs


def register(commands: Any) -> None:
    """Add ``export-controller`` and ``export`` to the ``cosim`` command."""
    delay_help = (
        "predict: compensate the one-step delay of a standard master with the design model's prediction; accept: do not (default predict)"
    )
    controller = add_command(
        commands, "export-controller", _cmd_export_controller, summary="write a scenario's controller and observer as an FMI 2.0 CS FMU"
    )
    controller.add_argument("scenario", metavar="SCENARIO.yaml")
    controller.add_argument("-o", "--output", required=True, type=output_path_type, metavar="CONTROLLER.fmu", help="the FMU to write")
    controller.add_argument("--delay", choices=sorted(DELAY_CHOICES), default="predict", help=delay_help)

    export = add_command(commands, "export", _cmd_export, summary="write a scenario's closed loop as an SSP 1.0 archive")
    export.add_argument("scenario", metavar="SCENARIO.yaml")
    export.add_argument("-o", "--output", required=True, type=output_path_type, metavar="STUDY.ssp", help="the archive to write")
    export.add_argument("--delay", choices=sorted(DELAY_CHOICES), default="predict", help=delay_help)
