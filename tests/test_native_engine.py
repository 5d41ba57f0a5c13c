"""The compiled stepping loop (cosim/native/engine.c) against the Python master: the same bits.

Every scenario in scenarios/ (and the first and last run of every batch) is run by both
engines from the same prepared loop; the recorded rows must agree bit for bit, and so must how
a run ends: complete, stopped by a failing FMU (with the FMU's own message), or diverged.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from cosim.batch.runs import load_batch
from cosim.components import Stepping
from cosim.errors import CosimError, InputError
from cosim.fmu.slave import FmuSlave
from cosim.scenario import load_scenario, validate
from cosim.sim.closed_loop import run_prepared
from cosim.sim.loop import PythonControllerSpec
from cosim.sim.master import Connection, Master, RunResult
from cosim.sim.prepare import Prepared, prepare

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
SINGLE = sorted(p for p in SCENARIOS.rglob("*.yaml") if "base:" not in p.read_text())
BATCHES = sorted(p for p in SCENARIOS.rglob("*.yaml") if "base:" in p.read_text())


def _run(prepared: Prepared, engine: str, **master: object) -> RunResult:
    scenario = prepared.scenario
    components, connections = prepared.loop.components(), prepared.loop.connections
    options: dict[str, object] = {
        "start": scenario.time.start,
        "stop": scenario.time.stop,
        "step": scenario.time.step,
        "algorithm": scenario.master.algorithm,
        "record_every": scenario.output.every,
        "divergence_limit": scenario.master.divergence_limit,
        **master,
    }
    return Master(components, connections, engine=engine, **options).run()  # type: ignore[arg-type]


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and np.array_equal(a.view(np.uint64), b.view(np.uint64))


def _assert_engines_agree(prepared: Prepared, **master: object) -> tuple[RunResult, RunResult | None]:
    python = _run(prepared, "python", **master)
    if any(isinstance(b, PythonControllerSpec) for b in prepared.loop.blocks):
        # A controller in Python runs in the Python loop only: the compiled loop says so, and why.
        with pytest.raises(CosimError, match=r"engine: native is not possible: controller is a Python component \(PythonControllerBlock\)"):
            _run(prepared, "native", **master)
        return python, None
    native = _run(prepared, "native", **master)
    assert (python.engine, native.engine) == ("python", "native")
    assert python.columns == native.columns
    assert (native.status, native.reason, native.steps, native.rows) == (python.status, python.reason, python.steps, python.rows)
    assert _same_bits(python.data, native.data), f"max |difference| {np.max(np.abs(python.data - native.data))}"
    return python, native


def _prepared(path: Path, foreign_vehicle_fmu: Path) -> Prepared:
    scenario = load_scenario(path)
    if "ForeignVehicle" in str(scenario.plant.fmu):  # the swap-in example names a file built by hand
        document = dict(scenario.document)
        document["plant"] = {**document["plant"], "fmu": str(foreign_vehicle_fmu)}
        scenario = validate(document, source=str(path), base_dir=path.parent)
    return prepare(scenario)


@pytest.mark.parametrize("path", SINGLE, ids=lambda p: str(p.relative_to(SCENARIOS)))
def test_every_scenario_gives_the_same_bits_in_both_engines(path, foreign_vehicle_fmu):
    python, _ = _assert_engines_agree(_prepared(path, foreign_vehicle_fmu))
    assert python.status == "complete"


@pytest.mark.parametrize("path", BATCHES, ids=lambda p: str(p.relative_to(SCENARIOS)))
def test_the_runs_of_every_batch_give_the_same_bits_in_both_engines(path):
    runs = load_batch(path).runs
    for run in {id(r): r for r in (runs[0], runs[-1])}.values():
        _assert_engines_agree(run.prepared)


@pytest.fixture(scope="module")
def paper_case1() -> Prepared:
    return prepare(load_scenario(SCENARIOS / "paper" / "paper-case1-odrc.yaml"))


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
@pytest.mark.parametrize("every", [1, 7])
def test_coupling_and_decimation_agree(paper_case1, algorithm, every):
    python, _ = _assert_engines_agree(paper_case1, algorithm=algorithm, record_every=every)
    assert python.rows == len(range(0, 3001, every)) + (3000 % every != 0)


def test_long_runs_cross_many_row_buffers(paper_case1):
    # 20 000 rows: the compiled loop returns every 4096 rows and resumes where it stopped.
    python, _ = _assert_engines_agree(paper_case1, stop=200.0)
    assert python.rows == 20001


@pytest.mark.parametrize("every", [1, 3])
def test_a_divergence_ends_both_at_the_same_row(zoo, every):
    # StrictStop's y = t crosses the limit 0.5 after t = 0.5; the row that crossed is the last.
    def run(engine: str) -> RunResult:
        ramp = FmuSlave(zoo["StrictStop"], name="ramp", outputs=["y"])
        master = Master([ramp], [], start=0.0, stop=1.0, step=0.01, record_every=every, divergence_limit=0.5, engine=engine)  # type: ignore[arg-type]
        return master.run()

    python, native = run("python"), run("native")
    assert native.reason == python.reason and python.reason is not None
    assert python.reason.startswith("diverged: |ramp.y| = ") and "exceeds the divergence limit 0.5" in python.reason
    assert native.rows == python.rows and _same_bits(native.data, python.data)
    assert python.data[-1, 1] > 0.5 >= python.data[:-1, 1].max()


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_the_compiled_loop_reads_each_fmu_once_per_point(zoo, algorithm):
    """The FMI calls of the compiled loop, as two CallLog FMUs (tests/fmu_zoo.py) count them in
    the rows: at every point one fmi2GetReal of each FMU, after the fmi2SetReal and fmi2DoStep of
    the step before. Gauss-Seidel reads an FMU right after its step, and that read serves the
    point too (it used to read every FMU again there: two reads of the same values)."""
    ports = ["y", "gets", "sets", "steps", "before"]

    def run(engine: str) -> RunResult:
        first = FmuSlave(zoo["CallLog"], name="a", inputs=["u"], outputs=ports)
        second = FmuSlave(zoo["CallLog"], name="b", inputs=["u"], outputs=ports)
        master = Master(
            [first, second],
            [Connection("a.y", "b.u")],
            start=0.0,
            stop=0.5,
            step=0.01,
            algorithm=algorithm,  # type: ignore[arg-type]
            input_values={"a.u": 1.0},
            engine=engine,  # type: ignore[arg-type]
        )
        return master.run()

    python, native = run("python"), run("native")
    assert native.status == python.status == "complete" and native.rows == python.rows == 51
    k = np.arange(51.0)
    for name in ("a", "b"):
        assert _same_bits(native.column(f"{name}.y"), python.column(f"{name}.y")), name
        assert np.array_equal(native.column(f"{name}.gets"), k + 1), name
        assert np.array_equal(native.column(f"{name}.sets"), k) and np.array_equal(native.column(f"{name}.steps"), k), name
        assert np.all(native.column(f"{name}.before")[1:] == 3.0), name
    # Gauss-Seidel hands b the a.y of t_k+1, Jacobi that of t_k: the coupling is what it says.
    b_y = native.column("b.y")
    assert b_y[-1] == pytest.approx(0.5 * 0.5 * (0.5 + (0.01 if algorithm == "gauss-seidel" else -0.01)), rel=1e-9)


@pytest.mark.parametrize("limit", [None, 1e6, 0.0])
def test_a_value_that_is_not_finite_ends_both_at_the_same_row(crash_fmu, limit):
    # The depth of the crash FMU turns NaN at t = 0.5 (crash mode 6): with no limit, with a limit
    # it stays below until then, and with a limit of 0 that the first row already exceeds.
    def run(engine: str) -> RunResult:
        start = {"theta0": 0.5, "crash_at": 0.5, "crash_mode": 6.0}
        plant = FmuSlave(crash_fmu, name="plant", inputs=["delta_s"], outputs=["w", "q", "theta", "z"], start_values=start)
        inputs = {"plant.delta_s": 0.0}
        return Master([plant], [], start=0.0, stop=1.0, step=0.01, divergence_limit=limit, input_values=inputs, engine=engine).run()  # type: ignore[arg-type]

    python, native = run("python"), run("native")
    assert native.reason == python.reason and native.rows == python.rows and _same_bits(native.data, python.data)
    if limit == 0.0:
        assert python.rows == 1 and python.reason.startswith("diverged: |plant.theta| = 0.5 exceeds the divergence limit 0 at t = 0.0")
    else:
        assert python.rows == 51 and python.reason == "diverged: plant.z is not finite at t = 0.5"


def test_a_failing_fmu_stops_both_with_its_own_message(zoo, wave_fmu):
    def run(engine: str) -> RunResult:
        waves = FmuSlave(wave_fmu, name="waves", outputs=["F_w"])
        fails = FmuSlave(zoo["FailsAt"], name="plant", outputs=["y"])
        return Master([waves, fails], [], start=0.0, stop=0.2, step=0.01, engine=engine).run()  # type: ignore[arg-type]

    python, native = run("python"), run("native")
    assert native.reason == python.reason == "plant (FailsAt.fmu): fmi2DoStep returned fmi2Discard: FailsAt: the valve jammed at t = 0.05"
    assert native.steps == python.steps == 5 and _same_bits(native.data, python.data)


def test_fmi3_fmus_run_in_the_compiled_loop(fmi3_paths):
    def run(engine: str) -> RunResult:
        waves = FmuSlave(fmi3_paths["WaveExosystem"], name="waves", outputs=["F_w", "xi[1]"])
        plant = FmuSlave(fmi3_paths["AuvLinear"], name="plant", inputs=["F_w"], outputs=["w", "z"])
        return Master([waves, plant], [Connection("waves.F_w", "plant.F_w")], start=0.0, stop=5.0, step=0.01, engine=engine).run()  # type: ignore[arg-type]

    python, native = run("python"), run("native")
    assert native.engine == "native" and native.status == "complete"
    assert _same_bits(native.data, python.data)


def test_auto_falls_back_to_python_and_says_why(zoo, paper_case1):
    counter = FmuSlave(zoo["Counter"], name="c", inputs=["extra", "enable"], outputs=["count"])
    result = Master([counter], [], start=0.0, stop=0.1, step=0.01).run()
    assert (
        result.engine == "python"
        and result.engine_reason == "c (Counter.fmu) has boolean and integer ports, which only the Python loop converts"
    )
    master = run_prepared(paper_case1).metadata["master"]
    assert (master["engine"], master["engine_reason"]) == ("native", "every component runs in the compiled loop")


def test_native_refuses_what_it_cannot_run():
    class Doubler:
        name, input_names, output_names, feedthrough = "d", (), ("y",), False

        def setup(self, start_time, stop_time): ...
        def bind(self, *, inputs, outputs): ...
        def read(self, time): ...
        def step(self, time, step_size): ...
        def terminate(self): ...

    with pytest.raises(CosimError, match=r"engine: native is not possible: d is a Python component \(Doubler\)"):
        Master([Doubler()], [], start=0.0, stop=0.1, step=0.01, engine="native").run()


def test_the_scenario_key_chooses_the_engine(paper_case1):
    document = dict(paper_case1.scenario.document)
    document["master"] = {**document["master"], "engine": "python"}
    scenario = validate(document, source="s.yaml", base_dir=Path("."))
    outcome = run_prepared(prepare(scenario))
    assert outcome.metadata["master"]["engine"] == "python"
    assert outcome.metadata["master"]["engine_reason"] == "asked for (engine: python)"
    document["master"]["engine"] = "compiled"
    with pytest.raises(InputError, match=r"master\.engine: expected one of auto, native, python but found 'compiled'"):
        validate(document, source="s.yaml", base_dir=Path("."))


def test_an_interrupt_keeps_the_rows_recorded_so_far(paper_case1):
    components, connections = paper_case1.loop.components(), paper_case1.loop.connections

    class CtrlC:
        """A Python component whose step at t = 1 is interrupted, as by Ctrl-C."""

        name, input_names, output_names, feedthrough = "ctrl_c", (), (), False

        def setup(self, start_time, stop_time): ...
        def bind(self, *, inputs, outputs): ...
        def read(self, time): ...
        def terminate(self): ...

        def step(self, time, step_size):
            if time >= 1.0 - 1e-9:
                raise KeyboardInterrupt

    master = Master([*components, CtrlC()], connections, start=0.0, stop=30.0, step=0.01)
    result = master.run()
    assert result.interrupted and result.status == "incomplete" and result.reason == "interrupted (Ctrl-C) after 100 steps"
    assert result.rows == 101 and result.time[-1] == pytest.approx(1.0)


def test_output_signals_choose_the_columns_in_their_order(paper_case1):
    document = dict(paper_case1.scenario.document)
    document["output"] = {**document["output"], "signals": ["z", "time", "xi_hat[2]", "delta_s"]}
    outcome = run_prepared(prepare(validate(document, source="s.yaml", base_dir=Path("."))))
    assert outcome.columns == ["time", "z", "xi_hat[2]", "delta_s"]
    full = run_prepared(paper_case1)
    assert _same_bits(outcome.result.data, full.result.data[:, [full.columns.index(c) for c in outcome.columns]])


def test_output_signals_name_only_recorded_columns(paper_case1):
    document = dict(paper_case1.scenario.document)
    document["output"] = {**document["output"], "signals": ["z", "xi_hat[3]"]}
    with pytest.raises(InputError) as caught:
        prepare(validate(document, source="s.yaml", base_dir=Path(".")))
    assert caught.value.problems == [
        "s.yaml: output.signals[1]: 'xi_hat[3]' is not recorded by this run; expected some of "
        "w, q, theta, z, delta_s, F_w, F_q, F_theta, F_z, xi[1], xi[2], xi_hat[1], xi_hat[2]"
    ]


def test_prepared_columns_match_what_the_loop_records(paper_case1):
    # Prepared.columns come from the loop's description, without building a component.
    lqr = dataclasses.replace(paper_case1.scenario, controller=dataclasses.replace(paper_case1.scenario.controller, type="lqr"))
    assert prepare(lqr).columns == ["w", "q", "theta", "z", "delta_s", "F_w", "F_q", "F_theta", "F_z", "xi[1]", "xi[2]"]
    assert run_prepared(paper_case1).columns == ["time", *paper_case1.columns]


def test_a_subclass_that_changes_a_step_takes_the_python_loop():
    from cosim.sim.gain import MatrixGain

    class Doubled(MatrixGain):
        def bind(self, *, inputs, outputs):
            product = super().bind(inputs=inputs, outputs=outputs).read

            def read(time):
                product(time)
                outputs[:] *= 2.0

            return Stepping(read, lambda time, step_size: None)

    gain = Doubled(np.array([[1.0]]), inputs=["u"], outputs=["y"], name="g")
    result = Master([gain], [], start=0.0, stop=0.1, step=0.01, input_values={"g.u": 3.0}).run()
    assert result.engine == "python" and result.engine_reason == "g (Doubled) overrides bind of MatrixGain, which only the Python loop runs"
    assert np.all(result.column("g.y") == 6.0)
    plain = Master(
        [MatrixGain(np.array([[1.0]]), inputs=["u"], outputs=["y"], name="g", offset=[0.5])],
        [],
        start=0.0,
        stop=0.1,
        step=0.01,
        input_values={"g.u": 3.0},
    ).run()
    assert plain.engine == "native" and np.all(plain.column("g.y") == 3.5)


def test_a_python_block_with_a_native_check_but_no_description_takes_the_python_loop():
    # It defines native_unsupported but not native_part: not a compiled component.
    class Half(Ramp):
        def native_unsupported(self):
            return None

    result = Master([Half()], [], start=0.0, stop=0.1, step=0.01).run()
    assert result.status == "complete" and result.engine == "python"
    assert result.engine_reason == "half is a Python component (Half); the compiled loop runs FMUs and the project's linear blocks"


def test_the_compiled_loop_and_python_share_one_table_of_codes():
    from cosim.native import library
    from cosim.native.codes import check_against, table

    reported = library().cosim_engine_codes().decode()
    assert check_against(reported) == []
    assert {entry.split("=")[0] for entry in reported.split()} <= set(table())
    # A table that disagrees is found, by name.
    assert check_against(reported.replace("phase.STEP=2", "phase.STEP=7")) == ["phase.STEP is 7 in engine.c but 2 in cosim/native/codes.py"]


class Ramp:
    """A Python block stepped through its own methods (its bind returns None)."""

    name, input_names, output_names, feedthrough = "half", (), ("y",), False

    def setup(self, start_time, stop_time):
        pass

    def bind(self, *, inputs, outputs):
        self._outputs = outputs

    def read(self, time):
        self._outputs[0] = time / 2

    def step(self, time, step_size):
        pass

    def terminate(self):
        pass


def test_an_offset_gain_gives_the_same_bits_in_both_engines():
    from cosim.sim.gain import MatrixGain

    def run(engine: str) -> RunResult:
        ramp = MatrixGain(np.array([[0.1, 0.3]]), inputs=["a", "b"], outputs=["y"], name="g", offset=[1 / 3])
        values = {"g.a": 0.7, "g.b": -2.9}
        return Master([ramp], [], start=0.0, stop=0.1, step=0.01, input_values=values, engine=engine).run()  # type: ignore[arg-type]

    python, native = run("python"), run("native")
    assert _same_bits(python.data, native.data) and python.column("g.y")[0] == 0.1 * 0.7 + 0.3 * -2.9 + 1 / 3


def _law_document(controller: dict, **top: object) -> dict:
    """A tracking loop on the nonlinear REMUS with scenarios/remus's regular wave: the fin saturates at times."""
    document = {
        "name": "law",
        "time": {"start": 0.0, "stop": 30.0, "step": 0.01},
        "plant": {"fmu": "AuvNonlinear", "parameters": {"u": 2.0}},
        "disturbance": {"G": [[0, 1], [-1, 0]], "H": [[0.11, 0], [0.08, 0], [0.13, 0], [0.15, 0]], "xi0": [1, 0]},
        "controller": {
            "type": "odrc",
            "design_model": {"model": "remus", "u": 2.0},
            "observer": {"poles": [-2, -3]},
            "fin_limit": 0.2374,
            **controller,
        },
        "reference": {"z": [[5.0, 3.0], [15.0, 3.0], [20.0, 1.0]], "interpolation": "linear"},
        "output": {"csv": "unused.csv"},
        **top,
    }
    if document["controller"]["type"] == "lqr":
        del document["controller"]["observer"]
    return document


