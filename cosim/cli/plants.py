"""The plant commands: ``cosim inspect``, ``cosim linearize``.

``cosim inspect FMU`` prints what a user needs to write a ``plant.map``; ``cosim linearize
PLANT`` prints the plant's A and B about a trim point, and their controllability. FMU is a path
or a built-in name (AuvLinear, AuvNonlinear, WaveExosystem). Bad input raises
:class:`~cosim.errors.InputError`, which the CLI turns into one message and exit code 2.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cosim.cli.arguments import add_command, parse_assignments, positive_float_type
from cosim.errors import EXIT_OK, InputError

__all__ = ["register"]

if TYPE_CHECKING:
    import numpy as np


# ---------------------------------------------------------------------------- inspect


def _cmd_inspect(args: argparse.Namespace) -> int:
    """Show what an FMU offers, to write a scenario's plant.map."""
    from cosim.fmu.ref import find_fmu_file
    from cosim.plant.inspect import describe_fmu, format_description

    description = describe_fmu(find_fmu_file(args.fmu, what="FMU"))
    if args.json:
        print(json.dumps(description, indent=2))
    else:
        print(format_description(description, all_variables=args.all), end="")
    return EXIT_OK


# ---------------------------------------------------------------------------- linearize


def _name_map(args: argparse.Namespace) -> dict[str, Any]:
    names = parse_assignments(args.map, "--map", kind="name")
    units = parse_assignments(args.unit, "--unit", kind="name")
    scales = parse_assignments(args.scale, "--scale")
    both = sorted(set(units) & set(scales))
    if both:
        raise InputError(f"--unit and --scale: give one of them for {', '.join(both)}, not both")
    result: dict[str, Any] = dict(names)
    for contract, unit in units.items():
        result[contract] = {"name": names.get(contract, contract), "unit": unit}
    for contract, scale in scales.items():
        result[contract] = {"name": names.get(contract, contract), "scale": scale}
    return result


def _cell(value: float, full: bool) -> str:
    if full:
        return repr(float(value))
    text = f"{value:.6f}"
    return "0.000000" if text == "-0.000000" else text


def format_matrix(M: np.ndarray, rows: Sequence[str], columns: Sequence[str], *, full: bool = False) -> list[str]:
    """Right-aligned columns with row and column labels."""
    import numpy as np

    cells = [[_cell(v, full) for v in row] for row in np.atleast_2d(M)]
    width = max([len(c) for c in columns] + [len(c) for row in cells for c in row])
    label = max(len(r) for r in rows)
    lines = ["  " + " " * label + "  " + "  ".join(c.rjust(width) for c in columns)]
    for name, row in zip(rows, cells):
        lines.append("  " + name.ljust(label) + "  " + "  ".join(c.rjust(width) for c in row))
    return lines


def _vector(names: Sequence[str], values: Sequence[float], full: bool) -> str:
    return "[" + ", ".join(f"{n} {repr(float(v)) if full else f'{v:.6g}'}" for n, v in zip(names, values)) + "]"


def _checks(lin: Any) -> list[str]:
    """What was checked over the horizon, and how each input acts."""
    import math

    if not lin.horizon_requested:
        return ["  responses over a horizon: not checked (only all four states can predict them)"]
    amplitudes = " and ".join(f"{a:g}" for a in lin.amplitudes)
    worst = max((e for e in lin.state_errors if not math.isnan(e)), default=0.0)
    lines = [
        f"  checked over {lin.horizon:.3g} s ({round(lin.horizon / lin.sample_step)} samples of {lin.sample_step:g} s; input steps of "
        f"{amplitudes}; tolerance {lin.tolerance:.1%} of each state's peak response): the responses to the initial states "
        f"follow e^(A t) within {worst:.1e}"
    ]
    for model in lin.input_models:
        if model.kind == "none":
            lines.append(f"  {model.input} acts directly: x' = A x + B u predicts its response within {model.probe_error:.1e}")
        elif model.predicts:
            lines.append(
                f"  {model.describe()}: faster than the horizon resolves, x' = A x + B u with the B below predicts its response "
                f"within the tolerance (the probe steps' B, {_plain(model.probe_B)}, does not)"
            )
        else:
            lines.append(f"  {model.describe()}")
    return lines


def _plain(values: Any) -> str:
    return "[" + ", ".join(f"{float(v):.4g}" for v in values) + "]"


