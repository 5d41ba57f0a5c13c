"""Shared fixtures: the FMUs, built once per session from fmus/ (cached by source hash), each
unpacked once, and instantiated by name per test (tests/fmu_support.py)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from fmpy import extract
from fmu_support import LogCapture, Slave

from cosim.fmu.build import ensure_fmu, model_names


@pytest.fixture(scope="session")
def fmu_paths() -> dict[str, Path]:
    """Built FMUs by model name."""
    return {name: ensure_fmu(name) for name in model_names()}


@pytest.fixture(scope="session")
def auv_linear_fmu(fmu_paths: dict[str, Path]) -> Path:
    return fmu_paths["AuvLinear"]


@pytest.fixture(scope="session")
def auv_nonlinear_fmu(fmu_paths: dict[str, Path]) -> Path:
    return fmu_paths["AuvNonlinear"]


@pytest.fixture(scope="session")
def wave_fmu(fmu_paths: dict[str, Path]) -> Path:
    return fmu_paths["WaveExosystem"]


@pytest.fixture(scope="session")
def unpacked(fmu_paths: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Each FMU extracted once for the session."""
    root = tmp_path_factory.mktemp("unpacked")
    return {name: Path(extract(str(path), unzipdir=str(root / name))) for name, path in fmu_paths.items()}


@pytest.fixture
def open_slave(unpacked: dict[str, Path]):
    """A factory of instantiated Slaves, all freed at the end of the test.

    open_slave(name, instance="instance", *, guid=None, log=False, terminate=False): guid and log as
    in Slave; terminate=True calls fmi2Terminate before fmi2FreeInstance at the end.
    """
    created: list[tuple[Slave, bool]] = []

    def open_(
        name: str, instance: str = "instance", *, guid: str | None = None, log: LogCapture | bool = False, terminate: bool = False
    ) -> Slave:
        slave = Slave(unpacked[name], instance, guid=guid, log=log)
        created.append((slave, terminate))
        return slave

    yield open_
    for slave, terminate in created:
        if terminate:
            slave.fmu.terminate()
        slave.fmu.freeInstance()


@pytest.fixture(scope="session")
def foreign_vehicle_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A vehicle FMU from another exporter (PythonFMU), other names, pitch in degrees; built once."""
    from foreign_vehicle import build_foreign_vehicle

    return build_foreign_vehicle(tmp_path_factory.mktemp("foreign"))


@pytest.fixture(scope="session")
def actuated_vehicle_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A linear vehicle whose fin acts through a servo (lag, rate limit or delay, by parameters;
    tests/actuated_vehicle.py), built once."""
    from actuated_vehicle import build_actuated_vehicle

    return build_actuated_vehicle(tmp_path_factory.mktemp("actuated"))


@pytest.fixture(scope="session")
def remus100_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 6-DOF vehicle with the names and descriptions of Fossen's Python Vehicle Simulator
    (tests/remus100_vehicle.py), built once."""
    from remus100_vehicle import build_remus100

    return build_remus100(tmp_path_factory.mktemp("remus100"))


@pytest.fixture(scope="session")
def fmi3_paths() -> dict[str, Path]:
    """The project's FMUs built as FMI 3.0 Co-Simulation FMUs, by model name."""
    return {name: ensure_fmu(name, fmi_version="3.0") for name in model_names()}


