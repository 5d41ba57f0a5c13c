"""One spelling of every number in a result CSV, whoever writes it (docs/results.md).

The result writer formats with polars, or, in a process where polars cannot run (one forked
after polars was loaded, the parent that appends a crashed child's last rows) and for a result
short enough that polars would take longer to import, with Python
(:func:`cosim.sim.result_files.format_rows`). Both must give the same bytes for every float64,
and every text must read back to the same bits; then the same run gives the same CSV bytes from
the native and the Python engine, in a fresh ``cosim`` process and in one that loaded polars,
recovered from a crash, and from a batch on the local pool and on Dask.
"""

from __future__ import annotations

import io
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from cosim.cli import EXIT_RUN_FAILED, main
from cosim.sim import result_files
from cosim.sim.result_files import ResultWriter, csv_text, format_rows, read_csv


def _doubles() -> np.ndarray:
    """Random bit patterns and the cases where spellings part: every power of ten and its
    neighbours, the switches to and from exponent form, subnormals, integers, signed zeros, NaN
    (payloads and sign), infinities, the largest and smallest doubles."""
    rng = np.random.default_rng(20261221)
    random_bits = rng.integers(0, 2**64, size=600_000, dtype=np.uint64).view(np.float64)
    subnormal = (rng.integers(1, 2**52, size=20_000, dtype=np.uint64) | (rng.integers(0, 2, size=20_000, dtype=np.uint64) << 63)).view(
        np.float64
    )
    powers = np.array([float(f"{m}e{e}") for e in range(-324, 309) for m in ("1", "1.5", "2", "5", "9.999999999999999")])
    powers = powers[np.isfinite(powers)]
    around = np.concatenate([powers, np.nextafter(powers, 0.0), np.nextafter(powers, np.inf)])
    switches = np.array([1e-5, 1e-4, 1e15, 1e16, 1e17, 1e21, 1e22, 2.0**53, 2.0**63, 2.0**64])
    switches = np.concatenate([s + np.arange(-40, 41) * np.spacing(s) for s in switches])
    integers = np.concatenate([np.arange(-2000, 2001, dtype=np.float64), 2.0**53 + np.arange(-8, 9), rng.integers(-(2**62), 2**62, 5000)])
    nans = np.array([0x7FF8000000000000, 0xFFF8000000000000, 0x7FF0000000000001, 0xFFFFFFFFFFFFFFFF], dtype=np.uint64).view(np.float64)
    special = np.array([0.0, -0.0, np.inf, -np.inf, 5e-324, -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, 0.1, 1 / 3])
    realistic = rng.normal(size=50_000) * 10.0 ** rng.integers(-12, 20, size=50_000)
    values = np.concatenate([random_bits, subnormal, around, switches, integers, nans, special, realistic])
    return np.concatenate([values, -values])


def _polars_text(values: np.ndarray) -> bytes:
    import polars as pl

    handle = io.BytesIO()
    pl.DataFrame({"v": values}).write_csv(handle, include_header=False)
    return handle.getvalue()


def test_python_and_polars_write_every_double_alike():
    values = _doubles()
    python, polars = format_rows(values).split(b"\n"), _polars_text(values).split(b"\n")
    differ = [(v, p, q) for v, p, q in zip(values.tolist(), python, polars) if p != q]
    assert not differ, f"{len(differ)} of {len(values)} differ, e.g. (value, Python, polars): {differ[:5]}"
    assert len(python) == len(polars) == len(values) + 1
    # The examples of docs/results.md.
    assert [format_rows(np.array([v])) for v in (1e-7, 1e-5, 1.5e-5, 1e16, 1e21, 5e-324, -0.0, 3.0, np.nan, -np.inf)] == [
        b"1e-7\n",
        b"0.00001\n",
        b"0.000015\n",
        b"1e+16\n",
        b"1e+21\n",
        b"5e-324\n",
        b"-0.0\n",
        b"3.0\n",
        b"NaN\n",
        b"-inf\n",
    ]


def test_a_block_is_the_same_text_from_the_writer_and_from_python():
    assert not result_files._polars_forked  # this process writes with polars
    values = _doubles()[:400_000].reshape(-1, 8)
    columns = ["time", "w", "plant.A[1,1]", 'say "x"', "xi[1]", "xi_hat[1]", "F_w", "z"]
    text = csv_text(columns, values).encode()
    header = b'time,w,"plant.A[1,1]","say ""x""",xi[1],xi_hat[1],F_w,z\n'
    assert text == header + format_rows(values)


