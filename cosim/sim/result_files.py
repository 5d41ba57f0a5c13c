"""Result files: one run's CSV time series and the metadata JSON beside it, written and read here.

The result format (``docs/results.md``): a CSV whose first column is ``time`` [s] followed by one
column per recorded signal under its plain contract name (``w, q, theta, z, delta_s, F_w, ...,
xi[1], ..., xi_hat[1], ...``), one row per communication point, full float precision. Row k holds
the outputs at t_k and the inputs applied over [t_k, t_k + h]. Beside ``run.csv`` lies
``run.json`` with the run's metadata (``name``, ``status``, ``reason``, ``units``, ``design``,
``scenario``, ``fin_limit``, ...). A CSV without its JSON still loads, with empty metadata.

A complete run replaces the result at the scenario's path. A run that stopped early writes its
rows to ``<stem>.incomplete.csv`` (and ``.incomplete.json``) beside it, so a failing run never
overwrites an earlier good result; its metadata says why it stopped. Every file is written
atomically (:func:`atomic_write`): it is absent, the old one, or complete, never half-written.

Everything downstream (metrics, plots, reports) reads results only through :func:`load_result`,
so every check on a file happens here, once, and every message names the file, the column and
the row.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import sys
from collections.abc import Iterable, Mapping
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO

import numpy as np

from cosim.contract import UNITS
from cosim.errors import OutputError, ResultError
from cosim.files import atomic_write, partial_path

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "Result",
    "ResultWriter",
    "csv_text",
    "format_rows",
    "header_line",
    "load_result",
    "load_results",
    "metadata_path",
    "metadata_text",
    "partial_files",
    "read_csv",
    "result_paths",
    "write_result",
]


def read_csv(path: str | PathLike[str], **options: Any) -> pd.DataFrame:
    """``pandas.read_csv`` with every float read back to the bit.

    The writer writes every float exactly, so the reader must not lose the last ulp: before
    pandas 3.1 only the ``"round_trip"`` converter guarantees that (the default one is off by an
    ulp now and then); from 3.1 every converter does and the option is deprecated.
    """
    import pandas as pd

    if tuple(int(p) for p in pd.__version__.split(".")[:2]) < (3, 1):
        options.setdefault("float_precision", "round_trip")
    return pd.read_csv(path, **options)


class Result:
    """One run's time series and metadata, as loaded from its CSV and JSON.

    Parameters
    ----------
    data
        The CSV as a float64 DataFrame; column ``time`` first, strictly increasing, all finite.
    metadata
        The parsed metadata JSON, or ``{}`` when the run has none.
    path
        The CSV file the data came from.

    :meth:`from_arrays` makes one from a run still in memory without pandas: the metrics read
    columns through :meth:`column`, and :attr:`data` builds the DataFrame on first use.
    """

    def __init__(self, data: pd.DataFrame | None = None, metadata: dict[str, Any] | None = None, path: Path | None = None) -> None:
        self._frame = data
        self._columns: list[str] = [] if data is None else [str(c) for c in data.columns]
        self._values: np.ndarray | None = None
        self.metadata: dict[str, Any] = {} if metadata is None else metadata
        self.path: Path = Path("<memory>") if path is None else Path(path)

    @classmethod
    def from_arrays(
        cls, columns: list[str], values: np.ndarray, metadata: dict[str, Any] | None = None, path: Path | None = None
    ) -> Result:
        """A result from rows in memory: ``values`` is rows x ``len(columns)`` float64, ``time`` first."""
        result = cls(None, metadata, path)
        result._columns, result._values = list(columns), np.asarray(values, dtype=np.float64)
        return result

    @property
    def data(self) -> pd.DataFrame:
        """The rows as a float64 DataFrame (``time`` first)."""
        if self._frame is None:
            import pandas as pd

            self._frame = pd.DataFrame(self._values, columns=self._columns)
        return self._frame

    @property
    def name(self) -> str:
        """The run name from the metadata, else the CSV file's stem."""
        name = self.metadata.get("name")
        return str(name) if name else self.path.stem

    @property
    def time(self) -> np.ndarray:
        """The ``time`` column [s]."""
        return self.column("time")

    @property
    def signals(self) -> list[str]:
        """The recorded signal names (every column but ``time``), in file order."""
        return [c for c in self._columns if c != "time"]

    def has(self, signal: str) -> bool:
        """Whether ``signal`` was recorded."""
        return signal in self._columns

    def unit(self, signal: str) -> str:
        """The unit of ``signal``: metadata ``units`` first, then the contract's, else ``""``."""
        units = self.metadata.get("units")
        if isinstance(units, Mapping) and units.get(signal) is not None:
            return str(units[signal])
        return UNITS.get(signal, "")

    def column(self, signal: str) -> np.ndarray:
        """The samples of ``signal`` (contiguous); a :class:`ResultError` naming the file if it was not recorded."""
        if signal not in self._columns:
            raise ResultError(f"{self.path}: no column '{signal}' (found: {', '.join(self._columns)})")
        if self._frame is not None:
            return self._frame[signal].to_numpy()
        assert self._values is not None
        return np.ascontiguousarray(self._values[:, self._columns.index(signal)])


