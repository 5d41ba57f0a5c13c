"""Build the FMI 2.0 Co-Simulation FMUs of ``fmus/`` from their C sources.

Each model directory holds ``model.yaml`` (its variable table) and ``model.c`` (its equations);
``fmus/common`` holds the model-independent FMI layer. From the variable table this module
generates both ``model_vars.h`` (value references, start values, ranges, the GUID) and
``modelDescription.xml``, so C and XML cannot drift apart. The binary is compiled with FMPy's
source-FMU build support (its CMake project and the FMI headers of the installed fmpy package),
and the ``.fmu`` carries its sources so other platforms can rebuild it.

Built FMUs are cached by a hash of everything that goes into them: editing a model rebuilds it,
and a fresh clone builds on first use.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from cosim.errors import BuildError

GENERATOR_VERSION = "1"
COMMON_DIR = "common"
CAUSALITIES = {"parameter", "calculatedParameter", "input", "output", "local"}
VARIABILITIES = {"constant", "fixed", "tunable", "discrete", "continuous"}

# Units used by the models, as SI base-unit exponents for modelDescription.xml.
BASE_UNITS: dict[str, dict[str, int]] = {
    "s": {"s": 1},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "kg": {"kg": 1},
    "kg.m": {"kg": 1, "m": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "N": {"kg": 1, "m": 1, "s": -2},
}


@dataclass(frozen=True)
class TableVariable:
    """One scalar variable of a model's variable table, as it appears in both the header and the XML."""

    name: str
    c_name: str  # identifier for the VR_ macro; array elements share their array's macro
    value_reference: int
    type: str  # "Real" | "Integer"
    causality: str
    variability: str
    start: float | int | None
    unit: str | None
    minimum: float | None
    maximum: float | None
    description: str


@dataclass(frozen=True)
class ModelSpec:
    """A model directory and its parsed variable table."""

    directory: Path
    identifier: str
    description: str
    integrator: str
    states: int
    can_interpolate_inputs: bool
    max_output_derivative_order: int
    default_experiment: dict[str, float]
    variables: tuple[TableVariable, ...]
    arrays: dict[str, int]  # array name -> value reference of its first element

    @property
    def inputs(self) -> list[TableVariable]:
        return [v for v in self.variables if v.causality == "input"]


# ---------------------------------------------------------------------------- sources


def sources_root() -> Path:
    """The directory holding the FMU sources (``fmus/`` of the repository or the installed copy)."""
    package = Path(__file__).resolve().parents[1]  # cosim/
    for candidate in (package / "_fmu_sources", package.parent / "fmus"):
        if (candidate / COMMON_DIR).is_dir():
            return candidate
    raise BuildError(f"FMU sources not found: expected {package.parent / 'fmus'} or {package / '_fmu_sources'}")


def model_names(root: Path | None = None) -> list[str]:
    """Names of the models that can be built, sorted."""
    root = root or sources_root()
    return sorted(p.name for p in root.iterdir() if (p / "model.yaml").is_file())


def _start_values(spec: Any, shape: tuple[int, ...], where: str) -> list[Any]:
    """Flatten a start value given as a nested list, a scalar, or ``{sparse: {"i,j": v}}``."""
    size = 1
    for n in shape:
        size *= n
    if isinstance(spec, dict) and set(spec) == {"sparse"}:
        values = [0.0] * size
        for key, value in spec["sparse"].items():
            index = [int(i) - 1 for i in str(key).split(",")]
            flat = 0
            for i, n in zip(index, shape):
                if not 0 <= i < n:
                    raise BuildError(f"{where}: index {key} outside the shape {shape}")
                flat = flat * n + i
            values[flat] = float(value)
        return values
    if isinstance(spec, list):
        flat_values: list[Any] = []

        def walk(item: Any) -> None:
            if isinstance(item, list):
                for element in item:
                    walk(element)
            else:
                flat_values.append(item)

        walk(spec)
        if len(flat_values) != size:
            raise BuildError(f"{where}: expected {size} start values for shape {shape} but found {len(flat_values)}")
        return flat_values
    return [spec] * size


