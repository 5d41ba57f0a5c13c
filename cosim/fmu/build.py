"""Build the FMI 2.0 and 3.0 Co-Simulation FMUs of ``fmus/`` from their C sources.

Each model directory holds ``model.yaml`` (its variable table, :mod:`cosim.fmu.model_table`) and
``model.c`` (its equations); ``fmus/common`` holds the model-independent FMI layer: ``core.c``
and the integrator for both versions, and one glue per version (``fmi2_glue.c``,
``fmi3_glue.c``). The generated files (:mod:`cosim.fmu.generate`) come from the variable table.
The binary is compiled with FMPy's source-FMU build support (its CMake project and the FMI
headers of the installed fmpy package), and the ``.fmu`` carries its sources so other platforms
can rebuild it.

Built FMUs are cached by a hash of everything that goes into them: editing a model rebuilds it,
and a fresh clone builds on first use. A build is reproducible: the same sources built with the
same compiler and fmpy give the same bytes wherever they are built (no build path, date or
random id in the binary, :func:`cosim.toolchain.compiler_options`; fixed time stamps and order
in the archive, :func:`write_archive`), so an FMU's sha256, and the run ids of a batch made
with it, survive a rebuilt cache.
"""

from __future__ import annotations

import hashlib
import shutil
import stat
import sys
import tempfile
import uuid
import zipfile
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

from cosim.cache import cache_dir
from cosim.errors import BuildError
from cosim.files import atomic_write
from cosim.toolchain import COMMON_DIR, cmake_executable, compiler_options, run_cmake, sources_root

if TYPE_CHECKING:
    from cosim.fmu.model_table import ModelSpec

__all__ = [
    "ARCHIVE_TIME",
    "COMMON_DIR",
    "FMI_VERSIONS",
    "build_all",
    "build_fmu",
    "cmake_executable",
    "ensure_fmu",
    "model_guid",
    "model_names",
    "source_hash",
    "sources_root",
    "write_archive",
]

GENERATOR_VERSION = "2"
#: The FMI versions the models are built for, and the glue each one takes.
FMI_VERSIONS = {"2.0": "fmi2_glue.c", "3.0": "fmi3_glue.c"}


def _version(fmi_version: str) -> str:
    version = {"2": "2.0", "3": "3.0"}.get(str(fmi_version), str(fmi_version))
    if version not in FMI_VERSIONS:
        raise BuildError(f"fmi_version: expected 2 or 3 (FMI 2.0 or 3.0) but found {fmi_version!r}")
    return version


# ---------------------------------------------------------------------------- sources


def model_names(root: Path | None = None) -> list[str]:
    """Names of the models that can be built, sorted."""
    root = root or sources_root()
    return sorted(p.name for p in root.iterdir() if (p / "model.yaml").is_file())


def source_files(spec: ModelSpec, root: Path, fmi_version: str = "2.0") -> list[Path]:
    """Every hand-written file that goes into the FMU of one FMI version, in a stable order."""
    other_glues = {glue for version, glue in FMI_VERSIONS.items() if version != _version(fmi_version)}
    common = [p for p in sorted((root / COMMON_DIR).glob("*.[ch]")) if p.name not in other_glues]
    return common + sorted(spec.directory.glob("*.c")) + [spec.directory / "model.yaml"]


def source_hash(spec: ModelSpec, root: Path, fmi_version: str = "2.0") -> str:
    """sha256 over the sources, the generators, the FMI version and the platform: the cache key."""
    version = _version(fmi_version)
    digest = hashlib.sha256()
    digest.update(f"{GENERATOR_VERSION} {sys.platform} {spec.identifier} FMI {version}\n".encode())
    for module in (Path(__file__), Path(__file__).with_name("generate.py"), Path(__file__).parents[1] / "toolchain.py"):
        digest.update(module.read_bytes())
    for path in source_files(spec, root, version):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def model_guid(spec: ModelSpec, root: Path, fmi_version: str = "2.0") -> str:
    """The GUID (FMI 3.0: instantiation token), derived from the source hash so that any change
    of the model changes it."""
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "auv-cosim:" + source_hash(spec, root, fmi_version))) + "}"


# ---------------------------------------------------------------------------- building


def stage_model(spec: ModelSpec, root: Path, unzipdir: Path, fmi_version: str = "2.0") -> None:
    """Lay out an FMU directory with sources and model description, ready to compile."""
    from cosim.fmu import generate  # only to build: it imports xml.etree, which a run does not need

    version = _version(fmi_version)
    guid = model_guid(spec, root, version)
    sources = unzipdir / "sources"
    sources.mkdir(parents=True)
    for path in source_files(spec, root, version):
        if path.suffix in (".c", ".h"):
            shutil.copy2(path, sources / path.name)
    (sources / "model_vars.h").write_text(generate.generate_header(spec, guid))
    (sources / "model_table.c").write_text(generate.generate_table(spec))
    if version == "3.0":
        (sources / "fmi3_stubs.c").write_text(generate.generate_fmi3_stubs())
    c_files = sorted(p.name for p in sources.glob("*.c"))
    if version == "3.0":
        (sources / "buildDescription.xml").write_bytes(generate.generate_build_description(spec, c_files))
        (unzipdir / "modelDescription.xml").write_bytes(generate.generate_model_description_3(spec, guid))
    else:
        (unzipdir / "modelDescription.xml").write_bytes(generate.generate_model_description(spec, guid, c_files))