def format_linearization(lin: Any, control: Any, *, full: bool = False) -> str:
    """The text ``cosim linearize`` prints."""
    import numpy as np

    from cosim.control.checks import format_complex
    from cosim.control.controllability import controllability

    lines = [f"{Path(lin.fmu).name} linearised about the trim point"]
    lines.append(f"  x* = {_vector(lin.states, lin.x_trim, full)}, u* = {_vector(lin.inputs, lin.u_trim, full)}")
    # The derivative estimate is good to ~1e-10 (truncation tau^2, round-off eps/tau): 1e-6 is zero.
    equilibrium = float(np.abs(lin.f_trim).max(initial=0.0)) <= 1e-6
    lines.append(
        f"  x'(x*, u*) = {_vector(lin.states, lin.f_trim, full)}"
        + ("  (an equilibrium)" if equilibrium else "  (not an equilibrium; the central differences remove this constant term)")
    )
    perturbation = (
        "inputs perturbed from a saved FMU state (fmi2GetFMUstate/fmi2SetFMUstate)"
        if lin.perturbation == "fmu-state"
        else "inputs perturbed by re-initialising"
    )
    lines.append(
        f"  method: {lin.method}; tau {lin.tau:g} s, epsilon {lin.epsilon:g}; {perturbation}; states perturbed "
        f"by re-initialising ({lin.reinitialisation}); {lin.evaluations} evaluations"
    )
    mapped = [
        f"{k} -> {v['name']}" + (f" (x {v['scale']:.10g})" if v["scale"] != 1.0 else "")
        for k, v in lin.variables.items()
        if k != v["name"] or v["scale"] != 1.0
    ]
    if mapped:
        lines.append("  map: " + ", ".join(mapped))
    lines += _checks(lin)
    for warning in lin.warnings:
        lines.append(f"  warning: {warning}")
    lines += ["", f"A  (x' = A x + B u, x = [{', '.join(lin.states)}], u = [{', '.join(lin.inputs)}])"]
    lines += format_matrix(lin.A, lin.states, lin.states, full=full)
    identified = [m.input for m in lin.input_models if not m.predicts and m.kind != "unexplained"]
    lines += ["", "B" + (f"  (the columns of {', '.join(identified)}: what their input dynamics multiply)" if identified else "")]
    lines += format_matrix(lin.B, lin.states, lin.inputs, full=full)
    if lin.predicts:
        lines += ["", f"Controllability: {control.summary()}"]
        lines.append("  open-loop eigenvalues: " + ", ".join(format_complex(e) for e in control.eigenvalues))
        return "\n".join(lines) + "\n"
    lines += ["", "Controllability: not assessed: x' = A x + B u does not predict this plant"]
    for problem in lin.problems():
        lines.append(f"  {problem}")
    augmented = lin.augmented()
    if augmented is not None:
        A, B, names = augmented
        lines += ["", f"With a state for the lag: x = [{', '.join(names)}]"]
        lines += format_matrix(A, names, names, full=full)
        lines += [""]
        lines += format_matrix(B, names, lin.inputs, full=full)
        lines.append(f"  controllability: {controllability(A, B).summary()}")
    return "\n".join(lines) + "\n"


def _cmd_linearize(args: argparse.Namespace) -> int:
    """Linearise a plant FMU (outputs w, q, theta, z; inputs delta_s, F_w..F_z; initial-state
    parameters w0..z0, or mapped names) by finite differences about a trim point."""
    from cosim.fmu.ref import locate_fmu
    from cosim.plant.differences import DEFAULT_AMPLITUDES
    from cosim.plant.linearize import linearize_fmu

    plant = locate_fmu(args.plant, what="PLANT")
    name_map = _name_map(args)
    at = parse_assignments(args.at, "--at")
    parameters = parse_assignments(args.param, "--param", kind="value")
    inputs = tuple(args.input) if args.input else ("delta_s",)
    trimmed = None
    if args.trim:
        from cosim.plant.trim import trim_fmu

        # At the equilibrium with --at fixed: every state there, the ones outside the contract too.
        trimmed = trim_fmu(
            plant, at=at, name_map=name_map, parameters=parameters, source=plant.name, map_key="--map", parameters_key="--param"
        )
        at = trimmed.at
        parameters = parameters | trimmed.other_start_values()
    lin = linearize_fmu(
        plant,
        inputs=inputs,
        parameters=parameters,
        at=at,
        name_map=name_map,
        tau=args.tau,
        epsilon=args.epsilon,
        horizon=args.horizon,
        amplitudes=tuple(args.amplitude) if args.amplitude else DEFAULT_AMPLITUDES,
        tolerance=args.tolerance,
        use_fmu_state=False if args.reinitialise else None,
        source=plant.name,
        map_key="--map",
        parameters_key="--param",
    )
    control = lin.controllability(tol=args.rank_tol)
    if args.json:
        extra: dict[str, Any] = {"controllability": control.to_dict() if lin.predicts else None}
        augmented = lin.augmented()
        if augmented is not None:
            from cosim.control.controllability import controllability

            A, B, names = augmented
            extra["augmented"] = {
                "A": A.tolist(),
                "B": B.tolist(),
                "states": list(names),
                "controllability": controllability(A, B).to_dict(),
            }
        if trimmed is not None:
            extra["trimmed"] = trimmed.to_dict()
        print(json.dumps(lin.to_dict() | extra, indent=2))
    else:
        if trimmed is not None:
            print(format_trim(trimmed, full=args.full, start_values=False), end="\n")
        print(format_linearization(lin, control, full=args.full), end="")
    if not lin.predicts:
        raise InputError(
            f"{plant.name}: {lin.refusal()}; the A and B printed are what the plant's responses give, but a design on "
            f"x = [{', '.join(lin.states)}] needs a model that predicts them (--tolerance accepts a larger deviation)"
        )
    return EXIT_OK


