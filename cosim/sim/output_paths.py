"""The files a run will write, checked before it runs.

A run writes its CSV and JSON, or their ``.incomplete`` forms (:func:`written_files`). Before
anything runs, ``cosim run``, ``cosim validate`` and ``cosim batch`` check that none of them is
one of the run's inputs (the scenario or batch file, an FMU, a coefficient file), which a run
would otherwise overwrite, and that their directory can be written (or created), so that a
read-only or misplaced output directory is bad input (exit code 2) instead of a PermissionError
after the whole run. Nothing is left behind by the checks.

Names are checked before any of that: a path the operating system would refuse as too long
(``ENAMETOOLONG``: more than ``PATH_MAX`` bytes in all, or a name of more than ``NAME_MAX``) is
bad input, named by its key with the limit (:func:`name_problem`), whether it is read (an FMU, a
coefficient file) or written (:func:`written_name_problem`: the longest name a run writes is
its JSON's partial file, ``.<stem>.incomplete.json.<pid>.partial``).
"""

from __future__ import annotations

import functools
import os
import stat
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING

from cosim.files import partial_path
from cosim.sim.result_files import result_paths

if TYPE_CHECKING:
    from cosim.sim.prepare import Prepared

__all__ = [
    "directory_problem",
    "input_files",
    "name_problem",
    "output_problems",
    "overwrite_problems",
    "written_files",
    "written_name_problem",
]

# The largest process id Linux hands out (kernel.pid_max is at most 2^22): partial files carry one.
_LARGEST_PID = 4_194_304
_PARTIAL_JSON = "'.<stem>.incomplete.json.<pid>.partial'"


def written_files(csv: Path) -> list[Path]:
    """Every file a run with this ``output.csv`` may write: CSV and JSON, complete or incomplete."""
    return [*result_paths(csv, complete=True), *result_paths(csv, complete=False)]


def _shown(text: str) -> str:
    # Imported when a message is made: the FMU cache's check (cosim.cache) uses this module, and
    # commands that read no scenario need not import the scenario package.
    from cosim.scenario.schema import shown_text

    return shown_text(text)


def _pathconf(directory: str, name: str, default: int) -> int:
    try:
        return os.pathconf(directory, name)
    except (AttributeError, OSError, ValueError):  # no pathconf (Windows), or no answer
        return default


@functools.cache
def _path_max() -> int:
    """PATH_MAX in bytes, without the terminating NUL (the same for every path on Linux)."""
    return _pathconf("/", "PC_PATH_MAX", 4096) - 1


@functools.lru_cache(maxsize=256)
def _name_max(directory: str) -> int:
    """NAME_MAX in bytes on the file system of the nearest existing ancestor of ``directory``."""
    existing = directory
    while not os.path.isdir(existing) and os.path.dirname(existing) != existing:  # isdir never raises
        existing = os.path.dirname(existing)
    return _pathconf(existing, "PC_NAME_MAX", 255)


def name_problem(path: Path | str, *, what: str = "the path") -> str | None:
    """Why the operating system would refuse ``path`` as too long (``ENAMETOOLONG``), or None.

    ``path`` should be absolute, as it is given to the operating system; ``what`` is how the
    message names it. A path of more than ``PATH_MAX`` bytes in all, or with a name (a
    component) of more than ``NAME_MAX`` bytes, is refused with the limit.
    """
    return _name_problem(os.fspath(path), what)


# Remembered: the thousands of runs of a batch share their FMUs and their output directory.
@functools.lru_cache(maxsize=1024)
def _name_problem(text: str, what: str) -> str | None:
    size = len(os.fsencode(text))
    if size > _path_max():
        return f"{what} has {size:,} bytes, more than the {_path_max():,} a path may have (PATH_MAX): {_shown(text)}"
    name_max = _name_max(os.path.dirname(text))
    for part in Path(text).parts:
        length = len(os.fsencode(part))
        if length > name_max:
            return (
                f"{what} has a name of {length:,} bytes, more than the {name_max} a file name may have "
                f"on this file system (NAME_MAX): {_shown(part)}"
            )
    return None


@functools.cache
def _longest_extra(ends_in_csv: bool) -> int:
    """How many bytes the longest name a run writes (a partial file's, with the largest pid) has
    beyond its CSV's name, which depends only on whether that ends in ``.csv``."""
    csv = Path("x.csv" if ends_in_csv else "x")
    return max(len(partial_path(f, _LARGEST_PID).name) for f in written_files(csv)) - len(csv.name)


def written_name_problem(csv: Path) -> str | None:
    """Why a run with this (absolute) ``output.csv`` could not create its files because a path or
    a name is too long, or None. The longest name a run writes is its JSON's partial file's,
    ``.<stem>.incomplete.json.<pid>.partial``; the message says how long the CSV's may be."""
    text = os.fspath(csv)
    directory, name = os.path.split(text)
    extra = _longest_extra(name.endswith(".csv"))
    beside = f"the run writes {_PARTIAL_JSON} beside it, {extra} bytes longer"
    size = len(os.fsencode(text))
    if size + extra > _path_max():
        return (
            f"the path has {size:,} bytes, more than the {_path_max() - extra:,} it may have: a path may have "
            f"{_path_max():,} bytes (PATH_MAX), and {beside}: {_shown(text)}"
        )
    problem = _name_problem(directory, "the directory")
    if problem is not None:
        return problem
    name_max = _name_max(directory)
    size = len(os.fsencode(name))
    if size + extra > name_max:
        return (
            f"the file name has {size:,} bytes, more than the {name_max - extra} it may have: a file name may have "
            f"{name_max} bytes on this file system (NAME_MAX), and {beside}: {_shown(name)}"
        )
    return None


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
    from cosim.sim.prepare import FmuController, PythonController

    plugin = prepared.plugin
    if isinstance(plugin, PythonController) and plugin.factory.path is not None:
        inputs[plugin.factory.path] = "the controller's factory file (controller.factory)"
    elif isinstance(plugin, FmuController):
        inputs[plugin.fmu.path] = "the controller FMU (controller.fmu)"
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
    while not os.path.exists(existing) and existing != existing.parent:  # never raises, unlike Path.exists
        existing = existing.parent
    if not os.path.isdir(existing):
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
    """A path too long for the operating system (a result CSV's, with the files its run writes
    beside it: :func:`written_name_problem`); else :func:`overwrite_problems`, and the
    :func:`directory_problem` of each output's directory."""
    outputs = list(outputs)
    csvs = [o for o in outputs if o.name.endswith(".csv") and not o.name.endswith(".incomplete.csv")]
    too_long = [problem for csv in csvs if (problem := written_name_problem(csv))]
    if too_long:
        return [f"{key}: {too_long[0]}"]  # its other files say the same
    problems = overwrite_problems(outputs, inputs=inputs, key=key)
    directories = list(dict.fromkeys(output.parent for output in outputs))
    return problems + [f"{key}: {p}" for p in filter(None, map(directory_problem, directories))]
