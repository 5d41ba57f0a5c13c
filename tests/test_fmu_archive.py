"""FMU archives are checked before anything is extracted, and extracted copies are shared or removed."""

from __future__ import annotations

import struct
import zipfile
from pathlib import Path

import pytest

from cosim.fmu import slave as slave_module
from cosim.fmu.archive import MAX_EXTRACTED_BYTES, archive_problem, extract_fmu
from cosim.fmu.slave import FmuSlave


def _archive(path: Path, entries: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in entries.items():
            archive.writestr(zipfile.ZipInfo(name), data)
    return path


@pytest.mark.parametrize(
    ("entry", "problem"),
    [
        ("/etc/passwd-cosim", "has an absolute path"),
        ("C:\\\\Windows\\\\evil.dll", "has an absolute path"),
        ("resources/../../evil", "points outside the archive's folder"),
        ("..\\\\evil", "points outside the archive's folder"),
    ],
)
def test_an_entry_outside_the_folder_is_refused_and_nothing_is_extracted(tmp_path, entry, problem, monkeypatch):
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    path = _archive(tmp_path / "evil.fmu", {"modelDescription.xml": b"<x/>", entry: b"owned"})
    assert problem in (archive_problem(path) or "")
    with pytest.raises(ValueError, match=problem):
        extract_fmu(path)
    assert list((tmp_path / "tmp").iterdir()) == []


def test_a_symbolic_link_entry_is_refused(tmp_path):
    link = zipfile.ZipInfo("resources/link")
    link.external_attr = 0o120777 << 16  # S_IFLNK
    with zipfile.ZipFile(tmp_path / "link.fmu", "w") as archive:
        archive.writestr(link, "/etc/passwd")
    assert archive_problem(tmp_path / "link.fmu") == "entry 'resources/link' is a symbolic link"


def test_the_declared_size_is_checked_before_extracting(tmp_path):
    # An entry that declares 1 MiB over the limit in its central directory record (it holds
    # 1 kB): refused with the numbers, from the directory alone.
    path = _archive(tmp_path / "big.fmu", {"modelDescription.xml": b"<x/>", "resources/zeros.bin": bytes(1024)})
    data = bytearray(path.read_bytes())
    record = data.rfind(b"PK\x01\x02")
    struct.pack_into("<I", data, record + 24, MAX_EXTRACTED_BYTES + (1 << 20) - 4)  # with the 4 bytes of the XML
    path.write_bytes(bytes(data))
    problem = archive_problem(path)
    assert problem is not None and "declares 2,049 MiB uncompressed" in problem and "limit of 2,048 MiB" in problem
    with pytest.raises(ValueError, match="a zip bomb"):
        extract_fmu(path)


def test_a_worker_shares_one_extracted_copy_per_fmu(auv_linear_fmu, tmp_path, monkeypatch):
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    monkeypatch.setattr(slave_module, "_shared_extractions", None)
    first = FmuSlave(auv_linear_fmu, name="a", outputs=["z"])
    first.setup(0.0, 1.0)
    own = Path(first._unzipdir)
    first.terminate()
    assert not own.exists()  # not shared: each instance removes its own copy
    slave_module.share_extractions()
    copies = []
    for name in ("b", "c"):
        slave = FmuSlave(auv_linear_fmu, name=name, outputs=["z"])
        slave.setup(0.0, 1.0)
        copies.append(slave._unzipdir)
        slave.terminate()
    assert copies[0] == copies[1] and Path(copies[0]).is_dir()  # kept for the process (its parent removes the folder)