def load_model(directory: Path) -> ModelSpec:
    """Parse ``model.yaml`` of one model directory into scalar variables with value references."""
    path = directory / "model.yaml"
    data = yaml.safe_load(path.read_text())
    variables: list[TableVariable] = []
    arrays: dict[str, int] = {}
    # Reals first, then integers, so that integer value references follow the reals and the C
    # layer can index both arrays from one numbering.
    entries = data["variables"]
    ordered = [e for e in entries if e.get("type", "Real") == "Real"] + [e for e in entries if e.get("type", "Real") == "Integer"]
    for entry in ordered:
        where = f"{path}: variable {entry.get('name')!r}"
        causality = entry["causality"]
        variability = entry.get("variability", "continuous" if causality in ("input", "output") else "fixed")
        if causality not in CAUSALITIES or variability not in VARIABILITIES:
            raise BuildError(f"{where}: unknown causality {causality!r} or variability {variability!r}")
        shape = tuple(entry.get("shape", ()))
        has_start = causality in ("input", "parameter")
        starts = _start_values(entry.get("start", 0.0), shape or (1,), where) if has_start else [None] * _size(shape)
        if shape:
            arrays[entry["name"]] = len(variables)
        for flat, start in enumerate(starts):
            index = _unravel(flat, shape)
            name = entry["name"] + ("[" + ",".join(str(i + 1) for i in index) + "]" if shape else "")
            variables.append(
                TableVariable(
                    name=name,
                    c_name=entry["name"],
                    value_reference=len(variables),
                    type=entry.get("type", "Real"),
                    causality=causality,
                    variability=variability,
                    start=start,
                    unit=entry.get("unit"),
                    minimum=entry.get("min"),
                    maximum=entry.get("max"),
                    description=entry.get("description", ""),
                )
            )
    for v in variables:
        if v.unit is not None and v.unit not in BASE_UNITS:
            raise BuildError(f"{path}: variable {v.name!r} has unit {v.unit!r}; known units: {sorted(BASE_UNITS)}")
    return ModelSpec(
        directory=directory,
        identifier=data["modelIdentifier"],
        description=data.get("description", ""),
        integrator=data["integrator"],
        states=int(data["states"]),
        can_interpolate_inputs=bool(data.get("canInterpolateInputs", False)),
        max_output_derivative_order=int(data.get("maxOutputDerivativeOrder", 0)),
        default_experiment=dict(data.get("defaultExperiment", {})),
        variables=tuple(variables),
        arrays=arrays,
    )


def _size(shape: tuple[int, ...]) -> int:
    size = 1
    for n in shape:
        size *= n
    return size


def _unravel(flat: int, shape: tuple[int, ...]) -> tuple[int, ...]:
    index = []
    for n in reversed(shape):
        index.append(flat % n)
        flat //= n
    return tuple(reversed(index))


def source_files(spec: ModelSpec, root: Path) -> list[Path]:
    """Every hand-written file that goes into the FMU, in a stable order."""
    files = sorted((root / COMMON_DIR).glob("*.[ch]")) + sorted(spec.directory.glob("*.c"))
    return files + [spec.directory / "model.yaml"]


def source_hash(spec: ModelSpec, root: Path) -> str:
    """sha256 over the sources, this generator and the platform: the cache key of a build."""
    digest = hashlib.sha256()
    digest.update(f"{GENERATOR_VERSION} {sys.platform} {spec.identifier}\n".encode())
    digest.update(Path(__file__).read_bytes())
    for path in source_files(spec, root):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def model_guid(spec: ModelSpec, root: Path) -> str:
    """The GUID, derived from the source hash so that any change of the model changes it."""
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "auv-cosim:" + source_hash(spec, root))) + "}"


# ---------------------------------------------------------------------------- generation


def _c_double(value: float | None) -> str:
    if value is None:
        return "NAN"
    if value == float("inf"):
        return "INFINITY"
    if value == float("-inf"):
        return "-INFINITY"
    return repr(float(value))


