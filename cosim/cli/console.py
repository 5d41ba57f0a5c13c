"""The command's standard output, kept from ending the command when nobody can read it.

``cosim run a.yaml b.yaml | head -1`` closes the pipe after one line, and ``> /dev/full`` fails
every write: neither may stop the runs, whose results go to files, or turn a failed run's exit
code into success. :class:`ForgivingOutput` stands in for ``sys.stdout`` while a command runs: the
first write or flush that fails sends the rest to ``/dev/null`` and is remembered, so the command
goes on and its exit code still tells how the runs went.
"""

from __future__ import annotations

import errno
import io
import os
from typing import TextIO

__all__ = ["ForgivingOutput"]


class ForgivingOutput(io.TextIOBase):
    """A text stream over ``stream`` that swallows the first failure to write and all after it.

    :attr:`lost` says why output was lost (None: it was not); a closed pipe (EPIPE) is the reader's
    choice and needs no word, any other failure (a full disk) is worth a line on stderr.
    """

    def __init__(self, stream: TextIO) -> None:
        super().__init__()
        self._stream = stream
        self.lost: OSError | None = None

    def _lose(self, error: OSError) -> None:
        self.lost = error
        try:  # Python flushes the real stdout at exit: let that find /dev/null, not the broken file
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, self._stream.fileno())
            os.close(devnull)
        except (OSError, ValueError, io.UnsupportedOperation):
            pass

    def write(self, text: str) -> int:
        if self.lost is None:
            try:
                self._stream.write(text)
                if "\n" in text and getattr(self._stream, "line_buffering", False):
                    self._stream.flush()
            except OSError as error:
                self._lose(error)
        return len(text)

    def flush(self) -> None:
        if self.lost is None:
            try:
                self._stream.flush()
            except OSError as error:
                self._lose(error)

    def isatty(self) -> bool:
        return self._stream.isatty()

    def fileno(self) -> int:
        return self._stream.fileno()

    def writable(self) -> bool:
        return True

    @property
    def worth_telling(self) -> bool:
        """Whether the loss deserves a line on stderr (not a reader that went away)."""
        return self.lost is not None and self.lost.errno != errno.EPIPE
