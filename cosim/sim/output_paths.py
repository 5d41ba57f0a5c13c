"""The files a run will write, checked before it runs.

A run writes its CSV and JSON, or their ``.incomplete`` forms (:func:`written_files`). Before
anything runs, ``cosim run``, ``cosim validate`` and ``cosim batch`` check that none of them is
one of the run's inputs (the scenario or batch file, an FMU, a coefficient file), which a run
would otherwise overwrite, and that their directory can be written (or created), so that a
read-only or misplaced output directory is bad input (exit code 2) instead of a PermissionError
after the whole run. Nothing is left behind by the checks.
"""

from __future__ import annotations

import os
import stat
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path

from cosim.sim.prepare import Prepared
from cosim.sim.result_files import result_paths

__all__ = ["directory_problem", "input_files", "output_problems", "overwrite_problems", "written_files"]


def written_files(csv: Path) -> list[Path]:
    """Every file a run with this ``output.csv`` may write: CSV and JSON, complete or incomplete."""
    return [*result_paths(csv, complete=True), *result_paths(csv, complete=False)]


def input_files(prepared: Prepared) -> dict[Path, str]:
    """The files a prepared scenario reads, each with what it is: its FMUs and coefficient file.

    (Its scenario file, or a batch's files, are added by the caller, who knows them.)
    """
    inputs = {prepared.plant.path: "the plant FMU (plant.fmu)"}
    if prepared.waves is not None:
        inputs[prepared.waves.path] = "the disturbance FMU (disturbance.fmu)"
    model = prepared.scenario.controller.design_model
    if model is not None and model.coefficients is not None:
        inputs[model.coefficients] = "the coefficient file (controller.design_model.coefficients)"
    return inputs


def _identity(path: Path) -> os.stat_result | None:
    """The file at ``path`` (links followed), or None where there is none."""
    try:
        return os.stat(path)
    except (OSError, ValueError):
        return None


def directory_problem(directory: Path) -> str | None:
    """Why files cannot be written into ``directory`` (created if missing), or None.

    The nearest existing ancestor must be a directory this process may write and search, on a
    file system mounted read-write, in which a file can be created (a hidden probe, removed at
    once: the only thing the checks write).
    """
    existing = directory
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        return f"cannot create the directory {directory}: {existing} is a file, not a directory"
    access = {"effective_ids": True} if os.access in os.supports_effective_ids else {}
    if not os.access(existing, os.W_OK | os.X_OK, **access):
        return f"cannot write into {existing}: permission denied"
    if os.statvfs(existing).f_flag & os.ST_RDONLY:
        return f"cannot write into {existing}: read-only file system"
    # The permission bits do not bind root, and some file systems (/proc, a full or quota-bound
    # disk) refuse what they allow: try it, with a hidden file removed at once.
    try:
        probe, name = tempfile.mkstemp(prefix=".cosim-probe-", dir=existing)
    except OSError as error:
        return f"cannot write into {existing}: {error.strerror or error}"
    os.close(probe)
    os.unlink(name)
    return None


def overwrite_problems(outputs: Iterable[Path], *, inputs: Mapping[Path, str], key: str) -> list[str]:
    """Outputs that are one of the ``inputs`` (path -> what it is) or an existing directory.
    ``key`` is how the messages name the setting that chose the outputs."""
    # By device and inode, not by name: a symbolic or hard link to an input is that input. An
    # output that does not exist yet overwrites nothing. (Resolving names instead cost a batch of
    # 5000 runs ten seconds of validation.)
    files: dict[tuple[int, int], str] = {}
    for given, role in inputs.items():
        found = _identity(given)
        if found is not None:
            files.setdefault((found.st_dev, found.st_ino), role)
    problems = []
    for output in outputs:
        found = _identity(output)
        if found is None:
            continue
        if stat.S_ISDIR(found.st_mode):
            problems.append(f"{key}: {output} is a directory, expected a file path")
        elif (found.st_dev, found.st_ino) in files:
            role = files[(found.st_dev, found.st_ino)]
            problems.append(f"{key}: {output} would be written, which is {role}; choose another {key}")
    return problems


def output_problems(outputs: Iterable[Path], *, inputs: Mapping[Path, str], key: str) -> list[str]:
    """:func:`overwrite_problems`, and the :func:`directory_problem` of each output's directory."""
    outputs = list(outputs)
    problems = overwrite_problems(outputs, inputs=inputs, key=key)
    directories = list(dict.fromkeys(output.parent for output in outputs))
    return problems + [f"{key}: {p}" for p in filter(None, map(directory_problem, directories))]
