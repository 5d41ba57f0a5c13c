"""The C floor of the step-cost table: c_floor.c, built at benchmark time and run on the paper case.

c_floor.c makes the master's FMI calls per point straight through the functions it looks up in
the FMUs' own libraries (dlopen of the same built .fmu files the master runs, extracted here),
computes the law with the project's linear blocks and records the master's 14 columns into a
reused block: the bare C loop the compiled engine (cosim/native/engine.c) is measured against.

It is compiled here with the flags of the native library (CMake's Release optimisation, ``-O3
-DNDEBUG``, and :data:`cosim.toolchain.C_FLAGS`), the FMI headers of the installed FMPy and
``fmus/common/linear_block.h``; nothing built is kept.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

import fmpy
import numpy as np
from fmpy import extract
from paper_case import H, components_by_name

from cosim.fmu.slave import FmuSlave
from cosim.sim.prepare import Prepared
from cosim.toolchain import C_FLAGS, COMMON_DIR, sources_root

SOURCE = Path(__file__).resolve().with_name("c_floor.c")
COLUMNS = 14  # time and the master's 13 signals
#: The optimisation of CMake's Release build type, which the native library is built with.
RELEASE = ("-O3", "-DNDEBUG")


def build_c_floor(directory: Path) -> Path:
    """Compile c_floor.c into ``directory``; the program's path."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        raise RuntimeError("no C compiler (cc or gcc) on the PATH")
    program = directory / "c_floor"
    headers = Path(fmpy.__file__).resolve().parent / "c-code"
    command = [compiler, *RELEASE, *C_FLAGS, f"-I{headers}", f"-I{sources_root() / COMMON_DIR}", str(SOURCE), "-o", str(program), "-ldl"]
    subprocess.run(command, check=True, capture_output=True, text=True)
    return program


def _starts(slave: FmuSlave) -> list[str]:
    entries = []
    for name, value in slave.start_values.items():
        variable = slave.variables[name]
        if variable.type not in ("Real", "Integer"):
            raise RuntimeError(f"the C floor sets Real and Integer start values only; {slave.name}.{name} is {variable.type}")
        entries.append(f"{'r' if variable.type == 'Real' else 'i'} {variable.valueReference} {float(value)!r}")
    return entries


class CFloor:
    """The C floor over a prepared paper case: ``floor(steps)`` -> (seconds, theta at t_N).

    The FMUs are extracted once (into a folder :meth:`close` removes); every call runs the
    program once, which times its own loop, so start-up and initialisation are not counted.
    """

    def __init__(self, prepared: Prepared, program: Path) -> None:
        parts = components_by_name(prepared)
        controller, observer, waves, plant = parts["controller"], parts["observer"], parts["waves"], parts["plant"]
        wiring = sorted((c.source, c.target) for c in prepared.loop.connections)
        forces = [f"waves.{n}" for n in ("F_w", "F_q", "F_theta", "F_z")]
        expected = sorted(
            [(f, f"plant.{f[6:]}") for f in forces]
            + [(f, f"observer.{f[6:]}") for f in forces]
            + [(f"plant.{s}", f"controller.{s}") for s in ("w", "q", "theta", "z")]
            + [
                ("controller.delta_s", "plant.delta_s"),
                ("observer.xi_hat[1]", "controller.xi[1]"),
                ("observer.xi_hat[2]", "controller.xi[2]"),
            ]
        )
        ports = (waves.output_names, plant.input_names, plant.output_names, controller.input_names, observer.input_names)
        order = (
            ("F_w", "F_q", "F_theta", "F_z", "xi[1]", "xi[2]"),
            ("delta_s", "F_w", "F_q", "F_theta", "F_z"),
            ("w", "q", "theta", "z"),
            ("w", "q", "theta", "z", "xi[1]", "xi[2]"),
            ("F_w", "F_q", "F_theta", "F_z"),
        )
        plain = controller.limit is None and not prepared.plant_map.scales() and waves.tolerance is None and plant.tolerance is None
        if wiring != expected or ports != order or not plain:
            raise RuntimeError("the C floor is written for the paper case's wiring and ports, no fin limit, unit scales or tolerance")
        self.program = program
        self._folder = Path(tempfile.mkdtemp(prefix="c-floor-"))
        self._slaves = (waves, plant)
        self._unzipped = [Path(extract(str(s.path), unzipdir=str(self._folder / s.name))) for s in self._slaves]
        self._numbers = [
            f"step {H!r}",
            "controller " + " ".join(map(repr, controller.matrix.ravel().tolist())),
            "observer " + " ".join(map(repr, observer.matrix.ravel().tolist())),
            "xi_hat0 " + " ".join(map(repr, observer.initial.tolist())),
            "waves_out " + " ".join(str(waves.value_reference(n)) for n in waves.output_names),
            "plant_out " + " ".join(str(plant.value_reference(n)) for n in plant.output_names),
            "plant_in " + " ".join(str(plant.value_reference(n)) for n in plant.input_names),
        ]

    def _config(self, steps: int) -> Path:
        lines = list(self._numbers)
        for slave, unzipped in zip(self._slaves, self._unzipped):
            identifier = slave.description.coSimulation.modelIdentifier
            library = unzipped / "binaries" / "linux64" / f"{identifier}.so"
            resources = (unzipped / "resources").as_uri() + "/"
            starts = _starts(slave)
            lines.append(f"fmu {slave.name} {library} {slave.description.guid} {resources} {steps * H!r} {len(starts)} {' '.join(starts)}")
        path = self._folder / "config.txt"
        path.write_text("\n".join(lines) + "\n")
        return path

    def __call__(self, steps: int) -> tuple[float, float]:
        done = subprocess.run([str(self.program), str(self._config(steps)), str(steps)], check=True, capture_output=True, text=True)
        seconds, theta, _ = done.stdout.split()
        return float(seconds), float(theta)

    def rows(self, steps: int) -> np.ndarray:
        """Every row of a run of ``steps`` (< 4096) steps, the master's columns in its order."""
        out = self._folder / "rows.bin"
        subprocess.run([str(self.program), str(self._config(steps)), str(steps), str(out)], check=True, capture_output=True, text=True)
        return np.fromfile(out, dtype=np.float64).reshape(-1, COLUMNS)

    def close(self) -> None:
        shutil.rmtree(self._folder, ignore_errors=True)