def compile_binary(unzipdir: Path) -> None:
    """Compile ``binaries/<platform>/`` with FMPy's CMake project, capturing the compiler output."""
    import fmpy
    from fmpy.build import create_cmake_settings

    build_dir = Path(tempfile.mkdtemp(prefix="cosim-cmake-"))
    try:
        source_dir = Path(fmpy.__file__).parent / "c-code"
        # libm is linked explicitly: the nonlinear model calls sin and cos. The flags are the
        # native library's (the linear blocks compute the same bits), with the build's folders
        # named as they are inside the archive.
        options = {"CMAKE_C_STANDARD_LIBRARIES:STRING": "-lm"}
        options |= compiler_options(build_paths={unzipdir: unzipdir.name, build_dir: "build", source_dir: "fmpy"})
        create_cmake_settings(unzipdir, build_dir, cmake_options=options)
        build = ["--build", str(build_dir), "--target", "install", "--config", "Release"]
        run_cmake([["-S", str(source_dir), "-B", str(build_dir)], build], what=unzipdir.name)
    finally:
        shutil.rmtree(build_dir, ignore_errors=True)


def build_fmu(name: str, out_dir: Path, *, root: Path | None = None, fmi_version: str = "2.0") -> Path:
    """Build one model into ``out_dir/<name>.fmu`` (written atomically) and return its path."""
    root = root or sources_root()
    version = _version(fmi_version)
    directory = root / name
    if not (directory / "model.yaml").is_file():
        raise BuildError(f"unknown FMU {name!r}: expected one of {model_names(root)}")
    from cosim.fmu.model_table import load_model

    spec = load_model(directory)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"cosim-{name}-") as temp:
        unzipdir = Path(temp) / name
        stage_model(spec, root, unzipdir, version)
        compile_binary(unzipdir)
        files = sorted(path.relative_to(unzipdir).as_posix() for path in unzipdir.rglob("*") if path.is_file())
        target = out_dir / f"{name}.fmu"
        atomic_write(target, lambda partial: write_archive(partial, [(file, unzipdir / file) for file in files]))
    return target


#: The time stamp of every archive entry: the zip format's first day, not the build's.
ARCHIVE_TIME = (1980, 1, 1, 0, 0, 0)


def write_archive(path: Path, members: Iterable[tuple[str, bytes | Path]]) -> None:
    """Write a zip archive whose bytes depend on its members only: an FMU, an SSP.

    ``members`` are (name in the archive, content or file to read) in the order they are
    stored. Every entry gets the same time stamp (:data:`ARCHIVE_TIME`), the same permissions
    (a regular file, ``rw-r--r--``) and the same compression, whatever the file's time, mode or
    the umask of the machine that wrote it.
    """
    with zipfile.ZipFile(path, "w") as archive:
        for name, content in members:
            info = zipfile.ZipInfo(name, date_time=ARCHIVE_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.create_system = 3  # Unix, as the permissions below are written
            info.external_attr = (stat.S_IFREG | 0o644) << 16
            archive.writestr(info, content.read_bytes() if isinstance(content, Path) else content)


_build_keys: dict[tuple, str] = {}


def _key_inputs(name: str, root: Path) -> list[Path]:
    """Every file the key of a model depends on: its sources and what generates and builds them."""
    directory = root / name
    sources = sorted((root / COMMON_DIR).glob("*.[ch]")) + sorted(directory.glob("*.c")) + [directory / "model.yaml"]
    here = Path(__file__)
    return [*sources, here, here.with_name("generate.py"), here.parents[1] / "toolchain.py"]


def _build_key(name: str, root: Path, version: str) -> str:
    """The cache key of a model (the head of :func:`source_hash`), remembered while its files keep
    their stat.

    Parsing model.yaml and hashing costs about 50 ms a model, at every ``cosim run`` and in every
    batch worker. The key is remembered in this process and in the cache directory, under the
    path, mtime and size of every file it depends on (as Python's own bytecode cache does): it is
    recomputed only when one of them changes. A remembered key that cannot be read is computed
    again; one that cannot be written is not remembered.
    """
    stats = tuple((str(p), st.st_mtime_ns, st.st_size) for p, st in ((p, p.stat()) for p in _key_inputs(name, root)))
    signature = (name, str(root), version, sys.platform, GENERATOR_VERSION, stats)
    if signature in _build_keys:
        return _build_keys[signature]
    stored = cache_dir() / "keys" / f"{name}-{hashlib.sha256(repr(signature).encode()).hexdigest()[:32]}"
    try:
        key = stored.read_text()
    except OSError:
        key = ""
    if len(key) != 16 or any(c not in "0123456789abcdef" for c in key):
        from cosim.fmu.model_table import load_model  # only here: a remembered key needs no model table

        key = source_hash(load_model(root / name), root, version)[:16]
        try:
            atomic_write(stored, key, durable=False)  # found again or computed again: no fsync
        except OSError:
            pass
    _build_keys[signature] = key
    return key


def ensure_fmu(name: str, *, root: Path | None = None, fmi_version: str = "2.0") -> Path:
    """The path of a built FMU, building it first if its sources changed since the last build
    (from ``root``, default the package's sources)."""
    root = root or sources_root()
    version = _version(fmi_version)
    directory = root / name
    if not (directory / "model.yaml").is_file():
        raise BuildError(f"unknown FMU {name!r}: expected one of {model_names(root)}")
    key = _build_key(name, root, version)
    suffix = "" if version == "2.0" else "-fmi3"
    target = cache_dir() / f"{name}-{key}{suffix}" / f"{name}.fmu"
    if not target.is_file():
        build_fmu(name, target.parent, root=root, fmi_version=version)
    return target


def build_all(out_dir: Path | None = None, *, fmi_version: str = "2.0") -> list[Path]:
    """Build every model for one FMI version, into ``out_dir`` if given, else into the cache."""
    names = model_names()
    if out_dir is None:
        return [ensure_fmu(name, fmi_version=fmi_version) for name in names]
    return [build_fmu(name, out_dir, fmi_version=fmi_version) for name in names]
