"""A batch loaded: every expanded run applied to the base, validated, prepared and given its id.

Every expanded scenario is validated and prepared (controller designed, FMUs located) before
anything runs; all problems of all runs are reported at once, each naming the batch file, the
run and the dotted key. Each run has a stable id, a hash of its resolved scenario without output
paths and of its FMU files' content, so re-running a batch skips the runs whose CSV and JSON are
complete with the same id and redoes the others.

A run whose ``controller.type`` the batch sets to ``lqr`` or ``none`` drops the base's
``controller.observer``: those types use no observer and the scenario schema refuses one, and
the contract's own example sweeps ``controller.type: [lqr, odrc]`` over an ODRC base.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.batch.expansion import SAMPLE_COLUMN, RunSpec, expand, is_scalar, parameter_keys
from cosim.batch.keys import KeyPathError, get_path, kind_of, parse_key, set_path
from cosim.batch.lock import LOCK_FILE
from cosim.batch.schema import read_batch
from cosim.errors import CosimError, InputError
from cosim.fmu.ref import FmuLocator
from cosim.yaml_files import copy_tree

__all__ = ["Batch", "Run", "load_batch", "run_id"]

RUN_ID_LENGTH = 16


@dataclass
class Run:
    """A validated, prepared run of a batch.

    Parameters
    ----------
    spec
        What the batch file made of it.
    run_id
        Hash of the resolved scenario (without output paths) and of its FMU files' content.
    scenario
        The resolved scenario, as its metadata records it.
    prepared
        The designed closed loop, ready for an executor (:class:`cosim.sim.closed_loop.Prepared`).
    csv
        Where its CSV goes (complete runs; ``<stem>.incomplete.csv`` otherwise).
    """

    spec: RunSpec
    run_id: str
    scenario: dict[str, Any]
    prepared: Any
    csv: Path
    _parameter_values: dict[str, Any] | None = field(default=None, init=False, repr=False, compare=False)

    @property
    def name(self) -> str:
        return self.spec.name

    def parameter_values(self) -> dict[str, Any]:
        """Summary cells of the parameter columns, read from the resolved scenario (once: the
        summary is rewritten many times over a batch)."""
        if self._parameter_values is None:
            values: dict[str, Any] = {}
            for key in self.spec.parameters:
                if key == SAMPLE_COLUMN:
                    values[key] = self.spec.sample
                    continue
                value = get_path(self.scenario, parse_key(key))
                values[key] = value if is_scalar(value) else json.dumps(value)
            self._parameter_values = values
        return dict(self._parameter_values)


@dataclass
class Batch:
    """An expanded, validated batch.

    Parameters
    ----------
    path
        The batch file.
    base
        The base scenario file.
    output_dir
        Where summary.csv and the run files go.
    runs
        The runs in summary order.
    parameters
        The summary's parameter columns.
    has_cases
        Whether the summary has a ``case`` column.
    timeout
        The batch file's ``timeout``: each run's wall-clock limit in seconds, or None.
    """

    path: Path
    base: Path
    output_dir: Path
    runs: list[Run]
    parameters: list[str]
    has_cases: bool
    description: str = ""
    timeout: float | None = None

    @property
    def summary_path(self) -> Path:
        return self.output_dir / "summary.csv"


_PATH_KEYS = ("fmu", "coefficients")


def _absolute_paths(value: Any, last: str | int, base_dir: Path) -> Any:
    """Batch values that are paths, made absolute against the batch file's directory."""
    if isinstance(value, dict):
        return {k: _absolute_paths(v, k, base_dir) for k, v in value.items()}
    if isinstance(value, str) and last in _PATH_KEYS and (last != "fmu" or value.endswith(".fmu")):
        return str((base_dir / value).resolve())
    return value


def _apply(base: dict[str, Any], defaults: dict[str, Any] | None, spec: RunSpec, batch_dir: Path) -> tuple[dict[str, Any], list[str]]:
    data = copy_tree(base)
    problems = []
    type_set = False
    for key, value in spec.overrides:
        path = parse_key(key)
        type_set |= path == ["controller", "type"]
        try:
            set_path(data, defaults, path, _absolute_paths(value, path[-1], batch_dir), key)
        except KeyPathError as error:
            problems.append(str(error))
    controller = data.get("controller")
    if type_set and isinstance(controller, dict) and controller.get("type") in ("lqr", "none"):
        controller.pop("observer", None)
    return data, problems


def _group_problems(source: Path, problems: list[tuple[str, str]], total: int) -> list[str]:
    """Problems of many runs, each message once with the runs it concerns."""
    by_message: dict[str, list[str]] = {}
    for run, message in problems:
        by_message.setdefault(message, []).append(run)
    lines = []
    for message, runs in by_message.items():
        if len(runs) == total and total > 1:
            who = f"every run ({total})"
        elif len(runs) > 3:
            who = f"runs {', '.join(runs[:3])} and {len(runs) - 3} more"
        else:
            who = f"run{'s' if len(runs) > 1 else ''} {', '.join(runs)}"
        lines.append(f"{source}: {who}: {message}")
    return lines


def _strip_source(line: str, source: str) -> str:
    return line[len(source) + 2 :] if line.startswith(source + ": ") else line


def controller_digest(prepared: Any) -> str:
    """The sha256 of what a prepared run's controller is made of, when it is a file of one's own:
    the factory's file (``type: python``) or the controller FMU (``type: fmu``); empty otherwise."""
    from cosim.sim.prepare import FmuController, PythonController

    plugin = prepared.plugin
    if isinstance(plugin, PythonController):
        return plugin.factory.sha256
    if isinstance(plugin, FmuController):
        return plugin.fmu.sha256
    return ""


