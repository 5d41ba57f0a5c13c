"""The workbench's own native library, compiled on first use like the FMUs.

It holds what Python cannot do at the speed or in the way needed: the FMI 2.0 logger proxy
(:func:`fmi2_logger`, which formats the variadic message) and, in :mod:`cosim.native.engine`, the
compiled stepping loop. The C sources beside this file are built with CMake (from the ``cmake``
package fmpy depends on) and gcc into the build cache, keyed by a hash of the sources, so editing
them rebuilds the library and a fresh clone builds it once.
"""

from __future__ import annotations

import ctypes
import hashlib
import platform
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

from cosim.errors import BuildError
from cosim.files import atomic_write

__all__ = ["LOG_SINK", "depth_law_step", "fmi2_logger", "library", "linear_output", "set_log_sink"]

_SOURCES = Path(__file__).resolve().parent
_library: ctypes.CDLL | None = None

#: The signature of the one Python function every FMU message reaches:
#: (environment, instance name, status, category, formatted message).
LOG_SINK = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p)


def _common_dir() -> Path:
    from cosim.toolchain import COMMON_DIR, sources_root

    return sources_root() / COMMON_DIR


def _source_files() -> list[Path]:
    shared = [_common_dir() / "linear_block.h", _common_dir() / "depth_law.h"]
    toolchain = _SOURCES.parent / "toolchain.py"  # the compiler flags
    return sorted(_SOURCES.glob("*.c")) + sorted(_SOURCES.glob("*.h")) + [_SOURCES / "CMakeLists.txt", *shared, toolchain]


def _build_key() -> str:
    digest = hashlib.sha256(f"{sys.platform} {platform.machine()}\n".encode())
    for path in _source_files():
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def _build(target: Path) -> None:
    from cosim.toolchain import compiler_options, run_cmake

    with tempfile.TemporaryDirectory(prefix="cosim-native-") as temp:
        build = Path(temp) / "build"
        # The FMUs' flags: the same arithmetic, and no build path in the library.
        options = compiler_options(build_paths={_SOURCES: "native", _common_dir(): "common", build: "build"})
        configure = ["-S", str(_SOURCES), "-B", str(build), "-DCMAKE_BUILD_TYPE=Release", f"-DCOSIM_FMU_COMMON={_common_dir()}"]
        configure += [f"-D{name}={value}" for name, value in options.items()]
        run_cmake([configure, ["--build", str(build), "--config", "Release"]], what="the native library")
        built = next(build.rglob("libcosim_native.*"), None)
        if built is None:
            raise BuildError(f"building the native library gave no libcosim_native in {build}")

        def copy(partial: Path) -> None:
            shutil.copy2(built, partial)

        atomic_write(target, copy, durable=False)  # concurrent builders (batch workers) agree on the file


def library() -> ctypes.CDLL:
    """The native library of this process, built first if its sources changed."""
    global _library
    if _library is None:
        from cosim.cache import cache_dir

        suffix = ".dylib" if sys.platform == "darwin" else ".dll" if sys.platform == "win32" else ".so"
        target = cache_dir() / f"native-{_build_key()}" / f"libcosim_native{suffix}"
        if not target.is_file():
            _build(target)
        lib = ctypes.CDLL(str(target))
        lib.cosim_set_log_sink.argtypes = [LOG_SINK]
        lib.cosim_set_log_sink.restype = None
        lib.cosim_linear_output.argtypes = [
            ctypes.c_void_p,
            ctypes.c_size_t,
            ctypes.c_size_t,
            ctypes.c_void_p,
            ctypes.c_void_p,
            ctypes.c_double,
        ]
        lib.cosim_linear_output.restype = None
        # The law and its state are passed as pointers to cosim/control/law.py's structures.
        lib.cosim_depth_law_step.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        lib.cosim_depth_law_step.restype = ctypes.c_double
        # The plan is passed as a pointer to engine.py's structure: void * here, byref there.
        lib.cosim_engine_run.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int64, ctypes.POINTER(ctypes.c_int64)]
        lib.cosim_engine_run.restype = ctypes.c_int
        lib.cosim_engine_codes.argtypes = []
        lib.cosim_engine_codes.restype = ctypes.c_char_p
        from cosim.native.codes import check_against

        disagreements = check_against(lib.cosim_engine_codes().decode())
        if disagreements:
            raise BuildError(f"the native library {target} does not match the package: {'; '.join(disagreements)}")
        _library = lib
    return _library


def fmi2_logger() -> int:
    """The address of the FMI 2.0 logger proxy, for ``fmi2CallbackFunctions.logger``."""
    return ctypes.cast(library().cosim_fmi2_logger, ctypes.c_void_p).value or 0


def set_log_sink(sink: object) -> None:
    """Register the Python function (a :data:`LOG_SINK`) that receives every formatted message.

    The caller keeps ``sink`` alive for the life of the process; it is registered once.
    """
    library().cosim_set_log_sink(sink)


def depth_law_step() -> Any:
    """``f(law, state, v) -> u``: one step of the depth law (``fmus/common/depth_law.h``); ``law``
    and ``state`` are addresses of its structures, ``v`` of the float64 input vector."""
    return library().cosim_depth_law_step


def linear_output() -> Any:
    """``f(M, rows, cols, v, out, limit)``: out = M v, saturated at |out| <= limit (no limit: NaN).

    M, v and out are addresses of float64 arrays (``array.ctypes.data``); M is row-major.
    """
    return library().cosim_linear_output
