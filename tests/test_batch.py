"""Batch runs: expansion rules, errors naming the batch file, executors, crash isolation, resume."""

from __future__ import annotations

import copy
import json
import math
import re
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml

from cosim.batch.executors import RunRecord
from cosim.batch.executors.local import LocalPool
from cosim.batch.expansion import expand
from cosim.batch.keys import format_key, parse_key
from cosim.batch.loop import run_batch
from cosim.batch.monte_carlo import draw_samples
from cosim.batch.runs import load_batch
from cosim.batch.schema import read_batch
from cosim.cli import EXIT_BAD_INPUT, EXIT_RUN_FAILED, main
from cosim.errors import InputError
from cosim.post.metrics import HEADLINE_METRICS, headline_metrics
from cosim.sim.result_files import load_result, read_csv

BASE = {
    "name": "case1",
    "time": {"start": 0.0, "stop": 2.0, "step": 0.01},
    "plant": {"fmu": "AuvLinear", "parameters": {"theta0": 5.0}},
    "disturbance": {"G": [[0, 1], [-1, 0]], "H": [[1.1, 0], [0.8, 0], [1.3, 0], [1.5, 0]], "xi0": [1, 0]},
    "controller": {"type": "odrc", "alpha": 0.5, "observer": {"poles": [-2, -3]}},
}


def write_batch(tmp_path: Path, batch: dict, base: dict | None = None) -> Path:
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base or BASE))
    path = tmp_path / "batch.yaml"
    path.write_text(yaml.safe_dump({"base": "base.yaml", "output": {"dir": "out"}, **batch}, sort_keys=False))
    return path


def names(runs) -> list[str]:
    return [r.name for r in runs]


# ------------------------------------------------------------------------------- expansion


def test_sweep_is_the_cartesian_product_with_the_last_key_fastest():
    runs = expand({"sweep": {"controller.type": ["lqr", "odrc"], "controller.alpha": [0.3, 0.6, 0.9]}}, base_name="b")
    assert names(runs) == [f"b_type={t}_alpha={a}" for t in ("lqr", "odrc") for a in (0.3, 0.6, 0.9)]
    assert [dict(r.overrides)["controller.alpha"] for r in runs] == [0.3, 0.6, 0.9] * 2
    assert [r.index for r in runs] == list(range(6))


def test_zip_cases_and_monte_carlo_nest_in_that_order():
    data = {
        "cases": {"calm": {"disturbance.xi0": [0.5, 0]}, "rough": {"disturbance.xi0": [2, 0]}},
        "sweep": {"controller.alpha": [0.3, 0.6]},
        "zip": {"controller.Q[3][3]": [1, 10, 100], "controller.R[0][0]": [1, 0.1, 0.01]},
        "monte_carlo": {"runs": 2, "seed": 1, "draw": {"disturbance.spectrum.seed": {"integers": [0, 10]}}},
    }
    runs = expand(data, base_name="b")
    assert len(runs) == 2 * 2 * 3 * 2
    assert runs[0].name == "b_calm_alpha=0.3_Q[3][3]=1_R[0][0]=1_mc0"
    assert runs[1].name.endswith("_mc1") and runs[1].case == "calm"
    assert runs[2].name == "b_calm_alpha=0.3_Q[3][3]=10_R[0][0]=0.1_mc0"
    assert runs[12].case == "rough"
    # Application order: set, case, sweep, zip, draws.
    assert [k for k, _ in runs[0].overrides] == [
        "disturbance.xi0",
        "controller.alpha",
        "controller.Q[3][3]",
        "controller.R[0][0]",
        "disturbance.spectrum.seed",
    ]
    assert runs[0].parameters == [
        "controller.alpha",
        "controller.Q[3][3]",
        "controller.R[0][0]",
        "disturbance.xi0",
        "disturbance.spectrum.seed",
        "monte_carlo.sample",
    ]


def test_matrix_values_are_named_by_position():
    runs = expand({"sweep": {"disturbance.G": [[[0, 1], [-0.25, 0]], [[0, 1], [-4, 0]]]}}, base_name="b")
    assert names(runs) == ["b_G@1", "b_G@2"]


def test_zip_lists_of_different_lengths_are_refused(tmp_path):
    path = write_batch(tmp_path, {"zip": {"controller.alpha": [0.1, 0.2, 0.3], "disturbance.xi0[0]": [1, 2]}})
    with pytest.raises(
        InputError,
        match=r"batch\.yaml: zip: expected lists of equal length, found "
        r"controller\.alpha has 3, disturbance\.xi0\[0\] has 2",
    ):
        read_batch(path)