@pytest.fixture(scope="session")
def zoo(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The FMUs of tests/fmu_zoo.py (PythonFMU and PythonFMU3), built once for the session."""
    from fmu_zoo import MODELS_2, MODELS_3, build_zoo_fmu

    out = tmp_path_factory.mktemp("zoo")
    return {name: build_zoo_fmu(name, out) for name in [*MODELS_2, *MODELS_3]}


@pytest.fixture(scope="session")
def foreign_vehicle3_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The foreign vehicle as an FMI 3.0 FMU (PythonFMU3), built once."""
    from foreign_vehicle3 import build_foreign_vehicle3

    return build_foreign_vehicle3(tmp_path_factory.mktemp("foreign3"))


@pytest.fixture(scope="session")
def studies(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """The paper's case (1) under every controller type (tests/ssp_support.py), exported once: the
    SSP archive with the delay compensated and the controller FMU; the ODRC with observer also as
    the archive that accepts the delay."""
    from ssp_support import CONTROLLER_VARIANTS, Study, write_scenario

    from cosim.scenario import load_scenario
    from cosim.sim.prepare import prepare
    from cosim.ssp.controller_fmu import export_controller
    from cosim.ssp.export import export_study

    root = tmp_path_factory.mktemp("studies")
    found = {}
    for key, document in CONTROLLER_VARIANTS.items():
        scenario = write_scenario(root, document)
        prepared = prepare(load_scenario(scenario))
        predict = export_study(prepared, root / f"{key}.ssp").path
        accept = export_study(prepared, root / f"{key}-accept.ssp", predict=False).path if key == "odrc-poles" else None
        controller = export_controller(prepared, root / f"{key}.fmu").path
        found[key] = Study(scenario, predict, controller, accept)
    return found


@pytest.fixture(scope="session")
def spring_mass_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[int, Path]:
    """One mass of a coupled spring chain, FMUs from other exporters by FMI version: 2 (PythonFMU)
    and 3 (PythonFMU3); built once."""
    from spring_mass import build_spring_mass

    root = tmp_path_factory.mktemp("spring-mass")
    return {version: build_spring_mass(root, fmi_version=version) for version in (2, 3)}


@pytest.fixture(scope="session")
def crash_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """AuvLinear made to misbehave once t >= crash_at: abort() (crash_mode 1), a NULL write (2),
    hang inside fmi2DoStep, sleeping forever whatever signal comes, once it has created the file
    ``AuvCrash.hanging`` in the working directory for a test to wait for (3), write a garbage line into
    every inherited file descriptor 3..1023 once and go on (4), close them all once and go on (5), or
    make its depth NaN (6)."""
    from cosim.fmu.build import build_fmu, sources_root

    root = tmp_path_factory.mktemp("crash-sources")
    source = sources_root()
    (root / "common").symlink_to(source / "common")
    shutil.copytree(source / "AuvLinear", root / "AuvCrash")
    spec = (root / "AuvCrash" / "model.yaml").read_text().replace("modelIdentifier: AuvLinear", "modelIdentifier: AuvCrash")
    spec += (
        "  - {name: crash_at, causality: parameter, variability: fixed, unit: s, start: -1.0}\n"
        "  - {name: crash_mode, causality: parameter, variability: fixed, start: 1.0}\n"
    )
    (root / "AuvCrash" / "model.yaml").write_text(spec)
    model = (root / "AuvCrash" / "model.c").read_text()
    crash = (
        "    (void)u;\n"
        "    if (REAL(VR_crash_at) >= 0.0 && inst->s.time >= REAL(VR_crash_at)) {\n"
        "        if (REAL(VR_crash_mode) == 2.0) { volatile int *null = NULL; *null = 1; }\n"
        "        if (REAL(VR_crash_mode) == 3.0) {\n"
        '            FILE *hanging = fopen("AuvCrash.hanging", "w");\n'
        "            if (hanging) fclose(hanging);\n"
        "            for (;;) sleep(1000);\n"
        "        }\n"
        "        if (REAL(VR_crash_mode) == 6.0) {\n"
        "            inst->s.x[3] = NAN;\n"
        "        } else if (REAL(VR_crash_mode) == 4.0 || REAL(VR_crash_mode) == 5.0) {\n"
        "            static int done = 0;\n"
        "            if (!done) {\n"
        "                done = 1;\n"
        "                for (int fd = 3; fd < 1024; fd++) {\n"
        '                    if (REAL(VR_crash_mode) == 4.0) { ssize_t ignored = write(fd, "garbage,1,2,3\\n", 14); (void)ignored; }\n'
        "                    else close(fd);\n"
        "                }\n"
        "            }\n"
        "        } else {\n"
        "            abort();\n"
        "        }\n"
        "    }\n"
    )
    assert "    (void)u;\n" in model
    model = "#include <math.h>\n#include <stdio.h>\n#include <stdlib.h>\n#include <unistd.h>\n" + model.replace("    (void)u;\n", crash, 1)
    (root / "AuvCrash" / "model.c").write_text(model)
    return build_fmu("AuvCrash", tmp_path_factory.mktemp("crash-fmu"), root=root)


@pytest.fixture(scope="session")
def ending_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[int, Path]:
    """AuvLinear made to end the simulation itself once a step reaches end_at (tests/ending_fmu.py),
    by FMI version: 2 (fmi2Discard with fmi2Terminated) and 3 (terminateSimulation)."""
    from ending_fmu import build_ending_fmu

    return {version: build_ending_fmu(tmp_path_factory.mktemp(f"ending-{version}"), fmi_version=f"{version}.0") for version in (2, 3)}