# ------------------------------------------------------------------------------------ writing


def result_paths(csv_path: Path, *, complete: bool) -> tuple[Path, Path]:
    """Where a run's CSV and JSON go, depending on whether it completed."""
    stem = csv_path.name[: -len(".csv")] if csv_path.name.endswith(".csv") else csv_path.name
    if not complete:
        stem += INCOMPLETE_MARK
    return csv_path.with_name(stem + ".csv"), csv_path.with_name(stem + ".json")


#: What marks the files of a run that did not complete: ``<stem>.incomplete.csv`` and ``.json``.
INCOMPLETE_MARK = ".incomplete"


def reserved_name_problem(csv_path: Path) -> str | None:
    """Why ``csv_path`` cannot be a run's ``output.csv``: a name that already means the incomplete
    result of another one (``x.incomplete.csv`` is what a failed run of ``x.csv`` writes), or None."""
    stem = csv_path.name[: -len(".csv")] if csv_path.name.endswith(".csv") else csv_path.name
    if stem.endswith(INCOMPLETE_MARK):
        return f"{csv_path.name} is the name of the incomplete result of {stem[: -len(INCOMPLETE_MARK)]}.csv; choose a name not ending in {INCOMPLETE_MARK}"
    return None


def _csv_names(columns: list[str]) -> list[str]:
    if len(set(columns)) != len(columns) or not columns or columns[0] != "time":
        raise ValueError(f"result columns: expected 'time' first and no name twice, found {columns}")
    return columns


# ------------------------------------------------------------------------------------ numbers
#
# The one spelling of a number in a result file (docs/results.md): the shortest text that reads
# back to the same float64, positional from 1e-5 up to 1e16 with ".0" on a whole number
# (0.00001, 3.0, 1000000000000000.0), exponent form outside with the exponent as short as it
# goes (1e-7, 1.5e-300, 1e+16, 5e-324), -0.0, NaN, inf and -inf. polars' CSV writer writes
# exactly this, in compiled code and fast; format_rows writes the same bytes in Python, for a
# process where polars cannot run (tests/test_csv_format.py compares the two over millions of
# doubles). Never polars' float_precision=: it turns to fixed point.

# polars' thread pool does not survive a fork: a process forked from one that had polars loaded
# hangs in its first write. Such a child (cosim run's, when the parent is a Python program that
# wrote results itself) formats with format_rows instead: the same bytes.
_polars_forked = False


def _note_fork() -> None:
    global _polars_forked
    _polars_forked = _polars_forked or "polars" in sys.modules


os.register_at_fork(after_in_child=_note_fork)


def _positional(text: str) -> str:
    # "1.5e-05" -> "0.000015"
    sign, digits = ("-", text[1:-4]) if text.startswith("-") else ("", text[:-4])
    return f"{sign}0.0000{digits.replace('.', '')}"