def run_id(scenario: Mapping[str, Any], fmu_sha256: Mapping[str, str]) -> str:
    """The stable id of a run: sha256 of its resolved scenario and FMU contents.

    The output path and the engine are left out (the same run written elsewhere, or stepped by
    the other engine, is the same run), and FMU
    paths count by file name and content, not by where the file lies.
    """
    identity = dict(scenario)  # only the sections changed below are copied
    if isinstance(identity.get("output"), dict):
        identity["output"] = {k: v for k, v in identity["output"].items() if k != "csv"}
    if isinstance(identity.get("master"), dict):
        identity["master"] = {k: v for k, v in identity["master"].items() if k != "engine"}  # every engine gives the same bits
    for section in ("plant", "disturbance"):
        block = identity.get(section)
        if isinstance(block, dict) and str(block.get("fmu", "")).endswith(".fmu"):
            identity[section] = {**block, "fmu": Path(block["fmu"]).name}
    text = json.dumps({"scenario": identity, "fmus": dict(fmu_sha256)}, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:RUN_ID_LENGTH]


def load_batch(path: Path | str) -> Batch:
    """Read, expand, validate and prepare a batch; nothing runs and nothing is written.

    Raises
    ------
    InputError
        Every problem of the batch file, of its base scenario, and of every expanded run at
        once, each naming the batch file, the run and the dotted key.
    """
    from cosim.cache import computed_not_remembered
    from cosim.scenario import validate
    from cosim.sim.output_paths import directory_problem, input_files, name_problem, overwrite_problems, written_files, written_name_problem
    from cosim.sim.prepare import DesignCache, prepare
    from cosim.yaml_files import read_yaml

    path = Path(path)
    data = read_batch(path)
    batch_dir = path.resolve().parent
    base_path = (batch_dir / data["base"]).resolve()
    too_long = name_problem(base_path)
    if too_long:
        raise InputError(f"{path}: base: {too_long}")
    if not base_path.is_file():
        raise InputError(f"{path}: base: scenario file not found: {base_path}")
    base = read_yaml(base_path)
    if not isinstance(base, dict):
        raise InputError(f"{base_path}: (top level): expected a mapping of scenario keys but found {kind_of(base)}")
    # Defaults of the base, so that a key left to its default can be indexed into. A base that
    # is incomplete on its own (the batch completes it) still expands, only without defaults.
    try:
        defaults = validate(base, source=str(base_path), base_dir=base_path.parent).document
    except InputError:
        defaults = None
    output_dir = (batch_dir / data["output"]["dir"]).resolve()
    not_writable = name_problem(output_dir) or directory_problem(output_dir)
    if not_writable:  # found now, not after the runs
        raise InputError(f"{path}: output.dir: {not_writable}")
    inputs = {path: "the batch file", base_path: "the base scenario"}
    own_files = overwrite_problems([output_dir / "summary.csv", output_dir / LOCK_FILE], inputs=inputs, key="output.dir")
    if own_files:
        raise InputError([f"{path}: {p}" for p in own_files])
    specs = expand(data, base_name=str(base.get("name", base_path.stem)))

    locate = FmuLocator()  # each distinct FMU is built, read and hashed once for all runs
    designs = DesignCache()  # and each distinct controller designed once
    runs: list[Run] = []
    problems: list[tuple[str, str]] = []
    for spec in specs:
        source = f"{path} run {spec.name}"
        scenario, key_problems = _apply(base, defaults, spec, batch_dir)
        if key_problems:
            problems += [(spec.name, p) for p in key_problems]
            continue
        csv = output_dir / f"{spec.name}.csv"
        too_long = written_name_problem(csv)  # a long output.dir (run names are kept short in expansion)
        if too_long:
            problems.append((spec.name, f"output.dir: {too_long}"))
            continue
        scenario["name"] = spec.name
        output = scenario["output"] if isinstance(scenario.get("output"), dict) else {}
        scenario["output"] = {**output, "csv": str(csv)}
        try:
            resolved = validate(scenario, source=source, base_dir=base_path.parent)
            with computed_not_remembered():  # a thousand seas: designs kept in memory, not on disk
                prepared = prepare(resolved, locate=locate, designs=designs)
        except InputError as error:
            problems += [(spec.name, _strip_source(p, source)) for p in error.problems]
            continue
        except CosimError as error:  # an FMU that cannot be built
            problems += [(spec.name, str(error))]
            continue
        # Run names are made safe in expansion; this keeps it so whatever a name override says.
        outside = [] if csv.parent == output_dir else [f"output.dir: the run file {csv} would lie outside {output_dir}"]
        clashes = overwrite_problems(written_files(csv), inputs={**inputs, **input_files(prepared)}, key="output.dir")
        if outside or clashes:
            problems += [(spec.name, p) for p in outside + clashes]
            continue
        digests = {"plant": prepared.plant.sha256}
        if prepared.waves is not None:
            digests["disturbance"] = prepared.waves.sha256
        controller = controller_digest(prepared)
        if controller:  # a run is redone when its controller's file changes
            digests["controller"] = controller
        runs.append(Run(spec, run_id(resolved.document, digests), resolved.document, prepared, csv))
    if problems:
        raise InputError(_group_problems(path, problems, len(specs)))
    return Batch(path, base_path, output_dir, runs, parameter_keys(data), "cases" in data, data.get("description", ""), data.get("timeout"))
