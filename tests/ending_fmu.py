"""An FMU that ends the simulation itself, as the Reference FMUs' Stair does at t = 9: AuvLinear
with a parameter ``end_at``, built at test time (FMI 2.0 or 3.0) from a patched copy of the sources.

From the step that reaches ``end_at`` on (``end_at`` < 0: never), FMI 2.0's ``fmi2DoStep``
returns ``fmi2Discard`` and ``fmi2GetBooleanStatus(fmi2Terminated)`` says true; FMI 3.0's
``fmi3DoStep`` sets ``terminateSimulation``. The last successful time (``fmi2GetRealStatus``,
``lastSuccessfulTime``) is ``end_at`` itself, so an ``end_at`` between two communication points
is an FMU that ends within a step. Nothing is committed as a binary: the FMU is built into the
FMU cache, keyed by its patched sources.
"""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

from ssp_support import ssd_component, ssd_document

from cosim.fmu.build import ensure_fmu, sources_root

MODEL = "AuvEnds"
_DECLARATIONS = "int model_ends(const Instance *inst);\ndouble model_last_time(const Instance *inst);\n"
_MODEL_FUNCTIONS = """
/* The simulation ends once a step reaches end_at (< 0: never), at end_at itself. */
int model_ends(const Instance *inst) { return REAL(VR_end_at) >= 0.0 && inst->s.time >= REAL(VR_end_at) - 1e-9; }
double model_last_time(const Instance *inst) { return model_ends(inst) ? REAL(VR_end_at) : inst->s.time; }
"""


def _patch(path: Path, *replacements: tuple[str, str]) -> None:
    text = path.read_text()
    for old, new in replacements:
        assert old in text, f"{path.name}: {old!r} not found; the test FMU's patch needs updating"
        text = text.replace(old, new, 1)
    path.write_text(text)


def build_ending_fmu(root: Path, *, fmi_version: str) -> Path:
    """Stage the patched sources under ``root`` and build the FMU (``fmi_version`` "2.0" or "3.0")."""
    source = sources_root()
    shutil.copytree(source / "common", root / "common")
    shutil.copytree(source / "AuvLinear", root / MODEL)
    _patch(
        root / MODEL / "model.yaml",
        ("modelIdentifier: AuvLinear", f"modelIdentifier: {MODEL}"),
        ("variables:\n", "variables:\n  - {name: end_at, causality: parameter, variability: fixed, unit: s, start: -1.0}\n"),
    )
    (root / MODEL / "model.c").write_text((root / MODEL / "model.c").read_text() + _MODEL_FUNCTIONS)
    _patch(
        root / "common" / "fmi2_glue.c",
        (
            'return (fmi2Status)core_do_step((Instance *)c, "fmi2DoStep", currentCommunicationPoint, communicationStepSize);',
            'fmi2Status status = (fmi2Status)core_do_step((Instance *)c, "fmi2DoStep", currentCommunicationPoint, communicationStepSize);\n'
            "    return status <= fmi2Warning && model_ends((Instance *)c) ? fmi2Discard : status;",
        ),
        ("*value = inst->s.time;", "*value = model_last_time(inst);"),
        (
            '    (void)s; (void)value;\n    return no_status((Instance *)c, "fmi2GetBooleanStatus");',
            "    if (c && s == fmi2Terminated && value) {\n        *value = model_ends((Instance *)c);\n        return fmi2OK;\n    }\n"
            '    return no_status((Instance *)c, "fmi2GetBooleanStatus");',
        ),
        ("fmi2Status fmi2DoStep(", _DECLARATIONS + "fmi2Status fmi2DoStep("),
    )
    _patch(
        root / "common" / "fmi3_glue.c",
        (
            "if (terminateSimulation) *terminateSimulation = fmi3False;",
            "if (terminateSimulation) *terminateSimulation = status <= STATUS_WARNING && model_ends(inst);",
        ),
        ("*lastSuccessfulTime = inst->s.time;", "*lastSuccessfulTime = model_last_time(inst);"),
        ("fmi3Status fmi3DoStep(", _DECLARATIONS + "fmi3Status fmi3DoStep("),
    )
    return ensure_fmu(MODEL, root=root, fmi_version=fmi_version)


SSD = ssd_document(
    "ends",
    [
        ssd_component(
            "stair", "resources/AuvEnds.fmu", {"z": "output", "theta": "output"}, {"end_at": ("Real", "0.5"), "theta0": ("Real", "0.5")}
        )
    ],
    stop=1.0,
    step=0.01,
)


def write_ending_system(archive: Path, fmu: Path) -> Path:
    """An SSP archive of the ending FMU alone, ending at t = 0.5 of a run to t = 1."""
    with zipfile.ZipFile(archive, "w") as opened:
        opened.writestr("SystemStructure.ssd", SSD)
        opened.write(fmu, "resources/AuvEnds.fmu")
    return archive
