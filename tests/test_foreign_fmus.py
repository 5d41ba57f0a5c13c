"""FMUs we did not write, in the generic master and FMU layer: each defect found with them, closed.

The FMUs are built at test time (tests/fmu_zoo.py, PythonFMU and PythonFMU3) or are the
project's own FMUs with an archive changed; nothing of the FMI layer is mocked.
"""

from __future__ import annotations

import copy
import json
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import EXIT_BAD_INPUT, main
from cosim.errors import FMUError, InputError
from cosim.fmu.slave import FmuSlave
from cosim.plant.mapping import resolve_plant_map
from cosim.scenario import validate
from cosim.sim.master import Connection, Master
from cosim.sim.prepare import prepare

PAPER = {
    "name": "foreign",
    "time": {"stop": 1.0, "step": 0.01},
    "plant": {"fmu": "AuvLinear", "parameters": {"theta0": 5.0}},
    "disturbance": {"G": [[0, 1], [-1, 0]], "H": [[1.1, 0], [0.8, 0], [1.3, 0], [1.5, 0]], "xi0": [1, 0]},
    "controller": {"type": "odrc", "alpha": 0.5, "observer": {"poles": [-2, -3]}},
}


def write(tmp_path: Path, data: dict, name: str = "scenario.yaml") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return path


# ------------------------------------------------------------------ 1. messages reach their own slave


def test_each_instance_keeps_its_own_messages(auv_linear_fmu):
    a = FmuSlave(auv_linear_fmu, name="A", outputs=["z"])
    b = FmuSlave(auv_linear_fmu, name="B", outputs=["z"])
    a.setup(0.0, 1.0)
    b.setup(0.0, 1.0)
    try:
        with pytest.raises(
            FMUError,
            match=r"^A \(AuvLinear\.fmu\): fmi2DoStep returned fmi2Error: fmi2DoStep: expected currentCommunicationPoint = 0 but was 5\.$",
        ):
            a.do_step(5.0, 0.01)
        assert any("but was 5." in m.message for m in a.log.messages)
        assert not any("but was 5." in m.message for m in b.log.messages)
        b.do_step(0.0, 0.01)  # B is unaffected
    finally:
        a.terminate()
        b.terminate()


def test_a_failing_plant_reports_its_own_words_in_the_run(zoo, wave_fmu):
    # Two FMUs in one master: the reason must carry the failing one's message, not the other's.
    waves = FmuSlave(wave_fmu, name="waves", outputs=["F_w"])
    fails = FmuSlave(zoo["FailsAt"], name="plant", outputs=["y"])
    result = Master([waves, fails], [], start=0.0, stop=0.2, step=0.01).run()
    assert result.status == "incomplete"
    assert result.reason == "plant (FailsAt.fmu): fmi2DoStep returned fmi2Discard: FailsAt: the valve jammed at t = 0.05"
    assert result.steps == 5 and result.time[-1] == pytest.approx(0.05)


def test_no_crash_when_an_fmu_logs_after_fmpy_used_its_own_logger(auv_linear_fmu, tmp_path):
    # FMPy's simulate_fmu(logger=...) re-points its process-wide logger proxy at a callback that is
    # freed when it returns; an FMU logging through that proxy afterwards crashed Python. The
    # workbench's slaves do not use that proxy. A child process, because the failure is a crash.
    script = tmp_path / "after_fmpy.py"
    script.write_text(
        textwrap.dedent(f"""
        import fmpy
        from cosim.fmu.slave import FmuSlave
        from cosim.errors import FMUError
        first = FmuSlave({str(auv_linear_fmu)!r}, name="first", outputs=["z"])
        first.setup(0.0, 1.0)
        first.terminate()
        del first
        fmpy.simulate_fmu({str(auv_linear_fmu)!r}, stop_time=0.1, logger=lambda *args: None)
        second = FmuSlave({str(auv_linear_fmu)!r}, name="second", outputs=["z"])
        second.setup(0.0, 1.0)
        try:
            second.do_step(7.0, 0.01)
        except FMUError as error:
            print("reason:", error)
        second.terminate()
    """)
    )
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert (
        "reason: second (AuvLinear.fmu): fmi2DoStep returned fmi2Error: fmi2DoStep: expected currentCommunicationPoint = 0 but was 7."
        in done.stdout
    )


# ------------------------------------------------------------------ 2. the stop time, exactly


