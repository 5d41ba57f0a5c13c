"""Size before allocation: the rows and columns of a result are known, and checked, before it runs."""

from __future__ import annotations

import copy
import re

import pytest

from cosim.errors import InputError
from cosim.scenario import validate
from cosim.sim.closed_loop import run_prepared
from cosim.sim.prepare import prepare
from cosim.sim.result_size import MAX_RESULT_VALUES, recorded_rows, size_problem

WAVES = {"G": [[0, 1], [-1, 0]], "H": [[1.1, 0], [0.8, 0], [1.3, 0], [1.5, 0]], "xi0": [1, 0]}
BASE = {"name": "size", "time": {"stop": 0.1, "step": 0.01}, "plant": {"fmu": "AuvLinear", "parameters": {"theta0": 0.1}}}
SEA = {"spectrum": {"type": "jonswap", "Hs": 1.0, "Tp": 8.0, "components": 3, "omega": [0.4, 2.0], "gains": [1, 1, 1, 1], "seed": 1}}


def scenario(tmp_path, **sections):
    data = copy.deepcopy(BASE)
    data.update(copy.deepcopy(sections))
    return validate(data, source="size.yaml", base_dir=tmp_path)


KINDS = {
    "open loop, no waves": {"controller": {"type": "none"}},
    "open loop, waves": {"controller": {"type": "none"}, "disturbance": WAVES},
    "lqr, no waves": {"controller": {"type": "lqr"}},
    "lqr, waves": {"controller": {"type": "lqr"}, "disturbance": WAVES},
    "odrc, observer": {"controller": {"type": "odrc", "observer": {"poles": [-2, -3]}}, "disturbance": WAVES},
    "odrc, ideal": {"controller": {"type": "odrc", "observer": "ideal"}, "disturbance": WAVES},
    "regulator, kalman, sea state": {"controller": {"type": "regulator", "observer": {"kalman": {}}}, "disturbance": SEA},
    "odrc designed for another sea": {
        "controller": {"type": "odrc", "observer": {"kalman": {}}, "design_disturbance": SEA},
        "disturbance": WAVES,
    },
}


@pytest.mark.parametrize("kind", KINDS)
def test_the_column_count_is_what_a_run_records(tmp_path, kind):
    prepared = prepare(scenario(tmp_path, **KINDS[kind]))
    outcome = run_prepared(prepared)
    assert outcome.result.status == "complete"
    assert len(prepared.written_columns) == len(outcome.columns) == outcome.result.data.shape[1]


@pytest.mark.parametrize("every", [1, 2, 3, 7, 10, 11])
def test_the_row_count_is_what_a_run_records(tmp_path, every):
    prepared = prepare(scenario(tmp_path, controller={"type": "lqr"}, output={"every": every}))
    assert recorded_rows(10, every) == len(run_prepared(prepared).result.data)


def test_a_billion_steps_are_refused_with_the_numbers_and_an_every_that_fits(tmp_path):
    with pytest.raises(InputError) as caught:
        prepare(scenario(tmp_path, time={"stop": 1e7, "step": 0.01}, controller={"type": "lqr"}))
    (message,) = caught.value.problems
    assert message.startswith(
        "size.yaml: output: the result would hold 1,000,000,001 rows (1,000,000,000 steps, output.every 1) x 6 columns"
    )
    assert "48 GB in memory" in message
    every = int(re.search(r"output\.every: (\d+) or more", message).group(1))
    # The advice is right: that every fits, one less does not.
    assert size_problem(steps=10**9, every=every, columns=6) is None
    assert size_problem(steps=10**9, every=every - 1, columns=6) is not None
    prepare(scenario(tmp_path, time={"stop": 1e7, "step": 0.01}, controller={"type": "lqr"}, output={"every": every}))


def test_the_limit_itself_is_allowed():
    assert size_problem(steps=MAX_RESULT_VALUES // 10 - 1, every=1, columns=10) is None
    assert size_problem(steps=MAX_RESULT_VALUES // 10, every=1, columns=10) is not None


def test_a_stop_time_of_1e308_is_refused_by_the_time_grid(tmp_path):
    with pytest.raises(
        InputError, match=r"time: expected a finite number of steps, found \(stop - start\) / step = \(1e\+308 - 0.0\) / 0.01 = inf"
    ):
        scenario(tmp_path, time={"stop": 1e308, "step": 0.01})