def test_monte_carlo_draws_are_reproducible_and_common_to_all_points():
    mc = {
        "runs": 20,
        "seed": 7,
        "draw": {
            "disturbance.xi0": {"phase": {"amplitude": 2.0, "omega": 0.5}},
            "controller.alpha": {"uniform": [0.2, 0.4]},
            "plant.parameters.theta0": {"normal": [5.0, 0.1]},
            "controller.type": {"choice": ["lqr", "odrc"]},
            "disturbance.spectrum.seed": {"integers": [0, 1000000]},
        },
    }
    first, again = list(draw_samples(mc)), list(draw_samples(copy.deepcopy(mc)))
    assert first == again
    other = list(draw_samples({**mc, "seed": 8}))
    assert all(a[k] != b[k] for a, b in zip(first, other) for k in ("controller.alpha", "disturbance.xi0"))
    # Draw i depends on (seed, key, i) only: more runs keep the first draws, a new key keeps the others.
    longer = list(draw_samples({**mc, "runs": 30}))
    assert longer[:20] == first
    fewer_keys = list(draw_samples({**mc, "draw": {"controller.alpha": mc["draw"]["controller.alpha"]}}))
    assert [d["controller.alpha"] for d in fewer_keys] == [d["controller.alpha"] for d in first]
    for d in first:
        v, dv = d["disturbance.xi0"]  # v = L cos eps, v' = L w sin eps: on an ellipse
        assert (v / 2.0) ** 2 + (dv / (2.0 * 0.5)) ** 2 == pytest.approx(1.0, rel=1e-12)
        assert 0.2 <= d["controller.alpha"] <= 0.4
        assert d["controller.type"] in ("lqr", "odrc")
        assert isinstance(d["disturbance.spectrum.seed"], int) and 0 <= d["disturbance.spectrum.seed"] < 1000000
    phases = np.array([math.atan2(d["disturbance.xi0"][1] / 0.5, d["disturbance.xi0"][0]) for d in first])
    assert phases.std() > 1.0  # spread over the circle, not one phase
    # Every sweep point meets the same draws (paired comparison).
    runs = expand({"sweep": {"controller.type": ["lqr", "odrc"]}, "monte_carlo": mc}, base_name="b")
    assert [dict(r.overrides)["disturbance.xi0"] for r in runs[:20]] == [dict(r.overrides)["disturbance.xi0"] for r in runs[20:]]


@pytest.mark.parametrize(
    "key, path",
    [
        ("controller.alpha", ["controller", "alpha"]),
        ("controller.Q[3][3]", ["controller", "Q", 3, 3]),
        ("disturbance.xi0[1]", ["disturbance", "xi0", 1]),
        ("plant.parameters.A[2,1]", ["plant", "parameters", "A[2,1]"]),
        ('plant.parameters."body.mass"', ["plant", "parameters", "body.mass"]),
    ],
)
def test_dotted_keys_index_into_lists_and_name_fmu_variables(key, path):
    assert parse_key(key) == path
    assert format_key(path) == key


@pytest.mark.parametrize("key", ["controller..alpha", "controller.Q[x]", "controller.Q[3]x", ""])
def test_malformed_dotted_keys_are_refused(key):
    with pytest.raises(ValueError, match="not a dotted key"):
        parse_key(key)


# --------------------------------------------------------------------- validation (no runs)


def test_indexed_keys_reach_defaults_the_base_leaves_out(tmp_path, fmu_paths):
    path = write_batch(tmp_path, {"sweep": {"controller.Q[3][3]": [1.0, 10.0]}, "set": {"disturbance.xi0[1]": 0.25}})
    batch = load_batch(path)
    Q = np.array(batch.runs[1].scenario["controller"]["Q"])
    expected = np.eye(4)
    expected[3, 3] = 10.0
    assert np.array_equal(Q, expected)  # the base has no Q: the default I4 was filled in first
    assert batch.runs[0].scenario["disturbance"]["xi0"] == [1, 0.25]
    assert batch.runs[1].csv == (tmp_path / "out" / "case1_Q[3][3]=10.0.csv").resolve()
    assert batch.runs[1].scenario["output"]["csv"] == str(batch.runs[1].csv)
    assert len({r.run_id for r in batch.runs}) == 2
    assert not (tmp_path / "out").exists()  # loading writes nothing


