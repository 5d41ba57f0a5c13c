"""The FMU cache's keys: remembered on disk, so that a fresh process does not parse and hash every
model's sources again, and recomputed whenever a source changes (cosim/fmu/build.py)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from cosim.fmu import build, model_table
from cosim.fmu.build import COMMON_DIR, source_hash, sources_root
from cosim.fmu.model_table import load_model


@pytest.fixture
def sources(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A copy of the common layer and of AuvLinear, with a cache of its own, and no key in memory."""
    root = tmp_path / "fmus"
    shutil.copytree(sources_root() / COMMON_DIR, root / COMMON_DIR)
    shutil.copytree(sources_root() / "AuvLinear", root / "AuvLinear")
    monkeypatch.setenv("COSIM_FMU_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(build, "_build_keys", {})
    return root


def _as_a_fresh_process(monkeypatch: pytest.MonkeyPatch) -> None:
    """Forget the keys this process knows, as a new process would."""
    monkeypatch.setattr(build, "_build_keys", {})


def test_a_fresh_process_finds_the_key_without_reading_the_sources(sources, monkeypatch):
    key = build._build_key("AuvLinear", sources, "2.0")
    assert key == source_hash(load_model(sources / "AuvLinear"), sources, "2.0")[:16]
    _as_a_fresh_process(monkeypatch)

    def refuse(directory: Path) -> None:
        raise AssertionError(f"{directory}/model.yaml was parsed again")

    monkeypatch.setattr(model_table, "load_model", refuse)
    monkeypatch.setattr(build, "load_model", refuse, raising=False)  # wherever build.py takes it from
    assert build._build_key("AuvLinear", sources, "2.0") == key


def test_a_changed_source_changes_the_key(sources, monkeypatch):
    key = build._build_key("AuvLinear", sources, "2.0")
    model = sources / "AuvLinear" / "model.c"
    model.write_text(model.read_text() + "\n/* a change */\n")
    _as_a_fresh_process(monkeypatch)
    changed = build._build_key("AuvLinear", sources, "2.0")
    assert changed != key and changed == source_hash(load_model(sources / "AuvLinear"), sources, "2.0")[:16]
    # The FMI version and the common layer are in the key too.
    assert build._build_key("AuvLinear", sources, "3.0") not in (key, changed)
    core = sources / COMMON_DIR / "core.c"
    core.write_text(core.read_text() + "\n/* another */\n")
    assert build._build_key("AuvLinear", sources, "2.0") not in (key, changed)


def test_a_damaged_remembered_key_is_computed_again(sources, monkeypatch, tmp_path):
    key = build._build_key("AuvLinear", sources, "2.0")
    (stored,) = (tmp_path / "cache" / "keys").iterdir()
    assert stored.read_text() == key
    stored.write_text("not a key")
    _as_a_fresh_process(monkeypatch)
    assert build._build_key("AuvLinear", sources, "2.0") == key
    assert stored.read_text() == key