def _number(value: float, full: bool) -> str:
    return repr(float(value)) if full else f"{value:.6g}"


def format_trim(trim: Any, *, full: bool = False, start_values: bool = True) -> str:
    """The text ``cosim trim`` prints (``start_values``: with the block of start values to paste)."""
    fixed = ", ".join(f"{k} = {_number(v, full)}" for k, v in trim.fixed.items()) or "nothing fixed"
    lines = [f"{Path(trim.fmu).name}: an equilibrium with {fixed}"]
    lines.append("  contract states: " + ", ".join(f"{k} {_number(v, full)}" for k, v in trim.x.items()))
    lines.append("  inputs: " + ", ".join(f"{k} {_number(v, full)}" for k, v in trim.u.items()))

    def described(values: Any) -> str:
        return ", ".join(
            f"{k} {_number(v, full)}" + (f" ({trim.descriptions[k]})" if trim.descriptions.get(k) else "") for k, v in values.items()
        )

    if trim.other:
        lines.append(f"  other states: {described(trim.other)}")
    if trim.held:
        lines.append(f"  held at their start values (no derivative depends on them): {described(trim.held)}")
    residual = max((abs(v) for v in trim.residual.values()), default=0.0)
    lines.append(
        f"  solved: {len(trim.residual)} conditions x' = 0 in {trim.unknowns} unknowns by {trim.method}; the largest derivative "
        f"left is {residual:.2g} per s ({trim.evaluations} evaluations)"
    )
    drift = max(trim.drift.values(), default=0.0)
    lines.append(f"  checked by simulation: over {trim.check:g} s from it, the inputs held, no state moved more than {drift:.2g}")
    for warning in trim.warnings:
        lines.append(f"  warning: {warning}")
    if start_values:
        lines += [
            "",
            "Start values at this equilibrium (plant.parameters: initial-state parameters and inputs by the FMU's names)",
            "  parameters:",
        ]
        lines += [f"    {_yaml_key(k)}: {float(v)!r}" for k, v in trim.start_values.items()]
        at = ", ".join(f"{k}: {float(v)!r}" for k, v in trim.at.items())
        lines += ["", f"A design model there: controller.design_model: {{model: linearize, at: {{{at}}}}} with these parameters"]
        lines.append("  (or cosim linearize PLANT --trim with the same --map, --param and --at)")
        lines += [
            "",
            "The loop about this equilibrium (plant.map: the operating point as offsets; z_ref and the CSV then count from it)",
            "  map:",
        ]
        for contract, entry in trim.operating_point.items():
            fields = ", ".join(f"{k}: {_yaml_key(v) if k == 'name' else repr(float(v))}" for k, v in entry.items())
            lines.append(f"    {contract}: {{{fields}}}")
    return "\n".join(lines) + "\n"


def _yaml_key(name: str) -> str:
    import yaml

    try:
        if yaml.safe_load(f"{name}: 1") == {name: 1}:
            return name
    except yaml.YAMLError:
        pass
    return json.dumps(name)


def _cmd_trim(args: argparse.Namespace) -> int:
    """Find an equilibrium of a plant FMU: the inputs and every state with an initial-state parameter."""
    from cosim.fmu.ref import locate_fmu
    from cosim.plant.trim import trim_fmu

    plant = locate_fmu(args.plant, what="PLANT")
    trim = trim_fmu(
        plant,
        at=parse_assignments(args.at, "--at"),
        inputs=tuple(args.input) if args.input else ("delta_s",),
        states=tuple(args.state) if args.state else None,
        name_map=_name_map(args),
        parameters=parse_assignments(args.param, "--param", kind="value"),
        tau=args.tau,
        check=args.check,
        source=plant.name,
        map_key="--map",
        parameters_key="--param",
    )
    if args.json:
        print(json.dumps(trim.to_dict(), indent=2))
    else:
        print(format_trim(trim, full=args.full), end="")
    return EXIT_OK