def test_the_last_step_ends_exactly_at_the_stop_time(zoo):
    # 29 * 0.1 + 0.1 = 3.0000000000000004: an FMU that checks its stop time refuses that step.
    strict = FmuSlave(zoo["StrictStop"], name="strict", outputs=["y"])
    result = Master([strict], [], start=0.0, stop=3.0, step=0.1).run()
    assert result.status == "complete", result.reason
    assert result.time[-1] == 3.0 and result.steps == 30
    assert result.column("strict.y")[-1] == pytest.approx(3.0, rel=1e-15)


# ------------------------------------------------------------------ 3. no default divergence limit


class Ramp:
    """A Python block whose output grows to 7.8e6, like a hydraulic crane's forces."""

    name = "ramp"
    input_names: tuple[str, ...] = ()
    output_names = ("force",)
    feedthrough = False

    def setup(self, start_time, stop_time):
        pass

    def bind(self, *, inputs, outputs):
        self._outputs = outputs

    def read(self, time):
        self._outputs[0] = 7.8e6 * time

    def step(self, time, step_size):
        pass

    def terminate(self):
        pass


def test_large_but_finite_values_do_not_stop_the_generic_master():
    result = Master([Ramp()], [], start=0.0, stop=1.0, step=0.1).run()
    assert result.status == "complete" and result.column("ramp.force")[-1] == pytest.approx(7.8e6)
    limited = Master([Ramp()], [], start=0.0, stop=1.0, step=0.1, divergence_limit=1e6).run()
    assert limited.status == "incomplete" and "exceeds the divergence limit" in limited.reason


# ------------------------------------------------------------------ 4. the tolerance reaches the FMU


def test_the_fmus_default_tolerance_and_an_override_reach_it(zoo):
    default = Master([FmuSlave(zoo["ToleranceProbe"], name="t", outputs=["tolerance_seen"])], [], start=0.0, stop=0.1, step=0.1).run()
    assert default.column("t.tolerance_seen")[-1] == 1e-7  # its DefaultExperiment tolerance
    override = FmuSlave(zoo["ToleranceProbe"], name="t", outputs=["tolerance_seen"], tolerance=1e-10)
    assert Master([override], [], start=0.0, stop=0.1, step=0.1).run().column("t.tolerance_seen")[-1] == 1e-10


def test_plant_tolerance_in_a_scenario_reaches_the_plant_slave(tmp_path):
    data = copy.deepcopy(PAPER)
    data["plant"]["tolerance"] = 1e-8
    data["disturbance"]["tolerance"] = 1e-11
    components = prepare(validate(data, source="tol.yaml", base_dir=tmp_path)).loop.components()
    by_name = {c.name: c for c in components}
    assert by_name["plant"].tolerance == 1e-8 and by_name["waves"].tolerance == 1e-11


# ------------------------------------------------------------------ 5. unconnected inputs keep their start value


def test_an_unconnected_input_keeps_its_start_value(zoo):
    reciprocal = FmuSlave(zoo["Reciprocal"], name="r", inputs=["u"], outputs=["y"])
    master = Master([reciprocal], [], start=0.0, stop=0.3, step=0.1)
    result = master.run()
    assert result.status == "complete", result.reason
    assert np.array_equal(result.column("r.y"), [0.5, 0.5, 0.5, 0.5])  # u stays 2, not 0
    assert master.warnings == ["input r.u is not connected; it keeps 2"]


# ------------------------------------------------------------------ 6. causality is checked


def test_parameters_and_outputs_are_not_accepted_as_inputs(auv_linear_fmu):
    with pytest.raises(FMUError, match=r"input 'theta0' must have causality input, but it is a parameter"):
        FmuSlave(auv_linear_fmu, name="p", inputs=["theta0"])
    with pytest.raises(FMUError, match=r"input 'z' must have causality input, but it is an output"):
        FmuSlave(auv_linear_fmu, name="p", inputs=["z"])
    with pytest.raises(
        FMUError, match=r"output 'delta_s' must have causality output, local, parameter or calculatedParameter, but it is an input"
    ):
        FmuSlave(auv_linear_fmu, name="p", outputs=["delta_s"])


# ------------------------------------------------------------------ 7. one FMU variable per contract signal