def _python_line(row: list[float]) -> str:
    line = ",".join(map(repr, row))
    if "e-05" in line:
        line = ",".join(_positional(field) if field.endswith("e-05") else field for field in line.split(","))
    return line + "\n"


def format_rows(rows: np.ndarray) -> bytes:
    """CSV lines of ``rows`` (float64, one line per row; a 1-D array is one column) in the result
    files' spelling, formatted by Python: the bytes polars writes, in a process that must not
    start polars (one that forks later, or was forked after polars was loaded).

    ``repr`` gives the shortest digits; its spelling differs from the result's in three ways,
    mended here: exponent form below 1e-4 where the result's starts below 1e-5 (``1.5e-05``,
    mended per line), an exponent padded to two digits (``1e-07``) and ``nan`` (over the whole
    text).
    """
    values = np.asarray(rows, dtype=np.float64)
    text = "".join(map(_python_line, (values[:, None] if values.ndim == 1 else values).tolist()))
    return text.replace("e-0", "e-").replace("nan", "NaN").encode()


def header_line(columns: list[str]) -> bytes:
    """The CSV's header line. Quoted where a CSV reader needs it, as polars quotes: a separator, a quote or a line break."""

    def field(name: str) -> str:
        return f'"{name.replace(chr(34), chr(34) * 2)}"' if not name or any(c in name for c in ',"\r\n') else name

    return (",".join(map(field, columns)) + "\n").encode()


#: A result of at most this many values is formatted by :func:`format_rows` unless polars is
#: loaded already: importing polars takes 0.1 to 0.2 s, more than Python takes to format them
#: (about 1 us a value), and a short run (the paper case: 3001 rows of 14) need not pay it.
SMALL_RESULT = 100_000


def _write_rows(handle: BinaryIO, columns: list[str], rows: np.ndarray, *, header: bool = False, written: int = 0) -> None:
    """Write ``rows`` (and the header line first) to ``handle``; ``written`` is the number of
    values already in the file."""
    if header:
        handle.write(header_line(columns))
    if not len(rows):
        return
    if _polars_forked or ("polars" not in sys.modules and written + rows.size <= SMALL_RESULT):
        handle.write(format_rows(rows))
        return
    # Imported here, not at module level: a process that forks must not have started polars'
    # thread pool first (see _polars_forked).
    import polars as pl

    frame = pl.DataFrame([pl.Series(name, column) for name, column in zip(columns, np.ascontiguousarray(rows.T))])
    frame.write_csv(handle, include_header=False)


def csv_text(columns: list[str], data: np.ndarray) -> str:
    """The CSV of ``data`` under ``columns`` (``time`` first), as the result writer writes it."""
    handle = io.BytesIO()
    _write_rows(handle, _csv_names(list(columns)), np.asarray(data, dtype=np.float64).reshape(-1, len(columns)), header=True)
    return handle.getvalue().decode("utf-8")


def partial_files(csv_path: Path, pid: int) -> list[Path]:
    """Every hidden file process ``pid`` may have half-written for a run (its rows, either JSON)."""
    jsons = [result_paths(csv_path, complete=c)[1] for c in (True, False)]
    return [partial_path(csv_path, pid), *(partial_path(j, pid) for j in jsons)]


