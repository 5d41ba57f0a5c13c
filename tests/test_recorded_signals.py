"""Signals beyond the contract: any variable of the plant or wave FMU (``output.signals`` entries
``plant.<variable>``, ``waves.<variable>``), the fin the plant applies (``delta_s_applied``), and
the saturation metric that reads it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.errors import InputError
from cosim.post.metrics import fin_metrics, headline_metrics
from cosim.scenario import validate
from cosim.sim.closed_loop import run_prepared
from cosim.sim.master import Master
from cosim.sim.prepare import prepare
from cosim.sim.result_files import Result

WAVE = {"G": [[0, 1], [-1, 0]], "H": [[0.11, 0], [0.08, 0], [0.13, 0], [0.15, 0]], "xi0": [1, 0]}


def _document(**changes) -> dict:
    document = {
        "name": "signals",
        "time": {"start": 0.0, "stop": 10.0, "step": 0.01},
        "plant": {"fmu": "AuvNonlinear", "parameters": {"u": 1.54, "theta0": 0.1}},
        "disturbance": WAVE,
        "controller": {"type": "lqr", "design_model": {"model": "remus"}, "alpha": 0.5},
        "output": {"csv": "unused.csv"},
    }
    document.update(changes)
    return document


def _prepared(tmp_path, **changes):
    return prepare(validate(_document(**changes), source="s.yaml", base_dir=tmp_path))


def test_any_plant_or_wave_variable_is_recorded_under_its_name_in_both_engines(tmp_path):
    signals = ["z", "delta_s", "delta_s_applied", "plant.u", "plant.delta_max", "waves.n", "waves.G[1,2]"]
    prepared = _prepared(tmp_path, output={"csv": "unused.csv", "signals": signals})
    outcome = run_prepared(prepared)
    result = outcome.result
    assert result.columns == ["time", *signals]
    assert np.all(result.column("plant.u") == 1.54) and np.all(result.column("plant.delta_max") == 0.2374)
    assert np.all(result.column("waves.n") == 2.0) and np.all(result.column("waves.G[1,2]") == 1.0)
    # An Integer variable (waves.n) is recorded as a number by the Python loop; the Real ones by both.
    real = _prepared(tmp_path, output={"csv": "unused.csv", "signals": [s for s in signals if s != "waves.n"]})
    loop = real.loop
    runs = {
        engine: Master(loop.components(), loop.connections, start=0.0, stop=10.0, step=0.01, engine=engine).run()
        for engine in ("python", "native")
    }
    assert runs["native"].engine == "native"
    assert np.array_equal(runs["python"].data.view(np.uint64), runs["native"].data.view(np.uint64))


def test_the_applied_fin_is_the_plants_clip_of_the_command_held_over_the_step(tmp_path):
    # No fin_limit in the controller: only the plant clips, at delta_max. AuvNonlinear reports at
    # t_k+1 the fin it applied over [t_k, t_k+1], sat(delta_s_k).
    outcome = run_prepared(_prepared(tmp_path, plant={"fmu": "AuvNonlinear", "parameters": {"u": 1.54, "theta0": 0.05}}))
    result = outcome.result
    assert "delta_s_applied" in result.columns and result.columns.index("delta_s_applied") == result.columns.index("delta_s") + 1
    command, applied = result.column("delta_s"), result.column("delta_s_applied")
    assert np.array_equal(applied[1:], np.clip(command[:-1], -0.2374, 0.2374))
    clipped = np.abs(command[:-1]) > 0.2374
    assert 0.02 < clipped.mean() < 0.9  # the plant's limit matters
    recorded = Result.from_arrays(result.columns, result.data, outcome.metadata)
    assert outcome.metadata["fin_limit"] is None  # the controller has none: before, the fraction was 0
    assert fin_metrics(recorded)["fraction_saturated"] == pytest.approx(clipped.mean(), abs=1e-12)
    # The same in the headline metrics (a batch's summary, summed as the rows come).
    assert headline_metrics(recorded)["fraction_saturated_delta_s"] == pytest.approx(clipped.mean(), abs=1e-12)


def test_without_the_applied_fin_an_unknown_limit_stays_unknown():
    t = np.arange(0, 1.001, 0.01)
    result = Result.from_arrays(["time", "delta_s"], np.column_stack([t, np.sin(t)]), {})
    assert math.isnan(fin_metrics(result)["fraction_saturated"])


@pytest.mark.parametrize(
    "signal, message",
    [
        (
            "plant.delta_mx",
            r"output\.signals\[1\]: 'plant\.delta_mx': the plant FMU AuvNonlinear\.fmu has no variable 'delta_mx' \(closest: delta_max",
        ),
        ("plant.delta_s", r"'plant\.delta_s': AuvNonlinear\.fmu's delta_s is input of type Real; expected an output, local or parameter"),
        ("delta_max", r"'delta_max' is not recorded by this run; .* to record the plant FMU's variable, write plant\.delta_max"),
        (
            "plant.z",
            r"'plant\.z': the plant FMU's z is recorded as the contract's z \(in contract units, from the operating point\); write z",
        ),
        ("waves.F_q", r"'waves\.F_q': the waves FMU's F_q is recorded as the contract's F_q"),
    ],
)
def test_a_signal_the_fmu_does_not_have_is_refused_with_the_closest_names(tmp_path, signal, message):
    with pytest.raises(InputError, match=message):
        _prepared(tmp_path, output={"csv": "unused.csv", "signals": ["z", signal]})


def test_waves_signals_need_a_wave_fmu(tmp_path):
    with pytest.raises(InputError, match=r"'waves\.n': this run has no waves FMU \(no disturbance\)"):
        _prepared(tmp_path, disturbance=None, output={"csv": "unused.csv", "signals": ["z", "waves.n"]})


def _servo_run(tmp_path, **servo):
    # No controller: the fin input keeps its start value 0.1 rad from t = 0, and the servo follows.
    plant = {"fmu": "AuvNonlinear", "parameters": {"u": 1.54, "delta_s": 0.1, **servo}}
    prepared = _prepared(
        tmp_path, plant=plant, disturbance=None, controller={"type": "none"}, time={"start": 0.0, "stop": 1.0, "step": 0.01}
    )
    result = run_prepared(prepared).result
    return result.time, result.column("delta_s_applied")


def test_the_fin_servo_lags_by_its_time_constant(tmp_path):
    t, applied = _servo_run(tmp_path, fin_time_constant=0.1)
    assert np.max(np.abs(applied - 0.1 * (1 - np.exp(-t / 0.1)))) < 1e-9


def test_the_fin_servo_moves_at_most_at_its_rate(tmp_path):
    t, applied = _servo_run(tmp_path, delta_rate_max=0.5)
    assert np.max(np.diff(applied) / np.diff(t)) <= 0.5 * (1 + 1e-9)
    # A ramp at 0.5 rad/s to the command, behind it by at most rate x the servo's 1 ms lag.
    assert np.max(np.abs(applied - np.minimum(0.5 * t, 0.1))) <= 0.5 * 1e-3 + 1e-12
    assert applied[-1] == pytest.approx(0.1, abs=1e-12)
