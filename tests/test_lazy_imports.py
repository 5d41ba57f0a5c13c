"""What a command loads: only what it uses (docs/cli.md).

Start-up is most of a short command's time, and the packages a run does not use are much of
it: polars (for a result of a few thousand rows Python formats the CSV sooner than polars
imports), pandas, the SSP reader for a scenario file, importlib.metadata for a remembered design.
Each check runs the command in a fresh interpreter and looks at what it loaded; the speed itself
is measured in benchmarks/startup.py.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from cosim.sim.result_files import SMALL_RESULT

PAPER_CASE = Path(__file__).resolve().parents[1] / "scenarios" / "paper" / "paper-case1-odrc.yaml"
#: Modules no scenario command needs before it runs.
NEVER_BEFORE_A_RUN = ("polars", "pandas", "matplotlib", "dask", "scipy.signal", "scipy.optimize", "cosim.ssp.reading", "cosim.ssp.model")


def _loaded_after(code: str, modules: tuple[str, ...]) -> list[str]:
    """The ``modules`` a fresh interpreter has loaded after running ``code``."""
    script = f"import json, sys\n{code}\nprint(json.dumps([m for m in {list(modules)!r} if m in sys.modules]))"
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    return json.loads(done.stdout.splitlines()[-1])


def test_validate_loads_no_package_it_does_not_use():
    code = f"from cosim.cli import main\nassert main(['validate', {str(PAPER_CASE)!r}]) == 0"
    _loaded_after(code, ())  # the first one remembers the design; from then on no scipy at all
    unused = (*NEVER_BEFORE_A_RUN, "scipy", "importlib.metadata", "cosim.post.metrics", "cosim.native.engine")
    assert _loaded_after(code, unused) == []


def test_the_remembered_designs_key_names_the_installed_versions():
    # Read without importing scipy or importlib.metadata, and the same as theirs: the designs
    # remembered before are found again.
    import platform
    from importlib.metadata import version

    code = "from cosim.cache import _machine_key\nprint(_machine_key())"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == f"{version('numpy')} {version('scipy')} {platform.machine()} {sys.platform}"


def test_the_parent_of_a_run_loads_no_package_it_does_not_use(tmp_path):
    code = f"from cosim.cli import main\nassert main(['run', {str(PAPER_CASE)!r}, '-o', {str(tmp_path / 'x.csv')!r}]) == 0"
    assert _loaded_after(code, NEVER_BEFORE_A_RUN) == []


def test_a_short_run_writes_its_csv_without_polars_and_in_its_bytes(tmp_path):
    csv = tmp_path / "x.csv"
    code = (
        "from cosim.scenario import load_scenario\n"
        "from cosim.sim.closed_loop import prepare, run_to_files\n"
        f"run_to_files(prepare(load_scenario({str(PAPER_CASE)!r})), csv={str(csv)!r})"
    )
    assert _loaded_after(code, ("polars", "pandas")) == []
    import polars  # noqa: F401 - here, the writer's rows in polars' bytes

    from cosim.sim.result_files import csv_text, read_csv

    rows = read_csv(csv)
    assert rows.shape == (3001, 14) and rows.size <= SMALL_RESULT
    assert csv.read_bytes() == csv_text(list(rows.columns), rows.to_numpy()).encode()


def test_a_long_result_is_written_by_polars(tmp_path):
    # One block past SMALL_RESULT values: the writer imports polars for it.
    columns = 8
    rows = SMALL_RESULT // columns + 1
    code = (
        "import numpy as np\n"
        "from cosim.sim.result_files import ResultWriter\n"
        f"with ResultWriter(__import__('pathlib').Path({str(tmp_path / 'x.csv')!r}), ['time', *'abcdefg']) as w:\n"
        f"    w.write(np.arange({rows * columns}, dtype=np.float64).reshape({rows}, {columns}) / 7.0)\n"
        "    w.finish({'status': 'complete'})"
    )
    assert _loaded_after(code, ("polars",)) == ["polars"]
    from cosim.sim.result_files import format_rows

    values = np.arange(rows * columns, dtype=np.float64).reshape(rows, columns) / 7.0
    assert (tmp_path / "x.csv").read_bytes() == b"time,a,b,c,d,e,f,g\n" + format_rows(values)
