"""The fault-injection cases: bad input and faults, each with its exit code, message and what is kept.

Every case here is one row of ``docs/reliability.md`` (the machinery is in
``tests/fault_support.py``). After adding or changing a case, regenerate the page with

    .venv/bin/python tests/fault_cases.py

Adding a case is adding one entry to :data:`CASES`: a ``build`` that writes the inputs into the
:class:`~fault_support.Workspace` (it may use pytest fixtures, such as the misbehaving FMUs of
``conftest.py``, through ``Workspace.fixture``, and start helper processes through
``Workspace.background``), the command, and the expectations; a ``check`` of the files when it
writes something. The ``area`` groups the rows of the page; a new area gets its own section.
"""

from __future__ import annotations

import math
import os
import signal
import struct
import sys
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import yaml
from ending_fmu import write_ending_system
from fault_support import NOTHING, ROOT, SCENARIO, Case, Check, Workspace, nothing_written, render
from fmu_support import fmu_copy
from ssp_support import ssd_component, ssd_document

from cosim.sim.result_files import read_csv


def _edited(w: Workspace, *replacements: tuple[str, str], name: str = "s.yaml") -> None:
    """:data:`SCENARIO` as YAML text with ``(old, new)`` replaced: values exactly as people type them."""
    text = yaml.safe_dump(SCENARIO, sort_keys=False)
    for old, new in replacements:
        assert old in text, old
        text = text.replace(old, new)
    w.write(name, text)


