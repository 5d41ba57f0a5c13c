"""Shared fixtures: the FMUs, built once per session from fmus/ (cached by source hash)."""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim.fmu_build import ensure_fmu, model_names


@pytest.fixture(scope="session")
def fmu_paths() -> dict[str, Path]:
    """Built FMUs by model name."""
    return {name: ensure_fmu(name) for name in model_names()}


@pytest.fixture(scope="session")
def auv_linear_fmu(fmu_paths: dict[str, Path]) -> Path:
    return fmu_paths["AuvLinear"]


@pytest.fixture(scope="session")
def auv_nonlinear_fmu(fmu_paths: dict[str, Path]) -> Path:
    return fmu_paths["AuvNonlinear"]


@pytest.fixture(scope="session")
def wave_fmu(fmu_paths: dict[str, Path]) -> Path:
    return fmu_paths["WaveExosystem"]