def test_two_contract_outputs_on_one_fmu_variable_are_refused(tmp_path, capsys):
    data = copy.deepcopy(PAPER)
    data["plant"]["map"] = {"theta": "z"}
    assert main(["validate", str(write(tmp_path, data))]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "plant.map: theta, z are all mapped onto the FMU variable 'z'" in err


# ------------------------------------------------------------------ 8. no binary for this platform


def _without_linux_binary(source: Path, target: Path) -> Path:
    with zipfile.ZipFile(source) as original, zipfile.ZipFile(target, "w") as copy_:
        for info in original.infolist():
            copy_.writestr(info.filename.replace("binaries/linux64/", "binaries/win64/").replace(".so", ".dll"), original.read(info))
    return target


def test_an_fmu_without_a_binary_for_this_platform_is_refused_at_validation(auv_linear_fmu, tmp_path, capsys):
    fmu = _without_linux_binary(auv_linear_fmu, tmp_path / "WindowsOnly.fmu")
    data = copy.deepcopy(PAPER)
    data["plant"]["fmu"] = str(fmu)
    path = write(tmp_path, data)
    for command in ("validate", "run"):
        assert main([command, str(path)]) == EXIT_BAD_INPUT
        err = capsys.readouterr().err
        assert "plant.fmu" in err and "no binary for this platform: expected binaries/linux64/AuvLinear.so" in err
        assert "it has binaries for win64 and C sources" in err and "Traceback" not in err
    assert not (tmp_path / "results").exists()


def test_failed_setups_leave_no_extracted_files(zoo, tmp_path, monkeypatch):
    # FMPy extracts into the system's temporary folder: point it at an empty one and count.
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    monkeypatch.setenv("TMPDIR", str(scratch))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)
    for _ in range(2):
        with pytest.raises(FMUError):
            FmuSlave(zoo["NeedsPint"], name="p", outputs=["y"]).setup(0.0, 1.0)
    failing = FmuSlave(zoo["FailsAt"], name="f", outputs=["y"])
    assert Master([failing], [], start=0.0, stop=0.2, step=0.01).run().status == "incomplete"
    assert list(scratch.iterdir()) == []


# ------------------------------------------------------------------ 9. why instantiation failed


def test_an_instantiation_failure_carries_the_fmus_reason(zoo):
    with pytest.raises(FMUError) as caught:
        FmuSlave(zoo["NeedsPint"], name="p", outputs=["y"]).setup(0.0, 1.0)
    message = str(caught.value)
    assert message.startswith("p (NeedsPint.fmu): fmi2Instantiate failed: ")
    assert "No module named 'a_module_this_machine_does_not_have'" in message and "\n" not in message


# ------------------------------------------------------------------ 10. Integer and Boolean ports


def test_integer_and_boolean_ports_are_carried_as_numbers(zoo):
    from cosim.sim.gain import MatrixGain

    counter = FmuSlave(zoo["Counter"], name="c", inputs=["extra", "enable"], outputs=["count", "even", "level"])
    doubled = MatrixGain(np.array([[2.0]]), inputs=["x"], outputs=["y"], name="g")  # a Real input fed by an Integer
    master = Master(
        [counter, doubled], [Connection("c.count", "g.x")], start=0.0, stop=0.5, step=0.1, input_values={"c.extra": 1, "c.enable": 1}
    )
    result = master.run()
    assert result.status == "complete", result.reason
    assert result.column("c.count").tolist() == [0, 2, 4, 6, 8, 10]  # Integer output
    assert result.column("c.even").tolist() == [1, 1, 1, 1, 1, 1]  # Boolean output, as 0/1
    assert result.column("c.level").tolist() == [0, 1, 2, 3, 4, 5]
    assert result.column("g.y").tolist() == [0, 4, 8, 12, 16, 20]
    disabled = Master(
        [FmuSlave(zoo["Counter"], name="c", inputs=["enable"], outputs=["count"])],
        [],
        start=0.0,
        stop=0.3,
        step=0.1,
        input_values={"c.enable": 0},
    ).run()
    assert disabled.column("c.count").tolist() == [0, 0, 0, 0]  # the Boolean input reached the FMU


def test_fmi3_integer_and_boolean_ports(zoo):
    counter = FmuSlave(zoo["Counter3"], name="c", inputs=["extra", "enable", "gain"], outputs=["count", "even", "level"])
    master = Master([counter], [], start=0.0, stop=0.3, step=0.1, input_values={"c.extra": 2})
    result = master.run()
    assert result.status == "complete", result.reason
    assert result.column("c.count").tolist() == [0, 3, 6, 9]
    assert result.column("c.even").tolist() == [1, 0, 1, 0]
    assert result.column("c.level").tolist() == [0.0, 1.5, 3.0, 4.5]  # gain keeps its start value 0.5


# ------------------------------------------------------------------ 12. smaller ones


def test_a_contract_output_on_an_integer_is_refused_with_the_right_article(zoo):
    from fmpy import read_model_description

    description = read_model_description(str(zoo["Counter"]))
    with pytest.raises(InputError, match=r"plant\.map\.theta: 'count' must be a Real output but is an Integer output"):
        resolve_plant_map(
            description, fmu_name="Counter.fmu", name_map={"theta": "count", "delta_s": "extra"}, source="x", with_disturbance=False
        )
