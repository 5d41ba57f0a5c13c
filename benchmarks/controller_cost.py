"""What a controller of one's own costs per step, against the same law as a built-in block.

The paper's case 1 with the LQR (scenarios/paper/paper-case1-lqr.yaml: AuvLinear, WaveExosystem,
h = 0.01 s), its controller given four ways:

  built-in, engine python   the workbench's state-feedback block in the Python master;
  type: python              the same gains in a 10-line Python object, `step(t, x, F, ref)`, in the
                            Python master (a controller in Python runs there only);
  built-in, engine native   the state-feedback block in the compiled loop;
  type: fmu, engine native  the exported controller FMU (`cosim export-controller --delay
                            accept`: u = sat(-K y) from the last measurement) in the compiled loop.

Each cost is the slope between a short and a long run (set-up cancels), the best of --repeat
interleaved repeats, as in step_cost.py. Ratios are taken against the built-in block in the same
engine. The type: python and built-in runs give the same bits (tests/test_controllers.py); the
controller FMU adds the standard FMI timing's one step of delay, so its numbers differ slightly.

Usage: python benchmarks/controller_cost.py [--short 2000] [--long 20000] [--repeat 5]
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml
from child_process import COSIM, load_average

from cosim.scenario import validate
from cosim.sim.master import Master
from cosim.sim.prepare import prepare

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "paper" / "paper-case1-lqr.yaml"

HAND_LQR = """
import numpy as np


class Lqr:
    def __init__(self, K):
        self.K = -np.ravel(K)

    def step(self, t, x, F, ref):
        return float(self.K @ x)


def make(context):
    from cosim.control.synthesis import design_lqr

    return Lqr(design_lqr(context.A, context.B, context.Q, context.R, alpha=context.alpha).K)
"""


def _document(controller: dict | None, folder: Path) -> dict:
    document = yaml.safe_load(SCENARIO.read_text())
    if controller is not None:
        document["controller"] = controller
    document["output"] = {"csv": str(folder / "unused.csv")}
    return document


def _loop(document: dict, folder: Path, engine: str) -> Callable[[int], float]:
    """steps -> seconds of Master.run for the scenario's loop (components made fresh each time)."""
    prepared = prepare(validate(document, source=str(SCENARIO), base_dir=folder))
    h = prepared.scenario.time.step

    def run(steps: int) -> float:
        master = Master(prepared.loop.components(), prepared.loop.connections, start=0.0, stop=steps * h, step=h, engine=engine)
        began = time.perf_counter()
        result = master.run()
        elapsed = time.perf_counter() - began
        if result.status != "complete" or result.engine != engine:
            raise RuntimeError(f"{document['controller']['type']}: {result.status} on {result.engine}: {result.reason}")
        return elapsed

    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--short", type=int, default=2000)
    parser.add_argument("--long", type=int, default=20000)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="controller-cost-") as temp:
        folder = Path(temp)
        (folder / "lqr.py").write_text(HAND_LQR)
        controller_fmu = folder / "LQR.fmu"
        subprocess.run(
            [str(COSIM), "export-controller", str(SCENARIO), "-o", str(controller_fmu), "--delay", "accept"],
            check=True,
            capture_output=True,
        )
        base = yaml.safe_load(SCENARIO.read_text())["controller"]
        python = {"type": "python", "factory": "lqr.py:make", **{k: base[k] for k in ("Q", "R", "alpha") if k in base}}
        loops = {
            "built-in, engine python": _loop(_document(None, folder), folder, "python"),
            "type: python, engine python": _loop(_document(python, folder), folder, "python"),
            "built-in, engine native": _loop(_document(None, folder), folder, "native"),
            "type: fmu, engine native": _loop(_document({"type": "fmu", "fmu": str(controller_fmu)}, folder), folder, "native"),
        }
        best = {name: [np.inf, np.inf] for name in loops}
        print(
            f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
        )
        print(f"load average before: {load_average()}")
        for _ in range(args.repeat):
            for name, run in loops.items():
                for i, steps in enumerate((args.short, args.long)):
                    best[name][i] = min(best[name][i], run(steps))
        print(f"load average after: {load_average()}\n")
        cost = {name: (b[1] - b[0]) / (args.long - args.short) * 1e6 for name, b in best.items()}
        reference = {"python": cost["built-in, engine python"], "native": cost["built-in, engine native"]}
        print("| controller | per step [us] | x the built-in block in the same engine |")
        print("| --- | --- | --- |")
        for name, value in cost.items():
            engine = "native" if name.endswith("native") else "python"
            print(f"| {name} | {value:.2f} | {value / reference[engine]:.2f} |")


if __name__ == "__main__":
    main()
