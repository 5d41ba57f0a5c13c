"""The cosim command: runs, results on disk, and one clear message for every bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from cosim.cli import EXIT_BAD_INPUT, EXIT_RUN_FAILED, main
from cosim.sim.result_files import read_csv

SCENARIO = {
    "name": "cli-case1",
    "time": {"start": 0.0, "stop": 2.0, "step": 0.01},
    "plant": {"fmu": "AuvLinear", "parameters": {"theta0": 5.0}},
    "disturbance": {"G": [[0, 1], [-1, 0]], "H": [[1.1, 0], [0.8, 0], [1.3, 0], [1.5, 0]], "xi0": [1, 0]},
    "controller": {"type": "odrc", "alpha": 0.5, "observer": {"poles": [-2, -3]}},
    "output": {"csv": "out/cli-case1.csv"},
}


def write(tmp_path: Path, data, name: str = "scenario.yaml") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
    return path


def test_run_writes_csv_and_metadata(tmp_path, capsys):
    path = write(tmp_path, SCENARIO)
    assert main(["run", str(path)]) == 0
    printed = capsys.readouterr().out
    csv = tmp_path / "out" / "cli-case1.csv"
    assert str(csv) in printed and "rms_z" in printed
    frame = read_csv(csv)
    assert list(frame.columns[:6]) == ["time", "w", "q", "theta", "z", "delta_s"]
    assert "xi_hat[2]" in frame.columns and len(frame) == 201
    assert frame["theta"].iloc[0] == 5.0
    meta = json.loads(csv.with_suffix(".json").read_text())
    assert meta["status"] == "complete"
    assert np.allclose(meta["design"]["K"], [[-6.149321, -8.18931, -19.630701, 4.302381]], atol=1e-6)
    assert len(meta["fmus"]["plant"]["sha256"]) == 64
    assert meta["scenario"]["controller"]["Q"] == np.eye(4).tolist()  # resolved defaults are recorded
    # Row k's fin angle is the control computed from row k's measurements.
    K, K_xi = np.array(meta["design"]["K"]), np.array(meta["design"]["K_xi"])
    x = frame[["w", "q", "theta", "z"]].to_numpy()
    xi_hat = frame[["xi_hat[1]", "xi_hat[2]"]].to_numpy()
    assert np.allclose(frame["delta_s"], -(x @ K.T + xi_hat @ K_xi.T).ravel(), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda d: d["controller"].update(alpah=0.5), r"controller\.alpah: unknown key \(closest: alpha\)"),
        (lambda d: d["controller"].update(type="odrcc"), r"controller\.type: expected one of odrc, lqr"),
        (lambda d: d["controller"].update(Q=[[1, 0, 0], [0, 1, 0], [0, 0, 1]]), r"controller\.Q: expected a 4 x 4 matrix but found 3 x 3"),
        (lambda d: d["disturbance"].update(H=[[1.1, 0], [0.8, 0]]), r"disturbance\.H: expected a 4 x 2 matrix but found 2 x 2"),
        (lambda d: d["plant"].update(fmu="missing.fmu"), r"plant\.fmu: FMU file not found"),
        (
            lambda d: d["plant"].update(fmu="AuvLinar"),
            r"plant\.fmu: no such file and no built-in FMU of that name: .AuvLinar. \(closest: AuvLinear",
        ),
        (lambda d: d["time"].update(step=-0.01), r"time\.step"),
        (lambda d: d["time"].update(stop=2.005), r"time: expected stop - start to be a positive multiple of step"),
        (lambda d: d["controller"].update(observer={"poles": [-2]}), r"controller\.observer\.poles: expected 2 poles"),
        (
            lambda d: d["controller"].update(design_model={"A": np.zeros((4, 4)).tolist(), "B": [[0], [0], [0], [1]]}),
            r"controller: .*controllab",
        ),
        (lambda d: d["plant"].update(map={"z": "depth"}), r"plant\.map\.z: the FMU AuvLinear\.fmu has no variable 'depth'"),
        (
            lambda d: d["plant"].update(fmu="AuvNonlinear", parameters={"u": -1.0}),
            r"plant\.parameters\.u: expected a value in \[0, inf\] \(declared by the FMU\) but found -1\.0",
        ),
        (lambda d: d["plant"]["parameters"].update(theta0="five"), r"plant\.parameters\.theta0: expected a finite number"),
        (
            lambda d: d["disturbance"]["G"][0].__setitem__(1, float("nan")),
            r"disturbance\.G\[0\]\[1\]: expected a finite number but found nan",
        ),
    ],
)
def test_bad_input_gives_one_clear_message_and_exit_code_2(tmp_path, capsys, change, message):
    data = json.loads(json.dumps(SCENARIO))
    change(data)
    path = write(tmp_path, data)
    assert main(["run", str(path)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert str(path) in err
    assert __import__("re").search(message, err), err
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists()  # nothing written


def test_all_problems_are_reported_at_once(tmp_path, capsys):
    data = json.loads(json.dumps(SCENARIO))
    data["controller"]["alpah"] = 1
    data["time"]["stpo"] = 1
    data["controller"]["R"] = [[1, 0]]
    assert main(["validate", str(write(tmp_path, data))]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "controller.alpah" in err and "time.stpo" in err and "controller.R" in err


def test_yaml_syntax_error_names_the_line(tmp_path, capsys):
    path = write(tmp_path, "name: x\ntime: {stop: 1, step: 0.1\nplant: {fmu: AuvLinear}\n")
    assert main(["validate", str(path)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert str(path) in err and "line" in err and "invalid YAML" in err


def test_divergence_writes_incomplete_rows_and_keeps_earlier_results(tmp_path, capsys):
    path = write(tmp_path, SCENARIO)
    assert main(["run", str(path)]) == 0
    good = (tmp_path / "out" / "cli-case1.csv").read_bytes()
    data = json.loads(json.dumps(SCENARIO))
    data["controller"]["type"] = "none"
    data["controller"].pop("observer")
    data["controller"].pop("alpha")
    data["plant"]["parameters"]["theta0"] = 5.0
    data["master"] = {"divergence_limit": 20.0}
    data["time"]["stop"] = 30.0
    assert main(["run", str(write(tmp_path, data))]) == EXIT_RUN_FAILED
    err = capsys.readouterr().err
    assert "INCOMPLETE" in err and "divergence limit" in err
    assert (tmp_path / "out" / "cli-case1.csv").read_bytes() == good
    partial = read_csv(tmp_path / "out" / "cli-case1.incomplete.csv")
    meta = json.loads((tmp_path / "out" / "cli-case1.incomplete.json").read_text())
    assert meta["status"] == "incomplete" and "diverged" in meta["reason"]
    assert 1 < len(partial) < 3001


def test_console_script_has_no_traceback_on_error(tmp_path):
    path = write(tmp_path, "name: [unclosed\n")
    done = subprocess.run([sys.executable, "-m", "cosim.cli", "validate", str(path)], capture_output=True, text=True)
    assert done.returncode == EXIT_BAD_INPUT
    assert "Traceback" not in done.stderr and str(path) in done.stderr


HEAVY = ("numpy", "scipy", "pandas", "polars", "fmpy", "matplotlib")


def _modules_after(code: str) -> set[str]:
    """Every module a fresh interpreter has imported after running ``code`` (its stdout silenced)."""
    probe = f"import contextlib, io, sys\nwith contextlib.redirect_stdout(io.StringIO()):\n    {code}\nprint(' '.join(sys.modules))"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return set(done.stdout.split())


def _imported(modules: set[str], *names: str) -> set[str]:
    return {n for n in names if n in modules}


def test_help_and_argument_errors_import_nothing_heavy():
    # cosim --help and a wrong option answer at once: none of the scientific stack is imported.
    for argv in (["--help"], ["run", "--no-such-option"], ["batch"]):
        loaded = _modules_after(f"from cosim.cli import main\n    try: main({argv!r})\n    except SystemExit: pass")
        assert "cosim.cli" in loaded and not _imported(loaded, *HEAVY), argv


def test_a_run_imports_only_what_it_uses(tmp_path):
    # The paper's case with its design remembered: no scipy at all (the design's solvers and the
    # observer's placement found again), no pandas (headline metrics from memory), no matplotlib
    # (in the command's process; the run's own child imports polars to write).
    paper = Path(__file__).resolve().parents[1] / "scenarios" / "paper" / "paper-case1-odrc.yaml"
    run = f"from cosim.cli import main; main(['run', {str(paper)!r}, '-o', {str(tmp_path / 'a.csv')!r}])"
    _modules_after(run)  # the first run remembers the design
    loaded = _modules_after(run)
    assert _imported(loaded, "numpy", "fmpy") == {"numpy", "fmpy"}
    assert not _imported(loaded, "scipy", "pandas", "matplotlib")
    assert "polars" not in loaded  # the run's own process writes the CSV: polars must not be loaded before a fork


def _options(parser):
    import argparse

    return [a for a in parser._actions if a.option_strings and not isinstance(a, (argparse._HelpAction, argparse._VersionAction))]


def test_every_command_describes_itself_and_states_its_defaults():
    import argparse

    from cosim.cli import build_parser

    commands = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)).choices
    assert len(commands) >= 10
    for name, parser in commands.items():
        assert parser.description and len(parser.description) > 40, name
        assert any("-v" in a.option_strings for a in _options(parser)), name
        for action in _options(parser):
            assert action.help, f"{name} {action.option_strings[0]}: no help"
            if action.default not in (None, False, argparse.SUPPRESS):
                shown = f"{action.default:g}" if isinstance(action.default, float) else str(action.default)
                assert f"default {shown}" in action.help, f"{name} {action.option_strings[0]}: default {shown!r} not in {action.help!r}"


@pytest.mark.parametrize(("text", "expected"), [("", "''"), ("   ", "'   '")])
def test_an_empty_output_path_is_refused_by_its_argument_type(text, expected, capsys):
    # cosim run -o '' named no file and was taken for no -o at all: the type refuses it.
    import argparse

    from cosim.cli.arguments import output_path_type

    parser = argparse.ArgumentParser(prog="cosim run")
    parser.add_argument("-o", type=output_path_type)
    assert parser.parse_args(["-o", "out/x.csv"]).o == "out/x.csv"
    with pytest.raises(SystemExit) as stop:
        parser.parse_args(["-o", text])
    assert stop.value.code == EXIT_BAD_INPUT
    assert f"argument -o: expected a file or directory path but found {expected}" in capsys.readouterr().err


@pytest.mark.parametrize("text", ["1e-300", "0", "-1", "nan", "inf", "1e300", "x"])
def test_a_time_limit_outside_1_ms_to_1e9_s_is_refused_by_its_argument_type(text, capsys):
    import argparse

    from cosim.cli.arguments import timeout_type

    parser = argparse.ArgumentParser(prog="cosim run")
    parser.add_argument("--timeout", type=timeout_type)
    assert parser.parse_args(["--timeout", "0.001"]).timeout == 0.001
    assert parser.parse_args(["--timeout", "1e9"]).timeout == 1e9
    with pytest.raises(SystemExit):
        parser.parse_args(["--timeout", text])
    assert f"argument --timeout: expected a number of seconds in [0.001, 1e+09] but found {text!r}" in capsys.readouterr().err