class ResultWriter:
    """A result written as its rows arrive: a :class:`~cosim.sim.recording.RowSink` to a hidden file.

    Rows go, block by block, to ``.<name>.<pid>.partial`` beside the result, so memory stays
    one block however long the run. The file is opened for each block and closed again, so the
    process holds no descriptor of it while FMU code runs: an FMU that writes into (or closes)
    the descriptors it inherits cannot touch the result. The writer also knows how many bytes it
    wrote, and a file of another size (something else wrote into it) is never called complete.

    :meth:`finish` flushes the file to disk and renames it to the complete or incomplete result
    path (:func:`result_paths`), then writes the JSON. A block that cannot be written (a full
    disk, a vanished directory) raises :class:`~cosim.errors.OutputError` and leaves the file as
    it was before that block, so that :meth:`finish` can still keep the rows written before as
    the incomplete result. Leaving the ``with`` block without :meth:`finish` (an exception)
    removes the partial file, so an earlier result is never touched by a run that did not finish
    writing.

    Parameters
    ----------
    csv_path
        The scenario's ``output.csv``.
    columns
        ``time`` first, then the recorded signals.
    """

    def __init__(self, csv_path: Path, columns: list[str]) -> None:
        self.csv_path = Path(csv_path)
        self.columns = _csv_names(list(columns))
        self.rows = 0
        self._partial = partial_path(self.csv_path, os.getpid())
        self._size = 0  # the bytes this writer has put into the partial file
        self._state = "open"  # then "finished" or "aborted"
        self.failure: str | None = None  # why a block could not be written (the run is incomplete)
        try:
            self.csv_path.parent.mkdir(parents=True, exist_ok=True)
            # The header at once: a process that dies before its first block still leaves it.
            self._append(np.empty((0, len(self.columns))), header=True, truncate=True)
        except OSError as error:
            self._partial.unlink(missing_ok=True)
            self._state = "aborted"
            raise OutputError(f"{self.csv_path}: creating the result failed: {_reason(error)}") from None

    def _append(self, rows: np.ndarray, *, header: bool = False, truncate: bool = False) -> None:
        """Write a block to the partial file, opened for it alone. A block that does not fit (a
        full disk) leaves the rows that did, whole: the file is cut after its last whole line."""
        with open(self._partial, "wb" if truncate else "r+b") as handle:
            found = handle.seek(0, os.SEEK_END)
            if found != self._size:
                raise _Tampered(f"the partial file holds {found} bytes where this run wrote {self._size}")
            try:
                _write_rows(handle, self.columns, rows, header=header, written=self.rows * len(self.columns))
                handle.flush()
            except OSError:
                self._keep_whole_lines(handle)
                raise
            self._size = handle.tell()
        self.rows += len(rows)

    def _keep_whole_lines(self, handle: BinaryIO) -> None:
        """After a block was cut short: keep the whole lines it wrote, drop the rest."""
        with contextlib.suppress(OSError):  # what was written may not even be readable back
            handle.seek(self._size)
            added = handle.read()
            whole = added.rfind(b"\n") + 1
            handle.truncate(self._size + whole)
            self.rows += added.count(b"\n", 0, whole)
            self._size += whole
            return
        with contextlib.suppress(OSError):
            handle.truncate(self._size)

    def write(self, rows: np.ndarray) -> None:
        """Append a block of rows (``len(columns)`` columns); the rows are on disk when it returns
        (handed to the operating system), so a crash of the process keeps them."""
        assert self._state == "open", f"ResultWriter: write after {self._state}"
        if rows.ndim != 2 or rows.shape[1] != len(self.columns):
            raise ValueError(f"ResultWriter: expected rows of {len(self.columns)} columns, found shape {rows.shape}")
        if not len(rows) or self.failure is not None:
            return
        try:
            self._append(rows)
        except _Tampered as error:
            self.failure = f"the result file was changed by something other than this run ({error})"
            raise OutputError(f"{self.csv_path}: {self.failure}") from None
        except OSError as error:
            self.failure = f"writing the result failed: {_reason(error)}"
            raise OutputError(f"{self.csv_path}: {self.failure}") from None

    def finish(self, metadata: Mapping[str, Any]) -> tuple[Path, Path]:
        """Put the CSV in place (complete or incomplete, from ``metadata["status"]``), then the JSON.

        A run whose file is not exactly what this writer wrote is written as incomplete, whatever
        ``metadata`` says, with the reason in its JSON.
        """
        assert self._state == "open", f"ResultWriter: finish after {self._state}"
        self._state = "finished"
        metadata = dict(metadata)
        try:
            size = os.stat(self._partial).st_size
        except OSError as error:
            self.failure = self.failure or f"the partial result file is gone: {_reason(error)}"
            size = -1
        if size != self._size and self.failure is None:
            self.failure = (
                f"the result file was changed by something other than this run (it holds {size} bytes where this run wrote {self._size})"
            )
        if self.failure is not None and metadata.get("status") == "complete":
            metadata.update(status="incomplete", reason=self.failure)
        metadata["rows"] = self.rows  # what the file holds, also when a block did not fit
        complete = metadata.get("status") == "complete"
        csv_file, json_file = result_paths(self.csv_path, complete=complete)
        try:
            with open(self._partial, "r+b") as handle:
                if not complete:
                    handle.truncate(self._size)  # drop what another writer added
                os.fsync(handle.fileno())
            os.replace(self._partial, csv_file)
            atomic_write(json_file, metadata_text(metadata))
        except OSError as error:
            raise OutputError(f"{self.csv_path}: writing the result failed: {_reason(error)}") from None
        if complete:  # an earlier failure of the same scenario is superseded
            for stale in result_paths(self.csv_path, complete=False):
                stale.unlink(missing_ok=True)
        return csv_file, json_file

    def abort(self) -> None:
        """Drop the partial file; the result paths are left as they were."""
        if self._state == "open":
            self._state = "aborted"
            self._partial.unlink(missing_ok=True)

    def __enter__(self) -> ResultWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.abort()


