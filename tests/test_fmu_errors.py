"""Wrong use of the FMUs is refused with fmi2Error and a log message that says what was wrong.

FMPy raises FMICallException carrying the fmi2 function and status; the FMU's messages are
captured through the fmi2CallbackFunctions logger passed to fmi2Instantiate.
"""

from __future__ import annotations

import functools
import math
import re
from ctypes import byref
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2Error, fmi2ModelExchange
from fmu_support import LogCapture, Slave


@pytest.fixture
def open_slave(open_slave):
    """The shared factory, every slave with its log captured (for Slave.refused)."""
    return functools.partial(open_slave, log=True)


# ---------------------------------------------------------------------------- call order


def test_do_step_before_initialization(open_slave) -> None:
    s = open_slave("AuvLinear")
    s.refused("fmi2DoStep", s.fmu.doStep, 0.0, 0.01, match=r"^fmi2DoStep must not be called in state 'instantiated'\.$")
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    s.refused("fmi2DoStep", s.fmu.doStep, 0.0, 0.01, match=r"^fmi2DoStep must not be called in state 'initialization mode'\.$")


def test_initialization_calls_out_of_order(open_slave) -> None:
    s = open_slave("WaveExosystem")
    s.refused(
        "fmi2ExitInitializationMode",
        s.fmu.exitInitializationMode,
        match=r"fmi2ExitInitializationMode must not be called in state 'instantiated'",
    )
    s.refused("fmi2GetReal", s.fmu.getReal, [s.vr["F_w"]], match=r"fmi2GetReal must not be called in state 'instantiated'")
    s.initialize()
    s.refused(
        "fmi2ExitInitializationMode",
        s.fmu.exitInitializationMode,
        match=r"fmi2ExitInitializationMode must not be called in state 'step complete'",
    )
    s.refused(
        "fmi2EnterInitializationMode",
        s.fmu.enterInitializationMode,
        match=r"fmi2EnterInitializationMode must not be called in state 'step complete'",
    )
    s.refused(
        "fmi2SetupExperiment",
        s.fmu.setupExperiment,
        None,
        0.0,
        None,
        match=r"fmi2SetupExperiment must not be called in state 'step complete'",
    )
    s.fmu.doStep(0.0, 0.01)  # the refusals left the instance usable
    s.fmu.terminate()
    s.refused("fmi2DoStep", s.fmu.doStep, 0.01, 0.01, match=r"fmi2DoStep must not be called in state 'terminated'")
    s.refused("fmi2Terminate", s.fmu.terminate, match=r"fmi2Terminate must not be called in state 'terminated'")
    s.refused("fmi2SetReal", s.fmu.setReal, [s.vr["G[1,1]"]], [1.0], match=r"fmi2SetReal must not be called in state 'terminated'")
    assert s.fmu.getReal([s.vr["F_w"]]) == pytest.approx([1.1 * math.cos(0.01)], abs=1e-14)


def test_reset_returns_to_instantiated(open_slave) -> None:
    s = open_slave("AuvLinear").initialize({"theta0": 5.0})
    s.fmu.doStep(0.0, 0.1)
    s.fmu.reset()
    s.refused("fmi2DoStep", s.fmu.doStep, 0.1, 0.1, match=r"in state 'instantiated'")
    s.initialize()
    assert s.fmu.getReal([s.vr["theta"]]) == [0.0]  # start values are the defaults again


# ---------------------------------------------------------------------------- doStep arguments


def test_communication_point_that_is_not_the_current_time(open_slave) -> None:
    s = open_slave("AuvLinear").initialize()
    s.fmu.doStep(0.0, 0.01)
    s.refused("fmi2DoStep", s.fmu.doStep, 0.5, 0.01, match=r"^fmi2DoStep: expected currentCommunicationPoint = 0\.01 but was 0\.5\.$")
    s.refused("fmi2DoStep", s.fmu.doStep, 0.0, 0.01, match=r"expected currentCommunicationPoint = 0\.01 but was 0\.$")
    s.refused("fmi2DoStep", s.fmu.doStep, math.nan, 0.01, match=r"expected currentCommunicationPoint = 0\.01 but was -?nan")
    s.fmu.doStep(0.01, 0.01)  # the right time is still accepted