def test_run_ids_are_stable_and_ignore_the_output_directory(tmp_path, fmu_paths):
    path = write_batch(tmp_path, {"sweep": {"controller.alpha": [0.3, 0.6]}})
    ids = [r.run_id for r in load_batch(path).runs]
    assert ids == [r.run_id for r in load_batch(path).runs]
    data = yaml.safe_load(path.read_text())
    path.write_text(yaml.safe_dump({**data, "output": {"dir": "elsewhere"}}))
    assert [r.run_id for r in load_batch(path).runs] == ids
    path.write_text(yaml.safe_dump({**data, "set": {"time.stop": 3.0}}))
    assert not set(ids) & {r.run_id for r in load_batch(path).runs}


def test_lqr_runs_of_an_odrc_base_drop_the_observer(tmp_path, fmu_paths):
    batch = load_batch(write_batch(tmp_path, {"sweep": {"controller.type": ["lqr", "odrc"]}}))
    assert "observer" not in batch.runs[0].scenario["controller"]
    assert batch.runs[1].scenario["controller"]["observer"] == {"poles": [-2, -3]}


@pytest.mark.parametrize(
    "batch, message",
    [
        (
            {"sweep": {"controller.alpah": [0.3]}},
            r"batch\.yaml: sweep: controller\.alpah: unknown scenario key 'alpah' under controller "
            r"\(closest: controller\.alpha",
        ),
        ({"sweep": {"controller.alpha[0]": [0.3]}}, r"batch\.yaml: sweep: controller\.alpha\[0\]: controller\.alpha is not a list"),
        ({"sweep": {"controller.alpha": 0.3}}, r"batch\.yaml: sweep\.controller\.alpha: expected a list of values but found 0\.3"),
        ({"swep": {"controller.alpha": [0.3]}}, r"batch\.yaml: swep: unknown key \(closest: sweep\)"),
        (
            {"monte_carlo": {"runs": 3, "seed": 1, "draw": {"controller.alpha": {"uniform": [1.0]}}}},
            r"batch\.yaml: monte_carlo\.draw\.controller\.alpha\.uniform: expected \[a, b\]",
        ),
        (
            {"monte_carlo": {"runs": 3, "seed": 1, "draw": {"controller.alpha": {"gauss": [1.0, 2.0]}}}},
            r"monte_carlo\.draw\.controller\.alpha\.gauss: unknown key; expected one of uniform, normal, integers, choice, phase",
        ),
        ({"monte_carlo": {"runs": 3, "draw": {"controller.alpha": {"uniform": [0, 1]}}}}, r"monte_carlo\.seed: required key is missing"),
        (
            {"sweep": {"controller.alpha": [0.3]}, "zip": {"controller.alpha": [0.3]}},
            r"zip: controller\.alpha: also given under sweep; give each key in one place",
        ),
        ({"cases": {"bad name": {"controller.alpha": 0.3}}}, r"cases: case name 'bad name' must match"),
        (
            {"sweep": {"controller.Q[4][4]": [1.0]}},
            r"batch\.yaml: run case1_Q\[4\]\[4\]=1\.0: controller\.Q\[4\]\[4\]: index \[4\] out of range: controller\.Q has 4 entries",
        ),
    ],
)
def test_bad_batch_keys_name_the_file_and_key(tmp_path, batch, message):
    with pytest.raises(InputError, match=message):
        load_batch(write_batch(tmp_path, batch))


def test_every_problem_of_every_run_is_reported_at_once(tmp_path, fmu_paths):
    path = write_batch(
        tmp_path,
        {
            "sweep": {"controller.alpha": [-1.0, 0.5, -2.0], "controller.observer.poles": [[-2, -3], [-2]]},
        },
    )
    with pytest.raises(InputError) as caught:
        load_batch(path)
    problems = caught.value.problems
    # Each message once, with the runs it concerns (alpha < 0: two runs each; one pole: three runs).
    assert problems == [
        f"{path}: runs case1_alpha=-1.0_poles@1, case1_alpha=-1.0_poles@2: controller.alpha: -1.0 is less than the minimum of 0",
        f"{path}: runs case1_alpha=-1.0_poles@2, case1_alpha=0.5_poles@2, case1_alpha=-2.0_poles@2: "
        "controller.observer.poles: expected 2 poles (one per exosystem state) but found 1",
        f"{path}: runs case1_alpha=-2.0_poles@1, case1_alpha=-2.0_poles@2: controller.alpha: -2.0 is less than the minimum of 0",
    ]
    assert not (tmp_path / "out").exists()