def generate_header(spec: ModelSpec, guid: str) -> str:
    """The text of ``model_vars.h``."""
    reals = [v for v in spec.variables if v.type == "Real"]
    integers = [v for v in spec.variables if v.type == "Integer"]
    inputs = spec.inputs
    lines = [
        f"/* Generated by cosim.fmu.build from {spec.identifier}/model.yaml. Do not edit. */",
        "#ifndef MODEL_VARS_H",
        "#define MODEL_VARS_H",
        "#include <math.h>",
        f'#define MODEL_IDENTIFIER "{spec.identifier}"',
        f'#define MODEL_GUID "{guid}"',
        f"#define N_REAL {len(reals)}",
        f"#define N_INTEGER {len(integers)}",
        f"#define N_INTEGER_ALLOC {max(1, len(integers))}",
        f"#define N_VARS {len(spec.variables)}",
        f"#define NX_MAX {max(1, spec.states)}",  # C has no zero-length arrays: a discrete model has no state
        f"#define N_INPUTS {len(inputs)}",
        f"#define CAN_INTERPOLATE_INPUTS {int(spec.can_interpolate_inputs)}",
        f"#define MAX_OUTPUT_DERIVATIVE_ORDER {spec.max_output_derivative_order}",
    ]
    if spec.integrator == "discrete":
        lines.append("#define MODEL_DISCRETE 1")
    if spec.integrator == "exact_linear":
        lines.append("#define MODEL_LINEAR 1")
        factor = 2 if spec.can_interpolate_inputs else 1
        lines.append(f"#define LIN_DIM_MAX {spec.states + factor * len(inputs)}")
    seen: set[str] = set()
    for v in spec.variables:
        if v.c_name not in seen:
            seen.add(v.c_name)
            lines.append(f"#define VR_{v.c_name} {v.value_reference}")
    for i, v in enumerate(inputs):
        lines.append(f"#define INPUT_{v.c_name} {i}")
    lines.append(
        f"static const unsigned int INPUT_VRS[{max(1, len(inputs))}] = {{" + ", ".join(str(v.value_reference) for v in inputs) + "};"
    )
    lines.append("static const double REAL_START[N_REAL] = {")
    lines += [f"    {_c_double(v.start if v.start is not None else 0.0)}, /* {v.name} */" for v in reals]
    lines.append("};")
    lines.append(
        "static const int INTEGER_START[N_INTEGER_ALLOC] = {" + (", ".join(str(int(v.start or 0)) for v in integers) or "0") + "};"
    )
    lines.append("#endif")
    return "\n".join(lines) + "\n"


def generate_table(spec: ModelSpec) -> str:
    """The variable table, in its own generated file because it needs the types of cosim_fmu.h."""
    causality = {
        "parameter": "CAUSALITY_PARAMETER",
        "calculatedParameter": "CAUSALITY_CALCULATED_PARAMETER",
        "input": "CAUSALITY_INPUT",
        "output": "CAUSALITY_OUTPUT",
        "local": "CAUSALITY_LOCAL",
    }
    lines = [
        f"/* Generated by cosim.fmu.build from {spec.identifier}/model.yaml. Do not edit. */",
        '#include "cosim_fmu.h"',
        "COSIM_INTERNAL const VarInfo VARS[N_VARS] = {",
    ]
    for v in spec.variables:
        has_start = int(v.causality in ("input", "parameter"))
        lines.append(
            f'    {{"{v.name}", TYPE_{v.type.upper()}, {causality[v.causality]}, VARIABILITY_{v.variability.upper()}, '
            f"{has_start}, {_c_double(v.minimum if v.minimum is not None else float('-inf'))}, "
            f"{_c_double(v.maximum if v.maximum is not None else float('inf'))}}},"
        )
    lines.append("};")
    return "\n".join(lines) + "\n"