@pytest.mark.parametrize("h, shown", [(-0.01, r"-0\.01"), (0.0, "0"), (math.inf, "inf"), (math.nan, "-?nan")])
def test_step_size_that_is_not_positive_and_finite(open_slave, h: float, shown: str) -> None:
    s = open_slave("AuvNonlinear").initialize()
    s.refused("fmi2DoStep", s.fmu.doStep, 0.0, h, match=rf"^fmi2DoStep: expected communicationStepSize > 0 but was {shown}\.$")


def test_step_past_the_stop_time(open_slave) -> None:
    s = open_slave("AuvLinear")
    s.fmu.setupExperiment(startTime=0.0, stopTime=0.05)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    s.refused("fmi2DoStep", s.fmu.doStep, 0.0, 0.1, match=r"the step to t = 0\.1 goes past the stop time 0\.05")


def test_setup_experiment_with_stop_before_start(open_slave) -> None:
    s = open_slave("AuvLinear")
    s.refused(
        "fmi2SetupExperiment",
        s.fmu.setupExperiment,
        None,
        1.0,
        0.5,
        match=r"expected a finite startTime <= stopTime but found startTime = 1, stopTime = 0\.5",
    )


def test_divergence_is_reported_and_stops_the_instance(open_slave) -> None:
    s = open_slave("AuvLinear").initialize({"A[1,1]": 1000.0, "w0": 1.0})
    s.refused("fmi2DoStep", s.fmu.doStep, 0.0, 1.0, match=r"the state is no longer finite at t = 1; the model diverged")
    s.refused("fmi2DoStep", s.fmu.doStep, 1.0, 0.01, match=r"must not be called in state 'error'")


# ---------------------------------------------------------------------------- values


def test_integer_parameter_above_its_maximum(open_slave) -> None:
    s = open_slave("WaveExosystem")
    s.refused(
        "fmi2SetInteger", s.fmu.setInteger, [s.vr["n"]], [33], match=r"^fmi2SetInteger: variable 'n' must be in \[0, 32\], but was 33\.$"
    )
    s.refused("fmi2SetInteger", s.fmu.setInteger, [s.vr["n"]], [-1], match=r"must be in \[0, 32\], but was -1")
    s.fmu.setInteger([s.vr["n"]], [32])
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    assert s.fmu.getInteger([s.vr["n"]]) == [32]


@pytest.mark.parametrize("value, shown", [(math.nan, "-?nan"), (math.inf, "inf"), (-math.inf, "-inf")])
def test_non_finite_parameter(open_slave, value: float, shown: str) -> None:
    s = open_slave("AuvNonlinear")
    s.refused(
        "fmi2SetReal", s.fmu.setReal, [s.vr["Z_ww"]], [value], match=rf"^fmi2SetReal: variable 'Z_ww' must be finite, but was {shown}\.$"
    )
    s.initialize()
    assert s.fmu.getReal([s.vr["Z_ww"]]) == [-131.0]


def test_parameter_below_its_minimum(open_slave) -> None:
    s = open_slave("AuvNonlinear")
    s.refused(
        "fmi2SetReal",
        s.fmu.setReal,
        [s.vr["max_internal_step"]],
        [0.0],
        match=r"variable 'max_internal_step' must be in \[1e-09, inf\], but was 0\.",
    )


def test_refused_vector_set_changes_nothing(open_slave) -> None:
    s = open_slave("AuvLinear")
    s.refused("fmi2SetReal", s.fmu.setReal, [s.vr["theta0"], s.vr["z0"]], [5.0, math.nan], match=r"variable 'z0' must be finite")
    s.initialize()
    assert s.fmu.getReal([s.vr["theta0"], s.vr["theta"]]) == [0.0, 0.0]


def test_fixed_parameter_after_initialization(open_slave) -> None:
    s = open_slave("AuvLinear")
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    s.fmu.setReal([s.vr["theta0"]], [1.0])  # allowed in initialization mode
    s.fmu.exitInitializationMode()
    s.refused(
        "fmi2SetReal",
        s.fmu.setReal,
        [s.vr["theta0"]],
        [2.0],
        match=r"^fmi2SetReal: variable 'theta0' is a fixed parameter and cannot be set after initialisation\.$",
    )
    s.refused("fmi2SetReal", s.fmu.setReal, [s.vr["A[2,3]"]], [0.0], match=r"variable 'A\[2,3\]' is a fixed parameter")
    w = open_slave("WaveExosystem").initialize()
    w.refused("fmi2SetInteger", w.fmu.setInteger, [w.vr["n"]], [4], match=r"variable 'n' is a fixed parameter")
    s.fmu.setReal([s.vr["delta_s"]], [0.1])  # inputs stay settable
    assert s.fmu.getReal([s.vr["theta0"]]) == [1.0]


