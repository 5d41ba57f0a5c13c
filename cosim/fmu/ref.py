"""An FMU's identity: where its file is, its content hash and its model description.

:func:`locate_fmu` turns what a scenario or a command line names (a path, or the name of a
built-in model, built on first use) into an :class:`FmuRef`, read and hashed once. Everything
that needs an FMU's path, sha256 or description takes the ref instead of re-reading the file, and
a batch locates each distinct FMU once for all its runs (:class:`FmuLocator`).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cosim.errors import InputError
from cosim.spelling import closest_hint

if TYPE_CHECKING:
    from fmpy.model_description import ModelDescription

__all__ = [
    "FMI_VERSIONS",
    "INTERFACES",
    "FmuLocator",
    "FmuRef",
    "binary_path",
    "find_fmu_file",
    "interfaces",
    "load_model_description",
    "locate_fmu",
    "read_description",
    "sha256_file",
]


def sha256_file(path: Path) -> str:
    """The sha256 of a file's content, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


#: The FMI versions the workbench runs.
FMI_VERSIONS = ("2.0", "3.0")
#: An FMU's interfaces: the model description's attribute and the standard's name.
INTERFACES = (("coSimulation", "Co-Simulation"), ("modelExchange", "Model Exchange"), ("scheduledExecution", "Scheduled Execution"))


def interfaces(description: ModelDescription) -> list[str]:
    """The names of the interfaces an FMU has (``Co-Simulation``, ``Model Exchange``, ...)."""
    return [label for attribute, label in INTERFACES if getattr(description, attribute, None) is not None]


def binary_path(description: ModelDescription) -> str:
    """Where, inside the archive, this platform's binary of a Co-Simulation FMU must be."""
    import fmpy

    folder = fmpy.platform_tuple if description.fmiVersion.startswith("3") else fmpy.platform
    suffix = {"linux": ".so", "darwin": ".dylib", "win32": ".dll"}.get(fmpy.system, ".so")
    return f"binaries/{folder}/{description.coSimulation.modelIdentifier}{suffix}"


def _binary_problem(path: Path, description: ModelDescription) -> str | None:
    import zipfile

    expected = binary_path(description)
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
    except (OSError, zipfile.BadZipFile) as error:
        return f"not a readable FMU archive ({error})"
    if expected in names:
        return None
    folders = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2 and n.split("/")[1]})
    has = f"it has binaries for {', '.join(folders)}" if folders else "it has no binaries"
    sources = (
        " and C sources (rebuild it with fmpy.build.build_platform_binary)"
        if any(n.startswith("sources/") and n.endswith(".c") for n in names)
        else ""
    )
    return f"no binary for this platform: expected {expected}; {has}{sources}"


def read_description(path: Path, *, where: str) -> ModelDescription:
    """An FMU's model description as FMPy reads it, once the archive is known safe to open;
    InputError (starting with ``where``) for an unsafe or unreadable archive."""
    from fmpy import read_model_description

    from cosim.fmu.archive import archive_problem

    unsafe = archive_problem(path)  # before FMPy reads a byte of it
    if unsafe:
        raise InputError(f"{where}: {unsafe}")
    try:
        return read_model_description(str(path), validate=False)
    except Exception as error:  # FMPy raises bare exceptions for unreadable archives and XML
        raise InputError(f"{where}: not a readable FMU ({error})") from error


def load_model_description(path: Path, *, what: str | None = None) -> ModelDescription:
    """Read an FMU's model description and check that this machine can run it as Co-Simulation.

    Raises
    ------
    InputError
        The file is not a readable FMU or not safe to extract (:mod:`cosim.fmu.archive`), its
        FMI version is not 2.0 or 3.0, it has no Co-Simulation interface, or no binary for this
        platform; the message starts with ``what`` (default the path).
    """
    where = what or str(path)
    description = read_description(path, where=where)
    if description.fmiVersion not in FMI_VERSIONS:
        raise InputError(f"{where}: FMI {description.fmiVersion} is not supported; expected an FMI 2.0 or 3.0 Co-Simulation FMU")
    if description.coSimulation is None:
        has = " and ".join(interfaces(description))
        raise InputError(
            f"{where}: expected a Co-Simulation FMU but it supports only {has}"
            if has
            else f"{where}: expected a Co-Simulation FMU but it declares no interface"
        )
    problem = _binary_problem(path, description)
    if problem:
        raise InputError(f"{where}: {problem}")
    return description


@dataclass(frozen=True)
class FmuRef:
    """An FMU file, located once: path, sha256 and (read on first use) model description.

    The description is not pickled: a ref sent to a worker process reads it again there, once.
    """

    path: Path
    sha256: str
    _description: Any = field(default=None, compare=False, repr=False)

    @property
    def name(self) -> str:
        return self.path.name

    @property
    def description(self) -> ModelDescription:
        if self._description is None:
            object.__setattr__(self, "_description", load_model_description(self.path))
        return self._description

    def relocated(self, path: Path) -> FmuRef:
        """The same FMU (same content) at another path, e.g. a Dask worker's cached copy."""
        return replace(self, path=Path(path), _description=self._description)

    def __getstate__(self) -> dict[str, Any]:
        return {"path": self.path, "sha256": self.sha256, "_description": None}

    def __setstate__(self, state: dict[str, Any]) -> None:
        for key, value in state.items():
            object.__setattr__(self, key, value)


def find_fmu_file(reference: str | Path, *, what: str = "FMU") -> Path:
    """The file of an FMU given as a path or as a built-in model name (built on first use).

    Nothing is read from the file: :func:`locate_fmu` checks it, ``cosim inspect`` shows any FMU.
    """
    from cosim.fmu.build import ensure_fmu, model_names

    path = Path(reference)
    try:
        if path.is_file():
            return path
        if path.exists():
            raise InputError(f"{what}: {path} is a directory, expected an .fmu file or a built-in FMU name")
    except OSError as error:  # a name too long for the file system, ...
        raise InputError(f"{what}: cannot read {path} ({error.strerror or error})") from None
    names = model_names()
    text = str(reference)
    if text in names:
        return ensure_fmu(text)
    hint = closest_hint(text, names)
    looks_like_path = text.endswith(".fmu") or "/" in text or "\\" in text
    problem = "FMU file not found" if looks_like_path else "no such file and no built-in FMU of that name"
    raise InputError(f"{what}: {problem}: {text!r}{hint}; built-in FMUs: {', '.join(names)}")


def locate_fmu(reference: str | Path, *, what: str = "FMU") -> FmuRef:
    """Locate, hash and read the FMU a scenario or command line names.

    Parameters
    ----------
    reference
        A path to an ``.fmu`` file, or a built-in model name (``AuvLinear``, ...).
    what
        How the caller names it in messages, e.g. ``"scenario.yaml: plant.fmu"``.

    Raises
    ------
    InputError
        No such file or built-in model (the message lists the built-in names and the closest
        ones), or a file that is not an FMI 2.0 Co-Simulation FMU.
    """
    path = find_fmu_file(reference, what=what)
    description = load_model_description(path, what=f"{what}: {path}")
    return FmuRef(path, sha256_file(path), description)


class FmuLocator:
    """:func:`locate_fmu` with its answers remembered: each distinct FMU is read and hashed once.

    Within one batch the files cannot change, so thousands of runs share a few refs.
    """

    def __init__(self) -> None:
        self._refs: dict[str, FmuRef] = {}

    def __call__(self, reference: str | Path, *, what: str = "FMU") -> FmuRef:
        key = str(reference)
        if key not in self._refs:
            self._refs[key] = locate_fmu(reference, what=what)
        return self._refs[key]