def generate_model_description(spec: ModelSpec, guid: str, sources: list[str]) -> bytes:
    """The text of ``modelDescription.xml`` (FMI 2.0, Co-Simulation only)."""
    root = ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": "2.0",
            "modelName": spec.identifier,
            "guid": guid,
            "description": spec.description,
            "generationTool": "auv-cosim fmu_build",
            "variableNamingConvention": "structured",
            "numberOfEventIndicators": "0",
        },
    )
    cs = ET.SubElement(
        root,
        "CoSimulation",
        {
            "modelIdentifier": spec.identifier,
            "canHandleVariableCommunicationStepSize": "true",
            "canInterpolateInputs": str(spec.can_interpolate_inputs).lower(),
            "maxOutputDerivativeOrder": str(spec.max_output_derivative_order),
            "canBeInstantiatedOnlyOncePerProcess": "false",
            "canNotUseMemoryManagementFunctions": "false",
            "canGetAndSetFMUstate": "true",
            "canSerializeFMUstate": "true",
            "providesDirectionalDerivative": "false",
        },
    )
    files = ET.SubElement(cs, "SourceFiles")
    for name in sources:
        ET.SubElement(files, "File", {"name": name})
    units = sorted({v.unit for v in spec.variables if v.unit})
    if units:
        definitions = ET.SubElement(root, "UnitDefinitions")
        for unit in units:
            element = ET.SubElement(definitions, "Unit", {"name": unit})
            ET.SubElement(element, "BaseUnit", {k: str(e) for k, e in BASE_UNITS[unit].items()})
    categories = ET.SubElement(root, "LogCategories")
    ET.SubElement(categories, "Category", {"name": "logStatusError", "description": "errors"})
    ET.SubElement(categories, "Category", {"name": "logCalls", "description": "calls of fmi2 functions"})
    experiment = {k: repr(float(v)) for k, v in spec.default_experiment.items()}
    if experiment:
        ET.SubElement(root, "DefaultExperiment", experiment)
    variables = ET.SubElement(root, "ModelVariables")
    for v in spec.variables:
        attributes = {
            "name": v.name,
            "valueReference": str(v.value_reference),
            "causality": v.causality,
            "variability": v.variability,
        }
        if v.description:
            attributes["description"] = v.description
        if v.causality == "output":
            attributes["initial"] = "calculated"
        element = ET.SubElement(variables, "ScalarVariable", attributes)
        type_attributes: dict[str, str] = {}
        if v.unit:
            type_attributes["unit"] = v.unit
        if v.minimum is not None:
            type_attributes["min"] = _xml_number(v.minimum, v.type)
        if v.maximum is not None:
            type_attributes["max"] = _xml_number(v.maximum, v.type)
        if v.start is not None:
            type_attributes["start"] = _xml_number(v.start, v.type)
        ET.SubElement(element, v.type, type_attributes)
    structure = ET.SubElement(root, "ModelStructure")
    outputs = [i + 1 for i, v in enumerate(spec.variables) if v.causality == "output"]
    if outputs:
        element = ET.SubElement(structure, "Outputs")
        for index in outputs:
            ET.SubElement(element, "Unknown", {"index": str(index)})
        element = ET.SubElement(structure, "InitialUnknowns")
        for index in outputs:
            ET.SubElement(element, "Unknown", {"index": str(index)})
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _xml_number(value: float | int, type_name: str) -> str:
    return str(int(value)) if type_name == "Integer" else repr(float(value))


# ---------------------------------------------------------------------------- building


def cache_dir() -> Path:
    """Where built FMUs are kept: ``$COSIM_FMU_CACHE`` or ``~/.cache/auv-cosim/fmus``."""
    configured = os.environ.get("COSIM_FMU_CACHE")
    return Path(configured) if configured else Path.home() / ".cache" / "auv-cosim" / "fmus"


def cmake_executable() -> str:
    """The cmake of the `cmake` wheel (a dependency of fmpy) beside the interpreter, else the PATH's."""
    # The cmake wheel that fmpy depends on puts cmake beside the interpreter.
    beside = Path(sys.executable).parent / "cmake"
    found = str(beside) if beside.exists() else shutil.which("cmake")
    if not found:
        raise BuildError("cmake not found: install the 'cmake' package (a dependency of fmpy)")
    return found


