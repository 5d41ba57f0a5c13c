"""Where the workbench keeps what it builds or computes once per machine.

``$COSIM_FMU_CACHE`` (default ``~/.cache/auv-cosim/fmus``) holds the built FMUs, the native
library and the remembered results of the controller design's scipy calls
(:mod:`cosim.control.linalg`, the observer's pole placement), each under a key
that changes with everything it depends on, so an entry is never stale: it is found again or
not at all.

The directory is checked once per process (and setting) when first asked for: it must be a
directory in which this process can create files, made if missing. One that cannot be (``$COSIM_FMU_CACHE``
is a file, or read-only; ``$HOME`` is ``/proc``) is bad input naming the variable it comes from
and the directory, instead of an OSError in the middle of building an FMU.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import numpy as np

from cosim.files import atomic_write

__all__ = ["cache_dir", "computed_not_remembered", "remembered_array"]


def cache_dir() -> Path:
    """The cache directory: ``$COSIM_FMU_CACHE`` or ``~/.cache/auv-cosim/fmus``, created if missing.

    Raises
    ------
    InputError
        The directory cannot be created or written; the message names the variable it comes from
        (``COSIM_FMU_CACHE``, else ``HOME``) and the directory.
    """
    configured = os.environ.get("COSIM_FMU_CACHE")
    if configured:
        return _usable(configured, "COSIM_FMU_CACHE")
    return _usable(str(Path.home() / ".cache" / "auv-cosim" / "fmus"), "HOME")


@functools.lru_cache(maxsize=8)
def _usable(directory: str, variable: str) -> Path:
    """``directory``, made if missing, once it is known that files can be created in it."""
    from cosim.errors import InputError
    from cosim.sim.output_paths import directory_problem

    path = Path(directory)
    problem = directory_problem(path)
    if problem is None:
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            problem = f"cannot create the directory {path}: {error.strerror or error}"
    if problem is not None:
        origin = "" if variable == "COSIM_FMU_CACHE" else " (below HOME: COSIM_FMU_CACHE is not set)"
        raise InputError(
            f"{variable}: the FMU cache {path}{origin} cannot be used: {problem}; set COSIM_FMU_CACHE to a directory you can write"
        )
    return path


_remembering = True


@functools.cache
def _machine_key() -> str:
    """What a remembered result depends on besides its inputs: the numpy and scipy versions, the
    machine (read once per process: a design asks several times)."""
    import platform

    return f"{np.__version__} {_scipy_version()} {platform.machine()} {sys.platform}"


def _scipy_version() -> str:
    """scipy's version without importing scipy: a run that finds its design remembered uses no
    scipy, and importing the package takes 10 ms, asking importlib.metadata 30 to 50 ms.

    It is the ``version`` of the public module ``scipy.version`` (``scipy/version.py``, which
    imports nothing), run on its own; importlib.metadata's answer where that module is not found.
    """
    import importlib.util

    spec = importlib.util.find_spec("scipy")  # a top-level package is found, not imported
    locations = list(spec.submodule_search_locations or []) if spec else []
    source = Path(locations[0]) / "version.py" if locations else None
    if source is not None and source.is_file():
        module_spec = importlib.util.spec_from_file_location("_cosim_scipy_version", source)
        if module_spec is not None and module_spec.loader is not None:
            module = importlib.util.module_from_spec(module_spec)
            module_spec.loader.exec_module(module)
            found = getattr(module, "version", None)
            if isinstance(found, str):
                return found
    from importlib.metadata import version

    return version("scipy")


@contextlib.contextmanager
def computed_not_remembered() -> Iterator[None]:
    """Inside, :func:`remembered_array` computes and never touches the disk.

    For a batch: it designs each distinct controller once, in memory, and a Monte Carlo of a
    thousand seas would leave a thousand entries for designs no later run asks for.
    """
    global _remembering
    before, _remembering = _remembering, False
    try:
        yield
    finally:
        _remembering = before


def remembered_array(kind: str, inputs: Sequence[np.ndarray], compute: Callable[[], np.ndarray]) -> np.ndarray:
    """``compute()``, remembered on disk under the exact bytes of ``inputs``.

    For a deterministic computation whose import costs more than the run it serves (scipy.signal
    for the observer's pole placement takes half a second to import, scipy.linalg a quarter):
    the key covers ``kind``, every input's dtype, shape and bytes, the numpy and scipy versions
    and the machine, so an entry gives the bits the computation would. An entry that cannot be
    read is computed again; a cache that cannot be written is not used.
    """
    from cosim.errors import InputError

    try:
        directory = cache_dir() if _remembering else None
    except InputError:  # a cache that cannot be written is not used (building an FMU there says why)
        directory = None
    if directory is None:
        return np.asarray(compute())
    digest = hashlib.sha256(f"{kind}\n{_machine_key()}\n".encode())
    for array in inputs:
        digest.update(f"{array.dtype.str}{array.shape}".encode() + np.ascontiguousarray(array).tobytes())
    path = directory / "remembered" / f"{kind}-{digest.hexdigest()[:32]}.npy"
    try:
        return np.load(path, allow_pickle=False)
    except (OSError, ValueError):
        pass
    value = np.asarray(compute())

    def save(partial: Path) -> None:
        with open(partial, "wb") as handle:  # a handle: given a name, np.save would add .npy to it
            np.save(handle, value, allow_pickle=False)

    try:  # a file that can be made again: not flushed to disk
        atomic_write(path, save, durable=False)
    except OSError:
        pass  # remembered another time
    return value
