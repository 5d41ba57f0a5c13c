"""Manoeuvre metrics against the closed forms of first- and second-order step responses, and in a
run's summary and ``cosim metrics``.

A first-order response to a step of size D at t_m, z = D (1 - exp(-(t - t_m) / T)), rises from
10 % to 90 % in T ln 9, never overshoots and enters a band b for good at t_m + T ln(D / b). A
second-order one with damping zeta overshoots by exp(-pi zeta / sqrt(1 - zeta^2)); its rise and
settling times are found here by root finding on the closed form, independently of the sampled
search the metrics do.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.optimize

from cosim.cli import main
from cosim.post.manoeuvre import manoeuvre_metrics
from cosim.post.metrics import depth_command_metrics, headline_metrics
from cosim.sim.result_files import Result

H = 1e-3


def _step(t: np.ndarray, at: float, size: float) -> np.ndarray:
    return np.where(t >= at, size, 0.0)


def test_a_first_order_step_response_matches_its_closed_form():
    T, D, t_m = 2.0, 5.0, 3.0
    t = np.arange(0.0, 40.0 + H / 2, H)
    z = np.where(t >= t_m, D * (1.0 - np.exp(-(t - t_m) / T)), 0.0)
    metrics = manoeuvre_metrics(t, z, z_ref=_step(t, t_m, D))
    assert metrics["rise_time_z"] == pytest.approx(T * math.log(9.0), abs=1e-6)
    assert metrics["overshoot_z"] == 0.0
    assert metrics["settling_time_z"] == pytest.approx(T * math.log(1 / 0.02), abs=1e-6)
    # The steady error is the mean error over the last fifth of [t_m, 40]: -D e^{-(t - t_m)/T} averaged.
    t0, t1 = 40.0 - 0.2 * (40.0 - t_m), 40.0
    expected = -D * T * (math.exp(-(t0 - t_m) / T) - math.exp(-(t1 - t_m) / T)) / (t1 - t0)
    assert metrics["steady_error_z"] == pytest.approx(expected, rel=1e-5)


@pytest.mark.parametrize("zeta", [0.3, 0.6])
def test_a_second_order_step_response_matches_its_closed_form(zeta):
    w, D, t_m = 1.5, -4.0, 1.0  # a step up (towards the surface): signs must not matter
    wd = w * math.sqrt(1 - zeta**2)

    def response(s: float | np.ndarray) -> np.ndarray:
        s = np.asarray(s)
        return D * (1 - np.exp(-zeta * w * s) * (np.cos(wd * s) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * s)))

    t = np.arange(0.0, 60.0 + H / 2, H)
    z = np.where(t >= t_m, response(np.clip(t - t_m, 0, None)), 0.0)
    theta = np.gradient(z, t) * 0.1
    metrics = manoeuvre_metrics(t, z, z_ref=_step(t, t_m, D), theta=theta)
    assert metrics["overshoot_z"] == pytest.approx(100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), abs=1e-4)
    peak = math.pi / wd  # the first peak comes before the response falls back: the rise is on the first rise
    t10, t90 = (scipy.optimize.brentq(lambda s, f=f: response(s) / D - f, 0.0, peak) for f in (0.1, 0.9))
    assert metrics["rise_time_z"] == pytest.approx(t90 - t10, abs=1e-6)
    # The last exit from the 2 % band: the last root of |z - D| = 0.02 |D| on the envelope's side.
    deviation = lambda s: abs(response(s) - D) - 0.02 * abs(D)  # noqa: E731
    s = np.arange(0.0, 59.0, H)
    last = s[np.flatnonzero(np.abs(response(s) - D) > 0.02 * abs(D))[-1]]
    settled = scipy.optimize.brentq(deviation, last, last + H)
    assert metrics["settling_time_z"] == pytest.approx(settled, abs=1e-6)
    during = (t >= t_m) & (t <= t_m + settled)
    assert metrics["max_abs_theta_manoeuvre"] == np.max(np.abs(theta[during]))


def test_without_a_command_only_the_steady_error_and_rms_are_measured():
    t = np.arange(0.0, 10.0 + H / 2, H)
    z = -0.16 + 0.05 * np.sin(2 * math.pi * t)  # a steady offset under a wave of period 1 s
    metrics = manoeuvre_metrics(t, z)
    assert math.isnan(metrics["rise_time_z"]) and math.isnan(metrics["overshoot_z"]) and math.isnan(metrics["settling_time_z"])
    assert metrics["steady_error_z"] == pytest.approx(-0.16, abs=1e-9)  # two whole periods
    assert metrics["rms_error_z"] == pytest.approx(math.sqrt(0.16**2 + 0.05**2 / 2), rel=1e-6)


def test_a_ramp_is_measured_from_its_start_and_its_steady_error_after_its_end():
    t = np.arange(0.0, 50.0 + H / 2, H)
    z_ref = np.clip(0.5 * (t - 5.0), 0.0, 5.0)  # 0.5 m/s from t = 5 to 15
    z = np.clip(0.5 * (t - 6.0), 0.0, 5.0) + 0.01  # one second behind, 1 cm deeper
    metrics = manoeuvre_metrics(t, z, z_ref=z_ref)
    assert metrics["rise_time_z"] == pytest.approx(0.8 * 5.0 / 0.5, abs=1e-6)
    assert metrics["overshoot_z"] == pytest.approx(100 * 0.01 / 5.0, abs=1e-9)
    assert metrics["steady_error_z"] == pytest.approx(0.01, abs=1e-12)


def _result(t: np.ndarray, z: np.ndarray, z_ref: np.ndarray | None) -> Result:
    columns = ["time", "w", "q", "theta", "z"] + ([] if z_ref is None else ["z_ref"])
    values = [t, 0 * t, 0 * t, 0 * t, z] + ([] if z_ref is None else [z_ref])
    return Result.from_arrays(columns, np.column_stack(values), {})


def test_the_headline_settling_time_is_against_the_command_when_there_is_one():
    T, D = 2.0, 5.0
    t = np.arange(0.0, 30.0 + H / 2, H)
    z = np.where(t >= 1.0, D * (1.0 - np.exp(-(t - 1.0) / T)), 0.0)
    with_command = headline_metrics(_result(t, z, _step(t, 1.0, D)))
    assert with_command["settling_time_z"] == pytest.approx(T * math.log(50.0), abs=1e-6)
    assert with_command["rise_time_z"] == pytest.approx(T * math.log(9.0), abs=1e-6)
    # Without a command: distance from z's own final value, from the first sample, as before.
    without = headline_metrics(_result(t, z, None))
    assert without["settling_time_z"] > with_command["settling_time_z"] and math.isnan(without["rise_time_z"])
    assert depth_command_metrics(_result(t, z, _step(t, 1.0, D)), band=0.5)["settling_time_z"] == pytest.approx(
        T * math.log(10.0), abs=1e-6
    )


def test_a_commanded_run_reports_its_manoeuvre_in_cosim_metrics(tmp_path, capsys):
    scenario = tmp_path / "step.yaml"
    scenario.write_text(
        "name: step\n"
        "time: {start: 0, stop: 30, step: 0.01}\n"
        "plant: {fmu: AuvLinear}\n"
        "controller: {type: lqr, alpha: 0.5}\n"
        "reference: {z: [[2.0, 5.0]]}\n"
        "output: {csv: step.csv}\n"
    )
    assert main(["run", str(scenario)]) == 0
    capsys.readouterr()
    assert main(["metrics", str(tmp_path / "step.csv"), "--format", "json"]) == 0
    report = json.loads(capsys.readouterr().out)
    run = report["runs"][0]
    z_row = next(row for row in report["signals"] if row["signal"] == "z")
    assert run["rise_time_z"] > 0 and abs(run["steady_error_z"]) < 1e-6 and run["overshoot_z"] >= 0
    assert 0 < z_row["settling_time"] < 28  # against z_ref, from the command at t = 2 s