def _bomb(w: Workspace) -> None:
    lines = ['a: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for previous, name in zip("abcdefgh", "bcdefghi"):
        lines.append(f"{name}: &{name} [{', '.join([f'*{previous}'] * 9)}]")
    w.write("bomb.yaml", "\n".join(lines) + "\n")


def _says(output: str, text: str) -> None:
    assert text in output, output


def _summary(w: Workspace) -> pd.DataFrame:
    return read_csv(w.root / "out" / "summary.csv", keep_default_na=False)


def _new_files(w: Workspace, before: dict[str, int]) -> set[str]:
    return {f for f, t in w.files().items() if before.get(f) != t}


def _only_in_out(w: Workspace, before: dict[str, int], output: str) -> None:
    new = _new_files(w, before)
    assert new and all(f.startswith("out/") for f in new), sorted(new)
    assert list(_summary(w)["name"]) == ["evil_a", "_b"]
    assert {f for f in new if f.endswith(".csv")} == {"out/evil_a.csv", "out/_b.csv", "out/summary.csv"}


def _one_name_column(w: Workspace, before: dict[str, int], output: str) -> None:
    header = (w.root / "out" / "summary.csv").read_text().splitlines()[0].split(",")
    assert header.count("name") == 1 and list(_summary(w)["name"]) == ["paper_calm", "paper_rough"]


def _start_holder(w: Workspace) -> None:
    w.scenario()
    w.batch()
    hold = "import time; from cosim.batch.lock import hold_output_dir\nwith hold_output_dir('out', what='holder'):\n    open('held', 'w').close(); time.sleep(120)"
    w.background("-c", hold, ready=lambda: (w.root / "held").exists())


def _holder_named(w: Workspace, before: dict[str, int], output: str) -> None:
    nothing_written(w, before, output)
    assert f"(pid {w.background_pids[0]} on " in output


def _every_file_reported(w: Workspace, before: dict[str, int], output: str) -> None:
    nothing_written(w, before, output)
    assert "a.yaml: controller.type: expected one of" in output and "good.yaml: valid" in output


def _killed_batch(w: Workspace) -> None:
    w.scenario(time={"start": 0.0, "stop": 20.0, "step": 0.01})
    w.batch(monte_carlo={"runs": 12, "seed": 1, "draw": {"disturbance.xi0": {"phase": {"amplitude": 1.0, "omega": 1.0}}}})
    done = lambda: len(list((w.root / "out").glob("s_mc*.json"))) >= 2  # noqa: E731
    process = w.background("-m", "cosim.cli", "batch", "b.yaml", "--workers", "1", "-q", ready=done)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()


def _resumed(w: Workspace, before: dict[str, int], output: str) -> None:
    summary = _summary(w)
    assert (summary["status"] == "complete").all() and len(summary) == 12
    skipped = int(output.split(" of 12 runs complete from an earlier invocation")[0].rsplit("\n", 1)[-1])
    assert skipped >= 2 and not list((w.root / "out").glob(".*.partial"))
    # A run complete before the kill (CSV and JSON written) is not redone.
    earlier = [f"out/{c}" for c in summary["csv"] if f"out/{c}".replace(".csv", ".json") in before]
    assert len(earlier) >= 2 and all(before[f] == w.files()[f] for f in earlier)


def _stopped_run(w: Workspace, before: dict[str, int], output: str) -> None:
    summary = _summary(w)
    assert list(summary["status"]) == ["complete", "incomplete"], list(summary["error"])
    rows = read_csv(w.root / "out" / summary["csv"][1])
    assert summary["csv"][1] == "s_stop=1000000.0.incomplete.csv" and 10 < len(rows) < 100001 and rows["time"].iloc[-1] < 1e6


def _killed_run(w: Workspace, before: dict[str, int], output: str) -> None:
    summary = _summary(w)
    assert list(summary["status"]) == ["failed", "complete"] and summary["csv"][0] == ""
    assert not list((w.root / "out").glob("*crash_at=0.5*"))


def _hung_fmu(w: Workspace) -> None:
    w.scenario(plant={"fmu": str(w.fixture("crash_fmu")), "parameters": {"theta0": 0.5, "crash_mode": 3.0}})
    w.batch(timeout=5, zip={"plant.parameters.crash_at": [0.5, -1.0]})  # time enough for the other run on a busy machine


def _no_dask(w: Workspace) -> None:
    w.scenario()
    w.batch()
    for module in ("distributed", "cosim.batch.executors.dask"):
        w.monkeypatch.setitem(sys.modules, module, None)  # as if dask were not installed


def _environment(**variables: str | None) -> Callable[[Workspace], None]:
    """A scenario, with environment variables set (None: unset) for the command."""

    def build(w: Workspace) -> None:
        w.scenario()
        w.write("cache-file", "a file, not a directory\n")
        for name, value in variables.items():
            if value is None:
                w.monkeypatch.delenv(name, raising=False)
            else:
                w.monkeypatch.setenv(name, value)

    return build


def _summary_file(w: Workspace) -> None:
    w.write("out/summary.csv", "run_id,name,status,error,wall_time_s,csv,iae_z\nabc,s,complete,,0.1,s.csv,1.0\n")


# ------------------------------------------------------------------------ misbehaving schedulers

# A server on a free localhost port, which it writes to the file ``port`` once it listens: it
# accepts and stays silent, answers whatever it is sent with an HTTP error, or sends random bytes.
SERVER = """
import os, random, socket, sys
kind = sys.argv[1]
listener = socket.create_server(("127.0.0.1", 0))
with open("port.partial", "w") as handle:
    handle.write(str(listener.getsockname()[1]))
os.replace("port.partial", "port")
held = []
while True:
    connection, _ = listener.accept()
    held.append(connection)
    if kind == "http" and connection.recv(65536):
        connection.sendall(b"HTTP/1.1 400 Bad Request\\r\\nContent-Length: 0\\r\\nConnection: close\\r\\n\\r\\n")
    elif kind == "random":
        connection.sendall(random.Random(1).randbytes(1 << 16))
"""


def _server(kind: str) -> Callable[[Workspace], None]:
    def build(w: Workspace) -> None:
        w.background("-c", SERVER, kind, ready=lambda: (w.root / "port").exists())
        w.substitutions["PORT"] = (w.root / "port").read_text()
        w.scenario()
        w.batch()

    return build


def _no_output_dir(w: Workspace, before: dict[str, int], output: str) -> None:
    nothing_written(w, before, output)
    assert not (w.root / "out").exists(), "the output directory was created"


# ------------------------------------------------------------------------- hostile FMU archives


def _fmu_copy(w: Workspace, name: str, extra: dict[str, bytes] | None = None, description: Callable[[str], str] | None = None) -> Path:
    """AuvLinear.fmu copied to ``name``, with ``extra`` entries added and its model description edited."""
    target = fmu_copy(w.fixture("fmu_paths")["AuvLinear"], w.root / name, description=description, extra=extra)
    w.scenario(plant={"fmu": name, "parameters": {"theta0": 0.5}})
    return target


def _declared_bomb(w: Workspace) -> None:
    """An FMU whose last entry declares 3 GiB uncompressed (it holds 1 KiB): the central
    directory says what a zip bomb's would, and it is refused before anything is extracted."""
    path = _fmu_copy(w, "bomb.fmu", {"resources/zeros.bin": bytes(1024)})
    data = bytearray(path.read_bytes())
    record = data.rfind(b"PK\x01\x02")  # the central directory entry of the last file
    assert data[record + 46 : record + 46 + 19] == b"resources/zeros.bin"
    struct.pack_into("<I", data, record + 24, 3 << 30)  # its uncompressed size
    path.write_bytes(bytes(data))


def _damaged_binary(damage: str) -> Callable[[Workspace], None]:
    """AuvLinear.fmu with its binary entry damaged: its deflate stream garbled, its encryption
    flag set, or its compression method 99 (AES in WinZip's scheme), in the local header and the
    central directory alike, as a broken or foreign zip tool would leave it."""

    def build(w: Workspace) -> None:
        path = _fmu_copy(w, "damaged.fmu")
        with zipfile.ZipFile(path) as archive:
            info = next(i for i in archive.infolist() if i.filename.startswith("binaries/"))
        data = bytearray(path.read_bytes())
        local = info.header_offset
        name_length, extra_length = struct.unpack_from("<HH", data, local + 26)
        central = data.find(b"PK\x01\x02")  # the central directory's records, to the entry's own
        while data[central + 46 : central + 46 + name_length] != info.filename.encode():
            central = data.find(b"PK\x01\x02", central + 4)
        if damage == "deflate":
            start = local + 30 + name_length + extra_length + 100
            data[start : start + 40] = bytes(b ^ 0xFF for b in data[start : start + 40])
        elif damage == "encrypted":
            for flags in (local + 6, central + 8):
                struct.pack_into("<H", data, flags, struct.unpack_from("<H", data, flags)[0] | 0x1)
        else:
            for method in (local + 8, central + 10):
                struct.pack_into("<H", data, method, 99)
        path.write_bytes(bytes(data))

    return build


def _model_exchange_only(text: str) -> str:
    return text.replace("<CoSimulation", "<ModelExchange").replace("</CoSimulation>", "</ModelExchange>")


def _nothing_outside(path: str) -> Check:
    def check(w: Workspace, before: dict[str, int], output: str) -> None:
        nothing_written(w, before, output)
        assert not Path(path).exists(), f"{path} was written"

    return check


# ------------------------------------------------------------------------------ runtime faults


def _crashing_plant(mode: float, crash_at: float = 0.5) -> Callable[[Workspace], None]:
    def build(w: Workspace) -> None:
        parameters = {"theta0": 0.5, "crash_at": crash_at, "crash_mode": mode}
        w.scenario(plant={"fmu": str(w.fixture("crash_fmu")), "parameters": parameters})

    return build


def _rows_before_the_fault(w: Workspace, before: dict[str, int], output: str) -> None:
    rows = read_csv(w.root / "out" / "s.incomplete.csv")
    meta = yaml.safe_load((w.root / "out" / "s.incomplete.json").read_text())
    assert (len(rows), rows["time"].iloc[-1], meta["status"], meta["rows"]) == (50, 0.49, "incomplete", 50)
    assert not (w.root / "out" / "s.csv").exists() and not list((w.root / "out").glob(".*"))


def _clean_rows(w: Workspace, stop: float = 1.0) -> pd.DataFrame:
    """The rows of the crash FMU's scenario run without its fault, in a folder of their own."""
    clean = w.root / "clean"
    clean.mkdir(exist_ok=True)
    parameters = {"theta0": 0.5, "crash_at": -1.0, "crash_mode": 1.0}
    document = {**SCENARIO, "time": {"start": 0.0, "stop": stop, "step": 0.01}, "output": {"csv": "clean.csv"}}
    path = w.write("clean/clean.yaml", {**document, "plant": {"fmu": str(w.fixture("crash_fmu")), "parameters": parameters}})
    from cosim.cli import main

    assert main(["run", str(path)]) == 0
    return read_csv(clean / "clean.csv")


def _bits(frame: pd.DataFrame) -> list:
    return frame.to_numpy().view("u8").tolist()


def _exactly_the_recorded_rows(w: Workspace, before: dict[str, int], output: str) -> None:
    text = (w.root / "out" / "s.csv").read_bytes()
    meta = yaml.safe_load((w.root / "out" / "s.json").read_text())
    assert b"garbage" not in text and meta["status"] == "complete" and meta["rows"] == 101
    assert _bits(read_csv(w.root / "out" / "s.csv")) == _bits(_clean_rows(w))


def _a_prefix_of_the_clean_run(at_least: int) -> Check:
    def check(w: Workspace, before: dict[str, int], output: str) -> None:
        rows = read_csv(w.root / "out" / "s.incomplete.csv")
        meta = yaml.safe_load((w.root / "out" / "s.incomplete.json").read_text())
        assert len(rows) >= at_least and meta["status"] == "incomplete" and meta["rows"] == len(rows)
        assert _bits(rows) == _bits(_clean_rows(w))[: len(rows)]
        assert not (w.root / "out" / "s.csv").exists() and not list((w.root / "out").glob(".*"))

    return check


def _both_named_and_kept(w: Workspace, before: dict[str, int], output: str) -> None:
    for name in ("a", "b"):
        assert f"{name}: INCOMPLETE after" in output, output
        meta = yaml.safe_load((w.root / "out" / f"{name}.incomplete.json").read_text())
        assert meta["status"] == "incomplete" and "time limit" in meta["reason"]
        assert read_csv(w.root / "out" / f"{name}.incomplete.csv").columns[0] == "time"


def _both_runs_complete(w: Workspace, before: dict[str, int], output: str) -> None:
    for name in ("a", "b"):
        assert yaml.safe_load((w.root / "out" / f"{name}.json").read_text())["status"] == "complete"
        assert len(read_csv(w.root / "out" / f"{name}.csv")) == 101


def _second_run_failed_after_first(w: Workspace, before: dict[str, int], output: str) -> None:
    assert yaml.safe_load((w.root / "out" / "a.json").read_text())["status"] == "complete"
    assert yaml.safe_load((w.root / "out" / "b.incomplete.json").read_text())["status"] == "incomplete"


def _rows_until_the_nan(w: Workspace, before: dict[str, int], output: str) -> None:
    rows = read_csv(w.root / "out" / "s.incomplete.csv")
    assert len(rows) == 51 and rows["time"].iloc[-1] == 0.5 and np.isnan(rows["z"].iloc[-1]) and np.isfinite(rows["z"].iloc[:-1]).all()


def _moving_folder(w: Workspace) -> None:
    """A long run, and a process that replaces its output folder by a file once rows are on disk."""
    w.scenario(time={"start": 0.0, "stop": 1e6, "step": 0.01}, output={"csv": "out/s.csv", "every": 1000})
    swap = (
        "import os, pathlib, time\n"
        "while not any(len(p.read_bytes().splitlines()) > 1 for p in pathlib.Path('out').glob('.s.csv.*.partial')):\n"
        "    time.sleep(0.02)\n"
        "os.rename('out', 'moved'); open('out', 'w').write('a file now\\n'); open('swapped', 'w').close()\n"
    )
    w.background("-c", swap)


def _folder_gone(w: Workspace, before: dict[str, int], output: str) -> None:
    assert (w.root / "swapped").exists() and (w.root / "out").is_file()
    assert "Traceback" not in output


def _full_disk(w: Workspace) -> None:
    w.small_disk("out", "96k")
    w.scenario(time={"start": 0.0, "stop": 30.0, "step": 0.01})  # about 750 kB of CSV


def _rows_that_fit(w: Workspace, before: dict[str, int], output: str) -> None:
    rows = read_csv(w.root / "out" / "s.incomplete.csv")
    assert 100 < len(rows) < 3001 and not list((w.root / "out").glob(".*"))
    clean = _clean_rows(w, stop=30.0)
    assert _bits(rows) == _bits(clean)[: len(rows)]


# ---------------------------------------------------------------------------------- SSP systems


def _system(w: Workspace, *replacements: tuple[str, str], name: str = "sys/study.ssd") -> Path:
    """The exported LQR loop of the paper's case (1) (the ``studies`` fixture) unpacked into
    ``sys/``, its SSD written to ``name`` with ``(old, new)`` replaced, as people edit one."""
    with zipfile.ZipFile(w.fixture("studies")["lqr"].predict) as archive:
        archive.extractall(w.root / "sys")
        text = archive.read("SystemStructure.ssd").decode()
    for old, new in replacements:
        assert old in text, old
        text = text.replace(old, new, 1)
    return w.write(name, text)


def _kept_until_the_fmu_ended(w: Workspace, before: dict[str, int], output: str) -> None:
    rows = read_csv(w.root / "out" / "x.csv")
    meta = yaml.safe_load((w.root / "out" / "x.json").read_text())
    assert (len(rows), rows["time"].iloc[-1], meta["status"], meta["steps_completed"]) == (51, 0.5, "complete", 50)
    assert meta["reason"].startswith("stair (AuvEnds.fmu) ended the simulation at t = 0.5")
    assert not list((w.root / "out").glob("*incomplete*"))


def _gearbox(w: Workspace, connectors: dict[str, str]) -> None:
    """An SSD of the zoo's FMI 3.0 Gearbox3 (Enumeration ports, Float64 arrays) with these connectors."""
    (w.root / "Gearbox3.fmu").write_bytes(w.fixture("zoo")["Gearbox3"].read_bytes())
    w.write("gearbox.ssd", ssd_document("gearbox", [ssd_component("box", "Gearbox3.fmu", connectors)]))


def _enumerations_as_numbers(w: Workspace, before: dict[str, int], output: str) -> None:
    rows = read_csv(w.root / "out" / "x.csv")
    assert list(rows["box.gear"]) == list(rows["box.engaged"]) == [1] * 11  # the start value, set once and read back


def _set_once(w: Workspace) -> None:
    (w.root / "SetOnce.fmu").write_bytes(w.fixture("zoo")["SetOnce"].read_bytes())
    w.write("once.ssd", ssd_document("once", [ssd_component("fmu", "SetOnce.fmu", {"charge": "input", "sets": "output"})]))


def _never_set(w: Workspace, before: dict[str, int], output: str) -> None:
    rows = read_csv(w.root / "out" / "x.csv")
    assert len(rows) == 11 and (rows["fmu.sets"] == 0).all() and (rows["fmu.charge"] == 2.0).all()


def _source_outside(w: Workspace) -> None:
    plant = w.root / "elsewhere" / "AuvLinear.fmu"
    plant.parent.mkdir()
    plant.write_bytes(w.fixture("fmu_paths")["AuvLinear"].read_bytes())
    _system(w, ('source="resources/plant.fmu"', 'source="../elsewhere/AuvLinear.fmu"'))


def _crashing_system(mode: float) -> Callable[[Workspace], None]:
    """The exported LQR loop with its plant replaced by the crash FMU (fault at t >= 0.5 s)."""

    def build(w: Workspace) -> None:
        binding = '<ssv:Parameter name="theta0">'
        fault = (
            f'<ssv:Parameter name="crash_at"><ssv:Real value="0.5"/></ssv:Parameter>'
            f'<ssv:Parameter name="crash_mode"><ssv:Real value="{mode}"/></ssv:Parameter>{binding}'
        )
        _system(w, ('source="resources/plant.fmu"', 'source="resources/crash.fmu"'), (binding, fault))
        (w.root / "sys" / "resources" / "crash.fmu").write_bytes(w.fixture("crash_fmu").read_bytes())

    return build


def _system_rows_before_the_fault(w: Workspace, before: dict[str, int], output: str) -> None:
    rows = read_csv(w.root / "out" / "study.incomplete.csv")
    meta = yaml.safe_load((w.root / "out" / "study.incomplete.json").read_text())
    assert (len(rows), rows["time"].iloc[-1], meta["status"], meta["format"]) == (50, 0.49, "incomplete", "auv-cosim-ssp-result/1")
    assert "plant.z" in rows.columns and not (w.root / "out" / "study.csv").exists() and not list((w.root / "out").glob(".*"))


# ------------------------------------------------------------------------------------- vehicles


def _servo_plant(w: Workspace, parameters: dict[str, float] | None = None, **scenario: object) -> None:
    """The linear vehicle with a fin servo (tests/actuated_vehicle.py) as ``servo.fmu``, and a
    scenario on it with these plant parameters and top-level keys."""
    (w.root / "servo.fmu").write_bytes(w.fixture("actuated_vehicle_fmu").read_bytes())
    w.scenario(plant={"fmu": "servo.fmu", "parameters": parameters or {}}, **scenario)


# ---------------------------------------------------------------------------------------- the cases

PHASES = {"runs": 10**7, "seed": 1, "draw": {"disturbance.xi0": {"phase": {"omega": 1.0}}}}


def _coupled_exosystem(n: int) -> dict[str, list]:
    """An explicit disturbance of n states: 2x2 oscillator blocks, and one entry coupling two of them."""
    G = np.kron(np.eye(n // 2), np.array([[0.0, 1.0], [-1.0, 0.0]]))
    G[0, 2] = 0.5
    return {"G": G.tolist(), "H": np.ones((4, n)).tolist(), "xi0": np.ones(n).tolist()}


# 5,014 characters, absolute so that the message's numbers do not depend on the workspace; never created.
LONG_PATH = "/cosim-nowhere" + "/abcd" * 1000

CASES: list[Case] = [
    # --- YAML files: one reader (cosim/yaml_files.py) for scenario, batch and coefficient files
    Case(
        "YAML files",
        "`1e-3` written for a number (YAML 1.1 reads a string)",
        "cosim validate s.yaml",
        0,
        "s.yaml: valid",
        NOTHING,
        lambda w: _edited(w, ("poles:\n    - -2\n    - -3", "kalman: {process_noise: 1e-3}")),
    ),
    Case(
        "YAML files",
        "a word where a number belongs (`process_noise: x`)",
        "cosim validate s.yaml",
        2,
        "s.yaml: controller.observer.kalman.process_noise: expected a number or a matrix (a list of lists of numbers) but found 'x'",
        NOTHING,
        lambda w: _edited(w, ("poles:\n    - -2\n    - -3", "kalman: {process_noise: x}")),
    ),
    Case(
        "YAML files",
        "`yes` for a boolean or number (YAML 1.1 reads true)",
        "cosim validate s.yaml",
        2,
        "s.yaml: controller.fin_limit: expected a number or null but found 'yes'",
        NOTHING,
        lambda w: _edited(w, ("  type: odrc\n", "  type: odrc\n  fin_limit: yes\n")),
    ),
    Case(
        "YAML files",
        "`1:30` for a number (YAML 1.1 reads 90)",
        "cosim validate s.yaml",
        2,
        "s.yaml: time.stop: expected a number but found '1:30'",
        NOTHING,
        lambda w: _edited(w, ("stop: 1.0", "stop: 1:30")),
    ),
    Case(
        "YAML files",
        "a key given twice (a second `controller:`)",
        "cosim validate s.yaml",
        2,
        "s.yaml: line 7, column 1: controller: duplicate key 'controller' (first given on line 5); each key may appear once in a mapping",
        NOTHING,
        lambda w: w.write(
            "s.yaml",
            "name: s\ntime: {stop: 1.0, step: 0.01}\nplant: {fmu: AuvLinear}\n# the first design\n"
            "controller: {type: lqr}\n# and another one, later\ncontroller: {type: none}\n",
        ),
    ),
    Case(
        "YAML files",
        "a key given twice in a batch file",
        "cosim batch b.yaml",
        2,
        "b.yaml: line 4, column 1: sweep: duplicate key 'sweep' (first given on line 2)",
        NOTHING,
        lambda w: (w.scenario(), w.write("b.yaml", "base: s.yaml\nsweep: {controller.alpha: [0.1]}\noutput: {dir: out}\nsweep: {}\n")),
    ),
    Case(
        "YAML files",
        "an alias bomb (billion laughs: 9 levels of 9 aliases)",
        "cosim validate bomb.yaml",
        2,
        "bomb.yaml: line 6, column 4: f: aliases expand the document to more than 100,000 values (an alias bomb?)",
        NOTHING,
        _bomb,
    ),
    Case(
        "YAML files",
        "a recursive alias",
        "cosim validate s.yaml",
        2,
        "s.yaml: line 1, column 7: name[0]: a recursive alias (the value contains itself)",
        NOTHING,
        lambda w: w.write("s.yaml", "name: &x [*x]\n"),
    ),
    Case(
        "YAML files",
        "an integer beyond 64 bits",
        "cosim validate s.yaml",
        2,
        "s.yaml: line 3, column 17: invalid YAML: the integer 99999999999999999999 is outside the 64-bit range",
        NOTHING,
        lambda w: w.write("s.yaml", "name: s\ntime: {stop: 1.0, step: 0.01}\noutput: {every: 99999999999999999999}\n"),
    ),
    Case(
        "YAML files",
        "a number beyond the float range (`1e999`)",
        "cosim validate s.yaml",
        2,
        "s.yaml: line 2, column 14: invalid YAML: the number 1e999 is beyond the float range",
        NOTHING,
        lambda w: w.write("s.yaml", "name: s\ntime: {stop: 1e999, step: 0.01}\n"),
    ),
    Case(
        "YAML files",
        "a NUL byte in a YAML file",
        "cosim validate s.yaml",
        2,
        "s.yaml: line 1, column 8: invalid YAML: a NUL byte (U+0000) is not allowed; a YAML file holds printable text only",
        NOTHING,
        lambda w: w.write("s.yaml", "name: s\0x\ntime: {stop: 1.0, step: 0.01}\nplant: {fmu: AuvLinear}\n"),
    ),
    Case(
        "YAML files",
        'a NUL character in the scenario name (`name: "s\\0"`)',
        "cosim run s.yaml",
        2,
        "s.yaml: name: expected text without NUL characters (\\0) but found 's\\x00'",
        NOTHING,
        lambda w: _edited(w, ("name: s\n", 'name: "s\\0"\n')),
    ),
    Case(
        "YAML files",
        "a NUL character in a path: `plant.fmu`",
        "cosim validate s.yaml",
        2,
        "s.yaml: plant.fmu: expected text without NUL characters (\\0) but found 'plant\\x00.fmu'",
        NOTHING,
        lambda w: _edited(w, ("fmu: AuvLinear", 'fmu: "plant\\0.fmu"')),
    ),
    Case(
        "YAML files",
        "a NUL character in a path: `output.csv`",
        "cosim run s.yaml",
        2,
        "s.yaml: output.csv: expected text without NUL characters (\\0) but found 'out/s\\x00.csv'",
        NOTHING,
        lambda w: _edited(w, ("csv: out/s.csv", 'csv: "out/s\\0.csv"')),
    ),
    Case(
        "YAML files",
        "a NUL character in a path: `controller.design_model.coefficients`",
        "cosim validate s.yaml",
        2,
        "s.yaml: controller.design_model.coefficients: expected text without NUL characters (\\0) but found 'remus\\x00.yaml'",
        NOTHING,
        lambda w: _edited(w, ("  type: odrc\n", '  type: odrc\n  design_model: {coefficients: "remus\\0.yaml"}\n')),
    ),
    Case(
        "YAML files",
        "a NUL character in a batch case's name",
        "cosim batch b.yaml",
        2,
        "b.yaml: cases.calm.name: expected text without NUL characters (\\0) but found 'paper\\x00calm'",
        NOTHING,
        lambda w: (w.scenario(), w.write("b.yaml", 'base: s.yaml\noutput: {dir: out}\ncases: {calm: {name: "paper\\0calm"}}\n')),
    ),
    Case(
        "YAML files",
        "`timeout: .nan` in a batch file",
        "cosim batch b.yaml",
        2,
        "b.yaml: timeout: expected a number of seconds in [0.001, 1e+09] but found nan",
        NOTHING,
        lambda w: (w.scenario(), w.write("b.yaml", "base: s.yaml\noutput: {dir: out}\ntimeout: .nan\n")),
    ),
    Case(
        "YAML files",
        "`draw: {uniform: [.nan, 1.0]}` in a batch's Monte Carlo",
        "cosim batch b.yaml",
        2,
        "b.yaml: monte_carlo.draw.controller.alpha.uniform: expected finite numbers but found [nan, 1.0]",
        NOTHING,
        lambda w: (
            w.scenario(),
            w.write(
                "b.yaml",
                "base: s.yaml\noutput: {dir: out}\nmonte_carlo: {runs: 2, seed: 1, draw: {controller.alpha: {uniform: [.nan, 1.0]}}}\n",
            ),
        ),
    ),
    Case(
        "YAML files",
        "`draw: {uniform: [-1e308, 1e308]}`: a range beyond the float range",
        "cosim batch b.yaml",
        2,
        "b.yaml: monte_carlo.draw.controller.alpha.uniform: expected high - low within the float range (about 1.8e308) but found [-1e+308, 1e+308]",
        NOTHING,
        lambda w: (
            w.scenario(),
            w.write(
                "b.yaml",
                "base: s.yaml\noutput: {dir: out}\nmonte_carlo: {runs: 2, seed: 1, draw: {controller.alpha: {uniform: [-1e308, 1e308]}}}\n",
            ),
        ),
    ),
    Case(
        "YAML files",
        "a syntax error",
        "cosim validate s.yaml",
        2,
        "s.yaml: line 3, column 1: invalid YAML: expected ',' or ']'",
        NOTHING,
        lambda w: w.write("s.yaml", "name: s\nplant: [1, 2\n"),
    ),
    # --- Size before allocation (cosim/sim/result_size.py)
    Case(
        "Size",
        "`time.stop: 1e308`",
        "cosim validate s.yaml",
        2,
        "s.yaml: time: expected a finite number of steps, found (stop - start) / step = (1e+308 - 0.0) / 0.01 = inf",
        NOTHING,
        lambda w: w.scenario(time={"start": 0.0, "stop": 1e308, "step": 0.01}),
    ),
    Case(
        "Size",
        "`time: {stop: 1e300, step: 1e300}` (one step of 10^300 s)",
        "cosim run s.yaml",
        2,
        "s.yaml: time.stop: expected a time in [-1e+09, 1e+09] s (about 31.7 years either way) but found 1e+300",
        NOTHING,
        lambda w: w.scenario(time={"stop": 1e300, "step": 1e300}),
    ),
    Case(
        "Size",
        "10^9 steps, every one recorded (validate)",
        "cosim validate s.yaml",
        2,
        "s.yaml: output: the result would hold 1,000,000,001 rows (1,000,000,000 steps, output.every 1) x 14 columns",
        NOTHING,
        lambda w: w.scenario(time={"start": 0.0, "stop": 1e7, "step": 0.01}),
    ),
    Case(
        "Size",
        "10^9 steps, every one recorded (run)",
        "cosim run s.yaml",
        2,
        "(112 GB in memory, about 280 GB of CSV), more than the limit of 1e+08 values; record every m-th step with output.every: 141 or more",
        NOTHING,
        lambda w: w.scenario(time={"start": 0.0, "stop": 1e7, "step": 0.01}),
    ),
    Case(
        "Size",
        "a 300-character scenario name, which names the result file",
        "cosim validate s.yaml",
        2,
        "s.yaml: name: the result file is named after it (no output.csv given), and the file name has 304 bytes, more than the 226 it may have",
        NOTHING,
        lambda w: _edited(w, ("name: s\n", f"name: {'n' * 300}\n"), ("output:\n  csv: out/s.csv\n", "")),
    ),
    Case(
        "Size",
        "a 300-character file name in `output.csv`",
        "cosim run s.yaml",
        2,
        "s.yaml: output.csv: the file name has 304 bytes, more than the 226 it may have: a file name may have 255 bytes on this file system (NAME_MAX)",
        NOTHING,
        lambda w: w.scenario(output={"csv": "out/" + "n" * 300 + ".csv"}),
    ),
    Case(
        "Size",
        "a 5,000-character path in `output.csv` (ENAMETOOLONG)",
        "cosim run s.yaml",
        2,
        "s.yaml: output.csv: the path has 5,018 bytes, more than the 4,066 it may have: a path may have 4,095 bytes (PATH_MAX)",
        NOTHING,
        lambda w: w.scenario(output={"csv": LONG_PATH + ".csv"}),
    ),
    Case(
        "Size",
        "a 100,000-character path in `plant.fmu`",
        "cosim validate s.yaml",
        2,
        "s.yaml: plant.fmu: the path has 100,018 bytes, more than the 4,095 a path may have (PATH_MAX)",
        NOTHING,
        lambda w: w.scenario(plant={"fmu": "/cosim-nowhere" + "/abcd" * 20_000 + ".fmu"}),
    ),
    Case(
        "Size",
        "a 300-character file name in `controller.design_model.coefficients`",
        "cosim validate s.yaml",
        2,
        "s.yaml: controller.design_model.coefficients: the path has a name of 305 bytes, more than the 255 a file name may have on this file system (NAME_MAX)",
        NOTHING,
        lambda w: w.scenario(controller={**SCENARIO["controller"], "design_model": {"coefficients": "c" * 300 + ".yaml"}}),
    ),
    Case(
        "Size",
        "a 5,000-character `output.dir` in a batch",
        "cosim batch b.yaml",
        2,
        "b.yaml: output.dir: the path has 5,014 bytes, more than the 4,095 a path may have (PATH_MAX)",
        NOTHING,
        lambda w: (w.scenario(), w.write("b.yaml", {"base": "s.yaml", "output": {"dir": LONG_PATH}})),
    ),
    Case(
        "Size",
        "a Monte Carlo of 10^7 runs",
        "cosim batch b.yaml",
        2,
        "b.yaml: the batch expands to 10,000,000 runs (monte_carlo.runs 10,000,000), more than the limit of 100,000 runs per batch",
        NOTHING,
        lambda w: (w.scenario(), w.batch(monte_carlo=PHASES)),
    ),
    # --- Files: what a run writes, checked before it runs (cosim/sim/output_paths.py)
    Case(
        "Files",
        "the metadata JSON would overwrite the scenario file itself (`s.json` writing `s.csv`)",
        "cosim run s.json",
        2,
        "which is the scenario file itself; choose another output.csv",
        NOTHING,
        lambda w: w.write("s.json", {**SCENARIO, "output": {"csv": "s.csv"}}),
    ),
    Case(
        "Files",
        "a scenario would overwrite another scenario file of the same command",
        "cosim run a.yaml b.json",
        2,
        "which is a scenario file of this command; choose another output.csv",
        NOTHING,
        lambda w: (w.scenario("a.yaml", output={"csv": "b.csv"}), w.write("b.json", {**SCENARIO, "output": {"csv": "out/b.csv"}})),
    ),
    Case(
        "Files",
        "two scenarios of one command write the same file",
        "cosim run a.yaml b.yaml",
        2,
        "is written by a.yaml too; give each scenario its own output.csv",
        NOTHING,
        lambda w: (w.scenario("a.yaml"), w.scenario("b.yaml")),
    ),
    Case(
        "Files",
        "a batch's run would overwrite its base scenario (`base.json` in `output.dir`)",
        "cosim batch b.yaml",
        2,
        "which is the base scenario; choose another output.dir",
        NOTHING,
        lambda w: (w.write("base.json", {**SCENARIO, "name": "base"}), w.write("b.yaml", {"base": "base.json", "output": {"dir": "."}})),
    ),
    Case(
        "Files",
        "the output directory cannot be created (a file is in the way)",
        "cosim run s.yaml",
        2,
        "s.yaml: output.csv: cannot create the directory",
        NOTHING,
        lambda w: (w.write("out", "a file, not a directory\n"), w.scenario()),
    ),
    Case(
        "Files",
        "an output directory where no file can be created (`/proc`, whoever asks: root too)",
        "cosim run s.yaml",
        2,
        "s.yaml: output.csv: cannot write into /proc",
        NOTHING,
        lambda w: w.scenario(output={"csv": "/proc/cosim/s.csv"}),
    ),
    Case(
        "Files",
        "a batch's output directory cannot be created",
        "cosim batch b.yaml",
        2,
        "b.yaml: output.dir: cannot create the directory",
        NOTHING,
        lambda w: (w.write("out", "a file\n"), w.scenario(), w.batch()),
    ),
    Case(
        "Files",
        "several scenarios, one of them bad",
        "cosim run good.yaml bad.yaml",
        2,
        "bad.yaml: controller.type: expected one of odrc, lqr, regulator, none, python, fmu, mpc but found 'lqrr'",
        NOTHING,
        lambda w: (w.scenario("good.yaml"), w.scenario("bad.yaml", controller={"type": "lqrr"})),
    ),
    Case(
        "Files",
        "`cosim export` onto its own scenario file (`-o s.yaml`)",
        "cosim export s.yaml -o s.yaml",
        2,
        "s.yaml: -o: s.yaml would be written, which is the scenario file itself; choose another -o",
        NOTHING,
        lambda w: w.scenario(),
    ),
    Case(
        "Files",
        "`cosim export-controller` onto the scenario's plant FMU",
        "cosim export-controller s.yaml -o p.fmu",
        2,
        "p.fmu would be written, which is the plant FMU (plant.fmu); choose another -o",
        NOTHING,
        lambda w: _fmu_copy(w, "p.fmu"),
    ),
    Case(
        "Files",
        "`cosim export -o` an existing directory",
        "cosim export s.yaml -o out",
        2,
        "s.yaml: -o: out is a directory, expected a file path",
        NOTHING,
        lambda w: (w.scenario(), w.write("out/keep.txt", "kept\n")),
    ),
    Case(
        "Files",
        "`cosim export -o` where no file can be created (`/proc/x.ssp`)",
        "cosim export s.yaml -o /proc/x.ssp",
        2,
        "s.yaml: -o: cannot write into /proc",
        NOTHING,
        lambda w: w.scenario(),
    ),
    Case(
        "Files",
        "two scenarios whose outputs are one result (`csv: out/x` and `csv: out/x.csv`)",
        "cosim run a.yaml b.yaml",
        2,
        "b.yaml: output.csv: ",
        NOTHING,
        lambda w: (w.scenario("a.yaml", name="a", output={"csv": "out/x"}), w.scenario("b.yaml", name="b", output={"csv": "out/x.csv"})),
        check=lambda w, before, output: (nothing_written(w, before, output), _says(output, "out/x.csv is written by a.yaml too")),
    ),
    Case(
        "Files",
        "two scenarios whose outputs meet under `-o` (`csv: x` and `csv: sub/x.csv`)",
        "cosim run a.yaml b.yaml -o res",
        2,
        "res/x.csv is written by a.yaml too; give each scenario its own output.csv",
        NOTHING,
        lambda w: (w.scenario("a.yaml", name="a", output={"csv": "x"}), w.scenario("b.yaml", name="b", output={"csv": "sub/x.csv"})),
    ),
    Case(
        "Files",
        "a scenario's output named like another's incomplete result (`out/x.incomplete.csv` beside `out/x.csv`)",
        "cosim run a.yaml b.yaml",
        2,
        "b.yaml: output.csv: x.incomplete.csv is the name of the incomplete result of x.csv; choose a name not ending in .incomplete",
        NOTHING,
        lambda w: (
            w.scenario("a.yaml", name="a", output={"csv": "out/x.csv"}),
            w.scenario("b.yaml", name="b", output={"csv": "out/x.incomplete.csv"}),
        ),
    ),
    Case(
        "Files",
        "a batch `name` override with path separators (`name: ../../evil`)",
        "cosim batch b.yaml --workers 1 -q",
        0,
        "2 runs: 2 complete",
        "the run files in `out/` only, named `evil_a`, `_b`",
        lambda w: (w.scenario(), w.batch(cases={"a": {"name": "../../evil"}, "b": {"name": "/.."}})),
        check=_only_in_out,
    ),
    # --- FMU archives: checked before a byte is extracted (cosim/fmu/archive.py)
    Case(
        "FMU archives",
        "an FMU entry with an absolute path (`/tmp/cosim-evil`)",
        "cosim run s.yaml",
        2,
        "entry '/tmp/cosim-evil' has an absolute path",
        "nothing: no file written, inside the workspace or at the entry's path",
        lambda w: _fmu_copy(w, "evil.fmu", {"/tmp/cosim-evil": b"owned"}),
        check=_nothing_outside("/tmp/cosim-evil"),
    ),
    Case(
        "FMU archives",
        "an FMU entry that climbs out (`../../cosim-evil`)",
        "cosim validate s.yaml",
        2,
        "entry '../../cosim-evil' points outside the archive's folder ('..')",
        NOTHING,
        lambda w: _fmu_copy(w, "evil.fmu", {"../../cosim-evil": b"owned"}),
    ),
    Case(
        "FMU archives",
        "a zip bomb: 3 GiB declared in a few kB",
        "cosim run s.yaml",
        2,
        "the archive declares 3,072 MiB uncompressed",
        NOTHING,
        _declared_bomb,
    ),
    Case(
        "FMU archives",
        "a file that is not a zip archive, named `.fmu`",
        "cosim validate s.yaml",
        2,
        "junk.fmu: not a readable FMU archive (File is not a zip file)",
        NOTHING,
        lambda w: (w.write("junk.fmu", "not a zip file\n"), w.scenario(plant={"fmu": "junk.fmu"})),
    ),
    Case(
        "FMU archives",
        "a Model Exchange FMU where a Co-Simulation one is needed",
        "cosim run s.yaml",
        2,
        "expected a Co-Simulation FMU but it supports only Model Exchange",
        NOTHING,
        lambda w: _fmu_copy(w, "me.fmu", description=_model_exchange_only),
    ),
    Case(
        "FMU archives",
        "an FMU whose binary entry has a damaged deflate stream",
        "cosim validate s.yaml",
        2,
        "entry 'binaries/linux64/AuvLinear.so' is damaged: its data cannot be read back (Error -3 while decompressing data",
        NOTHING,
        _damaged_binary("deflate"),
    ),
    Case(
        "FMU archives",
        "an FMU whose binary entry is marked encrypted",
        "cosim run s.yaml",
        2,
        "entry 'binaries/linux64/AuvLinear.so' is encrypted; an FMU's entries must be readable without a password",
        NOTHING,
        _damaged_binary("encrypted"),
    ),
    Case(
        "FMU archives",
        "an FMU whose binary entry has compression method 99",
        "cosim run s.yaml",
        2,
        "entry 'binaries/linux64/AuvLinear.so' uses compression method 99; an FMU's entries are stored (method 0) or deflated (method 8)",
        NOTHING,
        _damaged_binary("method99"),
    ),
    Case(
        "FMU archives",
        "a hostile FMU given to `cosim inspect`",
        "cosim inspect bomb.fmu",
        2,
        "the archive declares 3,072 MiB uncompressed",
        NOTHING,
        _declared_bomb,
    ),
    # --- Runtime faults in cosim run: each run in a process of its own (cosim/sim/isolated.py)
    Case(
        "Runtime faults",
        "an FMU that segfaults at t = 0.5 s",
        "cosim run s.yaml",
        1,
        "s: INCOMPLETE after 49 steps: the run's process died (signal SIGSEGV) in plant (AuvCrash.fmu) during fmi2DoStep from t = 0.49 s",
        "every row before the crash (t = 0 .. 0.49 s) in `out/s.incomplete.csv` + `.json`; no temporary folder",
        _crashing_plant(2.0),
        check=_rows_before_the_fault,
    ),
    Case(
        "Runtime faults",
        "an FMU that calls `abort()` at t = 0.5 s",
        "cosim run s.yaml",
        1,
        "the run's process died (signal SIGABRT) in plant (AuvCrash.fmu) during fmi2DoStep from t = 0.49 s",
        "every row before the crash in `out/s.incomplete.csv` + `.json`",
        _crashing_plant(1.0),
        check=_rows_before_the_fault,
    ),
    Case(
        "Runtime faults",
        "an FMU that hangs inside `fmi2DoStep`, with `--timeout 5`",
        "cosim run s.yaml --timeout 5",
        1,
        "so its process was killed and its rows so far were kept (in plant (AuvCrash.fmu) during fmi2DoStep from t = 0.49 s)",
        "every row before the hang in `out/s.incomplete.csv` + `.json`",
        _crashing_plant(3.0),
        check=_rows_before_the_fault,
    ),
    Case(
        "Runtime faults",
        "an FMU that writes a garbage line into every file descriptor it inherited, at t = 0.5 s",
        "cosim run s.yaml",
        0,
        "s: complete, 100 steps",
        "the complete result in `out/s.csv`: exactly the 101 rows the run recorded (those of the run without the fault, to the bit)",
        _crashing_plant(4.0),
        check=_exactly_the_recorded_rows,
    ),
    Case(
        "Runtime faults",
        "an FMU that closes every file descriptor it inherited, at t = 0.5 s",
        "cosim run s.yaml",
        1,
        "the run's process closed the channel its parent watches it by (an FMU closing the descriptors it inherited?)",
        "the rows recorded before it was killed (at least t = 0 .. 0.49 s, each as without the fault) in `out/s.incomplete.csv` + `.json`",
        _crashing_plant(5.0),
        check=_a_prefix_of_the_clean_run(50),
    ),
    Case(
        "Runtime faults",
        "the same, with a time limit (`--timeout 300`)",
        "cosim run s.yaml --timeout 300",
        1,
        "the run's process closed the channel its parent watches it by",
        "as without the time limit",
        _crashing_plant(5.0),
        check=_a_prefix_of_the_clean_run(50),
    ),
    Case(
        "Runtime faults",
        "an FMU whose depth turns NaN at t = 0.5 s (Python engine)",
        "cosim run s.yaml",
        1,
        "s: INCOMPLETE after 50 steps: diverged: plant.z is not finite at t = 0.5",
        "the rows up to the first NaN (t = 0 .. 0.5 s) in `out/s.incomplete.csv` + `.json`",
        lambda w: w.scenario(
            plant={"fmu": str(w.fixture("crash_fmu")), "parameters": {"theta0": 0.5, "crash_at": 0.5, "crash_mode": 6.0}},
            master={"engine": "python"},
        ),
        check=_rows_until_the_nan,
    ),
    Case(
        "Runtime faults",
        "the same in the compiled loop: one reason from both engines",
        "cosim run s.yaml",
        1,
        "s: INCOMPLETE after 50 steps: diverged: plant.z is not finite at t = 0.5",
        "the same rows",
        lambda w: w.scenario(
            plant={"fmu": str(w.fixture("crash_fmu")), "parameters": {"theta0": 0.5, "crash_at": 0.5, "crash_mode": 6.0}},
            master={"engine": "native"},
        ),
        check=_rows_until_the_nan,
    ),
    Case(
        "Runtime faults",
        "a time limit that fires before the first step, with two scenarios",
        "cosim run a.yaml b.yaml --timeout 0.01",
        1,
        "a: INCOMPLETE after",
        "both runs named and kept as `out/a.incomplete.csv` and `out/b.incomplete.csv` (+ `.json`, reason: the time limit)",
        lambda w: [
            w.scenario(f"{n}.yaml", name=n, time={"start": 0.0, "stop": 1e6, "step": 0.01}, output={"csv": f"out/{n}.csv", "every": 1000})
            for n in "ab"
        ],
        check=_both_named_and_kept,
    ),
    Case(
        "Runtime faults",
        "the output folder replaced by a file while the run writes into it",
        "cosim run s.yaml",
        1,
        "out/s.csv: writing the result failed: Not a directory",
        "nothing more in `out` (now a file); the run stopped at its next block",
        _moving_folder,
        check=_folder_gone,
    ),
    Case(
        "Runtime faults",
        "a disk that fills up mid-run (the output folder on a 96 KiB file system)",
        "cosim run s.yaml",
        1,
        "writing the result failed: No space left on device",
        "the rows that fit, whole, in `out/s.incomplete.csv` (each as without the fault); no partial file",
        _full_disk,
        check=_rows_that_fit,
        skip=lambda: None if os.geteuid() == 0 else "mounting a small file system needs root",
    ),
    # --- SSP systems: cosim run STUDY.ssp / .ssd, everything checked before an FMU is loaded (cosim/ssp/reading.py)
    Case(
        "SSP systems",
        "an SSD component whose source climbs out of its folder (`../elsewhere/AuvLinear.fmu`)",
        "cosim run sys/study.ssd -o out/x.csv",
        2,
        "ssd:Component 'plant' source '../elsewhere/AuvLinear.fmu': points outside",
        "nothing: the FMU beside the system is not loaded",
        _source_outside,
    ),
    Case(
        "SSP systems",
        "an SSD component whose source is a URL (`https://...`)",
        "cosim run sys/study.ssd -o out/x.csv",
        2,
        "a URI with scheme 'https'; expected a path relative to the SSD, inside the SSD's folder",
        NOTHING,
        lambda w: _system(w, ('source="resources/plant.fmu"', 'source="https://example.invalid/AuvLinear.fmu"')),
    ),
    Case(
        "SSP systems",
        'an SSD with an external entity (`<!ENTITY x SYSTEM "file:///etc/passwd">`, used in the content)',
        "cosim run sys/study.ssd -o out/x.csv",
        2,
        "a document type declaration (<!DOCTYPE>) declaring the entity 'x' (SYSTEM 'file:///etc/passwd'): not read",
        "nothing: the entity is not opened",
        lambda w: _system(w, ("?>", '?>\n<!DOCTYPE x [<!ENTITY x SYSTEM "file:///etc/passwd">]>'), ("<ssd:Elements>", "<ssd:Elements>&x;")),
    ),
    Case(
        "SSP systems",
        "an ssc:LinearTransformation factor `NaN`",
        "cosim run sys/study.ssd -o out/x.csv",
        2,
        "ssd:Connection controller.delta_s -> plant.delta_s: ssc:LinearTransformation: factor 'NaN': expected a finite number",
        NOTHING,
        lambda w: _system(
            w, ('endConnector="delta_s"/>', 'endConnector="delta_s"><ssc:LinearTransformation factor="NaN"/></ssd:Connection>')
        ),
    ),
    Case(
        "SSP systems",
        "an ssc:LinearTransformation offset `INF`",
        "cosim run sys/study.ssd -o out/x.csv",
        2,
        "ssc:LinearTransformation: offset 'INF': expected a finite number",
        NOTHING,
        lambda w: _system(
            w, ('endConnector="delta_s"/>', 'endConnector="delta_s"><ssc:LinearTransformation offset="INF"/></ssd:Connection>')
        ),
    ),
    Case(
        "SSP systems",
        "a parameter binding `NaN`",
        "cosim run sys/study.ssd -o out/x.csv",
        2,
        "ssv:Parameter 'theta0': ssv:Real: value 'NaN': expected a finite number",
        NOTHING,
        lambda w: _system(w, ('<ssv:Real value="5.0"/>', '<ssv:Real value="NaN"/>')),
    ),
    Case(
        "SSP systems",
        "an FMU that ends the simulation itself at t = 0.5 s of 1 s (fmi2Discard with fmi2Terminated, as the Reference FMUs' Stair)",
        "cosim run ends.ssp -o out/x.csv",
        0,
        "stair (AuvEnds.fmu) ended the simulation at t = 0.5 (fmi2DoStep returned fmi2Discard with fmi2Terminated)",
        "`out/x.csv` with every row to t = 0.5 s, the last one included, and `out/x.json` (`complete`, the reason)",
        lambda w: write_ending_system(w.root / "ends.ssp", w.fixture("ending_fmus")[2]),
        check=_kept_until_the_fmu_ended,
    ),
    Case(
        "SSP systems",
        "an FMI 3.0 array connector (a Float64 `y` with a Dimension, as StateSpace's)",
        "cosim run gearbox.ssd --step 0.01 -o out/x.csv",
        2,
        "ssd:Connector 'y': 'y' of Gearbox3.fmu is an array (3); expected a scalar variable (arrays are not supported)",
        NOTHING,
        lambda w: _gearbox(w, {"gear": "input", "y": "output"}),
    ),
    Case(
        "SSP systems",
        "FMI 3.0 Enumeration ports (set and got as Int64)",
        "cosim run gearbox.ssd --step 0.01 -o out/x.csv",
        0,
        "gearbox: complete, 10 steps",
        "`out/x.csv` (the Enumerations as numbers) and `out/x.json`",
        lambda w: _gearbox(w, {"gear": "input", "engaged": "output"}),
        check=_enumerations_as_numbers,
    ),
    Case(
        "SSP systems",
        "an unconnected input that the FMU refuses to have set during the run (fmi2Fatal, as crane-fmu's MobileCrane)",
        "cosim run once.ssd --step 0.01 -o out/x.csv",
        0,
        "once: complete, 10 steps",
        "`out/x.csv`, the input's column its start value 2 (set before initialisation, never again), and `out/x.json`",
        _set_once,
        check=_never_set,
    ),
    Case(
        "SSP systems",
        "OMSimulator's `relativeTolerance` annotation `-1e-4`",
        "cosim run sys/study.ssd -o out/x.csv",
        2,
        "ssc:Annotation org.openmodelica: FixedStepMaster: relativeTolerance '-1e-4': expected a number > 0",
        NOTHING,
        lambda w: _system(
            w,
            (
                "</ssd:Connections>",
                '</ssd:Connections><ssd:Annotations><ssc:Annotation type="org.openmodelica"><Annotations><SimulationInformation>'
                '<FixedStepMaster relativeTolerance="-1e-4"/></SimulationInformation></Annotations></ssc:Annotation></ssd:Annotations>',
            ),
        ),
    ),
    Case(
        "SSP systems",
        "`--tolerance` given for a scenario",
        "cosim run s.yaml --tolerance 1e-6",
        2,
        "--tolerance: for SSP systems (.ssp, .ssd) only",
        NOTHING,
        lambda w: w.scenario(),
    ),
    Case(
        "SSP systems",
        "`cosim validate` on an SSP archive",
        "cosim validate sys.ssp",
        0,
        "sys.ssp: valid (SSP system case1-lqr: 3 components, 13 connections, t = 0 .. 30 s, h = 0.01 s)",
        NOTHING,
        lambda w: (w.root / "sys.ssp").write_bytes(w.fixture("studies")["lqr"].predict.read_bytes()),
    ),
    Case(
        "SSP systems",
        "`cosim validate` on an SSD naming a component that does not exist",
        "cosim validate sys/study.ssd",
        2,
        "ssd:Connection controller.delta_s -> plnat.delta_s: no component 'plnat' (closest: plant)",
        NOTHING,
        lambda w: _system(w, ('endElement="plant"', 'endElement="plnat"')),
    ),
    Case(
        "SSP systems",
        "an SSP system whose default experiment means 10^9 rows",
        "cosim run sys/study.ssd -o out/study.csv",
        2,
        "sys/study.ssd: output: the result would hold 1,000,000,001 rows",
        NOTHING,
        lambda w: _system(w, ('stopTime="30.0"', 'stopTime="10000000.0"')),
    ),
    Case(
        "SSP systems",
        "the same through `--stop`",
        "cosim run sys/study.ssd --stop 1e7 -o out/study.csv",
        2,
        "sys/study.ssd: output: the result would hold 1,000,000,001 rows",
        NOTHING,
        lambda w: _system(w),
    ),
    Case(
        "SSP systems",
        "an FMU of an SSP system that segfaults at t = 0.5 s",
        "cosim run sys/study.ssd -o out/study.csv",
        1,
        "the run's process died (signal SIGSEGV) in plant (crash.fmu) during fmi2DoStep from t = 0.49 s",
        "every row before the crash in `out/study.incomplete.csv` + `.json`",
        _crashing_system(2.0),
        check=_system_rows_before_the_fault,
    ),
    Case(
        "SSP systems",
        "an FMU of an SSP system that hangs inside `fmi2DoStep`, with `--timeout 5`",
        "cosim run sys/study.ssd -o out/study.csv --timeout 5",
        1,
        "so its process was killed and its rows so far were kept (in plant (crash.fmu) during fmi2DoStep from t = 0.49 s)",
        "every row before the hang in `out/study.incomplete.csv` + `.json`",
        _crashing_system(3.0),
        check=_system_rows_before_the_fault,
    ),
    # --- Depth commands: reference schedules and operating points (cosim/control/reference.py, plant.map offset)
    Case(
        "Depth commands",
        "a reference whose times go back",
        "cosim validate s.yaml",
        2,
        "s.yaml: reference.z[1]: times must increase, but t = 0.25 follows t = 0.5",
        NOTHING,
        lambda w: w.scenario(reference={"z": [[0.5, 2.0], [0.25, 3.0]]}),
    ),
    Case(
        "Depth commands",
        "a reference time after the stop time",
        "cosim validate s.yaml",
        2,
        "s.yaml: reference.z[1]: t = 5.0 is outside the run's time [0.0, 1.0]",
        NOTHING,
        lambda w: w.scenario(reference={"z": [[0.5, 2.0], [5.0, 3.0]]}),
    ),
    Case(
        "Depth commands",
        "a commanded depth that is not a number (`.nan`)",
        "cosim validate s.yaml",
        2,
        "s.yaml: reference.z[0][1]: expected a finite number but found nan",
        NOTHING,
        lambda w: w.scenario(reference={"z": [[0.5, math.nan]]}),
    ),
    Case(
        "Depth commands",
        "a reference with no controller to follow it",
        "cosim validate s.yaml",
        2,
        "s.yaml: reference: controller type none follows no command",
        NOTHING,
        lambda w: w.scenario(reference={"z": [[0.5, 2.0]]}, controller={"type": "none"}, disturbance=None),
    ),
    Case(
        "Depth commands",
        "an operating point on a wave channel (`plant.map.F_w.offset`)",
        "cosim validate s.yaml",
        2,
        "s.yaml: plant.map.F_w.offset: an offset is the operating point of the fin or a state (delta_s, w, q, theta, z), not of F_w",
        NOTHING,
        lambda w: w.scenario(plant={"fmu": "AuvLinear", "map": {"F_w": {"name": "F_w", "offset": 1.0}}}),
    ),
    Case(
        "Depth commands",
        "an operating point that is not finite (`offset: .inf`)",
        "cosim validate s.yaml",
        2,
        "s.yaml: plant.map.z.offset: expected a finite number but found inf",
        NOTHING,
        lambda w: w.scenario(plant={"fmu": "AuvLinear", "map": {"z": {"name": "z", "offset": math.inf}}}),
    ),
    # --- Vehicles: plants from other exporters, as they are (cosim/plant/)
    Case(
        "Vehicles",
        "`cosim linearize` of a plant whose fin follows the command through a 0.1 s lag",
        "cosim linearize servo.fmu --param fin_lag=0.1",
        2,
        "does not predict the plant's responses: delta_s acts through a first-order lag of 0.1 s",
        NOTHING,
        _servo_plant,
    ),
    Case(
        "Vehicles",
        "the same with a pure delay of 0.1 s",
        "cosim linearize servo.fmu --param fin_delay=0.1",
        2,
        "delta_s acts through a delay of 0.1 s",
        NOTHING,
        _servo_plant,
    ),
    Case(
        "Vehicles",
        "`design_model: {model: linearize}` on a plant with a fin lag",
        "cosim run s.yaml",
        2,
        "s.yaml: controller.design_model: model: linearize: x' = A x + B u on x = [w, q, theta, z] does not predict the plant's "
        "responses: delta_s acts through a first-order lag of 0.3 s",
        NOTHING,
        lambda w: _servo_plant(
            w,
            {"fin_lag": 0.3},
            controller={"type": "lqr", "alpha": 0.5, "design_model": {"model": "linearize"}},
            disturbance=None,
        ),
    ),
    Case(
        "Vehicles",
        "`cosim trim` where no equilibrium exists (pitch and depth fixed, the fin alone cannot hold both)",
        "cosim trim remus.fmu --map delta_s=u_control[1] --map w=nu[2] --map q=nu[4] --map theta=eta[4] --map z=eta[2] "
        "--at theta=0.3 --at z=10",
        2,
        "remus.fmu: no equilibrium found with theta = 0.3, z = 10: 12 conditions in 11 unknowns",
        NOTHING,
        lambda w: (w.root / "remus.fmu").write_bytes(w.fixture("remus100_fmu").read_bytes()),
    ),
    Case(
        "Vehicles",
        "`cosim trim` holding a state the contract does not have",
        "cosim trim AuvLinear --at thta=1",
        2,
        "AuvLinear.fmu: at: 'thta' is not a contract state or input (closest: theta, F_theta)",
        NOTHING,
        lambda w: None,
    ),
    Case(
        "Vehicles",
        "`output.signals` naming a plant variable the FMU does not have (`plant.delta_mx`)",
        "cosim validate s.yaml",
        2,
        "s.yaml: output.signals[1]: 'plant.delta_mx': the plant FMU AuvNonlinear.fmu has no variable 'delta_mx' (closest: delta_max",
        NOTHING,
        lambda w: w.scenario(
            plant={"fmu": "AuvNonlinear"},
            controller={"type": "lqr", "alpha": 0.5},
            output={"csv": "out/s.csv", "signals": ["z", "plant.delta_mx"]},
        ),
    ),
    Case(
        "Vehicles",
        "wave-channel coefficients on a plant input that takes a force in newtons",
        "cosim validate s.yaml",
        2,
        "s.yaml: plant.disturbance_inputs.tau_wave[2]: remus.fmu's tau_wave[2] is a load in N, and the coefficients act on the "
        "wave channels, which are accelerations; expected {load: heave_force}",
        NOTHING,
        lambda w: (
            (w.root / "remus.fmu").write_bytes(w.fixture("remus100_fmu").read_bytes()),
            w.scenario(
                plant={
                    "fmu": "remus.fmu",
                    "map": {"delta_s": "u_control[1]", "w": "nu[2]", "q": "nu[4]", "theta": "eta[4]", "z": "eta[2]"},
                    "disturbance_inputs": {"tau_wave[2]": [31.2, 0, 0, 0]},
                },
                controller={"type": "none"},
            ),
        ),
    ),
    Case(
        "Vehicles",
        "`design_model: {model: remus}` without a speed, on a plant that has none",
        "cosim run s.yaml",
        2,
        "s.yaml: controller.design_model.u: model: remus linearises the coefficients at a forward speed, and the plant FMU "
        "AuvLinear.fmu has no variable u to take it from",
        NOTHING,
        lambda w: w.scenario(controller={"type": "lqr", "alpha": 0.5, "design_model": {"model": "remus"}}),
    ),
    # --- Batches
    Case(
        "Batches",
        "a second `cosim batch` on an output directory in use",
        "cosim batch b.yaml",
        2,
        "is in use by another cosim batch (pid ",
        NOTHING,
        _start_holder,
        check=_holder_named,
    ),
    Case(
        "Batches",
        "the batch before was killed with `kill -9`",
        "cosim batch b.yaml --workers 1 -q",
        0,
        "12 runs: 12 complete",
        "every run complete; the runs complete before the kill are kept, not redone; no `.partial` files",
        _killed_batch,
        check=_resumed,
    ),
    Case(
        "Batches",
        "a run past `--timeout` (a long run, between two steps)",
        "cosim batch b.yaml --timeout 5 --workers 2 -q",
        1,
        "incomplete: s_stop=1000000.0: stopped at the time limit of 5 s per run (timeout)",
        "the other run complete; this run's rows so far in `<name>.incomplete.csv` + `.json`; summary `incomplete`",
        lambda w: (w.scenario(output={"every": 1000}), w.batch(sweep={"time.stop": [1.0, 1e6]})),  # 10^8 steps
        check=_stopped_run,
    ),
    Case(
        "Batches",
        "a run stuck inside an FMU call past `timeout:`",
        "cosim batch b.yaml --workers 2 -q",
        1,
        "stopped at the time limit of 5 s per run (timeout); it did not stop within 5.5 s more (stuck in an FMU call?), so its worker process was killed",
        "the other run complete; this run `failed` in the summary, no run files",
        _hung_fmu,
        check=_killed_run,
    ),
    # --- Dask scheduler: checked and asked before the output directory is touched (cosim/batch/executors/dask.py)
    Case(
        "Dask scheduler",
        "a server that accepts and never answers",
        "cosim batch b.yaml --scheduler tcp://127.0.0.1:PORT --connect-timeout 1",
        2,
        "no answer within 1 s (--connect-timeout); expected a Dask scheduler listening there",
        "nothing: no file written, no output directory or lock file",
        _server("silent"),
        check=_no_output_dir,
    ),
    Case(
        "Dask scheduler",
        "an HTTP server",
        "cosim batch b.yaml --scheduler tcp://127.0.0.1:PORT",
        2,
        "the server there does not speak the Dask protocol",
        "nothing: no file written, no output directory or lock file",
        _server("http"),
        check=_no_output_dir,
    ),
    Case(
        "Dask scheduler",
        "a server that sends random bytes",
        "cosim batch b.yaml --scheduler tcp://127.0.0.1:PORT",
        2,
        "the server there does not speak the Dask protocol",
        "nothing: no file written, no output directory or lock file",
        _server("random"),
        check=_no_output_dir,
    ),
    Case(
        "Dask scheduler",
        "a garbage address",
        "cosim batch b.yaml --scheduler garbage",
        2,
        "--scheduler garbage: expected an address such as tcp://host:8786 (missing port number in address 'garbage')",
        "nothing: no file written, no output directory or lock file",
        lambda w: (w.scenario(), w.batch()),
        check=_no_output_dir,
    ),
    Case(
        "Dask scheduler",
        "an empty address",
        "cosim batch b.yaml --scheduler ''",
        2,
        "--scheduler: expected an address such as tcp://host:8786 but found ''",
        "nothing: no file written, no output directory or lock file",
        lambda w: (w.scenario(), w.batch()),
        check=_no_output_dir,
    ),
    Case(
        "Dask scheduler",
        "port 99999",
        "cosim batch b.yaml --scheduler tcp://127.0.0.1:99999",
        2,
        "--scheduler tcp://127.0.0.1:99999: the port 99999 is outside 1..65535",
        "nothing: no file written, no output directory or lock file",
        lambda w: (w.scenario(), w.batch()),
        check=_no_output_dir,
    ),
    Case(
        "Dask scheduler",
        "`--connect-timeout` without `--scheduler`",
        "cosim batch b.yaml --connect-timeout 5",
        2,
        "--connect-timeout: only used with --scheduler",
        "nothing: no file written, no output directory or lock file",
        lambda w: (w.scenario(), w.batch()),
        check=_no_output_dir,
    ),
    # --- Command line
    Case(
        "Command line",
        "`cosim run` on a batch file",
        "cosim run b.yaml",
        2,
        "b.yaml: (top level): this is a batch file (it has base:), not a scenario: run it with 'cosim batch'",
        NOTHING,
        lambda w: (w.scenario(), w.batch()),
    ),
    Case(
        "Command line",
        "`cosim batch` on a scenario file",
        "cosim batch s.yaml",
        2,
        "s.yaml: (top level): this is a scenario file (it has time: and plant:), not a batch: run it with 'cosim run'",
        NOTHING,
        lambda w: w.scenario(),
    ),
    Case(
        "Command line",
        "`cosim validate` on several bad files",
        "cosim validate a.yaml good.yaml b.yaml",
        2,
        "b.yaml: time.step: expected a number but found 'x'",
        "nothing; `good.yaml: valid` on stdout, the problems of `a.yaml` and `b.yaml` on stderr",
        lambda w: (
            w.scenario("a.yaml", controller={"type": "x"}),
            w.scenario("good.yaml"),
            w.scenario("b.yaml", time={"stop": 1, "step": "x"}),
        ),
        check=_every_file_reported,
    ),
    Case(
        "Command line",
        "a closed standard output (`| true`) with two scenarios",
        "cosim run a.yaml b.yaml",
        0,
        "",
        "both runs complete in `out/a.csv`, `out/b.csv`",
        lambda w: [w.scenario(f"{n}.yaml", name=n, output={"csv": f"out/{n}.csv"}) for n in "ab"],
        check=_both_runs_complete,
        stdout="closed",
    ),
    Case(
        "Command line",
        "a closed standard output and a run that fails: the exit code still says so",
        "cosim run a.yaml b.yaml",
        1,
        "b: INCOMPLETE after 49 steps: the run's process died (signal SIGSEGV)",
        "`out/a.csv` complete, `out/b.incomplete.csv` with the rows before the crash",
        lambda w: (
            w.scenario("a.yaml", name="a", output={"csv": "out/a.csv"}),
            w.scenario(
                "b.yaml",
                name="b",
                plant={"fmu": str(w.fixture("crash_fmu")), "parameters": {"theta0": 0.5, "crash_at": 0.5, "crash_mode": 2.0}},
                output={"csv": "out/b.csv"},
            ),
        ),
        check=_second_run_failed_after_first,
        stdout="closed",
    ),
    Case(
        "Command line",
        "standard output to a full device (`/dev/full`)",
        "cosim run a.yaml b.yaml",
        0,
        "warning: standard output could not be written (No space left on device); the results are in their files",
        "both runs complete in `out/a.csv`, `out/b.csv`",
        lambda w: [w.scenario(f"{n}.yaml", name=n, output={"csv": f"out/{n}.csv"}) for n in "ab"],
        check=_both_runs_complete,
        stdout="/dev/full",
    ),
    Case("Command line", "`--version`", "cosim --version", 0, "cosim 0.1.0", NOTHING, lambda w: None),
    Case("Command line", "`-v` after the command", "cosim validate s.yaml -v", 0, "s.yaml: valid", NOTHING, lambda w: w.scenario()),
    Case(
        "Command line",
        "a Dask option without dask installed",
        "cosim batch b.yaml --dask-local 1",
        2,
        "--dask-local: the Dask executor needs dask.distributed: pip install 'auv-cosim[dask]'",
        NOTHING,
        _no_dask,
    ),
    Case(
        "Command line",
        "a non-positive `--timeout`",
        "cosim batch b.yaml --timeout -1",
        2,
        "argument --timeout: expected a number of seconds in [0.001, 1e+09] but found '-1'",
        NOTHING,
        lambda w: (w.scenario(), w.batch()),
    ),
    Case(
        "Command line",
        "a time limit that would fire before anything can be measured (`--timeout 1e-300`)",
        "cosim batch b.yaml --timeout 1e-300",
        2,
        "argument --timeout: expected a number of seconds in [0.001, 1e+09] but found '1e-300'",
        NOTHING,
        lambda w: (w.scenario(), w.batch()),
    ),
    Case(
        "Command line",
        "the same for `cosim run`",
        "cosim run s.yaml --timeout 1e-300",
        2,
        "argument --timeout: expected a number of seconds in [0.001, 1e+09] but found '1e-300'",
        NOTHING,
        lambda w: w.scenario(),
    ),
    Case(
        "Command line",
        "an empty output path (`cosim run -o ''`)",
        "cosim run s.yaml -o ''",
        2,
        "argument -o/--output: expected a file or directory path but found ''",
        NOTHING,
        lambda w: w.scenario(),
    ),
    Case(
        "Command line",
        "a time limit beyond the system's timer (`--timeout 1e300`)",
        "cosim batch b.yaml --timeout 1e300",
        2,
        "argument --timeout: expected a number of seconds in [0.001, 1e+09] but found '1e300'",
        NOTHING,
        lambda w: (w.scenario(), w.batch()),
    ),
    Case(
        "Command line",
        "`COSIM_FMU_CACHE` names a file",
        "cosim validate s.yaml",
        2,
        "COSIM_FMU_CACHE: the FMU cache cache-file cannot be used: cannot create the directory cache-file: cache-file is a file, not a directory",
        NOTHING,
        _environment(COSIM_FMU_CACHE="cache-file"),
    ),
    Case(
        "Command line",
        "`COSIM_FMU_CACHE` where no file can be created (`/proc/cosim`)",
        "cosim run s.yaml",
        2,
        "COSIM_FMU_CACHE: the FMU cache /proc/cosim cannot be used: cannot write into /proc",
        NOTHING,
        _environment(COSIM_FMU_CACHE="/proc/cosim"),
    ),
    Case(
        "Command line",
        "`HOME=/proc`, no `COSIM_FMU_CACHE`",
        "cosim validate s.yaml",
        2,
        "HOME: the FMU cache /proc/.cache/auv-cosim/fmus (below HOME: COSIM_FMU_CACHE is not set) cannot be used: cannot write into /proc",
        NOTHING,
        _environment(COSIM_FMU_CACHE=None, HOME="/proc"),
    ),
    Case(
        "Command line",
        "a batch whose cases set `name`",
        "cosim batch b.yaml --workers 1 -q",
        0,
        "2 runs: 2 complete",
        "`summary.csv` with one `name` column (the run names), and the run files",
        lambda w: (w.scenario(), w.batch(cases={"calm": {"name": "paper"}, "rough": {"name": "paper", "disturbance.xi0": [2, 0]}})),
        check=_one_name_column,
    ),
    Case(
        "Command line",
        "`cosim metrics` on a batch's `summary.csv`",
        "cosim metrics out/summary.csv",
        2,
        "out/summary.csv: a batch summary (one row per run of cosim batch), not a result file; 'cosim report out' reads it",
        NOTHING,
        _summary_file,
    ),
    # --- Seas and designs: how big a sea can be, and designs that cannot be made
    Case(
        "Seas and designs",
        "a sea of more components than any wave FMU holds (`components: 513`)",
        "cosim validate s.yaml",
        2,
        "s.yaml: disturbance.spectrum.components: expected an integer from 1 to 512 (the exosystem holds at most max_states = 1024 states, 2 per component), found 513",
        NOTHING,
        lambda w: w.scenario(
            disturbance={
                "spectrum": {"type": "jonswap", "Hs": 2.0, "Tp": 9.0, "components": 513, "omega": [0.3, 2.5], "gains": [1, 1, 1, 1]}
            },
            controller={"type": "lqr"},
        ),
    ),
    Case(
        "Seas and designs",
        "an explicit `G` of 40 states coupled outside its 2x2 diagonal blocks",
        "cosim validate s.yaml",
        2,
        "s.yaml: disturbance.G: 40 states need the block-diagonal wave FMU WaveBlocks; expected G block diagonal in 2x2 blocks",
        NOTHING,
        lambda w: w.scenario(disturbance=_coupled_exosystem(40), controller={"type": "lqr"}),
    ),
    Case(
        "Seas and designs",
        "a growing exosystem sampled with a long step (`G = [[0.1, 1], [-1, 0.1]]`, `time.step: 10000`)",
        "cosim validate s.yaml",
        2,
        "s.yaml: controller: expm(G h) is not finite at the communication step h = 10000: the largest real part of eig(G) is 0.1",
        NOTHING,
        lambda w: w.scenario(
            time={"start": 0.0, "stop": 20000.0, "step": 10000.0},
            disturbance={**SCENARIO["disturbance"], "G": [[0.1, 1], [-1, 0.1]]},
        ),
    ),
    Case(
        "Seas and designs",
        "`cosim export-controller` of an ODRC designed on a sea of 20 components (40 observer states)",
        "cosim export-controller s.yaml -o c.fmu",
        2,
        "s.yaml: disturbance: the design has 40 exosystem states, and the DepthController FMU holds at most 32; design on the "
        "strongest 16 components (disturbance.spectrum.design_components",
        NOTHING,
        lambda w: w.scenario(
            disturbance={
                "spectrum": {"type": "jonswap", "Hs": 2.0, "Tp": 9.0, "components": 20, "omega": [0.3, 2.5], "gains": [1, 1, 1, 1]}
            },
            controller={"type": "odrc", "alpha": 0.5, "observer": {"kalman": {"process_noise": 1e-6, "measurement_noise": 1e-10}}},
        ),
    ),
]

if __name__ == "__main__":
    (ROOT / "docs" / "reliability.md").write_text(render(CASES))
    print(f"wrote {ROOT / 'docs' / 'reliability.md'} ({len(CASES)} cases)")
