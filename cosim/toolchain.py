"""The C sources the workbench compiles and the tools it compiles them with.

The FMUs (:mod:`cosim.fmu.build`) and the native library (:mod:`cosim.native`) are both built
from C on first use, with the ``cmake`` that comes as a dependency of fmpy and the machine's C
compiler, from the sources in ``fmus/`` (or the copy installed with the package).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

from cosim.errors import BuildError

__all__ = ["COMMON_DIR", "cmake_executable", "run_cmake", "sources_root"]

#: The folder of ``fmus/`` shared by every model (the FMI layer, integrators, linear blocks).
COMMON_DIR = "common"


def sources_root() -> Path:
    """The directory holding the FMU sources (``fmus/`` of the repository or the installed copy)."""
    package = Path(__file__).resolve().parent  # cosim/
    for candidate in (package / "_fmu_sources", package.parent / "fmus"):
        if (candidate / COMMON_DIR).is_dir():
            return candidate
    raise BuildError(f"FMU sources not found: expected {package.parent / 'fmus'} or {package / '_fmu_sources'}")


def cmake_executable() -> str:
    """The cmake of the `cmake` wheel (a dependency of fmpy) beside the interpreter, else the PATH's."""
    beside = Path(sys.executable).parent / "cmake"
    found = str(beside) if beside.exists() else shutil.which("cmake")
    if not found:
        raise BuildError("cmake not found: install the 'cmake' package (a dependency of fmpy)")
    return found


def run_cmake(steps: Sequence[Sequence[str]], *, what: str) -> None:
    """Run cmake with each argument list of ``steps`` in turn (configure, build); a failure is a
    BuildError naming ``what`` with the end of cmake's and the compiler's output."""
    cmake = cmake_executable()
    for arguments in steps:
        done = subprocess.run([cmake, *arguments], capture_output=True, text=True)
        if done.returncode != 0:
            raise BuildError(f"building {what} failed:\n{done.stdout[-4000:]}\n{done.stderr[-4000:]}")
