"""Validating large batches: designs shared by their inputs, the schema checked once per distinct
section, and the number of runs counted (and capped) before anything is expanded."""

from __future__ import annotations

import copy

import pytest
from test_batch import BASE, write_batch  # the batch tests' base scenario and batch file writer

from cosim.batch.expansion import MAX_RUNS, run_count
from cosim.batch.runs import load_batch
from cosim.batch.schema import read_batch
from cosim.errors import InputError
from cosim.scenario import validate
from cosim.scenario.schema import SCHEMA, _scenario_special, describe_errors, schema_problems
from cosim.sim.prepare import DesignCache, prepare

PHASES = {"runs": 6, "seed": 3, "draw": {"disturbance.xi0": {"phase": {"amplitude": 1.0, "omega": 1.0}}}}


def test_runs_that_differ_only_in_the_wave_phase_share_one_design(tmp_path):
    batch = load_batch(write_batch(tmp_path, {"sweep": {"controller.type": ["lqr", "odrc"]}, "monte_carlo": PHASES}))
    lqr, odrc = batch.runs[:6], batch.runs[6:]
    assert all(r.prepared.design is lqr[0].prepared.design for r in lqr)
    assert all(r.prepared.design is odrc[0].prepared.design and r.prepared.observer is odrc[0].prepared.observer for r in odrc)
    assert lqr[0].prepared.design is not odrc[0].prepared.design
    assert odrc[0].prepared.design.K_xi.any() and not lqr[0].prepared.design.K_xi.any()


def test_a_design_is_reused_only_for_the_same_inputs(tmp_path):
    designs = DesignCache()
    first = prepare(validate(copy.deepcopy(BASE), source="a.yaml", base_dir=tmp_path), designs=designs)
    same = copy.deepcopy(BASE)
    same["disturbance"]["xi0"] = [0.3, 0.7]  # not a design input
    second = prepare(validate(same, source="b.yaml", base_dir=tmp_path), designs=designs)
    # The design model, the design, the observer and the law: four, each once.
    assert second.design is first.design and second.observer is first.observer and designs.computed == 4
    other = copy.deepcopy(BASE)
    other["controller"]["alpha"] = 0.6
    third = prepare(validate(other, source="c.yaml", base_dir=tmp_path), designs=designs)
    assert third.design is not first.design and third.observer is first.observer  # the observer does not depend on alpha
    fresh = prepare(validate(copy.deepcopy(other), source="d.yaml", base_dir=tmp_path))
    assert (fresh.design.K == third.design.K).all() and (fresh.design.K_xi == third.design.K_xi).all()


def test_a_design_that_fails_fails_for_every_run_with_one_message(tmp_path):
    base = copy.deepcopy(BASE)
    base["controller"]["observer"] = {"poles": [-2, -2.0000000001]}  # too close: the placement is refused
    path = write_batch(tmp_path, {"monte_carlo": {**PHASES, "runs": 4}}, base)
    with pytest.raises(InputError) as caught:
        load_batch(path)
    assert len(caught.value.problems) == 1 and ": every run (4): controller: " in caught.value.problems[0]


@pytest.mark.parametrize(
    "change",
    [
        lambda d: d["controller"].update(alpah=0.5, type="odrcc"),
        lambda d: d["controller"].update(observer={"kalman": {"process_noise": "x"}, "polez": 1}),
        lambda d: d["time"].update(step="0.01"),
        lambda d: d.update(extra=1, output={"every": 0, "csv": 3}),
        lambda d: d["plant"].pop("fmu"),
        lambda d: d.update(disturbance={"G": [[0, "a"]], "depth": -1}),
    ],
)
def test_the_section_by_section_schema_check_says_what_the_whole_schema_says(change):
    data = copy.deepcopy(BASE)
    change(data)
    expected = describe_errors(data, SCHEMA, special=_scenario_special)
    assert expected and schema_problems(data) == expected
    assert schema_problems(copy.deepcopy(data)) == expected  # remembered, the same


def test_the_number_of_runs_is_counted_without_expanding():
    data = {
        "cases": {"a": {}, "b": {}},
        "sweep": {"controller.alpha": [0.1, 0.2, 0.3]},
        "zip": {"controller.R[0][0]": [1, 2]},
        "monte_carlo": {"runs": 10**7, "seed": 1, "draw": {}},
    }
    assert run_count(data) == (12 * 10**7, ["cases 2", "sweep.controller.alpha 3", "zip 2", "monte_carlo.runs 10,000,000"])


def test_a_batch_of_ten_million_runs_is_refused_before_anything_is_drawn(tmp_path):
    path = write_batch(tmp_path, {"monte_carlo": {**PHASES, "runs": 10**7}})
    with pytest.raises(InputError) as caught:
        read_batch(path)
    assert caught.value.problems == [
        f"{path}: the batch expands to 10,000,000 runs (monte_carlo.runs 10,000,000), more than the limit of {MAX_RUNS:,} runs "
        "per batch; split it into several batch files (each with its own output.dir)"
    ]
