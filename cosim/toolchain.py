"""The C sources the workbench compiles and the tools it compiles them with.

The FMUs (:mod:`cosim.fmu.build`) and the native library (:mod:`cosim.native`) are both built
from C on first use, with the ``cmake`` that comes as a dependency of fmpy and the machine's C
compiler, from the sources in ``fmus/`` (or the copy installed with the package), with the same
flags (:func:`compiler_options`): one arithmetic for every engine, and the same bytes from the
same sources wherever they are built.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

from cosim.errors import BuildError

__all__ = ["COMMON_DIR", "C_FLAGS", "cmake_executable", "compiler_options", "run_cmake", "sources_root"]

#: The folder of ``fmus/`` shared by every model (the FMI layer, integrators, linear blocks).
COMMON_DIR = "common"

#: The compiler flags of every build, besides the build type's optimisation. No fused
#: multiply-adds: on a machine with FMA the compiler would otherwise fuse ``a * b + c`` where it
#: likes, and the FMUs, the native loop and an exported controller would differ in the last bits.
#: No ``__DATE__`` or ``__TIME__``: a binary must not depend on when it was built.
C_FLAGS = ("-ffp-contract=off", "-Werror=date-time")
#: The linker's build id (ELF) is a hash of the linked content, never a random one.
LINKER_FLAGS_ELF = ("-Wl,--build-id=sha1",)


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


def _option(flag: str) -> str:
    # The flags are a command-line fragment: a path with a space stays one argument.
    return f'"{flag}"' if " " in flag else flag


def compiler_options(*, build_paths: Mapping[Path, str]) -> dict[str, str]:
    """The CMake cache entries that give every build the same flags and the same bytes.

    ``build_paths`` maps the folders a build reads from or writes to (temporary ones, the
    package's) to the fixed names they get inside the binary (``-ffile-prefix-map``), so that
    no build path reaches it, in ``__FILE__`` or debug information alike. The linker flags are
    given too, so that ``LDFLAGS`` in the environment cannot change a build either.
    """
    flags = [*C_FLAGS]
    if sys.platform != "win32":  # gcc and clang; MSVC takes none of these (nor C_FLAGS)
        # The compiler splits the option at its first "=": a path holding one is left unmapped.
        mapped = sorted((str(path), name) for path, name in build_paths.items() if "=" not in str(path))
        flags += [f"-ffile-prefix-map={path}={name}" for path, name in mapped]
    linker = LINKER_FLAGS_ELF if sys.platform.startswith("linux") else ()
    return {
        "CMAKE_C_FLAGS:STRING": " ".join(map(_option, flags)),
        "CMAKE_SHARED_LINKER_FLAGS:STRING": " ".join(linker),
    }


def run_cmake(steps: Sequence[Sequence[str]], *, what: str) -> None:
    """Run cmake with each argument list of ``steps`` in turn (configure, build); a failure is a
    BuildError naming ``what`` with the end of cmake's and the compiler's output."""
    cmake = cmake_executable()
    for arguments in steps:
        done = subprocess.run([cmake, *arguments], capture_output=True, text=True)
        if done.returncode != 0:
            raise BuildError(f"building {what} failed:\n{done.stdout[-4000:]}\n{done.stderr[-4000:]}")
