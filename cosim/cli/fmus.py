"""The FMU command: ``cosim build-fmus`` builds the FMUs of ``fmus/`` (the commands that look at a
plant FMU, ``inspect``, ``linearize`` and ``trim``, are in :mod:`cosim.cli.plants`)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from cosim.cli.arguments import add_command
from cosim.errors import EXIT_OK

__all__ = ["register"]


def _cmd_build_fmus(args: argparse.Namespace) -> int:
    """Build the FMUs of fmus/ (the vehicles AuvLinear and AuvNonlinear, the seas WaveExosystem and
    WaveBlocks, the DepthController) from their C sources, as FMI 2.0 or 3.0 Co-Simulation FMUs."""
    from cosim.fmu.build import build_all

    for path in build_all(Path(args.out) if args.out else None, fmi_version=args.fmi_version):
        print(path)
    return EXIT_OK


def register(subparsers: Any) -> None:
    """Add ``build-fmus`` to the ``cosim`` command."""
    build = add_command(subparsers, "build-fmus", _cmd_build_fmus, summary="build every FMU of fmus/ into .fmu files")
    build.add_argument("--out", metavar="DIR", help="output directory (default: the build cache)")
    build.add_argument("--fmi-version", choices=["2", "3"], default="2", help="FMI 2.0 or 3.0 Co-Simulation (default 2)")
