"""Metrics against closed forms (cosim.metrics).

Tolerances come from the error of the rule used: the trapezoidal rule on [a, b] with step h
errs by (h^2 / 12) (f'(b) - f'(a)) + O(h^4) (Euler-Maclaurin), hence by at most
(h^2 / 12) * integral |f''| when f'' keeps its sign; it is exact to rounding for a periodic
trigonometric polynomial sampled over whole periods; zero-order-hold sums are exact.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cosim.errors import ResultError
from cosim.post.metrics import HEADLINE_METRICS, SIGNAL_METRICS, cost_metrics, fin_metrics, headline_metrics, signal_metrics
from cosim.post.tables import format_table, markdown_table, metrics_table
from cosim.sim.result_files import Result, load_result, read_csv


def make_result(tmp_path: Path, stem: str, t: np.ndarray, metadata: dict | None = None, **columns: np.ndarray) -> Result:
    """Write a contract CSV (+ JSON) from closed-form columns and load it back."""
    path = tmp_path / f"{stem}.csv"
    pd.DataFrame({"time": t, **columns}).to_csv(path, index=False)
    if metadata is not None:
        path.with_suffix(".json").write_text(json.dumps(metadata))
    return load_result(path)


def grid(stop: float, h: float) -> np.ndarray:
    # Time from the integer step count, as the master writes it.
    return np.arange(round(stop / h) + 1) * h


# ---------------------------------------------------------------------------- signal metrics


def test_sine_over_whole_periods(tmp_path):
    amp, omega, periods, h = 2.0, 2 * np.pi, 5, 0.01
    total = periods * 2 * np.pi / omega
    t = grid(total, h)
    r = make_result(tmp_path, "sine", t, z=amp * np.sin(omega * t))

    m = signal_metrics(r, "z").loc["z"]

    # |sin| has a kink at every zero (all on the grid); per half period the trapezoid loses
    # (h^2/12) * 2 A omega, over 2 * periods half periods.
    iae_exact = 2 * amp * total / np.pi
    assert abs(m["iae"] - iae_exact) <= 1.01 * h**2 / 12 * 2 * amp * omega * 2 * periods
    # sin^2 is a trigonometric polynomial: the trapezoid over whole periods is exact.
    assert m["ise"] == pytest.approx(amp**2 * total / 2, rel=1e-12)
    assert m["rms"] == pytest.approx(amp / np.sqrt(2), rel=1e-12)
    assert m["max_abs"] == pytest.approx(amp, rel=1e-12)  # t = 0.25 is on the grid
    assert abs(m["final"]) < 1e-12
    assert m["unit"] == "m"


def test_exponential_ise_itae_iae(tmp_path):
    tau, stop, h = 0.5, 5.0, 1e-3
    t = grid(stop, h)
    r = make_result(tmp_path, "exp", t, theta=np.exp(-t / tau))

    m = signal_metrics(r, ["theta"]).loc["theta"]

    decay = np.exp(-stop / tau)
    iae = tau * (1 - decay)
    ise = tau / 2 * (1 - decay**2)
    itae = tau**2 * (1 - decay * (1 + stop / tau))
    assert abs(m["iae"] - iae) <= h**2 / (12 * tau)  # int |f''| = (1 - decay) / tau
    assert abs(m["ise"] - ise) <= h**2 / (6 * tau)  # int |f''| <= 2 / tau
    assert abs(m["itae"] - itae) <= h**2 / 4  # int |(t e^{-t/tau})''| <= 3
    assert m["rms"] == pytest.approx(math.sqrt(ise / stop), rel=1e-5)
    assert m["max_abs"] == 1.0
    assert m["final"] == pytest.approx(decay, rel=1e-12)


def test_settling_time_of_exponential(tmp_path):
    tau, stop, h = 1.0, 20.0, 0.01
    t = grid(stop, h)
    r = make_result(tmp_path, "exp", t, z=np.exp(-t / tau))

    settling = signal_metrics(r, "z").loc["z", "settling_time"]

    decay = np.exp(-stop / tau)
    # |y - y_final| = 2 % of max |y - y_final| = 2 % of (1 - decay)
    exact = -tau * np.log(decay + 0.02 * (1 - decay))
    assert abs(settling - tau * np.log(50)) < h  # the textbook value, to a sample
    assert abs(settling - exact) < h**2 / tau  # linear interpolation of the crossing


def test_settling_time_absolute_band_window_and_never_outside(tmp_path):
    tau, stop, h = 1.0, 20.0, 0.01
    t = grid(stop, h)
    r = make_result(tmp_path, "exp", t, z=np.exp(-t / tau), w=np.full_like(t, 0.3))
    decay = np.exp(-stop / tau)

    assert signal_metrics(r, "z", band=0.1).loc["z", "settling_time"] == pytest.approx(-tau * np.log(0.1 + decay), abs=h**2)
    # From t_from = 1 the 2 % band is 2 % of (e^-1 - e^-20): again tau ln 50 after the start.
    windowed = signal_metrics(r, "z", t_from=1.0).loc["z", "settling_time"]
    assert windowed == pytest.approx(-tau * np.log(decay + 0.02 * (np.exp(-1) - decay)) - 1.0, abs=h**2)
    assert abs(windowed - np.log(50)) < h
    # A constant never leaves its band; a band per signal leaves the others at 2 %.
    table = signal_metrics(r, ["z", "w"], band={"w": 0.0})
    assert table.loc["w", "settling_time"] == 0.0
    assert table.loc["z", "settling_time"] == pytest.approx(tau * np.log(50), abs=h)


def test_window_restricts_samples(tmp_path):
    h = 0.01
    t = grid(10.0, h)
    r = make_result(tmp_path, "sine", t, z=np.sin(2 * np.pi * t))
    m = signal_metrics(r, "z", t_from=1.0, t_to=3.0)
    assert m.attrs["window"] == pytest.approx((1.0, 3.0))
    assert m.loc["z", "ise"] == pytest.approx(1.0, rel=1e-12)  # two whole periods of sin^2
    with pytest.raises(ResultError, match=r"sine\.csv: window t_from = 3 to t_to = 1 is empty"):
        signal_metrics(r, "z", t_from=3.0, t_to=1.0)
    with pytest.raises(ResultError, match=r"holds 1 sample\(s\), at least 2"):
        signal_metrics(r, "z", t_from=9.995)


def test_default_signals_and_missing_signal(tmp_path):
    t = grid(1.0, 0.1)
    r = make_result(tmp_path, "r", t, z=t, theta=t, **{"xi[1]": t})
    assert list(signal_metrics(r).index) == ["theta", "z"]  # contract order, xi left out
    assert list(signal_metrics(r).columns) == ["unit", *SIGNAL_METRICS]
    with pytest.raises(ResultError, match=r"r\.csv: no column 'q'"):
        signal_metrics(r, ["z", "q"])


def test_fin_integrals_use_zero_order_hold(tmp_path):
    # A ramp command u_k = a t_k held over each step: exact sums, distinguishable from the
    # trapezoid (which would give a T^2 / 2 for the IAE).
    a, h, n = 0.5, 0.1, 40
    t = np.arange(n + 1) * h
    r = make_result(tmp_path, "ramp", t, delta_s=a * t)
    stop = n * h

    m = signal_metrics(r, "delta_s").loc["delta_s"]
    assert m["iae"] == pytest.approx(a * h**2 * n * (n - 1) / 2, rel=1e-12)
    assert m["iae"] != pytest.approx(a * stop**2 / 2, rel=1e-3)

    fin = fin_metrics(r)
    assert fin["rms_angle"] == pytest.approx(a * h * math.sqrt((n - 1) * (2 * n - 1) / 6), rel=1e-12)
    assert fin["rms_angle"] == pytest.approx(m["rms"], rel=1e-12)
    assert fin["rms_rate"] == pytest.approx(a, rel=1e-12)  # every step moves a h in h
    assert fin["max_abs_rate"] == pytest.approx(a, rel=1e-12)
    assert fin["total_variation"] == pytest.approx(a * stop, rel=1e-12)
    assert fin["max_abs_angle"] == pytest.approx(a * stop)
    assert math.isnan(fin["fraction_saturated"])  # no metadata: the limit is unknown


def test_fin_rate_of_alternating_command(tmp_path):
    h, n = 0.01, 100
    t = np.arange(n + 1) * h
    u = 0.1 * (-1.0) ** np.arange(n + 1)
    fin = fin_metrics(make_result(tmp_path, "chatter", t, delta_s=u))
    # Each step jumps 0.2 rad: np.gradient would see central differences of 0 and hide it.
    assert fin["rms_rate"] == pytest.approx(0.2 / h, rel=1e-12)
    assert fin["total_variation"] == pytest.approx(0.2 * n, rel=1e-12)


def test_fraction_saturated(tmp_path):
    h, periods = 1e-3, 5
    t = grid(float(periods), h)
    u = np.clip(2.0 * np.sin(2 * np.pi * t), -1.0, 1.0)
    r = make_result(tmp_path, "clip", t, {"fin_limit": 1.0}, delta_s=u)

    # |2 sin| >= 1 on 2/3 of each period; each of the 4 crossings a period misplaces <= 1 step.
    tol = 4 * periods * h / periods
    assert abs(fin_metrics(r)["fraction_saturated"] - 2 / 3) <= tol
    assert fin_metrics(r)["fin_limit"] == 1.0
    # A given limit wins over the metadata: |u| >= 0.5 where |sin| >= 1/4.
    expected = 1 - 2 * np.arcsin(0.25) / np.pi
    assert abs(fin_metrics(r, fin_limit=0.5)["fraction_saturated"] - expected) <= tol
    # A value a rounding below the limit is saturated; only in the window's steps.
    flat = make_result(tmp_path, "flat", t, {"fin_limit": 0.2}, delta_s=np.full_like(t, -0.2 * (1 - 1e-12)))
    assert fin_metrics(flat)["fraction_saturated"] == pytest.approx(1.0, rel=1e-12)
    # Metadata null means the plant has no limit.
    free = make_result(tmp_path, "free", t, {"fin_limit": None}, delta_s=u)
    assert fin_metrics(free)["fraction_saturated"] == 0.0
    with pytest.raises(ResultError, match=r"fin_limit must be a positive angle"):
        fin_metrics(r, fin_limit=-1.0)


# ---------------------------------------------------------------------------- costs


def decaying_pitch(tmp_path, *, stop=10.0, h=0.01, c=0.1, metadata=None, with_fin=True):
    t = grid(stop, h)
    zeros = np.zeros_like(t)
    cols = {"w": zeros, "q": zeros, "theta": np.exp(-t), "z": zeros}
    if with_fin:
        cols["delta_s"] = np.full_like(t, c)
    return make_result(tmp_path, "cost", t, metadata, **cols)


def test_cost_of_known_trajectory(tmp_path):
    stop, h, c, alpha = 10.0, 0.01, 0.1, 0.5
    r = decaying_pitch(tmp_path, stop=stop, h=h, c=c)

    cost = cost_metrics(r, Q=np.eye(4), R=[[1.0]], alpha=alpha)

    # J = 1/2 int e^{t} (e^{-2t} + c^2) dt = 1/2 [(1 - e^{-T}) + c^2 (e^{T} - 1)]
    state = 0.5 * (1 - np.exp(-stop))
    inputs = 0.5 * c**2 * np.expm1(stop)
    # Trapezoid on f = e^{-t}: error (h^2/12)(f'(T) - f'(0)) (1 - O(h^2)), halved by the 1/2.
    assert abs(cost["cost_weighted_state"] - state) <= h**2 / 24 * (1 - np.exp(-stop))
    # The held input's exponential weight is integrated exactly.
    assert cost["cost_weighted_input"] == pytest.approx(inputs, rel=1e-12)
    assert cost["cost_weighted"] == pytest.approx(state + inputs, abs=h**2 / 24, rel=1e-12)

    # Average: 1/T [ (1 - e^{-2T}) / 2 + c^2 T ]; trapezoid on e^{-2t}: (h^2/12) * 2 / T.
    avg_state = (1 - np.exp(-2 * stop)) / 2 / stop
    assert abs(cost["cost_average_state"] - avg_state) <= h**2 / 6 / stop
    assert cost["cost_average_input"] == pytest.approx(c**2, rel=1e-12)
    assert cost["cost_average"] == pytest.approx(cost["cost_average_state"] + c**2, rel=1e-12)
    assert cost["duration"] == pytest.approx(stop)


def test_cost_from_metadata_and_overrides(tmp_path):
    design = {"kind": "odrc", "Q": np.eye(4).tolist(), "R": [[1.0]], "alpha": 0.0, "K": [0, 0, 0, 0]}
    r = decaying_pitch(tmp_path, metadata={"name": "c", "design": design})
    cost = cost_metrics(r)
    # alpha = 0: J = T/2 times the average cost.
    assert cost["cost_weighted"] == pytest.approx(cost["duration"] / 2 * cost["cost_average"], rel=1e-12)
    assert cost["alpha"] == 0.0
    doubled = cost_metrics(r, Q=2 * np.eye(4), R=2.0)  # R as a scalar
    assert doubled["cost_average"] == pytest.approx(2 * cost["cost_average"], rel=1e-12)
    # theta carries all of x'Qx: weighting only z removes the state term.
    only_z = cost_metrics(r, Q=np.diag([0, 0, 0, 1.0]))
    assert only_z["cost_average_state"] == 0.0


def test_cost_window_keeps_weight_from_run_start(tmp_path):
    stop, h, c, alpha = 4.0, 0.01, 0.1, 0.5
    r = decaying_pitch(tmp_path, stop=stop, h=h, c=c, with_fin=True)
    cost = cost_metrics(r, Q=np.zeros((4, 4)), R=1.0, alpha=alpha, t_from=2.0)
    # 1/2 c^2 int_2^4 e^{t} dt: the weight counts from t_0 = 0, not from the window start.
    assert cost["cost_weighted"] == pytest.approx(0.5 * c**2 * (np.exp(4) - np.exp(2)), rel=1e-12)


def test_uncontrolled_run_without_fin_has_no_input_cost(tmp_path):
    r = decaying_pitch(tmp_path, with_fin=False)
    cost = cost_metrics(r, Q=np.eye(4), R=1.0, alpha=0.5)
    assert cost["cost_weighted_input"] == 0.0 and cost["cost_average_input"] == 0.0


def test_cost_errors(tmp_path):
    r = decaying_pitch(tmp_path)
    with pytest.raises(ResultError, match=r"cost\.csv: the quadratic cost needs Q; pass Q=.*no metadata"):
        cost_metrics(r)
    with pytest.raises(ResultError, match=r"needs alpha"):
        cost_metrics(r, Q=np.eye(4), R=1.0)
    with pytest.raises(ResultError, match=r"Incompatible dimensions of Q matrix; expected \(4, 4\) but found \(3, 3\)"):
        cost_metrics(r, Q=np.eye(3), R=1.0, alpha=0.5)
    with pytest.raises(ResultError, match=r"Incompatible dimensions of R matrix; expected \(1, 1\) but found \(2, 2\)"):
        cost_metrics(r, Q=np.eye(4), R=np.eye(2), alpha=0.5)
    no_design = decaying_pitch(tmp_path, metadata={"name": "x"})
    with pytest.raises(ResultError, match=r"cost\.json has no 'design'"):
        cost_metrics(no_design, R=1.0, alpha=0.5)


# ---------------------------------------------------------------------------- headline + tables


def test_headline_metrics_keys_and_values(tmp_path):
    design = {"Q": np.eye(4).tolist(), "R": [[1.0]], "alpha": 0.5}
    r = decaying_pitch(tmp_path, metadata={"design": design, "fin_limit": 0.1})
    head = headline_metrics(r)

    assert list(head) == list(HEADLINE_METRICS)
    required = {
        "iae_z",
        "rms_z",
        "max_abs_z",
        "iae_theta",
        "rms_theta",
        "max_abs_theta",
        "rms_delta_s",
        "rms_delta_s_rate",
        "cost_weighted",
        "cost_average",
    }
    assert required <= set(head)
    assert all(isinstance(v, float) for v in head.values())
    sig = signal_metrics(r)
    assert head["iae_theta"] == sig.loc["theta", "iae"]
    assert head["settling_time_theta"] == sig.loc["theta", "settling_time"]
    assert head["rms_z"] == 0.0
    assert head["rms_delta_s"] == pytest.approx(0.1, rel=1e-12)
    assert head["rms_delta_s_rate"] == 0.0
    assert head["fraction_saturated_delta_s"] == pytest.approx(1.0)
    assert head["cost_weighted"] == cost_metrics(r)["cost_weighted"]


def test_headline_metrics_are_nan_where_inputs_are_missing(tmp_path):
    t = grid(1.0, 0.1)
    r = make_result(tmp_path, "bare", t, z=np.sin(t))
    head = headline_metrics(r)
    assert list(head) == list(HEADLINE_METRICS)
    assert head["max_abs_z"] == pytest.approx(np.sin(1.0))
    for key in ("iae_theta", "rms_delta_s", "cost_weighted", "cost_average"):
        assert math.isnan(head[key]), key
    # Q and R without alpha: the average cost exists, the discounted one does not.
    r2 = decaying_pitch(tmp_path, metadata={"design": {"Q": np.eye(4).tolist(), "R": [[1]]}})
    head2 = headline_metrics(r2)
    assert math.isfinite(head2["cost_average"]) and math.isnan(head2["cost_weighted"])


def test_metrics_table_and_formats(tmp_path):
    t = grid(1.0, 0.1)
    a = make_result(tmp_path, "a", t, {"name": "lqr"}, z=t, theta=-t)
    b = make_result(tmp_path, "b", t, {"name": "odrc"}, z=2 * t, theta=t)
    table = metrics_table([a, b])

    assert len(table) == 4
    assert list(table[["name", "signal"]].itertuples(index=False, name=None)) == [
        ("lqr", "theta"),
        ("lqr", "z"),
        ("odrc", "theta"),
        ("odrc", "z"),
    ]
    assert table.loc[3, "max_abs"] == pytest.approx(2.0)

    back = read_csv(io.StringIO(format_table(table, "csv")))
    np.testing.assert_array_equal(back["iae"].to_numpy(), table["iae"].to_numpy())  # full precision
    records = json.loads(format_table(table, "json"))
    assert records[0]["name"] == "lqr" and records[0]["signal"] == "theta"
    text = format_table(table, "table")
    assert "odrc" in text and "settling_time" in text
    # A one-result table keeps its signal index as a column.
    assert json.loads(format_table(signal_metrics(a), "json"))[0]["signal"] == "theta"
    nan_table = pd.DataFrame({"x": [math.nan]})
    assert json.loads(format_table(nan_table, "json")) == [{"x": None}]
    with pytest.raises(ValueError, match=r"fmt must be"):
        format_table(table, "xml")


def test_markdown_table():
    df = pd.DataFrame({"run": ["a|b", "c\nd"], "iae": [1.23456789, math.nan]})
    lines = markdown_table(df).splitlines()
    assert lines == [
        "| run | iae |",
        "| --- | ---: |",
        r"| a\|b | 1.23457 |",
        "| c d |  |",
    ]
