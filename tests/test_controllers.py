"""Controllers of one's own: ``controller.type: python`` (a factory in a file or a module) and
``controller.type: fmu`` (any Co-Simulation controller FMU), with everything a built-in gets.

The checks are against independent computations: a hand-written LQR with the built-in design's
K is the built-in LQR's run to the bit; a controller FMU of another exporter equals the same law
written as a Python controller with the one-step delay of the standard FMI timing; the exported
controller FMU imported as ``type: fmu`` equals ``cosim run`` of the exported SSP study.
"""

from __future__ import annotations

import copy
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

from cosim.cli import main
from cosim.errors import EXIT_BAD_INPUT, EXIT_RUN_FAILED, InputError
from cosim.scenario import load_scenario
from cosim.sim.closed_loop import run_scenario
from cosim.sim.prepare import prepare
from cosim.sim.result_files import load_result, read_csv

ROOT = Path(__file__).resolve().parents[1]
PAPER_LQR = yaml.safe_load((ROOT / "scenarios" / "paper" / "paper-case1-lqr.yaml").read_text())

HAND_LQR = '''
"""u = -K x with the gain the built-in LQR designs from the same context."""
from cosim.control.synthesis import design_lqr


class Lqr:
    signals = ("unclipped",)

    def __init__(self, K, *, gain=1.0):
        self.K, self.gain, self.u = K, gain, 0.0
        self.resets = 0

    def reset(self):
        self.resets += 1

    def step(self, t, x, F, ref):
        self.u = -self.gain * float(self.K @ x)
        return self.u

    def report(self):
        return (self.u,)


def make(context, gain=1.0):
    design = design_lqr(context.A, context.B, context.Q, context.R, alpha=context.alpha, G=context.G, H=context.H)
    return Lqr(design.K.ravel(), gain=gain)
'''


def _write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text))
    return path


def _scenario(folder: Path, controller: dict, *, name: str = "mine", **changes) -> Path:
    document = copy.deepcopy(PAPER_LQR)
    document.update(name=name, controller=controller, output={"csv": f"out/{name}.csv"}, **changes)
    document = {key: value for key, value in document.items() if value is not None}
    document["time"]["stop"] = 10.0
    return _write(folder, f"{name}.yaml", yaml.safe_dump(document, sort_keys=False))


def _python(factory: str = "controllers/lqr.py:make", **extra) -> dict:
    return {"type": "python", "factory": factory, "Q": np.eye(4).tolist(), "R": [[1.0]], "alpha": 0.5, **extra}


@pytest.fixture
def lqr_file(tmp_path: Path) -> Path:
    return _write(tmp_path, "controllers/lqr.py", HAND_LQR)


