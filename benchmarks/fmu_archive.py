"""FMU archive check: the time `cosim.fmu.archive.archive_problem` takes per FMU before it is read.

The check reads the central directory (paths, links, sizes, compression methods, encryption) and
then every entry's data back to its CRC-32 (``contents=True``, what validation does), or the
central directory alone (``contents=False``, what extraction does before it writes, since
extracting checks each entry's data itself). Rows: the built-in FMUs, and AuvLinear with a 32 MiB
resource of random nibbles added (about 19 MB packed), for how the cost grows with the archive.
Best and median of R repetitions, in ms.

Usage: python benchmarks/fmu_archive.py [--repeat R]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cosim.fmu.archive import archive_problem
from cosim.fmu.build import ensure_fmu


def _timed(path: Path, *, contents: bool, repeat: int) -> tuple[float, float]:
    times = []
    for _ in range(repeat):
        began = time.perf_counter()
        problem = archive_problem(path, contents=contents)
        times.append(time.perf_counter() - began)
        assert problem is None, problem
    times.sort()
    return 1e3 * times[0], 1e3 * times[len(times) // 2]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20, help="repetitions (default 20)")
    args = parser.parse_args()
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    fmus = {name: ensure_fmu(name) for name in ("AuvLinear", "AuvNonlinear", "WaveExosystem")}
    with tempfile.TemporaryDirectory() as work:
        large = Path(work) / "AuvLinearLarge.fmu"
        table = np.random.default_rng(1).integers(0, 16, size=32 << 20, dtype=np.uint8).tobytes()
        with zipfile.ZipFile(fmus["AuvLinear"]) as source, zipfile.ZipFile(large, "w", zipfile.ZIP_DEFLATED) as copy:
            for info in source.infolist():
                copy.writestr(info, source.read(info))
            copy.writestr("resources/table.bin", table)
        fmus["AuvLinear + 32 MiB resource"] = large
        print(f"{'FMU':28s} {'packed [MB]':>11s} {'directory best / median':>24s} {'+ contents best / median':>25s}")
        for name, path in fmus.items():
            directory = _timed(path, contents=False, repeat=args.repeat)
            contents = _timed(path, contents=True, repeat=args.repeat)
            print(
                f"{name:28s} {path.stat().st_size / 1e6:11.2f} {directory[0]:11.2f} / {directory[1]:8.2f}"
                f" {contents[0]:12.2f} / {contents[1]:8.2f}"
            )
    print(f"load average after:  {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