def test_every_value_reads_back_to_the_same_bits(tmp_path):
    # Written by the result writer (polars here); Python's text is the same bytes (above).
    values = _doubles()
    path = tmp_path / "values.csv"
    with ResultWriter(path, ["time", "v"]) as writer:
        writer.write(np.column_stack([np.arange(len(values), dtype=np.float64), values]))
        writer.finish({"status": "complete"})
    read = read_csv(path)["v"].to_numpy()
    assert read.dtype == np.float64 and len(read) == len(values)
    finite = np.isfinite(values)
    assert np.array_equal(read[finite].view(np.uint64), values[finite].view(np.uint64))  # -0.0 and subnormals too
    assert np.array_equal(np.isnan(read), np.isnan(values)) and np.array_equal(read[np.isinf(values)], values[np.isinf(values)])


# ------------------------------------------------------------------------ one run, every writer


def _scenario(folder: Path, crash_fmu: Path, *, engine: str = "native", crash_at: float = -1.0) -> Path:
    """The paper's case 1 on AuvLinear (with a fault it never reaches unless ``crash_at``), at
    h = 1e-6: the time column alone holds 1e-6 (repr: 1e-06) and 0.000011 (repr: 1.1e-05), the
    states near their start small values (e-7)."""
    document = {
        "name": "run",
        "time": {"start": 0.0, "stop": 3e-4, "step": 1e-6},
        "plant": {"fmu": str(crash_fmu), "parameters": {"theta0": 0.5, "crash_at": crash_at, "crash_mode": 1.0}},
        "disturbance": {"G": [[0, 1], [-1, 0]], "H": [[1.1, 0], [0.8, 0], [1.3, 0], [1.5, 0]], "xi0": [1, 0]},
        "controller": {"type": "odrc", "alpha": 0.5, "observer": {"poles": [-2, -3]}},
        "master": {"engine": engine},
        "output": {"csv": "out/run.csv"},
    }
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "run.yaml"
    path.write_text(yaml.safe_dump(document))
    return path


def _fresh_cosim(*arguments: str) -> None:
    """``cosim`` in a process of its own, which has not loaded polars when it forks its run."""
    done = subprocess.run([sys.executable, "-m", "cosim.cli", *arguments], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


@pytest.fixture(scope="module")
def reference(crash_fmu, tmp_path_factory) -> bytes:
    """The run's CSV as a fresh ``cosim run`` writes it (native engine; a result this short is
    formatted by Python in its child), and polars' text of the same rows."""
    import polars  # noqa: F401 - csv_text below formats with polars

    folder = tmp_path_factory.mktemp("reference")
    _fresh_cosim("run", str(_scenario(folder, crash_fmu)))
    data = (folder / "out" / "run.csv").read_bytes()
    # Numbers Python's repr spells otherwise: in the time column, and small states.
    assert b"\n1e-6," in data and b"\n0.000011," in data and b"e-7," in data and b"e-0" not in data
    rows = read_csv(folder / "out" / "run.csv")
    assert data == csv_text(list(rows.columns), rows.to_numpy()).encode()
    return data


def test_the_python_engine_writes_the_same_bytes(reference, crash_fmu, tmp_path):
    _fresh_cosim("run", str(_scenario(tmp_path, crash_fmu, engine="python")))
    assert (tmp_path / "out" / "run.csv").read_bytes() == reference


@pytest.mark.parametrize("engine", ["native", "python"])
def test_a_run_forked_after_polars_was_loaded_writes_the_same_bytes(reference, crash_fmu, tmp_path, capsys, engine):
    import polars  # noqa: F401 - the run's child is forked from a process that loaded polars

    assert main(["run", str(_scenario(tmp_path, crash_fmu, engine=engine))]) == 0
    assert (tmp_path / "out" / "run.csv").read_bytes() == reference


@pytest.mark.parametrize("engine", ["native", "python"])
def test_the_rows_kept_after_a_crash_are_the_same_bytes(reference, crash_fmu, tmp_path, capfd, engine):
    assert main(["run", str(_scenario(tmp_path, crash_fmu, engine=engine, crash_at=2e-4))]) == EXIT_RUN_FAILED
    assert "the run's process died (signal SIGABRT)" in capfd.readouterr().err
    kept = (tmp_path / "out" / "run.incomplete.csv").read_bytes()
    lines = kept.count(b"\n")
    assert lines > 150 and kept == b"".join(reference.splitlines(keepends=True)[:lines])


@pytest.mark.parametrize("executor", [["--workers", "1"], ["--dask-local", "1"]], ids=["local-pool", "dask"])
def test_a_batch_writes_the_same_bytes(reference, crash_fmu, tmp_path, capsys, executor):
    if executor[0] == "--dask-local":
        pytest.importorskip("distributed")
    _scenario(tmp_path, crash_fmu)
    batch = tmp_path / "batch.yaml"
    batch.write_text(yaml.safe_dump({"base": "run.yaml", "sweep": {"controller.alpha": [0.5]}, "output": {"dir": "batch"}}))
    assert main(["batch", str(batch), "--quiet", *executor]) == 0
    (written,) = [p for p in (tmp_path / "batch").glob("*.csv") if p.name != "summary.csv"]
    assert written.read_bytes() == reference
