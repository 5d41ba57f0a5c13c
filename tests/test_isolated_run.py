"""cosim run: each run in a process of its own, so an FMU that crashes or hangs ends only its run.

The FMU that misbehaves is AuvLinear built with a fault at t >= crash_at (tests/conftest.py:
crash_fmu): abort(), a NULL write, or sleeping forever inside fmi2DoStep. Every case must end
with the rows recorded before the fault kept as the incomplete result, a reason that names the
signal (or the time limit), the component and the FMI call, and no temporary folder left.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from fault_support import wait_until

from cosim.cli import main
from cosim.errors import EXIT_RUN_FAILED
from cosim.sim.result_files import read_csv

ROOT = Path(__file__).resolve().parents[1]


def _scenario(tmp_path: Path, crash_fmu: Path, *, crash_at: float, mode: float, stop: float = 2.0, engine: str = "auto") -> Path:
    document = {
        "name": "crash",
        "time": {"start": 0.0, "stop": stop, "step": 0.01},
        "plant": {"fmu": str(crash_fmu), "parameters": {"theta0": 0.5, "crash_at": crash_at, "crash_mode": mode}},
        "disturbance": {"G": [[0, 1], [-1, 0]], "H": [[1.1, 0], [0.8, 0], [1.3, 0], [1.5, 0]], "xi0": [1, 0]},
        "controller": {"type": "odrc", "alpha": 0.5, "observer": {"poles": [-2, -3]}},
        "master": {"engine": engine},
        "output": {"csv": "out/crash.csv"},
    }
    path = tmp_path / "crash.yaml"
    path.write_text(yaml.safe_dump(document))
    return path


@pytest.fixture
def scratch(tmp_path, monkeypatch) -> Path:
    folder = tmp_path / "tmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


def _reference_rows(tmp_path: Path, crash_fmu: Path, crash_at: float) -> pd.DataFrame:
    """The same scenario without the fault, cut where the faulty run's rows must end."""
    clean = tmp_path / "clean"
    clean.mkdir()
    path = _scenario(clean, crash_fmu, crash_at=-1.0, mode=1.0)
    assert main(["run", str(path)]) == 0
    rows = read_csv(clean / "out" / "crash.csv")
    return rows[rows["time"] < crash_at - 1e-9]


@pytest.mark.parametrize(("mode", "name"), [(1.0, "signal SIGABRT"), (2.0, "signal SIGSEGV")])
@pytest.mark.parametrize("engine", ["native", "python"])
def test_a_crashing_fmu_keeps_the_rows_before_it_and_names_where(tmp_path, crash_fmu, scratch, capsys, mode, name, engine):
    path = _scenario(tmp_path, crash_fmu, crash_at=0.5, mode=mode, engine=engine)
    assert main(["run", str(path)]) == EXIT_RUN_FAILED
    err = capsys.readouterr().err
    where = (
        "in plant (AuvCrash.fmu) during fmi2DoStep from t = 0.49 s"
        if engine == "native"
        else "during the step from t = 0.49 s (the Python loop does not record the component)"
    )
    assert f"crash: INCOMPLETE after 49 steps: the run's process died ({name}) {where}" in err, err
    kept = read_csv(tmp_path / "out" / "crash.incomplete.csv")
    meta = json.loads((tmp_path / "out" / "crash.incomplete.json").read_text())
    assert meta["status"] == "incomplete" and meta["reason"].startswith(f"the run's process died ({name})") and meta["rows"] == len(kept)
    assert meta["master"]["engine"] == engine
    # Every row recorded before the crash, bit for bit the rows of a run without the fault.
    reference = _reference_rows(tmp_path, crash_fmu, 0.5)
    assert len(kept) == len(reference) == 50 and list(kept.columns) == list(reference.columns)
    assert np.array_equal(kept.to_numpy().view(np.uint64), reference.to_numpy().view(np.uint64))
    assert not (tmp_path / "out" / "crash.csv").exists() and not list((tmp_path / "out").glob(".*"))
    assert [p for p in scratch.iterdir() if not p.name.startswith("pymp-")] == []


