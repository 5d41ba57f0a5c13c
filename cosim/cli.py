"""The ``cosim`` command.

Every failure the user can cause ends in one clear message on stderr and a non-zero exit
code, never a traceback: 2 for bad input (a scenario, a result file), 1 for a run that could
not complete (its rows are still written, marked incomplete).
"""

from __future__ import annotations

import argparse
import importlib
import os
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from cosim.errors import CosimError, ResultError, ScenarioError

EXIT_RUN_FAILED = 1
EXIT_BAD_INPUT = 2
# Modules with a register(subparsers) function adding their own subcommands.
EXTRA_COMMANDS = ("cosim.batch_cli", "cosim.fmu_cli", "cosim.post_cli")


def _cmd_build_fmus(args: argparse.Namespace) -> int:
    from cosim.fmu_build import build_all

    for path in build_all(Path(args.out) if args.out else None):
        print(path)
    return 0


def _cmd_validate(args: argparse.Namespace) -> int:
    from cosim.closed_loop import prepare
    from cosim.scenario import load_scenario

    for file in args.scenarios:
        scenario = load_scenario(file)
        prepared = prepare(scenario, source=file)
        design = prepared.design
        summary = f"controller {scenario['controller']['type']}"
        if design is not None:
            worst = max(e.real for e in design.closed_loop_eigenvalues)
            summary += f", closed-loop eigenvalues Re <= {worst:.6g}"
        print(f"{file}: valid ({summary})")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from cosim.closed_loop import prepare, run_prepared
    from cosim.recorder import write_result
    from cosim.scenario import load_scenario

    status = 0
    for file in args.scenarios:
        scenario = load_scenario(file)
        if args.output:
            scenario["output"]["csv"] = str(Path(args.output).resolve()) if len(args.scenarios) == 1 else str(
                (Path(args.output) / Path(scenario["output"]["csv"]).name).resolve()
            )
        prepared = prepare(scenario, source=file)
        outcome = run_prepared(prepared)
        csv_file, json_file = write_result(
            Path(scenario["output"]["csv"]), outcome.columns, outcome.result.data, outcome.metadata
        )
        result = outcome.result
        if result.status == "complete":
            print(f"{scenario['name']}: complete, {result.steps} steps in {outcome.metadata['wall_time_s']:.3f} s")
            print(f"  wrote {csv_file}\n  and   {json_file}")
            _print_headline(csv_file)
        else:
            print(f"{scenario['name']}: INCOMPLETE after {result.steps} steps: {result.reason}", file=sys.stderr)
            print(f"  wrote the rows so far to {csv_file}", file=sys.stderr)
            status = EXIT_RUN_FAILED
    return status


def _print_headline(csv_file: Path) -> None:
    from cosim.metrics import headline_metrics
    from cosim.results import load_result

    metrics = headline_metrics(load_result(csv_file))
    shown = ["iae_z", "rms_z", "max_abs_z", "max_abs_theta", "rms_delta_s", "cost_weighted", "cost_average"]
    print("  " + "  ".join(f"{k} {metrics[k]:.6g}" for k in shown if k in metrics))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cosim", description="FMI 2.0 co-simulation of AUV depth control under waves")
    parser.add_argument("-v", "--verbose", action="store_true", help="show FMU log messages and progress details")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    build = commands.add_parser("build-fmus", help="build every FMU of fmus/ into .fmu files")
    build.add_argument("--out", metavar="DIR", help="output directory (default: the build cache)")
    build.set_defaults(handler=_cmd_build_fmus)

    validate = commands.add_parser("validate", help="check scenario files without running them")
    validate.add_argument("scenarios", nargs="+", metavar="SCENARIO.yaml")
    validate.set_defaults(handler=_cmd_validate)

    run = commands.add_parser("run", help="run scenarios and write CSV + metadata JSON")
    run.add_argument("scenarios", nargs="+", metavar="SCENARIO.yaml")
    run.add_argument("-o", "--output", metavar="PATH", help="CSV path (one scenario) or directory (several)")
    run.set_defaults(handler=_cmd_run)

    # Commands whose argument handling lives beside their implementation.
    for module in EXTRA_COMMANDS:
        try:
            register = importlib.import_module(module).register
        except ModuleNotFoundError as error:
            if error.name != module:
                raise
            continue
        register(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="%(message)s")
    if not args.verbose:
        logging.getLogger("cosim.fmu").setLevel(logging.CRITICAL)  # FMU errors reach the user in the message
    try:
        return args.handler(args)
    except (ScenarioError, ResultError) as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except CosimError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_RUN_FAILED
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (cosim ... | head): stop quietly, and keep Python from
        # complaining again when it flushes stdout at exit.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