def _bits(values: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(values, dtype=np.float64).view(np.uint64)


# ------------------------------------------------------------------ type: python


def test_a_hand_written_lqr_is_the_built_in_lqr_to_the_bit(tmp_path, lqr_file):
    mine = run_scenario(load_scenario(_scenario(tmp_path, _python())))
    builtin_document = copy.deepcopy(PAPER_LQR)
    builtin_document["time"]["stop"] = 10.0
    builtin = run_scenario(load_scenario(_write(tmp_path, "builtin.yaml", yaml.safe_dump(builtin_document))))
    assert mine.result.status == builtin.result.status == "complete"
    assert mine.columns == [
        "time",
        "w",
        "q",
        "theta",
        "z",
        "delta_s",
        "controller.unclipped",
        "F_w",
        "F_q",
        "F_theta",
        "F_z",
        "xi[1]",
        "xi[2]",
    ]
    shared = builtin.columns
    mine_data = mine.result.data[:, [mine.columns.index(c) for c in shared]]
    assert np.max(np.abs(mine_data - builtin.result.data)) <= 1e-12
    assert np.array_equal(_bits(mine_data), _bits(builtin.result.data))  # the same arithmetic, in fact
    assert mine.metadata["master"]["engine"] == "python" and "Python component" in mine.metadata["master"]["engine_reason"]
    record = mine.metadata["controller"]
    assert record["type"] == "python" and record["file"] == str(lqr_file) and len(record["sha256"]) == 64
    assert record["signals"] == ["unclipped"] and mine.metadata["design"]["Q"] == np.eye(4).tolist()


def test_the_controller_is_made_again_and_reset_for_every_run(tmp_path, lqr_file):
    from cosim.sim.loop import PythonControllerSpec

    prepared = prepare(load_scenario(_scenario(tmp_path, _python())))
    (spec,) = [b for b in prepared.loop.blocks if isinstance(b, PythonControllerSpec)]
    first, second = spec.build(), spec.build()
    assert first.controller is not second.controller  # type: ignore[attr-defined]
    first.setup(0.0, 1.0)
    assert first.controller.resets == 1 and second.controller.resets == 0  # type: ignore[attr-defined]


def test_the_parameters_reach_the_factory_and_the_fin_limit_holds(tmp_path, lqr_file):
    path = _scenario(tmp_path, _python(parameters={"gain": 3.0}, fin_limit=0.5))
    outcome = run_scenario(load_scenario(path))
    unclipped, applied = outcome.result.column("controller.unclipped"), outcome.result.column("delta_s")
    assert np.max(np.abs(unclipped)) > 0.5 and np.max(np.abs(applied)) == 0.5
    assert np.array_equal(applied, np.clip(unclipped, -0.5, 0.5))


def test_a_factory_named_by_module(tmp_path, monkeypatch, lqr_file):
    monkeypatch.syspath_prepend(str(tmp_path / "controllers"))
    outcome = run_scenario(load_scenario(_scenario(tmp_path, _python("lqr:make"))))
    assert outcome.result.status == "complete" and outcome.metadata["controller"]["module"] == "lqr"


def test_output_signals_chooses_the_controllers_columns_too(tmp_path, lqr_file):
    path = _scenario(tmp_path, _python())
    document = yaml.safe_load(path.read_text())
    document["output"]["signals"] = ["z", "controller.unclipped"]
    path.write_text(yaml.safe_dump(document))
    assert main(["run", str(path)]) == 0
    assert list(read_csv(tmp_path / "out" / "mine.csv").columns) == ["time", "z", "controller.unclipped"]


BAD_FACTORIES = {
    "syntax": ("def make(context:\n", "controllers/bad.py, line 1: importing it failed: SyntaxError"),
    "import raises": (
        "import math\n\nx = undefined_name\n",
        "controllers/bad.py, line 3: importing it failed: NameError: name 'undefined_name' is not defined",
    ),
    "no such name": ("def build(context):\n    return None\n", "controllers/bad.py has no 'make'; its callables are build"),
    "factory raises": (
        "def make(context, kp):\n    raise ValueError(f'kp must be positive, not {kp}')\n",
        "controllers/bad.py, line 2: make(context, **parameters) raised ValueError: kp must be positive, not -1",
    ),
    "wrong parameter": (
        "def make(context):\n    return None\n",
        "raised TypeError: make() got an unexpected keyword argument 'kp' (check controller.parameters",
    ),
    "returns a number": (
        "def make(context, kp):\n    return kp\n",
        "make(...) returned int: expected an object with a step(t, x, F, ref) method",
    ),
    "signals without report": (
        "class C:\n    signals = ('a',)\n    def step(self, t, x, F, ref):\n        return 0.0\n\ndef make(context, kp):\n    return C()\n",
        "returned C: it has signals but no report() method giving their values",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_FACTORIES))
def test_a_bad_factory_is_bad_input_naming_the_file_and_the_line(tmp_path, capsys, case):
    text, message = BAD_FACTORIES[case]
    _write(tmp_path, "controllers/bad.py", text)
    path = _scenario(tmp_path, _python("controllers/bad.py:make", parameters={"kp": -1}))
    assert main(["validate", str(path)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert f"{path}: controller.factory: " in err and message in err, err
    assert "Traceback" not in err and not (tmp_path / "out").exists()


def test_a_missing_file_or_module_is_bad_input(tmp_path):
    with pytest.raises(InputError, match=r"controller\.factory: the file .*nowhere\.py does not exist"):
        load_scenario(_scenario(tmp_path, _python("controllers/nowhere.py:make")))
    with pytest.raises(InputError, match=r"controller\.factory: no module named 'no_such_module_here'"):
        load_scenario(_scenario(tmp_path, _python("no_such_module_here:make")))
    with pytest.raises(InputError, match=r"controller\.factory: expected FILE\.py:NAME or module:NAME"):
        load_scenario(_scenario(tmp_path, _python("controllers/lqr.py")))


@pytest.mark.parametrize(
    ("controller", "message"),
    [
        ({"type": "python"}, "controller.factory: required for controller type python"),
        ({"type": "lqr", "factory": "x.py:make"}, "controller.factory: only used with controller type python, not lqr"),
        ({"type": "python", "factory": "x.py:make", "observer": "ideal"}, "controller.observer: not used by controller type python"),
        ({"type": "fmu"}, "controller.fmu: required for controller type fmu"),
        ({"type": "fmu", "fmu": "c.fmu", "Q": [[1]]}, "controller.Q: not used by controller type fmu (the FMU has its own law)"),
        ({"type": "odrc", "map": {}}, "controller.map: only used with controller type fmu"),
        ({"type": "lqr", "parameters": {}}, "controller.parameters: only used with controller types python and fmu, not lqr"),
    ],
)
def test_the_keys_of_each_controller_type_are_checked(tmp_path, controller, message):
    with pytest.raises(InputError) as raised:
        load_scenario(_scenario(tmp_path, controller))
    assert any(message in p for p in raised.value.problems), raised.value.problems


STEP_RAISES = """
class Fragile:
    def step(self, t, x, F, ref):
        if t >= 0.5:
            raise RuntimeError("the depth sensor is gone")
        return 0.0

def make(context):
    return Fragile()
"""


def test_a_step_that_raises_ends_the_run_with_its_rows_and_its_message(tmp_path, capsys):
    _write(tmp_path, "controllers/fragile.py", STEP_RAISES)
    path = _scenario(tmp_path, {"type": "python", "factory": "controllers/fragile.py:make"})
    assert main(["run", str(path)]) == EXIT_RUN_FAILED
    err = capsys.readouterr().err
    assert (
        "mine: INCOMPLETE after 50 steps: controller (" in err
        and "fragile.py): step raised RuntimeError: the depth sensor is gone at t = 0.5" in err
    )
    rows = read_csv(tmp_path / "out" / "mine.incomplete.csv")
    assert len(rows) == 50 and rows["time"].iloc[-1] == pytest.approx(0.49)


def test_a_step_that_returns_no_number_ends_the_run(tmp_path, capsys):
    _write(
        tmp_path,
        "controllers/none.py",
        "class C:\n    def step(self, t, x, F, ref):\n        return None\n\ndef make(context):\n    return C()\n",
    )
    path = _scenario(tmp_path, {"type": "python", "factory": "controllers/none.py:make"})
    assert main(["run", str(path)]) == EXIT_RUN_FAILED
    assert "step returned None at t = 0.0, expected a number (the fin angle)" in capsys.readouterr().err


# ------------------------------------------------------------------ type: fmu

DELAYED_PD = """
import math


class DelayedPd:
    # The law of the zoo's DepthPd FMU with the standard FMI timing: the command at t_k is the
    # one computed in the step before, from the measurements at t_k-1 (0 at the start).
    def __init__(self, k_z, k_theta, k_q):
        self.k = (k_z, k_theta, k_q)
        self.next = 0.0

    def reset(self):
        self.next = 0.0

    def step(self, t, x, F, ref):
        w, q, theta, z = x
        pitch_deg = theta * 180.0 / math.pi  # what the FMU is given, in degrees
        u, self.next = self.next, -(self.k[0] * z + self.k[1] * (pitch_deg * 3.141592653589793 / 180.0) + self.k[2] * q)
        return u


def make(context, k_z=2.0, k_theta=-10.0, k_q=-4.0):
    return DelayedPd(k_z, k_theta, k_q)
"""

PD_MAP = {"delta_s": "stern", "z": "depth", "theta": {"name": "pitch_deg", "unit": "deg"}, "q": "pitch_rate"}


def test_a_controller_fmu_of_another_exporter_runs_with_the_standard_timing(tmp_path, zoo):
    # Calm water and a small start, from which the limited fin recovers the unstable eq. 31 plant.
    calm = {"plant": {"fmu": "AuvLinear", "parameters": {"theta0": 0.1}}, "disturbance": None}
    gains = {"k_z": 4.3, "k_theta": -19.6, "k_q": -8.2}
    controller = {"type": "fmu", "fmu": str(zoo["DepthPd"]), "map": PD_MAP, "parameters": gains, "fin_limit": 1.0}
    fmu = run_scenario(load_scenario(_scenario(tmp_path, controller, name="fmu", **calm)))
    _write(tmp_path, "controllers/pd.py", DELAYED_PD)
    same_law = {"type": "python", "factory": "controllers/pd.py:make", "parameters": gains, "fin_limit": 1.0}
    python = run_scenario(load_scenario(_scenario(tmp_path, same_law, **calm)))
    assert fmu.result.status == python.result.status == "complete"
    assert fmu.columns == ["time", "w", "q", "theta", "z", "delta_s"]
    assert np.max(np.abs(fmu.result.data - python.result.data)) <= 1e-12
    assert np.max(np.abs(fmu.result.column("delta_s"))) == 1.0  # the limiter holds the FMU's command
    assert fmu.metadata["master"]["engine"] == "native"  # the compiled loop runs the controller FMU too
    assert fmu.metadata["controller"]["map"]["inputs"][1] == {
        "contract": "theta",
        "name": "pitch_deg",
        "scale": pytest.approx(180 / np.pi),
        "offset": 0.0,
    }
    assert fmu.metadata["fmus"]["controller"]["sha256"] == fmu.metadata["controller"]["sha256"]


def test_a_fin_rate_limit_holds_for_a_controller_of_ones_own_and_a_controller_fmu(tmp_path, zoo):
    # The same PD law as a Python object and as another exporter's FMU, its command limited to
    # 5 rad/s: no step moves the fin further than 5 h, the limit binds, and the two agree.
    calm = {"plant": {"fmu": "AuvLinear", "parameters": {"theta0": 0.1}}, "disturbance": None}
    gains = {"k_z": 4.3, "k_theta": -19.6, "k_q": -8.2}
    _write(tmp_path, "controllers/pd.py", DELAYED_PD)
    rate = 5.0
    limits = {"parameters": gains, "fin_limit": 1.0, "fin_rate_limit": rate}
    controllers = {
        "python": {"type": "python", "factory": "controllers/pd.py:make", **limits},
        "fmu": {"type": "fmu", "fmu": str(zoo["DepthPd"]), "map": PD_MAP, **limits},
    }
    fins = {}
    for name, controller in controllers.items():
        outcome = run_scenario(load_scenario(_scenario(tmp_path, controller, name=name, **calm)))
        fin = outcome.result.column("delta_s")
        steps = np.abs(np.diff(fin))
        assert outcome.result.status == "complete", (name, outcome.result.reason)
        assert steps.max() <= rate * 0.01 * (1 + 1e-12) and np.mean(steps >= rate * 0.01 * (1 - 1e-9)) > 0.02, name
        fins[name] = fin
    assert np.max(np.abs(fins["python"] - fins["fmu"])) <= 1e-12


def test_an_fmi3_controller_fmu_under_the_contracts_names(tmp_path, zoo):
    outcome = run_scenario(load_scenario(_scenario(tmp_path, {"type": "fmu", "fmu": str(zoo["DepthPd3"])})))
    assert outcome.result.status == "complete" and outcome.metadata["master"]["engine"] == "native"
    delta, z, theta, q = (outcome.result.column(c) for c in ("delta_s", "z", "theta", "q"))
    assert delta[0] == 0.0 and np.allclose(delta[1:], -(2.0 * z[:-1] - 10.0 * theta[:-1] - 4.0 * q[:-1]), rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    ("entries", "message"),
    [
        ({"delta_s": "rudder"}, "controller.map.delta_s: the FMU DepthPd.fmu has no variable 'rudder'"),
        ({"delta_s": "depth"}, "controller.map.delta_s: 'depth' must be a Real output but is a Real input"),
        ({"theta": "pitch_deg"}, "controller.map.theta: the FMU declares unit 'deg' for 'pitch_deg' but the contract expects 'rad'"),
        ({"heave": "depth"}, "controller.map.heave: not a signal of this loop"),
    ],
)
def test_a_controller_map_is_checked_like_a_plant_map(tmp_path, zoo, entries, message):
    controller = {"type": "fmu", "fmu": str(zoo["DepthPd"]), "map": {**PD_MAP, **entries}}
    with pytest.raises(InputError) as raised:
        prepare(load_scenario(_scenario(tmp_path, controller)))
    assert any(message in p for p in raised.value.problems), raised.value.problems


def test_the_exported_controller_imported_as_an_fmu_is_the_exported_study(tmp_path, studies):
    # cosim export-controller's FMU in the scenario's own loop, and cosim run of the exported study:
    # the same plant, waves and controller FMU with the standard timing, so the same numbers.
    study = studies["odrc-poles"]
    system = tmp_path / "study.csv"
    assert main(["run", str(study.predict), "-o", str(system)]) == 0
    document = yaml.safe_load(study.scenario.read_text())
    document.update(
        name="imported", controller={"type": "fmu", "fmu": str(study.controller)}, output={"csv": str(tmp_path / "imported.csv")}
    )
    path = tmp_path / "imported.yaml"
    path.write_text(yaml.safe_dump(document))
    assert main(["run", str(path)]) == 0
    ssp, imported = load_result(system), load_result(tmp_path / "imported.csv")
    assert len(ssp.time) == len(imported.time)
    for ours, theirs in [("z", "plant.z"), ("theta", "plant.theta"), ("delta_s", "controller.delta_s"), ("F_w", "waves.F_w")]:
        assert np.max(np.abs(imported.column(ours) - ssp.column(theirs))) <= 1e-9, ours


@pytest.mark.parametrize(
    "law",
    [
        {"anti_windup": "scale", "fin_rate_limit": 1.0},
        {"anti_windup": "back_calculation", "tracking_time": 0.2, "integral": {"weight": 0.5, "anti_windup": "back_calculation"}},
        {"anti_windup": "priority", "integral": {"weight": 0.5}},
    ],
    ids=["scale-rate", "back-calculation-integral", "priority-integral"],
)
def test_an_exported_law_with_anti_windup_is_the_workbenchs_own_on_the_design_model(tmp_path, law):
    # On the exact linear plant the exported FMU's one-step prediction is the measured state, so
    # in the standard FMI timing it commands what the workbench's own law commands at the same
    # point: the yielding feedforward, the rate limit and the integral alike (the fin saturates).
    from cosim.plant.design_models import remus_model

    A, B = remus_model(u=1.54)  # AuvLinear holding REMUS at 1.54 m/s: the design model exactly
    matrices = {f"A[{i + 1},{j + 1}]": float(A[i, j]) for i in range(4) for j in range(4)}
    matrices.update({f"B[{i + 1},1]": float(B[i, 0]) for i in range(4)})
    document = {
        "name": "own",
        "time": {"start": 0.0, "stop": 20.0, "step": 0.01},
        "plant": {"fmu": "AuvLinear", "parameters": {**matrices, "theta0": 0.1}},
        "disturbance": {"G": [[0, 1], [-1, 0]], "H": [[0.11, 0], [0.08, 0], [0.13, 0], [0.15, 0]], "xi0": [1, 0]},
        "controller": {
            "type": "odrc",
            "design_model": {"model": "remus", "u": 1.54},
            "alpha": 0.5,
            "observer": {"poles": [-2, -3]},
            "fin_limit": 0.1,
            **law,
        },
        "output": {"csv": str(tmp_path / "own.csv")},
    }
    own = _write(tmp_path, "own.yaml", yaml.safe_dump(document))
    assert main(["run", str(own)]) == 0
    assert main(["export-controller", str(own), "-o", str(tmp_path / "law.fmu")]) == 0
    document.update(name="imported", output={"csv": str(tmp_path / "imported.csv")})
    document["controller"] = {"type": "fmu", "fmu": str(tmp_path / "law.fmu")}
    assert main(["run", str(_write(tmp_path, "imported.yaml", yaml.safe_dump(document)))]) == 0
    ours, theirs = load_result(tmp_path / "own.csv"), load_result(tmp_path / "imported.csv")
    fin = ours.column("delta_s")
    assert np.mean(np.abs(fin) >= 0.1) > 0.05  # the limits matter
    for name in ("delta_s", "z", "theta"):
        assert np.max(np.abs(ours.column(name) - theirs.column(name))) <= 1e-9, name


def test_an_exported_study_keeps_the_plants_operating_point(tmp_path):
    # A plant that reports absolute depth, held at 10 m through plant.map's offset: the exported
    # SSP study converts between the plant's and the controller's zero (LinearTransformation
    # offsets) and, on the design model with the delay predicted, is the scenario's own loop.
    from cosim.plant.design_models import remus_model

    A, B = remus_model(u=1.54)
    matrices = {f"A[{i + 1},{j + 1}]": float(A[i, j]) for i in range(4) for j in range(4)}
    matrices.update({f"B[{i + 1},1]": float(B[i, 0]) for i in range(4)})
    document = {
        "name": "held",
        "time": {"start": 0.0, "stop": 10.0, "step": 0.01},
        "plant": {"fmu": "AuvLinear", "parameters": {**matrices, "theta0": 0.1, "z0": 10.0}, "map": {"z": {"name": "z", "offset": 10.0}}},
        "disturbance": {"G": [[0, 1], [-1, 0]], "H": [[0.11, 0], [0.08, 0], [0.13, 0], [0.15, 0]], "xi0": [1, 0]},
        "controller": {"type": "odrc", "design_model": {"model": "remus", "u": 1.54}, "alpha": 0.5, "observer": {"poles": [-2, -3]}},
        "output": {"csv": str(tmp_path / "held.csv")},
    }
    scenario = _write(tmp_path, "held.yaml", yaml.safe_dump(document))
    assert main(["run", str(scenario)]) == 0
    assert main(["export", str(scenario), "-o", str(tmp_path / "held.ssp")]) == 0
    assert main(["run", str(tmp_path / "held.ssp"), "-o", str(tmp_path / "ssp.csv")]) == 0
    ours, theirs = load_result(tmp_path / "held.csv"), load_result(tmp_path / "ssp.csv")
    assert theirs.column("plant.z")[0] == 10.0 and abs(ours.column("z")[0]) == 0.0
    assert np.max(np.abs(ours.column("z") - (theirs.column("plant.z") - 10.0))) <= 1e-9
    assert np.max(np.abs(ours.column("delta_s") - theirs.column("controller.delta_s"))) <= 1e-9


# ------------------------------------------------------------------ type: mpc


def _remus(controller: dict, *, stop: float = 6.0) -> dict:
    """The REMUS depth-keeping scenario (nonlinear plant, JONSWAP Hs 2 m), shortened."""
    document = yaml.safe_load((ROOT / "scenarios" / "sea-states" / "remus-jonswap-odrc.yaml").read_text())
    document["time"]["stop"] = stop
    document["controller"] = controller
    document["output"] = {"csv": "out/remus.csv"}
    return document


def test_the_mpc_runs_through_the_loop_and_records_its_solver(tmp_path):
    # The unconstrained part of the MPC's law is checked in tests/test_mpc.py; here it is the
    # wiring: type mpc through the master with the FMUs, its limits held, its record kept.
    controller = {
        "type": "mpc",
        "design_model": {"model": "remus", "u": 1.54},
        "alpha": 0.1,
        "mpc": {"horizon": 10, "sample_time": 0.2, "prediction": "linear"},
        "fin_limit": 0.2374,
        "fin_rate_limit": 0.5,
    }
    path = _write(tmp_path, "mpc.yaml", yaml.safe_dump(_remus(controller)))
    assert main(["run", str(path)]) == 0
    result = load_result(tmp_path / "out" / "remus.csv")
    delta = result.column("delta_s")
    assert np.max(np.abs(delta)) <= 0.2374 and np.max(np.abs(np.diff(delta))) <= 0.5 * 0.01 * (1 + 1e-9)
    record = result.metadata["controller"]
    assert record["type"] == "mpc" and record["parameters"]["horizon"] == 10 and record["parameters"]["fin_rate_limit"] == 0.5
    statistics = record["statistics"]
    assert statistics["samples"] == 31 and statistics["failures"] == 0 and statistics["fallbacks"] == 0  # t = 0, 0.2, .., 6
    assert {"controller.solve_time", "controller.fallback"} <= set(result.signals)


def test_an_mpc_scenario_is_not_exported(tmp_path, capsys):
    path = _write(tmp_path, "mpc.yaml", yaml.safe_dump(_remus({"type": "mpc", "design_model": {"model": "remus", "u": 1.54}})))
    assert main(["export", str(path), "-o", str(tmp_path / "s.ssp")]) == EXIT_BAD_INPUT
    assert "controller.type: mpc solves a QP at every sample, which the DepthController FMU does not" in capsys.readouterr().err
    assert not (tmp_path / "s.ssp").exists()


def test_the_mpc_keys_are_checked(tmp_path):
    with pytest.raises(InputError, match=r"controller\.mpc\.prediction: expected one of linear, nonlinear but found 'quadratic'"):
        load_scenario(_write(tmp_path, "m.yaml", yaml.safe_dump(_remus({"type": "mpc", "mpc": {"prediction": "quadratic"}}))))
    with pytest.raises(InputError, match=r"controller\.mpc: only used with controller type mpc, not lqr"):
        load_scenario(_write(tmp_path, "m.yaml", yaml.safe_dump(_remus({"type": "lqr", "mpc": {"horizon": 5}}))))
    with pytest.raises(InputError, match=r"controller\.observer: the MPC has its own Kalman observer"):
        load_scenario(_write(tmp_path, "m.yaml", yaml.safe_dump(_remus({"type": "mpc", "observer": "ideal"}))))


# ------------------------------------------------------------------ the newcomer's way


def _docs_controller() -> str:
    """The twenty-line controller of docs/controllers.md, as a newcomer copies it."""
    page = (ROOT / "docs" / "controllers.md").read_text()
    block = page.split("    # controllers/pi.py\n", 1)[1].split("\n### ", 1)[0]
    lines = [line[4:] if line.startswith("    ") else line for line in block.splitlines()]
    code = "\n".join(lines).strip() + "\n"
    assert len([line for line in code.splitlines() if line.strip()]) <= 20, code
    return code


def test_the_controller_of_the_docs_runs_with_cosim_run_and_cosim_batch(tmp_path, capsys):
    _write(tmp_path, "controllers/pi.py", _docs_controller())
    path = _scenario(tmp_path, {"type": "python", "factory": "controllers/pi.py:make", "parameters": {"ki": 0.5}, "alpha": 0.5})
    assert main(["run", str(path)]) == 0
    out = capsys.readouterr().out
    assert "mine: complete, 1000 steps" in out and "rms_z" in out
    assert load_result(tmp_path / "out" / "mine.csv").metadata["controller"]["parameters"] == {"ki": 0.5}
    # A batch varies the controller's type across a built-in and the plug-in, and its parameters.
    batch = {
        "base": "mine.yaml",
        "cases": {"builtin": {"controller": {"type": "lqr", "alpha": 0.5}}, "pi": {}},
        "sweep": {"plant.parameters.theta0": [0.05, 0.1]},
        "output": {"dir": "batch"},
    }
    _write(tmp_path, "b.yaml", yaml.safe_dump(batch))
    assert main(["batch", str(tmp_path / "b.yaml"), "--workers", "2", "-q"]) == 0
    summary = read_csv(tmp_path / "batch" / "summary.csv", keep_default_na=False)
    assert list(summary["status"]) == ["complete"] * 4 and set(summary["case"]) == {"builtin", "pi"}
    assert (summary["rms_z"] > 0).all()
    # A sweep of the plug-in's own parameter; a change of its file redoes its runs, not the others.
    batch = {"base": "mine.yaml", "sweep": {"controller.parameters.ki": [0.1, 0.5]}, "output": {"dir": "kp"}}
    _write(tmp_path, "kp.yaml", yaml.safe_dump(batch))
    assert main(["batch", str(tmp_path / "kp.yaml"), "--workers", "1", "-q"]) == 0
    first = read_csv(tmp_path / "kp" / "summary.csv", keep_default_na=False)
    assert main(["batch", str(tmp_path / "kp.yaml"), "--workers", "1", "-q"]) == 0
    assert "all 2 runs complete from an earlier invocation: nothing to run" in capsys.readouterr().err
    controller = tmp_path / "controllers" / "pi.py"
    controller.write_text(controller.read_text() + "\n# changed\n")
    assert main(["batch", str(tmp_path / "kp.yaml"), "--workers", "1", "-q"]) == 0
    again = read_csv(tmp_path / "kp" / "summary.csv", keep_default_na=False)
    assert not set(first["run_id"]) & set(again["run_id"]) and (again["status"] == "complete").all()