def test_dry_run_lists_the_runs_and_runs_nothing(tmp_path, capsys):
    path = write_batch(tmp_path, {"cases": {"calm": {"disturbance.xi0": [0.5, 0]}}, "sweep": {"controller.alpha": [0.3, 0.6]}})
    assert main(["batch", str(path), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert f"{path}: 2 runs valid" in out
    assert "case1_calm_alpha=0.3" in out and "case1_calm_alpha=0.6" in out
    assert not (tmp_path / "out").exists()


def test_a_missing_base_is_named(tmp_path):
    path = write_batch(tmp_path, {})
    (tmp_path / "base.yaml").unlink()
    with pytest.raises(InputError, match=rf"{path}: base: scenario file not found: .*base\.yaml"):
        load_batch(path)


def test_cli_bad_batch_exits_2_with_one_message_and_keeps_earlier_results(tmp_path, capsys):
    path = write_batch(tmp_path, {"sweep": {"controller.alpha": [0.5, -1.0]}})
    earlier = tmp_path / "out" / "summary.csv"
    earlier.parent.mkdir()
    earlier.write_text("earlier results\n")
    assert main(["batch", str(path)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert f"{path}: run case1_alpha=-1.0: controller.alpha" in err and "Traceback" not in err
    assert earlier.read_text() == "earlier results\n"


# -------------------------------------------------------------------------------- running


def test_a_batch_writes_runs_and_a_summary_of_headline_metrics(tmp_path, capsys):
    path = write_batch(tmp_path, {"sweep": {"controller.type": ["lqr", "odrc"], "controller.alpha": [0.3, 0.6]}})
    assert main(["batch", str(path), "--workers", "2", "--quiet"]) == 0
    captured = capsys.readouterr()
    assert "4 runs: 4 complete (4 run, 0 skipped)" in captured.out
    assert captured.err.count("complete in") == 4 and "eta" in captured.err  # plain lines, no bar
    summary = read_csv(tmp_path / "out" / "summary.csv")
    assert list(summary.columns) == [
        "run_id",
        "name",
        "status",
        "error",
        "wall_time_s",
        "csv",
        "controller.type",
        "controller.alpha",
        *HEADLINE_METRICS,
    ]
    assert list(summary["controller.type"]) == ["lqr", "lqr", "odrc", "odrc"]
    assert (summary["status"] == "complete").all() and (summary["wall_time_s"] > 0).all()
    for _, row in summary.iterrows():
        result = load_result(tmp_path / "out" / row["csv"])
        assert result.metadata["batch"]["run_id"] == row["run_id"]
        assert result.metadata["scenario"]["name"] == row["name"]
        expected = headline_metrics(result)  # from the CSV on disk, independently of the batch
        for key in ("iae_z", "rms_z", "max_abs_z", "max_abs_theta", "rms_delta_s", "rms_delta_s_rate", "cost_weighted"):
            assert row[key] == pytest.approx(expected[key], rel=1e-12), key
    assert list(summary["controller.alpha"]) == [0.3, 0.6, 0.3, 0.6]
    # The report reads the same table: fixed columns, dotted parameters, numeric metrics.
    from cosim.post import batch_summary as report

    assert report.swept_parameters(summary) == ["controller.type", "controller.alpha"]
    assert report.metric_columns(summary, ["controller.type", "controller.alpha"]) == list(HEADLINE_METRICS)
    assert [load_result(tmp_path / "out" / c).metadata["design"]["alpha"] for c in summary["csv"]] == [0.3, 0.6, 0.3, 0.6]


@pytest.fixture(scope="module")
def dask_local(tmp_path_factory):
    """A Dask LocalCluster of 2 workers whose FMU cache is their own, shared by the Dask tests."""
    pytest.importorskip("distributed")
    from cosim.batch.executors.dask import DaskExecutor

    worker_cache = tmp_path_factory.mktemp("worker-cache")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("COSIM_WORKER_FMU_CACHE", str(worker_cache))  # read when the workers start
        with DaskExecutor(local_workers=2) as dask:
            dask.worker_cache = worker_cache
            yield dask


def test_local_pool_and_dask_give_identical_csv_bytes(tmp_path, dask_local):

    path = write_batch(
        tmp_path,
        {"sweep": {"controller.type": ["lqr", "odrc"]}, "zip": {"controller.alpha": [0.2, 0.7]}, "set": {"disturbance.xi0": [0.5, 0.5]}},
    )
    batch = load_batch(path)
    local_dir, dask_dir = tmp_path / "local", tmp_path / "dask"
    with LocalPool(workers=2) as pool:
        run_batch(_moved(batch, local_dir), pool)
    outcome = run_batch(_moved(batch, dask_dir), dask_local)
    assert outcome.counts == {"complete": 4}
    for run in batch.runs:
        local_csv, dask_csv = local_dir / run.csv.name, dask_dir / run.csv.name
        assert local_csv.read_bytes() == dask_csv.read_bytes()
        meta = json.loads(dask_csv.with_suffix(".json").read_text())
        assert meta["fmus"]["plant"]["path"] == str(run.prepared.plant.path)  # not the worker's cache
        sha = meta["fmus"]["plant"]["sha256"]
        assert (dask_local.worker_cache / sha / "AuvLinear.fmu").read_bytes() == run.prepared.plant.path.read_bytes()


CONTROLLER_FILE = """
def make(context, k=(0.5, 1.0, -3.0, 1.0)):
    class Law:
        def step(self, t, x, F, ref):
            return -sum(a * b for a, b in zip(k, x))

    return Law()
"""


def test_controller_files_and_fmus_travel_to_dask_workers_by_content(tmp_path, dask_local, zoo, monkeypatch):
    # A Python controller's factory file and a controller FMU, both gone from the client's disk
    # once the client has read them to send: the workers run them from the bytes they received.
    import shutil

    (tmp_path / "ctl.py").write_text(CONTROLLER_FILE)
    shutil.copy(zoo["DepthPd"], tmp_path / "pd.fmu")
    base = copy.deepcopy(BASE)
    base["disturbance"] = None
    base["controller"] = {"type": "python", "factory": "ctl.py:make"}
    pd = {
        "type": "fmu",
        "fmu": "pd.fmu",
        "map": {"delta_s": "stern", "z": "depth", "theta": {"name": "pitch_deg", "unit": "deg"}, "q": "pitch_rate"},
    }
    path = write_batch(tmp_path, {"cases": {"python": {}, "fmu": {"controller": pd}}}, base)
    batch = load_batch(path)
    with LocalPool(workers=1) as pool:
        expected = run_batch(_moved(batch, tmp_path / "local"), pool)
    assert expected.counts == {"complete": 2}
    read = dask_local._fmu_refs

    def read_then_remove(tasks):
        sent = read(tasks)
        (tmp_path / "ctl.py").unlink()
        (tmp_path / "pd.fmu").unlink()
        return sent

    monkeypatch.setattr(dask_local, "_fmu_refs", read_then_remove)
    outcome = run_batch(_moved(batch, tmp_path / "dask"), dask_local)
    assert outcome.counts == {"complete": 2}
    for run in batch.runs:
        local_csv, dask_csv = tmp_path / "local" / run.csv.name, tmp_path / "dask" / run.csv.name
        assert local_csv.read_bytes() == dask_csv.read_bytes()
        record = json.loads(dask_csv.with_suffix(".json").read_text())["controller"]
        client = record.get("file") or record.get("fmu")
        assert client == str(tmp_path / ("ctl.py" if record["type"] == "python" else "pd.fmu"))  # the client's path, not the worker's
        assert (dask_local.worker_cache / record["sha256"]).is_dir()


def test_an_existing_scheduler_is_used_by_address(tmp_path, dask_local):
    from cosim.batch.executors.dask import DaskExecutor

    path = write_batch(tmp_path, {"sweep": {"controller.alpha": [0.3, 0.6]}})
    address = dask_local.client.scheduler.address
    with DaskExecutor(scheduler=address) as dask:
        assert dask.describe() == f"Dask {address}, 2 workers"
        outcome = run_batch(load_batch(path), dask)
    assert outcome.ok and outcome.executed == 2


def test_a_dask_worker_address_is_refused_as_no_scheduler(dask_local):
    from cosim.batch.executors.dask import DaskExecutor

    worker = next(iter(dask_local.client.scheduler_info()["workers"]))
    expected = re.escape(f"--scheduler {worker}: the server there is a Dask Worker, not a scheduler")
    with pytest.raises(InputError, match=expected), DaskExecutor(scheduler=worker, connect_timeout=5.0):
        pass


def test_a_run_past_its_time_limit_on_dask_keeps_its_rows(tmp_path, dask_local):
    base = copy.deepcopy(BASE)
    base["output"] = {"every": 1000}
    # 10^8 steps: 20 s even natively; 5 s is time enough for the short run on a busy machine.
    path = write_batch(tmp_path, {"timeout": 5, "sweep": {"time.stop": [1.0, 1e6]}}, base)
    outcome = run_batch(load_batch(path), dask_local)
    summary = read_csv(tmp_path / "out" / "summary.csv", keep_default_na=False)
    assert list(summary["status"]) == ["complete", "incomplete"] and outcome.counts == {"complete": 1, "incomplete": 1}
    assert summary["error"][1] == "stopped at the time limit of 5 s per run (timeout)"
    rows = read_csv(tmp_path / "out" / summary["csv"][1])
    assert len(rows) > 2 and rows["time"].iloc[-1] < 1e6


def _moved(batch, directory: Path):
    """The same batch writing into another directory (run ids unchanged)."""
    import dataclasses

    runs = [dataclasses.replace(r, csv=directory / r.csv.name) for r in batch.runs]
    return dataclasses.replace(batch, output_dir=directory, runs=runs)


def test_a_crashing_fmu_fails_only_its_own_run(tmp_path, crash_fmu, capsys, monkeypatch):
    scratch = tmp_path / "tmp"  # the temporary folder of the batch and its workers
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    base = copy.deepcopy(BASE)
    base["plant"]["fmu"] = str(crash_fmu)
    path = write_batch(
        tmp_path,
        {"zip": {"plant.parameters.crash_at": [-1.0, 0.5, -1.0, 1.0, -1.0], "plant.parameters.crash_mode": [1.0, 1.0, 1.0, 2.0, 1.0]}},
        base,
    )
    assert main(["batch", str(path), "--workers", "2", "--quiet"]) == EXIT_RUN_FAILED
    summary = read_csv(tmp_path / "out" / "summary.csv", keep_default_na=False)
    assert list(summary["status"]) == ["complete", "failed", "complete", "failed", "complete"]
    assert summary["error"][1] == "worker process died (signal SIGABRT)"
    assert summary["error"][3] == "worker process died (signal SIGSEGV)"
    assert all((tmp_path / "out" / c).is_file() for c in summary["csv"][[0, 2, 4]])
    assert list(summary["csv"][[1, 3]]) == ["", ""]
    assert "failed: case1_crash_at=0.5_crash_mode=1.0: worker process died (signal SIGABRT)" in capsys.readouterr().err
    # Workers extract each FMU once for all their runs; what the crashed ones left is removed.
    # (pymp-* is multiprocessing's own folder for the forkserver's socket, removed at exit.)
    assert [p for p in scratch.iterdir() if not p.name.startswith("pymp-")] == []
    assert not list((tmp_path / "out").glob(".*.partial"))


def test_a_crashing_fmu_fails_only_its_own_run_on_dask(tmp_path, crash_fmu, dask_local):
    base = copy.deepcopy(BASE)
    base["plant"]["fmu"] = str(crash_fmu)
    path = write_batch(tmp_path, {"zip": {"plant.parameters.crash_at": [-1.0, 0.5, -1.0, -1.0, -1.0]}}, base)
    outcome = run_batch(load_batch(path), dask_local)
    summary = read_csv(tmp_path / "out" / "summary.csv", keep_default_na=False)
    assert list(summary["status"]) == ["complete", "failed", "complete", "complete", "complete"], list(summary["error"])
    assert summary["error"][1] == "worker process died (signal SIGABRT)"
    assert outcome.counts == {"complete": 4, "failed": 1}


def test_a_crashing_run_on_an_existing_cluster_fails_once_with_its_signal(tmp_path, crash_fmu, dask_local):
    from cosim.batch.executors.dask import DaskExecutor

    base = copy.deepcopy(BASE)
    base["plant"]["fmu"] = str(crash_fmu)
    path = write_batch(tmp_path, {"zip": {"plant.parameters.crash_at": [0.5, -1.0], "plant.parameters.crash_mode": [2.0, 1.0]}}, base)
    workers = set(dask_local.client.scheduler_info()["workers"])
    with DaskExecutor(scheduler=dask_local.client.scheduler.address) as dask:
        outcome = run_batch(load_batch(path), dask)
    summary = read_csv(tmp_path / "out" / "summary.csv", keep_default_na=False)
    assert list(summary["status"]) == ["failed", "complete"]
    assert summary["error"][0] == "worker process died (signal SIGSEGV)"
    # The crash killed the run's own process, not a Dask worker: nothing for the scheduler to retry.
    assert set(dask_local.client.scheduler_info()["workers"]) == workers and outcome.executed == 2


def test_rerun_skips_complete_runs_and_redoes_the_rest(tmp_path):
    path = write_batch(tmp_path, {"sweep": {"controller.alpha": [0.2, 0.4, 0.6, 0.8]}})
    batch = load_batch(path)
    with LocalPool(workers=2) as pool:
        first = run_batch(batch, pool)
    assert first.executed == 4 and first.skipped == 0
    out = tmp_path / "out"
    csvs = [r.csv for r in batch.runs]
    before = {c: (c.stat().st_mtime_ns, c.read_bytes()) for c in csvs}
    csvs[1].with_suffix(".json").unlink()  # as if killed between writing the CSV and the JSON
    meta = json.loads(csvs[2].with_suffix(".json").read_text())
    csvs[2].with_suffix(".json").write_text(json.dumps({**meta, "status": "incomplete"}))
    (out / f".{csvs[3].name}.1234.partial").write_text("half a CSV")  # a killed writer's leftover
    ran: list[str] = []
    with LocalPool(workers=2) as pool:
        again = run_batch(load_batch(path), pool, progress=lambda e: ran.append(e.run.name) if not e.skipped else None)
    assert again.executed == 2 and again.skipped == 2
    assert ran and sorted(ran) == sorted([batch.runs[1].name, batch.runs[2].name])
    assert csvs[0].stat().st_mtime_ns == before[csvs[0]][0] and csvs[3].stat().st_mtime_ns == before[csvs[3]][0]
    assert all(c.read_bytes() == before[c][1] for c in csvs)  # deterministic: the redone runs are the same
    assert not list(out.glob(".*.partial"))
    summary = read_csv(out / "summary.csv")
    assert (summary["status"] == "complete").all()
    assert summary["wall_time_s"][0] == pytest.approx(first.records[batch.runs[0].run_id].wall_time_s)


def test_the_summary_is_rebuilt_from_the_run_files_before_anything_runs(tmp_path):
    path = write_batch(tmp_path, {"sweep": {"controller.alpha": [0.2, 0.4, 0.6]}})
    batch = load_batch(path)
    with LocalPool(workers=1) as pool:
        run_batch(batch, pool)
    out = tmp_path / "out"
    first, second, third = (r.csv for r in batch.runs)
    meta = json.loads(second.with_suffix(".json").read_text())
    second.rename(out / f"{second.stem}.incomplete.csv")  # as an earlier run stopped early left it
    (out / f"{second.stem}.incomplete.json").write_text(json.dumps({**meta, "status": "incomplete", "reason": "diverged"}))
    second.with_suffix(".json").unlink()
    third.with_suffix(".json").unlink()  # killed between its CSV and its JSON
    (out / "summary.csv").write_text(read_csv(out / "summary.csv").assign(status="pending").to_csv(index=False))  # stale, as after kill -9
    seen = []

    def look(event):
        if not event.skipped and not seen:  # the first run redone: the summary was rebuilt before it
            seen.append(read_csv(out / "summary.csv", keep_default_na=False))

    with LocalPool(workers=1) as pool:
        outcome = run_batch(load_batch(path), pool, progress=look)
    assert list(seen[0]["status"]) == ["complete", "incomplete", "pending"] and seen[0]["error"][1] == "diverged"
    assert seen[0]["csv"][1] == f"{second.stem}.incomplete.csv"
    assert outcome.ok and (read_csv(out / "summary.csv")["status"] == "complete").all()
    assert not (out / f"{second.stem}.incomplete.csv").exists()


def test_the_output_directory_lock_is_reentrant_and_dies_with_its_holder(tmp_path):
    import os
    import subprocess
    import sys

    from cosim.batch.lock import hold_output_dir

    take = "from cosim.batch.lock import hold_output_dir\nwith hold_output_dir('out', what='x'): print('held')"
    with hold_output_dir(tmp_path / "out", what="first"), hold_output_dir(tmp_path / "out", what="again"):
        busy = subprocess.run([sys.executable, "-c", take], cwd=tmp_path, capture_output=True, text=True)
        assert busy.returncode == 1 and "out is in use by another cosim batch (pid" in busy.stderr
        info = json.loads((tmp_path / "out" / ".cosim-batch.lock").read_text())
        assert info["pid"] == os.getpid()
    free = subprocess.run([sys.executable, "-c", take], cwd=tmp_path, capture_output=True, text=True)
    assert free.returncode == 0 and free.stdout == "held\n"


def test_an_interrupted_batch_leaves_pending_runs_and_resumes(tmp_path):
    path = write_batch(tmp_path, {"sweep": {"controller.alpha": [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]}})
    batch = load_batch(path)

    def interrupt(event):
        if event.done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt), LocalPool(workers=2) as pool:
        run_batch(batch, pool, progress=interrupt)
    summary = read_csv(tmp_path / "out" / "summary.csv")
    # Two runs arrived; the other worker may have finished (and written) a third meanwhile.
    complete = int((summary["status"] == "complete").sum())
    assert complete in (2, 3) and (summary["status"] == "pending").sum() == 6 - complete
    for run, status in zip(batch.runs, summary["status"]):
        json_file = run.csv.with_suffix(".json")
        assert json_file.is_file() == (status == "complete")  # nothing that looks complete is not
    assert not list((tmp_path / "out").glob(".*.partial"))  # the stopped worker's half-written run is gone
    with LocalPool(workers=2) as pool:
        resumed = run_batch(load_batch(path), pool)
    assert resumed.skipped == complete and resumed.executed == 6 - complete and resumed.ok


def test_the_same_batch_seed_gives_identical_bytes(tmp_path):
    mc = {"runs": 3, "seed": 42, "draw": {"disturbance.xi0": {"phase": {"amplitude": 1.0, "omega": 1.0}}}}
    results = {}
    for label, seed in (("a", 42), ("b", 42), ("c", 43)):
        directory = tmp_path / label
        directory.mkdir()
        path = write_batch(directory, {"monte_carlo": {**mc, "seed": seed}})
        with LocalPool(workers=2) as pool:
            outcome = run_batch(load_batch(path), pool)
        assert outcome.ok
        summary = read_csv(directory / "out" / "summary.csv")
        results[label] = (summary, [(directory / "out" / c).read_bytes() for c in summary["csv"]])
    (sa, ca), (sb, cb), (sc, cc) = results["a"], results["b"], results["c"]
    assert ca == cb and list(sa["run_id"]) == list(sb["run_id"])
    assert sa.drop(columns="wall_time_s").equals(sb.drop(columns="wall_time_s"))
    assert all(x != y for x, y in zip(ca, cc)) and not set(sa["run_id"]) & set(sc["run_id"])
    assert list(sa["name"]) == ["case1_mc0", "case1_mc1", "case1_mc2"]
    assert list(sa["monte_carlo.sample"]) == [0, 1, 2]


def test_a_run_that_raises_is_failed_with_its_message():
    from cosim.batch.executors import RunTask, run_task

    record = run_task(RunTask("x", prepared=None))  # type: ignore[arg-type]
    assert isinstance(record, RunRecord) and record.status == "failed"
    assert record.error.startswith("AttributeError")


def test_a_time_limit_raises_in_the_run_and_disarming_cancels_it():
    import signal
    import time

    from cosim.errors import SimulationError
    from cosim.sim.time_limits import TimeLimit

    before = signal.getsignal(signal.SIGALRM)
    limit = TimeLimit(0.05)
    limit.arm()
    with pytest.raises(SimulationError, match=r"^stopped at the time limit of 0\.05 s per run \(timeout\)$"):
        time.sleep(2.0)  # the signal ends the sleep
    limit.disarm()
    limit = TimeLimit(0.05)
    limit.arm()
    limit.disarm()
    limit.disarm()  # twice is allowed
    assert signal.getsignal(signal.SIGALRM) is before and signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)


def test_a_batch_run_ends_its_time_limit_with_its_loop(tmp_path):
    # The limit is the master's: armed over the set-up and the steps, gone when the files are
    # written (a limit that fell while they were written would fail a complete run).
    import signal

    from cosim.batch.executors import RunTask, run_task
    from cosim.scenario import load_scenario
    from cosim.sim.prepare import prepare

    prepared = prepare(load_scenario(Path(__file__).resolve().parents[1] / "scenarios" / "paper" / "paper-case1-odrc.yaml"))
    csv = tmp_path / "run.csv"
    before = signal.getsignal(signal.SIGALRM)
    record = run_task(RunTask("x", prepared, timeout=60.0, csv=csv))
    assert record.status == "complete" and csv.is_file()
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0) and signal.getsignal(signal.SIGALRM) is before
