"""Opening an FMU archive safely: every entry checked before a byte is extracted.

An FMU is a zip file, often from someone else. Before anything is written, every entry must stay
inside the folder it is extracted to (no absolute path, drive letter or ``..``), must not be a
symbolic link, and the declared uncompressed sizes must add up to at most
:data:`MAX_EXTRACTED_BYTES`: a zip bomb (3 MB that declares 3 GiB) is refused before extraction,
not after filling the disk. A header that lies about its size cannot write more than it
declares, since Python's zipfile stops reading an entry at its declared size (and then reports
the bad CRC).

Every entry must also be readable, as the FMI standard has it: stored or deflated (no other
compression method), not encrypted, and its data must decompress to its declared CRC-32 (the
check ``zipfile.ZipFile.testzip`` makes). So an FMU whose binary is damaged is refused when the
scenario is validated, not when a run's process extracts it. Reading every entry costs about as
much as extracting it (a millisecond for the built-in FMUs, 0.2 s for 20 MB); extraction itself
checks each entry as it writes it, so :func:`extract_fmu` does not read the archive twice.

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
import zlib
from pathlib import Path, PurePosixPath, PureWindowsPath

__all__ = ["MAX_ENTRIES", "MAX_EXTRACTED_BYTES", "archive_problem", "extract_fmu"]

#: The most an FMU may unpack to, all entries together: more than any vehicle or wave model needs.
MAX_EXTRACTED_BYTES = 2 << 30
#: The most entries an FMU may hold.
MAX_ENTRIES = 100_000

# The compression methods an FMU may use (FMI 2.0 and 3.0, "the FMU distribution": deflate or store).
_METHODS = {zipfile.ZIP_STORED: "stored", zipfile.ZIP_DEFLATED: "deflate"}

# What reading a damaged entry raises: a bad CRC or header (BadZipFile), a bad deflate stream
# (zlib.error), data cut short (EOFError).
_DAMAGED = (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, NotImplementedError, RuntimeError)


def _entry_problem(info: zipfile.ZipInfo) -> str | None:
    name = info.filename
    posix, windows = PurePosixPath(name), PureWindowsPath(name)
    if posix.is_absolute() or windows.is_absolute() or windows.drive or name.startswith(("/", "\\")):
        return f"entry {name!r} has an absolute path"
    if ".." in posix.parts or ".." in windows.parts:
        return f"entry {name!r} points outside the archive's folder ('..')"
    if stat.S_ISLNK(info.external_attr >> 16):
        return f"entry {name!r} is a symbolic link"
    if info.flag_bits & 0x1:
        return f"entry {name!r} is encrypted; an FMU's entries must be readable without a password"
    if info.compress_type not in _METHODS:
        return (
            f"entry {name!r} uses compression method {info.compress_type}; "
            "an FMU's entries are stored (method 0) or deflated (method 8), as the FMI standard requires"
        )
    return None


def _content_problem(archive: zipfile.ZipFile, info: zipfile.ZipInfo) -> str | None:
    """Why an entry's data cannot be read back as written (bad deflate stream, bad CRC-32), or None."""
    try:
        with archive.open(info) as entry:
            while entry.read(1 << 20):
                pass
    except _DAMAGED as error:
        return f"entry {info.filename!r} is damaged: its data cannot be read back ({error})"
    return None


def archive_problem(path: Path, *, contents: bool = True) -> str | None:
    """Why ``path`` is not an archive that is safe to extract, or None.

    With ``contents`` (default), every entry's data must also read back intact; without, only
    the central directory is read (for :func:`extract_fmu`, whose extraction checks the data).
    """
    try:
        with zipfile.ZipFile(path) as archive:
            entries = archive.infolist()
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
            # Only now, each entry known to be safe and of bounded size, is any data read.
            for info in entries if contents else ():
                problem = _content_problem(archive, info)
                if problem:
                    return problem
    except (OSError, zipfile.BadZipFile, ValueError) as error:
        return f"not a readable FMU archive ({error})"
    return None


def extract_fmu(path: Path) -> Path:
    """Extract a checked FMU into a new temporary folder and return the folder.

    Raises
    ------
    ValueError
        The archive fails :func:`archive_problem` or cannot be extracted; the folder is removed.
    """
    problem = archive_problem(path, contents=False)  # the extraction checks each entry's data as it writes it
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