@pytest.mark.parametrize("name, output", [("AuvLinear", "theta"), ("AuvNonlinear", "delta_s_applied"), ("WaveExosystem", "xi[3]")])
def test_setting_an_output(open_slave, name: str, output: str) -> None:
    s = open_slave(name)
    vr = s.vr[output]
    message = rf"^fmi2SetReal: variable '{re.escape(output)}' \(value reference {vr}\) has causality 'output' and cannot be set\.$"
    s.refused("fmi2SetReal", s.fmu.setReal, [vr], [1.0], match=message)
    s.initialize()
    s.refused("fmi2SetReal", s.fmu.setReal, [vr], [1.0], match=message)


def test_unknown_value_reference(open_slave) -> None:
    s = open_slave("AuvLinear")
    n_vars = len(s.md.modelVariables)
    s.refused(
        "fmi2SetReal",
        s.fmu.setReal,
        [n_vars],
        [1.0],
        match=rf"^fmi2SetReal: unknown value reference {n_vars} for a variable of type Real\.$",
    )
    s.initialize()
    s.refused("fmi2GetReal", s.fmu.getReal, [4_000_000_000], match=r"unknown value reference 4000000000 for a variable of type Real")
    s.refused(
        "fmi2GetInteger",
        s.fmu.getInteger,
        [s.vr["theta"]],
        match=rf"unknown value reference {s.vr['theta']} for a variable of type Integer",
    )
    s.refused("fmi2GetBoolean", s.fmu.getBoolean, [0], match=r"AuvLinear has no Boolean variables \(value reference 0\)")
    s.refused("fmi2SetString", s.fmu.setString, [0], ["x"], match=r"AuvLinear has no String variables")
    w = open_slave("WaveExosystem")
    w.refused(
        "fmi2SetInteger",
        w.fmu.setInteger,
        [w.vr["G[1,1]"]],
        [1],
        match=rf"unknown value reference {w.vr['G[1,1]']} for a variable of type Integer",
    )
    w.refused("fmi2SetReal", w.fmu.setReal, [w.vr["n"]], [1.0], match=rf"unknown value reference {w.vr['n']} for a variable of type Real")


def test_singular_mass_matrix_is_refused_at_initialization(open_slave) -> None:
    s = open_slave("AuvNonlinear")
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.setReal([s.vr["m"], s.vr["Z_wdot"]], [10.0, 10.0])
    s.fmu.enterInitializationMode()
    s.refused(
        "fmi2GetReal",
        s.fmu.getReal,
        [s.vr["w"]],
        match=r"outputs cannot be computed from the start values: the mass matrix .* must be positive definite",
    )
    s.refused(
        "fmi2ExitInitializationMode",
        s.fmu.exitInitializationMode,
        match=r"^fmi2ExitInitializationMode: the mass matrix \[\[m - Z_wdot, -Z_qdot\], \[-M_wdot, Iyy - M_qdot\]\] "
        r"must be positive definite, but its diagonal is \(0, 8\.33\) and its determinant -3\.7249\.$",
    )


# ---------------------------------------------------------------------------- derivatives, states, instantiation


def test_input_derivatives_refused(open_slave) -> None:
    s = open_slave("AuvLinear").initialize()
    s.refused(
        "fmi2SetRealInputDerivatives",
        s.fmu.setRealInputDerivatives,
        [s.vr["delta_s"]],
        [2],
        [1.0],
        match=r"^fmi2SetRealInputDerivatives: expected order 1 for 'delta_s' but found 2\.$",
    )
    s.refused(
        "fmi2SetRealInputDerivatives",
        s.fmu.setRealInputDerivatives,
        [s.vr["theta0"]],
        [1],
        [1.0],
        match=r"variable 'theta0' is not an input",
    )
    s.refused(
        "fmi2SetRealInputDerivatives",
        s.fmu.setRealInputDerivatives,
        [s.vr["F_q"]],
        [1],
        [math.inf],
        match=r"the derivative of 'F_q' must be finite, but was inf",
    )
    w = open_slave("WaveExosystem").initialize()
    w.refused(
        "fmi2SetRealInputDerivatives",
        w.fmu.setRealInputDerivatives,
        [w.vr["F_w"]],
        [1],
        [1.0],
        match=r"WaveExosystem cannot interpolate inputs",
    )