def stage_model(spec: ModelSpec, root: Path, unzipdir: Path) -> None:
    """Lay out an FMU directory with sources and modelDescription.xml, ready to compile."""
    guid = model_guid(spec, root)
    sources = unzipdir / "sources"
    sources.mkdir(parents=True)
    for path in source_files(spec, root):
        if path.suffix in (".c", ".h"):
            shutil.copy2(path, sources / path.name)
    (sources / "model_vars.h").write_text(generate_header(spec, guid))
    (sources / "model_table.c").write_text(generate_table(spec))
    c_files = sorted(p.name for p in sources.glob("*.c"))
    (unzipdir / "modelDescription.xml").write_bytes(generate_model_description(spec, guid, c_files))


def compile_binary(unzipdir: Path) -> None:
    """Compile ``binaries/<platform>/`` with FMPy's CMake project, capturing the compiler output."""
    from fmpy.build import create_cmake_settings

    build_dir = Path(tempfile.mkdtemp(prefix="cosim-cmake-"))
    try:
        # libm is linked explicitly: the nonlinear model calls sin and cos.
        create_cmake_settings(unzipdir, build_dir, cmake_options={"CMAKE_C_STANDARD_LIBRARIES:STRING": "-lm"})
        import fmpy

        source_dir = Path(fmpy.__file__).parent / "c-code"
        for command in (
            [cmake_executable(), "-S", str(source_dir), "-B", str(build_dir)],
            [cmake_executable(), "--build", str(build_dir), "--target", "install", "--config", "Release"],
        ):
            done = subprocess.run(command, capture_output=True, text=True)
            if done.returncode != 0:
                raise BuildError(f"building {unzipdir.name} failed:\n{done.stdout[-4000:]}\n{done.stderr[-4000:]}")
    finally:
        shutil.rmtree(build_dir, ignore_errors=True)


def build_fmu(name: str, out_dir: Path, *, root: Path | None = None) -> Path:
    """Build one model into ``out_dir/<name>.fmu`` (written atomically) and return its path."""
    root = root or sources_root()
    directory = root / name
    if not (directory / "model.yaml").is_file():
        raise BuildError(f"unknown FMU {name!r}: expected one of {model_names(root)}")
    spec = load_model(directory)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"cosim-{name}-") as temp:
        unzipdir = Path(temp) / name
        stage_model(spec, root, unzipdir)
        compile_binary(unzipdir)
        partial = out_dir / f".{name}.fmu.{os.getpid()}.partial"
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
            for path in sorted(unzipdir.rglob("*")):
                if path.is_file():
                    archive.write(path, path.relative_to(unzipdir).as_posix())
        target = out_dir / f"{name}.fmu"
        os.replace(partial, target)
    return target


_build_keys: dict[tuple, str] = {}


def _build_key(name: str, root: Path) -> str:
    """The cache key of a model, remembered per process while its files keep their stat.

    Parsing model.yaml and hashing costs about 80 ms; a batch asks for the same FMUs thousands of
    times, so the key is recomputed only when a source file's mtime or size changes.
    """
    directory = root / name
    files = sorted((root / COMMON_DIR).glob("*.[ch]")) + sorted(directory.glob("*.c")) + [directory / "model.yaml"]
    signature = (name, str(root), tuple((str(p), p.stat().st_mtime_ns, p.stat().st_size) for p in files))
    if signature not in _build_keys:
        _build_keys[signature] = source_hash(load_model(directory), root)[:16]
    return _build_keys[signature]


def ensure_fmu(name: str) -> Path:
    """The path of a built FMU, building it first if its sources changed since the last build."""
    root = sources_root()
    directory = root / name
    if not (directory / "model.yaml").is_file():
        raise BuildError(f"unknown FMU {name!r}: expected one of {model_names(root)}")
    key = _build_key(name, root)
    target_dir = cache_dir() / f"{name}-{key}"
    target = target_dir / f"{name}.fmu"
    if not target.is_file():
        build_fmu(name, target_dir, root=root)
    return target


def build_all(out_dir: Path | None = None) -> list[Path]:
    """Build every model, into ``out_dir`` if given, else into the cache."""
    names = model_names()
    if out_dir is None:
        return [ensure_fmu(name) for name in names]
    return [build_fmu(name, out_dir) for name in names]
