"""The generic master with mock components: no FMU needed (the libcosim way of testing algorithms)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from cosim.errors import CosimError, SimulationError
from cosim.sim.master import Connection, Master


class Mock:
    """A component from lambdas: output = out(state, inputs, t); state' = update(state, inputs, t, h)."""

    def __init__(self, name, inputs=(), outputs=("y",), *, out: Callable, update: Callable | None = None, state=0.0, feedthrough=False):
        self.name, self.input_names, self.output_names = name, tuple(inputs), tuple(outputs)
        self.feedthrough = feedthrough
        self._out, self._update, self._initial = out, update, state
        self.calls: list[str] = []

    def setup(self, start, stop):
        self.state = self._initial
        self.calls.append("setup")

    def bind(self, *, inputs, outputs):
        self.inputs, self.outputs = inputs, outputs

    def read(self, t):
        self.outputs[:] = self._out(self.state, self.inputs, t)

    def step(self, t, h):
        if self._update:
            self.state = self._update(self.state, self.inputs.copy(), t, h)

    def terminate(self):
        self.calls.append("terminate")


def counter(name="a"):
    """y_k = k: a state that counts steps."""
    return Mock(name, out=lambda s, u, t: s, update=lambda s, u, t, h: s + 1)


def follower(name="b"):
    """State takes its input's value at each step: y_k+1 = u_k."""
    return Mock(name, inputs=("u",), out=lambda s, u, t: s, update=lambda s, u, t, h: u[0])


def test_jacobi_uses_values_at_t_k_and_gauss_seidel_those_already_stepped():
    for algorithm, lag in (("jacobi", 1), ("gauss-seidel", 0)):
        a, b = counter(), follower()
        result = Master([a, b], [Connection("a.y", "b.u")], start=0.0, stop=1.0, step=0.1, algorithm=algorithm).run()
        assert result.status == "complete"
        k = np.arange(11)
        assert np.array_equal(result.column("a.y"), k)
        assert np.array_equal(result.column("b.y"), np.maximum(k - lag, 0)), algorithm


def test_time_comes_from_the_step_index():
    a = Mock("a", out=lambda s, u, t: t)
    result = Master([a], [], start=0.1, stop=0.1 + 1000 * 0.001, step=0.001).run()
    assert np.array_equal(result.data[:, 0], 0.1 + np.arange(1001) * 0.001)  # not an accumulated sum
    assert np.array_equal(result.data[:, 1], result.data[:, 0])


def test_feedthrough_blocks_are_evaluated_in_dependency_order():
    a = counter()
    double = Mock("double", inputs=("u",), out=lambda s, u, t: 2 * u[0], feedthrough=True)
    plus = Mock("plus", inputs=("u",), out=lambda s, u, t: u[0] + 1, feedthrough=True)
    # plus is listed first but depends on double, which depends on a.
    result = Master([plus, double, a], [Connection("a.y", "double.u"), Connection("double.y", "plus.u")], start=0, stop=0.5, step=0.1).run()
    assert np.array_equal(result.column("plus.y"), 2 * np.arange(6) + 1)


def test_algebraic_loop_is_refused():
    f = Mock("f", inputs=("u",), out=lambda s, u, t: u[0], feedthrough=True)
    g = Mock("g", inputs=("u",), out=lambda s, u, t: u[0], feedthrough=True)
    with pytest.raises(CosimError, match="algebraic loop"):
        Master([f, g], [Connection("f.y", "g.u"), Connection("g.y", "f.u")], start=0, stop=1, step=0.1)


@pytest.mark.parametrize(
    "connections, message",
    [
        ([Connection("a.nope", "b.u")], "no output 'a.nope'"),
        ([Connection("a.y", "b.v")], "no input 'b.v'"),
        ([Connection("a.y", "b.u"), Connection("a.y", "b.u")], "connected twice"),
    ],
)
def test_bad_connections_are_refused(connections, message):
    with pytest.raises(CosimError, match=message):
        Master([counter(), follower()], connections, start=0, stop=1, step=0.1)


def test_stop_time_off_the_step_grid_is_refused():
    with pytest.raises(CosimError, match="multiple of step"):
        Master([counter()], [], start=0, stop=1.05, step=0.1)


def test_unconnected_inputs_hold_their_values_and_are_reported():
    b = follower()
    result = Master([b], [], start=0, stop=0.2, step=0.1).run()
    assert "input b.u is not connected" in result.warnings[0]
    result = Master([follower()], [], start=0, stop=0.2, step=0.1, input_values={"b.u": 3.5}).run()
    assert result.column("b.y").tolist() == [0.0, 3.5, 3.5] and not result.warnings


def test_record_every_keeps_the_last_point():
    result = Master([counter()], [], start=0, stop=1.0, step=0.1, record_every=4).run()
    assert result.column("a.y").tolist() == [0, 4, 8, 10]
    assert np.allclose(result.data[:, 0], [0, 0.4, 0.8, 1.0])


def test_divergence_stops_the_run_with_the_rows_so_far():
    grow = Mock("a", out=lambda s, u, t: s, update=lambda s, u, t, h: 10 * s, state=1.0)
    result = Master([grow], [], start=0, stop=100, step=1, divergence_limit=1e6).run()
    assert result.status == "incomplete"
    assert "exceeds the divergence limit" in result.reason and "t = 7" in result.reason
    assert result.column("a.y")[:7].tolist() == [10.0**i for i in range(7)]
    assert grow.calls == ["setup", "terminate"]


def test_a_failing_component_stops_the_run_and_everything_is_terminated():
    def fail(s, u, t, h):
        if t >= 0.3 - 1e-12:
            raise SimulationError("component b failed at t = 0.3")
        return u[0]

    a, b = counter(), Mock("b", inputs=("u",), out=lambda s, u, t: s, update=fail)
    result = Master([a, b], [Connection("a.y", "b.u")], start=0, stop=1, step=0.1).run()
    assert result.status == "incomplete" and "failed at t = 0.3" in result.reason
    assert result.steps == 3 and len(result.data) == 4  # rows t_0..t_3, the step from t_3 failed
    assert a.calls[-1] == "terminate" and b.calls[-1] == "terminate"


def test_a_component_failing_in_setup_gives_an_incomplete_result_and_terminates_the_others():
    class FailingSetup(Mock):
        def setup(self, start, stop):
            raise SimulationError("cannot instantiate b")

    a, b = counter(), FailingSetup("b", inputs=("u",), out=lambda s, u, t: s)
    result = Master([a, b], [Connection("a.y", "b.u")], start=0, stop=1, step=0.1).run()
    assert result.status == "incomplete" and result.reason == "cannot instantiate b"
    assert len(result.data) == 0 and result.steps == 0
    assert a.calls == ["setup", "terminate"]
