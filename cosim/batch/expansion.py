"""Expansion of a batch into runs: cases x sweep x zip x Monte Carlo draws, each with its name.

The Monte Carlo index varies fastest, the sweep's last key faster than its first (as
``itertools.product``). Overrides apply in the order set, case, sweep, zip, draw, so a sweep of
``controller.Q[3][3]`` refines a case's Q.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cosim.batch.keys import format_key, parse_key
from cosim.batch.monte_carlo import draw_samples
from cosim.post.batch_summary import SUMMARY_FIXED

__all__ = ["MAX_RUNS", "SAMPLE_COLUMN", "RunSpec", "expand", "is_scalar", "parameter_keys", "run_count"]

#: Summary column holding the Monte Carlo draw index (dotted, so reports treat it as a parameter).
SAMPLE_COLUMN = "monte_carlo.sample"

#: A run name longer than this is shortened and made unique by a hash.
MAX_NAME = 150

#: The most runs one batch may expand to. Each run is validated and designed before anything runs
#: and kept in memory prepared (about 10 kB), so 100,000 runs take a few minutes and about 1 GB.
MAX_RUNS = 100_000


@dataclass
class RunSpec:
    """One expanded run before validation: its name and the overrides that make it.

    Parameters
    ----------
    index
        Position in the batch (0-based), the order of summary rows.
    name
        Base scenario name plus a readable suffix (case, swept values, Monte Carlo index).
    overrides
        (dotted key, value) in application order, including the batch's ``set``.
    parameters
        The varied dotted keys, for the summary columns (values are read from the resolved run).
    case
        The case name, if the batch has cases.
    sample
        The Monte Carlo draw index, if the batch has a Monte Carlo section.
    """

    index: int
    name: str
    overrides: list[tuple[str, Any]]
    parameters: list[str]
    case: str | None = None
    sample: int | None = None


def is_scalar(value: Any) -> bool:
    return value is None or isinstance(value, (str, int, float, bool))


def _format_value(value: Any) -> str:
    if isinstance(value, bool) or value is None:
        return json.dumps(value)
    if isinstance(value, str):
        return Path(value).stem if "/" in value else value
    return repr(value)


def _short_names(keys: Sequence[str]) -> dict[str, str]:
    """Last name of each key (with its indices), or the whole key where two would clash."""

    def short(key: str) -> str:
        path = parse_key(key)
        last = max(i for i, p in enumerate(path) if isinstance(p, str))
        return format_key(path[last:])

    shorts = {k: short(k) for k in keys}
    clashes = {s for s in shorts.values() if list(shorts.values()).count(s) > 1}
    return {k: (k if s in clashes else s) for k, s in shorts.items()}


_UNSAFE = re.compile(r"[^A-Za-z0-9._=+,@\[\]-]+")


def _safe(name: str) -> str:
    # No path separators, and no leading dot: no hidden run files, no '.' or '..' as a name.
    return _UNSAFE.sub("-", name).lstrip(".-").rstrip("-") or "run"


def parameter_keys(data: Mapping[str, Any]) -> list[str]:
    """The summary's parameter columns: sweep, zip, case and drawn keys, then the draw index.

    A key that is a fixed column already (``name``, which cases may set) is not repeated.
    """
    keys = list(data.get("sweep", {})) + list(data.get("zip", {}))
    for case in data.get("cases", {}).values():
        keys += list(case)
    keys += list(data.get("monte_carlo", {}).get("draw", {}))
    if "monte_carlo" in data:
        keys.append(SAMPLE_COLUMN)
    return [k for k in dict.fromkeys(keys) if k not in SUMMARY_FIXED and k != "case"]


def run_count(data: Mapping[str, Any]) -> tuple[int, list[str]]:
    """How many runs a checked batch mapping expands to, and the factors, without expanding it."""
    factors = []
    if data.get("cases"):
        factors.append((len(data["cases"]), "cases"))
    factors += [(len(values), f"sweep.{key}") for key, values in data.get("sweep", {}).items()]
    if data.get("zip"):
        factors.append((len(next(iter(data["zip"].values()))), "zip"))
    if "monte_carlo" in data:
        factors.append((int(data["monte_carlo"]["runs"]), "monte_carlo.runs"))
    return math.prod(n for n, _ in factors), [f"{name} {n:,}" for n, name in factors]


def expand(data: Mapping[str, Any], *, base_name: str) -> list[RunSpec]:
    """Expand a checked batch mapping into runs: cases x sweep x zip x Monte Carlo draws.

    Nesting order is that of the loops, the Monte Carlo index innermost, the sweep's last key
    faster than its first (as ``itertools.product``). Pure: touches no file.
    """
    cases = list(data.get("cases", {}).items()) or [(None, {})]
    sweep = data.get("sweep", {})
    zipped = data.get("zip", {})
    zip_rows = range(len(next(iter(zipped.values())))) if zipped else [None]
    monte_carlo = data.get("monte_carlo")
    samples: list[dict[str, Any] | None] = list(draw_samples(monte_carlo)) if monte_carlo else [None]
    width = len(str(len(samples) - 1))
    fixed = list(data.get("set", {}).items())
    parameters = parameter_keys(data)
    shorts = _short_names(list(sweep) + list(zipped))

    def label(key: str, values: Sequence[Any], i: int) -> str:
        value = values[i]
        return f"{shorts[key]}={_format_value(value)}" if is_scalar(value) else f"{shorts[key]}@{i + 1}"

    runs: list[RunSpec] = []
    points = itertools.product(*(range(len(v)) for v in sweep.values()))
    for (case_name, case), point, row, (s, sample) in itertools.product(cases, list(points), zip_rows, enumerate(samples)):
        overrides = list(fixed) + list(case.items())
        suffix = [case_name] if case_name else []
        for key, i in zip(sweep, point):
            overrides.append((key, sweep[key][i]))
            suffix.append(label(key, sweep[key], i))
        if row is not None:
            for key, values in zipped.items():
                overrides.append((key, values[row]))
                suffix.append(label(key, values, row))
        if sample is not None:
            overrides += list(sample.items())
            suffix.append(f"mc{s:0{width}d}")
        name = _safe("_".join([str(dict(overrides).get("name", base_name)), *suffix]))
        runs.append(RunSpec(len(runs), name, overrides, parameters, case_name, s if sample is not None else None))
    _unique_names(runs)
    return runs


def _unique_names(runs: list[RunSpec]) -> None:
    """Shorten over-long names and number repeated ones, so every run has its own files."""
    for run in runs:
        if len(run.name) > MAX_NAME:
            digest = hashlib.sha256(run.name.encode()).hexdigest()[:10]
            run.name = f"{run.name[: MAX_NAME - 11]}-{digest}"
    seen: dict[str, int] = {}
    for run in runs:
        seen[run.name] = seen.get(run.name, 0) + 1
    for run in runs:
        if seen[run.name] > 1:
            run.name = f"{run.name}-r{run.index}"