@pytest.mark.parametrize(
    "controller, top",
    [
        ({"type": "lqr"}, {}),
        ({"anti_windup": "drop", "fin_rate_limit": 0.5}, {}),
        ({"anti_windup": "priority", "integral": {"weight": 1.0}}, {}),
        ({"anti_windup": "back_calculation", "integral": {"weight": 1.0, "anti_windup": "back_calculation"}}, {}),
        ({"bias_estimate": True}, {"reference": {"z": [[2.0, 2.0]], "prefilter": {"omega": 0.5}}}),
        ({"type": "regulator", "integral": {"weight": 0.5, "anti_windup": "conditional"}}, {}),
    ],
    ids=["lqr-ramp", "drop-rate", "priority-integral", "back-calculation", "bias-prefilter", "regulator-integral"],
)
def test_the_depth_law_and_the_schedule_give_the_same_bits_in_both_engines(tmp_path, controller, top):
    prepared = prepare(validate(_law_document(controller, **top), source="law.yaml", base_dir=tmp_path))
    assert prepared.law is not None
    python, native = _assert_engines_agree(prepared)
    assert python.status == "complete" and native is not None
    assert np.ptp(python.column("reference.z_ref")) > 0.9  # the command moved


def test_operating_point_offsets_give_the_same_bits_in_both_engines(tmp_path):
    # The plant works in absolute depth: held at 10 m (offset), told to go 2 m deeper; the loop
    # (and its record) works relative to the operating point.
    document = _law_document({"type": "lqr"}, reference={"z": [[1.0, 2.0]]})
    document["plant"] = {
        "fmu": "AuvNonlinear",
        "parameters": {"u": 2.0, "z0": 10.0},
        "map": {"z": {"name": "z", "offset": 10.0}},
    }
    document["time"]["stop"] = 20.0
    prepared = prepare(validate(document, source="offset.yaml", base_dir=tmp_path))
    python, _ = _assert_engines_agree(prepared)
    assert abs(python.column("plant.z")[-1] - 2.0) < 0.1 and abs(python.column("plant.z")[0]) < 1e-12