class _Tampered(Exception):
    """The partial result file is not what the writer wrote into it."""


def _reason(error: OSError) -> str:
    """An operating-system error in words: ``No space left on device``, with the file if known."""
    return error.strerror or str(error)


def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, complex):
        return [value.real, value.imag]
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def metadata_text(metadata: Mapping[str, Any]) -> str:
    """The metadata JSON: indented, NaN allowed, numpy values and paths as plain JSON."""
    return json.dumps(metadata, indent=2, default=_json_default, allow_nan=True) + "\n"


#: Rows per block when an in-memory result is written.
_WRITE_BLOCK = 8192


def write_result(csv_path: Path, columns: list[str], data: np.ndarray, metadata: Mapping[str, Any]) -> tuple[Path, Path]:
    """Write an in-memory result: CSV and JSON, each atomically, and return their paths.

    ``columns`` name the columns of ``data``, ``time`` first. The JSON is written last, so a
    CSV without its JSON is recognisably unfinished; a complete run removes an earlier
    incomplete result of the same scenario.
    """
    with ResultWriter(Path(csv_path), columns) as writer:
        for first in range(0, len(data), _WRITE_BLOCK):
            writer.write(data[first : first + _WRITE_BLOCK])
        return writer.finish(metadata)


# ------------------------------------------------------------------------------------ reading


def metadata_path(csv_path: str | PathLike[str]) -> Path:
    """The metadata JSON belonging to a result CSV: the same path with suffix ``.json``."""
    return Path(csv_path).with_suffix(".json")


def load_result(path: str | PathLike[str]) -> Result:
    """Load and validate one result CSV and its metadata JSON.

    Parameters
    ----------
    path
        The result CSV. A path to the ``.json`` is accepted and means the CSV beside it.

    Returns
    -------
    Result
        Data as float64 (parsed with round-trip precision), metadata ``{}`` if there is no JSON.

    Raises
    ------
    ResultError
        If the file is missing or unreadable; ``time`` is absent or not the first column; a
        column name repeats; a value is not a number or not finite; ``time`` is not strictly
        increasing; there are fewer than 2 rows; or the JSON is malformed or not an object.
        Rows are counted from 0 after the header line, as the k of t_k in the contract, so
        row k is on line k + 2 of the file.
    """
    path = Path(path)
    if path.suffix == ".json":
        path = path.with_suffix(".csv")
    if not path.is_file():
        raise ResultError(f"{path}: result file not found")

    header = _read_header(path)
    repeated = sorted({c for c in header if header.count(c) > 1})
    if repeated:
        raise ResultError(f"{path}: column name repeated in the header: {', '.join(repeated)}")
    if "time" not in header:
        raise ResultError(f"{path}: no 'time' column; expected 'time' first, found: {', '.join(header)}")
    if header[0] != "time":
        raise ResultError(
            f"{path}: column 'time' must be the first column, found at position {header.index('time') + 1} after '{header[0]}'"
        )

    import pandas as pd

    try:
        raw = read_csv(path)
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise ResultError(f"{path}: not a readable CSV file ({exc})") from exc
    if len(raw) < 2:
        raise ResultError(f"{path}: at least 2 rows are needed, found {len(raw)}")

    data = _as_float64(raw, path)
    _check_values(data, path)
    return Result(data=data, metadata=_load_metadata(metadata_path(path)), path=path)