def test_a_crash_does_not_touch_an_earlier_complete_result(tmp_path, crash_fmu, capsys):
    path = _scenario(tmp_path, crash_fmu, crash_at=-1.0, mode=2.0)
    assert main(["run", str(path)]) == 0
    complete = (tmp_path / "out" / "crash.csv").read_bytes()
    path = _scenario(tmp_path, crash_fmu, crash_at=0.3, mode=2.0)
    assert main(["run", str(path)]) == EXIT_RUN_FAILED
    assert (tmp_path / "out" / "crash.csv").read_bytes() == complete and (tmp_path / "out" / "crash.incomplete.csv").is_file()


def test_a_hung_fmu_is_killed_at_the_time_limit_and_its_rows_kept(tmp_path, crash_fmu, scratch, capsys):
    # The limit leaves time to reach the hang at t = 0.5 s however busy the machine.
    path = _scenario(tmp_path, crash_fmu, crash_at=0.5, mode=3.0)
    assert main(["run", str(path), "--timeout", "5"]) == EXIT_RUN_FAILED
    err = capsys.readouterr().err
    assert (
        "stopped at the time limit of 5 s per run (timeout); it did not stop within 5.5 s more (stuck in an FMU call?), "
        "so its process was killed and its rows so far were kept (in plant (AuvCrash.fmu) during fmi2DoStep from t = 0.49 s)"
    ) in err, err
    assert len(read_csv(tmp_path / "out" / "crash.incomplete.csv")) == 50
    assert [p for p in scratch.iterdir() if not p.name.startswith("pymp-")] == []


def test_a_long_run_stops_at_the_time_limit_between_steps(tmp_path, crash_fmu, capsys):
    path = _scenario(tmp_path, crash_fmu, crash_at=-1.0, mode=1.0, stop=1e6)  # 10^8 steps
    document = yaml.safe_load(path.read_text())
    document["output"]["every"] = 1000
    path.write_text(yaml.safe_dump(document))
    assert main(["run", str(path), "--timeout", "3"]) == EXIT_RUN_FAILED
    assert "stopped at the time limit of 3 s per run (timeout)" in capsys.readouterr().err
    kept = read_csv(tmp_path / "out" / "crash.incomplete.csv")
    assert len(kept) > 10 and kept["time"].iloc[-1] < 1e6


def _rows_on_disk(folder: Path) -> bool:
    """Whether a run writing into ``folder`` has put a data row into its partial CSV yet."""
    return any(len(p.read_bytes().splitlines()) > 1 for p in folder.glob(".crash.csv.*.partial"))


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
@pytest.mark.parametrize("hang", [False, True])
def test_a_stop_signal_to_the_process_group_keeps_the_rows_and_leaves_nothing_behind(tmp_path, crash_fmu, hang, signum):
    # What a terminal's Ctrl-C (SIGINT), a closed terminal (SIGHUP) or a kill of the job (SIGTERM)
    # does: the signal to the command's whole process group, once the run is under way.
    stop = 1e6 if not hang else 2.0
    path = _scenario(tmp_path, crash_fmu, crash_at=0.5 if hang else -1.0, mode=3.0, stop=stop)
    document = yaml.safe_load(path.read_text())
    document["output"]["every"] = 1000 if not hang else 1
    path.write_text(yaml.safe_dump(document))
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    command = [sys.executable, "-m", "cosim.cli", "run", str(path)]
    environment = {**os.environ, "TMPDIR": str(scratch)}
    process = subprocess.Popen(command, cwd=tmp_path, stderr=subprocess.PIPE, text=True, start_new_session=True, env=environment)
    under_way = (lambda: (tmp_path / "AuvCrash.hanging").exists()) if hang else (lambda: _rows_on_disk(tmp_path / "out"))
    wait_until(under_way, process=process)
    os.killpg(process.pid, signum)
    _, err = process.communicate(timeout=120)
    expected = 130 if signum == signal.SIGINT else 128 + signum
    assert process.returncode == expected and "Traceback" not in err, err
    how = "interrupted (Ctrl-C)" if signum == signal.SIGINT else f"stopped by {signal.Signals(signum).name}"
    assert ("did not stop within 5 s" if hang else f"{how} after") in err, err
    kept = read_csv(tmp_path / "out" / "crash.incomplete.csv")
    assert len(kept) > (10 if not hang else 49)
    assert list(scratch.iterdir()) == [] and not list((tmp_path / "out").glob(".*")), (
        list(scratch.iterdir()),
        list((tmp_path / "out").iterdir()),
    )


