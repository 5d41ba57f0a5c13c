"""Reproducible builds: the same sources give the same FMU bytes, wherever and whenever built.

Each check builds twice, into two caches (or output folders) under two temporary folders of
different lengths, so that a build path that reached a binary, a time stamp in an archive or a
random build id shows as different bytes. Covered: every model of ``fmus/`` as FMI 2.0 and 3.0,
the controller FMU of ``cosim export-controller`` and the SSP archive of ``cosim export``; and
what users see of it (docs/batches.md, docs/cli.md): a batch run again after its FMU cache was
deleted finds every run complete, with the same run ids.
"""

from __future__ import annotations

import contextlib
import shutil
import tempfile
import zipfile
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml

from cosim.errors import BuildError
from cosim.fmu.build import ARCHIVE_TIME, build_all, build_fmu, model_names, sources_root

REPOSITORY = Path(__file__).resolve().parents[1]
PAPER_CASE = REPOSITORY / "scenarios" / "paper" / "paper-case1-odrc.yaml"
#: Two places to build in: temporary folders and caches whose paths differ in length too.
PLACES = ("a", "a-much-longer-folder-name-for-the-second-build")


@contextlib.contextmanager
def _building_in(monkeypatch: pytest.MonkeyPatch, root: Path) -> Iterator[Path]:
    """Builds made inside go through temporary folders under ``root`` and into the cache
    ``root/cache``; yields ``root``."""
    temp = root / "tmp"
    temp.mkdir(parents=True)
    with monkeypatch.context() as patch:
        patch.setattr(tempfile, "tempdir", str(temp))
        patch.setenv("COSIM_FMU_CACHE", str(root / "cache"))
        yield root


def _entries(path: Path) -> list[tuple[str, tuple[int, ...], int]]:
    with zipfile.ZipFile(path) as archive:
        return [(info.filename, info.date_time, info.external_attr >> 16) for info in archive.infolist()]


def _assert_fixed_entries(path: Path) -> None:
    """Every entry has the fixed time stamp and permissions, whenever and wherever it was written."""
    entries = _entries(path)
    assert entries, path
    assert {date for _, date, _ in entries} == {ARCHIVE_TIME}, path
    assert {mode for _, _, mode in entries} == {0o100644}, path


@pytest.mark.parametrize("fmi_version", ["2.0", "3.0"])
def test_every_model_builds_to_the_same_bytes_twice(tmp_path, monkeypatch, fmi_version):
    builds = []
    for place in PLACES:
        with _building_in(monkeypatch, tmp_path / place) as root:
            builds.append(build_all(root / "out", fmi_version=fmi_version))
    first, second = builds
    assert [p.name for p in first] == [f"{name}.fmu" for name in model_names()] == [p.name for p in second]
    for one, other in zip(first, second):
        assert one.read_bytes() == other.read_bytes(), one.name
        _assert_fixed_entries(one)
        with zipfile.ZipFile(one) as archive:
            names = archive.namelist()
            assert names == sorted(names)
            for name in names:  # no build path in any file of the archive, the binary included
                assert str(tmp_path).encode() not in archive.read(name), name


def _model_root(tmp_path: Path, name: str, extra_c: str) -> Path:
    """A sources root holding the shared FMI layer and AuvLinear copied as ``name``, with
    ``extra_c`` appended to its model.c."""
    root = tmp_path / f"sources-{name}"
    root.mkdir()
    (root / "common").symlink_to(sources_root() / "common")
    shutil.copytree(sources_root() / "AuvLinear", root / name)
    spec = root / name / "model.yaml"
    spec.write_text(spec.read_text().replace("modelIdentifier: AuvLinear", f"modelIdentifier: {name}"))
    model = root / name / "model.c"
    model.write_text(model.read_text() + extra_c)
    return root


def test_a_source_that_names_its_own_file_still_builds_to_the_same_bytes(tmp_path, monkeypatch):
    # __FILE__ is the path the compiler was given: a temporary folder unless it is mapped away.
    root = _model_root(tmp_path, "AuvWhere", "const char *model_source_file(void) { return __FILE__; }\n")
    built = []
    for place in PLACES:
        with _building_in(monkeypatch, tmp_path / place) as where:
            built.append(build_fmu("AuvWhere", where / "out", root=root).read_bytes())
    assert built[0] == built[1]
    with zipfile.ZipFile(tmp_path / PLACES[0] / "out" / "AuvWhere.fmu") as archive:
        binary = archive.read("binaries/linux64/AuvWhere.so")
    assert b"AuvWhere/sources/model.c" in binary and str(tmp_path).encode() not in binary


def test_a_source_that_uses_the_build_date_is_refused(tmp_path):
    root = _model_root(tmp_path, "AuvDated", "const char *model_build_date(void) { return __DATE__; }\n")
    with pytest.raises(BuildError, match=r"(?s)building AuvDated failed:.*__DATE__.*date-time"):
        build_fmu("AuvDated", tmp_path / "out", root=root)
    assert not (tmp_path / "out" / "AuvDated.fmu").exists()


def test_exported_controller_and_study_are_the_same_bytes_twice(tmp_path, monkeypatch, capsys):
    from cosim.cli import main

    written = []
    for place in PLACES:
        with _building_in(monkeypatch, tmp_path / place) as root:
            assert main(["export-controller", str(PAPER_CASE), "-o", str(root / "controller.fmu")]) == 0
            assert main(["export", str(PAPER_CASE), "-o", str(root / "study.ssp")]) == 0
            written.append(root)
    capsys.readouterr()
    for name in ("controller.fmu", "study.ssp"):
        first, second = (root / name for root in written)
        assert first.read_bytes() == second.read_bytes(), name
        _assert_fixed_entries(first)
    with zipfile.ZipFile(written[0] / "study.ssp") as study:
        # The archive's FMUs are the cache's, byte for byte: the plant built into the first cache.
        plant = next((written[0] / "cache").glob("AuvLinear-*/AuvLinear.fmu"))
        assert study.read("resources/plant.fmu") == plant.read_bytes()


def test_a_batch_finds_its_runs_complete_after_the_fmu_cache_is_deleted(tmp_path, monkeypatch):
    from cosim.batch.executors.local import LocalPool
    from cosim.batch.loop import run_batch
    from cosim.batch.runs import load_batch

    scenario = yaml.safe_load(PAPER_CASE.read_text())
    scenario["time"]["stop"] = 1.0
    scenario.pop("output")
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(scenario))
    batch = tmp_path / "batch.yaml"
    batch.write_text(yaml.safe_dump({"base": "base.yaml", "sweep": {"controller.alpha": [0.3, 0.6]}, "output": {"dir": "out"}}))
    cache = tmp_path / "cache"
    monkeypatch.setenv("COSIM_FMU_CACHE", str(cache))
    first = load_batch(batch)
    with LocalPool(workers=1) as pool:
        assert run_batch(first, pool).executed == 2
    shutil.rmtree(cache)  # "deleting the directory is always safe" (docs/cli.md)
    again = load_batch(batch)  # builds the FMUs anew
    assert [r.prepared.plant.path.is_file() for r in again.runs] == [True, True]
    assert [r.run_id for r in again.runs] == [r.run_id for r in first.runs]
    with LocalPool(workers=1) as pool:
        outcome = run_batch(again, pool)
    assert (outcome.executed, outcome.skipped) == (0, 2)
