"""Opening an FMU archive safely: every entry checked before a byte is extracted.

An FMU is a zip file, often from someone else. Before anything is written, every entry must stay
inside the folder it is extracted to (no absolute path, drive letter or ``..``), must not be a
symbolic link, and the declared uncompressed sizes must add up to at most
:data:`MAX_EXTRACTED_BYTES`: a zip bomb (3 MB that declares 3 GiB) is refused before extraction,
not after filling the disk. A header that lies about its size cannot write more than it
declares, since Python's zipfile stops reading an entry at its declared size (and then reports
the bad CRC).

Extracted copies live in temporary folders named ``cosim-fmu-*``. :func:`extract_fmu` removes its
folder when extraction fails; the caller removes it after use. A batch worker or the child process
of ``cosim run`` extracts into a scratch folder its parent removes when it ends, so a crash leaves
nothing behind either.
"""

from __future__ import annotations

import shutil
import stat
import tempfile
import zipfile
from pathlib import Path, PurePosixPath, PureWindowsPath

__all__ = ["MAX_ENTRIES", "MAX_EXTRACTED_BYTES", "archive_problem", "extract_fmu"]

#: The most an FMU may unpack to, all entries together: more than any vehicle or wave model needs.
MAX_EXTRACTED_BYTES = 2 << 30
#: The most entries an FMU may hold.
MAX_ENTRIES = 100_000


def _entry_problem(info: zipfile.ZipInfo) -> str | None:
    name = info.filename
    posix, windows = PurePosixPath(name), PureWindowsPath(name)
    if posix.is_absolute() or windows.is_absolute() or windows.drive or name.startswith(("/", "\\")):
        return f"entry {name!r} has an absolute path"
    if ".." in posix.parts or ".." in windows.parts:
        return f"entry {name!r} points outside the archive's folder ('..')"
    if stat.S_ISLNK(info.external_attr >> 16):
        return f"entry {name!r} is a symbolic link"
    return None


def archive_problem(path: Path) -> str | None:
    """Why ``path`` is not an archive that is safe to extract, or None."""
    try:
        with zipfile.ZipFile(path) as archive:
            entries = archive.infolist()
    except (OSError, zipfile.BadZipFile, ValueError) as error:
        return f"not a readable FMU archive ({error})"
    if len(entries) > MAX_ENTRIES:
        return f"the archive has {len(entries):,} entries, more than the limit of {MAX_ENTRIES:,}"
    for info in entries:
        problem = _entry_problem(info)
        if problem:
            return problem
    declared = sum(info.file_size for info in entries)
    if declared > MAX_EXTRACTED_BYTES:
        return (
            f"the archive declares {declared / (1 << 20):,.0f} MiB uncompressed ({path.stat().st_size / (1 << 20):,.1f} MiB packed), "
            f"more than the limit of {MAX_EXTRACTED_BYTES >> 20:,} MiB; refused before extracting (a zip bomb?)"
        )
    return None


def extract_fmu(path: Path) -> Path:
    """Extract a checked FMU into a new temporary folder and return the folder.

    Raises
    ------
    ValueError
        The archive fails :func:`archive_problem` or cannot be extracted; the folder is removed.
    """
    problem = archive_problem(path)
    if problem:
        raise ValueError(f"{path}: {problem}")
    folder = Path(tempfile.mkdtemp(prefix="cosim-fmu-"))
    try:
        with zipfile.ZipFile(path) as archive:
            archive.extractall(folder)
    except BaseException as error:
        shutil.rmtree(folder, ignore_errors=True)
        if isinstance(error, (OSError, zipfile.BadZipFile, EOFError, ValueError)):
            raise ValueError(f"{path}: could not be extracted ({error})") from error
        raise
    return folder
