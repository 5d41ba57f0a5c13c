"""Headline metrics summed as the rows come (cosim/post/headline.py) against the whole-array ones.

The reference is the headline as it was computed before it was summed: the composition of
:func:`signal_metrics`, :func:`fin_metrics`, :func:`cost_metrics`' quadratic costs and the
manoeuvre metrics over the whole window at once (``_reference`` below, that code as it was). A
result read whole must give its bits; a run that streams its rows (blocks of 4096, the row
before each block prepended) must give the same values to rounding, on real runs of the
workbench: the paper's case, a sea state with the fin saturating, depth manoeuvres, no design.
The settling times are found, not summed: those are the same bits whatever the blocks.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cosim.post.headline import HEADLINE_COLUMNS, HeadlineSums
from cosim.post.metrics import (
    FIN_SIGNAL,
    HEADLINE_METRICS,
    SIGNAL_METRICS,
    STATE_SIGNALS,
    _alpha,
    _design_value,
    _manoeuvre,
    _matrix,
    _quadratic_costs,
    _signal_rows,
    _window,
    fin_metrics,
    headline_metrics,
    headline_sums,
)
from cosim.scenario import load_scenario, validate
from cosim.sim.closed_loop import prepare, run_prepared, run_to_files
from cosim.sim.recording import BLOCK_ROWS
from cosim.sim.result_files import Result

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def _reference(result: Result) -> dict[str, float]:
    """The headline metrics over the whole file, as computed before they were summed."""
    out = dict.fromkeys(HEADLINE_METRICS, math.nan)
    recorded = [s for s in ("z", "theta", "w", "q") if result.has(s)]
    for signal, row in _signal_rows(result, recorded, _window(result, None, None), None).items():
        for metric in SIGNAL_METRICS:
            key = f"{metric}_{signal}"
            if key in out:
                out[key] = float(row[metric])
    if result.has("z"):
        out.update(_manoeuvre(result, _window(result, None, None)))
    if FIN_SIGNAL in result.signals:
        fin = fin_metrics(result)
        out.update(
            rms_delta_s=fin["rms_angle"],
            max_abs_delta_s=fin["max_abs_angle"],
            rms_delta_s_rate=fin["rms_rate"],
            max_abs_delta_s_rate=fin["max_abs_rate"],
            total_variation_delta_s=fin["total_variation"],
            fraction_saturated_delta_s=fin["fraction_saturated"],
        )
    q_value, r_value = _design_value(result, "Q", None), _design_value(result, "R", None)
    if q_value is not None and r_value is not None and all(s in result.signals for s in STATE_SIGNALS):
        alpha_value = _design_value(result, "alpha", None)
        costs = _quadratic_costs(
            result,
            _window(result, None, None),
            _matrix(result, "Q", q_value, (4, 4)),
            _matrix(result, "R", r_value, (1, 1)),
            None if alpha_value is None else _alpha(result, alpha_value),
        )
        out.update({k: v for k, v in costs.items() if k in out})
    return out


def _same_bits(a: dict[str, float], b: dict[str, float]) -> list[str]:
    return [k for k in HEADLINE_METRICS if not (a[k] == b[k] or (math.isnan(a[k]) and math.isnan(b[k])))]


def _far(a: dict[str, float], b: dict[str, float], *, rel: float = 1e-11) -> list[str]:
    """Keys whose values differ beyond rounding: relative to the value, or to the scale of what
    was summed for a value near zero (a mean error of a few micrometres out of metres)."""
    far = []
    for k in HEADLINE_METRICS:
        x, y = a[k], b[k]
        if math.isnan(x) or math.isnan(y):
            if not (math.isnan(x) and math.isnan(y)):
                far.append(k)
        elif not (x == y or abs(x - y) <= rel * max(abs(x), abs(y), 1.0)):
            far.append(k)
    return far


def _streamed(columns: list[str], data: np.ndarray, metadata: dict[str, Any], *, block: int) -> dict[str, float]:
    """The headline of rows handed over ``block`` at a time, as a run hands them."""
    chosen = ["time", *(c for c in HEADLINE_COLUMNS[1:] if c in columns)]
    sums = headline_sums(chosen, metadata)
    rows = data[:, [columns.index(c) for c in chosen]]
    for i in range(0, len(rows), block):
        sums.write(np.ascontiguousarray(rows[i : i + block]))
    return sums.metrics()


# ------------------------------------------------------------------------ real runs


def _document(*, controller: dict, reference: dict | None = None, stop: float = 60.0) -> dict:
    document = {
        "name": "manoeuvre",
        "time": {"start": 0.0, "stop": stop, "step": 0.01},
        "plant": {"fmu": "AuvLinear"},
        "disturbance": {"G": [[-0.2, 2.3], [-2.1, -0.4]], "H": [[1.1, 0], [0.8, 0], [1.3, 0], [1.5, 0]], "xi0": [1, 0]},
        "controller": controller,
        "output": {"csv": "unused.csv"},
    }
    if reference is not None:
        document["reference"] = reference
    return document


REMUS = {"fmu": "AuvNonlinear", "parameters": {"u": 1.54}}
REMUS_DESIGN = {"model": "remus", "u": 1.54}
RUNS = {
    "paper case 1, ODRC": lambda tmp: load_scenario(SCENARIOS / "paper" / "paper-case1-odrc.yaml"),
    "JONSWAP sea, fin saturating": lambda tmp: load_scenario(SCENARIOS / "sea-states" / "remus-jonswap-odrc.yaml"),
    "a ramped depth change": lambda tmp: validate(
        _document(
            controller={"type": "lqr", "alpha": 0.5}, reference={"z": [[0.0, 0.0], [10.0, 5.0], [20.0, 5.0]], "interpolation": "linear"}
        ),
        source="t.yaml",
        base_dir=tmp,
    ),
    "a depth step, fin saturating": lambda tmp: validate(
        {
            **_document(
                controller={"type": "odrc", "design_model": REMUS_DESIGN, "alpha": 0.1, "observer": {"poles": [-2, -3]}, "fin_limit": 0.1},
                reference={"z": [[5.0, 3.0]]},
            ),
            "plant": REMUS,
        },
        source="t.yaml",
        base_dir=tmp,
    ),
    # The paper's plant is unstable in pitch: a saturated fin loses it, and the run diverges.
    "a run that diverges": lambda tmp: validate(
        _document(controller={"type": "lqr", "alpha": 0.5, "fin_limit": 0.3}, reference={"z": [[5.0, 1.0]]}), source="t.yaml", base_dir=tmp
    ),
    "no controller": lambda tmp: validate({**_document(controller={"type": "none"}), "plant": REMUS}, source="t.yaml", base_dir=tmp),
}


@pytest.mark.parametrize("name", list(RUNS))
def test_a_streamed_run_sums_the_metrics_of_its_file(name, tmp_path):
    prepared = prepare(RUNS[name](tmp_path))
    whole = run_prepared(prepared)  # every written column in memory
    result = Result.from_arrays(whole.columns, whole.result.data, whole.metadata, tmp_path / "x.csv")
    expected = _reference(result)
    assert _same_bits(headline_metrics(result), expected) == []  # read whole: one block, the same bits
    streamed = run_to_files(prepared, csv=tmp_path / "x.csv")
    assert len(streamed.result.data) == 0 and streamed.result.rows == whole.result.rows
    if name == "a run that diverges":
        assert streamed.result.status == whole.result.status == "incomplete" and streamed.result.reason.startswith("diverged")
    elif not name.startswith("paper"):
        assert whole.result.rows > BLOCK_ROWS  # the rows come in several blocks
    assert _far(streamed.headline, expected) == [], {k: (streamed.headline[k], expected[k]) for k in _far(streamed.headline, expected)}
    for key in ("settling_time_z", "settling_time_theta"):
        assert streamed.headline[key] == expected[key], key
    # What each case is there for.
    if "saturating" in name:
        assert 0.0 < expected["fraction_saturated_delta_s"] < 1.0
    if "depth" in name:
        assert math.isfinite(expected["rise_time_z"]) and math.isfinite(expected["max_abs_theta_manoeuvre"])
    if name == "no controller":
        assert math.isnan(expected["cost_average"]) and math.isnan(expected["rms_delta_s"])


# ------------------------------------------------------------------------ blocks of any size


def _signals(t: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
    """Signals whose last exit from their band is in every kind of place: an oscillation that
    decays, a monotone decay (a record per sample), plateaus (equal values), a step command."""
    rng = np.random.default_rng(22)
    decaying = np.exp(-0.3 * t) * np.cos(2.0 * t)
    return {
        "oscillating": {"z": decaying + 0.01 * np.sin(7.0 * t), "theta": 0.2 * np.sin(1.3 * t), "delta_s": np.clip(decaying, -0.5, 0.5)},
        "monotone": {"z": 3.0 * np.exp(-0.5 * t), "theta": -np.exp(-t), "delta_s": np.exp(-t)},
        "plateaus": {"z": np.round(4.0 * decaying, 1), "theta": np.round(rng.normal(size=t.size), 0), "delta_s": np.sign(decaying) * 0.2},
        "step": {"z": 5.0 * (1.0 - np.exp(-t)) * (t >= 1.0), "theta": 0.1 * np.exp(-t), "z_ref": np.where(t >= 1.0, 5.0, 0.0)},
    }


@pytest.mark.parametrize("kind", ["oscillating", "monotone", "plateaus", "step"])
def test_any_blocks_give_the_same_metrics(kind):
    t = np.arange(2001) * 0.01
    columns = {"time": t, "w": 0.1 * np.cos(t), "q": -0.05 * np.sin(t), **_signals(t)[kind]}
    names = list(columns)
    data = np.column_stack([columns[n] for n in names])
    metadata = {"design": {"Q": np.eye(4).tolist(), "R": [[2.0]], "alpha": 0.3}, "fin_limit": 0.2}
    expected = _reference(Result.from_arrays(names, data, metadata))
    for block in (1, 2, 3, 17, 500, 4096):
        found = _streamed(names, data, metadata, block=block)
        assert _far(found, expected) == [], (block, _far(found, expected))
        settling = ("settling_time_z", "settling_time_theta")
        assert [found[k] for k in settling] == [expected[k] for k in settling], block


def test_values_that_are_not_finite_give_the_same_metrics():
    # A run that diverged: its last rows are not finite (the settling times are then 0).
    t = np.arange(300) * 0.01
    z, theta = np.sin(t), np.cos(3 * t)
    z[-3:], theta[-1] = [np.inf, np.nan, np.inf], -np.inf
    names = ["time", "z", "theta"]
    data = np.column_stack([t, z, theta])
    with np.errstate(invalid="ignore"):  # inf - inf, as in any metric of such a run
        expected = _reference(Result.from_arrays(names, data, {}))
        found = {block: _streamed(names, data, {}, block=block) for block in (1, 7, 300)}
    assert expected["settling_time_z"] == expected["settling_time_theta"] == 0.0 and math.isnan(expected["max_abs_z"])
    for block, metrics in found.items():
        assert _far(metrics, expected) == [], block


def test_an_oscillating_run_keeps_a_few_numbers_however_long():
    # A million rows of a sea-like depth, in the master's blocks: what the sums keep does not grow
    # with the run, but for the steady error's window (the run's last fifth).
    t = np.arange(1_000_001) * 0.01
    z = np.exp(-t / 20.0) + 0.3 * np.sin(0.7 * t) + 0.2 * np.sin(1.9 * t + 1.0)
    sums = HeadlineSums(["time", "z", "theta"])
    data = np.column_stack([t, z, 0.1 * np.cos(0.9 * t)])
    for i in range(0, len(data), BLOCK_ROWS):
        sums.write(data[i : i + BLOCK_ROWS])
    z_sums = sums._signals["z"]
    assert sum(len(c) for c in (*z_sums.above.chunks, *z_sums.below.chunks)) < len(t) / 1000
    manoeuvre = sums._manoeuvre
    assert manoeuvre is not None and not manoeuvre.changed
    kept = sum(len(block) for block in manoeuvre.kept)
    assert 0.2 * len(t) <= kept <= 0.2 * len(t) + 2 * BLOCK_ROWS
    expected = _reference(Result.from_arrays(["time", "z", "theta"], data, {}))
    assert _far(sums.metrics(), expected) == []