def _map_options(command: Any) -> None:
    """--map, --unit, --scale, --at and --param, as ``linearize`` and ``trim`` take them."""
    command.add_argument(
        "--map",
        action="append",
        metavar="CONTRACT=NAME",
        help="the FMU's name of a contract variable (repeatable; default: the contract name)",
    )
    command.add_argument(
        "--unit",
        action="append",
        metavar="CONTRACT=UNIT",
        help="the FMU's unit of a contract variable, e.g. theta=deg (default: the contract unit)",
    )
    command.add_argument("--scale", action="append", metavar="CONTRACT=FACTOR", help="FMU value = FACTOR * contract value (default 1)")
    command.add_argument(
        "--param", action="append", metavar="NAME=VALUE", help="FMU start value, by the FMU's name (default: the FMU's own)"
    )


def register(subparsers: Any) -> None:
    """Add ``inspect``, ``linearize`` and ``trim`` to the ``cosim`` command."""
    from cosim.plant.differences import DEFAULT_AMPLITUDES, DEFAULT_EPSILON, DEFAULT_HORIZON, DEFAULT_TAU, DEFAULT_TOLERANCE

    inspect = add_command(
        subparsers, "inspect", _cmd_inspect, summary="show an FMU's interface: kinds, capabilities, variables with units and start values"
    )
    inspect.add_argument("fmu", metavar="FMU", help="an .fmu file or a built-in FMU name")
    inspect.add_argument("--all", action="store_true", help="list every indexed variable instead of one line per array")
    inspect.add_argument("--json", action="store_true", help="print the description as JSON")

    linearize = add_command(
        subparsers, "linearize", _cmd_linearize, summary="linearise a plant FMU about a trim point: A, B and their controllability"
    )
    linearize.add_argument("plant", metavar="PLANT", help="an .fmu file or a built-in FMU name")
    _map_options(linearize)
    linearize.add_argument(
        "--at",
        action="append",
        metavar="NAME=VALUE",
        help="trim point, contract states and inputs (default 0); with --trim, what the equilibrium holds fixed",
    )
    linearize.add_argument("--trim", action="store_true", help="linearise at the equilibrium cosim trim finds (with --at fixed)")
    linearize.add_argument("--input", action="append", metavar="CONTRACT", help="a column of B (repeatable; default delta_s)")
    linearize.add_argument("--tau", type=positive_float_type, default=DEFAULT_TAU, help=f"probe step in s (default {DEFAULT_TAU:g})")
    linearize.add_argument(
        "--epsilon", type=positive_float_type, default=DEFAULT_EPSILON, help=f"perturbation (default {DEFAULT_EPSILON:g})"
    )
    linearize.add_argument(
        "--horizon",
        type=positive_float_type,
        default=DEFAULT_HORIZON,
        help=f"check the responses over this many seconds (default {DEFAULT_HORIZON:g})",
    )
    linearize.add_argument(
        "--amplitude",
        action="append",
        type=positive_float_type,
        metavar="A",
        help="a step amplitude of the inputs for the responses, in contract units (repeatable; default "
        + " and ".join(f"{a:g}" for a in DEFAULT_AMPLITUDES)
        + ")",
    )
    linearize.add_argument(
        "--tolerance",
        type=positive_float_type,
        default=DEFAULT_TOLERANCE,
        help=f"largest deviation from the responses, a fraction of each state's peak (default {DEFAULT_TOLERANCE:g})",
    )
    linearize.add_argument("--reinitialise", action="store_true", help="perturb inputs by re-initialising, not from a saved FMU state")
    linearize.add_argument(
        "--rank-tol",
        type=positive_float_type,
        default=None,
        help="singular values at or below this count as zero in the rank (default: n^2 eps max(|A|_1, |B|_1, 1))",
    )
    linearize.add_argument("--full", action="store_true", help="print every number to full precision")
    linearize.add_argument("--json", action="store_true", help="print the result as JSON")

    trim = add_command(
        subparsers,
        "trim",
        _cmd_trim,
        summary="find an equilibrium of a plant FMU: its inputs and every state, the ones outside the contract too",
    )
    trim.add_argument("plant", metavar="PLANT", help="an .fmu file or a built-in FMU name")
    _map_options(trim)
    trim.add_argument("--at", action="append", metavar="NAME=VALUE", help="contract states and inputs held fixed, e.g. z=10 (repeatable)")
    trim.add_argument("--input", action="append", metavar="CONTRACT", help="a contract input solved for (repeatable; default delta_s)")
    trim.add_argument(
        "--state",
        action="append",
        metavar="OUTPUT",
        help="an output outside the contract to bring to equilibrium (repeatable; default every output with an initial-state parameter)",
    )
    trim.add_argument(
        "--check", type=positive_float_type, default=2.0, help="simulate this many seconds from the equilibrium to check it (default 2)"
    )
    trim.add_argument("--tau", type=positive_float_type, default=DEFAULT_TAU, help=f"probe step in s (default {DEFAULT_TAU:g})")
    trim.add_argument("--full", action="store_true", help="print every number to full precision")
    trim.add_argument("--json", action="store_true", help="print the result as JSON")