def test_output_derivatives_refused(open_slave) -> None:
    w = open_slave("WaveExosystem").initialize()
    w.refused(
        "fmi2GetRealOutputDerivatives",
        w.fmu.getRealOutputDerivatives,
        [w.vr["F_w"]],
        [3],
        match=r"expected an output and an order in \[1, 2\] but found 'F_w' and order 3",
    )
    w.refused(
        "fmi2GetRealOutputDerivatives",
        w.fmu.getRealOutputDerivatives,
        [w.vr["G[1,2]"]],
        [1],
        match=r"expected an output .* but found 'G\[1,2\]' and order 1",
    )
    p = open_slave("AuvLinear").initialize()
    p.refused(
        "fmi2GetRealOutputDerivatives",
        p.fmu.getRealOutputDerivatives,
        [p.vr["z"]],
        [1],
        match=r"expected an output and an order in \[1, 0\] but found 'z' and order 1",
    )


def _serialized(slave: Slave) -> bytes:
    state = slave.fmu.getFMUstate()
    data = slave.fmu.serializeFMUstate(state)
    slave.fmu.freeFMUstate(state)
    return data


def test_serialized_state_of_another_model_is_refused(open_slave) -> None:
    linear = open_slave("AuvLinear").initialize()
    data = _serialized(linear)
    nonlinear = open_slave("AuvNonlinear").initialize()
    size = len(_serialized(nonlinear))
    assert size != len(data)
    nonlinear.refused(
        "fmi2DeSerializeFMUstate",
        nonlinear.fmu.deSerializeFMUstate,
        data,
        match=rf"^fmi2DeSerializeFMUstate: expected {size} bytes but found {len(data)}\.$",
    )
    other = open_slave("AuvLinear", "other")
    guid = re.escape(linear.md.guid)
    corrupted = bytes([data[0] ^ 0xFF]) + data[1:]
    other.refused(
        "fmi2DeSerializeFMUstate",
        other.fmu.deSerializeFMUstate,
        corrupted,
        match=rf"^fmi2DeSerializeFMUstate: the bytes are not a serialized state of AuvLinear {guid}\.$",
    )
    state = other.fmu.deSerializeFMUstate(data)  # the intact bytes are accepted
    other.fmu.setFMUstate(state)
    other.fmu.freeFMUstate(state)


def test_directional_derivatives_are_not_provided(open_slave) -> None:
    s = open_slave("AuvLinear").initialize()
    s.refused(
        "fmi2GetDirectionalDerivative",
        s.fmu.getDirectionalDerivative,
        [s.vr["w"]],
        [s.vr["delta_s"]],
        [1.0],
        match=r"not provided \(providesDirectionalDerivative = false\)",
    )


def test_instantiate_as_model_exchange_is_refused(unpacked: dict[str, Path]) -> None:
    md = read_model_description(str(unpacked["AuvLinear"]))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=str(unpacked["AuvLinear"]), modelIdentifier="AuvLinear")
    log = LogCapture()
    component = slave.fmi2Instantiate(b"me", fmi2ModelExchange, md.guid.encode(), b"", byref(log.callbacks), 0, 0)
    assert component is None
    assert log.records == [(fmi2Error, "logStatusError", "fmi2Instantiate: AuvLinear supports only fmi2CoSimulation.")]
    slave.freeLibrary()


def test_messages_with_percent_signs_are_passed_verbatim(open_slave) -> None:
    """The glue hands messages to the logger as data, never as a format: a '%' in them survives."""
    s = open_slave("AuvLinear")
    s.refused(
        "fmi2SetDebugLogging",
        s.fmu.setDebugLogging,
        True,
        ["logCalls", "100%s of %d"],
        match=r"^fmi2SetDebugLogging: unknown log category '100%s of %d' \(known: logAll, logCalls, logStatusError\)\.$",
    )


def test_debug_logging_reports_calls(open_slave) -> None:
    s = open_slave("WaveExosystem")
    s.fmu.setDebugLogging(True, ["logCalls"])
    s.initialize()
    calls = [message for status, category, message in s.log.records if category == "logCalls"]
    assert calls == ["fmi2SetupExperiment: startTime = 0", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode"]