def test_the_run_dies_with_the_command(tmp_path, crash_fmu):
    # SIGKILL to the command alone (no handler can run): its run's process must not go on, and
    # must not write a complete result after the command is gone.
    path = _scenario(tmp_path, crash_fmu, crash_at=-1.0, mode=3.0, stop=1e6)
    document = yaml.safe_load(path.read_text())
    document["output"]["every"] = 1000
    path.write_text(yaml.safe_dump(document))
    process = subprocess.Popen([sys.executable, "-m", "cosim.cli", "run", str(path)], cwd=tmp_path, stderr=subprocess.DEVNULL)
    wait_until(lambda: _rows_on_disk(tmp_path / "out"), process=process)
    children = [int(p) for p in Path(f"/proc/{process.pid}/task/{process.pid}/children").read_text().split()]
    assert len(children) == 1
    process.kill()
    process.wait()
    wait_until(lambda: not Path(f"/proc/{children[0]}").exists() or "Z" in Path(f"/proc/{children[0]}/stat").read_text().split(")")[1][:3])
    assert not (tmp_path / "out" / "crash.csv").exists()


def test_a_run_forked_from_a_process_that_used_polars_does_not_hang(tmp_path, crash_fmu):
    # polars' thread pool does not survive a fork; the child then formats with Python instead.
    import polars as pl

    pl.DataFrame({"a": [1.0, 2.0]}).write_csv(tmp_path / "warm.csv")  # polars' pool is running here
    path = _scenario(tmp_path, crash_fmu, crash_at=-1.0, mode=1.0)
    code = subprocess.run(
        [
            sys.executable,
            "-c",
            f"import polars as pl; pl.DataFrame({{'a': [1.0]}}).write_csv({str(tmp_path / 'w2.csv')!r});"
            f"from cosim.cli import main; raise SystemExit(main(['run', {str(path)!r}]))",
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert code.returncode == 0, code.stderr
    forked = read_csv(tmp_path / "out" / "crash.csv")
    assert main(["run", str(path), "-o", str(tmp_path / "again.csv")]) == 0
    again = read_csv(tmp_path / "again.csv")
    assert np.array_equal(forked.to_numpy().view(np.uint64), again.to_numpy().view(np.uint64))


@pytest.mark.parametrize("crash_at", [0.0, 0.5])
def test_a_crash_in_a_run_forked_from_a_process_that_used_polars_keeps_the_header(tmp_path, crash_fmu, crash_at):
    # The Python formatter's header sat in the file's buffer until the first block was written:
    # a crash before then (the native loop writes every 20 000 rows) lost it.
    path = _scenario(tmp_path, crash_fmu, crash_at=crash_at, mode=2.0)
    script = (
        f"import polars as pl; pl.DataFrame({{'a': [1.0]}}).write_csv({str(tmp_path / 'warm.csv')!r});"
        f"from cosim.cli import main; raise SystemExit(main(['run', {str(path)!r}]))"
    )
    ran = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert ran.returncode == EXIT_RUN_FAILED and "signal SIGSEGV" in ran.stderr, ran.stderr
    kept = read_csv(tmp_path / "out" / "crash.incomplete.csv")
    assert kept.columns[0] == "time" and len(kept) == round(crash_at / 0.01), kept.head()
    if len(kept):
        assert kept["time"].iloc[-1] == pytest.approx(crash_at - 0.01, abs=1e-12)