def load_results(paths: Iterable[str | PathLike[str]]) -> list[Result]:
    """Load several result files, reporting the problems of all of them at once.

    Raises
    ------
    ResultError
        One line per bad file, if any file fails :func:`load_result`.
    """
    results: list[Result] = []
    problems: list[str] = []
    for p in paths:
        try:
            results.append(load_result(p))
        except ResultError as exc:
            problems.append(str(exc))
    if problems:
        raise ResultError("\n".join(problems))
    return results


def _read_header(path: Path) -> list[str]:
    # pandas silently renames a repeated column to 'w.1', so the header is read raw first.
    try:
        with path.open(newline="", encoding="utf-8") as f:
            header = next(csv.reader(f), None)
    except UnicodeDecodeError as exc:
        raise ResultError(f"{path}: not a text CSV file ({exc})") from exc
    if not header:
        raise ResultError(f"{path}: empty file, expected a header line starting with 'time'")
    return [c.strip() for c in header]


def _as_float64(raw: pd.DataFrame, path: Path) -> pd.DataFrame:
    import pandas as pd

    raw.columns = [str(c).strip() for c in raw.columns]
    for col in raw.columns:
        if not (pd.api.types.is_float_dtype(raw[col]) or pd.api.types.is_integer_dtype(raw[col])):
            values = pd.to_numeric(raw[col], errors="coerce")
            bad_rows = np.flatnonzero(values.isna() & raw[col].notna())
            # A boolean column converts without NaN; its first row is as good a witness as any.
            bad = int(bad_rows[0]) if bad_rows.size else 0
            raise ResultError(f"{path}: column '{col}' is not a number at row {bad} (found {raw[col].iloc[bad]!r})")
    return raw.astype(np.float64)


def _check_values(data: pd.DataFrame, path: Path) -> None:
    values = data.to_numpy()
    t = values[:, 0]
    bad_rows, bad_cols = np.nonzero(~np.isfinite(values))
    if bad_rows.size:
        # nonzero scans row-major, so the first hit is the earliest row (then leftmost column).
        row, col = int(bad_rows[0]), int(bad_cols[0])
        where = "" if col == 0 else f" (t = {t[row]:.10g})"
        raise ResultError(
            f"{path}: column '{data.columns[col]}' is not finite at row {row}{where}: {values[row, col]} (empty cell or nan/inf)"
        )
    steps = np.diff(t)
    if np.any(steps <= 0.0):
        row = int(np.flatnonzero(steps <= 0.0)[0]) + 1
        raise ResultError(f"{path}: column 'time' is not strictly increasing at row {row} (t = {t[row]:.10g} after {t[row - 1]:.10g})")


def _load_metadata(path: Path) -> dict[str, Any]:
    if not path.is_file():
        return {}
    try:
        text = path.read_text(encoding="utf-8")
        meta = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ResultError(f"{path}: malformed metadata JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}") from exc
    except (UnicodeDecodeError, ValueError) as exc:
        raise ResultError(f"{path}: malformed metadata JSON: {exc}") from exc
    if not isinstance(meta, dict):
        raise ResultError(f"{path}: metadata JSON must be an object, found {type(meta).__name__}")
    return meta
